//! Viterbi decoding in log space.

use super::error::Result;
use super::forward_backward::check_chain;

/// The most likely state path and its joint log-probability `ln P(x, s*)`.
#[derive(Debug, Clone, PartialEq)]
pub struct ViterbiPath {
    /// `max_s ln P(x, s)`.
    pub log_prob: f64,
    /// The maximising path, one state index per sample.
    pub states: Vec<usize>,
}

/// Viterbi core on log-probabilities (`log_start` Q, `log_trans` Q·Q, `log_b` T·Q). Ties go to
/// the lowest state index, so results are deterministic.
pub(crate) fn viterbi_core(log_start: &[f64], log_trans: &[f64], log_b: &[f64], q: usize) -> ViterbiPath {
    let t_len = log_b.len() / q;
    let mut delta = vec![0.0; q];
    let mut next = vec![0.0; q];
    let mut back = vec![0usize; t_len * q];
    for j in 0..q {
        delta[j] = log_start[j] + log_b[j];
    }
    for t in 1..t_len {
        for j in 0..q {
            let (mut best, mut arg) = (f64::NEG_INFINITY, 0);
            for i in 0..q {
                let v = delta[i] + log_trans[i * q + j];
                if v > best {
                    best = v;
                    arg = i;
                }
            }
            next[j] = best + log_b[t * q + j];
            back[t * q + j] = arg;
        }
        std::mem::swap(&mut delta, &mut next);
    }
    let (mut best, mut arg) = (f64::NEG_INFINITY, 0);
    for (j, &v) in delta.iter().enumerate() {
        if v > best {
            best = v;
            arg = j;
        }
    }
    let mut states = vec![0; t_len];
    states[t_len - 1] = arg;
    for t in (1..t_len).rev() {
        states[t - 1] = back[t * q + states[t]];
    }
    ViterbiPath { log_prob: best, states }
}

/// Viterbi on explicit per-frame log-likelihoods; arguments as in
/// [`forward_backward`](super::forward_backward()).
pub fn viterbi(start: &[f64], trans: &[f64], log_emission: &[f64]) -> Result<ViterbiPath> {
    let q = check_chain(start, trans, log_emission)?;
    let ls: Vec<f64> = start.iter().map(|p| p.ln()).collect();
    let lt: Vec<f64> = trans.iter().map(|p| p.ln()).collect();
    Ok(viterbi_core(&ls, &lt, log_emission, q))
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    /// REFERENCE.md §4 H0.
    #[test]
    fn h0_textbook() {
        let lik = [[0.9, 0.2], [0.9, 0.2], [0.1, 0.8], [0.9, 0.2], [0.9, 0.2]];
        let lb: Vec<f64> = lik.iter().flatten().map(|p: &f64| p.ln()).collect();
        let v = viterbi(&[0.5, 0.5], &[0.7, 0.3, 0.3, 0.7], &lb).unwrap();
        assert_abs_diff_eq!(v.log_prob, -4.459028291034797, epsilon = 1e-12);
        assert_eq!(v.states, vec![0, 0, 1, 0, 0]);
    }

    #[test]
    fn single_sample() {
        let v = viterbi(&[0.2, 0.8], &[0.5, 0.5, 0.5, 0.5], &[0.0, -1.0]).unwrap();
        assert_eq!(v.states, vec![1]);
        assert_abs_diff_eq!(v.log_prob, 0.8f64.ln() - 1.0, epsilon = 1e-15);
    }
}
