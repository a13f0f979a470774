//! Axial and lateral excitations: the lab rig's cam-profile bit, formation-induced bottom-hole
//! profile for field strings, and rotating mass imbalance.

use std::f64::consts::TAU;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::error::{Result, ScenarioError, require_non_negative};

/// A bottom-hole surface height h(θ) seen by the bit as a function of its spin angle.
///
/// Heights are in m, upward positive (a higher bottom pushes the bit up); angles in rad.
pub trait BottomProfile {
    /// Bottom height under the bit at bit angle `angle` (m).
    fn height(&self, angle: f64) -> f64;
    /// dh/dθ (m/rad); the imposed axial velocity is `slope(θ)·ω`.
    fn slope(&self, angle: f64) -> f64;

    /// Penalty contact force (N, upward on the bit) for a bit whose face is at `bit_elevation` (m,
    /// same datum as `height`), with contact `stiffness` (N/m) and `damping` (N·s/m) acting on the
    /// approach velocity slope·ω − `bit_axial_velocity` (m/s, upward positive). Zero when separated;
    /// never pulling (the damping term is clipped so the force stays ≥ 0).
    fn contact_force(
        &self,
        angle: f64,
        omega: f64,
        bit_elevation: f64,
        bit_axial_velocity: f64,
        stiffness: f64,
        damping: f64,
    ) -> f64 {
        let pen = self.height(angle) - bit_elevation;
        if pen <= 0.0 {
            return 0.0;
        }
        let approach = self.slope(angle) * omega - bit_axial_velocity;
        (stiffness * pen + damping * approach).max(0.0)
    }
}

/// The lab rig's cam-profile bit (thesis §6.4.1, Fig. 6.6): a flat bit with a discontinuous
/// (saw-tooth) cam meshing with a matching profile on the hole bottom.
///
/// In forward (clockwise on the rig) rotation each lobe lifts the bit along a ramp by `lift` and then
/// drops it: one axial impact per lobe, i.e. bit bounce at `lobes × rotary frequency`. In reverse the
/// vertical faces lock ("chatter mechanism"); that regime is represented in drilltwin by the high-μ_s
/// stick-slip scenario rather than by this profile. The thesis text gives neither the lobe count nor the
/// lift height (they are only in the CAD figures), so the defaults [`CamProfile::lab_rig`] (4 lobes,
/// 2 mm) are our assumption, to be replaced when the drawings are read.
///
/// The drop is not a true step: it happens over `drop_fraction` of a lobe with a smoothstep
/// (C¹), so slope and force stay bounded for an explicit integrator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CamProfile {
    /// Number of lobes per revolution (–).
    pub lobes: u32,
    /// Lift height of each lobe (m).
    pub lift: f64,
    /// Fraction of a lobe over which the bit drops back (0 < f < 1), default 0.05.
    pub drop_fraction: f64,
}

impl CamProfile {
    /// Lab rig assumption: 4 lobes, 2 mm lift, 5 % drop.
    pub fn lab_rig() -> Self {
        Self { lobes: 4, lift: 2e-3, drop_fraction: 0.05 }
    }

    /// Validate: lobes ≥ 1, lift ≥ 0, 0 < drop_fraction < 1.
    pub fn check(&self) -> Result<()> {
        if self.lobes == 0 {
            return Err(ScenarioError::InvalidParameter {
                name: "lobes".into(),
                value: 0.0,
                reason: "need at least one lobe".into(),
            });
        }
        require_non_negative("lift", self.lift)?;
        if !(self.drop_fraction > 0.0 && self.drop_fraction < 1.0) {
            return Err(ScenarioError::InvalidParameter {
                name: "drop_fraction".into(),
                value: self.drop_fraction,
                reason: "must lie strictly between 0 and 1".into(),
            });
        }
        Ok(())
    }

    /// Position within the current lobe, 0 ≤ s < 1.
    fn phase(&self, angle: f64) -> f64 {
        (angle * self.lobes as f64 / TAU).rem_euclid(1.0)
    }

    /// Bit-bounce excitation frequency (Hz) at rotary speed `omega` (rad/s).
    pub fn impact_frequency(&self, omega: f64) -> f64 {
        self.lobes as f64 * omega.abs() / TAU
    }
}

impl BottomProfile for CamProfile {
    fn height(&self, angle: f64) -> f64 {
        let s = self.phase(angle);
        let rise = 1.0 - self.drop_fraction;
        if s < rise {
            self.lift * s / rise
        } else {
            let u = (s - rise) / self.drop_fraction;
            self.lift * (1.0 - u * u * (3.0 - 2.0 * u))
        }
    }

    fn slope(&self, angle: f64) -> f64 {
        let s = self.phase(angle);
        let rise = 1.0 - self.drop_fraction;
        let ds_dtheta = self.lobes as f64 / TAU;
        if s < rise {
            self.lift / rise * ds_dtheta
        } else {
            let u = (s - rise) / self.drop_fraction;
            -self.lift * 6.0 * u * (1.0 - u) / self.drop_fraction * ds_dtheta
        }
    }
}

/// Formation-induced bottom profile for field strings: h(θ) = a sin(nθ) plus seeded random roughness.
///
/// The n-lobed term is the classic bottom-hole pattern of a tri-cone bit (n = 3) or of a PDC bit's
/// blade count; the roughness is a sum of `modes` sinusoids in θ with non-integer wavenumbers drawn
/// uniformly in [1, `max_wavenumber`] rad⁻¹ and random phases (ChaCha8, `seed`), scaled to the
/// requested RMS, so the profile is not periodic per revolution but is reproducible per seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FormationExcitation {
    lobes: u32,
    amplitude: f64,
    /// (wavenumber rad⁻¹, amplitude m, phase rad) of each roughness mode.
    modes: Vec<(f64, f64, f64)>,
}

impl FormationExcitation {
    /// Build the profile. `lobes` (–, 0 disables the lobed term), `amplitude` (m), `roughness_rms` (m),
    /// `modes` (count of roughness sinusoids), `max_wavenumber` (rad⁻¹, ≥ 1), `seed`.
    pub fn new(
        lobes: u32,
        amplitude: f64,
        roughness_rms: f64,
        modes: usize,
        max_wavenumber: f64,
        seed: u64,
    ) -> Result<Self> {
        require_non_negative("amplitude", amplitude)?;
        require_non_negative("roughness_rms", roughness_rms)?;
        if !(max_wavenumber.is_finite() && max_wavenumber >= 1.0) {
            return Err(ScenarioError::InvalidParameter {
                name: "max_wavenumber".into(),
                value: max_wavenumber,
                reason: "must be finite and >= 1 rad^-1".into(),
            });
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        // Equal amplitudes a with K·a²/2 = rms².
        let a = if modes > 0 { roughness_rms * (2.0 / modes as f64).sqrt() } else { 0.0 };
        let modes = (0..modes)
            .map(|_| {
                let k = if max_wavenumber > 1.0 { rng.random_range(1.0..max_wavenumber) } else { 1.0 };
                let ph = rng.random_range(0.0..TAU);
                (k, a, ph)
            })
            .collect();
        Ok(Self { lobes, amplitude, modes })
    }

    /// Number of lobes of the deterministic term (–).
    pub fn lobes(&self) -> u32 {
        self.lobes
    }

    /// Amplitude of the lobed term (m).
    pub fn amplitude(&self) -> f64 {
        self.amplitude
    }
}

impl BottomProfile for FormationExcitation {
    fn height(&self, angle: f64) -> f64 {
        let lobed = self.amplitude * (self.lobes as f64 * angle).sin();
        lobed + self.modes.iter().map(|&(k, a, ph)| a * (k * angle + ph).sin()).sum::<f64>()
    }

    fn slope(&self, angle: f64) -> f64 {
        let n = self.lobes as f64;
        let lobed = self.amplitude * n * (n * angle).cos();
        lobed + self.modes.iter().map(|&(k, a, ph)| a * k * (k * angle + ph).cos()).sum::<f64>()
    }
}

/// Rotating mass-imbalance force [F_x, F_y] (N) = m_u·e·ω²·[cos(φ + phase), sin(φ + phase)].
///
/// `mass_eccentricity` m_u·e (kg·m), `spin_speed` ω (rad/s), `spin_angle` φ (rad), `phase` (rad).
/// This is the centripetal reaction of an eccentric mass rotating with the section, the forward-whirl
/// driver of thesis §3.3 (and of the lab rig's displaced flexible coupling, §6.4.1). The tangential
/// term m_u e ω̇ is omitted: it is small unless the spin accelerates violently (stick-slip bursts).
/// The mechanics crate has an equivalent `MassImbalance` external load; this pure function is for
/// other integrators and for tests.
pub fn imbalance_force(mass_eccentricity: f64, spin_speed: f64, spin_angle: f64, phase: f64) -> [f64; 2] {
    let f = mass_eccentricity * spin_speed * spin_speed;
    let a = spin_angle + phase;
    [f * a.cos(), f * a.sin()]
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::{assert_abs_diff_eq, assert_relative_eq};

    #[test]
    fn cam_profile_shape() {
        let c = CamProfile::lab_rig();
        c.check().unwrap();
        assert_abs_diff_eq!(c.height(0.0), 0.0);
        let lobe = TAU / 4.0;
        // Top of the ramp just before the drop.
        assert_relative_eq!(c.height(0.95 * lobe - 1e-12), 2e-3, max_relative = 1e-6);
        assert_abs_diff_eq!(c.height(lobe - 1e-12), 0.0, epsilon = 1e-9);
        // Periodic per lobe, and in negative angles.
        assert_abs_diff_eq!(c.height(0.3), c.height(0.3 + lobe), epsilon = 1e-12);
        assert_abs_diff_eq!(c.height(-0.3), c.height(-0.3 + 4.0 * lobe), epsilon = 1e-12);
        assert_relative_eq!(c.impact_frequency(TAU), 4.0);
        // Slope matches a finite difference, on the ramp and in the drop.
        for &th in &[0.2, 1.0, 0.96 * lobe, 0.99 * lobe] {
            let h = 1e-7;
            let fd = (c.height(th + h) - c.height(th - h)) / (2.0 * h);
            assert_relative_eq!(c.slope(th), fd, max_relative = 1e-4);
        }
        // Continuity across the whole revolution.
        let mut prev = c.height(0.0);
        for i in 1..100000 {
            let hcur = c.height(i as f64 * TAU / 100000.0);
            assert!((hcur - prev).abs() < 2e-3 * 0.01);
            prev = hcur;
        }
        assert!(CamProfile { lobes: 0, ..c }.check().unwrap_err().to_string().contains("lobes"));
        assert!(CamProfile { drop_fraction: 1.0, ..c }.check().unwrap_err().to_string().contains("drop_fraction"));
    }

    #[test]
    fn contact_force_penalty() {
        let c = CamProfile::lab_rig();
        let th = 0.5 * TAU / 4.0; // mid-ramp: h = lift·0.5/0.95
        let h = c.height(th);
        assert_abs_diff_eq!(c.contact_force(th, 0.0, h + 1e-4, 0.0, 1e6, 0.0), 0.0);
        assert_relative_eq!(c.contact_force(th, 0.0, h - 1e-4, 0.0, 1e6, 0.0), 100.0, max_relative = 1e-9);
        // Damping never pulls.
        assert!(c.contact_force(th, 0.0, h - 1e-6, 10.0, 1e6, 1e3) >= 0.0);
    }

    #[test]
    fn formation_profile_seeded() {
        let f = FormationExcitation::new(3, 1e-3, 5e-4, 16, 20.0, 7).unwrap();
        let g = FormationExcitation::new(3, 1e-3, 5e-4, 16, 20.0, 7).unwrap();
        let h = FormationExcitation::new(3, 1e-3, 5e-4, 16, 20.0, 8).unwrap();
        assert_eq!(f, g);
        assert_ne!(f, h);
        // Pure lobed term: amplitude and lobes.
        let p = FormationExcitation::new(3, 1e-3, 0.0, 0, 1.0, 0).unwrap();
        assert_relative_eq!(p.height(TAU / 12.0), 1e-3, max_relative = 1e-12);
        // RMS of the roughness over many revolutions ≈ requested.
        let r = FormationExcitation::new(0, 0.0, 5e-4, 16, 20.0, 3).unwrap();
        let n = 200000;
        let ms = (0..n).map(|i| r.height(i as f64 * 0.01).powi(2)).sum::<f64>() / n as f64;
        assert_relative_eq!(ms.sqrt(), 5e-4, max_relative = 0.1);
        let th = 1.234;
        let fd = (f.height(th + 1e-7) - f.height(th - 1e-7)) / 2e-7;
        assert_relative_eq!(f.slope(th), fd, max_relative = 1e-5);
        assert!(FormationExcitation::new(3, -1.0, 0.0, 0, 1.0, 0).unwrap_err().to_string().contains("amplitude"));
    }

    #[test]
    fn imbalance_rotates_with_spin() {
        let f = imbalance_force(0.01, 10.0, 0.0, 0.0);
        assert_relative_eq!(f[0], 1.0);
        assert_abs_diff_eq!(f[1], 0.0);
        let f = imbalance_force(0.01, -10.0, std::f64::consts::FRAC_PI_2, 0.0);
        assert_abs_diff_eq!(f[0], 0.0, epsilon = 1e-12);
        assert_relative_eq!(f[1], 1.0);
    }
}
