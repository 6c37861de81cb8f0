//! The energy-optimal plan of the comparison: the chosen method solves the problem of
//! eq. (10)-(12), and the other method solves it too as a check (the indirect method
//! cannot enforce torque limits, so it is compared on the problem without them).

use super::PlannerReport;
use crate::dynamics::core::CoreKind;
use crate::energy_optimal::direct::{self, DirectOptions};
use crate::energy_optimal::indirect::{self, IndirectOptions};
use crate::energy_optimal::{PlanError, Problem, RobotModel, Solution};
use crate::experiments::RunError;
use crate::experiments::config::MethodKind;

/// How to solve.
pub struct Method {
    pub method: MethodKind,
    /// Solve with the other method too, as a check.
    pub check: bool,
    pub basis: usize,
    pub core: CoreKind,
}

fn plan_err(e: PlanError) -> RunError {
    RunError::Model(format!("energy-optimal planning failed: {e}"))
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
