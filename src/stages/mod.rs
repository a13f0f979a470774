//! The shipped stages. Each stage is thin: it reads datasets (or input
//! files), calls domain code, and writes datasets through the
//! [`StageContext`](crate::pipeline::StageContext). One file per stage.

pub mod fatigue;

use crate::pipeline::StageRegistry;

/// Adds every shipped stage to `registry`.
pub fn register_builtin(registry: &mut StageRegistry) {
    registry.register("fatigue", fatigue::FatigueStage::factory);
}
