//! Times Baum–Welch and scoring on a data set plus starting parameters from a JSON file, for the
//! hmmlearn comparison in `bench/hmm_peer.py`.
//!
//! Usage: `cargo run --release --example hmm_bench -- INPUT.json`
//!
//! Input: `{"n_features": D, "sequences": [[flat row-major T·D], ...], "model": GmmHmmParts,
//! "n_iter": 40, "floor": "none" | "toolbox" | <relative factor>, "score_repeats": 200,
//! "fit_repeats": 20}` (the repeat counts are optional; minimum wall times are reported).
//! Output (stdout, JSON): fit and scoring wall times, the per-iteration log-likelihoods and the
//! final log-likelihood. Single-threaded: the model has no internal parallelism.

use std::time::Instant;

use drilltwin::hmm::{CovarianceFloor, GmmHmm, GmmHmmParts, Sequence};
use serde::Deserialize;

#[derive(Deserialize)]
struct Input {
    n_features: usize,
    sequences: Vec<Vec<f64>>,
    model: GmmHmmParts,
    n_iter: usize,
    #[serde(default)]
    floor: Option<serde_json::Value>,
    #[serde(default = "default_score_repeats")]
    score_repeats: usize,
    #[serde(default = "default_fit_repeats")]
    fit_repeats: usize,
}

fn default_score_repeats() -> usize {
    200
}

fn default_fit_repeats() -> usize {
    20
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args().nth(1).ok_or("usage: hmm_bench INPUT.json")?;
    let input: Input = serde_json::from_str(&std::fs::read_to_string(&path)?)?;
    let floor = match input.floor {
        None => CovarianceFloor::None,
        Some(serde_json::Value::String(s)) if s == "none" => CovarianceFloor::None,
        Some(serde_json::Value::String(s)) if s == "toolbox" => CovarianceFloor::ThesisToolbox,
        Some(serde_json::Value::Number(n)) => CovarianceFloor::Relative { factor: n.as_f64().ok_or("bad floor")? },
        Some(v) => return Err(format!("unknown floor {v}").into()),
    };
    let seqs = input.sequences.iter().map(|s| Sequence::new(s, input.n_features)).collect::<Result<Vec<_>, _>>()?;
    let start = GmmHmm::from_parts(input.model)?;
    let params = GmmHmm::params()
        .n_states(start.n_states())
        .n_mix(start.n_mix())
        .covariance_type(start.covariance_type())
        .covariance_floor(floor)
        .max_iter(input.n_iter)
        .tol(0.0)
        .check()?;

    // Fit: exactly n_iter EM iterations from the given parameters (tol = 0 never stops early).
    // Repeated from the same start so the minimum is a stable figure on a shared machine.
    let mut fit_times = Vec::new();
    let mut model = start.clone();
    let mut report = None;
    for _ in 0..input.fit_repeats.max(1) {
        let mut m = start.clone();
        let t0 = Instant::now();
        let rep = m.refine(&seqs, &params)?;
        fit_times.push(t0.elapsed().as_secs_f64());
        model = m;
        report = Some(rep);
    }
    let report = report.ok_or("no fit")?;

    let mut score_times = Vec::new();
    let mut score = 0.0;
    for _ in 0..input.score_repeats.max(1) {
        let t0 = Instant::now();
        score = model.total_log_likelihood(&seqs)?;
        score_times.push(t0.elapsed().as_secs_f64());
    }
    let min = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
    let out = serde_json::json!({
        "fit_seconds_min": min(&fit_times),
        "fit_seconds_all": fit_times,
        "score_seconds_min": min(&score_times),
        "n_iter": report.log_likelihoods.len(),
        "log_likelihoods": report.log_likelihoods,
        "final_log_likelihood": score,
    });
    println!("{out}");
    Ok(())
}
