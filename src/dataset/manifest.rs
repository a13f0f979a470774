//! `_manifest.json`: the provenance and inventory of one dataset.
//!
//! The manifest is the only file in a dataset that is allowed to differ
//! between two runs with the same inputs (its `created_at`); every Parquet
//! file is byte-identical. The runner compares `config_hash` and `inputs`
//! with the current run to decide whether a stage is cached.

use serde::{Deserialize, Serialize};
use std::path::Path;

use super::DatasetError;
use super::shard::Shard;
use crate::features::WindowSpec;

/// File name of the manifest inside a dataset directory.
pub const MANIFEST_FILE: &str = "_manifest.json";

/// Version of the dataset contract (layout + manifest fields). Bumped when a
/// change makes older datasets unreadable or differently interpreted.
pub const SCHEMA_VERSION: u32 = 1;

/// Provenance and inventory of a dataset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Dataset contract version ([`SCHEMA_VERSION`] when written).
    pub schema_version: u32,
    /// Dataset name (the directory name).
    pub dataset: String,
    /// Stage that produced it.
    pub stage: String,
    /// `drilltwin` crate version that produced it.
    pub crate_version: String,
    /// The stage's checked configuration, as JSON.
    pub config: serde_json::Value,
    /// SHA-256 of the canonical JSON of `config` plus stage name and crate version.
    pub config_hash: String,
    /// Inputs (datasets or files) with the content hash each had when read.
    pub inputs: Vec<InputRef>,
    /// Written by a sharded run (`drilltwin run --shard i/n`): the dataset holds
    /// only this shard's items and `drilltwin merge` combines it with the other
    /// shards. Absent for complete datasets.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<Shard>,
    /// Hive partition keys, outermost first.
    pub partition_keys: Vec<String>,
    /// Total row count.
    pub rows: u64,
    /// Partitions with their row counts, sorted by path.
    pub partitions: Vec<PartitionEntry>,
    /// Every Parquet file with its size, rows and hash, sorted by path.
    pub files: Vec<FileEntry>,
    /// Columns of the Parquet files (partition columns excluded) with units.
    pub columns: Vec<ColumnEntry>,
    /// SHA-256 over the sorted `(path, sha256)` of all files: the dataset's identity.
    pub content_hash: String,
    /// Creation time, RFC 3339 UTC. The only non-deterministic field.
    pub created_at: String,
    /// Items (e.g. recordings) the producing stage recorded as failed while it succeeded as a
    /// whole. Kept with the outputs so that a cached rerun reports (and exits with) the same
    /// failures as the run that wrote them. Omitted when zero.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub failed_items: u64,
    /// The window contract of the training windows, recorded by the features stage in the
    /// manifests of `windows` and `scalers` (see [`WindowSpec`]); readers take it with
    /// `stages::io::ml::read_window_spec`. Absent for every other dataset, and for datasets written
    /// before the contract was recorded (rerun features).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub window_spec: Option<WindowSpec>,
}

fn is_zero(n: &u64) -> bool {
    *n == 0
}

/// An input of a stage: a dataset, or a plain file such as a string definition.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputRef {
    /// Dataset name, or `file:<path>` for plain files.
    pub name: String,
    /// The input's content hash when the stage read it.
    pub content_hash: String,
}

/// One hive partition directory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PartitionEntry {
    /// Relative path, such as `label=normal/fold=0`; empty for unpartitioned data.
    pub path: String,
    /// Rows in this partition.
    pub rows: u64,
}

/// One Parquet file of a dataset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileEntry {
    /// Path relative to the dataset directory.
    pub path: String,
    /// Rows in the file.
    pub rows: u64,
    /// Size in bytes.
    pub bytes: u64,
    /// SHA-256 of the file.
    pub sha256: String,
}

/// A column of the dataset's files.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColumnEntry {
    /// Column name.
    pub name: String,
    /// Arrow data type, as Arrow prints it.
    pub data_type: String,
    /// Unit from the field metadata, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unit: Option<String>,
    /// Description from the field metadata.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
}

impl Manifest {
    /// Reads `<dir>/_manifest.json`.
    pub fn read(dir: &Path) -> Result<Manifest, DatasetError> {
        let path = dir.join(MANIFEST_FILE);
        let text = std::fs::read_to_string(&path).map_err(DatasetError::io(&path))?;
        serde_json::from_str(&text).map_err(|e| DatasetError::Manifest { path, message: e.to_string() })
    }

    /// Reads the manifest if the dataset exists, `None` if it does not.
    pub fn read_optional(dir: &Path) -> Result<Option<Manifest>, DatasetError> {
        if dir.join(MANIFEST_FILE).is_file() { Self::read(dir).map(Some) } else { Ok(None) }
    }

    /// Pretty JSON, newline terminated.
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).expect("manifest serialises");
        s.push('\n');
        s
    }

    /// This dataset as an input reference for a downstream stage.
    pub fn as_input(&self) -> InputRef {
        InputRef { name: self.dataset.clone(), content_hash: self.content_hash.clone() }
    }
}
