//! Fatigue domain library: rainflow counting, mean-stress correction, S–N curves, Miner damage,
//! stresses at a monitored location, equivalent stresses and critical-plane (Findley) assessment.
//!
//! Units: SI throughout. Stresses are in Pa, forces in N, moments in N·m, lengths in m, time in s.
//! Life in hours is `f64::INFINITY` when the accumulated damage is zero.
//!
//! Which item for which job:
//! - a stress history → cycles: [`count_cycles`] (ASTM), [`count_closed`] (repeating block),
//!   [`RainflowCounter`] (chunks), [`CycleSink`] / [`CycleStats`] / [`RangeMeanMatrix`] (no `Vec`);
//!   the residue rule is [`Residue`] (half cycles, ignored, or repeated into full cycles).
//! - class-based counting on a fixed grid with a hysteresis filter, and its from–to matrix:
//!   [`ClassGrid`], [`count_classed`], [`RainflowMatrix`].
//! - S–N curves from any of the everyday forms (Basquin S = a·N^b, N = 1/(ε·S^β), N·S^m = K,
//!   DNV, tables) with the unit of their constants explicit: [`SnCurve`], [`SnCurveSpec`], [`StressUnit`].
//! - cycles → damage: [`SnCurve`] + [`MeanStress`] in a [`DamageModel`], then [`DamageSummary`].
//! - six section loads → stresses: [`NominalStressRoute`] or [`InfluenceMatrix`], then
//!   [`signed_von_mises`], [`shigley_combined`] or [`findley`].
//! - one monitored location, configured as a location file writes it ([`LocationConfig`]),
//!   checked into a [`Location`]: loads → stresses → equivalent history → cycles → damage
//!   ([`Location::assess`], [`Location::assess_loads`]); a (run, location) series with its
//!   duration and damage rate ([`run_series`] → [`RunResult`]), rates over runs ([`damage_rates`]);
//!   the curve's name in the datasets ([`sn_label`]).
//! - the thesis's Appendix A hand calculation, as written and corrected: [`thesis_appendix_a`].
//!
//! # Example
//!
//! Damage rate of a bending history at the pipe surface, with the Shigley curve of a 460 MPa steel
//! and Gerber's mean-stress correction, counted without materialising the cycles:
//!
//! ```
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! use drilltwin::fatigue::*;
//!
//! let s_ut = 460e6; // Pa
//! let s_e = shigley_endurance_limit(s_ut, &MarinFactors::surface_only(SurfaceFinish::MachinedOrColdDrawn))?;
//! let model = DamageModel::new(
//!     SnCurve::shigley(s_ut, s_e, 0.9)?,
//!     MeanStress::new(MeanStressMethod::Gerber { ultimate_strength: s_ut }),
//! )?;
//! // 10 s at 1 kHz of 250 MPa bending on a 20 MPa mean.
//! let stress: Vec<f64> = (0..10_000).map(|k| 20e6 + 250e6 * (0.05 * k as f64).sin()).collect();
//! let mut acc = model.accumulator();
//! count_with(&stress, RainflowParams::default(), &mut acc)?;
//! let summary = DamageSummary::new(acc.finish()?, 10.0)?;
//! assert!(summary.life_hours.is_finite() && summary.life_hours > 0.0);
//! # Ok(())
//! # }
//! ```

mod assessment;
mod classes;
mod damage;
mod equivalent;
mod error;
mod location;
mod location_config;
mod matrix;
mod mean_stress;
mod rainflow;
mod sn_curve;
mod sn_label;
mod stress;
pub mod thesis_appendix_a;
mod unit;

pub use assessment::{
    Assessment, CycleRow, DamageRate, LoadAssessment, RunResult, damage_rates, duration_from_times, life_hours,
    percentile, run_series,
};
pub use classes::{
    ClassGrid, ClassGridSpec, MAX_CLASSES, MatrixCell, RainflowMatrix, count_classed, count_classed_with,
};
pub use damage::{DamageAccumulator, DamageModel, DamageSummary, miner_damage};
pub use equivalent::{
    FindleyParams, FindleyResult, PlaneShearAmplitude, ShigleyCombined, ShigleyLoads, findley, shigley_combined,
    signed_von_mises, signed_von_mises_tensor,
};
pub use error::{FatigueError, Result};
pub use location::Location;
pub use location_config::{
    ClassesConfig, DurationConvention, EquivalentMethod, Fibre, FindleyConfig, InfluenceConfig, LocationConfig,
    MeanStressName, NominalConfig,
};
pub use matrix::{Bins, FromToMatrix, RangeMeanMatrix};
pub use mean_stress::{CompressiveMean, MeanStress, MeanStressMethod};
pub use rainflow::{
    CountingMode, Cycle, CycleSink, CycleStats, LoopsAndResidue, RainflowCounter, RainflowParams, Residue, Reversal,
    count_closed, count_cycles, count_cycles_with, count_with, four_point, reversals,
};
pub use sn_curve::{
    DnvCurve, MarinFactors, SizeFactor, SnCurve, SnCurveSpec, SnPoint, StressMeasure, SurfaceFinish, TailRule,
    code_aster_from_shigley, shigley_endurance_limit,
};
pub use sn_label::sn_label;
pub use stress::{
    ComponentStresses, FibreLocation, InfluenceMatrix, LOAD_NAMES, LoadHistory, NominalComponents, NominalStressRoute,
    StressConcentration, TransverseShear, TubeSection,
};
pub use unit::{StressUnit, scientific, significant};
