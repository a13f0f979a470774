//! Channel sets: which of the window channels a group of label models was trained on.
//!
//! A rig logs what it logs. One lab rig records only the top rotary speed; a field rig the full
//! surface set; a trip may lose its torque sensor half way. A pipeline therefore trains one model
//! per label for each declared set (for example the full surface set, speed + torque, speed
//! only), all from the same windows: every step before the models (resampling, levels mode,
//! z-score) works channel by channel, so a set's windows are exactly the rows of the full
//! windows for its channels. `classify` then takes, per recording, the richest set whose
//! channels the recording has ([`ChannelSetClassifier`]).

use serde::{Deserialize, Serialize};

use super::error::{FeatureError, Result};
use super::levels::LevelMode;
use super::recording_classifier::{
    RecordingClassifier, RecordingOutcome, RecordingStatus, SurfaceSeries, surface_rate_hz,
};

/// Name of the set a pipeline trains when it declares none: every window channel.
pub const DEFAULT_CHANNEL_SET: &str = "all";

/// A named subset of the window channels (`[[stages.train.channel_sets]]`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelSet {
    /// Name, written to `models.channel_set` and `recording_windows.channel_set`.
    pub name: String,
    /// Window channels (output names, e.g. `rotary_speed_rad_s`, `rotary_speed_deriv_rad_s2`).
    pub channels: Vec<String>,
}

impl ChannelSet {
    /// The set of every window channel, named [`DEFAULT_CHANNEL_SET`].
    pub fn all(output_channels: &[String]) -> Self {
        Self { name: DEFAULT_CHANNEL_SET.into(), channels: output_channels.to_vec() }
    }

    /// Positions of the set's channels among the window channels `output_channels`, in window
    /// order (a set's frames keep the windows' channel order, whatever order the set lists).
    ///
    /// Errors: an empty set, a channel listed twice, a channel that is not a window channel, or
    /// a set `levels` cannot make level-free (the speed derivative without the speed).
    pub fn positions(&self, output_channels: &[String], levels: LevelMode) -> Result<Vec<usize>> {
        let invalid = |reason: String| FeatureError::InvalidParam { param: "channel_sets", reason };
        if self.channels.is_empty() {
            return Err(invalid(format!("set `{}` lists no channel", self.name)));
        }
        for (i, c) in self.channels.iter().enumerate() {
            if self.channels[..i].contains(c) {
                return Err(invalid(format!("set `{}` lists `{c}` twice", self.name)));
            }
            if !output_channels.contains(c) {
                return Err(invalid(format!(
                    "set `{}`: `{c}` is not a window channel; the windows have {output_channels:?}",
                    self.name
                )));
            }
        }
        let positions: Vec<usize> =
            (0..output_channels.len()).filter(|&i| self.channels.contains(&output_channels[i])).collect();
        let names: Vec<String> = positions.iter().map(|&i| output_channels[i].clone()).collect();
        levels.check(&names).map_err(|e| invalid(format!("set `{}`: {e}", self.name)))?;
        Ok(positions)
    }
}

/// The rows `positions` of row-major `T × d` frames, as row-major `T × positions.len()` frames.
///
/// ```
/// use drilltwin::features::select_frames;
/// // Two frames of three channels; keep channels 0 and 2.
/// assert_eq!(select_frames(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0], 3, &[0, 2]), vec![1.0, 3.0, 4.0, 6.0]);
/// ```
pub fn select_frames(frames: &[f64], d: usize, positions: &[usize]) -> Vec<f64> {
    if positions.len() == d {
        return frames.to_vec();
    }
    frames.chunks_exact(d).flat_map(|f| positions.iter().map(move |&p| f[p])).collect()
}

/// One trained channel set: its name and the classifier of its channels.
#[derive(Debug, Clone)]
pub struct NamedClassifier {
    /// The set's name.
    pub name: String,
    /// Its window contract (restricted to the set), scaler and label models.
    pub classifier: RecordingClassifier,
}

/// The classifiers of every trained channel set, tried richest first.
#[derive(Debug, Clone)]
pub struct ChannelSetClassifier {
    /// Sorted by number of window channels, most first; ties keep the declared order.
    sets: Vec<NamedClassifier>,
}

impl ChannelSetClassifier {
    /// Orders the sets richest first. Errors without a set, on a name given twice, or when the
    /// sets' label lists differ (a recording's windows share one column per label).
    pub fn new(mut sets: Vec<NamedClassifier>) -> Result<Self> {
        let invalid = |reason: String| FeatureError::InvalidParam { param: "channel_sets", reason };
        let first = sets.first().ok_or_else(|| invalid("no trained channel set".into()))?;
        let labels = first.classifier.classifier().labels().to_vec();
        for (i, s) in sets.iter().enumerate() {
            if sets[..i].iter().any(|o| o.name == s.name) {
                return Err(invalid(format!("set `{}` appears twice", s.name)));
            }
            if s.classifier.classifier().labels() != labels.as_slice() {
                return Err(invalid(format!(
                    "set `{}` has labels {:?}, set `{}` {labels:?}; train every set on the same windows",
                    s.name,
                    s.classifier.classifier().labels(),
                    first.name
                )));
            }
        }
        // Stable: equal channel counts keep the order the sets were declared in.
        sets.sort_by_key(|s| std::cmp::Reverse(s.classifier.spec().output_channels().len()));
        Ok(Self { sets })
    }

    /// The sets, richest first.
    pub fn sets(&self) -> &[NamedClassifier] {
        &self.sets
    }

    /// The label models' labels (the same for every set).
    pub fn labels(&self) -> &[String] {
        self.sets[0].classifier.classifier().labels()
    }

    /// Raw recording channels any set needs, each once, in the order of the sets.
    pub fn input_channels(&self) -> Vec<String> {
        let mut v: Vec<String> = Vec::new();
        for c in self.sets.iter().flat_map(|s| s.classifier.spec().input_channels()) {
            if !v.contains(&c) {
                v.push(c);
            }
        }
        v
    }

    /// Classifies one recording with the richest set whose input channels it has (a channel
    /// counts as had unless it is absent or null in every row) and whose channels its rate can
    /// reproduce ([`RecordingClassifier::rate_refusal`]). No set fits: `failed`, naming every
    /// missing channel or the rate limit of every set. The outcome's `channel_set` names the set
    /// used.
    pub fn classify(&self, s: &SurfaceSeries) -> RecordingOutcome {
        let has = |c: &String| s.channels.get(c).is_some_and(|col| col.iter().any(Option::is_some));
        let rate = surface_rate_hz(s);
        let refusal = |set: &NamedClassifier| rate.and_then(|r| set.classifier.rate_refusal(r));
        let fits =
            |set: &&NamedClassifier| set.classifier.spec().input_channels().iter().all(has) && refusal(set).is_none();
        match self.sets.iter().find(fits) {
            Some(set) => {
                let mut o = set.classifier.classify(s);
                o.channel_set = Some(set.name.clone());
                o
            }
            // One set: its own message (names every missing channel), with the checks before it.
            None if self.sets.len() == 1 => self.sets[0].classifier.classify(s),
            None => {
                let needs: Vec<String> = self
                    .sets
                    .iter()
                    .map(|set| {
                        let missing: Vec<String> = set
                            .classifier
                            .spec()
                            .input_channels()
                            .into_iter()
                            .filter(|c| !has(c))
                            .map(|c| format!("`{c}`"))
                            .collect();
                        match refusal(set) {
                            _ if !missing.is_empty() => format!("set `{}` misses {}", set.name, missing.join(", ")),
                            Some(reason) => format!("set `{}`: {reason}", set.name),
                            None => format!("set `{}` fits", set.name),
                        }
                    })
                    .collect();
                RecordingOutcome::without_windows(
                    RecordingStatus::Failed,
                    format!(
                        "no trained channel set fits (channels absent or null in every row, or a rate too low): {}",
                        needs.join("; ")
                    ),
                    rate,
                )
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::{
        AXIAL_ACCEL, HOOK_LOAD, NoiseSpec, ROTARY_SPEED, ROTARY_SPEED_DERIVATIVE, ScalerRow, StandardScaler,
        WindowParams, WindowSpec,
    };
    use crate::hmm::GmmHmmClassifier;
    use crate::hmm::testing::gauss;

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn positions_follow_the_window_order_and_bad_sets_are_refused() {
        let out = names(&[ROTARY_SPEED, HOOK_LOAD, ROTARY_SPEED_DERIVATIVE]);
        let set = ChannelSet { name: "speed".into(), channels: names(&[ROTARY_SPEED_DERIVATIVE, ROTARY_SPEED]) };
        assert_eq!(set.positions(&out, LevelMode::Relative).unwrap(), [0, 2]);
        let bad = |channels: &[&str]| {
            ChannelSet { name: "s".into(), channels: names(channels) }
                .positions(&out, LevelMode::Relative)
                .unwrap_err()
                .to_string()
        };
        assert!(bad(&[]).contains("lists no channel"));
        assert!(bad(&[HOOK_LOAD, HOOK_LOAD]).contains("twice"));
        assert!(bad(&["motor_current_a"]).contains("is not a window channel"));
        // Relative levels divide the derivative by the window's mean speed.
        assert!(bad(&[ROTARY_SPEED_DERIVATIVE]).contains(ROTARY_SPEED));
        let only_derivative = ChannelSet { name: "d".into(), channels: names(&[ROTARY_SPEED_DERIVATIVE]) };
        assert_eq!(only_derivative.positions(&out, LevelMode::Absolute).unwrap(), [2]);
    }

    #[test]
    fn frames_are_selected_row_by_row() {
        // T = 2 frames of d = 3: [a0 b0 c0 | a1 b1 c1] → channels 1, 2.
        assert_eq!(select_frames(&[1., 2., 3., 4., 5., 6.], 3, &[1, 2]), [2., 3., 5., 6.]);
        assert_eq!(select_frames(&[1., 2., 3., 4.], 2, &[0, 1]), [1., 2., 3., 4.]);
    }

    /// One-channel classifier on `channel` at 10 Hz, 1 s windows, labels `low` N(0,1) and `high` N(10,1).
    fn one(channel: &str) -> RecordingClassifier {
        let w = WindowParams::new().length_s(1.0).hop_s(0.5).channels([channel]).check().unwrap();
        let spec = WindowSpec::new(&w, 10.0, true, vec![NoiseSpec::None], vec![]).unwrap();
        let scaler = StandardScaler::from_rows(vec![ScalerRow {
            channel: channel.into(),
            mean: 0.0,
            std: 1.0,
            constant: false,
        }])
        .unwrap();
        let c = GmmHmmClassifier::new(names(&["low", "high"]), vec![gauss(0.0), gauss(10.0)]).unwrap();
        RecordingClassifier::new(spec, scaler, c).unwrap()
    }

    /// Hook load and rotary speed, 2 channels.
    fn two() -> RecordingClassifier {
        let w = WindowParams::new().length_s(1.0).hop_s(0.5).channels([ROTARY_SPEED, HOOK_LOAD]).check().unwrap();
        let spec = WindowSpec::new(&w, 10.0, true, vec![NoiseSpec::None], vec![]).unwrap();
        let row = |c: &str| ScalerRow { channel: c.into(), mean: 0.0, std: 1.0, constant: false };
        let scaler = StandardScaler::from_rows(vec![row(ROTARY_SPEED), row(HOOK_LOAD)]).unwrap();
        let c = GmmHmmClassifier::new(
            names(&["low", "high"]),
            vec![crate::hmm::testing::gauss_d(0.0, 2), crate::hmm::testing::gauss_d(10.0, 2)],
        )
        .unwrap();
        RecordingClassifier::new(spec, scaler, c).unwrap()
    }

    fn series(channels: &[(&str, Option<f64>)]) -> SurfaceSeries {
        SurfaceSeries {
            t_s: (0..30).map(|i| i as f64 / 10.0).collect(),
            channels: channels.iter().map(|(c, v)| (c.to_string(), vec![*v; 30])).collect(),
            in_gap: vec![false; 30],
        }
    }

    #[test]
    fn the_richest_fitting_set_classifies_and_is_named() {
        // Declared speed-only first: the two-channel set is still tried first.
        let c = ChannelSetClassifier::new(vec![
            NamedClassifier { name: "speed".into(), classifier: one(ROTARY_SPEED) },
            NamedClassifier { name: "surface".into(), classifier: two() },
        ])
        .unwrap();
        assert_eq!(c.sets()[0].name, "surface");
        assert_eq!(c.input_channels(), [ROTARY_SPEED, HOOK_LOAD]);
        let full = c.classify(&series(&[(ROTARY_SPEED, Some(10.0)), (HOOK_LOAD, Some(10.0))]));
        assert_eq!((full.status, full.channel_set.as_deref()), (RecordingStatus::Ok, Some("surface")));
        // (30 − 10) / 5 + 1 = 5 windows, all `high`.
        assert_eq!(full.windows.len(), 5);
        assert!(full.windows.iter().all(|w| w.classification.label == Some(1)));
        // Hook load null in every row: the speed-only set.
        let speed = c.classify(&series(&[(ROTARY_SPEED, Some(0.0)), (HOOK_LOAD, None)]));
        assert_eq!((speed.status, speed.channel_set.as_deref()), (RecordingStatus::Ok, Some("speed")));
        assert!(speed.windows.iter().all(|w| w.classification.label == Some(0)));
        // No speed: neither set fits, and every missing channel of each set is named.
        let none = c.classify(&series(&[(HOOK_LOAD, Some(0.0))]));
        assert_eq!((none.status, none.channel_set.as_deref()), (RecordingStatus::Failed, None));
        assert_eq!(
            none.error.as_deref(),
            Some(
                "no trained channel set fits (channels absent or null in every row, or a rate too low): set \
                 `surface` misses `rotary_speed_rad_s`; set `speed` misses `rotary_speed_rad_s`"
            )
        );
    }

    #[test]
    fn a_set_whose_channel_needs_the_training_source_rate_is_passed_over_by_slower_recordings() {
        // `full` = axial acceleration and its full-band RMS, computed in training at the runs' 40 Hz;
        // `accel` = the acceleration alone (its contract is the restriction, so no rate limit).
        let full = crate::features::recording_classifier::full_band_rms_classifier();
        let (spec, scaler) = (full.spec().clone(), full.scaler().clone());
        let models = |d| {
            GmmHmmClassifier::new(
                names(&["low", "high"]),
                vec![crate::hmm::testing::gauss_d(0.0, d), crate::hmm::testing::gauss_d(10.0, d)],
            )
            .unwrap()
        };
        let accel_spec = spec.restrict(&names(&[AXIAL_ACCEL])).unwrap();
        assert!(accel_spec.source_rate_channels().is_empty());
        let accel =
            RecordingClassifier::new(accel_spec, scaler.select(&names(&[AXIAL_ACCEL])).unwrap(), models(1)).unwrap();
        let c = ChannelSetClassifier::new(vec![
            NamedClassifier { name: "full".into(), classifier: full },
            NamedClassifier { name: "accel".into(), classifier: accel },
        ])
        .unwrap();
        let at = |rate: f64| SurfaceSeries {
            t_s: (0..(3.0 * rate) as usize).map(|i| i as f64 / rate).collect(),
            channels: [(AXIAL_ACCEL.to_string(), vec![Some(0.0); (3.0 * rate) as usize])].into_iter().collect(),
            in_gap: vec![false; (3.0 * rate) as usize],
        };
        assert_eq!(c.classify(&at(40.0)).channel_set.as_deref(), Some("full"));
        let slow = c.classify(&at(20.0));
        assert_eq!((slow.status, slow.channel_set.as_deref()), (RecordingStatus::Ok, Some("accel")));
        // Only the full set: refused, naming the channel, the training rate and the band.
        let e = c.sets()[0].classifier.classify(&at(20.0)).error.unwrap();
        assert!(
            e.contains("below the training runs' 40 Hz at which `axial_accel_rms_m_s2` is computed")
                && e.contains("a band up to 20 Hz; this recording's stops at 10.000000 Hz"),
            "{e}"
        );
    }

    #[test]
    fn sets_must_share_labels_and_names() {
        let mut other = one(HOOK_LOAD);
        let relabelled = GmmHmmClassifier::new(names(&["a", "b"]), vec![gauss(0.0), gauss(1.0)]).unwrap();
        other = RecordingClassifier::new(other.spec().clone(), other.scaler().clone(), relabelled).unwrap();
        let e = ChannelSetClassifier::new(vec![
            NamedClassifier { name: "x".into(), classifier: one(ROTARY_SPEED) },
            NamedClassifier { name: "y".into(), classifier: other },
        ])
        .unwrap_err();
        assert!(e.to_string().contains("train every set on the same windows"), "{e}");
        let e = ChannelSetClassifier::new(vec![
            NamedClassifier { name: "x".into(), classifier: one(ROTARY_SPEED) },
            NamedClassifier { name: "x".into(), classifier: one(HOOK_LOAD) },
        ])
        .unwrap_err();
        assert!(e.to_string().contains("appears twice"));
        assert!(ChannelSetClassifier::new(vec![]).is_err());
    }
}
