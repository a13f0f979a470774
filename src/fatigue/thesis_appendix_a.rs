//! The thesis's Appendix A hand calculation, reproduced as written and corrected.
//!
//! Input (Appendix A, "manual calculation"): `dsp.SineWave(0.175E3, 9)` — amplitude 175 N·m,
//! 9 Hz, MATLAB's default 1 kHz sample rate, phase 0 — with `SamplesPerFrame = 9000`, times
//! 5.7353e5 Pa per unit load from the FE model. Material: S_ut = 460 MPa, f = 0.9, d = 88.9 mm,
//! ground-surface Marin constants (1.58, −0.085), k_b = 1.51·(0.37 d)^−0.157, other factors 1,
//! S_e' = S_ut/2, Gerber mean-stress correction, Basquin a = (f S_ut)²/S_e,
//! b = −⅓ log10(f S_ut/S_e).
//!
//! Differences between [`as_written`] and [`corrected`]:
//!
//! | | as written | corrected |
//! |---|---|---|
//! | k_a | 1.58·S_ut^−0.085 with S_ut in **Pa** → 0.29 | S_ut in MPa → 0.938 |
//! | S_e | 58 MPa | 188.3 MPa |
//! | rainflow mean | halved again (`mean/2`) | used as returned |
//! | cycles with mean ≤ 0 | amplitude replaced by S_e | own amplitude (no credit for compression) |
//! | S–N below S_e | Basquin extrapolated (no cut-off) | endurance cut-off (Shigley) |
//! | duration | 10 s (the script's constant) | 9 s (9000 samples at 1 kHz) |
//!
//! Both keep the script's k_b = 1.51·d_e^−0.157 at d_e = 0.37·88.9 = 32.9 mm so that the corrected
//! numbers match REFERENCE.md (S_e = 188.3 MPa). Shigley eq. 6-20 would use 1.24·d_e^−0.107 = 0.853
//! for that diameter (S_e = 184.2 MPa), and the string rotates, so d itself (k_b = 0.745) arguably
//! applies; [`crate::fatigue::SizeFactor`] implements the rule properly.

use serde::{Deserialize, Serialize};

use super::damage::{DamageModel, DamageSummary};
use super::mean_stress::{MeanStress, MeanStressMethod};
use super::rainflow::count_cycles;
use super::sn_curve::{SnCurve, SurfaceFinish, TailRule};

/// Load amplitude \[N·m\] (`dsp.SineWave` amplitude 0.175e3).
pub const LOAD_AMPLITUDE: f64 = 175.0;
/// Sine frequency \[Hz\].
pub const FREQUENCY_HZ: f64 = 9.0;
/// MATLAB `dsp.SineWave` default sample rate \[Hz\].
pub const SAMPLE_RATE_HZ: f64 = 1000.0;
/// Samples in the frame.
pub const SAMPLES: usize = 9000;
/// FE stress per unit load at the critical point \[Pa per N·m\].
pub const STRESS_PER_UNIT_LOAD: f64 = 5.7353e5;
/// Ultimate strength \[Pa\].
pub const ULTIMATE_STRENGTH: f64 = 460e6;
/// Fatigue strength fraction.
pub const F: f64 = 0.9;
/// Diameter \[mm\] as used by the script.
pub const DIAMETER_MM: f64 = 88.9;
/// Duration the script divides by \[s\].
pub const SCRIPT_DURATION_S: f64 = 10.0;

/// Stress history \[Pa\]: 5.7353e5 · 175 · sin(2π·9·k/1000), k = 0..9000.
pub fn stress_history() -> Vec<f64> {
    (0..SAMPLES)
        .map(|k| {
            STRESS_PER_UNIT_LOAD
                * LOAD_AMPLITUDE
                * (2.0 * std::f64::consts::PI * FREQUENCY_HZ * k as f64 / SAMPLE_RATE_HZ).sin()
        })
        .collect()
}

/// Outcome of one variant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AppendixAResult {
    /// Surface factor k_a.
    pub k_a: f64,
    /// Size factor k_b.
    pub k_b: f64,
    /// Endurance limit S_e \[Pa\].
    pub endurance_limit: f64,
    /// Basquin a \[Pa\].
    pub a: f64,
    /// Basquin b.
    pub b: f64,
    /// Σ rainflow counts.
    pub cycles: f64,
    /// Largest counted amplitude \[Pa\].
    pub max_amplitude: f64,
    /// Miner damage of the history (rainflow route).
    pub damage: f64,
    /// Damage rate and life \[h\] (`f64::INFINITY` when the damage is zero).
    pub summary: DamageSummary,
    /// The script's "manual" route: peaks counted with `findpeaks`, amplitude (max − min)/2, mean 0.
    pub manual_damage: f64,
    /// Life \[h\] of the manual route.
    pub manual_life_hours: f64,
}

fn peaks(x: &[f64]) -> usize {
    x.windows(3).filter(|w| w[1] > w[0] && w[1] > w[2]).count()
}

fn size_factor() -> f64 {
    1.51 * (0.37 * DIAMETER_MM).powf(-0.157)
}

/// The script as written (unit and logic bugs kept, see the module table).
pub fn as_written() -> AppendixAResult {
    let (a1, b1) = SurfaceFinish::Ground.constants();
    let k_a = a1 * ULTIMATE_STRENGTH.powf(b1); // S_ut in Pa: the bug
    let k_b = size_factor();
    let se = k_a * k_b * ULTIMATE_STRENGTH / 2.0;
    let fs = F * ULTIMATE_STRENGTH;
    let a = fs * fs / se;
    let b = -(fs / se).log10() / 3.0;
    let life = |s: f64| (s / a).powf(1.0 / b);

    let h = stress_history();
    let cycles = count_cycles(&h).unwrap_or_default();
    let mut damage = 0.0;
    let mut total = 0.0;
    let mut max_amp = 0.0f64;
    for c in &cycles {
        let sa = 0.5 * c.range;
        let sm = 0.5 * c.mean; // halved a second time
        let sf = if sm > 0.0 { sa / (1.0 - (sm / ULTIMATE_STRENGTH).powi(2)) } else { se };
        damage += c.count / life(sf);
        total += c.count;
        max_amp = max_amp.max(sa);
    }
    let (lo, hi) = h.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, u), x| (l.min(*x), u.max(*x)));
    let n_manual = life(0.5 * (hi - lo));
    let n = peaks(&h) as f64;
    AppendixAResult {
        k_a,
        k_b,
        endurance_limit: se,
        a,
        b,
        cycles: total,
        max_amplitude: max_amp,
        damage,
        summary: summary(damage, SCRIPT_DURATION_S),
        manual_damage: n / n_manual,
        manual_life_hours: n_manual / n * SCRIPT_DURATION_S / 3600.0,
    }
}

fn summary(damage: f64, duration: f64) -> DamageSummary {
    DamageSummary::new(damage, duration).unwrap_or(DamageSummary {
        damage,
        duration_s: duration,
        damage_per_hour: f64::NAN,
        life_hours: f64::NAN,
    })
}

/// The corrected calculation with Shigley's endurance cut-off (the stress amplitude, ≈ 100 MPa, is
/// below S_e = 188.3 MPa, so the damage is 0 and the life infinite).
pub fn corrected() -> AppendixAResult {
    corrected_with_tail(TailRule::Cutoff)
}

/// The corrected calculation with a chosen rule below S_e (e.g. [`TailRule::Extrapolate`] to see
/// the finite number the Basquin line alone would give).
pub fn corrected_with_tail(tail: TailRule) -> AppendixAResult {
    let k_a = SurfaceFinish::Ground.factor(ULTIMATE_STRENGTH);
    let k_b = size_factor();
    let se = k_a * k_b * ULTIMATE_STRENGTH / 2.0;
    let fs = F * ULTIMATE_STRENGTH;
    let a = fs * fs / se;
    let b = -(fs / se).log10() / 3.0;
    let curve = SnCurve::shigley(ULTIMATE_STRENGTH, se, F).map(|c| c.with_tail(tail));
    let model = curve.and_then(|c| {
        DamageModel::new(c, MeanStress::new(MeanStressMethod::Gerber { ultimate_strength: ULTIMATE_STRENGTH }))
    });
    let h = stress_history();
    let cycles = count_cycles(&h).unwrap_or_default();
    let (damage, manual_n) = match &model {
        Ok(m) => {
            let (lo, hi) = h.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, u), x| (l.min(*x), u.max(*x)));
            (m.damage(&cycles).unwrap_or(f64::NAN), m.curve.cycles_to_failure(0.5 * (hi - lo)))
        }
        Err(_) => (f64::NAN, f64::NAN),
    };
    let duration = SAMPLES as f64 / SAMPLE_RATE_HZ;
    let n = peaks(&h) as f64;
    AppendixAResult {
        k_a,
        k_b,
        endurance_limit: se,
        a,
        b,
        cycles: cycles.iter().map(|c| c.count).sum(),
        max_amplitude: cycles.iter().map(|c| 0.5 * c.range).fold(0.0, f64::max),
        damage,
        summary: summary(damage, duration),
        manual_damage: n / manual_n,
        manual_life_hours: if n == 0.0 { f64::INFINITY } else { manual_n / n * duration / 3600.0 },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn as_written_reproduces_the_unit_bug() {
        let r = as_written();
        assert_relative_eq!(r.k_a, 0.29, epsilon = 0.005);
        assert_relative_eq!(r.endurance_limit / 1e6, 58.0, epsilon = 0.5);
        assert!(r.damage > 0.0 && r.summary.life_hours.is_finite());
        // 81 periods of 9 Hz in 9 s.
        assert_relative_eq!(r.cycles, 81.0, epsilon = 0.51);
    }

    #[test]
    fn corrected_matches_reference_numbers() {
        let r = corrected();
        assert_relative_eq!(r.k_a, 0.938, epsilon = 0.001);
        assert_relative_eq!(r.endurance_limit / 1e6, 188.3, epsilon = 0.05);
        assert_relative_eq!(r.a / 1e6, 910.2, epsilon = 0.05);
        assert_relative_eq!(r.b, -0.1141, epsilon = 5e-5);
        let curve = SnCurve::shigley(ULTIMATE_STRENGTH, r.endurance_limit, F).unwrap();
        assert_relative_eq!(curve.cycles_to_failure(200e6), 5.89e5, max_relative = 2e-3);
        // ≈ 100.4 MPa amplitude < S_e: no damage, infinite life.
        assert_relative_eq!(r.max_amplitude / 1e6, 100.37, epsilon = 0.05);
        assert_eq!(r.damage, 0.0);
        assert_eq!(r.summary.life_hours, f64::INFINITY);
        let e = corrected_with_tail(TailRule::Extrapolate);
        assert!(e.damage > 0.0 && e.summary.life_hours.is_finite());
        assert!(e.summary.life_hours > as_written().summary.life_hours);
    }
}
