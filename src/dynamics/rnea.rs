//! The rigid-body dynamics model (RDM) of the paper's eq. (1),
//! `M(theta) ddtheta + C(theta, dtheta) dtheta + G(theta) = T`, derived from a URDF.
//!
//! Inverse dynamics is the recursive Newton-Euler algorithm over the URDF tree (links
//! joined by fixed joints are merged into one body), projected onto the active
//! coordinates through the constant mimic coupling `q = S theta + offset`:
//! `tau_active = S^T tau_tree` (virtual work). Everything is generic over
//! [`Scalar`], so dual numbers give exact derivatives of the same code.
//!
//! **Torques here are link side**: the joint torque the reducer output applies to the
//! link, N·m, in the active (paper) coordinates. The motor-side torque of the rigid
//! model is `J_m I ddtheta + tau / I` (see [`crate::drives`]).

use crate::description::{Description, DescriptionError, JointKind};
use crate::dynamics::RigidDynamics;
use crate::dynamics::scalar::{M3, Scalar, V3, c, m3_from_na, mat_t_vec, mat_vec};
use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, Vector3};
use num_dual::Dual64;
use thiserror::Error;

/// Standard gravity used by every model and the virtual prototype, m/s².
pub const GRAVITY: f64 = 9.81;

/// Errors of building the dynamics of a description.
#[derive(Debug, Error)]
pub enum DynamicsError {
    #[error(transparent)]
    Description(#[from] DescriptionError),
    #[error("{file}: joint '{joint}' is prismatic; the RDM supports revolute joints only")]
    Prismatic { file: String, joint: String },
    #[error("{file}: {message}")]
    Shape { file: String, message: String },
    #[error(
        "{file}: the mass matrix is singular at theta = {theta:?}: active joint '{joint}' moves no inertia"
    )]
    Singular {
        file: String,
        joint: String,
        theta: Vec<f64>,
    },
}

/// Linear inertial parameters of one body: mass, first moment and inertia about the
/// frame origin. Any values are accepted (the regressor of the identification uses unit
/// vectors); physical validity is checked where they come from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InertialParams {
    /// kg
    pub mass: f64,
    /// m * com, kg·m
    pub h: Vector3<f64>,
    /// Inertia about the frame origin, kg·m²
    pub i_o: Matrix3<f64>,
}

impl InertialParams {
    pub fn zero() -> Self {
        InertialParams {
            mass: 0.0,
            h: Vector3::zeros(),
            i_o: Matrix3::zeros(),
        }
    }

    /// From mass, centre of mass and inertia about the centre of mass.
    pub fn from_com(mass: f64, com: Vector3<f64>, i_com: Matrix3<f64>) -> Self {
        InertialParams {
            mass,
            h: com * mass,
            i_o: i_com + mass * (Matrix3::identity() * com.dot(&com) - com * com.transpose()),
        }
    }

    /// Express parameters given in a frame F in a frame B, where `pose` is F's pose in B.
    pub fn transformed(&self, pose: &Isometry3<f64>) -> Self {
        let r = pose.rotation.to_rotation_matrix();
        let r = r.matrix();
        let p = pose.translation.vector;
        let rh = r * self.h;
        let px = p.cross_matrix();
        let rhx = rh.cross_matrix();
        InertialParams {
            mass: self.mass,
            h: rh + p * self.mass,
            i_o: r * self.i_o * r.transpose() - (rhx * px + px * rhx) - self.mass * px * px,
        }
    }

    pub fn add(&self, o: &Self) -> Self {
        InertialParams {
            mass: self.mass + o.mass,
            h: self.h + o.h,
            i_o: self.i_o + o.i_o,
        }
    }
}

#[derive(Debug, Clone)]
struct Body {
    parent: Option<usize>,
    /// Parent body frame -> joint frame at q = 0.
    rot_o: M3,
    pos_o: [f64; 3],
    axis: [f64; 3],
    mass: f64,
    h: [f64; 3],
    i_o: M3,
    /// Active coordinate, coefficient and offset of this body's joint.
    active: usize,
    coeff: f64,
    cos_off: f64,
    sin_off: f64,
    offset: f64,
    /// Index of the joint in the description.
    joint: usize,
}

/// Scratch memory for one inverse-dynamics evaluation; reuse it to avoid allocation.
#[derive(Debug, Clone)]
pub struct RneaWorkspace<T> {
    sc: Vec<(T, T)>,
    trig: Vec<(T, T)>,
    w: Vec<V3<T>>,
    dw: Vec<V3<T>>,
    a: Vec<V3<T>>,
    f: Vec<V3<T>>,
    n: Vec<V3<T>>,
}

impl<T: Scalar> RneaWorkspace<T> {
    pub fn new(rdm: &Rdm) -> Self {
        let nb = rdm.bodies.len();
        let z = V3::zero();
        let zz = (c(0.0), c(0.0));
        RneaWorkspace {
            sc: vec![zz; rdm.n],
            trig: vec![zz; nb],
            w: vec![z; nb],
            dw: vec![z; nb],
            a: vec![z; nb],
            f: vec![z; nb],
            n: vec![z; nb],
        }
    }
}

/// The URDF-derived rigid-body dynamics model.
#[derive(Debug, Clone)]
pub struct Rdm {
    bodies: Vec<Body>,
    n: usize,
    /// Gravity in the root frame, m/s².
    gravity: [f64; 3],
    joint_names: Vec<String>,
    file: String,
}

/// For every movable joint: its parent body (movable ancestor) and the pose of the
/// joint frame in that body's frame; for every link: the body it is rigidly attached to
/// (None when attached to the root) and its pose in that body's frame.
struct Topology {
    parent_body: Vec<Option<usize>>,
    joint_in_parent: Vec<Isometry3<f64>>,
    body_joint: Vec<usize>,
    link_body: Vec<Option<(usize, Isometry3<f64>)>>,
}

fn topology(desc: &Description) -> Topology {
    let mut link_body: Vec<Option<(usize, Isometry3<f64>)>> = vec![None; desc.links.len()];
    // Root-attached links: pose relative to root, body None (we track pose separately).
    let mut link_root_pose: Vec<Option<Isometry3<f64>>> = vec![None; desc.links.len()];
    link_root_pose[desc.root] = Some(Isometry3::identity());
    let mut parent_body = Vec::new();
    let mut joint_in_parent = Vec::new();
    let mut body_joint = Vec::new();
    for (k, j) in desc.joints.iter().enumerate() {
        // Where is the parent link? Either root-attached or attached to a body.
        let (pb, parent_pose) = match (link_body[j.parent], link_root_pose[j.parent]) {
            (Some((b, pose)), _) => (Some(b), pose),
            (None, Some(pose)) => (None, pose),
            (None, None) => unreachable!("joints are topologically sorted"),
        };
        if j.kind == JointKind::Fixed {
            let pose = parent_pose * j.origin;
            match pb {
                Some(b) => link_body[j.child] = Some((b, pose)),
                None => link_root_pose[j.child] = Some(pose),
            }
        } else {
            let b = parent_body.len();
            parent_body.push(pb);
            joint_in_parent.push(parent_pose * j.origin);
            body_joint.push(k);
            link_body[j.child] = Some((b, Isometry3::identity()));
        }
    }
    Topology {
        parent_body,
        joint_in_parent,
        body_joint,
        link_body,
    }
}

impl Rdm {
    /// Build the RDM from a description's own inertials. Refuses descriptions without
    /// mass, prismatic joints, and a mass matrix that is singular at theta = 0.
    pub fn new(desc: &Description) -> Result<Self, DynamicsError> {
        desc.require_inertials()?;
        let params: Vec<InertialParams> = desc
            .links
            .iter()
            .map(|l| match l.inertial {
                Some(i) => InertialParams::from_com(i.mass, i.com, i.inertia),
                None => InertialParams::zero(),
            })
            .collect();
        let rdm = Self::with_link_params(desc, &params)?;
        // A joint that moves no inertia makes M singular: say which.
        let theta0: Vec<f64> = desc.mid_range();
        let m = rdm.mass_matrix(&theta0);
        if m.clone().cholesky().is_none() {
            let k = (0..rdm.n)
                .min_by(|&a, &b| m[(a, a)].total_cmp(&m[(b, b)]))
                .unwrap_or(0);
            return Err(DynamicsError::Singular {
                file: desc.file.clone(),
                joint: rdm.joint_names[k].clone(),
                theta: theta0,
            });
        }
        Ok(rdm)
    }

    /// Build the RDM with explicit linear inertial parameters per link (link frames,
    /// indexed like `desc.links`). No physical-validity check.
    pub fn with_link_params(
        desc: &Description,
        params: &[InertialParams],
    ) -> Result<Self, DynamicsError> {
        for j in &desc.joints {
            if j.kind == JointKind::Prismatic {
                return Err(DynamicsError::Prismatic {
                    file: desc.file.clone(),
                    joint: j.name.clone(),
                });
            }
        }
        let topo = topology(desc);
        let nb = topo.body_joint.len();
        let mut inert = vec![InertialParams::zero(); nb];
        for (l, lb) in topo.link_body.iter().enumerate() {
            if let Some((b, pose)) = lb {
                inert[*b] = inert[*b].add(&params[l].transformed(pose));
            }
        }
        let mut bodies = Vec::with_capacity(nb);
        for b in 0..nb {
            let k = topo.body_joint[b];
            let j = &desc.joints[k];
            let d = j.dof.expect("movable joint has a dof");
            let pose = topo.joint_in_parent[b];
            let rot = pose.rotation.to_rotation_matrix();
            let p = &inert[b];
            bodies.push(Body {
                parent: topo.parent_body[b],
                rot_o: m3_from_na(rot.matrix()),
                pos_o: pose.translation.vector.into(),
                axis: j.axis.into(),
                mass: p.mass,
                h: p.h.into(),
                i_o: m3_from_na(&p.i_o),
                active: d.active,
                coeff: d.coeff,
                cos_off: d.offset.cos(),
                sin_off: d.offset.sin(),
                offset: d.offset,
                joint: k,
            });
        }
        Ok(Rdm {
            bodies,
            n: desc.n_active(),
            gravity: [0.0, 0.0, -GRAVITY],
            joint_names: desc.active_names().iter().map(|s| s.to_string()).collect(),
            file: desc.file.clone(),
        })
    }

    /// Number of active coordinates.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Number of bodies (movable joints) in the recursion.
    pub fn n_bodies(&self) -> usize {
        self.bodies.len()
    }

    pub fn joint_names(&self) -> &[String] {
        &self.joint_names
    }

    /// Description joint index of each body.
    pub fn body_joints(&self) -> Vec<usize> {
        self.bodies.iter().map(|b| b.joint).collect()
    }

    pub fn file(&self) -> &str {
        &self.file
    }

    /// Inverse dynamics, link side: `tau = M ddtheta + C dtheta + gravity_scale * G`,
    /// N·m, written into `tau` (length `n`). `gravity_scale` is 1 for the physical model
    /// and 0 to drop gravity.
    pub fn inverse_dynamics_into<T: Scalar>(
        &self,
        ws: &mut RneaWorkspace<T>,
        theta: &[T],
        dtheta: &[T],
        ddtheta: &[T],
        gravity_scale: f64,
        tau: &mut [T],
    ) {
        let n = self.n;
        debug_assert!(theta.len() >= n && dtheta.len() >= n && ddtheta.len() >= n);
        for k in 0..n {
            ws.sc[k] = theta[k].sin_cos();
        }
        let g = self.gravity;
        let a0 = V3::from_f64([
            -g[0] * gravity_scale,
            -g[1] * gravity_scale,
            -g[2] * gravity_scale,
        ]);
        for (i, b) in self.bodies.iter().enumerate() {
            let k = b.active;
            // sin, cos of q = coeff theta + offset
            let (s, co) = if b.coeff == 1.0 || b.coeff == -1.0 {
                let (s0, c0) = ws.sc[k];
                let s1 = s0 * b.coeff;
                (
                    s1 * b.cos_off + c0 * b.sin_off,
                    c0 * b.cos_off - s1 * b.sin_off,
                )
            } else {
                (theta[k] * b.coeff + b.offset).sin_cos()
            };
            ws.trig[i] = (s, co);
            let qd = dtheta[k] * b.coeff;
            let qdd = ddtheta[k] * b.coeff;
            let (wp, dwp, ap) = match b.parent {
                Some(p) => (ws.w[p], ws.dw[p], ws.a[p]),
                None => (V3::zero(), V3::zero(), a0),
            };
            let p = b.pos_o;
            // acceleration of the joint origin in the parent frame
            let ao_parent = ap.add(dwp.cross_f(p)).add(wp.cross(wp.cross_f(p)));
            let wc = rot_to_child(b, s, co, wp);
            let ax = V3::f_scale(b.axis, qd);
            let w = wc.add(ax);
            let dw = rot_to_child(b, s, co, dwp)
                .add(V3::f_scale(b.axis, qdd))
                .add(wc.cross(ax));
            let a = rot_to_child(b, s, co, ao_parent);
            // body force and moment about the body origin
            let h = b.h;
            let f = a
                .scale_f(b.mass)
                .add(dw.cross_f(h))
                .add(w.cross(w.cross_f(h)));
            let iw = mat_vec(&b.i_o, w);
            let n_ = mat_vec(&b.i_o, dw).add(w.cross(iw)).add(V3::f_cross(h, a));
            ws.w[i] = w;
            ws.dw[i] = dw;
            ws.a[i] = a;
            ws.f[i] = f;
            ws.n[i] = n_;
        }
        for t in tau.iter_mut().take(n) {
            *t = c(0.0);
        }
        for i in (0..self.bodies.len()).rev() {
            let b = &self.bodies[i];
            let ni = ws.n[i];
            let fi = ws.f[i];
            tau[b.active] += ni.dot_f(b.axis) * b.coeff;
            if let Some(p) = b.parent {
                let (s, co) = ws.trig[i];
                let fp = rot_to_parent(b, s, co, fi);
                let np = rot_to_parent(b, s, co, ni).add(V3::f_cross(b.pos_o, fp));
                ws.f[p] = ws.f[p].add(fp);
                ws.n[p] = ws.n[p].add(np);
            }
        }
    }

    /// Inverse dynamics in f64 (allocates a workspace; use
    /// [`Rdm::inverse_dynamics_into`] in loops). Link side, N·m.
    pub fn inverse_dynamics(&self, theta: &[f64], dtheta: &[f64], ddtheta: &[f64]) -> Vec<f64> {
        RigidDynamics::inverse_dynamics(self, theta, dtheta, ddtheta)
    }

    /// Generic mass matrix, row major `n x n`.
    pub fn mass_matrix_generic<T: Scalar>(&self, ws: &mut RneaWorkspace<T>, theta: &[T]) -> Vec<T> {
        let n = self.n;
        let zero = vec![c::<T>(0.0); n];
        let mut e = zero.clone();
        let mut col = zero.clone();
        let mut m = vec![c::<T>(0.0); n * n];
        for j in 0..n {
            e.iter_mut().for_each(|x| *x = c(0.0));
            e[j] = c(1.0);
            self.inverse_dynamics_into(ws, theta, &zero, &e, 0.0, &mut col);
            for i in 0..n {
                m[i * n + j] = col[i];
            }
        }
        // symmetrise (exact up to rounding)
        for i in 0..n {
            for j in (i + 1)..n {
                let v = (m[i * n + j] + m[j * n + i]) * 0.5;
                m[i * n + j] = v;
                m[j * n + i] = v;
            }
        }
        m
    }

    /// Mass matrix M(theta), kg·m².
    pub fn mass_matrix(&self, theta: &[f64]) -> DMatrix<f64> {
        let mut ws = RneaWorkspace::new(self);
        let m = self.mass_matrix_generic(&mut ws, theta);
        DMatrix::from_row_slice(self.n, self.n, &m)
    }

    /// Gravity torque G(theta), link side, N·m.
    pub fn gravity(&self, theta: &[f64]) -> DVector<f64> {
        DVector::from_vec(RigidDynamics::gravity(self, theta))
    }

    /// Coriolis and centrifugal torque `C(theta, dtheta) dtheta`, link side, N·m.
    pub fn coriolis(&self, theta: &[f64], dtheta: &[f64]) -> DVector<f64> {
        let z = vec![0.0; self.n];
        let mut ws = RneaWorkspace::new(self);
        let mut tau = vec![0.0; self.n];
        self.inverse_dynamics_into(&mut ws, theta, dtheta, &z, 0.0, &mut tau);
        DVector::from_vec(tau)
    }

    /// Partial derivatives of the mass matrix, `dM/dtheta_k` for each k (exact, by
    /// dual numbers through the same recursion).
    pub fn mass_matrix_derivatives(&self, theta: &[f64]) -> Vec<DMatrix<f64>> {
        let n = self.n;
        let mut ws = RneaWorkspace::<Dual64>::new(self);
        (0..n)
            .map(|k| {
                let th: Vec<Dual64> = (0..n)
                    .map(|i| {
                        let d = Dual64::from_re(theta[i]);
                        if i == k { d.derivative() } else { d }
                    })
                    .collect();
                let m = self.mass_matrix_generic(&mut ws, &th);
                DMatrix::from_iterator(
                    n,
                    n,
                    (0..n * n).map(|idx| {
                        let (col, row) = (idx / n, idx % n);
                        m[row * n + col].eps
                    }),
                )
            })
            .collect()
    }

    /// Coriolis matrix from the Christoffel symbols of M:
    /// `C_ij = sum_k 1/2 (dM_ij/dth_k + dM_ik/dth_j - dM_jk/dth_i) dth_k`.
    /// With this choice `dM/dt - 2C` is skew-symmetric.
    pub fn coriolis_matrix(&self, theta: &[f64], dtheta: &[f64]) -> DMatrix<f64> {
        christoffel_coriolis(&self.mass_matrix_derivatives(theta), dtheta)
    }
}

crate::dynamics::rnea_backed_dynamics!(Rdm, |m| m);

/// Coriolis matrix from the partial derivatives of a mass matrix (Christoffel symbols
/// of the first kind).
pub fn christoffel_coriolis(dm: &[DMatrix<f64>], dtheta: &[f64]) -> DMatrix<f64> {
    let n = dtheta.len();
    let mut cm = DMatrix::zeros(n, n);
    for i in 0..n {
        for j in 0..n {
            let mut s = 0.0;
            for k in 0..n {
                s += 0.5 * (dm[k][(i, j)] + dm[j][(i, k)] - dm[i][(j, k)]) * dtheta[k];
            }
            cm[(i, j)] = s;
        }
    }
    cm
}

/// Rotate a parent-frame vector into the child frame: `R_a(q)^T R_o^T v`.
#[inline(always)]
fn rot_to_child<T: Scalar>(b: &Body, s: T, co: T, v: V3<T>) -> V3<T> {
    let w = mat_t_vec(&b.rot_o, v);
    let a = b.axis;
    let axw = V3::f_cross(a, w);
    let adw = w.dot_f(a);
    let one_m_c = c::<T>(1.0) - co;
    w.scale(co)
        .sub(axw.scale(s))
        .add(V3::f_scale(a, adw * one_m_c))
}

/// Rotate a child-frame vector into the parent frame: `R_o R_a(q) v`.
#[inline(always)]
fn rot_to_parent<T: Scalar>(b: &Body, s: T, co: T, v: V3<T>) -> V3<T> {
    let a = b.axis;
    let axv = V3::f_cross(a, v);
    let adv = v.dot_f(a);
    let one_m_c = c::<T>(1.0) - co;
    let w = v
        .scale(co)
        .add(axv.scale(s))
        .add(V3::f_scale(a, adv * one_m_c));
    mat_vec(&b.rot_o, w)
}
