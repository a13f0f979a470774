//! `drilltwin evaluate [--baseline PATH]`: runs the `evaluate` stage of a pipeline (and its
//! upstream). `--baseline` overrides the stage's `baseline` key; a macro-F1 regression beyond
//! the margin exits with status 1 (the run finished, the check failed).

use std::path::PathBuf;
use std::process::ExitCode;

use drilltwin::evaluate::EvaluateError;
use drilltwin::pipeline::PipelineError;

use super::Global;
use super::stage::{PipelineArg, run_stage};

/// Arguments of `evaluate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pipeline: PipelineArg,
    /// Baseline metrics.json: exit 1 when macro-F1 drops by more than `margin` at any level.
    #[arg(long)]
    baseline: Option<PathBuf>,
}

/// Runs the stage, patching `stages.evaluate.baseline` when `--baseline` is given.
pub fn run(global: &Global, args: Args) -> anyhow::Result<ExitCode> {
    let mut source = args.pipeline.source()?;
    if let Some(b) = &args.baseline {
        let mut doc: toml::Table = toml::from_str(&source.text).map_err(|e| anyhow::anyhow!("{}: {e}", source.file))?;
        let stages = doc
            .get_mut("stages")
            .and_then(|s| s.as_table_mut())
            .and_then(|s| s.get_mut("evaluate"))
            .and_then(|s| s.as_table_mut())
            .ok_or_else(|| anyhow::anyhow!("{}: no [stages.evaluate] table to apply --baseline to", source.file))?;
        stages.insert("baseline".into(), toml::Value::String(b.display().to_string()));
        source.text = toml::to_string(&doc)?;
    }
    match run_stage(global, source, "evaluate") {
        Err(e)
            if e.chain().any(|c| {
                matches!(c.downcast_ref::<EvaluateError>(), Some(EvaluateError::Regression { .. }))
                    || matches!(
                        c.downcast_ref::<PipelineError>(),
                        Some(PipelineError::Stage { source, .. })
                            if matches!(source.domain(), Some(drilltwin::Error::Evaluate(EvaluateError::Regression { .. })))
                    )
            }) =>
        {
            eprintln!("error: {e:#}");
            Ok(ExitCode::from(1))
        }
        other => other,
    }
}
