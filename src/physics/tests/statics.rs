//! Static oracles: three-point bending (P7, eq. 4.5) and hanging-string tension = buoyed weight below.

use crate::physics::*;

fn simply_supported_beam(n: usize, pin: f64) -> (DrillString, f64) {
    let l = 10.0;
    let r = 0.05;
    let e = Element::tube(ElementKind::DrillCollar, l / n as f64, r, 0.0, Material::steel()).unwrap();
    let ei = 200e9 * std::f64::consts::PI * r.powi(4) / 4.0;
    let end = EndBc {
        lateral: LateralBc::Pinned { stiffness: pin, damping: None },
        axial: AxialBc::Spring { stiffness: None, damping: None },
        torsion: TorsionBc::Spring { stiffness: None, damping: None },
    };
    // constant lateral (fluid-like) damping so that the dynamic settle converges quickly; no buoyancy, no drag
    let damping = FluidModel {
        lateral_damping: LateralDampingModel::Constant,
        constant_damping_ratio: 0.001,
        damping_per_element: true,
        axial_drag: false,
        buoyancy: false,
        ..FluidModel::new(0.0, 0.0, 0.0, 0.0)
    };
    // roller at the bottom (axially free) so that no membrane tension develops
    let bottom = EndBc { axial: AxialBc::Free, ..end };
    let s = DrillString::builder()
        .repeat(n, e)
        .top(end)
        .bottom(bottom)
        .gravity(0.0)
        .structural_damping(0.05)
        .fluid(damping)
        .build()
        .unwrap();
    (s, ei)
}

/// P7: midspan deflection of a simply supported 10 m beam under a midspan load equals PL³/48EI within 1 %
/// (static solve of the assembled K), and the time-domain force law settles to the same deflection.
#[test]
fn p7_three_point_bending() {
    let n = 21;
    let p = 1000.0;
    let (s, ei) = simply_supported_beam(n, 1e9);
    let expected = p * 10f64.powi(3) / (48.0 * ei);
    let mut fx = vec![0.0; n];
    fx[n / 2] = p;
    let lat = modal::lateral_static_deflection(&s, &fx).unwrap();
    let mid = lat[n / 2].0;
    assert!((mid - expected).abs() / expected < 0.01, "static {mid} vs {expected}");

    // dynamic settle with the simulator's force law
    let params = IntegrationParams { output_rate: 100.0, ..Default::default() };
    let mut sim = Simulator::new(s, params).unwrap();
    let mut st = sim.state().clone();
    modal::set_lateral(&mut st, &lat.iter().map(|&(x, t)| (0.9 * x, 0.9 * t)).collect::<Vec<_>>());
    sim.set_state(st).unwrap();
    let mut load = LoadFn(move |_t: f64, _s: &StringState, f: &mut Forces| f.add_force(n / 2, [p, 0.0, 0.0]));
    sim.advance(1.5, &mut load).unwrap();
    let x = sim.state().pos(n / 2, DOF_X);
    assert!((x - expected).abs() / expected < 0.01, "settled {x} vs {expected}");
}

/// A string hanging from the top in drilling fluid: the axial force at every interface equals the buoyed weight
/// of everything below it (static solve), and the equilibrium is an equilibrium of the time-domain force law.
#[test]
fn hanging_string_tension_equals_buoyed_weight_below() {
    let pipe = Element::tube(ElementKind::DrillPipe, 9.5, 0.0635, 0.054, Material::steel()).unwrap();
    let collar = Element::tube(ElementKind::DrillCollar, 9.0, 0.0857, 0.0357, Material::steel()).unwrap();
    let fluid = FluidModel {
        axial_drag: false,
        lateral_damping: LateralDampingModel::None,
        ..FluidModel::new(1300.0, 0.0, 0.0, 0.0)
    };
    let s = DrillString::builder()
        .repeat(30, pipe)
        .repeat(6, collar)
        .top(EndBc::pinned_fixed())
        .bottom(EndBc::free())
        .fluid(fluid)
        .build()
        .unwrap();
    let st = modal::static_equilibrium(&s).unwrap();
    let g = STANDARD_GRAVITY;
    let n = s.n_segments();
    for i in 0..n {
        let below: f64 = s.elements()[i..].iter().map(|e| (e.mass - 1300.0 * e.displaced_volume) * g).sum();
        let t = s.interface_loads(&st, i).unwrap().axial;
        assert!((t - below).abs() < 1e-6 * below.max(1.0), "interface {i}: {t} vs {below}");
    }
    assert!(s.interface_loads(&st, n).unwrap().axial.abs() < 1e-9);
    // the dynamic force law is in equilibrium there: after 0.5 s the hook load is unchanged
    let mut sim = Simulator::new(s, IntegrationParams::default()).unwrap();
    sim.set_state(st.clone()).unwrap();
    let hook0 = sim.interface_loads(0).unwrap().axial;
    sim.advance(0.5, &mut ()).unwrap();
    let hook = sim.interface_loads(0).unwrap().axial;
    assert!((hook - hook0).abs() < 1e-6 * hook0, "{hook} vs {hook0}");
    let max_v = sim.state().v.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(max_v < 1e-6, "drift {max_v}");
}

/// Eq. 3.6 lateral damping acts per metre: a 20 m tube split into 2 or 8 elements carries the same
/// total damping coefficient, ζ·C_c(l_ref)·L/l_ref with C_c(l_ref) = 2√(192·EI/l_ref³ · ρA·l_ref) of the
/// fluid's 10 m repeating unit (§3.2.1.2). With `damping_per_element` each element takes its own
/// C_c (∝ 1/l), so the total grows fourfold when the element count doubles.
#[test]
fn fluid_damping_per_metre_does_not_depend_on_the_mesh() {
    let (ro, ri, total): (f64, f64, f64) = (0.0635, 0.054, 20.0);
    let steel = Material::steel();
    let area = std::f64::consts::PI * (ro * ro - ri * ri);
    let ei = steel.youngs_modulus * std::f64::consts::PI * (ro.powi(4) - ri.powi(4)) / 4.0;
    let l_ref: f64 = 10.0;
    let c_ref = 2.0 * (192.0 * ei / l_ref.powi(3) * steel.density * area * l_ref).sqrt();
    let expected = c_ref * total / l_ref;
    let sum = |n: usize, per_element: bool| {
        let e = Element::tube(ElementKind::DrillPipe, total / n as f64, ro, ri, steel).unwrap();
        let fluid = FluidModel { damping_per_element: per_element, ..FluidModel::new(1200.0, 5.0, 0.5, 0.8) };
        let s = DrillString::builder().repeat(n, e).fluid(fluid).build().unwrap();
        s.segments().iter().map(|g| g.critical_lateral_damping).sum::<f64>()
    };
    for n in [2, 8] {
        let c = sum(n, false);
        assert!((c - expected).abs() / expected < 1e-9, "{n} elements: {c} vs {expected}");
    }
    let (c2, c4) = (sum(2, true), sum(4, true));
    assert!((c4 / c2 - 4.0).abs() < 1e-9, "per element: {c2} → {c4}");
}
