//! What assessing one history gives: the counted history, its cycles and damage
//! ([`Assessment`]), and for one (run, location) series the stresses, duration and damage rate
//! ([`RunResult`], [`run_series`]); the per-location rates over several runs ([`damage_rates`]).

use std::collections::BTreeMap;

use super::{Cycle, FatigueError, Location};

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

impl From<&Cycle> for CycleRow {
    fn from(c: &Cycle) -> Self {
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
    /// Duration \[s\] by the location's [`DurationConvention`](super::DurationConvention).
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

/// Life \[h\] at a damage rate \[1/h\]: 1/rate, `+inf` when the rate is 0.
pub fn life_hours(damage_per_h: f64) -> f64 {
    if damage_per_h == 0.0 { f64::INFINITY } else { 1.0 / damage_per_h }
}

/// The stresses of six section loads at a location and their assessment
/// ([`Location::assess_loads`]).
#[derive(Debug, Clone)]
pub struct LoadAssessment {
    /// Normal stress \[Pa\].
    pub sigma: Vec<f64>,
    /// Shear stress \[Pa\].
    pub tau: Vec<f64>,
    /// Equivalent history, cycles, damage.
    pub assessment: Assessment,
}

impl LoadAssessment {
    /// The result of run `run_id` at `loc`, sampled at `t` and lasting `duration_s`.
    pub fn into_run(self, run_id: String, loc: &Location, t: Vec<f64>, duration_s: f64) -> RunResult {
        RunResult {
            run_id,
            location: loc.name.clone(),
            t,
            sigma: self.sigma,
            tau: self.tau,
            assessment: self.assessment,
            duration_s,
            equivalent_method: loc.config.equivalent.name(),
        }
    }
}

/// Runs one location on one series of loads (channels in the order of
/// [`LOAD_NAMES`](super::LOAD_NAMES)) sampled at `t` \[s\]: stresses, assessment, duration by
/// the location's [`DurationConvention`](super::DurationConvention).
///
/// # Errors
/// [`FatigueError::NonFiniteTime`] or [`FatigueError::TimeNotIncreasing`] for a bad time base,
/// [`FatigueError::TooFewSamples`] below two samples; an error of a load sample is wrapped in
/// [`FatigueError::AtTime`] with the sample's time.
pub fn run_series(loc: &Location, run_id: &str, t: Vec<f64>, loads: &[Vec<f64>; 6]) -> Result<RunResult, FatigueError> {
    if let Some(index) = t.iter().position(|x| !x.is_finite()) {
        return Err(FatigueError::NonFiniteTime { index, value: t[index] });
    }
    if let Some(k) = t.windows(2).position(|w| w[1] <= w[0]) {
        return Err(FatigueError::TimeNotIncreasing { index: k + 1, value: t[k + 1], previous: t[k] });
    }
    let duration_s = loc.config.duration.duration(&t).ok_or(FatigueError::TooFewSamples { found: t.len() })?;
    let stressed = loc.assess_loads(loads).map_err(|e| match e {
        FatigueError::NonFiniteSample { index, .. } if index < t.len() => {
            FatigueError::AtTime { time_s: t[index], error: Box::new(e) }
        }
        e => e,
    })?;
    Ok(stressed.into_run(run_id.to_string(), loc, t, duration_s))
}

/// Damage of the runs of one location, over several runs (one row of `damage_rates`).
#[derive(Debug, Clone, PartialEq)]
pub struct DamageRate {
    /// Location name.
    pub location: String,
    /// Number of runs.
    pub runs: usize,
    /// Total duration \[s\].
    pub duration_s: f64,
    /// Σ cycle counts over the runs.
    pub cycles: f64,
    /// Largest counted range over the runs \[Pa\].
    pub max_range: f64,
    /// Total Miner damage.
    pub damage: f64,
    /// Mean over runs of each run's damage per hour \[1/h\].
    pub damage_per_h: f64,
    /// 10th percentile of the runs' damage per hour \[1/h\].
    pub damage_p10_per_h: f64,
    /// 90th percentile of the runs' damage per hour \[1/h\].
    pub damage_p90_per_h: f64,
}

impl DamageRate {
    /// Life \[h\] at the mean rate ([`life_hours`]).
    pub fn life_h(&self) -> f64 {
        life_hours(self.damage_per_h)
    }
}

/// The runs grouped by location (in name order), each group's [`DamageRate`].
pub fn damage_rates(results: &[&RunResult]) -> Vec<DamageRate> {
    let mut by_loc: BTreeMap<&str, Vec<&RunResult>> = BTreeMap::new();
    for r in results {
        by_loc.entry(r.location.as_str()).or_default().push(r);
    }
    by_loc
        .into_iter()
        .map(|(loc, rs)| {
            let mut rates: Vec<f64> = rs.iter().map(|r| r.damage_per_h()).collect();
            rates.sort_by(f64::total_cmp);
            DamageRate {
                location: loc.to_string(),
                runs: rs.len(),
                duration_s: rs.iter().map(|r| r.duration_s).sum(),
                cycles: rs.iter().map(|r| r.assessment.cycle_count()).sum(),
                max_range: rs.iter().map(|r| r.assessment.max_range()).fold(0.0, f64::max),
                damage: rs.iter().map(|r| r.assessment.damage).sum(),
                damage_per_h: rates.iter().sum::<f64>() / rates.len() as f64,
                damage_p10_per_h: percentile(&rates, 0.1),
                damage_p90_per_h: percentile(&rates, 0.9),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fatigue::location::tests::{config, nominal};
    use crate::fatigue::{DurationConvention, EquivalentMethod, MeanStressName};

    #[test]
    fn percentile_is_numpys_linear_interpolation() {
        // numpy.percentile([1, 2, 3, 4], [0, 10, 50, 90, 100]) = [1, 1.3, 2.5, 3.7, 4]:
        // position q·(n − 1), linear between the neighbours.
        let v = [1.0, 2.0, 3.0, 4.0];
        for (q, want) in [(0.0, 1.0), (0.1, 1.3), (0.5, 2.5), (0.9, 3.7), (1.0, 4.0)] {
            assert!((percentile(&v, q) - want).abs() < 1e-12, "q = {q}: {}", percentile(&v, q));
        }
        assert_eq!(percentile(&[7.0], 0.9), 7.0);
        assert!(percentile(&[], 0.5).is_nan());
    }

    #[test]
    fn duration_is_samples_times_mean_spacing() {
        // 9000 samples at 1 kHz: n·Δt = 9 s (the span t_last − t_first is 8.999 s).
        let t: Vec<f64> = (0..9000).map(|k| k as f64 / 1000.0).collect();
        assert!((duration_from_times(&t).unwrap() - 9.0).abs() < 1e-12);
        assert!((DurationConvention::Samples.duration(&t).unwrap() - 9.0).abs() < 1e-12);
        assert!((DurationConvention::Span.duration(&t).unwrap() - 8.999).abs() < 1e-12);
        // Uneven spacing: n × mean spacing = 3·(4 − 0)/2 = 6 s.
        assert_eq!(duration_from_times(&[0.0, 1.0, 4.0]), Some(6.0));
        assert_eq!(duration_from_times(&[1.0]), None);
        assert_eq!(duration_from_times(&[2.0, 2.0]), None);
        assert_eq!(DurationConvention::Span.duration(&[1.0]), None);
    }

    #[test]
    fn life_is_the_inverse_rate() {
        assert_eq!(life_hours(0.0), f64::INFINITY);
        assert_eq!(life_hours(0.25), 4.0);
    }

    /// An axial-only solid bar of diameter 0.1 m with N·Δσ³ = 10¹² (Δσ range in MPa), no
    /// mean-stress correction.
    fn tube() -> Location {
        let mut config = config(MeanStressName::None, None, EquivalentMethod::SignedVonMises);
        config.nominal = Some(nominal(0.1, 0.0));
        Location::new("bar", config).unwrap()
    }

    /// 5 cycles of axial force ±F with F/A = 100 MPa on a solid bar of diameter 0.1 m, at 1 Hz.
    fn series() -> (Vec<f64>, [Vec<f64>; 6]) {
        let area = std::f64::consts::PI * 0.05f64.powi(2);
        let f: Vec<f64> = (0..11).map(|k| if k % 2 == 0 { -100e6 * area } else { 100e6 * area }).collect();
        let mut loads: [Vec<f64>; 6] = Default::default();
        for ch in loads.iter_mut().take(4) {
            *ch = vec![0.0; f.len()];
        }
        loads[4] = f;
        loads[5] = vec![0.0; 11];
        ((0..11).map(|k| k as f64).collect(), loads)
    }

    #[test]
    fn run_series_by_hand() {
        // σ = ±100 MPa: 5 cycles of Δσ = 200 MPa, D = 5·200³/10¹² = 4e-5. 11 samples at 1 s
        // last 11 s, so damage/h = 4e-5·3600/11 and life = 11/(4e-5·3600) h.
        let loc = tube();
        let (t, loads) = series();
        let r = run_series(&loc, "run-1", t, &loads).unwrap();
        assert_eq!((r.run_id.as_str(), r.location.as_str(), r.equivalent_method), ("run-1", "bar", "signed_von_mises"));
        assert_eq!(r.duration_s, 11.0);
        assert_eq!(r.assessment.cycle_count(), 5.0);
        assert!((r.assessment.max_range() / 200e6 - 1.0).abs() < 1e-12);
        assert!((r.assessment.damage / 4e-5 - 1.0).abs() < 1e-9, "{}", r.assessment.damage);
        assert!((r.damage_per_h() / (4e-5 * 3600.0 / 11.0) - 1.0).abs() < 1e-9);
        // Two such runs at one location: the mean rate, totals, and percentiles of equal rates.
        let rates = damage_rates(&[&r, &r]);
        assert_eq!(rates.len(), 1);
        let d = &rates[0];
        assert_eq!((d.location.as_str(), d.runs, d.duration_s, d.cycles), ("bar", 2, 22.0, 10.0));
        assert!((d.damage / 8e-5 - 1.0).abs() < 1e-9);
        assert_eq!(d.damage_per_h, r.damage_per_h());
        assert_eq!((d.damage_p10_per_h, d.damage_p90_per_h), (r.damage_per_h(), r.damage_per_h()));
        assert!((d.life_h() - 11.0 / (4e-5 * 3600.0)).abs() < 1e-6);
    }

    #[test]
    fn run_series_errors_name_the_sample() {
        let loc = tube();
        let (_, loads) = series();
        let mut t: Vec<f64> = (0..11).map(|k| k as f64).collect();
        t[3] = 2.0;
        let e = run_series(&loc, "r", t, &loads).unwrap_err();
        assert_eq!(e, FatigueError::TimeNotIncreasing { index: 3, value: 2.0, previous: 2.0 });
        assert_eq!(e.to_string(), "t_s is not increasing at sample 3 (2 after 2); rows of a run must be in time order");
        let short: [Vec<f64>; 6] = std::array::from_fn(|_| vec![0.0]);
        assert_eq!(run_series(&loc, "r", vec![0.0], &short).unwrap_err(), FatigueError::TooFewSamples { found: 1 });
        let mut bad = loads.clone();
        bad[4][7] = f64::NAN;
        let e = run_series(&loc, "r", (0..11).map(|k| 0.5 * k as f64).collect(), &bad).unwrap_err();
        assert!(matches!(&e, FatigueError::AtTime { time_s, .. } if *time_s == 3.5), "{e:?}");
        assert!(e.to_string().ends_with(" (t_s = 3.5)"), "{e}");
    }
}
