//! One number out of a JSON message, found by its path while the payload is parsed.
//!
//! A `{"value": x}` message used to be parsed into a `serde_json::Value` tree and then indexed:
//! a map allocated per message, its key copied, the whole tree dropped again. That was a third
//! of the read time of a JSON recording. This walk visits the payload once with serde's
//! visitors and keeps only the leaves it looks for (the mapped value and the ROS-style
//! `header.stamp.{sec,nanosec}`), so it allocates nothing for a message without escapes.
//!
//! The result is exactly the tree's: the whole payload must still parse (every string is still
//! checked as UTF-8), a key that occurs twice counts with its last occurrence as in
//! `serde_json::Map`, a numeric segment indexes an array (parsed as `usize`, as before), and a
//! missing segment or a leaf that is not a number gives the same error. The unit test
//! `the_walk_agrees_with_the_value_tree` checks this against `serde_json::Value` on generated
//! payloads.

use std::fmt;

use serde::de::{DeserializeSeed, Deserializer, MapAccess, SeqAccess, Visitor};

use super::decode::{DecodeError, Sample};

/// Path of the header stamp's seconds and nanoseconds in ROS-style JSON.
const STAMP_SEC: [&str; 3] = ["header", "stamp", "sec"];
const STAMP_NANOSEC: [&str; 3] = ["header", "stamp", "nanosec"];

/// The value path, then the stamp's two leaves.
const TARGETS: usize = 3;

/// A number as the parser saw it (kept apart so that `as_f64` and `as_i64` agree with
/// `serde_json::Value`'s).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Number {
    U64(u64),
    I64(i64),
    F64(f64),
}

impl Number {
    fn as_f64(self) -> f64 {
        match self {
            Self::U64(u) => u as f64,
            Self::I64(i) => i as f64,
            Self::F64(f) => f,
        }
    }
    fn as_i64(self) -> Option<i64> {
        match self {
            Self::U64(u) => i64::try_from(u).ok(),
            Self::I64(i) => Some(i),
            Self::F64(_) => None,
        }
    }
}

/// What the walk found for one target path.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Slot {
    /// The segment at this depth is not in the payload (or its parent is not a container).
    Missing(usize),
    /// The path ends at a number.
    Number(Number),
    /// The path ends at something else (its JSON type name).
    Other(&'static str),
}

struct Walk<'p> {
    value_path: &'p [String],
    slots: [Slot; TARGETS],
}

impl Walk<'_> {
    fn len(&self, t: usize) -> usize {
        match t {
            0 => self.value_path.len(),
            _ => STAMP_SEC.len(),
        }
    }
    fn segment(&self, t: usize, depth: usize) -> Option<&str> {
        match t {
            0 => self.value_path.get(depth).map(String::as_str),
            1 => STAMP_SEC.get(depth).copied(),
            _ => STAMP_NANOSEC.get(depth).copied(),
        }
    }
    fn set_leaves(&mut self, mask: u8, depth: usize, slot: Slot) {
        for t in 0..TARGETS {
            if mask & (1 << t) != 0 && self.len(t) == depth {
                self.slots[t] = slot;
            }
        }
    }
}

/// Extracts the value at `path` (and the header stamp, when the payload has one) from a JSON
/// payload.
pub(crate) fn decode_json(data: &[u8], path: &[String]) -> Result<Sample, DecodeError> {
    let mut walk = Walk { value_path: path, slots: [Slot::Missing(0); TARGETS] };
    let mut de = serde_json::Deserializer::from_slice(data);
    Node { walk: &mut walk, depth: 0, mask: (1 << TARGETS) - 1 }
        .deserialize(&mut de)
        .and_then(|()| de.end())
        .map_err(|e| DecodeError::Json(e.to_string()))?;
    let value = match walk.slots[0] {
        Slot::Number(n) => n.as_f64(),
        Slot::Missing(d) => {
            return Err(DecodeError::MissingField { path: path.join("."), segment: path[d].clone() });
        }
        Slot::Other(found) => return Err(DecodeError::NotNumeric { path: path.join("."), found }),
    };
    let stamp = match (walk.slots[1], walk.slots[2]) {
        (Slot::Number(s), Slot::Number(n)) => stamp_ns(s.as_i64(), n.as_i64()),
        _ => None,
    };
    Ok(Sample { value, header_stamp_ns: stamp })
}

/// `sec` s + `nanosec` ns, in ns; `None` when either is not an integer or the sum does not fit
/// (a stamp 292 years from the epoch is not a clock reading).
fn stamp_ns(sec: Option<i64>, nanosec: Option<i64>) -> Option<i64> {
    sec?.checked_mul(1_000_000_000)?.checked_add(nanosec?)
}

/// One JSON value at `depth` that the targets in `mask` pass through (`mask` 0: skipped, but
/// still parsed and checked).
struct Node<'w, 'p> {
    walk: &'w mut Walk<'p>,
    depth: usize,
    mask: u8,
}

impl<'de> DeserializeSeed<'de> for Node<'_, '_> {
    type Value = ();
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        // Reaching this value again (a repeated key) starts its targets afresh: the last
        // occurrence wins, as in `serde_json::Map`.
        for t in 0..TARGETS {
            if self.mask & (1 << t) != 0 && self.depth < self.walk.len(t) {
                self.walk.slots[t] = Slot::Missing(self.depth);
            }
        }
        d.deserialize_any(self)
    }
}

impl Node<'_, '_> {
    fn leaf(self, slot: Slot) {
        self.walk.set_leaves(self.mask, self.depth, slot);
    }
    fn child(&mut self, matches: impl Fn(&str) -> bool) -> u8 {
        let mut mask = 0;
        for t in 0..TARGETS {
            if self.mask & (1 << t) != 0 && self.walk.segment(t, self.depth).is_some_and(&matches) {
                mask |= 1 << t;
            }
        }
        mask
    }
}

impl<'de> Visitor<'de> for Node<'_, '_> {
    type Value = ();
    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("any JSON value")
    }
    fn visit_bool<E>(self, _: bool) -> Result<(), E> {
        self.leaf(Slot::Other("bool"));
        Ok(())
    }
    fn visit_u64<E>(self, v: u64) -> Result<(), E> {
        self.leaf(Slot::Number(Number::U64(v)));
        Ok(())
    }
    fn visit_i64<E>(self, v: i64) -> Result<(), E> {
        self.leaf(Slot::Number(Number::I64(v)));
        Ok(())
    }
    fn visit_f64<E>(self, v: f64) -> Result<(), E> {
        self.leaf(Slot::Number(Number::F64(v)));
        Ok(())
    }
    fn visit_str<E>(self, _: &str) -> Result<(), E> {
        self.leaf(Slot::Other("string"));
        Ok(())
    }
    fn visit_unit<E>(self) -> Result<(), E> {
        self.leaf(Slot::Other("null"));
        Ok(())
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
        // Parsed once per array, not per element.
        let mut index = [None; TARGETS];
        for (t, slot) in index.iter_mut().enumerate() {
            if self.mask & (1 << t) != 0 {
                *slot = self.walk.segment(t, self.depth).and_then(|s| s.parse::<usize>().ok());
            }
        }
        let mut i = 0usize;
        loop {
            let mut mask = 0;
            for (t, &want) in index.iter().enumerate() {
                if want == Some(i) {
                    mask |= 1 << t;
                }
            }
            let node = Node { walk: &mut *self.walk, depth: self.depth + 1, mask };
            if seq.next_element_seed(node)?.is_none() {
                break;
            }
            i += 1;
        }
        self.walk.set_leaves(self.mask, self.depth, Slot::Other("array"));
        Ok(())
    }
    fn visit_map<A: MapAccess<'de>>(mut self, mut map: A) -> Result<(), A::Error> {
        while let Some(mask) = map.next_key_seed(Key { node: &mut self })? {
            map.next_value_seed(Node { walk: &mut *self.walk, depth: self.depth + 1, mask })?;
        }
        self.walk.set_leaves(self.mask, self.depth, Slot::Other("object"));
        Ok(())
    }
}

/// An object key: the mask of the targets whose next segment it is.
struct Key<'n, 'w, 'p> {
    node: &'n mut Node<'w, 'p>,
}

impl<'de> DeserializeSeed<'de> for Key<'_, '_, '_> {
    type Value = u8;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<u8, D::Error> {
        d.deserialize_str(self)
    }
}

impl<'de> Visitor<'de> for Key<'_, '_, '_> {
    type Value = u8;
    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("an object key")
    }
    fn visit_str<E>(self, key: &str) -> Result<u8, E> {
        if self.node.mask == 0 {
            return Ok(0);
        }
        Ok(self.node.child(|s| s == key))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The tree-based decoder this walk replaced: the reference it must agree with.
    fn via_value_tree(data: &[u8], path: &[String]) -> Result<Sample, DecodeError> {
        let root: serde_json::Value = serde_json::from_slice(data).map_err(|e| DecodeError::Json(e.to_string()))?;
        let mut cur = &root;
        for seg in path {
            let next = match cur {
                serde_json::Value::Object(m) => m.get(seg.as_str()),
                serde_json::Value::Array(a) => seg.parse::<usize>().ok().and_then(|i| a.get(i)),
                _ => None,
            };
            cur = next.ok_or_else(|| DecodeError::MissingField { path: path.join("."), segment: seg.clone() })?;
        }
        let found = match cur {
            serde_json::Value::Null => "null",
            serde_json::Value::Bool(_) => "bool",
            serde_json::Value::Number(_) => "number",
            serde_json::Value::String(_) => "string",
            serde_json::Value::Array(_) => "array",
            serde_json::Value::Object(_) => "object",
        };
        let value = cur.as_f64().ok_or_else(|| DecodeError::NotNumeric { path: path.join("."), found })?;
        let stamp = root
            .get("header")
            .and_then(|h| h.get("stamp"))
            .and_then(|s| stamp_ns(s.get("sec")?.as_i64(), s.get("nanosec")?.as_i64()));
        Ok(Sample { value, header_stamp_ns: stamp })
    }

    fn path(p: &str) -> Vec<String> {
        super::super::decode::split_path(p)
    }

    /// Compares results; JSON syntax errors must both be errors (their texts are serde_json's own).
    fn same(data: &str, p: &str) {
        let (a, b) = (decode_json(data.as_bytes(), &path(p)), via_value_tree(data.as_bytes(), &path(p)));
        match (&a, &b) {
            (Err(DecodeError::Json(_)), Err(DecodeError::Json(_))) => {}
            _ => assert_eq!(a, b, "payload {data} path {p}"),
        }
        if let (Ok(x), Ok(y)) = (&a, &b) {
            assert_eq!(x.value.to_bits(), y.value.to_bits(), "payload {data} path {p}");
        }
    }

    #[test]
    fn hand_written_cases_agree_with_the_value_tree() {
        let cases = [
            (r#"{"value": 1.25}"#, "value"),
            (r#"{"value": -3}"#, "value"),
            (r#"{"value": 18446744073709551615}"#, "value"),
            (r#"{"value": 1e400}"#, "value"),
            (r#"{"value": 0.1, "value": "late"}"#, "value"),
            (r#"{"value": "early", "value": 2.5}"#, "value"),
            (r#"{"a": {"b": 1}, "a": 3}"#, "a.b"),
            (r#"{"a": 3, "a": {"b": 1}}"#, "a.b"),
            (r#"{"values": [1, 2, 3.5]}"#, "values[2]"),
            (r#"{"values": [1, 2, 3.5]}"#, "values[3]"),
            (r#"{"values": [1, 2, 3.5]}"#, "values.+1"),
            (r#"{"values": [1, [7, 8]]}"#, "values[1][0]"),
            (r#"[4, 5]"#, "1"),
            (r#"{"value": null}"#, "value"),
            (r#"{"value": true}"#, "value"),
            (r#"{"value": [1]}"#, "value"),
            (r#"{"value": {"x": 1}}"#, "value"),
            (r#"{"v\u0061lue": 9}"#, "value"),
            (r#"{"other": "x\"y", "value": 9}"#, "value"),
            (r#"{"header": {"stamp": {"sec": 17, "nanosec": 5}}, "value": 1}"#, "value"),
            (r#"{"header": {"stamp": {"sec": 17.0, "nanosec": 5}}, "value": 1}"#, "value"),
            (r#"{"header": {"stamp": {"sec": -2, "nanosec": 5}}, "value": 1}"#, "value"),
            (r#"{"header": {"stamp": {"sec": 1}}, "value": 1}"#, "value"),
            (r#"{"header": {"stamp": {"sec": 1, "nanosec": 2}}, "header": 4, "value": 1}"#, "value"),
            (r#"{"header": {"stamp": {"sec": 3, "nanosec": 4}}}"#, "header.stamp.sec"),
            (r#"{"value": 1} trailing"#, "value"),
            (r#"{"value": 1,}"#, "value"),
            (r#"{"value": 1"#, "value"),
            ("", "value"),
            (r#"{"motor": {"current": 12.5}}"#, "motor.current"),
            (r#"{"motor": 12.5}"#, "motor.current"),
        ];
        for (data, p) in cases {
            same(data, p);
        }
    }

    #[test]
    fn invalid_utf8_in_a_skipped_string_is_still_an_error() {
        let data = b"{\"note\": \"\xff\", \"value\": 1}";
        assert!(matches!(decode_json(data, &path("value")), Err(DecodeError::Json(_))));
        assert!(matches!(via_value_tree(data, &path("value")), Err(DecodeError::Json(_))));
    }

    /// Random JSON trees (keys from a small alphabet so that paths and repeats hit).
    fn json_text() -> impl Strategy<Value = String> {
        let leaf = prop_oneof![
            Just("null".to_string()),
            Just("true".to_string()),
            any::<i64>().prop_map(|i| i.to_string()),
            any::<u64>().prop_map(|u| u.to_string()),
            any::<f64>().prop_filter("finite", |f| f.is_finite()).prop_map(|f| format!("{f:e}")),
            "[a-c\\\\\"é]{0,3}".prop_map(|s| serde_json::to_string(&s).unwrap()),
        ];
        leaf.prop_recursive(4, 24, 4, |inner| {
            prop_oneof![
                prop::collection::vec(inner.clone(), 0..4).prop_map(|v| format!("[{}]", v.join(","))),
                prop::collection::vec(("(value|header|stamp|sec|nanosec|a|0|1)", inner), 0..4).prop_map(|kv| {
                    let parts: Vec<String> = kv.into_iter().map(|(k, v)| format!("\"{k}\":{v}")).collect();
                    format!("{{{}}}", parts.join(","))
                }),
            ]
        })
    }

    proptest! {
        #[test]
        fn the_walk_agrees_with_the_value_tree(
            data in json_text(),
            p in "(value|header|stamp|sec|nanosec|a|0|1)(\\.(value|header|stamp|sec|nanosec|a|0|1)){0,3}",
        ) {
            same(&data, &p);
        }
    }
}
