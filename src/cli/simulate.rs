//! `drilltwin simulate`: the `simulate` stage of a pipeline file (default: the built-in quickstart).

use std::process::ExitCode;

use super::Global;
use super::stage::{PipelineArg, run_stage};

/// Arguments of `simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub pipeline: PipelineArg,
}

/// Runs the `simulate` stage with caching, printing the summary.
pub fn run(global: &Global, args: Args) -> anyhow::Result<ExitCode> {
    run_stage(global, args.pipeline.source()?, "simulate")
}
