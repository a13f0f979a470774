//! Drilling-fluid forces: eq. 3.6 lateral damping ratio, eq. 3.7 axial drag, buoyancy U = Vρg (§3.2–3.3.1).

use serde::Deserialize;

/// How the lateral fluid damping coefficient is obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum LateralDampingModel {
    /// Eq. 3.6 ζ(d_min, τ, κ, ρ, v) re-evaluated every force evaluation from the instantaneous eccentricity.
    #[default]
    Eq36,
    /// A constant damping ratio `constant_damping_ratio` (fraction of critical).
    Constant,
    /// No lateral fluid damping.
    None,
}

fn default_true() -> bool {
    true
}
fn default_ref_len() -> f64 {
    10.0
}

/// Herschel–Bulkley drilling fluid and its force models.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidModel {
    /// Density ρ (kg/m³).
    pub density: f64,
    /// Yield stress τ (Pa).
    #[serde(default)]
    pub yield_stress: f64,
    /// Consistency index κ (kg/(m·s), i.e. Pa·sⁿ with n = 0.7 in the thesis' FSI runs).
    #[serde(default)]
    pub consistency: f64,
    /// Annular flow velocity v (m/s).
    #[serde(default)]
    pub flow_velocity: f64,
    /// Lateral damping model. Default eq. 3.6.
    #[serde(default)]
    pub lateral_damping: LateralDampingModel,
    /// Damping ratio (fraction of critical, e.g. 0.1) for [`LateralDampingModel::Constant`].
    #[serde(default)]
    pub constant_damping_ratio: f64,
    /// Apply the eq. 3.7 axial drag (upward, against gravity, i.e. the annular up-flow drags the string). Default true.
    #[serde(default = "default_true")]
    pub axial_drag: bool,
    /// Apply buoyancy U = Vρg. Default true.
    #[serde(default = "default_true")]
    pub buoyancy: bool,
    /// Length of the FSI repeating unit to which eq. 3.7's force and eq. 3.6's critical damping refer
    /// (m); the drag and the lateral damping coefficient of an element are scaled by `element length /
    /// drag_reference_length`, so both act per metre whatever the element length. Default 10 m.
    #[serde(default = "default_ref_len")]
    pub drag_reference_length: f64,
    /// Take the lateral damping as ζ of each element's own critical damping instead of per metre
    /// (thesis §3.2.1.2 literally, whose elements were the 10 m repeating units). Mesh-dependent: the
    /// damping per metre then grows as 1/l² as elements get shorter. Default false.
    #[serde(default)]
    pub damping_per_element: bool,
    /// Clamp the inputs of eq. 3.6/3.7 to the DoE ranges of Table 3.1/3.2 (d_min 6.46–36.46 mm, τ 0–10 Pa,
    /// κ 0–2, ρ 1000–1750 kg/m³, v 0.1–1.5 m/s) instead of extrapolating. Default true.
    #[serde(default = "default_true")]
    pub clamp_to_doe_range: bool,
}

impl FluidModel {
    /// A fluid with eq. 3.6 damping, eq. 3.7 drag and buoyancy.
    pub fn new(density: f64, yield_stress: f64, consistency: f64, flow_velocity: f64) -> Self {
        Self {
            density,
            yield_stress,
            consistency,
            flow_velocity,
            lateral_damping: LateralDampingModel::Eq36,
            constant_damping_ratio: 0.0,
            axial_drag: true,
            buoyancy: true,
            drag_reference_length: 10.0,
            damping_per_element: false,
            clamp_to_doe_range: true,
        }
    }

    fn inputs(&self, d_min_mm: f64) -> (f64, f64, f64, f64, f64) {
        if self.clamp_to_doe_range {
            (
                d_min_mm.clamp(6.46, 36.46),
                self.yield_stress.clamp(0.0, 10.0),
                self.consistency.clamp(0.0, 2.0),
                self.density.clamp(1000.0, 1750.0),
                self.flow_velocity.clamp(0.1, 1.5),
            )
        } else {
            (d_min_mm, self.yield_stress, self.consistency, self.density, self.flow_velocity)
        }
    }

    /// Lateral damping ratio (fraction of critical, not percent) at minimum wall distance `d_min` (m).
    pub fn damping_ratio(&self, d_min: f64) -> f64 {
        match self.lateral_damping {
            LateralDampingModel::Eq36 => {
                let (d, t, k, r, v) = self.inputs(d_min * 1e3);
                (zeta_eq36(d, t, k, r, v) / 100.0).max(0.0)
            }
            LateralDampingModel::Constant => self.constant_damping_ratio,
            LateralDampingModel::None => 0.0,
        }
    }

    /// Axial drag force of one repeating unit (N, ≥ 0) at minimum wall distance `d_min` (m).
    pub fn axial_drag_force(&self, d_min: f64) -> f64 {
        if !self.axial_drag {
            return 0.0;
        }
        let (d, t, k, r, v) = self.inputs(d_min * 1e3);
        axial_drag_eq37(d, t, k, r, v).max(0.0)
    }

    /// Buoyant force U = Vρg (N) on a displaced volume `volume` (m³) under gravity `g` (m/s²).
    pub fn buoyancy_force(&self, volume: f64, g: f64) -> f64 {
        if self.buoyancy { volume * self.density * g } else { 0.0 }
    }
}

/// Eq. 3.6 and 3.7 reduced to quadratics in d_min (mm) for fixed fluid properties (both models are exactly
/// quadratic in d_min), for a cheap evaluation every step: ζ% = z0 + z1·d + z2·d², √(1/(F+6)) = g0 + g1·d + g2·d².
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FluidCache {
    z: [f64; 3],
    g: [f64; 3],
    clamp: bool,
    model: LateralDampingModel,
    constant_ratio: f64,
    axial_drag: bool,
}

fn quad_fit(f: impl Fn(f64) -> f64) -> [f64; 3] {
    // exact for quadratics: sample at d = 0, 1, 2
    let (f0, f1, f2) = (f(0.0), f(1.0), f(2.0));
    let c2 = 0.5 * (f2 - 2.0 * f1 + f0);
    [f0, f1 - f0 - c2, c2]
}

impl FluidCache {
    /// Pre-compute for `fluid`.
    pub fn new(fluid: &FluidModel) -> Self {
        let (_, t, k, r, v) = fluid.inputs(20.0);
        Self {
            z: quad_fit(|d| zeta_eq36(d, t, k, r, v)),
            g: quad_fit(|d| eq37_transformed(d, t, k, r, v)),
            clamp: fluid.clamp_to_doe_range,
            model: fluid.lateral_damping,
            constant_ratio: fluid.constant_damping_ratio,
            axial_drag: fluid.axial_drag,
        }
    }
    #[inline]
    fn d_mm(&self, d_min: f64) -> f64 {
        let d = d_min * 1e3;
        if self.clamp { d.clamp(6.46, 36.46) } else { d }
    }
    /// Same as [`FluidModel::damping_ratio`] (fraction) for minimum wall distance `d_min` (m).
    #[inline]
    pub fn damping_ratio(&self, d_min: f64) -> f64 {
        match self.model {
            LateralDampingModel::Eq36 => {
                let d = self.d_mm(d_min);
                ((self.z[0] + d * (self.z[1] + d * self.z[2])) / 100.0).max(0.0)
            }
            LateralDampingModel::Constant => self.constant_ratio,
            LateralDampingModel::None => 0.0,
        }
    }
    /// Same as [`FluidModel::axial_drag_force`] (N) for `d_min` (m).
    #[inline]
    pub fn axial_drag_force(&self, d_min: f64) -> f64 {
        if !self.axial_drag {
            return 0.0;
        }
        let d = self.d_mm(d_min);
        let g = self.g[0] + d * (self.g[1] + d * self.g[2]);
        (1.0 / (g * g) - 6.0).max(0.0)
    }
}

/// Eq. 3.6 as printed in §3.2.1.3, term by term (the one copy of the published coefficients: the
/// response-surface verification refits Table 3.2 against it, and a test holds [`zeta_eq36`] to it), with the erratum of REFERENCE.md §2 (`+ 0.001447 + ρv` is
/// `+ 0.001447·ρ·v`); factors x1..x5 = d_min (mm), τ (Pa), κ (kg/(m·s)), ρ (kg/m³), v (m/s); ζ in percent.
pub const EQ_3_6: [(&str, f64); 24] = [
    ("1", 12.54627),
    ("x1", -0.693954),
    ("x2", -0.084),
    ("x3", 4.24983),
    ("x4", -0.001892),
    ("x5", -2.20353),
    ("x1*x2", 0.042799),
    ("x1*x3", 0.184160),
    ("x1*x4", 0.000276),
    ("x1*x5", 0.157667),
    ("x2*x3", -0.115017),
    ("x2*x5", -0.357980),
    ("x3*x4", 0.000089),
    ("x3*x5", -3.34267),
    ("x4*x5", 0.001447),
    ("x1^2", 0.006495),
    ("x2^2", 0.109795),
    ("x1*x2*x3", -0.007902),
    ("x1*x2*x5", 0.014765),
    ("x1*x3*x4", -0.000118),
    ("x1*x3*x5", -0.083163),
    ("x1*x4*x5", -0.000127),
    ("x3*x4*x5", 0.002956),
    ("x1*x2^2", -0.005616),
];

/// Eq. 3.6 with the erratum (`+ 0.001447·ρ·v`): damping ratio ζ in **percent**.
/// Units: `d` = d_min (mm), `t` = τ (Pa), `k` = κ (kg/(m·s)), `r` = ρ (kg/m³), `v` (m/s).
pub fn zeta_eq36(d: f64, t: f64, k: f64, r: f64, v: f64) -> f64 {
    12.54627 - 0.693954 * d - 0.084 * t + 4.24983 * k - 0.001892 * r - 2.20353 * v
        + 0.042799 * d * t
        + 0.184160 * d * k
        + 0.000276 * d * r
        + 0.157667 * d * v
        - 0.115017 * t * k
        - 0.357980 * t * v
        + 0.000089 * k * r
        - 3.34267 * k * v
        + 0.001447 * r * v
        + 0.006495 * d * d
        + 0.109795 * t * t
        - 0.007902 * d * t * k
        + 0.014765 * d * t * v
        - 0.000118 * d * k * r
        - 0.083163 * d * k * v
        - 0.000127 * d * r * v
        + 0.002956 * k * r * v
        - 0.005616 * d * t * t
}

/// Eq. 3.7 (with the `1.13421e-7` fix): axial drag F (N) from √(1/(F+6)) = polynomial.
/// Same units as [`zeta_eq36`].
pub fn axial_drag_eq37(d: f64, t: f64, k: f64, r: f64, v: f64) -> f64 {
    let g = eq37_transformed(d, t, k, r, v);
    1.0 / (g * g) - 6.0
}

/// Right-hand side of eq. 3.7, the transformed response √(1/(F+6)) (N^-1/2); units as [`zeta_eq36`].
pub fn eq37_transformed(d: f64, t: f64, k: f64, r: f64, v: f64) -> f64 {
    0.458515 - 0.008247 * d - 0.038522 * t - 0.082539 * k + 1.1e-6 * r - 0.091565 * v + 0.002308 * d * t
        - 0.000031 * d * k
        - 2.1e-7 * d * r
        + 0.009765 * d * v
        + 0.006870 * t * k
        + 1.01e-6 * t * r
        - 0.000888 * t * v
        + 1.4e-6 * k * r
        - 0.035233 * k * v
        - 0.000028 * r * v
        + 0.000201 * d * d
        + 0.000949 * t * t
        + 0.020037 * v * v
        + 1.13421e-7 * d * t * r
        + 0.000058 * d * t * v
        - 0.000650 * d * k * v
        - 1.6e-6 * t * k * r
        + 0.001970 * t * k * v
        + 0.000012 * k * r * v
        - 0.000059 * d * d * t
        - 0.000219 * d * d * v
}

/// Critical damping C_c = 2√(k m) (N·s/m) of stiffness `k` (N/m) and mass `m` (kg).
pub fn critical_damping(k: f64, m: f64) -> f64 {
    2.0 * (k * m).sqrt()
}

/// Lateral stiffness used for C_c (§3.2.1.2: force per unit midpoint deflection of a fixed–fixed beam):
/// k = 192·EI/l³ with EI = l/C_b; `length` (m), `bending_compliance` (rad/(N·m)); result N/m.
pub fn lateral_beam_stiffness(length: f64, bending_compliance: f64) -> f64 {
    192.0 / (bending_compliance * length * length)
}

#[cfg(test)]
/// Table 3.2 (the 50 FSI runs of the eq. 3.6/3.7 DoE), as printed (rounded to two decimals), for tests here
/// and in `doe`: d_min (mm), τ (Pa), κ, ρ (kg/m³), v (m/s), e (mm), ζ (%), F (N).
pub(crate) const TABLE_3_2: [[f64; 8]; 50] = [
    [36.46, 10., 0., 1750., 1.5, 0., 14.02, 12.91],
    [21.46, 5., 1., 1000., 0.8, 15., 11.54, 9.34],
    [36.46, 0., 0., 1000., 0.1, 0., 4.45, 0.00],
    [6.46, 10., 2., 1750., 1.5, 30., 23.49, 65.19],
    [6.46, 0., 2., 1750., 0.1, 30., 17.30, 11.50],
    [6.46, 10., 0., 1750., 0.1, 30., 16.96, 8.51],
    [21.46, 5., 1., 1750., 0.8, 15., 11.86, 9.03],
    [21.46, 5., 1., 1375., 0.8, 15., 11.83, 9.15],
    [36.46, 0., 2., 1000., 1.5, 0., 7.93, 162.14],
    [6.46, 10., 2., 1750., 0.1, 30., 22.14, 20.08],
    [21.46, 5., 0., 1375., 0.8, 15., 9.34, 2.76],
    [6.46, 0., 2., 1750., 1.5, 30., 19.47, 81.20],
    [21.46, 10., 1., 1375., 0.8, 15., 13.90, 5.14],
    [36.46, 10., 2., 1750., 0.1, 0., 14.02, 29.59],
    [36.46, 10., 0., 1000., 0.1, 0., 8.95, 12.82],
    [36.46, 10., 0., 1000., 1.5, 0., 12.69, 17.25],
    [6.46, 0., 2., 1000., 0.1, 30., 17.34, 11.52],
    [36.46, 0., 0., 1750., 1.5, 0., 8.37, 2.97],
    [21.46, 5., 1., 1375., 0.8, 15., 11.83, 9.22],
    [6.46, 10., 2., 1000., 1.5, 30., 15.58, 62.52],
    [6.46, 0., 0., 1750., 1.5, 30., 8.37, 2.97],
    [21.46, 5., 1., 1375., 0.8, 15., 11.83, 9.23],
    [6.46, 10., 2., 1000., 0.1, 30., 23.20, 20.08],
    [6.46, 0., 2., 1000., 1.5, 30., 14.47, 67.26],
    [21.46, 5., 1., 1375., 0.8, 15., 11.83, 9.23],
    [36.46, 0., 2., 1000., 0.1, 0., 17.34, 11.52],
    [36.46, 0., 0., 1750., 0.1, 0., 8.33, 0.02],
    [36.46, 5., 1., 1375., 0.8, 0., 14.45, 20.91],
    [21.46, 5., 1., 1375., 0.1, 15., 14.07, 7.65],
    [21.46, 5., 1., 1375., 0.8, 15., 11.83, 9.23],
    [6.46, 5., 1., 1375., 0.8, 30., 14.45, 20.93],
    [36.46, 0., 2., 1750., 0.1, 0., 17.30, 11.51],
    [6.46, 0., 0., 1000., 1.5, 30., 7.26, 1.70],
    [6.46, 10., 0., 1000., 1.5, 30., 12.69, 17.27],
    [36.46, 10., 0., 1750., 0.1, 0., 16.96, 8.52],
    [21.46, 5., 1., 1375., 0.8, 15., 11.83, 9.23],
    [6.46, 0., 0., 1750., 0.1, 30., 8.33, 0.02],
    [36.46, 10., 2., 1750., 1.5, 0., 11.91, 178.88],
    [36.46, 0., 2., 1750., 1.5, 0., 9.51, 175.48],
    [21.46, 5., 1., 1375., 0.8, 15., 11.83, 9.23],
    [36.46, 10., 2., 1000., 1.5, 0., 7.59, 165.65],
    [21.46, 5., 2., 1375., 0.8, 15., 14.28, 23.30],
    [36.46, 10., 2., 1000., 0.1, 0., 13.57, 28.84],
    [21.46, 5., 1., 1375., 0.8, 15., 11.83, 9.23],
    [6.46, 0., 0., 1000., 0.1, 30., 7.25, 0.01],
    [6.46, 10., 0., 1750., 1.5, 30., 12.94, 26.18],
    [6.46, 10., 0., 1000., 0.1, 30., 17.74, 8.53],
    [36.46, 0., 0., 1000., 1.5, 0., 4.21, 0.71],
    [21.46, 0., 1., 1375., 0.8, 15., 11.54, 9.37],
    [21.46, 5., 1., 1375., 1.5, 15., 11.00, 9.23],
];

#[cfg(test)]
mod tests {
    use super::*;

    fn r_squared(pairs: impl Iterator<Item = (f64, f64)>) -> f64 {
        let v: Vec<(f64, f64)> = pairs.collect();
        let mean = v.iter().map(|p| p.0).sum::<f64>() / v.len() as f64;
        let ss_tot: f64 = v.iter().map(|p| (p.0 - mean).powi(2)).sum();
        let ss_res: f64 = v.iter().map(|p| (p.0 - p.1).powi(2)).sum();
        1.0 - ss_res / ss_tot
    }

    /// Evaluates a monomial such as `x1*x2^2` at `x` = (d_min, τ, κ, ρ, v), parsed here by hand so that
    /// the check does not lean on the DoE term parser.
    fn monomial(term: &str, x: &[f64; 5]) -> f64 {
        if term == "1" {
            return 1.0;
        }
        term.split('*')
            .map(|f| {
                let (var, pow) = f.split_once('^').map_or((f, 1), |(v, p)| (v, p.parse::<i32>().unwrap()));
                x[var[1..].parse::<usize>().unwrap() - 1].powi(pow)
            })
            .product()
    }

    /// `zeta_eq36` holds exactly the 24 published terms: the two agree at 200 generic points of (and
    /// beyond) the DoE box. A wrong, missing or extra coefficient makes the difference a nonzero
    /// polynomial, which vanishes only on a set of measure zero, so a generic point exposes it; the
    /// tolerance is summation rounding (terms up to ~10³ in percent).
    #[test]
    fn zeta_eq36_is_the_published_equation_term_by_term() {
        assert_eq!(EQ_3_6.len(), 24);
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut u = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..200 {
            let x = [40.0 * u(), 12.0 * u(), 2.5 * u(), 900.0 + 1000.0 * u(), 2.0 * u()];
            let table: f64 = EQ_3_6.iter().map(|(t, c)| c * monomial(t, &x)).sum();
            let f = zeta_eq36(x[0], x[1], x[2], x[3], x[4]);
            assert!((f - table).abs() < 1e-10 * (1.0 + table.abs()), "{x:?}: {f} vs {table}");
        }
    }

    #[test]
    fn eq36_reproduces_table_3_2() {
        let r2 = r_squared(TABLE_3_2.iter().map(|r| (r[6], zeta_eq36(r[0], r[1], r[2], r[3], r[4]))));
        // §3.2.1.3: R² = 0.97 (REFERENCE §2: 0.972 with the erratum).
        assert!(r2 >= 0.97, "R² = {r2}");
        // The printed reading "+ 0.001447 + ρv" replaces 0.001447·ρv by 0.001447 + ρv: every row of
        // Table 3.2 (ρv ≥ 100, ζ ≤ 25 %) is then missed by more than 99 percentage points, while the
        // erratum reading stays within 3 points of every row.
        for r in TABLE_3_2.iter() {
            let z = zeta_eq36(r[0], r[1], r[2], r[3], r[4]);
            let printed = z - 0.001447 * r[3] * r[4] + 0.001447 + r[3] * r[4];
            assert!(printed - r[6] > 99.0, "{r:?}: printed reading {printed}");
            assert!((z - r[6]).abs() < 3.0, "{r:?}: {z}");
        }
    }

    #[test]
    fn eq37_reproduces_table_3_2() {
        let r2 = r_squared(TABLE_3_2.iter().map(|r| (r[7], axial_drag_eq37(r[0], r[1], r[2], r[3], r[4]))));
        assert!(r2 >= 0.96, "R² = {r2}");
    }

    #[test]
    fn cache_matches_full_models() {
        for &(t, k, r, v) in &[(5.0, 1.0, 1375.0, 0.8), (10.0, 2.0, 1750.0, 1.5), (0.0, 0.0, 1000.0, 0.1)] {
            let f = FluidModel::new(r, t, k, v);
            let c = FluidCache::new(&f);
            for i in 0..=40 {
                let d = i as f64 * 1e-3;
                assert!((c.damping_ratio(d) - f.damping_ratio(d)).abs() < 1e-12);
                let (a, b) = (c.axial_drag_force(d), f.axial_drag_force(d));
                assert!((a - b).abs() < 1e-9 * (1.0 + b), "{a} {b}");
            }
        }
    }

    #[test]
    fn d_min_follows_the_table_geometry_and_ratio_is_a_fraction() {
        // Table 3.2: d_min = 36.46 − e (mm)
        for r in TABLE_3_2.iter() {
            assert!((r[0] + r[5] - 36.46).abs() < 1e-9);
        }
        let f = FluidModel::new(1375.0, 5.0, 1.0, 0.8);
        let z = f.damping_ratio(0.02146);
        // Centre point of Table 3.2 (d_min 21.46 mm, τ 5, κ 1, ρ 1375, v 0.8): eq. 3.6 evaluated by
        // hand from the printed coefficients gives 12.034357874 %; the model must return it as a
        // fraction, to rounding.
        assert!((z - 0.12034357874).abs() < 1e-12, "ζ = {z}");
        // The table's eight replicated centre runs measured 11.83 %: eq. 3.6 is 0.20 points (1.7 %)
        // above them, its residual there, which is below the fit's residual standard deviation on
        // Table 3.2 (√(SSE/(n − p)), n = 50, p = 24).
        let sse: f64 = TABLE_3_2.iter().map(|r| (r[6] - zeta_eq36(r[0], r[1], r[2], r[3], r[4])).powi(2)).sum();
        let s = (sse / 26.0).sqrt();
        assert!((100.0 * z - 11.83).abs() < s, "ζ = {z}, residual sd {s}");
        let c = FluidModel { lateral_damping: LateralDampingModel::Constant, constant_damping_ratio: 0.05, ..f };
        assert_eq!(c.damping_ratio(0.01), 0.05);
        assert!((f.buoyancy_force(1.0, 9.81) - 1375.0 * 9.81).abs() < 1e-9);
    }
}
