//! Shared builders for the tests.

use crate::physics::*;

/// P5 steel: E 200 GPa, G 77 GPa, ρ 8000 kg/m³.
pub fn p5_steel() -> Material {
    Material { youngs_modulus: 200e9, shear_modulus: 77e9, density: 8000.0 }
}

/// A uniform 5-in pipe (r_o 0.0635, r_i 0.0540 m) of total `length` in `n` segments, top axially and
/// torsionally fixed (half-element springs), lateral pinned, bottom free, no gravity.
pub fn uniform_pipe(length: f64, n: usize) -> DrillString {
    let e = Element::tube(ElementKind::DrillPipe, length / n as f64, 0.0635, 0.054, p5_steel()).unwrap();
    DrillString::builder()
        .repeat(n, e)
        .top(EndBc::pinned_fixed())
        .bottom(EndBc::free())
        .gravity(0.0)
        .structural_damping(0.0)
        .build()
        .unwrap()
}

/// Upward zero crossings of a sampled signal (linear interpolation), times in s.
pub fn upward_crossings(t: &[f64], x: &[f64]) -> Vec<f64> {
    let mut out = Vec::new();
    for k in 1..x.len() {
        if x[k - 1] < 0.0 && x[k] >= 0.0 {
            let a = -x[k - 1] / (x[k] - x[k - 1]);
            out.push(t[k - 1] + a * (t[k] - t[k - 1]));
        }
    }
    out
}
