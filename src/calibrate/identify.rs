//! Whether the recording determines each parameter: the local sensitivity of the fit at its
//! optimum.
//!
//! The residuals are in tolerance units, so the Gauss–Newton matrix F = SᵀS of their sensitivity
//! S = ∂r/∂u (central differences in unit coordinates) says how far a parameter can move before
//! the fit worsens by one tolerance: σ_u,j = √(F⁻¹)_jj, with every other parameter free to
//! compensate. That is the linearised form of a profile of the objective, and it tells the two
//! ways a parameter escapes a recording apart:
//!
//! - **flat:** the features barely depend on it (‖S_j‖ < 1: its whole range moves the fit by less
//!   than one tolerance);
//! - **correlated:** it matters, but only in a combination with others (|ρ_jk| > 0.95 in the
//!   correlation matrix of F⁻¹), as torsional stiffness and inertia do when only the oscillation
//!   frequency √(k/J) is recorded.
//!
//! A parameter is identified when its relative uncertainty σ_u,j · ∂ln x/∂u is at most the
//! configured bound; otherwise `calibrate` reports it as not identifiable instead of as a value.
//!
//! The linear estimate can be wrong where it matters most: along a near-symmetry of the model
//! (two friction levels the speeds see only as their difference) the true sensitivity is almost
//! nil and F is held up by the twin's step-to-step numerical noise in the features, which makes
//! the valley look steep. So each parameter the linear test passes is also checked along its
//! valley: moved by exactly the bound, the others following the linear compensation
//! Δu = F⁻¹e_j / (F⁻¹)_jj · Δu_j, the twin is run again. If the fit there worsens by less than
//! one squared tolerance on either side, the recording does not determine the parameter to the
//! bound (the profile minimum can only be lower still), and it is reported as not identifiable.

use nalgebra::{DMatrix, SymmetricEigen};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::FreeParameter;
use super::fit::{Evaluation, Objective, Phase, evaluate};

/// Largest |correlation| between two parameters before they count as one combination.
pub const MAX_CORRELATION: f64 = 0.95;
/// Finite-difference step in unit coordinates: small against the ranges, large against the
/// twin's step-to-step numerical noise in the features.
pub const STEP: f64 = 0.02;

/// Settings of the analysis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IdentifySettings {
    /// A parameter is identified when its relative uncertainty is at most this (–).
    pub max_relative_uncertainty: f64,
}

impl Default for IdentifySettings {
    fn default() -> Self {
        Self { max_relative_uncertainty: 0.10 }
    }
}

/// The verdict on one parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct ParameterVerdict {
    /// Uncertainty in the unit coordinate (–).
    pub std_unit: f64,
    /// Relative uncertainty of the value (–).
    pub relative_uncertainty: f64,
    /// Whether the recording determines it to `max_relative_uncertainty`.
    pub identifiable: bool,
    /// Why not, or how it is tied to others (empty when identified and uncorrelated).
    pub note: String,
}

/// The analysis: verdicts in parameter order, and the evaluations it made.
#[derive(Debug, Clone, PartialEq)]
pub struct Identifiability {
    /// One verdict per parameter.
    pub verdicts: Vec<ParameterVerdict>,
    /// Correlation matrix (row-major p × p).
    pub correlation: Vec<f64>,
    /// The finite-difference evaluations.
    pub evaluations: Vec<Evaluation>,
}

/// Analyses the fit at `best_u` (whose residuals are `best_residuals`); `searched` are the
/// evaluations of the search that found it (witnesses of how far the fit stays good).
pub fn identifiability(
    objective: &dyn Objective,
    parameters: &[FreeParameter],
    best_u: &[f64],
    best_residuals: &[f64],
    searched: &[Evaluation],
    settings: &IdentifySettings,
) -> Identifiability {
    let p = best_u.len();
    let m = best_residuals.len();
    // Two points per parameter; at a bound the step is one-sided from the optimum.
    let points: Vec<(usize, Vec<f64>, Vec<f64>)> = (0..p)
        .map(|j| {
            let (mut lo, mut hi) = (best_u.to_vec(), best_u.to_vec());
            lo[j] = (best_u[j] - STEP).max(0.0);
            hi[j] = (best_u[j] + STEP).min(1.0);
            (j, lo, hi)
        })
        .collect();
    let evals: Vec<(Evaluation, Evaluation)> = points
        .par_iter()
        .map(|(_, lo, hi)| {
            (evaluate(objective, lo, Phase::Sensitivity, None), evaluate(objective, hi, Phase::Sensitivity, None))
        })
        .collect();
    let mut s = DMatrix::<f64>::zeros(m, p);
    let mut failed = vec![None; p];
    for (j, (lo, hi)) in evals.iter().enumerate() {
        let du = hi.u[j] - lo.u[j];
        match (&lo.residuals, &hi.residuals) {
            (Some(a), Some(b)) if du > 0.0 => {
                for i in 0..m {
                    s[(i, j)] = (b[i] - a[i]) / du;
                }
            }
            _ => failed[j] = lo.error.clone().or_else(|| hi.error.clone()).or(Some("no step possible".into())),
        }
    }
    let f = s.transpose() * &s;
    // A tiny ridge keeps F invertible; a direction it alone holds up gets σ ≈ 1/√ridge, far above
    // any bound, which is the honest answer for a flat direction.
    let ridge = 1e-10 * (1.0 + f.diagonal().max());
    let eig = SymmetricEigen::new(f.clone() + DMatrix::identity(p, p) * ridge);
    let inv =
        &eig.eigenvectors * DMatrix::from_diagonal(&eig.eigenvalues.map(|l| 1.0 / l)) * eig.eigenvectors.transpose();
    let mut correlation = vec![0.0; p * p];
    for a in 0..p {
        for b in 0..p {
            correlation[a * p + b] = inv[(a, b)] / (inv[(a, a)] * inv[(b, b)]).sqrt();
        }
    }
    let mut verdicts: Vec<ParameterVerdict> = (0..p)
        .map(|j| {
            let std_unit = inv[(j, j)].sqrt();
            let relative_uncertainty = std_unit * parameters[j].relative_slope(best_u[j]);
            let column = s.column(j).norm();
            let partners: Vec<String> = (0..p)
                .filter(|&k| k != j && correlation[j * p + k].abs() > MAX_CORRELATION)
                .map(|k| format!("{} (ρ = {:+.3})", parameters[k].key, correlation[j * p + k]))
                .collect();
            let mut notes = Vec::new();
            if let Some(e) = &failed[j] {
                notes.push(format!("sensitivity not measured: {e}"));
            } else if column < 1.0 {
                notes.push(format!(
                    "flat: its whole range moves the fit by {column:.2} tolerance units (< 1); the recorded \
                     features do not depend on it"
                ));
            }
            if !partners.is_empty() {
                notes
                    .push(format!("correlated with {}: the features fix a combination, not each", partners.join(", ")));
            }
            let identifiable = failed[j].is_none()
                && column >= 1.0
                && relative_uncertainty.is_finite()
                && relative_uncertainty <= settings.max_relative_uncertainty;
            if !identifiable && notes.is_empty() {
                notes.push(format!(
                    "uncertain: ±{:.0} % moves the fit by one tolerance (bound {:.0} %)",
                    100.0 * relative_uncertainty,
                    100.0 * settings.max_relative_uncertainty
                ));
            }
            ParameterVerdict { std_unit, relative_uncertainty, identifiable, note: notes.join("; ") }
        })
        .collect();
    let best_cost: f64 = best_residuals.iter().map(|r| r * r).sum();
    let valley: Vec<(usize, Vec<Evaluation>)> = (0..p)
        .into_par_iter()
        .filter(|&j| verdicts[j].identifiable)
        .map(|j| {
            let du = settings.max_relative_uncertainty / parameters[j].relative_slope(best_u[j]);
            let points = [1.0, -1.0].into_iter().filter_map(|side: f64| {
                let u: Vec<f64> = (0..p).map(|k| best_u[k] + side * du * inv[(k, j)] / inv[(j, j)]).collect();
                // A side whose valley leaves the search box cannot be tested (and is not needed:
                // the bounds themselves limit the parameter there).
                u.iter().all(|v| (0.0..=1.0).contains(v)).then_some(u)
            });
            (j, points.map(|u| evaluate(objective, &u, Phase::Valley, None)).collect())
        })
        .collect();
    let mut evaluations: Vec<Evaluation> = evals.into_iter().flat_map(|(a, b)| [a, b]).collect();
    for (j, evals) in valley {
        let rises: Vec<f64> = evals.iter().filter(|e| e.error.is_none()).map(|e| e.cost - best_cost).collect();
        if let Some(&low) = rises.iter().min_by(|a, b| a.total_cmp(b))
            && low < 1.0
        {
            let v = &mut verdicts[j];
            v.identifiable = false;
            let shift = format!(
                "moved {:.0} % along its valley (the others compensating) the fit worsens by only {low:.2} \
                 squared tolerance units (< 1): the recordings do not determine it to the bound (the linear \
                 estimate ±{:.1} % is not borne out)",
                100.0 * settings.max_relative_uncertainty,
                100.0 * v.relative_uncertainty
            );
            v.note = if v.note.is_empty() { shift } else { format!("{}; {shift}", v.note) };
        }
        evaluations.extend(evals);
    }
    for (j, v) in verdicts.iter_mut().enumerate().filter(|(_, v)| v.identifiable) {
        let at_best = parameters[j].value(best_u[j]);
        let off = |e: &Evaluation| parameters[j].value(e.u[j]) / at_best - 1.0;
        let witness = searched
            .iter()
            .chain(&evaluations)
            .filter(|e| {
                e.error.is_none() && e.cost < best_cost + 1.0 && off(e).abs() > settings.max_relative_uncertainty
            })
            .max_by(|a, b| off(a).abs().total_cmp(&off(b).abs()));
        if let Some(e) = witness {
            v.identifiable = false;
            let seen = format!(
                "a point the search ran fits within {:.2} squared tolerance units of the optimum with it at {:.5e} \
                 ({:+.1} %): the recordings do not determine it to ±{:.0} % (the linear estimate ±{:.1} % is not \
                 borne out)",
                e.cost - best_cost,
                parameters[j].value(e.u[j]),
                100.0 * off(e),
                100.0 * settings.max_relative_uncertainty,
                100.0 * v.relative_uncertainty
            );
            v.note = if v.note.is_empty() { seen } else { format!("{}; {seen}", v.note) };
        }
    }
    Identifiability { verdicts, correlation, evaluations }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibrate::Scale;

    fn params(n: usize) -> Vec<FreeParameter> {
        (0..n).map(|i| FreeParameter { key: format!("p{i}"), min: 1.0, max: 10.0, scale: Scale::Log }).collect()
    }

    #[test]
    fn a_ratio_alone_leaves_both_parameters_correlated() {
        // Only u0 − u1 (a ratio on the log scale, like √(k/J)) is seen: ρ → +1, neither identified.
        let ratio = |u: &[f64]| -> Result<Vec<f64>, String> { Ok(vec![100.0 * (u[0] - u[1])]) };
        let r = identifiability(&ratio, &params(2), &[0.5, 0.5], &[0.0], &[], &IdentifySettings::default());
        assert!(r.verdicts.iter().all(|v| !v.identifiable), "{:?}", r.verdicts);
        assert!(r.verdicts[0].note.contains("correlated with p1"), "{}", r.verdicts[0].note);
        assert!(r.correlation[1] > 0.99);
    }

    #[test]
    fn a_valley_held_up_only_by_numerical_jitter_is_not_claimed() {
        // Only u0 − u1 is truly seen; a ±0.45-tolerance jitter in u0 + u1 (the twin's
        // step-to-step noise in a feature) lands on the finite-difference points and makes the
        // valley look steep: S = [[100, −100], [22.5, 22.5]], σ_u0 = √(0.5/1012.5 + 0.5/20000)
        // = 0.0228, relative 0.0228·ln 10 = 5.2 % < 10 %. Along the valley the fit never worsens
        // by more than 0.45² + the imperfect compensation's (100·0.0042)², < 1.
        let jitter = |u: &[f64]| -> Result<Vec<f64>, String> {
            Ok(vec![100.0 * (u[0] - u[1]), 0.45 * ((u[0] + u[1] - 1.0) * 1e3).tanh()])
        };
        let r = identifiability(&jitter, &params(2), &[0.5, 0.5], &[0.0, 0.0], &[], &IdentifySettings::default());
        for v in &r.verdicts {
            assert!((v.relative_uncertainty - 0.0228 * 10f64.ln()).abs() < 0.002, "{v:?}");
            assert!(!v.identifiable && v.note.contains("along its valley"), "{v:?}");
        }
        assert_eq!(r.evaluations.iter().filter(|e| e.phase == Phase::Valley).count(), 4);
    }

    #[test]
    fn a_searched_point_that_fits_as_well_far_off_is_a_witness() {
        let one = |u: &[f64]| -> Result<Vec<f64>, String> { Ok(vec![200.0 * (u[0] - 0.4)]) };
        let p = params(1);
        let near =
            Evaluation { phase: Phase::Design, start: None, u: vec![0.41], cost: 0.5, residuals: None, error: None };
        let r = identifiability(&one, &p, &[0.4], &[0.0], std::slice::from_ref(&near), &IdentifySettings::default());
        // 10^(0.01) − 1 = 2.3 % off: no witness against a 10 % bound.
        assert!(r.verdicts[0].identifiable, "{:?}", r.verdicts[0]);
        // u = 0.5 is 10^(0.1) − 1 = +25.9 % off and, as the search saw it, fits within 0.5.
        let far = Evaluation { u: vec![0.5], ..near.clone() };
        let r = identifiability(&one, &p, &[0.4], &[0.0], &[near, far], &IdentifySettings::default());
        let v = &r.verdicts[0];
        assert!(!v.identifiable && v.note.contains("(+25.9 %)"), "{v:?}");
    }

    #[test]
    fn a_parameter_the_features_ignore_is_flat() {
        let one = |u: &[f64]| -> Result<Vec<f64>, String> { Ok(vec![200.0 * (u[0] - 0.4), 0.1 * u[1]]) };
        let r = identifiability(&one, &params(2), &[0.4, 0.5], &[0.0, 0.05], &[], &IdentifySettings::default());
        assert!(r.verdicts[0].identifiable, "{:?}", r.verdicts[0]);
        // σ_u = 1/200, relative = σ_u · ln 10.
        assert!((r.verdicts[0].relative_uncertainty - 10f64.ln() / 200.0).abs() < 1e-6);
        assert!(!r.verdicts[1].identifiable && r.verdicts[1].note.starts_with("flat"), "{:?}", r.verdicts[1]);
    }
}
