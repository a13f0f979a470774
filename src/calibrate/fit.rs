//! The search: a seeded Latin-hypercube design over the bounds, evaluated in parallel, then
//! Nelder–Mead (argmin) from the best design points, one start per thread.
//!
//! Coordinates are unit ones (`u` ∈ [0, 1]ᵖ, see [`super::FreeParameter::value`]) so every
//! parameter moves on the same footing whatever its unit and scale. Nelder–Mead is
//! derivative-free, which the twin's objective needs: a feature such as the dominant frequency
//! moves in small steps with the parameters, so gradients by finite differences would be noise.
//! A step outside the unit box is evaluated at its projection and pays a quadratic penalty, which
//! keeps the simplex inside without bending the objective within the bounds.
//!
//! Deterministic: the design comes from ChaCha8 seeded with `seed`, each start's path is a
//! pure function of its starting point, and the best start is chosen by (cost, start index),
//! so the result does not depend on the thread count.

use std::sync::Mutex;

use argmin::core::{CostFunction, Error as ArgminError, Executor, State, TerminationReason};
use argmin::solver::neldermead::NelderMead;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::CalibrateError;
use crate::doe::latin_hypercube;

/// Cost of a point the twin could not simulate (diverged, invalid parameters): far above any
/// fit, finite so that Nelder–Mead can still order it.
pub const FAILED_COST: f64 = 1e12;
/// Penalty per squared unit-coordinate excess outside the bounds.
const OUTSIDE_PENALTY: f64 = 1e6;

/// How hard to search.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FitSettings {
    /// Latin-hypercube points evaluated before the local search (besides the nominal point); 0
    /// starts from the nominal point alone.
    pub design_points: usize,
    /// Nelder–Mead starts, from the best distinct design points (run in parallel).
    pub starts: usize,
    /// Largest number of Nelder–Mead iterations per start.
    pub max_iterations: u64,
    /// Convergence: the standard deviation of the simplex's costs below this (in squared
    /// tolerance units: 1e-3 is far below one tolerance of misfit).
    pub cost_tolerance: f64,
    /// Size of the initial simplex along each unit coordinate.
    pub initial_step: f64,
    /// Seed of the design.
    pub seed: u64,
}

impl Default for FitSettings {
    fn default() -> Self {
        Self { design_points: 16, starts: 2, max_iterations: 150, cost_tolerance: 1e-3, initial_step: 0.15, seed: 0 }
    }
}

impl FitSettings {
    /// Checks the settings, naming the key.
    pub fn check(&self) -> Result<(), CalibrateError> {
        let bad = |key: &str, reason: &str| Err(CalibrateError::Setting { key: key.into(), reason: reason.into() });
        if self.starts == 0 {
            return bad("fit.starts", "must be at least 1");
        }
        if self.max_iterations == 0 {
            return bad("fit.max_iterations", "must be at least 1");
        }
        if !(self.cost_tolerance.is_finite() && self.cost_tolerance > 0.0) {
            return bad("fit.cost_tolerance", "must be a positive number");
        }
        if !(self.initial_step > 0.0 && self.initial_step <= 0.5) {
            return bad("fit.initial_step", "must lie in (0, 0.5] (a share of each parameter's range)");
        }
        Ok(())
    }
}

/// Which part of the search an evaluation belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// The nominal point and the Latin-hypercube design.
    Design,
    /// A Nelder–Mead start.
    NelderMead,
    /// The finite differences of the identifiability analysis.
    Sensitivity,
    /// The identifiability analysis's check of each claimed parameter along its valley.
    Valley,
}

impl Phase {
    /// Name as in the `calibration_trace` dataset.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Design => "design",
            Phase::NelderMead => "nelder_mead",
            Phase::Sensitivity => "sensitivity",
            Phase::Valley => "valley",
        }
    }
}

/// One evaluation of the objective.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// Part of the search.
    pub phase: Phase,
    /// Nelder–Mead start (None in the design and sensitivity phases).
    pub start: Option<usize>,
    /// Unit coordinates evaluated (inside the bounds).
    pub u: Vec<f64>,
    /// Sum of squared residuals (plus any bound penalty), or [`FAILED_COST`].
    pub cost: f64,
    /// The residuals, if the point was simulated.
    pub residuals: Option<Vec<f64>>,
    /// Why the point could not be simulated.
    pub error: Option<String>,
}

/// What the search found.
#[derive(Debug, Clone, PartialEq)]
pub struct Fit {
    /// Best unit coordinates.
    pub best_u: Vec<f64>,
    /// Its cost.
    pub best_cost: f64,
    /// Its residuals.
    pub best_residuals: Vec<f64>,
    /// Start that found it.
    pub best_start: usize,
    /// Whether that start met the cost tolerance (else it ran out of iterations).
    pub converged: bool,
    /// Nelder–Mead iterations of that start.
    pub iterations: u64,
    /// Every evaluation, in order: design, then start 0, start 1, ….
    pub evaluations: Vec<Evaluation>,
}

/// The objective: residuals (in tolerance units) of the twin at unit coordinates `u`, or why it
/// could not be simulated there.
pub trait Objective: Sync {
    /// Residual vector at `u` (each component inside the bounds).
    fn residuals(&self, u: &[f64]) -> Result<Vec<f64>, String>;
}

impl<F: Fn(&[f64]) -> Result<Vec<f64>, String> + Sync> Objective for F {
    fn residuals(&self, u: &[f64]) -> Result<Vec<f64>, String> {
        self(u)
    }
}

/// Evaluates `objective` at `u` (projected onto the unit box; the excess is penalised).
pub fn evaluate(objective: &dyn Objective, u: &[f64], phase: Phase, start: Option<usize>) -> Evaluation {
    let inside: Vec<f64> = u.iter().map(|v| v.clamp(0.0, 1.0)).collect();
    let excess: f64 = u.iter().zip(&inside).map(|(a, b)| (a - b).powi(2)).sum();
    match objective.residuals(&inside) {
        Ok(r) if r.iter().all(|v| v.is_finite()) => {
            let cost = r.iter().map(|v| v * v).sum::<f64>() + OUTSIDE_PENALTY * excess;
            Evaluation { phase, start, u: inside, cost, residuals: Some(r), error: None }
        }
        Ok(r) => Evaluation {
            phase,
            start,
            u: inside,
            cost: FAILED_COST,
            residuals: None,
            error: Some(format!("non-finite residuals {r:?}")),
        },
        Err(e) => Evaluation { phase, start, u: inside, cost: FAILED_COST, residuals: None, error: Some(e) },
    }
}

/// One Nelder–Mead start as an argmin problem; every evaluation is kept.
struct Start<'a> {
    objective: &'a dyn Objective,
    index: usize,
    trace: Mutex<Vec<Evaluation>>,
}

impl CostFunction for Start<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, u: &Vec<f64>) -> Result<f64, ArgminError> {
        let e = evaluate(self.objective, u, Phase::NelderMead, Some(self.index));
        let c = e.cost;
        self.trace.lock().map_err(|_| ArgminError::msg("trace lock poisoned"))?.push(e);
        Ok(c)
    }
}

/// Result of one start.
struct StartResult {
    trace: Vec<Evaluation>,
    best: Vec<f64>,
    cost: f64,
    converged: bool,
    iterations: u64,
}

fn run_start(
    objective: &dyn Objective,
    index: usize,
    from: &[f64],
    settings: &FitSettings,
) -> Result<StartResult, CalibrateError> {
    let p = from.len();
    // Initial simplex: the start and one step along each coordinate, stepping inwards at a bound.
    let mut simplex = vec![from.to_vec()];
    for j in 0..p {
        let mut v = from.to_vec();
        v[j] = if v[j] + settings.initial_step <= 1.0 {
            v[j] + settings.initial_step
        } else {
            v[j] - settings.initial_step
        };
        simplex.push(v);
    }
    let solver = NelderMead::new(simplex)
        .with_sd_tolerance(settings.cost_tolerance)
        .map_err(|e| CalibrateError::Optimiser(e.to_string()))?;
    let problem = Start { objective, index, trace: Mutex::new(Vec::new()) };
    let res = Executor::new(problem, solver)
        .configure(|s| s.max_iters(settings.max_iterations))
        .run()
        .map_err(|e| CalibrateError::Optimiser(e.to_string()))?;
    let state = res.state();
    let best = state.get_best_param().cloned().unwrap_or_else(|| from.to_vec());
    let cost = state.get_best_cost();
    let converged = matches!(state.get_termination_reason(), Some(TerminationReason::SolverConverged));
    let iterations = state.get_iter();
    let problem = res.problem.problem.ok_or_else(|| CalibrateError::Optimiser("problem not returned".into()))?;
    let trace = problem.trace.into_inner().map_err(|_| CalibrateError::Optimiser("trace lock poisoned".into()))?;
    Ok(StartResult { trace, best, cost, converged, iterations })
}

/// Searches `p` unit coordinates for the least cost of `objective`, from `nominal` (the rig
/// file's values) and a Latin-hypercube design.
///
/// Errors: `p == 0`, invalid settings, or every design point failing to simulate (the message
/// gives the first failure: no fit can start from nothing).
pub fn fit(objective: &dyn Objective, nominal: &[f64], settings: &FitSettings) -> Result<Fit, CalibrateError> {
    settings.check()?;
    let p = nominal.len();
    if p == 0 {
        return Err(CalibrateError::Setting { key: "parameters".into(), reason: "no free parameters to fit".into() });
    }
    let mut points = vec![nominal.to_vec()];
    if settings.design_points >= 2 {
        let d = latin_hypercube(p, settings.design_points, settings.seed)
            .map_err(|e| CalibrateError::Setting { key: "fit.design_points".into(), reason: e.to_string() })?;
        points.extend(d.points.into_iter().map(|c| c.into_iter().map(|x| 0.5 * (x + 1.0)).collect()));
    }
    let design: Vec<Evaluation> = points.par_iter().map(|u| evaluate(objective, u, Phase::Design, None)).collect();
    let mut order: Vec<usize> = (0..design.len()).filter(|&i| design[i].error.is_none()).collect();
    if order.is_empty() {
        let why = design[0].error.clone().unwrap_or_default();
        return Err(CalibrateError::NoFeasiblePoint { points: design.len(), first: why });
    }
    order.sort_by(|&a, &b| design[a].cost.total_cmp(&design[b].cost).then(a.cmp(&b)));
    let starts: Vec<Vec<f64>> = order.iter().take(settings.starts).map(|&i| design[i].u.clone()).collect();
    let results: Vec<StartResult> =
        starts.par_iter().enumerate().map(|(i, u)| run_start(objective, i, u, settings)).collect::<Result<_, _>>()?;
    let (best_start, best) = results
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.cost.total_cmp(&b.1.cost).then(a.0.cmp(&b.0)))
        .expect("at least one start");
    let best_eval = best
        .trace
        .iter()
        .chain(&design)
        .filter(|e| e.residuals.is_some())
        .min_by(|a, b| a.cost.total_cmp(&b.cost))
        .expect("the start's own point was simulated");
    let (best_u, best_cost, best_residuals) = if best_eval.cost < best.cost {
        (best_eval.u.clone(), best_eval.cost, best_eval.residuals.clone().unwrap_or_default())
    } else {
        let e = evaluate(objective, &best.best, Phase::NelderMead, Some(best_start));
        (e.u, e.cost, e.residuals.unwrap_or_default())
    };
    let (converged, iterations) = (best.converged, best.iterations);
    let mut evaluations = design;
    for r in results {
        evaluations.extend(r.trace);
    }
    Ok(Fit { best_u, best_cost, best_residuals, best_start, converged, iterations, evaluations })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Residuals of a two-parameter problem with its minimum at u = (0.3, 0.7).
    fn bowl(u: &[f64]) -> Result<Vec<f64>, String> {
        Ok(vec![10.0 * (u[0] - 0.3), 10.0 * (u[1] - 0.7), 5.0 * (u[0] - 0.3) * (u[1] - 0.7)])
    }

    #[test]
    fn nelder_mead_finds_the_minimum_of_a_bowl() {
        let f = fit(&bowl, &[0.9, 0.1], &FitSettings::default()).unwrap();
        assert!(f.converged);
        assert!((f.best_u[0] - 0.3).abs() < 0.01 && (f.best_u[1] - 0.7).abs() < 0.01, "{:?}", f.best_u);
        assert!(f.evaluations.iter().any(|e| e.phase == Phase::NelderMead));
        assert_eq!(f.evaluations.iter().filter(|e| e.phase == Phase::Design).count(), 17);
    }

    #[test]
    fn a_minimum_on_a_bound_is_found_on_it() {
        let edge = |u: &[f64]| -> Result<Vec<f64>, String> { Ok(vec![3.0 * (u[0] + 0.5), 4.0 * (u[1] - 0.5)]) };
        let f = fit(&edge, &[0.5, 0.5], &FitSettings::default()).unwrap();
        assert!(f.best_u[0] < 0.01 && (f.best_u[1] - 0.5).abs() < 0.01, "{:?}", f.best_u);
    }

    #[test]
    fn the_result_does_not_depend_on_the_thread_count() {
        let run = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| fit(&bowl, &[0.9, 0.1], &FitSettings { starts: 3, ..FitSettings::default() }).unwrap())
        };
        assert_eq!(run(1), run(3));
    }

    #[test]
    fn running_out_of_iterations_is_not_convergence() {
        let f = fit(
            &bowl,
            &[0.9, 0.1],
            &FitSettings { max_iterations: 3, design_points: 0, starts: 1, ..Default::default() },
        )
        .unwrap();
        assert!(!f.converged);
        assert_eq!(f.iterations, 3);
    }

    #[test]
    fn failed_points_are_kept_and_a_fit_needs_one_good_point() {
        let half = |u: &[f64]| -> Result<Vec<f64>, String> {
            if u[0] > 0.6 { Err("diverged".into()) } else { Ok(vec![100.0 * (u[0] - 0.2)]) }
        };
        let f = fit(&half, &[0.9], &FitSettings::default()).unwrap();
        assert!((f.best_u[0] - 0.2).abs() < 0.01);
        assert!(f.evaluations.iter().any(|e| e.error.as_deref() == Some("diverged") && e.cost == FAILED_COST));
        let never = |_: &[f64]| -> Result<Vec<f64>, String> { Err("twin rejected".into()) };
        let e = fit(&never, &[0.5], &FitSettings::default()).unwrap_err();
        assert!(e.to_string().contains("twin rejected"), "{e}");
    }
}
