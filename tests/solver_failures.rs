//! Solvers that do not converge, or cannot meet the torque limits, say so: the direct
//! method's Levenberg-Marquardt and the indirect method's Newton return
//! `NoConvergence` with the residual at their last iterate, the torque-limit rounds
//! `LimitsInfeasible`; and the pick-point search files a non-converged task under its
//! own category.

mod common;
use common::*;
use palletizer_energy::energy_optimal::direct::{self, DirectOptions, LIMIT_TOLERANCE};
use palletizer_energy::energy_optimal::indirect::{self, IndirectOptions};
use palletizer_energy::energy_optimal::{
    Boundary, ConstantInertia, PlanError, Problem, RobotModel,
};
use palletizer_energy::experiments::pick_point::infeasible::{Category, Infeasible, TaskFailure};
use palletizer_energy::trajectory::Trajectory;

/// q from 0 to 1 in 1 s under `T = ddq` with q and dq fixed: the optimum is the cubic
/// `3t^2 - 2t^3` with J = 12 (peak |T| = 6 at both ends).
fn cubic_problem(m: &ConstantInertia, limits: Option<Vec<f64>>) -> Problem<'_, ConstantInertia> {
    Problem {
        model: m,
        start: vec![0.0],
        goal: vec![1.0],
        duration: 1.0,
        boundary: Boundary::PositionVelocity,
        torque_limits: limits,
        speed_limits: None,
    }
}

fn options(max_iterations: usize) -> DirectOptions {
    DirectOptions {
        basis: 6,
        max_iterations,
        ..Default::default()
    }
}

/// The scaled gradient the direct method reports with `NoConvergence`.
fn no_convergence_residual(r: Result<direct::Coefficients, PlanError>) -> (usize, f64) {
    match r {
        Err(PlanError::NoConvergence {
            method: "direct",
            iterations,
            residual,
        }) => (iterations, residual),
        other => panic!("expected NoConvergence, got {other:?}"),
    }
}

/// LM converges on the linear problem and returns the known optimum: J = 12, the cubic
/// at every sample, the convergence measure within its bound at the returned point.
#[test]
fn lm_converges_to_the_cubic_and_says_so() {
    let m = ConstantInertia { n: 1, scale: 1.0 };
    let p = cubic_problem(&m, None);
    let opt = options(60);
    let c = direct::solve_coefficients(&p, &opt, None).unwrap();
    assert!((c.j - 12.0).abs() < 1e-9, "J {}", c.j);
    assert!(c.scaled_gradient <= opt.tolerance.sqrt(), "{c:?}");
    assert!(c.limit_violation.is_none());
    let (sol, _) = direct::solve(&p, &opt, None).unwrap();
    for t in [0.1, 0.3, 0.5, 0.8] {
        let (q, dq, ddq) = sol.trajectory.at(t);
        let cubic = 3.0 * t * t - 2.0 * t * t * t;
        assert!((q[0] - cubic).abs() < 1e-9, "q({t}) = {}", q[0]);
        assert!((dq[0] - (6.0 * t - 6.0 * t * t)).abs() < 1e-8);
        assert!((ddq[0] - (6.0 - 12.0 * t)).abs() < 1e-7);
    }
    assert_eq!(sol.solver_residual, c.grad_norm);
    // J = 12 means |J^T r| is round-off at the returned point: |r| ~ sqrt(12), the
    // columns of order 1..10
    assert!(c.grad_norm < 1e-9, "gradient {:e}", c.grad_norm);
}

/// Out of iterations from a cold start: `NoConvergence` with a finite residual, taken
/// at the returned point (one near-Gauss-Newton step lowers the scaled gradient by
/// orders of magnitude; the residual of the step's start would not).
#[test]
fn lm_out_of_iterations_is_no_convergence_with_the_residual_of_its_last_iterate() {
    let m = ConstantInertia { n: 1, scale: 1.0 };
    let p = cubic_problem(&m, None);
    let (it0, r0) = no_convergence_residual(direct::solve_coefficients(&p, &options(0), None));
    let (it1, r1) = no_convergence_residual(direct::solve_coefficients(&p, &options(1), None));
    assert_eq!((it0, it1), (0, 1));
    assert!(
        r0.is_finite() && r1.is_finite() && r1 > 0.0,
        "{r0:e} {r1:e}"
    );
    assert!(r0 > 0.1, "the poly7 is far from the cubic: {r0:e}");
    assert!(r1 < 1e-2 * r0, "after one step {r1:e}, before {r0:e}");
    assert!(r1 > options(1).tolerance.sqrt(), "{r1:e}");
    eprintln!("scaled gradient: start {r0:e}, after one step {r1:e}");
    // solve (with sampling) fails the same way instead of returning a solution
    match direct::solve(&p, &options(1), None) {
        Err(PlanError::NoConvergence { residual, .. }) => assert_eq!(residual, r1),
        other => panic!("expected NoConvergence, got {other:?}"),
    }
}

/// The same on the palletizer (nonlinear) with two iterations, and its message.
#[test]
fn lm_on_the_palletizer_with_two_iterations_does_not_claim_an_optimum() {
    let d = palletizer();
    let dr = drives(&d);
    let core = planning_core(&d);
    let model = RobotModel::palletizer(&core, &dr, 0.0);
    let p = Problem {
        model: &model,
        start: vec![1.37, 1.30, 2.99],
        goal: vec![0.0, 0.83, 2.19],
        duration: 1.0,
        boundary: Boundary::Full { jerk_penalty: 1e-2 },
        torque_limits: None,
        speed_limits: None,
    };
    let short = DirectOptions {
        max_iterations: 2,
        ..Default::default()
    };
    let e = direct::solve(&p, &short, None).unwrap_err();
    let PlanError::NoConvergence { residual, .. } = e else {
        panic!("expected NoConvergence, got {e:?}");
    };
    assert!(residual.is_finite() && residual > short.tolerance.sqrt());
    assert!(
        e.to_string().contains("did not converge in 2 iterations"),
        "{e}"
    );
    // with the default budget the same problem converges
    let (s, _) = direct::solve(&p, &DirectOptions::default(), None).unwrap();
    assert!(s.iterations > 2 && s.solver_residual.is_finite());
}

/// Newton out of iterations (one iteration on the palletizer) is `NoConvergence` with
/// the residual at its last iterate; so is a tolerance below round-off, where the line
/// search fails with a fresh Jacobian (no longer accepted near the floor).
#[test]
fn indirect_newton_that_stops_above_its_tolerance_is_no_convergence() {
    let d = palletizer();
    let dr = drives(&d);
    let core = planning_core(&d);
    let model = RobotModel::palletizer(&core, &dr, 0.0);
    let p = Problem {
        model: &model,
        start: vec![1.37, 1.30, 2.99],
        goal: vec![0.0, 0.83, 2.19],
        duration: 1.0,
        boundary: Boundary::PositionVelocity,
        torque_limits: None,
        speed_limits: None,
    };
    let one = IndirectOptions {
        max_iterations: 1,
        ..Default::default()
    };
    match indirect::solve(&p, &one) {
        Err(PlanError::NoConvergence {
            method: "indirect",
            iterations: 1,
            residual,
        }) => assert!(residual.is_finite() && residual > 0.0, "{residual:e}"),
        other => panic!("expected NoConvergence, got {other:?}"),
    }
    let full = indirect::solve(&p, &IndirectOptions::default()).unwrap();
    assert!(full.iterations > 1);
    // the Newton iterates stall at round-off, far above 1e-17 (1 + max |z|)
    let below_round_off = IndirectOptions {
        tolerance: 1e-17,
        ..Default::default()
    };
    match indirect::solve(&p, &below_round_off) {
        Err(PlanError::NoConvergence {
            iterations,
            residual,
            ..
        }) => {
            eprintln!(
                "tolerance 1e-17: stopped after {iterations} iterations at {residual:e} (converged at {:e})",
                full.solver_residual
            );
            assert!(residual.is_finite() && residual > 0.0)
        }
        other => panic!("expected NoConvergence, got {other:?}"),
    }
}

/// A torque limit far below what the move needs (any rest-to-rest move of 1 in 1 s
/// needs |ddq| >= 4 somewhere; the limit is 1) is an error, not a solution.
#[test]
fn a_torque_limit_far_below_the_need_is_an_error() {
    let m = ConstantInertia { n: 1, scale: 1.0 };
    let p = cubic_problem(&m, Some(vec![1.0]));
    match direct::solve(&p, &options(60), None) {
        Err(PlanError::LimitsInfeasible {
            joint: 1,
            needed,
            limit,
        }) => assert!(limit == 1.0 && needed > 1.0 + LIMIT_TOLERANCE, "{needed}"),
        other => panic!("expected LimitsInfeasible, got {other:?}"),
    }
}

/// An active but feasible limit (the cubic needs 6, the limit is 5) is met to within
/// the stated tolerance, and the solution says by how much it is violated.
#[test]
fn an_active_feasible_limit_is_met_and_its_violation_reported() {
    let m = ConstantInertia { n: 1, scale: 1.0 };
    let p = cubic_problem(&m, Some(vec![5.0]));
    let opt = DirectOptions {
        basis: 10,
        ..Default::default()
    };
    let c = direct::solve_coefficients(&p, &opt, None).unwrap();
    let v = c.limit_violation.expect("limits given");
    assert!((0.0..=LIMIT_TOLERANCE).contains(&v), "violation {v:e}");
    assert!(c.j > 12.0, "the limit is active: J {}", c.j);
    let (s, _) = direct::solve(&p, &opt, None).unwrap();
    // at 1 ms the peak may sit between the solver's check points: a little more
    assert!(
        s.max_abs_tm[0] <= 5.0 * (1.0 + 2.0 * LIMIT_TOLERANCE),
        "{:?}",
        s.max_abs_tm
    );
    let sv = s.limit_violation.expect("limits given");
    assert!((s.max_abs_tm[0] / 5.0 - 1.0).max(0.0) == sv, "{sv:e}");
}

/// A task that does not converge is its own category, in the text and read back.
#[test]
fn a_non_converged_task_is_filed_as_no_convergence() {
    let why = Infeasible::Task {
        index: [1, 2, 3],
        why: TaskFailure::NoConvergence {
            residual: 1.23456e-3,
        },
    };
    let text = why.to_string();
    assert_eq!(text, "box [1, 2, 3]: no convergence, residual 1.235e-3");
    assert_eq!(why.category(), Category::NoConvergence);
    assert_eq!(Category::of_text(&text), Category::NoConvergence);
    assert_eq!(Category::NoConvergence.label(), "solver did not converge");
    // other planner failures stay solver failures
    let other = Infeasible::Task {
        index: [1, 2, 3],
        why: TaskFailure::Solver(PlanError::Diverged {
            method: "direct",
            time: 0.5,
        }),
    };
    assert_eq!(other.category(), Category::SolverFailure);
    assert_eq!(
        Category::of_text(&other.to_string()),
        Category::SolverFailure
    );
}
