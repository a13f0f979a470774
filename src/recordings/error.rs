//! Error type of the recordings layer.
//!
//! Every variant names the file it came from (a bulk run reads thousands of
//! recordings, so an error without a path is useless) and, where one exists,
//! the topic, MCAP channel id and message sequence / log time.

use std::path::PathBuf;

/// Result alias defaulting to [`RecordingError`].
pub type Result<T, E = RecordingError> = std::result::Result<T, E>;

/// Errors raised while opening, planning, decoding or aligning a recording.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecordingError {
    /// The file could not be read from disk.
    #[error("{}: cannot read recording: {source}", path.display())]
    Io {
        /// File being read.
        path: PathBuf,
        /// Underlying I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The file has no bytes at all (an interrupted copy, a recorder that never started).
    #[error("{}: file is empty (0 bytes)", path.display())]
    Empty {
        /// File being read.
        path: PathBuf,
    },
    /// The bytes are not an MCAP file (wrong/missing magic, truncated, too short).
    #[error("{}: not a valid MCAP file: {reason}", path.display())]
    NotMcap {
        /// File being read.
        path: PathBuf,
        /// What was expected and what was found.
        reason: String,
    },
    /// The file was cut short before anything could be recovered (inside its Header record,
    /// or before any complete message).
    #[error("{}: truncated MCAP file: {reason}", path.display())]
    Truncated {
        /// File being read.
        path: PathBuf,
        /// Where the file ends and what was expected there.
        reason: String,
    },
    /// The file is MCAP but its structure is inconsistent (an index pointing
    /// outside the file, sizes that disagree, a record too short for its header).
    #[error("{}: corrupt MCAP file: {reason}", path.display())]
    Corrupt {
        /// File being read.
        path: PathBuf,
        /// What is inconsistent, with byte offsets.
        reason: String,
    },
    /// The mcap crate rejected a record.
    #[error("{}: MCAP error while {context}: {source}", path.display())]
    Mcap {
        /// File being read.
        path: PathBuf,
        /// What the reader was doing (e.g. "reading the summary section").
        context: String,
        /// Underlying mcap error.
        #[source]
        source: mcap::McapError,
    },
    /// A mapped channel uses a schema / message encoding no decoder handles.
    #[error(
        "{}: topic `{topic}` (channel id {channel_id}) has schema `{schema_name}` with message \
         encoding `{message_encoding}`, which no decoder handles; supported: JSON (jsonschema) and \
         ROS 2 CDR std_msgs/msg/Float32, Float64, sensor_msgs/msg/Imu, sensor_msgs/msg/JointState",
        path.display()
    )]
    UnsupportedChannel {
        /// File being read.
        path: PathBuf,
        /// MCAP topic.
        topic: String,
        /// MCAP channel id.
        channel_id: u16,
        /// Schema name (empty if the channel has no schema).
        schema_name: String,
        /// Channel message encoding.
        message_encoding: String,
    },
    /// The mapping's field does not fit the decoder chosen for the channel.
    #[error("{}: topic `{topic}` (channel id {channel_id}): {reason}", path.display())]
    BadField {
        /// File being read.
        path: PathBuf,
        /// MCAP topic.
        topic: String,
        /// MCAP channel id.
        channel_id: u16,
        /// Why the field is not usable.
        reason: String,
    },
    /// Mapped messages existed but none decoded; the file is rejected as a whole.
    #[error(
        "{}: none of the {failures} mapped messages decoded; first failure: topic `{topic}` \
         (channel id {channel_id}) sequence {sequence} log time {log_time_ns} ns: {reason}",
        path.display()
    )]
    NothingDecoded {
        /// File being read.
        path: PathBuf,
        /// Number of failed messages.
        failures: usize,
        /// Topic of the first failure.
        topic: String,
        /// Channel id of the first failure.
        channel_id: u16,
        /// Message sequence number of the first failure.
        sequence: u32,
        /// Log time of the first failure (ns).
        log_time_ns: u64,
        /// Decoder's reason for the first failure.
        reason: String,
    },
    /// The file declares or contains more than a documented limit allows
    /// (see `recordings::limits`); rejected before the memory is allocated.
    #[error("{}: {what} {value} exceeds the limit of {limit}; split the recording", path.display())]
    TooLarge {
        /// File being read.
        path: PathBuf,
        /// What was measured (e.g. "file size", "decoded samples").
        what: String,
        /// The measured or declared value.
        value: u64,
        /// The limit.
        limit: u64,
    },
    /// The mapping file is invalid; `key` is the TOML key path to fix.
    #[error("invalid mapping: `{key}`: {reason}")]
    Mapping {
        /// Key path, e.g. `channels[1].unit` or `alignment.rate_hz`.
        key: String,
        /// What is wrong and what is accepted.
        reason: String,
    },
    /// A recording failed and the batch was asked to stop at the first failure (the
    /// `ingest` stage's `fail_on_error`).
    #[error("failed (fail_on_error = true; nothing written): {message}")]
    FailOnError {
        /// Why the recording failed (its `recordings.error`).
        message: String,
    },
    /// A `recordings.status` value this version does not know.
    #[error("unknown ingest status `{status}`; expected one of {:?}", super::IngestStatus::ALL.map(|s| s.as_str()))]
    UnknownStatus {
        /// The value found.
        status: String,
    },
    /// Alignment could not produce a grid.
    #[error("cannot align channels: {reason}")]
    Align {
        /// Why (e.g. no overlapping time span).
        reason: String,
    },
}

impl RecordingError {
    /// Failure category for the `recordings.error_kind` column: a short stable name a
    /// query can group by (the message says the rest). See docs/stages/ingest.md.
    pub fn kind(&self) -> &'static str {
        use mcap::McapError as M;
        match self {
            Self::Io { .. } => "io",
            Self::TooLarge { .. } => "too_large",
            Self::Empty { .. } => "empty",
            Self::Truncated { .. } => "truncated",
            Self::NotMcap { .. } => "not_mcap",
            Self::Corrupt { .. } => "corrupt",
            Self::Mcap { source, .. } => match source {
                M::BadChunkCrc { .. } | M::BadDataCrc { .. } | M::BadSummaryCrc { .. } | M::BadAttachmentCrc { .. } => {
                    "corrupt_crc"
                }
                M::UnexpectedEof => "truncated",
                M::UnsupportedCompression(_) => "unsupported_encoding",
                M::RecordTooLarge { .. } | M::ChunkTooLarge(_) | M::ChunkBufferTooLarge(_) => "too_large",
                _ => "corrupt",
            },
            Self::UnsupportedChannel { .. } => "unsupported_encoding",
            Self::BadField { .. } => "bad_field",
            Self::NothingDecoded { .. } => "nothing_decoded",
            Self::Mapping { .. } => "mapping",
            Self::Align { .. } => "align",
            Self::UnknownStatus { .. } => "status",
            Self::FailOnError { .. } => "fail_on_error",
        }
    }
}
