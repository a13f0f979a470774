//! The read plan: which decoder handles which MCAP channel (re_mcap's
//! `LayerAssignment` idea). Built from a [`RecordingSummary`] and a
//! [`ValidMapping`] before any payload is decoded, so `--dry-run` can print it.

use std::fmt;
use std::path::{Path, PathBuf};

use super::decode::{Decoder, SelectError};
use super::error::{RecordingError, Result};
use super::mapping::{SensorChannel, TimeSource, UnitConversion, ValidChannel, ValidMapping};
use super::mcap_file::{ReadPath, RecordingSummary, TopicSummary};

/// One MCAP channel routed to one surface channel.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelAssignment {
    /// Target surface channel.
    pub channel: SensorChannel,
    /// MCAP topic.
    pub topic: String,
    /// MCAP channel id.
    pub channel_id: u16,
    /// Schema name.
    pub schema_name: String,
    /// Message encoding.
    pub message_encoding: String,
    /// Chosen decoder.
    pub decoder: Decoder,
    /// Conversion to SI.
    pub conversion: UnitConversion,
    /// Clock.
    pub time: TimeSource,
    /// Nominal rate from the mapping, Hz.
    pub nominal_rate_hz: Option<f64>,
    /// Messages on the channel according to the summary.
    pub message_count: u64,
}

impl ChannelAssignment {
    /// Routes the MCAP channel `t` (whose topic is `m`'s) to `m`'s surface channel: picks the
    /// decoder for its encoding and schema and checks the field and time source fit it.
    pub fn new(path: &Path, m: &ValidChannel, t: &TopicSummary) -> Result<Self> {
        let decoder = Decoder::select(&t.message_encoding, &t.schema_name, &m.field).map_err(|e| match e {
            SelectError::Unsupported => RecordingError::UnsupportedChannel {
                path: path.to_path_buf(),
                topic: t.topic.clone(),
                channel_id: t.channel_id,
                schema_name: t.schema_name.clone(),
                message_encoding: t.message_encoding.clone(),
            },
            SelectError::BadField(reason) => RecordingError::BadField {
                path: path.to_path_buf(),
                topic: t.topic.clone(),
                channel_id: t.channel_id,
                reason,
            },
        })?;
        if m.time == TimeSource::HeaderStamp && !decoder.has_header() {
            return Err(RecordingError::BadField {
                path: path.to_path_buf(),
                topic: t.topic.clone(),
                channel_id: t.channel_id,
                reason: format!("time = \"header_stamp\" but {} has no header; use \"log_time\"", t.schema_name),
            });
        }
        Ok(ChannelAssignment {
            channel: m.channel,
            topic: t.topic.clone(),
            channel_id: t.channel_id,
            schema_name: t.schema_name.clone(),
            message_encoding: t.message_encoding.clone(),
            decoder,
            conversion: m.conversion,
            time: m.time,
            nominal_rate_hz: m.nominal_rate_hz,
            message_count: t.message_count,
        })
    }
}

/// A printable dry run of a read.
#[derive(Debug, Clone, PartialEq)]
pub struct ReadPlan {
    /// File.
    pub path: PathBuf,
    /// Indexed or streaming.
    pub read_path: ReadPath,
    /// Assignments, in mapping order.
    pub assignments: Vec<ChannelAssignment>,
    /// Mapped surface channels whose topic is not in the file.
    pub missing: Vec<(SensorChannel, String)>,
    /// Topics in the file that no mapping entry uses (ignored).
    pub unmapped_topics: Vec<String>,
}

impl ReadPlan {
    /// Builds the plan. Errors when a mapped topic exists but no decoder can
    /// handle its schema, or the field / time source does not fit the schema.
    pub fn build(summary: &RecordingSummary, mapping: &ValidMapping, read_path: ReadPath) -> Result<Self> {
        let mut assignments = Vec::new();
        let mut missing = Vec::new();
        for m in &mapping.channels {
            let mut found = false;
            for t in summary.topics.iter().filter(|t| t.topic == m.topic) {
                found = true;
                assignments.push(ChannelAssignment::new(&summary.path, m, t)?);
            }
            if !found && !m.optional {
                missing.push((m.channel, m.topic.clone()));
            }
        }
        let mut unmapped_topics: Vec<String> = summary
            .topics
            .iter()
            .filter(|t| !mapping.channels.iter().any(|m| m.topic == t.topic))
            .map(|t| t.topic.clone())
            .collect();
        unmapped_topics.dedup();
        Ok(Self { path: summary.path.clone(), read_path, assignments, missing, unmapped_topics })
    }

    /// Assignment for an MCAP channel id, if mapped.
    pub fn assignment(&self, channel_id: u16) -> Option<&ChannelAssignment> {
        self.assignments.iter().find(|a| a.channel_id == channel_id)
    }
}

impl fmt::Display for ReadPlan {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "plan for {} ({:?} read)", self.path.display(), self.read_path)?;
        for a in &self.assignments {
            writeln!(
                f,
                "  {:<18} <- {} (channel {}, {} msgs, {} / {}) via {}; si = raw * {} + {} [{}]; time = {:?}",
                a.channel.name(),
                a.topic,
                a.channel_id,
                a.message_count,
                a.message_encoding,
                if a.schema_name.is_empty() { "-" } else { &a.schema_name },
                a.decoder.describe(),
                a.conversion.scale,
                a.conversion.offset,
                a.channel.si_unit(),
                a.time,
            )?;
        }
        for (c, t) in &self.missing {
            writeln!(f, "  {:<18} <- {t} MISSING (topic not in file)", c.name())?;
        }
        for t in &self.unmapped_topics {
            writeln!(f, "  unmapped: {t}")?;
        }
        Ok(())
    }
}
