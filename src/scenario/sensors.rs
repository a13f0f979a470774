//! Virtual surface sensors: turn dense model trajectories into the rig-floor channels at a chosen
//! sample rate, with optional anti-alias filtering, encoder quantisation, saturation and seeded noise.
//!
//! Channels (DESIGN.md `surface` dataset): motor current (A), rig-floor axial acceleration (m/s²),
//! surface rotary speed (rad/s), hook load (N), surface torque (N·m). The lab rig measured the first
//! three (§6.4.2: platform accelerometer, optical encoder, series resistor for the current).

use std::f64::consts::{PI, TAU};

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use super::error::{Result, ScenarioError, require_finite_slice, require_len, require_positive, require_same_len};

/// Check that `t` is strictly increasing.
fn require_increasing(name: &str, t: &[f64]) -> Result<()> {
    match t.windows(2).position(|w| w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater)) {
        Some(i) => Err(ScenarioError::NotIncreasing { name: name.to_string(), index: i + 1 }),
        None => Ok(()),
    }
}

/// Sample times t_start, t_start + 1/f, … ≤ t_end (s) for sample rate `rate_hz` (Hz).
pub fn sample_times(t_start: f64, t_end: f64, rate_hz: f64) -> Result<Vec<f64>> {
    require_positive("rate_hz", rate_hz)?;
    if !(t_start.is_finite() && t_end.is_finite() && t_end >= t_start) {
        return Err(ScenarioError::InvalidParameter {
            name: "t_end".into(),
            value: t_end,
            reason: format!("must be finite and >= t_start = {t_start}"),
        });
    }
    // Small tolerance so that t_end itself is included when it falls on the grid.
    let n = ((t_end - t_start) * rate_hz + 1e-9).floor() as usize + 1;
    Ok((0..n).map(|i| t_start + i as f64 / rate_hz).collect())
}

/// Linear interpolation of (`t`, `y`) onto `t_out` (all s). `t` strictly increasing; points of `t_out`
/// outside [t₀, t_end] hold the end values (no extrapolation).
pub fn resample_linear(t: &[f64], y: &[f64], t_out: &[f64]) -> Result<Vec<f64>> {
    require_same_len("t", t.len(), "y", y.len())?;
    require_len("t", t.len(), 1)?;
    require_finite_slice("t", t)?;
    require_finite_slice("y", y)?;
    require_increasing("t", t)?;
    let mut out = Vec::with_capacity(t_out.len());
    let mut j = 0usize;
    for &to in t_out {
        if to <= t[0] {
            out.push(y[0]);
            continue;
        }
        if to >= t[t.len() - 1] {
            out.push(y[y.len() - 1]);
            continue;
        }
        // t_out is usually increasing: walk forward, restart if it is not.
        if t[j] > to {
            j = 0;
        }
        while t[j + 1] < to {
            j += 1;
        }
        let a = (to - t[j]) / (t[j + 1] - t[j]);
        out.push(y[j] + a * (y[j + 1] - y[j]));
    }
    Ok(out)
}

/// Zero-phase low-pass: a 2nd-order Butterworth biquad (bilinear transform with pre-warping) run
/// forward then backward, on uniformly sampled `y` with interval `dt` (s) and cutoff `cutoff_hz` (Hz,
/// < Nyquist). The ends are padded by odd reflection and the filter state is primed with the first
/// sample's steady state, so there is no start-up transient. Forward–backward squares the magnitude: −6 dB at the cutoff, 4th-order roll-off.
pub fn low_pass(y: &[f64], dt: f64, cutoff_hz: f64) -> Result<Vec<f64>> {
    require_positive("dt", dt)?;
    require_positive("cutoff_hz", cutoff_hz)?;
    require_finite_slice("y", y)?;
    let nyq = 0.5 / dt;
    if cutoff_hz >= nyq {
        return Err(ScenarioError::InvalidParameter {
            name: "cutoff_hz".into(),
            value: cutoff_hz,
            reason: format!("must be below the dense-signal Nyquist frequency {nyq} Hz"),
        });
    }
    if y.is_empty() {
        return Ok(vec![]);
    }
    let k = (PI * cutoff_hz * dt).tan();
    let q = std::f64::consts::FRAC_1_SQRT_2;
    let norm = 1.0 / (1.0 + k / q + k * k);
    let b0 = k * k * norm;
    let b1 = 2.0 * b0;
    let b2 = b0;
    let a1 = 2.0 * (k * k - 1.0) * norm;
    let a2 = (1.0 - k / q + k * k) * norm;
    let pass = |x: &mut Vec<f64>| {
        // Transposed direct form II, primed with the steady state of x[0] (DC gain 1).
        let x0 = x[0];
        let mut z1 = x0 * (1.0 - b0);
        let mut z2 = x0 * (b2 - a2);
        for v in x.iter_mut() {
            let inp = *v;
            let out = b0 * inp + z1;
            z1 = b1 * inp - a1 * out + z2;
            z2 = b2 * inp - a2 * out;
            *v = out;
        }
    };
    // Odd reflection padding of ~3 time constants at each end (as scipy's filtfilt) so the edges carry
    // no transient from the unknown signal outside the window.
    let n = y.len();
    let pad = ((3.0 / (cutoff_hz * dt)).ceil() as usize).min(n - 1);
    let mut x = Vec::with_capacity(n + 2 * pad);
    x.extend((1..=pad).rev().map(|i| 2.0 * y[0] - y[i]));
    x.extend_from_slice(y);
    x.extend((1..=pad).map(|i| 2.0 * y[n - 1] - y[n - 1 - i]));
    pass(&mut x);
    x.reverse();
    pass(&mut x);
    x.reverse();
    Ok(x[pad..pad + n].to_vec())
}

/// Central-difference derivative of `y` over strictly increasing `t` (one-sided at the ends), e.g.
/// axial acceleration (m/s²) from the top element's axial velocity (m/s).
pub fn differentiate(t: &[f64], y: &[f64]) -> Result<Vec<f64>> {
    require_same_len("t", t.len(), "y", y.len())?;
    require_len("t", t.len(), 2)?;
    require_increasing("t", t)?;
    let n = t.len();
    Ok((0..n)
        .map(|i| {
            let (a, b) = if i == 0 {
                (0, 1)
            } else if i == n - 1 {
                (n - 2, n - 1)
            } else {
                (i - 1, i + 1)
            };
            (y[b] - y[a]) / (t[b] - t[a])
        })
        .collect())
}

/// Angle (rad) quantised to an optical encoder with `counts_per_rev` counts: floor(θ/Δ)·Δ, Δ = 2π/N.
pub fn quantise_angle(angle: f64, counts_per_rev: u32) -> f64 {
    let step = TAU / counts_per_rev as f64;
    (angle / step).floor() * step
}

/// Rotary speed (rad/s) as an encoder-based tachometer reports it: the quantised angle's difference
/// over each sample interval of the uniform grid `dt` (s). The first sample repeats the second.
pub fn encoder_speed(angle: &[f64], dt: f64, counts_per_rev: u32) -> Result<Vec<f64>> {
    require_len("angle", angle.len(), 2)?;
    require_positive("dt", dt)?;
    if counts_per_rev == 0 {
        return Err(ScenarioError::InvalidParameter {
            name: "encoder_counts_per_rev".into(),
            value: 0.0,
            reason: "must be >= 1".into(),
        });
    }
    let q: Vec<f64> = angle.iter().map(|&a| quantise_angle(a, counts_per_rev)).collect();
    let mut w: Vec<f64> = std::iter::once(0.0).chain(q.windows(2).map(|p| (p[1] - p[0]) / dt)).collect();
    w[0] = w[1];
    Ok(w)
}

/// Additive sensor noise model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum NoiseModel {
    /// Noise-free.
    #[default]
    None,
    /// Zero-mean Gaussian with standard deviation `std` (channel units).
    Gaussian {
        /// Standard deviation (channel units).
        std: f64,
    },
    /// Zero-mean uniform in ±`half_width` (channel units).
    Uniform {
        /// Half width (channel units).
        half_width: f64,
    },
    /// The thesis's §6.8.2 injection: U[0, `fraction`·|mean of the channel|) added to every sample
    /// (MATLAB `rand` semantics, so it also biases the mean by fraction/2; 0.1 in the thesis).
    ThesisUniform {
        /// Maximum amplitude as a fraction of the channel mean (–).
        fraction: f64,
    },
}

impl NoiseModel {
    fn check(&self, name: &str) -> Result<()> {
        let (v, what) = match *self {
            NoiseModel::None => return Ok(()),
            NoiseModel::Gaussian { std } => (std, "std"),
            NoiseModel::Uniform { half_width } => (half_width, "half_width"),
            NoiseModel::ThesisUniform { fraction } => (fraction, "fraction"),
        };
        super::error::require_non_negative(&format!("{name}.{what}"), v)
    }

    /// Add noise to `y` in place, drawing from `rng`.
    fn apply(&self, y: &mut [f64], rng: &mut ChaCha8Rng) {
        match *self {
            NoiseModel::None => {}
            NoiseModel::Gaussian { std } => {
                for v in y.iter_mut() {
                    let z: f64 = rng.sample(StandardNormal);
                    *v += std * z;
                }
            }
            NoiseModel::Uniform { half_width } => {
                if half_width > 0.0 {
                    for v in y.iter_mut() {
                        *v += rng.random_range(-half_width..half_width);
                    }
                }
            }
            NoiseModel::ThesisUniform { fraction } => {
                let m = (y.iter().sum::<f64>() / y.len().max(1) as f64).abs();
                let amp = fraction * m;
                if amp > 0.0 {
                    for v in y.iter_mut() {
                        *v += rng.random_range(0.0..amp);
                    }
                }
            }
        }
    }
}

/// Per-channel noise settings of [`SensorConfig`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct ChannelNoise {
    /// Motor current noise (A).
    pub motor_current: NoiseModel,
    /// Axial acceleration noise (m/s²).
    pub axial_accel: NoiseModel,
    /// Rotary speed noise (rad/s).
    pub rotary_speed: NoiseModel,
    /// Hook load noise (N).
    pub hook_load: NoiseModel,
    /// Surface torque noise (N·m).
    pub surface_torque: NoiseModel,
}

/// Virtual sensor configuration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensorConfig {
    /// Output sample rate (Hz). Default 1000 (within the NI USB-6008's 10 kS/s aggregate, §6.4.2).
    pub sample_rate_hz: f64,
    /// Low-pass the dense signals before resampling. Default true.
    pub anti_alias: bool,
    /// Anti-alias cutoff as a fraction of the output Nyquist frequency (0, 1). Default 0.8.
    pub anti_alias_fraction: f64,
    /// Optical encoder counts per revolution; `None` = ideal speed signal. Default `None`.
    pub encoder_counts_per_rev: Option<u32>,
    /// Accelerometer range (m/s²): readings clip at ±range; `None` = no clipping.
    /// Default Some(981) (100 g, Kistler K-Shear, Table 6.1).
    pub accel_range_m_s2: Option<f64>,
    /// Noise per channel. Default none.
    pub noise: ChannelNoise,
    /// Seed of the noise generator (each channel uses its own ChaCha8 stream).
    pub seed: u64,
}

impl Default for SensorConfig {
    fn default() -> Self {
        Self {
            sample_rate_hz: 1000.0,
            anti_alias: true,
            anti_alias_fraction: 0.8,
            encoder_counts_per_rev: None,
            accel_range_m_s2: Some(981.0),
            noise: ChannelNoise::default(),
            seed: 0,
        }
    }
}

impl SensorConfig {
    /// Validate the configuration, naming the offending field.
    pub fn check(&self) -> Result<()> {
        require_positive("sample_rate_hz", self.sample_rate_hz)?;
        if !(self.anti_alias_fraction > 0.0 && self.anti_alias_fraction < 1.0) {
            return Err(ScenarioError::InvalidParameter {
                name: "anti_alias_fraction".into(),
                value: self.anti_alias_fraction,
                reason: "must lie strictly between 0 and 1 (fraction of the output Nyquist frequency)".into(),
            });
        }
        if let Some(r) = self.accel_range_m_s2 {
            require_positive("accel_range_m_s2", r)?;
        }
        if self.encoder_counts_per_rev == Some(0) {
            return Err(ScenarioError::InvalidParameter {
                name: "encoder_counts_per_rev".into(),
                value: 0.0,
                reason: "must be >= 1, or omitted for an ideal speed signal".into(),
            });
        }
        self.noise.motor_current.check("noise.motor_current")?;
        self.noise.axial_accel.check("noise.axial_accel")?;
        self.noise.rotary_speed.check("noise.rotary_speed")?;
        self.noise.hook_load.check("noise.hook_load")?;
        self.noise.surface_torque.check("noise.surface_torque")?;
        Ok(())
    }
}

/// Dense, uniformly sampled model outputs at the surface (borrowed).
#[derive(Debug, Clone, Copy)]
pub struct SurfaceTruth<'a> {
    /// Time (s), strictly increasing and uniform.
    pub t: &'a [f64],
    /// Armature current (A), from [`TopDriveState::current`](super::TopDriveState).
    pub motor_current: &'a [f64],
    /// Axial acceleration of the rig floor / platform (m/s²); see [`differentiate`].
    pub axial_accel: &'a [f64],
    /// Top-element spin angle (rad), used when an encoder is simulated.
    pub top_angle: &'a [f64],
    /// Top-element spin speed (rad/s).
    pub top_speed: &'a [f64],
    /// Hook load (N).
    pub hook_load: &'a [f64],
    /// Torque transmitted at the top of the string (N·m).
    pub surface_torque: &'a [f64],
}

/// The sampled surface channels (one row per sample time).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SurfaceChannels {
    /// Sample times (s).
    pub t_s: Vec<f64>,
    /// Motor current (A).
    pub motor_current_a: Vec<f64>,
    /// Rig-floor axial acceleration (m/s²).
    pub axial_accel_m_s2: Vec<f64>,
    /// Surface rotary speed (rad/s).
    pub rotary_speed_rad_s: Vec<f64>,
    /// Hook load (N).
    pub hook_load_n: Vec<f64>,
    /// Surface torque (N·m).
    pub surface_torque_nm: Vec<f64>,
}

impl SurfaceChannels {
    /// Keeps the first `n` samples of every channel.
    pub fn truncate(&mut self, n: usize) {
        for v in [
            &mut self.t_s,
            &mut self.motor_current_a,
            &mut self.axial_accel_m_s2,
            &mut self.rotary_speed_rad_s,
            &mut self.hook_load_n,
            &mut self.surface_torque_nm,
        ] {
            v.truncate(n);
        }
    }
}

/// Turn dense surface truth into sampled channels: anti-alias (optional) → linear resampling →
/// encoder quantisation (speed, optional) → accelerometer clipping → seeded noise.
///
/// The dense input must be uniformly sampled (within 1 % jitter) for the filter; its rate should be
/// well above `sample_rate_hz`, otherwise the anti-alias step is skipped (nothing to remove).
/// Noise uses ChaCha8(`seed`) with stream k for channel k, so changing one channel's noise leaves the
/// others' draws unchanged.
pub fn synthesize_surface(truth: &SurfaceTruth<'_>, cfg: &SensorConfig) -> Result<SurfaceChannels> {
    cfg.check()?;
    let t = truth.t;
    require_len("t", t.len(), 2)?;
    require_finite_slice("t", t)?;
    require_increasing("t", t)?;
    for (name, s) in [
        ("motor_current", truth.motor_current),
        ("axial_accel", truth.axial_accel),
        ("top_angle", truth.top_angle),
        ("top_speed", truth.top_speed),
        ("hook_load", truth.hook_load),
        ("surface_torque", truth.surface_torque),
    ] {
        require_same_len("t", t.len(), name, s.len())?;
        require_finite_slice(name, s)?;
    }
    let dense_dt = (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64;
    if t.windows(2).any(|w| ((w[1] - w[0]) - dense_dt).abs() > 0.01 * dense_dt) {
        return Err(ScenarioError::InvalidParameter {
            name: "t".into(),
            value: dense_dt,
            reason: "dense trajectory must be uniformly sampled (resample it first)".into(),
        });
    }
    let t_out = sample_times(t[0], t[t.len() - 1], cfg.sample_rate_hz)?;
    let cutoff = cfg.anti_alias_fraction * 0.5 * cfg.sample_rate_hz;
    let filter = cfg.anti_alias && cutoff < 0.5 * 0.5 / dense_dt;
    let chan = |y: &[f64]| -> Result<Vec<f64>> {
        if filter { resample_linear(t, &low_pass(y, dense_dt, cutoff)?, &t_out) } else { resample_linear(t, y, &t_out) }
    };
    let mut current = chan(truth.motor_current)?;
    let mut accel = chan(truth.axial_accel)?;
    let mut speed = match cfg.encoder_counts_per_rev {
        // The encoder sees the true angle at each sample; no analogue filter in front of it.
        Some(n) => encoder_speed(&resample_linear(t, truth.top_angle, &t_out)?, 1.0 / cfg.sample_rate_hz, n)?,
        None => chan(truth.top_speed)?,
    };
    let mut hook = chan(truth.hook_load)?;
    let mut torque = chan(truth.surface_torque)?;
    let noises = [
        cfg.noise.motor_current,
        cfg.noise.axial_accel,
        cfg.noise.rotary_speed,
        cfg.noise.hook_load,
        cfg.noise.surface_torque,
    ];
    for (k, (y, noise)) in
        [&mut current, &mut accel, &mut speed, &mut hook, &mut torque].into_iter().zip(noises).enumerate()
    {
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        rng.set_stream(k as u64);
        noise.apply(y, &mut rng);
    }
    if let Some(r) = cfg.accel_range_m_s2 {
        accel.iter_mut().for_each(|a| *a = a.clamp(-r, r));
    }
    Ok(SurfaceChannels {
        t_s: t_out,
        motor_current_a: current,
        axial_accel_m_s2: accel,
        rotary_speed_rad_s: speed,
        hook_load_n: hook,
        surface_torque_nm: torque,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::{assert_abs_diff_eq, assert_relative_eq};

    #[test]
    fn sample_grid() {
        let t = sample_times(0.0, 1.0, 10.0).unwrap();
        assert_eq!(t.len(), 11);
        assert_abs_diff_eq!(t[10], 1.0, epsilon = 1e-12);
        assert!(sample_times(0.0, 1.0, 0.0).unwrap_err().to_string().contains("rate_hz"));
    }

    #[test]
    fn linear_resampling_exact_on_lines() {
        let t: Vec<f64> = (0..11).map(|i| i as f64 * 0.1).collect();
        let y: Vec<f64> = t.iter().map(|x| 3.0 * x - 1.0).collect();
        let to = [-1.0, 0.05, 0.333, 0.95, 2.0];
        let r = resample_linear(&t, &y, &to).unwrap();
        assert_abs_diff_eq!(r[0], -1.0);
        assert_abs_diff_eq!(r[1], 3.0 * 0.05 - 1.0, epsilon = 1e-12);
        assert_abs_diff_eq!(r[2], 3.0 * 0.333 - 1.0, epsilon = 1e-12);
        assert_abs_diff_eq!(r[4], 2.0);
        assert!(matches!(resample_linear(&[0.0, 0.0], &[1.0, 2.0], &[0.0]), Err(ScenarioError::NotIncreasing { .. })));
    }

    #[test]
    fn low_pass_gain() {
        let dt = 1e-4;
        let n = 100_000;
        let amp = |f: f64| {
            let y: Vec<f64> = (0..n).map(|i| (TAU * f * i as f64 * dt).sin()).collect();
            let z = low_pass(&y, dt, 100.0).unwrap();
            // RMS over the middle to avoid edges.
            let mid = &z[n / 4..3 * n / 4];
            (2.0 * mid.iter().map(|v| v * v).sum::<f64>() / mid.len() as f64).sqrt()
        };
        assert_relative_eq!(amp(5.0), 1.0, max_relative = 1e-3);
        assert_relative_eq!(amp(100.0), 0.5, max_relative = 0.01);
        assert!(amp(1000.0) < 1e-3);
        // DC passes without a start-up transient.
        let z = low_pass(&[2.0; 100], dt, 100.0).unwrap();
        assert!(z.iter().all(|v| (v - 2.0).abs() < 1e-12));
        assert!(low_pass(&[1.0], dt, 6000.0).unwrap_err().to_string().contains("cutoff_hz"));
    }

    #[test]
    fn encoder_quantisation() {
        assert_abs_diff_eq!(quantise_angle(0.99 * TAU / 100.0, 100), 0.0);
        assert_abs_diff_eq!(quantise_angle(1.01 * TAU / 100.0, 100), TAU / 100.0, epsilon = 1e-15);
        // 10 rad/s, 1 kHz, 1000 counts: 1.59 counts per sample → mean right, samples quantised.
        let dt = 1e-3;
        let ang: Vec<f64> = (0..2000).map(|i| 10.0 * i as f64 * dt).collect();
        let w = encoder_speed(&ang, dt, 1000).unwrap();
        let step = TAU / 1000.0 / dt;
        assert!(w.iter().all(|v| ((v / step) - (v / step).round()).abs() < 1e-6));
        let mean = w.iter().sum::<f64>() / w.len() as f64;
        assert_relative_eq!(mean, 10.0, max_relative = 0.01);
    }

    fn truth_data(n: usize, dt: f64) -> Vec<Vec<f64>> {
        let t: Vec<f64> = (0..n).map(|i| i as f64 * dt).collect();
        let current: Vec<f64> =
            t.iter().map(|x| 2.0 + 0.1 * (TAU * 3.0 * x).sin() + 0.05 * (TAU * 2000.0 * x).sin()).collect();
        let accel: Vec<f64> = t.iter().map(|x| 2000.0 * (TAU * 5.0 * x).sin()).collect();
        let angle: Vec<f64> = t.iter().map(|x| 10.0 * x).collect();
        let speed = vec![10.0; n];
        let hook = vec![500.0; n];
        let torque = vec![1.5; n];
        vec![t, current, accel, angle, speed, hook, torque]
    }

    fn truth(d: &[Vec<f64>]) -> SurfaceTruth<'_> {
        SurfaceTruth {
            t: &d[0],
            motor_current: &d[1],
            axial_accel: &d[2],
            top_angle: &d[3],
            top_speed: &d[4],
            hook_load: &d[5],
            surface_torque: &d[6],
        }
    }

    #[test]
    fn synthesize_anti_alias_clip_noise() {
        let d = truth_data(20001, 1e-4); // 2 s at 10 kHz
        let cfg = SensorConfig { sample_rate_hz: 500.0, ..SensorConfig::default() };
        let s = synthesize_surface(&truth(&d), &cfg).unwrap();
        assert_eq!(s.t_s.len(), 1001);
        // The 2 kHz component (would alias at 500 Hz) is removed; the 3 Hz one kept.
        for (ti, ci) in s.t_s.iter().zip(&s.motor_current_a) {
            assert_abs_diff_eq!(*ci, 2.0 + 0.1 * (TAU * 3.0 * ti).sin(), epsilon = 2e-3);
        }
        // 100 g clipping.
        assert!(s.axial_accel_m_s2.iter().all(|a| a.abs() <= 981.0));
        assert_abs_diff_eq!(s.axial_accel_m_s2.iter().cloned().fold(f64::MIN, f64::max), 981.0);
        // Noise: seeded, per-channel streams.
        let noisy = SensorConfig {
            noise: ChannelNoise { hook_load: NoiseModel::Gaussian { std: 5.0 }, ..ChannelNoise::default() },
            seed: 11,
            ..cfg
        };
        let a = synthesize_surface(&truth(&d), &noisy).unwrap();
        let b = synthesize_surface(&truth(&d), &noisy).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.motor_current_a, s.motor_current_a);
        let m = a.hook_load_n.iter().sum::<f64>() / a.hook_load_n.len() as f64;
        let sd = (a.hook_load_n.iter().map(|v| (v - m).powi(2)).sum::<f64>() / a.hook_load_n.len() as f64).sqrt();
        assert_relative_eq!(sd, 5.0, max_relative = 0.1);
        // Thesis noise: U[0, 10 % of the mean).
        let thesis = SensorConfig {
            noise: ChannelNoise {
                surface_torque: NoiseModel::ThesisUniform { fraction: 0.1 },
                ..ChannelNoise::default()
            },
            ..cfg
        };
        let c = synthesize_surface(&truth(&d), &thesis).unwrap();
        assert!(c.surface_torque_nm.iter().all(|v| *v >= 1.5 && *v < 1.65));
    }

    #[test]
    fn synthesize_with_encoder() {
        let d = truth_data(20001, 1e-4);
        let cfg = SensorConfig { encoder_counts_per_rev: Some(360), anti_alias: false, ..SensorConfig::default() };
        let s = synthesize_surface(&truth(&d), &cfg).unwrap();
        let mean = s.rotary_speed_rad_s.iter().sum::<f64>() / s.rotary_speed_rad_s.len() as f64;
        assert_relative_eq!(mean, 10.0, max_relative = 0.01);
    }

    #[test]
    fn invalid_config_and_inputs() {
        let cfg = SensorConfig { anti_alias_fraction: 1.0, ..SensorConfig::default() };
        assert!(cfg.check().unwrap_err().to_string().contains("anti_alias_fraction"));
        let cfg = SensorConfig {
            noise: ChannelNoise { axial_accel: NoiseModel::Gaussian { std: -1.0 }, ..ChannelNoise::default() },
            ..SensorConfig::default()
        };
        assert!(cfg.check().unwrap_err().to_string().contains("noise.axial_accel.std"));
        let mut d = truth_data(100, 1e-3);
        d[5].pop();
        assert!(
            synthesize_surface(&truth(&d), &SensorConfig::default()).unwrap_err().to_string().contains("hook_load")
        );
    }

    #[test]
    fn config_from_toml() {
        let c: SensorConfig = toml::from_str(
            "sample_rate_hz = 200.0\nencoder_counts_per_rev = 1024\n[noise.hook_load]\ngaussian = { std = 50.0 }\n",
        )
        .unwrap();
        assert_eq!(c.sample_rate_hz, 200.0);
        assert_eq!(c.encoder_counts_per_rev, Some(1024));
        assert_eq!(c.noise.hook_load, NoiseModel::Gaussian { std: 50.0 });
        assert_eq!(c.noise.motor_current, NoiseModel::None);
        assert!(c.anti_alias);
        assert!(toml::from_str::<SensorConfig>("sample_rate = 1.0").is_err());
    }

    #[test]
    fn derivative_of_velocity() {
        let t: Vec<f64> = (0..100).map(|i| i as f64 * 0.01).collect();
        let v: Vec<f64> = t.iter().map(|x| 4.0 * x * x).collect();
        let a = differentiate(&t, &v).unwrap();
        assert_abs_diff_eq!(a[50], 8.0 * t[50], epsilon = 1e-9);
    }
}
