//! Feature layer: cut multichannel surface signals into windows, z-score them,
//! inject seeded noise and sensor faults, and split windows into grouped,
//! stratified cross-validation folds.
//!
//! Dataflow: [`Signals`] → [`WindowValidParams::cut`] → [`WindowSet`] →
//! ([`ValidNoiseSpec::apply`]) → [`StandardScaler`] fitted on the training
//! folds from [`FoldValidParams::split`].
//!
//! The features stage states how it cut the windows in a [`WindowSpec`] (rate, length, hop,
//! channels, noise and fault levels), recorded with its datasets; [`RecordingClassifier`] uses
//! it with the trained scaler and label models to cut and classify a field recording's
//! [`SurfaceSeries`] exactly as the training runs were cut.

mod channel_set;
mod envelope;
mod error;
mod faults;
mod folds;
mod levels;
mod noise;
mod params;
mod recording_classifier;
mod scaler;
mod window;
mod window_spec;

pub use channel_set::{ChannelSet, ChannelSetClassifier, DEFAULT_CHANNEL_SET, NamedClassifier, select_frames};
pub use envelope::{EnvelopeAxis, EnvelopeShift, RunSide, ShiftDirection, ShiftFold, split_at_label_medians};
pub use error::{FeatureError, Result};
pub use faults::{apply_drift, apply_dropout, apply_spikes};
pub use folds::FoldAssignment;
pub use levels::{LevelMode, SPEED_FLOOR_RAD_S};
pub use noise::{NoiseScale, NoiseSpec, ValidNoiseSpec, noise_rng, noise_stream};
pub use params::{FoldParams, FoldValidParams, WindowParams, WindowValidParams, seconds_to_samples};
pub use recording_classifier::{
    RecordingClassifier, RecordingOutcome, RecordingStatus, ScoredWindow, SurfaceSeries, surface_rate_hz,
};
pub use scaler::{ScalerRow, StandardScaler};
pub use window::{
    AXIAL_ACCEL, AXIAL_ACCEL_LOW_BAND_RMS, AXIAL_ACCEL_RMS, DerivedChannel, GappedWindowSet, HOOK_LOAD,
    HOOK_LOAD_DETRENDED, HOOK_LOAD_VIBRATION_RMS, MOTOR_CURRENT, MOTOR_CURRENT_VIBRATION_RMS, ROTARY_SPEED,
    ROTARY_SPEED_DERIVATIVE, STANDARD_CHANNELS, SURFACE_TORQUE, SURFACE_TORQUE_VIBRATION_RMS, Signals, VibrationSource,
    Window, WindowSet, uniform_rate_hz,
};
pub use window_spec::{WindowSpec, decimation_factor};
