//! Evaluation layer: confusion matrices with an `unknown` prediction column,
//! per-label and macro metrics, long-form rows for tables, heatmaps (PNG/SVG,
//! rendered in memory) and a baseline regression check for nightly runs.
//!
//! Labels are plain strings so this module does not depend on the label enum
//! of the dataset layer; [`VIBRATION_LABELS`] lists the ten drilltwin labels.

mod baseline;
mod confusion;
mod error;
mod heatmap;
mod regression;
mod report;

pub use baseline::{GaussianNb, OPERATING_POINT_BASELINE, VAR_SMOOTHING, operating_point_cv};
pub use confusion::{ConfusionMatrix, UNKNOWN, VIBRATION_LABELS};
pub use error::{EvaluateError, Result};
pub(crate) use heatmap::FAMILY as FONT_FAMILY;
pub(crate) use heatmap::{FAMILY, ensure_font};
pub use heatmap::{HeatmapParams, render_png, render_svg};
pub use regression::{BaselineSummary, LevelComparison, LevelStatus, RegressionReport, check_regression};
pub use report::{
    ChannelSetMetrics, ConfusionRow, CrossValReport, MACRO_AVG, MetricsRow, MetricsSummary, NoiseLevelMetrics,
    SUMMARY_SCHEMA_VERSION, ShiftMetrics, metrics_rows,
};
