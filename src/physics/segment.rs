//! Resolved (pre-computed) segments and interfaces: the data the force loop reads.

use super::compliance::FlexibleCouplingLaw;

/// Pre-computed per-segment data (derived from an [`crate::physics::Element`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// Mass m (kg).
    pub mass: f64,
    /// Transverse inertia I_t about the centre (kg·m²).
    pub transverse_inertia: f64,
    /// Polar inertia J_p (kg·m²).
    pub polar_inertia: f64,
    /// Half length l/2 (m).
    pub half_length: f64,
    /// Reference depth of the centre below the top of the string (m).
    pub depth: f64,
    /// Radius touching the wall (m).
    pub contact_radius: f64,
    /// Body outer radius used for the fluid d_min (m).
    pub outer_radius: f64,
    /// Radial clearance r_well − r_contact (m); infinite without a wellbore.
    pub clearance: f64,
    /// Net weight m·g − U (N): gravity minus buoyancy, along the true vertical.
    pub net_weight: f64,
    /// Axial part of the net weight, `net_weight·cos(inc)` (N, down the hole positive); equals `net_weight` in a
    /// vertical hole.
    pub axial_weight: f64,
    /// Lateral part of the net weight, `net_weight·sin(inc)` (N), toward the low side of an inclined hole (+x);
    /// zero in a vertical hole.
    pub lateral_weight: f64,
    /// Lateral damping at ζ = 1 (N·s/m): the critical damping 2√(k m), k = 192 EI/l³, of the fluid
    /// model's FSI repeating unit (`drag_reference_length`) with this element's section, times
    /// l / l_ref, so that the fluid damping per metre does not depend on the element length.
    /// Without a fluid model, that of the element itself.
    pub critical_lateral_damping: f64,
    /// Axial-drag scale l / l_ref (dimensionless).
    pub drag_scale: f64,
}

/// One spring–damper interface between the bottom end B of `upper` and the top end A of `lower`.
/// `None` on one side means the ground (top or bottom boundary condition).
#[derive(Debug, Clone, PartialEq)]
pub struct Interface {
    /// Segment above (None for the top boundary).
    pub upper: Option<usize>,
    /// Segment below (None for the bottom boundary).
    pub lower: Option<usize>,
    /// Lever from the upper centre to its B end (m).
    pub b_up: f64,
    /// Lever from the lower centre to its A end (m).
    pub a_lo: f64,
    /// Axial stiffness (N/m).
    pub k_axial: f64,
    /// Shear stiffness, per lateral direction (N/m).
    pub k_shear: f64,
    /// Bending stiffness, per plane (N·m/rad).
    pub k_bending: f64,
    /// Torsional stiffness (N·m/rad) (ignored when `coupling` is set).
    pub k_torsion: f64,
    /// Axial damping (N·s/m).
    pub c_axial: f64,
    /// Shear damping (N·s/m).
    pub c_shear: f64,
    /// Bending damping (N·m·s/rad).
    pub c_bending: f64,
    /// Torsional damping (N·m·s/rad).
    pub c_torsion: f64,
    /// Nonlinear flexible-coupling torsion law (eq. 6.5–6.6) replacing `k_torsion`.
    pub coupling: Option<FlexibleCouplingLaw>,
    /// Prescribed ground spin speed (rad/s) for a speed-driven top (ground angle = speed·t).
    pub drive_speed: f64,
}

impl Interface {
    /// Linearised torsional stiffness at zero twist (N·m/rad), including the coupling's shortening term k_a·s'(0)².
    pub fn linear_torsion_stiffness(&self) -> f64 {
        match &self.coupling {
            Some(law) => {
                let s1 = law.shortening_slope(1e-12);
                law.stiffness(0.0) + self.k_axial * s1 * s1
            }
            None => self.k_torsion,
        }
    }
}
