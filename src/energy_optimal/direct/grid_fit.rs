//! The direct method with the grid-energy objective: the same trajectory family and
//! quadrature as J (`basis`, `residuals`), the smoothed grid energy of
//! [`crate::energy_optimal::grid`] as the objective (plus the jerk penalty with the full
//! boundary conditions), and the drive limits as inequality constraints at the check
//! points, per planned joint (all scaled to be dimensionless):
//!
//! ```text
//! |T_m| / T_peak - 1 <= 0                                  peak torque
//! (|T_m| - T_peak - s (|w| - w_c)) / T_peak <= 0           falling line of the torque-speed curve
//! |dtheta| / v_max - 1 <= 0                                v_max = min(URDF speed, motor speed limit / I)
//! ```
//!
//! (`T_m` with the smoothed friction estimate, `w = I dtheta`, `s` the slope of the
//! curve above the corner speed `w_c`). Gradients are exact: dual numbers through the
//! model for `dT_r / d(theta, dtheta, ddtheta)`, analytic basis derivatives. Solved by
//! the augmented Lagrangian over BFGS of `nlp` (or over the damped Newton of
//! `newton_al` on the model Hessian of `grid_hessian`, `grid_solve`'s `GridMethod`).
//!
//! The joints of the objective are those the grid model holds: the planned joints, or
//! those and the planning model's dependent joints (joint 4, held or following joint 1):
//! their torques are rows of the same torque Jacobian, their rates linear maps of the
//! planned rates (`PlanningModel::dependent_rate_map`), so the chain rule carries them
//! into the planned joints' coefficients. The limit rows are those of the joints given
//! limits: the planned ones, or all the grid model holds (then joint 4's rows follow the
//! planned joints' at each check point).

use super::basis::BasisTrajectory;
use super::nlp::Nlp;
use super::residuals::{Fit, Scratches};
use crate::energy_optimal::grid::{GridModel, GridPartials, modelled_joints, modelled_state};
use crate::energy_optimal::{MAX_PLANNED, PlanningModel, TorqueJacobian, torque_jacobians};

/// The limits of one joint (planned or dependent) the grid solve enforces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Peak motor torque, N·m.
    pub peak: f64,
    /// Corner speed (rad/s, motor) and the slope above it (N·m per rad/s, <= 0).
    pub corner: f64,
    pub slope: f64,
    /// Largest link speed, rad/s.
    pub speed: f64,
    /// Enforce the torque rows (the speed row always).
    pub torque: bool,
}

/// Constraints per joint and check point.
const PER_JOINT: usize = 3;

/// The grid-energy problem over the coefficients.
pub(super) struct GridNlp<'a, 'f, M: PlanningModel> {
    pub(super) fit: &'f Fit<'a, M>,
    pub(super) traj: BasisTrajectory,
    pub(super) grid: &'f GridModel,
    pub(super) limits: Vec<JointLimits>,
    pub(super) scr: Scratches,
    pub(super) st: Vec<[f64; 4]>,
    /// Jerk penalty weight (the full boundary conditions' regularisation).
    pub(super) jerk: f64,
    /// Objective evaluations.
    pub(super) evaluations: usize,
}

/// State, torques and their derivatives at one point, of the modelled joints (planned,
/// then dependent).
pub(super) struct Point {
    /// Link rates, rad/s.
    pub(super) dq: [f64; MAX_PLANNED],
    /// Rigid motor torques, N·m, motor side.
    pub(super) t_r: [f64; MAX_PLANNED],
    pub(super) jac: Option<TorqueJacobian>,
}

impl<M: PlanningModel> GridNlp<'_, '_, M> {
    /// Joints of the objective: those of the grid model (the planned ones first).
    pub(super) fn joints(&self) -> usize {
        modelled_joints(self.fit.model, self.grid)
    }

    // normalised time u, basis values b => state in `st`, rigid torques, derivatives
    pub(super) fn point(&mut self, u: f64, b: &[[f64; 4]], with_jac: bool) -> Point {
        let n = self.fit.n;
        self.traj.state_with(u, b, &mut self.st);
        let (mut q, mut dq, mut ddq) = ([0.0; MAX_PLANNED], [0.0; MAX_PLANNED], [0.0; MAX_PLANNED]);
        for i in 0..n {
            q[i] = self.st[i][0];
            dq[i] = self.st[i][1];
            ddq[i] = self.st[i][2];
        }
        let (mut t_r, mut rate) = ([0.0; MAX_PLANNED], [0.0; MAX_PLANNED]);
        let model = self.fit.model;
        let state = (&q[..n], &dq[..n], &ddq[..n]);
        modelled_state(
            model,
            self.grid,
            &mut self.scr.f,
            state,
            &mut t_r,
            &mut rate,
        );
        let jac = with_jac
            .then(|| torque_jacobians(model, &mut self.scr.dual, &q[..n], &dq[..n], &ddq[..n]));
        Point { dq: rate, t_r, jac }
    }

    /// The coefficients of modelled joint `i`'s link rate in the planned rates (a unit
    /// vector for a planned joint, the model's map for a dependent one).
    pub(super) fn rate_map(&self, i: usize) -> [f64; MAX_PLANNED] {
        let n = self.fit.n;
        if i < n {
            let mut a = [0.0; MAX_PLANNED];
            a[i] = 1.0;
            a
        } else {
            self.fit.model.dependent_rate_map(i - n)
        }
    }

    // d/dc of joint i's rigid torque (scaled by `wt`) and of its link rate (scaled by
    // `wr`) at a point with basis values b, added to `out`
    fn add_chain(
        &self,
        out: &mut [f64],
        d: &TorqueJacobian,
        b: &[[f64; 4]],
        i: usize,
        wt: f64,
        wr: f64,
    ) {
        let (nb, tt, n) = (self.fit.nb, self.fit.tt, self.fit.n);
        if wt != 0.0 {
            for l in 0..n {
                for (j, bj) in b.iter().enumerate() {
                    let v = d.jq[i][l] * bj[0]
                        + d.jdq[i][l] * bj[1] / tt
                        + d.jddq[i][l] * bj[2] / (tt * tt);
                    out[l * nb + j] += wt * v;
                }
            }
        }
        if wr != 0.0 {
            let a = self.rate_map(i);
            for (l, al) in a.iter().enumerate().take(n) {
                if *al == 0.0 {
                    continue;
                }
                for (j, bj) in b.iter().enumerate() {
                    out[l * nb + j] += wr * al * bj[1] / tt;
                }
            }
        }
    }

    // joint i at a point => motor torque with the smoothed friction, dT_m/d(dtheta)
    fn motor_torque(&self, i: usize, t_r: f64, dq: f64) -> (f64, f64) {
        self.grid.motor_torque_smooth(i, t_r, dq)
    }

    /// Switch the jerk penalty off; its weight.
    pub(super) fn penalty_off(&mut self) -> f64 {
        std::mem::replace(&mut self.jerk, 0.0)
    }
    pub(super) fn penalty_restore(&mut self, w: f64) {
        self.jerk = w;
    }

    /// J (eq. (10)) of the current coefficients by the quadrature.
    pub(super) fn j(&mut self) -> f64 {
        let mut j = 0.0;
        for k in 0..self.fit.nodes.len() {
            let b = self.fit.qb[k].clone();
            let p = self.point(self.fit.nodes[k], &b, false);
            let w = self.fit.weights[k] * self.fit.tt;
            j += w * p.t_r[..self.fit.n].iter().map(|t| t * t).sum::<f64>();
        }
        j
    }
}

impl<M: PlanningModel> Nlp for GridNlp<'_, '_, M> {
    fn n(&self) -> usize {
        self.fit.np
    }
    fn m(&self) -> usize {
        self.fit.lp.len() * self.limits.len() * PER_JOINT
    }

    fn objective(&mut self, x: &[f64], grad: &mut [f64]) -> f64 {
        self.evaluations += 1;
        self.traj.coeffs.copy_from_slice(x);
        grad.iter_mut().for_each(|g| *g = 0.0);
        let (n, nb, tt, eps) = (self.fit.n, self.fit.nb, self.fit.tt, self.jerk);
        let nj = self.joints();
        let mut e = 0.0;
        let mut partials = GridPartials::default();
        for k in 0..self.fit.nodes.len() {
            let b = self.fit.qb[k].clone();
            let p = self.point(self.fit.nodes[k], &b, true);
            let w = self.fit.weights[k] * tt;
            e += w * self
                .grid
                .power_smooth(&p.t_r[..nj], &p.dq[..nj], &mut partials);
            let d = p.jac.expect("asked for");
            for i in 0..nj {
                self.add_chain(
                    grad,
                    &d,
                    &b,
                    i,
                    w * partials.d_torque[i],
                    w * partials.d_rate[i],
                );
            }
            if eps > 0.0 {
                for i in 0..n {
                    let jerk = self.st[i][3];
                    e += eps * w * jerk * jerk;
                    for (j, bj) in b.iter().enumerate() {
                        grad[i * nb + j] += 2.0 * eps * w * jerk * bj[3] / (tt * tt * tt);
                    }
                }
            }
        }
        e
    }

    fn constraints(&mut self, x: &[f64], g: &mut [f64]) {
        self.traj.coeffs.copy_from_slice(x);
        let n = self.limits.len();
        for k in 0..self.fit.lp.len() {
            let b = self.fit.lb[k].clone();
            let p = self.point(self.fit.lp[k], &b, false);
            for i in 0..n {
                let l = self.limits[i];
                let (tm, _) = self.motor_torque(i, p.t_r[i], p.dq[i]);
                let w = self.grid.drive(i).ratio() * p.dq[i];
                let row = (k * n + i) * PER_JOINT;
                if l.torque {
                    g[row] = tm.abs() / l.peak - 1.0;
                    g[row + 1] = (tm.abs() - l.peak - l.slope * (w.abs() - l.corner)) / l.peak;
                } else {
                    g[row] = -1.0;
                    g[row + 1] = -1.0;
                }
                g[row + 2] = p.dq[i].abs() / l.speed - 1.0;
            }
        }
    }

    fn add_constraint_gradients(&mut self, x: &[f64], wts: &[f64], out: &mut [f64]) {
        self.traj.coeffs.copy_from_slice(x);
        let n = self.limits.len();
        for k in 0..self.fit.lp.len() {
            let rows = &wts[k * n * PER_JOINT..(k + 1) * n * PER_JOINT];
            if rows.iter().all(|w| *w == 0.0) {
                continue;
            }
            let b = self.fit.lb[k].clone();
            let p = self.point(self.fit.lp[k], &b, true);
            let d = p.jac.expect("asked for");
            for i in 0..n {
                let l = self.limits[i];
                let (tm, dtm) = self.motor_torque(i, p.t_r[i], p.dq[i]);
                let r = self.grid.drive(i).ratio();
                let (st, sw) = (tm.signum(), (r * p.dq[i]).signum());
                let [w0, w1, w2] = [rows[i * 3], rows[i * 3 + 1], rows[i * 3 + 2]];
                // d|T_m| = sgn(T_m) (dT_r + dT_m/d(dq) d(dq)); d|w| = sgn(w) I d(dq)
                let torque_w = (w0 + w1) * st / l.peak;
                let rate_w = torque_w * dtm - w1 * l.slope * sw * r / l.peak
                    + w2 * p.dq[i].signum() / l.speed;
                self.add_chain(out, &d, &b, i, torque_w, rate_w);
            }
        }
    }
}
