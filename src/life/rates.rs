//! The stress-history database reduced to damage rates.

use std::collections::BTreeMap;

use super::{LifeError, Result};

/// Damage rates of one (label, location) across the simulated runs.
#[derive(Debug, Clone, PartialEq)]
pub struct RateStats {
    /// Mean damage per hour over the runs (1/h).
    pub mean_per_h: f64,
    /// Damage per hour of each run (1/h); empty when only the mean is known.
    pub runs_per_h: Vec<f64>,
}

impl RateStats {
    /// Rate statistics from per-run rates (1/h); the mean is their average.
    pub fn from_runs(runs_per_h: Vec<f64>) -> Result<Self> {
        check_rates(&runs_per_h)?;
        let mean_per_h =
            if runs_per_h.is_empty() { 0.0 } else { runs_per_h.iter().sum::<f64>() / runs_per_h.len() as f64 };
        Ok(RateStats { mean_per_h, runs_per_h })
    }
}

fn check_rates(rates: &[f64]) -> Result<()> {
    for &r in rates {
        if !(r.is_finite() && r >= 0.0) {
            return Err(LifeError::InvalidParameter {
                name: "damage_per_h",
                value: r,
                reason: "damage rates must be finite and non-negative",
            });
        }
    }
    Ok(())
}

/// Damage per hour per (label, location): the thesis's database keyed by vibration state.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DamageRateTable {
    labels: Vec<String>,
    rates: BTreeMap<(String, String), RateStats>,
}

impl DamageRateTable {
    /// A table over `labels` (the classifier's label order, used to read posteriors).
    pub fn new(labels: Vec<String>) -> Self {
        DamageRateTable { labels, rates: BTreeMap::new() }
    }

    /// Sets the rates of `label` at `location`.
    pub fn insert(&mut self, label: &str, location: &str, stats: RateStats) -> Result<()> {
        check_rates(&[stats.mean_per_h])?;
        check_rates(&stats.runs_per_h)?;
        if !self.labels.iter().any(|l| l == label) {
            self.labels.push(label.to_string());
        }
        self.rates.insert((label.to_string(), location.to_string()), stats);
        Ok(())
    }

    /// Labels in posterior order.
    pub fn labels(&self) -> &[String] {
        &self.labels
    }

    /// Locations with at least one rate, sorted.
    pub fn locations(&self) -> Vec<String> {
        let mut l: Vec<String> = self.rates.keys().map(|(_, loc)| loc.clone()).collect();
        l.dedup();
        l.sort();
        l.dedup();
        l
    }

    /// Rates of one label at one location.
    pub fn get(&self, label: &str, location: &str) -> Result<&RateStats> {
        self.rates
            .get(&(label.to_string(), location.to_string()))
            .ok_or_else(|| LifeError::MissingRate { label: label.into(), location: location.into() })
    }

    /// The largest mean rate at a location over all labels (the conservative
    /// rate for windows the classifier could not name).
    pub fn max_rate(&self, location: &str) -> f64 {
        self.rates.iter().filter(|((_, loc), _)| loc == location).map(|(_, s)| s.mean_per_h).fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn negative_rates_are_rejected() {
        assert!(RateStats::from_runs(vec![1e-6, -1e-6]).is_err());
        assert!(RateStats::from_runs(vec![f64::NAN]).is_err());
    }

    #[test]
    fn missing_rate_names_label_and_location() {
        let t = DamageRateTable::new(vec!["normal".into()]);
        let e = t.get("normal", "bit_sub").unwrap_err();
        assert!(e.to_string().contains("`normal`") && e.to_string().contains("`bit_sub`"));
    }

    #[test]
    fn mean_of_runs() {
        let s = RateStats::from_runs(vec![1.0, 2.0, 6.0]).unwrap();
        assert_eq!(s.mean_per_h, 3.0);
    }
}
