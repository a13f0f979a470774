//! Seeded noise injection and sensor faults.
//!
//! Every draw comes from [`noise_rng`]`(seed, stream)`: a ChaCha8 generator
//! seeded from `seed` with its stream set to `stream` (e.g. a hash of the run
//! id and window index). Each window or run therefore gets its own
//! independent, reproducible sequence, so results do not depend on the
//! number of threads or the order in which windows are processed.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use super::error::{FeatureError, Result};
use super::faults::{apply_drift, apply_dropout, apply_spikes};
use super::window::WindowSet;

/// The generator used for a given `(seed, stream)` pair.
///
/// Callers choose `stream` to identify the unit being noised, e.g.
/// `(run_id << 32) | window_index`.
pub fn noise_rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// The conventional stream id of window `window_index` of run `run_id`:
/// `(run_id << 32) | window_index`, unique while both fit in 32 bits.
pub fn noise_stream(run_id: u32, window_index: u32) -> u64 {
    (u64::from(run_id) << 32) | u64::from(window_index)
}

/// What to add to the signal (serde, tagged by `kind`, e.g.
/// `{ kind = "uniform", percent = 10 }` in TOML).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum NoiseSpec {
    /// Clean signal (the default).
    #[default]
    None,
    /// The thesis's noise (§6.8.2): "a random number matrix with a maximum
    /// amplitude of p % of the mean value of each reading".
    ///
    /// Interpretation: per channel, `a = percent/100 · mean(|x|)` over the
    /// samples passed to `apply` (a window, or a whole run if applied before
    /// windowing), and each sample gets an independent draw from `U(−a, a)`.
    /// Mean *absolute* value because several channels (axial acceleration,
    /// detrended hook load) have a mean near zero. The thesis's MATLAB `rand`
    /// is one-sided `U(0, a)`; set `one_sided = true` to reproduce that bias.
    ///
    /// With `scale = "global"` the mean absolute value is the channel's over every clean
    /// training window instead of the window's own: the thesis's per-window scale makes the
    /// noise spread proportional to the window's level, so at the noisy levels the noise itself
    /// tells the operating point apart (docs/stages/ml.md, "Noise").
    Uniform {
        /// Maximum amplitude, % of the channel's mean absolute value (0–100).
        percent: f64,
        /// Draw from `U(0, a)` instead of `U(−a, a)` (default false).
        #[serde(default)]
        one_sided: bool,
        /// Whose mean absolute value `percent` is of (default: the window's, as in the thesis).
        #[serde(default, skip_serializing_if = "NoiseScale::is_window")]
        scale: NoiseScale,
    },
    /// White Gaussian noise at a signal-to-noise ratio: per channel the noise
    /// variance is `P / 10^(snr_db/10)` where `P` is the channel's variance
    /// (signal power after removing the mean, so a DC offset such as the
    /// hook load's ~1e6 N does not count as signal). A constant channel gets no noise.
    Gaussian {
        /// Signal-to-noise ratio, dB.
        snr_db: f64,
    },
    /// Sensor dropout (flatline), see [`apply_dropout`].
    Dropout {
        /// Longest flatline as a fraction of the samples (0, 1].
        max_fraction: f64,
        /// Channel to corrupt; every channel independently if absent.
        #[serde(default)]
        channel: Option<String>,
    },
    /// Random impulses, see [`apply_spikes`].
    Spikes {
        /// Number of impulses per channel.
        count: usize,
        /// Impulse amplitude in channel standard deviations.
        k_std: f64,
        /// Channel to corrupt; every channel independently if absent.
        #[serde(default)]
        channel: Option<String>,
    },
    /// Linear calibration drift, see [`apply_drift`].
    Drift {
        /// Drift at the last sample in channel standard deviations (sign = direction).
        d_std: f64,
        /// Channel to corrupt; every channel if absent.
        #[serde(default)]
        channel: Option<String>,
    },
}

/// What a [`NoiseSpec::Uniform`] amplitude is a percentage of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NoiseScale {
    /// The mean |x| of the samples the noise is added to (a window): the thesis's convention.
    #[default]
    Window,
    /// The channel's mean |x| over every clean training window, one figure per channel.
    Global,
}

impl NoiseScale {
    /// True for the default, [`NoiseScale::Window`].
    pub fn is_window(&self) -> bool {
        matches!(self, Self::Window)
    }
}

impl NoiseSpec {
    /// Validates each field, naming it in the error.
    pub fn check(&self) -> Result<ValidNoiseSpec> {
        let bad = |param: &'static str, reason: String| Err(FeatureError::InvalidParam { param, reason });
        match self {
            Self::None => {}
            Self::Uniform { percent, .. } => {
                if !(percent.is_finite() && (0.0..=100.0).contains(percent)) {
                    return bad("percent", format!("must be within 0–100 %, got {percent}"));
                }
            }
            Self::Gaussian { snr_db } => {
                if !snr_db.is_finite() {
                    return bad("snr_db", format!("must be a finite number of dB, got {snr_db}"));
                }
            }
            Self::Dropout { max_fraction, .. } => {
                if !(max_fraction.is_finite() && *max_fraction > 0.0 && *max_fraction <= 1.0) {
                    return bad("max_fraction", format!("must be in (0, 1], got {max_fraction}"));
                }
            }
            Self::Spikes { k_std, .. } => {
                if !(k_std.is_finite() && *k_std >= 0.0) {
                    return bad("k_std", format!("must be a non-negative number of stds, got {k_std}"));
                }
            }
            Self::Drift { d_std, .. } => {
                if !d_std.is_finite() {
                    return bad("d_std", format!("must be finite, got {d_std}"));
                }
            }
        }
        Ok(ValidNoiseSpec(self.clone()))
    }

    /// True for the sensor-fault variants (dropout, spikes, drift), whose
    /// accuracy is reported separately as "fault accuracy".
    pub fn is_fault(&self) -> bool {
        matches!(self, Self::Dropout { .. } | Self::Spikes { .. } | Self::Drift { .. })
    }

    /// A short stable key for reports, e.g. `none`, `uniform_10pct`,
    /// `gaussian_20db`, `dropout_0.2`, `spikes_3x5std`, `drift_2std`.
    pub fn level_name(&self) -> String {
        let ch = |c: &Option<String>| c.as_ref().map(|c| format!("_{c}")).unwrap_or_default();
        match self {
            Self::None => "none".into(),
            Self::Uniform { percent, one_sided, scale } => format!(
                "uniform_{percent}pct{}{}",
                if *one_sided { "_onesided" } else { "" },
                if scale.is_window() { "" } else { "_global" }
            ),
            Self::Gaussian { snr_db } => format!("gaussian_{snr_db}db"),
            Self::Dropout { max_fraction, channel } => format!("dropout_{max_fraction}{}", ch(channel)),
            Self::Spikes { count, k_std, channel } => format!("spikes_{count}x{k_std}std{}", ch(channel)),
            Self::Drift { d_std, channel } => format!("drift_{d_std}std{}", ch(channel)),
        }
    }
}

/// A checked [`NoiseSpec`], the only form that can be applied.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidNoiseSpec(NoiseSpec);

impl ValidNoiseSpec {
    /// The underlying spec.
    pub fn spec(&self) -> &NoiseSpec {
        &self.0
    }

    /// Adds noise or a fault in place to `data` (one row per channel named in
    /// `names`), drawing from [`noise_rng`]`(seed, stream)`. Channels are
    /// processed in row order from a single generator, so the result is a pure
    /// function of `(data, seed, stream)`.
    ///
    /// Errors only if a fault names a channel that is not in `names`.
    pub fn apply(&self, names: &[String], data: &mut [Vec<f64>], seed: u64, stream: u64) -> Result<()> {
        self.apply_scaled(names, data, seed, stream, None)
    }

    /// As [`ValidNoiseSpec::apply`], with each channel's global mean |x| (one per name) for
    /// [`NoiseScale::Global`]. Errors if the spec needs them and `global_mean_abs` is `None` or
    /// of another length than `names`.
    pub fn apply_scaled(
        &self,
        names: &[String],
        data: &mut [Vec<f64>],
        seed: u64,
        stream: u64,
        global_mean_abs: Option<&[f64]>,
    ) -> Result<()> {
        let mut rng = noise_rng(seed, stream);
        let rows = |channel: &Option<String>| -> Result<Vec<usize>> {
            match channel {
                None => Ok((0..data.len()).collect()),
                Some(c) => names
                    .iter()
                    .position(|n| n == c)
                    .map(|i| vec![i])
                    .ok_or_else(|| FeatureError::UnknownChannel { channel: c.clone(), available: names.to_vec() }),
            }
        };
        match &self.0 {
            NoiseSpec::None => {}
            NoiseSpec::Uniform { percent, one_sided, scale } => {
                let global = match (scale, global_mean_abs) {
                    (NoiseScale::Window, _) => None,
                    (NoiseScale::Global, Some(g)) if g.len() == names.len() => Some(g),
                    (NoiseScale::Global, _) => {
                        return Err(FeatureError::InvalidParam {
                            param: "scale",
                            reason: format!(
                                "`global` noise needs the global mean |x| of each of the {} channels",
                                names.len()
                            ),
                        });
                    }
                };
                for (c, row) in data.iter_mut().enumerate() {
                    if row.is_empty() {
                        continue;
                    }
                    let level = match global {
                        Some(g) => g[c],
                        None => row.iter().map(|v| v.abs()).sum::<f64>() / row.len() as f64,
                    };
                    let a = percent / 100.0 * level;
                    for v in row.iter_mut() {
                        let u: f64 = rng.random();
                        *v += if *one_sided { a * u } else { a * (2.0 * u - 1.0) };
                    }
                }
            }
            NoiseSpec::Gaussian { snr_db } => {
                for row in data.iter_mut() {
                    if row.is_empty() {
                        continue;
                    }
                    let n = row.len() as f64;
                    let mean = row.iter().sum::<f64>() / n;
                    let power = row.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
                    let sigma = (power / 10f64.powf(snr_db / 10.0)).sqrt();
                    for v in row.iter_mut() {
                        let z: f64 = rng.sample(StandardNormal);
                        *v += sigma * z;
                    }
                }
            }
            NoiseSpec::Dropout { max_fraction, channel } => {
                for i in rows(channel)? {
                    apply_dropout(&mut data[i], *max_fraction, &mut rng);
                }
            }
            NoiseSpec::Spikes { count, k_std, channel } => {
                for i in rows(channel)? {
                    apply_spikes(&mut data[i], *count, *k_std, &mut rng);
                }
            }
            NoiseSpec::Drift { d_std, channel } => {
                for i in rows(channel)? {
                    apply_drift(&mut data[i], *d_std);
                }
            }
        }
        Ok(())
    }

    /// Applies the spec to every window of a run, window `i` drawing from
    /// stream [`noise_stream`]`(run_id, i)`. Any window can be recomputed on
    /// its own (or on another thread) with the same result.
    pub fn apply_to_set(&self, set: &mut WindowSet, seed: u64, run_id: u32) -> Result<()> {
        let names = set.channels.clone();
        for w in &mut set.windows {
            let index = u32::try_from(w.index).map_err(|_| FeatureError::InvalidParam {
                param: "window.index",
                reason: format!("window index {} exceeds u32; split the run", w.index),
            })?;
            self.apply(&names, &mut w.data, seed, noise_stream(run_id, index))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    fn names() -> Vec<String> {
        vec!["a".into(), "b".into()]
    }
    fn data() -> Vec<Vec<f64>> {
        vec![
            (0..2000).map(|i| 10.0 + (i as f64 * 0.05).sin()).collect(),
            (0..2000).map(|i| -5.0 + 2.0 * (i as f64 * 0.013).cos()).collect(),
        ]
    }

    #[test]
    fn uniform_bounded_by_percent_of_mean_abs() {
        let spec = NoiseSpec::Uniform { percent: 10.0, one_sided: false, scale: NoiseScale::Window }.check().unwrap();
        let orig = data();
        let mut d = orig.clone();
        spec.apply(&names(), &mut d, 42, 0).unwrap();
        for (o, n) in orig.iter().zip(&d) {
            let a = 0.1 * o.iter().map(|v| v.abs()).sum::<f64>() / o.len() as f64;
            let diffs: Vec<f64> = o.iter().zip(n).map(|(x, y)| y - x).collect();
            assert!(diffs.iter().all(|e| e.abs() <= a));
            let max = diffs.iter().cloned().fold(f64::MIN, f64::max);
            let min = diffs.iter().cloned().fold(f64::MAX, f64::min);
            assert!(max > 0.95 * a && min < -0.95 * a);
        }
        let one = NoiseSpec::Uniform { percent: 10.0, one_sided: true, scale: NoiseScale::Window }.check().unwrap();
        let mut d = orig.clone();
        one.apply(&names(), &mut d, 42, 0).unwrap();
        assert!(orig[0].iter().zip(&d[0]).all(|(x, y)| y >= x));
    }

    #[test]
    fn gaussian_hits_snr() {
        let spec = NoiseSpec::Gaussian { snr_db: 10.0 }.check().unwrap();
        let orig = data();
        let mut d = orig.clone();
        spec.apply(&names(), &mut d, 3, 9).unwrap();
        for (o, n) in orig.iter().zip(&d) {
            let len = o.len() as f64;
            let m = o.iter().sum::<f64>() / len;
            let ps = o.iter().map(|v| (v - m).powi(2)).sum::<f64>() / len;
            let pn = o.iter().zip(n).map(|(x, y)| (y - x).powi(2)).sum::<f64>() / len;
            assert_abs_diff_eq!(10.0 * (ps / pn).log10(), 10.0, epsilon = 0.3);
        }
    }

    #[test]
    fn deterministic_per_seed_and_stream_independent_of_order() {
        let spec = NoiseSpec::Gaussian { snr_db: 0.0 }.check().unwrap();
        let run = |stream| {
            let mut d = data();
            spec.apply(&names(), &mut d, 7, stream).unwrap();
            d
        };
        // process streams in two different orders
        let forward: Vec<_> = (0..4).map(run).collect();
        let mut backward: Vec<_> = (0..4).rev().map(run).collect();
        backward.reverse();
        assert_eq!(forward, backward);
        assert_ne!(forward[0], forward[1]);
        let mut other_seed = data();
        spec.apply(&names(), &mut other_seed, 8, 0).unwrap();
        assert_ne!(other_seed, forward[0]);
    }

    #[test]
    fn set_application_matches_single_window() {
        use crate::features::{Signals, WindowParams};
        let s = Signals::new(names(), data(), 100.0).unwrap();
        let p = WindowParams::new().channels(["a", "b"]).length_s(2.0).check().unwrap();
        let mut set = p.cut(&s).unwrap();
        let clean = set.clone();
        let spec = NoiseSpec::Uniform { percent: 5.0, one_sided: false, scale: NoiseScale::Window }.check().unwrap();
        spec.apply_to_set(&mut set, 11, 3).unwrap();
        let mut w = clean.windows[7].clone();
        spec.apply(&clean.channels, &mut w.data, 11, noise_stream(3, 7)).unwrap();
        assert_eq!(w, set.windows[7]);
        assert_ne!(set.windows[7], clean.windows[7]);
        assert_ne!(noise_stream(1, 0), noise_stream(0, 1));
    }

    #[test]
    fn fault_on_named_channel_only() {
        let spec = NoiseSpec::Spikes { count: 4, k_std: 6.0, channel: Some("b".into()) }.check().unwrap();
        let orig = data();
        let mut d = orig.clone();
        spec.apply(&names(), &mut d, 1, 1).unwrap();
        assert_eq!(d[0], orig[0]);
        assert_ne!(d[1], orig[1]);
        let bad = NoiseSpec::Drift { d_std: 1.0, channel: Some("zz".into()) }.check().unwrap();
        assert!(matches!(bad.apply(&names(), &mut d, 1, 1), Err(FeatureError::UnknownChannel { .. })));
        let all = NoiseSpec::Dropout { max_fraction: 0.1, channel: None }.check().unwrap();
        let mut d = orig.clone();
        all.apply(&names(), &mut d, 1, 1).unwrap();
        assert_ne!(d[0], orig[0]);
        assert_ne!(d[1], orig[1]);
    }

    #[test]
    fn invalid_params() {
        let p = |s: NoiseSpec| match s.check() {
            Err(FeatureError::InvalidParam { param, .. }) => param,
            other => panic!("{other:?}"),
        };
        assert_eq!(p(NoiseSpec::Uniform { percent: -1.0, one_sided: false, scale: NoiseScale::Window }), "percent");
        assert_eq!(p(NoiseSpec::Gaussian { snr_db: f64::NAN }), "snr_db");
        assert_eq!(p(NoiseSpec::Dropout { max_fraction: 0.0, channel: None }), "max_fraction");
        assert_eq!(p(NoiseSpec::Spikes { count: 1, k_std: -2.0, channel: None }), "k_std");
        assert_eq!(p(NoiseSpec::Drift { d_std: f64::INFINITY, channel: None }), "d_std");
    }

    #[test]
    fn serde_and_names() {
        let s: NoiseSpec = serde_json::from_str(r#"{"kind":"uniform","percent":10.0}"#).unwrap();
        assert_eq!(s, NoiseSpec::Uniform { percent: 10.0, one_sided: false, scale: NoiseScale::Window });
        assert_eq!(s.level_name(), "uniform_10pct");
        assert!(!s.is_fault());
        let s: NoiseSpec = serde_json::from_str(r#"{"kind":"none"}"#).unwrap();
        assert_eq!(s, NoiseSpec::None);
        assert!(serde_json::from_str::<NoiseSpec>(r#"{"kind":"gaussian","snr":3}"#).is_err());
        let d = NoiseSpec::Drift { d_std: 2.0, channel: None };
        assert!(d.is_fault());
        assert_eq!(d.level_name(), "drift_2std");
        let back: NoiseSpec = serde_json::from_str(&serde_json::to_string(&d).unwrap()).unwrap();
        assert_eq!(back, d);
    }

    #[test]
    fn global_scale_noise_has_one_spread_per_channel_whatever_the_window_level() {
        // Two windows of one channel at levels 1 and 100, noise 10 % of a global mean |x| of 50:
        // both get draws within ±5, the same draws (same seed and stream).
        let spec = NoiseSpec::Uniform { percent: 10.0, one_sided: false, scale: NoiseScale::Global }.check().unwrap();
        let names = vec!["x".to_string()];
        let mut lo = vec![vec![1.0; 64]];
        let mut hi = vec![vec![100.0; 64]];
        spec.apply_scaled(&names, &mut lo, 7, 3, Some(&[50.0])).unwrap();
        spec.apply_scaled(&names, &mut hi, 7, 3, Some(&[50.0])).unwrap();
        let dl: Vec<f64> = lo[0].iter().map(|v| v - 1.0).collect();
        let dh: Vec<f64> = hi[0].iter().map(|v| v - 100.0).collect();
        assert!(dl.iter().all(|d| d.abs() <= 5.0) && dl.iter().any(|d| d.abs() > 2.5));
        for (a, b) in dl.iter().zip(&dh) {
            assert!((a - b).abs() < 1e-9);
        }
        assert!(spec.apply(&names, &mut lo, 7, 3).is_err(), "global noise without global scales is refused");
        assert_eq!(spec.spec().level_name(), "uniform_10pct_global");
    }
}
