//! The start of a driven run: the static equilibrium of links and motors (Newton, `G`
//! from the rapier model), and the start at rest with the couplings preloaded; or,
//! when the plan starts moving (a log that begins mid-motion), the start in motion:
//! links at the plan's rates with the reducers deflected to carry the dynamic load
//! `M(theta) ddtheta + c(theta, dtheta) + G(theta)` of the rapier model.

use super::drive::{RunState, StepInputs};
use super::error::VpmWarning;
use super::servo::{ServoCommands, ServoGains};
use super::{DriveMode, VirtualPrototype, VpmError};
use crate::trajectory::Trajectory;
use nalgebra::{DMatrix, DVector};

/// Trial steps that preload the couplings with their steady drift before a driven run.
const PRELOAD_PASSES: usize = 4;

/// A plan whose start has a joint faster than this (rad/s) starts in motion
/// ([`VirtualPrototype::start_moving`]); slower, at rest in static equilibrium.
pub const MOVING_START_SPEED: f64 = 1e-6;

/// Convergence of the start in motion: the largest change of a link angle, rad.
const MOVING_START_TOLERANCE: f64 = 1e-12;

/// Time step of the load's rate along the plan at a start in motion, s.
const LOAD_RATE_STEP: f64 = 1e-4;

/// Step of the central differences of the mass matrix (Christoffel symbols), rad.
const CHRISTOFFEL_STEP: f64 = 1e-6;

impl VirtualPrototype {
    /// Start at rest at `theta_l` with the couplings already carrying the small drift
    /// that rapier's coupling solve settles to under the static load (PGS is cold-started
    /// every step and leaves a small steady residual). Starting with exact couplings
    /// instead makes the first step slip by that residual, a start-up transient. The
    /// drift is read from [`PRELOAD_PASSES`] trial steps, each from the state at rest
    /// preloaded with the previous estimate (active joints exact).
    ///
    /// A drift that is not finite or beyond [`super::VpmSettings::max_coupling_residual`]
    /// (the run would report it as divergence at once) is not applied: the start is then
    /// at rest with exact couplings, and the returned [`VpmWarning::PreloadDropped`]
    /// (kept in the run's summary) says so. Not an error: the run itself can proceed, and
    /// stops with `Diverged` if the state really blows up.
    pub(super) fn start_at_rest(
        &mut self,
        theta_l: &[f64],
        theta_m: &[f64],
        implicit: bool,
    ) -> Option<VpmWarning> {
        let n = theta_l.len();
        self.write_state(theta_l, &vec![0.0; n]);
        let mut inputs = StepInputs::new(n);
        inputs.theta_l.copy_from_slice(theta_l);
        inputs.theta_m_next.copy_from_slice(theta_m);
        for j in 0..n {
            let d = &self.model.drives[j];
            inputs.t_l[j] = d.k * (theta_m[j] / d.ratio - theta_l[j]);
        }
        let rs = RunState {
            theta_m: theta_m.to_vec(),
            dtheta_m: vec![0.0; n],
            t_hold: vec![0.0; n],
        };
        let exact: Vec<f64> = self
            .model
            .dofs
            .iter()
            .map(|d| d.coeff * theta_l[d.active] + d.offset)
            .collect();
        let zero = vec![0.0; exact.len()];
        let mut q = exact.clone();
        for pass in 0..PRELOAD_PASSES {
            self.apply_drive_torques(&inputs, &rs, implicit);
            self.rapier_step();
            self.read_state();
            let drift: Vec<f64> = self
                .model
                .couplings
                .iter()
                .map(|c| self.world.q[c.follower] - c.coeff * self.world.q[c.leader] - c.offset)
                .collect();
            if let Some(w) = self.unusable_drift(pass, &drift) {
                self.write_dofs(&exact, &zero);
                return Some(w);
            }
            q.copy_from_slice(&exact);
            // followers after their leaders (chains of mimics resolve in as many passes)
            for _ in 0..self.model.couplings.len() {
                for (c, cp) in self.model.couplings.iter().enumerate() {
                    q[cp.follower] = cp.coeff * q[cp.leader] + cp.offset + drift[c];
                }
            }
            self.write_dofs(&q, &zero);
        }
        None
    }

    // trial pass, coupling drifts => the warning if a drift is not finite or beyond the
    // divergence threshold of the couplings
    fn unusable_drift(&self, pass: usize, drift: &[f64]) -> Option<VpmWarning> {
        let limit = self.settings.max_coupling_residual;
        let c = drift.iter().position(|x| !(x.abs() <= limit))?;
        Some(VpmWarning::PreloadDropped {
            pass,
            coupling: self.model.couplings[c].name.clone(),
            drift: drift[c],
            limit,
        })
    }

    /// Newton solve of the static link equilibrium `K (theta_m(theta_l) / I - theta_l) =
    /// G(theta_l)`, with `G` from the rapier model and the motor angle given per joint as
    /// `theta_m = (a_j + K_j theta_l / I_j) / c_j` (`c_j = 0`: `theta_m = a_j` fixed).
    /// Returns link and motor angles. Runs on the live state: every residual moves the
    /// prototype to its iterate at rest (the run then writes its start over it).
    fn solve_equilibrium(
        &mut self,
        guess: &[f64],
        motor: &dyn Fn(usize, f64) -> f64,
    ) -> Result<(Vec<f64>, Vec<f64>), VpmError> {
        let n = guess.len();
        let mut th = guess.to_vec();
        let residual = |vpm: &mut Self, th: &[f64]| -> Result<Vec<f64>, VpmError> {
            let g = vpm.gravity_moving_to(th)?;
            Ok((0..n)
                .map(|j| {
                    let d = &vpm.model.drives[j];
                    d.k * (motor(j, th[j]) / d.ratio - th[j]) - g[j]
                })
                .collect())
        };
        // Tolerance: far below any torque of interest, above the rounding of K D.
        let scale = 1.0
            + self
                .gravity_moving_to(guess)?
                .iter()
                .fold(0.0f64, |a, x| a.max(x.abs()));
        let round = (0..n)
            .map(|j| 64.0 * f64::EPSILON * self.model.drives[j].k * (1.0 + guess[j].abs()))
            .fold(0.0f64, f64::max);
        let tol = (1e-11 * scale).max(round);
        let mut r = residual(self, &th)?;
        let mut iterations = 0;
        while r.iter().fold(0.0f64, |a, x| a.max(x.abs())) > tol {
            if iterations >= 30 {
                return Err(VpmError::Equilibrium {
                    residual: r.iter().fold(0.0f64, |a, x| a.max(x.abs())),
                    iterations,
                });
            }
            iterations += 1;
            let eps = 1e-7;
            let mut jac = DMatrix::zeros(n, n);
            for c in 0..n {
                let mut tp = th.clone();
                tp[c] += eps;
                let rp = residual(self, &tp)?;
                for i in 0..n {
                    jac[(i, c)] = (rp[i] - r[i]) / eps;
                }
            }
            let rhs = DVector::from_vec(r.clone());
            let Some(dx) = jac.lu().solve(&rhs) else {
                return Err(VpmError::Equilibrium {
                    residual: rhs.amax(),
                    iterations,
                });
            };
            for i in 0..n {
                th[i] -= dx[i];
            }
            let converged =
                dx.amax() < 1e-14 * (1.0 + th.iter().fold(0.0f64, |a, x| a.max(x.abs())));
            if th.iter().any(|x| !x.is_finite()) {
                return Err(VpmError::Equilibrium {
                    residual: f64::INFINITY,
                    iterations,
                });
            }
            r = residual(self, &th)?;
            if converged {
                break;
            }
        }
        let tm = (0..n).map(|j| motor(j, th[j])).collect();
        Ok((th, tm))
    }

    /// Static equilibrium with the motor held at `I theta_plan(0)`.
    pub(super) fn equilibrium(&mut self, plan0: &[f64]) -> Result<Vec<f64>, VpmError> {
        let tm: Vec<f64> = (0..plan0.len())
            .map(|j| self.model.drives[j].ratio * plan0[j])
            .collect();
        let motor = move |j: usize, _th: f64| tm[j];
        Ok(self.solve_equilibrium(plan0, &motor)?.0)
    }

    /// Static equilibrium of links and rotors under the servo's first command sample
    /// (rotor at rest: `T_m = T_l / I`, friction not engaged).
    pub(super) fn servo_equilibrium(
        &mut self,
        gains: &ServoGains,
        commands: &ServoCommands,
    ) -> Result<(Vec<f64>, Vec<f64>), VpmError> {
        let n = self.model.active_names.len();
        let c0: Vec<(f64, f64, f64, f64, f64)> = (0..n)
            .map(|j| {
                let d = &self.model.drives[j];
                let kp = gains.kp[j];
                let a = commands.torque_ff[0][j]
                    + kp * commands.theta_m_ref[0][j]
                    + gains.kd[j] * commands.dtheta_m_ref[0][j];
                (
                    a,
                    kp + d.k / (d.ratio * d.ratio),
                    d.k / d.ratio,
                    kp,
                    commands.theta_m_ref[0][j],
                )
            })
            .collect();
        let motor = move |j: usize, th: f64| {
            let (a, c, kr, kp, r0) = c0[j];
            if kp > 0.0 { (a + kr * th) / c } else { r0 }
        };
        let guess: Vec<f64> = (0..n)
            .map(|j| commands.theta_m_ref[0][j] / self.model.drives[j].ratio)
            .collect();
        self.solve_equilibrium(&guess, &motor)
    }
}

impl VirtualPrototype {
    /// The load the reducers carry when the links follow `(theta, dtheta, ddtheta)`:
    /// `M(theta) ddtheta + c(theta, dtheta) + G(theta)`, link side, N·m, from the rapier
    /// model (M and G on a copy of the multibody; the velocity terms from the
    /// Christoffel symbols of M, `c_i = sum_jk (dM_ij/dq_k - 1/2 dM_jk/dq_i) dq_j dq_k`,
    /// by central differences of [`CHRISTOFFEL_STEP`]). The simulation state is not
    /// changed.
    pub fn dynamic_load(
        &mut self,
        theta: &[f64],
        dtheta: &[f64],
        ddtheta: &[f64],
    ) -> Result<Vec<f64>, VpmError> {
        let n = theta.len();
        let m = self.mass_matrix(theta)?;
        let mut load = self.gravity(theta)?;
        let mut dm = Vec::with_capacity(n);
        for k in 0..n {
            let (mut a, mut b) = (theta.to_vec(), theta.to_vec());
            a[k] += CHRISTOFFEL_STEP;
            b[k] -= CHRISTOFFEL_STEP;
            dm.push((self.mass_matrix(&a)? - self.mass_matrix(&b)?) / (2.0 * CHRISTOFFEL_STEP));
        }
        for i in 0..n {
            for j in 0..n {
                load[i] += m[(i, j)] * ddtheta[j];
                for k in 0..n {
                    let g = dm[k][(i, j)] - 0.5 * dm[i][(j, k)];
                    load[i] += g * dtheta[j] * dtheta[k];
                }
            }
        }
        Ok(load)
    }

    /// The start of a plan that starts moving: the motor state from the plan (prescribed
    /// motor: `I plan(0)`, `I dplan(0)`) or the servo's first command, then
    /// [`Self::start_moving`].
    pub(super) fn start_in_motion(
        &mut self,
        mode: &DriveMode,
        plan: &dyn Trajectory,
        rs: &mut RunState,
    ) -> Result<(), VpmError> {
        let (p0, dp0, ddp0) = plan.at(0.0);
        if let DriveMode::Servo { commands, .. } = mode {
            rs.theta_m.copy_from_slice(&commands.theta_m_ref[0]);
            rs.dtheta_m.copy_from_slice(&commands.dtheta_m_ref[0]);
        } else {
            for (j, d) in self.model.drives.iter().enumerate() {
                rs.theta_m[j] = d.ratio * p0[j];
                rs.dtheta_m[j] = d.ratio * dp0[j];
            }
        }
        // the load's rate along the plan (one-sided, second order)
        let mut l = Vec::with_capacity(3);
        for i in 0..3 {
            let (q, dq, ddq) = plan.at(i as f64 * LOAD_RATE_STEP);
            l.push(self.dynamic_load(&q, &dq, &ddq)?);
        }
        let rate: Vec<f64> = (0..p0.len())
            .map(|j| (-3.0 * l[0][j] + 4.0 * l[1][j] - l[2][j]) / (2.0 * LOAD_RATE_STEP))
            .collect();
        let (tm, dtm) = (rs.theta_m.clone(), rs.dtheta_m.clone());
        self.start_moving(&tm, &dtm, &ddp0, &rate)
    }

    /// Start in motion: the motor at `(theta_m, dtheta_m)`; the reducers carry the
    /// dynamic load of the start and follow its rate `dload` (N·m/s), as they do in a
    /// motion under way: with the deflection `D = theta_m / I - theta_l`, `K D' = dload`
    /// (the quasi-static rate; `B D''` neglected) and `K D + B D' = load(theta_l,
    /// dtheta_l, ddplan0)`, solved by the fixed point `theta_l <- theta_m / I - (load -
    /// B D') / K` (a contraction: the load's stiffness is far below K); the links move
    /// at `dtheta_m / I - D'`. Couplings start exact (no preload at speed).
    pub(super) fn start_moving(
        &mut self,
        theta_m: &[f64],
        dtheta_m: &[f64],
        ddplan0: &[f64],
        dload: &[f64],
    ) -> Result<(), VpmError> {
        let n = theta_m.len();
        let d: Vec<(f64, f64, f64)> = self
            .model
            .drives
            .iter()
            .map(|d| (d.ratio, d.k, d.b))
            .collect();
        let dd: Vec<f64> = (0..n).map(|j| dload[j] / d[j].1).collect();
        let rate: Vec<f64> = (0..n).map(|j| dtheta_m[j] / d[j].0 - dd[j]).collect();
        let mut th: Vec<f64> = (0..n).map(|j| theta_m[j] / d[j].0).collect();
        let mut change = f64::INFINITY;
        for _ in 0..30 {
            let load = self.dynamic_load(&th, &rate, ddplan0)?;
            change = 0.0f64;
            for j in 0..n {
                let (ratio, k, b) = d[j];
                let next = theta_m[j] / ratio - (load[j] - b * dd[j]) / k;
                change = change.max((next - th[j]).abs());
                th[j] = next;
            }
            if !change.is_finite() {
                break;
            }
            // 1e-12 rad: below 1e-5 N·m of spring torque at the shipped stiffness, above
            // the rounding of the differenced mass matrix (about 5e-14 rad)
            if change <= MOVING_START_TOLERANCE {
                self.write_state(&th, &rate);
                return Ok(());
            }
        }
        Err(VpmError::MovingStart {
            change,
            iterations: 30,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::super::{VirtualPrototype, VpmSettings};
    use super::VpmWarning;
    use crate::description::Description;
    use crate::drives::Drives;
    use std::path::Path;

    /// A coupling drift beyond the divergence threshold is not preloaded: the start is at
    /// rest with exact couplings, and the warning names the coupling and its drift. At
    /// the default threshold the shipped robot's drift is preloaded (no warning).
    #[test]
    fn an_unusable_preload_is_dropped_with_a_warning() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let desc = Description::from_file(root.join("robots/palletizer.urdf")).unwrap();
        let drives = Drives::from_file(&root.join("robots/palletizer.drives.toml"), &desc).unwrap();
        let plan0 = [0.0, 1.2, 3.3, 0.0];
        for limit in [0.05, 1e-300] {
            let s = VpmSettings {
                max_coupling_residual: limit,
                ..VpmSettings::default()
            };
            let mut vpm = VirtualPrototype::new(&desc, &drives, &s).unwrap();
            let th = vpm.equilibrium(&plan0).unwrap();
            let tm: Vec<f64> = (0..4)
                .map(|j| vpm.model.drives[j].ratio * plan0[j])
                .collect();
            let w = vpm.start_at_rest(&th, &tm, false);
            vpm.read_state();
            let residual: Vec<f64> = vpm
                .model
                .couplings
                .iter()
                .map(|c| vpm.world.q[c.follower] - c.coeff * vpm.world.q[c.leader] - c.offset)
                .collect();
            let largest = residual.iter().fold(0.0f64, |a, x| a.max(x.abs()));
            if limit == 0.05 {
                assert_eq!(w, None);
                // preloaded: the couplings carry the steady drift
                assert!(largest > 0.0 && largest < limit, "{residual:?}");
                continue;
            }
            match w {
                Some(VpmWarning::PreloadDropped {
                    pass,
                    coupling,
                    drift,
                    limit: l,
                }) => {
                    assert_eq!((pass, l), (0, limit));
                    assert!(desc.joints.iter().any(|j| j.name == coupling), "{coupling}");
                    assert!(drift.abs() > limit);
                }
                None => panic!("expected the preload to be dropped"),
            }
            // exact couplings (to rounding)
            assert!(largest < 1e-12, "{residual:?}");
        }
    }
}
