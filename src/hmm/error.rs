//! The error type of the GMM-HMM module.
//!
//! Every variant carries the context needed to act on it (the parameter, the sequence and sample
//! index, the state and component) and its message says what to change, in the style of linfa's
//! `GmmError`.

use thiserror::Error;

/// Result alias for the HMM module.
pub type Result<T, E = HmmError> = std::result::Result<T, E>;

/// Everything that can go wrong when configuring, fitting or scoring a GMM-HMM.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum HmmError {
    /// A hyper-parameter failed `GmmHmmParams::check`.
    #[error("invalid parameter `{name}`: {reason}")]
    InvalidParam {
        /// Field name in `GmmHmmParams`.
        name: &'static str,
        /// What is wrong and what is accepted.
        reason: String,
    },
    /// Explicit model parameters (`GmmHmmParts`) are inconsistent.
    #[error("invalid model parameter `{field}`: {reason}")]
    InvalidModel {
        /// Field name in `GmmHmmParts`.
        field: &'static str,
        /// What is wrong and what is accepted.
        reason: String,
    },
    /// No sequences were given.
    #[error("no sequences given: pass at least one sequence with at least one sample")]
    NoData,
    /// A sequence has no samples (T < 1).
    #[error(
        "sequence {sequence} has no samples (T = 0): every sequence needs T >= 1; drop empty windows before fitting or scoring"
    )]
    EmptySequence {
        /// Index of the offending sequence.
        sequence: usize,
    },
    /// A flat buffer does not hold a whole number of samples.
    #[error(
        "sequence buffer of length {len} is not a multiple of n_features = {n_features}: data must be row-major T x D"
    )]
    RaggedSequence {
        /// Length of the flat buffer.
        len: usize,
        /// Requested number of features per sample.
        n_features: usize,
    },
    /// `n_features` of zero was requested for a sequence view.
    #[error("n_features must be >= 1 for a sequence view")]
    ZeroFeatures,
    /// A sequence has a different number of features than the model or the other sequences.
    #[error(
        "sequence {sequence} has {found} features but {expected} were expected: use the same feature columns for training and scoring"
    )]
    DimensionMismatch {
        /// Index of the offending sequence.
        sequence: usize,
        /// Features the model (or the first sequence) has.
        expected: usize,
        /// Features the offending sequence has.
        found: usize,
    },
    /// A sample contains NaN or an infinity.
    #[error(
        "sequence {sequence}, sample {sample}, feature {feature} is not finite ({value}): clean or interpolate the recording before fitting or scoring"
    )]
    NonFiniteSample {
        /// Index of the offending sequence.
        sequence: usize,
        /// Index of the sample (time step) within the sequence.
        sample: usize,
        /// Feature (column) index.
        feature: usize,
        /// The offending value.
        value: f64,
    },
    /// Fewer pooled samples than k-means clusters (Q·M).
    #[error(
        "k-means initialisation needs at least n_states * n_mix = {needed} samples but the training data has {found}: add data or reduce n_states / n_mix"
    )]
    NotEnoughSamples {
        /// Q·M.
        needed: usize,
        /// Pooled training samples.
        found: usize,
    },
    /// A covariance matrix is not positive definite.
    #[error("covariance of state {state}, component {component} is not positive definite: {hint}")]
    SingularCovariance {
        /// State index.
        state: usize,
        /// Mixture component index.
        component: usize,
        /// What to change.
        hint: &'static str,
    },
    /// The likelihood became NaN or +inf during fitting (should not happen with a covariance floor).
    #[error(
        "numerical failure in {stage}: {detail}; use a covariance floor (`CovarianceFloor::Relative`) or standardise the features"
    )]
    Numerical {
        /// Stage that failed (e.g. "EM iteration 3").
        stage: String,
        /// What was observed.
        detail: String,
    },
    /// A classifier was built with inconsistent labels, models or thresholds.
    #[error("invalid classifier: {reason}")]
    InvalidClassifier {
        /// What is wrong.
        reason: String,
    },
}
