//! The grid-energy objective's generalized Gauss-Newton matrix, for the damped Newton
//! solve of `newton_al`: the objective is a quadrature sum `sum_q w_q phi(z_q(x))` of the
//! smoothed grid power `phi` of the per-node quantities `z_q` (each modelled joint's
//! rigid motor torque and link rate), so
//!
//! ```text
//! H = sum_q w_q A_q^T H_q A_q  +  the jerk penalty's exact quadratic
//! H_q = slope sum_k losses_k v_k v_k^T + phi_bus'' u u^T,   v_k = dT_m,k / dz
//! ```
//!
//! with `A_q = dz_q / dx` (the rows of the gradient's chain rule), `losses_k >= 0` the
//! curvature of axis k's losses convex in its motor torque (copper, inverter), `T_m =
//! T_r + friction(w)` linearised (Gauss-Newton on the motor torque, as J's
//! Levenberg-Marquardt on the torque residuals), and the bus smoothing's curvature on
//! the bus power's gradient `u`. Both terms are positive semi-definite. Left out: the
//! curvature of the torques in `x` (the dynamics), of the friction's `tanh`, and of the
//! mechanical power `T_m w`, whose Hessian in z is indefinite (its integral is nearly a
//! boundary term, `Delta (KE + PE)`, where the bus does not clip); measured on the Fig. 6
//! task, clipping that part to its positive eigenvalue instead made the model so stiff
//! that the solve took 963 Newton iterations against BFGS's 154; this model took 448
//! alone and 127 with `newton_al`'s secant correction.

use super::grid_fit::GridNlp;
use super::newton_al::ModelHessian;
use crate::energy_optimal::grid::{GridCurvature, GridPartials};
use crate::energy_optimal::{MAX_PLANNED, PlanningModel};
use nalgebra::DMatrix;

impl<M: PlanningModel> ModelHessian for GridNlp<'_, '_, M> {
    fn objective_model(&mut self, x: &[f64], grad: &mut [f64], h: &mut DMatrix<f64>) -> f64 {
        self.evaluations += 1;
        self.traj.coeffs.copy_from_slice(x);
        grad.iter_mut().for_each(|g| *g = 0.0);
        h.fill(0.0);
        let (n, nb, tt, eps) = (self.fit.n, self.fit.nb, self.fit.tt, self.jerk);
        let np = self.fit.np;
        let nj = self.joints();
        let maps: Vec<[f64; MAX_PLANNED]> = (0..nj).map(|i| self.rate_map(i)).collect();
        let mut partials = GridPartials::default();
        let mut curv = GridCurvature::default();
        // z = (T_0, dq_0, T_1, dq_1, ...): rows of A, and B = Hz A
        let mut a = DMatrix::<f64>::zeros(2 * nj, np);
        let mut e = 0.0;
        for k in 0..self.fit.nodes.len() {
            let b = self.fit.qb[k].clone();
            let p = self.point(self.fit.nodes[k], &b, true);
            let w = self.fit.weights[k] * tt;
            e += w * self.grid.power_smooth_curvature(
                &p.t_r[..nj],
                &p.dq[..nj],
                &mut partials,
                &mut curv,
            );
            let d = p.jac.expect("asked for");
            a.fill(0.0);
            for i in 0..nj {
                for l in 0..n {
                    for (j, bj) in b.iter().enumerate() {
                        a[(2 * i, l * nb + j)] = d.jq[i][l] * bj[0]
                            + d.jdq[i][l] * bj[1] / tt
                            + d.jddq[i][l] * bj[2] / (tt * tt);
                        a[(2 * i + 1, l * nb + j)] = maps[i][l] * bj[1] / tt;
                    }
                }
            }
            // gradient: w (dphi/dz)^T A
            let mut dz = vec![0.0; 2 * nj];
            for i in 0..nj {
                dz[2 * i] = partials.d_torque[i];
                dz[2 * i + 1] = partials.d_rate[i];
            }
            // Hz: slope * sum_k losses_k v_k v_k^T + bus u u^T, v_k = (1, dT_m/d(dq)) on
            // joint k's pair
            let mut hz = DMatrix::<f64>::zeros(2 * nj, 2 * nj);
            let mut u = vec![0.0; 2 * nj];
            let s = curv.slope.max(0.0);
            for i in 0..nj {
                let (c, m) = (s * curv.losses[i].max(0.0), curv.torque_by_rate[i]);
                hz[(2 * i, 2 * i)] += c;
                hz[(2 * i, 2 * i + 1)] += c * m;
                hz[(2 * i + 1, 2 * i)] += c * m;
                hz[(2 * i + 1, 2 * i + 1)] += c * m * m;
                u[2 * i] = curv.bus_torque[i];
                u[2 * i + 1] = curv.bus_rate[i];
            }
            let bus = curv.bus.max(0.0);
            for r in 0..2 * nj {
                for c in 0..2 * nj {
                    hz[(r, c)] += bus * u[r] * u[c];
                }
            }
            for c in 0..np {
                let mut s = 0.0;
                for r in 0..2 * nj {
                    s += dz[r] * a[(r, c)];
                }
                grad[c] += w * s;
            }
            let bmat = &hz * &a;
            h.gemm_tr(w, &a, &bmat, 1.0);
            if eps > 0.0 {
                for i in 0..n {
                    let jerk = self.st[i][3];
                    e += eps * w * jerk * jerk;
                    let t3 = tt * tt * tt;
                    for (j, bj) in b.iter().enumerate() {
                        grad[i * nb + j] += 2.0 * eps * w * jerk * bj[3] / t3;
                        for (l, bl) in b.iter().enumerate() {
                            h[(i * nb + j, i * nb + l)] +=
                                2.0 * eps * w * bj[3] * bl[3] / (t3 * t3);
                        }
                    }
                }
            }
        }
        e
    }
}

/// The model's gradient is the objective's ([`Nlp::objective`]): a self-check of the
/// two code paths, and the model is positive semi-definite.
#[cfg(test)]
pub(super) fn check_model<M: PlanningModel>(g: &mut GridNlp<'_, '_, M>, x: &[f64]) -> f64 {
    use super::nlp::Nlp;
    let n = x.len();
    let (mut g1, mut g2) = (vec![0.0; n], vec![0.0; n]);
    let mut h = DMatrix::zeros(n, n);
    let f1 = g.objective(x, &mut g1);
    let f2 = g.objective_model(x, &mut g2, &mut h);
    assert!((f1 - f2).abs() <= 1e-12 * f1.abs().max(1.0), "{f1} vs {f2}");
    let scale = g1.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    for j in 0..n {
        assert!(
            (g1[j] - g2[j]).abs() <= 1e-10 * scale,
            "{j}: {} vs {}",
            g1[j],
            g2[j]
        );
    }
    let sym = (&h - h.transpose()).amax();
    assert!(sym <= 1e-12 * h.amax().max(1.0), "asymmetry {sym}");
    let eig = h.symmetric_eigenvalues();
    let (lo, hi) = eig
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), v| (a.min(*v), b.max(*v)));
    assert!(lo >= -1e-10 * hi, "eigenvalues {lo} .. {hi}");
    hi
}
