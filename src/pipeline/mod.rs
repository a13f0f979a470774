//! The pipeline runner: `pipelines/*.toml` → checked stages → datasets.
//!
//! A pipeline file has a `[pipeline]` table and one `[stages.<name>]` table
//! per stage:
//!
//! ```toml
//! [pipeline]
//! name = "quickstart"
//! seed = 42
//!
//! [stages.fatigue]
//! # stage-specific keys, checked by the stage
//! ```
//!
//! Loading ([`ValidPipeline::from_path`]) parses every stage's table into its
//! typed config (unknown keys and wrong types are errors with file, key and
//! line), runs each config's range checks, and orders the stages so that
//! producers run before consumers. [`run`] then executes them, skipping a
//! stage whose outputs' manifests record the same config hash and input
//! content hashes ("cached").

mod error;
mod merge;
mod runner;
mod spec;
mod stage;
mod stage_error;
mod toml_source;

pub use crate::dataset::Shard;
pub use error::PipelineError;
pub use merge::{MergeOrder, MergeSummary, MergedDataset, merge};
pub use runner::{OutputLock, RUN_RECORD_FILE, RunOptions, RunSummary, StageReport, StageStatus, run};
pub use spec::{
    PipelineMeta, QUICKSTART, StageFactory, StageRegistry, StageSpec, ValidPipeline, input_name, quickstart_source,
    resolve_input,
};
pub(crate) use stage::input_ref;
pub use stage::{Stage, StageContext, StageError, StageInput};
pub use toml_source::{ConfigProblem, TomlSource};
