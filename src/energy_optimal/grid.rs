//! The grid energy of a planned motion: the drive model of `crate::drives` (copper,
//! inverter, DC bus, supply, standby, regeneration policy) along the planner's rigid
//! model, with the nominal motor friction. It is the objective `grid_energy` of the
//! direct method, and the model-side grid energy of any trajectory.
//!
//! Per planned joint, with `w = I dtheta` the motor speed and `T_r` the rigid model's
//! motor torque (eq. (10)'s `T_m`):
//!
//! ```text
//! T_m   = T_r + f_v w + f_c sgn(w)                 motor torque with the friction estimate
//! P_el  = T_m w + 3 R (T_m / k_t)^2 + a |i| + b i^2
//! P_bus = sum P_el          P_grid = bus policy of P_bus (drives::electrics)
//! E_grid = integral P_grid dt
//! ```
//!
//! Joint 4 (held, or following joint 1 to keep the box's yaw) is not among the planned
//! joints but its drive is on the same bus: a model built by [`GridModel::of_model`]
//! includes the planning model's dependent joints ([`PlanningModel::dependents`]) with
//! their rigid motor torque from the same inverse dynamics (the 4th row of the RNEA or of
//! the closed form, `T_m4 = J_m4 I4 ddtheta4 + tau4 / I4`), their link rate
//! (`dtheta4 = -dtheta1` with the yaw kept, 0 held), rotor inertia, friction estimate,
//! copper and inverter, as for the planned joints. With the yaw kept the flange does not
//! turn about the vertical, so `tau4` is about zero and joint 4 draws its rotor's
//! inertia, its friction and the losses of that torque; held, it draws the losses of the
//! torque that keeps the flange turning with joint 1 (no mechanical power). A model of
//! the planned joints only ([`GridModel::new`] with `joints = n`) leaves joint 4 out
//! (its share of the standby only). The
//! planner's objective smooths three kinks ([`Smoothing`]): `max(P_bus, 0)` of the
//! policy (width `bus` W), `|i|` as `sqrt(i^2 + current^2)`, and `sgn(w)` as
//! `tanh(w / coulomb_speed)`; the exact value of a sampled trajectory
//! ([`grid_energy_of`]) uses none of them, and the difference is measured in the tests.

use super::{MAX_PLANNED, PlanningModel};
use crate::drives::{Bus, Drive, Drives, Regeneration};
use crate::trajectory::Trajectory;

/// Widths of the smoothed kinks of the planner's grid power.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Smoothing {
    /// Of `max(P_bus, 0)`, W.
    pub bus: f64,
    /// Of `|i|`, A.
    pub current: f64,
    /// Of the Coulomb friction's sign, rad/s at the motor.
    pub coulomb_speed: f64,
}

impl Default for Smoothing {
    fn default() -> Self {
        Smoothing {
            bus: 20.0,
            current: 0.05,
            coulomb_speed: 2.0,
        }
    }
}

/// The grid power model of the planned joints (and of the dependent ones, when built so).
#[derive(Debug, Clone)]
pub struct GridModel {
    drives: Vec<Drive>,
    bus: Bus,
    pub policy: Regeneration,
    pub smoothing: Smoothing,
}

/// Partial derivatives of the smoothed grid power at one point (W per N·m, W per rad/s
/// of link rate), per modelled joint (the planned, then the dependent ones).
#[derive(Debug, Clone, Copy, Default)]
pub struct GridPartials {
    pub d_torque: [f64; MAX_PLANNED],
    pub d_rate: [f64; MAX_PLANNED],
}

/// The model's energies of one trajectory, J.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ModelGridEnergy {
    /// Net grid energy under each policy ([`Regeneration::ALL`] order), J.
    pub grid: [f64; 2],
    /// Copper loss, J.
    pub copper: f64,
    /// Inverter loss, J.
    pub inverter: f64,
    /// Friction work (the estimate), J.
    pub friction: f64,
    /// Mechanical motor work `integral T_m w dt`, signed, J.
    pub mechanical: f64,
}

impl GridModel {
    /// The first `joints` drives of `drives` and its bus, under `policy`: `joints` is
    /// the number of planned joints (joint 4 left out), or that plus the planning
    /// model's dependent joints ([`GridModel::of_model`]).
    pub fn new(drives: &Drives, joints: usize, policy: Regeneration) -> Self {
        GridModel {
            drives: drives.iter().take(joints).cloned().collect(),
            bus: drives.bus().clone(),
            policy,
            smoothing: Smoothing::default(),
        }
    }

    /// The drives of `model`'s planned and dependent joints (joint 4 held or following
    /// joint 1 included) and the bus, under `policy`.
    pub fn of_model<M: PlanningModel>(drives: &Drives, model: &M, policy: Regeneration) -> Self {
        Self::new(drives, model.n() + model.dependents(), policy)
    }

    /// Number of modelled joints (the planned ones first).
    pub fn joints(&self) -> usize {
        self.drives.len()
    }

    /// The drive of modelled joint `k`.
    pub fn drive(&self, k: usize) -> &Drive {
        &self.drives[k]
    }

    /// Exact: motor torque with friction of joint `k` at rigid torque `t_r`, link rate
    /// `dq`.
    pub fn motor_torque(&self, k: usize, t_r: f64, dq: f64) -> f64 {
        let d = &self.drives[k];
        let w = d.ratio() * dq;
        t_r + d.friction_viscous() * w + d.friction_coulomb() * sgn(w)
    }

    /// Smoothed (the planner's, [`Smoothing::coulomb_speed`]): motor torque with friction
    /// of joint `k` at rigid torque `t_r`, link rate `dq`, and its derivative by `dq`.
    pub fn motor_torque_smooth(&self, k: usize, t_r: f64, dq: f64) -> (f64, f64) {
        let d = &self.drives[k];
        let r = d.ratio();
        let ws = self.smoothing.coulomb_speed;
        let th = (r * dq / ws).tanh();
        let tm = t_r + d.friction_viscous() * r * dq + d.friction_coulomb() * th;
        let dtm = r * (d.friction_viscous() + d.friction_coulomb() * (1.0 - th * th) / ws);
        (tm, dtm)
    }

    /// Exact grid power (W) at rigid motor torques `t_r` and link rates `dq` under
    /// `policy`, and the axes' copper, inverter, friction and mechanical powers.
    pub fn power(&self, t_r: &[f64], dq: &[f64], policy: Regeneration) -> (f64, [f64; 4]) {
        let mut p_bus = 0.0;
        let mut parts = [0.0; 4];
        for (k, d) in self.drives.iter().enumerate() {
            let w = d.ratio() * dq[k];
            let tm = self.motor_torque(k, t_r[k], dq[k]);
            let p = d.axis_power(tm, w);
            p_bus += p.electrical;
            parts[0] += p.copper;
            parts[1] += p.inverter;
            parts[2] += (tm - t_r[k]) * w;
            parts[3] += p.mechanical;
        }
        (self.bus.flow(p_bus, policy).grid, parts)
    }

    /// Smoothed grid power (W) under `self.policy` and its partials.
    pub fn power_smooth(&self, t_r: &[f64], dq: &[f64], out: &mut GridPartials) -> f64 {
        self.power_smooth_with(t_r, dq, out, None)
    }

    /// [`Self::power_smooth`] and its curvature ([`GridCurvature`]).
    pub fn power_smooth_curvature(
        &self,
        t_r: &[f64],
        dq: &[f64],
        out: &mut GridPartials,
        curv: &mut GridCurvature,
    ) -> f64 {
        self.power_smooth_with(t_r, dq, out, Some(curv))
    }

    fn power_smooth_with(
        &self,
        t_r: &[f64],
        dq: &[f64],
        out: &mut GridPartials,
        mut curv: Option<&mut GridCurvature>,
    ) -> f64 {
        let sm = &self.smoothing;
        let mut p_bus = 0.0;
        for (k, d) in self.drives.iter().enumerate() {
            let r = d.ratio();
            let w = r * dq[k];
            let th = (w / sm.coulomb_speed).tanh();
            let tm = t_r[k] + d.friction_viscous() * w + d.friction_coulomb() * th;
            let sech2 = 1.0 - th * th;
            let dtm_dw = d.friction_viscous() + d.friction_coulomb() * sech2 / sm.coulomb_speed;
            let kt = d.torque_constant();
            let i = tm / kt;
            let (a, b) = d.inverter_coefficients();
            let ri = (i * i + sm.current * sm.current).sqrt();
            let cu = d.copper_coefficient();
            p_bus += tm * w + cu * tm * tm + a * ri + b * i * i;
            // dP/dT_m
            let dp_dt = w + 2.0 * cu * tm + (a * i / ri + 2.0 * b * i) / kt;
            out.d_torque[k] = dp_dt;
            // dP/d(dq) = I (T_m + dP/dT_m dT_m/dw)
            out.d_rate[k] = r * (tm + dp_dt * dtm_dw);
            if let Some(c) = curv.as_deref_mut() {
                // d2/dT_m2 of the losses convex in T_m (copper, smoothed inverter)
                let cur = sm.current;
                c.losses[k] = 2.0 * cu + (a * cur * cur / (ri * ri * ri) + 2.0 * b) / (kt * kt);
                c.torque_by_rate[k] = r * dtm_dw;
                c.bus_torque[k] = dp_dt;
                c.bus_rate[k] = out.d_rate[k];
            }
        }
        let (g, dg) = self.bus.grid_power_smooth(p_bus, self.policy, sm.bus);
        if let Some(c) = curv {
            c.slope = dg;
            c.bus = self
                .bus
                .grid_power_smooth_curvature(p_bus, self.policy, sm.bus);
        }
        for k in 0..self.drives.len() {
            out.d_torque[k] *= dg;
            out.d_rate[k] *= dg;
        }
        g
    }
}

/// The parts of the smoothed grid power's curvature at one point that a Gauss-Newton
/// model keeps: per joint `k` the second derivative of the losses convex in the motor
/// torque (copper and the smoothed inverter, `losses[k]`, W/(N·m)²) and the motor
/// torque's derivative by the link rate (`torque_by_rate[k]`, the friction estimate's
/// slope times I); the bus power's gradient (`bus_torque`, `bus_rate`, by `T_r` and
/// `dtheta`); the bus policy's slope and second derivative by the bus power. Left out:
/// the curvature of the mechanical power `T_m w` (bilinear, indefinite) and of the
/// friction's `tanh`.
#[derive(Debug, Clone, Copy, Default)]
pub struct GridCurvature {
    pub losses: [f64; MAX_PLANNED],
    pub torque_by_rate: [f64; MAX_PLANNED],
    pub bus_torque: [f64; MAX_PLANNED],
    pub bus_rate: [f64; MAX_PLANNED],
    pub slope: f64,
    pub bus: f64,
}

fn sgn(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// The torques `t_r` and link rates `dq` of the joints `grid` models at one point of
/// the planned joints `q`, `dq`, `ddq` (`grid` models the planned joints, or those and
/// the model's dependents); returns how many.
pub(crate) fn modelled_state<M: PlanningModel>(
    model: &M,
    grid: &GridModel,
    s: &mut super::Scratch<f64>,
    (q, dq, ddq): (&[f64], &[f64], &[f64]),
    t_r: &mut [f64; MAX_PLANNED],
    rate: &mut [f64; MAX_PLANNED],
) -> usize {
    let n = model.n();
    let nj = modelled_joints(model, grid);
    if nj == n {
        model.motor_torques(s, q, dq, ddq, &mut t_r[..n]);
    } else {
        model.motor_torques_with_dependents(s, q, dq, ddq, &mut t_r[..nj]);
    }
    rate[..n].copy_from_slice(dq);
    for j in 0..nj - n {
        let a = model.dependent_rate_map(j);
        rate[n + j] = (0..n).map(|k| a[k] * dq[k]).sum();
    }
    nj
}

/// How many joints `grid` models of `model`'s planned and dependent joints: all of them
/// or the planned ones only (a grid model with fewer joints than planned, or more than
/// the model moves, is a caller's error).
pub(crate) fn modelled_joints<M: PlanningModel>(model: &M, grid: &GridModel) -> usize {
    let (n, nd) = (model.n(), model.dependents());
    let nj = grid.joints();
    assert!(
        nj == n || nj == n + nd,
        "the grid model has {nj} drives for {n} planned and {nd} dependent joints"
    );
    nj
}

/// The model's exact grid energies of `traj` (its first `model.n()` joints, and the
/// dependent joints when `grid` models them), sampled at `dt` (trapezoidal rule), J.
pub fn grid_energy_of<M: PlanningModel>(
    model: &M,
    grid: &GridModel,
    traj: &dyn Trajectory,
    dt: f64,
) -> ModelGridEnergy {
    let n = model.n();
    let tt = traj.duration();
    let steps = (tt / dt).ceil().max(1.0) as usize;
    let h = tt / steps as f64;
    let mut s = model.scratch::<f64>();
    let m = traj.n();
    let (mut q, mut dq, mut ddq) = (vec![0.0; m], vec![0.0; m], vec![0.0; m]);
    let (mut t_r, mut rate) = ([0.0; MAX_PLANNED], [0.0; MAX_PLANNED]);
    let mut out = ModelGridEnergy {
        grid: [0.0; 2],
        copper: 0.0,
        inverter: 0.0,
        friction: 0.0,
        mechanical: 0.0,
    };
    for k in 0..=steps {
        let w = if k == 0 || k == steps { 0.5 * h } else { h };
        traj.eval(k as f64 * h, &mut q, &mut dq, &mut ddq);
        let state = (&q[..n], &dq[..n], &ddq[..n]);
        let nj = modelled_state(model, grid, &mut s, state, &mut t_r, &mut rate);
        for (p, policy) in Regeneration::ALL.into_iter().enumerate() {
            let (g, parts) = grid.power(&t_r[..nj], &rate[..nj], policy);
            out.grid[p] += w * g;
            if p == 0 {
                out.copper += w * parts[0];
                out.inverter += w * parts[1];
                out.friction += w * parts[2];
                out.mechanical += w * parts[3];
            }
        }
    }
    out
}
