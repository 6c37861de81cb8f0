//! As tests/moves_interrupt.rs, with the J objective: the Levenberg-Marquardt route of
//! the palletizing-moves solve ends with `PlanError::Interrupted` on a stop request. The
//! request is process-wide: this binary has this one test.

mod common;
use palletizer_energy::energy_optimal::direct::MovesObjective;

#[test]
fn a_stop_request_ends_the_levenberg_marquardt_moves_solve_with_interrupted() {
    common::moves_stop::assert_a_stop_ends_the_moves_solve(MovesObjective::J);
}
