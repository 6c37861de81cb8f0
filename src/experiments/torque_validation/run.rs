//! The run of a torque validation (Fig. 4): the planned trajectory is played through
//! the virtual prototype, and each model's link-side joint torque is compared with the
//! prototype's reducer torque: the RDM along the plan, the RFCDM run forward with the
//! same motor angles `theta_m(t) = I theta_plan(t)`, each on the URDF-derived or the
//! paper's rigid core.

use super::config::{Config, ModelEntry, ModelKind, Profile, TrajectorySection};
use super::{ModelRun, TorqueValidation};
use crate::drives::Drives;
use crate::dynamics::core::RigidCore;
use crate::dynamics::rnea::Rdm;
use crate::experiments::clearance;
use crate::experiments::config::{Mode, Robot, value_or};
use crate::experiments::defaults::{self, RFCDM_STEP, TRAPEZOID_ACCEL_FRACTION};
use crate::experiments::playback::{servo_gains, vpm_settings};
use crate::experiments::robot::{endpoint, kinematics, rdm};
use crate::experiments::{Progress, RunError};
use crate::kinematics::PalletizerKinematics;
use crate::rfcdm;
use crate::trajectory::{Poly7, Sampled, Trajectory, Trapezoid};
use crate::virtual_prototype::{
    DriveMode, ServoCommands, VirtualPrototype, VpmRecord, VpmSettings,
};

/// The scenario's trajectory and its resolved ends.
pub struct Plan {
    pub trajectory: Box<dyn Trajectory>,
    pub start: [f64; 4],
    pub goal: [f64; 4],
    pub duration: f64,
    pub profile: Profile,
}

/// Build the scenario's trajectory (ends through the IK when given as points).
pub fn build_trajectory(
    t: &TrajectorySection,
    kin: &PalletizerKinematics,
) -> Result<Plan, RunError> {
    let a = endpoint("trajectory.start", &t.start, kin)?;
    let b = endpoint("trajectory.goal", &t.goal, kin)?;
    let dur = *t.duration.get_ref();
    let profile = *t.profile.get_ref();
    let bad = |e: crate::trajectory::TrajectoryError| {
        RunError::input("trajectory", &t.duration, e.to_string())
    };
    let tr: Box<dyn Trajectory> = match profile {
        Profile::Poly7 => Box::new(Poly7::new(&a, &b, dur).map_err(bad)?),
        Profile::Trapezoid => {
            let af = value_or(&t.accel_fraction, TRAPEZOID_ACCEL_FRACTION);
            Box::new(Trapezoid::new(&a, &b, dur, af).map_err(bad)?)
        }
    };
    Ok(Plan {
        trajectory: tr,
        start: a,
        goal: b,
        duration: dur,
        profile,
    })
}

/// Run a torque validation.
pub fn run(
    cfg: &Config,
    robot: &Robot,
    progress: &dyn Progress,
) -> Result<TorqueValidation, RunError> {
    // robot, [trajectory]  =>  trajectory, rigid model
    let plan = build_trajectory(&cfg.trajectory, &kinematics(robot)?)?;
    let rdm = rdm(robot)?;
    // trajectory  =>  prototype record
    progress.stage("virtual prototype");
    let (rec, settings) = play(cfg, robot, &rdm, &plan, progress)?;
    // record  =>  planned states on the record's samples
    let t = rec.times();
    let mut plan_q = Vec::with_capacity(t.len());
    let mut plan_dq = Vec::with_capacity(t.len());
    let mut plan_ddq = Vec::with_capacity(t.len());
    for &ti in &t {
        let (q, dq, ddq) = plan.trajectory.at(ti);
        plan_q.push(q);
        plan_dq.push(dq);
        plan_ddq.push(ddq);
    }
    // planned states  =>  clearance against the [cell], joint limits
    progress.stage("clearance");
    let checker = clearance::checker(cfg.cell.as_ref(), robot)?;
    let name = format!("{:?}", plan.profile).to_lowercase();
    let mut checks = clearance::check(&name, checker.as_ref(), robot, &t, &plan_q)?;
    clearance::add_measured(&mut checks, robot, &rec);
    let cell = checker.as_ref().map(clearance::solids).unwrap_or_default();
    // planned states  =>  each model's torques and their errors against the prototype
    let vpm_tau: Vec<Vec<f64>> = rec
        .samples
        .iter()
        .map(|s| s.spring_torque.clone())
        .collect();
    let rfcdm_step = cfg
        .simulation
        .as_ref()
        .map(|s| value_or(&s.rfcdm_step, RFCDM_STEP))
        .unwrap_or(RFCDM_STEP);
    let states = States {
        t: &t,
        q: &plan_q,
        dq: &plan_dq,
        ddq: &plan_ddq,
    };
    // position loop: the RFCDM is driven by the prototype's measured motor angles (the
    // loop's tracking error is the prototype's, not a model's); else by I theta_plan
    let measured = match cfg.simulation.as_ref().and_then(|s| s.mode) {
        Some(Mode::PositionLoop) => Some(measured_motor(&rec, &robot.drives)?),
        _ => None,
    };
    let rfcdm_drive: &dyn Trajectory = match &measured {
        Some(m) => m,
        None => plan.trajectory.as_ref(),
    };
    let mut models = Vec::new();
    for entry in &cfg.models {
        if progress.stopped() {
            return Err(RunError::Interrupted);
        }
        progress.stage(&format!("model {}", entry.name.get_ref()));
        models.push(model_run(
            entry,
            &rdm,
            &robot.drives,
            rfcdm_drive,
            &states,
            &vpm_tau,
            rfcdm_step,
            settings.output_dt,
        )?);
    }
    Ok(TorqueValidation {
        scenario: cfg.name.clone(),
        description: cfg.description.clone(),
        profile: plan.profile,
        duration: plan.duration,
        start: plan.start,
        goal: plan.goal,
        t,
        plan_q,
        plan_dq,
        plan_ddq,
        vpm: rec,
        vpm_settings: settings,
        position_loop: measured.is_some(),
        models,
        payload_mass: robot.payload_mass,
        drives: robot.drives.clone(),
        active_names: robot.active_names(),
        checks,
        cell,
    })
}

/// The prototype's measured motor angles, rates and accelerations divided by the ratios:
/// the "trajectory" `theta_m / I` that drives the RFCDM's motors in position-loop mode.
fn measured_motor(rec: &VpmRecord, drives: &Drives) -> Result<Sampled, RunError> {
    let per = |f: fn(&crate::virtual_prototype::VpmSample) -> &Vec<f64>| -> Vec<Vec<f64>> {
        rec.samples
            .iter()
            .map(|s| {
                f(s).iter()
                    .zip(drives.iter())
                    .map(|(x, d)| x / d.ratio())
                    .collect()
            })
            .collect()
    };
    Sampled::new(
        "measured motor angles / I",
        rec.output_dt,
        per(|s| &s.theta_m),
        per(|s| &s.dtheta_m),
        per(|s| &s.ddtheta_m),
    )
    .map_err(|e| RunError::Model(format!("the prototype's motor angles: {e}")))
}

/// Play the plan through the prototype in the scenario's drive mode, for the plan's
/// duration plus the settle time.
fn play(
    cfg: &Config,
    robot: &Robot,
    rdm: &Rdm,
    plan: &Plan,
    progress: &dyn Progress,
) -> Result<(VpmRecord, VpmSettings), RunError> {
    let sim = cfg.simulation.as_ref();
    let settle = sim
        .map(|s| value_or(&s.settle, defaults::settle::TORQUE_VALIDATION))
        .unwrap_or(defaults::settle::TORQUE_VALIDATION);
    let t_end = plan.duration + settle;
    let settings = vpm_settings(sim, defaults::friction::TORQUE_VALIDATION);
    let dt = settings.output_dt;
    let drive_mode = match sim.and_then(|s| s.mode).unwrap_or(Mode::PrescribedMotor) {
        Mode::PrescribedMotor => DriveMode::PrescribedMotor,
        Mode::PositionLoop => {
            let mut gains = servo_gains(rdm, &robot.drives, &plan.start);
            // the drive saturates at its torque-speed curve, and the record says when
            gains.saturate = true;
            if let Some(kp) = sim.and_then(|s| s.kp.as_ref()) {
                gains.kp = kp.get_ref().clone();
            }
            if let Some(kd) = sim.and_then(|s| s.kd.as_ref()) {
                gains.kd = kd.get_ref().clone();
            }
            let commands =
                ServoCommands::from_plan(plan.trajectory.as_ref(), &robot.drives, rdm, dt, t_end)
                    .map_err(RunError::vpm)?;
            DriveMode::Servo { gains, commands }
        }
    };
    let mut vpm =
        VirtualPrototype::new(&robot.desc, &robot.drives, &settings).map_err(RunError::vpm)?;
    let mut cb = |t: f64, te: f64| {
        progress.fraction(t / te);
        !progress.stopped()
    };
    let rec = vpm
        .simulate_with(plan.trajectory.as_ref(), &drive_mode, t_end, Some(&mut cb))
        .map_err(RunError::vpm)?;
    Ok((rec, settings))
}

/// The planned states on the prototype's samples.
struct States<'a> {
    t: &'a [f64],
    q: &'a [Vec<f64>],
    dq: &'a [Vec<f64>],
    ddq: &'a [Vec<f64>],
}

/// One model's torques along the samples, compared with the prototype's.
#[allow(clippy::too_many_arguments)]
fn model_run(
    entry: &ModelEntry,
    rdm: &Rdm,
    drives: &Drives,
    plan: &dyn Trajectory,
    s: &States,
    vpm_tau: &[Vec<f64>],
    rfcdm_step: f64,
    dt: f64,
) -> Result<ModelRun, RunError> {
    let t0 = std::time::Instant::now();
    let name = entry.name.get_ref();
    let core =
        RigidCore::new(entry.core, rdm.clone()).map_err(|e| RunError::Model(e.to_string()))?;
    let (tau, t_m) = match entry.kind {
        ModelKind::Rdm => {
            let mut tau = Vec::with_capacity(s.t.len());
            let mut tm = Vec::with_capacity(s.t.len());
            for i in 0..s.t.len() {
                let x = core.inverse_dynamics(&s.q[i], &s.dq[i], &s.ddq[i]);
                tm.push(drives.rigid_motor_torques(&s.ddq[i], &x));
                tau.push(x);
            }
            (tau, tm)
        }
        ModelKind::Rfcdm => {
            let r = rfcdm::forward(&core, drives, plan, rfcdm_step, dt, s.t[s.t.len() - 1])
                .map_err(|e| RunError::Model(format!("model '{name}': {e}")))?;
            (r.tau_link, r.t_m)
        }
    };
    if tau.len() != s.t.len() {
        return Err(RunError::Model(format!(
            "model '{name}' produced {} samples for {} prototype samples",
            tau.len(),
            s.t.len()
        )));
    }
    let (max_error, rms_error) = error_stats(&tau, vpm_tau);
    Ok(ModelRun {
        name: name.clone(),
        kind: entry.kind,
        core: entry.core,
        tau,
        t_m,
        max_error,
        rms_error,
        bound: entry.bound.as_ref().map(|b| {
            let v = b.get_ref();
            [v[0], v[1], v[2]]
        }),
        wall_time: t0.elapsed().as_secs_f64(),
    })
}

/// Max and RMS of |a - b| per joint 1..3.
fn error_stats(a: &[Vec<f64>], b: &[Vec<f64>]) -> ([f64; 3], [f64; 3]) {
    let mut mx = [0.0f64; 3];
    let mut ss = [0.0f64; 3];
    for (x, y) in a.iter().zip(b) {
        for k in 0..3 {
            let e = (x[k] - y[k]).abs();
            mx[k] = mx[k].max(e);
            ss[k] += e * e;
        }
    }
    let n = a.len().max(1) as f64;
    (
        mx,
        [(ss[0] / n).sqrt(), (ss[1] / n).sqrt(), (ss[2] / n).sqrt()],
    )
}
