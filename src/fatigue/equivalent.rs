//! Equivalent stresses for combined loading: signed von Mises history, Shigley's combined-loading
//! equations on amplitudes and means (thesis eq. 4.1–4.2), and Findley's critical-plane parameter.
//!
//! Which to use: signed von Mises is only honest for proportional loading. With rotating bending
//! plus steady torque (a drill string) it flips sign whenever σ crosses zero and so invents a
//! 2·√3·τ jump: 100 MPa rotating bending + 100 MPa steady torsion gives 400 MPa-range cycles,
//! while Shigley's equations give σ'_a = 100 MPa, σ'_m = 173.2 MPa. Findley's critical plane
//! handles non-proportional histories.

use serde::{Deserialize, Serialize};

use super::damage::DamageModel;
use super::error::{FatigueError, Result, check_finite};
use super::mean_stress::MeanStress;
use super::rainflow::{RainflowParams, count_with};
use super::sn_curve::SnCurve;
use super::stress::StressConcentration;

fn check_pair(sigma: &[f64], tau: &[f64]) -> Result<()> {
    if sigma.len() != tau.len() {
        return Err(FatigueError::LengthMismatch { what: "tau vs sigma", expected: sigma.len(), found: tau.len() });
    }
    check_finite("sigma", sigma)?;
    check_finite("tau", tau)
}

/// Signed von Mises history √(σ² + 3τ²)·sign(σ) \[Pa\] for a surface plane-stress state.
///
/// The sign is that of the principal stress of largest magnitude, which for (σ, τ) plane stress is
/// the sign of σ (taken positive when σ = 0).
pub fn signed_von_mises(sigma: &[f64], tau: &[f64]) -> Result<Vec<f64>> {
    check_pair(sigma, tau)?;
    Ok(sigma
        .iter()
        .zip(tau)
        .map(|(s, t)| {
            let vm = (s * s + 3.0 * t * t).sqrt();
            if *s < 0.0 { -vm } else { vm }
        })
        .collect())
}

/// Principal stresses of a symmetric tensor (σxx, σyy, σzz, τxy, τyz, τzx), descending.
fn principal_stresses(t: [f64; 6]) -> [f64; 3] {
    let [sxx, syy, szz, txy, tyz, tzx] = t;
    let p1 = txy * txy + tyz * tyz + tzx * tzx;
    let q = (sxx + syy + szz) / 3.0;
    let p2 = (sxx - q).powi(2) + (syy - q).powi(2) + (szz - q).powi(2) + 2.0 * p1;
    if p2 <= f64::MIN_POSITIVE {
        return [q, q, q];
    }
    let p = (p2 / 6.0).sqrt();
    // det((A − qI)/p)/2, clamped for round-off, gives the angle of the trigonometric solution.
    let (a, b, c) = ((sxx - q) / p, (syy - q) / p, (szz - q) / p);
    let (d, e, f) = (txy / p, tyz / p, tzx / p);
    let r = (0.5 * (a * (b * c - e * e) - d * (d * c - e * f) + f * (d * e - b * f))).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    let s1 = q + 2.0 * p * phi.cos();
    let s3 = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
    [s1, 3.0 * q - s1 - s3, s3]
}

/// Signed von Mises history \[Pa\] for a full stress tensor, e.g. the six components of an
/// [`crate::fatigue::InfluenceMatrix`] in the order σxx, σyy, σzz, τxy, τyz, τzx. The sign is that
/// of the principal stress of largest magnitude (positive on a tie).
pub fn signed_von_mises_tensor(components: [&[f64]; 6]) -> Result<Vec<f64>> {
    const NAMES: [&str; 6] = ["sigma_xx", "sigma_yy", "sigma_zz", "tau_xy", "tau_yz", "tau_zx"];
    let n = components[0].len();
    for (name, c) in NAMES.iter().zip(components) {
        if c.len() != n {
            return Err(FatigueError::LengthMismatch { what: name, expected: n, found: c.len() });
        }
        check_finite(name, c)?;
    }
    Ok((0..n)
        .map(|k| {
            let t = components.map(|c| c[k]);
            let [sxx, syy, szz, txy, tyz, tzx] = t;
            let vm = (0.5 * ((sxx - syy).powi(2) + (syy - szz).powi(2) + (szz - sxx).powi(2))
                + 3.0 * (txy * txy + tyz * tyz + tzx * tzx))
                .sqrt();
            let [s1, _, s3] = principal_stresses(t);
            if s3.abs() > s1.abs() { -vm } else { vm }
        })
        .collect())
}

/// Nominal amplitudes and means \[Pa\] of the three load types, with notch factors.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShigleyLoads {
    /// Bending stress amplitude σ_a,B \[Pa\].
    pub bending_amplitude: f64,
    /// Bending mean σ_m,B \[Pa\].
    pub bending_mean: f64,
    /// Axial stress amplitude σ_a,A \[Pa\].
    pub axial_amplitude: f64,
    /// Axial mean σ_m,A \[Pa\].
    pub axial_mean: f64,
    /// Torsional shear amplitude τ_a,T \[Pa\].
    pub torsion_amplitude: f64,
    /// Torsional shear mean τ_m,T \[Pa\].
    pub torsion_mean: f64,
    /// Notch factors K_f,B, K_f,A, K_fs,T.
    #[serde(default)]
    pub kf: StressConcentration,
}

impl ShigleyLoads {
    /// Amplitude and mean of each component as (max − min)/2 and (max + min)/2 of its history:
    /// the block-loading reading of eq. 4.1–4.2. Histories are nominal stresses \[Pa\].
    pub fn from_histories(bending: &[f64], axial: &[f64], torsion: &[f64], kf: StressConcentration) -> Result<Self> {
        let am = |name: &'static str, h: &[f64]| -> Result<(f64, f64)> {
            check_finite(name, h)?;
            if h.is_empty() {
                return Ok((0.0, 0.0));
            }
            let (lo, hi) = h.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, u), x| (l.min(*x), u.max(*x)));
            Ok((0.5 * (hi - lo), 0.5 * (hi + lo)))
        };
        let (ba, bm) = am("bending", bending)?;
        let (aa, amn) = am("axial", axial)?;
        let (ta, tm) = am("torsion", torsion)?;
        Ok(ShigleyLoads {
            bending_amplitude: ba,
            bending_mean: bm,
            axial_amplitude: aa,
            axial_mean: amn,
            torsion_amplitude: ta,
            torsion_mean: tm,
            kf,
        })
    }
}

/// Von Mises equivalent amplitude and mean \[Pa\].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ShigleyCombined {
    /// σ'_a \[Pa\] (eq. 4.2).
    pub amplitude: f64,
    /// σ'_m \[Pa\] (eq. 4.1).
    pub mean: f64,
}

/// Shigley's combined-loading equivalents (thesis eq. 4.1–4.2; Shigley §6-14, combinations of loading modes):
/// σ'_a = √[(K_f,B σ_a,B + K_f,A σ_a,A / 0.85)² + 3 (K_fs τ_a,T)²],
/// σ'_m = √[(K_f,B σ_m,B + K_f,A σ_m,A)² + 3 (K_fs τ_m,T)²].
/// The 0.85 is the axial load factor k_c folded into the amplitude (use a bending S–N curve).
pub fn shigley_combined(l: &ShigleyLoads) -> ShigleyCombined {
    let k = l.kf;
    let na = k.bending * l.bending_amplitude + k.axial * l.axial_amplitude / 0.85;
    let ta = k.torsion * l.torsion_amplitude;
    let nm = k.bending * l.bending_mean + k.axial * l.axial_mean;
    let tm = k.torsion * l.torsion_mean;
    ShigleyCombined { amplitude: (na * na + 3.0 * ta * ta).sqrt(), mean: (nm * nm + 3.0 * tm * tm).sqrt() }
}

/// How the shear amplitude on a candidate plane is obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlaneShearAmplitude {
    /// (max τ − min τ)/2 over the history: one cycle per block.
    #[default]
    MaxMinHalf,
    /// Rainflow of the plane shear history (ASTM): every cycle is scored separately.
    Rainflow,
}

/// Findley critical-plane parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FindleyParams {
    /// Normal-stress sensitivity k (typically 0.2–0.3 for steels). Default 0.3.
    pub k: f64,
    /// Plane scan step \[deg\]; planes θ ∈ [0°, 180°). Default 1°.
    pub step_deg: f64,
    /// Shear-amplitude rule. Default [`PlaneShearAmplitude::MaxMinHalf`].
    pub shear_amplitude: PlaneShearAmplitude,
}

impl Default for FindleyParams {
    fn default() -> Self {
        FindleyParams { k: 0.3, step_deg: 1.0, shear_amplitude: PlaneShearAmplitude::MaxMinHalf }
    }
}

impl FindleyParams {
    /// Checks k ≥ 0 and 0.001° ≤ step ≤ 90° (at most 180 000 planes).
    pub fn check(&self) -> Result<()> {
        if !(self.k.is_finite() && self.k >= 0.0) {
            return Err(FatigueError::InvalidParameter {
                name: "k",
                value: self.k,
                hint: "Findley k is finite and ≥ 0 (0.2–0.3 for steel)",
            });
        }
        if !(self.step_deg.is_finite() && self.step_deg >= 1e-3 && self.step_deg <= 90.0) {
            return Err(FatigueError::InvalidParameter {
                name: "step_deg",
                value: self.step_deg,
                hint: "scan step in degrees, 0.001 ≤ step ≤ 90",
            });
        }
        Ok(())
    }
}

/// The critical plane found by [`findley`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FindleyResult {
    /// Plane normal angle from the pipe axis \[rad\], in [0, π).
    pub theta: f64,
    /// Largest Findley parameter τ_a + k·σ_n,max on that plane \[Pa\].
    pub parameter: f64,
    /// Shear amplitude of the largest cycle on that plane \[Pa\].
    pub shear_amplitude: f64,
    /// Largest normal stress on that plane over the history \[Pa\].
    pub max_normal: f64,
    /// Miner damage on that plane (0 when no S–N curve was given).
    pub damage: f64,
}

/// Findley critical-plane scan for a surface plane-stress history σ_x(t), τ_xy(t) \[Pa\].
///
/// For each plane with normal at θ from the axis: σ_n = σ_x cos²θ + τ sin 2θ and
/// τ_n = −½σ_x sin 2θ + τ cos 2θ. Each shear cycle on the plane scores
/// f = τ_a + k·σ_n,max, with σ_n,max the largest normal stress on the plane over the whole history
/// (conservative: it does not look for the normal stress during that cycle).
/// With `curve` (an S–N curve of the Findley parameter, e.g. a torsion curve), the critical plane
/// maximises Miner damage Σ count/N(f); without it, it maximises f.
pub fn findley(sigma: &[f64], tau: &[f64], params: &FindleyParams, curve: Option<&SnCurve>) -> Result<FindleyResult> {
    check_pair(sigma, tau)?;
    params.check()?;
    let model = curve.map(|c| DamageModel { curve: c.clone(), mean_stress: MeanStress::default() });
    let steps = (180.0 / params.step_deg).ceil() as usize;
    let mut best: Option<FindleyResult> = None;
    let mut shear = vec![0.0; sigma.len()];
    for s in 0..steps {
        let theta = (s as f64 * params.step_deg).to_radians();
        if theta >= std::f64::consts::PI {
            break;
        }
        let (s2, c2) = (2.0 * theta).sin_cos();
        let cs = theta.cos().powi(2);
        let mut max_n = f64::NEG_INFINITY;
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (k, (sx, t)) in sigma.iter().zip(tau).enumerate() {
            let n = sx * cs + t * s2;
            let sh = -0.5 * sx * s2 + t * c2;
            max_n = max_n.max(n);
            lo = lo.min(sh);
            hi = hi.max(sh);
            shear[k] = sh;
        }
        if sigma.is_empty() {
            max_n = 0.0;
            lo = 0.0;
            hi = 0.0;
        }
        let kn = params.k * max_n;
        let (tau_a, parameter, damage) = match params.shear_amplitude {
            PlaneShearAmplitude::MaxMinHalf => {
                let ta = 0.5 * (hi - lo);
                let f = ta + kn;
                let d = match &model {
                    Some(m) => m.damage_of(1.0, f.max(0.0), 0.0)?,
                    None => 0.0,
                };
                (ta, f, d)
            }
            PlaneShearAmplitude::Rainflow => {
                let mut ta_max = 0.0f64;
                let mut d = 0.0;
                let mut err = None;
                count_with(&shear, RainflowParams::default(), &mut |c: super::rainflow::Cycle| {
                    ta_max = ta_max.max(0.5 * c.range);
                    if let Some(m) = &model {
                        match m.damage_of(c.count, (0.5 * c.range + kn).max(0.0), 0.0) {
                            Ok(x) => d += x,
                            Err(e) => err = Some(e),
                        }
                    }
                })?;
                if let Some(e) = err {
                    return Err(e);
                }
                (ta_max, ta_max + kn, d)
            }
        };
        let cand = FindleyResult { theta, parameter, shear_amplitude: tau_a, max_normal: max_n, damage };
        let better = match &best {
            None => true,
            Some(b) if model.is_some() => {
                cand.damage > b.damage || (cand.damage == b.damage && cand.parameter > b.parameter)
            }
            Some(b) => cand.parameter > b.parameter,
        };
        if better {
            best = Some(cand);
        }
    }
    best.ok_or(FatigueError::InvalidParameter {
        name: "step_deg",
        value: params.step_deg,
        hint: "scan step in degrees, 0.001 ≤ step ≤ 90",
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fatigue::rainflow::count_cycles;
    use crate::fatigue::sn_curve::StressMeasure;
    use approx::assert_relative_eq;

    fn rotating_bending_steady_torsion(n: usize) -> (Vec<f64>, Vec<f64>) {
        let sigma = (0..n).map(|k| 100e6 * (2.0 * std::f64::consts::PI * k as f64 / 360.0).sin()).collect();
        (sigma, vec![100e6; n])
    }

    #[test]
    fn reference_oracle_signed_von_mises_gives_400_mpa_ranges() {
        let (s, t) = rotating_bending_steady_torsion(3601);
        let vm = signed_von_mises(&s, &t).unwrap();
        let cycles = count_cycles(&vm).unwrap();
        let maxr = cycles.iter().map(|c| c.range).fold(0.0, f64::max);
        assert_relative_eq!(maxr, 400e6, max_relative = 1e-6);
        let full: f64 = cycles.iter().filter(|c| (c.range - 400e6).abs() < 1e3).map(|c| c.count).sum();
        assert!(full >= 9.0, "one 400 MPa cycle per revolution, got {full}");
    }

    #[test]
    fn reference_oracle_shigley_combined() {
        let (s, t) = rotating_bending_steady_torsion(3601);
        let loads = ShigleyLoads::from_histories(&s, &[], &t, StressConcentration::default()).unwrap();
        let eq = shigley_combined(&loads);
        assert_relative_eq!(eq.amplitude / 1e6, 100.0, max_relative = 1e-9);
        assert_relative_eq!(eq.mean / 1e6, 173.2, max_relative = 1e-4);
    }

    #[test]
    fn tensor_signed_von_mises_matches_plane_stress_and_principals() {
        let s = [120e6, -80e6, 0.0, 30e6, -200e6];
        let t = [40e6, 60e6, 70e6, -10e6, 5e6];
        let z = [0.0; 5];
        let plane = signed_von_mises(&s, &t).unwrap();
        let full = signed_von_mises_tensor([&s, &z, &z, &t, &z, &z]).unwrap();
        for (a, b) in plane.iter().zip(&full) {
            assert_relative_eq!(a, b, max_relative = 1e-12);
        }
        // Hydrostatic compression plus a little shear: negative, magnitude from the deviator.
        let p = principal_stresses([-100e6, -100e6, -100e6, 0.0, 0.0, 0.0]);
        assert_eq!(p, [-100e6; 3]);
        let p = principal_stresses([50e6, -20e6, 10e6, 15e6, 5e6, -8e6]);
        assert_relative_eq!(p.iter().sum::<f64>(), 40e6, max_relative = 1e-12);
        assert!(p[0] >= p[1] && p[1] >= p[2]);
        let (sn, cs) = 30f64.to_radians().sin_cos();
        let rot =
            [300e6 * cs * cs + 100e6 * sn * sn, 300e6 * sn * sn + 100e6 * cs * cs, -50e6, 200e6 * sn * cs, 0.0, 0.0];
        let p = principal_stresses(rot);
        for (got, want) in p.iter().zip([300e6, 100e6, -50e6]) {
            assert_relative_eq!(*got, want, max_relative = 1e-9);
        }
        let uni = signed_von_mises_tensor([&[-300e6], &[0.0], &[0.0], &[0.0], &[0.0], &[0.0]]).unwrap();
        assert_relative_eq!(uni[0], -300e6, max_relative = 1e-12);
        assert!(signed_von_mises_tensor([&[0.0], &[0.0], &[], &[0.0], &[0.0], &[0.0]]).is_err());
    }

    #[test]
    fn shigley_axial_factor_and_kf() {
        let l = ShigleyLoads {
            axial_amplitude: 85e6,
            axial_mean: 10e6,
            kf: StressConcentration { bending: 1.0, axial: 2.0, torsion: 1.0 },
            ..Default::default()
        };
        let e = shigley_combined(&l);
        assert_relative_eq!(e.amplitude, 200e6, max_relative = 1e-12);
        assert_relative_eq!(e.mean, 20e6, max_relative = 1e-12);
    }

    #[test]
    fn findley_pure_reversed_torsion_matches_closed_form() {
        let n = 721;
        let tau: Vec<f64> = (0..n).map(|k| 100e6 * (2.0 * std::f64::consts::PI * k as f64 / 360.0).sin()).collect();
        let sigma = vec![0.0; n];
        let p = FindleyParams { k: 0.3, step_deg: 0.25, shear_amplitude: PlaneShearAmplitude::MaxMinHalf };
        let r = findley(&sigma, &tau, &p, None).unwrap();
        // max_θ τ0|cos 2θ| + k τ0 |sin 2θ| = τ0 √(1 + k²).
        assert_relative_eq!(r.parameter, 100e6 * (1.0f64 + 0.09).sqrt(), max_relative = 1e-4);
        let rr = findley(&sigma, &tau, &FindleyParams { shear_amplitude: PlaneShearAmplitude::Rainflow, ..p }, None)
            .unwrap();
        assert_relative_eq!(rr.parameter, r.parameter, max_relative = 1e-6);
    }

    #[test]
    fn findley_uniaxial_matches_dense_scan() {
        let n = 361;
        let s0 = 200e6;
        let sigma: Vec<f64> = (0..n).map(|k| s0 * (2.0 * std::f64::consts::PI * k as f64 / 360.0).sin()).collect();
        let tau = vec![0.0; n];
        let k = 0.25;
        let r = findley(&sigma, &tau, &FindleyParams { k, step_deg: 0.1, ..Default::default() }, None).unwrap();
        let f = |th: f64| 0.5 * s0 * (2.0 * th).sin().abs() + k * s0 * th.cos().powi(2);
        let best = (0..180_000).map(|i| f((i as f64 * 0.001).to_radians())).fold(0.0, f64::max);
        assert_relative_eq!(r.parameter, best, max_relative = 1e-5);
    }

    #[test]
    fn findley_with_curve_picks_damage_plane_and_zero_for_zero_history() {
        let curve = SnCurve::basquin(600e6, -0.1, StressMeasure::Amplitude).unwrap();
        let (s, t) = rotating_bending_steady_torsion(721);
        let r = findley(&s, &t, &FindleyParams::default(), Some(&curve)).unwrap();
        assert!(r.damage > 0.0 && r.damage.is_finite());
        let z = vec![0.0; 10];
        let r0 = findley(&z, &z, &FindleyParams::default(), Some(&curve)).unwrap();
        assert_eq!(r0.damage, 0.0);
        assert!(findley(&z, &z, &FindleyParams { step_deg: 0.0, ..Default::default() }, None).is_err());
        assert!(findley(&z, &z[..3], &FindleyParams::default(), None).is_err());
    }
}
