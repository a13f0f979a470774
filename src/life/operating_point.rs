//! The damage-rate database keyed by operating point: each (label, location)'s damage rate on a
//! tensor grid of surface rotary speed, weight on bit and measured depth (string length),
//! looked up at a window's own operating point. Each label has its own grid, spanning the part
//! of the envelope where the twin produces that label.
//!
//! A label's damage rate depends on where it happens: cycles per hour scale with the rotary
//! speed, stress amplitudes with WOB and with the string's length. Miner damage per hour of a
//! history whose amplitudes scale as a load P and whose cycles repeat at a speed Ω goes as
//! Ω·P^m (m the S–N exponent), a power law. So the interpolation is **multilinear in
//! log(rate) over log(axis values)**: a power law in rpm, WOB and depth is reproduced exactly
//! between nodes, and the error of any other smooth dependence is second order in the log
//! spacing of the grid. A cell with a corner rate of exactly 0 (every cycle below an
//! endurance cut-off) has no logarithm; it is interpolated linearly in rate instead.
//!
//! Nothing is extrapolated silently. A point outside an axis's node range is either refused
//! ([`OutsidePolicy::Refuse`]: the window has no rate and is reported as unrated) or moved to
//! the nearest point of the range and flagged ([`OutsidePolicy::Nearest`]). A node where the
//! label did not occur (no simulated run there showed it) makes every cell around it unrated:
//! the database cannot say what that label costs where the physics does not produce it.
//!
//! An axis with a single node is not a key: a query that does not know that value (e.g. no
//! depth in the recording) takes the node's; a query that does know it must match it (within
//! 1e-9 relative), or it lies outside the range.

use std::collections::BTreeMap;

use super::{LifeError, Result};

/// Names of the three operating-point axes, in key order; also the column names of the
/// `operating_point_rates` dataset.
pub const OP_AXES: [&str; 3] = ["rpm", "wob_n", "depth_m"];

/// Where a window (or a simulated run) ran: surface rotary speed (1/min), weight on bit (N)
/// and measured depth, the string's length (m). `None`: not known.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OperatingPoint {
    /// Surface rotary speed (1/min).
    pub rpm: Option<f64>,
    /// Weight on bit (N).
    pub wob_n: Option<f64>,
    /// Measured depth: the string's length (m).
    pub depth_m: Option<f64>,
}

impl OperatingPoint {
    /// A point with every axis known.
    pub fn new(rpm: f64, wob_n: f64, depth_m: f64) -> Self {
        OperatingPoint { rpm: Some(rpm), wob_n: Some(wob_n), depth_m: Some(depth_m) }
    }

    /// A window's operating point from its surface means: rpm from the rotary speed (rad/s),
    /// WOB = W_b − hook load, the quasi-static balance of a hanging string (W_b the buoyed
    /// weight of the string at that depth, N), which is how a driller reads WOB off the hook.
    pub fn from_surface(
        rotary_speed_rad_s: Option<f64>,
        hook_load_n: Option<f64>,
        buoyed_weight_n: Option<f64>,
        depth_m: Option<f64>,
    ) -> Self {
        let finite = |x: Option<f64>| x.filter(|v| v.is_finite());
        OperatingPoint {
            rpm: finite(rotary_speed_rad_s).map(|w| w * 60.0 / std::f64::consts::TAU),
            wob_n: finite(buoyed_weight_n).zip(finite(hook_load_n)).map(|(w, h)| w - h),
            depth_m: finite(depth_m),
        }
    }

    fn axis(&self, k: usize) -> Option<f64> {
        [self.rpm, self.wob_n, self.depth_m][k]
    }
}

/// One simulated run at a node of the grid: a row of `operating_point_rates`.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeRun {
    /// Label the run was simulated for (the scenario's intended label).
    pub label: String,
    /// Monitored location.
    pub location: String,
    /// The node (every axis known).
    pub point: [f64; 3],
    /// Miner damage per hour of the run at the location (1/h).
    pub damage_per_h: f64,
    /// Whether the downhole truth of the run showed the label.
    pub label_agrees: bool,
}

/// What to do with a point outside an axis's node range.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OutsidePolicy {
    /// No rate: the window is unrated (its damage is unknown, never zero).
    #[default]
    Refuse,
    /// The rate at the nearest point of the range, flagged as clamped.
    Nearest,
}

/// A point outside the range of one axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisOutside {
    /// Axis name ([`OP_AXES`]).
    pub axis: &'static str,
    /// The point's value.
    pub value: f64,
    /// Smallest node.
    pub min: f64,
    /// Largest node.
    pub max: f64,
}

impl std::fmt::Display for AxisOutside {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} = {} outside the database's {}..{}", self.axis, self.value, self.min, self.max)
    }
}

/// Why a point has no rate.
#[derive(Debug, Clone, PartialEq)]
pub enum Unrated {
    /// The database varies this axis but the point does not know its value.
    MissingKey(&'static str),
    /// Outside an axis's range, with [`OutsidePolicy::Refuse`].
    Outside(AxisOutside),
    /// The database has no rates of this label (at this location).
    NotInDatabase(String),
    /// A node of the point's cell has no run that showed the label.
    LabelAbsent {
        /// The node, in [`OP_AXES`] order.
        node: [f64; 3],
    },
}

impl std::fmt::Display for Unrated {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Unrated::MissingKey(a) => write!(f, "{a} unknown, and the database is keyed by it"),
            Unrated::Outside(o) => o.fmt(f),
            Unrated::NotInDatabase(l) => write!(f, "label `{l}` is not in the database"),
            Unrated::LabelAbsent { node } => write!(
                f,
                "the label did not occur at the node rpm = {}, wob_n = {}, depth_m = {} of the database",
                node[0], node[1], node[2]
            ),
        }
    }
}

/// The rate at one point.
#[derive(Debug, Clone, PartialEq)]
pub struct Rated {
    /// Mean damage per hour there (1/h).
    pub rate_per_h: f64,
    /// The axes on which the point was moved into the range ([`OutsidePolicy::Nearest`]).
    pub clamped: Vec<AxisOutside>,
}

/// The grid's nodes per axis, sorted and distinct.
#[derive(Debug, Clone, PartialEq)]
pub struct OpGrid {
    axes: [Vec<f64>; 3],
}

impl OpGrid {
    /// Nodes of axis `k` ([`OP_AXES`] order).
    pub fn nodes(&self, k: usize) -> &[f64] {
        &self.axes[k]
    }

    fn len(&self) -> usize {
        self.axes.iter().map(Vec::len).product()
    }

    fn flat(&self, idx: [usize; 3]) -> usize {
        (idx[0] * self.axes[1].len() + idx[1]) * self.axes[2].len() + idx[2]
    }

    fn unflat(&self, flat: usize) -> [usize; 3] {
        let (n1, n2) = (self.axes[1].len(), self.axes[2].len());
        [flat / (n1 * n2), flat / n2 % n1, flat % n2]
    }

    fn node(&self, idx: [usize; 3]) -> [f64; 3] {
        [self.axes[0][idx[0]], self.axes[1][idx[1]], self.axes[2][idx[2]]]
    }

    fn index_of(&self, point: [f64; 3]) -> Option<[usize; 3]> {
        let mut idx = [0; 3];
        for k in 0..3 {
            idx[k] = self.axes[k].iter().position(|&v| v == point[k])?;
        }
        Some(idx)
    }

    /// Per axis: the lower node index and the weight of the upper node (0 for a single node),
    /// or why the point has no cell.
    // `k` indexes four per-axis arrays at once (nodes, the point, the cell, the names).
    #[allow(clippy::needless_range_loop)]
    fn locate(&self, p: &OperatingPoint, outside: OutsidePolicy) -> std::result::Result<Cell, Unrated> {
        let mut cell = Cell { lower: [0; 3], upper_weight: [0.0; 3], clamped: Vec::new() };
        for k in 0..3 {
            let nodes = &self.axes[k];
            let (min, max) = (nodes[0], nodes[nodes.len() - 1]);
            let value = match p.axis(k) {
                Some(v) => v,
                None if nodes.len() == 1 => continue,
                None => return Err(Unrated::MissingKey(OP_AXES[k])),
            };
            let tol = 1e-9 * max.abs();
            let mut v = value;
            if !(v >= min - tol && v <= max + tol) {
                let o = AxisOutside { axis: OP_AXES[k], value, min, max };
                match outside {
                    OutsidePolicy::Refuse => return Err(Unrated::Outside(o)),
                    OutsidePolicy::Nearest => {
                        cell.clamped.push(o);
                        // NaN counts as below the range.
                        v = if v > max { max } else { min };
                    }
                }
            }
            if nodes.len() == 1 {
                continue;
            }
            let v = v.clamp(min, max);
            let j = nodes.partition_point(|&n| n <= v).clamp(1, nodes.len() - 1) - 1;
            let (a, b) = (nodes[j], nodes[j + 1]);
            cell.lower[k] = j;
            cell.upper_weight[k] = (v.ln() - a.ln()) / (b.ln() - a.ln());
        }
        Ok(cell)
    }
}

struct Cell {
    lower: [usize; 3],
    upper_weight: [f64; 3],
    clamped: Vec<AxisOutside>,
}

/// Rates of one (label, location) at every node: the mean over the runs that showed the label
/// (`None` where none did), and each such run's rate relative to its node's mean.
#[derive(Debug, Clone, PartialEq)]
struct Surface {
    mean: Vec<Option<f64>>,
    relative_runs: Vec<f64>,
}

/// One label's grid and its surfaces by location.
#[derive(Debug, Clone, PartialEq)]
struct LabelRates {
    grid: OpGrid,
    /// By location (looked up by `&str` without allocating: `life` asks once per window,
    /// location and label).
    by_location: BTreeMap<String, Surface>,
}

/// The damage-rate database keyed by (label, location) and operating point. Each label has its
/// own grid: a label exists only where the physics produces it (stick-slip at low rpm, whirl
/// at high rpm), so its nodes span its own operating envelope.
#[derive(Debug, Clone, PartialEq)]
pub struct OperatingPointRates {
    labels: BTreeMap<String, LabelRates>,
}

impl OperatingPointRates {
    /// Builds the database from the simulated runs. Each label's grid has, per axis, the
    /// distinct values that label's runs have; every (label, location) must have runs at every
    /// node of its label's tensor grid (a node whose runs all missed the label is kept, as
    /// absent). Node values must be finite and positive (the interpolation is in their
    /// logarithms).
    pub fn from_runs(runs: &[NodeRun]) -> Result<Self> {
        if runs.is_empty() {
            return Err(LifeError::InvalidDatabase("no runs".into()));
        }
        let mut axes_of: BTreeMap<&str, [Vec<f64>; 3]> = BTreeMap::new();
        for r in runs {
            if !(r.damage_per_h.is_finite() && r.damage_per_h >= 0.0) {
                return Err(LifeError::InvalidDatabase(format!(
                    "run of `{}` at `{}`: damage_per_h = {} (finite and >= 0 expected)",
                    r.label, r.location, r.damage_per_h
                )));
            }
            let axes = axes_of.entry(&r.label).or_default();
            for k in 0..3 {
                let v = r.point[k];
                if !(v.is_finite() && v > 0.0) {
                    return Err(LifeError::InvalidDatabase(format!(
                        "run of `{}` at `{}`: {} = {v} (finite and > 0 expected: the grid is interpolated in \
                         logarithms)",
                        r.label, r.location, OP_AXES[k]
                    )));
                }
                axes[k].push(v);
            }
        }
        let mut labels = BTreeMap::new();
        for (label, mut axes) in axes_of {
            for a in &mut axes {
                a.sort_by(f64::total_cmp);
                a.dedup();
            }
            let grid = OpGrid { axes };
            let mut by_node: BTreeMap<&str, Vec<Vec<&NodeRun>>> = BTreeMap::new();
            for r in runs.iter().filter(|r| r.label == label) {
                let idx = grid.index_of(r.point).expect("node values come from the label's runs");
                by_node.entry(&r.location).or_insert_with(|| vec![Vec::new(); grid.len()])[grid.flat(idx)].push(r);
            }
            let mut by_location = BTreeMap::new();
            for (location, nodes) in by_node {
                let mut mean = Vec::with_capacity(nodes.len());
                let mut relative_runs = Vec::new();
                for (flat, node_runs) in nodes.iter().enumerate() {
                    if node_runs.is_empty() {
                        let n = grid.node(grid.unflat(flat));
                        return Err(LifeError::InvalidDatabase(format!(
                            "`{label}` at `{location}` has no run at rpm = {}, wob_n = {}, depth_m = {}: the nodes \
                             must form a full grid for every label",
                            n[0], n[1], n[2]
                        )));
                    }
                    let agreeing: Vec<f64> =
                        node_runs.iter().filter(|r| r.label_agrees).map(|r| r.damage_per_h).collect();
                    if agreeing.is_empty() {
                        mean.push(None);
                        continue;
                    }
                    let m = agreeing.iter().sum::<f64>() / agreeing.len() as f64;
                    relative_runs.extend(agreeing.iter().map(|r| if m > 0.0 { r / m } else { 1.0 }));
                    mean.push(Some(m));
                }
                by_location.insert(location.to_string(), Surface { mean, relative_runs });
            }
            labels.insert(label.to_string(), LabelRates { grid, by_location });
        }
        Ok(OperatingPointRates { labels })
    }

    /// The grid of `label`, if the database has it.
    pub fn grid(&self, label: &str) -> Option<&OpGrid> {
        self.labels.get(label).map(|l| &l.grid)
    }

    /// Whether the database has (label, location).
    pub fn has(&self, label: &str, location: &str) -> bool {
        self.labels.get(label).is_some_and(|m| m.by_location.contains_key(location))
    }

    /// Locations of the database, sorted.
    pub fn locations(&self) -> Vec<String> {
        let mut l: Vec<String> = self.labels.values().flat_map(|m| m.by_location.keys().cloned()).collect();
        l.sort();
        l.dedup();
        l
    }

    /// Each run's rate relative to its node's mean, over every node of (label, location): the
    /// run-to-run spread the Monte Carlo draws from (mean 1 at every node).
    pub fn relative_spread(&self, label: &str, location: &str) -> Result<&[f64]> {
        Ok(&self.surface(label, location)?.1.relative_runs)
    }

    fn surface(&self, label: &str, location: &str) -> Result<(&OpGrid, &Surface)> {
        self.labels
            .get(label)
            .and_then(|m| Some((&m.grid, m.by_location.get(location)?)))
            .ok_or_else(|| LifeError::MissingRate { label: label.into(), location: location.into() })
    }

    /// The mean damage rate of `label` at `location` at `point`, or why there is none.
    // `k` indexes the grid's axes, the corner's node index and the cell's weights at once.
    #[allow(clippy::needless_range_loop)]
    pub fn rate(
        &self,
        label: &str,
        location: &str,
        point: &OperatingPoint,
        outside: OutsidePolicy,
    ) -> Result<std::result::Result<Rated, Unrated>> {
        let (grid, surface) = self.surface(label, location)?;
        let cell = match grid.locate(point, outside) {
            Ok(c) => c,
            Err(u) => return Ok(Err(u)),
        };
        // The 2^3 corners (fewer distinct ones on single-node axes) and their weights.
        let mut corners: Vec<(f64, f64)> = Vec::with_capacity(8);
        for bits in 0..8usize {
            let mut idx = cell.lower;
            let mut w = 1.0;
            for k in 0..3 {
                let upper = bits >> k & 1 == 1;
                if grid.axes[k].len() == 1 {
                    if upper {
                        w = 0.0;
                    }
                    continue;
                }
                let u = cell.upper_weight[k];
                if upper {
                    idx[k] += 1;
                    w *= u;
                } else {
                    w *= 1.0 - u;
                }
            }
            // A corner of weight 0 (the point on a node or a face) is not needed: its label may
            // be absent there without making the point unrated. The weights sum to 1, so at
            // least one corner stays.
            if w == 0.0 {
                continue;
            }
            match surface.mean[grid.flat(idx)] {
                Some(r) => corners.push((w, r)),
                None => return Ok(Err(Unrated::LabelAbsent { node: grid.node(idx) })),
            }
        }
        let rate_per_h = if let [(_, r)] = corners[..] {
            r // on a node: the node's own rate, exactly
        } else if corners.iter().all(|&(_, r)| r > 0.0) {
            corners.iter().map(|&(w, r)| w * r.ln()).sum::<f64>().exp()
        } else {
            corners.iter().map(|&(w, r)| w * r).sum()
        };
        Ok(Ok(Rated { rate_per_h, clamped: cell.clamped }))
    }
}

impl OperatingPointRates {
    /// The mean rate of every label of `labels` (in that order) at `location` for a window at
    /// `point`, and the axes it was clamped on. Each label is looked up on its own grid. A
    /// label the database lacks, or cannot rate at the point (outside its range, a key it
    /// needs unknown, absent at the point's cell), gets 0 unless `needed` says the window's
    /// damage uses it; then the window is unrated. A window that needs no label in particular
    /// (the conservative rate of `unknown`: the largest of the labels) is unrated when no label
    /// has a rate there, since the largest of none is not 0.
    pub fn window_rates(
        &self,
        labels: &[String],
        needed: &[bool],
        location: &str,
        point: &OperatingPoint,
        outside: OutsidePolicy,
    ) -> std::result::Result<(Vec<f64>, Vec<AxisOutside>), Unrated> {
        let any_needed = needed.iter().any(|&n| n);
        let mut rates = Vec::with_capacity(labels.len());
        let mut clamped: Vec<AxisOutside> = Vec::new();
        let mut rated = 0;
        let mut first_reason = None;
        for (k, label) in labels.iter().enumerate() {
            let need = needed.get(k).copied().unwrap_or(false);
            let looked = match self.rate(label, location, point, outside) {
                Ok(r) => r,
                Err(_) => Err(Unrated::NotInDatabase(label.clone())),
            };
            match looked {
                Ok(r) => {
                    rated += 1;
                    rates.push(r.rate_per_h);
                    if need || !any_needed {
                        for c in r.clamped {
                            if !clamped.iter().any(|x| x.axis == c.axis) {
                                clamped.push(c);
                            }
                        }
                    }
                }
                Err(u) if need => return Err(u),
                Err(u) => {
                    first_reason.get_or_insert(u);
                    rates.push(0.0);
                }
            }
        }
        if !any_needed && rated == 0 {
            return Err(first_reason.unwrap_or_else(|| Unrated::NotInDatabase("any label".into())));
        }
        Ok((rates, clamped))
    }
}

/// Linear interpolation of `y(x)` through `nodes` (sorted by x), clamped to the end values; a
/// single node is a constant. `None` without nodes or for a non-finite `x`.
pub fn interpolate_clamped(nodes: &[(f64, f64)], x: f64) -> Option<f64> {
    let (first, last) = (nodes.first()?, nodes.last()?);
    if !x.is_finite() {
        return None;
    }
    if x <= first.0 || nodes.len() == 1 {
        return Some(first.1);
    }
    if x >= last.0 {
        return Some(last.1);
    }
    let j = nodes.partition_point(|n| n.0 <= x) - 1;
    let (a, b) = (nodes[j], nodes[j + 1]);
    Some(a.1 + (b.1 - a.1) * (x - a.0) / (b.0 - a.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A power law in the three axes, the form of Miner damage per hour (D ∝ Ω·P^m).
    fn power_law(p: [f64; 3]) -> f64 {
        2e-9 * p[0].powf(1.0) * p[1].powf(3.5) * p[2].powf(-0.7)
    }

    fn grid_runs(rpm: &[f64], wob: &[f64], depth: &[f64], rate: impl Fn([f64; 3]) -> f64) -> Vec<NodeRun> {
        let mut runs = Vec::new();
        for &a in rpm {
            for &b in wob {
                for &c in depth {
                    runs.push(NodeRun {
                        label: "whirl_high".into(),
                        location: "bit_sub".into(),
                        point: [a, b, c],
                        damage_per_h: rate([a, b, c]),
                        label_agrees: true,
                    });
                }
            }
        }
        runs
    }

    #[test]
    fn a_power_law_is_reproduced_between_nodes() {
        let db = OperatingPointRates::from_runs(&grid_runs(
            &[60.0, 90.0, 120.0],
            &[100.0, 300.0, 500.0],
            &[800.0, 1600.0],
            power_law,
        ))
        .unwrap();
        for p in [[75.0, 150.0, 1000.0], [60.0, 500.0, 800.0], [119.0, 101.0, 1599.0], [90.0, 300.0, 1200.0]] {
            let r = db
                .rate("whirl_high", "bit_sub", &OperatingPoint::new(p[0], p[1], p[2]), OutsidePolicy::Refuse)
                .unwrap()
                .unwrap();
            assert!((r.rate_per_h / power_law(p) - 1.0).abs() < 1e-12, "{p:?}: {} vs {}", r.rate_per_h, power_law(p));
            assert!(r.clamped.is_empty());
        }
    }

    #[test]
    fn zero_corners_interpolate_linearly_in_rate() {
        // Below the endurance limit at 60 rpm, 1e-6 1/h at 120 rpm: halfway in log(rpm) gives
        // half the rate.
        let runs = grid_runs(&[60.0, 120.0], &[100.0], &[1000.0], |p| if p[0] < 100.0 { 0.0 } else { 1e-6 });
        let db = OperatingPointRates::from_runs(&runs).unwrap();
        let mid = (60f64 * 120.0).sqrt();
        let r = db
            .rate("whirl_high", "bit_sub", &OperatingPoint::new(mid, 100.0, 1000.0), OutsidePolicy::Refuse)
            .unwrap()
            .unwrap();
        assert!((r.rate_per_h - 0.5e-6).abs() < 1e-18, "{}", r.rate_per_h);
    }

    #[test]
    fn outside_the_range_is_refused_or_clamped_and_flagged() {
        let db =
            OperatingPointRates::from_runs(&grid_runs(&[60.0, 120.0], &[100.0, 500.0], &[1000.0], power_law)).unwrap();
        let p = OperatingPoint::new(150.0, 200.0, 1000.0);
        let refused = db.rate("whirl_high", "bit_sub", &p, OutsidePolicy::Refuse).unwrap().unwrap_err();
        assert_eq!(refused, Unrated::Outside(AxisOutside { axis: "rpm", value: 150.0, min: 60.0, max: 120.0 }));
        assert!(refused.to_string().contains("rpm = 150 outside the database's 60..120"), "{refused}");
        let near = db.rate("whirl_high", "bit_sub", &p, OutsidePolicy::Nearest).unwrap().unwrap();
        assert_eq!(near.clamped.len(), 1);
        assert!((near.rate_per_h / power_law([120.0, 200.0, 1000.0]) - 1.0).abs() < 1e-12);
        // A single-node axis: an unknown value takes the node, a known other value is outside.
        let unknown_depth = OperatingPoint { depth_m: None, ..OperatingPoint::new(90.0, 200.0, 0.0) };
        assert!(db.rate("whirl_high", "bit_sub", &unknown_depth, OutsidePolicy::Refuse).unwrap().is_ok());
        let deeper = OperatingPoint::new(90.0, 200.0, 2000.0);
        assert!(matches!(
            db.rate("whirl_high", "bit_sub", &deeper, OutsidePolicy::Refuse).unwrap(),
            Err(Unrated::Outside(AxisOutside { axis: "depth_m", .. }))
        ));
        // A keyed axis the point does not know.
        let no_wob = OperatingPoint { wob_n: None, ..OperatingPoint::new(90.0, 0.0, 1000.0) };
        assert_eq!(
            db.rate("whirl_high", "bit_sub", &no_wob, OutsidePolicy::Nearest).unwrap(),
            Err(Unrated::MissingKey("wob_n"))
        );
        assert!(matches!(db.rate("normal", "bit_sub", &p, OutsidePolicy::Refuse), Err(LifeError::MissingRate { .. })));
    }

    #[test]
    fn a_node_without_the_label_leaves_its_cells_unrated() {
        let mut runs = grid_runs(&[60.0, 90.0, 120.0], &[100.0], &[1000.0], power_law);
        runs[0].label_agrees = false; // no whirl at 60 rpm
        let db = OperatingPointRates::from_runs(&runs).unwrap();
        let at =
            |rpm| db.rate("whirl_high", "bit_sub", &OperatingPoint::new(rpm, 100.0, 1000.0), OutsidePolicy::Refuse);
        assert_eq!(at(70.0).unwrap(), Err(Unrated::LabelAbsent { node: [60.0, 100.0, 1000.0] }));
        assert!(at(100.0).unwrap().is_ok());
        // On the nodes next to it the absent node has weight 0 and is not needed; on a node the
        // rate is the node's own, exactly.
        assert_eq!(at(90.0).unwrap().unwrap().rate_per_h, power_law([90.0, 100.0, 1000.0]));
        let mut top = grid_runs(&[60.0, 90.0, 120.0], &[100.0], &[1000.0], power_law);
        top[1].label_agrees = false; // absent at 90 rpm
        let db = OperatingPointRates::from_runs(&top).unwrap();
        let r = db.rate("whirl_high", "bit_sub", &OperatingPoint::new(120.0, 100.0, 1000.0), OutsidePolicy::Refuse);
        assert_eq!(r.unwrap().unwrap().rate_per_h, power_law([120.0, 100.0, 1000.0]));
    }

    #[test]
    fn runs_average_per_node_and_keep_their_relative_spread() {
        let mut runs = grid_runs(&[60.0, 120.0], &[100.0], &[1000.0], |_| 1e-6);
        let mut second = runs.clone();
        for r in &mut second {
            r.damage_per_h = 3e-6;
        }
        runs.extend(second);
        runs.push(NodeRun { damage_per_h: 9.0, label_agrees: false, ..runs[0].clone() });
        let db = OperatingPointRates::from_runs(&runs).unwrap();
        let r = db
            .rate("whirl_high", "bit_sub", &OperatingPoint::new(60.0, 100.0, 1000.0), OutsidePolicy::Refuse)
            .unwrap()
            .unwrap();
        assert!((r.rate_per_h - 2e-6).abs() < 1e-18, "the non-agreeing run is left out");
        let mut spread = db.relative_spread("whirl_high", "bit_sub").unwrap().to_vec();
        spread.sort_by(f64::total_cmp);
        assert_eq!(spread, [0.5, 0.5, 1.5, 1.5]);
    }

    #[test]
    fn window_rates_need_only_the_labels_the_damage_uses() {
        let mut runs = grid_runs(&[60.0, 120.0], &[100.0], &[1000.0], power_law);
        runs.extend(grid_runs(&[60.0, 120.0], &[100.0], &[1000.0], |_| 1e-9).into_iter().map(|mut r| {
            r.label = "stick_slip_high".into();
            r.label_agrees = r.point[0] < 100.0; // no stick-slip at 120 rpm
            r
        }));
        let db = OperatingPointRates::from_runs(&runs).unwrap();
        let labels: Vec<String> = ["whirl_high", "stick_slip_high", "normal"].map(String::from).to_vec();
        let p = OperatingPoint::new(90.0, 100.0, 1000.0);
        let (rates, clamped) =
            db.window_rates(&labels, &[true, false, false], "bit_sub", &p, OutsidePolicy::Refuse).unwrap();
        assert!((rates[0] / power_law([90.0, 100.0, 1000.0]) - 1.0).abs() < 1e-12);
        assert_eq!(rates[1..], [0.0, 0.0], "absent and unknown labels are 0 when not needed");
        assert!(clamped.is_empty());
        assert!(matches!(
            db.window_rates(&labels, &[false, true, false], "bit_sub", &p, OutsidePolicy::Refuse),
            Err(Unrated::LabelAbsent { .. })
        ));
        assert_eq!(
            db.window_rates(&labels, &[false, false, true], "bit_sub", &p, OutsidePolicy::Refuse),
            Err(Unrated::NotInDatabase("normal".into()))
        );
    }

    #[test]
    fn each_label_is_rated_on_its_own_grid() {
        // Stick-slip exists only at 20-40 rpm, whirl only at 80-140 rpm: disjoint grids.
        let mut runs = grid_runs(&[80.0, 140.0], &[60e3, 90e3], &[1000.0], power_law);
        runs.extend(grid_runs(&[20.0, 40.0], &[60e3, 90e3], &[1000.0], |_| 1e-7).into_iter().map(|mut r| {
            r.label = "stick_slip_high".into();
            r
        }));
        let db = OperatingPointRates::from_runs(&runs).unwrap();
        assert_eq!(db.grid("stick_slip_high").unwrap().nodes(0), [20.0, 40.0]);
        assert_eq!(db.grid("whirl_high").unwrap().nodes(0), [80.0, 140.0]);
        let labels: Vec<String> = ["whirl_high", "stick_slip_high"].map(String::from).to_vec();
        let slow = OperatingPoint::new(30.0, 75e3, 1000.0);
        let rates = |needed: &[bool], p: &OperatingPoint, o| db.window_rates(&labels, needed, "bit_sub", p, o);
        // A stick-slip window at 30 rpm: whirl is outside its range but not needed.
        let (r, clamped) = rates(&[false, true], &slow, OutsidePolicy::Refuse).unwrap();
        assert_eq!(r[0], 0.0);
        assert!((r[1] / 1e-7 - 1.0).abs() < 1e-12);
        assert!(clamped.is_empty());
        // A whirl window there is outside whirl's range: refused, or clamped to 80 rpm.
        assert!(matches!(rates(&[true, false], &slow, OutsidePolicy::Refuse), Err(Unrated::Outside(_))));
        let (r, clamped) = rates(&[true, false], &slow, OutsidePolicy::Nearest).unwrap();
        assert!((r[0] / power_law([80.0, 75e3, 1000.0]) - 1.0).abs() < 1e-12);
        assert_eq!(clamped.len(), 1);
        // The conservative rate (no label in particular) takes the labels that exist there, and
        // a point where none does is unrated, not 0.
        let (r, _) = rates(&[false, false], &slow, OutsidePolicy::Refuse).unwrap();
        assert!(r[0] == 0.0 && (r[1] / 1e-7 - 1.0).abs() < 1e-12, "{r:?}");
        let between = OperatingPoint::new(60.0, 75e3, 1000.0);
        assert!(matches!(rates(&[false, false], &between, OutsidePolicy::Refuse), Err(Unrated::Outside(_))));
    }

    #[test]
    fn operating_point_from_surface_means() {
        // 2π rad/s is 60 rpm; WOB is the buoyed weight less the hook load.
        let p = OperatingPoint::from_surface(Some(std::f64::consts::TAU), Some(900e3), Some(1e6), Some(1500.0));
        assert!((p.rpm.unwrap() - 60.0).abs() < 1e-12);
        assert_eq!(p.wob_n, Some(100e3));
        assert_eq!(OperatingPoint::from_surface(None, Some(1.0), None, None), OperatingPoint::default());
        assert_eq!(interpolate_clamped(&[(0.0, 0.0), (10.0, 5.0)], 4.0), Some(2.0));
        assert_eq!(interpolate_clamped(&[(0.0, 0.0), (10.0, 5.0)], 40.0), Some(5.0));
        assert_eq!(interpolate_clamped(&[(3.0, 7.0)], 40.0), Some(7.0));
        assert_eq!(interpolate_clamped(&[], 4.0), None);
    }

    #[test]
    fn incomplete_grids_and_bad_values_are_errors() {
        let mut runs = grid_runs(&[60.0, 120.0], &[100.0, 200.0], &[1000.0], power_law);
        runs.pop();
        let e = OperatingPointRates::from_runs(&runs).unwrap_err().to_string();
        assert!(e.contains("no run at rpm = 120, wob_n = 200"), "{e}");
        let zero_wob = grid_runs(&[60.0], &[0.0], &[1000.0], |_| 1.0);
        assert!(OperatingPointRates::from_runs(&zero_wob).unwrap_err().to_string().contains("wob_n = 0"));
        assert!(OperatingPointRates::from_runs(&[]).is_err());
    }
}
