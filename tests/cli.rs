//! The shipped binary: run, inspect, errors and exit codes.

use crate::util::Workdir;

fn stdout(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}
fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn run_without_arguments_runs_the_builtin_quickstart() {
    let wd = Workdir::new();
    let o = wd.drilltwin(&["run"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("pipeline `quickstart`"), "{}", stdout(&o));
    // The run ends with the report: every section, inline figures for the three
    // evaluated noise levels and two signal panels for each measured label.
    let report = || std::fs::read_to_string(wd.join("out/report/index.html")).expect("report written by run");
    let html = report();
    let images = crate::report::check_structure(&html);
    let figures = wd.join("out/figures");
    let confusion = std::fs::read_dir(&figures)
        .unwrap()
        .filter(|e| e.as_ref().unwrap().file_name().to_string_lossy().ends_with(".svg"));
    let labels = drilltwin::dataset::Dataset::open(&wd.join("out/surface")).unwrap().partitions().len();
    // At least: the confusion matrices, two signal panels per label, the stress-range chart.
    assert!(images > confusion.count() + 2 * labels, "{images} images for {labels} labels");
    assert!(html.contains("confusion matrix, noise dropout_0.3"), "fault level's matrix missing");
    for stage in ["simulate", "features", "train", "evaluate", "fatigue"] {
        assert!(html.contains(&format!("<td>{stage}</td><td>ran</td>")), "{stage} not shown as ran");
    }
    assert!(html.contains("damage_rates/_manifest.json") && html.contains("content_hash"));
    // A second run is fully cached, and the report says so.
    let o = wd.drilltwin(&["run"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stdout(&o).contains(" ran "), "{}", stdout(&o));
    let html = report();
    assert!(!html.contains("<td>ran</td>") && html.contains("<td>evaluate</td><td>cached</td>"));
    // `drilltwin report` rewrites it from the same outputs.
    std::fs::remove_file(wd.join("out/report/index.html")).unwrap();
    let o = wd.drilltwin(&["report"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(report().contains("<td>evaluate</td><td>cached</td>"));
}

#[test]
fn a_bad_pipeline_file_exits_2_naming_file_key_and_line() {
    let wd = Workdir::new();
    wd.write("bad.toml", "[pipeline]\nname = 'x'\n\n[stages.nosuchstage]\nfoo = 1\n");
    let o = wd.drilltwin(&["run", "bad.toml"]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("bad.toml:4") && e.contains("stages.nosuchstage") && e.contains("unknown stage"), "{e}");
}

#[test]
fn a_missing_pipeline_file_exits_2() {
    let wd = Workdir::new();
    let o = wd.drilltwin(&["run", "nope.toml"]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("nope.toml"), "{e}");
    // The OS error is said once, not once per level of the error chain.
    assert_eq!(e.matches("No such file or directory").count(), 1, "{e}");
}

#[test]
fn inspect_shows_schema_units_rows_and_partitions_of_a_foreign_file() {
    use arrow_array::{Float64Array, RecordBatch};
    use arrow_schema::{DataType, Field, Schema};
    use std::sync::Arc;
    let wd = Workdir::new();
    let dir = wd.join("hive/label=normal");
    std::fs::create_dir_all(&dir).unwrap();
    let schema = Arc::new(Schema::new(vec![Field::new("hook_load_n", DataType::Float64, false)]));
    let b = RecordBatch::try_new(schema.clone(), vec![Arc::new(Float64Array::from(vec![1.0, 2.0, 3.0]))]).unwrap();
    let mut w =
        parquet::arrow::ArrowWriter::try_new(std::fs::File::create(dir.join("x.parquet")).unwrap(), schema, None)
            .unwrap();
    w.write(&b).unwrap();
    w.close().unwrap();
    let o = wd.drilltwin(&["inspect", "hive", "--head", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = stdout(&o);
    assert!(s.contains("rows      3"), "{s}");
    assert!(s.contains("partitioned by label"), "{s}");
    assert!(s.contains("hook_load_n") && s.contains("N (from name)"), "{s}");
    assert!(s.contains("manifest  none"), "{s}");
    let o = wd.drilltwin(&["inspect", "hive/label=normal/x.parquet"]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn inspect_of_a_non_dataset_exits_2() {
    let wd = Workdir::new();
    let o = wd.drilltwin(&["inspect", "nothing_here"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("nothing_here"), "{}", stderr(&o));
}

/// Copies `from` into `to` recursively.
fn copy_dir(from: &std::path::Path, to: &std::path::Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).unwrap();
        }
    }
}

/// Identity from content: run ids, seeds and every stored path come from what the inputs
/// contain, never from where they are. One run has its inputs in the working directory
/// (relative `datasets/...` paths), the other runs from an empty directory (the built-in
/// quickstart then reads the source checkout's files by absolute path), each into its own
/// output root; every data file (Parquet, exported MCAP, figures, metrics) is byte-identical.
#[test]
fn the_quickstart_gives_the_same_bytes_from_any_directory_and_output_root() {
    let here = Workdir::new();
    copy_dir(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets"), &here.join("datasets"));
    let o = here.drilltwin(&["--quiet", "--out", "runs/first", "run", "--no-report"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let elsewhere = Workdir::new();
    let o = elsewhere.drilltwin(&["--quiet", "--out", "other_root", "run", "--no-report"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let a = crate::util::tree_bytes(&here.join("runs/first"));
    let b = crate::util::tree_bytes(&elsewhere.join("other_root"));
    let names = |t: &[(String, Vec<u8>)]| t.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>();
    assert_eq!(names(&a), names(&b), "the same files");
    assert!(a.iter().filter(|(n, _)| n.ends_with(".parquet")).count() > 50, "a real run");
    let differ: Vec<&String> = a.iter().zip(&b).filter(|(x, y)| x.1 != y.1).map(|(x, _)| &x.0).collect();
    assert!(differ.is_empty(), "{} files differ: {differ:?}", differ.len());
}
