//! Gaussian-mixture emission log densities.
//!
//! Per component `(j, k)` the Cholesky factor `L` of `Σ_jk` (lower, `Σ = L Lᵀ`) and the log
//! normaliser `ln w_jk − D/2·ln 2π − Σ_d ln L_dd` are computed once per EM iteration
//! ([`Emission::new`]); each sample then costs one triangular solve per component and no
//! allocation. The factorisation uses nalgebra (it runs Q·M times per iteration, so its small
//! heap allocation is irrelevant and its robustness is worth having); the per-sample forward
//! substitution is hand-written over the cached row-major factor because it is the hot loop
//! (Q·M·T solves per iteration) and a `DMatrix` solve would allocate per call.

use nalgebra::DMatrix;

use super::error::{HmmError, Result};
use super::params::CovarianceType;

/// `ln(2π)`.
const LN_2PI: f64 = 1.837_877_066_409_345_3;

/// Squared Mahalanobis distances are capped here so that an absurd outlier (|z| > 1e150) still
/// gives a finite (hugely negative) log density instead of `-inf`, and sums over many samples
/// cannot overflow either.
const MAX_QUAD: f64 = 1e300;

/// Samples per block in the component pass: four independent solves fill two 128-bit
/// registers per value, enough to hide the latency of one solve's chain on baseline x86-64.
const LANES: usize = 4;

/// Cached, per-iteration emission state: means, inverse Cholesky diagonal, factors, normalisers.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Emission {
    q: usize,
    m: usize,
    d: usize,
    cov_type: CovarianceType,
    means: Vec<f64>,
    /// Full: Q·M·D·D row-major lower factors with the diagonal replaced by its inverse
    /// (multiplying is cheaper than dividing). Diagonal: Q·M·D inverse standard deviations.
    factors: Vec<f64>,
    /// Q·M log normalisers including the log mixture weight.
    log_norm: Vec<f64>,
}

/// Lower Cholesky factor of a row-major `d x d` matrix, or `None` if it is not positive definite.
pub(crate) fn cholesky(cov: &[f64], d: usize) -> Option<Vec<f64>> {
    let mat = DMatrix::from_row_slice(d, d, cov);
    let chol = mat.cholesky()?;
    let l = chol.l();
    let mut out = vec![0.0; d * d];
    for r in 0..d {
        for c in 0..=r {
            out[r * d + c] = l[(r, c)];
        }
    }
    if out.iter().all(|v| v.is_finite()) && (0..d).all(|i| out[i * d + i] > 0.0) { Some(out) } else { None }
}

impl Emission {
    /// Builds the cache. `covariances` is Q·M·D·D (full) or Q·M·D (diagonal).
    pub(crate) fn new(
        q: usize,
        m: usize,
        d: usize,
        cov_type: CovarianceType,
        weights: &[f64],
        means: &[f64],
        covariances: &[f64],
    ) -> Result<Self> {
        let mut factors = Vec::with_capacity(covariances.len());
        let mut log_norm = Vec::with_capacity(q * m);
        for c in 0..q * m {
            let mut log_det_half = 0.0;
            match cov_type {
                CovarianceType::Full => {
                    let l = cholesky(&covariances[c * d * d..(c + 1) * d * d], d).ok_or(
                        HmmError::SingularCovariance {
                            state: c / m,
                            component: c % m,
                            hint: "use a covariance floor (CovarianceFloor::Relative), standardise the features, drop constant channels, or reduce n_mix",
                        },
                    )?;
                    let start = factors.len();
                    factors.extend_from_slice(&l);
                    for i in 0..d {
                        let lii = l[i * d + i];
                        log_det_half += lii.ln();
                        factors[start + i * d + i] = 1.0 / lii;
                    }
                }
                CovarianceType::Diagonal => {
                    for i in 0..d {
                        let v = covariances[c * d + i];
                        if !(v > 0.0 && v.is_finite()) {
                            return Err(HmmError::SingularCovariance {
                                state: c / m,
                                component: c % m,
                                hint: "a diagonal variance is not > 0: use a covariance floor (CovarianceFloor::Relative) or drop constant channels",
                            });
                        }
                        let s = v.sqrt();
                        log_det_half += s.ln();
                        factors.push(1.0 / s);
                    }
                }
            }
            // ln 0 = -inf is intended: a dead component never contributes.
            log_norm.push(weights[c].ln() - 0.5 * d as f64 * LN_2PI - log_det_half);
        }
        Ok(Self { q, m, d, cov_type, means: means.to_vec(), factors, log_norm })
    }

    /// Log density of component `c = j·M + k` at `x`; `z` is a D-long scratch buffer. `D` is
    /// the feature count when known at compile time (monomorphised for small D so the
    /// triangular solve is unrolled), or 0 to use the runtime `self.d`.
    #[inline(always)]
    fn component_log_density<const D: usize>(&self, c: usize, x: &[f64], z: &mut [f64]) -> f64 {
        let d = if D == 0 { self.d } else { D };
        let x = &x[..d];
        let z = &mut z[..d];
        let mu = &self.means[c * d..(c + 1) * d];
        let mut quad = 0.0;
        match self.cov_type {
            CovarianceType::Full => {
                let l = &self.factors[c * d * d..(c + 1) * d * d];
                for i in 0..d {
                    let mut s = x[i] - mu[i];
                    for j in 0..i {
                        s -= l[i * d + j] * z[j];
                    }
                    let zi = s * l[i * d + i];
                    z[i] = zi;
                    quad += zi * zi;
                }
            }
            CovarianceType::Diagonal => {
                let inv = &self.factors[c * d..(c + 1) * d];
                for i in 0..d {
                    let zi = (x[i] - mu[i]) * inv[i];
                    quad += zi * zi;
                }
            }
        }
        self.log_norm[c] - 0.5 * quad.min(MAX_QUAD)
    }

    /// Exact per-frame state log-likelihoods: fills `log_b` (T·Q, `log_b[t·Q + j] = ln b_j(x_t)`)
    /// with a per-state log-sum-exp over components. Used for scoring APIs that expose
    /// `ln b`, Viterbi, and the rare exact fallback of forward–backward.
    pub(crate) fn log_emissions(&self, x: &[f64], log_b: &mut [f64]) {
        dispatch_dim!(self.d, D => self.log_emissions_d::<D>(x, log_b), _ => self.log_emissions_d::<0>(x, log_b))
    }

    fn log_emissions_d<const D: usize>(&self, x: &[f64], log_b: &mut [f64]) {
        let (q, m, d) = (self.q, self.m, self.d);
        let mut z = vec![0.0; d];
        let mut lc = vec![0.0; m];
        for (t, xt) in x.chunks_exact(d).enumerate() {
            for j in 0..q {
                let mut mx = f64::NEG_INFINITY;
                for k in 0..m {
                    let v = self.component_log_density::<D>(j * m + k, xt, &mut z);
                    lc[k] = v;
                    mx = mx.max(v);
                }
                log_b[t * q + j] =
                    if mx == f64::NEG_INFINITY { mx } else { mx + lc.iter().map(|v| (v - mx).exp()).sum::<f64>().ln() };
            }
        }
    }

    /// Fast path for the chain recursions: per sample `t`, with `o_t = max_{j,k} ln(w_jk N_jk(x_t))`,
    /// writes `b[t·Q + j] = exp(ln b_j(x_t) − o_t)` (so `max_j b ≥ 1`) and `offset[t] = o_t`,
    /// using exactly one `exp` per component and no logarithm. `ratio` (T·Q·M) receives the
    /// within-state component posteriors `w_jk N_jk(x_t) / b_j(x_t)` when `need_ratio` (EM);
    /// scoring passes `false` and gets only scratch in `ratio`. A state whose scaled
    /// emission would underflow (more than 700 nats below the best state) gets its ratios from
    /// its own maximum instead, so they stay exact for the log-space fallback.
    pub(crate) fn scaled_emissions(
        &self,
        x: &[f64],
        b: &mut [f64],
        offset: &mut [f64],
        ratio: &mut [f64],
        need_ratio: bool,
    ) {
        let qm = self.q * self.m;
        // Pass 1, component-major: each component's mean and factor stay in registers while it
        // sweeps the (L1-resident) window. Pass 2 normalises per sample.
        let full = self.cov_type == CovarianceType::Full;
        dispatch_dim!(self.d, D => {
            if full { self.component_pass::<D, true>(x, ratio) } else { self.component_pass::<D, false>(x, ratio) }
        }, _ => {
            let mut z = vec![0.0; self.d];
            for (t, xt) in x.chunks_exact(self.d).enumerate() {
                for c in 0..qm {
                    ratio[t * qm + c] = self.component_log_density::<0>(c, xt, &mut z);
                }
            }
        });
        if need_ratio {
            self.normalise_pass::<true>(b, offset, ratio);
        } else {
            self.normalise_pass::<false>(b, offset, ratio);
        }
    }

    /// Writes `ln(w_c N_c(x_t))` into `out[t·QM + c]` for every component, component-major.
    ///
    /// Within a component the samples go in blocks of [`LANES`]: each sample's triangular solve
    /// is a serial chain (`z_i` needs every `z_j`, `j < i`, and the quadratic form sums them in
    /// order), so one sample at a time the kernel waits on latency. A block runs `LANES`
    /// independent chains side by side, which the compiler packs into SIMD registers. Every
    /// lane performs exactly the scalar sequence of operations, so the result is bit-for-bit
    /// the one-sample-at-a-time result; the tail of the window goes one sample at a time.
    #[inline(always)]
    fn component_pass<const D: usize, const FULL: bool>(&self, x: &[f64], out: &mut [f64]) {
        let qm = self.q * self.m;
        let t_len = x.len() / D;
        let blocked = t_len - t_len % LANES;
        for c in 0..qm {
            let mut mu = [0.0; D];
            mu.copy_from_slice(&self.means[c * D..(c + 1) * D]);
            let ln = self.log_norm[c];
            let mut l = [[0.0; D]; D];
            if FULL {
                for (i, row) in l.iter_mut().enumerate() {
                    row.copy_from_slice(&self.factors[c * D * D + i * D..c * D * D + (i + 1) * D]);
                }
            } else {
                for i in 0..D {
                    l[i][i] = self.factors[c * D + i];
                }
            }
            for (b, xb) in x[..blocked * D].chunks_exact(LANES * D).enumerate() {
                let mut z = [[0.0; LANES]; D];
                let mut quad = [0.0; LANES];
                for i in 0..D {
                    let mut s: [f64; LANES] = std::array::from_fn(|k| xb[k * D + i] - mu[i]);
                    if FULL {
                        for j in 0..i {
                            for k in 0..LANES {
                                s[k] -= l[i][j] * z[j][k];
                            }
                        }
                    }
                    // The factor's diagonal holds 1 / L_ii (inverse std for diagonal models).
                    for k in 0..LANES {
                        let zi = s[k] * l[i][i];
                        z[i][k] = zi;
                        quad[k] += zi * zi;
                    }
                }
                for k in 0..LANES {
                    out[(b * LANES + k) * qm + c] = ln - 0.5 * quad[k].min(MAX_QUAD);
                }
            }
            for (t, xt) in x.chunks_exact(D).enumerate().skip(blocked) {
                let mut z = [0.0; D];
                let mut quad = 0.0;
                for i in 0..D {
                    let mut s = xt[i] - mu[i];
                    if FULL {
                        for j in 0..i {
                            s -= l[i][j] * z[j];
                        }
                    }
                    let zi = s * l[i][i];
                    z[i] = zi;
                    quad += zi * zi;
                }
                out[t * qm + c] = ln - 0.5 * quad.min(MAX_QUAD);
            }
        }
    }

    /// Per sample: global maximum, one `exp` per component, per-state sums and ratios.
    fn normalise_pass<const RATIO: bool>(&self, b: &mut [f64], offset: &mut [f64], ratio: &mut [f64]) {
        let (q, m) = (self.q, self.m);
        let qm = q * m;
        for (t, lc) in ratio.chunks_exact_mut(qm).enumerate() {
            let mx = lc.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            offset[t] = mx;
            let bt = &mut b[t * q..(t + 1) * q];
            for (j, row) in lc.chunks_exact_mut(m).enumerate() {
                let mj = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                if mj - mx >= -700.0 {
                    let mut s = 0.0;
                    for v in row.iter_mut() {
                        *v = (*v - mx).exp();
                        s += *v;
                    }
                    if RATIO {
                        let inv = 1.0 / s;
                        row.iter_mut().for_each(|v| *v *= inv);
                    }
                    bt[j] = s;
                } else if mj == f64::NEG_INFINITY {
                    row.fill(0.0);
                    bt[j] = 0.0;
                } else {
                    // Rare path: exact ratios for a state far below the best one.
                    let mut sj = 0.0;
                    for v in row.iter_mut() {
                        *v = (*v - mj).exp();
                        sj += *v;
                    }
                    row.iter_mut().for_each(|v| *v /= sj);
                    bt[j] = sj * (mj - mx).exp();
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn single_gaussian_matches_closed_form() {
        // 2-D Gaussian, Σ = [[2, 0.5], [0.5, 1]], μ = [1, -1], x = [0.3, 0.2].
        let cov = [2.0, 0.5, 0.5, 1.0];
        let e = Emission::new(1, 1, 2, CovarianceType::Full, &[1.0], &[1.0, -1.0], &cov).unwrap();
        let det: f64 = 2.0 * 1.0 - 0.25;
        let (dx, dy) = (0.3 - 1.0, 0.2 + 1.0);
        // Σ⁻¹ = [[1, -0.5], [-0.5, 2]] / det
        let quad = (dx * dx * 1.0 - 2.0 * 0.5 * dx * dy + 2.0 * dy * dy) / det;
        let expect = -LN_2PI - 0.5 * det.ln() - 0.5 * quad;
        let mut lb = [0.0];
        e.log_emissions(&[0.3, 0.2], &mut lb);
        assert_abs_diff_eq!(lb[0], expect, epsilon = 1e-14);
        // Diagonal path agrees with the full path on a diagonal matrix.
        let ed = Emission::new(1, 1, 2, CovarianceType::Diagonal, &[1.0], &[1.0, -1.0], &[2.0, 1.0]).unwrap();
        let ef = Emission::new(1, 1, 2, CovarianceType::Full, &[1.0], &[1.0, -1.0], &[2.0, 0.0, 0.0, 1.0]).unwrap();
        let (mut a, mut b) = ([0.0], [0.0]);
        ed.log_emissions(&[0.3, 0.2], &mut a);
        ef.log_emissions(&[0.3, 0.2], &mut b);
        assert_abs_diff_eq!(a[0], b[0], epsilon = 1e-14);
    }

    #[test]
    fn ratios_sum_to_one_and_outliers_stay_finite() {
        let e = Emission::new(1, 2, 1, CovarianceType::Diagonal, &[0.3, 0.7], &[0.0, 5.0], &[1.0, 2.0]).unwrap();
        let mut lb = [0.0; 2];
        let (mut b, mut o, mut r) = ([0.0; 2], [0.0; 2], [0.0; 4]);
        e.log_emissions(&[1.0, 1e200], &mut lb);
        e.scaled_emissions(&[1.0, 1e200], &mut b, &mut o, &mut r, true);
        assert!(lb.iter().all(|v| v.is_finite()));
        for t in 0..2 {
            assert_abs_diff_eq!(b[t].ln() + o[t], lb[t], epsilon = 1e-9 * lb[t].abs().max(1.0));
        }
        assert_abs_diff_eq!(r[0] + r[1], 1.0, epsilon = 1e-15);
        assert_abs_diff_eq!(r[2] + r[3], 1.0, epsilon = 1e-15);
    }

    #[test]
    fn scaled_matches_exact_for_every_dimension_kernel() {
        // Exercise the monomorphised kernels (D = 1..8) and the dynamic one (D = 9), full and
        // diagonal.
        for (d, cov_type) in (1..=9usize).flat_map(|d| [(d, CovarianceType::Full), (d, CovarianceType::Diagonal)]) {
            let (q, m) = (3, 2);
            let mut covs = Vec::new();
            let mut means = Vec::new();
            for c in 0..q * m {
                for r in 0..d {
                    means.push((c as f64 + r as f64 * 0.3).sin());
                    for k in 0..d {
                        covs.push(if r == k { 1.0 + 0.1 * c as f64 } else { 0.05 });
                    }
                }
            }
            if cov_type == CovarianceType::Diagonal {
                covs = covs.iter().enumerate().filter(|(i, _)| (i % (d * d)) % (d + 1) == 0).map(|(_, v)| *v).collect();
            }
            let w = vec![0.5; q * m];
            let e = Emission::new(q, m, d, cov_type, &w, &means, &covs).unwrap();
            let x: Vec<f64> = (0..5 * d).map(|i| (i as f64 * 0.7).cos() * 2.0).collect();
            let mut lb = vec![0.0; 5 * q];
            let (mut b, mut o, mut r) = (vec![0.0; 5 * q], vec![0.0; 5], vec![0.0; 5 * q * m]);
            e.log_emissions(&x, &mut lb);
            e.scaled_emissions(&x, &mut b, &mut o, &mut r, true);
            for t in 0..5 {
                for j in 0..q {
                    assert_abs_diff_eq!(b[t * q + j].ln() + o[t], lb[t * q + j], epsilon = 1e-12);
                    assert_abs_diff_eq!(r[(t * q + j) * m] + r[(t * q + j) * m + 1], 1.0, epsilon = 1e-14);
                }
            }
        }
    }

    #[test]
    fn not_positive_definite_is_an_error() {
        let cov = [1.0, 2.0, 2.0, 1.0];
        let err = Emission::new(1, 1, 2, CovarianceType::Full, &[1.0], &[0.0, 0.0], &cov).unwrap_err();
        assert!(matches!(err, HmmError::SingularCovariance { state: 0, component: 0, .. }));
        let err = Emission::new(1, 1, 1, CovarianceType::Diagonal, &[1.0], &[0.0], &[0.0]).unwrap_err();
        assert!(matches!(err, HmmError::SingularCovariance { .. }));
    }
}
