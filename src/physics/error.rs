//! Errors of the physics layer.

use thiserror::Error;

/// Everything that can go wrong while building or integrating a drill-string model.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum PhysicsError {
    /// A string definition (spec or builder input) is invalid; `key` names the offending field.
    #[error("invalid string definition at `{key}`: {message}")]
    InvalidSpec {
        /// Dotted path of the offending key, e.g. `elements[3].length`.
        key: String,
        /// Human-readable explanation.
        message: String,
    },
    /// Integration parameters are invalid; `field` names the offending field.
    #[error("invalid integration parameter `{field}`: {message}")]
    InvalidParams {
        /// Name of the offending field of [`crate::physics::IntegrationParams`].
        field: &'static str,
        /// Human-readable explanation.
        message: String,
    },
    /// A state variable became NaN or infinite.
    #[error("non-finite state in segment {segment} (dof {dof}) at t = {time} s")]
    NonFinite {
        /// Index of the segment (0 = top).
        segment: usize,
        /// Degree of freedom index inside the segment (0..6: x, y, z, tilt_x, tilt_y, spin).
        dof: usize,
        /// Simulated time (s).
        time: f64,
    },
    /// The integration blew up (velocity or energy beyond the configured limits).
    #[error("integration diverged in segment {segment} at t = {time} s: {reason}")]
    Diverged {
        /// Index of the segment (0 = top) where the limit was first exceeded.
        segment: usize,
        /// Simulated time (s).
        time: f64,
        /// What limit was exceeded.
        reason: String,
    },
    /// An index (segment or interface) is out of range.
    #[error("{what} index {index} out of range (len {len})")]
    OutOfRange {
        /// What kind of index ("segment", "interface").
        what: &'static str,
        /// The index given.
        index: usize,
        /// The number of items.
        len: usize,
    },
    /// A linear-algebra step (static solve, eigen-decomposition) failed.
    #[error("linear algebra failure: {0}")]
    Linalg(String),
}

/// Result alias of the physics layer.
pub type Result<T, E = PhysicsError> = std::result::Result<T, E>;

pub(crate) fn spec_err(key: impl Into<String>, message: impl Into<String>) -> PhysicsError {
    PhysicsError::InvalidSpec { key: key.into(), message: message.into() }
}
