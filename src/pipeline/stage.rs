//! The [`Stage`] trait and the context a stage runs in.

use arrow_schema::SchemaRef;
use std::path::{Path, PathBuf};

use crate::dataset::{
    Dataset, DatasetError, DatasetWriter, InputRef, Manifest, Provenance, Shard,
    hash::{file_sha256, sha256_hex},
};

/// Something a stage reads: a dataset of the output root, or a plain file
/// (a string definition, a user history). Both are hashed for caching.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub enum StageInput {
    /// A dataset under the output root, by name.
    Dataset(String),
    /// A file, by path (relative to the working directory).
    File(PathBuf),
    /// A set of files (e.g. every recording under a directory) declared as ONE
    /// input named `files:<label>`: its content hash is the SHA-256 of the
    /// sorted `path<TAB>sha256` lines, the files hashed in parallel. One
    /// manifest entry instead of thousands.
    Files {
        /// Names the input in manifests (e.g. the directory scanned).
        label: String,
        /// The files; order does not matter.
        paths: Vec<PathBuf>,
    },
    /// A dataset of another output root (e.g. the training run whose `models`
    /// a post-trip pipeline classifies with), by root and name. Its content
    /// hash is that dataset's manifest content hash, so the consumer reruns
    /// when the other run rebuilds it. Never produced by this pipeline, so it
    /// does not order stages.
    External {
        /// The other output root (relative to the working directory).
        root: PathBuf,
        /// Dataset name under `root`.
        dataset: String,
    },
}

impl StageInput {
    /// `dataset` of the output root when `root` is `None`, else of the output root `root`.
    pub fn dataset_in(root: Option<&Path>, dataset: &str) -> StageInput {
        match root {
            None => StageInput::Dataset(dataset.to_string()),
            Some(r) => StageInput::External { root: r.to_path_buf(), dataset: dataset.to_string() },
        }
    }
}

pub use super::stage_error::StageError;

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
    /// Whether the stage can run on a share of its items (`drilltwin run --shard i/n`): it then
    /// processes only the items [`StageContext::shard`] contains, writes its rows in an order
    /// given by sort keys (`crate::stages::merge_order`), and `drilltwin merge` rebuilds the
    /// complete datasets from the shards. Default: not shardable.
    fn shardable(&self) -> bool {
        false
    }
}

/// What a running stage may touch: its inputs and writers for its outputs.
pub struct StageContext {
    out: PathBuf,
    provenance: Provenance,
    outputs: Vec<String>,
    committed: Vec<Manifest>,
    failed_items: u64,
    notes: Vec<String>,
}

impl StageContext {
    pub(crate) fn new(out: &Path, provenance: Provenance, outputs: Vec<String>) -> Self {
        StageContext {
            out: out.to_path_buf(),
            provenance,
            outputs,
            committed: Vec::new(),
            failed_items: 0,
            notes: Vec::new(),
        }
    }

    /// The output root.
    pub fn out(&self) -> &Path {
        &self.out
    }

    /// The shard this run processes (`--shard`), `None` for a complete run.
    pub fn shard(&self) -> Option<Shard> {
        self.provenance.shard
    }

    /// Opens an input dataset by name.
    pub fn open(&self, dataset: &str) -> Result<Dataset, DatasetError> {
        Dataset::open(&self.out.join(dataset))
    }

    /// Opens a dataset input: one of the output root ([`StageInput::Dataset`])
    /// or of another root ([`StageInput::External`]). Errors for file inputs.
    pub fn open_input(&self, input: &StageInput) -> Result<Dataset, DatasetError> {
        match input {
            StageInput::Dataset(d) => self.open(d),
            StageInput::External { root, dataset } => Dataset::open(&root.join(dataset)),
            StageInput::File(p) => Dataset::open(p),
            StageInput::Files { label, .. } => Err(DatasetError::NotADataset {
                path: PathBuf::from(label),
                message: "a file set is not a dataset".into(),
            }),
        }
    }

    /// A writer for one of the stage's declared outputs, with provenance filled in.
    pub fn writer(
        &self,
        dataset: &str,
        schema: SchemaRef,
        partition_keys: &[&str],
    ) -> Result<DatasetWriter, StageError> {
        if !self.outputs.iter().any(|o| o == dataset) {
            return Err(StageError::Contract {
                stage: self.provenance.stage.clone(),
                reason: format!("did not declare output `{dataset}`"),
            });
        }
        Ok(DatasetWriter::create(&self.out, dataset, schema, partition_keys, self.provenance.clone())?)
    }

    /// Commits a writer and records its manifest for the run summary. The manifest carries
    /// the item failures recorded so far ([`record_item_failures`](Self::record_item_failures)
    /// must come first), so a cached rerun reports them too.
    pub fn commit(&mut self, mut writer: DatasetWriter) -> Result<&Manifest, StageError> {
        writer.set_failed_items(self.failed_items);
        let manifest = writer.commit()?;
        self.committed.push(manifest);
        Ok(self.committed.last().expect("just pushed"))
    }

    /// Records `n` items (e.g. recordings) that failed while the stage as a
    /// whole succeeded; the run summary reports them and the CLI exits with 1.
    /// Call it before committing the outputs that hold those items.
    pub fn record_item_failures(&mut self, n: u64) {
        self.failed_items += n;
    }

    /// Adds a line to the stage's entry in the run summary (e.g. how many items were
    /// reused from the stage's previous outputs).
    pub fn note(&mut self, text: impl Into<String>) {
        self.notes.push(text.into());
    }

    /// The notes recorded so far, emptied.
    pub(crate) fn take_notes(&mut self) -> Vec<String> {
        std::mem::take(&mut self.notes)
    }

    /// Committed manifests and the number of failed items.
    pub(crate) fn finish(self) -> (Vec<Manifest>, u64) {
        (self.committed, self.failed_items)
    }
}

/// The content hash of an input as the cache sees it.
pub(crate) fn input_ref(out: &Path, input: &StageInput) -> Result<Option<InputRef>, DatasetError> {
    match input {
        StageInput::Dataset(name) => Ok(Manifest::read_optional(&out.join(name))?
            .map(|m| InputRef { name: name.clone(), content_hash: m.content_hash })),
        StageInput::External { root, dataset } => Ok(Manifest::read_optional(&root.join(dataset))?.map(|m| InputRef {
            name: format!("external:{}", root.join(dataset).display()),
            content_hash: m.content_hash,
        })),
        StageInput::File(path) => Ok(Some(InputRef {
            name: format!("file:{}", super::spec::input_name(path)),
            content_hash: file_sha256(path)?,
        })),
        StageInput::Files { label, paths } => {
            use rayon::prelude::*;
            let mut paths: Vec<&PathBuf> = paths.iter().collect();
            paths.sort();
            paths.dedup();
            let lines = paths
                .par_iter()
                .map(|p| Ok(format!("{}\t{}\n", p.display(), file_sha256(p)?)))
                .collect::<Result<Vec<String>, DatasetError>>()?;
            Ok(Some(InputRef { name: format!("files:{label}"), content_hash: sha256_hex(lines.concat().as_bytes()) }))
        }
    }
}
