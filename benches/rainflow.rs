//! Rainflow counting throughput on a 1e7-sample random walk (seeded xorshift, no extra crates).
use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use drilltwin::fatigue::{
    Bins, CountingMode, CycleStats, RainflowCounter, RainflowParams, RangeMeanMatrix, count_cycles_with, count_with,
};

const N: usize = 10_000_000;

/// Random walk with uniform steps in [−1, 1) from xorshift64*.
fn random_walk(n: usize, mut s: u64) -> Vec<f64> {
    let mut x = 0.0;
    (0..n)
        .map(|_| {
            s ^= s >> 12;
            s ^= s << 25;
            s ^= s >> 27;
            let u = (s.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64;
            x += 2.0 * u - 1.0;
            x
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let x = random_walk(N, 0x9E37_79B9_7F4A_7C15);
    let mut g = c.benchmark_group("rainflow_1e7");
    g.throughput(Throughput::Elements(N as u64));
    g.sample_size(10);
    g.bench_function("astm_stats_sink", |b| {
        b.iter(|| {
            let mut s = CycleStats::default();
            count_with(black_box(&x), RainflowParams::default(), &mut s).unwrap();
            s
        })
    });
    g.bench_function("four_point_stats_sink", |b| {
        let p = RainflowParams::new(0.0, CountingMode::FourPoint);
        b.iter(|| {
            let mut s = CycleStats::default();
            count_with(black_box(&x), p, &mut s).unwrap();
            s
        })
    });
    g.bench_function("astm_vec", |b| {
        b.iter(|| count_cycles_with(black_box(&x), RainflowParams::default()).unwrap().len())
    });
    g.bench_function("astm_range_mean_matrix_64x64", |b| {
        let (lo, hi) = x.iter().fold((f64::MAX, f64::MIN), |(l, u), v| (l.min(*v), u.max(*v)));
        b.iter(|| {
            let mut m =
                RangeMeanMatrix::new(Bins::uniform(0.0, hi - lo, 64).unwrap(), Bins::uniform(lo, hi, 64).unwrap());
            count_with(black_box(&x), RainflowParams::default(), &mut m).unwrap();
            m.total()
        })
    });
    g.bench_function("astm_streaming_64k_chunks", |b| {
        b.iter(|| {
            let mut s = CycleStats::default();
            let mut ctr = RainflowCounter::new(RainflowParams::default()).unwrap();
            for ch in black_box(&x).chunks(1 << 16) {
                ctr.push(ch, &mut s).unwrap();
            }
            ctr.finish(&mut s);
            s
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
