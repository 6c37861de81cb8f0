//! Continuous refinement of the best grid point: Nelder-Mead over (alpha, beta) of
//! eq. (21) on the score (J_S or E_grid,S, see `search::Objective`), infeasible points counting as +infinity.

use super::search::{Candidate, Context};
use std::f64::consts::PI;

impl Context<'_> {
    /// Continuous refinement of (alpha, beta) from a grid point: Nelder-Mead on the score
    /// (infeasible points count as +infinity), at most `max_eval` evaluations.
    /// Stops early (with the best point so far) when `stopped()` says so.
    pub fn refine(
        &self,
        start: &Candidate,
        max_eval: usize,
        stopped: &dyn Fn() -> bool,
    ) -> (Candidate, usize) {
        let mut warm: Vec<Option<Vec<f64>>> = vec![None; self.boxes.len()];
        let evals = std::cell::Cell::new(0usize);
        let da = PI / (self.grid.elevations - 1) as f64;
        let db = 2.0 * PI / self.grid.azimuths as f64;
        let mut best = start.clone();
        let f = |x: [f64; 2], warm: &mut Vec<Option<Vec<f64>>>, best: &mut Candidate| -> f64 {
            evals.set(evals.get() + 1);
            let a = x[0].clamp(-PI / 2.0, PI / 2.0);
            let values = &mut vec![None; self.boxes.len()];
            let c = self.candidate(usize::MAX, usize::MAX, a, x[1], warm, None, values);
            let v = if c.feasible { c.score } else { f64::INFINITY };
            if c.feasible && c.score < best.score {
                *best = c;
            }
            v
        };
        let mut simplex = [
            [start.alpha, start.beta],
            [start.alpha + 0.5 * da, start.beta],
            [start.alpha, start.beta + 0.5 * db],
        ];
        let mut vals = [start.score, 0.0, 0.0];
        vals[1] = f(simplex[1], &mut warm, &mut best);
        vals[2] = f(simplex[2], &mut warm, &mut best);
        while evals.get() < max_eval && !stopped() {
            // order
            let mut idx = [0, 1, 2];
            idx.sort_by(|&a, &b| {
                vals[a]
                    .partial_cmp(&vals[b])
                    .unwrap_or(std::cmp::Ordering::Equal)
            });
            let (b, m, w) = (idx[0], idx[1], idx[2]);
            let size = (0..3)
                .map(|i| {
                    ((simplex[i][0] - simplex[b][0]).powi(2)
                        + (simplex[i][1] - simplex[b][1]).powi(2))
                    .sqrt()
                })
                .fold(0.0, f64::max);
            if size < 1e-4 {
                break;
            }
            let c = [
                0.5 * (simplex[b][0] + simplex[m][0]),
                0.5 * (simplex[b][1] + simplex[m][1]),
            ];
            let refl = [2.0 * c[0] - simplex[w][0], 2.0 * c[1] - simplex[w][1]];
            let fr = f(refl, &mut warm, &mut best);
            if fr < vals[b] {
                let exp = [
                    3.0 * c[0] - 2.0 * simplex[w][0],
                    3.0 * c[1] - 2.0 * simplex[w][1],
                ];
                let fe = f(exp, &mut warm, &mut best);
                if fe < fr {
                    simplex[w] = exp;
                    vals[w] = fe;
                } else {
                    simplex[w] = refl;
                    vals[w] = fr;
                }
            } else if fr < vals[m] {
                simplex[w] = refl;
                vals[w] = fr;
            } else {
                let con = [0.5 * (c[0] + simplex[w][0]), 0.5 * (c[1] + simplex[w][1])];
                let fc = f(con, &mut warm, &mut best);
                if fc < vals[w] {
                    simplex[w] = con;
                    vals[w] = fc;
                } else {
                    // shrink towards the best
                    for i in [m, w] {
                        simplex[i] = [
                            0.5 * (simplex[i][0] + simplex[b][0]),
                            0.5 * (simplex[i][1] + simplex[b][1]),
                        ];
                        vals[i] = f(simplex[i], &mut warm, &mut best);
                    }
                }
            }
        }
        (best, evals.get())
    }
}
