//! Payload decoders: one numeric value (plus an optional header stamp) per message.
//!
//! Two message encodings are supported:
//!
//! * **JSON** (`message_encoding = "json"`, schema encoding `jsonschema`): the
//!   value is found by a dotted path, e.g. `motor.current` or `values.2` /
//!   `values[2]` (a numeric segment indexes an array).
//! * **ROS 2 CDR** (`message_encoding = "cdr"`, schema encoding `ros2msg`) for
//!   `std_msgs/msg/Float32`, `std_msgs/msg/Float64` (field `data`),
//!   `sensor_msgs/msg/Imu` (`linear_acceleration.z`, `angular_velocity.x`,
//!   `orientation.w`, ...) and `sensor_msgs/msg/JointState` (`velocity[i]`,
//!   `effort[name]`, `position[...]`; a numeric selector is an index, anything
//!   else a joint name). Old-style names without `/msg/` are accepted too.
//!
//! CDR layout: a 4-byte encapsulation header (`00 01 00 00` little endian,
//! `00 00 00 00` big endian), then the fields, each primitive aligned to its own
//! size *relative to the byte after the header*. Strings are a `u32` length that
//! includes the trailing NUL, then the bytes; sequences are a `u32` count then
//! the elements. `std_msgs/Header` is `builtin_interfaces/Time` (`i32 sec`,
//! `u32 nanosec`) followed by the `frame_id` string, so everything after a
//! header depends on the frame_id length -- hence the explicit alignment.
//!
//! Decoders work on byte slices and never panic on malformed input.

/// Why one message could not be decoded (recorded, the file continues).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DecodeError {
    /// The CDR payload ended before a field.
    #[error("CDR payload truncated: needed {need} bytes for {what} at offset {offset}, {len} available")]
    Truncated {
        /// What was being read.
        what: &'static str,
        /// Offset after the encapsulation header.
        offset: usize,
        /// Bytes needed.
        need: usize,
        /// Body length.
        len: usize,
    },
    /// Encapsulation header is not plain CDR.
    #[error("unsupported CDR encapsulation header {0:02x?}; expected 00 01 (LE) or 00 00 (BE)")]
    Encapsulation([u8; 2]),
    /// The JSON payload did not parse.
    #[error("invalid JSON: {0}")]
    Json(String),
    /// A JSON path segment is missing.
    #[error("field `{path}` not found (missing segment `{segment}`)")]
    MissingField {
        /// Full path.
        path: String,
        /// Segment that was not found.
        segment: String,
    },
    /// The value at the path is not a number.
    #[error("field `{path}` is not a number (found {found})")]
    NotNumeric {
        /// Full path.
        path: String,
        /// JSON type found.
        found: &'static str,
    },
    /// A JointState joint name is absent from the message.
    #[error("joint `{0}` not in JointState.name")]
    UnknownJoint(String),
    /// A JointState array is shorter than the selected index.
    #[error("JointState.{array} has {len} entries, index {index} requested")]
    IndexOutOfRange {
        /// Array name.
        array: &'static str,
        /// Array length.
        len: usize,
        /// Requested index.
        index: usize,
    },
    /// The mapping asked for the header stamp but the message has none.
    #[error("message has no header stamp (header.stamp.sec / nanosec)")]
    NoHeaderStamp,
}

/// Which `sensor_msgs/msg/Imu` number to extract.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ImuField {
    /// Index of the f64 after the header (orientation x,y,z,w = 0..4,
    /// angular_velocity = 13..16, linear_acceleration = 25..28).
    offset: usize,
    name: &'static str,
}

const IMU_FIELDS: &[(&str, usize)] = &[
    ("orientation.x", 0),
    ("orientation.y", 1),
    ("orientation.z", 2),
    ("orientation.w", 3),
    ("angular_velocity.x", 13),
    ("angular_velocity.y", 14),
    ("angular_velocity.z", 15),
    ("linear_acceleration.x", 25),
    ("linear_acceleration.y", 26),
    ("linear_acceleration.z", 27),
];

impl ImuField {
    /// Parses `linear_acceleration.z` etc.
    pub fn parse(s: &str) -> Option<Self> {
        IMU_FIELDS.iter().find(|(n, _)| *n == s).map(|&(name, offset)| Self { offset, name })
    }
    /// Field name.
    pub fn name(&self) -> &'static str {
        self.name
    }
}

/// Which `sensor_msgs/msg/JointState` array.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointArray {
    /// `position` (rad or m).
    Position,
    /// `velocity` (rad/s or m/s).
    Velocity,
    /// `effort` (N·m or N).
    Effort,
}

impl JointArray {
    fn name(self) -> &'static str {
        match self {
            Self::Position => "position",
            Self::Velocity => "velocity",
            Self::Effort => "effort",
        }
    }
}

/// Selects a joint by name or by index.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum JointSelector {
    /// Position in the arrays.
    Index(usize),
    /// Joint name looked up in `name[]` per message (names may be reordered).
    Name(String),
}

/// A decoder for one MCAP channel, chosen once per channel (see `plan`).
#[derive(Debug, Clone, PartialEq)]
pub enum Decoder {
    /// JSON message, value at a dotted path.
    Json {
        /// Path segments (`a.b[2]` → `a`, `b`, `2`).
        path: Vec<String>,
    },
    /// CDR `std_msgs/msg/Float64` `data`.
    CdrFloat64,
    /// CDR `std_msgs/msg/Float32` `data`.
    CdrFloat32,
    /// CDR `sensor_msgs/msg/Imu`.
    CdrImu(ImuField),
    /// CDR `sensor_msgs/msg/JointState`.
    CdrJointState {
        /// Which array.
        array: JointArray,
        /// Which joint.
        joint: JointSelector,
    },
}

/// One decoded value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Raw value in the message's own unit (unit conversion happens later).
    pub value: f64,
    /// `header.stamp` in ns since the epoch, when the message type has a header.
    pub header_stamp_ns: Option<i64>,
}

/// Why no decoder could be chosen for a channel.
#[derive(Debug, Clone, PartialEq)]
pub enum SelectError {
    /// Encoding / schema not handled.
    Unsupported,
    /// Schema handled but the field is not valid for it.
    BadField(String),
}

fn normalize_schema(name: &str) -> String {
    // `std_msgs/Float64` (ROS 1 / old rosbag2) == `std_msgs/msg/Float64`.
    match name.split_once('/') {
        Some((pkg, rest)) if !rest.contains('/') => format!("{pkg}/msg/{rest}"),
        _ => name.to_string(),
    }
}

/// Splits `a.b[2].c` into `a`, `b`, `2`, `c`.
pub fn split_path(path: &str) -> Vec<String> {
    let mut out = Vec::new();
    for part in path.split('.') {
        let mut rest = part;
        if let Some(i) = rest.find('[') {
            if i > 0 {
                out.push(rest[..i].to_string());
            }
            rest = &rest[i..];
            while let Some(stripped) = rest.strip_prefix('[') {
                match stripped.find(']') {
                    Some(j) => {
                        out.push(stripped[..j].to_string());
                        rest = &stripped[j + 1..];
                    }
                    None => {
                        out.push(stripped.to_string());
                        rest = "";
                    }
                }
            }
        } else {
            out.push(rest.to_string());
        }
    }
    out
}

impl Decoder {
    /// Picks the decoder for a channel from its encodings, schema name and the
    /// mapping's field.
    pub fn select(message_encoding: &str, schema_name: &str, field: &str) -> Result<Self, SelectError> {
        match message_encoding {
            "json" => {
                let path = split_path(field);
                if field.is_empty() || path.iter().any(|s| s.is_empty()) {
                    return Err(SelectError::BadField(format!("JSON path `{field}` has an empty segment")));
                }
                Ok(Self::Json { path })
            }
            "cdr" => match normalize_schema(schema_name).as_str() {
                "std_msgs/msg/Float64" | "std_msgs/msg/Float32" => {
                    if field != "data" {
                        return Err(SelectError::BadField(format!(
                            "{schema_name} has only the field `data`, mapping asks for `{field}`"
                        )));
                    }
                    Ok(if schema_name.ends_with("Float64") { Self::CdrFloat64 } else { Self::CdrFloat32 })
                }
                "sensor_msgs/msg/Imu" => ImuField::parse(field).map(Self::CdrImu).ok_or_else(|| {
                    let names: Vec<&str> = IMU_FIELDS.iter().map(|f| f.0).collect();
                    SelectError::BadField(format!("Imu field `{field}` not supported; use one of {}", names.join(", ")))
                }),
                "sensor_msgs/msg/JointState" => {
                    let bad = || {
                        SelectError::BadField(format!(
                            "JointState field `{field}` must be position[..], velocity[..] or effort[..] \
                             with a joint index or name"
                        ))
                    };
                    let (arr, sel) = field.split_once('[').ok_or_else(bad)?;
                    let sel = sel.strip_suffix(']').filter(|s| !s.is_empty()).ok_or_else(bad)?;
                    let array = match arr {
                        "position" => JointArray::Position,
                        "velocity" => JointArray::Velocity,
                        "effort" => JointArray::Effort,
                        _ => return Err(bad()),
                    };
                    let joint = match sel.parse::<usize>() {
                        Ok(i) => JointSelector::Index(i),
                        Err(_) => JointSelector::Name(sel.to_string()),
                    };
                    Ok(Self::CdrJointState { array, joint })
                }
                _ => Err(SelectError::Unsupported),
            },
            _ => Err(SelectError::Unsupported),
        }
    }

    /// Short human-readable name, used by the printable plan.
    pub fn describe(&self) -> String {
        match self {
            Self::Json { path } => format!("json path {}", path.join(".")),
            Self::CdrFloat64 => "cdr std_msgs/msg/Float64.data".into(),
            Self::CdrFloat32 => "cdr std_msgs/msg/Float32.data".into(),
            Self::CdrImu(f) => format!("cdr sensor_msgs/msg/Imu.{}", f.name()),
            Self::CdrJointState { array, joint } => match joint {
                JointSelector::Index(i) => format!("cdr sensor_msgs/msg/JointState.{}[{i}]", array.name()),
                JointSelector::Name(n) => format!("cdr sensor_msgs/msg/JointState.{}[name={n}]", array.name()),
            },
        }
    }

    /// Whether messages of this decoder carry a header stamp.
    pub fn has_header(&self) -> bool {
        matches!(self, Self::Json { .. } | Self::CdrImu(_) | Self::CdrJointState { .. })
    }

    /// Decodes one payload.
    pub fn decode(&self, data: &[u8]) -> Result<Sample, DecodeError> {
        match self {
            Self::Json { path } => super::json_path::decode_json(data, path),
            Self::CdrFloat64 => {
                let mut c = Cdr::new(data)?;
                Ok(Sample { value: c.f64("Float64.data")?, header_stamp_ns: None })
            }
            Self::CdrFloat32 => {
                let mut c = Cdr::new(data)?;
                Ok(Sample { value: c.f32("Float32.data")? as f64, header_stamp_ns: None })
            }
            Self::CdrImu(field) => {
                let mut c = Cdr::new(data)?;
                let stamp = c.header()?;
                let mut v = 0.0;
                // Walk all 37 f64 fields so a truncated message is an error even
                // when the requested field itself is present.
                for i in 0..37 {
                    let x = c.f64("Imu field")?;
                    if i == field.offset {
                        v = x;
                    }
                }
                Ok(Sample { value: v, header_stamp_ns: Some(stamp) })
            }
            Self::CdrJointState { array, joint } => {
                let mut c = Cdr::new(data)?;
                let stamp = c.header()?;
                let n_names = c.u32("JointState.name length")? as usize;
                let mut index = match joint {
                    JointSelector::Index(i) => Some(*i),
                    JointSelector::Name(_) => None,
                };
                for i in 0..n_names {
                    let name = c.string("JointState.name[i]")?;
                    if let JointSelector::Name(want) = joint
                        && index.is_none()
                        && name == want.as_bytes()
                    {
                        index = Some(i);
                    }
                }
                let index = index.ok_or_else(|| match joint {
                    JointSelector::Name(n) => DecodeError::UnknownJoint(n.clone()),
                    JointSelector::Index(_) => DecodeError::UnknownJoint(String::new()),
                })?;
                let skip = match array {
                    JointArray::Position => 0,
                    JointArray::Velocity => 1,
                    JointArray::Effort => 2,
                };
                for _ in 0..skip {
                    let n = c.u32("JointState array length")? as usize;
                    c.skip_f64s(n)?;
                }
                let n = c.u32("JointState array length")? as usize;
                if index >= n {
                    return Err(DecodeError::IndexOutOfRange { array: array.name(), len: n, index });
                }
                c.skip_f64s(index)?;
                Ok(Sample { value: c.f64("JointState value")?, header_stamp_ns: Some(stamp) })
            }
        }
    }
}

/// Minimal CDR cursor over the body after the encapsulation header (crate-visible for
/// [`crate::recordings::testing::cdr_walk`], which compares it with an independent decoder).
pub(crate) struct Cdr<'a> {
    body: &'a [u8],
    pos: usize,
    little: bool,
}

impl<'a> Cdr<'a> {
    pub(crate) fn new(data: &'a [u8]) -> Result<Self, DecodeError> {
        if data.len() < 4 {
            return Err(DecodeError::Truncated { what: "encapsulation header", offset: 0, need: 4, len: data.len() });
        }
        let little = match (data[0], data[1]) {
            (0, 1) => true,
            (0, 0) => false,
            (a, b) => return Err(DecodeError::Encapsulation([a, b])),
        };
        Ok(Self { body: &data[4..], pos: 0, little })
    }

    pub(crate) fn take(&mut self, n: usize, align: usize, what: &'static str) -> Result<&'a [u8], DecodeError> {
        let start = self.pos.div_ceil(align) * align;
        let end = start.checked_add(n).filter(|&e| e <= self.body.len()).ok_or(DecodeError::Truncated {
            what,
            offset: start,
            need: n,
            len: self.body.len(),
        })?;
        self.pos = end;
        Ok(&self.body[start..end])
    }

    pub(crate) fn u32(&mut self, what: &'static str) -> Result<u32, DecodeError> {
        let b: [u8; 4] = self.take(4, 4, what)?.try_into().map_err(|_| DecodeError::Truncated {
            what,
            offset: self.pos,
            need: 4,
            len: self.body.len(),
        })?;
        Ok(if self.little { u32::from_le_bytes(b) } else { u32::from_be_bytes(b) })
    }

    pub(crate) fn f32(&mut self, what: &'static str) -> Result<f32, DecodeError> {
        Ok(f32::from_bits(self.u32(what)?))
    }

    pub(crate) fn f64(&mut self, what: &'static str) -> Result<f64, DecodeError> {
        let b: [u8; 8] = self.take(8, 8, what)?.try_into().map_err(|_| DecodeError::Truncated {
            what,
            offset: self.pos,
            need: 8,
            len: self.body.len(),
        })?;
        Ok(if self.little { f64::from_le_bytes(b) } else { f64::from_be_bytes(b) })
    }

    fn skip_f64s(&mut self, n: usize) -> Result<(), DecodeError> {
        if n == 0 {
            return Ok(());
        }
        let bytes = n.checked_mul(8).ok_or(DecodeError::Truncated {
            what: "f64 sequence",
            offset: self.pos,
            need: usize::MAX,
            len: self.body.len(),
        })?;
        self.take(bytes, 8, "f64 sequence").map(|_| ())
    }

    /// Whether the payload is little endian (encapsulation `00 01`).
    pub(crate) fn little(&self) -> bool {
        self.little
    }

    /// (offset after the last field read, body length), both counted after the header.
    pub(crate) fn position(&self) -> (usize, usize) {
        (self.pos, self.body.len())
    }

    /// String bytes without the trailing NUL.
    pub(crate) fn string(&mut self, what: &'static str) -> Result<&'a [u8], DecodeError> {
        let n = self.u32(what)? as usize;
        let b = self.take(n, 1, what)?;
        Ok(b.strip_suffix(&[0]).unwrap_or(b))
    }

    /// `std_msgs/Header`; returns the stamp in ns.
    fn header(&mut self) -> Result<i64, DecodeError> {
        let sec = self.u32("header.stamp.sec")? as i32;
        let nsec = self.u32("header.stamp.nanosec")?;
        self.string("header.frame_id")?;
        Ok(sec as i64 * 1_000_000_000 + nsec as i64)
    }
}
