//! Pruning of the grid stage (`[search] prune = true`). A candidate's score is a sum
//! over the stack of task values that cannot be negative (J; the grid energy under the
//! brake-resistor policy, whose grid power is never negative), so once the sum over
//! some of its boxes exceeds the score of a known feasible candidate, the candidate
//! cannot be the optimum and its remaining boxes are not planned.
//!
//! - The known score ([`Prune::bound`]) is the best of a coarse pass over every
//!   [`COARSE_STEP`]-th row and column of the grid, followed by a descent on the full
//!   grid from its best ([`coarse`]). `super::run` runs it before the rows, the same in
//!   every shard, so which candidates are pruned does not depend on the thread count or
//!   the shard.
//! - A candidate is pruned when its partial sum exceeds the bound by more than
//!   [`super::search::PRUNE_MARGIN`] (relative): the bound's candidate, re-planned in its
//!   row from other warm starts, can come out slightly above its value here, and must
//!   never be pruned.
//! - The boxes are planned in descending order of their value where last planned in the
//!   row (unknown ones first, in the bound's order), so the partial sums of poor
//!   candidates rise above the bound early. The sums are still taken in box order.
//! - A pruned candidate is reported as `pruned`
//!   ([`super::infeasible::Infeasible::Pruned`]) with its partial sum as its score: a
//!   lower bound, which the lazy certification takes like any other bound. Its
//!   feasibility is unknown (the boxes left might have failed).

use super::infeasible::Category;

use super::search::{Candidate, Context, Evaluated, Objective, Prune};
use crate::drives::Regeneration;
use crate::experiments::Progress;
use rayon::prelude::*;

/// The coarse pass takes the rows `e` and columns `f` that are multiples of this.
pub const COARSE_STEP: usize = 5;

/// Whether `ctx`'s objective is a sum of task values that cannot be negative (J, or the
/// grid energy under the brake resistor); with regeneration a task can return more than
/// it draws, and a partial sum bounds nothing.
pub fn prunable(ctx: &Context) -> bool {
    match ctx.objective {
        Objective::J => true,
        Objective::GridEnergy(_) => ctx.grid_model.policy == Regeneration::BrakeResistor,
    }
}

/// A grid candidate evaluated to the end: its indices, score, task values (box order)
/// and coefficients (warm starts of its neighbours).
struct Known {
    e: usize,
    f: usize,
    score: f64,
    tasks: Vec<f64>,
    warm: Vec<Option<Vec<f64>>>,
}

/// The bound: the coarse pass (every [`COARSE_STEP`]-th row and column, each coarse row
/// from a cold start, in parallel), then a descent on the full grid ([`descend`]) from
/// each of its [`DESCENTS`] best; the bound is the best end. None when stopped or when no coarse
/// candidate is feasible (the rows are then searched without pruning).
pub fn coarse(ctx: &Context, progress: &dyn Progress) -> Option<Prune> {
    let rows: Vec<usize> = (0..ctx.grid.elevations)
        .filter(|e| e % COARSE_STEP == 0)
        .collect();
    // per coarse row: every coarse candidate (None: infeasible)
    let results: Vec<Vec<Option<Known>>> = rows
        .par_iter()
        .map(|&e| {
            let mut warm = vec![None; ctx.boxes.len()];
            let mut out = Vec::new();
            for f in (0..ctx.grid.columns(e)).filter(|f| f % COARSE_STEP == 0) {
                if progress.stopped() {
                    break;
                }
                out.push(known(ctx, e, f, &mut warm));
                if out.last().is_some_and(Option::is_none) {
                    // as in a row: a failed candidate leaves no warm start behind
                    warm.iter_mut().for_each(|w| *w = None);
                }
            }
            out
        })
        .collect();
    if progress.stopped() {
        return None;
    }
    let coarse = results.iter().map(Vec::len).sum();
    let feasible = results.iter().flatten().flatten().count();
    // the best in row-major order (ties: the first)
    // the DESCENTS best coarse candidates (score, then row-major order), each descended
    let mut starts: Vec<Known> = results.into_iter().flatten().flatten().collect();
    starts.sort_by(|a, b| {
        a.score
            .total_cmp(&b.score)
            .then((a.e, a.f).cmp(&(b.e, b.f)))
    });
    starts.truncate(DESCENTS);
    let mut steps = 0;
    let mut best: Option<Known> = None;
    for start in starts {
        let (end, n) = descend(ctx, start, progress);
        steps += n;
        if best.as_ref().is_none_or(|b| end.score < b.score) {
            best = Some(end);
        }
    }
    let best = best?;
    if progress.stopped() {
        return None;
    }
    let mut order: Vec<usize> = (0..ctx.boxes.len()).collect();
    order.sort_by(|&a, &b| best.tasks[b].total_cmp(&best.tasks[a]).then(a.cmp(&b)));
    Some(Prune {
        bound: best.score,
        order,
        coarse,
        coarse_feasible: feasible,
        descent_steps: steps,
        at: [best.e, best.f],
    })
}

/// Most steps of each descent.
pub const DESCENT_STEPS: usize = 50;

/// Descents, from the best coarse candidates.
pub const DESCENTS: usize = 1;

/// From `start`, to the best of its grid neighbours while one is better (each
/// warm-started from the current point), at most [`DESCENT_STEPS`] steps: the end and
/// the steps taken.
fn descend(ctx: &Context, start: Known, progress: &dyn Progress) -> (Known, usize) {
    let mut best = start;
    let mut steps = 0;
    while steps < DESCENT_STEPS && !progress.stopped() {
        let around = neighbours(ctx, best.e, best.f);
        let next = around
            .par_iter()
            .filter_map(|&(e, f)| known(ctx, e, f, &mut best.warm.clone()))
            .reduce_with(|a, b| {
                let key = |k: &Known| (k.score, k.e, k.f);
                if key(&b).partial_cmp(&key(&a)) == Some(std::cmp::Ordering::Less) {
                    b
                } else {
                    a
                }
            });
        match next {
            Some(n) if n.score < best.score => best = n,
            _ => break,
        }
        steps += 1;
    }
    (best, steps)
}

/// Candidate (e, f) evaluated from `warm` (updated), None when infeasible.
fn known(ctx: &Context, e: usize, f: usize, warm: &mut [Option<Vec<f64>>]) -> Option<Known> {
    let point = ctx
        .grid
        .point(ctx.stack.center, ctx.grid.alpha(e), ctx.grid.beta(f));
    match ctx.evaluate_tasks(point, warm, None, &mut vec![None; ctx.boxes.len()]) {
        Ok(Evaluated::Full { values, tasks }) => Some(Known {
            e,
            f,
            score: values.score,
            tasks,
            warm: warm.to_vec(),
        }),
        _ => None,
    }
}

/// The grid neighbours of (e, f): the 8 around it, azimuths wrapping; a pole's are
/// every column of the next row.
fn neighbours(ctx: &Context, e: usize, f: usize) -> Vec<(usize, usize)> {
    let g = &ctx.grid;
    let mut out = Vec::new();
    for de in [-1i64, 0, 1] {
        let r = e as i64 + de;
        if r < 0 || r >= g.elevations as i64 {
            continue;
        }
        let r = r as usize;
        let cols = g.columns(r);
        if g.columns(e) == 1 && r != e {
            out.extend((0..cols).map(|c| (r, c)));
            continue;
        }
        if cols == 1 {
            if r != e {
                out.push((r, 0));
            }
            continue;
        }
        for df in [-1i64, 0, 1] {
            let c = (f as i64 + df).rem_euclid(cols as i64) as usize;
            if (r, c) != (e, f) && !out.contains(&(r, c)) {
                out.push((r, c));
            }
        }
    }
    out
}

/// Task solves of the grid stage behind `cands`: every box of a feasible candidate, and
/// the boxes a pruned one planned (from its reason, so merged shards count too). The
/// failing solve of an infeasible candidate is not counted.
pub fn solves(cands: &[Candidate], boxes: usize) -> usize {
    cands
        .iter()
        .map(|c| match c.category {
            _ if c.feasible => boxes,
            Some(Category::Pruned) => planned(&c.reason).unwrap_or(0),
            _ => 0,
        })
        .sum()
}

/// The boxes planned by a pruned candidate, from its reason ("... over N of M boxes").
fn planned(reason: &str) -> Option<usize> {
    let after = reason.split(" over ").nth(1)?;
    after.split(' ').next()?.parse().ok()
}
