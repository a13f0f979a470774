//! The learning datasets' contracts, shared by the `features`, `train`, `evaluate`, `classify`
//! and `life` stages: the readers of `windows`, `scalers` and `models`, the per-window
//! classification columns, and the sort keys of labels and folds.
//!
//! Layout contract (see docs/stages/ml.md): a window is stored once, in the
//! `fold=<f>` partition of the fold it is a *test* window of, with every channel
//! z-scored by the scaler of fold `f` (fitted on the clean windows of the other
//! folds). Training for fold `g` re-expresses a window of fold `f ≠ g` in
//! scaler `g` with the exact affine map [`Rescale`].

use arrow_array::{ArrayRef, ListArray, cast::AsArray};
use arrow_schema::{DataType, Field};
use std::collections::BTreeMap;
use std::sync::Arc;

use super::columns::{
    bools, col_bool, col_f64, col_i64, col_list, col_str, floats, list_f64, list_f64_type, list_row_f64, list_utf8,
    partition_value, strings, utf8_item,
};
use super::table::Table;
use crate::dataset::units::plain_field;
use crate::dataset::{Dataset, read_file};
use crate::features::{DEFAULT_CHANNEL_SET, ScalerRow, StandardScaler, WindowSpec};
use crate::hmm::{Classification, CovarianceType, GmmHmm, GmmHmmParts};
use crate::pipeline::StageError;
use crate::scenario::Label;

/// Fold key of the scaler and models fitted on every window (used by `classify`).
pub const FOLD_ALL: &str = "all";
/// Fold key of the rows summed over all test folds in `confusion` and `metrics`.
pub const FOLD_POOLED: &str = "pooled";

/// Builds one [`classification_fields`] column from the windows' classifications.
type ClassificationValues = fn(&[String], &[&Classification]) -> ArrayRef;

fn label_name(labels: &[String], i: Option<usize>) -> &str {
    i.map_or(crate::evaluate::UNKNOWN, |i| labels[i].as_str())
}

/// The per-window classification columns shared by classify's `recording_windows` and
/// evaluate's `predictions`, in schema order, each with its value builder.
fn classification_table() -> Vec<(Field, ClassificationValues)> {
    vec![
        (plain_field("predicted_label", DataType::Utf8, "decided label, or `unknown`"), |l, cs| {
            strings(cs.iter().map(|c| label_name(l, c.label)))
        }),
        (plain_field("best_label", DataType::Utf8, "label with the highest score (also when unknown)"), |l, cs| {
            strings(cs.iter().map(|c| label_name(l, Some(c.best))))
        }),
        (plain_field("posterior", DataType::Float64, "posterior probability of best_label"), |_, cs| {
            floats(cs.iter().map(|c| c.probabilities[c.best]))
        }),
        (plain_field("unknown", DataType::Boolean, "best score below best_label's calibrated threshold"), |_, cs| {
            bools(cs.iter().map(|c| c.label.is_none()))
        }),
        (plain_field("best_mean_log_likelihood", DataType::Float64, "best label's score, nats per sample"), |_, cs| {
            floats(cs.iter().map(|c| c.mean_log_likelihoods[c.best]))
        }),
        (
            plain_field("labels", DataType::List(utf8_item()), "model labels, the order of the list columns below"),
            |l, cs| list_utf8(&vec![l.to_vec(); cs.len()]),
        ),
        (plain_field("log_likelihood", list_f64_type(), "ln P(window | model) per label, nats"), |_, cs| {
            list_f64(cs.iter().map(|c| c.log_likelihoods.as_slice()))
        }),
        (plain_field("posteriors", list_f64_type(), "P(label | window) per label (softmax, equal priors)"), |_, cs| {
            list_f64(cs.iter().map(|c| c.probabilities.as_slice()))
        }),
    ]
}

/// The per-window classification columns shared by classify's `recording_windows` and
/// evaluate's `predictions`, in schema order.
pub fn classification_fields() -> Vec<Field> {
    classification_table().into_iter().map(|(f, _)| f).collect()
}

/// The [`classification_fields`] columns of windows classified by a classifier with `labels`.
pub fn classification_columns(labels: &[String], cs: &[&Classification]) -> Vec<ArrayRef> {
    classification_table().iter().map(|(_, values)| values(labels, cs)).collect()
}

/// Appends the [`classification_fields`] columns to `table`, for a classifier with `labels`;
/// `get` gives the classifications of the windows a batch is built from.
pub fn add_classification_columns<R: ?Sized>(
    mut table: Table<R>,
    labels: Vec<String>,
    get: impl for<'a> Fn(&'a R) -> Vec<&'a Classification> + Send + Sync + 'static,
) -> Table<R> {
    let labels = Arc::new(labels);
    let get = Arc::new(get);
    for (field, values) in classification_table() {
        let (labels, get) = (labels.clone(), get.clone());
        table = table.column(field, move |r| values(&labels, &get(r)));
    }
    table
}

/// Sort key of a label: the drilltwin labels in [`Label::ALL`] order, then any other label by name.
pub fn label_key(label: &str) -> (usize, String) {
    (label.parse::<Label>().map_or(Label::ALL.len(), Label::index), label.to_string())
}

/// Sort key of a fold partition value: numeric folds in order, then `all`/others by name.
pub fn fold_key(fold: &str) -> (u64, String) {
    (fold.parse::<u64>().unwrap_or(u64::MAX), fold.to_string())
}

/// One window read back from `windows`.
#[derive(Debug, Clone)]
pub struct WindowRecord {
    /// `<run_id>/w<index>`.
    pub window_id: String,
    /// Simulation run.
    pub run_id: String,
    /// Measured label of the run.
    pub label: String,
    /// Start time within the run, s.
    pub t_start_s: f64,
    /// Row-major `T × D` samples (the layout [`crate::hmm::Sequence`] views), scaled by the
    /// scaler of the window's own fold.
    pub frames: Vec<f64>,
}

/// The windows of one noise level.
#[derive(Debug, Clone, Default)]
pub struct LevelWindows {
    /// True for sensor-fault levels (evaluation only, never trained on).
    pub fault: bool,
    /// Test fold → its windows, in stored order.
    pub folds: BTreeMap<usize, Vec<WindowRecord>>,
}

/// The whole `windows` dataset in memory.
#[derive(Debug, Clone, Default)]
pub struct WindowsTable {
    /// Channel (list column) names, in column order: the `D` of the frames.
    pub channels: Vec<String>,
    /// Noise level name → windows; iterate with [`WindowsTable::level_order`].
    pub levels: BTreeMap<String, LevelWindows>,
    /// Level names in the order the features stage configured them (clean noise levels, then faults).
    pub order: Vec<String>,
}

impl WindowsTable {
    /// Level names: configured order, then any level found only on disk.
    pub fn level_order(&self) -> Vec<String> {
        let mut v: Vec<String> = self.order.iter().filter(|l| self.levels.contains_key(*l)).cloned().collect();
        let rest: Vec<String> = self.levels.keys().filter(|l| !v.contains(l)).cloned().collect();
        v.extend(rest);
        v
    }
    /// Number of test folds (largest fold index + 1).
    pub fn k(&self) -> usize {
        self.levels.values().flat_map(|l| l.folds.keys()).max().map_or(0, |m| m + 1)
    }
}

/// Fixed (non-channel) columns of `windows`.
pub const WINDOW_META_COLUMNS: [&str; 6] = ["window_id", "run_id", "label", "window", "t_start_s", "fault"];

/// The window contract recorded by the features stage in the manifest of `ds` (`windows` or
/// `scalers`): the one way every stage learns how the training windows were cut. Errors, naming
/// the dataset, if the manifest is missing, records no contract (written by an older drilltwin or
/// by another stage) or records an inconsistent one.
pub fn read_window_spec(ds: &Dataset) -> Result<WindowSpec, StageError> {
    let what = ds.root.display().to_string();
    let manifest = ds.manifest.as_ref().ok_or_else(|| {
        StageError::data(
            &what,
            None,
            None,
            "no _manifest.json, so the window contract of training is unknown; rerun the features stage",
        )
    })?;
    let spec = manifest.window_spec.clone().ok_or_else(|| {
        StageError::data(
            &what,
            None,
            None,
            format!(
                "the manifest (stage `{}`) records no window_spec, the window contract of training; it was \
                 written before drilltwin recorded it, or not by the features stage: rerun features (and train)",
                manifest.stage
            ),
        )
    })?;
    spec.check()
        .map_err(|e| StageError::data(&what, None, None, format!("manifest window_spec: {e}; rerun features")))?;
    Ok(spec)
}

/// Reads `windows` (partitioned by noise, fold). Its level order and channels come from the
/// manifest's window contract ([`read_window_spec`]); every row must have the contract's
/// channels and window length.
pub fn read_windows(ds: &Dataset) -> Result<WindowsTable, StageError> {
    let spec = read_window_spec(ds)?;
    let mut table =
        WindowsTable { channels: spec.output_channels().to_vec(), order: spec.level_names(), ..Default::default() };
    for f in &ds.files {
        let what = f.path.display().to_string();
        let noise = partition_value(f, "noise")?.to_string();
        let fold_s = partition_value(f, "fold")?;
        let fold: usize = fold_s.parse().map_err(|_| {
            StageError::data(&what, None, None, format!("fold partition `{fold_s}` is not a fold number"))
        })?;
        for b in read_file(f)? {
            let channels: Vec<String> = b
                .schema()
                .fields()
                .iter()
                .filter(|fl| matches!(fl.data_type(), DataType::List(_)))
                .map(|fl| fl.name().clone())
                .collect();
            if table.channels != channels {
                return Err(StageError::data(
                    &what,
                    None,
                    None,
                    format!("channels {channels:?} differ from the window contract's {:?}", table.channels),
                ));
            }
            let ids = col_str(&b, "window_id", &what)?;
            let runs = col_str(&b, "run_id", &what)?;
            let labels = col_str(&b, "label", &what)?;
            let t0 = col_f64(&b, "t_start_s", &what)?;
            let fault = col_bool(&b, "fault", &what)?;
            let lists = channels.iter().map(|c| col_list(&b, c, &what)).collect::<Result<Vec<_>, _>>()?;
            let level = table.levels.entry(noise.clone()).or_default();
            let out = level.folds.entry(fold).or_default();
            for i in 0..b.num_rows() {
                level.fault = fault.value(i);
                let rows = channels
                    .iter()
                    .zip(&lists)
                    .map(|(c, l)| list_row_f64(l, i, &what, c))
                    .collect::<Result<Vec<_>, _>>()?;
                let t = spec.length();
                if let Some(c) = rows.iter().position(|r| r.len() != t) {
                    return Err(StageError::data(
                        &what,
                        Some(&channels[c]),
                        Some(i),
                        format!("has {} samples, expected {t}", rows[c].len()),
                    ));
                }
                let d = rows.len();
                let mut frames = vec![0.0; t * d];
                for (c, r) in rows.iter().enumerate() {
                    for (s, v) in r.iter().enumerate() {
                        frames[s * d + c] = *v;
                    }
                }
                out.push(WindowRecord {
                    window_id: ids.value(i).to_string(),
                    run_id: runs.value(i).to_string(),
                    label: labels.value(i).to_string(),
                    t_start_s: t0.value(i),
                    frames,
                });
            }
        }
    }
    Ok(table)
}

/// Reads `scalers` (partitioned by fold) into fold key → scaler.
pub fn read_scalers(ds: &Dataset) -> Result<BTreeMap<String, StandardScaler>, StageError> {
    let mut rows: BTreeMap<String, Vec<ScalerRow>> = BTreeMap::new();
    for f in &ds.files {
        let what = f.path.display().to_string();
        let fold = partition_value(f, "fold")?.to_string();
        for b in read_file(f)? {
            let ch = col_str(&b, "channel", &what)?;
            let mean = col_f64(&b, "mean", &what)?;
            let std = col_f64(&b, "std", &what)?;
            let constant = col_bool(&b, "constant", &what)?;
            let e = rows.entry(fold.clone()).or_default();
            for i in 0..b.num_rows() {
                e.push(ScalerRow {
                    channel: ch.value(i).to_string(),
                    mean: mean.value(i),
                    std: std.value(i),
                    constant: constant.value(i),
                });
            }
        }
    }
    rows.into_iter()
        .map(|(fold, r)| {
            StandardScaler::from_rows(r)
                .map(|s| (fold.clone(), s))
                .map_err(|e| StageError::item(format!("scalers fold={fold}"), e))
        })
        .collect()
}

/// The exact affine map from one fold's z-scores to another's:
/// `y = x · std_from / std_to + (mean_from − mean_to) / std_to` per channel.
#[derive(Debug, Clone)]
pub struct Rescale {
    scale: Vec<f64>,
    shift: Vec<f64>,
}

impl Rescale {
    /// The map from `from`-scaled to `to`-scaled values. Errors if the channel lists differ.
    pub fn new(from: &StandardScaler, to: &StandardScaler, channels: &[String]) -> Result<Self, StageError> {
        for s in [from, to] {
            let names: Vec<&str> = s.rows().iter().map(|r| r.channel.as_str()).collect();
            if names != channels.iter().map(String::as_str).collect::<Vec<_>>() {
                return Err(StageError::data(
                    "scalers",
                    Some("channel"),
                    None,
                    format!("scaler channels {names:?} do not match window channels {channels:?}"),
                ));
            }
        }
        let (scale, shift) =
            from.rows().iter().zip(to.rows()).map(|(f, t)| (f.std / t.std, (f.mean - t.mean) / t.std)).unzip();
        Ok(Self { scale, shift })
    }
    /// Applies the map to row-major frames.
    pub fn apply(&self, frames: &[f64]) -> Vec<f64> {
        let d = self.scale.len();
        frames.iter().enumerate().map(|(i, x)| x * self.scale[i % d] + self.shift[i % d]).collect()
    }
}

/// One trained label model read back from `models`.
#[derive(Debug, Clone)]
pub struct ModelRecord {
    /// Channel set the model was trained on ([`DEFAULT_CHANNEL_SET`] for models written before
    /// channel sets existed).
    pub channel_set: String,
    /// Label the model was trained on.
    pub label: String,
    /// Feature channels, in frame order.
    pub channels: Vec<String>,
    /// The model.
    pub model: GmmHmm,
    /// Calibrated `unknown` threshold, nats per sample.
    pub unknown_threshold: f64,
}

/// Reads `models` into `(noise, fold)` → models, grouped by channel set in stored (declared)
/// order and in canonical label order within a set.
pub fn read_models(ds: &Dataset) -> Result<BTreeMap<(String, String), Vec<ModelRecord>>, StageError> {
    let mut out: BTreeMap<(String, String), Vec<ModelRecord>> = BTreeMap::new();
    for f in &ds.files {
        let what = f.path.display().to_string();
        let key = (partition_value(f, "noise")?.to_string(), partition_value(f, "fold")?.to_string());
        for b in read_file(f)? {
            let label = col_str(&b, "label", &what)?;
            let q = col_i64(&b, "n_states", &what)?;
            let m = col_i64(&b, "n_mix", &what)?;
            let ct = col_str(&b, "covariance_type", &what)?;
            let chans = col_list(&b, "channels", &what)?;
            let lists: Vec<&ListArray> = ["startprob", "transmat", "weights", "means", "covars"]
                .iter()
                .map(|c| col_list(&b, c, &what))
                .collect::<Result<_, _>>()?;
            let thr = col_f64(&b, "unknown_threshold", &what)?;
            let sets = b.column_by_name("channel_set").map(|_| col_str(&b, "channel_set", &what)).transpose()?;
            for i in 0..b.num_rows() {
                let row = |j: usize, name: &str| list_row_f64(lists[j], i, &what, name);
                let count = |v: i64, name: &str| {
                    usize::try_from(v)
                        .map_err(|_| StageError::data(&what, Some(name), Some(i), format!("bad {name}: {v}")))
                };
                let channels: Vec<String> =
                    chans.value(i).as_string::<i32>().iter().map(|s| s.unwrap_or_default().to_string()).collect();
                let covariance_type = match ct.value(i) {
                    "full" => CovarianceType::Full,
                    "diagonal" => CovarianceType::Diagonal,
                    other => {
                        return Err(StageError::data(
                            &what,
                            Some("covariance_type"),
                            Some(i),
                            format!("unknown covariance_type `{other}`"),
                        ));
                    }
                };
                let parts = GmmHmmParts {
                    n_states: count(q.value(i), "n_states")?,
                    n_mix: count(m.value(i), "n_mix")?,
                    n_features: channels.len(),
                    covariance_type,
                    start: row(0, "startprob")?,
                    transitions: row(1, "transmat")?,
                    weights: row(2, "weights")?,
                    means: row(3, "means")?,
                    covariances: row(4, "covars")?,
                };
                let model = GmmHmm::from_parts(parts)
                    .map_err(|e| StageError::item(format!("{what}: row {i} (label `{}`)", label.value(i)), e))?;
                out.entry(key.clone()).or_default().push(ModelRecord {
                    channel_set: sets.map_or(DEFAULT_CHANNEL_SET, |s| s.value(i)).to_string(),
                    label: label.value(i).to_string(),
                    channels,
                    model,
                    unknown_threshold: thr.value(i),
                });
            }
        }
    }
    for v in out.values_mut() {
        let mut order: Vec<String> = Vec::new();
        for r in v.iter() {
            if !order.contains(&r.channel_set) {
                order.push(r.channel_set.clone());
            }
        }
        v.sort_by_cached_key(|r| (order.iter().position(|s| *s == r.channel_set), label_key(&r.label)));
    }
    Ok(out)
}

/// Models of one `(noise, fold)` split into channel sets, in stored order: `(set name, models)`.
pub fn by_channel_set(models: &[ModelRecord]) -> Vec<(&str, &[ModelRecord])> {
    models.chunk_by(|a, b| a.channel_set == b.channel_set).map(|c| (c[0].channel_set.as_str(), c)).collect()
}

/// One row of `envelope_folds`: a run's role in one shifted-envelope fold at one noise level.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvelopeFoldRow {
    /// Fold key, `shift_<axis>_<up|down>` (a `scalers` and `models` fold).
    pub fold: String,
    /// `rpm` or `wob`.
    pub axis: String,
    /// Noise level the fold is trained and tested at.
    pub noise: String,
    /// The run.
    pub run_id: String,
    /// Its label.
    pub label: String,
    /// True: a training run of the fold; false: a test run.
    pub train: bool,
    /// The run's rotary-speed setpoint, rpm.
    pub rpm_setpoint: f64,
    /// The run's WOB setpoint, N.
    pub wob_n: f64,
    /// The label's median setpoint along `axis` (rpm for `rpm`, N for `wob`): the split.
    pub median: f64,
}

/// The column table of `envelope_folds` (docs/stages/ml.md, "Shifted-envelope folds").
pub fn envelope_folds_table() -> Table<[EnvelopeFoldRow]> {
    Table::<[EnvelopeFoldRow]>::new()
        .add_str(
            plain_field("fold", DataType::Utf8, "shifted-envelope fold: shift_<axis>_up trains on the low side"),
            |r| &r.fold,
        )
        .add_str(
            plain_field("axis", DataType::Utf8, "setpoint split on: rpm (runs.rpm_setpoint) or wob (runs.wob_n)"),
            |r| &r.axis,
        )
        .add_str(plain_field("noise", DataType::Utf8, "noise level the fold is trained and tested at"), |r| &r.noise)
        .add_str(plain_field("run_id", DataType::Utf8, "simulation run"), |r| &r.run_id)
        .add_str(plain_field("label", DataType::Utf8, "measured label of the run"), |r| &r.label)
        .add_str(plain_field("role", DataType::Utf8, "`train` or `test`: the run's role in the fold"), |r| {
            if r.train { "train" } else { "test" }
        })
        .add_f64(
            crate::dataset::units::field(
                "rpm_setpoint",
                DataType::Float64,
                false,
                Some("rpm"),
                "the run's top-drive setpoint",
            ),
            |r| r.rpm_setpoint,
        )
        .add_f64(crate::dataset::units::si_field("wob_n", DataType::Float64, "the run's WOB setpoint"), |r| r.wob_n)
        .add_opt_f64(
            crate::dataset::units::field(
                "median_rpm",
                DataType::Float64,
                true,
                Some("rpm"),
                "the label's median rpm setpoint (the split) on rpm folds; null on wob folds",
            ),
            |r| (r.axis == "rpm").then_some(r.median),
        )
        .add_opt_f64(
            crate::dataset::units::field(
                "median_wob_n",
                DataType::Float64,
                true,
                Some("N"),
                "the label's median WOB setpoint (the split) on wob folds; null on rpm folds",
            ),
            |r| (r.axis == "wob").then_some(r.median),
        )
}

/// Reads `envelope_folds`; an empty list if the pipeline declared no shifted folds.
pub fn read_envelope_folds(ds: &Dataset) -> Result<Vec<EnvelopeFoldRow>, StageError> {
    let mut out = Vec::new();
    for f in &ds.files {
        let what = format!("envelope_folds {}", f.rel_path);
        for b in read_file(f)? {
            let (fold, axis, noise) =
                (col_str(&b, "fold", &what)?, col_str(&b, "axis", &what)?, col_str(&b, "noise", &what)?);
            let (run, label, role) =
                (col_str(&b, "run_id", &what)?, col_str(&b, "label", &what)?, col_str(&b, "role", &what)?);
            let (rpm, wob) = (col_f64(&b, "rpm_setpoint", &what)?, col_f64(&b, "wob_n", &what)?);
            let (mr, mw) = (col_f64(&b, "median_rpm", &what)?, col_f64(&b, "median_wob_n", &what)?);
            for i in 0..b.num_rows() {
                let train = match role.value(i) {
                    "train" => true,
                    "test" => false,
                    other => {
                        return Err(StageError::data(
                            &what,
                            Some("role"),
                            Some(i),
                            format!("`train` or `test`, got `{other}`"),
                        ));
                    }
                };
                let median = if axis.value(i) == "rpm" { mr.value(i) } else { mw.value(i) };
                out.push(EnvelopeFoldRow {
                    fold: fold.value(i).to_string(),
                    axis: axis.value(i).to_string(),
                    noise: noise.value(i).to_string(),
                    run_id: run.value(i).to_string(),
                    label: label.value(i).to_string(),
                    train,
                    rpm_setpoint: rpm.value(i),
                    wob_n: wob.value(i),
                    median,
                });
            }
        }
    }
    Ok(out)
}

/// The `(fold, noise)` pairs of `envelope_folds`, in fold-key order, each with its training
/// runs and its test runs.
pub fn envelope_splits(rows: &[EnvelopeFoldRow]) -> BTreeMap<(String, String), (Vec<String>, Vec<String>)> {
    let mut out: BTreeMap<(String, String), (Vec<String>, Vec<String>)> = BTreeMap::new();
    for r in rows {
        let e = out.entry((r.fold.clone(), r.noise.clone())).or_default();
        if r.train { e.0.push(r.run_id.clone()) } else { e.1.push(r.run_id.clone()) }
    }
    for (train, test) in out.values_mut() {
        train.sort();
        test.sort();
    }
    out
}
