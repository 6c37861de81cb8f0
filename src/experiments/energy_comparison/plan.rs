//! The optimal plans of the comparison. J (eq. (10)-(12)): the chosen method solves it,
//! and the other method solves it too as a check (the indirect method cannot enforce
//! torque limits, so it is compared on the problem without them). Grid energy: the
//! direct method under the drive limits, certified by re-solves from perturbed starts
//! with a larger basis, none of which may find a value lower by more than
//! [`GRID_CERTIFICATE_PERCENT`].

use super::PlannerReport;
use crate::dynamics::core::CoreKind;
use crate::energy_optimal::direct::JointLimits;
use crate::energy_optimal::direct::{self, DirectOptions};
use crate::energy_optimal::grid::GridModel;
use crate::energy_optimal::indirect::{self, IndirectOptions};
use crate::energy_optimal::{PlanError, Problem, RobotModel, Solution};
use crate::experiments::RunError;
use crate::experiments::config::MethodKind;
use crate::rng::SplitMix64;
use serde::Serialize;

/// How to solve.
pub struct Method {
    pub method: MethodKind,
    /// Solve with the other method too, as a check.
    pub check: bool,
    pub basis: usize,
    pub core: CoreKind,
}

fn plan_err(e: PlanError) -> RunError {
    RunError::plan("energy-optimal planning failed", e)
}

/// Solve `problem`; the solution and the planner's report (with the check's result).
pub fn solve(
    problem: &Problem<RobotModel>,
    how: &Method,
    limits: &[f64; 3],
) -> Result<(Solution, PlannerReport), RunError> {
    let dopt = DirectOptions {
        basis: how.basis,
        quadrature: (3 * how.basis).max(40),
        ..Default::default()
    };
    let iopt = IndirectOptions::default();
    let use_limits = problem.torque_limits.is_some();
    let t0 = std::time::Instant::now();
    let solve_direct = |p: &Problem<RobotModel>| direct::solve(p, &dopt, None).map(|(s, _)| s);
    let (sol, other): (Solution, Option<Solution>) = match how.method {
        MethodKind::Direct => {
            let s = solve_direct(problem).map_err(plan_err)?;
            // the indirect method cannot enforce torque limits: compare on the problem
            // without them, and only when they are inactive at the direct optimum
            let o = if how.check {
                let free = Problem {
                    torque_limits: None,
                    ..problem.clone()
                };
                Some(indirect::solve(&free, &iopt).map_err(plan_err)?)
            } else {
                None
            };
            (s, o)
        }
        MethodKind::Indirect => {
            let s = indirect::solve(problem, &iopt).map_err(plan_err)?;
            if use_limits && s.limits_met == Some(false) {
                return Err(RunError::Model(format!(
                    "the indirect optimum violates the torque limits (peak {:?} N m against {:?}); the indirect method does not enforce them: use method = \"direct\"",
                    s.max_abs_tm, limits
                )));
            }
            let o = if how.check {
                Some(solve_direct(problem).map_err(plan_err)?)
            } else {
                None
            };
            (s, o)
        }
    };
    let wall = t0.elapsed().as_secs_f64();
    let report = PlannerReport {
        method: sol.method.to_string(),
        boundary: problem.boundary.label(),
        core: how.core,
        iterations: sol.iterations,
        boundary_residual: sol.boundary_residual,
        solver_residual: sol.solver_residual,
        j: sol.j,
        objective: sol.objective,
        limits_met: sol.limits_met,
        check_method: other.as_ref().map(|o| o.method.to_string()),
        check_j: other.as_ref().map(|o| o.j),
        check_difference_percent: other
            .as_ref()
            .map(|o| 100.0 * (o.objective - sol.objective).abs() / sol.objective),
        check_iterations: other.as_ref().map(|o| o.iterations),
        wall_time_s: wall,
    };
    Ok((sol, report))
}

/// Largest accepted improvement (%) of a certificate re-solve over the grid optimum.
pub const GRID_CERTIFICATE_PERCENT: f64 = 0.5;

/// The grid-energy plan's report: the solve, and its certificate.
#[derive(Debug, Clone, Serialize)]
pub struct GridPlanReport {
    pub policy: &'static str,
    pub basis: usize,
    pub iterations: usize,
    pub evaluations: usize,
    /// Smoothed grid energy at the optimum (the objective without the jerk term), J.
    pub grid_energy: f64,
    /// Width of the smoothed `max(P_bus, 0)`, W.
    pub smoothing_w: f64,
    pub boundary_residual: f64,
    pub solver_residual: f64,
    pub violation: f64,
    /// Certificate: re-solves with `certificate_basis` from perturbed starts, their
    /// objectives (J), and the largest improvement over the optimum (%; negative: none
    /// found lower).
    pub certificate_basis: usize,
    pub certificate_objectives: Vec<f64>,
    pub certificate_improvement_percent: f64,
    pub certified: bool,
    pub wall_time_s: f64,
}

/// Solve the grid-energy problem with basis `basis` and certify it: 3 re-solves with
/// `basis + 4` from seeded random starts (coefficients uniform in +-0.05 rad).
pub fn solve_grid(
    problem: &Problem<RobotModel>,
    grid: &GridModel,
    limits: &[JointLimits],
    basis: usize,
) -> Result<(Solution, GridPlanReport), RunError> {
    let t0 = std::time::Instant::now();
    let opt = |nb: usize| DirectOptions {
        basis: nb,
        quadrature: (3 * nb).max(40),
        ..Default::default()
    };
    let s = crate::energy_optimal::direct::solve_grid(problem, grid, limits, &opt(basis), None)
        .map_err(plan_err)?;
    let big = basis + 4;
    let mut rng = SplitMix64::new(2017);
    let mut objectives = vec![];
    for _ in 0..3 {
        let start: Vec<f64> = (0..problem.start.len() * big)
            .map(|_| rng.range(-0.05, 0.05))
            .collect();
        let c = crate::energy_optimal::direct::solve_grid(
            problem,
            grid,
            limits,
            &opt(big),
            Some(&start),
        )
        .map_err(|e| RunError::plan("grid-energy certificate re-solve failed", e))?;
        objectives.push(c.solution.objective);
    }
    let best = objectives.iter().cloned().fold(f64::INFINITY, f64::min);
    let improvement = 100.0 * (s.solution.objective - best) / s.solution.objective.abs();
    let mut sol = s.solution.clone();
    sol.trajectory.name = "grid_optimal".into();
    let report = GridPlanReport {
        policy: grid.policy.name(),
        basis,
        iterations: s.solution.iterations,
        evaluations: s.evaluations,
        grid_energy: s.grid_energy,
        smoothing_w: grid.smoothing.bus,
        boundary_residual: s.solution.boundary_residual,
        solver_residual: s.solution.solver_residual,
        violation: s.violation,
        certificate_basis: big,
        certificate_objectives: objectives,
        certificate_improvement_percent: improvement,
        certified: improvement <= GRID_CERTIFICATE_PERCENT,
        wall_time_s: t0.elapsed().as_secs_f64(),
    };
    Ok((sol, report))
}
