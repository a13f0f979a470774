//! Error type of the scenario layer.

use thiserror::Error;

/// Errors raised by scenario checks, metrics and sensor models.
///
/// Every variant names the offending parameter or input so the message says what to change.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum ScenarioError {
    /// A scalar parameter is outside its admissible range.
    #[error("parameter `{name}` = {value} is invalid: {reason}")]
    InvalidParameter {
        /// Parameter (or TOML key) name.
        name: String,
        /// Offending value.
        value: f64,
        /// What is required instead.
        reason: String,
    },
    /// A range has `min > max`.
    #[error("range `{name}` has min = {min} > max = {max}: swap the bounds or make them equal")]
    InvertedRange {
        /// Range (TOML key) name.
        name: String,
        /// Lower bound given.
        min: f64,
        /// Upper bound given.
        max: f64,
    },
    /// An input series is empty or too short.
    #[error("input `{name}` needs at least {needed} samples, got {got}")]
    TooShort {
        /// Input name.
        name: String,
        /// Minimum number of samples.
        needed: usize,
        /// Number of samples given.
        got: usize,
    },
    /// Two input series that must have equal length do not.
    #[error("inputs `{a}` ({len_a} samples) and `{b}` ({len_b} samples) must have the same length")]
    LengthMismatch {
        /// First input name.
        a: String,
        /// Its length.
        len_a: usize,
        /// Second input name.
        b: String,
        /// Its length.
        len_b: usize,
    },
    /// An input series contains NaN or infinity.
    #[error("input `{name}` has a non-finite value at index {index}: clean or truncate the trajectory")]
    NonFinite {
        /// Input name.
        name: String,
        /// First offending index.
        index: usize,
    },
    /// A time vector is not strictly increasing.
    #[error("time vector `{name}` is not strictly increasing at index {index}")]
    NotIncreasing {
        /// Input name.
        name: String,
        /// First offending index.
        index: usize,
    },
    /// An error inside one named scenario of a set.
    #[error("scenario `{scenario}`: {source}")]
    InScenario {
        /// Scenario name.
        scenario: String,
        /// The underlying error.
        #[source]
        source: Box<ScenarioError>,
    },
    /// Two scenarios of a set share a name.
    #[error("scenario name `{0}` appears more than once: names must be unique within a set")]
    DuplicateScenario(String),
    /// A label string is not one of the ten known labels.
    #[error(
        "unknown label `{0}`: expected one of normal, stick_slip_low, stick_slip_medium, stick_slip_high, bit_bounce_low, bit_bounce_medium, bit_bounce_high, whirl_low, whirl_medium, whirl_high"
    )]
    UnknownLabel(String),
}

/// Result alias of the scenario layer.
pub type Result<T, E = ScenarioError> = std::result::Result<T, E>;

/// Check that `value` is finite and `> 0`, naming `name` in the error.
pub(crate) fn require_positive(name: &str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ScenarioError::InvalidParameter {
            name: name.to_string(),
            value,
            reason: "must be finite and > 0".to_string(),
        })
    }
}

/// Check that `value` is finite and `>= 0`, naming `name` in the error.
pub(crate) fn require_non_negative(name: &str, value: f64) -> Result<()> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ScenarioError::InvalidParameter {
            name: name.to_string(),
            value,
            reason: "must be finite and >= 0".to_string(),
        })
    }
}

/// Check that every value of `xs` is finite, naming `name` in the error.
pub(crate) fn require_finite_slice(name: &str, xs: &[f64]) -> Result<()> {
    match xs.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(ScenarioError::NonFinite { name: name.to_string(), index }),
        None => Ok(()),
    }
}

/// Check that `xs` has at least `needed` samples.
pub(crate) fn require_len(name: &str, xs_len: usize, needed: usize) -> Result<()> {
    if xs_len >= needed { Ok(()) } else { Err(ScenarioError::TooShort { name: name.to_string(), needed, got: xs_len }) }
}

/// Check that two inputs have the same length.
pub(crate) fn require_same_len(a: &str, len_a: usize, b: &str, len_b: usize) -> Result<()> {
    if len_a == len_b {
        Ok(())
    } else {
        Err(ScenarioError::LengthMismatch { a: a.to_string(), len_a, b: b.to_string(), len_b })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_the_parameter() {
        let e = require_positive("rpm.min", -1.0).unwrap_err();
        assert!(e.to_string().contains("rpm.min"));
        let e = require_non_negative("wob_n.min", f64::NAN).unwrap_err();
        assert!(e.to_string().contains("wob_n.min"));
        let e = require_same_len("t", 3, "x", 4).unwrap_err();
        assert!(e.to_string().contains("`t`") && e.to_string().contains("`x`"));
    }

    #[test]
    fn autotraits() {
        fn check<T: Send + Sync + Unpin + std::error::Error>() {}
        check::<ScenarioError>();
    }
}
