//! The rigid-flexible coupling dynamics model (RFCDM), the paper's eq. (7)-(8),
//! on either rigid core ([`RigidCore`]):
//!
//! ```text
//! T_l = K (theta_m / I - theta_l) + B (dtheta_m / I - dtheta_l)      (link side)
//! M(theta_l) ddtheta_l + C(theta_l, dtheta_l) dtheta_l + G(theta_l) = T_l = K D + B dD
//! T_m = J_m ddtheta_m + T_l / I,   D = theta_m / I - theta_l           (motor side)
//! ```
//!
//! * Forward form ([`forward`]): given the motor angles `theta_m(t)`, integrate the link
//!   side (classical RK4 at a fixed step) and return link angles, `T_l` and `T_m`.
//! * Inverse form ([`inverse`]): given the link trajectory, the rigid core gives
//!   `tau(t) = K D + B dD`; this first-order equation is solved exactly for `D(t)` between
//!   samples (torque linear in between), and `theta_m = I (theta_l + D)`, `T_m` follow.
//!
//! In the rigid limit `K -> infinity`: `D -> 0`, `theta_m = I theta_l` and
//! `T_m = J_m I ddtheta_l + tau / I` (tested).

use crate::drives::Drives;
use crate::dynamics::core::RigidCore;
use crate::dynamics::rnea::RneaWorkspace;
use crate::trajectory::Trajectory;
use nalgebra::{DMatrix, DVector};
use thiserror::Error;

/// Errors of the RFCDM.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum RfcdmError {
    #[error("RFCDM step {0} s must be positive and finite")]
    Step(f64),
    #[error("RFCDM: the trajectory has {traj} joints, the model {model}")]
    Joints { traj: usize, model: usize },
    #[error("RFCDM diverged at t = {time:.4} s on joint {joint} (state {value:e})")]
    Diverged {
        time: f64,
        joint: String,
        value: f64,
    },
    #[error("RFCDM: the mass matrix is singular at t = {time:.4} s")]
    Singular { time: f64 },
}

/// Time series of one RFCDM run, sampled at the output times. Angles rad, rates rad/s,
/// torques N·m.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RfcdmRecord {
    pub t: Vec<f64>,
    /// Link angles and rates (active coordinates).
    pub theta: Vec<Vec<f64>>,
    pub dtheta: Vec<Vec<f64>>,
    /// Motor angles, rates and accelerations (motor side).
    pub theta_m: Vec<Vec<f64>>,
    pub dtheta_m: Vec<Vec<f64>>,
    pub ddtheta_m: Vec<Vec<f64>>,
    /// Reducer deflection `D = theta_m / I - theta_l`, rad (link side).
    pub deflection: Vec<Vec<f64>>,
    /// Reducer output torque `T_l`, link side.
    pub tau_link: Vec<Vec<f64>>,
    /// Motor torque `T_m`, motor side.
    pub t_m: Vec<Vec<f64>>,
}

struct Dyn<'a> {
    core: &'a RigidCore,
    drives: &'a Drives,
    ws: RneaWorkspace<f64>,
    zero: Vec<f64>,
    h: Vec<f64>,
    col: Vec<f64>,
    e: Vec<f64>,
}

impl Dyn<'_> {
    /// Link acceleration for state (q, dq) under reducer torque t_l:
    /// M ddq = t_l - (C dq + G).
    fn accel(&mut self, q: &[f64], dq: &[f64], t_l: &[f64], out: &mut [f64]) -> bool {
        let n = q.len();
        self.core
            .inverse_dynamics_into(&mut self.ws, q, dq, &self.zero, 1.0, &mut self.h);
        let mut m = DMatrix::<f64>::zeros(n, n);
        for j in 0..n {
            self.e.iter_mut().for_each(|x| *x = 0.0);
            self.e[j] = 1.0;
            self.core.inverse_dynamics_into(
                &mut self.ws,
                q,
                &self.zero,
                &self.e,
                0.0,
                &mut self.col,
            );
            for i in 0..n {
                m[(i, j)] = self.col[i];
            }
        }
        let rhs = DVector::from_iterator(n, (0..n).map(|k| t_l[k] - self.h[k]));
        match m.cholesky() {
            Some(ch) => {
                let a = ch.solve(&rhs);
                out.copy_from_slice(a.as_slice());
                true
            }
            None => false,
        }
    }
}

fn spring(drives: &Drives, q: &[f64], dq: &[f64], qm: &[f64], dqm: &[f64], out: &mut [f64]) {
    for (k, d) in drives.iter().enumerate() {
        out[k] =
            d.stiffness() * (qm[k] / d.ratio() - q[k]) + d.damping() * (dqm[k] / d.ratio() - dq[k]);
    }
}

/// Static equilibrium of the link under the prescribed motor angles: the link sags by
/// `D = G(theta) / K` (fixed-point iteration, converges because K is stiff).
pub fn static_link_angles(core: &RigidCore, drives: &Drives, theta_plan: &[f64]) -> Vec<f64> {
    let mut q = theta_plan.to_vec();
    for _ in 0..20 {
        let g = core.gravity(&q);
        for (k, d) in drives.iter().enumerate() {
            q[k] = theta_plan[k] - g[k] / d.stiffness();
        }
    }
    q
}

/// Forward RFCDM: drive the motors along `theta_m = I plan(t)`, integrate the link side
/// with RK4 at step `step` (s) from static equilibrium at rest, and sample every
/// `output_dt` up to `t_end`.
pub fn forward(
    core: &RigidCore,
    drives: &Drives,
    plan: &dyn Trajectory,
    step: f64,
    output_dt: f64,
    t_end: f64,
) -> Result<RfcdmRecord, RfcdmError> {
    let n = core.n();
    if plan.n() != n || drives.len() != n {
        return Err(RfcdmError::Joints {
            traj: plan.n(),
            model: n,
        });
    }
    for s in [step, output_dt, t_end] {
        if !(s.is_finite() && s > 0.0) {
            return Err(RfcdmError::Step(s));
        }
    }
    // integer number of RK4 steps per output sample
    let sub = (output_dt / step).ceil().max(1.0) as usize;
    let h = output_dt / sub as f64;
    let n_out = (t_end / output_dt).round() as usize + 1;
    let mut dy = Dyn {
        core,
        drives,
        ws: RneaWorkspace::new(core.rdm()),
        zero: vec![0.0; n],
        h: vec![0.0; n],
        col: vec![0.0; n],
        e: vec![0.0; n],
    };
    let motor = |t: f64| {
        let (q, dq, ddq) = plan.at(t);
        let qm: Vec<f64> = (0..n).map(|k| drives[k].ratio() * q[k]).collect();
        let dqm: Vec<f64> = (0..n).map(|k| drives[k].ratio() * dq[k]).collect();
        let ddqm: Vec<f64> = (0..n).map(|k| drives[k].ratio() * ddq[k]).collect();
        (qm, dqm, ddqm)
    };
    let (p0, _, _) = plan.at(0.0);
    let mut q = static_link_angles(core, drives, &p0);
    let mut dq = vec![0.0; n];
    let mut rec = RfcdmRecord::default();
    let mut tl = vec![0.0; n];
    let deriv = |dy: &mut Dyn,
                 t: f64,
                 q: &[f64],
                 dq: &[f64],
                 out_a: &mut [f64]|
     -> Result<(), RfcdmError> {
        let (qm, dqm, _) = motor(t);
        let mut tl = vec![0.0; n];
        spring(dy.drives, q, dq, &qm, &dqm, &mut tl);
        if dy.accel(q, dq, &tl, out_a) {
            Ok(())
        } else {
            Err(RfcdmError::Singular { time: t })
        }
    };
    let mut a1 = vec![0.0; n];
    let mut a2 = vec![0.0; n];
    let mut a3 = vec![0.0; n];
    let mut a4 = vec![0.0; n];
    for i in 0..n_out {
        let t = i as f64 * output_dt;
        // record
        let (qm, dqm, ddqm) = motor(t);
        spring(drives, &q, &dq, &qm, &dqm, &mut tl);
        let tm: Vec<f64> = (0..n)
            .map(|k| drives[k].rotor_inertia() * ddqm[k] + tl[k] / drives[k].ratio())
            .collect();
        rec.t.push(t);
        rec.theta.push(q.clone());
        rec.dtheta.push(dq.clone());
        rec.deflection
            .push((0..n).map(|k| qm[k] / drives[k].ratio() - q[k]).collect());
        rec.theta_m.push(qm);
        rec.dtheta_m.push(dqm);
        rec.ddtheta_m.push(ddqm);
        rec.tau_link.push(tl.clone());
        rec.t_m.push(tm);
        if i + 1 == n_out {
            break;
        }
        for s in 0..sub {
            let t0 = t + s as f64 * h;
            deriv(&mut dy, t0, &q, &dq, &mut a1)?;
            let q2: Vec<f64> = (0..n).map(|k| q[k] + 0.5 * h * dq[k]).collect();
            let v2: Vec<f64> = (0..n).map(|k| dq[k] + 0.5 * h * a1[k]).collect();
            deriv(&mut dy, t0 + 0.5 * h, &q2, &v2, &mut a2)?;
            let q3: Vec<f64> = (0..n).map(|k| q[k] + 0.5 * h * v2[k]).collect();
            let v3: Vec<f64> = (0..n).map(|k| dq[k] + 0.5 * h * a2[k]).collect();
            deriv(&mut dy, t0 + 0.5 * h, &q3, &v3, &mut a3)?;
            let q4: Vec<f64> = (0..n).map(|k| q[k] + h * v3[k]).collect();
            let v4: Vec<f64> = (0..n).map(|k| dq[k] + h * a3[k]).collect();
            deriv(&mut dy, t0 + h, &q4, &v4, &mut a4)?;
            for k in 0..n {
                q[k] += h / 6.0 * (dq[k] + 2.0 * v2[k] + 2.0 * v3[k] + v4[k]);
                dq[k] += h / 6.0 * (a1[k] + 2.0 * a2[k] + 2.0 * a3[k] + a4[k]);
            }
            let (qm_next, _, _) = motor(t0 + h);
            for k in 0..n {
                let dev = q[k] - qm_next[k] / drives[k].ratio();
                if !(q[k].is_finite() && dq[k].is_finite()) || dev.abs() > 1.0 {
                    return Err(RfcdmError::Diverged {
                        time: t0 + h,
                        joint: core.rdm().joint_names()[k].clone(),
                        value: if q[k].is_finite() { dev } else { q[k] },
                    });
                }
            }
        }
    }
    Ok(rec)
}

/// Inverse RFCDM: for the link trajectory `plan`, sampled every `output_dt` up to
/// `t_end`, the rigid core's torque `tau = K D + B dD` is met by the deflection D
/// (solved exactly between samples for a torque varying linearly, starting from the
/// static deflection), giving the motor angles, rates, accelerations and `T_m`.
pub fn inverse(
    core: &RigidCore,
    drives: &Drives,
    plan: &dyn Trajectory,
    output_dt: f64,
    t_end: f64,
) -> Result<RfcdmRecord, RfcdmError> {
    let n = core.n();
    if plan.n() != n || drives.len() != n {
        return Err(RfcdmError::Joints {
            traj: plan.n(),
            model: n,
        });
    }
    for s in [output_dt, t_end] {
        if !(s.is_finite() && s > 0.0) {
            return Err(RfcdmError::Step(s));
        }
    }
    let n_out = (t_end / output_dt).round() as usize + 1;
    let mut ws = RneaWorkspace::new(core.rdm());
    let mut tau = vec![0.0; n];
    let mut rec = RfcdmRecord::default();
    let mut taus = Vec::with_capacity(n_out);
    let mut states = Vec::with_capacity(n_out);
    for i in 0..n_out {
        let t = i as f64 * output_dt;
        let (q, dq, ddq) = plan.at(t);
        core.inverse_dynamics_into(&mut ws, &q, &dq, &ddq, 1.0, &mut tau);
        taus.push(tau.clone());
        states.push((q, dq, ddq));
    }
    // D(t): B dD + K D = tau(t). With a = K / B over a sample of length h and tau linear
    // from tau0 to tau1: D(h) = D0 e^{-ah} + particular solution (exact).
    let mut d: Vec<f64> = (0..n).map(|k| taus[0][k] / drives[k].stiffness()).collect();
    let h = output_dt;
    for i in 0..n_out {
        let (q, dq, ddq) = &states[i];
        let mut dd = vec![0.0; n];
        let mut ddd = vec![0.0; n];
        for (k, dr) in drives.iter().enumerate() {
            let slope = if i + 1 < n_out {
                (taus[i + 1][k] - taus[i][k]) / h
            } else {
                (taus[i][k] - taus[i - 1][k]) / h
            };
            if dr.damping() > 0.0 {
                dd[k] = (taus[i][k] - dr.stiffness() * d[k]) / dr.damping();
                ddd[k] = (slope - dr.stiffness() * dd[k]) / dr.damping();
            } else {
                dd[k] = slope / dr.stiffness();
                ddd[k] = 0.0;
            }
        }
        let tl: Vec<f64> = (0..n)
            .map(|k| drives[k].stiffness() * d[k] + drives[k].damping() * dd[k])
            .collect();
        let qm: Vec<f64> = (0..n).map(|k| drives[k].ratio() * (q[k] + d[k])).collect();
        let dqm: Vec<f64> = (0..n)
            .map(|k| drives[k].ratio() * (dq[k] + dd[k]))
            .collect();
        let ddqm: Vec<f64> = (0..n)
            .map(|k| drives[k].ratio() * (ddq[k] + ddd[k]))
            .collect();
        let tm: Vec<f64> = (0..n)
            .map(|k| drives[k].rotor_inertia() * ddqm[k] + tl[k] / drives[k].ratio())
            .collect();
        rec.t.push(i as f64 * h);
        rec.theta.push(q.clone());
        rec.dtheta.push(dq.clone());
        rec.theta_m.push(qm);
        rec.dtheta_m.push(dqm);
        rec.ddtheta_m.push(ddqm);
        rec.deflection.push(d.clone());
        rec.tau_link.push(tl);
        rec.t_m.push(tm);
        if i + 1 < n_out {
            for (k, dr) in drives.iter().enumerate() {
                let t0 = taus[i][k];
                let s = (taus[i + 1][k] - t0) / h;
                if dr.damping() > 0.0 {
                    let a = dr.stiffness() / dr.damping();
                    // particular solution of B D' + K D = t0 + s t: D_p = (t0 + s t)/K - s B / K^2
                    let dp0 =
                        t0 / dr.stiffness() - s * dr.damping() / (dr.stiffness() * dr.stiffness());
                    let dp1 = (t0 + s * h) / dr.stiffness()
                        - s * dr.damping() / (dr.stiffness() * dr.stiffness());
                    d[k] = dp1 + (d[k] - dp0) * (-a * h).exp();
                } else {
                    d[k] = taus[i + 1][k] / dr.stiffness();
                }
            }
        }
    }
    Ok(rec)
}
