use std::path::PathBuf;

use crate::dataset::DatasetError;

/// Errors of pipeline loading, validation and execution.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PipelineError {
    /// The pipeline file could not be read.
    #[error("{path}: {source}")]
    Read {
        /// The pipeline file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A key is unknown, has the wrong type, or its value is out of range.
    #[error("{file}{}: `{key}`: {message}", line.map(|l| format!(":{l}")).unwrap_or_default())]
    Config {
        /// The pipeline file.
        file: String,
        /// 1-based line of the key, when known.
        line: Option<usize>,
        /// Dotted key path.
        key: String,
        /// What is wrong and what is expected.
        message: String,
    },
    /// Stages depend on each other in a cycle.
    #[error("{file}: stages form a dependency cycle: {stages:?}")]
    Cycle {
        /// The pipeline file.
        file: String,
        /// Stages on the cycle.
        stages: Vec<String>,
    },
    /// A stage needs a dataset that no stage produces and that does not exist.
    #[error(
        "stage `{stage}` needs dataset `{dataset}`, which is not in {out} and no stage of this pipeline writes it; add the producing stage or run it first"
    )]
    MissingInput {
        /// The consuming stage.
        stage: String,
        /// The missing dataset.
        dataset: String,
        /// Output root searched.
        out: PathBuf,
    },
    /// `--from` or a stage subcommand names a stage that is not in the pipeline.
    #[error("stage `{stage}` is not in this pipeline (stages: {known:?})")]
    UnknownFrom {
        /// The name given.
        stage: String,
        /// Stages of the pipeline.
        known: Vec<String>,
    },
    /// A stage finished without committing one of its declared outputs.
    #[error("stage `{stage}` did not write its output dataset `{dataset}`")]
    MissingOutput {
        /// The stage.
        stage: String,
        /// The dataset it declared.
        dataset: String,
    },
    /// `--shard` was given but no stage of the pipeline can run in a shard.
    #[error(
        "shard {shard}: no stage of this pipeline can run in a shard (stages: {stages:?}); only simulate, ingest and classify (with `models_from`) are shardable, see docs/scale.md"
    )]
    NothingToShard {
        /// The shard asked for.
        shard: crate::dataset::Shard,
        /// Stages of the pipeline.
        stages: Vec<String>,
    },
    /// Shard roots cannot be merged: overlapping, missing or inconsistent shards.
    #[error("merge: {message}")]
    Merge {
        /// What is wrong, naming the shard roots, datasets and items involved.
        message: String,
    },
    /// A dataset operation failed.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// A stage failed.
    #[error("stage `{stage}` failed: {source}")]
    Stage {
        /// The stage.
        stage: String,
        /// What went wrong inside it.
        #[source]
        source: Box<crate::pipeline::StageError>,
    },
}
