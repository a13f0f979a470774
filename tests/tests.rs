//! The integration test binary (one binary, ripgrep-style).

mod util;

mod cli;
mod dataset;
mod fatigue;
mod ingest;
mod ml;
mod pipeline;
mod post_trip;
mod report;
mod simulate;
mod study;
