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
//! | [`description`] | URDF loading, tree, mimic coupling, loop closures | Fig. 1-2 |
//! | [`kinematics`] | forward kinematics, closed-form IK | Table 1 |
//! | [`dynamics`] | rigid-body dynamics: URDF RNEA, published model, closed form, core, identification | eq. (1)-(6) |
//! | [`rdm`] | rigid-body dynamics from the URDF (RNEA) | eq. (1) |
//! | [`paper_model`] | the published M, C derived from it, printed C | eq. (2)-(6) |
//! | [`virtual_prototype`] | the rapier multibody with reducer springs and rotors | Sec. 2 (ADAMS VPM) |
//! | [`validation`] | torque validation run: models against the VPM | Fig. 4 |
//! | [`report`] | printed table, timeseries.csv, summary.json | |
//! | [`recording`] | Rerun .rrd recordings (the only module using rerun) | |
//! | [`scenario`] | scenario files | |
//! | [`identification`] | inertial parameters fitted to the published M | eq. (3) |
//! | [`energy_optimal`] | energy-optimal planning: indirect (EL, RK4, shooting) and direct | eq. (9)-(18) |
//! | [`drives`] | J_m, K, B, I, torque limits per joint | eq. (7) |
//! | [`reduced_model`] | exact closed form of M, G for fast planning | eq. (2)-(3) form |
//! | [`rfcdm`] | rigid-flexible coupling model, forward and inverse | eq. (7)-(8) |
//! | [`rigid_core`] | the selectable rigid core (urdf / paper), rigid motor torque | Sec. 3.1 |
//! | [`trajectory`] | poly7, trapezoidal (door-shaped) velocity, sampled | Sec. 2-3 |
//! | [`palletizer`] | the palletizer design and its URDF writer | Fig. 1-2, Table 1 |
//!
//! Units are SI throughout; angles follow `../shared/paper/NOTES.md` (see
//! [`kinematics`]). Every torque says whether it is link side or motor side.

pub mod csv;
pub mod description;
pub mod drives;
pub mod dynamics;
pub mod energy_optimal;
pub mod experiments;
pub mod identification;
pub mod kinematics;
pub mod output;
pub mod palletizer;
pub mod paper_model;
pub mod rdm;
pub mod recording;
pub mod reduced_model;
pub mod rfcdm;
pub mod rigid_core;
pub mod rng;
pub mod scalar;
pub mod scenario;
pub mod trajectory;
pub mod virtual_prototype;
