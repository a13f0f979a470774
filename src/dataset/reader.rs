//! Reading datasets: ours (with a manifest) or any Parquet file or hive
//! directory written by polars, DuckDB, pyarrow or Spark.

use arrow_array::{ArrayRef, RecordBatch, StringArray};
use arrow_schema::{DataType, Field, Schema, SchemaRef};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::file::reader::{FileReader, SerializedFileReader};
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::DatasetError;
use super::manifest::{MANIFEST_FILE, Manifest};
use super::partition::parse_partition_path;
use super::writer::recover;

/// One Parquet file of a dataset with its hive partition values.
#[derive(Debug, Clone, PartialEq)]
pub struct DatasetFile {
    /// Absolute or caller-relative path of the file.
    pub path: PathBuf,
    /// Path relative to the dataset root (`/`-separated).
    pub rel_path: String,
    /// `(key, value)` pairs from the file's directories, outermost first.
    pub partition: Vec<(String, String)>,
}

/// An opened dataset: its files and, for drilltwin datasets, its manifest.
#[derive(Debug, Clone)]
pub struct Dataset {
    /// The path that was opened.
    pub root: PathBuf,
    /// The manifest, when the directory has one.
    pub manifest: Option<Manifest>,
    /// Files sorted by relative path.
    pub files: Vec<DatasetFile>,
}

impl Dataset {
    /// Opens a dataset directory, a hive directory or a single Parquet file.
    pub fn open(path: &Path) -> Result<Dataset, DatasetError> {
        if let (Some(parent), Some(name)) = (path.parent(), path.file_name()) {
            recover(parent, &name.to_string_lossy())?;
        }
        let meta = std::fs::metadata(path).map_err(DatasetError::io(path))?;
        if meta.is_file() {
            return Ok(Dataset {
                root: path.to_path_buf(),
                manifest: None,
                files: vec![DatasetFile {
                    path: path.to_path_buf(),
                    rel_path: path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
                    partition: Vec::new(),
                }],
            });
        }
        let manifest = Manifest::read_optional(path)?;
        let mut files = Vec::new();
        collect_parquet(path, path, &mut files)?;
        files.sort_by(|a, b| a.rel_path.cmp(&b.rel_path));
        if let Some(m) = &manifest {
            // The manifest is the inventory: a file it does not list, or a
            // listed file that is missing, means the directory was tampered with.
            let listed: Vec<&str> = m.files.iter().map(|f| f.path.as_str()).collect();
            let found: Vec<&str> = files.iter().map(|f| f.rel_path.as_str()).collect();
            if listed != found {
                return Err(DatasetError::Manifest {
                    path: path.join(MANIFEST_FILE),
                    message: format!("lists files {listed:?} but the directory holds {found:?}"),
                });
            }
        } else if files.is_empty() {
            return Err(DatasetError::NotADataset {
                path: path.to_path_buf(),
                message: "no _manifest.json and no .parquet files below it".into(),
            });
        }
        Ok(Dataset { root: path.to_path_buf(), manifest, files })
    }

    /// Partition keys: from the manifest, else from the first file's path.
    pub fn partition_keys(&self) -> Vec<String> {
        match &self.manifest {
            Some(m) => m.partition_keys.clone(),
            None => {
                self.files.first().map(|f| f.partition.iter().map(|(k, _)| k.clone()).collect()).unwrap_or_default()
            }
        }
    }

    /// Distinct partition directories, sorted.
    pub fn partitions(&self) -> Vec<String> {
        let mut dirs: Vec<String> = self
            .files
            .iter()
            .map(|f| f.rel_path.rsplit_once('/').map(|(d, _)| d.to_string()).unwrap_or_default())
            .collect();
        dirs.dedup();
        dirs
    }

    /// Schema of the files (partition columns excluded), with field metadata.
    /// An empty dataset with a manifest has no files and reports an empty schema.
    pub fn file_schema(&self) -> Result<SchemaRef, DatasetError> {
        match self.files.first() {
            Some(f) => {
                let file = File::open(&f.path).map_err(DatasetError::io(&f.path))?;
                let builder = ParquetRecordBatchReaderBuilder::try_new(file).map_err(DatasetError::parquet(&f.path))?;
                Ok(builder.schema().clone())
            }
            None => Ok(Arc::new(Schema::empty())),
        }
    }

    /// Total rows, from the Parquet footers (no data is read).
    pub fn num_rows(&self) -> Result<u64, DatasetError> {
        let mut rows = 0u64;
        for f in &self.files {
            let file = File::open(&f.path).map_err(DatasetError::io(&f.path))?;
            let reader = SerializedFileReader::new(file).map_err(DatasetError::parquet(&f.path))?;
            rows += reader.metadata().file_metadata().num_rows() as u64;
        }
        Ok(rows)
    }

    /// Reads every file, appending the partition columns as UTF-8 columns.
    pub fn read(&self) -> Result<Vec<RecordBatch>, DatasetError> {
        self.read_files(|_| true)
    }

    /// Reads the files whose partition satisfies `keep`.
    pub fn read_files(&self, keep: impl Fn(&DatasetFile) -> bool) -> Result<Vec<RecordBatch>, DatasetError> {
        let mut out = Vec::new();
        for f in self.files.iter().filter(|f| keep(f)) {
            out.extend(read_file(f)?);
        }
        Ok(out)
    }

    /// Reads the whole dataset into one batch (schema of the first file plus
    /// partition columns). An empty dataset gives an empty batch.
    pub fn read_table(&self) -> Result<RecordBatch, DatasetError> {
        let batches = self.read()?;
        let Some(first) = batches.first() else {
            return Ok(RecordBatch::new_empty(self.file_schema()?));
        };
        arrow_select::concat::concat_batches(&first.schema(), &batches)
            .map_err(|source| DatasetError::Arrow { context: format!("concatenating {}", self.root.display()), source })
    }
}

/// Reads one file, appending its partition values as constant UTF-8 columns.
pub fn read_file(f: &DatasetFile) -> Result<Vec<RecordBatch>, DatasetError> {
    let file = File::open(&f.path).map_err(DatasetError::io(&f.path))?;
    let reader = ParquetRecordBatchReaderBuilder::try_new(file)
        .and_then(|b| b.with_batch_size(64 * 1024).build())
        .map_err(DatasetError::parquet(&f.path))?;
    let mut out = Vec::new();
    for batch in reader {
        let batch = batch.map_err(|source| DatasetError::Arrow { context: f.path.display().to_string(), source })?;
        out.push(
            with_partition_columns(batch, &f.partition)
                .map_err(|source| DatasetError::Arrow { context: f.path.display().to_string(), source })?,
        );
    }
    Ok(out)
}

/// Reads at most the first `rows` rows of one file (e.g. to learn a list column's
/// length without reading a large file), with its partition columns.
pub fn read_file_head(f: &DatasetFile, rows: usize) -> Result<Option<RecordBatch>, DatasetError> {
    let file = File::open(&f.path).map_err(DatasetError::io(&f.path))?;
    let mut reader = ParquetRecordBatchReaderBuilder::try_new(file)
        .and_then(|b| b.with_batch_size(rows.max(1)).with_limit(rows).build())
        .map_err(DatasetError::parquet(&f.path))?;
    match reader.next() {
        None => Ok(None),
        Some(batch) => {
            let batch =
                batch.map_err(|source| DatasetError::Arrow { context: f.path.display().to_string(), source })?;
            Ok(Some(
                with_partition_columns(batch, &f.partition)
                    .map_err(|source| DatasetError::Arrow { context: f.path.display().to_string(), source })?,
            ))
        }
    }
}

fn with_partition_columns(
    batch: RecordBatch,
    partition: &[(String, String)],
) -> Result<RecordBatch, arrow_schema::ArrowError> {
    if partition.is_empty() {
        return Ok(batch);
    }
    let mut fields: Vec<Field> = batch.schema().fields().iter().map(|f| f.as_ref().clone()).collect();
    let mut columns: Vec<ArrayRef> = batch.columns().to_vec();
    for (k, v) in partition {
        if fields.iter().any(|f| f.name() == k) {
            continue; // the file already carries it (non-hive writers do this)
        }
        fields.push(Field::new(k, DataType::Utf8, false));
        columns.push(Arc::new(StringArray::from(vec![v.as_str(); batch.num_rows()])));
    }
    RecordBatch::try_new(Arc::new(Schema::new_with_metadata(fields, batch.schema().metadata().clone())), columns)
}

fn collect_parquet(root: &Path, dir: &Path, out: &mut Vec<DatasetFile>) -> Result<(), DatasetError> {
    for entry in std::fs::read_dir(dir).map_err(DatasetError::io(dir))? {
        let entry = entry.map_err(DatasetError::io(dir))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        // Hidden and underscore entries are metadata or in-flight writes
        // (`_manifest.json`, `.tmp`, Spark's `_SUCCESS`).
        if name.starts_with('.') || name.starts_with('_') {
            continue;
        }
        let path = entry.path();
        let kind = entry.file_type().map_err(DatasetError::io(&path))?;
        if kind.is_dir() {
            collect_parquet(root, &path, out)?;
        } else if name.ends_with(".parquet") {
            let rel = path.strip_prefix(root).expect("below root");
            let rel_path = rel.iter().map(|s| s.to_string_lossy()).collect::<Vec<_>>().join("/");
            let rel_dir = rel_path.rsplit_once('/').map(|(d, _)| d.to_string()).unwrap_or_default();
            out.push(DatasetFile { path, partition: parse_partition_path(&rel_dir), rel_path });
        }
    }
    Ok(())
}
