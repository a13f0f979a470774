//! `calibrate`: a rig file fitted to recordings through the usual ingest path.
//!
//! Twin recordings are made from the generic torsional test rig with parameters changed from the
//! template's and not given to the calibrator; the expected values are those hidden parameters
//! and the goals of tracker issue 18 (stiffness and inertia within 5 %, friction levels within
//! 10 %). A recording made by an independent model is in tests/py_fixtures.rs.

use std::path::Path;

use arrow_array::types::Float64Type;
use arrow_array::{Array, RecordBatch, cast::AsArray};
use drilltwin::calibrate::{Feature, RigObjective, Target, TargetFeature, parse_rig};
use drilltwin::dataset::Dataset;
use drilltwin::pipeline::{self, PipelineError, RunOptions, StageRegistry, TomlSource, ValidPipeline};
use drilltwin::recordings::{ExportOptions, ExportSeries, write_run};
use drilltwin::stages::calibrate::read_rig_document;

use crate::util::Workdir;

pub(crate) fn crate_path(p: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p).display().to_string()
}

/// The template with `hidden` parameters (dotted key, value).
fn hidden_rig(hidden: &[(&str, f64)]) -> toml::Value {
    let (mut doc, _) = read_rig_document(Path::new(&template())).unwrap();
    for (k, v) in hidden {
        drilltwin::study::patch_value(&mut doc, k, &toml::Value::Float(*v)).unwrap();
    }
    doc
}

/// The channels a twin recording holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Logged {
    /// The surface speed alone.
    Speed,
    /// Surface speed and torque.
    SpeedTorque,
    /// Surface and lower-disc (bit) speed: a rig with an encoder on each disc.
    SpeedBit,
}

/// A `seconds` long twin recording of `doc` at its nominal point as MCAP (topics of
/// datasets/mappings/drilltwin_export.toml) holding the `logged` channels.
pub(crate) fn twin_recording(doc: &toml::Value, seconds: f64, logged: Logged, seed: u64) -> Vec<u8> {
    let objective = RigObjective {
        document: doc.clone(),
        parameters: vec![],
        targets: vec![],
        duration_s: seconds,
        // Long enough for the stick-slip to build up from rest (about 10 s on this rig): the
        // recording is of a rig on its limit cycle.
        warmup_s: 20.0,
        seed,
    };
    let (_, rig) = objective.rig_at(&[]).unwrap();
    let wants = |feature| TargetFeature { feature, recorded: 0.0, tolerance: 1.0 };
    let target = Target {
        recording_id: String::new(),
        setpoint_rpm: None,
        features: vec![wants(Feature::MeanTorque), wants(Feature::BitSsi)],
    };
    let (_, s) = objective.simulate(&rig, &target).unwrap();
    let t0 = s.t_s[0];
    let t: Vec<f64> = s.t_s.iter().map(|t| t - t0).collect();
    let mut series = vec![ExportSeries {
        topic: "/surface/rotary_speed",
        quantity: "rotary_speed",
        unit: "rad/s",
        t_s: &t,
        values: &s.rotary_speed,
    }];
    if logged == Logged::SpeedTorque {
        series.push(ExportSeries {
            topic: "/surface/surface_torque",
            quantity: "surface_torque",
            unit: "N*m",
            t_s: &t,
            values: &s.surface_torque,
        });
    }
    if logged == Logged::SpeedBit {
        series.push(ExportSeries {
            topic: "/downhole/bit_speed",
            quantity: "bit_speed",
            unit: "rad/s",
            t_s: &t,
            values: &s.bit_speed[..t.len()],
        });
    }
    write_run(&series, &Default::default(), &ExportOptions::default()).unwrap()
}

/// Writes `bytes` as `recordings/T1/<name>` under `wd` (trip T1).
fn put(wd: &Workdir, name: &str, bytes: &[u8]) {
    let rec = wd.join("recordings/T1");
    std::fs::create_dir_all(&rec).unwrap();
    std::fs::write(rec.join(name), bytes).unwrap();
}

/// The torsional test rig template, as a path.
fn template() -> String {
    crate_path("datasets/rigs/torsional_test_rig.toml")
}

/// A pipeline ingesting `recordings/` (trip T1) and calibrating the torsional test rig with
/// `parameters` (TOML array-of-tables text) and `extra` keys.
pub(crate) fn pipeline_text(recordings: &Path, rig: &str, parameters: &str, extra: &str) -> String {
    format!(
        r#"[pipeline]
name = "calibrate_test"
seed = 7

[stages.ingest]
recordings = "{recordings}"
mapping = "{mapping}"
trip_id = "parent_dir"

[stages.calibrate]
rig = "{rig}"
duration_s = 12.0
{extra}
[stages.calibrate.fit]
design_points = 12
max_iterations = 120
{parameters}"#,
        recordings = recordings.display(),
        mapping = crate_path("datasets/mappings/drilltwin_export.toml"),
    )
}

pub(crate) const STIFFNESS_AND_INERTIA: &str = r#"
[[stages.calibrate.parameters]]
key = "string.materials.steel.shear_modulus"
min = 4.0e10
max = 1.5e11
[[stages.calibrate.parameters]]
key = "string.elements.2.polar_inertia"
min = 0.05
max = 0.2
"#;

const FRICTION: &str = r#"
[[stages.calibrate.parameters]]
key = "bit_rock.mu_static"
min = 0.6
max = 1.0
scale = "linear"
[[stages.calibrate.parameters]]
key = "bit_rock.mu_kinetic"
min = 0.15
max = 0.45
scale = "linear"
"#;

pub(crate) fn run(out: &Path, text: &str) -> Result<pipeline::RunSummary, PipelineError> {
    let p = ValidPipeline::from_source(
        TomlSource { file: "calibrate_test.toml".into(), text: text.into() },
        &StageRegistry::builtin(),
    )?;
    pipeline::run(&p, &RunOptions::new(out))
}

fn table(root: &Path, name: &str) -> RecordBatch {
    Dataset::open(&root.join(name)).unwrap().read_table().unwrap()
}

/// `calibration` as (parameter, value, identifiable, note).
pub(crate) fn calibration(root: &Path) -> Vec<(String, f64, bool, String)> {
    let t = table(root, "calibration");
    let key = t.column_by_name("parameter").unwrap().as_string::<i32>();
    let value = t.column_by_name("value").unwrap().as_primitive::<Float64Type>();
    let ok = t.column_by_name("identifiable").unwrap().as_boolean();
    let note = t.column_by_name("note").unwrap().as_string::<i32>();
    (0..t.num_rows()).map(|i| (key.value(i).into(), value.value(i), ok.value(i), note.value(i).into())).collect()
}

/// `calibration_fit` as feature → (recorded, simulated).
pub(crate) fn fitted(root: &Path) -> std::collections::BTreeMap<String, (f64, f64)> {
    let t = table(root, "calibration_fit");
    let f = t.column_by_name("feature").unwrap().as_string::<i32>();
    let r = t.column_by_name("recorded").unwrap().as_primitive::<Float64Type>();
    let s = t.column_by_name("simulated").unwrap().as_primitive::<Float64Type>();
    (0..t.num_rows()).map(|i| (f.value(i).to_string(), (r.value(i), s.value(i)))).collect()
}

const HIDDEN: [(&str, f64); 4] = [
    ("string.materials.steel.shear_modulus", 8.6e10),
    ("string.elements.2.polar_inertia", 0.088),
    ("bit_rock.mu_static", 0.86),
    ("bit_rock.mu_kinetic", 0.27),
];

#[test]
fn a_twin_recording_with_speed_and_torque_is_calibrated_back_to_its_hidden_parameters() {
    let wd = Workdir::new();
    put(&wd, "hidden.mcap", &twin_recording(&hidden_rig(&HIDDEN), 30.0, Logged::SpeedTorque, 1));
    let out = wd.join("out");
    let params = format!("{STIFFNESS_AND_INERTIA}{FRICTION}");
    let text = pipeline_text(&wd.join("recordings"), &template(), &params, "");
    let summary = run(&out, &text).unwrap_or_else(|e| panic!("{e:#}"));
    assert_eq!(summary.failed_items(), 0, "{summary}");
    let cal = calibration(&out);
    // Goals of the issue: stiffness and inertia within 5 %, friction levels within 10 %.
    for ((key, value, identified, note), (hidden_key, truth)) in cal.iter().zip(HIDDEN) {
        assert_eq!(key, hidden_key);
        eprintln!("speed + torque: {key} = {value:.5e} (hidden {truth:.5e}), identified {identified} {note}");
        let goal = if key.starts_with("bit_rock") { 0.10 } else { 0.05 };
        assert!((value / truth - 1.0).abs() <= goal, "{key}: {value} against the hidden {truth} ({note})");
        assert!(identified, "{key}: {note}");
    }
    // The calibrated twin reproduces the recording's stick-slip index within 10 % and its
    // oscillation frequency within 5 %.
    let fit = fitted(&out);
    let (r, s) = fit["surface_ssi"];
    assert!((s / r - 1.0).abs() <= 0.10, "surface SSI {s} against {r}");
    let (r, s) = fit["oscillation_frequency"];
    assert!((s / r - 1.0).abs() <= 0.05, "frequency {s} against {r}");
    // The calibrated rig file holds the values and is a rig drilltwin can simulate.
    let (doc, _) = read_rig_document(&out.join("calibrated_rigs/torsional_test_rig.toml")).unwrap();
    let rig = parse_rig(doc).unwrap();
    assert_eq!(rig.bit_rock.mu_static, cal[2].1);
    assert_eq!(rig.string.materials["steel"].shear_modulus, cal[0].1);
    // Recorded and simulated signals are there for the overlay.
    let sig = table(&out, "calibration_signals");
    let src = sig.column_by_name("source").unwrap().as_string::<i32>();
    assert!((0..sig.num_rows()).any(|i| src.value(i) == "recorded"));
    assert!((0..sig.num_rows()).any(|i| src.value(i) == "simulated"));
}

#[test]
fn from_the_speed_alone_each_parameter_is_either_recovered_or_reported_unidentifiable() {
    // The surface speed carries the stick-slip frequency, √(k/J) to first order, and the swing of
    // the drive: whatever the calibration claims to know from it must be right, and what it
    // cannot tell apart must be said.
    let wd = Workdir::new();
    // Only the free parameters differ from the template: a wrong fixed parameter (friction here)
    // would bias the free ones, which no identifiability analysis can see (docs/stages/calibrate.md).
    put(&wd, "speed_only.mcap", &twin_recording(&hidden_rig(&HIDDEN[..2]), 30.0, Logged::Speed, 2));
    let out = wd.join("out");
    let text = pipeline_text(&wd.join("recordings"), &template(), STIFFNESS_AND_INERTIA, "");
    run(&out, &text).unwrap_or_else(|e| panic!("{e:#}"));
    let fit = fitted(&out);
    assert!(!fit.contains_key("mean_torque"), "no torque features without a torque channel: {fit:?}");
    for ((key, value, identified, note), (_, truth)) in calibration(&out).iter().zip(HIDDEN) {
        eprintln!("speed only: {key} = {value:.5e} (hidden {truth:.5e}), identified {identified} {note}");
        if *identified {
            assert!((value / truth - 1.0).abs() <= 0.05, "{key} claimed identified: {value} against {truth}");
        } else {
            assert!(!note.is_empty(), "{key}: not identifiable without a reason");
        }
    }
    let (r, s) = fit["oscillation_frequency"];
    assert!((s / r - 1.0).abs() <= 0.05, "frequency {s} against {r}");
}

#[test]
fn a_twin_recording_of_both_discs_speeds_is_calibrated_or_says_what_it_cannot_tell() {
    // A rig with an encoder on each disc and no torque sensor. The lower disc's speed carries the
    // brake's friction only through the twist released at breakaway, k·Δθ = (μ_s − μ_k)·W·R: a
    // common shift of both levels moves the mean twist and nothing either speed shows. So the
    // stiffness and inertia must come back within 5 %, and each friction level within 10 % or
    // reported as not determined, with the difference μ_s − μ_k within 10 % either way.
    let wd = Workdir::new();
    put(&wd, "both_discs.mcap", &twin_recording(&hidden_rig(&HIDDEN), 30.0, Logged::SpeedBit, 6));
    let out = wd.join("out");
    let params = format!("{STIFFNESS_AND_INERTIA}{FRICTION}");
    let text = pipeline_text(&wd.join("recordings"), &template(), &params, "");
    let summary = run(&out, &text).unwrap_or_else(|e| panic!("{e:#}"));
    assert_eq!(summary.failed_items(), 0, "{summary}");
    let fit = fitted(&out);
    assert!(fit.contains_key("sticking_fraction") && fit.contains_key("bit_ssi"), "{fit:?}");
    assert!(!fit.contains_key("mean_torque"), "no torque features without a torque channel: {fit:?}");
    let cal = calibration(&out);
    for ((key, value, identified, note), (hidden_key, truth)) in cal.iter().zip(HIDDEN) {
        assert_eq!(key, hidden_key);
        eprintln!("both speeds: {key} = {value:.5e} (hidden {truth:.5e}), identified {identified} {note}");
        if key.starts_with("bit_rock") {
            assert!(*identified || !note.is_empty(), "{key}: not identified without a reason");
            if *identified {
                assert!((value / truth - 1.0).abs() <= 0.10, "{key} claimed identified: {value} against {truth}");
            }
        } else {
            assert!((value / truth - 1.0).abs() <= 0.05, "{key}: {value} against the hidden {truth} ({note})");
            assert!(identified, "{key}: {note}");
        }
    }
    let difference = cal[2].1 - cal[3].1;
    eprintln!("both speeds: mu_static - mu_kinetic = {difference:.4} (hidden {:.4})", HIDDEN[2].1 - HIDDEN[3].1);
    assert!((difference / (HIDDEN[2].1 - HIDDEN[3].1) - 1.0).abs() <= 0.10, "μ_s − μ_k = {difference}");
    let (r, s) = fit["oscillation_frequency"];
    assert!((s / r - 1.0).abs() <= 0.05, "frequency {s} against {r}");
    // The overlay holds the bit speed, recorded and simulated.
    let sig = table(&out, "calibration_signals");
    assert_eq!(sig.column_by_name("bit_speed_rad_s").unwrap().null_count(), 0);
}

#[test]
fn recordings_at_two_operating_points_are_fitted_jointly() {
    // One rig, two speed setpoints: each recording's runs are simulated at its own mean speed
    // (setpoint_from_recording), and one parameter set must reproduce both. Same goals.
    let wd = Workdir::new();
    let at = |rpm: f64| {
        let mut h: Vec<(&str, f64)> = HIDDEN.to_vec();
        h.push(("operating.rpm", rpm));
        hidden_rig(&h)
    };
    put(&wd, "rpm32.mcap", &twin_recording(&at(32.0), 20.0, Logged::SpeedTorque, 31));
    put(&wd, "rpm40.mcap", &twin_recording(&at(40.0), 20.0, Logged::SpeedTorque, 32));
    let out = wd.join("out");
    let params = format!("{STIFFNESS_AND_INERTIA}{FRICTION}");
    let text = pipeline_text(&wd.join("recordings"), &template(), &params, "");
    let summary = run(&out, &text).unwrap_or_else(|e| panic!("{e:#}"));
    assert_eq!(summary.failed_items(), 0, "{summary}");
    for ((key, value, identified, note), (hidden_key, truth)) in calibration(&out).iter().zip(HIDDEN) {
        assert_eq!(key, hidden_key);
        eprintln!("two operating points: {key} = {value:.5e} (hidden {truth:.5e}), identified {identified} {note}");
        let goal = if key.starts_with("bit_rock") { 0.10 } else { 0.05 };
        assert!((value / truth - 1.0).abs() <= goal, "{key}: {value} against the hidden {truth} ({note})");
    }
    // Both recordings are matched, each at its own speed.
    let t = table(&out, "calibration_fit");
    let ids = t.column_by_name("recording_id").unwrap().as_string::<i32>();
    let feature = t.column_by_name("feature").unwrap().as_string::<i32>();
    let rec = t.column_by_name("recorded").unwrap().as_primitive::<Float64Type>();
    let sim = t.column_by_name("simulated").unwrap().as_primitive::<Float64Type>();
    let mut speeds = Vec::new();
    for i in 0..t.num_rows() {
        match feature.value(i) {
            "mean_speed" => speeds.push(rec.value(i) * 60.0 / std::f64::consts::TAU),
            "oscillation_frequency" => {
                let (r, s) = (rec.value(i), sim.value(i));
                assert!((s / r - 1.0).abs() <= 0.05, "{}: frequency {s} against {r}", ids.value(i));
            }
            _ => {}
        }
    }
    speeds.sort_by(f64::total_cmp);
    assert!((speeds[0] - 32.0).abs() < 0.5 && (speeds[1] - 40.0).abs() < 0.5, "mean speeds {speeds:?} rpm");
}

#[test]
fn a_steady_recording_is_refused_as_nothing_to_fit() {
    let wd = Workdir::new();
    // At 120 rpm the template rig turns steadily (the brake's friction has decayed to its kinetic level).
    put(&wd, "steady.mcap", &twin_recording(&hidden_rig(&[("operating.rpm", 120.0)]), 12.0, Logged::SpeedTorque, 3));
    let out = wd.join("out");
    let text = pipeline_text(&wd.join("recordings"), &template(), STIFFNESS_AND_INERTIA, "");
    let e = format!("{:#}", run(&out, &text).unwrap_err());
    assert!(e.contains("no oscillation to fit") && e.contains("steady.mcap"), "{e}");
    assert!(!out.join("calibration").exists(), "no partial output");
}

#[test]
fn missing_channels_bad_bounds_and_unknown_keys_are_named() {
    let wd = Workdir::new();
    put(&wd, "speed.mcap", &twin_recording(&hidden_rig(&[]), 12.0, Logged::Speed, 4));
    let rig = crate_path("datasets/rigs/torsional_test_rig.toml");
    let recs = wd.join("recordings");

    // Torque features asked of a speed-only recording.
    let text =
        pipeline_text(&recs, &rig, STIFFNESS_AND_INERTIA, r#"features = ["oscillation_frequency", "mean_torque"]"#);
    let e = format!("{:#}", run(&wd.join("o1"), &text).unwrap_err());
    assert!(e.contains("mean_torque") && e.contains("surface_torque_nm") && e.contains("speed.mcap"), "{e}");
    // Bit-speed and torque features together: both channels are named.
    let text = pipeline_text(&recs, &rig, STIFFNESS_AND_INERTIA, r#"features = ["sticking_fraction", "mean_torque"]"#);
    let e = format!("{:#}", run(&wd.join("o1b"), &text).unwrap_err());
    assert!(e.contains("`bit_speed_rad_s` and `surface_torque_nm`") && e.contains("speed.mcap"), "{e}");

    // Inverted bounds: the pipeline file, line and key.
    let inverted = STIFFNESS_AND_INERTIA.replace("min = 0.05\nmax = 0.2", "min = 0.2\nmax = 0.05");
    let e = run(&wd.join("o2"), &pipeline_text(&recs, &rig, &inverted, "")).unwrap_err();
    match &e {
        PipelineError::Config { file, line, key, message } => {
            assert_eq!(file, "calibrate_test.toml");
            assert!(line.is_some(), "{e}");
            assert_eq!(key, "stages.calibrate.parameters");
            assert!(message.contains("string.elements.2.polar_inertia") && message.contains("inverted"), "{message}");
        }
        other => panic!("expected a config error, got {other}"),
    }

    // A key the rig file does not have.
    let typo = STIFFNESS_AND_INERTIA.replace("string.elements.2.polar_inertia", "string.elements.2.polar_inertai");
    let e = format!("{:#}", run(&wd.join("o3"), &pipeline_text(&recs, &rig, &typo, "")).unwrap_err());
    assert!(e.contains("polar_inertai"), "{e}");

    // A recording without the surface speed (torque only).
    let only_torque = wd.join("torque_only/T1");
    std::fs::create_dir_all(&only_torque).unwrap();
    let n = 12_000;
    let t: Vec<f64> = (0..n).map(|i| i as f64 * 1e-3).collect();
    let v: Vec<f64> = (0..n).map(|i| 5.0 + (i as f64 * 0.017).sin()).collect();
    let series = [ExportSeries {
        topic: "/surface/surface_torque",
        quantity: "surface_torque",
        unit: "N*m",
        t_s: &t,
        values: &v,
    }];
    std::fs::write(
        only_torque.join("torque.mcap"),
        write_run(&series, &Default::default(), &ExportOptions::default()).unwrap(),
    )
    .unwrap();
    let text = pipeline_text(&wd.join("torque_only"), &rig, STIFFNESS_AND_INERTIA, "");
    let e = format!("{:#}", run(&wd.join("o4"), &text).unwrap_err());
    assert!(e.contains("rotary_speed_rad_s") && e.contains("torque.mcap"), "{e}");
}

#[test]
fn an_optimiser_that_runs_out_of_iterations_keeps_its_best_point_and_exits_1() {
    let wd = Workdir::new();
    put(&wd, "hidden.mcap", &twin_recording(&hidden_rig(&HIDDEN), 12.0, Logged::SpeedTorque, 5));
    let text = pipeline_text(&wd.join("recordings"), &template(), STIFFNESS_AND_INERTIA, "")
        .replace("design_points = 12\nmax_iterations = 120", "design_points = 0\nstarts = 1\nmax_iterations = 2");
    std::fs::write(wd.join("p.toml"), text).unwrap();
    let o = wd.drilltwin(&["--out", "out", "calibrate", "--pipeline", "p.toml"]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "{stdout}\n{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("did not converge in 2 iterations"), "{stdout}");
    assert_eq!(calibration(&wd.join("out")).len(), 2, "the best point so far is written");
    assert!(wd.join("out/calibrated_rigs/torsional_test_rig.toml").exists());
}

/// The directory of the independent-writer fixtures (.ci/run), or `None` (test skipped).
fn py_fixtures() -> Option<std::path::PathBuf> {
    let d = std::env::var_os("DRILLTWIN_PY_MCAP_FIXTURES").map(std::path::PathBuf::from);
    if d.is_none() {
        eprintln!(
            "SKIPPED: DRILLTWIN_PY_MCAP_FIXTURES is not set (.ci/run runs tests/py/torsional_rig_recording.py into it)"
        );
    }
    d
}

#[test]
fn an_independent_rig_models_recording_is_reproduced_in_stick_slip_index_and_frequency() {
    // tests/py/torsional_rig_recording.py: a two-inertia rig with a Karnopp-stick Stribeck brake,
    // integrated in plain Python and written with the Python mcap package. Its frequency (mean
    // crossings) and surface SSI (noise-free) are computed there, not by drilltwin.
    let Some(dir) = py_fixtures() else { return };
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("torsional_rig.json")).unwrap_or_else(|e| {
            panic!("torsional_rig.json: {e} (run tests/py/torsional_rig_recording.py into the fixtures)")
        }))
        .unwrap();
    let (py_freq, py_ssi) = (meta["frequency_hz"].as_f64().unwrap(), meta["surface_ssi"].as_f64().unwrap());
    let wd = Workdir::new();
    let rec = wd.join("recordings/T1");
    std::fs::create_dir_all(&rec).unwrap();
    std::fs::copy(dir.join("torsional_rig.mcap"), rec.join("torsional_rig.mcap")).unwrap();
    let out = wd.join("out");
    let params = format!("{STIFFNESS_AND_INERTIA}{FRICTION}");
    let text = pipeline_text(&wd.join("recordings"), &template(), &params, "");
    run(&out, &text).unwrap_or_else(|e| panic!("{e:#}"));
    let fit = fitted(&out);
    // Measured on the recording: the frequency as the Python script's crossings give it (a limit
    // cycle's period is the same by either estimator, to its ≈ 0.1 % jitter); the SSI of the
    // noisy recording sits above the noise-free one by the noise's extremes (0.05 rad/s on 1 kHz
    // samples, 0.016 rad/s on the 100 Hz block means: ≈ 2·3σ on a 2.2 rad/s swing, ≈ 4 %).
    let (rec_freq, sim_freq) = fit["oscillation_frequency"];
    let (rec_ssi, sim_ssi) = fit["surface_ssi"];
    assert!((rec_freq / py_freq - 1.0).abs() <= 0.005, "recorded frequency {rec_freq} against the model's {py_freq}");
    assert!((rec_ssi / py_ssi - 1.0).abs() <= 0.06, "recorded SSI {rec_ssi} against the model's noise-free {py_ssi}");
    // The calibrated twin: within 10 % of the stick-slip index and 5 % of the frequency.
    assert!((sim_ssi / py_ssi - 1.0).abs() <= 0.10, "simulated SSI {sim_ssi} against {py_ssi}");
    assert!((sim_freq / py_freq - 1.0).abs() <= 0.05, "simulated frequency {sim_freq} against {py_freq}");
    // The lower disc's encoder (/downhole/bit_speed, the mapping's optional bit speed): the twin's
    // bit stick-slip index within the same 10 %, and its sticking fraction within 0.03 of the
    // model's (three times the fit's floor for it: the twin's regularised friction and the
    // Karnopp stick band pass through |ω| < 0.1 rad/s at different rates).
    let (py_bit_ssi, py_sticking) = (meta["bit_ssi"].as_f64().unwrap(), meta["sticking_fraction"].as_f64().unwrap());
    let (_, sim_bit_ssi) = fit["bit_ssi"];
    let (_, sim_sticking) = fit["sticking_fraction"];
    eprintln!(
        "independent rig: bit SSI {sim_bit_ssi:.4} (model {py_bit_ssi:.4}), sticking {sim_sticking:.4} (model {py_sticking:.4})"
    );
    assert!((sim_bit_ssi / py_bit_ssi - 1.0).abs() <= 0.10, "simulated bit SSI {sim_bit_ssi} against {py_bit_ssi}");
    assert!((sim_sticking - py_sticking).abs() <= 0.03, "simulated sticking {sim_sticking} against {py_sticking}");
    for (key, value, identified, note) in calibration(&out) {
        eprintln!("independent rig: {key} = {value:.5e}, identified {identified} {note}");
    }

    // The same rig turning steadily at 120 rpm: said so, not fitted.
    let steady = wd.join("steady/T1");
    std::fs::create_dir_all(&steady).unwrap();
    std::fs::copy(dir.join("steady_rig.mcap"), steady.join("steady_rig.mcap")).unwrap();
    let text = pipeline_text(&wd.join("steady"), &template(), STIFFNESS_AND_INERTIA, "");
    let e = format!("{:#}", run(&wd.join("out_steady"), &text).unwrap_err());
    assert!(e.contains("no oscillation to fit") && e.contains("steady_rig.mcap"), "{e}");
}

#[test]
fn the_built_in_rigs_in_rig_form_are_the_drives_the_scenarios_run_on() {
    use drilltwin::scenario::TopDriveParams;
    let rig = |name: &str| {
        let (doc, files) = read_rig_document(Path::new(&crate_path(&format!("datasets/rigs/{name}.toml")))).unwrap();
        assert_eq!(files.len(), if name == "torsional_test_rig" { 1 } else { 2 }, "{name}: {files:?}");
        parse_rig(doc).unwrap_or_else(|e| panic!("{name}: {e}"))
    };
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1.0);
    for (name, builtin) in [("lab_rig", TopDriveParams::lab_rig()), ("field_string", TopDriveParams::field())] {
        let td = rig(name).top_drive().unwrap();
        assert_eq!(td.motor, builtin.motor, "{name}");
        assert_eq!(td.gearbox_inertia, builtin.gearbox_inertia, "{name}");
        assert!(
            close(td.controller.kp, builtin.controller.kp) && close(td.controller.ki, builtin.controller.ki),
            "{name}: {td:?}"
        );
        assert_eq!(td.controller.current_bandwidth, builtin.controller.current_bandwidth);
    }
    // What each rig records: the built-in rigs' five surface channels in SI; the torsional rig's two
    // encoders in rpm and its torque sensor.
    use drilltwin::recordings::SensorChannel::{BitSpeed, RotarySpeed, SurfaceTorque};
    assert_eq!(rig("lab_rig").recorded_channels().unwrap(), Default::default());
    let ttr = rig("torsional_test_rig").recorded_channels().unwrap();
    assert_eq!(ttr.channels, [RotarySpeed, SurfaceTorque, BitSpeed]);
    let units: Vec<(_, &str)> = ttr.units.iter().map(|(c, (u, _))| (*c, u.as_str())).collect();
    assert_eq!(units, [(RotarySpeed, "rpm"), (BitSpeed, "rpm")]);
    // A channel or unit that does not exist is refused, naming the key.
    for (key, value, words) in [
        ("sensors.channels.2", toml::Value::String("bit_sped".into()), "sensors.channels[2]"),
        ("sensors.units.rotary_speed", toml::Value::String("N".into()), "sensors.units.rotary_speed"),
    ] {
        let mut doc = hidden_rig(&[]);
        drilltwin::study::patch_value(&mut doc, key, &value).unwrap();
        let e = parse_rig(doc).unwrap_err().to_string();
        assert!(e.contains(words), "{e}");
    }
    // The generic rig's stiff preset: pole placement on its drive-side inertia (n²·J_m + gearbox +
    // the top element's 1e-3 kg·m²) at 5 Hz, ζ = 0.7.
    let td = rig("torsional_test_rig").top_drive().unwrap();
    let j = 30.0f64.powi(2) * 2e-5 + 0.10 + 1e-3;
    let wn = std::f64::consts::TAU * 5.0;
    assert!(close(td.controller.ki, wn * wn * j) && close(td.controller.kp, 2.0 * 0.7 * wn * j), "{td:?}");
}

#[test]
fn a_rig_file_is_simulated_trained_on_and_its_recordings_classified() {
    // pipelines/your_rig.toml on the torsional test rig (standing in for a calibrated copy):
    // its scenario set simulated with the rig's drive and sensors, a classifier trained on the
    // channels the rig records, and twin recordings of the rig classified.
    let wd = Workdir::new();
    put(&wd, "sticking.mcap", &twin_recording(&hidden_rig(&HIDDEN), 20.0, Logged::SpeedTorque, 21));
    let smooth = hidden_rig(&[("bit_rock.mu_static", 0.34), ("bit_rock.mu_kinetic", 0.29)]);
    put(&wd, "smooth.mcap", &twin_recording(&smooth, 20.0, Logged::SpeedTorque, 22));
    put(&wd, "sticking_speed_only.mcap", &twin_recording(&hidden_rig(&HIDDEN), 20.0, Logged::Speed, 23));
    let text = std::fs::read_to_string(crate_path("pipelines/your_rig.toml"))
        .unwrap()
        .replace("out/my_rig/calibrated_rigs/torsional_test_rig.toml", &template())
        .replace(
            "datasets/scenarios/torsional_test_rig.toml",
            &crate_path("datasets/scenarios/torsional_test_rig.toml"),
        )
        // These recordings are written in SI (twin_recording), not in the rig's rpm.
        .replace("datasets/mappings/torsional_test_rig.toml", &crate_path("datasets/mappings/drilltwin_export.toml"))
        .replace(
            "datasets/locations/torsional_test_rig.toml",
            &crate_path("datasets/locations/torsional_test_rig.toml"),
        )
        .replace(
            "datasets/inventory/torsional_test_rig.toml",
            &crate_path("datasets/inventory/torsional_test_rig.toml"),
        )
        .replace("recordings = \"recordings\"", &format!("recordings = \"{}\"", wd.join("recordings").display()))
        .replace("runs_per_scenario = 8", "runs_per_scenario = 4")
        .replace("k = 4", "k = 2");
    let out = wd.join("out");
    run(&out, &text).unwrap_or_else(|e| panic!("{e:#}"));
    let runs = table(&out, "runs");
    let agrees = runs.column_by_name("label_agrees").unwrap().as_boolean();
    assert_eq!(agrees.true_count(), runs.num_rows(), "every scenario run measures its intended label");
    let cls = table(&out, "recording_classification");
    let path = cls.column_by_name("path").unwrap().as_string::<i32>();
    let set = cls.column_by_name("channel_set").unwrap().as_string::<i32>();
    let dominant = cls.column_by_name("dominant_label").unwrap().as_string::<i32>();
    let of = |name: &str| {
        let i = (0..cls.num_rows()).find(|&i| path.value(i).ends_with(name)).unwrap_or_else(|| panic!("{name}"));
        (set.value(i).to_string(), dominant.value(i).to_string())
    };
    assert_eq!(of("/sticking.mcap"), ("speed_torque".into(), "stick_slip_high".into()));
    assert_eq!(of("/smooth.mcap"), ("speed_torque".into(), "normal".into()));
    assert_eq!(of("/sticking_speed_only.mcap"), ("speed".into(), "stick_slip_high".into()));

    // Life from the rig's own stress-history database: the stick-slipping recording damages the
    // shaft hub, the smooth one far less (its torque barely fluctuates), and every component of
    // the inventory gets a finite remaining life.
    let id_of = |name: &str| {
        let ids = cls.column_by_name("recording_id").unwrap().as_string::<i32>();
        let i = (0..cls.num_rows()).find(|&i| path.value(i).ends_with(name)).unwrap();
        ids.value(i).to_string()
    };
    let life = table(&out, "recording_life");
    let rid = life.column_by_name("recording_id").unwrap().as_string::<i32>();
    let loc = life.column_by_name("location").unwrap().as_string::<i32>();
    let dmg = life.column_by_name("damage_per_h").unwrap().as_primitive::<Float64Type>();
    let rate = |name: &str| {
        let id = id_of(name);
        let i = (0..life.num_rows()).find(|&i| rid.value(i) == id && loc.value(i) == "bit_sub").unwrap();
        dmg.value(i)
    };
    let (sticking, smooth) = (rate("/sticking.mcap"), rate("/smooth.mcap"));
    assert!(sticking > 0.0 && sticking.is_finite(), "stick-slip damage rate {sticking}");
    assert!(smooth < 0.01 * sticking, "smooth {smooth} against stick-slip {sticking} per hour");
    let comp = table(&out, "component_life");
    let remaining = comp.column_by_name("remaining_life_h").unwrap().as_primitive::<Float64Type>();
    assert_eq!(comp.num_rows(), 2);
    assert!((0..2).all(|i| remaining.is_valid(i) && remaining.value(i).is_finite() && remaining.value(i) > 0.0));
    eprintln!(
        "torsional rig life: damage/h at the hub stick-slip {sticking:.3e}, smooth {smooth:.3e}; remaining {:?} h",
        remaining.values()
    );
}

#[test]
fn the_tutorials_demo_recording_is_the_rigs_channels_in_its_units_and_ingests_through_its_mapping() {
    // docs/your_rig.md, step 2: pipelines/your_rig_demo.toml writes the hidden rig's recording
    // as the template rig's logger would (both encoders in rpm, torque in N·m), and the template
    // mapping reads it back in SI: the disc speeds average the 40 rpm setpoint, 40·2π/60 rad/s.
    let wd = Workdir::new();
    let demo = std::fs::read_to_string(crate_path("pipelines/your_rig_demo.toml")).unwrap();
    let out = wd.join("demo");
    run(&out, &demo).unwrap_or_else(|e| panic!("{e:#}"));
    let exported = table(&out, "exported_recordings");
    assert_eq!(exported.num_rows(), 1);
    let rel = exported.column_by_name("path").unwrap().as_string::<i32>().value(0).to_string();
    let text = format!(
        "[pipeline]\nname = \"demo_ingest\"\n[stages.ingest]\nrecordings = [\"{}\"]\nmapping = \"{}\"\n",
        out.join(&rel).display(),
        crate_path("datasets/mappings/torsional_test_rig.toml")
    );
    let ingested = wd.join("ingested");
    run(&ingested, &text).unwrap_or_else(|e| panic!("{e:#}"));
    let recs = table(&ingested, "recordings");
    assert_eq!(recs.column_by_name("status").unwrap().as_string::<i32>().value(0), "ok");
    let found = recs.column_by_name("channels_found").unwrap().as_list::<i32>().value(0);
    let found: Vec<&str> = (0..found.len()).map(|i| found.as_string::<i32>().value(i)).collect();
    assert_eq!(found, ["rotary_speed", "surface_torque", "bit_speed"]);
    let surface = table(&ingested, "recording_surface");
    let mean = |col: &str| {
        let c = surface.column_by_name(col).unwrap().as_primitive::<Float64Type>();
        assert_eq!(c.null_count(), 0, "{col}");
        c.values().iter().sum::<f64>() / c.len() as f64
    };
    let setpoint = 40.0 * std::f64::consts::TAU / 60.0;
    // On a PI speed loop the upper disc's mean is the setpoint; the lower disc's too (the shaft's
    // twist is bounded), both to the cycle's share of the 30 s (about 1 %).
    for col in ["rotary_speed_rad_s", "bit_speed_rad_s"] {
        let m = mean(col);
        assert!((m / setpoint - 1.0).abs() < 0.02, "{col}: mean {m} rad/s against {setpoint}");
    }
    assert!(surface.column_by_name("hook_load_n").unwrap().null_count() == surface.num_rows(), "not logged");
}
