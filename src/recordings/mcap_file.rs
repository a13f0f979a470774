//! Opening an MCAP file and summarising it.
//!
//! An MCAP file is `magic, Header, data section (messages, usually grouped in
//! compressed chunks), DataEnd, optional summary section (schemas, channels,
//! statistics, chunk indexes), Footer, magic`. When the summary exists we read
//! counts from its Statistics record and iterate messages chunk by chunk via the
//! chunk indexes ("indexed" path); otherwise we scan the whole file linearly
//! ("streaming" path). zstd and uncompressed chunks are decompressed in one call each
//! (`sections`, with the `zstd` crate) and their records walked in place; lz4 chunks go
//! through the `mcap` crate's streaming reader (its `lz4` feature is enabled in Cargo.toml).
//!
//! The whole file is read into memory: the `mcap` readers work on `&[u8]`, and
//! drilling recordings are tens to hundreds of MB, which fits comfortably.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use sha2::{Digest, Sha256};

use super::error::{RecordingError, Result};
use super::sections::{ChannelTable, RawMessage, SummarySection, WalkEnd, WalkError, Walker};

/// How message counts in a [`RecordingSummary`] were obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CountSource {
    /// From the summary section's Statistics record (no message was read).
    SummaryStatistics,
    /// Counted by streaming every message (file has no summary/statistics, or
    /// [`McapFile::streamed_summary`] was asked for).
    Streamed,
}

/// How messages are iterated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReadPath {
    /// Chunk by chunk through the summary's chunk indexes.
    Indexed,
    /// Linear scan of the data section.
    Streaming,
}

/// One MCAP channel (topic) in a [`RecordingSummary`].
#[derive(Debug, Clone, PartialEq)]
pub struct TopicSummary {
    /// MCAP channel id.
    pub channel_id: u16,
    /// Topic name.
    pub topic: String,
    /// Message encoding (`cdr`, `json`, ...).
    pub message_encoding: String,
    /// Schema name (e.g. `std_msgs/msg/Float64`); empty when the channel has no schema.
    pub schema_name: String,
    /// Schema encoding (`ros2msg`, `jsonschema`, ...); empty when the channel has no schema.
    pub schema_encoding: String,
    /// Number of messages on this channel.
    pub message_count: u64,
    /// Log time of the first message (ns); only known when streamed.
    pub first_log_time_ns: Option<u64>,
    /// Log time of the last message (ns); only known when streamed.
    pub last_log_time_ns: Option<u64>,
    /// Mean message rate in Hz: `(n-1)/(last-first)` over the topic's own span
    /// when known, else `n / recording span`; `None` with fewer than 2 messages
    /// or a zero span.
    pub rate_hz: Option<f64>,
}

impl TopicSummary {
    /// A channel as declared, before any of its messages is counted.
    pub fn declared(c: &mcap::Channel<'_>) -> Self {
        topic_summary(c, 0, None, None, 0)
    }
}

/// What a recording contains, without decoding any payload.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingSummary {
    /// File the summary describes.
    pub path: PathBuf,
    /// Recording id: lowercase hex SHA-256 of the whole file content, so the
    /// same bytes get the same id wherever they are stored.
    pub recording_id: String,
    /// Header profile (`ros2` for rosbag2 recordings; may be empty).
    pub profile: String,
    /// Header library (writer identification).
    pub library: String,
    /// Earliest message log time (ns); 0 if the file has no messages.
    pub start_log_time_ns: u64,
    /// Latest message log time (ns); 0 if the file has no messages.
    pub end_log_time_ns: u64,
    /// Total message count.
    pub message_count: u64,
    /// Where the counts come from.
    pub count_source: CountSource,
    /// Whether the file has a summary section.
    pub has_summary: bool,
    /// Per channel, sorted by channel id (channels with zero messages included).
    pub topics: Vec<TopicSummary>,
    /// Message count of the file's Statistics record, if it has one (compared, never trusted).
    pub statistics_message_count: Option<u64>,
    /// Set when the file's end was damaged or its data section cut short: how it was read.
    pub recovery: Option<Recovery>,
    /// Deviations from the MCAP spec that were tolerated (e.g. a Statistics record that
    /// disagrees with the messages read, a channel whose schema is nowhere in the file).
    pub warnings: Vec<String>,
}

impl RecordingSummary {
    /// Topic entry by topic name (first channel if several share the topic).
    pub fn topic(&self, topic: &str) -> Option<&TopicSummary> {
        self.topics.iter().find(|t| t.topic == topic)
    }
}

impl std::fmt::Display for RecordingSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{} id={} profile={:?} library={:?} messages={} ({:?}) log time {}..{} ns",
            self.path.display(),
            self.recording_id,
            self.profile,
            self.library,
            self.message_count,
            self.count_source,
            self.start_log_time_ns,
            self.end_log_time_ns
        )?;
        for t in &self.topics {
            let rate = t.rate_hz.map(|r| format!("{r:.3} Hz")).unwrap_or_else(|| "-".into());
            writeln!(
                f,
                "  [{}] {} {} {}/{} n={} rate={rate}",
                t.channel_id, t.topic, t.message_encoding, t.schema_encoding, t.schema_name, t.message_count
            )?;
        }
        Ok(())
    }
}

/// One message handed to [`McapFile::for_each_message`].
#[derive(Debug)]
pub struct MessageRef<'a> {
    /// Channel (topic, encoding, schema) of the message.
    pub channel: &'a mcap::Channel<'a>,
    /// Publisher sequence number (often 0 in rosbag2 files).
    pub sequence: u32,
    /// Log (recording) time, ns since the Unix epoch.
    pub log_time_ns: u64,
    /// Publish time (ns).
    pub publish_time_ns: u64,
    /// 0-based position of the message in read order within the file.
    pub index: u64,
    /// Serialized payload.
    pub data: &'a [u8],
}

/// An MCAP file loaded into memory.
pub struct McapFile {
    path: PathBuf,
    bytes: Vec<u8>,
    summary: Option<SummarySection>,
    /// Why the end of the file (trailing magic, footer, summary) cannot be used; the data
    /// section is then read by a linear scan and the recording is `recovered`.
    damaged_end: Option<String>,
    /// Where the data section must end: the summary's start (or the footer's) in a file whose
    /// end is intact, the file's length otherwise.
    data_limit: usize,
}

const MAGIC: &[u8] = mcap::MAGIC;

impl std::fmt::Debug for McapFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // Not the bytes: a recording is megabytes.
        f.debug_struct("McapFile")
            .field("path", &self.path)
            .field("bytes", &self.bytes.len())
            .field("summary", &self.summary.is_some())
            .field("damaged_end", &self.damaged_end)
            .finish()
    }
}

/// What one walk over a file's messages found besides the messages themselves.
#[derive(Debug)]
pub(crate) struct WalkReport {
    pub(crate) channels: ChannelTable,
    pub(crate) end: WalkEnd,
    pub(crate) messages: u64,
}

/// Counts per channel while messages stream past: the source of every count in a
/// [`RecordingSummary`] that is not [`CountSource::SummaryStatistics`].
#[derive(Debug, Default)]
pub(crate) struct Tally {
    /// Dense by channel id: (count, first log time, last log time).
    by_channel: Vec<(u64, u64, u64)>,
    total: u64,
    start: u64,
    end: u64,
}

impl Tally {
    /// Counts one message.
    #[inline]
    pub(crate) fn add(&mut self, channel_id: u16, log_time_ns: u64) {
        if self.total == 0 {
            self.start = log_time_ns;
            self.end = log_time_ns;
        }
        self.total += 1;
        self.start = self.start.min(log_time_ns);
        self.end = self.end.max(log_time_ns);
        let i = channel_id as usize;
        if self.by_channel.len() <= i {
            self.by_channel.resize(i + 1, (0, u64::MAX, 0));
        }
        let e = &mut self.by_channel[i];
        e.0 += 1;
        e.1 = e.1.min(log_time_ns);
        e.2 = e.2.max(log_time_ns);
    }
}

impl McapFile {
    /// Reads `path` and validates its framing (magic bytes, summary section).
    ///
    /// Files larger than [`MAX_FILE_BYTES`] are rejected before anything is read.
    pub fn open(path: &Path) -> Result<Self> {
        let io = |source| RecordingError::Io { path: path.to_path_buf(), source };
        let len = std::fs::metadata(path).map_err(io)?.len();
        if len > MAX_FILE_BYTES {
            return Err(RecordingError::TooLarge {
                path: path.to_path_buf(),
                what: "file size".into(),
                value: len,
                limit: MAX_FILE_BYTES,
            });
        }
        let bytes = std::fs::read(path).map_err(io)?;
        Self::from_bytes(path, bytes)
    }

    /// Wraps in-memory bytes; `path` is used only to label errors and summaries.
    ///
    /// Only the leading magic and a complete Header record are required. A file whose end is
    /// missing or unreadable (no trailing magic, a broken footer or summary section) opens in
    /// recovery mode: its data section is read by a linear scan and every streamed summary
    /// says so ([`RecordingSummary::recovery`]).
    pub fn from_bytes(path: impl Into<PathBuf>, bytes: Vec<u8>) -> Result<Self> {
        let path = path.into();
        check_leading_magic(&path, &bytes)?;
        let (summary, damaged_end) = if !has_trailing_magic(&bytes) {
            (
                None,
                Some(format!(
                    "the {}-byte file does not end with the MCAP magic (no footer or summary): the recorder \
                     probably stopped before closing it, or the copy is incomplete",
                    bytes.len()
                )),
            )
        } else {
            match SummarySection::read(&bytes) {
                Ok(s) => (s, None),
                Err(reason) => (None, Some(format!("the end of the file is unreadable ({reason})"))),
            }
        };
        let data_limit = match (&damaged_end, &summary) {
            (Some(_), _) => bytes.len(),
            (None, Some(s)) => s.start as usize,
            (None, None) => bytes.len() - MAGIC.len() - super::sections::FOOTER_RECORD_LEN,
        };
        let file = Self { path, bytes, summary, damaged_end, data_limit };
        // The first record must be a Header; a file cut inside it has nothing to recover.
        file.header()?;
        Ok(file)
    }

    /// File path (or label) of this recording.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Raw file bytes.
    pub fn bytes(&self) -> &[u8] {
        &self.bytes
    }

    /// The parsed summary section, if the file has a usable one.
    pub fn mcap_summary(&self) -> Option<&SummarySection> {
        self.summary.as_ref()
    }

    /// Why the file's end cannot be used (it is read by a linear scan instead), if so.
    pub fn damaged_end(&self) -> Option<&str> {
        self.damaged_end.as_deref()
    }

    /// Lowercase hex SHA-256 of the file content.
    pub fn recording_id(&self) -> String {
        let digest = Sha256::digest(&self.bytes);
        let mut s = String::with_capacity(64);
        for b in digest.iter() {
            s.push_str(&format!("{b:02x}"));
        }
        s
    }

    /// Which path [`for_each_message`](Self::for_each_message) takes: always the linear walk
    /// of the data section, which meets every Schema and Channel record wherever the writer
    /// put it (inside chunks, outside them, or only in the summary) and knows the byte offset
    /// of every record. The indexed path is kept to cross-check it
    /// ([`for_each_message_via`](Self::for_each_message_via)).
    pub fn read_path(&self) -> ReadPath {
        ReadPath::Streaming
    }

    fn mcap_err(&self, context: &str, source: mcap::McapError) -> RecordingError {
        RecordingError::Mcap { path: self.path.clone(), context: context.to_string(), source }
    }

    fn walk_err(&self, e: WalkError) -> RecordingError {
        match e {
            WalkError::Mcap { context, source } => self.mcap_err(&context, source),
            WalkError::Corrupt(reason) => RecordingError::Corrupt { path: self.path.clone(), reason },
            WalkError::TooLarge { what, value } => {
                RecordingError::TooLarge { path: self.path.clone(), what, value, limit: MAX_CHUNK_BYTES }
            }
            WalkError::Stopped => {
                RecordingError::Corrupt { path: self.path.clone(), reason: "the walk was stopped".into() }
            }
        }
    }

    /// Header profile and library (first record of the file).
    fn header(&self) -> Result<(String, String)> {
        let at = MAGIC.len();
        let cut = |what: String| {
            let reason = format!("{what}; expected a Header record right after the leading magic");
            if self.damaged_end.is_some() {
                RecordingError::Truncated { path: self.path.clone(), reason }
            } else {
                RecordingError::NotMcap { path: self.path.clone(), reason }
            }
        };
        let prefix = self.bytes.get(at..at + 9).ok_or_else(|| cut("the file ends inside the first record".into()))?;
        if prefix[0] != mcap::records::op::HEADER {
            return Err(cut(format!("found opcode {:#04x}", prefix[0])));
        }
        let len = u64::from_le_bytes(prefix[1..9].try_into().expect("8 bytes"));
        let body = usize::try_from(len)
            .ok()
            .and_then(|n| self.bytes.get(at + 9..(at + 9).checked_add(n)?))
            .ok_or_else(|| cut(format!("the Header record claims {len} bytes, the file ends first")))?;
        match mcap::parse_record(mcap::records::op::HEADER, body) {
            Ok(mcap::records::Record::Header(h)) => Ok((h.profile, h.library)),
            Ok(_) => Ok((String::new(), String::new())),
            Err(e) => Err(self.mcap_err("reading the header record", e)),
        }
    }

    /// Raw records in file order (chunks flattened), bounded like the linear walk, until
    /// `f` returns false. Only the records a caller asks for are parsed: `mcap::parse_record`
    /// (0.26) panics on some malformed records (an Attachment shorter than its header, found
    /// by the fuzz target), so parsing everything in passing is not safe.
    fn scan_raw(&self, mut f: impl FnMut(u8, &[u8]) -> bool) -> Result<()> {
        let mut reader = mcap::sans_io::LinearReader::new_with_options(
            mcap::sans_io::LinearReaderOptions::default()
                .with_skip_end_magic(self.damaged_end.is_some())
                .with_record_length_limit(stream_record_limit(self.bytes.len())),
        );
        let mut rest = self.bytes.as_slice();
        while let Some(event) = reader.next_event() {
            let event = match event {
                Ok(e) => e,
                // The damaged end is reported by the walk; what precedes it is what there is.
                Err(_) if self.damaged_end.is_some() => break,
                Err(e) => return Err(self.mcap_err("scanning records", e)),
            };
            match event {
                mcap::sans_io::LinearReadEvent::ReadRequest(need) => {
                    let n = need.min(rest.len());
                    reader.insert(n).copy_from_slice(&rest[..n]);
                    reader.notify_read(n);
                    rest = &rest[n..];
                }
                mcap::sans_io::LinearReadEvent::Record { data, opcode } => {
                    if !f(opcode, data) {
                        break;
                    }
                }
            }
        }
        Ok(())
    }

    /// Every Metadata record of the file, in file order: `(name, key/value map)`.
    ///
    /// Uses the summary's metadata indexes when there are any (each index is checked
    /// against the file bounds before it is followed), else scans the top-level records
    /// (Metadata records are never inside chunks).
    pub fn metadata(&self) -> Result<Vec<(String, BTreeMap<String, String>)>> {
        let mut out = Vec::new();
        let corrupt = |reason: String| RecordingError::Corrupt { path: self.path.clone(), reason };
        match &self.summary {
            Some(s) if !s.metadata_indexes.is_empty() => {
                let mut indexes: Vec<&mcap::records::MetadataIndex> = s.metadata_indexes.iter().collect();
                indexes.sort_by_key(|m| m.offset);
                for m in indexes {
                    let range = usize::try_from(m.offset)
                        .ok()
                        .zip(usize::try_from(m.length).ok())
                        .and_then(|(a, n)| Some(a..a.checked_add(n)?))
                        .filter(|r| r.end <= self.bytes.len())
                        .ok_or_else(|| {
                            corrupt(format!(
                                "metadata index `{}` points at bytes {}+{} outside the {}-byte file",
                                m.name,
                                m.offset,
                                m.length,
                                self.bytes.len()
                            ))
                        })?;
                    match mcap::read::LinearReader::sans_magic(&self.bytes[range]).next() {
                        Some(Ok(mcap::records::Record::Metadata(md))) => out.push((md.name, md.metadata)),
                        Some(Err(e)) => return Err(self.mcap_err(&format!("reading metadata `{}`", m.name), e)),
                        _ => {
                            return Err(corrupt(format!(
                                "metadata index `{}` at byte {} does not point at a Metadata record",
                                m.name, m.offset
                            )));
                        }
                    }
                }
            }
            _ => {
                let mut first_err = None;
                self.scan_raw(|opcode, data| match opcode {
                    mcap::records::op::METADATA => {
                        match mcap::parse_record(opcode, data) {
                            Ok(mcap::records::Record::Metadata(md)) => out.push((md.name, md.metadata)),
                            Ok(_) => {}
                            Err(e) => first_err = Some(e),
                        }
                        first_err.is_none()
                    }
                    mcap::records::op::DATA_END => false,
                    _ => true,
                })?;
                if let Some(e) = first_err {
                    return Err(self.mcap_err("reading a metadata record", e));
                }
            }
        }
        Ok(out)
    }

    /// A quick summary: from the Statistics record when the summary section has one and
    /// declares (with their schemas) every channel it counts, else by streaming
    /// ([`streamed_summary`](Self::streamed_summary)).
    ///
    /// For a look at a file (`--dry-run`, `inspect`). Ingest does not use it: it counts the
    /// messages it reads and reports a Statistics record that disagrees.
    pub fn summary(&self) -> Result<RecordingSummary> {
        let Some((summary, stats)) = self.summary.as_ref().and_then(|s| Some((s, s.stats.as_ref()?))) else {
            return self.streamed_summary();
        };
        let table = ChannelTable::from_summary(Some(summary));
        let complete = !summary.channels.is_empty()
            && summary.channels.keys().all(|&id| table.get(id).is_some())
            && stats.channel_message_counts.keys().all(|&id| table.get(id).is_some());
        if !complete {
            return self.streamed_summary();
        }
        let (profile, library) = self.header()?;
        let span = stats.message_end_time.saturating_sub(stats.message_start_time);
        let topics: Vec<TopicSummary> = table
            .channels()
            .map(|c| {
                let n = stats.channel_message_counts.get(&c.id).copied().unwrap_or(0);
                topic_summary(c, n, None, None, span)
            })
            .collect();
        Ok(RecordingSummary {
            path: self.path.clone(),
            recording_id: self.recording_id(),
            profile,
            library,
            start_log_time_ns: stats.message_start_time,
            end_log_time_ns: stats.message_end_time,
            message_count: stats.message_count,
            count_source: CountSource::SummaryStatistics,
            has_summary: true,
            topics,
            statistics_message_count: Some(stats.message_count),
            recovery: None,
            warnings: Vec::new(),
        })
    }

    /// Summary computed by reading every message (the Statistics record, if any, is only
    /// compared with what was read).
    ///
    /// Channels declared but never used in the data section are still listed (with zero
    /// messages), so both summaries list the same topics.
    pub fn streamed_summary(&self) -> Result<RecordingSummary> {
        let mut tally = Tally::default();
        let report = self.walk(
            |_| {},
            |msg| {
                tally.add(msg.channel.id, msg.log_time_ns);
                Ok(())
            },
        )?;
        self.tallied_summary(tally, report)
    }

    /// The summary of what a walk read: counts from `tally`, channels from the walk's table,
    /// the Statistics record compared, the damaged end and every tolerated deviation reported.
    pub(crate) fn tallied_summary(&self, tally: Tally, report: WalkReport) -> Result<RecordingSummary> {
        let (profile, library) = self.header()?;
        let (start, end) = if tally.total == 0 { (0, 0) } else { (tally.start, tally.end) };
        let span = end.saturating_sub(start);
        let topics: Vec<TopicSummary> = report
            .channels
            .channels()
            .map(|c| match tally.by_channel.get(c.id as usize).filter(|e| e.0 > 0) {
                Some(&(n, first, last)) => topic_summary(c, n, Some(first), Some(last), span),
                None => topic_summary(c, 0, None, None, span),
            })
            .collect();
        let mut warnings = report.channels.warnings;
        let stats = self.summary.as_ref().and_then(|s| s.stats.as_ref());
        if let Some(st) = stats
            && report.end == WalkEnd::Complete
        {
            if st.message_count != tally.total {
                warnings.push(format!(
                    "the Statistics record claims {} messages, {} were read; counts are the messages read",
                    st.message_count, tally.total
                ));
            } else if tally.total > 0 && (st.message_start_time, st.message_end_time) != (start, end) {
                warnings.push(format!(
                    "the Statistics record gives log times {}..{} ns, the messages read span {start}..{end} ns",
                    st.message_start_time, st.message_end_time
                ));
            }
        }
        let cause = if has_trailing_magic(&self.bytes) { RecoveryCause::DamagedEnd } else { RecoveryCause::Truncated };
        let recovery = match (&self.damaged_end, report.end) {
            (None, WalkEnd::Complete) => None,
            (Some(why), WalkEnd::Complete) => {
                Some(Recovery { cause, reason: format!("{why}; the data section was read to its end"), offset: None })
            }
            (why, WalkEnd::Cut { offset, reason }) => {
                let reason = match why {
                    Some(why) => format!("{why}; read by a linear scan up to byte {offset}: {reason}"),
                    None => format!("read up to byte {offset}: {reason}"),
                };
                Some(Recovery { cause: RecoveryCause::Truncated, reason, offset: Some(offset) })
            }
        };
        Ok(RecordingSummary {
            path: self.path.clone(),
            recording_id: self.recording_id(),
            profile,
            library,
            start_log_time_ns: start,
            end_log_time_ns: end,
            message_count: tally.total,
            count_source: CountSource::Streamed,
            has_summary: self.summary.is_some(),
            topics,
            statistics_message_count: stats.map(|s| s.message_count),
            recovery,
            warnings,
        })
    }

    /// Linear walk of the data section (see [`sections`](super::sections)): `on_channel`
    /// once for every channel as it becomes known (the summary's first), `on_message` for
    /// every message. Returning `Err` from `on_message` stops the walk and is passed through.
    pub(crate) fn walk<C, F>(&self, mut on_channel: C, mut on_message: F) -> Result<WalkReport>
    where
        C: FnMut(&Arc<mcap::Channel<'static>>),
        F: FnMut(MessageRef<'_>) -> Result<()>,
    {
        let mut table = ChannelTable::from_summary(self.summary.as_ref());
        for c in table.channels() {
            on_channel(c);
        }
        let mut index = 0u64;
        let mut stopped: Option<RecordingError> = None;
        let mut walker = Walker::new(
            &mut table,
            stream_record_limit(self.bytes.len()),
            &mut on_channel,
            |channel: &Arc<mcap::Channel<'static>>, m: RawMessage<'_>| {
                deliver(&mut on_message, channel, m, &mut index, &mut stopped)
            },
        );
        let end = walker.data_section(&self.bytes[..self.data_limit]);
        if end.is_ok() {
            walker.finish();
        } else {
            drop(walker);
        }
        let end = match (end, stopped) {
            (_, Some(e)) => return Err(e),
            (Err(e), None) => return Err(self.walk_err(e)),
            // The end of the file is intact, so the data section cannot have been cut short: a
            // record running past it has a corrupt length (and nothing after it can be found).
            (Ok(WalkEnd::Cut { offset, reason }), None) if self.damaged_end.is_none() => {
                return Err(RecordingError::Corrupt {
                    path: self.path.clone(),
                    reason: format!(
                        "the data section (bytes {}..{}) ends inside a record: {reason} (at byte {offset})",
                        MAGIC.len(),
                        self.data_limit
                    ),
                });
            }
            (Ok(end), None) => end,
        };
        Ok(WalkReport { channels: table, end, messages: index })
    }

    /// Calls `f` for every message, in file order (chunk by chunk), not necessarily sorted by
    /// log time; the alignment stage sorts. Returning `Err` from `f` stops the iteration and
    /// is passed through.
    pub fn for_each_message<F>(&self, f: F) -> Result<u64>
    where
        F: FnMut(MessageRef<'_>) -> Result<()>,
    {
        self.for_each_message_via(self.read_path(), f)
    }

    /// Like [`for_each_message`](Self::for_each_message) but with the path chosen by the
    /// caller (used to check that both paths agree). [`ReadPath::Indexed`] follows the
    /// summary's chunk indexes (falling back to the walk when there are none) and sees only
    /// what is inside the indexed chunks plus the summary's channels.
    pub fn for_each_message_via<F>(&self, read_path: ReadPath, mut f: F) -> Result<u64>
    where
        F: FnMut(MessageRef<'_>) -> Result<()>,
    {
        let summary = match (read_path, &self.summary) {
            (ReadPath::Indexed, Some(s)) if !s.chunk_indexes.is_empty() => s,
            _ => return Ok(self.walk(|_| {}, f)?.messages),
        };
        let mut table = ChannelTable::from_summary(Some(summary));
        let mut index = 0u64;
        let mut stopped: Option<RecordingError> = None;
        let mut walker = Walker::new(
            &mut table,
            stream_record_limit(self.bytes.len()),
            |_: &Arc<mcap::Channel<'static>>| {},
            |channel: &Arc<mcap::Channel<'static>>, m: RawMessage<'_>| {
                deliver(&mut f, channel, m, &mut index, &mut stopped)
            },
        );
        for (ci, chunk) in summary.chunk_indexes.iter().enumerate() {
            let ctx = || {
                format!(
                    "reading chunk {ci} at byte offset {} (length {})",
                    chunk.chunk_start_offset, chunk.chunk_length
                )
            };
            check_chunk(&self.bytes, chunk).map_err(|e| match e {
                ChunkProblem::Corrupt(reason) => {
                    RecordingError::Corrupt { path: self.path.clone(), reason: format!("{}: {reason}", ctx()) }
                }
                ChunkProblem::TooLarge(value) => RecordingError::TooLarge {
                    path: self.path.clone(),
                    what: format!("{}: uncompressed chunk size", ctx()),
                    value,
                    limit: MAX_CHUNK_BYTES,
                },
            })?;
            let start = chunk.chunk_start_offset as usize;
            let end = start.saturating_add(chunk.chunk_length as usize).min(self.bytes.len());
            if let Err(e) = walker.chunk(&self.bytes[start..end], start) {
                drop(walker);
                return Err(stopped.unwrap_or_else(|| self.walk_err(e)));
            }
        }
        walker.finish();
        Ok(index)
    }
}

/// Why a recording had to be recovered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RecoveryCause {
    /// The file was cut short: no trailing magic, or its data section ends inside a record.
    Truncated,
    /// The file ends with the magic but its footer or summary section is unusable (bad CRC,
    /// offsets outside the file); the data section is whole.
    DamagedEnd,
}

impl RecoveryCause {
    /// The `recordings.error_kind` of a recovered file.
    pub fn error_kind(self) -> &'static str {
        match self {
            Self::Truncated => "truncated",
            Self::DamagedEnd => "damaged_end",
        }
    }
}

/// Hands one message of the walk to `f` as the `index`-th [`MessageRef`]; an error from `f` is
/// kept in `stopped` and stops the walk (returns false).
fn deliver<F>(
    f: &mut F,
    channel: &Arc<mcap::Channel<'static>>,
    m: RawMessage<'_>,
    index: &mut u64,
    stopped: &mut Option<RecordingError>,
) -> bool
where
    F: FnMut(MessageRef<'_>) -> Result<()>,
{
    let r = f(MessageRef {
        channel,
        sequence: m.sequence,
        log_time_ns: m.log_time_ns,
        publish_time_ns: m.publish_time_ns,
        index: *index,
        data: m.data,
    });
    *index += 1;
    r.map_err(|e| *stopped = Some(e)).is_ok()
}

/// How a recording was read when its end was damaged or its data section cut short.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Recovery {
    /// Why.
    pub cause: RecoveryCause,
    /// What was wrong and how the data was read.
    pub reason: String,
    /// Byte offset where reading stopped (the end of the last complete record), when the data
    /// section itself was cut; `None` when it was read to its DataEnd.
    pub offset: Option<u64>,
}

fn topic_summary(
    c: &mcap::Channel<'_>,
    n: u64,
    first: Option<u64>,
    last: Option<u64>,
    recording_span_ns: u64,
) -> TopicSummary {
    let rate_hz = match (first, last) {
        (Some(a), Some(b)) if n >= 2 && b > a => Some((n - 1) as f64 / ((b - a) as f64 * 1e-9)),
        (Some(_), Some(_)) => None,
        _ if n >= 2 && recording_span_ns > 0 => Some(n as f64 / (recording_span_ns as f64 * 1e-9)),
        _ => None,
    };
    TopicSummary {
        channel_id: c.id,
        topic: c.topic.clone(),
        message_encoding: c.message_encoding.clone(),
        schema_name: c.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default(),
        schema_encoding: c.schema.as_ref().map(|s| s.encoding.clone()).unwrap_or_default(),
        message_count: n,
        first_log_time_ns: first,
        last_log_time_ns: last,
        rate_hz,
    }
}

/// Checks the leading magic ourselves so the common failures (not an MCAP at all, an empty
/// file) get a message saying what was expected.
fn check_leading_magic(path: &Path, bytes: &[u8]) -> Result<()> {
    let not = |reason: String| RecordingError::NotMcap { path: path.to_path_buf(), reason };
    if bytes.is_empty() {
        return Err(RecordingError::Empty { path: path.to_path_buf() });
    }
    if bytes.len() < MAGIC.len() {
        return Err(not(format!("file is {} bytes long; expected at least the 8-byte MCAP magic", bytes.len())));
    }
    if &bytes[..MAGIC.len()] != MAGIC {
        return Err(not(format!(
            "expected leading magic {:02x?} (\"\\x89MCAP0\\r\\n\"), found {:02x?}",
            MAGIC,
            &bytes[..MAGIC.len()]
        )));
    }
    Ok(())
}

/// Whether the file ends with the magic (after at least the leading one).
fn has_trailing_magic(bytes: &[u8]) -> bool {
    bytes.len() >= 2 * MAGIC.len() && &bytes[bytes.len() - MAGIC.len()..] == MAGIC
}

/// Largest uncompressed chunk accepted (writers use 1-8 MiB chunks).
pub const MAX_CHUNK_BYTES: u64 = 1 << 30;

/// Smallest record length limit of the streaming path: a record inside a compressed
/// chunk may legitimately be longer than the (compressed) file.
pub const MIN_STREAM_RECORD_LIMIT: usize = 64 << 20;

/// Longest record the streaming path accepts in a file of `file_len` bytes: the file
/// size, but at least [`MIN_STREAM_RECORD_LIMIT`] and at most [`MAX_CHUNK_BYTES`].
pub fn stream_record_limit(file_len: usize) -> usize {
    file_len.clamp(MIN_STREAM_RECORD_LIMIT, MAX_CHUNK_BYTES as usize)
}

/// Largest recording accepted: the whole file is read into memory.
pub const MAX_FILE_BYTES: u64 = 4 << 30;

/// Cross-checks a chunk record against its index before the mcap crate
/// decompresses it: `Summary::stream_chunk` sizes its output buffer from the
/// chunk header without a limit, so a corrupt size would abort the process
/// with an allocation failure instead of returning an error.
fn check_chunk(bytes: &[u8], index: &mcap::records::ChunkIndex) -> std::result::Result<(), ChunkProblem> {
    check_chunk_layout(bytes, index)?;
    if index.uncompressed_size > MAX_CHUNK_BYTES {
        return Err(ChunkProblem::TooLarge(index.uncompressed_size));
    }
    Ok(())
}

/// Why a chunk is refused before decompression.
enum ChunkProblem {
    /// Inconsistent sizes or offsets.
    Corrupt(String),
    /// Declared uncompressed size above [`MAX_CHUNK_BYTES`].
    TooLarge(u64),
}

impl From<String> for ChunkProblem {
    fn from(s: String) -> Self {
        ChunkProblem::Corrupt(s)
    }
}

fn check_chunk_layout(bytes: &[u8], index: &mcap::records::ChunkIndex) -> std::result::Result<(), String> {
    let start = usize::try_from(index.chunk_start_offset).map_err(|_| "chunk offset out of range".to_string())?;
    let rd = |at: usize, n: usize| -> std::result::Result<&[u8], String> {
        at.checked_add(n)
            .and_then(|end| bytes.get(at..end))
            .ok_or_else(|| format!("expected a chunk record at byte {start}, file ends at {}", bytes.len()))
    };
    let u64_at = |at: usize| rd(at, 8).map(|b| u64::from_le_bytes(b.try_into().unwrap_or([0; 8])));
    if rd(start, 1)?[0] != 0x06 {
        return Err(format!("expected chunk opcode 0x06 at byte {start}, found {:#04x}", rd(start, 1)?[0]));
    }
    let body = start + 9;
    let uncompressed = u64_at(body + 16)?;
    let clen = u32::from_le_bytes(rd(body + 28, 4)?.try_into().unwrap_or([0; 4])) as usize;
    let compression = rd(body + 32, clen)?;
    let compressed = u64_at(body + 32 + clen)?;
    if uncompressed != index.uncompressed_size || compressed != index.compressed_size {
        return Err(format!(
            "chunk header sizes (uncompressed {uncompressed}, compressed {compressed}) disagree with the chunk index \
             ({}, {}); the file is corrupt",
            index.uncompressed_size, index.compressed_size
        ));
    }
    if compression.is_empty() && uncompressed != compressed {
        return Err(format!(
            "uncompressed chunk with compressed size {compressed} != uncompressed size {uncompressed}"
        ));
    }
    if compressed > bytes.len() as u64 {
        return Err(format!("chunk claims {compressed} compressed bytes in a {}-byte file", bytes.len()));
    }
    Ok(())
}
