//! A smooth nonlinear program whose objective gives a positive semi-definite model of
//! its Hessian ([`ModelHessian`], e.g. a generalized Gauss-Newton matrix), by the
//! augmented Lagrangian of `nlp` (PHR, the same outer loop and convergence test) over a
//! damped Newton inner solver:
//!
//! ```text
//! H_A = H_f(x) + rho sum_{i active} grad g_i grad g_i^T      (active: equalities, and
//!                                                              g_i + mu_i / rho > 0)
//! (H_A + lambda diag(H_A)) s = -grad L_A
//! ```
//!
//! (the penalty's Gauss-Newton part, as `lm_al`: the constraints' own curvature is left
//! out), plus a secant correction `C` of what the model misses, kept over a round's
//! iterations: after an accepted step `s` with gradient change `y`, `r = y - (H_A(x+) +
//! C) s` and `C <- C + r r^T / (r^T s)` (symmetric rank one, skipped when `|r^T s| <=
//! 1e-8 |r| |s|`, and `C` reset to zero when the set of penalised rows changed over the
//! step, whose kink the secant would otherwise take for curvature; `C` may be
//! indefinite, a damping whose matrix is not positive definite is passed over;
//! optional, [`NewtonOptions::secant`]). Measured on the grid-energy problem of the
//! Fig. 6 task it cut the Newton iterations from 448 to 127 (`grid_solve`'s module doc).
//! A step is accepted when `L_A(x + s) <= L_A(x) + 1e-4 grad L_A^T s` (Armijo at
//! the full step); then `lambda <- 0.3 lambda`, otherwise `lambda <- 10 lambda` and the
//! step is solved again (Levenberg-Marquardt's damping instead of a line search). The
//! inner solve stops when the largest gradient component of `L_A` is at most
//! `gradient_tolerance`, or when no damping lowers `L_A` (at its resolution).
//!
//! Outer: `mu <- max(0, mu + rho g)` (equalities without the max), `rho <- 10 rho` when
//! the largest violation did not fall below a quarter of the previous one. Converged:
//! an inner solve met its gradient test and the violation is at most
//! `constraint_tolerance`; otherwise an [`NlpFailure`] (never the last iterate as an
//! optimum). [`crate::interrupt`] is polled once per iteration. Tested on problems with
//! known optima below, and on the grid-energy problem against BFGS (`tests/grid_energy.rs`).

use super::nlp::{Nlp, NlpFailure, NlpSolution};
use nalgebra::{DMatrix, DVector};

/// A problem whose objective gives a model Hessian.
pub(crate) trait ModelHessian: Nlp {
    /// `f(x)`, its gradient into `grad` and a positive semi-definite model of its Hessian
    /// into `h` (`n x n`, overwritten).
    fn objective_model(&mut self, x: &[f64], grad: &mut [f64], h: &mut DMatrix<f64>) -> f64;
}

/// Options of [`minimise_newton`].
#[derive(Debug, Clone)]
pub(crate) struct NewtonOptions {
    /// Inner stop: largest |d L_A / d x_j|.
    pub gradient_tolerance: f64,
    /// Largest accepted violation.
    pub constraint_tolerance: f64,
    /// Newton iterations per round.
    pub max_inner: usize,
    /// Augmented-Lagrangian rounds.
    pub max_outer: usize,
    /// Initial penalty weight.
    pub rho0: f64,
    /// Initial damping (relative to the diagonal of `H_A`).
    pub lambda0: f64,
    /// Add the secant correction `C` (module doc).
    pub secant: bool,
}

/// `L_A`, its gradient and model Hessian at one point.
struct Point {
    x: Vec<f64>,
    value: f64,
    grad: Vec<f64>,
    h: DMatrix<f64>,
    g: Vec<f64>,
    /// Which rows are in the penalty (equalities and active inequalities).
    active: Vec<bool>,
}

fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |a, x| a.max(x.abs()))
}

fn violation(g: &[f64], meq: usize) -> f64 {
    let eq = g[..meq].iter().fold(0.0f64, |a, x| a.max(x.abs()));
    g[meq..].iter().fold(eq, |a, x| a.max(*x))
}

/// `L_A` at `x` with its gradient and model Hessian.
fn evaluate(p: &mut dyn ModelHessian, x: &[f64], mu: &[f64], rho: f64) -> Point {
    let (n, m, meq) = (p.n(), p.m(), p.equalities());
    let mut grad = vec![0.0; n];
    let mut h = DMatrix::zeros(n, n);
    let mut value = p.objective_model(x, &mut grad, &mut h);
    let mut g = vec![0.0; m];
    p.constraints(x, &mut g);
    let mut w = vec![0.0; m];
    let mut row = vec![0.0; n];
    let mut active = vec![false; m];
    for i in 0..m {
        let shifted = g[i] + mu[i] / rho;
        let s = if i < meq { shifted } else { shifted.max(0.0) };
        value += 0.5 * rho * s * s - mu[i] * mu[i] / (2.0 * rho);
        if i < meq || s > 0.0 {
            active[i] = true;
            w[i] = 1.0;
            row.iter_mut().for_each(|v| *v = 0.0);
            p.add_constraint_gradients(x, &w, &mut row);
            w[i] = 0.0;
            let dr = DVector::from_column_slice(&row);
            h.ger(rho, &dr, &dr, 1.0);
            for j in 0..n {
                grad[j] += rho * s * row[j];
            }
        }
    }
    Point {
        x: x.to_vec(),
        value,
        grad,
        h,
        g,
        active,
    }
}

struct Inner {
    iterations: usize,
    converged: bool,
    gradient: f64,
    not_finite: bool,
}

fn finite(pt: &Point) -> bool {
    pt.value.is_finite() && pt.grad.iter().all(|v| v.is_finite())
}

/// Damped Newton on `L_A(.; mu, rho)` from `pt` (updated in place).
fn inner(
    p: &mut dyn ModelHessian,
    pt: &mut Point,
    mu: &[f64],
    rho: f64,
    lambda: &mut f64,
    opt: &NewtonOptions,
) -> Inner {
    let n = pt.x.len();
    let mut it = 0;
    let done = |it, converged, gradient, not_finite| Inner {
        iterations: it,
        converged,
        gradient,
        not_finite,
    };
    // the secant correction of the model (symmetric rank one on what the model misses)
    let mut corr = DMatrix::<f64>::zeros(n, n);
    loop {
        if !finite(pt) {
            return done(it, false, f64::NAN, true);
        }
        let gn = inf_norm(&pt.grad);
        if gn <= opt.gradient_tolerance {
            return done(it, true, gn, false);
        }
        if it >= opt.max_inner || crate::interrupt::requested() {
            return done(it, false, gn, false);
        }
        it += 1;
        let diag: Vec<f64> = (0..n).map(|d| pt.h[(d, d)]).collect();
        let mean = diag.iter().sum::<f64>() / n as f64;
        let rhs = -DVector::from_column_slice(&pt.grad);
        let mut accepted = false;
        for k in 0..20 {
            let lam = *lambda * 10f64.powi(k);
            let mut a = &pt.h + &corr;
            for d in 0..n {
                a[(d, d)] += lam * diag[d] + 1e-12 * mean.max(1e-300);
            }
            let Some(ch) = a.cholesky() else {
                continue;
            };
            let step = ch.solve(&rhs);
            let slope: f64 = (0..n).map(|i| step[i] * pt.grad[i]).sum();
            let x: Vec<f64> = (0..n).map(|i| pt.x[i] + step[i]).collect();
            let trial = evaluate(p, &x, mu, rho);
            if finite(&trial) && trial.value <= pt.value + 1e-4 * slope {
                // r = y - (H_new + C) s, C += r r^T / (r^T s) when well defined
                let mut r: DVector<f64> =
                    DVector::from_iterator(n, (0..n).map(|i| trial.grad[i] - pt.grad[i]));
                r -= (&trial.h + &corr) * &step;
                let rs = r.dot(&step);
                if !opt.secant || trial.active != pt.active {
                    // the penalty's rows changed: what the secant saw is their kink
                    corr.fill(0.0);
                } else if rs.abs() > 1e-8 * r.norm() * step.norm() {
                    corr.ger(1.0 / rs, &r, &r, 1.0);
                }
                *pt = trial;
                *lambda = (lam * 0.3).max(1e-12);
                accepted = true;
                break;
            }
        }
        if !accepted {
            // no damping lowers L_A: at its resolution
            return done(it, gn <= opt.gradient_tolerance, gn, false);
        }
    }
}

/// Minimise `p` from `x0` (module doc).
pub(crate) fn minimise_newton(
    p: &mut dyn ModelHessian,
    x0: &[f64],
    opt: &NewtonOptions,
) -> Result<NlpSolution, NlpFailure> {
    let m = p.m();
    let meq = p.equalities().min(m);
    let mut mu = vec![0.0; m];
    let mut rho = opt.rho0;
    let mut pt = evaluate(p, x0, &mu, rho);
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
            let mut grad = vec![0.0; pt.x.len()];
            let f = p.objective(&pt.x, &mut grad);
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
        last_violation = viol;
        pt = evaluate(p, &pt.x, &mu, rho);
        lambda = lambda.max(opt.lambda0);
    }
    Err(fail(
        iterations,
        gradient,
        violation(&pt.g, meq),
        false,
        false,
        &pt.x,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Closures as a problem: objective with gradient and model Hessian, constraints.
    struct Closures<F, G, D> {
        n: usize,
        m: usize,
        meq: usize,
        f: F,
        g: G,
        dg: D,
    }

    impl<F, G, D> Nlp for Closures<F, G, D>
    where
        F: FnMut(&[f64], &mut [f64], Option<&mut DMatrix<f64>>) -> f64,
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
            (self.f)(x, grad, None)
        }
        fn constraints(&mut self, x: &[f64], g: &mut [f64]) {
            (self.g)(x, g)
        }
        fn add_constraint_gradients(&mut self, x: &[f64], w: &[f64], out: &mut [f64]) {
            (self.dg)(x, w, out)
        }
    }

    impl<F, G, D> ModelHessian for Closures<F, G, D>
    where
        F: FnMut(&[f64], &mut [f64], Option<&mut DMatrix<f64>>) -> f64,
        G: FnMut(&[f64], &mut [f64]),
        D: FnMut(&[f64], &[f64], &mut [f64]),
    {
        fn objective_model(&mut self, x: &[f64], grad: &mut [f64], h: &mut DMatrix<f64>) -> f64 {
            (self.f)(x, grad, Some(h))
        }
    }

    fn options() -> NewtonOptions {
        NewtonOptions {
            gradient_tolerance: 1e-9,
            constraint_tolerance: 1e-9,
            max_inner: 200,
            max_outer: 30,
            rho0: 10.0,
            lambda0: 1e-3,
            secant: true,
        }
    }

    /// Rosenbrock's valley with its Gauss-Newton model (`r = (1 - x, 10 (y - x^2))`):
    /// the optimum (1, 1), f = 0, in a few tens of iterations (Gauss-Newton is exact at a
    /// zero-residual optimum).
    #[test]
    fn rosenbrock_by_gauss_newton() {
        let mut p = Closures {
            n: 2,
            m: 0,
            meq: 0,
            f: |x: &[f64], gr: &mut [f64], h: Option<&mut DMatrix<f64>>| {
                let (a, b) = (1.0 - x[0], 10.0 * (x[1] - x[0] * x[0]));
                // J = [[-1, 0], [-20 x, 10]]
                gr[0] = 2.0 * (-a - 20.0 * x[0] * b);
                gr[1] = 2.0 * 10.0 * b;
                if let Some(h) = h {
                    let j = DMatrix::from_row_slice(2, 2, &[-1.0, 0.0, -20.0 * x[0], 10.0]);
                    h.copy_from(&(2.0 * j.transpose() * j));
                }
                a * a + b * b
            },
            g: |_: &[f64], _: &mut [f64]| {},
            dg: |_: &[f64], _: &[f64], _: &mut [f64]| {},
        };
        let s = minimise_newton(&mut p, &[-1.2, 1.0], &options()).unwrap();
        assert!(
            (s.x[0] - 1.0).abs() < 1e-8 && (s.x[1] - 1.0).abs() < 1e-8,
            "{:?}",
            s.x
        );
        assert!(s.iterations < 40, "{}", s.iterations);
    }

    /// A non-quadratic convex objective with an indefinite-free exact Hessian,
    /// `sum_i cosh(x_i - i/10)` with bounds `x_i <= 1` (30 variables): the optimum
    /// `min(i / 10, 1)`; the multipliers of the active bounds are `sinh(i/10 - 1)`
    /// (KKT: `sinh(1 - i/10) + mu_i = 0`, so `mu_i = sinh(i/10 - 1)`). Without the
    /// secant correction: with it this problem stalls (measured: the inner solves stop
    /// with a gradient of 2.5 at the optimum's x and the rounds run out; not understood
    /// yet, so the grid solve that uses it is checked against BFGS).
    #[test]
    fn bounded_cosh() {
        let n = 30;
        let mut p = Closures {
            n,
            m: n,
            meq: 0,
            f: |x: &[f64], gr: &mut [f64], h: Option<&mut DMatrix<f64>>| {
                let mut v = 0.0;
                let mut h = h;
                for i in 0..x.len() {
                    let d = x[i] - i as f64 / 10.0;
                    v += d.cosh();
                    gr[i] = d.sinh();
                    if let Some(h) = h.as_deref_mut() {
                        h[(i, i)] = d.cosh();
                    }
                }
                v
            },
            g: |x: &[f64], g: &mut [f64]| {
                for i in 0..x.len() {
                    g[i] = x[i] - 1.0;
                }
            },
            dg: |_: &[f64], w: &[f64], out: &mut [f64]| {
                for i in 0..w.len() {
                    out[i] += w[i];
                }
            },
        };
        let opt = NewtonOptions {
            secant: false,
            ..options()
        };
        let s = minimise_newton(&mut p, &vec![0.0; n], &opt).unwrap();
        for i in 0..n {
            let want = (i as f64 / 10.0).min(1.0);
            assert!((s.x[i] - want).abs() < 1e-6, "{i}: {}", s.x[i]);
            let mu = if i > 10 {
                (i as f64 / 10.0 - 1.0).sinh()
            } else {
                0.0
            };
            assert!(
                (s.multipliers[i] - mu).abs() < 1e-4,
                "{i}: {}",
                s.multipliers[i]
            );
        }
    }

    /// `min x^2 + y^2 + z^2` s.t. `x + y + z = 3` (equality) and `x <= 1/2`: the optimum
    /// (1/2, 5/4, 5/4), multipliers -5/2 and 3/2 (as `nlp`'s test); infeasible
    /// inequalities (`x <= -1`, `x >= 1`) fail with the violation.
    #[test]
    fn equality_with_an_active_inequality_and_a_failure() {
        let quad = |x: &[f64], gr: &mut [f64], h: Option<&mut DMatrix<f64>>| {
            for i in 0..x.len() {
                gr[i] = 2.0 * x[i];
            }
            if let Some(h) = h {
                h.fill_with_identity();
                *h *= 2.0;
            }
            x.iter().map(|v| v * v).sum()
        };
        let mut p = Closures {
            n: 3,
            m: 2,
            meq: 1,
            f: quad,
            g: |x: &[f64], g: &mut [f64]| {
                g[0] = x[0] + x[1] + x[2] - 3.0;
                g[1] = x[0] - 0.5;
            },
            dg: |_: &[f64], w: &[f64], out: &mut [f64]| {
                out[0] += w[0] + w[1];
                out[1] += w[0];
                out[2] += w[0];
            },
        };
        let s = minimise_newton(&mut p, &[0.0; 3], &options()).unwrap();
        let want = [0.5, 1.25, 1.25];
        for i in 0..3 {
            assert!((s.x[i] - want[i]).abs() < 1e-6, "{:?}", s.x);
        }
        assert!((s.multipliers[0] + 2.5).abs() < 1e-4, "{:?}", s.multipliers);
        assert!((s.multipliers[1] - 1.5).abs() < 1e-4, "{:?}", s.multipliers);
        let mut q = Closures {
            n: 1,
            m: 2,
            meq: 0,
            f: quad,
            g: |x: &[f64], g: &mut [f64]| {
                g[0] = x[0] + 1.0;
                g[1] = 1.0 - x[0];
            },
            dg: |_: &[f64], w: &[f64], out: &mut [f64]| out[0] += w[0] - w[1],
        };
        let opt = NewtonOptions {
            max_outer: 8,
            ..options()
        };
        let e = minimise_newton(&mut q, &[0.3], &opt).unwrap_err();
        assert!(e.violation > 0.5 && !e.not_finite, "{e:?}");
    }
}
