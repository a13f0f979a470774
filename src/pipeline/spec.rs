//! Pipeline files: `[pipeline]` metadata plus one `[stages.<name>]` table per
//! stage, turned into a checked [`ValidPipeline`] in dependency order.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::PipelineError;
use super::stage::{Stage, StageInput};
use super::toml_source::{ConfigProblem, TomlSource};

/// The built-in quickstart pipeline, run by `drilltwin run` without arguments.
pub const QUICKSTART: &str = include_str!("../../pipelines/quickstart.toml");

/// The built-in quickstart's text. Its input paths (`"datasets/..."`) are relative to the
/// repository root; like every relative input path they are found by [`resolve_input`], so
/// `drilltwin run` works from any directory and records the same configuration everywhere.
pub fn quickstart_source() -> TomlSource {
    TomlSource { file: "<built-in pipelines/quickstart.toml>".into(), text: QUICKSTART.to_string() }
}

/// The source tree the binary was built from: where the built-in `datasets/` live.
const SOURCE_TREE: &str = env!("CARGO_MANIFEST_DIR");

/// Where an input file named in a pipeline is read from: an absolute path as given; a relative
/// path from the working directory, or, when it is not there, from the source tree the binary
/// was built from (so the shipped `datasets/...` files are found from any directory). `None`
/// when neither holds the file. One rule for every input file of every stage.
pub fn resolve_input(path: &Path) -> Option<PathBuf> {
    if path.is_file() {
        return Some(path.to_path_buf());
    }
    let fallback = Path::new(SOURCE_TREE).join(path);
    (path.is_relative() && fallback.is_file()).then_some(fallback)
}

/// How an input file is named in manifests: a file of the source tree by its path inside it (as
/// a pipeline names it), any other file by its path. The same pipeline thus records the same
/// names, and the same configuration hash, from any working directory.
pub fn input_name(path: &Path) -> String {
    path.strip_prefix(SOURCE_TREE).unwrap_or(path).display().to_string()
}

/// The `[pipeline]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PipelineMeta {
    /// Pipeline name, shown in the summary.
    pub name: String,
    /// What the pipeline is for.
    #[serde(default)]
    pub description: String,
    /// Base seed; stages without their own seed derive theirs from it.
    #[serde(default = "default_seed")]
    pub seed: u64,
}

fn default_seed() -> u64 {
    42
}

/// What a stage factory gets: the file, the stage's name and the pipeline metadata.
pub struct StageSpec<'a> {
    /// The pipeline file.
    pub source: &'a TomlSource,
    /// The stage's name (`[stages.<name>]`).
    pub name: &'a str,
    /// The `[pipeline]` table.
    pub meta: &'a PipelineMeta,
}

impl StageSpec<'_> {
    /// Reads the stage's table into its typed config (serde, `deny_unknown_fields`).
    pub fn config<T: serde::de::DeserializeOwned>(&self) -> Result<T, PipelineError> {
        let path = ["stages", self.name];
        match self.source.table::<T>(&path) {
            Ok(Some(t)) => Ok(t),
            Ok(None) => Err(self.problem(&[], "missing stage table")),
            Err(p) => Err(self.located(p)),
        }
    }

    /// A range/consistency error for `key` (relative to the stage table),
    /// located at the key's line.
    pub fn problem(&self, key: &[&str], message: impl Into<String>) -> PipelineError {
        let mut path = vec!["stages", self.name];
        path.extend_from_slice(key);
        PipelineError::Config {
            file: self.source.file.clone(),
            line: self.source.line_of(&path),
            key: path.join("."),
            message: message.into(),
        }
    }

    /// The input file that `key` names, found by [`resolve_input`], or an error at the key
    /// saying where it was looked for. Stages call this for every input file when the
    /// pipeline is validated.
    pub fn input_file(&self, key: &[&str], path: &Path) -> Result<PathBuf, PipelineError> {
        resolve_input(path).ok_or_else(|| {
            let looked = if path.is_relative() {
                let cwd = std::env::current_dir().map(|d| d.display().to_string()).unwrap_or_else(|_| "?".into());
                format!(" (looked in the working directory {cwd} and in the drilltwin source tree {SOURCE_TREE})")
            } else {
                String::new()
            };
            self.problem(key, format!("input file `{}` not found{looked}", path.display()))
        })
    }

    fn located(&self, p: ConfigProblem) -> PipelineError {
        PipelineError::Config { file: self.source.file.clone(), line: p.line, key: p.key, message: p.message }
    }
}

/// Builds a stage from its spec, validating its config.
pub type StageFactory = fn(&StageSpec) -> Result<Box<dyn Stage>, PipelineError>;

/// The stages a pipeline file may name.
#[derive(Clone, Default)]
pub struct StageRegistry {
    factories: BTreeMap<String, StageFactory>,
}

impl StageRegistry {
    /// An empty registry (tests add their own stages).
    pub fn empty() -> Self {
        Self::default()
    }

    /// Every stage shipped with drilltwin.
    pub fn builtin() -> Self {
        let mut r = Self::empty();
        crate::stages::register_builtin(&mut r);
        r
    }

    /// Adds or replaces a stage kind.
    pub fn register(&mut self, name: &str, factory: StageFactory) -> &mut Self {
        self.factories.insert(name.to_string(), factory);
        self
    }

    /// Names of the known stages.
    pub fn names(&self) -> Vec<String> {
        self.factories.keys().cloned().collect()
    }
}

/// A checked pipeline: every stage built and validated, in dependency order.
pub struct ValidPipeline {
    /// The file it came from.
    pub source: TomlSource,
    /// The `[pipeline]` table.
    pub meta: PipelineMeta,
    /// Stages in execution order.
    pub stages: Vec<Box<dyn Stage>>,
}

impl ValidPipeline {
    /// Reads and checks a pipeline file.
    pub fn from_path(path: &Path, registry: &StageRegistry) -> Result<ValidPipeline, PipelineError> {
        let text = std::fs::read_to_string(path).map_err(|source| PipelineError::Read { path: path.into(), source })?;
        Self::from_source(TomlSource { file: path.display().to_string(), text }, registry)
    }

    /// The built-in quickstart pipeline.
    pub fn quickstart(registry: &StageRegistry) -> Result<ValidPipeline, PipelineError> {
        Self::from_source(quickstart_source(), registry)
    }

    /// Checks a pipeline from its text.
    pub fn from_source(source: TomlSource, registry: &StageRegistry) -> Result<ValidPipeline, PipelineError> {
        let located = |p: ConfigProblem| PipelineError::Config {
            file: source.file.clone(),
            line: p.line,
            key: p.key,
            message: p.message,
        };
        for (key, line) in source.keys(&[]).map_err(located)? {
            if key != "pipeline" && key != "stages" {
                return Err(PipelineError::Config {
                    file: source.file.clone(),
                    line: Some(line),
                    key,
                    message: "unknown top-level table; expected `pipeline` or `stages`".into(),
                });
            }
        }
        let meta: PipelineMeta =
            source.table(&["pipeline"]).map_err(located)?.ok_or_else(|| PipelineError::Config {
                file: source.file.clone(),
                line: None,
                key: "pipeline".into(),
                message: "missing [pipeline] table with at least `name`".into(),
            })?;
        let mut stages = Vec::new();
        for (name, line) in source.keys(&["stages"]).map_err(located)? {
            let factory = registry.factories.get(&name).ok_or_else(|| PipelineError::Config {
                file: source.file.clone(),
                line: Some(line),
                key: format!("stages.{name}"),
                message: format!("unknown stage; known stages: {:?}", registry.names()),
            })?;
            stages.push(factory(&StageSpec { source: &source, name: &name, meta: &meta })?);
        }
        let stages = order(stages, &source.file)?;
        Ok(ValidPipeline { source, meta, stages })
    }

    /// Names of the stages in execution order.
    pub fn stage_names(&self) -> Vec<String> {
        self.stages.iter().map(|s| s.name().to_string()).collect()
    }

    /// Indices of stage `i` and the stages it (transitively) reads from, in
    /// execution order: what must run for stage `i` alone.
    pub(crate) fn upstream_of(&self, i: usize) -> Vec<usize> {
        let mut needed: Vec<String> = self.stages[i]
            .inputs()
            .into_iter()
            .filter_map(|inp| match inp {
                StageInput::Dataset(d) => Some(d),
                StageInput::File(_) | StageInput::Files { .. } | StageInput::External { .. } => None,
            })
            .collect();
        let mut out = vec![i];
        for j in (0..i).rev() {
            if self.stages[j].outputs().iter().any(|o| needed.contains(o)) {
                out.push(j);
                needed.extend(self.stages[j].inputs().into_iter().filter_map(|inp| match inp {
                    StageInput::Dataset(d) => Some(d),
                    StageInput::File(_) | StageInput::Files { .. } | StageInput::External { .. } => None,
                }));
            }
        }
        out.sort_unstable();
        out
    }

    /// Indices of the stages that (transitively) consume outputs of stage `i`.
    pub(crate) fn downstream_of(&self, i: usize) -> Vec<usize> {
        let mut produced: Vec<String> = self.stages[i].outputs();
        let mut out = vec![i];
        for (j, s) in self.stages.iter().enumerate().skip(i + 1) {
            let reads = s.inputs().iter().any(|inp| matches!(inp, StageInput::Dataset(d) if produced.contains(d)));
            if reads {
                out.push(j);
                produced.extend(s.outputs());
            }
        }
        out
    }
}

/// Orders stages so that every producer runs before its consumers (Kahn's
/// algorithm, ties broken by name so the order is deterministic).
fn order(stages: Vec<Box<dyn Stage>>, file: &str) -> Result<Vec<Box<dyn Stage>>, PipelineError> {
    let producer: BTreeMap<String, usize> =
        stages.iter().enumerate().flat_map(|(i, s)| s.outputs().into_iter().map(move |o| (o, i))).collect();
    let deps: Vec<Vec<usize>> = stages
        .iter()
        .enumerate()
        .map(|(i, s)| {
            s.inputs()
                .iter()
                .filter_map(|inp| match inp {
                    StageInput::Dataset(d) => producer.get(d).copied().filter(|&p| p != i),
                    StageInput::File(_) | StageInput::Files { .. } | StageInput::External { .. } => None,
                })
                .collect()
        })
        .collect();
    let mut done = vec![false; stages.len()];
    let mut sequence = Vec::new();
    while sequence.len() < stages.len() {
        let ready = (0..stages.len())
            .filter(|&i| !done[i] && deps[i].iter().all(|&d| done[d]))
            .min_by(|&a, &b| stages[a].name().cmp(stages[b].name()));
        match ready {
            Some(i) => {
                done[i] = true;
                sequence.push(i);
            }
            None => {
                return Err(PipelineError::Cycle {
                    file: file.into(),
                    stages: (0..stages.len()).filter(|&i| !done[i]).map(|i| stages[i].name().to_string()).collect(),
                });
            }
        }
    }
    let mut slots: Vec<Option<Box<dyn Stage>>> = stages.into_iter().map(Some).collect();
    Ok(sequence.into_iter().map(|i| slots[i].take().expect("each index once")).collect())
}
