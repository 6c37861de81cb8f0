//! The return move of a palletizing task (issue 11): after the place, the empty gripper
//! goes back to the pick the way the task came, as palletizing moves mirrored: it leaves
//! the placed box vertically by the task's `approach` height, transfers, and comes down
//! on the pick by the task's `lift` height (the next box's top face).
//! - The baselines (poly7, trapezoid) are three segments stopping at their via points
//!   (`crate::palletizing_moves`, the task's `vertical_speed`).
//! - The J-optimal and the grid-optimal return are one continuous motion each
//!   (`super::moves::optimum`, certified the same way), planned on the empty model under
//!   the drive limits and, with a `[cell]`, the return's clearance rule: the empty gripper
//!   in the cell with the task's box placed; over the leaving segment the gripper may rest
//!   on that box and on the boxes around its place (`ContactSet::placed`), over the
//!   descent onto the pick on the conveyor (`ContactSet::pick`; the next box waiting
//!   there is not a solid of the cell); everything else keeps the safety distance.

use super::config::TaskSection;
use super::moves::{self, Moves, Setting};
use super::{PlannerReport, SegmentTimes};
use crate::cell::{Checker, ContactSet};
use crate::energy_optimal::direct::{JointLimits, MovesObjective, MovesOptions};
use crate::energy_optimal::grid::GridModel;
use crate::energy_optimal::path::PathConstraint;
use crate::energy_optimal::{Problem, RobotModel, Solution};
use crate::experiments::RunError;
use crate::experiments::path_clearance::{CellPath, planning_checker};
use crate::experiments::playback::{TrajectoryClone, WithHeld};
use crate::kinematics::PalletizerKinematics;

/// What the return's moves are planned with.
pub struct ReturnSetting<'a> {
    /// The return's problem on the empty model: from the place to the pick.
    pub problem: &'a Problem<'a, RobotModel<'a>>,
    /// The return's ends, all four joints: the task's place and pick.
    pub ends: (&'a [f64; 4], &'a [f64; 4]),
    pub kin: &'a PalletizerKinematics,
    /// The task's moves (the return mirrors them).
    pub task_moves: &'a Moves,
    pub task: &'a TaskSection,
    pub grid: &'a GridModel,
    pub limits: &'a [JointLimits],
    /// The return's cell and the contacts at its start ([`super::super::clearance::return_checker`]).
    pub cell: Option<&'a (Checker, ContactSet)>,
    /// Joint 4: the kept yaw, or held at `held`.
    pub keep_yaw: Option<f64>,
    pub held: f64,
    pub basis: usize,
    pub accel_fraction: f64,
    /// The tasks' trajectory names of the optima (J-optimal, grid-optimal).
    pub names: [&'a str; 2],
}

/// The planned returns: the four trajectories (poly7, trapezoid, J-optimal,
/// grid-optimal), their segment times and the optima's reports.
pub struct Planned {
    pub trajectories: Vec<Box<dyn TrajectoryClone>>,
    pub segments: Vec<SegmentTimes>,
    pub planner: PlannerReport,
    pub grid_planner: super::plan::GridPlanReport,
}

/// The return moves mirrored from the task's: leave by `approach`, come down by `lift`.
pub fn mirrored(m: &Moves) -> Moves {
    Moves {
        lift: m.approach,
        approach: m.lift,
        vertical_speed: m.vertical_speed,
    }
}

/// Plan the four returns of `s`.
pub fn plan(s: &ReturnSetting, core: crate::dynamics::core::CoreKind) -> Result<Planned, RunError> {
    let m = mirrored(s.task_moves);
    let [b0, b1] = moves::baselines(
        s.task,
        s.kin,
        s.ends,
        s.problem.duration,
        &m,
        s.accel_fraction,
    )?;
    // the planner's copy of the cell (`path_clearance::planning_checker`)
    let tol = MovesOptions::default().path_tolerance;
    let planner = s
        .cell
        .map(|(checker, start)| (planning_checker(checker, tol), start));
    let path = planner.as_ref().map(|(checker, start)| CellPath {
        checker,
        lift: (*start).clone(),
        approach: ContactSet::pick(&checker.robot, &checker.cell),
        transfer: ContactSet::none(),
        keep_yaw: s.keep_yaw,
        held: s.held,
    });
    let setting = Setting {
        problem: s.problem,
        kin: s.kin,
        moves: &m,
        grid: s.grid,
        limits: s.limits,
        path: path.as_ref().map(|p| p as &dyn PathConstraint),
        basis: s.basis,
    };
    // a stop (Ctrl-C) stays a stop; any other failure names the return move
    let what = |e: RunError| match e {
        RunError::Interrupted => e,
        e => RunError::Model(format!("the return move: {e}")),
    };
    let cj = moves::optimum(&setting, MovesObjective::J).map_err(what)?;
    let cg = moves::optimum(&setting, MovesObjective::GridEnergy).map_err(what)?;
    let played = |sol: &Solution, name: &str| {
        let mut inner = sol.trajectory.clone();
        inner.name = name.into();
        WithHeld {
            inner,
            held: if s.keep_yaw.is_none() {
                vec![s.held]
            } else {
                vec![]
            },
            keep_yaw: s.keep_yaw,
        }
    };
    Ok(Planned {
        segments: vec![
            moves::baseline_segments(&b0),
            moves::baseline_segments(&b1),
            moves::plan_segments(&cj.plan),
            moves::plan_segments(&cg.plan),
        ],
        trajectories: vec![
            Box::new(b0),
            Box::new(b1),
            Box::new(played(&cj.plan.solution, s.names[0])),
            Box::new(played(&cg.plan.solution, s.names[1])),
        ],
        planner: moves::planner_report(&cj, core),
        grid_planner: moves::grid_report(&cg, s.grid, s.basis),
    })
}
