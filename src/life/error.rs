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
    /// An inventory file's text is not an inventory (TOML syntax, unknown or missing keys).
    #[error("{0}")]
    InventorySyntax(String),
    /// An inventory holds no component.
    #[error("no [[components]]; list at least one")]
    NoComponents,
    /// An inventory entry is invalid; `key` names it (`components[2].prior_damage`).
    #[error("{key}: {reason}")]
    InvalidInventory {
        /// Dotted key of the entry.
        key: String,
        /// What is expected, and what was found.
        reason: String,
    },
    /// The sequence-aware count needs the S–N model of a location the location file lacks.
    #[error("location `{location}` is not in {source_name} (needed for sequence_aware)")]
    MissingSequenceLocation {
        /// Location.
        location: String,
        /// Where the models come from (the location file).
        source_name: String,
    },
    /// The sequence-aware count needs a label's stress history that the database lacks.
    #[error("no stress history of label `{label}` at `{location}` in stress_history")]
    MissingHistory {
        /// Label.
        label: String,
        /// Location.
        location: String,
    },
    /// A stress history's times do not give a sample rate.
    #[error("needs at least 2 increasing times")]
    HistoryTimes {
        /// Samples in the history.
        samples: usize,
    },
    /// The operating-point database's runs do not form a usable grid.
    #[error("operating-point rates: {0}")]
    InvalidDatabase(String),
    /// Counting the concatenated history failed.
    #[error(transparent)]
    Fatigue(#[from] crate::fatigue::FatigueError),
}

/// `Result` with [`LifeError`].
pub type Result<T, E = LifeError> = std::result::Result<T, E>;
