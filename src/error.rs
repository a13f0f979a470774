use crate::dataset::DatasetError;
use crate::doe::DoeError;
use crate::evaluate::EvaluateError;
use crate::fatigue::FatigueError;
use crate::features::FeatureError;
use crate::hmm::HmmError;
use crate::life::LifeError;
use crate::physics::PhysicsError;
use crate::pipeline::PipelineError;
use crate::recordings::ExportError;
use crate::recordings::RecordingError;
use crate::report::ReportError;
use crate::scenario::ScenarioError;
use crate::scenario::TwinError;
use crate::study::StudyError;

/// The crate's error: one variant per fallible module.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// Dataset layer.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// Feature extraction.
    #[error(transparent)]
    Features(#[from] FeatureError),
    /// Evaluation.
    #[error(transparent)]
    Evaluate(#[from] EvaluateError),
    /// Fatigue computation.
    #[error(transparent)]
    Fatigue(#[from] FatigueError),
    /// HMM training or scoring.
    #[error(transparent)]
    Hmm(#[from] HmmError),
    /// Fatigue prognosis.
    #[error(transparent)]
    Life(#[from] LifeError),
    /// Drill-string mechanics.
    #[error(transparent)]
    Physics(#[from] PhysicsError),
    /// MCAP recordings.
    #[error(transparent)]
    Recording(#[from] RecordingError),
    /// Scenarios, drive and bit–rock models.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// Pipeline loading or execution.
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
    /// Designs of experiments and response surfaces.
    #[error(transparent)]
    Doe(#[from] DoeError),
    /// Parameter studies (patching, per-point runs, responses).
    #[error(transparent)]
    Study(#[from] StudyError),
    /// Calibrating the twin to recordings.
    #[error(transparent)]
    Calibrate(#[from] crate::calibrate::CalibrateError),
    /// Writing a run as an MCAP recording.
    #[error(transparent)]
    Export(#[from] ExportError),
    /// Stepping the digital twin.
    #[error(transparent)]
    Twin(#[from] TwinError),
    /// The run report.
    #[error(transparent)]
    Report(#[from] ReportError),
}

/// `Result` with the crate's [`Error`] as default.
pub type Result<T, E = Error> = std::result::Result<T, E>;
