//! A stop asked for through `palletizer_energy::interrupt` ends the palletizing-moves
//! solve from inside with `PlanError::Interrupted` (never a plan): the grid objective,
//! the augmented Lagrangian over BFGS. The request is raised partway, by a path
//! constraint that raises it when evaluated past a count, so the test shows that the
//! solve polls inside its iterations. The request is process-wide: this binary has this
//! one test (tests/common/moves_stop.rs).

mod common;
use palletizer_energy::energy_optimal::direct::MovesObjective;

#[test]
fn a_stop_request_ends_the_moves_solve_with_interrupted() {
    common::moves_stop::assert_a_stop_ends_the_moves_solve(MovesObjective::GridEnergy);
}
