//! Fatigue prognosis from classified recordings (domain code, no I/O).
//!
//! The thesis (chapter 6) proposes a precomputed database of damage rates per
//! vibration state: classify what the string went through, then add up the
//! damage each state causes per hour. This module does that arithmetic:
//!
//! - [`DamageRateTable`]: damage per hour per (label, location), with the
//!   per-run spread the fatigue stage measured.
//! - [`ClassifiedWindow`]: one classified stretch of a recording (its duration,
//!   predicted label and posterior over labels).
//! - [`expected_damage`]: the posterior-weighted damage of a window sequence.
//! - [`damage_percentiles`]: P10/P50/P90 of that damage by Monte Carlo over the
//!   classification posteriors, the run-to-run spread of the database and the
//!   S–N scatter.
//! - [`sequence_damage`]: the sequence-aware alternative, which concatenates the
//!   labels' stress histories in classified order and counts them together so
//!   cycles spanning state changes are not lost.
//! - [`remaining_life_h`]: remaining life of a component from its cumulative
//!   damage and recent damage rate.
//! - [`GroupDamage`]: all of the above for one group of [`RecordedWindow`]s (a
//!   recording, a trip, the batch) at one location, over a [`DamageDb`].
//! - [`OperatingPointRates`]: the same rates keyed also by operating point (rpm, WOB,
//!   depth), interpolated at each window's own point, never extrapolated silently.
//! - [`Inventory`]: the components of a string, parsed from an inventory file's text.
//!
//! Damage is Palmgren–Miner damage (dimensionless, failure at 1); durations in
//! seconds, rates per hour, life in hours.

mod error;
mod group;
mod inventory;
mod operating_point;
mod prognosis;
mod rates;
mod sequence;

pub use error::{LifeError, Result};
pub use group::{
    DamageDb, GroupDamage, Histories, RecordedWindow, SequenceInputs, history_rate_hz, representative_runs,
    unclassified_s,
};
pub use inventory::{Component, Inventory, InventoryMeta};
pub use operating_point::{
    AxisOutside, NodeRun, OP_AXES, OpGrid, OperatingPoint, OperatingPointRates, OutsidePolicy, Rated, Unrated,
    interpolate_clamped,
};
pub use prognosis::{
    ClassifiedWindow, ComponentPrognosis, DamagePercentiles, LifeParams, UNKNOWN_LABEL, UnknownPolicy,
    component_prognosis, damage_by_label, damage_percentiles, expected_damage, remaining_life_h,
};
pub use rates::{DamageRateTable, RateStats};
pub use sequence::{LabelHistory, sequence_damage, sequence_segments};
