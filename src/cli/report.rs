//! `drilltwin report`: writes `<out>/report/index.html` from what is in the output root.

use std::process::ExitCode;

use super::Global;

/// Arguments of `report` (only the global `--out`).
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Builds the report and prints its path.
pub fn run(global: &Global, _args: Args) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(global.out.is_dir(), "output root {} does not exist; run a pipeline first", global.out.display());
    let path = drilltwin::report::write_report(&global.out)?;
    if !global.quiet {
        println!("report written to {}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}
