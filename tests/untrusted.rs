//! Crafted recordings that declare huge sizes (record lengths, chunk sizes, message
//! counts, schema and attachment lengths, time spans): the reader must return an
//! error (or a bounded result), never abort on an allocation. The files are built
//! byte by byte from the MCAP specification, independently of any writer.

use drilltwin::recordings::{MappingSpec, McapFile, RecordingError, ValidMapping, align, read_mcap};

const MAGIC: &[u8] = b"\x89MCAP0\r\n";

fn rec(op: u8, body: &[u8]) -> Vec<u8> {
    let mut v = vec![op];
    v.extend_from_slice(&(body.len() as u64).to_le_bytes());
    v.extend_from_slice(body);
    v
}
fn s(v: &mut Vec<u8>, x: &str) {
    v.extend_from_slice(&(x.len() as u32).to_le_bytes());
    v.extend_from_slice(x.as_bytes());
}
fn header() -> Vec<u8> {
    let mut b = Vec::new();
    s(&mut b, "");
    s(&mut b, "crafted");
    rec(0x01, &b)
}
fn schema(id: u16, data_len: u32, data: &[u8]) -> Vec<u8> {
    let mut b = id.to_le_bytes().to_vec();
    s(&mut b, "drilltwin/Scalar");
    s(&mut b, "jsonschema");
    b.extend_from_slice(&data_len.to_le_bytes());
    b.extend_from_slice(data);
    rec(0x03, &b)
}
fn channel(id: u16, schema_id: u16, topic: &str) -> Vec<u8> {
    let mut b = id.to_le_bytes().to_vec();
    b.extend_from_slice(&schema_id.to_le_bytes());
    s(&mut b, topic);
    s(&mut b, "json");
    b.extend_from_slice(&0u32.to_le_bytes());
    rec(0x04, &b)
}
fn message(channel: u16, t: u64, data: &[u8]) -> Vec<u8> {
    let mut b = channel.to_le_bytes().to_vec();
    b.extend_from_slice(&0u32.to_le_bytes());
    b.extend_from_slice(&t.to_le_bytes());
    b.extend_from_slice(&t.to_le_bytes());
    b.extend_from_slice(data);
    rec(0x05, &b)
}
fn data_end() -> Vec<u8> {
    rec(0x0F, &0u32.to_le_bytes())
}
fn footer(summary_start: u64) -> Vec<u8> {
    let mut b = summary_start.to_le_bytes().to_vec();
    b.extend_from_slice(&0u64.to_le_bytes());
    b.extend_from_slice(&0u32.to_le_bytes());
    rec(0x02, &b)
}
/// magic, header, `data`, data end, optional `summary` records, footer, magic.
fn file(data: &[&[u8]], summary: &[&[u8]]) -> Vec<u8> {
    let mut v = MAGIC.to_vec();
    v.extend(header());
    for d in data {
        v.extend_from_slice(d);
    }
    v.extend(data_end());
    let start = if summary.is_empty() { 0 } else { v.len() as u64 };
    for r in summary {
        v.extend_from_slice(r);
    }
    v.extend(footer(start));
    v.extend_from_slice(MAGIC);
    v
}
fn statistics(count: u64, channel_counts: &[(u16, u64)]) -> Vec<u8> {
    let mut b = count.to_le_bytes().to_vec();
    b.extend_from_slice(&1u16.to_le_bytes()); // schemas
    b.extend_from_slice(&1u32.to_le_bytes()); // channels
    b.extend_from_slice(&0u32.to_le_bytes()); // attachments
    b.extend_from_slice(&0u32.to_le_bytes()); // metadata
    b.extend_from_slice(&0u32.to_le_bytes()); // chunks
    b.extend_from_slice(&T0.to_le_bytes());
    b.extend_from_slice(&(T0 + 9 * STEP).to_le_bytes());
    b.extend_from_slice(&((channel_counts.len() * 10) as u32).to_le_bytes());
    for (id, n) in channel_counts {
        b.extend_from_slice(&id.to_le_bytes());
        b.extend_from_slice(&n.to_le_bytes());
    }
    rec(0x0B, &b)
}
/// Chunk record with the given declared sizes around `records`.
fn chunk(uncompressed_size: u64, compression: &str, compressed_size: u64, records: &[u8]) -> Vec<u8> {
    chunk_with_crc(uncompressed_size, 0, compression, compressed_size, records) // crc 0 = not checked
}
fn chunk_with_crc(
    uncompressed_size: u64,
    crc: u32,
    compression: &str,
    compressed_size: u64,
    records: &[u8],
) -> Vec<u8> {
    let mut b = T0.to_le_bytes().to_vec();
    b.extend_from_slice(&T0.to_le_bytes());
    b.extend_from_slice(&uncompressed_size.to_le_bytes());
    b.extend_from_slice(&crc.to_le_bytes());
    s(&mut b, compression);
    b.extend_from_slice(&compressed_size.to_le_bytes());
    b.extend_from_slice(records);
    rec(0x06, &b)
}
fn chunk_index(offset: u64, length: u64, compressed: u64, uncompressed: u64) -> Vec<u8> {
    let mut b = T0.to_le_bytes().to_vec();
    b.extend_from_slice(&T0.to_le_bytes());
    b.extend_from_slice(&offset.to_le_bytes());
    b.extend_from_slice(&length.to_le_bytes());
    b.extend_from_slice(&0u32.to_le_bytes()); // message index offsets: empty map
    b.extend_from_slice(&0u64.to_le_bytes()); // message index length
    s(&mut b, "");
    b.extend_from_slice(&compressed.to_le_bytes());
    b.extend_from_slice(&uncompressed.to_le_bytes());
    rec(0x08, &b)
}

const T0: u64 = 1_700_000_000_000_000_000;
const STEP: u64 = 100_000_000;
const SCHEMA: &[u8] = br#"{"type":"object"}"#;

fn mapping() -> ValidMapping {
    toml::from_str::<MappingSpec>(
        "[alignment]\nrate_hz = 10.0\n[[channels]]\nchannel = \"motor_current\"\ntopic = \"/mc\"\nfield = \"value\"\nunit = \"A\"\n",
    )
    .unwrap()
    .check()
    .unwrap()
}

fn messages(n: u64) -> Vec<Vec<u8>> {
    (0..n).map(|k| message(1, T0 + k * STEP, format!(r#"{{"value":{k}}}"#).as_bytes())).collect()
}

/// Opens and reads `bytes` the way ingest does; returns the first error's kind, or "ok".
fn ingest_kind(bytes: Vec<u8>) -> String {
    let file = match McapFile::from_bytes("crafted.mcap", bytes) {
        Ok(f) => f,
        Err(e) => return e.kind().to_string(),
    };
    let _ = file.metadata();
    let m = mapping();
    match read_mcap(&file, &m) {
        Ok(rec) => match align(&rec.series, &m.alignment) {
            Ok(_) => "ok".into(),
            Err(e) => e.kind().to_string(),
        },
        Err(e) => e.kind().to_string(),
    }
}

#[test]
fn the_baseline_crafted_file_reads() {
    let f = McapFile::from_bytes("crafted.mcap", owned_file(base(), vec![])).unwrap();
    let rec = read_mcap(&f, &mapping()).unwrap();
    assert_eq!(rec.series[0].value, (0..10).map(|k| k as f64).collect::<Vec<_>>());
}

fn owned_file(data: Vec<Vec<u8>>, summary: Vec<Vec<u8>>) -> Vec<u8> {
    let d: Vec<&[u8]> = data.iter().map(Vec::as_slice).collect();
    let s: Vec<&[u8]> = summary.iter().map(Vec::as_slice).collect();
    file(&d, &s)
}

fn base() -> Vec<Vec<u8>> {
    [schema(1, SCHEMA.len() as u32, SCHEMA), channel(1, 1, "/mc")].into_iter().chain(messages(10)).collect()
}

#[test]
fn statistics_declaring_2_pow_62_messages_do_not_size_an_allocation() {
    let summary =
        vec![schema(1, SCHEMA.len() as u32, SCHEMA), channel(1, 1, "/mc"), statistics(1 << 62, &[(1, 1 << 62)])];
    let f = McapFile::from_bytes("crafted.mcap", owned_file(base(), summary)).unwrap();
    assert_eq!(f.summary().unwrap().message_count, 1 << 62, "the declared count is reported as declared");
    let rec = read_mcap(&f, &mapping()).unwrap();
    assert_eq!(rec.series[0].value.len(), 10, "only the real messages are read");
}

#[test]
fn a_record_declaring_2_pow_60_bytes_is_an_error() {
    let mut data = base();
    let mut huge = message(1, T0, b"{}");
    huge[1..9].copy_from_slice(&(1u64 << 60).to_le_bytes());
    data.push(huge);
    let k = ingest_kind(owned_file(data, vec![]));
    assert!(["too_large", "corrupt", "truncated"].contains(&k.as_str()), "{k}");
}

#[test]
fn a_schema_declaring_4_gib_of_data_is_an_error() {
    let data = vec![schema(1, u32::MAX, SCHEMA), channel(1, 1, "/mc"), message(1, T0, b"{}")];
    let k = ingest_kind(owned_file(data, vec![]));
    assert!(["corrupt", "too_large", "truncated"].contains(&k.as_str()), "{k}");
}

#[test]
fn an_attachment_declaring_2_pow_62_bytes_is_skipped_without_allocating() {
    let mut b = T0.to_le_bytes().to_vec();
    b.extend_from_slice(&T0.to_le_bytes());
    s(&mut b, "a.bin");
    s(&mut b, "application/octet-stream");
    b.extend_from_slice(&(1u64 << 62).to_le_bytes());
    b.extend_from_slice(b"tiny");
    b.extend_from_slice(&0u32.to_le_bytes());
    let mut data = base();
    data.insert(0, rec(0x09, &b));
    let k = ingest_kind(owned_file(data, vec![]));
    // Attachments are skipped unparsed (nothing is sized from their inner length), so the
    // messages around one still read.
    assert_eq!(k, "ok");
}

#[test]
fn a_streamed_chunk_declaring_huge_sizes_is_an_error() {
    let inner: Vec<u8> = base().concat();
    // Uncompressed chunk: declared uncompressed size 2^60, real records inside.
    let k = ingest_kind(owned_file(vec![chunk(1 << 60, "", inner.len() as u64, &inner)], vec![]));
    assert!(["corrupt", "too_large", "truncated", "ok"].contains(&k.as_str()), "{k}");
    // zstd chunk claiming 2^60 compressed bytes.
    let k = ingest_kind(owned_file(vec![chunk(1 << 20, "zstd", 1 << 60, b"\x28\xb5\x2f\xfd")], vec![]));
    assert!(["corrupt", "too_large", "truncated"].contains(&k.as_str()), "{k}");
    // A record inside a zstd chunk whose length field says 2^61 (the case that aborted
    // mcap's own MessageStream).
    let mut bad = message(1, T0, b"{}");
    bad[1..9].copy_from_slice(&(1u64 << 61).to_le_bytes());
    let records = [schema(1, SCHEMA.len() as u32, SCHEMA), channel(1, 1, "/mc"), bad].concat();
    let z = zstd_frame(&records);
    let k = ingest_kind(owned_file(vec![chunk(records.len() as u64, "zstd", z.len() as u64, &z)], vec![]));
    assert!(["corrupt", "too_large", "truncated"].contains(&k.as_str()), "{k}");
}

/// A zstd frame holding `records` as one raw (stored) block, built from RFC 8878:
/// magic, frame header descriptor 0 (no content size, window descriptor follows),
/// window descriptor 0 (1 KiB), block header (last, raw, size).
fn zstd_frame(records: &[u8]) -> Vec<u8> {
    assert!(records.len() <= 1024, "one raw block within the 1 KiB window");
    let mut v = vec![0x28, 0xb5, 0x2f, 0xfd, 0x00, 0x00];
    let bh = 1u32 | ((records.len() as u32) << 3);
    v.extend_from_slice(&bh.to_le_bytes()[..3]);
    v.extend_from_slice(records);
    v
}

#[test]
fn a_hand_built_zstd_chunk_reads() {
    // Guards the helper above: the same chunk with correct lengths decodes.
    let records = base().concat();
    let z = zstd_frame(&records);
    let f = McapFile::from_bytes(
        "crafted.mcap",
        owned_file(vec![chunk(records.len() as u64, "zstd", z.len() as u64, &z)], vec![]),
    )
    .unwrap();
    assert_eq!(read_mcap(&f, &mapping()).unwrap().series[0].value.len(), 10);
}

#[test]
fn a_zstd_chunk_of_two_frames_reads_every_message() {
    // A chunk's compressed records may be several zstd frames back to back (RFC 8878 §3.1).
    let records = base();
    let (first, second) = (records[..6].concat(), records[6..].concat());
    let z = [zstd_frame(&first), zstd_frame(&second)].concat();
    let n = (first.len() + second.len()) as u64;
    let f =
        McapFile::from_bytes("crafted.mcap", owned_file(vec![chunk(n, "zstd", z.len() as u64, &z)], vec![])).unwrap();
    assert_eq!(read_mcap(&f, &mapping()).unwrap().series[0].value, (0..10).map(|k| k as f64).collect::<Vec<_>>());
}

#[test]
fn a_chunk_declaring_another_size_than_it_holds_is_corrupt() {
    let records = base().concat();
    let z = zstd_frame(&records);
    let n = records.len() as u64;
    for declared in [n - 1, n + 1, 0] {
        let k = ingest_kind(owned_file(vec![chunk(declared, "zstd", z.len() as u64, &z)], vec![]));
        assert_eq!(k, "corrupt", "zstd chunk declaring {declared} of {n} bytes");
    }
    for declared in [n - 1, n + 1] {
        let k = ingest_kind(owned_file(vec![chunk(declared, "", n, &records)], vec![]));
        assert_eq!(k, "corrupt", "uncompressed chunk declaring {declared} of {n} bytes");
    }
}

#[test]
fn a_chunk_whose_crc_disagrees_is_corrupt_crc() {
    // The check value of CRC-32/ISO-HDLC (the CRC the MCAP spec names) guards the helper.
    assert_eq!(crc32fast::hash(b"123456789"), 0xCBF4_3926);
    let records = base().concat();
    let crc = crc32fast::hash(&records);
    let z = zstd_frame(&records);
    let n = records.len() as u64;
    for (compression, body) in [("", &records), ("zstd", &z)] {
        let good = chunk_with_crc(n, crc, compression, body.len() as u64, body);
        assert_eq!(ingest_kind(owned_file(vec![good], vec![])), "ok", "{compression:?} with its CRC");
        let bad = chunk_with_crc(n, crc ^ 1, compression, body.len() as u64, body);
        assert_eq!(ingest_kind(owned_file(vec![bad], vec![])), "corrupt_crc", "{compression:?} with a wrong CRC");
    }
}

#[test]
fn a_record_cut_inside_a_chunk_is_corrupt() {
    let mut records = base().concat();
    records.truncate(records.len() - 3);
    let n = records.len() as u64;
    assert_eq!(ingest_kind(owned_file(vec![chunk(n, "", n, &records)], vec![])), "corrupt");
}

#[test]
fn an_indexed_chunk_declaring_2_pow_40_bytes_is_too_large_and_a_wild_index_is_corrupt() {
    let inner: Vec<u8> = base().concat();
    let body_start = (MAGIC.len() + header().len()) as u64;
    let c = chunk(1 << 40, "", 1 << 40, &inner);
    let idx = chunk_index(body_start, c.len() as u64, 1 << 40, 1 << 40);
    let summary = vec![schema(1, SCHEMA.len() as u32, SCHEMA), channel(1, 1, "/mc"), statistics(10, &[(1, 10)]), idx];
    let k = ingest_kind(owned_file(vec![c.clone()], summary));
    assert!(["too_large", "corrupt"].contains(&k.as_str()), "{k}");
    // Index and chunk agree on a 2^40-byte uncompressed size with a plausible compressed size.
    let c2 = chunk(1 << 40, "zstd", inner.len() as u64, &inner);
    let idx = chunk_index(body_start, c2.len() as u64, inner.len() as u64, 1 << 40);
    let summary = vec![schema(1, SCHEMA.len() as u32, SCHEMA), channel(1, 1, "/mc"), statistics(10, &[(1, 10)]), idx];
    assert_eq!(ingest_kind(owned_file(vec![c2], summary)), "too_large");
    // Chunk index whose length runs past u64::MAX / the file end.
    let idx = chunk_index(body_start, u64::MAX, inner.len() as u64, inner.len() as u64);
    let summary = vec![schema(1, SCHEMA.len() as u32, SCHEMA), channel(1, 1, "/mc"), statistics(10, &[(1, 10)]), idx];
    let c3 = chunk(inner.len() as u64, "", inner.len() as u64, &inner);
    let k = ingest_kind(owned_file(vec![c3], summary));
    assert!(["ok", "corrupt"].contains(&k.as_str()), "{k}");
}

#[test]
fn a_metadata_index_pointing_past_the_end_is_corrupt() {
    let mut b = (u64::MAX - 4).to_le_bytes().to_vec();
    b.extend_from_slice(&16u64.to_le_bytes());
    s(&mut b, "drilltwin.run");
    let f = McapFile::from_bytes("crafted.mcap", owned_file(base(), vec![rec(0x0D, &b)])).unwrap();
    match f.metadata() {
        Err(e @ RecordingError::Corrupt { .. }) => assert!(e.to_string().contains("outside"), "{e}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn two_messages_thirty_years_apart_do_not_allocate_a_grid() {
    let data = vec![
        schema(1, SCHEMA.len() as u32, SCHEMA),
        channel(1, 1, "/mc"),
        message(1, 1, br#"{"value":1}"#),
        message(1, 1_000_000_000_000_000_000, br#"{"value":2}"#),
    ];
    let f = McapFile::from_bytes("crafted.mcap", owned_file(data, vec![])).unwrap();
    let m = mapping();
    let rec = read_mcap(&f, &m).unwrap();
    let e = align(&rec.series, &m.alignment).unwrap_err();
    assert_eq!(e.kind(), "align");
    assert!(e.to_string().contains("grid rows"), "{e}");
}

#[test]
fn limits_are_documented_values() {
    // Pin the documented limits (docs/stages/ingest.md) so a change updates the docs.
    use drilltwin::recordings::{align::MAX_ALIGNED_ROWS, mcap_file, reader::MAX_DECODED_SAMPLES};
    assert_eq!(mcap_file::MAX_FILE_BYTES, 4 << 30);
    assert_eq!(mcap_file::MAX_CHUNK_BYTES, 1 << 30);
    assert_eq!(mcap_file::MIN_STREAM_RECORD_LIMIT, 64 << 20);
    assert_eq!(MAX_DECODED_SAMPLES, 100_000_000);
    assert_eq!(MAX_ALIGNED_ROWS, 50_000_000);
}

/// Inputs the fuzz target (fuzz/README.md) or a bug report turned up: each must come out
/// of the whole ingest path as a result or an error, never a panic.
#[test]
fn regression_inputs_fail_cleanly() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/mcap/regressions");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "md") {
            continue;
        }
        let kind = ingest_kind(std::fs::read(&p).unwrap());
        assert!(!kind.is_empty(), "{}", p.display());
        n += 1;
    }
    assert!(n >= 1, "the regression corpus is empty");
}
