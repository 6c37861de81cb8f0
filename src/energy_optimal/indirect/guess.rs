//! Starting points of the shooting: the state and Ostrogradsky momenta along a
//! polynomial that meets the boundary conditions, the interpolated previous solution
//! of the penalty continuation, and the growth rate of the penalised equations' fast
//! modes that sizes segments and steps.

use super::rhs::dir_pass;
use crate::energy_optimal::{PlanningModel, Problem};
use nalgebra::DMatrix;
use num_dual::Dual;

/// `u` (normalised time) => the boundary polynomial `s(u)` and its u-derivatives up to
/// the 5th: the cubic for position-velocity (`eps = 0`), the quintic for eq. (12).
fn profile(eps: f64, u: f64) -> [f64; 6] {
    if eps == 0.0 {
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
    }
}

/// `F_ddq` and `F_dq` (the gradients of `F = |T|^2`) along the polynomial, each as a
/// dual number in time: joint derivatives `d` => (`F_ddq`, `F_dq`) and their time
/// derivatives.
fn gradients_in_time<M: PlanningModel>(
    model: &M,
    d: &[[f64; 6]],
) -> (Vec<num_dual::Dual64>, Vec<num_dual::Dual64>) {
    type T1 = num_dual::Dual64;
    let n = model.n();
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
    (f_ddq, f_dq)
}

/// Initial guess along a polynomial that meets the boundary conditions (the cubic of
/// the constant-inertia problem for position-velocity; the quintic for eq. (12)): its
/// state and Ostrogradsky momenta at time t, computed exactly with dual numbers in time.
pub(super) fn guess_state<M: PlanningModel>(
    model: &M,
    p: &Problem<M>,
    eps: f64,
    t: f64,
) -> Vec<f64> {
    let n = model.n();
    let tt = p.duration;
    let u = t / tt;
    // s(u) and derivatives up to the 5th (in u)
    let s = profile(eps, u);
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
    let (f_ddq, f_dq) = gradients_in_time(model, &d);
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

/// Guess of the next continuation stage: the previous stage's states `prev` (RK4 step
/// `hp`) interpolated linearly in time, with `p3` multiplied by `scale`.
pub(super) fn continuation_guess(
    prev: Vec<Vec<f64>>,
    hp: f64,
    n: usize,
    scale: f64,
) -> impl Fn(f64) -> Vec<f64> {
    move |t: f64| -> Vec<f64> {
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
    }
}

/// Growth rate of the fast modes of the penalised equations at configuration `q` at
/// rest: `sqrt(lambda_max(A^T A) / eps)`, 1/s.
pub(super) fn fast_rate<M: PlanningModel>(model: &M, q: &[f64], eps: f64) -> f64 {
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
