//! Recordings written by an independent writer: the Python `mcap` and
//! `mcap-ros2-support` packages, via tests/py/write_mcap_fixtures.py.
//!
//! `.ci/run` creates a venv, generates the fixtures into a temporary directory and
//! exports `DRILLTWIN_PY_MCAP_FIXTURES=<dir>`; without that variable the test is
//! skipped with a message (plain `cargo test` has no Python environment). Expected
//! values are the script's closed-form formulas, recomputed here.

use std::f64::consts::TAU;
use std::path::PathBuf;

use drilltwin::recordings::{CountSource, MappingSpec, McapFile, SurfaceChannel, read_mcap};

/// Must match tests/py/write_mcap_fixtures.py.
const N: usize = 500;
const STEP_S: f64 = 0.01;
const STAMP_LAG_S: f64 = 0.002;

fn mc(k: usize) -> f64 {
    10.0 + 0.25 * k as f64 + 0.5 * (0.1 * k as f64).sin()
}
fn hl_kn(k: usize) -> f64 {
    120.0 + (k % 13) as f64 * 0.5
}
fn imu(k: usize) -> (f64, f64, f64) {
    (k as f64, -(k as f64), 9.80665 + 0.01 * k as f64)
}
fn rpm(k: usize) -> f64 {
    60.0 + (k % 7) as f64
}

const MAPPING: &str = r#"
[alignment]
rate_hz = 100.0

[[channels]]
channel = "motor_current"
topic = "/py/motor_current"
field = "value"
unit = "A"

[[channels]]
channel = "hook_load"
topic = "/py/hook_load"
field = "value"
unit = "kN"

[[channels]]
channel = "axial_acceleration"
topic = "/py/imu"
field = "linear_acceleration.z"
unit = "m/s^2"
time = "header_stamp"

[[channels]]
channel = "surface_torque"
topic = "/py/imu"
field = "linear_acceleration.y"
scale = 1.0
time = "header_stamp"

[[channels]]
channel = "rotary_speed"
topic = "/py/rpm"
field = "data"
unit = "rpm"
"#;

fn fixtures() -> Option<PathBuf> {
    match std::env::var_os("DRILLTWIN_PY_MCAP_FIXTURES") {
        Some(d) => Some(PathBuf::from(d)),
        None => {
            eprintln!(
                "SKIPPED python_writer_fixtures: DRILLTWIN_PY_MCAP_FIXTURES is not set (.ci/run sets it after \
                 generating tests/py/write_mcap_fixtures.py's files)"
            );
            None
        }
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * (1.0 + b.abs())
}

#[test]
fn python_writer_fixtures_decode_with_the_expected_counts_and_values() {
    let Some(dir) = fixtures() else { return };
    let mapping = toml::from_str::<MappingSpec>(MAPPING).unwrap().check().unwrap();
    type Expect = (SurfaceChannel, &'static str, f64, fn(usize) -> f64);
    let json: [Expect; 2] = [
        (SurfaceChannel::MotorCurrent, "/py/motor_current", 0.0, mc),
        (SurfaceChannel::HookLoad, "/py/hook_load", 0.0, |k| hl_kn(k) * 1000.0),
    ];
    let ros: [Expect; 3] = [
        (SurfaceChannel::AxialAcceleration, "/py/imu", -STAMP_LAG_S, |k| imu(k).2),
        (SurfaceChannel::SurfaceTorque, "/py/imu", -STAMP_LAG_S, |k| imu(k).1),
        (SurfaceChannel::RotarySpeed, "/py/rpm", 0.0, |k| rpm(k) * TAU / 60.0),
    ];
    let cases: [(&str, &[Expect]); 4] =
        [("json_zstd.mcap", &json), ("json_none.mcap", &json), ("ros2_imu.mcap", &ros), ("ros2_lz4.mcap", &ros)];
    for (name, expects) in cases {
        let path = dir.join(name);
        let file = McapFile::open(&path).unwrap_or_else(|e| panic!("{e}"));
        let summary = file.summary().unwrap();
        assert_eq!(summary.count_source, CountSource::SummaryStatistics, "{name}");
        // Counts: summary statistics, and a full streamed count, both N per topic.
        let streamed = file.streamed_summary().unwrap();
        for (_, topic, _, _) in expects {
            assert_eq!(summary.topic(topic).map(|t| t.message_count), Some(N as u64), "{name} {topic}");
            assert_eq!(streamed.topic(topic).map(|t| t.message_count), Some(N as u64), "{name} {topic} streamed");
        }
        let rec = read_mcap(&file, &mapping).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(rec.failures.is_empty(), "{name}: {:?}", rec.failures.first());
        assert!(rec.backwards.is_empty(), "{name}");
        for (channel, topic, t_offset, value) in expects {
            let s = rec.series(*channel).unwrap_or_else(|| panic!("{name}: no {channel}"));
            assert_eq!(s.topic, *topic);
            assert_eq!(s.value.len(), N, "{name} {channel}");
            for k in 0..N {
                let t = k as f64 * STEP_S + t_offset;
                assert!((s.t_s[k] - t).abs() < 1e-9, "{name} {channel} sample {k}: t {} vs {t}", s.t_s[k]);
                assert!(close(s.value[k], value(k)), "{name} {channel} sample {k}: {} vs {}", s.value[k], value(k));
            }
        }
    }
}

/// Files the official Python writer makes with options the old reader mishandled, and the same
/// writer's file cut where a recorder that died would leave it (tests/py/write_mcap_fixtures.py).
#[test]
fn python_writer_files_without_repeated_records_or_without_an_end_are_read() {
    let Some(dir) = fixtures() else { return };
    let mapping = toml::from_str::<MappingSpec>(MAPPING).unwrap().check().unwrap();
    let check_values = |name: &str, rec: &drilltwin::recordings::Recording, n: usize| {
        let s = rec.series(SurfaceChannel::MotorCurrent).unwrap_or_else(|| panic!("{name}: no motor current"));
        assert_eq!(s.value.len(), n, "{name}");
        for k in 0..n {
            assert!((s.t_s[k] - k as f64 * STEP_S).abs() < 1e-9, "{name} sample {k}");
            assert!(close(s.value[k], mc(k)), "{name} sample {k}: {} vs {}", s.value[k], mc(k));
        }
    };
    // repeat_schemas = repeat_channels = False: statistics and chunk indexes, no Schema or Channel
    // in the summary. Every message is read, nothing is reported as wrong.
    let f = McapFile::open(&dir.join("json_no_repeat.mcap")).unwrap();
    let rec = read_mcap(&f, &mapping).unwrap_or_else(|e| panic!("{e}"));
    assert!(rec.summary.warnings.is_empty() && rec.summary.recovery.is_none(), "{:?}", rec.summary.warnings);
    assert_eq!(rec.summary.message_count, 2 * N as u64);
    check_values("json_no_repeat", &rec, N);
    // The data section alone (DataEnd included): every message, recovered.
    let f = McapFile::open(&dir.join("json_died.mcap")).unwrap();
    let rec = read_mcap(&f, &mapping).unwrap_or_else(|e| panic!("{e}"));
    let r = rec.summary.recovery.as_ref().expect("no footer: recovered");
    assert_eq!(r.offset, None, "the data section is whole: {}", r.reason);
    check_values("json_died", &rec, N);
    // Cut inside the last chunk: the messages of the complete chunks, as the Python reader counts them.
    let expect: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("json_died_mid_chunk.json")).unwrap()).unwrap();
    let per_topic = |t: &str| expect["messages_per_topic"][t].as_u64().unwrap() as usize;
    let f = McapFile::open(&dir.join("json_died_mid_chunk.mcap")).unwrap();
    let rec = read_mcap(&f, &mapping).unwrap_or_else(|e| panic!("{e}"));
    let r = rec.summary.recovery.as_ref().expect("cut: recovered");
    assert!(r.offset.unwrap() < expect["cut"].as_u64().unwrap(), "{}", r.reason);
    assert!(r.reason.contains("incomplete chunk"), "{}", r.reason);
    check_values("json_died_mid_chunk", &rec, per_topic("/py/motor_current"));
    let hl = rec.series(SurfaceChannel::HookLoad).unwrap();
    assert_eq!(hl.value.len(), per_topic("/py/hook_load"));
}
