//! Class-based rainflow counting: a fixed class grid (number of classes, class width, lower
//! limit), counting on class numbers with a hysteresis filter, and the sparse from–to rainflow
//! matrix of the result.
//!
//! Class `k` (0-based) is `[lower + k·width, lower + (k+1)·width)`; the upper limit
//! `lower + count·width` belongs to the last class, so a value on a class boundary goes to the
//! upper class. Every sample is replaced by its class number, the history of class numbers is
//! counted, and each cycle is mapped back to class midpoints: `from`/`to` are midpoints, the
//! range is (number of classes crossed)·width and the mean lies on the half-class grid. Counting
//! on integers makes every comparison of the counter exact, so the matrix does not depend on
//! rounding. A sample outside the grid is an error (never clipped or dropped).

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

use super::error::{FatigueError, Result, check_finite};
use super::rainflow::{Cycle, CycleSink, RainflowParams, Reversal, count_with};

/// Largest number of classes accepted (the from–to matrix has count² cells).
pub const MAX_CLASSES: usize = 10_000;

/// A uniform class grid in the unit of the history (Pa for stress).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "ClassGridSpec", into = "ClassGridSpec")]
pub struct ClassGrid {
    count: usize,
    width: f64,
    lower: f64,
}

/// Serialised form of a [`ClassGrid`], checked on the way in.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClassGridSpec {
    /// Number of classes.
    pub count: usize,
    /// Class width, in the unit of the history.
    pub width: f64,
    /// Lower limit of the first class, in the unit of the history.
    pub lower: f64,
}

impl TryFrom<ClassGridSpec> for ClassGrid {
    type Error = FatigueError;
    fn try_from(s: ClassGridSpec) -> Result<Self> {
        ClassGrid::new(s.count, s.width, s.lower)
    }
}

impl From<ClassGrid> for ClassGridSpec {
    fn from(g: ClassGrid) -> Self {
        ClassGridSpec { count: g.count, width: g.width, lower: g.lower }
    }
}

impl ClassGrid {
    /// `count` classes of `width` starting at `lower` (unit of the history).
    ///
    /// # Errors
    /// `count` outside 1..=[`MAX_CLASSES`], a width that is not finite and positive, a lower limit
    /// or upper limit that is not finite.
    pub fn new(count: usize, width: f64, lower: f64) -> Result<Self> {
        if count == 0 || count > MAX_CLASSES {
            return Err(FatigueError::InvalidParameter {
                name: "classes",
                value: count as f64,
                hint: "the number of classes must be between 1 and 10000 (64 is common)",
            });
        }
        if !(width.is_finite() && width > 0.0) {
            return Err(FatigueError::InvalidParameter {
                name: "class_width",
                value: width,
                hint: "the class width is a positive stress in the unit of the history",
            });
        }
        if !(lower.is_finite() && (lower + count as f64 * width).is_finite()) {
            return Err(FatigueError::InvalidParameter {
                name: "class_lower",
                value: lower,
                hint: "the lower limit of the first class is a finite stress in the unit of the history",
            });
        }
        Ok(ClassGrid { count, width, lower })
    }

    /// Grid of `count` classes covering `[min, max]` exactly (width = (max − min)/count).
    pub fn covering(min: f64, max: f64, count: usize) -> Result<Self> {
        ClassGrid::new(count, (max - min) / count as f64, min)
    }

    /// Number of classes.
    pub fn count(&self) -> usize {
        self.count
    }

    /// Class width.
    pub fn width(&self) -> f64 {
        self.width
    }

    /// Lower limit of the first class.
    pub fn lower(&self) -> f64 {
        self.lower
    }

    /// Upper limit of the last class, `lower + count·width`.
    pub fn upper(&self) -> f64 {
        self.lower + self.count as f64 * self.width
    }

    /// Midpoint of class `k`.
    pub fn midpoint(&self, k: usize) -> f64 {
        self.lower + (k as f64 + 0.5) * self.width
    }

    /// Class of value `x`, or `None` outside `[lower, upper]` (or NaN).
    #[inline]
    pub fn class_of(&self, x: f64) -> Option<usize> {
        if !(x >= self.lower && x <= self.upper()) {
            return None;
        }
        Some((((x - self.lower) / self.width) as usize).min(self.count - 1))
    }

    /// Class number of every sample, as `f64` so the counter can take it.
    ///
    /// # Errors
    /// [`FatigueError::NonFiniteSample`] or [`FatigueError::OutsideClasses`] naming the first
    /// offending sample.
    pub fn classify(&self, samples: &[f64]) -> Result<Vec<f64>> {
        check_finite("history", samples)?;
        samples
            .iter()
            .enumerate()
            .map(|(index, &value)| match self.class_of(value) {
                Some(k) => Ok(k as f64),
                None => Err(FatigueError::OutsideClasses { index, value, lower: self.lower, upper: self.upper() }),
            })
            .collect()
    }

    /// A cycle counted on class numbers, in the unit of the history: from/to at the class
    /// midpoints, range = classes crossed × width, mean on the half-class grid.
    fn cycle_from_classes(&self, c: Cycle) -> Cycle {
        Cycle {
            count: c.count,
            range: c.range * self.width,
            mean: self.lower + (c.mean + 0.5) * self.width,
            start: c.start,
            end: c.end,
            from: self.midpoint(c.from as usize),
            to: self.midpoint(c.to as usize),
        }
    }
}

/// Class-based rainflow count: `samples` (unit of the history) are replaced by their class on
/// `grid`, counted with `params` (its `gate` is the hysteresis filter, in the unit of the history:
/// a reversal counts only when the history moves back by more than it, so a gate of one class
/// width drops every one-class excursion), and every cycle goes to `sink` at class midpoints.
/// Returns the one-pass residue, in class numbers.
///
/// # Errors
/// A non-finite sample, a sample outside the grid, or a bad gate.
pub fn count_classed_with<S: CycleSink>(
    samples: &[f64],
    grid: &ClassGrid,
    params: RainflowParams,
    sink: &mut S,
) -> Result<Vec<Reversal>> {
    params.check()?;
    let classes = grid.classify(samples)?;
    let in_classes = RainflowParams { gate: params.gate / grid.width, ..params };
    count_with(&classes, in_classes, &mut |c: Cycle| sink.accept(grid.cycle_from_classes(c)))
}

/// [`count_classed_with`] collected into a `Vec`.
pub fn count_classed(samples: &[f64], grid: &ClassGrid, params: RainflowParams) -> Result<Vec<Cycle>> {
    let mut out = Vec::new();
    count_classed_with(samples, grid, params, &mut |c| out.push(c))?;
    Ok(out)
}

/// One non-empty cell of a [`RainflowMatrix`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MatrixCell {
    /// Class of the first turning point (0-based).
    pub from_class: usize,
    /// Class of the second turning point.
    pub to_class: usize,
    /// Σ count of the cycles in the cell (full cycles 1, half cycles 0.5).
    pub count: f64,
}

impl MatrixCell {
    /// Midpoint of the from class.
    pub fn from_value(&self, grid: &ClassGrid) -> f64 {
        grid.midpoint(self.from_class)
    }

    /// Midpoint of the to class.
    pub fn to_value(&self, grid: &ClassGrid) -> f64 {
        grid.midpoint(self.to_class)
    }

    /// Range of the cell: classes crossed × width.
    pub fn range(&self, grid: &ClassGrid) -> f64 {
        self.from_class.abs_diff(self.to_class) as f64 * grid.width
    }

    /// Mean of the cell, (from + to)/2 at the midpoints.
    pub fn mean(&self, grid: &ClassGrid) -> f64 {
        grid.lower + (0.5 * (self.from_class + self.to_class) as f64 + 0.5) * grid.width
    }
}

/// Sparse from–to rainflow matrix on a class grid: Σ count per (from class, to class). Rising
/// and falling cycles land in different triangles; the range–mean matrix follows by summing the
/// cells of equal [`MatrixCell::range`] and [`MatrixCell::mean`].
#[derive(Debug, Clone, PartialEq)]
pub struct RainflowMatrix {
    grid: ClassGrid,
    cells: BTreeMap<(usize, usize), f64>,
    outside: f64,
}

impl RainflowMatrix {
    /// Empty matrix on `grid`.
    pub fn new(grid: ClassGrid) -> Self {
        RainflowMatrix { grid, cells: BTreeMap::new(), outside: 0.0 }
    }

    /// The grid.
    pub fn grid(&self) -> &ClassGrid {
        &self.grid
    }

    /// Adds a cycle at its from/to values (for cycles of [`count_classed_with`] these are class
    /// midpoints). A cycle whose from or to is outside the grid goes to
    /// [`outside`](Self::outside).
    pub fn add(&mut self, c: &Cycle) {
        match (self.grid.class_of(c.from), self.grid.class_of(c.to)) {
            (Some(i), Some(j)) => *self.cells.entry((i, j)).or_insert(0.0) += c.count,
            _ => self.outside += c.count,
        }
    }

    /// Σ count of cycles that fell outside the grid (0 for a class-based count).
    pub fn outside(&self) -> f64 {
        self.outside
    }

    /// Σ count over the cells.
    pub fn total(&self) -> f64 {
        self.cells.values().fold(0.0, |a, b| a + b)
    }

    /// Non-empty cells, ordered by (from class, to class).
    pub fn cells(&self) -> impl Iterator<Item = MatrixCell> + '_ {
        self.cells.iter().map(|(&(from_class, to_class), &count)| MatrixCell { from_class, to_class, count })
    }
}

impl CycleSink for RainflowMatrix {
    #[inline]
    fn accept(&mut self, cycle: Cycle) {
        self.add(&cycle)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fatigue::rainflow::{CountingMode, Residue, count_cycles};

    fn by_range(cycles: &[Cycle]) -> Vec<(f64, f64)> {
        let mut m: BTreeMap<i64, f64> = BTreeMap::new();
        for c in cycles {
            *m.entry((c.range * 1e6).round() as i64).or_insert(0.0) += c.count;
        }
        m.into_iter().map(|(r, n)| (r as f64 / 1e6, n)).collect()
    }

    #[test]
    fn class_of_edges() {
        let g = ClassGrid::new(4, 2.5, -5.0).unwrap();
        assert_eq!(g.upper(), 5.0);
        assert_eq!(g.class_of(-5.0), Some(0));
        assert_eq!(g.class_of(-2.5), Some(1), "a boundary value goes to the upper class");
        assert_eq!(g.class_of(5.0), Some(3), "the upper limit belongs to the last class");
        assert_eq!(g.class_of(5.000001), None);
        assert_eq!(g.class_of(-5.000001), None);
        assert_eq!(g.class_of(f64::NAN), None);
        assert_eq!(g.midpoint(0), -3.75);
        assert_eq!(g.midpoint(3), 3.75);
    }

    #[test]
    fn invalid_grids() {
        assert!(matches!(ClassGrid::new(0, 1.0, 0.0), Err(FatigueError::InvalidParameter { name: "classes", .. })));
        assert!(matches!(ClassGrid::new(8, 0.0, 0.0), Err(FatigueError::InvalidParameter { name: "class_width", .. })));
        assert!(matches!(
            ClassGrid::new(8, 1.0, f64::NAN),
            Err(FatigueError::InvalidParameter { name: "class_lower", .. })
        ));
        assert!(ClassGrid::new(MAX_CLASSES + 1, 1.0, 0.0).is_err());
    }

    #[test]
    fn astm_history_on_unit_classes_keeps_the_e1049_counts() {
        // Classes of width 1 from −4.5: every integer of the E1049 history is a class midpoint,
        // so the class-based count must be the standard's: 3 (0.5), 4 (1.5), 6 (0.5), 8 (1.0), 9 (0.5).
        let h = [-2.0, 1.0, -3.0, 5.0, -1.0, 3.0, -4.0, 4.0, -2.0];
        let g = ClassGrid::new(10, 1.0, -4.5).unwrap();
        let c = count_classed(&h, &g, RainflowParams::default()).unwrap();
        assert_eq!(by_range(&c), vec![(3.0, 0.5), (4.0, 1.5), (6.0, 0.5), (8.0, 1.0), (9.0, 0.5)]);
        let exact = count_cycles(&h).unwrap();
        for (a, b) in c.iter().zip(&exact) {
            assert_eq!(
                (a.from, a.to, a.mean, a.count, a.start, a.end),
                (b.from, b.to, b.mean, b.count, b.start, b.end)
            );
        }
    }

    #[test]
    fn coarse_classes_by_hand() {
        // History 0.2, 7.9, 2.1, 5.2, 0.4, 9.6 on 5 classes of width 2 from 0 → classes
        // 0, 3, 1, 2, 0, 4 (midpoints 1, 7, 3, 5, 1, 9); all six are turning points.
        // ASTM three-point rule on the classes, by hand:
        //   0, 3 | 1: |1−3| = 2 < |3−0| = 3, keep | 2: 1 < 2, keep |
        //   0: |0−2| = 2 ≥ |2−1| = 1 and 1 is not the start → full cycle 1→2 (1 class);
        //      stack 0, 3: |0−3| = 3 ≥ 3 with 0 the start → half cycle 0→3 (3 classes), start moves to 3 |
        //   4: |4−0| = 4 ≥ |0−3| = 3 with 3 the start → half cycle 3→0 (3 classes) |
        //   end: residue 0, 4 → half cycle 0→4 (4 classes).
        // In stress (× width 2, at midpoints): (1.0, 2, 3→5), (0.5, 6, 1→7), (0.5, 6, 7→1), (0.5, 8, 1→9).
        let h = [0.2, 7.9, 2.1, 5.2, 0.4, 9.6];
        let g = ClassGrid::new(5, 2.0, 0.0).unwrap();
        assert_eq!(g.classify(&h).unwrap(), vec![0.0, 3.0, 1.0, 2.0, 0.0, 4.0]);
        let c = count_classed(&h, &g, RainflowParams::default()).unwrap();
        let got: Vec<_> = c.iter().map(|c| (c.count, c.range, c.from, c.to)).collect();
        assert_eq!(got, vec![(1.0, 2.0, 3.0, 5.0), (0.5, 6.0, 1.0, 7.0), (0.5, 6.0, 7.0, 1.0), (0.5, 8.0, 1.0, 9.0)]);
        // On exact values the same history counts 3.1 (full), 7.5 (full), 9.4 (half): no 6 or 8.
        assert!(count_cycles(&h).unwrap().iter().all(|c| (c.range - 6.0).abs() > 0.1 && (c.range - 8.0).abs() > 0.1));
    }

    #[test]
    fn hysteresis_of_one_class_drops_one_class_excursions() {
        // Classes of width 10 from 0: 3, 14, 12, 16, 45, 38, 41, 2 → classes 0, 1, 1, 1, 4, 3, 4, 0.
        // Without a filter the class history 0, 1, 4, 3, 4, 0 has reversals 0, 4, 3, 4, 0 (the
        // 0 → 1 → 4 rise is monotone): the 4 → 3 → 4 dip is a full cycle of one class (10).
        // With a hysteresis of one class width the dip (one class) is ignored: only 0 → 4 → 0 is left.
        let h = [3.0, 14.0, 12.0, 16.0, 45.0, 38.0, 41.0, 2.0];
        let g = ClassGrid::new(5, 10.0, 0.0).unwrap();
        let plain = count_classed(&h, &g, RainflowParams::default()).unwrap();
        assert_eq!(by_range(&plain), vec![(10.0, 1.0), (40.0, 1.0)]);
        let filtered = count_classed(&h, &g, RainflowParams::new(10.0, CountingMode::Astm)).unwrap();
        assert_eq!(by_range(&filtered), vec![(40.0, 1.0)]);
        // Two-class gate in the history's unit: still only the 40.
        let filtered = count_classed(&h, &g, RainflowParams::new(15.0, CountingMode::Astm)).unwrap();
        assert_eq!(by_range(&filtered), vec![(40.0, 1.0)]);
    }

    #[test]
    fn outside_the_grid_names_the_sample() {
        let g = ClassGrid::new(4, 1.0, 0.0).unwrap();
        let e = count_classed(&[0.5, 3.0, 4.5, 1.0], &g, RainflowParams::default()).unwrap_err();
        assert!(matches!(e, FatigueError::OutsideClasses { index: 2, value: 4.5, .. }), "{e}");
        assert!(e.to_string().contains("sample 2"), "{e}");
        let e = g.classify(&[0.5, f64::NAN]).unwrap_err();
        assert!(matches!(e, FatigueError::NonFiniteSample { index: 1, .. }));
    }

    #[test]
    fn matrix_of_the_e1049_history_by_hand() {
        // Unit classes from −4.5 (class k has midpoint k − 4). E1049 cycles (from → to): −2→1 (0.5),
        // 1→−3 (0.5), −1→3 (1.0), −3→5 (0.5), 5→−4 (0.5), −4→4 (0.5), 4→−2 (0.5).
        let h = [-2.0, 1.0, -3.0, 5.0, -1.0, 3.0, -4.0, 4.0, -2.0];
        let g = ClassGrid::new(10, 1.0, -4.5).unwrap();
        let mut m = RainflowMatrix::new(g);
        count_classed_with(&h, &g, RainflowParams::default(), &mut m).unwrap();
        let k = |v: f64| (v + 4.0) as usize;
        let want = vec![
            (k(-4.0), k(4.0), 0.5),
            (k(-3.0), k(5.0), 0.5),
            (k(-2.0), k(1.0), 0.5),
            (k(-1.0), k(3.0), 1.0),
            (k(1.0), k(-3.0), 0.5),
            (k(4.0), k(-2.0), 0.5),
            (k(5.0), k(-4.0), 0.5),
        ];
        let got: Vec<_> = m.cells().map(|c| (c.from_class, c.to_class, c.count)).collect();
        assert_eq!(got, want);
        assert_eq!(m.total(), 4.0);
        assert_eq!(m.outside(), 0.0);
        let c = m.cells().find(|c| c.count == 1.0).unwrap();
        assert_eq!((c.range(&g), c.mean(&g), c.from_value(&g), c.to_value(&g)), (4.0, 1.0, -1.0, 3.0));
    }

    #[test]
    fn residue_rules_apply_to_class_counts() {
        let h = [-2.0, 1.0, -3.0, 5.0, -1.0, 3.0, -4.0, 4.0, -2.0];
        let g = ClassGrid::new(10, 1.0, -4.5).unwrap();
        let rep = count_classed(&h, &g, RainflowParams::default().with_residue(Residue::Repeat)).unwrap();
        assert_eq!(by_range(&rep), vec![(3.0, 1.0), (4.0, 1.0), (7.0, 1.0), (9.0, 1.0)]);
        let ign = count_classed(&h, &g, RainflowParams::default().with_residue(Residue::Ignore)).unwrap();
        assert_eq!(by_range(&ign), vec![(4.0, 1.0)]);
    }
}
