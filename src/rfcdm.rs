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
//!
//! Both forms poll [`crate::interrupt`] once per output sample and stop with
//! [`RfcdmError::Interrupted`] when a stop was asked for.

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
    /// The static link equilibrium did not reach [`StaticSolve::rtol`] within
    /// [`StaticSolve::max_iterations`]; `residual` is `K D - G` of the worst joint, N·m.
    #[error(
        "RFCDM static equilibrium at t = {t:.4} s: joint {joint} keeps a residual K D - G = {residual:.3e} N·m (tolerance {tolerance:.3e} N·m) after {iterations} iterations"
    )]
    NoConvergence {
        t: f64,
        joint: String,
        residual: f64,
        tolerance: f64,
        iterations: usize,
    },
    /// `t_end / output_dt` gives too few samples for the form (inverse: 2, for the torque
    /// slope) or more than [`MAX_SAMPLES`].
    #[error(
        "RFCDM {form} form: t_end = {t_end} s at output_dt = {output_dt} s gives {samples} samples, outside {min}..={max}"
    )]
    Samples {
        form: &'static str,
        t_end: f64,
        output_dt: f64,
        samples: f64,
        min: usize,
        max: usize,
    },
    /// A [`StaticSolve`] out of range: `rtol` must be finite and `>= 0`, `max_iterations`
    /// at least 1 and at least `min_iterations`.
    #[error("RFCDM static solve settings out of range: {0:?}")]
    Solve(StaticSolve),
    /// A stop was asked for ([`crate::interrupt`]); polled once per output sample.
    #[error("RFCDM interrupted at t = {time:.4} s")]
    Interrupted { time: f64 },
}

/// Most samples one RFCDM run may record (as the virtual prototype's limit).
pub const MAX_SAMPLES: usize = 10_000_000;

/// Stopping rule of the static link equilibrium [`static_link_angles`], the fixed point
/// `theta = theta_plan - G(theta) / K` (a contraction with factor about
/// `|dG/dtheta| / K`, 3e-4 on the shipped drives).
///
/// Converged when every joint's torque residual `|K_k D_k - G_k(theta)|` (N·m) is at most
/// `rtol max_j |G_j(theta)| + 64 eps K_k (1 + |theta_plan_k|)`: relative to the gravity
/// load, the torque scale the equilibrium balances (so the rule does not depend on units
/// or on the robot's size), with a floor at the rounding of `K D` (`D` is the difference
/// of two angles of order `theta_plan`, known to a few `eps |theta_plan|`, times `K`);
/// on the shipped drives the floor, about 4e-7 N·m, is the binding term.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StaticSolve {
    /// Relative tolerance (default 1e-12: far below any torque of interest, 2e-9 N·m of
    /// the shipped robot's 1.8 kN·m gravity load).
    pub rtol: f64,
    /// Iterations always taken before the check (default 20, the fixed count of earlier
    /// versions: their results are kept bit for bit).
    pub min_iterations: usize,
    /// Cap; reaching it unconverged is [`RfcdmError::NoConvergence`] (default 200).
    pub max_iterations: usize,
}

impl Default for StaticSolve {
    fn default() -> Self {
        StaticSolve {
            rtol: 1e-12,
            min_iterations: 20,
            max_iterations: 200,
        }
    }
}

impl StaticSolve {
    fn validate(&self) -> Result<(), RfcdmError> {
        let rtol = self.rtol.is_finite() && self.rtol >= 0.0;
        let cap = self.max_iterations >= self.min_iterations.max(1);
        if rtol && cap {
            Ok(())
        } else {
            Err(RfcdmError::Solve(*self))
        }
    }
}

// t_end / output_dt => the number of samples (rounded, + 1), unless outside min..=MAX
fn sample_count(
    form: &'static str,
    t_end: f64,
    output_dt: f64,
    min: usize,
) -> Result<usize, RfcdmError> {
    let samples = (t_end / output_dt).round() + 1.0;
    if !(samples >= min as f64 && samples <= MAX_SAMPLES as f64) {
        return Err(RfcdmError::Samples {
            form,
            t_end,
            output_dt,
            samples,
            min,
            max: MAX_SAMPLES,
        });
    }
    Ok(samples as usize)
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

/// Static equilibrium of the link under the prescribed motor angles `I theta_plan` (the
/// plan sampled at `t`, which only labels errors): the link sags by `D = G(theta) / K`.
/// Fixed-point iteration to the tolerance of `solve` ([`StaticSolve`]), at least
/// `solve.min_iterations`, at most `solve.max_iterations`.
pub fn static_link_angles(
    core: &RigidCore,
    drives: &Drives,
    theta_plan: &[f64],
    t: f64,
    solve: &StaticSolve,
) -> Result<Vec<f64>, RfcdmError> {
    solve.validate()?;
    let mut q = theta_plan.to_vec();
    let mut g = core.gravity(&q);
    let mut worst = (0, f64::NAN, 0.0);
    let mut iterations = 0;
    for it in 1..=solve.max_iterations {
        iterations = it;
        for (k, d) in drives.iter().enumerate() {
            q[k] = theta_plan[k] - g[k] / d.stiffness();
        }
        g = core.gravity(&q);
        if it < solve.min_iterations {
            continue;
        }
        worst = worst_residual(drives, theta_plan, &q, &g, solve.rtol);
        if worst.1.abs() <= worst.2 {
            return Ok(q);
        }
        if !worst.1.is_finite() {
            break;
        }
    }
    Err(RfcdmError::NoConvergence {
        t,
        joint: core.rdm().joint_names()[worst.0].clone(),
        residual: worst.1,
        tolerance: worst.2,
        iterations,
    })
}

// iterate, gravity there => the joint whose residual `K D - G` is largest against its
// tolerance (see [`StaticSolve`]): (joint, residual N·m, tolerance N·m); a non-finite
// residual is the worst
fn worst_residual(
    drives: &Drives,
    theta_plan: &[f64],
    q: &[f64],
    g: &[f64],
    rtol: f64,
) -> (usize, f64, f64) {
    let load = g.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    let mut worst: (usize, f64, f64) = (0, 0.0, 1.0);
    for (k, d) in drives.iter().enumerate() {
        let r = d.stiffness() * (theta_plan[k] - q[k]) - g[k];
        let tol = rtol * load + 64.0 * f64::EPSILON * d.stiffness() * (1.0 + theta_plan[k].abs());
        if !r.is_finite() {
            return (k, r, tol);
        }
        if r.abs() / tol > worst.1.abs() / worst.2 {
            worst = (k, r, tol);
        }
    }
    worst
}

/// Forward RFCDM: drive the motors along `theta_m = I plan(t)`, integrate the link side
/// with RK4 at step `step` (s) from static equilibrium at rest ([`StaticSolve`] default),
/// and sample every `output_dt` up to `t_end` (`round(t_end / output_dt) + 1` samples).
pub fn forward(
    core: &RigidCore,
    drives: &Drives,
    plan: &dyn Trajectory,
    step: f64,
    output_dt: f64,
    t_end: f64,
) -> Result<RfcdmRecord, RfcdmError> {
    let solve = StaticSolve::default();
    forward_with(core, drives, plan, step, output_dt, t_end, &solve)
}

/// [`forward`] with the stopping rule of the starting equilibrium.
pub fn forward_with(
    core: &RigidCore,
    drives: &Drives,
    plan: &dyn Trajectory,
    step: f64,
    output_dt: f64,
    t_end: f64,
    solve: &StaticSolve,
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
    let n_out = sample_count("forward", t_end, output_dt, 1)?;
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
    let mut q = static_link_angles(core, drives, &p0, 0.0, solve)?;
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
        if crate::interrupt::requested() {
            return Err(RfcdmError::Interrupted { time: t });
        }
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
/// static deflection), giving the motor angles, rates, accelerations and `T_m`. Needs
/// `round(t_end / output_dt) + 1 >= 2` samples (one sample has no torque slope):
/// otherwise [`RfcdmError::Samples`].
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
    // two samples at least: the last one's torque slope is that of the interval before it
    let n_out = sample_count("inverse", t_end, output_dt, 2)?;
    let mut ws = RneaWorkspace::new(core.rdm());
    let mut tau = vec![0.0; n];
    let mut rec = RfcdmRecord::default();
    let mut taus = Vec::with_capacity(n_out);
    let mut states = Vec::with_capacity(n_out);
    for i in 0..n_out {
        let t = i as f64 * output_dt;
        if crate::interrupt::requested() {
            return Err(RfcdmError::Interrupted { time: t });
        }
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
