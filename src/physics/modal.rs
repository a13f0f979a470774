//! Linearised mass and stiffness matrices and natural frequencies (verification and step selection).
//!
//! In the small-tilt formulation the spring network is linear and decoupled into families: axial (z),
//! torsional (φ) and two identical lateral planes (x, θx) and (y, θy). Contact, friction, fluid and the
//! gyroscopic coupling are not part of these matrices; the flexible coupling is linearised at zero twist.

use nalgebra::{DMatrix, DVector, SymmetricEigen};

use super::error::{PhysicsError, Result};
use super::state::{DOF_PER_SEGMENT, DOF_TILT_X, DOF_Z, StringState};
use super::string::DrillString;

/// A decoupled family of degrees of freedom.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Family {
    /// Axial displacements z (one per segment).
    Axial,
    /// Spin angles φ (one per segment).
    Torsional,
    /// Lateral plane x–z: `[x0, θx0, x1, θx1, …]` (the y–z plane is identical).
    Lateral,
}

fn add_outer(k: &mut DMatrix<f64>, stiffness: f64, g: &[(usize, f64)]) {
    for &(i, gi) in g {
        for &(j, gj) in g {
            k[(i, j)] += stiffness * gi * gj;
        }
    }
}

/// Diagonal mass (kg or kg·m²) and stiffness matrix (N/m, N·m/rad) of one family, about the unstressed
/// reference configuration (no tension stiffening).
pub fn mass_stiffness(string: &DrillString, family: Family) -> (DVector<f64>, DMatrix<f64>) {
    mass_stiffness_at(string, family, None)
}

/// As [`mass_stiffness`], linearised about `state` (normally [`static_equilibrium`]): for the lateral family the
/// interface tensions T of `state` add the geometric stiffness T·b on θ of the upper and T·a on θ of the lower side.
pub fn mass_stiffness_at(
    string: &DrillString,
    family: Family,
    state: Option<&StringState>,
) -> (DVector<f64>, DMatrix<f64>) {
    let n = string.n_segments();
    let per = if family == Family::Lateral { 2 } else { 1 };
    let mut m = DVector::zeros(per * n);
    let mut k = DMatrix::zeros(per * n, per * n);
    for (i, s) in string.segments.iter().enumerate() {
        match family {
            Family::Axial => m[i] = s.mass,
            Family::Torsional => m[i] = s.polar_inertia,
            Family::Lateral => {
                m[2 * i] = s.mass;
                m[2 * i + 1] = s.transverse_inertia;
            }
        }
    }
    for it in &string.interfaces {
        let mut g: Vec<(usize, f64)> = Vec::with_capacity(4);
        match family {
            Family::Axial | Family::Torsional => {
                if let Some(u) = it.upper {
                    g.push((u, -1.0));
                }
                if let Some(l) = it.lower {
                    g.push((l, 1.0));
                }
                let kk = if family == Family::Axial { it.k_axial } else { it.linear_torsion_stiffness() };
                add_outer(&mut k, kk, &g);
            }
            Family::Lateral => {
                if let Some(u) = it.upper {
                    g.push((2 * u, -1.0));
                    g.push((2 * u + 1, -it.b_up));
                }
                if let Some(l) = it.lower {
                    g.push((2 * l, 1.0));
                    g.push((2 * l + 1, -it.a_lo));
                }
                add_outer(&mut k, it.k_shear, &g);
                let mut gb = Vec::with_capacity(2);
                if let Some(u) = it.upper {
                    gb.push((2 * u + 1, -1.0));
                }
                if let Some(l) = it.lower {
                    gb.push((2 * l + 1, 1.0));
                }
                add_outer(&mut k, it.k_bending, &gb);
                if let Some(st) = state {
                    let zu = it.upper.map_or(0.0, |u| st.q[DOF_PER_SEGMENT * u + DOF_Z]);
                    let zl = it.lower.map_or(0.0, |l| st.q[DOF_PER_SEGMENT * l + DOF_Z]);
                    let t = it.k_axial * (zl - zu);
                    if let Some(u) = it.upper {
                        k[(2 * u + 1, 2 * u + 1)] += t * it.b_up;
                    }
                    if let Some(l) = it.lower {
                        k[(2 * l + 1, 2 * l + 1)] += t * it.a_lo;
                    }
                }
            }
        }
    }
    (m, k)
}

/// Natural frequencies (Hz, ascending) of `M ẍ + K x = 0` with diagonal `M`, from the eigenvalues of
/// the symmetric `M^-1/2 K M^-1/2` (nalgebra `SymmetricEigen`). Tiny negative eigenvalues (round-off of
/// rigid-body modes) are reported as 0.
pub fn frequencies_diag(m: &DVector<f64>, k: &DMatrix<f64>) -> Result<Vec<f64>> {
    if m.len() != k.nrows() || !k.is_square() {
        return Err(PhysicsError::Linalg("mass and stiffness sizes differ".into()));
    }
    if m.iter().any(|&x| !(x > 0.0 && x.is_finite())) {
        return Err(PhysicsError::Linalg("mass matrix must be positive".into()));
    }
    let s = m.map(|x| 1.0 / x.sqrt());
    let a = DMatrix::from_fn(k.nrows(), k.ncols(), |i, j| k[(i, j)] * s[i] * s[j]);
    let eig = SymmetricEigen::new(a);
    let mut f: Vec<f64> = eig.eigenvalues.iter().map(|&l| l.max(0.0).sqrt() / (2.0 * std::f64::consts::PI)).collect();
    f.sort_by(|a, b| a.total_cmp(b));
    Ok(f)
}

/// Natural frequencies (Hz, ascending) for a full symmetric positive-definite mass matrix `m`,
/// via Cholesky `M = L Lᵀ` and the eigenvalues of `L⁻¹ K L⁻ᵀ`.
pub fn frequencies(m: &DMatrix<f64>, k: &DMatrix<f64>) -> Result<Vec<f64>> {
    let chol = m.clone().cholesky().ok_or_else(|| PhysicsError::Linalg("mass matrix not positive definite".into()))?;
    let l = chol.l();
    let linv = l.clone().try_inverse().ok_or_else(|| PhysicsError::Linalg("singular Cholesky factor".into()))?;
    let a = &linv * k * linv.transpose();
    let a = (&a + a.transpose()) * 0.5;
    let mut f: Vec<f64> =
        SymmetricEigen::new(a).eigenvalues.iter().map(|&l| l.max(0.0).sqrt() / (2.0 * std::f64::consts::PI)).collect();
    f.sort_by(|a, b| a.total_cmp(b));
    Ok(f)
}

/// Natural frequencies (Hz, ascending) of one family of the string (unstressed reference).
pub fn natural_frequencies(string: &DrillString, family: Family) -> Result<Vec<f64>> {
    let (m, k) = mass_stiffness(string, family);
    frequencies_diag(&m, &k)
}

/// Natural frequencies (Hz, ascending) linearised about `state` (tension stiffening of the lateral family).
pub fn natural_frequencies_at(string: &DrillString, family: Family, state: &StringState) -> Result<Vec<f64>> {
    let (m, k) = mass_stiffness_at(string, family, Some(state));
    frequencies_diag(&m, &k)
}

fn gershgorin(m: &DVector<f64>, k: &DMatrix<f64>, extra_diag: impl Fn(usize) -> f64) -> f64 {
    let mut best: f64 = 0.0;
    for i in 0..k.nrows() {
        let mut row = extra_diag(i) / m[i];
        for j in 0..k.ncols() {
            row += k[(i, j)].abs() / (m[i] * m[j]).sqrt();
        }
        best = best.max(row);
    }
    best.sqrt()
}

/// Families up to this many DOF get the exact highest eigenvalue in [`omega_max_bound`]; larger ones the Gershgorin bound.
pub const EXACT_OMEGA_MAX_DOF: usize = 800;

/// Highest natural angular frequency ω_max (rad/s) over all families of the linearised string with the
/// wall-contact spring added on every segment's lateral DOF (as if every segment were in contact), 3 % margin:
/// exact (symmetric eigen-decomposition) for families of at most [`EXACT_OMEGA_MAX_DOF`] DOF, otherwise the
/// Gershgorin upper bound.
pub fn omega_max_bound(string: &DrillString) -> f64 {
    let kc = string.well.as_ref().map_or(0.0, |w| w.contact.stiffness);
    let mut w: f64 = 0.0;
    for fam in [Family::Axial, Family::Torsional, Family::Lateral] {
        let (m, mut k) = mass_stiffness(string, fam);
        let extra = |i: usize| if fam == Family::Lateral && i.is_multiple_of(2) { kc } else { 0.0 };
        if m.len() <= EXACT_OMEGA_MAX_DOF {
            for i in 0..m.len() {
                k[(i, i)] += extra(i);
            }
            let wf = frequencies_diag(&m, &k)
                .ok()
                .and_then(|f| f.last().copied())
                .map(|f| 2.0 * std::f64::consts::PI * f * 1.03);
            w = w.max(wf.unwrap_or_else(|| gershgorin(&m, &k, |_| 0.0)));
        } else {
            w = w.max(gershgorin(&m, &k, extra));
        }
    }
    w
}

/// Solve the linear static problem `K x = f` of one family (f in N or N·m, result in m or rad).
pub fn static_solve(string: &DrillString, family: Family, f: &DVector<f64>) -> Result<DVector<f64>> {
    let (_, k) = mass_stiffness(string, family);
    k.cholesky()
        .map(|c| c.solve(f))
        .ok_or_else(|| PhysicsError::Linalg(format!("{family:?} stiffness is singular (is the string restrained?)")))
}

/// Static equilibrium of the string under the axial part of its net weight (gravity − buoyancy, times cos of the
/// inclination, − axial drag at the centred position), at rest and centred: solves the axial family; lateral and
/// torsional DOF stay zero (in an inclined hole the lateral part still has to settle the string onto the low side).
pub fn static_equilibrium(string: &DrillString) -> Result<StringState> {
    let n = string.n_segments();
    let mut f = DVector::zeros(n);
    for (i, s) in string.segments.iter().enumerate() {
        let drag = match (string.fluid.as_ref(), string.well.as_ref()) {
            (Some(fl), Some(w)) => fl.axial_drag_force(w.radius - s.outer_radius) * s.drag_scale,
            (Some(fl), None) => fl.axial_drag_force(1.0) * s.drag_scale,
            _ => 0.0,
        };
        f[i] = s.axial_weight - drag;
    }
    let z = static_solve(string, Family::Axial, &f)?;
    let mut st = string.zero_state();
    for i in 0..n {
        st.q[DOF_PER_SEGMENT * i + DOF_Z] = z[i];
    }
    Ok(st)
}

/// Lateral static deflection of the x–z plane under lateral forces `fx` (N, one per segment centre):
/// returns `(x, θx)` per segment (m, rad).
pub fn lateral_static_deflection(string: &DrillString, fx: &[f64]) -> Result<Vec<(f64, f64)>> {
    let n = string.n_segments();
    let mut f = DVector::zeros(2 * n);
    for i in 0..n.min(fx.len()) {
        f[2 * i] = fx[i];
    }
    let x = static_solve(string, Family::Lateral, &f)?;
    Ok((0..n).map(|i| (x[2 * i], x[2 * i + 1])).collect())
}

/// Put the lateral solution into a state's x and θx (helper for tests and initial conditions).
pub fn set_lateral(state: &mut StringState, lateral: &[(f64, f64)]) {
    for (i, &(x, t)) in lateral.iter().enumerate() {
        state.q[DOF_PER_SEGMENT * i] = x;
        state.q[DOF_PER_SEGMENT * i + DOF_TILT_X] = t;
    }
}
