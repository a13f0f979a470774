//! Design studies (issue #9): the shipped study pipelines load and validate, and reduced versions run
//! end to end (the full pipelines take minutes and are not run here).

use arrow_array::{Array, Float64Array, StringArray};
use drilltwin::dataset::{Dataset, Manifest};
use drilltwin::pipeline::{RunOptions, StageRegistry, TomlSource, ValidPipeline, run};
use std::path::Path;

use crate::util::Workdir;

fn repo(p: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p).display().to_string()
}

/// The shipped pipeline text with its `datasets/` paths made absolute and `edits` applied.
fn pipeline_text(name: &str, edits: &[(&str, &str)]) -> String {
    let mut text = std::fs::read_to_string(repo(&format!("pipelines/{name}.toml"))).unwrap();
    text = text.replace("\"datasets/", &format!("\"{}/", repo("datasets")));
    for (a, b) in edits {
        assert!(text.contains(a), "pipeline {name} has no `{a}`");
        text = text.replace(a, b);
    }
    text
}

fn load(text: &str) -> ValidPipeline {
    ValidPipeline::from_source(TomlSource { file: "p.toml".into(), text: text.into() }, &StageRegistry::builtin())
        .unwrap_or_else(|e| panic!("{e}"))
}

fn column_f64(ds: &Dataset, name: &str) -> Vec<f64> {
    ds.read_files(|_| true)
        .unwrap()
        .iter()
        .flat_map(|b| {
            let a = b.column_by_name(name).unwrap().as_any().downcast_ref::<Float64Array>().unwrap().clone();
            (0..a.len()).map(move |i| a.value(i)).collect::<Vec<_>>()
        })
        .collect()
}

fn column_str(ds: &Dataset, name: &str) -> Vec<String> {
    ds.read_files(|_| true)
        .unwrap()
        .iter()
        .flat_map(|b| {
            let a = b.column_by_name(name).unwrap().as_any().downcast_ref::<StringArray>().unwrap().clone();
            (0..a.len()).map(move |i| a.value(i).to_string()).collect::<Vec<_>>()
        })
        .collect()
}

#[test]
fn shipped_study_pipelines_load() {
    let p = load(&pipeline_text("stabilizer_study", &[]));
    assert_eq!(p.stage_names(), vec!["study"]);
    let p = load(&pipeline_text("fluid_study", &[]));
    assert_eq!(p.stage_names(), vec!["fluid_study"]);
}

#[test]
fn study_config_errors_name_the_key() {
    let bad = pipeline_text(
        "stabilizer_study",
        &[("name = \"stabilizers.1.distance_from_bit\"", "name = \"stabilizers.7.distance_from_bit\"")],
    );
    let e = ValidPipeline::from_source(TomlSource { file: "p.toml".into(), text: bad }, &StageRegistry::builtin())
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("stages.study.factors") && e.contains("index 7 out of range"), "{e}");
    let bad = pipeline_text("stabilizer_study", &[("locations = \"collar_connection*\"", "locations = \"nowhere*\"")]);
    let e = ValidPipeline::from_source(TomlSource { file: "p.toml".into(), text: bad }, &StageRegistry::builtin())
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("nowhere*") && e.contains("matches no location"), "{e}");
    let bad = pipeline_text("stabilizer_study", &[("low = 42.76", "low = 70.0")]);
    assert!(
        ValidPipeline::from_source(TomlSource { file: "p.toml".into(), text: bad }, &StageRegistry::builtin()).is_err()
    );
}

/// The chapter 5 study at a few seconds per point: 13 CCD runs, every dataset written, the optimum
/// inside the box, the figures present, and the bytes independent of the thread count.
#[test]
fn reduced_stabilizer_study_runs_and_is_deterministic() {
    let wd = Workdir::new();
    let text = pipeline_text(
        "stabilizer_study",
        &[("warmup_s = 10.0", "warmup_s = 1.0"), ("duration_s = 30.0", "duration_s = 2.0")],
    );
    let mut hashes = Vec::new();
    for threads in [1, 2] {
        let out = wd.join(&format!("out{threads}"));
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| run(&load(&text), &RunOptions::new(&out)).unwrap());
        let h: Vec<String> = ["doe_points", "doe_responses", "doe_model"]
            .iter()
            .map(|d| Manifest::read(&out.join(d)).unwrap().content_hash)
            .collect();
        hashes.push(h);
        for f in ["study_max_collar_damage.png", "study_max_collar_damage.svg", "study_max_collar_rms_bending.svg"] {
            assert!(out.join("figures").join(f).is_file(), "missing figure {f}");
        }
    }
    assert_eq!(hashes[0], hashes[1], "study bytes depend on the thread count");
    let out = wd.join("out1");
    let points = Dataset::open(&out.join("doe_points")).unwrap();
    assert_eq!(column_f64(&points, "coded").len(), 26); // 13 runs × 2 factors
    let responses = Dataset::open(&out.join("doe_responses")).unwrap();
    let v = column_f64(&responses, "value");
    assert_eq!(v.len(), 26);
    assert!(v.iter().all(|x| x.is_finite() && *x > 0.0), "{v:?}");
    // deterministic twin: the five centre replicates agree exactly
    let names = column_str(&responses, "response");
    let damage: Vec<f64> = v.iter().zip(&names).filter(|(_, n)| *n == "max_collar_damage").map(|(x, _)| *x).collect();
    assert!(damage[8..].iter().all(|d| *d == damage[8]));
    let model = Dataset::open(&out.join("doe_model")).unwrap();
    let section = column_str(&model, "section");
    let name = column_str(&model, "name");
    let value = column_f64(&model, "value");
    let get = |sec: &str, n: &str| {
        section.iter().zip(&name).zip(&value).find(|((s, m), _)| *s == sec && *m == n).map(|(_, v)| *v).unwrap()
    };
    let d1 = get("optimum", "stabilizers.0.distance_from_bit");
    let d2 = get("optimum", "stabilizers.1.distance_from_bit");
    let inside = |v: f64, lo: f64, hi: f64| v >= lo - 1e-9 && v <= hi + 1e-9;
    assert!(inside(d1, 42.76, 61.40) && inside(d2, 13.80, 32.44), "optimum ({d1}, {d2})");
    assert!(get("statistic", "r2") <= 1.0 && get("statistic", "predicted_max_min_ratio") >= 1.0);
}

/// Issue #4/#9 verification, reduced: at low rotary speed the variable fluid model (eq. 3.6 damping
/// from the instantaneous wall distance, eq. 3.7 drag) gives a larger bending-moment fluctuation than
/// constant damping (thesis §3.3, Fig. 3.19), and its drag makes the apparent weight fluctuate more
/// (Fig. 3.20).
#[test]
fn variable_fluid_model_gives_larger_low_speed_bending_fluctuation() {
    let wd = Workdir::new();
    let text = pipeline_text(
        "fluid_study",
        &[("rpm = [30.0, 50.0, 70.0, 90.0, 110.0]", "rpm = [30.0]"), ("duration_s = 30.0", "duration_s = 10.0")],
    );
    let out = wd.join("out");
    run(&load(&text), &RunOptions::new(&out)).unwrap();
    let ds = Dataset::open(&out.join("fluid_study")).unwrap();
    let variant = column_str(&ds, "variant");
    let bending = column_f64(&ds, "bending_fluctuation_nm");
    let wob_std = column_f64(&ds, "wob_std_n");
    assert_eq!(variant, vec!["variable", "constant"]);
    assert!(bending[0] > bending[1], "bending fluctuation variable {} vs constant {}", bending[0], bending[1]);
    assert!(wob_std[0] > wob_std[1], "WOB fluctuation variable {} vs constant {}", wob_std[0], wob_std[1]);
    for f in ["fluid_bending_fluctuation.png", "fluid_wob_fluctuation.svg", "fluid_contact_fraction.svg"] {
        assert!(out.join("figures").join(f).is_file(), "missing figure {f}");
    }
}

fn column_bool(ds: &Dataset, name: &str) -> Vec<bool> {
    ds.read_files(|_| true)
        .unwrap()
        .iter()
        .flat_map(|b| {
            let a =
                b.column_by_name(name).unwrap().as_any().downcast_ref::<arrow_array::BooleanArray>().unwrap().clone();
            (0..a.len()).map(move |i| a.value(i)).collect::<Vec<_>>()
        })
        .collect()
}

#[test]
fn shipped_rate_database_pipelines_load() {
    for name in ["lab_rate_database", "field_rate_database", "field_label_map"] {
        assert_eq!(load(&pipeline_text(name, &[])).stage_names(), vec!["rate_database"], "{name}");
    }
}

/// The rate database on a reduced field grid: rows per (scenario, node, run, location), depths
/// from the drill-pipe count (1555.4 m as defined: 150 × 9.94 m of pipe over 64.4 m of BHA;
/// 1000 m asks for round(935.6 / 9.94) = 94 elements, 998.76 m), the buoyed weight growing with
/// the pipe, and held-out points on a node reproducing the grid exactly (the same seeded runs:
/// ratio 1), all independent of the thread count.
#[test]
fn rate_database_runs_the_grid_and_checks_itself_at_held_out_points() {
    let wd = Workdir::new();
    let text = pipeline_text(
        "field_rate_database",
        &[
            (
                "only = [\"field_normal\", \"field_bit_bounce_high\", \"field_whirl_high\"]",
                "only = [\"field_whirl_high\"]",
            ),
            ("rpm = [110.0, 125.0, 140.0]", "rpm = [125.0, 140.0]"),
            ("wob_n = [60000.0, 75000.0, 90000.0]", "wob_n = [75000.0]"),
            ("runs_per_node = 2", "runs_per_node = 1"),
            ("warmup_s = 5.0", "warmup_s = 1.0"),
            ("duration_s = 10.0", "duration_s = 2.0"),
            (
                "{ rpm = 118.0, wob_n = 68000.0, string_length_m = 1300.0 },",
                "{ rpm = 140.0, wob_n = 75000.0, string_length_m = 1000.0 },",
            ),
            ("{ rpm = 132.0, wob_n = 82000.0, string_length_m = 1555.0 },", ""),
            ("holdout = [", "tail = \"haibach\"\nholdout = ["),
        ],
    );
    let mut hashes = Vec::new();
    for threads in [1, 2] {
        let out = wd.join(&format!("out{threads}"));
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| run(&load(&text), &RunOptions::new(&out)).unwrap());
        hashes.push(
            ["operating_point_rates", "operating_point_validation"]
                .map(|d| Manifest::read(&out.join(d)).unwrap().content_hash),
        );
    }
    assert_eq!(hashes[0], hashes[1], "rate database bytes depend on the thread count");
    let out = wd.join("out1");
    let rates = Dataset::open(&out.join("operating_point_rates")).unwrap();
    let depth = column_f64(&rates, "depth_m");
    // 1 scenario × 2 rpm × 1 WOB × 2 lengths × 1 run × 7 locations.
    assert_eq!(depth.len(), 28);
    let mut depths: Vec<f64> = depth.clone();
    depths.sort_by(f64::total_cmp);
    depths.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    assert_eq!(depths.len(), 2);
    assert!((depths[0] - 998.76).abs() < 1e-6 && (depths[1] - 1555.4).abs() < 1e-6, "{depths:?}");
    let weight = column_f64(&rates, "buoyed_weight_n");
    let at = |long: bool| weight[depth.iter().position(|d| (*d > 1200.0) == long).unwrap()];
    let (w_short, w_long) = (at(false), at(true));
    // The 56 pipe elements dropped weigh 556.64 m × (π/4)(0.0889² − 0.0702²) m² × 7850 kg/m³ ×
    // 9.81 m/s², less buoyancy (1 − 1200/7850): 84.85 kN.
    let pipe_area = std::f64::consts::FRAC_PI_4 * (0.0889f64.powi(2) - 0.0702f64.powi(2));
    let expected = 556.64 * pipe_area * 7850.0 * 9.81 * (1.0 - 1200.0 / 7850.0);
    assert!(((w_long - w_short) / expected - 1.0).abs() < 0.01, "{w_long} - {w_short} vs {expected}");
    assert!(column_bool(&rates, "label_agrees").len() == 28);
    // The Haibach tail leaves no cycle without damage (with the location file's cut-off the
    // pipe tool joint's rates are 0): the override reached every location.
    let rate = column_f64(&rates, "damage_per_h");
    assert!(rate.iter().all(|r| *r > 0.0), "{rate:?}");
    let v = Dataset::open(&out.join("operating_point_validation")).unwrap();
    let ratio = column_f64(&v, "ratio");
    let status = column_str(&v, "status");
    assert_eq!(ratio.len(), 7);
    for (r, s) in ratio.iter().zip(&status) {
        if s == "ok" {
            assert_eq!(*r, 1.0, "a node held out is the grid's own run");
        }
    }
}

/// Per-scenario ranges: each label's grid spans its own scenario's rpm and WOB ranges
/// (datasets/scenarios/field_string.toml: stick-slip high 22-25 rpm at 85-100 kN, whirl high
/// 128-140 rpm at 60-90 kN), one WOB node is the range's geometric centre, and the held-out
/// centre is simulated per label.
#[test]
fn rate_database_nodes_can_span_each_scenarios_own_ranges() {
    let wd = Workdir::new();
    let text = pipeline_text(
        "field_rate_database",
        &[
            (
                "only = [\"field_normal\", \"field_bit_bounce_high\", \"field_whirl_high\"]",
                "only = [\"field_stick_slip_high\", \"field_whirl_high\"]",
            ),
            ("rpm = [110.0, 125.0, 140.0]", "rpm_nodes = 2"),
            ("wob_n = [60000.0, 75000.0, 90000.0]", "wob_nodes = 1\nholdout_centre = true"),
            ("string_length_m = [1000.0, 1555.0]", ""),
            ("runs_per_node = 2", "runs_per_node = 1"),
            ("warmup_s = 5.0", "warmup_s = 1.0"),
            ("duration_s = 10.0", "duration_s = 2.0"),
            ("{ rpm = 118.0, wob_n = 68000.0, string_length_m = 1300.0 },", ""),
            ("{ rpm = 132.0, wob_n = 82000.0, string_length_m = 1555.0 },", ""),
        ],
    );
    let out = wd.join("out");
    run(&load(&text), &RunOptions::new(&out)).unwrap();
    let rates = Dataset::open(&out.join("operating_point_rates")).unwrap();
    let (label, rpm, wob) = (column_str(&rates, "label"), column_f64(&rates, "rpm"), column_f64(&rates, "wob_n"));
    let nodes = |l: &str, col: &[f64]| {
        let mut v: Vec<f64> = label.iter().zip(col).filter(|(x, _)| *x == l).map(|(_, r)| *r).collect();
        v.sort_by(f64::total_cmp);
        v.dedup();
        v
    };
    assert_eq!(nodes("stick_slip_high", &rpm), [22.0, 25.0]);
    assert_eq!(nodes("whirl_high", &rpm), [128.0, 140.0]);
    assert_eq!(nodes("stick_slip_high", &wob), [(85e3f64 * 100e3).sqrt()]);
    assert_eq!(nodes("whirl_high", &wob), [(60e3f64 * 90e3).sqrt()]);
    let v = Dataset::open(&out.join("operating_point_validation")).unwrap();
    let (vl, vr) = (column_str(&v, "label"), column_f64(&v, "rpm"));
    let centre = |l: &str| vl.iter().zip(&vr).filter(|(x, _)| *x == l).map(|(_, r)| *r).collect::<Vec<_>>();
    // One held-out centre per label, at every location on the string (7).
    assert_eq!(centre("stick_slip_high"), vec![(22f64 * 25.0).sqrt(); 7]);
    assert_eq!(centre("whirl_high"), vec![(128f64 * 140.0).sqrt(); 7]);
}

#[test]
fn rate_database_config_errors_name_the_key() {
    let bad = |from: &str, to: &str, key: &str| {
        let text = pipeline_text("field_rate_database", &[(from, to)]);
        let e = ValidPipeline::from_source(TomlSource { file: "p.toml".into(), text }, &StageRegistry::builtin())
            .err()
            .unwrap_or_else(|| panic!("{from} -> {to} accepted"))
            .to_string();
        assert!(e.contains(key), "{e}");
    };
    bad("rpm = [110.0, 125.0, 140.0]", "rpm = [110.0, 100.0]", "rpm");
    bad("wob_n = [60000.0, 75000.0, 90000.0]", "wob_n = [0.0, 75000.0]", "wob_n");
    bad("string_length_m = [1000.0, 1555.0]", "string_length_m = [10.0]", "string_length_m");
    bad("runs_per_node = 2", "runs_per_node = 0", "runs_per_node");
    bad("rpm = [110.0, 125.0, 140.0]", "rpm = [110.0]\nrpm_nodes = 2", "not both");
    bad("wob_n = [60000.0, 75000.0, 90000.0]", "wob_nodes = 0", "wob_nodes");
    bad("rpm = [110.0, 125.0, 140.0]", "", "rpm");
    bad("{ rpm = 118.0, wob_n = 68000.0, string_length_m = 1300.0 }", "{ rpm = 118.0, wob_n = 68000.0 }", "holdout");
}
