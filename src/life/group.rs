//! Damage of a group of classified windows (one recording, one trip, the whole batch) at one
//! location: expected damage, percentiles, the split by label and, when asked for, the
//! sequence-aware damage; and the representative stress history of each (label, location)
//! that the sequence-aware count concatenates.

use std::collections::BTreeMap;

use super::{
    ClassifiedWindow, DamagePercentiles, DamageRateTable, LabelHistory, LifeError, LifeParams, UnknownPolicy,
    damage_by_label, damage_percentiles, expected_damage, remaining_life_h, sequence_damage, sequence_segments,
};
use crate::fatigue::DamageModel;

/// One classified window of a recording (a row of `recording_windows`), as the damage sums
/// need it.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedWindow {
    /// Window index within the recording (time order).
    pub window: i64,
    /// Time the window stands for (s).
    pub weight_s: f64,
    /// Predicted label; `None` for `unknown`.
    pub label: Option<String>,
    /// Posterior over the model labels (model-label order).
    pub posteriors: Vec<f64>,
    /// The window's own rates by location, each in the table's label order, from the
    /// operating-point database; a location missing here uses the table's means.
    pub rates_by_location: BTreeMap<String, Vec<f64>>,
}

impl RecordedWindow {
    /// Which of `labels` (the table's labels; the posterior's order is their prefix) this
    /// window's damage uses under `params`: the predicted label, the labels of its posterior,
    /// or what the unknown policy names. The conservative policy uses none in particular (the
    /// largest rate of those there are).
    pub fn labels_used(&self, labels: &[String], params: &LifeParams) -> Vec<bool> {
        let one = |l: &str| labels.iter().map(|x| x == l).collect();
        let posterior = || (0..labels.len()).map(|k| self.posteriors.get(k).is_some_and(|p| *p > 0.0)).collect();
        match &self.label {
            Some(l) if !params.use_posterior || self.posteriors.is_empty() => one(l),
            Some(_) => posterior(),
            None => match &params.unknown {
                UnknownPolicy::AsLabel(l) => one(l),
                UnknownPolicy::Posterior if !self.posteriors.is_empty() => posterior(),
                UnknownPolicy::Posterior | UnknownPolicy::Conservative => vec![false; labels.len()],
            },
        }
    }
}

/// Per (label, location): a representative equivalent-stress history (Pa) and its sample rate (Hz).
pub type Histories = BTreeMap<(String, String), (Vec<f64>, f64)>;

/// What the sequence-aware count needs: the S–N model of every location, the labels' stress
/// histories and where the models came from (for messages).
pub struct SequenceInputs<'a> {
    /// Damage model by location name.
    pub models: BTreeMap<&'a str, &'a DamageModel>,
    /// Representative stress histories.
    pub histories: &'a Histories,
    /// Where the models come from (the location file), as shown in messages.
    pub source: String,
}

/// The read-only inputs shared by every group.
pub struct DamageDb<'a> {
    /// The damage-rate table (its labels start with the model labels).
    pub table: &'a DamageRateTable,
    /// Posterior order of the windows (the model labels).
    pub model_labels: &'a [String],
    /// Sequence-aware inputs; `None` when the sequence-aware damage is not asked for.
    pub sequence: Option<SequenceInputs<'a>>,
}

/// Everything computed for one group of windows at one location.
#[derive(Debug, Clone, PartialEq)]
pub struct GroupDamage {
    /// Time the windows stand for (s).
    pub classified_s: f64,
    /// Number of windows.
    pub windows: usize,
    /// Windows classified `unknown`.
    pub unknown: usize,
    /// Expected Miner damage.
    pub damage: f64,
    /// Monte Carlo percentiles of the damage.
    pub pct: DamagePercentiles,
    /// Expected damage by label (table labels, then `unknown`).
    pub by_label: Vec<(String, f64)>,
    /// Sequence-aware damage, when asked for.
    pub sequence: Option<f64>,
}

impl GroupDamage {
    /// Damage of `windows` at `location`; `params.seed` seeds this group's Monte Carlo.
    pub fn compute(
        db: &DamageDb,
        windows: &[&RecordedWindow],
        location: &str,
        params: &LifeParams,
    ) -> Result<GroupDamage, LifeError> {
        // Posteriors are in model-label order; the table's labels start with the model labels.
        let n_table = db.table.labels().len();
        let cw: Vec<ClassifiedWindow> = windows
            .iter()
            .map(|w| {
                let mut posterior = w.posteriors.clone();
                posterior.resize(n_table, 0.0);
                let mut cw = ClassifiedWindow::new(w.weight_s, w.label.clone(), posterior);
                if let Some(r) = w.rates_by_location.get(location) {
                    cw.rates_per_h = r.clone();
                }
                cw
            })
            .collect();
        let damage = expected_damage(&cw, db.table, location, params)?;
        let pct = damage_percentiles(&cw, db.table, location, params)?;
        let by_label = damage_by_label(&cw, db.table, location, params)?;
        let sequence = match &db.sequence {
            None => None,
            Some(s) => Some(group_sequence_damage(db, s, windows, location, params)?),
        };
        Ok(GroupDamage {
            classified_s: windows.iter().map(|w| w.weight_s).sum(),
            windows: windows.len(),
            unknown: windows.iter().filter(|w| w.label.is_none()).count(),
            damage,
            pct,
            by_label,
            sequence,
        })
    }

    /// Whether any window was classified: without one the damage is unknown, never zero.
    pub fn is_classified(&self) -> bool {
        self.windows > 0
    }

    /// Damage per classified hour (1/h); 0 without classified time.
    pub fn rate_per_h(&self) -> f64 {
        if self.classified_s > 0.0 { self.damage / (self.classified_s / 3600.0) } else { 0.0 }
    }

    /// The label with the largest share of the damage (first in label order on a tie), `none`
    /// when no label has damage; `None` when nothing was classified.
    pub fn dominant_label(&self) -> Option<String> {
        let dominant = self
            .by_label
            .iter()
            .enumerate()
            .filter(|(_, x)| x.1 > 0.0)
            .max_by(|a, b| a.1.1.total_cmp(&b.1.1).then(b.0.cmp(&a.0)))
            .map(|(_, x)| x.0.clone())
            .unwrap_or_else(|| "none".into());
        self.is_classified().then_some(dominant)
    }

    /// Remaining life (h) of a component with `prior_damage` from the sequence-aware damage,
    /// at the sequence-aware rate per classified hour; `None` without a sequence-aware damage.
    pub fn sequence_remaining_life_h(&self, prior_damage: f64) -> Option<f64> {
        let hours = self.classified_s / 3600.0;
        self.sequence.map(|d| remaining_life_h(prior_damage + d, if hours > 0.0 { d / hours } else { 0.0 }))
    }
}

/// `duration - classified` (not below 0), when the duration is known.
pub fn unclassified_s(duration_s: Option<f64>, classified_s: f64) -> Option<f64> {
    duration_s.map(|d| (d - classified_s).max(0.0))
}

/// Sequence-aware damage: the windows' labels in order, unknown windows resolved by the policy.
fn group_sequence_damage(
    db: &DamageDb,
    s: &SequenceInputs,
    windows: &[&RecordedWindow],
    location: &str,
    params: &LifeParams,
) -> Result<f64, LifeError> {
    let model = s.models.get(location).ok_or_else(|| LifeError::MissingSequenceLocation {
        location: location.to_string(),
        source_name: s.source.clone(),
    })?;
    let cw: Vec<ClassifiedWindow> =
        windows.iter().map(|w| ClassifiedWindow::new(w.weight_s, w.label.clone(), w.posteriors.clone())).collect();
    let segments = sequence_segments(&cw, &params.unknown, db.model_labels, db.table, location)?;
    let mut hist = BTreeMap::new();
    for (label, _) in &segments {
        let (stress, rate) = s
            .histories
            .get(&(label.clone(), location.to_string()))
            .ok_or_else(|| LifeError::MissingHistory { label: label.clone(), location: location.to_string() })?;
        hist.insert(label.clone(), LabelHistory { stress_pa: stress, sample_rate_hz: *rate });
    }
    sequence_damage(&segments, &hist, model)
}

/// Per (label, location) with a rate in `table`: the run whose damage rate (of `per_run`,
/// (run id, damage per hour)) is closest to the table's mean rate; ties go to the smallest run id.
pub fn representative_runs(
    table: &DamageRateTable,
    per_run: &BTreeMap<(String, String), Vec<(String, f64)>>,
) -> BTreeMap<(String, String), String> {
    let mut chosen = BTreeMap::new();
    for ((label, loc), runs) in per_run {
        let Ok(stats) = table.get(label, loc) else { continue };
        let best = runs.iter().min_by(|a, b| {
            (a.1 - stats.mean_per_h).abs().total_cmp(&(b.1 - stats.mean_per_h).abs()).then(a.0.cmp(&b.0))
        });
        if let Some((run, _)) = best {
            chosen.insert((label.clone(), loc.clone()), run.clone());
        }
    }
    chosen
}

/// Mean sample rate (Hz) of a history sampled at times `t_s`: (n − 1) / (t_last − t_first).
/// Needs at least two finite, increasing end times.
pub fn history_rate_hz(t_s: &[f64]) -> Result<f64, LifeError> {
    let n = t_s.len();
    if n < 2 || t_s[n - 1] <= t_s[0] || t_s.iter().any(|x| !x.is_finite()) {
        return Err(LifeError::HistoryTimes { samples: n });
    }
    Ok((n - 1) as f64 / (t_s[n - 1] - t_s[0]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::life::{RateStats, UnknownPolicy};

    fn table() -> DamageRateTable {
        let mut t = DamageRateTable::new(vec!["normal".into(), "stick_slip".into()]);
        t.insert("normal", "pin", RateStats { mean_per_h: 2.0, runs_per_h: Vec::new() }).unwrap();
        t.insert("stick_slip", "pin", RateStats { mean_per_h: 6.0, runs_per_h: Vec::new() }).unwrap();
        t
    }

    fn w(i: i64, s: f64, label: Option<&str>, p: &[f64]) -> RecordedWindow {
        RecordedWindow {
            window: i,
            weight_s: s,
            label: label.map(str::to_string),
            posteriors: p.to_vec(),
            rates_by_location: BTreeMap::new(),
        }
    }

    fn params() -> LifeParams {
        LifeParams { use_posterior: false, sn_scatter_log10_sd: 0.0, samples: 50, ..LifeParams::default() }
    }

    #[test]
    fn labels_used_follow_the_label_the_posterior_and_the_unknown_policy() {
        let labels: Vec<String> = ["normal", "whirl_high", "stick_slip_high"].map(String::from).to_vec();
        let p = LifeParams::default();
        let hard = LifeParams { use_posterior: false, ..LifeParams::default() };
        let win = w(1, 1.0, Some("whirl_high"), &[0.2, 0.8, 0.0]);
        assert_eq!(win.labels_used(&labels, &hard), [false, true, false]);
        assert_eq!(win.labels_used(&labels, &p), [true, true, false], "labels with posterior > 0");
        let unknown = w(2, 1.0, None, &[0.5, 0.5, 0.0]);
        assert_eq!(unknown.labels_used(&labels, &p), [false; 3], "conservative: the largest rate there is");
        let as_normal = LifeParams { unknown: UnknownPolicy::AsLabel("normal".into()), ..LifeParams::default() };
        assert_eq!(unknown.labels_used(&labels, &as_normal), [true, false, false]);
        let posterior = LifeParams { unknown: UnknownPolicy::Posterior, ..LifeParams::default() };
        assert_eq!(unknown.labels_used(&labels, &posterior), [true, true, false]);
    }

    #[test]
    fn hard_labels_sum_hours_times_rate() {
        let t = table();
        let labels = ["normal".to_string(), "stick_slip".to_string()];
        let db = DamageDb { table: &t, model_labels: &labels, sequence: None };
        // 0.5 h normal at 2/h + 0.25 h stick-slip at 6/h = 1 + 1.5 = 2.5 over 0.75 h.
        let ws = [w(0, 1800.0, Some("normal"), &[]), w(1, 900.0, Some("stick_slip"), &[])];
        let refs: Vec<&RecordedWindow> = ws.iter().collect();
        let g = GroupDamage::compute(&db, &refs, "pin", &params()).unwrap();
        assert_eq!((g.windows, g.unknown, g.classified_s), (2, 0, 2700.0));
        assert!((g.damage - 2.5).abs() < 1e-12, "{}", g.damage);
        assert!((g.rate_per_h() - 2.5 / 0.75).abs() < 1e-12);
        // No run spread, no S–N scatter, hard labels: every Monte Carlo sample is the expectation.
        assert!((g.pct.p10 - 2.5).abs() < 1e-12 && (g.pct.p90 - 2.5).abs() < 1e-12, "{:?}", g.pct);
        assert_eq!(g.by_label.len(), 3);
        assert!((g.by_label[0].1 - 1.0).abs() < 1e-12 && (g.by_label[1].1 - 1.5).abs() < 1e-12);
        assert_eq!(g.by_label[2], ("unknown".to_string(), 0.0));
        assert_eq!(g.dominant_label().as_deref(), Some("stick_slip"));
        assert_eq!(g.sequence, None);
        assert_eq!(g.sequence_remaining_life_h(0.0), None);
    }

    #[test]
    fn posteriors_weight_the_rate_and_unknown_is_conservative() {
        let t = table();
        let labels = ["normal".to_string(), "stick_slip".to_string()];
        let db = DamageDb { table: &t, model_labels: &labels, sequence: None };
        // 1 h at 0.75·2 + 0.25·6 = 3/h, then 1 h unknown at the largest rate 6/h.
        let ws = [w(0, 3600.0, Some("normal"), &[0.75, 0.25]), w(1, 3600.0, None, &[0.5, 0.5])];
        let refs: Vec<&RecordedWindow> = ws.iter().collect();
        let p = LifeParams { use_posterior: true, unknown: UnknownPolicy::Conservative, ..params() };
        let g = GroupDamage::compute(&db, &refs, "pin", &p).unwrap();
        assert!((g.damage - 9.0).abs() < 1e-12, "{}", g.damage);
        assert_eq!(g.unknown, 1);
        assert!((g.by_label[2].1 - 6.0).abs() < 1e-12, "{:?}", g.by_label);
        assert_eq!(g.dominant_label().as_deref(), Some("unknown"));
    }

    #[test]
    fn an_empty_group_is_unknown_not_zero() {
        let t = table();
        let db = DamageDb { table: &t, model_labels: &[], sequence: None };
        let g = GroupDamage::compute(&db, &[], "pin", &params()).unwrap();
        assert!(!g.is_classified());
        assert_eq!(g.rate_per_h(), 0.0);
        assert_eq!(g.dominant_label(), None);
        let e = GroupDamage::compute(&db, &[&w(0, 1.0, Some("normal"), &[])], "box", &params()).unwrap_err();
        assert!(matches!(e, LifeError::MissingRate { .. }), "{e}");
    }

    #[test]
    fn sequence_life_and_unclassified_time() {
        let g = GroupDamage {
            classified_s: 7200.0,
            windows: 1,
            unknown: 0,
            damage: 0.1,
            pct: DamagePercentiles { mean: 0.1, p10: 0.1, p50: 0.1, p90: 0.1 },
            by_label: Vec::new(),
            sequence: Some(0.2),
        };
        // Rate 0.2 / 2 h = 0.1/h; life left (1 − 0.3 − 0.2) / 0.1 = 5 h.
        assert!((g.sequence_remaining_life_h(0.3).unwrap() - 5.0).abs() < 1e-12);
        assert_eq!(unclassified_s(Some(10.0), 4.0), Some(6.0));
        assert_eq!(unclassified_s(Some(3.0), 4.0), Some(0.0));
        assert_eq!(unclassified_s(None, 4.0), None);
        assert_eq!(g.dominant_label().as_deref(), Some("none"));
    }

    #[test]
    fn representative_run_is_closest_to_the_mean_ties_to_smallest_id() {
        let t = table();
        let mut per_run = BTreeMap::new();
        // Mean 2: run b (2.5) and c (1.5) tie at 0.5; a (4) is further; b < c.
        per_run.insert(("normal".into(), "pin".into()), vec![("a".into(), 4.0), ("c".into(), 1.5), ("b".into(), 2.5)]);
        per_run.insert(("other".into(), "pin".into()), vec![("z".into(), 1.0)]);
        let chosen = representative_runs(&t, &per_run);
        assert_eq!(chosen.len(), 1);
        assert_eq!(chosen[&("normal".to_string(), "pin".to_string())], "b");
    }

    #[test]
    fn history_rate() {
        assert_eq!(history_rate_hz(&[0.0, 0.01, 0.02, 0.03]).unwrap(), 3.0 / 0.03);
        for bad in [&[0.0][..], &[1.0, 1.0], &[0.0, f64::NAN, 1.0]] {
            assert!(matches!(history_rate_hz(bad), Err(LifeError::HistoryTimes { .. })), "{bad:?}");
        }
    }
}
