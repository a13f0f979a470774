//! `train` stage: `windows`, `scalers` → `models`, `training_curves`.
//!
//! For every clean-or-noisy level × fold (0..k and `all`) × channel set × label, fits one GMM-HMM
//! on the set's channels of that label's training windows (all folds but the test fold,
//! re-expressed in the fold's scaler) and calibrates its `unknown` threshold. Fits run in
//! parallel; rows are written sorted by (noise, fold, channel set in declared order, label).
//! See docs/stages/ml.md.

use arrow_schema::{DataType, SchemaRef};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::io::ml::{
    FOLD_ALL, LevelWindows, Rescale, WindowRecord, envelope_splits, fold_key, label_key, read_envelope_folds,
    read_scalers, read_window_spec, read_windows,
};
use super::io::{Table, list_f64, list_f64_type, list_utf8, utf8_item};
use crate::dataset::units::plain_field;
use crate::features::{ChannelSet, StandardScaler, WindowSpec, select_frames};
use crate::hmm::{
    CovarianceType, FitReport, GmmHmm, GmmHmmParams, GmmHmmParts, GmmHmmValidParams, HmmError, RestartReport, Sequence,
    calibrate_threshold,
};
use crate::pipeline::{PipelineError, Stage, StageContext, StageError, StageInput, StageSpec};
use std::collections::BTreeMap;

/// Configuration of `[stages.train]`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// GMM-HMM hyper-parameters (`[stages.train.model]`; thesis defaults Q = 4, M = 2, full, 40 iterations).
    #[serde(default)]
    pub model: GmmHmmParams,
    /// Seed of every fit's restarts (default: the pipeline seed). `model.seed` must stay unset.
    #[serde(default)]
    pub seed: Option<u64>,
    /// Quantile of a label's calibration scores used as its `unknown` threshold (default 0.01).
    #[serde(default = "default_quantile")]
    pub unknown_quantile: f64,
    /// Subtracted from that quantile, nats per sample (default 0.5).
    #[serde(default = "default_unknown_margin")]
    pub unknown_margin: f64,
    /// Which scores calibrate the threshold (default `held_out`).
    #[serde(default)]
    pub unknown_calibration: UnknownCalibration,
    /// Channel sets to train, one model per label and set (`[[stages.train.channel_sets]]`, each
    /// `{ name, channels }` naming window channels). Default: one set `all` of every window
    /// channel. `classify` uses, per recording, the richest set whose channels it has.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub channel_sets: Vec<ChannelSet>,
}

/// Scores the `unknown` threshold is calibrated on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UnknownCalibration {
    /// Cross-fitted within the training split: the label's training runs are split in two halves
    /// (alternating in run-id order), a model fitted on each half scores the windows of the other,
    /// and the threshold is the quantile of those held-out scores. A model scores its own training
    /// windows far higher than windows of runs it has not seen (markedly so with few runs), so a
    /// threshold from its own scores flags most windows of new runs of a *known* label as unknown.
    /// Costs two extra fits per model. Labels with a single training run fall back to `training`.
    #[default]
    HeldOut,
    /// The model's own training windows (optimistic; cheap).
    Training,
}

fn default_unknown_margin() -> f64 {
    0.5
}

fn default_quantile() -> f64 {
    0.01
}

/// The `train` stage.
pub struct TrainStage {
    config: TrainConfig,
    params: GmmHmmValidParams,
}

impl TrainStage {
    /// Builds the stage from `[stages.train]`, checking every key.
    pub fn factory(spec: &StageSpec) -> Result<Box<dyn Stage>, PipelineError> {
        let mut config: TrainConfig = spec.config()?;
        if config.model.seed != GmmHmmParams::default().seed {
            return Err(
                spec.problem(&["model", "seed"], "set `stages.train.seed` instead (default: the pipeline seed)")
            );
        }
        let seed = config.seed.unwrap_or(spec.meta.seed);
        config.seed = Some(seed);
        config.model.seed = seed;
        let params = config.model.clone().check().map_err(|e| match e {
            HmmError::InvalidParam { name, reason } => spec.problem(&["model", name], reason),
            other => spec.problem(&["model"], other.to_string()),
        })?;
        if !(0.0..=1.0).contains(&config.unknown_quantile) {
            return Err(spec.problem(
                &["unknown_quantile"],
                format!("must be a quantile in [0, 1], got {}", config.unknown_quantile),
            ));
        }
        for (i, set) in config.channel_sets.iter().enumerate() {
            if set.name.is_empty() || config.channel_sets[..i].iter().any(|o| o.name == set.name) {
                return Err(spec.problem(
                    &["channel_sets"],
                    format!("set names must be unique and non-empty; `{}` is not", set.name),
                ));
            }
        }
        if !(config.unknown_margin.is_finite() && config.unknown_margin >= 0.0) {
            return Err(spec
                .problem(&["unknown_margin"], format!("must be >= 0 nats per sample, got {}", config.unknown_margin)));
        }
        Ok(Box::new(TrainStage { config, params }))
    }
}

/// One `models` row: a trained label model with its fit report.
struct ModelRow<'a> {
    channel_set: &'a str,
    label: &'a str,
    channels: &'a [String],
    parts: GmmHmmParts,
    report: FitReport,
    trained: &'a Trained,
}

impl ModelRow<'_> {
    /// The kept restart, if the fit recorded one.
    fn best(&self) -> Option<&RestartReport> {
        self.report.restarts.get(self.report.best_restart)
    }
}

/// The `models` columns: one row per (noise level, fold, label) model.
fn models_table<'a>() -> Table<[ModelRow<'a>]> {
    let list = |f: fn(&GmmHmmParts) -> &Vec<f64>| {
        move |rows: &[ModelRow<'a>]| list_f64(rows.iter().map(|r| f(&r.parts).as_slice()))
    };
    Table::<[ModelRow<'a>]>::new()
        .add_str(plain_field("channel_set", DataType::Utf8, "channel set the model was trained on"), |r| r.channel_set)
        .add_str(plain_field("label", DataType::Utf8, "label the model was trained on"), |r| r.label)
        .add_i64(plain_field("n_states", DataType::Int64, "hidden states Q"), |r| r.parts.n_states as i64)
        .add_i64(plain_field("n_mix", DataType::Int64, "Gaussian components per state M"), |r| r.parts.n_mix as i64)
        .add_i64(plain_field("n_features", DataType::Int64, "features D (= length of channels)"), |r| {
            r.parts.n_features as i64
        })
        .column(plain_field("channels", DataType::List(utf8_item()), "feature channels in frame order"), |rows| {
            list_utf8(&rows.iter().map(|r| r.channels.to_vec()).collect::<Vec<_>>())
        })
        .add_str(plain_field("covariance_type", DataType::Utf8, "`full` or `diagonal`"), |r| {
            match r.parts.covariance_type {
                CovarianceType::Full => "full",
                CovarianceType::Diagonal => "diagonal",
            }
        })
        .column(plain_field("startprob", list_f64_type(), "initial state probabilities, shape Q"), list(|p| &p.start))
        .column(
            plain_field("transmat", list_f64_type(), "transition matrix, row-major Q×Q: [i·Q + j] = P(j | i)"),
            list(|p| &p.transitions),
        )
        .column(
            plain_field("weights", list_f64_type(), "mixture weights, row-major Q×M: [i·M + k]"),
            list(|p| &p.weights),
        )
        .column(
            plain_field("means", list_f64_type(), "component means, row-major Q×M×D: [(i·M + k)·D + d]"),
            list(|p| &p.means),
        )
        .column(
            plain_field(
                "covars",
                list_f64_type(),
                "covariances, full Q×M×D×D [((i·M + k)·D + r)·D + c]; diagonal Q×M×D",
            ),
            list(|p| &p.covariances),
        )
        .add_f64(
            plain_field(
                "train_loglik",
                DataType::Float64,
                "log-likelihood of the training windows under the model, nats",
            ),
            |r| r.best().map_or(f64::NAN, |b| b.final_log_likelihood),
        )
        .add_i64(plain_field("iterations", DataType::Int64, "EM iterations of the kept restart"), |r| {
            r.best().map_or(0, |b| b.log_likelihoods.len() as i64)
        })
        .add_bool(plain_field("converged", DataType::Boolean, "kept restart stopped on the relative tolerance"), |r| {
            r.best().is_some_and(|b| b.converged)
        })
        .add_i64(plain_field("best_restart", DataType::Int64, "index of the kept restart"), |r| {
            r.report.best_restart as i64
        })
        .add_i64(plain_field("n_windows", DataType::Int64, "training windows"), |r| r.trained.n_windows as i64)
        .add_f64(
            plain_field("unknown_threshold", DataType::Float64, "calibrated unknown threshold, nats per sample"),
            |r| r.trained.threshold,
        )
}

/// Schema of `models`.
pub fn models_schema() -> SchemaRef {
    models_table().schema()
}

/// One `training_curves` row: the log-likelihood of one EM iteration of one restart.
struct CurveRow<'a> {
    channel_set: &'a str,
    label: &'a str,
    restart: usize,
    iteration: usize,
    loglik: f64,
}

/// The `training_curves` columns.
fn curves_table<'a>() -> Table<[CurveRow<'a>]> {
    Table::<[CurveRow<'a>]>::new()
        .add_str(plain_field("channel_set", DataType::Utf8, "channel set of the model"), |r| r.channel_set)
        .add_str(plain_field("label", DataType::Utf8, "label of the model"), |r| r.label)
        .add_i64(plain_field("restart", DataType::Int64, "restart index"), |r| r.restart as i64)
        .add_i64(plain_field("iteration", DataType::Int64, "EM iteration (0-based)"), |r| r.iteration as i64)
        .add_f64(
            plain_field("loglik", DataType::Float64, "training log-likelihood before that iteration's M-step, nats"),
            |r| r.loglik,
        )
}

/// Schema of `training_curves`.
pub fn curves_schema() -> SchemaRef {
    curves_table().schema()
}

/// A label's training windows (each one's frames, flattened) and the run each came from.
type LabelWindows = (Vec<Vec<f64>>, Vec<String>);

struct Task {
    noise: String,
    fold: String,
    /// Index into the stage's channel sets.
    set: usize,
    label: String,
    windows: Vec<Vec<f64>>,
    /// Run of each window (parallel to `windows`).
    runs: Vec<String>,
}

struct Trained {
    model: GmmHmm,
    threshold: f64,
    n_windows: usize,
}

fn fit_one(t: &Task, sets: &[SetPlan], params: &GmmHmmValidParams, cfg: &TrainConfig) -> Result<Trained, StageError> {
    let set = &sets[t.set];
    let d = set.channels.len();
    let ctx = |e: HmmError| {
        StageError::item(
            format!("training noise={} fold={} channel_set={} label={}", t.noise, t.fold, set.name, t.label),
            e,
        )
    };
    let seqs = t.windows.iter().map(|w| Sequence::new(w, d)).collect::<Result<Vec<_>, _>>().map_err(ctx)?;
    let model = params.fit(&seqs).map_err(ctx)?;
    let score =
        |m: &GmmHmm, s: &[Sequence<'_>]| s.iter().map(|x| m.mean_log_likelihood(x)).collect::<Result<Vec<_>, _>>();
    let mut runs: Vec<&str> = t.runs.iter().map(String::as_str).collect();
    runs.sort_unstable();
    runs.dedup();
    let scores = if cfg.unknown_calibration == UnknownCalibration::HeldOut && runs.len() >= 2 {
        // Half A = runs at even positions in run-id order, half B = the rest.
        let in_a = |run: &str| runs.binary_search(&run).map(|i| i % 2 == 0).unwrap_or(false);
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for (s, r) in seqs.iter().zip(&t.runs) {
            if in_a(r) { a.push(*s) } else { b.push(*s) }
        }
        let mut held_out = score(&params.fit(&a).map_err(ctx)?, &b).map_err(ctx)?;
        held_out.extend(score(&params.fit(&b).map_err(ctx)?, &a).map_err(ctx)?);
        held_out
    } else {
        score(&model, &seqs).map_err(ctx)?
    };
    let threshold = calibrate_threshold(&scores, cfg.unknown_quantile).map_err(ctx)? - cfg.unknown_margin;
    Ok(Trained { model, threshold, n_windows: seqs.len() })
}

impl Stage for TrainStage {
    fn name(&self) -> &str {
        "train"
    }
    fn inputs(&self) -> Vec<StageInput> {
        vec![
            StageInput::Dataset("windows".into()),
            StageInput::Dataset("scalers".into()),
            StageInput::Dataset("envelope_folds".into()),
        ]
    }
    fn outputs(&self) -> Vec<String> {
        vec!["models".into(), "training_curves".into()]
    }
    fn config(&self) -> serde_json::Value {
        serde_json::to_value(&self.config).expect("config serialises")
    }
    fn run(&self, ctx: &mut StageContext) -> Result<(), StageError> {
        let windows = read_windows(&ctx.open("windows")?)?;
        let scalers = read_scalers(&ctx.open("scalers")?)?;
        let spec = read_window_spec(&ctx.open("windows")?)?;
        let channels = windows.channels.clone();
        let sets = self.set_plans(&channels, &spec)?;
        let k = windows.k();
        let mut fold_keys: Vec<String> = (0..k).map(|f| f.to_string()).collect();
        fold_keys.push(FOLD_ALL.into());
        fold_keys.sort_by_key(|f| fold_key(f));
        let mut tasks: Vec<Task> = Vec::new();
        let plan = TaskPlan { scalers: &scalers, channels: &channels, sets: &sets };
        for (noise, level) in &windows.levels {
            if level.fault {
                continue;
            }
            for fold in &fold_keys {
                plan.push(&mut tasks, noise, fold, level, |f, _| f.to_string() != *fold)?;
            }
        }
        // Shifted-envelope folds: the training side's runs at the fold's level, in the fold's scaler.
        for ((fold, noise), (train_runs, _)) in envelope_splits(&read_envelope_folds(&ctx.open("envelope_folds")?)?) {
            let level = windows.levels.get(&noise).ok_or_else(|| {
                StageError::data("envelope_folds", Some("noise"), None, format!("no `{noise}` windows; rerun features"))
            })?;
            plan.push(&mut tasks, &noise, &fold, level, |_, w| train_runs.binary_search(&w.run_id).is_ok())?;
        }
        if tasks.is_empty() {
            return Err(StageError::data(
                "windows",
                None,
                None,
                "no clean or noisy training windows (only sensor faults?)",
            ));
        }
        // Rows of a (noise, fold) partition: by channel set in declared order, then by label.
        tasks.sort_by(|a, b| {
            (&a.noise, fold_key(&a.fold), a.set, label_key(&a.label)).cmp(&(
                &b.noise,
                fold_key(&b.fold),
                b.set,
                label_key(&b.label),
            ))
        });
        let bar = crate::progress::bar(tasks.len() as u64, "train");
        let trained: Vec<Trained> = tasks
            .par_iter()
            .map(|t| {
                let r = fit_one(t, &sets, &self.params, &self.config);
                bar.inc(1);
                r
            })
            .collect::<Result<_, _>>()?;
        bar.finish_and_clear();

        let (models, curves) = (models_table(), curves_table());
        let mut mw = ctx.writer("models", models.schema(), &["noise", "fold"])?;
        let mut cw = ctx.writer("training_curves", curves.schema(), &["noise", "fold"])?;
        let mut i = 0;
        while i < tasks.len() {
            let j = (i..tasks.len())
                .find(|&j| tasks[j].noise != tasks[i].noise || tasks[j].fold != tasks[i].fold)
                .unwrap_or(tasks.len());
            let (ts, rs) = (&tasks[i..j], &trained[i..j]);
            let rows: Vec<ModelRow> = ts
                .iter()
                .zip(rs)
                .map(|(t, r)| ModelRow {
                    channel_set: &sets[t.set].name,
                    label: &t.label,
                    channels: &sets[t.set].channels,
                    parts: r.model.to_parts(),
                    report: r.model.fit_report().cloned().unwrap_or_default(),
                    trained: r,
                })
                .collect();
            mw.write(&[&ts[0].noise, &ts[0].fold], &models.batch(&rows)?)?;
            let curve: Vec<CurveRow> = rows
                .iter()
                .flat_map(|m| {
                    m.report.restarts.iter().flat_map(move |r| {
                        r.log_likelihoods.iter().enumerate().map(move |(iteration, v)| CurveRow {
                            channel_set: m.channel_set,
                            label: m.label,
                            restart: r.restart,
                            iteration,
                            loglik: *v,
                        })
                    })
                })
                .collect();
            cw.write(&[&ts[0].noise, &ts[0].fold], &curves.batch(&curve)?)?;
            i = j;
        }
        ctx.commit(mw)?;
        ctx.commit(cw)?;
        Ok(())
    }
}

/// What every fit task of a run shares: the scalers, the window channels, the channel sets.
struct TaskPlan<'a> {
    scalers: &'a BTreeMap<String, StandardScaler>,
    channels: &'a [String],
    sets: &'a [SetPlan],
}

impl TaskPlan<'_> {
    /// Adds one task per label and channel set for `fold` at level `noise`: the windows of
    /// `level` that `train` keeps (by their test fold and record), re-expressed in `fold`'s scaler.
    fn push(
        &self,
        tasks: &mut Vec<Task>,
        noise: &str,
        fold: &str,
        level: &LevelWindows,
        train: impl Fn(usize, &WindowRecord) -> bool,
    ) -> Result<(), StageError> {
        let no_fold = |f: &str| StageError::data("scalers", None, None, format!("no fold `{f}`; rerun features"));
        let to = self.scalers.get(fold).ok_or_else(|| no_fold(fold))?;
        let mut by_label: BTreeMap<(usize, String), LabelWindows> = BTreeMap::new();
        for (f, ws) in &level.folds {
            let from = self.scalers.get(&f.to_string()).ok_or_else(|| no_fold(&f.to_string()))?;
            let map = Rescale::new(from, to, self.channels)?;
            for w in ws.iter().filter(|w| train(*f, w)) {
                let e = by_label.entry(label_key(&w.label)).or_default();
                e.0.push(map.apply(&w.frames));
                e.1.push(w.run_id.clone());
            }
        }
        let d = self.channels.len();
        for ((_, label), (windows, runs)) in by_label {
            for (i, set) in self.sets.iter().enumerate() {
                tasks.push(Task {
                    noise: noise.to_string(),
                    fold: fold.to_string(),
                    set: i,
                    label: label.clone(),
                    windows: windows.iter().map(|w| select_frames(w, d, &set.positions)).collect(),
                    runs: runs.clone(),
                });
            }
        }
        Ok(())
    }
}

/// A channel set as trained: its name, channels (window order) and their positions in a frame.
struct SetPlan {
    name: String,
    channels: Vec<String>,
    positions: Vec<usize>,
}

impl TrainStage {
    /// The configured channel sets checked against the window channels (default: one set of all).
    fn set_plans(&self, channels: &[String], spec: &WindowSpec) -> Result<Vec<SetPlan>, StageError> {
        let sets = if self.config.channel_sets.is_empty() {
            vec![ChannelSet::all(channels)]
        } else {
            self.config.channel_sets.clone()
        };
        sets.into_iter()
            .map(|set| {
                let positions = set
                    .positions(channels, spec.levels())
                    .map_err(|e| StageError::setting("stages.train.channel_sets", e))?;
                let channels = positions.iter().map(|&p| channels[p].clone()).collect();
                Ok(SetPlan { name: set.name, channels, positions })
            })
            .collect()
    }
}
