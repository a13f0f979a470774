//! Writing simulated runs as MCAP recordings (the `export_mcap` stage and `drilltwin export-mcap`).
//!
//! One file per run. Every series becomes one JSON channel (`message_encoding = "json"`,
//! schema encoding `jsonschema`) whose messages are `{"value": <number>}` in the series' SI
//! unit (schema `drilltwin.Scalar`), or in the unit a rig records it in (the export's `units`,
//! schema `drilltwin.ScalarInUnit`); the unit and quantity are also in the channel metadata (`unit`, `quantity`), so a
//! viewer such as Foxglove shows them. Messages are interleaved in time order and stored in
//! zstd chunks; the summary section (schemas, channels, statistics, chunk and metadata
//! indexes) is always written, so readers can seek and count without scanning. A Metadata
//! record named [`RUN_METADATA`] carries the run's identity (run id, label, scenario, ...).
//!
//! Log time of sample `k` = `epoch_ns + round(t_s[k] × 1e9)`: the run's own clock shifted to a
//! configurable epoch. Numbers are written with serde_json's shortest round-trip formatting,
//! so a reader that parses them as f64 gets the exact simulated value back.
//!
//! Like the rest of `recordings`, this module works on memory: [`write_run`] returns the file's
//! bytes and the caller decides where they go.

use std::collections::BTreeMap;
use std::io::Cursor;

use mcap::records::MessageHeader;

use super::mapping::{SensorChannel, UnitConversion};
use mcap::{Compression, WriteOptions};

/// Name of the Metadata record holding the run's identity.
pub const RUN_METADATA: &str = "drilltwin.run";

/// Schema name shared by every exported channel.
pub const SCALAR_SCHEMA: &str = "drilltwin.Scalar";

/// JSON Schema of one exported message.
pub const SCALAR_JSON_SCHEMA: &str = r#"{"title":"drilltwin.Scalar","description":"One sensor sample in the SI unit given by the channel metadata key `unit`","type":"object","properties":{"value":{"type":"number","description":"sample value, SI unit"}},"required":["value"]}"#;

/// The channels a rig records and the units its logger writes them in: a rig file's
/// `[sensors] channels` / `[sensors.units]`, or `export_mcap`'s `channels` / `units`.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelSelection {
    /// The channels, in this order.
    pub channels: Vec<SensorChannel>,
    /// Channels in a unit other than SI: channel → (unit name, its conversion to SI).
    pub units: BTreeMap<SensorChannel, (String, UnitConversion)>,
}

impl Default for ChannelSelection {
    /// The five surface channels, in SI.
    fn default() -> Self {
        let channels = SensorChannel::ALL.into_iter().filter(|&c| c != SensorChannel::BitSpeed).collect();
        Self { channels, units: BTreeMap::new() }
    }
}

impl ChannelSelection {
    /// Checks channel names (as mapping files name them) and named units (those of mapping
    /// files, of the channel's dimension). `channels = None` is the default selection. Errors
    /// are (key relative to the table, what is wrong): `channels[1]`, `units.rotary_speed`.
    pub fn parse(
        channels: Option<&[String]>,
        units: &BTreeMap<String, String>,
    ) -> std::result::Result<Self, (String, String)> {
        let names: Vec<&str> = SensorChannel::ALL.iter().map(|c| c.name()).collect();
        let parse = |key: String, name: &str| {
            SensorChannel::from_name(name)
                .ok_or_else(|| (key, format!("unknown channel `{name}`; expected one of {}", names.join(", "))))
        };
        let list = match channels {
            None => Self::default().channels,
            Some([]) => return Err(("channels".into(), "is empty; list at least one channel (or omit it)".into())),
            Some(list) => {
                let mut out: Vec<SensorChannel> = Vec::new();
                for (i, name) in list.iter().enumerate() {
                    let c = parse(format!("channels[{i}]"), name)?;
                    if out.contains(&c) {
                        return Err((format!("channels[{i}]"), format!("channel `{name}` is listed twice")));
                    }
                    out.push(c);
                }
                out
            }
        };
        let mut conv = BTreeMap::new();
        for (name, unit) in units {
            let key = format!("units.{name}");
            let c = parse(key.clone(), name)?;
            if !list.contains(&c) {
                return Err((key, format!("channel `{name}` is not among the channels")));
            }
            let u = UnitConversion::named(unit, c.si_unit()).ok_or_else(|| {
                (
                    key.clone(),
                    format!(
                        "unit `{unit}` cannot be converted to {} for `{name}`; accepted: {}",
                        c.si_unit(),
                        UnitConversion::accepted(c.si_unit()).join(", ")
                    ),
                )
            })?;
            conv.insert(c, (unit.clone(), u));
        }
        Ok(Self { channels: list, units: conv })
    }
}

/// Schema name of channels written in a unit other than SI (the export's `units`).
pub const SCALAR_IN_UNIT_SCHEMA: &str = "drilltwin.ScalarInUnit";

/// JSON Schema of a message in the unit named by the channel metadata.
pub const SCALAR_IN_UNIT_JSON_SCHEMA: &str = r#"{"title":"drilltwin.ScalarInUnit","description":"One sensor sample in the unit given by the channel metadata key `unit` (not SI)","type":"object","properties":{"value":{"type":"number","description":"sample value, in the channel's `unit`"}},"required":["value"]}"#;

/// The SI units of the exported quantities: a series in any other unit gets
/// [`SCALAR_IN_UNIT_SCHEMA`], so no reader is told its values are SI.
const SI_UNITS: [&str; 7] = ["A", "m/s^2", "rad/s", "N", "N*m", "m", "1"];

/// One time series to export as one channel.
#[derive(Debug, Clone, Copy)]
pub struct ExportSeries<'a> {
    /// MCAP topic, e.g. `/surface/motor_current`.
    pub topic: &'a str,
    /// Quantity name stored in the channel metadata (e.g. `motor_current`).
    pub quantity: &'a str,
    /// SI unit of `values` (channel metadata `unit`).
    pub unit: &'a str,
    /// Sample times, s from the start of the run; finite, ≥ 0 and non-decreasing.
    pub t_s: &'a [f64],
    /// Sample values, same length as `t_s`; finite.
    pub values: &'a [f64],
}

/// How runs are written.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExportOptions {
    /// Log time of `t_s = 0`, ns since the Unix epoch.
    pub epoch_ns: u64,
    /// Target uncompressed chunk size, bytes.
    pub chunk_size: u64,
}

/// 2024-01-01T00:00:00Z: a fixed default epoch, so exports are byte-identical between runs.
pub const DEFAULT_EPOCH_NS: u64 = 1_704_067_200_000_000_000;

impl Default for ExportOptions {
    fn default() -> Self {
        // 1 MiB chunks: the size the reference writers use; small enough for cheap seeks.
        Self { epoch_ns: DEFAULT_EPOCH_NS, chunk_size: 1 << 20 }
    }
}

/// Why a run could not be exported.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ExportError {
    /// A series is unusable (lengths differ, a non-finite value, time running backwards, ...).
    #[error("topic `{topic}`: {reason}")]
    BadSeries {
        /// Topic of the series.
        topic: String,
        /// What is wrong.
        reason: String,
    },
    /// Two series share a topic, or no series was given.
    #[error("{0}")]
    BadRun(String),
    /// The MCAP writer failed.
    #[error("MCAP writer: {0}")]
    Mcap(#[from] mcap::McapError),
}

fn bad(topic: &str, reason: String) -> ExportError {
    ExportError::BadSeries { topic: topic.to_string(), reason }
}

/// Log time of a sample time, checked against the u64 ns range.
fn log_time(topic: &str, epoch_ns: u64, t_s: f64, k: usize) -> Result<u64, ExportError> {
    if !(t_s.is_finite() && t_s >= 0.0) {
        return Err(bad(topic, format!("sample {k}: time {t_s} s is not a finite time >= 0")));
    }
    let ns = (t_s * 1e9).round();
    if ns >= (u64::MAX - epoch_ns) as f64 {
        return Err(bad(topic, format!("sample {k}: time {t_s} s overflows the u64 ns log time after the epoch")));
    }
    Ok(epoch_ns + ns as u64)
}

/// Writes one run: `series` as JSON channels, `metadata` as the [`RUN_METADATA`] record.
pub fn write_run(
    series: &[ExportSeries<'_>],
    metadata: &BTreeMap<String, String>,
    opts: &ExportOptions,
) -> Result<Vec<u8>, ExportError> {
    if series.is_empty() {
        return Err(ExportError::BadRun("no series to export".into()));
    }
    // Validate everything before writing so an error never leaves a half-built file.
    let mut times: Vec<Vec<u64>> = Vec::with_capacity(series.len());
    for (i, s) in series.iter().enumerate() {
        if series[..i].iter().any(|o| o.topic == s.topic) {
            return Err(ExportError::BadRun(format!("topic `{}` is given twice", s.topic)));
        }
        if s.t_s.len() != s.values.len() {
            return Err(bad(s.topic, format!("{} times but {} values", s.t_s.len(), s.values.len())));
        }
        let mut t = Vec::with_capacity(s.t_s.len());
        for (k, (&ts, &v)) in s.t_s.iter().zip(s.values).enumerate() {
            if !v.is_finite() {
                return Err(bad(s.topic, format!("sample {k} (t = {ts} s): value {v} is not finite; JSON has no NaN")));
            }
            let ns = log_time(s.topic, opts.epoch_ns, ts, k)?;
            if t.last().is_some_and(|&prev| ns < prev) {
                return Err(bad(s.topic, format!("sample {k}: time {ts} s runs backwards")));
            }
            t.push(ns);
        }
        times.push(t);
    }

    let mut w = WriteOptions::new()
        .compression(Some(Compression::Zstd))
        .profile("")
        .library(concat!("drilltwin ", env!("CARGO_PKG_VERSION")))
        .chunk_size(Some(opts.chunk_size))
        .create(Cursor::new(Vec::new()))?;
    let schema = w.add_schema(SCALAR_SCHEMA, "jsonschema", SCALAR_JSON_SCHEMA.as_bytes())?;
    let in_unit = if series.iter().any(|s| !SI_UNITS.contains(&s.unit)) {
        Some(w.add_schema(SCALAR_IN_UNIT_SCHEMA, "jsonschema", SCALAR_IN_UNIT_JSON_SCHEMA.as_bytes())?)
    } else {
        None
    };
    let mut ids = Vec::with_capacity(series.len());
    for s in series {
        let schema = match in_unit {
            Some(other) if !SI_UNITS.contains(&s.unit) => other,
            _ => schema,
        };
        let meta = BTreeMap::from([
            ("quantity".to_string(), s.quantity.to_string()),
            ("unit".to_string(), s.unit.to_string()),
        ]);
        ids.push(w.add_channel(schema, s.topic, "json", &meta)?);
    }
    // K-way merge by (log time, series index): time order across channels, deterministic ties.
    let mut next = vec![0usize; series.len()];
    let mut buf = Vec::with_capacity(64);
    loop {
        let mut best: Option<(u64, usize)> = None;
        for (i, t) in times.iter().enumerate() {
            if let Some(&ns) = t.get(next[i])
                && best.is_none_or(|(b, _)| ns < b)
            {
                best = Some((ns, i));
            }
        }
        let Some((ns, i)) = best else { break };
        let k = next[i];
        next[i] += 1;
        buf.clear();
        serde_json::to_writer(&mut buf, &serde_json::json!({ "value": series[i].values[k] }))
            .map_err(|e| bad(series[i].topic, format!("sample {k}: {e}")))?;
        let header = MessageHeader {
            channel_id: ids[i],
            // Sequence wraps past 2^32 samples; it is informational only.
            sequence: k as u32,
            log_time: ns,
            publish_time: ns,
        };
        w.write_to_known_channel(&header, &buf)?;
    }
    w.write_metadata(&mcap::records::Metadata { name: RUN_METADATA.to_string(), metadata: metadata.clone() })?;
    w.finish()?;
    Ok(w.into_inner().into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meta() -> BTreeMap<String, String> {
        BTreeMap::from([("run_id".to_string(), "r1".to_string())])
    }

    #[test]
    fn messages_are_time_ordered_and_counted_by_the_mcap_crate() {
        let t = [0.0, 0.001, 0.002];
        let (a, b) = ([1.0, 2.0, 3.0], [-0.5, 0.1, 1e300]);
        let s = [
            ExportSeries { topic: "/a", quantity: "a", unit: "A", t_s: &t, values: &a },
            ExportSeries { topic: "/b", quantity: "b", unit: "N", t_s: &t, values: &b },
        ];
        let bytes = write_run(&s, &meta(), &ExportOptions::default()).unwrap();
        // Peer oracle: the mcap crate's own reader.
        let msgs: Vec<_> = mcap::MessageStream::new(&bytes).unwrap().map(|m| m.unwrap()).collect();
        assert_eq!(msgs.len(), 6);
        let times: Vec<u64> = msgs.iter().map(|m| m.log_time).collect();
        assert!(times.windows(2).all(|w| w[0] <= w[1]));
        assert_eq!(times[0], DEFAULT_EPOCH_NS);
        assert_eq!(times[5], DEFAULT_EPOCH_NS + 2_000_000);
        let v: serde_json::Value = serde_json::from_slice(&msgs[5].data).unwrap();
        assert_eq!(v["value"].as_f64(), Some(1e300));
        let summary = mcap::Summary::read(&bytes).unwrap().expect("summary");
        assert_eq!(summary.stats.as_ref().unwrap().message_count, 6);
        assert_eq!(summary.metadata_indexes.len(), 1);
        assert!(!summary.chunk_indexes.is_empty());
        assert_eq!(summary.chunk_indexes[0].compression, "zstd");
        let c = summary.channels.values().find(|c| c.topic == "/b").unwrap();
        assert_eq!(c.metadata.get("unit").map(String::as_str), Some("N"));
    }

    #[test]
    fn bad_series_are_rejected_naming_the_topic() {
        let t = [0.0, 0.001];
        let cases: [(&[f64], &[f64], &str); 4] = [
            (&t, &[1.0], "2 times but 1 values"),
            (&t, &[1.0, f64::NAN], "not finite"),
            (&[0.001, 0.0], &[1.0, 2.0], "runs backwards"),
            (&[-1.0, 0.0], &[1.0, 2.0], "finite time >= 0"),
        ];
        for (t_s, values, needle) in cases {
            let s = [ExportSeries { topic: "/x", quantity: "x", unit: "A", t_s, values }];
            let e = write_run(&s, &meta(), &ExportOptions::default()).unwrap_err().to_string();
            assert!(e.contains("/x") && e.contains(needle), "{e}");
        }
        let s = ExportSeries { topic: "/x", quantity: "x", unit: "A", t_s: &t, values: &[1.0, 2.0] };
        assert!(write_run(&[s, s], &meta(), &ExportOptions::default()).unwrap_err().to_string().contains("twice"));
    }
}
