//! The least-squares problem of the direct method at fixed coefficients: the residual
//! rows `sqrt(w_k) T_m(t_k)` of J (eq. (10)) at the Gauss-Legendre nodes, the jerk
//! rows `sqrt(eps w_k) dddtheta(t_k)` with the penalty, the augmented-Lagrangian rows
//! of the torque limits (eq. (11)) at the check points, and their exact Jacobian.

use super::DirectOptions;
use super::basis::{BasisTrajectory, basis_at, gauss_legendre};
use crate::energy_optimal::{
    Boundary, MAX_PLANNED, PlanError, PlanningModel, Problem, Scratch, TorqueJacobian,
    torque_jacobians,
};
use crate::trajectory::Poly7;
use nalgebra::{DMatrix, DVector};
use num_dual::Dual64;

/// What the residuals of one solve are built from: sizes, the quadrature and the limit
/// check points with the basis values there.
pub(super) struct Fit<'a, M: PlanningModel> {
    pub(super) model: &'a M,
    /// Planned joints.
    pub(super) n: usize,
    /// Basis functions per joint.
    pub(super) nb: usize,
    /// Coefficients, `n nb`.
    pub(super) np: usize,
    /// Running time, s.
    pub(super) tt: f64,
    /// Jerk penalty.
    pub(super) eps: f64,
    /// Degree of the basis' boundary factor: 2 (position-velocity) or 3 (full).
    pub(super) m: i32,
    pub(super) nodes: Vec<f64>,
    pub(super) weights: Vec<f64>,
    /// Basis values at the quadrature nodes.
    pub(super) qb: Vec<Vec<[f64; 4]>>,
    /// Limit check points (normalised time).
    pub(super) lp: Vec<f64>,
    /// Basis values at the check points.
    pub(super) lb: Vec<Vec<[f64; 4]>>,
    pub(super) limits: Option<Vec<f64>>,
    /// Link speed limits, rad/s, and the factor that turns a speed gap into the torque
    /// rows' units (`L / s` with torque limits, else 1 N·m per rad/s).
    pub(super) speeds: Option<Vec<f64>>,
    pub(super) speed_scale: Vec<f64>,
    /// Spacing of the check points, s.
    h_lim: f64,
}

/// The two scratch memories of the model (dual numbers for the Jacobian, plain).
pub(super) struct Scratches {
    pub(super) dual: Scratch<Dual64>,
    pub(super) f: Scratch<f64>,
}

/// Residuals at one coefficient vector.
pub(super) struct Assembled {
    pub(super) r: DVector<f64>,
    /// Jacobian (0 x 0 when not asked for).
    pub(super) jac: DMatrix<f64>,
    /// J by quadrature.
    pub(super) j: f64,
    /// J plus the jerk penalty term.
    pub(super) objective: f64,
}

/// The rows being filled by one assembly, and its working memory.
struct Rows<'s> {
    r: DVector<f64>,
    jac: DMatrix<f64>,
    with_jac: bool,
    /// State of every joint at the current point: q, dq, ddq, dddq.
    st: Vec<[f64; 4]>,
    scr: &'s mut Scratches,
}

/// q, dq, ddq and the motor torques at one point.
struct PointTorques {
    q: [f64; MAX_PLANNED],
    dq: [f64; MAX_PLANNED],
    ddq: [f64; MAX_PLANNED],
    t: [f64; MAX_PLANNED],
}

impl<'a, M: PlanningModel> Fit<'a, M> {
    // problem, options => sizes, quadrature, check points and basis values; the poly7
    pub(super) fn new(p: &Problem<'a, M>, opt: &DirectOptions) -> Result<(Self, Poly7), PlanError> {
        let model = p.model;
        let n = model.n();
        let nb = opt.basis;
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
        let fit = Fit {
            model,
            n,
            nb,
            np: n * nb,
            tt,
            eps,
            m,
            nodes,
            weights,
            qb,
            lp,
            lb,
            limits: p.torque_limits.clone(),
            speeds: p.speed_limits.clone(),
            speed_scale: (0..n)
                .map(|i| match (&p.torque_limits, &p.speed_limits) {
                    (Some(l), Some(s)) => l[i] / s[i],
                    _ => 1.0,
                })
                .collect(),
            h_lim: tt / opt.limit_points as f64,
        };
        Ok((fit, poly7))
    }

    /// Constraint blocks of `lp.len() * n` rows (and multipliers): torque, speed.
    pub(super) fn constraint_blocks(&self) -> usize {
        self.limits.is_some() as usize + self.speeds.is_some() as usize
    }

    /// Where the speed block starts among the multipliers.
    pub(super) fn speed_block(&self) -> usize {
        self.limits.is_some() as usize * self.lp.len() * self.n
    }

    // check point k, weight root sw, shifts => speed rows
    // sw max(0, c (|dq| - s) + mu / rho), c = speed_scale
    fn speed_point(&self, traj: &BasisTrajectory, rw: &mut Rows, k: usize, sw: f64, shift: &[f64]) {
        let (n, nb, tt) = (self.n, self.nb, self.tt);
        let row0 = self.nodes.len() * n + self.jerk_rows() + self.speed_block() + k * n;
        let b = &self.lb[k];
        traj.state_with(self.lp[k], b, &mut rw.st);
        let s = self
            .speeds
            .as_ref()
            .expect("speed rows only with speed limits");
        for i in 0..n {
            let dq = rw.st[i][1];
            let c = self.speed_scale[i];
            let v = c * (dq.abs() - s[i]) + shift[i];
            rw.r[row0 + i] = if v > 0.0 { sw * v } else { 0.0 };
            if rw.with_jac && v > 0.0 {
                for (j, bj) in b.iter().enumerate() {
                    rw.jac[(row0 + i, i * nb + j)] = sw * c * dq.signum() * bj[1] / tt;
                }
            }
        }
    }

    fn jerk_rows(&self) -> usize {
        if self.eps > 0.0 {
            self.nodes.len() * self.n
        } else {
            0
        }
    }

    // coefficients, penalty weight rho, multipliers mu => residuals, Jacobian (with
    // `with_jac`), J and the objective
    pub(super) fn assemble(
        &self,
        traj: &BasisTrajectory,
        rho: f64,
        mu: &[f64],
        scr: &mut Scratches,
        with_jac: bool,
    ) -> Assembled {
        let (n, np, eps) = (self.n, self.np, self.eps);
        let nq = self.nodes.len();
        let jerk_rows = self.jerk_rows();
        // limit rows only while the penalty is on (rho = 0: first round, unconstrained)
        let lim_rows = if rho > 0.0 {
            self.constraint_blocks() * self.lp.len() * n
        } else {
            0
        };
        let rows = nq * n + jerk_rows + lim_rows;
        let mut rw = Rows {
            r: DVector::zeros(rows),
            jac: if with_jac {
                DMatrix::zeros(rows, np)
            } else {
                DMatrix::zeros(0, 0)
            },
            with_jac,
            st: vec![[0.0; 4]; n],
            scr,
        };
        let (jsum, jerk_sum) = self.quadrature_rows(traj, &mut rw);
        let shift_all: Vec<f64> = mu
            .iter()
            .map(|m| if rho > 0.0 { m / rho } else { 0.0 })
            .collect();
        if lim_rows > 0 {
            let sw = (rho * self.h_lim).sqrt();
            let speed0 = self.speed_block();
            for k in 0..self.lp.len() {
                if self.limits.is_some() {
                    self.limit_point(traj, &mut rw, k, sw, &shift_all[k * n..(k + 1) * n]);
                }
                if self.speeds.is_some() {
                    let sh = &shift_all[speed0 + k * n..speed0 + (k + 1) * n];
                    self.speed_point(traj, &mut rw, k, sw, sh);
                }
            }
        }
        Assembled {
            r: rw.r,
            jac: rw.jac,
            j: jsum,
            objective: jsum + eps * jerk_sum,
        }
    }

    // coefficients => torque and jerk rows at the quadrature nodes; (J, jerk integral)
    fn quadrature_rows(&self, traj: &BasisTrajectory, rw: &mut Rows) -> (f64, f64) {
        let (n, nb, tt, eps) = (self.n, self.nb, self.tt, self.eps);
        let nq = self.nodes.len();
        let mut jsum = 0.0;
        let mut jerk_sum = 0.0;
        for k in 0..nq {
            let w = self.weights[k] * tt;
            let t = self.torque_point(traj, rw, k, w.sqrt());
            jsum += w * t.iter().map(|x| x * x).sum::<f64>();
            if eps > 0.0 {
                let sw = (eps * w).sqrt();
                let st = &rw.st;
                for i in 0..n {
                    let row = nq * n + k * n + i;
                    rw.r[row] = sw * st[i][3];
                    jerk_sum += w * st[i][3] * st[i][3];
                    if rw.with_jac {
                        for (j, bj) in self.qb[k].iter().enumerate() {
                            rw.jac[(row, i * nb + j)] = sw * bj[3] / (tt * tt * tt);
                        }
                    }
                }
            }
        }
        (jsum, jerk_sum)
    }

    // coefficients, point (u, basis values b) => state in `rw.st`, q, dq, ddq, T_m
    fn point_torques(
        &self,
        traj: &BasisTrajectory,
        rw: &mut Rows,
        u: f64,
        b: &[[f64; 4]],
    ) -> PointTorques {
        let n = self.n;
        traj.state_with(u, b, &mut rw.st);
        let st = &rw.st;
        let mut pt = PointTorques {
            q: [0.0; MAX_PLANNED],
            dq: [0.0; MAX_PLANNED],
            ddq: [0.0; MAX_PLANNED],
            t: [0.0; MAX_PLANNED],
        };
        for i in 0..n {
            pt.q[i] = st[i][0];
            pt.dq[i] = st[i][1];
            pt.ddq[i] = st[i][2];
        }
        // plain torques first; derivatives only where a Jacobian row is needed
        self.model.motor_torques(
            &mut rw.scr.f,
            &pt.q[..n],
            &pt.dq[..n],
            &pt.ddq[..n],
            &mut pt.t[..n],
        );
        pt
    }

    // point => torque derivatives there
    fn derivatives(&self, rw: &mut Rows, pt: &PointTorques) -> TorqueJacobian {
        let n = self.n;
        torque_jacobians(
            self.model,
            &mut rw.scr.dual,
            &pt.q[..n],
            &pt.dq[..n],
            &pt.ddq[..n],
        )
    }

    // torque derivatives of joint i, basis values b => Jacobian row `ws dT_i/dc`
    fn torque_jac_row(
        &self,
        jac: &mut DMatrix<f64>,
        row: usize,
        ws: f64,
        d: &TorqueJacobian,
        i: usize,
        b: &[[f64; 4]],
    ) {
        let (nb, tt) = (self.nb, self.tt);
        let TorqueJacobian { jq, jdq, jddq, .. } = d;
        for l in 0..self.n {
            for (j, bj) in b.iter().enumerate() {
                let d = jq[i][l] * bj[0] + jdq[i][l] * bj[1] / tt + jddq[i][l] * bj[2] / (tt * tt);
                jac[(row, l * nb + j)] = ws * d;
            }
        }
    }

    // quadrature node k, weight root sw => torque rows sqrt(w_k) T_m(t_k); the torques
    fn torque_point(
        &self,
        traj: &BasisTrajectory,
        rw: &mut Rows,
        k: usize,
        sw: f64,
    ) -> [f64; MAX_PLANNED] {
        let n = self.n;
        let b = &self.qb[k];
        let pt = self.point_torques(traj, rw, self.nodes[k], b);
        let derivs = if rw.with_jac {
            Some(self.derivatives(rw, &pt))
        } else {
            None
        };
        for i in 0..n {
            rw.r[k * n + i] = sw * pt.t[i];
            if let Some(d) = &derivs {
                self.torque_jac_row(&mut rw.jac, k * n + i, sw, d, i, b);
            }
        }
        pt.t
    }

    // check point k, weight root sw, shifts mu / rho => augmented-Lagrangian limit rows
    // sw max(0, |T| - L + mu / rho)
    fn limit_point(&self, traj: &BasisTrajectory, rw: &mut Rows, k: usize, sw: f64, shift: &[f64]) {
        let n = self.n;
        let row0 = self.nodes.len() * n + self.jerk_rows() + k * n;
        let b = &self.lb[k];
        let pt = self.point_torques(traj, rw, self.lp[k], b);
        let t = &pt.t;
        // augmented-Lagrangian limit rows: active where |T| - L + mu / rho > 0
        let l = self.limits.as_ref().expect("limit rows only with limits");
        let violated = (0..n).any(|i| t[i].abs() - l[i] + shift[i] > 0.0);
        let derivs = if rw.with_jac && violated {
            Some(self.derivatives(rw, &pt))
        } else {
            None
        };
        for i in 0..n {
            let v = t[i].abs() - l[i] + shift[i];
            let (val, sign) = if v > 0.0 {
                (v, t[i].signum())
            } else {
                (0.0, 0.0)
            };
            rw.r[row0 + i] = sw * val;
            if let (Some(d), true) = (&derivs, sign != 0.0) {
                self.torque_jac_row(&mut rw.jac, row0 + i, sw * sign, d, i, b);
            }
        }
    }
}
