//! Alignment of channel series onto one uniform clock, with gap records.
//!
//! Method: the grid is `t_k = t_start + k / rate_hz` over the span every
//! channel covers (`t_start` = latest first sample, `t_end` = earliest last
//! sample), so no column is extrapolated. Each channel is then resampled:
//!
//! * [`AlignMethod::Linear`]: linear interpolation between the samples
//!   bracketing `t_k`;
//! * [`AlignMethod::AsOf`]: the last sample at or before `t_k`.
//!
//! **Anti-aliasing.** A channel sampled faster than the grid (its nominal period shorter
//! than `1 / rate_hz`) is, with `linear` and `anti_alias` on (the default), not point-sampled
//! but averaged: `x_k` is the mean of the linearly interpolated signal over
//! `[t_k − Δ/2, t_k + Δ/2]`, `Δ = 1 / rate_hz` ([`resample_mean`]). Point samples of a faster
//! signal fold its content above the grid's Nyquist rate, white sensor noise included, onto the
//! grid at full strength; the interval mean is a boxcar low-pass (first null at `rate_hz`) that
//! also averages white noise down by about `√(source rate / rate_hz)`, as the features stage's
//! block mean does. Near a gap or the end of a series the interval shrinks symmetrically to the
//! samples that exist, so a straight line is still reproduced exactly. `as_of` is never averaged:
//! it is for step signals, where a mean would invent values the sensor never reported.
//!
//! A **gap** is an interval between consecutive samples longer than
//! `gap_factor × nominal period` (nominal period = `1/nominal_rate_hz` from the
//! mapping, else the median sample interval). Gaps are returned as
//! [`GapRecord`]s and grid points strictly inside a gap are NaN: a sensor
//! dropout must stay visible to the feature stage, not be bridged by a straight line.

use super::error::{RecordingError, Result};
use super::mapping::{AlignMethod, AlignParams, SensorChannel};
use super::reader::ChannelSeries;

/// An interval with no samples on one channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GapRecord {
    /// Channel.
    pub channel: SensorChannel,
    /// Time of the last sample before the gap, s (same origin as the series).
    pub start_s: f64,
    /// Time of the first sample after the gap, s.
    pub end_s: f64,
    /// Nominal period used for the test, s.
    pub nominal_period_s: f64,
}

impl GapRecord {
    /// Gap length, s.
    pub fn duration_s(&self) -> f64 {
        self.end_s - self.start_s
    }
}

/// Channels resampled onto one grid.
#[derive(Debug, Clone, PartialEq)]
pub struct AlignedFrame {
    /// Grid times, s.
    pub t_s: Vec<f64>,
    /// Column channels, same order as `columns`.
    pub channels: Vec<SensorChannel>,
    /// One column per channel, `t_s.len()` values each; NaN inside gaps.
    pub columns: Vec<Vec<f64>>,
    /// All gaps found, by channel then time (including gaps outside the grid span).
    pub gaps: Vec<GapRecord>,
}

impl AlignedFrame {
    /// Column of a channel.
    pub fn column(&self, channel: SensorChannel) -> Option<&[f64]> {
        self.channels.iter().position(|&c| c == channel).map(|i| self.columns[i].as_slice())
    }
}

/// Median of positive consecutive differences; `None` with fewer than 2 distinct times.
pub fn median_period(t_s: &[f64]) -> Option<f64> {
    let mut d: Vec<f64> = t_s.windows(2).map(|w| w[1] - w[0]).filter(|d| *d > 0.0).collect();
    if d.is_empty() {
        return None;
    }
    d.sort_by(f64::total_cmp);
    Some(d[d.len() / 2])
}

/// Gaps `(start, end)` in a sorted time vector: intervals `> gap_factor * nominal_period_s`.
pub fn find_gaps(t_s: &[f64], nominal_period_s: f64, gap_factor: f64) -> Vec<(f64, f64)> {
    let limit = gap_factor * nominal_period_s;
    t_s.windows(2).filter(|w| w[1] - w[0] > limit).map(|w| (w[0], w[1])).collect()
}

/// Most grid rows one recording may align to (8 B per row and channel: 2.4 GB for
/// six columns); 50 M rows are 13.9 h at 1 kHz.
pub const MAX_ALIGNED_ROWS: usize = 50_000_000;

/// Resamples `series` onto a common grid (see the module doc for the method).
pub fn align(series: &[ChannelSeries], params: &AlignParams) -> Result<AlignedFrame> {
    if !(params.rate_hz.is_finite() && params.rate_hz > 0.0) {
        return Err(RecordingError::Align { reason: format!("rate_hz must be > 0, got {}", params.rate_hz) });
    }
    if series.is_empty() {
        return Err(RecordingError::Align { reason: "no channel series to align".into() });
    }
    let mut start = f64::NEG_INFINITY;
    let mut end = f64::INFINITY;
    let mut gaps = Vec::new();
    let mut limits = Vec::with_capacity(series.len());
    for s in series {
        let (Some(&first), Some(&last)) = (s.t_s.first(), s.t_s.last()) else {
            return Err(RecordingError::Align {
                reason: format!("channel `{}` (topic {}) has no samples", s.channel, s.topic),
            });
        };
        if s.t_s.len() != s.value.len() {
            return Err(RecordingError::Align {
                reason: format!("channel `{}`: {} times but {} values", s.channel, s.t_s.len(), s.value.len()),
            });
        }
        start = start.max(first);
        end = end.min(last);
        let period =
            s.nominal_rate_hz.map(|r| 1.0 / r).or_else(|| median_period(&s.t_s)).unwrap_or(1.0 / params.rate_hz);
        for (a, b) in find_gaps(&s.t_s, period, params.gap_factor) {
            gaps.push(GapRecord { channel: s.channel, start_s: a, end_s: b, nominal_period_s: period });
        }
        limits.push(params.gap_factor * period);
    }
    if end < start {
        return Err(RecordingError::Align {
            reason: format!("channels do not overlap in time (latest start {start:.6} s > earliest end {end:.6} s)"),
        });
    }
    let dt = 1.0 / params.rate_hz;
    // Small epsilon so an end exactly on the grid is included despite rounding.
    let rows = ((end - start) * params.rate_hz + 1e-9).floor() + 1.0;
    // Log times come from the file: two messages 30 years apart would otherwise
    // ask for a grid of 10^11 rows. Checked in f64 before any allocation.
    if rows.is_nan() || rows > MAX_ALIGNED_ROWS as f64 {
        return Err(RecordingError::Align {
            reason: format!(
                "the common span {:.3} s at {} Hz needs {rows:.0} grid rows, more than the limit of {MAX_ALIGNED_ROWS}; \
                 check the log times or lower alignment.rate_hz",
                end - start,
                params.rate_hz
            ),
        });
    }
    let n = rows as usize;
    let t_s: Vec<f64> = (0..n).map(|k| start + k as f64 * dt).collect();
    let columns = series
        .iter()
        .zip(&limits)
        .map(|(s, &limit)| {
            // `limit` is gap_factor × the channel's period; the period decides whether the channel
            // is faster than the grid.
            let period = limit / params.gap_factor;
            if params.method == AlignMethod::Linear && params.anti_alias && period < dt * (1.0 - 1e-6) {
                resample_mean(&s.t_s, &s.value, &t_s, limit, 0.5 * dt)
            } else {
                resample(&s.t_s, &s.value, &t_s, limit, params.method)
            }
        })
        .collect();
    Ok(AlignedFrame { t_s, channels: series.iter().map(|s| s.channel).collect(), columns, gaps })
}

/// Two times closer than this are the same instant, s. Every time here comes from an integer
/// nanosecond clock (MCAP log times, header stamps) and the grid `start + k / rate` is computed
/// in f64, so a grid time that coincides with a sample in nanoseconds can land a few ulps
/// (≤ 1e-11 s over a day) on either side of it. Half the clock's resolution separates the two
/// cases without ever merging distinct nanoseconds.
pub const COINCIDENT_S: f64 = 0.5e-9;

/// Resamples one sorted series at sorted `grid` times; NaN where the bracketing
/// interval exceeds `gap_limit_s` (or outside the series). A grid time within
/// [`COINCIDENT_S`] of a sample takes that sample's value, with either method.
pub fn resample(t: &[f64], v: &[f64], grid: &[f64], gap_limit_s: f64, method: AlignMethod) -> Vec<f64> {
    let mut out = Vec::with_capacity(grid.len());
    let mut i = 0usize; // invariant: t[i] <= tk + COINCIDENT_S (once tk >= t[0] - COINCIDENT_S)
    for &tk in grid {
        while i + 1 < t.len() && t[i + 1] <= tk + COINCIDENT_S {
            i += 1;
        }
        if t.is_empty() || tk < t[0] - COINCIDENT_S {
            out.push(f64::NAN);
            continue;
        }
        let at_sample = (tk - t[i]).abs() <= COINCIDENT_S;
        if i + 1 >= t.len() {
            // At or past the last sample: exact hit only (no extrapolation).
            let hit = at_sample || (method == AlignMethod::AsOf && tk - t[i] <= gap_limit_s);
            out.push(if hit { v[i] } else { f64::NAN });
            continue;
        }
        let (t0, t1) = (t[i], t[i + 1]);
        if at_sample {
            out.push(v[i]);
            continue;
        }
        if t1 - t0 > gap_limit_s {
            out.push(f64::NAN);
            continue;
        }
        out.push(match method {
            AlignMethod::AsOf => v[i],
            AlignMethod::Linear => v[i] + (v[i + 1] - v[i]) * (tk - t0) / (t1 - t0),
        });
    }
    out
}

/// Resamples one sorted series at sorted `grid` times by the mean of its linear interpolant over
/// `[t_k − h, t_k + h]` (`h = half_width_s`), the anti-alias path of [`align`].
///
/// The interval never crosses a gap (an interval between samples longer than `gap_limit_s`) or
/// the ends of the series: it shrinks symmetrically to the gap-free stretch around `t_k`, down to
/// the interpolated value itself at a stretch's first or last sample. A symmetric mean of a
/// straight line is its value at the centre, so linear signals come through exactly wherever the
/// interval lies. NaN exactly where [`resample`] with [`AlignMethod::Linear`] gives NaN.
pub fn resample_mean(t: &[f64], v: &[f64], grid: &[f64], gap_limit_s: f64, half_width_s: f64) -> Vec<f64> {
    let mut out = resample(t, v, grid, gap_limit_s, AlignMethod::Linear);
    if t.len() < 2 {
        return out;
    }
    // First and last sample index of the gap-free stretch each sample belongs to.
    let n = t.len();
    let mut first = vec![0usize; n];
    for i in 1..n {
        first[i] = if t[i] - t[i - 1] > gap_limit_s { i } else { first[i - 1] };
    }
    let mut last = vec![n - 1; n];
    for i in (0..n - 1).rev() {
        last[i] = if t[i + 1] - t[i] > gap_limit_s { i } else { last[i + 1] };
    }
    let mut i = 0usize; // as in `resample`: the last sample at or before t_k (+ COINCIDENT_S)
    for (k, &tk) in grid.iter().enumerate() {
        while i + 1 < n && t[i + 1] <= tk + COINCIDENT_S {
            i += 1;
        }
        if out[k].is_nan() {
            continue;
        }
        // t_k lies in [t[i], t[i+1]] of one stretch, or on sample i.
        let (a, b) = (t[first[i]], t[last[i]]);
        let h = half_width_s.min(tk - a).min(b - tk);
        if h <= COINCIDENT_S {
            continue; // at a stretch's end: the interpolated value stands
        }
        out[k] = interpolant_integral(t, v, tk - h, tk + h) / (2.0 * h);
    }
    out
}

/// Integral of the linear interpolant of `(t, v)` over `[x, y]`, both inside one gap-free
/// stretch (trapezoids clipped to the interval).
fn interpolant_integral(t: &[f64], v: &[f64], x: f64, y: f64) -> f64 {
    let at = |j: usize, s: f64| v[j] + (v[j + 1] - v[j]) * (s - t[j]) / (t[j + 1] - t[j]);
    // Segment j = [t[j], t[j+1]]; start at the one holding x.
    let mut j = t.partition_point(|&s| s <= x).saturating_sub(1).min(t.len() - 2);
    let mut sum = 0.0;
    while j + 1 < t.len() && t[j] < y {
        let (p, q) = (x.max(t[j]), y.min(t[j + 1]));
        if q > p {
            sum += (q - p) * 0.5 * (at(j, p) + at(j, q));
        }
        j += 1;
    }
    sum
}
