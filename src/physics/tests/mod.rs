//! Verification tests (physics oracles of REFERENCE.md §3 and analytic formulas).

mod common;
mod dynamics;
mod inclined;
mod modal_oracles;
mod specs;
mod statics;
mod whirl;
