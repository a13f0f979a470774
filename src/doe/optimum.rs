//! The optimum of a response surface inside box bounds: dense grid, then a compass (pattern) search
//! from the best grid point, clamped to the box. Deterministic; finds the global optimum of the grid
//! resolution and refines it locally, which handles saddle surfaces and optima on the boundary where
//! a stationary-point formula would not.

use serde::{Deserialize, Serialize};

use super::surface::ResponseSurface;

/// Whether the response is to be minimised or maximised.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Goal {
    /// Smallest response (e.g. fatigue damage).
    #[default]
    Minimize,
    /// Largest response.
    Maximize,
}

impl Goal {
    /// The snake_case name.
    pub fn name(self) -> &'static str {
        match self {
            Goal::Minimize => "minimize",
            Goal::Maximize => "maximize",
        }
    }

    /// The other goal.
    pub fn opposite(self) -> Goal {
        match self {
            Goal::Minimize => Goal::Maximize,
            Goal::Maximize => Goal::Minimize,
        }
    }

    fn better(self, a: f64, b: f64) -> bool {
        match self {
            Goal::Minimize => a < b,
            Goal::Maximize => a > b,
        }
    }
}

/// The located optimum.
#[derive(Debug, Clone, PartialEq)]
pub struct Optimum {
    /// Coordinates (units of the fit).
    pub x: Vec<f64>,
    /// Predicted response there.
    pub value: f64,
    /// Per factor: whether the optimum sits on a bound.
    pub on_bound: Vec<bool>,
}

/// Grid points per factor for `k` factors: about 2·10⁵ evaluations in total, 3…201 per factor.
fn grid_size(k: usize) -> usize {
    ((2e5f64).powf(1.0 / k as f64).floor() as usize).clamp(3, 201)
}

/// Optimum of `model` for `goal` over the box `bounds` (one (lo, hi) per factor, lo ≤ hi).
pub fn optimise(model: &ResponseSurface, bounds: &[(f64, f64)], goal: Goal) -> Optimum {
    let k = bounds.len();
    let g = grid_size(k);
    let at = |idx: &[usize]| -> Vec<f64> {
        idx.iter().zip(bounds).map(|(&i, &(lo, hi))| lo + (hi - lo) * i as f64 / (g - 1) as f64).collect()
    };
    let mut idx = vec![0usize; k];
    let mut best_x = at(&idx);
    let mut best = model.predict(&best_x);
    let total = g.checked_pow(k as u32).unwrap_or(usize::MAX);
    for _ in 1..total {
        for slot in idx.iter_mut() {
            *slot += 1;
            if *slot < g {
                break;
            }
            *slot = 0;
        }
        let x = at(&idx);
        let v = model.predict(&x);
        if goal.better(v, best) {
            best = v;
            best_x = x;
        }
    }
    // compass search: step starts at one grid spacing and halves down to 1e-10 of the range
    let mut step: Vec<f64> = bounds.iter().map(|(lo, hi)| (hi - lo) / (g - 1) as f64).collect();
    let floor: Vec<f64> = bounds.iter().map(|(lo, hi)| 1e-10 * (hi - lo).abs().max(1e-300)).collect();
    while step.iter().zip(&floor).any(|(s, f)| s > f) {
        let mut improved = false;
        for j in 0..k {
            for dir in [-1.0, 1.0] {
                let mut x = best_x.clone();
                x[j] = (x[j] + dir * step[j]).clamp(bounds[j].0, bounds[j].1);
                let v = model.predict(&x);
                if goal.better(v, best) {
                    best = v;
                    best_x = x;
                    improved = true;
                }
            }
        }
        if !improved {
            for s in &mut step {
                *s *= 0.5;
            }
        }
    }
    let on_bound = best_x
        .iter()
        .zip(bounds)
        .map(|(x, (lo, hi))| {
            let tol = 1e-8 * (hi - lo).abs().max(1e-300);
            (x - lo).abs() <= tol || (x - hi).abs() <= tol
        })
        .collect();
    Optimum { x: best_x, value: best, on_bound }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::doe::design::full_factorial;
    use crate::doe::terms::{ModelOrder, polynomial};

    fn fit(f: impl Fn(&[f64]) -> f64) -> ResponseSurface {
        let x = full_factorial(&[4, 4]).unwrap().points;
        let y: Vec<f64> = x.iter().map(|r| f(r)).collect();
        ResponseSurface::fit(&polynomial(2, ModelOrder::Quadratic), &x, &y).unwrap()
    }

    #[test]
    fn interior_minimum_and_boundary_maximum() {
        // bowl with minimum at (0.3, −0.2) = 1
        let m = fit(|x| 1.0 + (x[0] - 0.3).powi(2) + 2.0 * (x[1] + 0.2).powi(2));
        let b = [(-1.0, 1.0), (-1.0, 1.0)];
        let o = optimise(&m, &b, Goal::Minimize);
        assert!((o.x[0] - 0.3).abs() < 1e-6 && (o.x[1] + 0.2).abs() < 1e-6, "{:?}", o.x);
        assert!((o.value - 1.0).abs() < 1e-10);
        assert_eq!(o.on_bound, vec![false, false]);
        // its maximum is the far corner (−1, 1): 1 + 1.69 + 2·1.44
        let o = optimise(&m, &b, Goal::Maximize);
        assert_eq!(o.x, vec![-1.0, 1.0]);
        assert!((o.value - (1.0 + 1.69 + 2.88)).abs() < 1e-9);
        assert_eq!(o.on_bound, vec![true, true]);
    }

    #[test]
    fn saddle_optimum_is_on_the_boundary() {
        // y = x1² − x2²: stationary point (0, 0) is a saddle; min over the box at x1 = 0, x2 = ±1
        let m = fit(|x| x[0] * x[0] - x[1] * x[1]);
        let o = optimise(&m, &[(-1.0, 1.0), (-1.0, 1.0)], Goal::Minimize);
        assert!(o.x[0].abs() < 1e-6 && (o.x[1].abs() - 1.0).abs() < 1e-12, "{:?}", o.x);
        assert!((o.value + 1.0).abs() < 1e-9);
        assert_eq!(o.on_bound, vec![false, true]);
    }
}
