//! Massless-pivot regularisation: the armature that keeps the tree mass matrix regular,
//! its exact compensation in the constrained dynamics, and the regularity checks
//! ([`Regularisation`] reports the effect).

use super::error::CompensationFailure;
use super::{VirtualPrototype, VpmError};
use nalgebra::DMatrix;

/// A mimic follower whose own body's moment of inertia about the follower's axis is
/// below this, kg·m², is regularised like a massless body. The shipped pivot
/// `parallel_arm_pivot` has 0.01 kg·m² (its pin and bearings), in series with the
/// parallel arm on the same axis; the next lightest follower (`elbow_level`) has
/// 0.21 kg·m². A follower that light makes the coupling rows nearly dependent, and
/// rapier's PGS then holds the couplings poorly: without the armature the shipped
/// robot's coupling residual and rigid-limit error grow several times (measured in
/// `tests/virtual_prototype.rs`).
pub const LIGHT_AXIAL_INERTIA: f64 = 0.05;

/// Largest softening bound `sum_i |d_i| (M^-1)_ii` of the compensation: the tree mass
/// matrix `M + diag(d)` then stays positive definite (softened at most by a factor 2).
pub const COMPENSATION_BOUND: f64 = 0.5;

/// Whether the regularisation is compensated, and why not.
#[derive(Debug, Clone, PartialEq)]
pub enum CompensationStatus {
    /// Applied, checked at `theta` (the description's mid-range configuration), where the
    /// softening bound was `bound` (at most [`COMPENSATION_BOUND`]).
    Applied { theta: Vec<f64>, bound: f64 },
    /// Off by [`super::VpmSettings::compensate_regularisation`]: the armature acts on the
    /// dynamics, by [`Regularisation::delta_mass_matrix`].
    Disabled,
    /// No DoF is regularised: nothing to compensate.
    NotNeeded,
}

impl CompensationStatus {
    /// `true` when the compensation acts.
    pub fn applied(&self) -> bool {
        matches!(self, CompensationStatus::Applied { .. })
    }
}

/// The exact effect of the regularisation on the active coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct Regularisation {
    /// Description joints that received the armature.
    pub joints: Vec<String>,
    /// Armature per regularised DoF, kg·m².
    pub armature: f64,
    /// Compensating (negative) armatures, kg·m², by joint (empty if not compensated).
    pub compensation: Vec<(String, f64)>,
    /// `S^T diag(armature) S`, kg·m², added to the active-coordinate mass matrix (no
    /// gravity, no Coriolis terms: the armature is a constant generalized inertia).
    pub delta_mass_matrix: DMatrix<f64>,
    /// Whether the compensation is applied, and why not. (A compensation that was asked
    /// for but fails is an error of [`VirtualPrototype::new`], never a silent skip.)
    pub status: CompensationStatus,
}

impl VirtualPrototype {
    /// The regularisation and its exact effect on the active mass matrix.
    pub fn regularisation(&self) -> Regularisation {
        let n = self.model.active_names.len();
        let mut dm = DMatrix::zeros(n, n);
        for (i, d) in self.model.dofs.iter().enumerate() {
            dm[(d.active, d.active)] += self.model.armature[i] * d.coeff * d.coeff;
        }
        Regularisation {
            joints: self
                .model
                .regularised
                .iter()
                .map(|&i| self.model.joint_names[self.model.dofs[i].joint].clone())
                .collect(),
            armature: self.settings.regularisation_armature,
            compensation: self
                .model
                .dofs
                .iter()
                .zip(&self.model.armature)
                .filter(|(_, a)| **a < 0.0)
                .map(|(d, a)| (self.model.joint_names[d.joint].clone(), *a))
                .collect(),
            delta_mass_matrix: dm,
            status: self.model.compensation.clone(),
        }
    }

    /// Error unless the tree mass matrix (with armature) at `theta` is positive definite.
    fn check_regular(&mut self, theta: &[f64]) -> Result<DMatrix<f64>, VpmError> {
        self.set_configuration(theta)?;
        let mt = self.tree_mass_matrix();
        let eig = nalgebra::SymmetricEigen::new(mt.clone()).eigenvalues;
        let (min, max) = (eig.min(), eig.max());
        if !(min > 1e-9 * max.max(1e-300)) {
            return Err(VpmError::Singular {
                file: self.model.file.clone(),
                theta: theta.to_vec(),
                min_eigenvalue: min,
            });
        }
        Ok(mt)
    }

    /// Cancel the regularisation in the constrained dynamics: for each regularised DoF
    /// (armature `a`, `q = c theta_k + o`) put `-a c^2 / c_i^2` on the DoF `i` that
    /// follows the same `theta_k` and has the largest tree Schur inertia
    /// `1 / (M^-1)_ii`. Error unless `sum_i |d_i| (M^-1)_ii <= 1/2`
    /// ([`COMPENSATION_BOUND`], which bounds the softening of the tree mass matrix to a
    /// factor 2, so it stays positive definite), or if the tree mass matrix has no inverse
    /// or a regularised DoF no partner. Returns the bound.
    fn compensate(&mut self, theta: &[f64]) -> Result<f64, VpmError> {
        let mt = self.check_regular(theta)?;
        let first = self.model.regularised[0];
        let Some(mi) = mt.try_inverse() else {
            return Err(self.compensation_error(first, theta, CompensationFailure::SingularTree));
        };
        let mut delta = vec![0.0; self.model.dofs.len()];
        for &r in &self.model.regularised {
            let d = &self.model.dofs[r];
            let best = (0..self.model.dofs.len())
                .filter(|&i| i != r && !self.model.regularised.contains(&i))
                .filter(|&i| {
                    self.model.dofs[i].active == d.active && self.model.dofs[i].coeff != 0.0
                })
                .max_by(|&a, &b| (1.0 / mi[(a, a)]).total_cmp(&(1.0 / mi[(b, b)])));
            let Some(i) = best else {
                let failure = CompensationFailure::NoPartner { active: d.active };
                return Err(self.compensation_error(r, theta, failure));
            };
            let ci = self.model.dofs[i].coeff;
            delta[i] -= self.model.armature[r] * d.coeff * d.coeff / (ci * ci);
        }
        let terms: Vec<f64> = (0..delta.len())
            .map(|i| delta[i].abs() * mi[(i, i)])
            .collect();
        let bound: f64 = terms.iter().sum();
        if !(bound <= COMPENSATION_BOUND) {
            // the DoF softened most
            let worst = (0..terms.len()).fold(0, |w, i| if terms[i] > terms[w] { i } else { w });
            let failure = CompensationFailure::Bound {
                bound,
                limit: COMPENSATION_BOUND,
            };
            return Err(self.compensation_error(worst, theta, failure));
        }
        for i in 0..delta.len() {
            self.model.armature[i] += delta[i];
        }
        let pairs: Vec<(usize, f64)> = self
            .model
            .dofs
            .iter()
            .zip(&self.model.armature)
            .map(|(d, a)| (d.assembly, *a))
            .collect();
        let mb = self.multibody_mut();
        for (asm, a) in pairs {
            mb.armature_mut()[asm] = a;
        }
        self.check_regular(theta)?;
        Ok(bound)
    }

    // DoF, configuration, failure => the error naming them
    fn compensation_error(
        &self,
        dof: usize,
        theta: &[f64],
        failure: CompensationFailure,
    ) -> VpmError {
        VpmError::Compensation {
            file: self.model.file.clone(),
            joint: self.model.joint_name(self.model.dofs[dof].joint),
            armature: self.settings.regularisation_armature,
            theta: theta.to_vec(),
            failure,
        }
    }

    /// Representative configuration `theta0` => error unless the mass matrix is regular
    /// there; the regularisation compensated when the settings ask for it (error if it
    /// cannot be), its status recorded.
    pub(super) fn check_and_compensate(&mut self, theta0: &[f64]) -> Result<(), VpmError> {
        self.set_configuration(theta0)?;
        self.check_regular(theta0)?;
        self.model.compensation = if self.model.regularised.is_empty() {
            CompensationStatus::NotNeeded
        } else if !self.settings.compensate_regularisation {
            CompensationStatus::Disabled
        } else {
            let bound = self.compensate(theta0)?;
            CompensationStatus::Applied {
                theta: theta0.to_vec(),
                bound,
            }
        };
        Ok(())
    }

    /// Run start => error unless the compensated regularisation leaves the tree mass
    /// matrix regular here too (the state is kept).
    pub(super) fn check_start_regular(&mut self) -> Result<(), VpmError> {
        if !self.model.regularised.is_empty() {
            let theta0: Vec<f64> = self
                .model
                .active_dof
                .iter()
                .map(|&d| self.q_of(d))
                .collect();
            let (q0, v0) = self.snapshot();
            self.check_regular(&theta0)?;
            self.write_dofs(&q0, &v0);
        }
        Ok(())
    }
}
