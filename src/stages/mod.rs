//! The shipped stages. Each stage is thin: it reads datasets (or input
//! files), calls domain code, and writes datasets through the
//! [`StageContext`](crate::pipeline::StageContext). One file per stage.

use crate::pipeline::StageRegistry;

pub mod simulate;

/// Adds every shipped stage to `registry`.
pub fn register_builtin(registry: &mut StageRegistry) {
    registry.register("simulate", simulate::SimulateStage::factory);
}
