//! features → train → evaluate on a synthetic `surface` dataset (the simulate stage is not
//! needed): ten labels, each a distinct signal family (label-specific offsets, sine frequency
//! and amplitude, plus seeded noise), several runs per label.

use arrow_array::types::Float64Type;
use arrow_array::{Array, RecordBatch, cast::AsArray};
use arrow_schema::{DataType, Schema};
use drilltwin::dataset::units::{plain_field, si_field};
use drilltwin::dataset::{Dataset, DatasetWriter, Provenance};
use drilltwin::evaluate::{MetricsSummary, VIBRATION_LABELS};
use drilltwin::features::STANDARD_CHANNELS;
use drilltwin::pipeline::{self, RunOptions, StageRegistry, TomlSource, ValidPipeline};
use rand::{RngExt, SeedableRng};
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::sync::Arc;

use crate::util::{Workdir, tree_bytes};

const FS_HZ: f64 = 20.0;
const RUN_S: f64 = 12.0;

/// Writes `<out>/surface` with `runs` runs per label.
fn write_surface(out: &Path, runs: usize) {
    let mut fields = vec![plain_field("run_id", DataType::Utf8, "run"), si_field("t_s", DataType::Float64, "time")];
    for c in STANDARD_CHANNELS {
        fields.push(si_field(c, DataType::Float64, "channel"));
    }
    let schema = Arc::new(Schema::new(fields));
    let mut w = DatasetWriter::create(
        out,
        "surface",
        schema.clone(),
        &["label"],
        Provenance::new("simulate", serde_json::json!({}), vec![]),
    )
    .unwrap();
    let n = (RUN_S * FS_HZ) as usize;
    for (l, label) in VIBRATION_LABELS.iter().enumerate() {
        for r in 0..runs {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64((l * 100 + r) as u64);
            let lf = l as f64;
            let freq = 0.5 + 0.35 * lf;
            let phase: f64 = rng.random::<f64>() * std::f64::consts::TAU;
            let t: Vec<f64> = (0..n).map(|i| i as f64 / FS_HZ).collect();
            let mut cols: Vec<Vec<f64>> = Vec::new();
            for c in 0..5 {
                let cf = c as f64;
                // Offsets step by 3 per label on each channel (in different directions), noise 0.2.
                let offset = 100.0 * (cf + 1.0)
                    + 3.0 * lf * if c % 2 == 0 { 1.0 } else { -1.0 }
                    + 1.5 * ((lf * (cf + 2.0)) % 3.0);
                let amp = 0.5 + 0.15 * ((lf + cf) % 4.0);
                cols.push(
                    t.iter()
                        .map(|&x| {
                            offset
                                + amp * (std::f64::consts::TAU * freq * x + phase + cf).sin()
                                + 0.2 * (rng.random::<f64>() - 0.5)
                        })
                        .collect(),
                );
            }
            let id = format!("{label}-{r:02}");
            let mut arrays: Vec<arrow_array::ArrayRef> = vec![
                Arc::new(arrow_array::StringArray::from(vec![id.as_str(); n])),
                Arc::new(arrow_array::Float64Array::from(t.clone())),
            ];
            for c in cols {
                arrays.push(Arc::new(arrow_array::Float64Array::from(c)));
            }
            w.write(&[label], &RecordBatch::try_new(schema.clone(), arrays).unwrap()).unwrap();
        }
    }
    w.commit().unwrap();
    write_runs(out, runs);
}

/// Writes `<out>/runs` with the setpoint columns `evaluate` reads. Every label's run `r` has
/// the same setpoints (60 + 10 r rpm, 100 + 5 r N): a shared operating envelope, so the
/// operating-point baseline cannot beat chance.
fn write_runs(out: &Path, runs: usize) {
    let schema = Arc::new(Schema::new(vec![
        plain_field("run_id", DataType::Utf8, "run"),
        plain_field("rpm_setpoint", DataType::Float64, "rpm"),
        si_field("wob_n", DataType::Float64, "wob"),
    ]));
    let mut w = DatasetWriter::create(
        out,
        "runs",
        schema.clone(),
        &["label"],
        Provenance::new("simulate", serde_json::json!({}), vec![]),
    )
    .unwrap();
    for label in VIBRATION_LABELS {
        let ids: Vec<String> = (0..runs).map(|r| format!("{label}-{r:02}")).collect();
        let rpm: Vec<f64> = (0..runs).map(|r| 60.0 + 10.0 * r as f64).collect();
        let wob: Vec<f64> = (0..runs).map(|r| 100.0 + 5.0 * r as f64).collect();
        let arrays: Vec<arrow_array::ArrayRef> = vec![
            Arc::new(arrow_array::StringArray::from(ids)),
            Arc::new(arrow_array::Float64Array::from(rpm)),
            Arc::new(arrow_array::Float64Array::from(wob)),
        ];
        w.write(&[label], &RecordBatch::try_new(schema.clone(), arrays).unwrap()).unwrap();
    }
    w.commit().unwrap();
}

const PIPELINE: &str = r#"
[pipeline]
name = "ml-test"
seed = 7

[stages.features]
length_s = 2.0
hop_s = 2.0
k = 3
levels = "absolute"   # the synthetic labels differ by their channel offsets only
noise = [{ kind = "none" }, { kind = "uniform", percent = 1 }]
faults = [{ kind = "spikes", count = 3, k_std = 5.0 }]

[stages.train]
unknown_quantile = 0.0
[stages.train.model]
n_states = 2
n_mix = 1
max_iter = 8
n_restarts = 1

[stages.evaluate]
"#;

fn run_pipeline(out: &Path, text: &str) -> Result<pipeline::RunSummary, String> {
    let p =
        ValidPipeline::from_source(TomlSource { file: "ml.toml".into(), text: text.into() }, &StageRegistry::builtin())
            .map_err(|e| e.to_string())?;
    pipeline::run(&p, &RunOptions::new(out)).map_err(|e| format!("{e:#}"))
}

fn load_error(text: &str) -> String {
    match ValidPipeline::from_source(
        TomlSource { file: "ml.toml".into(), text: text.into() },
        &StageRegistry::builtin(),
    ) {
        Ok(_) => panic!("expected a config error"),
        Err(e) => e.to_string(),
    }
}

fn summary(out: &Path) -> MetricsSummary {
    serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap()
}

#[test]
fn end_to_end_classifies_separated_synthetic_labels() {
    let wd = Workdir::new();
    let out = wd.join("out");
    write_surface(&out, 4);
    let s = run_pipeline(&out, PIPELINE).unwrap();
    assert_eq!(s.stages.iter().map(|s| s.stage.as_str()).collect::<Vec<_>>(), ["features", "train", "evaluate"]);
    let m = summary(&out);
    assert_eq!(m.schema_version, drilltwin::evaluate::SUMMARY_SCHEMA_VERSION);
    let names: Vec<&str> = m.levels.iter().map(|l| l.noise_level.as_str()).collect();
    assert_eq!(names, ["none", "uniform_1pct", "spikes_3x5std"]);
    // 10 labels × 4 runs × 6 windows, each window tested once.
    for l in &m.levels {
        assert_eq!(l.n_windows, 240, "{}", l.noise_level);
    }
    // Shared setpoints: the operating point says nothing about the label, so the baseline is at
    // or below chance (0.1 for ten balanced labels; grouped folds put a run's setpoint only in
    // the other labels' training runs, which pushes it below).
    let op = m.operating_point_baseline.as_ref().expect("evaluate writes the baseline");
    assert_eq!(op.n_windows, 240);
    assert!(op.macro_f1 <= 0.1, "baseline macro-F1 {}", op.macro_f1);
    // Offsets 3 apart against ±1 sines: the classes barely overlap, so a working pipeline is near-perfect.
    let none = m.level("none").unwrap();
    assert!(
        none.macro_f1 >= 0.95,
        "macro-F1 {}: {}",
        none.macro_f1,
        std::fs::read_to_string(out.join("metrics.json")).unwrap()
    );
    assert!(m.level("uniform_1pct").unwrap().macro_f1 >= 0.9);
    // docs/stages/ml.md: a fault level's `fault_accuracy` is its own accuracy, and the `none` entry
    // carries the accuracy over all fault windows, which with one fault level is the same number.
    let spikes = m.level("spikes_3x5std").unwrap();
    assert_eq!(spikes.fault_accuracy, Some(spikes.accuracy));
    assert_eq!(none.fault_accuracy, Some(spikes.accuracy));
    // Unknown counts as wrong, so accuracy + unknown rate cannot exceed 1 at any level; the unknown
    // rate is a count over the level's windows (a multiple of 1/240).
    for l in &m.levels {
        assert!(l.accuracy + l.unknown_rate <= 1.0 + 1e-12, "{}: {} + {}", l.noise_level, l.accuracy, l.unknown_rate);
        let count = l.unknown_rate * l.n_windows as f64;
        assert!((count - count.round()).abs() < 1e-9, "{}: unknown rate {}", l.noise_level, l.unknown_rate);
    }
    // Heatmaps per level; the PNG decodes to the default size.
    for l in &names {
        let png = out.join(format!("figures/confusion_{l}.png"));
        let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png).unwrap()));
        let info = dec.read_info().unwrap().info().clone();
        assert_eq!((info.width, info.height), (1000, 900));
        let svg = std::fs::read_to_string(out.join(format!("figures/confusion_{l}.svg"))).unwrap();
        assert!(svg.starts_with("<svg") || svg.contains("<svg"));
    }
    // Confusion rows: per level (and the operating-point baseline) 3 folds + pooled, 10 × 11
    // cells each; pooled counts = windows.
    let conf = Dataset::open(&out.join("confusion")).unwrap().read_table().unwrap();
    assert_eq!(conf.num_rows(), (3 + 1) * 4 * 110);
    // Predictions: one row per test window and level; grouped by fold they give the confusion counts.
    let pred = Dataset::open(&out.join("predictions")).unwrap().read_table().unwrap();
    assert_eq!(pred.num_rows(), 3 * 240);
    let col = |t: &arrow_array::RecordBatch, c: &str| t.column_by_name(c).unwrap().as_string::<i32>().clone();
    let (pn, pt, pp) = (col(&pred, "noise"), col(&pred, "true_label"), col(&pred, "predicted_label"));
    let pf = pred.column_by_name("fold").unwrap().as_primitive::<arrow_array::types::Int64Type>();
    let mut from_predictions: BTreeMap<(String, String, String, String), i64> = BTreeMap::new();
    for i in 0..pred.num_rows() {
        let key = (pn.value(i).into(), pf.value(i).to_string(), pt.value(i).into(), pp.value(i).into());
        *from_predictions.entry(key).or_default() += 1;
    }
    let (cn, cf, ct, cp) =
        (col(&conf, "noise"), col(&conf, "fold"), col(&conf, "true_label"), col(&conf, "predicted_label"));
    let cc = conf.column_by_name("count").unwrap().as_primitive::<arrow_array::types::Int64Type>();
    let from_confusion: BTreeMap<(String, String, String, String), i64> = (0..conf.num_rows())
        .filter(|&i| cf.value(i) != "pooled" && cc.value(i) > 0 && cn.value(i) != "operating_point_baseline")
        .map(|i| ((cn.value(i).into(), cf.value(i).into(), ct.value(i).into(), cp.value(i).into()), cc.value(i)))
        .collect();
    assert_eq!(from_predictions, from_confusion);
    let post = pred.column_by_name("posteriors").unwrap().as_list::<i32>();
    for i in 0..pred.num_rows() {
        let p = post.value(i);
        let p = p.as_primitive::<Float64Type>();
        assert_eq!(p.len(), 10);
        assert!((p.values().iter().sum::<f64>() - 1.0).abs() < 1e-9);
    }
    let windows = pred.column_by_name("window_id").unwrap().as_string::<i32>();
    let distinct: BTreeSet<(&str, &str)> = (0..pred.num_rows()).map(|i| (pn.value(i), windows.value(i))).collect();
    assert_eq!(distinct.len(), pred.num_rows(), "a window is predicted once per level");
    // Models: 10 labels × (3 folds + all) × 2 trained levels; faults are never trained.
    let models = Dataset::open(&out.join("models")).unwrap().read_table().unwrap();
    assert_eq!(models.num_rows(), 80);
    let noise = models.column_by_name("noise").unwrap().as_string::<i32>();
    assert!(noise.iter().all(|n| n != Some("spikes_3x5std")));
    // A second run is fully cached.
    let s = run_pipeline(&out, PIPELINE).unwrap();
    assert!(s.stages.iter().all(|s| s.status == pipeline::StageStatus::Cached));
}

#[test]
fn no_run_contributes_windows_to_two_folds_and_scalers_use_training_windows_only() {
    let wd = Workdir::new();
    let out = wd.join("out");
    write_surface(&out, 3);
    let text = PIPELINE.replace("[stages.evaluate]\n", "");
    run_pipeline(&out, &text).unwrap();
    let t = Dataset::open(&out.join("windows")).unwrap().read_table().unwrap();
    let run = t.column_by_name("run_id").unwrap().as_string::<i32>();
    let fold = t.column_by_name("fold").unwrap().as_string::<i32>();
    let noise = t.column_by_name("noise").unwrap().as_string::<i32>();
    let mut folds_of: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for i in 0..t.num_rows() {
        folds_of.entry(run.value(i).into()).or_default().insert(fold.value(i).into());
    }
    assert_eq!(folds_of.len(), 30);
    for (r, f) in &folds_of {
        assert_eq!(f.len(), 1, "run {r} is in folds {f:?}");
    }
    // Scaler of fold f, recomputed by hand from the raw surface samples of the runs outside
    // fold f (window length = hop = 2 s over 12 s runs covers every sample exactly once).
    let surf = Dataset::open(&out.join("surface")).unwrap().read_table().unwrap();
    let srun = surf.column_by_name("run_id").unwrap().as_string::<i32>();
    let sc = Dataset::open(&out.join("scalers")).unwrap().read_table().unwrap();
    for f in ["0", "1", "2", "all"] {
        for c in STANDARD_CHANNELS {
            let x = surf.column_by_name(c).unwrap().as_primitive::<Float64Type>();
            let vals: Vec<f64> = (0..surf.num_rows())
                .filter(|&i| f == "all" || !folds_of[srun.value(i)].contains(f))
                .map(|i| x.value(i))
                .collect();
            let mean = vals.iter().sum::<f64>() / vals.len() as f64;
            let std = (vals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / vals.len() as f64).sqrt();
            let ch = sc.column_by_name("channel").unwrap().as_string::<i32>();
            let fo = sc.column_by_name("fold").unwrap().as_string::<i32>();
            let i = (0..sc.num_rows()).find(|&i| ch.value(i) == c && fo.value(i) == f).unwrap();
            let m = sc.column_by_name("mean").unwrap().as_primitive::<Float64Type>().value(i);
            let s = sc.column_by_name("std").unwrap().as_primitive::<Float64Type>().value(i);
            assert!((m - mean).abs() < 1e-9 * mean.abs().max(1.0), "fold {f} {c}: {m} vs {mean}");
            assert!((s - std).abs() < 1e-9 * std, "fold {f} {c}: {s} vs {std}");
        }
    }
    // Clean windows of fold f are scaled with scaler f: de-scaling the first sample gives the raw value.
    let ch0 = t.column_by_name(STANDARD_CHANNELS[0]).unwrap().as_list::<i32>();
    let t0 = t.column_by_name("t_start_s").unwrap().as_primitive::<Float64Type>();
    let i = (0..t.num_rows()).find(|&i| noise.value(i) == "none" && t0.value(i) == 2.0).unwrap();
    let f = fold.value(i);
    let ch = sc.column_by_name("channel").unwrap().as_string::<i32>();
    let fo = sc.column_by_name("fold").unwrap().as_string::<i32>();
    let j = (0..sc.num_rows()).find(|&j| ch.value(j) == STANDARD_CHANNELS[0] && fo.value(j) == f).unwrap();
    let (m, s) = (
        sc.column_by_name("mean").unwrap().as_primitive::<Float64Type>().value(j),
        sc.column_by_name("std").unwrap().as_primitive::<Float64Type>().value(j),
    );
    let z = ch0.value(i).as_primitive::<Float64Type>().value(0);
    let raw_col = surf.column_by_name(STANDARD_CHANNELS[0]).unwrap().as_primitive::<Float64Type>();
    let st = surf.column_by_name("t_s").unwrap().as_primitive::<Float64Type>();
    let k = (0..surf.num_rows()).find(|&k| srun.value(k) == run.value(i) && st.value(k) == 2.0).unwrap();
    assert!((z * s + m - raw_col.value(k)).abs() < 1e-9 * m.abs());
}

#[test]
fn one_and_two_threads_give_the_same_bytes() {
    let wd = Workdir::new();
    wd.write("ml.toml", PIPELINE);
    let mut trees = Vec::new();
    for threads in ["1", "2"] {
        let out = format!("out{threads}");
        write_surface(&wd.join(&out), 3);
        let o = wd.drilltwin(&["--threads", threads, "--out", &out, "evaluate", "--pipeline", "ml.toml"]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let mut t = Vec::new();
        for d in ["windows", "scalers", "models", "training_curves", "confusion", "metrics", "predictions"] {
            t.push((d, tree_bytes(&wd.join(&out).join(d))));
        }
        t.push(("metrics.json", vec![(String::new(), std::fs::read(wd.join(&out).join("metrics.json")).unwrap())]));
        trees.push(t);
    }
    assert!(trees[0] == trees[1], "outputs differ between 1 and 2 threads");
}

#[test]
fn baseline_regression_sets_the_exit_code() {
    let wd = Workdir::new();
    wd.write("ml.toml", PIPELINE);
    write_surface(&wd.join("out"), 3);
    // A baseline no real run can reach: macro-F1 ≤ 1 < 1.5 − margin.
    wd.write("high.json", r#"{"macro_f1": {"none": 1.5}}"#);
    let o = wd.drilltwin(&["evaluate", "--pipeline", "ml.toml", "--baseline", "high.json"]);
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("none"));
    // Its own metrics.json as the baseline passes.
    std::fs::copy(wd.join("out/metrics.json"), wd.join("base.json")).unwrap();
    let o = wd.drilltwin(&["evaluate", "--pipeline", "ml.toml", "--baseline", "base.json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The same check from the pipeline's `baseline` key fails the run.
    let text = PIPELINE.replace("[stages.evaluate]\n", "[stages.evaluate]\nbaseline = \"high.json\"\nmargin = 0.1\n");
    wd.write("ml_base.toml", &text);
    let o = wd.drilltwin(&["run", "ml_base.toml"]);
    assert_ne!(o.status.code(), Some(0));
}

#[test]
fn bad_config_errors_name_the_key() {
    let e = load_error(&PIPELINE.replace("k = 3", "k = 1"));
    assert!(e.contains("stages.features.k") && e.contains("2 folds"), "{e}");
    let e = load_error(&PIPELINE.replace("hop_s = 2.0", "hop_s = 2.0\nchannels = [\"motor_current_a\", \"bogus_n\"]"));
    assert!(e.contains("stages.features.channels") && e.contains("bogus_n"), "{e}");
    let e = load_error(&PIPELINE.replace("n_mix = 1", "n_mix = 0"));
    assert!(e.contains("stages.train.model.n_mix"), "{e}");
    let e = load_error(&PIPELINE.replace("faults = [", "faults = [{ kind = \"uniform\", percent = 3 }, "));
    assert!(e.contains("stages.features.faults"), "{e}");
    let e = load_error(&PIPELINE.replace("[stages.evaluate]\n", "[stages.evaluate]\nmargin = -1\n"));
    assert!(e.contains("stages.evaluate.margin"), "{e}");
    // Windows longer than every run: a clear runtime error naming length_s.
    let wd = Workdir::new();
    let out = wd.join("out");
    write_surface(&out, 3);
    let e = run_pipeline(&out, &PIPELINE.replace("length_s = 2.0", "length_s = 60.0")).unwrap_err();
    assert!(e.contains("length_s") && e.contains("zero windows"), "{e}");
}

#[test]
fn shipped_pipelines_load() {
    // nightly.toml: the full evaluation.
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/pipelines/nightly.toml")).unwrap();
    let p = ValidPipeline::from_source(TomlSource { file: "nightly.toml".into(), text }, &StageRegistry::builtin())
        .unwrap();
    for s in ["features", "train", "evaluate"] {
        assert!(p.stage_names().iter().any(|n| n == s), "{s}");
    }
    // Every shipped pipeline loads and passes its stages' checks (input files exist, keys known).
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/pipelines");
    let mut n = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        let file = path.file_name().unwrap().to_string_lossy().into_owned();
        let loaded = ValidPipeline::from_source(TomlSource { file: file.clone(), text }, &StageRegistry::builtin());
        if file == "your_rig.toml" {
            // Simulates the rig that your_rig_calibration.toml calibrates into `out/my_rig`: until
            // that has run, the check names the missing file.
            let e = loaded.err().map(|e| e.to_string()).unwrap_or_default();
            assert!(e.contains("calibrated_rigs"), "pipelines/{file}: {e}");
        } else {
            loaded.unwrap_or_else(|e| panic!("pipelines/{file}: {e}"));
        }
        n += 1;
    }
    assert!(n >= 10, "{n} pipelines");
    // The built-in quickstart runs every landed stage, the ML ones included.
    let q = ValidPipeline::quickstart(&StageRegistry::builtin()).unwrap();
    for s in ["simulate", "fatigue", "features", "train", "evaluate"] {
        assert!(q.stage_names().iter().any(|n| n == s), "{s}");
    }
}

#[test]
fn every_channel_set_is_trained_and_evaluated_like_a_pipeline_of_its_channels() {
    // Clean windows are scaled channel by channel and folds depend on labels and runs only, so
    // the `pair` set's models and clean metrics must be exactly those of a pipeline whose windows
    // hold only those two channels.
    let wd = Workdir::new();
    let (sets_out, pair_out) = (wd.join("sets"), wd.join("pair"));
    for out in [&sets_out, &pair_out] {
        write_surface(out, 4);
    }
    let with_sets = PIPELINE.replace(
        "[stages.train.model]",
        "channel_sets = [\n  { name = \"surface\", channels = [\"motor_current_a\", \"axial_accel_m_s2\", \
         \"rotary_speed_rad_s\", \"hook_load_n\", \"surface_torque_nm\"] },\n  { name = \"pair\", channels = \
         [\"hook_load_n\", \"motor_current_a\"] },\n]\n[stages.train.model]",
    );
    run_pipeline(&sets_out, &with_sets).unwrap();
    let only_pair = PIPELINE.replace("k = 3\n", "k = 3\nchannels = [\"motor_current_a\", \"hook_load_n\"]\n");
    run_pipeline(&pair_out, &only_pair).unwrap();

    let m = summary(&sets_out);
    let names: Vec<&str> = m.channel_sets.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names, ["surface", "pair"]);
    assert_eq!(m.channel_sets[0].levels, m.levels, "the first declared set is the headline");
    // Set channels keep the window order, whatever order the set lists them in.
    assert_eq!(m.channel_sets[1].channels, ["motor_current_a", "hook_load_n"]);
    let pair = summary(&pair_out);
    let clean = |levels: &[drilltwin::evaluate::NoiseLevelMetrics]| {
        levels.iter().find(|l| l.noise_level == "none").cloned().unwrap()
    };
    assert_eq!(clean(&m.channel_sets[1].levels), clean(&pair.levels));

    // Models: 10 labels × (3 folds + all) × 2 trained levels × 2 sets.
    let models = Dataset::open(&sets_out.join("models")).unwrap().read_table().unwrap();
    assert_eq!(models.num_rows(), 160);
    let set = models.column_by_name("channel_set").unwrap().as_string::<i32>();
    let nf = models.column_by_name("n_features").unwrap().as_primitive::<arrow_array::types::Int64Type>();
    for i in 0..models.num_rows() {
        assert_eq!(nf.value(i), if set.value(i) == "pair" { 2 } else { 5 });
    }
    // Metrics and predictions: every set at every level, the baseline once.
    let metrics = Dataset::open(&sets_out.join("metrics")).unwrap().read_table().unwrap();
    let ms = metrics.column_by_name("channel_set").unwrap().as_string::<i32>();
    let distinct: BTreeSet<&str> = ms.iter().map(Option::unwrap).collect();
    assert_eq!(distinct, BTreeSet::from(["pair", "setpoints", "surface"]));
    let pred = Dataset::open(&sets_out.join("predictions")).unwrap().read_table().unwrap();
    assert_eq!(pred.num_rows(), 2 * 3 * 240);
}

#[test]
fn a_channel_set_outside_the_windows_is_refused_naming_it() {
    let wd = Workdir::new();
    let out = wd.join("out");
    write_surface(&out, 4);
    let text = PIPELINE.replace(
        "[stages.train.model]",
        "channel_sets = [{ name = \"bad\", channels = [\"bit_speed_rad_s\"] }]\n[stages.train.model]",
    );
    let e = run_pipeline(&out, &text).unwrap_err();
    assert!(e.contains("stages.train.channel_sets") && e.contains("`bit_speed_rad_s` is not a window channel"), "{e}");
    assert!(!out.join("models").exists(), "no partial models dataset");
    let dup = PIPELINE.replace(
        "[stages.train.model]",
        "channel_sets = [{ name = \"a\", channels = [\"hook_load_n\"] }, { name = \"a\", channels = [\"motor_current_a\"] }]\n[stages.train.model]",
    );
    assert!(load_error(&dup).contains("channel_sets"));
}

#[test]
fn shifted_envelope_folds_train_below_each_labels_median_and_test_above() {
    // write_runs: every label's run r is at 60 + 10 r rpm and 100 + 5 r N. Four runs per label:
    // rpm median (70 + 80) / 2 = 75, so runs 0 and 1 are the low side; WOB median 107.5 likewise.
    let wd = Workdir::new();
    let out = wd.join("out");
    write_surface(&out, 4);
    let text = PIPELINE
        .replace("[stages.train]", "[stages.features.envelope_shift]\naxes = [\"rpm\", \"wob\"]\n\n[stages.train]");
    run_pipeline(&out, &text).unwrap();

    let folds = Dataset::open(&out.join("envelope_folds")).unwrap().read_table().unwrap();
    // 4 folds × 2 noise levels × 40 runs.
    assert_eq!(folds.num_rows(), 4 * 2 * 40);
    let st = |c: &str| folds.column_by_name(c).unwrap().as_string::<i32>().clone();
    let fl = |c: &str| folds.column_by_name(c).unwrap().as_primitive::<Float64Type>().clone();
    let (fold, role, rpm, wob, mr, mw) =
        (st("fold"), st("role"), fl("rpm_setpoint"), fl("wob_n"), fl("median_rpm"), fl("median_wob_n"));
    for i in 0..folds.num_rows() {
        let (low_rpm, low_wob) = (rpm.value(i) < 75.0, wob.value(i) < 107.5);
        let want = match fold.value(i) {
            "shift_rpm_up" => low_rpm,
            "shift_rpm_down" => !low_rpm,
            "shift_wob_up" => low_wob,
            "shift_wob_down" => !low_wob,
            other => panic!("unexpected fold {other}"),
        };
        assert_eq!(role.value(i) == "train", want, "row {i}");
        if fold.value(i).starts_with("shift_rpm") {
            assert_eq!((mr.value(i), mw.is_null(i)), (75.0, true));
        } else {
            assert_eq!((mw.value(i), mr.is_null(i)), (107.5, true));
        }
    }
    // Models: 10 labels × (3 folds + all + 4 shifted folds) × 2 trained levels.
    let models = Dataset::open(&out.join("models")).unwrap().read_table().unwrap();
    assert_eq!(models.num_rows(), 10 * 8 * 2);
    // Each shifted fold tests the other half: 10 labels × 2 runs × 6 windows = 120 windows per level,
    // and the synthetic labels differ by offsets, not by operating point, so they transfer.
    let m = summary(&out);
    let names: Vec<&str> = m.envelope_shift.iter().map(|s| s.fold.as_str()).collect();
    assert_eq!(names, ["shift_rpm_down", "shift_rpm_up", "shift_wob_down", "shift_wob_up"]);
    for s in &m.envelope_shift {
        assert_eq!(s.levels.len(), 2);
        assert_eq!(s.tested_on, if s.fold.ends_with("_up") { "high" } else { "low" });
        for l in &s.levels {
            assert_eq!(l.n_windows, 120, "{} {}", s.fold, l.noise_level);
            assert!(l.macro_f1 >= 0.9, "{} {}: {}", s.fold, l.noise_level, l.macro_f1);
        }
    }
    let metrics = Dataset::open(&out.join("metrics")).unwrap().read_table().unwrap();
    let mf = metrics.column_by_name("fold").unwrap().as_string::<i32>();
    assert!(mf.iter().any(|f| f == Some("shift_wob_up")));
}

#[test]
fn a_shift_without_spread_or_at_an_unknown_level_is_refused() {
    let wd = Workdir::new();
    let out = wd.join("out");
    write_surface(&out, 3);
    let one = |axes: &str, noise: &str| {
        PIPELINE.replace(
            "[stages.train]",
            &format!("[stages.features.envelope_shift]\naxes = {axes}\nnoise = {noise}\n\n[stages.train]"),
        )
    };
    let e = load_error(&one("[\"rpm\"]", "[\"uniform_7pct\"]"));
    assert!(e.contains("envelope_shift") && e.contains("uniform_7pct"), "{e}");
    assert!(load_error(&one("[]", "[]")).contains("axes"));
    assert!(load_error(&one("[\"rpm\", \"rpm\"]", "[]")).contains("twice"));
    // Three runs per label at 60, 70, 80 rpm: median 70, low side {60, 70}, high side {80}: valid.
    run_pipeline(&out, &one("[\"rpm\"]", "[\"none\"]")).unwrap();
    let m = summary(&out);
    // Up: test on the 80 rpm run only, 10 labels × 6 windows; down: the two low runs.
    let n: Vec<u64> = m.envelope_shift.iter().map(|s| s.levels[0].n_windows).collect();
    assert_eq!(n, [120, 60]);
}
