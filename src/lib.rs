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
//!
//! Domain modules never touch files or the command line; only `dataset`,
//! `pipeline` (and the stages it runs) do.

#![warn(missing_docs)]

pub mod dataset;
mod error;
pub mod pipeline;
pub mod progress;

pub use error::{Error, Result};
