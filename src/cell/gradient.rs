//! The gradient of a pose's signed distance (and of its margin) with respect to the
//! active angles theta (the paper's, 4 for the palletizer), for a planner's clearance
//! constraint (issue 11: "parry3d's distance and the closest-point normal mapped
//! through the Jacobian").
//!
//! Method (stated): for the pair's closest (deepest) points p1 on robot link L and p2
//! on the other body, and the unit normal n from the other body towards L (separation:
//! `(p1 - p2) / |p1 - p2|`; penetration: minus parry's `contact` normal1, so that
//! moving L along n reduces the depth; [`super::query`]),
//!
//! `d(distance)/d(theta_k) = n . dp1/dtheta_k`,
//!
//! `dp1/dtheta_k = sum over the revolute joints j on L's chain to the root that theta_k
//! drives (q_j = coeff_j theta_k + offset_j, mimics included) of
//! coeff_j (a_j x (p1 - o_j))`, with a_j the joint's unit axis and o_j a point of it
//! (its child frame's origin), both in world. p1 is taken as a point fixed to L. For a
//! link-link pair (p2 on link L2): `n . (dp1/dtheta - dp2/dtheta)`; an obstacle is
//! fixed (dp2 = 0). This is the derivative of the signed distance wherever the closest
//! pair and its features are unique (the first-order change of the distance between
//! two convex bodies is the normal component of the relative velocity at the witness
//! points; for a penetration, of the deepest point); where the closest pair switches
//! the distance has a kink and this is one side's derivative. Where the normal is
//! undefined (touching within round-off with no contact reported) the gradient is 0.

use super::checker::{Best, Checker, Found, PoseClearance};
use super::contacts::ContactSet;
use super::robot::RobotShapes;
use crate::description::JointKind;
use crate::kinematics::link_poses;
use nalgebra::{Isometry3, Vector3};

/// A pose's clearance with the gradients of its closest pair's distance and of its
/// margin pair's distance (equal to the margin's: the required distance is constant).
#[derive(Debug, Clone, PartialEq)]
pub struct PoseGradient {
    pub clearance: PoseClearance,
    /// d(distance)/d(theta) of the closest pair, m/rad (zeros when nothing is checked).
    pub distance_gradient: Vec<f64>,
    /// d(margin)/d(theta) of the margin pair, m/rad (zeros likewise).
    pub margin_gradient: Vec<f64>,
}

impl RobotShapes {
    /// dp/dtheta_k (world, m/rad) for the point `p` (world, m) fixed to robot link `i`
    /// (index into `links`), with `all` the world poses of every description link
    /// (`kinematics::link_poses`): one vector per active coordinate.
    pub fn point_jacobian(&self, all: &[Isometry3<f64>], i: usize, p: [f64; 3]) -> Vec<[f64; 3]> {
        let desc = &self.desc;
        let p = Vector3::from(p);
        let mut jac = vec![[0.0; 3]; desc.n_active()];
        let mut link = self.links[i].link;
        while let Some(k) = desc.links[link].parent_joint {
            let j = &desc.joints[k];
            if let (JointKind::Revolute | JointKind::Continuous, Some(d)) = (j.kind, j.dof) {
                let frame = &all[j.child];
                let axis = frame.rotation * j.axis;
                let v = axis.cross(&(p - frame.translation.vector)) * d.coeff;
                for a in 0..3 {
                    jac[d.active][a] += v[a];
                }
            }
            link = j.parent;
        }
        jac
    }
}

impl Checker {
    /// The clearance at `theta` with the allowed contacts `contacts`, and the gradients
    /// of the module doc.
    pub fn gradient(&self, theta: &[f64], contacts: &ContactSet) -> PoseGradient {
        let found = self.find(theta, contacts);
        let all = link_poses(&self.robot.desc, theta);
        let grad = |pair: Option<(bool, Best)>| match pair {
            Some((self_pair, b)) => self.pair_gradient(&found, &all, self_pair, &b),
            None => vec![0.0; theta.len()],
        };
        PoseGradient {
            distance_gradient: grad(found.closest_pair()),
            margin_gradient: grad(found.margin_pair()),
            clearance: self.report(&found),
        }
    }

    /// One constraint row for a planner: `g = -margin / s` (feasible where `g <= 0`;
    /// `s` the safety distance, or 1 m when it is 0, then `g = -margin` in m) and
    /// dg/dtheta. With no pair checked at all the margin is infinite and `g = -inf`.
    pub fn constraint_row(&self, theta: &[f64], contacts: &ContactSet) -> (f64, Vec<f64>) {
        let g = self.gradient(theta, contacts);
        let s = self.cell.safety_distance;
        let scale = if s > 0.0 { s } else { 1.0 };
        let row = g.margin_gradient.iter().map(|x| -x / scale).collect();
        (-g.clearance.margin / scale, row)
    }

    // n . (dp1/dtheta - dp2/dtheta) of a shape-level pair
    fn pair_gradient(
        &self,
        f: &Found,
        all: &[Isometry3<f64>],
        self_pair: bool,
        b: &Best,
    ) -> Vec<f64> {
        let n = b.prox.normal;
        let dot = |v: &[f64; 3]| n[0] * v[0] + n[1] * v[1] + n[2] * v[2];
        let j1 = self
            .robot
            .point_jacobian(all, f.shapes[b.a].0, b.prox.point1);
        let mut g: Vec<f64> = j1.iter().map(dot).collect();
        if self_pair {
            let j2 = self
                .robot
                .point_jacobian(all, f.shapes[b.b].0, b.prox.point2);
            for (gk, v) in g.iter_mut().zip(&j2) {
                *gk -= dot(v);
            }
        }
        g
    }
}
