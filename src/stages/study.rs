//! The `study` stage: a design of experiments over named parameters of a string or scenario file,
//! each design point run through the twin and the fatigue assessment, a response surface fitted per
//! response, and its optimum inside the design's bounds.
//!
//! For every point the stage patches the base string TOML (or, for paths starting `scenario.`, the
//! chosen scenario), builds the string, simulates one run with the `simulate` stage's code path
//! ([`simulate_run`]) and assesses the monitored locations with the `fatigue` stage's
//! ([`run_series`]). Points run in parallel; results are kept in design order, so the bytes do not
//! depend on the thread count. Writes `doe_points`, `doe_responses`, `doe_model` and
//! `<out>/figures/study_<response>.{png,svg}`. See docs/studies.md.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use arrow::datatypes::DataType;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::fatigue::{LocationSet, run_series, setting_error};
use super::io::{Table, write_atomic};
use crate::dataset::units::{field, plain_field};
use crate::doe::{
    ContourPlot, Design, DesignSpec, Factor, Goal, ModelSpec, Monomial, Optimum, ResponseSurface, optimise, to_natural,
};
use crate::fatigue::{Location, RunResult, TailRule};
use crate::physics::StringSpec;
use crate::pipeline::{PipelineError, Stage, StageContext, StageError, StageInput, StageSpec};
use crate::scenario::{
    ChannelNoise, RunData, RunOptions, RunTiming, ScenarioSet, ScenarioSpec, TwinSettings, named_interface,
    simulate_run,
};

/// What a response measures at one design point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ResponseKind {
    /// Largest Miner damage rate (1/h) over the matching locations.
    MaxDamageRate,
    /// Largest RMS resultant bending moment √(mean(M_x² + M_y²)) (N·m) over the matching locations.
    RmsBendingMoment,
}

impl ResponseKind {
    fn unit(self) -> &'static str {
        match self {
            ResponseKind::MaxDamageRate => "1/h",
            ResponseKind::RmsBendingMoment => "N*m",
        }
    }
}

/// Transform applied to a response before fitting (predictions are transformed back).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Transform {
    /// Fit the response itself.
    #[default]
    None,
    /// Fit log10 of the response (needs positive values); damage varies over decades.
    Log10,
}

/// One `[[stages.study.responses]]` entry.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResponseConfig {
    /// Name (the `response` column; also names the figure).
    pub name: String,
    /// What is measured.
    pub kind: ResponseKind,
    /// Glob (`*`, `?`) over the location names of the location file, e.g. `collar_connection*`.
    pub locations: String,
    /// Minimise (default) or maximise.
    #[serde(default)]
    pub goal: Goal,
    /// Transform before fitting. Default none.
    #[serde(default)]
    pub transform: Transform,
}

/// The `[stages.study]` table.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyConfig {
    /// Base string definition (datasets/strings/*.toml).
    pub string: PathBuf,
    /// Scenario set (datasets/scenarios/*.toml).
    pub scenarios: PathBuf,
    /// Name of the scenario of that set every point runs.
    pub scenario: String,
    /// Which seeded sample of the scenario (the same for every point: common random numbers). Default 0.
    #[serde(default)]
    pub run_index: u64,
    /// Location file (datasets/locations/*.toml).
    pub locations: PathBuf,
    /// Recorded duration per point (s, > 0).
    pub duration_s: f64,
    /// Discarded start transient (s, ≥ 0). Default 1.
    #[serde(default = "super::simulate::default_warmup")]
    pub warmup_s: f64,
    /// Output sample rate (Hz, > 0). Default 1000.
    #[serde(default = "super::simulate::default_rate")]
    pub sample_rate_hz: f64,
    /// Seed of the scenario sample and of a Latin hypercube (default: the pipeline seed).
    #[serde(default)]
    pub seed: Option<u64>,
    /// Divergence guard (J), as in `simulate`.
    #[serde(default)]
    pub max_energy_j: Option<f64>,
    /// Factors: `name` is a dotted path into the string TOML (`stabilizers.0.distance_from_bit`) or,
    /// prefixed `scenario.`, into the scenario (`scenario.rpm` sets min = max).
    pub factors: Vec<Factor>,
    /// Design type.
    pub design: DesignSpec,
    /// Model terms: `"quadratic"` (default), `"linear"`, `"interaction"`, `"cubic"` or a list of
    /// monomials in x1..xk (coded units, factor order).
    #[serde(default)]
    pub model: ModelSpec,
    /// Responses.
    pub responses: Vec<ResponseConfig>,
    /// Overrides the S–N tail rule of every location (`cutoff`, `haibach`, `extrapolate`). Damage
    /// below the endurance limit is what separates designs whose stresses all stay below it; the
    /// thesis's Code_Aster Basquin damage (§5.3.2) has no endurance limit, i.e. `extrapolate`.
    #[serde(default)]
    pub tail: Option<TailRule>,
    /// Write contour figures. Default true.
    #[serde(default = "default_true")]
    pub figures: bool,
}

fn default_true() -> bool {
    true
}

/// Matches `name` against a glob with `*` (any run) and `?` (one character).
pub fn glob_match(glob: &str, name: &str) -> bool {
    fn go(g: &[char], n: &[char]) -> bool {
        match (g.first(), n.first()) {
            (None, None) => true,
            (Some('*'), _) => go(&g[1..], n) || (!n.is_empty() && go(g, &n[1..])),
            (Some('?'), Some(_)) => go(&g[1..], &n[1..]),
            (Some(a), Some(b)) if a == b => go(&g[1..], &n[1..]),
            _ => false,
        }
    }
    let g: Vec<char> = glob.chars().collect();
    let n: Vec<char> = name.chars().collect();
    go(&g, &n)
}

/// Sets the value at a dotted `path` (table keys, array indices) of `root`. A target that is a
/// `{ min, max }` range table gets both ends set; an integer target needs an integral value; a
/// missing last key of an existing table is inserted.
pub fn patch_value(root: &mut toml::Value, path: &str, value: &toml::Value) -> Result<(), String> {
    let segs: Vec<&str> = path.split('.').collect();
    let mut cur = root;
    let mut walked = String::new();
    for (depth, seg) in segs.iter().copied().enumerate() {
        // A missing last key of a table is added (e.g. an optional `fluid.constant_damping_ratio`);
        // the typed deserialisation afterwards rejects unknown keys, so a typo still fails.
        if depth + 1 == segs.len()
            && let toml::Value::Table(t) = cur
            && !t.contains_key(seg)
        {
            t.insert(seg.to_string(), value.clone());
            return Ok(());
        }
        let here = if walked.is_empty() { "the file".to_string() } else { format!("`{walked}`") };
        cur = match cur {
            toml::Value::Table(t) => {
                let keys: Vec<&String> = t.keys().collect();
                let msg = format!("no key `{seg}` in {here} (keys: {keys:?})");
                t.get_mut(seg).ok_or(msg)?
            }
            toml::Value::Array(a) => {
                let n = a.len();
                let i: usize =
                    seg.parse().map_err(|_| format!("{here} is an array: expected an index 0..{n}, got `{seg}`"))?;
                a.get_mut(i).ok_or_else(|| format!("index {i} out of range: {here} has {n} entries"))?
            }
            _ => return Err(format!("{here} is a value, not a table or array; cannot descend into `{seg}`")),
        };
        if !walked.is_empty() {
            walked.push('.');
        }
        walked.push_str(seg);
    }
    if let toml::Value::Table(t) = cur
        && t.contains_key("min")
        && t.contains_key("max")
    {
        let v = coerce(&t["min"], value, path)?;
        t.insert("min".into(), v.clone());
        t.insert("max".into(), v);
        return Ok(());
    }
    *cur = coerce(cur, value, path)?;
    Ok(())
}

fn coerce(existing: &toml::Value, value: &toml::Value, path: &str) -> Result<toml::Value, String> {
    match (existing, value) {
        (toml::Value::Integer(_), toml::Value::Float(f)) => {
            if f.fract() == 0.0 && f.is_finite() {
                Ok(toml::Value::Integer(*f as i64))
            } else {
                Err(format!("`{path}` is an integer parameter; got {f}"))
            }
        }
        (toml::Value::Float(_), toml::Value::Integer(i)) => Ok(toml::Value::Float(*i as f64)),
        (toml::Value::Table(_) | toml::Value::Array(_), _) => {
            Err(format!("`{path}` is a table or array; name one of its values"))
        }
        _ => Ok(value.clone()),
    }
}

/// The base files of a study: the string TOML as a value, the scenario, the locations.
pub(crate) struct StudyBase {
    pub(crate) string: toml::Value,
    pub(crate) scenario: ScenarioSpec,
}

/// Simulation settings shared by the study stages: every design point runs the same seeded
/// scenario sample (common random numbers) with these options.
#[derive(Debug, Clone)]
pub(crate) struct StudySim {
    pub(crate) options: RunOptions,
    pub(crate) seed: u64,
    pub(crate) run_index: u64,
}

impl StudySim {
    /// Noise-free runs with the default twin settings.
    pub(crate) fn new(timing: RunTiming, max_energy_j: Option<f64>, seed: u64, run_index: u64) -> Self {
        let options = RunOptions {
            timing,
            max_energy_j,
            sensor_noise: ChannelNoise::default(),
            settings: TwinSettings::default(),
            metric_settings: Default::default(),
            label_thresholds: Default::default(),
        };
        StudySim { options, seed, run_index }
    }

    /// Checks durations and rates like `simulate` does, naming the key.
    pub(crate) fn check(&self, spec: &StageSpec) -> Result<(), PipelineError> {
        super::simulate::check_timing(spec, &self.options.timing)
    }
}

impl StudyBase {
    /// Reads the string file as TOML and picks `scenario` from the scenario set.
    pub(crate) fn read(
        spec: &StageSpec,
        string: &Path,
        scenarios: &Path,
        scenario: &str,
    ) -> Result<Self, PipelineError> {
        let text = std::fs::read_to_string(string)
            .map_err(|e| spec.problem(&["string"], format!("cannot read `{}`: {e}", string.display())))?;
        let value: toml::Value = toml::from_str(&text)
            .map_err(|e| spec.problem(&["string"], format!("invalid TOML in `{}`: {e}", string.display())))?;
        let text = std::fs::read_to_string(scenarios)
            .map_err(|e| spec.problem(&["scenarios"], format!("cannot read `{}`: {e}", scenarios.display())))?;
        let set: ScenarioSet = toml::from_str(&text)
            .map_err(|e| spec.problem(&["scenarios"], format!("invalid file `{}`: {e}", scenarios.display())))?;
        set.check().map_err(|e| spec.problem(&["scenarios"], format!("`{}`: {e}", scenarios.display())))?;
        let sc = set.get(scenario).cloned().ok_or_else(|| {
            let names: Vec<&str> = set.scenarios.iter().map(|s| s.name.as_str()).collect();
            spec.problem(
                &["scenario"],
                format!("no scenario `{scenario}` in `{}`; it has {names:?}", scenarios.display()),
            )
        })?;
        Ok(StudyBase { string: value, scenario: sc })
    }

    /// The string spec and scenario with `patches` (path, value) applied.
    pub(crate) fn patched(&self, patches: &[(String, toml::Value)]) -> Result<(StringSpec, ScenarioSpec), String> {
        let mut string = self.string.clone();
        let mut scenario = toml::Value::try_from(&self.scenario).map_err(|e| format!("scenario to TOML: {e}"))?;
        for (path, v) in patches {
            match path.strip_prefix("scenario.") {
                Some(p) => patch_value(&mut scenario, p, v).map_err(|e| format!("`{path}`: {e}"))?,
                None => {
                    let p = path.strip_prefix("string.").unwrap_or(path);
                    patch_value(&mut string, p, v).map_err(|e| format!("`{path}`: {e}"))?
                }
            }
        }
        let sspec: StringSpec = string.try_into().map_err(|e| format!("patched string: {e}"))?;
        sspec.build().map_err(|e| format!("patched string does not build: {e}"))?;
        let sc: ScenarioSpec = scenario.try_into().map_err(|e| format!("patched scenario: {e}"))?;
        sc.check().map_err(|e| format!("patched scenario: {e}"))?;
        Ok((sspec, sc))
    }
}

/// One simulated and assessed point.
pub(crate) struct PointRun {
    pub(crate) data: RunData,
    /// Fatigue results by location name (locations that exist on the patched string).
    pub(crate) fatigue: BTreeMap<String, RunResult>,
    /// Location names in request order (parallel to `data.loads`).
    pub(crate) names: Vec<String>,
}

/// Simulates `scenario` on `string` once and assesses `locations` (name, optional fatigue location).
pub(crate) fn run_point(
    string: &StringSpec,
    scenario: &ScenarioSpec,
    sim: &StudySim,
    locations: &[(String, Option<&Location>)],
    what: &str,
) -> Result<PointRun, String> {
    let built = string.build().map_err(|e| e.to_string())?;
    let mut names = Vec::new();
    let mut interfaces = Vec::new();
    for (name, _) in locations {
        let i = named_interface(&built, name)
            .ok_or_else(|| format!("location `{name}` is not on string `{}`", string.name))?;
        names.push(name.clone());
        interfaces.push(i);
    }
    let sample = scenario.sample(sim.seed, sim.run_index).map_err(|e| e.to_string())?;
    let data = simulate_run(string, &sample, &sim.options, &interfaces)?;
    let mut fatigue = BTreeMap::new();
    for ((name, loc), loads) in locations.iter().zip(&data.loads) {
        let Some(loc) = loc else { continue };
        let n = loads.len();
        let t: Vec<f64> = data.downhole.t.iter().copied().take(n).collect();
        let cols: [Vec<f64>; 6] = [
            loads.iter().map(|l| l.bending_xz).collect(),
            loads.iter().map(|l| l.bending_yz).collect(),
            loads.iter().map(|l| l.shear_x).collect(),
            loads.iter().map(|l| l.shear_y).collect(),
            loads.iter().map(|l| l.axial).collect(),
            loads.iter().map(|l| l.torque).collect(),
        ];
        let r = run_series(loc, what, t, &cols, what).map_err(|e| e.to_string())?;
        fatigue.insert(name.clone(), r);
    }
    Ok(PointRun { data, fatigue, names })
}

/// √(mean(M_x² + M_y²)) of a load series (N·m).
pub(crate) fn rms_bending(loads: &[crate::physics::InterfaceLoads]) -> f64 {
    if loads.is_empty() {
        return f64::NAN;
    }
    (loads.iter().map(|l| l.bending_xz * l.bending_xz + l.bending_yz * l.bending_yz).sum::<f64>() / loads.len() as f64)
        .sqrt()
}

/// The stage.
pub struct StudyStage {
    cfg: StudyConfig,
    seed: u64,
    base: StudyBase,
    sim: StudySim,
    set: LocationSet,
    design: Design,
    terms: Vec<Monomial>,
    /// Location names any response needs, sorted.
    needed: Vec<String>,
    files: [PathBuf; 3],
}

impl StudyStage {
    /// Factory for the registry: checks the configuration, the files, and that every design point
    /// gives a string that builds.
    pub fn factory(spec: &StageSpec) -> Result<Box<dyn Stage>, PipelineError> {
        let cfg: StudyConfig = spec.config()?;
        let seed = cfg.seed.unwrap_or(spec.meta.seed);
        let files = [
            spec.input_file(&["string"], &cfg.string)?,
            spec.input_file(&["scenarios"], &cfg.scenarios)?,
            spec.input_file(&["locations"], &cfg.locations)?,
        ];
        let timing =
            RunTiming { duration_s: cfg.duration_s, warmup_s: cfg.warmup_s, sample_rate_hz: cfg.sample_rate_hz };
        let sim = StudySim::new(timing, cfg.max_energy_j, seed, cfg.run_index);
        sim.check(spec)?;
        if cfg.factors.is_empty() {
            return Err(
                spec.problem(&["factors"], "list at least one factor ([[stages.<name>.factors]] name/low/high)")
            );
        }
        for (i, f) in cfg.factors.iter().enumerate() {
            f.check().map_err(|e| spec.problem(&["factors"], format!("factor {i}: {e}")))?;
        }
        let names: Vec<String> = cfg.factors.iter().map(|f| f.name.clone()).collect();
        if let Some(d) = names.iter().enumerate().find(|(i, n)| names[..*i].contains(n)) {
            return Err(spec.problem(&["factors"], format!("factor `{}` is listed twice", d.1)));
        }
        let design = cfg.design.generate(names.len(), seed).map_err(|e| spec.problem(&["design"], e.to_string()))?;
        let terms = cfg.model.terms(&names).map_err(|e| spec.problem(&["model"], e.to_string()))?;
        if cfg.responses.is_empty() {
            return Err(spec.problem(&["responses"], "list at least one response ([[stages.<name>.responses]])"));
        }
        let base = StudyBase::read(spec, &files[0], &files[1], &cfg.scenario)?;
        let mut set = LocationSet::from_path(&files[2])?;
        if let Some(tail) = cfg.tail {
            for loc in set.locations.values_mut() {
                let mut c = loc.config.clone();
                c.tail = Some(tail);
                *loc = Location::new(&loc.name, c).map_err(|e| {
                    let (k, m) = setting_error(e);
                    spec.problem(&["tail"], format!("{k:?}: {m}"))
                })?;
            }
        }
        let (base_string, _) = base.patched(&[]).map_err(|e| spec.problem(&["string"], e))?;
        let built = base_string.build().map_err(|e| spec.problem(&["string"], e.to_string()))?;
        let mut needed = Vec::new();
        for (i, r) in cfg.responses.iter().enumerate() {
            if cfg.responses[..i].iter().any(|o| o.name == r.name) {
                return Err(spec.problem(&["responses"], format!("response `{}` is listed twice", r.name)));
            }
            let matched: Vec<&String> = set
                .locations
                .keys()
                .filter(|n| glob_match(&r.locations, n) && named_interface(&built, n).is_some())
                .collect();
            if matched.is_empty() {
                return Err(spec.problem(
                    &["responses"],
                    format!(
                        "response `{}`: `{}` matches no location that is both in {} ({:?}) and on string `{}`",
                        r.name,
                        r.locations,
                        files[2].display(),
                        set.locations.keys().collect::<Vec<_>>(),
                        base_string.name
                    ),
                ));
            }
            needed.extend(matched.into_iter().cloned());
        }
        needed.sort();
        needed.dedup();
        let stage = StudyStage { cfg, seed, base, sim, set, design, terms, needed, files };
        for p in 0..stage.design.len() {
            stage.point_specs(p).map_err(|e| spec.problem(&["factors"], format!("design point {p}: {e}")))?;
        }
        Ok(Box::new(stage))
    }

    fn natural(&self, p: usize) -> Vec<f64> {
        to_natural(&self.cfg.factors, &self.design.points[p])
    }

    fn point_specs(&self, p: usize) -> Result<(StringSpec, ScenarioSpec), String> {
        let patches: Vec<(String, toml::Value)> = self
            .cfg
            .factors
            .iter()
            .zip(self.natural(p))
            .map(|(f, v)| (f.name.clone(), toml::Value::Float(v)))
            .collect();
        self.base.patched(&patches)
    }

    /// Responses of one point: value and the location that gave it, per configured response.
    fn responses(&self, run: &PointRun) -> Vec<(f64, String)> {
        self.cfg
            .responses
            .iter()
            .map(|r| {
                let mut best = (f64::NEG_INFINITY, String::new());
                for (name, loads) in run.names.iter().zip(&run.data.loads) {
                    if !glob_match(&r.locations, name) {
                        continue;
                    }
                    let v = match r.kind {
                        ResponseKind::MaxDamageRate => {
                            run.fatigue.get(name).map(|f| f.damage_per_h()).unwrap_or(f64::NAN)
                        }
                        ResponseKind::RmsBendingMoment => rms_bending(loads),
                    };
                    if v > best.0 {
                        best = (v, name.clone());
                    }
                }
                best
            })
            .collect()
    }
}

/// Per point: (response value, location) per response, and the measured label.
type PointResult = (Vec<(f64, String)>, String);

/// The fitted model of one response and what is reported about it.
struct ResponseModel {
    fit: ResponseSurface,
    best: Optimum,
    worst: Optimum,
    bounds: Vec<(f64, f64)>,
}

fn untransform(t: Transform, v: f64) -> f64 {
    match t {
        Transform::None => v,
        Transform::Log10 => 10f64.powf(v),
    }
}

/// One row of `doe_points`: one factor at one design point.
struct PointRow<'a> {
    point: u32,
    point_kind: &'a str,
    design: &'a str,
    factor_index: u32,
    factor: &'a str,
    coded: f64,
    natural: f64,
}

/// The `doe_points` columns, one row per design point and factor.
fn points_table<'a>() -> Table<[PointRow<'a>]> {
    Table::<[PointRow<'a>]>::new()
        .add_u32(plain_field("point", DataType::UInt32, "design point index (run order)"), |r| r.point)
        .add_str(plain_field("point_kind", DataType::Utf8, "grid, factorial, axial, edge, centre or sample"), |r| {
            r.point_kind
        })
        .add_str(plain_field("design", DataType::Utf8, "design type"), |r| r.design)
        .add_u32(
            plain_field("factor_index", DataType::UInt32, "1-based factor index i (x_i of the model terms)"),
            |r| r.factor_index,
        )
        .add_str(plain_field("factor", DataType::Utf8, "factor name: dotted parameter path"), |r| r.factor)
        .add_f64(plain_field("coded", DataType::Float64, "coded level (-1 = low, +1 = high)"), |r| r.coded)
        .add_f64(plain_field("natural", DataType::Float64, "natural value, in the SI unit of the parameter"), |r| {
            r.natural
        })
}

/// One row of `doe_responses`: one response at one design point.
struct ResponseRow<'a> {
    point: u32,
    response: &'a str,
    kind: &'static str,
    unit: &'static str,
    value: f64,
    location: &'a str,
    label: &'a str,
}

/// The `doe_responses` columns, one row per design point and response.
fn responses_table<'a>() -> Table<[ResponseRow<'a>]> {
    Table::<[ResponseRow<'a>]>::new()
        .add_u32(plain_field("point", DataType::UInt32, "design point index"), |r| r.point)
        .add_str(plain_field("response", DataType::Utf8, "response name"), |r| r.response)
        .add_str(plain_field("kind", DataType::Utf8, "max_damage_rate or rms_bending_moment"), |r| r.kind)
        .add_str(plain_field("unit", DataType::Utf8, "unit of value: 1/h (damage rate) or N*m"), |r| r.unit)
        .add_f64(plain_field("value", DataType::Float64, "response value (max over the matching locations)"), |r| {
            r.value
        })
        .add_str(plain_field("location", DataType::Utf8, "location that gave the maximum"), |r| r.location)
        .add_str(plain_field("label", DataType::Utf8, "vibration label measured from the run's downhole truth"), |r| {
            r.label
        })
}

/// One row of `doe_model`; a value not set is null.
#[derive(Default)]
struct ModelRow {
    response: String,
    section: &'static str,
    name: String,
    value: Option<f64>,
    coded: Option<f64>,
    std_error: Option<f64>,
    df: Option<i64>,
    sum_sq: Option<f64>,
    mean_sq: Option<f64>,
    f_value: Option<f64>,
    p_value: Option<f64>,
}

impl ModelRow {
    /// A row of `response` in `section` with every value null.
    fn new(response: &str, section: &'static str, name: impl Into<String>) -> Self {
        ModelRow { response: response.to_string(), section, name: name.into(), ..Default::default() }
    }
}

/// `x` where it is finite, else null.
fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// The `doe_model` columns (shared with the docs).
fn model_table() -> Table<[ModelRow]> {
    let f = |n: &str, d: &str| field(n, DataType::Float64, true, None, d);
    Table::<[ModelRow]>::new()
        .add_str(plain_field("response", DataType::Utf8, "response name"), |r| &r.response)
        .add_str(plain_field("section", DataType::Utf8, "coefficient, anova, statistic, optimum or worst"), |r| {
            r.section
        })
        .add_str(
            plain_field("name", DataType::Utf8, "term (x1..xk, coded), ANOVA source, statistic or factor name"),
            |r| &r.name,
        )
        .add_opt_f64(
            f("value", "coefficient; statistic value; optimum natural value (row `response`: predicted response)"),
            |r| r.value,
        )
        .add_opt_f64(f("coded", "optimum/worst rows: coded factor level"), |r| r.coded)
        .add_opt_f64(f("std_error", "coefficient standard error"), |r| r.std_error)
        .add_opt_i64(field("df", DataType::Int64, true, None, "ANOVA degrees of freedom"), |r| r.df)
        .add_opt_f64(
            f("sum_sq", "ANOVA sum of squares (partial SS for terms), in (transformed response units)^2"),
            |r| r.sum_sq,
        )
        .add_opt_f64(f("mean_sq", "ANOVA mean square"), |r| r.mean_sq)
        .add_opt_f64(f("f_value", "ANOVA F statistic"), |r| r.f_value)
        .add_opt_f64(f("p_value", "upper-tail p-value (coefficient: t test = partial F)"), |r| r.p_value)
}

impl Stage for StudyStage {
    fn name(&self) -> &str {
        "study"
    }
    fn inputs(&self) -> Vec<StageInput> {
        self.files.iter().map(|f| StageInput::File(f.clone())).collect()
    }
    fn outputs(&self) -> Vec<String> {
        ["doe_points", "doe_responses", "doe_model"].iter().map(|s| s.to_string()).collect()
    }
    fn config(&self) -> serde_json::Value {
        let mut v = serde_json::to_value(&self.cfg).unwrap_or_default();
        v["seed"] = serde_json::json!(self.seed);
        v
    }
    fn run(&self, ctx: &mut StageContext) -> Result<(), StageError> {
        let n = self.design.len();
        let locs: Vec<(String, Option<&Location>)> =
            self.needed.iter().map(|name| (name.clone(), self.set.locations.get(name))).collect();
        let bar = crate::progress::bar(n as u64, "study");
        let runs: Vec<Result<PointResult, String>> = (0..n)
            .into_par_iter()
            .map(|p| {
                let (s, sc) = self.point_specs(p)?;
                let run = run_point(&s, &sc, &self.sim, &locs, &format!("study point {p}"))?;
                bar.inc(1);
                Ok((self.responses(&run), run.data.label.to_string()))
            })
            .collect();
        bar.finish_and_clear();
        let mut results = Vec::with_capacity(n);
        for (p, r) in runs.into_iter().enumerate() {
            let r = r.map_err(|e| format!("study point {p} ({:?}): {e}", self.natural(p)))?;
            for ((v, loc), rc) in r.0.iter().zip(&self.cfg.responses) {
                if !v.is_finite() {
                    return Err(format!("study point {p}: response `{}` is {v} at `{loc}`", rc.name).into());
                }
            }
            results.push(r);
        }
        let models = self.fit_models(&results)?;
        self.write(ctx, &results, &models)?;
        if self.cfg.figures {
            self.figures(ctx, &results, &models)?;
        }
        Ok(())
    }
}

impl StudyStage {
    fn fit_models(&self, results: &[PointResult]) -> Result<Vec<ResponseModel>, StageError> {
        let k = self.cfg.factors.len();
        let bounds = self.design.coded_bounds(k);
        let mut out = Vec::new();
        for (j, rc) in self.cfg.responses.iter().enumerate() {
            let y: Vec<f64> = results
                .iter()
                .enumerate()
                .map(|(p, r)| {
                    let v = r.0[j].0;
                    match rc.transform {
                        Transform::None => Ok(v),
                        Transform::Log10 if v > 0.0 => Ok(v.log10()),
                        Transform::Log10 => Err(format!(
                            "response `{}` = {v} at point {p}: log10 needs positive values; use transform = \"none\"",
                            rc.name
                        )),
                    }
                })
                .collect::<Result<_, _>>()?;
            let fit = ResponseSurface::fit(&self.terms, &self.design.points, &y)
                .map_err(|e| format!("response `{}`: {e}", rc.name))?;
            let best = optimise(&fit, &bounds, rc.goal);
            let worst = optimise(&fit, &bounds, rc.goal.opposite());
            tracing::info!(
                response = %rc.name, r2 = fit.stats.r2, adj_r2 = fit.stats.adj_r2, pred_r2 = ?fit.stats.pred_r2,
                optimum = ?to_natural(&self.cfg.factors, &best.x), best = untransform(rc.transform, best.value),
                worst = untransform(rc.transform, worst.value), "study model"
            );
            out.push(ResponseModel { fit, best, worst, bounds: bounds.clone() });
        }
        Ok(out)
    }

    fn write(
        &self,
        ctx: &mut StageContext,
        results: &[PointResult],
        models: &[ResponseModel],
    ) -> Result<(), StageError> {
        let k = self.cfg.factors.len();
        let n = self.design.len();
        let design_name = self.cfg.design.name();
        let mut points: Vec<PointRow> = Vec::with_capacity(n * k);
        for p in 0..n {
            let nat = self.natural(p);
            for (i, f) in self.cfg.factors.iter().enumerate() {
                points.push(PointRow {
                    point: p as u32,
                    point_kind: self.design.kinds[p].name(),
                    design: design_name,
                    factor_index: i as u32 + 1,
                    factor: &f.name,
                    coded: self.design.points[p][i],
                    natural: nat[i],
                });
            }
        }
        let table = points_table();
        let mut w = ctx.writer("doe_points", table.schema(), &[])?;
        w.write(&[], &table.batch(&points)?)?;
        ctx.commit(w)?;

        let mut responses: Vec<ResponseRow> = Vec::new();
        for (p, (vals, label)) in results.iter().enumerate() {
            for ((v, loc), rc) in vals.iter().zip(&self.cfg.responses) {
                responses.push(ResponseRow {
                    point: p as u32,
                    response: &rc.name,
                    kind: match rc.kind {
                        ResponseKind::MaxDamageRate => "max_damage_rate",
                        ResponseKind::RmsBendingMoment => "rms_bending_moment",
                    },
                    unit: rc.kind.unit(),
                    value: *v,
                    location: loc,
                    label,
                });
            }
        }
        let table = responses_table();
        let mut w = ctx.writer("doe_responses", table.schema(), &[])?;
        w.write(&[], &table.batch(&responses)?)?;
        ctx.commit(w)?;

        let mut rows: Vec<ModelRow> = Vec::new();
        for (j, (rc, m)) in self.cfg.responses.iter().zip(models).enumerate() {
            let name = rc.name.as_str();
            let fit = &m.fit;
            for (t, ((b, se), pv)) in
                fit.terms.iter().zip(fit.coefficients.iter().zip(&fit.std_errors).zip(&fit.p_values))
            {
                rows.push(ModelRow {
                    value: finite(*b),
                    std_error: finite(*se),
                    p_value: *pv,
                    ..ModelRow::new(name, "coefficient", t.to_string())
                });
            }
            for a in &fit.anova {
                rows.push(ModelRow {
                    df: Some(a.df as i64),
                    sum_sq: finite(a.sum_sq),
                    mean_sq: finite(a.mean_sq),
                    f_value: a.f,
                    p_value: a.p,
                    ..ModelRow::new(name, "anova", a.source.clone())
                });
            }
            let s = fit.stats;
            let observed: Vec<f64> = results.iter().map(|r| r.0[j].0).collect();
            let (omin, omax) =
                observed.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(*v), b.max(*v)));
            let best = untransform(rc.transform, m.best.value);
            let worst = untransform(rc.transform, m.worst.value);
            let (lo, hi) = if best <= worst { (best, worst) } else { (worst, best) };
            for (stat, v) in [
                ("n_runs", s.n as f64),
                ("n_terms", s.p as f64),
                ("r2", s.r2),
                ("adj_r2", s.adj_r2),
                ("pred_r2", s.pred_r2.unwrap_or(f64::NAN)),
                ("press", s.press.unwrap_or(f64::NAN)),
                ("rmse", s.mse.sqrt()),
                ("observed_min", omin),
                ("observed_max", omax),
                ("observed_max_min_ratio", omax / omin),
                ("predicted_best", best),
                ("predicted_worst", worst),
                ("predicted_max_min_ratio", hi / lo),
            ] {
                rows.push(ModelRow { value: finite(v), ..ModelRow::new(name, "statistic", stat) });
            }
            for (section, o, v) in [("optimum", &m.best, best), ("worst", &m.worst, worst)] {
                let nat = to_natural(&self.cfg.factors, &o.x);
                for (i, f) in self.cfg.factors.iter().enumerate() {
                    rows.push(ModelRow {
                        value: finite(nat[i]),
                        coded: finite(o.x[i]),
                        ..ModelRow::new(name, section, f.name.clone())
                    });
                }
                rows.push(ModelRow { value: finite(v), ..ModelRow::new(name, section, "response") });
            }
        }
        let table = model_table();
        let mut w = ctx.writer("doe_model", table.schema(), &[])?;
        w.write(&[], &table.batch(&rows)?)?;
        ctx.commit(w)?;
        Ok(())
    }

    fn figures(
        &self,
        ctx: &mut StageContext,
        results: &[PointResult],
        models: &[ResponseModel],
    ) -> Result<(), StageError> {
        let _ = results;
        let k = self.cfg.factors.len();
        if k < 2 {
            return Ok(());
        }
        let dir = ctx.out().join("figures");
        let fs = &self.cfg.factors;
        for (rc, m) in self.cfg.responses.iter().zip(models) {
            let at = m.best.x.clone();
            let (b0, b1) = (m.bounds[0], m.bounds[1]);
            let t = rc.transform;
            let f = move |x: f64, y: f64| {
                let mut c = at.clone();
                c[0] = fs[0].coded(x);
                c[1] = fs[1].coded(y);
                untransform(t, m.fit.predict(&c))
            };
            let pts: Vec<(f64, f64)> =
                self.design.points.iter().map(|p| (fs[0].natural(p[0]), fs[1].natural(p[1]))).collect();
            let others = if k > 2 { ", other factors at the optimum" } else { "" };
            let plot = ContourPlot {
                title: format!("{} ({}), fitted, {}{others}", rc.name, rc.kind.unit(), rc.goal.name()),
                x_label: fs[0].name.clone(),
                y_label: fs[1].name.clone(),
                x_range: (fs[0].natural(b0.0), fs[0].natural(b0.1)),
                y_range: (fs[1].natural(b1.0), fs[1].natural(b1.1)),
                f: &f,
                points: pts,
                optimum: Some((fs[0].natural(m.best.x[0]), fs[1].natural(m.best.x[1]))),
                bands: 12,
            };
            write_atomic(&dir.join(format!("study_{}.png", rc.name)), &plot.png()?)?;
            write_atomic(&dir.join(format!("study_{}.svg", rc.name)), plot.svg()?.as_bytes())?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn globs() {
        assert!(glob_match("collar_connection*", "collar_connection_1"));
        assert!(glob_match("collar_connection_?", "collar_connection_5"));
        assert!(!glob_match("collar_connection_?", "collar_connection_10"));
        assert!(glob_match("*", "bit_sub"));
        assert!(!glob_match("collar*", "bit_sub"));
        assert!(glob_match("bit_sub", "bit_sub"));
    }

    #[test]
    fn patch_paths() {
        let mut v: toml::Value = toml::from_str(
            "[fluid]\ndensity = 1200.0\n[[stabilizers]]\ndistance_from_bit = 61.4\n[[stabilizers]]\ndistance_from_bit = 23.32\n[r]\nrpm = { min = 1.0, max = 2.0 }\nlobes = 3\n",
        )
        .unwrap();
        patch_value(&mut v, "stabilizers.1.distance_from_bit", &toml::Value::Float(14.0)).unwrap();
        assert_eq!(v["stabilizers"][1]["distance_from_bit"].as_float(), Some(14.0));
        patch_value(&mut v, "r.rpm", &toml::Value::Float(50.0)).unwrap();
        assert_eq!(v["r"]["rpm"]["min"].as_float(), Some(50.0));
        assert_eq!(v["r"]["rpm"]["max"].as_float(), Some(50.0));
        patch_value(&mut v, "fluid.density", &toml::Value::Integer(1000)).unwrap();
        assert_eq!(v["fluid"]["density"].as_float(), Some(1000.0));
        patch_value(&mut v, "r.lobes", &toml::Value::Float(4.0)).unwrap();
        assert_eq!(v["r"]["lobes"].as_integer(), Some(4));
        for (bad, why) in [
            ("stabilizers.2.distance_from_bit", "out of range"),
            ("stabilizers.x", "expected an index"),
            ("nope.x", "no key `nope`"),
            ("fluid.density.x", "not a table"),
            ("fluid", "table or array"),
        ] {
            let e = patch_value(&mut v, bad, &toml::Value::Float(1.0)).unwrap_err();
            assert!(e.contains(why), "{bad}: {e}");
        }
        assert!(patch_value(&mut v, "r.lobes", &toml::Value::Float(3.5)).unwrap_err().contains("integer"));
        patch_value(&mut v, "fluid.constant_damping_ratio", &toml::Value::Float(0.1)).unwrap();
        assert_eq!(v["fluid"]["constant_damping_ratio"].as_float(), Some(0.1));
    }
}
