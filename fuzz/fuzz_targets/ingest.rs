//! Bytes → `McapFile::from_bytes` → summary → metadata → `read_mcap` with the example
//! mappings → `align`: the whole ingest path a field recording takes. Any panic,
//! abort or out-of-memory is a finding; errors are the expected outcome.
#![no_main]

use std::sync::OnceLock;

use drilltwin::recordings::{MappingSpec, McapFile, ValidMapping, align, read_mcap};
use libfuzzer_sys::fuzz_target;

fn mappings() -> &'static [ValidMapping] {
    static M: OnceLock<Vec<ValidMapping>> = OnceLock::new();
    M.get_or_init(|| {
        [
            include_str!("../../datasets/mappings/ros2_surface_example.toml"),
            include_str!("../../datasets/mappings/drilltwin_export.toml"),
        ]
        .iter()
        .map(|t| toml::from_str::<MappingSpec>(t).expect("mapping parses").check().expect("mapping is valid"))
        .collect()
    })
}

fuzz_target!(|data: &[u8]| {
    let Ok(file) = McapFile::from_bytes("fuzz.mcap", data.to_vec()) else { return };
    let _ = file.summary();
    let _ = file.streamed_summary();
    let _ = file.metadata();
    for m in mappings() {
        if let Ok(rec) = read_mcap(&file, m) {
            let series: Vec<_> = rec.series.iter().filter(|s| !s.t_s.is_empty()).cloned().collect();
            if !series.is_empty() {
                let _ = align(&series, &m.alignment);
            }
        }
    }
});
