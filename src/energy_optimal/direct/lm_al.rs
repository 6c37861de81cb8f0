//! Levenberg-Marquardt over an augmented Lagrangian, for a problem whose objective is a
//! sum of squares `f(x) = |r(x)|^2` ([`LeastSquares`]), with the equalities and
//! inequalities of [`Nlp`] (the first [`Nlp::equalities`] rows are `h_e = 0`, the rest
//! `g_i <= 0`). The augmented Lagrangian of `nlp` (PHR),
//!
//! ```text
//! L_A(x; mu, rho) = |r(x)|^2 + sum_e (rho / 2) (h_e + mu_e / rho)^2 + sum_i (rho / 2) max(0, g_i + mu_i / rho)^2 - const
//! ```
//!
//! is itself a sum of squares: the rows `r`, `sqrt(rho / 2) (h_e + mu_e / rho)` and
//! `sqrt(rho / 2) max(0, g_i + mu_i / rho)`. The inner solver minimises it by
//! Levenberg-Marquardt (the Gauss-Newton matrix `A^T A` with Marquardt's diagonal
//! scaling, `lambda` times 0.3 on an accepted step and times 10 on a rejected one, a step
//! accepted when the sum does not grow); the rows of the constraints' Jacobian come from
//! [`Nlp::add_constraint_gradients`] with unit weights, for the active rows only. Trial
//! points are projected on the boxes [`LmAlOptions::bounds`] (so that e.g. a normalised
//! time never leaves [0, 1], where the problem is not defined). The outer loop is that of
//! `nlp`: `mu_e <- mu_e + rho h_e`, `mu_i <- max(0, mu_i + rho g_i)`, `rho <- 10 rho` when
//! the largest violation did not fall below a quarter of the previous one.
//!
//! Converged: an inner solve ended with the largest gradient component of `L_A`
//! (`2 A^T r_A`) at most [`LmAlOptions::gradient_tolerance`] and the largest violation
//! (`|h_e|`, `max(0, g_i)`) at most [`LmAlOptions::constraint_tolerance`]. Otherwise an
//! [`NlpFailure`] with the last iterate's gradient and violation (never an optimum).
//! [`crate::interrupt`] is polled once per iteration.
//!
//! Gauss-Newton leaves out the curvature `sum (mu + rho h) grad^2 h` of the constraint
//! rows, so near a solution with large multipliers the inner convergence is linear,
//! not quadratic; measured on the palletizing moves it takes tens of iterations in all
//! (the report of issue 11).

use super::nlp::{Nlp, NlpFailure, NlpSolution};
use nalgebra::{DMatrix, DVector};

/// How far the penalty may grow over its initial value before the solve gives up.
const MAX_PENALTY_GROWTH: f64 = 1e8;

/// The nearly undamped step tried after a rejected one.
const GN_DAMPING: f64 = 1e-9;

/// A problem whose objective is `|r(x)|^2`.
pub(crate) trait LeastSquares: Nlp {
    /// Rows of `r`.
    fn rows(&self) -> usize;
    /// `r(x)` into `r`; its Jacobian (rows x n) into `jac` when given.
    fn residuals(&mut self, x: &[f64], r: &mut [f64], jac: Option<&mut DMatrix<f64>>);
    /// `h += sum_i w_i grad^2 g_i(x)` for the constraints whose curvature the problem
    /// gives (the default: none, plain Gauss-Newton).
    fn add_constraint_hessian(&mut self, _x: &[f64], _w: &[f64], _h: &mut DMatrix<f64>) {}
}

/// Options of [`minimise_lm`].
#[derive(Debug, Clone)]
pub(crate) struct LmAlOptions {
    /// Largest accepted gradient component of `L_A` (objective units per variable unit).
    pub gradient_tolerance: f64,
    /// Largest accepted violation.
    pub constraint_tolerance: f64,
    /// Levenberg-Marquardt iterations per round.
    pub max_inner: usize,
    /// Augmented-Lagrangian rounds.
    pub max_outer: usize,
    /// Initial penalty weight.
    pub rho0: f64,
    /// Initial damping (relative to the diagonal of `A^T A`).
    pub lambda0: f64,
    /// `(variable, lower, upper)`: trial points are projected on these boxes.
    pub bounds: Vec<(usize, f64, f64)>,
}

/// The augmented sum of squares at one point.
struct Point {
    x: Vec<f64>,
    /// All rows: the objective's, then one per constraint.
    r: DVector<f64>,
    /// Jacobian (empty when not asked for).
    jac: DMatrix<f64>,
    /// The constraints.
    g: Vec<f64>,
    cost: f64,
}

/// The rows of `L_A` at `x` (with the Jacobian when `with_jac`).
fn evaluate(p: &mut dyn LeastSquares, x: &[f64], mu: &[f64], rho: f64, with_jac: bool) -> Point {
    let (n, m, k) = (p.n(), p.m(), p.rows());
    let meq = p.equalities();
    let mut r = DVector::zeros(k + m);
    let mut jac = if with_jac {
        DMatrix::zeros(k + m, n)
    } else {
        DMatrix::zeros(0, 0)
    };
    {
        let mut r0 = vec![0.0; k];
        if with_jac {
            let mut j0 = DMatrix::zeros(k, n);
            p.residuals(x, &mut r0, Some(&mut j0));
            jac.view_mut((0, 0), (k, n)).copy_from(&j0);
        } else {
            p.residuals(x, &mut r0, None);
        }
        r.rows_mut(0, k).copy_from_slice(&r0);
    }
    let mut g = vec![0.0; m];
    p.constraints(x, &mut g);
    let sq = (0.5 * rho).sqrt();
    let mut w = vec![0.0; m];
    let mut row = vec![0.0; n];
    for i in 0..m {
        let shifted = g[i] + mu[i] / rho;
        let s = if i < meq { shifted } else { shifted.max(0.0) };
        r[k + i] = sq * s;
        if with_jac && (i < meq || s > 0.0) {
            w[i] = 1.0;
            row.iter_mut().for_each(|v| *v = 0.0);
            p.add_constraint_gradients(x, &w, &mut row);
            w[i] = 0.0;
            for j in 0..n {
                jac[(k + i, j)] = sq * row[j];
            }
        }
    }
    let cost = r.norm_squared();
    Point {
        x: x.to_vec(),
        r,
        jac,
        g,
        cost,
    }
}

fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |a, x| a.max(x.abs()))
}

/// Largest violation: `|h_e|` of the first `meq`, `max(0, g_i)` of the rest.
fn violation(g: &[f64], meq: usize) -> f64 {
    let eq = g[..meq].iter().fold(0.0f64, |a, x| a.max(x.abs()));
    g[meq..].iter().fold(eq, |a, x| a.max(*x))
}

/// How an inner solve ended.
struct Inner {
    iterations: usize,
    converged: bool,
    gradient: f64,
    not_finite: bool,
}

/// Levenberg-Marquardt on `L_A(.; mu, rho)` from `pt` (updated in place).
fn inner(
    p: &mut dyn LeastSquares,
    pt: &mut Point,
    mu: &[f64],
    rho: f64,
    lambda: &mut f64,
    opt: &LmAlOptions,
) -> Inner {
    let n = pt.x.len();
    let mut it = 0;
    let done = |it, converged, gradient, not_finite| Inner {
        iterations: it,
        converged,
        gradient,
        not_finite,
    };
    loop {
        if !pt.cost.is_finite() || pt.jac.iter().any(|v| !v.is_finite()) {
            return done(it, false, f64::NAN, true);
        }
        let grad = pt.jac.transpose() * &pt.r;
        let gn = 2.0 * inf_norm(grad.as_slice());
        if gn <= opt.gradient_tolerance {
            return done(it, true, gn, false);
        }
        if it >= opt.max_inner || crate::interrupt::requested() {
            return done(it, false, gn, false);
        }
        it += 1;
        let mut jtj = pt.jac.transpose() * &pt.jac;
        // the constraint rows' own curvature, sum_i r_i grad^2 r_i = sum_i w_i grad^2 g_i
        // with w_i = (rho / 2) (g_i + mu_i / rho) on the active rows
        let k = p.rows();
        let w: Vec<f64> = (0..pt.g.len())
            .map(|i| pt.r[k + i] * (0.5 * rho).sqrt())
            .collect();
        let diag: Vec<f64> = (0..n).map(|d| jtj[(d, d)]).collect();
        p.add_constraint_hessian(&pt.x, &w, &mut jtj);
        let mut accepted = false;
        // the damping to try: the current one, then nearly Gauss-Newton (on stiff problems
        // the damped steps between the gradient and Gauss-Newton can all fail while the
        // Gauss-Newton step succeeds: measured on the palletizing moves), then larger ones
        let current = *lambda;
        let tries = std::iter::once(current)
            .chain((current > GN_DAMPING).then_some(GN_DAMPING))
            .chain((1..16).map(|k| current * 10f64.powi(k)));
        for lam in tries {
            let mut a = jtj.clone();
            for d in 0..n {
                a[(d, d)] += lam * (diag[d] + 1e-12 * (1.0 + diag[d]));
            }
            let Some(ch) = a.cholesky() else {
                continue;
            };
            let step = ch.solve(&(-&grad));
            let mut x: Vec<f64> = (0..n).map(|i| pt.x[i] + step[i]).collect();
            for &(i, lo, hi) in &opt.bounds {
                x[i] = x[i].clamp(lo, hi);
            }
            let trial = evaluate(p, &x, mu, rho, false);
            if trial.cost.is_finite() && trial.cost <= pt.cost {
                *pt = evaluate(p, &x, mu, rho, true);
                *lambda = (lam * 0.3).max(1e-15);
                accepted = true;
                break;
            }
            *lambda = lam;
        }
        if !accepted {
            // no damping lowers the sum: at its resolution
            return done(it, gn <= opt.gradient_tolerance, gn, false);
        }
    }
}

/// Minimise `p` from `x0` (module doc).
pub(crate) fn minimise_lm(
    p: &mut dyn LeastSquares,
    x0: &[f64],
    opt: &LmAlOptions,
) -> Result<NlpSolution, NlpFailure> {
    let m = p.m();
    let meq = p.equalities().min(m);
    let mut mu = vec![0.0; m];
    let mut rho = opt.rho0;
    let mut x = x0.to_vec();
    for &(i, lo, hi) in &opt.bounds {
        x[i] = x[i].clamp(lo, hi);
    }
    let mut pt = evaluate(p, &x, &mu, rho, true);
    let mut lambda = opt.lambda0;
    let mut iterations = 0;
    let mut last_violation = f64::INFINITY;
    let fail =
        |iterations, gradient, violation, not_finite, interrupted, last: &[f64]| NlpFailure {
            iterations,
            gradient,
            violation,
            not_finite,
            interrupted,
            last: last.to_vec(),
        };
    let mut gradient = f64::NAN;
    for _round in 0..opt.max_outer {
        let r = inner(p, &mut pt, &mu, rho, &mut lambda, opt);
        iterations += r.iterations;
        gradient = r.gradient;
        if crate::interrupt::requested() {
            return Err(fail(iterations, f64::NAN, f64::NAN, false, true, &pt.x));
        }
        if r.not_finite {
            return Err(fail(iterations, f64::NAN, f64::NAN, true, false, &pt.x));
        }
        let viol = violation(&pt.g, meq);
        if r.converged && viol <= opt.constraint_tolerance {
            let k = p.rows();
            let f = pt.r.rows(0, k).norm_squared();
            return Ok(NlpSolution {
                x: pt.x,
                f,
                iterations,
                gradient: r.gradient,
                violation: viol,
                multipliers: mu,
            });
        }
        for i in 0..m {
            let next = mu[i] + rho * pt.g[i];
            mu[i] = if i < meq { next } else { next.max(0.0) };
        }
        if viol > 0.25 * last_violation {
            rho *= 10.0;
        }
        if rho > MAX_PENALTY_GROWTH * opt.rho0 {
            // the violation has not fallen through 8 tenfold increases: a stationary
            // point of the violation (or an infeasible problem), not an optimum
            break;
        }
        last_violation = viol;
        pt = evaluate(p, &pt.x, &mu, rho, true);
        // the new multipliers change the problem: allow larger steps again
        lambda = lambda.max(opt.lambda0);
    }
    let viol = violation(&pt.g, meq);
    if pt.jac.nrows() > 0 {
        gradient = 2.0 * inf_norm((pt.jac.transpose() * &pt.r).as_slice());
    }
    Err(fail(iterations, gradient, viol, false, false, &pt.x))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Residuals and constraints as closures: `r(x)` with its Jacobian, `g(x)`, and
    /// `out += sum w_i grad g_i`.
    struct Closures<R, G, D> {
        n: usize,
        k: usize,
        m: usize,
        meq: usize,
        r: R,
        g: G,
        dg: D,
    }

    impl<R, G, D> Nlp for Closures<R, G, D>
    where
        R: FnMut(&[f64], &mut [f64], Option<&mut DMatrix<f64>>),
        G: FnMut(&[f64], &mut [f64]),
        D: FnMut(&[f64], &[f64], &mut [f64]),
    {
        fn n(&self) -> usize {
            self.n
        }
        fn m(&self) -> usize {
            self.m
        }
        fn equalities(&self) -> usize {
            self.meq
        }
        fn objective(&mut self, x: &[f64], grad: &mut [f64]) -> f64 {
            let mut r = vec![0.0; self.k];
            let mut j = DMatrix::zeros(self.k, self.n);
            (self.r)(x, &mut r, Some(&mut j));
            let g = j.transpose() * DVector::from_column_slice(&r);
            for i in 0..self.n {
                grad[i] = 2.0 * g[i];
            }
            r.iter().map(|v| v * v).sum()
        }
        fn constraints(&mut self, x: &[f64], g: &mut [f64]) {
            (self.g)(x, g)
        }
        fn add_constraint_gradients(&mut self, x: &[f64], w: &[f64], out: &mut [f64]) {
            (self.dg)(x, w, out)
        }
    }

    impl<R, G, D> LeastSquares for Closures<R, G, D>
    where
        R: FnMut(&[f64], &mut [f64], Option<&mut DMatrix<f64>>),
        G: FnMut(&[f64], &mut [f64]),
        D: FnMut(&[f64], &[f64], &mut [f64]),
    {
        fn rows(&self) -> usize {
            self.k
        }
        fn residuals(&mut self, x: &[f64], r: &mut [f64], jac: Option<&mut DMatrix<f64>>) {
            (self.r)(x, r, jac)
        }
    }

    fn options() -> LmAlOptions {
        LmAlOptions {
            gradient_tolerance: 1e-10,
            constraint_tolerance: 1e-10,
            max_inner: 200,
            max_outer: 40,
            rho0: 10.0,
            lambda0: 1e-3,
            bounds: vec![],
        }
    }

    /// `r = (x - 2, y - 1)`.
    fn shifted(x: &[f64], r: &mut [f64], jac: Option<&mut DMatrix<f64>>) {
        r[0] = x[0] - 2.0;
        r[1] = x[1] - 1.0;
        if let Some(j) = jac {
            j.fill(0.0);
            j[(0, 0)] = 1.0;
            j[(1, 1)] = 1.0;
        }
    }

    /// `min (x-2)^2 + (y-1)^2` s.t. `x + y <= 2`, `x^2 <= y`: both active at (1, 1),
    /// f = 1, multipliers 2/3 and 2/3 (KKT: -2 + mu1 + 2 mu2 = 0, mu1 - mu2 = 0); the
    /// same problem as `nlp`'s test, solved by the other inner method.
    #[test]
    fn two_active_inequalities() {
        let mut p = Closures {
            n: 2,
            k: 2,
            m: 2,
            meq: 0,
            r: shifted,
            g: |x: &[f64], g: &mut [f64]| {
                g[0] = x[0] + x[1] - 2.0;
                g[1] = x[0] * x[0] - x[1];
            },
            dg: |x: &[f64], w: &[f64], out: &mut [f64]| {
                out[0] += w[0] + w[1] * 2.0 * x[0];
                out[1] += w[0] - w[1];
            },
        };
        let s = minimise_lm(&mut p, &[0.0, 0.0], &options()).unwrap();
        assert!(
            (s.x[0] - 1.0).abs() < 1e-7 && (s.x[1] - 1.0).abs() < 1e-7,
            "{:?}",
            s.x
        );
        assert!((s.f - 1.0).abs() < 1e-7);
        for m in &s.multipliers {
            assert!((m - 2.0 / 3.0).abs() < 1e-5, "{:?}", s.multipliers);
        }
    }

    /// `min (x-2)^2 + (y-1)^2` s.t. `x^2 + y^2 = 1/2` (equality) from outside the
    /// circle: the optimum is the circle's point towards c = (2, 1),
    /// `p = c sqrt(1/2) / sqrt(5)`, with multiplier `mu = sqrt(5) / sqrt(1/2) - 1`
    /// (`2 (p - c) + 2 mu p = 0`). Plain Gauss-Newton here (no constraint curvature given):
    /// the gradient stalls near 3e-7 once the penalty has grown, so the tolerance is 1e-6
    /// (x then within about 1e-6 / 2, the objective's curvature).
    #[test]
    fn nonlinear_equality() {
        let mut p = Closures {
            n: 2,
            k: 2,
            m: 1,
            meq: 1,
            r: shifted,
            g: |x: &[f64], g: &mut [f64]| g[0] = x[0] * x[0] + x[1] * x[1] - 0.5,
            dg: |x: &[f64], w: &[f64], out: &mut [f64]| {
                out[0] += w[0] * 2.0 * x[0];
                out[1] += w[0] * 2.0 * x[1];
            },
        };
        let opt = LmAlOptions {
            gradient_tolerance: 1e-6,
            ..options()
        };
        let s = minimise_lm(&mut p, &[3.0, -1.0], &opt).unwrap();
        let a = 0.5f64.sqrt() / 5f64.sqrt();
        assert!(
            (s.x[0] - 2.0 * a).abs() < 1e-6 && (s.x[1] - a).abs() < 1e-6,
            "{:?}",
            s.x
        );
        let mu = 5f64.sqrt() / 0.5f64.sqrt() - 1.0;
        assert!(
            (s.multipliers[0] - mu).abs() < 1e-5,
            "{:?} vs {mu}",
            s.multipliers
        );
    }

    /// A box keeps the trial points inside: with `x <= 0.5` as a box only (no row), the
    /// optimum of `(x-2)^2 + (y-1)^2` is (0.5, 1).
    #[test]
    fn bounds_hold_the_trial_points() {
        let mut p = Closures {
            n: 2,
            k: 2,
            m: 0,
            meq: 0,
            r: |x: &[f64], r: &mut [f64], j: Option<&mut DMatrix<f64>>| {
                assert!(x[0] <= 0.5, "a trial point left the box: {x:?}");
                shifted(x, r, j)
            },
            g: |_: &[f64], _: &mut [f64]| {},
            dg: |_: &[f64], _: &[f64], _: &mut [f64]| {},
        };
        let opt = LmAlOptions {
            bounds: vec![(0, -1.0, 0.5)],
            ..options()
        };
        // the gradient does not vanish on the bound: no convergence, a failure (never
        // the last iterate as an optimum)
        let e = minimise_lm(&mut p, &[0.0, 0.0], &opt).unwrap_err();
        assert!(
            (e.last[0] - 0.5).abs() < 1e-12 && (e.last[1] - 1.0).abs() < 1e-9,
            "{e:?}"
        );
        assert!(e.gradient > 1.0, "{e:?}");
    }

    /// Contradictory equalities (`x = 1`, `x = -1`) fail with the violation; a non-finite
    /// residual fails as such.
    #[test]
    fn failures_are_reported() {
        let mut p = Closures {
            n: 1,
            k: 1,
            m: 2,
            meq: 2,
            r: |x: &[f64], r: &mut [f64], j: Option<&mut DMatrix<f64>>| {
                r[0] = x[0];
                if let Some(j) = j {
                    j[(0, 0)] = 1.0;
                }
            },
            g: |x: &[f64], g: &mut [f64]| {
                g[0] = x[0] - 1.0;
                g[1] = x[0] + 1.0;
            },
            dg: |_: &[f64], w: &[f64], out: &mut [f64]| out[0] += w[0] + w[1],
        };
        let opt = LmAlOptions {
            max_outer: 8,
            ..options()
        };
        let e = minimise_lm(&mut p, &[0.3], &opt).unwrap_err();
        assert!(
            e.violation > 0.5 && !e.not_finite && e.last.len() == 1,
            "{e:?}"
        );
        let mut q = Closures {
            n: 1,
            k: 1,
            m: 0,
            meq: 0,
            r: |_: &[f64], r: &mut [f64], _: Option<&mut DMatrix<f64>>| r[0] = f64::NAN,
            g: |_: &[f64], _: &mut [f64]| {},
            dg: |_: &[f64], _: &[f64], _: &mut [f64]| {},
        };
        assert!(
            minimise_lm(&mut q, &[0.0], &options())
                .unwrap_err()
                .not_finite
        );
    }
}
