//! The direct method's optimiser: Levenberg-Marquardt on the residuals of `residuals`
//! (damping loop and step), inside rounds of the augmented Lagrangian that enforces
//! the motor torque limits of eq. (11) at the check points. What "converged" means
//! for both is stated in the module doc of [`super`].

use super::DirectOptions;
use super::basis::BasisTrajectory;
use super::limits::{limit_gaps, peak_on};
use super::residuals::{Fit, Scratches};
use crate::energy_optimal::{PlanError, PlanningModel, Problem, check_problem};
use nalgebra::{DMatrix, DVector};

/// The optimum as basis coefficients (no sampling): what the pick-point search needs.
#[derive(Debug, Clone)]
pub struct Coefficients {
    pub traj: BasisTrajectory,
    /// J by quadrature, N²·m²·s.
    pub j: f64,
    /// J plus the jerk penalty term.
    pub objective: f64,
    pub iterations: usize,
    /// Largest component of the gradient `J^T r` of the minimised sum of squares at
    /// the returned coefficients.
    pub grad_norm: f64,
    /// The scaled gradient `max_j |(J^T r)_j| / (|J_j| |r|)` there (the convergence
    /// measure, at most `sqrt(tolerance)` or the last step's relative decrease was).
    pub scaled_gradient: f64,
    /// Worst relative violation of the torque limits at the check points,
    /// `max_k max(0, |T_m,k| / L_k - 1)` (at most [`LIMIT_TOLERANCE`]); None without
    /// limits.
    pub limit_violation: Option<f64>,
}

/// Relative violation of a torque limit left after the augmented-Lagrangian rounds
/// beyond which the solve is an error ([`PlanError::LimitsInfeasible`]) rather than a
/// solution: 0.1 % of the limit (0.07 N·m of 70 N·m), below the precision of drive
/// data and ten times inside the 1 % the pick-point search allows between its own
/// check points.
pub const LIMIT_TOLERANCE: f64 = 1e-3;

/// State of one solve: the current coefficients and what is reported of them.
struct State {
    traj: BasisTrajectory,
    scr: Scratches,
    /// Levenberg-Marquardt iterations over all rounds.
    total_iter: usize,
    /// Largest gradient component at the current coefficients (after a run).
    grad_norm: f64,
    /// Scaled gradient at the current coefficients (after a run).
    scaled_gradient: f64,
    /// The last Levenberg-Marquardt run met its stopping test.
    converged: bool,
    /// J at the current coefficients.
    last_j: f64,
}

/// The augmented Lagrangian of the torque limits: rows `sqrt(rho h) max(0, |T| - L +
/// mu / rho)`, multipliers `mu >= 0` updated after each inner solve.
struct Penalty {
    /// Penalty weight (0: the first, unconstrained round).
    rho: f64,
    /// Multipliers, point-major (`k * n + joint`).
    mu: Vec<f64>,
    /// Rounds left.
    outer_left: i32,
    /// J and relative violation of the previous round.
    prev_j: f64,
    prev_viol: f64,
}

/// The Levenberg-Marquardt point: residuals, Jacobian, cost and damping.
struct Lm {
    r: DVector<f64>,
    jac: DMatrix<f64>,
    cost: f64,
    lambda: f64,
}

/// Solve with the direct method and return the coefficients. Torque limits, when
/// given, are enforced at `opt.limit_points` uniformly spaced check points.
pub fn solve_coefficients<M: PlanningModel>(
    p: &Problem<M>,
    opt: &DirectOptions,
    warm: Option<&[f64]>,
) -> Result<Coefficients, PlanError> {
    check_problem(p)?;
    if opt.basis < 1 || opt.quadrature < 4 {
        return Err(PlanError::BadInput(
            "direct method: basis >= 1 and quadrature >= 4".into(),
        ));
    }
    let (fit, poly7) = Fit::new(p, opt)?;
    let model = p.model;
    let mut st = State {
        traj: BasisTrajectory {
            poly7,
            coeffs: match warm {
                Some(w) if w.len() == fit.np => w.to_vec(),
                _ => vec![0.0; fit.np],
            },
            nb: fit.nb,
            m: fit.m,
        },
        scr: Scratches {
            dual: model.scratch::<num_dual::Dual64>(),
            f: model.scratch::<f64>(),
        },
        total_iter: 0,
        grad_norm: f64::INFINITY,
        scaled_gradient: f64::INFINITY,
        converged: false,
        last_j: f64::NAN,
    };
    // Motor torque limits (eq. (11)) by an augmented Lagrangian over the check points.
    // Its optimum does not depend on the starting point (a plain quadratic penalty's
    // does, through the final weight).
    let mut pen = Penalty {
        rho: 0.0,
        mu: vec![0.0; fit.constraint_blocks() * fit.lp.len() * fit.n],
        outer_left: if fit.constraint_blocks() > 0 { 40 } else { 1 },
        prev_j: f64::INFINITY,
        prev_viol: f64::INFINITY,
    };
    // a warm start is usually close: start almost undamped (Gauss-Newton)
    let lambda0 = if warm.is_some() { 1e-9 } else { 1e-4 };
    let mut violation = None;
    loop {
        fit.levenberg_marquardt(&mut st, &pen, lambda0, opt);
        if crate::interrupt::requested() {
            return Err(PlanError::Interrupted {
                method: "direct",
                iterations: st.total_iter,
            });
        }
        if fit.constraint_blocks() == 0 {
            break;
        }
        if let Some(v) = fit.penalty_round(&mut st, &mut pen)? {
            violation = Some(v);
            break;
        }
    }
    if !(st.converged && st.grad_norm.is_finite()) {
        return Err(PlanError::NoConvergence {
            method: "direct",
            iterations: st.total_iter,
            residual: st.scaled_gradient,
        });
    }
    let obj = fit
        .assemble(&st.traj, 0.0, &pen.mu, &mut st.scr, false)
        .objective;
    Ok(Coefficients {
        traj: st.traj,
        j: st.last_j,
        objective: obj,
        iterations: st.total_iter,
        grad_norm: st.grad_norm,
        scaled_gradient: st.scaled_gradient,
        limit_violation: violation,
    })
}

/// How one Levenberg-Marquardt iteration ended.
enum Step {
    /// A step was accepted and the relative decrease exceeds the tolerance: go on.
    Continue,
    /// A step was accepted with a relative decrease at most the tolerance.
    Small,
    /// No damping in 12 tries gave a step that does not raise the cost.
    Stuck,
}

/// Largest gradient component of `0.5 |r|^2`, `g = J^T r`, and the scaled gradient
/// `max_j |g_j| / (|J_j| |r|)` (the cosine between the residual and the Jacobian's
/// columns; 0 at a zero residual).
fn gradient(lm: &Lm) -> (DVector<f64>, f64) {
    let g = lm.jac.transpose() * &lm.r;
    let rn = lm.r.norm();
    let scaled = lm
        .jac
        .column_iter()
        .zip(g.iter())
        .map(|(col, gj)| {
            let d = col.norm() * rn;
            if d > 0.0 { gj.abs() / d } else { 0.0 }
        })
        .fold(0.0, nan_max);
    (g, scaled)
}

/// The larger of two numbers, NaN when either is.
fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

impl<M: PlanningModel> Fit<'_, M> {
    // coefficients, penalty, initial damping => coefficients after at most
    // `opt.max_iterations` iterations, with the gradient there and whether the run
    // converged (the test of the module doc)
    fn levenberg_marquardt(
        &self,
        st: &mut State,
        pen: &Penalty,
        lambda0: f64,
        opt: &DirectOptions,
    ) {
        let a = self.assemble(&st.traj, pen.rho, &pen.mu, &mut st.scr, true);
        let mut lm = Lm {
            cost: a.r.norm_squared(),
            r: a.r,
            jac: a.jac,
            lambda: lambda0,
        };
        st.last_j = a.j;
        let mut small_step = false;
        for _ in 0..opt.max_iterations {
            // a stop asked for (crate::interrupt) ends the solve in `solve_coefficients`
            if crate::interrupt::requested() {
                break;
            }
            match self.lm_iteration(st, &mut lm, pen, opt.tolerance) {
                Step::Continue => {}
                Step::Small => {
                    small_step = true;
                    break;
                }
                Step::Stuck => break,
            }
        }
        // lm.r and lm.jac are at the returned coefficients
        let (g, scaled) = gradient(&lm);
        st.grad_norm = g.iter().map(|x| x.abs()).fold(0.0, nan_max);
        st.scaled_gradient = scaled;
        st.converged = small_step || scaled <= opt.tolerance.sqrt();
    }

    // LM point => the next point, raising the damping until the cost does not grow
    // (at most 12 tries)
    fn lm_iteration(&self, st: &mut State, lm: &mut Lm, pen: &Penalty, tolerance: f64) -> Step {
        st.total_iter += 1;
        let jtj = lm.jac.transpose() * &lm.jac;
        let g = lm.jac.transpose() * &lm.r;
        for _try in 0..12 {
            let Some(cand) = self.lm_step(&st.traj, &jtj, &g, lm.lambda) else {
                lm.lambda *= 10.0;
                continue;
            };
            let c2 = self
                .assemble(&cand, pen.rho, &pen.mu, &mut st.scr, false)
                .r
                .norm_squared();
            if c2.is_finite() && c2 <= lm.cost {
                let rel = (lm.cost - c2) / lm.cost.max(1e-300);
                st.traj = cand;
                let a = self.assemble(&st.traj, pen.rho, &pen.mu, &mut st.scr, true);
                lm.r = a.r;
                lm.jac = a.jac;
                st.last_j = a.j;
                lm.cost = c2;
                lm.lambda = (lm.lambda * 0.3).max(1e-15);
                return if rel > tolerance {
                    Step::Continue
                } else {
                    Step::Small
                };
            }
            lm.lambda *= 10.0;
        }
        Step::Stuck
    }

    // coefficients, J^T J, gradient, damping => candidate coefficients (None: the
    // damped matrix is not positive definite)
    fn lm_step(
        &self,
        traj: &BasisTrajectory,
        jtj: &DMatrix<f64>,
        g: &DVector<f64>,
        lambda: f64,
    ) -> Option<BasisTrajectory> {
        let np = self.np;
        let mut a = jtj.clone();
        for d in 0..np {
            a[(d, d)] += lambda * (jtj[(d, d)] + 1e-12 * (1.0 + jtj[(d, d)]));
        }
        let ch = a.cholesky()?;
        let step = ch.solve(&(-g));
        let mut cand = traj.clone();
        for d in 0..np {
            cand.coeffs[d] += step[d];
        }
        Some(cand)
    }

    // coefficients => the gaps of every constraint row (torque `|T| - L`, speed
    // `c (|dq| - s)`), in the multipliers' layout, and the same relative to the limit
    fn gaps(&self, st: &mut State) -> (Vec<f64>, Vec<f64>) {
        let n = self.n;
        let (mut g, mut rel) = (Vec::new(), Vec::new());
        if let Some(l) = &self.limits {
            let t = limit_gaps(self.model, &st.traj, &self.lp, l, &mut st.scr.f);
            for (idx, x) in t.iter().enumerate() {
                g.push(*x);
                rel.push(x / l[idx % n]);
            }
        }
        if let Some(s) = &self.speeds {
            let mut x = vec![[0.0; 4]; n];
            for &u in &self.lp {
                st.traj.state(u * self.tt, &mut x);
                for i in 0..n {
                    let gap = x[i][1].abs() - s[i];
                    g.push(self.speed_scale[i] * gap);
                    rel.push(gap / s[i]);
                }
            }
        }
        (g, rel)
    }

    // coefficients after a round, penalty => updated penalty; the worst relative
    // violation when done (limits met, or converged, or out of rounds with the
    // violation within LIMIT_TOLERANCE), error when out of rounds beyond it
    fn penalty_round(&self, st: &mut State, pen: &mut Penalty) -> Result<Option<f64>, PlanError> {
        let (gaps, rel) = self.gaps(st);
        // largest violation relative to the limit
        let viol = rel.iter().map(|r| r.max(0.0)).fold(0.0, f64::max);
        pen.outer_left -= 1;
        if pen.rho == 0.0 {
            if viol <= 1e-6 {
                return Ok(Some(viol)); // the unconstrained optimum respects the limits
            }
            pen.rho = 1e3;
        } else {
            for (m, g) in pen.mu.iter_mut().zip(&gaps) {
                *m = (*m + pen.rho * g).max(0.0);
            }
            let converged =
                viol <= 1e-5 && (st.last_j - pen.prev_j).abs() <= 1e-9 * st.last_j.abs();
            if converged {
                return Ok(Some(viol));
            }
            if viol > 0.25 * pen.prev_viol {
                pen.rho *= 4.0;
            }
        }
        if pen.outer_left == 0 {
            if viol > LIMIT_TOLERANCE {
                return Err(self.infeasible(st, &rel));
            }
            return Ok(Some(viol));
        }
        pen.prev_j = st.last_j;
        pen.prev_viol = viol;
        Ok(None)
    }

    // coefficients, relative violations => the joint whose peak torque (or speed)
    // exceeds its limit the most
    fn infeasible(&self, st: &mut State, rel: &[f64]) -> PlanError {
        let n = self.n;
        let worst = (0..rel.len()).fold(0, |a, b| if rel[b] > rel[a] { b } else { a });
        if let Some(s) = &self.speeds
            && worst >= self.speed_block()
        {
            let i = (worst - self.speed_block()) % n;
            return PlanError::SpeedInfeasible {
                joint: i + 1,
                needed: s[i] * (1.0 + rel[worst]),
                limit: s[i],
            };
        }
        let l = self.limits.as_ref().expect("a torque row is the worst");
        let peak = peak_on(self.model, &st.traj, &self.lp, &mut st.scr.f);
        let (k, ratio) = peak
            .iter()
            .enumerate()
            .map(|(k, x)| (k, x / l[k]))
            .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
        PlanError::LimitsInfeasible {
            joint: k + 1,
            needed: ratio * l[k],
            limit: l[k],
        }
    }
}
