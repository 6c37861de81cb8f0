//! Clearance feasibility of the search's candidates (issue 11, "Pick-point search"),
//! with a `[cell]` in the scenario.
//!
//! The cell: the `[cell]`'s floor, pallet and obstacles, plus the search's `[stack]`
//! as built (no gap: the search's place points have none; stacking order of
//! `cell::stack`, layer by layer, x fastest then y). Task n (box n) is checked with
//! boxes 1..n-1 present and the payload carried.
//!
//! The task's trajectory is planned again from a cold start (deterministic, so the
//! result does not depend on threads, shards or the row's warm starts; it agrees with
//! the search's warm-started plan to the solver's tolerance,
//! tests/pick_point.rs `warm_started_search_equals_cold_exhaustive_evaluation`) and
//! sampled every [`SAMPLE_DT`] s from the pick to the place. Joints 1-3 are the plan's;
//! theta4 = -theta1, so the carried box keeps the stack grid's yaw (0) all the way
//! (the search plans joints 1-3 only, eq. (19); theta4's own motion is not in J_S).
//!
//! The rule (stated): every sample keeps the safety distance, between robot plus
//! payload and the cell and between the link pairs the allowed-collision matrix does
//! not allow, except the samples whose tool point lies within `place_zone` m of the
//! task's place point: there the carried box has to come to rest on its support beside
//! its neighbours, so those samples may come closer than the safety distance but not
//! penetrate (deeper than `cell::sweep::CONTACT_TOLERANCE`). The clearance is swept with
//! the sparse conservative advancement of `cell::sweep`: it skips the samples that
//! certainly keep the rule and those that certainly violate it, and still knows for
//! every sample whether it violates, and the first penetration, as the dense check
//! does; that is all the rule needs.
//!
//! What the check cannot see without `[search] lift, approach` (`super::moves`): the lift
//! and approach moves (a task is
//! one straight transfer from the pick to the place), so within the place zone any
//! pair, not only the carried box against its support and neighbours, is held only to
//! no penetration; the conveyor is not a solid (its end is the candidate pick point);
//! the prototype's played angles are not checked here (the whole-stack comparison
//! checks them against the joint limits only).
//!
//! Which candidates are checked, and in what order, is `super::certify`'s: the lazy mode
//! in ascending score until the optimum is certified, or every feasible candidate. A
//! candidate that fails becomes infeasible, the reason naming the box and the link.

use super::GRID_YAW;
use super::config::Config;
use super::infeasible::{Infeasible, TaskFailure};
use super::search::{Candidate, Context};
use crate::cell::{Checker, ContactSet, StackLayout};
use crate::energy_optimal::PlanError;
use crate::energy_optimal::direct::{JointStates, MovesOptions};
use crate::experiments::config::{Robot, value_or};
use crate::experiments::path_clearance::{CellPath, planning_checker};
use crate::experiments::{RunError, clearance};
use rayon::prelude::*;
use serde::Serialize;

/// Status of a candidate whose tasks were checked (whatever the result).
pub const CHECKED: &str = "checked";
/// Status of a feasible candidate left unchecked by the lazy mode.
pub const ABOVE_OPTIMUM: &str = "not checked: J_S above the certified optimum";
/// Status of a candidate infeasible before the check.
pub const INFEASIBLE: &str = "not checked: infeasible";
/// Status of a candidate left unchecked because the run was stopped.
pub const STOPPED: &str = "not checked: interrupted";
/// Default place zone, m.
pub const DEFAULT_PLACE_ZONE: f64 = 0.1;
/// Sample step of a task's check, s.
pub const SAMPLE_DT: f64 = 1e-3;

/// Which candidates are checked.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// In ascending J_S until the optimum is certified.
    Lazy,
    /// Every feasible candidate.
    All,
}

/// The search's cell: one checker per task (box n with boxes 1..n-1 present).
pub struct SearchCell {
    checkers: Vec<Checker>,
    /// The planner's copies (`path_clearance::planning_checker`).
    planners: Vec<Checker>,
    /// The stack as built (no gap), for the contact sets of the moves.
    layout: StackLayout,
    pub safety_distance: f64,
    pub place_zone: f64,
}

impl SearchCell {
    /// The cell of `cfg`'s `[cell]` (None without one) for the search's stack.
    pub fn new(cfg: &Config, robot: &Robot, ctx: &Context) -> Result<Option<Self>, RunError> {
        let Some(c) = &cfg.cell else { return Ok(None) };
        let load = |e: crate::cell::CellError| RunError::Load(e.to_string());
        let mut spec = clearance::spec(c);
        let layout = StackLayout {
            box_size: ctx.stack.box_size,
            counts: ctx.stack.counts,
            center: ctx.stack.center,
            gap: 0.0,
        };
        spec.stack = Some(layout.clone());
        let (shapes, acm) = clearance::robot_parts(robot)?;
        let mut checkers = Vec::with_capacity(ctx.boxes.len());
        for b in 0..ctx.boxes.len() {
            let cell = spec.build(b).map_err(load)?;
            checkers.push(Checker::new(shapes.clone(), &acm, cell, true));
        }
        // the moves' default path tolerance: the search's moves keep it (`run::search_moves`)
        let tol = MovesOptions::default().path_tolerance;
        let planners = (checkers.iter())
            .map(|c| planning_checker(c, tol))
            .collect();
        Ok(Some(SearchCell {
            checkers,
            planners,
            layout,
            safety_distance: spec.safety_distance,
            place_zone: value_or(&cfg.search.place_zone, DEFAULT_PLACE_ZONE),
        }))
    }

    /// Task `b`'s checker (box b with boxes 0..b present, the payload carried).
    pub fn checker(&self, b: usize) -> &Checker {
        &self.checkers[b]
    }

    /// Task `b`'s cell as a path constraint of the moves planner: the carried box may
    /// touch nothing in the lift (the conveyor is not a solid here) and its support and
    /// the boxes around its place in the approach (`cell::contacts`); joint 4 keeps the
    /// grid's yaw. Against the planner's copy of the cell (`planning_checker`).
    pub fn path(&self, b: usize) -> CellPath<'_> {
        let ch = &self.planners[b];
        CellPath {
            checker: ch,
            lift: ContactSet::pick(&ch.robot, &ch.cell),
            approach: ContactSet::place(&ch.robot, &ch.cell, &self.layout, b),
            transfer: ContactSet::none(),
            keep_yaw: Some(GRID_YAW),
            held: 0.0,
        }
    }

    /// Check a task planned with moves against the contact rule of its segments, every
    /// [`SAMPLE_DT`] (the sparse sweep: its first violation is the dense check's): the
    /// planner's own guarantee checked independently of its check points.
    pub fn check_moves(
        &self,
        ctx: &Context,
        b: usize,
        traj: &dyn JointStates,
        (t_lift, t_approach): (f64, f64),
    ) -> Result<(), Infeasible> {
        let index = ctx.boxes[b].index;
        let fail = |why| Infeasible::Task { index, why };
        let (times, thetas) = sampled(traj);
        let path = self.path(b);
        let per: Vec<&ContactSet> = (times.iter())
            .map(|&t| {
                if t <= t_lift {
                    &path.lift
                } else if t >= t_approach {
                    &path.approach
                } else {
                    &path.transfer
                }
            })
            .collect();
        let ch = &self.checkers[b];
        let tc = ch.sweep_sparse_with(&times, &thetas, &per).map_err(|e| {
            fail(TaskFailure::Solver(PlanError::BadInput(format!(
                "clearance samples: {e}"
            ))))
        })?;
        match tc.below_safety {
            None => Ok(()),
            Some(w) => {
                let pair = w.clearance.margin_pair.as_ref();
                Err(fail(TaskFailure::Clearance {
                    link: pair.map_or(String::new(), |p| p.body1.clone()),
                    other: pair.map_or(String::new(), |p| p.body2.clone()),
                    distance: pair.map_or(w.clearance.distance, |p| p.distance),
                    t: w.time,
                    safety: pair.map_or(self.safety_distance, |p| p.required),
                }))
            }
        }
    }

    /// The sampled configurations of task `b` from `pick`: (times, active angles).
    pub fn samples(
        &self,
        ctx: &Context,
        pick: &[f64; 4],
        b: usize,
    ) -> Result<(Vec<f64>, Vec<Vec<f64>>), Infeasible> {
        let r = ctx.task(pick, b, None)?;
        Ok(sampled(&r.traj))
    }

    /// Check task `b` from `pick` (see the module doc for the rule).
    pub fn task(&self, ctx: &Context, pick: &[f64; 4], b: usize) -> Result<(), Infeasible> {
        let index = ctx.boxes[b].index;
        let fail = |why| Infeasible::Task { index, why };
        let (times, thetas) = self.samples(ctx, pick, b)?;
        let ch = &self.checkers[b];
        let tc = ch.sweep_sparse(&times, &thetas).map_err(|e| {
            fail(TaskFailure::Solver(PlanError::BadInput(format!(
                "clearance samples: {e}"
            ))))
        })?;
        // the first sample below the safety distance outside the place zone, or the
        // first penetration (the sparse sweep has both exactly, `cell::sweep`)
        let place = ctx.boxes[b].place;
        let outside = |k: usize| {
            let p = ctx.kin.tool_position(&thetas[k]);
            (0..3)
                .map(|a| (p[a] - place[a]).powi(2))
                .sum::<f64>()
                .sqrt()
                > self.place_zone
        };
        let first = (0..thetas.len()).find(|&k| tc.violating[k] && outside(k));
        let pen = tc.below_zero.as_ref().map(|w| w.sample);
        let worst = match (first, pen) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        match worst {
            None => Ok(()),
            Some(k) => {
                let c = ch.clearance(&thetas[k]);
                Err(fail(TaskFailure::Clearance {
                    link: c.body1,
                    other: c.body2,
                    distance: c.distance,
                    t: times[k],
                    safety: self.safety_distance,
                }))
            }
        }
    }

    /// Check every task of the candidate at `point` (in parallel over the boxes; the
    /// first failure in stacking order is reported).
    pub fn candidate(&self, ctx: &Context, point: [f64; 3]) -> Result<(), Infeasible> {
        let pick = ctx.kin.inverse(point, 0.0).map_err(Infeasible::PickPoint)?;
        let res: Vec<Result<(), Infeasible>> = (0..ctx.boxes.len())
            .into_par_iter()
            .map(|b| self.task(ctx, &pick, b))
            .collect();
        res.into_iter().collect()
    }

    /// Check `c` and record the result in it.
    pub fn apply(&self, ctx: &Context, c: &mut Candidate) {
        if let Err(why) = self.candidate(ctx, c.point) {
            c.feasible = false;
            c.reason = why.to_string();
            c.category = Some(why.category());
            (c.j_s, c.e_s, c.worst_torque_ratio) = (f64::NAN, f64::NAN, f64::NAN);
            (c.e_grid_s, c.score) = (f64::NAN, f64::NAN);
        }
        c.clearance = CHECKED.to_string();
    }
}

/// A task's configurations every [`SAMPLE_DT`] from the pick to the place (the end
/// included): (times, active angles, theta4 keeping the grid's yaw).
fn sampled(traj: &dyn JointStates) -> (Vec<f64>, Vec<Vec<f64>>) {
    let dur = traj.total_time();
    let n = (dur / SAMPLE_DT).floor() as usize;
    let mut times: Vec<f64> = (0..=n).map(|k| k as f64 * SAMPLE_DT).collect();
    if dur - times[n] > 1e-9 {
        times.push(dur);
    } else if n > 0 {
        times[n] = dur;
    }
    let mut st = vec![[0.0; 4]; 3];
    let thetas = (times.iter())
        .map(|&t| {
            traj.joint_state(t, &mut st);
            vec![st[0][0], st[1][0], st[2][0], GRID_YAW - st[0][0]]
        })
        .collect();
    (times, thetas)
}
