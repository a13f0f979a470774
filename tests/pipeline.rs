//! Pipeline runner: config errors, ordering, caching, interruption.

use drilltwin::dataset::{Dataset, Manifest};
use drilltwin::pipeline::{PipelineError, RunOptions, StageStatus, TomlSource, ValidPipeline, run};
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use crate::util::{Workdir, test_registry, tree_bytes};

fn pipeline_text(partitions: i64, offset: i64, scale: i64, sleep_ms: u64) -> String {
    format!(
        "[pipeline]\nname = \"t\"\n\n[stages.sum]\nscale = {scale}\n\n[stages.count]\npartitions = {partitions}\nrows = 50\noffset = {offset}\nsleep_ms = {sleep_ms}\n"
    )
}

fn load(text: &str) -> Result<ValidPipeline, PipelineError> {
    ValidPipeline::from_source(TomlSource { file: "p.toml".into(), text: text.into() }, &test_registry())
}

fn statuses(text: &str, opts: &RunOptions) -> Vec<(String, StageStatus)> {
    run(&load(text).unwrap(), opts).unwrap().stages.into_iter().map(|s| (s.stage, s.status)).collect()
}

use StageStatus::{Cached, Ran};

#[test]
fn stages_run_in_dependency_order() {
    // `sum` is declared first but reads what `count` writes.
    let p = load(&pipeline_text(2, 0, 1, 0)).unwrap();
    assert_eq!(p.stage_names(), vec!["count", "sum"]);
}

#[test]
fn cache_hits_misses_and_invalidation() {
    let wd = Workdir::new();
    let opts = RunOptions::new(wd.join("out"));
    let text = pipeline_text(3, 0, 1, 0);
    assert_eq!(statuses(&text, &opts), vec![("count".into(), Ran), ("sum".into(), Ran)]);
    assert_eq!(statuses(&text, &opts), vec![("count".into(), Cached), ("sum".into(), Cached)]);

    // A downstream config change reruns only downstream.
    let text2 = pipeline_text(3, 0, 2, 0);
    assert_eq!(statuses(&text2, &opts), vec![("count".into(), Cached), ("sum".into(), Ran)]);

    // An upstream change reruns upstream, and downstream because its input hash changed.
    let text3 = pipeline_text(3, 7, 2, 0);
    assert_eq!(statuses(&text3, &opts), vec![("count".into(), Ran), ("sum".into(), Ran)]);

    // --force reruns all; --from reruns the named stage and its dependents.
    let forced = RunOptions { force: true, ..opts.clone() };
    assert_eq!(statuses(&text3, &forced), vec![("count".into(), Ran), ("sum".into(), Ran)]);
    let from = RunOptions { from: Some("sum".into()), ..opts.clone() };
    assert_eq!(statuses(&text3, &from), vec![("count".into(), Cached), ("sum".into(), Ran)]);

    // An upstream rerun that reproduces the same bytes keeps downstream cached.
    let from_count = RunOptions { from: Some("count".into()), ..opts.clone() };
    let summary = run(&load(&text3).unwrap(), &from_count).unwrap();
    assert_eq!(summary.stages[0].status, Ran);
    assert_eq!(summary.stages[1].status, Ran, "--from forces downstream too");

    // Deleting an output's manifest is a miss.
    std::fs::remove_file(wd.join("out/totals/_manifest.json")).unwrap();
    assert_eq!(statuses(&text3, &opts), vec![("count".into(), Cached), ("sum".into(), Ran)]);
}

#[test]
fn a_changed_input_file_invalidates_the_cache() {
    let wd = Workdir::new();
    let input = wd.write("in.txt", "one");
    let opts = RunOptions::new(wd.join("out"));
    let text = format!(
        "[pipeline]\nname='t'\n[stages.count]\npartitions=1\nrows=2\ninput_file={:?}\n",
        input.display().to_string()
    );
    assert_eq!(statuses(&text, &opts), vec![("count".into(), Ran)]);
    assert_eq!(statuses(&text, &opts), vec![("count".into(), Cached)]);
    std::fs::write(&input, "two").unwrap();
    assert_eq!(statuses(&text, &opts), vec![("count".into(), Ran)]);
    let m = Manifest::read(&wd.join("out/numbers")).unwrap();
    assert!(m.inputs[0].name.starts_with("file:"), "{:?}", m.inputs);
}

#[test]
fn summary_reports_rows_and_status() {
    let wd = Workdir::new();
    let s = run(&load(&pipeline_text(2, 0, 1, 0)).unwrap(), &RunOptions::new(wd.join("out"))).unwrap();
    assert_eq!(s.stages[0].rows, 100);
    let text = s.to_string();
    assert!(text.contains("2 stages: 2 ran, 0 cached; 101 rows written"), "{text}");
}

fn config_error(text: &str) -> (Option<usize>, String, String) {
    match load(text) {
        Err(PipelineError::Config { line, key, message, .. }) => (line, key, message),
        Err(e) => panic!("expected a config error, got {e}"),
        Ok(_) => panic!("expected a config error"),
    }
}

#[test]
fn unknown_key_names_file_key_and_line() {
    let (line, key, msg) = config_error("[pipeline]\nname='t'\n[stages.count]\npartitions=1\nrows=2\nrowz=3\n");
    assert_eq!(line, Some(6));
    assert_eq!(key, "stages.count");
    assert!(msg.contains("rowz"), "{msg}");
    let err = load("[pipeline]\nname='t'\n[stages.count]\npartitions=1\nrows=2\nrowz=3\n").err().unwrap();
    assert!(err.to_string().starts_with("p.toml:6: `stages.count`"), "{err}");
}

#[test]
fn wrong_type_names_the_line() {
    let (line, _, msg) = config_error("[pipeline]\nname='t'\n[stages.count]\npartitions='many'\nrows=2\n");
    assert_eq!(line, Some(4));
    assert!(msg.contains("expected i64"), "{msg}");
}

#[test]
fn out_of_range_value_names_key_and_line() {
    let (line, key, msg) = config_error("[pipeline]\nname='t'\n[stages.count]\npartitions=1\nrows=-2\n");
    assert_eq!((line, key.as_str()), (Some(5), "stages.count.rows"));
    assert!(msg.contains("must not be negative"), "{msg}");
    let (line, key, _) = config_error("[pipeline]\nname='t'\n[stages.count]\npartitions=0\nrows=2\n");
    assert_eq!((line, key.as_str()), (Some(4), "stages.count.partitions"));
}

#[test]
fn unknown_stage_and_tables_are_errors() {
    let (line, key, msg) = config_error("[pipeline]\nname='t'\n[stages.simulat]\nx=1\n");
    assert_eq!((line, key.as_str()), (Some(3), "stages.simulat"));
    assert!(msg.contains("unknown stage") && msg.contains("count"), "{msg}");
    let (line, key, _) = config_error("[pipeline]\nname='t'\n[stage.count]\nx=1\n");
    assert_eq!((line, key.as_str()), (Some(3), "stage"));
    let (_, key, _) = config_error("[stages.count]\npartitions=1\nrows=1\n");
    assert_eq!(key, "pipeline");
    let (line, _, msg) = config_error("[pipeline]\nname='t'\nseeed=3\n");
    assert_eq!(line, Some(3));
    assert!(msg.contains("seeed"), "{msg}");
    let (line, _, _) = config_error("[pipeline]\nname='t'\n[stages.count\n");
    assert_eq!(line, Some(3), "a TOML syntax error is located too");
}

#[test]
fn missing_input_dataset_is_a_clear_error() {
    let wd = Workdir::new();
    let p = load("[pipeline]\nname='t'\n[stages.sum]\n").unwrap();
    let err = run(&p, &RunOptions::new(wd.join("out"))).unwrap_err();
    assert!(err.to_string().contains("needs dataset `numbers`"), "{err}");
}

#[test]
fn unknown_from_stage_is_an_error() {
    let wd = Workdir::new();
    let p = load(&pipeline_text(1, 0, 1, 0)).unwrap();
    let opts = RunOptions { from: Some("nope".into()), ..RunOptions::new(wd.join("out")) };
    assert!(matches!(run(&p, &opts), Err(PipelineError::UnknownFrom { .. })));
}

#[test]
fn two_runs_on_one_output_root_exclude_each_other() {
    let wd = Workdir::new();
    let _held = drilltwin::pipeline::OutputLock::acquire(&wd.join("out")).unwrap();
    let err = run(&load(&pipeline_text(1, 0, 1, 0)).unwrap(), &RunOptions::new(wd.join("out"))).unwrap_err();
    assert!(err.to_string().contains("locked by another drilltwin process"), "{err}");
}

const CHILD_OUT: &str = "DRILLTWIN_TEST_CHILD_OUT";
const CHILD_PIPELINE: &str = "DRILLTWIN_TEST_CHILD_PIPELINE";

/// Entry point of the child process that the kill test starts and kills.
#[test]
#[ignore = "run only as the child of interrupted_run_then_rerun_equals_uninterrupted"]
fn child_run_pipeline() {
    let (Ok(out), Ok(text)) = (std::env::var(CHILD_OUT), std::env::var(CHILD_PIPELINE)) else {
        return;
    };
    run(&load(&text).unwrap(), &RunOptions::new(out)).unwrap();
}

fn wait_for_tmp_part(out: &Path, dataset: &str, deadline: Duration) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < deadline {
        if let Ok(entries) = std::fs::read_dir(out) {
            for e in entries.flatten() {
                let name = e.file_name().to_string_lossy().to_string();
                if name.starts_with(&format!(".{dataset}.tmp-"))
                    && std::fs::read_dir(e.path()).map(|d| d.count() >= 2).unwrap_or(false)
                {
                    return true;
                }
            }
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    false
}

#[test]
fn interrupted_run_then_rerun_equals_uninterrupted() {
    let wd = Workdir::new();
    let out = wd.join("out");
    // A complete earlier version of the dataset, which the kill must not harm.
    run(&load(&pipeline_text(4, 1, 1, 0)).unwrap(), &RunOptions::new(&out)).unwrap();
    let before = Manifest::read(&out.join("numbers")).unwrap();

    // Partitions of more than one writer chunk (8192 rows), so that each reaches the disk before the
    // stage sleeps: smaller ones are only written at commit, too briefly for the kill to land mid-write.
    let big = |t: String| t.replace("rows = 50", "rows = 9000");
    let text = big(pipeline_text(8, 0, 1, 150));
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args(["pipeline::child_run_pipeline", "--exact", "--ignored", "--nocapture"])
        .env(CHILD_OUT, &out)
        .env(CHILD_PIPELINE, &text)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    assert!(wait_for_tmp_part(&out, "numbers", Duration::from_secs(60)), "child never started writing");
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();

    // The old dataset is still complete and readable.
    let ds = Dataset::open(&out.join("numbers")).unwrap();
    assert_eq!(ds.manifest.as_ref().unwrap(), &before);
    assert_eq!(ds.read_table().unwrap().num_rows(), 200);

    // Rerun to completion and compare with an uninterrupted run elsewhere.
    let fast = big(pipeline_text(8, 0, 1, 0));
    let resumed = run(&load(&fast).unwrap(), &RunOptions::new(&out)).unwrap();
    assert!(resumed.stages.iter().all(|s| s.status == StageStatus::Ran));
    let clean = wd.join("clean");
    run(&load(&fast).unwrap(), &RunOptions::new(&clean)).unwrap();
    assert_eq!(tree_bytes(&out), tree_bytes(&clean));
}

#[test]
fn only_runs_the_stage_and_its_upstream() {
    let wd = Workdir::new();
    let text = pipeline_text(2, 0, 1, 0);
    let only_count = RunOptions { only: Some("count".into()), ..RunOptions::new(wd.join("out")) };
    let s = run(&load(&text).unwrap(), &only_count).unwrap();
    assert_eq!(s.stages.iter().map(|s| s.stage.as_str()).collect::<Vec<_>>(), vec!["count"]);
    assert!(!wd.join("out/totals").exists());
    let only_sum = RunOptions { only: Some("sum".into()), ..RunOptions::new(wd.join("out")) };
    let s = run(&load(&text).unwrap(), &only_sum).unwrap();
    assert_eq!(
        s.stages.iter().map(|s| (s.stage.as_str(), s.status)).collect::<Vec<_>>(),
        vec![("count", Cached), ("sum", Ran)]
    );
}
