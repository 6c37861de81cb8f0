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
//! no penetration; the conveyor is a solid only with `[search] conveyor` ([`SearchCell::at`]);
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
use crate::cell::{
    AllowedCollisions, Cell, CellSpec, Checker, ContactSet, ObstacleRole, RobotShapes, Solid,
    SolidSpec, StackLayout,
};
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
    /// What the checkers are built from, for a candidate's conveyor ([`Self::at`]).
    spec: CellSpec,
    shapes: RobotShapes,
    acm: AllowedCollisions,
    /// `[search] conveyor`: length and width, m (None: no conveyor solid).
    pub conveyor: Option<[f64; 2]>,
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
        let conveyor = cfg.search.conveyor.as_ref().map(|v| {
            let v = v.get_ref();
            [v[0], v[1]]
        });
        let place_zone = value_or(&cfg.search.place_zone, DEFAULT_PLACE_ZONE);
        let built = Self::built(spec, shapes, acm, conveyor, layout, ctx.boxes.len());
        built
            .map(|c| Some(SearchCell { place_zone, ..c }))
            .map_err(load)
    }

    /// One checker per task of `spec` (box b with boxes 0..b present), and the planner's
    /// copies.
    fn built(
        spec: CellSpec,
        shapes: RobotShapes,
        acm: AllowedCollisions,
        conveyor: Option<[f64; 2]>,
        layout: StackLayout,
        boxes: usize,
    ) -> Result<Self, crate::cell::CellError> {
        let mut checkers = Vec::with_capacity(boxes);
        for b in 0..boxes {
            let cell = spec.build(b)?;
            checkers.push(Checker::new(shapes.clone(), &acm, cell, true));
        }
        // the moves' default path tolerance: the search's moves keep it (`run::search_moves`)
        let tol = MovesOptions::default().path_tolerance;
        let planners = (checkers.iter())
            .map(|c| planning_checker(c, tol))
            .collect();
        Ok(SearchCell {
            safety_distance: spec.safety_distance,
            spec,
            shapes,
            acm,
            conveyor,
            checkers,
            planners,
            layout,
            place_zone: DEFAULT_PLACE_ZONE,
        })
    }

    /// The cell of the candidate at `point` (the tool point at the pick) with
    /// `[search] conveyor`: the conveyor a box under the carried box, from the floor (z = 0
    /// without one) up to the carried box's bottom, `width` wide, running `length` m from
    /// the carried box's centre radially away from the robot's axis (the box sits on the
    /// belt's end; it keeps the grid's yaw, the belt runs along the radius). None without
    /// a conveyor (the candidate's cell is `self`). Infeasible when the carried box's
    /// bottom is not above the floor, or the belt overlaps the stack as built, the pallet
    /// or an obstacle.
    pub fn at(&self, ctx: &Context, point: [f64; 3]) -> Option<Result<SearchCell, Infeasible>> {
        let [length, width] = self.conveyor?;
        let b0 = ctx.boxes.first()?;
        let centre = [0, 1, 2].map(|a| point[a] + b0.center[a] - b0.place[a]);
        let bottom = centre[2] - 0.5 * ctx.stack.box_size[2];
        let floor = self.spec.floor.unwrap_or(0.0);
        let fail = |why: String| Some(Err(Infeasible::Conveyor { why }));
        if !(bottom > floor) {
            return fail(format!(
                "the carried box's bottom at the pick (z = {bottom:.4} m) is not above the floor ({floor} m)"
            ));
        }
        let r = centre[0].hypot(centre[1]);
        let u = if r > 1e-9 {
            [centre[0] / r, centre[1] / r]
        } else {
            [1.0, 0.0]
        };
        let belt = SolidSpec {
            name: "conveyor".into(),
            solid: Solid::Box {
                size: [length, width, bottom - floor],
            },
            center: [
                centre[0] + 0.5 * length * u[0],
                centre[1] + 0.5 * length * u[1],
                0.5 * (bottom + floor),
            ],
            yaw: u[1].atan2(u[0]),
        };
        let cell = &self.checkers[0].cell;
        if let Some(name) = overlapped(&belt, &self.layout, ctx.boxes.len(), cell) {
            return fail(format!("the conveyor overlaps {name}"));
        }
        let mut spec = self.spec.clone();
        spec.conveyor = Some(belt);
        let (shapes, acm) = (self.shapes.clone(), self.acm.clone());
        let built = Self::built(
            spec,
            shapes,
            acm,
            None,
            self.layout.clone(),
            self.checkers.len(),
        );
        Some(
            built
                .map(|c| SearchCell {
                    place_zone: self.place_zone,
                    ..c
                })
                .map_err(|e| Infeasible::Conveyor { why: e.to_string() }),
        )
    }

    /// Task `b`'s checker (box b with boxes 0..b present, the payload carried).
    pub fn checker(&self, b: usize) -> &Checker {
        &self.checkers[b]
    }

    /// Task `b`'s cell as a path constraint of the moves planner: the carried box may
    /// touch the conveyor in the lift (when the cell has one, [`Self::at`]) and its support and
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
        // with `[search] conveyor`, the candidate's own cell (its belt; no conveyor of its own)
        if let Some(r) = self.at(ctx, point) {
            return r?.candidate(ctx, point);
        }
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

/// What the belt overlaps (parry's intersection test): the first box of `layout` (the
/// first `boxes`, the stack as built), else the first of the cell's other solids
/// (pallet, conveyor-less obstacles of `cell`; not the floor the belt stands on), by name.
fn overlapped(belt: &SolidSpec, layout: &StackLayout, boxes: usize, cell: &Cell) -> Option<String> {
    use parry3d_f64::glamx::{DQuat, DVec3};
    use parry3d_f64::math::Pose;
    use parry3d_f64::query::intersection_test;
    use parry3d_f64::shape::Cuboid;
    let Solid::Box { size } = belt.solid else {
        return None;
    };
    let half = |s: [f64; 3]| Cuboid::new(DVec3::from(s.map(|x| 0.5 * x)));
    let pose = Pose::from_parts(
        DVec3::from(belt.center),
        DQuat::from_axis_angle(DVec3::Z, belt.yaw),
    );
    let (shape, cube) = (half(size), half(layout.box_size));
    // an unsupported pair counts as overlapping (never for these shapes)
    let hit =
        |r: Result<parry3d_f64::query::ShapeIntersection, _>| r.map_or(true, |h| h.intersecting);
    let stack = (layout.boxes().into_iter().take(boxes)).find_map(|b| {
        let at = Pose::from_translation(DVec3::from(b.center));
        hit(intersection_test(&pose, &shape, &at, &cube)).then(|| b.name())
    });
    stack.or_else(|| {
        (cell.obstacles.iter())
            .filter(|o| matches!(o.role, ObstacleRole::Pallet | ObstacleRole::Other))
            .find_map(|o| {
                hit(intersection_test(&pose, &shape, &o.pose, o.shape.as_ref()))
                    .then(|| o.name.clone())
            })
    })
}
