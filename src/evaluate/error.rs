//! Error type of the evaluation layer.

use thiserror::Error;

/// Everything that can go wrong while scoring, reporting or plotting.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum EvaluateError {
    /// The label list given to a confusion matrix is unusable.
    #[error("invalid label set: {reason}")]
    InvalidLabels {
        /// What is wrong and what to change.
        reason: String,
    },
    /// A pair used a label that is not in the matrix's label set.
    #[error("unknown {role} label `{label}`; known labels: {known:?} (predictions may also be `unknown`)")]
    UnknownLabel {
        /// `"true"` or `"predicted"`.
        role: &'static str,
        /// The offending label.
        label: String,
        /// The matrix's labels.
        known: Vec<String>,
    },
    /// Two matrices with different label sets cannot be summed.
    #[error(
        "cannot combine confusion matrices with different labels: {left:?} vs {right:?}; build every fold with the same label list"
    )]
    LabelMismatch {
        /// Labels of the accumulating matrix.
        left: Vec<String>,
        /// Labels of the other matrix.
        right: Vec<String>,
    },
    /// A parameter is out of range.
    #[error("invalid parameter `{param}`: {reason}")]
    InvalidParam {
        /// Parameter name.
        param: &'static str,
        /// What is wrong and what to change.
        reason: String,
    },
    /// Plotting failed inside plotters or the PNG encoder.
    #[error("heatmap rendering failed: {reason}")]
    Render {
        /// The backend's message.
        reason: String,
    },
    /// Macro-F1 fell by more than the margin at one or more noise levels.
    #[error("macro-F1 regression beyond margin {margin}: {details}")]
    Regression {
        /// Allowed drop.
        margin: f64,
        /// Failing noise levels, names and numbers, e.g. `uniform_10pct 0.91 → 0.85 (−0.06)`.
        details: String,
        /// Names of the failing noise levels.
        levels: Vec<String>,
    },
}

/// Result alias of the evaluation layer.
pub type Result<T, E = EvaluateError> = std::result::Result<T, E>;
