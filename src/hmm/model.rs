//! The fitted Gaussian-mixture HMM: construction, Baum–Welch EM, scoring and decoding.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use super::emission::{Emission, cholesky};
use super::error::{HmmError, Result};
use super::forward_backward::{FbWork, Posteriors, check_stochastic, fb_log_space, fb_scaled};
use super::kmeans::kmeans;
use super::params::{CovarianceFloor, CovarianceType, GmmHmmParams, GmmHmmValidParams};
use super::sequence::{Sequence, validate};
use super::viterbi::{ViterbiPath, viterbi_core};

/// All parameters of a GMM-HMM as flat row-major vectors, for construction
/// ([`GmmHmm::from_parts`]) and serialisation (e.g. Parquet list columns). With Q states, M
/// components and D features:
///
/// | field | shape | element |
/// |---|---|---|
/// | `start` | Q | `π_i` |
/// | `transitions` | Q·Q | `A[i·Q + j] = P(s_{t+1} = j \| s_t = i)` |
/// | `weights` | Q·M | `w[i·M + k]` |
/// | `means` | Q·M·D | `μ[(i·M + k)·D + d]` |
/// | `covariances` | full: Q·M·D·D; diagonal: Q·M·D | `Σ[((i·M + k)·D + r)·D + c]`; diagonal `σ²[(i·M + k)·D + d]` |
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GmmHmmParts {
    /// Q.
    pub n_states: usize,
    /// M.
    pub n_mix: usize,
    /// D.
    pub n_features: usize,
    /// Covariance shape, which decides the length of `covariances`.
    pub covariance_type: CovarianceType,
    /// Initial state distribution (Q).
    pub start: Vec<f64>,
    /// Transition matrix (Q·Q, rows sum to 1).
    pub transitions: Vec<f64>,
    /// Mixture weights (Q·M, rows sum to 1).
    pub weights: Vec<f64>,
    /// Component means (Q·M·D).
    pub means: Vec<f64>,
    /// Component covariances (Q·M·D·D or Q·M·D).
    pub covariances: Vec<f64>,
}

/// The training record of one restart.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RestartReport {
    /// Restart index (also the ChaCha stream of its initialisation).
    pub restart: usize,
    /// Log-likelihood of the training data at the E-step of each iteration, i.e. under the
    /// parameters *before* that iteration's M-step (the toolbox's `LL` vector).
    pub log_likelihoods: Vec<f64>,
    /// Whether the relative-tolerance criterion stopped the run before `max_iter`.
    pub converged: bool,
    /// Log-likelihood of the training data under the final parameters (after the last M-step);
    /// the best restart is chosen by this. `-inf` if the restart failed.
    pub final_log_likelihood: f64,
    /// Why the restart failed, if it did (its model is then discarded).
    pub error: Option<String>,
}

/// The training record of a fit: one [`RestartReport`] per restart.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct FitReport {
    /// All restarts, in order.
    pub restarts: Vec<RestartReport>,
    /// Index of the kept restart.
    pub best_restart: usize,
}

impl FitReport {
    /// The kept restart's report.
    pub fn best(&self) -> &RestartReport {
        &self.restarts[self.best_restart]
    }
}

/// A Gaussian-mixture hidden Markov model with Q states, M components per state and D features.
///
/// Built by [`GmmHmmValidParams::fit`] (k-means++ initialisation, seeded restarts, Baum–Welch in
/// log space) or from explicit parameters with [`GmmHmm::from_parts`]. Scoring methods take a
/// [`Sequence`] (row-major T·D view). The type is `Send + Sync`: train label models in parallel
/// with rayon, one model per task. Serialises through [`GmmHmmParts`] (the fit report is not
/// serialised).
///
/// ```
/// use drilltwin::hmm::{GmmHmm, GmmHmmParams, Sequence};
/// // Two regimes, 1 feature.
/// let data: Vec<f64> = (0..200).map(|t| if (t / 25) % 2 == 0 { 0.0 } else { 5.0 } + 0.1 * (t as f64).sin()).collect();
/// let seq = Sequence::new(&data, 1)?;
/// let model = GmmHmm::params().n_states(2).n_mix(1).fit(&[seq])?;
/// assert!(model.mean_log_likelihood(&seq)?.is_finite());
/// let path = model.viterbi(&seq)?;
/// assert_ne!(path.states[0], path.states[30]);
/// # Ok::<(), drilltwin::hmm::HmmError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "GmmHmmParts", into = "GmmHmmParts")]
pub struct GmmHmm {
    q: usize,
    m: usize,
    d: usize,
    cov_type: CovarianceType,
    start: Vec<f64>,
    trans: Vec<f64>,
    weights: Vec<f64>,
    means: Vec<f64>,
    covs: Vec<f64>,
    // Caches derived from the parameters above, rebuilt by `refresh`.
    emission: Emission,
    log_start: Vec<f64>,
    log_trans: Vec<f64>,
    report: Option<FitReport>,
}

impl TryFrom<GmmHmmParts> for GmmHmm {
    type Error = HmmError;
    fn try_from(p: GmmHmmParts) -> Result<Self> {
        GmmHmm::from_parts(p)
    }
}

impl From<GmmHmm> for GmmHmmParts {
    fn from(m: GmmHmm) -> Self {
        m.to_parts()
    }
}

/// Per-sequence scratch for emissions and forward–backward, sized for the longest sequence
/// once, so the EM and scoring loops never allocate per sample or per sequence.
#[derive(Debug, Default)]
struct SeqBuffers {
    b: Vec<f64>,
    offset: Vec<f64>,
    ratio: Vec<f64>,
    gamma: Vec<f64>,
    log_b: Vec<f64>,
    fb: FbWork,
}

impl SeqBuffers {
    fn new(max_t: usize, q: usize, m: usize) -> Self {
        Self {
            b: vec![0.0; max_t * q],
            offset: vec![0.0; max_t],
            ratio: vec![0.0; max_t * q * m],
            gamma: vec![0.0; max_t * q],
            log_b: Vec::new(),
            fb: FbWork::default(),
        }
    }
}

/// Expected sufficient statistics of one E-step. Second moments are taken about the *current*
/// means `μ_old` (shift `δ = μ_new − μ_old`), which turns the exact-ML covariance into one pass:
/// `Σ_new = S/N − δδᵀ` with `S = Σ_t r_t (x_t − μ_old)(x_t − μ_old)ᵀ` (parallel-axis theorem).
/// The shift keeps the subtraction well conditioned because `μ_old` lies near the data of the
/// component; hmmlearn 0.3.3 omits the `δδᵀ` term (its known defect).
#[derive(Debug, Default)]
struct Stats {
    start: Vec<f64>,
    trans: Vec<f64>,
    wsum: Vec<f64>,
    lin: Vec<f64>,
    quad: Vec<f64>,
    /// Scratch: one sample's deviations (runtime D), or a window's (T·D) in the fixed kernels.
    diff: Vec<f64>,
    /// Scratch: a window's responsibilities of one component (fixed kernels).
    resp: Vec<f64>,
}

/// Reusable EM buffers for a batch of sequences (allocated once per fit).
#[derive(Debug, Default)]
struct EmWork {
    buf: SeqBuffers,
    stats: Stats,
}

impl EmWork {
    fn new(seqs: &[Sequence<'_>], q: usize, m: usize, d: usize, cov_len: usize) -> Self {
        let max_t = seqs.iter().map(|s| s.len()).max().unwrap_or(0);
        Self {
            buf: SeqBuffers::new(max_t, q, m),
            stats: Stats {
                start: vec![0.0; q],
                trans: vec![0.0; q * q],
                wsum: vec![0.0; q * m],
                lin: vec![0.0; q * m * d],
                quad: vec![0.0; cov_len],
                diff: vec![0.0; d],
                resp: Vec::new(),
            },
        }
    }
}

/// Per-feature mean and (population) variance of the pooled samples, two-pass for accuracy.
fn pooled_moments(seqs: &[Sequence<'_>], d: usize) -> (Vec<f64>, Vec<f64>) {
    let mut mean = vec![0.0; d];
    let mut n = 0usize;
    for s in seqs {
        for x in s.data().chunks_exact(d) {
            for (m, v) in mean.iter_mut().zip(x) {
                *m += v;
            }
        }
        n += s.len();
    }
    for m in &mut mean {
        *m /= n as f64;
    }
    let mut var = vec![0.0; d];
    for s in seqs {
        for x in s.data().chunks_exact(d) {
            for j in 0..d {
                let e = x[j] - mean[j];
                var[j] += e * e;
            }
        }
    }
    for v in &mut var {
        *v /= n as f64;
    }
    (mean, var)
}

fn relative_change(prev: f64, cur: f64) -> f64 {
    // Murphy's em_converged: |Δ| / mean(|f|, |f_prev|), with eps against 0/0.
    (cur - prev).abs() / ((cur.abs() + prev.abs() + f64::EPSILON) / 2.0)
}

impl GmmHmm {
    /// Default hyper-parameters (the thesis's Q = 4, M = 2, full covariance, 40 iterations).
    pub fn params() -> GmmHmmParams {
        GmmHmmParams::new()
    }

    /// Builds a model from explicit parameters (shapes in [`GmmHmmParts`]). Probability rows
    /// must be non-negative and sum to 1 within 1e-6 (rows off by more than 1e-12 are
    /// renormalised); full covariances must be symmetric (relative 1e-10) and positive
    /// definite, diagonal variances positive. Zeros in π, A or the weights are allowed
    /// (structural zeros, e.g. a left-right chain).
    pub fn from_parts(p: GmmHmmParts) -> Result<Self> {
        let bad = |field, reason: String| Err(HmmError::InvalidModel { field, reason });
        let (q, m, d) = (p.n_states, p.n_mix, p.n_features);
        if q == 0 {
            return bad("n_states", "must be >= 1".into());
        }
        if m == 0 {
            return bad("n_mix", "must be >= 1".into());
        }
        if d == 0 {
            return bad("n_features", "must be >= 1".into());
        }
        let cov_len = match p.covariance_type {
            CovarianceType::Full => q * m * d * d,
            CovarianceType::Diagonal => q * m * d,
        };
        for (field, len, want) in [
            ("start", p.start.len(), q),
            ("transitions", p.transitions.len(), q * q),
            ("weights", p.weights.len(), q * m),
            ("means", p.means.len(), q * m * d),
            ("covariances", p.covariances.len(), cov_len),
        ] {
            if len != want {
                return bad(field, format!("length {len} but {want} was expected (see GmmHmmParts for shapes)"));
            }
        }
        check_stochastic("start", &p.start, q)?;
        check_stochastic("transitions", &p.transitions, q)?;
        check_stochastic("weights", &p.weights, m)?;
        if p.means.iter().any(|v| !v.is_finite()) {
            return bad("means", "contains a non-finite value".into());
        }
        if p.covariances.iter().any(|v| !v.is_finite()) {
            return bad("covariances", "contains a non-finite value".into());
        }
        if p.covariance_type == CovarianceType::Full {
            for (c, s) in p.covariances.chunks(d * d).enumerate() {
                for r in 0..d {
                    for k in 0..r {
                        let (a, b) = (s[r * d + k], s[k * d + r]);
                        if (a - b).abs() > 1e-10 * (a.abs() + b.abs()).max(1e-300) {
                            return bad(
                                "covariances",
                                format!("state {}, component {} is not symmetric", c / m, c % m),
                            );
                        }
                    }
                }
            }
        }
        let mut model = Self {
            q,
            m,
            d,
            cov_type: p.covariance_type,
            start: p.start,
            trans: p.transitions,
            weights: p.weights,
            means: p.means,
            covs: p.covariances,
            // Placeholder; `refresh` below builds the real cache from the validated parameters.
            emission: Emission::new(1, 1, 1, CovarianceType::Diagonal, &[1.0], &[0.0], &[1.0])?,
            log_start: Vec::new(),
            log_trans: Vec::new(),
            report: None,
        };
        for (v, len) in [(&mut model.start, q), (&mut model.trans, q), (&mut model.weights, m)] {
            for row in v.chunks_mut(len) {
                // Only touch rows that are visibly off, so that serialising and rebuilding a
                // model is bit-exact.
                let s: f64 = row.iter().sum();
                if (s - 1.0).abs() > 1e-12 {
                    row.iter_mut().for_each(|p| *p /= s);
                }
            }
        }
        model.refresh()?;
        Ok(model)
    }

    /// Rebuilds the caches (Cholesky factors, log normalisers, log π, log A).
    fn refresh(&mut self) -> Result<()> {
        self.emission = Emission::new(self.q, self.m, self.d, self.cov_type, &self.weights, &self.means, &self.covs)?;
        self.log_start = self.start.iter().map(|p| p.ln()).collect();
        self.log_trans = self.trans.iter().map(|p| p.ln()).collect();
        Ok(())
    }

    /// All parameters as flat vectors (see [`GmmHmmParts`] for shapes).
    pub fn to_parts(&self) -> GmmHmmParts {
        GmmHmmParts {
            n_states: self.q,
            n_mix: self.m,
            n_features: self.d,
            covariance_type: self.cov_type,
            start: self.start.clone(),
            transitions: self.trans.clone(),
            weights: self.weights.clone(),
            means: self.means.clone(),
            covariances: self.covs.clone(),
        }
    }

    /// Number of states Q.
    pub fn n_states(&self) -> usize {
        self.q
    }
    /// Number of mixture components per state M.
    pub fn n_mix(&self) -> usize {
        self.m
    }
    /// Number of features D.
    pub fn n_features(&self) -> usize {
        self.d
    }
    /// Covariance shape.
    pub fn covariance_type(&self) -> CovarianceType {
        self.cov_type
    }
    /// Initial distribution π (Q).
    pub fn start(&self) -> &[f64] {
        &self.start
    }
    /// Transition matrix A (Q·Q row-major, `A[i·Q + j] = P(j | i)`).
    pub fn transitions(&self) -> &[f64] {
        &self.trans
    }
    /// Mixture weights (Q·M row-major).
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }
    /// Component means (Q·M·D row-major).
    pub fn means(&self) -> &[f64] {
        &self.means
    }
    /// Component covariances (full: Q·M·D·D, diagonal: Q·M·D; row-major).
    pub fn covariances(&self) -> &[f64] {
        &self.covs
    }
    /// The training record if the model came from `fit` or `refine`.
    pub fn fit_report(&self) -> Option<&FitReport> {
        self.report.as_ref()
    }

    fn cov_len(&self) -> usize {
        match self.cov_type {
            CovarianceType::Full => self.q * self.m * self.d * self.d,
            CovarianceType::Diagonal => self.q * self.m * self.d,
        }
    }

    /// Forward–backward of one sequence into `buf`: scaled fast path on `scaled_emissions`,
    /// exact log-space fallback if a scaling constant collapses. With `posteriors`, γ goes to
    /// `buf.gamma`; with `xi` (EM), the within-state component posteriors also stay in
    /// `buf.ratio` and the ξ counts are added to `xi`. Without either, only the forward pass
    /// runs (scoring).
    fn forward_backward_into(
        &self,
        x: &[f64],
        buf: &mut SeqBuffers,
        posteriors: bool,
        mut xi: Option<&mut [f64]>,
    ) -> f64 {
        let q = self.q;
        let t = x.len() / self.d;
        self.emission.scaled_emissions(
            x,
            &mut buf.b[..t * q],
            &mut buf.offset[..t],
            &mut buf.ratio[..t * q * self.m],
            xi.is_some(),
        );
        let posteriors = posteriors || xi.is_some();
        let fast = fb_scaled(
            &self.start,
            &self.trans,
            &buf.b[..t * q],
            &buf.offset[..t],
            &mut buf.fb,
            posteriors.then_some(&mut buf.gamma[..t * q]),
            xi.as_deref_mut(),
        );
        match fast {
            Some(ll) => ll,
            None => {
                buf.log_b.resize(t * q, 0.0);
                self.emission.log_emissions(x, &mut buf.log_b);
                let gamma = posteriors.then_some(&mut buf.gamma[..t * q]);
                fb_log_space(&self.start, &self.trans, &buf.log_b, q, gamma, xi)
            }
        }
    }

    /// E-step over the batch: accumulates the expected sufficient statistics into `w.stats` and
    /// returns the total log-likelihood under the current parameters.
    fn e_step(&self, seqs: &[Sequence<'_>], w: &mut EmWork) -> f64 {
        let q = self.q;
        let st = &mut w.stats;
        for v in [&mut st.start, &mut st.trans, &mut st.wsum, &mut st.lin, &mut st.quad] {
            v.fill(0.0);
        }
        let mut total = 0.0;
        for seq in seqs {
            let t = seq.len();
            total += self.forward_backward_into(seq.data(), &mut w.buf, true, Some(&mut st.trans));
            for j in 0..q {
                st.start[j] += w.buf.gamma[j];
            }
            let (gamma, ratio) = (&w.buf.gamma[..t * q], &w.buf.ratio[..t * q * self.m]);
            let x = seq.data();
            let full = self.cov_type == CovarianceType::Full;
            dispatch_dim!(self.d, D => {
                if full {
                    self.accumulate_fixed::<D, true>(x, gamma, ratio, st)
                } else {
                    self.accumulate_fixed::<D, false>(x, gamma, ratio, st)
                }
            }, _ => self.accumulate(x, gamma, ratio, st));
        }
        total
    }

    /// [`accumulate`](Self::accumulate) for a compile-time D, component-major, bit-for-bit the
    /// same sums.
    ///
    /// Per component it first writes the responsibilities `r_t` and the deviations
    /// `x_t − μ` of the window (one pass), then sweeps the window once per pair of rows `i` of
    /// the scatter matrix, adding `(r_t·diff_t[i])·diff_t` to two D-long accumulators. Each
    /// accumulator entry still sums over `t` in order, exactly as the one-sample-at-a-time
    /// loop, but the D entries of a row are independent lanes the compiler packs into SIMD
    /// registers, and only two rows are live at once (the whole triangle of D = 8 does not fit
    /// in the registers). The lower triangle is computed and discarded: that costs fewer
    /// cycles than the ragged loops of an exact triangle.
    #[inline(always)]
    fn accumulate_fixed<const D: usize, const FULL: bool>(
        &self,
        x: &[f64],
        gamma: &[f64],
        ratio: &[f64],
        st: &mut Stats,
    ) {
        let (q, m) = (self.q, self.m);
        let t_len = x.len() / D;
        st.diff.resize(t_len * D, 0.0);
        st.resp.resize(t_len, 0.0);
        for j in 0..q {
            for k in 0..m {
                let c = j * m + k;
                let mut mu = [0.0; D];
                mu.copy_from_slice(&self.means[c * D..(c + 1) * D]);
                let mut w = 0.0;
                let mut lin = [0.0; D];
                let (diff, resp) = (&mut st.diff[..t_len * D], &mut st.resp[..t_len]);
                for (t, (xt, dt)) in x.chunks_exact(D).zip(diff.chunks_exact_mut(D)).enumerate() {
                    let r = gamma[t * q + j] * ratio[(t * q + j) * m + k];
                    resp[t] = r;
                    w += r;
                    for i in 0..D {
                        dt[i] = xt[i] - mu[i];
                        lin[i] += r * dt[i];
                    }
                }
                st.wsum[c] += w;
                for i in 0..D {
                    st.lin[c * D + i] += lin[i];
                }
                if FULL {
                    let quad = &mut st.quad[c * D * D..(c + 1) * D * D];
                    let mut i = 0;
                    while i + 1 < D {
                        let (mut a, mut b) = ([0.0; D], [0.0; D]);
                        for (dt, &r) in diff.chunks_exact(D).zip(resp.iter()) {
                            let (ra, rb) = (r * dt[i], r * dt[i + 1]);
                            for k2 in 0..D {
                                a[k2] += ra * dt[k2];
                                b[k2] += rb * dt[k2];
                            }
                        }
                        for k2 in i..D {
                            quad[i * D + k2] += a[k2];
                        }
                        for k2 in i + 1..D {
                            quad[(i + 1) * D + k2] += b[k2];
                        }
                        i += 2;
                    }
                    if i < D {
                        let mut a = [0.0; D];
                        for (dt, &r) in diff.chunks_exact(D).zip(resp.iter()) {
                            let ra = r * dt[i];
                            for k2 in 0..D {
                                a[k2] += ra * dt[k2];
                            }
                        }
                        quad[i * D + i] += a[i];
                    }
                } else {
                    let mut a = [0.0; D];
                    for (dt, &r) in diff.chunks_exact(D).zip(resp.iter()) {
                        for i in 0..D {
                            a[i] += r * dt[i] * dt[i];
                        }
                    }
                    for i in 0..D {
                        st.quad[c * D + i] += a[i];
                    }
                }
            }
        }
    }

    /// Adds one sequence's responsibilities `r = γ_t(j) · ratio_t(j, k)` and their first and
    /// second moments about the current means (upper triangle for full covariances).
    fn accumulate(&self, x: &[f64], gamma: &[f64], ratio: &[f64], st: &mut Stats) {
        let (q, m, d) = (self.q, self.m, self.d);
        let full = self.cov_type == CovarianceType::Full;
        let diff = &mut st.diff[..d];
        for (t, xt) in x.chunks_exact(d).enumerate() {
            let xt = &xt[..d];
            for j in 0..q {
                let g = gamma[t * q + j];
                if g == 0.0 {
                    continue;
                }
                for k in 0..m {
                    let c = j * m + k;
                    let r = g * ratio[(t * q + j) * m + k];
                    if r == 0.0 {
                        continue;
                    }
                    st.wsum[c] += r;
                    let mu = &self.means[c * d..(c + 1) * d];
                    let lin = &mut st.lin[c * d..(c + 1) * d];
                    for i in 0..d {
                        diff[i] = xt[i] - mu[i];
                        lin[i] += r * diff[i];
                    }
                    if full {
                        let quad = &mut st.quad[c * d * d..(c + 1) * d * d];
                        for i in 0..d {
                            let ri = r * diff[i];
                            for k2 in i..d {
                                quad[i * d + k2] += ri * diff[k2];
                            }
                        }
                    } else {
                        let quad = &mut st.quad[c * d..(c + 1) * d];
                        for i in 0..d {
                            quad[i] += r * diff[i] * diff[i];
                        }
                    }
                }
            }
        }
    }

    /// M-step from the E-step statistics in `w`; `floor` is the per-feature diagonal addition.
    /// On error (a covariance that is not positive definite) the model is left exactly as it
    /// was before the call, so `em_step`/`refine` never leave a half-updated model behind.
    fn m_step(&mut self, w: &EmWork, floor: &[f64]) -> Result<()> {
        // Snapshot for rollback; a few hundred floats per iteration.
        let saved =
            (self.means.clone(), self.covs.clone(), self.start.clone(), self.trans.clone(), self.weights.clone());
        let result = self.m_step_in_place(w, floor);
        if result.is_err() {
            // `refresh` failed before replacing any cache, so restoring the parameters
            // restores a consistent model.
            (self.means, self.covs, self.start, self.trans, self.weights) = saved;
        }
        result
    }

    fn m_step_in_place(&mut self, w: &EmWork, floor: &[f64]) -> Result<()> {
        let (q, m, d) = (self.q, self.m, self.d);
        let full = self.cov_type == CovarianceType::Full;
        let st = &w.stats;
        let mut delta = vec![0.0; d];
        for c in 0..q * m {
            // A component with less than ~1e-16 expected samples carries no information: it
            // keeps its previous mean and covariance instead of dividing 0 by 0.
            if st.wsum[c] <= f64::EPSILON {
                continue;
            }
            let inv = 1.0 / st.wsum[c];
            for i in 0..d {
                delta[i] = st.lin[c * d + i] * inv;
                self.means[c * d + i] += delta[i];
            }
            if full {
                let quad = &st.quad[c * d * d..(c + 1) * d * d];
                let cov = &mut self.covs[c * d * d..(c + 1) * d * d];
                for i in 0..d {
                    for k in i..d {
                        let v = quad[i * d + k] * inv - delta[i] * delta[k];
                        cov[i * d + k] = v;
                        cov[k * d + i] = v;
                    }
                    cov[i * d + i] += floor[i];
                }
            } else {
                for i in 0..d {
                    self.covs[c * d + i] = st.quad[c * d + i] * inv - delta[i] * delta[i] + floor[i];
                }
            }
        }
        // π, A, weights: normalised expected counts; an unvisited row keeps its old values.
        let s: f64 = st.start.iter().sum();
        if s > 0.0 {
            for j in 0..q {
                self.start[j] = st.start[j] / s;
            }
        }
        for i in 0..q {
            let row = &st.trans[i * q..(i + 1) * q];
            let s: f64 = row.iter().sum();
            if s > 0.0 {
                for j in 0..q {
                    self.trans[i * q + j] = row[j] / s;
                }
            }
            let ws = &st.wsum[i * m..(i + 1) * m];
            let s: f64 = ws.iter().sum();
            if s > 0.0 {
                for k in 0..m {
                    self.weights[i * m + k] = ws[k] / s;
                }
            }
        }
        self.refresh()
    }

    fn check_batch(&self, seqs: &[Sequence<'_>]) -> Result<usize> {
        validate(seqs, Some(self.d)).map(|(_, n)| n)
    }

    /// Runs exactly one Baum–Welch iteration (E-step then M-step) on `seqs` with the given
    /// covariance floor (a relative floor uses the variance of `seqs`). Returns the
    /// log-likelihood under the parameters *before* the step; call
    /// [`total_log_likelihood`](Self::total_log_likelihood) for the value after it. On error
    /// the model is unchanged.
    pub fn em_step(&mut self, seqs: &[Sequence<'_>], floor: CovarianceFloor) -> Result<f64> {
        self.check_batch(seqs)?;
        let (_, var) = pooled_moments(seqs, self.d);
        let floor = floor.resolve(&var);
        let mut w = EmWork::new(seqs, self.q, self.m, self.d, self.cov_len());
        let ll = self.e_step(seqs, &mut w);
        if !ll.is_finite() {
            return Err(HmmError::Numerical { stage: "EM step".into(), detail: format!("log-likelihood is {ll}") });
        }
        self.m_step(&w, &floor)?;
        Ok(ll)
    }

    /// Runs EM from the current parameters with `params`'s floor, `max_iter` and `tol` (its
    /// `n_states`, `n_mix` and `covariance_type` must match the model; restarts and seed are
    /// ignored). Returns the training record and also stores it as the model's fit report. On
    /// error the model keeps the (consistent) parameters of its last successful iteration.
    pub fn refine(&mut self, seqs: &[Sequence<'_>], params: &GmmHmmValidParams) -> Result<RestartReport> {
        if (params.n_states(), params.n_mix(), params.covariance_type()) != (self.q, self.m, self.cov_type) {
            return Err(HmmError::InvalidParam {
                name: "n_states",
                reason: "n_states, n_mix and covariance_type must match the model being refined".into(),
            });
        }
        self.check_batch(seqs)?;
        let (_, var) = pooled_moments(seqs, self.d);
        let floor = params.covariance_floor().resolve(&var);
        let (rep, err) = self.run_em(seqs, &floor, params.max_iter(), params.tol(), 0);
        if let Some(e) = err {
            return Err(e);
        }
        self.report = Some(FitReport { restarts: vec![rep.clone()], best_restart: 0 });
        Ok(rep)
    }

    /// EM from the current parameters. Always returns the training record (with the curve up
    /// to a failure, if any) and the error that stopped it.
    fn run_em(
        &mut self,
        seqs: &[Sequence<'_>],
        floor: &[f64],
        max_iter: usize,
        tol: f64,
        restart: usize,
    ) -> (RestartReport, Option<HmmError>) {
        let mut w = EmWork::new(seqs, self.q, self.m, self.d, self.cov_len());
        let mut rep = RestartReport {
            restart,
            log_likelihoods: Vec::with_capacity(max_iter),
            converged: false,
            final_log_likelihood: f64::NEG_INFINITY,
            error: None,
        };
        let fail = |mut rep: RestartReport, e: HmmError| {
            rep.error = Some(e.to_string());
            (rep, Some(e))
        };
        for it in 0..max_iter {
            let ll = self.e_step(seqs, &mut w);
            if !ll.is_finite() {
                let e = HmmError::Numerical {
                    stage: format!("EM iteration {it}"),
                    detail: format!("log-likelihood is {ll}"),
                };
                return fail(rep, e);
            }
            let prev = rep.log_likelihoods.last().copied();
            rep.log_likelihoods.push(ll);
            if let Err(e) = self.m_step(&w, floor) {
                return fail(rep, e);
            }
            if let Some(prev) = prev
                && relative_change(prev, ll) < tol
            {
                rep.converged = true;
                break;
            }
        }
        rep.final_log_likelihood = self.e_step(seqs, &mut w);
        if !rep.final_log_likelihood.is_finite() {
            let e = HmmError::Numerical {
                stage: "final scoring".into(),
                detail: format!("log-likelihood is {}", rep.final_log_likelihood),
            };
            return fail(rep, e);
        }
        (rep, None)
    }

    /// Initial model for one restart: k-means++ on standardised pooled samples (Q·M clusters,
    /// cluster `c` → state `c mod Q`, component `c div Q`), cluster means and covariances in raw
    /// units plus the floor, random normalised π and A rows (as the toolbox's
    /// `normalise(rand)`), uniform weights.
    fn initialise(
        params: &GmmHmmValidParams,
        pooled: &[f64],
        std_pooled: &[f64],
        var: &[f64],
        floor: &[f64],
        d: usize,
        rng: &mut ChaCha8Rng,
    ) -> Result<Self> {
        let (q, m) = (params.n_states(), params.n_mix());
        let k = q * m;
        let n = pooled.len() / d;
        let km = kmeans(std_pooled, d, k, params.kmeans_max_iter(), rng);
        // An exact-ML run still needs a non-singular start: floor the initial covariances by
        // 1e-6 · var in that case.
        let init_floor: Vec<f64> = if floor.iter().all(|&f| f == 0.0) {
            CovarianceFloor::Relative { factor: 1e-6 }.resolve(var)
        } else {
            floor.to_vec()
        };
        let mut counts = vec![0usize; k];
        let mut sums = vec![0.0; k * d];
        for i in 0..n {
            let c = km.labels[i];
            counts[c] += 1;
            for j in 0..d {
                sums[c * d + j] += pooled[i * d + j];
            }
        }
        let full = params.covariance_type() == CovarianceType::Full;
        let mut means = vec![0.0; k * d];
        let mut covs = vec![0.0; if full { k * d * d } else { k * d }];
        let comp = |c: usize| (c % q) * m + c / q;
        for c in 0..k {
            let cc = comp(c);
            for j in 0..d {
                means[cc * d + j] = sums[c * d + j] / counts[c].max(1) as f64;
            }
        }
        let mut scatter = vec![0.0; k * d * d];
        for i in 0..n {
            let c = km.labels[i];
            let cc = comp(c);
            let x = &pooled[i * d..(i + 1) * d];
            for a in 0..d {
                for b in 0..d {
                    scatter[c * d * d + a * d + b] += (x[a] - means[cc * d + a]) * (x[b] - means[cc * d + b]);
                }
            }
        }
        for c in 0..k {
            let cc = comp(c);
            let cnt = counts[c];
            let mut cov = vec![0.0; d * d];
            if cnt >= 2 {
                for e in 0..d * d {
                    cov[e] = scatter[c * d * d + e] / cnt as f64;
                }
            } else {
                // A singleton cluster has no spread of its own: use the pooled variances.
                for a in 0..d {
                    cov[a * d + a] = var[a];
                }
            }
            for a in 0..d {
                cov[a * d + a] += init_floor[a];
            }
            if full && cholesky(&cov, d).is_none() {
                // Rank-deficient cluster (e.g. collinear points): fall back to its diagonal.
                for a in 0..d {
                    for b in 0..d {
                        if a != b {
                            cov[a * d + b] = 0.0;
                        }
                    }
                }
            }
            if full {
                covs[cc * d * d..(cc + 1) * d * d].copy_from_slice(&cov);
            } else {
                for a in 0..d {
                    covs[cc * d + a] = cov[a * d + a];
                }
            }
        }
        let mut random_rows = |len: usize, rows: usize| -> Vec<f64> {
            let mut v: Vec<f64> = (0..len * rows).map(|_| rng.random::<f64>() + 1e-6).collect();
            for row in v.chunks_mut(len) {
                let s: f64 = row.iter().sum();
                row.iter_mut().for_each(|p| *p /= s);
            }
            v
        };
        let start = random_rows(q, 1);
        let transitions = random_rows(q, q);
        GmmHmm::from_parts(GmmHmmParts {
            n_states: q,
            n_mix: m,
            n_features: d,
            covariance_type: params.covariance_type(),
            start,
            transitions,
            weights: vec![1.0 / m as f64; q * m],
            means,
            covariances: covs,
        })
    }

    /// Draws one sequence of `t_len` samples from the model (seeded ChaCha8, so the same seed
    /// gives the same data). Returns the row-major `t_len x D` samples and the hidden states.
    /// Meant for synthetic tests and parameter-recovery checks.
    pub fn sample(&self, t_len: usize, seed: u64) -> (Vec<f64>, Vec<usize>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (q, m, d) = (self.q, self.m, self.d);
        let draw = |p: &[f64], rng: &mut ChaCha8Rng| {
            let u: f64 = rng.random();
            let mut acc = 0.0;
            for (i, &pi) in p.iter().enumerate() {
                acc += pi;
                if u < acc {
                    return i;
                }
            }
            // Rounding left u above the total: take the last state that is possible at all.
            p.iter().rposition(|&pi| pi > 0.0).unwrap_or(0)
        };
        // Lower Cholesky factors (the cached ones hold inverse diagonals).
        let factors: Vec<Vec<f64>> = (0..q * m)
            .map(|c| match self.cov_type {
                CovarianceType::Full => {
                    cholesky(&self.covs[c * d * d..(c + 1) * d * d], d).unwrap_or_else(|| vec![0.0; d * d])
                }
                CovarianceType::Diagonal => {
                    let mut l = vec![0.0; d * d];
                    for i in 0..d {
                        l[i * d + i] = self.covs[c * d + i].sqrt();
                    }
                    l
                }
            })
            .collect();
        let mut x = Vec::with_capacity(t_len * d);
        let mut states = Vec::with_capacity(t_len);
        let mut z = vec![0.0; d];
        let mut s = 0;
        for t in 0..t_len {
            s = if t == 0 { draw(&self.start, &mut rng) } else { draw(&self.trans[s * q..(s + 1) * q], &mut rng) };
            states.push(s);
            let c = s * m + draw(&self.weights[s * m..(s + 1) * m], &mut rng);
            for zi in z.iter_mut() {
                *zi = StandardNormal.sample(&mut rng);
            }
            let l = &factors[c];
            for i in 0..d {
                let v: f64 = (0..=i).map(|j| l[i * d + j] * z[j]).sum();
                x.push(self.means[c * d + i] + v);
            }
        }
        (x, states)
    }

    // ---- scoring -------------------------------------------------------------------------

    fn log_b_of(&self, seq: &Sequence<'_>) -> Result<Vec<f64>> {
        self.check_batch(std::slice::from_ref(seq))?;
        let mut log_b = vec![0.0; seq.len() * self.q];
        self.emission.log_emissions(seq.data(), &mut log_b);
        Ok(log_b)
    }

    /// Per-frame state log-likelihoods `ln b_j(x_t)` (T·Q row-major).
    pub fn log_emission(&self, seq: &Sequence<'_>) -> Result<Vec<f64>> {
        self.log_b_of(seq)
    }

    /// `ln P(x)` of one sequence.
    pub fn log_likelihood(&self, seq: &Sequence<'_>) -> Result<f64> {
        self.total_log_likelihood(std::slice::from_ref(seq))
    }

    /// Per-sample mean log-likelihood `ln P(x) / T`, comparable across window lengths (the
    /// thesis's classification score).
    pub fn mean_log_likelihood(&self, seq: &Sequence<'_>) -> Result<f64> {
        Ok(self.log_likelihood(seq)? / seq.len() as f64)
    }

    /// Sum of `ln P(x)` over independent sequences (the chain restarts at each sequence).
    pub fn total_log_likelihood(&self, seqs: &[Sequence<'_>]) -> Result<f64> {
        self.check_batch(seqs)?;
        let max_t = seqs.iter().map(|s| s.len()).max().unwrap_or(0);
        let mut buf = SeqBuffers::new(max_t, self.q, self.m);
        Ok(seqs.iter().map(|s| self.forward_backward_into(s.data(), &mut buf, false, None)).sum())
    }

    /// Log-likelihood and state posteriors γ (T·Q row-major) of one sequence.
    pub fn predict_proba(&self, seq: &Sequence<'_>) -> Result<Posteriors> {
        self.check_batch(std::slice::from_ref(seq))?;
        let mut buf = SeqBuffers::new(seq.len(), self.q, self.m);
        let ll = self.forward_backward_into(seq.data(), &mut buf, true, None);
        buf.gamma.truncate(seq.len() * self.q);
        Ok(Posteriors { log_likelihood: ll, gamma: buf.gamma })
    }

    /// Most likely state path and `ln P(x, s*)`.
    pub fn viterbi(&self, seq: &Sequence<'_>) -> Result<ViterbiPath> {
        let log_b = self.log_b_of(seq)?;
        Ok(viterbi_core(&self.log_start, &self.log_trans, &log_b, self.q))
    }

    /// Viterbi state path only.
    pub fn predict(&self, seq: &Sequence<'_>) -> Result<Vec<usize>> {
        Ok(self.viterbi(seq)?.states)
    }
}

impl GmmHmmValidParams {
    /// Fits a GMM-HMM to independent sequences: for each restart `r`, k-means++ initialisation
    /// from a ChaCha8 stream `(seed, r)`, then Baum–Welch until the relative tolerance or
    /// `max_iter`; the restart with the best final log-likelihood is kept and all training
    /// curves are in [`GmmHmm::fit_report`]. A restart that fails numerically is recorded and
    /// skipped; if all fail, the last error is returned.
    pub fn fit(&self, seqs: &[Sequence<'_>]) -> Result<GmmHmm> {
        let (d, n) = validate(seqs, None)?;
        let k = self.n_states() * self.n_mix();
        if n < k {
            return Err(HmmError::NotEnoughSamples { needed: k, found: n });
        }
        let (mean, var) = pooled_moments(seqs, d);
        let floor = self.covariance_floor().resolve(&var);
        let mut pooled = Vec::with_capacity(n * d);
        for s in seqs {
            pooled.extend_from_slice(s.data());
        }
        let inv_std: Vec<f64> = var.iter().map(|&v| if v > f64::MIN_POSITIVE { 1.0 / v.sqrt() } else { 0.0 }).collect();
        // Standardised copy for k-means only (a constant feature maps to 0 and is ignored).
        let std_pooled: Vec<f64> =
            pooled.iter().enumerate().map(|(i, &v)| (v - mean[i % d]) * inv_std[i % d]).collect();

        let mut best: Option<(GmmHmm, usize, f64)> = None;
        let mut reports = Vec::with_capacity(self.n_restarts());
        let mut last_err = None;
        for r in 0..self.n_restarts() {
            let mut rng = ChaCha8Rng::seed_from_u64(self.seed());
            rng.set_stream(r as u64);
            let mut model = match GmmHmm::initialise(self, &pooled, &std_pooled, &var, &floor, d, &mut rng) {
                Ok(m) => m,
                Err(e) => {
                    reports.push(RestartReport {
                        restart: r,
                        log_likelihoods: Vec::new(),
                        converged: false,
                        final_log_likelihood: f64::NEG_INFINITY,
                        error: Some(e.to_string()),
                    });
                    last_err = Some(e);
                    continue;
                }
            };
            let (rep, err) = model.run_em(seqs, &floor, self.max_iter(), self.tol(), r);
            match err {
                None => {
                    let ll = rep.final_log_likelihood;
                    // Strictly better only: on ties the earliest restart wins (deterministic).
                    if best.as_ref().is_none_or(|(_, _, b)| ll > *b) {
                        best = Some((model, r, ll));
                    }
                }
                Some(e) => last_err = Some(e),
            }
            reports.push(rep);
        }
        let (mut model, best_restart, _) = match best {
            Some(b) => b,
            None => return Err(last_err.unwrap_or(HmmError::NoData)),
        };
        model.report = Some(FitReport { restarts: reports, best_restart });
        Ok(model)
    }
}

impl GmmHmmParams {
    /// Checks the parameters, then fits (see [`GmmHmmValidParams::fit`]).
    pub fn fit(&self, seqs: &[Sequence<'_>]) -> Result<GmmHmm> {
        self.clone().check()?.fit(seqs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    /// REFERENCE.md §4 H1 data, T = 60, D = 3.
    fn h1_data() -> Vec<f64> {
        (0..60)
            .flat_map(|t| {
                let t = t as f64;
                [(0.3 * t).sin() + 0.1 * t / 60.0, (0.17 * t).cos(), ((7.0 * t) % 5.0) / 5.0 - 0.4]
            })
            .collect()
    }

    /// REFERENCE.md §4 H1 model.
    fn h1_model() -> GmmHmm {
        let (q, m, d) = (4, 2, 3);
        let mut means = Vec::new();
        let mut covs = Vec::new();
        for i in 0..q {
            for k in 0..m {
                let (fi, fk) = (i as f64, k as f64);
                means.extend([(fi + 0.5 * fk).cos(), (fi - 0.5 * fk).sin(), 0.25 * (fi - fk)]);
                let s = 0.3 + 0.1 * fi + 0.05 * fk;
                for r in 0..d {
                    for c in 0..d {
                        covs.push(if r == c { s } else { 0.1 * s });
                    }
                }
            }
        }
        let trans = (0..q * q).map(|e| if e / q == e % q { 0.7 } else { 0.1 }).collect();
        GmmHmm::from_parts(GmmHmmParts {
            n_states: q,
            n_mix: m,
            n_features: d,
            covariance_type: CovarianceType::Full,
            start: vec![0.4, 0.3, 0.2, 0.1],
            transitions: trans,
            weights: vec![0.6, 0.4, 0.5, 0.5, 0.3, 0.7, 0.8, 0.2],
            means,
            covariances: covs,
        })
        .unwrap()
    }

    #[test]
    fn h1_scores() {
        let x = h1_data();
        let model = h1_model();
        let seq = Sequence::new(&x, 3).unwrap();
        assert_abs_diff_eq!(model.log_likelihood(&seq).unwrap(), -165.84091826109545, epsilon = 1e-9);
        let halves = [Sequence::new(&x[..90], 3).unwrap(), Sequence::new(&x[90..], 3).unwrap()];
        assert_abs_diff_eq!(model.total_log_likelihood(&halves).unwrap(), -165.58620925276045, epsilon = 1e-9);
        let lb = model.log_emission(&seq).unwrap();
        for (j, e) in [-5.1956936436, -2.1730310258, -2.8785447527, -4.4203881569].iter().enumerate() {
            assert_abs_diff_eq!(lb[j], e, epsilon = 1e-9);
        }
        let post = model.predict_proba(&seq).unwrap();
        let g0 = [0.0105160245, 0.9211080696, 0.0629910781, 0.0053848279];
        let g59 = [0.0049155426, 0.0305635559, 0.0297882396, 0.9347326619];
        for j in 0..4 {
            assert_abs_diff_eq!(post.gamma[j], g0[j], epsilon = 1e-9);
            assert_abs_diff_eq!(post.gamma[59 * 4 + j], g59[j], epsilon = 1e-9);
        }
        let v = model.viterbi(&seq).unwrap();
        assert_abs_diff_eq!(v.log_prob, -175.58874284188326, epsilon = 1e-9);
        let path: String = v.states.iter().map(|s| char::from(b'0' + *s as u8)).collect();
        assert_eq!(path, "111111111111333333330000000000022222222222200000000000333333");
        assert_abs_diff_eq!(model.mean_log_likelihood(&seq).unwrap(), -165.84091826109545 / 60.0, epsilon = 1e-11);
    }

    #[test]
    fn h2_one_em_step_exact_ml() {
        let x = h1_data();
        let seq = [Sequence::new(&x, 3).unwrap()];
        let mut model = h1_model();
        let before = model.em_step(&seq, CovarianceFloor::None).unwrap();
        assert_abs_diff_eq!(before, -165.84091826109545, epsilon = 1e-9);
        let g0 = [0.0105160245, 0.9211080696, 0.0629910781, 0.0053848279];
        for j in 0..4 {
            assert_abs_diff_eq!(model.start()[j], g0[j], epsilon = 1e-9);
        }
        for (j, e) in [0.8720202463, 0.0576231881, 0.0132025346, 0.057154031].iter().enumerate() {
            assert_abs_diff_eq!(model.transitions()[j], e, epsilon = 1e-9);
        }
        assert_abs_diff_eq!(model.weights()[0], 0.6019489084, epsilon = 1e-9);
        assert_abs_diff_eq!(model.weights()[1], 0.3980510916, epsilon = 1e-9);
        for (i, e) in [0.7218173577, -0.1371251182, 0.0057953739].iter().enumerate() {
            assert_abs_diff_eq!(model.means()[i], e, epsilon = 1e-9);
        }
        let sigma = [
            0.1208251995,
            0.0583438911,
            0.0059555583,
            0.0583438911,
            0.2117412931,
            -0.0082703817,
            0.0059555583,
            -0.0082703817,
            0.079594148,
        ];
        for (i, e) in sigma.iter().enumerate() {
            assert_abs_diff_eq!(model.covariances()[i], e, epsilon = 1e-9);
        }
        assert_abs_diff_eq!(model.total_log_likelihood(&seq).unwrap(), -56.52966311627103, epsilon = 1e-8);
    }

    #[test]
    fn h2_one_em_step_toolbox() {
        let x = h1_data();
        let seq = [Sequence::new(&x, 3).unwrap()];
        let mut model = h1_model();
        model.em_step(&seq, CovarianceFloor::ThesisToolbox).unwrap();
        // Same π, A, weights, means under every covariance rule.
        assert_abs_diff_eq!(model.means()[0], 0.7218173577, epsilon = 1e-9);
        assert_abs_diff_eq!(model.covariances()[0], 0.1208251995 + 0.01, epsilon = 1e-9);
        assert_abs_diff_eq!(model.covariances()[1], 0.0583438911, epsilon = 1e-9);
        assert_abs_diff_eq!(model.total_log_likelihood(&seq).unwrap(), -58.736657471205376, epsilon = 1e-8);
    }

    /// Samples `n_seq` sequences of length `t_len` from `model` (test helper).
    fn sample(model: &GmmHmm, n_seq: usize, t_len: usize, seed: u64) -> Vec<Vec<f64>> {
        (0..n_seq).map(|i| model.sample(t_len, seed.wrapping_mul(1000).wrapping_add(i as u64)).0).collect()
    }

    fn truth_3_state() -> GmmHmm {
        GmmHmm::from_parts(GmmHmmParts {
            n_states: 3,
            n_mix: 1,
            n_features: 2,
            covariance_type: CovarianceType::Full,
            start: vec![0.5, 0.3, 0.2],
            transitions: vec![0.9, 0.05, 0.05, 0.1, 0.8, 0.1, 0.05, 0.15, 0.8],
            weights: vec![1.0; 3],
            means: vec![0.0, 0.0, 4.0, 1.0, -3.0, 5.0],
            covariances: vec![1.0, 0.3, 0.3, 0.5, 0.5, 0.0, 0.0, 0.5, 1.0, -0.4, -0.4, 1.0],
        })
        .unwrap()
    }

    #[test]
    fn recovers_known_chain_up_to_permutation() {
        let truth = truth_3_state();
        let data = sample(&truth, 30, 200, 11);
        let seqs: Vec<Sequence> = data.iter().map(|x| Sequence::new(x, 2).unwrap()).collect();
        let fit = GmmHmm::params().n_states(3).n_mix(1).max_iter(200).tol(1e-8).fit(&seqs).unwrap();
        // Match fitted states to true ones by nearest mean.
        let perm: Vec<usize> = (0..3)
            .map(|i| {
                (0..3)
                    .min_by(|&a, &b| {
                        let da = (fit.means()[a * 2] - truth.means()[i * 2]).powi(2)
                            + (fit.means()[a * 2 + 1] - truth.means()[i * 2 + 1]).powi(2);
                        let db = (fit.means()[b * 2] - truth.means()[i * 2]).powi(2)
                            + (fit.means()[b * 2 + 1] - truth.means()[i * 2 + 1]).powi(2);
                        da.total_cmp(&db)
                    })
                    .unwrap()
            })
            .collect();
        let mut sorted = perm.clone();
        sorted.sort();
        assert_eq!(sorted, vec![0, 1, 2], "states not matched one to one: {perm:?}");
        for i in 0..3 {
            for dd in 0..2 {
                assert_abs_diff_eq!(fit.means()[perm[i] * 2 + dd], truth.means()[i * 2 + dd], epsilon = 0.1);
            }
            for e in 0..4 {
                assert_abs_diff_eq!(fit.covariances()[perm[i] * 4 + e], truth.covariances()[i * 4 + e], epsilon = 0.1);
            }
            for j in 0..3 {
                assert_abs_diff_eq!(
                    fit.transitions()[perm[i] * 3 + perm[j]],
                    truth.transitions()[i * 3 + j],
                    epsilon = 0.03
                );
            }
        }
        // Decoding a fresh sequence recovers the hidden states (up to the permutation).
        let (x, states) = truth.sample(500, 99);
        let path = fit.viterbi(&Sequence::new(&x, 2).unwrap()).unwrap().states;
        let hits = states.iter().zip(&path).filter(|(s, p)| perm[**s] == **p).count();
        assert!(hits as f64 / 500.0 > 0.95, "Viterbi accuracy {hits}/500");
    }

    fn assert_valid(model: &GmmHmm) {
        let (q, m, d) = (model.n_states(), model.n_mix(), model.n_features());
        assert_abs_diff_eq!(model.start().iter().sum::<f64>(), 1.0, epsilon = 1e-12);
        for row in model.transitions().chunks(q) {
            assert_abs_diff_eq!(row.iter().sum::<f64>(), 1.0, epsilon = 1e-12);
        }
        for row in model.weights().chunks(m) {
            assert_abs_diff_eq!(row.iter().sum::<f64>(), 1.0, epsilon = 1e-12);
        }
        match model.covariance_type() {
            CovarianceType::Full => {
                for c in model.covariances().chunks(d * d) {
                    assert!(cholesky(c, d).is_some(), "covariance not PD: {c:?}");
                }
            }
            CovarianceType::Diagonal => assert!(model.covariances().iter().all(|v| *v > 0.0)),
        }
    }

    #[test]
    fn em_is_monotone_under_exact_ml_and_parameters_stay_valid() {
        let truth = truth_3_state();
        let data = sample(&truth, 10, 100, 5);
        let seqs: Vec<Sequence> = data.iter().map(|x| Sequence::new(x, 2).unwrap()).collect();
        for cov in [CovarianceType::Full, CovarianceType::Diagonal] {
            let fit = GmmHmm::params()
                .n_states(3)
                .n_mix(1)
                .covariance_type(cov)
                .covariance_floor(CovarianceFloor::None)
                .n_restarts(2)
                .tol(0.0)
                .max_iter(30)
                .fit(&seqs)
                .unwrap();
            let rep = fit.fit_report().unwrap();
            assert_eq!(rep.restarts.len(), 2);
            for r in &rep.restarts {
                assert_eq!(r.log_likelihoods.len(), 30);
                for w in r.log_likelihoods.windows(2) {
                    assert!(w[1] >= w[0] - 1e-9 * w[0].abs(), "LL decreased: {} -> {}", w[0], w[1]);
                }
                assert!(r.final_log_likelihood >= *r.log_likelihoods.last().unwrap() - 1e-9);
            }
            let best = rep.best();
            assert!(rep.restarts.iter().all(|r| r.final_log_likelihood <= best.final_log_likelihood));
            assert_abs_diff_eq!(fit.total_log_likelihood(&seqs).unwrap(), best.final_log_likelihood, epsilon = 1e-9);
            assert_valid(&fit);
        }
    }

    #[test]
    fn fit_is_deterministic_and_converges_by_relative_tolerance() {
        let data = sample(&truth_3_state(), 5, 80, 9);
        let seqs: Vec<Sequence> = data.iter().map(|x| Sequence::new(x, 2).unwrap()).collect();
        let a = GmmHmm::params().fit(&seqs).unwrap();
        let b = GmmHmm::params().fit(&seqs).unwrap();
        assert_eq!(a.to_parts(), b.to_parts());
        let c = GmmHmm::params().seed(1234).fit(&seqs).unwrap();
        assert_ne!(a.to_parts(), c.to_parts());
        let loose = GmmHmm::params().tol(1e-2).n_restarts(1).fit(&seqs).unwrap();
        let r = &loose.fit_report().unwrap().restarts[0];
        assert!(r.converged && r.log_likelihoods.len() < 40);
        let n = r.log_likelihoods.len();
        let (p, l) = (r.log_likelihoods[n - 2], r.log_likelihoods[n - 1]);
        assert!((l - p).abs() / ((l.abs() + p.abs()) / 2.0) < 1e-2);
        assert_valid(&a);
    }

    #[test]
    fn refine_runs_exactly_max_iter_from_given_parameters() {
        let x = h1_data();
        let seq = [Sequence::new(&x, 3).unwrap()];
        let mut model = h1_model();
        let p = GmmHmm::params().covariance_floor(CovarianceFloor::ThesisToolbox).tol(0.0).max_iter(5).check().unwrap();
        let rep = model.refine(&seq, &p).unwrap();
        assert_eq!(rep.log_likelihoods.len(), 5);
        assert_abs_diff_eq!(rep.log_likelihoods[0], -165.84091826109545, epsilon = 1e-9);
        assert_abs_diff_eq!(rep.log_likelihoods[1], -58.736657471205376, epsilon = 1e-8);
        let wrong = GmmHmm::params().n_states(3).check().unwrap();
        assert!(model.refine(&seq, &wrong).is_err());
    }

    #[test]
    fn constant_channel_and_outliers_give_no_nan() {
        let mut data = sample(&truth_3_state(), 6, 60, 3);
        // Replace feature 1 with a constant.
        for s in &mut data {
            for t in 0..s.len() / 2 {
                s[2 * t + 1] = 2.5;
            }
        }
        let seqs: Vec<Sequence> = data.iter().map(|x| Sequence::new(x, 2).unwrap()).collect();
        let model = GmmHmm::params().fit(&seqs).unwrap();
        assert_valid(&model);
        for r in &model.fit_report().unwrap().restarts {
            assert!(r.log_likelihoods.iter().all(|l| l.is_finite()));
        }
        // Outlier samples: finite, very low scores.
        for big in [1e6, 1e200] {
            let mut w = data[0][..40].to_vec();
            w[10] = big;
            let s = Sequence::new(&w, 2).unwrap();
            let ll = model.log_likelihood(&s).unwrap();
            assert!(ll.is_finite() && ll < model.log_likelihood(&seqs[0]).unwrap());
            let p = model.predict_proba(&s).unwrap();
            assert!(p.gamma.iter().all(|g| g.is_finite()));
            assert!(model.viterbi(&s).unwrap().log_prob.is_finite());
        }
        // Exact ML on a constant channel is impossible: a clear error, not NaN.
        let err = GmmHmm::params().covariance_floor(CovarianceFloor::None).n_restarts(1).fit(&seqs).unwrap_err();
        assert!(matches!(err, HmmError::SingularCovariance { .. }), "{err}");
    }

    #[test]
    fn near_constant_channel_stays_finite() {
        // hmmlearn's likelihood can run to +inf here; the relative floor keeps every EM step finite.
        let mut data = sample(&truth_3_state(), 6, 60, 21);
        for (s, seq) in data.iter_mut().enumerate() {
            for t in 0..seq.len() / 2 {
                seq[2 * t + 1] = 5.0 + 1e-12 * ((t * 7 + s) as f64).sin();
            }
        }
        let seqs: Vec<Sequence> = data.iter().map(|x| Sequence::new(x, 2).unwrap()).collect();
        let model = GmmHmm::params().tol(0.0).fit(&seqs).unwrap();
        for r in &model.fit_report().unwrap().restarts {
            assert!(r.error.is_none());
            assert!(r.log_likelihoods.iter().chain([&r.final_log_likelihood]).all(|l| l.is_finite()));
        }
        assert_valid(&model);
    }

    #[test]
    fn structural_zeros_use_the_exact_log_space_fallback() {
        // Left-right chain forced into state 1 (mean 100) while the data sit at state 0's mean:
        // the scaled emission of the only reachable state underflows to 0, so every path
        // (scoring, posteriors, EM) must switch to the log-space recursions.
        let model = GmmHmm::from_parts(GmmHmmParts {
            n_states: 2,
            n_mix: 1,
            n_features: 1,
            covariance_type: CovarianceType::Diagonal,
            start: vec![1.0, 0.0],
            transitions: vec![0.0, 1.0, 0.0, 1.0],
            weights: vec![1.0, 1.0],
            means: vec![0.0, 100.0],
            covariances: vec![1.0, 1.0],
        })
        .unwrap();
        let x = [0.0, 0.0, 0.0];
        let seq = Sequence::new(&x, 1).unwrap();
        let half_ln_2pi = 0.5 * (2.0 * std::f64::consts::PI).ln();
        let expect = -3.0 * half_ln_2pi - 2.0 * 5000.0;
        assert_abs_diff_eq!(model.log_likelihood(&seq).unwrap(), expect, epsilon = 1e-9);
        let p = model.predict_proba(&seq).unwrap();
        assert_abs_diff_eq!(p.log_likelihood, expect, epsilon = 1e-9);
        assert_eq!(p.gamma, vec![1.0, 0.0, 0.0, 1.0, 0.0, 1.0]);
        let mut m = model.clone();
        let ll = m.em_step(&[seq], CovarianceFloor::ThesisToolbox).unwrap();
        assert_abs_diff_eq!(ll, expect, epsilon = 1e-9);
        // State 1 saw the two zeros: its mean moves to 0, its variance to 0 + 0.01.
        assert_abs_diff_eq!(m.means()[1], 0.0, epsilon = 1e-12);
        assert_abs_diff_eq!(m.covariances()[1], 0.01, epsilon = 1e-12);
    }

    #[test]
    fn failed_m_step_leaves_the_model_unchanged() {
        let mut data = sample(&truth_3_state(), 4, 50, 8);
        for seq in &mut data {
            for t in 0..seq.len() / 2 {
                seq[2 * t + 1] = -1.0;
            }
        }
        let seqs: Vec<Sequence> = data.iter().map(|x| Sequence::new(x, 2).unwrap()).collect();
        let mut model = GmmHmm::params().n_restarts(1).max_iter(3).fit(&seqs).unwrap();
        let before = model.to_parts();
        let ll = model.total_log_likelihood(&seqs).unwrap();
        let err = model.em_step(&seqs, CovarianceFloor::None).unwrap_err();
        assert!(matches!(err, HmmError::SingularCovariance { .. }), "{err}");
        assert_eq!(model.to_parts(), before);
        assert_eq!(model.total_log_likelihood(&seqs).unwrap(), ll);
        let p = GmmHmm::params().covariance_floor(CovarianceFloor::None).n_restarts(1).check().unwrap();
        assert!(model.refine(&seqs, &p).is_err());
        assert_eq!(model.to_parts(), before);
    }

    #[test]
    fn short_and_bad_sequences() {
        let model = h1_model();
        let one = [0.1, 0.2, 0.3];
        let s = Sequence::new(&one, 3).unwrap();
        assert!(model.log_likelihood(&s).unwrap().is_finite());
        assert_eq!(model.viterbi(&s).unwrap().states.len(), 1);
        let empty: [f64; 0] = [];
        let e = Sequence::new(&empty, 3).unwrap();
        assert_eq!(model.log_likelihood(&e).unwrap_err(), HmmError::EmptySequence { sequence: 0 });
        let two = [0.1, 0.2];
        assert!(matches!(
            model.log_likelihood(&Sequence::new(&two, 2).unwrap()),
            Err(HmmError::DimensionMismatch { .. })
        ));
        let nan = [0.1, 0.2, 0.3, 0.0, f64::INFINITY, 0.0];
        let err = model.total_log_likelihood(&[s, Sequence::new(&nan, 3).unwrap()]).unwrap_err();
        assert!(matches!(err, HmmError::NonFiniteSample { sequence: 1, sample: 1, feature: 1, .. }));
        // Fitting on length-1 windows works (no transitions observed: A keeps its init rows).
        let ones: Vec<Vec<f64>> = (0..20).map(|i| vec![i as f64 * 0.1, (i as f64).sin(), 0.0]).collect();
        let seqs: Vec<Sequence> = ones.iter().map(|x| Sequence::new(x, 3).unwrap()).collect();
        let m = GmmHmm::params().n_states(2).n_mix(1).fit(&seqs).unwrap();
        assert_valid(&m);
        assert!(matches!(GmmHmm::params().fit(&seqs[..3]), Err(HmmError::NotEnoughSamples { needed: 8, found: 3 })));
        assert_eq!(GmmHmm::params().fit(&[]).unwrap_err(), HmmError::NoData);
    }

    #[test]
    fn from_parts_validation_and_serde_round_trip() {
        let good = h1_model().to_parts();
        let mut p = good.clone();
        p.start = vec![0.5, 0.5, 0.5, 0.5];
        assert!(matches!(GmmHmm::from_parts(p), Err(HmmError::InvalidModel { field: "start", .. })));
        let mut p = good.clone();
        p.means.pop();
        assert!(matches!(GmmHmm::from_parts(p), Err(HmmError::InvalidModel { field: "means", .. })));
        let mut p = good.clone();
        p.covariances[1] = 0.5;
        assert!(matches!(GmmHmm::from_parts(p), Err(HmmError::InvalidModel { field: "covariances", .. })));
        let mut p = good.clone();
        p.covariances[0] = -1.0;
        assert!(matches!(GmmHmm::from_parts(p), Err(HmmError::SingularCovariance { state: 0, component: 0, .. })));
        let m = h1_model();
        let json = serde_json::to_string(&m).unwrap();
        let back: GmmHmm = serde_json::from_str(&json).unwrap();
        assert_eq!(back.to_parts(), m.to_parts());
    }

    #[test]
    fn dynamic_and_fixed_dimension_kernels_agree() {
        let x = h1_data();
        let model = h1_model();
        let q = 4;
        let mut buf = SeqBuffers::new(60, 4, 2);
        let mut xi = vec![0.0; q * q];
        model.forward_backward_into(&x, &mut buf, true, Some(&mut xi));
        let cov_len = model.cov_len();
        let seqs = [Sequence::new(&x, 3).unwrap()];
        let mut a = EmWork::new(&seqs, 4, 2, 3, cov_len).stats;
        let mut b = EmWork::new(&seqs, 4, 2, 3, cov_len).stats;
        model.accumulate_fixed::<3, true>(&x, &buf.gamma, &buf.ratio, &mut a);
        model.accumulate(&x, &buf.gamma, &buf.ratio, &mut b);
        for (u, v) in a.wsum.iter().chain(&a.lin).chain(&a.quad).zip(b.wsum.iter().chain(&b.lin).chain(&b.quad)) {
            assert_abs_diff_eq!(u, v, epsilon = 1e-12);
        }
        // γ rows sum to one and ξ sums to T − 1.
        for row in buf.gamma[..240].chunks(4) {
            assert_abs_diff_eq!(row.iter().sum::<f64>(), 1.0, epsilon = 1e-12);
        }
        assert_abs_diff_eq!(xi.iter().sum::<f64>(), 59.0, epsilon = 1e-9);
    }

    #[test]
    fn diagonal_model_equals_full_model_with_diagonal_covariances() {
        let x = h1_data();
        let seqs = [Sequence::new(&x[..90], 3).unwrap(), Sequence::new(&x[90..], 3).unwrap()];
        let mut full = h1_model().to_parts();
        for (e, v) in full.covariances.iter_mut().enumerate() {
            if (e % 9) % 4 != 0 {
                *v = 0.0;
            }
        }
        let mut diag = full.clone();
        diag.covariance_type = CovarianceType::Diagonal;
        diag.covariances =
            full.covariances.iter().enumerate().filter(|(e, _)| (e % 9) % 4 == 0).map(|(_, v)| *v).collect();
        let (mut f, mut d) = (GmmHmm::from_parts(full).unwrap(), GmmHmm::from_parts(diag).unwrap());
        assert_abs_diff_eq!(
            f.total_log_likelihood(&seqs).unwrap(),
            d.total_log_likelihood(&seqs).unwrap(),
            epsilon = 1e-10
        );
        f.em_step(&seqs, CovarianceFloor::default()).unwrap();
        d.em_step(&seqs, CovarianceFloor::default()).unwrap();
        assert_eq!(f.start().len(), d.start().len());
        for (a, b) in f
            .start()
            .iter()
            .zip(d.start())
            .chain(f.transitions().iter().zip(d.transitions()))
            .chain(f.means().iter().zip(d.means()))
        {
            assert_abs_diff_eq!(a, b, epsilon = 1e-10);
        }
        for c in 0..8 {
            for i in 0..3 {
                assert_abs_diff_eq!(f.covariances()[c * 9 + i * 4], d.covariances()[c * 3 + i], epsilon = 1e-10);
            }
        }
    }

    #[test]
    fn multiple_sequences_reset_the_chain_in_em() {
        let x = h1_data();
        let seqs = [Sequence::new(&x[..90], 3).unwrap(), Sequence::new(&x[90..], 3).unwrap()];
        let model = h1_model();
        let g1 = model.predict_proba(&seqs[0]).unwrap().gamma;
        let g2 = model.predict_proba(&seqs[1]).unwrap().gamma;
        let mut stepped = model.clone();
        let ll = stepped.em_step(&seqs, CovarianceFloor::None).unwrap();
        assert_abs_diff_eq!(ll, -165.58620925276045, epsilon = 1e-9);
        for j in 0..4 {
            assert_abs_diff_eq!(stepped.start()[j], (g1[j] + g2[j]) / 2.0, epsilon = 1e-12);
        }
    }

    #[test]
    fn wide_features_use_the_runtime_kernels() {
        // D = 9 exercises the non-monomorphised emission and accumulation paths end to end.
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let data: Vec<Vec<f64>> = (0..6)
            .map(|s| {
                (0..80 * 9)
                    .map(|i| {
                        let z: f64 = StandardNormal.sample(&mut rng);
                        ((i / 9 / 20 + s) % 2) as f64 * 3.0 + z
                    })
                    .collect()
            })
            .collect();
        let seqs: Vec<Sequence> = data.iter().map(|x| Sequence::new(x, 9).unwrap()).collect();
        let fit = GmmHmm::params()
            .n_states(2)
            .n_mix(1)
            .covariance_floor(CovarianceFloor::None)
            .tol(0.0)
            .max_iter(15)
            .fit(&seqs)
            .unwrap();
        let r = fit.fit_report().unwrap().best();
        for w in r.log_likelihoods.windows(2) {
            assert!(w[1] >= w[0] - 1e-9 * w[0].abs());
        }
        assert_valid(&fit);
        assert!((fit.means()[0] - fit.means()[9]).abs() > 2.0);
    }

    #[test]
    fn the_widest_fixed_kernel_agrees_with_the_runtime_one() {
        // D = 8, the nightly's surface channel set: the largest monomorphised dimension.
        const D: usize = 8;
        let (q, m, t) = (3, 2, 50);
        let mut rng = ChaCha8Rng::seed_from_u64(23);
        let mut normal = || -> f64 { StandardNormal.sample(&mut rng) };
        let x: Vec<f64> = (0..t * D).map(|i| ((i / D / 10) % q) as f64 + 0.5 * normal()).collect();
        let mut covs = Vec::new();
        for c in 0..q * m {
            for r in 0..D {
                for k in 0..D {
                    covs.push(if r == k { 0.5 + 0.1 * c as f64 } else { 0.02 * ((r + k + c) % 3) as f64 });
                }
            }
        }
        let model = GmmHmm::from_parts(GmmHmmParts {
            n_states: q,
            n_mix: m,
            n_features: D,
            covariance_type: CovarianceType::Full,
            start: vec![1.0 / q as f64; q],
            transitions: (0..q * q).map(|e| if e % (q + 1) == 0 { 0.8 } else { 0.1 }).collect(),
            weights: vec![0.5; q * m],
            means: (0..q * m * D).map(|e| (e / D / m) as f64 + 0.1 * normal()).collect(),
            covariances: covs,
        })
        .unwrap();
        let mut buf = SeqBuffers::new(t, q, m);
        let mut xi = vec![0.0; q * q];
        model.forward_backward_into(&x, &mut buf, true, Some(&mut xi));
        let seqs = [Sequence::new(&x, D).unwrap()];
        let mut a = EmWork::new(&seqs, q, m, D, model.cov_len()).stats;
        let mut b = EmWork::new(&seqs, q, m, D, model.cov_len()).stats;
        model.accumulate_fixed::<D, true>(&x, &buf.gamma, &buf.ratio, &mut a);
        model.accumulate(&x, &buf.gamma, &buf.ratio, &mut b);
        for (u, v) in a.wsum.iter().chain(&a.lin).chain(&a.quad).zip(b.wsum.iter().chain(&b.lin).chain(&b.quad)) {
            assert_abs_diff_eq!(u, v, epsilon = 1e-10 * v.abs().max(1.0));
        }
    }

    #[test]
    fn autotraits() {
        fn has<T: Send + Sync + Unpin + Clone>() {}
        has::<GmmHmm>();
        has::<GmmHmmParts>();
        has::<GmmHmmValidParams>();
        has::<FitReport>();
        has::<HmmError>();
        has::<Sequence<'static>>();
    }
}
