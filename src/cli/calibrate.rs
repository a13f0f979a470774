//! `drilltwin calibrate`: runs the `calibrate` stage of a pipeline (and its upstream).

use std::process::ExitCode;

use super::Global;
use super::stage::{PipelineArg, run_stage};

/// Arguments of `calibrate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pipeline: PipelineArg,
}

/// Runs the stage.
pub fn run(global: &Global, args: Args) -> anyhow::Result<ExitCode> {
    run_stage(global, args.pipeline.source()?, "calibrate")
}
