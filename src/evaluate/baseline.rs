//! The operating-point baseline: how well the label can be told from the operating point alone.
//!
//! A scenario set that draws each label at its own speeds and weights lets any classifier score
//! well by recognising the operating point instead of the vibration, and that skill is gone on a
//! rig that drills the same vibration elsewhere. The baseline measures the leak: a Gaussian naive
//! Bayes classifier on the runs' setpoints (rpm and WOB), trained and tested on the same grouped
//! folds as the label models. Near chance (1 / number of labels) means the setpoints do not give
//! the label away; near the HMM's macro-F1 means the HMM's figure may be the operating point's.
//!
//! Gaussian naive Bayes because it is the plainest classifier that can use a one-sided or an
//! interval-shaped box per label (a class's own mean and variance per feature), with nothing to
//! tune; the issue that introduced the check measured 0.48–0.55 with it, logistic regression and
//! k-nearest neighbours alike on the old scenario boxes.

use super::confusion::ConfusionMatrix;
use super::error::{EvaluateError, Result};
use super::report::CrossValReport;

/// Key of the baseline's entry in `metrics.json` and its `noise` partition in `metrics`.
pub const OPERATING_POINT_BASELINE: &str = "operating_point_baseline";

/// The operating-point baseline under grouped cross-validation: for every test fold, a
/// [`GaussianNb`] fitted on the other folds' windows (one row of operating-point features per
/// window, e.g. its run's rpm and WOB setpoints) predicts the fold's windows. `truth[i]` indexes
/// `labels`; `fold[i]` is in `0..k`. One confusion matrix per fold, as for the label models.
pub fn operating_point_cv(
    points: &[Vec<f64>],
    truth: &[usize],
    fold: &[usize],
    k: usize,
    labels: &[String],
) -> Result<CrossValReport> {
    if points.len() != truth.len() || points.len() != fold.len() {
        return Err(EvaluateError::InvalidParam {
            param: "baseline",
            reason: format!(
                "{} points, {} labels and {} folds; need one of each per window",
                points.len(),
                truth.len(),
                fold.len()
            ),
        });
    }
    let mut folds = Vec::with_capacity(k);
    for f in 0..k {
        let train: Vec<usize> = (0..points.len()).filter(|&i| fold[i] != f).collect();
        let mut cm = ConfusionMatrix::new(labels.to_vec())?;
        let test: Vec<usize> = (0..points.len()).filter(|&i| fold[i] == f).collect();
        if !test.is_empty() && !train.is_empty() {
            let x: Vec<Vec<f64>> = train.iter().map(|&i| points[i].clone()).collect();
            let y: Vec<usize> = train.iter().map(|&i| truth[i]).collect();
            let nb = GaussianNb::fit(&x, &y, labels.len())?;
            for &i in &test {
                cm.add_index(truth[i], Some(nb.predict(&points[i])))?;
            }
        }
        folds.push(cm);
    }
    CrossValReport::from_folds(folds)
}

/// A fitted Gaussian naive Bayes classifier over `D` features.
#[derive(Debug, Clone, PartialEq)]
pub struct GaussianNb {
    /// Per class: log prior, per-feature mean and variance.
    classes: Vec<Option<ClassModel>>,
}

#[derive(Debug, Clone, PartialEq)]
struct ClassModel {
    log_prior: f64,
    mean: Vec<f64>,
    var: Vec<f64>,
}

/// Variance floor as a fraction of the feature's variance over all training rows, as in
/// scikit-learn's `var_smoothing` (1e-9): a class whose runs share one setpoint has zero
/// variance, and the floor keeps its likelihood finite without blurring the others.
pub const VAR_SMOOTHING: f64 = 1e-9;

impl GaussianNb {
    /// Fits on `x` (one row of `D` features per sample) with class indices `y` in `0..n_classes`.
    /// A class without training rows is never predicted. Errors on empty input, ragged rows,
    /// non-finite values or a class index out of range.
    pub fn fit(x: &[Vec<f64>], y: &[usize], n_classes: usize) -> Result<Self> {
        let bad = |reason: String| EvaluateError::InvalidParam { param: "baseline", reason };
        if x.is_empty() || x.len() != y.len() {
            return Err(bad(format!("{} rows and {} labels; need as many of each, at least one", x.len(), y.len())));
        }
        let d = x[0].len();
        if let Some(i) = x.iter().position(|r| r.len() != d || r.iter().any(|v| !v.is_finite())) {
            return Err(bad(format!("row {i} is not {d} finite features")));
        }
        if let Some(i) = y.iter().position(|&c| c >= n_classes) {
            return Err(bad(format!("row {i} has class {} of {n_classes}", y[i])));
        }
        let n = x.len() as f64;
        let mean_all: Vec<f64> = (0..d).map(|j| x.iter().map(|r| r[j]).sum::<f64>() / n).collect();
        let var_all: Vec<f64> =
            (0..d).map(|j| x.iter().map(|r| (r[j] - mean_all[j]).powi(2)).sum::<f64>() / n).collect();
        let eps = VAR_SMOOTHING * var_all.iter().cloned().fold(0.0, f64::max);
        let classes = (0..n_classes)
            .map(|c| {
                let rows: Vec<&Vec<f64>> = x.iter().zip(y).filter(|(_, k)| **k == c).map(|(r, _)| r).collect();
                if rows.is_empty() {
                    return None;
                }
                let m = rows.len() as f64;
                let mean: Vec<f64> = (0..d).map(|j| rows.iter().map(|r| r[j]).sum::<f64>() / m).collect();
                let var = (0..d)
                    .map(|j| {
                        rows.iter().map(|r| (r[j] - mean[j]).powi(2)).sum::<f64>() / m + eps.max(f64::MIN_POSITIVE)
                    })
                    .collect();
                Some(ClassModel { log_prior: (m / n).ln(), mean, var })
            })
            .collect();
        Ok(Self { classes })
    }

    /// The class of highest posterior for one row (ties: the lower index).
    pub fn predict(&self, row: &[f64]) -> usize {
        let mut best = (0, f64::NEG_INFINITY);
        for (c, m) in self.classes.iter().enumerate() {
            let Some(m) = m else { continue };
            let ll = m.log_prior
                + row
                    .iter()
                    .zip(m.mean.iter().zip(&m.var))
                    .map(|(v, (mu, s2))| -0.5 * ((2.0 * std::f64::consts::PI * s2).ln() + (v - mu).powi(2) / s2))
                    .sum::<f64>();
            if ll > best.1 {
                best = (c, ll);
            }
        }
        best.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn separable_setpoints_are_recognised_and_shared_ones_are_not() {
        // Class 0 at rpm 60-70, class 1 at 90-110: the baseline tells them apart.
        let x: Vec<Vec<f64>> = [60.0, 65.0, 70.0, 90.0, 100.0, 110.0].iter().map(|&r| vec![r]).collect();
        let y = [0, 0, 0, 1, 1, 1];
        let nb = GaussianNb::fit(&x, &y, 2).unwrap();
        assert_eq!(nb.predict(&[66.0]), 0);
        assert_eq!(nb.predict(&[105.0]), 1);
        // Midpoint by hand: equal priors, variances 50/3 and 200/3; the boundary solves
        // (r−65)²/(50/3) − (r−100)²/(200/3) = ln 4, between 77 and 77.5 (g computed below independently).
        let s0: f64 = 50.0 / 3.0;
        let s1: f64 = 200.0 / 3.0;
        let g = |r: f64| -0.5 * (s0.ln() + (r - 65.0f64).powi(2) / s0) + 0.5 * (s1.ln() + (r - 100.0f64).powi(2) / s1);
        assert!(g(77.0) > 0.0 && g(77.5) < 0.0, "hand boundary between 77 and 77.5");
        assert_eq!(nb.predict(&[77.0]), 0);
        assert_eq!(nb.predict(&[77.5]), 1);
    }

    #[test]
    fn identical_setpoints_fall_back_to_the_prior_and_empty_classes_are_never_predicted() {
        // Every class at the same setpoints: the larger class (prior 3/4) always wins.
        let x = vec![vec![100.0, 100.0], vec![90.0, 120.0], vec![100.0, 100.0], vec![90.0, 120.0]];
        let y = [1, 1, 1, 2];
        let nb = GaussianNb::fit(&x, &y, 3).unwrap();
        assert_eq!(nb.predict(&[95.0, 110.0]), 1);
        assert_ne!(nb.predict(&[0.0, 0.0]), 0, "class 0 had no rows");
    }

    #[test]
    fn cross_validation_scores_a_leaking_and_a_shared_envelope() {
        let labels: Vec<String> = ["a", "b"].iter().map(|s| s.to_string()).collect();
        let fold = [0, 1, 0, 1, 0, 1, 0, 1];
        let truth = [0, 0, 0, 0, 1, 1, 1, 1];
        // Leak: label a at 60-66 rpm, b at 100-106; every test window is called right.
        let leak: Vec<Vec<f64>> =
            [60.0, 62.0, 64.0, 66.0, 100.0, 102.0, 104.0, 106.0].iter().map(|&r| vec![r]).collect();
        let r = operating_point_cv(&leak, &truth, &fold, 2, &labels).unwrap();
        assert_eq!(r.pooled().macro_f1(), 1.0);
        // Shared envelope: both labels at the same four setpoints; by the symmetric layout each
        // test setpoint ties on likelihood and prior, so the lower index (a) wins: F1(a) = 2/3,
        // F1(b) = 0, macro 1/3.
        let shared: Vec<Vec<f64>> =
            [60.0, 80.0, 100.0, 120.0, 60.0, 80.0, 100.0, 120.0].iter().map(|&r| vec![r]).collect();
        let r = operating_point_cv(&shared, &truth, &fold, 2, &labels).unwrap();
        assert!((r.pooled().macro_f1() - 1.0 / 3.0).abs() < 1e-12, "{}", r.pooled().macro_f1());
    }

    #[test]
    fn bad_input_is_refused() {
        assert!(GaussianNb::fit(&[], &[], 2).is_err());
        assert!(GaussianNb::fit(&[vec![1.0], vec![1.0, 2.0]], &[0, 1], 2).is_err());
        assert!(GaussianNb::fit(&[vec![f64::NAN]], &[0], 2).is_err());
        assert!(GaussianNb::fit(&[vec![1.0]], &[2], 2).is_err());
    }
}
