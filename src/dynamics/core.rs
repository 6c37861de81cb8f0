//! The rigid cores a flexible model or a planner can sit on: the URDF-derived RDM
//! ([`super::rnea`]) or the paper's published model ([`super::paper`]), selected by
//! name in a scenario (`urdf` / `paper`). Also the rigid model's motor torque with rotor
//! inertia, the planning model of Sec. 3:
//! `T_m = J_m I ddtheta + tau(theta, dtheta, ddtheta) / I` (motor side).

use crate::drives::Drives;
use crate::dynamics::RigidDynamics;
use crate::dynamics::closed_form::{ReducedError, ReducedModel};
use crate::dynamics::paper::PaperModel;
use crate::dynamics::rnea::{Rdm, RneaWorkspace};
use crate::dynamics::scalar::Scalar;

/// Which rigid core.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum CoreKind {
    /// The RDM derived from the URDF.
    Urdf,
    /// The paper's printed M with Christoffel C, URDF gravity.
    Paper,
}

impl CoreKind {
    pub fn label(self) -> &'static str {
        match self {
            CoreKind::Urdf => "urdf",
            CoreKind::Paper => "paper",
        }
    }
}

/// A rigid-body model `tau = M ddtheta + C dtheta + G` (link side, N·m).
#[derive(Debug, Clone)]
pub enum RigidCore {
    Urdf(Rdm),
    Paper(PaperModel),
    /// The closed form of another core (same physics, verified to round-off), for speed.
    Reduced {
        model: ReducedModel,
        source: Box<RigidCore>,
    },
}

impl RigidCore {
    /// Build the selected core from the URDF's RDM.
    pub fn new(kind: CoreKind, rdm: Rdm) -> Result<Self, crate::dynamics::rnea::DynamicsError> {
        Ok(match kind {
            CoreKind::Urdf => RigidCore::Urdf(rdm),
            CoreKind::Paper => RigidCore::Paper(PaperModel::new(rdm)?),
        })
    }

    /// The physics of the core (a reduced core reports its source's).
    pub fn kind(&self) -> CoreKind {
        match self {
            RigidCore::Urdf(_) => CoreKind::Urdf,
            RigidCore::Paper(_) => CoreKind::Paper,
            RigidCore::Reduced { source, .. } => source.kind(),
        }
    }

    /// The closed-form version of this core (see [`super::closed_form`]); fails with
    /// the verification residual if the description does not have that structure.
    pub fn reduced(self) -> Result<RigidCore, ReducedError> {
        if let RigidCore::Reduced { .. } = self {
            return Ok(self);
        }
        let model = ReducedModel::fit(&self)?;
        Ok(RigidCore::Reduced {
            model,
            source: Box::new(self),
        })
    }

    /// Number of active coordinates.
    pub fn n(&self) -> usize {
        self.rdm().n()
    }

    /// The URDF RDM underneath (for workspaces, gravity, joint names).
    pub fn rdm(&self) -> &Rdm {
        match self {
            RigidCore::Urdf(r) => r,
            RigidCore::Paper(p) => p.urdf(),
            RigidCore::Reduced { source, .. } => source.rdm(),
        }
    }

    /// Link-side inverse dynamics into `tau` (length n), generic over the scalar.
    #[inline]
    pub fn inverse_dynamics_into<T: Scalar>(
        &self,
        ws: &mut RneaWorkspace<T>,
        theta: &[T],
        dtheta: &[T],
        ddtheta: &[T],
        gravity_scale: f64,
        tau: &mut [T],
    ) {
        match self {
            RigidCore::Urdf(r) => {
                r.inverse_dynamics_into(ws, theta, dtheta, ddtheta, gravity_scale, tau)
            }
            RigidCore::Paper(p) => {
                p.inverse_dynamics_into(ws, theta, dtheta, ddtheta, gravity_scale, tau)
            }
            RigidCore::Reduced { model, .. } => {
                model.inverse_dynamics_into(&mut (), theta, dtheta, ddtheta, gravity_scale, tau)
            }
        }
    }

    /// Link-side inverse dynamics in f64 (allocates).
    pub fn inverse_dynamics(&self, theta: &[f64], dtheta: &[f64], ddtheta: &[f64]) -> Vec<f64> {
        RigidDynamics::inverse_dynamics(self, theta, dtheta, ddtheta)
    }

    /// Mass matrix (n x n), kg·m².
    pub fn mass_matrix(&self, theta: &[f64]) -> nalgebra::DMatrix<f64> {
        match self {
            RigidCore::Urdf(r) => r.mass_matrix(theta),
            RigidCore::Paper(p) => p.mass_matrix(theta),
            RigidCore::Reduced { model, .. } => model.mass_matrix(theta),
        }
    }

    /// Gravity torque, link side, N·m (the same for all cores: from the URDF).
    pub fn gravity(&self, theta: &[f64]) -> Vec<f64> {
        RigidDynamics::gravity(self, theta)
    }
}

crate::dynamics::rnea_backed_dynamics!(RigidCore, |m| m.rdm());

/// Rigid-model motor torques with rotor inertia, **motor side**, N·m:
/// `T_m,k = J_m,k I_k ddtheta_k + tau_k / I_k`, for all n joints, generic over the
/// scalar (the planning model of Sec. 3.1; the Euler-Lagrange equations of
/// eq. (13)-(14) are taken of `F = T_m^T T_m`).
#[inline]
pub fn rigid_motor_torques_into<T: Scalar>(
    core: &RigidCore,
    drives: &Drives,
    ws: &mut RneaWorkspace<T>,
    theta: &[T],
    dtheta: &[T],
    ddtheta: &[T],
    tau_scratch: &mut [T],
    t_m: &mut [T],
) {
    core.inverse_dynamics_into(ws, theta, dtheta, ddtheta, 1.0, tau_scratch);
    for (k, d) in drives.iter().enumerate() {
        t_m[k] = ddtheta[k] * (d.rotor_inertia() * d.ratio()) + tau_scratch[k] * (1.0 / d.ratio());
    }
}
