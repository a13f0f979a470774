//! Classifying one field recording with the trained windows, scaler and label models.
//!
//! A recording's surface series is checked for a uniform time step, block-averaged down to the
//! training rate if it is faster (as the features stage did in training), cut into the training
//! windows on a regular grid, skipping every window that overlaps a gap (a recorded gap, or a
//! null or non-finite sample of a needed channel), z-scored and scored by the per-label models
//! with their calibrated `unknown` thresholds. Nothing here knows files or datasets: the caller
//! hands in the series and gets a [`RecordingOutcome`].

use std::collections::BTreeMap;

use rayon::prelude::*;

use super::error::{FeatureError, Result};
use super::params::{WindowValidParams, seconds_to_samples};
use super::scaler::StandardScaler;
use super::window::fractional_gap_flags;
use super::window::{HOOK_LOAD, ROTARY_SPEED, Signals, Window};
use super::window_spec::{WindowSpec, decimation_factor};
use crate::hmm::{Classification, GmmHmmClassifier, Sequence};

/// The `status` of a recording's classification (the values of the `status` column of
/// `recording_classification`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RecordingStatus {
    /// At least one window was classified.
    Ok,
    /// Too short or too gappy for a single window (not a failure).
    NoWindows,
    /// Could not be classified (a needed channel missing, a rate other than training's, ...).
    Failed,
    /// Not classified because ingest produced no surface rows for it (set by the caller).
    NotIngested,
    /// The same content as an earlier path, which was classified (set by the caller).
    Duplicate,
}

impl RecordingStatus {
    /// Every status, in the order of the column's documentation.
    pub const ALL: [RecordingStatus; 5] = [Self::Ok, Self::NoWindows, Self::Failed, Self::NotIngested, Self::Duplicate];

    /// The value of the `status` column.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Ok => "ok",
            Self::NoWindows => "no_windows",
            Self::Failed => "failed",
            Self::NotIngested => "not_ingested",
            Self::Duplicate => "duplicate",
        }
    }
}

impl std::fmt::Display for RecordingStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for RecordingStatus {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        Self::ALL.into_iter().find(|v| v.as_str() == s).ok_or_else(|| {
            let known: Vec<&str> = Self::ALL.iter().map(|v| v.as_str()).collect();
            format!("unknown classification status `{s}`; expected one of {known:?}")
        })
    }
}

/// A recording's surface samples: times, raw channel columns with missing values, gap flags.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SurfaceSeries {
    /// Sample times, s, increasing with a uniform step.
    pub t_s: Vec<f64>,
    /// Raw channels by name, one value per time (`None`: not recorded at that time).
    pub channels: BTreeMap<String, Vec<Option<f64>>>,
    /// One flag per time: inside a recorded gap.
    pub in_gap: Vec<bool>,
}

/// One classified window of a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct ScoredWindow {
    /// Index on the recording's regular window grid (windows skipped over gaps leave holes).
    pub index: usize,
    /// Time of the first sample, s (the series' clock).
    pub t_start_s: f64,
    /// `t_start_s` + length samples / rate, s.
    pub t_end_s: f64,
    /// Time the window stands for in damage sums: the hop, s.
    pub weight_s: f64,
    /// The models' verdict.
    pub classification: Classification,
    /// Mean of the recording's rotary speed (`rotary_speed_rad_s`) over the window (rad/s); `None` when the channel
    /// has no sample there. With the hook load, the window's operating point.
    pub rotary_speed_mean_rad_s: Option<f64>,
    /// Mean of the recording's hook load (`hook_load_n`) over the window (N); `None` without a sample.
    pub hook_load_mean_n: Option<f64>,
}

/// Mean of the finite samples of `channel` with `t_start_s <= t_s < t_end_s`; `None` when the
/// series has no such sample (or no such channel).
pub fn window_channel_mean(s: &SurfaceSeries, channel: &str, t_start_s: f64, t_end_s: f64) -> Option<f64> {
    let col = s.channels.get(channel)?;
    let (a, b) = (s.t_s.partition_point(|&t| t < t_start_s), s.t_s.partition_point(|&t| t < t_end_s));
    let (sum, n) = col[a..b].iter().flatten().filter(|v| v.is_finite()).fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| sum / n as f64)
}

/// What classifying one recording gave.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingOutcome {
    /// Overall status.
    pub status: RecordingStatus,
    /// Why the recording was not (fully) classified.
    pub error: Option<String>,
    /// Rate the windows were cut at (after block-averaging), Hz; the recorded rate if it failed
    /// before resampling; `None` if no rate could be measured.
    pub sample_rate_hz: Option<f64>,
    /// Grid windows skipped because they overlap a gap.
    pub skipped: usize,
    /// The classified windows, in grid order.
    pub windows: Vec<ScoredWindow>,
    /// The channel set that classified the windows (set by [`crate::features::ChannelSetClassifier`];
    /// `None` when no set was chosen).
    pub channel_set: Option<String>,
}

impl RecordingOutcome {
    /// An outcome without windows.
    pub fn without_windows(status: RecordingStatus, error: String, sample_rate_hz: Option<f64>) -> Self {
        Self { status, error: Some(error), sample_rate_hz, skipped: 0, windows: Vec::new(), channel_set: None }
    }

    fn failed(error: String, sample_rate_hz: Option<f64>) -> Self {
        Self::without_windows(RecordingStatus::Failed, error, sample_rate_hz)
    }

    /// Windows classified `unknown`.
    pub fn unknown_windows(&self) -> usize {
        self.windows.iter().filter(|w| w.classification.label.is_none()).count()
    }

    /// Sum of the windows' weights, s.
    pub fn classified_s(&self) -> f64 {
        self.windows.iter().map(|w| w.weight_s).sum()
    }

    /// The most frequent decided label among `n_labels` labels: `Some(Some(i))` for label `i`,
    /// `Some(None)` for `unknown`, `None` without windows. Ties go to the lower label index, and
    /// every label before `unknown`.
    pub fn dominant_label(&self, n_labels: usize) -> Option<Option<usize>> {
        let mut counts = vec![0usize; n_labels + 1];
        for w in &self.windows {
            counts[w.classification.label.unwrap_or(n_labels)] += 1;
        }
        let best =
            (0..counts.len()).filter(|&i| counts[i] > 0).max_by(|&a, &b| counts[a].cmp(&counts[b]).then(b.cmp(&a)))?;
        Some((best < n_labels).then_some(best))
    }
}

/// How a recording's samples reach the models' rate.
#[derive(Debug, Clone, Copy)]
enum Resampling {
    /// Block means of a whole number of samples (1: none), as the features stage resampled.
    Block(usize),
    /// The same boxcar over a fractional number of samples.
    Fractional(f64),
}

/// Mean sample rate of a surface series, Hz: `(n − 1) / duration`; `None` with fewer than 2
/// samples or a duration that is not positive. (Whether the step is uniform is
/// [`RecordingClassifier::classify`]'s check.)
pub fn surface_rate_hz(s: &SurfaceSeries) -> Option<f64> {
    let n = s.t_s.len();
    let duration = s.t_s.last()? - s.t_s.first()?;
    (n >= 2 && duration.is_finite() && duration > 0.0).then(|| (n - 1) as f64 / duration)
}

/// Block means of a whole number of samples from `from_hz` to `to_hz` where it divides, else the
/// fractional boxcar.
fn block_or_fractional(from_hz: f64, to_hz: f64) -> Resampling {
    match decimation_factor(from_hz, to_hz) {
        Ok(f) => Resampling::Block(f),
        Err(_) => Resampling::Fractional(from_hz / to_hz),
    }
}

/// Why a recording without some of the models' channels is not classified, naming every one.
fn missing_channels_message(missing: &[&String]) -> String {
    let names: Vec<String> = missing.iter().map(|c| format!("`{c}`")).collect();
    match names.as_slice() {
        [one] => format!("channel {one} is missing (null in every row); the models need it"),
        many => format!("channels {} are missing (null in every row); the models need them", many.join(", ")),
    }
}

/// The trained window contract, scaler and label models, ready to classify recordings.
#[derive(Debug, Clone)]
pub struct RecordingClassifier {
    spec: WindowSpec,
    window: WindowValidParams,
    scaler: StandardScaler,
    classifier: GmmHmmClassifier<String>,
}

impl RecordingClassifier {
    /// Bundles the contract with the scaler and classifier trained under it. Errors if the spec is
    /// inconsistent or the scaler's channels are not the spec's output channels.
    pub fn new(spec: WindowSpec, scaler: StandardScaler, classifier: GmmHmmClassifier<String>) -> Result<Self> {
        let window = spec.check()?;
        let names: Vec<&str> = scaler.rows().iter().map(|r| r.channel.as_str()).collect();
        if names != spec.output_channels().iter().map(String::as_str).collect::<Vec<_>>() {
            return Err(FeatureError::InvalidParam {
                param: "scaler",
                reason: format!(
                    "scaler channels {names:?} differ from the window channels {:?}",
                    spec.output_channels()
                ),
            });
        }
        Ok(Self { spec, window, scaler, classifier })
    }

    /// The window contract.
    pub fn spec(&self) -> &WindowSpec {
        &self.spec
    }

    /// The label models.
    pub fn classifier(&self) -> &GmmHmmClassifier<String> {
        &self.classifier
    }

    /// The z-score scaler of the window channels.
    pub fn scaler(&self) -> &StandardScaler {
        &self.scaler
    }

    /// Classifies one recording. Never fails: what goes wrong is the outcome's status and error.
    /// The needed channels are [`WindowSpec::input_channels`]; a channel absent from the series or
    /// null in every row fails the recording.
    pub fn classify(&self, s: &SurfaceSeries) -> RecordingOutcome {
        let n = s.t_s.len();
        if n < 2 {
            return RecordingOutcome::without_windows(
                RecordingStatus::NoWindows,
                "fewer than 2 surface samples".into(),
                None,
            );
        }
        if s.in_gap.len() != n || s.channels.values().any(|c| c.len() != n) {
            return RecordingOutcome::failed(
                format!("surface series: {n} times but gap flags or a channel of another length"),
                None,
            );
        }
        let duration = s.t_s[n - 1] - s.t_s[0];
        if !(duration.is_finite() && duration > 0.0) {
            return RecordingOutcome::failed("t_s does not increase".into(), None);
        }
        let dt_in = duration / (n - 1) as f64;
        let rate_in = 1.0 / dt_in;
        if let Some(i) = (1..n).find(|&i| ((s.t_s[i] - s.t_s[i - 1]) - dt_in).abs() > 1e-3 * dt_in) {
            return RecordingOutcome::failed(
                format!("t_s is not uniform at row {i} (step {} s, expected {dt_in} s)", s.t_s[i] - s.t_s[i - 1]),
                Some(rate_in),
            );
        }
        if let Some(reason) = self.rate_refusal(rate_in) {
            return RecordingOutcome::failed(reason, Some(rate_in));
        }
        // A channel computed at the training runs' own rate (the full-band axial RMS) must see the
        // band it saw there: a faster recording is first block-averaged to that rate, as the
        // features stage would have averaged a faster run. The other channels get the same
        // boxcar either way.
        let pre = match self.spec.source_rate_hz() {
            Some(src) if !self.spec.source_rate_channels().is_empty() && rate_in > src * (1.0 + 1e-6) => {
                Some(block_or_fractional(rate_in, src))
            }
            _ => None,
        };
        let dt_src = match pre {
            Some(Resampling::Block(f)) => dt_in * f as f64,
            Some(Resampling::Fractional(r)) => dt_in * r,
            None => dt_in,
        };
        // Resample exactly as the features stage did in training (block averages of `factor`
        // samples); a rate that is no whole multiple of the training rate gets the same boxcar
        // with fractional sample weights.
        let target = self.spec.sample_rate_hz();
        let resampling = if self.spec.block_averaged() && 1.0 / dt_src > target * (1.0 + 1e-6) {
            block_or_fractional(1.0 / dt_src, target)
        } else {
            Resampling::Block(1)
        };
        let dt = match resampling {
            Resampling::Block(f) => dt_src * f as f64,
            Resampling::Fractional(r) => dt_src * r,
        };
        let rate = 1.0 / dt;
        let length_s = self.spec.length_s();
        let length = seconds_to_samples(length_s, rate);
        if length != self.spec.length() {
            return RecordingOutcome::failed(
                format!(
                    "recording_surface is at {rate:.6} Hz, so a {length_s} s window has {length} samples, but the \
                     models were trained on {} samples per window (about {:.6} Hz); set the mapping's \
                     alignment.rate_hz to the training rate",
                    self.spec.length(),
                    self.spec.length() as f64 / length_s
                ),
                Some(rate),
            );
        }
        // A channel null outside a recorded gap (e.g. missing from the file) also makes its samples unusable.
        let needed = self.spec.input_channels();
        let present = |c: &String| s.channels.get(c).filter(|col| col.iter().any(Option::is_some));
        let missing: Vec<&String> = needed.iter().filter(|c| present(c).is_none()).collect();
        if !missing.is_empty() {
            return RecordingOutcome::failed(missing_channels_message(&missing), Some(rate));
        }
        let mut in_gap = s.in_gap.clone();
        let mut data = Vec::with_capacity(needed.len());
        for c in &needed {
            let col = present(c).expect("checked above");
            for (g, v) in in_gap.iter_mut().zip(col) {
                *g |= v.is_none_or(|x| !x.is_finite());
            }
            data.push(col.iter().map(|v| v.filter(|x| x.is_finite()).unwrap_or(0.0)).collect::<Vec<f64>>());
        }
        let signals = match Signals::new(needed, data, rate_in) {
            Ok(s) => s,
            Err(e) => return RecordingOutcome::failed(e.to_string(), Some(rate)),
        };
        let signals = match pre {
            None => Ok(signals),
            Some(Resampling::Block(factor)) => {
                let r = signals.block_mean(factor);
                in_gap = in_gap.chunks_exact(factor).map(|c| c.iter().any(|g| *g)).collect();
                r
            }
            Some(Resampling::Fractional(ratio)) => {
                let r = signals.fractional_block_mean(ratio);
                in_gap = fractional_gap_flags(&in_gap, ratio);
                r
            }
        };
        let signals = match signals {
            Ok(s) => s,
            Err(e) => return RecordingOutcome::failed(e.to_string(), Some(rate)),
        };
        let resampled = match resampling {
            Resampling::Block(1) => Ok(signals),
            Resampling::Block(factor) => {
                let r = self.window.resample(signals, factor, Some(&in_gap));
                // A block touching a gap sample is a gap sample at the resampled rate.
                in_gap = in_gap.chunks_exact(factor).map(|c| c.iter().any(|g| *g)).collect();
                r
            }
            Resampling::Fractional(ratio) => {
                let r = self.window.resample_fractional(signals, ratio, Some(&in_gap));
                in_gap = fractional_gap_flags(&in_gap, ratio);
                r
            }
        };
        let signals = match resampled {
            Ok(s) => s,
            Err(e) => return RecordingOutcome::failed(e.to_string(), Some(rate)),
        };
        let cut = match self.window.cut_gapped(&signals, &in_gap) {
            Ok(c) => c,
            Err(e) => return RecordingOutcome::failed(e.to_string(), Some(rate)),
        };
        let hop_s = cut.set.hop as f64 * dt;
        let scored: std::result::Result<Vec<ScoredWindow>, String> = cut
            .set
            .windows
            .par_iter()
            .map(|w| {
                let classification = self.score(w)?;
                let t_start_s = match (pre, resampling) {
                    (None, Resampling::Block(factor)) => s.t_s[w.start * factor],
                    _ => s.t_s[0] + w.start as f64 * dt,
                };
                let t_end_s = t_start_s + w.len() as f64 * dt;
                Ok(ScoredWindow {
                    index: w.index,
                    t_start_s,
                    t_end_s,
                    weight_s: hop_s,
                    classification,
                    rotary_speed_mean_rad_s: window_channel_mean(s, ROTARY_SPEED, t_start_s, t_end_s),
                    hook_load_mean_n: window_channel_mean(s, HOOK_LOAD, t_start_s, t_end_s),
                })
            })
            .collect();
        match scored {
            Err(e) => RecordingOutcome::failed(e, Some(rate)),
            Ok(windows) if windows.is_empty() => RecordingOutcome {
                status: RecordingStatus::NoWindows,
                error: Some(format!("no gap-free stretch of {length_s} s ({} windows skipped over gaps)", cut.skipped)),
                sample_rate_hz: Some(rate),
                skipped: cut.skipped,
                windows,
                channel_set: None,
            },
            Ok(windows) => RecordingOutcome {
                status: RecordingStatus::Ok,
                error: None,
                sample_rate_hz: Some(rate),
                skipped: cut.skipped,
                windows,
                channel_set: None,
            },
        }
    }

    /// Why a recording at `rate_hz` cannot give this contract's windows, if it cannot: slower than
    /// the block-averaged windows (it cannot supply their samples, and interpolating them would
    /// invent content the models were trained to see), or slower than the training runs' own rate
    /// when a channel is computed at that rate (its band would stop short of the one trained on).
    pub fn rate_refusal(&self, rate_hz: f64) -> Option<String> {
        let target = self.spec.sample_rate_hz();
        if self.spec.block_averaged() && rate_hz < target * (1.0 - 1e-6) {
            return Some(format!(
                "recording_surface is at {rate_hz:.6} Hz, below the models' {target} Hz: a {} s window needs {} \
                 samples at {target} Hz and the recording cannot supply them; record (or align, the mapping's \
                 alignment.rate_hz) at {target} Hz or faster, or train at or below {rate_hz:.6} Hz",
                self.spec.length_s(),
                self.spec.length()
            ));
        }
        let src = self.spec.source_rate_hz()?;
        let channels = self.spec.source_rate_channels();
        if channels.is_empty() || rate_hz >= src * (1.0 - 1e-6) {
            return None;
        }
        let names: Vec<String> = channels.iter().map(|c| format!("`{c}`")).collect();
        Some(format!(
            "recording_surface is at {rate_hz:.6} Hz, below the training runs' {src} Hz at which {} {} computed \
             before block-averaging (a band up to {} Hz; this recording's stops at {:.6} Hz); record (or align, \
             the mapping's alignment.rate_hz) at {src} Hz or faster, or classify with a channel set without {}",
            names.join(", "),
            if names.len() == 1 { "is" } else { "are" },
            src / 2.0,
            rate_hz / 2.0,
            if names.len() == 1 { "it" } else { "them" },
        ))
    }

    /// Z-scores one raw window and classifies it.
    fn score(&self, w: &Window) -> std::result::Result<Classification, String> {
        let mut w = w.clone();
        self.window.levels().apply(self.spec.output_channels(), &mut w.data);
        self.scaler.transform(&mut w).map_err(|e| e.to_string())?;
        let d = w.n_channels();
        let mut frames = vec![0.0; w.len() * d];
        for (c, row) in w.data.iter().enumerate() {
            for (k, v) in row.iter().enumerate() {
                frames[k * d + c] = *v;
            }
        }
        let seq = Sequence::new(&frames, d).map_err(|e| e.to_string())?;
        self.classifier.classify(&seq).map_err(|e| format!("window {}: {e}", w.index))
    }
}

/// Test fixture, shared with the channel-set tests: axial acceleration and its full-band RMS over
/// 0.1 s, 1 s windows with a 0.5 s hop at 10 Hz cut from runs at 40 Hz, an identity scaler, labels
/// `low` = N(0, 1)² and `high` = N(10, 1)².
#[cfg(test)]
pub(crate) fn full_band_rms_classifier() -> RecordingClassifier {
    use super::scaler::ScalerRow;
    use super::window::{AXIAL_ACCEL, AXIAL_ACCEL_RMS, DerivedChannel};
    use super::{NoiseSpec, WindowParams};
    let w = WindowParams::new()
        .length_s(1.0)
        .hop_s(0.5)
        .channels([AXIAL_ACCEL])
        .derived(vec![DerivedChannel::AxialAccelRms { window_s: 0.1 }])
        .check()
        .unwrap();
    let spec = WindowSpec::new(&w, 10.0, true, vec![NoiseSpec::None], vec![]).unwrap().with_source_rate_hz(Some(40.0));
    let row = |c: &str| ScalerRow { channel: c.into(), mean: 0.0, std: 1.0, constant: false };
    let scaler = StandardScaler::from_rows(vec![row(AXIAL_ACCEL), row(AXIAL_ACCEL_RMS)]).unwrap();
    let models = vec![crate::hmm::testing::gauss_d(0.0, 2), crate::hmm::testing::gauss_d(10.0, 2)];
    let labels = vec!["low".to_string(), "high".to_string()];
    RecordingClassifier::new(spec, scaler, GmmHmmClassifier::new(labels, models).unwrap()).unwrap()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::{HOOK_LOAD, NoiseSpec, ScalerRow, WindowParams};
    use crate::hmm::testing::gauss;
    use approx::assert_abs_diff_eq;

    /// Hook load only, 1 s windows with a 0.5 s hop at 10 Hz (10 and 5 samples), an identity
    /// scaler, labels `low` = N(0, 1) and `high` = N(10, 1).
    fn classifier(block_averaged: bool) -> RecordingClassifier {
        let w = WindowParams::new().length_s(1.0).hop_s(0.5).channels([HOOK_LOAD]).check().unwrap();
        let spec = WindowSpec::new(&w, 10.0, block_averaged, vec![NoiseSpec::None], vec![]).unwrap();
        let scaler = StandardScaler::from_rows(vec![ScalerRow {
            channel: HOOK_LOAD.into(),
            mean: 0.0,
            std: 1.0,
            constant: false,
        }])
        .unwrap();
        let c =
            GmmHmmClassifier::new(vec!["low".to_string(), "high".to_string()], vec![gauss(0.0), gauss(10.0)]).unwrap();
        RecordingClassifier::new(spec, scaler, c).unwrap()
    }

    fn series(rate_hz: f64, values: Vec<Option<f64>>) -> SurfaceSeries {
        let n = values.len();
        SurfaceSeries {
            t_s: (0..n).map(|i| i as f64 / rate_hz).collect(),
            channels: [(HOOK_LOAD.to_string(), values)].into_iter().collect(),
            in_gap: vec![false; n],
        }
    }

    fn indices(o: &RecordingOutcome) -> Vec<usize> {
        o.windows.iter().map(|w| w.index).collect()
    }

    #[test]
    fn statuses_are_the_column_strings() {
        let names: Vec<&str> = RecordingStatus::ALL.iter().map(|s| s.as_str()).collect();
        assert_eq!(names, ["ok", "no_windows", "failed", "not_ingested", "duplicate"]);
        for s in RecordingStatus::ALL {
            assert_eq!(s.as_str().parse::<RecordingStatus>().unwrap(), s);
        }
        assert!("done".parse::<RecordingStatus>().is_err());
    }

    #[test]
    fn window_count_times_and_labels_follow_length_and_hop() {
        // 60 samples at 10 Hz; windows of 10 samples every 5: starts 0, 5, ..., 50, i.e.
        // (60 − 10) / 5 + 1 = 11 windows. Samples 0..42 are 0 and the rest 10: a window holds
        // more zeros than tens up to the one starting at 35 (35..45: seven zeros), so windows
        // 0..=7 are `low` and 8..=10 (starts 40, 45, 50) are `high`.
        let v = (0..60).map(|i| Some(if i < 42 { 0.0 } else { 10.0 })).collect();
        let o = classifier(true).classify(&series(10.0, v));
        assert_eq!(o.status, RecordingStatus::Ok);
        assert_eq!((o.error.clone(), o.skipped), (None, 0));
        assert_abs_diff_eq!(o.sample_rate_hz.unwrap(), 10.0, epsilon = 1e-9);
        assert_eq!(indices(&o), (0..11).collect::<Vec<_>>());
        let labels: Vec<Option<usize>> = o.windows.iter().map(|w| w.classification.label).collect();
        assert_eq!(labels, [vec![Some(0); 8], vec![Some(1); 3]].concat());
        // Window k starts at k·0.5 s, ends 10 samples = 1 s later, and stands for the 0.5 s hop.
        let w = &o.windows[3];
        assert_abs_diff_eq!(w.t_start_s, 1.5, epsilon = 1e-12);
        assert_abs_diff_eq!(w.t_end_s, 2.5, epsilon = 1e-12);
        assert_abs_diff_eq!(w.weight_s, 0.5, epsilon = 1e-12);
        assert_abs_diff_eq!(o.classified_s(), 11.0 * 0.5, epsilon = 1e-12);
        assert_eq!((o.unknown_windows(), o.dominant_label(2)), (0, Some(Some(0))));
    }

    #[test]
    fn a_recording_at_twice_the_training_rate_is_block_averaged() {
        // 120 samples at 20 Hz alternating 0, 2: pairs average to 1, giving 60 samples at 10 Hz
        // and 11 windows. Window of ten 1.0s under N(0, 1): 10 · (−½ ln 2π − ½). Unaveraged, the
        // same window would score 10 · (−½ ln 2π) − 10 (five 0s, five 2s).
        let v = (0..120).map(|i| Some(if i % 2 == 0 { 0.0 } else { 2.0 })).collect();
        let o = classifier(true).classify(&series(20.0, v));
        assert_eq!(o.status, RecordingStatus::Ok);
        assert_abs_diff_eq!(o.sample_rate_hz.unwrap(), 10.0, epsilon = 1e-9);
        assert_eq!(o.windows.len(), 11);
        let ln2pi = (2.0 * std::f64::consts::PI).ln();
        assert_abs_diff_eq!(
            o.windows[0].classification.log_likelihoods[0],
            10.0 * (-0.5 * ln2pi - 0.5),
            epsilon = 1e-9
        );
        // Window 1 starts at averaged sample 5 = source sample 10, t = 0.5 s; it lasts 1 s.
        assert_abs_diff_eq!(o.windows[1].t_start_s, 0.5, epsilon = 1e-12);
        assert_abs_diff_eq!(o.windows[1].t_end_s, 1.5, epsilon = 1e-12);
    }

    #[test]
    fn classify_resamples_recordings_at_other_rates() {
        // 25 Hz over a 10 Hz contract: ratio 2.5, fractional boxcar. 150 samples (6 s) give 60
        // samples at 10 Hz, so 11 windows as at 10 Hz. Samples are 0 up to 3 s (75 samples) and
        // 10 after: output k covers input [2.5k, 2.5k+2.5), all-zero up to k = 29 and all-ten
        // from k = 30 on, so the windows match the 10 Hz case cut at sample 30: windows whose
        // 10 samples hold more zeros than tens (starts 0..=20) are `low`.
        let v = (0..150).map(|i| Some(if i < 75 { 0.0 } else { 10.0 })).collect();
        let o = classifier(true).classify(&series(25.0, v));
        assert_eq!(o.status, RecordingStatus::Ok, "{:?}", o.error);
        assert_abs_diff_eq!(o.sample_rate_hz.unwrap(), 10.0, epsilon = 1e-9);
        assert_eq!(indices(&o), (0..11).collect::<Vec<_>>());
        let labels: Vec<Option<usize>> = o.windows.iter().map(|w| w.classification.label).collect();
        assert_eq!(labels[..5], [Some(0); 5]);
        assert_eq!(labels[6..], [Some(1); 5]);
        // Window 3 starts at 10 Hz sample 15: t = 1.5 s.
        assert_abs_diff_eq!(o.windows[3].t_start_s, 1.5, epsilon = 1e-12);
        // 5 Hz cannot supply a 10 Hz window's 10 samples: refused, naming both rates.
        let o = classifier(true).classify(&series(5.0, vec![Some(0.0); 30]));
        assert_eq!(o.status, RecordingStatus::Failed);
        let e = o.error.unwrap();
        assert!(e.contains("is at 5.000000 Hz, below the models' 10 Hz") && e.contains("needs 10 samples"), "{e}");
    }

    #[test]
    fn a_faster_recording_reaches_the_training_source_rate_before_the_full_band_rms() {
        // Axial acceleration and its RMS over 0.1 s, windows at 10 Hz cut from runs at 40 Hz. An
        // 80 Hz recording alternating +1, −1 is a 40 Hz tone: above the runs' 20 Hz Nyquist rate,
        // so a training run could not have held it. Averaged to 40 Hz first, as training would
        // have averaged a faster run, both channels are 0 and a window of 10 frames scores
        // 10 · 2 · (−½ ln 2π) under N(0, 1)²; computed at 80 Hz the RMS would be 1 (score lower
        // by 10 · ½).
        use crate::features::AXIAL_ACCEL;
        let c = full_band_rms_classifier();
        let n = 240; // 3 s
        let s = SurfaceSeries {
            t_s: (0..n).map(|i| i as f64 / 80.0).collect(),
            channels: [(AXIAL_ACCEL.to_string(), (0..n).map(|i| Some(if i % 2 == 0 { 1.0 } else { -1.0 })).collect())]
                .into_iter()
                .collect(),
            in_gap: vec![false; n],
        };
        let o = c.classify(&s);
        assert_eq!(o.status, RecordingStatus::Ok, "{:?}", o.error);
        assert_abs_diff_eq!(o.sample_rate_hz.unwrap(), 10.0, epsilon = 1e-9);
        assert_eq!(o.windows.len(), 5);
        let ln2pi = (2.0 * std::f64::consts::PI).ln();
        assert_abs_diff_eq!(o.windows[0].classification.log_likelihoods[0], -10.0 * ln2pi, epsilon = 1e-9);
        assert_abs_diff_eq!(o.windows[1].t_start_s, 0.5, epsilon = 1e-12);
        // 20 Hz: the RMS would see only 0–10 Hz of the trained 0–20 Hz: refused.
        let slow = SurfaceSeries {
            t_s: (0..60).map(|i| i as f64 / 20.0).collect(),
            channels: [(AXIAL_ACCEL.to_string(), vec![Some(0.0); 60])].into_iter().collect(),
            in_gap: vec![false; 60],
        };
        let o = c.classify(&slow);
        assert_eq!(o.status, RecordingStatus::Failed);
        assert!(o.error.unwrap().contains("`axial_accel_rms_m_s2` is computed before block-averaging"));
    }

    #[test]
    fn a_rate_that_is_not_resampled_fails() {
        // Training did not block-average: a 20 Hz recording has 20 samples per 1 s window, not 10.
        let o = classifier(false).classify(&series(20.0, vec![Some(0.0); 120]));
        assert_eq!(o.status, RecordingStatus::Failed);
        assert_abs_diff_eq!(o.sample_rate_hz.unwrap(), 20.0, epsilon = 1e-9);
        assert!(o.error.as_deref().unwrap().contains("has 20 samples, but the models were trained on 10"));
    }

    #[test]
    fn a_gap_drops_exactly_the_windows_that_overlap_it() {
        // Grid windows start at 5k and cover 5k..5k+9. A recorded gap at samples 22..=24 is
        // overlapped by the windows starting at 15 and 20 (k = 3, 4); a null sample at 52 by
        // those starting at 45 and 50 (k = 9, 10).
        let mut v: Vec<Option<f64>> = vec![Some(0.0); 60];
        v[52] = None;
        let mut s = series(10.0, v);
        s.in_gap[22..25].fill(true);
        let o = classifier(true).classify(&s);
        assert_eq!(o.status, RecordingStatus::Ok);
        assert_eq!(o.skipped, 4);
        assert_eq!(indices(&o), [0, 1, 2, 5, 6, 7, 8]);
        // Gaps everywhere: no window, not a failure.
        s.in_gap.fill(true);
        let o = classifier(true).classify(&s);
        assert_eq!((o.status, o.skipped), (RecordingStatus::NoWindows, 11));
        assert_eq!(o.error.as_deref(), Some("no gap-free stretch of 1 s (11 windows skipped over gaps)"));
        assert_eq!(o.dominant_label(2), None);
    }

    #[test]
    fn a_missing_channel_is_reported() {
        let expected = "channel `hook_load_n` is missing (null in every row); the models need it";
        let o = classifier(true).classify(&series(10.0, vec![None; 60]));
        assert_eq!((o.status, o.error.as_deref()), (RecordingStatus::Failed, Some(expected)));
        let mut s = series(10.0, vec![Some(0.0); 60]);
        s.channels.clear();
        let o = classifier(true).classify(&s);
        assert_eq!((o.status, o.error.as_deref()), (RecordingStatus::Failed, Some(expected)));
    }

    #[test]
    fn every_missing_channel_is_named() {
        let a = "rotary_speed_rad_s".to_string();
        let b = "motor_current_a".to_string();
        assert_eq!(
            missing_channels_message(&[&a, &b]),
            "channels `rotary_speed_rad_s`, `motor_current_a` are missing (null in every row); the models need them"
        );
    }

    #[test]
    fn short_or_irregular_series() {
        let o = classifier(true).classify(&series(10.0, vec![Some(0.0)]));
        assert_eq!((o.status, o.error.as_deref()), (RecordingStatus::NoWindows, Some("fewer than 2 surface samples")));
        // 9 samples: shorter than one 10-sample window.
        let o = classifier(true).classify(&series(10.0, vec![Some(0.0); 9]));
        assert_eq!((o.status, o.windows.len(), o.skipped), (RecordingStatus::NoWindows, 0, 0));
        let mut s = series(10.0, vec![Some(0.0); 30]);
        s.t_s[10] += 0.05;
        let o = classifier(true).classify(&s);
        assert_eq!(o.status, RecordingStatus::Failed);
        assert!(o.error.as_deref().unwrap().starts_with("t_s is not uniform at row 10"));
    }

    #[test]
    fn scaler_channels_must_match_the_contract() {
        let w = WindowParams::new().length_s(1.0).channels([HOOK_LOAD]).check().unwrap();
        let spec = WindowSpec::new(&w, 10.0, true, vec![], vec![]).unwrap();
        let scaler = StandardScaler::from_rows(vec![ScalerRow {
            channel: "other".into(),
            mean: 0.0,
            std: 1.0,
            constant: false,
        }])
        .unwrap();
        let c = GmmHmmClassifier::new(vec!["low".to_string()], vec![gauss(0.0)]).unwrap();
        assert!(RecordingClassifier::new(spec, scaler, c).unwrap_err().to_string().contains("scaler channels"));
    }
}
