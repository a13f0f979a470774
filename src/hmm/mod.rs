//! Gaussian-mixture hidden Markov models (GMM-HMM) for vibration classification.
//!
//! One model per vibration label is trained on windows of surface measurements and a window is
//! classified by the label whose model gives the highest per-sample mean log-likelihood (thesis
//! §6.6, Appendix C). Everything here is pure computation on `f64`: no I/O, no printing.
//!
//! Which type for which job:
//! - [`GmmHmmParams`] → [`GmmHmmParams::check`] → [`GmmHmmValidParams::fit`] trains a [`GmmHmm`].
//! - [`Sequence`] is the input: a row-major `T x D` view of one window.
//! - [`GmmHmm`] scores ([`GmmHmm::log_likelihood`], [`GmmHmm::mean_log_likelihood`]), gives
//!   posteriors ([`GmmHmm::predict_proba`]) and paths ([`GmmHmm::viterbi`]); its parameters
//!   go in and out as flat vectors through [`GmmHmmParts`].
//! - [`GmmHmmClassifier`] combines label models; [`calibrate_threshold`] sets its `unknown`
//!   threshold from training scores.
//! - [`forward_backward()`] and [`viterbi()`] run on explicit per-frame log-likelihoods.
//!
//! Numerics: emissions are log densities (Cholesky per component per iteration), the chain
//! recursions are scaled after subtracting each frame's maximum log emission, with an exact
//! log-sum-exp fallback, so an outlier never turns a window into `-inf` or NaN.

// Index loops are the clearest way to write the small dense linear algebra here: several arrays
// are indexed together with row-major offsets, and constant bounds let the compiler unroll.
#![allow(clippy::needless_range_loop)]

/// Runs `$fixed` with the const `$D` bound to the feature count `$d` when it is one of the
/// monomorphised dimensions (1..=8: every channel set the shipped pipelines train, up to the
/// nightly's eight surface channels), else `$runtime`. Monomorphising unrolls the triangular
/// solves and moment sums and keeps a component's mean, factor and sums in registers; the
/// runtime kernels are about 2–3× slower per sample.
macro_rules! dispatch_dim {
    ($d:expr, $D:ident => $fixed:expr, _ => $runtime:expr) => {
        match $d {
            1 => {
                const $D: usize = 1;
                $fixed
            }
            2 => {
                const $D: usize = 2;
                $fixed
            }
            3 => {
                const $D: usize = 3;
                $fixed
            }
            4 => {
                const $D: usize = 4;
                $fixed
            }
            5 => {
                const $D: usize = 5;
                $fixed
            }
            6 => {
                const $D: usize = 6;
                $fixed
            }
            7 => {
                const $D: usize = 7;
                $fixed
            }
            8 => {
                const $D: usize = 8;
                $fixed
            }
            _ => $runtime,
        }
    };
}

mod classifier;
mod emission;
mod error;
mod forward_backward;
mod kmeans;
mod model;
mod params;
mod sequence;
mod viterbi;

pub use classifier::{Classification, GmmHmmClassifier, UnknownRule, calibrate_threshold};
pub use error::{HmmError, Result};
pub use forward_backward::{Posteriors, forward_backward};
pub use model::{FitReport, GmmHmm, GmmHmmParts, RestartReport};
pub use params::{CovarianceFloor, CovarianceType, GmmHmmParams, GmmHmmValidParams};
pub use sequence::Sequence;
pub use viterbi::{ViterbiPath, viterbi};

/// Models with closed-form likelihoods, for the tests of the classifiers built on them.
#[cfg(test)]
pub(crate) mod testing {
    use super::{CovarianceType, GmmHmm, GmmHmmParts};

    /// A 1-state, 1-component, 1-feature model N(mu, 1): ln P(x) = Σ −½ ln 2π − ½ (x − μ)².
    pub(crate) fn gauss(mu: f64) -> GmmHmm {
        gauss_d(mu, 1)
    }

    /// The same in `d` independent features, each N(mu, 1).
    pub(crate) fn gauss_d(mu: f64, d: usize) -> GmmHmm {
        GmmHmm::from_parts(GmmHmmParts {
            n_states: 1,
            n_mix: 1,
            n_features: d,
            covariance_type: CovarianceType::Diagonal,
            start: vec![1.0],
            transitions: vec![1.0],
            weights: vec![1.0],
            means: vec![mu; d],
            covariances: vec![1.0; d],
        })
        .unwrap()
    }
}
