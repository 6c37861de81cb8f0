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
//! joints: its drive draws nothing here but its share of the standby, so a moving joint 4's
//! copper, inverter and mechanical power are left out of the model (the prototype measures
//! them; they are part of its model-prototype difference). The
//! planner's objective smooths three kinks ([`Smoothing`]): `max(P_bus, 0)` of the
//! policy (width `bus` W), `|i|` as `sqrt(i^2 + current^2)`, and `sgn(w)` as
//! `tanh(w / coulomb_speed)`; the exact value of a sampled trajectory
//! ([`grid_energy_of`]) uses none of them, and the difference is measured in the tests.

use super::PlanningModel;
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

/// The grid power model of the planned joints.
#[derive(Debug, Clone)]
pub struct GridModel {
    drives: Vec<Drive>,
    bus: Bus,
    pub policy: Regeneration,
    pub smoothing: Smoothing,
}

/// Partial derivatives of the smoothed grid power at one point (W per N·m, W per rad/s
/// of link rate), per planned joint.
#[derive(Debug, Clone, Copy, Default)]
pub struct GridPartials {
    pub d_torque: [f64; super::MAX_PLANNED],
    pub d_rate: [f64; super::MAX_PLANNED],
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
    /// The first `planned` drives of `drives` and its bus, under `policy`.
    pub fn new(drives: &Drives, planned: usize, policy: Regeneration) -> Self {
        GridModel {
            drives: drives.iter().take(planned).cloned().collect(),
            bus: drives.bus().clone(),
            policy,
            smoothing: Smoothing::default(),
        }
    }

    /// The drive of planned joint `k`.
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
        let sm = &self.smoothing;
        let mut p_bus = 0.0;
        for (k, d) in self.drives.iter().enumerate() {
            let r = d.ratio();
            let w = r * dq[k];
            let th = (w / sm.coulomb_speed).tanh();
            let tm = t_r[k] + d.friction_viscous() * w + d.friction_coulomb() * th;
            let dtm_dw =
                d.friction_viscous() + d.friction_coulomb() * (1.0 - th * th) / sm.coulomb_speed;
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
        }
        let (g, dg) = self.bus.grid_power_smooth(p_bus, self.policy, sm.bus);
        for k in 0..self.drives.len() {
            out.d_torque[k] *= dg;
            out.d_rate[k] *= dg;
        }
        g
    }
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

/// The model's exact grid energies of `traj` (its first `model.n()` joints), sampled at
/// `dt` (trapezoidal rule), J.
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
    let mut t_r = vec![0.0; n];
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
        model.motor_torques(&mut s, &q[..n], &dq[..n], &ddq[..n], &mut t_r);
        for (p, policy) in Regeneration::ALL.into_iter().enumerate() {
            let (g, parts) = grid.power(&t_r, &dq[..n], policy);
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
