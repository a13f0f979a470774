//! Stresses at a monitored location from the six section loads.
//!
//! Two routes:
//! - **nominal** ([`NominalStressRoute`]): tube section properties from OD/ID, M·c/I, F/A, T·r/J and
//!   a transverse-shear estimate, times fatigue notch factors K_f;
//! - **FE influence coefficients** ([`InfluenceMatrix`]): stress component per unit load from
//!   static FE runs (the thesis's route: 5.7353e5 Pa per N·m at the thread root), superposed
//!   linearly.
//!
//! Load order everywhere: `[bending_x, bending_y, shear_x, shear_y, axial, torque]`.
//!
//! Sign conventions (nominal route): z is the pipe axis; a surface point at angle θ (from x
//! towards y) sits at (c cos θ, c sin θ). Bending stress σ = (M_x·y − M_y·x)/I; axial tension
//! positive; the surface shear τ is the component along the tangent t = (−sin θ, cos θ) and the
//! axis, positive for positive torque; a transverse shear force V gives τ = k·(V·t) with
//! k = 2/A (thin tube, exact maximum at the neutral axis) or 4/(3A) (solid round, the average across
//! the neutral-axis chord, used as the surface value).

use serde::{Deserialize, Serialize};

use super::error::{FatigueError, Result, check_finite, check_positive};

/// Six sample-aligned section-load histories at one location.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoadHistory<'a> {
    /// Bending moment about x \[N·m\].
    pub bending_x: &'a [f64],
    /// Bending moment about y \[N·m\].
    pub bending_y: &'a [f64],
    /// Transverse shear force along x \[N\].
    pub shear_x: &'a [f64],
    /// Transverse shear force along y \[N\].
    pub shear_y: &'a [f64],
    /// Axial force, tension positive \[N\].
    pub axial: &'a [f64],
    /// Torque about the pipe axis \[N·m\].
    pub torque: &'a [f64],
}

/// Names of the six loads, in the canonical order.
pub const LOAD_NAMES: [&str; 6] = ["bending_x", "bending_y", "shear_x", "shear_y", "axial", "torque"];

impl<'a> LoadHistory<'a> {
    /// The history of six columns given in the order of [`LOAD_NAMES`].
    pub fn from_columns(columns: &'a [Vec<f64>; 6]) -> Self {
        let [bending_x, bending_y, shear_x, shear_y, axial, torque] = columns;
        LoadHistory { bending_x, bending_y, shear_x, shear_y, axial, torque }
    }

    /// The six channels in canonical order.
    pub fn channels(&self) -> [&'a [f64]; 6] {
        [self.bending_x, self.bending_y, self.shear_x, self.shear_y, self.axial, self.torque]
    }

    /// Checks equal lengths and finite samples; returns the common length.
    pub fn check(&self) -> Result<usize> {
        let ch = self.channels();
        let n = ch[0].len();
        for (name, c) in LOAD_NAMES.iter().zip(ch) {
            if c.len() != n {
                return Err(FatigueError::LengthMismatch { what: name, expected: n, found: c.len() });
            }
            check_finite(name, c)?;
        }
        Ok(n)
    }
}

/// Circular tube (or solid round with `inner_diameter = 0`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TubeSection {
    /// Outer diameter \[m\].
    pub outer_diameter: f64,
    /// Inner diameter \[m\] (0 for a solid bar).
    pub inner_diameter: f64,
}

impl TubeSection {
    /// Checks 0 ≤ ID < OD, both finite.
    pub fn check(&self) -> Result<()> {
        check_positive("outer_diameter", self.outer_diameter, "outer diameter in metres (e.g. 0.127 for 5-in pipe)")?;
        if !(self.inner_diameter.is_finite() && self.inner_diameter >= 0.0 && self.inner_diameter < self.outer_diameter)
        {
            return Err(FatigueError::InvalidParameter {
                name: "inner_diameter",
                value: self.inner_diameter,
                hint: "inner diameter in metres, 0 ≤ ID < OD",
            });
        }
        Ok(())
    }

    /// Area A \[m²\].
    pub fn area(&self) -> f64 {
        std::f64::consts::FRAC_PI_4 * (self.outer_diameter.powi(2) - self.inner_diameter.powi(2))
    }

    /// Second moment of area I \[m⁴\].
    pub fn second_moment(&self) -> f64 {
        std::f64::consts::PI / 64.0 * (self.outer_diameter.powi(4) - self.inner_diameter.powi(4))
    }

    /// Polar moment J = 2I \[m⁴\].
    pub fn polar_moment(&self) -> f64 {
        2.0 * self.second_moment()
    }

    /// Outer fibre distance c = OD/2 \[m\].
    pub fn outer_radius(&self) -> f64 {
        0.5 * self.outer_diameter
    }
}

/// Fatigue notch factors applied to the nominal stresses (1 = plain pipe body).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StressConcentration {
    /// K_f for bending.
    pub bending: f64,
    /// K_f for axial load.
    pub axial: f64,
    /// K_fs for torsion (also applied to transverse shear).
    pub torsion: f64,
}

impl Default for StressConcentration {
    fn default() -> Self {
        StressConcentration { bending: 1.0, axial: 1.0, torsion: 1.0 }
    }
}

impl StressConcentration {
    /// Checks every factor is finite and ≥ 1.
    pub fn check(&self) -> Result<()> {
        for (name, v) in [("kf_bending", self.bending), ("kf_axial", self.axial), ("kfs_torsion", self.torsion)] {
            if !(v.is_finite() && v >= 1.0) {
                return Err(FatigueError::InvalidParameter { name, value: v, hint: "fatigue notch factors are ≥ 1" });
            }
        }
        Ok(())
    }
}

/// Transverse-shear model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TransverseShear {
    /// Neglect transverse shear (usual for slender pipe: it is small next to bending).
    #[default]
    Ignore,
    /// Thin-walled tube: τ_max = 2V/A.
    ThinTube,
    /// Solid round: τ = 4V/(3A).
    Solid,
}

/// Where on the circumference the stress is evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum FibreLocation {
    /// A material point at a fixed angle θ \[rad\] in the load axes. For a rotating string with
    /// loads in body-fixed axes this follows one material point (the honest fatigue choice).
    Angle {
        /// θ \[rad\] from x towards y.
        theta: f64,
    },
    /// The instantaneous most-tensile bending fibre, θ*(t) = atan2(M_x, −M_y). An envelope: it
    /// hides the rotation of the bending vector relative to the material, so it is not a
    /// material-point history (conservative for the mean, unconservative for rotating bending).
    PeakFibre,
}

/// Nominal-stress route configuration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NominalStressRoute {
    /// Section at the location.
    pub section: TubeSection,
    /// Notch factors.
    #[serde(default)]
    pub kf: StressConcentration,
    /// Transverse-shear model.
    #[serde(default)]
    pub shear: TransverseShear,
    /// Point on the circumference.
    pub location: FibreLocation,
}

/// Component stress histories at a point, split by load type (all in Pa, notch factors applied).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct NominalComponents {
    /// K_f,axial · F/A.
    pub axial: Vec<f64>,
    /// K_f,bending · bending stress at the point.
    pub bending: Vec<f64>,
    /// K_fs · T·c/J.
    pub torsion: Vec<f64>,
    /// K_fs · transverse shear at the point.
    pub transverse_shear: Vec<f64>,
}

impl NominalComponents {
    /// Plane-stress state at the surface: σ = axial + bending, τ = torsion + transverse shear.
    pub fn plane_stress(&self) -> ComponentStresses {
        ComponentStresses {
            sigma: self.axial.iter().zip(&self.bending).map(|(a, b)| a + b).collect(),
            tau: self.torsion.iter().zip(&self.transverse_shear).map(|(a, b)| a + b).collect(),
        }
    }
}

/// Surface plane-stress histories: normal stress along the axis and in-plane shear \[Pa\].
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ComponentStresses {
    /// Axial normal stress σ_x(t) \[Pa\] (axial + bending).
    pub sigma: Vec<f64>,
    /// Shear stress τ_xy(t) \[Pa\] (torsion + transverse shear).
    pub tau: Vec<f64>,
}

impl NominalStressRoute {
    /// Checks section, notch factors and angle.
    pub fn check(&self) -> Result<()> {
        self.section.check()?;
        self.kf.check()?;
        if let FibreLocation::Angle { theta } = self.location
            && !theta.is_finite()
        {
            return Err(FatigueError::InvalidParameter {
                name: "theta",
                value: theta,
                hint: "give the angle in radians",
            });
        }
        Ok(())
    }

    /// Component stress histories from the loads.
    pub fn components(&self, loads: &LoadHistory<'_>) -> Result<NominalComponents> {
        self.check()?;
        let n = loads.check()?;
        let s = &self.section;
        let (a, i, j, c) = (s.area(), s.second_moment(), s.polar_moment(), s.outer_radius());
        let kv = match self.shear {
            TransverseShear::Ignore => 0.0,
            TransverseShear::ThinTube => 2.0 / a,
            TransverseShear::Solid => 4.0 / (3.0 * a),
        };
        let kf = self.kf;
        let mut out = NominalComponents {
            axial: Vec::with_capacity(n),
            bending: Vec::with_capacity(n),
            torsion: Vec::with_capacity(n),
            transverse_shear: Vec::with_capacity(n),
        };
        for k in 0..n {
            let (mx, my) = (loads.bending_x[k], loads.bending_y[k]);
            let theta = match self.location {
                FibreLocation::Angle { theta } => theta,
                FibreLocation::PeakFibre => mx.atan2(-my),
            };
            let (st, ct) = theta.sin_cos();
            out.axial.push(kf.axial * loads.axial[k] / a);
            out.bending.push(kf.bending * c * (mx * st - my * ct) / i);
            out.torsion.push(kf.torsion * loads.torque[k] * c / j);
            out.transverse_shear.push(kf.torsion * kv * (-loads.shear_x[k] * st + loads.shear_y[k] * ct));
        }
        Ok(out)
    }

    /// Surface plane-stress histories (σ, τ).
    pub fn stresses(&self, loads: &LoadHistory<'_>) -> Result<ComponentStresses> {
        Ok(self.components(loads)?.plane_stress())
    }
}

/// FE influence coefficients: row r gives stress component r \[Pa\] per unit of each load
/// (Pa per N·m for moments and torque, Pa per N for forces), in the canonical load order.
/// With `N` components this is the 6×N matrix of the thesis's unit-load FE runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InfluenceMatrix {
    /// Names of the stress components (e.g. "sigma_zz", "tau_zt").
    pub components: Vec<String>,
    /// One row of six coefficients per component.
    pub coefficients: Vec<[f64; 6]>,
}

impl InfluenceMatrix {
    /// Checks names and rows match and every coefficient is finite.
    pub fn check(&self) -> Result<()> {
        if self.components.len() != self.coefficients.len() {
            return Err(FatigueError::LengthMismatch {
                what: "influence matrix rows vs component names",
                expected: self.components.len(),
                found: self.coefficients.len(),
            });
        }
        for row in &self.coefficients {
            check_finite("influence coefficient", row)?;
        }
        Ok(())
    }

    /// Stress histories of every component: σ_r(t) = Σ_j C\[r\]\[j\]·load_j(t).
    pub fn apply(&self, loads: &LoadHistory<'_>) -> Result<Vec<Vec<f64>>> {
        self.check()?;
        let n = loads.check()?;
        let ch = loads.channels();
        Ok(self
            .coefficients
            .iter()
            .map(|row| (0..n).map(|k| (0..6).map(|j| row[j] * ch[j][k]).sum()).collect())
            .collect())
    }

    /// Surface plane-stress histories from the named normal and shear components.
    pub fn plane_stress(&self, loads: &LoadHistory<'_>, sigma: &str, tau: &str) -> Result<ComponentStresses> {
        let find = |name: &str| {
            self.components.iter().position(|c| c == name).ok_or_else(|| FatigueError::InvalidTable {
                what: "influence matrix",
                reason: format!("no component named `{name}`; available: {:?}", self.components),
            })
        };
        let (is, it) = (find(sigma)?, find(tau)?);
        let mut all = self.apply(loads)?;
        let tau_h = std::mem::take(&mut all[it]);
        let sigma_h = if is == it { tau_h.clone() } else { std::mem::take(&mut all[is]) };
        Ok(ComponentStresses { sigma: sigma_h, tau: tau_h })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn pipe() -> TubeSection {
        TubeSection { outer_diameter: 0.127, inner_diameter: 0.108 }
    }

    #[test]
    fn section_properties() {
        let s = pipe();
        assert_relative_eq!(s.area(), std::f64::consts::PI / 4.0 * (0.127f64.powi(2) - 0.108f64.powi(2)));
        assert_relative_eq!(s.polar_moment(), 2.0 * s.second_moment());
        assert!(TubeSection { outer_diameter: 0.1, inner_diameter: 0.1 }.check().is_err());
        assert!(TubeSection { outer_diameter: -0.1, inner_diameter: 0.0 }.check().is_err());
    }

    #[test]
    fn nominal_route_hand_values() {
        let s = pipe();
        let z = [0.0; 2];
        let (m, f, t, v) = ([1e4, 1e4], [2e5, 2e5], [5e3, 5e3], [1e4, 1e4]);
        let loads = LoadHistory { bending_x: &m, bending_y: &z, shear_x: &z, shear_y: &v, axial: &f, torque: &t };
        let kf = StressConcentration { bending: 2.0, axial: 1.5, torsion: 1.2 };
        // θ = 90°: top fibre of M_x bending; V_y shear vanishes there.
        let r = NominalStressRoute {
            section: s,
            kf,
            shear: TransverseShear::ThinTube,
            location: FibreLocation::Angle { theta: std::f64::consts::FRAC_PI_2 },
        };
        let c = r.components(&loads).unwrap();
        assert_relative_eq!(c.bending[0], 2.0 * 1e4 * s.outer_radius() / s.second_moment(), max_relative = 1e-12);
        assert_relative_eq!(c.axial[0], 1.5 * 2e5 / s.area(), max_relative = 1e-12);
        assert_relative_eq!(c.torsion[0], 1.2 * 5e3 * s.outer_radius() / s.polar_moment(), max_relative = 1e-12);
        assert!(c.transverse_shear[0].abs() < 1e-6);
        // θ = 0: neutral axis of M_x; thin-tube shear 2V/A.
        let r0 = NominalStressRoute { location: FibreLocation::Angle { theta: 0.0 }, ..r };
        let c0 = r0.components(&loads).unwrap();
        assert!(c0.bending[0].abs() < 1e-6);
        assert_relative_eq!(c0.transverse_shear[0], 1.2 * 2.0 * 1e4 / s.area(), max_relative = 1e-12);
        let solid = NominalStressRoute { shear: TransverseShear::Solid, ..r0 };
        assert_relative_eq!(
            solid.components(&loads).unwrap().transverse_shear[0],
            1.2 * 4.0 * 1e4 / (3.0 * s.area()),
            max_relative = 1e-12
        );
        // Peak fibre: |M| c / I whatever the direction of M.
        let (mx, my) = ([3e3], [-4e3]);
        let z1 = [0.0];
        let l2 = LoadHistory { bending_x: &mx, bending_y: &my, shear_x: &z1, shear_y: &z1, axial: &z1, torque: &z1 };
        let p = NominalStressRoute { location: FibreLocation::PeakFibre, kf: StressConcentration::default(), ..r };
        assert_relative_eq!(
            p.stresses(&l2).unwrap().sigma[0],
            5e3 * s.outer_radius() / s.second_moment(),
            max_relative = 1e-12
        );
    }

    #[test]
    fn load_history_errors_name_channel() {
        let a = [0.0; 3];
        let b = [0.0; 2];
        let mut bad = [0.0; 3];
        bad[1] = f64::NAN;
        let l = LoadHistory { bending_x: &a, bending_y: &a, shear_x: &b, shear_y: &a, axial: &a, torque: &a };
        assert!(matches!(l.check(), Err(FatigueError::LengthMismatch { what: "shear_x", .. })));
        let l = LoadHistory { bending_x: &a, bending_y: &a, shear_x: &a, shear_y: &a, axial: &a, torque: &bad };
        let e = l.check().unwrap_err();
        assert!(e.to_string().contains("torque sample 1 is NaN"), "{e}");
    }

    #[test]
    fn influence_matrix_superposes() {
        let m = [1.0, 2.0];
        let t = [10.0, 20.0];
        let z = [0.0; 2];
        let loads = LoadHistory { bending_x: &m, bending_y: &z, shear_x: &z, shear_y: &z, axial: &z, torque: &t };
        let im = InfluenceMatrix {
            components: vec!["sigma".into(), "tau".into()],
            coefficients: vec![[5.7353e5, 0.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0, 0.0, 3.0e4]],
        };
        let ps = im.plane_stress(&loads, "sigma", "tau").unwrap();
        assert_eq!(ps.sigma, vec![5.7353e5, 2.0 * 5.7353e5]);
        assert_eq!(ps.tau, vec![3.0e5, 6.0e5]);
        assert!(im.plane_stress(&loads, "sxx", "tau").is_err());
    }
}
