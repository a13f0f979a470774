use crate::dataset::DatasetError;
use crate::pipeline::PipelineError;

/// The crate's error: one variant per fallible module.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// Dataset layer.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// Pipeline loading or execution.
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
}

/// `Result` with the crate's [`Error`] as default.
pub type Result<T, E = Error> = std::result::Result<T, E>;
