//! The two sections of an MCAP file, read the way the spec allows writers to lay them out.
//!
//! The `mcap` crate's `Summary::read` resolves every summary Channel against the schemas of the
//! summary alone, and its indexed reader knows only the summary's channels. Both are stricter
//! than the format: a Schema may be written once, early in the data section, and then referenced
//! by a Channel repeated in the summary (`rch` without `rsh`); a chunk-indexed file need not
//! repeat its channels in the summary at all (`chx` without `rch`), because each Channel record
//! precedes its messages inside the chunks. Files like these come from the official writers
//! (`repeat_channels = False`, `repeat_schemas = False`), so this module:
//!
//! * parses the summary section record by record ([`SummarySection::read`]), keeping Channel
//!   records whose schema it does not hold, to be resolved from the data section;
//! * walks the data section top-level record by top-level record ([`walk_data_section`]),
//!   decompressing chunks and resolving every Schema and Channel record wherever it appears
//!   ([`ChannelTable`]). The walk knows the byte offset of every record, so a file cut short
//!   (a recorder that died before writing its summary) is read up to its last complete record
//!   and the rest is reported, never half-decoded.

use std::collections::BTreeMap;
use std::sync::Arc;

use mcap::records::{self, op};

/// Length of the MCAP magic (`\x89MCAP0\r\n`).
pub(crate) const MAGIC_LEN: usize = 8;
/// Opcode (1 byte) and record length (8 bytes) in front of every record body.
const RECORD_PREFIX: usize = 9;
/// A Footer record: prefix, then summary start, summary offset start (u64 each) and CRC (u32).
pub(crate) const FOOTER_RECORD_LEN: usize = RECORD_PREFIX + 20;

/// What the summary section holds, as far as ingest needs it.
#[derive(Debug, Clone, Default)]
pub struct SummarySection {
    /// Byte offset of the first summary record.
    pub start: u64,
    /// Schema records of the summary.
    pub schemas: BTreeMap<u16, (records::SchemaHeader, Vec<u8>)>,
    /// Channel records of the summary (their schema may live in the data section only).
    pub channels: BTreeMap<u16, records::Channel>,
    /// The Statistics record, if the writer wrote one. Never trusted for counts: ingest counts
    /// the messages it reads and reports a disagreement.
    pub stats: Option<records::Statistics>,
    /// Chunk indexes, in file order of the chunks.
    pub chunk_indexes: Vec<records::ChunkIndex>,
    /// Metadata indexes.
    pub metadata_indexes: Vec<records::MetadataIndex>,
}

impl SummarySection {
    /// Parses the summary section of `bytes` (a whole file with both magics), if its Footer
    /// points at one; `Ok(None)` when the file has no summary (summary start 0).
    ///
    /// Records the section may hold but ingest does not use (attachment indexes, summary
    /// offsets, unknown opcodes) are skipped, as the spec asks readers to do.
    pub fn read(bytes: &[u8]) -> Result<Option<Self>, String> {
        let footer = read_footer(bytes)?;
        if footer.summary_start == 0 {
            return Ok(None);
        }
        let footer_at = bytes.len() - MAGIC_LEN - FOOTER_RECORD_LEN;
        let start = usize::try_from(footer.summary_start)
            .ok()
            .filter(|&s| s >= MAGIC_LEN && s <= footer_at)
            .ok_or_else(|| {
                format!(
                    "the footer says the summary section starts at byte {}, outside the data before the footer \
                     (bytes {MAGIC_LEN}..{footer_at})",
                    footer.summary_start
                )
            })?;
        // The CRC covers the summary section and the footer up to (not including) its CRC field.
        if footer.summary_crc != 0 {
            let crc = crc32fast::hash(&bytes[start..footer_at + RECORD_PREFIX + 16]);
            if crc != footer.summary_crc {
                return Err(format!(
                    "the summary section's CRC is {crc:#010x}, the footer says {:#010x}",
                    footer.summary_crc
                ));
            }
        }
        let mut out = SummarySection { start: footer.summary_start, ..Default::default() };
        let mut pos = start;
        while pos < footer_at {
            let rec = record_at(bytes, pos, footer_at).map_err(|e| format!("summary section: {e}"))?;
            let parse = |what: &str| {
                mcap::parse_record(rec.opcode, rec.body)
                    .map_err(|e| format!("summary section: {what} record at byte {pos}: {e}"))
            };
            match rec.opcode {
                op::SCHEMA => {
                    if let records::Record::Schema { header, data } = parse("Schema")? {
                        out.schemas.insert(header.id, (header, data.into_owned()));
                    }
                }
                op::CHANNEL => {
                    if let records::Record::Channel(c) = parse("Channel")? {
                        out.channels.insert(c.id, c);
                    }
                }
                op::STATISTICS => {
                    if let records::Record::Statistics(s) = parse("Statistics")? {
                        out.stats = Some(s);
                    }
                }
                op::CHUNK_INDEX => {
                    if let records::Record::ChunkIndex(c) = parse("ChunkIndex")? {
                        out.chunk_indexes.push(c);
                    }
                }
                op::METADATA_INDEX => {
                    if let records::Record::MetadataIndex(m) = parse("MetadataIndex")? {
                        out.metadata_indexes.push(m);
                    }
                }
                _ => {}
            }
            pos = rec.end;
        }
        out.chunk_indexes.sort_by_key(|c| c.chunk_start_offset);
        Ok(Some(out))
    }
}

/// The Footer record in front of the trailing magic.
fn read_footer(bytes: &[u8]) -> Result<records::Footer, String> {
    let at = bytes
        .len()
        .checked_sub(MAGIC_LEN + FOOTER_RECORD_LEN)
        .filter(|&a| a >= MAGIC_LEN)
        .ok_or_else(|| format!("the {}-byte file is too short to hold a Footer record", bytes.len()))?;
    let rec = &bytes[at..bytes.len() - MAGIC_LEN];
    let len = u64::from_le_bytes(rec[1..9].try_into().expect("8 bytes"));
    if rec[0] != op::FOOTER || len != 20 {
        return Err(format!(
            "expected a Footer record (opcode 0x02, length 20) at byte {at}, found opcode {:#04x} length {len}",
            rec[0]
        ));
    }
    let u64_at = |i: usize| u64::from_le_bytes(rec[i..i + 8].try_into().expect("8 bytes"));
    Ok(records::Footer {
        summary_start: u64_at(9),
        summary_offset_start: u64_at(17),
        summary_crc: u32::from_le_bytes(rec[25..29].try_into().expect("4 bytes")),
    })
}

/// One top-level record located in the file.
struct RawRecord<'a> {
    opcode: u8,
    body: &'a [u8],
    /// Offset just past the record.
    end: usize,
}

/// The record starting at `pos`, which must end by `limit`.
fn record_at(bytes: &[u8], pos: usize, limit: usize) -> Result<RawRecord<'_>, RecordCut> {
    if limit.saturating_sub(pos) < RECORD_PREFIX {
        return Err(RecordCut { at: pos, need: RECORD_PREFIX as u64, have: limit.saturating_sub(pos) });
    }
    let opcode = bytes[pos];
    let len = u64::from_le_bytes(bytes[pos + 1..pos + RECORD_PREFIX].try_into().expect("8 bytes"));
    let body_at = pos + RECORD_PREFIX;
    let have = limit - body_at;
    match usize::try_from(len).ok().filter(|&n| n <= have) {
        Some(n) => Ok(RawRecord { opcode, body: &bytes[body_at..body_at + n], end: body_at + n }),
        None => Err(RecordCut { at: pos, need: len.saturating_add(RECORD_PREFIX as u64), have: limit - pos }),
    }
}

/// A record that does not fit in the bytes left.
#[derive(Debug, Clone, Copy)]
struct RecordCut {
    at: usize,
    need: u64,
    have: usize,
}

impl std::fmt::Display for RecordCut {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "the record at byte {} needs {} bytes, only {} remain", self.at, self.need, self.have)
    }
}

/// Schemas and channels of a file, gathered from the summary and the data section.
///
/// A Channel whose schema has not been seen yet is kept pending and resolved when its Schema
/// record turns up; one still pending at the end is reported and read without a schema.
#[derive(Debug, Default)]
pub struct ChannelTable {
    schemas: BTreeMap<u16, Arc<mcap::Schema<'static>>>,
    pending: BTreeMap<u16, records::Channel>,
    /// Resolved channels, dense by channel id (one bounds-checked load per message).
    channels: Vec<Option<Arc<mcap::Channel<'static>>>>,
    /// Spec deviations met so far, for the `recordings.warnings` column.
    pub warnings: Vec<String>,
}

impl ChannelTable {
    /// A table seeded with the summary's schemas and channels.
    pub fn from_summary(summary: Option<&SummarySection>) -> Self {
        let mut t = ChannelTable::default();
        if let Some(s) = summary {
            for (header, data) in s.schemas.values() {
                t.add_schema(header.clone(), data);
            }
            for c in s.channels.values() {
                // A summary that contradicts itself is reported by the data-section walk.
                let _ = t.add_channel(c.clone());
            }
        }
        t
    }

    /// The resolved channel with this id.
    #[inline]
    pub fn get(&self, id: u16) -> Option<&Arc<mcap::Channel<'static>>> {
        self.channels.get(id as usize).and_then(Option::as_ref)
    }

    /// Every resolved channel, by id.
    pub fn channels(&self) -> impl Iterator<Item = &Arc<mcap::Channel<'static>>> {
        self.channels.iter().flatten()
    }

    /// Adds a Schema record; returns the pending channels it resolves.
    pub fn add_schema(&mut self, header: records::SchemaHeader, data: &[u8]) -> Vec<Arc<mcap::Channel<'static>>> {
        if header.id == 0 {
            self.warnings.push("a Schema record has id 0, which the spec reserves for \"no schema\"; ignored".into());
            return Vec::new();
        }
        let id = header.id;
        if self.schemas.contains_key(&id) {
            return Vec::new();
        }
        let schema =
            Arc::new(mcap::Schema { id, name: header.name, encoding: header.encoding, data: data.to_vec().into() });
        self.schemas.insert(id, schema);
        let ready: Vec<u16> = self.pending.iter().filter(|(_, c)| c.schema_id == id).map(|(&cid, _)| cid).collect();
        let mut resolved = Vec::new();
        for cid in ready {
            if let Some(c) = self.pending.remove(&cid) {
                resolved.extend(self.resolve(c, false));
            }
        }
        resolved
    }

    /// Adds a Channel record. Returns the channel when this record makes it known for the first
    /// time; `Err` when it contradicts an earlier record with the same id.
    pub fn add_channel(&mut self, c: records::Channel) -> Result<Option<Arc<mcap::Channel<'static>>>, String> {
        if let Some(known) = self.get(c.id) {
            let schema_id = known.schema.as_ref().map_or(0, |s| s.id);
            if known.topic != c.topic || known.message_encoding != c.message_encoding || schema_id != c.schema_id {
                return Err(format!(
                    "two Channel records with id {} disagree: topic `{}` encoding `{}` schema {} vs topic `{}` \
                     encoding `{}` schema {}",
                    c.id, known.topic, known.message_encoding, schema_id, c.topic, c.message_encoding, c.schema_id
                ));
            }
            return Ok(None);
        }
        if c.schema_id != 0 && !self.schemas.contains_key(&c.schema_id) {
            self.pending.insert(c.id, c);
            return Ok(None);
        }
        Ok(self.resolve(c, false))
    }

    /// A Channel record that a message needs now although its schema never appeared before it:
    /// resolved without a schema, with a warning.
    pub fn force_pending(&mut self, id: u16) -> Option<Arc<mcap::Channel<'static>>> {
        let c = self.pending.remove(&id)?;
        self.resolve(c, true)
    }

    /// Resolves every channel still pending (their schema never appeared) without a schema.
    pub fn finish(&mut self) -> Vec<Arc<mcap::Channel<'static>>> {
        let ids: Vec<u16> = self.pending.keys().copied().collect();
        ids.into_iter().filter_map(|id| self.force_pending(id)).collect()
    }

    fn resolve(&mut self, c: records::Channel, missing_schema: bool) -> Option<Arc<mcap::Channel<'static>>> {
        let schema = self.schemas.get(&c.schema_id).cloned();
        if missing_schema {
            self.warnings.push(format!(
                "channel {} (topic `{}`) references schema {}, which no Schema record in the file defines; read \
                 without a schema",
                c.id, c.topic, c.schema_id
            ));
        }
        let ch = Arc::new(mcap::Channel {
            id: c.id,
            topic: c.topic,
            schema,
            message_encoding: c.message_encoding,
            metadata: c.metadata,
        });
        let i = c.id as usize;
        if self.channels.len() <= i {
            self.channels.resize(i + 1, None);
        }
        self.channels[i] = Some(ch.clone());
        Some(ch)
    }
}

/// One Message record, as the walk hands it over.
#[derive(Debug, Clone, Copy)]
pub struct RawMessage<'a> {
    /// Channel id from the record header.
    pub channel_id: u16,
    /// Publisher sequence number.
    pub sequence: u32,
    /// Log time, ns.
    pub log_time_ns: u64,
    /// Publish time, ns.
    pub publish_time_ns: u64,
    /// Payload.
    pub data: &'a [u8],
}

/// Message record body: channel id u16, sequence u32, log time u64, publish time u64, payload.
pub(crate) fn parse_message(data: &[u8]) -> Option<RawMessage<'_>> {
    let h = data.get(..22)?;
    Some(RawMessage {
        channel_id: u16::from_le_bytes(h[0..2].try_into().ok()?),
        sequence: u32::from_le_bytes(h[2..6].try_into().ok()?),
        log_time_ns: u64::from_le_bytes(h[6..14].try_into().ok()?),
        publish_time_ns: u64::from_le_bytes(h[14..22].try_into().ok()?),
        data: &data[22..],
    })
}

/// How a walk of the data section ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum WalkEnd {
    /// At the DataEnd record (or, in a file without one, at the first summary record).
    Complete,
    /// The bytes ran out before the data section ended: `offset` is where the last complete
    /// record ended, `reason` says what was cut.
    Cut {
        /// Byte offset up to which records were read.
        offset: u64,
        /// What was cut (a record header, a chunk, ...).
        reason: String,
    },
}

/// A failure of the walk that is not a clean cut: bad CRC, undecompressible chunk, a record
/// longer than allowed.
#[derive(Debug)]
pub enum WalkError {
    /// The mcap crate rejected a chunk (CRC, compression, record framing inside it).
    Mcap {
        /// What was being read, with the byte offset.
        context: String,
        /// The crate's error.
        source: mcap::McapError,
    },
    /// The structure is inconsistent.
    Corrupt(String),
    /// A chunk declares more than [`super::mcap_file::MAX_CHUNK_BYTES`] uncompressed bytes.
    TooLarge {
        /// What was measured, with the byte offset.
        what: String,
        /// The declared value.
        value: u64,
    },
    /// A callback asked to stop (its error is passed through by the caller).
    Stopped,
}

/// Walks data-section records: Schema and Channel records go into the [`ChannelTable`]
/// (wherever they are, inside chunks or not), each Message goes to `on_message` with its
/// resolved channel, and `on_channel` sees each channel once, when it becomes known.
/// `on_message` returns false to stop the walk ([`WalkError::Stopped`]).
pub(crate) struct Walker<'t, C, M> {
    table: &'t mut ChannelTable,
    /// Bound on the length of any record inside a chunk.
    record_limit: usize,
    /// Messages on channel ids no Channel record declared (count per id).
    unknown: BTreeMap<u16, u64>,
    /// Decompressed records of the chunk being walked, reused from chunk to chunk.
    chunk_buf: Vec<u8>,
    /// zstd context, reused from chunk to chunk.
    zstd: Option<zstd::bulk::Decompressor<'static>>,
    on_channel: C,
    on_message: M,
}

impl<'t, C, M> Walker<'t, C, M>
where
    C: FnMut(&Arc<mcap::Channel<'static>>),
    M: FnMut(&Arc<mcap::Channel<'static>>, RawMessage<'_>) -> bool,
{
    /// A walker over `table`; `record_limit` bounds the uncompressed length of a record.
    pub(crate) fn new(table: &'t mut ChannelTable, record_limit: usize, on_channel: C, on_message: M) -> Self {
        Walker {
            table,
            record_limit,
            unknown: BTreeMap::new(),
            chunk_buf: Vec::new(),
            zstd: None,
            on_channel,
            on_message,
        }
    }

    /// Walks the data section of a whole file (`bytes` from the leading magic on) up to its
    /// DataEnd record. A file cut short is not an error: the walk stops after the last
    /// complete record and says where ([`WalkEnd::Cut`]).
    pub(crate) fn data_section(&mut self, bytes: &[u8]) -> Result<WalkEnd, WalkError> {
        let mut pos = MAGIC_LEN;
        loop {
            if pos == bytes.len() {
                let reason = "the file ends without a DataEnd record".to_string();
                return Ok(WalkEnd::Cut { offset: pos as u64, reason });
            }
            let rec = match record_at(bytes, pos, bytes.len()) {
                Ok(r) => r,
                Err(cut) => {
                    let what = match bytes[pos] {
                        op::CHUNK => "chunk",
                        op::MESSAGE => "message",
                        _ => "record",
                    };
                    let reason = format!("incomplete {what} at the end of the file ({cut}); dropped");
                    return Ok(WalkEnd::Cut { offset: pos as u64, reason });
                }
            };
            match rec.opcode {
                op::CHUNK => self.chunk(&bytes[pos..rec.end], pos)?,
                op::DATA_END => return Ok(WalkEnd::Complete),
                // No DataEnd: the summary (or the footer) starts here.
                op::FOOTER
                | op::CHUNK_INDEX
                | op::ATTACHMENT_INDEX
                | op::STATISTICS
                | op::METADATA_INDEX
                | op::SUMMARY_OFFSET => {
                    self.table.warnings.push(format!(
                        "the data section has no DataEnd record (summary record {:#04x} at byte {pos})",
                        rec.opcode
                    ));
                    return Ok(WalkEnd::Complete);
                }
                opcode => self.record(opcode, rec.body, &|| format!("record at byte {pos}"))?,
            }
            pos = rec.end;
        }
    }

    /// Decompresses one Chunk record (`chunk` = opcode, length and body, found at byte `at`)
    /// and walks its records.
    ///
    /// zstd and uncompressed chunks are decompressed in one call into a buffer reused from
    /// chunk to chunk, their CRC checked over the whole, and their records walked in place. The
    /// `mcap` crate's streaming reader decompresses record by record through a ring buffer,
    /// which made decompression and its bookkeeping the largest part of a JSON recording's read
    /// time. Other compressions (lz4) go through that reader.
    pub(crate) fn chunk(&mut self, chunk: &[u8], at: usize) -> Result<(), WalkError> {
        let ctx = || format!("chunk at byte {at}");
        let uncompressed = chunk_uncompressed_size(chunk)
            .ok_or_else(|| WalkError::Corrupt(format!("{}: header shorter than its fields", ctx())))?;
        if uncompressed > super::mcap_file::MAX_CHUNK_BYTES {
            return Err(WalkError::TooLarge { what: format!("{}: uncompressed size", ctx()), value: uncompressed });
        }
        let mcap_err = |source| WalkError::Mcap { context: format!("reading the {}", ctx()), source };
        let (header, compressed) = match mcap::parse_record(op::CHUNK, &chunk[RECORD_PREFIX..]).map_err(mcap_err)? {
            records::Record::Chunk { header, data } => (header, data),
            _ => unreachable!("a chunk opcode parses as a chunk"),
        };
        // Bounded above by MAX_CHUNK_BYTES, so this fits.
        let size = uncompressed as usize;
        let mut buf = std::mem::take(&mut self.chunk_buf);
        let records: &[u8] = match header.compression.as_str() {
            "" => &compressed,
            "zstd" => {
                if self.zstd.is_none() {
                    self.zstd = Some(zstd::bulk::Decompressor::new().map_err(|e| mcap_err(e.into()))?);
                }
                let zstd = self.zstd.as_mut().expect("created above");
                buf.clear();
                buf.reserve(size);
                // Writes at most `size` bytes: a frame that holds more is an error, not a reallocation.
                zstd.decompress_to_buffer(&compressed[..], &mut buf).map_err(|e| {
                    mcap_err(mcap::McapError::DecompressionError(format!(
                        "{e} (the chunk declares {uncompressed} uncompressed bytes)"
                    )))
                })?;
                &buf
            }
            _ => {
                drop(compressed);
                self.chunk_buf = buf;
                return self.streamed_chunk(chunk, &ctx);
            }
        };
        if records.len() as u64 != uncompressed {
            return Err(mcap_err(mcap::McapError::DecompressionError(format!(
                "the chunk's records are {} bytes, its header declares {uncompressed}",
                records.len()
            ))));
        }
        if header.uncompressed_crc != 0 {
            let calculated = crc32fast::hash(records);
            if calculated != header.uncompressed_crc {
                return Err(mcap_err(mcap::McapError::BadChunkCrc { saved: header.uncompressed_crc, calculated }));
            }
        }
        let mut pos = 0;
        let walked = loop {
            if pos == records.len() {
                break Ok(());
            }
            let rec = match record_at(records, pos, records.len()) {
                Ok(r) => r,
                Err(cut) => break Err(WalkError::Corrupt(format!("{}: {cut} inside the chunk", ctx()))),
            };
            if let Err(e) = self.record(rec.opcode, rec.body, &ctx) {
                break Err(e);
            }
            pos = rec.end;
        };
        drop(compressed);
        self.chunk_buf = buf;
        walked
    }

    /// A chunk whose compression only the `mcap` crate's streaming reader decodes.
    fn streamed_chunk(&mut self, chunk: &[u8], ctx: &dyn Fn() -> String) -> Result<(), WalkError> {
        let uncompressed = chunk_uncompressed_size(chunk).expect("checked by the caller");
        // Every record inside is bounded by the chunk's declared size (itself bounded above), so
        // a corrupt record length cannot make the reader reserve more.
        let limit = usize::try_from(uncompressed).unwrap_or(usize::MAX).max(self.record_limit.min(chunk.len()));
        let mut reader = mcap::sans_io::LinearReader::new_with_options(
            mcap::sans_io::LinearReaderOptions::default()
                .with_skip_start_magic(true)
                .with_skip_end_magic(true)
                .with_validate_chunk_crcs(true)
                .with_record_length_limit(limit),
        );
        let mut rest = chunk;
        while let Some(event) = reader.next_event() {
            match event.map_err(|source| WalkError::Mcap { context: format!("reading the {}", ctx()), source })? {
                mcap::sans_io::LinearReadEvent::ReadRequest(need) => {
                    let n = need.min(rest.len());
                    reader.insert(n).copy_from_slice(&rest[..n]);
                    reader.notify_read(n);
                    rest = &rest[n..];
                }
                mcap::sans_io::LinearReadEvent::Record { data, opcode } => self.record(opcode, data, ctx)?,
            }
        }
        Ok(())
    }

    /// One record of the data section, top level or inside a chunk.
    fn record(&mut self, opcode: u8, body: &[u8], at: &dyn Fn() -> String) -> Result<(), WalkError> {
        match opcode {
            op::MESSAGE => {
                let m = parse_message(body).ok_or_else(|| {
                    WalkError::Corrupt(format!("{}: message record shorter than its 22-byte header", at()))
                })?;
                if self.table.get(m.channel_id).is_none() {
                    match self.table.force_pending(m.channel_id) {
                        Some(c) => (self.on_channel)(&c),
                        None => {
                            *self.unknown.entry(m.channel_id).or_default() += 1;
                            return Ok(());
                        }
                    }
                }
                // Borrowed, not cloned: a message costs no reference-count traffic.
                let channel = self.table.get(m.channel_id).expect("resolved above");
                if !(self.on_message)(channel, m) {
                    return Err(WalkError::Stopped);
                }
            }
            op::SCHEMA => match mcap::parse_record(opcode, body) {
                Ok(records::Record::Schema { header, data }) => {
                    for c in self.table.add_schema(header, &data) {
                        (self.on_channel)(&c);
                    }
                }
                Ok(_) => {}
                Err(source) => {
                    return Err(WalkError::Mcap { context: format!("reading the Schema {}", at()), source });
                }
            },
            op::CHANNEL => match mcap::parse_record(opcode, body) {
                Ok(records::Record::Channel(c)) => match self.table.add_channel(c) {
                    Ok(Some(c)) => (self.on_channel)(&c),
                    Ok(None) => {}
                    Err(e) => return Err(WalkError::Corrupt(format!("{}: {e}", at()))),
                },
                Ok(_) => {}
                Err(source) => {
                    return Err(WalkError::Mcap { context: format!("reading the Channel {}", at()), source });
                }
            },
            // Header, message indexes, attachments, metadata and unknown opcodes carry no messages.
            _ => {}
        }
        Ok(())
    }

    /// Ends the walk: channels whose schema never appeared are resolved without one (and
    /// reported, `on_channel` sees them), and messages on undeclared channels are reported.
    pub(crate) fn finish(mut self) {
        for c in self.table.finish() {
            (self.on_channel)(&c);
        }
        for (id, n) in std::mem::take(&mut self.unknown) {
            self.table.warnings.push(format!(
                "{n} messages on channel id {id}, which no Channel record before them declares; skipped"
            ));
        }
    }
}

/// The `uncompressed_size` field of a Chunk record (opcode, length, then the header).
fn chunk_uncompressed_size(chunk: &[u8]) -> Option<u64> {
    let at = RECORD_PREFIX + 16;
    Some(u64::from_le_bytes(chunk.get(at..at + 8)?.try_into().ok()?))
}
