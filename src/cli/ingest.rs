//! `drilltwin ingest [DIR] [--mapping FILE] [--pipeline FILE]`.
//!
//! With DIR and `--mapping` the stage is configured from the flags (a one-stage
//! pipeline is built in memory); otherwise the `ingest` stage of `--pipeline`
//! (default: the built-in quickstart) runs. Exit codes: 0 all recordings
//! ingested, 1 some recordings failed (see `recordings.status`), 2 nothing
//! could run (bad config, unreadable mapping, missing directory, ...).

use std::path::PathBuf;
use std::process::ExitCode;

use drilltwin::pipeline::TomlSource;

use super::Global;
use super::stage::{PipelineArg, run_stage};

/// Arguments of `ingest`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Directory of recordings (scanned recursively for *.mcap; trip id = sub-directory).
    #[arg(requires = "mapping", conflicts_with = "pipeline")]
    pub dir: Option<PathBuf>,
    /// Mapping file (datasets/mappings/*.toml); required with DIR.
    #[arg(long, requires = "dir")]
    pub mapping: Option<PathBuf>,
    #[command(flatten)]
    pub pipeline: PipelineArg,
}

/// Runs the ingest stage.
pub fn run(global: &Global, args: Args) -> anyhow::Result<ExitCode> {
    let source = match (&args.dir, &args.mapping) {
        (Some(dir), Some(mapping)) => {
            let s = |p: &PathBuf| toml::Value::String(p.display().to_string()).to_string();
            TomlSource {
                file: "<drilltwin ingest command line>".into(),
                text: format!(
                    "[pipeline]\nname = \"ingest\"\n\n[stages.ingest]\nrecordings = {}\nmapping = {}\n",
                    s(dir),
                    s(mapping)
                ),
            }
        }
        _ => args.pipeline.source()?,
    };
    run_stage(global, source, "ingest")
}
