//! One design point: simulate the patched string once, assess the monitored locations, and
//! measure the responses.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::{StudyError, glob_match};
use crate::fatigue::{Location, RunResult};
use crate::physics::{InterfaceLoads, StringSpec};
use crate::scenario::{
    ChannelNoise, RunData, RunOptions, RunTiming, ScenarioSpec, TwinSettings, named_interface, simulate_run,
};

/// Simulation settings shared by the points of a study: every design point runs the same seeded
/// scenario sample (common random numbers) with these options.
#[derive(Debug, Clone)]
pub struct StudySim {
    /// Timing, divergence guard and twin settings of every run.
    pub options: RunOptions,
    /// Seed of the scenario sample.
    pub seed: u64,
    /// Which seeded sample of the scenario.
    pub run_index: u64,
}

impl StudySim {
    /// Noise-free runs with the default twin settings.
    pub fn new(timing: RunTiming, max_energy_j: Option<f64>, seed: u64, run_index: u64) -> Self {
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
}

/// One simulated and assessed point.
pub struct PointRun {
    /// The run.
    pub data: RunData,
    /// Fatigue results by location name (the locations given a fatigue location).
    pub fatigue: BTreeMap<String, RunResult>,
    /// Location names in request order (parallel to `data.loads`).
    pub names: Vec<String>,
}

/// Simulates `scenario` on `string` once and assesses `locations` (name, optional fatigue
/// location); `what` names the point in messages and is the run id of the assessment.
pub fn run_point(
    string: &StringSpec,
    scenario: &ScenarioSpec,
    sim: &StudySim,
    locations: &[(String, Option<&Location>)],
    what: &str,
) -> Result<PointRun, StudyError> {
    let built = string.build()?;
    let mut names = Vec::new();
    let mut interfaces = Vec::new();
    for (name, _) in locations {
        let i = named_interface(&built, name)
            .ok_or_else(|| StudyError::NotOnString { location: name.clone(), string: string.name.clone() })?;
        names.push(name.clone());
        interfaces.push(i);
    }
    let sample = scenario.sample(sim.seed, sim.run_index)?;
    let data = simulate_run(string, &sample, &sim.options, &interfaces).map_err(StudyError::Simulation)?;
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
        let r = crate::fatigue::run_series(loc, what, t, &cols).map_err(|source| StudyError::Fatigue {
            what: what.to_string(),
            run_id: what.to_string(),
            location: loc.name.clone(),
            source: Box::new(source),
        })?;
        fatigue.insert(name.clone(), r);
    }
    Ok(PointRun { data, fatigue, names })
}

/// √(mean(M_x² + M_y²)) of a load series (N·m); NaN for an empty series.
pub fn rms_bending(loads: &[InterfaceLoads]) -> f64 {
    if loads.is_empty() {
        return f64::NAN;
    }
    (loads.iter().map(|l| l.bending_xz * l.bending_xz + l.bending_yz * l.bending_yz).sum::<f64>() / loads.len() as f64)
        .sqrt()
}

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
    /// Unit of the value.
    pub fn unit(self) -> &'static str {
        match self {
            ResponseKind::MaxDamageRate => "1/h",
            ResponseKind::RmsBendingMoment => "N*m",
        }
    }

    /// The name in the configuration and in the `kind` column.
    pub fn name(self) -> &'static str {
        match self {
            ResponseKind::MaxDamageRate => "max_damage_rate",
            ResponseKind::RmsBendingMoment => "rms_bending_moment",
        }
    }

    /// The largest value of this response over the locations of `run` matching `glob`, and the
    /// location that gave it (`-inf` and an empty name when none matches). A location without a
    /// fatigue result has a NaN damage rate.
    pub fn measure(self, run: &PointRun, glob: &str) -> (f64, String) {
        max_over_matching(&run.names, glob, |i, name| match self {
            ResponseKind::MaxDamageRate => run.fatigue.get(name).map(|f| f.damage_per_h()).unwrap_or(f64::NAN),
            ResponseKind::RmsBendingMoment => rms_bending(&run.data.loads[i]),
        })
    }
}

/// The largest `value(i, name)` over the `names` matching `glob`, and the name that gave it; the
/// first one wins a tie, NaN values are passed over, and `(-inf, "")` is returned when nothing
/// matches (or every value is NaN).
fn max_over_matching(names: &[String], glob: &str, value: impl Fn(usize, &str) -> f64) -> (f64, String) {
    let mut best = (f64::NEG_INFINITY, String::new());
    for (i, name) in names.iter().enumerate() {
        if !glob_match(glob, name) {
            continue;
        }
        let v = value(i, name);
        if v > best.0 {
            best = (v, name.clone());
        }
    }
    best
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

impl Transform {
    /// The transformed value; `None` when it has none (log10 of a value ≤ 0).
    pub fn forward(self, v: f64) -> Option<f64> {
        match self {
            Transform::None => Some(v),
            Transform::Log10 if v > 0.0 => Some(v.log10()),
            Transform::Log10 => None,
        }
    }

    /// The inverse: a fitted (transformed) value back in response units.
    pub fn inverse(self, v: f64) -> f64 {
        match self {
            Transform::None => v,
            Transform::Log10 => 10f64.powf(v),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn loads(m: &[(f64, f64)]) -> Vec<InterfaceLoads> {
        m.iter().map(|&(x, y)| InterfaceLoads { bending_xz: x, bending_yz: y, ..Default::default() }).collect()
    }

    #[test]
    fn rms_bending_by_hand() {
        // (3² + 4²) = 25 and (0² + 0²) = 0: mean 12.5, root √12.5.
        assert_eq!(rms_bending(&loads(&[(3.0, 4.0), (0.0, 0.0)])), 12.5f64.sqrt());
        assert_eq!(rms_bending(&loads(&[(-6.0, 8.0)])), 10.0);
        assert!(rms_bending(&[]).is_nan());
    }

    #[test]
    fn the_maximum_over_matching_locations() {
        let names: Vec<String> = ["collar_1", "collar_2", "bit_sub", "collar_3"].map(String::from).to_vec();
        let v = [1.0, 3.0, 10.0, 3.0];
        // bit_sub (10) does not match; collar_2 and collar_3 tie at 3, the first wins.
        assert_eq!(max_over_matching(&names, "collar_*", |i, _| v[i]), (3.0, "collar_2".to_string()));
        assert_eq!(max_over_matching(&names, "*", |i, _| v[i]), (10.0, "bit_sub".to_string()));
        let nan_first = |i: usize, _: &str| if i == 0 { f64::NAN } else { v[i] };
        assert_eq!(max_over_matching(&names, "collar_?", nan_first), (3.0, "collar_2".to_string()));
        assert_eq!(max_over_matching(&names, "pipe*", |i, _| v[i]), (f64::NEG_INFINITY, String::new()));
        assert_eq!(max_over_matching(&names, "collar_1", |_, _| f64::NAN), (f64::NEG_INFINITY, String::new()));
    }

    #[test]
    fn the_error_stays_small() {
        assert!(std::mem::size_of::<StudyError>() <= 88, "{}", std::mem::size_of::<StudyError>());
    }

    #[test]
    fn transforms_round_trip() {
        assert_eq!(Transform::Log10.forward(1000.0), Some(3.0));
        assert_eq!(Transform::Log10.forward(0.0), None);
        assert_eq!(Transform::Log10.forward(-1.0), None);
        assert_eq!(Transform::Log10.inverse(-2.0), 0.01);
        assert_eq!(Transform::None.forward(-1.0), Some(-1.0));
        assert_eq!(Transform::None.inverse(-1.0), -1.0);
        assert_eq!(ResponseKind::MaxDamageRate.unit(), "1/h");
        assert_eq!(ResponseKind::RmsBendingMoment.name(), "rms_bending_moment");
    }
}
