//! Hive partition paths: `key=value/key=value`, with values escaped the way
//! Hive does (`%XX` for path-hostile bytes), so any label or trip id is safe.

/// The relative directory of a partition, `""` when there are no keys.
pub fn partition_dir(keys: &[String], values: &[&str]) -> String {
    keys.iter().zip(values).map(|(k, v)| format!("{k}={}", escape(v))).collect::<Vec<_>>().join("/")
}

/// Escapes a partition value for use in a path segment.
pub fn escape(value: &str) -> String {
    let mut out = String::with_capacity(value.len());
    for (i, c) in value.chars().enumerate() {
        let hostile = matches!(c, '/' | '\\' | '=' | '%' | ':' | '*' | '?' | '"' | '<' | '>' | '|' | '#')
            || c.is_control()
            || (i == 0 && c == '.');
        if hostile {
            let mut buf = [0u8; 4];
            for b in c.encode_utf8(&mut buf).bytes() {
                out.push_str(&format!("%{b:02X}"));
            }
        } else {
            out.push(c);
        }
    }
    if out.is_empty() {
        // Hive's spelling of a null/empty partition value.
        out.push_str("__HIVE_DEFAULT_PARTITION__");
    }
    out
}

/// Reverses [`escape`]. Invalid escapes are kept verbatim.
pub fn unescape(segment: &str) -> String {
    let bytes = segment.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' && i + 2 < bytes.len() {
            let hex = std::str::from_utf8(&bytes[i + 1..i + 3]).ok();
            if let Some(b) = hex.and_then(|h| u8::from_str_radix(h, 16).ok()) {
                out.push(b);
                i += 3;
                continue;
            }
        }
        out.push(bytes[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// Splits a relative directory into `(key, value)` pairs; segments that are
/// not `key=value` are ignored (they are not hive partitions).
pub fn parse_partition_path(rel_dir: &str) -> Vec<(String, String)> {
    rel_dir.split('/').filter_map(|seg| seg.split_once('=')).map(|(k, v)| (k.to_string(), unescape(v))).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn plain_values_are_unchanged() {
        assert_eq!(
            partition_dir(&["label".into(), "fold".into()], &["stick_slip_high", "3"]),
            "label=stick_slip_high/fold=3"
        );
    }

    #[test]
    fn hostile_values_are_escaped() {
        assert_eq!(escape("a/b=c"), "a%2Fb%3Dc");
        assert_eq!(escape(".."), "%2E.");
    }

    proptest! {
        #[test]
        fn escape_round_trips(v in "\\PC{1,20}") {
            let e = escape(&v);
            prop_assert!(!e.contains('/'));
            prop_assert_eq!(unescape(&e), v);
        }
    }
}
