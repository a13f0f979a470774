//! Physics domain library: a lumped-segment (rigid segments + spring–damper interfaces) model of a drill string
//! in a vertical (default) or straight inclined hole ([`DrillStringBuilder::inclination`]), after the thesis' 3D
//! bond-graph model (chapters 2–6).
//!
//! - [`DrillString`] (built with [`DrillString::builder`] or from a TOML [`StringSpec`]) holds the resolved
//!   segments, interfaces, boundary conditions, wellbore contact and drilling fluid.
//! - [`Simulator`] integrates it in time (velocity Verlet, see [`integrator`](self::plan_step)), calling the
//!   caller's [`ExternalLoads`] every step; [`Simulator::interface_loads`] gives the internal loads
//!   (two bending moments, two shear forces, axial force, torque) at any interface.
//! - [`modal`] gives the linearised mass/stiffness matrices and natural frequencies.
//!
//! Units: SI throughout (m, kg, s, N, N·m, rad). The state layout and kinematic assumptions are documented in
//! [`StringState`].
//!
//! Typical use (the TOML is parsed by the caller's config layer):
//!
//! ```ignore
//! let spec: StringSpec = toml::from_str(&text)?;          // datasets/strings/lab_rig.toml
//! let string = spec.build()?;                              // PhysicsError::InvalidSpec { key, .. } names the field
//! let mut start = modal::static_equilibrium(&string)?;     // hanging under net weight
//! start.set_spin_rate(80.0 * std::f64::consts::PI / 30.0);
//! let mut sim = Simulator::new(string, IntegrationParams { output_rate: 1000.0, ..Default::default() })?;
//! sim.set_state(start)?;
//! let mut loads = (MassImbalance { segment: 5, mass_eccentricity: 0.02, phase: 0.0 },
//!                  LoadFn(|t, s: &StringState, f: &mut Forces| f.add_force(8, [0.0, 0.0, -300.0]))); // WOB reaction
//! sim.simulate(10.0, &mut loads, |s| {
//!     let bit = s.state().segment(8);                       // positions/velocities
//!     let l = s.interface_loads(6).unwrap();               // bending_xz/yz, shear_x/y, axial, torque
//! })?;
//! ```

mod compliance;
mod contact;
mod element;
mod error;
mod fluid;
mod health;
mod integrator;
mod loads;
mod material;
pub mod modal;
mod params;
mod segment;
mod simulator;
mod spec;
mod state;
mod string;

pub use compliance::{Compliances, FlexibleCouplingLaw, Section, shear_coefficient};
pub use contact::{ContactForce, ContactParams, StickStep, StribeckFriction};
pub use element::{Element, ElementKind};
pub use error::{PhysicsError, Result};
#[cfg(test)]
pub(crate) use fluid::TABLE_3_2;
pub use fluid::{
    EQ_3_6, FluidCache, FluidModel, LateralDampingModel, axial_drag_eq37, critical_damping, lateral_beam_stiffness,
    zeta_eq36,
};
pub use health::{check_energy, check_state};
pub use integrator::{StepPlan, plan_step};
pub use loads::{ExternalLoads, InterfaceLoads, LoadFn, MassImbalance};
pub use material::Material;
pub use params::IntegrationParams;
pub use segment::{Interface, Segment};
pub use simulator::Simulator;
pub use spec::{
    AxialKind, ElementSpec, EndSpec, LateralKind, StabilizerElement, StabilizerSpec, StringSpec, TorsionKind, WellSpec,
};
pub use state::{
    DOF_PER_SEGMENT, DOF_SPIN, DOF_TILT_X, DOF_TILT_Y, DOF_X, DOF_Y, DOF_Z, Forces, SegmentState, StringState,
};
pub use string::{
    AxialBc, DrillString, DrillStringBuilder, EndBc, Energy, LateralBc, STANDARD_GRAVITY, TorsionBc, Wellbore,
};

#[cfg(test)]
mod tests;
