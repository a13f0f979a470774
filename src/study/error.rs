//! Errors of the parameter studies.

use crate::fatigue::FatigueError;
use crate::physics::PhysicsError;
use crate::scenario::ScenarioError;

/// Why a design point could not be patched, simulated or assessed. Large causes are boxed so
/// that the crate's `Error` stays small.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StudyError {
    /// A dotted parameter path does not name a value of the file, or the value does not fit it.
    #[error("`{path}`: {reason}")]
    Patch {
        /// The path as the factor names it (`stabilizers.0.distance_from_bit`, `scenario.rpm`).
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// The scenario could not be turned into a TOML value to patch.
    #[error("scenario to TOML: {0}")]
    ScenarioToToml(#[source] Box<toml::ser::Error>),
    /// The patched string file is no longer a string definition.
    #[error("patched string: {0}")]
    PatchedString(#[source] Box<toml::de::Error>),
    /// The patched string definition does not build.
    #[error("patched string does not build: {0}")]
    StringBuild(#[source] Box<PhysicsError>),
    /// The patched scenario is no longer a scenario.
    #[error("patched scenario: {0}")]
    PatchedScenario(#[source] Box<toml::de::Error>),
    /// The patched scenario fails its checks.
    #[error("patched scenario: {0}")]
    ScenarioCheck(#[source] Box<ScenarioError>),
    /// A monitored location is not on the (patched) string.
    #[error("location `{location}` is not on string `{string}`")]
    NotOnString {
        /// Location name.
        location: String,
        /// String name.
        string: String,
    },
    /// The string does not build, or its mechanics failed.
    #[error("{0}")]
    Physics(#[source] Box<PhysicsError>),
    /// The scenario could not be sampled.
    #[error("{0}")]
    Scenario(#[source] Box<ScenarioError>),
    /// The simulation of a point failed (diverged, bad settings).
    #[error("{0}")]
    Simulation(String),
    /// The fatigue assessment of a location failed.
    #[error("{what}: run `{run_id}`, location `{location}`: {source}")]
    Fatigue {
        /// The point, as shown to the user.
        what: String,
        /// Run id of the point.
        run_id: String,
        /// Location.
        location: String,
        /// Why.
        #[source]
        source: Box<FatigueError>,
    },
    /// A response is not finite at a point.
    #[error("response `{response}` is {value} at `{location}`")]
    NonFinite {
        /// Response name.
        response: String,
        /// Its value.
        value: f64,
        /// Location that gave it.
        location: String,
    },
    /// A log10 transform met a value that is not positive.
    #[error("response `{response}` = {value} at point {point}: log10 needs positive values; use transform = \"none\"")]
    Log10 {
        /// Response name.
        response: String,
        /// Its value.
        value: f64,
        /// Design point.
        point: usize,
    },
}

impl From<PhysicsError> for StudyError {
    fn from(e: PhysicsError) -> Self {
        StudyError::Physics(Box::new(e))
    }
}

impl From<ScenarioError> for StudyError {
    fn from(e: ScenarioError) -> Self {
        StudyError::Scenario(Box::new(e))
    }
}

impl StudyError {
    /// A [`StudyError::Patch`] named by `path` instead (the factor's full name).
    pub(crate) fn at(self, path: &str) -> Self {
        match self {
            StudyError::Patch { reason, .. } => StudyError::Patch { path: path.to_string(), reason },
            other => other,
        }
    }
}
