//! Natural-frequency oracles P1–P5 from the linearised M, K, and one time-domain check.

use super::common::*;
use crate::physics::modal::{Family, natural_frequencies};
use crate::physics::*;
use std::f64::consts::PI;

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// P1/P5: 2000 m of 5-in pipe, fixed–free; axial f_n = (2n−1)c/(4L) with c = 5000 m/s (f1 = 0.625 Hz),
/// torsional with c = √(G/ρ). 20 segments: modes 1–3 within 2 %; error decreases with refinement.
#[test]
fn p1_p5_fixed_free_bar_axial_and_torsional_converge() {
    let l = 2000.0;
    let c_ax = 5000.0;
    let c_to = (77e9f64 / 8000.0).sqrt();
    let mut prev_err = [f64::INFINITY; 2];
    for &n in &[10usize, 20, 40] {
        let s = uniform_pipe(l, n);
        let fa = natural_frequencies(&s, Family::Axial).unwrap();
        let ft = natural_frequencies(&s, Family::Torsional).unwrap();
        let mut worst = [0.0f64; 2];
        for k in 1..=3 {
            let ea = (2 * k - 1) as f64 * c_ax / (4.0 * l);
            let et = (2 * k - 1) as f64 * c_to / (4.0 * l);
            worst[0] = worst[0].max(rel(fa[k - 1], ea));
            worst[1] = worst[1].max(rel(ft[k - 1], et));
        }
        if n >= 20 {
            assert!(worst[0] < 0.02 && worst[1] < 0.02, "n={n}: axial err {} torsional err {}", worst[0], worst[1]);
        }
        assert!(worst[0] < prev_err[0] && worst[1] < prev_err[1], "no convergence at n={n}");
        prev_err = worst;
    }
    let s = uniform_pipe(l, 40);
    let f1 = natural_frequencies(&s, Family::Axial).unwrap()[0];
    assert!(rel(f1, 0.625) < 0.002, "f1 = {f1}");
}

/// P2: torsional shaft (5000 ft pipe, J = 9.4e-4 ft⁴, G = 1.728e9 lb/ft², ρ = 15.22 slug/ft³) with tip
/// inertia 29.3 slug·ft²: ω1 = 2.424, ω2 = 7.938 rad/s.
#[test]
fn p2_torsional_shaft_with_tip_inertia() {
    let ft: f64 = 0.3048;
    let len = 5000.0 * ft;
    let j = 9.4e-4 * ft.powi(4);
    let g = 1.728e9 * 47.880_258_98;
    let rho = 15.22 * 515.378_818;
    let tip = 29.3 * 1.355_817_948;
    let mat = Material { youngs_modulus: 2.6 * g, shear_modulus: g, density: rho };
    let r = (2.0 * j / PI).powf(0.25); // solid section with polar moment J
    let n = 60;
    let pipe = Element::tube(ElementKind::DrillPipe, len / n as f64, r, 0.0, mat).unwrap();
    let c = pipe.compliance;
    let bit = Element::tube(ElementKind::Bit, 0.01, r, 0.0, mat)
        .unwrap()
        .with_inertia(tip, 1.0)
        .with_compliance(Compliances { torsional: 1e-12, ..c });
    let s =
        DrillString::builder().repeat(n, pipe).element(bit).top(EndBc::pinned_fixed()).gravity(0.0).build().unwrap();
    let f = natural_frequencies(&s, Family::Torsional).unwrap();
    let w: Vec<f64> = f.iter().map(|x| 2.0 * PI * x).collect();
    assert!(rel(w[0], 2.424) < 0.005, "ω1 = {}", w[0]);
    assert!(rel(w[1], 7.938) < 0.005, "ω2 = {}", w[1]);
}

fn torsional_chain(inertia: &[f64], compliances: &[f64], top: Option<f64>) -> DrillString {
    let mut b = DrillString::builder().gravity(0.0).structural_damping(0.0);
    for (&j, &c) in inertia.iter().zip(compliances) {
        let e = Element::tube(ElementKind::DrillCollar, 1.0, 0.1, 0.0, Material::steel())
            .unwrap()
            .with_inertia(j, 1.0)
            .with_compliance(Compliances { axial: 1e-9, shear: 1e-9, bending: 1e-9, torsional: c });
        b = b.element(e);
    }
    let torsion = match top {
        Some(k) => TorsionBc::Spring { stiffness: Some(k), damping: None },
        None => TorsionBc::Free,
    };
    b.top(EndBc { lateral: LateralBc::Free, axial: AxialBc::Free, torsion }).build().unwrap()
}

/// P3: 3-DOF torsional chain, K = 1e3·[[1.9485, −0.9742, 0], [−0.9742, 1.9485, −0.9742], [0, −0.9742, 0.9742]],
/// I = diag(221.8703, 221.8703, 344.6975): 0.1298, 0.3882, 0.5907 Hz — via the generic eigen-solver and via
/// the string assembly (interface compliance (C_i + C_j)/2, top spring 974.3 N·m/rad).
#[test]
fn p3_three_dof_chain() {
    use nalgebra::{DMatrix, DVector};
    let k = DMatrix::from_row_slice(3, 3, &[1948.5, -974.2, 0.0, -974.2, 1948.5, -974.2, 0.0, -974.2, 974.2]);
    let m = DVector::from_vec(vec![221.8703, 221.8703, 344.6975]);
    let f = modal::frequencies_diag(&m, &k).unwrap();
    let expected = [0.1298, 0.3882, 0.5907];
    for (a, b) in f.iter().zip(expected) {
        assert!(rel(*a, b) < 1e-3, "{f:?}");
    }
    let f_full = modal::frequencies(&DMatrix::from_diagonal(&m), &k).unwrap();
    for (a, b) in f_full.iter().zip(expected) {
        assert!(rel(*a, b) < 1e-3, "{f_full:?}");
    }
    let a = 1.0 / 974.2;
    let s = torsional_chain(&[221.8703, 221.8703, 344.6975], &[a, 2.0 / 974.2 - a, a], Some(974.3));
    let f = natural_frequencies(&s, Family::Torsional).unwrap();
    for (a, b) in f.iter().zip(expected) {
        assert!(rel(*a, b) < 1e-3, "{f:?}");
    }
}

/// P4: Navarro-López 4-disk model, J = [930, 2782.25, 750, 471.9698] kg·m², k = [698.063, 1080, 907.48] N·m/rad:
/// free–free 0, 0.1365, 0.1790, 0.3168 Hz; top fixed 0.0638, 0.1662, 0.3167 Hz.
#[test]
fn p4_navarro_lopez_four_disks() {
    let j = [930.0, 2782.25, 750.0, 471.9698];
    let k = [698.063, 1080.0, 907.48];
    // element compliances with (C_i + C_{i+1})/2 = 1/k_i
    let a = 2e-3;
    let c2 = 2.0 / k[0] - a;
    let c3 = 2.0 / k[1] - c2;
    let c4 = 2.0 / k[2] - c3;
    let free = torsional_chain(&j, &[a, c2, c3, c4], None);
    let f = natural_frequencies(&free, Family::Torsional).unwrap();
    assert!(f[0] < 1e-6, "rigid mode {}", f[0]);
    for (x, e) in f[1..].iter().zip([0.1365, 0.1790, 0.3168]) {
        assert!(rel(*x, e) < 2e-3, "{f:?}");
    }
    let fixed = torsional_chain(&j, &[a, c2, c3, c4], Some(1e10));
    let f = natural_frequencies(&fixed, Family::Torsional).unwrap();
    for (x, e) in f.iter().zip([0.0638, 0.1662, 0.3167]) {
        assert!(rel(*x, e) < 2e-3, "{f:?}");
    }
}

/// Time domain: free axial vibration of the 2000 m bar released from the unloaded shape under gravity;
/// the zero-crossing period of the tip displacement about its static value equals 1/f1 of the modal analysis
/// (and the analytic 1/0.625 s) within 1 %.
#[test]
fn axial_free_vibration_period_matches_modal_f1() {
    let n = 20;
    let e = Element::tube(ElementKind::DrillPipe, 100.0, 0.0635, 0.054, p5_steel()).unwrap();
    let s = DrillString::builder().repeat(n, e).top(EndBc::pinned_fixed()).structural_damping(0.0).build().unwrap();
    let f1 = natural_frequencies(&s, Family::Axial).unwrap()[0];
    let z_static = modal::static_equilibrium(&s).unwrap().pos(n - 1, DOF_Z);
    let params = IntegrationParams { output_rate: 200.0, ..Default::default() };
    let mut sim = Simulator::new(s, params).unwrap();
    let (mut t, mut x) = (Vec::new(), Vec::new());
    sim.simulate(16.5, &mut (), |s| {
        t.push(s.time());
        x.push(s.state().pos(n - 1, DOF_Z) - z_static);
    })
    .unwrap();
    let c = upward_crossings(&t, &x);
    assert!(c.len() >= 9, "{} crossings", c.len());
    let period = (c[c.len() - 1] - c[0]) / (c.len() - 1) as f64;
    assert!(rel(1.0 / period, f1) < 0.01, "time-domain f {} vs modal {f1}", 1.0 / period);
    assert!(rel(1.0 / period, 0.625) < 0.01, "time-domain f {}", 1.0 / period);
}

/// The automatic step respects the Verlet limit: ω_max ≥ the true highest frequency and h·ω_true_max ≤ 2·safety < 2.
#[test]
fn step_plan_is_below_stability_limit() {
    let s = uniform_pipe(100.0, 10);
    let plan = plan_step(&s, &IntegrationParams::default());
    let mut wmax: f64 = 0.0;
    for fam in [Family::Axial, Family::Torsional, Family::Lateral] {
        wmax = wmax.max(2.0 * PI * natural_frequencies(&s, fam).unwrap().last().copied().unwrap());
    }
    assert!(plan.omega_max >= wmax * 0.999, "bound {} < true {wmax}", plan.omega_max);
    assert!(plan.dt * wmax <= 2.0 * IntegrationParams::default().safety + 1e-9);
}

/// Tension stiffening: a 100 m taut pipe with negligible bending stiffness, pinned laterally at both ends, hung
/// from the top and pulled at the bottom by a dead load T (no gravity), has lateral frequencies n/(2L)·√(T/μ)
/// (taut string) within 1.5 % for modes 1–3, both from the prestressed linearisation and from a time-domain run
/// (zero-crossing period of mode 1). The load acts at the last segment's centre, so the tensioned length is L − l/2.
#[test]
fn taut_string_lateral_frequencies() {
    let n = 100;
    let l = 100.0;
    let mat = p5_steel();
    let e0 = Element::tube(ElementKind::DrillPipe, l / n as f64, 0.0635, 0.054, mat).unwrap();
    let c = Compliances { bending: 1e3, ..e0.compliance };
    let e = e0.clone().with_compliance(c);
    let bottom = EndBc {
        lateral: LateralBc::Pinned { stiffness: 1e8, damping: None },
        axial: AxialBc::Free,
        torsion: TorsionBc::Free,
    };
    let s = DrillString::builder()
        .repeat(n, e)
        .top(EndBc::pinned_fixed())
        .bottom(bottom)
        .gravity(0.0)
        .structural_damping(0.0)
        .build()
        .unwrap();
    let eps = 1e-4;
    let area = Section::hollow_circle(0.0635, 0.054).area;
    let pull = 200e9 * area * eps;
    let mut st = s.zero_state();
    for i in 0..n {
        *st.pos_mut(i, DOF_Z) = eps * s.segments()[i].depth;
    }
    let t_mid = s.interface_loads(&st, n / 2).unwrap().axial;
    assert!(rel(t_mid, pull) < 1e-9);
    let mu = 8000.0 * area;
    let f1 = (t_mid / mu).sqrt() / (2.0 * l);
    let f = modal::natural_frequencies_at(&s, Family::Lateral, &st).unwrap();
    for k in 1..=3 {
        assert!(rel(f[k - 1], k as f64 * f1) < 0.015, "mode {k}: {} vs {}", f[k - 1], k as f64 * f1);
    }
    // time domain: release from a small sine shape
    for i in 0..n {
        let x = s.segments()[i].depth / l;
        *st.pos_mut(i, DOF_X) = 1e-3 * (PI * x).sin();
        *st.pos_mut(i, DOF_TILT_X) = 1e-3 * PI / l * (PI * x).cos();
    }
    let mut sim = Simulator::new(s, IntegrationParams { output_rate: 100.0, ..Default::default() }).unwrap();
    sim.set_state(st).unwrap();
    let (mut t, mut x) = (Vec::new(), Vec::new());
    let mut load = LoadFn(move |_t: f64, _s: &StringState, f: &mut Forces| f.add_force(n - 1, [0.0, 0.0, pull]));
    sim.simulate(10.5, &mut load, |s| {
        t.push(s.time());
        x.push(s.state().pos(n / 2, DOF_X));
    })
    .unwrap();
    let cr = upward_crossings(&t, &x);
    let period = (cr[cr.len() - 1] - cr[0]) / (cr.len() - 1) as f64;
    assert!(rel(1.0 / period, f1) < 0.015, "time-domain {} vs {f1}", 1.0 / period);
}
