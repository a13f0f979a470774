//! Per-file reuse for `ingest`: rows of the stage's own previous outputs in the output root.
//!
//! The runner reruns `ingest` as soon as one recording is added, changed or removed (the file
//! set is one input). So that such a rerun costs only the changed files, the stage reads its
//! previous `recordings`, `recording_surface` and `recording_gaps` and copies the rows of every
//! file whose path and content SHA-256 are unchanged, provided the previous outputs were written
//! by the same stage configuration (config hash, which includes the crate version) and the same
//! mapping file content, and all three come from one run (identical recorded inputs). Only the
//! other files are parsed. Because rows are sorted by recording id everywhere and written in the
//! same per-recording batches as a fresh run, the result is byte-identical to a fresh run over
//! the same directory. Anything unexpected in the previous outputs (other schema, missing rows)
//! makes the affected file, or the whole batch, be processed afresh: reuse is an optimisation,
//! never a source of different results.

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::fs::File;
use std::path::{Path, PathBuf};

use arrow_array::{Array, RecordBatch, StringArray, UInt32Array};
use arrow_schema::SchemaRef;
use parquet::arrow::arrow_reader::{ParquetRecordBatchReader, ParquetRecordBatchReaderBuilder};

use crate::dataset::{Dataset, InputRef, Manifest, Provenance};
use crate::pipeline::StageError;
use crate::recordings::IngestStatus;

/// Previous outputs usable for per-item reuse: every one of `outputs` exists, was produced by
/// `stage` with this `config` (same config hash), all record the same inputs (one run wrote
/// them), and those inputs include every `required` input with the same content hash.
pub(crate) fn matching_previous(
    out: &Path,
    stage: &str,
    config: &serde_json::Value,
    outputs: &[&str],
    required: &[InputRef],
) -> Option<Vec<Dataset>> {
    let config_hash = Provenance::new(stage, config.clone(), Vec::new()).config_hash();
    let mut inputs: Option<Vec<InputRef>> = None;
    let mut sets = Vec::new();
    for o in outputs {
        let ds = Dataset::open(&out.join(o)).ok()?;
        let m: &Manifest = ds.manifest.as_ref()?;
        if m.stage != stage || m.config_hash != config_hash {
            return None;
        }
        match &inputs {
            None => inputs = Some(m.inputs.clone()),
            Some(i) if *i != m.inputs => return None,
            Some(_) => {}
        }
        sets.push(ds);
    }
    let inputs = inputs?;
    required.iter().all(|r| inputs.contains(r)).then_some(sets)
}

/// One row of the previous `recordings`.
#[derive(Debug, Clone)]
pub(crate) struct PreviousRow {
    /// Row index in [`PreviousIngest::recordings`].
    pub index: usize,
    pub trip_id: String,
    pub status: IngestStatus,
    pub error_kind: Option<String>,
    pub samples: i64,
}

/// The previous run's outputs, opened for copying rows.
pub(crate) struct PreviousIngest {
    /// The whole previous `recordings` table, with the current schema.
    pub recordings: RecordBatch,
    /// Rows by `(path, recording_id)`.
    rows: HashMap<(String, String), PreviousRow>,
    /// Previous `recording_gaps` row indices by recording id.
    gap_rows: HashMap<String, Vec<u32>>,
    gaps: RecordBatch,
    /// Forward-only readers over the previous `recording_surface`, by trip partition.
    surface: BTreeMap<String, SurfaceCursor>,
    surface_schema: SchemaRef,
}

/// Error kinds whose rows are never reused: they depend on more than the file's content.
const NOT_REUSED: &[&str] = &["io", "changed_since_listed", "changed_during_run"];

impl PreviousIngest {
    /// Opens the previous outputs (`[recordings, recording_surface, recording_gaps]` as returned
    /// by [`matching_previous`]); `None` when their schemas are not the current ones.
    pub fn open(
        sets: Vec<Dataset>,
        recordings_schema: SchemaRef,
        surface_schema: SchemaRef,
        gaps_schema: SchemaRef,
    ) -> Result<Option<PreviousIngest>, StageError> {
        let [recordings, surface, gaps]: [Dataset; 3] = sets.try_into().map_err(|_| StageError::Contract {
            stage: "ingest".into(),
            reason: "previous ingest outputs: expected three datasets".into(),
        })?;
        let Some(recordings) = read_as(&recordings, &recordings_schema)? else { return Ok(None) };
        let Some(gaps) = read_as(&gaps, &gaps_schema)? else { return Ok(None) };
        let s = |c: &str| recordings.column_by_name(c).and_then(|a| a.as_any().downcast_ref::<StringArray>());
        let (Some(id), Some(path), Some(trip), Some(status), Some(kind)) =
            (s("recording_id"), s("path"), s("trip_id"), s("status"), s("error_kind"))
        else {
            return Ok(None);
        };
        let samples = recordings
            .column_by_name("samples")
            .and_then(|a| a.as_any().downcast_ref::<arrow_array::Int64Array>())
            .ok_or_else(|| StageError::data("recordings", Some("samples"), None, "previous output without it"))?;
        let mut rows = HashMap::new();
        for i in 0..recordings.num_rows() {
            if id.is_null(i) || path.is_null(i) || trip.is_null(i) || status.is_null(i) {
                continue;
            }
            // A status this version does not know: the row is redone, not reused.
            let Ok(status) = status.value(i).parse::<IngestStatus>() else { continue };
            let row = PreviousRow {
                index: i,
                trip_id: trip.value(i).to_string(),
                status,
                error_kind: kind.is_valid(i).then(|| kind.value(i).to_string()),
                samples: samples.value(i),
            };
            rows.insert((path.value(i).to_string(), id.value(i).to_string()), row);
        }
        let mut gap_rows: HashMap<String, Vec<u32>> = HashMap::new();
        let gid =
            gaps.column_by_name("recording_id").and_then(|a| a.as_any().downcast_ref::<StringArray>()).ok_or_else(
                || StageError::data("recording_gaps", Some("recording_id"), None, "previous output without it"),
            )?;
        for i in 0..gaps.num_rows() {
            gap_rows.entry(gid.value(i).to_string()).or_default().push(i as u32);
        }
        let mut by_trip: BTreeMap<String, VecDeque<PathBuf>> = BTreeMap::new();
        for f in &surface.files {
            let Some((_, trip)) = f.partition.iter().find(|(k, _)| k == "trip_id") else { return Ok(None) };
            by_trip.entry(trip.clone()).or_default().push_back(f.path.clone());
        }
        let surface = by_trip.into_iter().map(|(t, files)| (t, SurfaceCursor::new(files))).collect();
        Ok(Some(PreviousIngest { recordings, rows, gap_rows, gaps, surface, surface_schema }))
    }

    /// The previous row of `path` with content `id`, if its outcome can be reused for trip
    /// `trip_id` (duplicates and content-independent failures are redone).
    pub fn reusable(&self, path: &str, id: &str, trip_id: &str) -> Option<&PreviousRow> {
        let row = self.rows.get(&(path.to_string(), id.to_string()))?;
        let kind_ok = row.error_kind.as_deref().is_none_or(|k| !NOT_REUSED.contains(&k));
        (row.trip_id == trip_id && row.status != IngestStatus::Duplicate && kind_ok).then_some(row)
    }

    /// The previous `recordings` row, `recording_gaps` rows and `recording_surface` rows of a
    /// reusable recording; `None` when the surface rows are not where and as many as expected.
    /// Calls must come in increasing recording-id order within a trip (the surface is read
    /// forward only).
    pub fn take(
        &mut self,
        row: &PreviousRow,
        id: &str,
    ) -> Result<Option<(RecordBatch, RecordBatch, Option<RecordBatch>)>, StageError> {
        let record = self.recordings.slice(row.index, 1);
        let indices = UInt32Array::from(self.gap_rows.get(id).cloned().unwrap_or_default());
        let gaps = arrow_select::take::take_record_batch(&self.gaps, &indices)?;
        if row.samples == 0 {
            return Ok(Some((record, gaps, None)));
        }
        let Some(cursor) = self.surface.get_mut(&row.trip_id) else { return Ok(None) };
        let Some(surface) = cursor.take(id, &self.surface_schema)? else { return Ok(None) };
        Ok((surface.num_rows() as i64 == row.samples).then_some((record, gaps, Some(surface))))
    }
}

/// A whole dataset read as one batch with `schema`; `None` when its columns differ.
fn read_as(ds: &Dataset, schema: &SchemaRef) -> Result<Option<RecordBatch>, StageError> {
    let t = ds.read_table()?;
    if t.num_rows() == 0 {
        return Ok(Some(RecordBatch::new_empty(schema.clone())));
    }
    if t.schema().fields().len() != schema.fields().len()
        || t.schema()
            .fields()
            .iter()
            .zip(schema.fields())
            .any(|(a, b)| a.name() != b.name() || a.data_type() != b.data_type())
    {
        return Ok(None);
    }
    Ok(Some(RecordBatch::try_new(schema.clone(), t.columns().to_vec())?))
}

/// Reads one trip partition of the previous `recording_surface` forward, recording by
/// recording (rows are sorted by recording id within a partition).
struct SurfaceCursor {
    files: VecDeque<PathBuf>,
    reader: Option<ParquetRecordBatchReader>,
    batch: Option<RecordBatch>,
    pos: usize,
}

impl SurfaceCursor {
    fn new(files: VecDeque<PathBuf>) -> Self {
        SurfaceCursor { files, reader: None, batch: None, pos: 0 }
    }

    /// Loads the next batch when the current one is used up; false at the end.
    fn advance(&mut self) -> Result<bool, StageError> {
        loop {
            if self.batch.as_ref().is_some_and(|b| self.pos < b.num_rows()) {
                return Ok(true);
            }
            self.batch = None;
            self.pos = 0;
            if let Some(r) = &mut self.reader {
                match r.next() {
                    Some(b) => {
                        self.batch = Some(b.map_err(|e| StageError::item("previous recording_surface", e))?);
                        continue;
                    }
                    None => self.reader = None,
                }
            }
            let Some(path) = self.files.pop_front() else { return Ok(false) };
            let file = File::open(&path).map_err(|e| StageError::io("opening", &path, e))?;
            let reader = ParquetRecordBatchReaderBuilder::try_new(file)
                .and_then(|b| b.with_batch_size(64 * 1024).build())
                .map_err(|e| StageError::file(&path, None, format!("not readable as Parquet: {e}")))?;
            self.reader = Some(reader);
        }
    }

    /// The rows of recording `id`, skipping earlier recordings; `None` when the next recording
    /// in the partition is a later one.
    fn take(&mut self, id: &str, schema: &SchemaRef) -> Result<Option<RecordBatch>, StageError> {
        let ids = |b: &RecordBatch| -> Result<StringArray, StageError> {
            b.column_by_name("recording_id").and_then(|a| a.as_any().downcast_ref::<StringArray>().cloned()).ok_or_else(
                || StageError::data("recording_surface", Some("recording_id"), None, "previous output without it"),
            )
        };
        let mut parts: Vec<RecordBatch> = Vec::new();
        while self.advance()? {
            let b = self.batch.as_ref().expect("advance loaded a batch");
            let col = ids(b)?;
            let mut i = self.pos;
            // Skip recordings before `id` (changed or removed since the previous run).
            while i < col.len() && parts.is_empty() && col.value(i) < id {
                i += 1;
            }
            let start = i;
            while i < col.len() && col.value(i) == id {
                i += 1;
            }
            if i > start {
                parts.push(b.slice(start, i - start));
            }
            let at_end = i == col.len();
            self.pos = i;
            if !at_end {
                break;
            }
        }
        if parts.is_empty() {
            return Ok(None);
        }
        let joined = arrow_select::concat::concat_batches(&parts[0].schema(), &parts)?;
        Ok(Some(RecordBatch::try_new(schema.clone(), joined.columns().to_vec())?))
    }
}
