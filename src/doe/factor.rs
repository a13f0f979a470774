//! Factors and the coded ↔ natural mapping.

use serde::{Deserialize, Serialize};

use super::error::{DoeError, invalid};

/// One factor of a design: a name and its low/high levels in natural units.
///
/// Coded units map `low` to −1 and `high` to +1 linearly: x = (ξ − centre) / half_range.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Factor {
    /// Name (in the stage: a dotted parameter path).
    pub name: String,
    /// Natural value at coded −1.
    pub low: f64,
    /// Natural value at coded +1.
    pub high: f64,
}

impl Factor {
    /// A factor from `low` to `high`.
    pub fn new(name: impl Into<String>, low: f64, high: f64) -> Self {
        Factor { name: name.into(), low, high }
    }

    /// Checks that the levels are finite and `low < high`.
    pub fn check(&self) -> Result<(), DoeError> {
        if !(self.low.is_finite() && self.high.is_finite() && self.low < self.high) {
            return Err(invalid(
                format!("factor `{}` levels", self.name),
                format!("[{}, {}]", self.low, self.high),
                "need finite low < high",
            ));
        }
        Ok(())
    }

    /// Mid-level (coded 0).
    pub fn centre(&self) -> f64 {
        0.5 * (self.low + self.high)
    }

    /// Half the range (natural units per coded unit).
    pub fn half_range(&self) -> f64 {
        0.5 * (self.high - self.low)
    }

    /// Natural value of coded `x`.
    pub fn natural(&self, x: f64) -> f64 {
        self.centre() + x * self.half_range()
    }

    /// Coded value of natural `v`.
    pub fn coded(&self, v: f64) -> f64 {
        (v - self.centre()) / self.half_range()
    }
}

/// Natural values of one coded point.
pub fn to_natural(factors: &[Factor], coded: &[f64]) -> Vec<f64> {
    factors.iter().zip(coded).map(|(f, x)| f.natural(*x)).collect()
}

/// Coded values of one natural point.
pub fn to_coded(factors: &[Factor], natural: &[f64]) -> Vec<f64> {
    factors.iter().zip(natural).map(|(f, v)| f.coded(*v)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coded_natural_round_trip() {
        let f = Factor::new("D1", 42.76, 61.40);
        assert!((f.natural(-1.0) - 42.76).abs() < 1e-12);
        assert!((f.natural(1.0) - 61.40).abs() < 1e-12);
        assert!((f.natural(0.0) - 52.08).abs() < 1e-12);
        for x in [-1.4, -0.3, 0.0, 0.8] {
            assert!((f.coded(f.natural(x)) - x).abs() < 1e-12);
        }
        let fs = [f, Factor::new("D2", 13.80, 32.44)];
        let n = to_natural(&fs, &[1.0, -1.0]);
        assert_eq!(to_coded(&fs, &n), vec![1.0, -1.0]);
    }

    #[test]
    fn invalid_levels() {
        assert!(Factor::new("a", 1.0, 1.0).check().is_err());
        assert!(Factor::new("a", 2.0, 1.0).check().is_err());
        assert!(Factor::new("a", f64::NAN, 1.0).check().is_err());
        assert!(Factor::new("a", 0.0, 1.0).check().is_ok());
    }
}
