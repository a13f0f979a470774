//! Errors of the run report.

use std::path::PathBuf;

use crate::dataset::DatasetError;

/// Why the report could not be built or written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A dataset exists but could not be read.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// A dataset or file is there but does not have the expected shape.
    #[error("{path}: {message}")]
    Malformed {
        /// The dataset directory or file.
        path: PathBuf,
        /// What was expected and what was found.
        message: String,
    },
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// Drawing a chart failed.
    #[error("drawing chart `{chart}`: {reason}")]
    Chart {
        /// The chart's title.
        chart: String,
        /// The backend's message.
        reason: String,
    },
}

/// Result alias of the report module.
pub type Result<T> = std::result::Result<T, ReportError>;
