//! The right-hand side of the first-order Euler-Lagrange system, eq. (16): the motor
//! torques and their derivatives (closed form or dual numbers), the momenta's
//! derivatives of eq. (14) and, without the jerk penalty, the accelerations recovered
//! from the top momentum. Generic over the scalar, so that the shooting sensitivities
//! differentiate it once more.

use crate::dynamics::scalar::{Scalar, c, re};
use crate::energy_optimal::{MAX_PLANNED, PlanningModel, Scratch, TorqueJacobian};
use num_dual::Dual;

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
pub(super) fn dir_pass<S: Scalar, M: PlanningModel>(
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

/// Component k of the gradient of F = |T|^2 with respect to q, dq or ddq: `2 J^T w`
/// with `w = T` (or `T*` without the penalty).
fn grad<S: Scalar>(j: &[[S; MAX_PLANNED]; MAX_PLANNED], w: &[S], k: usize, n: usize) -> S {
    let mut g = c::<S>(0.0);
    for i in 0..n {
        g += w[i] * j[i][k];
    }
    g * 2.0
}

/// Right-hand side of the first-order Euler-Lagrange system (see the module docs).
/// `x` has 4n (position-velocity) or 6n (full, with `eps > 0`) components. The torque
/// derivatives come from the core's closed form when it has one.
pub(super) fn rhs<S: Scalar, M: PlanningModel>(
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
pub(super) fn rhs_with<S: Scalar, M: PlanningModel>(
    model: &M,
    scr: &mut Scratch<Dual<S>>,
    eps: f64,
    x: &[S],
    out: &mut [S],
    closed_form: bool,
) -> bool {
    if eps == 0.0 {
        if !rhs_position_velocity(model, scr, x, out, closed_form) {
            return false;
        }
    } else {
        rhs_full(model, scr, eps, x, out, closed_form);
    }
    out.iter().all(|v| re(v).is_finite())
}

/// Position-velocity system, `x = (q, dq, p1, p2)` => `dx/dt`; false where `A` is
/// singular. `T* = A^-T p2 / 2`, `ddq = A^-1 (T* - b)` with `A = dT/dddq` and
/// `b = T(q, dq, 0)`.
fn rhs_position_velocity<S: Scalar, M: PlanningModel>(
    model: &M,
    scr: &mut Scratch<Dual<S>>,
    x: &[S],
    out: &mut [S],
    closed_form: bool,
) -> bool {
    let n = model.n();
    let zero = c::<S>(0.0);
    let q = &x[0..n];
    let dq = &x[n..2 * n];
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
        out[2 * n + k] = grad(&j.jq, &ts, k, n);
        out[3 * n + k] = grad(&j.jdq, &ts, k, n) - p1[k];
    }
    true
}

/// Full system with the jerk penalty, `x = (q, dq, ddq, p1, p2, p3)` => `dx/dt`.
fn rhs_full<S: Scalar, M: PlanningModel>(
    model: &M,
    scr: &mut Scratch<Dual<S>>,
    eps: f64,
    x: &[S],
    out: &mut [S],
    closed_form: bool,
) {
    let n = model.n();
    let q = &x[0..n];
    let dq = &x[n..2 * n];
    let ddq = &x[2 * n..3 * n];
    let p1 = &x[3 * n..4 * n];
    let p2 = &x[4 * n..5 * n];
    let p3 = &x[5 * n..6 * n];
    let j = torque_derivatives(model, scr, q, dq, ddq, [true; 3], closed_form);
    for k in 0..n {
        out[k] = dq[k];
        out[n + k] = ddq[k];
        out[2 * n + k] = p3[k] * (0.5 / eps);
        out[3 * n + k] = grad(&j.jq, &j.t, k, n);
        out[4 * n + k] = grad(&j.jdq, &j.t, k, n) - p1[k];
        out[5 * n + k] = grad(&j.jddq, &j.t, k, n) - p2[k];
    }
}
