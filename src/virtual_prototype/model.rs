//! The fixed map from the description to rapier: DoFs, bodies, couplings, drive
//! parameters and armatures. Built once by [`VirtualPrototype::new`](super::VirtualPrototype::new)
//! and never changed by a run (the simulation state lives in [`super::world::World`]).

use super::regularisation::CompensationStatus;
use crate::drives::Drives;
use nalgebra::{Isometry3, Matrix3};
use rapier3d_f64::prelude::RigidBodyHandle;

pub(super) type Vector3 = nalgebra::Vector3<f64>;

/// Drive parameters as used here (checked copies of [`crate::drives::Drive`]).
#[derive(Debug, Clone)]
pub(super) struct DriveParams {
    pub(super) jm: f64,
    pub(super) k: f64,
    pub(super) b: f64,
    pub(super) ratio: f64,
    pub(super) fv: f64,
    pub(super) fc: f64,
    /// Motor speed limit, rad/s.
    pub(super) speed_limit: f64,
}

impl DriveParams {
    /// The drives (checked when they were made, [`crate::drives::Drive::new`]) => the prototype's
    /// parameters, one per drive (in file order).
    pub(super) fn from_drives(drives: &Drives) -> Vec<DriveParams> {
        drives
            .iter()
            .map(|d| DriveParams {
                jm: d.rotor_inertia(),
                k: d.stiffness(),
                b: d.damping(),
                ratio: d.ratio(),
                fv: d.friction_viscous(),
                fc: d.friction_coulomb(),
                speed_limit: d.speed_limit(),
            })
            .collect()
    }
}

/// A movable joint of the description as a rapier DoF.
#[derive(Debug, Clone)]
pub(super) struct DofInfo {
    /// Description joint index.
    pub(super) joint: usize,
    /// Child body (rapier handle) and its multibody link id.
    pub(super) body: RigidBodyHandle,
    pub(super) link_id: usize,
    /// Parent body handle.
    pub(super) parent: RigidBodyHandle,
    /// Index in the generalized vectors.
    pub(super) assembly: usize,
    /// Resolved coordinate `q = coeff theta[active] + offset`.
    pub(super) active: usize,
    pub(super) coeff: f64,
    pub(super) offset: f64,
}

/// A rapier body: one or more description links merged, with their composed inertia.
#[derive(Debug, Clone)]
pub(super) struct BodyInfo {
    pub(super) handle: RigidBodyHandle,
    /// Multibody link id (None for the fixed base).
    pub(super) link_id: Option<usize>,
    pub(super) mass: f64,
    pub(super) com: Vector3,
    /// Inertia about the COM, body axes.
    pub(super) inertia: Matrix3<f64>,
}

/// A mimic joint as a rapier DoF coupling `q_follower = coeff q_leader + offset`
/// (indices into [`Model::dofs`]).
#[derive(Debug, Clone)]
pub(super) struct CouplingInfo {
    pub(super) name: String,
    pub(super) leader: usize,
    pub(super) follower: usize,
    pub(super) coeff: f64,
    pub(super) offset: f64,
}

/// The fixed model: everything about the prototype that no run changes.
#[derive(Debug, Clone)]
pub(super) struct Model {
    /// The description's file (for error messages).
    pub(super) file: String,
    pub(super) active_names: Vec<String>,
    /// Names of all description joints.
    pub(super) joint_names: Vec<String>,
    pub(super) n_joints: usize,
    /// One per active joint.
    pub(super) drives: Vec<DriveParams>,
    /// The drives as given, with their electrics and the bus (the energy accounting and
    /// the torque-speed curve).
    pub(super) drive_train: Drives,
    pub(super) dofs: Vec<DofInfo>,
    /// Active coordinate -> index into `dofs`.
    pub(super) active_dof: Vec<usize>,
    pub(super) body_info: Vec<BodyInfo>,
    /// Description link -> (index into `body_info`, pose in that body).
    pub(super) link_body: Vec<(usize, Isometry3<f64>)>,
    pub(super) couplings: Vec<CouplingInfo>,
    /// Armature per DoF (order of `dofs`), kg·m²: regularisation and its compensation.
    pub(super) armature: Vec<f64>,
    /// Indices (into `dofs`) of the regularised DoFs.
    pub(super) regularised: Vec<usize>,
    /// Whether the regularisation is compensated (set once by `new`).
    pub(super) compensation: CompensationStatus,
    /// Per active joint, its URDF position limits `[lower, upper]` (rad) when the
    /// prototype enforces them (rapier joint limits), else None.
    pub(super) position_limits: Vec<Option<[f64; 2]>>,
}

impl Model {
    pub(super) fn joint_name(&self, k: usize) -> String {
        self.joint_names[k].clone()
    }
}
