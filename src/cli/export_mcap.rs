//! `drilltwin export-mcap (--from OUT_ROOT | --surface DIR) --out DIR [--runs ID|LABEL,...] [--trip NAME]`.
//!
//! Writes simulated runs as MCAP recordings, one file per run, into `<--out>/<trip>/`
//! (format: `recordings::export`; the pipeline stage `export_mcap` does the same inside
//! an output root). Here `--out` is the destination of the files, not a dataset root,
//! so it must differ from `--from`. Exit codes: 0 written, 2 nothing could run.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use drilltwin::dataset::Dataset;
use drilltwin::recordings::ExportOptions;
use drilltwin::recordings::export::DEFAULT_EPOCH_NS;
use drilltwin::stages::export_mcap::{ExportRequest, export_runs};

use super::Global;

/// Arguments of `export-mcap`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Output root of a simulate run (reads its `surface`, `runs` and `downhole` datasets).
    #[arg(long, conflicts_with = "surface", required_unless_present = "surface")]
    pub from: Option<PathBuf>,
    /// A `surface` dataset directory (its sibling `runs` / `downhole` are used when present).
    #[arg(long)]
    pub surface: Option<PathBuf>,
    /// Only these runs: run ids or labels, comma separated (default: all).
    #[arg(long, value_delimiter = ',')]
    pub runs: Vec<String>,
    /// At most this many runs per label (first by run id).
    #[arg(long)]
    pub per_label: Option<usize>,
    /// Trip name: the sub-directory of --out that receives the files.
    #[arg(long, default_value = "simulated")]
    pub trip: String,
    /// Also export the downhole truth (`/downhole/...` topics).
    #[arg(long)]
    pub downhole: bool,
    /// Log time of t = 0, ns since the Unix epoch (default 2024-01-01T00:00:00Z).
    #[arg(long, default_value_t = DEFAULT_EPOCH_NS)]
    pub epoch_ns: u64,
}

/// Runs the export.
pub fn run(global: &Global, args: Args) -> anyhow::Result<ExitCode> {
    let surface_dir = match (&args.from, &args.surface) {
        (Some(root), _) => root.join("surface"),
        (None, Some(s)) => s.clone(),
        (None, None) => anyhow::bail!("give --from OUT_ROOT or --surface DIR"),
    };
    let root = surface_dir.parent().map(PathBuf::from).unwrap_or_default();
    let same = |a: &PathBuf, b: &PathBuf| match (std::path::absolute(a), std::path::absolute(b)) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    };
    anyhow::ensure!(
        !same(&global.out, &root),
        "--out {} is the dataset root the runs are read from; give the MCAP files their own directory \
         (e.g. --out recordings/)",
        global.out.display()
    );
    if args.per_label == Some(0) {
        anyhow::bail!("--per-label must be at least 1");
    }
    let surface = Dataset::open(&surface_dir).with_context(|| format!("opening {}", surface_dir.display()))?;
    let sibling = |name: &str| {
        let p = root.join(name);
        p.is_dir().then(|| Dataset::open(&p).with_context(|| format!("opening {}", p.display()))).transpose()
    };
    let runs = sibling("runs")?;
    let downhole = if args.downhole { sibling("downhole")? } else { None };
    let req = ExportRequest {
        runs: args.runs,
        per_label: args.per_label,
        downhole: args.downhole,
        selection: Default::default(),
        trip: args.trip,
        options: ExportOptions { epoch_ns: args.epoch_ns, ..ExportOptions::default() },
    };
    let files = export_runs(&surface, runs.as_ref(), downhole.as_ref(), &req, &global.out)
        .map_err(|e| anyhow::anyhow!("{e}"))
        .with_context(|| format!("exporting {}", surface_dir.display()))?;
    if !global.quiet {
        let bytes: u64 = files.iter().map(|f| f.bytes).sum();
        let messages: u64 = files.iter().map(|f| f.messages).sum();
        for f in &files {
            println!("{}  {}  {} messages", global.out.join(&f.rel_path).display(), f.sha256, f.messages);
        }
        println!("{} files, {messages} messages, {bytes} bytes", files.len());
    }
    Ok(ExitCode::SUCCESS)
}
