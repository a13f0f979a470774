//! The `rate_database` stage: the stress-history database keyed by label **and operating
//! point**. Every scenario of a set is simulated at every node of a grid of rotary speed, WOB
//! and string length (measured depth), `runs_per_node` seeded samples each (the same samples at
//! every node: common random numbers, so the rate varies smoothly from node to node), and the
//! monitored locations are assessed as the `fatigue` stage does. The life stage interpolates
//! these rates at each classified window's own operating point
//! ([`crate::life::OperatingPointRates`]).
//!
//! Held-out points (`holdout`) are simulated the same way and compared with the interpolation
//! from the grid: the database states its own interpolation error.
//!
//! Reads only files (string, scenario set, location file); writes `operating_point_rates` and
//! `operating_point_validation`. Runs go in parallel; rows are written in task order, so the
//! bytes do not depend on the thread count. See docs/life.md ("Rates by operating point").

use std::path::PathBuf;

use arrow_schema::DataType;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::fatigue::LocationSet;
use super::io::Table;
use super::study::{check_sim, read_base};
use crate::dataset::units::{field, plain_field, si_field};
use crate::fatigue::Location;
use crate::life::{NodeRun, OperatingPoint, OperatingPointRates, OutsidePolicy};
use crate::physics::StringSpec;
use crate::pipeline::{PipelineError, Stage, StageContext, StageError, StageInput, StageSpec};
use crate::scenario::{ScenarioSet, ScenarioSpec, named_interface};
use crate::study::{StudyBase, StudyError, StudySim, run_point, string_length_patch};

/// One held-out point (`[[stages.rate_database.holdout]]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HoldoutPoint {
    /// Rotary speed setpoint (1/min).
    pub rpm: f64,
    /// WOB setpoint (N).
    pub wob_n: f64,
    /// String length (m); default the grid's only length (required when the grid has several).
    #[serde(default)]
    pub string_length_m: Option<f64>,
}

/// `[stages.rate_database]`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RateDatabaseConfig {
    /// String definition (datasets/strings/*.toml).
    pub string: PathBuf,
    /// Scenario set (datasets/scenarios/*.toml): each scenario is one label's conditions.
    pub scenarios: PathBuf,
    /// Location file (datasets/locations/*.toml); every location on the string is assessed.
    pub locations: PathBuf,
    /// Scenarios to simulate (default: every scenario of the set).
    #[serde(default)]
    pub only: Vec<String>,
    /// Rotary speed nodes (1/min, > 0), the same for every scenario; or give `rpm_nodes`.
    #[serde(default)]
    pub rpm: Vec<f64>,
    /// WOB nodes (N, > 0), the same for every scenario; or give `wob_nodes`.
    #[serde(default)]
    pub wob_n: Vec<f64>,
    /// Instead of `rpm`: this many nodes per scenario, spaced geometrically over the scenario's
    /// own rpm range (its ends included), so each label's grid spans the part of the envelope
    /// where the scenario set draws it.
    #[serde(default)]
    pub rpm_nodes: Option<usize>,
    /// Instead of `wob_n`: this many nodes per scenario over its own WOB range.
    #[serde(default)]
    pub wob_nodes: Option<usize>,
    /// Also hold out each scenario's geometric centre (rpm, WOB and string length), the point
    /// of a two-node cell farthest from its nodes.
    #[serde(default)]
    pub holdout_centre: bool,
    /// String lengths (m): the drill-pipe group's element count is set to reach each (nearest
    /// whole element); default the string as defined.
    #[serde(default)]
    pub string_length_m: Vec<f64>,
    /// Seeded samples of each scenario per node (default 2).
    #[serde(default = "default_runs")]
    pub runs_per_node: u64,
    /// Recorded duration per run (s).
    pub duration_s: f64,
    /// Discarded start transient (s). Default 1.
    #[serde(default = "super::simulate::default_warmup")]
    pub warmup_s: f64,
    /// Output sample rate (Hz). Default 1000.
    #[serde(default = "super::simulate::default_rate")]
    pub sample_rate_hz: f64,
    /// Divergence guard (J), as in `simulate`.
    #[serde(default)]
    pub max_energy_j: Option<f64>,
    /// Seed of the scenario samples (default: the pipeline seed).
    #[serde(default)]
    pub seed: Option<u64>,
    /// Points simulated directly to measure the interpolation error.
    #[serde(default)]
    pub holdout: Vec<HoldoutPoint>,
    /// Overrides every location's S–N tail rule (`cutoff`, `haibach`, `extrapolate`), as in
    /// `study`: with a cut-off a rate jumps from 0 where the largest cycles cross the endurance
    /// limit, which no interpolation follows.
    #[serde(default)]
    pub tail: Option<crate::fatigue::TailRule>,
}

fn default_runs() -> u64 {
    2
}

/// A scenario at one operating point, ready to run.
struct NodeSpec {
    string: StringSpec,
    scenario: ScenarioSpec,
    /// rpm, WOB, built string length (m).
    point: [f64; 3],
    /// Buoyed weight of the string hanging from the hook, W_b (N): the hoist's reference.
    buoyed_weight_n: f64,
}

/// One simulated run of the database or of a held-out point.
struct RunRow {
    scenario: String,
    label: String,
    point: [f64; 3],
    buoyed_weight_n: f64,
    run_index: u64,
    measured_label: String,
    label_agrees: bool,
    /// (location, damage per hour).
    rates: Vec<(String, f64)>,
}

/// The stage.
pub struct RateDatabaseStage {
    cfg: RateDatabaseConfig,
    seed: u64,
    /// Per scenario: its base (string TOML and scenario).
    bases: Vec<StudyBase>,
    sim: StudySim,
    set: LocationSet,
    /// Locations of the file that are on the string, sorted.
    locations: Vec<String>,
    files: [PathBuf; 3],
}

fn check_nodes(spec: &StageSpec, key: &str, v: &[f64], required: bool) -> Result<(), PipelineError> {
    if required && v.is_empty() {
        return Err(spec.problem(&[key], "list at least one node"));
    }
    if let Some(x) = v.iter().find(|x| !(x.is_finite() && **x > 0.0)) {
        return Err(spec.problem(&[key], format!("got {x}: nodes must be finite and > 0 (interpolated in logarithms)")));
    }
    if v.windows(2).any(|w| w[0] >= w[1]) {
        return Err(spec.problem(&[key], "nodes must increase strictly"));
    }
    Ok(())
}

/// One axis is either nodes shared by every scenario or a node count per scenario range.
fn check_axis(spec: &StageSpec, key: &str, shared: &[f64], per_range: Option<usize>) -> Result<(), PipelineError> {
    let count_key = if key == "rpm" { "rpm_nodes" } else { "wob_nodes" };
    match per_range {
        Some(_) if !shared.is_empty() => {
            Err(spec.problem(&[key], format!("give `{key}` (shared nodes) or `{count_key}` (per scenario), not both")))
        }
        Some(0) => Err(spec.problem(&[count_key], "at least one node")),
        Some(_) => Ok(()),
        None => check_nodes(spec, key, shared, true),
    }
}

/// `n` nodes spaced geometrically over `[min, max]` (ends included; one node when they
/// coincide or `n` = 1: the geometric centre).
fn range_nodes(min: f64, max: f64, n: usize) -> Vec<f64> {
    if n <= 1 || min == max {
        return vec![(min * max).sqrt()];
    }
    (0..n)
        .map(|i| match i {
            0 => min,
            i if i == n - 1 => max,
            i => min * (max / min).powf(i as f64 / (n - 1) as f64),
        })
        .collect()
}

impl RateDatabaseStage {
    /// Builds the stage: checks the keys and files, and that the string builds at every length.
    pub fn factory(spec: &StageSpec) -> Result<Box<dyn Stage>, PipelineError> {
        let cfg: RateDatabaseConfig = spec.config()?;
        let seed = cfg.seed.unwrap_or(spec.meta.seed);
        let files = [
            spec.input_file(&["string"], &cfg.string)?,
            spec.input_file(&["scenarios"], &cfg.scenarios)?,
            spec.input_file(&["locations"], &cfg.locations)?,
        ];
        check_axis(spec, "rpm", &cfg.rpm, cfg.rpm_nodes)?;
        check_axis(spec, "wob_n", &cfg.wob_n, cfg.wob_nodes)?;
        check_nodes(spec, "string_length_m", &cfg.string_length_m, false)?;
        if cfg.runs_per_node == 0 {
            return Err(spec.problem(&["runs_per_node"], "at least one run per node"));
        }
        let timing = crate::scenario::RunTiming {
            duration_s: cfg.duration_s,
            warmup_s: cfg.warmup_s,
            sample_rate_hz: cfg.sample_rate_hz,
        };
        let sim = StudySim::new(timing, cfg.max_energy_j, seed, 0);
        check_sim(spec, &sim)?;
        let text = std::fs::read_to_string(&files[1])
            .map_err(|e| spec.problem(&["scenarios"], format!("cannot read `{}`: {e}", files[1].display())))?;
        let scenario_set: ScenarioSet = toml::from_str(&text)
            .map_err(|e| spec.problem(&["scenarios"], format!("invalid file `{}`: {e}", files[1].display())))?;
        let names: Vec<String> = if cfg.only.is_empty() {
            scenario_set.scenarios.iter().map(|s| s.name.clone()).collect()
        } else {
            cfg.only.clone()
        };
        let mut bases = Vec::new();
        for name in &names {
            bases
                .push(read_base(spec, &files[0], &files[1], name).map_err(|e| spec.problem(&["only"], e.to_string()))?);
        }
        let mut set = LocationSet::from_path(&files[2])?;
        if let Some(tail) = cfg.tail {
            set = set.with_tail(tail).map_err(|(k, m)| spec.problem(&["tail"], format!("{k:?}: {m}")))?;
        }
        let stage = RateDatabaseStage { cfg, seed, bases, sim, set, locations: Vec::new(), files };
        for (s, base) in stage.bases.iter().enumerate() {
            let [rpm, wob] = stage.nodes_of(s);
            for (key, nodes) in [("rpm", rpm), ("wob_n", wob)] {
                if nodes.iter().any(|x| !(x.is_finite() && *x > 0.0)) {
                    return Err(spec.problem(
                        &[if key == "rpm" { "rpm_nodes" } else { "wob_nodes" }],
                        format!(
                            "scenario `{}`: its {key} range gives nodes {nodes:?}; nodes must be finite and > 0 \
                             (interpolated in logarithms)",
                            base.scenario.name
                        ),
                    ));
                }
            }
        }
        // Every length must build; the locations are those on the string.
        let op0 = stage.nodes_of(0).map(|v| v[0]);
        let first =
            stage.node(0, op0, stage.lengths()[0]).map_err(|e| spec.problem(&["string_length_m"], e.to_string()))?;
        for &l in &stage.lengths()[1..] {
            stage.node(0, op0, l).map_err(|e| spec.problem(&["string_length_m"], e.to_string()))?;
        }
        let built = first.string.build().map_err(|e| spec.problem(&["string"], e.to_string()))?;
        let locations: Vec<String> =
            stage.set.locations.keys().filter(|n| named_interface(&built, n).is_some()).cloned().collect();
        if locations.is_empty() {
            return Err(spec.problem(
                &["locations"],
                format!(
                    "no location of {} ({:?}) is on string `{}`",
                    stage.files[2].display(),
                    stage.set.locations.keys().collect::<Vec<_>>(),
                    first.string.name
                ),
            ));
        }
        for (i, h) in stage.cfg.holdout.iter().enumerate() {
            if stage.cfg.string_length_m.len() > 1 && h.string_length_m.is_none() {
                return Err(spec.problem(
                    &["holdout"],
                    format!("holdout[{i}]: string_length_m is required, the grid has several lengths"),
                ));
            }
        }
        Ok(Box::new(RateDatabaseStage { locations, ..stage }))
    }

    /// Scenario `s`'s rpm and WOB nodes: the shared ones, or spaced over its own ranges.
    fn nodes_of(&self, s: usize) -> [Vec<f64>; 2] {
        let sc = &self.bases[s].scenario;
        let axis = |shared: &[f64], count: Option<usize>, min: f64, max: f64| match count {
            Some(n) => range_nodes(min, max, n),
            None => shared.to_vec(),
        };
        [
            axis(&self.cfg.rpm, self.cfg.rpm_nodes, sc.rpm.min, sc.rpm.max),
            axis(&self.cfg.wob_n, self.cfg.wob_nodes, sc.wob_n.min, sc.wob_n.max),
        ]
    }

    /// The held-out points of scenario `s`: the configured ones and, with `holdout_centre`, the
    /// geometric centre of its ranges (rpm, WOB, string length).
    fn holdouts_of(&self, s: usize) -> Vec<([f64; 2], Option<f64>)> {
        let mut out: Vec<([f64; 2], Option<f64>)> = self
            .cfg
            .holdout
            .iter()
            .map(|h| ([h.rpm, h.wob_n], h.string_length_m.or_else(|| self.cfg.string_length_m.first().copied())))
            .collect();
        if self.cfg.holdout_centre {
            let sc = &self.bases[s].scenario;
            let centre = |a: f64, b: f64| (a * b).sqrt();
            let length = match self.cfg.string_length_m[..] {
                [] => None,
                [one] => Some(one),
                ref l => Some(centre(l[0], l[l.len() - 1])),
            };
            out.push(([centre(sc.rpm.min, sc.rpm.max), centre(sc.wob_n.min, sc.wob_n.max)], length));
        }
        out
    }

    /// The string lengths to run: the configured ones, or `None` (the string as defined).
    fn lengths(&self) -> Vec<Option<f64>> {
        if self.cfg.string_length_m.is_empty() {
            vec![None]
        } else {
            self.cfg.string_length_m.iter().map(|&l| Some(l)).collect()
        }
    }

    /// Scenario `s` at (rpm, WOB) on the string of `length` (m; `None`: as defined).
    fn node(&self, s: usize, op: [f64; 2], length: Option<f64>) -> Result<NodeSpec, StudyError> {
        let base = &self.bases[s];
        let mut patches = vec![
            ("scenario.rpm".to_string(), toml::Value::Float(op[0])),
            ("scenario.wob_n".to_string(), toml::Value::Float(op[1])),
        ];
        if let Some(l) = length {
            patches.push(string_length_patch(&base.string, l)?);
        }
        let (string, scenario) = base.patched(&patches)?;
        let built = string.build().map_err(|e| StudyError::Physics(Box::new(e)))?;
        let buoyed_weight_n = built.segments().iter().map(|seg| seg.axial_weight).sum::<f64>().max(0.0);
        Ok(NodeSpec { point: [op[0], op[1], built.length()], buoyed_weight_n, string, scenario })
    }

    fn run_node(&self, s: usize, op: [f64; 2], length: Option<f64>, run_index: u64) -> Result<RunRow, StudyError> {
        let node = self.node(s, op, length)?;
        let locs: Vec<(String, Option<&Location>)> =
            self.locations.iter().map(|n| (n.clone(), self.set.locations.get(n))).collect();
        let sim = StudySim { run_index, ..self.sim.clone() };
        let what = format!(
            "{} at rpm {} wob_n {} length {} m run {run_index}",
            node.scenario.name, op[0], op[1], node.point[2]
        );
        let run = run_point(&node.string, &node.scenario, &sim, &locs, &what)?;
        let rates = self.locations.iter().map(|l| (l.clone(), run.fatigue[l].damage_per_h())).collect();
        Ok(RunRow {
            scenario: node.scenario.name.clone(),
            label: node.scenario.intended_label.as_str().to_string(),
            point: node.point,
            buoyed_weight_n: node.buoyed_weight_n,
            run_index,
            measured_label: run.data.label.as_str().to_string(),
            label_agrees: run.data.label == node.scenario.intended_label,
            rates,
        })
    }

    /// Runs `tasks` (scenario, rpm/WOB, length, run index) in parallel, results in task order.
    fn run_all(&self, tasks: &[(usize, [f64; 2], Option<f64>, u64)], what: &str) -> Result<Vec<RunRow>, StageError> {
        let bar = crate::progress::bar(tasks.len() as u64, what);
        let rows: Vec<Result<RunRow, StageError>> = tasks
            .par_iter()
            .map(|&(s, op, l, r)| {
                let row = self.run_node(s, op, l, r).map_err(|e| {
                    StageError::item(
                        format!(
                            "scenario `{}` at rpm {} wob_n {} string_length_m {:?} run {r}",
                            self.bases[s].scenario.name, op[0], op[1], l
                        ),
                        e,
                    )
                });
                bar.inc(1);
                row
            })
            .collect();
        bar.finish_and_clear();
        rows.into_iter().collect()
    }
}

/// One row of `operating_point_rates`: a run at a location.
struct RateRow<'a> {
    run: &'a RunRow,
    location: &'a str,
    damage_per_h: f64,
}

fn rates_table<'a>() -> Table<[RateRow<'a>]> {
    Table::<[RateRow<'a>]>::new()
        .add_str(plain_field("label", DataType::Utf8, "label the scenario is designed for (intended label)"), |r| {
            &r.run.label
        })
        .add_str(plain_field("scenario", DataType::Utf8, "scenario name"), |r| &r.run.scenario)
        .add_str(plain_field("location", DataType::Utf8, "monitored location"), |r| r.location)
        .add_f64(field("rpm", DataType::Float64, false, Some("1/min"), "rotary speed setpoint of the node"), |r| {
            r.run.point[0]
        })
        .add_f64(si_field("wob_n", DataType::Float64, "WOB setpoint of the node"), |r| r.run.point[1])
        .add_f64(si_field("depth_m", DataType::Float64, "measured depth of the node: the built string's length"), |r| {
            r.run.point[2]
        })
        .add_f64(
            si_field(
                "buoyed_weight_n",
                DataType::Float64,
                "buoyed weight of the string at this depth: WOB = this - hook load",
            ),
            |r| r.run.buoyed_weight_n,
        )
        .add_i64(
            plain_field("run_index", DataType::Int64, "seeded sample of the scenario (the same at every node)"),
            |r| r.run.run_index as i64,
        )
        .add_str(plain_field("measured_label", DataType::Utf8, "label measured from the run's downhole truth"), |r| {
            &r.run.measured_label
        })
        .add_bool(plain_field("label_agrees", DataType::Boolean, "measured label equals the intended one"), |r| {
            r.run.label_agrees
        })
        .add_f64(
            field(
                "damage_per_h",
                DataType::Float64,
                false,
                Some("1/h"),
                "Miner damage per hour of the run at the location",
            ),
            |r| r.damage_per_h,
        )
}

/// One row of `operating_point_validation`: a held-out point of a label at a location.
struct ValidationRow {
    label: String,
    location: String,
    point: [f64; 3],
    runs: usize,
    runs_agreeing: usize,
    direct: Option<f64>,
    interpolated: Option<f64>,
    status: String,
}

impl ValidationRow {
    fn ratio(&self) -> Option<f64> {
        match (self.interpolated, self.direct) {
            (Some(i), Some(d)) if d > 0.0 => Some(i / d),
            (Some(i), Some(d)) if i == 0.0 && d == 0.0 => Some(1.0),
            _ => None,
        }
    }
}

fn validation_table() -> Table<[ValidationRow]> {
    Table::<[ValidationRow]>::new()
        .add_str(plain_field("label", DataType::Utf8, "label"), |r| &r.label)
        .add_str(plain_field("location", DataType::Utf8, "monitored location"), |r| &r.location)
        .add_f64(field("rpm", DataType::Float64, false, Some("1/min"), "held-out rotary speed"), |r| r.point[0])
        .add_f64(si_field("wob_n", DataType::Float64, "held-out WOB"), |r| r.point[1])
        .add_f64(si_field("depth_m", DataType::Float64, "held-out measured depth (built string length)"), |r| {
            r.point[2]
        })
        .add_i64(plain_field("runs", DataType::Int64, "runs simulated at the point"), |r| r.runs as i64)
        .add_i64(plain_field("runs_agreeing", DataType::Int64, "runs whose downhole truth showed the label"), |r| {
            r.runs_agreeing as i64
        })
        .add_opt_f64(
            field(
                "direct_damage_per_h",
                DataType::Float64,
                true,
                Some("1/h"),
                "mean over the agreeing runs; null if none agreed",
            ),
            |r| r.direct,
        )
        .add_opt_f64(
            field(
                "interpolated_damage_per_h",
                DataType::Float64,
                true,
                Some("1/h"),
                "the database's rate there; null if it has none",
            ),
            |r| r.interpolated,
        )
        .add_opt_f64(
            field("ratio", DataType::Float64, true, None, "interpolated / direct (1 when both are 0)"),
            ValidationRow::ratio,
        )
        .add_str(
            plain_field(
                "status",
                DataType::Utf8,
                "ok, label_absent (no agreeing run) or the reason the database has no rate",
            ),
            |r| &r.status,
        )
}

impl Stage for RateDatabaseStage {
    fn name(&self) -> &str {
        "rate_database"
    }
    fn inputs(&self) -> Vec<StageInput> {
        self.files.iter().map(|f| StageInput::File(f.clone())).collect()
    }
    fn outputs(&self) -> Vec<String> {
        vec!["operating_point_rates".into(), "operating_point_validation".into()]
    }
    fn config(&self) -> serde_json::Value {
        let mut v = serde_json::to_value(&self.cfg).unwrap_or_default();
        v["seed"] = serde_json::json!(self.seed);
        v
    }
    fn run(&self, ctx: &mut StageContext) -> Result<(), StageError> {
        let mut tasks = Vec::new();
        for s in 0..self.bases.len() {
            let [rpms, wobs] = self.nodes_of(s);
            for &rpm in &rpms {
                for &wob in &wobs {
                    for l in self.lengths() {
                        for r in 0..self.cfg.runs_per_node {
                            tasks.push((s, [rpm, wob], l, r));
                        }
                    }
                }
            }
        }
        let runs = self.run_all(&tasks, "rate database")?;
        let node_runs: Vec<NodeRun> = runs
            .iter()
            .flat_map(|r| {
                r.rates.iter().map(|(loc, rate)| NodeRun {
                    label: r.label.clone(),
                    location: loc.clone(),
                    point: r.point,
                    damage_per_h: *rate,
                    label_agrees: r.label_agrees,
                })
            })
            .collect();
        let db =
            OperatingPointRates::from_runs(&node_runs).map_err(|e| StageError::item("operating_point_rates", e))?;
        let absent = runs.iter().filter(|r| !r.label_agrees).count();
        if absent > 0 {
            ctx.note(format!(
                "{absent} of {} runs did not show their scenario's label; nodes where no run did are absent for that \
                 label (see operating_point_rates.label_agrees)",
                runs.len()
            ));
        }
        let rows: Vec<RateRow> = runs
            .iter()
            .flat_map(|run| run.rates.iter().map(move |(l, d)| RateRow { run, location: l, damage_per_h: *d }))
            .collect();
        let table = rates_table();
        let mut w = ctx.writer("operating_point_rates", table.schema(), &[])?;
        w.write(&[], &table.batch(&rows)?)?;
        ctx.commit(w)?;

        // Held-out points: each scenario simulated there, compared with the interpolation.
        let mut htasks = Vec::new();
        for s in 0..self.bases.len() {
            for (op, l) in self.holdouts_of(s) {
                for r in 0..self.cfg.runs_per_node {
                    htasks.push((s, op, l, r));
                }
            }
        }
        let hruns = self.run_all(&htasks, "rate database holdout")?;
        let mut vrows = Vec::new();
        for chunk in hruns.chunks(self.cfg.runs_per_node as usize) {
            let first = &chunk[0];
            for (j, loc) in self.locations.iter().enumerate() {
                let agreeing: Vec<f64> = chunk.iter().filter(|r| r.label_agrees).map(|r| r.rates[j].1).collect();
                let direct = (!agreeing.is_empty()).then(|| agreeing.iter().sum::<f64>() / agreeing.len() as f64);
                let point = OperatingPoint::new(first.point[0], first.point[1], first.point[2]);
                let looked = db
                    .rate(&first.label, loc, &point, OutsidePolicy::Refuse)
                    .map_err(|e| StageError::item("operating_point_validation", e))?;
                let (interpolated, reason) = match looked {
                    Ok(r) => (Some(r.rate_per_h), None),
                    Err(u) => (None, Some(u.to_string())),
                };
                let status = match (&reason, direct) {
                    (Some(r), _) => r.clone(),
                    (None, None) => "label_absent".to_string(),
                    (None, Some(_)) => "ok".to_string(),
                };
                vrows.push(ValidationRow {
                    label: first.label.clone(),
                    location: loc.clone(),
                    point: first.point,
                    runs: chunk.len(),
                    runs_agreeing: agreeing.len(),
                    direct,
                    interpolated,
                    status,
                });
            }
        }
        let worst = vrows
            .iter()
            .filter_map(|r| r.ratio())
            .map(|x| x.max(1.0 / x))
            .fold(None, |m: Option<f64>, x| Some(m.map_or(x, |m| m.max(x))));
        if let Some(w) = worst {
            tracing::info!(worst_factor = w, points = vrows.len(), "rate database: interpolation at held-out points");
        }
        let table = validation_table();
        let mut w = ctx.writer("operating_point_validation", table.schema(), &[])?;
        w.write(&[], &table.batch(&vrows)?)?;
        ctx.commit(w)?;
        Ok(())
    }
}
