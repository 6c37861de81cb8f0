//! Multiple shooting at one jerk penalty: the segmentation, the unknowns (momenta at
//! t = 0, full states at the further segment starts), the residuals (continuity and
//! end conditions) with their exact Jacobian, and the damped, simplified Newton method
//! that zeroes them.

use super::IndirectOptions;
use super::guess::fast_rate;
use super::integrate::{integrate, segment_jac};
use crate::energy_optimal::{PlanError, PlanningModel, Problem, Solution};
use nalgebra::linalg::LU;
use nalgebra::{DMatrix, DVector, Dyn};
use num_dual::Dual;

/// One shooting problem at a fixed penalty: sizes, segmentation and RK4 grid.
pub(super) struct Shooting<'a, M: PlanningModel> {
    pub(super) p: &'a Problem<'a, M>,
    pub(super) model: &'a M,
    /// Jerk penalty (0: position-velocity problem).
    pub(super) eps: f64,
    /// Planned joints.
    pub(super) n: usize,
    /// Derivatives fixed at each end: 2 or 3.
    pub(super) order: usize,
    /// State size `2 order n`.
    pub(super) ns: usize,
    /// Known components at t = 0 (and conditions at t = T): `order n`.
    pub(super) nk: usize,
    /// Segments.
    pub(super) m: usize,
    /// RK4 steps per segment.
    pub(super) steps: usize,
    /// RK4 step, s.
    pub(super) h: f64,
    /// Segment length, s.
    pub(super) seg_t: f64,
    /// Unknowns: `ns - nk` momenta at 0, then `ns` per further segment start.
    pub(super) nz: usize,
}

/// Residuals and, when asked for, their Jacobian.
type Residual = (DVector<f64>, Option<DMatrix<f64>>);

/// The Newton iteration's state.
struct Newton {
    z: Vec<f64>,
    r: DVector<f64>,
    rnorm: f64,
    lu: LU<f64, Dyn, Dyn>,
    /// `lu` was factored at the current `z`.
    fresh: bool,
    iterations: usize,
}

/// Multiple shooting at jerk penalty `eps` (0: position-velocity problem) from the
/// state guess `guess(t)`; returns the solution, the full states at the RK4 steps and
/// the RK4 step.
pub(super) fn shoot<M: PlanningModel>(
    p: &Problem<M>,
    opt: &IndirectOptions,
    eps: f64,
    guess: &dyn Fn(f64) -> Vec<f64>,
) -> Result<(Solution, Vec<Vec<f64>>, f64), PlanError> {
    let sh = Shooting::new(p, opt, eps);
    let z = sh.initial_unknowns(guess);
    let nt = sh.newton(opt, z)?;
    sh.solution(&nt.z, nt.iterations, nt.rnorm)
}

/// Convergence scale: 1 + the largest unknown (momenta can be large numbers).
fn scale(z: &[f64]) -> f64 {
    1.0 + z.iter().fold(0.0f64, |a, b| a.max(b.abs()))
}

impl<'a, M: PlanningModel> Shooting<'a, M> {
    // problem, options, penalty => sizes, segments and steps
    fn new(p: &'a Problem<'a, M>, opt: &IndirectOptions, eps: f64) -> Self {
        let model = p.model;
        let n = model.n();
        let order = if eps > 0.0 { 3 } else { 2 }; // derivatives fixed at each end
        let ns = 2 * order * n;
        let nk = order * n;
        let tt = p.duration;
        // With the jerk penalty the equations have fast modes e^{+-r t}, r = sqrt(
        // lambda_max(A^T A) / eps) (boundary layers of width 1/r): shooting over a
        // segment amplifies errors by e^{r L}, so segments are kept to r L <= 4 and
        // steps to r h <= 0.5.
        let (m, steps) = if eps > 0.0 {
            let r = fast_rate(model, &p.start, eps);
            let m = opt.segments.max((r * tt / 4.0).ceil() as usize);
            // keep the total step count of the default segmentation, or r h <= 0.5
            let total = opt.segments * opt.steps_per_segment;
            let steps = total
                .div_ceil(m)
                .max((r * tt / (0.5 * m as f64)).ceil() as usize);
            (m, steps)
        } else {
            (opt.segments, opt.steps_per_segment)
        };
        let h = tt / (m * steps) as f64;
        let seg_t = tt / m as f64;
        // unknowns: momenta at 0 (ns - nk), then full states at segment starts
        let nz = (ns - nk) + ns * (m - 1);
        Shooting {
            p,
            model,
            eps,
            n,
            order,
            ns,
            nk,
            m,
            steps,
            h,
            seg_t,
            nz,
        }
    }

    // guess(t) => unknowns z at the segment starts
    fn initial_unknowns(&self, guess: &dyn Fn(f64) -> Vec<f64>) -> Vec<f64> {
        let (ns, nk) = (self.ns, self.nk);
        let mut z = vec![0.0; self.nz];
        let g0 = guess(0.0);
        z[..ns - nk].copy_from_slice(&g0[nk..]);
        for j in 1..self.m {
            let g = guess(j as f64 * self.seg_t);
            z[(ns - nk) + (j - 1) * ns..(ns - nk) + j * ns].copy_from_slice(&g);
        }
        z
    }

    // unknowns z, segment j => full start state of segment j
    pub(super) fn x_start(&self, z: &[f64], j: usize) -> Vec<f64> {
        let (n, ns, nk) = (self.n, self.ns, self.nk);
        if j == 0 {
            let mut x = vec![0.0; ns];
            x[..n].copy_from_slice(&self.p.start);
            x[nk..].copy_from_slice(&z[..ns - nk]);
            x
        } else {
            z[(ns - nk) + (j - 1) * ns..(ns - nk) + j * ns].to_vec()
        }
    }

    /// The divergence error of segment j.
    pub(super) fn diverged(&self, j: usize) -> PlanError {
        PlanError::Diverged {
            method: "indirect",
            time: j as f64 * self.seg_t,
        }
    }

    // start state of segment j => its end state (and sensitivities with `with_jac`)
    fn segment_end(
        &self,
        x0: &[f64],
        j: usize,
        with_jac: bool,
    ) -> Result<(Vec<f64>, Option<DMatrix<f64>>), PlanError> {
        let (model, eps, h, steps) = (self.model, self.eps, self.h, self.steps);
        if with_jac {
            match segment_jac(model, eps, x0, h, steps)? {
                Some((e, s)) => Ok((e, Some(s))),
                None => Err(self.diverged(j)),
            }
        } else {
            let mut scr = model.scratch::<Dual<f64>>();
            match integrate(model, &mut scr, eps, x0, h, steps, None) {
                Some(e) => Ok((e, None)),
                None => Err(self.diverged(j)),
            }
        }
    }

    // unknowns z => shooting residuals (and their Jacobian with `with_jac`)
    fn residual(&self, z: &[f64], with_jac: bool) -> Result<Residual, PlanError> {
        let (n, ns, nk, m) = (self.n, self.ns, self.nk, self.m);
        let mut r = DVector::zeros(self.nz);
        let mut jac = if with_jac {
            Some(DMatrix::zeros(self.nz, self.nz))
        } else {
            None
        };
        for j in 0..m {
            let x0 = self.x_start(z, j);
            let (end, sens) = self.segment_end(&x0, j, with_jac)?;
            // columns of this segment's start unknowns
            let (col0, cols): (usize, Vec<usize>) = if j == 0 {
                (0, (nk..ns).collect())
            } else {
                ((ns - nk) + (j - 1) * ns, (0..ns).collect())
            };
            // continuity with the next segment's start, or the end conditions
            let (row0, rows) = if j + 1 < m {
                let row0 = ns * j;
                let next = self.x_start(z, j + 1);
                for i in 0..ns {
                    r[row0 + i] = end[i] - next[i];
                }
                (row0, ns)
            } else {
                let row0 = ns * (m - 1);
                for i in 0..nk {
                    let target = if i < n { self.p.goal[i] } else { 0.0 };
                    r[row0 + i] = end[i] - target;
                }
                (row0, nk)
            };
            if let (Some(jm), Some(s)) = (jac.as_mut(), &sens) {
                for i in 0..rows {
                    for (ci, &c) in cols.iter().enumerate() {
                        jm[(row0 + i, col0 + ci)] = s[(i, c)];
                    }
                    if j + 1 < m {
                        jm[(row0 + i, (ns - nk) + j * ns + i)] = -1.0;
                    }
                }
            }
        }
        Ok((r, jac))
    }

    // unknowns z => Newton state at z: residual, its norm and a fresh factorisation
    fn newton_start(&self, z: Vec<f64>) -> Result<Newton, PlanError> {
        let (r, mut jac) = self.residual(&z, true)?;
        let rnorm = r.amax();
        let lu = jac.take().expect("jacobian").lu();
        Ok(Newton {
            z,
            r,
            rnorm,
            lu,
            fresh: true,
            iterations: 0,
        })
    }

    // Newton state => residual and factorisation fresh at its z (rnorm unchanged)
    fn refresh(&self, nt: &mut Newton) -> Result<(), PlanError> {
        let (r2, j2) = self.residual(&nt.z, true)?;
        nt.r = r2;
        nt.lu = j2.expect("jacobian").lu();
        nt.fresh = true;
        Ok(())
    }

    // z, Newton step, residual at z => the first halved step that decreases the
    // residual (candidate unknowns and their residual), None after 30 halvings
    fn line_search(
        &self,
        z: &[f64],
        step: &DVector<f64>,
        r: &DVector<f64>,
    ) -> Option<(Vec<f64>, DVector<f64>)> {
        let mut alpha = 1.0;
        for _ in 0..30 {
            let cand: Vec<f64> = z
                .iter()
                .zip(step.iter())
                .map(|(a, b)| a + alpha * b)
                .collect();
            match self.residual(&cand, false) {
                Ok((rc, _))
                    if rc.amax().is_finite() && rc.norm() < r.norm() * (1.0 - 1e-4 * alpha) =>
                {
                    return Some((cand, rc));
                }
                _ => alpha *= 0.5,
            }
        }
        None
    }

    // Newton state, accepted candidate => state at the candidate; a fresh Jacobian
    // when the residual fell by less than half, else the old factorisation is kept
    fn accept(&self, nt: &mut Newton, cand: Vec<f64>, rc: DVector<f64>) -> Result<(), PlanError> {
        let ratio = rc.norm() / nt.r.norm();
        nt.z = cand;
        if ratio > 0.5 {
            self.refresh(nt)?;
        } else {
            nt.r = rc;
            nt.fresh = false;
        }
        nt.rnorm = nt.r.amax();
        Ok(())
    }

    // initial unknowns => converged Newton state
    //
    // Newton's method with exact Jacobians, reused while they still converge fast
    // (simplified Newton: a fresh Jacobian whenever the residual falls by less than
    // half, or the line search fails with an old one). Converged means the largest
    // shooting residual is at most `tolerance (1 + max |z|)`; anything else (out of
    // iterations, or no decreasing step along the Newton direction of a fresh
    // Jacobian) is `NoConvergence` with the residual at the last iterate. A stop asked
    // for (crate::interrupt) is `Interrupted`, polled once per iteration.
    fn newton(&self, opt: &IndirectOptions, z: Vec<f64>) -> Result<Newton, PlanError> {
        let mut nt = self.newton_start(z)?;
        let no_convergence = |nt: &Newton| PlanError::NoConvergence {
            method: "indirect",
            iterations: nt.iterations,
            residual: nt.rnorm,
        };
        while nt.rnorm > opt.tolerance * scale(&nt.z) {
            if nt.iterations >= opt.max_iterations {
                return Err(no_convergence(&nt));
            }
            if crate::interrupt::requested() {
                return Err(PlanError::Interrupted {
                    method: "indirect",
                    iterations: nt.iterations,
                });
            }
            nt.iterations += 1;
            let Some(step) = nt.lu.solve(&(-&nt.r)) else {
                return Err(PlanError::Singular {
                    method: "indirect",
                    what: "Newton matrix of the shooting residuals",
                });
            };
            // damped Newton: halve the step until the residual decreases
            let Some((cand, rc)) = self.line_search(&nt.z, &step, &nt.r) else {
                if !nt.fresh {
                    // the old Jacobian failed: take a fresh one here and retry
                    self.refresh(&mut nt)?;
                    continue;
                }
                // a fresh Jacobian and still no decrease: stuck above the tolerance
                return Err(no_convergence(&nt));
            };
            self.accept(&mut nt, cand, rc)?;
        }
        Ok(nt)
    }
}
