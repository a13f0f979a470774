//! Range–mean and from–to matrices with caller-chosen bins.

use serde::{Deserialize, Serialize};

use super::error::{FatigueError, Result};
use super::rainflow::{Cycle, CycleSink};

/// Bin edges along one axis. Bin `i` is `[edges[i], edges[i+1])`; the last bin also holds its
/// upper edge, so a value equal to the top edge is counted, not lost.
///
/// Deserialises from a plain edge list, checked like [`Bins::from_edges`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Vec<f64>", into = "Vec<f64>")]
pub struct Bins {
    edges: Vec<f64>,
    /// `Some((lo, 1/width))` when the edges are uniform, for O(1) lookup.
    uniform: Option<(f64, f64)>,
}

impl TryFrom<Vec<f64>> for Bins {
    type Error = FatigueError;
    fn try_from(edges: Vec<f64>) -> Result<Self> {
        Bins::from_edges(edges)
    }
}

impl From<Bins> for Vec<f64> {
    fn from(b: Bins) -> Self {
        b.edges
    }
}

impl Bins {
    /// `n` equal bins on `[lo, hi]` (unit of the history, e.g. Pa).
    ///
    /// # Errors
    /// `n == 0`, non-finite bounds or `hi <= lo`.
    pub fn uniform(lo: f64, hi: f64, n: usize) -> Result<Self> {
        if n == 0 || !lo.is_finite() || !hi.is_finite() || hi <= lo {
            return Err(FatigueError::InvalidTable {
                what: "uniform bins",
                reason: format!("need n ≥ 1 and finite lo < hi, got n = {n}, lo = {lo}, hi = {hi}"),
            });
        }
        let w = (hi - lo) / n as f64;
        let mut edges: Vec<f64> = (0..=n).map(|i| lo + w * i as f64).collect();
        edges[n] = hi;
        Ok(Bins { edges, uniform: Some((lo, 1.0 / w)) })
    }

    /// Bins from explicit, strictly increasing, finite edges (at least two).
    pub fn from_edges(edges: Vec<f64>) -> Result<Self> {
        if edges.len() < 2 || edges.iter().any(|e| !e.is_finite()) || edges.windows(2).any(|w| w[1] <= w[0]) {
            return Err(FatigueError::InvalidTable {
                what: "bin edges",
                reason: "give at least two finite, strictly increasing edges".into(),
            });
        }
        Ok(Bins { edges, uniform: None })
    }

    /// The edges.
    pub fn edges(&self) -> &[f64] {
        &self.edges
    }

    /// Number of bins.
    pub fn len(&self) -> usize {
        self.edges.len() - 1
    }

    /// Always false (a `Bins` has at least one bin); present for API symmetry.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Centre of bin `i`.
    pub fn centre(&self, i: usize) -> f64 {
        0.5 * (self.edges[i] + self.edges[i + 1])
    }

    /// Bin holding `v`, or `None` outside `[first edge, last edge]`.
    #[inline]
    pub fn locate(&self, v: f64) -> Option<usize> {
        let n = self.len();
        let (lo, hi) = (self.edges[0], self.edges[n]);
        if !(v >= lo && v <= hi) {
            return None;
        }
        let i = match self.uniform {
            Some((lo, inv_w)) => ((v - lo) * inv_w) as usize,
            None => self.edges.partition_point(|e| *e <= v).saturating_sub(1),
        };
        Some(i.min(n - 1))
    }
}

/// Counts binned by (range, mean). Cycles outside the bins are summed in [`outside`](Self::outside).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RangeMeanMatrix {
    range_bins: Bins,
    mean_bins: Bins,
    /// Row-major: `counts[i_range * n_mean + i_mean]`.
    counts: Vec<f64>,
    outside: f64,
}

impl RangeMeanMatrix {
    /// Empty matrix with the given axes.
    pub fn new(range_bins: Bins, mean_bins: Bins) -> Self {
        let counts = vec![0.0; range_bins.len() * mean_bins.len()];
        RangeMeanMatrix { range_bins, mean_bins, counts, outside: 0.0 }
    }

    /// Adds one cycle (its `count` is the weight).
    #[inline]
    pub fn add(&mut self, c: &Cycle) {
        match (self.range_bins.locate(c.range), self.mean_bins.locate(c.mean)) {
            (Some(i), Some(j)) => self.counts[i * self.mean_bins.len() + j] += c.count,
            _ => self.outside += c.count,
        }
    }

    /// Count in cell (range bin `i`, mean bin `j`).
    ///
    /// # Panics
    /// If `i` or `j` is outside the axes (like slice indexing).
    pub fn count(&self, i: usize, j: usize) -> f64 {
        self.counts[i * self.mean_bins.len() + j]
    }

    /// All counts, row-major by range bin.
    pub fn counts(&self) -> &[f64] {
        &self.counts
    }

    /// Range axis.
    pub fn range_bins(&self) -> &Bins {
        &self.range_bins
    }

    /// Mean axis.
    pub fn mean_bins(&self) -> &Bins {
        &self.mean_bins
    }

    /// Σ count of cycles that fell outside the bins (never silently dropped).
    pub fn outside(&self) -> f64 {
        self.outside
    }

    /// Σ count over all cells plus [`outside`](Self::outside).
    pub fn total(&self) -> f64 {
        self.counts.iter().sum::<f64>() + self.outside
    }

    /// Non-empty cells as `(range_centre, mean_centre, count)`, for damage from a binned spectrum.
    pub fn cells(&self) -> impl Iterator<Item = (f64, f64, f64)> + '_ {
        let nm = self.mean_bins.len();
        self.counts
            .iter()
            .enumerate()
            .filter(|(_, n)| **n != 0.0)
            .map(move |(k, n)| (self.range_bins.centre(k / nm), self.mean_bins.centre(k % nm), *n))
    }
}

impl CycleSink for RangeMeanMatrix {
    #[inline]
    fn accept(&mut self, cycle: Cycle) {
        self.add(&cycle)
    }
}

/// Counts binned by (from, to) value: the Markov/from–to matrix. Rising and falling half cycles land
/// in different triangles.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FromToMatrix {
    bins: Bins,
    counts: Vec<f64>,
    outside: f64,
}

impl FromToMatrix {
    /// Empty square matrix; both axes use `bins`.
    pub fn new(bins: Bins) -> Self {
        let n = bins.len();
        FromToMatrix { bins, counts: vec![0.0; n * n], outside: 0.0 }
    }

    /// Adds one cycle.
    #[inline]
    pub fn add(&mut self, c: &Cycle) {
        match (self.bins.locate(c.from), self.bins.locate(c.to)) {
            (Some(i), Some(j)) => self.counts[i * self.bins.len() + j] += c.count,
            _ => self.outside += c.count,
        }
    }

    /// Count in cell (from bin `i`, to bin `j`).
    ///
    /// # Panics
    /// If `i` or `j` is outside the axes (like slice indexing).
    pub fn count(&self, i: usize, j: usize) -> f64 {
        self.counts[i * self.bins.len() + j]
    }

    /// Axis bins.
    pub fn bins(&self) -> &Bins {
        &self.bins
    }

    /// Σ count outside the bins.
    pub fn outside(&self) -> f64 {
        self.outside
    }
}

impl CycleSink for FromToMatrix {
    #[inline]
    fn accept(&mut self, cycle: Cycle) {
        self.add(&cycle)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fatigue::rainflow::{RainflowParams, count_cycles, count_with};

    #[test]
    fn astm_example_into_range_mean_matrix() {
        let h = [-2.0, 1.0, -3.0, 5.0, -1.0, 3.0, -4.0, 4.0, -2.0];
        let mut m = RangeMeanMatrix::new(Bins::uniform(0.0, 10.0, 10).unwrap(), Bins::uniform(-2.0, 2.0, 4).unwrap());
        count_with(&h, RainflowParams::default(), &mut m).unwrap();
        assert_eq!(m.total(), 4.0);
        assert_eq!(m.outside(), 0.0);
        // Range 4 appears as 0.5 (mean −1) and 1.0 (mean 1).
        assert_eq!(m.count(4, 1), 0.5);
        assert_eq!(m.count(4, 3), 1.0);
        let cells: f64 = m.cells().map(|c| c.2).sum();
        assert_eq!(cells, 4.0);
    }

    #[test]
    fn from_to_separates_directions() {
        let c = count_cycles(&[0.0, 2.0, 0.0]).unwrap();
        let mut m = FromToMatrix::new(Bins::from_edges(vec![-0.5, 0.5, 1.5, 2.5]).unwrap());
        for x in &c {
            m.add(x);
        }
        assert_eq!(m.count(0, 2), 0.5);
        assert_eq!(m.count(2, 0), 0.5);
    }

    #[test]
    fn invalid_bins() {
        assert!(Bins::uniform(1.0, 1.0, 3).is_err());
        assert!(Bins::uniform(0.0, 1.0, 0).is_err());
        assert!(Bins::from_edges(vec![0.0, 0.0]).is_err());
        assert!(Bins::from_edges(vec![0.0, f64::NAN]).is_err());
        // The serde path goes through the same check.
        assert!(Bins::try_from(vec![]).is_err());
        assert_eq!(Bins::try_from(vec![0.0, 1.0]).unwrap().len(), 1);
    }

    #[test]
    fn edge_values_are_kept() {
        let b = Bins::uniform(0.0, 1.0, 4).unwrap();
        assert_eq!(b.locate(1.0), Some(3));
        assert_eq!(b.locate(0.0), Some(0));
        assert_eq!(b.locate(1.0000001), None);
        let e = Bins::from_edges(vec![0.0, 1.0, 10.0]).unwrap();
        assert_eq!(e.locate(1.0), Some(1));
        assert_eq!(e.locate(10.0), Some(1));
    }
}
