//! Closed-form stick-slip limit cycle of the single-DOF torsional pendulum, for calibrating
//! scenario presets and as an oracle for the mechanics (REFERENCE P6).
//!
//! Model: the top turns at constant ω_TD and drives a bit of inertia J through a torsional spring k (no
//! damping). The bit sticks until the spring torque reaches the static torque T_s, then slides against
//! a constant kinetic torque T_c < T_s (Coulomb limit of a velocity-weakening law, ω_s → 0).
//!
//! Derivation, with ΔT = T_s − T_c, ω_n = √(k/J), A = ω_n ΔT/k: slip starts at twist u₀ = T_s/k with the
//! bit at rest; while slipping u − T_c/k oscillates at ω_n, so ω_b(t) = ω_TD(1 − cos ω_n t) + A sin ω_n t.
//! The bit stops when tan(ω_n t/2) = −A/ω_TD, i.e. after t_slip = (2π − 2 atan(A/ω_TD))/ω_n, at twist
//! exactly T_c/k − ΔT/k; re-winding to T_s/k takes t_stick = 2ΔT/(k ω_TD). Over a cycle the twist
//! returns to its start, so the mean bit speed is ω_TD; the peak is ω_TD + √(ω_TD² + A²), the minimum 0:
//! SSI = (ω_TD + √(ω_TD² + A²))/(2 ω_TD) > 1 always. The spring torque oscillates about T_c with
//! half-swing √(ΔT² + (k ω_TD/ω_n)²). For ω_TD → 0 these reduce to P6 (Aarsnes & Shor 2018): swing
//! Δτ = 2 T_s (1 − f_rat), minimum T_s(1 − 2(1 − f_rat)), period Δφ/ω_TD + t_fp with Δφ = Δτ/k and
//! free-propagation time t_fp = π/ω_n (f_rat = T_c/T_s).

use serde::{Deserialize, Serialize};

use super::error::{Result, ScenarioError, require_non_negative, require_positive};

/// Analytic stick-slip cycle of the single-DOF pendulum (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StickSlipCycle {
    /// Full period t_slip + t_stick (s).
    pub period: f64,
    /// Slip (sliding) duration (s).
    pub slip_time: f64,
    /// Stick duration (s).
    pub stick_time: f64,
    /// Peak bit speed (rad/s).
    pub max_bit_speed: f64,
    /// Stick-slip index of the bit speed (–).
    pub ssi: f64,
    /// Maximum spring (surface) torque (N·m).
    pub max_torque: f64,
    /// Minimum spring torque (N·m).
    pub min_torque: f64,
}

/// Closed-form limit cycle for spring `stiffness` k (N·m/rad), bit `inertia` J (kg·m²), static and
/// kinetic bit torques `static_torque` T_s ≥ `kinetic_torque` T_c ≥ 0 (N·m), top speed `top_speed`
/// ω_TD > 0 (rad/s).
pub fn single_dof_stick_slip(
    stiffness: f64,
    inertia: f64,
    static_torque: f64,
    kinetic_torque: f64,
    top_speed: f64,
) -> Result<StickSlipCycle> {
    require_positive("stiffness", stiffness)?;
    require_positive("inertia", inertia)?;
    require_non_negative("kinetic_torque", kinetic_torque)?;
    require_positive("top_speed", top_speed)?;
    if !(static_torque.is_finite() && static_torque > kinetic_torque) {
        return Err(ScenarioError::InvalidParameter {
            name: "static_torque".into(),
            value: static_torque,
            reason: format!("must exceed kinetic_torque = {kinetic_torque} for a stick-slip cycle"),
        });
    }
    let wn = (stiffness / inertia).sqrt();
    let dt = static_torque - kinetic_torque;
    let a = wn * dt / stiffness;
    let slip_time = (2.0 * std::f64::consts::PI - 2.0 * (a / top_speed).atan()) / wn;
    let stick_time = 2.0 * dt / (stiffness * top_speed);
    let max_bit_speed = top_speed + (top_speed * top_speed + a * a).sqrt();
    let half = (dt * dt + (stiffness * top_speed / wn).powi(2)).sqrt();
    Ok(StickSlipCycle {
        period: slip_time + stick_time,
        slip_time,
        stick_time,
        max_bit_speed,
        ssi: max_bit_speed / (2.0 * top_speed),
        max_torque: kinetic_torque + half,
        min_torque: kinetic_torque - half,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use std::f64::consts::PI;

    #[test]
    fn reduces_to_p6_at_low_speed() {
        let (k, j, ts, tc): (f64, f64, f64, f64) = (10.0, 0.1, 2.5, 1.5);
        let c = single_dof_stick_slip(k, j, ts, tc, 1e-4).unwrap();
        let f_rat = tc / ts;
        let swing = 2.0 * ts * (1.0 - f_rat);
        assert_relative_eq!(c.max_torque - c.min_torque, swing, max_relative = 1e-6);
        assert_relative_eq!(c.min_torque, ts * (1.0 - 2.0 * (1.0 - f_rat)), max_relative = 1e-5);
        assert_relative_eq!(c.period, swing / k / 1e-4 + PI / (k / j).sqrt(), max_relative = 1e-6);
    }

    #[test]
    fn hand_computed_case() {
        // ω_TD = 0.5, A = 1: tan(x/2) = −2 → x = 2π − 2 atan 2; t_stick = 0.4 s; SSI = (0.5 + √1.25)/1.
        let c = single_dof_stick_slip(10.0, 0.1, 2.5, 1.5, 0.5).unwrap();
        assert_relative_eq!(c.slip_time, (2.0 * PI - 2.0 * 2f64.atan()) / 10.0, max_relative = 1e-12);
        assert_relative_eq!(c.stick_time, 0.4, max_relative = 1e-12);
        assert_relative_eq!(c.ssi, 0.5 + 1.25f64.sqrt(), max_relative = 1e-12);
        assert!(c.ssi > 1.0);
    }

    #[test]
    fn invalid_inputs() {
        let e = single_dof_stick_slip(10.0, 0.1, 1.0, 1.5, 0.5).unwrap_err();
        assert!(e.to_string().contains("static_torque"));
        let e = single_dof_stick_slip(10.0, 0.1, 2.5, 1.5, 0.0).unwrap_err();
        assert!(e.to_string().contains("top_speed"));
    }
}
