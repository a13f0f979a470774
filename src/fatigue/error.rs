//! Error type shared by every fatigue submodule.

use thiserror::Error;

/// Everything that can go wrong in the fatigue library.
///
/// Messages say what to change, not only what failed.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum FatigueError {
    /// A sample of a history is NaN or infinite.
    #[error("{channel} sample {index} is {value}; remove or interpolate non-finite samples")]
    NonFiniteSample {
        /// Which history (e.g. "stress", "bending_x").
        channel: &'static str,
        /// Index of the offending sample in the slice that was passed in.
        index: usize,
        /// The offending value (NaN or ±inf).
        value: f64,
    },
    /// A scalar parameter is out of its valid domain.
    #[error("invalid {name} = {value}: {hint}")]
    InvalidParameter {
        /// Parameter name as written in the API or the TOML config.
        name: &'static str,
        /// The rejected value.
        value: f64,
        /// What a valid value looks like.
        hint: &'static str,
    },
    /// Two histories that must be sample-aligned have different lengths.
    #[error("{what}: expected {expected} samples, found {found}; resample the channels onto one time base")]
    LengthMismatch {
        /// Which histories were compared.
        what: &'static str,
        /// Length of the reference history.
        expected: usize,
        /// Length of the mismatching history.
        found: usize,
    },
    /// An S–N point table or a bin edge list is malformed.
    #[error("invalid {what}: {reason}")]
    InvalidTable {
        /// Which table ("S–N table", "range bins", ...).
        what: &'static str,
        /// What is wrong and how to fix it.
        reason: String,
    },
    /// A sample lies outside the class grid of a class-based count.
    #[error(
        "sample {index} = {value:e} is outside the class grid [{lower:e}, {upper:e}]; lower the lower limit or \
         add classes so that the grid covers the history"
    )]
    OutsideClasses {
        /// Index of the sample in the history.
        index: usize,
        /// Its value, in the unit of the history.
        value: f64,
        /// Lower limit of the grid.
        lower: f64,
        /// Upper limit of the grid.
        upper: f64,
    },
    /// The mean stress of a cycle reaches the static strength used by the mean-stress correction.
    #[error(
        "mean stress {mean_pa:.6e} Pa reaches the {limit_name} {limit_pa:.6e} Pa: the {method} correction \
         has no finite equivalent amplitude (static failure); check the units of the strength (Pa) or use a \
         different correction"
    )]
    MeanStressAtStrength {
        /// Name of the correction ("Goodman", ...).
        method: &'static str,
        /// Mean stress of the cycle \[Pa\].
        mean_pa: f64,
        /// Name of the limiting strength ("ultimate strength S_ut", "yield strength S_y").
        limit_name: &'static str,
        /// The limiting strength \[Pa\].
        limit_pa: f64,
    },
    /// A setting of a monitored location is invalid ([`Location::new`](super::Location::new)).
    #[error("{}", setting_message(key, message))]
    InvalidSetting {
        /// Dotted key path relative to the location's table (e.g. `["nominal", "outer_diameter_m"]`);
        /// empty when the table as a whole is wrong.
        key: Vec<&'static str>,
        /// What is wrong and how to fix it.
        message: String,
    },
    /// A sample time is NaN or infinite.
    #[error("t_s sample {index} is {value}")]
    NonFiniteTime {
        /// Index of the sample.
        index: usize,
        /// Its time.
        value: f64,
    },
    /// Sample times do not increase.
    #[error("t_s is not increasing at sample {index} ({value} after {previous}); rows of a run must be in time order")]
    TimeNotIncreasing {
        /// Index of the sample that is not later than the one before.
        index: usize,
        /// Its time \[s\].
        value: f64,
        /// The time of the sample before \[s\].
        previous: f64,
    },
    /// A history too short to have a duration.
    #[error("needs at least 2 samples, got {found}")]
    TooFewSamples {
        /// Number of samples given.
        found: usize,
    },
    /// An error at a sample, with the sample's time.
    #[error("{error} (t_s = {time_s})")]
    AtTime {
        /// Time of the sample \[s\].
        time_s: f64,
        /// The error.
        error: Box<FatigueError>,
    },
    /// An error in one cell of a rainflow matrix.
    #[error("rainflow matrix cell {from_class}→{to_class}: {error}")]
    MatrixCell {
        /// Class of the cell's first turning point.
        from_class: usize,
        /// Class of its second turning point.
        to_class: usize,
        /// The error.
        error: Box<FatigueError>,
    },
}

/// Result alias for the fatigue library.
pub type Result<T, E = FatigueError> = std::result::Result<T, E>;

/// `key: message`, or the message alone for the whole table.
fn setting_message(key: &[&str], message: &str) -> String {
    if key.is_empty() { message.to_string() } else { format!("{}: {message}", key.join(".")) }
}

/// Returns the first non-finite sample of `xs` as an error.
pub(crate) fn check_finite(channel: &'static str, xs: &[f64]) -> Result<()> {
    // A non-short-circuiting scan per chunk vectorises; the common case (all finite) then costs
    // one pass at memory speed.
    if xs.chunks(256).all(|c| c.iter().fold(true, |ok, x| ok & x.is_finite())) {
        return Ok(());
    }
    let (index, &value) = xs.iter().enumerate().find(|(_, x)| !x.is_finite()).unwrap_or((0, &f64::NAN));
    Err(FatigueError::NonFiniteSample { channel, index, value })
}

/// Checks a scalar parameter is finite and strictly positive.
pub(crate) fn check_positive(name: &'static str, value: f64, hint: &'static str) -> Result<()> {
    if value.is_finite() && value > 0.0 { Ok(()) } else { Err(FatigueError::InvalidParameter { name, value, hint }) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_message_names_index() {
        let err = check_finite("stress", &[0.0, 1.0, f64::NAN]).unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("sample 2 is NaN"), "{msg}");
        assert!(msg.contains("remove or interpolate"), "{msg}");
    }

    #[test]
    fn autotraits() {
        fn ok<T: Send + Sync + Unpin + std::error::Error + 'static>() {}
        ok::<FatigueError>();
    }
}
