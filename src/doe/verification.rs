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

/// Table 5.2 of the thesis (stabilizer DoE on the field string): D1, D2 (m) and the maximum collar
/// fatigue damage (per load block), as printed. Runs 2, 5, 8, 10, 11 are the centre point.
const TABLE_5_2: [[f64; 3]; 13] = [
    [61.4, 32.44, 4.31e-8],
    [52.08, 23.32, 3.20e-8],
    [61.40, 23.32, 1.40e-8],
    [42.76, 32.44, 2.67e-8],
    [52.08, 23.32, 3.20e-8],
    [42.76, 23.32, 2.24e-8],
    [52.08, 32.44, 2.69e-8],
    [52.08, 23.32, 3.20e-8],
    [61.40, 13.80, 3.03e-8],
    [52.08, 23.32, 3.20e-8],
    [52.08, 23.32, 3.20e-8],
    [52.08, 13.80, 2.96e-8],
    [42.76, 13.80, 2.76e-8],
];

/// What the thesis's §5.5 result rests on. Fig. 5.16 and the text put the minimum damage at
/// D1 = 61.4 m, D2 = 23.12 m (Table 5.2's run 3 is at 23.32 m) and the maximum at D1 = 61.4 m,
/// D2 = 32.44 m, "200 % of the minimum". Those are the table's own best and worst runs (ratio
/// 4.31/1.40 = 3.08, i.e. +208 %). A quadratic response surface cannot carry them: refitted in
/// D1, D2 (raw damage or log10), it explains about a third of the variance and predicts worse than
/// the mean (predicted R² < 0), because run 3 is a lone dip between the 3.0–4.3e-8 runs beside
/// it; its minimum lands on the opposite D1 edge (D1 = 42.76 m, raw and log10). So the thesis's optimum is a best run,
/// not a fitted surface, and the drilltwin study (docs/studies.md) is compared with it as such.
#[test]
fn table_5_2_best_run_is_the_thesis_optimum_and_no_quadratic_fits_it() {
    use super::optimum::{Goal, optimise};
    let by = |f: fn(f64, f64) -> bool| {
        TABLE_5_2.iter().copied().fold(TABLE_5_2[0], |best, r| if f(r[2], best[2]) { r } else { best })
    };
    let (best, worst) = (by(|a, b| a < b), by(|a, b| a > b));
    assert_eq!((best[0], best[1]), (61.4, 23.32));
    assert_eq!((worst[0], worst[1]), (61.4, 32.44));
    assert!((worst[2] / best[2] - 3.08).abs() < 0.005, "ratio {}", worst[2] / best[2]);
    let names: Vec<String> = ["D1", "D2"].iter().map(|s| s.to_string()).collect();
    let terms = ModelSpec::Named(super::terms::ModelOrder::Quadratic).terms(&names).unwrap();
    let x: Vec<Vec<f64>> = TABLE_5_2.iter().map(|r| r[..2].to_vec()).collect();
    let bounds = [(42.76, 61.40), (13.80, 32.44)];
    for log in [false, true] {
        let y: Vec<f64> = TABLE_5_2.iter().map(|r| if log { r[2].log10() } else { r[2] }).collect();
        let fit = ResponseSurface::fit(&terms, &x, &y).unwrap();
        let min = optimise(&fit, &bounds, Goal::Minimize);
        eprintln!("T52 log {log} min {:?} r2 {} pred {:?}", min.x, fit.stats.r2, fit.stats.pred_r2);
        assert!(fit.stats.r2 < 0.5, "log10 {log}: R² {}", fit.stats.r2);
        assert!(fit.stats.pred_r2.unwrap() < 0.0, "log10 {log}: predicted R² {:?}", fit.stats.pred_r2);
        assert!((min.x[0] - 61.4).abs() > 9.0, "log10 {log}: fitted minimum at {:?}", min.x);
    }
}
