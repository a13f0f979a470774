//! Error type of the feature layer.

use thiserror::Error;

/// Everything that can go wrong while windowing, scaling, noising or splitting.
///
/// Messages name the offending parameter or channel and say what to change.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum FeatureError {
    /// A parameter is out of its valid range.
    #[error("invalid parameter `{param}`: {reason}")]
    InvalidParam {
        /// Name of the parameter (as spelled in the config).
        param: &'static str,
        /// What is wrong and what to change.
        reason: String,
    },
    /// A NaN or infinity was found in the input signal.
    #[error(
        "non-finite value {value} in channel `{channel}` at sample {sample}; clean or interpolate the input before windowing"
    )]
    NonFinite {
        /// Channel name.
        channel: String,
        /// Zero-based sample index within the channel.
        sample: usize,
        /// The offending value (NaN or ±inf).
        value: f64,
    },
    /// A requested channel is not present in the input.
    #[error("unknown channel `{channel}`; available channels: {available:?}")]
    UnknownChannel {
        /// The requested name.
        channel: String,
        /// Names that are present.
        available: Vec<String>,
    },
    /// Input arrays have inconsistent shapes.
    #[error("shape mismatch for `{what}`: expected {expected}, found {found}")]
    ShapeMismatch {
        /// What was being checked (a channel name or an argument name).
        what: String,
        /// Expected length.
        expected: usize,
        /// Actual length.
        found: usize,
    },
    /// A label is present in fewer groups than there are folds.
    #[error(
        "label `{label}` occurs in only {groups} group(s) (runs/recordings) but k = {k}; lower `k`, add runs with that label, or set `allow_sparse_labels = true` to accept folds without it"
    )]
    TooFewGroups {
        /// The sparse label.
        label: String,
        /// Number of groups that carry this label.
        groups: usize,
        /// Requested number of folds.
        k: usize,
    },
    /// Fewer distinct groups than folds: some fold would be empty.
    #[error("only {groups} distinct group(s) for k = {k} folds; lower `k` or add runs/recordings")]
    NotEnoughGroups {
        /// Number of distinct groups.
        groups: usize,
        /// Requested number of folds.
        k: usize,
    },
    /// Scaler rows were malformed (e.g. deserialised from a bad file).
    #[error("scaler row for channel `{channel}` is invalid: {reason}")]
    InvalidScalerRow {
        /// Channel name of the row.
        channel: String,
        /// What is wrong.
        reason: String,
    },
    /// Sample times do not increase over the signal.
    #[error("t_s does not increase")]
    TimeNotIncreasing,
    /// A step between sample times is more than 0.1 % off the mean step (or not positive).
    #[error("t_s is not uniform (step {step} s at row {row}, expected {expected} s); rows must be in time order")]
    NonUniformTime {
        /// Row of the later sample of the step.
        row: usize,
        /// The step, s.
        step: f64,
        /// The mean step, s.
        expected: f64,
    },
    /// A scaler was fitted on no data.
    #[error("cannot fit the scaler on zero samples; the training split has no windows")]
    EmptyFit,
}

/// Result alias of the feature layer.
pub type Result<T, E = FeatureError> = std::result::Result<T, E>;
