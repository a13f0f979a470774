//! Inclined hole: the string settles onto the low side, and off-bottom torsional stick-slip from wall friction
//! follows the single-DOF closed form and REFERENCE.md P6 (Aarsnes & Shor 2018).
//!
//! Wall climb. A segment lying on the wall of a hole of radial clearance c with a tangential friction force F_t
//! rolls up the wall (no slip at the contact) until gravity balances it: at angle ψ from the low side the wall
//! carries the whole lateral weight W, split into N = W cos ψ and F_t = W sin ψ. Slip needs F_t = μN, so the
//! friction torque at breakaway is T_s = r_c·W·sin(atan μ_s) and while sliding T_c = r_c·W·sin(atan μ_k), i.e.
//! N drops by the factor 1/√(1+μ²) (−4.2 % at μ = 0.3, −1.9 % at μ = 0.2). P6 as stated (friction per metre
//! g sin(inc) ρ A r μ) ignores this; the tests use the climb-corrected torques as the oracle and report the
//! deviation from the uncorrected P6 values.

use std::f64::consts::PI;

use crate::physics::*;

fn steel() -> Material {
    Material { youngs_modulus: 200e9, shear_modulus: 77e9, density: 8000.0 }
}

/// Lateral (mud-like) damping only: constant ratio of each segment's own critical lateral damping, no
/// buoyancy, no drag.
fn lateral_damping(ratio: f64) -> FluidModel {
    FluidModel {
        lateral_damping: LateralDampingModel::Constant,
        constant_damping_ratio: ratio,
        axial_drag: false,
        buoyancy: false,
        damping_per_element: true,
        ..FluidModel::new(0.0, 0.0, 0.0, 0.0)
    }
}

/// The P6 cases' common setup: speed-driven top, the wall, heavy lateral damping, the hole's
/// inclination, no structural damping.
fn off_bottom(elements: DrillStringBuilder, top: EndBc, friction: StribeckFriction, inc: f64) -> DrillString {
    elements
        .top(top)
        .well(well(friction))
        .fluid(lateral_damping(1.0))
        .inclination(inc)
        .structural_damping(0.0)
        .build()
        .unwrap()
}

fn well(friction: StribeckFriction) -> Wellbore {
    Wellbore { radius: 0.108, contact: ContactParams { stiffness: 1e7, damping: 2e4, friction } }
}

/// 20 × 9.5 m of 5-in pipe in a 30° hole, top hung axially (lateral free), no torsion input: dropped from the hole
/// axis it lies on the low side with the wall carrying each segment's net_weight·sin(inc) and the axial tension
/// carrying the weight below times cos(inc) (static solve exactly, time domain within 1 %).
#[test]
fn inclined_string_settles_onto_the_low_side() {
    let inc = 30f64.to_radians();
    let pipe = Element::tube(ElementKind::DrillPipe, 9.5, 0.0635, 0.054, steel()).unwrap();
    let n = 20;
    let top = EndBc {
        lateral: LateralBc::Free,
        axial: AxialBc::Spring { stiffness: None, damping: None },
        torsion: TorsionBc::Spring { stiffness: None, damping: None },
    };
    let s = DrillString::builder()
        .repeat(n, pipe.clone())
        .top(top)
        .well(well(StribeckFriction::default()))
        .fluid(lateral_damping(1.0))
        .inclination(inc)
        .build()
        .unwrap();
    assert_eq!(s.inclination(), inc);
    // independent weights: m g from the element, split by the inclination
    let w = pipe.mass * STANDARD_GRAVITY;
    let st = modal::static_equilibrium(&s).unwrap();
    for i in 0..n {
        let below = (n - i) as f64 * w * inc.cos();
        let t = s.interface_loads(&st, i).unwrap().axial;
        assert!((t - below).abs() < 1e-6 * below, "static tension at interface {i}: {t} vs {below}");
    }
    let mut sim = Simulator::new(s, IntegrationParams { output_rate: 100.0, ..Default::default() }).unwrap();
    sim.set_state(st).unwrap();
    sim.advance(3.0, &mut ()).unwrap();
    let (string, state) = (sim.string(), sim.state());
    let mut total = 0.0;
    for i in 0..n {
        let c = string.contact_force(state, i);
        let x = state.pos(i, DOF_X);
        assert!(x > string.segments()[i].clearance, "segment {i} not on the low side: x = {x}");
        assert!(state.pos(i, DOF_Y).abs() < 1e-3 * x, "segment {i} off the low side line");
        assert!((c.normal - w * inc.sin()).abs() < 0.01 * w * inc.sin(), "segment {i}: N = {}", c.normal);
        total += c.normal;
    }
    let expected = n as f64 * w * inc.sin();
    assert!((total - expected).abs() < 0.01 * expected, "ΣN = {total} vs {expected}");
    for i in 0..n {
        let below = (n - i) as f64 * w * inc.cos();
        let t = sim.interface_loads(i).unwrap().axial;
        assert!((t - below).abs() < 0.01 * below, "settled tension at interface {i}: {t} vs {below}");
    }
}

/// Measured stick-slip cycle: period (mean time between slip onsets), top-torque extremes over whole cycles, and
/// the range of the summed wall normal force of the rubbing segments.
struct Cycle {
    period: f64,
    max_torque: f64,
    min_torque: f64,
    normal_range: (f64, f64),
    mean_torque: f64,
    /// (t, top torque) samples of the whole run (s, N·m).
    torque: Vec<(f64, f64)>,
}

/// Run `s` (top speed-driven) from its axial equilibrium lying on the low side, at rest, for `t_end` s, and measure
/// after `t_skip` s. Slip onsets: spin rate of `watch` crossing ω_TD/2 upward after it has nearly stopped. `params` as in [`plain_law`] or the
/// simulator's defaults.
fn run(
    s: DrillString,
    rubbing: &[usize],
    watch: usize,
    omega_td: f64,
    (t_end, t_skip): (f64, f64),
    params: IntegrationParams,
) -> Cycle {
    let n = s.n_segments();
    let mut st = modal::static_equilibrium(&s).unwrap();
    let k_c = s.well().unwrap().contact.stiffness;
    let on_wall = |i: usize| s.segments()[i].clearance + s.segments()[i].lateral_weight / k_c;
    let x_first = on_wall(rubbing[0]);
    for i in 0..n {
        // segments above the rubbing ones (case A) on the line from the top pin to the first rubbing segment
        *st.pos_mut(i, DOF_X) =
            if i < rubbing[0] { x_first * (i as f64 + 0.5) / rubbing[0] as f64 } else { on_wall(i) };
    }
    let mut sim = Simulator::new(s, params).unwrap();
    sim.set_state(st).unwrap();
    let (mut t, mut tq, mut wb, mut nsum) = (vec![], vec![], vec![], vec![]);
    sim.simulate(t_end, &mut (), |s| {
        t.push(s.time());
        // the driver is the upper side of interface 0: the torque it transmits down the string is −torque
        tq.push(-s.interface_loads(0).unwrap().torque);
        wb.push(s.state().vel(watch, DOF_SPIN));
        nsum.push(rubbing.iter().map(|&i| s.string().contact_force(s.state(), i).normal).sum::<f64>());
    })
    .unwrap();
    // An onset re-arms only once the watched segment has nearly stopped (below ω_TD/10), so the torsional
    // ripple of a decelerating slip that dips under ω_TD/2 and back is not a second onset.
    let mut on: Vec<usize> = Vec::new();
    let mut armed = false;
    for i in 1..t.len() {
        armed |= wb[i] < 0.1 * omega_td;
        if armed && t[i] > t_skip && wb[i - 1] < 0.5 * omega_td && wb[i] >= 0.5 * omega_td {
            on.push(i);
            armed = false;
        }
    }
    let (a, b) = if on.len() >= 2 {
        (on[0], on[on.len() - 1])
    } else {
        (t.iter().position(|&x| x > t_skip).unwrap(), t.len() - 1)
    };
    let range = |x: &[f64]| x.iter().fold((f64::MAX, f64::MIN), |(l, h), &v| (l.min(v), h.max(v)));
    let (min_torque, max_torque) = range(&tq[a..b]);
    Cycle {
        period: if on.len() >= 2 { (t[b] - t[a]) / (on.len() - 1) as f64 } else { f64::NAN },
        max_torque,
        min_torque,
        normal_range: range(&nsum[a..b]),
        mean_torque: tq[a..b].iter().sum::<f64>() / (b - a) as f64,
        torque: t.iter().copied().zip(tq.iter().copied()).collect(),
    }
}

/// The reference numerics: the plain friction law at a fixed step of 5 µs, stable for the friction slope and
/// free of any step-dependent treatment of it.
fn plain_law() -> IntegrationParams {
    IntegrationParams { output_rate: 200.0, fixed_step: Some(5e-6), implicit_friction: false, ..Default::default() }
}

/// The simulator's defaults: the automatic step (0.11 ms here) with the capped friction of
/// [`crate::physics::ContactParams::evaluate_implicit`].
fn automatic() -> IntegrationParams {
    IntegrationParams { output_rate: 200.0, ..Default::default() }
}

/// The automatic step with the true stick state of [`crate::physics::ContactParams::evaluate_stick`]
/// (`stick_friction`, off by default).
fn automatic_stick() -> IntegrationParams {
    IntegrationParams { output_rate: 200.0, stick_friction: true, ..Default::default() }
}

/// The friction law's true static peak max_v F(1, v): with v_St = √2·v_brk (eq. 6.2) the Stribeck term peaks at
/// v_brk at exactly F_brk − F_C, where tanh(v_brk/v_Coul) = tanh 10 falls short of 1 by 4e-9, so the peak is μ_s
/// to 1e-8 (computed, not assumed).
fn peak_coefficient(f: &StribeckFriction) -> f64 {
    (1..=40_000).map(|i| f.force(1.0, i as f64 * f.breakaway_velocity / 10_000.0)).fold(0.0, f64::max)
}

/// Wall friction of the tests: μ_s 0.3, μ_k 0.2 (f_rat = 2/3), v_brk = 1 mm/s.
fn p6_friction() -> StribeckFriction {
    StribeckFriction { static_coefficient: 0.3, kinetic_coefficient: 0.2, breakaway_velocity: 1e-3, viscous: 0.0 }
}

/// P6, case A (lumped, exact oracle): 1000 m of nearly massless 5-in pipe (10 × 100 m, mass 1/1000 of steel, so it
/// stays straight off the wall and carries no friction) above a 45 m BHA (5 × 9 m collars 6.75 × 2.8125 in,
/// stabilised contact radius 0.105 m, 3 mm clearance in an 8.5-in hole) lying on the low side of a 30° hole,
/// top driven at ω_TD = 0.3 rad/s through the default half-element spring, bit off bottom (no bit torque, no WOB).
///
/// Single DOF: k = series stiffness of the top spring and the pipe interfaces down to the BHA, J = BHA polar
/// inertia + ⅓ of the pipe's, T_s = r_c W sin(atan μ_peak), T_c = r_c W sin(atan μ_k) with W = Σ net_weight·sin(inc)
/// of the BHA (module doc). Expected: [`crate::scenario::single_dof_stick_slip`] and the P6 low-speed forms
/// Δτ = 2T_s(1 − f_rat), min = T_s(1 − 2(1 − f_rat)), period = Δτ/(k ω_TD) + π/ω_n.
///
/// Numerics: the reference run uses the plain law at 5 µs ([`plain_law`]); the simulator's defaults
/// ([`automatic`]) must give the same swing and peak within 3 % and the period within 6 % (an integrator allowance:
/// the default cap creeps while stuck); with the true stick state ([`automatic_stick`]) the automatic step is held to
/// the reference's 3 % on all four figures. The earlier damper form of the implicit friction,
/// g/(1 + g·h/m_eff), failed that: at the automatic step the BHA broke away at 0.21·W·r_c instead of 0.29 and
/// then slid steadily without stick-slip. The
/// regularised law creeps while "stuck" and breaks away on its rising branch: at v_brk 0.5 mm/s the breakaway
/// came early (swing −9 % against the climb-corrected oracle), at 2 mm/s the creep lengthened the period (+4 %);
/// the test runs at 1 mm/s (v_brk ≪ ω_TD·r_c = 31 mm/s) and holds all three figures within 3 %.
#[test]
fn p6_lumped_bha_on_the_wall() {
    let inc = 30f64.to_radians();
    let omega_td = 0.3;
    let friction = p6_friction();
    let pipe = Element::tube(ElementKind::DrillPipe, 100.0, 0.0635, 0.054, steel()).unwrap();
    let pipe = pipe.clone().with_mass(pipe.mass * 1e-3);
    let bha = Element::tube(ElementKind::DrillCollar, 9.0, 0.0857, 0.0357, steel()).unwrap().with_contact_radius(0.105);
    let top = EndBc {
        lateral: LateralBc::Pinned { stiffness: 1e8, damping: None },
        axial: AxialBc::Spring { stiffness: None, damping: None },
        torsion: TorsionBc::Speed { speed: omega_td, stiffness: None, damping: None },
    };
    let s = off_bottom(DrillString::builder().repeat(10, pipe).repeat(5, bha.clone()), top, friction, inc);
    let s_auto = s.clone();
    let s_stick = s.clone();
    let n = s.n_segments();
    let rubbing: Vec<usize> = (10..n).collect();
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
    // oracle inputs, from the elements (not the resolved segments) and the friction law
    let w = 5.0 * bha.mass * STANDARD_GRAVITY * inc.sin();
    let mu_peak = peak_coefficient(&friction);
    assert!((mu_peak - 0.3).abs() < 1e-6, "Stribeck peak {mu_peak}");
    let r = bha.contact_radius;
    let (ts, tc) = (r * w * mu_peak.atan().sin(), r * w * friction.kinetic_coefficient.atan().sin());
    let (ts_nominal, tc_nominal) = (r * w * mu_peak, r * w * friction.kinetic_coefficient);
    // k and J by hand from the dimensions (not from the assembly). Torsion: G = 77 GPa, ρ = 8000 kg/m³,
    // polar moments I_p = π/2·(r_o⁴ − r_i⁴): pipe r 0.0635/0.054 m, collar 0.0857/0.0357 m.
    // Compliance l/(G·I_p); the top spring defaults to 2/C of the top element (half a pipe), each
    // interface is half of each neighbour: ½C_pipe + 9·C_pipe + ½(C_pipe + C_collar) = 10·C_pipe + ½C_collar.
    // J: five 9 m collars ρ·l·I_p, plus ⅓ of the pipe's (its mass scaled 1e-3, inertia with it) for a
    // linear twist profile along a massless-in-the-limit shaft.
    let ip = |ro: f64, ri: f64| PI / 2.0 * (ro.powi(4) - ri.powi(4));
    let (ip_pipe, ip_collar) = (ip(0.0635, 0.054), ip(0.0857, 0.0357));
    let (c_pipe, c_collar) = (100.0 / (77e9 * ip_pipe), 9.0 / (77e9 * ip_collar));
    let k = 1.0 / (10.0 * c_pipe + 0.5 * c_collar);
    let j = 5.0 * 8000.0 * 9.0 * ip_collar + 1e-3 * 8000.0 * 1000.0 * ip_pipe / 3.0;
    // the assembly must agree with the hand values (else the oracle below is about another string)
    let k_asm = 1.0 / s.interfaces()[..=10].iter().map(|it| 1.0 / it.k_torsion).sum::<f64>();
    let j_asm = 5.0 * bha.polar_inertia + s.segments()[..10].iter().map(|g| g.polar_inertia).sum::<f64>() / 3.0;
    assert!(rel(k_asm, k) < 1e-9 && rel(j_asm, j) < 1e-9, "assembly k {k_asm} J {j_asm} vs hand k {k} J {j}");
    let wn = (k / j).sqrt();
    let exact = crate::scenario::single_dof_stick_slip(k, j, ts, tc, omega_td).unwrap();
    let f_rat = tc / ts;
    let p6_swing = 2.0 * ts * (1.0 - f_rat);
    let p6_min = ts * (1.0 - 2.0 * (1.0 - f_rat));
    let p6_period = p6_swing / k / omega_td + PI / wn;
    let nominal_swing = 2.0 * (ts_nominal - tc_nominal);

    let m = run(s, &rubbing, n - 1, omega_td, (22.0, 7.0), plain_law());
    let swing = m.max_torque - m.min_torque;
    eprintln!(
        "P6 case A: k {k:.1} N·m/rad, J {j:.2} kg·m², W {w:.0} N, T_s {ts:.1}, T_c {tc:.1} N·m (uncorrected {ts_nominal:.1}, \
         {tc_nominal:.1})\n  measured swing {swing:.1}, min {:.1}, max {:.1} N·m, period {:.4} s\n  exact swing {:.1}, \
         min {:.1}, max {:.1}, period {:.4}; P6 swing {p6_swing:.1}, min {p6_min:.1}, period {p6_period:.4}; \
         uncorrected P6 swing {nominal_swing:.1}\n  ΣN {:.0}..{:.0} N = {:.4}..{:.4} W",
        m.min_torque,
        m.max_torque,
        m.period,
        exact.max_torque - exact.min_torque,
        exact.min_torque,
        exact.max_torque,
        exact.period,
        m.normal_range.0,
        m.normal_range.1,
        m.normal_range.0 / w,
        m.normal_range.1 / w,
    );
    assert!(m.period.is_finite(), "no stick-slip cycles");
    // exact single-DOF oracle
    assert!(rel(swing, exact.max_torque - exact.min_torque) < 0.03, "swing vs exact");
    assert!(rel(m.min_torque, exact.min_torque) < 0.03, "min torque vs exact");
    assert!(rel(m.max_torque, exact.max_torque) < 0.03, "max torque vs exact");
    assert!(rel(m.period, exact.period) < 0.03, "period vs exact");
    // P6 low-speed forms
    assert!(rel(swing, p6_swing) < 0.03, "swing vs P6");
    assert!(rel(m.min_torque, p6_min) < 0.03, "min torque vs P6");
    assert!(rel(m.period, p6_period) < 0.03, "period vs P6");
    // the wall climb is real: N falls to ≈ W cos(atan μ_s) before breakaway (and the uncorrected P6 swing is high)
    let n_break = w * mu_peak.atan().cos();
    assert!(rel(m.normal_range.0, n_break) < 0.01, "min ΣN {} vs W cos ψ_s {n_break}", m.normal_range.0);
    assert!(m.normal_range.1 < 1.0 * w, "ΣN never above W");
    assert!(swing < nominal_swing, "uncorrected P6 overestimates the swing");
    // The simulator's own numerics keep the stick: the same cycle at the automatic step.
    let a = run(s_auto, &rubbing, n - 1, omega_td, (22.0, 7.0), automatic());
    eprintln!(
        "automatic step: swing {:.1}, min {:.1}, max {:.1} N·m, period {:.4} s",
        a.max_torque - a.min_torque,
        a.min_torque,
        a.max_torque,
        a.period
    );
    assert!(a.period.is_finite(), "no stick-slip cycles at the automatic step");
    assert!(rel(a.max_torque - a.min_torque, exact.max_torque - exact.min_torque) < 0.03, "automatic step: swing");
    assert!(rel(a.max_torque, exact.max_torque) < 0.03, "automatic step: max torque");
    // It creeps while stuck (the cap m_eff/h, not the law's slope, holds the stick: the contact point
    // slides at ≈ F·h/m_eff ≈ 0.6 mm/s under the holding force F ≈ μ_s·N), which shortens the period
    // (−5.0 % measured). The 6 % is that measurement plus a margin: an integrator allowance of the
    // default numerics, not a model tolerance. The stick run below removes the creep.
    assert!(rel(a.period, exact.period) < 0.06, "automatic step: period");
    // With the true stick state (issue #22 item 5) the stuck contact is held at rest exactly until the
    // load needs more than μ_s·N, so the automatic step integrates the same stick-slip model as the
    // reference run and is held to the same model tolerance, 3 % on the period as on the swing: what is
    // left is the model's own departure from the single-DOF oracle (the regularised law while sliding,
    // the wall climb and the distributed pipe inertia), not the integrator's.
    let k_run = run(s_stick, &rubbing, n - 1, omega_td, (22.0, 7.0), automatic_stick());
    eprintln!(
        "automatic step, true stick: swing {:.1}, min {:.1}, max {:.1} N·m, period {:.4} s ({:+.2} % vs exact)",
        k_run.max_torque - k_run.min_torque,
        k_run.min_torque,
        k_run.max_torque,
        k_run.period,
        100.0 * (k_run.period / exact.period - 1.0)
    );
    assert!(k_run.period.is_finite(), "no stick-slip cycles with the stick state");
    let k_swing = k_run.max_torque - k_run.min_torque;
    assert!(rel(k_swing, exact.max_torque - exact.min_torque) < 0.03, "stick state: swing");
    assert!(rel(k_run.max_torque, exact.max_torque) < 0.03, "stick state: max torque");
    assert!(rel(k_run.min_torque, exact.min_torque) < 0.03, "stick state: min torque");
    assert!(rel(k_run.period, exact.period) < 0.03, "stick state: period");
}

/// P6, case B (distributed, as P6 states it): 1000 m of 5-in pipe (20 × 50 m, contact radius 0.105 m, 3 mm
/// clearance) lying on the low side of a 30° hole over its whole length, top driven at ω_TD = 0.3 rad/s.
///
/// P6 gives τ_m = Σ μ_s N_i r_i, swing 2τ_m(1 − f_rat), minimum τ_m(1 − 2(1 − f_rat)): the lumped cycle with
/// T_s = τ_m, T_c = f_rat·τ_m, which assumes the whole string sticks and breaks away at once. Distributed
/// friction does not do that here: winding from rest, the twist front runs down with the upper string already
/// sliding (kinetic friction), so the top torque climbs to the kinetic total τ_k = Σ μ_k N_i r_i and stays near
/// it, with slip events that travel along the string (not periodic). The bounds that hold: the mean top torque is
/// τ_k (steady sliding, climb-corrected N as in the module doc, within 3 %); the top torque stays within the P6
/// band [τ_m(1 − 2(1 − f_rat)), τ_m]; the swing is below P6's (measured 37 % of it when this test was written, and
/// 19 % with the pipe in 40 × 25 m segments: the slip events are partly a lumping effect).
///
/// Wind-up from rest (derived): the torsional wave the top can launch, Z·ω_TD with Z = I_p√(Gρ) ≈ 300 N·m·s/rad,
/// is ≈ 90 N·m ≪ τ_k, so the wind-up is quasi-static. The upper string [0, x_f] slides with kinetic friction
/// f_k = τ_k/L per metre, so T(x) = f_k(x_f − x); the string below x_f has not moved, so the top has turned by
/// ∫₀^{x_f} T/GJ dx = f_k x_f²/(2GJ) = ω_TD·t. Hence T_top² = 2·GJ·f_k·ω_TD·t until the front reaches the bottom at
/// t* = τ_k L/(2GJ ω_TD) ≈ 5 s. The test fits T_top² over 0.5–3 s and checks the slope within 3 % (with f_s in
/// place of f_k it would be 31 % off).
#[test]
fn p6_distributed_pipe_on_the_wall() {
    let inc = 30f64.to_radians();
    let omega_td = 0.3;
    let friction = p6_friction();
    let n = 20;
    let pipe = Element::tube(ElementKind::DrillPipe, 1000.0 / n as f64, 0.0635, 0.054, steel())
        .unwrap()
        .with_contact_radius(0.105);
    let top = EndBc {
        lateral: LateralBc::Free,
        axial: AxialBc::Spring { stiffness: None, damping: None },
        torsion: TorsionBc::Speed { speed: omega_td, stiffness: None, damping: None },
    };
    let s = off_bottom(DrillString::builder().repeat(n, pipe.clone()), top, friction, inc);
    let w = n as f64 * pipe.mass * STANDARD_GRAVITY * inc.sin();
    let mu_peak = peak_coefficient(&friction);
    let r = pipe.contact_radius;
    let tau_m = r * w * mu_peak.atan().sin();
    let tau_k = r * w * friction.kinetic_coefficient.atan().sin();
    let f_rat = tau_k / tau_m;
    let p6_swing = 2.0 * tau_m * (1.0 - f_rat);
    let p6_min = tau_m * (1.0 - 2.0 * (1.0 - f_rat));
    let rubbing: Vec<usize> = (0..n).collect();
    let m = run(s, &rubbing, n - 1, omega_td, (30.0, 10.0), plain_law());
    let swing = m.max_torque - m.min_torque;
    eprintln!(
        "P6 case B: τ_m {tau_m:.1}, τ_k {tau_k:.1} N·m (uncorrected {:.1}, {:.1}); P6 swing {p6_swing:.1}, min \
         {p6_min:.1}\n  measured mean {:.1}, min {:.1}, max {:.1}, swing {swing:.1} N·m ({:.0} % of P6), bottom \
         onsets every {:.3} s on average; ΣN {:.4}..{:.4} W",
        r * w * mu_peak,
        r * w * friction.kinetic_coefficient,
        m.mean_torque,
        m.min_torque,
        m.max_torque,
        100.0 * swing / p6_swing,
        m.period,
        m.normal_range.0 / w,
        m.normal_range.1 / w,
    );
    // wind-up: least-squares slope of T_top² against t over 0.5–3 s
    let gj = steel().shear_modulus * PI / 2.0 * (0.0635f64.powi(4) - 0.054f64.powi(4));
    let wind = 2.0 * gj * (tau_k / 1000.0) * omega_td;
    let pts: Vec<(f64, f64)> =
        m.torque.iter().filter(|(t, _)| (0.5..3.0).contains(t)).map(|&(t, q)| (t, q * q)).collect();
    let np = pts.len() as f64;
    let (sx, sy) = pts.iter().fold((0.0, 0.0), |(a, b), p| (a + p.0, b + p.1));
    let (sxx, sxy) = pts.iter().fold((0.0, 0.0), |(a, b), p| (a + p.0 * p.0, b + p.0 * p.1));
    let slope = (np * sxy - sx * sy) / (np * sxx - sx * sx);
    eprintln!(
        "  wind-up T² slope {slope:.4e} vs 2·GJ·f_k·ω_TD {wind:.4e} N²m²/s ({:+.1} %)",
        100.0 * (slope / wind - 1.0)
    );
    assert!((slope - wind).abs() < 0.03 * wind, "wind-up slope {slope} vs {wind}");
    assert!((m.mean_torque - tau_k).abs() < 0.03 * tau_k, "mean top torque {} vs τ_k {tau_k}", m.mean_torque);
    assert!(m.max_torque < tau_m, "max top torque {} above τ_m {tau_m}", m.max_torque);
    assert!(m.min_torque > p6_min, "min top torque {} below the P6 minimum {p6_min}", m.min_torque);
    assert!(swing < p6_swing, "swing {swing} vs P6 {p6_swing}");
}
