//! Writes synthetic surface recordings for the ingest benchmark:
//!
//! ```text
//! cargo run --release --example gen_recordings -- DIR [--files N] [--seconds S] [--trips T]
//! ```
//!
//! `DIR/trip-<k>/rec-<i>.mcap`, zstd chunks with a summary; five channels at
//! 100 Hz: motor current (JSON, A), axial acceleration (CDR Float64, m/s^2),
//! rotary speed (CDR Float64, rpm), hook load (JSON, kN), surface torque (JSON,
//! kN*m), matching `bench/ingest_bench_mapping.toml`.

use std::path::PathBuf;

use drilltwin::recordings::testing::{Comp, Layout, Payload, TestChannel, write_mcap};

fn main() -> Result<(), String> {
    let mut args = std::env::args().skip(1);
    let (mut dir, mut files, mut seconds, mut trips) = (None, 200usize, 60u64, 10usize);
    while let Some(a) = args.next() {
        let mut num =
            |name: &str| args.next().and_then(|v| v.parse::<u64>().ok()).ok_or(format!("{name} needs a number"));
        match a.as_str() {
            "--files" => files = num("--files")? as usize,
            "--seconds" => seconds = num("--seconds")?,
            "--trips" => trips = num("--trips")?.max(1) as usize,
            _ => dir = Some(PathBuf::from(a)),
        }
    }
    let dir = dir.ok_or("usage: gen_recordings DIR [--files N] [--seconds S] [--trips T]")?;
    let layout = Layout { comp: Comp::Zstd, summary: true, chunks: true };
    let n = seconds * 100;
    for i in 0..files {
        let t0 = 1_700_000_000_000_000_000u64 + i as u64 * seconds * 1_000_000_000;
        let t = |k: u64| t0 + k * 10_000_000;
        let wave = |k: u64, f: f64| (std::f64::consts::TAU * f * k as f64 * 0.01 + i as f64).sin();
        let ch = |topic: &str, kind: &'static str, f: &dyn Fn(u64) -> Payload| TestChannel {
            topic: topic.into(),
            kind,
            messages: (0..n).map(|k| (t(k), f(k))).collect(),
        };
        let chans = vec![
            ch("/surface/motor_current", "json", &|k| Payload::Json(40.0 + 5.0 * wave(k, 0.5))),
            ch("/surface/axial_acceleration", "float64", &|k| Payload::Float64(0.3 * wave(k, 7.0))),
            ch("/surface/rotary_speed", "float64", &|k| Payload::Float64(60.0 + 20.0 * wave(k, 0.4))),
            ch("/surface/hook_load", "json", &|k| Payload::Json(850.0 + 10.0 * wave(k, 0.1))),
            ch("/surface/surface_torque", "json", &|k| Payload::Json(12.0 + 4.0 * wave(k, 0.4))),
        ];
        let path = dir.join(format!("trip-{:02}", i % trips)).join(format!("rec-{i:05}.mcap"));
        std::fs::create_dir_all(path.parent().unwrap_or(&dir)).map_err(|e| e.to_string())?;
        std::fs::write(&path, write_mcap(&chans, layout)).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    println!("wrote {files} recordings of {seconds} s to {}", dir.display());
    Ok(())
}
