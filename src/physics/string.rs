//! The assembled drill string: elements, boundary conditions, wellbore, fluid, and its force law.

use super::contact::{ContactForce, ContactParams, StickStep};
use super::element::Element;
use super::error::{PhysicsError, Result, spec_err};
use super::fluid::{FluidCache, FluidModel, critical_damping, lateral_beam_stiffness};
use super::loads::InterfaceLoads;
use super::segment::{Interface, Segment};
use super::state::{DOF_PER_SEGMENT, StringState};

/// Standard gravity (m/s²).
pub const STANDARD_GRAVITY: f64 = 9.80665;

/// Lateral boundary condition at one end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LateralBc {
    /// No lateral restraint.
    Free,
    /// Pinned through a stiff lateral spring (thesis: 1e8 N/m) with parallel damper at the end point.
    Pinned {
        /// Spring stiffness (N/m).
        stiffness: f64,
        /// Damping (N·s/m); `None` → 2ζ√(k m) with the string's structural damping ratio.
        damping: Option<f64>,
    },
}

/// Axial boundary condition at one end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AxialBc {
    /// No axial restraint.
    Free,
    /// Spring (hook, platform or rock) with parallel damper.
    Spring {
        /// Stiffness (N/m); `None` → 2/C_a of the end element (the half element's stiffness).
        stiffness: Option<f64>,
        /// Damping (N·s/m); `None` → 2ζ√(k m).
        damping: Option<f64>,
    },
}

/// Torsional boundary condition at one end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TorsionBc {
    /// No torsional restraint (torque may be applied by an [`crate::physics::ExternalLoads`] hook).
    Free,
    /// Fixed through a torsional spring–damper to the ground.
    Spring {
        /// Stiffness (N·m/rad); `None` → 2/C_T of the end element.
        stiffness: Option<f64>,
        /// Damping (N·m·s/rad); `None` → 2ζ√(k J_p).
        damping: Option<f64>,
    },
    /// Driven at prescribed speed: spring–damper to a driver whose angle is `speed·t` (top only).
    Speed {
        /// Driver speed (rad/s).
        speed: f64,
        /// Stiffness (N·m/rad); `None` → 2/C_T of the end element.
        stiffness: Option<f64>,
        /// Damping (N·m·s/rad); `None` → 2ζ√(k J_p).
        damping: Option<f64>,
    },
}

/// Boundary conditions at one end of the string.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EndBc {
    /// Lateral condition (at the end point A of the top segment or B of the bottom segment).
    pub lateral: LateralBc,
    /// Axial condition.
    pub axial: AxialBc,
    /// Torsional condition.
    pub torsion: TorsionBc,
}

impl EndBc {
    /// Completely free end.
    pub fn free() -> Self {
        Self { lateral: LateralBc::Free, axial: AxialBc::Free, torsion: TorsionBc::Free }
    }
    /// Thesis pinned end: lateral 1e8 N/m springs, axial and torsion fixed with default stiffness.
    pub fn pinned_fixed() -> Self {
        Self {
            lateral: LateralBc::Pinned { stiffness: 1e8, damping: None },
            axial: AxialBc::Spring { stiffness: None, damping: None },
            torsion: TorsionBc::Spring { stiffness: None, damping: None },
        }
    }
}

/// Wellbore: radius and contact law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wellbore {
    /// Well (hole or casing) radius (m).
    pub radius: f64,
    /// Contact spring, damper and friction.
    pub contact: ContactParams,
}

/// A resolved, immutable drill-string model. Build with [`DrillString::builder`] or from a
/// [`crate::physics::StringSpec`].
#[derive(Debug, Clone)]
pub struct DrillString {
    pub(crate) elements: Vec<Element>,
    pub(crate) segments: Vec<Segment>,
    pub(crate) interfaces: Vec<Interface>,
    pub(crate) well: Option<Wellbore>,
    pub(crate) fluid: Option<FluidModel>,
    pub(crate) fluid_cache: Option<FluidCache>,
    pub(crate) gravity: f64,
    pub(crate) inclination: f64,
    pub(crate) structural_damping_ratio: f64,
}

/// Builder of a [`DrillString`] (consuming setters).
#[derive(Debug, Clone)]
pub struct DrillStringBuilder {
    elements: Vec<Element>,
    top: EndBc,
    bottom: EndBc,
    well: Option<Wellbore>,
    fluid: Option<FluidModel>,
    gravity: f64,
    inclination: f64,
    structural_damping_ratio: f64,
}

impl Default for DrillStringBuilder {
    fn default() -> Self {
        Self {
            elements: Vec::new(),
            top: EndBc::pinned_fixed(),
            bottom: EndBc::free(),
            well: None,
            fluid: None,
            gravity: STANDARD_GRAVITY,
            inclination: 0.0,
            structural_damping_ratio: 0.02,
        }
    }
}

impl DrillStringBuilder {
    /// Append one element at the bottom.
    pub fn element(mut self, e: Element) -> Self {
        self.elements.push(e);
        self
    }
    /// Append `n` copies of an element at the bottom.
    pub fn repeat(mut self, n: usize, e: Element) -> Self {
        self.elements.extend(std::iter::repeat_n(e, n));
        self
    }
    /// Top boundary conditions (default: [`EndBc::pinned_fixed`]).
    pub fn top(mut self, bc: EndBc) -> Self {
        self.top = bc;
        self
    }
    /// Bottom boundary conditions (default: free).
    pub fn bottom(mut self, bc: EndBc) -> Self {
        self.bottom = bc;
        self
    }
    /// Wellbore (default: none, no contact).
    pub fn well(mut self, w: Wellbore) -> Self {
        self.well = Some(w);
        self
    }
    /// Drilling fluid (default: none, in air without buoyancy).
    pub fn fluid(mut self, f: FluidModel) -> Self {
        self.fluid = Some(f);
        self
    }
    /// Gravity (m/s², down); 0 disables. Default 9.80665.
    pub fn gravity(mut self, g: f64) -> Self {
        self.gravity = g;
        self
    }
    /// Inclination of a straight hole from the vertical (rad, 0 ≤ inc < π/2). Default 0 (vertical).
    ///
    /// The string axis z then runs down the hole and the x axis toward its low side: each segment's net weight
    /// splits into `net_weight·cos(inc)` along z and `net_weight·sin(inc)` along +x, so in a wellbore the string
    /// lies on the low side (x > 0) and the wall friction carries the lateral part. Lateral boundary springs stay
    /// on the hole axis. A vertical hole gives exactly the same forces as before inclination existed.
    pub fn inclination(mut self, rad: f64) -> Self {
        self.inclination = rad;
        self
    }
    /// Damping ratio ζ_s of every interface damper, c = 2ζ_s√(k m_red) (dimensionless). Default 0.02.
    pub fn structural_damping(mut self, zeta: f64) -> Self {
        self.structural_damping_ratio = zeta;
        self
    }

    /// Validate and resolve segments and interfaces.
    pub fn build(self) -> Result<DrillString> {
        let n = self.elements.len();
        if n == 0 {
            return Err(spec_err("elements", "a string needs at least one element"));
        }
        for (i, e) in self.elements.iter().enumerate() {
            e.check().map_err(|err| match err {
                PhysicsError::InvalidSpec { key, message } => spec_err(format!("elements[{i}].{key}"), message),
                other => other,
            })?;
        }
        if !(self.gravity.is_finite() && self.gravity >= 0.0) {
            return Err(spec_err("gravity", "must be finite and ≥ 0"));
        }
        if !(self.inclination.is_finite() && (0.0..std::f64::consts::FRAC_PI_2).contains(&self.inclination)) {
            return Err(spec_err(
                "inclination",
                format!("must be finite with 0 ≤ inclination < π/2 rad, got {}", self.inclination),
            ));
        }
        if !(self.structural_damping_ratio.is_finite() && self.structural_damping_ratio >= 0.0) {
            return Err(spec_err("structural_damping_ratio", "must be finite and ≥ 0"));
        }
        if let Some(w) = &self.well {
            if !(w.radius.is_finite() && w.radius > 0.0) {
                return Err(spec_err("well.diameter", "must be > 0"));
            }
            if !(w.contact.stiffness.is_finite() && w.contact.stiffness >= 0.0 && w.contact.damping >= 0.0) {
                return Err(spec_err("well.contact_stiffness", "stiffness and damping must be ≥ 0"));
            }
            let f = &w.contact.friction;
            if !(f.static_coefficient >= 0.0
                && f.kinetic_coefficient >= 0.0
                && f.breakaway_velocity > 0.0
                && f.viscous >= 0.0)
            {
                return Err(spec_err("well.friction", "coefficients must be ≥ 0 and breakaway_velocity > 0"));
            }
            for (i, e) in self.elements.iter().enumerate() {
                if e.contact_radius >= w.radius {
                    return Err(spec_err(
                        format!("elements[{i}].contact_diameter"),
                        format!(
                            "element diameter {} m does not fit the well diameter {} m",
                            2.0 * e.contact_radius,
                            2.0 * w.radius
                        ),
                    ));
                }
            }
        }
        if let Some(f) = &self.fluid {
            if !(f.density.is_finite() && f.density >= 0.0) {
                return Err(spec_err("fluid.density", "must be ≥ 0"));
            }
            if f.drag_reference_length.is_nan() || f.drag_reference_length <= 0.0 {
                return Err(spec_err("fluid.drag_reference_length", "must be > 0"));
            }
        }
        if matches!(self.bottom.torsion, TorsionBc::Speed { .. }) {
            return Err(spec_err("bottom.torsion", "a prescribed speed is only supported at the top"));
        }
        let g = self.gravity;
        let zeta = self.structural_damping_ratio;
        // cos 0 = 1 and sin 0 = 0 exactly: a vertical hole keeps the axial weight bit-identical
        let (sin_inc, cos_inc) = self.inclination.sin_cos();
        let mut depth = 0.0;
        let segments: Vec<Segment> = self
            .elements
            .iter()
            .map(|e| {
                let d = depth + 0.5 * e.length;
                depth += e.length;
                let buoy = self.fluid.as_ref().map_or(0.0, |f| f.buoyancy_force(e.displaced_volume, g));
                let net_weight = e.mass * g - buoy;
                Segment {
                    mass: e.mass,
                    transverse_inertia: e.transverse_inertia,
                    polar_inertia: e.polar_inertia,
                    half_length: 0.5 * e.length,
                    depth: d,
                    contact_radius: e.contact_radius,
                    outer_radius: e.outer_radius,
                    clearance: self.well.as_ref().map_or(f64::INFINITY, |w| w.radius - e.contact_radius),
                    net_weight,
                    axial_weight: net_weight * cos_inc,
                    lateral_weight: net_weight * sin_inc,
                    critical_lateral_damping: {
                        // Eq. 3.6's ζ is a fraction of C_c of the FSI repeating unit (length l_ref), so
                        // the damping per metre is ζ·C_c(l_ref)/l_ref for the element's section; an
                        // element of length l gets l times that. Taking C_c of the element itself
                        // (∝ 1/l) would make the damping per metre grow as 1/l² with mesh refinement.
                        let l_ref = match &self.fluid {
                            Some(f) if !f.damping_per_element => f.drag_reference_length,
                            _ => e.length,
                        };
                        let s = l_ref / e.length;
                        critical_damping(lateral_beam_stiffness(l_ref, e.compliance.bending * s), e.mass * s) / s
                    },
                    drag_scale: self.fluid.as_ref().map_or(0.0, |f| e.length / f.drag_reference_length),
                }
            })
            .collect();
        let damp = |k: f64, m: f64| 2.0 * zeta * (k * m).sqrt();
        let red = |a: f64, b: f64| a * b / (a + b);
        let mut interfaces = Vec::with_capacity(n + 1);
        // top boundary
        interfaces.push(boundary_interface(&self.top, &self.elements[0], &segments[0], None, Some(0), zeta)?);
        for i in 0..n - 1 {
            let (eu, el) = (&self.elements[i], &self.elements[i + 1]);
            let (su, sl) = (&segments[i], &segments[i + 1]);
            let k_axial = 2.0 / (eu.compliance.axial + el.compliance.axial);
            let k_shear = 2.0 / (eu.compliance.shear + el.compliance.shear);
            let k_bending = 2.0 / (eu.compliance.bending + el.compliance.bending);
            let k_torsion = 2.0 / (eu.compliance.torsional + el.compliance.torsional);
            let m = red(su.mass, sl.mass);
            let mut it = Interface {
                upper: Some(i),
                lower: Some(i + 1),
                b_up: su.half_length,
                a_lo: sl.half_length,
                k_axial,
                k_shear,
                k_bending,
                k_torsion,
                c_axial: damp(k_axial, m),
                c_shear: damp(k_shear, m),
                c_bending: damp(k_bending, red(su.transverse_inertia, sl.transverse_inertia)),
                c_torsion: damp(k_torsion, red(su.polar_inertia, sl.polar_inertia)),
                coupling: eu.coupling,
                drive_speed: 0.0,
            };
            if it.coupling.is_some() {
                it.k_torsion = it.linear_torsion_stiffness();
                it.c_torsion = damp(it.k_torsion, red(su.polar_inertia, sl.polar_inertia));
            }
            interfaces.push(it);
        }
        interfaces.push(boundary_interface(
            &self.bottom,
            &self.elements[n - 1],
            &segments[n - 1],
            Some(n - 1),
            None,
            zeta,
        )?);
        Ok(DrillString {
            elements: self.elements,
            segments,
            interfaces,
            well: self.well,
            fluid_cache: self.fluid.as_ref().map(FluidCache::new),
            fluid: self.fluid,
            gravity: g,
            inclination: self.inclination,
            structural_damping_ratio: zeta,
        })
    }
}

fn boundary_interface(
    bc: &EndBc,
    e: &Element,
    s: &Segment,
    upper: Option<usize>,
    lower: Option<usize>,
    zeta: f64,
) -> Result<Interface> {
    let end = if upper.is_none() { "top" } else { "bottom" };
    let damp = |k: f64, m: f64, c: Option<f64>| c.unwrap_or(2.0 * zeta * (k * m).sqrt());
    let chk = |key: &str, v: f64| -> Result<f64> {
        if v.is_finite() && v >= 0.0 {
            Ok(v)
        } else {
            Err(spec_err(format!("{end}.{key}"), format!("must be finite and ≥ 0, got {v}")))
        }
    };
    let (k_shear, c_shear) = match bc.lateral {
        LateralBc::Free => (0.0, 0.0),
        LateralBc::Pinned { stiffness, damping } => {
            let k = chk("lateral_stiffness", stiffness)?;
            (k, chk("lateral_damping", damp(k, s.mass, damping))?)
        }
    };
    let (k_axial, c_axial) = match bc.axial {
        AxialBc::Free => (0.0, 0.0),
        AxialBc::Spring { stiffness, damping } => {
            let k = chk("axial_stiffness", stiffness.unwrap_or(2.0 / e.compliance.axial))?;
            (k, chk("axial_damping", damp(k, s.mass, damping))?)
        }
    };
    let (k_torsion, c_torsion, drive_speed) = match bc.torsion {
        TorsionBc::Free => (0.0, 0.0, 0.0),
        TorsionBc::Spring { stiffness, damping } | TorsionBc::Speed { stiffness, damping, .. } => {
            let k = chk("torsion_stiffness", stiffness.unwrap_or(2.0 / e.compliance.torsional))?;
            let speed = if let TorsionBc::Speed { speed, .. } = bc.torsion { speed } else { 0.0 };
            if !speed.is_finite() {
                return Err(spec_err(format!("{end}.speed_rpm"), "must be finite"));
            }
            (k, chk("torsion_damping", damp(k, s.polar_inertia, damping))?, speed)
        }
    };
    Ok(Interface {
        upper,
        lower,
        b_up: if upper.is_some() { s.half_length } else { 0.0 },
        a_lo: if lower.is_some() { s.half_length } else { 0.0 },
        k_axial,
        k_shear,
        k_bending: 0.0,
        k_torsion,
        c_axial,
        c_shear,
        c_bending: 0.0,
        c_torsion,
        coupling: None,
        drive_speed,
    })
}

/// Kinematics of one side of an interface: end-point lateral position/velocity, axial, tilt, spin.
#[derive(Clone, Copy, Default)]
struct Side {
    x: f64,
    y: f64,
    z: f64,
    tx: f64,
    ty: f64,
    p: f64,
    vx: f64,
    vy: f64,
    vz: f64,
    wx: f64,
    wy: f64,
    wp: f64,
}

#[inline(always)]
fn side(q: &[f64], v: &[f64], i: usize, lever: f64) -> Side {
    let o = DOF_PER_SEGMENT * i;
    let q = &q[o..o + 6];
    let v = &v[o..o + 6];
    Side {
        x: q[0] + lever * q[3],
        y: q[1] + lever * q[4],
        z: q[2],
        tx: q[3],
        ty: q[4],
        p: q[5],
        vx: v[0] + lever * v[3],
        vy: v[1] + lever * v[4],
        vz: v[2],
        wx: v[3],
        wy: v[4],
        wp: v[5],
    }
}

/// Interface deformations and loads (upper receives +load, lower −load).
#[derive(Clone, Copy)]
struct Eval {
    /// Tilts (θx, θy) of the upper and lower side, for the tension (geometric) moments.
    tilt_up: (f64, f64),
    tilt_lo: (f64, f64),
    fx: f64,
    fy: f64,
    tension: f64,
    mx: f64,
    my: f64,
    torque: f64,
    energy: f64,
}

impl DrillString {
    /// Start a builder.
    pub fn builder() -> DrillStringBuilder {
        DrillStringBuilder::default()
    }
    /// Number of segments (= elements).
    pub fn n_segments(&self) -> usize {
        self.segments.len()
    }
    /// Number of interfaces (n + 1: index 0 is the top boundary, i the top of segment i, n the bottom boundary).
    pub fn n_interfaces(&self) -> usize {
        self.interfaces.len()
    }
    /// The elements, top to bottom.
    pub fn elements(&self) -> &[Element] {
        &self.elements
    }
    /// Resolved segments, top to bottom.
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }
    /// Resolved interfaces (index 0 = top boundary, n = bottom boundary).
    pub fn interfaces(&self) -> &[Interface] {
        &self.interfaces
    }
    /// Wellbore, if any.
    pub fn well(&self) -> Option<&Wellbore> {
        self.well.as_ref()
    }
    /// Fluid, if any.
    pub fn fluid(&self) -> Option<&FluidModel> {
        self.fluid.as_ref()
    }
    /// Gravity (m/s²).
    pub fn gravity(&self) -> f64 {
        self.gravity
    }
    /// Hole inclination from the vertical (rad); see [`DrillStringBuilder::inclination`].
    pub fn inclination(&self) -> f64 {
        self.inclination
    }
    /// Interface damping ratio ζ_s (dimensionless).
    pub fn structural_damping_ratio(&self) -> f64 {
        self.structural_damping_ratio
    }
    /// Total length (m).
    pub fn length(&self) -> f64 {
        self.elements.iter().map(|e| e.length).sum()
    }
    /// Total mass (kg).
    pub fn mass(&self) -> f64 {
        self.segments.iter().map(|s| s.mass).sum()
    }
    /// A zero state (reference configuration, at rest) of the right size.
    pub fn zero_state(&self) -> StringState {
        StringState::zeros(self.n_segments())
    }

    #[inline(always)]
    fn eval_interface(&self, it: &Interface, t: f64, q: &[f64], v: &[f64]) -> Eval {
        let up = match it.upper {
            Some(i) => side(q, v, i, it.b_up),
            None => Side { p: it.drive_speed * t, wp: it.drive_speed, ..Side::default() },
        };
        let lo = match it.lower {
            Some(i) => side(q, v, i, -it.a_lo),
            None => Side::default(),
        };
        let dx = lo.x - up.x;
        let dy = lo.y - up.y;
        let dvx = lo.vx - up.vx;
        let dvy = lo.vy - up.vy;
        let dtx = lo.tx - up.tx;
        let dty = lo.ty - up.ty;
        let dwx = lo.wx - up.wx;
        let dwy = lo.wy - up.wy;
        let dp = lo.p - up.p;
        let dwp = lo.wp - up.wp;
        // axial extension measured between the tilted end points: the half segments' vertical projections
        // shorten by (l/2)(1 − cos θ) ≈ (l/2)θ²/2, which gives the tension (geometric, P-delta) stiffness
        let (tu2, tl2) = (up.tx * up.tx + up.ty * up.ty, lo.tx * lo.tx + lo.ty * lo.ty);
        let mut dz = lo.z - up.z + 0.5 * (it.a_lo * tl2 + it.b_up * tu2);
        let mut dvz =
            lo.vz - up.vz + it.a_lo * (lo.tx * lo.wx + lo.ty * lo.wy) + it.b_up * (up.tx * up.wx + up.ty * up.wy);
        let fx = it.k_shear * dx + it.c_shear * dvx;
        let fy = it.k_shear * dy + it.c_shear * dvy;
        let mx = it.k_bending * dtx + it.c_bending * dwx;
        let my = it.k_bending * dty + it.c_bending * dwy;
        let mut energy = 0.5 * (it.k_shear * (dx * dx + dy * dy) + it.k_bending * (dtx * dtx + dty * dty));
        let (tension, torque) = match &it.coupling {
            None => {
                energy += 0.5 * (it.k_axial * dz * dz + it.k_torsion * dp * dp);
                (it.k_axial * dz + it.c_axial * dvz, it.k_torsion * dp + it.c_torsion * dwp)
            }
            Some(law) => {
                let s1 = law.shortening_slope(dp);
                dz += law.shortening(dp);
                dvz += s1 * dwp;
                let ten = it.k_axial * dz + it.c_axial * dvz;
                energy += 0.5 * it.k_axial * dz * dz + law.energy(dp);
                (ten, law.torque(dp) + ten * s1 + it.c_torsion * dwp)
            }
        };
        Eval { tilt_up: (up.tx, up.ty), tilt_lo: (lo.tx, lo.ty), fx, fy, tension, mx, my, torque, energy }
    }

    /// Accumulate all internal and environmental generalised forces (springs, dampers, boundaries, gravity,
    /// buoyancy, wall contact and friction, fluid damping and drag, optional gyroscopic moments) into `f`
    /// (6 per segment, not cleared first), for time `t` (s), positions `q` and velocities `v`.
    pub fn accumulate_forces(&self, t: f64, q: &[f64], v: &[f64], gyroscopic: bool, f: &mut [f64]) {
        self.accumulate_forces_step(t, q, v, gyroscopic, 0.0, f)
    }

    /// As [`DrillString::accumulate_forces`], with wall friction capped for step `h` (s)
    /// (see [`ContactParams::evaluate_implicit`]); `h = 0` gives the plain friction law. Used by the simulator.
    pub fn accumulate_forces_step(&self, t: f64, q: &[f64], v: &[f64], gyroscopic: bool, h: f64, f: &mut [f64]) {
        self.accumulate_forces_with(t, q, v, gyroscopic, h, None, f)
    }

    /// As [`DrillString::accumulate_forces_step`]; with `stick = Some(h_s)` the wall contact has a true
    /// stick state for a step of `h_s` s ([`ContactParams::evaluate_stick`]): each segment's fluid forces
    /// are then added before its contact, which sees every other force on the segment. `None` is
    /// `accumulate_forces_step` exactly (same operations in the same order).
    #[allow(clippy::too_many_arguments)]
    pub fn accumulate_forces_with(
        &self,
        t: f64,
        q: &[f64],
        v: &[f64],
        gyroscopic: bool,
        h: f64,
        stick: Option<f64>,
        f: &mut [f64],
    ) {
        for it in &self.interfaces {
            let e = self.eval_interface(it, t, q, v);
            if let Some(i) = it.upper {
                let o = DOF_PER_SEGMENT * i;
                f[o] += e.fx;
                f[o + 1] += e.fy;
                f[o + 2] += e.tension;
                f[o + 3] += it.b_up * (e.fx - e.tension * e.tilt_up.0) + e.mx;
                f[o + 4] += it.b_up * (e.fy - e.tension * e.tilt_up.1) + e.my;
                f[o + 5] += e.torque;
            }
            if let Some(i) = it.lower {
                let o = DOF_PER_SEGMENT * i;
                f[o] -= e.fx;
                f[o + 1] -= e.fy;
                f[o + 2] -= e.tension;
                f[o + 3] += it.a_lo * (e.fx - e.tension * e.tilt_lo.0) - e.mx;
                f[o + 4] += it.a_lo * (e.fy - e.tension * e.tilt_lo.1) - e.my;
                f[o + 5] -= e.torque;
            }
        }
        for (i, s) in self.segments.iter().enumerate() {
            let o = DOF_PER_SEGMENT * i;
            let (qs, vs) = (&q[o..o + 6], &v[o..o + 6]);
            let fs = &mut f[o..o + 6];
            fs[2] += s.axial_weight;
            if s.lateral_weight != 0.0 {
                // inclined hole: toward the low side (+x); skipped when vertical so the sums stay bit-identical
                fs[0] += s.lateral_weight;
            }
            if gyroscopic {
                let h = s.polar_inertia * vs[5];
                fs[3] -= h * vs[4];
                fs[4] += h * vs[3];
            }
            if let (Some(w), Some(h_s)) = (&self.well, stick) {
                let h_over_m = h * (1.0 / s.mass + s.contact_radius * s.contact_radius / s.polar_inertia);
                if let Some(fl) = &self.fluid_cache {
                    let e = (qs[0] * qs[0] + qs[1] * qs[1]).sqrt();
                    let d_min = (w.radius - s.outer_radius - e).max(0.0);
                    let cd = fl.damping_ratio(d_min) * s.critical_lateral_damping;
                    fs[0] -= cd * vs[0];
                    fs[1] -= cd * vs[1];
                    fs[2] -= fl.axial_drag_force(d_min) * s.drag_scale;
                }
                let step = StickStep {
                    h: h_s,
                    inv_mass: 1.0 / s.mass,
                    inv_polar_inertia: 1.0 / s.polar_inertia,
                    other: [fs[0], fs[1], fs[2], fs[5]],
                };
                let c = w.contact.evaluate_stick(
                    qs[0],
                    qs[1],
                    vs[0],
                    vs[1],
                    vs[2],
                    vs[5],
                    s.contact_radius,
                    s.clearance,
                    h_over_m,
                    &step,
                );
                fs[0] += c.fx;
                fs[1] += c.fy;
                fs[2] += c.fz;
                fs[5] += c.torque;
            } else if let Some(w) = &self.well {
                let h_over_m = h * (1.0 / s.mass + s.contact_radius * s.contact_radius / s.polar_inertia);
                let c = w.contact.evaluate_implicit(
                    qs[0],
                    qs[1],
                    vs[0],
                    vs[1],
                    vs[2],
                    vs[5],
                    s.contact_radius,
                    s.clearance,
                    h_over_m,
                );
                fs[0] += c.fx;
                fs[1] += c.fy;
                fs[2] += c.fz;
                fs[5] += c.torque;
                if let Some(fl) = &self.fluid_cache {
                    let e = (qs[0] * qs[0] + qs[1] * qs[1]).sqrt();
                    let d_min = (w.radius - s.outer_radius - e).max(0.0);
                    let cd = fl.damping_ratio(d_min) * s.critical_lateral_damping;
                    fs[0] -= cd * vs[0];
                    fs[1] -= cd * vs[1];
                    fs[2] -= fl.axial_drag_force(d_min) * s.drag_scale;
                }
            } else if let Some(fl) = &self.fluid_cache {
                // no wall: use the ratio at the largest DoE distance
                let cd = fl.damping_ratio(1.0) * s.critical_lateral_damping;
                fs[0] -= cd * vs[0];
                fs[1] -= cd * vs[1];
                fs[2] -= fl.axial_drag_force(1.0) * s.drag_scale;
            }
        }
    }

    /// Wall-contact force on segment `i` in `state` (zero without a wellbore or out of contact).
    pub fn contact_force(&self, state: &StringState, i: usize) -> ContactForce {
        let (Some(w), Some(s)) = (&self.well, self.segments.get(i)) else { return ContactForce::default() };
        let g = state.segment(i);
        w.contact.evaluate(g.q[0], g.q[1], g.v[0], g.v[1], g.v[2], g.v[5], s.contact_radius, s.clearance)
    }

    /// Internal loads carried by interface `i` (0 = top boundary, `n` = bottom boundary), including the damper part.
    pub fn interface_loads(&self, state: &StringState, i: usize) -> Result<InterfaceLoads> {
        let it = self.interfaces.get(i).ok_or(PhysicsError::OutOfRange {
            what: "interface",
            index: i,
            len: self.interfaces.len(),
        })?;
        let e = self.eval_interface(it, state.t, &state.q, &state.v);
        Ok(InterfaceLoads {
            shear_x: e.fx,
            shear_y: e.fy,
            axial: e.tension,
            bending_xz: e.mx,
            bending_yz: e.my,
            torque: e.torque,
        })
    }

    /// Mechanical energy of `state` (J), split in parts.
    pub fn energy(&self, state: &StringState) -> Energy {
        let (q, v) = (&state.q, &state.v);
        let mut en = Energy::default();
        for it in &self.interfaces {
            en.elastic += self.eval_interface(it, state.t, q, v).energy;
        }
        for (i, s) in self.segments.iter().enumerate() {
            let o = DOF_PER_SEGMENT * i;
            en.kinetic += 0.5
                * (s.mass * (v[o] * v[o] + v[o + 1] * v[o + 1] + v[o + 2] * v[o + 2])
                    + s.transverse_inertia * (v[o + 3] * v[o + 3] + v[o + 4] * v[o + 4])
                    + s.polar_inertia * v[o + 5] * v[o + 5]);
            en.gravity -= s.axial_weight * q[o + 2];
            if s.lateral_weight != 0.0 {
                en.gravity -= s.lateral_weight * q[o];
            }
            if self.well.is_some() {
                let pen = q[o].hypot(q[o + 1]) - s.clearance;
                if pen > 0.0 {
                    en.contact += 0.5 * self.well.as_ref().map_or(0.0, |w| w.contact.stiffness) * pen * pen;
                }
            }
        }
        en
    }
}

/// Mechanical energy split (J).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Energy {
    /// Kinetic energy (J).
    pub kinetic: f64,
    /// Elastic energy of interface and boundary springs (J).
    pub elastic: f64,
    /// Potential of net weight (gravity minus buoyancy, axial and lateral parts) relative to the reference
    /// configuration (J).
    pub gravity: f64,
    /// Elastic energy of wall-contact springs (J).
    pub contact: f64,
}

impl Energy {
    /// Sum of all parts (J).
    pub fn total(&self) -> f64 {
        self.kinetic + self.elastic + self.gravity + self.contact
    }
}
