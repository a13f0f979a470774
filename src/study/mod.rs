//! Parameter studies on the twin (domain code, no I/O): design points as patches of the base
//! string and scenario, one simulated and assessed run per point, and the responses measured
//! from it.
//!
//! - [`StudyBase::patched`]: the string spec and scenario of one point, from dotted paths
//!   ([`patch_value`]) set to the factors' natural values.
//! - [`run_point`] → [`PointRun`]: the point simulated once ([`StudySim`], the same seeded
//!   scenario sample at every point) and its locations assessed for fatigue.
//! - [`ResponseKind::measure`]: a response over the locations matching a glob ([`glob_match`]),
//!   [`Transform`] before fitting.
//!
//! The `study` and `fluid_study` stages read the files, fit the response surfaces
//! ([`crate::doe`]) and write the datasets.

mod error;
mod patch;
mod point;

pub use error::StudyError;
pub use patch::{StudyBase, glob_match, patch_value, string_length_patch};
pub use point::{PointRun, ResponseKind, StudySim, Transform, rms_bending, run_point};
