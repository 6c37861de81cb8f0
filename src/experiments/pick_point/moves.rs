//! The search's tasks with palletizing moves (issue 11, `[search] lift` and `approach`):
//! pick, lift vertically, transfer, approach vertically, place, as one continuous
//! motion per task (`energy_optimal::direct::solve_moves`), planned with the search's
//! objective under the drive limits (peak torque, torque-speed line, link speed) and,
//! with a `[cell]`, the clearance rule of the moves as its path constraint
//! ([`SearchCell::path`]: the carried box may touch its support and the boxes around its
//! place in the approach; everything else keeps the safety distance). Each planned task
//! is then swept against that rule every 1 ms ([`SearchCell::check_moves`]), independently
//! of the planner's check points.
//!
//! Only the certification plans with moves. The grid stage plans each task as one
//! transfer (the direct method's global family). The moves' plans are of another
//! family (`energy_optimal::direct::PiecewiseTrajectory`: exactly vertical lift and
//! approach, C2) with the same end conditions and more constraints, so their J is at
//! least the point-to-point minimum over all motions; the grid stage's J is that
//! minimum within its basis, above it by the basis' truncation (on the Fig. 6 task the
//! one-transfer J + jerk changes by under 0.02 % from basis 14 to 16, tests/moves.rs),
//! and the moves' J is far above both (2.9 times on the Fig. 6 task). Up to that
//! truncation and the solvers' tolerance, which `super::certify::BOUND_MARGIN` covers,
//! the lazy certification in ascending grid J_S stays exact. Every task is planned cold (from poly7, the segment
//! ends at the options' initial values), so a candidate's values do not depend on the
//! thread count or the shard.

use super::clearance::SearchCell;
use super::infeasible::{Infeasible, TaskFailure};
use super::search::{Context, Objective, SearchMoves, StackValues, failure};
use crate::energy_optimal::direct::{
    MovesObjective, MovesProblem, PiecewiseTrajectory, solve_moves,
};
use crate::energy_optimal::path::{PathConstraint, Segment};
use crate::energy_optimal::{PlanningModel, Problem};
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};

/// One task planned with moves: J, E, model grid energy, torque peaks (motor side, with
/// the drives' friction: what the moves' limit rows bound), the plan.
#[derive(Debug, Clone)]
pub struct MovesTask {
    pub j: f64,
    pub e: f64,
    pub e_grid: f64,
    pub peak: [f64; 3],
    /// End of the lift and start of the approach, s.
    pub t_lift: f64,
    pub t_approach: f64,
    /// Joints 1-3 (joint 4 keeps the grid's yaw).
    pub traj: PiecewiseTrajectory,
    /// The solver's effort: iterations, solves (1 + rounds of added check points), the
    /// final check points of the path rows.
    pub iterations: usize,
    pub solves: usize,
    pub check_points: usize,
}

/// Plan task `b` from `pick` with moves (cold), and check it against the cell's rule.
pub fn task(
    ctx: &Context,
    m: &SearchMoves,
    cell: Option<&SearchCell>,
    pick: &[f64; 4],
    b: usize,
) -> Result<MovesTask, Infeasible> {
    let goal = &ctx.box_theta[b];
    let duration = ctx.duration(pick, b);
    let index = ctx.boxes[b].index;
    let fail = |why| Infeasible::Task { index, why };
    let path = cell.map(|c| c.path(b));
    let problem = MovesProblem {
        base: Problem {
            model: ctx.model,
            start: pick[..3].to_vec(),
            goal: goal[..3].to_vec(),
            duration,
            boundary: ctx.boundary,
            torque_limits: None,
            speed_limits: None,
        },
        tool: ctx.kin,
        lift: m.lift,
        approach: m.approach,
        grid: &ctx.grid_model,
        limits: m.limits.clone(),
        objective: match ctx.objective {
            Objective::J => MovesObjective::J,
            Objective::GridEnergy(_) => MovesObjective::GridEnergy,
        },
        path: path.as_ref().map(|p| p as &dyn PathConstraint),
    };
    debug_assert_eq!(ctx.model.n(), 3);
    let plan = solve_moves(&problem, &m.options, None).map_err(|e| fail(failure(e)))?;
    let (peak, e, e_grid) = ctx
        .check_task(&plan.traj, pick, duration, true)
        .map_err(fail)?;
    if let Some(c) = cell {
        c.check_moves(ctx, b, &plan.traj, (plan.t_lift, plan.t_approach))?;
    }
    Ok(MovesTask {
        j: plan.j,
        e,
        e_grid,
        peak,
        t_lift: plan.t_lift,
        t_approach: plan.t_approach,
        iterations: plan.solution.iterations,
        solves: plan.solves,
        check_points: plan.check_points,
        traj: plan.traj,
    })
}

/// The cell's rule at task `b`'s two end poses (the pick in the lift, the place in the
/// approach), the check `solve_moves` makes before it plans, without planning: a pose
/// that violates it makes the task infeasible whatever the motion.
pub fn end_poses(
    ctx: &Context,
    m: &SearchMoves,
    cell: &SearchCell,
    pick: &[f64; 4],
    b: usize,
) -> Result<(), Infeasible> {
    let path = cell.path(b);
    let index = ctx.boxes[b].index;
    let ends = [
        (0.0, Segment::Lift, &pick[..3]),
        (
            ctx.duration(pick, b),
            Segment::Approach,
            &ctx.box_theta[b][..3],
        ),
    ];
    for (t, seg, th) in ends {
        let g = path.value(seg, th, None);
        if !(g <= m.options.path_tolerance) {
            return Err(Infeasible::Task {
                index,
                why: TaskFailure::EndPose {
                    t,
                    segment: seg.to_string(),
                    what: path.describe(seg, th),
                },
            });
        }
    }
    Ok(())
}

/// Evaluate the candidate at `point` with moves: every task planned (in parallel over
/// the boxes, each cold) and checked; the first failure in stacking order is reported.
///
/// Cheap checks first: with a cell, every task's end poses ([`end_poses`], in stacking
/// order; the first that fails is the candidate's reason, no task is planned). Then the
/// plans, where a task after the earliest failure found so far is skipped: every task
/// before it is still planned, so the first failure in stacking order, and with it the
/// candidate's result, does not depend on the thread count or the scheduling.
pub fn evaluate(
    ctx: &Context,
    m: &SearchMoves,
    cell: Option<&SearchCell>,
    point: [f64; 3],
) -> Result<StackValues, Infeasible> {
    let pick = ctx.pick(point)?;
    // the candidate's cell: with `[search] conveyor`, its belt under the carried box
    let local;
    let cell = match cell.and_then(|c| c.at(ctx, point)) {
        Some(r) => {
            local = r?;
            Some(&local)
        }
        None => cell,
    };
    if let Some(c) = cell {
        for b in 0..ctx.boxes.len() {
            end_poses(ctx, m, c, &pick, b)?;
        }
    }
    let first_failure = AtomicUsize::new(usize::MAX);
    let tasks: Vec<Option<Result<MovesTask, Infeasible>>> = (0..ctx.boxes.len())
        .into_par_iter()
        .map(|b| {
            if b > first_failure.load(Ordering::SeqCst) {
                return None;
            }
            let r = task(ctx, m, cell, &pick, b);
            if r.is_err() {
                first_failure.fetch_min(b, Ordering::SeqCst);
            }
            Some(r)
        })
        .collect();
    // a skipped task lies after a failure, which comes first in this order
    let tasks: Vec<MovesTask> = (tasks.into_iter())
        .map(|t| t.expect("a task before the first failure is planned"))
        .collect::<Result<_, _>>()?;
    let mut worst = 0.0f64;
    if let Some(l) = &ctx.limits {
        for t in &tasks {
            for k in 0..3 {
                worst = worst.max(t.peak[k] / l[k]);
            }
        }
    }
    let (j_s, e_s, e_grid_s) = tasks.iter().fold((0.0, 0.0, 0.0), |a, t| {
        (a.0 + t.j, a.1 + t.e, a.2 + t.e_grid)
    });
    Ok(StackValues {
        j_s,
        e_s,
        e_grid_s,
        score: match ctx.objective {
            Objective::J => j_s,
            Objective::GridEnergy(_) => e_grid_s,
        },
        worst_torque_ratio: worst,
    })
}
