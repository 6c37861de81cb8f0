//! The direct method: the trajectory is the 7th-degree polynomial plus corrections
//!
//! ```text
//! theta_i(t) = poly7_i(t) + sum_j c_ij phi_j(t / T),   phi_j(u) = 4^m u^m (1-u)^m P_j(2u - 1)
//! ```
//!
//! with `P_j` the Legendre polynomials and `m = 2` (position and velocity fixed: the
//! corrections vanish with their first derivative at both ends) or `m = 3` (all of
//! equation (12): also the acceleration). J (equation (10)) is integrated by
//! Gauss-Legendre quadrature and minimised by Levenberg-Marquardt on the residuals
//! `sqrt(w_k) T_m(t_k)` (plus `sqrt(eps w_k) dddtheta(t_k)` with the jerk penalty). The
//! Jacobian is exact: dual numbers through the model give dT_m/d(theta, dtheta,
//! ddtheta), the basis derivatives are analytic. Motor torque limits (equation (11))
//! are enforced at dense check points by an augmented Lagrangian (multiplier updates
//! with a growing penalty weight) until the violation vanishes.

use super::{
    Boundary, MAX_PLANNED, PlanError, PlanningModel, Problem, Solution, TorqueJacobian,
    check_problem, limit_check, torque_jacobians,
};
use crate::trajectory::{Poly7, Sampled};
use nalgebra::{DMatrix, DVector};

/// Options of the direct method.
#[derive(Debug, Clone)]
pub struct DirectOptions {
    /// Basis functions per joint.
    pub basis: usize,
    /// Gauss-Legendre points.
    pub quadrature: usize,
    /// Levenberg-Marquardt iterations per penalty round.
    pub max_iterations: usize,
    /// Stop when the relative decrease of the objective is below this.
    pub tolerance: f64,
    /// Points where the torque limits are checked and penalised.
    pub limit_points: usize,
    /// Sampling of the returned trajectory, s.
    pub output_dt: f64,
}

impl Default for DirectOptions {
    fn default() -> Self {
        DirectOptions {
            basis: 10,
            quadrature: 40,
            max_iterations: 60,
            tolerance: 1e-13,
            limit_points: 200,
            output_dt: 1e-3,
        }
    }
}

/// Gauss-Legendre nodes and weights on [0, 1].
pub fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; n];
    let mut w = vec![0.0; n];
    for i in 0..n {
        // initial guess (Tricomi) then Newton on P_n
        let mut z = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, z);
            for k in 1..n {
                let p2 = ((2 * k + 1) as f64 * z * p1 - k as f64 * p0) / (k + 1) as f64;
                p0 = p1;
                p1 = p2;
            }
            let pn = if n == 0 { 1.0 } else { p1 };
            let pnm1 = p0;
            let dp = n as f64 * (z * pn - pnm1) / (z * z - 1.0);
            let dz = pn / dp;
            z -= dz;
            if dz.abs() < 1e-16 {
                let (mut q0, mut q1) = (1.0, z);
                for k in 1..n {
                    let q2 = ((2 * k + 1) as f64 * z * q1 - k as f64 * q0) / (k + 1) as f64;
                    q0 = q1;
                    q1 = q2;
                }
                let dpz = n as f64 * (z * q1 - q0) / (z * z - 1.0);
                x[i] = 0.5 * (1.0 - z);
                w[i] = 1.0 / ((1.0 - z * z) * dpz * dpz);
                break;
            }
        }
    }
    (x, w)
}

/// Values of the correction basis and its first three u-derivatives at u.
pub fn basis_at(nb: usize, m: i32, u: f64) -> Vec<[f64; 4]> {
    let x = 2.0 * u - 1.0;
    // Legendre P, P', P'', P''' in x by recurrence
    let mut p = vec![[0.0f64; 4]; nb.max(2)];
    p[0] = [1.0, 0.0, 0.0, 0.0];
    p[1] = [x, 1.0, 0.0, 0.0];
    for j in 1..nb.saturating_sub(1) {
        let a = (2 * j + 1) as f64;
        let v = (a * x * p[j][0] - j as f64 * p[j - 1][0]) / (j + 1) as f64;
        let d1 = p[j - 1][1] + a * p[j][0];
        let d2 = p[j - 1][2] + a * p[j][1];
        let d3 = p[j - 1][3] + a * p[j][2];
        p[j + 1] = [v, d1, d2, d3];
    }
    // w(u) = 4^m s^m, s = u (1 - u), s' = 1 - 2u, s'' = -2
    let s = u * (1.0 - u);
    let s1 = 1.0 - 2.0 * u;
    let s2 = -2.0;
    let mf = m as f64;
    let pw = |e: i32| if e < 0 { 0.0 } else { s.powi(e) };
    let scale = 4f64.powi(m);
    let w0 = scale * pw(m);
    let w1 = scale * mf * pw(m - 1) * s1;
    let w2 = scale * (mf * (mf - 1.0) * pw(m - 2) * s1 * s1 + mf * pw(m - 1) * s2);
    let w3 = scale
        * (if m >= 3 {
            mf * (mf - 1.0) * (mf - 2.0) * pw(m - 3) * s1.powi(3)
        } else {
            0.0
        } + 3.0 * mf * (mf - 1.0) * pw(m - 2) * s1 * s2);
    (0..nb)
        .map(|j| {
            let [a, b, c, d] = p[j];
            // d/du = 2 d/dx
            let (b, c, d) = (2.0 * b, 4.0 * c, 8.0 * d);
            [
                w0 * a,
                w1 * a + w0 * b,
                w2 * a + 2.0 * w1 * b + w0 * c,
                w3 * a + 3.0 * w2 * b + 3.0 * w1 * c + w0 * d,
            ]
        })
        .collect()
}

/// The trajectory of a coefficient vector: poly7 plus the corrections.
#[derive(Debug, Clone)]
pub struct BasisTrajectory {
    pub poly7: Poly7,
    pub coeffs: Vec<f64>,
    pub nb: usize,
    pub m: i32,
}

impl BasisTrajectory {
    /// q, dq, ddq, dddq of every joint at time t.
    pub fn state(&self, t: f64, out: &mut [[f64; 4]]) {
        let u = (t / self.poly7.duration).clamp(0.0, 1.0);
        self.state_with(u, &basis_at(self.nb, self.m, u), out);
    }

    /// As [`Self::state`] at normalised time u, with the basis values `b` at u given.
    pub fn state_with(&self, u: f64, b: &[[f64; 4]], out: &mut [[f64; 4]]) {
        let tt = self.poly7.duration;
        let pr = Poly7::profile(u);
        let n = self.poly7.start.len();
        for i in 0..n {
            let d = self.poly7.goal[i] - self.poly7.start[i];
            let mut v = [
                self.poly7.start[i] + d * pr[0],
                d * pr[1],
                d * pr[2],
                d * pr[3],
            ];
            for (j, bj) in b.iter().enumerate() {
                let cij = self.coeffs[i * self.nb + j];
                for r in 0..4 {
                    v[r] += cij * bj[r];
                }
            }
            out[i] = [v[0], v[1] / tt, v[2] / (tt * tt), v[3] / (tt * tt * tt)];
        }
    }

    /// Sample at `dt` into a [`Sampled`] trajectory.
    pub fn sample(&self, name: &str, dt: f64) -> Sampled {
        let tt = self.poly7.duration;
        let steps = (tt / dt).round().max(1.0) as usize;
        let h = tt / steps as f64;
        let n = self.poly7.start.len();
        let mut st = vec![[0.0; 4]; n];
        let (mut q, mut dq, mut ddq) = (vec![], vec![], vec![]);
        for k in 0..=steps {
            self.state(k as f64 * h, &mut st);
            q.push(st.iter().map(|s| s[0]).collect());
            dq.push(st.iter().map(|s| s[1]).collect());
            ddq.push(st.iter().map(|s| s[2]).collect());
        }
        Sampled::new(name, h, q, dq, ddq).expect("consistent samples")
    }
}

/// The optimum as basis coefficients (no sampling): what the pick-point search needs.
#[derive(Debug, Clone)]
pub struct Coefficients {
    pub traj: BasisTrajectory,
    /// J by quadrature, N²·m²·s.
    pub j: f64,
    /// J plus the jerk penalty term.
    pub objective: f64,
    pub iterations: usize,
    pub grad_norm: f64,
}

/// Solve with the direct method and return the coefficients. Torque limits, when
/// given, are enforced at `opt.limit_points` uniformly spaced check points.
pub fn solve_coefficients<M: PlanningModel>(
    p: &Problem<M>,
    opt: &DirectOptions,
    warm: Option<&[f64]>,
) -> Result<Coefficients, PlanError> {
    check_problem(p)?;
    if opt.basis < 1 || opt.quadrature < 4 {
        return Err(PlanError::BadInput(
            "direct method: basis >= 1 and quadrature >= 4".into(),
        ));
    }
    let model = p.model;
    let n = model.n();
    let nb = opt.basis;
    let np = n * nb;
    let tt = p.duration;
    let m = match p.boundary {
        Boundary::PositionVelocity => 2,
        Boundary::Full { .. } => 3,
    };
    let eps = p.boundary.jerk_penalty();
    let poly7 =
        Poly7::new(&p.start, &p.goal, tt).map_err(|e| PlanError::BadInput(e.to_string()))?;
    let (nodes, weights) = gauss_legendre(opt.quadrature);
    let qb: Vec<Vec<[f64; 4]>> = nodes.iter().map(|&u| basis_at(nb, m, u)).collect();
    let lp: Vec<f64> = (0..opt.limit_points)
        .map(|i| (i as f64 + 0.5) / opt.limit_points as f64)
        .collect();
    let lb: Vec<Vec<[f64; 4]>> = lp.iter().map(|&u| basis_at(nb, m, u)).collect();
    let mut traj = BasisTrajectory {
        poly7: poly7.clone(),
        coeffs: match warm {
            Some(w) if w.len() == np => w.to_vec(),
            _ => vec![0.0; np],
        },
        nb,
        m,
    };
    let mut scratch = model.scratch::<num_dual::Dual64>();
    let mut scratch_f = model.scratch::<f64>();
    let limits = p.torque_limits.clone();
    let h_lim = tt / opt.limit_points as f64;
    // Residuals and Jacobian at the current coefficients.
    let assemble = |traj: &BasisTrajectory,
                    rho: f64,
                    mu: &[f64],
                    scratch: &mut super::Scratch<num_dual::Dual64>,
                    scratch_f: &mut super::Scratch<f64>,
                    with_jac: bool|
     -> (DVector<f64>, DMatrix<f64>, f64, f64) {
        let nq = nodes.len();
        let jerk_rows = if eps > 0.0 { nq * n } else { 0 };
        // limit rows only while the penalty is on (rho = 0: first round, unconstrained)
        let lim_rows = if limits.is_some() && rho > 0.0 {
            lp.len() * n
        } else {
            0
        };
        let rows = nq * n + jerk_rows + lim_rows;
        let mut r = DVector::zeros(rows);
        let mut jac = if with_jac {
            DMatrix::zeros(rows, np)
        } else {
            DMatrix::zeros(0, 0)
        };
        let mut st = vec![[0.0; 4]; n];
        let mut jsum = 0.0;
        let mut jerk_sum = 0.0;
        let point = |u: f64, b: &Vec<[f64; 4]>, st: &mut Vec<[f64; 4]>| traj.state_with(u, b, st);
        let fill = |row0: usize,
                    sw: f64,
                    u: f64,
                    b: &Vec<[f64; 4]>,
                    st: &mut Vec<[f64; 4]>,
                    mode: u8,
                    r: &mut DVector<f64>,
                    jac: &mut DMatrix<f64>,
                    scratch: &mut super::Scratch<num_dual::Dual64>,
                    scratch_f: &mut super::Scratch<f64>,
                    shift: &[f64]| {
            point(u, b, st);
            let mut q = [0.0; MAX_PLANNED];
            let mut dq = [0.0; MAX_PLANNED];
            let mut ddq = [0.0; MAX_PLANNED];
            for i in 0..n {
                q[i] = st[i][0];
                dq[i] = st[i][1];
                ddq[i] = st[i][2];
            }
            let (q, dq, ddq) = (&q[..n], &dq[..n], &ddq[..n]);
            // plain torques first; derivatives only where a Jacobian row is needed
            let mut t = [0.0; MAX_PLANNED];
            model.motor_torques(scratch_f, q, dq, ddq, &mut t[..n]);
            // augmented-Lagrangian limit rows: active where |T| - L + mu / rho > 0
            let violated = mode == 1 && {
                let l = limits.as_ref().expect("limit rows only with limits");
                (0..n).any(|i| t[i].abs() - l[i] + shift[i] > 0.0)
            };
            let derivs = if with_jac && (mode == 0 || violated) {
                Some(torque_jacobians(model, scratch, q, dq, ddq))
            } else {
                None
            };
            for i in 0..n {
                let (val, sign) = match mode {
                    0 => (t[i], 1.0),
                    _ => {
                        let l = limits.as_ref().unwrap()[i];
                        let v = t[i].abs() - l + shift[i];
                        if v > 0.0 {
                            (v, t[i].signum())
                        } else {
                            (0.0, 0.0)
                        }
                    }
                };
                r[row0 + i] = sw * val;
                if let (Some(TorqueJacobian { jq, jdq, jddq, .. }), true) = (&derivs, sign != 0.0) {
                    for l in 0..n {
                        for (j, bj) in b.iter().enumerate() {
                            let d = jq[i][l] * bj[0]
                                + jdq[i][l] * bj[1] / tt
                                + jddq[i][l] * bj[2] / (tt * tt);
                            jac[(row0 + i, l * nb + j)] = sw * sign * d;
                        }
                    }
                }
            }
            t
        };
        let zero_shift = [0.0; MAX_PLANNED];
        for (k, (&u, b)) in nodes.iter().zip(&qb).enumerate() {
            let w = weights[k] * tt;
            let t = fill(
                k * n,
                w.sqrt(),
                u,
                b,
                &mut st,
                0,
                &mut r,
                &mut jac,
                scratch,
                scratch_f,
                &zero_shift,
            );
            jsum += w * t.iter().map(|x| x * x).sum::<f64>();
            if eps > 0.0 {
                let sw = (eps * w).sqrt();
                for i in 0..n {
                    let row = nq * n + k * n + i;
                    r[row] = sw * st[i][3];
                    jerk_sum += w * st[i][3] * st[i][3];
                    if with_jac {
                        for (j, bj) in b.iter().enumerate() {
                            jac[(row, i * nb + j)] = sw * bj[3] / (tt * tt * tt);
                        }
                    }
                }
            }
        }
        let shift_all: Vec<f64> = mu
            .iter()
            .map(|m| if rho > 0.0 { m / rho } else { 0.0 })
            .collect();
        if lim_rows > 0 {
            let sw = (rho * h_lim).sqrt();
            for (k, (&u, b)) in lp.iter().zip(&lb).enumerate() {
                fill(
                    nq * n + jerk_rows + k * n,
                    sw,
                    u,
                    b,
                    &mut st,
                    1,
                    &mut r,
                    &mut jac,
                    scratch,
                    scratch_f,
                    &shift_all[k * n..(k + 1) * n],
                );
            }
        }
        (r, jac, jsum, jsum + eps * jerk_sum)
    };
    let mut total_iter = 0;
    // Motor torque limits (eq. (11)) by an augmented Lagrangian over the check points:
    // rows sqrt(rho h) max(0, |T| - L + mu / rho), multipliers mu >= 0 updated after
    // each inner solve. Its optimum does not depend on the starting point (a plain
    // quadratic penalty's does, through the final weight).
    let mut rho = 0.0;
    let mut mu = vec![0.0; lp.len() * n];
    let mut outer_left = if limits.is_some() { 40 } else { 1 };
    let mut grad_norm = f64::INFINITY;
    let mut last_j;
    let (mut prev_j, mut prev_viol) = (f64::INFINITY, f64::INFINITY);
    loop {
        // a warm start is usually close: start almost undamped (Gauss-Newton)
        let mut lambda = if warm.is_some() { 1e-9 } else { 1e-4 };
        let (mut r, mut jac, mut jv, _) =
            assemble(&traj, rho, &mu, &mut scratch, &mut scratch_f, true);
        let mut cost = r.norm_squared();
        last_j = jv;
        for _ in 0..opt.max_iterations {
            total_iter += 1;
            let jtj = jac.transpose() * &jac;
            let g = jac.transpose() * &r;
            grad_norm = g.amax();
            let mut accepted = false;
            for _try in 0..12 {
                let mut a = jtj.clone();
                for d in 0..np {
                    a[(d, d)] += lambda * (jtj[(d, d)] + 1e-12 * (1.0 + jtj[(d, d)]));
                }
                let Some(ch) = a.cholesky() else {
                    lambda *= 10.0;
                    continue;
                };
                let step = ch.solve(&(-&g));
                let mut cand = traj.clone();
                for d in 0..np {
                    cand.coeffs[d] += step[d];
                }
                let (r2, _, _, _) = assemble(&cand, rho, &mu, &mut scratch, &mut scratch_f, false);
                let c2 = r2.norm_squared();
                if c2.is_finite() && c2 <= cost {
                    let rel = (cost - c2) / cost.max(1e-300);
                    traj = cand;
                    let (r3, j3, jv3, _) =
                        assemble(&traj, rho, &mu, &mut scratch, &mut scratch_f, true);
                    r = r3;
                    jac = j3;
                    jv = jv3;
                    last_j = jv;
                    cost = c2;
                    lambda = (lambda * 0.3).max(1e-15);
                    accepted = rel > opt.tolerance;
                    break;
                }
                lambda *= 10.0;
            }
            if !accepted {
                break;
            }
        }
        let Some(l) = &limits else { break };
        let gaps = limit_gaps(model, &traj, &lp, l, &mut scratch_f);
        // largest violation relative to the limit
        let viol = gaps
            .iter()
            .enumerate()
            .map(|(idx, g)| (g / l[idx % n]).max(0.0))
            .fold(0.0, f64::max);
        outer_left -= 1;
        if rho == 0.0 {
            if viol <= 1e-6 {
                break; // the unconstrained optimum respects the limits
            }
            rho = 1e3;
        } else {
            for (m, g) in mu.iter_mut().zip(&gaps) {
                *m = (*m + rho * g).max(0.0);
            }
            let converged = viol <= 1e-5 && (last_j - prev_j).abs() <= 1e-9 * last_j.abs();
            if converged {
                break;
            }
            if viol > 0.25 * prev_viol {
                rho *= 4.0;
            }
        }
        if outer_left == 0 {
            if viol > 0.005 {
                let peak = peak_on(model, &traj, &lp, &mut scratch_f);
                let (k, ratio) = peak
                    .iter()
                    .enumerate()
                    .map(|(k, x)| (k, x / l[k]))
                    .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
                return Err(PlanError::LimitsInfeasible {
                    joint: k + 1,
                    needed: ratio * l[k],
                    limit: l[k],
                });
            }
            break;
        }
        prev_j = last_j;
        prev_viol = viol;
    }
    if !grad_norm.is_finite() {
        return Err(PlanError::NoConvergence {
            method: "direct",
            iterations: total_iter,
            residual: grad_norm,
        });
    }
    let (_, _, _, obj) = assemble(&traj, 0.0, &mu, &mut scratch, &mut scratch_f, false);
    Ok(Coefficients {
        traj,
        j: last_j,
        objective: obj,
        iterations: total_iter,
        grad_norm,
    })
}

/// Motor torques T_m (N·m, motor side) at each of the normalised times `us`, handed to
/// `f` in order.
fn torques_on<M: PlanningModel>(
    model: &M,
    traj: &BasisTrajectory,
    us: &[f64],
    s: &mut super::Scratch<f64>,
    mut f: impl FnMut(&[f64]),
) {
    let n = model.n();
    let mut st = vec![[0.0; 4]; n];
    let (mut q, mut dq, mut ddq) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut t = vec![0.0; n];
    for &u in us {
        traj.state(u * traj.poly7.duration, &mut st);
        for i in 0..n {
            q[i] = st[i][0];
            dq[i] = st[i][1];
            ddq[i] = st[i][2];
        }
        model.motor_torques(s, &q, &dq, &ddq, &mut t);
        f(&t);
    }
}

/// `|T_m| - L` at the normalised times `us`, point-major (`k * n + joint`).
fn limit_gaps<M: PlanningModel>(
    model: &M,
    traj: &BasisTrajectory,
    us: &[f64],
    l: &[f64],
    s: &mut super::Scratch<f64>,
) -> Vec<f64> {
    let mut out = Vec::with_capacity(us.len() * model.n());
    torques_on(model, traj, us, s, |t| {
        out.extend(t.iter().zip(l).map(|(t, l)| t.abs() - l))
    });
    out
}

/// Largest |T_m| per joint at the normalised times `us`.
fn peak_on<M: PlanningModel>(
    model: &M,
    traj: &BasisTrajectory,
    us: &[f64],
    s: &mut super::Scratch<f64>,
) -> Vec<f64> {
    let mut peak = vec![0.0f64; model.n()];
    torques_on(model, traj, us, s, |t| {
        for (p, t) in peak.iter_mut().zip(t) {
            *p = p.max(t.abs());
        }
    });
    peak
}

/// Solve with the direct method. `warm` is an optional coefficient vector (joint-major,
/// `basis` per joint) to start from. Returns the solution (sampled at
/// `opt.output_dt`, limits checked there) and its coefficients.
pub fn solve<M: PlanningModel>(
    p: &Problem<M>,
    opt: &DirectOptions,
    warm: Option<&[f64]>,
) -> Result<(Solution, Vec<f64>), PlanError> {
    let c = solve_coefficients(p, opt, warm)?;
    let model = p.model;
    let n = model.n();
    let tt = p.duration;
    let m = c.traj.m;
    let traj = c.traj;
    let limits = p.torque_limits.clone();
    let sampled = traj.sample("energy_optimal_direct", opt.output_dt);
    let (peak, met) = limit_check(model, &sampled, &limits);
    // boundary residual: exact by construction up to round-off; measure it
    let mut st = vec![[0.0; 4]; n];
    let mut bres: f64 = 0.0;
    for (t, target) in [(0.0, &p.start), (tt, &p.goal)] {
        traj.state(t, &mut st);
        for i in 0..n {
            bres = bres.max((st[i][0] - target[i]).abs()).max(st[i][1].abs());
            if m == 3 {
                bres = bres.max(st[i][2].abs());
            }
        }
    }
    let (last_j, obj, total_iter, grad_norm) = (c.j, c.objective, c.iterations, c.grad_norm);
    let coeffs = traj.coeffs.clone();
    Ok((
        Solution {
            method: "direct",
            boundary: p.boundary,
            trajectory: sampled,
            j: last_j,
            objective: obj,
            iterations: total_iter,
            boundary_residual: bres,
            max_abs_tm: peak,
            limits_met: met,
            solver_residual: grad_norm,
        },
        coeffs,
    ))
}
