//! The bit–rock interaction law of the twin: a velocity-weakening (Stribeck-type) friction torque.
//! docs/extending.md says which files a second law (e.g. a depth-of-cut law) touches.
//!
//! Sign convention: ω > 0 is forward (drilling) rotation; the returned bit torque is the *resisting*
//! torque magnitude signed like ω (subtract it from the bit's torque balance). WOB is compression-positive;
//! a negative WOB (bit off bottom) gives zero torque.

use serde::{Deserialize, Serialize};

use super::error::{Result, ScenarioError, require_non_negative, require_positive};

/// Velocity-weakening bit torque T_b(ω, W) = W·r_b·μ_b(ω)·tanh(ω/ω_reg), with
/// μ_b(ω) = μ_c + (μ_s − μ_c)·exp(−|ω|/ω_s).
///
/// **Regularisation.** The ideal law jumps from −μ_s to +μ_s at ω = 0. Multiplying by tanh(ω/ω_reg)
/// makes it odd, C^∞ and bounded, so an explicit integrator can step through sticking: a stuck bit
/// creeps at ≈ ω_reg·atanh(T_applied/T_s), which is negligible for ω_reg ≪ ω_s. The price is stiffness:
/// the slope at zero is [`max_slope`](Self::max_slope) = W r_b μ_s/ω_reg, so an explicit step must
/// satisfy dt ≲ 2.8·J_bit/max_slope (RK4). Where that is too small, use
/// [`torque_karnopp`](Self::torque_karnopp) with a stick band instead.
///
/// **Why it gives stick-slip.** dT/dω = −W r_b (μ_s − μ_c)/ω_s · exp(−ω/ω_s) < 0 acts as negative damping;
/// steady rotation is linearly unstable below [`critical_speed`](Self::critical_speed), where it
/// exceeds the string's own damping.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StribeckBit {
    /// Effective bit radius r_b (m): torque arm of the friction force (≈ ⅔ of the bit radius for a
    /// uniform face pressure). Lab rig default 0.01 m.
    pub bit_radius: f64,
    /// Static (breakaway) friction coefficient μ_s (–).
    pub mu_static: f64,
    /// Kinetic (Coulomb) friction coefficient μ_c ≤ μ_s (–).
    pub mu_kinetic: f64,
    /// Stribeck decay speed ω_s (rad/s).
    pub stribeck_speed: f64,
    /// Regularisation speed ω_reg (rad/s), ≪ ω_s; default 1e-3.
    pub regularisation_speed: f64,
}

impl StribeckBit {
    /// Validate: r_b > 0, 0 ≤ μ_c ≤ μ_s, ω_s > 0, ω_reg > 0.
    pub fn check(&self) -> Result<()> {
        require_positive("bit_radius", self.bit_radius)?;
        require_non_negative("mu_static", self.mu_static)?;
        require_non_negative("mu_kinetic", self.mu_kinetic)?;
        if self.mu_kinetic > self.mu_static {
            return Err(ScenarioError::InvalidParameter {
                name: "mu_kinetic".into(),
                value: self.mu_kinetic,
                reason: format!("must not exceed mu_static = {}", self.mu_static),
            });
        }
        require_positive("stribeck_speed", self.stribeck_speed)?;
        require_positive("regularisation_speed", self.regularisation_speed)?;
        Ok(())
    }

    /// Unregularised friction coefficient μ_b(ω) (–): μ_s at ω = 0, → μ_c as |ω| → ∞, even in ω.
    pub fn friction_coefficient(&self, omega: f64) -> f64 {
        self.mu_kinetic + (self.mu_static - self.mu_kinetic) * (-omega.abs() / self.stribeck_speed).exp()
    }

    /// Regularised bit torque (N·m), odd in `omega` (rad/s); `wob` in N (≤ 0 → 0).
    pub fn torque(&self, omega: f64, wob: f64) -> f64 {
        let w = wob.max(0.0);
        w * self.bit_radius * self.friction_coefficient(omega) * (omega / self.regularisation_speed).tanh()
    }

    /// Karnopp-style bit torque (N·m) for integrators with a stick band.
    ///
    /// Inside |ω| < `stick_band` (rad/s) the bit is stuck and the rock supplies whatever torque holds it,
    /// up to the breakaway torque: clamp(`applied_torque`, ±W r_b μ_s), with `applied_torque` (N·m) the
    /// sum of the other torques on the bit (string spring, damping). The caller should also zero the
    /// bit acceleration while it sticks. Outside the band it is the sliding torque W r_b μ_b(ω) sign(ω).
    pub fn torque_karnopp(&self, omega: f64, wob: f64, applied_torque: f64, stick_band: f64) -> f64 {
        let w = wob.max(0.0);
        if omega.abs() < stick_band {
            let ts = w * self.bit_radius * self.mu_static;
            applied_torque.clamp(-ts, ts)
        } else {
            w * self.bit_radius * self.friction_coefficient(omega) * omega.signum()
        }
    }

    /// Largest slope |dT/dω| (N·m·s/rad), at ω = 0: W r_b μ_s/ω_reg. Sets the explicit step limit.
    pub fn max_slope(&self, wob: f64) -> f64 {
        wob.max(0.0) * self.bit_radius * self.mu_static / self.regularisation_speed
    }

    /// Negative damping −dT/dω of the unregularised law at speed ω > 0 (N·m·s/rad).
    pub fn negative_damping(&self, omega: f64, wob: f64) -> f64 {
        wob.max(0.0) * self.bit_radius * (self.mu_static - self.mu_kinetic) / self.stribeck_speed
            * (-omega.abs() / self.stribeck_speed).exp()
    }

    /// Speed (rad/s) above which steady rotation is linearly stable for a bit with total viscous
    /// damping `damping` (N·m·s/rad): ω_crit = ω_s ln(W r_b (μ_s − μ_c)/(ω_s c)), 0 if always stable.
    ///
    /// From the single-DOF linearisation J δω̈ + (c − negative_damping) δω̇ + k δω = 0. It is a local
    /// result: large disturbances can still trigger the stick-slip limit cycle slightly above it.
    pub fn critical_speed(&self, wob: f64, damping: f64) -> f64 {
        let ratio = self.negative_damping(0.0, wob) / damping;
        if ratio > 1.0 { self.stribeck_speed * ratio.ln() } else { 0.0 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::{assert_abs_diff_eq, assert_relative_eq};
    use std::f64::consts::PI;

    fn bit(stribeck_speed: f64) -> StribeckBit {
        StribeckBit { bit_radius: 0.01, mu_static: 0.5, mu_kinetic: 0.3, stribeck_speed, regularisation_speed: 1e-3 }
    }

    #[test]
    fn friction_limits_symmetry_continuity() {
        let b = bit(0.5);
        assert_abs_diff_eq!(b.friction_coefficient(0.0), 0.5);
        assert_abs_diff_eq!(b.friction_coefficient(1e-9), 0.5, epsilon = 1e-8);
        assert_abs_diff_eq!(b.friction_coefficient(100.0), 0.3, epsilon = 1e-12);
        // Torque/(W r) → μ_s just above the regularisation band, → μ_c at high speed.
        let w = 500.0;
        assert_relative_eq!(b.torque(0.02, w) / (w * 0.01), b.friction_coefficient(0.02), epsilon = 1e-6);
        assert_relative_eq!(b.torque(0.02, w) / (w * 0.01), 0.5, epsilon = 0.01);
        assert_relative_eq!(b.torque(50.0, w) / (w * 0.01), 0.3, epsilon = 1e-9);
        // Odd symmetry and continuity through zero.
        for &om in &[1e-4, 1e-3, 0.1, 1.0, 7.0] {
            assert_abs_diff_eq!(b.torque(-om, w), -b.torque(om, w), epsilon = 1e-12);
        }
        assert_abs_diff_eq!(b.torque(0.0, w), 0.0);
        let mut prev = b.torque(-0.01, w);
        for i in 1..=20000 {
            let om = -0.01 + i as f64 * 1e-6;
            let t = b.torque(om, w);
            assert!((t - prev).abs() <= b.max_slope(w) * 1e-6 * 1.0001);
            prev = t;
        }
        assert_abs_diff_eq!(b.torque(1.0, -10.0), 0.0);
    }

    #[test]
    fn karnopp_sticks_and_slides() {
        let b = bit(0.5);
        assert_abs_diff_eq!(b.torque_karnopp(0.0, 500.0, 1.0, 1e-3), 1.0);
        assert_abs_diff_eq!(b.torque_karnopp(0.0, 500.0, 9.0, 1e-3), 2.5);
        assert_abs_diff_eq!(b.torque_karnopp(0.0, 500.0, -9.0, 1e-3), -2.5);
        assert_abs_diff_eq!(b.torque_karnopp(-2.0, 500.0, 0.0, 1e-3), -5.0 * b.friction_coefficient(2.0));
    }

    #[test]
    fn invalid_stribeck() {
        let e = StribeckBit { mu_kinetic: 0.6, ..bit(0.5) }.check().unwrap_err();
        assert!(e.to_string().contains("mu_kinetic"));
        let e = StribeckBit { stribeck_speed: 0.0, ..bit(0.5) }.check().unwrap_err();
        assert!(e.to_string().contains("stribeck_speed"));
        assert!(bit(0.5).check().is_ok());
    }

    #[test]
    fn critical_speed_formula() {
        let b = bit(0.5);
        // W r Δμ/ω_s = 500·0.01·0.2/0.5 = 2; with c = 0.2 → ω_crit = 0.5 ln 10.
        assert_relative_eq!(b.critical_speed(500.0, 0.2), 0.5 * 10f64.ln(), epsilon = 1e-12);
        assert_abs_diff_eq!(b.critical_speed(500.0, 5.0), 0.0);
    }

    // ---- Single-DOF torsional pendulum: top at constant speed, spring k + damper c, bit inertia J ----

    struct Pendulum {
        j: f64,
        k: f64,
        c: f64,
        wob: f64,
        omega_td: f64,
        bit: StribeckBit,
    }

    /// Integrate from t = 0 with the bit at rest and the spring untwisted; returns (t, ω_b, spring torque).
    fn run(p: &Pendulum, t_end: f64, dt: f64, start: Option<(f64, f64)>) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let f = |t: f64, s: [f64; 2]| -> [f64; 2] {
            let twist = p.omega_td * t - s[0];
            let tq = p.k * twist + p.c * (p.omega_td - s[1]) - p.bit.torque(s[1], p.wob);
            [s[1], tq / p.j]
        };
        let mut s = match start {
            Some((phi, om)) => [phi, om],
            None => [0.0, 0.0],
        };
        let n = (t_end / dt).round() as usize;
        let (mut ts, mut ws, mut tq) = (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
        for i in 0..n {
            let t = i as f64 * dt;
            ts.push(t);
            ws.push(s[1]);
            tq.push(p.k * (p.omega_td * t - s[0]));
            let k1 = f(t, s);
            let k2 = f(t + dt / 2.0, [s[0] + dt / 2.0 * k1[0], s[1] + dt / 2.0 * k1[1]]);
            let k3 = f(t + dt / 2.0, [s[0] + dt / 2.0 * k2[0], s[1] + dt / 2.0 * k2[1]]);
            let k4 = f(t + dt, [s[0] + dt * k3[0], s[1] + dt * k3[1]]);
            s[0] += dt / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]);
            s[1] += dt / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]);
        }
        (ts, ws, tq)
    }

    /// Sample indices of slip onsets (ω_b rising through `level`) after `t_skip`.
    fn onsets(t: &[f64], w: &[f64], level: f64, t_skip: f64) -> Vec<usize> {
        let idx: Vec<usize> = (1..w.len()).filter(|&i| t[i] > t_skip && w[i - 1] < level && w[i] >= level).collect();
        assert!(idx.len() >= 3, "too few slip events: {}", idx.len());
        idx
    }

    /// Mean interval between slip onsets after `t_skip`.
    fn mean_period(t: &[f64], w: &[f64], level: f64, t_skip: f64) -> f64 {
        let idx = onsets(t, w, level, t_skip);
        (t[idx[idx.len() - 1]] - t[idx[0]]) / (idx.len() - 1) as f64
    }

    fn tail<'a>(t: &[f64], x: &'a [f64], t_from: f64) -> &'a [f64] {
        let i = t.iter().position(|&ti| ti >= t_from).unwrap();
        &x[i..]
    }

    /// Classic result: stick-slip at low top speed, smooth rotation at high top speed.
    ///
    /// J = 0.1 kg·m², k = 10 N·m/rad (ω_n = 10 rad/s), c = 0.2 N·m·s/rad (ζ = 0.1), W = 500 N,
    /// r_b = 0.01 m, μ_s/μ_c = 0.5/0.3, ω_s = 0.5 rad/s → ω_crit = 0.5 ln 10 ≈ 1.15 rad/s.
    #[test]
    fn pendulum_stick_slip_low_speed_smooth_high_speed() {
        let mut p = Pendulum { j: 0.1, k: 10.0, c: 0.2, wob: 500.0, omega_td: 0.5, bit: bit(0.5) };
        let (t, w, _) = run(&p, 30.0, 2e-5, None);
        let ssi_low = stick_slip_index_window(tail(&t, &w, 10.0));
        assert!(ssi_low >= 1.0, "low-speed SSI = {ssi_low}");
        // Through the labelling rule, with a centred, contact-free string and constant WOB.
        let wt = tail(&t, &w, 10.0);
        let n = wt.len();
        let zeros = vec![0.0; n];
        let wob = vec![500.0; n];
        let contact = vec![false; n];
        let win = crate::scenario::DownholeWindow {
            dt: 2e-5,
            bit_speed: wt,
            wob: &wob,
            lateral_x: &zeros,
            lateral_y: &zeros,
            contact: &contact,
            clearance: f64::INFINITY,
            lateral_shock: None,
        };
        let m = crate::scenario::SeverityMetrics::from_window(&win, &Default::default()).unwrap();
        assert!(m.sticking_fraction > 0.2, "sticking fraction {}", m.sticking_fraction);
        assert_eq!(
            crate::scenario::measure_label(&m, &Default::default()),
            crate::scenario::Label::StickSlip(crate::scenario::Severity::High)
        );
        p.omega_td = 5.0;
        let (t, w, _) = run(&p, 30.0, 2e-5, None);
        let ssi_high = stick_slip_index_window(tail(&t, &w, 10.0));
        assert!(ssi_high < 0.1, "high-speed SSI = {ssi_high}");
        eprintln!("pendulum SSI: {ssi_low:.3} at 0.5 rad/s, {ssi_high:.2e} at 5 rad/s");
    }

    /// Linear stability boundary: a small speed perturbation about steady rotation grows below
    /// `critical_speed` and decays above it (growth rate (negative_damping − c)/(2J)).
    #[test]
    fn pendulum_critical_speed_separates_growth_and_decay() {
        let b = bit(0.5);
        let (j, k, c, wob) = (0.1, 10.0, 0.2, 500.0);
        let w_crit = b.critical_speed(wob, c);
        let envelope = |omega_td: f64| {
            let p = Pendulum { j, k, c, wob, omega_td, bit: b };
            let twist = b.torque(omega_td, wob) / k;
            let (t, w, _) = run(&p, 10.0, 2e-5, Some((-twist, omega_td + 0.01)));
            let amp = |from: f64, to: f64| {
                t.iter()
                    .zip(&w)
                    .filter(|(ti, _)| **ti >= from && **ti < to)
                    .map(|(_, wi)| (wi - omega_td).abs())
                    .fold(0.0, f64::max)
            };
            amp(7.0, 8.0) / amp(1.0, 2.0)
        };
        let below = envelope(0.8 * w_crit);
        let above = envelope(1.2 * w_crit);
        assert!(below > 5.0, "perturbation should grow below ω_crit: ratio {below}");
        assert!(above < 0.2, "perturbation should decay above ω_crit: ratio {above}");
    }

    fn stick_slip_index_window(w: &[f64]) -> f64 {
        crate::scenario::stick_slip_index(w).unwrap()
    }

    /// Stick-slip period, SSI and torque swing against the exact single-DOF Coulomb solution
    /// ([`single_dof_stick_slip`](crate::scenario::single_dof_stick_slip), derivation in its module doc)
    /// and the off-bottom estimate of REFERENCE P6 at low top speed.
    #[test]
    fn pendulum_period_matches_analytic() {
        // Near-Coulomb law: ω_s small compared with slip speeds (≈ 1 rad/s) but 500 ω_reg, no damping.
        let b = StribeckBit { stribeck_speed: 0.01, regularisation_speed: 2e-5, ..bit(0.5) };
        let (j, k, wob): (f64, f64, f64) = (0.1, 10.0, 500.0);
        let ts_nominal = wob * 0.01 * 0.5;
        // The regularised law breaks away at its peak torque, slightly below W r μ_s: use that peak
        // in the exact formula (and check it is within 1 % of nominal).
        let ts = (1..20000).map(|i| b.torque(i as f64 * 1e-6, wob)).fold(0.0, f64::max);
        assert_relative_eq!(ts, ts_nominal, max_relative = 0.01);
        let tc = wob * 0.01 * 0.3;
        let f_rat = tc / ts_nominal;
        let wn = (k / j).sqrt();
        for &(omega_td, t_end) in &[(0.5, 6.0), (0.1, 10.0)] {
            // 2 %: creep while "stuck" and the residual Stribeck rise near ω = 0 lengthen the cycle ~1 %.
            let tol_exact = 0.02;
            let p = Pendulum { j, k, c: 0.0, wob, omega_td, bit: b };
            let (t, w, tq) = run(&p, t_end, 1e-6, None);
            let cycle = crate::scenario::single_dof_stick_slip(k, j, ts, tc, omega_td).unwrap();
            let exact = cycle.period;
            let measured = mean_period(&t, &w, 0.5 * omega_td, 2.0);

            assert_relative_eq!(measured, exact, max_relative = tol_exact);
            let half_swing = 0.5 * (cycle.max_torque - cycle.min_torque);
            // SSI over whole cycles only, so the mean is not biased by a partial cycle.
            let idx = onsets(&t, &w, 0.5 * omega_td, 2.0);
            let ssi = crate::scenario::stick_slip_index(&w[idx[0]..idx[idx.len() - 1]]).unwrap();
            assert_relative_eq!(ssi, cycle.ssi, max_relative = 0.02);
            eprintln!(
                "pendulum ω_TD = {omega_td}: period {measured:.4} s (exact {exact:.4}), SSI {ssi:.3} (exact {:.3})",
                cycle.ssi
            );
            let tail_tq = tail(&t, &tq, 2.0);
            let (lo, hi) = tail_tq.iter().fold((f64::MAX, f64::MIN), |(l, h), &x| (l.min(x), h.max(x)));
            // Swing 3 %: the breakaway overshoot through the regularised peak adds ~2 % at ω_TD = 0.5.
            assert_relative_eq!(hi - lo, 2.0 * half_swing, max_relative = 0.03);
            assert_relative_eq!(hi, tc + half_swing, max_relative = 0.03);
            assert_relative_eq!(lo, tc - half_swing, max_relative = 0.1);
            if omega_td <= 0.1 {
                // P6 estimate (low top speed): within a few percent.
                let p6_swing = 2.0 * ts_nominal * (1.0 - f_rat);
                let p6_period = p6_swing / k / omega_td + PI / wn;
                assert_relative_eq!(hi - lo, p6_swing, max_relative = 0.03);
                assert_relative_eq!(measured, p6_period, max_relative = 0.03);
                assert_abs_diff_eq!(lo, ts_nominal * (1.0 - 2.0 * (1.0 - f_rat)), epsilon = 0.03 * ts_nominal);
            }
        }
    }
}
