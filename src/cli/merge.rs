//! `drilltwin merge --out MERGED SHARD_ROOT...`.

use anyhow::Context;
use std::path::PathBuf;
use std::process::ExitCode;

use super::Global;

/// Arguments of `merge`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Output roots of `drilltwin run --shard i/n`, one per shard, in any order.
    #[arg(required = true, value_name = "SHARD_ROOT")]
    pub shards: Vec<PathBuf>,
}

/// Merges the shard roots into `--out`. The merged datasets are those a single-machine run writes
/// (same rows, files and content hashes), so `drilltwin run PIPELINE --out MERGED` afterwards finds
/// the shardable stages cached and runs only the rest.
pub fn run(global: &Global, args: Args) -> anyhow::Result<ExitCode> {
    let summary = drilltwin::pipeline::merge(&global.out, &args.shards, drilltwin::stages::merge_order)
        .with_context(|| format!("merging {} shard roots into {}", args.shards.len(), global.out.display()))?;
    if !global.quiet {
        print!("{summary}");
    }
    Ok(ExitCode::SUCCESS)
}
