//! Shards: which slice of a stage's items (simulation runs, recordings) one
//! machine processes, so that a batch can be spread over many machines and
//! merged back (`drilltwin merge`, docs/scale.md).
//!
//! An item belongs to shard `i` of `n` when the first 8 bytes of the SHA-256
//! of its key, read as a big-endian integer, are `i` modulo `n`. The
//! assignment depends on the key and `n` only: adding or removing other items
//! never moves an item to another shard, and every machine computes the same
//! assignment without talking to the others.

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::fmt;
use std::str::FromStr;

/// Shard `index` of `count` (`--shard index/count`, 0-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shard {
    /// This shard, `0 ..= count - 1`.
    pub index: u32,
    /// Number of shards, ≥ 1.
    pub count: u32,
}

impl Shard {
    /// Shard `index` of `count`; errors unless `index < count`.
    pub fn new(index: u32, count: u32) -> Result<Shard, String> {
        if count == 0 {
            return Err("the shard count must be at least 1".into());
        }
        if index >= count {
            return Err(format!("shard index {index} is out of range 0..{count} (indices are 0-based)"));
        }
        Ok(Shard { index, count })
    }

    /// The shard of `count` that an item with `key` belongs to.
    pub fn of(key: &str, count: u32) -> u32 {
        let digest = Sha256::digest(key.as_bytes());
        let head = u64::from_be_bytes(digest[..8].try_into().expect("SHA-256 has 32 bytes"));
        (head % u64::from(count.max(1))) as u32
    }

    /// Whether the item with `key` is processed by this shard.
    pub fn contains(&self, key: &str) -> bool {
        Shard::of(key, self.count) == self.index
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl FromStr for Shard {
    type Err = String;

    /// Parses `i/n`, e.g. `0/4`.
    fn from_str(s: &str) -> Result<Shard, String> {
        let (i, n) = s.split_once('/').ok_or_else(|| format!("`{s}`: expected INDEX/COUNT, e.g. 0/4"))?;
        let parse = |v: &str, what: &str| {
            v.trim().parse::<u32>().map_err(|_| format!("`{s}`: {what} `{v}` is not a non-negative integer"))
        };
        Shard::new(parse(i, "index")?, parse(n, "count")?).map_err(|e| format!("`{s}`: {e}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_prints() {
        let s: Shard = "1/3".parse().unwrap();
        assert_eq!(s, Shard { index: 1, count: 3 });
        assert_eq!(s.to_string(), "1/3");
        assert!("3/3".parse::<Shard>().is_err());
        assert!("0/0".parse::<Shard>().is_err());
        assert!("1".parse::<Shard>().is_err());
        assert!("-1/2".parse::<Shard>().is_err());
    }

    #[test]
    fn assignment_follows_the_sha256_of_the_key() {
        // SHA-256("abc") = ba7816bf 8f01cfea ... (FIPS 180-2 B.1), and
        // 0xba7816bf8f01cfea = 13436514500253700074 = 7 * 1919502071464814296 + 2.
        assert_eq!(Shard::of("abc", 7), 2);
        assert!(Shard { index: 2, count: 7 }.contains("abc"));
        assert_eq!(Shard::of("abc", 2), 0); // ...cfea is even
        assert_eq!(Shard::of("abc", 1), 0);
    }
}
