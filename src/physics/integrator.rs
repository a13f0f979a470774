//! Velocity-Verlet (kick–drift–kick) time stepping and step-size selection.
//!
//! Scheme, per step h: `v½ = v + h/2·a(q, v)`, `q' = q + h·v½`, `a' = a(q', v½, t+h)`, `v' = v½ + h/2·a'`.
//! One force evaluation per step (the acceleration of the previous step is reused). It is symplectic and
//! time-reversible for conservative forces: the energy error of undamped free vibration stays bounded,
//! O((ω h)²), with no drift; positions are 2nd-order accurate. Velocity-dependent forces (dampers, friction,
//! fluid, gyroscopic) are evaluated with v½, which makes them 1st-order in h but keeps one evaluation per step.
//! Stability: ω_max·h < 2 for the undamped linear part; the step is `safety·2/ω_max` with ω_max a Gershgorin
//! upper bound (see [`crate::physics::modal::omega_max_bound`]). The step is fixed, so error control is by
//! construction (ω_max·h ≤ 2·safety; the lowest modes of interest have ω·h ≪ 1, phase error ≈ (ωh)²/24 per
//! radian), and output times are hit exactly because the step divides the output interval.

use super::modal::omega_max_bound;
use super::params::IntegrationParams;
use super::string::DrillString;

/// Chosen step and sub-steps per output sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepPlan {
    /// Integration step h (s).
    pub dt: f64,
    /// Number of steps per output interval.
    pub steps_per_sample: usize,
    /// Bound on the highest natural angular frequency (rad/s) used for the choice.
    pub omega_max: f64,
}

/// Choose the step for `string` under `params`.
pub fn plan_step(string: &DrillString, params: &IntegrationParams) -> StepPlan {
    let omega_max = omega_max_bound(string);
    let stable = if omega_max > 0.0 { params.safety * 2.0 / omega_max } else { f64::INFINITY };
    let h = params.fixed_step.unwrap_or_else(|| stable.min(params.max_step));
    let out = params.output_interval();
    let steps = (out / h).ceil().max(1.0) as usize;
    StepPlan { dt: out / steps as f64, steps_per_sample: steps, omega_max }
}
