//! Rainflow throughput on a raw little-endian f64 file.
//!
//! Usage: `rainflow_throughput FILE [REPEATS]`. Counts the history REPEATS times (default 5) per
//! mode and prints one JSON line with the best time per mode, samples/s, and cycle totals
//! (Σ count and Σ count·range) so a peer implementation can be checked against it.
//! On Linux it also reports the thread's CPU time, which is the fairer figure on a machine shared
//! with other jobs.
use std::time::Instant;

use drilltwin::fatigue::{CountingMode, CycleStats, RainflowParams, count_cycles_with, count_with};

/// Nanoseconds of CPU time used by this thread (CLOCK_THREAD_CPUTIME_ID), where available.
#[cfg(target_os = "linux")]
fn cpu_ns() -> Option<u64> {
    #[repr(C)]
    struct Timespec {
        tv_sec: i64,
        tv_nsec: i64,
    }
    unsafe extern "C" {
        fn clock_gettime(clk: i32, tp: *mut Timespec) -> i32;
    }
    const CLOCK_THREAD_CPUTIME_ID: i32 = 3;
    let mut t = Timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `t` is a valid, writable timespec; the call only writes into it.
    let rc = unsafe { clock_gettime(CLOCK_THREAD_CPUTIME_ID, &mut t) };
    (rc == 0).then(|| t.tv_sec as u64 * 1_000_000_000 + t.tv_nsec as u64)
}

#[cfg(not(target_os = "linux"))]
fn cpu_ns() -> Option<u64> {
    None
}

/// JSON number, or null when not finite.
fn num(x: f64) -> String {
    if x.is_finite() { format!("{x:.6}") } else { "null".into() }
}

/// Runs `f` `repeats` times; best wall time and best on-CPU time [s] (NaN when unavailable).
fn time_best<T>(repeats: usize, mut f: impl FnMut() -> T) -> (f64, f64, T) {
    let (mut wall, mut cpu) = (f64::INFINITY, f64::INFINITY);
    let mut out = None;
    for _ in 0..repeats {
        let c0 = cpu_ns();
        let t = Instant::now();
        let v = f();
        wall = wall.min(t.elapsed().as_secs_f64());
        if let (Some(a), Some(b)) = (c0, cpu_ns()) {
            cpu = cpu.min((b - a) as f64 * 1e-9);
        }
        out = Some(v);
    }
    (wall, if cpu.is_finite() { cpu } else { f64::NAN }, out.expect("repeats >= 1"))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args.next().ok_or("usage: rainflow_throughput FILE [REPEATS]")?;
    let repeats: usize = args.next().map(|s| s.parse()).transpose()?.unwrap_or(5).max(1);
    let bytes = std::fs::read(&path)?;
    if bytes.len() % 8 != 0 {
        return Err(format!("{path}: size {} is not a multiple of 8 bytes", bytes.len()).into());
    }
    let x: Vec<f64> = bytes.chunks_exact(8).map(|b| f64::from_le_bytes(b.try_into().unwrap())).collect();
    let n = x.len();
    let mut parts = Vec::new();
    for (name, mode) in [("astm", CountingMode::Astm), ("four_point", CountingMode::FourPoint)] {
        let params = RainflowParams::new(0.0, mode);
        let (best, cpu, stats) = time_best(repeats, || {
            let mut s = CycleStats::default();
            count_with(&x, params, &mut s).map(|_| s)
        });
        let stats = stats?;
        parts.push(format!(
            "\"{name}\":{{\"best_s\":{best:.6},\"best_cpu_s\":{},\"samples_per_s\":{:.1},\"samples_per_cpu_s\":{},\"total_count\":{},\"sum_range\":{:.12e},\"records\":{}}}",
            num(cpu),
            n as f64 / best,
            num(n as f64 / cpu),
            stats.total_count,
            stats.sum_count_range,
            stats.records
        ));
    }
    // The Vec<Cycle> API, for the cost of materialising records.
    let (best, cpu, v) = time_best(repeats, || count_cycles_with(&x, RainflowParams::default()).map(|v| v.len()));
    let len = v?;
    parts.push(format!(
        "\"astm_vec\":{{\"best_s\":{best:.6},\"best_cpu_s\":{},\"samples_per_s\":{:.1},\"samples_per_cpu_s\":{},\"records\":{len}}}",
        num(cpu),
        n as f64 / best,
        num(n as f64 / cpu)
    ));
    println!("{{\"samples\":{n},\"repeats\":{repeats},{}}}", parts.join(","));
    Ok(())
}
