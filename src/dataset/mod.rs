//! The dataset layer: hive-partitioned Parquet datasets with a manifest.
//!
//! # Layout
//!
//! ```text
//! out/<dataset>/_manifest.json
//! out/<dataset>/<key>=<value>/.../part-00000.parquet
//! ```
//!
//! Files are zstd-compressed Parquet with the Arrow schema embedded. Each
//! physical column's unit is both the suffix of its name (`torque_nm`) and the
//! `unit` entry of its field metadata; the file-level key-value metadata
//! `drilltwin:units` repeats the units as JSON for readers that drop field
//! metadata. Partition columns live only in the directory names, as hive
//! readers (polars, DuckDB, pyarrow, Spark) expect.
//!
//! # Which type for which job
//!
//! - [`DatasetWriter`]: write a dataset atomically (temp sibling dir + rename).
//! - [`Dataset`]: open ours or any Parquet file / hive directory and read it.
//! - [`Manifest`]: provenance, inventory and the content hash used for caching.
//! - [`units`]: the column-name suffix conventions and field constructors.
//! - [`Shard`]: which slice of a stage's items a sharded run processes.

mod error;
pub mod hash;
mod manifest;
pub mod partition;
mod reader;
mod shard;
pub mod units;
mod writer;

pub use error::DatasetError;
pub use manifest::{ColumnEntry, FileEntry, InputRef, MANIFEST_FILE, Manifest, PartitionEntry, SCHEMA_VERSION};
pub use reader::{Dataset, DatasetFile, read_file, read_file_head};
pub use shard::Shard;
pub use writer::{DatasetWriter, FILE_ROWS, Provenance, ROW_GROUP_ROWS, UNITS_KV_KEY, WRITE_CHUNK_ROWS};
