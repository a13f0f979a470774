//! `classify`: `recordings`, `recording_surface` + `models`, `scalers`, `windows` →
//! `recording_windows`, `recording_classification`.
//!
//! Every ingested recording is cut into windows exactly as the features stage cut the training
//! runs (length, hop, channels and derived channels are read from the `scalers` manifest, which
//! records the features configuration), skipping windows that overlap a gap (`in_gap`). Windows
//! are z-scored with the scaler of fold `all` and scored by the models of fold `all` (trained on
//! every window) at one noise level (default `none`), with evaluate's decision rule: argmax of
//! the per-sample mean log-likelihood, `unknown` below the winner's calibrated threshold.
//!
//! The models may come from another output root (`models_from`, e.g. the training run), declared
//! as [`StageInput::External`] inputs so a retrained model invalidates the cache. Recordings are
//! processed in parallel; output rows are sorted by recording id and window index. A recording
//! that cannot be classified (a needed channel missing, a sample rate different from training's)
//! gets status `failed` and counts as a failed item; one too short or too gappy for a single
//! window gets status `no_windows` and is not a failure. Column reference: docs/stages/classify.md.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;

use arrow::array::{Array, RecordBatch};
use arrow::datatypes::{DataType, Schema, SchemaRef};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::features::{FeaturesConfig, decimation_factor};
use super::ingest::{IngestStatus, surface_column};
use super::io::ml::{FOLD_ALL, ModelRecord, classification_columns, classification_fields, read_models, read_scalers};
use super::io::{col_bool, col_f64, col_list, col_str, floats, ints, partition_value, strings};
use crate::dataset::units::{field, plain_field, si_field};
use crate::dataset::{Dataset, DatasetFile, read_file, read_file_head};
use crate::features::{
    NoiseSpec, Signals, StandardScaler, Window, WindowParams, WindowValidParams, seconds_to_samples,
};
use crate::hmm::{Classification, GmmHmmClassifier, Sequence, UnknownRule};
use crate::pipeline::{PipelineError, Stage, StageContext, StageError, StageInput, StageSpec};
use crate::recordings::SurfaceChannel;

/// Row order of the outputs, for `drilltwin merge`; see [`crate::stages::merge_order`].
pub(crate) const MERGE_ORDER: &[(&str, &[&str])] =
    &[("recording_windows", &["recording_id"]), ("recording_classification", &["recording_id", "path"])];

/// `[stages.classify]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClassifyConfig {
    /// Output root holding `models`, `scalers` and `windows` of a training run (default: this
    /// pipeline's own output root).
    #[serde(default)]
    pub models_from: Option<PathBuf>,
    /// Noise level of the models to use (default `none`, the clean models).
    #[serde(default = "default_noise")]
    pub noise: String,
}

fn default_noise() -> String {
    NoiseSpec::None.level_name()
}

/// The classify stage.
pub struct ClassifyStage {
    config: ClassifyConfig,
}

impl ClassifyStage {
    /// Builds the stage from its pipeline table.
    pub fn factory(spec: &StageSpec) -> Result<Box<dyn Stage>, PipelineError> {
        let config: ClassifyConfig = spec.config()?;
        if config.noise.is_empty() {
            return Err(spec.problem(&["noise"], "name a trained noise level, e.g. \"none\""));
        }
        Ok(Box::new(ClassifyStage { config }))
    }

    fn model_input(&self, dataset: &str) -> StageInput {
        StageInput::dataset_in(self.config.models_from.as_deref(), dataset)
    }
}

/// Schema of `recording_windows` (partitioned by `trip_id`).
pub fn recording_windows_schema() -> SchemaRef {
    Arc::new(Schema::new(
        [
            plain_field("recording_id", DataType::Utf8, "SHA-256 hex of the recording file"),
            plain_field("window", DataType::Int64, "index on the recording's regular window grid (gaps leave holes)"),
            si_field("t_start_s", DataType::Float64, "first sample, same clock as recording_surface.t_s"),
            si_field("t_end_s", DataType::Float64, "end of the window: t_start_s + length samples / rate"),
            field("start_time_ns", DataType::Int64, false, Some("ns"), "t_start_s as ns since the Unix epoch"),
            si_field("weight_s", DataType::Float64, "time the window stands for in damage sums: the hop"),
        ]
        .into_iter()
        .chain(classification_fields())
        .collect::<Vec<_>>(),
    ))
}

/// Schema of `recording_classification` (one row per recording of `recordings`).
pub fn recording_classification_schema() -> SchemaRef {
    Arc::new(Schema::new(vec![
        field("recording_id", DataType::Utf8, true, None, "SHA-256 hex of the file (null if unreadable)"),
        plain_field("path", DataType::Utf8, "file path as ingested"),
        plain_field("trip_id", DataType::Utf8, "trip of the recording"),
        plain_field("status", DataType::Utf8, "ok | no_windows | failed | not_ingested | duplicate"),
        field("error", DataType::Utf8, true, None, "why the recording was not classified"),
        field(
            "sample_rate_hz",
            DataType::Float64,
            true,
            Some("Hz"),
            "rate the windows were cut at (after block-averaging); recording_surface rate if it failed before",
        ),
        plain_field("windows", DataType::Int64, "windows classified"),
        plain_field("windows_skipped_gap", DataType::Int64, "grid windows skipped because they overlap a gap"),
        plain_field("windows_unknown", DataType::Int64, "windows classified unknown"),
        si_field("classified_s", DataType::Float64, "sum of weight_s of the classified windows"),
        field("dominant_label", DataType::Utf8, true, None, "most frequent predicted label (ties: label order)"),
    ]))
}

/// How windows are cut and scored: everything read from the training run.
struct Trained {
    window: WindowValidParams,
    /// Samples per window in training, to detect a recording at another rate.
    train_length: usize,
    /// The features stage's `sample_rate_hz`: recordings above it are block-averaged down to it first.
    resample_hz: Option<f64>,
    scaler: StandardScaler,
    classifier: GmmHmmClassifier<String>,
}

/// One recording of `recordings` with its surface rows (if ingested).
struct RecordingRow {
    recording_id: Option<String>,
    path: String,
    trip_id: String,
    ingest_status: String,
    ingest_error: Option<String>,
    aligned_start_ns: Option<i64>,
}

#[derive(Default)]
struct Surface {
    t: Vec<f64>,
    columns: BTreeMap<&'static str, Vec<Option<f64>>>,
    in_gap: Vec<bool>,
}

struct Scored {
    window: i64,
    t_start_s: f64,
    t_end_s: f64,
    start_ns: i64,
    weight_s: f64,
    classification: Classification,
}

struct Outcome {
    status: &'static str,
    error: Option<String>,
    rate_hz: Option<f64>,
    skipped: usize,
    windows: Vec<Scored>,
}

impl Outcome {
    fn failed(error: String, rate_hz: Option<f64>) -> Self {
        Outcome { status: "failed", error: Some(error), rate_hz, skipped: 0, windows: Vec::new() }
    }
}

fn read_trained(ctx: &StageContext, stage: &ClassifyStage) -> Result<Trained, StageError> {
    let scalers_ds = ctx.open_input(&stage.model_input("scalers"))?;
    let what = scalers_ds.root.display().to_string();
    let manifest = scalers_ds
        .manifest
        .as_ref()
        .ok_or_else(|| format!("{what}: no manifest; the window configuration of training is unknown"))?;
    let features: FeaturesConfig = serde_json::from_value(manifest.config.clone()).map_err(|e| {
        format!("{what}: manifest config is not a features configuration ({e}); was it written by the features stage?")
    })?;
    let window = WindowParams::new()
        .length_s(features.length_s)
        .hop_s(features.hop_s)
        .channels(features.channels.clone())
        .derived(features.derived.clone())
        .check()
        .map_err(|e| format!("{what}: training window configuration: {e}"))?;
    let channels = window.output_channels();
    let scaler = read_scalers(&scalers_ds)?
        .remove(FOLD_ALL)
        .ok_or_else(|| format!("{what}: no scaler for fold `{FOLD_ALL}`; rerun features"))?;
    let names: Vec<&str> = scaler.rows().iter().map(|r| r.channel.as_str()).collect();
    if names != channels.iter().map(String::as_str).collect::<Vec<_>>() {
        return Err(format!("{what}: scaler channels {names:?} differ from the window channels {channels:?}").into());
    }

    let windows_ds = ctx.open_input(&stage.model_input("windows"))?;
    let first = windows_ds.files.first().ok_or_else(|| format!("{}: no windows", windows_ds.root.display()))?;
    let head = read_file_head(first, 1)?.ok_or_else(|| format!("{}: empty file", first.path.display()))?;
    let list = col_list(&head, &channels[0], &first.path.display().to_string())?;
    let train_length = list.value(0).len();

    let models_ds = ctx.open_input(&stage.model_input("models"))?;
    let key = (stage.config.noise.clone(), FOLD_ALL.to_string());
    let mut all = read_models(&models_ds)?;
    let available: Vec<String> = all.keys().filter(|k| k.1 == FOLD_ALL).map(|k| k.0.clone()).collect();
    let models: Vec<ModelRecord> = all.remove(&key).ok_or_else(|| {
        format!(
            "{}: no models for noise={} fold={FOLD_ALL} (trained levels: {available:?}); set `stages.classify.noise` \
             or rerun train",
            models_ds.root.display(),
            stage.config.noise
        )
    })?;
    if let Some(m) = models.iter().find(|m| m.channels != channels) {
        return Err(format!(
            "models label {}: channels {:?} differ from the training windows' {channels:?}",
            m.label, m.channels
        )
        .into());
    }
    let labels = models.iter().map(|m| m.label.clone()).collect();
    let thresholds = models.iter().map(|m| m.unknown_threshold).collect();
    let classifier = GmmHmmClassifier::new(labels, models.into_iter().map(|m| m.model).collect())?
        .with_unknown_rule(UnknownRule::PerLabel { thresholds })?;
    Ok(Trained { window, train_length, resample_hz: features.sample_rate_hz, scaler, classifier })
}

fn read_recordings(ds: &Dataset) -> Result<Vec<RecordingRow>, StageError> {
    let mut out = Vec::new();
    for f in &ds.files {
        let what = format!("recordings {}", f.rel_path);
        for b in read_file(f)? {
            let id = col_str(&b, "recording_id", &what)?;
            let path = col_str(&b, "path", &what)?;
            let trip = col_str(&b, "trip_id", &what)?;
            let status = col_str(&b, "status", &what)?;
            let error = col_str(&b, "error", &what)?;
            let start = super::io::col_i64(&b, "aligned_start_time_ns", &what)?;
            for i in 0..b.num_rows() {
                out.push(RecordingRow {
                    recording_id: id.is_valid(i).then(|| id.value(i).to_string()),
                    path: path.value(i).to_string(),
                    trip_id: trip.value(i).to_string(),
                    ingest_status: status.value(i).to_string(),
                    ingest_error: error.is_valid(i).then(|| error.value(i).to_string()),
                    aligned_start_ns: start.is_valid(i).then(|| start.value(i)),
                });
            }
        }
    }
    Ok(out)
}

/// The surface rows of every recording in `files` (part files of `recording_surface`, in dataset
/// order), by recording id, in stored (time) order.
fn read_surface(files: &[&DatasetFile], needed: &[&'static str]) -> Result<BTreeMap<String, Surface>, StageError> {
    let mut out: BTreeMap<String, Surface> = BTreeMap::new();
    // Two files with the same content share a recording id and both have surface rows; only the
    // first block of an id (contiguous rows, time increasing) is kept, so copies are never merged
    // into one series. A recording's rows may span part files of its partition.
    let mut closed: std::collections::BTreeSet<String> = Default::default();
    let mut last: Option<String> = None;
    for f in files {
        let what = format!("recording_surface {}", f.rel_path);
        for b in read_file(f)? {
            let id = col_str(&b, "recording_id", &what)?;
            let t = col_f64(&b, "t_s", &what)?;
            let gap = col_bool(&b, "in_gap", &what)?;
            let cols = needed.iter().map(|c| col_f64(&b, c, &what)).collect::<Result<Vec<_>, _>>()?;
            for i in 0..b.num_rows() {
                let rid = id.value(i);
                if last.as_deref() != Some(rid) {
                    if let Some(prev) = last.replace(rid.to_string()) {
                        closed.insert(prev);
                    }
                } else if out.get(rid).and_then(|s| s.t.last()).is_some_and(|&p| t.value(i) <= p) {
                    // The same id starting again at an earlier time: a copy right after the first
                    // (e.g. the next partition's first recording).
                    closed.insert(rid.to_string());
                }
                if closed.contains(rid) {
                    continue;
                }
                let s = out.entry(rid.to_string()).or_default();
                s.t.push(t.value(i));
                s.in_gap.push(gap.value(i));
                for (name, c) in needed.iter().zip(&cols) {
                    s.columns.entry(name).or_default().push(c.is_valid(i).then(|| c.value(i)));
                }
            }
        }
    }
    Ok(out)
}

/// Raw surface columns the windows need: the selected channels and the sources of derived ones.
fn needed_columns(window: &WindowValidParams) -> Result<Vec<&'static str>, String> {
    let mut v: Vec<&'static str> = Vec::new();
    let names = window.channels().iter().map(String::as_str).chain(window.derived().iter().map(|d| d.source()));
    for n in names {
        let c = SurfaceChannel::ALL
            .iter()
            .map(|&c| surface_column(c))
            .find(|c| *c == n)
            .ok_or_else(|| format!("training channel `{n}` is not a recording_surface column"))?;
        if !v.contains(&c) {
            v.push(c);
        }
    }
    Ok(v)
}

fn classify_one(rec: &RecordingRow, surface: Option<&Surface>, trained: &Trained, needed: &[&'static str]) -> Outcome {
    let Some(s) = surface.filter(|s| s.t.len() >= 2) else {
        return Outcome {
            status: "no_windows",
            error: Some("fewer than 2 surface samples".into()),
            rate_hz: None,
            skipped: 0,
            windows: Vec::new(),
        };
    };
    let n = s.t.len();
    let duration = s.t[n - 1] - s.t[0];
    if !(duration.is_finite() && duration > 0.0) {
        return Outcome::failed("t_s does not increase".into(), None);
    }
    let dt_in = duration / (n - 1) as f64;
    let rate_in = 1.0 / dt_in;
    if let Some(i) = (1..n).find(|&i| ((s.t[i] - s.t[i - 1]) - dt_in).abs() > 1e-3 * dt_in) {
        return Outcome::failed(
            format!("t_s is not uniform at row {i} (step {} s, expected {dt_in} s)", s.t[i] - s.t[i - 1]),
            Some(rate_in),
        );
    }
    // Resample exactly as the features stage did in training (block averages of `factor` samples).
    let factor = match trained.resample_hz {
        Some(target) if rate_in > target * (1.0 + 1e-6) => match decimation_factor(rate_in, target) {
            Ok(f) => f,
            Err(e) => {
                return Outcome::failed(
                    format!("recording_surface rate vs training sample_rate_hz: {e}"),
                    Some(rate_in),
                );
            }
        },
        _ => 1,
    };
    let dt = dt_in * factor as f64;
    let rate = 1.0 / dt;
    let length = seconds_to_samples(trained.window.length_s(), rate);
    if length != trained.train_length {
        return Outcome::failed(
            format!(
                "recording_surface is at {rate:.6} Hz, so a {} s window has {length} samples, but the models were \
                 trained on {} samples per window (about {:.6} Hz); set the mapping's alignment.rate_hz to the \
                 training rate",
                trained.window.length_s(),
                trained.train_length,
                trained.train_length as f64 / trained.window.length_s()
            ),
            Some(rate),
        );
    }
    // A channel null outside a recorded gap (e.g. missing from the file) also makes its samples unusable.
    let mut in_gap = s.in_gap.clone();
    let mut data = Vec::with_capacity(needed.len());
    for c in needed {
        let col = &s.columns[c];
        if col.iter().all(Option::is_none) {
            return Outcome::failed(
                format!("channel `{c}` is missing (null in every row); the models need it"),
                Some(rate),
            );
        }
        for (g, v) in in_gap.iter_mut().zip(col) {
            *g |= v.is_none_or(|x| !x.is_finite());
        }
        data.push(col.iter().map(|v| v.filter(|x| x.is_finite()).unwrap_or(0.0)).collect::<Vec<f64>>());
    }
    let mut signals = match Signals::new(needed.iter().map(|c| c.to_string()).collect(), data, rate_in) {
        Ok(s) => s,
        Err(e) => return Outcome::failed(e.to_string(), Some(rate)),
    };
    if factor > 1 {
        signals = match trained.window.resample(signals, factor, Some(&in_gap)) {
            Ok(s) => s,
            Err(e) => return Outcome::failed(e.to_string(), Some(rate)),
        };
        // A block touching a gap sample is a gap sample at the resampled rate.
        in_gap = in_gap.chunks_exact(factor).map(|c| c.iter().any(|g| *g)).collect();
    }
    let cut = match trained.window.cut_gapped(&signals, &in_gap) {
        Ok(c) => c,
        Err(e) => return Outcome::failed(e.to_string(), Some(rate)),
    };
    let hop_s = cut.set.hop as f64 * dt;
    let d = cut.set.channels.len();
    let scored: Result<Vec<Scored>, String> = cut
        .set
        .windows
        .par_iter()
        .map(|w| {
            let mut w: Window = w.clone();
            trained.scaler.transform(&mut w).map_err(|e| e.to_string())?;
            let t = w.len();
            let mut frames = vec![0.0; t * d];
            for (c, row) in w.data.iter().enumerate() {
                for (k, v) in row.iter().enumerate() {
                    frames[k * d + c] = *v;
                }
            }
            let seq = Sequence::new(&frames, d).map_err(|e| e.to_string())?;
            let c = trained.classifier.classify(&seq).map_err(|e| format!("window {}: {e}", w.index))?;
            let t_start_s = s.t[w.start * factor];
            Ok(Scored {
                window: w.index as i64,
                t_start_s,
                t_end_s: t_start_s + t as f64 * dt,
                start_ns: rec.aligned_start_ns.unwrap_or(0).saturating_add((t_start_s * 1e9).round() as i64),
                weight_s: hop_s,
                classification: c,
            })
        })
        .collect();
    match scored {
        Err(e) => Outcome::failed(e, Some(rate)),
        Ok(windows) if windows.is_empty() => Outcome {
            status: "no_windows",
            error: Some(format!(
                "no gap-free stretch of {} s ({} windows skipped over gaps)",
                trained.window.length_s(),
                cut.skipped
            )),
            rate_hz: Some(rate),
            skipped: cut.skipped,
            windows,
        },
        Ok(windows) => Outcome { status: "ok", error: None, rate_hz: Some(rate), skipped: cut.skipped, windows },
    }
}

fn windows_batch(id: &str, o: &Outcome, labels: &[String]) -> Result<RecordBatch, StageError> {
    let w = &o.windows;
    let cs: Vec<&Classification> = w.iter().map(|s| &s.classification).collect();
    let mut columns = vec![
        strings(std::iter::repeat_n(id, w.len())),
        ints(w.iter().map(|s| s.window)),
        floats(w.iter().map(|s| s.t_start_s)),
        floats(w.iter().map(|s| s.t_end_s)),
        ints(w.iter().map(|s| s.start_ns)),
        floats(w.iter().map(|s| s.weight_s)),
    ];
    columns.extend(classification_columns(labels, &cs));
    Ok(RecordBatch::try_new(recording_windows_schema(), columns)?)
}

fn dominant(o: &Outcome, labels: &[String]) -> Option<String> {
    let mut counts = vec![0usize; labels.len() + 1];
    for w in &o.windows {
        counts[w.classification.label.unwrap_or(labels.len())] += 1;
    }
    let best =
        (0..counts.len()).filter(|&i| counts[i] > 0).max_by(|&a, &b| counts[a].cmp(&counts[b]).then(b.cmp(&a)))?;
    Some(labels.get(best).cloned().unwrap_or_else(|| crate::evaluate::UNKNOWN.to_string()))
}

impl Stage for ClassifyStage {
    fn name(&self) -> &str {
        "classify"
    }

    fn inputs(&self) -> Vec<StageInput> {
        vec![
            StageInput::Dataset("recordings".into()),
            StageInput::Dataset("recording_surface".into()),
            self.model_input("models"),
            self.model_input("scalers"),
            self.model_input("windows"),
        ]
    }

    fn outputs(&self) -> Vec<String> {
        vec!["recording_windows".into(), "recording_classification".into()]
    }

    fn config(&self) -> serde_json::Value {
        serde_json::to_value(&self.config).unwrap_or_default()
    }

    /// In a shard run, `recordings` is already the shard's share (ingest ran in the same shard),
    /// so the shard classifies exactly its own recordings; without `models_from` the models come
    /// from the non-shardable `train` and the runner leaves classify for after the merge.
    fn shardable(&self) -> bool {
        true
    }

    fn run(&self, ctx: &mut StageContext) -> Result<(), StageError> {
        let trained = read_trained(ctx, self)?;
        let needed = needed_columns(&trained.window)?;
        let mut recordings = read_recordings(&ctx.open("recordings")?)?;
        recordings.sort_by(|a, b| a.recording_id.cmp(&b.recording_id).then_with(|| a.path.cmp(&b.path)));
        let surface_ds = ctx.open("recording_surface")?;
        let labels: Vec<String> = trained.classifier.labels().to_vec();
        let bar = crate::progress::bar(recordings.len() as u64, "classify");
        // The first path of a recording id is classified; later copies of the same content are not.
        let mut first_path: BTreeMap<&str, &str> = BTreeMap::new();
        let duplicate_of: Vec<Option<String>> = recordings
            .iter()
            .map(|r| {
                let id = r.recording_id.as_deref()?;
                let first = *first_path.entry(id).or_insert(r.path.as_str());
                (first != r.path).then(|| first.to_string())
            })
            .collect();
        let mut outcomes: Vec<Option<Outcome>> = recordings
            .iter()
            .zip(&duplicate_of)
            .map(|(r, dup)| match (&r.recording_id, r.ingest_status.as_str()) {
                (Some(_), _) if dup.is_some() => Some(Outcome {
                    status: "duplicate",
                    error: Some(format!("same content as {}; classified once", dup.as_deref().unwrap_or(""))),
                    rate_hz: None,
                    skipped: 0,
                    windows: Vec::new(),
                }),
                (Some(_), status) if status.parse::<IngestStatus>().is_ok_and(IngestStatus::has_surface) => None,
                _ => Some(Outcome {
                    status: "not_ingested",
                    error: Some(format!(
                        "ingest status {}: {}",
                        r.ingest_status,
                        r.ingest_error.as_deref().unwrap_or("")
                    )),
                    rate_hz: None,
                    skipped: 0,
                    windows: Vec::new(),
                }),
            })
            .collect();
        // One trip at a time: a recording's surface rows are in its trip's partition, so only one
        // trip's signals are in memory (a bulk batch of thousands of recordings would not fit).
        bar.inc(outcomes.iter().filter(|o| o.is_some()).count() as u64);
        let mut pending: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
        for (i, r) in recordings.iter().enumerate().filter(|(i, _)| outcomes[*i].is_none()) {
            pending.entry(r.trip_id.as_str()).or_default().push(i);
        }
        let mut trips: BTreeMap<&str, Vec<&DatasetFile>> = BTreeMap::new();
        for f in &surface_ds.files {
            trips.entry(partition_value(f, "trip_id")?).or_default().push(f);
        }
        for (trip, files) in trips {
            let Some(todo) = pending.remove(trip) else { continue };
            let surface = read_surface(&files, &needed)?;
            let scored: Vec<Outcome> = todo
                .par_iter()
                .map(|&i| {
                    let r = &recordings[i];
                    let o =
                        classify_one(r, r.recording_id.as_deref().and_then(|id| surface.get(id)), &trained, &needed);
                    bar.inc(1);
                    o
                })
                .collect();
            for (i, o) in todo.into_iter().zip(scored) {
                outcomes[i] = Some(o);
            }
        }
        // Recordings whose trip has no surface rows at all.
        let outcomes: Vec<Outcome> = recordings
            .iter()
            .zip(outcomes)
            .map(|(r, o)| o.unwrap_or_else(|| classify_one(r, None, &trained, &needed)))
            .collect();
        bar.finish_and_clear();

        let mut failed = 0u64;
        let mut w = ctx.writer("recording_windows", recording_windows_schema(), &["trip_id"])?;
        for (r, o) in recordings.iter().zip(&outcomes) {
            if o.status == "failed" {
                failed += 1;
                tracing::warn!("{}: not classified: {}", r.path, o.error.as_deref().unwrap_or(""));
            }
            if let Some(id) = &r.recording_id
                && !o.windows.is_empty()
            {
                w.write(&[&r.trip_id], &windows_batch(id, o, &labels)?)?;
            }
        }
        ctx.record_item_failures(failed);
        ctx.commit(w)?;

        let rows: Vec<(&RecordingRow, &Outcome)> = recordings.iter().zip(&outcomes).collect();
        let b = RecordBatch::try_new(
            recording_classification_schema(),
            vec![
                Arc::new(arrow::array::StringArray::from(
                    rows.iter().map(|(r, _)| r.recording_id.as_deref()).collect::<Vec<_>>(),
                )),
                strings(rows.iter().map(|(r, _)| r.path.as_str())),
                strings(rows.iter().map(|(r, _)| r.trip_id.as_str())),
                strings(rows.iter().map(|(_, o)| o.status)),
                Arc::new(arrow::array::StringArray::from(
                    rows.iter().map(|(_, o)| o.error.as_deref()).collect::<Vec<_>>(),
                )),
                Arc::new(arrow::array::Float64Array::from(rows.iter().map(|(_, o)| o.rate_hz).collect::<Vec<_>>())),
                ints(rows.iter().map(|(_, o)| o.windows.len() as i64)),
                ints(rows.iter().map(|(_, o)| o.skipped as i64)),
                ints(
                    rows.iter()
                        .map(|(_, o)| o.windows.iter().filter(|w| w.classification.label.is_none()).count() as i64),
                ),
                floats(rows.iter().map(|(_, o)| o.windows.iter().map(|w| w.weight_s).sum::<f64>())),
                Arc::new(arrow::array::StringArray::from(
                    rows.iter().map(|(_, o)| dominant(o, &labels)).collect::<Vec<_>>(),
                )),
            ],
        )?;
        let mut w = ctx.writer("recording_classification", recording_classification_schema(), &[])?;
        w.write(&[], &b)?;
        ctx.commit(w)?;
        Ok(())
    }
}
