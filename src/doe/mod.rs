//! Design of experiments and response surfaces (domain code, no I/O).
//!
//! - [`Factor`]: a named factor with low/high levels; coded (−1…+1) ↔ natural units.
//! - [`DesignSpec`] → [`Design`]: full factorial, central composite (face-centred, rotatable,
//!   rotatable inscribed) with centre points, Box–Behnken, seeded Latin hypercube; points in coded units.
//! - [`Monomial`], [`ModelSpec`]: model terms, parsed from `"1"`, `"x1"`, `"x1^2"`, `"x1*x2"`,
//!   `"x1^2*x2"` (or with factor names); named orders linear/interaction/quadratic/cubic.
//! - [`ResponseSurface::fit`]: least squares by SVD of the column-scaled model matrix (not the normal
//!   equations), with standard errors, R², adjusted R², predicted R² (PRESS from the hat-matrix
//!   leverages), and an ANOVA of partial (adjusted) sums of squares per term with F and p-values
//!   (F distribution from `statrs`), plus lack of fit against pure error when points are replicated.
//! - [`optimise`]: the optimum (minimum or maximum) inside box bounds.
//!
//! # Example: fit a quadratic to a face-centred CCD and find its minimum
//!
//! ```
//! use drilltwin::doe::{CcdVariant, DesignSpec, Goal, ModelSpec, ResponseSurface, optimise};
//! # fn main() -> Result<(), drilltwin::doe::DoeError> {
//! let design = DesignSpec::CentralComposite { variant: CcdVariant::FaceCentred, centre_points: 5 }.generate(2, 0)?;
//! assert_eq!(design.len(), 13);
//! let y: Vec<f64> = design.points.iter().map(|x| 2.0 + (x[0] - 0.5).powi(2) + x[1] * x[1]).collect();
//! let terms = ModelSpec::default().terms(&["D1".into(), "D2".into()])?;
//! let fit = ResponseSurface::fit(&terms, &design.points, &y)?;
//! assert!((fit.stats.r2 - 1.0).abs() < 1e-12);
//! let best = optimise(&fit, &[(-1.0, 1.0), (-1.0, 1.0)], Goal::Minimize);
//! assert!((best.x[0] - 0.5).abs() < 1e-6 && best.x[1].abs() < 1e-6);
//! # Ok(()) }
//! ```

mod design;
mod error;
mod factor;
mod optimum;
mod plot;
mod surface;
mod terms;
#[cfg(test)]
mod verification;

pub use design::{
    CcdVariant, Design, DesignSpec, PointKind, box_behnken, central_composite, full_factorial, latin_hypercube,
    rotatable_alpha,
};
pub use error::DoeError;
pub use factor::{Factor, to_coded, to_natural};
pub use optimum::{Goal, Optimum, optimise};
pub use plot::{ContourPlot, LinePlot};
pub use surface::{AnovaRow, FitStats, ResponseSurface};
pub use terms::{ModelOrder, ModelSpec, Monomial, polynomial};
