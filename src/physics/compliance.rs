//! Element compliances (eq. 2.1–2.4 of the thesis) and the lab rig's flexible-coupling law (eq. 6.5–6.6).

use serde::Deserialize;

use super::material::Material;

/// The four compliances of one lumped element (reciprocal stiffnesses).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Compliances {
    /// Axial compliance C_a = l/(EA) (m/N).
    pub axial: f64,
    /// Shear compliance C_s = l/(κGA) (m/N).
    pub shear: f64,
    /// Bending compliance C_b = l/(EI) (rad/(N·m)).
    pub bending: f64,
    /// Torsional compliance C_T = l/(GJ) (rad/(N·m)).
    pub torsional: f64,
}

/// Cross-section properties of a hollow circular section.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Section {
    /// Area A (m²).
    pub area: f64,
    /// Second moment of area I about a diameter (m⁴).
    pub second_moment: f64,
    /// Polar moment of area J (m⁴).
    pub polar_moment: f64,
}

impl Section {
    /// Hollow circle of outer radius `ro` (m) and inner radius `ri` (m).
    pub fn hollow_circle(ro: f64, ri: f64) -> Self {
        let pi = std::f64::consts::PI;
        let area = pi * (ro * ro - ri * ri);
        let second_moment = pi / 4.0 * (ro.powi(4) - ri.powi(4));
        Self { area, second_moment, polar_moment: 2.0 * second_moment }
    }
}

/// Cowper's shear coefficient κ of a hollow circular section (dimensionless), ν Poisson's ratio,
/// `ro`, `ri` in m. Solid circle ≈ 0.89, thin tube ≈ 0.53.
pub fn shear_coefficient(ro: f64, ri: f64, nu: f64) -> f64 {
    let m = if ro > 0.0 { ri / ro } else { 0.0 };
    let a = (1.0 + m * m).powi(2);
    6.0 * (1.0 + nu) * a / ((7.0 + 6.0 * nu) * a + (20.0 + 12.0 * nu) * m * m)
}

impl Compliances {
    /// Eq. 2.1–2.4 for a uniform hollow cylinder: length `l` (m), radii `ro`, `ri` (m).
    pub fn from_geometry(l: f64, ro: f64, ri: f64, mat: &Material) -> Self {
        let s = Section::hollow_circle(ro, ri);
        let kappa = shear_coefficient(ro, ri, mat.poisson_ratio());
        Self {
            axial: l / (mat.youngs_modulus * s.area),
            shear: l / (kappa * mat.shear_modulus * s.area),
            bending: l / (mat.youngs_modulus * s.second_moment),
            torsional: l / (mat.shear_modulus * s.polar_moment),
        }
    }

    /// Table 5.1 "proposed method" (FE-derived) compliances of the field stabilizer element.
    pub fn table_5_1_stabilizer() -> Self {
        Self { axial: 1.20e-10, shear: 5.61e-9, torsional: 3.68e-7, bending: 1.39e-9 }
    }

    /// Table 5.1 "proposed method" compliances of a drill-collar corner element.
    pub fn table_5_1_collar() -> Self {
        Self { axial: 1.54e-9, shear: 5.79e-7, torsional: 1.46e-6, bending: 1.12e-6 }
    }

    /// Table 5.1 "proposed method" compliances of a 10 m drill-pipe element.
    pub fn table_5_1_pipe() -> Self {
        Self { axial: 1.90e-8, shear: 2.37e-7, torsional: 1.20e-5, bending: 1.45e-5 }
    }

    /// Table 4.1 pipe segment (L = 4.3 m): `(C_A m/N, C_S m/N, C_B rad/(N·m))`; the table gives no torsional value.
    pub fn table_4_1_pipe() -> (f64, f64, f64) {
        (9.2e-9, 5.1e-8, 3.8e-8)
    }

    /// True if every compliance is finite and > 0.
    pub fn is_valid(&self) -> bool {
        [self.axial, self.shear, self.bending, self.torsional].iter().all(|c| c.is_finite() && *c > 0.0)
    }
}

/// Lab-rig flexible coupling, eq. 6.5 (axial shortening) and eq. 6.6 (torque vs twist).
///
/// The fitted polynomials are used on |θ| and made odd (torque) / even (shortening) in θ,
/// with their constant terms removed so that the untwisted coupling carries no load
/// (the fits' constants −0.0049 N·m and 5e-5 m are measurement offsets). Beyond
/// `max_twist` the torque is extended linearly with the slope at `max_twist` (the cubic
/// fit would otherwise soften to a negative stiffness near 1.64 rad).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlexibleCouplingLaw {
    /// Twist (rad) beyond which the torque law is extended linearly. Default 1.5 rad.
    #[serde(default = "default_max_twist")]
    pub max_twist: f64,
    /// Scale factor on the eq. 6.6 torque (dimensionless). Default 1.
    #[serde(default = "one")]
    pub torque_scale: f64,
    /// Scale factor on the eq. 6.5 shortening (dimensionless). Default 1.
    #[serde(default = "one")]
    pub shortening_scale: f64,
}

fn default_max_twist() -> f64 {
    1.5
}
fn one() -> f64 {
    1.0
}

impl Default for FlexibleCouplingLaw {
    fn default() -> Self {
        Self { max_twist: default_max_twist(), torque_scale: 1.0, shortening_scale: 1.0 }
    }
}

impl FlexibleCouplingLaw {
    fn p_torque(a: f64) -> f64 {
        ((-0.1342 * a + 0.3088) * a + 0.0699) * a
    }
    fn dp_torque(a: f64) -> f64 {
        (-0.4026 * a + 0.6176) * a + 0.0699
    }
    /// Restoring torque magnitude τ(θ) (N·m) for twist θ (rad); odd in θ.
    pub fn torque(&self, theta: f64) -> f64 {
        let a = theta.abs();
        let m = self.max_twist;
        let t = if a <= m { Self::p_torque(a) } else { Self::p_torque(m) + Self::dp_torque(m) * (a - m) };
        self.torque_scale * t * theta.signum()
    }
    /// Tangent torsional stiffness dτ/dθ (N·m/rad).
    pub fn stiffness(&self, theta: f64) -> f64 {
        let a = theta.abs().min(self.max_twist);
        self.torque_scale * Self::dp_torque(a)
    }
    /// Axial shortening s(θ) (m) for twist θ (rad); even in θ, zero at θ = 0.
    pub fn shortening(&self, theta: f64) -> f64 {
        let a = theta.abs();
        self.shortening_scale * ((0.0013 * a + 0.0038) * a + 0.0005) * a
    }
    /// ds/dθ (m/rad).
    pub fn shortening_slope(&self, theta: f64) -> f64 {
        let a = theta.abs();
        self.shortening_scale * ((0.0039 * a + 0.0076) * a + 0.0005) * theta.signum()
    }
    /// Stored torsional energy ∫₀^θ τ dθ (J).
    pub fn energy(&self, theta: f64) -> f64 {
        let a = theta.abs();
        let m = self.max_twist;
        let e = |x: f64| ((-0.1342 / 4.0 * x + 0.3088 / 3.0) * x + 0.0699 / 2.0) * x * x;
        let v = if a <= m {
            e(a)
        } else {
            let d = a - m;
            e(m) + Self::p_torque(m) * d + 0.5 * Self::dp_torque(m) * d * d
        };
        self.torque_scale * v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn geometry_compliances_match_eq_2_1_to_2_4() {
        let mat = Material::steel();
        let c = Compliances::from_geometry(10.0, 0.0635, 0.054, &mat);
        let s = Section::hollow_circle(0.0635, 0.054);
        assert_relative_eq!(c.axial, 10.0 / (200e9 * s.area), max_relative = 1e-12);
        assert_relative_eq!(c.torsional, 10.0 / (77e9 * s.polar_moment), max_relative = 1e-12);
        // Table 5.1 pipe element theory column: torsional 3.19e-5 is for a different pipe; check order only.
        assert!(c.torsional > 1e-6 && c.torsional < 1e-4);
    }

    #[test]
    fn shear_coefficient_limits() {
        assert_relative_eq!(shear_coefficient(1.0, 0.0, 0.3), 6.0 * 1.3 / (7.0 + 1.8), max_relative = 1e-12);
        let thin = shear_coefficient(1.0, 0.999, 0.3);
        assert!((thin - 0.53).abs() < 0.01, "{thin}");
    }

    #[test]
    fn coupling_law_is_consistent() {
        let law = FlexibleCouplingLaw::default();
        assert_eq!(law.torque(0.0), 0.0);
        assert_relative_eq!(law.torque(-0.7), -law.torque(0.7));
        // energy derivative equals torque, torque derivative equals stiffness
        for &th in &[0.2, 0.9, 1.4, 1.8] {
            let h = 1e-6;
            assert_relative_eq!(
                (law.energy(th + h) - law.energy(th - h)) / (2.0 * h),
                law.torque(th),
                max_relative = 1e-6
            );
            assert_relative_eq!(
                (law.shortening(th + h) - law.shortening(th - h)) / (2.0 * h),
                law.shortening_slope(th),
                max_relative = 1e-6
            );
        }
        assert_relative_eq!(
            (law.torque(0.5 + 1e-6) - law.torque(0.5 - 1e-6)) / 2e-6,
            law.stiffness(0.5),
            max_relative = 1e-6
        );
    }
}
