//! The moves problem as an NLP (method in `moves`): variables `[c, s_l, s_a]`; the
//! objective (J as `residuals`' sum of squares, or `GridNlp`'s grid energy); the rows,
//! in order: the vertical equalities of the lift and of the approach, then the
//! inequalities: `GridNlp`'s drive limits, the three segment-time bounds, one path row
//! per check point. Exact gradients (analytic basis derivatives, the tool Jacobian, the
//! path constraint's `dg/dtheta`).

use super::basis::basis_at;
use super::grid_fit::GridNlp;
use super::lm_al::LeastSquares;
use super::moves::MovesObjective;
use super::nlp::Nlp;
use crate::energy_optimal::PlanningModel;
use crate::energy_optimal::path::{PathConstraint, Segment, ToolPoint};
use nalgebra::DMatrix;

/// One end's vertical segment: the tool point there and the height to reach.
#[derive(Debug, Clone, Copy)]
pub(super) struct VerticalEnd {
    /// Tool point at the pick (lift) or the place (approach), m.
    pub(super) point: [f64; 3],
    /// Lift or approach height, m.
    pub(super) height: f64,
}

/// The moves NLP.
pub(super) struct MovesNlp<'a, 'f, M: PlanningModel> {
    pub(super) grid: GridNlp<'a, 'f, M>,
    pub(super) objective: MovesObjective,
    pub(super) tool: &'f dyn ToolPoint,
    pub(super) path: Option<&'f dyn PathConstraint>,
    /// `sigma_k = k / K`, k = 1..K.
    pub(super) sigma: Vec<f64>,
    pub(super) ends: [VerticalEnd; 2],
    /// `L_v`, m.
    pub(super) scale: f64,
    pub(super) min_gap: f64,
    /// Check points of the path rows (normalised time) and the basis values there.
    pub(super) checks: Vec<f64>,
    pub(super) check_basis: Vec<Vec<[f64; 4]>>,
    pub(super) evaluations: usize,
}

/// Joint angles and their u-derivatives at one point.
struct Joints {
    theta: [f64; 4],
    dtheta_du: [f64; 4],
}

impl<M: PlanningModel> MovesNlp<'_, '_, M> {
    /// Coefficients.
    pub(super) fn np(&self) -> usize {
        self.grid.fit.np
    }
    pub(super) fn set(&mut self, x: &[f64]) {
        let np = self.np();
        self.grid.traj.coeffs.copy_from_slice(&x[..np]);
    }
    /// Vertical rows per segment, `2 K + 1`.
    pub(super) fn vertical_rows(&self) -> usize {
        2 * self.sigma.len() + 1
    }
    /// Where the drive-limit, segment-time and path rows start.
    fn limit_row0(&self) -> usize {
        2 * self.vertical_rows()
    }
    fn time_row0(&self) -> usize {
        self.limit_row0() + Nlp::m(&self.grid)
    }
    fn path_row0(&self) -> usize {
        self.time_row0() + 3
    }

    /// Add a check point of the path rows (normalised time).
    pub(super) fn add_check(&mut self, u: f64) {
        let (nb, m) = (self.grid.fit.nb, self.grid.fit.m);
        self.checks.push(u);
        self.check_basis.push(basis_at(nb, m, u));
    }

    // normalised time u, basis values b => joint angles and their u-derivatives
    fn joints(&mut self, u: f64, b: &[[f64; 4]]) -> Joints {
        let (n, tt) = (self.grid.fit.n, self.grid.fit.tt);
        self.grid.traj.state_with(u, b, &mut self.grid.st);
        let mut j = Joints {
            theta: [0.0; 4],
            dtheta_du: [0.0; 4],
        };
        for i in 0..n {
            j.theta[i] = self.grid.st[i][0];
            j.dtheta_du[i] = self.grid.st[i][1] * tt;
        }
        j
    }

    /// The planned joints at normalised time u (current coefficients).
    pub(super) fn theta_at(&mut self, u: f64) -> Vec<f64> {
        let b = basis_at(self.grid.fit.nb, self.grid.fit.m, u);
        let n = self.grid.fit.n;
        self.joints(u, &b).theta[..n].to_vec()
    }

    // end e (0 lift, 1 approach), s => the nodes (u, du/ds) with sigma_K = 1 last
    fn nodes(&self, e: usize, s: f64) -> Vec<(f64, f64)> {
        self.sigma
            .iter()
            .map(|&sg| match e {
                0 => (s * sg, sg),
                _ => (1.0 - (1.0 - s) * sg, sg),
            })
            .collect()
    }

    // x (rows into g) or weights (gradients into out): the vertical rows of end e
    fn vertical(
        &mut self,
        x: &[f64],
        e: usize,
        g: Option<&mut [f64]>,
        grad: Option<(&[f64], &mut [f64])>,
    ) {
        let (n, nb, np) = (self.grid.fit.n, self.grid.fit.nb, self.np());
        let s = x[np + e];
        let end = self.ends[e];
        let last = self.sigma.len() - 1;
        let zrow = 2 * self.sigma.len();
        let mut g = g;
        let mut grad = grad;
        let mut jac = [0.0; 12];
        for (k, (u, dud)) in self.nodes(e, s).into_iter().enumerate() {
            let rows = if k == last { 3 } else { 2 };
            let row = |a: usize| if a < 2 { 2 * k + a } else { zrow };
            if let Some((w, _)) = &grad
                && (0..rows).all(|a| w[row(a)] == 0.0)
            {
                continue;
            }
            let b = basis_at(nb, self.grid.fit.m, u);
            let jt = self.joints(u, &b);
            let p = self
                .tool
                .tool_point(&jt.theta[..n], Some(&mut jac[..3 * n]));
            if let Some(g) = g.as_deref_mut() {
                for a in 0..rows {
                    let target = end.point[a] + if a == 2 { end.height } else { 0.0 };
                    g[row(a)] = (p[a] - target) / self.scale;
                }
            }
            if let Some((w, out)) = grad.as_mut() {
                for a in 0..rows {
                    let wa = w[row(a)] / self.scale;
                    if wa == 0.0 {
                        continue;
                    }
                    let mut ds = 0.0;
                    for i in 0..n {
                        let ja = jac[a * n + i];
                        ds += ja * jt.dtheta_du[i];
                        for (j, bj) in b.iter().enumerate() {
                            out[i * nb + j] += wa * ja * bj[0];
                        }
                    }
                    out[np + e] += wa * ds * dud;
                }
            }
        }
    }

    /// `h += sum_rows w_row grad^2 row` over the vertical rows of end e (weights in the
    /// rows' layout of that end): the basis chain of the module doc with the tool
    /// point's Hessian `d^2 p / dtheta^2` by central differences (step 1e-6 rad) of its
    /// analytic Jacobian.
    fn vertical_hessian(&mut self, x: &[f64], e: usize, w: &[f64], h: &mut DMatrix<f64>) {
        let (n, nb, np) = (self.grid.fit.n, self.grid.fit.nb, self.np());
        let tt = self.grid.fit.tt;
        let s = x[np + e];
        let last = self.sigma.len() - 1;
        let zrow = 2 * self.sigma.len();
        let mut jac = [0.0; 12];
        let (mut jp, mut jm) = ([0.0; 12], [0.0; 12]);
        for (k, (u, dud)) in self.nodes(e, s).into_iter().enumerate() {
            let rows = if k == last { 3 } else { 2 };
            let row = |a: usize| if a < 2 { 2 * k + a } else { zrow };
            if (0..rows).all(|a| w[row(a)] == 0.0) {
                continue;
            }
            let b = basis_at(nb, self.grid.fit.m, u);
            self.grid.traj.state_with(u, &b, &mut self.grid.st);
            let mut th = [0.0; 4];
            let (mut d1, mut d2) = ([0.0; 4], [0.0; 4]);
            for i in 0..n {
                th[i] = self.grid.st[i][0];
                d1[i] = self.grid.st[i][1] * tt;
                d2[i] = self.grid.st[i][2] * tt * tt;
            }
            self.tool.tool_point(&th[..n], Some(&mut jac[..3 * n]));
            // hess[a][i][j] = d^2 p_a / dtheta_i dtheta_j
            let mut hess = [[[0.0; 4]; 4]; 3];
            let step = 1e-6;
            for j in 0..n {
                let (mut a, mut c) = (th, th);
                a[j] += step;
                c[j] -= step;
                self.tool.tool_point(&a[..n], Some(&mut jp[..3 * n]));
                self.tool.tool_point(&c[..n], Some(&mut jm[..3 * n]));
                for r in 0..3 {
                    for i in 0..n {
                        hess[r][i][j] = (jp[r * n + i] - jm[r * n + i]) / (2.0 * step);
                    }
                }
            }
            for a in 0..rows {
                let wa = w[row(a)] / self.scale;
                if wa == 0.0 {
                    continue;
                }
                let ha = &hess[a];
                // coefficient block
                for i in 0..n {
                    for j in 0..n {
                        let hij = wa * 0.5 * (ha[i][j] + ha[j][i]);
                        for (l, bl) in b.iter().enumerate() {
                            for (mm, bm) in b.iter().enumerate() {
                                h[(i * nb + l, j * nb + mm)] += hij * bl[0] * bm[0];
                            }
                        }
                    }
                }
                // mixed coefficient - s and s - s
                let col = np + e;
                let mut hss = 0.0;
                for i in 0..n {
                    let hd: f64 = (0..n).map(|j| ha[i][j] * d1[j]).sum();
                    for (l, bl) in b.iter().enumerate() {
                        let v = wa * (hd * bl[0] + jac[a * n + i] * bl[1]) * dud;
                        h[(i * nb + l, col)] += v;
                        h[(col, i * nb + l)] += v;
                    }
                    hss += d1[i] * hd + jac[a * n + i] * d2[i];
                }
                h[(col, col)] += wa * hss * dud * dud;
            }
        }
    }

    // x => the path rows at the check points into g
    fn path_rows(&mut self, x: &[f64], g: &mut [f64]) {
        let Some(pc) = self.path else { return };
        let (n, np) = (self.grid.fit.n, self.np());
        for c in 0..self.checks.len() {
            let u = self.checks[c];
            let b = self.check_basis[c].clone();
            let jt = self.joints(u, &b);
            g[c] = pc.value(Segment::at(u, x[np], x[np + 1]), &jt.theta[..n], None);
        }
    }

    // x, weights => the path rows' gradients added to out
    fn path_gradients(&mut self, x: &[f64], w: &[f64], out: &mut [f64]) {
        let Some(pc) = self.path else { return };
        let (n, nb, np) = (self.grid.fit.n, self.grid.fit.nb, self.np());
        let mut dg = [0.0; 4];
        for c in 0..self.checks.len() {
            if w[c] == 0.0 {
                continue;
            }
            let u = self.checks[c];
            let b = self.check_basis[c].clone();
            let jt = self.joints(u, &b);
            pc.value(
                Segment::at(u, x[np], x[np + 1]),
                &jt.theta[..n],
                Some(&mut dg[..n]),
            );
            for i in 0..n {
                for (j, bj) in b.iter().enumerate() {
                    out[i * nb + j] += w[c] * dg[i] * bj[0];
                }
            }
        }
    }

    /// The smoothed grid energy (without the jerk term) at x.
    pub(super) fn grid_energy(&mut self, x: &[f64]) -> f64 {
        let np = self.np();
        let mut g = vec![0.0; np];
        let saved = self.grid.penalty_off();
        let e = Nlp::objective(&mut self.grid, &x[..np], &mut g);
        self.grid.penalty_restore(saved);
        e
    }
}

impl<M: PlanningModel> Nlp for MovesNlp<'_, '_, M> {
    fn n(&self) -> usize {
        self.np() + 2
    }
    fn m(&self) -> usize {
        self.path_row0()
            + if self.path.is_some() {
                self.checks.len()
            } else {
                0
            }
    }
    fn equalities(&self) -> usize {
        2 * self.vertical_rows()
    }

    fn objective(&mut self, x: &[f64], grad: &mut [f64]) -> f64 {
        self.evaluations += 1;
        let np = self.np();
        grad[np] = 0.0;
        grad[np + 1] = 0.0;
        match self.objective {
            MovesObjective::GridEnergy => Nlp::objective(&mut self.grid, &x[..np], &mut grad[..np]),
            MovesObjective::J => {
                self.set(x);
                let fit = self.grid.fit;
                let a = fit.assemble(&self.grid.traj, 0.0, &[], &mut self.grid.scr, true);
                let g = a.jac.transpose() * &a.r;
                for d in 0..np {
                    grad[d] = 2.0 * g[d];
                }
                a.r.norm_squared()
            }
        }
    }

    fn constraints(&mut self, x: &[f64], g: &mut [f64]) {
        self.set(x);
        let np = self.np();
        let vr = self.vertical_rows();
        let (eq, rest) = g.split_at_mut(2 * vr);
        let (lift, approach) = eq.split_at_mut(vr);
        self.vertical(x, 0, Some(lift), None);
        self.vertical(x, 1, Some(approach), None);
        let ml = Nlp::m(&self.grid);
        let (lim, rest) = rest.split_at_mut(ml);
        Nlp::constraints(&mut self.grid, &x[..np], lim);
        self.set(x);
        let (s_l, s_a, gap) = (x[np], x[np + 1], self.min_gap);
        rest[0] = (gap - s_l) / gap;
        rest[1] = (s_l + gap - s_a) / gap;
        rest[2] = (s_a - 1.0 + gap) / gap;
        self.path_rows(x, &mut rest[3..]);
    }

    fn add_constraint_gradients(&mut self, x: &[f64], w: &[f64], out: &mut [f64]) {
        self.set(x);
        let np = self.np();
        let vr = self.vertical_rows();
        self.vertical(x, 0, None, Some((&w[..vr], &mut *out)));
        self.vertical(x, 1, None, Some((&w[vr..2 * vr], &mut *out)));
        let (l0, t0, p0) = (self.limit_row0(), self.time_row0(), self.path_row0());
        Nlp::add_constraint_gradients(&mut self.grid, &x[..np], &w[l0..t0], &mut out[..np]);
        self.set(x);
        let gap = self.min_gap;
        out[np] += (-w[t0] + w[t0 + 1]) / gap;
        out[np + 1] += (-w[t0 + 1] + w[t0 + 2]) / gap;
        self.path_gradients(x, &w[p0..], out);
    }
}

/// J plus the jerk penalty as `residuals`' rows (the J objective only; the grid energy is
/// not a sum of squares), with zero columns for s_l and s_a.
impl<M: PlanningModel> LeastSquares for MovesNlp<'_, '_, M> {
    fn rows(&self) -> usize {
        let f = self.grid.fit;
        f.nodes.len() * f.n * if f.eps > 0.0 { 2 } else { 1 }
    }
    fn residuals(&mut self, x: &[f64], r: &mut [f64], jac: Option<&mut DMatrix<f64>>) {
        debug_assert_eq!(self.objective, MovesObjective::J);
        self.evaluations += 1;
        self.set(x);
        let (np, k) = (self.np(), self.rows());
        let fit = self.grid.fit;
        let a = fit.assemble(&self.grid.traj, 0.0, &[], &mut self.grid.scr, jac.is_some());
        r.copy_from_slice(a.r.as_slice());
        if let Some(j) = jac {
            j.fill(0.0);
            j.view_mut((0, 0), (k, np)).copy_from(&a.jac);
        }
    }
    /// The vertical rows' curvature (the tool point's nonlinearity carries their large
    /// multipliers; without it Gauss-Newton's model is poor: measured, issue 11).
    fn add_constraint_hessian(&mut self, x: &[f64], w: &[f64], h: &mut DMatrix<f64>) {
        self.set(x);
        let vr = self.vertical_rows();
        self.vertical_hessian(x, 0, &w[..vr], h);
        self.vertical_hessian(x, 1, &w[vr..2 * vr], h);
    }
}
