//! Hyper-parameters of a GMM-HMM: the unchecked builder [`GmmHmmParams`] (serde, for TOML) and the
//! checked [`GmmHmmValidParams`] that [`GmmHmmValidParams::fit`](super::GmmHmmValidParams::fit)
//! consumes (linfa's `ParamGuard` pattern).

use serde::{Deserialize, Serialize};

use super::error::{HmmError, Result};

/// Shape of each mixture component's covariance matrix.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CovarianceType {
    /// Full `D x D` covariance (the thesis's `'full'`).
    Full,
    /// Diagonal covariance: `D` variances, features independent within a component.
    Diagonal,
}

/// Regularisation added to the diagonal of every covariance at every M-step (and at
/// initialisation).
///
/// Why it matters: maximum-likelihood covariances collapse on near-constant channels or on
/// components that capture a handful of points, which drives the likelihood to `+inf`
/// (hmmlearn has no floor after initialisation). A floor in raw units (the thesis's toolbox) is
/// negligible for a channel with large variance and dominant for a channel with small variance,
/// so the default is relative to each feature's variance in the training data.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum CovarianceFloor {
    /// Add `factor * var_d` to diagonal entry `d`, where `var_d` is the variance of feature `d`
    /// pooled over all training samples. A constant feature (`var_d == 0`) uses `var_d = 1`
    /// (an absolute floor of `factor`), so its component densities stay finite.
    Relative {
        /// Multiplier of the per-feature data variance (default `1e-3`).
        factor: f64,
    },
    /// Add `0.01 * I` (raw units) every M-step, as Murphy's `mhmm_em` does for the thesis.
    /// Use this to reproduce the thesis's numbers; prefer `Relative` for unscaled data.
    ThesisToolbox,
    /// Exact maximum likelihood: no floor. Fitting fails with
    /// [`HmmError::SingularCovariance`] if a covariance loses positive definiteness.
    None,
}

impl CovarianceFloor {
    /// The thesis toolbox's constant diagonal addition.
    pub const THESIS_TOOLBOX_VALUE: f64 = 0.01;

    /// Per-feature additive floor given per-feature data variances.
    pub(crate) fn resolve(&self, variances: &[f64]) -> Vec<f64> {
        match *self {
            CovarianceFloor::Relative { factor } => {
                variances.iter().map(|&v| factor * if v > f64::MIN_POSITIVE { v } else { 1.0 }).collect()
            }
            CovarianceFloor::ThesisToolbox => vec![Self::THESIS_TOOLBOX_VALUE; variances.len()],
            CovarianceFloor::None => vec![0.0; variances.len()],
        }
    }
}

impl Default for CovarianceFloor {
    fn default() -> Self {
        CovarianceFloor::Relative { factor: 1e-3 }
    }
}

/// Checked hyper-parameters; obtain them from [`GmmHmmParams::check`]. Fields are private and
/// read through getters so a `GmmHmmValidParams` is always valid (it is `Serialize` for
/// provenance records but deliberately not `Deserialize`: deserialise a [`GmmHmmParams`] and
/// `check()` it).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GmmHmmValidParams {
    n_states: usize,
    n_mix: usize,
    covariance_type: CovarianceType,
    covariance_floor: CovarianceFloor,
    max_iter: usize,
    tol: f64,
    n_restarts: usize,
    seed: u64,
    kmeans_max_iter: usize,
}

impl GmmHmmValidParams {
    /// Number of hidden states `Q` (default 4, thesis).
    pub fn n_states(&self) -> usize {
        self.n_states
    }
    /// Number of Gaussian components per state `M` (default 2, thesis).
    pub fn n_mix(&self) -> usize {
        self.n_mix
    }
    /// Covariance shape (default full, thesis).
    pub fn covariance_type(&self) -> CovarianceType {
        self.covariance_type
    }
    /// Covariance regularisation (default `Relative { factor: 1e-3 }`).
    pub fn covariance_floor(&self) -> CovarianceFloor {
        self.covariance_floor
    }
    /// Maximum EM iterations per restart (default 40, thesis).
    pub fn max_iter(&self) -> usize {
        self.max_iter
    }
    /// Relative tolerance: stop when `|LL_k - LL_{k-1}| / mean(|LL_k|, |LL_{k-1}|) < tol`
    /// (default `1e-4`, thesis toolbox's `em_converged`). `0` disables the stop.
    pub fn tol(&self) -> f64 {
        self.tol
    }
    /// Number of independently seeded restarts; the best final log-likelihood wins (default 3).
    pub fn n_restarts(&self) -> usize {
        self.n_restarts
    }
    /// Base seed; restart `r` uses a ChaCha8 stream derived from `(seed, r)` (default 42).
    pub fn seed(&self) -> u64 {
        self.seed
    }
    /// Maximum Lloyd iterations of the k-means initialisation (default 100).
    pub fn kmeans_max_iter(&self) -> usize {
        self.kmeans_max_iter
    }
}

/// Unchecked, serde-friendly builder of GMM-HMM hyper-parameters. Each setter consumes and
/// returns the builder; [`check`](Self::check) validates every field and names the failing one.
///
/// ```
/// use drilltwin::hmm::{GmmHmmParams, CovarianceType};
/// let p = GmmHmmParams::new().n_states(3).covariance_type(CovarianceType::Diagonal).check()?;
/// assert_eq!(p.n_states(), 3);
/// # Ok::<(), drilltwin::hmm::HmmError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GmmHmmParams {
    /// Number of hidden states `Q` (default 4).
    pub n_states: usize,
    /// Gaussian components per state `M` (default 2).
    pub n_mix: usize,
    /// Covariance shape (default `full`).
    pub covariance_type: CovarianceType,
    /// Covariance regularisation (default relative, factor `1e-3`).
    pub covariance_floor: CovarianceFloor,
    /// Maximum EM iterations per restart (default 40).
    pub max_iter: usize,
    /// Relative convergence tolerance, `>= 0` (default `1e-4`).
    pub tol: f64,
    /// Seeded restarts, `>= 1` (default 3).
    pub n_restarts: usize,
    /// Base seed (default 42).
    pub seed: u64,
    /// Maximum k-means iterations at initialisation, `>= 1` (default 100).
    pub kmeans_max_iter: usize,
}

impl Default for GmmHmmParams {
    fn default() -> Self {
        Self {
            n_states: 4,
            n_mix: 2,
            covariance_type: CovarianceType::Full,
            covariance_floor: CovarianceFloor::default(),
            max_iter: 40,
            tol: 1e-4,
            n_restarts: 3,
            seed: 42,
            kmeans_max_iter: 100,
        }
    }
}

impl GmmHmmParams {
    /// The thesis's defaults (Q = 4, M = 2, full covariance, 40 iterations, tol 1e-4) with a
    /// relative covariance floor and 3 seeded restarts.
    pub fn new() -> Self {
        Self::default()
    }
    /// Sets `n_states`.
    pub fn n_states(mut self, v: usize) -> Self {
        self.n_states = v;
        self
    }
    /// Sets `n_mix`.
    pub fn n_mix(mut self, v: usize) -> Self {
        self.n_mix = v;
        self
    }
    /// Sets `covariance_type`.
    pub fn covariance_type(mut self, v: CovarianceType) -> Self {
        self.covariance_type = v;
        self
    }
    /// Sets `covariance_floor`.
    pub fn covariance_floor(mut self, v: CovarianceFloor) -> Self {
        self.covariance_floor = v;
        self
    }
    /// Sets `max_iter`.
    pub fn max_iter(mut self, v: usize) -> Self {
        self.max_iter = v;
        self
    }
    /// Sets `tol`.
    pub fn tol(mut self, v: f64) -> Self {
        self.tol = v;
        self
    }
    /// Sets `n_restarts`.
    pub fn n_restarts(mut self, v: usize) -> Self {
        self.n_restarts = v;
        self
    }
    /// Sets `seed`.
    pub fn seed(mut self, v: u64) -> Self {
        self.seed = v;
        self
    }
    /// Sets `kmeans_max_iter`.
    pub fn kmeans_max_iter(mut self, v: usize) -> Self {
        self.kmeans_max_iter = v;
        self
    }

    /// Validates every field; the error names the first failing field.
    pub fn check_ref(&self) -> Result<()> {
        let bad = |name, reason: String| Err(HmmError::InvalidParam { name, reason });
        if self.n_states == 0 {
            return bad("n_states", "must be >= 1 (the thesis uses 4)".into());
        }
        if self.n_mix == 0 {
            return bad("n_mix", "must be >= 1 (the thesis uses 2)".into());
        }
        if let CovarianceFloor::Relative { factor } = self.covariance_floor
            && !(factor.is_finite() && factor > 0.0)
        {
            return bad(
                "covariance_floor",
                format!("relative factor must be finite and > 0 (got {factor}); use `none` for exact ML"),
            );
        }
        if self.max_iter == 0 {
            return bad("max_iter", "must be >= 1 (the thesis uses 40)".into());
        }
        if !(self.tol.is_finite() && self.tol >= 0.0) {
            return bad("tol", format!("must be finite and >= 0 (got {}); 0 disables the stop", self.tol));
        }
        if self.n_restarts == 0 {
            return bad("n_restarts", "must be >= 1".into());
        }
        if self.kmeans_max_iter == 0 {
            return bad("kmeans_max_iter", "must be >= 1".into());
        }
        Ok(())
    }

    /// Validates and returns the checked parameters.
    pub fn check(self) -> Result<GmmHmmValidParams> {
        self.check_ref()?;
        Ok(GmmHmmValidParams {
            n_states: self.n_states,
            n_mix: self.n_mix,
            covariance_type: self.covariance_type,
            covariance_floor: self.covariance_floor,
            max_iter: self.max_iter,
            tol: self.tol,
            n_restarts: self.n_restarts,
            seed: self.seed,
            kmeans_max_iter: self.kmeans_max_iter,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field_of(p: GmmHmmParams) -> &'static str {
        match p.check() {
            Err(HmmError::InvalidParam { name, .. }) => name,
            other => panic!("expected InvalidParam, got {other:?}"),
        }
    }

    #[test]
    fn defaults_are_the_thesis() {
        let p = GmmHmmParams::new().check().unwrap();
        assert_eq!((p.n_states(), p.n_mix(), p.max_iter()), (4, 2, 40));
        assert_eq!(p.covariance_type(), CovarianceType::Full);
        assert_eq!(p.tol(), 1e-4);
    }

    #[test]
    fn invalid_n_states() {
        assert_eq!(field_of(GmmHmmParams::new().n_states(0)), "n_states");
    }
    #[test]
    fn invalid_n_mix() {
        assert_eq!(field_of(GmmHmmParams::new().n_mix(0)), "n_mix");
    }
    #[test]
    fn invalid_covariance_floor() {
        for f in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let p = GmmHmmParams::new().covariance_floor(CovarianceFloor::Relative { factor: f });
            assert_eq!(field_of(p), "covariance_floor");
        }
    }
    #[test]
    fn invalid_max_iter() {
        assert_eq!(field_of(GmmHmmParams::new().max_iter(0)), "max_iter");
    }
    #[test]
    fn invalid_tol() {
        assert_eq!(field_of(GmmHmmParams::new().tol(-1.0)), "tol");
        assert_eq!(field_of(GmmHmmParams::new().tol(f64::NAN)), "tol");
    }
    #[test]
    fn invalid_n_restarts() {
        assert_eq!(field_of(GmmHmmParams::new().n_restarts(0)), "n_restarts");
    }
    #[test]
    fn invalid_kmeans_max_iter() {
        assert_eq!(field_of(GmmHmmParams::new().kmeans_max_iter(0)), "kmeans_max_iter");
    }

    #[test]
    fn serde_round_trip_and_defaults() {
        let p = GmmHmmParams::new().covariance_floor(CovarianceFloor::ThesisToolbox).seed(7);
        let s = serde_json::to_string(&p).unwrap();
        let q: GmmHmmParams = serde_json::from_str(&s).unwrap();
        assert_eq!(p, q);
        let partial: GmmHmmParams =
            serde_json::from_str(r#"{"n_states": 3, "covariance_floor": {"kind": "relative", "factor": 0.01}}"#)
                .unwrap();
        assert_eq!(partial.n_states, 3);
        assert_eq!(partial.n_mix, 2);
        assert!(serde_json::from_str::<GmmHmmParams>(r#"{"n_state": 3}"#).is_err());
    }

    #[test]
    fn floor_resolution() {
        let v = [4.0, 0.0];
        assert_eq!(CovarianceFloor::Relative { factor: 1e-3 }.resolve(&v), vec![4e-3, 1e-3]);
        assert_eq!(CovarianceFloor::ThesisToolbox.resolve(&v), vec![0.01, 0.01]);
        assert_eq!(CovarianceFloor::None.resolve(&v), vec![0.0, 0.0]);
    }
}
