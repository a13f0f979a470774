//! Long-form result rows and the `metrics.json` summary for nightly pipelines.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::confusion::ConfusionMatrix;
use super::error::{EvaluateError, Result};

/// Label used for the macro-average row of [`metrics_rows`].
pub const MACRO_AVG: &str = "macro_avg";

/// Version of the [`MetricsSummary`] layout; bump when fields change meaning.
pub const SUMMARY_SCHEMA_VERSION: u32 = 1;

/// One confusion-matrix cell in long form.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ConfusionRow {
    /// Test fold, or `None` for the matrix pooled over all folds.
    pub fold: Option<usize>,
    /// True label.
    pub true_label: String,
    /// Predicted label or `unknown`.
    pub predicted_label: String,
    /// Number of windows.
    pub count: u64,
}

/// Per-label metrics of one fold (or the pooled matrix).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetricsRow {
    /// Test fold, or `None` for the pooled matrix.
    pub fold: Option<usize>,
    /// Label, or [`MACRO_AVG`] for the macro-average row.
    pub label: String,
    /// Precision (macro precision on the macro row).
    pub precision: f64,
    /// Recall (macro recall on the macro row).
    pub recall: f64,
    /// F1 (macro-F1 on the macro row).
    pub f1: f64,
    /// Windows with this true label (all windows on the macro row).
    pub support: u64,
    /// Accuracy of the whole matrix, repeated on every row so each row stands alone.
    pub accuracy: f64,
}

/// Metrics rows of one matrix: one per label in label order, then a [`MACRO_AVG`] row.
pub fn metrics_rows(cm: &ConfusionMatrix, fold: Option<usize>) -> Vec<MetricsRow> {
    let accuracy = cm.accuracy();
    let mut rows: Vec<MetricsRow> = cm
        .labels()
        .iter()
        .enumerate()
        .map(|(i, l)| MetricsRow {
            fold,
            label: l.clone(),
            precision: cm.precision(i),
            recall: cm.recall(i),
            f1: cm.f1(i),
            support: cm.support(i),
            accuracy,
        })
        .collect();
    rows.push(MetricsRow {
        fold,
        label: MACRO_AVG.into(),
        precision: cm.macro_precision(),
        recall: cm.macro_recall(),
        f1: cm.macro_f1(),
        support: cm.total(),
        accuracy,
    });
    rows
}

/// Per-fold matrices plus their cell-wise sum.
///
/// Pooled metrics are computed from the summed matrix (micro over folds),
/// not by averaging per-fold metrics: folds differ in size, and a fold that
/// lacks a label would otherwise distort the label's mean.
#[derive(Debug, Clone, PartialEq)]
pub struct CrossValReport {
    folds: Vec<ConfusionMatrix>,
    pooled: ConfusionMatrix,
}

impl CrossValReport {
    /// Builds the report; fold `i` is `folds[i]`. Errors if empty or labels differ.
    pub fn from_folds(folds: Vec<ConfusionMatrix>) -> Result<Self> {
        let pooled = ConfusionMatrix::sum(&folds)?;
        Ok(Self { folds, pooled })
    }
    /// Per-fold matrices.
    pub fn folds(&self) -> &[ConfusionMatrix] {
        &self.folds
    }
    /// Matrix summed over folds.
    pub fn pooled(&self) -> &ConfusionMatrix {
        &self.pooled
    }
    /// Long-form cells of every fold (`Some(i)`) followed by the pooled matrix (`None`).
    pub fn confusion_rows(&self) -> Vec<ConfusionRow> {
        let mut rows: Vec<ConfusionRow> = self.folds.iter().enumerate().flat_map(|(i, m)| m.to_rows(Some(i))).collect();
        rows.extend(self.pooled.to_rows(None));
        rows
    }
    /// Metrics rows of every fold followed by the pooled matrix.
    pub fn metrics_rows(&self) -> Vec<MetricsRow> {
        let mut rows: Vec<MetricsRow> =
            self.folds.iter().enumerate().flat_map(|(i, m)| metrics_rows(m, Some(i))).collect();
        rows.extend(metrics_rows(&self.pooled, None));
        rows
    }
}

/// Headline metrics at one noise level (one entry of `metrics.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NoiseLevelMetrics {
    /// Noise level key, e.g. `NoiseSpec::level_name()` (`none`, `uniform_10pct`).
    pub noise_level: String,
    /// Pooled accuracy (unknown = wrong).
    pub accuracy: f64,
    /// Pooled macro-F1 over present labels.
    pub macro_f1: f64,
    /// Pooled F1 per label.
    pub per_label_f1: BTreeMap<String, f64>,
    /// Fraction of windows predicted unknown.
    pub unknown_rate: f64,
    /// Accuracy on windows corrupted by sensor faults at this level, if evaluated.
    #[serde(default)]
    pub fault_accuracy: Option<f64>,
    /// Number of windows scored.
    pub n_windows: u64,
}

impl NoiseLevelMetrics {
    /// Summarises a pooled matrix, plus optionally the matrix of fault-corrupted windows.
    pub fn from_confusion(
        noise_level: impl Into<String>,
        cm: &ConfusionMatrix,
        faults: Option<&ConfusionMatrix>,
    ) -> Self {
        Self {
            noise_level: noise_level.into(),
            accuracy: cm.accuracy(),
            macro_f1: cm.macro_f1(),
            per_label_f1: cm.labels().iter().enumerate().map(|(i, l)| (l.clone(), cm.f1(i))).collect(),
            unknown_rate: cm.unknown_rate(),
            fault_accuracy: faults.map(ConfusionMatrix::accuracy),
            n_windows: cm.total(),
        }
    }
}

/// The `metrics.json` document written by nightly pipelines.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetricsSummary {
    /// Layout version, [`SUMMARY_SCHEMA_VERSION`] when written by this code.
    pub schema_version: u32,
    /// One entry per noise level, in evaluation order.
    pub levels: Vec<NoiseLevelMetrics>,
    /// The operating-point baseline (a classifier on the runs' rpm and WOB setpoints alone, same
    /// folds; `noise_level` = `operating_point_baseline`), if evaluated. Not part of the
    /// regression check.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub operating_point_baseline: Option<NoiseLevelMetrics>,
    /// Every trained channel set's metrics, in declared order; the first set's levels are
    /// `levels`. Empty in summaries written before channel sets existed.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub channel_sets: Vec<ChannelSetMetrics>,
    /// The first channel set's shifted-envelope folds (trained on one side of each label's median
    /// setpoint, tested on the other), if the pipeline declared any. Not part of the regression check.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub envelope_shift: Vec<ShiftMetrics>,
}

/// One shifted-envelope fold's metrics (an entry of `metrics.json`'s `envelope_shift`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShiftMetrics {
    /// Fold key, `shift_<axis>_<up|down>`.
    pub fold: String,
    /// `rpm` or `wob`.
    pub axis: String,
    /// Side of each label's median the models were trained on: `low` or `high`.
    pub trained_on: String,
    /// Side they were tested on.
    pub tested_on: String,
    /// One entry per noise level the fold ran at (pooled over its test windows).
    pub levels: Vec<NoiseLevelMetrics>,
}

/// The metrics of the models of one channel set (an entry of `metrics.json`'s `channel_sets`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChannelSetMetrics {
    /// The set's name (`models.channel_set`).
    pub name: String,
    /// Its window channels.
    pub channels: Vec<String>,
    /// One entry per noise level, as `levels`.
    pub levels: Vec<NoiseLevelMetrics>,
}

impl Default for MetricsSummary {
    fn default() -> Self {
        Self {
            schema_version: SUMMARY_SCHEMA_VERSION,
            levels: Vec::new(),
            operating_point_baseline: None,
            channel_sets: Vec::new(),
            envelope_shift: Vec::new(),
        }
    }
}

impl MetricsSummary {
    /// Builds a summary, rejecting duplicate noise-level keys (they would make
    /// the regression check ambiguous).
    pub fn new(levels: Vec<NoiseLevelMetrics>) -> Result<Self> {
        for (i, l) in levels.iter().enumerate() {
            if levels[..i].iter().any(|o| o.noise_level == l.noise_level) {
                return Err(EvaluateError::InvalidParam {
                    param: "noise_level",
                    reason: format!("noise level `{}` appears twice; give each level a unique key", l.noise_level),
                });
            }
        }
        Ok(Self {
            schema_version: SUMMARY_SCHEMA_VERSION,
            levels,
            operating_point_baseline: None,
            channel_sets: Vec::new(),
            envelope_shift: Vec::new(),
        })
    }
    /// The entry for a noise level.
    pub fn level(&self, name: &str) -> Option<&NoiseLevelMetrics> {
        self.levels.iter().find(|l| l.noise_level == name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::evaluate::UNKNOWN;
    use approx::assert_abs_diff_eq;

    fn folds() -> Vec<ConfusionMatrix> {
        vec![
            ConfusionMatrix::from_pairs(["a", "b"], [("a", "a"), ("a", "b"), ("b", "b")]).unwrap(),
            ConfusionMatrix::from_pairs(["a", "b"], [("a", "a"), ("b", UNKNOWN)]).unwrap(),
        ]
    }

    #[test]
    fn metrics_rows_known_answer() {
        let rows = metrics_rows(&folds()[0], Some(0));
        assert_eq!(rows.len(), 3);
        assert_eq!(rows[0].label, "a");
        assert_abs_diff_eq!(rows[0].precision, 1.0);
        assert_abs_diff_eq!(rows[0].recall, 0.5);
        assert_abs_diff_eq!(rows[0].f1, 2.0 / 3.0, epsilon = 1e-12);
        assert_eq!(rows[0].support, 2);
        assert_abs_diff_eq!(rows[1].precision, 0.5);
        assert_abs_diff_eq!(rows[1].f1, 2.0 / 3.0, epsilon = 1e-12);
        assert_eq!(rows[2].label, MACRO_AVG);
        assert_eq!(rows[2].support, 3);
        assert!(rows.iter().all(|r| (r.accuracy - 2.0 / 3.0).abs() < 1e-12));
    }

    #[test]
    fn crossval_pools_by_summing() {
        let r = CrossValReport::from_folds(folds()).unwrap();
        assert_eq!(r.pooled().total(), 5);
        assert_abs_diff_eq!(r.pooled().accuracy(), 3.0 / 5.0);
        assert_eq!(r.confusion_rows().len(), 3 * 6);
        let m = r.metrics_rows();
        assert_eq!(m.len(), 9);
        assert_eq!(m[8].fold, None);
        assert_eq!(m[0].fold, Some(0));
        assert!(CrossValReport::from_folds(vec![]).is_err());
    }

    #[test]
    fn summary_json_roundtrip() {
        let r = CrossValReport::from_folds(folds()).unwrap();
        let lvl = NoiseLevelMetrics::from_confusion("none", r.pooled(), Some(&folds()[0]));
        assert_abs_diff_eq!(lvl.unknown_rate, 0.2);
        assert_abs_diff_eq!(lvl.fault_accuracy.unwrap(), 2.0 / 3.0, epsilon = 1e-12);
        assert_eq!(lvl.per_label_f1.len(), 2);
        let s = MetricsSummary::new(vec![lvl.clone()]).unwrap();
        let json = serde_json::to_string_pretty(&s).unwrap();
        assert!(json.contains("\"macro_f1\""));
        let back: MetricsSummary = serde_json::from_str(&json).unwrap();
        assert_eq!(back, s);
        assert!(s.level("none").is_some());
        assert!(MetricsSummary::new(vec![lvl.clone(), lvl]).is_err());
    }
}
