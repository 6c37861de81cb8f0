//! [`VirtualPrototype::new`]: URDF description => rapier multibody, in named stages.

use super::model::{BodyInfo, CouplingInfo, DofInfo, DriveParams, Model, Vector3};
use super::regularisation::{CompensationStatus, LIGHT_AXIAL_INERTIA};
use super::world::{World, m3, to_pose, v3};
use super::{VirtualPrototype, VpmError, VpmSettings};
use crate::description::{Description, JointKind};
use crate::drives::Drives;
use crate::dynamics::rnea::InertialParams;
use nalgebra::{Isometry3, Matrix3};
use rapier3d_f64::dynamics::{Multibody, MultibodyDofCoupling};
use rapier3d_f64::glamx::{DQuat, DVec3};
use rapier3d_f64::math::Pose;
use rapier3d_f64::prelude::{
    ColliderSet, GenericJointBuilder, IntegrationParameters, JointAxesMask, JointAxis,
    MassProperties, MultibodyIndex, MultibodyJointSet, RigidBodyBuilder, RigidBodySet,
};

/// Description links merged into rapier bodies: the root and everything fixed to it is
/// body 0; every movable joint's child starts a body; fixed children merge into their
/// parent's body.
struct Layout {
    /// Description link -> (body, pose in that body).
    link_body: Vec<(usize, Isometry3<f64>)>,
    /// Body -> (parent body, joint frame in the parent body, description joint); `None`
    /// for the base.
    body_joint: Vec<Option<(usize, Isometry3<f64>, usize)>>,
}

fn malformed(file: &str, joint: &str, reason: &'static str) -> VpmError {
    VpmError::Build {
        file: file.to_string(),
        joint: joint.to_string(),
        reason,
    }
}

impl VirtualPrototype {
    /// Build the multibody from `desc` and attach `drives` (one per active joint).
    pub fn new(
        desc: &Description,
        drives: &Drives,
        settings: &VpmSettings,
    ) -> Result<Self, VpmError> {
        let dparams = check_inputs(desc, drives, settings)?;
        let layout = merge_links(desc)?;
        let inertials = merged_inertials(desc, &layout);
        let (mut bodies, mut body_info, colliders) = insert_bodies(&inertials);
        let mut multibody_joints = MultibodyJointSet::new();
        let (mut dofs, joint_dof) = insert_joints(
            desc,
            &layout,
            &body_info,
            &mut multibody_joints,
            settings.joint_limits,
        )?;
        let mb = collapse_root(
            desc,
            &mut bodies,
            &mut multibody_joints,
            &mut dofs,
            &mut body_info,
        )?;
        let (armature, regularised) = regularise(settings, desc, &layout, &body_info, &dofs);
        let m = multibody_joints
            .get_multibody_mut(mb)
            .expect("multibody exists");
        set_damping_and_armature(m, &dofs, &armature);
        let couplings = add_couplings(desc, &joint_dof, &dofs, m)?;
        let active_dof = active_dofs(desc, &joint_dof)?;
        let ndofs = dofs.len();
        let model = Model {
            file: desc.file.clone(),
            active_names: desc.active_names().iter().map(|s| s.to_string()).collect(),
            joint_names: desc.joints.iter().map(|j| j.name.clone()).collect(),
            n_joints: desc.joints.len(),
            drives: dparams,
            drive_train: drives.clone(),
            dofs,
            active_dof,
            body_info,
            link_body: layout.link_body,
            couplings,
            armature,
            regularised,
            compensation: CompensationStatus::NotNeeded,
            position_limits: position_limits(desc, settings.joint_limits),
        };
        let world = World::new(
            bodies,
            colliders,
            multibody_joints,
            integration_parameters(settings),
            mb,
            ndofs,
        );
        let mut vpm = VirtualPrototype {
            model,
            settings: settings.clone(),
            world,
        };
        // The mass matrix must be regular in a representative configuration.
        vpm.check_and_compensate(&desc.mid_range())?;
        Ok(vpm)
    }
}

// settings, description, drives => checked drive parameters (or the first error)
fn check_inputs(
    desc: &Description,
    drives: &Drives,
    settings: &VpmSettings,
) -> Result<Vec<DriveParams>, VpmError> {
    settings.validate()?;
    desc.require_inertials()?;
    let n = desc.n_active();
    if drives.len() != n {
        return Err(VpmError::DriveCount {
            file: drives.file().to_string(),
            expected: n,
            found: drives.len(),
        });
    }
    let dparams = DriveParams::from_drives(drives);
    for j in &desc.joints {
        if j.kind == JointKind::Prismatic {
            return Err(VpmError::Prismatic {
                file: desc.file.clone(),
                joint: j.name.clone(),
            });
        }
    }
    Ok(dparams)
}

// description joints and links => link -> body map, body -> parent joint
fn merge_links(desc: &Description) -> Result<Layout, VpmError> {
    let file = &desc.file;
    let nl = desc.links.len();
    let mut link_body: Vec<Option<(usize, Isometry3<f64>)>> = vec![None; nl];
    link_body[desc.root] = Some((0, Isometry3::identity()));
    let mut body_joint: Vec<Option<(usize, Isometry3<f64>, usize)>> = vec![None];
    for (k, j) in desc.joints.iter().enumerate() {
        let Some((pb, ppose)) = link_body.get(j.parent).copied().flatten() else {
            return Err(malformed(
                file,
                &j.name,
                "joints are not in topological order",
            ));
        };
        if j.child >= nl {
            return Err(malformed(file, &j.name, "child link index out of range"));
        }
        if j.kind == JointKind::Fixed {
            link_body[j.child] = Some((pb, ppose * j.origin));
        } else {
            let b = body_joint.len();
            body_joint.push(Some((pb, ppose * j.origin, k)));
            link_body[j.child] = Some((b, Isometry3::identity()));
        }
    }
    let Some(link_body) = link_body.into_iter().collect::<Option<Vec<_>>>() else {
        return Err(malformed(file, "", "a link is not reached from the root"));
    };
    Ok(Layout {
        link_body,
        body_joint,
    })
}

// link inertials, layout => composed inertial parameters per body (body frame)
fn merged_inertials(desc: &Description, layout: &Layout) -> Vec<InertialParams> {
    let mut params = vec![InertialParams::zero(); layout.body_joint.len()];
    for (l, link) in desc.links.iter().enumerate() {
        if let Some(i) = link.inertial {
            let (b, pose) = layout.link_body[l];
            let p = InertialParams::from_com(i.mass, i.com, i.inertia).transformed(&pose);
            params[b] = params[b].add(&p);
        }
    }
    params
}

// inertial parameters about the body origin => COM and inertia about the COM, the
// principal moments floored so that rapier can invert them
fn com_and_inertia(p: &InertialParams) -> (Vector3, Matrix3<f64>) {
    if p.mass > 0.0 {
        let c = p.h / p.mass;
        let ic = p.i_o - p.mass * (Matrix3::identity() * c.dot(&c) - c * c.transpose());
        let ic = 0.5 * (ic + ic.transpose());
        // rapier inverts the principal moments one by one and then the whole inverse
        // inertia, so a zero principal moment (a point mass or a thin rod) would zero
        // all of them: floor the moments at 1e-12 of the largest (or 1e-12 kg·m²).
        let eig = nalgebra::SymmetricEigen::new(ic);
        let max = eig.eigenvalues.max().max(0.0);
        let floor = (1e-12 * max).max(1e-12);
        let ev = eig.eigenvalues.map(|x| x.max(floor));
        let ic = eig.eigenvectors * Matrix3::from_diagonal(&ev) * eig.eigenvectors.transpose();
        (c, 0.5 * (ic + ic.transpose()))
    } else {
        (Vector3::zeros(), Matrix3::zeros())
    }
}

// per-body inertial parameters => rapier bodies (body 0 fixed, the rest dynamic, no
// colliders), their info, the empty collider set
fn insert_bodies(params: &[InertialParams]) -> (RigidBodySet, Vec<BodyInfo>, ColliderSet) {
    let mut bodies = RigidBodySet::new();
    let mut body_info: Vec<BodyInfo> = Vec::with_capacity(params.len());
    for (b, p) in params.iter().enumerate() {
        let (com, inertia) = com_and_inertia(p);
        let builder = if b == 0 {
            RigidBodyBuilder::fixed()
        } else {
            let mut rb = RigidBodyBuilder::dynamic().can_sleep(false);
            if p.mass > 0.0 {
                rb = rb.additional_mass_properties(MassProperties::with_inertia_matrix(
                    v3(com),
                    p.mass,
                    m3(&inertia),
                ));
            }
            rb
        };
        let handle = bodies.insert(builder.build());
        body_info.push(BodyInfo {
            handle,
            link_id: None,
            mass: p.mass,
            com,
            inertia,
        });
    }
    let colliders = ColliderSet::new();
    for bi in &body_info {
        bodies[bi.handle].recompute_mass_properties_from_colliders(&colliders);
    }
    (bodies, body_info, colliders)
}

// layout, bodies => one revolute multibody joint per movable joint, in topological
// order (the bodies were created in that order); the DoFs (link and assembly ids still
// unset) and description joint -> DoF
#[allow(clippy::type_complexity)]
/// Per active joint, the URDF position limits the prototype enforces (`enforce`): a
/// revolute joint's finite `[lower, upper]`; None for continuous joints, unlimited
/// ones, or when not enforced.
fn position_limits(desc: &Description, enforce: bool) -> Vec<Option<[f64; 2]>> {
    desc.active
        .iter()
        .map(|&k| {
            let j = &desc.joints[k];
            let limited = enforce
                && j.kind == JointKind::Revolute
                && j.lower.is_finite()
                && j.upper.is_finite()
                && j.lower < j.upper;
            limited.then_some([j.lower, j.upper])
        })
        .collect()
}

fn insert_joints(
    desc: &Description,
    layout: &Layout,
    body_info: &[BodyInfo],
    multibody_joints: &mut MultibodyJointSet,
    enforce_limits: bool,
) -> Result<(Vec<DofInfo>, Vec<Option<usize>>), VpmError> {
    let limits = position_limits(desc, enforce_limits);
    let file = &desc.file;
    let n = desc.n_active();
    let mut joint_dof = vec![None; desc.joints.len()];
    let mut dofs: Vec<DofInfo> = Vec::new();
    for (b, bj) in layout.body_joint.iter().enumerate().skip(1) {
        let Some((pb, frame, k)) = *bj else {
            return Err(malformed(file, "", "a body without a joint"));
        };
        let j = &desc.joints[k];
        let axis = DVec3::new(j.axis.x, j.axis.y, j.axis.z).normalize();
        let basis = Pose::from_rotation(DQuat::from_rotation_arc(DVec3::X, axis));
        let mut builder = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
            .local_frame1(to_pose(&frame) * basis)
            .local_frame2(basis)
            .contacts_enabled(false);
        // an active joint's URDF limits, on rapier's (unwrapped) angle about the joint
        // axis, which is the URDF joint value (frames coincide at q = 0)
        if let Some(Some(lim)) = desc.active.iter().position(|&a| a == k).map(|i| limits[i]) {
            builder = builder.limits(JointAxis::AngX, lim);
        }
        let joint = builder.build();
        let parent = body_info[pb].handle;
        let child = body_info[b].handle;
        if multibody_joints
            .insert(parent, child, joint, true)
            .is_none()
        {
            return Err(malformed(
                file,
                &j.name,
                "MultibodyJointSet::insert returned None",
            ));
        }
        let Some(d) = j.dof.filter(|d| d.active < n) else {
            return Err(malformed(
                file,
                &j.name,
                "movable joint without a resolved coordinate",
            ));
        };
        joint_dof[k] = Some(dofs.len());
        dofs.push(DofInfo {
            joint: k,
            body: child,
            link_id: 0,
            parent,
            assembly: 0,
            active: d.active,
            coeff: d.coeff,
            offset: d.offset,
        });
    }
    Ok((dofs, joint_dof))
}

// joints inserted => the one multibody, its fixed root collapsed (so the per-DoF
// vectors have their final layout); the DoFs' and bodies' link ids, the assembly ids
fn collapse_root(
    desc: &Description,
    bodies: &mut RigidBodySet,
    multibody_joints: &mut MultibodyJointSet,
    dofs: &mut [DofInfo],
    body_info: &mut [BodyInfo],
) -> Result<MultibodyIndex, VpmError> {
    let file = &desc.file;
    let Some(first) = dofs.first() else {
        return Err(malformed(file, "", "the description has no movable joint"));
    };
    let mb = multibody_joints
        .rigid_body_link(first.body)
        .map(|l| l.multibody)
        .ok_or_else(|| {
            malformed(
                file,
                &desc.joints[first.joint].name,
                "body is not in a multibody",
            )
        })?;
    {
        let m = multibody_joints
            .get_multibody_mut(mb)
            .expect("multibody exists");
        m.forward_kinematics(bodies, true);
        m.update_rigid_bodies(bodies, true);
    }
    for d in dofs.iter_mut() {
        let name = &desc.joints[d.joint].name;
        let lid = *multibody_joints
            .rigid_body_link(d.body)
            .ok_or_else(|| malformed(file, name, "body is not in a multibody"))?;
        if lid.multibody != mb {
            return Err(malformed(
                file,
                name,
                "the tree split into several multibodies",
            ));
        }
        d.link_id = lid.id;
    }
    for bi in body_info.iter_mut().skip(1) {
        bi.link_id = multibody_joints.rigid_body_link(bi.handle).map(|l| l.id);
    }
    let m = multibody_joints
        .get_multibody_mut(mb)
        .expect("multibody exists");
    if m.ndofs() != dofs.len() {
        return Err(malformed(
            file,
            "",
            "unexpected number of DoFs after the root collapse",
        ));
    }
    for d in dofs.iter_mut() {
        d.assembly = m.link(d.link_id).expect("link exists").assembly_id();
    }
    Ok(mb)
}

// bodies without mass, and mimic followers' bodies light about their own joint axis
// (below `LIGHT_AXIAL_INERTIA`) => armature per DoF (`regularisation_armature` on
// theirs), the regularised DoFs
fn regularise(
    settings: &VpmSettings,
    desc: &Description,
    layout: &Layout,
    body_info: &[BodyInfo],
    dofs: &[DofInfo],
) -> (Vec<f64>, Vec<usize>) {
    let mut armature = vec![0.0; dofs.len()];
    let mut regularised = Vec::new();
    for i in 0..dofs.len() {
        let d = &dofs[i];
        let b = layout.link_body[desc.joints[d.joint].child].0;
        let joint = &desc.joints[d.joint];
        let light = joint.mimic.is_some()
            && axial_inertia(&body_info[b], &joint.axis) < LIGHT_AXIAL_INERTIA;
        if body_info[b].mass <= 0.0 || light {
            let a = settings.regularisation_armature;
            armature[i] += a;
            regularised.push(i);
        }
    }
    (armature, regularised)
}

// body, unit joint axis (body frame, through its origin) => the body's moment of
// inertia about that axis, kg·m²
fn axial_inertia(b: &BodyInfo, axis: &Vector3) -> f64 {
    let r = b.com;
    let about_origin =
        b.inertia + (Matrix3::identity() * r.norm_squared() - r * r.transpose()) * b.mass;
    axis.dot(&(about_origin * axis))
}

// armature per DoF => multibody with rapier's default joint damping (0.1 on every
// revolute DoF) and friction off, the armature set
fn set_damping_and_armature(m: &mut Multibody, dofs: &[DofInfo], armature: &[f64]) {
    m.damping_mut().fill(0.0);
    m.frictions_mut().fill(0.0);
    for (i, d) in dofs.iter().enumerate() {
        m.armature_mut()[d.assembly] = armature[i];
    }
}

// mimic joints => one DoF coupling each, with its direct leader
fn add_couplings(
    desc: &Description,
    joint_dof: &[Option<usize>],
    dofs: &[DofInfo],
    m: &mut Multibody,
) -> Result<Vec<CouplingInfo>, VpmError> {
    let mut couplings = Vec::new();
    for (k, j) in desc.joints.iter().enumerate() {
        let Some(mm) = j.mimic else { continue };
        let (Some(f), Some(l)) = (joint_dof[k], joint_dof.get(mm.leader).copied().flatten()) else {
            return Err(malformed(
                &desc.file,
                &j.name,
                "mimic joint or its leader is not movable",
            ));
        };
        m.add_dof_coupling(MultibodyDofCoupling {
            link1: dofs[l].link_id,
            dof1: 0,
            axis1: 3,
            link2: dofs[f].link_id,
            dof2: 0,
            axis2: 3,
            coeff: mm.multiplier,
            offset: mm.offset,
        });
        couplings.push(CouplingInfo {
            name: j.name.clone(),
            leader: l,
            follower: f,
            coeff: mm.multiplier,
            offset: mm.offset,
        });
    }
    Ok(couplings)
}

// active joints => their DoFs
fn active_dofs(desc: &Description, joint_dof: &[Option<usize>]) -> Result<Vec<usize>, VpmError> {
    desc.active
        .iter()
        .map(|&k| joint_dof.get(k).copied().flatten())
        .collect::<Option<Vec<usize>>>()
        .ok_or_else(|| malformed(&desc.file, "", "an active joint is not movable"))
}

// settings => rapier's integration parameters
fn integration_parameters(settings: &VpmSettings) -> IntegrationParameters {
    IntegrationParameters {
        dt: settings.internal_dt(),
        // One rapier substep per internal step: the harness must update the reducer
        // torque (explicit) or the spring's rest angle (implicit) at every substep.
        num_solver_iterations: 1,
        num_internal_pgs_iterations: settings.pgs_iterations,
        // No colliders: nothing for CCD to do.
        max_ccd_substeps: 0,
        ..IntegrationParameters::default()
    }
}
