//! Shifted-envelope folds: train on one part of the operating envelope, test on the other.
//!
//! Grouped k-fold cross-validation draws test runs from the same operating points as the
//! training runs, so it cannot tell a classifier that recognises the vibration from one that
//! recognises where in the envelope each label was simulated. A shifted-envelope fold holds out
//! one side of the envelope instead: along an axis (rotary-speed or WOB setpoint), each label's
//! runs are split at that label's median setpoint; fold `shift_<axis>_up` trains on the low
//! side and tests on the high side, `shift_<axis>_down` the reverse.
//!
//! The median is taken per label, not over all runs, so every label has training and test runs
//! on every fold even when the labels' envelopes differ: a label simulated only at 60–70 rpm is
//! trained at 60–65 rpm and tested at 65–70 rpm, never dropped. The shift is then the same
//! relative move for every label, and the test measures extrapolation in operating point, which
//! is what a rig drilling at other setpoints asks of the models.

use std::collections::BTreeMap;
use std::fmt;

use serde::{Deserialize, Serialize};

use super::error::{FeatureError, Result};

/// The setpoint a shifted-envelope fold splits on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EnvelopeAxis {
    /// Top-drive (rotary-speed) setpoint, `runs.rpm_setpoint` (rpm).
    Rpm,
    /// Weight-on-bit setpoint, `runs.wob_n` (N).
    Wob,
}

impl EnvelopeAxis {
    /// Name used in fold keys and the `axis` column.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Rpm => "rpm",
            Self::Wob => "wob",
        }
    }
}

impl fmt::Display for EnvelopeAxis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// `[stages.features.envelope_shift]`: the axes to shift along and the noise levels to do it at.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvelopeShift {
    /// Setpoint axes, each giving two folds (`shift_<axis>_up`, `shift_<axis>_down`).
    pub axes: Vec<EnvelopeAxis>,
    /// Noise levels (level names, e.g. `uniform_10pct_global`) the shifted folds are trained and
    /// tested at; default: every noise level. Sensor faults are not shifted.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub noise: Vec<String>,
}

impl EnvelopeShift {
    /// Every shifted fold, axis by axis (up, then down).
    pub fn folds(&self) -> Vec<ShiftFold> {
        self.axes.iter().flat_map(|&a| ShiftFold::both(a)).collect()
    }
}

/// Which side a shifted-envelope fold trains on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum ShiftDirection {
    /// Train on the low side, test on the high side.
    Up,
    /// Train on the high side, test on the low side.
    Down,
}

/// One shifted-envelope fold.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct ShiftFold {
    /// The setpoint split on.
    pub axis: EnvelopeAxis,
    /// Which side is trained on.
    pub direction: ShiftDirection,
}

impl ShiftFold {
    /// Both folds of `axis`: up, then down.
    pub fn both(axis: EnvelopeAxis) -> [ShiftFold; 2] {
        [ShiftDirection::Up, ShiftDirection::Down].map(|direction| ShiftFold { axis, direction })
    }

    /// The fold key, `shift_<axis>_up` or `shift_<axis>_down` (a `scalers` / `models` fold).
    pub fn key(&self) -> String {
        let d = match self.direction {
            ShiftDirection::Up => "up",
            ShiftDirection::Down => "down",
        };
        format!("shift_{}_{d}", self.axis)
    }

    /// Whether a run on the high side (`high`) is a training run of this fold.
    pub fn trains_on(&self, high: bool) -> bool {
        match self.direction {
            ShiftDirection::Up => !high,
            ShiftDirection::Down => high,
        }
    }
}

/// Where one run lies along an axis.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSide {
    /// The run.
    pub run_id: String,
    /// Its label.
    pub label: String,
    /// Its setpoint along the axis (rpm or N).
    pub setpoint: f64,
    /// Its label's median setpoint (the split), same unit.
    pub median: f64,
    /// Above the median (the high side); a run exactly at the median is on the low side.
    pub high: bool,
}

/// Splits each label's runs at that label's median setpoint. `runs` are `(run_id, label,
/// setpoint)`, one per run; the result is in input order.
///
/// The median of an even count is the mean of the two middle values, so the sides are equal
/// halves when the setpoints are distinct; with an odd count the middle run goes to the low side.
///
/// Errors: a non-finite setpoint; a label whose runs leave one side empty (fewer than two runs,
/// or every run at one setpoint): its envelope has nothing to shift across.
pub fn split_at_label_medians(axis: EnvelopeAxis, runs: &[(String, String, f64)]) -> Result<Vec<RunSide>> {
    let mut by_label: BTreeMap<&str, Vec<f64>> = BTreeMap::new();
    for (run, label, v) in runs {
        if !v.is_finite() {
            return Err(FeatureError::InvalidParam {
                param: "envelope_shift",
                reason: format!("run `{run}` has a non-finite {axis} setpoint {v}"),
            });
        }
        by_label.entry(label).or_default().push(*v);
    }
    let mut medians: BTreeMap<&str, f64> = BTreeMap::new();
    for (label, mut v) in by_label {
        v.sort_by(f64::total_cmp);
        let n = v.len();
        let median = if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) };
        if !(v[0] <= median && v[n - 1] > median) {
            return Err(FeatureError::InvalidParam {
                param: "envelope_shift",
                reason: format!(
                    "label `{label}`: its {n} run(s) span {axis} setpoints {} to {}, so one side of its median is \
                     empty and there is no envelope to shift across; simulate the label over a range of {axis} or \
                     drop `{axis}` from envelope_shift",
                    v[0],
                    v[n - 1]
                ),
            });
        }
        medians.insert(label, median);
    }
    Ok(runs
        .iter()
        .map(|(run_id, label, setpoint)| {
            let median = medians[label.as_str()];
            RunSide {
                run_id: run_id.clone(),
                label: label.clone(),
                setpoint: *setpoint,
                median,
                high: *setpoint > median,
            }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn runs(v: &[(&str, &str, f64)]) -> Vec<(String, String, f64)> {
        v.iter().map(|(r, l, x)| (r.to_string(), l.to_string(), *x)).collect()
    }

    #[test]
    fn each_label_is_split_at_its_own_median() {
        // a: 60, 62, 68, 70 → median (62 + 68) / 2 = 65; b: 100, 110, 120 → median 110 (low side).
        let r = runs(&[
            ("a1", "a", 70.0),
            ("a2", "a", 60.0),
            ("a3", "a", 62.0),
            ("a4", "a", 68.0),
            ("b1", "b", 120.0),
            ("b2", "b", 110.0),
            ("b3", "b", 100.0),
        ]);
        let s = split_at_label_medians(EnvelopeAxis::Rpm, &r).unwrap();
        let high: Vec<bool> = s.iter().map(|x| x.high).collect();
        assert_eq!(high, [true, false, false, true, true, false, false]);
        assert_eq!(s[0].median, 65.0);
        assert_eq!(s[4].median, 110.0);
        assert_eq!(s[1].run_id, "a2");
    }

    #[test]
    fn a_label_without_spread_is_refused_naming_it() {
        let r = runs(&[("a1", "a", 60.0), ("a2", "a", 70.0), ("b1", "b", 100.0), ("b2", "b", 100.0)]);
        let e = split_at_label_medians(EnvelopeAxis::Wob, &r).unwrap_err().to_string();
        assert!(e.contains("label `b`") && e.contains("wob setpoints 100 to 100"), "{e}");
        let one = runs(&[("a1", "a", 60.0)]);
        assert!(split_at_label_medians(EnvelopeAxis::Rpm, &one).is_err());
        let nan = runs(&[("a1", "a", f64::NAN), ("a2", "a", 1.0)]);
        assert!(split_at_label_medians(EnvelopeAxis::Rpm, &nan).unwrap_err().to_string().contains("non-finite"));
    }

    #[test]
    fn folds_have_keys_and_train_on_one_side() {
        let [up, down] = ShiftFold::both(EnvelopeAxis::Rpm);
        assert_eq!((up.key(), down.key()), ("shift_rpm_up".to_string(), "shift_rpm_down".to_string()));
        assert!(up.trains_on(false) && !up.trains_on(true));
        assert!(down.trains_on(true) && !down.trains_on(false));
    }
}
