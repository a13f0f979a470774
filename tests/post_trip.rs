//! Post-trip processing end to end: a training root (synthetic `surface` → features → train, plus
//! a hand-made damage-rate database), MCAP recordings cut from the same signal families, then
//! ingest → classify → life with the models taken from the training root (`models_from`).

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use arrow_array::types::Float64Type;
use arrow_array::{Array, ArrayRef, Float64Array, Int64Array, RecordBatch, StringArray, cast::AsArray};
use arrow_schema::{DataType, Schema};
use drilltwin::dataset::units::{plain_field, si_field};
use drilltwin::dataset::{Dataset, DatasetWriter, Provenance};
use drilltwin::evaluate::VIBRATION_LABELS;
use drilltwin::features::STANDARD_CHANNELS;
use drilltwin::pipeline::{self, RunOptions, StageRegistry, StageStatus, TomlSource, ValidPipeline};
use drilltwin::recordings::testing::{Comp, Layout, Payload, TestChannel, write_mcap, write_mcap_with_metadata};
use drilltwin::stages::fatigue::tables::{damage_rates_table, run_damage_table, stress_history_table};
use rand::{RngExt, SeedableRng};

use crate::util::{Workdir, tree_bytes};

const FS_HZ: f64 = 20.0;
const T0_NS: u64 = 1_700_000_000_000_000_000;
const LOCATIONS: [&str; 2] = ["bit_sub", "pipe_mid"];
/// Labels the test database and recordings use (the first four; models know exactly these).
const LABELS: usize = 4;

/// Channel `c` of label `l` at time `x` (the family of tests/ml.rs: offsets 3 apart per label).
fn family(l: usize, c: usize, x: f64, phase: f64, rng: &mut impl RngExt) -> f64 {
    let (lf, cf) = (l as f64, c as f64);
    let offset =
        100.0 * (cf + 1.0) + 3.0 * lf * if c.is_multiple_of(2) { 1.0 } else { -1.0 } + 1.5 * ((lf * (cf + 2.0)) % 3.0);
    let amp = 0.5 + 0.15 * ((lf + cf) % 4.0);
    let freq = 0.5 + 0.35 * lf;
    offset + amp * (std::f64::consts::TAU * freq * x + phase + cf).sin() + 0.2 * (rng.random::<f64>() - 0.5)
}

/// Samples `[channel][k]` of a `seconds`-long stretch of label `l`.
fn signal(l: usize, seed: u64, seconds: f64) -> Vec<Vec<f64>> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let phase: f64 = rng.random::<f64>() * std::f64::consts::TAU;
    let n = (seconds * FS_HZ) as usize + 1;
    let mut cols: Vec<Vec<f64>> = (0..5).map(|_| Vec::with_capacity(n)).collect();
    for k in 0..n {
        for (c, col) in cols.iter_mut().enumerate() {
            col.push(family(l, c, k as f64 / FS_HZ, phase, &mut rng));
        }
    }
    cols
}

fn write_surface(out: &Path, runs: usize) {
    let mut fields = vec![plain_field("run_id", DataType::Utf8, "run"), si_field("t_s", DataType::Float64, "time")];
    for c in STANDARD_CHANNELS {
        fields.push(si_field(c, DataType::Float64, "channel"));
    }
    let schema = Arc::new(Schema::new(fields));
    let prov = Provenance::new("simulate", serde_json::json!({}), vec![]);
    let mut w = DatasetWriter::create(out, "surface", schema.clone(), &["label"], prov).unwrap();
    for (l, label) in VIBRATION_LABELS.iter().enumerate().take(LABELS) {
        for r in 0..runs {
            let cols = signal(l, (l * 100 + r) as u64, 12.0);
            let n = cols[0].len();
            let id = format!("{label}-{r:02}");
            let mut arrays: Vec<ArrayRef> = vec![
                Arc::new(StringArray::from(vec![id.as_str(); n])),
                Arc::new(Float64Array::from((0..n).map(|k| k as f64 / FS_HZ).collect::<Vec<_>>())),
            ];
            arrays.extend(cols.into_iter().map(|c| Arc::new(Float64Array::from(c)) as ArrayRef));
            w.write(&[label], &RecordBatch::try_new(schema.clone(), arrays).unwrap()).unwrap();
        }
    }
    w.commit().unwrap();
}

/// Mean damage rate of label `l` at location `loc` (1/h): the test's known database.
fn rate(l: usize, loc: &str) -> f64 {
    (l as f64 + 1.0) * if loc == "bit_sub" { 1e-4 } else { 1e-5 }
}

/// A batch with every column of `schema` filled by `value(column, row)`.
fn batch_of(
    schema: &Arc<Schema>,
    rows: usize,
    value: impl Fn(&str, usize) -> f64,
    text: impl Fn(&str, usize) -> String,
) -> RecordBatch {
    let cols: Vec<ArrayRef> = schema
        .fields()
        .iter()
        .map(|f| -> ArrayRef {
            match f.data_type() {
                DataType::Utf8 => Arc::new(StringArray::from((0..rows).map(|i| text(f.name(), i)).collect::<Vec<_>>())),
                DataType::Int64 => {
                    Arc::new(Int64Array::from((0..rows).map(|i| value(f.name(), i) as i64).collect::<Vec<_>>()))
                }
                _ => Arc::new(Float64Array::from((0..rows).map(|i| value(f.name(), i)).collect::<Vec<_>>())),
            }
        })
        .collect();
    RecordBatch::try_new(schema.clone(), cols).unwrap()
}

/// damage_rates, run_damage (two runs at 0.8 and 1.2 × the mean) and stress_history (a sine
/// of amplitude 200 + 50·l MPa, above the rod's endurance limit, at 100 Hz per run) for the first `LABELS` labels at both locations.
fn write_database(out: &Path, scale: f64) {
    let rate = |l: usize, loc: &str| rate(l, loc) * scale;
    let prov = || Provenance::new("fatigue", serde_json::json!({}), vec![]);
    let rs = damage_rates_table().schema();
    let ds = run_damage_table().schema();
    let hs = stress_history_table().schema();
    let mut wr = DatasetWriter::create(out, "damage_rates", rs.clone(), &["label"], prov()).unwrap();
    let mut wd = DatasetWriter::create(out, "run_damage", ds.clone(), &["label"], prov()).unwrap();
    let mut wh = DatasetWriter::create(out, "stress_history", hs.clone(), &["label"], prov()).unwrap();
    for (l, label) in VIBRATION_LABELS.iter().enumerate().take(LABELS) {
        let b = batch_of(
            &rs,
            2,
            |c, i| if c == "damage_per_h" { rate(l, LOCATIONS[i]) } else { 1.0 },
            |c, i| {
                if c == "location" { LOCATIONS[i].to_string() } else { "x".into() }
            },
        );
        wr.write(&[label], &b).unwrap();
        // Rows: (run 0, bit_sub), (run 0, pipe_mid), (run 1, bit_sub), (run 1, pipe_mid).
        let b = batch_of(
            &ds,
            4,
            |c, i| if c == "damage_per_h" { rate(l, LOCATIONS[i % 2]) * [0.8, 1.2][i / 2] } else { 1.0 },
            |c, i| match c {
                "location" => LOCATIONS[i % 2].to_string(),
                "run_id" => format!("{label}-{}", i / 2),
                _ => "x".into(),
            },
        );
        wd.write(&[label], &b).unwrap();
        let n = 1000;
        let b = batch_of(
            &hs,
            4 * n,
            |c, i| {
                let k = i % n;
                match c {
                    "t_s" => k as f64 / 100.0,
                    _ => (200e6 + 50e6 * l as f64) * (std::f64::consts::TAU * 2.0 * k as f64 / 100.0).sin(),
                }
            },
            |c, i| match c {
                "location" => LOCATIONS[(i / n) % 2].to_string(),
                _ => format!("{label}-{}", i / (2 * n)),
            },
        );
        wh.write(&[label], &b).unwrap();
    }
    wr.commit().unwrap();
    wd.commit().unwrap();
    wh.commit().unwrap();
}

const TRAIN: &str = r#"
[pipeline]
name = "train"
seed = 7

[stages.features]
length_s = 2.0
hop_s = 1.0
k = 3
noise = [{ kind = "none" }]

[stages.train]
[stages.train.model]
n_states = 2
n_mix = 1
max_iter = 8
n_restarts = 1
"#;

const MAPPING: &str = r#"
[alignment]
rate_hz = 20.0
gap_factor = 3.0
method = "linear"

[[channels]]
channel = "motor_current"
topic = "/mc"
field = "value"
unit = "A"

[[channels]]
channel = "axial_acceleration"
topic = "/aa"
field = "value"
unit = "m/s^2"

[[channels]]
channel = "rotary_speed"
topic = "/rs"
field = "value"
unit = "rad/s"

[[channels]]
channel = "hook_load"
topic = "/hl"
field = "value"
unit = "N"

[[channels]]
channel = "surface_torque"
topic = "/st"
field = "value"
unit = "N*m"
"#;

const TOPICS: [&str; 5] = ["/mc", "/aa", "/rs", "/hl", "/st"];

/// An MCAP recording of label `l`: `seconds` long at 20 Hz; motor current misses the samples
/// in `gap`; `channels` topics are written (5 = all).
fn recording(l: usize, seed: u64, seconds: f64, gap: std::ops::Range<usize>, channels: usize) -> Vec<u8> {
    recording_at(l, seed, seconds, gap, channels, None)
}

/// [`recording`] with the measured depth `depth` in a Metadata record `well`, key `md_m`.
fn recording_at(
    l: usize,
    seed: u64,
    seconds: f64,
    gap: std::ops::Range<usize>,
    channels: usize,
    depth: Option<&str>,
) -> Vec<u8> {
    let cols = signal(l, seed, seconds);
    let step = (1e9 / FS_HZ) as u64;
    let chans: Vec<TestChannel> = (0..channels)
        .map(|c| TestChannel {
            topic: TOPICS[c].into(),
            kind: "json",
            messages: cols[c]
                .iter()
                .enumerate()
                .filter(|(k, _)| c != 0 || !gap.contains(k))
                .map(|(k, v)| (T0_NS + seed * 1_000_000_000_000 + k as u64 * step, Payload::Json(*v)))
                .collect(),
        })
        .collect();
    let layout = Layout { comp: Comp::Zstd, summary: true, chunks: true };
    match depth {
        None => write_mcap(&chans, layout),
        Some(d) => write_mcap_with_metadata(&chans, layout, &[("well", &[("md_m", d)])]),
    }
}

struct Setup {
    wd: Workdir,
    post: String,
}

/// Trains into `<wd>/train`, writes recordings under `<wd>/rec/{T1,T2}`, the mapping, an
/// inventory and the post-trip pipeline text (absolute paths).
fn setup() -> Setup {
    let wd = Workdir::new();
    let train = wd.join("train");
    write_surface(&train, 3);
    write_database(&train, 1.0);
    let p = ValidPipeline::from_source(
        TomlSource { file: "train.toml".into(), text: TRAIN.into() },
        &StageRegistry::builtin(),
    )
    .unwrap();
    pipeline::run(&p, &RunOptions::new(&train)).unwrap();
    let put = |rel: &str, bytes: &[u8]| {
        let p = wd.join(rel);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, bytes).unwrap();
    };
    // T1: one 30 s recording per label (unseen seeds); T2: a gappy one, a short one, one without torque.
    for (l, label) in VIBRATION_LABELS.iter().enumerate().take(LABELS) {
        put(&format!("rec/T1/{label}.mcap"), &recording(l, 1000 + l as u64, 30.0, 0..0, 5));
    }
    put("rec/T2/gappy.mcap", &recording(1, 2001, 30.0, 200..260, 5));
    put("rec/T2/short.mcap", &recording(2, 2002, 1.0, 0..0, 5));
    put("rec/T2/no_torque.mcap", &recording(3, 2003, 10.0, 0..0, 4));
    // A copy of T1/normal.mcap: same content, same recording id; classified and counted once.
    put("rec/T2/copy_of_normal.mcap", &recording(0, 1000, 30.0, 0..0, 5));
    wd.write("mapping.toml", MAPPING);
    wd.write(
        "inventory.toml",
        r#"
[inventory]
name = "test"

[[components]]
id = "BS-1"
type = "bit_sub"
location = "bit_sub"
prior_damage = 0.1

[[components]]
id = "PM-1"
type = "pipe"
location = "pipe_mid"
serial = "S-1"

[[components]]
id = "PM-2"
type = "pipe"
location = "pipe_mid"
position = "upper"
prior_damage = 0.5
"#,
    );
    // Both locations count sigma_eq with Basquin S_a = 1000 MPa · N^-0.1, no mean-stress correction.
    let loc = |name: &str| {
        format!(
            "[locations.{name}]\ndescription = \"test\"\nultimate_strength_pa = 2000e6\nmean_stress = \"none\"\n\
             equivalent = \"signed_von_mises\"\n[locations.{name}.influence]\n\
             sigma_pa_per_unit_load = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]\ntau_pa_per_unit_load = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\n\
             [locations.{name}.sn_curve]\nkind = \"basquin\"\na = 1000e6\nb = -0.1\nmeasure = \"amplitude\"\n"
        )
    };
    wd.write("locations.toml", &format!("{}\n{}", loc("bit_sub"), loc("pipe_mid")));
    let d = wd.path().display().to_string();
    let locations = format!("{d}/locations.toml");
    let post = format!(
        r#"
[pipeline]
name = "post"
seed = 3

[stages.ingest]
recordings = "{d}/rec"
mapping = "{d}/mapping.toml"

[stages.classify]
models_from = "{d}/train"

[stages.life]
models_from = "{d}/train"
inventory = "{d}/inventory.toml"
samples = 500
sequence_aware = true
locations = "{locations}"
"#
    );
    Setup { wd, post }
}

fn run(out: &Path, text: &str) -> Result<pipeline::RunSummary, String> {
    let p = ValidPipeline::from_source(
        TomlSource { file: "post.toml".into(), text: text.into() },
        &StageRegistry::builtin(),
    )
    .map_err(|e| e.to_string())?;
    pipeline::run(&p, &RunOptions::new(out)).map_err(|e| format!("{e:#}"))
}

fn table(out: &Path, name: &str) -> RecordBatch {
    Dataset::open(&out.join(name)).unwrap().read_table().unwrap()
}
fn s<'a>(b: &'a RecordBatch, c: &str) -> &'a StringArray {
    b.column_by_name(c).unwrap().as_string::<i32>()
}
fn f<'a>(b: &'a RecordBatch, c: &str) -> &'a arrow_array::PrimitiveArray<Float64Type> {
    b.column_by_name(c).unwrap().as_primitive::<Float64Type>()
}
fn i<'a>(b: &'a RecordBatch, c: &str) -> &'a Int64Array {
    b.column_by_name(c).unwrap().as_primitive::<arrow_array::types::Int64Type>()
}

/// Recording id → file stem of its first path (rows of `recordings` are sorted by id, then path).
fn stems(out: &Path) -> BTreeMap<String, String> {
    let recs = table(out, "recordings");
    let mut label_of: BTreeMap<String, String> = BTreeMap::new();
    for k in 0..recs.num_rows() {
        let stem = Path::new(s(&recs, "path").value(k)).file_stem().unwrap().to_string_lossy().to_string();
        label_of.entry(s(&recs, "recording_id").value(k).to_string()).or_insert(stem);
    }
    label_of
}

#[test]
fn post_trip_classifies_and_estimates_life_by_hand() {
    let st = setup();
    let out = st.wd.join("post");
    let summary = run(&out, &st.post).unwrap();
    assert_eq!(summary.stages.iter().map(|s| s.stage.as_str()).collect::<Vec<_>>(), ["ingest", "classify", "life"]);
    // Only the recording without the torque channel fails in classify (ingest calls it partial);
    // life counts it and the one too short for a window: their damage is unknown.
    let failed: Vec<(&str, u64)> = summary.stages.iter().map(|s| (s.stage.as_str(), s.failed_items)).collect();
    assert_eq!(failed, [("ingest", 0), ("classify", 1), ("life", 2)]);
    let life_note = &summary.stages[2].notes;
    assert!(life_note.iter().any(|n| n.contains("2 recordings have no classified window")), "{life_note:?}");

    let label_of = stems(&out);
    let cls = table(&out, "recording_classification");
    let status: BTreeMap<&str, &str> = (0..cls.num_rows())
        .map(|k| {
            let stem = Path::new(s(&cls, "path").value(k)).file_stem().unwrap().to_str().unwrap();
            (stem, s(&cls, "status").value(k))
        })
        .collect();
    assert_eq!(status["short"], "no_windows");
    assert_eq!(status["no_torque"], "failed");
    assert_eq!(status["gappy"], "ok");
    assert_eq!(status["copy_of_normal"], "duplicate");
    let gappy = (0..cls.num_rows()).find(|&k| s(&cls, "path").value(k).ends_with("gappy.mcap")).unwrap();
    assert!(i(&cls, "windows_skipped_gap").value(gappy) > 0);

    // Classification: the unseen recordings of T1 come back with their own label in most windows.
    let w = table(&out, "recording_windows");
    let (mut own, mut total) = (0, 0);
    for k in 0..w.num_rows() {
        let stem = &label_of[s(&w, "recording_id").value(k)];
        if VIBRATION_LABELS.contains(&stem.as_str()) {
            total += 1;
            own += usize::from(s(&w, "predicted_label").value(k) == stem);
        }
    }
    assert_eq!(total, 4 * 29, "4 recordings × 29 windows (30 s, 2 s windows, 1 s hop)");
    assert!(own as f64 >= 0.8 * total as f64, "{own}/{total} windows with their own label");

    // No window straddles a gap sample of the surface.
    let surf = table(&out, "recording_surface");
    let mut gaps: BTreeMap<&str, Vec<f64>> = BTreeMap::new();
    for k in 0..surf.num_rows() {
        if surf.column_by_name("in_gap").unwrap().as_boolean().value(k) {
            gaps.entry(s(&surf, "recording_id").value(k)).or_default().push(f(&surf, "t_s").value(k));
        }
    }
    assert!(!gaps.is_empty());
    for k in 0..w.num_rows() {
        let (a, b) = (f(&w, "t_start_s").value(k), f(&w, "t_end_s").value(k));
        for t in gaps.get(s(&w, "recording_id").value(k)).map(Vec::as_slice).unwrap_or(&[]) {
            assert!(!(a - 1e-9..b - 1e-9).contains(t), "window [{a}, {b}) contains gap sample {t}");
        }
    }

    // Life by hand: D = Σ weight/3600 · Σ_l p_l · rate(l), unknown windows at the largest rate.
    let mut hand: BTreeMap<(String, &str), f64> = BTreeMap::new();
    let labels = w.column_by_name("labels").unwrap().as_list::<i32>();
    let post = w.column_by_name("posteriors").unwrap().as_list::<i32>();
    for k in 0..w.num_rows() {
        let ls: Vec<String> = labels.value(k).as_string::<i32>().iter().map(|x| x.unwrap().to_string()).collect();
        let ps = post.value(k);
        let ps = ps.as_primitive::<Float64Type>();
        for loc in LOCATIONS {
            let r = if w.column_by_name("unknown").unwrap().as_boolean().value(k) {
                rate(LABELS - 1, loc)
            } else {
                ls.iter()
                    .enumerate()
                    .map(|(j, l)| ps.value(j) * rate(VIBRATION_LABELS.iter().position(|v| v == l).unwrap(), loc))
                    .sum()
            };
            *hand.entry((s(&w, "recording_id").value(k).to_string(), loc)).or_default() +=
                f(&w, "weight_s").value(k) / 3600.0 * r;
        }
    }
    let rl = table(&out, "recording_life");
    // Every recording with an id has a row per location, the short one and the unclassified one
    // included (with null damage: unknown, not zero); the copy is counted once.
    assert_eq!(rl.num_rows(), 7 * 2);
    let mut by_loc: BTreeMap<&str, f64> = BTreeMap::new();
    let mut by_trip: BTreeMap<(&str, &str), f64> = BTreeMap::new();
    for k in 0..rl.num_rows() {
        let id = s(&rl, "recording_id").value(k).to_string();
        let loc = s(&rl, "location").value(k);
        let duration = f(&rl, "duration_s").value(k);
        if ["short", "no_torque"].contains(&label_of[&id].as_str()) {
            // No classified window: every damage and rate column is null, all the time unclassified.
            assert_eq!(i(&rl, "windows").value(k), 0);
            for c in ["damage", "damage_p10", "damage_p50", "damage_p90", "damage_per_h", "sequence_damage"] {
                assert!(f(&rl, c).is_null(k), "{id}: {c} must be null");
            }
            assert!(rl.column_by_name("damage_by_label").unwrap().is_null(k));
            assert_eq!(f(&rl, "unclassified_s").value(k), duration);
            continue;
        }
        let expect = hand[&(id.clone(), *LOCATIONS.iter().find(|l| **l == loc).unwrap())];
        let got = f(&rl, "damage").value(k);
        assert!((got - expect).abs() <= 1e-12 * expect.max(1e-30), "{id} {loc}: {got} vs {expect}");
        let classified = f(&rl, "classified_s").value(k);
        assert!((f(&rl, "unclassified_s").value(k) - (duration - classified).max(0.0)).abs() < 1e-9);
        let (p10, p50, p90) =
            (f(&rl, "damage_p10").value(k), f(&rl, "damage_p50").value(k), f(&rl, "damage_p90").value(k));
        assert!(p10 <= p50 && p50 <= p90, "{p10} {p50} {p90}");
        let by: f64 = rl
            .column_by_name("damage_by_label")
            .unwrap()
            .as_list::<i32>()
            .value(k)
            .as_primitive::<Float64Type>()
            .values()
            .iter()
            .sum();
        assert!((by - got).abs() <= 1e-12 * got.max(1e-30));
        *by_loc.entry(loc).or_default() += got;
        *by_trip.entry((s(&rl, "trip_id").value(k), loc)).or_default() += got;
    }
    let tl = table(&out, "trip_life");
    assert_eq!(tl.num_rows(), 2 * 2);
    for k in 0..tl.num_rows() {
        let e = by_trip[&(s(&tl, "trip_id").value(k), s(&tl, "location").value(k))];
        assert!((f(&tl, "damage").value(k) - e).abs() <= 1e-12 * e);
        // T2 holds the two unclassified recordings (1 s + 10 s): at least that is not counted.
        let unclassified = f(&tl, "unclassified_s").value(k);
        if s(&tl, "trip_id").value(k) == "T2" {
            assert!(unclassified >= 11.0 - 1e-9, "{unclassified}");
        }
    }

    // Components: cumulative = prior + batch; remaining life = (1 - D) / rate.
    let classified_h: f64 = f(&w, "weight_s").values().iter().sum::<f64>() / 3600.0;
    let cl = table(&out, "component_life");
    assert_eq!(cl.num_rows(), 3);
    for k in 0..3 {
        let loc = s(&cl, "location").value(k);
        let prior = [0.1, 0.0, 0.5][k];
        let batch = by_loc[loc];
        assert!((f(&cl, "batch_damage").value(k) - batch).abs() <= 1e-12 * batch);
        assert!((f(&cl, "cumulative_damage").value(k) - (prior + batch)).abs() <= 1e-12);
        let r = batch / classified_h;
        assert!((f(&cl, "damage_rate_per_h").value(k) - r).abs() <= 1e-9 * r);
        let life = (1.0 - prior - batch) / r;
        assert!((f(&cl, "remaining_life_h").value(k) - life).abs() <= 1e-9 * life);
        let (l10, l50, l90) = (
            f(&cl, "remaining_life_p10_h").value(k),
            f(&cl, "remaining_life_p50_h").value(k),
            f(&cl, "remaining_life_p90_h").value(k),
        );
        assert!(l10 <= l50 && l50 <= l90, "{l10} {l50} {l90}");
        let (d10, d90) = (f(&cl, "batch_damage_p10").value(k), f(&cl, "batch_damage_p90").value(k));
        assert!(d10 <= d90);
        // The batch's sequence-aware damage counts all of the location's windows as one history, the
        // recordings' concatenated: it is the sum of the per-recording sequence damages except for
        // the cycles that close across a recording boundary. Each boundary changes at most two
        // cycles (the two residue half-cycles it joins, and the one they form), each of amplitude at
        // most the largest history's A = 200 + 50·(LABELS − 1) = 350 MPa, i.e. damage ≤ 1/N(A) = (A/1000 MPa)^10
        // per cycle.
        let seq = f(&cl, "sequence_batch_damage");
        let sum: f64 = (0..rl.num_rows())
            .filter(|&j| s(&rl, "location").value(j) == loc)
            .map(|j| f(&rl, "sequence_damage").value(j))
            .sum();
        let boundaries = (0..rl.num_rows()).filter(|&j| s(&rl, "location").value(j) == loc).count() as f64;
        let a_max = (200e6 + 50e6 * (LABELS - 1) as f64) / 1000e6;
        let bound = 2.0 * boundaries * a_max.powi(10);
        assert!(
            seq.is_valid(k) && (seq.value(k) - sum).abs() <= bound,
            "{loc}: {} vs Σ {sum} (± {bound})",
            seq.value(k)
        );
    }
    assert!(s(&cl, "serial").is_null(0));
    // The batch's unclassified share: recorded time no classified window covers, by hand.
    let recorded: f64 = (0..rl.num_rows()).step_by(2).map(|k| f(&rl, "duration_s").value(k)).sum();
    let share = (recorded - classified_h * 3600.0) / recorded;
    for k in 0..3 {
        assert!(
            (f(&cl, "unclassified_share").value(k) - share).abs() < 1e-9,
            "{}",
            f(&cl, "unclassified_share").value(k)
        );
        assert!(share > 11.0 / recorded - 1e-9);
    }

    // Sequence-aware, by hand, for recordings whose windows all carry one label l: the label's
    // history is a 2 Hz sine of amplitude A = 200 + 50·l MPa, so the damage is
    // 2 Hz · classified_s cycles × 1/N(A) with N(A) = (A / 1000 MPa)^(1/-0.1) (sampled peak at
    // 100 Hz within 0.2 %, about 2 % in damage).
    let mut single = 0;
    for k in 0..rl.num_rows() {
        let id = s(&rl, "recording_id").value(k);
        let preds: Vec<&str> = (0..w.num_rows())
            .filter(|&j| s(&w, "recording_id").value(j) == id)
            .map(|j| s(&w, "predicted_label").value(j))
            .collect();
        let Some(first) = preds.first() else { continue };
        let Some(l) = VIBRATION_LABELS.iter().position(|v| v == first) else { continue };
        if preds.iter().any(|p| p != first) {
            continue;
        }
        single += 1;
        let a = 200e6 + 50e6 * l as f64;
        let expect = 2.0 * f(&rl, "classified_s").value(k) * (a / 1000e6).powf(10.0);
        let got = f(&rl, "sequence_damage").value(k);
        assert!((got / expect - 1.0).abs() < 0.05, "{id}: sequence damage {got} vs {expect} by hand");
    }
    assert!(single >= 2, "{single} single-label recordings");
    assert_eq!(s(&cl, "serial").value(1), "S-1");

    // A rerun is cached; a changed inventory reruns life alone.
    let again = run(&out, &st.post).unwrap();
    assert!(again.stages.iter().all(|s| s.status == StageStatus::Cached));
    let inv = std::fs::read_to_string(st.wd.join("inventory.toml"))
        .unwrap()
        .replace("prior_damage = 0.5", "prior_damage = 0.25");
    st.wd.write("inventory.toml", &inv);
    let again = run(&out, &st.post).unwrap();
    let ran: Vec<&str> =
        again.stages.iter().filter(|s| s.status == StageStatus::Ran).map(|s| s.stage.as_str()).collect();
    assert_eq!(ran, ["life"]);

    // Rebuilding the database in the training root (rates × 2) reruns life alone, and every
    // recording's damage doubles (damage is linear in the rates).
    let before: Vec<f64> = f(&table(&out, "recording_life"), "damage").values().to_vec();
    for d in ["damage_rates", "run_damage", "stress_history"] {
        std::fs::remove_dir_all(st.wd.join("train").join(d)).unwrap();
    }
    write_database(&st.wd.join("train"), 2.0);
    let again = run(&out, &st.post).unwrap();
    let ran: Vec<&str> =
        again.stages.iter().filter(|s| s.status == StageStatus::Ran).map(|s| s.stage.as_str()).collect();
    assert_eq!(ran, ["life"]);
    let after = table(&out, "recording_life");
    for (k, b) in before.iter().enumerate() {
        if f(&after, "damage").is_valid(k) {
            assert!((f(&after, "damage").value(k) - 2.0 * b).abs() <= 1e-12 * b.max(1e-30));
        }
    }
}

#[test]
fn one_and_two_threads_give_the_same_bytes_and_exit_code_1() {
    let st = setup();
    st.wd.write("post.toml", &st.post);
    let mut trees = Vec::new();
    for threads in ["1", "2"] {
        let out = format!("out{threads}");
        let o = st.wd.drilltwin(&["--threads", threads, "--out", &out, "run", "post.toml"]);
        // One recording cannot be classified: the run finishes with exit code 1.
        assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
        let mut t = Vec::new();
        for d in ["recording_windows", "recording_classification", "recording_life", "trip_life", "component_life"] {
            t.push((d, tree_bytes(&st.wd.join(&out).join(d))));
        }
        trees.push(t);
    }
    assert!(trees[0] == trees[1], "outputs differ between 1 and 2 threads");
}

#[test]
fn bad_inventory_and_config_errors_name_file_and_key() {
    let st = setup();
    let load = |text: &str| match ValidPipeline::from_source(
        TomlSource { file: "post.toml".into(), text: text.into() },
        &StageRegistry::builtin(),
    ) {
        Ok(_) => panic!("expected an error"),
        Err(e) => e.to_string(),
    };
    let inv = std::fs::read_to_string(st.wd.join("inventory.toml")).unwrap();
    st.wd.write("inventory.toml", &inv.replace("prior_damage = 0.5", "prior_damage = -0.5"));
    let e = load(&st.post);
    assert!(e.contains("inventory.toml") && e.contains("components[2].prior_damage"), "{e}");
    st.wd.write("inventory.toml", &inv.replace("prior_damage = 0.5", "prior_damge = 0.5"));
    let e = load(&st.post);
    assert!(e.contains("inventory.toml") && e.contains("prior_damge"), "{e}");
    st.wd.write("inventory.toml", &inv.replace("id = \"PM-2\"", "id = \"PM-1\""));
    let e = load(&st.post);
    assert!(e.contains("components[2].id") && e.contains("PM-1"), "{e}");
    // A location without damage rates: a runtime error naming the inventory key.
    st.wd
        .write("inventory.toml", &inv.replace("location = \"pipe_mid\"\nposition", "location = \"derrick\"\nposition"));
    let e = run(&st.wd.join("post"), &st.post).unwrap_err();
    assert!(e.contains("components[2].location") && e.contains("derrick"), "{e}");
    st.wd.write("inventory.toml", &inv);
    // A models root without models: the runner names the dataset and the root it looked in.
    let e = run(&st.wd.join("post"), &st.post.replace("models_from = \"", "models_from = \"/nonexistent")).unwrap_err();
    assert!(e.contains("`models`") && e.contains("/nonexistent"), "{e}");
    let e = load(&st.post.replace("samples = 500", "samples = 0"));
    assert!(e.contains("stages.life.samples"), "{e}");
}

#[test]
fn shipped_post_trip_pipeline_loads() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/pipelines/post_trip.toml")).unwrap();
    let p = ValidPipeline::from_source(TomlSource { file: "post_trip.toml".into(), text }, &StageRegistry::builtin())
        .unwrap();
    assert_eq!(p.stage_names(), ["ingest", "classify", "life"]);
    // Both shipped inventories parse and name locations of their location files.
    for (inv, locs) in [("lab_rig", "lab_rig"), ("field_string", "field_string")] {
        let root = env!("CARGO_MANIFEST_DIR");
        let i = drilltwin::stages::life::read_inventory(Path::new(&format!("{root}/datasets/inventory/{inv}.toml")))
            .unwrap();
        let set = drilltwin::stages::fatigue::LocationSet::from_path(Path::new(&format!(
            "{root}/datasets/locations/{locs}.toml"
        )))
        .unwrap();
        for c in &i.components {
            assert!(set.locations.contains_key(&c.location), "{inv}: {} at {}", c.id, c.location);
        }
    }
}

#[test]
fn shipped_post_trip_pipeline_loads_from_any_directory() {
    // Mapping and inventory are relative paths; from a directory without them they come
    // from the source checkout, so the run gets as far as the missing recordings directory.
    let wd = crate::util::Workdir::new();
    let p = concat!(env!("CARGO_MANIFEST_DIR"), "/pipelines/post_trip.toml");
    let o = wd.drilltwin(&["--out", "o", "run", p]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(!err.contains("inventory") && !err.contains("mapping"), "{err}");
    assert!(err.contains("recordings directory"), "{err}");
}

#[test]
fn scalers_without_the_window_contract_ask_to_rerun_features() {
    // Datasets written before the features stage recorded its window contract have no
    // `window_spec` in their manifests: classify must say so, naming the dataset, not guess.
    let st = setup();
    let manifest = st.wd.join("train/scalers/_manifest.json");
    let mut m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&manifest).unwrap()).unwrap();
    let spec = m.as_object_mut().unwrap().remove("window_spec").expect("features records the window contract");
    assert_eq!(spec["output_channels"][0], "motor_current_a");
    std::fs::write(&manifest, serde_json::to_string_pretty(&m).unwrap()).unwrap();
    let e = run(&st.wd.join("post"), &st.post).unwrap_err();
    assert!(e.contains("train/scalers") && e.contains("window_spec") && e.contains("rerun features"), "{e}");
}

/// An MCAP recording of label `l` with only the topics at `channels` (indices into [`TOPICS`]).
fn recording_of(l: usize, seed: u64, seconds: f64, channels: &[usize]) -> Vec<u8> {
    let cols = signal(l, seed, seconds);
    let step = (1e9 / FS_HZ) as u64;
    let chans: Vec<TestChannel> = channels
        .iter()
        .map(|&c| TestChannel {
            topic: TOPICS[c].into(),
            kind: "json",
            messages: cols[c]
                .iter()
                .enumerate()
                .map(|(k, v)| (T0_NS + seed * 1_000_000_000_000 + k as u64 * step, Payload::Json(*v)))
                .collect(),
        })
        .collect();
    write_mcap(&chans, Layout { comp: Comp::Zstd, summary: true, chunks: true })
}

#[test]
fn each_recording_is_classified_by_the_richest_channel_set_it_has() {
    // Three sets trained on the same windows, declared poorest first: classify still tries the
    // richest first. The recordings have all five channels, all but the torque, the speed only,
    // and the hook load only.
    let st = setup();
    let train = st.wd.join("train_sets");
    write_surface(&train, 3);
    let sets = r#"
channel_sets = [
  { name = "speed", channels = ["rotary_speed_rad_s"] },
  { name = "surface", channels = ["motor_current_a", "axial_accel_m_s2", "rotary_speed_rad_s", "hook_load_n", "surface_torque_nm"] },
  { name = "no_torque", channels = ["motor_current_a", "axial_accel_m_s2", "rotary_speed_rad_s", "hook_load_n"] },
]
[stages.train.model]"#;
    run(&train, &TRAIN.replace("[stages.train.model]", sets)).unwrap();
    let models = table(&train, "models");
    let mut per_set: BTreeMap<&str, i64> = BTreeMap::new();
    for k in 0..models.num_rows() {
        per_set.insert(s(&models, "channel_set").value(k), i(&models, "n_features").value(k));
    }
    assert_eq!(per_set, BTreeMap::from([("no_torque", 4), ("speed", 1), ("surface", 5)]));

    let rec = st.wd.join("rec_sets");
    let put = |name: &str, bytes: Vec<u8>| {
        std::fs::create_dir_all(rec.join("T1")).unwrap();
        std::fs::write(rec.join("T1").join(name), bytes).unwrap();
    };
    put("full.mcap", recording_of(1, 3001, 10.0, &[0, 1, 2, 3, 4]));
    put("no_torque.mcap", recording_of(2, 3002, 10.0, &[0, 1, 2, 3]));
    put("speed_only.mcap", recording_of(3, 3003, 10.0, &[2]));
    put("hook_only.mcap", recording_of(0, 3004, 10.0, &[3]));
    let d = st.wd.path().display().to_string();
    let post = format!(
        "[pipeline]\nname = \"sets\"\nseed = 3\n[stages.ingest]\nrecordings = \"{}\"\nmapping = \"{d}/mapping.toml\"\n\
         [stages.classify]\nmodels_from = \"{}\"\n",
        rec.display(),
        train.display()
    );
    let out = st.wd.join("post_sets");
    let summary = run(&out, &post).unwrap();
    assert_eq!(summary.stages[1].failed_items, 1, "only the hook-load-only recording fits no set");
    assert_eq!(summary.stages[1].notes, ["recordings per channel set: surface 1, no_torque 1, speed 1"]);
    let cls = table(&out, "recording_classification");
    let by_stem: BTreeMap<String, usize> = (0..cls.num_rows())
        .map(|k| (Path::new(s(&cls, "path").value(k)).file_stem().unwrap().to_string_lossy().to_string(), k))
        .collect();
    let set_of = |stem: &str| {
        let k = by_stem[stem];
        let c = s(&cls, "channel_set");
        (s(&cls, "status").value(k).to_string(), c.is_valid(k).then(|| c.value(k).to_string()))
    };
    assert_eq!(set_of("full"), ("ok".into(), Some("surface".into())));
    assert_eq!(set_of("no_torque"), ("ok".into(), Some("no_torque".into())));
    assert_eq!(set_of("speed_only"), ("ok".into(), Some("speed".into())));
    assert_eq!(set_of("hook_only"), ("failed".into(), None));
    let e = s(&cls, "error").value(by_stem["hook_only"]);
    for want in [
        "set `surface` misses `motor_current_a`, `axial_accel_m_s2`, `rotary_speed_rad_s`, `surface_torque_nm`",
        "set `no_torque` misses `motor_current_a`, `axial_accel_m_s2`, `rotary_speed_rad_s`",
        "set `speed` misses `rotary_speed_rad_s`",
    ] {
        assert!(e.contains(want), "{e}");
    }
    // 10 s, 2 s windows, 1 s hop: (10 − 2) / 1 + 1 = 9 windows per classified recording, and
    // each window row names the set of its recording.
    let w = table(&out, "recording_windows");
    let ids: BTreeMap<&str, &str> = (0..cls.num_rows())
        .filter(|&k| s(&cls, "recording_id").is_valid(k))
        .map(|k| (s(&cls, "recording_id").value(k), s(&cls, "channel_set").value(k)))
        .collect();
    assert_eq!(w.num_rows(), 3 * 9);
    for k in 0..w.num_rows() {
        assert_eq!(s(&w, "channel_set").value(k), ids[s(&w, "recording_id").value(k)]);
    }
}

/// The operating-point database of the test: rate(l, loc) · (rpm/2900) · (WOB/1000)³ at the
/// nodes, the form of damage per hour when cycles scale with speed and stresses with WOB.
fn op_rate(l: usize, loc: &str, rpm: f64, wob: f64) -> f64 {
    rate(l, loc) * (rpm / 2900.0) * (wob / 1000.0).powi(3)
}

/// The buoyed string weight the test's database records (N): WOB = this - hook load.
const BUOYED_N: f64 = 1400.0;

/// `operating_point_rates` with two runs per node (0.8 and 1.2 × the node's rate) on
/// rpm {2800, 2900, 3000} × WOB {900, 1000, 1100} at one depth, for the first `LABELS` labels.
fn write_op_database(out: &Path) {
    use arrow_array::BooleanArray;
    let f64f = |n: &str| plain_field(n, DataType::Float64, "x");
    let schema = Arc::new(Schema::new(vec![
        plain_field("label", DataType::Utf8, "x"),
        plain_field("location", DataType::Utf8, "x"),
        f64f("rpm"),
        f64f("wob_n"),
        f64f("depth_m"),
        f64f("buoyed_weight_n"),
        plain_field("label_agrees", DataType::Boolean, "x"),
        f64f("damage_per_h"),
    ]));
    let mut rows: Vec<(String, &str, f64, f64, f64)> = Vec::new();
    for (l, label) in VIBRATION_LABELS.iter().enumerate().take(LABELS) {
        for loc in LOCATIONS {
            for rpm in [2800.0, 2900.0, 3000.0] {
                for wob in [900.0, 1000.0, 1100.0] {
                    for k in [0.8, 1.2] {
                        rows.push((label.to_string(), loc, rpm, wob, k * op_rate(l, loc, rpm, wob)));
                    }
                }
            }
        }
    }
    let n = rows.len();
    let cols: Vec<ArrayRef> = vec![
        Arc::new(StringArray::from(rows.iter().map(|r| r.0.clone()).collect::<Vec<_>>())),
        Arc::new(StringArray::from(rows.iter().map(|r| r.1).collect::<Vec<_>>())),
        Arc::new(Float64Array::from(rows.iter().map(|r| r.2).collect::<Vec<_>>())),
        Arc::new(Float64Array::from(rows.iter().map(|r| r.3).collect::<Vec<_>>())),
        Arc::new(Float64Array::from(vec![1000.0; n])),
        Arc::new(Float64Array::from(vec![BUOYED_N; n])),
        Arc::new(BooleanArray::from(vec![true; n])),
        Arc::new(Float64Array::from(rows.iter().map(|r| r.4).collect::<Vec<_>>())),
    ];
    let prov = Provenance::new("rate_database", serde_json::json!({}), vec![]);
    let mut w = DatasetWriter::create(out, "operating_point_rates", schema.clone(), &[], prov).unwrap();
    w.write(&[], &RecordBatch::try_new(schema, cols).unwrap()).unwrap();
    w.commit().unwrap();
}

#[test]
fn life_looks_rates_up_at_each_windows_operating_point() {
    let st = setup();
    write_op_database(&st.wd.join("train"));
    let post = st.post.replace("sequence_aware = true", "sequence_aware = false\nuse_posterior = false")
        + "[stages.life.operating_point]\n";
    let out = st.wd.join("post");
    run(&out, &post).unwrap();

    // The window means against the raw signal: T1's recordings are sampled on the grid itself.
    let label_of = stems(&out);
    let w = table(&out, "recording_windows");
    let raw = signal(2, 1002, 30.0); // T1/stick_slip_low.mcap: label 2, seed 1002
    let mut checked = 0;
    for k in 0..w.num_rows() {
        if label_of[s(&w, "recording_id").value(k)] != VIBRATION_LABELS[2] {
            continue;
        }
        let (a, b) = (f(&w, "t_start_s").value(k), f(&w, "t_end_s").value(k));
        let idx: Vec<usize> =
            (0..raw[2].len()).filter(|&j| (a - 1e-9..b - 1e-9).contains(&(j as f64 / FS_HZ))).collect();
        let mean = |c: usize| idx.iter().map(|&j| raw[c][j]).sum::<f64>() / idx.len() as f64;
        assert_eq!(idx.len(), 40, "a 2 s window at 20 Hz");
        assert!(
            (f(&w, "rotary_speed_mean_rad_s").value(k) - mean(2)).abs() < 1e-9,
            "{a} {b} {} vs {}",
            f(&w, "rotary_speed_mean_rad_s").value(k),
            mean(2)
        );
        assert!((f(&w, "hook_load_mean_n").value(k) - mean(3)).abs() < 1e-9);
        checked += 1;
    }
    assert_eq!(checked, 29);

    // Damage by hand: Σ weight/3600 · rate(predicted label, location, rpm_w, W_b − hook load_w),
    // the power law evaluated directly (the interpolation reproduces it exactly).
    let mut hand: BTreeMap<(String, &str), f64> = BTreeMap::new();
    for k in 0..w.num_rows() {
        let id = s(&w, "recording_id").value(k).to_string();
        let l = VIBRATION_LABELS.iter().position(|x| *x == s(&w, "predicted_label").value(k));
        let rpm = f(&w, "rotary_speed_mean_rad_s").value(k) * 60.0 / std::f64::consts::TAU;
        let wob = BUOYED_N - f(&w, "hook_load_mean_n").value(k);
        for loc in LOCATIONS {
            // Unknown windows: the conservative rate, the largest of the labels at this point.
            let r = match l {
                Some(l) => op_rate(l, loc, rpm, wob),
                None => (0..LABELS).map(|l| op_rate(l, loc, rpm, wob)).fold(0.0, f64::max),
            };
            *hand.entry((id.clone(), loc)).or_default() += f(&w, "weight_s").value(k) / 3600.0 * r;
        }
    }
    let life = table(&out, "recording_life");
    let mut compared = 0;
    for k in 0..life.num_rows() {
        let key = (s(&life, "recording_id").value(k).to_string(), s(&life, "location").value(k));
        if let Some(h) = hand.get(&(key.0.clone(), key.1)) {
            let got = f(&life, "damage").value(k);
            assert!((got / h - 1.0).abs() < 1e-9, "{key:?}: {got} vs {h}");
            assert_eq!(i(&life, "windows_unrated").value(k), 0);
            compared += 1;
        }
    }
    assert!(compared >= 2 * 5, "{compared}");

    // A depth the database does not have: every window is refused, no damage is claimed, and
    // the run says so (exit code 1); with `nearest` the same windows are rated and counted.
    let deeper = post.clone() + "depth_m = 2500.0\n";
    let out2 = st.wd.join("post_deeper");
    let summary = run(&out2, &deeper).unwrap();
    let life_stage = summary.stages.iter().find(|s| s.stage == "life").unwrap();
    assert!(life_stage.failed_items > 0);
    assert!(
        life_stage.notes.iter().any(|n| n.contains("depth_m = 2500 outside the database's 1000..1000")),
        "{:?}",
        life_stage.notes
    );
    let life = table(&out2, "recording_life");
    assert_eq!(life.column_by_name("damage").unwrap().null_count(), life.num_rows());
    let comp = table(&out2, "component_life");
    assert_eq!(comp.column_by_name("remaining_life_h").unwrap().null_count(), comp.num_rows());
    assert!(i(&comp, "windows_unrated").value(0) > 0);
    let nearest = post.clone() + "depth_m = 2500.0\noutside = \"nearest\"\n";
    let out3 = st.wd.join("post_nearest");
    run(&out3, &nearest).unwrap();
    let comp3 = table(&out3, "component_life");
    assert_eq!(i(&comp3, "windows_clamped").value(0), i(&comp, "windows_unrated").value(0));
    assert_eq!(i(&comp3, "windows_unrated").value(0), 0);
    assert_eq!(comp3.column_by_name("remaining_life_h").unwrap().null_count(), 0);

    // Each recording's own depth, from its metadata (mapping [depth]): T1's normal drilling at
    // the database's 1000 m is rated as before, its whirl at 1500 m is outside the database.
    let put = |rel: &str, bytes: &[u8]| std::fs::write(st.wd.join(rel), bytes).unwrap();
    put("rec/T1/normal.mcap", &recording_at(0, 1000, 30.0, 0..0, 5, Some("1000")));
    put("rec/T1/stick_slip_low.mcap", &recording_at(2, 1002, 30.0, 0..0, 5, Some("1500.0")));
    let mapping = std::fs::read_to_string(st.wd.join("mapping.toml")).unwrap();
    st.wd.write("mapping.toml", &format!("{mapping}\n[depth]\nrecord = \"well\"\nkey = \"md_m\"\n"));
    let out4 = st.wd.join("post_depth");
    let summary = run(&out4, &post).unwrap();
    let recs4 = table(&out4, "recordings");
    let life4 = table(&out4, "recording_life");
    let stems4 = stems(&out4);
    let mut seen = 0;
    for k in 0..life4.num_rows() {
        let id = s(&life4, "recording_id").value(k);
        let row = (0..recs4.num_rows()).find(|&r| s(&recs4, "recording_id").value(r) == id).unwrap();
        let depth = f(&recs4, "depth_m");
        match stems4[id].as_str() {
            "normal" => {
                assert_eq!(depth.value(row), 1000.0);
                // The file changed (its metadata), so its id did; its windows did not.
                let old_id = label_of.iter().find(|(_, stem)| *stem == "normal").unwrap().0;
                let h = hand[&(old_id.clone(), s(&life4, "location").value(k))];
                assert!((f(&life4, "damage").value(k) / h - 1.0).abs() < 1e-9);
                seen += 1;
            }
            "stick_slip_low" => {
                assert_eq!(depth.value(row), 1500.0);
                assert!(life4.column_by_name("damage").unwrap().is_null(k));
                assert_eq!(i(&life4, "windows_unrated").value(k), 29);
                seen += 1;
            }
            _ => assert!(depth.is_null(row), "no depth record: null, not a number"),
        }
    }
    assert_eq!(seen, 2 * LOCATIONS.len());
    let notes = &summary.stages.iter().find(|s| s.stage == "life").unwrap().notes;
    assert!(notes.iter().any(|n| n.contains("depth_m = 1500 outside")), "{notes:?}");
}
