//! Linear-elastic isotropic materials.

use serde::Deserialize;

/// Linear-elastic isotropic material.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Young's modulus E (Pa).
    pub youngs_modulus: f64,
    /// Shear modulus G (Pa).
    pub shear_modulus: f64,
    /// Density ρ (kg/m³).
    pub density: f64,
}

impl Material {
    /// Drill-string steel: E = 200 GPa, G = 77 GPa, ρ = 7850 kg/m³.
    pub fn steel() -> Self {
        Self { youngs_modulus: 200e9, shear_modulus: 77e9, density: 7850.0 }
    }

    /// Poisson's ratio ν = E/(2G) − 1 (dimensionless).
    pub fn poisson_ratio(&self) -> f64 {
        self.youngs_modulus / (2.0 * self.shear_modulus) - 1.0
    }

    /// Axial wave speed √(E/ρ) (m/s).
    pub fn axial_wave_speed(&self) -> f64 {
        (self.youngs_modulus / self.density).sqrt()
    }

    /// Torsional wave speed √(G/ρ) (m/s).
    pub fn torsional_wave_speed(&self) -> f64 {
        (self.shear_modulus / self.density).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn p5_wave_speeds() {
        let m = Material { youngs_modulus: 200e9, shear_modulus: 77e9, density: 8000.0 };
        assert_relative_eq!(m.axial_wave_speed(), 5000.0, max_relative = 1e-12);
        assert_relative_eq!(m.torsional_wave_speed(), 3102.4, max_relative = 1e-4);
    }
}
