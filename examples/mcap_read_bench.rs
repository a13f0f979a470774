//! Throughput benchmark of the recordings layer.
//!
//! Reads an MCAP file through a mapping (decode + SI conversion + per-channel
//! stats for every mapped message) and prints one JSON line with messages/s.
//!
//! ```text
//! cargo run --release --example mcap_read_bench -- FILE [MAPPING.toml] [--repeat N]
//! ```
//!
//! Without a mapping, the first five JSON topics (field `value`) or CDR
//! `std_msgs/msg/Float64` topics (field `data`) are mapped onto the five
//! surface channels in order. The best of `--repeat` runs (default 3) is reported;
//! the time includes reading the file from disk (page cache) and hashing it.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use drilltwin::recordings::{self, ChannelSpec, MappingSpec, McapFile, SensorChannel};

fn auto_mapping(file: &McapFile) -> Result<MappingSpec, String> {
    let summary = file.summary().map_err(|e| e.to_string())?;
    let mut spec = MappingSpec::default();
    for t in &summary.topics {
        let field = match (t.message_encoding.as_str(), t.schema_name.as_str()) {
            ("json", _) => "value",
            ("cdr", "std_msgs/msg/Float64") => "data",
            _ => continue,
        };
        let Some(channel) = SensorChannel::ALL.get(spec.channels.len()) else { break };
        spec.channels.push(ChannelSpec {
            channel: channel.name().into(),
            topic: t.topic.clone(),
            field: field.into(),
            unit: None,
            scale: None,
            offset: None,
            time: Default::default(),
            nominal_rate_hz: None,
            optional: false,
        });
    }
    Ok(spec)
}

fn run() -> Result<(), String> {
    let mut args = std::env::args().skip(1);
    let mut file = None;
    let mut mapping_path = None;
    let mut repeat = 3usize;
    while let Some(a) = args.next() {
        if a == "--repeat" {
            repeat = args.next().and_then(|n| n.parse().ok()).ok_or("--repeat needs a number")?;
        } else if file.is_none() {
            file = Some(PathBuf::from(a));
        } else {
            mapping_path = Some(PathBuf::from(a));
        }
    }
    let file = file.ok_or("usage: mcap_read_bench FILE [MAPPING.toml] [--repeat N]")?;
    let spec = match &mapping_path {
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()))?;
            toml::from_str::<MappingSpec>(&text).map_err(|e| format!("{}: {e}", p.display()))?
        }
        None => auto_mapping(&McapFile::open(&file).map_err(|e| e.to_string())?)?,
    };
    let mapping = spec.check().map_err(|e| e.to_string())?;
    let mut best = f64::INFINITY;
    let mut last = None;
    for _ in 0..repeat.max(1) {
        let t = Instant::now();
        let rec = recordings::read_recording(&file, &mapping).map_err(|e| e.to_string())?;
        best = best.min(t.elapsed().as_secs_f64());
        last = Some(rec);
    }
    let rec = last.ok_or("no run")?;
    let decoded: usize = rec.series.iter().map(|s| s.t_s.len()).sum();
    let bytes = std::fs::metadata(&file).map(|m| m.len()).unwrap_or(0);
    println!(
        "{{\"impl\":\"rust\",\"file\":{:?},\"bytes\":{},\"read_path\":\"{:?}\",\"messages_total\":{},\"messages_decoded\":{},\"failures\":{},\"seconds\":{:.6},\"messages_per_s\":{:.1},\"mb_per_s\":{:.1}}}",
        file.display().to_string(),
        bytes,
        rec.plan.read_path,
        rec.summary.message_count,
        decoded,
        rec.failures.len(),
        best,
        decoded as f64 / best,
        bytes as f64 / 1e6 / best,
    );
    Ok(())
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("mcap_read_bench: {e}");
            ExitCode::from(2)
        }
    }
}
