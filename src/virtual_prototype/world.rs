//! The simulation state: rapier's sets ([`World`]), reading and writing the DoF state,
//! one rapier step, the glam/nalgebra adapters, and the model queries (mass matrix,
//! gravity, link poses). The public queries [`VirtualPrototype::mass_matrix`] and
//! [`VirtualPrototype::gravity`] work on a copy of the multibody and leave the live state
//! untouched.

use super::model::{BodyInfo, DofInfo, Model, Vector3};
use super::{VirtualPrototype, VpmError};
use crate::dynamics::rnea::GRAVITY;
use nalgebra::{DMatrix, DVector, Isometry3, Matrix3};
use rapier3d_f64::dynamics::Multibody;
use rapier3d_f64::glamx::{DMat3, DVec3};
use rapier3d_f64::math::Vector;
use rapier3d_f64::prelude::{
    BroadPhaseBvh, CCDSolver, ColliderSet, ImpulseJointSet, IntegrationParameters, IslandManager,
    MultibodyIndex, MultibodyJointSet, NarrowPhase, PhysicsPipeline, RigidBodySet, SoftBodySet,
};

/// rapier's world and the harness's copy of the DoF state.
pub(super) struct World {
    pub(super) pipeline: PhysicsPipeline,
    pub(super) islands: IslandManager,
    pub(super) broad_phase: BroadPhaseBvh,
    pub(super) narrow_phase: NarrowPhase,
    pub(super) bodies: RigidBodySet,
    pub(super) colliders: ColliderSet,
    pub(super) impulse_joints: ImpulseJointSet,
    pub(super) multibody_joints: MultibodyJointSet,
    pub(super) soft_bodies: SoftBodySet,
    pub(super) ccd: CCDSolver,
    pub(super) params: IntegrationParameters,
    /// The one multibody.
    pub(super) mb: MultibodyIndex,
    /// DoF positions and velocities (order of [`Model::dofs`]) as last read.
    pub(super) q: Vec<f64>,
    pub(super) v: Vec<f64>,
}

impl World {
    pub(super) fn new(
        bodies: RigidBodySet,
        colliders: ColliderSet,
        multibody_joints: MultibodyJointSet,
        params: IntegrationParameters,
        mb: MultibodyIndex,
        ndofs: usize,
    ) -> Self {
        World {
            pipeline: PhysicsPipeline::new(),
            islands: IslandManager::new(),
            broad_phase: BroadPhaseBvh::new(),
            narrow_phase: NarrowPhase::new(),
            bodies,
            colliders,
            impulse_joints: ImpulseJointSet::new(),
            multibody_joints,
            soft_bodies: SoftBodySet::new(),
            ccd: CCDSolver::new(),
            params,
            mb,
            q: vec![0.0; ndofs],
            v: vec![0.0; ndofs],
        }
    }
}

pub(super) use crate::cell::convert::{to_iso, to_pose};

pub(super) fn v3(v: Vector3) -> DVec3 {
    DVec3::new(v.x, v.y, v.z)
}

pub(super) fn m3(m: &Matrix3<f64>) -> DMat3 {
    // glam matrices are column major
    DMat3::from_cols(
        DVec3::new(m[(0, 0)], m[(1, 0)], m[(2, 0)]),
        DVec3::new(m[(0, 1)], m[(1, 1)], m[(2, 1)]),
        DVec3::new(m[(0, 2)], m[(1, 2)], m[(2, 2)]),
    )
}

/// Move the DoFs of `mb` to `q` with rates `v` (order of `dofs`) and run its forward
/// kinematics (link poses and body Jacobians); the rigid bodies are not updated.
fn pose_multibody(
    mb: &mut Multibody,
    dofs: &[DofInfo],
    bodies: &RigidBodySet,
    q: &[f64],
    v: &[f64],
) {
    for (i, d) in dofs.iter().enumerate() {
        let link = mb.link_mut(d.link_id).expect("link exists");
        let cur = link.joint.coords()[3];
        link.joint.apply_displacement(&[q[i] - cur]);
        mb.generalized_velocity_mut()[d.assembly] = v[i];
    }
    mb.forward_kinematics(bodies, false);
}

impl Model {
    /// Active coordinates and rates => every DoF's position and rate (couplings exact).
    fn dof_state(&self, theta: &[f64], dtheta: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let q: Vec<f64> = self
            .dofs
            .iter()
            .map(|d| d.coeff * theta[d.active] + d.offset)
            .collect();
        let v: Vec<f64> = self
            .dofs
            .iter()
            .map(|d| d.coeff * dtheta[d.active])
            .collect();
        (q, v)
    }

    /// A configuration of the right length, finite.
    fn check_configuration(&self, theta: &[f64]) -> Result<(), VpmError> {
        let n = self.active_names.len();
        if theta.len() != n {
            return Err(VpmError::Length {
                what: "the configuration",
                expected: n,
                found: theta.len(),
            });
        }
        if theta.iter().any(|x| !x.is_finite()) {
            return Err(VpmError::NotFinite {
                what: "the configuration".into(),
            });
        }
        Ok(())
    }

    /// World rotation and COM of a dynamic body in the pose of `mb`.
    pub(super) fn body_world(&self, mb: &Multibody, bi: &BodyInfo) -> (Matrix3<f64>, Vector3) {
        let pose = to_iso(
            mb.link(bi.link_id.expect("dynamic"))
                .expect("link")
                .local_to_world(),
        );
        let r = pose.rotation.to_rotation_matrix().into_inner();
        (r, pose.translation.vector + r * bi.com)
    }

    /// Joint-space mass matrix over all DoFs (order of `dofs`), from the body Jacobians
    /// of the last forward kinematics of `mb`, with the armature.
    pub(super) fn tree_mass_matrix(&self, mb: &Multibody) -> DMatrix<f64> {
        let nd = self.dofs.len();
        let mut m = DMatrix::zeros(nd, nd);
        // columns of rapier's Jacobians are assembly ids: map to dofs order
        let perm: Vec<usize> = self.dofs.iter().map(|d| d.assembly).collect();
        for bi in self.body_info.iter().skip(1) {
            if bi.mass <= 0.0 {
                continue;
            }
            let jac = mb.body_jacobian(bi.link_id.expect("dynamic"));
            let (r, _) = self.body_world(mb, bi);
            let iw = r * bi.inertia * r.transpose();
            for a in 0..nd {
                let ca = perm[a];
                let va = Vector3::new(jac[(0, ca)], jac[(1, ca)], jac[(2, ca)]);
                let wa = Vector3::new(jac[(3, ca)], jac[(4, ca)], jac[(5, ca)]);
                for b in a..nd {
                    let cb = perm[b];
                    let vb = Vector3::new(jac[(0, cb)], jac[(1, cb)], jac[(2, cb)]);
                    let wb = Vector3::new(jac[(3, cb)], jac[(4, cb)], jac[(5, cb)]);
                    let x = bi.mass * va.dot(&vb) + wa.dot(&(iw * wb));
                    m[(a, b)] += x;
                    if a != b {
                        m[(b, a)] += x;
                    }
                }
            }
        }
        for i in 0..nd {
            m[(i, i)] += self.armature[i];
        }
        m
    }

    /// Generalized gravity torque over all DoFs (torque needed to hold), N·m, in the
    /// pose of `mb`.
    fn tree_gravity(&self, mb: &Multibody) -> DVector<f64> {
        let nd = self.dofs.len();
        let mut g = DVector::zeros(nd);
        for bi in self.body_info.iter().skip(1) {
            if bi.mass <= 0.0 {
                continue;
            }
            let jac = mb.body_jacobian(bi.link_id.expect("dynamic"));
            for (a, d) in self.dofs.iter().enumerate() {
                // hold = - J_lin^T m g_vec with g_vec = (0, 0, -GRAVITY)
                g[a] += bi.mass * GRAVITY * jac[(2, d.assembly)];
            }
        }
        g
    }

    /// Project tree quantities onto the active coordinates: `S^T x`.
    fn project(&self, x: &DVector<f64>) -> Vec<f64> {
        let mut out = vec![0.0; self.active_names.len()];
        for (a, d) in self.dofs.iter().enumerate() {
            out[d.active] += d.coeff * x[a];
        }
        out
    }

    /// Project a tree mass matrix onto the active coordinates: `S^T M S`.
    fn project_matrix(&self, mt: &DMatrix<f64>) -> DMatrix<f64> {
        let n = self.active_names.len();
        let mut m = DMatrix::zeros(n, n);
        for (a, da) in self.dofs.iter().enumerate() {
            for (b, db) in self.dofs.iter().enumerate() {
                m[(da.active, db.active)] += da.coeff * mt[(a, b)] * db.coeff;
            }
        }
        m
    }
}

impl VirtualPrototype {
    pub(super) fn multibody(&self) -> &Multibody {
        self.world
            .multibody_joints
            .get_multibody(self.world.mb)
            .expect("multibody exists")
    }

    pub(super) fn multibody_mut(&mut self) -> &mut Multibody {
        self.world
            .multibody_joints
            .get_multibody_mut(self.world.mb)
            .expect("multibody exists")
    }

    /// Current value of DoF `d`.
    pub(super) fn q_of(&self, d: usize) -> f64 {
        self.multibody()
            .link(self.model.dofs[d].link_id)
            .expect("link exists")
            .joint()
            .coords()[3]
    }

    /// All DoF positions and velocities (order of `self.model.dofs`).
    pub(super) fn snapshot(&mut self) -> (Vec<f64>, Vec<f64>) {
        self.read_state();
        (self.world.q.clone(), self.world.v.clone())
    }

    /// Read all DoF positions and velocities into `self.world.q`, `self.world.v`.
    pub(super) fn read_state(&mut self) {
        let mb = self
            .world
            .multibody_joints
            .get_multibody(self.world.mb)
            .expect("multibody exists");
        let vel = mb.generalized_velocity();
        for (i, d) in self.model.dofs.iter().enumerate() {
            self.world.q[i] = mb.link(d.link_id).expect("link exists").joint().coords()[3];
            self.world.v[i] = vel[d.assembly];
        }
    }

    /// Set every DoF from active coordinates and rates (couplings exact), update poses.
    pub(super) fn write_state(&mut self, theta: &[f64], dtheta: &[f64]) {
        let (q, v) = self.model.dof_state(theta, dtheta);
        self.write_dofs(&q, &v);
    }

    /// Set every DoF (order of `self.model.dofs`), update poses, clear applied torques.
    pub(super) fn write_dofs(&mut self, q: &[f64], v: &[f64]) {
        let World {
            bodies,
            multibody_joints,
            mb,
            ..
        } = &mut self.world;
        let mb = multibody_joints
            .get_multibody_mut(*mb)
            .expect("multibody exists");
        pose_multibody(mb, &self.model.dofs, bodies, q, v);
        mb.update_rigid_bodies(bodies, true);
        for bi in &self.model.body_info {
            let rb = &mut bodies[bi.handle];
            rb.reset_torques(false);
            rb.reset_forces(false);
        }
    }

    /// One rapier step of `params.dt` (gravity along -z).
    pub(super) fn rapier_step(&mut self) {
        let w = &mut self.world;
        w.pipeline.step(
            Vector::new(0.0, 0.0, -GRAVITY),
            &w.params,
            &mut w.islands,
            &mut w.broad_phase,
            &mut w.narrow_phase,
            &mut w.bodies,
            &mut w.colliders,
            &mut w.impulse_joints,
            &mut w.multibody_joints,
            &mut w.soft_bodies,
            &mut w.ccd,
            &(),
            &(),
        );
    }

    /// Put the prototype at rest in configuration `theta` (active coordinates, rad).
    pub fn set_configuration(&mut self, theta: &[f64]) -> Result<(), VpmError> {
        self.model.check_configuration(theta)?;
        let n = self.model.active_names.len();
        self.write_state(theta, &vec![0.0; n]);
        Ok(())
    }

    /// World pose of every description link in the current rapier state.
    pub fn link_poses(&self) -> Vec<Isometry3<f64>> {
        let mb = self.multibody();
        self.model
            .link_body
            .iter()
            .map(|(b, pose)| {
                let bi = &self.model.body_info[*b];
                let world = match bi.link_id {
                    Some(id) => to_iso(mb.link(id).expect("link exists").local_to_world()),
                    None => to_iso(self.world.bodies[bi.handle].position()),
                };
                world * pose
            })
            .collect()
    }

    /// Joint-space mass matrix over all DoFs in the live state, with the armature.
    pub(super) fn tree_mass_matrix(&self) -> DMatrix<f64> {
        self.model.tree_mass_matrix(self.multibody())
    }

    /// A copy of the multibody moved to `theta` at rest (from the live state, which stays
    /// as it is), for the model queries.
    fn multibody_at(&self, theta: &[f64]) -> Result<Multibody, VpmError> {
        self.model.check_configuration(theta)?;
        let n = self.model.active_names.len();
        let (q, v) = self.model.dof_state(theta, &vec![0.0; n]);
        let mut mb = self.multibody().clone();
        pose_multibody(&mut mb, &self.model.dofs, &self.world.bodies, &q, &v);
        Ok(mb)
    }

    /// Mass matrix in active coordinates at `theta`, from the rapier model (body
    /// Jacobians and the merged inertias), **including** the regularisation armature.
    /// Computed on a copy of the multibody: the simulation state is not changed.
    pub fn mass_matrix(&mut self, theta: &[f64]) -> Result<DMatrix<f64>, VpmError> {
        let mb = self.multibody_at(theta)?;
        let mt = self.model.tree_mass_matrix(&mb);
        Ok(self.model.project_matrix(&mt))
    }

    /// Gravity torque `G(theta)` in active coordinates, link side, N·m, from the rapier
    /// model. Computed on a copy of the multibody: the simulation state is not changed.
    pub fn gravity(&mut self, theta: &[f64]) -> Result<Vec<f64>, VpmError> {
        let mb = self.multibody_at(theta)?;
        let g = self.model.tree_gravity(&mb);
        Ok(self.model.project(&g))
    }

    /// [`Self::gravity`] on the live state: moves the prototype to `theta` at rest (the
    /// equilibrium solve, whose start the run then writes over it).
    pub(super) fn gravity_moving_to(&mut self, theta: &[f64]) -> Result<Vec<f64>, VpmError> {
        self.set_configuration(theta)?;
        let g = self.model.tree_gravity(self.multibody());
        Ok(self.model.project(&g))
    }
}
