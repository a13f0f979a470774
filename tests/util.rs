//! Shared helpers: temp work dirs, the real binary, and two trivial
//! test-only stages (`count` → `numbers`, `sum` → `totals`) that exercise the
//! runner before real stages exist. They are registered only here, never in
//! the shipped CLI.

use arrow_array::{Int64Array, RecordBatch};
use arrow_schema::{DataType, Schema};
use drilltwin::dataset::units::{plain_field, si_field};
use drilltwin::pipeline::{PipelineError, Stage, StageContext, StageError, StageInput, StageRegistry, StageSpec};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::Arc;

/// A temporary working directory, removed on drop.
pub struct Workdir {
    pub dir: tempfile::TempDir,
}

impl Workdir {
    pub fn new() -> Self {
        Workdir { dir: tempfile::tempdir().expect("tempdir") }
    }
    pub fn path(&self) -> &Path {
        self.dir.path()
    }
    pub fn join(&self, p: &str) -> PathBuf {
        self.dir.path().join(p)
    }
    pub fn write(&self, name: &str, text: &str) -> PathBuf {
        let p = self.join(name);
        if let Some(parent) = p.parent() {
            std::fs::create_dir_all(parent).unwrap();
        }
        std::fs::write(&p, text).unwrap();
        p
    }
    /// Runs the real `drilltwin` binary in this directory.
    pub fn drilltwin(&self, args: &[&str]) -> Output {
        Command::new(env!("CARGO_BIN_EXE_drilltwin"))
            .args(args)
            .current_dir(self.path())
            .output()
            .expect("run drilltwin")
    }
}

/// Every file under `dir` (relative path → bytes), manifests and the run record
/// `_run.json` excluded (they hold timestamps and wall times).
pub fn tree_bytes(dir: &Path) -> Vec<(String, Vec<u8>)> {
    fn walk(root: &Path, dir: &Path, out: &mut Vec<(String, Vec<u8>)>) {
        for e in std::fs::read_dir(dir).unwrap().flatten() {
            let p = e.path();
            let name = e.file_name().to_string_lossy().to_string();
            if p.is_dir() {
                walk(root, &p, out);
            } else if name != "_manifest.json" && name != ".lock" && name != "_run.json" {
                out.push((p.strip_prefix(root).unwrap().display().to_string(), std::fs::read(&p).unwrap()));
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out);
    out.sort();
    out
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CountParams {
    pub partitions: i64,
    pub rows: i64,
    #[serde(default)]
    pub offset: i64,
    /// Sleep per partition, to give a killer time to strike mid-write.
    #[serde(default)]
    pub sleep_ms: u64,
    /// Optional file input, to test that file hashes invalidate the cache.
    #[serde(default)]
    pub input_file: Option<PathBuf>,
}

pub struct CountStage(CountParams);

impl CountStage {
    fn factory(spec: &StageSpec) -> Result<Box<dyn Stage>, PipelineError> {
        let p: CountParams = spec.config()?;
        if p.partitions <= 0 {
            return Err(spec.problem(&["partitions"], format!("must be positive, got {}", p.partitions)));
        }
        if p.rows < 0 {
            return Err(spec.problem(&["rows"], format!("must not be negative, got {}", p.rows)));
        }
        Ok(Box::new(CountStage(p)))
    }
}

impl Stage for CountStage {
    fn name(&self) -> &str {
        "count"
    }
    fn inputs(&self) -> Vec<StageInput> {
        self.0.input_file.iter().map(|p| StageInput::File(p.clone())).collect()
    }
    fn outputs(&self) -> Vec<String> {
        vec!["numbers".into()]
    }
    fn config(&self) -> serde_json::Value {
        serde_json::to_value(&self.0).unwrap()
    }
    fn run(&self, ctx: &mut StageContext) -> Result<(), StageError> {
        let schema = Arc::new(Schema::new(vec![
            plain_field("i", DataType::Int64, "row index"),
            si_field("t_s", DataType::Int64, "time"),
        ]));
        let mut w = ctx.writer("numbers", schema.clone(), &["part"])?;
        for part in 0..self.0.partitions {
            let i: Vec<i64> = (0..self.0.rows).map(|r| r + self.0.offset).collect();
            let t: Vec<i64> = i.iter().map(|x| x * 10 + part).collect();
            let b = RecordBatch::try_new(
                schema.clone(),
                vec![Arc::new(Int64Array::from(i)), Arc::new(Int64Array::from(t))],
            )?;
            w.write(&[&part.to_string()], &b)?;
            std::thread::sleep(std::time::Duration::from_millis(self.0.sleep_ms));
        }
        ctx.commit(w)?;
        Ok(())
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SumParams {
    #[serde(default)]
    pub scale: i64,
}

pub struct SumStage(SumParams);

impl SumStage {
    fn factory(spec: &StageSpec) -> Result<Box<dyn Stage>, PipelineError> {
        Ok(Box::new(SumStage(spec.config()?)))
    }
}

impl Stage for SumStage {
    fn name(&self) -> &str {
        "sum"
    }
    fn inputs(&self) -> Vec<StageInput> {
        vec![StageInput::Dataset("numbers".into())]
    }
    fn outputs(&self) -> Vec<String> {
        vec!["totals".into()]
    }
    fn config(&self) -> serde_json::Value {
        serde_json::to_value(&self.0).unwrap()
    }
    fn run(&self, ctx: &mut StageContext) -> Result<(), StageError> {
        let table = ctx.open("numbers")?.read_table()?;
        let t = table.column_by_name("t_s").unwrap().as_any().downcast_ref::<Int64Array>().unwrap();
        let total: i64 = t.iter().flatten().sum::<i64>() * self.0.scale.max(1);
        let schema = Arc::new(Schema::new(vec![plain_field("total", DataType::Int64, "sum of t_s")]));
        let b = RecordBatch::try_new(schema.clone(), vec![Arc::new(Int64Array::from(vec![total]))])?;
        let mut w = ctx.writer("totals", schema, &[])?;
        w.write(&[], &b)?;
        ctx.commit(w)?;
        Ok(())
    }
}

/// A registry with only the test stages.
pub fn test_registry() -> StageRegistry {
    let mut r = StageRegistry::empty();
    r.register("count", CountStage::factory);
    r.register("sum", SumStage::factory);
    r
}
