//! Multichannel signals, derived channels and fixed-length windows.

use serde::{Deserialize, Serialize};

use super::error::{FeatureError, Result};
use super::params::{WindowValidParams, seconds_to_samples};
use super::window_spec::decimation_factor;

/// Motor current, A.
pub const MOTOR_CURRENT: &str = "motor_current_a";
/// Axial acceleration at the surface, m/s².
pub const AXIAL_ACCEL: &str = "axial_accel_m_s2";
/// Rotary (top-drive) speed, rad/s.
pub const ROTARY_SPEED: &str = "rotary_speed_rad_s";
/// Hook load, N.
pub const HOOK_LOAD: &str = "hook_load_n";
/// Surface torque, N·m.
pub const SURFACE_TORQUE: &str = "surface_torque_nm";
/// The five surface channels the thesis classifies from, in canonical order.
pub const STANDARD_CHANNELS: [&str; 5] = [MOTOR_CURRENT, AXIAL_ACCEL, ROTARY_SPEED, HOOK_LOAD, SURFACE_TORQUE];

/// Derived channel: time derivative of rotary speed, rad/s².
pub const ROTARY_SPEED_DERIVATIVE: &str = "rotary_speed_deriv_rad_s2";
/// Derived channel: trailing rolling RMS of axial acceleration, m/s².
pub const AXIAL_ACCEL_RMS: &str = "axial_accel_rms_m_s2";
/// Derived channel: trailing rolling RMS of the resampled axial acceleration, m/s².
pub const AXIAL_ACCEL_LOW_BAND_RMS: &str = "axial_accel_low_band_rms_m_s2";
/// Derived channel: hook load minus its trailing moving mean, N.
pub const HOOK_LOAD_DETRENDED: &str = "hook_load_detrended_n";
/// Derived channel: trailing RMS of the hook load's deviation from its trailing mean, N.
pub const HOOK_LOAD_VIBRATION_RMS: &str = "hook_load_vibration_rms_n";
/// Derived channel: trailing RMS of the surface torque's deviation from its trailing mean, N·m.
pub const SURFACE_TORQUE_VIBRATION_RMS: &str = "surface_torque_vibration_rms_nm";
/// Derived channel: trailing RMS of the motor current's deviation from its trailing mean, A.
pub const MOTOR_CURRENT_VIBRATION_RMS: &str = "motor_current_vibration_rms_a";

/// The rig-floor channels a [`DerivedChannel::VibrationRms`] can be taken of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VibrationSource {
    /// [`HOOK_LOAD`].
    HookLoad,
    /// [`SURFACE_TORQUE`].
    SurfaceTorque,
    /// [`MOTOR_CURRENT`].
    MotorCurrent,
}

/// A channel computed from a raw channel over the whole signal, before windowing.
///
/// All derived channels are causal (they only look backwards), so a window's
/// derived values never depend on samples after the window ends; the first
/// samples use the partial history that exists.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum DerivedChannel {
    /// [`ROTARY_SPEED_DERIVATIVE`]: backward difference `(x[i] − x[i−1]) · fs`
    /// of [`ROTARY_SPEED`]; sample 0 copies sample 1 (0 for a one-sample signal).
    /// Stick-slip shows up as large periodic accelerations.
    RotarySpeedDerivative,
    /// [`AXIAL_ACCEL_RMS`]: RMS of [`AXIAL_ACCEL`] over the trailing
    /// `window_s` seconds (rounded to samples like window lengths, at least 1).
    /// Bit bounce shows up as a raised RMS level, and wall impacts of whirl as
    /// bursts of a structural mode well above the resampled rate (≈ 210 Hz on
    /// the laboratory rig), which is why it is computed at the source rate
    /// before resampling (see [`DerivedChannel::before_resampling`]).
    AxialAccelRms {
        /// Rolling window, s.
        window_s: f64,
    },
    /// [`AXIAL_ACCEL_LOW_BAND_RMS`]: as [`DerivedChannel::AxialAccelRms`], but of the
    /// resampled [`AXIAL_ACCEL`], i.e. of the band below the resampled Nyquist rate
    /// (without resampling it equals the full-band RMS). Beside the full-band RMS it
    /// separates a low-frequency axial oscillation (the rolling of backward whirl,
    /// ≈ 8 Hz on the laboratory rig) from the high-frequency ringing of wall impacts.
    AxialAccelLowBandRms {
        /// Rolling window, s.
        window_s: f64,
    },
    /// [`HOOK_LOAD_DETRENDED`]: [`HOOK_LOAD`] minus its trailing moving mean
    /// over `window_s` seconds. Removes the slow drift as weight is transferred
    /// to the bit and keeps the axial oscillation.
    HookLoadDetrended {
        /// Moving-mean window, s.
        window_s: f64,
    },
    /// [`HOOK_LOAD_VIBRATION_RMS`], [`SURFACE_TORQUE_VIBRATION_RMS`] or
    /// [`MOTOR_CURRENT_VIBRATION_RMS`]: the RMS, over the trailing `window_s` seconds, of the
    /// channel's deviation from its own trailing mean over `window_s`. It is the local vibration
    /// energy in the band above about 1/`window_s`: the level of the axial oscillation bit bounce
    /// sends up the string, or of the torque ripple of whirl, as one slowly varying value the
    /// HMM's Gaussian states can tell apart by size, where the raw oscillation spreads the same
    /// energy over both tails of every state. Computed after the block mean, so of the band below
    /// the resampled Nyquist rate.
    VibrationRms {
        /// Source channel.
        channel: VibrationSource,
        /// Moving-mean and RMS window, s.
        window_s: f64,
    },
}

impl DerivedChannel {
    /// Output channel name.
    pub fn name(&self) -> &'static str {
        match self {
            Self::RotarySpeedDerivative => ROTARY_SPEED_DERIVATIVE,
            Self::AxialAccelRms { .. } => AXIAL_ACCEL_RMS,
            Self::AxialAccelLowBandRms { .. } => AXIAL_ACCEL_LOW_BAND_RMS,
            Self::HookLoadDetrended { .. } => HOOK_LOAD_DETRENDED,
            Self::VibrationRms { channel, .. } => match channel {
                VibrationSource::HookLoad => HOOK_LOAD_VIBRATION_RMS,
                VibrationSource::SurfaceTorque => SURFACE_TORQUE_VIBRATION_RMS,
                VibrationSource::MotorCurrent => MOTOR_CURRENT_VIBRATION_RMS,
            },
        }
    }
    /// Raw channel it is computed from.
    pub fn source(&self) -> &'static str {
        match self {
            Self::RotarySpeedDerivative => ROTARY_SPEED,
            Self::AxialAccelRms { .. } | Self::AxialAccelLowBandRms { .. } => AXIAL_ACCEL,
            Self::HookLoadDetrended { .. } => HOOK_LOAD,
            Self::VibrationRms { channel, .. } => match channel {
                VibrationSource::HookLoad => HOOK_LOAD,
                VibrationSource::SurfaceTorque => SURFACE_TORQUE,
                VibrationSource::MotorCurrent => MOTOR_CURRENT,
            },
        }
    }
    /// Whether [`WindowValidParams::resample`] computes the channel at the source rate, before the
    /// block mean. True for the full-band RMS, which is not linear: computed after the block mean it
    /// would miss the energy above the new Nyquist rate. The linear channels (derivative, detrended
    /// load) are computed after it, where they see the sensor noise already averaged down, and so is
    /// the low-band RMS, whose point is to leave the high band out.
    pub fn before_resampling(&self) -> bool {
        matches!(self, Self::AxialAccelRms { .. })
    }
    /// Validates the rolling window length.
    pub fn check(&self) -> Result<()> {
        match self {
            Self::RotarySpeedDerivative => Ok(()),
            Self::AxialAccelRms { window_s }
            | Self::AxialAccelLowBandRms { window_s }
            | Self::HookLoadDetrended { window_s }
            | Self::VibrationRms { window_s, .. } => {
                if window_s.is_finite() && *window_s > 0.0 {
                    Ok(())
                } else {
                    Err(FeatureError::InvalidParam {
                        param: "derived.window_s",
                        reason: format!("{} needs a positive window in seconds, got {window_s}", self.name()),
                    })
                }
            }
        }
    }
    /// Computes the derived channel from its source samples.
    pub fn compute(&self, x: &[f64], sample_rate_hz: f64) -> Vec<f64> {
        match self {
            Self::RotarySpeedDerivative => {
                let mut d = vec![0.0; x.len()];
                for i in 1..x.len() {
                    d[i] = (x[i] - x[i - 1]) * sample_rate_hz;
                }
                if x.len() > 1 {
                    d[0] = d[1];
                }
                d
            }
            Self::AxialAccelRms { window_s } | Self::AxialAccelLowBandRms { window_s } => {
                let n = seconds_to_samples(*window_s, sample_rate_hz).max(1);
                trailing_mean(&x.iter().map(|v| v * v).collect::<Vec<_>>(), n)
                    .into_iter()
                    .map(|m| m.max(0.0).sqrt())
                    .collect()
            }
            Self::HookLoadDetrended { window_s } => {
                let n = seconds_to_samples(*window_s, sample_rate_hz).max(1);
                let m = trailing_mean(x, n);
                x.iter().zip(m).map(|(v, m)| v - m).collect()
            }
            Self::VibrationRms { window_s, .. } => {
                let n = seconds_to_samples(*window_s, sample_rate_hz).max(1);
                let m = trailing_mean(x, n);
                let d2: Vec<f64> = x.iter().zip(m).map(|(v, m)| (v - m) * (v - m)).collect();
                trailing_mean(&d2, n).into_iter().map(|v| v.max(0.0).sqrt()).collect()
            }
        }
    }
}

/// Mean of the last `n` samples (fewer at the start). Uses prefix sums, which
/// are exact enough in f64 for run lengths of ~1e7 samples.
fn trailing_mean(x: &[f64], n: usize) -> Vec<f64> {
    let mut prefix = Vec::with_capacity(x.len() + 1);
    prefix.push(0.0);
    let mut acc = 0.0;
    for v in x {
        acc += v;
        prefix.push(acc);
    }
    (0..x.len())
        .map(|i| {
            let lo = (i + 1).saturating_sub(n);
            (prefix[i + 1] - prefix[lo]) / (i + 1 - lo) as f64
        })
        .collect()
}

/// A multichannel signal sampled uniformly: `channels × T`.
#[derive(Debug, Clone, PartialEq)]
pub struct Signals {
    names: Vec<String>,
    data: Vec<Vec<f64>>,
    sample_rate_hz: f64,
}

impl Signals {
    /// Builds a signal set, checking shapes and finiteness.
    ///
    /// Errors: names/data count mismatch, unequal channel lengths, duplicate
    /// names, a non-positive sample rate, or a NaN/inf (naming the channel and
    /// sample index, so the bad recording can be found).
    pub fn new(names: Vec<String>, data: Vec<Vec<f64>>, sample_rate_hz: f64) -> Result<Self> {
        if names.len() != data.len() {
            return Err(FeatureError::ShapeMismatch {
                what: "channel names vs data rows".into(),
                expected: names.len(),
                found: data.len(),
            });
        }
        if !(sample_rate_hz.is_finite() && sample_rate_hz > 0.0) {
            return Err(FeatureError::InvalidParam {
                param: "sample_rate_hz",
                reason: format!("must be positive, got {sample_rate_hz}"),
            });
        }
        for (i, n) in names.iter().enumerate() {
            if names[..i].contains(n) {
                return Err(FeatureError::InvalidParam {
                    param: "names",
                    reason: format!("channel `{n}` appears twice in the input"),
                });
            }
        }
        let t = data.first().map_or(0, Vec::len);
        for (name, row) in names.iter().zip(&data) {
            if row.len() != t {
                return Err(FeatureError::ShapeMismatch { what: name.clone(), expected: t, found: row.len() });
            }
            if let Some((sample, &value)) = row.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(FeatureError::NonFinite { channel: name.clone(), sample, value });
            }
        }
        Ok(Self { names, data, sample_rate_hz })
    }
    /// Channel names.
    pub fn names(&self) -> &[String] {
        &self.names
    }
    /// Sample rate, Hz.
    pub fn sample_rate_hz(&self) -> f64 {
        self.sample_rate_hz
    }
    /// Number of samples per channel.
    pub fn len(&self) -> usize {
        self.data.first().map_or(0, Vec::len)
    }
    /// True if there are no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Samples of the named channel.
    pub fn channel(&self, name: &str) -> Result<&[f64]> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|i| self.data[i].as_slice())
            .ok_or_else(|| FeatureError::UnknownChannel { channel: name.into(), available: self.names.clone() })
    }
    /// Block-average every channel over `factor` consecutive samples: the rate drops to
    /// `sample_rate_hz / factor` and a trailing partial block is dropped. The boxcar is the anti-alias
    /// filter; it also averages white sensor noise down by √factor, which is what the classifier
    /// wants: the vibration signatures live below ~20 Hz while the surface sensors run at 1 kHz.
    pub fn block_mean(&self, factor: usize) -> Result<Signals> {
        if factor == 0 {
            return Err(FeatureError::InvalidParam { param: "factor", reason: "must be >= 1".into() });
        }
        let data = self
            .data
            .iter()
            .map(|row| row.chunks_exact(factor).map(|c| c.iter().sum::<f64>() / factor as f64).collect())
            .collect();
        Ok(Self { names: self.names.clone(), data, sample_rate_hz: self.sample_rate_hz / factor as f64 })
    }
    /// Averages over output intervals of `ratio` input samples, `ratio` > 1 and not necessarily
    /// whole: output `k` is the mean of the sample-and-hold signal over input samples
    /// `[k·ratio, (k+1)·ratio)`, each input sample weighted by its overlap with the interval. For
    /// a whole `ratio` this is [`block_mean`](Self::block_mean) (up to rounding); it lets a
    /// recording at, say, 250 Hz meet models trained on 1 kHz signals block-averaged to 100 Hz
    /// with the same boxcar (10 ms) instead of being refused. A tail shorter than one interval is
    /// dropped.
    pub fn fractional_block_mean(&self, ratio: f64) -> Result<Signals> {
        if !(ratio.is_finite() && ratio > 1.0) {
            return Err(FeatureError::InvalidParam { param: "ratio", reason: format!("must be > 1, got {ratio}") });
        }
        let spans = fractional_spans(self.len(), ratio);
        let data = self
            .data
            .iter()
            .map(|row| spans.iter().map(|span| span.iter().map(|&(i, w)| row[i] * w).sum::<f64>() / ratio).collect())
            .collect();
        Ok(Self { names: self.names.clone(), data, sample_rate_hz: self.sample_rate_hz / ratio })
    }
    /// Mutable channel rows, e.g. to inject run-level noise before windowing.
    /// Callers must keep values finite; windowing does not re-check.
    pub fn data_mut(&mut self) -> &mut [Vec<f64>] {
        &mut self.data
    }
}

/// One fixed-length window: `channels × length` samples.
#[derive(Debug, Clone, PartialEq)]
pub struct Window {
    /// Index of the window within its run (0-based); useful as a noise stream id.
    pub index: usize,
    /// First sample of the window in the source signal.
    pub start: usize,
    /// Samples, one row per output channel.
    pub data: Vec<Vec<f64>>,
}

impl Window {
    /// Number of samples per channel.
    pub fn len(&self) -> usize {
        self.data.first().map_or(0, Vec::len)
    }
    /// True for a window without samples (never produced by windowing).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Number of channels.
    pub fn n_channels(&self) -> usize {
        self.data.len()
    }
    /// Time-major frames (`length × channels`), the layout HMMs consume.
    pub fn frames(&self) -> Vec<Vec<f64>> {
        (0..self.len()).map(|t| self.data.iter().map(|row| row[t]).collect()).collect()
    }
}

/// All windows cut from one signal.
#[derive(Debug, Clone, PartialEq)]
pub struct WindowSet {
    /// Output channel names (raw selection, then derived), matching `Window::data` rows.
    pub channels: Vec<String>,
    /// Sample rate of the source, Hz.
    pub sample_rate_hz: f64,
    /// Window length, samples.
    pub length: usize,
    /// Hop, samples.
    pub hop: usize,
    /// The windows, in time order.
    pub windows: Vec<Window>,
    /// Samples at the end not covered by any window (all of them if the
    /// signal is shorter than one window).
    pub dropped_samples: usize,
}

impl WindowValidParams {
    /// Cuts `signals` into windows.
    ///
    /// Window `i` covers samples `[i·hop, i·hop + length)`; only complete
    /// windows are kept. A signal shorter than one window yields zero windows
    /// (not an error) and `dropped_samples = T`. A derived channel already in
    /// `signals` (from [`WindowValidParams::resample`]) is used as is. Errors: a
    /// selected or source channel is missing, or length/hop round to zero samples.
    pub fn cut(&self, signals: &Signals) -> Result<WindowSet> {
        let fs = signals.sample_rate_hz();
        let (length, hop) = self.samples(fs)?;
        let mut rows: Vec<Vec<f64>> = Vec::new();
        for name in self.channels() {
            rows.push(signals.channel(name)?.to_vec());
        }
        for d in self.derived() {
            rows.push(match signals.channel(d.name()) {
                Ok(precomputed) => precomputed.to_vec(),
                Err(_) => d.compute(signals.channel(d.source())?, fs),
            });
        }
        let t = signals.len();
        let n = if t < length { 0 } else { (t - length) / hop + 1 };
        let covered = if n == 0 { 0 } else { (n - 1) * hop + length };
        let windows = (0..n)
            .map(|i| {
                let start = i * hop;
                Window { index: i, start, data: rows.iter().map(|r| r[start..start + length].to_vec()).collect() }
            })
            .collect();
        Ok(WindowSet {
            channels: self.output_channels(),
            sample_rate_hz: fs,
            length,
            hop,
            windows,
            dropped_samples: t - covered,
        })
    }
}

impl WindowValidParams {
    /// Block-average `signals` by `factor` (see [`Signals::block_mean`]), first computing at the
    /// source rate every derived channel that must see it ([`DerivedChannel::before_resampling`])
    /// and carrying it through the block mean as an extra channel; [`cut`](Self::cut) and
    /// [`cut_gapped`](Self::cut_gapped) then use it as is. With `in_gap` (one flag per source
    /// sample) those channels are computed over each gap-free stretch, as `cut_gapped` does.
    /// `factor` 1 returns the signals unchanged. Takes them by value: the run's source-rate samples
    /// are not needed afterwards, and the derived rows are appended to them in place.
    pub fn resample(&self, signals: Signals, factor: usize, in_gap: Option<&[bool]>) -> Result<Signals> {
        if factor == 1 {
            return Ok(signals);
        }
        self.with_source_rate_channels(signals, in_gap)?.block_mean(factor)
    }

    /// As [`resample`](Self::resample) by a ratio that need not be whole
    /// ([`Signals::fractional_block_mean`]).
    pub fn resample_fractional(&self, signals: Signals, ratio: f64, in_gap: Option<&[bool]>) -> Result<Signals> {
        self.with_source_rate_channels(signals, in_gap)?.fractional_block_mean(ratio)
    }

    /// `signals` plus the derived channels computed at the source rate, before any block mean.
    fn with_source_rate_channels(&self, mut signals: Signals, in_gap: Option<&[bool]>) -> Result<Signals> {
        let t = signals.len();
        if let Some(g) = in_gap
            && g.len() != t
        {
            return Err(FeatureError::ShapeMismatch { what: "in_gap flags".into(), expected: t, found: g.len() });
        }
        let stretches = match in_gap {
            Some(g) => gap_free_stretches(g),
            None => vec![(0, t)],
        };
        let fs = signals.sample_rate_hz();
        for d in self.derived().iter().filter(|d| d.before_resampling()) {
            let src = signals.channel(d.source())?;
            let mut row = vec![0.0; t];
            for &(a, b) in &stretches {
                row[a..b].copy_from_slice(&d.compute(&src[a..b], fs));
            }
            signals.names.push(d.name().to_string());
            signals.data.push(row);
        }
        Ok(signals)
    }
}

/// Sample rate of uniformly sampled times `t_s` (at least 2): `(n − 1) / (t_last − t_first)`.
///
/// Errors: the times do not increase overall, or a step is not positive or more than 0.1 % off
/// the mean step (naming the row).
pub fn uniform_rate_hz(t_s: &[f64]) -> Result<f64> {
    let n = t_s.len();
    if n < 2 {
        return Err(FeatureError::ShapeMismatch { what: "t_s (at least 2 samples)".into(), expected: 2, found: n });
    }
    let duration = t_s[n - 1] - t_s[0];
    if duration.is_nan() || duration <= 0.0 {
        return Err(FeatureError::TimeNotIncreasing);
    }
    let dt = duration / (n - 1) as f64;
    for i in 1..n {
        let step = t_s[i] - t_s[i - 1];
        if step.is_nan() || step <= 0.0 || (step - dt).abs() > 1e-3 * dt {
            return Err(FeatureError::NonUniformTime { row: i, step, expected: dt });
        }
    }
    Ok(1.0 / dt)
}

impl WindowValidParams {
    /// Cuts one training run: `data` (one row per channel in `names`) sampled at the uniform times
    /// `t_s`, block-averaged down to `resample_hz` first when given (see
    /// [`resample`](Self::resample); the rate must be an integer multiple of it). Returns the
    /// windows and the block factor: window `w` starts at source sample `w.start · factor`.
    pub fn cut_run(
        &self,
        t_s: &[f64],
        names: Vec<String>,
        data: Vec<Vec<f64>>,
        resample_hz: Option<f64>,
    ) -> Result<(WindowSet, usize)> {
        let rate = uniform_rate_hz(t_s)?;
        let mut signals = Signals::new(names, data, rate)?;
        let factor = match resample_hz {
            Some(target) => decimation_factor(rate, target)
                .map_err(|reason| FeatureError::InvalidParam { param: "sample_rate_hz", reason })?,
            None => 1,
        };
        if factor > 1 {
            signals = self.resample(signals, factor, None)?;
        }
        Ok((self.cut(&signals)?, factor))
    }
}

/// For each whole output interval `[k·ratio, (k+1)·ratio)` over `n` input samples, the input
/// samples it overlaps and their overlap (in samples, summing to `ratio`).
pub(crate) fn fractional_spans(n: usize, ratio: f64) -> Vec<Vec<(usize, f64)>> {
    let m = ((n as f64) / ratio + 1e-9).floor() as usize;
    (0..m)
        .map(|k| {
            let (a, b) = (k as f64 * ratio, ((k + 1) as f64 * ratio).min(n as f64));
            let (first, last) = (a.floor() as usize, (b.ceil() as usize).min(n));
            (first..last)
                .filter_map(|i| {
                    let w = b.min(i as f64 + 1.0) - a.max(i as f64);
                    (w > 1e-12).then_some((i, w))
                })
                .collect()
        })
        .collect()
}

/// Gap flags after [`Signals::fractional_block_mean`]: an output sample is in a gap when any
/// input sample it overlaps is.
pub fn fractional_gap_flags(in_gap: &[bool], ratio: f64) -> Vec<bool> {
    fractional_spans(in_gap.len(), ratio).iter().map(|span| span.iter().any(|&(i, _)| in_gap[i])).collect()
}

/// Half-open `[a, b)` ranges of samples not flagged in `in_gap`, in order.
fn gap_free_stretches(in_gap: &[bool]) -> Vec<(usize, usize)> {
    let mut stretches = Vec::new();
    let mut i = 0;
    while i < in_gap.len() {
        if in_gap[i] {
            i += 1;
            continue;
        }
        let a = i;
        while i < in_gap.len() && !in_gap[i] {
            i += 1;
        }
        stretches.push((a, i));
    }
    stretches
}

/// Windows of a signal with gaps (see [`WindowValidParams::cut_gapped`]).
#[derive(Debug, Clone, PartialEq)]
pub struct GappedWindowSet {
    /// The kept windows; `Window::index` is the index on the regular grid, so
    /// indices of skipped windows are missing.
    pub set: WindowSet,
    /// Windows of the regular grid skipped because they overlap a gap sample.
    pub skipped: usize,
}

impl WindowValidParams {
    /// Cuts a signal that has gaps: window `i` covers samples
    /// `[i·hop, i·hop + length)` as in [`WindowValidParams::cut`], and is
    /// skipped when any of its samples is flagged in `in_gap`.
    ///
    /// Derived channels are computed separately over each gap-free stretch, so
    /// their trailing history restarts after a gap as it does at the start of
    /// a run in training, and the values at gap samples (which must be finite
    /// fillers, since [`Signals`] holds no NaN) never reach a kept window.
    /// Without gaps the result equals [`WindowValidParams::cut`]. A derived channel already in
    /// `signals` (from [`WindowValidParams::resample`]) is used as is.
    pub fn cut_gapped(&self, signals: &Signals, in_gap: &[bool]) -> Result<GappedWindowSet> {
        let t = signals.len();
        if in_gap.len() != t {
            return Err(FeatureError::ShapeMismatch { what: "in_gap flags".into(), expected: t, found: in_gap.len() });
        }
        let fs = signals.sample_rate_hz();
        let (length, hop) = self.samples(fs)?;
        let mut rows: Vec<Vec<f64>> = Vec::new();
        for name in self.channels() {
            rows.push(signals.channel(name)?.to_vec());
        }
        let segments = gap_free_stretches(in_gap);
        for d in self.derived() {
            if let Ok(precomputed) = signals.channel(d.name()) {
                rows.push(precomputed.to_vec());
                continue;
            }
            let src = signals.channel(d.source())?;
            let mut row = vec![0.0; t];
            for &(a, b) in &segments {
                row[a..b].copy_from_slice(&d.compute(&src[a..b], fs));
            }
            rows.push(row);
        }
        // Prefix count of gap samples: a window is clean when its count is 0.
        let mut gaps_before = Vec::with_capacity(t + 1);
        gaps_before.push(0usize);
        for &g in in_gap {
            gaps_before.push(gaps_before.last().copied().unwrap_or(0) + usize::from(g));
        }
        let n = if t < length { 0 } else { (t - length) / hop + 1 };
        let covered = if n == 0 { 0 } else { (n - 1) * hop + length };
        let mut windows = Vec::new();
        let mut skipped = 0;
        for i in 0..n {
            let start = i * hop;
            if gaps_before[start + length] > gaps_before[start] {
                skipped += 1;
                continue;
            }
            windows.push(Window {
                index: i,
                start,
                data: rows.iter().map(|r| r[start..start + length].to_vec()).collect(),
            });
        }
        Ok(GappedWindowSet {
            set: WindowSet {
                channels: self.output_channels(),
                sample_rate_hz: fs,
                length,
                hop,
                windows,
                dropped_samples: t - covered,
            },
            skipped,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::WindowParams;
    use approx::assert_abs_diff_eq;

    fn ramp_signals(t: usize, fs: f64) -> Signals {
        let names = STANDARD_CHANNELS.iter().map(|s| s.to_string()).collect();
        let data = (0..5).map(|c| (0..t).map(|i| (c * 1000 + i) as f64).collect()).collect();
        Signals::new(names, data, fs).unwrap()
    }

    #[test]
    fn window_count_and_dropped() {
        let s = ramp_signals(25, 10.0);
        let p = WindowParams::new().length_s(1.0).hop_s(0.5).check().unwrap();
        let w = p.cut(&s).unwrap();
        // windows start at 0,5,10,15 (15+10=25 fits)
        assert_eq!(w.windows.len(), 4);
        assert_eq!(w.dropped_samples, 0);
        assert_eq!(w.windows[3].start, 15);
        assert_eq!(w.windows[1].data[2][0], 2005.0);
        let s = ramp_signals(23, 10.0);
        let w = p.cut(&s).unwrap();
        assert_eq!(w.windows.len(), 3);
        assert_eq!(w.dropped_samples, 3);
    }

    #[test]
    fn too_short_gives_zero_windows() {
        let s = ramp_signals(7, 10.0);
        let p = WindowParams::new().length_s(1.0).check().unwrap();
        let w = p.cut(&s).unwrap();
        assert!(w.windows.is_empty());
        assert_eq!(w.dropped_samples, 7);
    }

    #[test]
    fn nan_names_channel_and_index() {
        let mut data = vec![vec![0.0; 10]; 2];
        data[1][4] = f64::NAN;
        let e = Signals::new(vec!["a".into(), "b".into()], data, 1.0).unwrap_err();
        assert!(matches!(&e, FeatureError::NonFinite { channel, sample: 4, .. } if channel == "b"));
        assert!(e.to_string().contains("`b` at sample 4"));
    }

    #[test]
    fn ragged_rejected() {
        let e = Signals::new(vec!["a".into(), "b".into()], vec![vec![0.0; 3], vec![0.0; 2]], 1.0).unwrap_err();
        assert!(matches!(e, FeatureError::ShapeMismatch { .. }));
    }

    #[test]
    fn channel_selection_and_unknown() {
        let s = ramp_signals(20, 10.0);
        let p = WindowParams::new().channels([HOOK_LOAD, MOTOR_CURRENT]).length_s(1.0).check().unwrap();
        let w = p.cut(&s).unwrap();
        assert_eq!(w.channels, vec![HOOK_LOAD.to_string(), MOTOR_CURRENT.to_string()]);
        assert_eq!(w.windows[0].data[0][0], 3000.0);
        let p = WindowParams::new().channels(["bogus"]).check().unwrap();
        assert!(matches!(p.cut(&s), Err(FeatureError::UnknownChannel { .. })));
    }

    #[test]
    fn derived_channels() {
        let fs = 10.0;
        let s = ramp_signals(40, fs);
        let p = WindowParams::new()
            .channels([ROTARY_SPEED])
            .length_s(1.0)
            .derived(vec![
                DerivedChannel::RotarySpeedDerivative,
                DerivedChannel::AxialAccelRms { window_s: 0.2 },
                DerivedChannel::HookLoadDetrended { window_s: 0.3 },
            ])
            .check()
            .unwrap();
        let w = p.cut(&s).unwrap();
        assert_eq!(w.channels[1], ROTARY_SPEED_DERIVATIVE);
        // ramp of slope 1 per sample → derivative fs
        assert!(w.windows[0].data[1].iter().all(|&d| (d - fs).abs() < 1e-9));
        // rms of [1000+i-1, 1000+i] over 2 samples
        let x: f64 = 1001.0;
        let y: f64 = 1002.0;
        assert_abs_diff_eq!(w.windows[0].data[2][2], ((x * x + y * y) / 2.0).sqrt(), epsilon = 1e-9);
        // detrended ramp over 3 samples: x - mean(x-2..x) = 1 once history is full
        assert_abs_diff_eq!(w.windows[0].data[3][5], 1.0, epsilon = 1e-9);
        assert_abs_diff_eq!(w.windows[0].data[3][0], 0.0, epsilon = 1e-9);
    }

    #[test]
    fn invalid_derived_window() {
        let e = WindowParams::new().derived(vec![DerivedChannel::AxialAccelRms { window_s: 0.0 }]).check().unwrap_err();
        assert!(e.to_string().contains("derived.window_s"));
    }

    #[test]
    fn resample_keeps_the_rms_of_content_above_the_new_nyquist_rate() {
        // A 200 Hz burst (a wall-impact mode) at 1 kHz: a 10-sample block mean holds two whole periods
        // and averages it to zero, so an RMS after resampling sees nothing; resample computes it first.
        let fs = 1000.0;
        let names: Vec<String> = STANDARD_CHANNELS.iter().map(|s| s.to_string()).collect();
        let data: Vec<Vec<f64>> = names
            .iter()
            .map(|n| {
                (0..4000)
                    .map(|i| {
                        if n == AXIAL_ACCEL {
                            2.0 * (2.0 * std::f64::consts::PI * 200.0 * i as f64 / fs).sin()
                        } else {
                            1.0
                        }
                    })
                    .collect()
            })
            .collect();
        let s = Signals::new(names, data, fs).unwrap();
        let p = WindowParams::new()
            .derived(vec![
                DerivedChannel::AxialAccelRms { window_s: 0.2 },
                DerivedChannel::AxialAccelLowBandRms { window_s: 0.2 },
            ])
            .check()
            .unwrap();
        let after = p.cut(&s.block_mean(10).unwrap()).unwrap();
        let before = p.cut(&p.resample(s.clone(), 10, None).unwrap()).unwrap();
        assert_eq!(before.channels, after.channels);
        assert_eq!(before.sample_rate_hz, 100.0);
        let last = |w: &WindowSet, c: usize| *w.windows[0].data[5 + c].last().unwrap();
        assert!(last(&after, 0) < 1e-9, "{}", last(&after, 0));
        assert_abs_diff_eq!(last(&before, 0), 2.0 / 2f64.sqrt(), epsilon = 1e-6);
        // The low band holds none of the 200 Hz burst, resampled or not.
        assert!(last(&before, 1) < 1e-9 && last(&after, 1) < 1e-9);
        // The raw channels are the plain block means either way.
        assert_eq!(before.windows[0].data[..5], after.windows[0].data[..5]);
        // Without gaps the gap-aware path gives the same signals; factor 1 changes nothing.
        let gaps = vec![false; 4000];
        assert_eq!(p.resample(s.clone(), 10, Some(&gaps)).unwrap(), p.resample(s.clone(), 10, None).unwrap());
        assert_eq!(p.resample(s.clone(), 1, None).unwrap(), s);
        assert!(p.resample(s, 10, Some(&gaps[..10])).is_err());
    }

    #[test]
    fn a_training_run_is_checked_resampled_and_cut() {
        // 40 samples at 20 Hz, resampled to 10 Hz: 20 samples; 1 s windows every 0.5 s are 10
        // samples every 5, so (20 − 10) / 5 + 1 = 3 windows, starting at source samples 0, 10, 20.
        let t: Vec<f64> = (0..40).map(|i| i as f64 / 20.0).collect();
        let x: Vec<f64> = (0..40).map(|i| i as f64).collect();
        let p = WindowParams::new().channels([HOOK_LOAD]).length_s(1.0).hop_s(0.5).check().unwrap();
        let (set, factor) = p.cut_run(&t, vec![HOOK_LOAD.into()], vec![x.clone()], Some(10.0)).unwrap();
        assert_eq!((set.windows.len(), factor, set.length, set.hop), (3, 2, 10, 5));
        assert_eq!(set.windows.iter().map(|w| w.start * factor).collect::<Vec<_>>(), [0, 10, 20]);
        // Block means of (0, 1), (2, 3), ...: 0.5, 2.5, ...; window 1 starts at block 5 = 10.5.
        assert_abs_diff_eq!(set.windows[1].data[0][0], 10.5, epsilon = 1e-12);
        // Without resampling: 40 samples, 20-sample windows every 10: 3 windows.
        let (set, factor) = p.cut_run(&t, vec![HOOK_LOAD.into()], vec![x.clone()], None).unwrap();
        assert_eq!((set.windows.len(), factor, set.length), (3, 1, 20));
        let e = p.cut_run(&t, vec![HOOK_LOAD.into()], vec![x.clone()], Some(15.0)).unwrap_err();
        assert!(e.to_string().contains("sample_rate_hz") && e.to_string().contains("does not divide"), "{e}");
        let mut bad = t.clone();
        bad[7] += 0.01;
        let e = p.cut_run(&bad, vec![HOOK_LOAD.into()], vec![x.clone()], None).unwrap_err();
        assert!(matches!(e, FeatureError::NonUniformTime { row: 7, .. }), "{e}");
        let e = p.cut_run(&[1.0, 1.0], vec![HOOK_LOAD.into()], vec![vec![0.0; 2]], None).unwrap_err();
        assert_eq!(e, FeatureError::TimeNotIncreasing);
    }

    #[test]
    fn vibration_rms_is_the_oscillation_amplitude_over_root_two_whatever_the_level() {
        // A 220 kN hook load with a 3 kN, 5 Hz oscillation at 50 Hz: 10 samples a period, 5
        // whole periods in the 1 s window. Once two windows have passed, the trailing mean is the level exactly, and the mean of sin² over whole
        // periods of evenly spaced samples is 1/2: RMS = 3 kN/√2.
        let fs = 50.0;
        let d = DerivedChannel::VibrationRms { channel: VibrationSource::HookLoad, window_s: 1.0 };
        assert_eq!((d.name(), d.source()), (HOOK_LOAD_VIBRATION_RMS, HOOK_LOAD));
        assert!(!d.before_resampling());
        for level in [220e3, 80e3] {
            let x: Vec<f64> =
                (0..300).map(|i| level + 3e3 * (std::f64::consts::TAU * 5.0 * i as f64 / fs).sin()).collect();
            let r = d.compute(&x, fs);
            assert_eq!(r.len(), x.len());
            for v in &r[100..] {
                assert!((v - 3e3 / 2f64.sqrt()).abs() < 1e-6, "{v}");
            }
        }
        // A steady channel has none; the window is checked.
        assert!(d.compute(&[5.0; 80], fs).iter().all(|v| v.abs() < 1e-9));
        let bad = DerivedChannel::VibrationRms { channel: VibrationSource::SurfaceTorque, window_s: 0.0 };
        assert!(bad.check().unwrap_err().to_string().contains(SURFACE_TORQUE_VIBRATION_RMS));
        let parsed: DerivedChannel =
            toml::from_str("kind = \"vibration_rms\"\nchannel = \"motor_current\"\nwindow_s = 0.5").unwrap();
        assert_eq!(parsed.name(), MOTOR_CURRENT_VIBRATION_RMS);
    }

    #[test]
    fn block_mean_averages_and_drops_the_tail() {
        let s = Signals::new(vec!["a".into()], vec![vec![1.0, 3.0, 5.0, 7.0, 9.0]], 1000.0).unwrap();
        let d = s.block_mean(2).unwrap();
        assert_eq!(d.channel("a").unwrap(), &[2.0, 6.0]);
        assert_eq!(d.sample_rate_hz(), 500.0);
        assert_eq!(s.block_mean(1).unwrap(), s);
        assert!(s.block_mean(0).is_err());
    }

    #[test]
    fn fractional_block_mean_weights_samples_by_overlap() {
        // Ratio 2.5 over 1, 3, 5, 7, 9, 11 (hand): [0, 2.5) = 1 + 3 + 0.5·5 = 6.5 → 2.6;
        // [2.5, 5) = 0.5·5 + 7 + 9 = 18.5 → 7.4; the 1-sample tail is dropped.
        let s = Signals::new(vec!["a".into()], vec![vec![1.0, 3.0, 5.0, 7.0, 9.0, 11.0]], 250.0).unwrap();
        let d = s.fractional_block_mean(2.5).unwrap();
        let got = d.channel("a").unwrap();
        assert_eq!(got.len(), 2);
        assert!((got[0] - 2.6).abs() < 1e-12 && (got[1] - 7.4).abs() < 1e-12, "{got:?}");
        assert_eq!(d.sample_rate_hz(), 100.0);
        // A whole ratio gives the block mean.
        let b = s.fractional_block_mean(2.0).unwrap();
        assert_eq!(b.channel("a").unwrap(), s.block_mean(2).unwrap().channel("a").unwrap());
        assert!(s.fractional_block_mean(1.0).is_err());
        // Sample 2 (shared by both intervals) in a gap flags both outputs; sample 5 (tail) none.
        assert_eq!(fractional_gap_flags(&[false, false, true, false, false, false], 2.5), [true, true]);
        assert_eq!(fractional_gap_flags(&[false, false, false, false, true, false], 2.5), [false, true]);
    }

    #[test]
    fn frames_transpose() {
        let w = Window { index: 0, start: 0, data: vec![vec![1.0, 2.0], vec![3.0, 4.0]] };
        assert_eq!(w.frames(), vec![vec![1.0, 3.0], vec![2.0, 4.0]]);
    }

    #[test]
    fn derived_serde() {
        let d: DerivedChannel = serde_json::from_str(r#"{"kind":"axial_accel_rms","window_s":0.5}"#).unwrap();
        assert_eq!(d, DerivedChannel::AxialAccelRms { window_s: 0.5 });
    }

    #[test]
    fn gapped_cut_skips_windows_over_gaps_and_restarts_derived_channels() {
        let fs = 10.0;
        let s = ramp_signals(60, fs);
        let p = WindowParams::new()
            .length_s(1.0)
            .hop_s(0.5)
            .derived(vec![DerivedChannel::HookLoadDetrended { window_s: 0.3 }])
            .check()
            .unwrap();
        // No gaps: identical to the plain cut.
        let plain = p.cut(&s).unwrap();
        let g = p.cut_gapped(&s, &[false; 60]).unwrap();
        assert_eq!(g.skipped, 0);
        assert_eq!(g.set, plain);
        // Gap at samples 22..=24: grid windows start at 0,5,...,50 (11 windows); those
        // covering any of 22..24 start at 15 and 20 (15..25, 20..30). Hand count: 2 skipped.
        let mut gap = vec![false; 60];
        gap[22..25].fill(true);
        let g = p.cut_gapped(&s, &gap).unwrap();
        assert_eq!(g.skipped, 2);
        let idx: Vec<usize> = g.set.windows.iter().map(|w| w.index).collect();
        assert_eq!(idx, vec![0, 1, 2, 5, 6, 7, 8, 9, 10]);
        for w in &g.set.windows {
            assert!(!(w.start..w.start + 10).any(|k| gap[k]), "window {} overlaps the gap", w.index);
        }
        // After the gap the detrend history restarts at sample 25: window 5 starts at 25, so its
        // first derived value is x - x = 0 and its second is (x1 - x0)/2 = 0.5 (ramp of slope 1),
        // as in a run that starts at sample 25.
        let w5 = g.set.windows.iter().find(|w| w.index == 5).unwrap();
        assert_abs_diff_eq!(w5.data[5][0], 0.0, epsilon = 1e-9);
        assert_abs_diff_eq!(w5.data[5][1], 0.5, epsilon = 1e-9);
        assert!(p.cut_gapped(&s, &[false; 3]).is_err());
    }
}
