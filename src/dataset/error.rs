use std::path::PathBuf;

/// Errors of the dataset layer. Every variant names the path involved.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DatasetError {
    /// An I/O operation on a dataset path failed.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory involved.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A Parquet file could not be written or read.
    #[error("{path}: parquet: {source}")]
    Parquet {
        /// The Parquet file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: parquet::errors::ParquetError,
    },
    /// Arrow rejected a batch (schema mismatch, bad column).
    #[error("{context}: arrow: {source}")]
    Arrow {
        /// What was being built or read.
        context: String,
        /// The underlying error.
        #[source]
        source: arrow_schema::ArrowError,
    },
    /// A `_manifest.json` is missing fields or is not valid JSON.
    #[error("{path}: invalid manifest: {message}")]
    Manifest {
        /// The manifest file.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// The path is neither a Parquet file nor a directory holding Parquet files.
    #[error("{path}: not a dataset: {message}")]
    NotADataset {
        /// The path given.
        path: PathBuf,
        /// Why it was rejected.
        message: String,
    },
    /// A batch does not match the schema the dataset was opened with.
    #[error("dataset `{dataset}`: {message}")]
    Schema {
        /// Dataset name.
        dataset: String,
        /// The mismatch.
        message: String,
    },
    /// Another process holds the output directory's lock.
    #[error("{path}: locked by another drilltwin process; wait for it to finish or use another --out")]
    Locked {
        /// The lock file.
        path: PathBuf,
    },
}

impl DatasetError {
    pub(crate) fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.into();
        move |source| DatasetError::Io { path, source }
    }

    pub(crate) fn parquet(path: impl Into<PathBuf>) -> impl FnOnce(parquet::errors::ParquetError) -> Self {
        let path = path.into();
        move |source| DatasetError::Parquet { path, source }
    }
}
