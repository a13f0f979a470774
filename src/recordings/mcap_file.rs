//! Opening an MCAP file and summarising it.
//!
//! An MCAP file is `magic, Header, data section (messages, usually grouped in
//! compressed chunks), DataEnd, optional summary section (schemas, channels,
//! statistics, chunk indexes), Footer, magic`. When the summary exists we read
//! counts from its Statistics record and iterate messages chunk by chunk via the
//! chunk indexes ("indexed" path); otherwise we scan the whole file linearly
//! ("streaming" path). zstd, lz4 and uncompressed chunks are decompressed by the
//! `mcap` crate (its `zstd` and `lz4` features are enabled in Cargo.toml).
//!
//! The whole file is read into memory: the `mcap` readers work on `&[u8]`, and
//! drilling recordings are tens to hundreds of MB, which fits comfortably.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use sha2::{Digest, Sha256};

use super::error::{RecordingError, Result};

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
#[derive(Debug)]
pub struct McapFile {
    path: PathBuf,
    bytes: Vec<u8>,
    summary: Option<mcap::Summary>,
}

const MAGIC: &[u8] = mcap::MAGIC;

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
    pub fn from_bytes(path: impl Into<PathBuf>, bytes: Vec<u8>) -> Result<Self> {
        let path = path.into();
        check_framing(&path, &bytes)?;
        let summary = mcap::Summary::read(&bytes).map_err(|source| RecordingError::Mcap {
            path: path.clone(),
            context: "reading the summary section (footer, statistics, chunk indexes)".into(),
            source,
        })?;
        Ok(Self { path, bytes, summary })
    }

    /// File path (or label) of this recording.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Raw file bytes.
    pub fn bytes(&self) -> &[u8] {
        &self.bytes
    }

    /// The parsed summary section, if the file has one.
    pub fn mcap_summary(&self) -> Option<&mcap::Summary> {
        self.summary.as_ref()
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

    /// Which path [`for_each_message`](Self::for_each_message) takes.
    ///
    /// Indexed only when the summary has chunk indexes: an unchunked file with a
    /// summary has nothing to seek to, so it is streamed.
    pub fn read_path(&self) -> ReadPath {
        match &self.summary {
            Some(s) if !s.chunk_indexes.is_empty() => ReadPath::Indexed,
            _ => ReadPath::Streaming,
        }
    }

    fn mcap_err(&self, context: &str, source: mcap::McapError) -> RecordingError {
        RecordingError::Mcap { path: self.path.clone(), context: context.to_string(), source }
    }

    /// Header profile and library (first record of the file).
    fn header(&self) -> Result<(String, String)> {
        let mut found = None;
        self.scan_raw(|opcode, data| {
            if opcode == mcap::records::op::HEADER {
                found = Some(match mcap::parse_record(opcode, data) {
                    Ok(mcap::records::Record::Header(h)) => Ok((h.profile, h.library)),
                    Ok(_) => Ok((String::new(), String::new())),
                    Err(e) => Err(e),
                });
            }
            false
        })?;
        match found {
            Some(Ok(h)) => Ok(h),
            Some(Err(e)) => Err(self.mcap_err("reading the header record", e)),
            None => Err(RecordingError::NotMcap {
                path: self.path.clone(),
                reason: "expected a Header record right after the leading magic".into(),
            }),
        }
    }

    /// Raw records in file order (chunks flattened), bounded like [`Self::stream`], until
    /// `f` returns false. Only the records a caller asks for are parsed: `mcap::parse_record`
    /// (0.26) panics on some malformed records (an Attachment shorter than its header, found
    /// by the fuzz target), so parsing everything in passing is not safe.
    fn scan_raw(&self, mut f: impl FnMut(u8, &[u8]) -> bool) -> Result<()> {
        let mut reader = mcap::sans_io::LinearReader::new_with_options(
            mcap::sans_io::LinearReaderOptions::default()
                .with_record_length_limit(stream_record_limit(self.bytes.len())),
        );
        let mut rest = self.bytes.as_slice();
        while let Some(event) = reader.next_event() {
            match event.map_err(|e| self.mcap_err("scanning records", e))? {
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

    /// Summary using the Statistics record when present, else streaming counts.
    pub fn summary(&self) -> Result<RecordingSummary> {
        let stats = self.summary.as_ref().and_then(|s| s.stats.as_ref());
        match (self.summary.as_ref(), stats) {
            (Some(summary), Some(stats)) => {
                let (profile, library) = self.header()?;
                let span = stats.message_end_time.saturating_sub(stats.message_start_time);
                let mut topics: Vec<TopicSummary> = summary
                    .channels
                    .values()
                    .map(|c| {
                        let n = stats.channel_message_counts.get(&c.id).copied().unwrap_or(0);
                        topic_summary(c, n, None, None, span)
                    })
                    .collect();
                topics.sort_by_key(|t| t.channel_id);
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
                })
            }
            _ => self.streamed_summary(),
        }
    }

    /// Summary computed by reading every message (ignores summary statistics).
    ///
    /// Channels declared in the summary but never used in the data section are
    /// still listed (with zero messages), so both summaries list the same topics.
    pub fn streamed_summary(&self) -> Result<RecordingSummary> {
        let (profile, library) = self.header()?;
        // channel id -> (count, first, last)
        let mut seen: BTreeMap<u16, (u64, u64, u64)> = BTreeMap::new();
        let mut declared: BTreeMap<u16, Arc<mcap::Channel<'static>>> = BTreeMap::new();
        let mut total = 0u64;
        let (mut start, mut end) = (u64::MAX, 0u64);
        self.stream(
            |c| {
                declared.entry(c.id).or_insert_with(|| c.clone());
            },
            |msg| {
                total += 1;
                start = start.min(msg.log_time_ns);
                end = end.max(msg.log_time_ns);
                let entry = seen.entry(msg.channel.id).or_insert((0, u64::MAX, 0));
                entry.0 += 1;
                entry.1 = entry.1.min(msg.log_time_ns);
                entry.2 = entry.2.max(msg.log_time_ns);
                Ok(())
            },
        )?;
        if total == 0 {
            start = 0;
        }
        let span = end.saturating_sub(start);
        if let Some(summary) = &self.summary {
            for c in summary.channels.values() {
                declared.entry(c.id).or_insert_with(|| c.clone());
            }
        }
        let mut topics: Vec<TopicSummary> = declared
            .values()
            .map(|c| match seen.get(&c.id) {
                Some(&(n, first, last)) => topic_summary(c, n, Some(first), Some(last), span),
                None => topic_summary(c, 0, None, None, span),
            })
            .collect();
        topics.sort_by_key(|t| t.channel_id);
        Ok(RecordingSummary {
            path: self.path.clone(),
            recording_id: self.recording_id(),
            profile,
            library,
            start_log_time_ns: start,
            end_log_time_ns: end,
            message_count: total,
            count_source: CountSource::Streamed,
            has_summary: self.summary.is_some(),
            topics,
        })
    }

    /// Linear scan of the data section (chunks flattened) up to the DataEnd record:
    /// `on_channel` for every new Channel record, `on_message` for every message.
    ///
    /// Our own loop over the sans-io reader rather than `mcap::MessageStream`: that one
    /// (mcap 0.26, via `ChunkFlattener`) sets no record length limit, so a corrupt length
    /// inside a compressed chunk makes it reserve whatever the length says (an abort on a
    /// 2^61-byte allocation, found by the damaged-file test). Here every record is
    /// bounded by [`stream_record_limit`] and chunk CRCs are checked.
    fn stream<C, F>(&self, mut on_channel: C, mut on_message: F) -> Result<u64>
    where
        C: FnMut(&Arc<mcap::Channel<'static>>),
        F: FnMut(MessageRef<'_>) -> Result<()>,
    {
        let ctx = |index: u64| format!("streaming the data section (after {index} messages)");
        let mut reader = mcap::sans_io::LinearReader::new_with_options(
            mcap::sans_io::LinearReaderOptions::default()
                .with_validate_chunk_crcs(true)
                .with_record_length_limit(stream_record_limit(self.bytes.len())),
        );
        let mut channels = mcap::read::ChannelAccumulator::default();
        // Dense cache by channel id so a message costs no hash lookup or refcount.
        let mut by_id: Vec<Option<Arc<mcap::Channel<'static>>>> = Vec::new();
        let mut rest = self.bytes.as_slice();
        let mut index = 0u64;
        while let Some(event) = reader.next_event() {
            match event.map_err(|e| self.mcap_err(&ctx(index), e))? {
                mcap::sans_io::LinearReadEvent::ReadRequest(need) => {
                    let n = need.min(rest.len());
                    reader.insert(n).copy_from_slice(&rest[..n]);
                    reader.notify_read(n);
                    rest = &rest[n..];
                }
                mcap::sans_io::LinearReadEvent::Record { data, opcode } => match opcode {
                    mcap::records::op::SCHEMA | mcap::records::op::CHANNEL => {
                        let rec = mcap::parse_record(opcode, data).map_err(|e| self.mcap_err(&ctx(index), e))?;
                        let added = match rec {
                            mcap::records::Record::Schema { header, data } => {
                                channels.add_schema_from_slice(header, &data)
                            }
                            mcap::records::Record::Channel(c) => {
                                let id = c.id;
                                let known = by_id.get(id as usize).is_some_and(Option::is_some);
                                channels.add_channel(c).map(|()| {
                                    if let (false, Some(ch)) = (known, channels.get(id)) {
                                        let i = id as usize;
                                        if by_id.len() <= i {
                                            by_id.resize(i + 1, None);
                                        }
                                        on_channel(&ch);
                                        by_id[i] = Some(ch);
                                    }
                                })
                            }
                            _ => Ok(()),
                        };
                        added.map_err(|e| self.mcap_err(&ctx(index), e))?;
                    }
                    mcap::records::op::MESSAGE => {
                        let (h, payload) = parse_message_header(data).ok_or_else(|| RecordingError::Corrupt {
                            path: self.path.clone(),
                            reason: format!("{}: message record shorter than its 22-byte header", ctx(index)),
                        })?;
                        let channel = by_id.get(h.channel_id as usize).and_then(Option::as_ref).ok_or_else(|| {
                            self.mcap_err(&ctx(index), mcap::McapError::UnknownChannel(h.sequence, h.channel_id))
                        })?;
                        on_message(MessageRef {
                            channel,
                            sequence: h.sequence,
                            log_time_ns: h.log_time,
                            publish_time_ns: h.publish_time,
                            index,
                            data: payload,
                        })?;
                        index += 1;
                    }
                    mcap::records::op::DATA_END => break,
                    _ => {}
                },
            }
        }
        Ok(index)
    }

    /// Calls `f` for every message, via the indexed path when possible.
    ///
    /// Messages come in file order (chunk by chunk), not necessarily sorted by
    /// log time; the alignment stage sorts. Returning `Err` from `f` stops the
    /// iteration and is passed through.
    pub fn for_each_message<F>(&self, f: F) -> Result<u64>
    where
        F: FnMut(MessageRef<'_>) -> Result<()>,
    {
        self.for_each_message_via(self.read_path(), f)
    }

    /// Like [`for_each_message`](Self::for_each_message) but with the path
    /// chosen by the caller (used to check that both paths agree).
    /// [`ReadPath::Indexed`] falls back to streaming when the file has no chunk indexes.
    pub fn for_each_message_via<F>(&self, read_path: ReadPath, mut f: F) -> Result<u64>
    where
        F: FnMut(MessageRef<'_>) -> Result<()>,
    {
        let mut index = 0u64;
        match (read_path, &self.summary) {
            (ReadPath::Indexed, Some(summary)) if !summary.chunk_indexes.is_empty() => {
                let mut chunks: Vec<&mcap::records::ChunkIndex> = summary.chunk_indexes.iter().collect();
                chunks.sort_by_key(|c| c.chunk_start_offset);
                for (ci, chunk) in chunks.iter().enumerate() {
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
                    // Our own loop over the sans-io reader instead of
                    // `Summary::stream_chunk`: it bounds every record by the
                    // chunk's (validated) uncompressed size, so a corrupt record
                    // length cannot trigger a huge allocation, and payloads are
                    // borrowed from the decompressed chunk instead of copied.
                    // Both sizes are bounded: the uncompressed size by
                    // `check_chunk` (≤ MAX_CHUNK_BYTES), the record length by
                    // the file's real size, so a declared length cannot make
                    // the reader reserve more than that.
                    let limit = usize::try_from(chunk.uncompressed_size)
                        .unwrap_or(usize::MAX)
                        .max(usize::try_from(chunk.chunk_length).unwrap_or(usize::MAX).min(self.bytes.len()));
                    let mut reader = mcap::sans_io::LinearReader::new_with_options(
                        mcap::sans_io::LinearReaderOptions::default()
                            .with_skip_start_magic(true)
                            .with_skip_end_magic(true)
                            .with_validate_chunk_crcs(true)
                            .with_record_length_limit(limit),
                    );
                    let mut rest = &self.bytes[start..end];
                    while let Some(event) = reader.next_event() {
                        match event.map_err(|e| self.mcap_err(&ctx(), e))? {
                            mcap::sans_io::LinearReadEvent::ReadRequest(need) => {
                                let n = need.min(rest.len());
                                reader.insert(n).copy_from_slice(&rest[..n]);
                                reader.notify_read(n);
                                rest = &rest[n..];
                            }
                            mcap::sans_io::LinearReadEvent::Record { data, opcode } => {
                                if opcode != mcap::records::op::MESSAGE {
                                    continue;
                                }
                                let (h, payload) =
                                    parse_message_header(data).ok_or_else(|| RecordingError::Corrupt {
                                        path: self.path.clone(),
                                        reason: format!("{}: message record shorter than its 22-byte header", ctx()),
                                    })?;
                                let channel = summary.channels.get(&h.channel_id).ok_or_else(|| {
                                    self.mcap_err(&ctx(), mcap::McapError::UnknownChannel(h.sequence, h.channel_id))
                                })?;
                                f(MessageRef {
                                    channel,
                                    sequence: h.sequence,
                                    log_time_ns: h.log_time,
                                    publish_time_ns: h.publish_time,
                                    index,
                                    data: payload,
                                })?;
                                index += 1;
                            }
                        }
                    }
                }
            }
            _ => {
                index = self.stream(|_| {}, f)?;
            }
        }
        Ok(index)
    }
}

/// Message record body: channel id u16, sequence u32, log time u64, publish time u64, payload.
fn parse_message_header(data: &[u8]) -> Option<(mcap::records::MessageHeader, &[u8])> {
    let h = data.get(..22)?;
    let header = mcap::records::MessageHeader {
        channel_id: u16::from_le_bytes(h[0..2].try_into().ok()?),
        sequence: u32::from_le_bytes(h[2..6].try_into().ok()?),
        log_time: u64::from_le_bytes(h[6..14].try_into().ok()?),
        publish_time: u64::from_le_bytes(h[14..22].try_into().ok()?),
    };
    Some((header, &data[22..]))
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

/// Checks the magic bytes ourselves so the common failures (not an MCAP at
/// all, truncated download) get a message saying what was expected.
fn check_framing(path: &Path, bytes: &[u8]) -> Result<()> {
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
    if bytes.len() < 2 * MAGIC.len() || &bytes[bytes.len() - MAGIC.len()..] != MAGIC {
        return Err(not(format!(
            "expected trailing magic {:02x?} at the end of the {}-byte file; the file is probably \
             truncated (incomplete copy or recorder killed before closing)",
            MAGIC,
            bytes.len()
        )));
    }
    Ok(())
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
