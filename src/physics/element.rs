//! Lumped elements: one rigid segment of the string with its mass properties and compliances.

use serde::Deserialize;

use super::compliance::{Compliances, FlexibleCouplingLaw, Section};
use super::error::{Result, spec_err};
use super::material::Material;

/// What an element represents. The kind selects no physics by itself except
/// [`ElementKind::FlexibleCoupling`], whose lower interface uses the eq. 6.5–6.6 law.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ElementKind {
    /// Drill-pipe body (or a pipe repeating unit including its connection).
    DrillPipe,
    /// Threaded element / tool joint.
    ToolJoint,
    /// Drill collar (or one of the lumped parts of a collar).
    DrillCollar,
    /// Stabilizer: contacts the wall with its blade diameter.
    Stabilizer,
    /// Lower BHA part (core barrel, motor, MWD …).
    LowerBha,
    /// Bit (lowest element).
    Bit,
    /// Flexible coupling of the lab rig; the interface below it uses [`FlexibleCouplingLaw`].
    FlexibleCoupling,
    /// Top drive / rotary table / motor rotor lumped as the top element.
    TopDrive,
}

/// One lumped element (rigid segment). Build with [`Element::tube`] and refine with the `with_*` methods.
#[derive(Debug, Clone, PartialEq)]
pub struct Element {
    /// Kind of element.
    pub kind: ElementKind,
    /// Length l (m).
    pub length: f64,
    /// Outer radius of the body (m).
    pub outer_radius: f64,
    /// Inner (bore) radius (m).
    pub inner_radius: f64,
    /// Radius at which the element touches the wall (tool-joint or blade radius) (m).
    pub contact_radius: f64,
    /// Material.
    pub material: Material,
    /// Mass m (kg).
    pub mass: f64,
    /// Transverse moment of inertia about the centre of mass, I_t (kg·m²).
    pub transverse_inertia: f64,
    /// Polar moment of inertia about the string axis, J_p (kg·m²).
    pub polar_inertia: f64,
    /// Displaced volume for buoyancy, V (m³).
    pub displaced_volume: f64,
    /// Element compliances (geometric eq. 2.1–2.4 or given, e.g. FE-derived Table 5.1).
    pub compliance: Compliances,
    /// Flexible-coupling law of the interface below this element, if any.
    pub coupling: Option<FlexibleCouplingLaw>,
}

impl Element {
    /// A uniform hollow cylinder of `length` (m), outer and inner radii (m) and material:
    /// mass ρAl, J_p = m(r_o²+r_i²)/2, I_t = m(3(r_o²+r_i²)+l²)/12, compliances from eq. 2.1–2.4,
    /// contact radius = outer radius.
    pub fn tube(
        kind: ElementKind,
        length: f64,
        outer_radius: f64,
        inner_radius: f64,
        material: Material,
    ) -> Result<Self> {
        if !(length.is_finite() && length > 0.0) {
            return Err(spec_err("length", format!("must be > 0 m, got {length}")));
        }
        if !(outer_radius.is_finite() && outer_radius > 0.0) {
            return Err(spec_err("outer_diameter", format!("must be > 0 m, got {}", 2.0 * outer_radius)));
        }
        if !(inner_radius.is_finite() && inner_radius >= 0.0 && inner_radius < outer_radius) {
            return Err(spec_err(
                "inner_diameter",
                format!("must satisfy 0 ≤ ID < OD, got ID {} m, OD {} m", 2.0 * inner_radius, 2.0 * outer_radius),
            ));
        }
        for (k, v) in [
            ("youngs_modulus", material.youngs_modulus),
            ("shear_modulus", material.shear_modulus),
            ("density", material.density),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(spec_err(format!("material.{k}"), format!("must be > 0, got {v}")));
            }
        }
        let s = Section::hollow_circle(outer_radius, inner_radius);
        let mass = material.density * s.area * length;
        let r2 = outer_radius * outer_radius + inner_radius * inner_radius;
        Ok(Self {
            kind,
            length,
            outer_radius,
            inner_radius,
            contact_radius: outer_radius,
            material,
            mass,
            transverse_inertia: mass * (3.0 * r2 + length * length) / 12.0,
            polar_inertia: 0.5 * mass * r2,
            displaced_volume: s.area * length,
            compliance: Compliances::from_geometry(length, outer_radius, inner_radius, &material),
            coupling: if kind == ElementKind::FlexibleCoupling { Some(FlexibleCouplingLaw::default()) } else { None },
        })
    }

    /// Override the compliances (e.g. FE-derived values of Table 5.1).
    pub fn with_compliance(mut self, c: Compliances) -> Self {
        self.compliance = c;
        self
    }

    /// Override the contact radius (m), e.g. tool-joint or stabilizer-blade radius.
    pub fn with_contact_radius(mut self, r: f64) -> Self {
        self.contact_radius = r;
        self
    }

    /// Override the mass (kg); inertias are scaled by the same factor, displaced volume kept.
    pub fn with_mass(mut self, mass: f64) -> Self {
        let f = mass / self.mass;
        self.mass = mass;
        self.transverse_inertia *= f;
        self.polar_inertia *= f;
        self
    }

    /// Override both inertias: polar J_p and transverse I_t (kg·m²).
    pub fn with_inertia(mut self, polar: f64, transverse: f64) -> Self {
        self.polar_inertia = polar;
        self.transverse_inertia = transverse;
        self
    }

    /// Set the flexible-coupling law of the interface below this element.
    pub fn with_coupling(mut self, law: FlexibleCouplingLaw) -> Self {
        self.coupling = Some(law);
        self
    }

    /// Validate the physical fields; the error names the field.
    pub fn check(&self) -> Result<()> {
        let pos = |k: &str, v: f64| {
            if v.is_finite() && v > 0.0 { Ok(()) } else { Err(spec_err(k, format!("must be finite and > 0, got {v}"))) }
        };
        pos("length", self.length)?;
        pos("mass", self.mass)?;
        pos("polar_inertia", self.polar_inertia)?;
        pos("transverse_inertia", self.transverse_inertia)?;
        pos("contact_diameter", self.contact_radius)?;
        pos("compliance.axial", self.compliance.axial)?;
        pos("compliance.shear", self.compliance.shear)?;
        pos("compliance.bending", self.compliance.bending)?;
        pos("compliance.torsional", self.compliance.torsional)?;
        if !(self.displaced_volume.is_finite() && self.displaced_volume >= 0.0) {
            return Err(spec_err("displaced_volume", "must be ≥ 0"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn tube_mass_properties() {
        let e = Element::tube(ElementKind::DrillPipe, 10.0, 0.0635, 0.054, Material::steel()).unwrap();
        let a = std::f64::consts::PI * (0.0635f64.powi(2) - 0.054f64.powi(2));
        assert_relative_eq!(e.mass, 7850.0 * a * 10.0, max_relative = 1e-12);
        assert!(e.transverse_inertia > e.mass * 100.0 / 12.0);
        assert!(e.check().is_ok());
    }

    #[test]
    fn id_not_below_od_is_rejected_naming_the_key() {
        let err = Element::tube(ElementKind::DrillPipe, 1.0, 0.05, 0.05, Material::steel()).unwrap_err();
        assert!(err.to_string().contains("inner_diameter"), "{err}");
        let err = Element::tube(ElementKind::DrillPipe, -1.0, 0.05, 0.01, Material::steel()).unwrap_err();
        assert!(err.to_string().contains("length"), "{err}");
    }
}
