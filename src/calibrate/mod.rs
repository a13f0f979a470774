//! Calibrating the twin to a user's recordings (tracker issue 18). Domain code, no I/O.
//!
//! - [`signature`]: the phase-free torsional features of a recording or a run ([`Signature`]:
//!   mean speed, surface stick-slip index, oscillation frequency, speed fluctuation; torque
//!   level, fluctuation and torque–speed phase when torque is recorded; bit stick-slip index and
//!   sticking fraction when the bit speed is).
//! - [`FreeParameter`]: a dotted key of the rig file with bounds and a search scale.
//! - [`RigObjective`]: the twin of a [`crate::scenario::RigSpec`] with the parameters set,
//!   simulated at each recording's setpoint, against the recordings' signatures, as residuals
//!   in tolerance units.
//! - [`fit()`]: Latin-hypercube design in parallel, then Nelder–Mead (argmin) starts in parallel.
//! - [`identifiability`]: which parameters the recordings determine, and which they leave flat
//!   or tied to others.
//!
//! The `calibrate` stage reads the recordings and the rig file, calls these, and writes the
//! calibrated rig and the `calibration*` datasets (docs/stages/calibrate.md).

mod error;
pub mod fit;
mod identify;
mod objective;
mod parameter;
pub mod signature;

pub use error::CalibrateError;
pub use fit::{Evaluation, Fit, FitSettings, Objective, Phase, fit};
pub use identify::{Identifiability, IdentifySettings, ParameterVerdict, identifiability};
pub use objective::{RigObjective, SimulatedSignals, Target, TargetFeature, parse_rig};
pub use parameter::{FreeParameter, Scale};
pub use signature::{Channel, Feature, Signals, Signature, signature};
