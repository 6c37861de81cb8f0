//! Robot description: a URDF read with `urdf-rs`, validated and turned into an indexed
//! kinematic tree with its mimic couplings resolved, plus the loop-closure sidecar that
//! says where each parallelogram closes.
//!
//! Conventions: SI units, angles in radians, joint values exactly as URDF defines them
//! (a revolute joint's child frame is `origin * Rot(axis, q)`). Mimic joints follow
//! `q = multiplier * q_leader + offset`; chains of mimics are resolved to a single
//! active ("leader") coordinate each, so every movable joint obeys
//! `q_j = coeff_j * theta_k(j) + offset_j` with `theta` the active coordinates (the
//! constant coupling `q = S theta + offset` of the RDM).
//!
//! Loading never panics on user data: every problem is a [`DescriptionError`] naming the
//! file and the link or joint.

use nalgebra::{Isometry3, Matrix3, SymmetricEigen, Translation3, UnitQuaternion, Vector3};
use serde::Deserialize;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Errors of loading or validating a robot description.
#[derive(Debug, Error)]
pub enum DescriptionError {
    #[error("{file}: cannot read: {source}")]
    Read {
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}: not a valid URDF: {message}")]
    Parse { file: String, message: String },
    #[error("{file}: the URDF has no links")]
    Empty { file: String },
    #[error("{file}: link '{link}' is defined twice")]
    DuplicateLink { file: String, link: String },
    #[error("{file}: joint '{joint}' is defined twice")]
    DuplicateJoint { file: String, joint: String },
    #[error("{file}: joint '{joint}' names {role} link '{link}', which does not exist")]
    UnknownLink {
        file: String,
        joint: String,
        role: &'static str,
        link: String,
    },
    #[error(
        "{file}: link '{link}' is the child of two joints ('{first}' and '{second}'): a URDF must be a tree"
    )]
    TwoParents {
        file: String,
        link: String,
        first: String,
        second: String,
    },
    #[error("{file}: the tree must have exactly one root link, found {}: {}", roots.len(), roots.join(", "))]
    Roots { file: String, roots: Vec<String> },
    #[error("{file}: the joints form a cycle through link '{link}'")]
    Cycle { file: String, link: String },
    #[error(
        "{file}: joint '{joint}' has type '{kind}', which is not supported (revolute, continuous, prismatic and fixed are)"
    )]
    UnsupportedJoint {
        file: String,
        joint: String,
        kind: String,
    },
    #[error("{file}: joint '{joint}' has a zero or non-finite axis")]
    BadAxis { file: String, joint: String },
    #[error("{file}: joint '{joint}': {what} is not finite")]
    NotFinite {
        file: String,
        joint: String,
        what: &'static str,
    },
    #[error("{file}: joint '{joint}' has lower limit {lower} above upper limit {upper}")]
    BadLimits {
        file: String,
        joint: String,
        lower: f64,
        upper: f64,
    },
    #[error("{file}: joint '{joint}' mimics '{leader}', which does not exist")]
    MimicLeaderMissing {
        file: String,
        joint: String,
        leader: String,
    },
    #[error("{file}: joint '{joint}' mimics '{leader}', which is a fixed joint")]
    MimicOfFixed {
        file: String,
        joint: String,
        leader: String,
    },
    #[error("{file}: joint '{joint}' is a fixed joint with a <mimic> element")]
    FixedMimic { file: String, joint: String },
    #[error("{file}: the mimic chain through joint '{joint}' is circular")]
    MimicCycle { file: String, joint: String },
    #[error("{file}: link '{link}' has an invalid <inertial>: {reason}")]
    InvalidInertial {
        file: String,
        link: String,
        reason: String,
    },
    #[error(
        "{file}: no moving link has an <inertial> (or every mass is zero): the description loads for kinematics but cannot be used for dynamics"
    )]
    NoInertial { file: String },
    #[error("{file}: link '{link}' does not exist")]
    NoSuchLink { file: String, link: String },
    #[error("{file}: joint '{joint}' does not exist")]
    NoSuchJoint { file: String, joint: String },
    #[error("{file}: {message}")]
    Sidecar { file: String, message: String },
}

/// Joint type (the URDF types this project supports).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    Revolute,
    Continuous,
    Prismatic,
    Fixed,
}

impl JointKind {
    pub fn is_movable(self) -> bool {
        self != JointKind::Fixed
    }
}

/// A `<mimic>` element as written: `q = multiplier * q_leader + offset`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mimic {
    /// Joint index of the leader.
    pub leader: usize,
    pub multiplier: f64,
    pub offset: f64,
}

/// The resolved coordinate of a movable joint: `q = coeff * theta[active] + offset`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dof {
    /// Index into [`Description::active`].
    pub active: usize,
    pub coeff: f64,
    pub offset: f64,
}

/// One joint of the tree.
#[derive(Debug, Clone)]
pub struct Joint {
    pub name: String,
    pub kind: JointKind,
    /// Link index of the parent.
    pub parent: usize,
    /// Link index of the child.
    pub child: usize,
    /// Parent link frame -> joint frame (= child link frame at q = 0).
    pub origin: Isometry3<f64>,
    /// Unit axis in the joint frame.
    pub axis: Vector3<f64>,
    /// Position limits (rad or m); infinite for continuous and fixed joints.
    pub lower: f64,
    pub upper: f64,
    /// Effort (N·m or N) and velocity (rad/s or m/s) limits as written (0 when absent).
    pub effort: f64,
    pub velocity: f64,
    pub mimic: Option<Mimic>,
    /// Resolved coordinate (None for fixed joints).
    pub dof: Option<Dof>,
}

/// Mass properties of a link, in the link frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertial {
    /// kg
    pub mass: f64,
    /// Centre of mass in the link frame, m.
    pub com: Vector3<f64>,
    /// Inertia about the centre of mass, axes of the link frame, kg·m².
    pub inertia: Matrix3<f64>,
}

impl Inertial {
    /// Inertia about the link-frame origin (parallel-axis theorem).
    pub fn inertia_about_origin(&self) -> Matrix3<f64> {
        let c = self.com;
        self.inertia + self.mass * (Matrix3::identity() * c.dot(&c) - c * c.transpose())
    }

    /// Check physical validity: finite, mass >= 0, inertia symmetric positive
    /// semi-definite with principal moments satisfying the triangle inequality.
    pub fn validate(&self) -> Result<(), String> {
        let finite = self.mass.is_finite()
            && self.com.iter().all(|x| x.is_finite())
            && self.inertia.iter().all(|x| x.is_finite());
        if !finite {
            return Err("non-finite value".into());
        }
        if self.mass < 0.0 {
            return Err(format!("negative mass {}", self.mass));
        }
        let i = &self.inertia;
        let scale = i.abs().max().max(1e-300);
        if (i - i.transpose()).abs().max() > 1e-12 * scale {
            return Err("inertia matrix is not symmetric".into());
        }
        if self.mass == 0.0 {
            if i.abs().max() > 0.0 {
                return Err("zero mass with a non-zero inertia".into());
            }
            return Ok(());
        }
        let eig = SymmetricEigen::new(*i).eigenvalues;
        // relative tolerance, plus the rounding of values printed with 9 decimals
        let tol = 1e-9 * scale + 1e-9;
        for k in 0..3 {
            if eig[k] < -tol {
                return Err(format!(
                    "inertia is not positive semi-definite (principal moment {:.6e})",
                    eig[k]
                ));
            }
            let (a, b) = (eig[(k + 1) % 3], eig[(k + 2) % 3]);
            if eig[k] > a + b + tol {
                return Err(format!(
                    "principal moments {:.6e}, {:.6e}, {:.6e} violate the triangle inequality",
                    eig[0], eig[1], eig[2]
                ));
            }
        }
        Ok(())
    }
}

/// Primitive geometry of a visual or collision element.
#[derive(Debug, Clone, PartialEq)]
pub enum Geometry {
    Box { size: [f64; 3] },
    Cylinder { radius: f64, length: f64 },
    Sphere { radius: f64 },
    Capsule { radius: f64, length: f64 },
    Mesh { filename: String },
}

/// A visual or collision element.
#[derive(Debug, Clone, PartialEq)]
pub struct Shape {
    /// Link frame -> shape frame.
    pub origin: Isometry3<f64>,
    pub geometry: Geometry,
    /// RGBA from the material, when given inline.
    pub rgba: Option<[f64; 4]>,
}

/// One link of the tree.
#[derive(Debug, Clone)]
pub struct Link {
    pub name: String,
    /// None when the URDF has no `<inertial>` (or an all-zero one).
    pub inertial: Option<Inertial>,
    pub visuals: Vec<Shape>,
    pub collisions: Vec<Shape>,
    /// Joint index whose child this link is (None for the root).
    pub parent_joint: Option<usize>,
}

/// A validated robot description.
#[derive(Debug, Clone)]
pub struct Description {
    pub name: String,
    /// Where it was read from (for error messages).
    pub file: String,
    pub links: Vec<Link>,
    /// Joints in topological order: a joint's parent link is the root or the child of an
    /// earlier joint.
    pub joints: Vec<Joint>,
    /// Root link index.
    pub root: usize,
    /// Joint indices of the active (independent) coordinates, in URDF order.
    pub active: Vec<usize>,
}

fn pose_to_iso(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = p.xyz.0;
    let [r, pi, yaw] = p.rpy.0;
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, pi, yaw),
    )
}

fn convert_geometry(g: &urdf_rs::Geometry) -> Geometry {
    match g {
        urdf_rs::Geometry::Box { size } => Geometry::Box { size: size.0 },
        urdf_rs::Geometry::Cylinder { radius, length } => Geometry::Cylinder {
            radius: *radius,
            length: *length,
        },
        urdf_rs::Geometry::Sphere { radius } => Geometry::Sphere { radius: *radius },
        urdf_rs::Geometry::Capsule { radius, length } => Geometry::Capsule {
            radius: *radius,
            length: *length,
        },
        urdf_rs::Geometry::Mesh { filename, .. } => Geometry::Mesh {
            filename: filename.clone(),
        },
    }
}

impl Description {
    /// Read and validate a URDF file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, DescriptionError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| DescriptionError::Read {
            file: file.clone(),
            source,
        })?;
        Self::from_urdf_str(&text, &file)
    }

    /// Parse and validate URDF text; `file` names it in error messages.
    pub fn from_urdf_str(xml: &str, file: &str) -> Result<Self, DescriptionError> {
        let robot = urdf_rs::read_from_string(xml).map_err(|e| DescriptionError::Parse {
            file: file.to_string(),
            message: e.to_string(),
        })?;
        Self::from_urdf(&robot, file)
    }

    /// Validate an already parsed `urdf_rs::Robot`.
    pub fn from_urdf(robot: &urdf_rs::Robot, file: &str) -> Result<Self, DescriptionError> {
        let f = || file.to_string();
        if robot.links.is_empty() {
            return Err(DescriptionError::Empty { file: f() });
        }
        let mut link_index: HashMap<&str, usize> = HashMap::new();
        let mut links = Vec::with_capacity(robot.links.len());
        for l in &robot.links {
            if link_index.insert(l.name.as_str(), links.len()).is_some() {
                return Err(DescriptionError::DuplicateLink {
                    file: f(),
                    link: l.name.clone(),
                });
            }
            let inertial = convert_inertial(&l.inertial);
            if let Some(ine) = &inertial {
                ine.validate()
                    .map_err(|reason| DescriptionError::InvalidInertial {
                        file: f(),
                        link: l.name.clone(),
                        reason,
                    })?;
            }
            let material_color = |m: &Option<urdf_rs::Material>| {
                m.as_ref().and_then(|m| m.color.as_ref()).map(|c| c.rgba.0)
            };
            links.push(Link {
                name: l.name.clone(),
                inertial,
                visuals: l
                    .visual
                    .iter()
                    .map(|v| Shape {
                        origin: pose_to_iso(&v.origin),
                        geometry: convert_geometry(&v.geometry),
                        rgba: material_color(&v.material),
                    })
                    .collect(),
                collisions: l
                    .collision
                    .iter()
                    .map(|v| Shape {
                        origin: pose_to_iso(&v.origin),
                        geometry: convert_geometry(&v.geometry),
                        rgba: None,
                    })
                    .collect(),
                parent_joint: None,
            });
        }

        // Joints, unsorted first.
        let mut joint_names: HashMap<&str, usize> = HashMap::new();
        let mut raw = Vec::with_capacity(robot.joints.len());
        for (k, j) in robot.joints.iter().enumerate() {
            if joint_names.insert(j.name.as_str(), k).is_some() {
                return Err(DescriptionError::DuplicateJoint {
                    file: f(),
                    joint: j.name.clone(),
                });
            }
            let kind = match j.joint_type {
                urdf_rs::JointType::Revolute => JointKind::Revolute,
                urdf_rs::JointType::Continuous => JointKind::Continuous,
                urdf_rs::JointType::Prismatic => JointKind::Prismatic,
                urdf_rs::JointType::Fixed => JointKind::Fixed,
                ref other => {
                    return Err(DescriptionError::UnsupportedJoint {
                        file: f(),
                        joint: j.name.clone(),
                        kind: format!("{other:?}").to_lowercase(),
                    });
                }
            };
            let lookup = |name: &str, role: &'static str| {
                link_index
                    .get(name)
                    .copied()
                    .ok_or_else(|| DescriptionError::UnknownLink {
                        file: f(),
                        joint: j.name.clone(),
                        role,
                        link: name.to_string(),
                    })
            };
            let parent = lookup(&j.parent.link, "parent")?;
            let child = lookup(&j.child.link, "child")?;
            let origin_ok = j
                .origin
                .xyz
                .0
                .iter()
                .chain(j.origin.rpy.0.iter())
                .all(|x| x.is_finite());
            if !origin_ok {
                return Err(DescriptionError::NotFinite {
                    file: f(),
                    joint: j.name.clone(),
                    what: "the origin",
                });
            }
            let axis_raw = Vector3::from(j.axis.xyz.0);
            let norm = axis_raw.norm();
            if kind.is_movable() && (!norm.is_finite() || norm < 1e-12) {
                return Err(DescriptionError::BadAxis {
                    file: f(),
                    joint: j.name.clone(),
                });
            }
            let axis = if norm > 0.0 && norm.is_finite() {
                axis_raw / norm
            } else {
                Vector3::x()
            };
            let (lower, upper) = match kind {
                JointKind::Revolute | JointKind::Prismatic => (j.limit.lower, j.limit.upper),
                _ => (f64::NEG_INFINITY, f64::INFINITY),
            };
            if lower.is_nan() || upper.is_nan() {
                return Err(DescriptionError::NotFinite {
                    file: f(),
                    joint: j.name.clone(),
                    what: "a limit",
                });
            }
            if lower > upper {
                return Err(DescriptionError::BadLimits {
                    file: f(),
                    joint: j.name.clone(),
                    lower,
                    upper,
                });
            }
            raw.push(Joint {
                name: j.name.clone(),
                kind,
                parent,
                child,
                origin: pose_to_iso(&j.origin),
                axis,
                lower,
                upper,
                effort: j.limit.effort,
                velocity: j.limit.velocity,
                mimic: None,
                dof: None,
            });
        }
        // Tree structure: one parent per link, one root.
        let mut parent_of: Vec<Option<usize>> = vec![None; links.len()];
        for (k, j) in raw.iter().enumerate() {
            if let Some(prev) = parent_of[j.child] {
                return Err(DescriptionError::TwoParents {
                    file: f(),
                    link: links[j.child].name.clone(),
                    first: raw[prev].name.clone(),
                    second: j.name.clone(),
                });
            }
            parent_of[j.child] = Some(k);
        }
        let roots: Vec<usize> = (0..links.len())
            .filter(|&l| parent_of[l].is_none())
            .collect();
        if roots.len() != 1 {
            if roots.is_empty() {
                return Err(DescriptionError::Cycle {
                    file: f(),
                    link: links[0].name.clone(),
                });
            }
            return Err(DescriptionError::Roots {
                file: f(),
                roots: roots.iter().map(|&l| links[l].name.clone()).collect(),
            });
        }
        let root = roots[0];
        // Topological order by breadth-first traversal from the root; links not reached
        // lie on a cycle (every link has one parent and only one link has none).
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); links.len()];
        for (k, j) in raw.iter().enumerate() {
            children[j.parent].push(k);
        }
        let mut order = Vec::with_capacity(raw.len());
        let mut queue = std::collections::VecDeque::from([root]);
        let mut seen = vec![false; links.len()];
        seen[root] = true;
        while let Some(l) = queue.pop_front() {
            for &k in &children[l] {
                order.push(k);
                let c = raw[k].child;
                if !seen[c] {
                    seen[c] = true;
                    queue.push_back(c);
                }
            }
        }
        if let Some(l) = (0..links.len()).find(|&l| !seen[l]) {
            return Err(DescriptionError::Cycle {
                file: f(),
                link: links[l].name.clone(),
            });
        }
        let mut new_index = vec![0usize; raw.len()];
        for (new, &old) in order.iter().enumerate() {
            new_index[old] = new;
        }
        let mut joints: Vec<Joint> = order.iter().map(|&k| raw[k].clone()).collect();
        for j in &joints {
            links[j.child].parent_joint = None;
        }
        for (k, j) in joints.iter().enumerate() {
            links[j.child].parent_joint = Some(k);
        }
        // Mimic elements (by the URDF's joint order, mapped to the sorted one).
        for (old, uj) in robot.joints.iter().enumerate() {
            let Some(m) = &uj.mimic else { continue };
            let k = new_index[old];
            if joints[k].kind == JointKind::Fixed {
                return Err(DescriptionError::FixedMimic {
                    file: f(),
                    joint: uj.name.clone(),
                });
            }
            let leader_old = *joint_names.get(m.joint.as_str()).ok_or_else(|| {
                DescriptionError::MimicLeaderMissing {
                    file: f(),
                    joint: uj.name.clone(),
                    leader: m.joint.clone(),
                }
            })?;
            let leader = new_index[leader_old];
            if joints[leader].kind == JointKind::Fixed {
                return Err(DescriptionError::MimicOfFixed {
                    file: f(),
                    joint: uj.name.clone(),
                    leader: m.joint.clone(),
                });
            }
            let multiplier = m.multiplier.unwrap_or(1.0);
            let offset = m.offset.unwrap_or(0.0);
            if !multiplier.is_finite() || !offset.is_finite() {
                return Err(DescriptionError::NotFinite {
                    file: f(),
                    joint: uj.name.clone(),
                    what: "the mimic multiplier or offset",
                });
            }
            joints[k].mimic = Some(Mimic {
                leader,
                multiplier,
                offset,
            });
        }
        // Active joints: movable, not mimic; in URDF order.
        let mut active: Vec<usize> = (0..robot.joints.len())
            .map(|old| new_index[old])
            .filter(|&k| joints[k].kind.is_movable() && joints[k].mimic.is_none())
            .collect();
        active.dedup();
        for (a, &k) in active.iter().enumerate() {
            joints[k].dof = Some(Dof {
                active: a,
                coeff: 1.0,
                offset: 0.0,
            });
        }
        // Resolve mimic chains.
        for k in 0..joints.len() {
            if joints[k].mimic.is_some() {
                let dof = resolve(&joints, k, 0, file)?;
                joints[k].dof = Some(dof);
            }
        }
        Ok(Description {
            name: robot.name.clone(),
            file: file.to_string(),
            links,
            joints,
            root,
            active,
        })
    }

    /// Number of active coordinates.
    pub fn n_active(&self) -> usize {
        self.active.len()
    }

    /// Names of the active joints, in the order of the active coordinates.
    pub fn active_names(&self) -> Vec<&str> {
        self.active
            .iter()
            .map(|&k| self.joints[k].name.as_str())
            .collect()
    }

    pub fn link_index(&self, name: &str) -> Result<usize, DescriptionError> {
        self.links
            .iter()
            .position(|l| l.name == name)
            .ok_or_else(|| DescriptionError::NoSuchLink {
                file: self.file.clone(),
                link: name.to_string(),
            })
    }

    pub fn joint_index(&self, name: &str) -> Result<usize, DescriptionError> {
        self.joints
            .iter()
            .position(|j| j.name == name)
            .ok_or_else(|| DescriptionError::NoSuchJoint {
                file: self.file.clone(),
                joint: name.to_string(),
            })
    }

    /// Index into the active coordinates of the named active joint.
    pub fn active_index(&self, name: &str) -> Result<usize, DescriptionError> {
        let k = self.joint_index(name)?;
        self.active
            .iter()
            .position(|&a| a == k)
            .ok_or_else(|| DescriptionError::NoSuchJoint {
                file: self.file.clone(),
                joint: format!("{name} (not an active joint)"),
            })
    }

    /// Active coordinates in the middle of each joint's range (0 where unlimited): a
    /// representative configuration for regularity checks.
    pub fn mid_range(&self) -> Vec<f64> {
        self.active
            .iter()
            .map(|&k| {
                let j = &self.joints[k];
                if j.lower.is_finite() && j.upper.is_finite() {
                    0.5 * (j.lower + j.upper)
                } else {
                    0.0
                }
            })
            .collect()
    }

    /// Value of every joint (0 for fixed joints) for active coordinates `theta`.
    pub fn joint_values(&self, theta: &[f64]) -> Vec<f64> {
        self.joints
            .iter()
            .map(|j| match j.dof {
                Some(d) => d.coeff * theta[d.active] + d.offset,
                None => 0.0,
            })
            .collect()
    }

    /// Dynamics need mass: refuse a description whose moving links carry none.
    pub fn require_inertials(&self) -> Result<(), DescriptionError> {
        let has_mass = self.joints.iter().filter(|j| j.kind.is_movable()).any(|j| {
            // any link in the subtree below a movable joint
            self.subtree_links(j.child)
                .iter()
                .any(|&l| self.links[l].inertial.is_some_and(|i| i.mass > 0.0))
        });
        if has_mass {
            Ok(())
        } else {
            Err(DescriptionError::NoInertial {
                file: self.file.clone(),
            })
        }
    }

    /// All links of the subtree rooted at `link` (inclusive).
    pub fn subtree_links(&self, link: usize) -> Vec<usize> {
        let mut out = vec![link];
        let mut i = 0;
        while i < out.len() {
            let l = out[i];
            for j in &self.joints {
                if j.parent == l {
                    out.push(j.child);
                }
            }
            i += 1;
        }
        out
    }

    /// Change a link's mass, scaling its inertia with it (same shape and density
    /// distribution, e.g. a heavier box of the same size). Used for the payload.
    pub fn set_link_mass(&mut self, link: &str, mass: f64) -> Result<(), DescriptionError> {
        let l = self.link_index(link)?;
        if !(mass.is_finite() && mass >= 0.0) {
            return Err(DescriptionError::InvalidInertial {
                file: self.file.clone(),
                link: link.to_string(),
                reason: format!("mass {mass} kg is not a finite non-negative number"),
            });
        }
        let ine = self.links[l]
            .inertial
            .ok_or_else(|| DescriptionError::InvalidInertial {
                file: self.file.clone(),
                link: link.to_string(),
                reason: "has no <inertial> to rescale".into(),
            })?;
        let s = if ine.mass > 0.0 { mass / ine.mass } else { 0.0 };
        self.links[l].inertial = Some(Inertial {
            mass,
            com: ine.com,
            inertia: ine.inertia * s,
        });
        Ok(())
    }

    /// Total mass of all links, kg.
    pub fn total_mass(&self) -> f64 {
        self.links
            .iter()
            .filter_map(|l| l.inertial.map(|i| i.mass))
            .sum()
    }
}

fn resolve(joints: &[Joint], k: usize, depth: usize, file: &str) -> Result<Dof, DescriptionError> {
    if depth > joints.len() {
        return Err(DescriptionError::MimicCycle {
            file: file.to_string(),
            joint: joints[k].name.clone(),
        });
    }
    match joints[k].mimic {
        None => Ok(joints[k].dof.expect("active joint has a dof")),
        Some(m) => {
            let d = resolve(joints, m.leader, depth + 1, file)?;
            Ok(Dof {
                active: d.active,
                coeff: m.multiplier * d.coeff,
                offset: m.multiplier * d.offset + m.offset,
            })
        }
    }
}

fn convert_inertial(i: &urdf_rs::Inertial) -> Option<Inertial> {
    let m = i.mass.value;
    let t = &i.inertia;
    let local = Matrix3::new(
        t.ixx, t.ixy, t.ixz, //
        t.ixy, t.iyy, t.iyz, //
        t.ixz, t.iyz, t.izz,
    );
    if m == 0.0 && local.iter().all(|x| *x == 0.0) {
        return None;
    }
    let pose = pose_to_iso(&i.origin);
    let r = pose.rotation.to_rotation_matrix();
    let r = r.matrix();
    Some(Inertial {
        mass: m,
        com: pose.translation.vector,
        inertia: r * local * r.transpose(),
    })
}

/// A pair of frames (links, usually massless fixed children) whose origins must
/// coincide for a kinematic loop to be closed: the cut joint of a parallelogram.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LoopClosure {
    /// What the loop is, in words.
    pub name: String,
    pub frame_a: String,
    pub frame_b: String,
}

/// A limit on a linear combination of joint values that a URDF cannot express
/// (e.g. a parallelogram that must not flatten): `lower <= sum coeff_i q_i <= upper`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CombinedLimit {
    pub name: String,
    pub joints: Vec<String>,
    pub coefficients: Vec<f64>,
    /// rad
    pub lower: f64,
    /// rad
    pub upper: f64,
}

/// The loop-closure sidecar of a URDF (`*.loops.toml`).
#[derive(Debug, Clone, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct LoopSidecar {
    #[serde(default)]
    pub closure: Vec<LoopClosure>,
    #[serde(default)]
    pub combined_limit: Vec<CombinedLimit>,
}

impl LoopSidecar {
    /// Read a sidecar and check that its frames and joints exist in `desc`.
    pub fn from_file(path: &Path, desc: &Description) -> Result<Self, DescriptionError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| DescriptionError::Read {
            file: file.clone(),
            source,
        })?;
        let s: LoopSidecar = toml::from_str(&text).map_err(|e| DescriptionError::Sidecar {
            file: file.clone(),
            message: e.to_string(),
        })?;
        for c in &s.closure {
            for fr in [&c.frame_a, &c.frame_b] {
                if desc.link_index(fr).is_err() {
                    return Err(DescriptionError::Sidecar {
                        file: file.clone(),
                        message: format!(
                            "closure '{}': frame '{fr}' is not a link of {}",
                            c.name, desc.file
                        ),
                    });
                }
            }
        }
        for l in &s.combined_limit {
            if l.joints.len() != l.coefficients.len() {
                return Err(DescriptionError::Sidecar {
                    file: file.clone(),
                    message: format!(
                        "combined_limit '{}': {} joints but {} coefficients",
                        l.name,
                        l.joints.len(),
                        l.coefficients.len()
                    ),
                });
            }
            for jn in &l.joints {
                if desc.joint_index(jn).is_err() {
                    return Err(DescriptionError::Sidecar {
                        file: file.clone(),
                        message: format!(
                            "combined_limit '{}': joint '{jn}' is not a joint of {}",
                            l.name, desc.file
                        ),
                    });
                }
            }
        }
        Ok(s)
    }
}

/// Path of the conventional sidecar next to a URDF: `x.urdf` -> `x.loops.toml`.
pub fn default_sidecar_path(urdf: &Path) -> PathBuf {
    urdf.with_extension("loops.toml")
}
