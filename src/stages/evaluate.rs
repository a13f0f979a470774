//! `evaluate` stage: `windows`, `models` → `confusion`, `metrics`, `predictions`, plus the stage-owned files
//! `<out>/figures/confusion_<noise>.{png,svg}` and `<out>/metrics.json`.
//!
//! Every test window of fold `f` is classified by the models of fold `f` (trained without it):
//! argmax of the per-sample mean log-likelihood, `unknown` below the winning label's calibrated
//! threshold. Sensor-fault windows are classified by the clean (`none`) models. An optional
//! baseline turns a macro-F1 drop beyond `margin` into a stage error, raised before the
//! datasets are committed so the failure repeats on every rerun. See docs/stages/ml.md.

use arrow_array::RecordBatch;
use arrow_schema::{DataType, SchemaRef};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;

use super::io::ml::{
    EnvelopeFoldRow, FOLD_POOLED, LevelWindows, ModelRecord, Rescale, WindowRecord, WindowsTable,
    add_classification_columns, by_channel_set, envelope_splits, label_key, read_envelope_folds, read_models,
    read_scalers, read_windows,
};
use super::io::{Table, col_f64, col_str, write_atomic};
use crate::dataset::units::{plain_field, si_field};
use crate::evaluate::{
    BaselineSummary, ChannelSetMetrics, ConfusionMatrix, ConfusionRow, CrossValReport, HeatmapParams, MetricsRow,
    MetricsSummary, NoiseLevelMetrics, OPERATING_POINT_BASELINE, ShiftMetrics, check_regression, metrics_rows,
    operating_point_cv, render_png, render_svg,
};
use crate::features::{NoiseSpec, StandardScaler, select_frames};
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

/// A row of `confusion` or `metrics` with the channel set whose models gave it.
struct SetRow<'a, R> {
    channel_set: &'a str,
    /// The `fold` value: a test fold, `pooled`, or a shifted-envelope fold's key.
    fold: String,
    row: R,
}

/// The `fold` column of `confusion` and `metrics`.
fn fold_field() -> arrow_schema::Field {
    plain_field(
        "fold",
        DataType::Utf8,
        "test fold, `pooled` for the sum over folds, or a shifted-envelope fold `shift_<axis>_<up|down>`",
    )
}

/// The `channel_set` column of `confusion`, `metrics` and `predictions`.
fn channel_set_field() -> arrow_schema::Field {
    plain_field(
        "channel_set",
        DataType::Utf8,
        "channel set of the models (`models.channel_set`); `setpoints` on the operating-point baseline's rows",
    )
}

/// The `confusion` columns: one row per (channel set, fold, true label, predicted label).
fn confusion_table<'a>() -> Table<[SetRow<'a, ConfusionRow>]> {
    Table::<[SetRow<'a, ConfusionRow>]>::new()
        .add_str(channel_set_field(), |r| r.channel_set)
        .add_str(fold_field(), |r| &r.fold)
        .add_str(plain_field("true_label", DataType::Utf8, "label of the run the window was cut from"), |r| {
            &r.row.true_label
        })
        .add_str(plain_field("predicted_label", DataType::Utf8, "decided label, or `unknown`"), |r| {
            &r.row.predicted_label
        })
        .add_i64(plain_field("count", DataType::Int64, "windows"), |r| r.row.count as i64)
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
fn metrics_table<'a>() -> Table<[SetRow<'a, MetricsTableRow>]> {
    Table::<[SetRow<'a, MetricsTableRow>]>::new()
        .add_str(channel_set_field(), |r| r.channel_set)
        .add_str(fold_field(), |r| &r.fold)
        .add_str(plain_field("label", DataType::Utf8, "label, or `macro_avg`"), |r| &r.row.row.label)
        .add_f64(plain_field("precision", DataType::Float64, "TP / predicted (macro mean on macro_avg)"), |r| {
            r.row.row.precision
        })
        .add_f64(plain_field("recall", DataType::Float64, "TP / support, unknown counts as a miss"), |r| {
            r.row.row.recall
        })
        .add_f64(plain_field("f1", DataType::Float64, "harmonic mean of precision and recall"), |r| r.row.row.f1)
        .add_i64(plain_field("support", DataType::Int64, "windows with this true label (all on macro_avg)"), |r| {
            r.row.row.support as i64
        })
        .add_f64(plain_field("accuracy", DataType::Float64, "accuracy of the fold's matrix (unknown = wrong)"), |r| {
            r.row.row.accuracy
        })
        .add_f64(plain_field("macro_f1", DataType::Float64, "macro-F1 of the fold's matrix over present labels"), |r| {
            r.row.macro_f1
        })
}

/// Schema of `metrics`.
pub fn metrics_schema() -> SchemaRef {
    metrics_table().schema()
}

/// One `predictions` row: a test window and its outcome.
struct PredictionRow<'a> {
    channel_set: &'a str,
    fold: usize,
    window: &'a WindowRecord,
    classification: &'a Classification,
}

/// The `predictions` columns: one row per test window and noise level, the per-window outcome
/// the confusion counts are summed from (columns as in classify's `recording_windows`), for a
/// classifier with `labels`.
fn predictions_table<'a>(labels: Vec<String>) -> Table<[PredictionRow<'a>]> {
    let t = Table::<[PredictionRow<'a>]>::new()
        .add_str(channel_set_field(), |r| r.channel_set)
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
    channel_set: Arc<str>,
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
    set: &EvaluatedSet,
) -> Result<(Vec<ConfusionMatrix>, Vec<Prediction>), StageError> {
    let d = windows.channels.len();
    let set_d = set.channels.len();
    let set_name: Arc<str> = Arc::from(set.name.as_str());
    let lw = &windows.levels[level];
    let mut out = Vec::new();
    let mut predictions = Vec::new();
    for f in 0..windows.k() {
        let mut cm = ConfusionMatrix::new(labels.to_vec())?;
        let ws = lw.folds.get(&f).map(Vec::as_slice).unwrap_or(&[]);
        if !ws.is_empty() {
            let all = models.get(&(model_level.to_string(), f.to_string())).map(Vec::as_slice).unwrap_or(&[]);
            let ms = by_channel_set(all).into_iter().find(|(name, _)| *name == set.name).map(|(_, m)| m).ok_or_else(
                || {
                    StageError::data(
                        "models",
                        None,
                        None,
                        format!("no models for noise={model_level} fold={f} channel_set={}; rerun train", set.name),
                    )
                },
            )?;
            if let Some(m) = ms.iter().find(|m| m.channels != set.channels) {
                return Err(StageError::data(
                    "models",
                    Some("channels"),
                    None,
                    format!(
                        "noise={model_level} fold={f} channel_set={} label={}: channels {:?} differ from {:?}",
                        set.name, m.label, m.channels, set.channels
                    ),
                ));
            }
            let clf = classifier(ms)?;
            let model_labels = Arc::new(clf.labels().to_vec());
            let preds: Vec<Classification> = ws
                .par_iter()
                .map(|w| -> Result<Classification, StageError> {
                    let frames = select_frames(&w.frames, d, &set.positions);
                    Ok(clf.classify(&Sequence::new(&frames, set_d)?)?)
                })
                .collect::<Result<_, _>>()?;
            for (i, (w, c)) in ws.iter().zip(preds).enumerate() {
                let predicted = c.label.map_or(crate::evaluate::UNKNOWN, |i| clf.labels()[i].as_str());
                cm.add(&w.label, predicted)?;
                predictions.push(Prediction {
                    channel_set: set_name.clone(),
                    fold: f,
                    window: i,
                    classification: c,
                    labels: model_labels.clone(),
                });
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
            channel_set: &p.channel_set,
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

/// Classifies the test runs of a shifted-envelope fold (`fold`, at level `noise`) with that
/// fold's models of `set`, each window re-expressed in the fold's scaler.
#[allow(clippy::too_many_arguments)]
fn evaluate_shift(
    windows: &WindowsTable,
    noise: &str,
    fold: &str,
    test_runs: &[String],
    labels: &[String],
    models: &BTreeMap<(String, String), Vec<ModelRecord>>,
    scalers: &BTreeMap<String, StandardScaler>,
    set: &EvaluatedSet,
) -> Result<ConfusionMatrix, StageError> {
    let missing = |what: &str| {
        StageError::data(what, None, None, format!("no fold `{fold}` at noise={noise}; rerun features and train"))
    };
    let level = windows.levels.get(noise).ok_or_else(|| missing("windows"))?;
    let to = scalers.get(fold).ok_or_else(|| missing("scalers"))?;
    let all = models.get(&(noise.to_string(), fold.to_string())).ok_or_else(|| missing("models"))?;
    let ms = by_channel_set(all)
        .into_iter()
        .find(|(n, _)| *n == set.name)
        .map(|(_, m)| m)
        .ok_or_else(|| missing("models"))?;
    let clf = classifier(ms)?;
    let (d, set_d) = (windows.channels.len(), set.channels.len());
    let mut cm = ConfusionMatrix::new(labels.to_vec())?;
    for (f, ws) in &level.folds {
        let from = scalers.get(&f.to_string()).ok_or_else(|| missing("scalers"))?;
        let map = Rescale::new(from, to, &windows.channels)?;
        let test: Vec<&WindowRecord> = ws.iter().filter(|w| test_runs.binary_search(&w.run_id).is_ok()).collect();
        let preds: Vec<Classification> = test
            .par_iter()
            .map(|w| -> Result<Classification, StageError> {
                let frames = select_frames(&map.apply(&w.frames), d, &set.positions);
                Ok(clf.classify(&Sequence::new(&frames, set_d)?)?)
            })
            .collect::<Result<_, _>>()?;
        for (w, c) in test.iter().zip(preds) {
            cm.add(&w.label, c.label.map_or(crate::evaluate::UNKNOWN, |i| clf.labels()[i].as_str()))?;
        }
    }
    Ok(cm)
}

/// A trained channel set as evaluated: name, channels and their positions in a window's frames.
struct EvaluatedSet {
    name: String,
    channels: Vec<String>,
    positions: Vec<usize>,
}

/// The channel sets of the models, in stored (declared) order, with their frame positions.
fn evaluated_sets(
    models: &BTreeMap<(String, String), Vec<ModelRecord>>,
    channels: &[String],
) -> Result<Vec<EvaluatedSet>, StageError> {
    let first = models.values().next().ok_or_else(|| StageError::data("models", None, None, "no models; run train"))?;
    by_channel_set(first)
        .into_iter()
        .map(|(name, ms)| {
            let set = &ms[0].channels;
            let positions = set
                .iter()
                .map(|c| channels.iter().position(|w| w == c))
                .collect::<Option<Vec<usize>>>()
                .filter(|p| p.windows(2).all(|w| w[0] < w[1]))
                .ok_or_else(|| {
                    StageError::data(
                        "models",
                        Some("channels"),
                        None,
                        format!("channel set `{name}`: {set:?} are not window channels {channels:?} in window order"),
                    )
                })?;
            Ok(EvaluatedSet { name: name.to_string(), channels: set.clone(), positions })
        })
        .collect()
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
            StageInput::Dataset("scalers".into()),
            StageInput::Dataset("envelope_folds".into()),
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
        let sets = evaluated_sets(&models, &windows.channels)?;
        let mut labels: Vec<String> = windows
            .levels
            .values()
            .flat_map(|l| l.folds.values().flatten().map(|w| w.label.clone()))
            .collect::<std::collections::BTreeSet<_>>()
            .into_iter()
            .collect();
        labels.sort_by_key(|l| label_key(l));
        let clean = NoiseSpec::None.level_name();
        // Per channel set (declared order): one report per level, and the windows' outcomes.
        let mut per_set: Vec<SetReports> = Vec::new();
        for set in &sets {
            let mut reports: Vec<(String, bool, CrossValReport)> = Vec::new();
            let mut predictions: Vec<Vec<Prediction>> = Vec::new();
            for level in windows.level_order() {
                let fault = windows.levels[&level].fault;
                let model_level = if fault { clean.as_str() } else { level.as_str() };
                let (folds, ps) = evaluate_level(&windows, &level, &labels, &models, model_level, set)?;
                reports.push((level, fault, CrossValReport::from_folds(folds)?));
                predictions.push(ps);
            }
            let levels = level_metrics(&reports, &clean)?;
            per_set.push(SetReports { reports, predictions, levels });
        }
        // Shifted-envelope folds, every set: (set, fold, noise, matrix) in fold-key order.
        let shifts = envelope_splits(&read_envelope_folds(&ctx.open("envelope_folds")?)?);
        let scalers = if shifts.is_empty() { BTreeMap::new() } else { read_scalers(&ctx.open("scalers")?)? };
        let mut shifted: Vec<(usize, String, String, ConfusionMatrix)> = Vec::new();
        for (i, set) in sets.iter().enumerate() {
            for ((fold, noise), (_, test_runs)) in &shifts {
                let cm = evaluate_shift(&windows, noise, fold, test_runs, &labels, &models, &scalers, set)?;
                shifted.push((i, fold.clone(), noise.clone(), cm));
            }
        }
        let primary = &per_set[0];
        let mut summary = MetricsSummary::new(primary.levels.clone())?;
        summary.envelope_shift = shift_metrics(&read_envelope_folds(&ctx.open("envelope_folds")?)?, &shifted);
        if sets.len() > 1 {
            summary.channel_sets = sets
                .iter()
                .zip(&per_set)
                .map(|(set, r)| ChannelSetMetrics {
                    name: set.name.clone(),
                    channels: set.channels.clone(),
                    levels: r.levels.clone(),
                })
                .collect();
        }
        let baseline = operating_point_baseline(&windows, &read_setpoints(ctx)?, &labels)?;
        summary.operating_point_baseline =
            Some(NoiseLevelMetrics::from_confusion(OPERATING_POINT_BASELINE, baseline.pooled(), None));
        for (set, r) in sets.iter().zip(&per_set) {
            for l in &r.levels {
                tracing::info!(channel_set = %set.name, noise = %l.noise_level, macro_f1 = l.macro_f1, accuracy = l.accuracy, unknown_rate = l.unknown_rate, "evaluated");
            }
        }
        let json = serde_json::to_string_pretty(&summary)?;
        write_atomic(&ctx.out().join("metrics.json"), format!("{json}\n").as_bytes())?;
        if self.config.figures {
            for (level, _, r) in &primary.reports {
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
        // Partitions are by level; within one, rows by channel set in declared order.
        for (i, level) in windows.level_order().iter().enumerate() {
            for r in &per_set {
                for fold in r.predictions[i].chunk_by(|a, b| a.fold == b.fold) {
                    pw.write(&[level], &predictions_batch(&windows.levels[level], fold)?)?;
                }
            }
        }
        let baseline_report = (OPERATING_POINT_BASELINE.to_string(), false, baseline);
        let mut entries: Vec<(&str, &(String, bool, CrossValReport))> = Vec::new();
        for i in 0..primary.reports.len() {
            entries.extend(sets.iter().zip(&per_set).map(|(set, r)| (set.name.as_str(), &r.reports[i])));
        }
        entries.push((BASELINE_CHANNEL_SET, &baseline_report));
        for (set, (level, _, r)) in entries {
            let rows: Vec<SetRow<ConfusionRow>> = r
                .confusion_rows()
                .into_iter()
                .map(|row| SetRow { channel_set: set, fold: fold_name(row.fold), row })
                .collect();
            cw.write(&[level], &confusion.batch(&rows)?)?;
            let mats: Vec<(Option<usize>, &ConfusionMatrix)> =
                r.folds().iter().enumerate().map(|(i, m)| (Some(i), m)).chain([(None, r.pooled())]).collect();
            let rows: Vec<SetRow<MetricsTableRow>> = mats
                .into_iter()
                .flat_map(|(fold, m)| {
                    let macro_f1 = m.macro_f1();
                    metrics_rows(m, fold).into_iter().map(move |row| SetRow {
                        channel_set: set,
                        fold: fold_name(row.fold),
                        row: MetricsTableRow { row, macro_f1 },
                    })
                })
                .collect();
            mw.write(&[level], &metrics.batch(&rows)?)?;
        }
        for (set, fold, noise, cm) in &shifted {
            let set = sets[*set].name.as_str();
            let rows: Vec<SetRow<ConfusionRow>> =
                cm.to_rows(None).into_iter().map(|row| SetRow { channel_set: set, fold: fold.clone(), row }).collect();
            cw.write(&[noise], &confusion.batch(&rows)?)?;
            let macro_f1 = cm.macro_f1();
            let rows: Vec<SetRow<MetricsTableRow>> = metrics_rows(cm, None)
                .into_iter()
                .map(|row| SetRow { channel_set: set, fold: fold.clone(), row: MetricsTableRow { row, macro_f1 } })
                .collect();
            mw.write(&[noise], &metrics.batch(&rows)?)?;
        }
        ctx.commit(cw)?;
        ctx.commit(mw)?;
        ctx.commit(pw)?;
        Ok(())
    }
}

/// The first channel set's shifted-envelope results for `metrics.json`, fold by fold.
fn shift_metrics(rows: &[EnvelopeFoldRow], shifted: &[(usize, String, String, ConfusionMatrix)]) -> Vec<ShiftMetrics> {
    let mut out: Vec<ShiftMetrics> = Vec::new();
    for (_, fold, noise, cm) in shifted.iter().filter(|s| s.0 == 0) {
        let level = NoiseLevelMetrics::from_confusion(noise.clone(), cm, None);
        if let Some(m) = out.iter_mut().find(|m| m.fold == *fold) {
            m.levels.push(level);
            continue;
        }
        let axis = rows.iter().find(|r| r.fold == *fold).map(|r| r.axis.clone()).unwrap_or_default();
        let trained_on = if fold.ends_with("_up") { "low" } else { "high" };
        out.push(ShiftMetrics {
            fold: fold.clone(),
            axis,
            trained_on: trained_on.into(),
            tested_on: if trained_on == "low" { "high" } else { "low" }.into(),
            levels: vec![level],
        });
    }
    out
}

/// `channel_set` of the operating-point baseline's rows: it sees the run setpoints only.
const BASELINE_CHANNEL_SET: &str = "setpoints";

/// One channel set's evaluation: per level (in level order) its report, window outcomes and
/// headline metrics.
struct SetReports {
    reports: Vec<(String, bool, CrossValReport)>,
    predictions: Vec<Vec<Prediction>>,
    levels: Vec<NoiseLevelMetrics>,
}

/// Headline metrics per level; the clean level carries the accuracy under all sensor faults.
fn level_metrics(
    reports: &[(String, bool, CrossValReport)],
    clean: &str,
) -> Result<Vec<NoiseLevelMetrics>, StageError> {
    let fault_pooled: Vec<&ConfusionMatrix> = reports.iter().filter(|r| r.1).map(|r| r.2.pooled()).collect();
    let all_faults = if fault_pooled.is_empty() { None } else { Some(ConfusionMatrix::sum(fault_pooled)?) };
    Ok(reports
        .iter()
        .map(|(level, fault, r)| {
            let faults = if *fault {
                Some(r.pooled())
            } else if level == clean {
                all_faults.as_ref()
            } else {
                None
            };
            NoiseLevelMetrics::from_confusion(level.clone(), r.pooled(), faults)
        })
        .collect())
}
