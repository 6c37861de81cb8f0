//! The cell as a planner's path constraint: the clearance rule of `cell::contacts` as
//! the one inequality row per check point of `energy_optimal::direct::solve_moves`,
//! `g = -margin / s <= 0` (`Checker::constraint_row`: the margin pair's normal through
//! the point Jacobian), with the allowed contacts of each segment: in the lift, the
//! carried box against the conveyor; in the approach, against its support and the
//! boxes around its place; in the transfer, none.
//!
//! The planner plans joints 1-3; joint 4 follows joint 1 (`theta4 = yaw - theta1`,
//! the box keeping its yaw) or is held, so the row's gradient by theta1 picks up
//! `-dg/dtheta4` when it follows.
//!
//! The planner plans against [`planning_checker`]: the cell with its safety distance
//! raised by twice the planner's path tolerance (`MovesOptions::path_tolerance`, a
//! fraction of the scale `s` of the row, the safety distance or 1 m without one). The
//! planner accepts a plan whose rows are at most that tolerance above 0 at every output
//! sample, so a plan it returns keeps the real safety distance at those samples with
//! `tol s` to spare, and the independent 1 ms sweeps (against the real cell) do not
//! reject it for the solver's tolerance (measured before: plans 20 um inside a 0.02 m
//! safety distance, rejected by the search's sweep). Allowed contacts keep their rule
//! (no penetration).

use crate::cell::{Checker, ContactSet};
use crate::energy_optimal::path::{PathConstraint, Segment};

/// The planner's copy of `checker` (module doc): the safety distance raised by
/// `2 path_tolerance scale`, m, where `scale` is the row's (the safety distance, or 1 m
/// when it is 0).
pub fn planning_checker(checker: &Checker, path_tolerance: f64) -> Checker {
    let s = checker.cell.safety_distance;
    let scale = if s > 0.0 { s } else { 1.0 };
    let mut planner = checker.clone();
    planner.cell.safety_distance = s + 2.0 * path_tolerance * scale;
    planner
}

/// A cell checker with the allowed contacts of a task's segments.
pub struct CellPath<'a> {
    pub checker: &'a Checker,
    pub lift: ContactSet,
    pub approach: ContactSet,
    pub transfer: ContactSet,
    /// The box's yaw kept by joint 4 (`theta4 = yaw - theta1`), or None with joint 4
    /// held at `held`.
    pub keep_yaw: Option<f64>,
    pub held: f64,
}

impl CellPath<'_> {
    /// The allowed contacts of segment `seg`.
    pub fn contacts(&self, seg: Segment) -> &ContactSet {
        match seg {
            Segment::Lift => &self.lift,
            Segment::Transfer => &self.transfer,
            Segment::Approach => &self.approach,
        }
    }

    /// The four active angles of planned joints `theta` (1-3).
    pub fn full(&self, theta: &[f64]) -> Vec<f64> {
        let t4 = self.keep_yaw.map_or(self.held, |y| y - theta[0]);
        vec![theta[0], theta[1], theta[2], t4]
    }
}

impl PathConstraint for CellPath<'_> {
    fn value(&self, seg: Segment, theta: &[f64], grad: Option<&mut [f64]>) -> f64 {
        let full = self.full(theta);
        let (g, dg) = self.checker.constraint_row(&full, self.contacts(seg));
        if let Some(out) = grad {
            for (k, o) in out.iter_mut().enumerate() {
                *o = dg[k];
            }
            if self.keep_yaw.is_some() {
                out[0] -= dg[3];
            }
        }
        g
    }

    fn describe(&self, seg: Segment, theta: &[f64]) -> String {
        let c = self
            .checker
            .clearance_with(&self.full(theta), self.contacts(seg));
        match &c.margin_pair {
            Some(w) => format!(
                "{} / {} at {:.4} m, {:.4} m required",
                w.body1, w.body2, w.distance, w.required
            ),
            None => "nothing checked".into(),
        }
    }
}
