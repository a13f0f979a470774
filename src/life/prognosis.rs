//! Damage and remaining life from classified windows and the damage-rate table.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::{DamageRateTable, LifeError, Result};

/// One classified stretch of a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct ClassifiedWindow {
    /// Time the window stands for (s). With overlapping windows, pass the hop,
    /// so the windows of a recording add up to its duration.
    pub duration_s: f64,
    /// Predicted label, `None` for `unknown`.
    pub label: Option<String>,
    /// Posterior probability of each label, in [`DamageRateTable::labels`]
    /// order; empty when only the hard label is known.
    pub posterior: Vec<f64>,
    /// The window's own mean damage rate of each label at the location (1/h, table label
    /// order), from the operating-point database ([`super::OperatingPointRates`]); empty: the
    /// table's means. With these, the table's runs give only the run-to-run spread, as each
    /// run's rate relative to the table's mean.
    pub rates_per_h: Vec<f64>,
}

impl ClassifiedWindow {
    /// A window with the table's rates.
    pub fn new(duration_s: f64, label: Option<String>, posterior: Vec<f64>) -> Self {
        ClassifiedWindow { duration_s, label, posterior, rates_per_h: Vec::new() }
    }

    /// Mean rate of table label `k` (named `label`) at `location` for this window.
    fn mean_rate(&self, k: usize, label: &str, table: &DamageRateTable, location: &str) -> Result<f64> {
        match self.rates_per_h.get(k) {
            Some(&r) => Ok(r),
            None => Ok(table.get(label, location)?.mean_per_h),
        }
    }

    /// The largest mean rate of any label for this window (the conservative rate of `unknown`).
    fn max_rate(&self, table: &DamageRateTable, location: &str) -> f64 {
        if self.rates_per_h.is_empty() {
            table.max_rate(location)
        } else {
            self.rates_per_h.iter().copied().fold(0.0, f64::max)
        }
    }

    /// The rate of label `k` in a Monte Carlo sample that drew the run rate `run` of a label
    /// whose table mean is `mean`.
    fn sampled_rate(&self, k: usize, run: f64, mean: f64) -> f64 {
        match self.rates_per_h.get(k) {
            None => run,
            Some(&r) if mean > 0.0 => r * run / mean,
            Some(&r) => r,
        }
    }
}

/// What damage rate a window classified `unknown` gets.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum UnknownPolicy {
    /// The largest rate of any label at that location: conservative, since an
    /// unknown state may be a formation or fault the database has never seen.
    #[default]
    Conservative,
    /// Use the posterior anyway, as if the window had been classified.
    Posterior,
    /// Treat it as this label (e.g. `normal`).
    AsLabel(String),
}

/// Parameters of the prognosis.
#[derive(Debug, Clone, PartialEq)]
pub struct LifeParams {
    /// Weight each window's rate by its posterior (true) or use the predicted label only.
    pub use_posterior: bool,
    /// Rate for `unknown` windows.
    pub unknown: UnknownPolicy,
    /// Monte Carlo samples for the percentiles (default 2000).
    pub samples: usize,
    /// Standard deviation of log10 of fatigue life at a given stress: the S–N
    /// scatter (default 0.2, the DNV-RP-C203 value for its curves).
    pub sn_scatter_log10_sd: f64,
    /// Seed of the Monte Carlo draws.
    pub seed: u64,
}

impl Default for LifeParams {
    fn default() -> Self {
        LifeParams {
            use_posterior: true,
            unknown: UnknownPolicy::Conservative,
            samples: 2000,
            sn_scatter_log10_sd: 0.2,
            seed: 42,
        }
    }
}

impl LifeParams {
    fn check(&self) -> Result<()> {
        if self.samples == 0 {
            return Err(LifeError::InvalidParameter {
                name: "samples",
                value: 0.0,
                reason: "at least one Monte Carlo sample is needed",
            });
        }
        if !(self.sn_scatter_log10_sd.is_finite() && self.sn_scatter_log10_sd >= 0.0) {
            return Err(LifeError::InvalidParameter {
                name: "sn_scatter_log10_sd",
                value: self.sn_scatter_log10_sd,
                reason: "must be finite and non-negative",
            });
        }
        Ok(())
    }
}

fn check_window(i: usize, w: &ClassifiedWindow, table: &DamageRateTable) -> Result<()> {
    if !(w.duration_s.is_finite() && w.duration_s >= 0.0) {
        return Err(LifeError::InvalidParameter {
            name: "duration_s",
            value: w.duration_s,
            reason: "window durations must be finite and non-negative",
        });
    }
    if !w.posterior.is_empty() && w.posterior.len() != table.labels().len() {
        return Err(LifeError::PosteriorShape { window: i, got: w.posterior.len(), expected: table.labels().len() });
    }
    if !w.rates_per_h.is_empty() && w.rates_per_h.len() != table.labels().len() {
        return Err(LifeError::PosteriorShape { window: i, got: w.rates_per_h.len(), expected: table.labels().len() });
    }
    if w.rates_per_h.iter().any(|r| !(r.is_finite() && *r >= 0.0)) {
        return Err(LifeError::InvalidParameter {
            name: "rates_per_h",
            value: w.rates_per_h.iter().copied().find(|r| !(r.is_finite() && *r >= 0.0)).unwrap_or(f64::NAN),
            reason: "window damage rates must be finite and non-negative",
        });
    }
    Ok(())
}

/// Expected damage at `location` of a window sequence: Σ hours × rate, with the
/// rate averaged over the posterior when `use_posterior` is set.
pub fn expected_damage(
    windows: &[ClassifiedWindow],
    table: &DamageRateTable,
    location: &str,
    params: &LifeParams,
) -> Result<f64> {
    let mut damage = 0.0;
    for (i, w) in windows.iter().enumerate() {
        check_window(i, w, table)?;
        damage += w.duration_s / 3600.0 * window_rate(w, table, location, params)?;
    }
    Ok(damage)
}

fn window_rate(w: &ClassifiedWindow, table: &DamageRateTable, location: &str, params: &LifeParams) -> Result<f64> {
    let labels = table.labels();
    let index = |l: &str| {
        labels
            .iter()
            .position(|x| x == l)
            .ok_or_else(|| LifeError::MissingRate { label: l.into(), location: location.into() })
    };
    let posterior_rate = |w: &ClassifiedWindow| -> Result<f64> {
        let mut r = 0.0;
        for (k, (p, label)) in w.posterior.iter().zip(labels).enumerate() {
            if *p > 0.0 {
                r += p * w.mean_rate(k, label, table, location)?;
            }
        }
        Ok(r)
    };
    match &w.label {
        None => match &params.unknown {
            UnknownPolicy::Conservative => Ok(w.max_rate(table, location)),
            UnknownPolicy::AsLabel(l) => w.mean_rate(index(l)?, l, table, location),
            UnknownPolicy::Posterior if !w.posterior.is_empty() => posterior_rate(w),
            UnknownPolicy::Posterior => Ok(w.max_rate(table, location)),
        },
        Some(label) if !params.use_posterior || w.posterior.is_empty() => {
            w.mean_rate(index(label)?, label, table, location)
        }
        Some(_) => posterior_rate(w),
    }
}

/// Percentiles of the damage of a window sequence (dimensionless Miner damage).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DamagePercentiles {
    /// Monte Carlo mean.
    pub mean: f64,
    /// 10th percentile.
    pub p10: f64,
    /// Median.
    pub p50: f64,
    /// 90th percentile.
    pub p90: f64,
}

/// Damage percentiles by Monte Carlo. Each sample draws
/// 1. every window's label from its posterior (or takes the predicted label),
/// 2. for every label one simulated run's rate from the database (the same run
///    for all windows of that label in a sample: drilling conditions persist),
/// 3. one S–N scatter factor 10^(σ·z), z ~ N(0, 1), applied to the total,
///    because damage is inversely proportional to cycles to failure. The S–N
///    curve is taken as the median curve, so the factor's median is 1.
///
/// Life percentiles follow by inversion: life P10 comes from damage P90.
pub fn damage_percentiles(
    windows: &[ClassifiedWindow],
    table: &DamageRateTable,
    location: &str,
    params: &LifeParams,
) -> Result<DamagePercentiles> {
    params.check()?;
    for (i, w) in windows.iter().enumerate() {
        check_window(i, w, table)?;
    }
    let labels = table.labels();
    // Per label: the runs' rates (or the mean alone).
    let mut run_rates: Vec<Vec<f64>> = Vec::with_capacity(labels.len());
    let mut means: Vec<f64> = Vec::with_capacity(labels.len());
    for l in labels {
        run_rates.push(match table.get(l, location) {
            Ok(s) if !s.runs_per_h.is_empty() => s.runs_per_h.clone(),
            Ok(s) => vec![s.mean_per_h],
            Err(_) => Vec::new(), // only an error if a window needs it
        });
        means.push(table.get(l, location).map(|s| s.mean_per_h).unwrap_or(f64::NAN));
    }
    let label_index = |l: &str| labels.iter().position(|x| x == l);
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    let mut totals = Vec::with_capacity(params.samples);
    let mut chosen_rate = vec![0.0; labels.len()];
    for _ in 0..params.samples {
        for (k, rates) in run_rates.iter().enumerate() {
            chosen_rate[k] = if rates.is_empty() { f64::NAN } else { rates[rng.random_range(0..rates.len())] };
        }
        let mut total = 0.0;
        for w in windows {
            let rate_of = |k: usize| -> Result<f64> {
                let r = chosen_rate[k];
                if r.is_nan() {
                    Err(LifeError::MissingRate { label: labels[k].clone(), location: location.into() })
                } else {
                    Ok(w.sampled_rate(k, r, means[k]))
                }
            };
            let hours = w.duration_s / 3600.0;
            let draw_posterior = |rng: &mut ChaCha8Rng| -> usize {
                let u: f64 = rng.random::<f64>() * w.posterior.iter().sum::<f64>();
                let mut acc = 0.0;
                for (k, p) in w.posterior.iter().enumerate() {
                    acc += p;
                    if u < acc {
                        return k;
                    }
                }
                w.posterior.len() - 1
            };
            let rate = match &w.label {
                None => match &params.unknown {
                    UnknownPolicy::Conservative => w.max_rate(table, location),
                    UnknownPolicy::AsLabel(l) => rate_of(
                        label_index(l)
                            .ok_or_else(|| LifeError::MissingRate { label: l.clone(), location: location.into() })?,
                    )?,
                    UnknownPolicy::Posterior if !w.posterior.is_empty() => rate_of(draw_posterior(&mut rng))?,
                    UnknownPolicy::Posterior => w.max_rate(table, location),
                },
                Some(l) if !params.use_posterior || w.posterior.is_empty() => rate_of(
                    label_index(l)
                        .ok_or_else(|| LifeError::MissingRate { label: l.clone(), location: location.into() })?,
                )?,
                Some(_) => rate_of(draw_posterior(&mut rng))?,
            };
            total += hours * rate;
        }
        let z: f64 = StandardNormal.sample(&mut rng);
        totals.push(total * 10f64.powf(params.sn_scatter_log10_sd * z));
    }
    totals.sort_by(f64::total_cmp);
    Ok(DamagePercentiles {
        mean: totals.iter().sum::<f64>() / totals.len() as f64,
        p10: quantile(&totals, 0.1),
        p50: quantile(&totals, 0.5),
        p90: quantile(&totals, 0.9),
    })
}

/// Type-7 (linear) quantile of sorted values.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let h = (sorted.len() - 1) as f64 * q;
    let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

/// Remaining life in hours of a component with `damage` accumulated so far
/// (prior damage included) that keeps accumulating `rate_per_h`. Zero once
/// the damage reaches 1; infinite when the rate is zero.
pub fn remaining_life_h(damage: f64, rate_per_h: f64) -> f64 {
    let left = (1.0 - damage).max(0.0);
    if left == 0.0 {
        0.0
    } else if rate_per_h <= 0.0 {
        f64::INFINITY
    } else {
        left / rate_per_h
    }
}

/// Name under which [`damage_by_label`] reports the damage of `unknown` windows.
pub const UNKNOWN_LABEL: &str = "unknown";

/// The expected damage of [`expected_damage`] split by label: each classified
/// window's share `p_l · rate(l)` goes to label `l` (all of it to the predicted
/// label without posteriors); every `unknown` window's damage, whatever rate
/// the policy gives it, goes to [`UNKNOWN_LABEL`]. Entries follow the table's
/// label order, then `unknown`; labels without damage are included (0). The
/// entries sum to [`expected_damage`].
pub fn damage_by_label(
    windows: &[ClassifiedWindow],
    table: &DamageRateTable,
    location: &str,
    params: &LifeParams,
) -> Result<Vec<(String, f64)>> {
    let labels = table.labels();
    let mut by = vec![0.0; labels.len() + 1];
    for (i, w) in windows.iter().enumerate() {
        check_window(i, w, table)?;
        let hours = w.duration_s / 3600.0;
        match &w.label {
            None => by[labels.len()] += hours * window_rate(w, table, location, params)?,
            Some(l) if !params.use_posterior || w.posterior.is_empty() => {
                let k = labels
                    .iter()
                    .position(|x| x == l)
                    .ok_or_else(|| LifeError::MissingRate { label: l.clone(), location: location.into() })?;
                by[k] += hours * w.mean_rate(k, l, table, location)?;
            }
            Some(_) => {
                for (k, p) in w.posterior.iter().enumerate() {
                    if *p > 0.0 {
                        by[k] += hours * p * w.mean_rate(k, &labels[k], table, location)?;
                    }
                }
            }
        }
    }
    Ok(labels.iter().cloned().chain([UNKNOWN_LABEL.to_string()]).zip(by).collect())
}

/// Damage and remaining life of one component after a batch of recordings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ComponentPrognosis {
    /// Prior damage plus the batch's expected damage.
    pub cumulative_damage: f64,
    /// The batch's expected damage per hour of classified time (1/h): the recent rate.
    pub rate_per_h: f64,
    /// `(1 − cumulative) / rate` (see [`remaining_life_h`]).
    pub remaining_life_h: f64,
    /// Remaining life at the batch's damage P90 (the pessimistic 10th percentile of life).
    pub remaining_life_p10_h: f64,
    /// Remaining life at the batch's damage P50.
    pub remaining_life_p50_h: f64,
    /// Remaining life at the batch's damage P10.
    pub remaining_life_p90_h: f64,
}

/// Prognosis of a component with `prior_damage` that accumulated `batch_damage`
/// (expected) with percentiles `batch` over `hours` of classified operation,
/// assuming it keeps being loaded as in the batch. A batch damage `D` gives the
/// rate `D / hours` and the life `(1 − prior − D) · hours / D`, which falls as
/// `D` grows, so life percentiles are damage percentiles mapped in reverse order.
pub fn component_prognosis(
    prior_damage: f64,
    batch_damage: f64,
    batch: &DamagePercentiles,
    hours: f64,
) -> Result<ComponentPrognosis> {
    if !(prior_damage.is_finite() && prior_damage >= 0.0) {
        return Err(LifeError::InvalidParameter {
            name: "prior_damage",
            value: prior_damage,
            reason: "must be finite and non-negative (Miner damage, failure at 1)",
        });
    }
    if !(hours.is_finite() && hours >= 0.0) {
        return Err(LifeError::InvalidParameter {
            name: "hours",
            value: hours,
            reason: "must be finite and non-negative",
        });
    }
    let rate = |d: f64| if hours > 0.0 { d / hours } else { 0.0 };
    let life = |d: f64| remaining_life_h(prior_damage + d, rate(d));
    Ok(ComponentPrognosis {
        cumulative_damage: prior_damage + batch_damage,
        rate_per_h: rate(batch_damage),
        remaining_life_h: life(batch_damage),
        remaining_life_p10_h: life(batch.p90),
        remaining_life_p50_h: life(batch.p50),
        remaining_life_p90_h: life(batch.p10),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::life::RateStats;

    fn table() -> DamageRateTable {
        let mut t = DamageRateTable::new(vec!["normal".into(), "whirl_high".into()]);
        t.insert("normal", "bit_sub", RateStats::from_runs(vec![1e-6, 3e-6]).unwrap()).unwrap();
        t.insert("whirl_high", "bit_sub", RateStats::from_runs(vec![1e-3]).unwrap()).unwrap();
        t
    }

    fn w(label: Option<&str>, posterior: Vec<f64>) -> ClassifiedWindow {
        ClassifiedWindow::new(3600.0, label.map(String::from), posterior)
    }

    #[test]
    fn hard_labels_sum_hours_times_rates() {
        let p = LifeParams { use_posterior: false, ..Default::default() };
        let d = expected_damage(&[w(Some("normal"), vec![]), w(Some("whirl_high"), vec![])], &table(), "bit_sub", &p)
            .unwrap();
        assert!((d - (2e-6 + 1e-3)).abs() < 1e-15);
    }

    #[test]
    fn posterior_weights_the_rates() {
        let d = expected_damage(&[w(Some("normal"), vec![0.75, 0.25])], &table(), "bit_sub", &LifeParams::default())
            .unwrap();
        assert!((d - (0.75 * 2e-6 + 0.25 * 1e-3)).abs() < 1e-15);
    }

    #[test]
    fn unknown_windows_get_the_largest_rate_by_default() {
        let d = expected_damage(&[w(None, vec![])], &table(), "bit_sub", &LifeParams::default()).unwrap();
        assert_eq!(d, 1e-3);
        let p = LifeParams { unknown: UnknownPolicy::AsLabel("normal".into()), ..Default::default() };
        assert!((expected_damage(&[w(None, vec![])], &table(), "bit_sub", &p).unwrap() - 2e-6).abs() < 1e-18);
    }

    #[test]
    fn percentiles_bracket_the_expectation_and_collapse_without_scatter() {
        let windows = vec![w(Some("normal"), vec![0.9, 0.1]); 50];
        let expected = expected_damage(&windows, &table(), "bit_sub", &LifeParams::default()).unwrap();
        let p = damage_percentiles(&windows, &table(), "bit_sub", &LifeParams::default()).unwrap();
        assert!(p.p10 < p.p50 && p.p50 < p.p90, "{p:?}");
        // The S–N curve is the median life, so the scatter factor has median 1
        // and mean exp((σ ln 10)²/2) = 1.112 for σ = 0.2.
        let lognormal_mean = ((0.2 * std::f64::consts::LN_10).powi(2) / 2.0).exp();
        assert!((p.mean / (expected * lognormal_mean) - 1.0).abs() < 0.05, "{p:?} vs {expected}");
        // Certain labels, one run per label, no scatter: every sample is the expectation.
        let mut t = DamageRateTable::new(vec!["normal".into()]);
        t.insert("normal", "x", RateStats::from_runs(vec![2e-6]).unwrap()).unwrap();
        let p0 = LifeParams { sn_scatter_log10_sd: 0.0, ..Default::default() };
        let ws = vec![ClassifiedWindow::new(7200.0, Some("normal".into()), vec![1.0])];
        let q = damage_percentiles(&ws, &t, "x", &p0).unwrap();
        assert!((q.p10 - 4e-6).abs() < 1e-18 && (q.p90 - 4e-6).abs() < 1e-18, "{q:?}");
    }

    #[test]
    fn sn_scatter_spreads_log_normally() {
        let mut t = DamageRateTable::new(vec!["normal".into()]);
        t.insert("normal", "x", RateStats::from_runs(vec![1.0]).unwrap()).unwrap();
        let ws = vec![ClassifiedWindow::new(3600.0, Some("normal".into()), vec![])];
        let p = LifeParams { samples: 20000, sn_scatter_log10_sd: 0.2, ..Default::default() };
        let q = damage_percentiles(&ws, &t, "x", &p).unwrap();
        // log10 D ~ N(0, 0.2): P90 = 10^(1.2816·0.2).
        assert!((q.p90.log10() - 1.2816 * 0.2).abs() < 0.01, "{q:?}");
        assert!(q.p50.log10().abs() < 0.01, "{q:?}");
    }

    #[test]
    fn window_rates_replace_the_table_means_and_keep_its_relative_spread() {
        // The table's normal runs are 1e-6 and 3e-6 (mean 2e-6): relative spread 0.5 and 1.5.
        let mut ws = vec![w(Some("normal"), vec![]), w(None, vec![])];
        ws[0].rates_per_h = vec![4e-6, 1e-4];
        ws[1].rates_per_h = vec![4e-6, 1e-4];
        let p = LifeParams { use_posterior: false, sn_scatter_log10_sd: 0.0, ..Default::default() };
        // By hand: 1 h × 4e-6 (the window's own normal rate) + 1 h × 1e-4 (unknown: the
        // window's largest rate, not the table's 1e-3).
        let d = expected_damage(&ws, &table(), "bit_sub", &p).unwrap();
        assert!((d - (4e-6 + 1e-4)).abs() < 1e-18, "{d}");
        let by = damage_by_label(&ws, &table(), "bit_sub", &p).unwrap();
        assert!((by[0].1 - 4e-6).abs() < 1e-18 && (by[2].1 - 1e-4).abs() < 1e-18, "{by:?}");
        // Monte Carlo: normal draws 0.5× or 1.5× its window rate, so the total is
        // 2e-6 + 1e-4 or 6e-6 + 1e-4.
        let q = damage_percentiles(&ws, &table(), "bit_sub", &p).unwrap();
        assert!((q.p10 - (2e-6 + 1e-4)).abs() < 1e-15 && (q.p90 - (6e-6 + 1e-4)).abs() < 1e-15, "{q:?}");
        let mut short = w(Some("normal"), vec![]);
        short.rates_per_h = vec![1e-6];
        assert!(matches!(expected_damage(&[short], &table(), "bit_sub", &p), Err(LifeError::PosteriorShape { .. })));
    }

    #[test]
    fn remaining_life_edges() {
        assert_eq!(remaining_life_h(0.5, 0.1), 5.0);
        assert_eq!(remaining_life_h(1.2, 0.1), 0.0);
        assert_eq!(remaining_life_h(0.5, 0.0), f64::INFINITY);
    }

    #[test]
    fn bad_inputs_are_errors() {
        let bad = ClassifiedWindow::new(-1.0, Some("normal".into()), vec![]);
        assert!(expected_damage(&[bad], &table(), "bit_sub", &LifeParams::default()).is_err());
        let shape = w(Some("normal"), vec![1.0]);
        assert!(matches!(
            expected_damage(&[shape], &table(), "bit_sub", &LifeParams::default()),
            Err(LifeError::PosteriorShape { .. })
        ));
        assert!(matches!(
            expected_damage(&[w(Some("normal"), vec![])], &table(), "collar", &LifeParams::default()),
            Err(LifeError::MissingRate { .. })
        ));
        let p = LifeParams { samples: 0, ..Default::default() };
        assert!(damage_percentiles(&[], &table(), "bit_sub", &p).is_err());
    }

    #[test]
    fn damage_by_label_splits_the_expectation() {
        let ws = vec![w(Some("normal"), vec![0.75, 0.25]), w(None, vec![]), w(Some("whirl_high"), vec![])];
        let p = LifeParams::default();
        let by = damage_by_label(&ws, &table(), "bit_sub", &p).unwrap();
        // By hand: window 1 gives 0.75·2e-6 to normal and 0.25·1e-3 to whirl_high; window 2 is
        // unknown at the largest rate 1e-3; window 3 has no posterior, so all 1e-3 goes to whirl_high.
        assert_eq!(by.iter().map(|(l, _)| l.as_str()).collect::<Vec<_>>(), ["normal", "whirl_high", "unknown"]);
        assert!((by[0].1 - 1.5e-6).abs() < 1e-18);
        assert!((by[1].1 - (0.25e-3 + 1e-3)).abs() < 1e-15);
        assert!((by[2].1 - 1e-3).abs() < 1e-15);
        let total: f64 = by.iter().map(|x| x.1).sum();
        assert!((total - expected_damage(&ws, &table(), "bit_sub", &p).unwrap()).abs() < 1e-15);
    }

    #[test]
    fn component_prognosis_by_hand() {
        let pc = DamagePercentiles { mean: 0.1, p10: 0.05, p50: 0.1, p90: 0.2 };
        let c = component_prognosis(0.3, 0.1, &pc, 10.0).unwrap();
        assert!((c.cumulative_damage - 0.4).abs() < 1e-15);
        assert!((c.rate_per_h - 0.01).abs() < 1e-15);
        assert!((c.remaining_life_h - 60.0).abs() < 1e-9); // (1 - 0.4) / 0.01
        assert!((c.remaining_life_p10_h - 25.0).abs() < 1e-9); // (1 - 0.5) / 0.02
        assert!((c.remaining_life_p90_h - 130.0).abs() < 1e-9); // (1 - 0.35) / 0.005
        assert!(c.remaining_life_p10_h <= c.remaining_life_p50_h && c.remaining_life_p50_h <= c.remaining_life_p90_h);
        let idle = component_prognosis(0.3, 0.0, &DamagePercentiles { mean: 0.0, p10: 0.0, p50: 0.0, p90: 0.0 }, 0.0);
        assert_eq!(idle.unwrap().remaining_life_h, f64::INFINITY);
        assert!(component_prognosis(-0.1, 0.0, &pc, 1.0).is_err());
    }
}
