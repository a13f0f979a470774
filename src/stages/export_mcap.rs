//! `export_mcap`: simulated runs (`runs`, `surface`, optionally `downhole`) → one MCAP
//! recording per run plus the `exported_recordings` dataset that lists them.
//!
//! Files go to `<out>/<dir>/<trip>/<label>-<run_id>.mcap` (format: `recordings::export`).
//! The stage owns `<out>/<dir>`: it builds the new tree in a hidden sibling directory and
//! swaps it in only when every run was written, so a failed export leaves the previous
//! tree intact and a finished one never mixes old and new files. `ingest` reads them back
//! with `recordings = { dataset = "exported_recordings" }` and the mapping
//! `datasets/mappings/drilltwin_export.toml`. `drilltwin export-mcap` calls
//! [`export_runs`] directly. Column reference: docs/stages/ingest.md.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Component, Path, PathBuf};

use arrow_array::types::{Float64Type, UInt64Type};
use arrow_array::{Array, cast::AsArray};
use arrow_schema::{DataType, SchemaRef};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::dataset::hash::sha256_hex;
use crate::dataset::units::{field, plain_field, si_field};
use crate::dataset::{Dataset, read_file};
use crate::pipeline::{PipelineError, Stage, StageContext, StageError, StageInput, StageSpec};
use crate::recordings::export::DEFAULT_EPOCH_NS;
use crate::recordings::{ChannelSelection, ExportOptions, ExportSeries, SensorChannel, write_run};
use crate::stages::io::{Table, col_bool, col_f64, col_str, partition_value, strings, write_atomic};

/// `[stages.export_mcap]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExportMcapConfig {
    /// Directory under the output root that receives the files (owned by the stage). Default `mcap`.
    #[serde(default = "default_dir")]
    pub dir: String,
    /// Trip name: the sub-directory of `dir`, which ingest turns into the trip id. Default `simulated`.
    #[serde(default = "default_trip")]
    pub trip: String,
    /// Only these runs: each entry is a run id or a label (default: every run).
    #[serde(default)]
    pub runs: Vec<String>,
    /// At most this many runs per measured label, the first by run id (default: no limit).
    #[serde(default)]
    pub per_label: Option<usize>,
    /// Also export the downhole truth channels (`/downhole/...`). Default false.
    #[serde(default)]
    pub downhole: bool,
    /// Log time of t = 0, ns since the Unix epoch. Default 2024-01-01T00:00:00Z.
    #[serde(default = "default_epoch")]
    pub epoch_ns: u64,
    /// Only these channels, as mapping files name them (`motor_current`, `axial_acceleration`,
    /// `rotary_speed`, `hook_load`, `surface_torque`, `bit_speed`): the channels a rig records.
    /// `bit_speed` comes from the `downhole` dataset. Default: the five surface channels.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub channels: Option<Vec<String>>,
    /// Units to write channels in, channel → a named unit of the mapping files (e.g.
    /// `rotary_speed = "rpm"`); the channel metadata `unit` says which. Default SI.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub units: BTreeMap<String, String>,
    /// A rig file whose `[sensors] channels` and `[sensors.units]` say what to write (instead
    /// of `channels` and `units`): twin recordings as that rig's logger writes them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rig: Option<String>,
}

fn default_dir() -> String {
    "mcap".into()
}
fn default_trip() -> String {
    "simulated".into()
}
fn default_epoch() -> u64 {
    DEFAULT_EPOCH_NS
}

/// What to export and how (shared by the stage and `drilltwin export-mcap`).
#[derive(Debug, Clone, PartialEq)]
pub struct ExportRequest {
    /// Run ids or labels to keep (empty: all).
    pub runs: Vec<String>,
    /// At most this many runs per label.
    pub per_label: Option<usize>,
    /// Include `/downhole/...` channels.
    pub downhole: bool,
    /// The sensor channels to write and their units.
    pub selection: ChannelSelection,
    /// Trip sub-directory.
    pub trip: String,
    /// Writer options.
    pub options: ExportOptions,
}

/// One written file.
#[derive(Debug, Clone, PartialEq)]
pub struct ExportedFile {
    /// Path relative to the export root, `/`-separated: `<trip>/<label>-<run_id>.mcap`.
    pub rel_path: String,
    /// Run id.
    pub run_id: String,
    /// Measured label.
    pub label: String,
    /// Intended label (empty when the `runs` dataset is not available).
    pub intended_label: String,
    /// Scenario name (empty when the `runs` dataset is not available).
    pub scenario: String,
    /// Lowercase hex SHA-256 of the file (= ingest's recording id).
    pub sha256: String,
    /// Messages written.
    pub messages: u64,
    /// File size, bytes.
    pub bytes: u64,
    /// Samples per channel.
    pub samples: u64,
    /// Last minus first sample time, s.
    pub duration_s: f64,
}

/// Surface column → (topic, quantity, SI unit).
const SURFACE: [(&str, SensorChannel); 5] = [
    ("motor_current_a", SensorChannel::MotorCurrent),
    ("axial_accel_m_s2", SensorChannel::AxialAcceleration),
    ("rotary_speed_rad_s", SensorChannel::RotarySpeed),
    ("hook_load_n", SensorChannel::HookLoad),
    ("surface_torque_nm", SensorChannel::SurfaceTorque),
];

/// Downhole column → (quantity, SI unit); `contact` (Boolean) is exported as 0/1.
const DOWNHOLE: [(&str, &str, &str); 7] = [
    ("bit_speed_rad_s", "bit_speed", "rad/s"),
    ("wob_n", "wob", "N"),
    ("bit_torque_nm", "bit_torque", "N*m"),
    ("lateral_disp_m", "lateral_disp", "m"),
    ("lateral_x_m", "lateral_x", "m"),
    ("lateral_y_m", "lateral_y", "m"),
    ("contact", "contact", "1"),
];

/// Topic of a surface channel in exported files.
pub fn surface_topic(c: SensorChannel) -> String {
    format!("/surface/{}", c.name())
}

/// Identity of a run from the `runs` dataset.
#[derive(Debug, Clone, Default)]
struct RunInfo {
    string: String,
    scenario: String,
    intended_label: String,
    seed: Option<u64>,
    run_index: Option<u64>,
    sample_rate_hz: Option<f64>,
    string_length_m: Option<f64>,
}

/// One run's series: times and named columns.
#[derive(Debug, Default)]
struct Series {
    label: String,
    t: Vec<f64>,
    cols: BTreeMap<String, Vec<f64>>,
}

fn read_runs_info(runs: &Dataset) -> Result<BTreeMap<String, RunInfo>, StageError> {
    let mut out = BTreeMap::new();
    for f in &runs.files {
        let what = format!("runs {}", f.rel_path);
        for b in read_file(f)? {
            let id = col_str(&b, "run_id", &what)?;
            let string = col_str(&b, "string", &what)?;
            let scenario = col_str(&b, "scenario", &what)?;
            let intended = col_str(&b, "intended_label", &what)?;
            let rate = col_f64(&b, "sample_rate_hz", &what)?;
            let u = |name: &str| b.column_by_name(name).and_then(|c| c.as_primitive_opt::<UInt64Type>().cloned());
            let (seed, index) = (u("seed"), u("run_index"));
            // Written since 0.2.1; older roots have no length.
            let length = b.column_by_name("string_length_m").and_then(|c| c.as_primitive_opt::<Float64Type>().cloned());
            for i in 0..b.num_rows() {
                out.insert(
                    id.value(i).to_string(),
                    RunInfo {
                        string: string.value(i).to_string(),
                        scenario: scenario.value(i).to_string(),
                        intended_label: intended.value(i).to_string(),
                        seed: seed.as_ref().map(|c| c.value(i)),
                        run_index: index.as_ref().map(|c| c.value(i)),
                        sample_rate_hz: Some(rate.value(i)),
                        string_length_m: length.as_ref().map(|c| c.value(i)),
                    },
                );
            }
        }
    }
    Ok(out)
}

/// Reads the selected runs of a `label=`-partitioned series dataset (`surface` or `downhole`).
fn read_series(
    ds: &Dataset,
    name: &str,
    columns: &[&str],
    keep: &dyn Fn(&str, &str) -> bool,
) -> Result<BTreeMap<String, Series>, StageError> {
    let mut runs: BTreeMap<String, Series> = BTreeMap::new();
    for f in &ds.files {
        let what = format!("{name} {}", f.rel_path);
        let label = partition_value(f, "label")?;
        for b in read_file(f)? {
            let ids = col_str(&b, "run_id", &what)?;
            let t = col_f64(&b, "t_s", &what)?;
            let cols: Vec<Vec<Option<f64>>> = columns
                .iter()
                .map(|c| -> Result<Vec<Option<f64>>, StageError> {
                    if *c == "contact" {
                        Ok(col_bool(&b, c, &what)?.iter().map(|v| v.map(|x| if x { 1.0 } else { 0.0 })).collect())
                    } else {
                        Ok(col_f64(&b, c, &what)?.iter().collect())
                    }
                })
                .collect::<Result<_, _>>()?;
            for i in 0..b.num_rows() {
                let id = ids.value(i);
                if !keep(id, label) {
                    continue;
                }
                let s = runs.entry(id.to_string()).or_insert_with(|| Series {
                    label: label.to_string(),
                    t: Vec::new(),
                    cols: columns.iter().map(|c| (c.to_string(), Vec::new())).collect(),
                });
                if s.label != label {
                    return Err(StageError::data(
                        &what,
                        Some("label"),
                        None,
                        format!("run `{id}` appears under labels `{}` and `{label}`", s.label),
                    ));
                }
                if t.is_null(i) {
                    return Err(StageError::data(&what, Some("t_s"), Some(i), format!("null (run `{id}`)")));
                }
                s.t.push(t.value(i));
                for (c, v) in columns.iter().zip(&cols) {
                    let x =
                        v[i].ok_or_else(|| StageError::data(&what, Some(c), Some(i), format!("null (run `{id}`)")))?;
                    s.cols.get_mut(*c).expect("inserted").push(x);
                }
            }
        }
    }
    Ok(runs)
}

/// Writes the selected runs of `surface` (and `downhole`) under `dest/<trip>/`, one file
/// per run, each atomically; returns them sorted by path. `runs` supplies scenario and
/// intended label for the metadata record.
pub fn export_runs(
    surface: &Dataset,
    runs: Option<&Dataset>,
    downhole: Option<&Dataset>,
    req: &ExportRequest,
    dest: &Path,
) -> Result<Vec<ExportedFile>, StageError> {
    check_component("trip", &req.trip)?;
    let info = match runs {
        Some(r) => read_runs_info(r)?,
        None => BTreeMap::new(),
    };
    let wanted: BTreeSet<&str> = req.runs.iter().map(String::as_str).collect();
    let keep = |id: &str, label: &str| wanted.is_empty() || wanted.contains(id) || wanted.contains(label);
    let surface_cols: Vec<&str> = SURFACE.iter().map(|s| s.0).collect();
    let mut selected = read_series(surface, "surface", &surface_cols, &keep)?;
    if !wanted.is_empty() {
        let labels: BTreeSet<&str> = selected.values().map(|s| s.label.as_str()).collect();
        let unknown: Vec<&&str> =
            wanted.iter().filter(|w| !selected.contains_key(**w) && !labels.contains(**w)).collect();
        if !unknown.is_empty() {
            return Err(StageError::setting(
                "runs",
                StageError::data("surface", None, None, format!("{unknown:?} match no run id or label")),
            ));
        }
    }
    if let Some(n) = req.per_label {
        let mut per: BTreeMap<String, usize> = BTreeMap::new();
        selected.retain(|_, s| {
            let c = per.entry(s.label.clone()).or_default();
            *c += 1;
            *c <= n
        });
    }
    if selected.is_empty() {
        return Err(StageError::data(
            "surface",
            None,
            None,
            "no runs to export (the dataset is empty or the filter removed every run)",
        ));
    }
    let bit_speed = req.selection.channels.contains(&SensorChannel::BitSpeed);
    let dh = match (req.downhole || bit_speed, downhole) {
        (false, _) => BTreeMap::new(),
        (true, None) => {
            return Err(StageError::Invalid {
                key: if req.downhole { "downhole" } else { "channels" }.into(),
                reason: "the downhole truth is asked for (the downhole channels or the bit speed), but there is no \
                         downhole dataset"
                    .into(),
            });
        }
        (true, Some(d)) => {
            let cols: Vec<&str> = DOWNHOLE.iter().map(|d| d.0).collect();
            read_series(d, "downhole", &cols, &|id, _| selected.contains_key(id))?
        }
    };
    let dir = dest.join(&req.trip);
    let jobs: Vec<(&String, &Series)> = selected.iter().collect();
    let mut files = jobs
        .par_iter()
        .map(|(id, s)| export_one(id, s, dh.get(*id), info.get(*id), req, &dir))
        .collect::<Result<Vec<_>, StageError>>()?;
    files.sort_by(|a, b| a.rel_path.cmp(&b.rel_path));
    Ok(files)
}

/// (topic, quantity, unit, times, values) of one exported channel.
type TopicData<'a> = (String, &'a str, &'a str, &'a [f64], std::borrow::Cow<'a, [f64]>);

/// A channel's unit and values as the export writes them: SI, unless the selection names another.
fn in_unit<'a>(
    selection: &'a ChannelSelection,
    c: SensorChannel,
    values: &'a [f64],
) -> (&'a str, std::borrow::Cow<'a, [f64]>) {
    use std::borrow::Cow;
    match selection.units.get(&c) {
        Some((name, conv)) => (name.as_str(), Cow::Owned(values.iter().map(|&v| conv.invert(v)).collect())),
        None => (c.si_unit(), Cow::Borrowed(values)),
    }
}

fn export_one(
    run_id: &str,
    s: &Series,
    downhole: Option<&Series>,
    info: Option<&RunInfo>,
    req: &ExportRequest,
    dir: &Path,
) -> Result<ExportedFile, StageError> {
    use std::borrow::Cow;
    let in_unit = |c, values| in_unit(&req.selection, c, values);
    let downhole_rows = || {
        downhole.ok_or_else(|| StageError::data("downhole", None, None, format!("run `{run_id}` has no downhole rows")))
    };
    let mut topics: Vec<TopicData> = Vec::new();
    for &c in &req.selection.channels {
        let (topic, t, values) = match SURFACE.iter().find(|x| x.1 == c) {
            Some((col, _)) => (surface_topic(c), s.t.as_slice(), s.cols[*col].as_slice()),
            // The bit speed (the only channel not in `surface`), unless written with the other
            // downhole channels below.
            None if req.downhole => continue,
            None => {
                let d = downhole_rows()?;
                ("/downhole/bit_speed".to_string(), d.t.as_slice(), d.cols["bit_speed_rad_s"].as_slice())
            }
        };
        let (unit, values) = in_unit(c, values);
        topics.push((topic, c.name(), unit, t, values));
    }
    if req.downhole {
        let d = downhole_rows()?;
        for (col, q, unit) in DOWNHOLE {
            let (unit, values) = match q {
                "bit_speed" => in_unit(SensorChannel::BitSpeed, &d.cols[col]),
                _ => (unit, Cow::Borrowed(d.cols[col].as_slice())),
            };
            topics.push((format!("/downhole/{q}"), q, unit, d.t.as_slice(), values));
        }
    }
    let series: Vec<ExportSeries> = topics
        .iter()
        .map(|(topic, quantity, unit, t_s, values)| ExportSeries {
            topic,
            quantity,
            unit,
            t_s,
            values: values.as_ref(),
        })
        .collect();
    let info = info.cloned().unwrap_or_default();
    let mut meta = BTreeMap::from([
        ("run_id".to_string(), run_id.to_string()),
        ("label".to_string(), s.label.clone()),
        ("intended_label".to_string(), info.intended_label.clone()),
        ("scenario".to_string(), info.scenario.clone()),
        ("string".to_string(), info.string.clone()),
        ("trip".to_string(), req.trip.clone()),
        ("epoch_ns".to_string(), req.options.epoch_ns.to_string()),
    ]);
    for (k, v) in [("seed", info.seed), ("run_index", info.run_index)] {
        if let Some(v) = v {
            meta.insert(k.to_string(), v.to_string());
        }
    }
    // The measured depth of a run is its string's length (vertical well, bit on bottom); the
    // mapping's [depth] reads it back (datasets/mappings/drilltwin_export.toml).
    if let Some(l) = info.string_length_m {
        meta.insert("measured_depth_m".to_string(), l.to_string());
    }
    if let Some(r) = info.sample_rate_hz {
        meta.insert("sample_rate_hz".to_string(), format!("{r}"));
    }
    let bytes = write_run(&series, &meta, &req.options).map_err(|e| StageError::item(format!("run `{run_id}`"), e))?;
    let name = format!("{}-{run_id}.mcap", s.label);
    write_atomic(&dir.join(&name), &bytes)?;
    Ok(ExportedFile {
        rel_path: format!("{}/{name}", req.trip),
        run_id: run_id.to_string(),
        label: s.label.clone(),
        intended_label: info.intended_label,
        scenario: info.scenario,
        sha256: sha256_hex(&bytes),
        messages: series.iter().map(|x| x.values.len() as u64).sum(),
        bytes: bytes.len() as u64,
        samples: s.t.len() as u64,
        duration_s: s.t.last().copied().unwrap_or(0.0) - s.t.first().copied().unwrap_or(0.0),
    })
}

/// A single plain path component: no separators, no `.`/`..`, not hidden.
fn check_component(key: &str, v: &str) -> Result<(), StageError> {
    let mut c = Path::new(v).components();
    match (c.next(), c.next()) {
        (Some(Component::Normal(_)), None) if !v.starts_with('.') && !v.contains(['/', '\\']) => Ok(()),
        _ => Err(StageError::Invalid {
            key: key.to_string(),
            reason: format!("must be one plain directory name (no `/`, `..` or leading `.`), got `{v}`"),
        }),
    }
}

/// One row of `exported_recordings`: a written file and where the stage put it.
struct ExportedRow<'a> {
    /// The stage's directory under the output root.
    dir: &'a str,
    /// The trip (sub-directory) the file was written to.
    trip: &'a str,
    file: &'a ExportedFile,
}

/// The `exported_recordings` columns, one row per file.
fn exported_table<'a>() -> Table<[ExportedRow<'a>]> {
    Table::<[ExportedRow<'a>]>::new()
        .column(plain_field("path", DataType::Utf8, "MCAP file, relative to the output root"), |rows| {
            strings(rows.iter().map(|r| format!("{}/{}", r.dir, r.file.rel_path)))
        })
        .add_str(plain_field("run_id", DataType::Utf8, "simulation run"), |r| &r.file.run_id)
        .add_str(plain_field("label", DataType::Utf8, "measured label of the run"), |r| &r.file.label)
        .add_str(plain_field("intended_label", DataType::Utf8, "label the scenario was designed to produce"), |r| {
            &r.file.intended_label
        })
        .add_str(plain_field("scenario", DataType::Utf8, "scenario name"), |r| &r.file.scenario)
        .add_str(plain_field("trip_id", DataType::Utf8, "trip (sub-directory) the file was written to"), |r| r.trip)
        .add_str(plain_field("sha256", DataType::Utf8, "SHA-256 hex of the file = ingest's recording_id"), |r| {
            &r.file.sha256
        })
        .add_i64(plain_field("messages", DataType::Int64, "messages in the file"), |r| r.file.messages as i64)
        .add_i64(field("bytes", DataType::Int64, false, Some("B"), "file size"), |r| r.file.bytes as i64)
        .add_i64(plain_field("samples", DataType::Int64, "samples per channel"), |r| r.file.samples as i64)
        .add_f64(si_field("duration_s", DataType::Float64, "last sample time - first sample time"), |r| {
            r.file.duration_s
        })
}

/// Schema of `exported_recordings`.
pub fn exported_schema() -> SchemaRef {
    exported_table().schema()
}

/// The stage.
pub struct ExportMcapStage {
    config: ExportMcapConfig,
    /// The channels and units written (from `channels`/`units`, or the rig file's sensors).
    selection: ChannelSelection,
    /// The rig file (and its string file), when the selection comes from one.
    files: Vec<PathBuf>,
}

impl ExportMcapStage {
    /// Whether the bit speed is among the exported channels (it comes from `downhole`).
    fn bit_speed(&self) -> bool {
        self.selection.channels.contains(&SensorChannel::BitSpeed)
    }

    /// Factory for the registry.
    pub fn factory(spec: &StageSpec) -> Result<Box<dyn Stage>, PipelineError> {
        let config: ExportMcapConfig = spec.config()?;
        check_component("dir", &config.dir).map_err(|e| spec.problem(&["dir"], e.to_string()))?;
        check_component("trip", &config.trip).map_err(|e| spec.problem(&["trip"], e.to_string()))?;
        if config.per_label == Some(0) {
            return Err(spec.problem(&["per_label"], "must be at least 1 (omit it to export every run)"));
        }
        let (selection, files) = match &config.rig {
            None => {
                let selection = ChannelSelection::parse(config.channels.as_deref(), &config.units)
                    .map_err(|(key, e)| spec.problem(&[&key], e))?;
                (selection, Vec::new())
            }
            Some(path) => {
                if config.channels.is_some() || !config.units.is_empty() {
                    return Err(spec.problem(
                        &["rig"],
                        "the rig file's [sensors] names the channels and units; remove `channels` and `units` here",
                    ));
                }
                let file = spec.input_file(&["rig"], Path::new(path))?;
                let (doc, files) =
                    crate::stages::io::read_rig_document(&file).map_err(|e| spec.problem(&["rig"], e))?;
                let rig = crate::calibrate::parse_rig(doc)
                    .map_err(|e| spec.problem(&["rig"], format!("`{}`: {e}", file.display())))?;
                let selection = rig
                    .recorded_channels()
                    .map_err(|e| spec.problem(&["rig"], format!("`{}`: {e}", file.display())))?;
                (selection, files)
            }
        };
        Ok(Box::new(ExportMcapStage { config, selection, files }))
    }
}

impl Stage for ExportMcapStage {
    fn name(&self) -> &str {
        "export_mcap"
    }
    fn inputs(&self) -> Vec<StageInput> {
        let mut v = vec![StageInput::Dataset("runs".into()), StageInput::Dataset("surface".into())];
        if self.config.downhole || self.bit_speed() {
            v.push(StageInput::Dataset("downhole".into()));
        }
        v.extend(self.files.iter().map(|f| StageInput::File(f.clone())));
        v
    }
    fn outputs(&self) -> Vec<String> {
        vec!["exported_recordings".into()]
    }
    fn config(&self) -> serde_json::Value {
        serde_json::to_value(&self.config).unwrap_or_default()
    }
    fn run(&self, ctx: &mut StageContext) -> Result<(), StageError> {
        let out = ctx.out().to_path_buf();
        let target = out.join(&self.config.dir);
        if target.join(crate::dataset::MANIFEST_FILE).exists() {
            return Err(StageError::setting(
                "stages.export_mcap.dir",
                StageError::file(&target, None, "is a dataset of the output root; choose another directory"),
            ));
        }
        let surface = ctx.open("surface")?;
        let runs = ctx.open("runs")?;
        let downhole = if self.config.downhole || self.bit_speed() { Some(ctx.open("downhole")?) } else { None };
        let req = ExportRequest {
            runs: self.config.runs.clone(),
            per_label: self.config.per_label,
            downhole: self.config.downhole,
            selection: self.selection.clone(),
            trip: self.config.trip.clone(),
            options: ExportOptions { epoch_ns: self.config.epoch_ns, ..ExportOptions::default() },
        };
        let staging = out.join(format!(".{}.staging-{}", self.config.dir, std::process::id()));
        let _ = std::fs::remove_dir_all(&staging);
        let files = match export_runs(&surface, Some(&runs), downhole.as_ref(), &req, &staging) {
            Ok(f) => f,
            Err(e) => {
                let _ = std::fs::remove_dir_all(&staging);
                return Err(e);
            }
        };
        swap_dir(&staging, &target)?;
        let rows: Vec<ExportedRow> =
            files.iter().map(|file| ExportedRow { dir: &self.config.dir, trip: &self.config.trip, file }).collect();
        let batch = exported_table().batch(&rows)?;
        let mut w = ctx.writer("exported_recordings", exported_schema(), &[])?;
        w.write(&[], &batch)?;
        ctx.commit(w)?;
        Ok(())
    }
}

/// Replaces `target` by `staging`: the old tree is renamed aside first and removed
/// after the new one is in place, so `target` is never half-written.
fn swap_dir(staging: &Path, target: &Path) -> Result<(), StageError> {
    if !staging.exists() {
        std::fs::create_dir_all(staging).map_err(|e| StageError::io("creating", staging, e))?;
    }
    let old: Option<PathBuf> = target.exists().then(|| {
        let name = target.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        target.with_file_name(format!(".{name}.old-{}", std::process::id()))
    });
    if let Some(old) = &old {
        let _ = std::fs::remove_dir_all(old);
        std::fs::rename(target, old)
            .map_err(|e| StageError::io(format!("moving {} aside to", target.display()), old, e))?;
    }
    std::fs::rename(staging, target)
        .map_err(|e| StageError::io(format!("moving {} to", staging.display()), target, e))?;
    if let Some(old) = old {
        std::fs::remove_dir_all(&old).map_err(|e| StageError::io("removing", &old, e))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_trip_or_dir_that_is_not_one_plain_name_is_an_invalid_option() {
        assert!(check_component("trip", "trip1").is_ok());
        let e = check_component("trip", "../up").unwrap_err();
        assert!(matches!(&e, StageError::Invalid { key, .. } if key == "trip"), "{e:?}");
        assert_eq!(e.to_string(), "`trip` must be one plain directory name (no `/`, `..` or leading `.`), got `../up`");
        assert!(check_component("dir", ".hidden").is_err());
    }

    #[test]
    fn a_run_that_cannot_be_written_names_the_run() {
        let e = StageError::item("run `ab12`", crate::recordings::ExportError::BadRun("no series to export".into()));
        assert!(
            matches!(&e, StageError::Item { source, .. } if matches!(**source, StageError::Domain(crate::Error::Export(_))))
        );
        assert_eq!(e.to_string(), "run `ab12`: no series to export");
    }
}
