//! The stop-request test of the palletizing-moves solve, shared by the binaries that run
//! it once per objective (the request is process-wide: one test per binary).

use super::*;
use palletizer_energy::drives::Regeneration;
use palletizer_energy::energy_optimal::direct::{self, MovesObjective, MovesOptions, MovesProblem};
use palletizer_energy::energy_optimal::grid::GridModel;
use palletizer_energy::energy_optimal::path::{PathConstraint, Segment};
use palletizer_energy::energy_optimal::{Boundary, PlanError, Problem, RobotModel};
use palletizer_energy::interrupt;
use palletizer_energy::kinematics::PalletizerKinematics;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Always satisfied (`g = -1`); raises the stop request at its `after`-th evaluation.
struct Raising {
    calls: AtomicUsize,
    after: usize,
}

impl PathConstraint for Raising {
    fn value(&self, _seg: Segment, theta: &[f64], grad: Option<&mut [f64]>) -> f64 {
        if self.calls.fetch_add(1, Ordering::SeqCst) + 1 == self.after {
            interrupt::request();
        }
        if let Some(g) = grad {
            g[..theta.len()].iter_mut().for_each(|v| *v = 0.0);
        }
        -1.0
    }
    fn describe(&self, _seg: Segment, _theta: &[f64]) -> String {
        "never violated".into()
    }
}

/// Plan the Fig. 6 moves task for `objective` with a path constraint that raises the stop
/// request at its 400th evaluation (40 check points per constraint evaluation: in the
/// tenth evaluation or so, well inside the first augmented-Lagrangian round of either
/// route: hundreds of BFGS evaluations, about 70 Levenberg-Marquardt iterations each
/// evaluating the path rows at least twice); the solve must end with `Interrupted`.
pub fn assert_a_stop_ends_the_moves_solve(objective: MovesObjective) {
    let d = palletizer();
    let l = loops(&d);
    let kin = PalletizerKinematics::from_description(&d, "tcp", &l.combined_limit).unwrap();
    let dr = drives(&d);
    let core = planning_core(&d);
    let model = RobotModel::palletizer_keeping_yaw(&core, &dr, 0.0);
    let grid = GridModel::new(&dr, 3, Regeneration::BrakeResistor);
    let limits = palletizer_energy::experiments::planning::joint_limits(&d, &dr, 3, true);
    let a = kin.inverse_yaw([0.0, 1.6, 1.0], 0.0).unwrap();
    let b = kin.inverse_yaw([1.85, 0.35, 1.0], 0.0).unwrap();
    let path = Raising {
        calls: AtomicUsize::new(0),
        after: 400,
    };
    let p = MovesProblem {
        base: Problem {
            model: &model,
            start: a[..3].to_vec(),
            goal: b[..3].to_vec(),
            duration: 1.0,
            boundary: Boundary::Full { jerk_penalty: 1e-2 },
            torque_limits: None,
            speed_limits: None,
        },
        tool: &kin,
        lift: 0.1,
        approach: 0.1,
        grid: &grid,
        limits,
        objective,
        path: Some(&path),
    };
    let r = direct::solve_moves(&p, &MovesOptions::default(), None);
    interrupt::clear();
    match r {
        Err(PlanError::Interrupted { iterations, .. }) => {
            assert!(iterations >= 1, "{iterations}");
            assert!(path.calls.load(Ordering::SeqCst) >= 400);
        }
        other => panic!("expected Interrupted, got {other:?}"),
    }
}
