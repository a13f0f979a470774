//! Executes a [`ValidPipeline`]: dependency order, caching, provenance, summary.

use std::fmt;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use super::PipelineError;
use super::spec::ValidPipeline;
use super::stage::{StageContext, StageError, StageInput, input_ref};
use crate::dataset::{DatasetError, Manifest, Provenance, Shard};

/// How to run a pipeline.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Output root (`out/` by default).
    pub out: PathBuf,
    /// Rerun every stage even when cached.
    pub force: bool,
    /// Rerun this stage and everything downstream of it.
    pub from: Option<String>,
    /// Run only this stage and what it needs upstream (the stage subcommands).
    pub only: Option<String>,
    /// Run as shard `i/n`: only the shardable stages run, each on its share of
    /// the items; the others are skipped (docs/scale.md).
    pub shard: Option<Shard>,
}

impl RunOptions {
    /// Default options writing to `out`.
    pub fn new(out: impl Into<PathBuf>) -> Self {
        RunOptions { out: out.into(), force: false, from: None, only: None, shard: None }
    }
}

/// Whether a stage ran or was skipped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StageStatus {
    /// The stage ran and wrote its datasets.
    Ran,
    /// Config and input hashes matched the existing manifests.
    Cached,
}

/// One line of the run summary.
#[derive(Debug, Clone)]
pub struct StageReport {
    /// Stage name.
    pub stage: String,
    /// Ran or cached.
    pub status: StageStatus,
    /// Rows in the stage's output datasets.
    pub rows: u64,
    /// Output datasets.
    pub datasets: Vec<String>,
    /// Wall time spent on the stage (checking the cache included).
    pub wall: Duration,
    /// Items the stage could not process while it still finished (e.g. bad
    /// recordings); 0 for a cached stage.
    pub failed_items: u64,
    /// What the stage noted about its run ([`StageContext::note`]), e.g. items reused from
    /// its previous outputs; empty for a cached stage.
    pub notes: Vec<String>,
}

/// What a run did.
#[derive(Debug, Clone)]
pub struct RunSummary {
    /// Pipeline name.
    pub pipeline: String,
    /// Stages in execution order.
    pub stages: Vec<StageReport>,
    /// Total wall time.
    pub wall: Duration,
    /// The shard this run processed (`--shard`), if any.
    pub shard: Option<Shard>,
    /// Stages of the pipeline a shard run left out: not shardable, or reading
    /// a dataset that only a complete run has. They run after the merge.
    pub skipped: Vec<String>,
}

/// File under the output root that holds the last run's summary as JSON
/// ([`RunSummary::to_json`]), so that the run report can say which stages ran
/// or were cached. Leading `_`: dataset readers skip it.
pub const RUN_RECORD_FILE: &str = "_run.json";

impl RunSummary {
    /// Failed items over all stages (the CLI exits with 1 when > 0).
    pub fn failed_items(&self) -> u64 {
        self.stages.iter().map(|s| s.failed_items).sum()
    }

    /// The summary as written to [`RUN_RECORD_FILE`]: pipeline, `shard` (`i/n` or
    /// null), `skipped` (stages a shard run left out), `finished_at`
    /// (RFC 3339 UTC), `wall_s`, `labels` (the vibration labels in canonical order, for
    /// readers that sort by label: the notebooks, the report), and per stage `stage`,
    /// `status` (`ran` or `cached`), `rows`, `datasets`, `wall_s`, `failed_items`, `notes`.
    pub fn to_json(&self) -> serde_json::Value {
        let stages: Vec<serde_json::Value> = self
            .stages
            .iter()
            .map(|s| {
                serde_json::json!({
                    "stage": s.stage,
                    "status": s.status.as_str(),
                    "rows": s.rows,
                    "datasets": s.datasets,
                    "wall_s": s.wall.as_secs_f64(),
                    "failed_items": s.failed_items,
                    "notes": s.notes,
                })
            })
            .collect();
        serde_json::json!({
            "pipeline": self.pipeline,
            "shard": self.shard.map(|s| s.to_string()),
            "skipped": self.skipped,
            "finished_at": humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string(),
            "wall_s": self.wall.as_secs_f64(),
            "labels": crate::scenario::Label::ALL.map(crate::scenario::Label::as_str),
            "stages": stages,
        })
    }
}

impl StageStatus {
    /// `ran` or `cached`, as printed and recorded.
    pub fn as_str(self) -> &'static str {
        match self {
            StageStatus::Ran => "ran",
            StageStatus::Cached => "cached",
        }
    }
}

impl fmt::Display for RunSummary {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        match self.shard {
            Some(shard) => writeln!(f, "pipeline `{}`, shard {shard}", self.pipeline)?,
            None => writeln!(f, "pipeline `{}`", self.pipeline)?,
        }
        writeln!(f, "{:<16} {:<7} {:>12} {:>9}  datasets", "stage", "status", "rows", "wall_s")?;
        for s in &self.stages {
            let status = s.status.as_str();
            writeln!(
                f,
                "{:<16} {:<7} {:>12} {:>9.2}  {}",
                s.stage,
                status,
                s.rows,
                s.wall.as_secs_f64(),
                s.datasets.join(", ")
            )?;
        }
        let ran = self.stages.iter().filter(|s| s.status == StageStatus::Ran).count();
        write!(
            f,
            "{} stages: {} ran, {} cached; {} rows written; {:.2} s",
            self.stages.len(),
            ran,
            self.stages.len() - ran,
            self.stages.iter().filter(|s| s.status == StageStatus::Ran).map(|s| s.rows).sum::<u64>(),
            self.wall.as_secs_f64()
        )?;
        if !self.skipped.is_empty() {
            write!(f, "\nnot run in a shard (run them after `drilltwin merge`): {}", self.skipped.join(", "))?;
        }
        for s in &self.stages {
            for n in &s.notes {
                write!(f, "\nstage `{}`: {n}", s.stage)?;
            }
        }
        for s in self.stages.iter().filter(|s| s.failed_items > 0) {
            write!(f, "\nstage `{}`: {} items failed (see its datasets)", s.stage, s.failed_items)?;
        }
        Ok(())
    }
}

/// Holds `<out>/.lock` for the duration of a run, so two processes never
/// write the same output root at once.
pub struct OutputLock {
    _file: File,
}

impl OutputLock {
    /// Takes the lock or fails at once with [`DatasetError::Locked`].
    pub fn acquire(out: &Path) -> Result<OutputLock, DatasetError> {
        std::fs::create_dir_all(out).map_err(DatasetError::io(out))?;
        let path = out.join(".lock");
        let file =
            File::options().create(true).truncate(false).write(true).open(&path).map_err(DatasetError::io(&path))?;
        match file.try_lock() {
            Ok(()) => Ok(OutputLock { _file: file }),
            Err(std::fs::TryLockError::WouldBlock) => Err(DatasetError::Locked { path }),
            Err(std::fs::TryLockError::Error(e)) => Err(DatasetError::Io { path, source: e }),
        }
    }
}

/// Runs the pipeline's stages in order, skipping cached ones.
pub fn run(pipeline: &ValidPipeline, opts: &RunOptions) -> Result<RunSummary, PipelineError> {
    let started = Instant::now();
    let _lock = OutputLock::acquire(&opts.out)?;
    let mut forced = vec![opts.force; pipeline.stages.len()];
    if let Some(from) = &opts.from {
        let i = pipeline
            .stages
            .iter()
            .position(|s| s.name() == from)
            .ok_or_else(|| PipelineError::UnknownFrom { stage: from.clone(), known: pipeline.stage_names() })?;
        for j in pipeline.downstream_of(i) {
            forced[j] = true;
        }
    }
    let selected: Vec<usize> = match &opts.only {
        Some(only) => {
            let i = pipeline
                .stages
                .iter()
                .position(|s| s.name() == only)
                .ok_or_else(|| PipelineError::UnknownFrom { stage: only.clone(), known: pipeline.stage_names() })?;
            pipeline.upstream_of(i)
        }
        None => (0..pipeline.stages.len()).collect(),
    };
    let mut skipped = Vec::new();
    let selected = match opts.shard {
        None => selected,
        Some(shard) => {
            let in_shard = shard_stages(pipeline);
            let (run, skip): (Vec<usize>, Vec<usize>) = selected.into_iter().partition(|&i| in_shard[i]);
            if run.is_empty() {
                return Err(PipelineError::NothingToShard { shard, stages: pipeline.stage_names() });
            }
            skipped = skip.into_iter().map(|i| pipeline.stages[i].name().to_string()).collect();
            run
        }
    };
    let mut reports = Vec::new();
    for (i, stage) in pipeline.stages.iter().enumerate() {
        if !selected.contains(&i) {
            continue;
        }
        let t0 = Instant::now();
        let name = stage.name().to_string();
        let mut inputs = Vec::new();
        for input in stage.inputs() {
            match input_ref(&opts.out, &input)? {
                Some(r) => inputs.push(r),
                None => {
                    let (dataset, out) = match input {
                        StageInput::Dataset(d) => (d, opts.out.clone()),
                        StageInput::External { root, dataset } => (dataset, root),
                        StageInput::File(_) | StageInput::Files { .. } => unreachable!("files always hash or error"),
                    };
                    return Err(PipelineError::MissingInput { stage: name, dataset, out });
                }
            }
        }
        let provenance = Provenance::new(&name, stage.config(), inputs).with_shard(opts.shard);
        let outputs = stage.outputs();
        let cached = if forced[i] { None } else { cached_outputs(&opts.out, &outputs, &provenance)? };
        let (status, manifests, failed_items, notes) = match cached {
            Some(manifests) => {
                tracing::info!(stage = %name, "cached");
                // The outputs' own record: a cached rerun over failed items fails like the first run.
                let failed_items = manifests.iter().map(|m| m.failed_items).max().unwrap_or(0);
                (StageStatus::Cached, manifests, failed_items, Vec::new())
            }
            None => {
                tracing::info!(stage = %name, "running");
                let mut ctx = StageContext::new(&opts.out, provenance, outputs.clone());
                stage
                    .run(&mut ctx)
                    .map_err(|source| PipelineError::Stage { stage: name.clone(), source: Box::new(source) })?;
                let notes = ctx.take_notes();
                let (manifests, failed_items) = ctx.finish();
                if let Some(m) = manifests.iter().find(|m| m.failed_items != failed_items) {
                    return Err(PipelineError::Stage {
                        stage: name.clone(),
                        source: Box::new(StageError::Contract {
                            stage: name.clone(),
                            reason: format!(
                                "{failed_items} failed items recorded after `{}` was committed with {}",
                                m.dataset, m.failed_items
                            ),
                        }),
                    });
                }
                for o in &outputs {
                    if !manifests.iter().any(|m| &m.dataset == o) {
                        return Err(PipelineError::MissingOutput { stage: name, dataset: o.clone() });
                    }
                }
                (StageStatus::Ran, manifests, failed_items, notes)
            }
        };
        let report = StageReport {
            stage: name,
            status,
            rows: manifests.iter().map(|m| m.rows).sum(),
            datasets: outputs,
            wall: t0.elapsed(),
            failed_items,
            notes,
        };
        tracing::info!(stage = %report.stage, rows = report.rows, wall_s = report.wall.as_secs_f64(), "done");
        reports.push(report);
    }
    let summary = RunSummary {
        pipeline: pipeline.meta.name.clone(),
        stages: reports,
        wall: started.elapsed(),
        shard: opts.shard,
        skipped,
    };
    write_run_record(&opts.out, &summary)?;
    Ok(summary)
}

/// Which stages a shard run executes: the shardable ones whose dataset inputs
/// (of this output root) all come from stages that run in the shard too. A
/// stage reading e.g. `models` from a non-shardable `train` would see no
/// models in a shard root, so it waits for the merge like `train` itself.
fn shard_stages(pipeline: &ValidPipeline) -> Vec<bool> {
    let mut runs = vec![false; pipeline.stages.len()];
    for (i, stage) in pipeline.stages.iter().enumerate() {
        // Stages are in dependency order, so every producer was decided already.
        runs[i] = stage.shardable()
            && stage.inputs().iter().all(|input| match input {
                StageInput::Dataset(d) => (0..i).any(|j| runs[j] && pipeline.stages[j].outputs().contains(d)),
                StageInput::File(_) | StageInput::Files { .. } | StageInput::External { .. } => true,
            });
    }
    runs
}

/// Writes [`RUN_RECORD_FILE`] atomically (temp file + rename) while the lock is held.
fn write_run_record(out: &Path, summary: &RunSummary) -> Result<(), PipelineError> {
    let path = out.join(RUN_RECORD_FILE);
    let tmp = out.join(format!(".{RUN_RECORD_FILE}.tmp-{}", std::process::id()));
    let text = serde_json::to_string_pretty(&summary.to_json()).expect("JSON values serialise") + "\n";
    std::fs::write(&tmp, text).map_err(DatasetError::io(&tmp))?;
    std::fs::rename(&tmp, &path).map_err(DatasetError::io(&path))?;
    Ok(())
}

/// The existing manifests of all outputs if every one matches this run's
/// stage, config hash and input hashes; `None` if anything must be rebuilt.
fn cached_outputs(
    out: &Path,
    outputs: &[String],
    provenance: &Provenance,
) -> Result<Option<Vec<Manifest>>, PipelineError> {
    let config_hash = provenance.config_hash();
    let mut manifests = Vec::new();
    for o in outputs {
        // A manifest we cannot parse is treated as absent: the stage rebuilds it.
        let Ok(Some(m)) = Manifest::read_optional(&out.join(o)) else {
            return Ok(None);
        };
        if m.stage != provenance.stage || m.config_hash != config_hash || m.inputs != provenance.inputs {
            return Ok(None);
        }
        manifests.push(m);
    }
    Ok(Some(manifests))
}
