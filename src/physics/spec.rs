//! Serde types of TOML string definitions (`datasets/strings/*.toml`) and their validation.
//!
//! The types only derive `Deserialize` (with `deny_unknown_fields`); parsing is the caller's job.
//! [`StringSpec::check`] validates and names the offending key; [`StringSpec::build`] resolves a [`DrillString`].
//!
//! ```toml
//! name = "example"
//! [materials.steel]
//! youngs_modulus = 2.0e11
//! shear_modulus = 7.7e10
//! density = 7850.0
//! [well]
//! diameter = 0.2159
//! contact_stiffness = 1.0e6
//! [top]
//! lateral = "pinned"
//! axial = "fixed"
//! torsion = "speed"
//! speed_rpm = 60.0
//! [[elements]]
//! kind = "drill_pipe"
//! count = 10
//! length = 9.6
//! outer_diameter = 0.127
//! inner_diameter = 0.1086
//! material = "steel"
//! ```

use std::collections::BTreeMap;

use serde::Deserialize;

use super::compliance::{Compliances, FlexibleCouplingLaw};
use super::contact::{ContactParams, StribeckFriction};
use super::element::{Element, ElementKind};
use super::error::{PhysicsError, Result, spec_err};
use super::fluid::FluidModel;
use super::material::Material;
use super::string::{AxialBc, DrillString, EndBc, LateralBc, STANDARD_GRAVITY, TorsionBc, Wellbore};

/// A complete string definition.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StringSpec {
    /// Name of the string.
    pub name: String,
    /// Free-text description.
    #[serde(default)]
    pub description: Option<String>,
    /// Gravity (m/s²). Default 9.80665.
    #[serde(default)]
    pub gravity: Option<f64>,
    /// Interface damping ratio ζ_s (dimensionless). Default 0.02.
    #[serde(default)]
    pub structural_damping_ratio: Option<f64>,
    /// Inclination of a straight hole from the vertical (degrees, 0 ≤ inc < 90). Default 0 (vertical); see
    /// [`crate::physics::DrillStringBuilder::inclination`].
    #[serde(default)]
    pub inclination_deg: Option<f64>,
    /// Named materials referenced by elements.
    #[serde(default)]
    pub materials: BTreeMap<String, Material>,
    /// Wellbore; omit for no wall contact.
    #[serde(default)]
    pub well: Option<WellSpec>,
    /// Drilling fluid; omit for air.
    #[serde(default)]
    pub fluid: Option<FluidModel>,
    /// Top boundary conditions. Default free.
    #[serde(default)]
    pub top: EndSpec,
    /// Bottom boundary conditions. Default free.
    #[serde(default)]
    pub bottom: EndSpec,
    /// Elements top to bottom (each may repeat with `count`).
    pub elements: Vec<ElementSpec>,
    /// Stabilizers inserted into the element stack at given distances from the bit.
    #[serde(default)]
    pub stabilizers: Vec<StabilizerSpec>,
}

/// Wellbore definition.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WellSpec {
    /// Hole (or casing inner) diameter (m).
    pub diameter: f64,
    /// Radial contact stiffness (N/m).
    pub contact_stiffness: f64,
    /// Radial contact damping (N·s/m). Default 0.
    #[serde(default)]
    pub contact_damping: f64,
    /// Wall friction. Default μ_s 0.3, μ_k 0.25, v_brk 0.02 m/s.
    #[serde(default)]
    pub friction: Option<StribeckFriction>,
}

/// Lateral end condition kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum LateralKind {
    /// Free.
    #[default]
    Free,
    /// Pinned by a stiff spring (default 1e8 N/m).
    Pinned,
}

/// Axial end condition kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum AxialKind {
    /// Free.
    #[default]
    Free,
    /// Spring to the ground (default stiffness 2/C_a of the end element).
    Fixed,
}

/// Torsional end condition kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum TorsionKind {
    /// Free.
    #[default]
    Free,
    /// Spring to the ground.
    Fixed,
    /// Spring to a driver turning at `speed_rpm` (top only).
    Speed,
}

/// Boundary conditions at one end.
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct EndSpec {
    /// Lateral kind.
    #[serde(default)]
    pub lateral: LateralKind,
    /// Lateral spring stiffness (N/m). Default 1e8.
    #[serde(default)]
    pub lateral_stiffness: Option<f64>,
    /// Lateral damping (N·s/m). Default 2ζ_s√(k m).
    #[serde(default)]
    pub lateral_damping: Option<f64>,
    /// Axial kind.
    #[serde(default)]
    pub axial: AxialKind,
    /// Axial stiffness (N/m).
    #[serde(default)]
    pub axial_stiffness: Option<f64>,
    /// Axial damping (N·s/m).
    #[serde(default)]
    pub axial_damping: Option<f64>,
    /// Torsion kind.
    #[serde(default)]
    pub torsion: TorsionKind,
    /// Driver speed (rpm) for `torsion = "speed"`.
    #[serde(default)]
    pub speed_rpm: Option<f64>,
    /// Torsional stiffness (N·m/rad).
    #[serde(default)]
    pub torsion_stiffness: Option<f64>,
    /// Torsional damping (N·m·s/rad).
    #[serde(default)]
    pub torsion_damping: Option<f64>,
}

/// One element line (repeated `count` times).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ElementSpec {
    /// Element kind (`drill_pipe`, `tool_joint`, `drill_collar`, `stabilizer`, `lower_bha`, `bit`, `flexible_coupling`, `top_drive`).
    pub kind: ElementKind,
    /// Repetitions. Default 1.
    #[serde(default)]
    pub count: Option<usize>,
    /// Length (m).
    pub length: f64,
    /// Body outer diameter (m).
    pub outer_diameter: f64,
    /// Bore diameter (m). Default 0 (solid).
    #[serde(default)]
    pub inner_diameter: f64,
    /// Diameter touching the wall (tool joint, blades) (m). Default `outer_diameter`.
    #[serde(default)]
    pub contact_diameter: Option<f64>,
    /// Name of a material of `[materials]`.
    pub material: String,
    /// Mass override (kg); inertias scale with it.
    #[serde(default)]
    pub mass: Option<f64>,
    /// Polar inertia override (kg·m²).
    #[serde(default)]
    pub polar_inertia: Option<f64>,
    /// Transverse inertia override (kg·m²).
    #[serde(default)]
    pub transverse_inertia: Option<f64>,
    /// Given compliances (e.g. FE-derived, Table 5.1) replacing eq. 2.1–2.4.
    #[serde(default)]
    pub compliance: Option<Compliances>,
    /// Flexible-coupling law (only for `flexible_coupling`; default law if omitted).
    #[serde(default)]
    pub coupling: Option<FlexibleCouplingLaw>,
}

/// A stabilizer inserted at the element boundary nearest `distance_from_bit` (measured from the bottom of the
/// lowest element to the stabilizer's bottom, in the stack including stabilizers already inserted, in
/// ascending order of distance).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StabilizerSpec {
    /// Distance from the bit (m), e.g. the thesis' D1 = 61.4 m, D2 = 23.32 m.
    pub distance_from_bit: f64,
    /// The stabilizer element (its `count` must be 1 or omitted).
    #[serde(flatten)]
    pub element: StabilizerElement,
}

/// Element data of a stabilizer (same fields as [`ElementSpec`] minus `kind` and `count`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct StabilizerElement {
    /// Length (m).
    pub length: f64,
    /// Body outer diameter (m).
    pub outer_diameter: f64,
    /// Bore diameter (m).
    #[serde(default)]
    pub inner_diameter: f64,
    /// Blade diameter (m).
    #[serde(default)]
    pub contact_diameter: Option<f64>,
    /// Material name.
    pub material: String,
    /// Mass override (kg).
    #[serde(default)]
    pub mass: Option<f64>,
    /// Given compliances.
    #[serde(default)]
    pub compliance: Option<Compliances>,
}

fn rename(err: PhysicsError, prefix: &str) -> PhysicsError {
    match err {
        PhysicsError::InvalidSpec { key, message } => spec_err(format!("{prefix}.{key}"), message),
        other => other,
    }
}

fn positive(key: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 { Ok(()) } else { Err(spec_err(key, format!("must be finite and > 0, got {v}"))) }
}

impl ElementSpec {
    fn to_element(&self, materials: &BTreeMap<String, Material>, key: &str) -> Result<Element> {
        let mat = materials.get(&self.material).ok_or_else(|| {
            spec_err(
                format!("{key}.material"),
                format!("unknown material `{}` (define it under [materials])", self.material),
            )
        })?;
        positive(&format!("{key}.length"), self.length)?;
        positive(&format!("{key}.outer_diameter"), self.outer_diameter)?;
        if !(self.inner_diameter >= 0.0 && self.inner_diameter < self.outer_diameter) {
            return Err(spec_err(
                format!("{key}.inner_diameter"),
                format!(
                    "must satisfy 0 ≤ inner_diameter < outer_diameter, got {} ≥ {}",
                    self.inner_diameter, self.outer_diameter
                ),
            ));
        }
        let mut e = Element::tube(self.kind, self.length, 0.5 * self.outer_diameter, 0.5 * self.inner_diameter, *mat)
            .map_err(|e| rename(e, key))?;
        if let Some(d) = self.contact_diameter {
            positive(&format!("{key}.contact_diameter"), d)?;
            e = e.with_contact_radius(0.5 * d);
        }
        if let Some(m) = self.mass {
            positive(&format!("{key}.mass"), m)?;
            e = e.with_mass(m);
        }
        if let Some(j) = self.polar_inertia {
            positive(&format!("{key}.polar_inertia"), j)?;
            e.polar_inertia = j;
        }
        if let Some(j) = self.transverse_inertia {
            positive(&format!("{key}.transverse_inertia"), j)?;
            e.transverse_inertia = j;
        }
        if let Some(c) = self.compliance {
            for (k, v) in [("axial", c.axial), ("shear", c.shear), ("bending", c.bending), ("torsional", c.torsional)] {
                positive(&format!("{key}.compliance.{k}"), v)?;
            }
            e = e.with_compliance(c);
        }
        if let Some(law) = self.coupling {
            if self.kind != ElementKind::FlexibleCoupling {
                return Err(spec_err(format!("{key}.coupling"), "only allowed for kind = \"flexible_coupling\""));
            }
            positive(&format!("{key}.coupling.max_twist"), law.max_twist)?;
            e = e.with_coupling(law);
        }
        e.check().map_err(|e| rename(e, key))?;
        Ok(e)
    }
}

impl EndSpec {
    fn to_bc(&self, key: &str) -> Result<EndBc> {
        let opt = |k: &str, v: Option<f64>| -> Result<()> {
            match v {
                Some(x) if !(x.is_finite() && x >= 0.0) => {
                    Err(spec_err(format!("{key}.{k}"), format!("must be finite and ≥ 0, got {x}")))
                }
                _ => Ok(()),
            }
        };
        opt("lateral_stiffness", self.lateral_stiffness)?;
        opt("lateral_damping", self.lateral_damping)?;
        opt("axial_stiffness", self.axial_stiffness)?;
        opt("axial_damping", self.axial_damping)?;
        opt("torsion_stiffness", self.torsion_stiffness)?;
        opt("torsion_damping", self.torsion_damping)?;
        let lateral = match self.lateral {
            LateralKind::Free => LateralBc::Free,
            LateralKind::Pinned => {
                LateralBc::Pinned { stiffness: self.lateral_stiffness.unwrap_or(1e8), damping: self.lateral_damping }
            }
        };
        let axial = match self.axial {
            AxialKind::Free => AxialBc::Free,
            AxialKind::Fixed => AxialBc::Spring { stiffness: self.axial_stiffness, damping: self.axial_damping },
        };
        let torsion = match self.torsion {
            TorsionKind::Free => TorsionBc::Free,
            TorsionKind::Fixed => {
                TorsionBc::Spring { stiffness: self.torsion_stiffness, damping: self.torsion_damping }
            }
            TorsionKind::Speed => {
                let rpm = self
                    .speed_rpm
                    .ok_or_else(|| spec_err(format!("{key}.speed_rpm"), "required when torsion = \"speed\""))?;
                if !rpm.is_finite() {
                    return Err(spec_err(format!("{key}.speed_rpm"), "must be finite"));
                }
                TorsionBc::Speed {
                    speed: rpm * std::f64::consts::PI / 30.0,
                    stiffness: self.torsion_stiffness,
                    damping: self.torsion_damping,
                }
            }
        };
        if self.torsion != TorsionKind::Speed && self.speed_rpm.is_some() {
            return Err(spec_err(format!("{key}.speed_rpm"), "only meaningful with torsion = \"speed\""));
        }
        Ok(EndBc { lateral, axial, torsion })
    }
}

impl StringSpec {
    /// Resolve the element stack (repetitions expanded, stabilizers inserted), top to bottom.
    pub fn elements(&self) -> Result<Vec<Element>> {
        if self.elements.is_empty() {
            return Err(spec_err("elements", "at least one element is required"));
        }
        let mut out = Vec::new();
        for (i, es) in self.elements.iter().enumerate() {
            let key = format!("elements[{i}]");
            let count = es.count.unwrap_or(1);
            if count == 0 {
                return Err(spec_err(format!("{key}.count"), "must be ≥ 1"));
            }
            let e = es.to_element(&self.materials, &key)?;
            out.extend(std::iter::repeat_n(e, count));
        }
        let mut order: Vec<usize> = (0..self.stabilizers.len()).collect();
        order.sort_by(|&a, &b| self.stabilizers[a].distance_from_bit.total_cmp(&self.stabilizers[b].distance_from_bit));
        for k in order {
            let s = &self.stabilizers[k];
            let key = format!("stabilizers[{k}]");
            let total: f64 = out.iter().map(|e| e.length).sum();
            if !(s.distance_from_bit.is_finite() && s.distance_from_bit >= 0.0 && s.distance_from_bit <= total) {
                return Err(spec_err(
                    format!("{key}.distance_from_bit"),
                    format!("must lie within the string (0..={total} m)"),
                ));
            }
            let es = ElementSpec {
                kind: ElementKind::Stabilizer,
                count: None,
                length: s.element.length,
                outer_diameter: s.element.outer_diameter,
                inner_diameter: s.element.inner_diameter,
                contact_diameter: s.element.contact_diameter,
                material: s.element.material.clone(),
                mass: s.element.mass,
                polar_inertia: None,
                transverse_inertia: None,
                compliance: s.element.compliance,
                coupling: None,
            };
            let e = es.to_element(&self.materials, &key)?;
            // boundary j sits above element j; its distance from the bit is the length of elements j..
            let mut best = (f64::INFINITY, out.len());
            let mut below = 0.0;
            for j in (0..=out.len()).rev() {
                if j < out.len() {
                    below += out[j].length;
                }
                let d = (below - s.distance_from_bit).abs();
                if d < best.0 {
                    best = (d, j);
                }
            }
            out.insert(best.1, e);
        }
        Ok(out)
    }

    /// Validate the whole spec; the error names the offending key (e.g. `elements[2].inner_diameter`).
    pub fn check(&self) -> Result<()> {
        self.build().map(|_| ())
    }

    /// Build the [`DrillString`].
    pub fn build(&self) -> Result<DrillString> {
        if self.name.trim().is_empty() {
            return Err(spec_err("name", "must not be empty"));
        }
        let elements = self.elements()?;
        let mut b = DrillString::builder()
            .top(self.top.to_bc("top")?)
            .bottom(self.bottom.to_bc("bottom")?)
            .gravity(self.gravity.unwrap_or(STANDARD_GRAVITY))
            .structural_damping(self.structural_damping_ratio.unwrap_or(0.02));
        if let Some(g) = self.gravity.filter(|g| !(g.is_finite() && *g >= 0.0)) {
            return Err(spec_err("gravity", format!("must be finite and ≥ 0, got {g}")));
        }
        if let Some(inc) = self.inclination_deg {
            if !(inc.is_finite() && (0.0..90.0).contains(&inc)) {
                return Err(spec_err(
                    "inclination_deg",
                    format!("must be finite with 0 ≤ inclination_deg < 90 (degrees from vertical), got {inc}"),
                ));
            }
            b = b.inclination(inc.to_radians());
        }
        for e in elements {
            b = b.element(e);
        }
        if let Some(w) = &self.well {
            positive("well.diameter", w.diameter)?;
            positive("well.contact_stiffness", w.contact_stiffness)?;
            if !(w.contact_damping.is_finite() && w.contact_damping >= 0.0) {
                return Err(spec_err("well.contact_damping", "must be ≥ 0"));
            }
            let friction = w.friction.unwrap_or_default();
            if friction.static_coefficient.is_nan() || friction.static_coefficient < 0.0 {
                return Err(spec_err("well.friction.static_coefficient", "must be ≥ 0"));
            }
            if friction.kinetic_coefficient.is_nan() || friction.kinetic_coefficient < 0.0 {
                return Err(spec_err("well.friction.kinetic_coefficient", "must be ≥ 0"));
            }
            positive("well.friction.breakaway_velocity", friction.breakaway_velocity)?;
            b = b.well(Wellbore {
                radius: 0.5 * w.diameter,
                contact: ContactParams { stiffness: w.contact_stiffness, damping: w.contact_damping, friction },
            });
        }
        if let Some(f) = &self.fluid {
            if !(f.density.is_finite() && f.density > 0.0) {
                return Err(spec_err("fluid.density", "must be > 0"));
            }
            for (k, v) in [
                ("fluid.yield_stress", f.yield_stress),
                ("fluid.consistency", f.consistency),
                ("fluid.constant_damping_ratio", f.constant_damping_ratio),
            ] {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(spec_err(k, "must be finite and ≥ 0"));
                }
            }
            b = b.fluid(*f);
        }
        b.build()
    }
}

impl DrillString {
    /// Build a string from a spec (see [`StringSpec::build`]).
    pub fn from_spec(spec: &StringSpec) -> Result<DrillString> {
        spec.build()
    }
}
