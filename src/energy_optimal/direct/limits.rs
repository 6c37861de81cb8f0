//! Motor torques of a [`BasisTrajectory`] at given normalised times, for the torque
//! limits of eq. (11): the gaps `|T_m| - L` and the peak per joint.

use super::basis::BasisTrajectory;
use crate::energy_optimal::{PlanningModel, Scratch};

/// Motor torques T_m (N·m, motor side) at each of the normalised times `us`, handed to
/// `f` in order.
fn torques_on<M: PlanningModel>(
    model: &M,
    traj: &BasisTrajectory,
    us: &[f64],
    s: &mut Scratch<f64>,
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
pub(super) fn limit_gaps<M: PlanningModel>(
    model: &M,
    traj: &BasisTrajectory,
    us: &[f64],
    l: &[f64],
    s: &mut Scratch<f64>,
) -> Vec<f64> {
    let mut out = Vec::with_capacity(us.len() * model.n());
    torques_on(model, traj, us, s, |t| {
        out.extend(t.iter().zip(l).map(|(t, l)| t.abs() - l))
    });
    out
}

/// Largest |T_m| per joint at the normalised times `us`.
pub(super) fn peak_on<M: PlanningModel>(
    model: &M,
    traj: &BasisTrajectory,
    us: &[f64],
    s: &mut Scratch<f64>,
) -> Vec<f64> {
    let mut peak = vec![0.0f64; model.n()];
    torques_on(model, traj, us, s, |t| {
        for (p, t) in peak.iter_mut().zip(t) {
            *p = p.max(t.abs());
        }
    });
    peak
}
