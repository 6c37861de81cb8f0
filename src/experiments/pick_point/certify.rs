//! The certification of the search's optimum. The grid stage plans every task of the J
//! objective without the link speed rows, so its J_S is a lower bound of the
//! speed-limited J_S (a constraint cannot lower a minimum). Certification re-evaluates
//! candidates, cold, with every limit (the speed rows activated lazily per task,
//! `Context::solve_j`) and, with a `[cell]`, checks their tasks' clearance
//! (`super::clearance`, on the same re-planned tasks).
//!
//! Modes: lazy ([`Mode::Lazy`]) takes the feasible candidates in ascending score (the
//! grid stage's, ties in grid order; a pruned candidate, `super::prune`, comes in with its
//! partial score, a lower bound too, and is evaluated in full when reached) and stops when the next one's score is at least the
//! best certified score times `1 +` [`BOUND_MARGIN`]: every candidate left has a bound
//! above it, so none can beat it. (The margin covers the solver: a bound is a warm-started
//! local optimum, and with active torque limits a cold re-plan of the same tasks was
//! measured up to 0.15 % below it.) They are `not checked: J_S above the certified optimum` and keep their grid
//! values (bounds). [`Mode::All`] certifies every feasible candidate. A candidate that
//! fails becomes infeasible with the reason (the limit, or the box and the link).
//!
//! A stop (Ctrl-C) inside a candidate's re-plan drops that re-plan: the candidate keeps
//! its grid values and is `not checked: interrupted`, like every candidate after it.
//!
//! With the grid objective the tasks already carry their speed limits, so only the
//! clearance is checked; without a `[cell]` there is then nothing to certify.

use super::clearance::{ABOVE_OPTIMUM, CHECKED, INFEASIBLE, Mode, STOPPED, SearchCell};
use super::moves;
use super::search::{Candidate, Context, Objective};
use crate::experiments::Progress;
use rayon::prelude::*;
use serde::Serialize;

/// Relative margin of the lazy mode's stopping test (module doc): 0.5 %, about three
/// times the largest warm-cold difference of a candidate's J_S measured with active
/// torque limits (0.15 %, tests/pick_point.rs at 2 m/s).
pub const BOUND_MARGIN: f64 = 5e-3;

/// What the certification did.
#[derive(Debug, Clone, Serialize)]
pub struct Certification {
    pub mode: Mode,
    /// The J objective's tasks were re-planned with the link speed limits.
    pub speed_limits: bool,
    /// The palletizing moves the tasks were re-planned with: lift and approach, m.
    pub moves: Option<[f64; 2]>,
    /// With a `[cell]`: the safety distance and the place zone, m.
    pub safety_distance_m: Option<f64>,
    pub place_zone_m: Option<f64>,
    /// With `[search] conveyor`: its belt's length and width, m.
    pub conveyor_m: Option<[f64; 2]>,
    /// Candidates certified, and of them failed.
    pub checked: usize,
    pub failed: usize,
    /// Of the failures, those that failed on a limit, and those the solver found no plan
    /// for without naming a limit or a pair (no convergence, a solver failure); the rest
    /// failed on the clearance (the conveyor's fit included).
    pub failed_limits: usize,
    pub failed_solver: usize,
    /// The checked candidates' tasks (with moves, those after a candidate's first
    /// failure are skipped, `moves::evaluate`) and the certification's wall time, s.
    pub tasks: usize,
    pub wall_s: f64,
    /// The refined optimum's failure, when it failed (the grid optimum is used instead).
    pub refined_failure: Option<String>,
}

/// Whether `ctx` re-plans the tasks: with palletizing moves, or the J objective's with
/// speed limits.
pub fn replans(ctx: &Context) -> bool {
    ctx.moves.is_some() || (matches!(ctx.objective, Objective::J) && ctx.speed_limits.is_some())
}

/// Certify one candidate with `ctx` (speed limits, moves) and `cell`, recording the
/// result in it. With moves the tasks are re-planned with them and checked against the
/// cell's rule of the moves (`super::moves`); without, re-planned as one transfer each
/// and checked with the place zone (`super::clearance`).
pub fn apply(ctx: &Context, cell: Option<&SearchCell>, c: &mut Candidate) {
    if let Some(m) = &ctx.moves {
        let result = moves::evaluate(ctx, m, cell, c.point);
        *c = Candidate::of(c.e, c.f, c.alpha, c.beta, c.point, result);
        c.clearance = CHECKED.to_string();
        return;
    }
    // a pruned candidate (`super::prune`) has no grid values to keep: evaluate it
    let pruned = c.category == Some(super::infeasible::Category::Pruned);
    if replans(ctx) || pruned {
        let mut warm = vec![None; ctx.boxes.len()];
        let result = ctx.evaluate(c.point, &mut warm);
        *c = Candidate::of(c.e, c.f, c.alpha, c.beta, c.point, result);
    }
    if let Some(cell) = cell.filter(|_| c.feasible) {
        cell.apply(ctx, c);
    }
    c.clearance = CHECKED.to_string();
}

/// Certify the optimum of `cands` (see the module doc). None when there is nothing to
/// certify (grid objective without a cell).
pub fn certify(
    ctx: &Context,
    cell: Option<&SearchCell>,
    cands: &mut [Candidate],
    mode: Mode,
    progress: &dyn Progress,
) -> Option<Certification> {
    if !replans(ctx) && cell.is_none() {
        return None;
    }
    let t0 = std::time::Instant::now();
    // feasible candidates, and pruned ones: their score is a lower bound too
    let candidate =
        |c: &Candidate| c.feasible || c.category == Some(super::infeasible::Category::Pruned);
    let mut order: Vec<usize> = (0..cands.len()).filter(|&i| candidate(&cands[i])).collect();
    order.sort_by(|&a, &b| {
        let (x, y) = (&cands[a], &cands[b]);
        x.score
            .total_cmp(&y.score)
            .then((x.e, x.f).cmp(&(y.e, y.f)))
    });
    for c in cands.iter_mut() {
        c.clearance = if candidate(c) { STOPPED } else { INFEASIBLE }.to_string();
    }
    let mut checked = 0;
    match mode {
        Mode::Lazy => {
            let mut best = f64::INFINITY;
            for &i in &order {
                if cands[i].score >= best * (1.0 + BOUND_MARGIN) {
                    cands[i].clearance = ABOVE_OPTIMUM.to_string();
                    continue;
                }
                if progress.stopped() {
                    break;
                }
                let before = cands[i].clone();
                apply(ctx, cell, &mut cands[i]);
                if progress.stopped() {
                    // stopped inside: the re-plan is incomplete, the grid values stand
                    cands[i] = before;
                    break;
                }
                checked += 1;
                if cands[i].feasible {
                    best = best.min(cands[i].score);
                }
            }
        }
        Mode::All => {
            let done: Vec<Candidate> = (order.par_iter())
                .map(|&i| {
                    let mut c = cands[i].clone();
                    if !progress.stopped() {
                        apply(ctx, cell, &mut c);
                        if progress.stopped() {
                            // stopped inside: the grid values stand, not checked
                            c = cands[i].clone();
                        }
                    }
                    c
                })
                .collect();
            for (&i, c) in order.iter().zip(done) {
                checked += usize::from(c.clearance == CHECKED);
                cands[i] = c;
            }
        }
    }
    let failed: Vec<&Candidate> = (order.iter())
        .map(|&i| &cands[i])
        .filter(|c| c.clearance == CHECKED && !c.feasible)
        .collect();
    use super::infeasible::Category;
    let count = |f: &dyn Fn(Category) -> bool| {
        (failed.iter())
            .filter(|c| c.category.is_some_and(f))
            .count()
    };
    let failed_solver = count(&|k| matches!(k, Category::NoConvergence | Category::SolverFailure));
    let failed_limits = count(&|k| {
        !matches!(
            k,
            Category::NoConvergence
                | Category::SolverFailure
                | Category::Clearance
                | Category::Conveyor
        )
    });
    Some(Certification {
        mode,
        speed_limits: replans(ctx),
        moves: ctx.moves.as_ref().map(|m| [m.lift, m.approach]),
        safety_distance_m: cell.map(|c| c.safety_distance),
        place_zone_m: cell.map(|c| c.place_zone),
        conveyor_m: cell.and_then(|c| c.conveyor),
        checked,
        failed: failed.len(),
        failed_limits,
        failed_solver,
        tasks: checked * ctx.boxes.len(),
        wall_s: t0.elapsed().as_secs_f64(),
        refined_failure: None,
    })
}
