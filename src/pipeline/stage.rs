//! The [`Stage`] trait and the context a stage runs in.

use arrow::datatypes::SchemaRef;
use std::path::{Path, PathBuf};

use crate::dataset::{Dataset, DatasetError, DatasetWriter, InputRef, Manifest, Provenance, hash::file_sha256};

/// Something a stage reads: a dataset of the output root, or a plain file
/// (a string definition, a user history). Both are hashed for caching.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub enum StageInput {
    /// A dataset under the output root, by name.
    Dataset(String),
    /// A file, by path (relative to the working directory).
    File(PathBuf),
}

/// Boxed error type stages return; the runner wraps it with the stage name.
pub type StageError = Box<dyn std::error::Error + Send + Sync>;

/// One step of a pipeline: reads datasets or files, writes datasets.
///
/// Stages are thin: they read, call domain code and write. The runner owns
/// caching, ordering and provenance; a stage only declares what it reads and
/// writes and must write every declared output through [`StageContext::writer`].
pub trait Stage: Send + Sync {
    /// Stage name, as in the pipeline file (`[stages.<name>]`).
    fn name(&self) -> &str;
    /// What the stage reads.
    fn inputs(&self) -> Vec<StageInput>;
    /// Names of the datasets the stage writes.
    fn outputs(&self) -> Vec<String>;
    /// The checked configuration as JSON; its hash decides caching.
    fn config(&self) -> serde_json::Value;
    /// Does the work.
    fn run(&self, ctx: &mut StageContext) -> Result<(), StageError>;
}

/// What a running stage may touch: its inputs and writers for its outputs.
pub struct StageContext {
    out: PathBuf,
    provenance: Provenance,
    outputs: Vec<String>,
    committed: Vec<Manifest>,
}

impl StageContext {
    pub(crate) fn new(out: &Path, provenance: Provenance, outputs: Vec<String>) -> Self {
        StageContext { out: out.to_path_buf(), provenance, outputs, committed: Vec::new() }
    }

    /// The output root.
    pub fn out(&self) -> &Path {
        &self.out
    }

    /// Opens an input dataset by name.
    pub fn open(&self, dataset: &str) -> Result<Dataset, DatasetError> {
        Dataset::open(&self.out.join(dataset))
    }

    /// A writer for one of the stage's declared outputs, with provenance filled in.
    pub fn writer(
        &self,
        dataset: &str,
        schema: SchemaRef,
        partition_keys: &[&str],
    ) -> Result<DatasetWriter, StageError> {
        if !self.outputs.iter().any(|o| o == dataset) {
            return Err(format!("stage `{}` did not declare output `{dataset}`", self.provenance.stage).into());
        }
        Ok(DatasetWriter::create(&self.out, dataset, schema, partition_keys, self.provenance.clone())?)
    }

    /// Commits a writer and records its manifest for the run summary.
    pub fn commit(&mut self, writer: DatasetWriter) -> Result<&Manifest, StageError> {
        let manifest = writer.commit()?;
        self.committed.push(manifest);
        Ok(self.committed.last().expect("just pushed"))
    }

    pub(crate) fn into_committed(self) -> Vec<Manifest> {
        self.committed
    }
}

/// The content hash of an input as the cache sees it.
pub(crate) fn input_ref(out: &Path, input: &StageInput) -> Result<Option<InputRef>, DatasetError> {
    match input {
        StageInput::Dataset(name) => Ok(Manifest::read_optional(&out.join(name))?
            .map(|m| InputRef { name: name.clone(), content_hash: m.content_hash })),
        StageInput::File(path) => {
            Ok(Some(InputRef { name: format!("file:{}", path.display()), content_hash: file_sha256(path)? }))
        }
    }
}
