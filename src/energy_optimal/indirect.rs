//! The indirect method, as in the paper: the Euler-Lagrange equations of
//! `F = T_m^T T_m` (equations (13)-(15)), integrated by RK4 (equation (17)) and solved
//! by shooting, here multiple shooting with Newton's method.
//!
//! First-order form (equation (16)) with Ostrogradsky's momenta, an invertible change
//! of variables from the paper's `X = (theta, dtheta, ddtheta, dddtheta)`:
//!
//! ```text
//! p2 = dF/dddtheta,  p1 = dF/ddtheta - dp2/dt,  dp1/dt = dF/dtheta    (eq. (14))
//! X  = (theta, dtheta, p1, p2)   -- 12 components for three joints
//! ```
//!
//! F is quadratic in `ddtheta` (`T_m = A(theta) ddtheta + b(theta, dtheta)`), so
//! `p2 = 2 A^T T_m` gives `T_m = A^-T p2 / 2` and `ddtheta = A^-1 (T_m - b)`. With all of
//! equation (12) and the jerk penalty `eps |dddtheta|^2` the equations are 6th order:
//! `X = (theta, dtheta, ddtheta, p1, p2, p3)`, `p3 = 2 eps dddtheta`,
//! `dp3/dt = dF/dddtheta - p2`, `dp2/dt = dF/ddtheta - p1`, `dp1/dt = dF/dtheta`.
//!
//! Unknowns: the momenta at t = 0 (equivalently the paper's initial acceleration and jerk;
//! with the penalty, the initial jerk and its two derivatives) and the full state at the
//! start of every further shooting segment. Residuals: continuity between segments and
//! the end conditions. Every derivative (inside the right-hand side, and the
//! sensitivities for Newton's Jacobian) is exact, by nested dual numbers.

use super::{
    MAX_PLANNED, PlanError, PlanningModel, Problem, Scratch, Solution, TorqueJacobian,
    check_problem, limit_check,
};
use crate::dynamics::scalar::{Scalar, c, re};
use crate::trajectory::Sampled;
use nalgebra::{DMatrix, DVector};
use num_dual::{Dual, DualSVec64};

/// Options of the indirect method.
#[derive(Debug, Clone)]
pub struct IndirectOptions {
    /// Shooting segments.
    pub segments: usize,
    /// RK4 steps per segment.
    pub steps_per_segment: usize,
    /// Newton iterations.
    pub max_iterations: usize,
    /// Convergence: largest shooting residual relative to 1 + the largest unknown.
    pub tolerance: f64,
}

impl Default for IndirectOptions {
    fn default() -> Self {
        IndirectOptions {
            segments: 4,
            steps_per_segment: 25,
            max_iterations: 40,
            tolerance: 1e-10,
        }
    }
}

/// Solve `a x = b` (n x n, small) by Gaussian elimination with partial pivoting on the
/// real parts, generic over the scalar.
fn solve_small<S: Scalar>(a: &mut [S], b: &mut [S], n: usize) -> bool {
    for col in 0..n {
        let mut piv = col;
        for r in col + 1..n {
            if re(&a[r * n + col]).abs() > re(&a[piv * n + col]).abs() {
                piv = r;
            }
        }
        if re(&a[piv * n + col]).abs() < 1e-300 {
            return false;
        }
        if piv != col {
            for k in 0..n {
                a.swap(col * n + k, piv * n + k);
            }
            b.swap(col, piv);
        }
        let d = a[col * n + col];
        for r in col + 1..n {
            let f = a[r * n + col] / d;
            for k in col..n {
                let v = a[col * n + k];
                a[r * n + k] -= f * v;
            }
            let v = b[col];
            b[r] -= f * v;
        }
    }
    for col in (0..n).rev() {
        let mut s = b[col];
        for k in col + 1..n {
            s -= a[col * n + k] * b[k];
        }
        b[col] = s / a[col * n + col];
    }
    true
}

/// Torques and one directional derivative: T(q + e dq_dir, ...), direction given by
/// (which, k): 0 = q_k, 1 = dq_k, 2 = ddq_k.
#[inline]
fn dir_pass<S: Scalar, M: PlanningModel>(
    model: &M,
    scr: &mut Scratch<Dual<S>>,
    q: &[S],
    dq: &[S],
    ddq: &[S],
    which: usize,
    k: usize,
    out: &mut [Dual<S>],
) {
    let n = model.n();
    let zero = c::<S>(0.0);
    let one = c::<S>(1.0);
    let lift = |v: &[S], w: usize| -> Vec<Dual<S>> {
        (0..n)
            .map(|i| Dual::new(v[i], if w == which && i == k { one } else { zero }))
            .collect()
    };
    let (a, b, d) = (lift(q, 0), lift(dq, 1), lift(ddq, 2));
    model.motor_torques(scr, &a, &b, &d, out);
}

/// Motor torques at (q, dq, ddq) and the derivatives asked for by `need` (q, dq, ddq):
/// from the model's closed form when it has one and `closed_form` is set, otherwise by
/// one dual-number pass per joint and derivative kind.
#[allow(clippy::too_many_arguments)]
fn torque_derivatives<S: Scalar, M: PlanningModel>(
    model: &M,
    scr: &mut Scratch<Dual<S>>,
    q: &[S],
    dq: &[S],
    ddq: &[S],
    need: [bool; 3],
    closed_form: bool,
) -> TorqueJacobian<S> {
    if closed_form && let Some(j) = model.torque_jacobian_closed_form(q, dq, ddq) {
        return j;
    }
    let n = model.n();
    let zero = c::<S>(0.0);
    let mut t = vec![Dual::new(zero, zero); n];
    let mut r = TorqueJacobian::<S>::zero();
    for which in (0..3).filter(|w| need[*w]) {
        for k in 0..n {
            dir_pass(model, scr, q, dq, ddq, which, k, &mut t);
            for i in 0..n {
                r.t[i] = t[i].re;
                let d = [&mut r.jq, &mut r.jdq, &mut r.jddq];
                d[which][i][k] = t[i].eps;
            }
        }
    }
    r
}

/// Right-hand side of the first-order Euler-Lagrange system (see the module docs).
/// `x` has 4n (position-velocity) or 6n (full, with `eps > 0`) components. The torque
/// derivatives come from the core's closed form when it has one.
fn rhs<S: Scalar, M: PlanningModel>(
    model: &M,
    scr: &mut Scratch<Dual<S>>,
    eps: f64,
    x: &[S],
    out: &mut [S],
) -> bool {
    rhs_with(model, scr, eps, x, out, true)
}

/// [`rhs`], with the closed-form torque derivatives or (`closed_form = false`, for the
/// tests) the dual-number ones.
fn rhs_with<S: Scalar, M: PlanningModel>(
    model: &M,
    scr: &mut Scratch<Dual<S>>,
    eps: f64,
    x: &[S],
    out: &mut [S],
    closed_form: bool,
) -> bool {
    let n = model.n();
    let zero = c::<S>(0.0);
    let q = &x[0..n];
    let dq = &x[n..2 * n];
    // grad of F = |T|^2 with respect to q, dq, ddq: 2 J^T w with w = T (or T* below)
    let grad = |j: &[[S; MAX_PLANNED]; MAX_PLANNED], w: &[S], k: usize| -> S {
        let mut g = zero;
        for i in 0..n {
            g += w[i] * j[i][k];
        }
        g * 2.0
    };
    if eps == 0.0 {
        let p1 = &x[2 * n..3 * n];
        let p2 = &x[3 * n..4 * n];
        // A = dT/dddq and b = T(q, dq, 0)
        let zeros = vec![zero; n];
        let j0 = torque_derivatives(model, scr, q, dq, &zeros, [false, false, true], closed_form);
        let mut a = vec![zero; n * n];
        let mut at = vec![zero; n * n];
        for i in 0..n {
            for k in 0..n {
                a[i * n + k] = j0.jddq[i][k];
                at[i * n + k] = j0.jddq[k][i];
            }
        }
        // T* = A^-T p2 / 2, ddq = A^-1 (T* - b)
        let mut ts: Vec<S> = p2.iter().map(|v| *v * 0.5).collect();
        if !solve_small(&mut at, &mut ts, n) {
            return false;
        }
        let mut ddq: Vec<S> = (0..n).map(|i| ts[i] - j0.t[i]).collect();
        if !solve_small(&mut a, &mut ddq, n) {
            return false;
        }
        let j = torque_derivatives(model, scr, q, dq, &ddq, [true, true, false], closed_form);
        for k in 0..n {
            out[k] = dq[k];
            out[n + k] = ddq[k];
            out[2 * n + k] = grad(&j.jq, &ts, k);
            out[3 * n + k] = grad(&j.jdq, &ts, k) - p1[k];
        }
    } else {
        let ddq = &x[2 * n..3 * n];
        let p1 = &x[3 * n..4 * n];
        let p2 = &x[4 * n..5 * n];
        let p3 = &x[5 * n..6 * n];
        let j = torque_derivatives(model, scr, q, dq, ddq, [true; 3], closed_form);
        for k in 0..n {
            out[k] = dq[k];
            out[n + k] = ddq[k];
            out[2 * n + k] = p3[k] * (0.5 / eps);
            out[3 * n + k] = grad(&j.jq, &j.t, k);
            out[4 * n + k] = grad(&j.jdq, &j.t, k) - p1[k];
            out[5 * n + k] = grad(&j.jddq, &j.t, k) - p2[k];
        }
    }
    out.iter().all(|v| re(v).is_finite())
}

/// RK4 over one segment from `x0` (steps of `h`); returns the end state and, if
/// `samples` is given, pushes every intermediate state.
fn integrate<S: Scalar, M: PlanningModel>(
    model: &M,
    scr: &mut Scratch<Dual<S>>,
    eps: f64,
    x0: &[S],
    h: f64,
    steps: usize,
    mut samples: Option<&mut Vec<Vec<f64>>>,
) -> Option<Vec<S>> {
    let ns = x0.len();
    let zero = c::<S>(0.0);
    let mut x = x0.to_vec();
    let (mut k1, mut k2, mut k3, mut k4) = (
        vec![zero; ns],
        vec![zero; ns],
        vec![zero; ns],
        vec![zero; ns],
    );
    let mut tmp = vec![zero; ns];
    if let Some(s) = samples.as_deref_mut() {
        s.push(x.iter().map(re).collect());
    }
    for _ in 0..steps {
        if !rhs(model, scr, eps, &x, &mut k1) {
            return None;
        }
        for i in 0..ns {
            tmp[i] = x[i] + k1[i] * (0.5 * h);
        }
        if !rhs(model, scr, eps, &tmp, &mut k2) {
            return None;
        }
        for i in 0..ns {
            tmp[i] = x[i] + k2[i] * (0.5 * h);
        }
        if !rhs(model, scr, eps, &tmp, &mut k3) {
            return None;
        }
        for i in 0..ns {
            tmp[i] = x[i] + k3[i] * h;
        }
        if !rhs(model, scr, eps, &tmp, &mut k4) {
            return None;
        }
        for i in 0..ns {
            x[i] += (k1[i] + k2[i] * 2.0 + k3[i] * 2.0 + k4[i]) * (h / 6.0);
        }
        if let Some(s) = samples.as_deref_mut() {
            s.push(x.iter().map(re).collect());
        }
    }
    Some(x)
}

/// End state of a segment and its Jacobian with respect to the start state, by dual
/// numbers seeded on every start component.
fn segment_with_sensitivity<M: PlanningModel, const K: usize>(
    model: &M,
    eps: f64,
    x0: &[f64],
    h: f64,
    steps: usize,
) -> Option<(Vec<f64>, DMatrix<f64>)> {
    type D<const K: usize> = DualSVec64<K>;
    let xs: Vec<D<K>> = (0..K)
        .map(|i| D::<K>::from_re(x0[i]).derivative(i))
        .collect();
    let mut scr = model.scratch::<Dual<D<K>>>();
    let end = integrate(model, &mut scr, eps, &xs, h, steps, None)?;
    let mut jac = DMatrix::zeros(K, K);
    for (i, v) in end.iter().enumerate() {
        let d = v.eps.unwrap_generic(nalgebra::Const::<K>, nalgebra::U1);
        for j in 0..K {
            jac[(i, j)] = d[j];
        }
    }
    Some((end.iter().map(|v| v.re).collect(), jac))
}

fn segment_jac<M: PlanningModel>(
    model: &M,
    eps: f64,
    x0: &[f64],
    h: f64,
    steps: usize,
) -> Result<Option<(Vec<f64>, DMatrix<f64>)>, PlanError> {
    Ok(match x0.len() {
        4 => segment_with_sensitivity::<M, 4>(model, eps, x0, h, steps),
        6 => segment_with_sensitivity::<M, 6>(model, eps, x0, h, steps),
        8 => segment_with_sensitivity::<M, 8>(model, eps, x0, h, steps),
        12 => segment_with_sensitivity::<M, 12>(model, eps, x0, h, steps),
        18 => segment_with_sensitivity::<M, 18>(model, eps, x0, h, steps),
        k => {
            return Err(PlanError::BadInput(format!(
                "indirect method: unsupported state size {k} (1, 2 or 3 planned joints)"
            )));
        }
    })
}

/// Initial guess along a polynomial that meets the boundary conditions (the cubic of
/// the constant-inertia problem for position-velocity; the quintic for eq. (12)): its
/// state and Ostrogradsky momenta at time t, computed exactly with dual numbers in time.
fn guess_state<M: PlanningModel>(model: &M, p: &Problem<M>, eps: f64, t: f64) -> Vec<f64> {
    let n = model.n();
    let tt = p.duration;
    let u = t / tt;
    // s(u) and derivatives up to the 5th (in u)
    let s = if eps == 0.0 {
        [
            3.0 * u * u - 2.0 * u.powi(3),
            6.0 * u - 6.0 * u * u,
            6.0 - 12.0 * u,
            -12.0,
            0.0,
            0.0,
        ]
    } else {
        let (u2, u3, u4, u5) = (u * u, u.powi(3), u.powi(4), u.powi(5));
        [
            10.0 * u3 - 15.0 * u4 + 6.0 * u5,
            30.0 * u2 - 60.0 * u3 + 30.0 * u4,
            60.0 * u - 180.0 * u2 + 120.0 * u3,
            60.0 - 360.0 * u + 360.0 * u2,
            -360.0 + 720.0 * u,
            720.0,
        ]
    };
    let d: Vec<[f64; 6]> = (0..n)
        .map(|i| {
            let dl = p.goal[i] - p.start[i];
            let mut v = [0.0; 6];
            for r in 0..6 {
                v[r] = dl * s[r] / tt.powi(r as i32);
            }
            v[0] += p.start[i];
            v
        })
        .collect();
    // p_(top) and its time derivatives: grad_ddq F(t) as a dual in time
    type T1 = num_dual::Dual64;
    let mut scr = model.scratch::<Dual<T1>>();
    let q: Vec<T1> = d.iter().map(|v| T1::new(v[0], v[1])).collect();
    let dq: Vec<T1> = d.iter().map(|v| T1::new(v[1], v[2])).collect();
    let ddq: Vec<T1> = d.iter().map(|v| T1::new(v[2], v[3])).collect();
    let zero = T1::from_re(0.0);
    let mut tq = vec![Dual::new(zero, zero); n];
    let mut grad = |which: usize| -> Vec<T1> {
        (0..n)
            .map(|k| {
                dir_pass(model, &mut scr, &q, &dq, &ddq, which, k, &mut tq);
                let mut g = zero;
                for i in 0..n {
                    g += tq[i].re * tq[i].eps;
                }
                g * 2.0
            })
            .collect()
    };
    let f_ddq = grad(2);
    let f_dq = grad(1);
    let mut x = Vec::new();
    if eps == 0.0 {
        // p2 = F_ddq, p1 = F_dq - d/dt p2
        x.extend(d.iter().map(|v| v[0]));
        x.extend(d.iter().map(|v| v[1]));
        x.extend((0..n).map(|k| f_dq[k].re - f_ddq[k].eps));
        x.extend((0..n).map(|k| f_ddq[k].re));
    } else {
        // p3 = 2 eps q''', p2 = F_ddq - dp3/dt, p1 = F_dq - dp2/dt exact along the
        // quintic (the time dual carries dF_ddq/dt)
        x.extend(d.iter().map(|v| v[0]));
        x.extend(d.iter().map(|v| v[1]));
        x.extend(d.iter().map(|v| v[2]));
        x.extend((0..n).map(|k| f_dq[k].re - (f_ddq[k].eps - 2.0 * eps * d[k][5])));
        x.extend((0..n).map(|k| f_ddq[k].re - 2.0 * eps * d[k][4]));
        x.extend((0..n).map(|k| 2.0 * eps * d[k][3]));
    }
    x
}

/// Growth rate of the fast modes of the penalised equations at configuration `q` at
/// rest: `sqrt(lambda_max(A^T A) / eps)`, 1/s.
fn fast_rate<M: PlanningModel>(model: &M, q: &[f64], eps: f64) -> f64 {
    let n = model.n();
    let mut scr = model.scratch::<Dual<f64>>();
    let zeros = vec![0.0; n];
    let mut t = vec![Dual::new(0.0, 0.0); n];
    let mut a = DMatrix::<f64>::zeros(n, n);
    for k in 0..n {
        dir_pass(model, &mut scr, q, &zeros, &zeros, 2, k, &mut t);
        for i in 0..n {
            a[(i, k)] = t[i].eps;
        }
    }
    let ata = a.transpose() * &a;
    let lmax = ata.symmetric_eigen().eigenvalues.max().max(0.0);
    (lmax / eps).sqrt()
}

/// Integral of uniformly sampled values (step h): Boole's rule (Simpson plus one
/// Richardson extrapolation) when the interval count is a multiple of 4, else Simpson
/// (even) or the trapezoid rule.
fn integrate_samples(f: &[f64], h: f64) -> f64 {
    let m = f.len() - 1;
    let simpson = |step: usize| -> f64 {
        let k = m / step;
        let mut s = f[0] + f[m];
        for i in 1..k {
            s += if i % 2 == 1 { 4.0 } else { 2.0 } * f[i * step];
        }
        s * h * step as f64 / 3.0
    };
    if m % 4 == 0 && m >= 4 {
        let (s1, s2) = (simpson(1), simpson(2));
        s1 + (s1 - s2) / 15.0
    } else if m % 2 == 0 {
        simpson(1)
    } else {
        let inner: f64 = f[1..m].iter().sum();
        h * (0.5 * (f[0] + f[m]) + inner)
    }
}

/// Multiple shooting at jerk penalty `eps` (0: position-velocity problem) from the
/// state guess `guess(t)`; returns the solution and the full states at the RK4 steps.
fn shoot<M: PlanningModel>(
    p: &Problem<M>,
    opt: &IndirectOptions,
    eps: f64,
    guess: &dyn Fn(f64) -> Vec<f64>,
) -> Result<(Solution, Vec<Vec<f64>>, f64), PlanError> {
    let model = p.model;
    let n = model.n();
    let order = if eps > 0.0 { 3 } else { 2 }; // derivatives fixed at each end
    let ns = 2 * order * n;
    let nk = order * n;
    let tt = p.duration;
    // With the jerk penalty the equations have fast modes e^{+-r t}, r = sqrt(lambda_max(
    // A^T A) / eps) (boundary layers of width 1/r): shooting over a segment amplifies
    // errors by e^{r L}, so segments are kept to r L <= 4 and steps to r h <= 0.5.
    let (m, steps) = if eps > 0.0 {
        let r = fast_rate(model, &p.start, eps);
        let m = opt.segments.max((r * tt / 4.0).ceil() as usize);
        // keep the total step count of the default segmentation, or r h <= 0.5
        let total = opt.segments * opt.steps_per_segment;
        let steps = total
            .div_ceil(m)
            .max((r * tt / (0.5 * m as f64)).ceil() as usize);
        (m, steps)
    } else {
        (opt.segments, opt.steps_per_segment)
    };
    let h = tt / (m * steps) as f64;
    let seg_t = tt / m as f64;
    // unknowns: momenta at 0 (ns - nk), then full states at segment starts
    let nz = (ns - nk) + ns * (m - 1);
    let mut z = vec![0.0; nz];
    let g0 = guess(0.0);
    z[..ns - nk].copy_from_slice(&g0[nk..]);
    for j in 1..m {
        let g = guess(j as f64 * seg_t);
        z[(ns - nk) + (j - 1) * ns..(ns - nk) + j * ns].copy_from_slice(&g);
    }
    let x_start = |z: &[f64], j: usize| -> Vec<f64> {
        if j == 0 {
            let mut x = vec![0.0; ns];
            x[..n].copy_from_slice(&p.start);
            x[nk..].copy_from_slice(&z[..ns - nk]);
            x
        } else {
            z[(ns - nk) + (j - 1) * ns..(ns - nk) + j * ns].to_vec()
        }
    };
    // scale of the momenta for a balanced residual: F ~ T^2, p2 ~ T A
    let residual =
        |z: &[f64], with_jac: bool| -> Result<(DVector<f64>, Option<DMatrix<f64>>), PlanError> {
            let mut r = DVector::zeros(nz);
            let mut jac = if with_jac {
                Some(DMatrix::zeros(nz, nz))
            } else {
                None
            };
            for j in 0..m {
                let x0 = x_start(z, j);
                let (end, sens) = if with_jac {
                    match segment_jac(model, eps, &x0, h, steps)? {
                        Some((e, s)) => (e, Some(s)),
                        None => {
                            return Err(PlanError::Diverged {
                                method: "indirect",
                                time: j as f64 * seg_t,
                            });
                        }
                    }
                } else {
                    let mut scr = model.scratch::<Dual<f64>>();
                    match integrate(model, &mut scr, eps, &x0, h, steps, None) {
                        Some(e) => (e, None),
                        None => {
                            return Err(PlanError::Diverged {
                                method: "indirect",
                                time: j as f64 * seg_t,
                            });
                        }
                    }
                };
                // columns of this segment's start unknowns
                let (col0, cols): (usize, Vec<usize>) = if j == 0 {
                    (0, (nk..ns).collect())
                } else {
                    ((ns - nk) + (j - 1) * ns, (0..ns).collect())
                };
                if j + 1 < m {
                    let row0 = ns * j;
                    let next = x_start(z, j + 1);
                    for i in 0..ns {
                        r[row0 + i] = end[i] - next[i];
                    }
                    if let (Some(jm), Some(s)) = (jac.as_mut(), &sens) {
                        for i in 0..ns {
                            for (ci, &c) in cols.iter().enumerate() {
                                jm[(row0 + i, col0 + ci)] = s[(i, c)];
                            }
                            jm[(row0 + i, (ns - nk) + j * ns + i)] = -1.0;
                        }
                    }
                } else {
                    let row0 = ns * (m - 1);
                    for i in 0..nk {
                        let target = if i < n { p.goal[i] } else { 0.0 };
                        r[row0 + i] = end[i] - target;
                    }
                    if let (Some(jm), Some(s)) = (jac.as_mut(), &sens) {
                        for i in 0..nk {
                            for (ci, &c) in cols.iter().enumerate() {
                                jm[(row0 + i, col0 + ci)] = s[(i, c)];
                            }
                        }
                    }
                }
            }
            Ok((r, jac))
        };
    let mut iterations = 0;
    let (mut r, mut jac) = residual(&z, true)?;
    let mut rnorm = r.amax();
    // convergence relative to the size of the unknowns (momenta can be large numbers)
    let scale = |z: &[f64]| 1.0 + z.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    // Newton's method with exact Jacobians, reused while they still converge fast
    // (simplified Newton: a fresh Jacobian whenever the residual falls by less than
    // half, or the line search fails with an old one).
    let factor = |jm: DMatrix<f64>| jm.lu();
    let mut lu = factor(jac.take().expect("jacobian"));
    let mut fresh = true;
    while rnorm > opt.tolerance * scale(&z) {
        if iterations >= opt.max_iterations {
            return Err(PlanError::NoConvergence {
                method: "indirect",
                iterations,
                residual: rnorm,
            });
        }
        iterations += 1;
        let Some(step) = lu.solve(&(-&r)) else {
            return Err(PlanError::Singular {
                method: "indirect",
                what: "Newton matrix of the shooting residuals",
            });
        };
        // damped Newton: halve the step until the residual decreases
        let mut alpha = 1.0;
        let mut accepted = None;
        for _ in 0..30 {
            let cand: Vec<f64> = z
                .iter()
                .zip(step.iter())
                .map(|(a, b)| a + alpha * b)
                .collect();
            match residual(&cand, false) {
                Ok((rc, _))
                    if rc.amax().is_finite() && rc.norm() < r.norm() * (1.0 - 1e-4 * alpha) =>
                {
                    accepted = Some((cand, rc));
                    break;
                }
                _ => alpha *= 0.5,
            }
        }
        let Some((cand, rc)) = accepted else {
            if !fresh {
                // the old Jacobian failed: take a fresh one here and retry
                let (r2, j2) = residual(&z, true)?;
                r = r2;
                lu = factor(j2.expect("jacobian"));
                fresh = true;
                continue;
            }
            // at the round-off floor the line search cannot improve: accept if close
            if rnorm <= 1e3 * opt.tolerance * scale(&z) {
                break;
            }
            return Err(PlanError::NoConvergence {
                method: "indirect",
                iterations,
                residual: rnorm,
            });
        };
        let ratio = rc.norm() / r.norm();
        z = cand;
        if ratio > 0.5 {
            let (r2, j2) = residual(&z, true)?;
            r = r2;
            lu = factor(j2.expect("jacobian"));
            fresh = true;
        } else {
            r = rc;
            fresh = false;
        }
        rnorm = r.amax();
    }
    // Output: the converged RK4 samples of every segment.
    let mut samples = Vec::new();
    for j in 0..m {
        let x0 = x_start(&z, j);
        let mut seg = Vec::new();
        let mut scr = model.scratch::<Dual<f64>>();
        integrate(model, &mut scr, eps, &x0, h, steps, Some(&mut seg)).ok_or(
            PlanError::Diverged {
                method: "indirect",
                time: j as f64 * seg_t,
            },
        )?;
        if j > 0 {
            seg.remove(0);
        }
        samples.extend(seg);
    }
    // accelerations at the samples: the state (full) or from the right-hand side
    let mut scr = model.scratch::<Dual<f64>>();
    let mut out = vec![0.0; ns];
    let mut qs = Vec::with_capacity(samples.len());
    let mut dqs = Vec::with_capacity(samples.len());
    let mut ddqs = Vec::with_capacity(samples.len());
    for x in &samples {
        rhs(model, &mut scr, eps, x, &mut out);
        qs.push(x[..n].to_vec());
        dqs.push(x[n..2 * n].to_vec());
        ddqs.push(out[n..2 * n].to_vec());
    }
    let mut bres: f64 = 0.0;
    let first = &samples[0];
    let last = samples.last().expect("samples");
    for i in 0..n {
        bres = bres
            .max((first[i] - p.start[i]).abs())
            .max((last[i] - p.goal[i]).abs());
        bres = bres.max(first[n + i].abs()).max(last[n + i].abs());
        if order == 3 {
            bres = bres.max(first[2 * n + i].abs()).max(last[2 * n + i].abs());
        }
    }
    let traj = Sampled::new("energy_optimal_indirect", h, qs, dqs, ddqs)
        .map_err(|e| PlanError::BadInput(e.to_string()))?;
    // J (and the jerk term) on the RK4 grid: Simpson's rule with one Richardson step
    // (Boole's rule, O(h^6)) when the interval count allows, else Simpson or trapezoid.
    let mut s64 = model.scratch::<f64>();
    let mut tm = vec![0.0; n];
    let mut fj = Vec::with_capacity(samples.len());
    let mut fk = Vec::with_capacity(samples.len());
    for (k, x) in samples.iter().enumerate() {
        model.motor_torques(&mut s64, &traj.q[k], &traj.dq[k], &traj.ddq[k], &mut tm);
        fj.push(tm.iter().map(|v| v * v).sum::<f64>());
        fk.push(if order == 3 {
            (0..n)
                .map(|i| (x[5 * n + i] * 0.5 / eps).powi(2))
                .sum::<f64>()
        } else {
            0.0
        });
    }
    let (jv, jerk) = (integrate_samples(&fj, h), integrate_samples(&fk, h));
    let (peak, met) = limit_check(model, &traj, &p.torque_limits);
    let sol = Solution {
        method: "indirect",
        boundary: if eps > 0.0 {
            super::Boundary::Full { jerk_penalty: eps }
        } else {
            super::Boundary::PositionVelocity
        },
        trajectory: traj,
        j: jv,
        objective: jv + eps * jerk,
        iterations,
        boundary_residual: bres,
        max_abs_tm: peak,
        limits_met: met,
        solver_residual: rnorm,
    };
    Ok((sol, samples, h))
}

/// Solve with the indirect method. With the jerk penalty, a continuation in the penalty
/// starts where one shooting segment suffices and halves it per stage down to the
/// requested value, each stage started from the previous solution.
pub fn solve<M: PlanningModel>(
    p: &Problem<M>,
    opt: &IndirectOptions,
) -> Result<Solution, PlanError> {
    check_problem(p)?;
    if opt.segments < 1 || opt.steps_per_segment < 1 {
        return Err(PlanError::BadInput(
            "indirect method: segments and steps must be >= 1".into(),
        ));
    }
    let model = p.model;
    let eps = p.boundary.jerk_penalty();
    if eps == 0.0 {
        return shoot(p, opt, 0.0, &|t| guess_state(model, p, 0.0, t)).map(|x| x.0);
    }
    // fast-mode rate at eps = 1 is sqrt(lambda_max); one segment needs r T <= 8
    let root_lambda = fast_rate(model, &p.start, 1.0);
    let eps0 = (root_lambda * p.duration / 8.0).powi(2);
    if eps >= eps0 {
        return shoot(p, opt, eps, &|t| guess_state(model, p, eps, t)).map(|x| x.0);
    }
    let mut e = eps0;
    let (mut sol, mut samples, mut h) = shoot(p, opt, e, &|t| guess_state(model, p, e, t))?;
    let mut total_iter = sol.iterations;
    while e > eps {
        let e_new = (e / 2.0).max(eps);
        let n = model.n();
        // inside the boundary layers (width sqrt(eps)) the third derivative grows like
        // eps^-1/2, so p3 = 2 eps (third derivative) scales like eps^1/2
        let scale = (e_new / e).sqrt();
        let prev = samples.clone();
        let hp = h;
        let guess = move |t: f64| -> Vec<f64> {
            let x = (t / hp).max(0.0);
            let k = (x.floor() as usize).min(prev.len() - 2);
            let w = (x - k as f64).clamp(0.0, 1.0);
            let mut v: Vec<f64> = prev[k]
                .iter()
                .zip(&prev[k + 1])
                .map(|(a, b)| a + w * (b - a))
                .collect();
            // p3 = 2 eps (third derivative) scales with the penalty
            for v_i in v.iter_mut().skip(5 * n).take(n) {
                *v_i *= scale;
            }
            v
        };
        let r = shoot(p, opt, e_new, &guess)?;
        sol = r.0;
        samples = r.1;
        h = r.2;
        total_iter += sol.iterations;
        e = e_new;
    }
    sol.iterations = total_iter;
    Ok(sol)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::description::Description;
    use crate::drives::Drives;
    use crate::dynamics::core::{CoreKind, RigidCore};
    use crate::dynamics::rnea::Rdm;
    use crate::energy_optimal::RobotModel;
    use crate::rng::SplitMix64;
    use num_dual::Dual64;
    use std::path::PathBuf;

    /// The closed-form right-hand side (used whenever the core has one) against the
    /// dual-number one, in values and, through one more dual number, in the derivatives
    /// that Newton's sensitivities take of it; both boundary kinds. Both are exact, so
    /// they agree to rounding: 1e-9 relative.
    #[test]
    fn closed_form_rhs_matches_dual_number_rhs() {
        let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
        let d = Description::from_file(root.join("robots/palletizer.urdf")).unwrap();
        let dr = Drives::from_file(&root.join("robots/palletizer.drives.toml"), &d).unwrap();
        let core = RigidCore::new(CoreKind::Urdf, Rdm::new(&d).unwrap())
            .unwrap()
            .reduced()
            .unwrap();
        let model = RobotModel::palletizer(&core, &dr, 0.3);
        let mut rng = SplitMix64::new(23);
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()));
        for eps in [0.0, 1e-4] {
            let ns = if eps == 0.0 { 12 } else { 18 };
            for trial in 0..20 {
                let mut x: Vec<f64> = (0..ns).map(|_| rng.range(-3.0, 3.0)).collect();
                x[0] = rng.range(-1.0, 1.0);
                x[1] = rng.range(0.9, 1.6);
                x[2] = x[1] + rng.range(1.0, 2.0);
                for v in x.iter_mut().skip(6) {
                    *v *= 500.0; // momenta and accelerations of a realistic size
                }
                let seed = trial % ns;
                let xd: Vec<Dual64> = x
                    .iter()
                    .enumerate()
                    .map(|(i, v)| Dual64::new(*v, if i == seed { 1.0 } else { 0.0 }))
                    .collect();
                let mut a = vec![Dual64::from_re(0.0); ns];
                let mut b = a.clone();
                let mut scr = model.scratch::<Dual<Dual64>>();
                assert!(
                    model
                        .torque_jacobian_closed_form(&xd[..3], &xd[3..6], &xd[6..9])
                        .is_some()
                );
                assert!(rhs_with(&model, &mut scr, eps, &xd, &mut a, true));
                assert!(rhs_with(&model, &mut scr, eps, &xd, &mut b, false));
                for i in 0..ns {
                    assert!(
                        close(a[i].re, b[i].re),
                        "eps {eps} x{i}: {} vs {}",
                        a[i].re,
                        b[i].re
                    );
                    assert!(
                        close(a[i].eps, b[i].eps),
                        "eps {eps} dx{i}/dx{seed}: {} vs {}",
                        a[i].eps,
                        b[i].eps
                    );
                }
            }
        }
    }
}
