//! Verification of the response-surface fitter on the thesis's own data (issue #9 item 4): refitting
//! Table 3.2 with the terms of eq. 3.6 must give eq. 3.6 back, and the statistics of §3.2.1.3.

use super::surface::ResponseSurface;
use super::terms::{ModelSpec, Monomial};
use crate::physics::TABLE_3_2;

/// Eq. 3.6 as printed in §3.2.1.3, with the erratum of REFERENCE.md §2 (`+ 0.001447 + ρv` is
/// `+ 0.001447·ρ·v`); factors x1..x5 = d_min (mm), τ (Pa), κ (kg/(m·s)), ρ (kg/m³), v (m/s); ζ in percent.
const EQ_3_6: [(&str, f64); 24] = [
    ("1", 12.54627),
    ("x1", -0.693954),
    ("x2", -0.084),
    ("x3", 4.24983),
    ("x4", -0.001892),
    ("x5", -2.20353),
    ("x1*x2", 0.042799),
    ("x1*x3", 0.184160),
    ("x1*x4", 0.000276),
    ("x1*x5", 0.157667),
    ("x2*x3", -0.115017),
    ("x2*x5", -0.357980),
    ("x3*x4", 0.000089),
    ("x3*x5", -3.34267),
    ("x4*x5", 0.001447),
    ("x1^2", 0.006495),
    ("x2^2", 0.109795),
    ("x1*x2*x3", -0.007902),
    ("x1*x2*x5", 0.014765),
    ("x1*x3*x4", -0.000118),
    ("x1*x3*x5", -0.083163),
    ("x1*x4*x5", -0.000127),
    ("x3*x4*x5", 0.002956),
    ("x1*x2^2", -0.005616),
];

fn refit() -> ResponseSurface {
    let names: Vec<String> = ["d_min", "tau", "kappa", "rho", "v"].iter().map(|s| s.to_string()).collect();
    let terms: Vec<Monomial> =
        ModelSpec::Terms(EQ_3_6.iter().map(|t| t.0.to_string()).collect()).terms(&names).expect("eq. 3.6 terms parse");
    let x: Vec<Vec<f64>> = TABLE_3_2.iter().map(|r| r[..5].to_vec()).collect();
    let y: Vec<f64> = TABLE_3_2.iter().map(|r| r[6]).collect();
    ResponseSurface::fit(&terms, &x, &y).expect("eq. 3.6 is estimable on Table 3.2")
}

#[test]
fn table_3_2_refit_recovers_eq_3_6() {
    let fit = refit();
    let mut worst = (0.0f64, "");
    for ((term, published), got) in EQ_3_6.iter().zip(&fit.coefficients) {
        let rel = (got - published).abs() / published.abs();
        eprintln!("{term:>10} published {published:>12.6} refit {got:>14.8} rel {rel:.2e}");
        if rel > worst.0 {
            worst = (rel, term);
        }
    }
    assert!(worst.0 < 0.01, "largest relative deviation {:.3} % at `{}`", 100.0 * worst.0, worst.1);
}

#[test]
fn table_3_2_refit_statistics_match_section_3_2_1_3() {
    let s = refit().stats;
    eprintln!("R² {} adj {} pred {:?} n {} p {}", s.r2, s.adj_r2, s.pred_r2, s.n, s.p);
    assert_eq!((s.n, s.p), (50, 24));
    let two = |v: f64| (v * 100.0).round() / 100.0;
    assert_eq!(two(s.r2), 0.97, "R² = {}", s.r2);
    assert_eq!(two(s.adj_r2), 0.94, "adjusted R² = {}", s.adj_r2);
    let pred = s.pred_r2.expect("no run has leverage 1");
    assert_eq!(two(pred), 0.80, "predicted R² = {pred}");
}
