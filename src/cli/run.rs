//! `drilltwin run [PIPELINE.toml]`.

use anyhow::Context;
use std::path::PathBuf;
use std::process::ExitCode;

use drilltwin::pipeline::{self, RunOptions, StageRegistry, ValidPipeline};

use super::Global;

/// Arguments of `run`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Pipeline file; without it the built-in quickstart runs.
    pub pipeline: Option<PathBuf>,
    /// Rerun this stage and everything downstream of it.
    #[arg(long)]
    pub from: Option<String>,
    /// Check the pipeline and print the stage order without running anything.
    #[arg(long)]
    pub dry_run: bool,
    /// Do not write the HTML run report `<out>/report/index.html` at the end.
    #[arg(long)]
    pub no_report: bool,
    /// Run as shard INDEX/COUNT (0-based, e.g. 0/4): only the shardable stages (simulate, ingest,
    /// classify with `models_from`) run, each on its share of the runs or recordings; combine the
    /// shard roots with `drilltwin merge` (docs/scale.md). Implies --no-report.
    #[arg(long, value_name = "INDEX/COUNT")]
    pub shard: Option<pipeline::Shard>,
}

/// Loads, checks and runs the pipeline, writes the run report, then prints the summary.
/// The report comes after the runner has recorded `_run.json`, so it shows this run's
/// ran/cached status; a report failure is an error (exit 2) even though the datasets are complete.
pub fn run(global: &Global, args: Args) -> anyhow::Result<ExitCode> {
    let registry = StageRegistry::builtin();
    let pipeline = match &args.pipeline {
        Some(path) => ValidPipeline::from_path(path, &registry)?,
        None => ValidPipeline::quickstart(&registry)?,
    };
    if args.dry_run {
        println!("pipeline `{}` ({}): {} stages", pipeline.meta.name, pipeline.source.file, pipeline.stages.len());
        for (i, s) in pipeline.stages.iter().enumerate() {
            println!("{:>3}. {:<14} reads {:?} writes {:?}", i + 1, s.name(), s.inputs(), s.outputs());
        }
        return Ok(ExitCode::SUCCESS);
    }
    let opts =
        RunOptions { out: global.out.clone(), force: global.force, from: args.from, only: None, shard: args.shard };
    let summary = pipeline::run(&pipeline, &opts).with_context(|| format!("pipeline {}", pipeline.source.file))?;
    if !global.quiet {
        println!("{summary}");
    }
    if !args.no_report && args.shard.is_none() {
        let path = drilltwin::report::write_report(&global.out).context("writing the run report")?;
        if !global.quiet {
            println!("report: {}", path.display());
        }
    }
    Ok(super::exit_code(&summary))
}
