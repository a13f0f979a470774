//! Confusion matrix with an `unknown` prediction column and the usual metrics.

use serde::{Deserialize, Serialize};

use super::error::{EvaluateError, Result};
use super::report::ConfusionRow;
use crate::scenario::Label;

/// Prediction emitted when the classifier rejects a window (e.g. every
/// model's log-likelihood is below threshold). It is a column, never a row.
pub const UNKNOWN: &str = "unknown";

/// The ten drilltwin vibration labels in canonical order (thesis §6.6–6.8), as strings: the
/// string forms of [`Label::ALL`], its one source.
pub const VIBRATION_LABELS: [&str; Label::ALL.len()] = {
    let mut names = [""; Label::ALL.len()];
    let mut i = 0;
    while i < names.len() {
        names[i] = Label::ALL[i].as_str();
        i += 1;
    }
    names
};

/// Counts of (true label, predicted label) pairs.
///
/// Rows are true labels; columns are the same labels plus a final
/// [`UNKNOWN`] column. Metric conventions (scikit-learn's, with
/// `zero_division = 0`):
/// - precision(l) = TP / (windows predicted l); unknown predictions are not
///   predictions of any label, so they never lower precision;
/// - recall(l) = TP / support(l), where support counts every window whose
///   true label is l, *including* those predicted unknown: a rejection is a miss;
/// - F1 = harmonic mean of precision and recall (= 2TP / (2TP + FP + FN));
/// - accuracy = trace / total, unknown counts as wrong;
/// - any 0/0 ratio is 0.
/// - macro averages run over the *present* labels, those with support > 0
///   or at least one prediction (scikit-learn's default label set when
///   `labels=` is not given), so a fold lacking a label is not penalised for it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ConfusionMatrix {
    labels: Vec<String>,
    /// `labels.len()` rows × `labels.len() + 1` columns (last = unknown).
    counts: Vec<Vec<u64>>,
}

impl ConfusionMatrix {
    /// An empty matrix over `labels` (order is kept for rows, columns and plots).
    ///
    /// Errors: no labels, an empty or duplicated name, or a label spelled `unknown`.
    pub fn new<S: Into<String>>(labels: impl IntoIterator<Item = S>) -> Result<Self> {
        let labels: Vec<String> = labels.into_iter().map(Into::into).collect();
        if labels.is_empty() {
            return Err(EvaluateError::InvalidLabels { reason: "no labels given".into() });
        }
        for (i, l) in labels.iter().enumerate() {
            if l.is_empty() {
                return Err(EvaluateError::InvalidLabels { reason: format!("label {i} is empty") });
            }
            if l == UNKNOWN {
                return Err(EvaluateError::InvalidLabels {
                    reason: format!("`{UNKNOWN}` is reserved for rejected predictions; remove it from the label list"),
                });
            }
            if labels[..i].contains(l) {
                return Err(EvaluateError::InvalidLabels { reason: format!("label `{l}` is listed twice") });
            }
        }
        let n = labels.len();
        Ok(Self { labels, counts: vec![vec![0; n + 1]; n] })
    }

    /// Builds a matrix from `(true, predicted)` pairs; `predicted` may be [`UNKNOWN`].
    pub fn from_pairs<S, T, P>(
        labels: impl IntoIterator<Item = S>,
        pairs: impl IntoIterator<Item = (T, P)>,
    ) -> Result<Self>
    where
        S: Into<String>,
        T: AsRef<str>,
        P: AsRef<str>,
    {
        let mut m = Self::new(labels)?;
        for (t, p) in pairs {
            m.add(t.as_ref(), p.as_ref())?;
        }
        Ok(m)
    }

    /// Adds one observation.
    pub fn add(&mut self, truth: &str, predicted: &str) -> Result<()> {
        self.add_count(truth, predicted, 1)
    }

    /// Adds `n` identical observations.
    pub fn add_count(&mut self, truth: &str, predicted: &str, n: u64) -> Result<()> {
        let t = self.index_of(truth).ok_or_else(|| EvaluateError::UnknownLabel {
            role: "true",
            label: truth.into(),
            known: self.labels.clone(),
        })?;
        let p = if predicted == UNKNOWN {
            self.labels.len()
        } else {
            self.index_of(predicted).ok_or_else(|| EvaluateError::UnknownLabel {
                role: "predicted",
                label: predicted.into(),
                known: self.labels.clone(),
            })?
        };
        self.counts[t][p] += n;
        Ok(())
    }

    /// Adds one observation by label index; `None` is an `unknown` prediction.
    ///
    /// Matches the HMM classifier's output (`Option<usize>` index into its
    /// label list), so build the matrix with the classifier's label order.
    /// Errors if an index is out of range.
    pub fn add_index(&mut self, truth: usize, predicted: Option<usize>) -> Result<()> {
        let n = self.labels.len();
        for (role, i) in [("true", Some(truth)), ("predicted", predicted)] {
            if let Some(i) = i.filter(|&i| i >= n) {
                return Err(EvaluateError::UnknownLabel { role, label: format!("#{i}"), known: self.labels.clone() });
            }
        }
        self.counts[truth][predicted.unwrap_or(n)] += 1;
        Ok(())
    }

    /// Builds a matrix from `(true index, predicted index or None)` pairs.
    pub fn from_indices<S: Into<String>>(
        labels: impl IntoIterator<Item = S>,
        pairs: impl IntoIterator<Item = (usize, Option<usize>)>,
    ) -> Result<Self> {
        let mut m = Self::new(labels)?;
        for (t, p) in pairs {
            m.add_index(t, p)?;
        }
        Ok(m)
    }

    /// Adds another matrix (e.g. another fold) cell by cell.
    pub fn merge(&mut self, other: &Self) -> Result<()> {
        if self.labels != other.labels {
            return Err(EvaluateError::LabelMismatch { left: self.labels.clone(), right: other.labels.clone() });
        }
        for (a, b) in self.counts.iter_mut().zip(&other.counts) {
            a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
        }
        Ok(())
    }

    /// Sums matrices over folds. Errors on an empty input or differing labels.
    pub fn sum<'a>(matrices: impl IntoIterator<Item = &'a Self>) -> Result<Self> {
        let mut it = matrices.into_iter();
        let mut acc =
            it.next().ok_or_else(|| EvaluateError::InvalidLabels { reason: "no matrices to sum".into() })?.clone();
        for m in it {
            acc.merge(m)?;
        }
        Ok(acc)
    }

    /// The labels (rows; columns without `unknown`).
    pub fn labels(&self) -> &[String] {
        &self.labels
    }
    /// Index of a label, if present.
    pub fn index_of(&self, label: &str) -> Option<usize> {
        self.labels.iter().position(|l| l == label)
    }
    /// Raw counts: one row per true label, columns = labels then unknown.
    pub fn counts(&self) -> &[Vec<u64>] {
        &self.counts
    }
    /// Count of true label `truth` predicted as `predicted` (index `labels.len()` = unknown).
    pub fn count(&self, truth: usize, predicted: usize) -> u64 {
        self.counts[truth][predicted]
    }
    /// Windows of true label `i` that were predicted unknown.
    pub fn unknown_count(&self, i: usize) -> u64 {
        self.counts[i][self.labels.len()]
    }
    /// Total number of observations.
    pub fn total(&self) -> u64 {
        self.counts.iter().flatten().sum()
    }
    /// Windows whose true label is `i` (including those predicted unknown).
    pub fn support(&self, i: usize) -> u64 {
        self.counts[i].iter().sum()
    }
    /// Windows predicted as label `i`.
    pub fn predicted_count(&self, i: usize) -> u64 {
        self.counts.iter().map(|r| r[i]).sum()
    }
    /// Precision of label `i`: TP / predicted(i), 0 if nothing was predicted as `i`.
    pub fn precision(&self, i: usize) -> f64 {
        ratio(self.counts[i][i], self.predicted_count(i))
    }
    /// Recall of label `i`: TP / support(i) (unknown = miss), 0 without support.
    pub fn recall(&self, i: usize) -> f64 {
        ratio(self.counts[i][i], self.support(i))
    }
    /// F1 of label `i`: `2TP / (2TP + FP + FN)`, 0 if the label never occurs.
    pub fn f1(&self, i: usize) -> f64 {
        let tp = self.counts[i][i];
        let fp = self.predicted_count(i) - tp;
        let fne = self.support(i) - tp;
        ratio(2 * tp, 2 * tp + fp + fne)
    }
    /// Fraction of all windows on the diagonal; unknown is wrong; 0 if empty.
    pub fn accuracy(&self) -> f64 {
        ratio((0..self.labels.len()).map(|i| self.counts[i][i]).sum(), self.total())
    }
    /// Fraction of all windows predicted unknown; 0 if empty.
    pub fn unknown_rate(&self) -> f64 {
        ratio((0..self.labels.len()).map(|i| self.unknown_count(i)).sum(), self.total())
    }
    /// Labels that occur as truth or prediction (the macro-average set).
    pub fn present_labels(&self) -> Vec<usize> {
        (0..self.labels.len()).filter(|&i| self.support(i) > 0 || self.predicted_count(i) > 0).collect()
    }
    /// Unweighted mean of per-label F1 over [`present_labels`](Self::present_labels); 0 if none.
    pub fn macro_f1(&self) -> f64 {
        self.macro_of(|i| self.f1(i))
    }
    /// Unweighted mean of per-label precision over the present labels.
    pub fn macro_precision(&self) -> f64 {
        self.macro_of(|i| self.precision(i))
    }
    /// Unweighted mean of per-label recall over the present labels.
    pub fn macro_recall(&self) -> f64 {
        self.macro_of(|i| self.recall(i))
    }
    fn macro_of(&self, f: impl Fn(usize) -> f64) -> f64 {
        let present = self.present_labels();
        if present.is_empty() { 0.0 } else { present.iter().map(|&i| f(i)).sum::<f64>() / present.len() as f64 }
    }

    /// Long-form rows `(fold, true_label, predicted_label, count)`, one per
    /// cell including zeros (so tables have a fixed shape), unknown column last.
    pub fn to_rows(&self, fold: Option<usize>) -> Vec<ConfusionRow> {
        let mut rows = Vec::with_capacity(self.labels.len() * (self.labels.len() + 1));
        for (t, tl) in self.labels.iter().enumerate() {
            for p in 0..=self.labels.len() {
                rows.push(ConfusionRow {
                    fold,
                    true_label: tl.clone(),
                    predicted_label: self.labels.get(p).map_or(UNKNOWN, String::as_str).to_string(),
                    count: self.counts[t][p],
                });
            }
        }
        rows
    }

    /// Rebuilds a matrix from long-form rows (e.g. read back from a table).
    /// Rows for other folds than `fold` are skipped.
    pub fn from_rows<S: Into<String>>(
        labels: impl IntoIterator<Item = S>,
        rows: &[ConfusionRow],
        fold: Option<usize>,
    ) -> Result<Self> {
        let mut m = Self::new(labels)?;
        for r in rows.iter().filter(|r| r.fold == fold) {
            m.add_count(&r.true_label, &r.predicted_label, r.count)?;
        }
        Ok(m)
    }
}

fn ratio(num: u64, den: u64) -> f64 {
    if den == 0 { 0.0 } else { num as f64 / den as f64 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    /// Rows: a → [3,1,0 | 1], b → [0,2,2 | 0], c → [1,0,4 | 0].
    fn pairs() -> Vec<(&'static str, &'static str)> {
        let mut v = Vec::new();
        let mut push = |t, p, n| (0..n).for_each(|_| v.push((t, p)));
        push("a", "a", 3);
        push("a", "b", 1);
        push("a", UNKNOWN, 1);
        push("b", "b", 2);
        push("b", "c", 2);
        push("c", "a", 1);
        push("c", "c", 4);
        v
    }

    fn abc() -> ConfusionMatrix {
        ConfusionMatrix::from_pairs(["a", "b", "c"], pairs()).unwrap()
    }

    #[test]
    fn hand_computed_known_answer() {
        let m = abc();
        assert_eq!(m.counts()[0], vec![3, 1, 0, 1]);
        assert_eq!(m.total(), 14);
        assert_eq!(m.support(0), 5);
        assert_abs_diff_eq!(m.accuracy(), 9.0 / 14.0);
        assert_abs_diff_eq!(m.unknown_rate(), 1.0 / 14.0);
        assert_abs_diff_eq!(m.precision(0), 0.75);
        assert_abs_diff_eq!(m.precision(1), 2.0 / 3.0);
        assert_abs_diff_eq!(m.precision(2), 2.0 / 3.0);
        assert_abs_diff_eq!(m.recall(0), 0.6);
        assert_abs_diff_eq!(m.recall(1), 0.5);
        assert_abs_diff_eq!(m.recall(2), 0.8);
        assert_abs_diff_eq!(m.f1(0), 2.0 / 3.0, epsilon = 1e-12);
        assert_abs_diff_eq!(m.f1(1), 4.0 / 7.0, epsilon = 1e-12);
        assert_abs_diff_eq!(m.f1(2), 8.0 / 11.0, epsilon = 1e-12);
        assert_abs_diff_eq!(m.macro_f1(), (2.0 / 3.0 + 4.0 / 7.0 + 8.0 / 11.0) / 3.0, epsilon = 1e-12);
    }

    /// scikit-learn's `precision_recall_fscore_support(y_true, y_pred,
    /// labels=["a","b","c"], zero_division=0)` written out by hand from the
    /// raw pairs: tp = #(t==l && p==l), fp = #(t!=l && p==l),
    /// fn = #(t==l && p!=l); P = tp/(tp+fp), R = tp/(tp+fn),
    /// F = 2PR/(P+R); macro = mean over labels; accuracy_score = #(t==p)/n.
    #[test]
    fn matches_sklearn_formulas() {
        let m = abc();
        let p = pairs();
        let mut f_sum = 0.0;
        for (i, l) in ["a", "b", "c"].iter().enumerate() {
            let tp = p.iter().filter(|(t, q)| t == l && q == l).count() as f64;
            let fp = p.iter().filter(|(t, q)| t != l && q == l).count() as f64;
            let fne = p.iter().filter(|(t, q)| t == l && q != l).count() as f64;
            let prec = tp / (tp + fp);
            let rec = tp / (tp + fne);
            let f = 2.0 * prec * rec / (prec + rec);
            f_sum += f;
            assert_abs_diff_eq!(m.precision(i), prec, epsilon = 1e-12);
            assert_abs_diff_eq!(m.recall(i), rec, epsilon = 1e-12);
            assert_abs_diff_eq!(m.f1(i), f, epsilon = 1e-12);
            assert_eq!(m.support(i) as f64, tp + fne);
        }
        assert_abs_diff_eq!(m.macro_f1(), f_sum / 3.0, epsilon = 1e-12);
        let acc = p.iter().filter(|(t, q)| t == q).count() as f64 / p.len() as f64;
        assert_abs_diff_eq!(m.accuracy(), acc, epsilon = 1e-12);
    }

    #[test]
    fn zero_division_and_absent_labels() {
        let m = ConfusionMatrix::from_pairs(["a", "b", "c"], [("a", "a"), ("a", "a")]).unwrap();
        assert_eq!(m.precision(1), 0.0);
        assert_eq!(m.recall(1), 0.0);
        assert_eq!(m.f1(1), 0.0);
        assert_eq!(m.present_labels(), vec![0]);
        assert_eq!(m.macro_f1(), 1.0);
        let empty = ConfusionMatrix::new(["a"]).unwrap();
        assert_eq!(empty.accuracy(), 0.0);
        assert_eq!(empty.macro_f1(), 0.0);
        // only unknown predictions: recall 0, label present through its support
        let u = ConfusionMatrix::from_pairs(["a"], [("a", UNKNOWN)]).unwrap();
        assert_eq!(u.macro_f1(), 0.0);
        assert_eq!(u.unknown_rate(), 1.0);
    }

    #[test]
    fn summing_folds() {
        let f1 = ConfusionMatrix::from_pairs(["a", "b"], [("a", "a"), ("b", "a")]).unwrap();
        let f2 = ConfusionMatrix::from_pairs(["a", "b"], [("b", "b"), ("b", UNKNOWN)]).unwrap();
        let s = ConfusionMatrix::sum([&f1, &f2]).unwrap();
        assert_eq!(s.counts(), &[vec![1, 0, 0], vec![1, 1, 1]]);
        let other = ConfusionMatrix::new(["a", "c"]).unwrap();
        assert!(matches!(ConfusionMatrix::sum([&f1, &other]), Err(EvaluateError::LabelMismatch { .. })));
    }

    #[test]
    fn invalid_labels_and_pairs() {
        assert!(matches!(ConfusionMatrix::new(Vec::<String>::new()), Err(EvaluateError::InvalidLabels { .. })));
        assert!(ConfusionMatrix::new(["a", "a"]).is_err());
        assert!(ConfusionMatrix::new(["a", UNKNOWN]).is_err());
        let mut m = ConfusionMatrix::new(["a"]).unwrap();
        let e = m.add(UNKNOWN, "a").unwrap_err();
        assert!(matches!(e, EvaluateError::UnknownLabel { role: "true", .. }));
        let e = m.add("a", "zz").unwrap_err();
        assert!(matches!(e, EvaluateError::UnknownLabel { role: "predicted", .. }));
    }

    #[test]
    fn long_rows_roundtrip() {
        let m = abc();
        let rows = m.to_rows(Some(2));
        assert_eq!(rows.len(), 12);
        assert_eq!(rows[3].predicted_label, UNKNOWN);
        assert_eq!(rows[3].count, 1);
        assert_eq!(rows.iter().map(|r| r.count).sum::<u64>(), 14);
        let back = ConfusionMatrix::from_rows(["a", "b", "c"], &rows, Some(2)).unwrap();
        assert_eq!(back, m);
    }

    #[test]
    fn index_pairs_match_string_pairs() {
        let idx = |l: &str| ["a", "b", "c"].iter().position(|x| *x == l);
        let m =
            ConfusionMatrix::from_indices(["a", "b", "c"], pairs().into_iter().map(|(t, p)| (idx(t).unwrap(), idx(p))))
                .unwrap();
        assert_eq!(m, abc());
        let mut m = ConfusionMatrix::new(["a"]).unwrap();
        assert!(matches!(m.add_index(0, Some(1)), Err(EvaluateError::UnknownLabel { role: "predicted", .. })));
        assert!(matches!(m.add_index(3, None), Err(EvaluateError::UnknownLabel { role: "true", .. })));
    }

    proptest::proptest! {
        #[test]
        fn folds_sum_to_pooled_and_metrics_bounded(
            raw in proptest::collection::vec((0usize..4, proptest::option::of(0usize..4), 0usize..3), 0..200)
        ) {
            let labels = ["w", "x", "y", "z"];
            let pooled = ConfusionMatrix::from_indices(labels, raw.iter().map(|&(t, p, _)| (t, p))).unwrap();
            let folds: Vec<_> = (0..3)
                .map(|f| ConfusionMatrix::from_indices(labels, raw.iter().filter(|r| r.2 == f).map(|&(t, p, _)| (t, p))).unwrap())
                .collect();
            proptest::prop_assert_eq!(&ConfusionMatrix::sum(&folds).unwrap(), &pooled);
            proptest::prop_assert_eq!(pooled.total() as usize, raw.len());
            for i in 0..4 {
                for v in [pooled.precision(i), pooled.recall(i), pooled.f1(i)] {
                    proptest::prop_assert!((0.0..=1.0).contains(&v));
                }
                let (p, r) = (pooled.precision(i), pooled.recall(i));
                if p + r > 0.0 {
                    proptest::prop_assert!((pooled.f1(i) - 2.0 * p * r / (p + r)).abs() < 1e-12);
                }
            }
            proptest::prop_assert!((0.0..=1.0).contains(&pooled.macro_f1()));
            proptest::prop_assert!(pooled.accuracy() + pooled.unknown_rate() <= 1.0 + 1e-12);
        }
    }

    #[test]
    fn autotraits() {
        fn ok<T: Send + Sync + Unpin>() {}
        ok::<ConfusionMatrix>();
    }
}
