//! Location files (`datasets/locations/*.toml`) read into checked [`Location`]s, with errors
//! located at file, dotted key and line. The domain types and their checks are
//! [`crate::fatigue`]'s; this module only parses the TOML and places the errors.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::fatigue::{
    ClassesConfig, CompressiveMean, CountingMode, DurationConvention, EquivalentMethod, FatigueError, FindleyConfig,
    InfluenceConfig, Location, LocationConfig, MeanStressName, NominalConfig, Residue, SnCurveSpec, TailRule,
};
use crate::pipeline::{PipelineError, TomlSource};

/// The checked locations of one location file, by name.
#[derive(Debug, Clone)]
pub struct LocationSet {
    /// The file.
    pub file: PathBuf,
    /// Locations by name.
    pub locations: BTreeMap<String, Location>,
}

/// A location-file error, located at file, dotted key and line.
fn located(source: &TomlSource, key: &[&str], message: impl Into<String>) -> PipelineError {
    PipelineError::Config {
        file: source.file.clone(),
        line: source.line_of(key),
        key: key.join("."),
        message: message.into(),
    }
}

impl LocationSet {
    /// Every location with its S–N tail rule replaced by `tail` (a study's or rate database's
    /// override: damage below the endurance limit is what separates operating points whose
    /// stresses all stay below it). The error is the location's key and message.
    pub fn with_tail(mut self, tail: crate::fatigue::TailRule) -> Result<LocationSet, (Vec<&'static str>, String)> {
        for loc in self.locations.values_mut() {
            let mut c = loc.config.clone();
            c.tail = Some(tail);
            *loc = Location::new(&loc.name, c).map_err(setting_error)?;
        }
        Ok(self)
    }

    /// Reads and checks a location file.
    pub fn from_path(path: &Path) -> Result<LocationSet, PipelineError> {
        let text = std::fs::read_to_string(path).map_err(|source| PipelineError::Read { path: path.into(), source })?;
        Self::from_source(&TomlSource { file: path.display().to_string(), text }, path)
    }

    /// Checks a location file from its text.
    pub fn from_source(source: &TomlSource, path: &Path) -> Result<LocationSet, PipelineError> {
        let mut locations = BTreeMap::new();
        for (name, config) in parse_location_configs(source)? {
            let loc = Location::new(&name, config).map_err(|e| {
                let (k, m) = setting_error(e);
                location_error(source, &name, &k, m)
            })?;
            locations.insert(name, loc);
        }
        Ok(LocationSet { file: path.to_path_buf(), locations })
    }
}

/// An error at `keys` (relative to the location's table) of location `name` in a location file,
/// with the file, the dotted key and its line.
pub fn location_error(source: &TomlSource, name: &str, keys: &[&str], message: String) -> PipelineError {
    let mut full = vec!["locations", name];
    full.extend(keys.iter().copied());
    located(source, &full, message)
}

/// The `[locations.<name>]` tables of a location file, parsed (serde errors name the key and
/// line) but not checked; [`Location::new`] or [`Location::for_history`] checks them.
pub fn parse_location_configs(source: &TomlSource) -> Result<Vec<(String, LocationConfig)>, PipelineError> {
    let problem = |p: crate::pipeline::ConfigProblem| PipelineError::Config {
        file: source.file.clone(),
        line: p.line,
        key: p.key,
        message: p.message,
    };
    for (key, line) in source.keys(&[]).map_err(problem)? {
        if key != "locations" {
            return Err(PipelineError::Config {
                file: source.file.clone(),
                line: Some(line),
                key,
                message: "unknown top-level key; a location file has only `[locations.<name>]` tables".into(),
            });
        }
    }
    let names = source.keys(&["locations"]).map_err(problem)?;
    if names.is_empty() {
        return Err(located(source, &["locations"], "no `[locations.<name>]` table; define at least one location"));
    }
    let mut out = Vec::new();
    for (name, _) in names {
        let key = ["locations", name.as_str()];
        let config: LocationConfig = match source.table(&key) {
            Ok(Some(c)) => c,
            Ok(None) => return Err(located(source, &key, "expected a table")),
            Err(p) => return Err(refine(source, &name, p)),
        };
        out.push((name, config));
    }
    Ok(out)
}

/// A serde error on a whole location table points at the table; re-read its named keys and
/// sub-tables alone so the error names the key (`residue`, `sn_curve`, `nominal`, ...) that is wrong.
fn refine(source: &TomlSource, name: &str, p: crate::pipeline::ConfigProblem) -> PipelineError {
    fn try_sub<T: serde::de::DeserializeOwned>(
        source: &TomlSource,
        name: &str,
        sub: &str,
    ) -> Option<crate::pipeline::ConfigProblem> {
        source.table::<T>(&["locations", name, sub]).err()
    }
    let found = try_sub::<MeanStressName>(source, name, "mean_stress")
        .or_else(|| try_sub::<CompressiveMean>(source, name, "compressive_mean"))
        .or_else(|| try_sub::<EquivalentMethod>(source, name, "equivalent"))
        .or_else(|| try_sub::<CountingMode>(source, name, "counting"))
        .or_else(|| try_sub::<Residue>(source, name, "residue"))
        .or_else(|| try_sub::<TailRule>(source, name, "tail"))
        .or_else(|| try_sub::<DurationConvention>(source, name, "duration"))
        .or_else(|| try_sub::<SnCurveSpec>(source, name, "sn_curve"))
        .or_else(|| try_sub::<ClassesConfig>(source, name, "classes"))
        .or_else(|| try_sub::<NominalConfig>(source, name, "nominal"))
        .or_else(|| try_sub::<InfluenceConfig>(source, name, "influence"))
        .or_else(|| try_sub::<FindleyConfig>(source, name, "findley"));
    let p = found.unwrap_or(p);
    PipelineError::Config { file: source.file.clone(), line: p.line, key: p.key, message: p.message }
}

/// The key (relative to the location's table) and message of an error of [`Location::new`] or
/// [`Location::for_history`]: an [`FatigueError::InvalidSetting`]'s own, else no key.
pub fn setting_error(e: FatigueError) -> (Vec<&'static str>, String) {
    match e {
        FatigueError::InvalidSetting { key, message } => (key, message),
        other => (Vec::new(), other.to_string()),
    }
}
