//! `classify`: `recordings`, `recording_surface` + `models`, `scalers`, `windows` →
//! `recording_windows`, `recording_classification`.
//!
//! Glue: reads the window contract ([`read_window_spec`] on `scalers`), the scaler and the
//! models of fold `all` into a [`RecordingClassifier`], hands it each ingested recording's
//! [`SurfaceSeries`] (one trip's surface rows in memory at a time, recordings in parallel), and
//! writes the outcomes sorted by recording id and window index. The windowing, resampling, gap
//! handling and scoring are the domain's (`features::RecordingClassifier`). A later path with the
//! same content is `duplicate`, one that ingest gave no surface rows `not_ingested`; a `failed`
//! recording counts as a failed item.
//!
//! The models may come from another output root (`models_from`, e.g. the training run), declared
//! as [`StageInput::External`] inputs so a retrained model invalidates the cache. Column
//! reference: docs/stages/classify.md.

use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;
use std::sync::Arc;

use arrow_array::{Array, Float64Array};
use arrow_schema::DataType;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::ingest::{IngestStatus, surface_column};
use super::io::ml::{
    FOLD_ALL, ModelRecord, add_classification_columns, by_channel_set, read_models, read_scalers, read_window_spec,
};
use super::io::{Table, col_bool, col_f64, col_i64, col_str, floats, ints, partition_value, strings};
use crate::dataset::units::{field, plain_field, si_field};
use crate::dataset::{Dataset, DatasetFile, read_file};
use crate::features::{
    ChannelSetClassifier, NamedClassifier, NoiseSpec, RecordingClassifier, RecordingOutcome, RecordingStatus,
    ScoredWindow, SurfaceSeries,
};
use crate::hmm::{GmmHmmClassifier, UnknownRule};
use crate::pipeline::{PipelineError, Stage, StageContext, StageError, StageInput, StageSpec};
use crate::recordings::SensorChannel;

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

/// The classified windows of one recording: a batch of `recording_windows`.
pub struct RecordingWindows {
    recording_id: String,
    /// The channel set that classified the windows.
    channel_set: String,
    /// `aligned_start_time_ns` of the recording (0 if unknown): the epoch of `t_s = 0`.
    aligned_start_ns: i64,
    windows: Vec<ScoredWindow>,
}

/// The column table of `recording_windows` (partitioned by `trip_id`) for a classifier with `labels`.
pub fn recording_windows_table(labels: Vec<String>) -> Table<RecordingWindows> {
    let t = Table::<RecordingWindows>::new()
        .column(plain_field("recording_id", DataType::Utf8, "SHA-256 hex of the recording file"), |r| {
            strings(std::iter::repeat_n(r.recording_id.as_str(), r.windows.len()))
        })
        .column(
            plain_field(
                "channel_set",
                DataType::Utf8,
                "trained channel set that classified the window (richest fitting)",
            ),
            |r| strings(std::iter::repeat_n(r.channel_set.as_str(), r.windows.len())),
        )
        .column(
            plain_field("window", DataType::Int64, "index on the recording's regular window grid (gaps leave holes)"),
            |r| ints(r.windows.iter().map(|w| w.index as i64)),
        )
        .column(si_field("t_start_s", DataType::Float64, "first sample, same clock as recording_surface.t_s"), |r| {
            floats(r.windows.iter().map(|w| w.t_start_s))
        })
        .column(si_field("t_end_s", DataType::Float64, "end of the window: t_start_s + length samples / rate"), |r| {
            floats(r.windows.iter().map(|w| w.t_end_s))
        })
        .column(
            field("start_time_ns", DataType::Int64, false, Some("ns"), "t_start_s as ns since the Unix epoch"),
            |r| ints(r.windows.iter().map(|w| r.aligned_start_ns.saturating_add((w.t_start_s * 1e9).round() as i64))),
        )
        .column(si_field("weight_s", DataType::Float64, "time the window stands for in damage sums: the hop"), |r| {
            floats(r.windows.iter().map(|w| w.weight_s))
        })
        .column(
            field(
                "rotary_speed_mean_rad_s",
                DataType::Float64,
                true,
                Some("rad/s"),
                "mean surface rotary speed over the window (null without samples): its operating point",
            ),
            |r| Arc::new(Float64Array::from(r.windows.iter().map(|w| w.rotary_speed_mean_rad_s).collect::<Vec<_>>())),
        )
        .column(
            field(
                "hook_load_mean_n",
                DataType::Float64,
                true,
                Some("N"),
                "mean hook load over the window (null without samples); WOB = buoyed string weight - this",
            ),
            |r| Arc::new(Float64Array::from(r.windows.iter().map(|w| w.hook_load_mean_n).collect::<Vec<_>>())),
        );
    add_classification_columns(t, labels, |r: &RecordingWindows| r.windows.iter().map(|w| &w.classification).collect())
}

/// One row of `recording_classification`.
pub struct ClassificationRow {
    recording_id: Option<String>,
    path: String,
    trip_id: String,
    status: RecordingStatus,
    error: Option<String>,
    sample_rate_hz: Option<f64>,
    channel_set: Option<String>,
    windows: i64,
    skipped: i64,
    unknown: i64,
    classified_s: f64,
    dominant_label: Option<String>,
}

/// The column table of `recording_classification` (one row per recording of `recordings`).
pub fn recording_classification_table() -> Table<[ClassificationRow]> {
    Table::<[ClassificationRow]>::new()
        .add_opt_str(
            field("recording_id", DataType::Utf8, true, None, "SHA-256 hex of the file (null if unreadable)"),
            |r| r.recording_id.as_deref(),
        )
        .add_str(plain_field("path", DataType::Utf8, "file path as ingested"), |r| &r.path)
        .add_str(plain_field("trip_id", DataType::Utf8, "trip of the recording"), |r| &r.trip_id)
        .add_str(plain_field("status", DataType::Utf8, "ok | no_windows | failed | not_ingested | duplicate"), |r| {
            r.status.as_str()
        })
        .add_opt_str(field("error", DataType::Utf8, true, None, "why the recording was not classified"), |r| {
            r.error.as_deref()
        })
        .add_opt_f64(
            field(
                "sample_rate_hz",
                DataType::Float64,
                true,
                Some("Hz"),
                "rate the windows were cut at (after block-averaging); recording_surface rate if it failed before",
            ),
            |r| r.sample_rate_hz,
        )
        .add_opt_str(
            field(
                "channel_set",
                DataType::Utf8,
                true,
                None,
                "trained channel set used: the richest whose channels the recording has (null if none was used)",
            ),
            |r| r.channel_set.as_deref(),
        )
        .add_i64(plain_field("windows", DataType::Int64, "windows classified"), |r| r.windows)
        .add_i64(
            plain_field("windows_skipped_gap", DataType::Int64, "grid windows skipped because they overlap a gap"),
            |r| r.skipped,
        )
        .add_i64(plain_field("windows_unknown", DataType::Int64, "windows classified unknown"), |r| r.unknown)
        .add_f64(si_field("classified_s", DataType::Float64, "sum of weight_s of the classified windows"), |r| {
            r.classified_s
        })
        .add_opt_str(
            field("dominant_label", DataType::Utf8, true, None, "most frequent predicted label (ties: label order)"),
            |r| r.dominant_label.as_deref(),
        )
}

/// One recording of `recordings` (if ingested, its surface rows are in `recording_surface`).
pub(crate) struct RecordingRow {
    pub(crate) recording_id: Option<String>,
    pub(crate) path: String,
    trip_id: String,
    ingest_status: String,
    pub(crate) ingest_error: Option<String>,
    aligned_start_ns: Option<i64>,
}

/// The window contract, scaler and models of fold `all` of the training run, one classifier per
/// trained channel set.
fn read_trained(ctx: &StageContext, stage: &ClassifyStage) -> Result<ChannelSetClassifier, StageError> {
    let scalers_ds = ctx.open_input(&stage.model_input("scalers"))?;
    let what = scalers_ds.root.display().to_string();
    let spec = read_window_spec(&scalers_ds)?;
    let scaler = read_scalers(&scalers_ds)?.remove(FOLD_ALL).ok_or_else(|| {
        StageError::data(&what, None, None, format!("no scaler for fold `{FOLD_ALL}`; rerun features"))
    })?;

    let models_ds = ctx.open_input(&stage.model_input("models"))?;
    let key = (stage.config.noise.clone(), FOLD_ALL.to_string());
    let mut all = read_models(&models_ds)?;
    let available: Vec<String> = all.keys().filter(|k| k.1 == FOLD_ALL).map(|k| k.0.clone()).collect();
    let models: Vec<ModelRecord> = all.remove(&key).ok_or_else(|| {
        StageError::data(
            &models_ds.root.display().to_string(),
            None,
            None,
            format!(
                "no models for noise={} fold={FOLD_ALL} (trained levels: {available:?}); set \
                 `stages.classify.noise` or rerun train",
                stage.config.noise
            ),
        )
    })?;
    let mut sets = Vec::new();
    for (name, models) in by_channel_set(&models) {
        let channels = models[0].channels.clone();
        if let Some(m) = models.iter().find(|m| m.channels != channels) {
            return Err(StageError::data(
                "models",
                Some("channels"),
                None,
                format!("channel set `{name}`, label {}: channels {:?} differ from {channels:?}", m.label, m.channels),
            ));
        }
        let restricted = |e: crate::features::FeatureError| {
            StageError::data(
                "models",
                Some("channels"),
                None,
                format!("channel set `{name}`: {e}; the models do not match the training windows, rerun train"),
            )
        };
        let set_spec = spec.restrict(&channels).map_err(restricted)?;
        let set_scaler = scaler.select(set_spec.output_channels()).map_err(restricted)?;
        if set_spec.output_channels() != channels.as_slice() {
            return Err(restricted(crate::features::FeatureError::InvalidParam {
                param: "channels",
                reason: format!("{channels:?} are not in the windows' channel order {:?}", spec.output_channels()),
            }));
        }
        let labels = models.iter().map(|m| m.label.clone()).collect();
        let thresholds = models.iter().map(|m| m.unknown_threshold).collect();
        let classifier = GmmHmmClassifier::new(labels, models.iter().map(|m| m.model.clone()).collect())?
            .with_unknown_rule(UnknownRule::PerLabel { thresholds })?;
        let classifier = RecordingClassifier::new(set_spec, set_scaler, classifier)
            .map_err(|e| StageError::data(&what, None, None, format!("{e}; rerun features")))?;
        sets.push(NamedClassifier { name: name.to_string(), classifier });
    }
    ChannelSetClassifier::new(sets).map_err(|e| StageError::data("models", Some("channel_set"), None, e.to_string()))
}

pub(crate) fn read_recordings(ds: &Dataset) -> Result<Vec<RecordingRow>, StageError> {
    let mut out = Vec::new();
    for f in &ds.files {
        let what = format!("recordings {}", f.rel_path);
        for b in read_file(f)? {
            let id = col_str(&b, "recording_id", &what)?;
            let path = col_str(&b, "path", &what)?;
            let trip = col_str(&b, "trip_id", &what)?;
            let status = col_str(&b, "status", &what)?;
            let error = col_str(&b, "error", &what)?;
            let start = col_i64(&b, "aligned_start_time_ns", &what)?;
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
pub(crate) fn read_surface(
    files: &[&DatasetFile],
    needed: &[&'static str],
) -> Result<BTreeMap<String, SurfaceSeries>, StageError> {
    let mut out: BTreeMap<String, SurfaceSeries> = BTreeMap::new();
    // Two files with the same content share a recording id and both have surface rows; only the
    // first block of an id (contiguous rows, time increasing) is kept, so copies are never merged
    // into one series. A recording's rows may span part files of its partition.
    let mut closed: BTreeSet<String> = BTreeSet::new();
    let mut last: Option<String> = None;
    for f in files {
        let what = format!("recording_surface {}", f.rel_path);
        for b in read_file(f)? {
            let id = col_str(&b, "recording_id", &what)?;
            let t = col_f64(&b, "t_s", &what)?;
            let gap = col_bool(&b, "in_gap", &what)?;
            let cols = needed.iter().map(|c| col_f64(&b, c, &what)).collect::<Result<Vec<_>, _>>()?;
            // Runs of rows with one id are copied whole: a bulk batch has tens of millions of
            // rows, and per-row map lookups and key copies were most of this stage's time.
            let mut start = 0;
            while start < b.num_rows() {
                let rid = id.value(start);
                let mut end = start + 1;
                while end < b.num_rows() && id.value(end) == rid {
                    end += 1;
                }
                let run = start..end;
                start = end;
                let continues = last.as_deref() == Some(rid);
                if !continues && let Some(prev) = last.replace(rid.to_string()) {
                    closed.insert(prev);
                }
                if closed.contains(rid) {
                    continue;
                }
                if !out.contains_key(rid) {
                    out.insert(rid.to_string(), SurfaceSeries::default());
                }
                let s = out.get_mut(rid).expect("inserted above");
                // The same id starting again at an earlier time is a copy right after the first
                // (e.g. the next partition's first recording): the rows before it are kept.
                let times = &t.values()[run.clone()];
                let mut prev = if continues { s.t_s.last().copied() } else { None };
                let mut keep = run.len();
                for (k, &tk) in times.iter().enumerate() {
                    if prev.is_some_and(|p| tk <= p) {
                        keep = k;
                        break;
                    }
                    prev = Some(tk);
                }
                let kept = run.start..run.start + keep;
                s.t_s.extend_from_slice(&times[..keep]);
                s.in_gap.extend(kept.clone().map(|i| gap.value(i)));
                for (name, c) in needed.iter().zip(&cols) {
                    if !s.channels.contains_key(*name) {
                        s.channels.insert(name.to_string(), Vec::new());
                    }
                    let column = s.channels.get_mut(*name).expect("inserted above");
                    column.extend(kept.clone().map(|i| c.is_valid(i).then(|| c.value(i))));
                }
                if keep < run.len() {
                    closed.insert(rid.to_string());
                }
            }
        }
    }
    Ok(out)
}

/// The `recording_surface` columns of the input channels of every trained channel set.
fn needed_columns(trained: &ChannelSetClassifier) -> Result<Vec<&'static str>, StageError> {
    trained
        .input_channels()
        .iter()
        .map(|n| {
            SensorChannel::ALL.iter().map(|&c| surface_column(c)).find(|c| c == n).ok_or_else(|| {
                StageError::data(
                    "recording_surface",
                    None,
                    None,
                    format!("training channel `{n}` is not a recording_surface column"),
                )
            })
        })
        .collect()
}

/// Why a recording is not classified before its surface is read: a later copy of the same
/// content, or ingest gave it no surface rows. `None`: classify it.
fn precheck(r: &RecordingRow, duplicate_of: Option<&str>) -> Option<RecordingOutcome> {
    match (&r.recording_id, r.ingest_status.as_str()) {
        (Some(_), _) if duplicate_of.is_some() => Some(RecordingOutcome::without_windows(
            RecordingStatus::Duplicate,
            format!("same content as {}; classified once", duplicate_of.unwrap_or("")),
            None,
        )),
        (Some(_), status) if status.parse::<IngestStatus>().is_ok_and(IngestStatus::has_surface) => None,
        _ => Some(RecordingOutcome::without_windows(
            RecordingStatus::NotIngested,
            format!("ingest status {}: {}", r.ingest_status, r.ingest_error.as_deref().unwrap_or("")),
            None,
        )),
    }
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
            // Not read (the contract is in the `scalers` manifest), but a rerun of features must
            // invalidate the cached outputs, and the inputs recorded in the manifests stay as before.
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
        let mut needed = needed_columns(&trained)?;
        // The window means of these two give each window's operating point (life), whatever
        // channels the models use.
        for c in [crate::features::ROTARY_SPEED, crate::features::HOOK_LOAD] {
            if !needed.contains(&c) {
                needed.push(c);
            }
        }
        let mut recordings = read_recordings(&ctx.open("recordings")?)?;
        recordings.sort_by(|a, b| a.recording_id.cmp(&b.recording_id).then_with(|| a.path.cmp(&b.path)));
        let surface_ds = ctx.open("recording_surface")?;
        let labels: Vec<String> = trained.labels().to_vec();
        let bar = crate::progress::bar(recordings.len() as u64, "classify");
        // The first path of a recording id is classified; later copies of the same content are not.
        let mut first_path: BTreeMap<&str, &str> = BTreeMap::new();
        let mut outcomes: Vec<Option<RecordingOutcome>> = recordings
            .iter()
            .map(|r| {
                let dup = r.recording_id.as_deref().and_then(|id| {
                    let first = *first_path.entry(id).or_insert(r.path.as_str());
                    (first != r.path).then_some(first)
                });
                precheck(r, dup)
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
        let empty = SurfaceSeries::default();
        for (trip, files) in trips {
            let Some(todo) = pending.remove(trip) else { continue };
            let surface = read_surface(&files, &needed)?;
            let scored: Vec<RecordingOutcome> = todo
                .par_iter()
                .map(|&i| {
                    let id = recordings[i].recording_id.as_deref();
                    let o = trained.classify(id.and_then(|id| surface.get(id)).unwrap_or(&empty));
                    bar.inc(1);
                    o
                })
                .collect();
            for (i, o) in todo.into_iter().zip(scored) {
                outcomes[i] = Some(o);
            }
        }
        // Recordings whose trip has no surface rows at all.
        let mut outcomes: Vec<RecordingOutcome> =
            outcomes.into_iter().map(|o| o.unwrap_or_else(|| trained.classify(&empty))).collect();
        bar.finish_and_clear();

        let summary = recording_classification_table();
        let rows: Vec<ClassificationRow> = recordings
            .iter()
            .zip(&outcomes)
            .map(|(r, o)| ClassificationRow {
                recording_id: r.recording_id.clone(),
                path: r.path.clone(),
                trip_id: r.trip_id.clone(),
                status: o.status,
                error: o.error.clone(),
                sample_rate_hz: o.sample_rate_hz,
                channel_set: o.channel_set.clone(),
                windows: o.windows.len() as i64,
                skipped: o.skipped as i64,
                unknown: o.unknown_windows() as i64,
                classified_s: o.classified_s(),
                dominant_label: o
                    .dominant_label(labels.len())
                    .map(|l| l.map_or_else(|| crate::evaluate::UNKNOWN.to_string(), |i| labels[i].clone())),
            })
            .collect();

        let mut failed = 0u64;
        let table = recording_windows_table(labels);
        let mut w = ctx.writer("recording_windows", table.schema(), &["trip_id"])?;
        for (r, o) in recordings.iter().zip(&mut outcomes) {
            if o.status == RecordingStatus::Failed {
                failed += 1;
                tracing::warn!("{}: not classified: {}", r.path, o.error.as_deref().unwrap_or(""));
            }
            if let Some(id) = &r.recording_id
                && !o.windows.is_empty()
            {
                let batch = RecordingWindows {
                    recording_id: id.clone(),
                    channel_set: o.channel_set.clone().unwrap_or_default(),
                    aligned_start_ns: r.aligned_start_ns.unwrap_or(0),
                    windows: std::mem::take(&mut o.windows),
                };
                w.write(&[&r.trip_id], &table.batch(&batch)?)?;
            }
        }
        ctx.record_item_failures(failed);
        if trained.sets().len() > 1 {
            // Which trained set classified how many recordings, richest first.
            let counts: Vec<String> = trained
                .sets()
                .iter()
                .map(|set| {
                    let n = outcomes.iter().filter(|o| o.channel_set.as_deref() == Some(set.name.as_str())).count();
                    format!("{} {n}", set.name)
                })
                .collect();
            ctx.note(format!("recordings per channel set: {}", counts.join(", ")));
        }
        ctx.commit(w)?;

        let mut w = ctx.writer("recording_classification", summary.schema(), &[])?;
        w.write(&[], &summary.batch(&rows)?)?;
        ctx.commit(w)?;
        Ok(())
    }
}
