//! Kinematics: forward kinematics of every link of a [`Description`], loop-closure
//! errors, and the closed-form inverse kinematics of the palletizer (flange kept
//! horizontal by the subsidiary parallelogram).
//!
//! Angle convention (paper, `../shared/paper/NOTES.md`): `theta1` is the waist angle
//! about the vertical, `theta2` the big arm's angle from the forward horizontal, and
//! `theta3` the absolute angle of the forearm's rear-crank axis, so the forearm points
//! along `-(cos theta3, sin theta3)` from the elbow. The shipped URDF's active joint
//! values are exactly these angles (identity map); `theta4` is the flange rotation.
//! World frame: z up, base at the origin; lengths in m, angles in rad.

use crate::description::{CombinedLimit, Description, DescriptionError, JointKind, LoopClosure};
use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};
use std::f64::consts::PI;
use thiserror::Error;

/// Pose of a joint's child frame relative to its parent link for joint value `q`.
pub fn joint_transform(desc: &Description, joint: usize, q: f64) -> Isometry3<f64> {
    let j = &desc.joints[joint];
    match j.kind {
        JointKind::Fixed => j.origin,
        JointKind::Revolute | JointKind::Continuous => {
            j.origin
                * Isometry3::from_parts(
                    Translation3::identity(),
                    UnitQuaternion::from_axis_angle(&Unit::new_unchecked(j.axis), q),
                )
        }
        JointKind::Prismatic => j.origin * Translation3::from(j.axis * q),
    }
}

/// World pose of every link (indexed like `desc.links`) for active coordinates `theta`.
pub fn link_poses(desc: &Description, theta: &[f64]) -> Vec<Isometry3<f64>> {
    let q = desc.joint_values(theta);
    let mut poses = vec![Isometry3::identity(); desc.links.len()];
    for (k, j) in desc.joints.iter().enumerate() {
        poses[j.child] = poses[j.parent] * joint_transform(desc, k, q[k]);
    }
    poses
}

/// Distance between the origins of each closure's two frames, m.
pub fn closure_errors(
    desc: &Description,
    closures: &[LoopClosure],
    theta: &[f64],
) -> Result<Vec<f64>, DescriptionError> {
    let poses = link_poses(desc, theta);
    closures
        .iter()
        .map(|c| {
            let a = desc.link_index(&c.frame_a)?;
            let b = desc.link_index(&c.frame_b)?;
            Ok((poses[a].translation.vector - poses[b].translation.vector).norm())
        })
        .collect()
}

/// Errors of the inverse kinematics. Every variant carries the requested point.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum IkError {
    #[error("point ({:.4}, {:.4}, {:.4}) m is on the waist axis: theta1 is undefined", point[0], point[1], point[2])]
    OnAxis { point: [f64; 3] },
    #[error("point ({:.4}, {:.4}, {:.4}) m is unreachable: the wrist would be {distance:.4} m from the shoulder, outside [{min_reach:.4}, {max_reach:.4}] m", point[0], point[1], point[2])]
    Unreachable {
        point: [f64; 3],
        distance: f64,
        min_reach: f64,
        max_reach: f64,
    },
    #[error("point ({:.4}, {:.4}, {:.4}) m is at the singular full reach of the arm (wrist {distance:.6} m from the shoulder, reach {max_reach:.6} m, tolerance {tolerance:.1e} m)", point[0], point[1], point[2])]
    Singular {
        point: [f64; 3],
        distance: f64,
        max_reach: f64,
        tolerance: f64,
    },
    #[error("point ({:.4}, {:.4}, {:.4}) m needs {joint} = {value:.4} rad, outside its limits [{lower:.4}, {upper:.4}] rad", point[0], point[1], point[2])]
    JointLimit {
        point: [f64; 3],
        joint: String,
        value: f64,
        lower: f64,
        upper: f64,
    },
    #[error("point ({:.4}, {:.4}, {:.4}) m violates the combined limit '{name}': {value:.4} rad outside [{lower:.4}, {upper:.4}] rad", point[0], point[1], point[2])]
    CombinedLimit {
        point: [f64; 3],
        name: String,
        value: f64,
        lower: f64,
        upper: f64,
    },
}

/// Errors of extracting the palletizer's closed-form kinematics from a description.
#[derive(Debug, Error)]
pub enum StructureError {
    #[error(transparent)]
    Description(#[from] DescriptionError),
    #[error(
        "{file}: the closed-form palletizer kinematics needs {expected} active joints, the description has {found}"
    )]
    ActiveCount {
        file: String,
        expected: usize,
        found: usize,
    },
    #[error(
        "{file}: tool frame '{tool}' does not follow the palletizer structure (planar 2-link arm on a vertical waist, level flange): model error {error:.3e} m"
    )]
    NotPalletizer {
        file: String,
        tool: String,
        error: f64,
    },
}

/// Closed-form kinematics of the palletizer: the tool point as a function of the paper
/// angles. In the arm plane (radial r, height z, rotated by theta1 about the vertical
/// waist axis through the origin), the tool point is
/// `c + l1 (cos th2, sin th2) - l2 (cos th3, sin th3)`, plus a constant lateral offset;
/// theta4 turns the flange about a vertical axis through the tool point, which does not
/// move it. Extracted from the description by forward kinematics and verified against
/// it, so the IK is exact for the URDF it came from.
#[derive(Debug, Clone)]
pub struct PalletizerKinematics {
    /// Name of the tool frame (a link of the description).
    pub tool: String,
    /// Big-arm length l1, m.
    pub l1: f64,
    /// Forearm length l2 (elbow to wrist pivot), m.
    pub l2: f64,
    /// Constant part of the tool position in the arm plane: (radial, height), m.
    pub c: [f64; 2],
    /// Lateral (perpendicular to the arm plane) offset of the tool point, m.
    pub lateral: f64,
    /// Shoulder (joint 2 axis) in the arm plane: (s1, s2), m.
    pub shoulder: [f64; 2],
    /// Active joint limits, rad.
    pub lower: [f64; 4],
    pub upper: [f64; 4],
    /// Names of the four active joints.
    pub joint_names: [String; 4],
    /// Limits on joint combinations (from the loop sidecar), on active coordinates.
    pub combined: Vec<(String, [f64; 4], f64, f64)>,
    /// Distance from full reach below which a point counts as singular, m.
    pub singular_tolerance: f64,
}

impl PalletizerKinematics {
    /// Extract the closed form for tool frame `tool` from `desc` and check it.
    pub fn from_description(
        desc: &Description,
        tool: &str,
        combined: &[CombinedLimit],
    ) -> Result<Self, StructureError> {
        if desc.n_active() != 4 {
            return Err(StructureError::ActiveCount {
                file: desc.file.clone(),
                expected: 4,
                found: desc.n_active(),
            });
        }
        let tl = desc.link_index(tool)?;
        let p = |th: [f64; 4]| -> Vector3<f64> { link_poses(desc, &th)[tl].translation.vector };
        // In the arm plane at theta1 = 0: r = x, z = z, lateral = y.
        let plane = |v: Vector3<f64>| [v.x, v.z];
        let a = plane(p([0.0, 0.0, 0.0, 0.0]));
        let b = plane(p([0.0, PI / 2.0, 0.0, 0.0]));
        let cc = plane(p([0.0, 0.0, PI / 2.0, 0.0]));
        // b - a = l1 ((0,1) - (1,0)); cc - a = -l2 ((0,1) - (1,0))
        let l1 = 0.5 * ((b[1] - a[1]) - (b[0] - a[0]));
        let l2 = -0.5 * ((cc[1] - a[1]) - (cc[0] - a[0]));
        let c = [a[0] - l1 + l2, a[1]];
        let lateral = p([0.0, 0.0, 0.0, 0.0]).y;
        let j2 = desc.active[1];
        let sh = link_poses(desc, &[0.0; 4])[desc.joints[j2].child]
            .translation
            .vector;
        let mut lower = [0.0; 4];
        let mut upper = [0.0; 4];
        let mut joint_names: [String; 4] = Default::default();
        for k in 0..4 {
            let j = &desc.joints[desc.active[k]];
            lower[k] = j.lower;
            upper[k] = j.upper;
            joint_names[k] = j.name.clone();
        }
        let mut comb = Vec::new();
        for cl in combined {
            let mut w = [0.0; 4];
            for (jn, coef) in cl.joints.iter().zip(&cl.coefficients) {
                // express each joint through its active coordinate
                let k = desc.joint_index(jn)?;
                let d = desc.joints[k]
                    .dof
                    .ok_or_else(|| DescriptionError::Sidecar {
                        file: desc.file.clone(),
                        message: format!("combined_limit '{}': joint '{jn}' is fixed", cl.name),
                    })?;
                if d.offset != 0.0 {
                    return Err(DescriptionError::Sidecar {
                        file: desc.file.clone(),
                        message: format!(
                            "combined_limit '{}': joint '{jn}' has a mimic offset, not supported",
                            cl.name
                        ),
                    }
                    .into());
                }
                w[d.active] += coef * d.coeff;
            }
            comb.push((cl.name.clone(), w, cl.lower, cl.upper));
        }
        let k = PalletizerKinematics {
            tool: tool.to_string(),
            l1,
            l2,
            c,
            lateral,
            shoulder: [sh.x, sh.z],
            lower,
            upper,
            joint_names,
            combined: comb,
            singular_tolerance: 1e-6,
        };
        // Verify the closed form against the full forward kinematics.
        let mut worst: f64 = 0.0;
        let samples = [
            [0.3, 0.7, 2.9, 0.5],
            [-1.2, 1.4, 3.6, -2.0],
            [2.5, 0.2, 1.5, 1.0],
            [0.0, 2.0, 4.0, 3.0],
        ];
        for th in samples {
            let full = p(th);
            let model = k.tool_position(&th);
            worst = worst.max((full - Vector3::from(model)).norm());
        }
        if !(worst < 1e-9) {
            return Err(StructureError::NotPalletizer {
                file: desc.file.clone(),
                tool: tool.to_string(),
                error: worst,
            });
        }
        Ok(k)
    }

    /// Tool point (world, m) for paper angles `theta` (only the first three matter).
    pub fn tool_position(&self, theta: &[f64]) -> [f64; 3] {
        let (r, z) = self.planar(theta[1], theta[2]);
        let (s1, c1) = theta[0].sin_cos();
        [r * c1 - self.lateral * s1, r * s1 + self.lateral * c1, z]
    }

    fn planar(&self, th2: f64, th3: f64) -> (f64, f64) {
        (
            self.c[0] + self.l1 * th2.cos() - self.l2 * th3.cos(),
            self.c[1] + self.l1 * th2.sin() - self.l2 * th3.sin(),
        )
    }

    /// Tool velocity (m/s) for angles and rates (planar Jacobian; theta4 does not move it).
    pub fn tool_velocity(&self, theta: &[f64], dtheta: &[f64]) -> [f64; 3] {
        let (r, _z) = self.planar(theta[1], theta[2]);
        let dr = -self.l1 * theta[1].sin() * dtheta[1] + self.l2 * theta[2].sin() * dtheta[2];
        let dz = self.l1 * theta[1].cos() * dtheta[1] - self.l2 * theta[2].cos() * dtheta[2];
        let (s1, c1) = theta[0].sin_cos();
        let w = dtheta[0];
        [
            dr * c1 - (r * s1 + self.lateral * c1) * w,
            dr * s1 + (r * c1 - self.lateral * s1) * w,
            dz,
        ]
    }

    /// Tool Jacobian `d p / d theta_k` (m/rad): row i is the world axis (x, y, z),
    /// column k the joint theta1-3 (theta4 turns the flange about a vertical axis through
    /// the tool point and does not move it). `tool_velocity` is this times `dtheta`.
    pub fn tool_jacobian(&self, theta: &[f64]) -> [[f64; 3]; 3] {
        let (r, _z) = self.planar(theta[1], theta[2]);
        let (s1, c1) = theta[0].sin_cos();
        let (dr2, dr3) = (-self.l1 * theta[1].sin(), self.l2 * theta[2].sin());
        let (dz2, dz3) = (self.l1 * theta[1].cos(), -self.l2 * theta[2].cos());
        [
            [-r * s1 - self.lateral * c1, dr2 * c1, dr3 * c1],
            [r * c1 - self.lateral * s1, dr2 * s1, dr3 * s1],
            [0.0, dz2, dz3],
        ]
    }

    /// Largest and smallest distance of the wrist from the shoulder, m.
    pub fn reach(&self) -> (f64, f64) {
        ((self.l1 - self.l2).abs(), self.l1 + self.l2)
    }

    /// Inverse kinematics, elbow up, flange horizontal; `theta4` is passed through.
    /// Returns the paper angles `[theta1, theta2, theta3, theta4]` within the joint limits.
    pub fn inverse(&self, point: [f64; 3], theta4: f64) -> Result<[f64; 4], IkError> {
        let [x, y, z] = point;
        let rho2 = x * x + y * y;
        if rho2 < 1e-18 || rho2 < self.lateral * self.lateral {
            return Err(IkError::OnAxis { point });
        }
        // The tool is at lateral offset `lateral` from the arm plane: radial r solves
        // r^2 + lateral^2 = rho^2, and theta1 = atan2(y, x) - atan2(lateral, r).
        let r = (rho2 - self.lateral * self.lateral).sqrt();
        let th1 = y.atan2(x) - self.lateral.atan2(r);
        let u = r - self.c[0];
        let v = z - self.c[1];
        let d = (u * u + v * v).sqrt();
        let (min_reach, max_reach) = self.reach();
        if d > max_reach || d < min_reach {
            return Err(IkError::Unreachable {
                point,
                distance: d,
                min_reach,
                max_reach,
            });
        }
        if max_reach - d < self.singular_tolerance || d - min_reach < self.singular_tolerance {
            return Err(IkError::Singular {
                point,
                distance: d,
                max_reach,
                tolerance: self.singular_tolerance,
            });
        }
        let (l1, l2) = (self.l1, self.l2);
        let gamma = v.atan2(u);
        let cos_a = ((d * d + l1 * l1 - l2 * l2) / (2.0 * l1 * d)).clamp(-1.0, 1.0);
        let th2 = gamma + cos_a.acos(); // elbow above the shoulder-wrist line
        // forearm direction e(phi) = ((u, v) - l1 e(th2)) / l2 and theta3 = phi + pi
        let fx = (u - l1 * th2.cos()) / l2;
        let fz = (v - l1 * th2.sin()) / l2;
        let phi = fz.atan2(fx);
        let th3 = phi + PI;
        let mut th = [th1, th2, th3, theta4];
        for k in 0..4 {
            // computed angles are defined modulo 2 pi; theta4 is the caller's and is
            // only checked
            if k < 3 {
                th[k] = wrap_into(th[k], self.lower[k], self.upper[k]);
            }
            if !(th[k] >= self.lower[k] - 1e-12 && th[k] <= self.upper[k] + 1e-12) {
                return Err(IkError::JointLimit {
                    point,
                    joint: self.joint_names[k].clone(),
                    value: th[k],
                    lower: self.lower[k],
                    upper: self.upper[k],
                });
            }
        }
        self.check_combined(&th)
            .map_err(|(name, value, lower, upper)| IkError::CombinedLimit {
                point,
                name,
                value,
                lower,
                upper,
            })?;
        Ok(th)
    }

    /// Inverse kinematics with theta4 computed from theta1 so that the flange and the box
    /// it carries have the yaw `yaw` (rad, about the vertical, world frame):
    /// `theta4 = yaw - theta1` ([`flange_yaw`]), checked against joint 4's limits.
    pub fn inverse_yaw(&self, point: [f64; 3], yaw: f64) -> Result<[f64; 4], IkError> {
        let mut th = self.inverse(point, 0.0)?;
        th[3] = yaw - th[0];
        if !(th[3] >= self.lower[3] - 1e-12 && th[3] <= self.upper[3] + 1e-12) {
            return Err(IkError::JointLimit {
                point,
                joint: self.joint_names[3].clone(),
                value: th[3],
                lower: self.lower[3],
                upper: self.upper[3],
            });
        }
        Ok(th)
    }

    /// The joints while the tool point moves on the vertical line through `point`:
    /// `z = [z, dz, ddz, dddz]` is its height above `point` (m) and the height's first
    /// three time derivatives; returns per joint `[theta, dtheta, ddtheta, dddtheta]`
    /// (paper angles; theta1 and theta4 = `yaw - theta1` are constant, since x and y are).
    /// The angles are the closed-form IK ([`Self::inverse_yaw`]); the rates solve the
    /// planar Jacobian `J w = (0, dz)` with
    /// `J = [[-l1 sin th2, l2 sin th3], [l1 cos th2, -l2 cos th3]]` (radial, height per
    /// (theta2, theta3)), the accelerations `J a = (0, ddz) - dJ w`, the jerks
    /// `J j = (0, dddz) - 2 dJ a - ddJ w` (the terms of the time derivatives of
    /// `r = l1 cos th2 - l2 cos th3`, `z = l1 sin th2 - l2 sin th3` that do not contain
    /// the highest derivative).
    pub fn vertical_state(
        &self,
        point: [f64; 3],
        yaw: f64,
        z: [f64; 4],
    ) -> Result<[[f64; 4]; 4], IkError> {
        let th = self.inverse_yaw([point[0], point[1], point[2] + z[0]], yaw)?;
        Ok(self.vertical_rates(th, z))
    }

    /// [`Self::vertical_state`] at the angles `th` of the point (from the IK): the
    /// planar Jacobian's rates, accelerations and jerks for the height's derivatives
    /// `z[1..4]`.
    pub fn vertical_rates(&self, th: [f64; 4], z: [f64; 4]) -> [[f64; 4]; 4] {
        let (s2, c2) = th[1].sin_cos();
        let (s3, c3) = th[2].sin_cos();
        let (l1, l2) = (self.l1, self.l2);
        let (a, b, c, d) = (-l1 * s2, l2 * s3, l1 * c2, -l2 * c3);
        let det = a * d - b * c;
        let solve = |r0: f64, r1: f64| ((d * r0 - b * r1) / det, (a * r1 - c * r0) / det);
        let (w2, w3) = solve(0.0, z[1]);
        let (p0, p1) = (
            -l1 * c2 * w2 * w2 + l2 * c3 * w3 * w3,
            -l1 * s2 * w2 * w2 + l2 * s3 * w3 * w3,
        );
        let (a2, a3) = solve(-p0, z[2] - p1);
        let q0 = l1 * s2 * w2.powi(3) - 3.0 * l1 * c2 * w2 * a2 - l2 * s3 * w3.powi(3)
            + 3.0 * l2 * c3 * w3 * a3;
        let q1 = -l1 * c2 * w2.powi(3) - 3.0 * l1 * s2 * w2 * a2
            + l2 * c3 * w3.powi(3)
            + 3.0 * l2 * s3 * w3 * a3;
        let (j2, j3) = solve(-q0, z[3] - q1);
        [
            [th[0], 0.0, 0.0, 0.0],
            [th[1], w2, a2, j2],
            [th[2], w3, a3, j3],
            [th[3], 0.0, 0.0, 0.0],
        ]
    }

    /// Check the combined limits; on violation return (name, value, lower, upper).
    pub fn check_combined(&self, th: &[f64]) -> Result<(), (String, f64, f64, f64)> {
        for (name, w, lo, hi) in &self.combined {
            let v: f64 = (0..4).map(|k| w[k] * th[k]).sum();
            if v < *lo - 1e-12 || v > *hi + 1e-12 {
                return Err((name.clone(), v, *lo, *hi));
            }
        }
        Ok(())
    }
}

/// Yaw of the flange and of the box it carries about the vertical (rad, world frame):
/// `theta1 + theta4`. Joints 1 and 4 both turn about vertical axes (the subsidiary
/// parallelogram keeps the flange level), so their angles add; at theta1 = theta4 = 0
/// the flange's axes are the world's (tests/kinematics.rs checks it against the
/// payload link's forward kinematics).
pub fn flange_yaw(theta: &[f64]) -> f64 {
    theta[0] + theta[3]
}

/// Shift an angle by multiples of 2 pi into [lower, upper] when possible; otherwise
/// return the representative closest to the interval's centre.
fn wrap_into(a: f64, lower: f64, upper: f64) -> f64 {
    if a >= lower && a <= upper {
        return a;
    }
    let two_pi = 2.0 * PI;
    if lower.is_finite() && upper.is_finite() {
        let mid = 0.5 * (lower + upper);
        let k = ((mid - a) / two_pi).round();
        let cand = a + k * two_pi;
        for c in [cand, cand - two_pi, cand + two_pi] {
            if c >= lower && c <= upper {
                return c;
            }
        }
        cand
    } else {
        a
    }
}

/// World position of a link's origin.
pub fn link_position(desc: &Description, link: usize, theta: &[f64]) -> Point3<f64> {
    Point3::from(link_poses(desc, theta)[link].translation.vector)
}
