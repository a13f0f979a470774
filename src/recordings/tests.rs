//! Tests of the recordings layer: sample files, synthetic round trips, errors.

use std::path::PathBuf;

use super::testing::*;
use super::*;

/// Directory of the rosbag2 sample files: `$DRILLTWIN_MCAP_SAMPLES`, else
/// `<crate>/data/mcap/rosbag2`, else the shared reference copy.
fn samples_dir() -> PathBuf {
    if let Ok(d) = std::env::var("DRILLTWIN_MCAP_SAMPLES") {
        return PathBuf::from(d);
    }
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/mcap/rosbag2")
}

fn sample(name: &str) -> McapFile {
    let p = samples_dir().join(name);
    McapFile::open(&p).unwrap_or_else(|e| panic!("{e}"))
}

const SAMPLES: [&str; 6] = [
    "talker.mcap",
    "wbag_0.mcap",
    "cdr_test_0.mcap",
    "only_topics.mcap",
    "rewriter_b_0.mcap",
    "test_bag_for_seek_0.mcap",
];

fn count(s: &RecordingSummary, topic: &str) -> u64 {
    s.topic(topic).unwrap_or_else(|| panic!("{}: no topic {topic}", s.path.display())).message_count
}

#[test]
fn sample_files_match_reference() {
    for f in SAMPLES {
        let s = sample(f).summary().unwrap();
        assert_eq!(s.profile, "ros2", "{f}");
        assert_eq!(s.recording_id.len(), 64, "{f}");
        assert!(s.topics.iter().all(|t| t.message_encoding == "cdr" && t.schema_encoding == "ros2msg"), "{f}");
    }
    let s = sample("talker.mcap").summary().unwrap();
    // `sha256sum talker.mcap`
    assert_eq!(s.recording_id, "134c570d7713025b41cfc448519b376373e0c78bd57debadcb30186eaa3b111d");
    assert_eq!(
        (s.message_count, count(&s, "/topic"), count(&s, "/rosout"), count(&s, "/parameter_events")),
        (20, 10, 10, 0)
    );
    assert_eq!(s.topic("/topic").unwrap().schema_name, "std_msgs/msg/String");
    assert_eq!(s.topic("/rosout").unwrap().schema_name, "rcl_interfaces/msg/Log");

    let s = sample("wbag_0.mcap").summary().unwrap();
    assert_eq!(s.message_count, 1246);
    assert_eq!(s.topics.len(), 8);
    assert_eq!(s.topics.iter().map(|t| t.message_count).sum::<u64>(), 1246);
    assert!(s.topics.iter().all(|t| t.schema_name == "std_msgs/msg/String"));

    let s = sample("cdr_test_0.mcap").summary().unwrap();
    assert_eq!((s.message_count, count(&s, "/test_topic"), count(&s, "/array_topic")), (7, 3, 4));
    assert_eq!(s.topic("/test_topic").unwrap().schema_name, "test_msgs/msg/BasicTypes");
    assert_eq!(s.topic("/array_topic").unwrap().schema_name, "test_msgs/msg/Arrays");

    let s = sample("only_topics.mcap").summary().unwrap();
    assert_eq!((s.message_count, count(&s, "/parameter_events")), (7, 7));
    assert!(s.topics.iter().filter(|t| t.topic != "/parameter_events").all(|t| t.message_count == 0));
    assert!(s.topics.len() > 1, "channels without messages are listed");

    let s = sample("rewriter_b_0.mcap").summary().unwrap();
    assert_eq!(s.message_count, 75);
    let by_schema = |n: &str| s.topics.iter().filter(|t| t.schema_name == n).map(|t| t.message_count).sum::<u64>();
    assert_eq!((by_schema("test_msgs/msg/Strings"), by_schema("test_msgs/msg/Empty")), (50, 25));

    let s = sample("test_bag_for_seek_0.mcap").summary().unwrap();
    assert_eq!((s.message_count, count(&s, "topic1")), (5, 5));
    assert_eq!(s.topic("topic1").unwrap().schema_name, "test_msgs/BasicTypes");
    assert_eq!((s.start_log_time_ns, s.end_log_time_ns), (1_000_000_000, 1_400_000_000));
}

#[test]
fn summary_counts_equal_streamed_counts() {
    for f in SAMPLES {
        let m = sample(f);
        let a = m.summary().unwrap();
        let b = m.streamed_summary().unwrap();
        assert_eq!(a.count_source, CountSource::SummaryStatistics, "{f}");
        assert_eq!(b.count_source, CountSource::Streamed, "{f}");
        assert_eq!(a.message_count, b.message_count, "{f}");
        assert_eq!((a.start_log_time_ns, a.end_log_time_ns), (b.start_log_time_ns, b.end_log_time_ns), "{f}");
        let ca: Vec<_> = a.topics.iter().map(|t| (t.channel_id, t.topic.clone(), t.message_count)).collect();
        let cb: Vec<_> = b.topics.iter().map(|t| (t.channel_id, t.topic.clone(), t.message_count)).collect();
        assert_eq!(ca, cb, "{f}");
        // The indexed iteration sees exactly the same messages.
        assert_eq!(m.for_each_message(|_| Ok(())).unwrap(), a.message_count, "{f}");
    }
}

#[test]
fn seek_bag_log_times_and_talker_payload() {
    let mut times = Vec::new();
    sample("test_bag_for_seek_0.mcap")
        .for_each_message(|m| {
            times.push(m.log_time_ns);
            Ok(())
        })
        .unwrap();
    times.sort();
    assert_eq!(times, vec![1_000_000_000, 1_100_000_000, 1_200_000_000, 1_300_000_000, 1_400_000_000]);

    let m = sample("talker.mcap");
    let mut first = None;
    m.for_each_message(|msg| {
        if msg.channel.topic == "/topic" && first.is_none() {
            first = Some(String::from_utf8_lossy(msg.data).into_owned());
        }
        Ok(())
    })
    .unwrap();
    assert!(first.unwrap().contains("Hello, world! 0"));
    let s = m.streamed_summary().unwrap();
    let rate = s.topic("/topic").unwrap().rate_hz.unwrap();
    assert!((rate - 2.0).abs() < 0.05, "0.5 s apart -> 2 Hz, got {rate}");
}

// ---------------------------------------------------------------- synthetic

const T0: u64 = 1_700_000_000_000_000_000;
const N: usize = 200;

fn synthetic_channels(frame_id: &str) -> Vec<TestChannel> {
    let t = |i: usize| T0 + i as u64 * 10_000_000; // 100 Hz
    vec![
        TestChannel {
            topic: "/mc".into(),
            kind: "json",
            messages: (0..N).map(|i| (t(i), Payload::Json(i as f64 * 0.5))).collect(),
        },
        TestChannel {
            topic: "/hook".into(),
            kind: "float64",
            messages: (0..N).map(|i| (t(i), Payload::Float64(100.0 + i as f64))).collect(),
        },
        TestChannel {
            topic: "/tq".into(),
            kind: "float32",
            messages: (0..N).map(|i| (t(i), Payload::Float32(i as f32 * 0.25))).collect(),
        },
        TestChannel {
            topic: "/imu".into(),
            kind: "imu",
            messages: (0..N)
                .map(|i| {
                    (
                        t(i),
                        Payload::Imu {
                            frame_id: frame_id.into(),
                            stamp_ns: t(i) as i64 - 1_000,
                            lin_acc: [1.0, 2.0, -9.81 + i as f64 * 1e-3],
                            ang_vel: [0.1, 0.2, 0.3],
                            orient: [0.0, 0.0, 0.0, 1.0],
                        },
                    )
                })
                .collect(),
        },
        TestChannel {
            topic: "/joints".into(),
            kind: "joint_state",
            messages: (0..N)
                .map(|i| {
                    (
                        t(i),
                        Payload::JointState {
                            frame_id: frame_id.into(),
                            stamp_ns: t(i) as i64,
                            names: vec!["drawworks".into(), "top_drive".into()],
                            position: vec![1.0, 2.0],
                            velocity: vec![-1.0, 60.0 + i as f64],
                            effort: vec![5.0, 7.5],
                        },
                    )
                })
                .collect(),
        },
    ]
}

const MAPPING: &str = r#"
[alignment]
rate_hz = 50.0
gap_factor = 3.0

[[channels]]
channel = "motor_current"
topic = "/mc"
field = "value"

[[channels]]
channel = "hook_load"
topic = "/hook"
field = "data"
unit = "kN"

[[channels]]
channel = "surface_torque"
topic = "/tq"
field = "data"
scale = 2.0
offset = 1.0

[[channels]]
channel = "axial_acceleration"
topic = "/imu"
field = "linear_acceleration.z"
time = "header_stamp"

[[channels]]
channel = "rotary_speed"
topic = "/joints"
field = "velocity[top_drive]"
unit = "rpm"
"#;

fn mapping(text: &str) -> Result<ValidMapping> {
    let spec: MappingSpec =
        toml::from_str(text).map_err(|e| RecordingError::Mapping { key: "<toml>".into(), reason: e.to_string() })?;
    spec.check()
}

#[test]
fn synthetic_round_trip_every_layout() {
    let m = mapping(MAPPING).unwrap();
    for layout in Layout::ALL {
        for frame_id in ["", "a", "abc", "base_link_odd"] {
            let bytes = write_mcap(&synthetic_channels(frame_id), layout);
            let f = McapFile::from_bytes(format!("synthetic-{layout:?}.mcap"), bytes).unwrap();
            assert_eq!(f.read_path(), ReadPath::Streaming, "{layout:?}");
            let s = f.summary().unwrap();
            assert_eq!(
                s.count_source,
                if layout.summary { CountSource::SummaryStatistics } else { CountSource::Streamed },
                "{layout:?}"
            );
            assert_eq!(s.message_count, 5 * N as u64);
            assert_eq!(s.topics.len(), 5);
            assert_eq!(s.topic("/mc").unwrap().schema_encoding, "jsonschema");
            assert_eq!(s.topic("/mc").unwrap().message_encoding, "json");
            assert_eq!(s.topic("/imu").unwrap().schema_name, "sensor_msgs/msg/Imu");
            assert_eq!(f.streamed_summary().unwrap().message_count, s.message_count);

            let r = read_mcap(&f, &m).unwrap();
            assert!(r.failures.is_empty(), "{:?}", r.failures.first());
            assert_eq!(r.t0_ns, T0);
            assert_eq!(r.series.len(), 5);
            for ser in &r.series {
                assert_eq!(ser.t_s.len(), N, "{}", ser.channel);
                assert_eq!(ser.stats.count, N);
            }
            let mc = r.series(SensorChannel::MotorCurrent).unwrap();
            assert_eq!(mc.value[7], 3.5);
            assert!((mc.t_s[7] - 0.07).abs() < 1e-12);
            assert!((mc.stats.mean_rate_hz.unwrap() - 100.0).abs() < 1e-6);
            let hl = r.series(SensorChannel::HookLoad).unwrap();
            assert_eq!(hl.value[3], 103_000.0);
            assert_eq!(hl.stats.min, 100_000.0);
            let tq = r.series(SensorChannel::SurfaceTorque).unwrap();
            assert_eq!(tq.value[4], 1.0 * 2.0 + 1.0);
            let ax = r.series(SensorChannel::AxialAcceleration).unwrap();
            assert_eq!(ax.value[10], -9.81 + 10.0 * 1e-3);
            // header stamps are 1 µs before log time
            assert!((ax.t_s[0] + 1e-6).abs() < 1e-12, "{}", ax.t_s[0]);
            let rs = r.series(SensorChannel::RotarySpeed).unwrap();
            assert_eq!(rs.value[0], 60.0 * (std::f64::consts::TAU / 60.0));
        }
    }
}

#[test]
fn indexed_and_streaming_paths_yield_the_same_messages() {
    let collect = |f: &McapFile, p: ReadPath| {
        let mut v = Vec::new();
        f.for_each_message_via(p, |m| {
            v.push((m.log_time_ns, m.channel.topic.clone(), m.sequence, m.data.to_vec()));
            Ok(())
        })
        .unwrap();
        v.sort();
        v
    };
    for layout in [Layout::ALL[0], Layout::ALL[1], Layout::ALL[2]] {
        let f = McapFile::from_bytes("paths.mcap", write_mcap(&synthetic_channels("odd"), layout)).unwrap();
        assert!(f.mcap_summary().unwrap().chunk_indexes.len() > 1, "several chunks");
        assert_eq!(collect(&f, ReadPath::Indexed), collect(&f, ReadPath::Streaming), "{layout:?}");
    }
    for name in SAMPLES {
        let f = sample(name);
        assert_eq!(collect(&f, ReadPath::Indexed), collect(&f, ReadPath::Streaming), "{name}");
    }
}

#[test]
fn rpm_is_exactly_two_pi_over_sixty() {
    let c = UnitConversion::named("rpm", "rad/s").unwrap();
    assert_eq!(c.scale, 2.0 * std::f64::consts::PI / 60.0);
    assert_eq!(c.apply(60.0), 2.0 * std::f64::consts::PI);
    assert_eq!(UnitConversion::named("kN", "N").unwrap().apply(1.5), 1500.0);
    assert!(UnitConversion::named("rpm", "N").is_none(), "dimension checked");
}

#[test]
fn joint_state_by_index_and_position_effort() {
    let js = Payload::JointState {
        frame_id: "xyz".into(),
        stamp_ns: 3_000_000_007,
        names: vec!["a".into(), "bb".into(), "ccc".into()],
        position: vec![1.0, 2.0, 3.0],
        velocity: vec![],
        effort: vec![7.0, 8.0, 9.0],
    };
    let data = encode(&js);
    let d = Decoder::select("cdr", "sensor_msgs/msg/JointState", "effort[2]").unwrap();
    assert_eq!(d.decode(&data).unwrap(), Sample { value: 9.0, header_stamp_ns: Some(3_000_000_007) });
    let d = Decoder::select("cdr", "sensor_msgs/JointState", "position[bb]").unwrap();
    assert_eq!(d.decode(&data).unwrap().value, 2.0);
    let d = Decoder::select("cdr", "sensor_msgs/msg/JointState", "velocity[0]").unwrap();
    assert!(matches!(d.decode(&data), Err(DecodeError::IndexOutOfRange { len: 0, .. })));
    let d = Decoder::select("cdr", "sensor_msgs/msg/JointState", "velocity[nope]").unwrap();
    assert!(matches!(d.decode(&data), Err(DecodeError::UnknownJoint(_))));
    assert!(Decoder::select("cdr", "sensor_msgs/msg/JointState", "speed[0]").is_err());
    assert!(Decoder::select("cdr", "sensor_msgs/msg/Imu", "linear_acceleration.w").is_err());
}

#[test]
fn json_paths() {
    let d = Decoder::select("json", "", "a.b[1].c").unwrap();
    assert_eq!(d.decode(br#"{"a":{"b":[{"c":1},{"c":2.5}]}}"#).unwrap().value, 2.5);
    let d2 = Decoder::select("json", "", "a.b.0.c").unwrap();
    assert_eq!(d2.decode(br#"{"a":{"b":[{"c":1},{"c":2.5}]}}"#).unwrap().value, 1.0);
    assert!(matches!(d.decode(br#"{"a":{"b":[]}}"#), Err(DecodeError::MissingField { .. })));
    assert!(matches!(d.decode(br#"{"a":{"b":[0,{"c":"x"}]}}"#), Err(DecodeError::NotNumeric { found: "string", .. })));
    assert!(matches!(d.decode(b"{not json"), Err(DecodeError::Json(_))));
}

proptest::proptest! {
    #[test]
    fn cdr_alignment_round_trip(frame in "[a-z_]{0,13}", z in -1e6f64..1e6, v in -1e4f64..1e4, sec in 0i64..2_000_000_000, nsec in 0i64..1_000_000_000, k in 0usize..4) {
        let stamp = sec * 1_000_000_000 + nsec;
        let imu = encode(&Payload::Imu { frame_id: frame.clone(), stamp_ns: stamp, lin_acc: [0.5, -0.5, z], ang_vel: [v, 0.0, 0.0], orient: [0.0, 0.0, 0.0, 1.0] });
        let d = Decoder::select("cdr", "sensor_msgs/msg/Imu", "linear_acceleration.z").unwrap();
        proptest::prop_assert_eq!(d.decode(&imu).unwrap(), Sample { value: z, header_stamp_ns: Some(stamp) });
        let d = Decoder::select("cdr", "sensor_msgs/msg/Imu", "angular_velocity.x").unwrap();
        proptest::prop_assert_eq!(d.decode(&imu).unwrap().value, v);
        let names: Vec<String> = (0..4).map(|i| "j".repeat(i + 1) + &frame).collect();
        let vel: Vec<f64> = (0..4).map(|i| v + i as f64).collect();
        let js = encode(&Payload::JointState { frame_id: frame.clone(), stamp_ns: stamp, names: names.clone(), position: vec![z; 4], velocity: vel.clone(), effort: vec![] });
        let d = Decoder::select("cdr", "sensor_msgs/msg/JointState", &format!("velocity[{}]", names[k])).unwrap();
        proptest::prop_assert_eq!(d.decode(&js).unwrap().value, vel[k]);
        let d = Decoder::select("cdr", "sensor_msgs/msg/JointState", &format!("velocity[{k}]")).unwrap();
        proptest::prop_assert_eq!(d.decode(&js).unwrap().value, vel[k]);
        // Every truncation fails cleanly, never panics.
        for cut in 0..imu.len() {
            let d = Decoder::select("cdr", "sensor_msgs/msg/Imu", "linear_acceleration.z").unwrap();
            proptest::prop_assert!(d.decode(&imu[..cut]).is_err());
        }
    }

    #[test]
    fn decoders_never_panic_on_random_bytes(bytes in proptest::collection::vec(proptest::num::u8::ANY, 0..128)) {
        for (enc, schema, field) in [("cdr", "std_msgs/msg/Float64", "data"), ("cdr", "std_msgs/msg/Float32", "data"), ("cdr", "sensor_msgs/msg/Imu", "orientation.w"), ("cdr", "sensor_msgs/msg/JointState", "effort[x]"), ("cdr", "sensor_msgs/msg/JointState", "effort[3]"), ("json", "", "a.b")] {
            let _ = Decoder::select(enc, schema, field).unwrap().decode(&bytes);
        }
    }
}

#[test]
fn decode_failures_are_recorded_not_fatal() {
    let mut chans = synthetic_channels("odd");
    chans.truncate(2); // /mc json, /hook float64
    chans[1].messages[5].1 = Payload::Raw(vec![0, 1, 0]);
    chans[0].messages[9].1 = Payload::Raw(b"{\"value\": \"high\"}".to_vec());
    let f = McapFile::from_bytes("bad-some.mcap", write_mcap(&chans, Layout::ALL[1])).unwrap();
    let m = mapping("[[channels]]\nchannel='hook_load'\ntopic='/hook'\nfield='data'\n[[channels]]\nchannel='motor_current'\ntopic='/mc'\nfield='value'\n").unwrap();
    let r = read_mcap(&f, &m).unwrap();
    assert_eq!(r.failures.len(), 2);
    let hook_fail = r.failures.iter().find(|x| x.topic == "/hook").unwrap();
    assert_eq!(hook_fail.sequence, 5);
    assert_eq!(hook_fail.log_time_ns, T0 + 50_000_000);
    assert!(hook_fail.reason.contains("truncated"), "{}", hook_fail.reason);
    assert_eq!(r.series(SensorChannel::HookLoad).unwrap().t_s.len(), N - 1);

    // Nothing decodes -> error naming file, topic, channel, sequence.
    let chans = vec![TestChannel {
        topic: "/hook".into(),
        kind: "float64",
        messages: (0..3).map(|i| (T0 + i, Payload::Raw(vec![9]))).collect(),
    }];
    let f = McapFile::from_bytes("bad-all.mcap", write_mcap(&chans, Layout::ALL[0])).unwrap();
    let m = mapping("[[channels]]\nchannel='hook_load'\ntopic='/hook'\nfield='data'\n").unwrap();
    let e = read_mcap(&f, &m).unwrap_err().to_string();
    assert!(
        e.contains("bad-all.mcap") && e.contains("/hook") && e.contains("sequence 0") && e.contains("none of the 3"),
        "{e}"
    );
}

#[test]
fn plan_is_printable_and_lists_unmapped() {
    let f = McapFile::from_bytes("plan.mcap", write_mcap(&synthetic_channels("x"), Layout::ALL[2])).unwrap();
    let m = mapping("[[channels]]\nchannel='hook_load'\ntopic='/hook'\nfield='data'\nunit='kN'\n[[channels]]\nchannel='motor_current'\ntopic='/absent'\nfield='v'\n").unwrap();
    let plan = ReadPlan::build(&f.summary().unwrap(), &m, f.read_path()).unwrap();
    let text = plan.to_string();
    assert!(
        text.contains("hook_load") && text.contains("std_msgs/msg/Float64.data") && text.contains("* 1000"),
        "{text}"
    );
    assert!(text.contains("/absent MISSING"), "{text}");
    for t in ["/mc", "/tq", "/imu", "/joints"] {
        assert!(plan.unmapped_topics.iter().any(|u| u == t), "{text}");
    }
}

#[test]
fn unsupported_schema_and_bad_time_source_name_topic() {
    let m = mapping("[[channels]]\nchannel='hook_load'\ntopic='/topic'\nfield='data'\n").unwrap();
    let p = samples_dir().join("talker.mcap");
    let e = read_recording(&p, &m).unwrap_err().to_string();
    assert!(e.contains("talker.mcap") && e.contains("/topic") && e.contains("std_msgs/msg/String"), "{e}");

    let f = McapFile::from_bytes("t.mcap", write_mcap(&synthetic_channels("x"), Layout::ALL[0])).unwrap();
    let m = mapping("[[channels]]\nchannel='hook_load'\ntopic='/hook'\nfield='data'\ntime='header_stamp'\n").unwrap();
    let e = read_mcap(&f, &m).unwrap_err().to_string();
    assert!(e.contains("/hook") && e.contains("no header"), "{e}");
}

// ---------------------------------------------------------------- alignment

fn series(channel: SensorChannel, t: Vec<f64>, v: Vec<f64>) -> ChannelSeries {
    let stats = ChannelStats::compute(&t, &v);
    ChannelSeries { channel, topic: "/x".into(), t_s: t, value: v, nominal_rate_hz: None, stats }
}

#[test]
fn gaps_detected_at_the_right_places() {
    // 100 Hz ramp v = t, with samples missing in (1.0, 1.5) and (3.0, 3.05).
    let t: Vec<f64> = (0..500)
        .map(|i| i as f64 * 0.01)
        .filter(|&t| !((t > 1.0 + 1e-9 && t < 1.5 - 1e-9) || (t > 3.0 + 1e-9 && t < 3.05 - 1e-9)))
        .collect();
    let v = t.clone();
    let a = series(SensorChannel::HookLoad, t, v);
    let b = series(
        SensorChannel::RotarySpeed,
        (0..50).map(|i| i as f64 * 0.1).collect(),
        (0..50).map(|i| i as f64).collect(),
    );
    let params = AlignParams { rate_hz: 20.0, gap_factor: 3.0, method: AlignMethod::Linear, anti_alias: true };
    let fr = align(&[a.clone(), b.clone()], &params).unwrap();
    assert_eq!(fr.gaps.len(), 2, "{:?}", fr.gaps);
    let g = fr.gaps[0];
    assert_eq!(g.channel, SensorChannel::HookLoad);
    assert!((g.start_s - 1.0).abs() < 1e-9 && (g.end_s - 1.5).abs() < 1e-9, "{g:?}");
    assert!((g.nominal_period_s - 0.01).abs() < 1e-9);
    assert!((fr.gaps[1].start_s - 3.0).abs() < 1e-9 && (fr.gaps[1].end_s - 3.05).abs() < 1e-9);
    // grid covers the overlap [0, 4.9] at 20 Hz
    assert_eq!(fr.t_s.len(), 99);
    let hl = fr.column(SensorChannel::HookLoad).unwrap();
    for (k, &tk) in fr.t_s.iter().enumerate() {
        let inside_gap = (tk > 1.0 + 1e-9 && tk < 1.5 - 1e-9) || (tk > 3.0 + 1e-9 && tk < 3.05 - 1e-9);
        if inside_gap {
            assert!(hl[k].is_nan(), "t={tk} should be NaN inside a gap");
        } else {
            assert!((hl[k] - tk).abs() < 1e-9, "t={tk}: {}", hl[k]);
        }
    }
    // Linear interpolation on the 10 Hz channel: value = 10 t.
    let rs = fr.column(SensorChannel::RotarySpeed).unwrap();
    assert!((rs[3] - 1.5).abs() < 1e-9, "{}", rs[3]);
    // As-of join: last value at or before.
    let fr = align(&[b], &AlignParams { method: AlignMethod::AsOf, ..params }).unwrap();
    assert_eq!(fr.columns[0][3], 1.0);
    assert!(fr.gaps.is_empty());
}

#[test]
fn as_of_takes_the_sample_at_a_grid_time_that_coincides_with_it() {
    // Samples at 10 Hz on a nanosecond clock starting at 0.123456789 s, value = sample number.
    // Grid at 10 Hz from the first sample: grid point k is the same nanosecond as sample k, so
    // as-of (and linear) must return exactly k. In f64 the grid `start + k * 0.1` falls below
    // the sample time for 892 of these 3000 points (checked in Python), which used to return k-1.
    let n = 3000u64;
    let t: Vec<f64> = (0..n).map(|k| (123_456_789 + k * 100_000_000) as f64 * 1e-9).collect();
    let v: Vec<f64> = (0..n).map(|k| k as f64).collect();
    let s = series(SensorChannel::HookLoad, t, v);
    for method in [AlignMethod::AsOf, AlignMethod::Linear] {
        let fr =
            align(std::slice::from_ref(&s), &AlignParams { rate_hz: 10.0, gap_factor: 3.0, method, anti_alias: true })
                .unwrap();
        assert_eq!(fr.t_s.len(), n as usize);
        for (k, &x) in fr.columns[0].iter().enumerate() {
            assert_eq!(x, k as f64, "{method:?} at grid point {k}");
        }
    }
    // Between samples, as-of still takes the earlier one: a 20 Hz grid puts every other point
    // half-way, 50 ms after sample k.
    let fr = align(&[s], &AlignParams { rate_hz: 20.0, gap_factor: 3.0, method: AlignMethod::AsOf, anti_alias: true })
        .unwrap();
    assert_eq!(&fr.columns[0][..6], &[0.0, 0.0, 1.0, 1.0, 2.0, 2.0]);
}

/// A 1 kHz series of `f(t)` over `seconds`, on the hook-load channel.
fn khz_series(seconds: f64, mut f: impl FnMut(f64) -> f64) -> ChannelSeries {
    let t: Vec<f64> = (0..=(seconds * 1000.0) as usize).map(|i| i as f64 * 1e-3).collect();
    let v = t.iter().map(|&t| f(t)).collect();
    series(SensorChannel::HookLoad, t, v)
}

/// Amplitude of the best-fitting sinusoid at `f_hz` through `(t, x)` (least squares on sin/cos).
fn tone_amplitude(t: &[f64], x: &[f64], f_hz: f64) -> f64 {
    let w = std::f64::consts::TAU * f_hz;
    let (mut ss, mut cc, mut sc, mut xs, mut xc) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (&t, &x) in t.iter().zip(x) {
        let (s, c) = (w * t).sin_cos();
        ss += s * s;
        cc += c * c;
        sc += s * c;
        xs += x * s;
        xc += x * c;
    }
    let det = ss * cc - sc * sc;
    let (a, b) = ((xs * cc - xc * sc) / det, (xc * ss - xs * sc) / det);
    a.hypot(b)
}

fn sinc(x: f64) -> f64 {
    x.sin() / x
}

#[test]
fn a_faster_channel_is_averaged_over_each_grid_interval_not_aliased() {
    // 1 kHz onto a 100 Hz grid. The ideal boxcar over Δ = 10 ms passes a tone at f with gain
    // sinc(π f Δ); the mean of the 1 kHz linear interpolant adds the interpolation's own
    // low-pass (sinc²(π f δ), δ = 1 ms): 0.99585 at 5 Hz, −0.198 × 0.946 = −0.187 at 130 Hz.
    let params = AlignParams { rate_hz: 100.0, gap_factor: 3.0, method: AlignMethod::Linear, anti_alias: true };
    let tau = std::f64::consts::TAU;
    let pi = std::f64::consts::PI;
    let fr = align(&[khz_series(20.0, |t| (tau * 5.0 * t).sin())], &params).unwrap();
    let keep = 1..fr.t_s.len() - 1; // the end points are the samples themselves
    let a5 = tone_amplitude(&fr.t_s[keep.clone()], &fr.columns[0][keep.clone()], 5.0);
    let ideal5 = sinc(pi * 5.0 * 0.01) * sinc(pi * 5.0 * 0.001).powi(2);
    assert!((a5 - ideal5).abs() < 1e-4, "5 Hz gain {a5}, expected {ideal5}");
    // 130 Hz is above the grid's 50 Hz Nyquist rate: point samples fold it onto 30 Hz at full
    // amplitude; averaged, what folds is its boxcar gain. (The product of the two continuous
    // gains and the exact trapezoid sum differ by 3e-4 here: the tolerance.)
    let fr = align(&[khz_series(20.0, |t| (tau * 130.0 * t).sin())], &params).unwrap();
    let a130 = tone_amplitude(&fr.t_s[keep.clone()], &fr.columns[0][keep.clone()], 30.0);
    let ideal130 = (sinc(pi * 130.0 * 0.01) * sinc(pi * 130.0 * 0.001).powi(2)).abs();
    assert!((a130 - ideal130).abs() < 1e-3, "130 Hz folded with gain {a130}, expected {ideal130}");
    let plain =
        align(&[khz_series(20.0, |t| (tau * 130.0 * t).sin())], &AlignParams { anti_alias: false, ..params }).unwrap();
    let folded = tone_amplitude(&plain.t_s, &plain.columns[0], 30.0);
    assert!((folded - 1.0).abs() < 1e-6, "plain interpolation folds 130 Hz onto 30 Hz whole: {folded}");
}

#[test]
fn averaging_takes_white_noise_down_like_the_features_block_mean() {
    // Seeded white Gaussian noise, σ = 1, at 1 kHz onto a 100 Hz grid. With the grid on the
    // samples, each output is the trapezoid mean (x₋₅/2 + x₋₄ + … + x₄ + x₅/2)/10, whose
    // standard deviation is √(9 + 2/4)/10 = 0.3082 (a plain block of 10 gives 0.3162). 20,000
    // outputs estimate it to 0.5 % (one standard error); the tolerance is 3 %.
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let s = khz_series(200.0, |_| StandardNormal.sample(&mut rng));
    let params = AlignParams { rate_hz: 100.0, gap_factor: 3.0, method: AlignMethod::Linear, anti_alias: true };
    let std = |x: &[f64]| {
        let m = x.iter().sum::<f64>() / x.len() as f64;
        (x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (x.len() - 1) as f64).sqrt()
    };
    let fr = align(std::slice::from_ref(&s), &params).unwrap();
    let n = fr.t_s.len();
    let got = std(&fr.columns[0][1..n - 1]);
    assert!((got / (9.5f64.sqrt() / 10.0) - 1.0).abs() < 0.03, "σ = {got}");
    // The weights, exactly, at one interior grid point (t = 1 s is sample 1000).
    let k = 100;
    let x = &s.value;
    let trapezoid = (x[995] / 2.0 + x[996..1005].iter().sum::<f64>() + x[1005] / 2.0) / 10.0;
    assert!((fr.columns[0][k] - trapezoid).abs() < 1e-12, "{} vs {trapezoid}", fr.columns[0][k]);
    // Without anti-aliasing the grid points are the samples, noise and all.
    let plain = align(&[s], &AlignParams { anti_alias: false, ..params }).unwrap();
    assert!((std(&plain.columns[0]) - 1.0).abs() < 0.05);
}

#[test]
fn averaging_stops_at_gaps_and_as_of_is_never_averaged() {
    // A 1 kHz ramp v = 3t with samples missing in (1.0, 1.5): every averaged point is on the
    // ramp (the interval shrinks symmetrically at the gap), points inside the gap are NaN.
    let t: Vec<f64> = (0..=3000).map(|i| i as f64 * 1e-3).filter(|&t| !(t > 1.0 + 1e-9 && t < 1.5 - 1e-9)).collect();
    let v: Vec<f64> = t.iter().map(|t| 3.0 * t).collect();
    let s = series(SensorChannel::HookLoad, t, v);
    let params = AlignParams { rate_hz: 100.0, gap_factor: 3.0, method: AlignMethod::Linear, anti_alias: true };
    let fr = align(std::slice::from_ref(&s), &params).unwrap();
    for (&tk, &x) in fr.t_s.iter().zip(&fr.columns[0]) {
        if tk > 1.0 + 1e-9 && tk < 1.5 - 1e-9 {
            assert!(x.is_nan(), "t = {tk}");
        } else {
            assert!((x - 3.0 * tk).abs() < 1e-9, "t = {tk}: {x}");
        }
    }
    // A step at t = 0.5 s, as-of at 100 Hz: values stay 0 or 1, never a mean.
    let step = khz_series(1.0, |t| if t < 0.5 { 0.0 } else { 1.0 });
    let fr = align(&[step], &AlignParams { method: AlignMethod::AsOf, ..params }).unwrap();
    assert!(fr.columns[0].iter().all(|&x| x == 0.0 || x == 1.0));
}

#[test]
fn align_errors() {
    let params = AlignParams { rate_hz: 10.0, gap_factor: 3.0, method: AlignMethod::Linear, anti_alias: true };
    let a = series(SensorChannel::HookLoad, vec![0.0, 1.0], vec![0.0, 1.0]);
    let b = series(SensorChannel::MotorCurrent, vec![2.0, 3.0], vec![0.0, 1.0]);
    assert!(align(&[a.clone(), b], &params).unwrap_err().to_string().contains("do not overlap"));
    assert!(align(&[], &params).is_err());
    assert!(align(&[a], &AlignParams { rate_hz: 0.0, ..params }).is_err());
}

// ---------------------------------------------------------------- corrupt files

#[test]
fn corrupt_files_name_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let good = std::fs::read(samples_dir().join("talker.mcap")).unwrap();
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("header_cut.mcap", good[..14].to_vec(), "truncated"),
        ("random.mcap", (0..4096u32).map(|i| (i.wrapping_mul(2654435761) >> 13) as u8).collect(), "leading magic"),
        (
            "wrong_magic.mcap",
            {
                let mut b = good.clone();
                b[1] = b'X';
                b
            },
            "leading magic",
        ),
        ("empty.mcap", Vec::new(), "0 bytes"),
    ];
    for (name, bytes, what) in cases {
        let p = dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        let e = McapFile::open(&p).unwrap_err().to_string();
        assert!(e.contains(name) && e.contains(what), "{name}: {e}");
    }
    let e = McapFile::open(&dir.path().join("missing.mcap")).unwrap_err().to_string();
    assert!(e.contains("missing.mcap"), "{e}");
    // Both magics intact but a damaged body (chunk area overwritten).
    let mut b = good.clone();
    for x in &mut b[40..good.len() / 2] {
        *x = 0xAB;
    }
    let r = McapFile::from_bytes("damaged.mcap", b).and_then(|f| f.streamed_summary());
    let e = r.unwrap_err().to_string();
    assert!(e.contains("damaged.mcap"), "{e}");
}

#[test]
fn corrupt_synthetic_never_panics() {
    let bytes = write_mcap(&synthetic_channels("ab"), Layout::ALL[1]);
    let m = mapping(MAPPING).unwrap();
    for cut in (0..bytes.len()).step_by(97) {
        let mut b = bytes.clone();
        // Flip a byte in the middle but keep the magics so the reader goes deep.
        if cut > 8 && cut < b.len() - 8 {
            b[cut] ^= 0x5A;
        }
        if let Ok(f) = McapFile::from_bytes("flip.mcap", b)
            && let Err(e) = read_mcap(&f, &m)
        {
            assert!(e.to_string().contains("flip.mcap"), "{e}");
        }
    }
}

// ---------------------------------------------------------------- mapping errors

#[test]
fn bad_mappings_name_the_key() {
    let e =
        toml::from_str::<MappingSpec>("[[channels]]\nchannel='hook_load'\ntopic='/h'\nfield='data'\ncolour='red'\n")
            .unwrap_err()
            .to_string();
    assert!(e.contains("colour"), "{e}");
    let e = toml::from_str::<MappingSpec>("[alignment]\nrate=5.0\n").unwrap_err().to_string();
    assert!(e.contains("rate"), "{e}");
    let key = |text: &str| match mapping(text) {
        Err(RecordingError::Mapping { key, .. }) => key,
        other => panic!("{other:?}"),
    };
    assert_eq!(key("[[channels]]\nchannel='bit_wear'\ntopic='/h'\nfield='data'\n"), "channels[0].channel");
    assert_eq!(
        key("[alignment]\nrate_hz=0.0\n[[channels]]\nchannel='hook_load'\ntopic='/h'\nfield='data'\n"),
        "alignment.rate_hz"
    );
    assert_eq!(
        key("[alignment]\ngap_factor=1.0\n[[channels]]\nchannel='hook_load'\ntopic='/h'\nfield='data'\n"),
        "alignment.gap_factor"
    );
    assert_eq!(key("[[channels]]\nchannel='hook_load'\ntopic='/h'\nfield='data'\nunit='rpm'\n"), "channels[0].unit");
    assert_eq!(
        key("[[channels]]\nchannel='hook_load'\ntopic='/h'\nfield='data'\nunit='kN'\nscale=2.0\n"),
        "channels[0].scale"
    );
    assert_eq!(key("[[channels]]\nchannel='hook_load'\ntopic='/h'\nfield='data'\nscale=0.0\n"), "channels[0].scale");
    assert_eq!(
        key("[[channels]]\nchannel='hook_load'\ntopic='/h'\nfield='data'\nnominal_rate_hz=-1.0\n"),
        "channels[0].nominal_rate_hz"
    );
    assert_eq!(
        key(
            "[[channels]]\nchannel='hook_load'\ntopic='/h'\nfield='data'\n[[channels]]\nchannel='hook_load'\ntopic='/g'\nfield='data'\n"
        ),
        "channels[1].channel"
    );
    assert_eq!(key("[[channels]]\nchannel='hook_load'\ntopic=''\nfield='data'\n"), "channels[0].topic");
    assert_eq!(key(""), "channels");
    let msg = mapping("[[channels]]\nchannel='bit_wear'\ntopic='/h'\nfield='data'\n").unwrap_err().to_string();
    assert!(msg.contains("channels[0].channel") && msg.contains("rotary_speed"), "{msg}");
}

#[test]
fn autotraits() {
    fn check<T: Send + Sync + Unpin>() {}
    check::<McapFile>();
    check::<Recording>();
    check::<RecordingError>();
    check::<ValidMapping>();
    check::<AlignedFrame>();
}

#[test]
fn shipped_mappings_parse_and_check() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("datasets/mappings");
    let mut n = 0;
    let entries = std::fs::read_dir(&dir).unwrap_or_else(|e| {
        panic!("{}: {e}; ship at least one mapping file there (e.g. ros2_surface_example.toml)", dir.display())
    });
    for entry in entries {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|e| e == "toml") {
            let text = std::fs::read_to_string(&p).unwrap();
            let spec: MappingSpec = toml::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            spec.check().unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            n += 1;
        }
    }
    assert!(n > 0, "no mapping files in {}", dir.display());
}

#[test]
fn summary_less_file_lists_empty_channels_and_json_header_time() {
    let mut chans = synthetic_channels("x");
    chans[2].messages.clear(); // /tq declared, never written
    let f = McapFile::from_bytes("nosummary.mcap", write_mcap(&chans, Layout::ALL[3])).unwrap();
    assert!(f.mcap_summary().is_none());
    let s = f.summary().unwrap();
    assert_eq!(s.count_source, CountSource::Streamed);
    assert_eq!(s.topics.len(), 5);
    assert_eq!(s.topic("/tq").unwrap().message_count, 0);
    assert!((s.topic("/mc").unwrap().rate_hz.unwrap() - 100.0).abs() < 1e-6);
    // JSON header.stamp = 1 s + 5 ns (see test_writer::encode).
    let m =
        mapping("[[channels]]\nchannel='motor_current'\ntopic='/mc'\nfield='value'\ntime='header_stamp'\n").unwrap();
    let r = read_mcap(&f, &m).unwrap();
    let t = r.series[0].t_s[0];
    assert!((t - (1_000_000_005.0 - T0 as f64) * 1e-9).abs() < 1e-6, "{t}");
    let text = s.to_string();
    assert!(text.contains("/tq") && text.contains("Streamed"), "{text}");
}

#[test]
fn depth_comes_from_a_metadata_key_in_metres_or_feet() {
    let chan = "[[channels]]\nchannel = \"hook_load\"\ntopic = \"/hl\"\nfield = \"value\"\n";
    let spec: MappingSpec =
        toml::from_str(&format!("{chan}[depth]\nrecord = \"rig\"\nkey = \"bit_depth\"\nunit = \"ft\"\n")).unwrap();
    let d = spec.check().unwrap().depth.unwrap();
    let rec = |v: &str| vec![("rig".to_string(), [("bit_depth".to_string(), v.to_string())].into_iter().collect())];
    // 1 ft = 0.3048 m exactly (international foot).
    assert!((d.find(&rec("4500")).unwrap() - 1371.6).abs() < 1e-9);
    assert!(d.find(&rec("-3")).unwrap_err().contains("expected a depth > 0"));
    assert!(d.find(&[]).unwrap_err().contains("no Metadata record `rig` with key `bit_depth`"));
    let bad: MappingSpec =
        toml::from_str(&format!("{chan}[depth]\nrecord = \"rig\"\nkey = \"d\"\nunit = \"yd\"\n")).unwrap();
    match bad.check() {
        Err(RecordingError::Mapping { key, .. }) => assert_eq!(key, "depth.unit"),
        other => panic!("{other:?}"),
    }
}
