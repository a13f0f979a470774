//! Stage I/O: everything between a stage and its datasets that is not domain logic.
//!
//! - [`columns`]: the Arrow column toolkit (builders of owned columns, typed access whose errors
//!   name file and column, atomic writes of stage-owned files);
//! - [`table`]: one column table per dataset, producing both its schema and its batches;
//! - [`ml`]: the contracts of the learning datasets (`windows`, `scalers`, `models`, the
//!   per-window classification columns) read and written by features, train, evaluate,
//!   classify and life;
//! - `read_rig_document`: a rig file with its string inline (`calibrate`, `simulate`).

pub mod columns;
pub mod ml;
mod rig;
pub mod table;

pub use columns::*;
pub use rig::read_rig_document;
pub use table::Table;
