//! Baseline regression check: flag noise levels whose macro-F1 dropped by more than a margin.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::error::{EvaluateError, Result};
use super::report::MetricsSummary;

/// Baseline macro-F1 per noise level (e.g. committed next to the pipeline config).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct BaselineSummary {
    /// Noise-level key → macro-F1.
    pub macro_f1: BTreeMap<String, f64>,
}

impl From<&MetricsSummary> for BaselineSummary {
    fn from(s: &MetricsSummary) -> Self {
        Self { macro_f1: s.levels.iter().map(|l| (l.noise_level.clone(), l.macro_f1)).collect() }
    }
}

/// Outcome at one noise level.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LevelStatus {
    /// Drop within the margin (or an improvement).
    Ok,
    /// Drop larger than the margin, or a non-finite current macro-F1.
    Regressed,
    /// The baseline has this level but the current run does not: treated as a
    /// failure so a silently skipped noise level cannot pass the nightly.
    Missing,
}

/// Comparison at one baseline noise level.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LevelComparison {
    /// Noise-level key.
    pub noise_level: String,
    /// Baseline macro-F1.
    pub baseline_macro_f1: f64,
    /// Current macro-F1, if the level was evaluated.
    pub current_macro_f1: Option<f64>,
    /// `baseline − current` (positive = worse).
    pub drop: Option<f64>,
    /// Verdict.
    pub status: LevelStatus,
}

/// Result of [`check_regression`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RegressionReport {
    /// Allowed macro-F1 drop.
    pub margin: f64,
    /// One entry per baseline level, in key order.
    pub levels: Vec<LevelComparison>,
    /// Levels evaluated now but absent from the baseline (informational only).
    pub new_levels: Vec<String>,
}

impl RegressionReport {
    /// Levels that regressed or are missing.
    pub fn failures(&self) -> Vec<&LevelComparison> {
        self.levels.iter().filter(|l| l.status != LevelStatus::Ok).collect()
    }
    /// True if no level failed.
    pub fn passed(&self) -> bool {
        self.failures().is_empty()
    }
    /// `Ok(self)` if passed, otherwise [`EvaluateError::Regression`] naming every failing level.
    pub fn into_result(self) -> Result<Self> {
        let failures = self.failures();
        if failures.is_empty() {
            return Ok(self);
        }
        let details = failures
            .iter()
            .map(|l| match l.current_macro_f1 {
                Some(c) => {
                    format!("{} {:.4} → {:.4} (−{:.4})", l.noise_level, l.baseline_macro_f1, c, l.baseline_macro_f1 - c)
                }
                None => format!("{} missing from current metrics", l.noise_level),
            })
            .collect::<Vec<_>>()
            .join("; ");
        let levels = failures.iter().map(|l| l.noise_level.clone()).collect();
        Err(EvaluateError::Regression { margin: self.margin, details, levels })
    }
}

/// Compares `current` against `baseline`: a level fails if
/// `baseline − current > margin` (strictly), if its current macro-F1 is not
/// finite, or if it is missing from `current`.
///
/// Errors only on an invalid `margin` (must be finite and ≥ 0). Use
/// [`RegressionReport::into_result`] to turn failures into an error.
pub fn check_regression(baseline: &BaselineSummary, current: &MetricsSummary, margin: f64) -> Result<RegressionReport> {
    if !(margin.is_finite() && margin >= 0.0) {
        return Err(EvaluateError::InvalidParam {
            param: "margin",
            reason: format!("must be a finite macro-F1 difference >= 0, got {margin}"),
        });
    }
    let levels = baseline
        .macro_f1
        .iter()
        .map(|(name, &b)| {
            let cur = current.level(name).map(|l| l.macro_f1);
            let status = match cur {
                None => LevelStatus::Missing,
                // 1e-12 absorbs binary rounding (0.90 − 0.88 = 0.0200000000000000178).
                Some(c) if !c.is_finite() || b - c > margin + 1e-12 => LevelStatus::Regressed,
                Some(_) => LevelStatus::Ok,
            };
            LevelComparison {
                noise_level: name.clone(),
                baseline_macro_f1: b,
                current_macro_f1: cur,
                drop: cur.map(|c| b - c),
                status,
            }
        })
        .collect();
    let new_levels = current
        .levels
        .iter()
        .filter(|l| !baseline.macro_f1.contains_key(&l.noise_level))
        .map(|l| l.noise_level.clone())
        .collect();
    Ok(RegressionReport { margin, levels, new_levels })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::evaluate::NoiseLevelMetrics;

    fn level(name: &str, f1: f64) -> NoiseLevelMetrics {
        NoiseLevelMetrics {
            noise_level: name.into(),
            accuracy: f1,
            macro_f1: f1,
            per_label_f1: BTreeMap::new(),
            unknown_rate: 0.0,
            fault_accuracy: None,
            n_windows: 10,
        }
    }

    fn baseline() -> BaselineSummary {
        let s =
            MetricsSummary::new(vec![level("none", 0.95), level("uniform_10pct", 0.90), level("gaussian_10db", 0.80)])
                .unwrap();
        BaselineSummary::from(&s)
    }

    #[test]
    fn flags_drops_beyond_margin_and_missing() {
        let cur = MetricsSummary::new(vec![
            level("none", 0.94),          // drop 0.01 ok
            level("uniform_10pct", 0.85), // drop 0.05 fails
            level("spikes_3x5std", 0.7),  // new
        ])
        .unwrap();
        let r = check_regression(&baseline(), &cur, 0.02).unwrap();
        let by: BTreeMap<_, _> = r.levels.iter().map(|l| (l.noise_level.as_str(), l.status)).collect();
        assert_eq!(by["none"], LevelStatus::Ok);
        assert_eq!(by["uniform_10pct"], LevelStatus::Regressed);
        assert_eq!(by["gaussian_10db"], LevelStatus::Missing);
        assert_eq!(r.new_levels, vec!["spikes_3x5std".to_string()]);
        assert!(!r.passed());
        match r.into_result().unwrap_err() {
            EvaluateError::Regression { levels, details, .. } => {
                assert_eq!(levels, vec!["gaussian_10db".to_string(), "uniform_10pct".to_string()]);
                assert!(details.contains("uniform_10pct 0.9000 → 0.8500"));
            }
            e => panic!("{e}"),
        }
    }

    #[test]
    fn passes_within_margin_and_on_improvement() {
        let cur =
            MetricsSummary::new(vec![level("none", 0.99), level("uniform_10pct", 0.88), level("gaussian_10db", 0.80)])
                .unwrap();
        let r = check_regression(&baseline(), &cur, 0.02).unwrap();
        assert!(r.passed());
        assert!(r.into_result().is_ok());
    }

    #[test]
    fn nan_current_fails() {
        let cur = MetricsSummary::new(vec![level("none", f64::NAN)]).unwrap();
        let b = BaselineSummary { macro_f1: [("none".to_string(), 0.9)].into() };
        assert_eq!(check_regression(&b, &cur, 0.1).unwrap().levels[0].status, LevelStatus::Regressed);
    }

    #[test]
    fn invalid_margin() {
        let e = check_regression(&baseline(), &MetricsSummary::default(), -0.1).unwrap_err();
        assert!(matches!(e, EvaluateError::InvalidParam { param: "margin", .. }));
    }

    #[test]
    fn baseline_serde() {
        let b: BaselineSummary = serde_json::from_str(r#"{"macro_f1":{"none":0.9}}"#).unwrap();
        assert_eq!(b.macro_f1["none"], 0.9);
    }
}
