//! The moves problem as an NLP over the piecewise family of `moves_piecewise` (method
//! in `moves`): variables `[c, s_l, s_a, p_l, q_l, r_l, p_a, q_a, r_a]`; the objective (J as a sum
//! of squares of torque and jerk rows at the Gauss-Legendre nodes of each piece, or the
//! smoothed grid energy by the same quadrature); the rows, all inequalities, in order:
//! the three segment-time bounds, the drive limits at their check points, one path row
//! per check point. The vertical motion needs no rows: it holds by construction.
//!
//! The grid objective's joints are those the grid model holds (as in `grid_fit`): the
//! planned joints, or those and the planning model's dependent joints (joint 4, held or
//! following joint 1 to keep the box's yaw). A dependent joint's rigid motor torque is a
//! further row of the same inverse dynamics and of its torque Jacobian, its link rate a
//! linear map of the planned rates (`PlanningModel::dependent_rate_map`: `-dtheta1`
//! with the yaw kept, 0 held, where it still draws its holding current), so the chain
//! rule carries its partials into the planned joints' states. The drive-limit rows are
//! the planned joints'.
//!
//! Gradients: the coefficients enter the transfer linearly (analytic basis
//! derivatives); the motor torques' derivatives by the state come from the dual
//! numbers (or the closed form) of [`torque_jacobians`], the path rows' from the
//! constraint's own `dg/dtheta`. The derivatives of the state at a point (at fixed
//! local time) by the eight non-coefficient variables are central differences of the
//! family (step `1e-6 max(1, |x|)`; the family is smooth in them, so the truncation is
//! about `1e-12` of its third derivatives): finite differences of the joint states
//! only, never of the dynamics or of the path constraint. The quadrature weights scale
//! with the pieces' lengths; that derivative is analytic.

use super::grid_fit::JointLimits;
use super::lm_al::LeastSquares;
use super::moves::MovesObjective;
use super::moves_piecewise::{EXTRA, Frame, Shape, Where};
use super::nlp::Nlp;
use crate::energy_optimal::grid::{GridModel, GridPartials, modelled_state};
use crate::energy_optimal::path::{PathConstraint, Segment, ToolPoint};
use crate::energy_optimal::{
    MAX_PLANNED, PlanningModel, Scratch, TorqueJacobian, torque_jacobians,
};
use nalgebra::DMatrix;
use num_dual::Dual64;

/// Constraint rows per joint and limit check point (`grid_fit`'s three).
const PER_JOINT: usize = 3;

/// The moves NLP.
pub(super) struct MovesNlp<'f, M: PlanningModel> {
    pub(super) model: &'f M,
    pub(super) frame: Frame,
    pub(super) tool: &'f dyn ToolPoint,
    pub(super) path: Option<&'f dyn PathConstraint>,
    pub(super) grid: &'f GridModel,
    pub(super) limits: Vec<JointLimits>,
    pub(super) objective: MovesObjective,
    /// Jerk penalty weight (0 without).
    pub(super) eps: f64,
    pub(super) min_gap: f64,
    /// Quadrature points with their local weights (summing to 1 per piece).
    pub(super) quad: Vec<(Where, f64)>,
    /// Check points of the drive limits and of the path rows.
    pub(super) limit_points: Vec<Where>,
    pub(super) checks: Vec<Where>,
    pub(super) dual: Scratch<Dual64>,
    pub(super) scr: Scratch<f64>,
    pub(super) evaluations: usize,
}

/// The family at x and at `x +- h_e` for each non-coefficient variable e.
pub(super) struct Shapes {
    pub(super) centre: Shape,
    plus: Vec<Shape>,
    minus: Vec<Shape>,
    h: [f64; EXTRA],
}

/// The state at a point and its derivatives by the non-coefficient variables.
struct Eval {
    st: [[f64; 4]; MAX_PLANNED],
    dx: [[[f64; 4]; MAX_PLANNED]; EXTRA],
}

/// `d lambda / d(s_l, s_a)` of a piece's normalised length.
fn length_derivative(seg: Segment) -> [f64; 2] {
    match seg {
        Segment::Lift => [1.0, 0.0],
        Segment::Transfer => [-1.0, 1.0],
        Segment::Approach => [0.0, -1.0],
    }
}

impl<M: PlanningModel> MovesNlp<'_, M> {
    /// Coefficients.
    pub(super) fn np(&self) -> usize {
        self.frame.n * self.frame.nb
    }

    /// The family at x (None where it is not defined).
    pub(super) fn shape(&self, x: &[f64]) -> Option<Shape> {
        Shape::new(&self.frame, self.tool, x)
    }

    /// The family at x and its neighbours for the differences (None where one is not
    /// defined).
    fn shapes(&self, x: &[f64]) -> Option<Shapes> {
        let np = self.np();
        let centre = self.shape(x)?;
        let (mut plus, mut minus) = (Vec::new(), Vec::new());
        let mut h = [0.0; EXTRA];
        let mut y = x.to_vec();
        for e in 0..EXTRA {
            h[e] = 1e-6 * x[np + e].abs().max(1.0);
            y[np + e] = x[np + e] + h[e];
            plus.push(self.shape(&y)?);
            y[np + e] = x[np + e] - h[e];
            minus.push(self.shape(&y)?);
            y[np + e] = x[np + e];
        }
        Some(Shapes {
            centre,
            plus,
            minus,
            h,
        })
    }

    /// Add a check point of the path rows at global normalised time u (at x's pieces).
    pub(super) fn add_check(&mut self, x: &[f64], u: f64) {
        if let Some(s) = self.shape(x) {
            let (seg, xi) = s.local(u);
            self.checks.push(Where::new(seg, xi, self.frame.nb));
        }
    }

    // the state at w (with its differences when `sh` has them)
    fn eval(&self, sh: &Shapes, w: &Where, with_dx: bool) -> Option<Eval> {
        let n = self.frame.n;
        let mut ev = Eval {
            st: [[0.0; 4]; MAX_PLANNED],
            dx: [[[0.0; 4]; MAX_PLANNED]; EXTRA],
        };
        if !sh.centre.state(self.tool, w, &mut ev.st[..n]) {
            return None;
        }
        if with_dx {
            let (mut a, mut b) = ([[0.0; 4]; MAX_PLANNED], [[0.0; 4]; MAX_PLANNED]);
            for e in 0..EXTRA {
                if !(sh.plus[e].state(self.tool, w, &mut a[..n])
                    && sh.minus[e].state(self.tool, w, &mut b[..n]))
                {
                    return None;
                }
                for i in 0..n {
                    for r in 0..4 {
                        ev.dx[e][i][r] = (a[i][r] - b[i][r]) / (2.0 * sh.h[e]);
                    }
                }
            }
        }
        Some(ev)
    }

    /// `out += d/dx sum_{l,r} sw[l][r] state_l^(r)` at the point w: the coefficient
    /// columns through the basis (transfer only), the eight others through the
    /// differences of the state.
    fn add_state_gradient(
        &self,
        sh: &Shapes,
        w: &Where,
        ev: &Eval,
        sw: &[[f64; 4]; MAX_PLANNED],
        out: &mut [f64],
    ) {
        let (n, nb, np) = (self.frame.n, self.frame.nb, self.np());
        if w.seg == Segment::Transfer {
            let d = sh.centre.length(Segment::Transfer) * self.frame.tt;
            let scale = [1.0, 1.0 / d, 1.0 / (d * d), 1.0 / (d * d * d)];
            for l in 0..n {
                for (j, bj) in w.basis.iter().enumerate() {
                    out[l * nb + j] += (0..4).map(|r| sw[l][r] * bj[r] * scale[r]).sum::<f64>();
                }
            }
        }
        for e in 0..EXTRA {
            let mut v = 0.0;
            for l in 0..n {
                for r in 0..4 {
                    v += sw[l][r] * ev.dx[e][l][r];
                }
            }
            out[np + e] += v;
        }
    }

    // the torque Jacobian at a point's state
    fn torque_jacobian(&mut self, ev: &Eval) -> TorqueJacobian {
        let n = self.frame.n;
        let (q, dq, ddq) = split(&ev.st, n);
        torque_jacobians(self.model, &mut self.dual, &q[..n], &dq[..n], &ddq[..n])
    }

    // rigid motor torques at a state
    fn torques(&mut self, st: &[[f64; 4]; MAX_PLANNED]) -> [f64; MAX_PLANNED] {
        let n = self.frame.n;
        let (q, dq, ddq) = split(st, n);
        let mut t = [0.0; MAX_PLANNED];
        self.model
            .motor_torques(&mut self.scr, &q[..n], &dq[..n], &ddq[..n], &mut t[..n]);
        t
    }

    // rigid motor torques and link rates of the joints the grid models (the planned
    // ones first, then the dependent ones) at a state, and how many
    fn grid_state(
        &mut self,
        st: &[[f64; 4]; MAX_PLANNED],
    ) -> ([f64; MAX_PLANNED], [f64; MAX_PLANNED], usize) {
        let n = self.frame.n;
        let (q, dq, ddq) = split(st, n);
        let (mut t, mut rate) = ([0.0; MAX_PLANNED], [0.0; MAX_PLANNED]);
        let state = (&q[..n], &dq[..n], &ddq[..n]);
        let nj = modelled_state(
            self.model,
            self.grid,
            &mut self.scr,
            state,
            &mut t,
            &mut rate,
        );
        (t, rate, nj)
    }

    /// `(J, smoothed grid energy)` at x by the quadrature (without the jerk term; NaN
    /// where the family is not defined). J is the planned joints'; the grid energy that
    /// of the joints the grid model holds.
    pub(super) fn energies(&mut self, x: &[f64]) -> (f64, f64) {
        let Some(sh) = self.shape(x) else {
            return (f64::NAN, f64::NAN);
        };
        let n = self.frame.n;
        let mut st = [[0.0; 4]; MAX_PLANNED];
        let (mut j, mut e) = (0.0, 0.0);
        let mut partials = GridPartials::default();
        for k in 0..self.quad.len() {
            let (w, wk) = (self.quad[k].0.clone(), self.quad[k].1);
            if !sh.state(self.tool, &w, &mut st[..n]) {
                return (f64::NAN, f64::NAN);
            }
            let (t, rate, nj) = self.grid_state(&st);
            let len = wk * sh.length(w.seg) * self.frame.tt;
            j += len * t[..n].iter().map(|v| v * v).sum::<f64>();
            e += len * self.grid.power_smooth(&t[..nj], &rate[..nj], &mut partials);
        }
        (j, e)
    }

    /// The grid objective and its gradient (into `grad`): the smoothed grid energy plus
    /// the jerk penalty. A dependent joint's torque partial goes through its row of the
    /// torque Jacobian, its rate partial through its rate map onto the planned rates.
    fn grid_objective(&mut self, x: &[f64], grad: &mut [f64]) -> f64 {
        grad.iter_mut().for_each(|g| *g = 0.0);
        let Some(sh) = self.shapes(x) else {
            return f64::NAN;
        };
        let (n, np, tt, eps) = (self.frame.n, self.np(), self.frame.tt, self.eps);
        let mut f = 0.0;
        let mut partials = GridPartials::default();
        for k in 0..self.quad.len() {
            let wk = self.quad[k].1;
            let w = self.quad[k].0.clone();
            let Some(ev) = self.eval(&sh, &w, true) else {
                return f64::NAN;
            };
            let (t, rate, nj) = self.grid_state(&ev.st);
            let lam = sh.centre.length(w.seg);
            let len = wk * lam * tt;
            let p = self.grid.power_smooth(&t[..nj], &rate[..nj], &mut partials);
            let jerk2: f64 = (0..n).map(|i| ev.st[i][3].powi(2)).sum();
            f += len * (p + eps * jerk2);
            let wt: Vec<f64> = (0..nj).map(|i| len * partials.d_torque[i]).collect();
            let mut wr: Vec<f64> = (0..n).map(|i| len * partials.d_rate[i]).collect();
            for dj in 0..nj - n {
                let a = self.model.dependent_rate_map(dj);
                for (l, v) in wr.iter_mut().enumerate() {
                    *v += a[l] * len * partials.d_rate[n + dj];
                }
            }
            let wj: Vec<f64> = (0..n).map(|i| 2.0 * eps * len * ev.st[i][3]).collect();
            let d = self.torque_jacobian(&ev);
            let sw = torque_weights(&d, n, &wt, &wr, &wj);
            self.add_state_gradient(&sh, &w, &ev, &sw, grad);
            let dl = length_derivative(w.seg);
            for s in 0..2 {
                grad[np + s] += wk * tt * (p + eps * jerk2) * dl[s];
            }
        }
        f
    }

    /// Rows of the drive limits at one check point's state (`grid_fit`'s rows with its
    /// friction estimate: `T_m = T_r + F_v I dq + F_c tanh(I dq / w_s)`).
    fn limit_rows(&self, t: &[f64; MAX_PLANNED], dq: &[f64; MAX_PLANNED], g: &mut [f64]) {
        for i in 0..self.frame.n {
            let l = self.limits[i];
            let (tm, _) = self.friction_torque(i, t[i], dq[i]);
            let w = self.grid.drive(i).ratio() * dq[i];
            let row = i * PER_JOINT;
            if l.torque {
                g[row] = tm.abs() / l.peak - 1.0;
                g[row + 1] = (tm.abs() - l.peak - l.slope * (w.abs() - l.corner)) / l.peak;
            } else {
                g[row] = -1.0;
                g[row + 1] = -1.0;
            }
            g[row + 2] = dq[i].abs() / l.speed - 1.0;
        }
    }

    // joint i: the motor torque with the smoothed friction estimate and dT_m/d(dq)
    fn friction_torque(&self, i: usize, t_r: f64, dq: f64) -> (f64, f64) {
        self.grid.motor_torque_smooth(i, t_r, dq)
    }

    fn time_row0(&self) -> usize {
        0
    }
    fn limit_row0(&self) -> usize {
        3
    }
    pub(super) fn path_row0(&self) -> usize {
        3 + self.limit_points.len() * self.frame.n * PER_JOINT
    }
}

/// State weights of the `n` planned joints of `sum_i wt_i dT_i + sum_l (wr_l d(dq_l) +
/// wj_l d(jerk_l))` through the torque Jacobian `d`: `wt` per torque row (the planned
/// joints, then any dependent ones), `wr` and `wj` per planned joint.
fn torque_weights(
    d: &TorqueJacobian,
    n: usize,
    wt: &[f64],
    wr: &[f64],
    wj: &[f64],
) -> [[f64; 4]; MAX_PLANNED] {
    let mut sw = [[0.0; 4]; MAX_PLANNED];
    for l in 0..n {
        for (i, w) in wt.iter().enumerate() {
            sw[l][0] += w * d.jq[i][l];
            sw[l][1] += w * d.jdq[i][l];
            sw[l][2] += w * d.jddq[i][l];
        }
        sw[l][1] += wr[l];
        sw[l][3] += wj[l];
    }
    sw
}

fn split(
    st: &[[f64; 4]; MAX_PLANNED],
    n: usize,
) -> ([f64; MAX_PLANNED], [f64; MAX_PLANNED], [f64; MAX_PLANNED]) {
    let (mut q, mut dq, mut ddq) = ([0.0; MAX_PLANNED], [0.0; MAX_PLANNED], [0.0; MAX_PLANNED]);
    for i in 0..n {
        (q[i], dq[i], ddq[i]) = (st[i][0], st[i][1], st[i][2]);
    }
    (q, dq, ddq)
}

impl<M: PlanningModel> Nlp for MovesNlp<'_, M> {
    fn n(&self) -> usize {
        self.np() + EXTRA
    }
    fn m(&self) -> usize {
        self.path_row0()
            + if self.path.is_some() {
                self.checks.len()
            } else {
                0
            }
    }

    fn objective(&mut self, x: &[f64], grad: &mut [f64]) -> f64 {
        self.evaluations += 1;
        match self.objective {
            MovesObjective::GridEnergy => self.grid_objective(x, grad),
            MovesObjective::J => {
                let k = self.rows();
                let mut r = vec![0.0; k];
                let mut jac = DMatrix::zeros(k, self.n());
                self.residuals(x, &mut r, Some(&mut jac));
                let r = nalgebra::DVector::from_vec(r);
                let g = jac.transpose() * &r;
                for d in 0..grad.len() {
                    grad[d] = 2.0 * g[d];
                }
                r.norm_squared()
            }
        }
    }

    fn constraints(&mut self, x: &[f64], g: &mut [f64]) {
        let np = self.np();
        let (s_l, s_a, gap) = (x[np], x[np + 1], self.min_gap);
        let t0 = self.time_row0();
        g[t0] = (gap - s_l) / gap;
        g[t0 + 1] = (s_l + gap - s_a) / gap;
        g[t0 + 2] = (s_a - 1.0 + gap) / gap;
        let Some(sh) = self.shape(x) else {
            g[3..].iter_mut().for_each(|v| *v = f64::NAN);
            return;
        };
        let n = self.frame.n;
        let mut st = [[0.0; 4]; MAX_PLANNED];
        let l0 = self.limit_row0();
        for k in 0..self.limit_points.len() {
            let rows = &mut g[l0 + k * n * PER_JOINT..l0 + (k + 1) * n * PER_JOINT];
            if !sh.state(self.tool, &self.limit_points[k], &mut st[..n]) {
                rows.iter_mut().for_each(|v| *v = f64::NAN);
                continue;
            }
            let t = self.torques(&st);
            let (_, dq, _) = split(&st, n);
            self.limit_rows(&t, &dq, rows);
        }
        let Some(pc) = self.path else { return };
        let p0 = self.path_row0();
        for c in 0..self.checks.len() {
            let w = &self.checks[c];
            g[p0 + c] = if sh.state(self.tool, w, &mut st[..n]) {
                let th: Vec<f64> = st[..n].iter().map(|s| s[0]).collect();
                pc.value(w.seg, &th, None)
            } else {
                f64::NAN
            };
        }
    }

    fn add_constraint_gradients(&mut self, x: &[f64], w: &[f64], out: &mut [f64]) {
        let np = self.np();
        let gap = self.min_gap;
        let t0 = self.time_row0();
        out[np] += (-w[t0] + w[t0 + 1]) / gap;
        out[np + 1] += (-w[t0 + 1] + w[t0 + 2]) / gap;
        let n = self.frame.n;
        let (l0, p0) = (self.limit_row0(), self.path_row0());
        let limits_active = w[l0..p0].iter().any(|v| *v != 0.0);
        let path_active = w[p0..].iter().any(|v| *v != 0.0);
        if !(limits_active || path_active) {
            return;
        }
        let Some(sh) = self.shapes(x) else { return };
        for k in 0..self.limit_points.len() {
            let rows = &w[l0 + k * n * PER_JOINT..l0 + (k + 1) * n * PER_JOINT];
            if rows.iter().all(|v| *v == 0.0) {
                continue;
            }
            let wh = self.limit_points[k].clone();
            let Some(ev) = self.eval(&sh, &wh, true) else {
                continue;
            };
            let t = self.torques(&ev.st);
            let (mut wt, mut wr) = ([0.0; MAX_PLANNED], [0.0; MAX_PLANNED]);
            for i in 0..n {
                let l = self.limits[i];
                let dq = ev.st[i][1];
                let (tm, dtm) = self.friction_torque(i, t[i], dq);
                let r = self.grid.drive(i).ratio();
                let (sgt, sgw) = (tm.signum(), (r * dq).signum());
                let [w0, w1, w2] = [rows[i * 3], rows[i * 3 + 1], rows[i * 3 + 2]];
                wt[i] = (w0 + w1) * sgt / l.peak;
                wr[i] = wt[i] * dtm - w1 * l.slope * sgw * r / l.peak + w2 * dq.signum() / l.speed;
            }
            let d = self.torque_jacobian(&ev);
            let sw = torque_weights(&d, n, &wt[..n], &wr[..n], &[0.0; MAX_PLANNED][..n]);
            self.add_state_gradient(&sh, &wh, &ev, &sw, out);
        }
        let Some(pc) = self.path else { return };
        let mut dg = [0.0; MAX_PLANNED];
        for c in 0..self.checks.len() {
            if w[p0 + c] == 0.0 {
                continue;
            }
            let wh = self.checks[c].clone();
            let Some(ev) = self.eval(&sh, &wh, true) else {
                continue;
            };
            let th: Vec<f64> = ev.st[..n].iter().map(|s| s[0]).collect();
            pc.value(wh.seg, &th, Some(&mut dg[..n]));
            let mut sw = [[0.0; 4]; MAX_PLANNED];
            for l in 0..n {
                sw[l][0] = w[p0 + c] * dg[l];
            }
            self.add_state_gradient(&sh, &wh, &ev, &sw, out);
        }
    }
}

/// J plus the jerk penalty as rows `sqrt(w_k len) T_m,i` and `sqrt(eps w_k len)
/// dddtheta_i` at the quadrature points (`len` the piece's duration), with their
/// Jacobian by the chain of the module doc.
impl<M: PlanningModel> LeastSquares for MovesNlp<'_, M> {
    fn rows(&self) -> usize {
        self.quad.len() * self.frame.n * if self.eps > 0.0 { 2 } else { 1 }
    }
    fn residuals(&mut self, x: &[f64], r: &mut [f64], jac: Option<&mut DMatrix<f64>>) {
        self.evaluations += 1;
        let (n, np, tt, eps) = (self.frame.n, self.np(), self.frame.tt, self.eps);
        let with_jac = jac.is_some();
        let sh = if with_jac {
            self.shapes(x)
        } else {
            self.shape(x).map(|centre| Shapes {
                centre,
                plus: vec![],
                minus: vec![],
                h: [0.0; EXTRA],
            })
        };
        let Some(sh) = sh else {
            r.iter_mut().for_each(|v| *v = f64::NAN);
            return;
        };
        let mut jac = jac;
        if let Some(j) = jac.as_deref_mut() {
            j.fill(0.0);
        }
        let nq = self.quad.len();
        let mut row = vec![0.0; np + EXTRA];
        for k in 0..nq {
            let wk = self.quad[k].1;
            let w = self.quad[k].0.clone();
            let Some(ev) = self.eval(&sh, &w, with_jac) else {
                r.iter_mut().for_each(|v| *v = f64::NAN);
                return;
            };
            let t = self.torques(&ev.st);
            let lam = sh.centre.length(w.seg);
            let sq = (wk * lam * tt).sqrt();
            let sqe = (eps * wk * lam * tt).sqrt();
            let dl = length_derivative(w.seg);
            for i in 0..n {
                r[k * n + i] = sq * t[i];
                if eps > 0.0 {
                    r[(nq + k) * n + i] = sqe * ev.st[i][3];
                }
            }
            let Some(j) = jac.as_deref_mut() else {
                continue;
            };
            let d = self.torque_jacobian(&ev);
            for i in 0..n {
                let mut wt = [0.0; MAX_PLANNED];
                wt[i] = sq;
                row.iter_mut().for_each(|v| *v = 0.0);
                let zero = [0.0; MAX_PLANNED];
                let sw = torque_weights(&d, n, &wt[..n], &zero[..n], &zero[..n]);
                self.add_state_gradient(&sh, &w, &ev, &sw, &mut row);
                for s in 0..2 {
                    row[np + s] += sq / (2.0 * lam) * t[i] * dl[s];
                }
                for (c, v) in row.iter().enumerate() {
                    j[(k * n + i, c)] = *v;
                }
                if eps > 0.0 {
                    row.iter_mut().for_each(|v| *v = 0.0);
                    let mut sw = [[0.0; 4]; MAX_PLANNED];
                    sw[i][3] = sqe;
                    self.add_state_gradient(&sh, &w, &ev, &sw, &mut row);
                    for s in 0..2 {
                        row[np + s] += sqe / (2.0 * lam) * ev.st[i][3] * dl[s];
                    }
                    for (c, v) in row.iter().enumerate() {
                        j[((nq + k) * n + i, c)] = *v;
                    }
                }
            }
        }
    }
}
