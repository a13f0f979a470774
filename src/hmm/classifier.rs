//! Multi-label classification with one GMM-HMM per label (thesis §6.6).
//!
//! Decision rule: the label whose model gives the highest per-sample mean log-likelihood
//! `ln P(x | λ_l) / T` (the thesis's "maximum mean log-likelihood"), unless that best score is
//! below the label's calibrated threshold, in which case the window is `unknown` (none of the
//! trained vibration classes explains it as well as it explains its own training windows).
//!
//! Label probabilities: `P(l | x) = softmax_l(ln P(x | λ_l))` over **total** (not per-sample)
//! log-likelihoods, which is Bayes' rule with equal label priors if the models were the true
//! generators. Because totals scale with T, these probabilities are nearly one-hot for long
//! windows and overconfident in practice; use them for ranking or calibrate them downstream.
//! Argmax of the probabilities equals argmax of the mean scores, since T is common.

use serde::{Deserialize, Serialize};

use super::error::{HmmError, Result};
use super::model::GmmHmm;
use super::sequence::Sequence;

/// When a window is reported as `unknown`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum UnknownRule {
    /// Always report the argmax label.
    Never,
    /// `unknown` if the best per-sample mean log-likelihood is below `threshold`.
    Global {
        /// Threshold in nats per sample.
        threshold: f64,
    },
    /// `unknown` if the best score is below the threshold of the best label.
    PerLabel {
        /// One threshold per label (nats per sample), in label order.
        thresholds: Vec<f64>,
    },
}

/// The outcome of classifying one window.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Classification {
    /// Index of the decided label, or `None` for `unknown`.
    pub label: Option<usize>,
    /// Index of the label with the highest mean score (reported even when `unknown`).
    pub best: usize,
    /// `ln P(x | λ_l) / T` per label.
    pub mean_log_likelihoods: Vec<f64>,
    /// `ln P(x | λ_l)` per label.
    pub log_likelihoods: Vec<f64>,
    /// Softmax of `log_likelihoods` (equal priors), summing to 1.
    pub probabilities: Vec<f64>,
}

/// One GMM-HMM per label plus an `unknown` rule. `L` is the caller's label type (an enum or a
/// string). Models must share `n_features`; they may differ in Q, M and covariance type.
///
/// ```
/// use drilltwin::hmm::{GmmHmm, GmmHmmClassifier, Sequence};
/// // Two labels: a quiet and a rough signal (1 feature), 5 training windows each.
/// let quiet: Vec<Vec<f64>> = (0..5).map(|w| (0..40).map(|t| 0.1 * ((t * 7 + w) as f64).sin()).collect()).collect();
/// let rough: Vec<Vec<f64>> = (0..5).map(|w| (0..40).map(|t| 2.0 * ((t * 3 + w) as f64).sin()).collect()).collect();
/// fn view(ws: &[Vec<f64>]) -> Result<Vec<Sequence<'_>>, drilltwin::hmm::HmmError> {
///     ws.iter().map(|w| Sequence::new(w, 1)).collect()
/// }
/// let training = vec![view(&quiet)?, view(&rough)?];
/// let params = GmmHmm::params().n_states(2).n_mix(1).check()?;
/// let models = training.iter().map(|w| params.fit(w)).collect::<Result<Vec<_>, _>>()?;
/// let clf = GmmHmmClassifier::new(vec!["quiet", "rough"], models)?.calibrate_unknown(&training, 0.0)?;
/// assert_eq!(clf.predict(&training[1][0])?, Some(&"rough"));
/// let unseen = vec![50.0; 40];
/// assert_eq!(clf.predict(&Sequence::new(&unseen, 1)?)?, None); // far from both: unknown
/// # Ok::<(), drilltwin::hmm::HmmError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GmmHmmClassifier<L> {
    labels: Vec<L>,
    models: Vec<GmmHmm>,
    unknown: UnknownRule,
}

/// Softmax of log-scores, shifted by the maximum so it never overflows.
fn softmax(v: &[f64]) -> Vec<f64> {
    let mx = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let e: Vec<f64> = v.iter().map(|x| (x - mx).exp()).collect();
    let s: f64 = e.iter().sum();
    e.into_iter().map(|x| x / s).collect()
}

/// Threshold for [`UnknownRule`] from training windows' scores under their own label's model:
/// the `quantile` (in `[0, 1]`, e.g. 0.01) of `scores`, linearly interpolated between order
/// statistics (the "type 7" rule of R and numpy). With quantile `q`, about a fraction `q` of
/// genuine training windows would be rejected as `unknown`.
pub fn calibrate_threshold(scores: &[f64], quantile: f64) -> Result<f64> {
    if !(0.0..=1.0).contains(&quantile) {
        return Err(HmmError::InvalidParam { name: "quantile", reason: format!("must be in [0, 1] (got {quantile})") });
    }
    if scores.is_empty() {
        return Err(HmmError::InvalidParam { name: "scores", reason: "need at least one training score".into() });
    }
    if let Some(i) = scores.iter().position(|s| !s.is_finite()) {
        return Err(HmmError::InvalidParam {
            name: "scores",
            reason: format!("score {i} is not finite ({})", scores[i]),
        });
    }
    let mut v = scores.to_vec();
    v.sort_by(f64::total_cmp);
    let h = quantile * (v.len() - 1) as f64;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(v.len() - 1);
    Ok(v[lo] + (h - lo as f64) * (v[hi] - v[lo]))
}

impl<L> GmmHmmClassifier<L> {
    /// Pairs labels with models (same length, at least one, common `n_features`); the unknown
    /// rule starts as [`UnknownRule::Never`].
    pub fn new(labels: Vec<L>, models: Vec<GmmHmm>) -> Result<Self> {
        if labels.is_empty() || labels.len() != models.len() {
            return Err(HmmError::InvalidClassifier {
                reason: format!(
                    "need one model per label and at least one label (got {} labels, {} models)",
                    labels.len(),
                    models.len()
                ),
            });
        }
        let d = models[0].n_features();
        if let Some(i) = models.iter().position(|m| m.n_features() != d) {
            return Err(HmmError::InvalidClassifier {
                reason: format!(
                    "model {i} has {} features but model 0 has {d}: train every label on the same feature columns",
                    models[i].n_features()
                ),
            });
        }
        Ok(Self { labels, models, unknown: UnknownRule::Never })
    }

    /// Replaces the unknown rule (thresholds must be finite; `PerLabel` needs one per label).
    pub fn with_unknown_rule(mut self, rule: UnknownRule) -> Result<Self> {
        match &rule {
            UnknownRule::Never => {}
            UnknownRule::Global { threshold } if !threshold.is_finite() => {
                return Err(HmmError::InvalidClassifier { reason: "the global threshold must be finite".into() });
            }
            UnknownRule::PerLabel { thresholds }
                if thresholds.len() != self.labels.len() || thresholds.iter().any(|t| !t.is_finite()) =>
            {
                return Err(HmmError::InvalidClassifier {
                    reason: format!(
                        "need {} finite per-label thresholds (got {})",
                        self.labels.len(),
                        thresholds.len()
                    ),
                });
            }
            _ => {}
        }
        self.unknown = rule;
        Ok(self)
    }

    /// Labels in model order.
    pub fn labels(&self) -> &[L] {
        &self.labels
    }
    /// Models in label order.
    pub fn models(&self) -> &[GmmHmm] {
        &self.models
    }
    /// The current unknown rule.
    pub fn unknown_rule(&self) -> &UnknownRule {
        &self.unknown
    }

    /// Scores a window under every model and applies the decision rule.
    pub fn classify(&self, seq: &Sequence<'_>) -> Result<Classification> {
        let t = seq.len() as f64;
        let log_likelihoods = self.models.iter().map(|m| m.log_likelihood(seq)).collect::<Result<Vec<_>>>()?;
        let mean_log_likelihoods: Vec<f64> = log_likelihoods.iter().map(|l| l / t).collect();
        let mut best = 0;
        for (i, &s) in mean_log_likelihoods.iter().enumerate() {
            // Strict: ties go to the first label, as in the thesis's if-chain order.
            if s > mean_log_likelihoods[best] {
                best = i;
            }
        }
        let threshold = match &self.unknown {
            UnknownRule::Never => f64::NEG_INFINITY,
            UnknownRule::Global { threshold } => *threshold,
            UnknownRule::PerLabel { thresholds } => thresholds[best],
        };
        let label = (mean_log_likelihoods[best] >= threshold).then_some(best);
        let probabilities = softmax(&log_likelihoods);
        Ok(Classification { label, best, mean_log_likelihoods, log_likelihoods, probabilities })
    }

    /// The decided label, or `None` for `unknown`.
    pub fn predict(&self, seq: &Sequence<'_>) -> Result<Option<&L>> {
        Ok(self.classify(seq)?.label.map(|i| &self.labels[i]))
    }

    /// Label probabilities (softmax of total log-likelihoods, equal priors; see module docs).
    pub fn predict_proba(&self, seq: &Sequence<'_>) -> Result<Vec<f64>> {
        Ok(self.classify(seq)?.probabilities)
    }

    /// Per-sample mean log-likelihoods of `windows` under the model of label `label`.
    pub fn own_model_scores(&self, label: usize, windows: &[Sequence<'_>]) -> Result<Vec<f64>> {
        let model = self.models.get(label).ok_or_else(|| HmmError::InvalidClassifier {
            reason: format!("label index {label} out of range ({} labels)", self.labels.len()),
        })?;
        windows.iter().map(|w| model.mean_log_likelihood(w)).collect()
    }

    /// Sets a [`UnknownRule::PerLabel`] rule: threshold `l` is the `quantile` of label `l`'s
    /// training windows scored by their own model (`training[l]`, in label order).
    pub fn calibrate_unknown(self, training: &[Vec<Sequence<'_>>], quantile: f64) -> Result<Self> {
        if training.len() != self.labels.len() {
            return Err(HmmError::InvalidClassifier {
                reason: format!(
                    "need training windows for each of the {} labels (got {})",
                    self.labels.len(),
                    training.len()
                ),
            });
        }
        let thresholds = training
            .iter()
            .enumerate()
            .map(|(l, w)| calibrate_threshold(&self.own_model_scores(l, w)?, quantile))
            .collect::<Result<Vec<_>>>()?;
        self.with_unknown_rule(UnknownRule::PerLabel { thresholds })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hmm::testing::gauss;
    use crate::hmm::{CovarianceType, GmmHmmParts};
    use approx::assert_abs_diff_eq;

    fn clf() -> GmmHmmClassifier<&'static str> {
        GmmHmmClassifier::new(vec!["low", "mid", "high"], vec![gauss(0.0), gauss(5.0), gauss(10.0)]).unwrap()
    }

    #[test]
    fn argmax_of_mean_log_likelihood() {
        let c = clf();
        let x = [4.0, 6.0, 5.5];
        let s = Sequence::new(&x, 1).unwrap();
        let r = c.classify(&s).unwrap();
        assert_eq!(r.label, Some(1));
        assert_eq!(c.predict(&s).unwrap(), Some(&"mid"));
        // Closed form: ln N(x; μ, 1) = −½ ln 2π − ½ (x − μ)².
        let ln2pi = (2.0 * std::f64::consts::PI).ln();
        let expect: f64 = x.iter().map(|v| -0.5 * ln2pi - 0.5 * (v - 5.0) * (v - 5.0)).sum::<f64>() / 3.0;
        assert_abs_diff_eq!(r.mean_log_likelihoods[1], expect, epsilon = 1e-12);
        // Probabilities: softmax of totals, sum 1, same argmax.
        assert_abs_diff_eq!(r.probabilities.iter().sum::<f64>(), 1.0, epsilon = 1e-12);
        let l = &r.log_likelihoods;
        let p1 = 1.0 / (1.0 + (l[0] - l[1]).exp() + (l[2] - l[1]).exp());
        assert_abs_diff_eq!(r.probabilities[1], p1, epsilon = 1e-12);
    }

    #[test]
    fn unknown_threshold() {
        let far = [100.0, 101.0];
        let near = [5.0, 5.1];
        let c = clf().with_unknown_rule(UnknownRule::Global { threshold: -10.0 }).unwrap();
        assert_eq!(c.predict(&Sequence::new(&far, 1).unwrap()).unwrap(), None);
        assert_eq!(c.predict(&Sequence::new(&near, 1).unwrap()).unwrap(), Some(&"mid"));
        let r = c.classify(&Sequence::new(&far, 1).unwrap()).unwrap();
        assert_eq!((r.label, r.best), (None, 2));
        // Per-label calibration from own training windows: a window like the training data is
        // accepted, an outlier far beyond the lowest training score is not.
        let w: Vec<Vec<f64>> = (0..20).map(|i| vec![(i as f64 * 0.7).sin(), (i as f64 * 1.3).cos()]).collect();
        let shift = |mu: f64| w.iter().map(|v| v.iter().map(|x| x + mu).collect::<Vec<f64>>()).collect::<Vec<_>>();
        let data = [shift(0.0), shift(5.0), shift(10.0)];
        let training: Vec<Vec<Sequence>> =
            data.iter().map(|ws| ws.iter().map(|v| Sequence::new(v, 1).unwrap()).collect()).collect();
        let c = clf().calibrate_unknown(&training, 0.0).unwrap();
        let UnknownRule::PerLabel { thresholds } = c.unknown_rule().clone() else { panic!() };
        let own = c.own_model_scores(1, &training[1]).unwrap();
        assert_abs_diff_eq!(thresholds[1], own.iter().copied().fold(f64::INFINITY, f64::min), epsilon = 1e-12);
        assert_eq!(c.predict(&training[1][3]).unwrap(), Some(&"mid"));
        let odd = [7.4, 7.6];
        assert_eq!(c.predict(&Sequence::new(&odd, 1).unwrap()).unwrap(), None);
    }

    #[test]
    fn calibrate_threshold_quantiles() {
        let s = [3.0, 1.0, 2.0, 4.0, 5.0];
        assert_eq!(calibrate_threshold(&s, 0.0).unwrap(), 1.0);
        assert_eq!(calibrate_threshold(&s, 1.0).unwrap(), 5.0);
        assert_eq!(calibrate_threshold(&s, 0.5).unwrap(), 3.0);
        assert_abs_diff_eq!(calibrate_threshold(&s, 0.1).unwrap(), 1.4, epsilon = 1e-12);
        assert!(calibrate_threshold(&[], 0.1).is_err());
        assert!(calibrate_threshold(&s, 1.5).is_err());
        assert!(calibrate_threshold(&[1.0, f64::NAN], 0.1).is_err());
    }

    #[test]
    fn invalid_construction() {
        assert!(GmmHmmClassifier::<u8>::new(vec![], vec![]).is_err());
        assert!(GmmHmmClassifier::new(vec![1, 2], vec![gauss(0.0)]).is_err());
        assert!(clf().with_unknown_rule(UnknownRule::PerLabel { thresholds: vec![0.0] }).is_err());
        assert!(clf().with_unknown_rule(UnknownRule::Global { threshold: f64::NAN }).is_err());
    }

    /// A 2-state, 2-feature generator whose regimes sit at `±shift` along feature `axis`.
    fn generator(shift: f64, axis: usize, stay: f64) -> GmmHmm {
        let mut means = vec![0.0; 4];
        means[axis] = shift;
        means[2 + axis] = -shift;
        GmmHmm::from_parts(GmmHmmParts {
            n_states: 2,
            n_mix: 1,
            n_features: 2,
            covariance_type: CovarianceType::Full,
            start: vec![0.5, 0.5],
            transitions: vec![stay, 1.0 - stay, 1.0 - stay, stay],
            weights: vec![1.0, 1.0],
            means,
            covariances: vec![0.3, 0.05, 0.05, 0.3, 0.3, -0.05, -0.05, 0.3],
        })
        .unwrap()
    }

    #[test]
    fn end_to_end_train_calibrate_classify() {
        let gens = [generator(1.5, 0, 0.95), generator(1.5, 1, 0.95), generator(3.0, 0, 0.6)];
        let windows =
            |g: &GmmHmm, n: usize, seed: u64| (0..n).map(|i| g.sample(50, seed + i as u64).0).collect::<Vec<_>>();
        let params = crate::hmm::GmmHmm::params().n_states(2).n_mix(1).check().unwrap();
        let train: Vec<Vec<Vec<f64>>> = gens.iter().enumerate().map(|(l, g)| windows(g, 20, 1000 * l as u64)).collect();
        let views: Vec<Vec<Sequence>> =
            train.iter().map(|ws| ws.iter().map(|w| Sequence::new(w, 2).unwrap()).collect()).collect();
        let models = views.iter().map(|v| params.fit(v)).collect::<Result<Vec<_>>>().unwrap();
        let clf = GmmHmmClassifier::new(vec!["a", "b", "c"], models).unwrap().calibrate_unknown(&views, 0.01).unwrap();
        let mut correct = 0;
        for (l, g) in gens.iter().enumerate() {
            for w in windows(g, 20, 50_000 + 1000 * l as u64) {
                correct += usize::from(clf.classify(&Sequence::new(&w, 2).unwrap()).unwrap().best == l);
            }
        }
        assert!(correct >= 57, "only {correct}/60 held-out windows classified correctly");
        // Windows from a generator unlike any label are reported as unknown.
        let alien = generator(8.0, 1, 0.9);
        let unknown = windows(&alien, 10, 7)
            .iter()
            .filter(|w| clf.predict(&Sequence::new(w, 2).unwrap()).unwrap().is_none())
            .count();
        assert_eq!(unknown, 10);
    }

    #[test]
    fn autotraits() {
        fn has<T: Send + Sync + Unpin>() {}
        has::<GmmHmmClassifier<String>>();
        has::<Classification>();
    }
}
