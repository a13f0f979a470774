//! External-load hook and internal interface loads.

use super::state::{Forces, StringState};

/// Caller-supplied external forces and torques, applied every force evaluation (the top-drive motor,
/// the bit–rock law, mass imbalance, impulses …).
///
/// `apply` is called once per integrator step with the time `t` (s) and the state at which the forces are
/// evaluated (positions at the new step, velocities at the half step), and must **add** to `forces`
/// (never clear it). Any state the implementation keeps (e.g. a PI integrator or a hysteretic contact) should
/// be advanced in `accept`, which is called once per accepted step with the final state.
pub trait ExternalLoads {
    /// Add external generalised forces (N, N·m) at time `t` (s) for `state`.
    fn apply(&mut self, t: f64, state: &StringState, forces: &mut Forces);
    /// Called after each accepted step with the completed state (default: nothing).
    fn accept(&mut self, _state: &StringState) {}
}

/// No external loads.
impl ExternalLoads for () {
    fn apply(&mut self, _t: f64, _state: &StringState, _forces: &mut Forces) {}
}

/// Adapter turning a closure `FnMut(t, &StringState, &mut Forces)` into [`ExternalLoads`].
#[derive(Clone)]
pub struct LoadFn<F>(pub F);

impl<F: FnMut(f64, &StringState, &mut Forces)> ExternalLoads for LoadFn<F> {
    fn apply(&mut self, t: f64, state: &StringState, forces: &mut Forces) {
        (self.0)(t, state, forces)
    }
}

/// Rotating mass imbalance on one segment: force `m_u·e·φ̇²` along the body direction at spin angle `φ + phase`
/// (the centripetal reaction of an eccentric mass, thesis §3.3 "mass imbalance at element 11").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassImbalance {
    /// Segment index.
    pub segment: usize,
    /// Product of unbalanced mass and its eccentricity, m_u·e (kg·m).
    pub mass_eccentricity: f64,
    /// Angular phase of the imbalance (rad).
    pub phase: f64,
}

impl ExternalLoads for MassImbalance {
    fn apply(&mut self, _t: f64, state: &StringState, forces: &mut Forces) {
        let s = state.segment(self.segment);
        let w = s.v[5];
        let a = s.q[5] + self.phase;
        let f = self.mass_eccentricity * w * w;
        forces.add_force(self.segment, [f * a.cos(), f * a.sin(), 0.0]);
    }
}

/// Several external loads applied in sequence.
impl<A: ExternalLoads, B: ExternalLoads> ExternalLoads for (A, B) {
    fn apply(&mut self, t: f64, state: &StringState, forces: &mut Forces) {
        self.0.apply(t, state, forces);
        self.1.apply(t, state, forces);
    }
    fn accept(&mut self, state: &StringState) {
        self.0.accept(state);
        self.1.accept(state);
    }
}

/// Internal loads carried by one interface (spring plus parallel damper).
///
/// Sign convention: the loads are those the part **below** exerts on the part **above** at the interface
/// (for interface 0, the top boundary: what the string exerts on the ground/driver with opposite sign is
/// the hook load `axial`). `axial > 0` is tension. Shear and bending act in the x–z and y–z planes:
/// `bending_xz` is the moment conjugate to the slope difference θx(lower) − θx(upper).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct InterfaceLoads {
    /// Shear force in x (N).
    pub shear_x: f64,
    /// Shear force in y (N).
    pub shear_y: f64,
    /// Axial force, tension positive (N).
    pub axial: f64,
    /// Bending moment in the x–z plane (N·m).
    pub bending_xz: f64,
    /// Bending moment in the y–z plane (N·m).
    pub bending_yz: f64,
    /// Torque about the axis (N·m).
    pub torque: f64,
}

impl InterfaceLoads {
    /// Resultant bending moment √(M_xz² + M_yz²) (N·m).
    pub fn bending_magnitude(&self) -> f64 {
        self.bending_xz.hypot(self.bending_yz)
    }
    /// Resultant shear √(V_x² + V_y²) (N).
    pub fn shear_magnitude(&self) -> f64 {
        self.shear_x.hypot(self.shear_y)
    }
}
