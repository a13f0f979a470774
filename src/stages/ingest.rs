//! `ingest`: MCAP recordings → `recordings`, `recording_surface`, `recording_gaps`.
//!
//! Every recording is read through one mapping file (`datasets/mappings/*.toml`,
//! format in `recordings::mapping`), converted to SI and aligned onto one clock
//! by `recordings::align` (grid at `alignment.rate_hz` over the span all present
//! channels cover; linear interpolation or as-of, as the mapping says). Gaps
//! are recorded, never filled: a grid point inside a gap is null and flagged
//! `in_gap`. Files are processed in parallel; a bad file does not stop the
//! batch: it gets a `recordings` row with status `failed` and the reason, no
//! surface rows, and counts as a failed item (the CLI then exits with 1).
//! Paths with the same content are ingested once, under the first path; the
//! others get a `duplicate` row. A rerun reuses the rows of files whose path and
//! content hash are unchanged from the stage's previous outputs
//! (`ingest_reuse`), so only new and changed files are parsed and the result
//! equals a fresh run. Column reference: docs/stages/ingest.md.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::{ArrayRef, Float64Array, RecordBatch, StringArray, builder::ListBuilder, builder::StringBuilder};
use arrow_schema::{DataType, Field, SchemaRef};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::dataset::hash::file_sha256;
use crate::dataset::units::{field, plain_field, si_field};
use crate::pipeline::{PipelineError, Stage, StageContext, StageError, StageInput, StageSpec, input_ref};
use crate::recordings::ingest::ns;
use crate::recordings::{
    AlignedFrame, MappingSpec, McapFile, RecordingError, SensorChannel, ValidMapping, ingest_recording, read_mcap,
};
pub use crate::recordings::{IngestStatus, TripRule};
use crate::stages::ingest_reuse::{PreviousIngest, PreviousRow, matching_previous};
use crate::stages::io::{Table, bools, floats, repeated};

/// Where the recordings are: a directory scanned recursively for `*.mcap`, explicit
/// files, or the file list of a dataset written by an upstream stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum RecordingsSource {
    /// A directory, scanned recursively (hidden entries skipped), files sorted by path.
    /// Relative paths are relative to the working directory, like every input path.
    Dir(PathBuf),
    /// An explicit list of files.
    Files(Vec<PathBuf>),
    /// `{ dataset = "exported_recordings" }`: the files listed in the `path` column
    /// (relative to the output root) of a dataset in the output root, e.g. the one the
    /// `export_mcap` stage writes. Makes ingest depend on that stage, so it runs after it
    /// and reruns when the export changes, wherever `--out` points.
    Dataset {
        /// Dataset name in the output root.
        dataset: String,
    },
}

/// One file to ingest.
struct Source {
    /// Where to read it.
    path: PathBuf,
    /// How it is named in the outputs (the `path` column, error messages): relative to the
    /// batch root (the recordings directory, or the output root for a dataset source), or as
    /// listed for an explicit file list. Never the working directory or the output root, so a
    /// batch gives the same bytes wherever it is run.
    name: String,
    trip_id: String,
    /// SHA-256 the listing dataset recorded for the file, if any.
    expected_sha256: Option<String>,
}

/// `[stages.ingest]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IngestConfig {
    /// Directory (recursive `*.mcap`) or list of files.
    pub recordings: RecordingsSource,
    /// Mapping file (topics/fields → surface channels, units, alignment).
    pub mapping: PathBuf,
    /// Trip id rule. Default `parent_dir`.
    #[serde(default)]
    pub trip_id: TripRule,
    /// Stop the whole stage (nothing written, exit 2) at the first bad file
    /// instead of recording it as failed. Default false.
    #[serde(default)]
    pub fail_on_error: bool,
    /// Grid rate (Hz) in place of the mapping's `alignment.rate_hz`: one writer's mapping serves
    /// rigs that log it at other rates (e.g. the drilltwin export of a 200 Hz simulation).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alignment_rate_hz: Option<f64>,
}

/// The ingest stage.
pub struct IngestStage {
    config: IngestConfig,
    mapping: ValidMapping,
    /// `config.mapping` as read: a relative path missing from the working directory
    /// falls back to the source checkout, like the simulate stage's inputs, so the
    /// built-in quickstart runs from any directory.
    mapping_path: PathBuf,
}

/// Reads and checks a mapping file.
pub fn load_mapping(path: &Path) -> Result<ValidMapping, StageError> {
    let text = std::fs::read_to_string(path).map_err(|e| StageError::io("cannot read mapping", path, e))?;
    let spec: MappingSpec =
        toml::from_str(&text).map_err(|e| StageError::file(path, None, format!("not a mapping: {e}")))?;
    spec.check().map_err(|e| StageError::item(format!("mapping {}", path.display()), e))
}

impl IngestStage {
    /// Builds the stage from its pipeline table (reads and checks the mapping).
    pub fn factory(spec: &StageSpec) -> Result<Box<dyn Stage>, PipelineError> {
        let config: IngestConfig = spec.config()?;
        if let TripRule::Constant(c) = &config.trip_id
            && c.is_empty()
        {
            return Err(spec.problem(&["trip_id"], "constant trip id must not be empty"));
        }
        if let RecordingsSource::Files(files) = &config.recordings
            && files.is_empty()
        {
            return Err(spec.problem(&["recordings"], "empty list; give a directory or at least one file"));
        }
        let mapping_path = spec.input_file(&["mapping"], &config.mapping)?;
        let mut mapping = load_mapping(&mapping_path).map_err(|e| spec.problem(&["mapping"], e.to_string()))?;
        if let Some(rate) = config.alignment_rate_hz {
            if !(rate.is_finite() && rate > 0.0) {
                return Err(spec.problem(&["alignment_rate_hz"], format!("got {rate}: a grid rate in Hz, > 0")));
            }
            mapping.alignment.rate_hz = rate;
        }
        if mapping.channels.is_empty() {
            return Err(spec.problem(&["mapping"], "the mapping has no [[channels]]; nothing would be ingested"));
        }
        Ok(Box::new(IngestStage { config, mapping, mapping_path }))
    }

    /// The recordings to ingest, sorted by path, each with its trip id; `out` (the
    /// output root) is needed for a dataset source only.
    fn files(&self, out: Option<&Path>) -> Result<Vec<Source>, StageError> {
        let plain = |v: Vec<(PathBuf, String, String)>| {
            v.into_iter().map(|(path, name, trip_id)| Source { path, name, trip_id, expected_sha256: None }).collect()
        };
        match &self.config.recordings {
            RecordingsSource::Dir(root) => {
                if !root.is_dir() {
                    return Err(StageError::file(
                        root,
                        None,
                        "the recordings directory does not exist or is not a directory",
                    ));
                }
                if let Some(out) = out {
                    refuse_inside_outputs(root, out)?;
                }
                let mut files = Vec::new();
                scan(root, &mut files)?;
                files.sort();
                Ok(plain(
                    files
                        .into_iter()
                        .map(|p| {
                            let t = self.trip(Some(root), &p);
                            let name = relative_name(root, &p);
                            (p, name, t)
                        })
                        .collect(),
                ))
            }
            RecordingsSource::Files(list) => {
                let mut files = list.clone();
                files.sort();
                files.dedup();
                if let Some(out) = out {
                    for f in &files {
                        refuse_inside_outputs(f, out)?;
                    }
                }
                Ok(plain(
                    files
                        .into_iter()
                        .map(|p| {
                            let t = self.trip(None, &p);
                            let name = p.display().to_string();
                            (p, name, t)
                        })
                        .collect(),
                ))
            }
            RecordingsSource::Dataset { dataset } => {
                let out = out.ok_or_else(|| StageError::Contract {
                    stage: "ingest".into(),
                    reason: "a dataset source is listed at run time only".into(),
                })?;
                let mut files = listed_files(out, dataset)?;
                files.sort_by(|a, b| a.path.cmp(&b.path));
                files.dedup_by(|a, b| a.path == b.path);
                for f in &mut files {
                    f.trip_id = self.trip(None, &f.path);
                }
                Ok(files)
            }
        }
    }

    fn trip(&self, root: Option<&Path>, path: &Path) -> String {
        self.config.trip_id.trip_id(root, path)
    }
}

/// Row order of the outputs, for `drilltwin merge`: recordings by (recording id, path), the
/// per-recording tables by recording id; see [`crate::stages::merge_order`].
pub(crate) const MERGE_ORDER: &[(&str, &[&str])] = &[
    ("recordings", &["recording_id", "path"]),
    ("recording_surface", &["recording_id"]),
    ("recording_gaps", &["recording_id"]),
];

/// The files of `shard` (all without one). A file's shard follows its content (the SHA-256 that
/// becomes its recording id; the path when it cannot be read), so copies of one recording land
/// in the same shard and `classify` marks the later ones `duplicate` as a complete run does.
fn in_shard(files: Vec<Source>, shard: Option<crate::dataset::Shard>) -> Vec<Source> {
    let Some(shard) = shard else { return files };
    let keep: Vec<bool> = files
        .par_iter()
        .map(|f| {
            let key = f.expected_sha256.clone().or_else(|| file_sha256(&f.path).ok());
            shard.contains(&key.unwrap_or_else(|| f.name.clone()))
        })
        .collect();
    files.into_iter().zip(keep).filter_map(|(f, k)| k.then_some(f)).collect()
}

/// The files a dataset lists: `path` (relative to the output root) and, when present,
/// `sha256` of the content the listing stage wrote.
fn listed_files(out: &Path, dataset: &str) -> Result<Vec<Source>, StageError> {
    use crate::stages::io::col_str;
    use arrow_array::Array;
    let ds = crate::dataset::Dataset::open(&out.join(dataset))
        .map_err(|e| StageError::item(format!("recordings dataset `{dataset}`"), e))?;
    let mut files = Vec::new();
    for f in &ds.files {
        let what = format!("{dataset} {}", f.rel_path);
        for b in crate::dataset::read_file(f).map_err(|e| StageError::item(what.clone(), e))? {
            let paths = col_str(&b, "path", &what)?;
            let sha = b.schema().index_of("sha256").is_ok().then(|| col_str(&b, "sha256", &what)).transpose()?;
            for i in 0..b.num_rows() {
                if paths.is_null(i) {
                    return Err(StageError::data(&what, Some("path"), Some(i), "a file path, found null"));
                }
                files.push(Source {
                    path: out.join(paths.value(i)),
                    name: paths.value(i).to_string(),
                    trip_id: String::new(),
                    expected_sha256: sha.filter(|c| c.is_valid(i)).map(|c| c.value(i).to_string()),
                });
            }
        }
    }
    Ok(files)
}

/// `path` (found under `root` by [`scan`]) relative to `root`, with `/` separators.
fn relative_name(root: &Path, path: &Path) -> String {
    let rel = path.strip_prefix(root).unwrap_or(path);
    rel.components().map(|c| c.as_os_str().to_string_lossy()).collect::<Vec<_>>().join("/")
}

/// Recursive `*.mcap` listing; hidden entries (`.name`) are skipped.
fn scan(dir: &Path, out: &mut Vec<PathBuf>) -> Result<(), StageError> {
    let entries = std::fs::read_dir(dir).map_err(|e| StageError::io("cannot list", dir, e))?;
    for e in entries {
        let e = e.map_err(|e| StageError::io("cannot list", dir, e))?;
        if e.file_name().to_string_lossy().starts_with('.') {
            continue;
        }
        let p = e.path();
        if p.is_dir() {
            scan(&p, out)?;
        } else if p.extension().is_some_and(|x| x == "mcap") {
            out.push(p);
        }
    }
    Ok(())
}

/// Column name of a surface channel in `recording_surface`.
pub fn surface_column(c: SensorChannel) -> &'static str {
    match c {
        SensorChannel::MotorCurrent => "motor_current_a",
        SensorChannel::AxialAcceleration => "axial_accel_m_s2",
        SensorChannel::RotarySpeed => "rotary_speed_rad_s",
        SensorChannel::HookLoad => "hook_load_n",
        SensorChannel::SurfaceTorque => "surface_torque_nm",
        SensorChannel::BitSpeed => "bit_speed_rad_s",
    }
}

/// A `List<Utf8>` column with nullable items (`channels_found`, `warnings`).
fn string_lists<R>(rows: &[R], get: impl Fn(&R) -> &[String]) -> ArrayRef {
    let mut b = ListBuilder::new(StringBuilder::new());
    for r in rows {
        for v in get(r) {
            b.values().append_value(v);
        }
        b.append(true);
    }
    Arc::new(b.finish())
}

/// `List<Utf8>` with nullable items, as [`string_lists`] builds it.
fn string_list_type() -> DataType {
    DataType::List(Arc::new(Field::new("item", DataType::Utf8, true)))
}

/// The `recordings` columns, one row per file.
fn recordings_table() -> Table<[Outcome]> {
    let mut t = Table::<[Outcome]>::new()
        .add_opt_str(
            field("recording_id", DataType::Utf8, true, None, "SHA-256 hex of the file content (null if unreadable)"),
            |r| r.recording_id.as_deref(),
        )
        .add_str(
            plain_field(
                "path",
                DataType::Utf8,
                "file path relative to the batch root (the manifest's config.recordings; the output root for a \
                 dataset source)",
            ),
            |r| &r.path,
        )
        .add_str(plain_field("trip_id", DataType::Utf8, "trip the recording belongs to"), |r| &r.trip_id)
        .add_str(plain_field("status", DataType::Utf8, "ok | partial | recovered | failed | duplicate"), |r| {
            r.status.as_str()
        })
        .add_opt_str(
            field("error_kind", DataType::Utf8, true, None, "failure category (docs/stages/ingest.md); null when ok"),
            |r| r.error_kind,
        )
        .add_opt_str(
            field("error", DataType::Utf8, true, None, "why the file failed, or what is missing for partial"),
            |r| r.error.as_deref(),
        )
        .add_opt_str(
            field(
                "duplicate_of",
                DataType::Utf8,
                true,
                None,
                "status duplicate: the path whose row holds this content",
            ),
            |r| r.duplicate_of.as_deref(),
        )
        .add_opt_i64(
            field(
                "start_time_ns",
                DataType::Int64,
                true,
                Some("ns"),
                "earliest message log time, ns since the Unix epoch",
            ),
            |r| r.start_ns,
        )
        .add_opt_i64(
            field("end_time_ns", DataType::Int64, true, Some("ns"), "latest message log time, ns since the Unix epoch"),
            |r| r.end_ns,
        )
        .add_opt_f64(field("duration_s", DataType::Float64, true, Some("s"), "end - start"), |r| {
            Some((r.end_ns? - r.start_ns?) as f64 * 1e-9)
        })
        .add_opt_i64(
            field(
                "aligned_start_time_ns",
                DataType::Int64,
                true,
                Some("ns"),
                "log time of t_s = 0 in recording_surface",
            ),
            |r| r.aligned_start_ns,
        )
        .column(field("channels_found", string_list_type(), false, None, "surface channels with samples"), |rows| {
            string_lists(rows, |r| &r.channels)
        });
    for (k, c) in SensorChannel::ALL.into_iter().enumerate() {
        t = t.add_opt_f64(
            field(&format!("{}_rate_hz", c.name()), DataType::Float64, true, Some("Hz"), "mean sample rate"),
            move |r| r.rates[k],
        );
    }
    t.add_opt_i64(field("messages", DataType::Int64, true, None, "messages in the file (all topics)"), |r| r.messages)
        .add_i64(plain_field("decoded_messages", DataType::Int64, "mapped messages decoded into samples"), |r| {
            r.decoded
        })
        .add_i64(plain_field("decode_failures", DataType::Int64, "mapped messages that did not decode"), |r| {
            r.decode_failures
        })
        .add_i64(plain_field("samples", DataType::Int64, "rows written to recording_surface"), |r| r.samples)
        .add_i64(plain_field("gaps", DataType::Int64, "gap records over all channels"), |r| r.gaps.len() as i64)
        // fold from +0.0: an empty f64 sum is -0.0
        .add_f64(si_field("gap_s", DataType::Float64, "total gap duration over all channels"), |r| {
            r.gaps.iter().fold(0.0, |a, g| a + (g.2 - g.1))
        })
        .column(
            field(
                "warnings",
                string_list_type(),
                false,
                None,
                "MCAP spec deviations that were tolerated (docs/stages/ingest.md)",
            ),
            |rows| string_lists(rows, |r| &r.warnings),
        )
        .add_opt_i64(
            field(
                "statistics_messages",
                DataType::Int64,
                true,
                None,
                "message count the file's Statistics record claims (null without one); `messages` is what was read",
            ),
            |r| r.statistics_messages,
        )
        .add_opt_i64(
            field(
                "recovered_to_byte",
                DataType::Int64,
                true,
                None,
                "status recovered: byte offset where reading stopped (end of the last complete record)",
            ),
            |r| r.recovered_to_byte,
        )
        .add_opt_f64(
            field(
                "depth_m",
                DataType::Float64,
                true,
                Some("m"),
                "measured depth from the file's metadata (mapping [depth]); null when not configured or not found \
                 (see warnings)",
            ),
            |r| r.depth_m,
        )
}

/// Schema of `recordings`.
pub fn recordings_schema() -> SchemaRef {
    recordings_table().schema()
}

/// One recording's aligned surface: the rows of `recording_surface`.
struct AlignedSurface<'a> {
    recording_id: &'a str,
    frame: &'a AlignedFrame,
    /// Grid time of the first row (`t_s` = 0).
    origin: f64,
}

impl AlignedSurface<'_> {
    /// Whether row `i` of a present channel is inside a gap (NaN).
    fn in_gap(&self, i: usize) -> bool {
        SensorChannel::ALL.iter().filter_map(|&c| self.frame.column(c)).any(|v| v[i].is_nan())
    }
}

/// The `recording_surface` columns (partitioned by `trip_id`).
fn surface_table<'a>() -> Table<AlignedSurface<'a>> {
    type R<'a> = AlignedSurface<'a>;
    let mut t = Table::<R<'a>>::new()
        .column(plain_field("recording_id", DataType::Utf8, "SHA-256 hex of the file content"), |r: &R<'a>| {
            repeated(r.frame.t_s.len(), r.recording_id)
        })
        .column(si_field("t_s", DataType::Float64, "time since the recording's aligned start"), |r: &R<'a>| {
            floats(r.frame.t_s.iter().map(|t| t - r.origin))
        });
    for c in SensorChannel::ALL {
        t = t.column(
            field(
                surface_column(c),
                DataType::Float64,
                true,
                Some(c.si_unit()),
                "null where the channel is missing or inside a gap",
            ),
            move |r: &R<'a>| -> ArrayRef {
                Arc::new(match r.frame.column(c) {
                    Some(v) => v.iter().map(|&x| (!x.is_nan()).then_some(x)).collect::<Float64Array>(),
                    None => Float64Array::new_null(r.frame.t_s.len()),
                })
            },
        );
    }
    t.column(plain_field("in_gap", DataType::Boolean, "some present channel is inside a gap"), |r: &R<'a>| {
        bools((0..r.frame.t_s.len()).map(|i| r.in_gap(i)))
    })
}

/// Schema of `recording_surface` (partitioned by `trip_id`).
pub fn surface_schema() -> SchemaRef {
    surface_table().schema()
}

/// One row of `recording_gaps`.
struct GapRow<'a> {
    recording_id: &'a str,
    channel: &'static str,
    start_s: f64,
    end_s: f64,
    nominal_period_s: f64,
}

/// The `recording_gaps` columns, one row per gap.
fn gaps_table<'a>() -> Table<[GapRow<'a>]> {
    Table::<[GapRow<'a>]>::new()
        .add_str(plain_field("recording_id", DataType::Utf8, "SHA-256 hex of the file content"), |r| r.recording_id)
        .add_str(plain_field("channel", DataType::Utf8, "surface channel"), |r| r.channel)
        .add_f64(
            si_field("start_s", DataType::Float64, "last sample before the gap, same clock as recording_surface.t_s"),
            |r| r.start_s,
        )
        .add_f64(si_field("end_s", DataType::Float64, "first sample after the gap"), |r| r.end_s)
        .add_f64(si_field("nominal_period_s", DataType::Float64, "nominal sample period used for the test"), |r| {
            r.nominal_period_s
        })
}

/// Schema of `recording_gaps`.
pub fn gaps_schema() -> SchemaRef {
    gaps_table().schema()
}

/// What ingesting one file produced.
struct Outcome {
    path: String,
    trip_id: String,
    recording_id: Option<String>,
    status: IngestStatus,
    error_kind: Option<&'static str>,
    error: Option<String>,
    /// Status `duplicate`: the first path (sorted) with the same content.
    duplicate_of: Option<String>,
    start_ns: Option<i64>,
    end_ns: Option<i64>,
    aligned_start_ns: Option<i64>,
    channels: Vec<String>,
    rates: [Option<f64>; SensorChannel::ALL.len()],
    messages: Option<i64>,
    decoded: i64,
    decode_failures: i64,
    samples: i64,
    gaps: Vec<(SensorChannel, f64, f64, f64)>,
    surface: Option<RecordBatch>,
    warnings: Vec<String>,
    statistics_messages: Option<i64>,
    recovered_to_byte: Option<i64>,
    depth_m: Option<f64>,
}

impl Outcome {
    fn failed(src: &Source, recording_id: Option<String>, kind: &'static str, error: String) -> Self {
        Outcome {
            path: src.name.clone(),
            trip_id: src.trip_id.clone(),
            recording_id,
            status: IngestStatus::Failed,
            error_kind: Some(kind),
            error: Some(error),
            duplicate_of: None,
            start_ns: None,
            end_ns: None,
            aligned_start_ns: None,
            channels: Vec::new(),
            rates: [None; SensorChannel::ALL.len()],
            messages: None,
            decoded: 0,
            decode_failures: 0,
            samples: 0,
            gaps: Vec::new(),
            surface: None,
            warnings: Vec::new(),
            statistics_messages: None,
            recovered_to_byte: None,
            depth_m: None,
        }
    }

    /// A second path with content already ingested under `first`: no data of its own.
    fn duplicate(src: &Source, id: &str, first: &Source) -> Self {
        let mut o = Outcome::failed(src, Some(id.to_string()), "", String::new());
        o.status = IngestStatus::Duplicate;
        o.error_kind = None;
        o.error = None;
        o.duplicate_of = Some(first.name.clone());
        o
    }
}

/// Ingests one file; never panics on its content, every problem becomes a `failed` outcome.
fn ingest_one(src: &Source, mapping: &ValidMapping) -> Outcome {
    let file = match open_named(src) {
        Ok(f) => f,
        Err(e) => return Outcome::failed(src, file_sha256(&src.path).ok(), e.kind(), e.to_string()),
    };
    let id = file.recording_id();
    if let Some(expected) = &src.expected_sha256
        && *expected != id
    {
        let e = format!(
            "{}: content (sha256 {id}) differs from the sha256 {expected} its listing dataset recorded; the file \
             changed after it was written (rerun the stage that wrote it, e.g. with --force)",
            src.name
        );
        return Outcome::failed(src, Some(id), "changed_since_listed", e);
    }
    let rec = match read_mcap(&file, mapping) {
        Ok(r) => r,
        Err(e) => return Outcome::failed(src, Some(id), e.kind(), e.to_string()),
    };
    drop(file);
    let mut out = Outcome::failed(src, Some(id.clone()), "", String::new());
    out.start_ns = Some(ns(rec.summary.start_log_time_ns));
    out.end_ns = Some(ns(rec.summary.end_log_time_ns));
    out.messages = Some(ns(rec.summary.message_count));
    out.statistics_messages = rec.summary.statistics_message_count.map(ns);
    out.warnings = rec.summary.warnings.clone();
    out.depth_m = rec.depth_m;
    out.recovered_to_byte = rec.summary.recovery.as_ref().and_then(|r| r.offset).map(ns);
    out.decode_failures = rec.failures.len() as i64;
    let ingested = match ingest_recording(&rec, mapping) {
        Ok(s) => s,
        Err(f) => {
            out.error_kind = Some(f.kind);
            out.error = Some(format!("{}: {}", src.name, f.message));
            return out;
        }
    };
    let rows = AlignedSurface { recording_id: &id, frame: &ingested.frame, origin: ingested.origin };
    match surface_table().batch(&rows) {
        Ok(b) => out.surface = Some(b),
        Err(e) => {
            out.error_kind = Some("internal");
            out.error = Some(format!("{}: {e}", src.name));
            return out;
        }
    }
    out.samples = ingested.frame.t_s.len() as i64;
    out.aligned_start_ns = Some(ingested.aligned_start_ns);
    out.channels = ingested.channels;
    out.rates = ingested.rates;
    out.decoded = ingested.decoded;
    out.gaps = ingested.gaps;
    out.status = ingested.status;
    out.error_kind = ingested.error_kind;
    out.error = ingested.error;
    out
}

/// Opens the file of `src`, labelled with its batch-relative name so that messages (which
/// land in the `error` column) do not depend on where the batch is.
fn open_named(src: &Source) -> Result<McapFile, crate::recordings::RecordingError> {
    use crate::recordings::mcap_file::MAX_FILE_BYTES;
    let name = PathBuf::from(&src.name);
    let io = |source| RecordingError::Io { path: name.clone(), source };
    let len = std::fs::metadata(&src.path).map_err(io)?.len();
    if len > MAX_FILE_BYTES {
        return Err(RecordingError::TooLarge {
            path: name,
            what: "file size".into(),
            value: len,
            limit: MAX_FILE_BYTES,
        });
    }
    let bytes = std::fs::read(&src.path).map_err(io)?;
    McapFile::from_bytes(name, bytes)
}

fn recordings_batch(rows: &[Outcome]) -> Result<RecordBatch, StageError> {
    Ok(recordings_table().batch(rows)?)
}

fn gaps_batch(rows: &[Outcome]) -> Result<RecordBatch, StageError> {
    let mut gaps: Vec<GapRow> = Vec::new();
    for r in rows {
        let mut own = r.gaps.clone();
        own.sort_by(|x, y| x.0.name().cmp(y.0.name()).then(x.1.total_cmp(&y.1)));
        gaps.extend(own.into_iter().map(|(c, start_s, end_s, nominal_period_s)| GapRow {
            recording_id: r.recording_id.as_deref().unwrap_or_default(),
            channel: c.name(),
            start_s,
            end_s,
            nominal_period_s,
        }));
    }
    Ok(gaps_table().batch(&gaps)?)
}

/// What to do with one file.
enum Action {
    /// Parse, decode and align it.
    Process,
    /// Copy its rows from the previous outputs.
    Reuse(PreviousRow),
    /// Same content as the file at this index of the listing, which is ingested instead.
    Duplicate(usize),
}

/// One file of the listing with its content hash and what to do with it.
struct Planned {
    file: usize,
    recording_id: Option<String>,
    action: Action,
}

/// Hashes every file (in parallel) and decides, per file, whether to process, reuse or mark it
/// as a duplicate; sorted by (recording id, path), the order of every output.
///
/// Duplicates: of the paths sharing one content hash, the first in path order is ingested;
/// the others get a `duplicate` row naming it, and no surface or gap rows.
/// Fails when `path` lies inside one of ingest's own output datasets under `out`: committing
/// the dataset replaces that directory, and the recordings in it would be lost (e.g. an
/// `export_mcap` directory named `recordings` in the same output root).
fn refuse_inside_outputs(path: &Path, out: &Path) -> Result<(), StageError> {
    let (Ok(p), Ok(o)) = (path.canonicalize(), out.canonicalize()) else { return Ok(()) };
    for d in ["recordings", "recording_surface", "recording_gaps"] {
        if p.starts_with(o.join(d)) {
            return Err(StageError::file(
                path,
                None,
                format!(
                    "lies inside `{}`, the `{d}` dataset ingest writes, which would replace it; move the \
                     recordings or use another --out",
                    out.join(d).display()
                ),
            ));
        }
    }
    Ok(())
}

fn plan(files: &[Source], previous: Option<&PreviousIngest>) -> Vec<Planned> {
    let ids: Vec<Option<String>> = files.par_iter().map(|f| file_sha256(&f.path).ok()).collect();
    let mut order: Vec<usize> = (0..files.len()).collect();
    order.sort_by(|&a, &b| ids[a].cmp(&ids[b]).then_with(|| files[a].path.cmp(&files[b].path)));
    let mut out: Vec<Planned> = Vec::with_capacity(files.len());
    let mut first: Option<(usize, &str)> = None;
    for i in order {
        let src = &files[i];
        let id = ids[i].clone();
        let action = match (id.as_deref(), first) {
            (Some(id), Some((f, fid))) if fid == id => Action::Duplicate(f),
            (Some(id), _) => {
                first = Some((i, ids[i].as_deref().expect("some")));
                let listed_ok = src.expected_sha256.as_deref().is_none_or(|e| e == id);
                match previous.and_then(|p| p.reusable(&src.name, id, &src.trip_id)).filter(|_| listed_ok) {
                    Some(row) => Action::Reuse(row.clone()),
                    None => Action::Process,
                }
            }
            (None, _) => Action::Process,
        };
        out.push(Planned { file: i, recording_id: id, action });
    }
    out
}

/// One file's output rows, new or reused: its `recordings` row, its gap rows and its surface.
struct Rows {
    recording_id: Option<String>,
    path: String,
    trip_id: String,
    status: IngestStatus,
    error: Option<String>,
    record: RecordBatch,
    gaps: RecordBatch,
    surface: Option<RecordBatch>,
}

impl Rows {
    fn from_outcome(mut o: Outcome) -> Result<Self, StageError> {
        let surface = o.surface.take();
        Ok(Rows {
            record: recordings_batch(std::slice::from_ref(&o))?,
            gaps: gaps_batch(std::slice::from_ref(&o))?,
            recording_id: o.recording_id,
            path: o.path,
            trip_id: o.trip_id,
            status: o.status,
            error: o.error,
            surface,
        })
    }

    fn reused(
        src: &Source,
        recording_id: Option<String>,
        status: IngestStatus,
        record: RecordBatch,
        gaps: RecordBatch,
        surface: Option<RecordBatch>,
    ) -> Result<Self, StageError> {
        let error = (status == IngestStatus::Failed).then(|| {
            use arrow_array::Array;
            let e = record.column_by_name("error").and_then(|c| c.as_any().downcast_ref::<StringArray>().cloned());
            e.filter(|e| e.is_valid(0)).map(|e| e.value(0).to_string()).unwrap_or_default()
        });
        Ok(Rows {
            recording_id,
            path: src.name.clone(),
            trip_id: src.trip_id.clone(),
            status,
            error,
            record,
            gaps,
            surface,
        })
    }

    fn without_surface(mut self) -> Self {
        self.surface = None;
        self
    }
}

impl IngestStage {
    /// The stage's previous outputs in `out`, when rows of them can be reused (same config,
    /// same mapping content, one consistent run, current schemas).
    fn previous(&self, out: &Path) -> Result<Option<PreviousIngest>, StageError> {
        // Named exactly as the runner names the stage's inputs in the manifests (a file of the
        // source tree by its path inside it), or nothing would ever match.
        let mapping =
            input_ref(out, &StageInput::File(self.mapping_path.clone()))?.expect("a file input always has a reference");
        let outputs = ["recordings", "recording_surface", "recording_gaps"];
        let Some(sets) = matching_previous(out, self.name(), &self.config(), &outputs, &[mapping]) else {
            return Ok(None);
        };
        PreviousIngest::open(sets, recordings_schema(), surface_schema(), gaps_schema())
    }

    /// Ingests a planned file; a file whose content no longer has the planned hash changed
    /// while the run read it and fails (its rows would otherwise be out of order).
    fn ingest_planned(&self, src: &Source, p: &Planned) -> Outcome {
        let o = ingest_one(src, &self.mapping);
        match (&p.recording_id, &o.recording_id) {
            (Some(planned), Some(read)) if planned != read => Outcome::failed(
                src,
                Some(read.clone()),
                "changed_during_run",
                format!(
                    "{}: content changed while ingest ran (sha256 {planned} when listed, {read} when read); \
                     rerun the stage",
                    src.name
                ),
            ),
            _ => o,
        }
    }
}

impl Stage for IngestStage {
    fn name(&self) -> &str {
        "ingest"
    }

    fn inputs(&self) -> Vec<StageInput> {
        let label = match &self.config.recordings {
            RecordingsSource::Dir(d) => d.display().to_string(),
            RecordingsSource::Files(_) => "recordings".into(),
            // The listing dataset's content hash covers each file's sha256.
            RecordingsSource::Dataset { dataset } => {
                return vec![StageInput::File(self.mapping_path.clone()), StageInput::Dataset(dataset.clone())];
            }
        };
        // A listing error here yields an empty set; `run` reports it.
        let paths = self.files(None).unwrap_or_default().into_iter().map(|f| f.path).collect();
        vec![StageInput::File(self.mapping_path.clone()), StageInput::Files { label, paths }]
    }

    fn outputs(&self) -> Vec<String> {
        vec!["recordings".into(), "recording_surface".into(), "recording_gaps".into()]
    }

    fn config(&self) -> serde_json::Value {
        serde_json::to_value(&self.config).unwrap_or_default()
    }

    fn shardable(&self) -> bool {
        true
    }

    fn run(&self, ctx: &mut StageContext) -> Result<(), StageError> {
        let files = in_shard(self.files(Some(ctx.out()))?, ctx.shard());
        let mut previous = self.previous(ctx.out())?;
        let plan = plan(&files, previous.as_ref());
        let bar = crate::progress::bar(plan.len() as u64, "ingest");
        let mut surface_w = ctx.writer("recording_surface", surface_schema(), &["trip_id"])?;
        let mut rows: Vec<Rows> = Vec::with_capacity(plan.len());
        let (mut processed, mut reused, mut duplicates, mut n_failed) = (0u64, 0u64, 0u64, 0u64);
        // Chunks in recording-id order keep memory to a few recordings per thread while the
        // surface is written in the same order as one sorted pass would.
        let chunk = (rayon::current_num_threads() * 4).max(8);
        for part in plan.chunks(chunk) {
            let fresh: Vec<Option<Outcome>> = part
                .par_iter()
                .map(|p| matches!(p.action, Action::Process).then(|| self.ingest_planned(&files[p.file], p)))
                .collect();
            for (p, o) in part.iter().zip(fresh) {
                let src = &files[p.file];
                let done = match (&p.action, o) {
                    (Action::Process, Some(o)) => {
                        processed += 1;
                        Rows::from_outcome(o)?
                    }
                    (Action::Duplicate(first), _) => {
                        duplicates += 1;
                        let id = p.recording_id.as_deref().unwrap_or_default();
                        Rows::from_outcome(Outcome::duplicate(src, id, &files[*first]))?
                    }
                    (Action::Reuse(row), _) => {
                        let id = p.recording_id.as_deref().unwrap_or_default();
                        let prev = previous.as_mut().expect("reuse is planned from previous outputs");
                        match prev.take(row, id) {
                            Ok(Some((record, gaps, surface))) => {
                                reused += 1;
                                Rows::reused(src, p.recording_id.clone(), row.status, record, gaps, surface)?
                            }
                            other => {
                                if let Err(e) = other {
                                    tracing::warn!(
                                        "{}: previous rows unreadable, ingesting again: {e}",
                                        src.path.display()
                                    );
                                }
                                processed += 1;
                                Rows::from_outcome(self.ingest_planned(src, p))?
                            }
                        }
                    }
                    (Action::Process, None) => unreachable!("processed above"),
                };
                bar.inc(1);
                if done.status == IngestStatus::Failed {
                    n_failed += 1;
                    tracing::warn!("{}: failed: {}", done.path, done.error.as_deref().unwrap_or(""));
                    if self.config.fail_on_error {
                        let e = RecordingError::FailOnError { message: done.error.clone().unwrap_or_default() };
                        return Err(StageError::item(format!("recording {}", done.path), e));
                    }
                }
                if let Some(b) = &done.surface {
                    surface_w.write(&[&done.trip_id], b)?;
                }
                rows.push(done.without_surface());
            }
        }
        bar.finish_and_clear();
        ctx.record_item_failures(n_failed);
        // Already in this order unless a file changed while the run read it.
        rows.sort_by(|a, b| a.recording_id.cmp(&b.recording_id).then_with(|| a.path.cmp(&b.path)));
        ctx.commit(surface_w)?;
        let concat = |schema: SchemaRef, batches: Vec<&RecordBatch>| {
            arrow_select::concat::concat_batches(&schema, batches).map_err(StageError::from)
        };
        let mut w = ctx.writer("recordings", recordings_schema(), &[])?;
        w.write(&[], &concat(recordings_schema(), rows.iter().map(|r| &r.record).collect())?)?;
        ctx.commit(w)?;
        let mut w = ctx.writer("recording_gaps", gaps_schema(), &[])?;
        w.write(&[], &concat(gaps_schema(), rows.iter().map(|r| &r.gaps).collect())?)?;
        ctx.commit(w)?;
        let note = format!(
            "{} files: {processed} processed, {reused} reused from the previous run, {duplicates} duplicates",
            plan.len()
        );
        tracing::info!("ingest: {note}");
        ctx.note(note);
        Ok(())
    }
}
