//! Reading a recording through a mapping: per-channel SI time series.
//!
//! Clock: each sample is stamped with the MCAP **log time** (recorder receive
//! time) unless its mapping entry says `time = "header_stamp"`, in which case
//! the message's `header.stamp` is used (Imu, JointState, ROS-style JSON).
//! Log time is the default because every message has it and all channels of a
//! recording share that one clock; header stamps come from each sensor's clock.
//! Values are converted to SI here (`si = raw * scale + offset`), so everything
//! downstream is SI.

use std::path::Path;

use super::error::{RecordingError, Result};
use super::mapping::{SensorChannel, TimeSource, ValidMapping};
use super::mcap_file::{McapFile, RecordingSummary, Tally, TopicSummary};
use super::plan::{ChannelAssignment, ReadPlan};

/// Summary statistics of one channel series (SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelStats {
    /// Number of samples.
    pub count: usize,
    /// Minimum value (NaN if empty).
    pub min: f64,
    /// Maximum value (NaN if empty).
    pub max: f64,
    /// Mean value (NaN if empty).
    pub mean: f64,
    /// Mean sample rate `(n-1)/(t_last - t_first)`, Hz; `None` below 2 samples.
    pub mean_rate_hz: Option<f64>,
}

impl ChannelStats {
    /// Computes stats of a (time-sorted) series.
    pub fn compute(t_s: &[f64], value: &[f64]) -> Self {
        let count = value.len();
        if count == 0 {
            return Self { count, min: f64::NAN, max: f64::NAN, mean: f64::NAN, mean_rate_hz: None };
        }
        let (mut min, mut max, mut sum) = (f64::INFINITY, f64::NEG_INFINITY, 0.0);
        for &v in value {
            min = min.min(v);
            max = max.max(v);
            sum += v;
        }
        let span = t_s.last().copied().unwrap_or(0.0) - t_s.first().copied().unwrap_or(0.0);
        let mean_rate_hz = (count >= 2 && span > 0.0).then(|| (count - 1) as f64 / span);
        Self { count, min, max, mean: sum / count as f64, mean_rate_hz }
    }
}

/// One surface channel's samples, sorted by time.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelSeries {
    /// Surface channel.
    pub channel: SensorChannel,
    /// Source topic.
    pub topic: String,
    /// Sample times, s, relative to [`Recording::t0_ns`] (kept relative so f64
    /// keeps sub-µs resolution; absolute epoch seconds would not).
    pub t_s: Vec<f64>,
    /// Values in the channel's SI unit.
    pub value: Vec<f64>,
    /// Nominal rate from the mapping, Hz (gap detection falls back to the median interval).
    pub nominal_rate_hz: Option<f64>,
    /// Stats over `value`.
    pub stats: ChannelStats,
}

/// A message that failed to decode (the file continues).
#[derive(Debug, Clone, PartialEq)]
pub struct DecodeFailure {
    /// 0-based message index in read order.
    pub message_index: u64,
    /// Topic.
    pub topic: String,
    /// MCAP channel id.
    pub channel_id: u16,
    /// Message sequence number.
    pub sequence: u32,
    /// Log time, ns.
    pub log_time_ns: u64,
    /// Decoder's reason.
    pub reason: String,
}

/// Result of reading one recording with a mapping.
#[derive(Debug, Clone)]
pub struct Recording {
    /// File summary.
    pub summary: RecordingSummary,
    /// The plan that was executed.
    pub plan: ReadPlan,
    /// Time origin of every `t_s`: the earliest message log time, ns since the epoch.
    pub t0_ns: u64,
    /// One series per mapped surface channel present in the file (mapping order).
    pub series: Vec<ChannelSeries>,
    /// Messages that failed to decode.
    pub failures: Vec<DecodeFailure>,
    /// Channels whose sample times run backwards in file order (their series were sorted).
    pub backwards: Vec<TimeBackwards>,
    /// Measured depth from the file's metadata (m), when the mapping has `[depth]` and the
    /// file has it; why not is in the summary's warnings.
    pub depth_m: Option<f64>,
}

/// A channel whose sample times decrease somewhere in file order.
///
/// MCAP does not require time order, but within one channel a clock that steps back
/// usually means a recorder restart or a clock jump; the samples are sorted so the
/// series stays usable, and the step is reported.
#[derive(Debug, Clone, PartialEq)]
pub struct TimeBackwards {
    /// Surface channel.
    pub channel: SensorChannel,
    /// Topic.
    pub topic: String,
    /// Number of samples earlier than their predecessor.
    pub steps: usize,
    /// Read-order index of the first such message.
    pub first_message_index: u64,
    /// Time of the sample before the first step back, s (same origin as `t_s`).
    pub first_from_s: f64,
    /// Time it stepped back to, s.
    pub first_to_s: f64,
}

impl Recording {
    /// Series of a surface channel.
    pub fn series(&self, channel: SensorChannel) -> Option<&ChannelSeries> {
        self.series.iter().find(|s| s.channel == channel)
    }
}

/// Most samples decoded from one recording (16 bytes each while collected: 1.6 GB).
/// Chunks can compress far better than real sensor data does, so the file size alone
/// does not bound the decoded size.
pub const MAX_DECODED_SAMPLES: usize = 100_000_000;

/// A series being collected: channel, topic, nominal rate, (time in ns on the sample's clock,
/// value) pairs. Times stay integers until the file's earliest log time is known.
type Pending = (SensorChannel, String, Option<f64>, Vec<(i64, f64)>);

/// Where a series first stepped back in time: steps, read index, from and to (ns).
type Backwards = (usize, u64, i64, i64);

/// Opens `path` and reads it through `mapping`.
pub fn read_recording(path: &Path, mapping: &ValidMapping) -> Result<Recording> {
    read_mcap(&McapFile::open(path)?, mapping)
}

/// Reads an opened (possibly in-memory) file through `mapping`, in one walk of its data section.
///
/// A channel is routed to its decoders at its first message, wherever its Channel record was
/// (summary, data section, inside a chunk); mapped channels without a message get an empty
/// series after the walk. Every count in [`Recording::summary`] is of the messages read.
///
/// Bad messages are collected in [`Recording::failures`]; the read fails only
/// when mapped messages exist and none decodes.
pub fn read_mcap(file: &McapFile, mapping: &ValidMapping) -> Result<Recording> {
    // Per surface channel, raw (t, v) pairs.
    let mut series: Vec<Pending> = Vec::new();
    // Assignments in the order their channels became known; the plan built after the walk
    // has the mapping's order.
    let mut assignments: Vec<ChannelAssignment> = Vec::new();
    // A message record takes at least 31 bytes (opcode, length, 22-byte header) before compression.
    let capacity_cap = file.bytes().len() / 31;
    // Dense routing table indexed by channel id: one bounds-checked load per message instead of
    // a hash lookup. A topic may feed several channels (JointState velocity and effort), so each
    // channel id routes to a list of (assignment, series) pairs.
    let mut route: Vec<Option<Vec<(usize, usize)>>> = Vec::new();
    let mut backwards: Vec<Backwards> = Vec::new();
    let mut failures = Vec::new();
    let mut decoded = 0usize;
    let mut tally = Tally::default();
    let report = file.walk(
        |_| {},
        |m| {
            tally.add(m.channel.id, m.log_time_ns);
            let id = m.channel.id as usize;
            if route.len() <= id {
                route.resize(id + 1, None);
            }
            // First message of this channel: route it to its decoders.
            if route[id].is_none() {
                route[id] = Some(route_channel(
                    file.path(),
                    mapping,
                    m.channel,
                    &mut assignments,
                    &mut series,
                    &mut backwards,
                )?);
            }
            let targets = route[id].as_ref().expect("routed above");
            for &(ai, si) in targets {
                let a = &assignments[ai];
                let fail = |reason: String| DecodeFailure {
                    message_index: m.index,
                    topic: a.topic.clone(),
                    channel_id: a.channel_id,
                    sequence: m.sequence,
                    log_time_ns: m.log_time_ns,
                    reason,
                };
                match a.decoder.decode(m.data) {
                    Ok(s) => {
                        let t_ns: i64 = match a.time {
                            TimeSource::LogTime => m.log_time_ns as i64,
                            TimeSource::HeaderStamp => match s.header_stamp_ns {
                                Some(t) => t,
                                None => {
                                    failures.push(fail("message has no header stamp".into()));
                                    continue;
                                }
                            },
                        };
                        let v = a.conversion.apply(s.value);
                        if decoded >= MAX_DECODED_SAMPLES {
                            return Err(RecordingError::TooLarge {
                                path: file.path().to_path_buf(),
                                what: "decoded samples".into(),
                                value: decoded as u64 + 1,
                                limit: MAX_DECODED_SAMPLES as u64,
                            });
                        }
                        if v.is_finite() {
                            let pts = &mut series[si].3;
                            if let Some(&(prev, _)) = pts.last()
                                && t_ns < prev
                            {
                                let b = &mut backwards[si];
                                if b.0 == 0 {
                                    *b = (0, m.index, prev, t_ns);
                                }
                                b.0 += 1;
                            }
                            if pts.capacity() == 0 {
                                // The summary's count is only a hint (a corrupt or crafted file can
                                // inflate it), capped by what the file could hold.
                                let hint = file
                                    .mcap_summary()
                                    .and_then(|s| s.stats.as_ref())
                                    .and_then(|st| st.channel_message_counts.get(&a.channel_id).copied())
                                    .unwrap_or(0);
                                pts.reserve(usize::try_from(hint).unwrap_or(usize::MAX).min(capacity_cap));
                            }
                            pts.push((t_ns, v));
                            decoded += 1;
                        } else {
                            failures.push(fail(format!("non-finite value {}", s.value)));
                        }
                    }
                    Err(e) => failures.push(fail(e.to_string())),
                }
            }
            Ok(())
        },
    )?;
    let summary = file.tallied_summary(tally, report)?;
    let plan = ReadPlan::build(&summary, mapping, file.read_path())?;
    // Mapped channels declared without a single message still get their (empty) series.
    for a in &plan.assignments {
        if !series.iter().any(|s| s.0 == a.channel) {
            series.push((a.channel, a.topic.clone(), a.nominal_rate_hz, Vec::new()));
            backwards.push((0, 0, 0, 0));
        }
    }
    if decoded == 0
        && let Some(first) = failures.first()
    {
        return Err(RecordingError::NothingDecoded {
            path: file.path().to_path_buf(),
            failures: failures.len(),
            topic: first.topic.clone(),
            channel_id: first.channel_id,
            sequence: first.sequence,
            log_time_ns: first.log_time_ns,
            reason: first.reason.clone(),
        });
    }
    // Every `t_s` is relative to the earliest log time of the file. i128: both clocks come from
    // the file and may be anywhere in their ranges.
    let t0_ns = summary.start_log_time_ns;
    let rel = |t_ns: i64| (t_ns as i128 - t0_ns as i128) as f64 * 1e-9;
    // Series in the plan's (mapping) order.
    let rank = |c: SensorChannel| plan.assignments.iter().position(|a| a.channel == c).unwrap_or(usize::MAX);
    let mut order: Vec<usize> = (0..series.len()).collect();
    order.sort_by_key(|&i| rank(series[i].0));
    let mut slots: Vec<Option<Pending>> = series.into_iter().map(Some).collect();
    let mut series_out = Vec::with_capacity(order.len());
    let mut backwards_out = Vec::new();
    for i in order {
        let (channel, topic, nominal_rate_hz, mut pts) = slots[i].take().expect("each series once");
        // Chunks need not be time ordered; a stable sort keeps file order for ties.
        if pts.windows(2).any(|w| w[1].0 < w[0].0) {
            pts.sort_by_key(|p| p.0);
        }
        let t_s: Vec<f64> = pts.iter().map(|p| rel(p.0)).collect();
        let value: Vec<f64> = pts.into_iter().map(|p| p.1).collect();
        let stats = ChannelStats::compute(&t_s, &value);
        let (steps, first_message_index, from, to) = backwards[i];
        if steps > 0 {
            backwards_out.push(TimeBackwards {
                channel,
                topic: topic.clone(),
                steps,
                first_message_index,
                first_from_s: rel(from),
                first_to_s: rel(to),
            });
        }
        series_out.push(ChannelSeries { channel, topic, t_s, value, nominal_rate_hz, stats });
    }
    let mut summary = summary;
    let depth_m = match &mapping.depth {
        None => None,
        Some(d) => match file.metadata().map_err(|e| e.to_string()).and_then(|records| d.find(&records)) {
            Ok(v) => Some(v),
            Err(why) => {
                summary.warnings.push(why);
                None
            }
        },
    };
    Ok(Recording { summary, plan, t0_ns, series: series_out, failures, backwards: backwards_out, depth_m })
}

/// Routes an MCAP channel to the mapping entries of its topic: one assignment each (decoder
/// chosen, field and clock checked), feeding the series of its surface channel (created on
/// first use). Returns the (assignment, series) pairs of the channel; empty when unmapped.
fn route_channel(
    path: &Path,
    mapping: &ValidMapping,
    channel: &mcap::Channel<'_>,
    assignments: &mut Vec<ChannelAssignment>,
    series: &mut Vec<Pending>,
    backwards: &mut Vec<Backwards>,
) -> Result<Vec<(usize, usize)>> {
    let topic = TopicSummary::declared(channel);
    let mut targets = Vec::new();
    for m in mapping.channels.iter().filter(|m| m.topic == channel.topic) {
        let a = ChannelAssignment::new(path, m, &topic)?;
        let si = match series.iter().position(|s| s.0 == a.channel) {
            Some(si) => si,
            None => {
                series.push((a.channel, a.topic.clone(), a.nominal_rate_hz, Vec::new()));
                backwards.push((0, 0, 0, 0));
                series.len() - 1
            }
        };
        targets.push((assignments.len(), si));
        assignments.push(a);
    }
    Ok(targets)
}
