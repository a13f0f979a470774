//! The `fatigue` stage: the stress-history database.
//!
//! Reads the `loads` dataset written by `simulate` (partitioned by `label`; columns `run_id`,
//! `t_s`, `location`, `bending_x_nm`, `bending_y_nm`, `shear_x_n`, `shear_y_n`, `axial_n`,
//! `torque_nm`; rows of one run and location in time order) and a location file
//! (`datasets/locations/*.toml`) saying, per monitored location, how loads become stresses and
//! which S–N curve, mean-stress method and tail rule apply. For every (label, run, location) it
//! computes the stress history, the equivalent stress, the rainflow cycles and the Miner damage,
//! and writes, partitioned by `label`:
//!
//! - `stress_history`: run_id, location, t_s, sigma_eq_pa, sigma_axial_pa, tau_pa;
//! - `cycles`: run_id, location, range_pa, mean_pa, count, start_t_s, end_t_s;
//! - `damage_rates`: one row per location, the mean damage rate over the label's runs;
//! - `run_damage`: the same per run.
//!
//! Each run is assessed on its own (runs are independent realisations; concatenating them would
//! invent cycles at the joins). See docs/stages/fatigue.md for every convention.
//!
//! The pieces that turn one history into cycles and damage ([`LocationSet`], [`Location`],
//! [`Assessment`], the schemas and batch builders) are public because `drilltwin fatigue --input`
//! runs the same code on a user's history.

use arrow::array::{ArrayRef, Float64Array, Int64Array, RecordBatch};
use arrow::datatypes::{DataType, Schema, SchemaRef};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::dataset::Dataset;
use crate::dataset::units::field;
use crate::dataset::units::{plain_field, si_field};
use crate::fatigue::{
    ClassGrid, CompressiveMean, CountingMode, Cycle, DamageModel, FatigueError, FibreLocation, FindleyParams,
    InfluenceMatrix, LoadHistory, MeanStress, MeanStressMethod, NominalStressRoute, PlaneShearAmplitude,
    RainflowMatrix, RainflowParams, Residue, ShigleyLoads, SnCurve, SnCurveSpec, StressConcentration, StressMeasure,
    StressUnit, TailRule, TransverseShear, TubeSection, count_classed, count_cycles_with, findley, shigley_combined,
    signed_von_mises, significant,
};
use crate::pipeline::{PipelineError, Stage, StageContext, StageError, StageInput, StageSpec, TomlSource};
pub use crate::stages::io::{f64_column, str_column};
use crate::stages::io::{floats, strings};

/// Names of the six load columns of the `loads` dataset, in the fatigue library's canonical order.
pub const LOAD_COLUMNS: [&str; 6] = ["bending_x_nm", "bending_y_nm", "shear_x_n", "shear_y_n", "axial_n", "torque_nm"];

/// The `[stages.fatigue]` table.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FatigueParams {
    /// Location file (`datasets/locations/*.toml`), relative to the working directory.
    pub locations: PathBuf,
    /// Input dataset with the section loads. Default `loads`.
    #[serde(default = "default_loads")]
    pub loads: String,
}

fn default_loads() -> String {
    "loads".into()
}

/// How the stress at a location is reduced to one history that is counted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EquivalentMethod {
    /// Signed von Mises √(σ² + 3τ²)·sign(σ) of the surface plane stress, then rainflow.
    #[default]
    SignedVonMises,
    /// Rainflow of the normal stress σ; each cycle is combined with the torsional shear over its
    /// span by Shigley's eq. 4.1–4.2 (σ'_a = √(σ_a² + 3τ_a²), σ'_m = √(σ_m² + 3τ_m²)).
    Shigley,
    /// Findley critical plane: the plane maximising the damage of τ_a + k·σ_n,max.
    Findley,
}

impl EquivalentMethod {
    /// The snake_case name written in `damage_rates.equivalent_method`.
    pub fn name(self) -> &'static str {
        match self {
            EquivalentMethod::SignedVonMises => "signed_von_mises",
            EquivalentMethod::Shigley => "shigley",
            EquivalentMethod::Findley => "findley",
        }
    }
}

/// Mean-stress correction by name; the strengths come from the location's material keys.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MeanStressName {
    /// No correction.
    None,
    /// Goodman with `ultimate_strength_pa`.
    Goodman,
    /// Gerber with `ultimate_strength_pa` (the thesis's choice).
    Gerber,
    /// Soderberg with `yield_strength_pa`.
    Soderberg,
    /// Smith–Watson–Topper.
    Swt,
}

impl MeanStressName {
    /// The snake_case name written in `damage_rates.mean_stress_method`.
    pub fn name(self) -> &'static str {
        match self {
            MeanStressName::None => "none",
            MeanStressName::Goodman => "goodman",
            MeanStressName::Gerber => "gerber",
            MeanStressName::Soderberg => "soderberg",
            MeanStressName::Swt => "swt",
        }
    }
}

/// Where on the circumference the nominal stress is taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Fibre {
    /// A material point at `fibre_angle_rad` in the load axes.
    #[default]
    MaterialPoint,
    /// The instantaneous most-tensile bending fibre (an envelope, not a material point).
    Peak,
}

/// Nominal stress route of a location (`[locations.<name>.nominal]`).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NominalConfig {
    /// Outer diameter \[m\].
    pub outer_diameter_m: f64,
    /// Inner diameter \[m\] (0 for a solid bar).
    pub inner_diameter_m: f64,
    /// Fatigue notch factor for bending (≥ 1). Default 1.
    #[serde(default = "one")]
    pub kf_bending: f64,
    /// Fatigue notch factor for axial load (≥ 1). Default 1.
    #[serde(default = "one")]
    pub kf_axial: f64,
    /// Fatigue notch factor for torsion and transverse shear (≥ 1). Default 1.
    #[serde(default = "one")]
    pub kfs_torsion: f64,
    /// Transverse-shear model: `ignore` (default), `thin_tube` (2V/A), `solid` (4V/3A).
    #[serde(default)]
    pub transverse_shear: TransverseShear,
    /// `material_point` (default) or `peak`.
    #[serde(default)]
    pub fibre: Fibre,
    /// Angle of the material point from x towards y \[rad\]. Default 0.
    #[serde(default)]
    pub fibre_angle_rad: f64,
}

fn one() -> f64 {
    1.0
}

/// FE route of a location (`[locations.<name>.influence]`): stress per unit load, in the load
/// order bending_x, bending_y, shear_x, shear_y, axial, torque (Pa per N·m for moments and
/// torque, Pa per N for forces).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InfluenceConfig {
    /// Axial normal stress at the point per unit of each load.
    pub sigma_pa_per_unit_load: [f64; 6],
    /// Shear stress at the point per unit of each load. Default all 0.
    #[serde(default)]
    pub tau_pa_per_unit_load: [f64; 6],
}

/// Findley options of a location (`[locations.<name>.findley]`).
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FindleyConfig {
    /// Normal-stress sensitivity k. Default 0.3.
    pub k: f64,
    /// Plane scan step \[deg\]. Default 2.
    pub step_deg: f64,
    /// `rainflow` (default: every shear cycle on the plane) or `max_min_half` (one cycle per run).
    pub shear_amplitude: PlaneShearAmplitude,
}

impl Default for FindleyConfig {
    fn default() -> Self {
        FindleyConfig { k: 0.3, step_deg: 2.0, shear_amplitude: PlaneShearAmplitude::Rainflow }
    }
}

/// Class grid of a location (`[locations.<name>.classes]`): class-based counting and the
/// `rainflow_matrix` dataset. Stresses in Pa; the hysteresis filter is the location's `gate_pa`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClassesConfig {
    /// Number of classes (1 to 10 000; 32 or 64 are common).
    pub count: usize,
    /// Class width \[Pa\].
    pub width_pa: f64,
    /// Lower limit of the first class \[Pa\]; the grid covers `[lower_pa, lower_pa + count·width_pa]`.
    pub lower_pa: f64,
}

/// How long a sampled history lasts (the denominator of damage per hour).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DurationConvention {
    /// n samples × the mean spacing, (t_last − t_first)·n/(n − 1): each sample stands for one
    /// interval, so 9000 samples at 1 kHz last 9 s. The default.
    #[default]
    Samples,
    /// t_last − t_first, the time span between the first and the last sample (what most other
    /// tools use): 9000 samples at 1 kHz last 8.999 s.
    Span,
}

impl DurationConvention {
    /// The snake_case name written in the settings datasets.
    pub fn name(self) -> &'static str {
        match self {
            DurationConvention::Samples => "samples",
            DurationConvention::Span => "span",
        }
    }

    /// Duration \[s\] of a history sampled at times `t` (increasing); `None` with fewer than two
    /// samples or a zero span.
    pub fn duration(self, t: &[f64]) -> Option<f64> {
        match self {
            DurationConvention::Samples => duration_from_times(t),
            DurationConvention::Span => {
                if t.len() < 2 {
                    return None;
                }
                let span = t[t.len() - 1] - t[0];
                (span > 0.0).then_some(span)
            }
        }
    }
}

/// One `[locations.<name>]` table of a location file.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LocationConfig {
    /// Free text: what the location is and where its numbers come from.
    #[serde(default)]
    pub description: String,
    /// Nominal route (exactly one of `nominal` and `influence`).
    #[serde(default)]
    pub nominal: Option<NominalConfig>,
    /// FE route.
    #[serde(default)]
    pub influence: Option<InfluenceConfig>,
    /// Ultimate tensile strength S_ut \[Pa\]; required by Goodman and Gerber, otherwise optional
    /// (checked against a Shigley curve's own S_ut when both are given).
    #[serde(default)]
    pub ultimate_strength_pa: Option<f64>,
    /// Yield strength S_y \[Pa\] (Soderberg).
    #[serde(default)]
    pub yield_strength_pa: Option<f64>,
    /// S–N curve (`kind = "shigley" | "basquin" | "code_aster" | "dnv" | "table"`, stresses in Pa).
    pub sn_curve: SnCurveSpec,
    /// Rule below the knee; overrides the curve's own (Shigley: `cutoff`).
    #[serde(default)]
    pub tail: Option<TailRule>,
    /// Mean-stress correction.
    pub mean_stress: MeanStressName,
    /// Compressive-mean policy: `no_credit` (default) or `formula`.
    #[serde(default)]
    pub compressive_mean: CompressiveMean,
    /// Equivalent-stress method. Default `signed_von_mises`.
    #[serde(default)]
    pub equivalent: EquivalentMethod,
    /// Findley options (used with `equivalent = "findley"`).
    #[serde(default)]
    pub findley: FindleyConfig,
    /// Rainflow rule: `astm` (default, half cycles from the residue), `four_point`, `closed`.
    #[serde(default)]
    pub counting: CountingMode,
    /// Residue rule: `half` (default), `ignore`, `repeat`. `closed` counting always repeats.
    #[serde(default)]
    pub residue: Option<Residue>,
    /// Hysteresis gate \[Pa\]: excursions of at most this much are ignored. Default 0. With
    /// `classes`, the hysteresis filter of the class-based count (often one class width).
    #[serde(default)]
    pub gate_pa: f64,
    /// Class grid for class-based counting and the rainflow matrix; none = exact values.
    #[serde(default)]
    pub classes: Option<ClassesConfig>,
    /// Duration convention: `samples` (default, n × mean spacing) or `span` (t_last − t_first).
    #[serde(default)]
    pub duration: DurationConvention,
}

#[derive(Debug, Clone)]
enum Route {
    Nominal(NominalStressRoute),
    Influence(InfluenceMatrix),
}

/// A checked location: stress route, damage model and counting rule.
#[derive(Debug, Clone)]
pub struct Location {
    /// Location name (the `location` column).
    pub name: String,
    /// The configuration it was built from.
    pub config: LocationConfig,
    /// `None` for a location checked for a stress history given directly ([`Location::for_history`]).
    route: Option<Route>,
    /// Class grid \[Pa\], when counting is class-based.
    pub classes: Option<ClassGrid>,
    /// S–N curve and mean-stress correction.
    pub model: DamageModel,
    /// Rainflow parameters.
    pub rainflow: RainflowParams,
    /// Human-readable S–N curve description (the `sn_curve` column).
    pub sn_label: String,
}

/// The checked locations of one location file, by name.
#[derive(Debug, Clone)]
pub struct LocationSet {
    /// The file.
    pub file: PathBuf,
    /// Locations by name.
    pub locations: BTreeMap<String, Location>,
}

/// A location-file error, located at file, dotted key and line.
fn located(source: &TomlSource, key: &[&str], message: impl Into<String>) -> PipelineError {
    PipelineError::Config {
        file: source.file.clone(),
        line: source.line_of(key),
        key: key.join("."),
        message: message.into(),
    }
}

impl LocationSet {
    /// Reads and checks a location file.
    pub fn from_path(path: &Path) -> Result<LocationSet, PipelineError> {
        let text = std::fs::read_to_string(path).map_err(|source| PipelineError::Read { path: path.into(), source })?;
        Self::from_source(&TomlSource { file: path.display().to_string(), text }, path)
    }

    /// Checks a location file from its text.
    pub fn from_source(source: &TomlSource, path: &Path) -> Result<LocationSet, PipelineError> {
        let mut locations = BTreeMap::new();
        for (name, config) in parse_location_configs(source)? {
            let loc = Location::new(&name, config).map_err(|(k, m)| location_error(source, &name, &k, m))?;
            locations.insert(name, loc);
        }
        Ok(LocationSet { file: path.to_path_buf(), locations })
    }
}

/// An error at `keys` (relative to the location's table) of location `name` in a location file,
/// with the file, the dotted key and its line.
pub fn location_error(source: &TomlSource, name: &str, keys: &[&str], message: String) -> PipelineError {
    let mut full = vec!["locations", name];
    full.extend(keys.iter().copied());
    located(source, &full, message)
}

/// The `[locations.<name>]` tables of a location file, parsed (serde errors name the key and
/// line) but not checked; [`Location::new`] or [`Location::for_history`] checks them.
pub fn parse_location_configs(source: &TomlSource) -> Result<Vec<(String, LocationConfig)>, PipelineError> {
    let problem = |p: crate::pipeline::ConfigProblem| PipelineError::Config {
        file: source.file.clone(),
        line: p.line,
        key: p.key,
        message: p.message,
    };
    for (key, line) in source.keys(&[]).map_err(problem)? {
        if key != "locations" {
            return Err(PipelineError::Config {
                file: source.file.clone(),
                line: Some(line),
                key,
                message: "unknown top-level key; a location file has only `[locations.<name>]` tables".into(),
            });
        }
    }
    let names = source.keys(&["locations"]).map_err(problem)?;
    if names.is_empty() {
        return Err(located(source, &["locations"], "no `[locations.<name>]` table; define at least one location"));
    }
    let mut out = Vec::new();
    for (name, _) in names {
        let key = ["locations", name.as_str()];
        let config: LocationConfig = match source.table(&key) {
            Ok(Some(c)) => c,
            Ok(None) => return Err(located(source, &key, "expected a table")),
            Err(p) => return Err(refine(source, &name, p)),
        };
        out.push((name, config));
    }
    Ok(out)
}

/// A serde error on a whole location table points at the table; re-read its named keys and
/// sub-tables alone so the error names the key (`residue`, `sn_curve`, `nominal`, ...) that is wrong.
fn refine(source: &TomlSource, name: &str, p: crate::pipeline::ConfigProblem) -> PipelineError {
    fn try_sub<T: serde::de::DeserializeOwned>(
        source: &TomlSource,
        name: &str,
        sub: &str,
    ) -> Option<crate::pipeline::ConfigProblem> {
        source.table::<T>(&["locations", name, sub]).err()
    }
    let found = try_sub::<MeanStressName>(source, name, "mean_stress")
        .or_else(|| try_sub::<CompressiveMean>(source, name, "compressive_mean"))
        .or_else(|| try_sub::<EquivalentMethod>(source, name, "equivalent"))
        .or_else(|| try_sub::<CountingMode>(source, name, "counting"))
        .or_else(|| try_sub::<Residue>(source, name, "residue"))
        .or_else(|| try_sub::<TailRule>(source, name, "tail"))
        .or_else(|| try_sub::<DurationConvention>(source, name, "duration"))
        .or_else(|| try_sub::<SnCurveSpec>(source, name, "sn_curve"))
        .or_else(|| try_sub::<ClassesConfig>(source, name, "classes"))
        .or_else(|| try_sub::<NominalConfig>(source, name, "nominal"))
        .or_else(|| try_sub::<InfluenceConfig>(source, name, "influence"))
        .or_else(|| try_sub::<FindleyConfig>(source, name, "findley"));
    let p = found.unwrap_or(p);
    PipelineError::Config { file: source.file.clone(), line: p.line, key: p.key, message: p.message }
}

type KeyError = (Vec<&'static str>, String);

impl Location {
    /// Checks a location's configuration for the stage (a stress route is required); an error
    /// names the key (relative to the location's table).
    pub fn new(name: &str, config: LocationConfig) -> Result<Location, KeyError> {
        Self::build(name, config, true)
    }

    /// Checks a location's configuration for a stress history given directly (`drilltwin
    /// fatigue --column`): no stress route is needed (one that is given is checked but not used)
    /// and S_ut only when the mean-stress correction uses it.
    pub fn for_history(name: &str, config: LocationConfig) -> Result<Location, KeyError> {
        Self::build(name, config, false)
    }

    fn build(name: &str, config: LocationConfig, needs_route: bool) -> Result<Location, KeyError> {
        let err = |k: &[&'static str], m: String| (k.to_vec(), m);
        let route = match (&config.nominal, &config.influence) {
            (Some(n), None) => {
                let route = NominalStressRoute {
                    section: TubeSection { outer_diameter: n.outer_diameter_m, inner_diameter: n.inner_diameter_m },
                    kf: StressConcentration { bending: n.kf_bending, axial: n.kf_axial, torsion: n.kfs_torsion },
                    shear: n.transverse_shear,
                    location: match n.fibre {
                        Fibre::MaterialPoint => FibreLocation::Angle { theta: n.fibre_angle_rad },
                        Fibre::Peak => FibreLocation::PeakFibre,
                    },
                };
                if let Err(e) = route.check() {
                    let key = match &e {
                        FatigueError::InvalidParameter { name, .. } => match *name {
                            "outer_diameter" => "outer_diameter_m",
                            "inner_diameter" => "inner_diameter_m",
                            "theta" => "fibre_angle_rad",
                            other => other,
                        },
                        _ => "nominal",
                    };
                    let msg = match &e {
                        FatigueError::InvalidParameter { value, hint, .. } => format!("got {value}: {hint}"),
                        other => other.to_string(),
                    };
                    return Err(err(&["nominal", key], msg));
                }
                Some(Route::Nominal(route))
            }
            (None, Some(i)) => {
                let m = InfluenceMatrix {
                    components: vec!["sigma".into(), "tau".into()],
                    coefficients: vec![i.sigma_pa_per_unit_load, i.tau_pa_per_unit_load],
                };
                m.check().map_err(|e| err(&["influence"], e.to_string()))?;
                Some(Route::Influence(m))
            }
            (Some(_), Some(_)) => {
                return Err(err(&[], "give either `nominal` or `influence`, not both".into()));
            }
            (None, None) if needs_route => {
                return Err(err(
                    &[],
                    "no stress route: add a `nominal` table (OD/ID in m, K_f) or an `influence` table (Pa per unit load)"
                        .into(),
                ));
            }
            (None, None) => None,
        };
        let s_ut = config.ultimate_strength_pa;
        if let Some(s_ut) = s_ut
            && !(s_ut.is_finite() && s_ut > 0.0)
        {
            return Err(err(&["ultimate_strength_pa"], format!("must be a positive stress in Pa, got {s_ut}")));
        }
        if let Some(sy) = config.yield_strength_pa
            && !(sy.is_finite() && sy > 0.0 && s_ut.is_none_or(|su| sy <= su))
        {
            return Err(err(&["yield_strength_pa"], format!("must be in Pa with 0 < S_y ≤ S_ut, got {sy}")));
        }
        if let (SnCurveSpec::Shigley { ultimate_strength, .. }, Some(s_ut)) = (&config.sn_curve, s_ut)
            && (ultimate_strength - s_ut).abs() > 1e-9 * s_ut
        {
            return Err(err(
                &["sn_curve", "ultimate_strength"],
                format!("{ultimate_strength} Pa differs from the location's ultimate_strength_pa = {s_ut} Pa"),
            ));
        }
        let needs_s_ut = |method: &str| {
            err(
                &["ultimate_strength_pa"],
                format!("mean_stress = \"{method}\" needs ultimate_strength_pa (S_ut in Pa, e.g. 460e6 for 460 MPa)"),
            )
        };
        let mut curve = config.sn_curve.build().map_err(|e| err(&["sn_curve"], e.to_string()))?;
        if let Some(tail) = config.tail {
            curve = curve.with_tail(tail);
        }
        let method = match config.mean_stress {
            MeanStressName::None => MeanStressMethod::None,
            MeanStressName::Goodman => {
                MeanStressMethod::Goodman { ultimate_strength: s_ut.ok_or_else(|| needs_s_ut("goodman"))? }
            }
            MeanStressName::Gerber => {
                MeanStressMethod::Gerber { ultimate_strength: s_ut.ok_or_else(|| needs_s_ut("gerber"))? }
            }
            MeanStressName::Soderberg => match config.yield_strength_pa {
                Some(sy) => MeanStressMethod::Soderberg { yield_strength: sy },
                None => {
                    return Err(err(&["mean_stress"], "soderberg needs `yield_strength_pa` (Pa)".into()));
                }
            },
            MeanStressName::Swt => MeanStressMethod::Swt,
        };
        let model = DamageModel::new(curve, MeanStress::new(method).with_compressive_mean(config.compressive_mean))
            .map_err(|e| err(&["mean_stress"], e.to_string()))?;
        if config.counting == CountingMode::Closed
            && let Some(r) = config.residue
            && r != Residue::Repeat
        {
            return Err(err(
                &["residue"],
                format!(
                    "counting = \"closed\" always repeats the residue; for residue = \"{}\" use counting = \"astm\" or \"four_point\"",
                    r.name()
                ),
            ));
        }
        let rainflow =
            RainflowParams::new(config.gate_pa, config.counting).with_residue(config.residue.unwrap_or_default());
        rainflow.check().map_err(|e| err(&["gate_pa"], e.to_string()))?;
        findley_params(&config.findley).check().map_err(|e| err(&["findley"], e.to_string()))?;
        let classes = match config.classes {
            None => None,
            Some(c) => Some(ClassGrid::new(c.count, c.width_pa, c.lower_pa).map_err(|e| {
                let key = match &e {
                    FatigueError::InvalidParameter { name: "classes", .. } => "count",
                    FatigueError::InvalidParameter { name: "class_width", .. } => "width_pa",
                    _ => "lower_pa",
                };
                err(&["classes", key], e.to_string())
            })?),
        };
        match config.equivalent {
            EquivalentMethod::Findley if rainflow.effective_residue() != Residue::Half || classes.is_some() => {
                return Err(err(
                    &["equivalent"],
                    "findley scans every plane with its own ASTM count (residue as half cycles, exact values): \
                     remove `residue` and `classes`, or use signed_von_mises"
                        .into(),
                ));
            }
            EquivalentMethod::Shigley if classes.is_some() => {
                return Err(err(
                    &["classes"],
                    "class-based counting applies to a counted equivalent history (signed_von_mises or a column); \
                     shigley combines each σ cycle with τ afterwards, so its cycles are not on the grid"
                        .into(),
                ));
            }
            _ => {}
        }
        let sn_label = sn_label(&config.sn_curve, &model.curve);
        Ok(Location { name: name.to_string(), config, route, classes, model, rainflow, sn_label })
    }

    /// The residue rule in effect (`closed` counting repeats it).
    pub fn residue(&self) -> Residue {
        self.rainflow.effective_residue()
    }

    /// Rainflow cycles of a counted history \[Pa\]: class-based on the location's grid when it has
    /// one, else on exact values.
    pub fn count(&self, history: &[f64]) -> Result<Vec<Cycle>, FatigueError> {
        match &self.classes {
            Some(grid) => count_classed(history, grid, self.rainflow),
            None => count_cycles_with(history, self.rainflow),
        }
    }

    /// The from–to rainflow matrix of `cycles` on the location's grid (`None` without classes).
    pub fn matrix(&self, cycles: &[CycleRow]) -> Option<RainflowMatrix> {
        let grid = self.classes?;
        let mut m = RainflowMatrix::new(grid);
        for c in cycles {
            m.add(&Cycle {
                count: c.count,
                range: c.range,
                mean: c.mean,
                start: c.start,
                end: c.end,
                from: c.from,
                to: c.to,
            });
        }
        Some(m)
    }

    /// Warnings when a strength or the S–N curve looks like it is in another unit than the
    /// history \[Pa\] (a factor of 10⁶ between Pa and MPa is the usual slip). Stresses in the
    /// messages are printed in `unit` with Pa beside. Empty when everything is plausible.
    ///
    /// Rules: S_ut below the history's largest |stress|, or more than 10⁴ times it; the curve
    /// giving fewer than one cycle to failure for the largest counted amplitude; the curve's
    /// stress at 10³ cycles more than 10⁴ times the largest amplitude.
    pub fn plausibility(&self, history: &[f64], max_range: f64, unit: StressUnit) -> Vec<String> {
        let mut out = Vec::new();
        let peak = history.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let f = |pa: f64| unit.format(pa, 4);
        if let Some(su) = self.config.ultimate_strength_pa
            && peak > 0.0
        {
            if su < peak {
                out.push(format!(
                    "ultimate_strength_pa = {su} Pa is below the largest stress of the history, {}: S_ut is in Pa — was it given in MPa?",
                    f(peak)
                ));
            } else if su > 1e4 * peak {
                out.push(format!(
                    "the largest stress of the history, {}, is less than 1/10000 of S_ut = {}: is the history's unit right?",
                    f(peak),
                    f(su)
                ));
            }
        }
        let amp = 0.5 * max_range;
        if amp > 0.0 {
            let n = self.model.curve.cycles_to_failure(amp);
            if n < 1.0 {
                out.push(format!(
                    "the S–N curve gives N = {} cycles (< 1) for the largest amplitude, {}: are the curve's constants in the unit of the history?",
                    significant(n, 3),
                    f(amp)
                ));
            }
            let s3 = self.model.curve.amplitude_at(1e3);
            if s3.is_finite() && s3 > 1e4 * amp {
                out.push(format!(
                    "the largest amplitude, {}, is less than 1/10000 of the curve's amplitude at 10³ cycles, {}: is the history's unit right?",
                    f(amp),
                    f(s3)
                ));
            }
        }
        out
    }

    /// Surface plane stress (σ normal along the axis, τ shear) \[Pa\] from the six loads.
    ///
    /// # Errors
    /// A location checked with [`for_history`](Self::for_history) and no route gives
    /// [`FatigueError::InvalidTable`].
    pub fn stresses(&self, loads: &LoadHistory<'_>) -> Result<(Vec<f64>, Vec<f64>), FatigueError> {
        let ps = match &self.route {
            Some(Route::Nominal(r)) => r.stresses(loads)?,
            Some(Route::Influence(m)) => m.plane_stress(loads, "sigma", "tau")?,
            None => {
                return Err(FatigueError::InvalidTable {
                    what: "location",
                    reason: format!("`{}` has no stress route (`nominal` or `influence`) for six loads", self.name),
                });
            }
        };
        Ok((ps.sigma, ps.tau))
    }

    /// Equivalent history, cycles and damage of a plane-stress history (σ, τ) \[Pa\].
    pub fn assess(&self, sigma: &[f64], tau: &[f64]) -> Result<Assessment, FatigueError> {
        match self.config.equivalent {
            EquivalentMethod::SignedVonMises => {
                let eq = signed_von_mises(sigma, tau)?;
                self.assess_equivalent(eq)
            }
            EquivalentMethod::Shigley => {
                let eq = signed_von_mises(sigma, tau)?; // checks lengths and finiteness
                drop(eq);
                let raw = count_cycles_with(sigma, self.rainflow)?;
                let mut cycles = Vec::with_capacity(raw.len());
                let mut damage = 0.0;
                for c in &raw {
                    let (lo, hi) = if c.start <= c.end { (c.start, c.end) } else { (0, tau.len() - 1) };
                    let (tmin, tmax) = tau[lo..=hi]
                        .iter()
                        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, u), x| (l.min(*x), u.max(*x)));
                    let combined = shigley_combined(&ShigleyLoads {
                        bending_amplitude: 0.5 * c.range,
                        bending_mean: c.mean,
                        torsion_amplitude: 0.5 * (tmax - tmin),
                        torsion_mean: 0.5 * (tmax + tmin),
                        ..ShigleyLoads::default()
                    });
                    // Eq. 4.1 has no sign; a compressive normal mean keeps its sign so that the
                    // compressive-mean policy still applies.
                    let mean = if c.mean < 0.0 { -combined.mean } else { combined.mean };
                    damage += self.model.damage_of(c.count, combined.amplitude, mean)?;
                    cycles.push(CycleRow {
                        range: 2.0 * combined.amplitude,
                        mean,
                        count: c.count,
                        start: c.start,
                        end: c.end,
                        from: c.from,
                        to: c.to,
                    });
                }
                Ok(Assessment { sigma_eq: sigma.to_vec(), cycles, damage, critical_plane_rad: None })
            }
            EquivalentMethod::Findley => {
                let params = findley_params(&self.config.findley);
                let r = findley(sigma, tau, &params, Some(&self.model.curve))?;
                let (s2, c2) = (2.0 * r.theta).sin_cos();
                let shear: Vec<f64> = sigma.iter().zip(tau).map(|(s, t)| -0.5 * s * s2 + t * c2).collect();
                let cycles = count_cycles_with(&shear, self.rainflow)?.iter().map(CycleRow::from).collect();
                Ok(Assessment { sigma_eq: shear, cycles, damage: r.damage, critical_plane_rad: Some(r.theta) })
            }
        }
    }

    /// Cycles and damage of an equivalent-stress history \[Pa\] given directly (the user-history
    /// command's `--column`): the location's S–N curve, mean-stress method and counting apply.
    pub fn assess_equivalent(&self, eq: Vec<f64>) -> Result<Assessment, FatigueError> {
        let raw = self.count(&eq)?;
        let damage = self.model.damage(&raw)?;
        Ok(Assessment {
            cycles: raw.iter().map(CycleRow::from).collect(),
            sigma_eq: eq,
            damage,
            critical_plane_rad: None,
        })
    }
}

fn findley_params(f: &FindleyConfig) -> FindleyParams {
    FindleyParams { k: f.k, step_deg: f.step_deg, shear_amplitude: f.shear_amplitude }
}

/// A short description of the curve: its source form and key numbers.
fn sn_label(spec: &SnCurveSpec, curve: &SnCurve) -> String {
    let tail = match curve.tail() {
        TailRule::Cutoff => "cutoff",
        TailRule::Haibach => "haibach",
        TailRule::Extrapolate => "extrapolate",
    };
    let knee = curve.knee_stress();
    let knee = if knee > 0.0 { format!(", knee {}", label_stress(knee)) } else { String::new() };
    let form = match spec {
        SnCurveSpec::Basquin { a, b, unit, .. } => format!("basquin(a={}, b={b})", label_stress(unit.to_pa(*a))),
        SnCurveSpec::InversePower { epsilon, beta, unit, .. } => {
            format!("inverse_power(epsilon={epsilon:e}, beta={beta}, S in {unit})")
        }
        SnCurveSpec::Nsmk { m, k, unit, .. } => format!("nsmk(m={m}, K={k:e}, S in {unit})"),
        SnCurveSpec::CodeAster { a_basquin, beta_basquin } => {
            format!("code_aster(A={a_basquin:e}, beta={beta_basquin})")
        }
        SnCurveSpec::Shigley { ultimate_strength, f, .. } => {
            format!("shigley(S_ut={:.0} MPa, f={f})", ultimate_strength / 1e6)
        }
        SnCurveSpec::Dnv { curve } => format!("dnv({curve:?})"),
        SnCurveSpec::Table { points, .. } => format!("table({} points)", points.len()),
    };
    let measure = match curve.measure() {
        crate::fatigue::StressMeasure::Amplitude => "amplitude",
        crate::fatigue::StressMeasure::Range => "range",
    };
    format!("{form} {measure}{knee}, tail {tail}")
}

/// A stress in an S–N label: MPa with one decimal from 1 MPa up (the format of every existing
/// label), else four significant digits in Pa, so small curves do not print as `0.0 MPa`.
fn label_stress(pa: f64) -> String {
    if pa.abs() >= 1e6 { format!("{:.1} MPa", pa / 1e6) } else { format!("{} Pa", significant(pa, 4)) }
}

/// One counted cycle as written to `cycles`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleRow {
    /// Range \[Pa\] (for `shigley`: twice the combined amplitude σ'_a).
    pub range: f64,
    /// Mean \[Pa\] (for `shigley`: the combined mean σ'_m, signed by the normal mean).
    pub mean: f64,
    /// 0.5 or 1.0.
    pub count: f64,
    /// Sample index of the first turning point.
    pub start: usize,
    /// Sample index of the second turning point.
    pub end: usize,
    /// Counted value at `start` \[Pa\] (a class midpoint for class-based counts; for `shigley` the
    /// normal stress σ).
    pub from: f64,
    /// Counted value at `end` \[Pa\].
    pub to: f64,
}

impl From<&crate::fatigue::Cycle> for CycleRow {
    fn from(c: &crate::fatigue::Cycle) -> Self {
        CycleRow { range: c.range, mean: c.mean, count: c.count, start: c.start, end: c.end, from: c.from, to: c.to }
    }
}

/// The result of assessing one history.
#[derive(Debug, Clone)]
pub struct Assessment {
    /// The history that was counted \[Pa\] (`sigma_eq_pa`).
    pub sigma_eq: Vec<f64>,
    /// Its cycles.
    pub cycles: Vec<CycleRow>,
    /// Miner damage.
    pub damage: f64,
    /// Critical plane angle \[rad\] (Findley only).
    pub critical_plane_rad: Option<f64>,
}

impl Assessment {
    /// Σ count; `0.0` (not `-0.0`, the empty float sum) without cycles.
    pub fn cycle_count(&self) -> f64 {
        self.cycles.iter().fold(0.0, |a, c| a + c.count)
    }
    /// Largest range \[Pa\] (0 with no cycles).
    pub fn max_range(&self) -> f64 {
        self.cycles.iter().map(|c| c.range).fold(0.0, f64::max)
    }
}

/// Duration a sampled history stands for: n samples × the mean spacing, so each sample covers one
/// interval (9000 samples at 1 kHz last 9 s). Needs at least two samples.
pub fn duration_from_times(t: &[f64]) -> Option<f64> {
    if t.len() < 2 {
        return None;
    }
    let span = t[t.len() - 1] - t[0];
    (span > 0.0).then(|| span * t.len() as f64 / (t.len() - 1) as f64)
}

/// Linear-interpolation percentile (numpy's default) of sorted values; `q` in [0, 1].
pub fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let pos = q * (sorted.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
}

/// Schema of `stress_history`.
pub fn stress_history_schema() -> SchemaRef {
    Arc::new(Schema::new(vec![
        plain_field("run_id", DataType::Utf8, "simulation run (or input file for user histories)"),
        plain_field("location", DataType::Utf8, "monitored location name from the location file"),
        si_field("t_s", DataType::Float64, "time of the sample"),
        si_field("sigma_eq_pa", DataType::Float64, "the history that is rainflow counted (see equivalent_method)"),
        si_field(
            "sigma_axial_pa",
            DataType::Float64,
            "normal stress along the pipe axis at the fibre (bending + axial)",
        ),
        si_field("tau_pa", DataType::Float64, "shear stress at the fibre (torsion + transverse shear)"),
    ]))
}

/// Schema of `cycles` (and `user_cycles`).
pub fn cycles_schema() -> SchemaRef {
    Arc::new(Schema::new(vec![
        plain_field("run_id", DataType::Utf8, "simulation run (or input file for user histories)"),
        plain_field("location", DataType::Utf8, "monitored location name"),
        si_field("range_pa", DataType::Float64, "cycle range |to - from| (amplitude = range/2)"),
        si_field("mean_pa", DataType::Float64, "cycle mean (from + to)/2"),
        plain_field("count", DataType::Float64, "1.0 full cycle, 0.5 half cycle"),
        si_field("start_t_s", DataType::Float64, "time of the first turning point"),
        si_field("end_t_s", DataType::Float64, "time of the second turning point"),
    ]))
}

/// Schema of `run_damage`: one row per (run, location).
pub fn run_damage_schema() -> SchemaRef {
    Arc::new(Schema::new(vec![
        plain_field("run_id", DataType::Utf8, "simulation run (or input file for user histories)"),
        plain_field("location", DataType::Utf8, "monitored location name"),
        plain_field("sn_curve", DataType::Utf8, "S-N curve used"),
        plain_field("mean_stress_method", DataType::Utf8, "mean-stress correction"),
        plain_field("equivalent_method", DataType::Utf8, "equivalent-stress method"),
        si_field("duration_s", DataType::Float64, "duration of the history: samples x mean spacing"),
        plain_field("cycles", DataType::Float64, "sum of cycle counts"),
        si_field("max_range_pa", DataType::Float64, "largest counted range"),
        plain_field("damage", DataType::Float64, "Palmgren-Miner damage of the history (failure at 1)"),
        si_field("damage_per_h", DataType::Float64, "damage per hour of operation"),
        si_field("life_h", DataType::Float64, "1 / damage_per_h; +inf when the damage is 0"),
    ]))
}

/// Schema of `damage_rates`: one row per location of a label.
pub fn damage_rates_schema() -> SchemaRef {
    Arc::new(Schema::new(vec![
        plain_field("location", DataType::Utf8, "monitored location name"),
        plain_field("sn_curve", DataType::Utf8, "S-N curve used"),
        plain_field("mean_stress_method", DataType::Utf8, "mean-stress correction"),
        plain_field("equivalent_method", DataType::Utf8, "equivalent-stress method"),
        plain_field("runs", DataType::Int64, "runs of the label at this location"),
        si_field("duration_s", DataType::Float64, "total duration of those runs"),
        plain_field("cycles", DataType::Float64, "sum of cycle counts over the runs"),
        si_field("max_range_pa", DataType::Float64, "largest counted range over the runs"),
        plain_field("damage", DataType::Float64, "total Miner damage over the runs"),
        si_field("damage_per_h", DataType::Float64, "mean over runs of each run's damage per hour"),
        si_field("life_h", DataType::Float64, "1 / damage_per_h; +inf when the damage is 0"),
        si_field("damage_p10_per_h", DataType::Float64, "10th percentile of the runs' damage per hour"),
        si_field("damage_p90_per_h", DataType::Float64, "90th percentile of the runs' damage per hour"),
    ]))
}

/// Assessment of one (run, location) with what the writers need.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// Run id.
    pub run_id: String,
    /// Location name.
    pub location: String,
    /// Sample times \[s\].
    pub t: Vec<f64>,
    /// Normal stress \[Pa\].
    pub sigma: Vec<f64>,
    /// Shear stress \[Pa\].
    pub tau: Vec<f64>,
    /// Equivalent history, cycles, damage.
    pub assessment: Assessment,
    /// Duration \[s\] by the location's [`DurationConvention`].
    pub duration_s: f64,
    /// What was counted, as written in `equivalent_method`: the location's method, or `column`
    /// for a stress history given directly.
    pub equivalent_method: &'static str,
}

impl RunResult {
    /// Damage per hour.
    pub fn damage_per_h(&self) -> f64 {
        self.assessment.damage * 3600.0 / self.duration_s
    }
}

fn life(damage_per_h: f64) -> f64 {
    if damage_per_h == 0.0 { f64::INFINITY } else { 1.0 / damage_per_h }
}

/// `stress_history` rows of one result.
pub fn stress_history_batch(r: &RunResult) -> Result<RecordBatch, arrow::error::ArrowError> {
    let n = r.t.len();
    RecordBatch::try_new(
        stress_history_schema(),
        vec![
            strings(std::iter::repeat_n(r.run_id.clone(), n)),
            strings(std::iter::repeat_n(r.location.clone(), n)),
            floats(r.t.iter().copied()),
            floats(r.assessment.sigma_eq.iter().copied()),
            floats(r.sigma.iter().copied()),
            floats(r.tau.iter().copied()),
        ],
    )
}

/// `cycles` rows of one result.
pub fn cycles_batch(r: &RunResult) -> Result<RecordBatch, arrow::error::ArrowError> {
    let c = &r.assessment.cycles;
    let n = c.len();
    let t_at = |i: usize| r.t.get(i).copied().unwrap_or(f64::NAN);
    RecordBatch::try_new(
        cycles_schema(),
        vec![
            strings(std::iter::repeat_n(r.run_id.clone(), n)),
            strings(std::iter::repeat_n(r.location.clone(), n)),
            floats(c.iter().map(|c| c.range)),
            floats(c.iter().map(|c| c.mean)),
            floats(c.iter().map(|c| c.count)),
            floats(c.iter().map(|c| t_at(c.start))),
            floats(c.iter().map(|c| t_at(c.end))),
        ],
    )
}

fn methods(loc: &Location, r: &RunResult) -> [String; 3] {
    [loc.sn_label.clone(), loc.config.mean_stress.name().to_string(), r.equivalent_method.to_string()]
}

/// `run_damage` rows of several results (all at known locations).
pub fn run_damage_batch(results: &[&RunResult], set: &LocationSet) -> Result<RecordBatch, arrow::error::ArrowError> {
    let m: Vec<[String; 3]> = results.iter().map(|r| methods(&set.locations[&r.location], r)).collect();
    RecordBatch::try_new(
        run_damage_schema(),
        vec![
            strings(results.iter().map(|r| r.run_id.clone())),
            strings(results.iter().map(|r| r.location.clone())),
            strings(m.iter().map(|x| x[0].clone())),
            strings(m.iter().map(|x| x[1].clone())),
            strings(m.iter().map(|x| x[2].clone())),
            floats(results.iter().map(|r| r.duration_s)),
            floats(results.iter().map(|r| r.assessment.cycle_count())),
            floats(results.iter().map(|r| r.assessment.max_range())),
            floats(results.iter().map(|r| r.assessment.damage)),
            floats(results.iter().map(|r| r.damage_per_h())),
            floats(results.iter().map(|r| life(r.damage_per_h()))),
        ],
    )
}

/// `damage_rates` rows: results grouped by location (each group one label's runs).
pub fn damage_rates_batch(results: &[&RunResult], set: &LocationSet) -> Result<RecordBatch, arrow::error::ArrowError> {
    let mut by_loc: BTreeMap<&str, Vec<&RunResult>> = BTreeMap::new();
    for r in results {
        by_loc.entry(r.location.as_str()).or_default().push(r);
    }
    let mut cols: (Vec<String>, Vec<[String; 3]>, Vec<i64>) = Default::default();
    let mut nums: [Vec<f64>; 8] = Default::default();
    for (loc, rs) in &by_loc {
        cols.0.push(loc.to_string());
        cols.1.push(methods(&set.locations[*loc], rs[0]));
        cols.2.push(rs.len() as i64);
        let mut rates: Vec<f64> = rs.iter().map(|r| r.damage_per_h()).collect();
        rates.sort_by(f64::total_cmp);
        let mean_rate = rates.iter().sum::<f64>() / rates.len() as f64;
        nums[0].push(rs.iter().map(|r| r.duration_s).sum());
        nums[1].push(rs.iter().map(|r| r.assessment.cycle_count()).sum());
        nums[2].push(rs.iter().map(|r| r.assessment.max_range()).fold(0.0, f64::max));
        nums[3].push(rs.iter().map(|r| r.assessment.damage).sum());
        nums[4].push(mean_rate);
        nums[5].push(life(mean_rate));
        nums[6].push(percentile(&rates, 0.1));
        nums[7].push(percentile(&rates, 0.9));
    }
    let [n0, n1, n2, n3, n4, n5, n6, n7] = nums;
    RecordBatch::try_new(
        damage_rates_schema(),
        vec![
            strings(cols.0),
            strings(cols.1.iter().map(|x| x[0].clone())),
            strings(cols.1.iter().map(|x| x[1].clone())),
            strings(cols.1.iter().map(|x| x[2].clone())),
            Arc::new(Int64Array::from(cols.2)),
            floats(n0),
            floats(n1),
            floats(n2),
            floats(n3),
            floats(n4),
            floats(n5),
            floats(n6),
            floats(n7),
        ],
    )
}

/// One (run, location) series of the loads dataset.
#[derive(Debug, Default)]
struct Series {
    t: Vec<f64>,
    loads: [Vec<f64>; 6],
}

/// Runs one location on one series of loads: stresses, assessment, duration. Errors name the
/// run, the location and the offending sample with its time.
pub fn run_series(
    loc: &Location,
    run_id: &str,
    t: Vec<f64>,
    loads: &[Vec<f64>; 6],
    what: &str,
) -> Result<RunResult, StageError> {
    let ctx = |e: FatigueError| -> StageError {
        let at = match &e {
            FatigueError::NonFiniteSample { index, .. } => {
                t.get(*index).map(|ts| format!(" (t_s = {ts})")).unwrap_or_default()
            }
            _ => String::new(),
        };
        format!("{what}: run `{run_id}`, location `{}`: {e}{at}", loc.name).into()
    };
    if let Some(k) = t.iter().position(|x| !x.is_finite()) {
        return Err(format!("{what}: run `{run_id}`, location `{}`: t_s sample {k} is {}", loc.name, t[k]).into());
    }
    if let Some(k) = t.windows(2).position(|w| w[1] <= w[0]) {
        return Err(format!(
            "{what}: run `{run_id}`, location `{}`: t_s is not increasing at sample {} ({} after {}); rows of a run must be in time order",
            loc.name,
            k + 1,
            t[k + 1],
            t[k]
        )
        .into());
    }
    let duration_s = loc.config.duration.duration(&t).ok_or_else(|| {
        format!("{what}: run `{run_id}`, location `{}`: needs at least 2 samples, got {}", loc.name, t.len())
    })?;
    let history = LoadHistory {
        bending_x: &loads[0],
        bending_y: &loads[1],
        shear_x: &loads[2],
        shear_y: &loads[3],
        axial: &loads[4],
        torque: &loads[5],
    };
    let (sigma, tau) = loc.stresses(&history).map_err(ctx)?;
    let assessment = loc.assess(&sigma, &tau).map_err(ctx)?;
    Ok(RunResult {
        run_id: run_id.to_string(),
        location: loc.name.clone(),
        t,
        sigma,
        tau,
        assessment,
        duration_s,
        equivalent_method: loc.config.equivalent.name(),
    })
}

/// The `fatigue` stage.
pub struct FatigueStage {
    params: FatigueParams,
    set: LocationSet,
    /// `locations` as found ([`StageSpec::input_file`]).
    locations_file: PathBuf,
}

impl FatigueStage {
    /// Factory for the registry: checks the config and the location file.
    pub fn factory(spec: &StageSpec) -> Result<Box<dyn Stage>, PipelineError> {
        let params: FatigueParams = spec.config()?;
        if params.loads.is_empty() {
            return Err(spec.problem(&["loads"], "must name the input dataset, e.g. \"loads\""));
        }
        let locations_file = spec.input_file(&["locations"], &params.locations)?;
        let set = LocationSet::from_path(&locations_file)?;
        Ok(Box::new(FatigueStage { params, set, locations_file }))
    }
}

const OUTPUTS: [&str; 6] =
    ["stress_history", "cycles", "damage_rates", "run_damage", "rainflow_matrix", "fatigue_settings"];

impl Stage for FatigueStage {
    fn name(&self) -> &str {
        "fatigue"
    }
    fn inputs(&self) -> Vec<StageInput> {
        vec![StageInput::Dataset(self.params.loads.clone()), StageInput::File(self.locations_file.clone())]
    }
    fn outputs(&self) -> Vec<String> {
        OUTPUTS.iter().map(|s| s.to_string()).collect()
    }
    fn config(&self) -> serde_json::Value {
        serde_json::to_value(&self.params).expect("params serialise")
    }
    fn run(&self, ctx: &mut StageContext) -> Result<(), StageError> {
        let what = self.params.loads.as_str();
        let ds = ctx.open(what)?;
        let label_of =
            |f: &crate::dataset::DatasetFile| f.partition.iter().find(|(k, _)| k == "label").map(|(_, v)| v.clone());
        let mut labels = BTreeSet::new();
        for f in &ds.files {
            labels.insert(label_of(f).ok_or_else(|| {
                format!(
                    "{what}: file {} is not in a `label=` partition; the loads dataset is partitioned by label",
                    f.rel_path
                )
            })?);
        }
        let mut writers = [
            ctx.writer("stress_history", stress_history_schema(), &["label"])?,
            ctx.writer("cycles", cycles_schema(), &["label"])?,
            ctx.writer("damage_rates", damage_rates_schema(), &["label"])?,
            ctx.writer("run_damage", run_damage_schema(), &["label"])?,
            ctx.writer("rainflow_matrix", rainflow_matrix_schema(), &["label"])?,
        ];
        // Per location: the largest |stress| and range over every run, for the unit check.
        let mut extremes: BTreeMap<String, (f64, f64)> = BTreeMap::new();
        let mut seen_locations = BTreeSet::new();
        let mut used = 0usize;
        let bar = crate::progress::bar(labels.len() as u64, "fatigue");
        for label in &labels {
            let series = read_label(&ds, label, &label_of, what)?;
            let mut tasks = Vec::new();
            for ((run, loc), s) in series {
                seen_locations.insert(loc.clone());
                if let Some(l) = self.set.locations.get(&loc) {
                    tasks.push((run, l, s));
                }
            }
            used += tasks.len();
            let mut results: Vec<RunResult> = tasks
                .into_par_iter()
                .map(|(run, l, s)| run_series(l, &run, s.t, &s.loads, &format!("{what} label={label}")))
                .collect::<Result<_, _>>()?;
            results.sort_by(|a, b| (&a.run_id, &a.location).cmp(&(&b.run_id, &b.location)));
            for r in &results {
                writers[0].write(&[label], &stress_history_batch(r)?)?;
                writers[1].write(&[label], &cycles_batch(r)?)?;
                writers[4].write(&[label], &rainflow_matrix_batch(r, &self.set.locations[&r.location])?)?;
                let peak = r.assessment.sigma_eq.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                let e = extremes.entry(r.location.clone()).or_insert((0.0, 0.0));
                *e = (e.0.max(peak), e.1.max(r.assessment.max_range()));
            }
            let refs: Vec<&RunResult> = results.iter().collect();
            if !refs.is_empty() {
                writers[2].write(&[label], &damage_rates_batch(&refs, &self.set)?)?;
                writers[3].write(&[label], &run_damage_batch(&refs, &self.set)?)?;
                // A label whose runs count no cycle still gets a (zero-row) file with the schema.
                writers[1].ensure_file(&[label])?;
                writers[4].ensure_file(&[label])?;
            }
            bar.inc(1);
        }
        bar.finish_and_clear();
        let configured: BTreeSet<String> = self.set.locations.keys().cloned().collect();
        if used == 0 && !seen_locations.is_empty() {
            return Err(format!(
                "no location of {what} is configured in {}: {what} has {:?}, the file defines {:?}",
                self.set.file.display(),
                seen_locations,
                configured
            )
            .into());
        }
        for skipped in seen_locations.difference(&configured) {
            tracing::warn!(
                "location `{skipped}` of {what} is not in {}; skipped (configured: {:?})",
                self.set.file.display(),
                configured
            );
        }
        let mut settings = Vec::new();
        for (name, (peak, max_range)) in &extremes {
            let loc = &self.set.locations[name];
            for w in loc.plausibility(&[*peak], *max_range, StressUnit::MPa) {
                tracing::warn!("{}: location `{name}`: {w}", self.set.file.display());
            }
            settings.push((loc, StressUnit::Pa, loc.config.equivalent.name()));
        }
        let mut w = ctx.writer("fatigue_settings", settings_schema(), &[])?;
        w.write(&[], &settings_batch(&settings)?)?;
        w.ensure_file(&[])?;
        ctx.commit(w)?;
        let [a, b, c, d, e] = writers;
        for w in [a, b, c, d, e] {
            ctx.commit(w)?;
        }
        Ok(())
    }
}

/// Reads one label's files into per-(run, location) series, keeping row order.
fn read_label(
    ds: &Dataset,
    label: &str,
    label_of: &dyn Fn(&crate::dataset::DatasetFile) -> Option<String>,
    what: &str,
) -> Result<BTreeMap<(String, String), Series>, StageError> {
    let mut out: BTreeMap<(String, String), Series> = BTreeMap::new();
    for batch in ds.read_files(|f| label_of(f).as_deref() == Some(label))? {
        let src = format!("{what} label={label}");
        let runs = str_column(&batch, "run_id", &src)?;
        let locs = str_column(&batch, "location", &src)?;
        let t = f64_column(&batch, "t_s", &src)?;
        let cols: Vec<Vec<f64>> = LOAD_COLUMNS.iter().map(|c| f64_column(&batch, c, &src)).collect::<Result<_, _>>()?;
        for i in 0..batch.num_rows() {
            let s = out.entry((runs[i].clone(), locs[i].clone())).or_default();
            s.t.push(t[i]);
            for (j, c) in cols.iter().enumerate() {
                s.loads[j].push(c[i]);
            }
        }
    }
    Ok(out)
}

/// Schema of `rainflow_matrix` (and `user_rainflow_matrix`): the from–to rainflow matrix of each
/// (run, location) with a class grid, in long form, one row per non-empty cell. Pivot on
/// (`from_pa`, `to_pa`) for the from–to matrix; sum `count` over equal (`range_pa`, `mean_pa`)
/// for the range–mean matrix.
pub fn rainflow_matrix_schema() -> SchemaRef {
    Arc::new(Schema::new(vec![
        plain_field("run_id", DataType::Utf8, "simulation run (or input file for user histories)"),
        plain_field("location", DataType::Utf8, "monitored location name"),
        plain_field("from_class", DataType::Int64, "class of the first turning point, 0-based from the lower limit"),
        plain_field("to_class", DataType::Int64, "class of the second turning point"),
        si_field("from_pa", DataType::Float64, "midpoint of the from class"),
        si_field("to_pa", DataType::Float64, "midpoint of the to class"),
        si_field("range_pa", DataType::Float64, "range of the cell: |to_class - from_class| x class width"),
        si_field("mean_pa", DataType::Float64, "mean of the cell: (from_pa + to_pa)/2"),
        plain_field("count", DataType::Float64, "sum of cycle counts in the cell (full 1.0, half 0.5)"),
        plain_field("damage", DataType::Float64, "Miner damage of the cell's cycles (at the class midpoints)"),
    ]))
}

/// `rainflow_matrix` rows of one result (zero rows when the location has no class grid).
pub fn rainflow_matrix_batch(r: &RunResult, loc: &Location) -> Result<RecordBatch, StageError> {
    let cells: Vec<_> = match loc.matrix(&r.assessment.cycles) {
        Some(m) => {
            let g = *m.grid();
            m.cells().map(|c| (c, g)).collect()
        }
        None => Vec::new(),
    };
    let n = cells.len();
    let mut damage = Vec::with_capacity(n);
    for (c, g) in &cells {
        let d = loc.model.damage_of(c.count, 0.5 * c.range(g), c.mean(g)).map_err(|e| {
            format!(
                "run `{}`, location `{}`: rainflow matrix cell {}→{}: {e}",
                r.run_id, loc.name, c.from_class, c.to_class
            )
        })?;
        damage.push(d);
    }
    Ok(RecordBatch::try_new(
        rainflow_matrix_schema(),
        vec![
            strings(std::iter::repeat_n(r.run_id.clone(), n)),
            strings(std::iter::repeat_n(r.location.clone(), n)),
            Arc::new(Int64Array::from(cells.iter().map(|(c, _)| c.from_class as i64).collect::<Vec<_>>())),
            Arc::new(Int64Array::from(cells.iter().map(|(c, _)| c.to_class as i64).collect::<Vec<_>>())),
            floats(cells.iter().map(|(c, g)| c.from_value(g))),
            floats(cells.iter().map(|(c, g)| c.to_value(g))),
            floats(cells.iter().map(|(c, g)| c.range(g))),
            floats(cells.iter().map(|(c, g)| c.mean(g))),
            floats(cells.iter().map(|(c, _)| c.count)),
            floats(damage),
        ],
    )?)
}

/// Schema of `fatigue_settings` (and `user_settings`): one row per assessed location, the
/// settings that produced its cycles and damage.
pub fn settings_schema() -> SchemaRef {
    let opt = |name: &str, t: DataType, unit: Option<&str>, d: &str| field(name, t, true, unit, d);
    Arc::new(Schema::new(vec![
        plain_field("location", DataType::Utf8, "monitored location name"),
        plain_field(
            "equivalent_method",
            DataType::Utf8,
            "what was counted: signed_von_mises, shigley, findley or column",
        ),
        plain_field("history_unit", DataType::Utf8, "unit the counted history was given in (stage: Pa from loads)"),
        plain_field("sn_curve", DataType::Utf8, "S-N curve used (as in run_damage.sn_curve)"),
        plain_field("sn_measure", DataType::Utf8, "amplitude or range: what the curve's stress axis means"),
        opt("sn_knee_pa", DataType::Float64, Some("Pa"), "knee stress of the curve in its measure; null without knee"),
        plain_field("tail", DataType::Utf8, "rule below the knee: cutoff, haibach or extrapolate"),
        plain_field("mean_stress_method", DataType::Utf8, "mean-stress correction"),
        plain_field("compressive_mean", DataType::Utf8, "no_credit or formula"),
        opt("ultimate_strength_pa", DataType::Float64, Some("Pa"), "S_ut; null when not given"),
        opt("yield_strength_pa", DataType::Float64, Some("Pa"), "S_y; null when not given"),
        plain_field("counting", DataType::Utf8, "rainflow rule: astm, four_point or closed"),
        plain_field("residue", DataType::Utf8, "residue rule in effect: half, ignore or repeat"),
        si_field("gate_pa", DataType::Float64, "hysteresis gate: excursions of at most this are ignored"),
        opt("class_count", DataType::Int64, None, "number of classes; null when counting on exact values"),
        opt("class_width_pa", DataType::Float64, Some("Pa"), "class width; null without classes"),
        opt("class_lower_pa", DataType::Float64, Some("Pa"), "lower limit of the first class; null without classes"),
        plain_field("duration_convention", DataType::Utf8, "samples (n x mean spacing) or span (t_last - t_first)"),
    ]))
}

/// `fatigue_settings` rows, one per location, with the unit the history was given in and the
/// equivalent method actually used.
pub fn settings_batch(rows: &[(&Location, StressUnit, &str)]) -> Result<RecordBatch, arrow::error::ArrowError> {
    let st = |f: &dyn Fn(&Location, StressUnit, &str) -> String| -> ArrayRef {
        strings(rows.iter().map(|(l, u, e)| f(l, *u, e)))
    };
    let opt = |v: Vec<Option<f64>>| -> ArrayRef { Arc::new(Float64Array::from(v)) };
    let tail = |t: TailRule| match t {
        TailRule::Cutoff => "cutoff",
        TailRule::Haibach => "haibach",
        TailRule::Extrapolate => "extrapolate",
    };
    RecordBatch::try_new(
        settings_schema(),
        vec![
            st(&|l, _, _| l.name.clone()),
            st(&|_, _, e| e.to_string()),
            st(&|_, u, _| u.symbol().to_string()),
            st(&|l, _, _| l.sn_label.clone()),
            st(&|l, _, _| {
                match l.model.curve.measure() {
                    StressMeasure::Amplitude => "amplitude",
                    StressMeasure::Range => "range",
                }
                .to_string()
            }),
            opt(rows.iter().map(|(l, _, _)| Some(l.model.curve.knee_stress()).filter(|k| *k > 0.0)).collect()),
            st(&|l, _, _| tail(l.model.curve.tail()).to_string()),
            st(&|l, _, _| l.config.mean_stress.name().to_string()),
            st(&|l, _, _| {
                match l.config.compressive_mean {
                    CompressiveMean::NoCredit => "no_credit",
                    CompressiveMean::Formula => "formula",
                }
                .to_string()
            }),
            opt(rows.iter().map(|(l, _, _)| l.config.ultimate_strength_pa).collect()),
            opt(rows.iter().map(|(l, _, _)| l.config.yield_strength_pa).collect()),
            st(&|l, _, _| {
                match l.config.counting {
                    CountingMode::Astm => "astm",
                    CountingMode::FourPoint => "four_point",
                    CountingMode::Closed => "closed",
                }
                .to_string()
            }),
            st(&|l, _, _| l.residue().name().to_string()),
            floats(rows.iter().map(|(l, _, _)| l.rainflow.gate)),
            Arc::new(Int64Array::from(
                rows.iter().map(|(l, _, _)| l.classes.map(|g| g.count() as i64)).collect::<Vec<_>>(),
            )),
            opt(rows.iter().map(|(l, _, _)| l.classes.map(|g| g.width())).collect()),
            opt(rows.iter().map(|(l, _, _)| l.classes.map(|g| g.lower())).collect()),
            st(&|l, _, _| l.config.duration.name().to_string()),
        ],
    )
}
