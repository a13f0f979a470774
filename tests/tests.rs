//! The integration test binary (one binary, ripgrep-style).

mod util;

mod calibrate;
mod cli;
mod dataset;
mod export_mcap;
mod fatigue;
mod fatigue_flags;
mod ingest;
mod ml;
mod pipeline;
mod post_trip;
mod py_fixtures;
mod report;
mod scale;
mod simulate;
mod study;
mod transfer;
mod untrusted;
