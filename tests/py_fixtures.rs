//! Recordings written by an independent writer: the Python `mcap` and
//! `mcap-ros2-support` packages, via tests/py/write_mcap_fixtures.py; and the rosbag2
//! samples as that package decodes them, via tests/py/decode_rosbag2.py.
//!
//! `.ci/run` creates a venv, runs both scripts into a temporary directory and
//! exports `DRILLTWIN_PY_MCAP_FIXTURES=<dir>`; without that variable the tests are
//! skipped with a message (plain `cargo test` has no Python environment); with it, a
//! missing fixture file fails the test. Expected values are the writer script's
//! closed-form formulas, recomputed here, and the Python decoder's values.

use std::f64::consts::TAU;
use std::path::PathBuf;

use drilltwin::recordings::{CountSource, MappingSpec, McapFile, SensorChannel, read_mcap};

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
    type Expect = (SensorChannel, &'static str, f64, fn(usize) -> f64);
    let json: [Expect; 2] = [
        (SensorChannel::MotorCurrent, "/py/motor_current", 0.0, mc),
        (SensorChannel::HookLoad, "/py/hook_load", 0.0, |k| hl_kn(k) * 1000.0),
    ];
    let ros: [Expect; 3] = [
        (SensorChannel::AxialAcceleration, "/py/imu", -STAMP_LAG_S, |k| imu(k).2),
        (SensorChannel::SurfaceTorque, "/py/imu", -STAMP_LAG_S, |k| imu(k).1),
        (SensorChannel::RotarySpeed, "/py/rpm", 0.0, |k| rpm(k) * TAU / 60.0),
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
        let s = rec.series(SensorChannel::MotorCurrent).unwrap_or_else(|| panic!("{name}: no motor current"));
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
    let hl = rec.series(SensorChannel::HookLoad).unwrap();
    assert_eq!(hl.value.len(), per_topic("/py/hook_load"));
}

/// The rosbag2 sample recordings (tests/data/mcap/rosbag2/, real recorder output), decoded by the
/// ingest's CDR cursor and by `mcap-ros2-support` 0.6.0 (tests/py/decode_rosbag2.py, which builds
/// its decoder from each channel's ros2msg schema text), compared value by value: integers and
/// strings exactly, floats bit for bit (CDR carries the IEEE bits). Every message of every file is
/// matched on topic, log time, publish time and sequence.
///
/// Coverage. The ingest's decoders (`Decoder`: std_msgs Float32/Float64, sensor_msgs Imu and
/// JointState) handle none of the samples' schemas, and `Decoder::select` must refuse each of them
/// (asserted, so none is misread as a number). What the samples do exercise is the CDR layer those
/// decoders are built on: the encapsulation header, alignment counted from the byte after it,
/// strings (u32 length including the NUL) and the primitives, here driven through
/// `testing::cdr_walk` with each schema's field list typed in below from its ros2msg definition:
/// `std_msgs/msg/String` (talker, wbag_0: 1,256 messages), `test_msgs/msg/Strings` (12 strings in a
/// row, rewriter_b_0), `rcl_interfaces/msg/Log` (a u32 after four variable-length strings, the
/// case a frame_id creates for Imu and JointState), `test_msgs/msg/BasicTypes` and its old-style
/// name `test_msgs/BasicTypes` (every primitive width, 1 to 8 bytes, mostly zeros),
/// `test_msgs/msg/Arrays` (fixed-size arrays of every primitive and of nested messages, with the
/// extreme values: 127/−128, 65535, ±2^31, ±2^63, 2^64 − 1, ±3.1415, ±1.125; then an int32
/// alignment check) and `test_msgs/msg/Empty`: 1,353 of the 1,360 messages.
/// Not covered: `rcl_interfaces/msg/ParameterEvent` (7 messages; unbounded sequences of nested
/// messages, each with its own u32 count): the cursor reads only f64 and string sequences
/// (JointState) and has no schema-driven layout, so walking them would test a decoder the ingest
/// does not have.
#[test]
fn rosbag2_samples_decode_like_mcap_ros2_support() {
    use CdrPrim::*;
    use drilltwin::recordings::decode::SelectError;
    use drilltwin::recordings::testing::{CdrPrim, CdrValue, cdr_walk};
    use std::collections::BTreeMap;

    let Some(dir) = fixtures() else { return };
    let path = dir.join("rosbag2_decoded.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!("{}: {e} (DRILLTWIN_PY_MCAP_FIXTURES is set: run tests/py/decode_rosbag2.py into it)", path.display())
    });
    let expect: serde_json::Value = serde_json::from_str(&text).unwrap();
    // the ROS 2 primitive types in the order of test_msgs/BasicTypes and test_msgs/Arrays
    let prims: [(&str, CdrPrim); 14] = [
        ("bool", Bool),
        ("byte", U8),
        ("char", U8),
        ("float32", F32),
        ("float64", F64),
        ("int8", I8),
        ("uint8", U8),
        ("int16", I16),
        ("uint16", U16),
        ("int32", I32),
        ("uint32", U32),
        ("int64", I64),
        ("uint64", U64),
        ("string", Str),
    ];
    let basic_in = |prefix: &str| -> Vec<(String, CdrPrim)> {
        prims[..13].iter().map(|(t, p)| (format!("{prefix}{t}_value"), *p)).collect()
    };
    let basic: Vec<(String, CdrPrim)> = basic_in("");
    // test_msgs/Arrays: fixed-size arrays (no length prefix) of every primitive, of BasicTypes, of
    // Constants (no fields: one placeholder byte each in CDR, read and not compared) and of Defaults
    let fixed = |suffix: &str| -> Vec<(String, CdrPrim)> {
        prims.iter().flat_map(|(t, p)| (0..3).map(move |i| (format!("{t}_values{suffix}.{i}"), *p))).collect()
    };
    let mut arrays = fixed("");
    arrays.extend((0..3).flat_map(|i| basic_in(&format!("basic_types_values.{i}."))));
    arrays.extend((0..3).map(|i| (format!("_constants_values.{i}"), U8)));
    arrays.extend((0..3).flat_map(|i| basic_in(&format!("defaults_values.{i}."))));
    arrays.extend(fixed("_default"));
    arrays.push(("alignment_check".into(), I32));
    let strings: Vec<(String, CdrPrim)> = ["string_value", "bounded_string_value"]
        .iter()
        .flat_map(|b| std::iter::once(b.to_string()).chain((1..=5).map(move |i| format!("{b}_default{i}"))))
        .map(|n| (n, Str))
        .collect();
    let own = |v: &[(&str, CdrPrim)]| v.iter().map(|(n, p)| (n.to_string(), *p)).collect::<Vec<_>>();
    let layouts: BTreeMap<&str, Vec<(String, CdrPrim)>> = BTreeMap::from([
        ("std_msgs/msg/String", own(&[("data", Str)])),
        ("test_msgs/msg/Strings", strings),
        (
            "rcl_interfaces/msg/Log",
            own(&[
                ("stamp.sec", I32),
                ("stamp.nanosec", U32),
                ("level", U8),
                ("name", Str),
                ("msg", Str),
                ("file", Str),
                ("function", Str),
                ("line", U32),
            ]),
        ),
        ("test_msgs/msg/BasicTypes", basic.clone()),
        ("test_msgs/BasicTypes", basic),
        ("test_msgs/msg/Arrays", arrays),
        ("test_msgs/msg/Empty", vec![]),
    ]);
    let tagged = |v: &serde_json::Value| -> CdrValue {
        let (k, x) = v.as_object().and_then(|o| o.iter().next()).unwrap();
        match k.as_str() {
            "bool" => CdrValue::Bool(x.as_bool().unwrap()),
            "int" => CdrValue::Int(x.as_u64().map(i128::from).or(x.as_i64().map(i128::from)).unwrap()),
            "f64_bits" => CdrValue::F64Bits(x.as_u64().unwrap()),
            "str" => CdrValue::Str(x.as_str().unwrap().to_string()),
            _ => panic!("unknown tag {k}"),
        }
    };
    type Key = (String, u64, u64, u32);
    /// Per message key: (schema, named field values) of each message with that key.
    type ByKey = BTreeMap<Key, Vec<(String, Vec<(String, CdrValue)>)>>;
    let samples = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/mcap/rosbag2");
    let files = expect["files"].as_object().unwrap();
    assert_eq!(files.len(), 6, "decode_rosbag2.py decodes all six samples");
    let (mut compared, mut uncovered) = (0usize, BTreeMap::<String, usize>::new());
    for (name, messages) in files {
        // Python's messages by (topic, log time, publish time, sequence), each with its schema and fields
        let mut py = ByKey::new();
        for m in messages.as_array().unwrap() {
            let key = (
                m["topic"].as_str().unwrap().to_string(),
                m["log_time"].as_u64().unwrap(),
                m["publish_time"].as_u64().unwrap(),
                m["sequence"].as_u64().unwrap() as u32,
            );
            let fields = m["fields"]
                .as_array()
                .unwrap()
                .iter()
                .map(|f| (f[0].as_str().unwrap().to_string(), tagged(&f[1])))
                .collect();
            py.entry(key).or_default().push((m["schema"].as_str().unwrap().to_string(), fields));
        }
        let mut ours = ByKey::new();
        let file = McapFile::open(&samples.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        file.for_each_message(|m| {
            let schema = m.channel.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default();
            assert_eq!(m.channel.message_encoding, "cdr", "{name} {}", m.channel.topic);
            assert_eq!(
                drilltwin::recordings::Decoder::select("cdr", &schema, "data"),
                Err(SelectError::Unsupported),
                "{name}: the ingest's decoders do not handle {schema}"
            );
            let key = (m.channel.topic.clone(), m.log_time_ns, m.publish_time_ns, m.sequence);
            let fields = match layouts.get(schema.as_str()) {
                Some(layout) => {
                    let prims: Vec<CdrPrim> = layout.iter().map(|f| f.1).collect();
                    let (values, (end, len)) =
                        cdr_walk(m.data, &prims).unwrap_or_else(|e| panic!("{name} {schema} #{}: {e}", m.index));
                    // only the padding to the next alignment may follow the last field
                    assert!(len - end < 8, "{name} {schema} #{}: {} bytes after the last field", m.index, len - end);
                    // placeholders (`_…`) are read, not compared: the Python decoder has no field for them
                    layout.iter().map(|f| f.0.clone()).zip(values).filter(|(n, _)| !n.starts_with('_')).collect()
                }
                None => vec![],
            };
            ours.entry(key).or_default().push((schema, fields));
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(
            ours.values().map(Vec::len).sum::<usize>(),
            py.values().map(Vec::len).sum::<usize>(),
            "{name}: message count"
        );
        assert_eq!(ours.keys().collect::<Vec<_>>(), py.keys().collect::<Vec<_>>(), "{name}: message keys");
        for (key, mut mine) in ours {
            let mut theirs = py.remove(&key).unwrap();
            let order = |v: &(String, Vec<(String, CdrValue)>)| format!("{v:?}");
            mine.sort_by_key(order);
            for (schema, fields) in &mut theirs {
                if !layouts.contains_key(schema.as_str()) {
                    *uncovered.entry(schema.clone()).or_default() += 1;
                    fields.clear();
                }
            }
            theirs.sort_by_key(order);
            assert_eq!(mine.len(), theirs.len(), "{name} {key:?}");
            for ((s1, f1), (s2, f2)) in mine.iter().zip(&theirs) {
                assert_eq!(s1, s2, "{name} {key:?}: schema");
                assert_eq!(f1, f2, "{name} {key:?} {s1}: fields, ours vs mcap-ros2-support");
                compared += usize::from(layouts.contains_key(s1.as_str()));
            }
        }
    }
    eprintln!("rosbag2 samples: {compared} messages compared field by field; not covered {uncovered:?}");
    assert_eq!(compared, 1360 - 7, "all but ParameterEvent (7)");
    let not_covered: Vec<&String> = uncovered.keys().collect();
    assert_eq!(not_covered, ["rcl_interfaces/msg/ParameterEvent"]);
}
