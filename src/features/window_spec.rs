//! The window contract: how the training windows were cut, stated once.
//!
//! The features stage computes a [`WindowSpec`] from its checked parameters and the rate it cut
//! the runs at, and records it in the manifest of every dataset it writes (`windows`,
//! `scalers`). Every reader of those datasets (train, evaluate, classify) takes the contract from
//! there instead of re-reading the features configuration or inferring it from the data.

use serde::{Deserialize, Serialize};

use super::error::{FeatureError, Result};
use super::levels::LevelMode;
use super::noise::NoiseSpec;
use super::params::{WindowParams, WindowValidParams};
use super::window::DerivedChannel;

/// Integer block-averaging factor from `input_hz` down to `target_hz`; an error unless it divides
/// exactly (to within 1e-6 of the factor).
///
/// ```
/// use drilltwin::features::decimation_factor;
/// assert_eq!(decimation_factor(1000.0, 100.0).unwrap(), 10);
/// assert!(decimation_factor(1000.0, 300.0).is_err());
/// ```
pub fn decimation_factor(input_hz: f64, target_hz: f64) -> std::result::Result<usize, String> {
    if !(target_hz.is_finite() && target_hz > 0.0) {
        return Err(format!("must be a positive rate in Hz, got {target_hz}"));
    }
    let ratio = input_hz / target_hz;
    let factor = ratio.round();
    if factor < 1.0 || (ratio - factor).abs() > 1e-6 * factor {
        return Err(format!(
            "{target_hz} Hz does not divide the recorded rate {input_hz} Hz (need {input_hz}/k for an integer k >= 1)"
        ));
    }
    Ok(factor as usize)
}

/// How the training windows were cut: rate, length and hop, channels, and the noise and fault
/// levels they were written at. Serialised as the `window_spec` field of the manifests of
/// `windows` and `scalers` (docs/stages/ml.md, "The window contract").
///
/// Build it with [`WindowSpec::new`]; a deserialised one is checked with [`WindowSpec::check`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WindowSpec {
    /// Rate the windows were cut at, Hz (after block-averaging, if any).
    sample_rate_hz: f64,
    /// True if the features stage block-averaged faster signals down to `sample_rate_hz` (its
    /// `sample_rate_hz` key was set); a recording faster than that rate is then block-averaged the
    /// same way before windowing. False: the windows are at the recorded rate of the runs.
    block_averaged: bool,
    /// Rate of the training runs before block-averaging, Hz, when they shared one (absent in
    /// contracts written before it was recorded, and without block averaging). A derived channel
    /// computed at that rate ([`DerivedChannel::before_resampling`]) covers the band up to half
    /// of it, so only a recording at this rate or faster can reproduce it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    source_rate_hz: Option<f64>,
    /// Window length, s.
    length_s: f64,
    /// Hop between window starts, s.
    hop_s: f64,
    /// Window length, samples at `sample_rate_hz`.
    length: usize,
    /// Hop, samples at `sample_rate_hz`.
    hop: usize,
    /// Selected raw channels, in output order.
    channels: Vec<String>,
    /// Derived channels, appended after `channels` in this order.
    derived: Vec<DerivedChannel>,
    /// Whether each window kept its channels' levels (absent: absolute, as before the mode existed).
    #[serde(default, skip_serializing_if = "LevelMode::is_absolute")]
    levels: LevelMode,
    /// Output channel order: `channels`, then the derived channels' names (the `D` of a frame).
    output_channels: Vec<String>,
    /// Noise levels the windows were written at (trained and tested on), in configured order.
    noise: Vec<NoiseSpec>,
    /// Sensor-fault levels (tested only), in configured order.
    faults: Vec<NoiseSpec>,
}

impl WindowSpec {
    /// The contract of windows cut with `window` at `sample_rate_hz`. `block_averaged` says whether
    /// the rate is a configured resampling target; `noise` and `faults` are the levels written.
    ///
    /// Errors if the length or hop rounds to zero samples at that rate.
    pub fn new(
        window: &WindowValidParams,
        sample_rate_hz: f64,
        block_averaged: bool,
        noise: Vec<NoiseSpec>,
        faults: Vec<NoiseSpec>,
    ) -> Result<Self> {
        let (length, hop) = window.samples(sample_rate_hz)?;
        Ok(Self {
            sample_rate_hz,
            block_averaged,
            source_rate_hz: None,
            length_s: window.length_s(),
            hop_s: window.hop_s(),
            length,
            hop,
            channels: window.channels().to_vec(),
            derived: window.derived().to_vec(),
            levels: window.levels(),
            output_channels: window.output_channels(),
            noise,
            faults,
        })
    }

    /// The same contract with the training runs' rate before block-averaging (see
    /// [`source_rate_hz`](Self::source_rate_hz)); `None` when they did not share one.
    pub fn with_source_rate_hz(mut self, source_rate_hz: Option<f64>) -> Self {
        self.source_rate_hz = source_rate_hz;
        self
    }

    /// Checks that a deserialised spec is consistent: valid windowing parameters, `length`/`hop`
    /// equal to the seconds at `sample_rate_hz`, and `output_channels` equal to `channels` then
    /// the derived names. Returns the windowing parameters.
    pub fn check(&self) -> Result<WindowValidParams> {
        let window = self.window()?;
        if !(self.sample_rate_hz.is_finite() && self.sample_rate_hz > 0.0) {
            return Err(FeatureError::InvalidParam {
                param: "sample_rate_hz",
                reason: format!("must be a positive rate in Hz, got {}", self.sample_rate_hz),
            });
        }
        if let Some(r) = self.source_rate_hz
            && !(r.is_finite() && r >= self.sample_rate_hz * (1.0 - 1e-9))
        {
            return Err(FeatureError::InvalidParam {
                param: "source_rate_hz",
                reason: format!("must be a rate of at least the windows' {} Hz, got {r}", self.sample_rate_hz),
            });
        }
        let samples = window.samples(self.sample_rate_hz)?;
        if samples != (self.length, self.hop) {
            return Err(FeatureError::InvalidParam {
                param: "length",
                reason: format!(
                    "length/hop of {}/{} samples do not match {} s/{} s at {} Hz ({}/{} samples)",
                    self.length, self.hop, self.length_s, self.hop_s, self.sample_rate_hz, samples.0, samples.1
                ),
            });
        }
        if window.output_channels() != self.output_channels {
            return Err(FeatureError::InvalidParam {
                param: "output_channels",
                reason: format!(
                    "{:?} is not the channels followed by the derived channels ({:?})",
                    self.output_channels,
                    window.output_channels()
                ),
            });
        }
        Ok(window)
    }

    /// The windowing parameters (checked) that cut these windows.
    pub fn window(&self) -> Result<WindowValidParams> {
        WindowParams::new()
            .length_s(self.length_s)
            .hop_s(self.hop_s)
            .channels(self.channels.clone())
            .derived(self.derived.clone())
            .levels(self.levels)
            .check()
    }

    /// The contract of the same windows with only `channels` (window channel names, any order):
    /// the raw channels and derived channels among them, in this contract's order. Every step up
    /// to the scaler works channel by channel, so windows cut under the restricted contract are
    /// the rows of this contract's windows for those channels (a channel set's view).
    ///
    /// Errors if a name is not one of [`output_channels`](Self::output_channels) or if the
    /// levels mode cannot make the subset level-free.
    pub fn restrict(&self, channels: &[String]) -> Result<WindowSpec> {
        if let Some(c) = channels.iter().find(|c| !self.output_channels.contains(c)) {
            return Err(FeatureError::UnknownChannel { channel: c.clone(), available: self.output_channels.clone() });
        }
        let keep = |c: &String| channels.contains(c);
        let output_channels: Vec<String> = self.output_channels.iter().filter(|c| keep(c)).cloned().collect();
        self.levels.check(&output_channels)?;
        Ok(WindowSpec {
            channels: self.channels.iter().filter(|c| keep(c)).cloned().collect(),
            derived: self.derived.iter().filter(|d| channels.iter().any(|c| c == d.name())).cloned().collect(),
            output_channels,
            ..self.clone()
        })
    }

    /// Rate the windows were cut at, Hz.
    pub fn sample_rate_hz(&self) -> f64 {
        self.sample_rate_hz
    }
    /// Rate of the training runs before block-averaging, Hz (`None`: not recorded, or the runs had
    /// several).
    pub fn source_rate_hz(&self) -> Option<f64> {
        self.source_rate_hz
    }
    /// The derived channels computed at the runs' own rate, before block-averaging
    /// ([`DerivedChannel::before_resampling`]): what ties the contract to
    /// [`source_rate_hz`](Self::source_rate_hz).
    pub fn source_rate_channels(&self) -> Vec<&'static str> {
        self.derived.iter().filter(|d| d.before_resampling()).map(DerivedChannel::name).collect()
    }
    /// Whether faster signals were block-averaged down to [`sample_rate_hz`](Self::sample_rate_hz).
    pub fn block_averaged(&self) -> bool {
        self.block_averaged
    }
    /// Window length, s.
    pub fn length_s(&self) -> f64 {
        self.length_s
    }
    /// Hop, s.
    pub fn hop_s(&self) -> f64 {
        self.hop_s
    }
    /// Window length, samples.
    pub fn length(&self) -> usize {
        self.length
    }
    /// Hop, samples.
    pub fn hop(&self) -> usize {
        self.hop
    }
    /// Selected raw channels.
    pub fn channels(&self) -> &[String] {
        &self.channels
    }
    /// Derived channels.
    pub fn derived(&self) -> &[DerivedChannel] {
        &self.derived
    }
    /// Whether the windows kept their channels' levels.
    pub fn levels(&self) -> LevelMode {
        self.levels
    }
    /// Output channel order (the frame layout of windows, scalers and models).
    pub fn output_channels(&self) -> &[String] {
        &self.output_channels
    }
    /// Raw input channels the windows need: the selected channels, then the sources of derived
    /// channels not already selected, each once.
    pub fn input_channels(&self) -> Vec<String> {
        let mut v: Vec<String> = Vec::new();
        for n in self.channels.iter().map(String::as_str).chain(self.derived.iter().map(|d| d.source())) {
            if !v.iter().any(|c| c == n) {
                v.push(n.to_string());
            }
        }
        v
    }
    /// Noise levels (trained and tested on).
    pub fn noise(&self) -> &[NoiseSpec] {
        &self.noise
    }
    /// Sensor-fault levels (tested only).
    pub fn faults(&self) -> &[NoiseSpec] {
        &self.faults
    }
    /// Level names in configured order: noise levels, then faults (the `noise` partition values
    /// of `windows`).
    pub fn level_names(&self) -> Vec<String> {
        self.noise.iter().chain(&self.faults).map(NoiseSpec::level_name).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::{AXIAL_ACCEL, ROTARY_SPEED};

    fn spec() -> WindowSpec {
        let w = WindowParams::new()
            .length_s(2.0)
            .hop_s(0.5)
            .channels([ROTARY_SPEED])
            .derived(vec![DerivedChannel::RotarySpeedDerivative, DerivedChannel::AxialAccelRms { window_s: 0.1 }])
            .check()
            .unwrap();
        WindowSpec::new(&w, 100.0, true, vec![NoiseSpec::None], vec![]).unwrap()
    }

    #[test]
    fn samples_and_channels_are_stated() {
        let s = spec();
        // 2 s and 0.5 s at 100 Hz.
        assert_eq!((s.length(), s.hop()), (200, 50));
        assert_eq!(s.output_channels(), ["rotary_speed_rad_s", "rotary_speed_deriv_rad_s2", "axial_accel_rms_m_s2"]);
        // Rotary speed is selected and is the derivative's source: listed once; then the RMS's source.
        assert_eq!(s.input_channels(), [ROTARY_SPEED, AXIAL_ACCEL]);
        assert_eq!(s.level_names(), ["none"]);
        assert_eq!(s.check().unwrap(), s.window().unwrap());
    }

    #[test]
    fn serde_round_trip_and_inconsistent_spec_rejected() {
        let s = spec();
        let json = serde_json::to_value(&s).unwrap();
        let back: WindowSpec = serde_json::from_value(json.clone()).unwrap();
        assert_eq!(back, s);
        let mut bad = json.clone();
        bad["length"] = 199.into();
        let e = serde_json::from_value::<WindowSpec>(bad).unwrap().check().unwrap_err();
        assert!(e.to_string().contains("199/50 samples"), "{e}");
        let mut bad = json;
        bad["output_channels"] = serde_json::json!(["rotary_speed_rad_s"]);
        assert!(serde_json::from_value::<WindowSpec>(bad).unwrap().check().is_err());
    }

    #[test]
    fn a_restricted_contract_keeps_the_chosen_channels_in_order() {
        let s = spec();
        let r = s.restrict(&["axial_accel_rms_m_s2".into(), "rotary_speed_rad_s".into()]).unwrap();
        assert_eq!(r.output_channels(), ["rotary_speed_rad_s", "axial_accel_rms_m_s2"]);
        assert_eq!(r.channels(), [ROTARY_SPEED]);
        assert_eq!(r.derived(), [DerivedChannel::AxialAccelRms { window_s: 0.1 }]);
        assert_eq!(r.input_channels(), [ROTARY_SPEED, AXIAL_ACCEL]);
        assert_eq!((r.length(), r.hop(), r.sample_rate_hz()), (200, 50, 100.0));
        assert_eq!(r.check().unwrap().output_channels(), r.output_channels());
        // Only the RMS: its source is an input but not an output.
        let r = s.restrict(&["axial_accel_rms_m_s2".into()]).unwrap();
        assert_eq!((r.channels().len(), r.input_channels()), (0, vec![AXIAL_ACCEL.to_string()]));
        assert!(s.restrict(&["hook_load_n".into()]).unwrap_err().to_string().contains("unknown channel `hook_load_n`"));
    }

    #[test]
    fn decimation_factor_must_divide_the_rate() {
        assert_eq!(decimation_factor(1000.0, 100.0).unwrap(), 10);
        assert_eq!(decimation_factor(1000.0, 1000.0).unwrap(), 1);
        assert!(decimation_factor(1000.0, 300.0).unwrap_err().contains("does not divide"));
        assert!(decimation_factor(100.0, 1000.0).is_err());
        assert!(decimation_factor(1000.0, 0.0).is_err());
    }
}
