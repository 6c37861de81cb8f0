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
//!
//! This file owns the types of a loaded description and its queries (active
//! coordinates, name look-ups, subtrees, masses). Loading and validating a URDF is in
//! `urdf`, mass properties and their validity in `inertial`, the loop-closure sidecar
//! in `loops`.

mod inertial;
mod loops;
mod urdf;

pub use inertial::{Inertial, InertialError, MAX_INERTIA, MAX_LENGTH, MAX_MASS};
pub use loops::{CombinedLimit, LoopClosure, LoopSidecar, default_sidecar_path};

use nalgebra::{Isometry3, Vector3};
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
    /// A joint origin beyond [`MAX_LENGTH`].
    #[error("{file}: joint '{joint}': {what} {value:e} is beyond the accepted {limit:e}")]
    OutOfRange {
        file: String,
        joint: String,
        what: &'static str,
        value: f64,
        limit: f64,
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
        reason: InertialError,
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
    #[error(
        "{file}: link '{link}', {element}: {what} must be finite (sizes positive), at most {MAX_LENGTH} m, got {value}"
    )]
    BadGeometry {
        file: String,
        link: String,
        /// `<visual>` or `<collision>` with its index in the link (from 0).
        element: String,
        /// The size attribute (`box size`, `cylinder radius`, ...).
        what: &'static str,
        value: f64,
    },
    /// An error about one element of the file, with the line where that element starts.
    #[error("{inner} (line {line})")]
    Located {
        line: usize,
        inner: Box<DescriptionError>,
    },
}

impl DescriptionError {
    /// The element of the file this error is about: its tag (`link` or `joint`), name,
    /// and which of the elements of that name (0-based; a duplicate names the second).
    fn element(&self) -> Option<(&'static str, &str, usize)> {
        use DescriptionError as E;
        match self {
            E::DuplicateLink { link, .. } => Some(("link", link, 1)),
            E::DuplicateJoint { joint, .. } => Some(("joint", joint, 1)),
            E::TwoParents { second, .. } => Some(("joint", second, 0)),
            E::Cycle { link, .. }
            | E::InvalidInertial { link, .. }
            | E::BadGeometry { link, .. } => Some(("link", link, 0)),
            E::UnknownLink { joint, .. }
            | E::UnsupportedJoint { joint, .. }
            | E::BadAxis { joint, .. }
            | E::NotFinite { joint, .. }
            | E::OutOfRange { joint, .. }
            | E::BadLimits { joint, .. }
            | E::MimicLeaderMissing { joint, .. }
            | E::MimicOfFixed { joint, .. }
            | E::FixedMimic { joint, .. }
            | E::MimicCycle { joint, .. } => Some(("joint", joint, 0)),
            _ => None,
        }
    }

    /// The error itself, without the line [`Self::located`] may have added.
    pub fn unlocated(&self) -> &DescriptionError {
        match self {
            DescriptionError::Located { inner, .. } => inner,
            e => e,
        }
    }

    /// This error with the line of the element it is about in the file's `text`
    /// (unchanged when it is about no single element, or the element is not found).
    pub fn located(self, text: &str) -> Self {
        let line = self
            .element()
            .and_then(|(tag, name, nth)| element_line(text, tag, name, nth));
        match line {
            Some(line) => DescriptionError::Located {
                line,
                inner: Box::new(self),
            },
            None => self,
        }
    }
}

/// The 1-based line where the `nth` (0-based) `<tag ... name="name" ...>` element of
/// `text` starts.
fn element_line(text: &str, tag: &str, name: &str, nth: usize) -> Option<usize> {
    let open = format!("<{tag}");
    let (dq, sq) = (format!("name=\"{name}\""), format!("name='{name}'"));
    let mut seen = 0;
    let mut pos = 0;
    while let Some(i) = text[pos..].find(&open) {
        let start = pos + i;
        let after = &text[start + open.len()..];
        if after.starts_with(char::is_whitespace) {
            let head = &after[..after.find('>').unwrap_or(after.len())];
            if head.contains(&dq) || head.contains(&sq) {
                if seen == nth {
                    return Some(text[..start].matches('\n').count() + 1);
                }
                seen += 1;
            }
        }
        pos = start + open.len();
    }
    None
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

impl Description {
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
                reason: InertialError::BadNewMass(mass),
            });
        }
        let ine = self.links[l]
            .inertial
            .ok_or_else(|| DescriptionError::InvalidInertial {
                file: self.file.clone(),
                link: link.to_string(),
                reason: InertialError::NothingToRescale,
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
