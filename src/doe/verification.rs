//! Verification of the response-surface fitter on the thesis's own data (issue #9 item 4): refitting
//! Table 3.2 with the terms of eq. 3.6 must give eq. 3.6 back, and the statistics of §3.2.1.3.

use super::surface::ResponseSurface;
use super::terms::{ModelSpec, Monomial};
use crate::physics::{EQ_3_6, TABLE_3_2};

fn refit() -> ResponseSurface {
    let names: Vec<String> = ["d_min", "tau", "kappa", "rho", "v"].iter().map(|s| s.to_string()).collect();
    let terms: Vec<Monomial> =
        ModelSpec::Terms(EQ_3_6.iter().map(|t| t.0.to_string()).collect()).terms(&names).expect("eq. 3.6 terms parse");
    let x: Vec<Vec<f64>> = TABLE_3_2.iter().map(|r| r[..5].to_vec()).collect();
    let y: Vec<f64> = TABLE_3_2.iter().map(|r| r[6]).collect();
    ResponseSurface::fit(&terms, &x, &y).expect("eq. 3.6 is estimable on Table 3.2")
}

/// Worst-case change of each coefficient when every response moves by up to `h`: h·Σ_i |(X⁺)_ji|,
/// the rows of the pseudo-inverse obtained by fitting unit responses.
fn rounding_bound(h: f64) -> Vec<f64> {
    let fit = refit();
    let x: Vec<Vec<f64>> = TABLE_3_2.iter().map(|r| r[..5].to_vec()).collect();
    let mut bound = vec![0.0; fit.terms.len()];
    for i in 0..x.len() {
        let mut e = vec![0.0; x.len()];
        e[i] = 1.0;
        let unit = ResponseSurface::fit(&fit.terms, &x, &e).expect("same design");
        for (b, c) in bound.iter_mut().zip(&unit.coefficients) {
            *b += h * c.abs();
        }
    }
    bound
}

/// Eq. 3.6 is the least-squares fit of Table 3.2: the refit reproduces every coefficient within 1 %,
/// except where the table's own rounding allows more. Table 3.2 prints ζ to two decimals, so each
/// response carries up to ±0.005 of rounding, and a coefficient can move by up to
/// 0.005·Σ|(X⁺)_ji| from that alone; the printed coefficients are themselves rounded to their last
/// digit. Only κ·ρ (printed 0.000089, two significant digits) needs that allowance: the refit gives
/// 0.0000875 (−1.7 %), inside its rounding bound (seeded perturbations of the table within ±0.005
/// spread it over 0.000081–0.000094). Every other coefficient is within 0.25 %.
#[test]
fn table_3_2_refit_recovers_eq_3_6() {
    let fit = refit();
    let bound = rounding_bound(0.005);
    let mut beyond_one_percent = Vec::new();
    for (((term, published), got), b) in EQ_3_6.iter().zip(&fit.coefficients).zip(&bound) {
        let rel = (got - published).abs() / published.abs();
        let last_digit = 0.5e-6; // half a unit of the printed sixth decimal
        assert!(
            rel < 0.01 || (got - published).abs() <= b + last_digit,
            "`{term}`: refit {got} vs published {published} ({:.2} %), rounding bound {b:e}",
            100.0 * rel
        );
        if rel >= 0.01 {
            beyond_one_percent.push(*term);
        }
    }
    assert_eq!(beyond_one_percent, vec!["x3*x4"], "only κ·ρ may need the rounding allowance");
    // the published equation is (to its printed digits) the least-squares solution: same SSE
    let x: Vec<Vec<f64>> = TABLE_3_2.iter().map(|r| r[..5].to_vec()).collect();
    let sse_published: f64 = x
        .iter()
        .zip(TABLE_3_2.iter())
        .map(|(r, row)| (row[6] - EQ_3_6.iter().zip(&fit.terms).map(|((_, b), t)| b * t.eval(r)).sum::<f64>()).powi(2))
        .sum();
    assert!((sse_published - fit.stats.sse) / fit.stats.sse < 1e-3, "{sse_published} vs {}", fit.stats.sse);
}

/// §3.2.1.3 reports R² = 0.97, adjusted R² = 0.94, predicted R² = 0.80. The refit gives R² = 0.9724
/// and predicted R² (PRESS) = 0.7999, both matching to two decimals, but adjusted R² = 0.9479, which
/// rounds to 0.95. The thesis's 0.94 is not consistent with its own equation and table: eq. 3.6 as
/// printed has the same R² = 0.9724 on Table 3.2, and 1 − (1 − R²)(n − 1)/(n − p) with n = 50 runs and
/// p = 24 coefficients gives 0.948; 0.94 would need 26–29 coefficients at that R², or R² ≤ 0.968.
/// We therefore check the adjusted R² against that formula and record 0.95, not the printed 0.94.
#[test]
fn table_3_2_refit_statistics_match_section_3_2_1_3() {
    let s = refit().stats;
    assert_eq!((s.n, s.p), (50, 24));
    let two = |v: f64| (v * 100.0).round() / 100.0;
    assert_eq!(two(s.r2), 0.97, "R² = {}", s.r2);
    let pred = s.pred_r2.expect("no run has leverage 1");
    assert_eq!(two(pred), 0.80, "predicted R² = {pred}");
    let adj = 1.0 - (1.0 - s.r2) * 49.0 / 26.0;
    assert!((s.adj_r2 - adj).abs() < 1e-12);
    assert_eq!(two(s.adj_r2), 0.95, "adjusted R² = {} (thesis prints 0.94, see the doc comment)", s.adj_r2);
}
