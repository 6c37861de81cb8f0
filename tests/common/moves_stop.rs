//! The stop-request test of the palletizing-moves solve, shared by the binaries that run
//! it once per objective (the request is process-wide: one test per binary).

use palletizer_energy::energy_optimal::PlanError;
use palletizer_energy::energy_optimal::direct::{self, MovesObjective, MovesOptions, MovesProblem};
use palletizer_energy::energy_optimal::path::{PathConstraint, Segment};
use palletizer_energy::interrupt;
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
    let fig = super::fig6_moves::Setting::new();
    let model = fig.model();
    let path = Raising {
        calls: AtomicUsize::new(0),
        after: 400,
    };
    let p = MovesProblem {
        path: Some(&path),
        ..fig.problem(&model, super::fig6_moves::PLACE, 1.0, objective)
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
