//! The `study` stage: a design of experiments over named parameters of a string or scenario file,
//! each design point run through the twin and the fatigue assessment, a response surface fitted per
//! response, and its optimum inside the design's bounds.
//!
//! For every point the stage patches the base string TOML (or, for paths starting `scenario.`, the
//! chosen scenario), builds the string, simulates one run with the `simulate` stage's code path
//! and assesses the monitored locations ([`crate::study::run_point`]; the patching is
//! [`crate::study::StudyBase::patched`]). Points run in parallel; results are kept in design order, so the bytes do not
//! depend on the thread count. Writes `doe_points`, `doe_responses`, `doe_model` and
//! `<out>/figures/study_<response>.{png,svg}`. See docs/studies.md.

use std::path::{Path, PathBuf};

use arrow_schema::DataType;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::fatigue::LocationSet;
use super::io::{Table, write_atomic};
use crate::dataset::units::{field, plain_field};
use crate::doe::{
    ContourPlot, Design, DesignSpec, Factor, Goal, ModelSpec, Monomial, Optimum, ResponseSurface, optimise, to_natural,
};
use crate::fatigue::{Location, TailRule};
use crate::physics::StringSpec;
use crate::pipeline::{PipelineError, Stage, StageContext, StageError, StageInput, StageSpec};
use crate::scenario::{RunTiming, ScenarioSet, ScenarioSpec, named_interface};
use crate::study::{PointRun, StudyBase, StudyError, StudySim, run_point};
pub use crate::study::{ResponseKind, Transform, glob_match, patch_value};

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

/// Checks a study's durations and rates like `simulate` does, naming the key.
pub(crate) fn check_sim(spec: &StageSpec, sim: &StudySim) -> Result<(), PipelineError> {
    super::simulate::check_timing(spec, &sim.options.timing)
}

/// Reads the string file as TOML and picks `scenario` from the scenario set.
pub(crate) fn read_base(
    spec: &StageSpec,
    string: &Path,
    scenarios: &Path,
    scenario: &str,
) -> Result<StudyBase, PipelineError> {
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
        spec.problem(&["scenario"], format!("no scenario `{scenario}` in `{}`; it has {names:?}", scenarios.display()))
    })?;
    Ok(StudyBase { string: value, scenario: sc })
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
        check_sim(spec, &sim)?;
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
        let base = read_base(spec, &files[0], &files[1], &cfg.scenario)?;
        let mut set = LocationSet::from_path(&files[2])?;
        if let Some(tail) = cfg.tail {
            set = set.with_tail(tail).map_err(|(k, m)| spec.problem(&["tail"], format!("{k:?}: {m}")))?;
        }
        let (base_string, _) = base.patched(&[]).map_err(|e| spec.problem(&["string"], e.to_string()))?;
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

    fn point_specs(&self, p: usize) -> Result<(StringSpec, ScenarioSpec), StudyError> {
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
        self.cfg.responses.iter().map(|r| r.kind.measure(run, &r.locations)).collect()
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
        let runs: Vec<Result<PointResult, StudyError>> = (0..n)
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
            let r = r.map_err(|e| StageError::item(format!("study point {p} ({:?})", self.natural(p)), e))?;
            for ((v, loc), rc) in r.0.iter().zip(&self.cfg.responses) {
                if !v.is_finite() {
                    let e = StudyError::NonFinite { response: rc.name.clone(), value: *v, location: loc.clone() };
                    return Err(StageError::item(format!("study point {p}"), e));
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
                    let value = r.0[j].0;
                    rc.transform.forward(value).ok_or_else(|| StudyError::Log10 {
                        response: rc.name.clone(),
                        value,
                        point: p,
                    })
                })
                .collect::<Result<_, _>>()?;
            let fit = ResponseSurface::fit(&self.terms, &self.design.points, &y)
                .map_err(|e| StageError::item(format!("response `{}`", rc.name), e))?;
            let best = optimise(&fit, &bounds, rc.goal);
            let worst = optimise(&fit, &bounds, rc.goal.opposite());
            tracing::info!(
                response = %rc.name, r2 = fit.stats.r2, adj_r2 = fit.stats.adj_r2, pred_r2 = ?fit.stats.pred_r2,
                optimum = ?to_natural(&self.cfg.factors, &best.x), best = rc.transform.inverse(best.value),
                worst = rc.transform.inverse(worst.value), "study model"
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
                    kind: rc.kind.name(),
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
            let best = rc.transform.inverse(m.best.value);
            let worst = rc.transform.inverse(m.worst.value);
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
                t.inverse(m.fit.predict(&c))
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
