//! Experimental designs in coded units: full factorial, central composite, Box–Behnken, Latin hypercube.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::error::{DoeError, invalid};

/// Where a central composite design puts its axial (star) points.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CcdVariant {
    /// α = 1: axial points on the faces of the factorial cube (three levels per factor; CCF).
    #[default]
    FaceCentred,
    /// α = (2^k)^¼, axial points outside the factorial cube (circumscribed, CCC): the factor levels
    /// are the factorial corners and the star points go beyond them.
    Rotatable,
    /// Rotatable design scaled so that the star points sit at ±1 (inscribed, CCI): the factor levels
    /// are the extremes and the corners are at ±1/α. Use it when the levels are hard limits.
    RotatableInscribed,
}

/// A design type with its parameters (`kind = "..."` in TOML).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum DesignSpec {
    /// Every combination of `levels[i]` equally spaced levels of factor i (each ≥ 2).
    FullFactorial {
        /// Levels per factor (one entry per factor, or one entry for all).
        levels: Vec<usize>,
    },
    /// 2^k factorial corners + 2k axial points + `centre_points` centre runs.
    CentralComposite {
        /// Where the axial points go.
        #[serde(default)]
        variant: CcdVariant,
        /// Replicated centre runs (≥ 0). Default 5.
        #[serde(default = "default_centre")]
        centre_points: usize,
    },
    /// Box–Behnken (k = 3…5): edge midpoints of every factor pair + `centre_points` centre runs.
    BoxBehnken {
        /// Replicated centre runs (≥ 0). Default 3.
        #[serde(default = "default_bbd_centre")]
        centre_points: usize,
    },
    /// `samples` points, one per stratum of each factor, strata paired by seeded permutations.
    LatinHypercube {
        /// Number of points (≥ 2).
        samples: usize,
        /// Seed of the ChaCha8 generator. Default: the stage seed.
        #[serde(default)]
        seed: Option<u64>,
    },
}

fn default_centre() -> usize {
    5
}
fn default_bbd_centre() -> usize {
    3
}

/// The role of a design point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PointKind {
    /// A full-factorial grid point.
    Grid,
    /// A ±1 (or ±1/α) corner of a central composite design.
    Factorial,
    /// A star point of a central composite design.
    Axial,
    /// An edge midpoint of a Box–Behnken design.
    Edge,
    /// A centre run.
    Centre,
    /// A Latin hypercube sample.
    Sample,
}

impl PointKind {
    /// The snake_case name (the `point_kind` column).
    pub fn name(self) -> &'static str {
        match self {
            PointKind::Grid => "grid",
            PointKind::Factorial => "factorial",
            PointKind::Axial => "axial",
            PointKind::Edge => "edge",
            PointKind::Centre => "centre",
            PointKind::Sample => "sample",
        }
    }
}

/// A generated design: points in coded units (rows) and their roles.
#[derive(Debug, Clone, PartialEq)]
pub struct Design {
    /// Coded coordinates, one row per run, one column per factor.
    pub points: Vec<Vec<f64>>,
    /// Role of each run.
    pub kinds: Vec<PointKind>,
}

impl Design {
    /// Number of runs.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True with no runs.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Smallest and largest coded value of each factor over the design (the region it explores).
    pub fn coded_bounds(&self, k: usize) -> Vec<(f64, f64)> {
        (0..k)
            .map(|j| {
                self.points.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p[j]), hi.max(p[j])))
            })
            .collect()
    }
}

/// Axial distance of a rotatable CCD with `k` factors: α = (2^k)^¼ (Box & Hunter 1957).
pub fn rotatable_alpha(k: usize) -> f64 {
    (2f64.powi(k as i32)).powf(0.25)
}

impl DesignSpec {
    /// Generates the design for `k` factors; `stage_seed` is used when a Latin hypercube has no seed.
    pub fn generate(&self, k: usize, stage_seed: u64) -> Result<Design, DoeError> {
        if k == 0 {
            return Err(invalid("factors", 0, "a design needs at least one factor"));
        }
        match self {
            DesignSpec::FullFactorial { levels } => full_factorial(&expand_levels(levels, k)?),
            DesignSpec::CentralComposite { variant, centre_points } => central_composite(k, *variant, *centre_points),
            DesignSpec::BoxBehnken { centre_points } => box_behnken(k, *centre_points),
            DesignSpec::LatinHypercube { samples, seed } => latin_hypercube(k, *samples, seed.unwrap_or(stage_seed)),
        }
    }

    /// Short name (the `design` column).
    pub fn name(&self) -> &'static str {
        match self {
            DesignSpec::FullFactorial { .. } => "full_factorial",
            DesignSpec::CentralComposite { variant: CcdVariant::FaceCentred, .. } => "ccd_face_centred",
            DesignSpec::CentralComposite { variant: CcdVariant::Rotatable, .. } => "ccd_rotatable",
            DesignSpec::CentralComposite { variant: CcdVariant::RotatableInscribed, .. } => "ccd_rotatable_inscribed",
            DesignSpec::BoxBehnken { .. } => "box_behnken",
            DesignSpec::LatinHypercube { .. } => "latin_hypercube",
        }
    }
}

fn expand_levels(levels: &[usize], k: usize) -> Result<Vec<usize>, DoeError> {
    let l = match levels.len() {
        1 => vec![levels[0]; k],
        n if n == k => levels.to_vec(),
        n => return Err(invalid("levels", format!("{n} entries"), format!("give 1 entry or one per factor ({k})"))),
    };
    if let Some(&bad) = l.iter().find(|&&n| n < 2) {
        return Err(invalid("levels", bad, "each factor needs at least 2 levels"));
    }
    Ok(l)
}

/// Full factorial with `levels[i]` equally spaced levels in [−1, 1]; the first factor varies fastest.
pub fn full_factorial(levels: &[usize]) -> Result<Design, DoeError> {
    let total = levels.iter().try_fold(1usize, |acc, &n| acc.checked_mul(n));
    let total = match total {
        Some(t) if t <= 1_000_000 => t,
        _ => return Err(invalid("levels", format!("{levels:?}"), "more than 1e6 runs")),
    };
    let mut points = Vec::with_capacity(total);
    for mut idx in 0..total {
        let mut p = Vec::with_capacity(levels.len());
        for &n in levels {
            let i = idx % n;
            idx /= n;
            p.push(-1.0 + 2.0 * i as f64 / (n - 1) as f64);
        }
        points.push(p);
    }
    Ok(Design { kinds: vec![PointKind::Grid; points.len()], points })
}

/// Central composite design: 2^k corners (first factor fastest), then ±α on each axis, then centres.
pub fn central_composite(k: usize, variant: CcdVariant, centre_points: usize) -> Result<Design, DoeError> {
    if k > 10 {
        return Err(invalid("factors", k, "central composite designs are generated for k ≤ 10"));
    }
    let alpha = rotatable_alpha(k);
    let (corner, star) = match variant {
        CcdVariant::FaceCentred => (1.0, 1.0),
        CcdVariant::Rotatable => (1.0, alpha),
        CcdVariant::RotatableInscribed => (1.0 / alpha, 1.0),
    };
    let mut d = full_factorial(&vec![2; k])?;
    for p in &mut d.points {
        for x in p.iter_mut() {
            *x *= corner;
        }
    }
    d.kinds = vec![PointKind::Factorial; d.points.len()];
    for j in 0..k {
        for s in [-1.0, 1.0] {
            let mut p = vec![0.0; k];
            p[j] = s * star;
            d.points.push(p);
            d.kinds.push(PointKind::Axial);
        }
    }
    for _ in 0..centre_points {
        d.points.push(vec![0.0; k]);
        d.kinds.push(PointKind::Centre);
    }
    Ok(d)
}

/// Box–Behnken design for k = 3…5: for every factor pair (i < j) the four points (±1, ±1) with the other
/// factors at 0 (the published BBD for these k), then the centre runs.
pub fn box_behnken(k: usize, centre_points: usize) -> Result<Design, DoeError> {
    if !(3..=5).contains(&k) {
        return Err(invalid("factors", k, "Box–Behnken designs are generated for 3 to 5 factors"));
    }
    let mut d = Design { points: Vec::new(), kinds: Vec::new() };
    for i in 0..k {
        for j in i + 1..k {
            for (a, b) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)] {
                let mut p = vec![0.0; k];
                p[i] = a;
                p[j] = b;
                d.points.push(p);
                d.kinds.push(PointKind::Edge);
            }
        }
    }
    for _ in 0..centre_points {
        d.points.push(vec![0.0; k]);
        d.kinds.push(PointKind::Centre);
    }
    Ok(d)
}

/// Latin hypercube of `n` points: each factor's range [−1, 1] is cut into n equal strata, each stratum
/// holds exactly one point (uniform within it), and the strata of different factors are paired by
/// independent Fisher–Yates permutations from a ChaCha8 generator seeded with `seed`.
pub fn latin_hypercube(k: usize, n: usize, seed: u64) -> Result<Design, DoeError> {
    if n < 2 {
        return Err(invalid("samples", n, "a Latin hypercube needs at least 2 samples"));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut points = vec![vec![0.0; k]; n];
    for j in 0..k {
        let mut perm: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            let r = rng.random_range(0..=i);
            perm.swap(i, r);
        }
        for (i, p) in points.iter_mut().enumerate() {
            let u: f64 = rng.random_range(0.0..1.0);
            p[j] = -1.0 + 2.0 * (perm[i] as f64 + u) / n as f64;
        }
    }
    Ok(Design { kinds: vec![PointKind::Sample; n], points })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn count(d: &Design, kind: PointKind) -> usize {
        d.kinds.iter().filter(|&&k| k == kind).count()
    }

    #[test]
    fn ccd_counts_are_2k_plus_2k_plus_n0() {
        for k in 2..=5 {
            for n0 in [0, 1, 5] {
                for v in [CcdVariant::FaceCentred, CcdVariant::Rotatable, CcdVariant::RotatableInscribed] {
                    let d = central_composite(k, v, n0).unwrap();
                    assert_eq!(d.len(), (1 << k) + 2 * k + n0, "k={k} n0={n0} {v:?}");
                    assert_eq!(count(&d, PointKind::Factorial), 1 << k);
                    assert_eq!(count(&d, PointKind::Axial), 2 * k);
                    assert_eq!(count(&d, PointKind::Centre), n0);
                }
            }
        }
        // The thesis's Table 5.2: 13 runs for 2 factors with 5 centre points.
        assert_eq!(central_composite(2, CcdVariant::FaceCentred, 5).unwrap().len(), 13);
    }

    #[test]
    fn rotatable_alpha_and_rotatability() {
        assert!((rotatable_alpha(2) - 2f64.sqrt()).abs() < 1e-12);
        assert!((rotatable_alpha(3) - 1.681_792_830_507_429).abs() < 1e-12);
        assert!((rotatable_alpha(4) - 2.0).abs() < 1e-12);
        // k = 2 rotatable: corners and star points all at radius √2 (equal prediction variance on circles).
        let d = central_composite(2, CcdVariant::Rotatable, 0).unwrap();
        for p in &d.points {
            assert!(((p[0] * p[0] + p[1] * p[1]).sqrt() - 2f64.sqrt()).abs() < 1e-12);
        }
        // Rotatability condition: the fourth moment Σx_i⁴ = 3 Σx_i²x_j².
        let d = central_composite(3, CcdVariant::Rotatable, 2).unwrap();
        let m4: f64 = d.points.iter().map(|p| p[0].powi(4)).sum();
        let m22: f64 = d.points.iter().map(|p| p[0] * p[0] * p[1] * p[1]).sum();
        assert!((m4 - 3.0 * m22).abs() < 1e-9, "{m4} vs {m22}");
        let d = central_composite(3, CcdVariant::RotatableInscribed, 0).unwrap();
        let max = d.points.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs()));
        assert!((max - 1.0).abs() < 1e-12);
        assert!((d.points[0][0] + 1.0 / rotatable_alpha(3)).abs() < 1e-12);
    }

    #[test]
    fn face_centred_has_three_levels() {
        let d = central_composite(2, CcdVariant::FaceCentred, 5).unwrap();
        for p in &d.points {
            for x in p {
                assert!([-1.0, 0.0, 1.0].contains(x));
            }
        }
    }

    #[test]
    fn box_behnken_counts() {
        assert_eq!(box_behnken(3, 0).unwrap().len(), 12);
        assert_eq!(box_behnken(3, 3).unwrap().len(), 15);
        assert_eq!(box_behnken(4, 3).unwrap().len(), 27);
        assert_eq!(box_behnken(5, 6).unwrap().len(), 46);
        // no corner points: each non-centre point has exactly k − 2 zeros
        for p in &box_behnken(3, 0).unwrap().points {
            assert_eq!(p.iter().filter(|x| **x == 0.0).count(), 1);
        }
        assert!(box_behnken(2, 3).is_err());
        assert!(box_behnken(6, 3).is_err());
    }

    #[test]
    fn full_factorial_grid() {
        let d = full_factorial(&[3, 2]).unwrap();
        assert_eq!(d.len(), 6);
        assert_eq!(d.points[0], vec![-1.0, -1.0]);
        assert_eq!(d.points[1], vec![0.0, -1.0]);
        assert_eq!(d.points[5], vec![1.0, 1.0]);
        let spec = DesignSpec::FullFactorial { levels: vec![5] };
        assert_eq!(spec.generate(3, 0).unwrap().len(), 125);
        assert!(DesignSpec::FullFactorial { levels: vec![1] }.generate(2, 0).is_err());
        assert!(DesignSpec::FullFactorial { levels: vec![2, 2, 2] }.generate(2, 0).is_err());
    }

    #[test]
    fn latin_hypercube_one_point_per_stratum() {
        for (k, n) in [(1, 2), (2, 10), (4, 37)] {
            let d = latin_hypercube(k, n, 7).unwrap();
            assert_eq!(d.len(), n);
            for j in 0..k {
                let mut strata: Vec<usize> =
                    d.points.iter().map(|p| (((p[j] + 1.0) / 2.0 * n as f64).floor() as usize).min(n - 1)).collect();
                strata.sort_unstable();
                assert_eq!(strata, (0..n).collect::<Vec<_>>(), "k={k} n={n} factor {j}");
                assert!(d.points.iter().all(|p| (-1.0..=1.0).contains(&p[j])));
            }
        }
        // seeded: same seed same design, other seed other design
        assert_eq!(latin_hypercube(3, 20, 1).unwrap(), latin_hypercube(3, 20, 1).unwrap());
        assert_ne!(latin_hypercube(3, 20, 1).unwrap(), latin_hypercube(3, 20, 2).unwrap());
        assert!(latin_hypercube(2, 1, 0).is_err());
    }
}
