//! Design points as patches of the base files: dotted paths into the string TOML and the
//! scenario, set to a factor's natural value.

use super::StudyError;
use crate::physics::StringSpec;
use crate::scenario::ScenarioSpec;

/// Matches `name` against a glob with `*` (any run) and `?` (one character).
pub fn glob_match(glob: &str, name: &str) -> bool {
    fn go(g: &[char], n: &[char]) -> bool {
        match (g.first(), n.first()) {
            (None, None) => true,
            (Some('*'), _) => go(&g[1..], n) || (!n.is_empty() && go(g, &n[1..])),
            (Some('?'), Some(_)) => go(&g[1..], &n[1..]),
            (Some(a), Some(b)) if a == b => go(&g[1..], &n[1..]),
            _ => false,
        }
    }
    let g: Vec<char> = glob.chars().collect();
    let n: Vec<char> = name.chars().collect();
    go(&g, &n)
}

/// Sets the value at a dotted `path` (table keys, array indices) of `root`. A target that is a
/// `{ min, max }` range table gets both ends set; an integer target needs an integral value; a
/// missing last key of an existing table is inserted.
pub fn patch_value(root: &mut toml::Value, path: &str, value: &toml::Value) -> Result<(), StudyError> {
    let fail = |reason: String| StudyError::Patch { path: path.to_string(), reason };
    let segs: Vec<&str> = path.split('.').collect();
    let mut cur = root;
    let mut walked = String::new();
    for (depth, seg) in segs.iter().copied().enumerate() {
        // A missing last key of a table is added (e.g. an optional `fluid.constant_damping_ratio`);
        // the typed deserialisation afterwards rejects unknown keys, so a typo still fails.
        if depth + 1 == segs.len()
            && let toml::Value::Table(t) = cur
            && !t.contains_key(seg)
        {
            t.insert(seg.to_string(), value.clone());
            return Ok(());
        }
        let here = if walked.is_empty() { "the file".to_string() } else { format!("`{walked}`") };
        cur = match cur {
            toml::Value::Table(t) => {
                let keys: Vec<&String> = t.keys().collect();
                let msg = format!("no key `{seg}` in {here} (keys: {keys:?})");
                t.get_mut(seg).ok_or_else(|| fail(msg))?
            }
            toml::Value::Array(a) => {
                let n = a.len();
                let i: usize = seg
                    .parse()
                    .map_err(|_| fail(format!("{here} is an array: expected an index 0..{n}, got `{seg}`")))?;
                a.get_mut(i).ok_or_else(|| fail(format!("index {i} out of range: {here} has {n} entries")))?
            }
            _ => return Err(fail(format!("{here} is a value, not a table or array; cannot descend into `{seg}`"))),
        };
        if !walked.is_empty() {
            walked.push('.');
        }
        walked.push_str(seg);
    }
    if let toml::Value::Table(t) = cur
        && t.contains_key("min")
        && t.contains_key("max")
    {
        let v = coerce(&t["min"], value, path)?;
        t.insert("min".into(), v.clone());
        t.insert("max".into(), v);
        return Ok(());
    }
    *cur = coerce(cur, value, path)?;
    Ok(())
}

/// `value` in the type of `existing`: a float becomes an integer when integral, an integer a
/// float; a table or array cannot be set as a whole.
fn coerce(existing: &toml::Value, value: &toml::Value, path: &str) -> Result<toml::Value, StudyError> {
    let fail = |reason: String| StudyError::Patch { path: path.to_string(), reason };
    match (existing, value) {
        (toml::Value::Integer(_), toml::Value::Float(f)) => {
            if f.fract() == 0.0 && f.is_finite() {
                Ok(toml::Value::Integer(*f as i64))
            } else {
                Err(fail(format!("`{path}` is an integer parameter; got {f}")))
            }
        }
        (toml::Value::Float(_), toml::Value::Integer(i)) => Ok(toml::Value::Float(*i as f64)),
        (toml::Value::Table(_) | toml::Value::Array(_), _) => {
            Err(fail(format!("`{path}` is a table or array; name one of its values")))
        }
        _ => Ok(value.clone()),
    }
}

/// The patch that gives a string of total length `length_m` (m): the count of the first
/// `drill_pipe` element group of the string TOML `string`, set to the nearest whole number of
/// elements. The string's other elements (the BHA) stay as they are, so this is how a measured
/// depth changes while drilling: stands of pipe are added above the same BHA.
pub fn string_length_patch(string: &toml::Value, length_m: f64) -> Result<(String, toml::Value), StudyError> {
    let fail = |reason: String| StudyError::Patch { path: "elements".into(), reason };
    let elements =
        string.get("elements").and_then(toml::Value::as_array).ok_or_else(|| fail("no [[elements]]".into()))?;
    let num =
        |e: &toml::Value, k: &str| e.get(k).and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)));
    let mut total = 0.0;
    let mut pipe: Option<(usize, f64, f64)> = None;
    for (i, e) in elements.iter().enumerate() {
        let count = num(e, "count").unwrap_or(1.0);
        let length = num(e, "length").ok_or_else(|| fail(format!("elements.{i} has no length")))?;
        total += count * length;
        if pipe.is_none() && e.get("kind").and_then(toml::Value::as_str) == Some("drill_pipe") {
            pipe = Some((i, count, length));
        }
    }
    let (i, count, length) =
        pipe.ok_or_else(|| fail("no `drill_pipe` element group whose count could set the string length".into()))?;
    let rest = total - count * length;
    let n = ((length_m - rest) / length).round();
    if n < 1.0 {
        return Err(fail(format!(
            "string_length_m = {length_m} m: the string without its pipe is already {rest} m long (pipe elements of              {length} m)"
        )));
    }
    Ok((format!("elements.{i}.count"), toml::Value::Integer(n as i64)))
}

/// The base of a study: the string file as a TOML value and the chosen scenario.
#[derive(Debug, Clone)]
pub struct StudyBase {
    /// The string definition, as parsed TOML (patched per point, then deserialised).
    pub string: toml::Value,
    /// The scenario every point runs.
    pub scenario: ScenarioSpec,
}

impl StudyBase {
    /// The string spec and scenario with `patches` (path, value) applied: paths starting
    /// `scenario.` go into the scenario, others (optionally prefixed `string.`) into the string.
    /// The patched string must build and the patched scenario pass its checks.
    pub fn patched(&self, patches: &[(String, toml::Value)]) -> Result<(StringSpec, ScenarioSpec), StudyError> {
        let mut string = self.string.clone();
        let mut scenario =
            toml::Value::try_from(&self.scenario).map_err(|e| StudyError::ScenarioToToml(Box::new(e)))?;
        for (path, v) in patches {
            match path.strip_prefix("scenario.") {
                Some(p) => patch_value(&mut scenario, p, v).map_err(|e| e.at(path))?,
                None => {
                    let p = path.strip_prefix("string.").unwrap_or(path);
                    patch_value(&mut string, p, v).map_err(|e| e.at(path))?
                }
            }
        }
        let sspec: StringSpec = string.try_into().map_err(|e| StudyError::PatchedString(Box::new(e)))?;
        sspec.build().map_err(|e| StudyError::StringBuild(Box::new(e)))?;
        let sc: ScenarioSpec = scenario.try_into().map_err(|e| StudyError::PatchedScenario(Box::new(e)))?;
        sc.check().map_err(|e| StudyError::ScenarioCheck(Box::new(e)))?;
        Ok((sspec, sc))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn globs() {
        assert!(glob_match("collar_connection*", "collar_connection_1"));
        assert!(glob_match("collar_connection_?", "collar_connection_5"));
        assert!(!glob_match("collar_connection_?", "collar_connection_10"));
        assert!(glob_match("*", "bit_sub"));
        assert!(!glob_match("collar*", "bit_sub"));
        assert!(glob_match("bit_sub", "bit_sub"));
        assert!(glob_match("*_sub", "bit_sub"));
        assert!(glob_match("", ""));
        assert!(!glob_match("?", ""));
    }

    #[test]
    fn patch_paths() {
        let mut v: toml::Value = toml::from_str(
            "[fluid]\ndensity = 1200.0\n[[stabilizers]]\ndistance_from_bit = 61.4\n[[stabilizers]]\ndistance_from_bit = 23.32\n[r]\nrpm = { min = 1.0, max = 2.0 }\nlobes = 3\n",
        )
        .unwrap();
        patch_value(&mut v, "stabilizers.1.distance_from_bit", &toml::Value::Float(14.0)).unwrap();
        assert_eq!(v["stabilizers"][1]["distance_from_bit"].as_float(), Some(14.0));
        patch_value(&mut v, "r.rpm", &toml::Value::Float(50.0)).unwrap();
        assert_eq!(v["r"]["rpm"]["min"].as_float(), Some(50.0));
        assert_eq!(v["r"]["rpm"]["max"].as_float(), Some(50.0));
        patch_value(&mut v, "fluid.density", &toml::Value::Integer(1000)).unwrap();
        assert_eq!(v["fluid"]["density"].as_float(), Some(1000.0));
        patch_value(&mut v, "r.lobes", &toml::Value::Float(4.0)).unwrap();
        assert_eq!(v["r"]["lobes"].as_integer(), Some(4));
        for (bad, why) in [
            ("stabilizers.2.distance_from_bit", "out of range"),
            ("stabilizers.x", "expected an index"),
            ("nope.x", "no key `nope`"),
            ("fluid.density.x", "not a table"),
            ("fluid", "table or array"),
        ] {
            let e = patch_value(&mut v, bad, &toml::Value::Float(1.0)).unwrap_err().to_string();
            assert!(e.contains(why), "{bad}: {e}");
        }
        let e = patch_value(&mut v, "r.lobes", &toml::Value::Float(3.5)).unwrap_err();
        assert_eq!(e.to_string(), "`r.lobes`: `r.lobes` is an integer parameter; got 3.5");
        patch_value(&mut v, "fluid.constant_damping_ratio", &toml::Value::Float(0.1)).unwrap();
        assert_eq!(v["fluid"]["constant_damping_ratio"].as_float(), Some(0.1));
    }

    #[test]
    fn patch_errors_name_the_factor() {
        let mut v: toml::Value = toml::from_str("[[stabilizers]]\nd = 1.0\n").unwrap();
        let e = patch_value(&mut v, "stabilizers.3.d", &toml::Value::Float(1.0)).unwrap_err();
        assert_eq!(e.to_string(), "`stabilizers.3.d`: index 3 out of range: `stabilizers` has 1 entries");
        assert_eq!(
            e.at("string.stabilizers.3.d").to_string(),
            "`string.stabilizers.3.d`: index 3 out of range: `stabilizers` has 1 entries"
        );
    }
}
