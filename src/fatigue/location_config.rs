//! The settings of one monitored location, as a location file (`datasets/locations/*.toml`)
//! writes them: stress route, strengths, S–N curve, mean-stress correction, equivalent-stress
//! method, counting rule and duration convention. Plain serde types; [`Location`](super::Location)
//! checks them.

use serde::{Deserialize, Serialize};

use super::{
    CompressiveMean, CountingMode, FindleyParams, PlaneShearAmplitude, Residue, SnCurveSpec, TailRule, TransverseShear,
    duration_from_times,
};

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

impl FindleyConfig {
    /// The Findley parameters these options stand for.
    pub fn params(&self) -> FindleyParams {
        FindleyParams { k: self.k, step_deg: self.step_deg, shear_amplitude: self.shear_amplitude }
    }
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
