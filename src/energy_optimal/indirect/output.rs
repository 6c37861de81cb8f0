//! The converged shooting solution as a [`Solution`]: the RK4 samples of every
//! segment, the accelerations there, the boundary residual, and J (with the jerk term)
//! by quadrature on the RK4 grid.

use super::integrate::integrate;
use super::rhs::rhs;
use super::shoot::Shooting;
use crate::energy_optimal::{Boundary, PlanError, PlanningModel, Solution, limit_check};
use crate::trajectory::Sampled;
use num_dual::Dual;

/// Integral of uniformly sampled values (step h): Boole's rule (Simpson plus one
/// Richardson extrapolation) when the interval count is a multiple of 4, else Simpson
/// (even) or the trapezoid rule.
fn integrate_samples(f: &[f64], h: f64) -> f64 {
    let m = f.len() - 1;
    let simpson = |step: usize| -> f64 {
        let k = m / step;
        let mut s = f[0] + f[m];
        for i in 1..k {
            s += if i % 2 == 1 { 4.0 } else { 2.0 } * f[i * step];
        }
        s * h * step as f64 / 3.0
    };
    if m % 4 == 0 && m >= 4 {
        let (s1, s2) = (simpson(1), simpson(2));
        s1 + (s1 - s2) / 15.0
    } else if m % 2 == 0 {
        simpson(1)
    } else {
        let inner: f64 = f[1..m].iter().sum();
        h * (0.5 * (f[0] + f[m]) + inner)
    }
}

impl<M: PlanningModel> Shooting<'_, M> {
    // converged unknowns, Newton's iterations and residual => solution, full states at
    // the RK4 steps, RK4 step
    pub(super) fn solution(
        &self,
        z: &[f64],
        iterations: usize,
        rnorm: f64,
    ) -> Result<(Solution, Vec<Vec<f64>>, f64), PlanError> {
        let (p, model, eps, h) = (self.p, self.model, self.eps, self.h);
        let samples = self.converged_samples(z)?;
        let traj = self.sampled(&samples)?;
        let bres = self.boundary_residual(&samples);
        let (jv, jerk) = self.objective_terms(&samples, &traj);
        let (peak, met, violation) = limit_check(model, &traj, &p.torque_limits);
        let sol = Solution {
            method: "indirect",
            boundary: if eps > 0.0 {
                Boundary::Full { jerk_penalty: eps }
            } else {
                Boundary::PositionVelocity
            },
            trajectory: traj,
            j: jv,
            objective: jv + eps * jerk,
            iterations,
            boundary_residual: bres,
            max_abs_tm: peak,
            limits_met: met,
            limit_violation: violation,
            solver_residual: rnorm,
        };
        Ok((sol, samples, h))
    }

    // converged unknowns => the RK4 states of every segment, end to end
    fn converged_samples(&self, z: &[f64]) -> Result<Vec<Vec<f64>>, PlanError> {
        let (model, eps, h, steps) = (self.model, self.eps, self.h, self.steps);
        let mut samples = Vec::new();
        for j in 0..self.m {
            let x0 = self.x_start(z, j);
            let mut seg = Vec::new();
            let mut scr = model.scratch::<Dual<f64>>();
            integrate(model, &mut scr, eps, &x0, h, steps, Some(&mut seg))
                .ok_or(self.diverged(j))?;
            if j > 0 {
                seg.remove(0);
            }
            samples.extend(seg);
        }
        Ok(samples)
    }

    // states => sampled trajectory; accelerations from the state (full) or from the
    // right-hand side
    fn sampled(&self, samples: &[Vec<f64>]) -> Result<Sampled, PlanError> {
        let (model, eps, n) = (self.model, self.eps, self.n);
        let mut scr = model.scratch::<Dual<f64>>();
        let mut out = vec![0.0; self.ns];
        let mut qs = Vec::with_capacity(samples.len());
        let mut dqs = Vec::with_capacity(samples.len());
        let mut ddqs = Vec::with_capacity(samples.len());
        for x in samples {
            rhs(model, &mut scr, eps, x, &mut out);
            qs.push(x[..n].to_vec());
            dqs.push(x[n..2 * n].to_vec());
            ddqs.push(out[n..2 * n].to_vec());
        }
        Sampled::new("energy_optimal_indirect", self.h, qs, dqs, ddqs)
            .map_err(|e| PlanError::BadInput(e.to_string()))
    }

    // states => largest deviation from the boundary conditions at both ends
    fn boundary_residual(&self, samples: &[Vec<f64>]) -> f64 {
        let (p, n) = (self.p, self.n);
        let mut bres: f64 = 0.0;
        let first = &samples[0];
        let last = samples.last().expect("samples");
        for i in 0..n {
            bres = bres
                .max((first[i] - p.start[i]).abs())
                .max((last[i] - p.goal[i]).abs());
            bres = bres.max(first[n + i].abs()).max(last[n + i].abs());
            if self.order == 3 {
                bres = bres.max(first[2 * n + i].abs()).max(last[2 * n + i].abs());
            }
        }
        bres
    }

    // states, trajectory => (J, integral of the squared jerk) on the RK4 grid:
    // Simpson's rule with one Richardson step (Boole's rule, O(h^6)) when the interval
    // count allows, else Simpson or trapezoid
    fn objective_terms(&self, samples: &[Vec<f64>], traj: &Sampled) -> (f64, f64) {
        let (model, eps, n) = (self.model, self.eps, self.n);
        let mut s64 = model.scratch::<f64>();
        let mut tm = vec![0.0; n];
        let mut fj = Vec::with_capacity(samples.len());
        let mut fk = Vec::with_capacity(samples.len());
        for (k, x) in samples.iter().enumerate() {
            model.motor_torques(&mut s64, &traj.q[k], &traj.dq[k], &traj.ddq[k], &mut tm);
            fj.push(tm.iter().map(|v| v * v).sum::<f64>());
            fk.push(if self.order == 3 {
                (0..n)
                    .map(|i| (x[5 * n + i] * 0.5 / eps).powi(2))
                    .sum::<f64>()
            } else {
                0.0
            });
        }
        (
            integrate_samples(&fj, self.h),
            integrate_samples(&fk, self.h),
        )
    }
}
