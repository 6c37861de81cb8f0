//! The loaded robot as the experiments use it: its rigid-body dynamics (and those of its
//! empty gripper, for return moves), the
//! closed-form kinematics of its tool frame, and trajectory ends resolved to joint angles (checked against the joint and
//! combined limits, or through the inverse kinematics).

use super::RunError;
use super::config::{EndPoint, Robot};
use crate::dynamics::rnea::Rdm;
use crate::kinematics::PalletizerKinematics;
use toml::Spanned;

/// The closed-form kinematics of the robot's tool frame.
pub fn kinematics(robot: &Robot) -> Result<PalletizerKinematics, RunError> {
    PalletizerKinematics::from_description(
        &robot.desc,
        &robot.tool_frame,
        &robot.loops.combined_limit,
    )
    .map_err(|e| RunError::Load(e.to_string()))
}

/// The rigid-body dynamics of the robot (the RNEA on its URDF).
pub fn rdm(robot: &Robot) -> Result<Rdm, RunError> {
    Rdm::new(&robot.desc).map_err(|e| RunError::Model(e.to_string()))
}

/// The robot with an empty gripper, for the return moves: the payload link's mass set to
/// zero, and with it its inertia (`Description::set_link_mass` scales the inertia with
/// the mass). Drives, loops and tool frame are the loaded robot's.
pub fn empty_gripper(robot: &Robot) -> Result<Robot, RunError> {
    let mut r = robot.clone();
    r.desc
        .set_link_mass(&robot.payload_link, 0.0)
        .map_err(|e| RunError::Model(e.to_string()))?;
    r.payload_mass = 0.0;
    Ok(r)
}

/// Resolve a trajectory end to joint angles (through the IK for points).
pub fn endpoint(
    key: &str,
    e: &Spanned<EndPoint>,
    kin: &PalletizerKinematics,
) -> Result<[f64; 4], RunError> {
    let ep = e.get_ref();
    if let Some(j) = &ep.joints {
        let v = j.get_ref();
        let th = [v[0], v[1], v[2], v[3]];
        for k in 0..4 {
            if th[k] < kin.lower[k] - 1e-12 || th[k] > kin.upper[k] + 1e-12 {
                return Err(RunError::input(
                    format!("{key}.joints"),
                    j,
                    format!(
                        "{} = {:.4} rad is outside its limits [{:.4}, {:.4}]",
                        kin.joint_names[k], th[k], kin.lower[k], kin.upper[k]
                    ),
                ));
            }
        }
        kin.check_combined(&th).map_err(|(name, v, lo, hi)| {
            RunError::input(
                format!("{key}.joints"),
                j,
                format!("violates '{name}': {v:.4} rad outside [{lo:.4}, {hi:.4}]"),
            )
        })?;
        Ok(th)
    } else if let Some(p) = &ep.point {
        let v = p.get_ref();
        match ep.yaw {
            Some(yaw) => kin.inverse_yaw([v[0], v[1], v[2]], yaw),
            None => kin.inverse([v[0], v[1], v[2]], ep.theta4.unwrap_or(0.0)),
        }
        .map_err(|err| RunError::input(format!("{key}.point"), p, err.to_string()))
    } else {
        Err(RunError::input(key, e, "give 'joints' or 'point'"))
    }
}
