//! Stress units at the edge: the library computes in Pa; S–N constants and user histories are
//! often given in MPa. [`StressUnit`] names the unit a number was given in, converts it, and
//! formats a stress in that unit with the SI value beside it.

use serde::{Deserialize, Serialize};

/// Unit a stress (or the stress axis of an S–N formula) is given in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum StressUnit {
    /// Pascal (SI).
    #[default]
    Pa,
    /// Kilopascal, 10³ Pa.
    #[serde(rename = "kPa")]
    KPa,
    /// Megapascal, 10⁶ Pa (N/mm²).
    MPa,
    /// Gigapascal, 10⁹ Pa.
    GPa,
}

impl StressUnit {
    /// Pascals in one unit.
    pub fn pa(self) -> f64 {
        match self {
            StressUnit::Pa => 1.0,
            StressUnit::KPa => 1e3,
            StressUnit::MPa => 1e6,
            StressUnit::GPa => 1e9,
        }
    }

    /// The symbol, as written in files and flags (`Pa`, `kPa`, `MPa`, `GPa`).
    pub fn symbol(self) -> &'static str {
        match self {
            StressUnit::Pa => "Pa",
            StressUnit::KPa => "kPa",
            StressUnit::MPa => "MPa",
            StressUnit::GPa => "GPa",
        }
    }

    /// Parses a symbol (case-sensitive for the prefix: `MPa`, not `mpa`; `Pa`/`pa` both accepted).
    pub fn from_symbol(s: &str) -> Option<StressUnit> {
        match s {
            "Pa" | "pa" => Some(StressUnit::Pa),
            "kPa" => Some(StressUnit::KPa),
            "MPa" => Some(StressUnit::MPa),
            "GPa" => Some(StressUnit::GPa),
            _ => None,
        }
    }

    /// `value` (in this unit) in Pa.
    pub fn to_pa(self, value: f64) -> f64 {
        value * self.pa()
    }

    /// `pa` (in Pa) in this unit.
    pub fn from_pa(self, pa: f64) -> f64 {
        pa / self.pa()
    }

    /// `pa` in this unit with `digits` significant digits, then the SI value when the unit is
    /// not Pa: `"200.00 MPa (2.0000e8 Pa)"`, `"3.20 Pa"`. Zero prints as `0` (never `-0`).
    pub fn format(self, pa: f64, digits: usize) -> String {
        let v = self.from_pa(pa);
        let here = format!("{} {}", significant(v, digits), self.symbol());
        if self == StressUnit::Pa { here } else { format!("{here} ({} Pa)", scientific(pa, digits)) }
    }
}

impl std::fmt::Display for StressUnit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.symbol())
    }
}

/// `v` with `digits` significant digits in plain notation for 1e-3 ≤ |v| < 1e9, scientific
/// otherwise; no negative zero.
pub fn significant(v: f64, digits: usize) -> String {
    let v = if v == 0.0 { 0.0 } else { v };
    if v == 0.0 {
        return "0".into();
    }
    if !v.is_finite() {
        return format!("{v}");
    }
    let mag = v.abs().log10().floor() as i64;
    if !(-3..9).contains(&mag) {
        return scientific(v, digits);
    }
    let decimals = (digits as i64 - 1 - mag).max(0) as usize;
    format!("{v:.decimals$}")
}

/// `v` in scientific notation with `digits` significant digits (`2.0000e8`); no negative zero.
pub fn scientific(v: f64, digits: usize) -> String {
    let v = if v == 0.0 { 0.0 } else { v };
    format!("{:.*e}", digits.saturating_sub(1), v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conversions_and_symbols() {
        assert_eq!(StressUnit::MPa.to_pa(460.0), 460e6);
        assert_eq!(StressUnit::KPa.from_pa(2500.0), 2.5);
        for u in [StressUnit::Pa, StressUnit::KPa, StressUnit::MPa, StressUnit::GPa] {
            assert_eq!(StressUnit::from_symbol(u.symbol()), Some(u));
        }
        assert_eq!(StressUnit::from_symbol("mpa"), None);
    }

    #[test]
    fn formatting_keeps_small_values_and_never_prints_negative_zero() {
        assert_eq!(StressUnit::Pa.format(3.2, 3), "3.20 Pa");
        assert_eq!(StressUnit::MPa.format(200e6, 5), "200.00 MPa (2.0000e8 Pa)");
        assert_eq!(StressUnit::Pa.format(-0.0, 4), "0 Pa");
        assert_eq!(StressUnit::MPa.format(0.0, 4), "0 MPa (0.000e0 Pa)");
        assert_eq!(significant(0.0123456, 3), "0.0123");
        assert_eq!(significant(1.5e-7, 3), "1.50e-7");
        assert_eq!(significant(-0.0, 3), "0");
    }
}
