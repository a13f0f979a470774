//! Errors of the design-of-experiments module.

/// Why a design could not be generated or a response surface not fitted.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DoeError {
    /// A parameter is out of range; `hint` says what is expected.
    #[error("invalid {name} = {value}: {hint}")]
    InvalidParameter {
        /// Parameter name.
        name: String,
        /// The offending value, as text.
        value: String,
        /// What is expected.
        hint: String,
    },
    /// A model term could not be parsed.
    #[error("cannot parse model term `{term}`: {hint}")]
    BadTerm {
        /// The term as written.
        term: String,
        /// What is expected.
        hint: String,
    },
    /// Inputs of inconsistent shape.
    #[error("shape mismatch: {0}")]
    Shape(String),
    /// The design does not support the model: too few distinct runs, or terms that are aliased.
    #[error("model not estimable: {0}")]
    NotEstimable(String),
    /// A non-finite response or factor value.
    #[error("non-finite value in {what} at row {row}")]
    NonFinite {
        /// Which input.
        what: &'static str,
        /// Row index (0-based).
        row: usize,
    },
    /// A plot could not be drawn.
    #[error("plot: {0}")]
    Render(String),
}

pub(crate) fn invalid(name: impl Into<String>, value: impl ToString, hint: impl Into<String>) -> DoeError {
    DoeError::InvalidParameter { name: name.into(), value: value.to_string(), hint: hint.into() }
}
