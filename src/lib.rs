//! # palletizer-energy
//!
//! Reference implementation and validation harness for energy-optimal trajectory
//! planning of heavy palletizing robots, after Liu, Liang, Han and Zhang, *A Method of
//! Energy-Optimal Trajectory Planning for Palletizing Robot*, Math. Probl. Eng. 2017
//! (the "paper"; equation numbers below are the paper's).
//!
//! Data flows one way: description (URDF + drives) -> models and simulation ->
//! trajectories -> evaluation (torques, energy) -> outputs (report, files, recording).
//!
//! | module | owns | paper |
//! |---|---|---|
//! | [`description`] | URDF loading and validation, tree, mimic coupling, loop-closure sidecar | Fig. 1-2 |
//! | [`palletizer`] | the palletizer design (every number with its source) and its URDF writer | Fig. 1-2, Table 1 |
//! | [`kinematics`] | forward kinematics, closed-form IK of the tool frame | Table 1 |
//! | [`drives`] | per active joint J_m, K, B, I, torque limit, friction (validated once) | eq. (7)-(8) |
//! | [`dynamics`] | rigid-body dynamics: URDF RNEA, the published model, the exact closed form, the selectable core, the identification | eq. (1)-(6) |
//! | [`rfcdm`] | rigid-flexible coupling model, forward and inverse | eq. (7)-(8) |
//! | [`trajectory`] | poly7, trapezoidal (door-shaped) velocity, sampled | Sec. 2-3 |
//! | [`palletizing_moves`] | the baselines' three-segment move: lift, transfer, approach, stopping at the via points | |
//! | [`cell`] | the cell (floor, pallet, stack, conveyor, obstacles) and the robot's collision shapes with parry3d, the allowed-collision matrix, clearance of poses and trajectories | |
//! | [`energy_optimal`] | energy-optimal planning: indirect (EL, RK4, shooting) and direct | eq. (9)-(18) |
//! | [`virtual_prototype`] | the rapier multibody with compliant reducers and rotors (the paper's ADAMS model) | Sec. 2, eq. (7)-(8) |
//! | [`experiments`] | torque validation, energy comparison, pick-point search: config, run, report, recording | Fig. 4; Fig. 6, Table 2, eq. (23); Sec. 4, eq. (19)-(22) |
//! | [`scenario`] | scenario files: reading, checks, the `[robot]` section, the experiments' configs | |
//! | [`recording`] | Rerun `.rrd` recordings (the only module using rerun) | |
//! | [`csv`] | CSV tables column by column | |
//! | [`output`] | atomic output files (temporary name, renamed when complete) | |
//! | [`rng`] | the seeded generator of the trials and tests | |
//! | [`interrupt`] | the process's stop request (Ctrl-C), polled inside long loops | |
//!
//! The layers: description and drives (the robot as data), kinematics and dynamics
//! (with the paper's Table 1 and the palletizer design beside them), rfcdm, trajectory,
//! energy_optimal and virtual_prototype (the models, planners and the prototype),
//! experiments (the runs), then scenario (the input layer, which fills the experiments'
//! config types) and `bin/` (`validate`, `identify`). No module imports one below it;
//! `tests/architecture.rs` checks this and the other layout rules.
//!
//! Units are SI throughout; angles follow `../shared/paper/NOTES.md` (see
//! [`kinematics`]). Every torque says whether it is link side or motor side.

pub mod cell;
pub mod csv;
pub mod description;
pub mod drives;
pub mod dynamics;
pub mod energy_optimal;
pub mod experiments;
pub mod interrupt;
pub mod kinematics;
pub mod measured;
pub mod output;
pub mod palletizer;
pub mod palletizing_moves;
pub mod recording;
pub mod rfcdm;
pub mod rng;
pub mod scenario;
pub mod trajectory;
pub mod trajectory_file;
pub mod virtual_prototype;
