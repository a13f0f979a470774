//! Sequence-aware damage: the labels' stress histories concatenated in the
//! classified order and counted as one history.
//!
//! Summing damage rates treats each state as if it were repeated forever on
//! its own. A history that alternates between states with different mean
//! stress (a bit-bounce burst between normal drilling, say) has large cycles
//! that span the transitions; a rate sum never sees them. Counting the
//! concatenation sees them, at the price of needing the stress histories
//! rather than only the rates. For a single state the two agree up to the
//! residue of the rate's own counting.

use std::collections::BTreeMap;

use crate::fatigue::{DamageModel, RainflowCounter, RainflowParams};

use super::{ClassifiedWindow, DamageRateTable, LifeError, Result, UnknownPolicy};

/// A representative stress history of one label at one location.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LabelHistory<'a> {
    /// Equivalent stress samples (Pa).
    pub stress_pa: &'a [f64],
    /// Their sample rate (Hz).
    pub sample_rate_hz: f64,
}

/// The classified order of a batch as (label, duration in s) segments for [`sequence_damage`]:
/// consecutive windows of one label merge into one segment. A window classified `unknown`
/// (`ClassifiedWindow::label` = `None`) takes the label `policy` gives it: `AsLabel(l)` gives `l`;
/// `Posterior` the label of its largest posterior (the first on ties), `posterior_labels` naming
/// the posterior's entries; `Conservative` the label with the largest mean damage rate at
/// `location` in `table`.
pub fn sequence_segments(
    windows: &[ClassifiedWindow],
    policy: &UnknownPolicy,
    posterior_labels: &[String],
    table: &DamageRateTable,
    location: &str,
) -> Result<Vec<(String, f64)>> {
    let most_damaging = || {
        table
            .labels()
            .iter()
            .filter_map(|l| table.get(l, location).ok().map(|s| (l, s.mean_per_h)))
            .fold(None::<(&String, f64)>, |acc, (l, r)| match acc {
                Some((_, best)) if best >= r => acc,
                _ => Some((l, r)),
            })
            .map(|(l, _)| l.clone())
            .ok_or_else(|| LifeError::MissingRate { label: "any label".into(), location: location.to_string() })
    };
    let mut segments: Vec<(String, f64)> = Vec::new();
    for w in windows {
        let label = match &w.label {
            Some(l) => l.clone(),
            None => match policy {
                UnknownPolicy::AsLabel(l) => l.clone(),
                UnknownPolicy::Posterior => {
                    let k = (0..w.posterior.len())
                        .max_by(|&a, &b| w.posterior[a].total_cmp(&w.posterior[b]).then(b.cmp(&a)))
                        .unwrap_or(0);
                    posterior_labels.get(k).cloned().unwrap_or_default()
                }
                UnknownPolicy::Conservative => most_damaging()?,
            },
        };
        match segments.last_mut() {
            Some((l, d)) if *l == label => *d += w.duration_s,
            _ => segments.push((label, w.duration_s)),
        }
    }
    Ok(segments)
}

/// Damage of the concatenation of `segments` (label, duration in s): each
/// segment plays its label's history for its duration, continuing where that
/// label's history left off (wrapping around), and the whole sequence is
/// counted with one streaming rainflow counter whose residue is counted as
/// half cycles at the end.
pub fn sequence_damage(
    segments: &[(String, f64)],
    histories: &BTreeMap<String, LabelHistory<'_>>,
    model: &DamageModel,
) -> Result<f64> {
    let mut counter = RainflowCounter::new(RainflowParams::default())?;
    let mut acc = model.accumulator();
    let mut phase: BTreeMap<&str, usize> = BTreeMap::new();
    for (label, duration_s) in segments {
        let h = histories
            .get(label)
            .ok_or_else(|| LifeError::MissingRate { label: label.clone(), location: "sequence history".into() })?;
        if h.stress_pa.is_empty() || h.sample_rate_hz.is_nan() || h.sample_rate_hz <= 0.0 {
            return Err(LifeError::InvalidParameter {
                name: "sample_rate_hz",
                value: h.sample_rate_hz,
                reason: "a label history needs samples and a positive sample rate",
            });
        }
        if !(duration_s.is_finite() && *duration_s >= 0.0) {
            return Err(LifeError::InvalidParameter {
                name: "duration_s",
                value: *duration_s,
                reason: "must be finite and non-negative",
            });
        }
        let mut left = (duration_s * h.sample_rate_hz).round() as usize;
        let start = phase.entry(label.as_str()).or_insert(0);
        while left > 0 {
            let from = *start % h.stress_pa.len();
            let n = left.min(h.stress_pa.len() - from);
            counter.push(&h.stress_pa[from..from + n], &mut acc)?;
            *start = from + n;
            left -= n;
        }
    }
    counter.finish(&mut acc);
    Ok(acc.finish()?)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn window(label: Option<&str>, duration_s: f64, posterior: Vec<f64>) -> ClassifiedWindow {
        ClassifiedWindow::new(duration_s, label.map(str::to_string), posterior)
    }

    /// Two labels at `x`: normal 1e-6/h, whirl_high 1e-3/h (the conservative choice).
    fn rates() -> DamageRateTable {
        let mut t = DamageRateTable::new(vec!["normal".into(), "whirl_high".into()]);
        t.insert("normal", "x", crate::life::RateStats::from_runs(vec![1e-6]).unwrap()).unwrap();
        t.insert("whirl_high", "x", crate::life::RateStats::from_runs(vec![1e-3]).unwrap()).unwrap();
        t
    }

    #[test]
    fn segments_merge_runs_of_one_label_and_resolve_unknowns_by_the_policy() {
        let labels = vec!["normal".to_string(), "whirl_high".to_string()];
        let ws = [
            window(Some("normal"), 2.0, vec![0.9, 0.1]),
            window(Some("normal"), 2.0, vec![0.8, 0.2]),
            window(None, 1.0, vec![0.7, 0.3]),
            window(Some("whirl_high"), 3.0, vec![0.1, 0.9]),
        ];
        let seg = |p: UnknownPolicy| sequence_segments(&ws, &p, &labels, &rates(), "x").unwrap();
        let owned = |v: &[(&str, f64)]| v.iter().map(|(l, d)| (l.to_string(), *d)).collect::<Vec<_>>();
        // By hand: normal 2 + 2 s, then the unknown window, then whirl_high 3 s.
        assert_eq!(seg(UnknownPolicy::AsLabel("normal".into())), owned(&[("normal", 5.0), ("whirl_high", 3.0)]));
        // Its largest posterior (0.7) is normal's.
        assert_eq!(seg(UnknownPolicy::Posterior), owned(&[("normal", 5.0), ("whirl_high", 3.0)]));
        // The largest rate at `x` is whirl_high's: the unknown second joins the whirl segment.
        assert_eq!(seg(UnknownPolicy::Conservative), owned(&[("normal", 4.0), ("whirl_high", 4.0)]));
        let empty = DamageRateTable::new(vec![]);
        assert!(sequence_segments(&ws, &UnknownPolicy::Conservative, &labels, &empty, "x").is_err());
    }

    use crate::fatigue::{MeanStress, MeanStressMethod, SnCurve, StressMeasure};

    fn model() -> DamageModel {
        // Basquin S_a = a N^b with a = 1000 MPa, b = -0.1: N(S_a) = (S_a/a)^(1/b).
        DamageModel::new(
            SnCurve::basquin(1000e6, -0.1, StressMeasure::Amplitude).unwrap(),
            MeanStress::new(MeanStressMethod::None),
        )
        .unwrap()
    }

    fn cycles_to_failure(amplitude_pa: f64) -> f64 {
        (amplitude_pa / 1000e6).powf(1.0 / -0.1)
    }

    #[test]
    fn transitions_between_steady_states_are_counted() {
        // Two states that are steady on their own (no damage by rate summing),
        // at +100 and -100 MPa. Alternating them gives 200 MPa-range cycles.
        let hi = vec![100e6; 10];
        let lo = vec![-100e6; 10];
        let mut h = BTreeMap::new();
        h.insert("a".to_string(), LabelHistory { stress_pa: &hi, sample_rate_hz: 10.0 });
        h.insert("b".to_string(), LabelHistory { stress_pa: &lo, sample_rate_hz: 10.0 });
        let segments: Vec<(String, f64)> =
            (0..21).map(|i| (if i % 2 == 0 { "a" } else { "b" }.to_string(), 1.0)).collect();
        let d = sequence_damage(&segments, &h, &model()).unwrap();
        // 21 plateaus → 20 reversals' worth: 10 full cycles of amplitude 100 MPa
        // (ASTM with the residue as half cycles gives the same total for an
        // alternating history that starts and ends on the same level).
        let expected = 10.0 / cycles_to_failure(100e6);
        assert!((d / expected - 1.0).abs() < 1e-9, "{d} vs {expected}");
        // Each state alone: no damage.
        assert_eq!(sequence_damage(&[("a".into(), 5.0)], &h, &model()).unwrap(), 0.0);
    }

    #[test]
    fn one_state_matches_its_own_cycles() {
        // A 50 MPa-amplitude sine at 10 samples per cycle, played for 100 cycles.
        let sine: Vec<f64> = (0..10).map(|k| 50e6 * (2.0 * std::f64::consts::PI * k as f64 / 10.0).sin()).collect();
        let mut h = BTreeMap::new();
        h.insert("s".to_string(), LabelHistory { stress_pa: &sine, sample_rate_hz: 10.0 });
        let d = sequence_damage(&[("s".into(), 100.0)], &h, &model()).unwrap();
        let peak = sine.iter().cloned().fold(f64::MIN, f64::max); // sampled peak, below 50 MPa
        let expected = 100.0 / cycles_to_failure(peak);
        assert!((d / expected - 1.0).abs() < 0.02, "{d} vs {expected}");
    }

    #[test]
    fn unknown_label_is_an_error() {
        let h = BTreeMap::new();
        assert!(sequence_damage(&[("x".into(), 1.0)], &h, &model()).is_err());
    }
}
