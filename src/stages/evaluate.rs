//! `evaluate` stage: `windows`, `models` → `confusion`, `metrics`, `predictions`, plus the stage-owned files
//! `<out>/figures/confusion_<noise>.{png,svg}` and `<out>/metrics.json`.
//!
//! Every test window of fold `f` is classified by the models of fold `f` (trained without it):
//! argmax of the per-sample mean log-likelihood, `unknown` below the winning label's calibrated
//! threshold. Sensor-fault windows are classified by the clean (`none`) models. An optional
//! baseline turns a macro-F1 drop beyond `margin` into a stage error, raised before the
//! datasets are committed so the failure repeats on every rerun. See docs/stages/ml.md.

use arrow::array::RecordBatch;
use arrow::datatypes::{DataType, SchemaRef};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;

use super::io::ml::{
    FOLD_POOLED, LevelWindows, ModelRecord, WindowRecord, WindowsTable, add_classification_columns, label_key,
    read_models, read_windows,
};
use super::io::{Table, col_f64, col_str, strings, write_atomic};
use crate::dataset::units::{plain_field, si_field};
use crate::evaluate::{
    BaselineSummary, ConfusionMatrix, ConfusionRow, CrossValReport, HeatmapParams, MetricsRow, MetricsSummary,
    NoiseLevelMetrics, OPERATING_POINT_BASELINE, check_regression, metrics_rows, operating_point_cv, render_png,
    render_svg,
};
use crate::features::NoiseSpec;
use crate::hmm::{Classification, GmmHmmClassifier, Sequence, UnknownRule};
use crate::pipeline::{PipelineError, Stage, StageContext, StageError, StageInput, StageSpec};

/// Configuration of `[stages.evaluate]`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvaluateConfig {
    /// Baseline `metrics.json` (or `{ macro_f1 = { level = value } }`) to compare against (default none).
    #[serde(default)]
    pub baseline: Option<PathBuf>,
    /// Allowed macro-F1 drop per noise level (default 0.02).
    #[serde(default = "default_margin")]
    pub margin: f64,
    /// Write the PNG and SVG heatmaps (default true).
    #[serde(default = "default_true")]
    pub figures: bool,
}

fn default_margin() -> f64 {
    0.02
}
fn default_true() -> bool {
    true
}

/// The `evaluate` stage.
pub struct EvaluateStage {
    config: EvaluateConfig,
}

impl EvaluateStage {
    /// Builds the stage from `[stages.evaluate]`, checking every key.
    pub fn factory(spec: &StageSpec) -> Result<Box<dyn Stage>, PipelineError> {
        let config: EvaluateConfig = spec.config()?;
        if !(config.margin.is_finite() && config.margin >= 0.0) {
            return Err(spec.problem(&["margin"], format!("must be a macro-F1 difference >= 0, got {}", config.margin)));
        }
        if let Some(p) = &config.baseline
            && !p.is_file()
        {
            return Err(spec.problem(&["baseline"], format!("baseline file {} does not exist", p.display())));
        }
        Ok(Box::new(EvaluateStage { config }))
    }
}

/// The `confusion` columns: one row per (fold, true label, predicted label).
fn confusion_table() -> Table<[ConfusionRow]> {
    Table::<[ConfusionRow]>::new()
        .column(plain_field("fold", DataType::Utf8, "test fold, or `pooled` for the sum over folds"), |rows| {
            strings(rows.iter().map(|r| fold_name(r.fold)))
        })
        .add_str(plain_field("true_label", DataType::Utf8, "label of the run the window was cut from"), |r| {
            &r.true_label
        })
        .add_str(plain_field("predicted_label", DataType::Utf8, "decided label, or `unknown`"), |r| &r.predicted_label)
        .add_i64(plain_field("count", DataType::Int64, "windows"), |r| r.count as i64)
}

/// Schema of `confusion`.
pub fn confusion_schema() -> SchemaRef {
    confusion_table().schema()
}

/// One `metrics` row: a label's (or the macro average's) metrics and its matrix's macro-F1.
struct MetricsTableRow {
    row: MetricsRow,
    macro_f1: f64,
}

/// The `metrics` columns.
fn metrics_table() -> Table<[MetricsTableRow]> {
    Table::<[MetricsTableRow]>::new()
        .column(plain_field("fold", DataType::Utf8, "test fold, or `pooled` for the sum over folds"), |rows| {
            strings(rows.iter().map(|r| fold_name(r.row.fold)))
        })
        .add_str(plain_field("label", DataType::Utf8, "label, or `macro_avg`"), |r| &r.row.label)
        .add_f64(plain_field("precision", DataType::Float64, "TP / predicted (macro mean on macro_avg)"), |r| {
            r.row.precision
        })
        .add_f64(plain_field("recall", DataType::Float64, "TP / support, unknown counts as a miss"), |r| r.row.recall)
        .add_f64(plain_field("f1", DataType::Float64, "harmonic mean of precision and recall"), |r| r.row.f1)
        .add_i64(plain_field("support", DataType::Int64, "windows with this true label (all on macro_avg)"), |r| {
            r.row.support as i64
        })
        .add_f64(plain_field("accuracy", DataType::Float64, "accuracy of the fold's matrix (unknown = wrong)"), |r| {
            r.row.accuracy
        })
        .add_f64(plain_field("macro_f1", DataType::Float64, "macro-F1 of the fold's matrix over present labels"), |r| {
            r.macro_f1
        })
}

/// Schema of `metrics`.
pub fn metrics_schema() -> SchemaRef {
    metrics_table().schema()
}

/// One `predictions` row: a test window and its outcome.
struct PredictionRow<'a> {
    fold: usize,
    window: &'a WindowRecord,
    classification: &'a Classification,
}

/// The `predictions` columns: one row per test window and noise level, the per-window outcome
/// the confusion counts are summed from (columns as in classify's `recording_windows`), for a
/// classifier with `labels`.
fn predictions_table<'a>(labels: Vec<String>) -> Table<[PredictionRow<'a>]> {
    let t = Table::<[PredictionRow<'a>]>::new()
        .add_i64(plain_field("fold", DataType::Int64, "test fold of the window's run"), |r| r.fold as i64)
        .add_str(plain_field("window_id", DataType::Utf8, "window id, as in `windows`"), |r| &r.window.window_id)
        .add_str(plain_field("run_id", DataType::Utf8, "simulation run the window was cut from"), |r| &r.window.run_id)
        .add_f64(si_field("t_start_s", DataType::Float64, "window start in the run"), |r| r.window.t_start_s)
        .add_str(plain_field("true_label", DataType::Utf8, "label of the run"), |r| &r.window.label);
    add_classification_columns(t, labels, |rows: &[PredictionRow<'a>]| rows.iter().map(|r| r.classification).collect())
}

/// Schema of `predictions`.
pub fn predictions_schema() -> SchemaRef {
    predictions_table(Vec::new()).schema()
}

/// The outcome of one test window.
struct Prediction {
    fold: usize,
    /// Index into the level's fold list of windows.
    window: usize,
    classification: Classification,
    labels: Arc<Vec<String>>,
}

fn classifier(models: &[ModelRecord]) -> Result<GmmHmmClassifier<String>, StageError> {
    let labels = models.iter().map(|m| m.label.clone()).collect();
    let thresholds = models.iter().map(|m| m.unknown_threshold).collect();
    Ok(GmmHmmClassifier::new(labels, models.iter().map(|m| m.model.clone()).collect())?
        .with_unknown_rule(UnknownRule::PerLabel { thresholds })?)
}

/// Classifies the windows of one level with `models_of(fold)` and returns one matrix per fold,
/// plus every window's outcome in fold order.
fn evaluate_level(
    windows: &WindowsTable,
    level: &str,
    labels: &[String],
    models: &BTreeMap<(String, String), Vec<ModelRecord>>,
    model_level: &str,
) -> Result<(Vec<ConfusionMatrix>, Vec<Prediction>), StageError> {
    let d = windows.channels.len();
    let lw = &windows.levels[level];
    let mut out = Vec::new();
    let mut predictions = Vec::new();
    for f in 0..windows.k() {
        let mut cm = ConfusionMatrix::new(labels.to_vec())?;
        let ws = lw.folds.get(&f).map(Vec::as_slice).unwrap_or(&[]);
        if !ws.is_empty() {
            let ms = models.get(&(model_level.to_string(), f.to_string())).ok_or_else(|| {
                StageError::data(
                    "models",
                    None,
                    None,
                    format!("no models for noise={model_level} fold={f}; rerun train"),
                )
            })?;
            if let Some(m) = ms.iter().find(|m| m.channels != windows.channels) {
                return Err(StageError::data(
                    "models",
                    Some("channels"),
                    None,
                    format!(
                        "noise={model_level} fold={f} label={}: channels {:?} differ from windows {:?}",
                        m.label, m.channels, windows.channels
                    ),
                ));
            }
            let clf = classifier(ms)?;
            let model_labels = Arc::new(clf.labels().to_vec());
            let preds: Vec<Classification> = ws
                .par_iter()
                .map(|w| -> Result<Classification, StageError> { Ok(clf.classify(&Sequence::new(&w.frames, d)?)?) })
                .collect::<Result<_, _>>()?;
            for (i, (w, c)) in ws.iter().zip(preds).enumerate() {
                let predicted = c.label.map_or(crate::evaluate::UNKNOWN, |i| clf.labels()[i].as_str());
                cm.add(&w.label, predicted)?;
                predictions.push(Prediction { fold: f, window: i, classification: c, labels: model_labels.clone() });
            }
        }
        out.push(cm);
    }
    Ok((out, predictions))
}

/// The `predictions` rows of one level and fold (one classifier, so one label list).
fn predictions_batch(level: &LevelWindows, ps: &[Prediction]) -> Result<RecordBatch, StageError> {
    let rows: Vec<PredictionRow> = ps
        .iter()
        .map(|p| PredictionRow {
            fold: p.fold,
            window: &level.folds[&p.fold][p.window],
            classification: &p.classification,
        })
        .collect();
    let labels = ps.first().map_or_else(Vec::new, |p| p.labels.as_ref().clone());
    Ok(predictions_table(labels).batch(&rows)?)
}

/// Operating-point features (rpm setpoint, WOB setpoint) of every run in `runs`.
fn read_setpoints(ctx: &StageContext) -> Result<BTreeMap<String, Vec<f64>>, StageError> {
    let mut out = BTreeMap::new();
    for f in &ctx.open("runs")?.files {
        let what = format!("runs {}", f.rel_path);
        for b in crate::dataset::read_file(f)? {
            let (ids, rpm, wob) =
                (col_str(&b, "run_id", &what)?, col_f64(&b, "rpm_setpoint", &what)?, col_f64(&b, "wob_n", &what)?);
            for i in 0..b.num_rows() {
                out.insert(ids.value(i).to_string(), vec![rpm.value(i), wob.value(i)]);
            }
        }
    }
    Ok(out)
}

/// The operating-point baseline on the folds of the first level's windows (every level holds
/// the same windows in the same folds; the setpoints do not depend on the noise).
fn operating_point_baseline(
    windows: &WindowsTable,
    setpoints: &BTreeMap<String, Vec<f64>>,
    labels: &[String],
) -> Result<CrossValReport, StageError> {
    let (mut points, mut truth, mut fold) = (Vec::new(), Vec::new(), Vec::new());
    if let Some(level) = windows.level_order().first() {
        for (f, ws) in &windows.levels[level].folds {
            for w in ws {
                let p = setpoints.get(&w.run_id).ok_or_else(|| {
                    StageError::data(
                        "runs",
                        Some("run_id"),
                        None,
                        format!("no row for run `{}` of `windows`", w.run_id),
                    )
                })?;
                let t = labels.iter().position(|l| *l == w.label).expect("labels come from the windows");
                points.push(p.clone());
                truth.push(t);
                fold.push(*f);
            }
        }
    }
    Ok(operating_point_cv(&points, &truth, &fold, windows.k(), labels)?)
}

fn fold_name(fold: Option<usize>) -> String {
    fold.map_or(FOLD_POOLED.to_string(), |f| f.to_string())
}

impl Stage for EvaluateStage {
    fn name(&self) -> &str {
        "evaluate"
    }
    fn inputs(&self) -> Vec<StageInput> {
        let mut v = vec![
            StageInput::Dataset("windows".into()),
            StageInput::Dataset("models".into()),
            StageInput::Dataset("runs".into()),
        ];
        if let Some(b) = &self.config.baseline {
            v.push(StageInput::File(b.clone()));
        }
        v
    }
    fn outputs(&self) -> Vec<String> {
        vec!["confusion".into(), "metrics".into(), "predictions".into()]
    }
    fn config(&self) -> serde_json::Value {
        serde_json::to_value(&self.config).expect("config serialises")
    }
    fn run(&self, ctx: &mut StageContext) -> Result<(), StageError> {
        let windows = read_windows(&ctx.open("windows")?)?;
        let models = read_models(&ctx.open("models")?)?;
        let mut labels: Vec<String> = windows
            .levels
            .values()
            .flat_map(|l| l.folds.values().flatten().map(|w| w.label.clone()))
            .collect::<std::collections::BTreeSet<_>>()
            .into_iter()
            .collect();
        labels.sort_by_key(|l| label_key(l));
        let clean = NoiseSpec::None.level_name();
        let mut reports: Vec<(String, bool, CrossValReport)> = Vec::new();
        let mut predictions: Vec<Vec<Prediction>> = Vec::new();
        for level in windows.level_order() {
            let fault = windows.levels[&level].fault;
            let model_level = if fault { clean.as_str() } else { level.as_str() };
            let (folds, ps) = evaluate_level(&windows, &level, &labels, &models, model_level)?;
            reports.push((level, fault, CrossValReport::from_folds(folds)?));
            predictions.push(ps);
        }
        let fault_pooled: Vec<&ConfusionMatrix> = reports.iter().filter(|r| r.1).map(|r| r.2.pooled()).collect();
        let all_faults = if fault_pooled.is_empty() { None } else { Some(ConfusionMatrix::sum(fault_pooled)?) };
        let levels: Vec<NoiseLevelMetrics> = reports
            .iter()
            .map(|(level, fault, r)| {
                let faults = if *fault {
                    Some(r.pooled())
                } else if *level == clean {
                    all_faults.as_ref()
                } else {
                    None
                };
                NoiseLevelMetrics::from_confusion(level.clone(), r.pooled(), faults)
            })
            .collect();
        let mut summary = MetricsSummary::new(levels)?;
        let baseline = operating_point_baseline(&windows, &read_setpoints(ctx)?, &labels)?;
        summary.operating_point_baseline =
            Some(NoiseLevelMetrics::from_confusion(OPERATING_POINT_BASELINE, baseline.pooled(), None));
        for l in &summary.levels {
            tracing::info!(noise = %l.noise_level, macro_f1 = l.macro_f1, accuracy = l.accuracy, unknown_rate = l.unknown_rate, "evaluated");
        }
        let json = serde_json::to_string_pretty(&summary)?;
        write_atomic(&ctx.out().join("metrics.json"), format!("{json}\n").as_bytes())?;
        if self.config.figures {
            for (level, _, r) in &reports {
                let params = HeatmapParams {
                    title: format!("Confusion matrix, noise {level}, summed over {} folds", r.folds().len()),
                    ..HeatmapParams::default()
                };
                let dir = ctx.out().join("figures");
                write_atomic(&dir.join(format!("confusion_{level}.png")), &render_png(r.pooled(), &params)?)?;
                write_atomic(&dir.join(format!("confusion_{level}.svg")), render_svg(r.pooled(), &params)?.as_bytes())?;
            }
        }
        if let Some(path) = &self.config.baseline {
            let text = std::fs::read_to_string(path).map_err(|e| StageError::io("reading baseline", path, e))?;
            let baseline = match serde_json::from_str::<MetricsSummary>(&text) {
                Ok(s) => BaselineSummary::from(&s),
                Err(_) => serde_json::from_str::<BaselineSummary>(&text).map_err(|e| {
                    StageError::file(
                        path,
                        None,
                        format!("the baseline is neither a metrics.json nor {{\"macro_f1\": {{level: value}}}}: {e}"),
                    )
                })?,
            };
            let report = check_regression(&baseline, &summary, self.config.margin)?;
            for l in &report.levels {
                tracing::info!(noise = %l.noise_level, baseline = l.baseline_macro_f1, current = ?l.current_macro_f1, status = ?l.status, "baseline");
            }
            report.into_result()?;
        }

        let (confusion, metrics) = (confusion_table(), metrics_table());
        let mut cw = ctx.writer("confusion", confusion.schema(), &["noise"])?;
        let mut mw = ctx.writer("metrics", metrics.schema(), &["noise"])?;
        let mut pw = ctx.writer("predictions", predictions_schema(), &["noise"])?;
        for ((level, _, _), preds) in reports.iter().zip(&predictions) {
            for fold in preds.chunk_by(|a, b| a.fold == b.fold) {
                pw.write(&[level], &predictions_batch(&windows.levels[level], fold)?)?;
            }
        }
        let baseline_report = (OPERATING_POINT_BASELINE.to_string(), false, baseline);
        for (level, _, r) in reports.iter().chain([&baseline_report]) {
            cw.write(&[level], &confusion.batch(&r.confusion_rows())?)?;
            let mats: Vec<(Option<usize>, &ConfusionMatrix)> =
                r.folds().iter().enumerate().map(|(i, m)| (Some(i), m)).chain([(None, r.pooled())]).collect();
            let rows: Vec<MetricsTableRow> = mats
                .into_iter()
                .flat_map(|(fold, m)| {
                    let macro_f1 = m.macro_f1();
                    metrics_rows(m, fold).into_iter().map(move |row| MetricsTableRow { row, macro_f1 })
                })
                .collect();
            mw.write(&[level], &metrics.batch(&rows)?)?;
        }
        ctx.commit(cw)?;
        ctx.commit(mw)?;
        ctx.commit(pw)?;
        Ok(())
    }
}
