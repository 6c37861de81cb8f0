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
//! The cycle totals are the task plus its return, per trajectory kind. A return is one
//! point-to-point transfer (also after palletizing moves: no lift off the placed box), and
//! it is not checked against the `[cell]` (its checker carries the payload); the
//! report says both.

use super::config::Config;
use super::plan::{self, GridPlanReport, Method};
use super::{EnergyComparison, PlannerReport, PolicyValues};
use crate::drives::Regeneration;
use crate::energy_optimal::grid::{GridModel, grid_energy_of};
use crate::energy_optimal::{Problem, RobotModel, Solution, energy_metrics};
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
    /// The return trajectories (4 joints), same order.
    #[serde(skip)]
    pub trajectories: Vec<Box<dyn TrajectoryClone>>,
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
    let grid = GridModel::new(drives, 3, drives.bus().regeneration());
    let (sol, planner, gsol, grid_planner) = plan_optima(cfg, &model, &grid, &empty, v)?;
    let af = p
        .map(|p| value_or(&p.trapezoid_accel_fraction, TRAPEZOID_ACCEL_FRACTION))
        .unwrap_or(TRAPEZOID_ACCEL_FRACTION);
    let model_err = |e: crate::trajectory::TrajectoryError| RunError::Model(e.to_string());
    let played = |s: &Solution, name: &str| {
        let mut inner = s.trajectory.clone();
        inner.name = name.into();
        WithHeld {
            inner,
            held: if held { vec![v.pick[3]] } else { vec![] },
            keep_yaw,
        }
    };
    let trajectories: Vec<Box<dyn TrajectoryClone>> = vec![
        Box::new(Poly7::new(&v.place, &v.pick, v.duration).map_err(model_err)?),
        Box::new(Trapezoid::new(&v.place, &v.pick, v.duration, af).map_err(model_err)?),
        Box::new(played(&sol, &v.metrics[2].name)),
        Box::new(played(&gsol, &v.metrics[3].name)),
    ];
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
    Ok(Returns {
        duration_s: v.duration,
        substeps: settings.substeps,
        planner,
        grid_planner,
        cycle: totals(v, &metrics),
        metrics,
        trajectories,
    })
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
    let problem = Problem {
        model,
        start: v.place[..3].to_vec(),
        goal: v.pick[..3].to_vec(),
        duration: v.duration,
        boundary: planning::boundary(p, defaults::jerk_penalty::ENERGY_COMPARISON),
        torque_limits: use_limits.then(|| v.limits.to_vec()),
        speed_limits: Some(planning::speed_limits(&empty.desc, drives)),
    };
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
        "\nreturn moves: place -> pick in {:.3} s with the empty gripper (URDF RNEA, payload mass 0), one point-to-point transfer each, not checked against the cell; planned the tasks' way on the empty model (J-optimal: {} iterations; grid-optimal: {} iterations, certificate {:+.3} %: {}); the empty prototype at {} internal steps per output period",
        r.duration_s,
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
