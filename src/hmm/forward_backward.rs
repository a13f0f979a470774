//! Forward–backward on a log-emission matrix.
//!
//! Emissions enter as logarithms (or, from the model, as per-sample scaled densities with their
//! log offset), never as raw densities, so a sample far from every component cannot underflow
//! the whole window to zero. The fast path runs Rabiner's scaled recursions on
//! `b̃_t(j) = exp(ln b_j(x_t) − o_t)` with `o_t` the frame's maximum, and returns
//! `ln P = Σ_t ln c_t + Σ_t o_t`. If a scaling constant still collapses to zero (possible only
//! when structural zeros in π or A leave no state with non-negligible emission), the sequence is
//! recomputed exactly in log space with log-sum-exp ([`fb_log_space`]).

use super::error::{HmmError, Result};

/// Result of forward–backward on one sequence.
#[derive(Debug, Clone, PartialEq)]
pub struct Posteriors {
    /// `ln P(x_0..x_{T-1})`.
    pub log_likelihood: f64,
    /// State posteriors γ, T·Q row-major: `gamma[t·Q + j] = P(s_t = j | x)`.
    pub gamma: Vec<f64>,
}

/// Reusable buffers of the forward–backward recursions (grown on demand, never shrunk).
#[derive(Debug, Clone, Default)]
pub(crate) struct FbWork {
    alpha: Vec<f64>,
    beta: Vec<f64>,
    scale: Vec<f64>,
    tmp: Vec<f64>,
}

pub(crate) fn log_sum_exp(v: &[f64]) -> f64 {
    let mx = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if mx == f64::NEG_INFINITY {
        return mx;
    }
    mx + v.iter().map(|x| (x - mx).exp()).sum::<f64>().ln()
}

/// Converts a log-emission matrix to the scaled form of [`fb_scaled`]: each row divided by its
/// maximum (`b[t·Q + j] = exp(ln b_j(x_t) − o_t)`, `offset[t] = o_t`). Returns false if a row
/// has no finite entry.
pub(crate) fn scale_log_emission(log_b: &[f64], q: usize, b: &mut [f64], offset: &mut [f64]) -> bool {
    for (t, row) in log_b.chunks_exact(q).enumerate() {
        let mx = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if !mx.is_finite() {
            return false;
        }
        offset[t] = mx;
        for j in 0..q {
            b[t * q + j] = (row[j] - mx).exp();
        }
    }
    true
}

/// Scaled forward–backward (Rabiner). `start` (Q) and `trans` (Q·Q, `trans[i·Q + j] = P(j | i)`)
/// are probabilities; `b` (T·Q) and `offset` (T) are emissions in the scaled form
/// `b_j(x_t) = b[t·Q + j] · exp(offset[t])`; Q is `start.len()`. Writes γ into `gamma` (T·Q)
/// and, if given, adds the expected transition counts `Σ_t ξ_t(i, j)` into `xi_acc` (Q·Q). Returns the log-likelihood,
/// or `None` (with `xi_acc` untouched) if a scaling constant collapsed to zero, in which case
/// the caller must use the exact log-space recursions.
pub(crate) fn fb_scaled(
    start: &[f64],
    trans: &[f64],
    b: &[f64],
    offset: &[f64],
    work: &mut FbWork,
    gamma: Option<&mut [f64]>,
    xi_acc: Option<&mut [f64]>,
) -> Option<f64> {
    // Monomorphise for small Q so the Q x Q products unroll; 0 = runtime Q.
    match start.len() {
        1 => fb_scaled_q::<1>(start, trans, b, offset, work, gamma, xi_acc),
        2 => fb_scaled_q::<2>(start, trans, b, offset, work, gamma, xi_acc),
        3 => fb_scaled_q::<3>(start, trans, b, offset, work, gamma, xi_acc),
        4 => fb_scaled_q::<4>(start, trans, b, offset, work, gamma, xi_acc),
        5 => fb_scaled_q::<5>(start, trans, b, offset, work, gamma, xi_acc),
        6 => fb_scaled_q::<6>(start, trans, b, offset, work, gamma, xi_acc),
        8 => fb_scaled_q::<8>(start, trans, b, offset, work, gamma, xi_acc),
        _ => fb_scaled_q::<0>(start, trans, b, offset, work, gamma, xi_acc),
    }
}

#[inline(always)]
fn fb_scaled_q<const Q: usize>(
    start: &[f64],
    trans: &[f64],
    b: &[f64],
    offset: &[f64],
    work: &mut FbWork,
    gamma: Option<&mut [f64]>,
    mut xi_acc: Option<&mut [f64]>,
) -> Option<f64> {
    let q = if Q == 0 { start.len() } else { Q };
    let trans = &trans[..q * q];
    let start = &start[..q];
    let t_len = b.len() / q;
    let n = t_len * q;
    work.alpha.resize(n, 0.0);
    work.beta.resize(n, 0.0);
    work.scale.resize(t_len, 0.0);
    work.tmp.resize(q, 0.0);
    let FbWork { alpha, beta, scale, tmp } = work;

    // Forward pass.
    let mut log_c = 0.0;
    for t in 0..t_len {
        let mut c = 0.0;
        if t == 0 {
            for j in 0..q {
                let a = start[j] * b[j];
                alpha[j] = a;
                c += a;
            }
        } else {
            let (prev, cur) = alpha.split_at_mut(t * q);
            let prev = &prev[(t - 1) * q..];
            let bt = &b[t * q..(t + 1) * q];
            for j in 0..q {
                let mut s = 0.0;
                for i in 0..q {
                    s += prev[i] * trans[i * q + j];
                }
                let a = s * bt[j];
                cur[j] = a;
                c += a;
            }
        }
        if !(c > 0.0 && c.is_finite()) {
            return None;
        }
        let inv = 1.0 / c;
        for a in &mut alpha[t * q..(t + 1) * q] {
            *a *= inv;
        }
        scale[t] = c;
        log_c += c.ln();
    }
    let ll = log_c + offset.iter().sum::<f64>();
    // Scoring only needs the forward pass.
    let Some(gamma) = gamma else {
        return Some(ll);
    };

    // Backward pass; ξ accumulation shares the weights w_j = b_{t+1}(j) β̂_{t+1}(j) / c_{t+1}.
    beta[(t_len - 1) * q..].fill(1.0);
    for t in (0..t_len - 1).rev() {
        let inv = 1.0 / scale[t + 1];
        for j in 0..q {
            tmp[j] = b[(t + 1) * q + j] * beta[(t + 1) * q + j] * inv;
        }
        for i in 0..q {
            let row = &trans[i * q..(i + 1) * q];
            let mut s = 0.0;
            for j in 0..q {
                s += row[j] * tmp[j];
            }
            beta[t * q + i] = s;
        }
        if let Some(xi) = xi_acc.as_deref_mut() {
            for i in 0..q {
                let ai = alpha[t * q + i];
                let row = &trans[i * q..(i + 1) * q];
                for j in 0..q {
                    xi[i * q + j] += ai * row[j] * tmp[j];
                }
            }
        }
    }
    for k in 0..n {
        gamma[k] = alpha[k] * beta[k];
    }
    Some(ll)
}

/// Forward–backward on a log-emission matrix: scaled fast path, exact log-space fallback.
pub(crate) fn fb_core(
    start: &[f64],
    trans: &[f64],
    log_b: &[f64],
    q: usize,
    work: &mut FbWork,
    gamma: &mut [f64],
    xi_acc: Option<&mut [f64]>,
) -> f64 {
    let t_len = log_b.len() / q;
    let mut b = vec![0.0; t_len * q];
    let mut offset = vec![0.0; t_len];
    let mut xi_acc = xi_acc;
    if scale_log_emission(log_b, q, &mut b, &mut offset)
        && let Some(ll) = fb_scaled(start, trans, &b, &offset, work, Some(&mut *gamma), xi_acc.as_deref_mut())
    {
        return ll;
    }
    fb_log_space(start, trans, log_b, q, Some(gamma), xi_acc)
}

/// Exact log-space fallback (allocates; it only runs in degenerate cases). With `gamma` None
/// only the forward pass runs.
pub(crate) fn fb_log_space(
    start: &[f64],
    trans: &[f64],
    log_b: &[f64],
    q: usize,
    gamma: Option<&mut [f64]>,
    xi_acc: Option<&mut [f64]>,
) -> f64 {
    let t_len = log_b.len() / q;
    let ls: Vec<f64> = start.iter().map(|p| p.ln()).collect();
    let la_t: Vec<f64> = trans.iter().map(|p| p.ln()).collect();
    let mut la = vec![0.0; t_len * q];
    let mut lbeta = vec![0.0; t_len * q];
    let mut tmp = vec![0.0; q];
    for j in 0..q {
        la[j] = ls[j] + log_b[j];
    }
    for t in 1..t_len {
        for j in 0..q {
            for i in 0..q {
                tmp[i] = la[(t - 1) * q + i] + la_t[i * q + j];
            }
            la[t * q + j] = log_sum_exp(&tmp) + log_b[t * q + j];
        }
    }
    let ll = log_sum_exp(&la[(t_len - 1) * q..]);
    let Some(gamma) = gamma else {
        return ll;
    };
    for t in (0..t_len - 1).rev() {
        for i in 0..q {
            for j in 0..q {
                tmp[j] = la_t[i * q + j] + log_b[(t + 1) * q + j] + lbeta[(t + 1) * q + j];
            }
            lbeta[t * q + i] = log_sum_exp(&tmp);
        }
    }
    if !ll.is_finite() {
        // No path has positive probability: there is no posterior to report.
        gamma[..t_len * q].fill(0.0);
        return ll;
    }
    for k in 0..t_len * q {
        gamma[k] = (la[k] + lbeta[k] - ll).exp();
    }
    if let Some(xi) = xi_acc {
        for t in 0..t_len - 1 {
            for i in 0..q {
                for j in 0..q {
                    let v = la[t * q + i] + la_t[i * q + j] + log_b[(t + 1) * q + j] + lbeta[(t + 1) * q + j] - ll;
                    xi[i * q + j] += v.exp();
                }
            }
        }
    }
    ll
}

/// Checks π, A (probabilities, rows summing to 1 within 1e-6) and a T·Q log-emission matrix.
pub(crate) fn check_chain(start: &[f64], trans: &[f64], log_emission: &[f64]) -> Result<usize> {
    let q = start.len();
    let bad = |field, reason: String| Err(HmmError::InvalidModel { field, reason });
    if q == 0 {
        return bad("start", "needs at least one state".into());
    }
    check_stochastic("start", start, q)?;
    if trans.len() != q * q {
        return bad("transitions", format!("length {} but Q·Q = {} was expected", trans.len(), q * q));
    }
    check_stochastic("transitions", trans, q)?;
    if log_emission.is_empty() || !log_emission.len().is_multiple_of(q) {
        return bad(
            "log_emission",
            format!("length {} is not a positive multiple of Q = {q} (T·Q row-major)", log_emission.len()),
        );
    }
    if let Some(i) = log_emission.iter().position(|v| v.is_nan() || *v == f64::INFINITY) {
        return bad("log_emission", format!("entry {i} (sample {}, state {}) is NaN or +inf", i / q, i % q));
    }
    Ok(q)
}

/// Rows of length `row_len` must be finite, non-negative and sum to 1 within 1e-6.
pub(crate) fn check_stochastic(field: &'static str, v: &[f64], row_len: usize) -> Result<()> {
    for (r, row) in v.chunks(row_len).enumerate() {
        if row.iter().any(|p| !(p.is_finite() && *p >= 0.0)) {
            return Err(HmmError::InvalidModel {
                field,
                reason: format!("row {r} has a negative or non-finite probability"),
            });
        }
        let s: f64 = row.iter().sum();
        if (s - 1.0).abs() > 1e-6 {
            return Err(HmmError::InvalidModel { field, reason: format!("row {r} sums to {s}, not 1") });
        }
    }
    Ok(())
}

/// Forward–backward on explicit per-frame log-likelihoods: `start` (Q) and `trans` (Q·Q,
/// `trans[i·Q + j] = P(s_{t+1} = j | s_t = i)`) are probabilities, `log_emission` is T·Q with
/// `log_emission[t·Q + j] = ln p(x_t | s_t = j)` (−inf allowed).
pub fn forward_backward(start: &[f64], trans: &[f64], log_emission: &[f64]) -> Result<Posteriors> {
    let q = check_chain(start, trans, log_emission)?;
    let mut gamma = vec![0.0; log_emission.len()];
    let mut work = FbWork::default();
    let log_likelihood = fb_core(start, trans, log_emission, q, &mut work, &mut gamma, None);
    Ok(Posteriors { log_likelihood, gamma })
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;
    use proptest::prelude::*;

    /// REFERENCE.md §4 H0.
    #[test]
    fn h0_textbook() {
        let lik = [[0.9, 0.2], [0.9, 0.2], [0.1, 0.8], [0.9, 0.2], [0.9, 0.2]];
        let lb: Vec<f64> = lik.iter().flatten().map(|p: &f64| p.ln()).collect();
        let p = forward_backward(&[0.5, 0.5], &[0.7, 0.3, 0.3, 0.7], &lb).unwrap();
        assert_abs_diff_eq!(p.log_likelihood, -3.3725020443321747, epsilon = 1e-12);
        let expect = [[0.8673, 0.1327], [0.8204, 0.1796], [0.3075, 0.6925], [0.8204, 0.1796], [0.8673, 0.1327]];
        for t in 0..5 {
            for j in 0..2 {
                assert_abs_diff_eq!(p.gamma[t * 2 + j], expect[t][j], epsilon = 5e-5);
            }
        }
    }

    #[test]
    fn log_space_fallback_agrees() {
        let lik = [[0.9, 0.2], [0.9, 0.2], [0.1, 0.8], [0.9, 0.2], [0.9, 0.2]];
        let lb: Vec<f64> = lik.iter().flatten().map(|p: &f64| p.ln()).collect();
        let (start, trans) = ([0.5, 0.5], [0.7, 0.3, 0.3, 0.7]);
        let mut g1 = vec![0.0; 10];
        let mut g2 = vec![0.0; 10];
        let mut x1 = vec![0.0; 4];
        let mut x2 = vec![0.0; 4];
        let l1 = fb_core(&start, &trans, &lb, 2, &mut FbWork::default(), &mut g1, Some(&mut x1));
        let l2 = fb_log_space(&start, &trans, &lb, 2, Some(&mut g2), Some(&mut x2));
        assert_abs_diff_eq!(l1, l2, epsilon = 1e-12);
        for k in 0..10 {
            assert_abs_diff_eq!(g1[k], g2[k], epsilon = 1e-12);
        }
        for k in 0..4 {
            assert_abs_diff_eq!(x1[k], x2[k], epsilon = 1e-12);
        }
        // ξ sums to T − 1.
        assert_abs_diff_eq!(x1.iter().sum::<f64>(), 4.0, epsilon = 1e-12);
    }

    #[test]
    fn hard_zero_transitions_use_fallback() {
        // Left-right chain forced into state 1 whose emission is ~e^-2000 below state 0's.
        let start = [1.0, 0.0];
        let trans = [0.0, 1.0, 0.0, 1.0];
        let lb = [0.0, -1.0, 0.0, -2000.0, 0.0, -2000.0];
        let p = forward_backward(&start, &trans, &lb).unwrap();
        assert_abs_diff_eq!(p.log_likelihood, -4000.0, epsilon = 1e-9);
        assert_abs_diff_eq!(p.gamma[3], 1.0, epsilon = 1e-12);
    }

    #[test]
    fn invalid_inputs() {
        assert!(forward_backward(&[0.5, 0.4], &[1.0, 0.0, 0.0, 1.0], &[0.0, 0.0]).is_err());
        assert!(forward_backward(&[0.5, 0.5], &[1.0, 0.0, 0.0], &[0.0, 0.0]).is_err());
        assert!(forward_backward(&[0.5, 0.5], &[1.0, 0.0, 0.0, 1.0], &[0.0]).is_err());
        assert!(forward_backward(&[0.5, 0.5], &[1.0, 0.0, 0.0, 1.0], &[0.0, f64::NAN]).is_err());
        assert!(forward_backward(&[], &[], &[]).is_err());
    }

    fn normalised(v: Vec<f64>) -> Vec<f64> {
        let s: f64 = v.iter().sum();
        v.into_iter().map(|x| x / s).collect()
    }

    proptest! {
        /// The scaled fast path equals exact log-space recursions and γ rows sum to one, for
        /// emissions spanning hundreds of nats (far beyond what raw densities could hold).
        #[test]
        fn scaled_equals_log_space(
            q in 1usize..5,
            t in 1usize..30,
            seed in proptest::collection::vec(0.01f64..1.0, 64),
            lb in proptest::collection::vec(-800.0f64..10.0, 150),
        ) {
            let start = normalised(seed[..q].to_vec());
            let mut trans = Vec::new();
            for i in 0..q {
                trans.extend(normalised(seed[8 + i * q..8 + (i + 1) * q].to_vec()));
            }
            let lb = &lb[..t * q];
            let mut g1 = vec![0.0; t * q];
            let mut g2 = vec![0.0; t * q];
            let mut x1 = vec![0.0; q * q];
            let mut x2 = vec![0.0; q * q];
            let l1 = fb_core(&start, &trans, lb, q, &mut FbWork::default(), &mut g1, Some(&mut x1));
            let l2 = fb_log_space(&start, &trans, lb, q, Some(&mut g2), Some(&mut x2));
            prop_assert!((l1 - l2).abs() <= 1e-9 * l2.abs().max(1.0));
            for k in 0..t * q {
                prop_assert!((g1[k] - g2[k]).abs() < 1e-9);
            }
            for k in 0..q * q {
                prop_assert!((x1[k] - x2[k]).abs() < 1e-8);
            }
            for row in g1.chunks(q) {
                prop_assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            }
        }
    }
}
