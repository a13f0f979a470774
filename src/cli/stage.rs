//! Shared by the stage subcommands (`drilltwin simulate`, `drilltwin fatigue`,
//! ...): each runs its stage of a pipeline file (default: the built-in
//! quickstart), together with whatever it needs upstream, with caching.

use anyhow::Context;
use std::path::PathBuf;
use std::process::ExitCode;

use drilltwin::pipeline::{self, RunOptions, StageRegistry, TomlSource, ValidPipeline};

use super::Global;

/// The pipeline a stage subcommand takes its configuration from.
#[derive(Debug, clap::Args)]
pub struct PipelineArg {
    /// Pipeline file holding the stage's `[stages.<name>]` table (default: built-in quickstart).
    #[arg(long)]
    pub pipeline: Option<PathBuf>,
}

impl PipelineArg {
    /// Loads the pipeline text (file or built-in quickstart).
    pub fn source(&self) -> anyhow::Result<TomlSource> {
        match &self.pipeline {
            Some(p) => Ok(TomlSource {
                file: p.display().to_string(),
                text: std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
            }),
            None => Ok(drilltwin::pipeline::quickstart_source()),
        }
    }
}

/// Runs stage `name` of `source` (and its upstream), printing the summary.
pub fn run_stage(global: &Global, source: TomlSource, name: &str) -> anyhow::Result<ExitCode> {
    let pipeline = ValidPipeline::from_source(source, &StageRegistry::builtin())?;
    let opts = RunOptions {
        out: global.out.clone(),
        force: global.force,
        from: None,
        only: Some(name.to_string()),
        shard: None,
    };
    let summary =
        pipeline::run(&pipeline, &opts).with_context(|| format!("stage `{name}` of {}", pipeline.source.file))?;
    if !global.quiet {
        println!("{summary}");
    }
    Ok(super::exit_code(&summary))
}
