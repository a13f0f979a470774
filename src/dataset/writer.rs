//! Atomic, deterministic writing of hive-partitioned Parquet datasets.
//!
//! A [`DatasetWriter`] writes every file into a hidden sibling directory
//! `.<name>.tmp-<pid>-<n>` and only [`DatasetWriter::commit`] puts it in place,
//! with an atomic directory exchange (`renameat2(RENAME_EXCHANGE)`) when the
//! dataset already exists. A writer that errors, is dropped or is killed
//! leaves the previous complete dataset untouched; its leftovers are removed
//! by the next writer of the same dataset.
//!
//! # Bytes depend on rows only
//!
//! The Parquet encoder decides page and dictionary boundaries per call it
//! receives, so the same rows handed over in differently sized batches give
//! different bytes. The writer therefore re-chunks every partition's rows
//! into calls of exactly [`WRITE_CHUNK_ROWS`] (the last one shorter): a
//! partition file's bytes are a function of its sequence of rows alone. That
//! is what lets `drilltwin merge` rebuild a sharded run's datasets with the
//! very bytes of a single-machine run, whatever batches each stage wrote.

use arrow_array::RecordBatch;
use arrow_schema::SchemaRef;
use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use super::DatasetError;
use super::hash::{file_sha256, json_sha256, sha256_hex};
use super::manifest::{ColumnEntry, FileEntry, InputRef, MANIFEST_FILE, Manifest, PartitionEntry, SCHEMA_VERSION};
use super::partition::partition_dir;
use super::shard::Shard;
use super::units::{DESCRIPTION_KEY, UNIT_KEY, field_unit};
use crate::features::WindowSpec;

/// Rows per Parquet row group. Small enough that a writer per partition stays
/// cheap in memory, large enough for good compression and fast scans.
pub const ROW_GROUP_ROWS: usize = 128 * 1024;
/// Rows per file before a partition rolls over to the next `part-NNNNN`.
pub const FILE_ROWS: usize = 4 * 1024 * 1024;
/// Rows per call into the Parquet encoder (see the module docs). A multiple
/// of the encoder's mini-batch (1024 rows) that divides [`ROW_GROUP_ROWS`]
/// and [`FILE_ROWS`], so row groups and files end on chunk boundaries.
pub const WRITE_CHUNK_ROWS: usize = 8 * 1024;
const _: () = assert!(ROW_GROUP_ROWS.is_multiple_of(WRITE_CHUNK_ROWS) && FILE_ROWS.is_multiple_of(WRITE_CHUNK_ROWS));
/// File-level key-value metadata key holding `{column: unit}` as JSON, for
/// readers such as DuckDB that ignore Arrow field metadata.
pub const UNITS_KV_KEY: &str = "drilltwin:units";

/// Who produced a dataset, from what, with which configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct Provenance {
    /// Producing stage.
    pub stage: String,
    /// Checked stage configuration.
    pub config: serde_json::Value,
    /// Inputs with their content hashes.
    pub inputs: Vec<InputRef>,
    /// The slice of the stage's items this dataset holds, in a sharded run
    /// (`drilltwin run --shard`); `None` for a complete dataset.
    pub shard: Option<Shard>,
}

impl Provenance {
    /// Provenance of a stage run.
    pub fn new(stage: impl Into<String>, config: serde_json::Value, mut inputs: Vec<InputRef>) -> Self {
        inputs.sort();
        Provenance { stage: stage.into(), config, inputs, shard: None }
    }

    /// The same provenance for shard `shard` of the stage's items.
    pub fn with_shard(mut self, shard: Option<Shard>) -> Self {
        self.shard = shard;
        self
    }

    /// Hash that identifies the stage configuration for caching: the config
    /// plus the stage name and crate version, since new code may change output.
    /// A shard is part of it (a shard's datasets never pass for complete ones);
    /// without one the hash is that of the plain stage run.
    pub fn config_hash(&self) -> String {
        let mut v = serde_json::json!({
            "stage": self.stage,
            "crate_version": env!("CARGO_PKG_VERSION"),
            "config": self.config,
        });
        if let Some(shard) = self.shard {
            v["shard"] = serde_json::json!(shard);
        }
        json_sha256(&v)
    }
}

struct OpenPart {
    writer: ArrowWriter<File>,
    rel_path: String,
    rows: usize,
}

/// What the partitions of one dataset share while they are encoded; borrowed immutably, so
/// independent partitions can be encoded on different threads.
struct Encoder<'a> {
    name: &'a str,
    tmp: &'a Path,
    schema: &'a SchemaRef,
    props: &'a WriterProperties,
}

/// A partition being written: rows waiting for a full chunk, its open file and its closed files.
/// Everything a partition's bytes depend on lives here, none of it shared with other partitions.
#[derive(Default)]
struct PartitionBuffer {
    /// Slices of the caller's batches, fewer than [`WRITE_CHUNK_ROWS`] rows in all.
    pending: Vec<RecordBatch>,
    pending_rows: usize,
    part: Option<OpenPart>,
    /// Number of the next `part-NNNNN` file.
    next_part: usize,
    finished: Vec<FileEntry>,
    /// Write a zero-row file at the end if the partition has none ([`DatasetWriter::ensure_file`]).
    ensure_file: bool,
}

impl PartitionBuffer {
    /// Hands `batch` to the partition's file in chunks of exactly [`WRITE_CHUNK_ROWS`], keeping the
    /// remainder for the next call or [`PartitionBuffer::finish`].
    fn feed(&mut self, enc: &Encoder, dir: &str, batch: &RecordBatch) -> Result<(), DatasetError> {
        let n = batch.num_rows();
        let mut offset = 0;
        if self.pending_rows > 0 {
            let take = (WRITE_CHUNK_ROWS - self.pending_rows).min(n);
            self.pending.push(batch.slice(0, take));
            self.pending_rows += take;
            offset = take;
            if self.pending_rows < WRITE_CHUNK_ROWS {
                return Ok(());
            }
            let chunk = self.take_pending(enc)?;
            self.write_chunk(enc, dir, &chunk)?;
        }
        while n - offset >= WRITE_CHUNK_ROWS {
            self.write_chunk(enc, dir, &batch.slice(offset, WRITE_CHUNK_ROWS))?;
            offset += WRITE_CHUNK_ROWS;
        }
        if offset < n {
            self.pending.push(batch.slice(offset, n - offset));
            self.pending_rows = n - offset;
        }
        Ok(())
    }

    fn take_pending(&mut self, enc: &Encoder) -> Result<RecordBatch, DatasetError> {
        let parts = std::mem::take(&mut self.pending);
        self.pending_rows = 0;
        arrow_select::concat::concat_batches(enc.schema, &parts)
            .map_err(|e| DatasetError::Schema { dataset: enc.name.to_string(), message: e.to_string() })
    }

    /// Writes one chunk into the partition's open file (opening one if needed) and rolls over
    /// to the next `part-NNNNN` at [`FILE_ROWS`].
    fn write_chunk(&mut self, enc: &Encoder, dir: &str, chunk: &RecordBatch) -> Result<(), DatasetError> {
        if self.part.is_none() {
            self.part = Some(self.open_part(enc, dir)?);
        }
        let part = self.part.as_mut().expect("just opened");
        let path = enc.tmp.join(&part.rel_path);
        part.writer.write(chunk).map_err(DatasetError::parquet(&path))?;
        part.rows += chunk.num_rows();
        if part.rows >= FILE_ROWS {
            let part = self.part.take().expect("present");
            self.close_part(enc, part)?;
        }
        Ok(())
    }

    fn open_part(&mut self, enc: &Encoder, dir: &str) -> Result<OpenPart, DatasetError> {
        let file_name = format!("part-{:05}.parquet", self.next_part);
        self.next_part += 1;
        let rel_path = if dir.is_empty() { file_name } else { format!("{dir}/{file_name}") };
        let path = enc.tmp.join(&rel_path);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(DatasetError::io(parent))?;
        }
        let file = File::create(&path).map_err(DatasetError::io(&path))?;
        let writer = ArrowWriter::try_new(file, enc.schema.clone(), Some(enc.props.clone()))
            .map_err(DatasetError::parquet(&path))?;
        Ok(OpenPart { writer, rel_path, rows: 0 })
    }

    fn close_part(&mut self, enc: &Encoder, part: OpenPart) -> Result<(), DatasetError> {
        let path = enc.tmp.join(&part.rel_path);
        let file = part.writer.into_inner().map_err(DatasetError::parquet(&path))?;
        file.sync_all().map_err(DatasetError::io(&path))?;
        let bytes = file.metadata().map_err(DatasetError::io(&path))?.len();
        self.finished.push(FileEntry {
            path: part.rel_path,
            rows: part.rows as u64,
            bytes,
            sha256: file_sha256(&path)?,
        });
        Ok(())
    }

    /// Writes the remaining rows and closes the open file.
    fn finish(&mut self, enc: &Encoder, dir: &str) -> Result<(), DatasetError> {
        if self.pending_rows > 0 {
            let chunk = self.take_pending(enc)?;
            self.write_chunk(enc, dir, &chunk)?;
        }
        if self.ensure_file && self.part.is_none() && self.finished.is_empty() {
            self.part = Some(self.open_part(enc, dir)?);
        }
        if let Some(part) = self.part.take() {
            self.close_part(enc, part)?;
        }
        Ok(())
    }
}

/// A batch must have the dataset's file schema.
fn check_schema(enc: &Encoder, batch: &RecordBatch) -> Result<(), DatasetError> {
    if batch.schema().fields() != enc.schema.fields() {
        return Err(DatasetError::Schema {
            dataset: enc.name.to_string(),
            message: format!("batch schema {:?} differs from dataset schema {:?}", batch.schema(), enc.schema),
        });
    }
    Ok(())
}

/// Writes one dataset; see the module docs for the atomicity guarantee.
pub struct DatasetWriter {
    root: PathBuf,
    name: String,
    tmp: PathBuf,
    schema: SchemaRef,
    partition_keys: Vec<String>,
    provenance: Provenance,
    props: WriterProperties,
    /// Buffer, open part and closed files per partition directory (relative path), kept
    /// ordered so that closing and listing are deterministic.
    open: BTreeMap<String, PartitionBuffer>,
    committed: bool,
    /// Recorded in the manifest ([`Manifest::failed_items`]).
    failed_items: u64,
    /// Recorded in the manifest ([`Manifest::window_spec`]).
    window_spec: Option<WindowSpec>,
}

static TMP_COUNTER: AtomicU64 = AtomicU64::new(0);

impl DatasetWriter {
    /// Starts writing dataset `name` under `root` with the given file schema
    /// (partition columns excluded) and hive partition keys.
    pub fn create(
        root: &Path,
        name: &str,
        schema: SchemaRef,
        partition_keys: &[&str],
        provenance: Provenance,
    ) -> Result<DatasetWriter, DatasetError> {
        if name.is_empty() || name.starts_with('.') || name.contains(['/', '\\']) {
            return Err(DatasetError::NotADataset {
                path: root.join(name),
                message: "dataset names must be plain, non-hidden directory names".into(),
            });
        }
        for key in partition_keys {
            if schema.field_with_name(key).is_ok() {
                return Err(DatasetError::Schema {
                    dataset: name.into(),
                    message: format!("partition key `{key}` must not also be a file column"),
                });
            }
        }
        std::fs::create_dir_all(root).map_err(DatasetError::io(root))?;
        recover(root, name)?;
        remove_stale_tmp(root, name)?;
        let tmp =
            root.join(format!(".{name}.tmp-{}-{}", std::process::id(), TMP_COUNTER.fetch_add(1, Ordering::Relaxed)));
        std::fs::create_dir(&tmp).map_err(DatasetError::io(&tmp))?;

        let units: BTreeMap<&str, &str> =
            schema.fields().iter().filter_map(|f| field_unit(f).map(|u| (f.name().as_str(), u))).collect();
        let props = WriterProperties::builder()
            .set_compression(Compression::ZSTD(ZstdLevel::try_new(3).expect("valid zstd level")))
            .set_max_row_group_row_count(Some(ROW_GROUP_ROWS))
            .set_created_by(format!("drilltwin {}", env!("CARGO_PKG_VERSION")))
            .set_key_value_metadata(Some(vec![
                KeyValue::new(UNITS_KV_KEY.to_string(), serde_json::to_string(&units).expect("units serialise")),
                KeyValue::new("drilltwin:dataset".to_string(), name.to_string()),
                KeyValue::new("drilltwin:schema_version".to_string(), SCHEMA_VERSION.to_string()),
            ]))
            .build();
        Ok(DatasetWriter {
            root: root.to_path_buf(),
            name: name.to_string(),
            tmp,
            schema,
            partition_keys: partition_keys.iter().map(|k| k.to_string()).collect(),
            provenance,
            props,
            open: BTreeMap::new(),
            committed: false,
            failed_items: 0,
            window_spec: None,
        })
    }

    /// The file schema.
    pub fn schema(&self) -> &SchemaRef {
        &self.schema
    }

    /// Appends a batch to the partition given by one value per partition key.
    ///
    /// Rows land in files in call order, so callers that compute in parallel
    /// must write in a deterministic order to get deterministic bytes.
    pub fn write(&mut self, partition: &[&str], batch: &RecordBatch) -> Result<(), DatasetError> {
        let dir = self.check(partition, batch)?;
        if batch.num_rows() == 0 {
            return Ok(());
        }
        let mut buf = self.open.remove(&dir).unwrap_or_default();
        let result = buf.feed(&self.encoder(), &dir, batch);
        self.open.insert(dir, buf);
        result
    }

    /// Makes sure the partition gets a file even if no row is ever written to it: a zero-row
    /// Parquet file that carries the schema, so that readers of an empty result still see its
    /// columns and units. A no-op for a partition that has rows.
    pub fn ensure_file(&mut self, partition: &[&str]) -> Result<(), DatasetError> {
        let dir = self.check_partition(partition)?;
        self.open.entry(dir).or_default().ensure_file = true;
        Ok(())
    }

    /// Appends batches to several partitions at once, encoding the partitions in parallel: each
    /// partition's files depend on nothing but its own rows. Each partition's batches come from an
    /// iterator that is consumed on the worker encoding that partition, so batches can be built
    /// lazily (at most one per worker in memory). Within a partition the rows land in the order
    /// given (a partition listed twice gets both lists, in order), so the bytes equal those of the
    /// same [`write`](Self::write) calls made one by one, whatever the thread count. The first error
    /// (in partition order) is returned; the writer is then not worth committing.
    pub fn write_partitions<I, E>(&mut self, parts: Vec<(Vec<String>, I)>) -> Result<(), E>
    where
        I: IntoIterator<Item = Result<RecordBatch, E>> + Send,
        E: From<DatasetError> + Send,
    {
        let mut work: BTreeMap<String, Vec<I>> = BTreeMap::new();
        for (partition, batches) in parts {
            let values: Vec<&str> = partition.iter().map(String::as_str).collect();
            work.entry(self.check_partition(&values)?).or_default().push(batches);
        }
        let jobs: Vec<(String, PartitionBuffer, Vec<I>)> = work
            .into_iter()
            .map(|(dir, lists)| {
                let buf = self.open.remove(&dir).unwrap_or_default();
                (dir, buf, lists)
            })
            .collect();
        let enc = self.encoder();
        let done: Vec<(String, PartitionBuffer, Result<(), E>)> = jobs
            .into_par_iter()
            .map(|(dir, mut buf, lists)| {
                let result = lists.into_iter().flatten().try_for_each(|batch| {
                    let batch = batch?;
                    check_schema(&enc, &batch)?;
                    if batch.num_rows() > 0 {
                        buf.feed(&enc, &dir, &batch)?;
                    }
                    Ok(())
                });
                (dir, buf, result)
            })
            .collect();
        let mut first_error = Ok(());
        for (dir, buf, result) in done {
            self.open.insert(dir, buf);
            if first_error.is_ok() {
                first_error = result;
            }
        }
        first_error
    }

    /// Checks a batch against the partition keys and the schema; returns its partition directory.
    fn check(&self, partition: &[&str], batch: &RecordBatch) -> Result<String, DatasetError> {
        let dir = self.check_partition(partition)?;
        check_schema(&self.encoder(), batch)?;
        Ok(dir)
    }

    /// Checks the number of partition values; returns the partition directory.
    fn check_partition(&self, partition: &[&str]) -> Result<String, DatasetError> {
        if partition.len() != self.partition_keys.len() {
            return Err(DatasetError::Schema {
                dataset: self.name.clone(),
                message: format!("{} partition values given for keys {:?}", partition.len(), self.partition_keys),
            });
        }
        Ok(partition_dir(&self.partition_keys, partition))
    }

    fn encoder(&self) -> Encoder<'_> {
        Encoder { name: &self.name, tmp: &self.tmp, schema: &self.schema, props: &self.props }
    }

    /// Records, in the manifest, how many items the producing stage recorded as failed.
    pub fn set_failed_items(&mut self, n: u64) {
        self.failed_items = n;
    }

    /// Records, in the manifest, the window contract of the windows this dataset belongs to.
    pub fn set_window_spec(&mut self, spec: Option<WindowSpec>) {
        self.window_spec = spec;
    }

    /// Finishes every file, writes the manifest and moves the dataset into
    /// place atomically, replacing any previous version.
    pub fn commit(mut self) -> Result<Manifest, DatasetError> {
        // Closing a file flushes its last row group, syncs and hashes it: per partition, so in parallel.
        let mut open = std::mem::take(&mut self.open);
        let enc = self.encoder();
        let closed: Vec<Result<(), DatasetError>> =
            open.par_iter_mut().map(|(dir, buf)| buf.finish(&enc, dir)).collect();
        closed.into_iter().collect::<Result<(), DatasetError>>()?;
        let mut finished: Vec<FileEntry> = open.into_values().flat_map(|b| b.finished).collect();
        finished.sort_by(|a, b| a.path.cmp(&b.path));
        let mut partitions: BTreeMap<String, u64> = BTreeMap::new();
        for f in &finished {
            let dir = f.path.rsplit_once('/').map(|(d, _)| d.to_string()).unwrap_or_default();
            *partitions.entry(dir).or_default() += f.rows;
        }
        let identity: String = finished.iter().map(|f| format!("{}\t{}\n", f.path, f.sha256)).collect();
        let manifest = Manifest {
            schema_version: SCHEMA_VERSION,
            dataset: self.name.clone(),
            stage: self.provenance.stage.clone(),
            crate_version: env!("CARGO_PKG_VERSION").to_string(),
            config: self.provenance.config.clone(),
            config_hash: self.provenance.config_hash(),
            inputs: self.provenance.inputs.clone(),
            shard: self.provenance.shard,
            partition_keys: self.partition_keys.clone(),
            rows: finished.iter().map(|f| f.rows).sum(),
            partitions: partitions.into_iter().map(|(path, rows)| PartitionEntry { path, rows }).collect(),
            files: finished.clone(),
            columns: self
                .schema
                .fields()
                .iter()
                .map(|f| ColumnEntry {
                    name: f.name().clone(),
                    data_type: f.data_type().to_string(),
                    unit: f.metadata().get(UNIT_KEY).cloned(),
                    description: f.metadata().get(DESCRIPTION_KEY).cloned().unwrap_or_default(),
                })
                .collect(),
            content_hash: sha256_hex(identity.as_bytes()),
            created_at: humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string(),
            failed_items: self.failed_items,
            window_spec: self.window_spec.take(),
        };
        let manifest_path = self.tmp.join(MANIFEST_FILE);
        write_synced(&manifest_path, manifest.to_json().as_bytes())?;
        sync_dir(&self.tmp)?;
        let target = self.root.join(&self.name);
        swap_into_place(&self.tmp, &target)?;
        sync_dir(&self.root)?;
        self.committed = true;
        Ok(manifest)
    }
}

impl Drop for DatasetWriter {
    fn drop(&mut self) {
        if !self.committed {
            // Best effort: a failed writer must not leave a half dataset behind.
            // The dataset in place is untouched either way.
            let _ = std::fs::remove_dir_all(&self.tmp);
        }
    }
}

fn write_synced(path: &Path, bytes: &[u8]) -> Result<(), DatasetError> {
    use std::io::Write;
    let mut f = File::create(path).map_err(DatasetError::io(path))?;
    f.write_all(bytes).map_err(DatasetError::io(path))?;
    f.sync_all().map_err(DatasetError::io(path))
}

fn sync_dir(dir: &Path) -> Result<(), DatasetError> {
    File::open(dir).and_then(|d| d.sync_all()).map_err(DatasetError::io(dir))
}

/// Puts `tmp` at `target`. With an existing target the two directories are
/// exchanged atomically, so readers see either the old or the new dataset and
/// never neither; the old one is then deleted. File systems without
/// `RENAME_EXCHANGE` fall back to two renames, with [`recover`] restoring the
/// old dataset if the process dies in between.
fn swap_into_place(tmp: &Path, target: &Path) -> Result<(), DatasetError> {
    use rustix::fs::{CWD, RenameFlags, renameat_with};
    if !target.exists() {
        return std::fs::rename(tmp, target).map_err(DatasetError::io(target));
    }
    match renameat_with(CWD, tmp, CWD, target, RenameFlags::EXCHANGE) {
        Ok(()) => {
            // `tmp` now holds the previous version.
            std::fs::remove_dir_all(tmp).map_err(DatasetError::io(tmp))
        }
        Err(_) => {
            let name = target.file_name().expect("dataset dir has a name").to_string_lossy().to_string();
            let old = target.with_file_name(format!(".{name}.old-{}", std::process::id()));
            std::fs::rename(target, &old).map_err(DatasetError::io(target))?;
            std::fs::rename(tmp, target).map_err(DatasetError::io(target))?;
            std::fs::remove_dir_all(&old).map_err(DatasetError::io(&old))
        }
    }
}

/// Restores a dataset left aside by an interrupted two-rename swap.
pub(crate) fn recover(root: &Path, name: &str) -> Result<(), DatasetError> {
    let target = root.join(name);
    if target.exists() {
        return Ok(());
    }
    let prefix = format!(".{name}.old-");
    let Ok(entries) = std::fs::read_dir(root) else {
        return Ok(());
    };
    for entry in entries.flatten() {
        if entry.file_name().to_string_lossy().starts_with(&prefix) && entry.path().join(MANIFEST_FILE).is_file() {
            std::fs::rename(entry.path(), &target).map_err(DatasetError::io(&target))?;
            break;
        }
    }
    Ok(())
}

/// Removes temporary directories of this dataset left by dead processes.
fn remove_stale_tmp(root: &Path, name: &str) -> Result<(), DatasetError> {
    let prefix = format!(".{name}.");
    for entry in std::fs::read_dir(root).map_err(DatasetError::io(root))?.flatten() {
        let file_name = entry.file_name().to_string_lossy().to_string();
        let Some(rest) = file_name.strip_prefix(&prefix) else {
            continue;
        };
        let pid = rest
            .strip_prefix("tmp-")
            .or_else(|| rest.strip_prefix("old-"))
            .and_then(|r| r.split('-').next())
            .and_then(|p| p.parse::<u32>().ok());
        if let Some(pid) = pid {
            let alive = pid == std::process::id() || Path::new(&format!("/proc/{pid}")).exists();
            if !alive {
                let _ = std::fs::remove_dir_all(entry.path());
            }
        }
    }
    Ok(())
}
