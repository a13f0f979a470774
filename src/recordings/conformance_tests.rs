//! Spec conformance and recovery of the MCAP reader, against independent oracles: the official
//! MCAP conformance suite (each file's `.json` lists the records it holds, written by the MCAP
//! project), and the `mcap` crate's own summary reader on the uncut file.

use std::path::{Path, PathBuf};

use super::*;

fn suite_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/mcap/conformance")
}

/// Every `.mcap` of the suite, sorted.
fn suite_files() -> Vec<PathBuf> {
    let mut out = Vec::new();
    for group in std::fs::read_dir(suite_dir()).unwrap() {
        let group = group.unwrap().path();
        if !group.is_dir() {
            continue;
        }
        for f in std::fs::read_dir(&group).unwrap() {
            let f = f.unwrap().path();
            if f.extension().is_some_and(|e| e == "mcap") {
                out.push(f);
            }
        }
    }
    out.sort();
    out
}

/// (topic, log time, data) of every Message record the `.json` beside `mcap` lists, in order.
fn expected_messages(mcap: &Path) -> Vec<(String, u64, Vec<u8>)> {
    let text = std::fs::read_to_string(mcap.with_extension("json")).unwrap();
    let doc: serde_json::Value = serde_json::from_str(&text).unwrap();
    let field = |r: &serde_json::Value, name: &str| -> serde_json::Value {
        r["fields"].as_array().unwrap().iter().find(|f| f[0] == name).unwrap_or_else(|| panic!("{name}"))[1].clone()
    };
    let int = |v: serde_json::Value| v.as_str().unwrap().parse::<u64>().unwrap();
    let mut topics = std::collections::BTreeMap::new();
    let mut out = Vec::new();
    for r in doc["records"].as_array().unwrap() {
        match r["type"].as_str().unwrap() {
            "Channel" => {
                topics.insert(int(field(r, "id")), field(r, "topic").as_str().unwrap().to_string());
            }
            "Message" => {
                let data: Vec<u8> =
                    field(r, "data").as_array().unwrap().iter().map(|b| b.as_str().unwrap().parse().unwrap()).collect();
                let channel = int(field(r, "channel_id"));
                let topic = topics.get(&channel).cloned().unwrap_or_else(|| format!("<channel {channel}>"));
                out.push((topic, int(field(r, "log_time")), data));
            }
            _ => {}
        }
    }
    out
}

fn read_all(f: &McapFile, via: ReadPath) -> Vec<(String, u64, Vec<u8>)> {
    let mut got = Vec::new();
    f.for_each_message_via(via, |m| {
        got.push((m.channel.topic.clone(), m.log_time_ns, m.data.to_vec()));
        Ok(())
    })
    .unwrap_or_else(|e| panic!("{e}"));
    got
}

#[test]
fn every_conformance_file_yields_exactly_the_messages_its_json_lists() {
    let files = suite_files();
    assert_eq!(files.len(), 416, "the suite holds 416 valid files");
    for path in &files {
        let name = path.strip_prefix(suite_dir()).unwrap().display().to_string();
        let want = expected_messages(path);
        let f = McapFile::open(path).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(f.damaged_end().is_none(), "{name}: {:?}", f.damaged_end());
        assert_eq!(read_all(&f, ReadPath::Streaming), want, "{name}: linear walk");
        // The indexed path: the same messages in the same order (chunks are in file order).
        assert_eq!(read_all(&f, ReadPath::Indexed), want, "{name}: indexed path");
        let s = f.streamed_summary().unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(s.message_count, want.len() as u64, "{name}");
        assert!(s.warnings.is_empty() && s.recovery.is_none(), "{name}: {:?} {:?}", s.warnings, s.recovery);
        if let Some((topic, _, _)) = want.first() {
            assert_eq!(s.topic(topic).unwrap().message_count, want.len() as u64, "{name}");
        }
        // The quick summary lists the same channels and counts, from wherever it took them.
        let q = f.summary().unwrap_or_else(|e| panic!("{name}: {e}"));
        let key = |s: &RecordingSummary| -> Vec<(u16, String, String, u64)> {
            s.topics.iter().map(|t| (t.channel_id, t.topic.clone(), t.schema_name.clone(), t.message_count)).collect()
        };
        assert_eq!(key(&q), key(&s), "{name}");
        assert_eq!(q.message_count, s.message_count, "{name}");
    }
}

#[test]
fn conformance_cases_the_old_reader_rejected_resolve_their_schema_and_channel() {
    // `rch` without `rsh`: the summary repeats the channel, its schema is only in the data section.
    let f = McapFile::open(&suite_dir().join("OneMessage/OneMessage-rch.mcap")).unwrap();
    let s = f.summary().unwrap();
    assert_eq!(s.topic("example").map(|t| (t.schema_name.as_str(), t.message_count)), Some(("Example", 1)));
    // Statistics without any channel in the summary: the channel is in the data section.
    let f = McapFile::open(&suite_dir().join("TenMessages/TenMessages-ch-rsh-st.mcap")).unwrap();
    let s = f.summary().unwrap();
    assert_eq!(s.topic("example").map(|t| t.message_count), Some(10), "{s}");
    // Chunk indexes without channels in the summary: each Channel precedes its messages in a chunk.
    let f = McapFile::open(&suite_dir().join("TenMessages/TenMessages-ch-chx-mx-st.mcap")).unwrap();
    assert_eq!(read_all(&f, ReadPath::Indexed).len(), 10);
}

/// Messages the `mcap` crate reads from the whole file in the chunks that end by `cut`, and the
/// end of the last such chunk: what a reader of the first `cut` bytes can recover.
fn complete_chunks_before(bytes: &[u8], cut: usize) -> (Vec<(String, u64, Vec<u8>)>, u64) {
    let summary = mcap::Summary::read(bytes).unwrap().expect("the sample has a summary");
    let mut chunks: Vec<_> = summary.chunk_indexes.iter().collect();
    chunks.sort_by_key(|c| c.chunk_start_offset);
    let mut out = Vec::new();
    let mut end = 0;
    for c in chunks {
        if (c.chunk_start_offset + c.chunk_length) as usize > cut {
            break;
        }
        for m in summary.stream_chunk(bytes, c).unwrap() {
            let m = m.unwrap();
            out.push((m.channel.topic.clone(), m.log_time, m.data.to_vec()));
        }
        end = c.chunk_start_offset + c.chunk_length;
    }
    (out, end)
}

#[test]
fn a_file_cut_short_is_read_up_to_its_last_complete_chunk() {
    let full =
        std::fs::read(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/mcap/rosbag2/wbag_0.mcap")).unwrap();
    let data_end = mcap::Summary::read(&full)
        .unwrap()
        .unwrap()
        .chunk_indexes
        .iter()
        .map(|c| c.chunk_start_offset + c.chunk_length)
        .max()
        .unwrap();
    let mut recovered_some = 0;
    for cut in
        [full.len() - 1, full.len() - 100, data_end as usize + 5, full.len() * 2 / 3, full.len() / 2, full.len() / 5]
    {
        let (want, want_end) = complete_chunks_before(&full, cut);
        let f = McapFile::from_bytes(format!("cut_{cut}.mcap"), full[..cut].to_vec()).unwrap();
        assert!(f.damaged_end().unwrap().contains("does not end with the MCAP magic"), "{cut}");
        let got = read_all(&f, ReadPath::Streaming);
        assert_eq!(got.len(), want.len(), "cut at {cut}");
        assert_eq!(got, want, "cut at {cut}");
        let s = f.streamed_summary().unwrap();
        let r = s.recovery.as_ref().expect("a cut file is recovered");
        assert_eq!(s.message_count, want.len() as u64);
        match r.offset {
            // Reading stops at the end of the last complete record: the last complete chunk, or
            // a record after it (message indexes, DataEnd) that the cut left whole.
            Some(offset) => {
                assert!(
                    offset >= want_end && offset <= cut as u64,
                    "cut {cut}: stopped at {offset}, chunks end {want_end}"
                );
                assert!(r.reason.contains(&format!("up to byte {offset}")), "{}", r.reason);
            }
            // Cut inside the summary: the whole data section was there.
            None => {
                assert!(cut as u64 > data_end, "cut {cut} inside the data section (ends {data_end}) but no offset");
                assert!(r.reason.contains("read to its end"), "{}", r.reason);
            }
        }
        recovered_some += usize::from(!want.is_empty());
    }
    assert!(recovered_some >= 3, "the cuts must leave complete chunks to recover");
    // A cut inside the Header record leaves nothing: a `truncated` error, not an empty recording.
    let e = McapFile::from_bytes("header_cut.mcap", full[..12].to_vec()).unwrap_err();
    assert_eq!(e.kind(), "truncated", "{e}");
    assert!(e.to_string().contains("header_cut.mcap"), "{e}");
}

#[test]
fn a_statistics_record_that_disagrees_is_reported_and_counts_come_from_the_messages() {
    use super::testing::*;
    let chans = vec![TestChannel {
        topic: "/mc".into(),
        kind: "json",
        messages: (0..10u64).map(|k| (1_000_000_000 + k * 10_000_000, Payload::Json(k as f64))).collect(),
    }];
    let mut bytes = write_mcap(&chans, Layout::ALL[0]);
    // Overwrite the Statistics record's message_count with 2^63 and clear the summary CRC (a
    // zero CRC means "not computed" in the spec), as a buggy or hostile writer would.
    let at = {
        let f = McapFile::from_bytes("s.mcap", bytes.clone()).unwrap();
        let start = f.mcap_summary().unwrap().start as usize;
        let mut pos = start;
        loop {
            let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
            if bytes[pos] == mcap::records::op::STATISTICS {
                break pos + 9;
            }
            pos += 9 + len;
        }
    };
    bytes[at..at + 8].copy_from_slice(&(1u64 << 63).to_le_bytes());
    let n = bytes.len();
    bytes[n - 8 - 4..n - 8].copy_from_slice(&0u32.to_le_bytes());
    let f = McapFile::from_bytes("stats.mcap", bytes).unwrap();
    assert_eq!(f.summary().unwrap().message_count, 1 << 63, "the quick look shows what the file claims");
    let m: ValidMapping =
        toml::from_str::<MappingSpec>("[[channels]]\nchannel='motor_current'\ntopic='/mc'\nfield='value'\n")
            .unwrap()
            .check()
            .unwrap();
    let r = read_mcap(&f, &m).unwrap();
    assert_eq!(r.summary.message_count, 10);
    assert_eq!(r.summary.statistics_message_count, Some(1 << 63));
    assert!(
        r.summary.warnings.iter().any(|w| w.contains("claims 9223372036854775808 messages, 10 were read")),
        "{:?}",
        r.summary.warnings
    );
    assert_eq!(r.series[0].value.len(), 10);
}

#[test]
fn a_damaged_summary_section_is_bypassed_by_a_linear_scan() {
    use super::testing::*;
    let chans = vec![TestChannel {
        topic: "/mc".into(),
        kind: "json",
        messages: (0..10u64).map(|k| (1_000_000_000 + k * 10_000_000, Payload::Json(k as f64))).collect(),
    }];
    let mut bytes = write_mcap(&chans, Layout::ALL[1]);
    let start = McapFile::from_bytes("s.mcap", bytes.clone()).unwrap().mcap_summary().unwrap().start as usize;
    bytes[start + 12] ^= 0x40; // inside the first summary record: the CRC no longer matches
    let f = McapFile::from_bytes("badsum.mcap", bytes).unwrap();
    assert!(f.damaged_end().unwrap().contains("CRC"), "{:?}", f.damaged_end());
    let s = f.streamed_summary().unwrap();
    assert_eq!(s.message_count, 10);
    let r = s.recovery.expect("reported");
    assert_eq!(r.offset, None, "the data section itself is whole");
}

#[test]
fn every_prefix_and_every_byte_flip_of_the_suite_reads_or_errors_without_panicking() {
    // Untrusted input: whatever a cut or a flipped bit leaves, the reader answers with messages
    // or an error naming the file, never a panic or an abort.
    let mut recovered = 0;
    for path in suite_files().iter().filter(|p| p.to_string_lossy().contains("TenMessages")) {
        let full = std::fs::read(path).unwrap();
        let mut variants: Vec<Vec<u8>> = (0..full.len()).map(|n| full[..n].to_vec()).collect();
        variants.extend((8..full.len().saturating_sub(8)).map(|i| {
            let mut b = full.clone();
            b[i] ^= 0x55;
            b
        }));
        for bytes in variants {
            match McapFile::from_bytes("variant.mcap", bytes).and_then(|f| f.streamed_summary()) {
                Ok(s) => recovered += usize::from(s.recovery.is_some()),
                Err(e) => assert!(e.to_string().contains("variant.mcap"), "{e}"),
            }
        }
    }
    assert!(recovered > 1000, "cut files are recovered, not rejected ({recovered})");
}
