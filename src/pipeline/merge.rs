//! `drilltwin merge`: the datasets of shard runs (`drilltwin run --shard i/n`)
//! → the datasets a single-machine run writes, byte for byte.
//!
//! Every shardable stage sorts the rows of each partition by its sort keys
//! ([`crate::stages::merge_order`]), and the dataset writer's bytes depend on
//! the sequence of rows only (see `dataset::writer`). The merge therefore
//! reads each partition of every shard, interleaves the shards' items by key
//! (an item's rows stay together, in their own order) and writes them with
//! the same writer: same partition directories, part names, Parquet bytes and
//! content hashes. Each merged manifest gets the provenance the complete run
//! would record: the shard removed from the config hash, inputs produced by
//! another merged dataset replaced by that dataset's merged content hash, all
//! other inputs (files, external datasets) as every shard recorded them.
//!
//! Refused, with the shard roots and items named: shard roots holding other
//! datasets than the rest, a shard index given twice or missing, shards of
//! different configurations, inputs or crate versions, an item (run,
//! recording) in two shards, and a shard dataset built from another version
//! of its shard's input than the one in its root.

use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::{Array, RecordBatch, StringArray};
use arrow_schema::{Schema, SchemaRef};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

use super::PipelineError;
use super::runner::OutputLock;
use crate::dataset::partition::parse_partition_path;
use crate::dataset::{DatasetError, DatasetWriter, InputRef, MANIFEST_FILE, Manifest, Provenance, Shard};

/// Where the sort keys of a stage's output come from: `(stage, dataset) → keys`
/// ([`crate::stages::merge_order`] for the shipped stages).
pub type MergeOrder = fn(&str, &str) -> Option<&'static [&'static str]>;

/// One merged dataset.
#[derive(Debug, Clone)]
pub struct MergedDataset {
    /// Dataset name.
    pub dataset: String,
    /// Producing stage.
    pub stage: String,
    /// Rows over all shards.
    pub rows: u64,
    /// Content hash of the merged dataset (that of the complete run).
    pub content_hash: String,
}

/// What a merge wrote.
#[derive(Debug, Clone)]
pub struct MergeSummary {
    /// Number of shards merged.
    pub shards: u32,
    /// Merged datasets, in the order they were written.
    pub datasets: Vec<MergedDataset>,
}

impl std::fmt::Display for MergeSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        writeln!(f, "merged {} shards", self.shards)?;
        writeln!(f, "{:<26} {:<10} {:>12}  content hash", "dataset", "stage", "rows")?;
        for d in &self.datasets {
            writeln!(f, "{:<26} {:<10} {:>12}  {}", d.dataset, d.stage, d.rows, &d.content_hash[..16])?;
        }
        Ok(())
    }
}

fn err(message: impl Into<String>) -> PipelineError {
    PipelineError::Merge { message: message.into() }
}

/// A shard root with its shard datasets.
struct ShardRoot {
    root: PathBuf,
    manifests: BTreeMap<String, Manifest>,
}

/// Merges the shard roots `shards` into output root `out`; see the module docs.
pub fn merge(out: &Path, shards: &[PathBuf], order: MergeOrder) -> Result<MergeSummary, PipelineError> {
    if shards.is_empty() {
        return Err(err("no shard roots given"));
    }
    let same = |a: &Path, b: &Path| a.canonicalize().ok().is_some_and(|a| b.canonicalize().ok() == Some(a));
    if let Some(r) = shards.iter().find(|r| same(r, out)) {
        return Err(err(format!("the output root {} is also a shard root; merge into another directory", r.display())));
    }
    let roots = shards.iter().map(|r| read_shard_root(r)).collect::<Result<Vec<_>, _>>()?;
    let roots = order_roots(roots)?;
    let names: Vec<String> = roots[0].manifests.keys().cloned().collect();
    for r in &roots[1..] {
        let other: Vec<String> = r.manifests.keys().cloned().collect();
        if other != names {
            return Err(err(format!(
                "shard roots hold different datasets: {} has {names:?}, {} has {other:?}",
                roots[0].root.display(),
                r.root.display()
            )));
        }
    }
    for name in &names {
        check_consistent(&roots, name, order)?;
    }
    let _lock = OutputLock::acquire(out)?;
    let mut merged: BTreeMap<String, Manifest> = BTreeMap::new();
    let mut summary = MergeSummary { shards: roots.len() as u32, datasets: Vec::new() };
    // Datasets read by other merged datasets first, so their merged hashes are known.
    while merged.len() < names.len() {
        let next = names
            .iter()
            .find(|n| {
                !merged.contains_key(*n)
                    && roots[0].manifests[*n]
                        .inputs
                        .iter()
                        .all(|i| !names.contains(&i.name) || merged.contains_key(&i.name))
            })
            .ok_or_else(|| err(format!("the shard datasets {names:?} read each other in a cycle")))?
            .clone();
        let m = merge_dataset(out, &roots, &next, &merged, order)?;
        summary.datasets.push(MergedDataset {
            dataset: next.clone(),
            stage: m.stage.clone(),
            rows: m.rows,
            content_hash: m.content_hash.clone(),
        });
        merged.insert(next, m);
    }
    Ok(summary)
}

/// The shard datasets of one root; anything with a manifest must be one.
fn read_shard_root(root: &Path) -> Result<ShardRoot, PipelineError> {
    let entries =
        std::fs::read_dir(root).map_err(|e| err(format!("cannot list shard root {}: {e}", root.display())))?;
    let mut manifests = BTreeMap::new();
    for entry in entries {
        let entry = entry.map_err(DatasetError::io(root))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.starts_with(['.', '_']) || !entry.path().join(MANIFEST_FILE).is_file() {
            continue; // run record, lock, report, temporaries
        }
        let m = Manifest::read(&entry.path())?;
        if m.shard.is_none() {
            return Err(err(format!(
                "{}: dataset `{name}` is not a shard dataset (written without --shard); merge only the roots of `drilltwin run --shard i/n`",
                root.display()
            )));
        }
        manifests.insert(name, m);
    }
    if manifests.is_empty() {
        return Err(err(format!("{}: no shard datasets (did its `drilltwin run --shard` finish?)", root.display())));
    }
    Ok(ShardRoot { root: root.to_path_buf(), manifests })
}

/// Sorts the roots by shard index and checks that they are shards 0..n of one split.
fn order_roots(mut roots: Vec<ShardRoot>) -> Result<Vec<ShardRoot>, PipelineError> {
    let shard_of = |r: &ShardRoot| -> Result<Shard, PipelineError> {
        let mut shards = r.manifests.iter().map(|(n, m)| (n, m.shard.expect("checked when read")));
        let (first_name, first) = shards.next().expect("a shard root has datasets");
        for (n, s) in shards {
            if s != first {
                return Err(err(format!(
                    "{}: dataset `{n}` is shard {s} but `{first_name}` is shard {first}",
                    r.root.display()
                )));
            }
        }
        Ok(first)
    };
    let mut by_index: BTreeMap<u32, (Shard, usize)> = BTreeMap::new();
    let count = shard_of(&roots[0])?.count;
    for (k, r) in roots.iter().enumerate() {
        let s = shard_of(r)?;
        if s.count != count {
            return Err(err(format!(
                "{} is shard {s} but {} is shard {} (different shard counts)",
                r.root.display(),
                roots[0].root.display(),
                shard_of(&roots[0])?
            )));
        }
        if let Some((_, j)) = by_index.insert(s.index, (s, k)) {
            return Err(err(format!(
                "shard roots {} and {} are both shard {s} (overlapping shards)",
                roots[j].root.display(),
                r.root.display()
            )));
        }
    }
    let missing: Vec<String> =
        (0..count).filter(|i| !by_index.contains_key(i)).map(|i| format!("{i}/{count}")).collect();
    if !missing.is_empty() {
        let given: Vec<String> =
            by_index.values().map(|(s, k)| format!("{} ({s})", roots[*k].root.display())).collect();
        return Err(err(format!("missing shard(s) {} (given: {})", missing.join(", "), given.join(", "))));
    }
    let mut slots: Vec<Option<ShardRoot>> = roots.drain(..).map(Some).collect();
    Ok(by_index.values().map(|(_, k)| slots[*k].take().expect("each root once")).collect())
}

/// Every shard of `name` comes from the same stage, configuration, crate version, schema and
/// inputs (other than the shard-local datasets), and the stage output has a merge order.
fn check_consistent(roots: &[ShardRoot], name: &str, order: MergeOrder) -> Result<(), PipelineError> {
    let first = &roots[0].manifests[name];
    if order(&first.stage, name).is_none() {
        return Err(err(format!(
            "dataset `{name}` of stage `{}` has no merge order (not a shardable output)",
            first.stage
        )));
    }
    if first.crate_version != env!("CARGO_PKG_VERSION") {
        return Err(err(format!(
            "{}: `{name}` was written by drilltwin {}, this is {}; merge with the version that ran the shards",
            roots[0].root.display(),
            first.crate_version,
            env!("CARGO_PKG_VERSION")
        )));
    }
    let names: BTreeSet<&String> = roots[0].manifests.keys().collect();
    let foreign = |m: &Manifest| -> Vec<InputRef> {
        m.inputs.iter().filter(|i| !names.contains(&i.name)).cloned().collect::<Vec<_>>()
    };
    for r in &roots[1..] {
        let m = &r.manifests[name];
        let differs = if m.stage != first.stage {
            Some("stage")
        } else if m.crate_version != first.crate_version {
            Some("crate version")
        } else if m.config != first.config {
            Some("configuration")
        } else if m.partition_keys != first.partition_keys {
            Some("partition keys")
        } else if m.columns != first.columns {
            Some("columns")
        } else if foreign(m) != foreign(first) {
            Some("inputs")
        } else {
            None
        };
        if let Some(what) = differs {
            return Err(err(format!(
                "dataset `{name}`: {} and {} differ in {what}; all shards must run the same pipeline on the same inputs",
                roots[0].root.display(),
                r.root.display()
            )));
        }
    }
    for r in roots {
        let m = &r.manifests[name];
        for i in m.inputs.iter().filter(|i| names.contains(&i.name)) {
            let local = &r.manifests[&i.name];
            if local.content_hash != i.content_hash {
                return Err(err(format!(
                    "{}: `{name}` was built from another `{}` than the one in this root (stale shard; rerun it)",
                    r.root.display(),
                    i.name
                )));
            }
        }
    }
    Ok(())
}

/// A run of rows of one item in one shard's partition.
struct Segment {
    key: Vec<Option<String>>,
    shard: usize,
    batch: usize,
    start: usize,
    len: usize,
}

fn merge_dataset(
    out: &Path,
    roots: &[ShardRoot],
    name: &str,
    merged: &BTreeMap<String, Manifest>,
    order: MergeOrder,
) -> Result<Manifest, PipelineError> {
    let first = &roots[0].manifests[name];
    let keys = order(&first.stage, name).expect("checked");
    let inputs = first
        .inputs
        .iter()
        .map(|i| match merged.get(&i.name) {
            Some(m) => m.as_input(),
            None => i.clone(),
        })
        .collect();
    let provenance = Provenance::new(&first.stage, first.config.clone(), inputs);
    let schema = file_schema(roots, name)?;
    let partition_keys: Vec<&str> = first.partition_keys.iter().map(String::as_str).collect();
    let mut writer = DatasetWriter::create(out, name, schema.clone(), &partition_keys, provenance)?;
    writer.set_failed_items(roots.iter().map(|r| r.manifests[name].failed_items).sum());
    writer.set_window_spec(first.window_spec.clone());
    let partitions: BTreeSet<&str> =
        roots.iter().flat_map(|r| r.manifests[name].partitions.iter().map(|p| p.path.as_str())).collect();
    // Which shard each item is in, over all partitions: an item in two shards means overlapping shards.
    let mut owner: BTreeMap<Vec<Option<String>>, usize> = BTreeMap::new();
    for partition in partitions {
        let values: Vec<String> = parse_partition_path(partition).into_iter().map(|(_, v)| v).collect();
        let values: Vec<&str> = values.iter().map(String::as_str).collect();
        let mut batches: Vec<Vec<RecordBatch>> = Vec::new();
        let mut segments: Vec<Segment> = Vec::new();
        for (k, r) in roots.iter().enumerate() {
            let m = &r.manifests[name];
            let dir = r.root.join(name);
            let mut shard_batches = Vec::new();
            for f in m.files.iter().filter(|f| parent_dir(&f.path) == partition) {
                shard_batches.extend(read_parquet(&dir.join(&f.path), &schema)?);
            }
            let mut last: Option<Vec<Option<String>>> = None;
            for (b, batch) in shard_batches.iter().enumerate() {
                let cols = keys
                    .iter()
                    .map(|c| {
                        batch.column_by_name(c).and_then(|a| a.as_any().downcast_ref::<StringArray>()).ok_or_else(
                            || err(format!("{}: `{name}` has no UTF-8 column `{c}` to merge by", r.root.display())),
                        )
                    })
                    .collect::<Result<Vec<_>, _>>()?;
                let key_at = |i: usize| -> Vec<Option<String>> {
                    cols.iter().map(|c| c.is_valid(i).then(|| c.value(i).to_string())).collect()
                };
                let same = |i: usize, j: usize| {
                    cols.iter().all(|c| c.is_valid(i) == c.is_valid(j) && (!c.is_valid(i) || c.value(i) == c.value(j)))
                };
                let mut start = 0;
                while start < batch.num_rows() {
                    let key = key_at(start);
                    let mut end = start + 1;
                    while end < batch.num_rows() && same(start, end) {
                        end += 1;
                    }
                    if last.as_ref().is_some_and(|l| *l > key) {
                        return Err(err(format!(
                            "{}: `{name}` partition `{partition}` is not sorted by {keys:?} (at {}); it was not written by a shard run of this version",
                            r.root.display(),
                            show(&key)
                        )));
                    }
                    if let Some(&j) = owner.get(&key)
                        && j != k
                    {
                        return Err(err(format!(
                            "{} `{}` is in shard roots {} and {} (overlapping shards)",
                            keys.join("/"),
                            show(&key),
                            roots[j].root.display(),
                            r.root.display()
                        )));
                    }
                    owner.insert(key.clone(), k);
                    last = Some(key.clone());
                    segments.push(Segment { key, shard: k, batch: b, start, len: end - start });
                    start = end;
                }
            }
            batches.push(shard_batches);
        }
        // Stable: one item's segments keep their shard order.
        segments.sort_by(|a, b| a.key.cmp(&b.key));
        for s in &segments {
            writer.write(&values, &batches[s.shard][s.batch].slice(s.start, s.len))?;
        }
    }
    let manifest = writer.commit()?;
    let expected: u64 = roots.iter().map(|r| r.manifests[name].rows).sum();
    if manifest.rows != expected {
        return Err(err(format!("`{name}`: merged {} rows but the shards hold {expected}", manifest.rows)));
    }
    Ok(manifest)
}

fn show(key: &[Option<String>]) -> String {
    key.iter().map(|k| k.as_deref().unwrap_or("<null>")).collect::<Vec<_>>().join(", ")
}

fn parent_dir(rel: &str) -> &str {
    rel.rsplit_once('/').map(|(d, _)| d).unwrap_or("")
}

/// The file schema (fields with their metadata, no file-level metadata, as stages build it) from
/// the first shard file of `name`; an empty dataset in every shard gets one rebuilt from the
/// manifest's columns, which is all its manifest records.
fn file_schema(roots: &[ShardRoot], name: &str) -> Result<SchemaRef, PipelineError> {
    for r in roots {
        if let Some(f) = r.manifests[name].files.first() {
            let path = r.root.join(name).join(&f.path);
            let file = File::open(&path).map_err(DatasetError::io(&path))?;
            let builder = ParquetRecordBatchReaderBuilder::try_new(file).map_err(DatasetError::parquet(&path))?;
            return Ok(Arc::new(Schema::new(builder.schema().fields().clone())));
        }
    }
    let columns = &roots[0].manifests[name].columns;
    let fields = columns
        .iter()
        .map(|c| {
            let data_type: arrow_schema::DataType = c.data_type.parse().map_err(|e| {
                err(format!("`{name}`: column `{}` has type `{}` that cannot be parsed: {e}", c.name, c.data_type))
            })?;
            let mut md = std::collections::HashMap::new();
            if let Some(u) = &c.unit {
                md.insert(crate::dataset::units::UNIT_KEY.to_string(), u.clone());
            }
            if !c.description.is_empty() {
                md.insert(crate::dataset::units::DESCRIPTION_KEY.to_string(), c.description.clone());
            }
            Ok(arrow_schema::Field::new(&c.name, data_type, true).with_metadata(md))
        })
        .collect::<Result<Vec<_>, PipelineError>>()?;
    Ok(Arc::new(Schema::new(fields)))
}

/// Reads one Parquet file with `schema` (the file's own, without partition columns).
fn read_parquet(path: &Path, schema: &SchemaRef) -> Result<Vec<RecordBatch>, PipelineError> {
    let file = File::open(path).map_err(DatasetError::io(path))?;
    let reader = ParquetRecordBatchReaderBuilder::try_new(file)
        .and_then(|b| b.with_batch_size(64 * 1024).build())
        .map_err(DatasetError::parquet(path))?;
    let mut out = Vec::new();
    for batch in reader {
        let batch = batch.map_err(|source| DatasetError::Arrow { context: path.display().to_string(), source })?;
        let batch = RecordBatch::try_new(schema.clone(), batch.columns().to_vec())
            .map_err(|source| DatasetError::Arrow { context: path.display().to_string(), source })?;
        out.push(batch);
    }
    Ok(out)
}
