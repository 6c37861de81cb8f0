//! The played motion of a torque validation: a profile between two ends (poly7,
//! trapezoid) or a trajectory file ([`crate::trajectory_file`]), with what the report
//! says about it: the file's facts, the limits it exceeds, and its energies J and E.
//!
//! Not here yet: the clearance check of the cell (issue 11, not on main when this was
//! written). A played file is a [`Plan`] like a planned one, so that check applies to
//! `Plan::trajectory` sampled at the output period, as it will to the profiles.

use super::config::{Profile, TrajectorySection};
use crate::drives::Drives;
use crate::dynamics::rnea::Rdm;
use crate::experiments::RunError;
use crate::experiments::config::{Robot, value_or};
use crate::experiments::defaults::TRAPEZOID_ACCEL_FRACTION;
use crate::experiments::playback::TrajectoryClone;
use crate::experiments::robot::{endpoint, kinematics};
use crate::trajectory::{Poly7, Trajectory, Trapezoid};
use crate::trajectory_file::resample::Interpolation;
use crate::trajectory_file::{self, FileTrajectory};
use crate::virtual_prototype::MOVING_START_SPEED;
use serde::Serialize;

/// The scenario's trajectory and its resolved ends.
pub struct Plan {
    pub trajectory: Box<dyn TrajectoryClone>,
    pub start: [f64; 4],
    pub goal: [f64; 4],
    pub duration: f64,
    pub profile: Profile,
    pub file: Option<FileFacts>,
}

/// What a played file was.
#[derive(Debug, Clone, Serialize)]
pub struct FileFacts {
    pub path: String,
    pub samples: usize,
    pub interpolation: Interpolation,
    /// The file's first time, s (the run's t = 0).
    pub t0: f64,
    /// Its time span, s.
    pub span: f64,
    /// Largest |speed| at the first sample, rad/s, and its joint: above
    /// [`MOVING_START_SPEED`] the prototype starts in motion (links at the sample's rates,
    /// reducers deflected for the dynamic load).
    pub start_speed: f64,
    pub start_speed_joint: String,
    pub starts_moving: bool,
    /// Largest |speed| at the last sample, rad/s, and its joint: after the file the
    /// prototype holds the last position, so a file ending in motion stops at once.
    pub end_speed: f64,
    pub end_speed_joint: String,
}

/// Build the scenario's trajectory (ends through the IK when given as points, or the
/// file read and checked).
pub fn build_trajectory(t: &TrajectorySection, robot: &Robot) -> Result<Plan, RunError> {
    let profile = *t.profile.get_ref();
    if profile == Profile::File {
        return file_plan(t, robot);
    }
    let kin = kinematics(robot)?;
    let missing = |key: &str| RunError::Input {
        key: key.into(),
        span: None,
        message: "missing".into(),
    };
    let (start, goal) = (t.start.as_ref(), t.goal.as_ref());
    let a = endpoint(
        "trajectory.start",
        start.ok_or_else(|| missing("start"))?,
        &kin,
    )?;
    let b = endpoint(
        "trajectory.goal",
        goal.ok_or_else(|| missing("goal"))?,
        &kin,
    )?;
    let dv = t.duration.as_ref().ok_or_else(|| missing("duration"))?;
    let dur = *dv.get_ref();
    let bad =
        |e: crate::trajectory::TrajectoryError| RunError::input("trajectory", dv, e.to_string());
    let tr: Box<dyn TrajectoryClone> = match profile {
        Profile::Poly7 => Box::new(Poly7::new(&a, &b, dur).map_err(bad)?),
        Profile::Trapezoid => {
            let af = value_or(&t.accel_fraction, TRAPEZOID_ACCEL_FRACTION);
            Box::new(Trapezoid::new(&a, &b, dur, af).map_err(bad)?)
        }
        Profile::File => unreachable!("handled above"),
    };
    Ok(Plan {
        trajectory: tr,
        start: a,
        goal: b,
        duration: dur,
        profile,
        file: None,
    })
}

fn file_plan(t: &TrajectorySection, robot: &Robot) -> Result<Plan, RunError> {
    let path = t
        .file_path
        .clone()
        .ok_or_else(|| RunError::Load("trajectory.file: no path".into()))?;
    let names = robot.active_names();
    let v_max: Vec<f64> = robot
        .desc
        .active
        .iter()
        .map(|&j| robot.desc.joints[j].velocity)
        .collect();
    let samples =
        trajectory_file::load(&path, &names, &v_max).map_err(|e| RunError::Load(e.to_string()))?;
    if samples.n != 4 {
        return Err(RunError::Load(format!(
            "{}: the robot has {} active joints, the torque validation plays 4",
            path.display(),
            samples.n
        )));
    }
    let count = samples.len();
    let tr = FileTrajectory::new("file", samples);
    let at = |t: f64| tr.at(t);
    let (q0, dq0, _) = at(0.0);
    let span = tr.duration();
    let (q1, dq1, _) = at(span);
    let fastest = |v: &[f64]| {
        (0..4)
            .map(|j| (j, v[j].abs()))
            .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a })
    };
    let (j0, v0) = fastest(&dq0);
    let (jmax, vmax) = fastest(&dq1);
    let facts = FileFacts {
        path: path.display().to_string(),
        samples: count,
        interpolation: tr.interpolation,
        t0: tr.t0,
        span,
        start_speed: v0,
        start_speed_joint: names[j0].clone(),
        starts_moving: v0 > MOVING_START_SPEED,
        end_speed: vmax,
        end_speed_joint: names[jmax].clone(),
    };
    Ok(Plan {
        trajectory: Box::new(tr),
        start: [q0[0], q0[1], q0[2], q0[3]],
        goal: [q1[0], q1[1], q1[2], q1[3]],
        duration: span,
        profile: Profile::File,
        file: Some(facts),
    })
}

/// The plan's energies from the rigid model (URDF RNEA, rigid motor torque
/// `T_m = J_m I ddtheta + tau / I`, motor side) on the output samples of the motion
/// (`t <= duration`, trapezoidal rule), joints 1-3.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct PlanEnergy {
    /// eq. (10), N²·m²·s.
    pub j: f64,
    /// eq. (9), `integral sum |T_m dtheta_m| dt`, J.
    pub e: f64,
}

/// J and E of the plan samples (`t`, `q`, `dq`, `ddq`) up to `duration`.
pub fn plan_energy(
    rdm: &Rdm,
    drives: &Drives,
    t: &[f64],
    (q, dq, ddq): (&[Vec<f64>], &[Vec<f64>], &[Vec<f64>]),
    duration: f64,
) -> PlanEnergy {
    let last = t.partition_point(|x| *x <= duration + 1e-12);
    let (mut j, mut e) = (0.0, 0.0);
    let mut prev: Option<(f64, f64, f64)> = None;
    for i in 0..last {
        let tau = rdm.inverse_dynamics(&q[i], &dq[i], &ddq[i]);
        let tm = drives.rigid_motor_torques(&ddq[i], &tau);
        let (mut jj, mut ee) = (0.0, 0.0);
        for k in 0..3 {
            jj += tm[k] * tm[k];
            ee += (tm[k] * drives[k].ratio() * dq[i][k]).abs();
        }
        if let Some((tp, jp, ep)) = prev {
            let h = t[i] - tp;
            j += 0.5 * h * (jp + jj);
            e += 0.5 * h * (ep + ee);
        }
        prev = Some((t[i], jj, ee));
    }
    PlanEnergy { j, e }
}
