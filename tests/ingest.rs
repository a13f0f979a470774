//! The `ingest` stage end to end: good, partial, corrupt and unmapped
//! recordings, units, gaps, determinism, caching, exit codes.

use std::path::Path;

use arrow_array::{Array, BooleanArray, Float64Array, Int64Array, ListArray, RecordBatch, StringArray};
use drilltwin::dataset::Dataset;
use drilltwin::pipeline::{self, RunOptions, StageRegistry, StageStatus, TomlSource, ValidPipeline};
use drilltwin::recordings::testing::{Comp, Layout, Payload, TestChannel, write_mcap};

use crate::util::{Workdir, tree_bytes};

/// 2023-11-14T22:13:20Z, a realistic epoch log time.
const T0_NS: u64 = 1_700_000_000_000_000_000;
const STEP_NS: u64 = 100_000_000; // 10 Hz

const MAPPING: &str = r#"
[alignment]
rate_hz = 10.0
gap_factor = 3.0
method = "linear"

[[channels]]
channel = "motor_current"
topic = "/mc"
field = "value"
unit = "A"

[[channels]]
channel = "rotary_speed"
topic = "/rs"
field = "data"
unit = "rpm"

[[channels]]
channel = "hook_load"
topic = "/hl"
field = "value"
unit = "kN"
"#;

/// A 10 s, 10 Hz recording: motor current 5 + 0.1 k A (JSON), rotary speed
/// 60 rpm (CDR Float64), hook load 100 kN (JSON). `skip` drops motor-current
/// samples with index in the range (a sensor dropout); `hook` false leaves the
/// hook-load topic out.
fn good(skip: std::ops::Range<u64>, hook: bool, layout: Layout) -> Vec<u8> {
    let n = 101u64;
    let t = |k: u64| T0_NS + k * STEP_NS;
    let mut chans = vec![
        TestChannel {
            topic: "/mc".into(),
            kind: "json",
            messages: (0..n)
                .filter(|k| !skip.contains(k))
                .map(|k| (t(k), Payload::Json(5.0 + 0.1 * k as f64)))
                .collect(),
        },
        TestChannel {
            topic: "/rs".into(),
            kind: "float64",
            messages: (0..n).map(|k| (t(k), Payload::Float64(60.0))).collect(),
        },
    ];
    if hook {
        chans.push(TestChannel {
            topic: "/hl".into(),
            kind: "json",
            messages: (0..n).map(|k| (t(k), Payload::Json(100.0))).collect(),
        });
    }
    write_mcap(&chans, layout)
}

const ZSTD: Layout = Layout { comp: Comp::Zstd, summary: true, chunks: true };
const NO_SUMMARY: Layout = Layout { comp: Comp::Lz4, summary: false, chunks: true };

fn put(wd: &Workdir, rel: &str, bytes: &[u8]) {
    let p = wd.join(rel);
    std::fs::create_dir_all(p.parent().unwrap()).unwrap();
    std::fs::write(p, bytes).unwrap();
}

/// rec/T1/{a,b}.mcap good (b has a 3 s motor-current dropout), rec/T1/partial.mcap
/// without hook load, rec/T2/corrupt.mcap (truncated), rec/T2/garbage.mcap,
/// rec/T2/unmapped.mcap (other topics), rec/ros/*.mcap (rosbag2 samples).
fn batch(wd: &Workdir) {
    put(wd, "rec/T1/a.mcap", &good(0..0, true, ZSTD));
    put(wd, "rec/T1/b.mcap", &good(31..60, true, NO_SUMMARY));
    put(wd, "rec/T1/partial.mcap", &good(0..0, false, ZSTD));
    let g = good(0..0, true, ZSTD);
    put(wd, "rec/T2/corrupt.mcap", &g[..g.len() / 2]);
    put(wd, "rec/T2/garbage.mcap", b"this is not an mcap file at all");
    let other = vec![TestChannel {
        topic: "/elsewhere".into(),
        kind: "json",
        messages: (0..10).map(|k| (T0_NS + k * STEP_NS, Payload::Json(1.0))).collect(),
    }];
    put(wd, "rec/T2/unmapped.mcap", &write_mcap(&other, ZSTD));
    let samples = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/mcap/rosbag2");
    for f in ["talker.mcap", "cdr_test_0.mcap", "only_topics.mcap"] {
        put(wd, &format!("rec/ros/{f}"), &std::fs::read(samples.join(f)).unwrap());
    }
    wd.write("map.toml", MAPPING);
}

fn pipeline_text(wd: &Workdir) -> String {
    format!(
        "[pipeline]\nname = \"t\"\n\n[stages.ingest]\nrecordings = {:?}\nmapping = {:?}\n",
        wd.join("rec").display().to_string(),
        wd.join("map.toml").display().to_string()
    )
}

fn run_lib(wd: &Workdir, text: &str) -> pipeline::RunSummary {
    let p =
        ValidPipeline::from_source(TomlSource { file: "t.toml".into(), text: text.into() }, &StageRegistry::builtin())
            .unwrap_or_else(|e| panic!("{e}"));
    pipeline::run(&p, &RunOptions::new(wd.join("out"))).unwrap_or_else(|e| panic!("{e}"))
}

fn table(wd: &Workdir, name: &str) -> RecordBatch {
    Dataset::open(&wd.join(&format!("out/{name}"))).unwrap().read_table().unwrap()
}

fn strs<'a>(b: &'a RecordBatch, c: &str) -> &'a StringArray {
    b.column_by_name(c).unwrap_or_else(|| panic!("no column {c}")).as_any().downcast_ref().unwrap()
}
fn f64s<'a>(b: &'a RecordBatch, c: &str) -> &'a Float64Array {
    b.column_by_name(c).unwrap_or_else(|| panic!("no column {c}")).as_any().downcast_ref().unwrap()
}
fn i64s<'a>(b: &'a RecordBatch, c: &str) -> &'a Int64Array {
    b.column_by_name(c).unwrap_or_else(|| panic!("no column {c}")).as_any().downcast_ref().unwrap()
}

/// Row index of the recording whose path ends with `name`.
fn row(b: &RecordBatch, name: &str) -> usize {
    let p = strs(b, "path");
    (0..b.num_rows()).find(|&i| p.value(i).ends_with(name)).unwrap_or_else(|| panic!("no row for {name}"))
}

#[test]
fn batch_with_bad_files_finishes_and_records_each_failure() {
    let wd = Workdir::new();
    batch(&wd);
    let summary = run_lib(&wd, &pipeline_text(&wd));
    // garbage, unmapped and the three rosbag2 samples; the cut file is recovered.
    assert_eq!(summary.failed_items(), 5, "{summary}");
    assert!(summary.to_string().contains("5 items failed"), "{summary}");

    let r = table(&wd, "recordings");
    assert_eq!(r.num_rows(), 9);
    let status = strs(&r, "status");
    let error = strs(&r, "error");
    let ids = strs(&r, "recording_id");
    for name in ["T1/a.mcap", "T1/b.mcap"] {
        let i = row(&r, name);
        assert_eq!(status.value(i), "ok", "{name}: {:?}", error.is_valid(i).then(|| error.value(i)));
        assert!(error.is_null(i));
        assert_eq!(strs(&r, "trip_id").value(i), "T1");
        // Independent oracle: sha256 of the bytes on disk.
        let bytes = std::fs::read(wd.join(&format!("rec/{name}"))).unwrap();
        assert_eq!(ids.value(i), drilltwin::dataset::hash::sha256_hex(&bytes));
        assert_eq!(i64s(&r, "start_time_ns").value(i), T0_NS as i64);
        assert_eq!(i64s(&r, "end_time_ns").value(i), (T0_NS + 100 * STEP_NS) as i64);
        assert!((f64s(&r, "duration_s").value(i) - 10.0).abs() < 1e-9);
        let ch = r.column_by_name("channels_found").unwrap().as_any().downcast_ref::<ListArray>().unwrap().value(i);
        let ch: Vec<&str> = ch.as_any().downcast_ref::<StringArray>().unwrap().iter().flatten().collect();
        assert_eq!(ch, ["motor_current", "rotary_speed", "hook_load"]);
        assert!((f64s(&r, "rotary_speed_rate_hz").value(i) - 10.0).abs() < 1e-6);
        assert!(f64s(&r, "surface_torque_rate_hz").is_null(i));
        assert_eq!(i64s(&r, "decode_failures").value(i), 0);
    }
    let a = row(&r, "T1/a.mcap");
    assert_eq!(i64s(&r, "messages").value(a), 303);
    assert_eq!(i64s(&r, "gaps").value(a), 0);
    let b = row(&r, "T1/b.mcap");
    assert_eq!(i64s(&r, "gaps").value(b), 1);
    // Samples 30 (3.0 s) and 60 (6.0 s) bracket the dropout.
    assert!((f64s(&r, "gap_s").value(b) - 3.0).abs() < 1e-6);

    let p = row(&r, "T1/partial.mcap");
    assert_eq!(status.value(p), "partial");
    assert!(error.value(p).contains("hook_load") && error.value(p).contains("/hl"), "{}", error.value(p));

    // Half a file: what its complete chunks hold is read, the cut is named with its offset.
    let c = row(&r, "T2/corrupt.mcap");
    assert_eq!((status.value(c), strs(&r, "error_kind").value(c)), ("recovered", "truncated"), "{}", error.value(c));
    assert!(error.value(c).contains("does not end with the MCAP magic"), "{}", error.value(c));
    assert!(i64s(&r, "recovered_to_byte").value(c) > 0);
    for (name, needle) in [
        ("T2/garbage.mcap", "not a valid MCAP"),
        ("T2/unmapped.mcap", "no mapped topics"),
        ("ros/talker.mcap", "no mapped topics"),
        ("ros/cdr_test_0.mcap", "no mapped topics"),
        ("ros/only_topics.mcap", "no mapped topics"),
    ] {
        let i = row(&r, name);
        assert_eq!(status.value(i), "failed", "{name}");
        let e = error.value(i);
        assert!(e.contains(needle), "{name}: {e}");
        let file = name.rsplit('/').next().unwrap();
        assert!(e.contains(file), "error must name the file: {e}");
        assert_eq!(i64s(&r, "samples").value(i), 0);
    }
    assert_eq!(strs(&r, "trip_id").value(row(&r, "ros/talker.mcap")), "ros");
    // talker.mcap's id is its published sha256 (REFERENCE.md §6 file).
    assert_eq!(
        ids.value(row(&r, "ros/talker.mcap")),
        "134c570d7713025b41cfc448519b376373e0c78bd57debadcb30186eaa3b111d"
    );

    // recording_surface: only ok/partial/recovered recordings, sorted by id then time.
    let s = table(&wd, "recording_surface");
    let sid = strs(&s, "recording_id");
    let good_ids: Vec<&str> = [a, b, p, c].iter().map(|&i| ids.value(i)).collect();
    assert!((0..s.num_rows()).all(|k| good_ids.contains(&sid.value(k))));
    // Within each trip partition (read here one after the other): by id, then by time.
    let t = f64s(&s, "t_s");
    let trip_of = |id: &str| {
        let i = (0..r.num_rows()).find(|&i| ids.value(i) == id && status.value(i) != "duplicate").unwrap();
        strs(&r, "trip_id").value(i).to_string()
    };
    for k in 1..s.num_rows() {
        let (x, y) = (sid.value(k - 1), sid.value(k));
        if trip_of(x) == trip_of(y) {
            assert!(x < y || (x == y && t.value(k - 1) < t.value(k)), "row {k}");
        }
    }
    let rs = f64s(&s, "rotary_speed_rad_s");
    let hl = f64s(&s, "hook_load_n");
    let mc = f64s(&s, "motor_current_a");
    let torque = f64s(&s, "surface_torque_nm");
    let gap = s.column_by_name("in_gap").unwrap().as_any().downcast_ref::<BooleanArray>().unwrap();
    let trip = strs(&s, "trip_id");
    for k in 0..s.num_rows() {
        // The recovered half file holds the first samples of the same signals, in its own trip.
        assert_eq!(trip.value(k), if sid.value(k) == ids.value(c) { "T2" } else { "T1" });
        // 60 rpm = 2π rad/s exactly by definition.
        assert!((rs.value(k) - std::f64::consts::TAU).abs() < 1e-9, "row {k}: {}", rs.value(k));
        // Surface torque is not mapped: null, never zero-filled.
        assert!(torque.is_null(k));
        if sid.value(k) == ids.value(p) {
            assert!(hl.is_null(k), "partial file has no hook load");
        } else {
            assert!((hl.value(k) - 100_000.0).abs() < 1e-6);
        }
        if sid.value(k) != ids.value(b) {
            assert!(!gap.value(k));
            // Linear 5 + 0.1·(10 t) A, exact on the shared grid.
            assert!((mc.value(k) - (5.0 + t.value(k))).abs() < 1e-9, "row {k}: t {} mc {}", t.value(k), mc.value(k));
        }
    }
    let rows_of = |id: &str| (0..s.num_rows()).filter(|&k| sid.value(k) == id).collect::<Vec<_>>();
    assert_eq!(rows_of(ids.value(a)).len(), 101);
    assert_eq!(i64s(&r, "samples").value(a), 101);
    // The dropout in b: every grid point strictly inside (3 s, 6 s) is null and
    // flagged; nothing outside it is.
    for k in rows_of(ids.value(b)) {
        let tk = t.value(k);
        if tk > 3.0 + 1e-6 && tk < 6.0 - 1e-6 {
            assert!(gap.value(k) && mc.is_null(k), "t {tk} should be in the gap");
            assert!(!rs.is_null(k), "other channels keep their values inside the gap");
        } else if !(3.0 - 1e-6..=6.0 + 1e-6).contains(&tk) {
            assert!(!gap.value(k) && !mc.is_null(k), "t {tk}");
            assert!((mc.value(k) - (5.0 + tk)).abs() < 1e-9);
        }
    }
    let g = table(&wd, "recording_gaps");
    assert_eq!(g.num_rows(), 1);
    assert_eq!(strs(&g, "channel").value(0), "motor_current");
    assert_eq!(strs(&g, "recording_id").value(0), ids.value(b));
    assert!((f64s(&g, "start_s").value(0) - 3.0).abs() < 1e-6 && (f64s(&g, "end_s").value(0) - 6.0).abs() < 1e-6);

    // Units are in the field metadata.
    let schema = Dataset::open(&wd.join("out/recording_surface")).unwrap().file_schema().unwrap();
    let unit = |c: &str| schema.field_with_name(c).unwrap().metadata().get("unit").cloned();
    assert_eq!(unit("rotary_speed_rad_s").as_deref(), Some("rad/s"));
    assert_eq!(unit("hook_load_n").as_deref(), Some("N"));
}

#[test]
fn unchanged_directory_is_cached_and_a_changed_or_added_file_reruns() {
    let wd = Workdir::new();
    put(&wd, "rec/T1/a.mcap", &good(0..0, true, ZSTD));
    wd.write("map.toml", MAPPING);
    let text = pipeline_text(&wd);
    let status = |s: &pipeline::RunSummary| s.stages[0].status;
    assert_eq!(status(&run_lib(&wd, &text)), StageStatus::Ran);
    assert_eq!(status(&run_lib(&wd, &text)), StageStatus::Cached);
    put(&wd, "rec/T1/b.mcap", &good(10..20, true, ZSTD));
    assert_eq!(status(&run_lib(&wd, &text)), StageStatus::Ran);
    assert_eq!(table(&wd, "recordings").num_rows(), 2);
    assert_eq!(status(&run_lib(&wd, &text)), StageStatus::Cached);
    put(&wd, "rec/T1/a.mcap", &good(0..0, false, ZSTD));
    assert_eq!(status(&run_lib(&wd, &text)), StageStatus::Ran);
    let r = table(&wd, "recordings");
    assert_eq!(strs(&r, "status").value(row(&r, "a.mcap")), "partial");
    // A changed mapping reruns too.
    wd.write("map.toml", &MAPPING.replace("rate_hz = 10.0", "rate_hz = 5.0"));
    assert_eq!(status(&run_lib(&wd, &text)), StageStatus::Ran);
}

#[test]
fn fail_on_error_stops_the_stage_and_writes_nothing() {
    let wd = Workdir::new();
    batch(&wd);
    let text = pipeline_text(&wd) + "fail_on_error = true\n";
    let p = ValidPipeline::from_source(TomlSource { file: "t.toml".into(), text }, &StageRegistry::builtin()).unwrap();
    let e = pipeline::run(&p, &RunOptions::new(wd.join("out"))).expect_err("must fail").to_string();
    assert!(e.contains("failed (fail_on_error = true; nothing written)"), "{e}");
    assert!(!wd.join("out/recordings").exists());
}

#[test]
fn bad_config_names_the_key() {
    let wd = Workdir::new();
    wd.write("map.toml", "[[channels]]\nchannel = \"nope\"\ntopic = \"/x\"\nfield = \"v\"\n");
    let text = format!(
        "[pipeline]\nname = \"t\"\n\n[stages.ingest]\nrecordings = \"rec\"\nmapping = {:?}\n",
        wd.join("map.toml").display().to_string()
    );
    let e = ValidPipeline::from_source(TomlSource { file: "t.toml".into(), text }, &StageRegistry::builtin())
        .err()
        .expect("bad mapping")
        .to_string();
    assert!(e.contains("t.toml:6") && e.contains("stages.ingest.mapping") && e.contains("channels[0]"), "{e}");
}

#[test]
fn binary_exit_codes_and_thread_count_independence() {
    let wd = Workdir::new();
    batch(&wd);
    let o = wd.drilltwin(&["--out", "o1", "--threads", "1", "ingest", "rec", "--mapping", "map.toml"]);
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("5 items failed"));
    let o = wd.drilltwin(&["--out", "o2", "--threads", "2", "ingest", "rec", "--mapping", "map.toml"]);
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(tree_bytes(&wd.join("o1")), tree_bytes(&wd.join("o2")));
    // A cached rerun over the same failed items exits like the first run, with the same count;
    // so does --force.
    for extra in [&[][..], &["--force"][..]] {
        let mut args = vec!["--out", "o1"];
        args.extend_from_slice(extra);
        args.extend(["ingest", "rec", "--mapping", "map.toml"]);
        let o = wd.drilltwin(&args);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
        let out = String::from_utf8_lossy(&o.stdout);
        assert!(out.contains("5 items failed"), "{args:?}: {out}");
        let cached = out.lines().any(|l| l.starts_with("ingest") && l.contains(" cached "));
        assert_eq!(cached, extra.is_empty(), "{args:?}: {out}");
    }

    // Only good files: exit 0.
    put(&wd, "good/T9/a.mcap", &good(0..0, true, ZSTD));
    let o = wd.drilltwin(&["--out", "o3", "ingest", "good", "--mapping", "map.toml"]);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));

    // Nothing can run: exit 2 naming the directory.
    let o = wd.drilltwin(&["--out", "o4", "ingest", "nowhere", "--mapping", "map.toml"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("nowhere"), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn trip_id_rules_and_explicit_file_lists() {
    let wd = Workdir::new();
    put(&wd, "rec/T1/day2/x.mcap", &good(0..0, true, ZSTD));
    put(&wd, "rec/top.mcap", &good(0..0, false, ZSTD));
    put(&wd, "rec/.hidden/skip.mcap", b"never read");
    put(&wd, "rec/T1/notes.txt", b"not a recording");
    wd.write("map.toml", MAPPING);
    let trips = |extra: &str, recordings: String| {
        let text = format!(
            "[pipeline]\nname = \"t\"\n\n[stages.ingest]\nrecordings = {recordings}\nmapping = {:?}\n{extra}",
            wd.join("map.toml").display().to_string()
        );
        let _ = std::fs::remove_dir_all(wd.join("out"));
        run_lib(&wd, &text);
        let r = table(&wd, "recordings");
        let mut v: Vec<(String, String)> = (0..r.num_rows())
            .map(|i| {
                let p = strs(&r, "path").value(i);
                // A directory's files are named relative to it; an explicit list keeps its paths.
                let p = p.find("rec/").map_or(p.to_string(), |at| p[at + 4..].to_string());
                (p, strs(&r, "trip_id").value(i).to_string())
            })
            .collect();
        v.sort();
        v
    };
    let dir = format!("{:?}", wd.join("rec").display().to_string());
    let s = |a: &str, b: &str| (a.to_string(), b.to_string());
    assert_eq!(trips("", dir.clone()), [s("T1/day2/x.mcap", "T1/day2"), s("top.mcap", "rec")]);
    assert_eq!(trips("trip_id = \"file_stem\"\n", dir.clone()), [s("T1/day2/x.mcap", "x"), s("top.mcap", "top")]);
    assert_eq!(trips("trip_id = { constant = \"K7\" }\n", dir), [s("T1/day2/x.mcap", "K7"), s("top.mcap", "K7")]);
    let list = format!("[{:?}]", wd.join("rec/T1/day2/x.mcap").display().to_string());
    assert_eq!(trips("", list), [s("T1/day2/x.mcap", "day2")]);
    // The surface dataset is partitioned by the (escaped) trip id.
    assert!(wd.join("out/recording_surface/trip_id=day2").is_dir());
}

#[test]
fn undecodable_and_nan_messages_are_counted_and_the_file_is_partial() {
    let wd = Workdir::new();
    let n = 50u64;
    let t = |k: u64| T0_NS + k * STEP_NS;
    let chans = vec![
        TestChannel {
            topic: "/mc".into(),
            kind: "json",
            messages: (0..n)
                .map(|k| {
                    let p = match k {
                        10 => Payload::Raw(b"{not json".to_vec()),
                        11 => Payload::Raw(br#"{"value": "high"}"#.to_vec()),
                        _ => Payload::Json(5.0),
                    };
                    (t(k), p)
                })
                .collect(),
        },
        TestChannel {
            topic: "/rs".into(),
            kind: "float64",
            messages: (0..n).map(|k| (t(k), Payload::Float64(if k == 20 { f64::NAN } else { 30.0 }))).collect(),
        },
        TestChannel {
            topic: "/hl".into(),
            kind: "json",
            messages: (0..n).map(|k| (t(k), Payload::Json(1.0))).collect(),
        },
    ];
    put(&wd, "rec/T1/noisy.mcap", &write_mcap(&chans, ZSTD));
    wd.write("map.toml", MAPPING);
    let summary = run_lib(&wd, &pipeline_text(&wd));
    assert_eq!(summary.failed_items(), 0, "partial is not a failure");
    let r = table(&wd, "recordings");
    assert_eq!(strs(&r, "status").value(0), "partial");
    assert_eq!(i64s(&r, "decode_failures").value(0), 3);
    assert_eq!(i64s(&r, "decoded_messages").value(0), 3 * 50 - 3);
    let e = strs(&r, "error").value(0);
    assert!(e.contains("3 mapped messages did not decode") && e.contains("/mc"), "{e}");
    // A single missing sample is not a gap (interval 0.2 s < 3 x 0.1 s): interpolated, never NaN.
    let s = table(&wd, "recording_surface");
    let rs = f64s(&s, "rotary_speed_rad_s");
    assert_eq!(rs.null_count(), 0);
    assert!((0..s.num_rows()).all(|k| (rs.value(k) - std::f64::consts::PI).abs() < 1e-9));
}

/// A file written message by message in the given order (log times need not be
/// sorted), one JSON channel `/mc` with `message_encoding`, uncompressed chunks.
fn in_order(times: &[u64], message_encoding: &str, value: impl Fn(usize) -> String) -> Vec<u8> {
    let mut w = mcap::WriteOptions::new()
        .compression(None)
        .chunk_size(Some(4096))
        .create(std::io::Cursor::new(Vec::new()))
        .unwrap();
    let sid = w.add_schema("drilltwin/Scalar", "jsonschema", b"{}").unwrap();
    let cid = w.add_channel(sid, "/mc", message_encoding, &Default::default()).unwrap();
    for (k, &t) in times.iter().enumerate() {
        let h = mcap::records::MessageHeader { channel_id: cid, sequence: k as u32, log_time: t, publish_time: t };
        w.write_to_known_channel(&h, value(k).as_bytes()).unwrap();
    }
    w.finish().unwrap();
    w.into_inner().into_inner()
}

/// Deterministic byte positions (xorshift, fixed seed) in `lo..hi`.
fn positions(seed: u64, n: usize, lo: usize, hi: usize) -> Vec<usize> {
    let mut x = seed;
    (0..n)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            lo + (x % (hi - lo) as u64) as usize
        })
        .collect()
}

#[test]
fn damaged_corpus_gets_one_row_per_file_with_a_specific_reason_and_good_files_still_succeed() {
    let wd = Workdir::new();
    wd.write("map.toml", MAPPING);
    const UNCOMPRESSED: Layout = Layout { comp: Comp::None, summary: true, chunks: true };
    let sources = [
        ("zstd", good(0..0, true, ZSTD)),
        ("none", good(0..0, true, UNCOMPRESSED)),
        ("nosum", good(0..0, true, NO_SUMMARY)),
    ];
    // file -> expected error_kind of a failed row; None = may be ok, partial or failed (any known kind).
    let mut expect: Vec<(String, Option<&str>)> = Vec::new();
    let mut add = |wd: &Workdir, name: String, bytes: &[u8], kind: Option<&'static str>| {
        put(wd, &format!("rec/bad/{name}"), bytes);
        expect.push((name, kind));
    };
    for (tag, g) in &sources {
        put(&wd, &format!("rec/good/{tag}.mcap"), g);
        // Truncated: the tail (and its trailing magic) is gone, wherever the cut falls.
        for cut in [16, 100, g.len() / 3, g.len() / 2, g.len() - 30, g.len() - 1] {
            add(&wd, format!("trunc_{tag}_{cut}.mcap"), &g[..cut], Some("truncated"));
        }
        // Bit flips at seeded positions anywhere between the magics: any outcome but a panic.
        for (i, p) in positions(0x5eed + tag.len() as u64, 8, 8, g.len() - 8).into_iter().enumerate() {
            let mut b = g.clone();
            b[p] ^= 1 << (i % 8);
            add(&wd, format!("flip_{tag}_{p}.mcap"), &b, None);
        }
    }
    // Bit flips inside CRC-protected chunk data (uncompressed chunks carry a CRC of their
    // records): the CRC check must catch a changed digit of a JSON value.
    let (_, plain) = &sources[1];
    let needle = b"\"value\":5.5";
    let at = plain.windows(needle.len()).position(|w| w == needle).expect("JSON payload in the plain chunk");
    for (i, off) in [9usize, 10].into_iter().enumerate() {
        let mut b = plain.clone();
        b[at + off] ^= 1 << i;
        add(&wd, format!("crcflip_{off}.mcap"), &b, Some("corrupt_crc"));
    }
    // Wrong schema: /mc carries CDR Float64, the mapping reads a JSON field `value`;
    // /rs carries an unknown ROS type.
    let wrong = write_mcap(
        &[
            TestChannel { topic: "/mc".into(), kind: "float64", messages: vec![(T0_NS, Payload::Float64(1.0))] },
            TestChannel { topic: "/rs".into(), kind: "thing", messages: vec![(T0_NS, Payload::Raw(vec![0, 1, 0, 0]))] },
        ],
        ZSTD,
    );
    add(&wd, "wrong_schema.mcap".into(), &wrong, Some("bad_field"));
    let unknown_type = write_mcap(
        &[TestChannel { topic: "/rs".into(), kind: "thing", messages: vec![(T0_NS, Payload::Raw(vec![0, 1, 0, 0]))] }],
        ZSTD,
    );
    add(&wd, "unknown_schema.mcap".into(), &unknown_type, Some("unsupported_encoding"));
    let times: Vec<u64> = (0..20).map(|k| T0_NS + k * STEP_NS).collect();
    add(
        &wd,
        "unknown_encoding.mcap".into(),
        &in_order(&times, "msgpack", |_| "\u{81}".into()),
        Some("unsupported_encoding"),
    );
    add(&wd, "empty.mcap".into(), b"", Some("empty"));
    add(&wd, "no_messages.mcap".into(), &write_mcap(&[], ZSTD), Some("empty"));
    add(
        &wd,
        "all_nan.mcap".into(),
        &write_mcap(
            &[TestChannel {
                topic: "/rs".into(),
                kind: "float64",
                messages: (0..10).map(|k| (T0_NS + k * STEP_NS, Payload::Float64(f64::NAN))).collect(),
            }],
            ZSTD,
        ),
        Some("nothing_decoded"),
    );
    add(&wd, "garbage.mcap".into(), b"\x89MCAP0\r\nnot really\x89MCAP0\r\n", None);
    add(
        &wd,
        "far_apart.mcap".into(),
        &in_order(&[T0_NS, T0_NS + 1_000_000_000_000_000_000], "json", |_| r#"{"value":1}"#.into()),
        Some("align"),
    );
    // Partial, with their reason category: time running backwards, NaN values.
    let mut back = times.clone();
    back.swap(5, 12);
    put(&wd, "rec/partial/backwards.mcap", &in_order(&back, "json", |k| format!(r#"{{"value":{k}}}"#)));
    let nan = write_mcap(
        &[
            TestChannel {
                topic: "/mc".into(),
                kind: "json",
                messages: (0..20).map(|k| (T0_NS + k * STEP_NS, Payload::Json(1.0))).collect(),
            },
            TestChannel {
                topic: "/rs".into(),
                kind: "float64",
                messages: (0..20)
                    .map(|k| (T0_NS + k * STEP_NS, Payload::Float64(if k == 3 { f64::NAN } else { 60.0 })))
                    .collect(),
            },
            TestChannel {
                topic: "/hl".into(),
                kind: "json",
                messages: (0..20).map(|k| (T0_NS + k * STEP_NS, Payload::Json(1.0))).collect(),
            },
        ],
        ZSTD,
    );
    put(&wd, "rec/partial/nan.mcap", &nan);

    let summary = run_lib(&wd, &pipeline_text(&wd));
    let r = table(&wd, "recordings");
    let n_files = expect.len() + sources.len() + 2;
    assert_eq!(r.num_rows(), n_files, "every file gets exactly one row");
    let (status, kind, error) = (strs(&r, "status"), strs(&r, "error_kind"), strs(&r, "error"));
    const KINDS: [&str; 14] = [
        "io",
        "empty",
        "not_mcap",
        "truncated",
        "corrupt",
        "corrupt_crc",
        "too_large",
        "unsupported_encoding",
        "bad_field",
        "nothing_decoded",
        "no_mapped_topics",
        "align",
        "decode_failures",
        "missing_channel",
    ];
    let mut failed = 0;
    for i in 0..r.num_rows() {
        let path = strs(&r, "path").value(i);
        if status.value(i) == "failed" {
            failed += 1;
            assert!(KINDS.contains(&kind.value(i)), "{path}: unknown kind {}", kind.value(i));
            assert!(error.value(i).contains(path.rsplit('/').next().unwrap()), "{path}: {}", error.value(i));
        }
    }
    assert_eq!(summary.failed_items(), failed);
    let dup_of = strs(&r, "duplicate_of");
    for (name, want) in &expect {
        let mut i = row(&r, &format!("bad/{name}"));
        if status.value(i) == "duplicate" {
            // Equal bytes (e.g. the first 16 bytes of two layouts): judged by the first path's row.
            let first = dup_of.value(i).to_string();
            assert_ne!(first, strs(&r, "path").value(i));
            i = row(&r, &first);
        }
        if let Some(want) = want {
            // A cut file is read up to its last complete record (`recovered`) or, when nothing
            // usable precedes the cut, fails; either way the kind names the cut.
            let ok_status = if *want == "truncated" { &["failed", "recovered"][..] } else { &["failed"][..] };
            assert!(
                ok_status.contains(&status.value(i)),
                "{name}: {} {:?}",
                status.value(i),
                error.is_valid(i).then(|| error.value(i))
            );
            assert_eq!(kind.value(i), *want, "{name}: {}", error.value(i));
        }
    }
    for (tag, _) in &sources {
        let i = row(&r, &format!("good/{tag}.mcap"));
        assert_eq!(status.value(i), "ok", "{tag}");
        assert!(kind.is_null(i) && error.is_null(i));
        assert_eq!(i64s(&r, "samples").value(i), 101);
    }
    let i = row(&r, "partial/backwards.mcap");
    assert_eq!((status.value(i), kind.value(i)), ("partial", "missing_channel"), "{}", error.value(i));
    assert!(error.value(i).contains("time runs backwards on topic /mc"), "{}", error.value(i));
    let i = row(&r, "partial/nan.mcap");
    assert_eq!((status.value(i), kind.value(i)), ("partial", "non_finite_values"), "{}", error.value(i));
    assert!(error.value(i).contains("non-finite value NaN"), "{}", error.value(i));
}

fn run_into(wd: &Workdir, text: &str, out: &str) -> pipeline::RunSummary {
    let p =
        ValidPipeline::from_source(TomlSource { file: "t.toml".into(), text: text.into() }, &StageRegistry::builtin())
            .unwrap_or_else(|e| panic!("{e}"));
    pipeline::run(&p, &RunOptions::new(wd.join(out))).unwrap_or_else(|e| panic!("{e}"))
}

/// The ingest stage's note: (processed, reused, duplicates).
fn counts(s: &pipeline::RunSummary) -> (u64, u64, u64) {
    let st = s.stages.iter().find(|st| st.stage == "ingest").expect("ingest ran");
    assert_eq!(st.status, StageStatus::Ran, "{s}");
    let note = st.notes.first().unwrap_or_else(|| panic!("no note: {s}"));
    let num = |what: &str| -> u64 {
        let i = note.find(what).unwrap_or_else(|| panic!("{what} in {note}"));
        note[..i].trim_end().rsplit([' ', ',', ':']).next().unwrap().parse().unwrap()
    };
    (num(" processed"), num(" reused"), num(" duplicates"))
}

/// The rerun's datasets equal, byte for byte, those of a fresh run over the same directory.
fn assert_same_as_fresh(wd: &Workdir, text: &str, fresh: &str) {
    let _ = std::fs::remove_dir_all(wd.join(fresh));
    let s = run_into(wd, text, fresh);
    assert_eq!(counts(&s).1, 0, "a fresh run reuses nothing");
    assert_eq!(tree_bytes(&wd.join("out")), tree_bytes(&wd.join(fresh)));
    for d in ["recordings", "recording_surface", "recording_gaps"] {
        let m = |o: &str| Dataset::open(&wd.join(o).join(d)).unwrap().manifest.unwrap().content_hash;
        assert_eq!(m("out"), m(fresh), "{d}");
    }
}

#[test]
fn rerun_reuses_unchanged_files_and_equals_a_fresh_run() {
    let wd = Workdir::new();
    put(&wd, "rec/T1/a.mcap", &good(0..0, true, ZSTD));
    put(&wd, "rec/T1/b.mcap", &good(31..60, true, NO_SUMMARY)); // has a gap
    put(&wd, "rec/T1/partial.mcap", &good(0..0, false, ZSTD));
    put(&wd, "rec/T2/c.mcap", &good(5..6, true, ZSTD));
    put(&wd, "rec/T2/d.mcap", &good(70..90, true, ZSTD)); // has a gap
    let g = good(0..0, true, ZSTD);
    put(&wd, "rec/T2/corrupt.mcap", &g[..12]); // cut inside its Header: nothing to recover
    wd.write("map.toml", MAPPING);
    let text = pipeline_text(&wd);
    let s = run_into(&wd, &text, "out");
    assert_eq!(counts(&s), (6, 0, 0));
    assert_eq!(s.failed_items(), 1);

    // One file changed: only it is parsed again; the reused failure still counts.
    put(&wd, "rec/T1/b.mcap", &good(40..45, true, ZSTD));
    let s = run_into(&wd, &text, "out");
    assert_eq!(counts(&s), (1, 5, 0), "{s}");
    assert_eq!(s.failed_items(), 1);
    assert_same_as_fresh(&wd, &text, "fresh1");

    // One file removed: its rows disappear, nothing is parsed.
    std::fs::remove_file(wd.join("rec/T2/c.mcap")).unwrap();
    let s = run_into(&wd, &text, "out");
    assert_eq!(counts(&s), (0, 5, 0));
    let r = table(&wd, "recordings");
    assert_eq!(r.num_rows(), 5);
    assert!(!strs(&r, "path").iter().flatten().any(|p| p.ends_with("c.mcap")));
    assert_same_as_fresh(&wd, &text, "fresh2");

    // One file added (in a new trip): only it is parsed.
    put(&wd, "rec/T3/e.mcap", &good(1..3, true, NO_SUMMARY));
    let s = run_into(&wd, &text, "out");
    assert_eq!(counts(&s), (1, 5, 0));
    assert_same_as_fresh(&wd, &text, "fresh3");

    // A changed mapping reuses nothing.
    wd.write("map.toml", &MAPPING.replace("gap_factor = 3.0", "gap_factor = 4.0"));
    let s = run_into(&wd, &text, "out");
    assert_eq!(counts(&s), (6, 0, 0));
    assert_same_as_fresh(&wd, &text, "fresh4");

    // --force reruns the stage, still reusing (the outputs are the same either way).
    let p =
        ValidPipeline::from_source(TomlSource { file: "t.toml".into(), text: text.clone() }, &StageRegistry::builtin())
            .unwrap();
    let mut opts = RunOptions::new(wd.join("out"));
    opts.force = true;
    let s = pipeline::run(&p, &opts).unwrap();
    assert_eq!(counts(&s), (0, 6, 0));
    assert!(s.to_string().contains("0 processed, 6 reused"), "{s}");
    assert_same_as_fresh(&wd, &text, "fresh5");
}

#[test]
fn damaged_previous_outputs_are_not_reused() {
    let wd = Workdir::new();
    put(&wd, "rec/T1/a.mcap", &good(0..0, true, ZSTD));
    put(&wd, "rec/T1/b.mcap", &good(31..60, true, ZSTD));
    wd.write("map.toml", MAPPING);
    let text = pipeline_text(&wd);
    run_into(&wd, &text, "out");
    // The surface was rewritten by another run (other inputs recorded than in `recordings`):
    // the three outputs no longer come from one run, so everything is parsed again.
    let m = wd.join("out/recording_surface/_manifest.json");
    let j = std::fs::read_to_string(&m).unwrap();
    let v: serde_json::Value = serde_json::from_str(&j).unwrap();
    let mut v2 = v.clone();
    v2["inputs"][0]["content_hash"] = serde_json::Value::String("0".repeat(64));
    std::fs::write(&m, serde_json::to_string_pretty(&v2).unwrap()).unwrap();
    put(&wd, "rec/T1/c.mcap", &good(1..2, true, ZSTD));
    let s = run_into(&wd, &text, "out");
    assert_eq!(counts(&s), (3, 0, 0));
    assert_same_as_fresh(&wd, &text, "fresh");
}

#[test]
fn duplicate_content_is_ingested_once_under_the_first_path() {
    let wd = Workdir::new();
    let a = good(0..0, true, ZSTD);
    put(&wd, "rec/T1/a.mcap", &a);
    put(&wd, "rec/T2/copy.mcap", &a);
    put(&wd, "rec/T1/z_copy.mcap", &a);
    put(&wd, "rec/T1/b.mcap", &good(31..60, true, ZSTD));
    wd.write("map.toml", MAPPING);
    let text = pipeline_text(&wd);
    let s = run_into(&wd, &text, "out");
    assert_eq!(counts(&s), (2, 0, 2));
    assert_eq!(s.failed_items(), 0, "a duplicate is not a failure");
    let r = table(&wd, "recordings");
    let first = "T1/a.mcap".to_string();
    let ia = row(&r, "T1/a.mcap");
    assert_eq!(strs(&r, "status").value(ia), "ok");
    assert!(strs(&r, "duplicate_of").is_null(ia));
    let id = strs(&r, "recording_id").value(ia).to_string();
    for name in ["T2/copy.mcap", "T1/z_copy.mcap"] {
        let i = row(&r, name);
        assert_eq!(strs(&r, "status").value(i), "duplicate");
        assert_eq!(strs(&r, "recording_id").value(i), id);
        assert_eq!(strs(&r, "duplicate_of").value(i), first);
        assert_eq!(i64s(&r, "samples").value(i), 0);
        assert!(strs(&r, "error_kind").is_null(i));
    }
    // The content's surface rows are written once, in the first path's trip.
    let surface = Dataset::open(&wd.join("out/recording_surface")).unwrap();
    let ids = surface.read_table().unwrap();
    let n = strs(&ids, "recording_id").iter().filter(|v| *v == Some(id.as_str())).count();
    assert_eq!(n as i64, i64s(&r, "samples").value(ia));
    assert_eq!(n, 101, "10 s at 10 Hz, both ends included");
    assert!(surface.partitions().iter().all(|p| p != "trip_id=T2"), "{:?}", surface.partitions());

    // The first path removed: the next copy in path order takes over, as in a fresh run.
    std::fs::remove_file(wd.join("rec/T1/a.mcap")).unwrap();
    let s = run_into(&wd, &text, "out");
    assert_eq!(counts(&s), (1, 1, 1));
    let r = table(&wd, "recordings");
    let i = row(&r, "T1/z_copy.mcap");
    assert_eq!(strs(&r, "status").value(i), "ok");
    assert_eq!(strs(&r, "duplicate_of").value(row(&r, "T2/copy.mcap")), "T1/z_copy.mcap");
    assert_same_as_fresh(&wd, &text, "fresh");
}

/// A mapping of the source tree given by its absolute path, as `bench/bulk_post_trip.sh` and
/// users' pipelines name `datasets/mappings/*.toml`: the manifests record it by its path inside
/// the tree, and the reuse check must look for that name (it once looked for the absolute path,
/// and so reused nothing on any rerun).
#[test]
fn a_source_tree_mapping_named_by_absolute_path_is_reused() {
    let wd = Workdir::new();
    let json = |topic: &str, v: f64| TestChannel {
        topic: topic.into(),
        kind: "json",
        messages: (0..1001u64).map(|k| (T0_NS + k * 1_000_000, Payload::Json(v))).collect(),
    };
    let file = |v: f64| write_mcap(&[json("/surface/rotary_speed", v), json("/surface/hook_load", 1e3 * v)], ZSTD);
    put(&wd, "rec/T1/a.mcap", &file(7.0));
    put(&wd, "rec/T1/b.mcap", &file(9.0));
    let mapping = Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/mappings/drilltwin_export.toml");
    assert!(mapping.is_absolute());
    let text = format!(
        "[pipeline]\nname = \"t\"\n\n[stages.ingest]\nrecordings = {:?}\nmapping = {:?}\n",
        wd.join("rec").display().to_string(),
        mapping.display().to_string()
    );
    assert_eq!(counts(&run_into(&wd, &text, "out")), (2, 0, 0));
    put(&wd, "rec/T1/b.mcap", &file(11.0));
    assert_eq!(counts(&run_into(&wd, &text, "out")), (1, 1, 0));
    assert_same_as_fresh(&wd, &text, "fresh");
}

#[test]
fn reused_recordings_longer_than_one_read_batch_equal_a_fresh_run() {
    // 70,001 rows at 1 kHz: more than the 65,536-row batches the previous surface is read in,
    // so the reused rows of one recording are joined from two batches.
    let wd = Workdir::new();
    wd.write("map.toml", &MAPPING.replace("rate_hz = 10.0", "rate_hz = 1000.0"));
    let long = |offset: f64| {
        let t = |k: u64| T0_NS + k * 1_000_000;
        let chan = |topic: &str, kind: &'static str, v: &dyn Fn(u64) -> Payload| TestChannel {
            topic: topic.into(),
            kind,
            messages: (0..70_001u64).map(|k| (t(k), v(k))).collect(),
        };
        write_mcap(
            &[
                chan("/mc", "json", &|k| Payload::Json(offset + (k % 97) as f64)),
                chan("/rs", "float64", &|_| Payload::Float64(60.0)),
                chan("/hl", "json", &|_| Payload::Json(100.0)),
            ],
            ZSTD,
        )
    };
    put(&wd, "rec/T1/long1.mcap", &long(0.0));
    put(&wd, "rec/T1/long2.mcap", &long(1.0));
    put(&wd, "rec/T1/short.mcap", &good(0..0, true, ZSTD));
    let text = pipeline_text(&wd);
    assert_eq!(counts(&run_into(&wd, &text, "out")), (3, 0, 0));
    put(&wd, "rec/T1/short.mcap", &good(3..9, true, ZSTD));
    assert_eq!(counts(&run_into(&wd, &text, "out")), (1, 2, 0));
    let r = table(&wd, "recordings");
    assert_eq!(i64s(&r, "samples").value(row(&r, "long1.mcap")), 70_001);
    assert_same_as_fresh(&wd, &text, "fresh");
}

/// The official MCAP conformance suite as one batch, with a mapping of topic `example` (the
/// suite's topic) to one channel. The suite's payloads are a few made-up bytes in a made-up
/// encoding (`a`), so the honest outcome of a file with messages is that its channel is found
/// and routed, and then refused by the decoder (`unsupported_encoding`); a file without
/// messages is `empty`. No spec-valid file may come out `corrupt` or lose its channel
/// (`no_mapped_topics`), as 108 of them did before the reader resolved records from anywhere.
#[test]
fn the_mcap_conformance_suite_reaches_the_decoder_or_is_empty() {
    let wd = Workdir::new();
    wd.write("map.toml", "[[channels]]\nchannel = \"motor_current\"\ntopic = \"example\"\nfield = \"value\"\n");
    let suite = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/mcap/conformance");
    let text = format!(
        "[pipeline]\nname = \"t\"\n\n[stages.ingest]\nrecordings = {:?}\nmapping = {:?}\n",
        suite.display().to_string(),
        wd.join("map.toml").display().to_string()
    );
    run_lib(&wd, &text);
    let r = table(&wd, "recordings");
    assert_eq!(r.num_rows(), 416);
    let (path, status, kind) = (strs(&r, "path"), strs(&r, "status"), strs(&r, "error_kind"));
    for i in 0..r.num_rows() {
        let p = path.value(i);
        // Batch-relative names: `<group>/<file>`.
        assert!(!p.starts_with('/') && p.matches('/').count() == 1, "{p}");
        let json = std::fs::read_to_string(suite.join(p).with_extension("json")).unwrap();
        let has_messages = json.contains("\"Message\"");
        let want = if has_messages { "unsupported_encoding" } else { "empty" };
        assert_eq!((status.value(i), kind.value(i)), ("failed", want), "{p}: {}", strs(&r, "error").value(i));
    }
}

#[test]
fn recordings_inside_an_output_dataset_of_ingest_are_refused_not_overwritten() {
    // An export directory named like ingest's `recordings` dataset, in the same output root:
    // committing that dataset would replace the directory and the recordings with it.
    let wd = Workdir::new();
    put(&wd, "out/recordings/T1/a.mcap", &good(0..0, true, ZSTD));
    wd.write("map.toml", MAPPING);
    let text = format!(
        "[pipeline]\nname = \"t\"\n\n[stages.ingest]\nrecordings = {:?}\nmapping = {:?}\n",
        wd.join("out/recordings").display().to_string(),
        wd.join("map.toml").display().to_string()
    );
    let p = ValidPipeline::from_source(TomlSource { file: "t.toml".into(), text }, &StageRegistry::builtin()).unwrap();
    let e = format!("{:#}", pipeline::run(&p, &RunOptions::new(wd.join("out"))).unwrap_err());
    assert!(e.contains("lies inside") && e.contains("recordings"), "{e}");
    assert!(wd.join("out/recordings/T1/a.mcap").exists(), "the recording is still there");
}
