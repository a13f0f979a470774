//! The `simulate` stage: determinism, failed runs, configuration errors, scenario signatures and
//! surface-channel separability on the lab rig.

use std::collections::BTreeMap;
use std::path::Path;

use arrow_array::RecordBatch;
use arrow_array::{Array, BooleanArray, Float64Array, StringArray};
use drilltwin::dataset::Dataset;
use drilltwin::pipeline::{RunOptions, StageRegistry, TomlSource, ValidPipeline, run};

use crate::util::{Workdir, tree_bytes};

fn crate_path(p: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p).display().to_string()
}

fn pipeline_text(extra: &str) -> String {
    format!(
        r#"[pipeline]
name = "t"
seed = 7
[stages.simulate]
string = "{}"
scenarios = "{}"
warmup_s = 1.0
sample_rate_hz = 500.0
locations = ["bit_sub", "coupling", "pipe_mid"]
{extra}
"#,
        crate_path("datasets/strings/lab_rig.toml"),
        crate_path("datasets/scenarios/lab_rig.toml")
    )
}

fn pipeline(text: &str) -> Result<ValidPipeline, drilltwin::pipeline::PipelineError> {
    ValidPipeline::from_source(TomlSource { file: "p.toml".into(), text: text.into() }, &StageRegistry::builtin())
}

fn simulate_into(text: &str, out: &Path, threads: usize) {
    let p = pipeline(text).expect("valid pipeline");
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| run(&p, &RunOptions::new(out))).expect("simulate runs");
}

fn table(out: &Path, name: &str) -> RecordBatch {
    Dataset::open(&out.join(name)).unwrap().read_table().unwrap()
}

fn strings(b: &RecordBatch, c: &str) -> Vec<Option<String>> {
    let a = b.column_by_name(c).unwrap().as_any().downcast_ref::<StringArray>().unwrap();
    (0..a.len()).map(|i| a.is_valid(i).then(|| a.value(i).to_string())).collect()
}

fn floats(b: &RecordBatch, c: &str) -> Vec<f64> {
    let a = b.column_by_name(c).unwrap().as_any().downcast_ref::<Float64Array>().unwrap();
    (0..a.len()).map(|i| if a.is_valid(i) { a.value(i) } else { f64::NAN }).collect()
}

#[test]
fn same_seed_same_bytes_with_one_and_two_threads() {
    let text = pipeline_text(
        "runs_per_scenario = 2\nduration_s = 1.0\nlabels = [\"normal\", \"stick_slip_high\", \"whirl_medium\"]",
    );
    let w = Workdir::new();
    let (a, b) = (w.join("a"), w.join("b"));
    simulate_into(&text, &a, 1);
    simulate_into(&text, &b, 2);
    let (ta, tb) = (tree_bytes(&a), tree_bytes(&b));
    assert!(
        ta.iter().any(|(p, _)| p.starts_with("surface/label=")),
        "{:?}",
        ta.iter().map(|x| &x.0).collect::<Vec<_>>()
    );
    assert_eq!(ta, tb);
    let runs = table(&a, "runs");
    assert_eq!(runs.num_rows(), 6);
    let ids = strings(&runs, "run_id");
    let mut sorted = ids.clone();
    sorted.sort();
    sorted.dedup();
    assert_eq!(sorted, ids, "run ids unique and sorted");
}

#[test]
fn diverged_runs_are_failed_and_write_no_samples() {
    // A 1 µJ energy ceiling: any spinning string exceeds it at the first sample.
    let text = pipeline_text(
        "runs_per_scenario = 1\nduration_s = 0.5\nmax_energy_j = 1e-6\nlabels = [\"normal\", \"whirl_low\"]",
    );
    let w = Workdir::new();
    let out = w.join("o");
    simulate_into(&text, &out, 2);
    let runs = table(&out, "runs");
    assert_eq!(runs.num_rows(), 2);
    assert!(strings(&runs, "status").iter().all(|s| s.as_deref() == Some("failed")));
    for r in strings(&runs, "failure_reason") {
        let r = r.expect("a reason");
        assert!(r.contains("energy"), "{r}");
    }
    assert!(strings(&runs, "label").iter().all(|l| l.is_none()), "failed runs carry no measured label");
    let agrees = runs.column_by_name("label_agrees").unwrap().as_any().downcast_ref::<BooleanArray>().unwrap();
    assert!((0..agrees.len()).all(|i| !agrees.value(i)));
    for name in ["surface", "loads", "downhole"] {
        assert_eq!(table(&out, name).num_rows(), 0, "{name}");
    }
}

#[test]
fn bad_configuration_names_the_key() {
    let e = pipeline(&pipeline_text("runs_per_scenario = 0\nduration_s = 1.0")).err().unwrap().to_string();
    assert!(e.contains("runs_per_scenario"), "{e}");
    let e = pipeline(&pipeline_text("runs_per_scenario = 1\nduration_s = -1.0")).err().unwrap().to_string();
    assert!(e.contains("duration_s"), "{e}");
    let e = pipeline(&pipeline_text("runs_per_scenario = 1\nduration_s = 1.0\nrpms = 3")).err().unwrap().to_string();
    assert!(e.contains("rpms"), "{e}");
    let e = pipeline(&pipeline_text("runs_per_scenario = 1\nduration_s = 1.0\nlabels = [\"wobble\"]"))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("labels") && e.contains("wobble"), "{e}");
    let text = pipeline_text("runs_per_scenario = 1\nduration_s = 1.0").replace("\"coupling\"", "\"nowhere\"");
    let e = pipeline(&text).err().unwrap().to_string();
    assert!(e.contains("locations") && e.contains("nowhere"), "{e}");
    // An out-of-range scenario parameter: the error names the scenario file key and the parameter.
    // The first `rpm` line of the file is lab_normal's (its box starts at the gear motor's 60 rpm).
    let w = Workdir::new();
    let bad = std::fs::read_to_string(crate_path("datasets/scenarios/lab_rig.toml")).unwrap().replacen(
        "rpm = { min = 60.0",
        "rpm = { min = -60.0",
        1,
    );
    let path = w.write("bad.toml", &bad);
    let text = pipeline_text("runs_per_scenario = 1\nduration_s = 1.0")
        .replace(&crate_path("datasets/scenarios/lab_rig.toml"), &path.display().to_string());
    let e = pipeline(&text).err().unwrap().to_string();
    assert!(e.contains("scenarios") && e.contains("rpm.min") && e.contains("lab_normal"), "{e}");
}

/// Per-scenario downhole metrics and surface statistics of a 3-runs-per-label sweep.
struct Sweep {
    runs: RecordBatch,
    surface: RecordBatch,
}

fn sweep() -> Sweep {
    let w = Workdir::new();
    let out = w.join("o");
    simulate_into(&pipeline_text("runs_per_scenario = 3\nduration_s = 3.0"), &out, 2);
    Sweep { runs: table(&out, "runs"), surface: table(&out, "surface") }
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

fn by_scenario(s: &Sweep, metric: &str) -> BTreeMap<String, f64> {
    let names = strings(&s.runs, "intended_label");
    let vals = floats(&s.runs, metric);
    let mut m: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for (n, v) in names.into_iter().zip(vals) {
        m.entry(n.unwrap()).or_default().push(v);
    }
    m.into_iter().map(|(k, v)| (k, mean(&v))).collect()
}

#[test]
fn scenario_signatures_and_surface_separability() {
    let s = sweep();
    let labels = strings(&s.runs, "label");
    let intended = strings(&s.runs, "intended_label");
    let mut table: BTreeMap<String, (usize, usize)> = BTreeMap::new();
    for (l, i) in labels.iter().zip(&intended) {
        let e = table.entry(i.clone().unwrap()).or_default();
        e.1 += 1;
        if l == i {
            e.0 += 1;
        }
    }
    eprintln!("agreement (intended: agree/total): {table:?}");
    let agree: usize = table.values().map(|v| v.0).sum();
    assert!(agree * 10 >= 9 * labels.len(), "only {agree}/{} runs measure their intended label", labels.len());
    for (label, (a, n)) in &table {
        assert!(2 * a > *n, "{label}: only {a}/{n} runs measure it");
    }
    let ssi = by_scenario(&s, "ssi");
    let wf = by_scenario(&s, "wob_fluctuation");
    let cr = by_scenario(&s, "contact_rate");
    let wi = by_scenario(&s, "whirl_index");
    let stick = by_scenario(&s, "sticking_fraction");
    eprintln!("ssi {ssi:?}\nwob_fluctuation {wf:?}\ncontact_rate {cr:?}\nwhirl_index {wi:?}\nsticking {stick:?}");
    // Stick-slip: the bit stops periodically at high severity, and more than in any other scenario;
    // SSI rises low → high (REFERENCE P9). How long it stays stuck is no threshold here: the stick
    // phase shortens as the speed rises, and stick_slip_high is drawn over the whole 60-120 rpm
    // envelope (docs/stages/simulate.md, "Operating envelope per label").
    assert!(ssi["stick_slip_low"] < ssi["stick_slip_medium"] && ssi["stick_slip_medium"] < ssi["stick_slip_high"]);
    assert!(ssi["stick_slip_high"] >= 1.0 && stick["stick_slip_high"] > 0.0, "{ssi:?} {stick:?}");
    for (label, s) in &stick {
        assert!(label == "stick_slip_high" || *s < stick["stick_slip_high"], "{label} sticks more: {stick:?}");
    }
    assert!(ssi["normal"] < 0.3);
    // Bit bounce: WOB fluctuation rises with the cam lift.
    assert!(wf["bit_bounce_low"] < wf["bit_bounce_medium"] && wf["bit_bounce_medium"] < wf["bit_bounce_high"]);
    assert!(wf["bit_bounce_low"] > wf["normal"]);
    // Whirl is graded by wall interaction: the holder bounces off the wall lightly (low), hard
    // (medium), then rolls backwards on it (high); no other scenario touches the wall.
    assert!(wi["whirl_low"] < wi["whirl_medium"] && wi["whirl_medium"] < wi["whirl_high"], "{wi:?}");
    assert!(wi["whirl_low"] >= 2.0 && wi["whirl_high"] >= 12.0, "{wi:?}");
    assert!(cr["whirl_low"] > 0.0 && cr["whirl_medium"] > 0.0 && cr["whirl_high"] > 0.2, "{cr:?}");
    for (label, c) in &cr {
        if !label.starts_with("whirl") {
            assert!(*c == 0.0 && wi[label] == 0.0, "{label} touches the wall: contact {c}, whirl index {}", wi[label]);
        }
    }
    // The lateral shock (RMS lateral acceleration of the whirl segment) rises normal → low → high too.
    let shock = by_scenario(&s, "lateral_shock_rms_m_s2");
    assert!(shock["normal"] < shock["whirl_low"] && shock["whirl_low"] < shock["whirl_medium"], "{shock:?}");
    assert!(shock["whirl_medium"] < shock["whirl_high"], "{shock:?}");
    // Surface separability: per-label (measured) mean/std of motor current or axial acceleration differ
    // from normal by more than the spread between normal runs.
    let sl = strings(&s.surface, "label");
    let cur = floats(&s.surface, "motor_current_a");
    let acc = floats(&s.surface, "axial_accel_m_s2");
    let mut stats: BTreeMap<String, [Vec<f64>; 2]> = BTreeMap::new();
    for ((l, c), a) in sl.iter().zip(&cur).zip(&acc) {
        let e = stats.entry(l.clone().unwrap()).or_default();
        e[0].push(*c);
        e[1].push(*a);
    }
    let sd = |x: &[f64]| {
        let m = mean(x);
        (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / x.len() as f64).sqrt()
    };
    let normal = stats.get("normal").expect("some runs measured normal");
    let (n_cur_sd, n_acc_sd) = (sd(&normal[0]), sd(&normal[1]));
    for (label, v) in &stats {
        if label == "normal" {
            continue;
        }
        let (c_sd, a_sd) = (sd(&v[0]), sd(&v[1]));
        let dm = (mean(&v[0]) - mean(&normal[0])).abs();
        eprintln!(
            "{label}: current mean diff {dm:.3} sd {c_sd:.3} (normal {n_cur_sd:.3}); accel sd {a_sd:.3} (normal {n_acc_sd:.3})"
        );
        let separable = c_sd > 1.5 * n_cur_sd || a_sd > 1.5 * n_acc_sd || dm > 3.0 * n_cur_sd;
        assert!(separable, "{label} not separable from normal on the surface channels");
    }
    // The wall impacts reach the rig floor: the surface axial acceleration grows with the whirl level.
    let acc_sd = |l: &str| sd(&stats[l][1]);
    assert!(
        n_acc_sd < acc_sd("whirl_low") && acc_sd("whirl_low") < acc_sd("whirl_medium"),
        "axial accel sd: normal {n_acc_sd}, whirl_low {}, whirl_medium {}",
        acc_sd("whirl_low"),
        acc_sd("whirl_medium")
    );
}

/// The field calibration's simulate settings (pipelines/field_calibration.toml) at 2 runs per scenario,
/// on `string`, with `extra` lines in `[stages.simulate]`.
fn field_pipeline(string: &str, extra: &str) -> String {
    format!(
        r#"[pipeline]
name = "field"
seed = 42
[stages.simulate]
string = "{string}"
scenarios = "{}"
runs_per_scenario = 2
warmup_s = 5.0
duration_s = 10.0
sample_rate_hz = 200.0
locations = ["bit_sub"]
{extra}
"#,
        crate_path("datasets/scenarios/field_string.toml")
    )
}

/// Issue #4, field string: the calibrated field scenarios show their signatures in downhole truth
/// (docs/stages/simulate.md, "Label agreement on the field string"), the auto-driller sets the
/// mean WOB to the setpoint, and every run measures its intended label, the three whirl levels as
/// forward whirl bouncing off the 1e8 N/m wall (issue #19 item 1: with the lab-scale 1e6 N/m wall
/// no forward orbit bounced without stalling the bit, docs/stages/simulate.md).
#[test]
fn field_scenarios_show_their_signatures() {
    let w = Workdir::new();
    let out = w.join("o");
    let text = field_pipeline(&crate_path("datasets/strings/ch5_field_string.toml"), "");
    simulate_into(&text, &out, 2);
    let runs = table(&out, "runs");
    let s = Sweep { runs: runs.clone(), surface: table(&out, "surface") };
    let labels = strings(&runs, "label");
    let intended = strings(&runs, "intended_label");
    let agrees = runs.column_by_name("label_agrees").unwrap().as_any().downcast_ref::<BooleanArray>().unwrap();
    for i in 0..runs.num_rows() {
        assert_eq!(agrees.value(i), labels[i] == intended[i], "label_agrees is the comparison");
        let int = intended[i].as_deref().unwrap();
        assert_eq!(labels[i].as_deref(), Some(int), "run {i}: field scenario {int} measured {:?}", labels[i]);
    }
    // Whirl driven by a collar imbalance is forward and synchronous: the imbalance force turns with
    // the collar, so the orbit precesses forward at most at the spin rate (the bit's mean speed, the
    // stiff BHA twisting little; 2 % for the estimate), slipping behind it at the impacts.
    let precession = floats(&runs, "precession_rate_rad_s");
    let spin = floats(&runs, "bit_speed_mean_rad_s");
    for ((int, p), w) in intended.iter().zip(&precession).zip(&spin) {
        if int.as_deref().is_some_and(|l| l.starts_with("whirl")) {
            assert!(*p > 0.0 && *p <= 1.02 * w, "{int:?} precession {p} rad/s at spin {w} rad/s");
        }
    }
    // The auto-driller holds the hook load: mean WOB within 2 % of the setpoint (REFERENCE: the
    // hook load sets the WOB); before it, every field run settled near 98 kN whatever the setpoint.
    let set = floats(&runs, "wob_n");
    let mean_wob = floats(&runs, "wob_mean_n");
    for (s, m) in set.iter().zip(&mean_wob) {
        assert!((m / s - 1.0).abs() < 0.02, "mean WOB {m} N for setpoint {s} N");
    }
    let ssi = by_scenario(&s, "ssi");
    let wf = by_scenario(&s, "wob_fluctuation");
    let wi = by_scenario(&s, "whirl_index");
    assert!(ssi["normal"] < 0.1 && ssi["stick_slip_medium"] > 0.6 && ssi["stick_slip_high"] >= 1.0, "{ssi:?}");
    assert!(ssi["stick_slip_low"] < ssi["stick_slip_medium"] && ssi["stick_slip_medium"] < ssi["stick_slip_high"]);
    assert!(wf["normal"] < 0.2 && wf["bit_bounce_low"] < wf["bit_bounce_medium"], "{wf:?}");
    assert!(wf["bit_bounce_medium"] < wf["bit_bounce_high"] && wf["bit_bounce_high"] >= 1.0, "{wf:?}");
    // Normal drilling stays clear of the wall (index 0); the whirl levels bounce ever harder.
    assert!(wi["normal"] == 0.0 && wi["whirl_low"] < wi["whirl_medium"], "{wi:?}");
    assert!(wi["whirl_medium"] < wi["whirl_high"] && wi["whirl_high"] >= 12.0, "{wi:?}");
    let shock = by_scenario(&s, "lateral_shock_rms_m_s2");
    assert!(shock["normal"] < shock["whirl_low"] && shock["whirl_low"] < shock["whirl_medium"], "{shock:?}");
    assert!(shock["whirl_medium"] < shock["whirl_high"], "{shock:?}");
}

/// The top drive's output inertia (2900 kg·m² on the field string) belongs to the top segment
/// alone. It used to be set on the whole first element line of the string file, i.e. on all 150
/// drill-pipe elements of the field string: torsional waves then crawled up the pipe at ≈ 60 m/s,
/// the surface torque stayed at zero for the first 26 s of every field run and the bit's
/// stick-slip was an 8 Hz rattle of the BHA against a pipe that behaved as a flywheel.
///
/// Oracles: the inertias of the plain string (the element's 0.5·m·(r_o² + r_i²)) plus the drive's
/// `output_inertia` on segment 0 only; and torque balance. In steady rotation the string's angular
/// momentum is constant on average, so the top supplies the bit torque (no wall contact in normal
/// drilling, and the mud model has no torsional drag): the mean surface torque over the record
/// equals the mean bit torque up to what a residual torsional oscillation leaves in a 10 s mean
/// (normal drilling, SSI ≤ 0.06: a few per cent of the torque over five 0.5 Hz periods, averaging
/// to well under 1 %) — asserted within 2 %. With the inertia on every pipe element the surface
/// torque over this record was 0 ± sensor noise.
#[test]
fn field_drive_inertia_is_on_the_top_segment_and_the_surface_carries_the_bit_torque() {
    use drilltwin::physics::{IntegrationParams, StringSpec};
    use drilltwin::scenario::{ScenarioSet, TopDriveParams, Twin, TwinSettings};
    let spec: StringSpec =
        toml::from_str(&std::fs::read_to_string(crate_path("datasets/strings/ch5_field_string.toml")).unwrap())
            .unwrap();
    let set: ScenarioSet =
        toml::from_str(&std::fs::read_to_string(crate_path("datasets/scenarios/field_string.toml")).unwrap()).unwrap();
    let sample = set.scenarios.iter().find(|s| s.name == "field_normal").unwrap().sample(42, 0).unwrap();
    let twin = Twin::build(&spec, &sample, &TwinSettings::default(), IntegrationParams::default()).unwrap();
    let plain = spec.build().unwrap();
    let (built, bare) = (twin.sim.string().segments(), plain.segments());
    assert_eq!(built.len(), bare.len());
    let drive = TopDriveParams::field().output_inertia();
    assert!((built[0].polar_inertia - bare[0].polar_inertia - drive).abs() < 1e-9);
    for (i, (a, b)) in built.iter().zip(bare).enumerate().skip(1) {
        assert_eq!(a.polar_inertia, b.polar_inertia, "segment {i}");
    }

    let w = Workdir::new();
    let out = w.join("o");
    let text = field_pipeline(&crate_path("datasets/strings/ch5_field_string.toml"), r#"labels = ["normal"]"#)
        .replace("runs_per_scenario = 2", "runs_per_scenario = 1");
    simulate_into(&text, &out, 1);
    let surface = floats(&table(&out, "surface"), "surface_torque_nm");
    let bit = floats(&table(&out, "downhole"), "bit_torque_nm");
    let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len() as f64;
    let (top, bottom) = (mean(&surface).abs(), mean(&bit).abs());
    assert!(bottom > 1000.0, "bit torque {bottom} N·m");
    assert!((top / bottom - 1.0).abs() < 0.02, "surface {top} N·m vs bit {bottom} N·m");
}

/// A trip whose depth grows (`[stages.simulate.depth]`): run k, counted round-robin over the
/// scenarios, is drilled on the field string with pipe added above the same BHA. Expected lengths
/// by hand from the string file: the BHA (20 collars × 2.35 m + 4 × 3.6 m + 2 stabilizers ×
/// 1.5 m = 64.4 m) plus round((depth − 64.4) / 9.94) pipe elements of 9.94 m. The locations are
/// looked up on each run's own string, so every run has its bit-sub loads, and the exported
/// recordings carry the depth.
#[test]
fn a_trip_deepens_run_by_run_with_pipe_added_above_the_bha() {
    let w = Workdir::new();
    let out = w.join("o");
    let text = field_pipeline(
        &crate_path("datasets/strings/ch5_field_string.toml"),
        "labels = [\"normal\", \"bit_bounce_high\"]\n[stages.simulate.depth]\nstart_m = 1000.0\nstep_m = 28.5",
    )
    .replace("warmup_s = 5.0", "warmup_s = 1.0")
    .replace("duration_s = 10.0", "duration_s = 1.0");
    simulate_into(&text, &out, 2);
    let runs = table(&out, "runs");
    let (scenario, index) = (strings(&runs, "scenario"), runs.column_by_name("run_index").unwrap());
    let index = index.as_any().downcast_ref::<arrow_array::UInt64Array>().unwrap();
    let length = floats(&runs, "string_length_m");
    assert_eq!(runs.num_rows(), 4);
    for i in 0..4 {
        let pos = match scenario[i].as_deref() {
            Some("field_normal") => 0,
            Some("field_bit_bounce_high") => 1,
            other => panic!("{other:?}"),
        };
        let k = index.value(i) * 2 + pos;
        let depth = 1000.0 + k as f64 * 28.5;
        let expected = 64.4 + ((depth - 64.4) / 9.94).round() * 9.94;
        assert!((length[i] - expected).abs() < 1e-6, "run {k}: {} m, expected {expected} m", length[i]);
    }
    let loads = table(&out, "loads");
    let ids = strings(&loads, "run_id");
    for id in strings(&runs, "run_id") {
        assert!(ids.contains(&id), "no loads for run {id:?}");
    }
    // A depth whose string would be shorter than the BHA is refused, naming the key.
    let bad = text.replace("start_m = 1000.0", "start_m = 10.0");
    let e = pipeline(&bad).err().expect("refused").to_string();
    assert!(e.contains("depth"), "{e}");
    // A trip that would shorten the string, and a rig file (whose string is not lengthened).
    let e = pipeline(&text.replace("step_m = 28.5", "step_m = -1.0")).err().expect("refused").to_string();
    assert!(e.contains("depth") && e.contains("non-negative"), "{e}");
    let rig = text.replace(
        &format!("string = \"{}\"", crate_path("datasets/strings/ch5_field_string.toml")),
        &format!("rig = \"{}\"", crate_path("datasets/rigs/field_string.toml")),
    );
    assert!(rig.contains("rig = "), "the replacement reached the string key");
    let e = pipeline(&rig).err().expect("refused").to_string();
    assert!(e.contains("depth") && e.contains("needs `string`"), "{e}");
}

/// The contact mechanics of backward whirl on the field BHA (docs/stages/simulate.md): with the
/// string's eq. 3.6 mud damping replaced by none and the soft lab-scale wall (1e6 N/m, Table 4.1)
/// in place of the string's 1e8 N/m, whirl_high runs roll backwards on the wall. (On the stiff
/// wall the same scenario bounces forward, the calibrated whirl_high; the rolling bound below is
/// a property of the wall-friction law whatever the stiffness, and this is where it is exercised.)
///
/// Oracle: rolling without slip at the contact point. The whirl segment (lowest 6.5-in collar,
/// contact radius R_c = 82.55 mm, radial clearance c = 25.4 mm in the 8.5-in hole) at orbit radius
/// r turning at Ω, spinning at ω, has tangential contact slip Ω·r + ω·R_c, so pure rolling is
/// Ω = −ω·R_c/r. It is evaluated from the `downhole` table sample by sample over the intervals in
/// which the collar is in its own wall contact (r > c at both ends): Ω from the wrapped phase
/// increment of (x, y) over the 5 ms interval (exact for any |Ω| < π/5 ms), r and ω (the bit speed:
/// the stiff BHA between the collar and the bit twists little) at the interval's midpoint. The
/// measured r is 1.1–3.4 c (the 1e6 N/m wall spring gives way under the ≈ 40 kN imbalance force), so
/// the −Ω_spin·R_c/c of the old check (setpoint speed, r = c) was not the rolling rate of these runs.
///
/// Tolerance. Backward whirl is driven by the wall friction, which opposes the slip: it can drag the
/// orbit up to the rolling rate but not past it, so the mean precession over the contact intervals
/// cannot exceed the rolling rate except by the slip of the regularised law while rolling (a few
/// v_Coul = v_brk/10 = 2 mm/s against ω·R_c ≈ 1.1 m/s: 0.5 %) and the bit-for-collar spin: upper
/// bound 1.01 × rolling. Below it, the contact slips after each impact (slip up to 1 m/s measured)
/// and the model has no closed form for how long: the lower bound 0.5 is a judgement (the contact
/// rolls more than it slides on average), not a model tolerance. Measured 0.81 and 0.91.
#[test]
fn field_backward_whirl_without_mud_rolls_at_most_at_the_pure_rolling_rate() {
    let w = Workdir::new();
    let string = std::fs::read_to_string(crate_path("datasets/strings/ch5_field_string.toml")).unwrap();
    let undamped = string
        .replace(r#"lateral_damping = "eq36""#, r#"lateral_damping = "none""#)
        .replace("contact_stiffness = 1.0e8", "contact_stiffness = 1.0e6");
    for key in [r#"lateral_damping = "eq36""#, "contact_stiffness = 1.0e8"] {
        assert!(string.contains(key), "the field string names `{key}`");
    }
    let string_path = w.write("undamped.toml", &undamped);
    let out = w.join("o");
    let text = field_pipeline(&string_path.display().to_string(), r#"labels = ["whirl_high"]"#);
    simulate_into(&text, &out, 2);
    let runs = table(&out, "runs");
    assert_eq!(runs.num_rows(), 2);
    let labels = strings(&runs, "label");
    let precession = floats(&runs, "precession_rate_rad_s");
    let contact = floats(&runs, "contact_rate");
    let run_ids = strings(&runs, "run_id");
    let downhole = table(&out, "downhole");
    let (ids, t) = (strings(&downhole, "run_id"), floats(&downhole, "t_s"));
    let (x, y, w) =
        (floats(&downhole, "lateral_x_m"), floats(&downhole, "lateral_y_m"), floats(&downhole, "bit_speed_rad_s"));
    let (r_c, c) = (0.08255, 0.0254);
    for i in 0..runs.num_rows() {
        assert_eq!(labels[i].as_deref(), Some("whirl_high"), "run {i}");
        assert!(precession[i] < 0.0, "run {i}: precession {} rad/s", precession[i]);
        assert!(contact[i] > 0.5, "run {i}: contact rate {}", contact[i]);
        let k: Vec<usize> = (0..ids.len()).filter(|&j| ids[j] == run_ids[i]).collect();
        let (mut whirl, mut rolling, mut n_contact) = (0.0, 0.0, 0usize);
        for p in k.windows(2) {
            let (a, b) = (p[0], p[1]);
            let (ra, rb) = (x[a].hypot(y[a]), x[b].hypot(y[b]));
            if ra <= c || rb <= c {
                continue;
            }
            let dt = t[b] - t[a];
            assert!((dt - 0.005).abs() < 1e-9, "run {i}: samples {a}, {b} not consecutive");
            let mut dphi = y[b].atan2(x[b]) - y[a].atan2(x[a]);
            dphi -= std::f64::consts::TAU * (dphi / std::f64::consts::TAU).round();
            whirl += dphi / dt;
            rolling += -0.5 * (w[a] + w[b]) * r_c / (0.5 * (ra + rb));
            n_contact += 1;
        }
        let own_contact = n_contact as f64 / (k.len() - 1) as f64;
        assert!(own_contact > 0.5, "run {i}: whirl segment in wall contact {own_contact} of the time");
        let ratio = whirl / rolling;
        eprintln!("run {i}: whirl / rolling over the contact intervals {ratio:.4}, own contact {own_contact:.3}");
        assert!(ratio > 0.5 && ratio <= 1.01, "run {i}: precession {ratio} × the rolling rate −ω·R_c/r");
    }
}

/// `label_thresholds` in the pipeline file: the defaults written out explicitly change nothing
/// (not even the run ids, which hash the configuration), and bands raised above the runs'
/// stick-slip index relabel stick-slip runs. Expected values come from the thresholds' definition
/// (scenario::LabelThresholds: an index below `low` is no stick-slip), not from a previous run.
/// 3 s recorded: over the 60-120 rpm envelope the velocity-weakening instability takes seconds to
/// grow from the settled rotation (docs/stages/simulate.md: after a 1 s warm-up, 39 of 96 runs had
/// locked into stick-slip within 1 s, 87 of 96 within 3 s).
#[test]
fn label_thresholds_are_configurable_and_defaults_keep_run_ids() {
    let base = "runs_per_scenario = 1\nduration_s = 3.0\nlabels = [\"stick_slip_high\"]";
    let run_into = |extra: &str| {
        let w = Workdir::new();
        let out = w.path().join("out");
        simulate_into(&pipeline_text(&format!("{base}\n{extra}")), &out, 1);
        (w, out)
    };
    let (_w0, plain) = run_into("");
    let (_w1, explicit) =
        run_into("[stages.simulate.label_thresholds]\nstick_slip = { low = 0.3, medium = 0.6, high = 1.0 }");
    let (_w2, raised) =
        run_into("[stages.simulate.label_thresholds]\nstick_slip = { low = 1000.0, medium = 2000.0, high = 3000.0 }");
    assert_eq!(tree_bytes(&plain.join("runs")), tree_bytes(&explicit.join("runs")));
    let (a, c) = (table(&plain, "runs"), table(&raised, "runs"));
    assert_eq!(strings(&a, "label"), vec![Some("stick_slip_high".to_string())]);
    let ssi = floats(&c, "ssi")[0];
    assert!(ssi > 1.0 && ssi < 1000.0, "ssi {ssi}");
    let relabelled = strings(&c, "label")[0].clone().unwrap();
    assert!(!relabelled.starts_with("stick_slip"), "{relabelled}");
    assert_ne!(strings(&a, "run_id"), strings(&c, "run_id"), "a changed threshold is part of the run's identity");
    let e = pipeline(&pipeline_text(&format!(
        "{base}\n[stages.simulate.label_thresholds]\nstick_slip = {{ low = 0.9, medium = 0.6, high = 1.0 }}"
    )))
    .err()
    .unwrap()
    .to_string();
    assert!(e.contains("label_thresholds"), "{e}");
}
