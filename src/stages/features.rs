//! `features` stage: `surface` → `windows`, `scalers`.
//!
//! Cuts every run into windows, assigns grouped stratified folds by run, fits one z-score
//! scaler per fold on the clean training windows, and writes each window once per noise level
//! (and sensor fault), scaled by the scaler of its own test fold. See docs/stages/ml.md.

use arrow_schema::DataType;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;

use super::io::ml::{EnvelopeFoldRow, FOLD_ALL, envelope_folds_table, label_key};
use super::io::{Table, col_f64, col_str, list_f64, list_f64_type, partition_value};
use crate::dataset::read_file;
use crate::dataset::units::{field, plain_field, si_field};
use crate::features::{
    DerivedChannel, EnvelopeAxis, EnvelopeShift, FeatureError, FoldParams, LevelMode, NoiseScale, NoiseSpec,
    STANDARD_CHANNELS, ScalerRow, StandardScaler, ValidNoiseSpec, Window, WindowParams, WindowSpec, WindowValidParams,
    split_at_label_medians,
};
use crate::pipeline::{PipelineError, Stage, StageContext, StageError, StageInput, StageSpec};

/// Configuration of `[stages.features]`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeaturesConfig {
    /// Window length, s (default 2.0).
    #[serde(default = "default_length_s")]
    pub length_s: f64,
    /// Hop between window starts, s (default 1.0).
    #[serde(default = "default_hop_s")]
    pub hop_s: f64,
    /// Surface channels to keep, in column order (default: all five).
    #[serde(default = "default_channels")]
    pub channels: Vec<String>,
    /// Derived channels appended after `channels` (default none).
    #[serde(default)]
    pub derived: Vec<DerivedChannel>,
    /// Whether windows describe only the vibration (`relative`, the default: window means
    /// removed, speed divided by its mean; see [`LevelMode`]) or keep the channels' levels, the
    /// operating point included (`absolute`, the thesis's features).
    #[serde(default = "default_levels")]
    pub levels: LevelMode,
    /// Number of cross-validation folds, ≥ 2 (default 5).
    #[serde(default = "default_k")]
    pub k: usize,
    /// Accept labels with fewer runs than folds (default false).
    #[serde(default)]
    pub allow_sparse_labels: bool,
    /// Noise levels models are trained and tested on (default none, uniform 5, 10, 20 %).
    #[serde(default = "default_noise")]
    pub noise: Vec<NoiseSpec>,
    /// Sensor faults applied to clean windows, for evaluation only (default none).
    #[serde(default)]
    pub faults: Vec<NoiseSpec>,
    /// Seed of folds and noise (default: the pipeline seed).
    #[serde(default)]
    pub seed: Option<u64>,
    /// Resample the surface signals to this rate (Hz) by block averaging before windowing; the input
    /// rate must be an integer multiple of it. Default: keep the recorded rate.
    #[serde(default)]
    pub sample_rate_hz: Option<f64>,
    /// Shifted-envelope folds (default none): along each axis, each label's runs are split at the
    /// label's median setpoint (read from `runs`), and the models of `shift_<axis>_up` are trained
    /// on the low side and tested on the high side (`down` the reverse). See [`EnvelopeShift`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub envelope_shift: Option<EnvelopeShift>,
}

fn default_length_s() -> f64 {
    2.0
}
fn default_hop_s() -> f64 {
    1.0
}
fn default_channels() -> Vec<String> {
    STANDARD_CHANNELS.iter().map(|s| s.to_string()).collect()
}
fn default_levels() -> LevelMode {
    LevelMode::Relative
}
fn default_k() -> usize {
    5
}
fn default_noise() -> Vec<NoiseSpec> {
    std::iter::once(NoiseSpec::None)
        .chain([5.0, 10.0, 20.0].map(|percent| NoiseSpec::Uniform {
            percent,
            one_sided: false,
            scale: NoiseScale::Window,
        }))
        .collect()
}

/// The `features` stage.
pub struct FeaturesStage {
    config: FeaturesConfig,
    window: WindowValidParams,
    noise: Vec<ValidNoiseSpec>,
    faults: Vec<ValidNoiseSpec>,
    seed: u64,
}

fn feature_problem(spec: &StageSpec, e: FeatureError) -> PipelineError {
    match e {
        FeatureError::InvalidParam { param, reason } => {
            let key = param.split('.').next().unwrap_or(param);
            spec.problem(&[key], reason)
        }
        other => spec.problem(&[], other.to_string()),
    }
}

impl FeaturesStage {
    /// Builds the stage from `[stages.features]`, checking every key.
    pub fn factory(spec: &StageSpec) -> Result<Box<dyn Stage>, PipelineError> {
        let mut config: FeaturesConfig = spec.config()?;
        for c in &config.channels {
            if !STANDARD_CHANNELS.contains(&c.as_str()) {
                return Err(spec.problem(
                    &["channels"],
                    format!("unknown channel `{c}`; the surface dataset has {STANDARD_CHANNELS:?}"),
                ));
            }
        }
        let window = WindowParams::new()
            .length_s(config.length_s)
            .hop_s(config.hop_s)
            .channels(config.channels.clone())
            .derived(config.derived.clone())
            .levels(config.levels)
            .check()
            .map_err(|e| feature_problem(spec, e))?;
        FoldParams::new().k(config.k).check().map_err(|e| feature_problem(spec, e))?;
        if let Some(r) = config.sample_rate_hz
            && !(r.is_finite() && r > 0.0)
        {
            return Err(spec.problem(&["sample_rate_hz"], format!("must be a positive rate in Hz, got {r}")));
        }
        if config.noise.is_empty() {
            return Err(spec.problem(&["noise"], "list at least one noise level, e.g. [{ kind = \"none\" }]"));
        }
        let outputs = window.output_channels();
        let mut names: Vec<String> = Vec::new();
        let mut check =
            |list: &[NoiseSpec], key: &str, want_fault: bool| -> Result<Vec<ValidNoiseSpec>, PipelineError> {
                list.iter()
                .map(|n| {
                    let v = n.check().map_err(|e| spec.problem(&[key], e.to_string()))?;
                    if n.is_fault() != want_fault {
                        let msg = if want_fault {
                            format!("`{}` is not a sensor fault; put noise levels in `noise`", n.level_name())
                        } else {
                            format!(
                                "`{}` is a sensor fault; put it in `faults` (faults are evaluated, never trained on)",
                                n.level_name()
                            )
                        };
                        return Err(spec.problem(&[key], msg));
                    }
                    if let NoiseSpec::Dropout { channel: Some(c), .. }
                    | NoiseSpec::Spikes { channel: Some(c), .. }
                    | NoiseSpec::Drift { channel: Some(c), .. } = n
                        && !outputs.contains(c)
                    {
                        return Err(
                            spec.problem(&[key], format!("fault channel `{c}` is not a window channel {outputs:?}"))
                        );
                    }
                    let name = n.level_name();
                    if names.contains(&name) {
                        return Err(spec.problem(&[key], format!("level `{name}` is listed twice")));
                    }
                    names.push(name);
                    Ok(v)
                })
                .collect()
            };
        let noise = check(&config.noise, "noise", false)?;
        let faults = check(&config.faults, "faults", true)?;
        if !faults.is_empty() && !config.noise.contains(&NoiseSpec::None) {
            return Err(spec.problem(
                &["faults"],
                "faults are tested on models trained on clean windows; add { kind = \"none\" } to `noise`",
            ));
        }
        if let Some(shift) = &config.envelope_shift {
            if shift.axes.is_empty() {
                return Err(spec.problem(&["envelope_shift", "axes"], "list at least one axis: \"rpm\" or \"wob\""));
            }
            let trained: Vec<String> = config.noise.iter().map(NoiseSpec::level_name).collect();
            for (i, a) in shift.axes.iter().enumerate() {
                if shift.axes[..i].contains(a) {
                    return Err(spec.problem(&["envelope_shift", "axes"], format!("axis `{a}` is listed twice")));
                }
            }
            if let Some(n) = shift.noise.iter().find(|n| !trained.contains(n)) {
                return Err(spec.problem(
                    &["envelope_shift", "noise"],
                    format!("`{n}` is not one of the noise levels {trained:?}"),
                ));
            }
        }
        let seed = config.seed.unwrap_or(spec.meta.seed);
        config.seed = Some(seed);
        Ok(Box::new(FeaturesStage { config, window, noise, faults, seed }))
    }
}

/// One row of `windows`: a window at one noise level, with its scaled samples.
pub struct WindowRow {
    window_id: String,
    run_id: String,
    label: String,
    window: i64,
    t_start_s: f64,
    fault: bool,
    /// One row of samples per channel.
    data: Vec<Vec<f64>>,
}

/// The column table of `windows` for the given channel names.
pub fn windows_table(channels: &[String]) -> Table<[WindowRow]> {
    let mut t = Table::<[WindowRow]>::new()
        .add_str(plain_field("window_id", DataType::Utf8, "window id: `<run_id>/w<window index, 6 digits>`"), |r| {
            &r.window_id
        })
        .add_str(plain_field("run_id", DataType::Utf8, "simulation run the window was cut from"), |r| &r.run_id)
        .add_str(plain_field("label", DataType::Utf8, "measured vibration label of the run"), |r| &r.label)
        .add_i64(plain_field("window", DataType::Int64, "window index within the run (0-based)"), |r| r.window)
        .add_f64(si_field("t_start_s", DataType::Float64, "time of the window's first sample within the run"), |r| {
            r.t_start_s
        })
        .add_bool(plain_field("fault", DataType::Boolean, "true for sensor-fault levels (evaluation only)"), |r| {
            r.fault
        });
    for (i, c) in channels.iter().enumerate() {
        let f = field(
            c,
            list_f64_type(),
            false,
            Some("1"),
            &format!(
                "z-scored `{c}` samples, scaled with `scalers` fold = this window's fold (value·std + mean is the \
                 sample after the `levels` mode: recorded with `absolute`, level-free with `relative`)"
            ),
        );
        t = t.column(f, move |rows| list_f64(rows.iter().map(|r| r.data[i].as_slice())));
    }
    t
}

/// The column table of `scalers`.
pub fn scalers_table() -> Table<[ScalerRow]> {
    Table::<[ScalerRow]>::new()
        .add_str(plain_field("channel", DataType::Utf8, "window channel"), |r| &r.channel)
        .add_f64(plain_field("mean", DataType::Float64, "training mean, in the channel's own unit"), |r| r.mean)
        .add_f64(
            plain_field("std", DataType::Float64, "training population std (1 if constant), in the channel's own unit"),
            |r| r.std,
        )
        .add_bool(
            plain_field("constant", DataType::Boolean, "channel was constant in training (std replaced by 1)"),
            |r| r.constant,
        )
}

/// A run of the surface dataset: its label and channel samples.
struct Run {
    label: String,
    t: Vec<f64>,
    data: BTreeMap<String, Vec<f64>>,
}

/// One clean window plus where it came from.
struct Cut {
    run_id: String,
    label: String,
    t_start_s: f64,
    window: Window,
}

/// The rate and window length (samples) a run was cut at.
#[derive(Debug, Clone, Copy)]
struct CutAt {
    rate_hz: f64,
    /// The run's own rate, before block-averaging, Hz.
    source_rate_hz: f64,
    length: usize,
}

/// The windows of one run and what they were cut at (`None`: fewer than 2 samples).
struct RunCuts {
    cut_at: Option<CutAt>,
    cuts: Vec<Cut>,
}

/// Each channel's mean |x| over `windows` (the scale of [`NoiseScale::Global`] noise), summed in
/// window order so the figure does not depend on the thread count.
fn global_mean_abs<'a>(channels: &[String], windows: impl Iterator<Item = &'a Window>) -> Vec<f64> {
    let mut sum = vec![0.0; channels.len()];
    let mut n = 0usize;
    for w in windows {
        for (s, row) in sum.iter_mut().zip(&w.data) {
            *s += row.iter().map(|v| v.abs()).sum::<f64>();
        }
        n += w.len();
    }
    sum.into_iter().map(|s| if n == 0 { 0.0 } else { s / n as f64 }).collect()
}

/// Seed of the noise of one run: SHA-256 of `(pipeline seed, run_id)`; window `i` then uses
/// stream `i`. Independent of processing order and thread count, and common to all noise
/// levels (common random numbers: 10 % noise is exactly twice the 5 % draw).
pub fn run_noise_seed(seed: u64, run_id: &str) -> u64 {
    let mut h = Sha256::new();
    h.update(seed.to_le_bytes());
    h.update(run_id.as_bytes());
    let d = h.finalize();
    u64::from_le_bytes(d[..8].try_into().expect("32-byte digest"))
}

impl FeaturesStage {
    fn read_runs(&self, ctx: &StageContext) -> Result<BTreeMap<String, Run>, StageError> {
        let ds = ctx.open("surface")?;
        let mut needed: Vec<String> = self.window.channels().to_vec();
        for d in self.window.derived() {
            if !needed.iter().any(|n| n == d.source()) {
                needed.push(d.source().to_string());
            }
        }
        let mut runs: BTreeMap<String, Run> = BTreeMap::new();
        for f in &ds.files {
            let what = format!("surface {}", f.rel_path);
            let label = partition_value(f, "label")?.to_string();
            for b in read_file(f)? {
                let ids = col_str(&b, "run_id", &what)?;
                let t = col_f64(&b, "t_s", &what)?;
                let cols = needed.iter().map(|c| col_f64(&b, c, &what)).collect::<Result<Vec<_>, _>>()?;
                for i in 0..b.num_rows() {
                    let id = ids.value(i);
                    let run = runs.entry(id.to_string()).or_insert_with(|| Run {
                        label: label.clone(),
                        t: Vec::new(),
                        data: needed.iter().map(|c| (c.clone(), Vec::new())).collect(),
                    });
                    if run.label != label {
                        return Err(StageError::data(
                            &what,
                            Some("label"),
                            None,
                            format!("run `{id}` appears under labels `{}` and `{label}`", run.label),
                        ));
                    }
                    run.t.push(t.value(i));
                    for (c, col) in needed.iter().zip(&cols) {
                        run.data.get_mut(c).expect("inserted").push(col.value(i));
                    }
                }
            }
        }
        if runs.is_empty() {
            return Err(StageError::data(
                "surface",
                None,
                None,
                "the dataset has no rows; run the simulate stage first",
            ));
        }
        Ok(runs)
    }

    /// The run's windows with the rate and window length (samples) they were cut at; no windows
    /// and no rate for a run of fewer than 2 samples.
    fn cut_run(&self, run_id: &str, run: &Run) -> Result<RunCuts, StageError> {
        if run.t.len() < 2 {
            return Ok(RunCuts { cut_at: None, cuts: Vec::new() });
        }
        let names: Vec<String> = run.data.keys().cloned().collect();
        let data: Vec<Vec<f64>> = run.data.values().cloned().collect();
        let (set, factor) = self
            .window
            .cut_run(&run.t, names, data, self.config.sample_rate_hz)
            .map_err(|e| StageError::item(format!("surface run `{run_id}`"), e))?;
        let cut_at = Some(CutAt {
            rate_hz: set.sample_rate_hz,
            source_rate_hz: set.sample_rate_hz * factor as f64,
            length: set.length,
        });
        let cuts = set
            .windows
            .into_iter()
            .map(|w| Cut {
                run_id: run_id.to_string(),
                label: run.label.clone(),
                t_start_s: run.t[w.start * factor],
                window: w,
            })
            .collect();
        Ok(RunCuts { cut_at, cuts })
    }
}

impl Stage for FeaturesStage {
    fn name(&self) -> &str {
        "features"
    }
    fn inputs(&self) -> Vec<StageInput> {
        let mut v = vec![StageInput::Dataset("surface".into())];
        if self.config.envelope_shift.is_some() {
            v.push(StageInput::Dataset("runs".into()));
        }
        v
    }
    fn outputs(&self) -> Vec<String> {
        vec!["windows".into(), "scalers".into(), "envelope_folds".into()]
    }
    fn config(&self) -> serde_json::Value {
        serde_json::to_value(&self.config).expect("config serialises")
    }
    fn run(&self, ctx: &mut StageContext) -> Result<(), StageError> {
        let runs = self.read_runs(ctx)?;
        let runs_vec: Vec<(&String, &Run)> = runs.iter().collect();
        let (cut_at, per_run): (Vec<Option<CutAt>>, Vec<Vec<Cut>>) = runs_vec
            .par_iter()
            .map(|(id, r)| self.cut_run(id, r))
            .collect::<Result<Vec<_>, _>>()?
            .into_iter()
            .map(|r| (r.cut_at, r.cuts))
            .unzip();
        let short: Vec<&str> =
            runs_vec.iter().zip(&per_run).filter(|(_, c)| c.is_empty()).map(|((id, _), _)| id.as_str()).collect();
        if !short.is_empty() {
            tracing::warn!(runs = short.len(), "runs shorter than one window give no windows: {short:?}");
        }
        let mut cuts: Vec<Cut> = per_run.into_iter().flatten().collect();
        if cuts.is_empty() {
            let longest =
                runs.values().map(|r| r.t.last().unwrap_or(&0.0) - r.t.first().unwrap_or(&0.0)).fold(0.0, f64::max);
            return Err(StageError::setting(
                "stages.features.length_s",
                StageError::data(
                    "surface",
                    None,
                    None,
                    format!(
                        "{} s is longer than every run (longest {longest:.3} s): zero windows; shorten length_s",
                        self.config.length_s
                    ),
                ),
            ));
        }
        let spec = self.window_spec(&runs_vec, &cut_at)?;
        cuts.sort_by(|a, b| {
            (label_key(&a.label), &a.run_id, a.window.index).cmp(&(label_key(&b.label), &b.run_id, b.window.index))
        });

        let folds = FoldParams::new()
            .k(self.config.k)
            .seed(self.seed)
            .allow_sparse_labels(self.config.allow_sparse_labels)
            .check()?;
        let labels: Vec<&str> = cuts.iter().map(|c| c.label.as_str()).collect();
        let groups: Vec<&str> = cuts.iter().map(|c| c.run_id.as_str()).collect();
        let assignment = folds.split(&labels, &groups).map_err(|e| StageError::setting("stages.features.k", e))?;
        let fold_of = assignment.fold_of_window();
        let k = self.config.k;
        let channels = self.window.output_channels();

        // Every window passes noise (on the recorded levels), then the level mode, then its scaler.
        let level_mode = self.window.levels();
        let global_mean_abs = global_mean_abs(&channels, cuts.iter().map(|c| &c.window));
        let clean: Vec<Window> = cuts
            .iter()
            .map(|c| {
                let mut w = c.window.clone();
                level_mode.apply(&channels, &mut w.data);
                w
            })
            .collect();
        // Scalers: fold f on the clean windows of the other folds; `all` on every window.
        let mut scalers: Vec<(String, StandardScaler)> = Vec::new();
        for f in 0..k {
            let train = (0..cuts.len()).filter(|&i| fold_of[i] != f).map(|i| &clean[i]);
            scalers.push((f.to_string(), StandardScaler::fit(&channels, train)?));
        }
        scalers.push((FOLD_ALL.to_string(), StandardScaler::fit(&channels, clean.iter())?));
        // Shifted-envelope folds: each one's scaler on the clean windows of its training runs.
        let envelope = self.envelope_folds(ctx, &cuts)?;
        let mut shift_keys: Vec<&str> = envelope.iter().map(|r| r.fold.as_str()).collect();
        shift_keys.dedup();
        for key in shift_keys {
            let train: std::collections::BTreeSet<&str> =
                envelope.iter().filter(|r| r.fold == key && r.train).map(|r| r.run_id.as_str()).collect();
            let windows = (0..cuts.len()).filter(|&i| train.contains(cuts[i].run_id.as_str())).map(|i| &clean[i]);
            scalers.push((key.to_string(), StandardScaler::fit(&channels, windows)?));
        }
        drop(clean);
        scalers.sort_by(|a, b| a.0.cmp(&b.0));
        let table = scalers_table();
        let mut w = ctx.writer("scalers", table.schema(), &["fold"])?;
        for (fold, s) in &scalers {
            w.write(&[fold], &table.batch(s.rows())?)?;
        }
        w.set_window_spec(Some(spec.clone()));
        ctx.commit(w)?;

        let by_fold: BTreeMap<usize, &StandardScaler> =
            scalers.iter().filter_map(|(f, s)| f.parse().ok().map(|f: usize| (f, s))).collect();
        let seeds: Vec<u64> = cuts.iter().map(|c| run_noise_seed(self.seed, &c.run_id)).collect();
        let table = windows_table(&channels);
        let mut w = ctx.writer("windows", table.schema(), &["noise", "fold"])?;
        let levels: Vec<(&ValidNoiseSpec, bool)> =
            self.noise.iter().map(|n| (n, false)).chain(self.faults.iter().map(|n| (n, true))).collect();
        let bar = crate::progress::bar(levels.len() as u64, "features");
        for (spec, fault) in levels {
            let level = spec.spec().level_name();
            let mut noisy: Vec<Vec<Vec<f64>>> = (0..cuts.len())
                .into_par_iter()
                .map(|i| -> Result<Vec<Vec<f64>>, StageError> {
                    let mut win = cuts[i].window.clone();
                    spec.apply_scaled(
                        &channels,
                        &mut win.data,
                        seeds[i],
                        cuts[i].window.index as u64,
                        Some(&global_mean_abs),
                    )?;
                    level_mode.apply(&channels, &mut win.data);
                    by_fold[&fold_of[i]].transform(&mut win)?;
                    Ok(win.data)
                })
                .collect::<Result<_, _>>()?;
            for f in 0..k {
                let rows: Vec<WindowRow> = (0..cuts.len())
                    .filter(|&i| fold_of[i] == f)
                    .map(|i| WindowRow {
                        window_id: format!("{}/w{:06}", cuts[i].run_id, cuts[i].window.index),
                        run_id: cuts[i].run_id.clone(),
                        label: cuts[i].label.clone(),
                        window: cuts[i].window.index as i64,
                        t_start_s: cuts[i].t_start_s,
                        fault,
                        data: std::mem::take(&mut noisy[i]),
                    })
                    .collect();
                w.write(&[&level, &f.to_string()], &table.batch(&rows)?)?;
            }
            bar.inc(1);
        }
        bar.finish_and_clear();
        w.set_window_spec(Some(spec));
        ctx.commit(w)?;

        let table = envelope_folds_table();
        let mut w = ctx.writer("envelope_folds", table.schema(), &[])?;
        w.write(&[], &table.batch(&envelope)?)?;
        ctx.commit(w)?;
        Ok(())
    }
}

impl FeaturesStage {
    /// The rows of `envelope_folds`: for every shifted fold and noise level it runs at, each run's
    /// role, from the label medians of the runs' setpoints. Empty without `envelope_shift`.
    fn envelope_folds(&self, ctx: &StageContext, cuts: &[Cut]) -> Result<Vec<EnvelopeFoldRow>, StageError> {
        let Some(shift) = &self.config.envelope_shift else { return Ok(Vec::new()) };
        let mut setpoints: BTreeMap<String, (f64, f64)> = BTreeMap::new();
        for f in &ctx.open("runs")?.files {
            let what = format!("runs {}", f.rel_path);
            for b in read_file(f)? {
                let (ids, rpm, wob) =
                    (col_str(&b, "run_id", &what)?, col_f64(&b, "rpm_setpoint", &what)?, col_f64(&b, "wob_n", &what)?);
                for i in 0..b.num_rows() {
                    setpoints.insert(ids.value(i).to_string(), (rpm.value(i), wob.value(i)));
                }
            }
        }
        // One entry per run with windows, in run order.
        let mut runs: Vec<(String, String)> = cuts.iter().map(|c| (c.run_id.clone(), c.label.clone())).collect();
        runs.sort();
        runs.dedup();
        let mut point = Vec::with_capacity(runs.len());
        for (run, _) in &runs {
            point.push(*setpoints.get(run).ok_or_else(|| {
                StageError::data("runs", Some("run_id"), None, format!("no row for run `{run}` of `surface`"))
            })?);
        }
        let noise: Vec<String> = if shift.noise.is_empty() {
            self.config.noise.iter().map(NoiseSpec::level_name).collect()
        } else {
            shift.noise.clone()
        };
        let mut rows = Vec::new();
        for fold in shift.folds() {
            let along: Vec<(String, String, f64)> = runs
                .iter()
                .zip(&point)
                .map(|((run, label), p)| {
                    (run.clone(), label.clone(), if fold.axis == EnvelopeAxis::Rpm { p.0 } else { p.1 })
                })
                .collect();
            let sides = split_at_label_medians(fold.axis, &along)
                .map_err(|e| StageError::setting("stages.features.envelope_shift", e))?;
            for level in &noise {
                for (side, p) in sides.iter().zip(&point) {
                    rows.push(EnvelopeFoldRow {
                        fold: fold.key(),
                        axis: fold.axis.as_str().to_string(),
                        noise: level.clone(),
                        run_id: side.run_id.clone(),
                        label: side.label.clone(),
                        train: fold.trains_on(side.high),
                        rpm_setpoint: p.0,
                        wob_n: p.1,
                        median: side.median,
                    });
                }
            }
        }
        Ok(rows)
    }

    /// The window contract of this run: the configured `sample_rate_hz` (block-averaged), else
    /// the rate of the first run with samples. Every run must give windows of one length. With
    /// block averaging the runs' own rate is recorded too, when they share one; a channel computed
    /// at that rate (the full-band axial RMS) refuses runs at several rates, since each would see
    /// another band.
    fn window_spec(&self, runs: &[(&String, &Run)], cut_at: &[Option<CutAt>]) -> Result<WindowSpec, StageError> {
        let at: Vec<(&str, f64, usize)> =
            runs.iter().zip(cut_at).filter_map(|((id, _), c)| c.map(|c| (id.as_str(), c.rate_hz, c.length))).collect();
        let &(first, first_rate, _) = at.first().ok_or_else(|| {
            StageError::data("surface", None, None, "no run has 2 samples; run the simulate stage first")
        })?;
        let sources: Vec<(&str, f64)> =
            runs.iter().zip(cut_at).filter_map(|((id, _), c)| c.map(|c| (id.as_str(), c.source_rate_hz))).collect();
        let (first_source, source_rate) = sources[0];
        let other_rate = sources.iter().find(|(_, r)| (r - source_rate).abs() > 1e-9 * source_rate);
        let spec = WindowSpec::new(
            &self.window,
            self.config.sample_rate_hz.unwrap_or(first_rate),
            self.config.sample_rate_hz.is_some(),
            self.config.noise.clone(),
            self.config.faults.clone(),
        )?
        .with_source_rate_hz((self.config.sample_rate_hz.is_some() && other_rate.is_none()).then_some(source_rate));
        if let (Some((id, rate)), Some(channel)) = (other_rate, spec.source_rate_channels().first())
            && self.config.sample_rate_hz.is_some()
        {
            return Err(StageError::data(
                "surface",
                None,
                None,
                format!(
                    "run `{first_source}` is at {source_rate} Hz and run `{id}` at {rate} Hz, but `{channel}` is computed \
                     at each run's own rate before block-averaging, so it would cover another band in each; simulate \
                     every run at one rate or leave `{channel}` out of `stages.features.derived`"
                ),
            ));
        }
        if let Some((id, rate, length)) = at.iter().find(|a| a.2 != spec.length()) {
            return Err(StageError::data(
                "surface",
                None,
                None,
                format!(
                    "run `{id}` is at {rate} Hz, so a {} s window has {length} samples, but the window contract \
                     (run `{first}`) has {}: training windows must share one length; set \
                     `stages.features.sample_rate_hz`",
                    spec.length_s(),
                    spec.length()
                ),
            ));
        }
        Ok(spec)
    }
}
