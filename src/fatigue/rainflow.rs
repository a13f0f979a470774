//! Rainflow cycle counting (ASTM E1049-85 §5.4.4), four-point counting, closed (periodic) counting,
//! turning-point extraction with a hysteresis gate, and a streaming counter.
//!
//! All counters work on turning points ("reversals"). Every [`Cycle`] records the indices of its two
//! turning points in the **original sample array** (for the streaming counter: the index counted from
//! the first sample of the first chunk), so a cycle can be traced back to a time stamp.
//!
//! Hot loops never allocate per cycle: cycles are handed to a [`CycleSink`] (any `FnMut(Cycle)`,
//! [`CycleStats`], a [`crate::fatigue::RangeMeanMatrix`], a damage accumulator). The `Vec<Cycle>`
//! functions are thin wrappers over the sink API.

use serde::{Deserialize, Serialize};

use super::error::{FatigueError, Result, check_finite};

/// A turning point of a history.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Reversal {
    /// Index of the sample in the original history (0-based).
    pub index: usize,
    /// Value of the sample, in the unit of the history (Pa for stress).
    pub value: f64,
}

/// One counted cycle or half cycle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Cycle {
    /// 1.0 for a full cycle (closed hysteresis loop), 0.5 for a half cycle.
    pub count: f64,
    /// Range |to − from|, in the unit of the history (Pa for stress). Amplitude is `range / 2`.
    pub range: f64,
    /// Mean (from + to)/2, in the unit of the history.
    pub mean: f64,
    /// Index (in the original samples) of the first turning point of the range.
    pub start: usize,
    /// Index of the second turning point. For cycles from a closed (periodic) count that wrap past
    /// the end of the history, `end` may be smaller than `start`.
    pub end: usize,
    /// Value at `start`.
    pub from: f64,
    /// Value at `end`.
    pub to: f64,
}

impl Cycle {
    #[inline(always)]
    fn new(count: f64, a: Reversal, b: Reversal) -> Self {
        Cycle {
            count,
            range: (b.value - a.value).abs(),
            mean: 0.5 * (a.value + b.value),
            start: a.index,
            end: b.index,
            from: a.value,
            to: b.value,
        }
    }

    /// Amplitude = range / 2, in the unit of the history.
    pub fn amplitude(&self) -> f64 {
        0.5 * self.range
    }
}

/// Receiver of counted cycles; lets callers aggregate without a `Vec<Cycle>`.
pub trait CycleSink {
    /// Called once per counted cycle or half cycle, in counting order.
    fn accept(&mut self, cycle: Cycle);
}

impl<F: FnMut(Cycle)> CycleSink for F {
    #[inline(always)]
    fn accept(&mut self, cycle: Cycle) {
        self(cycle)
    }
}

/// Cheap aggregate sink: total count, sum of count·range, largest range.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct CycleStats {
    /// Σ count (full cycles count 1, half cycles 0.5).
    pub total_count: f64,
    /// Σ count·range, in the unit of the history.
    pub sum_count_range: f64,
    /// Largest range counted, in the unit of the history (0 when nothing was counted).
    pub max_range: f64,
    /// Number of records (full and half cycles each count 1).
    pub records: u64,
}

impl CycleSink for CycleStats {
    #[inline(always)]
    fn accept(&mut self, c: Cycle) {
        self.total_count += c.count;
        self.sum_count_range += c.count * c.range;
        self.max_range = self.max_range.max(c.range);
        self.records += 1;
    }
}

/// Which counting rule to apply.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CountingMode {
    /// ASTM E1049-85 §5.4.4 three-point rule with the start-point rule: a range that contains the
    /// start point is counted as a half cycle; the final residue is counted as half cycles.
    /// Same result as MATLAB `rainflow` and the Python `rainflow` package.
    #[default]
    Astm,
    /// Four-point rule (Haibach's three-point-with-residue, fatpack): only closed loops are counted
    /// during the pass; the residue is counted as half cycles at the end.
    FourPoint,
    /// Closed (repeating) history, as Code_Aster does: four-point pass, then the residue is repeated
    /// once and counted again, so every cycle is a full cycle. Use for block loading that repeats.
    Closed,
}

impl CountingMode {
    /// The snake_case name (`astm`, `four_point`, `closed`), as in the settings datasets.
    pub fn name(self) -> &'static str {
        match self {
            CountingMode::Astm => "astm",
            CountingMode::FourPoint => "four_point",
            CountingMode::Closed => "closed",
        }
    }
}

/// What happens to the residue: the turning points that a one-pass count leaves unclosed.
///
/// With [`CountingMode::Astm`] the residue is every range that contains the start point (the
/// half cycles of the three-point rule) plus what is left on the stack at the end; with
/// [`CountingMode::FourPoint`] it is the stack left at the end. [`CountingMode::Closed`] always
/// repeats the residue (it is `FourPoint` with [`Residue::Repeat`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Residue {
    /// Each range of the residue is a half cycle (count 0.5): ASTM E1049-85 §5.4.4, MATLAB
    /// `rainflow`, the Python `rainflow` package. The default.
    #[default]
    Half,
    /// The residue is not counted: only closed loops (full cycles) enter the damage. This
    /// underestimates the damage of the largest ranges, which usually sit in the residue.
    Ignore,
    /// The history is taken as repeating: the residue is laid twice end to end and counted again,
    /// so it closes into full cycles (ASTM E1049-85 for repeating histories, FKM practice,
    /// Code_Aster). The cycles are those of one period of the repeated history.
    Repeat,
}

impl Residue {
    /// The snake_case name used in location files and outputs.
    pub fn name(self) -> &'static str {
        match self {
            Residue::Half => "half",
            Residue::Ignore => "ignore",
            Residue::Repeat => "repeat",
        }
    }
}

/// Parameters of a rainflow count.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RainflowParams {
    /// Hysteresis gate, in the unit of the history (Pa for stress). A turning point is accepted only
    /// when the history moves away from it by more than `gate`, so excursions of at most `gate` are
    /// discarded. Default 0 (every strict turning point; plateaus collapse to their first sample).
    pub gate: f64,
    /// Counting rule. Default [`CountingMode::Astm`].
    pub mode: CountingMode,
    /// Residue handling. Default [`Residue::Half`]. Ignored by [`CountingMode::Closed`], which
    /// always repeats the residue.
    pub residue: Residue,
}

impl Default for RainflowParams {
    fn default() -> Self {
        RainflowParams { gate: 0.0, mode: CountingMode::Astm, residue: Residue::Half }
    }
}

impl RainflowParams {
    /// Parameters with the given gate and mode, residue as half cycles.
    pub fn new(gate: f64, mode: CountingMode) -> Self {
        RainflowParams { gate, mode, residue: Residue::Half }
    }

    /// Same parameters with another residue rule.
    pub fn with_residue(self, residue: Residue) -> Self {
        RainflowParams { residue, ..self }
    }

    /// The residue rule in effect: [`Residue::Repeat`] for [`CountingMode::Closed`], else
    /// [`residue`](Self::residue).
    pub fn effective_residue(&self) -> Residue {
        match self.mode {
            CountingMode::Closed => Residue::Repeat,
            _ => self.residue,
        }
    }

    /// True when the pass uses the ASTM three-point rule (with the start-point rule); false for
    /// the four-point pass, which also serves every repeated-residue count.
    fn astm_pass(&self) -> bool {
        self.mode == CountingMode::Astm && self.residue != Residue::Repeat
    }

    /// Checks the gate is finite and non-negative.
    pub fn check(&self) -> Result<()> {
        if self.gate.is_finite() && self.gate >= 0.0 {
            Ok(())
        } else {
            Err(FatigueError::InvalidParameter {
                name: "gate",
                value: self.gate,
                hint: "use a finite, non-negative hysteresis gate in the unit of the history (0 disables it)",
            })
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Turning-point detection (streaming state machine)
// ---------------------------------------------------------------------------------------------

/// Turning-point detector state. `dir` is 0 before the history has left the first sample by more
/// than the gate, ±1 while it rises/falls; `cand` is the running extreme of the current trend (or
/// the first sample while `dir == 0`).
#[derive(Debug, Clone, Copy)]
struct Detector {
    gate: f64,
    started: bool,
    dir: f64,
    cand: Reversal,
}

impl Detector {
    fn new(gate: f64) -> Self {
        Detector { gate, started: false, dir: 0.0, cand: Reversal { index: 0, value: 0.0 } }
    }
}

/// Extracts the turning points of `samples`.
///
/// The first and the last sample of a trend are kept (ASTM counts the history's end points as
/// reversals). Plateaus collapse to their first sample. With `gate > 0`, a reversal is accepted only
/// when the history moves away from it by more than `gate`.
///
/// # Errors
/// [`FatigueError::NonFiniteSample`] naming the first NaN/inf sample, or
/// [`FatigueError::InvalidParameter`] for a negative or non-finite gate.
pub fn reversals(samples: &[f64], gate: f64) -> Result<Vec<Reversal>> {
    RainflowParams::new(gate, CountingMode::Astm).check()?;
    check_finite("history", samples)?;
    let mut out = Vec::new();
    let mut det = Detector::new(gate);
    detect_chunk(&mut det, samples, 0, |r| out.push(r));
    if let Some(r) = detector_finish(&det) {
        out.push(r);
    }
    Ok(out)
}

/// Feeds one chunk of finite samples to the detector; `offset` is the global index of `xs[0]`.
#[inline(always)]
fn detect_chunk<F: FnMut(Reversal)>(det: &mut Detector, xs: &[f64], offset: usize, mut emit: F) {
    let gate = det.gate;
    let mut i0 = 0;
    if !det.started {
        let Some(&x0) = xs.first() else { return };
        det.started = true;
        det.cand = Reversal { index: offset, value: x0 };
        det.dir = 0.0;
        emit(det.cand);
        i0 = 1;
    }
    let mut dir = det.dir;
    let mut cv = det.cand.value;
    let mut ci = det.cand.index;
    let mut i = i0;
    // Flat start: wait until the history leaves the first sample by more than the gate.
    while dir == 0.0 && i < xs.len() {
        let x = xs[i];
        if x - cv > gate {
            dir = 1.0;
            cv = x;
            ci = offset + i;
        } else if cv - x > gate {
            dir = -1.0;
            cv = x;
            ci = offset + i;
        }
        i += 1;
    }
    // Detection goes into a small buffer, then the (branchy) stack rule runs per reversal. On a
    // random walk half the samples are reversals, so a data-dependent branch per sample would
    // mispredict constantly. With no gate, a sample is a reversal exactly when the sign of the
    // difference changes, which has no loop-carried dependency and runs at a few cycles per
    // sample; a block containing a repeated sample (plateau) falls back to the state machine.
    const BLOCK: usize = 512;
    let mut buf = [Reversal { index: 0, value: 0.0 }; BLOCK];
    while i < xs.len() {
        let end = (i + BLOCK).min(xs.len());
        let block = &xs[i..end];
        let mut len = 0usize;
        let mut fast = false;
        if gate == 0.0 {
            let mut up_prev = dir > 0.0;
            let d0 = block[0] - cv;
            let mut zero = d0 == 0.0;
            buf[0] = Reversal { index: ci, value: cv };
            len += ((d0 > 0.0) != up_prev) as usize;
            up_prev = d0 > 0.0;
            for k in 1..block.len() {
                let d = block[k] - block[k - 1];
                zero |= d == 0.0;
                buf[len & (BLOCK - 1)] = Reversal { index: offset + i + k - 1, value: block[k - 1] };
                len += ((d > 0.0) != up_prev) as usize;
                up_prev = d > 0.0;
            }
            if !zero {
                fast = true;
                dir = if up_prev { 1.0 } else { -1.0 };
                cv = block[block.len() - 1];
                ci = offset + end - 1;
            }
        }
        if !fast {
            len = 0;
            for (k, &x) in block.iter().enumerate() {
                let d = dir * (x - cv);
                let rev = -d > gate;
                buf[len & (BLOCK - 1)] = Reversal { index: ci, value: cv };
                len += rev as usize;
                let take = (d > 0.0) | rev;
                cv = if take { x } else { cv };
                ci = if take { offset + i + k } else { ci };
                dir = if rev { -dir } else { dir };
            }
        }
        for r in &buf[..len] {
            emit(*r);
        }
        i = end;
    }
    det.dir = dir;
    det.cand = Reversal { index: ci, value: cv };
}

/// The pending last turning point, if the history ever left its first sample.
fn detector_finish(det: &Detector) -> Option<Reversal> {
    (det.started && det.dir != 0.0).then_some(det.cand)
}

// ---------------------------------------------------------------------------------------------
// Stack rules
// ---------------------------------------------------------------------------------------------

/// ASTM three-point rule with the start-point rule. The new point `c` stays in a register until it
/// is known to stay, so a closed range costs one truncate instead of a write and two moves.
#[inline(always)]
fn push_astm<S: CycleSink>(stack: &mut Vec<Reversal>, c: Reversal, sink: &mut S) {
    loop {
        let n = stack.len();
        if n < 2 {
            stack.push(c);
            return;
        }
        let b = stack[n - 1];
        let a = stack[n - 2];
        if (c.value - b.value).abs() < (b.value - a.value).abs() {
            stack.push(c);
            return;
        }
        if n == 2 {
            // Y contains the start point: half cycle, and the start point moves on.
            sink.accept(Cycle::new(0.5, a, b));
            stack[0] = b;
            stack[1] = c;
            return;
        }
        sink.accept(Cycle::new(1.0, a, b));
        stack.truncate(n - 2);
    }
}

/// Four-point rule: count B–C when it is enclosed by A–B and C–D (D is the new point).
#[inline(always)]
fn push_four<S: CycleSink>(stack: &mut Vec<Reversal>, d: Reversal, sink: &mut S) {
    loop {
        let n = stack.len();
        if n < 3 {
            stack.push(d);
            return;
        }
        let c = stack[n - 1];
        let b = stack[n - 2];
        let a = stack[n - 3];
        let inner = (c.value - b.value).abs();
        if inner <= (b.value - a.value).abs() && inner <= (d.value - c.value).abs() {
            sink.accept(Cycle::new(1.0, b, c));
            stack.truncate(n - 2);
        } else {
            stack.push(d);
            return;
        }
    }
}

/// Passes on full cycles only: the ASTM pass with [`Residue::Ignore`] drops the half cycles of
/// ranges that contain the start point (they belong to the residue).
struct FullCyclesOnly<'a, S>(&'a mut S);

impl<S: CycleSink> CycleSink for FullCyclesOnly<'_, S> {
    #[inline(always)]
    fn accept(&mut self, cycle: Cycle) {
        if cycle.count == 1.0 {
            self.0.accept(cycle)
        }
    }
}

fn residue_half_cycles<S: CycleSink>(residue: &[Reversal], sink: &mut S) {
    for w in residue.windows(2) {
        sink.accept(Cycle::new(0.5, w[0], w[1]));
    }
}

/// Counts the closed loops of a repeating history whose one-pass four-point residue is `residue`:
/// the residue is laid twice end to end (merging the junction if it is not a turning point) and
/// counted again; those loops are the cycles that close across the period boundary.
fn residue_closed<S: CycleSink>(residue: &[Reversal], sink: &mut S) {
    if residue.len() < 2 {
        return;
    }
    let mut doubled: Vec<Reversal> = Vec::with_capacity(2 * residue.len());
    for r in residue.iter().chain(residue.iter()) {
        push_turning(&mut doubled, *r);
    }
    let mut stack = Vec::with_capacity(doubled.len());
    for r in doubled {
        push_four(&mut stack, r, sink);
    }
}

/// Appends `r` keeping `v` a strict turning-point sequence (equal values and monotone runs merge).
fn push_turning(v: &mut Vec<Reversal>, r: Reversal) {
    let n = v.len();
    if n >= 1 && v[n - 1].value == r.value {
        return;
    }
    if n >= 2 && (v[n - 1].value - v[n - 2].value) * (r.value - v[n - 1].value) > 0.0 {
        v[n - 1] = r;
        return;
    }
    v.push(r);
}

// ---------------------------------------------------------------------------------------------
// Streaming counter
// ---------------------------------------------------------------------------------------------

/// Streaming rainflow counter: feed chunks with [`push`](Self::push), then [`finish`](Self::finish).
///
/// The counter carries the stack of unclosed turning points and the pending last point across
/// chunks, so any chunking gives exactly the cycles of one pass over the concatenated history.
/// Indices are global (counted from the first sample of the first chunk).
///
/// ```
/// # fn main() -> Result<(), drilltwin::fatigue::FatigueError> {
/// use drilltwin::fatigue::{count_cycles, CycleStats, RainflowCounter, RainflowParams};
///
/// let history = [-2.0, 1.0, -3.0, 5.0, -1.0, 3.0, -4.0, 4.0, -2.0];
/// let mut counter = RainflowCounter::new(RainflowParams::default())?;
/// let mut stats = CycleStats::default();
/// for chunk in history.chunks(2) {
///     counter.push(chunk, &mut stats)?;
/// }
/// counter.finish(&mut stats);
/// assert_eq!(stats.total_count, 4.0);
/// assert_eq!(stats.records as usize, count_cycles(&history)?.len());
/// # Ok(())
/// # }
/// ```
#[derive(Debug, Clone)]
pub struct RainflowCounter {
    params: RainflowParams,
    det: Detector,
    stack: Vec<Reversal>,
    samples: usize,
}

impl RainflowCounter {
    /// New counter.
    ///
    /// # Errors
    /// [`FatigueError::InvalidParameter`] for a bad gate.
    pub fn new(params: RainflowParams) -> Result<Self> {
        params.check()?;
        Ok(RainflowCounter { params, det: Detector::new(params.gate), stack: Vec::with_capacity(64), samples: 0 })
    }

    /// Number of samples consumed so far.
    pub fn samples_seen(&self) -> usize {
        self.samples
    }

    /// Unclosed turning points so far (not including the pending last point of the current trend).
    pub fn residue(&self) -> &[Reversal] {
        &self.stack
    }

    /// Counts one chunk. Cycles that close inside it go to `sink`.
    ///
    /// # Errors
    /// [`FatigueError::NonFiniteSample`] with the index relative to `chunk`. The samples before
    /// the offending one have then been consumed, exactly as if the chunk had ended there
    /// ([`samples_seen`](Self::samples_seen) counts them), so the caller can repair or drop the
    /// sample and push `chunk[index..]` (or `chunk[index + 1..]`) to carry on.
    pub fn push<S: CycleSink>(&mut self, chunk: &[f64], sink: &mut S) -> Result<()> {
        // Validate and count in cache-sized pieces: one pass over memory instead of two.
        const PIECE: usize = 1 << 14;
        for (p, piece) in chunk.chunks(PIECE).enumerate() {
            let (good, bad) = match check_finite("history", piece) {
                Ok(()) => (piece, None),
                Err(FatigueError::NonFiniteSample { channel, index, value }) => {
                    let e = FatigueError::NonFiniteSample { channel, index: p * PIECE + index, value };
                    (&piece[..index], Some(e))
                }
                Err(e) => return Err(e),
            };
            self.push_finite(good, sink);
            if let Some(e) = bad {
                return Err(e);
            }
        }
        Ok(())
    }

    fn push_finite<S: CycleSink>(&mut self, xs: &[f64], sink: &mut S) {
        let offset = self.samples;
        self.samples += xs.len();
        let stack = &mut self.stack;
        if !self.params.astm_pass() {
            detect_chunk(&mut self.det, xs, offset, |r| push_four(stack, r, sink))
        } else if self.params.residue == Residue::Ignore {
            let mut full = FullCyclesOnly(sink);
            detect_chunk(&mut self.det, xs, offset, |r| push_astm(stack, r, &mut full))
        } else {
            detect_chunk(&mut self.det, xs, offset, |r| push_astm(stack, r, sink))
        }
    }

    /// Like [`push`](Self::push) but returns the cycles closed in this chunk.
    pub fn push_collect(&mut self, chunk: &[f64]) -> Result<Vec<Cycle>> {
        let mut out = Vec::new();
        self.push(chunk, &mut |c| out.push(c))?;
        Ok(out)
    }

    /// Ends the history: the pending last point joins the stack and the residue is handled by
    /// [`RainflowParams::effective_residue`]: counted as half cycles ([`Residue::Half`], the
    /// default of [`CountingMode::Astm`] and [`CountingMode::FourPoint`]), dropped
    /// ([`Residue::Ignore`]) or repeated once so that it yields full cycles only
    /// ([`Residue::Repeat`], always for [`CountingMode::Closed`]).
    /// Returns the final residue (turning points never closed in the one-pass count).
    pub fn finish<S: CycleSink>(mut self, sink: &mut S) -> Vec<Reversal> {
        let residue = self.params.effective_residue();
        if let Some(r) = detector_finish(&self.det) {
            if !self.params.astm_pass() {
                push_four(&mut self.stack, r, sink)
            } else if residue == Residue::Ignore {
                push_astm(&mut self.stack, r, &mut FullCyclesOnly(sink))
            } else {
                push_astm(&mut self.stack, r, sink)
            }
        }
        match residue {
            Residue::Half => residue_half_cycles(&self.stack, sink),
            Residue::Ignore => {}
            Residue::Repeat => residue_closed(&self.stack, sink),
        }
        self.stack
    }

    /// Like [`finish`](Self::finish) but returns the residue cycles.
    pub fn finish_collect(self) -> Vec<Cycle> {
        let mut out = Vec::new();
        self.finish(&mut |c| out.push(c));
        out
    }
}

// ---------------------------------------------------------------------------------------------
// One-shot API
// ---------------------------------------------------------------------------------------------

/// Counts `samples` with `params`, handing every cycle to `sink`. Returns the one-pass residue.
///
/// # Errors
/// [`FatigueError::NonFiniteSample`] naming the first NaN/inf sample (nothing is counted), or a bad
/// gate.
pub fn count_with<S: CycleSink>(samples: &[f64], params: RainflowParams, sink: &mut S) -> Result<Vec<Reversal>> {
    let mut counter = RainflowCounter::new(params)?;
    counter.push(samples, sink)?;
    Ok(counter.finish(sink))
}

/// ASTM E1049-85 rainflow count (three-point, half cycles from the residue, no gate).
///
/// # Errors
/// [`FatigueError::NonFiniteSample`] naming the first NaN/inf sample.
pub fn count_cycles(samples: &[f64]) -> Result<Vec<Cycle>> {
    count_cycles_with(samples, RainflowParams::default())
}

/// Rainflow count with explicit parameters, collected into a `Vec`.
pub fn count_cycles_with(samples: &[f64], params: RainflowParams) -> Result<Vec<Cycle>> {
    let mut out = Vec::with_capacity(samples.len() / 4 + 1);
    count_with(samples, params, &mut |c| out.push(c))?;
    Ok(out)
}

/// Closed (repeating-history) count: full cycles only, as Code_Aster does.
pub fn count_closed(samples: &[f64]) -> Result<Vec<Cycle>> {
    count_cycles_with(samples, RainflowParams::new(0.0, CountingMode::Closed))
}

/// Closed loops and residue of a four-point count.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LoopsAndResidue {
    /// Closed loops (all with count 1.0), in counting order.
    pub loops: Vec<Cycle>,
    /// Turning points never closed, in time order.
    pub residue: Vec<Reversal>,
}

/// Four-point count that returns closed loops and the residue without counting the residue.
pub fn four_point(samples: &[f64], gate: f64) -> Result<LoopsAndResidue> {
    let params = RainflowParams::new(gate, CountingMode::FourPoint);
    let mut counter = RainflowCounter::new(params)?;
    let mut loops = Vec::new();
    counter.push(samples, &mut |c| loops.push(c))?;
    if let Some(r) = detector_finish(&counter.det) {
        push_four(&mut counter.stack, r, &mut |c| loops.push(c));
    }
    Ok(LoopsAndResidue { loops, residue: counter.stack })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn by_range(cycles: &[Cycle]) -> Vec<(f64, f64)> {
        let mut out: Vec<(f64, f64)> = Vec::new();
        let mut cs: Vec<_> = cycles.iter().map(|c| (c.range, c.count)).collect();
        cs.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (r, n) in cs {
            match out.last_mut() {
                Some(last) if (last.0 - r).abs() < 1e-9 => last.1 += n,
                _ => out.push((r, n)),
            }
        }
        out
    }

    const ASTM: [f64; 9] = [-2.0, 1.0, -3.0, 5.0, -1.0, 3.0, -4.0, 4.0, -2.0];

    #[test]
    fn astm_e1049_counts_by_range() {
        let c = count_cycles(&ASTM).unwrap();
        assert_eq!(by_range(&c), vec![(3.0, 0.5), (4.0, 1.5), (6.0, 0.5), (8.0, 1.0), (9.0, 0.5)]);
    }

    #[test]
    fn astm_e1049_cycle_list_with_indices() {
        let c = count_cycles(&ASTM).unwrap();
        let got: Vec<_> = c.iter().map(|c| (c.count, c.range, c.mean, c.start, c.end)).collect();
        let want = vec![
            (0.5, 3.0, -0.5, 0, 1),
            (0.5, 4.0, -1.0, 1, 2),
            (1.0, 4.0, 1.0, 4, 5),
            (0.5, 8.0, 1.0, 2, 3),
            (0.5, 9.0, 0.5, 3, 6),
            (0.5, 8.0, 0.0, 6, 7),
            (0.5, 6.0, 1.0, 7, 8),
        ];
        assert_eq!(got, want);
    }

    #[test]
    fn astm_e1049_closed_full_cycles() {
        let c = count_closed(&ASTM).unwrap();
        assert!(c.iter().all(|c| c.count == 1.0));
        let mut r: Vec<f64> = c.iter().map(|c| c.range).collect();
        r.sort_by(|a, b| b.total_cmp(a));
        assert_eq!(r, vec![9.0, 7.0, 4.0, 3.0]);
    }

    fn astm_with(residue: Residue, mode: CountingMode) -> Vec<(f64, f64)> {
        by_range(&count_cycles_with(&ASTM, RainflowParams::new(0.0, mode).with_residue(residue)).unwrap())
    }

    #[test]
    fn astm_e1049_residue_variants_by_hand() {
        // Half (ASTM E1049-85 Table/Fig. 6 counts): ranges 3 (0.5), 4 (1.5), 6 (0.5), 8 (1.0), 9 (0.5).
        assert_eq!(
            astm_with(Residue::Half, CountingMode::Astm),
            vec![(3.0, 0.5), (4.0, 1.5), (6.0, 0.5), (8.0, 1.0), (9.0, 0.5)]
        );
        // Ignore: the only closed loop of the pass is −1 → 3 (range 4, samples 4–5); every other
        // range contains the start point or stays on the stack, so it is residue.
        assert_eq!(astm_with(Residue::Ignore, CountingMode::Astm), vec![(4.0, 1.0)]);
        assert_eq!(astm_with(Residue::Ignore, CountingMode::FourPoint), vec![(4.0, 1.0)]);
        // Repeat, by hand: the pass closes −1 → 3; residue −2, 1, −3, 5, −4, 4, −2. Laid twice
        // (−2, 1, −3, 5, −4, 4, −2, 1, −3, 5, −4, 4, −2) the four-point rule closes 1/−2 (range 3,
        // enclosed by 6 and 4), then 4/−3 (7, enclosed by 8 and 8), then −4/5 (9, enclosed by 9
        // and 9): full cycles 3, 4, 7, 9, the E1049 repeating-history count.
        let want = vec![(3.0, 1.0), (4.0, 1.0), (7.0, 1.0), (9.0, 1.0)];
        assert_eq!(astm_with(Residue::Repeat, CountingMode::Astm), want);
        assert_eq!(astm_with(Residue::Repeat, CountingMode::FourPoint), want);
        assert_eq!(astm_with(Residue::Ignore, CountingMode::Closed), want, "closed always repeats");
    }

    #[test]
    fn short_series_residue_by_hand() {
        // 0, 4, 1, 3, 0. ASTM: 1 → 3 closes (range 2, full); 0 → 4 contains the start point
        // (half); 4 → 0 is left at the end (half). Ignore keeps the loop only. Repeat: residue
        // 0, 4, 0 laid twice is 0, 4, 0, 4, 0, which closes 4 → 0 once: one full cycle of 4.
        let h = [0.0, 4.0, 1.0, 3.0, 0.0];
        let count = |r| by_range(&count_cycles_with(&h, RainflowParams::default().with_residue(r)).unwrap());
        assert_eq!(count(Residue::Half), vec![(2.0, 1.0), (4.0, 1.0)]);
        assert_eq!(count(Residue::Ignore), vec![(2.0, 1.0)]);
        assert_eq!(count(Residue::Repeat), vec![(2.0, 1.0), (4.0, 1.0)]);
        let half: Vec<f64> =
            count_cycles_with(&h, RainflowParams::default()).unwrap().iter().map(|c| c.count).collect();
        assert_eq!(half, vec![1.0, 0.5, 0.5]);
        let rep: Vec<f64> = count_cycles_with(&h, RainflowParams::default().with_residue(Residue::Repeat))
            .unwrap()
            .iter()
            .map(|c| c.count)
            .collect();
        assert_eq!(rep, vec![1.0, 1.0]);
    }

    #[test]
    fn second_three_point_case() {
        let h = [
            -1.5, 1.0, -3.0, 10.0, -1.0, 3.0, -8.0, 4.0, -2.0, 6.0, -1.0, -4.0, -8.0, 2.0, 1.0, -5.0, 0.0, 2.5, -4.0,
            1.0, 0.0, 2.0, -0.5,
        ];
        let c = count_cycles(&h).unwrap();
        assert_eq!(
            by_range(&c),
            vec![
                (1.0, 1.0),
                (2.5, 1.0),
                (4.0, 1.5),
                (6.0, 1.5),
                (6.5, 0.5),
                (7.0, 1.0),
                (10.5, 0.5),
                (13.0, 0.5),
                (14.0, 1.0),
                (18.0, 0.5)
            ]
        );
    }

    const REV: [f64; 16] = [2.0, -14.0, 10.0, 0.0, 13.0, -9.0, 11.0, -8.0, 8.0, -9.0, 15.0, -4.0, 10.0, 0.0, 13.0, 0.0];

    #[test]
    fn reversal_example_half_cycle_method() {
        let c = count_cycles(&REV).unwrap();
        assert_eq!(
            by_range(&c),
            vec![
                (10.0, 2.0),
                (13.0, 0.5),
                (16.0, 1.5),
                (17.0, 0.5),
                (19.0, 0.5),
                (20.0, 1.0),
                (22.0, 1.0),
                (29.0, 0.5)
            ]
        );
    }

    #[test]
    fn reversal_example_closed() {
        let c = count_closed(&REV).unwrap();
        assert!(c.iter().all(|c| c.count == 1.0));
        let mut r: Vec<f64> = c.iter().map(|c| c.range).collect();
        r.sort_by(|a, b| a.total_cmp(b));
        assert_eq!(r, vec![2.0, 10.0, 10.0, 16.0, 17.0, 20.0, 22.0, 29.0]);
    }

    #[test]
    fn haibach_closed_loops_and_residue() {
        let h = [2.0, 5.0, 3.0, 6.0, 2.0, 3.0, 1.0, 6.0, 1.0, 4.0, 2.0, 3.0, 1.0, 4.0, 2.0, 5.0, 3.0, 4.0, 2.0];
        let lr = four_point(&h, 0.0).unwrap();
        let loops: Vec<_> = lr.loops.iter().map(|c| (c.from, c.to)).collect();
        assert_eq!(loops, vec![(5.0, 3.0), (2.0, 3.0), (1.0, 6.0), (2.0, 3.0), (1.0, 4.0), (4.0, 2.0), (3.0, 4.0)]);
        let rv: Vec<f64> = lr.residue.iter().map(|r| r.value).collect();
        let ri: Vec<usize> = lr.residue.iter().map(|r| r.index).collect();
        assert_eq!(rv, vec![2.0, 6.0, 1.0, 5.0, 2.0]);
        assert_eq!(ri, vec![0, 3, 12, 15, 18]);
    }

    #[test]
    fn reversals_drop_plateaus_and_monotone_points() {
        let r = reversals(&[0.0, 0.0, 1.0, 2.0, 2.0, 1.0, -1.0, -1.0], 0.0).unwrap();
        let got: Vec<_> = r.iter().map(|r| (r.index, r.value)).collect();
        assert_eq!(got, vec![(0, 0.0), (3, 2.0), (6, -1.0)]);
    }

    #[test]
    fn hysteresis_gate_filters_small_excursions() {
        let h = [0.0, 10.0, 9.5, 10.2, 0.0, 0.4, -10.0];
        let r = reversals(&h, 1.0).unwrap();
        let got: Vec<_> = r.iter().map(|r| (r.index, r.value)).collect();
        assert_eq!(got, vec![(0, 0.0), (3, 10.2), (6, -10.0)]);
        let bad = reversals(&h, -1.0).unwrap_err();
        assert!(matches!(bad, FatigueError::InvalidParameter { name: "gate", .. }));
    }

    #[test]
    fn degenerate_histories() {
        assert!(count_cycles(&[]).unwrap().is_empty());
        assert!(count_cycles(&[3.0]).unwrap().is_empty());
        assert!(count_cycles(&[3.0; 10]).unwrap().is_empty());
        assert!(count_closed(&[3.0; 10]).unwrap().is_empty());
        let c = count_cycles(&[0.0, 1.0]).unwrap();
        assert_eq!(c.len(), 1);
        assert_eq!(c[0].count, 0.5);
    }

    #[test]
    fn nan_names_index() {
        let mut h = vec![0.0; 20];
        h[17] = f64::NAN;
        let err = count_cycles(&h).unwrap_err();
        assert!(matches!(err, FatigueError::NonFiniteSample { index: 17, .. }));
        assert!(err.to_string().contains("sample 17 is NaN"));
    }

    #[test]
    fn streaming_chunk_error_leaves_counter_usable() {
        let mut c = RainflowCounter::new(RainflowParams::default()).unwrap();
        let mut all = c.push_collect(&ASTM[..4]).unwrap();
        let dirty = [ASTM[4], ASTM[5], f64::INFINITY, ASTM[6], ASTM[7], ASTM[8]];
        let err = c.push(&dirty, &mut |x| all.push(x)).unwrap_err();
        assert!(matches!(err, FatigueError::NonFiniteSample { index: 2, .. }));
        assert_eq!(c.samples_seen(), 6);
        all.extend(c.push_collect(&dirty[3..]).unwrap());
        all.extend(c.finish_collect());
        let clean: Vec<Cycle> = count_cycles(&ASTM).unwrap();
        // Indices after the dropped sample shift by one; the cycles are otherwise identical.
        let strip = |v: &[Cycle]| v.iter().map(|c| (c.count, c.range, c.mean)).collect::<Vec<_>>();
        assert_eq!(strip(&all), strip(&clean));
    }

    #[test]
    fn nan_deep_in_a_long_chunk_is_reported_with_chunk_index() {
        let mut h: Vec<f64> = (0..100_000).map(|i| ((i * 7919) % 1000) as f64).collect();
        h[54_321] = f64::NAN;
        let mut c = RainflowCounter::new(RainflowParams::default()).unwrap();
        let err = c.push(&h, &mut |_| {}).unwrap_err();
        assert!(matches!(err, FatigueError::NonFiniteSample { index: 54_321, .. }));
        assert_eq!(c.samples_seen(), 54_321);
    }

    fn sorted_ranges(c: &[Cycle]) -> Vec<(f64, f64)> {
        let mut v: Vec<(f64, f64)> = c.iter().map(|c| (c.range, c.count)).collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
        v
    }

    fn close(a: &[(f64, f64)], b: &[(f64, f64)], tol: f64) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x.0 - y.0).abs() <= tol && x.1 == y.1)
    }

    fn history() -> impl Strategy<Value = Vec<f64>> {
        // Integer-valued samples make ties common, which is where counters usually go wrong.
        prop::collection::vec((-20i32..20).prop_map(f64::from), 0..60)
    }

    proptest! {
        #[test]
        fn total_count_is_half_of_reversals_minus_one(h in history()) {
            let r = reversals(&h, 0.0).unwrap();
            let c = count_cycles(&h).unwrap();
            let total: f64 = c.iter().map(|c| c.count).sum();
            let want = if r.is_empty() { 0.0 } else { (r.len() as f64 - 1.0) / 2.0 };
            prop_assert!((total - want).abs() < 1e-12);
        }

        #[test]
        fn largest_range_is_max_minus_min(h in history()) {
            let c = count_cycles(&h).unwrap();
            let maxr = c.iter().map(|c| c.range).fold(0.0, f64::max);
            let span = if h.is_empty() { 0.0 } else {
                h.iter().cloned().fold(f64::MIN, f64::max) - h.iter().cloned().fold(f64::MAX, f64::min)
            };
            prop_assert_eq!(maxr, span);
            let cc = count_closed(&h).unwrap();
            let maxc = cc.iter().map(|c| c.range).fold(0.0, f64::max);
            prop_assert_eq!(maxc, span);
        }

        #[test]
        fn monotone_insertions_and_repeats_change_nothing(h in history(), seed in any::<u64>()) {
            let base = count_cycles(&h).unwrap();
            let mut s = seed | 1;
            let mut padded = Vec::new();
            for w in 0..h.len() {
                padded.push(h[w]);
                s ^= s << 13; s ^= s >> 7; s ^= s << 17;
                if s % 3 == 0 { padded.push(h[w]); }
                if w + 1 < h.len() && s % 5 < 2 {
                    let t = ((s >> 20) % 1000) as f64 / 1000.0;
                    padded.push(h[w] + t * (h[w + 1] - h[w]));
                }
            }
            let got = count_cycles(&padded).unwrap();
            let strip = |c: &[Cycle]| c.iter().map(|c| (c.count, c.range, c.mean, c.from, c.to)).collect::<Vec<_>>();
            prop_assert_eq!(strip(&got), strip(&base));
        }

        #[test]
        fn closed_invariant_under_rotation_reversal_negation_affine(h in history(), k in 0usize..60, a in 0.5f64..3.0, b in -5.0f64..5.0) {
            let base = sorted_ranges(&count_closed(&h).unwrap());
            if !h.is_empty() {
                let k = k % h.len();
                let rot: Vec<f64> = h[k..].iter().chain(h[..k].iter()).cloned().collect();
                prop_assert_eq!(&sorted_ranges(&count_closed(&rot).unwrap()), &base);
            }
            let rev: Vec<f64> = h.iter().rev().cloned().collect();
            prop_assert_eq!(&sorted_ranges(&count_closed(&rev).unwrap()), &base);
            let neg: Vec<f64> = h.iter().map(|x| -x).collect();
            prop_assert_eq!(&sorted_ranges(&count_closed(&neg).unwrap()), &base);
            let aff: Vec<f64> = h.iter().map(|x| a * x + b).collect();
            let scaled: Vec<(f64, f64)> = base.iter().map(|(r, n)| (a * r, *n)).collect();
            prop_assert!(close(&sorted_ranges(&count_closed(&aff).unwrap()), &scaled, 1e-9));
            prop_assert!(count_closed(&h).unwrap().iter().all(|c| c.count == 1.0));
        }

        #[test]
        fn closed_count_has_one_full_cycle_per_pair_of_periodic_reversals(h in history()) {
            // Turning points of the history seen as a ring: drop repeats and points inside a
            // monotone run until none is left.
            let mut ring: Vec<f64> = reversals(&h, 0.0).unwrap().iter().map(|r| r.value).collect();
            loop {
                let n = ring.len();
                if n < 2 { break; }
                let pos = (0..n).position(|i| {
                    let (p, c, q) = (ring[(i + n - 1) % n], ring[i], ring[(i + 1) % n]);
                    c == q || (c - p) * (q - c) > 0.0
                });
                match pos { Some(i) => { ring.remove(i); } None => break }
            }
            let k = if ring.len() < 2 { 0 } else { ring.len() };
            let total: f64 = count_closed(&h).unwrap().iter().map(|c| c.count).sum();
            prop_assert_eq!(total, k as f64 / 2.0);
        }

        #[test]
        fn chunked_streaming_equals_one_pass(h in history(), cuts in prop::collection::vec(0usize..60, 0..6), gate in 0.0f64..3.0, mode in 0u8..3, residue in 0u8..3) {
            let mode = [CountingMode::Astm, CountingMode::FourPoint, CountingMode::Closed][mode as usize];
            let residue = [Residue::Half, Residue::Ignore, Residue::Repeat][residue as usize];
            let params = RainflowParams { gate, mode, residue };
            let one = count_cycles_with(&h, params).unwrap();
            let mut cuts: Vec<usize> = cuts.into_iter().map(|c| c.min(h.len())).collect();
            cuts.sort();
            let mut counter = RainflowCounter::new(params).unwrap();
            let mut got = Vec::new();
            let mut prev = 0;
            for c in cuts.into_iter().chain(std::iter::once(h.len())) {
                got.extend(counter.push_collect(&h[prev..c]).unwrap());
                prev = c;
            }
            got.extend(counter.finish_collect());
            prop_assert_eq!(got, one);
        }

        #[test]
        fn ignore_keeps_exactly_the_full_cycles_of_half(h in history(), gate in 0.0f64..3.0, mode in 0u8..2) {
            let mode = [CountingMode::Astm, CountingMode::FourPoint][mode as usize];
            let half = count_cycles_with(&h, RainflowParams::new(gate, mode)).unwrap();
            let ignore = count_cycles_with(&h, RainflowParams::new(gate, mode).with_residue(Residue::Ignore)).unwrap();
            let full: Vec<Cycle> = half.into_iter().filter(|c| c.count == 1.0).collect();
            prop_assert_eq!(ignore, full);
        }

        #[test]
        fn repeat_is_the_closed_count(h in history(), gate in 0.0f64..3.0) {
            let closed = count_cycles_with(&h, RainflowParams::new(gate, CountingMode::Closed)).unwrap();
            for mode in [CountingMode::Astm, CountingMode::FourPoint] {
                let rep = count_cycles_with(&h, RainflowParams::new(gate, mode).with_residue(Residue::Repeat)).unwrap();
                prop_assert_eq!(&rep, &closed);
            }
        }

        #[test]
        fn indices_point_at_the_cycle_values(h in history(), gate in 0.0f64..3.0) {
            for c in count_cycles_with(&h, RainflowParams::new(gate, CountingMode::Astm)).unwrap() {
                prop_assert_eq!(h[c.start], c.from);
                prop_assert_eq!(h[c.end], c.to);
            }
        }
    }
    /// Plain reference: collapse repeats, keep strict turning points, ASTM with `Vec::remove(0)`.
    fn reference_astm(h: &[f64]) -> Vec<(f64, f64, f64, usize, usize)> {
        let mut pts: Vec<(usize, f64)> = Vec::new();
        for (i, &x) in h.iter().enumerate() {
            if let Some(&(_, last)) = pts.last()
                && last == x
            {
                continue;
            }
            if pts.len() >= 2 {
                let (_, a) = pts[pts.len() - 2];
                let (_, b) = pts[pts.len() - 1];
                if (b - a) * (x - b) > 0.0 {
                    pts.pop();
                }
            }
            pts.push((i, x));
        }
        let mut out = Vec::new();
        let mut st: Vec<(usize, f64)> = Vec::new();
        for p in pts {
            st.push(p);
            while st.len() >= 3 {
                let n = st.len();
                let x = (st[n - 1].1 - st[n - 2].1).abs();
                let y = (st[n - 2].1 - st[n - 3].1).abs();
                if x < y {
                    break;
                }
                let (a, b) = (st[n - 3], st[n - 2]);
                if n == 3 {
                    out.push((0.5, (b.1 - a.1).abs(), 0.5 * (a.1 + b.1), a.0, b.0));
                    st.remove(0);
                } else {
                    out.push((1.0, (b.1 - a.1).abs(), 0.5 * (a.1 + b.1), a.0, b.0));
                    st.remove(n - 2);
                    st.remove(n - 3);
                }
            }
        }
        for w in st.windows(2) {
            out.push((0.5, (w[1].1 - w[0].1).abs(), 0.5 * (w[0].1 + w[1].1), w[0].0, w[1].0));
        }
        out
    }

    fn long_history() -> impl Strategy<Value = Vec<f64>> {
        // Long enough to cross several 512-sample detection blocks; steps of 0 create plateaus so
        // blocks alternate between the fast path and the state machine.
        (prop::collection::vec(-3i32..4, 0..3000), any::<bool>()).prop_map(|(steps, smooth)| {
            let mut x = 0.0;
            steps
                .into_iter()
                .map(|s| {
                    x += if smooth && s == 0 { 0.5 } else { f64::from(s) };
                    x
                })
                .collect()
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn matches_reference_implementation_on_long_histories(h in long_history(), chunk in 1usize..2000) {
            let want = reference_astm(&h);
            let got: Vec<_> = count_cycles(&h).unwrap().iter().map(|c| (c.count, c.range, c.mean, c.start, c.end)).collect();
            prop_assert_eq!(&got, &want);
            let mut ctr = RainflowCounter::new(RainflowParams::default()).unwrap();
            let mut streamed = Vec::new();
            for ch in h.chunks(chunk) {
                streamed.extend(ctr.push_collect(ch).unwrap());
            }
            streamed.extend(ctr.finish_collect());
            let streamed: Vec<_> = streamed.iter().map(|c| (c.count, c.range, c.mean, c.start, c.end)).collect();
            prop_assert_eq!(streamed, want);
        }
    }
}
