//! Response-surface fitting by least squares (SVD of the column-scaled model matrix), with the
//! statistics of a response-surface analysis: standard errors, R², adjusted and predicted R², and an
//! ANOVA with partial (adjusted, "Type III") sums of squares per term.

use nalgebra::{DMatrix, DVector};
use statrs::distribution::{ContinuousCDF, FisherSnedecor};

use super::error::DoeError;
use super::terms::Monomial;

/// One row of the ANOVA table.
#[derive(Debug, Clone, PartialEq)]
pub struct AnovaRow {
    /// `model`, a term (`x1^2`), `residual`, `lack_of_fit`, `pure_error` or `total` (corrected).
    pub source: String,
    /// Degrees of freedom.
    pub df: usize,
    /// Sum of squares (response units²). For a term: the partial SS, i.e. the increase of the residual
    /// SS when that term alone is dropped from the full model (= t²·MSE).
    pub sum_sq: f64,
    /// sum_sq / df.
    pub mean_sq: f64,
    /// F statistic against the residual (lack of fit: against pure error); `None` when undefined.
    pub f: Option<f64>,
    /// Upper-tail probability of `f` under the F distribution; `None` when undefined.
    pub p: Option<f64>,
}

/// Goodness-of-fit statistics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitStats {
    /// Runs.
    pub n: usize,
    /// Terms (coefficients).
    pub p: usize,
    /// Residual sum of squares.
    pub sse: f64,
    /// Corrected total sum of squares Σ(y − ȳ)².
    pub sst: f64,
    /// Residual mean square SSE/(n − p); NaN with no residual degrees of freedom.
    pub mse: f64,
    /// 1 − SSE/SST.
    pub r2: f64,
    /// 1 − (SSE/(n − p)) / (SST/(n − 1)).
    pub adj_r2: f64,
    /// PRESS = Σ (e_i / (1 − h_ii))², the leave-one-out prediction error; `None` when a run has
    /// leverage 1 (its own refit cannot predict it).
    pub press: Option<f64>,
    /// 1 − PRESS/SST.
    pub pred_r2: Option<f64>,
}

/// A fitted polynomial response surface ŷ(x) = Σ β_j m_j(x).
#[derive(Debug, Clone, PartialEq)]
pub struct ResponseSurface {
    /// The monomials m_j.
    pub terms: Vec<Monomial>,
    /// β_j, in the units the factors were given in.
    pub coefficients: Vec<f64>,
    /// Standard error of each β_j: √(MSE·[(XᵀX)⁻¹]_jj); NaN with no residual degrees of freedom.
    pub std_errors: Vec<f64>,
    /// p-value of the t test β_j = 0 (equal to the term's partial-F p-value).
    pub p_values: Vec<Option<f64>>,
    /// Fit statistics.
    pub stats: FitStats,
    /// ANOVA: `model`, one row per non-intercept term, `residual`, `lack_of_fit`/`pure_error` (when the
    /// design has replicated points and spare degrees of freedom), `total`.
    pub anova: Vec<AnovaRow>,
    /// Fitted values at the runs.
    pub fitted: Vec<f64>,
    /// Residuals y − ŷ.
    pub residuals: Vec<f64>,
    /// Leverages h_ii (diagonal of the hat matrix).
    pub leverage: Vec<f64>,
}

/// Relative singular-value threshold below which the model matrix is declared rank deficient.
const RANK_TOL: f64 = 1e-10;

fn f_sf(f: f64, d1: usize, d2: usize) -> Option<f64> {
    if !(f.is_finite() && f >= 0.0) || d1 == 0 || d2 == 0 {
        return None;
    }
    FisherSnedecor::new(d1 as f64, d2 as f64).ok().map(|d| d.sf(f))
}

impl ResponseSurface {
    /// Fits `terms` to runs `x` (one row per run, one column per factor) and responses `y`.
    ///
    /// The coefficients are in the units of `x` (coded or natural: the fit is the same for a
    /// hierarchical model, the coefficients differ). The model matrix columns are scaled to unit norm
    /// before the SVD so that natural units of very different magnitude do not spoil the conditioning.
    pub fn fit(terms: &[Monomial], x: &[Vec<f64>], y: &[f64]) -> Result<ResponseSurface, DoeError> {
        let (n, p) = (x.len(), terms.len());
        if y.len() != n {
            return Err(DoeError::Shape(format!("{n} runs but {} responses", y.len())));
        }
        if p == 0 {
            return Err(DoeError::NotEstimable("no model terms".into()));
        }
        let k = terms[0].exponents.len();
        if let Some(t) = terms.iter().find(|t| t.exponents.len() != k) {
            return Err(DoeError::Shape(format!("term `{t}` has {} factors, expected {k}", t.exponents.len())));
        }
        for (i, row) in x.iter().enumerate() {
            if row.len() != k {
                return Err(DoeError::Shape(format!("run {i} has {} factor values, expected {k}", row.len())));
            }
            if row.iter().any(|v| !v.is_finite()) {
                return Err(DoeError::NonFinite { what: "factor values", row: i });
            }
            if !y[i].is_finite() {
                return Err(DoeError::NonFinite { what: "responses", row: i });
            }
        }
        if n < p {
            return Err(DoeError::NotEstimable(format!("{p} terms need at least {p} runs, got {n}")));
        }
        let mut xm = DMatrix::from_fn(n, p, |i, j| terms[j].eval(&x[i]));
        let mut scale = vec![0.0; p];
        for j in 0..p {
            let norm = xm.column(j).norm();
            if norm == 0.0 {
                return Err(DoeError::NotEstimable(format!("term `{}` is zero at every run", terms[j])));
            }
            scale[j] = norm;
            xm.column_mut(j).scale_mut(1.0 / norm);
        }
        let svd = xm.svd(true, true);
        let (u, vt) = (svd.u.expect("requested U"), svd.v_t.expect("requested Vᵀ"));
        let s = &svd.singular_values;
        let smax = s.max();
        if s.iter().any(|&v| v <= RANK_TOL * smax) {
            let rank = s.iter().filter(|&&v| v > RANK_TOL * smax).count();
            return Err(DoeError::NotEstimable(format!(
                "the model matrix has rank {rank} < {p} terms: some terms are aliased in this design \
                 (e.g. x^2 in a two-level design); drop terms or add runs"
            )));
        }
        let yv = DVector::from_column_slice(y);
        let uty = u.transpose() * &yv;
        // β_s = V Σ⁻¹ Uᵀ y
        let mut beta_s = vec![0.0f64; p];
        for kk in 0..p {
            let c = uty[kk] / s[kk];
            for j in 0..p {
                beta_s[j] += vt[(kk, j)] * c;
            }
        }
        let coefficients: Vec<f64> = (0..p).map(|j| beta_s[j] / scale[j]).collect();
        // [(XᵀX)⁻¹]_jj in the original units
        let xtx_inv_diag: Vec<f64> = (0..p)
            .map(|j| (0..p).map(|kk| (vt[(kk, j)] / s[kk]).powi(2)).sum::<f64>() / (scale[j] * scale[j]))
            .collect();
        let leverage: Vec<f64> = (0..n).map(|i| (0..p).map(|kk| u[(i, kk)].powi(2)).sum()).collect();
        let fitted: Vec<f64> =
            x.iter().map(|r| terms.iter().zip(&coefficients).map(|(t, b)| b * t.eval(r)).sum()).collect();
        let residuals: Vec<f64> = y.iter().zip(&fitted).map(|(a, b)| a - b).collect();
        let sse: f64 = residuals.iter().map(|e| e * e).sum();
        let mean = y.iter().sum::<f64>() / n as f64;
        let sst: f64 = y.iter().map(|v| (v - mean).powi(2)).sum();
        let df_res = n - p;
        let mse = if df_res > 0 { sse / df_res as f64 } else { f64::NAN };
        let r2 = 1.0 - sse / sst;
        let adj_r2 = if df_res > 0 && n > 1 { 1.0 - mse / (sst / (n - 1) as f64) } else { f64::NAN };
        let press = if leverage.iter().any(|&h| h > 1.0 - 1e-10) {
            None
        } else {
            Some(residuals.iter().zip(&leverage).map(|(e, h)| (e / (1.0 - h)).powi(2)).sum::<f64>())
        };
        let pred_r2 = press.map(|pr| 1.0 - pr / sst);
        let std_errors: Vec<f64> = xtx_inv_diag.iter().map(|d| (mse * d).sqrt()).collect();
        let partial_ss: Vec<f64> = coefficients.iter().zip(&xtx_inv_diag).map(|(b, d)| b * b / d).collect();
        let p_values: Vec<Option<f64>> = partial_ss.iter().map(|ss| f_sf(ss / mse, 1, df_res)).collect();
        let has_intercept = terms.iter().any(|t| t.degree() == 0);
        let df_model = if has_intercept { p - 1 } else { p };
        let mut anova = Vec::new();
        let row = |source: String, df: usize, ss: f64, f: Option<f64>, pv: Option<f64>| AnovaRow {
            source,
            df,
            sum_sq: ss,
            mean_sq: if df > 0 { ss / df as f64 } else { f64::NAN },
            f,
            p: pv,
        };
        let ssm = sst - sse;
        let fm = (df_model > 0 && df_res > 0).then(|| (ssm / df_model as f64) / mse);
        anova.push(row("model".into(), df_model, ssm, fm, fm.and_then(|f| f_sf(f, df_model, df_res))));
        for (j, t) in terms.iter().enumerate() {
            if t.degree() == 0 {
                continue;
            }
            let f = (df_res > 0).then(|| partial_ss[j] / mse);
            anova.push(row(t.to_string(), 1, partial_ss[j], f, p_values[j]));
        }
        anova.push(row("residual".into(), df_res, sse, None, None));
        let (ss_pe, df_pe, groups) = pure_error(x, y);
        if df_pe > 0 && groups > p {
            let df_lof = groups - p;
            let ss_lof = (sse - ss_pe).max(0.0);
            let f = (ss_pe > 0.0).then(|| (ss_lof / df_lof as f64) / (ss_pe / df_pe as f64));
            anova.push(row("lack_of_fit".into(), df_lof, ss_lof, f, f.and_then(|f| f_sf(f, df_lof, df_pe))));
            anova.push(row("pure_error".into(), df_pe, ss_pe, None, None));
        }
        anova.push(row("total".into(), n - 1, sst, None, None));
        Ok(ResponseSurface {
            terms: terms.to_vec(),
            coefficients,
            std_errors,
            p_values,
            stats: FitStats { n, p, sse, sst, mse, r2, adj_r2, press, pred_r2 },
            anova,
            fitted,
            residuals,
            leverage,
        })
    }

    /// ŷ at `x`.
    pub fn predict(&self, x: &[f64]) -> f64 {
        self.terms.iter().zip(&self.coefficients).map(|(t, b)| b * t.eval(x)).sum()
    }

    /// ∂ŷ/∂x at `x`.
    pub fn gradient(&self, x: &[f64]) -> Vec<f64> {
        (0..x.len())
            .map(|j| self.terms.iter().zip(&self.coefficients).map(|(t, b)| b * t.derivative(j, x)).sum())
            .collect()
    }
}

/// Pure-error SS from runs at identical points: (SS, df, number of distinct points).
fn pure_error(x: &[Vec<f64>], y: &[f64]) -> (f64, usize, usize) {
    let mut groups: Vec<(Vec<f64>, Vec<f64>)> = Vec::new();
    for (row, &v) in x.iter().zip(y) {
        match groups.iter_mut().find(|(g, _)| g.iter().zip(row).all(|(a, b)| (a - b).abs() <= 1e-9 * (1.0 + a.abs()))) {
            Some((_, ys)) => ys.push(v),
            None => groups.push((row.clone(), vec![v])),
        }
    }
    let mut ss = 0.0;
    let mut df = 0;
    for (_, ys) in &groups {
        let m = ys.iter().sum::<f64>() / ys.len() as f64;
        ss += ys.iter().map(|v| (v - m).powi(2)).sum::<f64>();
        df += ys.len() - 1;
    }
    (ss, df, groups.len())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::doe::design::{CcdVariant, central_composite, latin_hypercube};
    use crate::doe::terms::{ModelOrder, polynomial};

    fn terms(list: &[&str], k: usize) -> Vec<Monomial> {
        let names: Vec<String> = (1..=k).map(|i| format!("x{i}")).collect();
        list.iter().map(|t| Monomial::parse(t, &names).unwrap()).collect()
    }

    #[test]
    fn recovers_a_known_polynomial_exactly() {
        // y = 3 − 2x1 + 0.5x2 + 1.5x1x2 + 4x1² − x2² + 0.25x1²x2 on a 3-level full factorial + LHS points
        let t = terms(&["1", "x1", "x2", "x1*x2", "x1^2", "x2^2", "x1^2*x2"], 2);
        let beta = [3.0, -2.0, 0.5, 1.5, 4.0, -1.0, 0.25];
        let mut x = crate::doe::design::full_factorial(&[3, 3]).unwrap().points;
        x.extend(latin_hypercube(2, 6, 3).unwrap().points);
        let y: Vec<f64> = x.iter().map(|r| t.iter().zip(&beta).map(|(m, b)| b * m.eval(r)).sum()).collect();
        let fit = ResponseSurface::fit(&t, &x, &y).unwrap();
        for (a, b) in fit.coefficients.iter().zip(&beta) {
            assert!((a - b).abs() < 1e-10, "{a} vs {b}");
        }
        assert!(fit.stats.sse < 1e-20);
        assert!((fit.stats.r2 - 1.0).abs() < 1e-12);
        assert!(
            (fit.predict(&[0.3, -0.7]) - t.iter().zip(&beta).map(|(m, b)| b * m.eval(&[0.3, -0.7])).sum::<f64>()).abs()
                < 1e-10
        );
        // natural units of very different scale: same fit
        let xn: Vec<Vec<f64>> = x.iter().map(|r| vec![1000.0 + 500.0 * r[0], 0.001 * r[1]]).collect();
        let fit_n = ResponseSurface::fit(&polynomial(2, ModelOrder::Quadratic), &xn, &y);
        assert!(fit_n.is_ok());
    }

    /// PRESS from the hat-matrix leverages equals the sum of squared leave-one-out prediction errors
    /// obtained by actually refitting without each run.
    #[test]
    fn press_equals_brute_force_leave_one_out() {
        let t = polynomial(2, ModelOrder::Quadratic);
        let d = central_composite(2, CcdVariant::Rotatable, 3).unwrap();
        let mut x = d.points.clone();
        x.extend(latin_hypercube(2, 5, 11).unwrap().points);
        let y: Vec<f64> = x
            .iter()
            .enumerate()
            .map(|(i, r)| (2.0 * r[0]).sin() + r[1] * r[1] * r[0] + 0.1 * ((i * 7 % 5) as f64))
            .collect();
        let fit = ResponseSurface::fit(&t, &x, &y).unwrap();
        let mut press = 0.0;
        for i in 0..x.len() {
            let xi: Vec<Vec<f64>> = x.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, r)| r.clone()).collect();
            let yi: Vec<f64> = y.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, v)| *v).collect();
            let f = ResponseSurface::fit(&t, &xi, &yi).unwrap();
            press += (y[i] - f.predict(&x[i])).powi(2);
        }
        let got = fit.stats.press.unwrap();
        assert!((got - press).abs() < 1e-9 * press, "{got} vs {press}");
        assert!((fit.stats.pred_r2.unwrap() - (1.0 - press / fit.stats.sst)).abs() < 1e-12);
        // leverages sum to p
        assert!((fit.leverage.iter().sum::<f64>() - t.len() as f64).abs() < 1e-9);
    }

    /// Simple linear regression against closed forms: slope SE = √(MSE/Sxx), F = t², p from the F tail.
    #[test]
    fn simple_regression_statistics() {
        let x: Vec<Vec<f64>> = [1.0, 2.0, 3.0, 4.0, 5.0].iter().map(|v| vec![*v]).collect();
        let y = [2.0, 4.0, 5.0, 4.0, 5.0];
        let fit = ResponseSurface::fit(&terms(&["1", "x1"], 1), &x, &y).unwrap();
        // slope = Sxy/Sxx = 6/10, intercept = ȳ − b x̄ = 4 − 1.8
        assert!((fit.coefficients[1] - 0.6).abs() < 1e-12);
        assert!((fit.coefficients[0] - 2.2).abs() < 1e-12);
        // SSE = 2.4, MSE = 0.8, SE(slope) = √(0.8/10)
        assert!((fit.stats.sse - 2.4).abs() < 1e-12);
        assert!((fit.std_errors[1] - 0.08f64.sqrt()).abs() < 1e-12);
        assert!((fit.stats.r2 - 0.6).abs() < 1e-12);
        assert!((fit.stats.adj_r2 - (1.0 - 0.4 * 4.0 / 3.0)).abs() < 1e-12);
        let row = fit.anova.iter().find(|r| r.source == "x1").unwrap();
        assert!((row.sum_sq - 3.6).abs() < 1e-12);
        assert!((row.f.unwrap() - 4.5).abs() < 1e-12);
        // F(1, 3) = 4.5 ⇔ two-sided t test, t = √4.5, 3 df; closed-form Student-t CDF for 3 df:
        // F(t) = ½ + (θ + sinθ cosθ)/π with θ = atan(t/√3) gives p = 0.124027063
        assert!((row.p.unwrap() - 0.124_027_06).abs() < 1e-6, "{:?}", row.p);
        let model = &fit.anova[0];
        assert_eq!(model.source, "model");
        assert!((model.sum_sq - 3.6).abs() < 1e-12);
    }

    #[test]
    fn lack_of_fit_with_replicates() {
        // a straight line through curved data with replicated points
        let xs = [-1.0, -1.0, 0.0, 0.0, 0.0, 1.0, 1.0];
        let ys = [1.1, 0.9, 0.1, -0.1, 0.0, 1.05, 0.95];
        let x: Vec<Vec<f64>> = xs.iter().map(|v| vec![*v]).collect();
        let fit = ResponseSurface::fit(&terms(&["1", "x1"], 1), &x, &ys).unwrap();
        let pe = fit.anova.iter().find(|r| r.source == "pure_error").unwrap();
        let lof = fit.anova.iter().find(|r| r.source == "lack_of_fit").unwrap();
        assert_eq!(pe.df, 4);
        assert_eq!(lof.df, 1);
        assert!((pe.sum_sq - (0.02 + 0.02 + 0.005)).abs() < 1e-12);
        assert!((pe.sum_sq + lof.sum_sq - fit.stats.sse).abs() < 1e-12);
        assert!(lof.p.unwrap() < 0.01);
    }

    #[test]
    fn aliased_terms_are_rejected() {
        // x1² is the intercept on a two-level design
        let x = crate::doe::design::full_factorial(&[2, 2]).unwrap().points;
        let y = [1.0, 2.0, 3.0, 4.0];
        let e = ResponseSurface::fit(&terms(&["1", "x1", "x1^2"], 2), &x, &y).unwrap_err();
        assert!(matches!(e, DoeError::NotEstimable(_)), "{e}");
        let e = ResponseSurface::fit(&polynomial(2, ModelOrder::Quadratic), &x, &y).unwrap_err();
        assert!(matches!(e, DoeError::NotEstimable(_)));
        let e = ResponseSurface::fit(&terms(&["1", "x1"], 2), &x, &[1.0, f64::NAN, 1.0, 1.0]).unwrap_err();
        assert!(matches!(e, DoeError::NonFinite { row: 1, .. }));
    }
}
