//! Scale-out: shard assignment, shard runs and `drilltwin merge` (docs/scale.md).
//!
//! The merge must rebuild the datasets of a single-machine run exactly: same files, same bytes,
//! same content hashes and provenance, so that the pipeline run on the merged root finds the
//! sharded stages cached.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::{Float64Array, Int64Array, RecordBatch, StringArray};
use arrow_schema::{DataType, Schema};
use drilltwin::dataset::units::plain_field;
use drilltwin::dataset::{Dataset, DatasetError, DatasetWriter, Manifest, Provenance, Shard, WRITE_CHUNK_ROWS};
use drilltwin::pipeline::{self, RunOptions, StageRegistry, StageStatus, TomlSource, ValidPipeline};
use drilltwin::recordings::testing::{Comp, Layout, Payload, TestChannel, write_mcap};
use sha2::{Digest, Sha256};

use crate::util::{Workdir, tree_bytes};

#[test]
fn shard_assignment_is_a_partition_and_stable() {
    let keys: Vec<String> = (0..300).map(|i| format!("run-{i:04}")).collect();
    for count in 1..=5u32 {
        let mut sizes = vec![0usize; count as usize];
        for k in &keys {
            let owners: Vec<u32> = (0..count).filter(|&i| Shard::new(i, count).unwrap().contains(k)).collect();
            assert_eq!(owners.len(), 1, "{k} is in shards {owners:?} of {count}");
            sizes[owners[0] as usize] += 1;
            // Independent of the crate: the first 8 bytes of SHA-256, big-endian, modulo the count.
            let d = Sha256::digest(k.as_bytes());
            let head = u64::from_be_bytes(d[..8].try_into().unwrap());
            assert_eq!(owners[0] as u64, head % count as u64, "{k}");
        }
        // 300 keys: no shard is empty or holds nearly everything.
        assert!(sizes.iter().all(|&s| s > 300 / count as usize / 2), "{count} shards: {sizes:?}");
    }
    // Stable: the assignment of a key depends on the key only, not on the other keys.
    let before: Vec<u32> = keys.iter().map(|k| Shard::of(k, 4)).collect();
    let mut more = keys.clone();
    more.extend((0..100).map(|i| format!("new-{i}")));
    more.sort();
    for (k, b) in keys.iter().zip(&before) {
        assert_eq!(Shard::of(k, 4), *b, "{k} moved when other items were added");
        assert!(more.contains(k));
    }
}

#[test]
fn writer_bytes_depend_on_the_rows_only() {
    let n = 3 * WRITE_CHUNK_ROWS + 123;
    let schema = Arc::new(Schema::new(vec![
        plain_field("id", DataType::Utf8, "id"),
        plain_field("i", DataType::Int64, "index"),
        plain_field("x", DataType::Float64, "value"),
    ]));
    let all = RecordBatch::try_new(
        schema.clone(),
        vec![
            Arc::new(StringArray::from_iter_values((0..n).map(|i| format!("r{}", i / 1000)))),
            Arc::new(Int64Array::from_iter_values(0..n as i64)),
            Arc::new(Float64Array::from_iter_values((0..n).map(|i| (i as f64 * 0.37).sin()))),
        ],
    )
    .unwrap();
    let wd = Workdir::new();
    let mut hashes = BTreeSet::new();
    for (k, cuts) in
        [vec![n], vec![1, 999, 7000, 11_000, n - 19_000], vec![WRITE_CHUNK_ROWS - 1, 2, n]].into_iter().enumerate()
    {
        let root = wd.join(&format!("r{k}"));
        let mut w =
            DatasetWriter::create(&root, "d", schema.clone(), &[], Provenance::new("t", serde_json::json!({}), vec![]))
                .unwrap();
        let mut at = 0;
        for c in cuts {
            let len = c.min(n - at);
            w.write(&[], &all.slice(at, len)).unwrap();
            at += len;
        }
        assert_eq!(at, n);
        hashes.insert(w.commit().unwrap().content_hash);
    }
    assert_eq!(hashes.len(), 1, "the same rows in other batches gave other bytes");
}

#[test]
fn parallel_partition_writes_give_the_bytes_of_sequential_writes() {
    let n = 2 * WRITE_CHUNK_ROWS + 77;
    let schema = Arc::new(Schema::new(vec![
        plain_field("i", DataType::Int64, "index"),
        plain_field("x", DataType::Float64, "value"),
    ]));
    let batch = |seed: i64, len: usize| {
        RecordBatch::try_new(
            schema.clone(),
            vec![
                Arc::new(Int64Array::from_iter_values((0..len as i64).map(|i| i + seed))),
                Arc::new(Float64Array::from_iter_values((0..len).map(|i| ((i as i64 + seed) as f64 * 0.11).cos()))),
            ],
        )
        .unwrap()
    };
    // Partition p gets batches of uneven sizes; "b" is listed twice to check that both lists land in order.
    let plan: Vec<(&str, Vec<RecordBatch>)> = vec![
        ("a", vec![batch(0, n), batch(5, 10)]),
        ("b", vec![batch(1, 3), batch(2, WRITE_CHUNK_ROWS)]),
        ("c", vec![batch(3, 1)]),
        ("b", vec![batch(4, n)]),
    ];
    let wd = Workdir::new();
    let provenance = || Provenance::new("t", serde_json::json!({}), vec![]);
    let mut sequential = DatasetWriter::create(&wd.join("seq"), "d", schema.clone(), &["p"], provenance()).unwrap();
    for (p, batches) in &plan {
        for b in batches {
            sequential.write(&[p], b).unwrap();
        }
    }
    let expected = sequential.commit().unwrap();
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let root = wd.join(&format!("par{threads}"));
        let manifest = pool.install(|| {
            let mut w = DatasetWriter::create(&root, "d", schema.clone(), &["p"], provenance()).unwrap();
            let parts = plan.iter().map(|(p, b)| (vec![p.to_string()], b.clone().into_iter().map(Ok))).collect();
            w.write_partitions::<_, DatasetError>(parts).unwrap();
            w.commit().unwrap()
        });
        assert_eq!(manifest.content_hash, expected.content_hash, "{threads} threads");
        assert_eq!(manifest.files, expected.files);
    }
    assert_eq!(expected.rows as usize, 2 * n + 10 + 3 + WRITE_CHUNK_ROWS + 1);
}

const T0_NS: u64 = 1_700_000_000_000_000_000;

/// A 10 s recording at 10 Hz of the export mapping's motor current; `level` makes contents differ.
fn recording(level: f64) -> Vec<u8> {
    let chans = vec![TestChannel {
        topic: "/mc".into(),
        kind: "json",
        messages: (0..101u64).map(|k| (T0_NS + k * 100_000_000, Payload::Json(level + 0.1 * k as f64))).collect(),
    }];
    write_mcap(&chans, Layout { comp: Comp::Zstd, summary: true, chunks: true })
}

const MAPPING: &str = "[alignment]\nrate_hz = 10.0\ngap_factor = 3.0\nmethod = \"linear\"\n\n\
                       [[channels]]\nchannel = \"motor_current\"\ntopic = \"/mc\"\nfield = \"value\"\nunit = \"A\"\n";

/// Twelve recordings in two trips: one a byte copy of another (copies must share a shard, as
/// classify marks the later one a duplicate) and one corrupt (a failed item). Returns the
/// pipeline text of an ingest stage over them.
fn recordings(wd: &Workdir) -> String {
    for (i, trip) in ["T1", "T1", "T1", "T1", "T1", "T2", "T2", "T2", "T2", "T2"].iter().enumerate() {
        let p = wd.join(&format!("rec/{trip}/r{i}.mcap"));
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(&p, recording(i as f64)).unwrap();
    }
    std::fs::write(wd.join("rec/T2/copy_of_r0.mcap"), recording(0.0)).unwrap();
    std::fs::write(wd.join("rec/T2/corrupt.mcap"), &recording(9.0)[..200]).unwrap();
    wd.write("map.toml", MAPPING);
    format!(
        "[stages.ingest]\nrecordings = {:?}\nmapping = {:?}\n",
        wd.join("rec").display().to_string(),
        wd.join("map.toml").display().to_string(),
    )
}

fn data(rel: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets").join(rel).display().to_string()
}

/// A sweep of all ten lab-rig labels (one short run each) with fatigue after it, and the
/// recordings of [`recordings`].
fn batch(wd: &Workdir) -> String {
    format!(
        "[pipeline]\nname = \"scale\"\nseed = 3\n\n\
         [stages.simulate]\nstring = {:?}\nscenarios = {:?}\nruns_per_scenario = 1\nwarmup_s = 0.2\n\
         duration_s = 0.6\nsample_rate_hz = 200.0\nlocations = [\"bit_sub\", \"coupling\"]\n\n\
         [stages.fatigue]\nlocations = {:?}\n\n{}",
        data("strings/lab_rig.toml"),
        data("scenarios/lab_rig.toml"),
        data("locations/lab_rig.toml"),
        recordings(wd),
    )
}

fn run(text: &str, out: &Path, shard: Option<Shard>) -> pipeline::RunSummary {
    let p = ValidPipeline::from_source(
        TomlSource { file: "scale.toml".into(), text: text.into() },
        &StageRegistry::builtin(),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    pipeline::run(&p, &RunOptions { shard, ..RunOptions::new(out) }).unwrap_or_else(|e| panic!("{e}"))
}

fn manifest(root: &Path, d: &str) -> Manifest {
    Manifest::read(&root.join(d)).unwrap()
}

const SHARDED: [&str; 7] =
    ["runs", "surface", "loads", "downhole", "recordings", "recording_surface", "recording_gaps"];

#[test]
fn merge_of_two_shards_equals_the_single_run() {
    let wd = Workdir::new();
    let text = batch(&wd);
    let single = wd.join("single");
    let s = run(&text, &single, None);
    assert_eq!(s.failed_items(), 1, "the corrupt recording");

    let shards: Vec<PathBuf> = (0..2).map(|i| wd.join(&format!("shard{i}"))).collect();
    for (i, root) in shards.iter().enumerate() {
        let s = run(&text, root, Some(Shard::new(i as u32, 2).unwrap()));
        assert_eq!(s.stages.iter().map(|s| s.stage.as_str()).collect::<Vec<_>>(), ["ingest", "simulate"]);
        assert_eq!(s.skipped, ["fatigue"], "fatigue is not shardable");
        assert!(!root.join("stress_history").exists());
        for d in SHARDED {
            let m = manifest(root, d);
            assert_eq!(m.shard, Some(Shard::new(i as u32, 2).unwrap()), "{d}");
            assert_ne!(m.config_hash, manifest(&single, d).config_hash, "{d}: a shard is not the complete run");
        }
    }
    // Both shards hold a real share of the runs and of the recordings.
    for root in &shards {
        for d in ["runs", "recordings"] {
            let rows = manifest(root, d).rows;
            assert!(rows > 0 && rows < manifest(&single, d).rows, "{}: {d} has {rows} rows", root.display());
        }
    }
    // The copy of r0 is in r0's shard (same content, same shard).
    let ids = |root: &Path| -> BTreeSet<String> {
        let t = Dataset::open(&root.join("recordings")).unwrap().read_table().unwrap();
        let p = t.column_by_name("path").unwrap().as_any().downcast_ref::<StringArray>().unwrap();
        p.iter().flatten().map(|s| Path::new(s).file_name().unwrap().to_string_lossy().into_owned()).collect()
    };
    let with_r0 = shards.iter().find(|r| ids(r).contains("r0.mcap")).unwrap();
    assert!(ids(with_r0).contains("copy_of_r0.mcap"));

    let merged = wd.join("merged");
    let summary = pipeline::merge(&merged, &[shards[1].clone(), shards[0].clone()], drilltwin::stages::merge_order)
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(summary.datasets.len(), SHARDED.len());
    for d in SHARDED {
        let (a, b) = (manifest(&single, d), manifest(&merged, d));
        assert_eq!(b.shard, None);
        assert_eq!(
            Manifest { created_at: String::new(), ..a.clone() },
            Manifest { created_at: String::new(), ..b.clone() },
            "{d}: the merged manifest differs from the single run's"
        );
        assert_eq!(tree_bytes(&single.join(d)), tree_bytes(&merged.join(d)), "{d}: files differ");
    }
    // The failed recording survived the merge as the single run recorded it.
    let t = Dataset::open(&merged.join("recordings")).unwrap().read_table().unwrap();
    let st = t.column_by_name("status").unwrap().as_any().downcast_ref::<StringArray>().unwrap();
    assert_eq!(st.iter().filter(|s| *s == Some("failed")).count(), 1);

    // The pipeline on the merged root: the sharded stages are cached, fatigue runs, and its
    // outputs equal the single run's too.
    let s = run(&text, &merged, None);
    for st in &s.stages {
        let want = if st.stage == "fatigue" { StageStatus::Ran } else { StageStatus::Cached };
        assert_eq!(st.status, want, "stage {}", st.stage);
    }
    assert_eq!(tree_bytes(&single), tree_bytes(&merged));
}

#[test]
fn merge_refuses_overlapping_missing_and_foreign_shards() {
    let wd = Workdir::new();
    let text = format!("[pipeline]\nname = \"ingest_only\"\n\n{}", recordings(&wd));
    let roots: Vec<PathBuf> = (0..3).map(|i| wd.join(&format!("s{i}"))).collect();
    for (i, r) in roots.iter().enumerate() {
        run(&text, r, Some(Shard::new(i as u32, 3).unwrap()));
    }
    let merge = |rs: &[&PathBuf]| {
        let rs: Vec<PathBuf> = rs.iter().map(|r| r.to_path_buf()).collect();
        pipeline::merge(&wd.join("m"), &rs, drilltwin::stages::merge_order).unwrap_err().to_string()
    };
    let e = merge(&[&roots[0], &roots[0], &roots[1], &roots[2]]);
    assert!(e.contains("both shard 0/3") && e.contains("overlapping"), "{e}");
    let e = merge(&[&roots[0], &roots[2]]);
    assert!(e.contains("missing shard(s) 1/3"), "{e}");
    let e = pipeline::merge(&roots[1], &roots, drilltwin::stages::merge_order).unwrap_err().to_string();
    assert!(e.contains("is also a shard root"), "{e}");
    // A complete run's root is not a shard.
    run(&text, &wd.join("full"), None);
    let full = wd.join("full");
    let e = merge(&[&roots[0], &full]);
    assert!(e.contains("not a shard dataset"), "{e}");
    // Shards of another split.
    run(&text, &wd.join("other"), Some(Shard::new(1, 2).unwrap()));
    let other = wd.join("other");
    let e = merge(&[&roots[0], &other, &roots[2]]);
    assert!(e.contains("different shard counts"), "{e}");
    // A shard of another configuration.
    let changed = text.replace("[stages.ingest]\n", "[stages.ingest]\ntrip_id = \"file_stem\"\n");
    run(&changed, &wd.join("changed"), Some(Shard::new(1, 3).unwrap()));
    let changed_root = wd.join("changed");
    let e = merge(&[&roots[0], &changed_root, &roots[2]]);
    assert!(e.contains("differ in configuration"), "{e}");
    assert!(!wd.join("m/recordings").exists(), "nothing is written when the shards do not fit");
}

#[test]
fn a_pipeline_without_shardable_stages_refuses_to_shard() {
    let wd = Workdir::new();
    let text =
        format!("[pipeline]\nname = \"t\"\n\n[stages.fatigue]\nlocations = {:?}\n", data("locations/lab_rig.toml"));
    let p = ValidPipeline::from_source(TomlSource { file: "t.toml".into(), text }, &StageRegistry::builtin()).unwrap();
    let e = pipeline::run(&p, &RunOptions { shard: Some(Shard::new(0, 2).unwrap()), ..RunOptions::new(wd.join("o")) })
        .unwrap_err()
        .to_string();
    assert!(e.contains("no stage of this pipeline can run in a shard"), "{e}");
}

#[test]
fn cli_shard_flag_is_checked() {
    let wd = Workdir::new();
    let out = wd.drilltwin(&["run", "--shard", "2/2", "--dry-run"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("out of range"), "{err}");
}
