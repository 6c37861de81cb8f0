//! The indirect method, as in the paper: the Euler-Lagrange equations of
//! `F = T_m^T T_m` (eq. (13)-(15)), integrated by RK4 (eq. (17)) and solved by
//! shooting, here multiple shooting with Newton's method.
//!
//! First-order form (eq. (16)) with Ostrogradsky's momenta, an invertible change of
//! variables from the paper's `X = (theta, dtheta, ddtheta, dddtheta)`:
//!
//! ```text
//! p2 = dF/dddtheta,  p1 = dF/ddtheta - dp2/dt,  dp1/dt = dF/dtheta    (eq. (14))
//! X  = (theta, dtheta, p1, p2)   -- 12 components for three joints
//! ```
//!
//! F is quadratic in `ddtheta` (`T_m = A(theta) ddtheta + b(theta, dtheta)`), so
//! `p2 = 2 A^T T_m` gives `T_m = A^-T p2 / 2` and `ddtheta = A^-1 (T_m - b)`. With all of
//! eq. (12) and the jerk penalty `eps |dddtheta|^2` the equations are 6th order:
//! `X = (theta, dtheta, ddtheta, p1, p2, p3)`, `p3 = 2 eps dddtheta`,
//! `dp3/dt = dF/dddtheta - p2`, `dp2/dt = dF/ddtheta - p1`, `dp1/dt = dF/dtheta`.
//!
//! Unknowns: the momenta at t = 0 (equivalently the paper's initial acceleration and jerk;
//! with the penalty, the initial jerk and its two derivatives) and the full state at the
//! start of every further shooting segment. Residuals: continuity between segments and
//! the end conditions. Every derivative (inside the right-hand side, and the
//! sensitivities for Newton's Jacobian) is exact, by nested dual numbers.
//!
//! This file owns the options and [`solve`] with its continuation in the penalty; the
//! right-hand side is in `rhs`, RK4 and the sensitivities in `integrate`, the starting
//! points in `guess`, the shooting Newton method in `shoot` and the assembly of the
//! [`Solution`] in `output`.

mod guess;
mod integrate;
mod output;
mod rhs;
mod shoot;
#[cfg(test)]
mod tests;

use super::{PlanError, PlanningModel, Problem, Solution, check_problem};
use guess::{continuation_guess, fast_rate, guess_state};
use shoot::shoot;

/// Options of the indirect method.
#[derive(Debug, Clone)]
pub struct IndirectOptions {
    /// Shooting segments.
    pub segments: usize,
    /// RK4 steps per segment.
    pub steps_per_segment: usize,
    /// Newton iterations.
    pub max_iterations: usize,
    /// Convergence: largest shooting residual relative to 1 + the largest unknown.
    pub tolerance: f64,
}

impl Default for IndirectOptions {
    fn default() -> Self {
        IndirectOptions {
            segments: 4,
            steps_per_segment: 25,
            max_iterations: 40,
            tolerance: 1e-10,
        }
    }
}

/// Solve with the indirect method. With the jerk penalty, a continuation in the penalty
/// starts where one shooting segment suffices and halves it per stage down to the
/// requested value, each stage started from the previous solution.
pub fn solve<M: PlanningModel>(
    p: &Problem<M>,
    opt: &IndirectOptions,
) -> Result<Solution, PlanError> {
    check_problem(p)?;
    if opt.segments < 1 || opt.steps_per_segment < 1 {
        return Err(PlanError::BadInput(
            "indirect method: segments and steps must be >= 1".into(),
        ));
    }
    let model = p.model;
    let eps = p.boundary.jerk_penalty();
    if eps == 0.0 {
        return shoot(p, opt, 0.0, &|t| guess_state(model, p, 0.0, t)).map(|x| x.0);
    }
    // fast-mode rate at eps = 1 is sqrt(lambda_max); one segment needs r T <= 8
    let root_lambda = fast_rate(model, &p.start, 1.0);
    let eps0 = (root_lambda * p.duration / 8.0).powi(2);
    if eps >= eps0 {
        return shoot(p, opt, eps, &|t| guess_state(model, p, eps, t)).map(|x| x.0);
    }
    let mut e = eps0;
    let (mut sol, mut samples, mut h) = shoot(p, opt, e, &|t| guess_state(model, p, e, t))?;
    let mut total_iter = sol.iterations;
    while e > eps {
        let e_new = (e / 2.0).max(eps);
        let n = model.n();
        // inside the boundary layers (width sqrt(eps)) the third derivative grows like
        // eps^-1/2, so p3 = 2 eps (third derivative) scales like eps^1/2
        let scale = (e_new / e).sqrt();
        let guess = continuation_guess(samples.clone(), h, n, scale);
        let r = shoot(p, opt, e_new, &guess)?;
        sol = r.0;
        samples = r.1;
        h = r.2;
        total_iter += sol.iterations;
        e = e_new;
    }
    sol.iterations = total_iter;
    Ok(sol)
}
