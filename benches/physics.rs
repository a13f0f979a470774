//! Criterion benchmarks of the physics step: lab rig, field string in wall contact, uniform strings (10/50/200 segments).
//!
//! `cargo bench --bench physics`

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use drilltwin::physics::*;

fn from_toml(text: &str) -> DrillString {
    toml::from_str::<StringSpec>(text).unwrap().build().unwrap()
}

fn spinning(s: DrillString, omega: f64, params: IntegrationParams) -> Simulator {
    let mut st = modal::static_equilibrium(&s).unwrap();
    st.set_spin_rate(omega);
    let mut sim = Simulator::new(s, params).unwrap();
    sim.set_state(st).unwrap();
    sim
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("physics");
    g.sample_size(20);
    g.measurement_time(std::time::Duration::from_secs(3));

    // lab rig: 0.01 s of simulated time per iteration (imbalance on the coupling holder)
    let lab = from_toml(include_str!("../datasets/strings/lab_rig.toml"));
    let holder = lab.elements().iter().position(|e| e.kind == ElementKind::DrillCollar).unwrap();
    let mut sim = spinning(lab, 80.0 * std::f64::consts::PI / 30.0, IntegrationParams::default());
    let mut imb = MassImbalance { segment: holder, mass_eccentricity: 2e-2, phase: 0.0 };
    g.throughput(Throughput::Elements(1));
    g.bench_function("lab_rig_10ms", |b| b.iter(|| sim.advance(black_box(0.01), &mut imb).unwrap()));

    // field string in wall contact: 0.01 s per iteration
    let field = from_toml(include_str!("../datasets/strings/ch5_field_string.toml"));
    let first = field.elements().iter().position(|e| e.kind == ElementKind::DrillCollar).unwrap();
    let n = field.n_segments();
    let clear: Vec<f64> = field.segments().iter().map(|s| s.clearance).collect();
    let mut sim = spinning(field, 2.0 * std::f64::consts::PI, IntegrationParams::default());
    let mut st = sim.state().clone();
    for (i, c) in clear.iter().enumerate().take(n).skip(first) {
        *st.pos_mut(i, DOF_X) = c + 2e-3;
    }
    sim.set_state(st).unwrap();
    let mut imb = MassImbalance { segment: first + 6, mass_eccentricity: 5.0, phase: 0.0 };
    g.bench_function("field_string_contact_10ms", |b| b.iter(|| sim.advance(black_box(0.01), &mut imb).unwrap()));

    // uniform strings: cost of one step, per segment count (should grow linearly)
    for n in [10usize, 50, 200] {
        let e = Element::tube(ElementKind::DrillPipe, 10.0, 0.0635, 0.054, Material::steel()).unwrap();
        // speed-driven top so the state never decays into subnormal numbers during millions of steps
        let top = EndBc {
            torsion: TorsionBc::Speed { speed: 2.0 * std::f64::consts::PI, stiffness: None, damping: None },
            ..EndBc::pinned_fixed()
        };
        let s = DrillString::builder().repeat(n, e).top(top).build().unwrap();
        let mut sim = spinning(s, 2.0 * std::f64::consts::PI, IntegrationParams::default());
        g.throughput(Throughput::Elements(n as u64));
        g.bench_with_input(BenchmarkId::new("uniform_step", n), &n, |b, _| b.iter(|| sim.step(&mut ()).unwrap()));
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
