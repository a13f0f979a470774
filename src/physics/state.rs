//! State vector and generalised-force buffer of the lumped string.
//!
//! Kinematic assumption (documented once here): each rigid segment has 6 DOF stored as
//! `[x, y, z, θx, θy, φ]` about its reference (unstressed, vertical) position:
//! - `x`, `y` (m): lateral displacement of the centre of mass from the well axis;
//! - `z` (m): axial displacement of the centre, **positive downwards** (gravity is +z);
//! - `θx`, `θy` (rad): **small** tilts written as slopes of the segment axis, dx/ds and dy/ds
//!   (θx is a rotation about +y, θy a rotation about −x); the ends A (top) and B (bottom) sit at
//!   `x ∓ θx·l/2`, `y ∓ θy·l/2`; the only second-order tilt term kept is the shortening of the vertical
//!   projection, (l/2)·θ²/2 per half segment, inside the axial spring deformation, which gives the tension
//!   (geometric, P-delta) stiffness of the lateral motion conservatively; no other tilt–spin kinematic
//!   coupling except the gyroscopic moments `J_p·φ̇·(θ̇y, −θ̇x)` (optional, energy-neutral);
//! - `φ` (rad): the **large**, accumulated spin angle about the string axis (+z, i.e. clockwise seen from above).
//!
//! Velocities are the time derivatives of these coordinates, in the same order.

/// Index of lateral displacement x in a segment's 6 DOF.
pub const DOF_X: usize = 0;
/// Index of lateral displacement y.
pub const DOF_Y: usize = 1;
/// Index of axial displacement z (down positive).
pub const DOF_Z: usize = 2;
/// Index of tilt (slope) θx = dx/ds.
pub const DOF_TILT_X: usize = 3;
/// Index of tilt (slope) θy = dy/ds.
pub const DOF_TILT_Y: usize = 4;
/// Index of spin angle φ about the axis.
pub const DOF_SPIN: usize = 5;
/// Number of DOF per segment.
pub const DOF_PER_SEGMENT: usize = 6;

/// Positions and velocities of all segments at time `t`.
#[derive(Debug, Clone, PartialEq)]
pub struct StringState {
    /// Simulated time (s).
    pub t: f64,
    /// Generalised positions, 6 per segment (m or rad, see module doc).
    pub q: Vec<f64>,
    /// Generalised velocities, 6 per segment (m/s or rad/s).
    pub v: Vec<f64>,
}

/// One segment's view of a [`StringState`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentState {
    /// Positions `[x, y, z, θx, θy, φ]` (m, rad).
    pub q: [f64; 6],
    /// Velocities (m/s, rad/s).
    pub v: [f64; 6],
}

impl SegmentState {
    /// Eccentricity √(x²+y²) of the centre (m).
    pub fn eccentricity(&self) -> f64 {
        self.q[DOF_X].hypot(self.q[DOF_Y])
    }
    /// Spin rate φ̇ (rad/s).
    pub fn spin_rate(&self) -> f64 {
        self.v[DOF_SPIN]
    }
}

impl StringState {
    /// All-zero state of `n` segments at t = 0.
    pub fn zeros(n: usize) -> Self {
        Self { t: 0.0, q: vec![0.0; DOF_PER_SEGMENT * n], v: vec![0.0; DOF_PER_SEGMENT * n] }
    }
    /// Number of segments.
    pub fn n_segments(&self) -> usize {
        self.q.len() / DOF_PER_SEGMENT
    }
    /// Copy of segment `i`'s positions and velocities.
    pub fn segment(&self, i: usize) -> SegmentState {
        let o = DOF_PER_SEGMENT * i;
        let mut s = SegmentState { q: [0.0; 6], v: [0.0; 6] };
        s.q.copy_from_slice(&self.q[o..o + 6]);
        s.v.copy_from_slice(&self.v[o..o + 6]);
        s
    }
    /// Position coordinate `dof` of segment `i` (m or rad).
    pub fn pos(&self, i: usize, dof: usize) -> f64 {
        self.q[DOF_PER_SEGMENT * i + dof]
    }
    /// Velocity coordinate `dof` of segment `i` (m/s or rad/s).
    pub fn vel(&self, i: usize, dof: usize) -> f64 {
        self.v[DOF_PER_SEGMENT * i + dof]
    }
    /// Mutable position coordinate.
    pub fn pos_mut(&mut self, i: usize, dof: usize) -> &mut f64 {
        &mut self.q[DOF_PER_SEGMENT * i + dof]
    }
    /// Mutable velocity coordinate.
    pub fn vel_mut(&mut self, i: usize, dof: usize) -> &mut f64 {
        &mut self.v[DOF_PER_SEGMENT * i + dof]
    }
    /// Set every segment spinning rigidly at `omega` (rad/s).
    pub fn set_spin_rate(&mut self, omega: f64) {
        for i in 0..self.n_segments() {
            *self.vel_mut(i, DOF_SPIN) = omega;
        }
    }
}

/// Generalised forces, 6 per segment, conjugate to the DOF of [`StringState`]:
/// forces (N) on x, y, z at the centre, moments (N·m) on θx (about +y), θy (about −x) and torque on φ (about +z).
#[derive(Debug, Clone, PartialEq)]
pub struct Forces {
    /// Flat buffer, 6 entries per segment.
    pub f: Vec<f64>,
}

impl Forces {
    /// Zero forces for `n` segments.
    pub fn zeros(n: usize) -> Self {
        Self { f: vec![0.0; DOF_PER_SEGMENT * n] }
    }
    /// Reset to zero.
    pub fn clear(&mut self) {
        self.f.iter_mut().for_each(|x| *x = 0.0);
    }
    /// Add a force (N) `[fx, fy, fz]` at the centre of segment `i`.
    pub fn add_force(&mut self, i: usize, f: [f64; 3]) {
        let o = DOF_PER_SEGMENT * i;
        self.f[o] += f[0];
        self.f[o + 1] += f[1];
        self.f[o + 2] += f[2];
    }
    /// Add a force (N) applied on the axis of segment `i` at signed distance `s` (m) below its centre
    /// (`s = +l/2` is the bottom end B, `−l/2` the top end A); creates the tilt moments `s·f_x`, `s·f_y`.
    pub fn add_force_at(&mut self, i: usize, s: f64, f: [f64; 3]) {
        self.add_force(i, f);
        let o = DOF_PER_SEGMENT * i;
        self.f[o + DOF_TILT_X] += s * f[0];
        self.f[o + DOF_TILT_Y] += s * f[1];
    }
    /// Add a torque (N·m) about the string axis on segment `i`.
    pub fn add_torque(&mut self, i: usize, torque: f64) {
        self.f[DOF_PER_SEGMENT * i + DOF_SPIN] += torque;
    }
    /// Add a generalised force on one DOF.
    pub fn add(&mut self, i: usize, dof: usize, value: f64) {
        self.f[DOF_PER_SEGMENT * i + dof] += value;
    }
    /// Read a generalised force.
    pub fn get(&self, i: usize, dof: usize) -> f64 {
        self.f[DOF_PER_SEGMENT * i + dof]
    }
}
