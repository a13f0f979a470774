//! Wellbore contact: radial spring–damper outside the clearance and Stribeck friction (eq. 6.1–6.4).

use serde::Deserialize;

/// Stribeck friction law of eq. 6.1–6.4, scaled by the normal force.
///
/// `F(v) = √(2e)·(F_brk − F_C)·exp(−(v/v_St)²)·v/v_St + F_C·tanh(v/v_Coul) + f·v` with
/// `F_brk = μ_s·N`, `F_C = μ_k·N`, `v_St = v_brk·√2` (eq. 6.2), `v_Coul = v_brk/10` (eq. 6.3),
/// `v = v_R − v_C` (eq. 6.4, slip speed of the contact point relative to the wall).
///
/// Regularisation: the law is smooth and odd, with finite slope at v = 0
/// (`dF/dv(0) = √(2e)(F_brk−F_C)/v_St + F_C/v_Coul + f`), so there is no stick state; the `tanh`
/// term with `v_Coul = v_brk/10` is the regularisation. That slope is stiff (μN/v_Coul); the simulator applies the
/// friction capped at the one-step stopping force ([`ContactParams::evaluate_implicit`]) so the explicit step stays stable.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StribeckFriction {
    /// Static (breakaway) friction coefficient μ_s = F_brk/N (dimensionless).
    pub static_coefficient: f64,
    /// Kinetic (Coulomb) friction coefficient μ_k = F_C/N (dimensionless).
    pub kinetic_coefficient: f64,
    /// Breakaway friction velocity v_brk (m/s).
    pub breakaway_velocity: f64,
    /// Viscous friction coefficient f (N·s/m), independent of N.
    #[serde(default)]
    pub viscous: f64,
}

impl Default for StribeckFriction {
    fn default() -> Self {
        Self { static_coefficient: 0.3, kinetic_coefficient: 0.25, breakaway_velocity: 0.02, viscous: 0.0 }
    }
}

const SQRT_2E: f64 = 2.331_643_981_597_124; // √(2e)

impl StribeckFriction {
    /// Friction force magnitude (N) for normal force `n` (N) and signed slip velocity `v` (m/s).
    pub fn force(&self, n: f64, v: f64) -> f64 {
        let v_st = self.breakaway_velocity * std::f64::consts::SQRT_2;
        let v_coul = self.breakaway_velocity / 10.0;
        let f_brk = self.static_coefficient * n;
        let f_c = self.kinetic_coefficient * n;
        let x = v / v_st;
        SQRT_2E * (f_brk - f_c) * (-x * x).exp() * x + f_c * (v / v_coul).tanh() + self.viscous * v
    }

    /// F(v)/v (N·s/m) for a slip speed `s ≥ 0` (m/s), with the limit at `s → 0`.
    pub fn force_over_speed(&self, n: f64, s: f64) -> f64 {
        let v_st = self.breakaway_velocity * std::f64::consts::SQRT_2;
        let v_coul = self.breakaway_velocity / 10.0;
        let f_brk = self.static_coefficient * n;
        let f_c = self.kinetic_coefficient * n;
        let x = s / v_st;
        let y = s / v_coul;
        let tanh_over = if y < 1e-6 { 1.0 - y * y / 3.0 } else { y.tanh() / y };
        SQRT_2E * (f_brk - f_c) * (-x * x).exp() / v_st + f_c * tanh_over / v_coul + self.viscous
    }

    /// Slope dF/dv at v = 0 (N·s/m) for normal force `n`.
    pub fn slope_at_zero(&self, n: f64) -> f64 {
        self.force_over_speed(n, 0.0)
    }
}

/// Wall contact parameters: linear radial spring and damper once eccentricity exceeds clearance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactParams {
    /// Radial contact stiffness k_w (N/m); Table 4.1: 1e6 N/m (erratum: printed 1e-6).
    pub stiffness: f64,
    /// Radial contact damping (N·s/m); acts only while in contact and never pulls.
    pub damping: f64,
    /// Friction law at the contact point.
    pub friction: StribeckFriction,
}

/// Result of one contact evaluation of one segment, in the inertial frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactForce {
    /// Normal force magnitude N ≥ 0 (N).
    pub normal: f64,
    /// Force on the segment centre, x component (N).
    pub fx: f64,
    /// Force on the segment centre, y component (N).
    pub fy: f64,
    /// Axial friction force (N).
    pub fz: f64,
    /// Friction torque about the string axis (N·m).
    pub torque: f64,
    /// Penetration δ = e − clearance (m), > 0 in contact.
    pub penetration: f64,
}

impl ContactParams {
    /// Contact of a segment whose centre is at (x, y) with velocity (vx, vy, vz), spin rate `spin` (rad/s),
    /// touching radius `r_c` (m) and radial clearance `clearance` (m).
    ///
    /// Contact-point slip: tangential `v_t = v·e_t + φ̇·r_c` (e_t = ẑ × e_r), axial `v_z`; friction opposes
    /// the 2-D slip vector with magnitude F(|slip|) of [`StribeckFriction`].
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn evaluate(
        &self,
        x: f64,
        y: f64,
        vx: f64,
        vy: f64,
        vz: f64,
        spin: f64,
        r_c: f64,
        clearance: f64,
    ) -> ContactForce {
        self.evaluate_implicit(x, y, vx, vy, vz, spin, r_c, clearance, 0.0)
    }

    /// As [`ContactParams::evaluate`], with the friction limited to what stops the slip in one step h:
    /// the friction is `−g·slip` with `g = F(|slip|)/|slip|`, applied as `min(g, m_eff/h)` where
    /// `h_over_m = h·(1/m + r_c²/J_p)` is the step times the contact point's inverse effective mass.
    /// Near zero slip the regularised Stribeck slope is far too stiff for an explicit step; capped at
    /// `m_eff/h`, the friction at most brings the contact point to rest within the step (deadbeat)
    /// instead of reversing its slip, so it is stable at any step, and wherever the law is below the
    /// cap (sliding, and the breakaway peak at the automatic step) it is the law itself. The earlier
    /// damper form `g/(1 + g·h/m_eff)` was stable too but scaled the friction down everywhere, by
    /// 1 + μ_s·N·h/(v_brk·m_eff) at the breakaway peak, so a string stuck on the wall broke away
    /// early and slid (docs/physics.md). `h_over_m = 0` gives the plain law.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn evaluate_implicit(
        &self,
        x: f64,
        y: f64,
        vx: f64,
        vy: f64,
        vz: f64,
        spin: f64,
        r_c: f64,
        clearance: f64,
        h_over_m: f64,
    ) -> ContactForce {
        let Some(w) = self.wall_frame(x, y, vx, vy, clearance) else {
            return ContactForce::default();
        };
        let vt = w.slip(vx, vy, spin, r_c);
        let s = (vt * vt + vz * vz).sqrt();
        let g0 = self.friction.force_over_speed(w.normal, s);
        let g = if h_over_m > 0.0 { g0.min(1.0 / h_over_m) } else { g0 };
        w.force(-g * vt, -g * vz, r_c)
    }

    /// The contact frame at lateral position (x, y) and velocity (vx, vy), with the normal force;
    /// `None` while the segment is clear of the wall.
    #[inline]
    fn wall_frame(&self, x: f64, y: f64, vx: f64, vy: f64, clearance: f64) -> Option<WallFrame> {
        let r2 = x * x + y * y;
        if r2 <= clearance * clearance {
            return None;
        }
        let r = r2.sqrt();
        let (erx, ery) = (x / r, y / r);
        let penetration = r - clearance;
        let vr = vx * erx + vy * ery;
        let normal = (self.stiffness * penetration + self.damping * vr).max(0.0);
        Some(WallFrame { normal, er: (erx, ery), penetration })
    }
}

/// Where a segment touches the wall: the outward radial unit vector e_r, the penetration and the
/// normal force. The tangential unit vector is e_t = z × e_r = (−e_ry, e_rx).
struct WallFrame {
    normal: f64,
    er: (f64, f64),
    penetration: f64,
}

impl WallFrame {
    /// e_t.
    #[inline]
    fn tangent(&self) -> (f64, f64) {
        (-self.er.1, self.er.0)
    }

    /// Tangential slip of the contact point: the segment's tangential velocity plus its spin
    /// times the contact radius `r_c`.
    #[inline]
    fn slip(&self, vx: f64, vy: f64, spin: f64, r_c: f64) -> f64 {
        let (etx, ety) = self.tangent();
        vx * etx + vy * ety + spin * r_c
    }

    /// The contact force with tangential friction `ft` and axial friction `fz` (N).
    #[inline]
    fn force(&self, ft: f64, fz: f64, r_c: f64) -> ContactForce {
        let (erx, ery) = self.er;
        let (etx, ety) = self.tangent();
        let n = self.normal;
        ContactForce {
            normal: n,
            fx: -n * erx + ft * etx,
            fy: -n * ery + ft * ety,
            fz,
            torque: ft * r_c,
            penetration: self.penetration,
        }
    }
}

/// What holds a segment against the wall in [`ContactParams::evaluate_stick`]: the step and the
/// generalised forces already acting on it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StickStep {
    /// Integration step h (s).
    pub h: f64,
    /// 1/m (1/kg) of the segment's translations.
    pub inv_mass: f64,
    /// 1/J_p (1/(kg·m²)) of its spin.
    pub inv_polar_inertia: f64,
    /// Every other generalised force on the segment this evaluation (x, y, z in N, spin moment in N·m):
    /// interfaces, external loads, weight, fluid.
    pub other: [f64; 4],
}

impl ContactParams {
    /// Wall contact with a true stick state (Karnopp-style, at the velocity level of the step).
    ///
    /// The friction that brings the contact point's slip (tangential `v_t`, axial `v_z`) to zero by
    /// the end of the step, whatever else acts on the segment, is `F = −m_eff·(v/h + a)`, with `a` the
    /// contact point's acceleration from `step.other` and `m_eff` its effective mass (`1/(1/m +
    /// r_c²/J_p)` tangentially, `m` axially). While `|F| ≤ μ_s·N` the contact sticks and that force is
    /// applied: no creep, and the breakaway comes exactly when the load needs more than the static
    /// friction. Otherwise the contact slides with the law of [`ContactParams::evaluate_implicit`]
    /// (`h_over_m` as there; 0 gives the plain law). Only a slip slower than about μ_s·N·h/m_eff can
    /// stick in one step, so the sliding branch is the law. Used when
    /// [`crate::physics::IntegrationParams::stick_friction`] is set (off by default).
    #[allow(clippy::too_many_arguments)]
    pub fn evaluate_stick(
        &self,
        x: f64,
        y: f64,
        vx: f64,
        vy: f64,
        vz: f64,
        spin: f64,
        r_c: f64,
        clearance: f64,
        h_over_m: f64,
        step: &StickStep,
    ) -> ContactForce {
        let Some(w) = self.wall_frame(x, y, vx, vy, clearance) else {
            return ContactForce::default();
        };
        let n = w.normal;
        let (etx, ety) = w.tangent();
        let vt = w.slip(vx, vy, spin, r_c);
        let [ox, oy, oz, om] = step.other;
        let at = (ox * etx + oy * ety) * step.inv_mass + r_c * om * step.inv_polar_inertia;
        let az = oz * step.inv_mass;
        let m_t = 1.0 / (step.inv_mass + r_c * r_c * step.inv_polar_inertia);
        let m_z = 1.0 / step.inv_mass;
        let (st, sz) = (-m_t * (vt / step.h + at), -m_z * (vz / step.h + az));
        let (ft, fz) = if st.hypot(sz) <= self.friction.static_coefficient * n {
            (st, sz)
        } else {
            let g0 = self.friction.force_over_speed(n, vt.hypot(vz));
            let g = if h_over_m > 0.0 { g0.min(1.0 / h_over_m) } else { g0 };
            (-g * vt, -g * vz)
        };
        w.force(ft, fz, r_c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn stribeck_shape() {
        let f = StribeckFriction {
            static_coefficient: 0.5,
            kinetic_coefficient: 0.3,
            breakaway_velocity: 0.1,
            viscous: 0.0,
        };
        let n = 100.0;
        // odd, peak ≈ F_brk near v_brk, tends to F_C at high speed
        assert_relative_eq!(f.force(n, -0.05), -f.force(n, 0.05));
        let peak = (1..400).map(|i| f.force(n, i as f64 * 1e-3)).fold(0.0, f64::max);
        assert!((peak - 50.0).abs() < 2.0, "peak {peak}");
        assert_relative_eq!(f.force(n, 5.0), 30.0, max_relative = 1e-3);
        assert_relative_eq!(f.force_over_speed(n, 0.02) * 0.02, f.force(n, 0.02), max_relative = 1e-12);
        assert!(f.force_over_speed(n, 0.0).is_finite());
    }

    /// The stick state holds the contact point at rest while the static friction suffices: with a
    /// spin moment M and a lateral push on a segment at rest on the wall, the friction makes the contact
    /// point's tangential acceleration (F_t/m + r_c·(M + r_c·F_t)/J, by hand) exactly zero and the axial
    /// one too; a moment needing more than μ_s·N gets the sliding law instead.
    #[test]
    fn stick_state_holds_the_contact_point_and_breaks_away_above_static_friction() {
        let friction = StribeckFriction {
            static_coefficient: 0.3,
            kinetic_coefficient: 0.2,
            breakaway_velocity: 1e-3,
            viscous: 0.0,
        };
        let c = ContactParams { stiffness: 1e6, damping: 0.0, friction };
        let (m, j, r_c, clearance) = (100.0, 0.5, 0.1, 0.01);
        let x = 0.011; // 1 mm into the wall on +x: N = 1000 N, e_t = +y
        let hold = |moment: f64, fy: f64, fz: f64| {
            let step =
                StickStep { h: 1e-4, inv_mass: 1.0 / m, inv_polar_inertia: 1.0 / j, other: [0.0, fy, fz, moment] };
            let f = c.evaluate_stick(x, 0.0, 0.0, 0.0, 0.0, 0.0, r_c, clearance, 0.0, &step);
            let ft = f.fy; // tangential friction (e_t = +y)
            let a_t = (fy + ft) / m + r_c * (moment + f.torque) / j;
            let a_z = (fz + f.fz) / m;
            (f, ft, a_t, a_z)
        };
        // 20 N·m and 50 N lateral, 30 N axial: holding needs |F| < μ_s·N = 300 N
        let (f, ft, a_t, a_z) = hold(20.0, 50.0, 30.0);
        assert_relative_eq!(f.normal, 1000.0, max_relative = 1e-12);
        assert!(a_t.abs() < 1e-12 && a_z.abs() < 1e-12, "stuck contact point accelerates: {a_t}, {a_z}");
        assert_relative_eq!(f.torque, ft * r_c, max_relative = 1e-12);
        assert!(ft.hypot(f.fz) <= 300.0);
        // by hand: F_t = −(fy/m + r_c·M/J)/(1/m + r_c²/J) = −(0.5 + 4)/(0.01 + 0.02) = −150 N
        assert_relative_eq!(ft, -150.0, max_relative = 1e-12);
        assert_relative_eq!(f.fz, -30.0, max_relative = 1e-12);
        // 100 N·m needs (0.1·100/0.5)/0.03 = 667 N > 300 N: slides with the law, zero at zero slip
        let (f, ft, _, _) = hold(100.0, 0.0, 0.0);
        assert_eq!((ft, f.fz, f.torque), (0.0, 0.0, 0.0));
    }

    #[test]
    fn contact_pushes_inward_and_friction_opposes_slip() {
        let c = ContactParams { stiffness: 1e6, damping: 0.0, friction: StribeckFriction::default() };
        assert_eq!(c.evaluate(0.001, 0.0, 0.0, 0.0, 0.0, 0.0, 0.05, 0.01), ContactForce::default());
        let f = c.evaluate(0.011, 0.0, 0.0, 0.0, 0.0, 10.0, 0.05, 0.01);
        assert_relative_eq!(f.normal, 1e3, max_relative = 1e-9);
        assert!(f.fx < 0.0);
        // spin +z at contact point on +x side moves +y: friction on segment is −y, torque negative
        assert!(f.fy < 0.0 && f.torque < 0.0);
    }
}
