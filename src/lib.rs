//! # drilltwin
//!
//! An offline analytics pipeline built around a digital twin of a vertical
//! oil-well drill string. It generates labelled vibration data from a physics
//! model, trains vibration classifiers, builds a fatigue database, and
//! processes MCAP recordings in bulk. Every stage writes Parquet datasets.
//!
//! ```text
//! datasets/strings/*.toml ──► simulate ──► runs, surface, loads, downhole
//!        surface ──► features ──► train ──► evaluate        loads ──► fatigue
//! recordings/*.mcap ──► ingest ──► classify ──► life
//! ```
//!
//! ## Which module for which job
//!
//! - [`dataset`]: write and read hive-partitioned Parquet datasets with
//!   manifests, atomically and byte-deterministically.
//! - [`pipeline`]: load, check and run `pipelines/*.toml`, with caching.
//! - [`fatigue`]: stresses at connections, rainflow counting, mean-stress
//!   correction, S–N curves and Miner damage (domain code, no I/O).
//! - [`physics`]: the 3D lumped-segment drill-string mechanics (segments,
//!   interface springs, wall contact with Stribeck friction, drilling fluid,
//!   integrator, modal analysis; domain code, no I/O).
//! - [`scenario`]: what makes the twin vibrate (top drive, hoist, bit–rock
//!   law, cam and formation excitation, imbalance), the ten labels with their
//!   severity metrics, scenario sets and virtual sensors (domain code, no I/O).
//! - [`recordings`]: MCAP recordings: summary, decoding (JSON, ROS 2 CDR),
//!   mapping to surface channels, alignment onto a common clock.
//! - [`features`]: windows, derived channels, z-score scaling, noise and
//!   sensor-fault injection, grouped stratified folds, the window contract
//!   ([`features::WindowSpec`]) and the classification of one recording with
//!   it ([`features::RecordingClassifier`]) (domain code, no I/O).
//! - [`evaluate`]: confusion matrices, metrics, heatmaps, regression checks
//!   (domain code; renders images into memory).
//! - [`life`]: damage and remaining life from classified windows and the
//!   damage-rate database, with percentiles and a sequence-aware option,
//!   per recording, trip and inventory component (domain code, no I/O).
//! - [`hmm`]: Gaussian-mixture hidden Markov models and the per-label
//!   classifier (domain code, no I/O).
//! - [`doe`]: design of experiments (factorial, central composite,
//!   Box–Behnken, Latin hypercube), response-surface fitting with ANOVA and
//!   predicted R², and the optimum in a box (domain code; figures rendered
//!   into memory). The `study` and `fluid_study` stages run designs through
//!   the twin.
//! - [`study`]: design points as patches of the string and scenario files,
//!   one simulated and fatigue-assessed run per point, and the responses
//!   measured from it (domain code, no I/O).
//!
//! - [`report`]: the self-contained HTML run report over an output root
//!   (reads datasets, writes `report/index.html`).
//!
//! Domain modules never touch files or the command line; only `dataset`,
//! `pipeline` (and the stages it runs) and `report` do.

#![warn(missing_docs)]

pub mod calibrate;
pub mod dataset;
pub mod doe;
mod error;
pub mod evaluate;
pub mod fatigue;
pub mod features;
pub mod hmm;
pub mod life;
pub mod physics;
pub mod pipeline;
pub mod progress;
pub mod recordings;
pub mod report;
pub mod scenario;
pub mod stages;
pub mod study;

pub use error::{Error, Result};
