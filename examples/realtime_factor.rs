//! Real-time factor (simulated seconds per wall-clock second, single thread) of representative runs.
//!
//! `cargo run --release --example realtime_factor`

use std::time::Instant;

use drilltwin::physics::*;

fn spec(text: &str) -> StringSpec {
    toml::from_str(text).expect("valid TOML")
}

/// Runs the same simulation `REPEATS` times from the same start and reports the best and the median wall time
/// (the machine is shared; the best run is the least disturbed one).
const REPEATS: usize = 5;

fn measure<L: ExternalLoads + Clone>(name: &str, mut sim: Simulator, loads: &mut L, sim_seconds: f64) -> f64 {
    // warm-up
    sim.advance(0.05 * sim_seconds, loads).expect("warm-up");
    let n = sim.string().n_segments();
    let mut walls = Vec::new();
    let mut contacts = 0usize;
    for _ in 0..REPEATS {
        let mut s = sim.clone();
        let mut l = loads.clone();
        contacts = 0;
        let t0 = Instant::now();
        s.simulate(sim_seconds, &mut l, |s| {
            contacts += (0..n).filter(|&i| s.string().contact_force(s.state(), i).normal > 0.0).count();
        })
        .expect("simulation");
        walls.push(t0.elapsed().as_secs_f64());
    }
    walls.sort_by(f64::total_cmp);
    let (best, median) = (walls[0], walls[REPEATS / 2]);
    println!(
        "{name:<36} segments {n:>4}  dt {:>9.3e} s  ω_max {:>9.3e} rad/s  sim {sim_seconds:>4.1} s  real-time factor best {:>8.1}×  median {:>8.1}×  contact samples {contacts}",
        sim.dt(),
        sim.plan().omega_max,
        sim_seconds / best,
        sim_seconds / median
    );
    sim_seconds / best
}

fn uniform(n: usize) -> Simulator {
    let e = Element::tube(ElementKind::DrillPipe, 10.0, 0.0635, 0.054, Material::steel()).unwrap();
    let top = EndBc {
        torsion: TorsionBc::Speed { speed: 2.0 * std::f64::consts::PI, stiffness: None, damping: None },
        ..EndBc::pinned_fixed()
    };
    let s = DrillString::builder().repeat(n, e).top(top).build().unwrap();
    let mut st = modal::static_equilibrium(&s).unwrap();
    st.set_spin_rate(2.0 * std::f64::consts::PI);
    let mut sim = Simulator::new(s, IntegrationParams { output_rate: 100.0, ..Default::default() }).unwrap();
    sim.set_state(st).unwrap();
    sim
}

fn main() {
    // lab rig: 80 rpm, imbalance on the coupling holder (wall contact), eq. 6.5–6.6 coupling
    let lab = spec(include_str!("../datasets/strings/lab_rig.toml")).build().unwrap();
    let holder = lab.elements().iter().position(|e| e.kind == ElementKind::DrillCollar).unwrap();
    let w = 80.0 * std::f64::consts::PI / 30.0;
    let mut st = modal::static_equilibrium(&lab).unwrap();
    st.set_spin_rate(w);
    let mut sim = Simulator::new(lab, IntegrationParams { output_rate: 1000.0, ..Default::default() }).unwrap();
    sim.set_state(st).unwrap();
    let mut imb = MassImbalance { segment: holder, mass_eccentricity: 2e-2, phase: 0.0 };
    measure("lab rig (80 rpm, imbalance)", sim, &mut imb, 10.0);

    // field string rotating at 60 rpm, BHA pushed against the wall by imbalance on the collars
    let field = spec(include_str!("../datasets/strings/ch5_field_string.toml")).build().unwrap();
    let first_collar = field.elements().iter().position(|e| e.kind == ElementKind::DrillCollar).unwrap();
    let w = 2.0 * std::f64::consts::PI;
    let mut st = modal::static_equilibrium(&field).unwrap();
    st.set_spin_rate(w);
    for i in first_collar..field.n_segments() {
        let c = field.segments()[i].clearance;
        *st.pos_mut(i, DOF_X) = c + 2e-3; // start in contact
    }
    let mut sim = Simulator::new(field, IntegrationParams { output_rate: 100.0, ..Default::default() }).unwrap();
    sim.set_state(st).unwrap();
    let mut imb = (
        MassImbalance { segment: first_collar + 6, mass_eccentricity: 5.0, phase: 0.0 },
        MassImbalance { segment: first_collar + 14, mass_eccentricity: 5.0, phase: 1.0 },
    );
    measure("field string (60 rpm, wall contact)", sim, &mut imb, 5.0);

    for n in [10usize, 50, 200] {
        measure(&format!("uniform string, {n} segments"), uniform(n), &mut (), 5.0);
    }
}
