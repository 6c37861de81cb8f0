//! A general smooth nonlinear program, `min f(x)` subject to `g_i(x) <= 0` and
//! `h_e(x) = 0`, by the augmented Lagrangian of Powell-Hestenes-Rockafellar over a
//! quasi-Newton inner solver:
//!
//! ```text
//! L_A(x; mu, rho) = f(x) + sum_i (rho / 2) max(0, g_i(x) + mu_i / rho)^2 - mu_i^2 / (2 rho)
//!                        + sum_e (rho / 2) (h_e(x) + mu_e / rho)^2 - mu_e^2 / (2 rho)
//! ```
//!
//! (the equality terms are `mu_e h_e + (rho / 2) h_e^2`; the first [`Nlp::equalities`]
//! of the constraints are the equalities, the default is none).
//!
//! * inner: BFGS on `L_A` (dense inverse Hessian, starting from the identity or a given
//!   preconditioner `H_0`, Shanno-Phua scaling of `H_0` after the first step, the update
//!   skipped when the curvature `s^T y` is not positive), with a backtracking Armijo
//!   line search (`c1 = 1e-4`, halving; the first step of a round is capped at
//!   `max_first_step` in the largest component). It stops when the largest gradient
//!   component of `L_A` is at most `gradient_tolerance`.
//! * outer: `mu_i <- max(0, mu_i + rho g_i)`, `mu_e <- mu_e + rho h_e`; `rho <- 10 rho`
//!   when the largest violation did not fall below a quarter of the previous one.
//!
//! It has converged when an inner solve met its gradient test and the largest
//! violation `max(max_i max(0, g_i), max_e |h_e|)` is at most `constraint_tolerance`. Otherwise it fails
//! with [`NlpFailure`] (the last iterate's gradient and violation): the last iterate is
//! never returned as an optimum. The constraints are expected to be scaled (e.g.
//! `|T| / L - 1`), the objective in its own units.
//!
//! Both loops poll [`crate::interrupt`] once per iteration; a stop asked for ends the
//! solve with an [`NlpFailure`] that says so.
//!
//! The method is tested on problems with known optima (`tests` below).

/// A problem: sizes, objective with gradient, constraints with gradients.
pub(crate) trait Nlp {
    /// Number of variables.
    fn n(&self) -> usize;
    /// Number of constraints: the first [`Nlp::equalities`] are `h_e = 0`, the rest
    /// `g_i <= 0`.
    fn m(&self) -> usize;
    /// How many of the first constraints are equalities (default none).
    fn equalities(&self) -> usize {
        0
    }
    /// `f(x)`; its gradient into `grad`.
    fn objective(&mut self, x: &[f64], grad: &mut [f64]) -> f64;
    /// All `g_i(x)` into `g`.
    fn constraints(&mut self, x: &[f64], g: &mut [f64]);
    /// `out += sum_i w_i grad g_i(x)` (only constraints with `w_i != 0` need work).
    fn add_constraint_gradients(&mut self, x: &[f64], w: &[f64], out: &mut [f64]);
}

/// Options of [`minimise`].
#[derive(Debug, Clone)]
pub(crate) struct NlpOptions {
    /// Inner stop: largest |d L_A / d x_j|, in objective units per variable unit.
    pub gradient_tolerance: f64,
    /// Largest accepted violation `max g_i`.
    pub constraint_tolerance: f64,
    /// BFGS iterations per round.
    pub max_inner: usize,
    /// Augmented-Lagrangian rounds.
    pub max_outer: usize,
    /// Largest component of a round's first step.
    pub max_first_step: f64,
    /// Initial penalty weight.
    pub rho0: f64,
    /// Initial inverse Hessian of every round's BFGS (row major, `n x n`; identity when
    /// `None`), scaled by Shanno-Phua after the first step.
    pub initial_inverse_hessian: Option<Vec<f64>>,
}

/// A converged solve.
#[derive(Debug, Clone)]
pub(crate) struct NlpSolution {
    pub x: Vec<f64>,
    pub f: f64,
    /// BFGS iterations over all rounds.
    pub iterations: usize,
    /// Largest gradient component of `L_A` at `x`.
    pub gradient: f64,
    /// Largest violation at `x`.
    pub violation: f64,
    /// Multipliers of the constraints.
    #[cfg_attr(not(test), allow(dead_code))]
    pub multipliers: Vec<f64>,
}

/// Why a solve failed, at the last iterate.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct NlpFailure {
    pub iterations: usize,
    pub gradient: f64,
    pub violation: f64,
    /// The objective or the constraints became non-finite.
    pub not_finite: bool,
    /// Stopped because a stop was asked for ([`crate::interrupt`]).
    pub interrupted: bool,
    /// The last iterate, for a caller's diagnosis of what stays violated (never an
    /// optimum).
    pub last: Vec<f64>,
}

/// `L_A` and its gradient at `x`.
fn lagrangian(
    p: &mut dyn Nlp,
    x: &[f64],
    mu: &[f64],
    rho: f64,
    g: &mut [f64],
    w: &mut [f64],
    grad: &mut [f64],
) -> f64 {
    let mut v = p.objective(x, grad);
    p.constraints(x, g);
    let meq = p.equalities();
    for i in 0..g.len() {
        let shifted = g[i] + mu[i] / rho;
        let s = if i < meq { shifted } else { shifted.max(0.0) };
        v += 0.5 * rho * s * s - mu[i] * mu[i] / (2.0 * rho);
        w[i] = rho * s;
    }
    p.add_constraint_gradients(x, w, grad);
    v
}

fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |a, x| a.max(x.abs()))
}

/// Largest violation: `|h_e|` of the first `meq` (equalities), `max(0, g_i)` of the rest.
fn violation(g: &[f64], meq: usize) -> f64 {
    let eq = g[..meq].iter().fold(0.0f64, |a, x| a.max(x.abs()));
    g[meq..].iter().fold(eq, |a, x| a.max(*x))
}

/// Minimise `p` from `x0` (see the module doc).
pub(crate) fn minimise(
    p: &mut dyn Nlp,
    x0: &[f64],
    opt: &NlpOptions,
) -> Result<NlpSolution, NlpFailure> {
    let (n, m) = (p.n(), p.m());
    let mut x = x0.to_vec();
    let mut mu = vec![0.0; m];
    let mut rho = opt.rho0;
    let mut g = vec![0.0; m];
    let mut w = vec![0.0; m];
    let mut grad = vec![0.0; n];
    let mut iterations = 0;
    let mut last_violation = f64::INFINITY;
    let meq = p.equalities().min(m);
    let fail = |iterations, gradient, violation, not_finite, last: &[f64]| NlpFailure {
        iterations,
        gradient,
        violation,
        not_finite,
        interrupted: false,
        last: last.to_vec(),
    };
    let mut hess = Hessian::new(n, opt);
    for _round in 0..opt.max_outer {
        let inner = bfgs(
            p, &mut x, &mu, rho, opt, &mut hess, &mut g, &mut w, &mut grad,
        );
        iterations += inner.iterations;
        if crate::interrupt::requested() {
            return Err(NlpFailure {
                interrupted: true,
                ..fail(iterations, f64::NAN, f64::NAN, false, &x)
            });
        }
        if inner.not_finite {
            return Err(fail(iterations, f64::NAN, f64::NAN, true, &x));
        }
        let viol = violation(&g, meq);
        if inner.converged && viol <= opt.constraint_tolerance {
            let f = p.objective(&x, &mut grad);
            return Ok(NlpSolution {
                x,
                f,
                iterations,
                gradient: inner.gradient,
                violation: viol,
                multipliers: mu,
            });
        }
        for i in 0..m {
            let next = mu[i] + rho * g[i];
            mu[i] = if i < meq { next } else { next.max(0.0) };
        }
        if viol > 0.25 * last_violation {
            rho *= 10.0;
        }
        last_violation = viol;
    }
    let mut gl = vec![0.0; n];
    lagrangian(p, &x, &mu, rho, &mut g, &mut w, &mut gl);
    Err(fail(
        iterations,
        inf_norm(&gl),
        violation(&g, meq),
        false,
        &x,
    ))
}

/// The inverse-Hessian approximation, kept from round to round (the penalty term changes
/// it only where constraints become active).
struct Hessian {
    h0: Vec<f64>,
    h: Vec<f64>,
    /// No update since `h0`: the next one rescales it first.
    first: bool,
}

impl Hessian {
    fn new(n: usize, opt: &NlpOptions) -> Self {
        let h0 = match &opt.initial_inverse_hessian {
            Some(h0) if h0.len() == n * n => h0.clone(),
            _ => {
                let mut h = vec![0.0; n * n];
                for i in 0..n {
                    h[i * n + i] = 1.0;
                }
                h
            }
        };
        Hessian {
            h: h0.clone(),
            h0,
            first: true,
        }
    }
}

struct Inner {
    iterations: usize,
    converged: bool,
    gradient: f64,
    not_finite: bool,
}

/// BFGS on `L_A(.; mu, rho)` from `x` (updated in place); `g` holds the constraints at
/// the returned `x`.
#[allow(clippy::too_many_arguments)]
fn bfgs(
    p: &mut dyn Nlp,
    x: &mut Vec<f64>,
    mu: &[f64],
    rho: f64,
    opt: &NlpOptions,
    hess: &mut Hessian,
    g: &mut [f64],
    w: &mut [f64],
    grad: &mut [f64],
) -> Inner {
    let n = x.len();
    let Hessian { h0, h, first } = hess;
    let h0: &[f64] = h0;
    let mut f = lagrangian(p, x, mu, rho, g, w, grad);
    let mut trial = vec![0.0; n];
    let mut gnew = vec![0.0; n];
    let mut dir = vec![0.0; n];
    let mut it = 0;
    let not_finite = |it| Inner {
        iterations: it,
        converged: false,
        gradient: f64::NAN,
        not_finite: true,
    };
    if !f.is_finite() || grad.iter().any(|v| !v.is_finite()) {
        return not_finite(it);
    }
    while it < opt.max_inner {
        if crate::interrupt::requested() {
            break;
        }
        let gn = inf_norm(grad);
        if gn <= opt.gradient_tolerance {
            return Inner {
                iterations: it,
                converged: true,
                gradient: gn,
                not_finite: false,
            };
        }
        it += 1;
        // d = -H grad
        for i in 0..n {
            dir[i] = -(0..n).map(|j| h[i * n + j] * grad[j]).sum::<f64>();
        }
        let mut slope: f64 = (0..n).map(|i| dir[i] * grad[i]).sum();
        if slope >= 0.0 {
            // not a descent direction: restart from the preconditioner (positive
            // definite, so a descent direction)
            h.copy_from_slice(h0);
            for i in 0..n {
                dir[i] = -(0..n).map(|j| h[i * n + j] * grad[j]).sum::<f64>();
            }
            *first = true;
            slope = (0..n).map(|i| dir[i] * grad[i]).sum();
        }
        let mut alpha = 1.0;
        if *first {
            alpha = (opt.max_first_step / inf_norm(&dir)).min(1.0);
        }
        let mut accepted = None;
        for _ in 0..60 {
            for i in 0..n {
                trial[i] = x[i] + alpha * dir[i];
            }
            let ft = lagrangian(p, &trial, mu, rho, g, w, &mut gnew);
            if ft.is_finite() && ft <= f + 1e-4 * alpha * slope {
                accepted = Some(ft);
                break;
            }
            alpha *= 0.5;
        }
        let Some(ft) = accepted else {
            // no decrease along a descent direction: at the resolution of f
            lagrangian(p, x, mu, rho, g, w, grad);
            let gn = inf_norm(grad);
            return Inner {
                iterations: it,
                converged: gn <= opt.gradient_tolerance,
                gradient: gn,
                not_finite: false,
            };
        };
        if gnew.iter().any(|v| !v.is_finite()) {
            return not_finite(it);
        }
        // s = x+ - x, y = grad+ - grad
        let s: Vec<f64> = (0..n).map(|i| trial[i] - x[i]).collect();
        let y: Vec<f64> = (0..n).map(|i| gnew[i] - grad[i]).collect();
        let sy: f64 = (0..n).map(|i| s[i] * y[i]).sum();
        let yy: f64 = (0..n).map(|i| y[i] * y[i]).sum();
        if sy > 1e-12 * yy.sqrt() * inf_norm(&s) * (n as f64).sqrt() && sy > 0.0 {
            if *first {
                // Shanno-Phua: H_0 scaled so that it matches the curvature seen
                let yhy: f64 = (0..n)
                    .map(|i| y[i] * (0..n).map(|j| h0[i * n + j] * y[j]).sum::<f64>())
                    .sum();
                let scale = if yhy > 0.0 { sy / yhy } else { sy / yy };
                for (hv, h0v) in h.iter_mut().zip(h0) {
                    *hv = scale * h0v;
                }
                *first = false;
            }
            update_inverse_hessian(h, &s, &y, sy);
        }
        x.copy_from_slice(&trial);
        grad.copy_from_slice(&gnew);
        f = ft;
    }
    // out of iterations: g holds the last accepted point's constraints
    lagrangian(p, x, mu, rho, g, w, grad);
    let gn = inf_norm(grad);
    Inner {
        iterations: it,
        converged: gn <= opt.gradient_tolerance,
        gradient: gn,
        not_finite: false,
    }
}

/// `H <- (I - r s y^T) H (I - r y s^T) + r s s^T`, `r = 1 / s^T y`.
fn update_inverse_hessian(h: &mut [f64], s: &[f64], y: &[f64], sy: f64) {
    let n = s.len();
    let r = 1.0 / sy;
    let hy: Vec<f64> = (0..n)
        .map(|i| (0..n).map(|j| h[i * n + j] * y[j]).sum())
        .collect();
    let yhy: f64 = (0..n).map(|i| y[i] * hy[i]).sum();
    for i in 0..n {
        for j in 0..n {
            h[i * n + j] += -r * (hy[i] * s[j] + s[i] * hy[j]) + (r * r * yhy + r) * s[i] * s[j];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Closures as a problem.
    struct Closures<F, G, D> {
        n: usize,
        m: usize,
        f: F,
        g: G,
        dg: D,
    }

    impl<F, G, D> Nlp for Closures<F, G, D>
    where
        F: FnMut(&[f64], &mut [f64]) -> f64,
        G: FnMut(&[f64], &mut [f64]),
        D: FnMut(&[f64], &[f64], &mut [f64]),
    {
        fn n(&self) -> usize {
            self.n
        }
        fn m(&self) -> usize {
            self.m
        }
        fn objective(&mut self, x: &[f64], grad: &mut [f64]) -> f64 {
            (self.f)(x, grad)
        }
        fn constraints(&mut self, x: &[f64], g: &mut [f64]) {
            (self.g)(x, g)
        }
        fn add_constraint_gradients(&mut self, x: &[f64], w: &[f64], out: &mut [f64]) {
            (self.dg)(x, w, out)
        }
    }

    fn options() -> NlpOptions {
        NlpOptions {
            gradient_tolerance: 1e-9,
            constraint_tolerance: 1e-9,
            max_inner: 500,
            max_outer: 30,
            max_first_step: 0.5,
            rho0: 10.0,
            initial_inverse_hessian: None,
        }
    }

    /// Rosenbrock's valley, unconstrained: the optimum (1, 1), f = 0.
    #[test]
    fn rosenbrock() {
        let mut p = Closures {
            n: 2,
            m: 0,
            f: |x: &[f64], gr: &mut [f64]| {
                let (a, b) = (1.0 - x[0], x[1] - x[0] * x[0]);
                gr[0] = -2.0 * a - 400.0 * x[0] * b;
                gr[1] = 200.0 * b;
                a * a + 100.0 * b * b
            },
            g: |_: &[f64], _: &mut [f64]| {},
            dg: |_: &[f64], _: &[f64], _: &mut [f64]| {},
        };
        let s = minimise(&mut p, &[-1.2, 1.0], &options()).unwrap();
        assert!(
            (s.x[0] - 1.0).abs() < 1e-7 && (s.x[1] - 1.0).abs() < 1e-7,
            "{:?}",
            s.x
        );
        assert!(s.f < 1e-14);
    }

    /// `min (x-2)^2 + (y-1)^2` s.t. `x + y <= 2`, `x^2 <= y`: both active at (1, 1), f = 1,
    /// multipliers 2/3 and 2/3 (KKT: -2 + mu1 + 2 mu2 = 0, mu1 - mu2 = 0).
    #[test]
    fn two_active_constraints() {
        let mut p = Closures {
            n: 2,
            m: 2,
            f: |x: &[f64], gr: &mut [f64]| {
                gr[0] = 2.0 * (x[0] - 2.0);
                gr[1] = 2.0 * (x[1] - 1.0);
                (x[0] - 2.0).powi(2) + (x[1] - 1.0).powi(2)
            },
            g: |x: &[f64], g: &mut [f64]| {
                g[0] = x[0] + x[1] - 2.0;
                g[1] = x[0] * x[0] - x[1];
            },
            dg: |x: &[f64], w: &[f64], out: &mut [f64]| {
                out[0] += w[0] + w[1] * 2.0 * x[0];
                out[1] += w[0] - w[1];
            },
        };
        let s = minimise(&mut p, &[0.0, 0.0], &options()).unwrap();
        assert!(
            (s.x[0] - 1.0).abs() < 1e-6 && (s.x[1] - 1.0).abs() < 1e-6,
            "{:?}",
            s.x
        );
        assert!((s.f - 1.0).abs() < 1e-6);
        for m in &s.multipliers {
            assert!((m - 2.0 / 3.0).abs() < 1e-4, "{:?}", s.multipliers);
        }
    }

    /// A 30-variable convex quadratic with bounds `x_i <= 1` where the unconstrained
    /// optimum `x_i = i / 10` exceeds them: the optimum is `min(i / 10, 1)`.
    #[test]
    fn bounded_quadratic() {
        let n = 30;
        let mut p = Closures {
            n,
            m: n,
            f: |x: &[f64], gr: &mut [f64]| {
                let mut v = 0.0;
                for i in 0..x.len() {
                    let c = 1.0 + i as f64;
                    let d = x[i] - i as f64 / 10.0;
                    v += c * d * d;
                    gr[i] = 2.0 * c * d;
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
        let s = minimise(&mut p, &vec![0.0; n], &options()).unwrap();
        for i in 0..n {
            let want = (i as f64 / 10.0).min(1.0);
            assert!((s.x[i] - want).abs() < 1e-6, "{i}: {}", s.x[i]);
        }
    }

    /// A problem whose first `meq` constraints are equalities.
    struct WithEqualities<P>(P, usize);

    impl<P: Nlp> Nlp for WithEqualities<P> {
        fn n(&self) -> usize {
            self.0.n()
        }
        fn m(&self) -> usize {
            self.0.m()
        }
        fn equalities(&self) -> usize {
            self.1
        }
        fn objective(&mut self, x: &[f64], grad: &mut [f64]) -> f64 {
            self.0.objective(x, grad)
        }
        fn constraints(&mut self, x: &[f64], g: &mut [f64]) {
            self.0.constraints(x, g)
        }
        fn add_constraint_gradients(&mut self, x: &[f64], w: &[f64], out: &mut [f64]) {
            self.0.add_constraint_gradients(x, w, out)
        }
    }

    /// `min x^2 + y^2 + z^2` s.t. `x + y + z = 3` (equality) and `x <= 1/2`: the optimum
    /// is (1/2, 5/4, 5/4), f = 27/8, with multipliers -5/2 (equality: `2y + mu_e = 0`)
    /// and 3/2 (inequality: `2x + mu_e + mu = 0`). Without the inequality the optimum is
    /// (1, 1, 1): the equality binds from both sides, which a one-sided row could not do.
    #[test]
    fn linear_equality_with_an_active_inequality() {
        let mut p = WithEqualities(
            Closures {
                n: 3,
                m: 2,
                f: |x: &[f64], gr: &mut [f64]| {
                    for i in 0..3 {
                        gr[i] = 2.0 * x[i];
                    }
                    x.iter().map(|v| v * v).sum()
                },
                g: |x: &[f64], g: &mut [f64]| {
                    g[0] = x[0] + x[1] + x[2] - 3.0;
                    g[1] = x[0] - 0.5;
                },
                dg: |_: &[f64], w: &[f64], out: &mut [f64]| {
                    out[0] += w[0] + w[1];
                    out[1] += w[0];
                    out[2] += w[0];
                },
            },
            1,
        );
        let s = minimise(&mut p, &[0.0, 0.0, 0.0], &options()).unwrap();
        let want = [0.5, 1.25, 1.25];
        for i in 0..3 {
            assert!((s.x[i] - want[i]).abs() < 1e-6, "{:?}", s.x);
        }
        assert!((s.f - 27.0 / 8.0).abs() < 1e-6, "{}", s.f);
        assert!((s.multipliers[0] + 2.5).abs() < 1e-4, "{:?}", s.multipliers);
        assert!((s.multipliers[1] - 1.5).abs() < 1e-4, "{:?}", s.multipliers);
    }

    /// A nonlinear equality: `min x + y` s.t. `x^2 + y^2 = 2`: the optimum (-1, -1),
    /// f = -2, multiplier 1/2 (`1 + 2 mu x = 0`), from a start inside the circle (where
    /// the row as an inequality `x^2 + y^2 - 2 <= 0` would also hold: only the equality
    /// pushes out and holds the point on the circle).
    #[test]
    fn nonlinear_equality() {
        let mut p = WithEqualities(
            Closures {
                n: 2,
                m: 1,
                f: |x: &[f64], gr: &mut [f64]| {
                    gr[0] = 1.0;
                    gr[1] = 1.0;
                    x[0] + x[1]
                },
                g: |x: &[f64], g: &mut [f64]| g[0] = x[0] * x[0] + x[1] * x[1] - 2.0,
                dg: |x: &[f64], w: &[f64], out: &mut [f64]| {
                    out[0] += w[0] * 2.0 * x[0];
                    out[1] += w[0] * 2.0 * x[1];
                },
            },
            1,
        );
        let s = minimise(&mut p, &[0.2, -0.1], &options()).unwrap();
        assert!(
            (s.x[0] + 1.0).abs() < 1e-6 && (s.x[1] + 1.0).abs() < 1e-6,
            "{:?}",
            s.x
        );
        assert!((s.f + 2.0).abs() < 1e-6);
        assert!((s.multipliers[0] - 0.5).abs() < 1e-4, "{:?}", s.multipliers);
        assert!(s.violation <= 1e-9);
    }

    /// Contradictory equalities (`x = 1` and `x = -1`) fail with the violation and the
    /// last iterate.
    #[test]
    fn contradictory_equalities_fail() {
        let mut p = WithEqualities(
            Closures {
                n: 1,
                m: 2,
                f: |x: &[f64], gr: &mut [f64]| {
                    gr[0] = 2.0 * x[0];
                    x[0] * x[0]
                },
                g: |x: &[f64], g: &mut [f64]| {
                    g[0] = x[0] - 1.0;
                    g[1] = x[0] + 1.0;
                },
                dg: |_: &[f64], w: &[f64], out: &mut [f64]| out[0] += w[0] + w[1],
            },
            2,
        );
        let opt = NlpOptions {
            max_outer: 8,
            ..options()
        };
        let e = minimise(&mut p, &[0.3], &opt).unwrap_err();
        assert!(e.violation > 0.5 && e.last.len() == 1, "{e:?}");
    }

    /// Infeasible constraints (`x <= -1` and `x >= 1`) fail with the violation, and a
    /// non-finite objective fails as such: never a returned optimum.
    #[test]
    fn failures_are_reported() {
        let mut p = Closures {
            n: 1,
            m: 2,
            f: |x: &[f64], gr: &mut [f64]| {
                gr[0] = 2.0 * x[0];
                x[0] * x[0]
            },
            g: |x: &[f64], g: &mut [f64]| {
                g[0] = x[0] + 1.0;
                g[1] = 1.0 - x[0];
            },
            dg: |_: &[f64], w: &[f64], out: &mut [f64]| out[0] += w[0] - w[1],
        };
        let opt = NlpOptions {
            max_outer: 8,
            ..options()
        };
        let e = minimise(&mut p, &[0.3], &opt).unwrap_err();
        assert!(e.violation > 0.5 && !e.not_finite, "{e:?}");
        let mut q = Closures {
            n: 1,
            m: 0,
            f: |x: &[f64], gr: &mut [f64]| {
                gr[0] = f64::NAN;
                x[0]
            },
            g: |_: &[f64], _: &mut [f64]| {},
            dg: |_: &[f64], _: &[f64], _: &mut [f64]| {},
        };
        assert!(minimise(&mut q, &[0.0], &options()).unwrap_err().not_finite);
    }
}
