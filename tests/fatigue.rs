//! The `fatigue` stage on synthetic loads, and `drilltwin fatigue --input` on user histories.
//!
//! Expected damage comes from the Basquin formula by hand: a constant-amplitude rotating bending
//! history of M periods, sampled so that every extremum is a sample, counts as M cycles of
//! amplitude σ_a and mean σ_m (ASTM: 2M half cycles), so D = M / N(σ_ar) with
//! σ_ar = σ_a / (1 − (σ_m/S_ut)²) (Gerber) and N = (σ_ar/a)^(1/b).

use arrow_array::{Array, Float64Array, Int64Array, RecordBatch, StringArray};
use arrow_schema::{DataType, Schema};
use drilltwin::dataset::units::{plain_field, si_field};
use drilltwin::dataset::{Dataset, DatasetWriter, Manifest, Provenance};
use drilltwin::pipeline::{RunOptions, StageRegistry, StageStatus, TomlSource, ValidPipeline, run};
use std::f64::consts::PI;
use std::path::Path;
use std::sync::Arc;

use crate::util::Workdir;

const OD: f64 = 0.127;
const ID: f64 = 0.108;
const KF_B: f64 = 2.0;
const KF_A: f64 = 1.5;
const S_UT: f64 = 690e6;
const A: f64 = 1.2e9; // Basquin a [Pa]
const B: f64 = -0.09;
const FREQ: f64 = 2.0; // Hz
const SPP: usize = 40; // samples per period (even: extrema fall on samples)
const PERIODS: usize = 30;
const AXIAL_N: f64 = 2.0e5;

fn location_file(extra: &str) -> String {
    format!(
        "[locations.pipe_mid]\n\
         description = \"test pipe\"\n\
         ultimate_strength_pa = {S_UT:e}\n\
         mean_stress = \"gerber\"\n\
         equivalent = \"signed_von_mises\"\n\
         [locations.pipe_mid.nominal]\n\
         outer_diameter_m = {OD}\n\
         inner_diameter_m = {ID}\n\
         kf_bending = {KF_B}\n\
         kf_axial = {KF_A}\n\
         fibre = \"material_point\"\n\
         fibre_angle_rad = {}\n\
         [locations.pipe_mid.sn_curve]\n\
         kind = \"basquin\"\n\
         a = {A:e}\n\
         b = {B}\n\
         measure = \"amplitude\"\n{extra}",
        PI / 2.0
    )
}

/// Nominal stresses of the test section, from the textbook formulas.
fn section() -> (f64, f64) {
    let area = PI / 4.0 * (OD * OD - ID * ID);
    let i = PI / 64.0 * (OD.powi(4) - ID.powi(4));
    (OD / 2.0 / i, 1.0 / area) // (c/I, 1/A)
}

/// Hand-computed damage and duration of one run with bending amplitude `m_amp` [N·m].
fn hand_damage(m_amp: f64) -> (f64, f64) {
    let (c_over_i, inv_a) = section();
    let sa = KF_B * m_amp * c_over_i;
    let sm = KF_A * AXIAL_N * inv_a;
    let sar = sa / (1.0 - (sm / S_UT).powi(2));
    let n = (sar / A).powf(1.0 / B);
    let samples = PERIODS * SPP + 1;
    let dt = 1.0 / (FREQ * SPP as f64);
    (PERIODS as f64 / n, samples as f64 * dt)
}

fn loads_schema() -> Arc<Schema> {
    let mut f = vec![
        plain_field("run_id", DataType::Utf8, "run"),
        si_field("t_s", DataType::Float64, "time"),
        plain_field("location", DataType::Utf8, "location"),
    ];
    for c in ["bending_x_nm", "bending_y_nm", "shear_x_n", "shear_y_n", "axial_n", "torque_nm"] {
        f.push(si_field(c, DataType::Float64, c));
    }
    Arc::new(Schema::new(f))
}

/// One run of rotating bending about x at one location.
fn run_batch(run_id: &str, location: &str, m_amp: f64, nan_at: Option<usize>) -> RecordBatch {
    let n = PERIODS * SPP + 1;
    let dt = 1.0 / (FREQ * SPP as f64);
    let t: Vec<f64> = (0..n).map(|k| 10.0 + k as f64 * dt).collect();
    let mut mx: Vec<f64> = (0..n).map(|k| m_amp * (2.0 * PI * k as f64 / SPP as f64).cos()).collect();
    if let Some(k) = nan_at {
        mx[k] = f64::NAN;
    }
    let z = vec![0.0; n];
    RecordBatch::try_new(
        loads_schema(),
        vec![
            Arc::new(StringArray::from(vec![run_id; n])),
            Arc::new(Float64Array::from(t)),
            Arc::new(StringArray::from(vec![location; n])),
            Arc::new(Float64Array::from(mx)),
            Arc::new(Float64Array::from(z.clone())),
            Arc::new(Float64Array::from(z.clone())),
            Arc::new(Float64Array::from(z.clone())),
            Arc::new(Float64Array::from(vec![AXIAL_N; n])),
            Arc::new(Float64Array::from(z)),
        ],
    )
    .unwrap()
}

/// (run, location, amplitude) rows of one label.
type LabelLoads<'a> = Vec<(&'a str, &'a str, f64)>;

/// Writes a `loads` dataset: label → [(run, location, amplitude)].
fn write_loads(out: &Path, parts: &[(&str, LabelLoads)], nan: Option<usize>) {
    let prov = Provenance::new("simulate", serde_json::json!({"synthetic": true}), vec![]);
    let mut w = DatasetWriter::create(out, "loads", loads_schema(), &["label"], prov).unwrap();
    for (label, runs) in parts {
        for (run_id, loc, amp) in runs {
            w.write(&[label], &run_batch(run_id, loc, *amp, nan)).unwrap();
        }
    }
    w.commit().unwrap();
}

fn pipeline(locations: &Path) -> ValidPipeline {
    let text =
        format!("[pipeline]\nname = \"t\"\n\n[stages.fatigue]\nlocations = {:?}\n", locations.display().to_string());
    ValidPipeline::from_source(TomlSource { file: "p.toml".into(), text }, &StageRegistry::builtin()).unwrap()
}

fn f64s(b: &RecordBatch, name: &str) -> Vec<f64> {
    b.column_by_name(name).unwrap().as_any().downcast_ref::<Float64Array>().unwrap().values().to_vec()
}
fn strs(b: &RecordBatch, name: &str) -> Vec<String> {
    let a = b.column_by_name(name).unwrap().as_any().downcast_ref::<StringArray>().unwrap();
    (0..a.len()).map(|i| a.value(i).to_string()).collect()
}

fn rel(a: f64, b: f64) -> f64 {
    ((a - b) / b).abs()
}

#[test]
fn stage_damage_matches_the_hand_calculation_and_partitions_by_label() {
    let wd = Workdir::new();
    let out = wd.join("out");
    let locs = wd.write("locations.toml", &location_file(""));
    let (m1, m2, m3) = (6.0e3, 8.0e3, 7.0e3);
    write_loads(
        &out,
        &[
            ("normal", vec![("r2", "pipe_mid", m2), ("r1", "pipe_mid", m1), ("r1", "not_configured", m1)]),
            ("whirl_low", vec![("w1", "pipe_mid", m3)]),
        ],
        None,
    );
    let p = pipeline(&locs);
    let summary = run(&p, &RunOptions::new(&out)).unwrap();
    assert_eq!(summary.stages[0].status, StageStatus::Ran);

    // Partition layout: hive by label, no label column in the files.
    for ds in ["stress_history", "cycles", "damage_rates", "run_damage"] {
        let m = Manifest::read(&out.join(ds)).unwrap();
        assert_eq!(m.partition_keys, vec!["label".to_string()], "{ds}");
        let parts: Vec<&str> = m.partitions.iter().map(|p| p.path.as_str()).collect();
        assert_eq!(parts, vec!["label=normal", "label=whirl_low"], "{ds}");
        assert!(out.join(ds).join("label=normal/part-00000.parquet").is_file());
        assert!(m.columns.iter().all(|c| c.name != "label"));
    }

    // Per-run damage: the hand calculation within 1e-9.
    let rd = Dataset::open(&out.join("run_damage")).unwrap().read_table().unwrap();
    let runs = strs(&rd, "run_id");
    let labels = strs(&rd, "label");
    assert_eq!(runs, vec!["r1", "r2", "w1"], "sorted by label, run; unconfigured location skipped");
    assert_eq!(labels, vec!["normal", "normal", "whirl_low"]);
    let damage = f64s(&rd, "damage");
    let dur = f64s(&rd, "duration_s");
    let rate = f64s(&rd, "damage_per_h");
    let life = f64s(&rd, "life_h");
    for (k, m) in [m1, m2, m3].into_iter().enumerate() {
        let (d, t) = hand_damage(m);
        assert!(rel(damage[k], d) < 1e-9, "run {k}: damage {} vs hand {d}", damage[k]);
        assert!(rel(dur[k], t) < 1e-12, "duration {} vs {t}", dur[k]);
        assert!(rel(rate[k], d * 3600.0 / t) < 1e-9);
        assert!(rel(life[k], t / (3600.0 * d)) < 1e-9);
    }
    assert_eq!(f64s(&rd, "cycles"), vec![PERIODS as f64; 3]);

    // Label rate: mean over runs; p10/p90 by linear interpolation between the two runs.
    let dr = Dataset::open(&out.join("damage_rates")).unwrap().read_table().unwrap();
    assert_eq!(strs(&dr, "location"), vec!["pipe_mid", "pipe_mid"]);
    assert_eq!(strs(&dr, "mean_stress_method"), vec!["gerber", "gerber"]);
    assert_eq!(strs(&dr, "equivalent_method"), vec!["signed_von_mises", "signed_von_mises"]);
    let n_runs = dr.column_by_name("runs").unwrap().as_any().downcast_ref::<Int64Array>().unwrap();
    assert_eq!(n_runs.values().to_vec(), vec![2, 1]);
    let (d1, t1) = hand_damage(m1);
    let (d2, t2) = hand_damage(m2);
    let (r1, r2) = (d1 * 3600.0 / t1, d2 * 3600.0 / t2);
    let mean = 0.5 * (r1 + r2);
    assert!(rel(f64s(&dr, "damage_per_h")[0], mean) < 1e-9);
    assert!(rel(f64s(&dr, "life_h")[0], 1.0 / mean) < 1e-9);
    assert!(rel(f64s(&dr, "damage_p10_per_h")[0], r1 + 0.1 * (r2 - r1)) < 1e-9);
    assert!(rel(f64s(&dr, "damage_p90_per_h")[0], r1 + 0.9 * (r2 - r1)) < 1e-9);
    assert!(rel(f64s(&dr, "damage")[0], d1 + d2) < 1e-9);

    // stress_history: σ at the fibre from the textbook formulas; cycles: M cycles of 2σ_a.
    let sh = Dataset::open(&out.join("stress_history")).unwrap().read_table().unwrap();
    assert_eq!(sh.num_rows(), 3 * (PERIODS * SPP + 1));
    let (c_over_i, inv_a) = section();
    let sig = f64s(&sh, "sigma_axial_pa");
    let expect0 = KF_B * m1 * c_over_i + KF_A * AXIAL_N * inv_a;
    assert!(rel(sig[0], expect0) < 1e-12, "{} vs {expect0}", sig[0]);
    assert_eq!(f64s(&sh, "sigma_eq_pa")[0], sig[0]);
    assert!(f64s(&sh, "tau_pa").iter().all(|x| *x == 0.0));
    let cy = Dataset::open(&out.join("cycles")).unwrap().read_table().unwrap();
    let count: f64 =
        f64s(&cy, "count").iter().zip(strs(&cy, "run_id")).filter(|(_, r)| r == "r1").map(|(c, _)| c).sum();
    assert_eq!(count, PERIODS as f64);
    let r0 = f64s(&cy, "range_pa")[0];
    assert!(rel(r0, 2.0 * KF_B * m1 * c_over_i) < 1e-9);

    // Cache: unchanged inputs are cached; a changed location file reruns.
    let again = run(&p, &RunOptions::new(&out)).unwrap();
    assert_eq!(again.stages[0].status, StageStatus::Cached);
    std::fs::write(&locs, location_file("tail = \"cutoff\"\n").replace("equivalent = \"signed_von_mises\"\n", ""))
        .unwrap();
    let p2 = pipeline(&locs);
    assert_eq!(run(&p2, &RunOptions::new(&out)).unwrap().stages[0].status, StageStatus::Ran);
}

#[test]
fn bytes_do_not_depend_on_thread_count() {
    let wd = Workdir::new();
    let locs = wd.write("locations.toml", &location_file(""));
    let mut trees = Vec::new();
    for threads in [1, 2] {
        let out = wd.join(&format!("out{threads}"));
        write_loads(&out, &[("normal", vec![("r1", "pipe_mid", 6e3), ("r2", "pipe_mid", 7e3)])], None);
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| run(&pipeline(&locs), &RunOptions::new(&out)).unwrap());
        let m: Vec<String> = ["stress_history", "cycles", "damage_rates", "run_damage"]
            .iter()
            .map(|d| Manifest::read(&out.join(d)).unwrap().content_hash)
            .collect();
        trees.push(m);
    }
    assert_eq!(trees[0], trees[1]);
}

#[test]
fn no_overlap_and_nan_loads_are_errors_naming_what_is_wrong() {
    let wd = Workdir::new();
    let locs = wd.write("locations.toml", &location_file(""));
    let out = wd.join("out");
    write_loads(&out, &[("normal", vec![("r1", "somewhere_else", 6e3)])], None);
    let e = run(&pipeline(&locs), &RunOptions::new(&out)).unwrap_err().to_string();
    assert!(e.contains("somewhere_else") && e.contains("pipe_mid"), "{e}");

    let out = wd.join("out2");
    write_loads(&out, &[("normal", vec![("r1", "pipe_mid", 6e3)])], Some(17));
    let e = run(&pipeline(&locs), &RunOptions::new(&out)).unwrap_err().to_string();
    assert!(e.contains("r1") && e.contains("bending_x sample 17 is NaN"), "{e}");
}

#[test]
fn location_file_errors_name_the_key() {
    let wd = Workdir::new();
    let check = |text: String, key: &str, what: &str| {
        let p = wd.write("bad.toml", &text);
        let text = format!("[pipeline]\nname = \"t\"\n[stages.fatigue]\nlocations = {:?}\n", p.display().to_string());
        let e = ValidPipeline::from_source(TomlSource { file: "p.toml".into(), text }, &StageRegistry::builtin())
            .err()
            .expect("must fail")
            .to_string();
        assert!(e.contains("bad.toml") && e.contains(key) && e.contains(what), "{e}");
    };
    let good = location_file("");
    check(
        good.replace(&format!("outer_diameter_m = {OD}"), "outer_diameter_m = -0.1"),
        "locations.pipe_mid.nominal.outer_diameter_m",
        "outer diameter",
    );
    check(
        good.replace(&format!("inner_diameter_m = {ID}"), &format!("inner_diameter_m = {OD}")),
        "locations.pipe_mid.nominal.inner_diameter_m",
        "ID < OD",
    );
    check(good.replace("kind = \"basquin\"", "kind = \"wohler_magic\""), "sn_curve", "wohler_magic");
    check(good.replace(&format!("b = {B}"), "b = 0.1"), "locations.pipe_mid.sn_curve", "negative");
    check(
        good.replace("mean_stress = \"gerber\"", "mean_stress = \"soderberg\""),
        "locations.pipe_mid.mean_stress",
        "yield_strength_pa",
    );
    check(good.replace("description", "desc"), "locations.pipe_mid", "desc");
}

#[test]
fn shipped_location_files_are_valid_and_name_the_simulated_locations() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    use drilltwin::stages::fatigue::LocationSet;
    let lab = LocationSet::from_path(&root.join("datasets/locations/lab_rig.toml")).unwrap();
    assert_eq!(lab.locations.keys().cloned().collect::<Vec<_>>(), vec!["bit_sub", "coupling", "pipe_mid"]);
    let field = LocationSet::from_path(&root.join("datasets/locations/field_string.toml")).unwrap();
    let mut expect: Vec<String> = (1..=5).map(|i| format!("collar_connection_{i}")).collect();
    expect.insert(0, "bit_sub".into());
    expect.push("pipe_tool_joint".into());
    assert_eq!(field.locations.keys().cloned().collect::<Vec<_>>(), expect);
}

// ---- the user-history command ----

fn write_csv(wd: &Workdir, name: &str, nan_row: Option<usize>) -> std::path::PathBuf {
    // 100 MPa amplitude cosine on a 20 MPa mean, in MPa, 10 periods, 40 samples per period.
    let mut s = String::from("time_s,stress_mpa,other\n");
    let n = 10 * SPP + 1;
    for k in 0..n {
        let v = 20.0 + 100.0 * (2.0 * PI * k as f64 / SPP as f64).cos();
        let v = if Some(k) == nan_row { "NaN".to_string() } else { format!("{v:.17e}") };
        s.push_str(&format!("{},{v},x\n", k as f64 / 80.0));
    }
    wd.write(name, &s)
}

fn stdout(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}
fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn user_history_csv_prints_and_writes_cycles_and_damage() {
    let wd = Workdir::new();
    wd.write("loc.toml", &location_file(""));
    write_csv(&wd, "h.csv", None);
    let o = wd.drilltwin(&[
        "fatigue",
        "--input",
        "h.csv",
        "--column",
        "stress_mpa",
        "--unit",
        "MPa",
        "--sample-rate-hz",
        "80",
        "--location",
        "loc.toml",
        "--location-name",
        "pipe_mid",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = stdout(&o);
    // Hand: 10 cycles of σ_a = 100 MPa, σ_m = 20 MPa, Gerber, Basquin; 401 samples at 80 Hz.
    let sar = 100e6 / (1.0 - (20e6 / S_UT).powi(2));
    let d = 10.0 / (sar / A).powf(1.0 / B);
    let life_h = (401.0 / 80.0) / 3600.0 / d;
    assert!(s.contains("10 counted"), "{s}");
    assert!(s.contains(&format!("{d:.6e}")), "expected damage {d:.6e} in\n{s}");
    assert!(
        s.contains(&format!("{life_h:.6} h")) || s.contains(&format!("{:.5}", life_h)),
        "expected life {life_h} h in\n{s}"
    );
    let dmg = Dataset::open(&wd.join("out/user_damage")).unwrap().read_table().unwrap();
    assert!(rel(f64s(&dmg, "damage")[0], d) < 1e-9);
    assert!(rel(f64s(&dmg, "life_h")[0], life_h) < 1e-9);
    let cy = Dataset::open(&wd.join("out/user_cycles")).unwrap().read_table().unwrap();
    assert_eq!(f64s(&cy, "count").iter().sum::<f64>(), 10.0);
    // The stress-history database is not touched.
    assert!(!wd.join("out/cycles").exists() && !wd.join("out/damage_rates").exists());

    // Same with the time column instead of a sample rate.
    let o = wd.drilltwin(&[
        "fatigue",
        "--input",
        "h.csv",
        "--column",
        "stress_mpa",
        "--unit",
        "MPa",
        "--time-column",
        "time_s",
        "--location",
        "loc.toml",
        "--location-name",
        "pipe_mid",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains(&format!("{d:.6e}")), "{}", stdout(&o));
}

#[test]
fn user_history_nan_row_and_missing_column_exit_2() {
    let wd = Workdir::new();
    wd.write("loc.toml", &location_file(""));
    write_csv(&wd, "bad.csv", Some(7));
    let base = [
        "fatigue",
        "--input",
        "bad.csv",
        "--sample-rate-hz",
        "80",
        "--location",
        "loc.toml",
        "--location-name",
        "pipe_mid",
    ];
    let mut a = base.to_vec();
    a.extend(["--column", "stress_mpa"]);
    let o = wd.drilltwin(&a);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("row 7") && stderr(&o).contains("NaN"), "{}", stderr(&o));
    let mut a = base.to_vec();
    a.extend(["--column", "strain"]);
    let o = wd.drilltwin(&a);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("strain") && e.contains("available columns") && e.contains("stress_mpa"), "{e}");
}

#[test]
fn user_history_parquet_with_six_loads() {
    let wd = Workdir::new();
    wd.write("loc.toml", &location_file(""));
    let m = 6.5e3;
    let b = run_batch("x", "pipe_mid", m, None);
    let f = std::fs::File::create(wd.join("loads.parquet")).unwrap();
    let mut w = parquet::arrow::ArrowWriter::try_new(f, b.schema(), None).unwrap();
    w.write(&b).unwrap();
    w.close().unwrap();
    let o = wd.drilltwin(&[
        "fatigue",
        "--input",
        "loads.parquet",
        "--time-column",
        "t_s",
        "--location",
        "loc.toml",
        "--location-name",
        "pipe_mid",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (d, t) = hand_damage(m);
    let dmg = Dataset::open(&wd.join("out/user_damage")).unwrap().read_table().unwrap();
    assert!(rel(f64s(&dmg, "damage")[0], d) < 1e-9, "{} vs {d}", f64s(&dmg, "damage")[0]);
    assert!(rel(f64s(&dmg, "duration_s")[0], t) < 1e-12);
    assert_eq!(strs(&dmg, "location"), vec!["pipe_mid"]);
}

#[test]
fn thesis_appendix_a_as_written_and_corrected() {
    use drilltwin::fatigue::TailRule;
    use drilltwin::fatigue::thesis_appendix_a::{as_written, corrected, corrected_with_tail};
    let w = as_written();
    let c = corrected();
    // Independent hand numbers (REFERENCE.md §2): k_a with S_ut in Pa vs MPa.
    assert!((w.k_a - 1.58 * 460e6f64.powf(-0.085)).abs() < 1e-12);
    assert!((c.k_a - 1.58 * 460f64.powf(-0.085)).abs() < 1e-12);
    assert!((c.endurance_limit / 1e6 - 188.3).abs() < 0.05);
    // Corrected: the ≈100 MPa amplitude is below S_e, so the life is infinite.
    assert_eq!(c.damage, 0.0);
    assert_eq!(c.summary.life_hours, f64::INFINITY);
    // As written the life is finite: the unit bug puts S_e at 58 MPa, below the amplitude.
    assert!(w.summary.life_hours.is_finite() && w.summary.life_hours > 0.0);
    let e = corrected_with_tail(TailRule::Extrapolate);
    assert!(e.summary.life_hours > w.summary.life_hours);
    // The script as written, re-implemented here independently of the library (its own turning
    // points, its own ASTM E1049 §5.4.4 stack count, the script's formulas with the Marin
    // constants 1.58, −0.085 typed in): the library must give the same life to rounding.
    let indep = appendix_a_as_written_independent();
    assert!(rel(w.summary.life_hours, indep.life_hours) < 1e-9, "{} vs {:?}", w.summary.life_hours, indep);
    assert!(rel(w.cycles, indep.cycles) < 1e-12 && indep.cycles == 81.5, "{indep:?}");
    // Closed form: the sine has zero mean, so each full cycle's mean is ±rounding and the
    // script's `if mean > 0` branch is a coin toss of the sampling (36.5 of 81.5 counts here). A
    // cycle with mean ≤ 0 is given amplitude S_e, so N = N(S_e) = 1e6 by construction of a, b; one
    // with mean > 0 keeps its own ≈ 100.4 MPa (Gerber factor 1 + 1e-30). The two extremes, every
    // count at σ_a or every count at S_e, give 10 s·N/(81.5·3600 s/h) = 5.00 h and 34.08 h; the
    // script's life lies between them.
    let n_of = |s: f64| (s / w.a).powf(1.0 / w.b);
    let life_h = |d: f64| 10.0 / d / 3600.0;
    assert!(rel(n_of(w.endurance_limit), 1e6) < 1e-9);
    let all_amp = life_h(81.5 / n_of(indep.max_amplitude));
    let all_se = life_h(81.5 / n_of(w.endurance_limit));
    assert!(rel(all_amp, 5.001) < 1e-3 && rel(all_se, 34.08) < 1e-3, "{all_amp} {all_se}");
    assert!(all_amp < w.summary.life_hours && w.summary.life_hours < all_se);
    assert_eq!(indep.positive_cycles, 36.5);
    // The same steps in Python (double precision, 2026-12-20) gave 9.561397 h.
    assert!(rel(w.summary.life_hours, 9.561397) < 1e-6, "as-written life {} h", w.summary.life_hours);
    // Chapter 4: the thesis's Appendix A code gave 21.6 h (Ansys 26.3 h) for its own bending
    // history (Fig. 4.11, not tabulated). That is inside the as-written script's band for a
    // ≈100 MPa zero-mean bending sine, [5.0, 34.1] h, which is all that can be compared.
    assert!(all_amp < 21.6 && 21.6 < all_se);
}

/// The thesis's Appendix A script as written, computed without the library.
#[derive(Debug)]
struct AppendixAIndependent {
    /// Σ rainflow counts (half cycles count 0.5).
    cycles: f64,
    /// Σ counts of cycles whose (twice-halved) mean is > 0.
    positive_cycles: f64,
    /// Largest counted amplitude \[Pa\].
    max_amplitude: f64,
    /// Life \[h\] over the script's 10 s.
    life_hours: f64,
}

fn appendix_a_as_written_independent() -> AppendixAIndependent {
    let sut: f64 = 460e6;
    let h: Vec<f64> =
        (0..9000).map(|k| 5.7353e5 * 175.0 * (2.0 * std::f64::consts::PI * 9.0 * k as f64 / 1000.0).sin()).collect();
    // Turning points, end points kept.
    let mut tp = vec![h[0]];
    tp.extend(h.windows(3).filter(|w| (w[1] - w[0]) * (w[2] - w[1]) < 0.0).map(|w| w[1]));
    tp.push(h[h.len() - 1]);
    // ASTM E1049-85 §5.4.4: (count, range, mean).
    let mut st: Vec<f64> = Vec::new();
    let mut cyc: Vec<(f64, f64, f64)> = Vec::new();
    for x in tp {
        st.push(x);
        while st.len() >= 3 {
            let n = st.len();
            let (xr, yr) = ((st[n - 1] - st[n - 2]).abs(), (st[n - 2] - st[n - 3]).abs());
            if xr < yr {
                break;
            }
            let mean = 0.5 * (st[n - 2] + st[n - 3]);
            if n == 3 {
                cyc.push((0.5, yr, mean));
                st.remove(0);
            } else {
                cyc.push((1.0, yr, mean));
                let last = st[n - 1];
                st.truncate(n - 3);
                st.push(last);
            }
        }
    }
    cyc.extend(st.windows(2).map(|p| (0.5, (p[1] - p[0]).abs(), 0.5 * (p[0] + p[1]))));
    // The script: k_a with S_ut in Pa, k_b = 1.51 (0.37 d)^−0.157, S_e = k_a k_b S_ut / 2,
    // a = (f S_ut)² / S_e, b = −log10(f S_ut / S_e) / 3, mean halved again, Gerber on mean > 0,
    // S_e for the others, Basquin with no cut-off, damage over 10 s.
    let ka = 1.58 * sut.powf(-0.085);
    let se = ka * 1.51 * (0.37 * 88.9f64).powf(-0.157) * sut / 2.0;
    let fs = 0.9 * sut;
    let (a, b) = (fs * fs / se, -(fs / se).log10() / 3.0);
    let (mut d, mut tot, mut pos, mut amax) = (0.0, 0.0, 0.0, 0.0f64);
    for (c, r, m) in cyc {
        let (sa, sm) = (0.5 * r, 0.5 * m);
        let sf = if sm > 0.0 { sa / (1.0 - (sm / sut).powi(2)) } else { se };
        if sm > 0.0 {
            pos += c;
        }
        d += c / (sf / a).powf(1.0 / b);
        tot += c;
        amax = amax.max(sa);
    }
    AppendixAIndependent { cycles: tot, positive_cycles: pos, max_amplitude: amax, life_hours: 10.0 / d / 3600.0 }
}

#[test]
fn stage_takes_residue_classes_and_duration_from_the_location_file_and_keeps_empty_schemas() {
    // Hand: the fibre stress is σ_m ± σ_a with every extremum on a sample. Classes of width σ_a
    // from σ_m − 1.5·σ_a put σ_min and σ_max on the midpoints of classes 0 and 2, so the binned
    // cycles are the exact ones. With residue = "repeat" the M periods give M full cycles
    // 0 → 2 (the pass closes M − 1 loops, the doubled residue max, min, max one more), so the
    // damage is the hand M/N(σ_ar) and the matrix has one cell (0, 2) holding M. Duration "span"
    // is (samples − 1)·dt.
    let (c_over_i, inv_a) = section();
    let m1 = 6.0e3;
    let sa = KF_B * m1 * c_over_i;
    let sm = KF_A * AXIAL_N * inv_a;
    let extra =
        format!("[locations.pipe_mid.classes]\ncount = 3\nwidth_pa = {sa:.17e}\nlower_pa = {:.17e}\n", sm - 1.5 * sa);
    let text = location_file(&extra)
        .replace("mean_stress = \"gerber\"\n", "mean_stress = \"gerber\"\nresidue = \"repeat\"\nduration = \"span\"\n");
    let wd = Workdir::new();
    let locs = wd.write("locations.toml", &text);
    let out = wd.join("out");
    write_loads(&out, &[("normal", vec![("r1", "pipe_mid", m1)]), ("idle", vec![("i1", "pipe_mid", 0.0)])], None);
    run(&pipeline(&locs), &RunOptions::new(&out)).unwrap();

    let rd = Dataset::open(&out.join("run_damage")).unwrap().read_table().unwrap();
    assert_eq!(strs(&rd, "run_id"), vec!["i1", "r1"]);
    let (d, t_samples) = hand_damage(m1);
    let dt = 1.0 / (FREQ * SPP as f64);
    let span = t_samples - dt;
    assert_eq!(f64s(&rd, "damage")[0], 0.0, "constant loads do no damage");
    assert!(rel(f64s(&rd, "damage")[1], d) < 1e-9, "{} vs {d}", f64s(&rd, "damage")[1]);
    assert!(rel(f64s(&rd, "duration_s")[1], span) < 1e-12);
    assert_eq!(f64s(&rd, "cycles"), vec![0.0, PERIODS as f64]);
    assert_eq!(f64s(&rd, "cycles")[0].to_bits(), 0f64.to_bits(), "no negative zero");

    let cy = Dataset::open(&out.join("cycles")).unwrap().read_table().unwrap();
    assert!(f64s(&cy, "count").iter().all(|c| *c == 1.0), "repeat: full cycles only");
    // The idle label has no cycle: its partition still has a zero-row file with the schema.
    let m = Manifest::read(&out.join("cycles")).unwrap();
    let parts: Vec<(&str, u64)> = m.partitions.iter().map(|p| (p.path.as_str(), p.rows)).collect();
    assert_eq!(parts, vec![("label=idle", 0), ("label=normal", PERIODS as u64)]);
    assert!(out.join("cycles/label=idle/part-00000.parquet").is_file());

    let mx = Dataset::open(&out.join("rainflow_matrix")).unwrap().read_table().unwrap();
    assert_eq!(strs(&mx, "label"), vec!["normal"]);
    let ints = |n: &str| mx.column_by_name(n).unwrap().as_any().downcast_ref::<Int64Array>().unwrap().values().to_vec();
    assert_eq!((ints("from_class"), ints("to_class")), (vec![0], vec![2]));
    assert_eq!(f64s(&mx, "count"), vec![PERIODS as f64]);
    assert!(rel(f64s(&mx, "range_pa")[0], 2.0 * sa) < 1e-12);
    assert!(rel(f64s(&mx, "mean_pa")[0], sm) < 1e-9);
    assert!(rel(f64s(&mx, "damage")[0], d) < 1e-9);

    let st = Dataset::open(&out.join("fatigue_settings")).unwrap().read_table().unwrap();
    assert_eq!(strs(&st, "location"), vec!["pipe_mid"]);
    assert_eq!(strs(&st, "residue"), vec!["repeat"]);
    assert_eq!(strs(&st, "duration_convention"), vec!["span"]);
    assert_eq!(strs(&st, "history_unit"), vec!["Pa"]);
    let cc = st.column_by_name("class_count").unwrap().as_any().downcast_ref::<Int64Array>().unwrap();
    assert_eq!(cc.value(0), 3);
}

#[test]
fn stage_defaults_record_their_settings_and_an_empty_matrix() {
    let wd = Workdir::new();
    let locs = wd.write("locations.toml", &location_file(""));
    let out = wd.join("out");
    write_loads(&out, &[("normal", vec![("r1", "pipe_mid", 6e3)])], None);
    run(&pipeline(&locs), &RunOptions::new(&out)).unwrap();
    let st = Dataset::open(&out.join("fatigue_settings")).unwrap().read_table().unwrap();
    assert_eq!(strs(&st, "residue"), vec!["half"]);
    assert_eq!(strs(&st, "counting"), vec!["astm"]);
    assert_eq!(strs(&st, "duration_convention"), vec!["samples"]);
    assert_eq!(strs(&st, "equivalent_method"), vec!["signed_von_mises"]);
    assert!(st.column_by_name("class_count").unwrap().is_null(0));
    let mx = Dataset::open(&out.join("rainflow_matrix")).unwrap().read_table().unwrap();
    assert_eq!(mx.num_rows(), 0);
    assert!(mx.schema().field_with_name("from_class").is_ok(), "zero rows, schema kept");
}

#[test]
fn location_file_rejects_settings_that_do_not_combine() {
    let wd = Workdir::new();
    let check = |text: String, key: &str, what: &str| {
        let p = wd.write("bad.toml", &text);
        let text = format!("[pipeline]\nname = \"t\"\n[stages.fatigue]\nlocations = {:?}\n", p.display().to_string());
        let e = ValidPipeline::from_source(TomlSource { file: "p.toml".into(), text }, &StageRegistry::builtin())
            .err()
            .expect("must fail")
            .to_string();
        assert!(e.contains("bad.toml") && e.contains(key) && e.contains(what), "{e}");
    };
    let with = |keys: &str| {
        location_file("").replace("mean_stress = \"gerber\"\n", &format!("mean_stress = \"gerber\"\n{keys}"))
    };
    check(with("counting = \"closed\"\nresidue = \"half\"\n"), "locations.pipe_mid.residue", "always repeats");
    check(with("residue = \"sometimes\"\n"), "residue", "sometimes");
    check(
        with("equivalent = \"findley\"\nresidue = \"ignore\"\n").replace("equivalent = \"signed_von_mises\"\n", ""),
        "locations.pipe_mid.equivalent",
        "findley",
    );
    check(
        location_file("[locations.pipe_mid.classes]\ncount = 0\nwidth_pa = 1e6\nlower_pa = 0.0\n"),
        "locations.pipe_mid.classes.count",
        "number of classes",
    );
    check(
        location_file("[locations.pipe_mid.classes]\ncount = 8\nwidth_pa = -1.0\nlower_pa = 0.0\n"),
        "locations.pipe_mid.classes.width_pa",
        "class width",
    );
    check(
        location_file("").replace(&format!("ultimate_strength_pa = {S_UT:e}\n"), ""),
        "locations.pipe_mid.ultimate_strength_pa",
        "gerber",
    );
    check(
        location_file("")
            .replace("kind = \"basquin\"\n", "kind = \"nsmk\"\n")
            .replace(&format!("a = {A:e}\nb = {B}\n"), "m = 3.0\nk = 1e12\n"),
        "sn_curve",
        "unit",
    );
}
