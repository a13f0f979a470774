//! Argument parsing (clap derive) and dispatch: one module per subcommand,
//! each with a single `run`.

mod calibrate;
mod evaluate;
mod export_mcap;
mod fatigue;
mod features;
mod ingest;
mod inspect;
mod merge;
mod report;
mod run;
mod simulate;
mod stage;
mod train;

use anyhow::Context;
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

/// drilltwin: digital twin of a drill string, vibration classifiers and fatigue life, as Parquet datasets.
#[derive(Debug, Parser)]
#[command(name = "drilltwin", version, about)]
pub struct Cli {
    /// Output root for datasets.
    #[arg(long, global = true, default_value = "out")]
    pub out: PathBuf,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long, global = true)]
    pub threads: Option<usize>,
    /// Only print errors.
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    pub quiet: bool,
    /// More logging (-v info, -vv debug, -vvv trace).
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    pub verbose: u8,
    /// Rerun stages even when their outputs are cached.
    #[arg(long, global = true)]
    pub force: bool,
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a pipeline (default: the built-in quickstart).
    Run(run::Args),
    /// Build the stress-history database (fatigue stage), or assess a user history with --input.
    Fatigue(fatigue::Args),
    /// Show a dataset's schema with units, rows, partitions and manifest.
    Inspect(inspect::Args),
    /// Simulate the scenario sweep of a pipeline's `[stages.simulate]` (runs, surface, loads, downhole).
    Simulate(simulate::Args),
    /// Cut surface signals into windows, folds, noise levels and scalers (`windows`, `scalers`).
    Features(features::Args),
    /// Fit one GMM-HMM per label, fold and noise level (`models`, `training_curves`).
    Train(train::Args),
    /// Cross-validated confusion matrices, metrics, heatmaps and metrics.json; `--baseline` checks regressions.
    Evaluate(evaluate::Args),
    /// Ingest MCAP recordings: a directory with a mapping, or a pipeline's ingest stage.
    Ingest(ingest::Args),
    /// Write the self-contained HTML run report `<out>/report/index.html` (`run` does this at the end).
    Report(report::Args),
    /// Merge the output roots of `run --shard i/n` into --out: the datasets of a single-machine run.
    Merge(merge::Args),
    /// Write simulated runs as MCAP recordings (one file per run, JSON channels); --out is the destination.
    ExportMcap(export_mcap::Args),
    /// Fit a rig file's free parameters to ingested recordings (`calibration*`, `calibrated_rigs/`).
    Calibrate(calibrate::Args),
}

/// Sets up logging and threads, then runs the subcommand.
pub fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    init_logging(cli.quiet, cli.verbose);
    if let Some(n) = cli.threads {
        anyhow::ensure!(n > 0, "--threads must be at least 1");
        rayon::ThreadPoolBuilder::new().num_threads(n).build_global().context("configuring the thread pool")?;
    }
    let global = Global { out: cli.out, force: cli.force, quiet: cli.quiet };
    match cli.command {
        Command::Run(args) => run::run(&global, args),
        Command::Inspect(args) => inspect::run(&global, args),
        Command::Simulate(args) => simulate::run(&global, args),
        Command::Features(args) => features::run(&global, args),
        Command::Train(args) => train::run(&global, args),
        Command::Evaluate(args) => evaluate::run(&global, args),
        Command::Ingest(args) => ingest::run(&global, args),
        Command::ExportMcap(args) => export_mcap::run(&global, args),
        Command::Fatigue(args) => fatigue::run(&global, args),
        Command::Report(args) => report::run(&global, args),
        Command::Merge(args) => merge::run(&global, args),
        Command::Calibrate(args) => calibrate::run(&global, args),
    }
}

/// 0 when everything succeeded, 1 when a stage finished but some of its items
/// (e.g. recordings) failed. Fatal errors exit with 2 (see `main`).
pub fn exit_code(summary: &drilltwin::pipeline::RunSummary) -> ExitCode {
    if summary.failed_items() > 0 { ExitCode::from(1) } else { ExitCode::SUCCESS }
}

/// Flags shared by every subcommand.
pub struct Global {
    /// Output root.
    pub out: PathBuf,
    /// `--force`.
    pub force: bool,
    /// `--quiet`.
    pub quiet: bool,
}

fn init_logging(quiet: bool, verbose: u8) {
    let default = match (quiet, verbose) {
        (true, _) => "error",
        (false, 0) => "warn",
        (false, 1) => "info",
        (false, 2) => "debug",
        _ => "trace",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_env("DRILLTWIN_LOG")
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default));
    let _ =
        tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).with_target(false).try_init();
}
