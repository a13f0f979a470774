//! Checked parameters for windowing and cross-validation (linfa style:
//! `XParams` is an unchecked consuming builder, `check()` yields `XValidParams`).

use serde::{Deserialize, Serialize};

use super::error::{FeatureError, Result};
use super::levels::LevelMode;
use super::window::{DerivedChannel, STANDARD_CHANNELS};

/// Converts a duration in seconds to a whole number of samples.
///
/// Rounding rule: nearest integer, ties away from zero (`f64::round`), so
/// 0.25 s at 10 Hz (2.5 samples) becomes 3 samples. Rounding (rather than
/// truncation) keeps `length_s = 0.3` at 10 Hz at 3 samples even though
/// `0.3 * 10.0 == 2.9999999999999996` in floating point.
pub fn seconds_to_samples(seconds: f64, sample_rate_hz: f64) -> usize {
    let n = (seconds * sample_rate_hz).round();
    if n.is_finite() && n > 0.0 { n as usize } else { 0 }
}

/// Checked windowing parameters. Build with [`WindowParams`] and `check()`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WindowValidParams {
    length_s: f64,
    hop_s: f64,
    channels: Vec<String>,
    derived: Vec<DerivedChannel>,
    #[serde(skip_serializing_if = "LevelMode::is_absolute")]
    levels: LevelMode,
}

impl Default for WindowValidParams {
    fn default() -> Self {
        Self {
            length_s: 2.0,
            hop_s: 1.0,
            channels: STANDARD_CHANNELS.iter().map(|s| s.to_string()).collect(),
            derived: Vec::new(),
            levels: LevelMode::Absolute,
        }
    }
}

impl WindowValidParams {
    /// Window length in seconds (default 2.0 s).
    pub fn length_s(&self) -> f64 {
        self.length_s
    }
    /// Hop between window starts in seconds (default 1.0 s, i.e. 50 % overlap).
    pub fn hop_s(&self) -> f64 {
        self.hop_s
    }
    /// Selected raw channels, in output order (default: the five standard surface channels).
    pub fn channels(&self) -> &[String] {
        &self.channels
    }
    /// Derived channels, appended after the raw channels in this order (default none).
    pub fn derived(&self) -> &[DerivedChannel] {
        &self.derived
    }
    /// Whether each window keeps its channels' levels (default [`LevelMode::Absolute`]).
    pub fn levels(&self) -> LevelMode {
        self.levels
    }
    /// Window length and hop in samples at `sample_rate_hz` (see [`seconds_to_samples`]).
    ///
    /// Fails if either rounds to zero samples, naming `length_s` or `hop_s`.
    pub fn samples(&self, sample_rate_hz: f64) -> Result<(usize, usize)> {
        let len = seconds_to_samples(self.length_s, sample_rate_hz);
        let hop = seconds_to_samples(self.hop_s, sample_rate_hz);
        if len == 0 {
            return Err(FeatureError::InvalidParam {
                param: "length_s",
                reason: format!("{} s at {sample_rate_hz} Hz rounds to 0 samples; increase length_s", self.length_s),
            });
        }
        if hop == 0 {
            return Err(FeatureError::InvalidParam {
                param: "hop_s",
                reason: format!("{} s at {sample_rate_hz} Hz rounds to 0 samples; increase hop_s", self.hop_s),
            });
        }
        Ok((len, hop))
    }
    /// Names of all output channels: raw selection then derived channels.
    pub fn output_channels(&self) -> Vec<String> {
        let mut names = self.channels.clone();
        names.extend(self.derived.iter().map(|d| d.name().to_string()));
        names
    }
}

/// Unchecked windowing parameters (serde, consuming builder).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(transparent)]
pub struct WindowParams(WindowValidParams);

impl WindowParams {
    /// Defaults: 2 s windows, 1 s hop, the five standard channels, no derived channels.
    pub fn new() -> Self {
        Self::default()
    }
    /// Sets the window length in seconds.
    pub fn length_s(mut self, v: f64) -> Self {
        self.0.length_s = v;
        self
    }
    /// Sets the hop in seconds.
    pub fn hop_s(mut self, v: f64) -> Self {
        self.0.hop_s = v;
        self
    }
    /// Sets the selected raw channels (by name, output order).
    pub fn channels<S: Into<String>>(mut self, names: impl IntoIterator<Item = S>) -> Self {
        self.0.channels = names.into_iter().map(Into::into).collect();
        self
    }
    /// Sets the derived channels.
    pub fn derived(mut self, derived: Vec<DerivedChannel>) -> Self {
        self.0.derived = derived;
        self
    }
    /// Sets whether windows keep their levels ([`LevelMode`]).
    pub fn levels(mut self, levels: LevelMode) -> Self {
        self.0.levels = levels;
        self
    }
    /// Validates each field and returns the checked parameters.
    pub fn check(self) -> Result<WindowValidParams> {
        let p = &self.0;
        if !(p.length_s.is_finite() && p.length_s > 0.0) {
            return Err(FeatureError::InvalidParam {
                param: "length_s",
                reason: format!("must be a positive number of seconds, got {}", p.length_s),
            });
        }
        if !(p.hop_s.is_finite() && p.hop_s > 0.0) {
            return Err(FeatureError::InvalidParam {
                param: "hop_s",
                reason: format!("must be a positive number of seconds, got {}", p.hop_s),
            });
        }
        if p.channels.is_empty() && p.derived.is_empty() {
            return Err(FeatureError::InvalidParam {
                param: "channels",
                reason: "no channels selected; list at least one channel or derived channel".into(),
            });
        }
        let names = p.output_channels();
        for (i, n) in names.iter().enumerate() {
            if names[..i].contains(n) {
                return Err(FeatureError::InvalidParam {
                    param: "channels",
                    reason: format!("channel `{n}` is selected twice; remove the duplicate"),
                });
            }
        }
        for d in &p.derived {
            d.check()?;
        }
        p.levels.check(&names)?;
        Ok(self.0)
    }
}

/// Checked cross-validation parameters. Build with [`FoldParams`] and `check()`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FoldValidParams {
    k: usize,
    seed: u64,
    allow_sparse_labels: bool,
}

impl Default for FoldValidParams {
    fn default() -> Self {
        Self { k: 5, seed: 0x5EED, allow_sparse_labels: false }
    }
}

impl FoldValidParams {
    /// Number of folds (default 5).
    pub fn k(&self) -> usize {
        self.k
    }
    /// Seed for tie-breaking shuffles (default `0x5EED`).
    pub fn seed(&self) -> u64 {
        self.seed
    }
    /// Accept labels present in fewer than `k` groups (default false: error).
    ///
    /// When true, such a label is simply absent from some test folds; its
    /// groups are still assigned greedily.
    pub fn allow_sparse_labels(&self) -> bool {
        self.allow_sparse_labels
    }
}

/// Unchecked cross-validation parameters (serde, consuming builder).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(transparent)]
pub struct FoldParams(FoldValidParams);

impl FoldParams {
    /// Defaults: k = 5, seed `0x5EED`, sparse labels rejected.
    pub fn new() -> Self {
        Self::default()
    }
    /// Sets the number of folds.
    pub fn k(mut self, k: usize) -> Self {
        self.0.k = k;
        self
    }
    /// Sets the seed.
    pub fn seed(mut self, seed: u64) -> Self {
        self.0.seed = seed;
        self
    }
    /// Allows labels with fewer groups than folds.
    pub fn allow_sparse_labels(mut self, allow: bool) -> Self {
        self.0.allow_sparse_labels = allow;
        self
    }
    /// Validates each field and returns the checked parameters.
    pub fn check(self) -> Result<FoldValidParams> {
        if self.0.k < 2 {
            return Err(FeatureError::InvalidParam {
                param: "k",
                reason: format!("cross-validation needs at least 2 folds, got {}", self.0.k),
            });
        }
        Ok(self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounding_rule() {
        assert_eq!(seconds_to_samples(0.25, 10.0), 3);
        assert_eq!(seconds_to_samples(0.3, 10.0), 3);
        assert_eq!(seconds_to_samples(0.04, 10.0), 0);
        assert_eq!(seconds_to_samples(-1.0, 10.0), 0);
    }

    #[test]
    fn invalid_length_s() {
        let e = WindowParams::new().length_s(0.0).check().unwrap_err();
        assert!(matches!(e, FeatureError::InvalidParam { param: "length_s", .. }));
        let e = WindowParams::new().length_s(f64::NAN).check().unwrap_err();
        assert!(matches!(e, FeatureError::InvalidParam { param: "length_s", .. }));
    }

    #[test]
    fn invalid_hop_s() {
        let e = WindowParams::new().hop_s(-1.0).check().unwrap_err();
        assert!(matches!(e, FeatureError::InvalidParam { param: "hop_s", .. }));
    }

    #[test]
    fn invalid_channels() {
        let e = WindowParams::new().channels(Vec::<String>::new()).check().unwrap_err();
        assert!(matches!(e, FeatureError::InvalidParam { param: "channels", .. }));
        let e = WindowParams::new().channels(["a", "a"]).check().unwrap_err();
        assert!(e.to_string().contains("twice"));
    }

    #[test]
    fn rounds_to_zero_samples_names_param() {
        let p = WindowParams::new().length_s(0.001).check().unwrap();
        let e = p.samples(100.0).unwrap_err();
        assert!(e.to_string().contains("length_s"));
    }

    #[test]
    fn invalid_k() {
        let e = FoldParams::new().k(1).check().unwrap_err();
        assert!(matches!(e, FeatureError::InvalidParam { param: "k", .. }));
    }

    #[test]
    fn serde_defaults_and_unknown_fields() {
        let p: WindowParams = serde_json::from_str(r#"{"length_s": 4.0}"#).unwrap();
        let v = p.check().unwrap();
        assert_eq!(v.length_s(), 4.0);
        assert_eq!(v.hop_s(), 1.0);
        assert!(serde_json::from_str::<WindowParams>(r#"{"lenght_s": 4.0}"#).is_err());
        let f: FoldParams = serde_json::from_str(r#"{"k": 3}"#).unwrap();
        assert_eq!(f.check().unwrap().k(), 3);
    }
}
