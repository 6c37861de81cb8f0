//! The clearance constraint of the paper's point-to-point task (issue 11, "Planning with
//! a clearance constraint"), stated as what it is. Only the palletizing moves'
//! planner (`energy_optimal::direct::solve_moves`) takes a path constraint; the
//! point-to-point J and grid-energy solves do not. So a point-to-point comparison with a
//! `[cell]` verifies, for each optimum, that the clearance rule (`cell::contacts`; with
//! no moves no contact is allowed: every pair keeps the safety distance) holds at every
//! output sample of the plan and its settle. Where it holds, the unconstrained optimum is
//! feasible for the constrained problem and so is its optimum: the constraint is
//! inactive, and the indirect method (which has no path constraint) certifies the J
//! optimum. Where it does not, the plan is not the clearance-feasible optimum: the run
//! says so and exits 1 (a bound violated).

use crate::experiments::clearance::TrajectoryChecks;
use serde::Serialize;

/// The optima whose clearance constraint is checked.
pub const OPTIMA: [&str; 2] = ["energy_optimal", "grid_optimal"];

/// One optimum's clearance constraint.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ConstraintStatus {
    pub trajectory: String,
    /// Least `distance - required` over the samples and pairs, m (>= 0: the rule holds).
    pub min_margin_m: f64,
    /// Its time, s, and pair (robot link, obstacle or link).
    pub time_s: f64,
    pub pair: [String; 2],
    /// The rule holds at every sample: the constraint is inactive at the optimum.
    pub inactive: bool,
}

/// The status of each optimum among `checks` (point-to-point task with a `[cell]`);
/// empty when the checks carry no clearance.
pub fn status(checks: &[TrajectoryChecks]) -> Vec<ConstraintStatus> {
    let mut out = Vec::new();
    for c in checks
        .iter()
        .filter(|c| OPTIMA.contains(&c.trajectory.as_str()))
    {
        let Some(cl) = &c.clearance else { continue };
        let margin = (c.margins.iter().copied())
            .filter(|m| !m.is_nan())
            .fold(f64::INFINITY, f64::min);
        if !margin.is_finite() {
            continue;
        }
        // the pair of the first violation, else the closest pair
        let (time_s, pair) = match &cl.first_below_safety {
            Some(e) => (e.time_s, e.pair.clone()),
            None => (cl.minimum.time_s, cl.minimum.pair.clone()),
        };
        out.push(ConstraintStatus {
            trajectory: c.trajectory.clone(),
            min_margin_m: margin,
            time_s,
            pair,
            inactive: margin >= 0.0 && cl.first_below_safety.is_none(),
        });
    }
    out
}

/// The printed lines.
pub fn report(s: &mut String, status: &[ConstraintStatus]) {
    use std::fmt::Write as _;
    if status.is_empty() {
        return;
    }
    let _ = writeln!(
        s,
        "clearance constraint (point-to-point: the planner takes none; each optimum is checked at every output sample, no contact allowed):"
    );
    for c in status {
        if c.inactive {
            let _ = writeln!(
                s,
                "  {}: inactive, least margin {:.4} m above the safety distance ({} / {} at t = {:.3} s): the unconstrained optimum is the clearance-constrained one{}",
                c.trajectory,
                c.min_margin_m,
                c.pair[0],
                c.pair[1],
                c.time_s,
                if c.trajectory == OPTIMA[0] {
                    ", and the indirect method's check certifies it"
                } else {
                    ""
                }
            );
        } else {
            let _ = writeln!(
                s,
                "  {}: VIOLATED, first at t = {:.3} s ({} / {}), least margin {:.4} m: this plan is not the clearance-feasible optimum (exit 1); plan the task with [task] lift and approach, whose planner takes the constraint",
                c.trajectory, c.time_s, c.pair[0], c.pair[1], c.min_margin_m
            );
        }
    }
}
