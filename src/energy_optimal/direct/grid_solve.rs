//! [`solve_grid`]: the direct method with the grid-energy objective (`grid_fit`),
//! solved by the augmented Lagrangian over BFGS (`nlp`; [`GridMethod::Bfgs`], the
//! default) or over a damped Newton method on the objective's generalized Gauss-Newton
//! matrix with a secant correction (`newton_al`, `grid_hessian`; [`GridMethod::Newton`]),
//! and its checks: the boundary residual, the limits at 1 ms, J of the result.
//!
//! Why BFGS stays the default (measured 2026-12-12 on the Fig. 6 task, basis 12, cold,
//! joint 4 on the bus; `tests/grid_energy.rs`, `benches/grid_energy.rs`): both reach the
//! same optimum (objectives within 1e-11), Newton in 127 iterations (149 evaluations)
//! against BFGS's 154 (172), but a Newton iteration costs more (the model Hessian at
//! every trial point, one constraint-gradient pass per active row), so the Newton solve
//! took about 4.5x BFGS's time in the bench (123 against 27 ms, under a load of 6.5 on
//! 2 cores).
//!
//! Convergence (both methods): the largest gradient component of the augmented
//! Lagrangian at most `1e-6 max(|E_0|, 1)` per unit coefficient (`E_0` the objective at
//! the start) and the largest scaled constraint violation at most
//! [`GRID_CONSTRAINT_TOLERANCE`]; otherwise [`PlanError::NlpNoConvergence`] with both at
//! the last iterate.

use super::DirectOptions;
use super::basis::BasisTrajectory;
use super::grid_fit::{GridNlp, JointLimits};
use super::newton_al::{NewtonOptions, minimise_newton};
use super::nlp::{NlpOptions, minimise};
use super::residuals::{Fit, Scratches};
use crate::energy_optimal::grid::GridModel;
use crate::energy_optimal::{
    PlanError, PlanningModel, Problem, Solution, check_problem, limit_check,
};

/// Largest accepted scaled violation of a drive limit (1e-4: 0.01 % of a torque or speed
/// limit).
pub const GRID_CONSTRAINT_TOLERANCE: f64 = 1e-4;

/// A grid-energy optimum.
#[derive(Debug, Clone)]
pub struct GridSolve {
    pub solution: Solution,
    /// Coefficients (joint-major, `basis` per joint).
    pub coeffs: Vec<f64>,
    /// The optimum as a basis trajectory (what `coeffs` describe).
    pub traj: BasisTrajectory,
    /// The smoothed grid energy (the objective without the jerk term), J.
    pub grid_energy: f64,
    /// Objective evaluations.
    pub evaluations: usize,
    /// Largest scaled constraint violation at the optimum.
    pub violation: f64,
}

/// The inner method of the grid-energy solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum GridMethod {
    /// BFGS (`nlp`), preconditioned by J's Gauss-Newton matrix.
    #[default]
    Bfgs,
    /// Damped Newton on the generalized Gauss-Newton matrix with a symmetric rank-one
    /// secant correction (`newton_al`, `grid_hessian`).
    Newton,
}

/// [`solve_grid_with`] by [`GridMethod::Bfgs`] (the default: module doc).
pub fn solve_grid<M: PlanningModel>(
    p: &Problem<M>,
    grid: &GridModel,
    limits: &[JointLimits],
    opt: &DirectOptions,
    warm: Option<&[f64]>,
) -> Result<GridSolve, PlanError> {
    solve_grid_with(p, grid, limits, opt, warm, GridMethod::Bfgs)
}

/// Minimise the model's grid energy under `grid`'s policy (its joints: the planned
/// ones, or those and the model's dependent joints), with the drive limits `limits` (one
/// per planned joint, or one per joint of `grid`) at the check points. `warm` is an
/// optional start.
pub fn solve_grid_with<M: PlanningModel>(
    p: &Problem<M>,
    grid: &GridModel,
    limits: &[JointLimits],
    opt: &DirectOptions,
    warm: Option<&[f64]>,
    method: GridMethod,
) -> Result<GridSolve, PlanError> {
    const METHOD: &str = "direct (grid energy)";
    check_problem(p)?;
    let (n, nd) = (p.model.n(), p.model.dependents());
    if grid.joints() != n && grid.joints() != n + nd {
        return Err(PlanError::BadInput(format!(
            "a grid model of {} joints for {n} planned and {nd} dependent joints",
            grid.joints()
        )));
    }
    if limits.len() != n && limits.len() != grid.joints() {
        return Err(PlanError::BadInput(format!(
            "{} joint limits for {n} planned joints (and {} modelled)",
            limits.len(),
            grid.joints()
        )));
    }
    let (fit, poly7) = Fit::new(p, opt)?;
    let x0: Vec<f64> = match warm {
        Some(w) if w.len() == fit.np => w.to_vec(),
        _ => vec![0.0; fit.np],
    };
    let model = p.model;
    let mut nlp = GridNlp {
        fit: &fit,
        traj: BasisTrajectory {
            poly7,
            coeffs: x0.clone(),
            nb: fit.nb,
            m: fit.m,
        },
        grid,
        limits: limits.to_vec(),
        scr: Scratches {
            dual: model.scratch::<num_dual::Dual64>(),
            f: model.scratch::<f64>(),
        },
        st: vec![[0.0; 4]; fit.n],
        jerk: fit.eps,
        evaluations: 0,
    };
    let mut g0 = vec![0.0; fit.np];
    let e0 = super::nlp::Nlp::objective(&mut nlp, &x0, &mut g0);
    let solved = run(&mut nlp, &x0, e0, opt, method);
    let s = solved.map_err(|f| match f.interrupted {
        true => PlanError::Interrupted {
            method: METHOD,
            iterations: f.iterations,
        },
        false => PlanError::NlpNoConvergence {
            method: METHOD,
            iterations: f.iterations,
            gradient: f.gradient,
            violation: f.violation,
        },
    })?;
    nlp.traj.coeffs.copy_from_slice(&s.x);
    let j = nlp.j();
    let jerk = p.boundary.jerk_penalty();
    let traj = nlp.traj.clone();
    let evaluations = nlp.evaluations;
    let sampled = traj.sample("grid_optimal_direct", opt.output_dt);
    let (peak, met, violation) = limit_check(model, &sampled, &p.torque_limits);
    let n = model.n();
    let mut st = vec![[0.0; 4]; n];
    let mut bres: f64 = 0.0;
    for (t, target) in [(0.0, &p.start), (p.duration, &p.goal)] {
        traj.state(t, &mut st);
        for i in 0..n {
            bres = bres.max((st[i][0] - target[i]).abs()).max(st[i][1].abs());
            if traj.m == 3 {
                bres = bres.max(st[i][2].abs());
            }
        }
    }
    // the objective without the jerk term: the smoothed grid energy
    let jerk_term = if jerk > 0.0 {
        s.f - grid_only(&mut nlp, &s.x)
    } else {
        0.0
    };
    Ok(GridSolve {
        solution: Solution {
            method: METHOD,
            boundary: p.boundary,
            trajectory: sampled,
            j,
            objective: s.f,
            iterations: s.iterations,
            boundary_residual: bres,
            max_abs_tm: peak,
            limits_met: met,
            limit_violation: violation,
            solver_residual: s.gradient,
        },
        coeffs: s.x,
        traj,
        grid_energy: s.f - jerk_term,
        evaluations,
        violation: s.violation,
    })
}

// the solve of `nlp` from `x0` by `method` (`e0` the objective at `x0`)
fn run<M: PlanningModel>(
    nlp: &mut GridNlp<'_, '_, M>,
    x0: &[f64],
    e0: f64,
    opt: &DirectOptions,
    method: GridMethod,
) -> Result<super::nlp::NlpSolution, super::nlp::NlpFailure> {
    match method {
        GridMethod::Newton => {
            let nopt = NewtonOptions {
                gradient_tolerance: 1e-6 * e0.abs().max(1.0),
                constraint_tolerance: GRID_CONSTRAINT_TOLERANCE,
                max_inner: 10 * opt.max_iterations.max(10),
                max_outer: 30,
                rho0: 10.0 * e0.abs().max(1.0),
                lambda0: 1e-3,
                secant: true,
            };
            minimise_newton(nlp, x0, &nopt)
        }
        GridMethod::Bfgs => {
            let nopt = NlpOptions {
                gradient_tolerance: 1e-6 * e0.abs().max(1.0),
                constraint_tolerance: GRID_CONSTRAINT_TOLERANCE,
                max_inner: 40 * opt.max_iterations.max(10),
                max_outer: 30,
                max_first_step: 0.05,
                rho0: 10.0 * e0.abs().max(1.0),
                initial_inverse_hessian: gauss_newton_inverse(nlp.fit, &nlp.traj, nlp.fit.model),
            };
            minimise(nlp, x0, &nopt)
        }
    }
}

// The preconditioner: the inverse of the Gauss-Newton matrix `A^T A` of J's torque
// residuals at `x0` (the grid energy's copper and mechanical parts are quadratic and
// linear in the torques, so its Hessian is close to a multiple of it), with a ridge of
// 1e-9 of its mean diagonal. `None` when it cannot be inverted.
pub(super) fn gauss_newton_inverse<M: PlanningModel>(
    fit: &Fit<'_, M>,
    traj: &BasisTrajectory,
    model: &M,
) -> Option<Vec<f64>> {
    let mut scr = Scratches {
        dual: model.scratch::<num_dual::Dual64>(),
        f: model.scratch::<f64>(),
    };
    let a = fit.assemble(traj, 0.0, &[], &mut scr, true).jac;
    let mut ata = a.transpose() * &a;
    let n = ata.nrows();
    let ridge = 1e-9 * ata.trace() / n as f64;
    for i in 0..n {
        ata[(i, i)] += ridge;
    }
    let inv = ata.cholesky()?.inverse();
    Some(inv.iter().copied().collect())
}

// the smoothed grid energy alone at x (the objective with the penalty switched off)
fn grid_only<M: PlanningModel>(nlp: &mut GridNlp<'_, '_, M>, x: &[f64]) -> f64 {
    let mut g = vec![0.0; x.len()];
    let saved = nlp.penalty_off();
    let e = super::nlp::Nlp::objective(nlp, x, &mut g);
    nlp.penalty_restore(saved);
    e
}
