//! Typed reads from a pipeline file that keep TOML's line information, so an
//! unknown key, a wrong type or an out-of-range value is reported with the
//! file, the key and the line.

use serde::de::{DeserializeOwned, DeserializeSeed, IgnoredAny, MapAccess, Visitor};
use std::fmt;
use std::marker::PhantomData;

/// A pipeline file's text and the name to report it by.
#[derive(Debug, Clone)]
pub struct TomlSource {
    /// Path or name shown in errors (`pipelines/quickstart.toml`, `<built-in quickstart>`).
    pub file: String,
    /// The TOML text.
    pub text: String,
}

/// A located configuration problem.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigProblem {
    /// Dotted key path, such as `stages.simulate.duration_s`.
    pub key: String,
    /// 1-based line, when the key (or its table) exists in the file.
    pub line: Option<usize>,
    /// What is wrong and what is expected.
    pub message: String,
}

impl TomlSource {
    /// Deserialises the table at `path` (e.g. `["stages", "fatigue"]`) into `T`,
    /// or `None` when the table is absent. Errors carry TOML's own line and
    /// snippet because `T` is read straight from the document's deserializer.
    pub fn table<T: DeserializeOwned>(&self, path: &[&str]) -> Result<Option<T>, ConfigProblem> {
        let de = toml::de::Deserializer::parse(&self.text).map_err(|e| self.toml_problem(path, e))?;
        Pick::<T> { path, _t: PhantomData }.deserialize(de).map_err(|e| self.toml_problem(path, e))
    }

    fn toml_problem(&self, path: &[&str], e: toml::de::Error) -> ConfigProblem {
        let line = e.span().map(|s| line_of_offset(&self.text, s.start));
        ConfigProblem { key: path.join("."), line, message: e.message().to_string() }
    }

    /// The 1-based line of a dotted key path, falling back to its nearest
    /// existing parent table, so range errors from `check()` point somewhere useful.
    pub fn line_of(&self, path: &[&str]) -> Option<usize> {
        let doc = toml::de::DeTable::parse(&self.text).ok()?;
        let mut table = doc.get_ref();
        let mut line = None;
        for (i, key) in path.iter().enumerate() {
            let Some((k, v)) = table.iter().find(|(k, _)| k.get_ref().as_ref() == *key) else {
                return line;
            };
            line = Some(line_of_offset(&self.text, k.span().start));
            if i + 1 < path.len() {
                match v.get_ref() {
                    toml::de::DeValue::Table(t) => table = t,
                    _ => return line,
                }
            }
        }
        line
    }

    /// Keys of the table at `path` with their lines, sorted by key.
    pub fn keys(&self, path: &[&str]) -> Result<Vec<(String, usize)>, ConfigProblem> {
        let doc = toml::de::DeTable::parse(&self.text).map_err(|e| self.toml_problem(path, e))?;
        let mut table = doc.get_ref();
        for key in path {
            match table.iter().find(|(k, _)| k.get_ref().as_ref() == *key).map(|(_, v)| v.get_ref()) {
                Some(toml::de::DeValue::Table(t)) => table = t,
                Some(_) => {
                    return Err(ConfigProblem {
                        key: path.join("."),
                        line: self.line_of(path),
                        message: "expected a table".into(),
                    });
                }
                None => return Ok(Vec::new()),
            }
        }
        Ok(table.iter().map(|(k, _)| (k.get_ref().to_string(), line_of_offset(&self.text, k.span().start))).collect())
    }
}

fn line_of_offset(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].bytes().filter(|&b| b == b'\n').count() + 1
}

/// Walks maps along `path` and deserialises the value found there.
struct Pick<'a, T> {
    path: &'a [&'a str],
    _t: PhantomData<T>,
}

impl<'de, T: DeserializeOwned> DeserializeSeed<'de> for Pick<'_, T> {
    type Value = Option<T>;
    fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> Result<Option<T>, D::Error> {
        d.deserialize_map(self)
    }
}

impl<'de, T: DeserializeOwned> Visitor<'de> for Pick<'_, T> {
    type Value = Option<T>;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "a table")
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Option<T>, A::Error> {
        let mut found = None;
        while let Some(key) = map.next_key::<String>()? {
            if Some(key.as_str()) == self.path.first().copied() {
                found = if self.path.len() == 1 {
                    Some(map.next_value::<T>()?)
                } else {
                    map.next_value_seed(Pick::<T> { path: &self.path[1..], _t: PhantomData })?
                };
            } else {
                map.next_value::<IgnoredAny>()?;
            }
        }
        Ok(found)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Cfg {
        duration_s: f64,
        #[serde(default)]
        runs: u32,
    }

    fn src(text: &str) -> TomlSource {
        TomlSource { file: "p.toml".into(), text: text.into() }
    }

    #[test]
    fn reads_nested_table() {
        let s = src("[pipeline]\nname='x'\n\n[stages.sim]\nduration_s = 2.5\nruns = 3\n");
        assert_eq!(s.table::<Cfg>(&["stages", "sim"]).unwrap(), Some(Cfg { duration_s: 2.5, runs: 3 }));
        assert_eq!(s.table::<Cfg>(&["stages", "other"]).unwrap(), None);
    }

    #[test]
    fn unknown_key_reports_its_line() {
        let s = src("[pipeline]\nname='x'\n\n[stages.sim]\nduration_s = 2.5\nrunz = 3\n");
        let p = s.table::<Cfg>(&["stages", "sim"]).unwrap_err();
        assert_eq!(p.line, Some(6), "{p:?}");
        assert!(p.message.contains("runz"), "{p:?}");
    }

    #[test]
    fn wrong_type_reports_its_line() {
        let s = src("[stages.sim]\nduration_s = 'long'\n");
        let p = s.table::<Cfg>(&["stages", "sim"]).unwrap_err();
        assert_eq!(p.line, Some(2), "{p:?}");
    }

    #[test]
    fn line_of_finds_keys_and_parents() {
        let s = src("[pipeline]\nname='x'\n\n[stages.sim]\nduration_s = 2.5\n");
        assert_eq!(s.line_of(&["stages", "sim", "duration_s"]), Some(5));
        assert_eq!(s.line_of(&["pipeline", "name"]), Some(2));
    }
}
