//! Integration parameters.

use super::error::{PhysicsError, Result};

/// Parameters of the time integrator (one plain struct; every default lives in `Default`).
///
/// The integrator is velocity Verlet (kick–drift–kick, symplectic, 2nd order) with a fixed step.
/// The step is `min(max_step, safety * 2 / omega_max)` where `omega_max` is an upper bound
/// (Gershgorin) of the highest natural angular frequency of the linearised string including the
/// wall-contact springs, then shortened so that an integer number of steps fits in one output interval.
#[derive(Debug, Clone, PartialEq)]
pub struct IntegrationParams {
    /// Output sample rate (Hz); samples are produced at exact multiples of `1/output_rate`. Default 1000 Hz.
    pub output_rate: f64,
    /// Largest step allowed (s). Default 1e-3 s.
    pub max_step: f64,
    /// Fraction of the Verlet stability limit `2/omega_max` used as step (dimensionless, 0 < s ≤ 1). Default 0.7
    /// (ω_max·h = 1.4; `omega_max` is exact up to 800 DOF per family, +3 % margin; lower it for heavily damped
    /// interfaces or very stiff friction regularisation, whose limits are not part of ω_max).
    pub safety: f64,
    /// If set, use exactly this step (s) instead of the automatic rule (still shortened to fit the output interval).
    pub fixed_step: Option<f64>,
    /// Include the spin-coupled gyroscopic moments `J_p·φ̇·(θ̇_y, −θ̇_x)` on the tilt equations. Default true.
    pub gyroscopic: bool,
    /// Cap wall friction at the force that stops the contact point's slip within one step
    /// (g = min(F/v, m_eff/h), see [`crate::physics::ContactParams::evaluate_implicit`]) instead of the
    /// plain explicit law, which is unstable on the near-zero-slip slope at the automatic step. Default true.
    pub implicit_friction: bool,
    /// Give the wall contact a true stick state ([`crate::physics::ContactParams::evaluate_stick`]): while the
    /// friction needed to hold the contact point at rest through the step is within μ_s·N it is applied exactly,
    /// so a stuck segment does not creep; above it the contact slides with the law (capped as
    /// `implicit_friction` says). Default false: the defaults' numerics (and every shipped dataset) do not use it.
    pub stick_friction: bool,
    /// Health: largest translational speed (m/s) before the run is declared diverged. Default 1e3 m/s.
    pub max_speed: f64,
    /// Health: largest angular speed (rad/s) before the run is declared diverged. Default 1e4 rad/s.
    pub max_angular_speed: f64,
    /// Health: largest total mechanical energy (J) before the run is declared diverged; `None` disables. Default None.
    pub max_energy: Option<f64>,
}

impl Default for IntegrationParams {
    fn default() -> Self {
        Self {
            output_rate: 1000.0,
            max_step: 1e-3,
            safety: 0.7,
            fixed_step: None,
            gyroscopic: true,
            implicit_friction: true,
            stick_friction: false,
            max_speed: 1e3,
            max_angular_speed: 1e4,
            max_energy: None,
        }
    }
}

impl IntegrationParams {
    /// Output sample interval (s).
    pub fn output_interval(&self) -> f64 {
        1.0 / self.output_rate
    }

    /// Validate every field; the error names the field.
    pub fn check(&self) -> Result<()> {
        let pos = |field: &'static str, v: f64| -> Result<()> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(PhysicsError::InvalidParams { field, message: format!("must be finite and > 0, got {v}") })
            }
        };
        pos("output_rate", self.output_rate)?;
        pos("max_step", self.max_step)?;
        pos("safety", self.safety)?;
        if self.safety > 1.0 {
            return Err(PhysicsError::InvalidParams {
                field: "safety",
                message: format!("must be ≤ 1, got {}", self.safety),
            });
        }
        if let Some(h) = self.fixed_step {
            pos("fixed_step", h)?;
        }
        pos("max_speed", self.max_speed)?;
        pos("max_angular_speed", self.max_angular_speed)?;
        if let Some(e) = self.max_energy {
            pos("max_energy", e)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid_and_bad_fields_are_named() {
        assert!(IntegrationParams::default().check().is_ok());
        let p = IntegrationParams { safety: 1.5, ..Default::default() };
        assert!(matches!(p.check(), Err(PhysicsError::InvalidParams { field: "safety", .. })));
        let p = IntegrationParams { output_rate: 0.0, ..Default::default() };
        assert!(matches!(p.check(), Err(PhysicsError::InvalidParams { field: "output_rate", .. })));
    }
}
