/// Errors of the prognosis arithmetic; each names the label, location or parameter.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LifeError {
    /// The damage-rate database has no entry for a label the classifier produced.
    #[error(
        "no damage rate for label `{label}` at location `{location}`; rebuild the stress-history database with that label"
    )]
    MissingRate {
        /// Label.
        label: String,
        /// Location.
        location: String,
    },
    /// A parameter or input value is out of range.
    #[error("`{name}` = {value}: {reason}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// Offending value.
        value: f64,
        /// What is expected.
        reason: &'static str,
    },
    /// A window's posterior does not match the table's labels.
    #[error("window {window}: posterior has {got} entries, expected one per label ({expected})")]
    PosteriorShape {
        /// Window index.
        window: usize,
        /// Entries given.
        got: usize,
        /// Labels in the table.
        expected: usize,
    },
    /// Counting the concatenated history failed.
    #[error(transparent)]
    Fatigue(#[from] crate::fatigue::FatigueError),
}

/// `Result` with [`LifeError`].
pub type Result<T, E = LifeError> = std::result::Result<T, E>;
