//! The robot's collision geometry: every link's `<collision>` shapes (the passive
//! parallelogram links included), posed by the description's forward kinematics, the
//! payload link as the carried box, and a bound on how far any point of a link can
//! move between two configurations (for conservative advancement).
//!
//! Displacement bound: a point p of link L moves, between configurations theta_a and
//! theta_b, by at most `sum_j |coeff_j| |dtheta_k(j)| r_j(L)` over the movable joints j
//! on the chain from the root to L (revolute; `q_j = coeff_j theta_k(j) + offset_j`),
//! where `r_j(L)` bounds the distance of any point of L from joint j's axis: the sum of
//! the lengths of the joint origins after j on the chain plus the reach of L's shapes
//! from L's frame. Integrating the point velocity along the straight joint-space path
//! gives it (for two links, the joints their chains share move them together and drop
//! out); a signed distance between a moving rigid shape and a fixed one changes by
//! at most the largest displacement of the shape's points.

use super::CellError;
use super::convert::to_pose;
use super::shape::{LocalShape, from_urdf};
use crate::description::{Description, JointKind};
use crate::kinematics::link_poses;
use parry3d_f64::math::Pose;

/// One link with collision shapes.
#[derive(Debug, Clone)]
pub struct RobotLink {
    pub name: String,
    /// Index into the description's links.
    pub link: usize,
    pub shapes: Vec<LocalShape>,
    /// The carried box (left out when the gripper is empty).
    pub payload: bool,
    /// No movable joint between it and the root (e.g. the base).
    pub fixed: bool,
    /// Displacement weight per active coordinate, m/rad (see the module doc).
    pub weight: Vec<f64>,
    /// The same per movable joint of the chain (or pair of joints, see `ChainJoint`).
    pub chain: Vec<ChainJoint>,
}

/// The displacement weight of one movable joint of a link's chain, or of two
/// consecutive joints driven by the same coordinate with opposite coefficients about
/// parallel axes (the parallel arm's two mimics): together they only translate what is
/// beyond them, by at most |dtheta| times the distance between their axes.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainJoint {
    /// The joint (the lower one first when two).
    pub joints: Vec<usize>,
    pub active: usize,
    /// m/rad
    pub weight: f64,
    /// Weight of the lower joint alone (used when the upper one is shared), m/rad.
    pub lower_weight: f64,
}

/// The robot's collision shapes.
#[derive(Debug, Clone)]
pub struct RobotShapes {
    pub desc: Description,
    /// Links that have collision shapes, in description order.
    pub links: Vec<RobotLink>,
}

impl RobotShapes {
    /// Collision shapes of every link of `desc`; `payload` names the carried box's link
    /// (the palletizer's `payload`), which must exist when given.
    pub fn new(desc: &Description, payload: Option<&str>) -> Result<Self, CellError> {
        let payload_link = match payload {
            Some(p) => Some(desc.link_index(p).map_err(CellError::Description)?),
            None => None,
        };
        let mut links = Vec::new();
        for (li, l) in desc.links.iter().enumerate() {
            if l.collisions.is_empty() {
                continue;
            }
            let shapes = (l.collisions.iter().enumerate())
                .map(|(k, s)| from_urdf(&l.name, k, s, &desc.file))
                .collect::<Result<Vec<_>, _>>()?;
            let reach = shapes.iter().map(|s| s.reach).fold(0.0, f64::max);
            let chain = chain_weights(desc, li, reach)?;
            let mut weight = vec![0.0; desc.n_active()];
            for c in &chain {
                weight[c.active] += c.weight;
            }
            let fixed = chain.is_empty();
            links.push(RobotLink {
                name: l.name.clone(),
                link: li,
                shapes,
                payload: Some(li) == payload_link,
                fixed,
                weight,
                chain,
            });
        }
        Ok(RobotShapes {
            desc: desc.clone(),
            links,
        })
    }

    /// World pose of every robot link (indexed like `links`) at active coordinates `theta`.
    pub fn link_poses(&self, theta: &[f64]) -> Vec<Pose> {
        let all = link_poses(&self.desc, theta);
        self.links.iter().map(|l| to_pose(&all[l.link])).collect()
    }

    /// Index into `links` of the link named `name`.
    pub fn index(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }

    /// Largest displacement of any point of link `i` between `a` and `b`, m (bound).
    pub fn displacement(&self, i: usize, a: &[f64], b: &[f64]) -> f64 {
        let w = &self.links[i].weight;
        (0..w.len()).map(|k| w[k] * (b[k] - a[k]).abs()).sum()
    }

    /// Largest change of the distance between links `i` and `j` between `a` and `b`, m
    /// (bound): the joints both chains share move both links rigidly together, so only
    /// the others count (seen from the deepest common link).
    pub fn relative_displacement(&self, i: usize, j: usize, a: &[f64], b: &[f64]) -> f64 {
        let (ci, cj) = (&self.links[i].chain, &self.links[j].chain);
        let own = |c: &[ChainJoint], other: &[ChainJoint]| -> f64 {
            let shared = |k: &usize| other.iter().any(|o| o.joints.contains(k));
            c.iter()
                .map(|e| {
                    let d = (b[e.active] - a[e.active]).abs();
                    match e.joints.iter().filter(|k| shared(k)).count() {
                        0 => e.weight * d,
                        n if n == e.joints.len() => 0.0,
                        _ => e.lower_weight * d,
                    }
                })
                .sum()
        };
        own(ci, cj) + own(cj, ci)
    }
}

// link `li` => the movable joints on its chain to the root with their weights
fn chain_weights(desc: &Description, li: usize, reach: f64) -> Result<Vec<ChainJoint>, CellError> {
    let mut chain: Vec<ChainJoint> = Vec::new();
    // walk up from the link: `beyond` is the length of the joint origins below the joint
    let mut beyond = reach;
    let mut link = li;
    while let Some(k) = desc.links[link].parent_joint {
        let j = &desc.joints[k];
        match (j.kind, j.dof) {
            (JointKind::Prismatic, _) => {
                return Err(CellError::Prismatic {
                    file: desc.file.clone(),
                    joint: j.name.clone(),
                });
            }
            (JointKind::Fixed, _) | (_, None) => {}
            (_, Some(d)) => {
                let w = d.coeff.abs() * beyond;
                match chain.last_mut() {
                    Some(prev) if cancels(desc, prev, k) => {
                        let below = &desc.joints[prev.joints[0]];
                        prev.weight = d.coeff.abs() * below.origin.translation.vector.norm();
                        prev.joints.push(k);
                    }
                    _ => chain.push(ChainJoint {
                        joints: vec![k],
                        active: d.active,
                        weight: w,
                        lower_weight: w,
                    }),
                }
            }
        }
        beyond += j.origin.translation.vector.norm();
        link = j.parent;
    }
    Ok(chain)
}

// whether joint `up` and the single joint of `prev` (its child joint, directly below)
// turn about parallel axes with opposite coefficients of the same coordinate
fn cancels(desc: &Description, prev: &ChainJoint, up: usize) -> bool {
    let [down] = prev.joints[..] else {
        return false;
    };
    let (jd, ju) = (&desc.joints[down], &desc.joints[up]);
    let (Some(dd), Some(du)) = (jd.dof, ju.dof) else {
        return false;
    };
    let axis_down = jd.origin.rotation * jd.axis;
    jd.parent == ju.child
        && dd.active == du.active
        && (dd.coeff + du.coeff).abs() < 1e-12
        && axis_down.cross(&ju.axis).norm() < 1e-12
        && axis_down.dot(&ju.axis) > 0.0
}
