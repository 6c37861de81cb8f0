//! The `[planning]` section as the planner takes it, shared by the experiments that
//! plan: the rigid core (reduced to its exact closed form for speed), the boundary
//! conditions of eq. (12), the torque limits of eq. (11) and the basis size.

use super::RunError;
use super::config::{BoundaryKind, PlanningSection};
use crate::dynamics::core::{CoreKind, RigidCore};
use crate::dynamics::rnea::Rdm;
use crate::energy_optimal::Boundary;

/// Rigid core of the planning model (default urdf).
pub fn core_kind(p: Option<&PlanningSection>) -> CoreKind {
    p.and_then(|p| p.core).unwrap_or(CoreKind::Urdf)
}

/// The planning core: the chosen rigid core in its exact closed form.
pub fn reduced_core(kind: CoreKind, rdm: &Rdm) -> Result<RigidCore, RunError> {
    RigidCore::new(kind, rdm.clone())
        .map_err(|e| RunError::Model(e.to_string()))?
        .reduced()
        .map_err(|e| RunError::Model(e.to_string()))
}

/// Boundary conditions (default: all of eq. (12) with the jerk penalty,
/// `default_penalty` unless the section gives one).
pub fn boundary(p: Option<&PlanningSection>, default_penalty: f64) -> Boundary {
    match p.and_then(|p| p.boundary).unwrap_or(BoundaryKind::Full) {
        BoundaryKind::PositionVelocity => Boundary::PositionVelocity,
        BoundaryKind::Full => Boundary::Full {
            jerk_penalty: p
                .and_then(|p| p.jerk_penalty.as_ref())
                .map(|v| *v.get_ref())
                .unwrap_or(default_penalty),
        },
    }
}

/// Whether the motor torque limits are enforced (default true).
pub fn torque_limits(p: Option<&PlanningSection>) -> bool {
    p.and_then(|p| p.torque_limits).unwrap_or(true)
}

/// Direct method basis size (`default` unless the section gives one).
pub fn basis(p: Option<&PlanningSection>, default: usize) -> usize {
    p.and_then(|p| p.basis.as_ref())
        .map(|v| *v.get_ref() as usize)
        .unwrap_or(default)
}

/// The drive limits of the planned joints `0..planned` that the grid-energy solve
/// enforces: the drives' peak torque and torque-speed line (when `torque`), and the
/// link speed limit `min(URDF velocity, motor speed limit / I)`. A URDF velocity that is
/// not positive and finite (URDF's "no limit", `velocity` absent or 0) leaves the motor's
/// limit alone, instead of a zero speed limit that no motion can keep.
pub fn joint_limits(
    desc: &crate::description::Description,
    drives: &crate::drives::Drives,
    planned: usize,
    torque: bool,
) -> Vec<crate::energy_optimal::direct::JointLimits> {
    (0..planned)
        .map(|k| {
            let s = drives[k].spec();
            let urdf = desc.joints[desc.active[k]].velocity;
            let urdf = if urdf.is_finite() && urdf > 0.0 {
                urdf
            } else {
                f64::INFINITY
            };
            let wide = s.speed_limit - s.corner_speed;
            crate::energy_optimal::direct::JointLimits {
                peak: s.torque_limit,
                corner: s.corner_speed,
                slope: if wide > 0.0 {
                    (s.torque_at_speed_limit - s.torque_limit) / wide
                } else {
                    0.0
                },
                speed: urdf.min(s.speed_limit / s.ratio),
                torque,
            }
        })
        .collect()
}

/// Link speed limits of joints 1-3, rad/s: `min(URDF velocity, motor speed limit / I)`
/// (as [`joint_limits`]), a constraint of every planned trajectory.
pub fn speed_limits(
    desc: &crate::description::Description,
    drives: &crate::drives::Drives,
) -> Vec<f64> {
    joint_limits(desc, drives, 3, false)
        .iter()
        .map(|l| l.speed)
        .collect()
}
