//! Grouped, stratified k-fold cross-validation.
//!
//! Windows cut from one simulation run or recording are strongly correlated,
//! so splitting by window leaks near-duplicates into the test fold and inflates
//! accuracy. Every window of a group therefore lands in exactly one fold.

use std::collections::BTreeMap;
use std::fmt::Display;

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

use super::error::{FeatureError, Result};
use super::params::FoldValidParams;

/// Result of a split: the test fold of every window.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FoldAssignment {
    k: usize,
    fold_of_window: Vec<usize>,
}

impl FoldAssignment {
    /// Number of folds.
    pub fn k(&self) -> usize {
        self.k
    }
    /// Test fold of each window, in input order.
    pub fn fold_of_window(&self) -> &[usize] {
        &self.fold_of_window
    }
    /// Indices of the windows in test fold `fold`.
    pub fn test_indices(&self, fold: usize) -> Vec<usize> {
        (0..self.fold_of_window.len()).filter(|&i| self.fold_of_window[i] == fold).collect()
    }
    /// Indices of the windows used for training when `fold` is the test fold.
    pub fn train_indices(&self, fold: usize) -> Vec<usize> {
        (0..self.fold_of_window.len()).filter(|&i| self.fold_of_window[i] != fold).collect()
    }
    /// Number of windows per fold.
    pub fn fold_sizes(&self) -> Vec<usize> {
        let mut s = vec![0; self.k];
        self.fold_of_window.iter().for_each(|&f| s[f] += 1);
        s
    }
}

struct GroupInfo<L> {
    windows: Vec<usize>,
    primary: L,
}

impl FoldValidParams {
    /// Splits windows into `k` folds, keeping groups whole and stratifying by label.
    ///
    /// `labels[i]` and `groups[i]` are the label and group (run/recording id) of
    /// window `i`. Algorithm, deterministic for a given seed:
    /// 1. Each group gets a *primary label*: its most frequent window label
    ///    (ties → the smallest label). Runs in drilltwin carry a single label,
    ///    so this only matters for mixed recordings.
    /// 2. For each label in sorted order, its groups are shuffled with
    ///    `ChaCha8Rng::seed_from_u64(seed)` (this only breaks ties) and then
    ///    stably sorted by size, largest first.
    /// 3. Each group goes to the fold with the fewest windows of its primary
    ///    label, then the fewest windows overall, then the lowest index.
    ///    Placing big groups first is the classic greedy bin-packing heuristic;
    ///    the secondary key guarantees no fold is left empty.
    ///
    /// Errors: length mismatch; fewer groups than `k`; a label present in
    /// fewer than `k` groups unless `allow_sparse_labels` (then that label is
    /// missing from some test folds).
    pub fn split<L, G>(&self, labels: &[L], groups: &[G]) -> Result<FoldAssignment>
    where
        L: Ord + Clone + Display,
        G: Ord + Clone,
    {
        let k = self.k();
        if labels.len() != groups.len() {
            return Err(FeatureError::ShapeMismatch {
                what: "groups (one per window, same length as labels)".into(),
                expected: labels.len(),
                found: groups.len(),
            });
        }
        let mut by_group: BTreeMap<&G, (Vec<usize>, BTreeMap<&L, usize>)> = BTreeMap::new();
        for (i, (l, g)) in labels.iter().zip(groups).enumerate() {
            let e = by_group.entry(g).or_default();
            e.0.push(i);
            *e.1.entry(l).or_default() += 1;
        }
        if by_group.len() < k {
            return Err(FeatureError::NotEnoughGroups { groups: by_group.len(), k });
        }
        let mut groups_per_label: BTreeMap<&L, usize> = BTreeMap::new();
        for (_, counts) in by_group.values() {
            counts.keys().for_each(|l| *groups_per_label.entry(l).or_default() += 1);
        }
        if !self.allow_sparse_labels()
            && let Some((l, &n)) = groups_per_label.iter().find(|(_, n)| **n < k)
        {
            return Err(FeatureError::TooFewGroups { label: l.to_string(), groups: n, k });
        }
        let mut per_label: BTreeMap<L, Vec<GroupInfo<L>>> = BTreeMap::new();
        for (windows, counts) in by_group.into_values() {
            // max_by_key returns the last maximum; iterate in reverse so ties pick the smallest label.
            let primary = (*counts.iter().rev().max_by_key(|(_, n)| **n).expect("non-empty").0).clone();
            per_label.entry(primary.clone()).or_default().push(GroupInfo { windows, primary });
        }
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed());
        let mut fold_label: Vec<BTreeMap<L, usize>> = vec![BTreeMap::new(); k];
        let mut fold_total = vec![0usize; k];
        let mut fold_of_window = vec![0usize; labels.len()];
        for (_, mut gs) in per_label {
            gs.shuffle(&mut rng);
            gs.sort_by_key(|g| std::cmp::Reverse(g.windows.len()));
            for g in gs {
                let f = (0..k)
                    .min_by_key(|&f| (fold_label[f].get(&g.primary).copied().unwrap_or(0), fold_total[f], f))
                    .expect("k >= 2");
                for &w in &g.windows {
                    fold_of_window[w] = f;
                    *fold_label[f].entry(labels[w].clone()).or_default() += 1;
                }
                fold_total[f] += g.windows.len();
            }
        }
        Ok(FoldAssignment { k, fold_of_window })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::FoldParams;
    use proptest::prelude::*;
    use rand::RngExt;

    /// Expands (label, size) per group into per-window label/group vectors.
    fn layout(groups: &[(u8, usize)]) -> (Vec<u8>, Vec<usize>) {
        let mut l = Vec::new();
        let mut g = Vec::new();
        for (gi, &(label, size)) in groups.iter().enumerate() {
            for _ in 0..size {
                l.push(label);
                g.push(gi);
            }
        }
        (l, g)
    }

    proptest! {
        #[test]
        fn groups_never_span_folds(
            spec in prop::collection::vec((0u8..4, 1usize..15), 3..40),
            seed in any::<u64>(),
        ) {
            let p = FoldParams::new().k(3).seed(seed).allow_sparse_labels(true).check().unwrap();
            let (labels, groups) = layout(&spec);
            let a = p.split(&labels, &groups).unwrap();
            let mut fold_of_group: BTreeMap<usize, usize> = BTreeMap::new();
            for (w, &g) in groups.iter().enumerate() {
                let f = a.fold_of_window()[w];
                prop_assert!(f < 3);
                let prev = *fold_of_group.entry(g).or_insert(f);
                prop_assert_eq!(prev, f, "group {} in two folds", g);
            }
            prop_assert!(a.fold_sizes().iter().all(|&s| s > 0));
            prop_assert_eq!(a, p.split(&labels, &groups).unwrap());
        }
    }

    #[test]
    fn label_distribution_close_to_global() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let spec: Vec<(u8, usize)> = (0..400).map(|i| ((i % 10) as u8, rng.random_range(5..15))).collect();
        let (labels, groups) = layout(&spec);
        let p = FoldParams::new().check().unwrap();
        let a = p.split(&labels, &groups).unwrap();
        let n = labels.len() as f64;
        for f in 0..5 {
            let test = a.test_indices(f);
            let nf = test.len() as f64;
            assert!((nf / n - 0.2).abs() < 0.02, "fold {f} size {nf}");
            for l in 0..10u8 {
                let global = labels.iter().filter(|&&x| x == l).count() as f64 / n;
                let local = test.iter().filter(|&&i| labels[i] == l).count() as f64 / nf;
                assert!((global - local).abs() < 0.015, "fold {f} label {l}: {local} vs {global}");
            }
        }
    }

    #[test]
    fn too_few_groups_for_label() {
        let mut spec: Vec<(u8, usize)> = (0..10).map(|_| (0u8, 3)).collect();
        spec.extend([(1u8, 3), (1, 3)]);
        let (labels, groups) = layout(&spec);
        let e = FoldParams::new().check().unwrap().split(&labels, &groups).unwrap_err();
        assert_eq!(e, FeatureError::TooFewGroups { label: "1".into(), groups: 2, k: 5 });
        assert!(e.to_string().contains("allow_sparse_labels"));
        // documented fallback
        let a = FoldParams::new().allow_sparse_labels(true).check().unwrap().split(&labels, &groups).unwrap();
        assert_eq!(a.fold_sizes().iter().sum::<usize>(), labels.len());
    }

    #[test]
    fn not_enough_groups() {
        let (labels, groups) = layout(&[(0, 5), (0, 5)]);
        let e = FoldParams::new().check().unwrap().split(&labels, &groups).unwrap_err();
        assert_eq!(e, FeatureError::NotEnoughGroups { groups: 2, k: 5 });
    }

    #[test]
    fn length_mismatch() {
        let e = FoldParams::new().k(2).check().unwrap().split(&[0u8, 1], &[0usize]).unwrap_err();
        assert!(matches!(e, FeatureError::ShapeMismatch { .. }));
    }

    #[test]
    fn train_test_partition() {
        let (labels, groups) = layout(&[(0, 2), (0, 3), (1, 2), (1, 1)]);
        let a = FoldParams::new().k(2).check().unwrap().split(&labels, &groups).unwrap();
        for f in 0..2 {
            let mut all = a.train_indices(f);
            all.extend(a.test_indices(f));
            all.sort();
            assert_eq!(all, (0..labels.len()).collect::<Vec<_>>());
        }
    }
}
