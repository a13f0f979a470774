//! The `mcap` crate's own reader on a benchmark recording: the Rust peer of
//! `mcap_read_bench` in `bench/mcap_peer.sh`.
//!
//! ```text
//! cargo run --release --example mcap_crate_read -- FILE [--repeat N]
//! ```
//!
//! Reads the file into memory, iterates `mcap::MessageStream` (which decompresses every
//! chunk) and decodes each payload the way a user of the crate would: `serde_json::Value`
//! and its `value` field for JSON, the little-endian f64 after the 4-byte CDR header for
//! ROS 2 `Float64`. Prints two JSON lines, one for the stream alone (`decode: false`) and
//! one with the payloads decoded, each with messages/s (best of `--repeat`, default 3).
//! The time includes reading the file from the page cache, as `mcap_read_bench`'s does
//! (which also hashes it).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

fn pass(path: &PathBuf, decode: bool) -> Result<(usize, f64), String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut n = 0usize;
    let mut sum = 0.0f64;
    for m in mcap::MessageStream::new(&bytes).map_err(|e| e.to_string())? {
        let m = m.map_err(|e| e.to_string())?;
        n += 1;
        if !decode {
            sum += m.data.len() as f64;
            continue;
        }
        sum += match m.channel.message_encoding.as_str() {
            "json" => {
                let v: serde_json::Value = serde_json::from_slice(&m.data).map_err(|e| e.to_string())?;
                v.get("value").and_then(serde_json::Value::as_f64).ok_or("no numeric `value`")?
            }
            "cdr" => f64::from_le_bytes(m.data.get(4..12).ok_or("short CDR payload")?.try_into().expect("8 bytes")),
            other => return Err(format!("unsupported message encoding `{other}`")),
        };
    }
    Ok((n, sum))
}

fn run() -> Result<(), String> {
    let mut args = std::env::args().skip(1);
    let mut file = None;
    let mut repeat = 3usize;
    while let Some(a) = args.next() {
        if a == "--repeat" {
            repeat = args.next().and_then(|n| n.parse().ok()).ok_or("--repeat needs a number")?;
        } else {
            file = Some(PathBuf::from(a));
        }
    }
    let file = file.ok_or("usage: mcap_crate_read FILE [--repeat N]")?;
    let bytes = std::fs::metadata(&file).map(|m| m.len()).unwrap_or(0);
    for decode in [false, true] {
        let mut best = f64::INFINITY;
        let mut n = 0;
        for _ in 0..repeat.max(1) {
            let t = Instant::now();
            let (count, checksum) = pass(&file, decode)?;
            best = best.min(t.elapsed().as_secs_f64());
            n = count;
            std::hint::black_box(checksum);
        }
        println!(
            "{{\"impl\":\"mcap-crate\",\"decode\":{decode},\"messages\":{n},\"seconds\":{best:.6},\"messages_per_s\":{:.1},\"mb_per_s\":{:.1}}}",
            n as f64 / best,
            bytes as f64 / 1e6 / best
        );
    }
    Ok(())
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("mcap_crate_read: {e}");
            ExitCode::from(2)
        }
    }
}
