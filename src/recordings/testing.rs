//! Test support (hidden from the docs): an MCAP writer for synthetic JSON and
//! ROS 2 CDR recordings with any compression, with or without a summary
//! section / chunks. Used by the unit tests, the integration tests and the
//! fixture/benchmark generators; not part of the library API. Its functions
//! panic on writer errors, which only a bug here can cause (they write to memory).
#![allow(missing_docs)]

use std::collections::BTreeMap;
use std::io::Cursor;

use mcap::records::MessageHeader;
use mcap::{Compression, WriteOptions};

/// Compression of the test file's chunks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Comp {
    None,
    Zstd,
    Lz4,
}

/// File layout variants.
#[derive(Debug, Clone, Copy)]
pub struct Layout {
    pub comp: Comp,
    /// Emit the summary section (statistics, chunk indexes).
    pub summary: bool,
    /// Group messages in chunks.
    pub chunks: bool,
}

impl Layout {
    pub const ALL: [Layout; 7] = [
        Layout { comp: Comp::None, summary: true, chunks: true },
        Layout { comp: Comp::Zstd, summary: true, chunks: true },
        Layout { comp: Comp::Lz4, summary: true, chunks: true },
        Layout { comp: Comp::Zstd, summary: false, chunks: true },
        Layout { comp: Comp::Lz4, summary: false, chunks: true },
        Layout { comp: Comp::None, summary: true, chunks: false },
        Layout { comp: Comp::None, summary: false, chunks: false },
    ];
}

/// A message kind the helper can encode.
#[derive(Debug, Clone)]
pub enum Payload {
    /// JSON `{"value": v, "header": {...}}` object (schema `drilltwin/Scalar`).
    Json(f64),
    Float64(f64),
    Float32(f32),
    Imu {
        frame_id: String,
        stamp_ns: i64,
        lin_acc: [f64; 3],
        ang_vel: [f64; 3],
        orient: [f64; 4],
    },
    JointState {
        frame_id: String,
        stamp_ns: i64,
        names: Vec<String>,
        position: Vec<f64>,
        velocity: Vec<f64>,
        effort: Vec<f64>,
    },
    /// Arbitrary bytes on the channel's encoding (to provoke decode failures).
    Raw(Vec<u8>),
}

/// (schema name, schema encoding, message encoding, schema text) for a kind name.
fn kind_schema(kind: &str) -> (&'static str, &'static str, &'static str, &'static [u8]) {
    match kind {
        "json" => {
            ("drilltwin/Scalar", "jsonschema", "json", br#"{"type":"object","properties":{"value":{"type":"number"}}}"#)
        }
        "float64" => ("std_msgs/msg/Float64", "ros2msg", "cdr", b"float64 data"),
        "float32" => ("std_msgs/msg/Float32", "ros2msg", "cdr", b"float32 data"),
        "imu" => ("sensor_msgs/msg/Imu", "ros2msg", "cdr", b"std_msgs/Header header\n..."),
        "joint_state" => (
            "sensor_msgs/msg/JointState",
            "ros2msg",
            "cdr",
            b"std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort",
        ),
        _ => ("unknown/msg/Thing", "ros2msg", "cdr", b""),
    }
}

/// Little-endian CDR encoder; alignment relative to the byte after the
/// 4-byte encapsulation header.
pub struct CdrWriter {
    buf: Vec<u8>,
}

#[allow(clippy::new_without_default)]
impl CdrWriter {
    pub fn new() -> Self {
        Self { buf: vec![0x00, 0x01, 0x00, 0x00] }
    }
    fn align(&mut self, n: usize) {
        while !(self.buf.len() - 4).is_multiple_of(n) {
            self.buf.push(0);
        }
    }
    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn i32(&mut self, v: i32) {
        self.u32(v as u32);
    }
    pub fn f32(&mut self, v: f32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }
    pub fn f64_seq(&mut self, v: &[f64]) {
        self.u32(v.len() as u32);
        for &x in v {
            self.f64(x);
        }
    }
    pub fn header(&mut self, stamp_ns: i64, frame_id: &str) {
        self.i32(stamp_ns.div_euclid(1_000_000_000) as i32);
        self.u32(stamp_ns.rem_euclid(1_000_000_000) as u32);
        self.string(frame_id);
    }
    pub fn finish(self) -> Vec<u8> {
        self.buf
    }
}

/// Serializes one payload.
pub fn encode(p: &Payload) -> Vec<u8> {
    match p {
        Payload::Json(v) => format!(r#"{{"header":{{"stamp":{{"sec":1,"nanosec":5}}}},"value":{v:?}}}"#).into_bytes(),
        Payload::Float64(v) => {
            let mut w = CdrWriter::new();
            w.f64(*v);
            w.finish()
        }
        Payload::Float32(v) => {
            let mut w = CdrWriter::new();
            w.f32(*v);
            w.finish()
        }
        Payload::Imu { frame_id, stamp_ns, lin_acc, ang_vel, orient } => {
            let mut w = CdrWriter::new();
            w.header(*stamp_ns, frame_id);
            for &x in orient {
                w.f64(x);
            }
            for i in 0..9 {
                w.f64(i as f64 * 0.01);
            }
            for &x in ang_vel {
                w.f64(x);
            }
            for i in 0..9 {
                w.f64(-(i as f64));
            }
            for &x in lin_acc {
                w.f64(x);
            }
            for i in 0..9 {
                w.f64(i as f64 + 100.0);
            }
            w.finish()
        }
        Payload::JointState { frame_id, stamp_ns, names, position, velocity, effort } => {
            let mut w = CdrWriter::new();
            w.header(*stamp_ns, frame_id);
            w.u32(names.len() as u32);
            for n in names {
                w.string(n);
            }
            w.f64_seq(position);
            w.f64_seq(velocity);
            w.f64_seq(effort);
            w.finish()
        }
        Payload::Raw(b) => b.clone(),
    }
}

/// One channel of a synthetic recording: topic, kind, and (log_time_ns, payload).
pub struct TestChannel {
    pub topic: String,
    pub kind: &'static str,
    pub messages: Vec<(u64, Payload)>,
}

/// Writes the channels (messages interleaved by time) into an MCAP byte vector.
pub fn write_mcap(channels: &[TestChannel], layout: Layout) -> Vec<u8> {
    write_mcap_with_metadata(channels, layout, &[])
}

/// [`write_mcap`] plus Metadata records `(name, key/value pairs)`.
pub fn write_mcap_with_metadata(
    channels: &[TestChannel],
    layout: Layout,
    metadata: &[(&str, &[(&str, &str)])],
) -> Vec<u8> {
    let comp = match layout.comp {
        Comp::None => None,
        Comp::Zstd => Some(Compression::Zstd),
        Comp::Lz4 => Some(Compression::Lz4),
    };
    let mut opts = WriteOptions::new()
        .compression(comp)
        .profile("ros2")
        .library("drilltwin-test")
        .use_chunks(layout.chunks)
        // Small chunks so multi-chunk files are exercised.
        .chunk_size(Some(4096));
    if !layout.summary {
        opts = opts
            .emit_summary_records(false)
            .emit_summary_offsets(false)
            .emit_statistics(false)
            .emit_chunk_indexes(false)
            .emit_message_indexes(false)
            .emit_attachment_indexes(false)
            .emit_metadata_indexes(false);
    }
    let mut w = opts.create(Cursor::new(Vec::new())).expect("writer");
    let mut ids = Vec::new();
    for c in channels {
        let (name, senc, menc, text) = kind_schema(c.kind);
        let sid = w.add_schema(name, senc, text).expect("schema");
        ids.push(w.add_channel(sid, &c.topic, menc, &BTreeMap::new()).expect("channel"));
    }
    let mut all: Vec<(u64, usize, u32, Vec<u8>)> = Vec::new();
    for (ci, c) in channels.iter().enumerate() {
        for (seq, (t, p)) in c.messages.iter().enumerate() {
            all.push((*t, ci, seq as u32, encode(p)));
        }
    }
    all.sort_by_key(|m| (m.0, m.1));
    for (t, ci, seq, data) in all {
        let h = MessageHeader { channel_id: ids[ci], sequence: seq, log_time: t, publish_time: t };
        w.write_to_known_channel(&h, &data).expect("write");
    }
    for (name, pairs) in metadata {
        let metadata = pairs.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
        w.write_metadata(&mcap::records::Metadata { name: name.to_string(), metadata }).expect("metadata");
    }
    w.finish().expect("finish");
    w.into_inner().into_inner()
}

/// A ROS 2 primitive field type, for [`cdr_walk`]. `byte` and `char` are `U8` in ROS 2.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CdrPrim {
    Bool,
    U8,
    I8,
    U16,
    I16,
    U32,
    I32,
    U64,
    I64,
    F32,
    F64,
    Str,
}

/// A value read by [`cdr_walk`]: integers widened, floats as the bits of the f64 they decode to
/// (a float32 widened exactly), strings without the trailing NUL.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CdrValue {
    Bool(bool),
    Int(i128),
    F64Bits(u64),
    Str(String),
}

/// Reads the flat field list `layout` from a CDR payload with the ingest's own CDR cursor
/// (`decode::Cdr`: encapsulation header, alignment relative to the byte after it, string length
/// including the NUL), so that its primitives can be compared with an independent decoder on
/// other recorders' messages. Returns the values and (offset after the last field, body length).
/// The 1-, 2- and 8-byte integers are read here with the cursor's `take` and byte order; `u32`,
/// `f32`, `f64` and strings are the cursor's own readers, used by the production decoders.
pub fn cdr_walk(data: &[u8], layout: &[CdrPrim]) -> Result<(Vec<CdrValue>, (usize, usize)), super::DecodeError> {
    use super::decode::Cdr;
    let mut c = Cdr::new(data)?;
    let mut out = Vec::with_capacity(layout.len());
    fn uint(c: &mut Cdr<'_>, n: usize) -> Result<u64, super::DecodeError> {
        let little = c.little();
        let b = c.take(n, n, "integer")?;
        let mut v = 0u64;
        for i in 0..n {
            let byte = if little { b[n - 1 - i] } else { b[i] };
            v = (v << 8) | byte as u64;
        }
        Ok(v)
    }
    for p in layout {
        out.push(match p {
            CdrPrim::Bool => CdrValue::Bool(uint(&mut c, 1)? != 0),
            CdrPrim::U8 => CdrValue::Int(uint(&mut c, 1)? as i128),
            CdrPrim::I8 => CdrValue::Int(uint(&mut c, 1)? as u8 as i8 as i128),
            CdrPrim::U16 => CdrValue::Int(uint(&mut c, 2)? as i128),
            CdrPrim::I16 => CdrValue::Int(uint(&mut c, 2)? as u16 as i16 as i128),
            CdrPrim::U32 => CdrValue::Int(c.u32("u32")? as i128),
            CdrPrim::I32 => CdrValue::Int(c.u32("i32")? as i32 as i128),
            CdrPrim::U64 => CdrValue::Int(uint(&mut c, 8)? as i128),
            CdrPrim::I64 => CdrValue::Int(uint(&mut c, 8)? as i64 as i128),
            CdrPrim::F32 => CdrValue::F64Bits((c.f32("f32")? as f64).to_bits()),
            CdrPrim::F64 => CdrValue::F64Bits(c.f64("f64")?.to_bits()),
            CdrPrim::Str => CdrValue::Str(String::from_utf8_lossy(c.string("string")?).into_owned()),
        });
    }
    Ok((out, c.position()))
}
