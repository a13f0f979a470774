//! Energy, action–reaction and momentum.

use crate::physics::*;

/// Static equilibrium plus a smooth (low-mode) perturbation in every DOF family.
fn excited_state(s: &DrillString) -> StringState {
    let mut st = modal::static_equilibrium(s).unwrap();
    let n = s.n_segments();
    let l = s.length();
    for i in 0..n {
        let zeta = s.segments()[i].depth / l;
        let shape = (std::f64::consts::PI * zeta).sin();
        *st.pos_mut(i, DOF_X) = 0.01 * shape;
        *st.pos_mut(i, DOF_TILT_X) = 0.01 * std::f64::consts::PI / l * (std::f64::consts::PI * zeta).cos();
        *st.vel_mut(i, DOF_Y) = 0.05 * shape;
        *st.pos_mut(i, DOF_Z) += 1e-4 * shape;
        *st.vel_mut(i, DOF_SPIN) = 0.5 * zeta;
    }
    st
}

fn pinned_string(zeta: f64, gravity: f64) -> DrillString {
    let e = Element::tube(ElementKind::DrillPipe, 10.0, 0.0635, 0.054, Material::steel()).unwrap();
    let end = EndBc::pinned_fixed();
    DrillString::builder().repeat(20, e).top(end).bottom(end).gravity(gravity).structural_damping(zeta).build().unwrap()
}

/// Undamped, frictionless free vibration about the static equilibrium: the total energy error stays within 0.5 %
/// of the vibration energy (E0 − E_static) over 20 s (Verlet: bounded, non-drifting error) and shows no secular
/// drift (last-quarter mean within 0.1 % of the first-quarter mean).
#[test]
fn undamped_energy_is_conserved() {
    let s = pinned_string(0.0, STANDARD_GRAVITY);
    let st = excited_state(&s);
    let params = IntegrationParams { output_rate: 100.0, gyroscopic: true, ..Default::default() };
    let mut sim = Simulator::new(s, params).unwrap();
    sim.set_state(st).unwrap();
    let e_static = sim.string().energy(&modal::static_equilibrium(sim.string()).unwrap()).total();
    let e0 = sim.energy().total();
    let mut es = Vec::new();
    sim.simulate(20.0, &mut (), |s| es.push(s.energy().total())).unwrap();
    let scale = e0 - e_static;
    assert!(scale > 0.0);
    let worst = es.iter().fold(0.0f64, |m, e| m.max((e - e0).abs())) / scale;
    assert!(worst < 5e-3, "max relative energy error {worst}");
    let q = es.len() / 4;
    let first: f64 = es[..q].iter().sum::<f64>() / q as f64;
    let last: f64 = es[es.len() - q..].iter().sum::<f64>() / q as f64;
    assert!((last - first).abs() / scale < 1e-3, "drift {}", (last - first) / scale);
}

/// With structural damping, wall contact with friction and fluid damping, energy never increases
/// (checked every 10 ms, tolerance 1e-6 of the initial energy for the integrator's bounded oscillation).
#[test]
fn dissipative_energy_never_increases() {
    let e = Element::tube(ElementKind::DrillPipe, 10.0, 0.0635, 0.054, Material::steel()).unwrap();
    let well = Wellbore {
        radius: 0.0635 + 0.006,
        contact: ContactParams {
            stiffness: 1e6,
            damping: 500.0,
            friction: StribeckFriction { breakaway_velocity: 0.05, ..Default::default() },
        },
    };
    let fluid = FluidModel { axial_drag: false, buoyancy: true, ..FluidModel::new(1200.0, 5.0, 1.0, 0.8) };
    let s = DrillString::builder()
        .repeat(12, e)
        .top(EndBc::pinned_fixed())
        .bottom(EndBc::pinned_fixed())
        .well(well)
        .fluid(fluid)
        .structural_damping(0.05)
        .build()
        .unwrap();
    let mut st = excited_state(&s);
    for i in 0..s.n_segments() {
        *st.vel_mut(i, DOF_X) = 0.3;
        *st.vel_mut(i, DOF_SPIN) = 5.0;
    }
    let mut sim = Simulator::new(s, IntegrationParams { output_rate: 100.0, ..Default::default() }).unwrap();
    sim.set_state(st).unwrap();
    let e0 = sim.energy().total();
    let mut prev = e0;
    let mut contacts = 0usize;
    let mut worst = f64::NEG_INFINITY;
    sim.simulate(5.0, &mut (), |s| {
        let e = s.energy().total();
        worst = worst.max(e - prev);
        prev = e;
        contacts +=
            (0..s.string().n_segments()).filter(|&i| s.string().contact_force(s.state(), i).normal > 0.0).count();
    })
    .unwrap();
    assert!(contacts > 0, "the test must reach the wall");
    assert!(worst <= 1e-6 * e0.abs(), "energy rose by {worst} J (E0 = {e0})");
    assert!(prev < 0.5 * e0, "energy should decay: {prev} vs {e0}");
}

/// Action and reaction: internal spring/damper forces of a free–free string sum to zero force, zero axial torque
/// and zero (linearised) moment about the y axis, for an arbitrary state; momentum of a free string is conserved.
#[test]
fn action_reaction_and_momentum() {
    let e = Element::tube(ElementKind::DrillPipe, 5.0, 0.0635, 0.054, Material::steel()).unwrap();
    let c = Element::tube(ElementKind::DrillCollar, 3.0, 0.0857, 0.0357, Material::steel()).unwrap();
    let s = DrillString::builder()
        .repeat(6, e)
        .repeat(3, c)
        .top(EndBc::free())
        .bottom(EndBc::free())
        .gravity(0.0)
        .structural_damping(0.05)
        .build()
        .unwrap();
    let mut st = s.zero_state();
    let mut seed = 12345u64;
    let mut rnd = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
    };
    for k in 0..st.q.len() {
        st.q[k] = 1e-3 * rnd();
        st.v[k] = 1e-2 * rnd();
    }
    let mut f = vec![0.0; st.q.len()];
    s.accumulate_forces(0.0, &st.q, &st.v, true, &mut f);
    let n = s.n_segments();
    let sum = |dof: usize| (0..n).map(|i| f[6 * i + dof]).sum::<f64>();
    let scale = f.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    for dof in [DOF_X, DOF_Y, DOF_Z, DOF_SPIN] {
        assert!(sum(dof).abs() < 1e-9 * scale, "dof {dof}: {}", sum(dof));
    }
    // linearised moment about +y through the top: Σ (Q_θx + depth·F_x), for a state with zero tilts (the
    // second-order tension moments −T·(l/2)·θ then vanish) and without gyroscopic moments
    let mut st0 = st.clone();
    for i in 0..n {
        *st0.pos_mut(i, DOF_TILT_X) = 0.0;
        *st0.pos_mut(i, DOF_TILT_Y) = 0.0;
    }
    let mut f2 = vec![0.0; st.q.len()];
    s.accumulate_forces(0.0, &st0.q, &st0.v, false, &mut f2);
    let my: f64 = (0..n).map(|i| f2[6 * i + DOF_TILT_X] + s.segments()[i].depth * f2[6 * i + DOF_X]).sum();
    assert!(my.abs() < 1e-9 * scale * s.length(), "moment {my}");
    // Each interface load acts equal and opposite (`InterfaceLoads`: what the part below exerts on the
    // part above), so with no gravity, wall, fluid or boundary springs the generalised force on segment i
    // in x, y, z and spin is the load of the interface below it minus that of the interface above it:
    // f_i = L_{i+1} − L_i, with L_0 = L_n = 0 at the free ends. Tilt DOFs are left out: they also carry
    // the lever arms and the P-delta terms. The two sides are computed by different code paths
    // (`accumulate_forces` vs `interface_loads`), so a sign or a missing damper part fails here.
    let loads: Vec<InterfaceLoads> = (0..=n)
        .map(|i| if i == 0 || i == n { InterfaceLoads::default() } else { s.interface_loads(&st, i).unwrap() })
        .collect();
    let parts = |l: &InterfaceLoads| [l.shear_x, l.shear_y, l.axial, l.torque];
    for i in 0..n {
        let (above, below) = (parts(&loads[i]), parts(&loads[i + 1]));
        for (k, dof) in [DOF_X, DOF_Y, DOF_Z, DOF_SPIN].into_iter().enumerate() {
            let want = below[k] - above[k];
            assert!(
                (f[6 * i + dof] - want).abs() < 1e-9 * scale,
                "segment {i} dof {dof}: {} vs {want}",
                f[6 * i + dof]
            );
        }
    }
    assert!(loads[1..n].iter().any(|l| l.axial.abs() > 1e-3 * scale && l.torque.abs() > 0.0), "a state with loads");

    let p = |st: &StringState, dof: usize| -> f64 {
        (0..n)
            .map(|i| {
                let sg = &s.segments()[i];
                let m = if dof == DOF_SPIN { sg.polar_inertia } else { sg.mass };
                m * st.vel(i, dof)
            })
            .sum()
    };
    let p0 = [p(&st, DOF_X), p(&st, DOF_Z), p(&st, DOF_SPIN)];
    let mut sim = Simulator::new(s.clone(), IntegrationParams { gyroscopic: false, ..Default::default() }).unwrap();
    sim.set_state(st).unwrap();
    sim.advance(1.0, &mut ()).unwrap();
    let p1 = [p(sim.state(), DOF_X), p(sim.state(), DOF_Z), p(sim.state(), DOF_SPIN)];
    for k in 0..3 {
        assert!((p1[k] - p0[k]).abs() < 1e-9 * (1.0 + p0[k].abs()), "momentum {k}: {} → {}", p0[k], p1[k]);
    }
}

/// A blow-up (here: an absurd fixed step beyond the stability limit) is reported as a PhysicsError, not data.
#[test]
fn divergence_is_reported() {
    let s = pinned_string(0.0, STANDARD_GRAVITY);
    let st = excited_state(&s);
    let params = IntegrationParams { fixed_step: Some(0.01), output_rate: 100.0, ..Default::default() };
    let mut sim = Simulator::new(s, params).unwrap();
    sim.set_state(st).unwrap();
    let err = sim.simulate(20.0, &mut (), |_| {}).unwrap_err();
    assert!(matches!(err, PhysicsError::Diverged { .. } | PhysicsError::NonFinite { .. }), "{err}");
}

/// The flexible coupling (eq. 6.5–6.6, nonlinear torque and twist-dependent shortening) is conservative: the lab rig
/// without damping, twisted by 1.2 rad across the coupling and released, keeps its energy within 0.5 % at
/// safety 0.25, and the error shrinks when the step is halved (the |θ| kink of the shortening law at zero twist
/// and the axial transient it launches make the error larger than for smooth problems at the default step).
#[test]
fn flexible_coupling_is_conservative() {
    let run = |safety: f64| -> f64 {
        let text = std::fs::read_to_string(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/strings/lab_rig.toml"),
        )
        .unwrap();
        let mut spec: StringSpec = toml::from_str(&text).unwrap();
        spec.structural_damping_ratio = Some(0.0);
        spec.top.torsion = TorsionKind::Fixed;
        spec.top.speed_rpm = None;
        spec.top.axial_damping = Some(0.0);
        spec.top.lateral_damping = Some(0.0);
        spec.top.torsion_damping = Some(0.0);
        spec.bottom.axial_damping = Some(0.0);
        spec.bottom.lateral_damping = Some(0.0);
        spec.well = None;
        // The soft elastomer body (E = 10 MPa) this tolerance was set for: a stiffer body makes the
        // axial transient launched by the shortening kink stiffer, which the 0.5 % bound does not cover.
        let body = spec.materials.get_mut("coupling").unwrap();
        body.youngs_modulus = 1.0e7;
        body.shear_modulus = 3.5e6;
        let s = spec.build().unwrap();
        let k = s.elements().iter().position(|e| e.kind == ElementKind::FlexibleCoupling).unwrap();
        let mut st = modal::static_equilibrium(&s).unwrap();
        for i in k + 1..s.n_segments() {
            *st.pos_mut(i, DOF_SPIN) = 1.2;
        }
        let mut sim =
            Simulator::new(s, IntegrationParams { output_rate: 200.0, safety, ..Default::default() }).unwrap();
        sim.set_state(st).unwrap();
        let e_static = sim.string().energy(&modal::static_equilibrium(sim.string()).unwrap()).total();
        let e0 = sim.energy().total();
        let scale = e0 - e_static;
        assert!(scale > 0.0);
        let mut worst = 0.0f64;
        let mut twist_min = f64::INFINITY;
        sim.simulate(3.0, &mut (), |s| {
            worst = worst.max((s.energy().total() - e0).abs());
            twist_min = twist_min.min(s.state().pos(k + 1, DOF_SPIN) - s.state().pos(k, DOF_SPIN));
        })
        .unwrap();
        assert!(twist_min < 0.0, "the coupling should oscillate through zero twist");
        worst / scale
    };
    let (coarse, fine) = (run(0.5), run(0.25));
    assert!(fine < 5e-3, "energy error {fine}");
    assert!(fine < 0.6 * coarse, "no convergence: {coarse} → {fine}");
}

/// `ExternalLoads::apply` is called once per step (one force evaluation) and `accept` once per completed step,
/// with the completed state's time.
#[test]
fn external_loads_hooks_are_called_per_step() {
    struct Counter {
        applied: usize,
        accepted: usize,
        last_t: f64,
    }
    impl ExternalLoads for Counter {
        fn apply(&mut self, _t: f64, _s: &StringState, f: &mut Forces) {
            self.applied += 1;
            f.add_torque(0, 1.0);
        }
        fn accept(&mut self, s: &StringState) {
            self.accepted += 1;
            self.last_t = s.t;
        }
    }
    let s = pinned_string(0.02, STANDARD_GRAVITY);
    let mut sim = Simulator::new(s, IntegrationParams::default()).unwrap();
    let mut c = Counter { applied: 0, accepted: 0, last_t: 0.0 };
    for _ in 0..10 {
        sim.step(&mut c).unwrap();
    }
    assert_eq!(c.accepted, 10);
    assert_eq!(c.applied, 11); // one initial evaluation + one per step
    assert!((c.last_t - 10.0 * sim.dt()).abs() < 1e-12);
}
