//! Palletizing moves in the energy comparison (issue 11): with `[task] lift` and
//! `approach` (m) the task is pick, lift, transfer, approach, place.
//! - The baselines (poly7, trapezoid) are three segments stopping at their via points
//!   (`crate::palletizing_moves`: vertical lines at `vertical_speed`, the transfer in
//!   joint space with the baseline's time law).
//! - The J-optimal and the grid-optimal plans are one continuous motion each
//!   (`energy_optimal::direct::solve_moves`): the tool vertical over the lift and the
//!   approach, the optimiser choosing when those end, under the drive limits and, with a
//!   `[cell]`, the clearance rule (`experiments::path_clearance`).
//! - Certificate of both optima: re-solves with a basis larger by 4 from perturbed starts
//!   find no objective lower by more than [`super::plan::GRID_CERTIFICATE_PERCENT`]. The
//!   indirect method has no moves, so it does not check the J optimum here.
//!
//! Without the keys the task is the paper's point-to-point transfer.

use super::config::TaskSection;
use super::plan::{GRID_CERTIFICATE_PERCENT, GridPlanReport};
use super::{PlannerReport, SegmentTimes};
use crate::energy_optimal::direct::{
    DirectOptions, JointLimits, MovesObjective, MovesOptions, MovesPlan, MovesProblem, solve_moves,
};
use crate::energy_optimal::grid::GridModel;
use crate::energy_optimal::path::PathConstraint;
use crate::energy_optimal::{Problem, RobotModel};
use crate::experiments::RunError;
use crate::experiments::config::value_or;
use crate::kinematics::{PalletizerKinematics, flange_yaw};
use crate::palletizing_moves::{
    DEFAULT_VERTICAL_SPEED, MoveError, MoveSpec, ThreeSegmentMove, TransferProfile,
};
use crate::rng::SplitMix64;

/// The task's moves, m and m/s.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct Moves {
    pub lift: f64,
    pub approach: f64,
    /// Peak tool speed of the baselines' vertical segments.
    pub vertical_speed: f64,
}

/// `[task] lift, approach, vertical_speed`  =>  the moves (None without `lift` and
/// `approach`: the paper's point-to-point task).
pub fn spec(t: &TaskSection) -> Result<Option<Moves>, RunError> {
    let (l, a) = match (&t.lift, &t.approach) {
        (None, None) => return Ok(None),
        (Some(l), Some(a)) => (l, a),
        (Some(l), None) | (None, Some(l)) => {
            return Err(RunError::input(
                "task",
                l,
                "give both 'lift' and 'approach' (m), or neither",
            ));
        }
    };
    for (key, v) in [("task.lift", l), ("task.approach", a)] {
        let x = *v.get_ref();
        if !(x.is_finite() && x > 0.0 && x <= 1.0) {
            return Err(RunError::input(
                key,
                v,
                format!("{x} m: a vertical move must be positive and at most 1 m"),
            ));
        }
    }
    let vertical_speed = value_or(&t.vertical_speed, DEFAULT_VERTICAL_SPEED);
    if let Some(v) = &t.vertical_speed
        && !(vertical_speed.is_finite() && vertical_speed > 0.0)
    {
        return Err(RunError::input(
            "task.vertical_speed",
            v,
            format!("{vertical_speed} m/s must be positive"),
        ));
    }
    Ok(Some(Moves {
        lift: *l.get_ref(),
        approach: *a.get_ref(),
        vertical_speed,
    }))
}

/// A three-segment move's bad input as the scenario's key (`task.<key>`), with the line
/// of that key when the scenario gives it.
fn move_error(t: &TaskSection, e: MoveError) -> RunError {
    use MoveError as M;
    let key = match &e {
        M::Negative { key, .. }
        | M::NonPositive { key, .. }
        | M::NotFinite { key }
        | M::TooLong { key, .. }
        | M::Ik { key, .. }
        | M::Transfer { key, .. } => key.clone(),
    };
    let span = match key.as_str() {
        "lift" => t.lift.as_ref().map(|v| v.span()),
        "approach" => t.approach.as_ref().map(|v| v.span()),
        "vertical_speed" => t.vertical_speed.as_ref().map(|v| v.span()),
        "duration" => t.duration.as_ref().map(|v| v.span()),
        "pick" => Some(t.pick.span()),
        "place" => Some(t.place.span()),
        _ => None,
    };
    let text = e.to_string();
    let prefix = format!("key '{key}': ");
    RunError::Input {
        key: format!("task.{key}"),
        span,
        message: text.strip_prefix(&prefix).unwrap_or(&text).to_string(),
    }
}

/// The two baselines as three-segment moves: poly7 transfer, trapezoid transfer (`af`).
pub fn baselines(
    t: &TaskSection,
    kin: &PalletizerKinematics,
    (pick, place): (&[f64; 4], &[f64; 4]),
    duration: f64,
    m: &Moves,
    af: f64,
) -> Result<[ThreeSegmentMove; 2], RunError> {
    let spec = |transfer| MoveSpec {
        pick: kin.tool_position(pick),
        place: kin.tool_position(place),
        pick_yaw: flange_yaw(pick),
        place_yaw: flange_yaw(place),
        lift: m.lift,
        approach: m.approach,
        duration,
        vertical_speed: m.vertical_speed,
        transfer,
    };
    let build = |tp| ThreeSegmentMove::new(kin, &spec(tp)).map_err(|e| move_error(t, e));
    Ok([
        build(TransferProfile::Poly7)?,
        build(TransferProfile::Trapezoid { accel_fraction: af })?,
    ])
}

/// The baselines' segment times.
pub fn baseline_segments(b: &ThreeSegmentMove) -> SegmentTimes {
    let (l, a) = b.segment_times();
    SegmentTimes {
        lift_end_s: l,
        approach_start_s: a,
    }
}

/// What the optima are planned with.
pub struct Setting<'a> {
    pub problem: &'a Problem<'a, RobotModel<'a>>,
    pub kin: &'a PalletizerKinematics,
    pub moves: &'a Moves,
    pub grid: &'a GridModel,
    pub limits: &'a [JointLimits],
    pub path: Option<&'a dyn PathConstraint>,
    pub basis: usize,
}

fn options(basis: usize) -> MovesOptions {
    MovesOptions {
        direct: DirectOptions {
            basis,
            quadrature: (3 * basis).max(40),
            ..Default::default()
        },
        ..Default::default()
    }
}

fn solve(
    s: &Setting,
    objective: MovesObjective,
    basis: usize,
    warm: Option<&[f64]>,
) -> Result<MovesPlan, crate::energy_optimal::PlanError> {
    let p = MovesProblem {
        base: s.problem.clone(),
        tool: s.kin,
        lift: s.moves.lift,
        approach: s.moves.approach,
        grid: s.grid,
        limits: s.limits.to_vec(),
        objective,
        path: s.path,
    };
    solve_moves(&p, &options(basis), warm)
}

/// One optimum with its certificate: the plan, the re-solves' objectives, the largest
/// improvement over the plan (%; negative: none lower) and the wall time, s.
pub struct Certified {
    pub plan: MovesPlan,
    pub objectives: Vec<f64>,
    pub improvement_percent: f64,
    pub wall_s: f64,
}

/// The optimum of `objective`, certified by 2 re-solves with `basis + 4` from seeded
/// perturbations of the optimum's corrections (uniform in +-0.02 rad).
pub fn optimum(s: &Setting, objective: MovesObjective) -> Result<Certified, RunError> {
    let t0 = std::time::Instant::now();
    let what = match objective {
        MovesObjective::J => "J-optimal palletizing move",
        MovesObjective::GridEnergy => "grid-optimal palletizing move",
    };
    let plan = solve(s, objective, s.basis, None).map_err(|e| RunError::plan(what, e))?;
    let n = s.problem.start.len();
    let big = s.basis + 4;
    let mut rng = SplitMix64::new(2017);
    let mut objectives = Vec::new();
    for _ in 0..2 {
        let mut start = vec![0.0; n * big];
        for i in 0..n {
            for j in 0..big {
                let c = if j < s.basis {
                    plan.coeffs[i * s.basis + j]
                } else {
                    0.0
                };
                start[i * big + j] = c + rng.range(-0.02, 0.02);
            }
        }
        start.extend_from_slice(&plan.variables()[n * s.basis..]);
        let c = solve(s, objective, big, Some(&start))
            .map_err(|e| RunError::plan("palletizing-move certificate re-solve failed", e))?;
        objectives.push(c.solution.objective);
    }
    let best = objectives.iter().cloned().fold(f64::INFINITY, f64::min);
    let f = plan.solution.objective;
    Ok(Certified {
        improvement_percent: 100.0 * (f - best) / f.abs(),
        objectives,
        plan,
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

/// The segment times of a plan.
pub fn plan_segments(p: &MovesPlan) -> SegmentTimes {
    SegmentTimes {
        lift_end_s: p.t_lift,
        approach_start_s: p.t_approach,
    }
}

/// The J-optimal plan's report (the method is the NLP; the check is the certificate).
pub fn planner_report(c: &Certified, core: crate::dynamics::core::CoreKind) -> PlannerReport {
    let s = &c.plan.solution;
    PlannerReport {
        method: "direct (palletizing moves, the augmented Lagrangian over Levenberg-Marquardt)"
            .into(),
        boundary: s.boundary.label(),
        core,
        iterations: s.iterations,
        boundary_residual: s.boundary_residual,
        solver_residual: s.solver_residual,
        j: c.plan.j,
        objective: s.objective,
        limits_met: s.limits_met,
        check_method: Some(format!(
            "certificate: 2 re-solves with basis + 4 from perturbed starts reach [{}]: best {:+.3} % against the optimum (<= {GRID_CERTIFICATE_PERCENT} % required): {}",
            c.objectives
                .iter()
                .map(|o| format!("{o:.1}"))
                .collect::<Vec<_>>()
                .join(", "),
            c.improvement_percent,
            if c.improvement_percent <= GRID_CERTIFICATE_PERCENT {
                "certified"
            } else {
                "NOT certified"
            }
        )),
        check_j: None,
        check_difference_percent: None,
        check_iterations: None,
        wall_time_s: c.wall_s,
    }
}

/// The grid-optimal plan's report.
pub fn grid_report(c: &Certified, grid: &GridModel, basis: usize) -> GridPlanReport {
    let s = &c.plan.solution;
    GridPlanReport {
        policy: grid.policy.name(),
        basis,
        iterations: s.iterations,
        evaluations: c.plan.evaluations,
        grid_energy: c.plan.grid_energy.unwrap_or(f64::NAN),
        smoothing_w: grid.smoothing.bus,
        boundary_residual: s.boundary_residual,
        solver_residual: s.solver_residual,
        violation: c.plan.violation,
        certificate_basis: basis + 4,
        certificate_objectives: c.objectives.clone(),
        certificate_improvement_percent: c.improvement_percent,
        certified: c.improvement_percent <= GRID_CERTIFICATE_PERCENT,
        wall_time_s: c.wall_s,
    }
}
