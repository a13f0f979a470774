//! Classification that transfers: models trained on the twin's lab scenario set classify a twin
//! recording made outside the envelope they were trained on, through the same export → ingest
//! → classify path as a real recording.

use std::collections::BTreeMap;
use std::path::Path;

use arrow_array::{RecordBatch, cast::AsArray};
use drilltwin::dataset::Dataset;
use drilltwin::pipeline::{self, RunOptions, StageRegistry, TomlSource, ValidPipeline};

use crate::util::Workdir;

fn crate_path(p: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p).display().to_string()
}

fn run(out: &Path, name: &str, text: &str) {
    let p = ValidPipeline::from_source(TomlSource { file: name.into(), text: text.into() }, &StageRegistry::builtin())
        .unwrap_or_else(|e| panic!("{e}"));
    pipeline::run(&p, &RunOptions::new(out)).unwrap_or_else(|e| panic!("{e:#}"));
}

fn table(root: &Path, name: &str) -> RecordBatch {
    Dataset::open(&root.join(name)).unwrap().read_table().unwrap()
}

/// The `[[scenario]]` block named `name` of the built-in lab scenario set.
fn lab_scenario(name: &str) -> String {
    let text = std::fs::read_to_string(crate_path("datasets/scenarios/lab_rig.toml")).unwrap();
    let block = text
        .split("[[scenario]]")
        .find(|b| b.contains(&format!("name = \"{name}\"")))
        .unwrap_or_else(|| panic!("no scenario {name}"));
    format!("[[scenario]]{block}")
}

/// Surface sensor noise shared by every pipeline here (the nightly's).
const SIMULATE_NOISE: &str = r#"
[stages.simulate.sensor_noise]
motor_current = { gaussian = { std = 0.20 } }
axial_accel = { gaussian = { std = 0.50 } }
rotary_speed = { gaussian = { std = 0.50 } }
hook_load = { gaussian = { std = 20.0 } }
surface_torque = { gaussian = { std = 0.20 } }
"#;

/// The nightly's features (100 Hz, level-free windows, the three derived channels), then the
/// `[stages.train]` table with `{channel_sets}` to fill and a short EM.
const FEATURES_AND_TRAIN: &str = r#"
[stages.features]
sample_rate_hz = 100.0
derived = [
  { kind = "rotary_speed_derivative" },
  { kind = "axial_accel_rms", window_s = 0.2 },
  { kind = "axial_accel_low_band_rms", window_s = 0.2 },
]
k = 3
allow_sparse_labels = true
noise = [{ kind = "none" }]
[stages.train]
{channel_sets}
[stages.train.model]
covariance_floor = { kind = "relative", factor = 0.1 }
n_states = 4
n_mix = 1
max_iter = 15
n_restarts = 1
"#;

/// Two channel sets: the full surface set, whose full-band axial RMS is computed at the runs' own
/// 1 kHz, and the same without it.
const TWO_SETS: &str = r#"channel_sets = [
  { name = "surface", channels = ["motor_current_a", "axial_accel_m_s2", "rotary_speed_rad_s", "hook_load_n", "surface_torque_nm", "rotary_speed_deriv_rad_s2", "axial_accel_rms_m_s2", "axial_accel_low_band_rms_m_s2"] },
  { name = "surface_low_band", channels = ["motor_current_a", "axial_accel_m_s2", "rotary_speed_rad_s", "hook_load_n", "surface_torque_nm", "rotary_speed_deriv_rad_s2", "axial_accel_low_band_rms_m_s2"] },
]"#;

/// Trains on the built-in lab scenarios of `labels` (a TOML array): 6 runs × 10 s at 1 kHz, then
/// [`FEATURES_AND_TRAIN`] with `channel_sets` (empty: one set of every window channel).
fn train_on_lab(out: &Path, labels: &str, channel_sets: &str) {
    let features = FEATURES_AND_TRAIN.replace("{channel_sets}", channel_sets);
    let text = format!(
        r#"[pipeline]
name = "transfer_train"
seed = 5
[stages.simulate]
string = "{string}"
scenarios = "{scenarios}"
labels = {labels}
runs_per_scenario = 6
warmup_s = 2.0
duration_s = 10.0
sample_rate_hz = 1000.0
{SIMULATE_NOISE}
{features}
"#,
        string = crate_path("datasets/strings/lab_rig.toml"),
        scenarios = crate_path("datasets/scenarios/lab_rig.toml"),
    );
    run(out, "train.toml", &text);
}

/// Twin recordings of `scenarios` (2 runs × 20 s at 1 kHz), exported as MCAP with trip `trip`,
/// ingested with `mapping` and classified with the models in `train`: the path a real recording
/// takes.
fn record_and_classify(out: &Path, trip: &str, scenarios: &Path, mapping: &str, train: &Path) {
    let text = format!(
        r#"[pipeline]
name = "transfer_recordings"
seed = 99
[stages.simulate]
string = "{string}"
scenarios = "{scenarios}"
runs_per_scenario = 2
warmup_s = 2.0
duration_s = 20.0
sample_rate_hz = 1000.0
{SIMULATE_NOISE}
[stages.export_mcap]
trip = "{trip}"
[stages.ingest]
recordings = {{ dataset = "exported_recordings" }}
mapping = "{mapping}"
[stages.classify]
models_from = "{train}"
"#,
        string = crate_path("datasets/strings/lab_rig.toml"),
        scenarios = scenarios.display(),
        train = train.display(),
    );
    run(out, "rec.toml", &text);
}

#[test]
fn stick_slip_high_20_percent_below_the_trained_speeds_is_classified_stick_slip_high() {
    // Train on the lab set's normal and stick-slip scenarios as shipped: stick_slip_high is drawn
    // over 60–120 rpm. Then simulate stick_slip_high at 48 rpm (20 % below the lowest trained
    // speed), export it as MCAP, ingest it and classify it with those models.
    let wd = Workdir::new();
    let train = wd.join("train");
    let labels = r#"["normal", "stick_slip_low", "stick_slip_medium", "stick_slip_high"]"#;
    train_on_lab(&train, labels, "");
    // The trained envelope of stick_slip_high, from the runs themselves.
    let runs = table(&train, "runs");
    let (label, rpm) = (
        runs.column_by_name("label").unwrap().as_string::<i32>(),
        runs.column_by_name("rpm_setpoint").unwrap().as_primitive::<arrow_array::types::Float64Type>(),
    );
    let trained_min = (0..runs.num_rows())
        .filter(|&i| label.value(i) == "stick_slip_high")
        .map(|i| rpm.value(i))
        .fold(f64::INFINITY, f64::min);
    assert!(trained_min >= 60.0, "stick_slip_high trained from {trained_min} rpm");

    let scenario = lab_scenario("lab_stick_slip_high")
        .replace("name = \"lab_stick_slip_high\"", "name = \"lab_stick_slip_high_48rpm\"")
        .replace("rpm = { min = 60.0, max = 120.0 }", "rpm = { min = 48.0, max = 48.0 }");
    assert!(scenario.contains("min = 48.0"), "the shipped box changed: {scenario}");
    wd.write("outside.toml", &scenario);
    let rec = wd.join("rec");
    let mapping = crate_path("datasets/mappings/drilltwin_export.toml");
    record_and_classify(&rec, "OUTSIDE", &wd.join("outside.toml"), &mapping, &train);
    // Precondition: the twin's downhole truth of both runs is stick_slip_high at 48 rpm.
    let runs = table(&rec, "runs");
    let truth = runs.column_by_name("label").unwrap().as_string::<i32>();
    assert!((0..runs.num_rows()).all(|i| truth.value(i) == "stick_slip_high"), "{truth:?}");
    let cls = table(&rec, "recording_classification");
    let dominant = cls.column_by_name("dominant_label").unwrap().as_string::<i32>();
    let status = cls.column_by_name("status").unwrap().as_string::<i32>();
    let w = table(&rec, "recording_windows");
    let predicted = w.column_by_name("predicted_label").unwrap().as_string::<i32>();
    let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
    for i in 0..w.num_rows() {
        *counts.entry(predicted.value(i)).or_default() += 1;
    }
    assert_eq!(cls.num_rows(), 2);
    for i in 0..cls.num_rows() {
        assert_eq!(status.value(i), "ok");
        assert_eq!(dominant.value(i), "stick_slip_high", "window labels {counts:?}");
    }
}

#[test]
fn recordings_aligned_below_the_training_source_rate_transfer_through_the_low_band_set() {
    // Models trained on 1 kHz runs block-averaged to 100 Hz. Twin recordings exported at 1 kHz
    // are ingested onto a 250 Hz grid, as a 250 Hz logger would record them. The anti-aliased
    // grid keeps the noise and band the features saw in training, and the full-band RMS (0–500 Hz
    // in training) cannot be had from 250 Hz, so classify must take the set without it. The
    // issue's goal: normal drilling called normal in at least 95 % of its windows, and likewise
    // each vibration label; here normal and bit bounce. (Point-sampled onto the grid, as before
    // the anti-aliasing, both were called right in 0 of 76 windows.)
    let wd = Workdir::new();
    let train = wd.join("train");
    let labels = r#"["normal", "stick_slip_low", "stick_slip_high", "bit_bounce_medium", "whirl_medium"]"#;
    train_on_lab(&train, labels, TWO_SETS);
    wd.write("recorded.toml", &format!("{}\n{}", lab_scenario("lab_normal"), lab_scenario("lab_bit_bounce_medium")));
    let mapping = std::fs::read_to_string(crate_path("datasets/mappings/drilltwin_export.toml"))
        .unwrap()
        .replace("rate_hz = 1000.0", "rate_hz = 250.0");
    assert!(mapping.contains("rate_hz = 250.0"), "the shipped mapping changed");
    wd.write("map_250.toml", &mapping);
    let rec = wd.join("rec");
    let mapping = wd.join("map_250.toml").display().to_string();
    record_and_classify(&rec, "AT_250_HZ", &wd.join("recorded.toml"), &mapping, &train);
    let runs = table(&rec, "runs");
    let (run_id, truth) = (
        runs.column_by_name("run_id").unwrap().as_string::<i32>(),
        runs.column_by_name("label").unwrap().as_string::<i32>(),
    );
    let truth: BTreeMap<&str, &str> = (0..runs.num_rows()).map(|i| (run_id.value(i), truth.value(i))).collect();
    assert_eq!(truth.values().filter(|l| **l == "normal").count(), 2, "{truth:?}");
    assert_eq!(truth.values().filter(|l| **l == "bit_bounce_medium").count(), 2, "{truth:?}");
    // recording → run through the exported file names (`<run_id>.mcap`).
    let recs = table(&rec, "recordings");
    let (rid, path) = (
        recs.column_by_name("recording_id").unwrap().as_string::<i32>(),
        recs.column_by_name("path").unwrap().as_string::<i32>(),
    );
    let run_of: BTreeMap<&str, &str> = (0..recs.num_rows())
        .map(|i| {
            let file = Path::new(path.value(i)).file_stem().unwrap().to_str().unwrap();
            let run = truth.keys().find(|r| file.contains(*r)).unwrap_or_else(|| panic!("no run for {file}"));
            (rid.value(i), *run)
        })
        .collect();
    let cls = table(&rec, "recording_classification");
    let (set, rate) = (
        cls.column_by_name("channel_set").unwrap().as_string::<i32>(),
        cls.column_by_name("sample_rate_hz").unwrap().as_primitive::<arrow_array::types::Float64Type>(),
    );
    for i in 0..cls.num_rows() {
        assert_eq!(set.value(i), "surface_low_band");
        assert!((rate.value(i) - 100.0).abs() < 1e-9);
    }
    let w = table(&rec, "recording_windows");
    let (wr, predicted) = (
        w.column_by_name("recording_id").unwrap().as_string::<i32>(),
        w.column_by_name("predicted_label").unwrap().as_string::<i32>(),
    );
    let mut right: BTreeMap<&str, (usize, usize)> = BTreeMap::new();
    for i in 0..w.num_rows() {
        let label = truth[run_of[wr.value(i)]];
        let e = right.entry(label).or_default();
        e.0 += usize::from(predicted.value(i) == label);
        e.1 += 1;
    }
    for (label, (ok, n)) in &right {
        assert!(*n >= 30 && *ok as f64 >= 0.95 * *n as f64, "{label}: {ok} of {n} windows right ({right:?})");
    }
}
