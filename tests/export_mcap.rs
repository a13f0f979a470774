//! `export_mcap` and `drilltwin export-mcap`: simulate → export → ingest round trip,
//! metadata, the owned export directory, and the command line.

use std::collections::BTreeMap;
use std::path::Path;

use arrow_array::{Array, Float64Array, Int64Array, RecordBatch, StringArray, cast::AsArray};
use drilltwin::dataset::Dataset;
use drilltwin::dataset::hash::sha256_hex;
use drilltwin::pipeline::{self, RunOptions, StageRegistry, StageStatus, TomlSource, ValidPipeline};
use drilltwin::recordings::McapFile;

use crate::util::Workdir;

fn crate_path(p: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p).display().to_string()
}

const RATE_HZ: f64 = 500.0;

/// Three labels, one short run each, with sensor noise (so values are not smooth),
/// exported with downhole truth and ingested back at the simulation rate: the shipped mapping
/// (a 1 kHz grid) with `alignment_rate_hz` in its place.
fn pipeline_text(_wd: &Workdir, export_extra: &str) -> String {
    format!(
        r#"[pipeline]
name = "rt"
seed = 11
[stages.simulate]
string = "{}"
scenarios = "{}"
runs_per_scenario = 1
warmup_s = 0.5
duration_s = 1.0
sample_rate_hz = {RATE_HZ}
labels = ["normal", "stick_slip_high", "whirl_high"]
[stages.simulate.sensor_noise]
motor_current = {{ gaussian = {{ std = 0.2 }} }}
hook_load = {{ gaussian = {{ std = 20.0 }} }}

[stages.export_mcap]
trip = "T1"
downhole = true
{export_extra}

[stages.ingest]
recordings = {{ dataset = "exported_recordings" }}
mapping = {:?}
alignment_rate_hz = {RATE_HZ}
"#,
        crate_path("datasets/strings/lab_rig.toml"),
        crate_path("datasets/scenarios/lab_rig.toml"),
        crate_path("datasets/mappings/drilltwin_export.toml"),
    )
}

fn run_text(wd: &Workdir, text: &str) -> pipeline::RunSummary {
    let p =
        ValidPipeline::from_source(TomlSource { file: "rt.toml".into(), text: text.into() }, &StageRegistry::builtin())
            .unwrap_or_else(|e| panic!("{e}"));
    pipeline::run(&p, &RunOptions::new(wd.join("out"))).unwrap_or_else(|e| panic!("{e}"))
}

fn table(wd: &Workdir, name: &str) -> RecordBatch {
    Dataset::open(&wd.join(&format!("out/{name}"))).unwrap().read_table().unwrap()
}
fn strs<'a>(b: &'a RecordBatch, c: &str) -> &'a StringArray {
    b.column_by_name(c).unwrap_or_else(|| panic!("no column {c}")).as_string::<i32>()
}
fn f64s<'a>(b: &'a RecordBatch, c: &str) -> &'a Float64Array {
    b.column_by_name(c).unwrap_or_else(|| panic!("no column {c}")).as_primitive()
}
fn i64s<'a>(b: &'a RecordBatch, c: &str) -> &'a Int64Array {
    b.column_by_name(c).unwrap_or_else(|| panic!("no column {c}")).as_primitive()
}

const COLUMNS: [&str; 5] =
    ["motor_current_a", "axial_accel_m_s2", "rotary_speed_rad_s", "hook_load_n", "surface_torque_nm"];

/// run_id → (t, columns) from a table with a `run_id` or `recording_id` key column.
/// Times and per-column values of one run or recording.
type Rows = (Vec<f64>, Vec<Vec<Option<f64>>>);

fn by_key(b: &RecordBatch, key: &str) -> BTreeMap<String, Rows> {
    let ids = strs(b, key);
    let t = f64s(b, "t_s");
    let cols: Vec<&Float64Array> = COLUMNS.iter().map(|c| f64s(b, c)).collect();
    let mut out: BTreeMap<String, Rows> = BTreeMap::new();
    for i in 0..b.num_rows() {
        let e = out.entry(ids.value(i).to_string()).or_insert_with(|| (Vec::new(), vec![Vec::new(); COLUMNS.len()]));
        e.0.push(t.value(i));
        for (k, c) in cols.iter().enumerate() {
            e.1[k].push(c.is_valid(i).then(|| c.value(i)));
        }
    }
    out
}

#[test]
fn simulate_export_ingest_round_trip_preserves_values_counts_and_run_metadata() {
    let wd = Workdir::new();
    let summary = run_text(&wd, &pipeline_text(&wd, ""));
    assert_eq!(summary.failed_items(), 0, "{summary}");

    let runs = table(&wd, "runs");
    let ok_runs: Vec<usize> = (0..runs.num_rows()).filter(|&i| strs(&runs, "status").value(i) == "ok").collect();
    assert_eq!(ok_runs.len(), 3, "every run should simulate");
    let exported = table(&wd, "exported_recordings");
    assert_eq!(exported.num_rows(), 3);

    let surface = by_key(&table(&wd, "surface"), "run_id");
    let ingested = by_key(&table(&wd, "recording_surface"), "recording_id");
    let recordings = table(&wd, "recordings");
    for e in 0..exported.num_rows() {
        let run_id = strs(&exported, "run_id").value(e);
        let rel = strs(&exported, "path").value(e);
        assert!(rel.starts_with("mcap/T1/") && rel.ends_with(&format!("-{run_id}.mcap")), "{rel}");
        let path = wd.join(&format!("out/{rel}"));
        let bytes = std::fs::read(&path).unwrap();
        // Independent oracle for the id: sha256 of the bytes on disk.
        let sha = strs(&exported, "sha256").value(e);
        assert_eq!(sha, sha256_hex(&bytes));

        // Run metadata survives: the Metadata record equals the runs dataset row.
        let r = ok_runs.iter().copied().find(|&i| strs(&runs, "run_id").value(i) == run_id).expect("run row");
        let file = McapFile::from_bytes(&path, bytes.clone()).unwrap();
        let meta = file.metadata().unwrap();
        let (name, m) = meta.iter().find(|(n, _)| n == "drilltwin.run").expect("drilltwin.run metadata");
        assert_eq!(name, "drilltwin.run");
        for (key, col) in
            [("run_id", "run_id"), ("label", "label"), ("scenario", "scenario"), ("intended_label", "intended_label")]
        {
            assert_eq!(m.get(key).map(String::as_str), Some(strs(&runs, col).value(r)), "{key}");
        }
        assert_eq!(m.get("trip").map(String::as_str), Some("T1"));
        // Counts from the summary, read by the mcap crate (peer of our reader):
        // 5 surface + 7 downhole channels, n samples each.
        let (t_sim, sim) = &surface[run_id];
        let n = t_sim.len();
        assert_eq!(n, RATE_HZ as usize, "1 s at {RATE_HZ} Hz");
        let s = mcap::Summary::read(&bytes).unwrap().expect("summary section");
        assert_eq!(s.stats.as_ref().unwrap().message_count, 12 * n as u64);
        assert_eq!(s.channels.len(), 12);
        assert!(s.chunk_indexes.iter().all(|c| c.compression == "zstd"));
        assert_eq!(i64s(&exported, "messages").value(e), 12 * n as i64);

        // ingest: one ok row with the exported sha256 as recording id ...
        let i = (0..recordings.num_rows()).find(|&i| strs(&recordings, "recording_id").value(i) == sha).unwrap();
        assert_eq!(strs(&recordings, "status").value(i), "ok", "{:?}", strs(&recordings, "error").value(i));
        assert_eq!(strs(&recordings, "trip_id").value(i), "T1");
        assert_eq!(i64s(&recordings, "samples").value(i), n as i64);
        // The five surface channels and the mapping's optional bit speed (exported with downhole).
        assert_eq!(i64s(&recordings, "decoded_messages").value(i), 6 * n as i64);
        let found = recordings.column_by_name("channels_found").unwrap().as_list::<i32>().value(i);
        assert_eq!(found.len(), 6);
        // ... and the aligned values equal the simulated ones at the same times.
        let (t_ing, ing) = &ingested[sha];
        assert_eq!(t_ing.len(), n);
        for k in 0..n {
            assert!((t_ing[k] - t_sim[k]).abs() < 1e-9, "run {run_id} row {k}: t {} vs {}", t_ing[k], t_sim[k]);
            for c in 0..COLUMNS.len() {
                let want = sim[c][k].unwrap();
                let got = ing[c][k].unwrap_or_else(|| panic!("run {run_id} row {k} {} is null", COLUMNS[c]));
                assert!(
                    (got - want).abs() <= 1e-9 * (1.0 + want.abs()),
                    "run {run_id} row {k} {}: ingested {got} vs simulated {want}",
                    COLUMNS[c]
                );
            }
        }
    }

    // A second run is cached; narrowing the export replaces the directory, so
    // stale files do not survive and ingest follows the new listing.
    assert!(run_text(&wd, &pipeline_text(&wd, "")).stages.iter().all(|s| s.status == StageStatus::Cached));
    let label = strs(&runs, "label").value(ok_runs[0]).to_string();
    let summary = run_text(&wd, &pipeline_text(&wd, &format!("runs = [{label:?}]")));
    assert_eq!(summary.failed_items(), 0);
    let files: Vec<_> = std::fs::read_dir(wd.join("out/mcap/T1")).unwrap().map(|e| e.unwrap().file_name()).collect();
    let same_label = (0..runs.num_rows()).filter(|&i| strs(&runs, "label").value(i) == label).count();
    assert_eq!(files.len(), same_label, "{files:?}");
    assert!(files.iter().all(|f| f.to_string_lossy().starts_with(&format!("{label}-"))));
    assert_eq!(table(&wd, "recordings").num_rows(), same_label);
    // No staging or old tree is left behind.
    let hidden: Vec<String> = wd
        .join("out")
        .read_dir()
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(".mcap."))
        .collect();
    assert!(hidden.is_empty(), "{hidden:?}");
}

#[test]
fn a_file_changed_after_export_is_reported_not_silently_ingested() {
    let wd = Workdir::new();
    run_text(&wd, &pipeline_text(&wd, ""));
    let id = strs(&table(&wd, "runs"), "run_id").value(0).to_string();
    let text = pipeline_text(&wd, &format!("runs = [{id:?}]"));
    run_text(&wd, &text);
    let rel = strs(&table(&wd, "exported_recordings"), "path").value(0).to_string();
    // One byte of the header's library string changed: still a readable MCAP.
    let p = wd.join(&format!("out/{rel}"));
    let mut bytes = std::fs::read(&p).unwrap();
    let at = bytes.windows(9).position(|w| w == b"drilltwin").expect("library string");
    bytes[at] = b'D';
    std::fs::write(&p, &bytes).unwrap();
    let p2 =
        ValidPipeline::from_source(TomlSource { file: "rt.toml".into(), text }, &StageRegistry::builtin()).unwrap();
    let opts = RunOptions { out: wd.join("out"), force: false, from: Some("ingest".into()), only: None, shard: None };
    let summary = pipeline::run(&p2, &opts).unwrap();
    assert_eq!(summary.failed_items(), 1);
    let r = table(&wd, "recordings");
    assert_eq!(strs(&r, "error_kind").value(0), "changed_since_listed");
    assert!(strs(&r, "error").value(0).contains(&rel), "{}", strs(&r, "error").value(0));
}

#[test]
fn bad_export_config_names_the_key() {
    let wd = Workdir::new();
    for (extra, key) in
        [("dir = \"../x\"", "stages.export_mcap.dir"), ("per_label = 0", "stages.export_mcap.per_label")]
    {
        let text = pipeline_text(&wd, extra);
        let e = ValidPipeline::from_source(TomlSource { file: "rt.toml".into(), text }, &StageRegistry::builtin())
            .err()
            .expect("bad config")
            .to_string();
        assert!(e.contains(key), "{e}");
    }
}

#[test]
fn export_mcap_command_filters_runs_and_refuses_the_dataset_root_as_destination() {
    let wd = Workdir::new();
    run_text(&wd, &pipeline_text(&wd, ""));
    let runs = table(&wd, "runs");
    let label = strs(&runs, "label").value(0).to_string();
    let same_label = (0..runs.num_rows()).filter(|&i| strs(&runs, "label").value(i) == label).count();
    let o = wd.drilltwin(&["--out", "exp", "export-mcap", "--from", "out", "--runs", &label, "--trip", "K7"]);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let names: Vec<String> = std::fs::read_dir(wd.join("exp/K7"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), same_label);
    assert!(names.iter().all(|n| n.starts_with(&format!("{label}-"))), "{names:?}");
    // By run id, via --surface.
    let (id, l) = (strs(&runs, "run_id").value(1), strs(&runs, "label").value(1));
    let o = wd.drilltwin(&["--out", "exp2", "export-mcap", "--surface", "out/surface", "--runs", id]);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(wd.join(&format!("exp2/simulated/{l}-{id}.mcap")).is_file());
    // The exported file reads back with the shipped mapping through `drilltwin ingest`.
    let o = wd.drilltwin(&[
        "--out",
        "ing",
        "ingest",
        "exp",
        "--mapping",
        &crate_path("datasets/mappings/drilltwin_export.toml"),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    // Unknown filter entries and the dataset root as destination are refused with exit 2.
    let o = wd.drilltwin(&["--out", "exp3", "export-mcap", "--from", "out", "--runs", "no_such_label"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no_such_label"));
    let o = wd.drilltwin(&["--out", "out", "export-mcap", "--from", "out"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("dataset root"), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn quickstart_exports_its_runs_and_ingests_them_after_the_export() {
    let q = ValidPipeline::quickstart(&StageRegistry::builtin()).unwrap();
    let names = q.stage_names();
    let pos = |s: &str| names.iter().position(|n| n == s).unwrap_or_else(|| panic!("quickstart lacks {s}: {names:?}"));
    assert!(pos("simulate") < pos("export_mcap") && pos("export_mcap") < pos("ingest"), "{names:?}");
}

#[test]
fn a_rigs_own_channels_are_exported_in_its_units_and_ingested_back_in_si() {
    // A rig that records the surface speed and the lower disc's speed, both in rpm, and nothing
    // else: the export writes exactly those two channels in rpm (channel metadata `unit`), a
    // mapping that says rpm brings them back in rad/s, equal to the simulated SI values.
    let wd = Workdir::new();
    let mapping = r#"[alignment]
rate_hz = 500.0
[[channels]]
channel = "rotary_speed"
topic = "/surface/rotary_speed"
field = "value"
unit = "rpm"
[[channels]]
channel = "bit_speed"
topic = "/downhole/bit_speed"
field = "value"
unit = "rpm"
"#;
    wd.write("rpm_map.toml", mapping);
    let text = pipeline_text(
        &wd,
        "channels = [\"rotary_speed\", \"bit_speed\"]\nunits = { rotary_speed = \"rpm\", bit_speed = \"rpm\" }",
    )
    .replace("downhole = true\n", "")
    .replace(
        &format!("{:?}", crate_path("datasets/mappings/drilltwin_export.toml")),
        &format!("{:?}", wd.join("rpm_map.toml").display().to_string()),
    );
    let summary = run_text(&wd, &text);
    assert_eq!(summary.failed_items(), 0, "{summary}");

    let exported = table(&wd, "exported_recordings");
    let rel = strs(&exported, "path").value(0).to_string();
    let run_id = strs(&exported, "run_id").value(0).to_string();
    let bytes = std::fs::read(wd.join(&format!("out/{rel}"))).unwrap();
    let s = mcap::Summary::read(&bytes).unwrap().expect("a summary section");
    let mut topics: Vec<(String, String)> =
        s.channels.values().map(|c| (c.topic.clone(), c.metadata.get("unit").cloned().unwrap_or_default())).collect();
    topics.sort();
    assert_eq!(
        topics,
        [("/downhole/bit_speed".to_string(), "rpm".to_string()), ("/surface/rotary_speed".into(), "rpm".into())]
    );

    // Back in SI: the ingested speeds equal the simulated ones (rpm = rad/s · 60/2π and back).
    let recordings = table(&wd, "recordings");
    let i = (0..recordings.num_rows()).find(|&i| strs(&recordings, "path").value(i).ends_with(&rel)).unwrap();
    assert_eq!(strs(&recordings, "status").value(i), "ok");
    let rid = strs(&recordings, "recording_id").value(i).to_string();
    let surface = table(&wd, "surface");
    let downhole = table(&wd, "downhole");
    let rec = table(&wd, "recording_surface");
    let of = |b: &RecordBatch, key: &str, id: &str, col: &str| -> Vec<Option<f64>> {
        let ids = strs(b, key);
        let c = f64s(b, col);
        (0..b.num_rows()).filter(|&k| ids.value(k) == id).map(|k| c.is_valid(k).then(|| c.value(k))).collect()
    };
    for (sim, col) in [(&surface, "rotary_speed_rad_s"), (&downhole, "bit_speed_rad_s")] {
        let want = of(sim, "run_id", &run_id, col);
        let got = of(&rec, "recording_id", &rid, col);
        assert_eq!(got.len(), want.len(), "{col}");
        for (g, w) in got.iter().zip(&want) {
            let (g, w) = (g.unwrap(), w.unwrap());
            // Two multiplications by 60/2π and its inverse: a few ulp.
            assert!((g - w).abs() <= 1e-12 * w.abs().max(1.0), "{col}: {g} against {w}");
        }
    }
    assert!(of(&rec, "recording_id", &rid, "hook_load_n").iter().all(Option::is_none), "not recorded by this rig");
}

#[test]
fn export_channels_and_units_that_do_not_exist_are_named() {
    let wd = Workdir::new();
    for (extra, key, words) in [
        ("channels = [\"rotary_sped\"]", "stages.export_mcap.channels[0]", "unknown channel `rotary_sped`"),
        ("units = { rotary_speed = \"kN\" }", "stages.export_mcap.units.rotary_speed", "accepted: rad/s, rpm, deg/s"),
        (
            "channels = [\"rotary_speed\"]\nunits = { hook_load = \"kN\" }",
            "stages.export_mcap.units.hook_load",
            "not among the channels",
        ),
    ] {
        let text = pipeline_text(&wd, extra);
        let e = ValidPipeline::from_source(TomlSource { file: "rt.toml".into(), text }, &StageRegistry::builtin())
            .err()
            .expect("bad config")
            .to_string();
        assert!(e.contains(key) && e.contains(words), "{e}");
    }
}

#[test]
fn a_rig_file_and_its_own_channel_list_together_are_refused() {
    let wd = Workdir::new();
    let rig = crate_path("datasets/rigs/torsional_test_rig.toml");
    let text = pipeline_text(&wd, &format!("rig = {rig:?}\nchannels = [\"rotary_speed\"]"));
    let e = ValidPipeline::from_source(TomlSource { file: "rt.toml".into(), text }, &StageRegistry::builtin())
        .err()
        .expect("bad config")
        .to_string();
    assert!(e.contains("stages.export_mcap.rig") && e.contains("remove `channels` and `units`"), "{e}");
}

#[test]
fn a_bad_alignment_rate_override_names_the_key() {
    let wd = Workdir::new();
    let text = pipeline_text(&wd, "").replace(&format!("alignment_rate_hz = {RATE_HZ}"), "alignment_rate_hz = 0.0");
    let e = ValidPipeline::from_source(TomlSource { file: "rt.toml".into(), text }, &StageRegistry::builtin())
        .err()
        .expect("a zero grid rate is refused")
        .to_string();
    assert!(e.contains("alignment_rate_hz") && e.contains("> 0"), "{e}");
}
