//! Criterion benchmarks on the benchmark shape of issue 5: Q = 4, M = 2, full covariance,
//! D = 3, 40 sequences x 100 samples. One EM iteration and one scoring pass.

use criterion::{Criterion, criterion_group, criterion_main};
use drilltwin::hmm::{CovarianceFloor, GmmHmm, Sequence};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use std::hint::black_box;

/// 40 x 100 x 3 regime-switching data (seeded): 4 regimes of 25 samples with Gaussian noise.
fn data() -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    (0..40)
        .map(|s| {
            (0..100)
                .flat_map(|t| {
                    let regime = ((t / 25 + s) % 4) as f64;
                    let n: [f64; 3] = std::array::from_fn(|_| StandardNormal.sample(&mut rng));
                    [regime + 0.3 * n[0], (regime * 1.3).sin() + 0.3 * n[1], 0.5 * regime + 0.2 * n[2] + 0.1 * n[0]]
                })
                .collect()
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let raw = data();
    let seqs: Vec<Sequence> = raw.iter().map(|x| Sequence::new(x, 3).unwrap()).collect();
    let model = GmmHmm::params().n_restarts(1).max_iter(5).fit(&seqs).unwrap();
    c.bench_function("em_step Q4 M2 full D3 40x100", |b| {
        b.iter_batched_ref(
            || model.clone(),
            |m| black_box(m.em_step(&seqs, CovarianceFloor::default()).unwrap()),
            criterion::BatchSize::SmallInput,
        )
    });
    c.bench_function("score Q4 M2 full D3 40x100", |b| {
        b.iter(|| black_box(model.total_log_likelihood(&seqs).unwrap()))
    });
    c.bench_function("fit 1 restart 40 iter Q4 M2 full D3 40x100", |b| {
        let p = GmmHmm::params().n_restarts(1).tol(0.0).check().unwrap();
        b.iter(|| black_box(p.fit(&seqs).unwrap()))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
