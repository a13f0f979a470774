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
use super::mapping::{SurfaceChannel, TimeSource, ValidMapping};
use super::mcap_file::{McapFile, RecordingSummary};
use super::plan::ReadPlan;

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
    pub channel: SurfaceChannel,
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
}

/// A channel whose sample times decrease somewhere in file order.
///
/// MCAP does not require time order, but within one channel a clock that steps back
/// usually means a recorder restart or a clock jump; the samples are sorted so the
/// series stays usable, and the step is reported.
#[derive(Debug, Clone, PartialEq)]
pub struct TimeBackwards {
    /// Surface channel.
    pub channel: SurfaceChannel,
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
    pub fn series(&self, channel: SurfaceChannel) -> Option<&ChannelSeries> {
        self.series.iter().find(|s| s.channel == channel)
    }
}

/// Most samples decoded from one recording (16 bytes each while collected: 1.6 GB).
/// Chunks can compress far better than real sensor data does, so the file size alone
/// does not bound the decoded size.
pub const MAX_DECODED_SAMPLES: usize = 100_000_000;

/// A series being collected: channel, topic, nominal rate, (t, value) pairs.
type Pending = (SurfaceChannel, String, Option<f64>, Vec<(f64, f64)>);

/// Opens `path` and reads it through `mapping`.
pub fn read_recording(path: &Path, mapping: &ValidMapping) -> Result<Recording> {
    read_mcap(&McapFile::open(path)?, mapping)
}

/// Reads an opened (possibly in-memory) file through `mapping`.
///
/// Bad messages are collected in [`Recording::failures`]; the read fails only
/// when mapped messages exist and none decodes.
pub fn read_mcap(file: &McapFile, mapping: &ValidMapping) -> Result<Recording> {
    let summary = file.summary()?;
    let plan = ReadPlan::build(&summary, mapping, file.read_path())?;
    let t0_ns = summary.start_log_time_ns;

    // Per surface channel, raw (t, v) pairs; index by channel id for the hot loop.
    let mut series: Vec<Pending> = Vec::new();
    // A message record takes at least 31 bytes (opcode, length, 22-byte header) before compression.
    let capacity_cap = file.bytes().len() / 31;
    // Dense routing table indexed by channel id: one bounds-checked load per
    // message instead of a hash lookup.
    let max_id = plan.assignments.iter().map(|a| a.channel_id as usize).max().unwrap_or(0);
    // A topic may feed several channels (JointState velocity and effort), so each
    // channel id routes to a list of (assignment, series) pairs.
    let mut route: Vec<Vec<(usize, usize)>> = vec![Vec::new(); max_id + 1];
    for (ai, a) in plan.assignments.iter().enumerate() {
        let si = match series.iter().position(|s| s.0 == a.channel) {
            Some(si) => si,
            None => {
                // The count comes from the file's Statistics record, which a
                // corrupt or crafted file can inflate: the capacity is only a
                // hint, capped by what the file could hold.
                let cap = usize::try_from(a.message_count).unwrap_or(usize::MAX).min(capacity_cap);
                series.push((a.channel, a.topic.clone(), a.nominal_rate_hz, Vec::with_capacity(cap)));
                series.len() - 1
            }
        };
        route[a.channel_id as usize].push((ai, si));
    }
    let mut backwards: Vec<TimeBackwards> = series
        .iter()
        .map(|s| TimeBackwards {
            channel: s.0,
            topic: s.1.clone(),
            steps: 0,
            first_message_index: 0,
            first_from_s: 0.0,
            first_to_s: 0.0,
        })
        .collect();
    let mut failures = Vec::new();
    let mut decoded = 0usize;
    file.for_each_message(|m| {
        let Some(targets) = route.get(m.channel.id as usize) else { return Ok(()) };
        for &(ai, si) in targets {
            let a = &plan.assignments[ai];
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
                    // i128: both clocks come from the file and may be anywhere in their ranges.
                    let t = (t_ns as i128 - t0_ns as i128) as f64 * 1e-9;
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
                        if let Some(&(prev, _)) = series[si].3.last()
                            && t < prev
                        {
                            let b = &mut backwards[si];
                            if b.steps == 0 {
                                b.first_message_index = m.index;
                                b.first_from_s = prev;
                                b.first_to_s = t;
                            }
                            b.steps += 1;
                        }
                        series[si].3.push((t, v));
                        decoded += 1;
                    } else {
                        failures.push(fail(format!("non-finite value {}", s.value)));
                    }
                }
                Err(e) => failures.push(fail(e.to_string())),
            }
        }
        Ok(())
    })?;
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
    let series = series
        .into_iter()
        .map(|(channel, topic, nominal_rate_hz, mut pts)| {
            // Chunks need not be time ordered; a stable sort keeps file order for ties.
            if pts.windows(2).any(|w| w[1].0 < w[0].0) {
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            }
            let (t_s, value): (Vec<f64>, Vec<f64>) = pts.into_iter().unzip();
            let stats = ChannelStats::compute(&t_s, &value);
            ChannelSeries { channel, topic, t_s, value, nominal_rate_hz, stats }
        })
        .collect();
    backwards.retain(|b| b.steps > 0);
    Ok(Recording { summary, plan, t0_ns, series, failures, backwards })
}
