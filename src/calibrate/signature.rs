//! The torsional signature of a recording or a simulated run: the features `calibrate` matches.
//!
//! Only what a recording actually has is used: the surface speed always, the surface torque and
//! the bit speed when they were recorded. Every feature is phase-free (a simulated run never
//! starts in the recording's phase of the stick-slip cycle), so the twin is compared with the
//! rig by what its oscillation *is*, not by when it happened.
//!
//! The signals are first block-averaged to [`ANALYSIS_RATE_HZ`]: the torsional oscillations of
//! interest are below ~20 Hz, and the averaging beats white sensor noise down before the peak
//! and extreme values are taken (the stick-slip index of a noisy 1 kHz signal would otherwise
//! be set by its noise peaks).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::CalibrateError;

/// Rate the signals are block-averaged to before analysis (Hz).
pub const ANALYSIS_RATE_HZ: f64 = 100.0;
/// Length of the windows the stick-slip indices are taken over (s), as the label's 5 s windows.
pub const SSI_WINDOW_S: f64 = 5.0;
/// Lowest and highest oscillation frequency searched (Hz).
pub const FREQUENCY_BAND_HZ: (f64, f64) = (0.2, 20.0);
/// Smallest share of the speed's fluctuation power in the dominant peak for the recording to
/// count as oscillating: white noise over the band puts ≈ 0.3 % of its power in the peak's
/// ±[`PEAK_HALF_WIDTH_HZ`], a stick-slip limit cycle 30–90 %.
pub const MIN_OSCILLATION_STRENGTH: f64 = 0.05;
/// Half-width of the band counted as the dominant peak (Hz).
pub const PEAK_HALF_WIDTH_HZ: f64 = 0.1;
/// Bit speed below which the bit counts as stuck (rad/s), the label metrics' threshold.
pub const STICK_SPEED_RAD_S: f64 = 0.1;

/// One matched quantity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Feature {
    /// Mean surface speed (rad/s).
    MeanSpeed,
    /// Median over 5 s windows of the surface speed's (max − min) / (2 mean) (–).
    SurfaceSsi,
    /// Dominant frequency of the surface speed's fluctuation (Hz).
    OscillationFrequency,
    /// Standard deviation of the surface speed over its mean (–).
    SpeedFluctuation,
    /// Mean surface torque (N·m), taken positive (the torque features use the sign that makes the
    /// mean positive, whatever the sensor's convention).
    MeanTorque,
    /// Standard deviation of the surface torque (N·m).
    TorqueFluctuation,
    /// Phase of the torque against the speed at the dominant frequency (rad, in (−π, π]):
    /// the shape of the torque–speed hysteresis loop (its area ∝ the sine of it).
    TorqueSpeedPhase,
    /// Median over 5 s windows of the bit speed's (max − min) / (2 mean) (–).
    BitSsi,
    /// Fraction of samples with the bit stuck (|ω_bit| < 0.1 rad/s) (–).
    StickingFraction,
}

impl Feature {
    /// Every feature, in column order.
    pub const ALL: [Feature; 9] = [
        Feature::MeanSpeed,
        Feature::SurfaceSsi,
        Feature::OscillationFrequency,
        Feature::SpeedFluctuation,
        Feature::MeanTorque,
        Feature::TorqueFluctuation,
        Feature::TorqueSpeedPhase,
        Feature::BitSsi,
        Feature::StickingFraction,
    ];

    /// Name as in datasets and configuration.
    pub fn name(self) -> &'static str {
        match self {
            Feature::MeanSpeed => "mean_speed",
            Feature::SurfaceSsi => "surface_ssi",
            Feature::OscillationFrequency => "oscillation_frequency",
            Feature::SpeedFluctuation => "speed_fluctuation",
            Feature::MeanTorque => "mean_torque",
            Feature::TorqueFluctuation => "torque_fluctuation",
            Feature::TorqueSpeedPhase => "torque_speed_phase",
            Feature::BitSsi => "bit_ssi",
            Feature::StickingFraction => "sticking_fraction",
        }
    }

    /// SI unit ("1" for dimensionless).
    pub fn unit(self) -> &'static str {
        match self {
            Feature::MeanSpeed => "rad/s",
            Feature::OscillationFrequency => "Hz",
            Feature::MeanTorque | Feature::TorqueFluctuation => "N*m",
            Feature::TorqueSpeedPhase => "rad",
            _ => "1",
        }
    }

    /// The channel the feature needs besides the surface speed, if any.
    pub fn needs(self) -> Option<Channel> {
        match self {
            Feature::MeanTorque | Feature::TorqueFluctuation | Feature::TorqueSpeedPhase => {
                Some(Channel::SurfaceTorque)
            }
            Feature::BitSsi | Feature::StickingFraction => Some(Channel::BitSpeed),
            _ => None,
        }
    }

    /// Smallest tolerance, the model-error floor: the deviation a faithful twin may still show
    /// (its lumped shaft and fixed-step integration against a continuous rig, a few tenths of a
    /// percent in a torsional frequency; see docs/stages/calibrate.md), and the resolution of the
    /// estimators (the phase to about a degree, the sticking fraction to 1 %). Relative features
    /// get 1 % of the recorded value, angles and fractions an absolute floor.
    pub fn tolerance_floor(self, recorded: f64) -> f64 {
        let rel = |floor: f64| (0.01 * recorded.abs()).max(floor);
        match self {
            Feature::MeanSpeed => rel(0.01),
            Feature::SurfaceSsi | Feature::BitSsi => rel(0.002),
            Feature::OscillationFrequency => rel(0.005),
            Feature::SpeedFluctuation => rel(0.001),
            Feature::MeanTorque | Feature::TorqueFluctuation => rel(1e-3),
            Feature::TorqueSpeedPhase => 0.02,
            Feature::StickingFraction => 0.01,
        }
    }

    /// Parses a configured name.
    pub fn parse(name: &str) -> Option<Feature> {
        Feature::ALL.into_iter().find(|f| f.name() == name)
    }
}

/// A signal besides the surface speed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channel {
    /// Surface (drive output) torque, N·m.
    SurfaceTorque,
    /// Downhole (bit or lower disc) speed, rad/s.
    BitSpeed,
}

impl Channel {
    /// Name of the channel as a user knows it (the `recording_surface` column, or the bit speed).
    pub fn column(self) -> &'static str {
        match self {
            Channel::SurfaceTorque => "surface_torque_nm",
            Channel::BitSpeed => "bit_speed_rad_s",
        }
    }
}

/// The signals of one recording or run, uniformly sampled at `rate_hz`.
#[derive(Debug, Clone, Copy)]
pub struct Signals<'a> {
    /// Sample rate (Hz), > 0.
    pub rate_hz: f64,
    /// Surface rotary speed (rad/s).
    pub rotary_speed: &'a [f64],
    /// Surface torque (N·m), if recorded.
    pub surface_torque: Option<&'a [f64]>,
    /// Bit speed (rad/s), if recorded.
    pub bit_speed: Option<&'a [f64]>,
}

/// The features of one recording or run.
#[derive(Debug, Clone, PartialEq)]
pub struct Signature {
    /// (feature, value), in [`Feature::ALL`] order, the available ones only.
    pub values: Vec<(Feature, f64)>,
    /// Share of the speed's fluctuation power in its dominant peak (–): the oscillation check.
    pub oscillation_strength: f64,
}

impl Signature {
    /// The value of `feature`, if measured.
    pub fn get(&self, feature: Feature) -> Option<f64> {
        self.values.iter().find(|(f, _)| *f == feature).map(|(_, v)| *v)
    }
}

/// Block-averages `x` from `rate_hz` to about [`ANALYSIS_RATE_HZ`] (an integer factor ≥ 1).
/// Returns the averaged samples and their rate.
fn decimate(x: &[f64], rate_hz: f64) -> (Vec<f64>, f64) {
    let factor = (rate_hz / ANALYSIS_RATE_HZ).floor().max(1.0) as usize;
    let y = x.chunks_exact(factor).map(|c| c.iter().sum::<f64>() / factor as f64).collect();
    (y, rate_hz / factor as f64)
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

fn std(x: &[f64]) -> f64 {
    let m = mean(x);
    (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / x.len() as f64).sqrt()
}

/// Median over whole windows of [`SSI_WINDOW_S`] (or the whole signal, if shorter) of
/// (max − min) / (2 |mean|), the mean floored at 1e-3 rad/s.
fn ssi(x: &[f64], rate_hz: f64) -> f64 {
    let n = ((SSI_WINDOW_S * rate_hz).round() as usize).clamp(1, x.len());
    let mut v: Vec<f64> = x
        .chunks_exact(n)
        .map(|w| {
            let (lo, hi) = w.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &y| (a.min(y), b.max(y)));
            (hi - lo) / (2.0 * mean(w).abs().max(1e-3))
        })
        .collect();
    v.sort_by(f64::total_cmp);
    let k = v.len();
    if k % 2 == 1 { v[k / 2] } else { 0.5 * (v[k / 2 - 1] + v[k / 2]) }
}

/// Discrete-time Fourier transform of `x` (mean removed by the caller) at `f` Hz, Hann-windowed.
fn dtft(x: &[f64], window: &[f64], rate_hz: f64, f: f64) -> (f64, f64) {
    // Rotating phasor by recurrence: one complex multiply per sample instead of a sin and a cos.
    let w = std::f64::consts::TAU * f / rate_hz;
    let (sw, cw) = w.sin_cos();
    let (mut c, mut s) = (1.0f64, 0.0f64);
    let (mut re, mut im) = (0.0, 0.0);
    for (v, h) in x.iter().zip(window) {
        let y = v * h;
        re += y * c;
        im -= y * s;
        let c2 = c * cw - s * sw;
        s = s * cw + c * sw;
        c = c2;
    }
    (re, im)
}

/// Dominant frequency (Hz) of `x` in [`FREQUENCY_BAND_HZ`], the share of the fluctuation power
/// within ±[`PEAK_HALF_WIDTH_HZ`] of it, and the Hann window used.
///
/// A zoomed spectrum: the DTFT on a grid 4× finer than 1/T over the band (zero-padding by 4),
/// then a parabola through the log-magnitudes of the peak and its neighbours for the sub-grid
/// position (exact for a Gaussian peak, within a few percent of a grid step for the Hann
/// window's). Only the band is evaluated, which is cheaper than a padded FFT of the whole record.
fn dominant_frequency(x: &[f64], rate_hz: f64) -> (f64, f64, Vec<f64>) {
    let n = x.len();
    let window: Vec<f64> =
        (0..n).map(|i| 0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / (n.max(2) - 1) as f64).cos()).collect();
    let duration = n as f64 / rate_hz;
    let step = 1.0 / (4.0 * duration);
    let (lo, hi) = (FREQUENCY_BAND_HZ.0, FREQUENCY_BAND_HZ.1.min(0.45 * rate_hz));
    let freqs: Vec<f64> = (0..).map(|k| lo + k as f64 * step).take_while(|&f| f <= hi).collect();
    let power: Vec<f64> = freqs
        .iter()
        .map(|&f| {
            let (re, im) = dtft(x, &window, rate_hz, f);
            re * re + im * im
        })
        .collect();
    let (k, _) = power.iter().enumerate().fold((0, f64::NEG_INFINITY), |b, (i, &p)| if p > b.1 { (i, p) } else { b });
    let mut f0 = freqs.get(k).copied().unwrap_or(f64::NAN);
    if k > 0 && k + 1 < power.len() {
        let (a, b, c) = (power[k - 1].max(1e-300).ln(), power[k].max(1e-300).ln(), power[k + 1].max(1e-300).ln());
        let denom = a - 2.0 * b + c;
        if denom < 0.0 {
            f0 += step * (0.5 * (a - c) / denom).clamp(-0.5, 0.5);
        }
    }
    let total: f64 = power.iter().sum();
    let peak: f64 =
        freqs.iter().zip(&power).filter(|(f, _)| (*f - f0).abs() <= PEAK_HALF_WIDTH_HZ).map(|(_, p)| p).sum();
    let strength = if total > 0.0 { peak / total } else { 0.0 };
    (f0, strength, window)
}

/// The standard error of each feature of `signals` as estimated from the record itself: the
/// spread of the feature over consecutive [`SSI_WINDOW_S`] segments divided by √(segments).
/// A limit cycle repeats to within its sensor noise and the record's cycle-to-cycle
/// variability; this is that variability, so a tolerance built on it weights each feature by
/// how well the recording actually determines it. Needs at least two segments (checked by
/// [`signature`]); features of segments too short to resolve are skipped.
pub fn standard_errors(signals: &Signals) -> Result<Vec<(Feature, f64)>, CalibrateError> {
    let n = (SSI_WINDOW_S * signals.rate_hz).round() as usize;
    let segments = signals.rotary_speed.len() / n.max(1);
    let mut per: BTreeMap<Feature, Vec<f64>> = BTreeMap::new();
    for k in 0..segments {
        let r = k * n..(k + 1) * n;
        let seg = Signals {
            rate_hz: signals.rate_hz,
            rotary_speed: &signals.rotary_speed[r.clone()],
            surface_torque: signals.surface_torque.map(|t| &t[r.clone()]),
            bit_speed: signals.bit_speed.map(|b| &b[r.clone()]),
        };
        for (f, v) in measure(&seg)?.values {
            per.entry(f).or_default().push(v);
        }
    }
    Ok(per
        .into_iter()
        .filter(|(_, v)| v.len() >= 2)
        .map(|(f, v)| {
            let m = mean(&v);
            let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64;
            (f, (var / v.len() as f64).sqrt())
        })
        .collect())
}

/// Measures the signature of `signals`: every feature in [`Feature::ALL`] whose channel is there.
///
/// Errors: fewer than two stick-slip windows' worth of samples (the frequency and the median
/// index need them), a non-positive rate, or a non-finite sample (named by channel and index).
pub fn signature(signals: &Signals) -> Result<Signature, CalibrateError> {
    let rate = signals.rate_hz;
    if !(rate.is_finite() && rate > 0.0) {
        return Err(CalibrateError::Signal {
            channel: "rotary_speed_rad_s".into(),
            reason: format!("sample rate {rate} Hz"),
        });
    }
    let check = |name: &str, x: &[f64]| -> Result<(), CalibrateError> {
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Err(CalibrateError::Signal { channel: name.into(), reason: format!("sample {i} is {}", x[i]) });
        }
        let need = (2.0 * SSI_WINDOW_S * rate).ceil() as usize;
        if x.len() < need {
            return Err(CalibrateError::Signal {
                channel: name.into(),
                reason: format!(
                    "{} samples at {rate} Hz; at least {need} ({} s) are needed",
                    x.len(),
                    2.0 * SSI_WINDOW_S
                ),
            });
        }
        Ok(())
    };
    check("rotary_speed_rad_s", signals.rotary_speed)?;
    if let Some(t) = signals.surface_torque {
        check(Channel::SurfaceTorque.column(), t)?;
    }
    if let Some(b) = signals.bit_speed {
        check(Channel::BitSpeed.column(), b)?;
    }
    measure(signals)
}

/// [`signature`] without the checks (also used on single segments).
fn measure(signals: &Signals) -> Result<Signature, CalibrateError> {
    let rate = signals.rate_hz;
    let (speed, r) = decimate(signals.rotary_speed, rate);
    let m = mean(&speed);
    let centred: Vec<f64> = speed.iter().map(|v| v - m).collect();
    let (f0, strength, window) = dominant_frequency(&centred, r);
    let mut values = vec![
        (Feature::MeanSpeed, m),
        (Feature::SurfaceSsi, ssi(&speed, r)),
        (Feature::OscillationFrequency, f0),
        (Feature::SpeedFluctuation, std(&speed) / m.abs().max(1e-3)),
    ];
    if let Some(t) = signals.surface_torque {
        let (mut torque, _) = decimate(t, rate);
        let n = torque.len().min(speed.len());
        // Torque sensors differ in sign convention (the twin's is the internal torque below the
        // drive, negative while driving): the torque is taken with the sign that makes its mean
        // positive, so a rig's convention changes no feature.
        if mean(&torque[..n]) < 0.0 {
            torque.iter_mut().for_each(|v| *v = -*v);
        }
        let tm = mean(&torque[..n]);
        let tc: Vec<f64> = torque[..n].iter().map(|v| v - tm).collect();
        let (tr, ti) = dtft(&tc, &window[..n], r, f0);
        let (sr, si) = dtft(&centred[..n], &window[..n], r, f0);
        // Phase of T relative to Ω: arg(T · conj(Ω)).
        let phase = (ti * sr - tr * si).atan2(tr * sr + ti * si);
        values.extend([
            (Feature::MeanTorque, tm),
            (Feature::TorqueFluctuation, std(&torque[..n])),
            (Feature::TorqueSpeedPhase, phase),
        ]);
    }
    if let Some(b) = signals.bit_speed {
        let stuck = b.iter().filter(|v| v.abs() < STICK_SPEED_RAD_S).count() as f64 / b.len() as f64;
        let (bit, rb) = decimate(b, rate);
        values.extend([(Feature::BitSsi, ssi(&bit, rb)), (Feature::StickingFraction, stuck)]);
    }
    values.sort_by_key(|(f, _)| *f);
    Ok(Signature { values, oscillation_strength: strength })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::TAU;

    fn sine(rate: f64, seconds: f64, mean: f64, amp: f64, f: f64, phase: f64) -> Vec<f64> {
        (0..(rate * seconds) as usize).map(|i| mean + amp * (TAU * f * i as f64 / rate + phase).sin()).collect()
    }

    #[test]
    fn a_sine_gives_its_frequency_ssi_and_fluctuation() {
        // Analytic: SSI of m + a sin = a/m; std/mean = a/(√2 m).
        let x = sine(1000.0, 30.0, 10.0, 4.0, 2.7, 0.3);
        let s =
            signature(&Signals { rate_hz: 1000.0, rotary_speed: &x, surface_torque: None, bit_speed: None }).unwrap();
        assert!((s.get(Feature::OscillationFrequency).unwrap() - 2.7).abs() < 0.005);
        assert!((s.get(Feature::SurfaceSsi).unwrap() - 0.4).abs() < 0.004);
        assert!((s.get(Feature::SpeedFluctuation).unwrap() - 0.4 / 2f64.sqrt()).abs() < 0.002);
        assert!((s.get(Feature::MeanSpeed).unwrap() - 10.0).abs() < 1e-3);
        assert!(s.oscillation_strength > 0.5);
        assert!(s.get(Feature::MeanTorque).is_none());
    }

    #[test]
    fn the_torque_phase_is_the_lag_of_torque_behind_speed() {
        // T = T0 + b sin(ωt + φ) against Ω = m + a sin(ωt): phase φ.
        let x = sine(500.0, 20.0, 10.0, 2.0, 1.9, 0.0);
        for phi in [-1.2, 0.0, 0.7, 2.5] {
            let t = sine(500.0, 20.0, 3.0, 0.5, 1.9, phi);
            let s = signature(&Signals { rate_hz: 500.0, rotary_speed: &x, surface_torque: Some(&t), bit_speed: None })
                .unwrap();
            assert!((s.get(Feature::TorqueSpeedPhase).unwrap() - phi).abs() < 0.02, "phi {phi}");
            assert!((s.get(Feature::MeanTorque).unwrap() - 3.0).abs() < 1e-3);
            assert!((s.get(Feature::TorqueFluctuation).unwrap() - 0.5 / 2f64.sqrt()).abs() < 2e-3);
        }
    }

    #[test]
    fn the_torque_sign_convention_changes_no_feature() {
        let x = sine(500.0, 20.0, 10.0, 2.0, 1.9, 0.0);
        let t = sine(500.0, 20.0, 3.0, 0.5, 1.9, 0.4);
        let flipped: Vec<f64> = t.iter().map(|v| -v).collect();
        let of = |t: &[f64]| {
            signature(&Signals { rate_hz: 500.0, rotary_speed: &x, surface_torque: Some(t), bit_speed: None }).unwrap()
        };
        assert_eq!(of(&t), of(&flipped));
        assert!((of(&flipped).get(Feature::MeanTorque).unwrap() - 3.0).abs() < 1e-3);
    }

    #[test]
    fn white_noise_is_not_an_oscillation() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let x: Vec<f64> = (0..20_000).map(|_| 10.0 + rng.random_range(-0.5..0.5)).collect();
        let s =
            signature(&Signals { rate_hz: 1000.0, rotary_speed: &x, surface_torque: None, bit_speed: None }).unwrap();
        assert!(s.oscillation_strength < MIN_OSCILLATION_STRENGTH, "{}", s.oscillation_strength);
    }

    #[test]
    fn sticking_fraction_counts_the_stuck_samples() {
        let x = sine(1000.0, 10.0, 10.0, 1.0, 2.0, 0.0);
        // Bit: stuck (0) for the first 30 % of each 0.5 s period, 20 rad/s after.
        let b: Vec<f64> = (0..10_000).map(|i| if (i % 500) < 150 { 0.0 } else { 20.0 }).collect();
        let s = signature(&Signals { rate_hz: 1000.0, rotary_speed: &x, surface_torque: None, bit_speed: Some(&b) })
            .unwrap();
        assert!((s.get(Feature::StickingFraction).unwrap() - 0.3).abs() < 1e-9);
        // Block means of the 100 Hz analysis keep the 0/20 plateaus: SSI = 20 / (2 · 14) = 0.714.
        assert!((s.get(Feature::BitSsi).unwrap() - 20.0 / 28.0).abs() < 0.01);
    }

    #[test]
    fn a_short_or_broken_signal_is_refused_naming_the_channel() {
        let x = sine(100.0, 5.0, 10.0, 1.0, 2.0, 0.0);
        let e = signature(&Signals { rate_hz: 100.0, rotary_speed: &x, surface_torque: None, bit_speed: None })
            .unwrap_err();
        assert!(e.to_string().contains("rotary_speed_rad_s") && e.to_string().contains("10 s"), "{e}");
        let mut y = sine(100.0, 20.0, 10.0, 1.0, 2.0, 0.0);
        y[17] = f64::NAN;
        let t = y.clone();
        let e = signature(&Signals {
            rate_hz: 100.0,
            rotary_speed: &x.repeat(4),
            surface_torque: Some(&t),
            bit_speed: None,
        })
        .unwrap_err();
        assert!(e.to_string().contains("surface_torque_nm") && e.to_string().contains("sample 17"), "{e}");
    }
}
