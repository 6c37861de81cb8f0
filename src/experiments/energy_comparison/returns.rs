//! The return moves of the energy comparison (issue 11): after its task, each trajectory
//! kind goes back from the place to the pick with the empty gripper, over the task's
//! duration: poly7 and the trapezoid of the same ends, the J-optimal and the grid-optimal
//! return planned the tasks' way (the direct method, the same boundary conditions, drive
//! limits and basis; the grid optimum with its certificate) on the no-payload model (the
//! URDF RNEA with the payload mass zero, `experiments::robot::empty_gripper`). They are
//! played in a prototype of the empty robot, with the internal steps that resolve its
//! reducer modes (`experiments::robot::resolving_substeps`, at the pick and the place).
//!
//! Reported apart from the tasks: J (eq. (10)) stays the paper's pick-to-place measure.
//! The cycle totals are the task plus its return, per trajectory kind. After a
//! point-to-point task a return is one point-to-point transfer; after palletizing moves
//! it has moves of its own, the task's mirrored (`return_moves`: leave the placed box
//! vertically, transfer, come down on the pick).
//!
//! With a `[cell]` each return is checked at every output sample of its planned angles
//! (`experiments::clearance`, [`clearance::return_checker`]): the empty gripper (the
//! payload link is not checked), the task's box now part of the stack, and the contact
//! rule of the return's segments: while it leaves the placed box the gripper may rest on
//! it and on the boxes the task's approach may touch, in the descent onto the pick it
//! may touch the conveyor, never penetrating; everything else keeps the safety distance
//! (a point-to-point return has no segments: every sample keeps it). The next box
//! waiting at the pick is not a solid of the cell. A return that collides makes the run
//! exit 1, as a task does.

use super::config::Config;
use super::plan::{self, GridPlanReport, Method};
use super::{EnergyComparison, PlannerReport, PolicyValues};
use super::{SegmentTimes, return_moves};
use crate::cell::{Checker, ContactSet};
use crate::drives::Regeneration;
use crate::energy_optimal::grid::{GridModel, grid_energy_of};
use crate::energy_optimal::{Problem, RobotModel, Solution, energy_metrics};
use crate::experiments::clearance::{self, TrajectoryChecks};
use crate::experiments::config::{MethodKind, Robot, value_or};
use crate::experiments::defaults::{self, TRAPEZOID_ACCEL_FRACTION};
use crate::experiments::playback::{TrajectoryClone, WithHeld, play_servo, vpm_settings};
use crate::experiments::robot::{empty_gripper, rdm, resolving_substeps};
use crate::experiments::{Progress, RunError, planning};
use crate::kinematics::flange_yaw;
use crate::trajectory::{Poly7, Trapezoid};
use rayon::prelude::*;
use serde::Serialize;

/// One return's measures, J or N^2 m^2 s.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ReturnMetrics {
    /// The task's trajectory kind it follows (`poly7`, ..., `grid_optimal`).
    pub name: String,
    /// eq. (10) and eq. (9) on the empty model (joints 1-3).
    pub j: f64,
    pub e: f64,
    /// The empty model's grid energy (drive model, friction estimate, 1 ms), per policy.
    pub e_grid_model: PolicyValues,
    /// eq. (23) in the empty prototype, signed and positive only.
    pub ea_signed: f64,
    pub ea_positive: f64,
    /// The empty prototype's grid energy over the run (duration + settle, standby
    /// included), per policy.
    pub e_grid: PolicyValues,
}

/// A cycle: the task's measure plus its return's, per trajectory kind.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct CycleTotals {
    pub name: String,
    pub j: f64,
    pub e: f64,
    pub e_grid_model: PolicyValues,
    pub ea_positive: f64,
    pub e_grid: PolicyValues,
}

/// The return moves and the cycle totals.
#[derive(Debug, Clone, Serialize)]
pub struct Returns {
    pub duration_s: f64,
    /// The empty prototype's internal steps per output period.
    pub substeps: usize,
    pub planner: PlannerReport,
    pub grid_planner: GridPlanReport,
    /// In the order of the tasks' trajectories (poly7, trapezoid, J-optimal, grid-optimal).
    pub metrics: Vec<ReturnMetrics>,
    pub cycle: Vec<CycleTotals>,
    /// With palletizing moves, the return's own (the task's mirrored:
    /// `return_moves::mirrored`), and each return's segment times, same order.
    pub moves: Option<super::moves::Moves>,
    pub segments: Option<Vec<SegmentTimes>>,
    /// Clearance against the `[cell]` (empty without one) and joint-limit checks of
    /// each return, same order, named `return_<trajectory>`.
    pub checks: Vec<TrajectoryChecks>,
    /// The return trajectories (4 joints) and their prototype records, same order.
    #[serde(skip)]
    pub trajectories: Vec<Box<dyn TrajectoryClone>>,
    #[serde(skip)]
    pub records: Vec<crate::virtual_prototype::VpmRecord>,
    /// The payload link (not drawn in the recording: nothing is carried).
    #[serde(skip)]
    pub payload_link: String,
}

impl Returns {
    /// Whether a return collides with the cell.
    pub fn collides(&self) -> bool {
        self.checks.iter().any(TrajectoryChecks::collides)
    }
}

/// The return moves of comparison `v` (its ends, duration and task metrics) as `cfg`
/// plans and plays them.
pub fn run(
    cfg: &Config,
    robot: &Robot,
    v: &EnergyComparison,
    progress: &dyn Progress,
) -> Result<Returns, RunError> {
    progress.stage("return moves");
    if progress.stopped() {
        return Err(RunError::Interrupted);
    }
    let p = cfg.planning.as_ref();
    let empty = empty_gripper(robot)?;
    let nominal = rdm(&empty)?;
    let kind = planning::core_kind(p);
    let core = planning::reduced_core(kind, &nominal)?;
    let drives = &empty.drives;
    let held = (v.pick[3] - v.place[3]).abs() <= 1e-12;
    let keep_yaw = (!held).then(|| flange_yaw(&v.pick));
    let model = match keep_yaw {
        Some(yaw) => RobotModel::palletizer_keeping_yaw(&core, drives, yaw),
        None => RobotModel::palletizer(&core, drives, v.pick[3]),
    };
    // joints 1-3 and joint 4 (held or keeping the yaw) on the bus
    let grid = GridModel::of_model(drives, &model, drives.bus().regeneration());
    let af = p
        .map(|p| value_or(&p.trapezoid_accel_fraction, TRAPEZOID_ACCEL_FRACTION))
        .unwrap_or(TRAPEZOID_ACCEL_FRACTION);
    let cell = clearance::return_checker(cfg.cell.as_ref(), robot)?;
    let (trajectories, segments, planner, grid_planner) = match &v.moves {
        Some(m) => {
            let ctx = (&empty, &model, &grid, af, keep_yaw);
            let r = with_moves(cfg, robot, v, m, ctx, cell.as_ref())?;
            (r.trajectories, Some(r.segments), r.planner, r.grid_planner)
        }
        None => {
            let (tr, pl, gpl) = point_to_point(cfg, &model, &grid, &empty, v, af, keep_yaw)?;
            (tr, None, pl, gpl)
        }
    };
    // the empty prototype, its reducer modes resolved at both ends
    let sim = cfg.simulation.as_ref();
    let mut settings = vpm_settings(sim, defaults::friction::ENERGY_COMPARISON);
    settings.substeps = resolving_substeps(&empty, &nominal, &v.pick, &settings)?
        .max(resolving_substeps(&empty, &nominal, &v.place, &settings)?);
    let settle = sim
        .map(|s| value_or(&s.settle, defaults::settle::ENERGY_COMPARISON))
        .unwrap_or(defaults::settle::ENERGY_COMPARISON);
    // the four returns played in parallel (each its own prototype)
    let ff = crate::experiments::playback::feedforward_of(sim);
    let play = |tr: &Box<dyn TrajectoryClone>| {
        if progress.stopped() {
            return Err(RunError::Interrupted);
        }
        play_servo(
            tr.as_ref(),
            &empty.desc,
            drives,
            &nominal,
            drives,
            &settings,
            settle,
            ff,
        )
    };
    let records: Vec<_> = trajectories
        .par_iter()
        .map(play)
        .collect::<Result<_, _>>()?;
    let mut metrics = Vec::new();
    for ((tr, task), rec) in trajectories.iter().zip(&v.metrics).zip(&records) {
        let (j, e, _) = energy_metrics(&model, tr.as_ref(), 1e-3);
        let mg = grid_energy_of(&model, &grid, tr.as_ref(), 1e-3);
        let s = &rec.summary;
        metrics.push(ReturnMetrics {
            name: task.name.clone(),
            j,
            e,
            e_grid_model: PolicyValues::from_all(mg.grid),
            ea_signed: s.energy_signed,
            ea_positive: s.energy_positive,
            e_grid: PolicyValues::from_all(Regeneration::ALL.map(|p| s.energy.under(p).grid)),
        });
    }
    progress.stage("return moves: clearance");
    let checks = check(
        cell.as_ref(),
        robot,
        &trajectories,
        &records,
        segments.as_deref(),
    )?;
    Ok(Returns {
        duration_s: v.duration,
        substeps: settings.substeps,
        planner,
        grid_planner,
        cycle: totals(v, &metrics),
        metrics,
        checks,
        moves: v.moves.as_ref().map(return_moves::mirrored),
        segments,
        trajectories,
        records,
        payload_link: robot.payload_link.clone(),
    })
}

/// The four returns of a palletizing task (`return_moves`): on `model` of the `empty`
/// robot, its grid model, the trapezoid's acceleration fraction, joint 4's kept yaw.
fn with_moves(
    cfg: &Config,
    robot: &Robot,
    v: &EnergyComparison,
    m: &super::moves::Moves,
    (empty, model, grid, af, keep_yaw): (&Robot, &RobotModel, &GridModel, f64, Option<f64>),
    cell: Option<&(Checker, ContactSet)>,
) -> Result<return_moves::Planned, RunError> {
    let p = cfg.planning.as_ref();
    let problem = problem(cfg, model, empty, v);
    let kin = crate::experiments::robot::kinematics(robot)?;
    let jl = planning::joint_limits(&empty.desc, &empty.drives, 3, planning::torque_limits(p));
    let s = return_moves::ReturnSetting {
        problem: &problem,
        ends: (&v.place, &v.pick),
        kin: &kin,
        task_moves: m,
        task: &cfg.task,
        grid,
        limits: &jl,
        cell,
        keep_yaw,
        held: v.pick[3],
        basis: planning::basis(p, defaults::basis::ENERGY_COMPARISON),
        accel_fraction: af,
        names: [&v.metrics[2].name, &v.metrics[3].name],
    };
    return_moves::plan(&s, planning::core_kind(p))
}

/// The four point-to-point returns: poly7 and the trapezoid (`af`) of the place and the
/// pick, the J-optimal and the grid-optimal return on `model`, joint 4 keeping the yaw
/// or held.
fn point_to_point(
    cfg: &Config,
    model: &RobotModel,
    grid: &GridModel,
    empty: &Robot,
    v: &EnergyComparison,
    af: f64,
    keep_yaw: Option<f64>,
) -> Result<(Vec<Box<dyn TrajectoryClone>>, PlannerReport, GridPlanReport), RunError> {
    let (sol, planner, gsol, grid_planner) = plan_optima(cfg, model, grid, empty, v)?;
    let model_err = |e: crate::trajectory::TrajectoryError| RunError::Model(e.to_string());
    let played = |s: &Solution, name: &str| {
        let mut inner = s.trajectory.clone();
        inner.name = name.into();
        WithHeld {
            inner,
            held: if keep_yaw.is_none() {
                vec![v.pick[3]]
            } else {
                vec![]
            },
            keep_yaw,
        }
    };
    let trajectories: Vec<Box<dyn TrajectoryClone>> = vec![
        Box::new(Poly7::new(&v.place, &v.pick, v.duration).map_err(model_err)?),
        Box::new(Trapezoid::new(&v.place, &v.pick, v.duration, af).map_err(model_err)?),
        Box::new(played(&sol, &v.metrics[2].name)),
        Box::new(played(&gsol, &v.metrics[3].name)),
    ];
    Ok((trajectories, planner, grid_planner))
}

/// Each return checked against its cell (`cell`, see the module doc) and the joint
/// limits, on its record's sample times; with moves (`segments`), the samples up to the
/// end of the leaving segment take the start's contacts, those from the descent's start
/// the pick's, the others none.
fn check(
    cell: Option<&(Checker, ContactSet)>,
    robot: &Robot,
    trajectories: &[Box<dyn TrajectoryClone>],
    records: &[crate::virtual_prototype::VpmRecord],
    segments: Option<&[SegmentTimes]>,
) -> Result<Vec<TrajectoryChecks>, RunError> {
    let none = ContactSet::none();
    let pick = cell.map(|(c, _)| ContactSet::pick(&c.robot, &c.cell));
    let mut checks = Vec::new();
    for (i, (tr, rec)) in trajectories.iter().zip(records).enumerate() {
        let t = rec.times();
        let q: Vec<Vec<f64>> = t.iter().map(|&ti| tr.at(ti).0).collect();
        let seg = segments.map(|s| s[i]);
        let per: Vec<&ContactSet> = t
            .iter()
            .map(|&ti| match (cell, &pick, seg) {
                (Some((_, start)), _, Some(s)) if ti <= s.lift_end_s => start,
                (Some(_), Some(p), Some(s)) if ti >= s.approach_start_s => p,
                _ => &none,
            })
            .collect();
        let name = format!("return_{}", tr.name());
        let checker = cell.map(|(c, _)| c);
        checks.push(clearance::check_with(&name, checker, robot, &t, &q, &per)?);
    }
    Ok(checks)
}

/// The return's problem on `model` (the empty gripper): place to pick in the task's
/// duration, the tasks' boundary conditions and limits.
fn problem<'a>(
    cfg: &Config,
    model: &'a RobotModel<'a>,
    empty: &Robot,
    v: &EnergyComparison,
) -> Problem<'a, RobotModel<'a>> {
    let p = cfg.planning.as_ref();
    Problem {
        model,
        start: v.place[..3].to_vec(),
        goal: v.pick[..3].to_vec(),
        duration: v.duration,
        boundary: planning::boundary(p, defaults::jerk_penalty::ENERGY_COMPARISON),
        torque_limits: planning::torque_limits(p).then(|| v.limits.to_vec()),
        speed_limits: Some(planning::speed_limits(&empty.desc, &empty.drives)),
    }
}

/// The J-optimal and the grid-optimal return on `model` (the empty gripper), with their
/// planners' reports.
fn plan_optima(
    cfg: &Config,
    model: &RobotModel,
    grid: &GridModel,
    empty: &Robot,
    v: &EnergyComparison,
) -> Result<(Solution, PlannerReport, Solution, GridPlanReport), RunError> {
    let p = cfg.planning.as_ref();
    let drives = &empty.drives;
    let use_limits = planning::torque_limits(p);
    let problem = problem(cfg, model, empty, v);
    let basis = planning::basis(p, defaults::basis::ENERGY_COMPARISON);
    let how = Method {
        method: MethodKind::Direct,
        check: false,
        basis,
        core: planning::core_kind(p),
    };
    let (sol, planner) = plan::solve(&problem, &how, &v.limits)
        .map_err(|e| RunError::Model(format!("the J-optimal return move: {e}")))?;
    let jl = planning::joint_limits(&empty.desc, drives, 3, use_limits);
    let (gsol, grid_planner) = plan::solve_grid(&problem, grid, &jl, basis)
        .map_err(|e| RunError::Model(format!("the grid-optimal return move: {e}")))?;
    Ok((sol, planner, gsol, grid_planner))
}

/// The cycle totals: each task's measure plus its return's.
pub fn totals(v: &EnergyComparison, returns: &[ReturnMetrics]) -> Vec<CycleTotals> {
    let add = |a: PolicyValues, b: PolicyValues| PolicyValues {
        brake_resistor: a.brake_resistor + b.brake_resistor,
        regenerate: a.regenerate + b.regenerate,
    };
    (v.metrics.iter().zip(returns))
        .map(|(t, r)| CycleTotals {
            name: t.name.clone(),
            j: t.j + r.j,
            e: t.e + r.e,
            e_grid_model: add(t.e_grid_model, r.e_grid_model),
            ea_positive: t.ea_positive + r.ea_positive,
            e_grid: add(t.e_grid, r.e_grid),
        })
        .collect()
}

/// The printed lines: the returns apart, then the cycle totals with their reductions
/// against poly7.
pub fn report(s: &mut String, r: &Returns, policy: Regeneration) {
    use std::fmt::Write as _;
    let _ = writeln!(
        s,
        "\nreturn moves: place -> pick in {:.3} s with the empty gripper (URDF RNEA, payload mass 0), {}; planned the tasks' way on the empty model (J-optimal: {} iterations; grid-optimal: {} iterations, certificate {:+.3} %: {}); the empty prototype at {} internal steps per output period",
        r.duration_s,
        match &r.moves {
            Some(m) => format!(
                "the task's moves mirrored: leaving the placed box by {:.3} m, the transfer, down onto the pick by {:.3} m",
                m.lift, m.approach
            ),
            None => "one point-to-point transfer each".to_string(),
        },
        r.planner.iterations,
        r.grid_planner.iterations,
        r.grid_planner.certificate_improvement_percent,
        if r.grid_planner.certified {
            "certified"
        } else {
            "NOT certified"
        },
        r.substeps
    );
    let _ = writeln!(
        s,
        "{:<16} {:>14} {:>10} {:>22} {:>10} {:>22}",
        "return", "J [N^2 m^2 s]", "E [J]", "model grid b/r [J]", "E_a+ [J]", "grid b/r [J]"
    );
    for m in &r.metrics {
        let _ = writeln!(
            s,
            "{:<16} {:>14.3} {:>10.3} {:>10.1} / {:>9.1} {:>10.3} {:>10.1} / {:>9.1}",
            m.name,
            m.j,
            m.e,
            m.e_grid_model.brake_resistor,
            m.e_grid_model.regenerate,
            m.ea_positive,
            m.e_grid.brake_resistor,
            m.e_grid.regenerate
        );
    }
    clearance::report(s, &r.checks);
    let _ = writeln!(
        s,
        "cycle (task + return; J stays the task's measure of eq. (10), summed here as a total only):"
    );
    let _ = writeln!(
        s,
        "{:<16} {:>14} {:>10} {:>22} {:>10} {:>22} {:>9}",
        "cycle",
        "J [N^2 m^2 s]",
        "E [J]",
        "model grid b/r [J]",
        "E_a+ [J]",
        "grid b/r [J]",
        "dgrid %"
    );
    let base = r.cycle.first().map(|c| c.e_grid.get(policy));
    for c in &r.cycle {
        let _ = writeln!(
            s,
            "{:<16} {:>14.3} {:>10.3} {:>10.1} / {:>9.1} {:>10.3} {:>10.1} / {:>9.1} {:>9.2}",
            c.name,
            c.j,
            c.e,
            c.e_grid_model.brake_resistor,
            c.e_grid_model.regenerate,
            c.ea_positive,
            c.e_grid.brake_resistor,
            c.e_grid.regenerate,
            base.map_or(f64::NAN, |b| crate::experiments::stats::reduction(
                b,
                c.e_grid.get(policy)
            ))
        );
    }
    let _ = writeln!(
        s,
        "  dgrid %: the cycle's grid energy in the prototype ({}) against poly7's cycle",
        policy.name()
    );
}
