//! The direct method: the trajectory is the 7th-degree polynomial plus corrections
//!
//! ```text
//! theta_i(t) = poly7_i(t) + sum_j c_ij phi_j(t / T),   phi_j(u) = 4^m u^m (1-u)^m P_j(2u - 1)
//! ```
//!
//! with `P_j` the Legendre polynomials and `m = 2` (position and velocity fixed: the
//! corrections vanish with their first derivative at both ends) or `m = 3` (all of
//! eq. (12): also the acceleration). J (eq. (10)) is integrated by Gauss-Legendre
//! quadrature and minimised by Levenberg-Marquardt on the residuals
//! `sqrt(w_k) T_m(t_k)` (plus `sqrt(eps w_k) dddtheta(t_k)` with the jerk penalty). The
//! Jacobian is exact: dual numbers through the model give dT_m/d(theta, dtheta,
//! ddtheta), the basis derivatives are analytic. Motor torque limits (eq. (11)) are
//! enforced at dense check points by an augmented Lagrangian (multiplier updates with
//! a growing penalty weight) until the violation vanishes.
//!
//! Convergence. Levenberg-Marquardt on the sum of squares `S = |r|^2` stops at (a) an
//! accepted step (S does not grow) whose relative decrease `(S - S') / S` is at most
//! `tolerance`, (b) 12 damping tries without an accepted step, or (c) after
//! `max_iterations` iterations. It has *converged* when it stopped by (a), or when at
//! the returned coefficients the scaled gradient
//!
//! ```text
//! g_s = max_j |(J^T r)_j| / (|J_j| |r|)   <=   sqrt(tolerance)
//! ```
//!
//! (`J_j` the Jacobian's columns: `g_s` is the largest cosine between the residual and
//! a column, and `g_s^2 S` is the decrease of the linearised S by the best step along
//! that one coefficient, so no single coefficient can lower S by more than the
//! relative `tolerance`). Otherwise the solve fails with [`PlanError::NoConvergence`],
//! `residual = g_s` at the last iterate; a last iterate is never returned as an
//! optimum. With torque limits the test applies to the last round (whose coefficients
//! are returned); earlier rounds only start the next one. The rounds end when the
//! worst relative violation `max_k max(0, |T_m,k| / L_k - 1)` at the check points is
//! at most 1e-6 without the penalty, at most 1e-5 with J settled to 1e-9, or after 40
//! rounds; a violation then above [`LIMIT_TOLERANCE`] (1e-3) fails with
//! [`PlanError::LimitsInfeasible`], one at or below it is returned in
//! [`Coefficients::limit_violation`]. The reported gradients
//! ([`Coefficients::grad_norm`], `Solution::solver_residual`) are those at the
//! returned coefficients.
//!
//! This file owns the options and [`solve`] (sampling and checks of the optimum); the
//! basis and quadrature are in `basis`, the residual rows and their Jacobian in
//! `residuals`, Levenberg-Marquardt and the penalty rounds in `fit`, the torques at
//! the check points in `limits`. The grid-energy objective is in `grid_fit` and
//! `grid_solve`, the general NLP in `nlp` (and Levenberg-Marquardt over an augmented
//! Lagrangian for sums of squares in `lm_al`), the palletizing moves (the piecewise family
//! with exactly vertical lift and approach, path constraints) in `moves`,
//! `moves_piecewise`, `moves_nlp` and `moves_solve`.

mod basis;
mod fit;
mod grid_fit;
mod grid_hessian;
mod grid_solve;
#[cfg(test)]
mod grid_tests;
mod limits;
mod lm_al;
mod moves;
mod moves_nlp;
mod moves_piecewise;
mod moves_solve;
#[cfg(test)]
mod moves_tests;
mod newton_al;
mod nlp;
mod residuals;

pub use basis::{BasisTrajectory, JointStates, basis_at, gauss_legendre};
pub use fit::{Coefficients, LIMIT_TOLERANCE, solve_coefficients};
pub use grid_fit::JointLimits;
pub use grid_solve::{
    GRID_CONSTRAINT_TOLERANCE, GridMethod, GridSolve, solve_grid, solve_grid_with,
};
pub use moves::{MovesMethod, MovesObjective, MovesOptions, MovesPlan, MovesProblem};
pub use moves_piecewise::PiecewiseTrajectory;
pub use moves_solve::solve_moves;

use super::{PlanError, PlanningModel, Problem, Solution, limit_check};

/// Options of the direct method.
#[derive(Debug, Clone)]
pub struct DirectOptions {
    /// Basis functions per joint.
    pub basis: usize,
    /// Gauss-Legendre points.
    pub quadrature: usize,
    /// Levenberg-Marquardt iterations per penalty round (a round that runs out without
    /// meeting the convergence test fails the solve when it is the last).
    pub max_iterations: usize,
    /// Stop when the relative decrease of the objective is below this; the
    /// convergence test (module doc) also accepts a scaled gradient up to its root.
    pub tolerance: f64,
    /// Points where the torque limits are checked and penalised.
    pub limit_points: usize,
    /// Sampling of the returned trajectory, s.
    pub output_dt: f64,
}

impl Default for DirectOptions {
    fn default() -> Self {
        DirectOptions {
            basis: 10,
            quadrature: 40,
            max_iterations: 60,
            tolerance: 1e-13,
            limit_points: 200,
            output_dt: 1e-3,
        }
    }
}

/// Solve with the direct method. `warm` is an optional coefficient vector (joint-major,
/// `basis` per joint) to start from. Returns the solution (sampled at
/// `opt.output_dt`, limits checked there) and its coefficients.
pub fn solve<M: PlanningModel>(
    p: &Problem<M>,
    opt: &DirectOptions,
    warm: Option<&[f64]>,
) -> Result<(Solution, Vec<f64>), PlanError> {
    let c = solve_coefficients(p, opt, warm)?;
    let model = p.model;
    let n = model.n();
    let tt = p.duration;
    let m = c.traj.m;
    let traj = c.traj;
    let limits = p.torque_limits.clone();
    let sampled = traj.sample("energy_optimal_direct", opt.output_dt);
    let (peak, met, violation) = limit_check(model, &sampled, &limits);
    // boundary residual: exact by construction up to round-off; measure it
    let mut st = vec![[0.0; 4]; n];
    let mut bres: f64 = 0.0;
    for (t, target) in [(0.0, &p.start), (tt, &p.goal)] {
        traj.state(t, &mut st);
        for i in 0..n {
            bres = bres.max((st[i][0] - target[i]).abs()).max(st[i][1].abs());
            if m == 3 {
                bres = bres.max(st[i][2].abs());
            }
        }
    }
    let (last_j, obj, total_iter, grad_norm) = (c.j, c.objective, c.iterations, c.grad_norm);
    let coeffs = traj.coeffs.clone();
    Ok((
        Solution {
            method: "direct",
            boundary: p.boundary,
            trajectory: sampled,
            j: last_j,
            objective: obj,
            iterations: total_iter,
            boundary_residual: bres,
            max_abs_tm: peak,
            limits_met: met,
            limit_violation: violation,
            solver_residual: grad_norm,
        },
        coeffs,
    ))
}
