//! Dataset layer: round trip, atomicity, determinism, foreign files.

use arrow_array::{Array, Float64Array, RecordBatch, StringArray};
use arrow_schema::{DataType, Schema, SchemaRef};
use drilltwin::dataset::units::{field_unit, plain_field, si_field};
use drilltwin::dataset::{Dataset, DatasetError, DatasetWriter, InputRef, Manifest, Provenance, UNITS_KV_KEY};
use parquet::file::reader::{FileReader, SerializedFileReader};
use std::sync::Arc;

use crate::util::{Workdir, tree_bytes};

fn schema() -> SchemaRef {
    Arc::new(Schema::new(vec![
        plain_field("run_id", DataType::Utf8, "simulation run"),
        si_field("t_s", DataType::Float64, "time since run start"),
        si_field("surface_torque_nm", DataType::Float64, "surface torque"),
    ]))
}

fn batch(run: &str, n: usize, scale: f64) -> RecordBatch {
    let t: Vec<f64> = (0..n).map(|i| i as f64 * 0.01).collect();
    let q: Vec<f64> = t.iter().map(|t| scale * (t * 3.0).sin()).collect();
    RecordBatch::try_new(
        schema(),
        vec![
            Arc::new(StringArray::from(vec![run; n])),
            Arc::new(Float64Array::from(t)),
            Arc::new(Float64Array::from(q)),
        ],
    )
    .unwrap()
}

fn provenance(tag: &str) -> Provenance {
    Provenance::new(
        "simulate",
        serde_json::json!({ "tag": tag, "duration_s": 1.0 }),
        vec![InputRef { name: "file:strings/lab.toml".into(), content_hash: "abc".into() }],
    )
}

fn write_v(root: &std::path::Path, tag: &str, scale: f64) -> Manifest {
    let mut w = DatasetWriter::create(root, "surface", schema(), &["label"], provenance(tag)).unwrap();
    w.write(&["normal"], &batch("r1", 100, scale)).unwrap();
    w.write(&["stick_slip_high"], &batch("r2", 50, scale)).unwrap();
    w.write(&["normal"], &batch("r3", 25, scale)).unwrap();
    w.commit().unwrap()
}

#[test]
fn round_trip_with_partitions_and_metadata() {
    let wd = Workdir::new();
    let m = write_v(wd.path(), "a", 2.0);
    assert_eq!(m.rows, 175);
    assert_eq!(m.partition_keys, vec!["label"]);
    let parts: Vec<(&str, u64)> = m.partitions.iter().map(|p| (p.path.as_str(), p.rows)).collect();
    assert_eq!(parts, vec![("label=normal", 125), ("label=stick_slip_high", 50)]);
    assert!(wd.join("surface/label=normal/part-00000.parquet").is_file());
    assert_eq!(m.columns[2].unit.as_deref(), Some("N*m"));

    let ds = Dataset::open(&wd.join("surface")).unwrap();
    assert_eq!(ds.num_rows().unwrap(), 175);
    assert_eq!(ds.manifest.as_ref().unwrap(), &m);
    let file_schema = ds.file_schema().unwrap();
    assert_eq!(field_unit(file_schema.field_with_name("surface_torque_nm").unwrap()), Some("N*m"));
    assert_eq!(field_unit(file_schema.field_with_name("t_s").unwrap()), Some("s"));

    let table = ds.read_table().unwrap();
    assert_eq!(table.num_rows(), 175);
    let label = table.column_by_name("label").unwrap().as_any().downcast_ref::<StringArray>().unwrap();
    let run = table.column_by_name("run_id").unwrap().as_any().downcast_ref::<StringArray>().unwrap();
    // Files are read in path order and rows within a partition in write order.
    assert_eq!((label.value(0), run.value(0)), ("normal", "r1"));
    assert_eq!((label.value(100), run.value(100)), ("normal", "r3"));
    assert_eq!((label.value(174), run.value(174)), ("stick_slip_high", "r2"));
    let q = table.column_by_name("surface_torque_nm").unwrap().as_any().downcast_ref::<Float64Array>().unwrap();
    assert!((q.value(10) - 2.0 * (0.1f64 * 3.0).sin()).abs() < 1e-15);

    // Units are also in the file-level key-value metadata for DuckDB users.
    let f = std::fs::File::open(wd.join("surface/label=normal/part-00000.parquet")).unwrap();
    let reader = SerializedFileReader::new(f).unwrap();
    let kv = reader.metadata().file_metadata().key_value_metadata().unwrap();
    let units = kv.iter().find(|k| k.key == UNITS_KV_KEY).unwrap().value.clone().unwrap();
    assert!(units.contains(r#""surface_torque_nm":"N*m""#), "{units}");
}

#[test]
fn a_failed_writer_leaves_the_old_dataset_intact() {
    let wd = Workdir::new();
    let old = write_v(wd.path(), "a", 1.0);
    {
        let mut w = DatasetWriter::create(wd.path(), "surface", schema(), &["label"], provenance("b")).unwrap();
        w.write(&["normal"], &batch("r9", 10, 5.0)).unwrap();
        // A second batch with the wrong shape fails midway.
        let bad = RecordBatch::try_new(
            Arc::new(Schema::new(vec![plain_field("x", DataType::Utf8, "")])),
            vec![Arc::new(StringArray::from(vec!["?"])) as Arc<dyn Array>],
        )
        .unwrap();
        assert!(matches!(w.write(&["normal"], &bad), Err(DatasetError::Schema { .. })));
        // Dropped without commit.
    }
    let ds = Dataset::open(&wd.join("surface")).unwrap();
    assert_eq!(ds.manifest.as_ref().unwrap(), &old);
    assert_eq!(ds.read_table().unwrap().num_rows(), 175);
    let leftovers: Vec<_> = std::fs::read_dir(wd.path()).unwrap().flatten().map(|e| e.file_name()).collect();
    assert_eq!(leftovers, vec![std::ffi::OsString::from("surface")], "no temp dirs remain");
}

#[test]
fn a_killed_writers_leftovers_are_ignored_and_cleaned() {
    let wd = Workdir::new();
    let old = write_v(wd.path(), "a", 1.0);
    // What `kill -9` mid-write leaves: a temp sibling owned by a dead pid.
    let stale = wd.join(".surface.tmp-999999999-0/label=normal");
    std::fs::create_dir_all(&stale).unwrap();
    std::fs::write(stale.join("part-00000.parquet"), b"truncated").unwrap();
    assert_eq!(Dataset::open(&wd.join("surface")).unwrap().manifest.unwrap(), old);
    let new = write_v(wd.path(), "b", 1.0);
    assert_ne!(new.config_hash, old.config_hash);
    assert!(!wd.join(".surface.tmp-999999999-0").exists());
}

#[test]
fn same_inputs_give_identical_bytes() {
    let a = Workdir::new();
    let b = Workdir::new();
    let ma = write_v(a.path(), "a", 3.0);
    let mb = write_v(b.path(), "a", 3.0);
    assert_eq!(tree_bytes(a.path()), tree_bytes(b.path()));
    assert_eq!(ma.content_hash, mb.content_hash);
    // Only the timestamp may differ in the manifest.
    let strip = |m: &Manifest| Manifest { created_at: String::new(), ..m.clone() };
    assert_eq!(strip(&ma), strip(&mb));
    // Different data, different identity.
    let c = Workdir::new();
    assert_ne!(write_v(c.path(), "a", 4.0).content_hash, ma.content_hash);
}

#[test]
fn partition_key_in_file_schema_is_rejected() {
    let wd = Workdir::new();
    let err = DatasetWriter::create(wd.path(), "surface", schema(), &["run_id"], provenance("a")).err().unwrap();
    assert!(err.to_string().contains("partition key `run_id`"), "{err}");
}

#[test]
fn foreign_hive_directory_and_plain_file_open() {
    // Written with parquet directly, no manifest: what polars or pyarrow leave.
    let wd = Workdir::new();
    let dir = wd.join("foreign/trip=T1");
    std::fs::create_dir_all(&dir).unwrap();
    let file = std::fs::File::create(dir.join("data.parquet")).unwrap();
    let mut w = parquet::arrow::ArrowWriter::try_new(file, schema(), None).unwrap();
    w.write(&batch("x", 7, 1.0)).unwrap();
    w.close().unwrap();
    let ds = Dataset::open(&wd.join("foreign")).unwrap();
    assert!(ds.manifest.is_none());
    assert_eq!(ds.partition_keys(), vec!["trip"]);
    assert_eq!(ds.num_rows().unwrap(), 7);
    let t = ds.read_table().unwrap();
    assert_eq!(t.column_by_name("trip").unwrap().as_any().downcast_ref::<StringArray>().unwrap().value(0), "T1");
    let single = Dataset::open(&dir.join("data.parquet")).unwrap();
    assert_eq!(single.num_rows().unwrap(), 7);
}

#[test]
fn not_a_dataset_is_a_clear_error() {
    let wd = Workdir::new();
    std::fs::create_dir_all(wd.join("empty")).unwrap();
    let err = Dataset::open(&wd.join("empty")).unwrap_err();
    assert!(err.to_string().contains("no _manifest.json and no .parquet files"), "{err}");
    let err = Dataset::open(&wd.join("missing")).unwrap_err();
    assert!(err.to_string().contains("missing"), "{err}");
}

#[test]
fn a_tampered_dataset_is_detected() {
    let wd = Workdir::new();
    write_v(wd.path(), "a", 1.0);
    std::fs::remove_file(wd.join("surface/label=normal/part-00000.parquet")).unwrap();
    let err = Dataset::open(&wd.join("surface")).unwrap_err();
    assert!(err.to_string().contains("lists files"), "{err}");
}
