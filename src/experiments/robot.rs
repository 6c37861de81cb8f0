//! The loaded robot as the experiments use it: its rigid-body dynamics (and those of its
//! empty gripper, for return moves), the
//! closed-form kinematics of its tool frame, and trajectory ends resolved to joint angles (checked against the joint and
//! combined limits, or through the inverse kinematics), and the prototype's internal
//! steps that resolve the empty robot's reducer modes ([`resolving_substeps`]).

use super::RunError;
use super::config::{EndPoint, Robot};
use crate::dynamics::rnea::Rdm;
use crate::kinematics::PalletizerKinematics;
use crate::virtual_prototype::VpmSettings;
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

/// Internal steps per output period that resolve the reducer modes of `robot` at
/// `theta` under the explicit spring scheme (`virtual_prototype`): for every driven
/// joint k with the link-side inertia `M_kk` (the URDF's mass matrix at `theta`),
/// `h <= sqrt(M_kk / K_k)` (`omega h <= 1`, stability needing `< 2`) and
/// `h <= 0.5 M_kk / B_k` (the damper with its extrapolated rate `1.5 v_k - 0.5 v_(k-1)`
/// alone has the roots of `z^2 - (1 - 1.5 a) z - 0.5 a`, `a = B h / M`: marginal at
/// `a = 1`); never fewer than `settings.substeps`. The loaded robot keeps its default
/// (joint 4: `M_44` about 2.3 kg m^2); without the payload joint 4 carries only the
/// flange (`M_44` about 0.015 kg m^2), a mode the default 0.5 ms step does not resolve
/// (the run diverges within its first steps).
pub fn resolving_substeps(
    robot: &Robot,
    rdm: &Rdm,
    theta: &[f64; 4],
    settings: &VpmSettings,
) -> Result<usize, RunError> {
    let m = rdm.mass_matrix(theta);
    let mut h = settings.output_dt / settings.substeps as f64;
    for (k, d) in robot.drives.iter().enumerate().take(m.nrows()) {
        let i = m[(k, k)];
        let hk = (i / d.stiffness()).sqrt().min(if d.damping() > 0.0 {
            0.5 * i / d.damping()
        } else {
            f64::INFINITY
        });
        if !(hk * MAX_SUBSTEPS as f64 >= settings.output_dt) {
            return Err(RunError::Model(format!(
                "joint {} of the empty robot: its reducer mode (link-side inertia {i:.3e} kg m^2, stiffness {:.3e} N m/rad, damping {:.3e} N m s/rad) needs an internal step of {hk:.3e} s, more than {MAX_SUBSTEPS} per output period: give the gripper's inertia in the URDF",
                k + 1,
                d.stiffness(),
                d.damping()
            )));
        }
        h = h.min(hk);
    }
    Ok(((settings.output_dt / h).ceil() as usize).max(settings.substeps))
}

/// Most internal steps per output period [`resolving_substeps`] accepts (the shipped
/// robot's empty returns need 40).
pub const MAX_SUBSTEPS: usize = 1000;
