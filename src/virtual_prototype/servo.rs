//! The motor position loop: [`ServoGains`] and [`ServoCommands`] with their checks, and
//! one servo tick (PD + feedforward, zero-order hold).

use super::VpmError;
use super::drive::RunState;
use super::error::CommandError;
use super::record::{LimitEvent, OpenEvents, track_event};
use crate::drives::Drives;
use crate::dynamics::rnea::Rdm;
use crate::trajectory::Trajectory;

/// PD gains of the motor position loop, **motor side**, one per active joint.
#[derive(Debug, Clone, PartialEq)]
pub struct ServoGains {
    /// N·m/rad (motor angle)
    pub kp: Vec<f64>,
    /// N·m·s/rad (motor angle)
    pub kd: Vec<f64>,
    /// Clip `T_m` to each drive's torque-speed curve ([`Drive::available_torque`]) and
    /// report the clipped intervals ([`super::VpmSummary::saturation`]).
    ///
    /// [`Drive::available_torque`]: crate::drives::Drive::available_torque
    pub saturate: bool,
}

impl ServoGains {
    /// Gains for a closed-loop bandwidth `hz` and damping ratio `zeta` of the rotor with
    /// the link's rigid inertia reflected to the motor, `J = J_m + M_jj / I^2`, where
    /// `m_jj` is a representative diagonal of the link-side mass matrix (kg·m²; missing
    /// entries count as 0): `kp = J (2 pi hz)^2`, `kd = 2 zeta J (2 pi hz)`. No saturation.
    pub fn from_bandwidth(drives: &Drives, m_jj: &[f64], hz: f64, zeta: f64) -> Self {
        let w = 2.0 * std::f64::consts::PI * hz;
        let j: Vec<f64> = drives
            .iter()
            .enumerate()
            .map(|(k, d)| {
                d.rotor_inertia() + m_jj.get(k).copied().unwrap_or(0.0) / (d.ratio() * d.ratio())
            })
            .collect();
        ServoGains {
            kp: j.iter().map(|j| j * w * w).collect(),
            kd: j.iter().map(|j| 2.0 * zeta * j * w).collect(),
            saturate: false,
        }
    }
}

/// Motor commands sampled at a fixed period (zero-order hold), **motor side**:
/// sample `k` holds on `[k period, (k+1) period)`. `[k][joint]` indexing. A run of
/// `N` output periods needs the samples up to `N output_dt` inclusive; the period must be
/// a multiple of the internal step.
#[derive(Debug, Clone, PartialEq)]
pub struct ServoCommands {
    /// Command period, s (1 ms for the paper's controller).
    pub period: f64,
    /// Motor angle reference, rad (motor shaft: `I` times the link angle).
    pub theta_m_ref: Vec<Vec<f64>>,
    /// Motor rate reference, rad/s.
    pub dtheta_m_ref: Vec<Vec<f64>>,
    /// Feedforward motor torque, N·m, motor side.
    pub torque_ff: Vec<Vec<f64>>,
}

impl ServoCommands {
    /// Commands that follow `plan` with the rigid model's motor torque as feedforward:
    /// `theta_m_ref = I theta`, `dtheta_m_ref = I dtheta`,
    /// `T_ff = J_m I ddtheta + tau_rdm(theta, dtheta, ddtheta) / I` (motor side), sampled at
    /// `k period` for `k = 0..=ceil(t_end / period)`.
    pub fn from_plan(
        plan: &dyn Trajectory,
        drives: &Drives,
        rdm: &Rdm,
        period: f64,
        t_end: f64,
    ) -> Result<Self, VpmError> {
        if !(period.is_finite() && period > 0.0) {
            return Err(VpmError::Commands(CommandError::Period { period }));
        }
        if !(t_end.is_finite() && t_end > 0.0) {
            return Err(VpmError::Duration(t_end));
        }
        let n = drives.len();
        for (what, found) in [("the plan", plan.n()), ("the RDM", rdm.n())] {
            if found != n {
                return Err(VpmError::Length {
                    what,
                    expected: n,
                    found,
                });
            }
        }
        let count = (t_end / period - 1e-9).ceil() as usize + 1;
        let mut out = ServoCommands {
            period,
            theta_m_ref: Vec::with_capacity(count),
            dtheta_m_ref: Vec::with_capacity(count),
            torque_ff: Vec::with_capacity(count),
        };
        let (mut q, mut dq, mut ddq) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for k in 0..count {
            plan.eval(k as f64 * period, &mut q, &mut dq, &mut ddq);
            let tau = rdm.inverse_dynamics(&q, &dq, &ddq);
            let d = drives;
            out.theta_m_ref
                .push((0..n).map(|j| d[j].ratio() * q[j]).collect());
            out.dtheta_m_ref
                .push((0..n).map(|j| d[j].ratio() * dq[j]).collect());
            out.torque_ff.push(
                (0..n)
                    .map(|j| d[j].rigid_motor_torque(ddq[j], tau[j]))
                    .collect(),
            );
        }
        Ok(out)
    }
}

impl ServoGains {
    /// One gain each per joint of `names`, finite and `>= 0`.
    pub(super) fn check(&self, names: &[String]) -> Result<(), VpmError> {
        let n = names.len();
        if self.kp.len() != n || self.kd.len() != n {
            return Err(VpmError::Length {
                what: "the servo gains",
                expected: n,
                found: self.kp.len().min(self.kd.len()),
            });
        }
        for (gain, v) in [("kp", &self.kp), ("kd", &self.kd)] {
            if let Some(j) = v.iter().position(|x| !(x.is_finite() && *x >= 0.0)) {
                return Err(VpmError::Commands(CommandError::Gain {
                    gain,
                    joint: names[j].clone(),
                    value: v[j],
                }));
            }
        }
        Ok(())
    }
}

impl ServoCommands {
    /// Commands for a run of `n_steps` internal steps `h` (`t_end` for the message) of the
    /// joints `names` => internal steps per command period. The period must be a multiple
    /// of `h`, and the samples up to the last tick must have a finite value per joint.
    pub(super) fn steps_per_tick(
        &self,
        names: &[String],
        h: f64,
        n_steps: usize,
        t_end: f64,
    ) -> Result<usize, VpmError> {
        let period = self.period;
        if !(period.is_finite() && period > 0.0) {
            return Err(VpmError::Commands(CommandError::Period { period }));
        }
        let r = period / h;
        let steps_per_tick = r.round() as usize;
        if steps_per_tick == 0 || (r - steps_per_tick as f64).abs() > 1e-6 * r {
            return Err(VpmError::Commands(CommandError::NotMultiple {
                period,
                step: h,
            }));
        }
        let needed = n_steps / steps_per_tick + 1;
        for (series, v) in self.series() {
            if v.len() < needed {
                return Err(VpmError::Commands(CommandError::TooShort {
                    series,
                    found: v.len(),
                    needed,
                    t_end,
                    period,
                }));
            }
            check_samples(series, &v[..needed], names)?;
        }
        Ok(steps_per_tick)
    }

    // the three series with their names
    fn series(&self) -> [(&'static str, &Vec<Vec<f64>>); 3] {
        [
            ("theta_m_ref", &self.theta_m_ref),
            ("dtheta_m_ref", &self.dtheta_m_ref),
            ("torque_ff", &self.torque_ff),
        ]
    }
}

// samples of one command series => error unless each has one finite value per joint
fn check_samples(
    series: &'static str,
    samples: &[Vec<f64>],
    names: &[String],
) -> Result<(), VpmError> {
    for (sample, a) in samples.iter().enumerate() {
        if a.len() != names.len() {
            return Err(VpmError::Commands(CommandError::Joints {
                sample,
                series,
                found: a.len(),
                expected: names.len(),
            }));
        }
        if let Some(j) = a.iter().position(|x| !x.is_finite()) {
            return Err(VpmError::Commands(CommandError::NotFinite {
                sample,
                series,
                joint: names[j].clone(),
                value: a[j],
            }));
        }
    }
    Ok(())
}

/// One servo tick at time `t`: command sample `k`, motor state `rs` => held motor torque
/// `rs.t_hold`, clipped to the drive's torque-speed curve at the rotor's speed when the
/// gains say so; every clipped interval is tracked in `events` (open, done).
pub(super) fn tick(
    gains: &ServoGains,
    commands: &ServoCommands,
    k: usize,
    drives: &Drives,
    rs: &mut RunState,
    t: f64,
    events: (&mut OpenEvents, &mut Vec<LimitEvent>),
) {
    let (open, done) = events;
    for j in 0..rs.t_hold.len() {
        let mut tm = commands.torque_ff[k][j]
            + gains.kp[j] * (commands.theta_m_ref[k][j] - rs.theta_m[j])
            + gains.kd[j] * (commands.dtheta_m_ref[k][j] - rs.dtheta_m[j]);
        if gains.saturate {
            let l = drives[j].available_torque(rs.dtheta_m[j]);
            let demand = tm.abs();
            track_event(open, done, j, t, demand > l, demand, l);
            tm = tm.clamp(-l, l);
        }
        rs.t_hold[j] = tm;
    }
}
