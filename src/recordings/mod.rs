//! MCAP ingestion: recordings of drilling rigs → per-channel SI series → one aligned clock.
//!
//! # Format
//! MCAP is a container of timestamped messages on *channels* (topic + message
//! encoding + schema). ROS 2 recordings use profile `ros2`, schema encoding
//! `ros2msg` and message encoding `cdr`; JSON recordings use `jsonschema`/`json`.
//! Messages sit in (optionally zstd/lz4 compressed) chunks; an optional summary
//! section at the end carries per-channel counts and chunk indexes.
//!
//! # Layers (data flow)
//! 1. [`McapFile`] (`mcap_file`): open, validate framing, [`RecordingSummary`]
//!    (id = SHA-256 of the content, counts of the messages read). The records themselves
//!    are located by `sections`: the summary section parsed record by record, the data
//!    section walked with Schema and Channel records resolved wherever the spec lets them
//!    appear, and a file cut short read up to its last complete record.
//! 2. [`MappingSpec`] → [`MappingSpec::check`] → [`ValidMapping`] (`mapping`):
//!    topic + field → [`SensorChannel`], unit → SI.
//! 3. [`ReadPlan`] (`plan`): which [`Decoder`] handles which channel; printable dry run.
//! 4. [`read_recording`] / [`read_mcap`] (`reader`): decode (`decode`; JSON paths walked while
//!    parsing, `json_path`) into
//!    [`ChannelSeries`] + [`DecodeFailure`]s.
//! 5. [`align()`] (`align`): uniform grid + [`GapRecord`]s.
//! 6. [`ingest_recording`] (`ingest`): a decoded recording aligned, its channel statistics,
//!    and its [`IngestStatus`] with the problems found (what one `recordings` row says);
//!    [`TripRule`] names its trip.
//!
//! 7. [`write_run`] (`export`): the other direction, simulated series → an MCAP file.
//!
//! Only step 1 touches a path; decoders and alignment work on slices.
//!
//! # Which type for which job
//! * "What is in this file?" → [`McapFile::open`] + [`McapFile::summary`].
//! * "Give me SI series for my channels" → [`read_recording`].
//! * "Give me one table at 100 Hz" → [`read_recording`] then [`align()`].

pub mod align;
pub mod decode;
pub mod error;
pub mod export;
pub mod ingest;
mod json_path;
pub mod mapping;
pub mod mcap_file;
pub mod plan;
pub mod reader;
pub mod sections;

pub use align::{AlignedFrame, GapRecord, align};
pub use decode::{DecodeError, Decoder, Sample};
pub use error::{RecordingError, Result};
pub use export::{ChannelSelection, ExportError, ExportOptions, ExportSeries, write_run};
pub use ingest::{IngestFailure, IngestStatus, IngestedSurface, TripRule, ingest_recording};
pub use mapping::{
    AlignMethod, AlignParams, ChannelSpec, DepthSpec, MappingSpec, SensorChannel, TimeSource, UnitConversion,
    ValidDepth, ValidMapping,
};
pub use mcap_file::{CountSource, McapFile, ReadPath, RecordingSummary, Recovery, RecoveryCause, TopicSummary};
pub use plan::{ChannelAssignment, ReadPlan};
pub use reader::{ChannelSeries, ChannelStats, DecodeFailure, Recording, TimeBackwards, read_mcap, read_recording};
pub use sections::SummarySection;

#[cfg(test)]
mod conformance_tests;
#[doc(hidden)]
pub mod testing;
#[cfg(test)]
mod tests;
