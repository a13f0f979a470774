//! `life`: `recordings`, `recording_windows` + `damage_rates`, `run_damage` (+ `stress_history`)
//! and a string inventory → `recording_life`, `trip_life`, `component_life`.
//!
//! Joins every classified window with the damage-rate database (Miner damage per hour per label
//! and location, with the per-run spread from `run_damage`) and sums the damage per recording,
//! per trip and, for each component of the inventory (`datasets/inventory/*.toml`), over the
//! whole batch, with P10/P50/P90 by Monte Carlo over the posteriors, the run spread and the S–N
//! scatter. All arithmetic is `crate::life`; this stage only reads, groups and writes. With
//! `sequence_aware = true` it also counts the labels' stress histories concatenated in the
//! classified order (`life::sequence_damage`). The database may come from another output root
//! (`models_from`). Method and assumptions: docs/life.md; columns: docs/stages/classify.md.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::{Array, cast::AsArray, types::Float64Type};
use arrow_schema::{DataType, SchemaRef};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::fatigue::LocationSet;
use super::features::run_noise_seed;
use super::io::ml::label_key;
use super::io::{
    Table, col_bool, col_f64, col_i64, col_list, col_str, list_f64, list_f64_type, list_utf8, partition_value,
    utf8_item,
};
use crate::dataset::units::{field, plain_field, si_field};
use crate::dataset::{Dataset, read_file};
use crate::life::{
    DamageDb, DamageRateTable, GroupDamage, Histories, LifeError, LifeParams, NodeRun, OperatingPoint,
    OperatingPointRates, OutsidePolicy, RateStats, RecordedWindow, SequenceInputs, UnknownPolicy, component_prognosis,
    history_rate_hz, interpolate_clamped, representative_runs, unclassified_s,
};
use crate::pipeline::{PipelineError, Stage, StageContext, StageError, StageInput, StageSpec};

/// What damage rate a window classified `unknown` gets (`unknown = "conservative"`,
/// `"posterior"` or `{ as_label = "normal" }`).
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum UnknownConfig {
    /// The largest rate of any label at the location.
    #[default]
    Conservative,
    /// The window's posterior, as if it had been classified.
    Posterior,
    /// The rate of this label.
    AsLabel(String),
}

/// `[stages.life]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LifeConfig {
    /// String inventory (`datasets/inventory/*.toml`).
    pub inventory: PathBuf,
    /// Output root holding `damage_rates`, `run_damage` (and `stress_history`) of a training
    /// run (default: this pipeline's output root).
    #[serde(default)]
    pub models_from: Option<PathBuf>,
    /// Monte Carlo samples for the percentiles (default 2000).
    #[serde(default = "default_samples")]
    pub samples: usize,
    /// Seed of the Monte Carlo (default: the pipeline seed).
    #[serde(default)]
    pub seed: Option<u64>,
    /// Weight each window's rate by its posterior (default true) or use the predicted label only.
    #[serde(default = "default_true")]
    pub use_posterior: bool,
    /// Rate of `unknown` windows (default conservative).
    #[serde(default)]
    pub unknown: UnknownConfig,
    /// Standard deviation of log10 life at a given stress (default 0.2, DNV-RP-C203).
    #[serde(default = "default_scatter")]
    pub sn_scatter_log10_sd: f64,
    /// Also count the labels' stress histories concatenated in classified order (default false).
    #[serde(default)]
    pub sequence_aware: bool,
    /// Location file with the S–N curves for `sequence_aware` (default: the inventory's `locations`).
    #[serde(default)]
    pub locations: Option<PathBuf>,
    /// Rates keyed by operating point (the `rate_database` stage) instead of by label alone.
    #[serde(default)]
    pub operating_point: Option<OperatingPointConfig>,
}

/// What a window outside the operating-point database's range gets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OutsideConfig {
    /// No rate: the window is unrated, its time counted as unclassified.
    #[default]
    Refuse,
    /// The rate at the nearest point of the range; the window is counted in `windows_clamped`.
    Nearest,
}

/// `[stages.life.operating_point]`: look each window's rates up at its own operating point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OperatingPointConfig {
    /// Dataset written by `rate_database` (default `operating_point_rates`), under `models_from`.
    #[serde(default = "default_op_rates")]
    pub rates: String,
    /// Windows outside the database's range: `refuse` (default) or `nearest`.
    #[serde(default)]
    pub outside: OutsideConfig,
    /// Measured depth of the recordings (m), when the database is keyed by depth.
    #[serde(default)]
    pub depth_m: Option<f64>,
}

fn default_op_rates() -> String {
    "operating_point_rates".into()
}

fn default_samples() -> usize {
    2000
}
fn default_true() -> bool {
    true
}
fn default_scatter() -> f64 {
    0.2
}

pub use crate::life::{Component, Inventory, InventoryMeta};

/// Reads and checks an inventory file; errors name the file and the key.
pub fn read_inventory(path: &Path) -> Result<Inventory, StageError> {
    let text = std::fs::read_to_string(path).map_err(|e| StageError::io("cannot read inventory", path, e))?;
    Inventory::parse(&text).map_err(|e| match e {
        LifeError::InvalidInventory { key, reason } => StageError::file(path, Some(&key), reason),
        other => StageError::file(path, None, other.to_string()),
    })
}

/// The life stage.
pub struct LifeStage {
    config: LifeConfig,
    inventory: Inventory,
    /// `config.inventory` as read: a relative path missing from the working directory falls
    /// back to the source checkout (as ingest's mapping), so the shipped post-trip pipeline
    /// runs from any directory.
    inventory_path: PathBuf,
    params: LifeParams,
    locations: Option<PathBuf>,
}

impl LifeStage {
    /// Builds the stage from its pipeline table (reads and checks the inventory).
    pub fn factory(spec: &StageSpec) -> Result<Box<dyn Stage>, PipelineError> {
        let mut config: LifeConfig = spec.config()?;
        let inventory_path = spec.input_file(&["inventory"], &config.inventory)?;
        let inventory =
            read_inventory(&inventory_path).map_err(|e| spec.problem(&["inventory"], format!("inventory {e}")))?;
        if config.samples == 0 {
            return Err(spec.problem(&["samples"], "at least one Monte Carlo sample is needed"));
        }
        if !(config.sn_scatter_log10_sd.is_finite() && config.sn_scatter_log10_sd >= 0.0) {
            return Err(spec.problem(&["sn_scatter_log10_sd"], "must be finite and >= 0"));
        }
        if let UnknownConfig::AsLabel(l) = &config.unknown
            && l.is_empty()
        {
            return Err(spec.problem(&["unknown"], "as_label needs a label name"));
        }
        let locations = match (&config.locations, &inventory.inventory.locations) {
            (Some(p), _) => Some(spec.input_file(&["locations"], p)?),
            (None, Some(p)) => Some(
                spec.input_file(&["inventory"], p)
                    .map_err(|e| spec.problem(&["inventory"], format!("its [inventory] locations: {e}")))?,
            ),
            (None, None) => None,
        };
        if config.sequence_aware {
            match &locations {
                None => {
                    return Err(spec.problem(
                        &["sequence_aware"],
                        "needs a location file for the S–N curves: set `locations` or the inventory's \
                         [inventory] locations",
                    ));
                }
                Some(p) if !p.is_file() => {
                    return Err(spec.problem(&["locations"], format!("location file {} not found", p.display())));
                }
                Some(_) => {}
            }
        }
        if config.operating_point.is_some() && config.sequence_aware {
            return Err(spec.problem(
                &["sequence_aware"],
                "the sequence-aware count uses the label-keyed stress histories; it cannot be combined with \
                 operating_point",
            ));
        }
        if let Some(d) = config.operating_point.as_ref().and_then(|o| o.depth_m)
            && !(d.is_finite() && d > 0.0)
        {
            return Err(spec.problem(&["operating_point", "depth_m"], format!("got {d}: a depth in m, > 0")));
        }
        let seed = config.seed.unwrap_or(spec.meta.seed);
        config.seed = Some(seed);
        let params = LifeParams {
            use_posterior: config.use_posterior,
            unknown: match &config.unknown {
                UnknownConfig::Conservative => UnknownPolicy::Conservative,
                UnknownConfig::Posterior => UnknownPolicy::Posterior,
                UnknownConfig::AsLabel(l) => UnknownPolicy::AsLabel(l.clone()),
            },
            samples: config.samples,
            sn_scatter_log10_sd: config.sn_scatter_log10_sd,
            seed,
        };
        let locations = if config.sequence_aware { locations } else { None };
        Ok(Box::new(LifeStage { config, inventory, inventory_path, params, locations }))
    }

    fn db_input(&self, dataset: &str) -> StageInput {
        StageInput::dataset_in(self.config.models_from.as_deref(), dataset)
    }
}

/// One `recording_life` row: a recording at a location.
struct RecordingLifeRow<'a> {
    recording: &'a RecordingInfo,
    location: &'a str,
    damage: &'a GroupDamage,
}

/// One `trip_life` row: a trip at a location.
struct TripLifeRow<'a> {
    trip_id: &'a str,
    location: &'a str,
    recordings: &'a [&'a RecordingInfo],
    damage: &'a GroupDamage,
}

impl TripLifeRow<'_> {
    /// The trip's recorded time; unknown when any recording's duration is.
    fn duration_s(&self) -> Option<f64> {
        self.recordings.iter().map(|r| r.duration_s).sum()
    }
}

/// One `component_life` row: an inventory component and the batch damage at its location.
struct ComponentLifeRow<'a> {
    component: &'a Component,
    inventory: &'a str,
    prognosis: crate::life::ComponentPrognosis,
    damage: &'a GroupDamage,
    dominant_label: Option<String>,
    sequence_life_h: Option<f64>,
    /// Recorded time of the whole batch, s.
    recorded_s: f64,
    /// Windows of the batch without a rate at their operating point.
    unrated: usize,
    /// Windows of the batch rated at the nearest point of the database's range.
    clamped: usize,
}

/// Something whose damage columns are a [`GroupDamage`].
trait HasDamage {
    fn damage(&self) -> &GroupDamage;
}
impl HasDamage for RecordingLifeRow<'_> {
    fn damage(&self) -> &GroupDamage {
        self.damage
    }
}
impl HasDamage for TripLifeRow<'_> {
    fn damage(&self) -> &GroupDamage {
        self.damage
    }
}
impl HasDamage for ComponentLifeRow<'_> {
    fn damage(&self) -> &GroupDamage {
        self.damage
    }
}

/// The four damage columns (`<prefix>damage`, `_p10`, `_p50`, `_p90`): null where no window was
/// classified (the damage is unknown, not zero).
fn add_damage_columns<R: HasDamage>(t: Table<[R]>, prefix: &str) -> Table<[R]> {
    let f =
        |name: &str, description: &str| field(&format!("{prefix}{name}"), DataType::Float64, true, None, description);
    t.add_opt_f64(f("damage", "expected Miner damage (failure at 1); null without a classified window"), |r| {
        known(r.damage(), |g| g.damage)
    })
    .add_opt_f64(
        f("damage_p10", "10th percentile of the damage (Monte Carlo); null without a classified window"),
        |r| known(r.damage(), |g| g.pct.p10),
    )
    .add_opt_f64(f("damage_p50", "median damage (Monte Carlo); null without a classified window"), |r| {
        known(r.damage(), |g| g.pct.p50)
    })
    .add_opt_f64(
        f("damage_p90", "90th percentile of the damage (Monte Carlo); null without a classified window"),
        |r| known(r.damage(), |g| g.pct.p90),
    )
}

/// The columns after the damage of `recording_life` and `trip_life`: rate, sequence-aware
/// damage, and the damage by label.
fn add_tail_columns<R: HasDamage>(t: Table<[R]>) -> Table<[R]> {
    t.add_opt_f64(
        field(
            "damage_per_h",
            DataType::Float64,
            true,
            Some("1/h"),
            "damage / classified hours; null without a classified window",
        ),
        |r| known(r.damage(), GroupDamage::rate_per_h),
    )
    .add_opt_f64(
        field(
            "sequence_damage",
            DataType::Float64,
            true,
            None,
            "damage of the labels' stress histories concatenated in classified order (null unless sequence_aware)",
        ),
        |r| r.damage().sequence.filter(|_| r.damage().is_classified()),
    )
    .column(plain_field("labels", DataType::List(utf8_item()), "labels of damage_by_label, then `unknown`"), |rows| {
        list_utf8(&rows.iter().map(|r| r.damage().by_label.iter().map(|x| x.0.clone()).collect()).collect::<Vec<_>>())
    })
    .column(
        field(
            "damage_by_label",
            list_f64_type(),
            true,
            None,
            "expected damage attributed to each label of `labels`; null without a classified window",
        ),
        |rows| {
            let by: Vec<Vec<f64>> = rows.iter().map(|r| r.damage().by_label.iter().map(|x| x.1).collect()).collect();
            let list = list_f64(by.iter().map(Vec::as_slice));
            let nulls =
                arrow_buffer::NullBuffer::from(rows.iter().map(|r| r.damage().is_classified()).collect::<Vec<bool>>());
            let (item, offsets, values, _) = list.as_list::<i32>().clone().into_parts();
            Arc::new(arrow_array::ListArray::new(item, offsets, values, Some(nulls)))
        },
    )
}

/// `unclassified_s`: the part of the recorded time no classified window covers.
fn unclassified_field() -> arrow_schema::Field {
    field(
        "unclassified_s",
        DataType::Float64,
        true,
        Some("s"),
        "duration_s - classified_s: recorded time whose damage is not counted (null when the duration is unknown)",
    )
}

/// The `recording_life` columns (one row per recording and location).
fn recording_life_table<'a>() -> Table<[RecordingLifeRow<'a>]> {
    let t = Table::<[RecordingLifeRow<'a>]>::new()
        .add_str(plain_field("recording_id", DataType::Utf8, "SHA-256 hex of the recording file"), |r| &r.recording.id)
        .add_str(plain_field("trip_id", DataType::Utf8, "trip of the recording"), |r| &r.recording.trip_id)
        .add_str(plain_field("location", DataType::Utf8, "monitored location"), |r| r.location)
        .add_opt_f64(
            field("duration_s", DataType::Float64, true, Some("s"), "recording duration (recordings.duration_s)"),
            |r| r.recording.duration_s,
        )
        .add_f64(
            si_field("classified_s", DataType::Float64, "time covered by classified windows (sum of weight_s)"),
            |r| r.damage.classified_s,
        )
        .add_opt_f64(unclassified_field(), |r| unclassified_s(r.recording.duration_s, r.damage.classified_s))
        .add_i64(plain_field("windows", DataType::Int64, "classified windows"), |r| r.damage.windows as i64)
        .add_i64(plain_field("windows_unknown", DataType::Int64, "windows classified unknown"), |r| {
            r.damage.unknown as i64
        })
        .add_i64(unrated_field(), |r| r.recording.unrated as i64)
        .add_i64(clamped_field(), |r| r.recording.clamped as i64);
    add_tail_columns(add_damage_columns(t, ""))
}

/// `windows_unrated`: windows left out because the operating-point database has no rate there.
fn unrated_field() -> arrow_schema::Field {
    plain_field(
        "windows_unrated",
        DataType::Int64,
        "windows without a damage rate at their operating point (operating_point; left out, their time unclassified)",
    )
}

/// `windows_clamped`: windows rated at the nearest point of the database's range.
fn clamped_field() -> arrow_schema::Field {
    plain_field(
        "windows_clamped",
        DataType::Int64,
        "windows outside the operating-point database rated at the nearest point of its range (outside = nearest)",
    )
}

/// Schema of `recording_life`.
pub fn recording_life_schema() -> SchemaRef {
    recording_life_table().schema()
}

/// The `trip_life` columns (one row per trip and location).
fn trip_life_table<'a>() -> Table<[TripLifeRow<'a>]> {
    let t = Table::<[TripLifeRow<'a>]>::new()
        .add_str(plain_field("trip_id", DataType::Utf8, "trip"), |r| r.trip_id)
        .add_str(plain_field("location", DataType::Utf8, "monitored location"), |r| r.location)
        .add_i64(plain_field("recordings", DataType::Int64, "recordings of the trip"), |r| r.recordings.len() as i64)
        .add_f64(si_field("duration_s", DataType::Float64, "sum of the recordings' durations"), |r| {
            r.recordings.iter().filter_map(|x| x.duration_s).sum()
        })
        .add_f64(si_field("classified_s", DataType::Float64, "time covered by classified windows"), |r| {
            r.damage.classified_s
        })
        .add_opt_f64(unclassified_field(), |r| unclassified_s(r.duration_s(), r.damage.classified_s))
        .add_i64(plain_field("windows", DataType::Int64, "classified windows"), |r| r.damage.windows as i64)
        .add_i64(plain_field("windows_unknown", DataType::Int64, "windows classified unknown"), |r| {
            r.damage.unknown as i64
        })
        .add_i64(unrated_field(), |r| r.recordings.iter().map(|x| x.unrated as i64).sum())
        .add_i64(clamped_field(), |r| r.recordings.iter().map(|x| x.clamped as i64).sum());
    add_tail_columns(add_damage_columns(t, ""))
}

/// Schema of `trip_life`.
pub fn trip_life_schema() -> SchemaRef {
    trip_life_table().schema()
}

/// The `component_life` columns (one row per inventory component).
fn component_life_table<'a>() -> Table<[ComponentLifeRow<'a>]> {
    let t = Table::<[ComponentLifeRow<'a>]>::new()
        .add_str(plain_field("component_id", DataType::Utf8, "component id from the inventory"), |r| &r.component.id)
        .add_str(plain_field("type", DataType::Utf8, "component type"), |r| &r.component.kind)
        .add_str(plain_field("location", DataType::Utf8, "monitored location whose damage it takes"), |r| {
            &r.component.location
        })
        .add_opt_str(field("position", DataType::Utf8, true, None, "position in the string (inventory)"), |r| {
            r.component.position.as_deref()
        })
        .add_opt_str(field("serial", DataType::Utf8, true, None, "serial number (inventory)"), |r| {
            r.component.serial.as_deref()
        })
        .add_str(
            plain_field("inventory", DataType::Utf8, "inventory name (`[inventory] name` of the inventory file)"),
            |r| r.inventory,
        )
        .add_f64(plain_field("prior_damage", DataType::Float64, "damage before this batch (inventory)"), |r| {
            r.component.prior_damage
        })
        .add_f64(si_field("classified_s", DataType::Float64, "classified time of the batch"), |r| r.damage.classified_s)
        .add_f64(
            si_field(
                "unclassified_s",
                DataType::Float64,
                "recorded time of the batch that no classified window covers",
            ),
            |r| unclassified_s(Some(r.recorded_s), r.damage.classified_s).unwrap_or(0.0),
        )
        .add_i64(unrated_field(), |r| r.unrated as i64)
        .add_i64(clamped_field(), |r| r.clamped as i64)
        .add_f64(
            plain_field(
                "unclassified_share",
                DataType::Float64,
                "unclassified_s / recorded time (1 when nothing was classified): the time whose damage is not counted",
            ),
            |r| match (r.damage.is_classified(), r.recorded_s > 0.0) {
                (false, _) => 1.0,
                (true, true) => unclassified_s(Some(r.recorded_s), r.damage.classified_s).unwrap_or(0.0) / r.recorded_s,
                (true, false) => 0.0,
            },
        );
    let none = "; null when nothing was classified";
    let nullable =
        |name: &str, unit: Option<&str>, description: String| field(name, DataType::Float64, true, unit, &description);
    // Nothing classified at a location: no damage, no remaining life is claimed.
    let claimed = |r: &ComponentLifeRow, f: fn(&crate::life::ComponentPrognosis) -> f64| {
        r.damage.is_classified().then(|| f(&r.prognosis))
    };
    add_damage_columns(t, "batch_")
        .add_opt_f64(nullable("cumulative_damage", None, format!("prior_damage + batch_damage{none}")), move |r| {
            claimed(r, |p| p.cumulative_damage)
        })
        .add_opt_f64(
            nullable("damage_rate_per_h", Some("1/h"), format!("recent damage rate: batch_damage / classified hours{none}")),
            move |r| claimed(r, |p| p.rate_per_h),
        )
        .add_opt_f64(
            nullable("remaining_life_h", Some("h"), format!("(1 - cumulative_damage) / damage_rate_per_h; inf at rate 0{none}")),
            move |r| claimed(r, |p| p.remaining_life_h),
        )
        .add_opt_f64(
            nullable("remaining_life_p10_h", Some("h"), format!("remaining life at the batch damage P90 (pessimistic){none}")),
            move |r| claimed(r, |p| p.remaining_life_p10_h),
        )
        .add_opt_f64(nullable("remaining_life_p50_h", Some("h"), format!("remaining life at the batch damage P50{none}")), move |r| {
            claimed(r, |p| p.remaining_life_p50_h)
        })
        .add_opt_f64(
            nullable("remaining_life_p90_h", Some("h"), format!("remaining life at the batch damage P10 (optimistic){none}")),
            move |r| claimed(r, |p| p.remaining_life_p90_h),
        )
        .add_opt_str(
            field(
                "dominant_label",
                DataType::Utf8,
                true,
                None,
                "label with the largest share of batch_damage (`none` when the classified damage is 0); null when nothing \
                 was classified",
            ),
            |r| r.dominant_label.as_deref(),
        )
        .add_opt_f64(
            field("sequence_batch_damage", DataType::Float64, true, None, "sequence-aware batch damage (sequence_aware)"),
            |r| r.damage.sequence.filter(|_| r.damage.is_classified()),
        )
        .add_opt_f64(
            field(
                "sequence_remaining_life_h",
                DataType::Float64,
                true,
                Some("h"),
                "remaining life from the sequence-aware damage (sequence_aware)",
            ),
            |r| r.sequence_life_h.filter(|_| r.damage.is_classified()),
        )
}

/// Schema of `component_life`.
pub fn component_life_schema() -> SchemaRef {
    component_life_table().schema()
}

/// One recording of `recordings`.
struct RecordingInfo {
    id: String,
    trip_id: String,
    start_ns: Option<i64>,
    duration_s: Option<f64>,
    /// Windows without a rate at their operating point (left out of the damage).
    unrated: usize,
    /// Windows moved into the database's range (`outside = "nearest"`).
    clamped: usize,
    /// Measured depth from the file's metadata (m), `recordings.depth_m`.
    depth_m: Option<f64>,
}

/// A window as read: the window and its surface means (rotary speed rad/s, hook load N).
struct ReadWindow {
    window: RecordedWindow,
    rotary_speed_mean_rad_s: Option<f64>,
    hook_load_mean_n: Option<f64>,
}
/// Windows by recording id, and the model labels (posterior order).
type WindowsByRecording = (BTreeMap<String, Vec<ReadWindow>>, Vec<String>);
/// Per (label, location): the runs' (run id, damage per hour), sorted by run id.
type RunRates = BTreeMap<(String, String), Vec<(String, f64)>>;

fn read_recordings(ds: &Dataset) -> Result<Vec<RecordingInfo>, StageError> {
    let mut out = Vec::new();
    for f in &ds.files {
        let what = format!("recordings {}", f.rel_path);
        for b in read_file(f)? {
            let id = col_str(&b, "recording_id", &what)?;
            let trip = col_str(&b, "trip_id", &what)?;
            let start = col_i64(&b, "start_time_ns", &what)?;
            let dur = col_f64(&b, "duration_s", &what)?;
            // Written since 0.2.1 (mapping [depth]); older roots have none.
            let depth = b.column_by_name("depth_m").and_then(|c| c.as_primitive_opt::<Float64Type>().cloned());
            for i in 0..b.num_rows() {
                if id.is_null(i) {
                    continue; // unreadable file: nothing to attribute damage to
                }
                out.push(RecordingInfo {
                    id: id.value(i).to_string(),
                    trip_id: trip.value(i).to_string(),
                    start_ns: start.is_valid(i).then(|| start.value(i)),
                    duration_s: dur.is_valid(i).then(|| dur.value(i)),
                    unrated: 0,
                    clamped: 0,
                    depth_m: depth.as_ref().and_then(|d| d.is_valid(i).then(|| d.value(i))),
                });
            }
        }
    }
    // Copies of one file (same id) count once: the first path in `recordings` order.
    let mut seen = BTreeSet::new();
    out.retain(|r| seen.insert(r.id.clone()));
    out.sort_by(|a, b| (&a.trip_id, a.start_ns, &a.id).cmp(&(&b.trip_id, b.start_ns, &b.id)));
    Ok(out)
}

/// Windows by recording id (sorted by window index) and the model labels (posterior order).
fn read_windows(ds: &Dataset) -> Result<WindowsByRecording, StageError> {
    let mut out: BTreeMap<String, Vec<ReadWindow>> = BTreeMap::new();
    let mut labels: Option<Vec<String>> = None;
    for f in &ds.files {
        let what = format!("recording_windows {}", f.rel_path);
        partition_value(f, "trip_id")?;
        for b in read_file(f)? {
            let id = col_str(&b, "recording_id", &what)?;
            let win = col_i64(&b, "window", &what)?;
            let weight = col_f64(&b, "weight_s", &what)?;
            let pred = col_str(&b, "predicted_label", &what)?;
            let unknown = col_bool(&b, "unknown", &what)?;
            let ls = col_list(&b, "labels", &what)?;
            let ps = col_list(&b, "posteriors", &what)?;
            // Written since 0.2.1; older roots have no operating point (the columns read as null).
            let mean = |name: &str| b.column_by_name(name).and_then(|c| c.as_primitive_opt::<Float64Type>().cloned());
            let (speed, hook) = (mean("rotary_speed_mean_rad_s"), mean("hook_load_mean_n"));
            let at = |c: &Option<arrow_array::Float64Array>, i: usize| {
                c.as_ref().and_then(|c| c.is_valid(i).then(|| c.value(i)))
            };
            for i in 0..b.num_rows() {
                let row_labels: Vec<String> =
                    ls.value(i).as_string::<i32>().iter().map(|s| s.unwrap_or_default().to_string()).collect();
                match &labels {
                    None => labels = Some(row_labels),
                    Some(l) if *l != row_labels => {
                        return Err(StageError::data(
                            &what,
                            Some("labels"),
                            Some(i),
                            format!(
                                "labels {row_labels:?} differ from {l:?}; were the windows classified by different \
                                 models?"
                            ),
                        ));
                    }
                    Some(_) => {}
                }
                let posteriors = super::io::list_row_f64(ps, i, &what, "posteriors")?;
                out.entry(id.value(i).to_string()).or_default().push(ReadWindow {
                    window: RecordedWindow {
                        window: win.value(i),
                        weight_s: weight.value(i),
                        label: (!unknown.value(i)).then(|| pred.value(i).to_string()),
                        posteriors,
                        rates_by_location: BTreeMap::new(),
                    },
                    rotary_speed_mean_rad_s: at(&speed, i),
                    hook_load_mean_n: at(&hook, i),
                });
            }
        }
    }
    for v in out.values_mut() {
        v.sort_by_key(|w| w.window.window);
    }
    Ok((out, labels.unwrap_or_default()))
}

/// The damage-rate table over `model_labels` (then any other label of the database).
fn read_rates(
    rates: &Dataset,
    runs: &Dataset,
    model_labels: &[String],
) -> Result<(DamageRateTable, RunRates), StageError> {
    let mut per_run: RunRates = BTreeMap::new();
    for f in &runs.files {
        let what = format!("run_damage {}", f.rel_path);
        let label = partition_value(f, "label")?.to_string();
        for b in read_file(f)? {
            let run = col_str(&b, "run_id", &what)?;
            let loc = col_str(&b, "location", &what)?;
            let r = col_f64(&b, "damage_per_h", &what)?;
            for i in 0..b.num_rows() {
                per_run
                    .entry((label.clone(), loc.value(i).to_string()))
                    .or_default()
                    .push((run.value(i).to_string(), r.value(i)));
            }
        }
    }
    for v in per_run.values_mut() {
        v.sort_by(|a, b| a.0.cmp(&b.0));
    }
    let mut means: BTreeMap<(String, String), f64> = BTreeMap::new();
    for f in &rates.files {
        let what = format!("damage_rates {}", f.rel_path);
        let label = partition_value(f, "label")?.to_string();
        for b in read_file(f)? {
            let loc = col_str(&b, "location", &what)?;
            let r = col_f64(&b, "damage_per_h", &what)?;
            for i in 0..b.num_rows() {
                means.insert((label.clone(), loc.value(i).to_string()), r.value(i));
            }
        }
    }
    if means.is_empty() {
        return Err(StageError::data(
            &rates.root.display().to_string(),
            None,
            None,
            "no damage rates; run the fatigue stage first",
        ));
    }
    let mut table = DamageRateTable::new(model_labels.to_vec());
    let mut keys: Vec<&(String, String)> = means.keys().collect();
    keys.sort_by_key(|(l, loc)| (label_key(l), loc.clone()));
    for key in keys {
        let stats = match per_run.get(key) {
            Some(r) if !r.is_empty() => RateStats::from_runs(r.iter().map(|x| x.1).collect()),
            _ => Ok(RateStats { mean_per_h: means[key], runs_per_h: Vec::new() }),
        }
        .map_err(|e| StageError::item(format!("damage rates of label `{}` at `{}`", key.0, key.1), e))?;
        table
            .insert(&key.0, &key.1, stats)
            .map_err(|e| StageError::item(format!("damage rates of `{}` at `{}`", key.0, key.1), e))?;
    }
    Ok((table, per_run))
}

/// The operating-point database as read: the rates and the buoyed string weight per depth node.
struct OpDb {
    rates: OperatingPointRates,
    /// (depth m, buoyed weight N), sorted by depth.
    buoyed: Vec<(f64, f64)>,
}

fn read_op_rates(ds: &Dataset) -> Result<OpDb, StageError> {
    let mut runs = Vec::new();
    let mut buoyed: Vec<(f64, f64)> = Vec::new();
    for f in &ds.files {
        let what = format!("operating_point_rates {}", f.rel_path);
        for b in read_file(f)? {
            let label = col_str(&b, "label", &what)?;
            let loc = col_str(&b, "location", &what)?;
            let [rpm, wob, depth, weight, rate] =
                ["rpm", "wob_n", "depth_m", "buoyed_weight_n", "damage_per_h"].map(|c| col_f64(&b, c, &what));
            let (rpm, wob, depth, weight, rate) = (rpm?, wob?, depth?, weight?, rate?);
            let agrees = col_bool(&b, "label_agrees", &what)?;
            for i in 0..b.num_rows() {
                runs.push(NodeRun {
                    label: label.value(i).to_string(),
                    location: loc.value(i).to_string(),
                    point: [rpm.value(i), wob.value(i), depth.value(i)],
                    damage_per_h: rate.value(i),
                    label_agrees: agrees.value(i),
                });
                if !buoyed.iter().any(|(d, _)| *d == depth.value(i)) {
                    buoyed.push((depth.value(i), weight.value(i)));
                }
            }
        }
    }
    buoyed.sort_by(|a, b| a.0.total_cmp(&b.0));
    let root = ds.root.display().to_string();
    if runs.is_empty() {
        return Err(StageError::data(&root, None, None, "no operating-point rates; run the rate_database stage first"));
    }
    let rates =
        OperatingPointRates::from_runs(&runs).map_err(|e| StageError::data(&root, None, None, e.to_string()))?;
    Ok(OpDb { rates, buoyed })
}

/// The table the Monte Carlo draws the run spread from when rates come by operating point:
/// per (label, location) the runs' rates relative to their node's mean (mean 1).
fn op_spread_table(db: &OperatingPointRates, model_labels: &[String]) -> Result<DamageRateTable, StageError> {
    let mut table = DamageRateTable::new(model_labels.to_vec());
    for label in model_labels {
        for loc in db.locations() {
            if let Ok(spread) = db.relative_spread(label, &loc) {
                let stats = RateStats { mean_per_h: 1.0, runs_per_h: spread.to_vec() };
                table.insert(label, &loc, stats).map_err(|e| StageError::item(format!("`{label}` at `{loc}`"), e))?;
            }
        }
    }
    Ok(table)
}

/// What rating the windows at their operating points gave.
#[derive(Default)]
struct Rating {
    /// Per recording: (unrated, clamped) windows.
    counts: BTreeMap<String, (usize, usize)>,
    /// The first unrated window's reason, with its recording.
    first_reason: Option<String>,
}

/// Gives every window its rates at its own operating point, at every location; windows without
/// a rate are left out (and counted).
fn rate_windows(
    windows: BTreeMap<String, Vec<ReadWindow>>,
    depth_of: &BTreeMap<&str, f64>,
    db: &OpDb,
    cfg: &OperatingPointConfig,
    table: &DamageRateTable,
    locations: &[String],
    params: &LifeParams,
) -> (BTreeMap<String, Vec<RecordedWindow>>, Rating) {
    let outside = match cfg.outside {
        OutsideConfig::Refuse => OutsidePolicy::Refuse,
        OutsideConfig::Nearest => OutsidePolicy::Nearest,
    };
    let labels = table.labels();
    let mut rating = Rating::default();
    let mut out = BTreeMap::new();
    for (id, ws) in windows {
        // The recording's own depth (its metadata), else the pipeline's.
        let depth = depth_of.get(id.as_str()).copied().or(cfg.depth_m);
        let weight = depth
            .map_or_else(|| (db.buoyed.len() == 1).then(|| db.buoyed[0].1), |d| interpolate_clamped(&db.buoyed, d));
        let mut kept = Vec::with_capacity(ws.len());
        let (mut unrated, mut clamped) = (0, 0);
        for rw in ws {
            let mut w = rw.window;
            let point = OperatingPoint::from_surface(rw.rotary_speed_mean_rad_s, rw.hook_load_mean_n, weight, depth);
            let needed = w.labels_used(labels, params);
            let mut was_clamped = false;
            let mut refused = None;
            for loc in locations {
                match db.rates.window_rates(labels, &needed, loc, &point, outside) {
                    Ok((rates, c)) => {
                        was_clamped |= !c.is_empty();
                        w.rates_by_location.insert(loc.clone(), rates);
                    }
                    Err(u) => {
                        refused = Some(u);
                        break;
                    }
                }
            }
            match refused {
                Some(u) => {
                    unrated += 1;
                    rating.first_reason.get_or_insert_with(|| {
                        format!("recording {} window {}: {u}", &id[..id.len().min(12)], w.window)
                    });
                }
                None => {
                    clamped += usize::from(was_clamped);
                    kept.push(w);
                }
            }
        }
        rating.counts.insert(id.clone(), (unrated, clamped));
        out.insert(id, kept);
    }
    (out, rating)
}

/// Representative stress histories: per (label, location) the run whose damage rate is closest
/// to the label's mean rate there (ties: smallest run id), with its sample rate.
fn read_histories(ds: &Dataset, table: &DamageRateTable, per_run: &RunRates) -> Result<Histories, StageError> {
    let chosen = representative_runs(table, per_run);
    let mut series: BTreeMap<(String, String), (Vec<f64>, Vec<f64>)> = BTreeMap::new();
    for f in &ds.files {
        let what = format!("stress_history {}", f.rel_path);
        let label = partition_value(f, "label")?.to_string();
        if !chosen.keys().any(|(l, _)| *l == label) {
            continue;
        }
        for b in read_file(f)? {
            let run = col_str(&b, "run_id", &what)?;
            let loc = col_str(&b, "location", &what)?;
            let t = col_f64(&b, "t_s", &what)?;
            let s = col_f64(&b, "sigma_eq_pa", &what)?;
            for i in 0..b.num_rows() {
                let key = (label.clone(), loc.value(i).to_string());
                if chosen.get(&key).is_some_and(|r| r == run.value(i)) {
                    let e = series.entry(key).or_default();
                    e.0.push(t.value(i));
                    e.1.push(s.value(i));
                }
            }
        }
    }
    let mut out = BTreeMap::new();
    for (key, (t, s)) in series {
        let rate = history_rate_hz(&t).map_err(|e| {
            StageError::data("stress_history", None, None, format!("label={} location={}: {e}", key.0, key.1))
        })?;
        out.insert(key, (s, rate));
    }
    Ok(out)
}

impl LifeStage {
    /// [`GroupDamage::compute`] with this stage's parameters, the Monte Carlo seeded per group
    /// (`seed_key`: "recording <id>", "trip <id>", "batch").
    fn group(
        &self,
        db: &DamageDb,
        windows: &[&RecordedWindow],
        location: &str,
        seed_key: &str,
    ) -> Result<GroupDamage, StageError> {
        let params = LifeParams { seed: run_noise_seed(self.params.seed, seed_key), ..self.params.clone() };
        GroupDamage::compute(db, windows, location, &params)
            .map_err(|e| StageError::item(format!("{seed_key} at location `{location}`"), e))
    }
}

/// `f(g)` where `g` has a classified window; unknown (null) otherwise.
fn known(g: &GroupDamage, f: impl Fn(&GroupDamage) -> f64) -> Option<f64> {
    g.is_classified().then(|| f(g))
}

impl Stage for LifeStage {
    fn name(&self) -> &str {
        "life"
    }

    fn inputs(&self) -> Vec<StageInput> {
        let mut v = vec![
            StageInput::Dataset("recordings".into()),
            StageInput::Dataset("recording_windows".into()),
            StageInput::File(self.inventory_path.clone()),
        ];
        match &self.config.operating_point {
            Some(op) => v.push(self.db_input(&op.rates)),
            None => v.extend([self.db_input("damage_rates"), self.db_input("run_damage")]),
        }
        if let Some(l) = &self.locations {
            v.push(self.db_input("stress_history"));
            v.push(StageInput::File(l.clone()));
        }
        v
    }

    fn outputs(&self) -> Vec<String> {
        vec!["recording_life".into(), "trip_life".into(), "component_life".into()]
    }

    fn config(&self) -> serde_json::Value {
        serde_json::to_value(&self.config).unwrap_or_default()
    }

    fn run(&self, ctx: &mut StageContext) -> Result<(), StageError> {
        let recordings = read_recordings(&ctx.open("recordings")?)?;
        let mut recordings = recordings;
        let (read, model_labels) = read_windows(&ctx.open("recording_windows")?)?;
        let op = match &self.config.operating_point {
            Some(c) => Some((c, read_op_rates(&ctx.open_input(&self.db_input(&c.rates))?)?)),
            None => None,
        };
        let (table, per_run) = match &op {
            None => {
                let rates_ds = ctx.open_input(&self.db_input("damage_rates"))?;
                let runs_ds = ctx.open_input(&self.db_input("run_damage"))?;
                read_rates(&rates_ds, &runs_ds, &model_labels)?
            }
            Some((_, db)) => (op_spread_table(&db.rates, &model_labels)?, BTreeMap::new()),
        };
        let set = match &self.locations {
            Some(p) => Some(LocationSet::from_path(p)?),
            None => None,
        };
        let histories = match &set {
            Some(_) => read_histories(&ctx.open_input(&self.db_input("stress_history"))?, &table, &per_run)?,
            None => BTreeMap::new(),
        };
        let sequence = set.as_ref().map(|set| SequenceInputs {
            models: set.locations.iter().map(|(name, loc)| (name.as_str(), &loc.model)).collect(),
            histories: &histories,
            source: set.file.display().to_string(),
        });
        let db = DamageDb { table: &table, model_labels: &model_labels, sequence };

        // Locations: those the inventory uses, each checked against the database.
        let db_locations = table.locations();
        let inv = &self.config.inventory;
        let mut locations: Vec<String> = Vec::new();
        for (i, c) in self.inventory.components.iter().enumerate() {
            if !db_locations.contains(&c.location) {
                return Err(StageError::file(
                    inv,
                    Some(&format!("components[{i}].location")),
                    format!(
                        "`{}` (component `{}`) has no damage rates; damage_rates has locations {db_locations:?}",
                        c.location, c.id
                    ),
                ));
            }
            if !locations.contains(&c.location) {
                locations.push(c.location.clone());
            }
        }
        locations.sort();
        let windows: BTreeMap<String, Vec<RecordedWindow>> = match &op {
            None => read.into_iter().map(|(id, ws)| (id, ws.into_iter().map(|w| w.window).collect())).collect(),
            Some((cfg, db)) => {
                let depth_of: BTreeMap<&str, f64> =
                    recordings.iter().filter_map(|r| Some((r.id.as_str(), r.depth_m?))).collect();
                let (windows, rating) = rate_windows(read, &depth_of, db, cfg, &table, &locations, &self.params);
                let unrated: usize = rating.counts.values().map(|c| c.0).sum();
                let clamped: usize = rating.counts.values().map(|c| c.1).sum();
                if unrated > 0 {
                    ctx.note(format!(
                        "{unrated} windows have no damage rate at their operating point and are left out (their time \
                         counts as unclassified); first: {}",
                        rating.first_reason.as_deref().unwrap_or("")
                    ));
                }
                if clamped > 0 {
                    ctx.note(format!(
                        "{clamped} windows lie outside the operating-point database and took the rate at the nearest \
                         point of its range (windows_clamped)"
                    ));
                }
                for r in &mut recordings {
                    if let Some(&(u, c)) = rating.counts.get(&r.id) {
                        (r.unrated, r.clamped) = (u, c);
                    }
                }
                windows
            }
        };

        let empty: Vec<RecordedWindow> = Vec::new();
        let of = |id: &str| windows.get(id).unwrap_or(&empty);
        let tasks: Vec<(&RecordingInfo, &String)> =
            recordings.iter().flat_map(|r| locations.iter().map(move |l| (r, l))).collect();
        let mut trips: BTreeMap<&str, Vec<&RecordingInfo>> = BTreeMap::new();
        for r in &recordings {
            trips.entry(r.trip_id.as_str()).or_default().push(r);
        }
        let trip_tasks: Vec<(&str, &String)> =
            trips.keys().flat_map(|t| locations.iter().map(move |l| (*t, l))).collect();
        let bar = crate::progress::bar((tasks.len() + trip_tasks.len() + locations.len()) as u64, "life");
        let per_recording: Vec<GroupDamage> = tasks
            .par_iter()
            .map(|(r, loc)| {
                let ws: Vec<&RecordedWindow> = of(&r.id).iter().collect();
                let g = self.group(&db, &ws, loc, &format!("recording {}", r.id));
                bar.inc(1);
                g
            })
            .collect::<Result<_, _>>()?;
        let per_trip: Vec<GroupDamage> = trip_tasks
            .par_iter()
            .map(|(t, loc)| {
                let ws: Vec<&RecordedWindow> = trips[t].iter().flat_map(|r| of(&r.id).iter()).collect();
                let g = self.group(&db, &ws, loc, &format!("trip {t}"));
                bar.inc(1);
                g
            })
            .collect::<Result<_, _>>()?;
        // The batch in time order: trips by id, recordings by start time within a trip.
        let batch: Vec<&RecordedWindow> = trips.values().flatten().flat_map(|r| of(&r.id).iter()).collect();
        let per_location: Vec<GroupDamage> = locations
            .par_iter()
            .map(|loc| {
                let g = self.group(&db, &batch, loc, "batch");
                bar.inc(1);
                g
            })
            .collect::<Result<_, _>>()?;
        bar.finish_and_clear();

        // A recording without a single classified window has unknown damage: a failed item (the
        // run exits 1), its rows null, never zero.
        let unclassified: Vec<&str> =
            recordings.iter().filter(|r| of(&r.id).is_empty()).map(|r| r.id.as_str()).collect();
        if !unclassified.is_empty() {
            let shown: Vec<&str> = unclassified.iter().take(5).map(|id| &id[..id.len().min(12)]).collect();
            ctx.note(format!(
                "{} recordings have no classified window (not ingested or not classified, see \
                 recording_classification, or no window with a rate at its operating point): their damage is \
                 unknown (null), not counted in trip or component life; first ids: {}",
                unclassified.len(),
                shown.join(", ")
            ));
            ctx.record_item_failures(unclassified.len() as u64);
        }
        let rows: Vec<RecordingLifeRow> = tasks
            .iter()
            .zip(&per_recording)
            .map(|((recording, location), damage)| RecordingLifeRow { recording, location, damage })
            .collect();
        let table = recording_life_table();
        let mut w = ctx.writer("recording_life", table.schema(), &[])?;
        w.write(&[], &table.batch(&rows)?)?;
        ctx.commit(w)?;

        let rows: Vec<TripLifeRow> = trip_tasks
            .iter()
            .zip(&per_trip)
            .map(|((trip_id, location), damage)| TripLifeRow { trip_id, location, recordings: &trips[trip_id], damage })
            .collect();
        let table = trip_life_table();
        let mut w = ctx.writer("trip_life", table.schema(), &[])?;
        w.write(&[], &table.batch(&rows)?)?;
        ctx.commit(w)?;

        let comps = &self.inventory.components;
        let recorded_s: f64 = recordings.iter().filter_map(|r| r.duration_s).sum();
        let mut rows: Vec<ComponentLifeRow> = Vec::new();
        for (i, c) in comps.iter().enumerate() {
            let g = &per_location[locations.iter().position(|l| *l == c.location).expect("checked above")];
            let hours = g.classified_s / 3600.0;
            let p = component_prognosis(c.prior_damage, g.damage, &g.pct, hours).map_err(|e| {
                StageError::item(format!("inventory {}: components[{i}] (`{}`)", inv.display(), c.id), e)
            })?;
            let dominant = g.dominant_label();
            let seq_life = g.sequence_remaining_life_h(c.prior_damage);
            rows.push(ComponentLifeRow {
                component: c,
                inventory: &self.inventory.inventory.name,
                prognosis: p,
                damage: g,
                dominant_label: dominant,
                sequence_life_h: seq_life,
                recorded_s,
                unrated: recordings.iter().map(|r| r.unrated).sum(),
                clamped: recordings.iter().map(|r| r.clamped).sum(),
            });
        }
        let table = component_life_table();
        let mut w = ctx.writer("component_life", table.schema(), &[])?;
        w.write(&[], &table.batch(&rows)?)?;
        ctx.commit(w)?;
        Ok(())
    }
}
