//! The free parameters of a calibration: a dotted key of the rig file, its bounds and scale.

use serde::{Deserialize, Serialize};

/// How a parameter is searched between its bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scale {
    /// Uniformly in the logarithm: for stiffnesses, inertias, gains and other positive
    /// quantities whose plausible range spans a factor (the default).
    #[default]
    Log,
    /// Uniformly in the value: for coefficients known to a band (friction levels).
    Linear,
}

/// One free parameter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FreeParameter {
    /// Dotted path into the rig file (table keys and array indices), e.g.
    /// `string.materials.steel.shear_modulus` or `bit_rock.mu_static`.
    pub key: String,
    /// Lower bound, in the key's unit.
    pub min: f64,
    /// Upper bound, in the key's unit.
    pub max: f64,
    /// Search scale (default `log`).
    #[serde(default)]
    pub scale: Scale,
}

impl FreeParameter {
    /// Checks the bounds: finite, `min < max`, and positive on a log scale. The error says what
    /// is wrong with which bound.
    pub fn check(&self) -> Result<(), String> {
        if !(self.min.is_finite() && self.max.is_finite()) {
            return Err(format!("bounds must be finite numbers (min = {}, max = {})", self.min, self.max));
        }
        if self.min >= self.max {
            return Err(format!("empty or inverted bounds: min = {} must be below max = {}", self.min, self.max));
        }
        if self.scale == Scale::Log && self.min <= 0.0 {
            return Err(format!("a log-scale parameter needs min > 0 (got {}); use scale = \"linear\"", self.min));
        }
        Ok(())
    }

    /// The value at unit coordinate `u` ∈ [0, 1] (clamped).
    pub fn value(&self, u: f64) -> f64 {
        let u = u.clamp(0.0, 1.0);
        match self.scale {
            Scale::Linear => self.min + u * (self.max - self.min),
            Scale::Log => (self.min.ln() + u * (self.max / self.min).ln()).exp(),
        }
    }

    /// The unit coordinate of `value` (clamped to the bounds).
    pub fn unit(&self, value: f64) -> f64 {
        let v = value.clamp(self.min, self.max);
        match self.scale {
            Scale::Linear => (v - self.min) / (self.max - self.min),
            Scale::Log => (v / self.min).ln() / (self.max / self.min).ln(),
        }
    }

    /// Relative change of the value per unit of `u` at `u` (1/u): what turns an uncertainty in
    /// the unit coordinate into a relative one.
    pub fn relative_slope(&self, u: f64) -> f64 {
        match self.scale {
            Scale::Log => (self.max / self.min).ln(),
            Scale::Linear => (self.max - self.min) / self.value(u).abs().max(f64::MIN_POSITIVE),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_coordinates_round_trip_on_both_scales() {
        for scale in [Scale::Log, Scale::Linear] {
            let p = FreeParameter { key: "k".into(), min: 2.0, max: 50.0, scale };
            for u in [0.0, 0.25, 0.5, 1.0] {
                assert!((p.unit(p.value(u)) - u).abs() < 1e-12);
            }
        }
        let log = FreeParameter { key: "k".into(), min: 1.0, max: 100.0, scale: Scale::Log };
        assert!((log.value(0.5) - 10.0).abs() < 1e-9);
    }

    #[test]
    fn bad_bounds_are_named() {
        let p = |min, max, scale| FreeParameter { key: "k".into(), min, max, scale };
        assert!(p(5.0, 5.0, Scale::Linear).check().unwrap_err().contains("empty or inverted"));
        assert!(p(6.0, 5.0, Scale::Linear).check().unwrap_err().contains("min = 6"));
        assert!(p(0.0, 5.0, Scale::Log).check().unwrap_err().contains("min > 0"));
        assert!(p(0.0, 5.0, Scale::Linear).check().is_ok());
    }
}
