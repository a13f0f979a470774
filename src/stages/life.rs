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

use arrow::array::{Array, AsArray};
use arrow::datatypes::{DataType, SchemaRef};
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
    ClassifiedWindow, DamagePercentiles, DamageRateTable, LabelHistory, LifeParams, RateStats, UnknownPolicy,
    component_prognosis, damage_by_label, damage_percentiles, expected_damage, sequence_damage, sequence_segments,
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

/// The `[inventory]` table of an inventory file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InventoryMeta {
    /// Name of the string.
    pub name: String,
    /// What the string is.
    #[serde(default)]
    pub description: String,
    /// The location file whose location names the components use.
    #[serde(default)]
    pub locations: Option<PathBuf>,
}

/// One `[[components]]` entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Component {
    /// Unique component id.
    pub id: String,
    /// Component type (bit sub, drill collar, drill pipe, ...).
    #[serde(rename = "type")]
    pub kind: String,
    /// Monitored location (a `[locations.<name>]` of the location file) whose damage it takes.
    pub location: String,
    /// Where the component sits in the string (free text, e.g. "joint 3 above the bit").
    #[serde(default)]
    pub position: Option<String>,
    /// Serial number.
    #[serde(default)]
    pub serial: Option<String>,
    /// Miner damage accumulated before this batch (default 0; failure at 1).
    #[serde(default)]
    pub prior_damage: f64,
}

/// An inventory file: `datasets/inventory/*.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Inventory {
    /// `[inventory]`.
    pub inventory: InventoryMeta,
    /// `[[components]]`.
    pub components: Vec<Component>,
}

impl Inventory {
    /// Reads and checks an inventory file; errors name the file and the key.
    pub fn from_path(path: &Path) -> Result<Inventory, String> {
        let text =
            std::fs::read_to_string(path).map_err(|e| format!("cannot read inventory {}: {e}", path.display()))?;
        let inv: Inventory = toml::from_str(&text).map_err(|e| format!("inventory {}: {e}", path.display()))?;
        let bad =
            |i: usize, key: &str, msg: String| format!("inventory {}: components[{i}].{key}: {msg}", path.display());
        if inv.components.is_empty() {
            return Err(format!("inventory {}: no [[components]]; list at least one", path.display()));
        }
        let mut ids = BTreeSet::new();
        for (i, c) in inv.components.iter().enumerate() {
            if c.id.is_empty() {
                return Err(bad(i, "id", "must not be empty".into()));
            }
            if !ids.insert(c.id.as_str()) {
                return Err(bad(i, "id", format!("`{}` is listed twice; component ids must be unique", c.id)));
            }
            if c.location.is_empty() {
                return Err(bad(i, "location", "must name a monitored location".into()));
            }
            if !(c.prior_damage.is_finite() && c.prior_damage >= 0.0) {
                return Err(bad(
                    i,
                    "prior_damage",
                    format!("must be a Miner damage >= 0 (failure at 1), got {}", c.prior_damage),
                ));
            }
        }
        Ok(inv)
    }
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
        let inventory = Inventory::from_path(&inventory_path).map_err(|m| spec.problem(&["inventory"], m))?;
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
                arrow::buffer::NullBuffer::from(rows.iter().map(|r| r.damage().is_classified()).collect::<Vec<bool>>());
            let (item, offsets, values, _) = list.as_list::<i32>().clone().into_parts();
            Arc::new(arrow::array::ListArray::new(item, offsets, values, Some(nulls)))
        },
    )
}

/// `unclassified_s`: the part of the recorded time no classified window covers.
fn unclassified_field() -> arrow::datatypes::Field {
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
        });
    add_tail_columns(add_damage_columns(t, ""))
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
        });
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
}

/// Windows by recording id, and the model labels (posterior order).
type WindowsByRecording = (BTreeMap<String, Vec<WindowRow>>, Vec<String>);
/// Per (label, location): the runs' (run id, damage per hour), sorted by run id.
type RunRates = BTreeMap<(String, String), Vec<(String, f64)>>;
/// Per (label, location): a representative equivalent-stress history and its sample rate.
type Histories = BTreeMap<(String, String), (Vec<f64>, f64)>;

/// One row of `recording_windows`, as the life arithmetic needs it.
struct WindowRow {
    window: i64,
    weight_s: f64,
    label: Option<String>,
    posteriors: Vec<f64>,
}

fn read_recordings(ds: &Dataset) -> Result<Vec<RecordingInfo>, StageError> {
    let mut out = Vec::new();
    for f in &ds.files {
        let what = format!("recordings {}", f.rel_path);
        for b in read_file(f)? {
            let id = col_str(&b, "recording_id", &what)?;
            let trip = col_str(&b, "trip_id", &what)?;
            let start = col_i64(&b, "start_time_ns", &what)?;
            let dur = col_f64(&b, "duration_s", &what)?;
            for i in 0..b.num_rows() {
                if id.is_null(i) {
                    continue; // unreadable file: nothing to attribute damage to
                }
                out.push(RecordingInfo {
                    id: id.value(i).to_string(),
                    trip_id: trip.value(i).to_string(),
                    start_ns: start.is_valid(i).then(|| start.value(i)),
                    duration_s: dur.is_valid(i).then(|| dur.value(i)),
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
    let mut out: BTreeMap<String, Vec<WindowRow>> = BTreeMap::new();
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
            for i in 0..b.num_rows() {
                let row_labels: Vec<String> =
                    ls.value(i).as_string::<i32>().iter().map(|s| s.unwrap_or_default().to_string()).collect();
                match &labels {
                    None => labels = Some(row_labels),
                    Some(l) if *l != row_labels => {
                        return Err(format!(
                            "{what}: row {i}: labels {row_labels:?} differ from {l:?}; were the windows classified \
                             by different models?"
                        )
                        .into());
                    }
                    Some(_) => {}
                }
                let posteriors = super::io::list_row_f64(ps, i, &what, "posteriors")?;
                out.entry(id.value(i).to_string()).or_default().push(WindowRow {
                    window: win.value(i),
                    weight_s: weight.value(i),
                    label: (!unknown.value(i)).then(|| pred.value(i).to_string()),
                    posteriors,
                });
            }
        }
    }
    for v in out.values_mut() {
        v.sort_by_key(|w| w.window);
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
        return Err(format!("{}: no damage rates; run the fatigue stage first", rates.root.display()).into());
    }
    let mut table = DamageRateTable::new(model_labels.to_vec());
    let mut keys: Vec<&(String, String)> = means.keys().collect();
    keys.sort_by_key(|(l, loc)| (label_key(l), loc.clone()));
    for key in keys {
        let stats = match per_run.get(key) {
            Some(r) if !r.is_empty() => RateStats::from_runs(r.iter().map(|x| x.1).collect()),
            _ => Ok(RateStats { mean_per_h: means[key], runs_per_h: Vec::new() }),
        }
        .map_err(|e| format!("damage rates of label `{}` at `{}`: {e}", key.0, key.1))?;
        table.insert(&key.0, &key.1, stats).map_err(|e| format!("damage rates of `{}` at `{}`: {e}", key.0, key.1))?;
    }
    Ok((table, per_run))
}

/// Representative stress histories: per (label, location) the run whose damage rate is closest
/// to the label's mean rate there (ties: smallest run id), with its sample rate.
fn read_histories(ds: &Dataset, table: &DamageRateTable, per_run: &RunRates) -> Result<Histories, StageError> {
    let mut chosen: BTreeMap<(String, String), String> = BTreeMap::new();
    for ((label, loc), runs) in per_run {
        let Ok(stats) = table.get(label, loc) else { continue };
        let best = runs.iter().min_by(|a, b| {
            (a.1 - stats.mean_per_h).abs().total_cmp(&(b.1 - stats.mean_per_h).abs()).then(a.0.cmp(&b.0))
        });
        if let Some((run, _)) = best {
            chosen.insert((label.clone(), loc.clone()), run.clone());
        }
    }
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
        if t.len() < 2 || t[t.len() - 1] <= t[0] || t.iter().any(|x| !x.is_finite()) {
            return Err(format!(
                "stress_history label={} location={}: needs at least 2 increasing times",
                key.0, key.1
            )
            .into());
        }
        let rate = (t.len() - 1) as f64 / (t[t.len() - 1] - t[0]);
        out.insert(key, (s, rate));
    }
    Ok(out)
}

/// Everything computed for one group of windows (recording, trip or batch) at one location.
struct GroupDamage {
    classified_s: f64,
    windows: usize,
    unknown: usize,
    damage: f64,
    pct: DamagePercentiles,
    by_label: Vec<(String, f64)>,
    sequence: Option<f64>,
}

impl GroupDamage {
    /// Whether any window was classified: without one the damage is unknown, never zero.
    fn is_classified(&self) -> bool {
        self.windows > 0
    }

    fn rate_per_h(&self) -> f64 {
        if self.classified_s > 0.0 { self.damage / (self.classified_s / 3600.0) } else { 0.0 }
    }
}

/// `duration - classified` (not below 0), when the duration is known.
fn unclassified_s(duration_s: Option<f64>, classified_s: f64) -> Option<f64> {
    duration_s.map(|d| (d - classified_s).max(0.0))
}

/// Shared read-only inputs of the per-group computations.
struct Db<'a> {
    table: &'a DamageRateTable,
    /// Posterior order of `recording_windows` (the model labels).
    model_labels: &'a [String],
    histories: &'a Histories,
    locations: Option<&'a LocationSet>,
}

impl LifeStage {
    fn group(
        &self,
        db: &Db,
        windows: &[&WindowRow],
        location: &str,
        seed_key: &str,
    ) -> Result<GroupDamage, StageError> {
        let ctx = |e: crate::life::LifeError| format!("{seed_key} at location `{location}`: {e}");
        // Posteriors are in model-label order; the table's labels start with the model labels.
        let n_table = db.table.labels().len();
        let cw: Vec<ClassifiedWindow> = windows
            .iter()
            .map(|w| {
                let mut posterior = w.posteriors.clone();
                posterior.resize(n_table, 0.0);
                ClassifiedWindow { duration_s: w.weight_s, label: w.label.clone(), posterior }
            })
            .collect();
        let params = LifeParams { seed: run_noise_seed(self.params.seed, seed_key), ..self.params.clone() };
        let damage = expected_damage(&cw, db.table, location, &params).map_err(ctx)?;
        let pct = damage_percentiles(&cw, db.table, location, &params).map_err(ctx)?;
        let by_label = damage_by_label(&cw, db.table, location, &params).map_err(ctx)?;
        let sequence = match db.locations {
            None => None,
            Some(set) => Some(self.sequence(db, set, windows, location).map_err(|e| format!("{seed_key}: {e}"))?),
        };
        Ok(GroupDamage {
            classified_s: windows.iter().map(|w| w.weight_s).sum(),
            windows: windows.len(),
            unknown: windows.iter().filter(|w| w.label.is_none()).count(),
            damage,
            pct,
            by_label,
            sequence,
        })
    }

    /// Sequence-aware damage: the windows' labels in order, unknown windows resolved by the policy.
    fn sequence(&self, db: &Db, set: &LocationSet, windows: &[&WindowRow], location: &str) -> Result<f64, String> {
        let loc = set.locations.get(location).ok_or_else(|| {
            format!("location `{location}` is not in {} (needed for sequence_aware)", set.file.display())
        })?;
        let cw: Vec<ClassifiedWindow> = windows
            .iter()
            .map(|w| ClassifiedWindow {
                duration_s: w.weight_s,
                label: w.label.clone(),
                posterior: w.posteriors.clone(),
            })
            .collect();
        let segments = sequence_segments(&cw, &self.params.unknown, db.model_labels, db.table, location)
            .map_err(|e| e.to_string())?;
        let mut hist = BTreeMap::new();
        for (label, _) in &segments {
            let (s, rate) = db
                .histories
                .get(&(label.clone(), location.to_string()))
                .ok_or_else(|| format!("no stress history of label `{label}` at `{location}` in stress_history"))?;
            hist.insert(label.clone(), LabelHistory { stress_pa: s, sample_rate_hz: *rate });
        }
        sequence_damage(&segments, &hist, &loc.model).map_err(|e| e.to_string())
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
            self.db_input("damage_rates"),
            self.db_input("run_damage"),
            StageInput::File(self.inventory_path.clone()),
        ];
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
        let (windows, model_labels) = read_windows(&ctx.open("recording_windows")?)?;
        let rates_ds = ctx.open_input(&self.db_input("damage_rates"))?;
        let runs_ds = ctx.open_input(&self.db_input("run_damage"))?;
        let (table, per_run) = read_rates(&rates_ds, &runs_ds, &model_labels)?;
        let set = match &self.locations {
            Some(p) => Some(LocationSet::from_path(p)?),
            None => None,
        };
        let histories = match &set {
            Some(_) => read_histories(&ctx.open_input(&self.db_input("stress_history"))?, &table, &per_run)?,
            None => BTreeMap::new(),
        };
        let db = Db { table: &table, model_labels: &model_labels, histories: &histories, locations: set.as_ref() };

        // Locations: those the inventory uses, each checked against the database.
        let db_locations = table.locations();
        let inv = &self.config.inventory;
        let mut locations: Vec<String> = Vec::new();
        for (i, c) in self.inventory.components.iter().enumerate() {
            if !db_locations.contains(&c.location) {
                return Err(format!(
                    "inventory {}: components[{i}].location = `{}` (component `{}`) has no damage rates; \
                     damage_rates has locations {db_locations:?}",
                    inv.display(),
                    c.location,
                    c.id
                )
                .into());
            }
            if !locations.contains(&c.location) {
                locations.push(c.location.clone());
            }
        }
        locations.sort();

        let empty: Vec<WindowRow> = Vec::new();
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
                let ws: Vec<&WindowRow> = of(&r.id).iter().collect();
                let g = self.group(&db, &ws, loc, &format!("recording {}", r.id));
                bar.inc(1);
                g
            })
            .collect::<Result<_, _>>()?;
        let per_trip: Vec<GroupDamage> = trip_tasks
            .par_iter()
            .map(|(t, loc)| {
                let ws: Vec<&WindowRow> = trips[t].iter().flat_map(|r| of(&r.id).iter()).collect();
                let g = self.group(&db, &ws, loc, &format!("trip {t}"));
                bar.inc(1);
                g
            })
            .collect::<Result<_, _>>()?;
        // The batch in time order: trips by id, recordings by start time within a trip.
        let batch: Vec<&WindowRow> = trips.values().flatten().flat_map(|r| of(&r.id).iter()).collect();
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
                 recording_classification): their damage is unknown (null), not counted in trip or component \
                 life; first ids: {}",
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
            let p = component_prognosis(c.prior_damage, g.damage, &g.pct, hours)
                .map_err(|e| format!("inventory {}: components[{i}] (`{}`): {e}", inv.display(), c.id))?;
            let dominant = g
                .by_label
                .iter()
                .enumerate()
                .filter(|(_, x)| x.1 > 0.0)
                .max_by(|a, b| a.1.1.total_cmp(&b.1.1).then(b.0.cmp(&a.0)))
                .map(|(_, x)| x.0.clone())
                .unwrap_or_else(|| "none".into());
            let dominant = g.is_classified().then_some(dominant);
            let seq_life = g
                .sequence
                .map(|d| crate::life::remaining_life_h(c.prior_damage + d, if hours > 0.0 { d / hours } else { 0.0 }));
            rows.push(ComponentLifeRow {
                component: c,
                inventory: &self.inventory.inventory.name,
                prognosis: p,
                damage: g,
                dominant_label: dominant,
                sequence_life_h: seq_life,
                recorded_s,
            });
        }
        let table = component_life_table();
        let mut w = ctx.writer("component_life", table.schema(), &[])?;
        w.write(&[], &table.batch(&rows)?)?;
        ctx.commit(w)?;
        Ok(())
    }
}
