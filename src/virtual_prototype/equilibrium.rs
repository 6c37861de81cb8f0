//! The start of a driven run: the static equilibrium of links and motors (Newton, `G`
//! from the rapier model), and the start at rest with the couplings preloaded.

use super::drive::{RunState, StepInputs};
use super::error::VpmWarning;
use super::servo::{ServoCommands, ServoGains};
use super::{VirtualPrototype, VpmError};
use nalgebra::{DMatrix, DVector};

/// Trial steps that preload the couplings with their steady drift before a driven run.
const PRELOAD_PASSES: usize = 4;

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
