//! Errors of the calibration domain code.

/// Why a calibration could not run.
#[derive(Debug, thiserror::Error)]
pub enum CalibrateError {
    /// A signal cannot be analysed.
    #[error("channel `{channel}`: {reason}")]
    Signal {
        /// Channel name.
        channel: String,
        /// What is wrong.
        reason: String,
    },
    /// A setting is out of range.
    #[error("`{key}`: {reason}")]
    Setting {
        /// Configuration key.
        key: String,
        /// What is required.
        reason: String,
    },
    /// The recording does not oscillate: there is no limit cycle to fit the twin to.
    #[error(
        "recording {recording}: no oscillation to fit (dominant peak holds {strength_pct:.1} % of the speed's \
         fluctuation power at {frequency_hz:.2} Hz; at least {min_pct:.0} % is needed); calibrate fits torsional \
         oscillation and will not return parameters from a steady recording"
    )]
    NoOscillation {
        /// Recording id.
        recording: String,
        /// Share of the power in the peak, %.
        strength_pct: f64,
        /// Frequency of the (weak) peak, Hz.
        frequency_hz: f64,
        /// Threshold, %.
        min_pct: f64,
    },
    /// No point of the initial design could be simulated.
    #[error("none of the {points} initial points could be simulated; the first failed with: {first}")]
    NoFeasiblePoint {
        /// Points tried.
        points: usize,
        /// First failure.
        first: String,
    },
    /// The optimiser library failed.
    #[error("optimiser: {0}")]
    Optimiser(String),
    /// A rig file patched with parameter values is not a valid rig.
    #[error("rig: {0}")]
    Rig(String),
}
