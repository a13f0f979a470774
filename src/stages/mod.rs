//! The shipped stages. Each stage is thin: it reads datasets (or input
//! files), calls domain code, and writes datasets through the
//! [`StageContext`](crate::pipeline::StageContext). One file per stage.

pub mod calibrate;
pub mod classify;
pub mod evaluate;
pub mod export_mcap;
pub mod fatigue;
pub mod features;
pub mod fluid_study;
pub mod ingest;
mod ingest_reuse;
pub mod io;
pub mod life;
pub mod rate_database;

pub mod train;

use crate::pipeline::StageRegistry;

pub mod simulate;
pub mod study;

/// Adds every shipped stage to `registry`.
pub fn register_builtin(registry: &mut StageRegistry) {
    registry.register("simulate", simulate::SimulateStage::factory);
    registry.register("features", features::FeaturesStage::factory);
    registry.register("train", train::TrainStage::factory);
    registry.register("evaluate", evaluate::EvaluateStage::factory);
    registry.register("export_mcap", export_mcap::ExportMcapStage::factory);
    registry.register("ingest", ingest::IngestStage::factory);
    registry.register("fatigue", fatigue::FatigueStage::factory);
    registry.register("study", study::StudyStage::factory);
    registry.register("fluid_study", fluid_study::FluidStudyStage::factory);
    registry.register("classify", classify::ClassifyStage::factory);
    registry.register("life", life::LifeStage::factory);
    registry.register("rate_database", rate_database::RateDatabaseStage::factory);
    registry.register("calibrate", calibrate::CalibrateStage::factory);
}

/// The sort keys (UTF-8 columns, nulls first) by which shardable stage `stage` orders the rows
/// of its output `dataset`: within every partition, rows are sorted by them, and the rows of one
/// key are one item's (a run, a recording), written together in the item's own order. The merge
/// of shards (`drilltwin merge`) interleaves the shards' items by these keys and so restores
/// the row order, and with it the bytes, of a complete run. `None`: not a shardable output.
pub fn merge_order(stage: &str, dataset: &str) -> Option<&'static [&'static str]> {
    let table = match stage {
        "simulate" => simulate::MERGE_ORDER,
        "ingest" => ingest::MERGE_ORDER,
        "classify" => classify::MERGE_ORDER,
        _ => return None,
    };
    table.iter().find(|(d, _)| *d == dataset).map(|(_, keys)| *keys)
}
