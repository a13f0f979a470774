//! [`StageError`]: what a stage's run returns when it fails, typed by where the fault lies
//! (an input file, an input dataset, one item of a batch, the file system, domain code).
//!
//! Every variant names what the user needs to find the fault: the file and key, the dataset,
//! column and row, or the run or recording the failure belongs to. The runner wraps it with
//! the stage's name ([`PipelineError::Stage`](crate::pipeline::PipelineError::Stage)).

use std::path::PathBuf;

use crate::dataset::DatasetError;

/// A stage's failure.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StageError {
    /// The file system refused an operation on `path`.
    #[error("{action} {}: {source}", path.display())]
    Io {
        /// What the stage was doing, as a verb phrase ("reading", "moving … to").
        action: String,
        /// The file or directory.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// An input file (a string, scenario, inventory, mapping or baseline file) does not hold
    /// what the stage expects.
    #[error("{}{}{}: {expected}", path.display(), key.as_ref().map(|k| format!(", key `{k}`")).unwrap_or_default(), row.map(|r| format!(", row {r}")).unwrap_or_default())]
    File {
        /// The file.
        path: PathBuf,
        /// The key (dotted TOML path, JSON field) at fault, if one.
        key: Option<String>,
        /// The row (0-based, data rows) at fault, if one.
        row: Option<usize>,
        /// What was expected, and what was found.
        expected: String,
    },
    /// An input dataset does not hold what the stage expects (a missing column, a wrong type,
    /// an inconsistent row).
    #[error("dataset `{dataset}`{}{}: {expected}", column.as_ref().map(|c| format!(", column `{c}`")).unwrap_or_default(), row.map(|r| format!(", row {r}")).unwrap_or_default())]
    Data {
        /// The dataset.
        dataset: String,
        /// The column at fault, if one.
        column: Option<String>,
        /// The row (0-based over the dataset's rows as read) at fault, if one.
        row: Option<usize>,
        /// What was expected, and what was found.
        expected: String,
    },
    /// One item of the stage's batch (a run, a recording, a study point, a location) failed;
    /// `source` says how.
    #[error("{item}: {source}")]
    Item {
        /// The item, as the user knows it (e.g. "run `ab12…`", "recording `trip1/a.mcap`").
        item: String,
        /// What went wrong with it.
        #[source]
        source: Box<StageError>,
    },
    /// A stage setting the inputs cannot satisfy, found only once the data is read (e.g. a
    /// window longer than every run); `source` says what in the data conflicts with it.
    #[error("`{key}`: {source}")]
    Setting {
        /// The setting, as a dotted pipeline key (`stages.features.length_s`).
        key: String,
        /// Why the data does not allow it.
        #[source]
        source: Box<StageError>,
    },
    /// An option of the stage's request (a pipeline setting or a command-line flag) is not
    /// valid on its own.
    #[error("`{key}` {reason}")]
    Invalid {
        /// The option, as the user gave it.
        key: String,
        /// What is wrong with its value.
        reason: String,
    },
    /// The stage broke its own contract with the runner (e.g. wrote an undeclared output).
    #[error("stage `{stage}`: {reason}")]
    Contract {
        /// The stage.
        stage: String,
        /// What it did wrong.
        reason: String,
    },
    /// Building an Arrow batch failed.
    #[error(transparent)]
    Arrow(#[from] arrow_schema::ArrowError),
    /// Serialising a JSON document (a summary, a manifest field) failed.
    #[error("JSON: {0}")]
    Json(#[from] serde_json::Error),
    /// Domain code (physics, features, HMM, fatigue, life, …) or the dataset layer refused.
    #[error(transparent)]
    Domain(#[from] crate::Error),
}

impl StageError {
    /// [`StageError::Io`].
    pub fn io(action: impl Into<String>, path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io { action: action.into(), path: path.into(), source }
    }

    /// [`StageError::File`] at `key` (`None`: the file as a whole).
    pub fn file(path: impl Into<PathBuf>, key: Option<&str>, expected: impl Into<String>) -> Self {
        Self::File { path: path.into(), key: key.map(str::to_string), row: None, expected: expected.into() }
    }

    /// [`StageError::Data`] at `column` and `row` (either may be `None`).
    pub fn data(dataset: &str, column: Option<&str>, row: Option<usize>, expected: impl Into<String>) -> Self {
        Self::Data { dataset: dataset.to_string(), column: column.map(str::to_string), row, expected: expected.into() }
    }

    /// [`StageError::Item`]: `source` happened to `item`.
    pub fn item(item: impl Into<String>, source: impl Into<StageError>) -> Self {
        Self::Item { item: item.into(), source: Box::new(source.into()) }
    }

    /// [`StageError::Setting`]: the data conflicts with the stage setting `key`.
    pub fn setting(key: impl Into<String>, source: impl Into<StageError>) -> Self {
        Self::Setting { key: key.into(), source: Box::new(source.into()) }
    }

    /// The domain error at the root of this failure, through any [`StageError::Item`] context.
    pub fn domain(&self) -> Option<&crate::Error> {
        match self {
            Self::Domain(e) => Some(e),
            Self::Item { source, .. } | Self::Setting { source, .. } => source.domain(),
            _ => None,
        }
    }
}

/// Every module error of the crate is a [`StageError::Domain`].
macro_rules! domain_from {
    ($($t:ty),* $(,)?) => {$(
        impl From<$t> for StageError {
            fn from(e: $t) -> Self {
                Self::Domain(crate::Error::from(e))
            }
        }
    )*};
}

domain_from!(
    DatasetError,
    crate::doe::DoeError,
    crate::recordings::ExportError,
    crate::scenario::TwinError,
    crate::evaluate::EvaluateError,
    crate::fatigue::FatigueError,
    crate::features::FeatureError,
    crate::hmm::HmmError,
    crate::life::LifeError,
    crate::physics::PhysicsError,
    crate::pipeline::PipelineError,
    crate::recordings::RecordingError,
    crate::report::ReportError,
    crate::scenario::ScenarioError,
    crate::study::StudyError,
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_file_key_row_dataset_column_and_item() {
        let e = StageError::File {
            path: "a/inventory.toml".into(),
            key: Some("components[2].length_m".into()),
            row: None,
            expected: "a positive length, found -1".into(),
        };
        assert_eq!(e.to_string(), "a/inventory.toml, key `components[2].length_m`: a positive length, found -1");
        let e = StageError::data("windows", Some("label"), Some(7), "a label of Label::ALL, found `x`");
        assert_eq!(e.to_string(), "dataset `windows`, column `label`, row 7: a label of Label::ALL, found `x`");
        let e = StageError::item("run `ab12`", StageError::data("runs", None, None, "one row per run"));
        assert_eq!(e.to_string(), "run `ab12`: dataset `runs`: one row per run");
        let e = StageError::io("reading", "x.json", std::io::Error::from(std::io::ErrorKind::NotFound));
        assert!(e.to_string().starts_with("reading x.json: "), "{e}");
    }

    #[test]
    fn a_setting_error_names_the_key_then_the_data() {
        let e = StageError::setting(
            "stages.features.length_s",
            StageError::data("surface", None, None, "60 s is longer than every run"),
        );
        assert_eq!(e.to_string(), "`stages.features.length_s`: dataset `surface`: 60 s is longer than every run");
        let e = StageError::setting(
            "stages.features.k",
            crate::features::FeatureError::InvalidParam { param: "k", reason: "2 folds".into() },
        );
        assert!(e.domain().is_some());
        assert!(e.to_string().starts_with("`stages.features.k`: "), "{e}");
    }

    #[test]
    fn domain_errors_keep_their_type_in_the_source_chain() {
        let e: StageError = crate::features::FeatureError::InvalidParam { param: "k", reason: "0".into() }.into();
        assert!(matches!(e, StageError::Domain(crate::Error::Features(_))));
    }
}
