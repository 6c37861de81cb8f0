//! The run of a torque validation (Fig. 4): the planned trajectory is played through
//! the virtual prototype, and each model's link-side joint torque is compared with the
//! prototype's reducer torque: the RDM along the plan, the RFCDM run forward with the
//! same motor angles `theta_m(t) = I theta_plan(t)` (in `position_loop` mode: the
//! prototype's measured motor angles), each on the URDF-derived or the paper's rigid
//! core. The planned motion is checked against the `[cell]` and the joint limits.

use super::config::{Config, ModelEntry, ModelKind};
use super::plan::{Plan, build_trajectory, plan_energy};
use super::{ModelRun, TorqueValidation};
use crate::drives::Drives;
use crate::dynamics::core::RigidCore;
use crate::dynamics::rnea::Rdm;
use crate::experiments::clearance;
use crate::experiments::config::{Feedforward, Mode, Robot, value_or};
use crate::experiments::defaults::{self, RFCDM_STEP};
use crate::experiments::playback::{servo_gains, vpm_settings};
use crate::experiments::robot::rdm;
use crate::experiments::{Progress, RunError};
use crate::measured::{self, Measured, compare};
use crate::rfcdm;
use crate::trajectory::{Sampled, Trajectory};
use crate::trajectory_file::limits::{Limits, exceeded};
use crate::virtual_prototype::{
    DriveMode, ServoCommands, VirtualPrototype, VpmRecord, VpmSettings,
};

/// Run a torque validation.
pub fn run(
    cfg: &Config,
    robot: &Robot,
    progress: &dyn Progress,
) -> Result<TorqueValidation, RunError> {
    // robot, [trajectory], [measured]  =>  trajectory (a file read and checked), rigid
    // model, measurement (read and checked)
    let plan = build_trajectory(&cfg.trajectory, robot)?;
    let rdm = rdm(robot)?;
    let measurement = read_measured(cfg, robot, &plan)?;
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
    // planned states, record  =>  each model's torques and their errors against the
    // prototype
    let states = States {
        t: &t,
        q: &plan_q,
        dq: &plan_dq,
        ddq: &plan_ddq,
    };
    let position_loop = matches!(
        cfg.simulation.as_ref().and_then(|s| s.mode),
        Some(Mode::PositionLoop)
    );
    let bench = Bench {
        rdm: &rdm,
        drives: &robot.drives,
        rec: &rec,
        dt: settings.output_dt,
    };
    let models = run_models(
        cfg,
        &bench,
        plan.trajectory.as_ref(),
        &states,
        position_loop,
        progress,
    )?;
    // plan, record, models  =>  limits exceeded, energies, the measurement's comparison
    let exceeded = exceeded(
        &Limits::of(&robot.desc, &robot.loops),
        &t,
        &plan_q,
        &plan_dq,
    );
    let energy = plan_energy(
        &rdm,
        &robot.drives,
        &t,
        (&plan_q, &plan_dq, &plan_ddq),
        plan.duration,
    );
    let measured = measurement
        .map(|(m, align)| compare_measured(&m, align, &models, &rec, &t, &plan_dq, &robot.drives));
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
        position_loop,
        models,
        payload_mass: robot.payload_mass,
        drives: robot.drives.clone(),
        active_names: robot.active_names(),
        plan: plan.trajectory,
        file: plan.file,
        exceeded,
        energy,
        measured,
        checks,
        cell,
    })
}

/// What the models are compared against: the rigid model, the drives, the prototype's
/// record and its sample period.
struct Bench<'a> {
    rdm: &'a Rdm,
    drives: &'a Drives,
    rec: &'a VpmRecord,
    dt: f64,
}

/// Every `[[model]]` run along the samples and compared with the prototype. The RFCDM's
/// motors follow the prototype's measured motor angles in the position loop (its
/// tracking error is the prototype's, not a model's), else `I theta_plan`.
fn run_models(
    cfg: &Config,
    b: &Bench,
    plan: &dyn Trajectory,
    states: &States,
    position_loop: bool,
    progress: &dyn Progress,
) -> Result<Vec<ModelRun>, RunError> {
    let vpm_tau: Vec<Vec<f64>> = b
        .rec
        .samples
        .iter()
        .map(|s| s.spring_torque.clone())
        .collect();
    let rfcdm_step = cfg
        .simulation
        .as_ref()
        .map(|s| value_or(&s.rfcdm_step, RFCDM_STEP))
        .unwrap_or(RFCDM_STEP);
    let motor = if position_loop {
        Some(measured_motor(b.rec, b.drives)?)
    } else {
        None
    };
    let rfcdm_drive: &dyn Trajectory = match &motor {
        Some(m) => m,
        None => plan,
    };
    let mut models = Vec::new();
    for entry in &cfg.models {
        if progress.stopped() {
            return Err(RunError::Interrupted);
        }
        progress.stage(&format!("model {}", entry.name.get_ref()));
        models.push(model_run(
            entry,
            b.rdm,
            b.drives,
            rfcdm_drive,
            states,
            &vpm_tau,
            rfcdm_step,
            b.dt,
        )?);
    }
    Ok(models)
}

/// The position loop's feedforward: the rigid model's (as made by
/// `ServoCommands::from_plan`), none, or the inverse RFCDM's torque with its motor angles
/// and rates as the references (URDF core, sampled at the command period).
fn feedforward(
    c: &mut ServoCommands,
    ff: Feedforward,
    rdm: &Rdm,
    drives: &Drives,
    plan: &dyn Trajectory,
    t_end: f64,
) -> Result<(), RunError> {
    match ff {
        Feedforward::Rigid => {}
        Feedforward::None => c.torque_ff.iter_mut().for_each(|v| v.fill(0.0)),
        Feedforward::Rfcdm => {
            let core = RigidCore::new(crate::dynamics::core::CoreKind::Urdf, rdm.clone())
                .map_err(|e| RunError::Model(e.to_string()))?;
            // one more sample than the commands need covers their last tick
            let r = rfcdm::inverse(&core, drives, plan, c.period, t_end + c.period)
                .map_err(|e| RunError::rfcdm("RFCDM feedforward", e))?;
            let n = c.torque_ff.len();
            if r.t_m.len() < n {
                return Err(RunError::Model(format!(
                    "RFCDM feedforward: {} samples for {n} commands",
                    r.t_m.len()
                )));
            }
            c.torque_ff = r.t_m[..n].to_vec();
            c.theta_m_ref = r.theta_m[..n].to_vec();
            c.dtheta_m_ref = r.dtheta_m[..n].to_vec();
        }
    }
    Ok(())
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

/// Simulated time after the motion, s.
fn settle(cfg: &Config) -> f64 {
    cfg.simulation
        .as_ref()
        .map(|s| value_or(&s.settle, defaults::settle::TORQUE_VALIDATION))
        .unwrap_or(defaults::settle::TORQUE_VALIDATION)
}

/// The `[measured]` file read, checked, in the run's time base (shifted by a played
/// file's first time), overlapping the run; with its `align` flag.
fn read_measured(
    cfg: &Config,
    robot: &Robot,
    plan: &Plan,
) -> Result<Option<(Measured, bool)>, RunError> {
    let Some(sec) = &cfg.measured else {
        return Ok(None);
    };
    let path = sec
        .file_path
        .clone()
        .ok_or_else(|| RunError::Load("measured.file: no path".into()))?;
    let load = |e: crate::trajectory_file::FileError| RunError::Load(e.to_string());
    let mut m = measured::read(&path, robot.desc.n_active()).map_err(load)?;
    m.shift(plan.file.as_ref().map(|f| f.t0).unwrap_or(0.0));
    m.check_overlap(plan.duration + settle(cfg)).map_err(load)?;
    Ok(Some((m, sec.align.unwrap_or(false))))
}

/// A model's currents, electrical axis powers and bus power through the drive model,
/// from its motor torques at the planned motor speeds.
type Electrics = (Vec<Vec<f64>>, Vec<Vec<f64>>, Vec<f64>);

fn electrics(drives: &Drives, t_m: &[Vec<f64>], plan_dq: &[Vec<f64>]) -> Electrics {
    let (mut cur, mut pow, mut bus) = (Vec::new(), Vec::new(), Vec::new());
    for (tm, dq) in t_m.iter().zip(plan_dq) {
        let p: Vec<_> = (0..tm.len().min(drives.len()))
            .map(|k| drives[k].axis_power(tm[k], drives[k].ratio() * dq[k]))
            .collect();
        cur.push(p.iter().map(|x| x.current).collect());
        pow.push(p.iter().map(|x| x.electrical).collect::<Vec<f64>>());
        bus.push(p.iter().map(|x| x.electrical).sum());
    }
    (cur, pow, bus)
}

/// The measurement against every model and the prototype (the lag's reference).
fn compare_measured(
    m: &Measured,
    align: bool,
    models: &[ModelRun],
    rec: &VpmRecord,
    t: &[f64],
    plan_dq: &[Vec<f64>],
    drives: &Drives,
) -> compare::Comparison {
    let rows = |f: fn(&crate::virtual_prototype::VpmSample) -> &Vec<f64>| -> Vec<Vec<f64>> {
        rec.samples.iter().map(|s| f(s).clone()).collect()
    };
    let (vpm_tau, vpm_tm) = (rows(|s| &s.spring_torque), rows(|s| &s.motor_torque));
    let (vpm_i, vpm_p) = (rows(|s| &s.current), rows(|s| &s.electrical_power));
    let vpm_bus: Vec<f64> = rec.samples.iter().map(|s| s.bus_power).collect();
    let el: Vec<Electrics> = models
        .iter()
        .map(|r| electrics(drives, &r.t_m, plan_dq))
        .collect();
    let mut sources: Vec<compare::Source> = models
        .iter()
        .zip(&el)
        .map(|(r, e)| compare::Source {
            name: &r.name,
            tau: &r.tau,
            tm: &r.t_m,
            current: Some(&e.0),
            power: Some(&e.1),
            bus: Some(&e.2),
        })
        .collect();
    sources.push(compare::Source {
        name: "vpm",
        tau: &vpm_tau,
        tm: &vpm_tm,
        current: Some(&vpm_i),
        power: Some(&vpm_p),
        bus: Some(&vpm_bus),
    });
    let ratio: Vec<f64> = drives.iter().map(|d| d.ratio()).collect();
    let k_t: Vec<f64> = drives.iter().map(|d| d.torque_constant()).collect();
    let run = compare::Run {
        t,
        dt: rec.output_dt,
        dq: plan_dq,
        ratio: &ratio,
        k_t: &k_t,
        reference: sources.len() - 1,
        sources,
    };
    compare::compare(m, &run, align)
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
    let t_end = plan.duration + settle(cfg);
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
            let mut commands =
                ServoCommands::from_plan(plan.trajectory.as_ref(), &robot.drives, rdm, dt, t_end)
                    .map_err(RunError::vpm)?;
            let ff = sim
                .and_then(|s| s.feedforward)
                .unwrap_or(Feedforward::Rigid);
            feedforward(
                &mut commands,
                ff,
                rdm,
                &robot.drives,
                plan.trajectory.as_ref(),
                t_end,
            )?;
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
                .map_err(|e| RunError::rfcdm(&format!("model '{name}'"), e))?;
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
