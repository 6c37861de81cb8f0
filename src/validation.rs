//! Torque validation, the paper's Sec. 2 / Fig. 4: the planned trajectory is played
//! through the virtual prototype (ideal motor position servo, drive mode (a)), and each
//! model's link-side joint torque is compared with the prototype's reducer torque:
//! the RDM along the plan, the RFCDM run forward with the same motor angles
//! `theta_m(t) = I theta_plan(t)`, each on the URDF-derived or the paper's rigid core.
//!
//! Owns the run of a `torque_validation` scenario and its result (time series and the
//! error statistics per model and joint). Reporting and files live in [`crate::report`].

use crate::drives::Drives;
use crate::rdm::Rdm;
use crate::rfcdm;
use crate::rigid_core::{CoreKind, RigidCore};
use crate::scenario::{Mode, ModelKind, Profile, Scenario, ScenarioError, Setup};
use crate::trajectory::{Poly7, Trajectory, Trapezoid};
use crate::virtual_prototype::{
    DriveMode, ServoCommands, ServoGains, VirtualPrototype, VpmError, VpmRecord, VpmSettings,
};
use serde::Serialize;
use thiserror::Error;

/// Why a run failed (not a bound violation: those are results).
#[derive(Debug, Error)]
pub enum RunError {
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error("{file}: {message}")]
    Model { file: String, message: String },
    #[error("{file}: virtual prototype: {source}")]
    Vpm {
        file: String,
        #[source]
        source: VpmError,
    },
    #[error("interrupted")]
    Interrupted,
}

/// One compared model's torques along the output samples.
#[derive(Debug, Clone)]
pub struct ModelRun {
    pub name: String,
    pub kind: ModelKind,
    pub core: CoreKind,
    /// Link-side joint torque per sample and joint, N·m.
    pub tau: Vec<Vec<f64>>,
    /// Motor torque per sample and joint, N·m (motor side).
    pub t_m: Vec<Vec<f64>>,
    /// Max and RMS |tau - tau_vpm| per joint 1..3, N·m.
    pub max_error: [f64; 3],
    pub rms_error: [f64; 3],
    pub bound: Option<[f64; 3]>,
    /// Wall time of the model evaluation, s.
    pub wall_time: f64,
}

impl ModelRun {
    /// Whether every bound holds (None when the scenario gives no bound).
    pub fn pass(&self) -> Option<bool> {
        self.bound
            .map(|b| (0..3).all(|k| self.max_error[k] <= b[k]))
    }
}

/// Everything a torque validation produced.
#[derive(Debug, Clone)]
pub struct TorqueValidation {
    pub scenario: String,
    pub description: String,
    pub profile: Profile,
    pub duration: f64,
    pub start: [f64; 4],
    pub goal: [f64; 4],
    pub t: Vec<f64>,
    /// Planned link angles, rates, accelerations per sample (paper coordinates).
    pub plan_q: Vec<Vec<f64>>,
    pub plan_dq: Vec<Vec<f64>>,
    pub plan_ddq: Vec<Vec<f64>>,
    pub vpm: VpmRecord,
    pub vpm_settings: VpmSettings,
    pub models: Vec<ModelRun>,
    pub payload_mass: f64,
    pub drives: Drives,
    pub active_names: Vec<String>,
}

impl TorqueValidation {
    /// Whether all bounds hold.
    pub fn all_pass(&self) -> bool {
        self.models.iter().all(|m| m.pass() != Some(false))
    }
}

/// Build the scenario's trajectory.
pub fn build_trajectory(
    scn: &Scenario,
    setup: &Setup,
) -> Result<(Box<dyn Trajectory>, [f64; 4], [f64; 4], f64, Profile), ScenarioError> {
    let t =
        scn.raw.trajectory.as_ref().ok_or_else(|| {
            scn.missing("trajectory", "this scenario needs a [trajectory] section")
        })?;
    let a = scn.endpoint("trajectory.start", &t.start, &setup.kin)?;
    let b = scn.endpoint("trajectory.goal", &t.goal, &setup.kin)?;
    let dur = *t.duration.get_ref();
    let profile = *t.profile.get_ref();
    let tr: Box<dyn Trajectory> = match profile {
        Profile::Poly7 => Box::new(
            Poly7::new(&a, &b, dur)
                .map_err(|e| scn.err("trajectory", &t.duration, e.to_string()))?,
        ),
        Profile::Trapezoid => {
            let af = t
                .accel_fraction
                .as_ref()
                .map(|v| *v.get_ref())
                .unwrap_or(0.25);
            Box::new(
                Trapezoid::new(&a, &b, dur, af)
                    .map_err(|e| scn.err("trajectory", &t.duration, e.to_string()))?,
            )
        }
    };
    Ok((tr, a, b, dur, profile))
}

/// VPM settings from the scenario's [simulation] section.
pub fn vpm_settings(scn: &Scenario) -> VpmSettings {
    let mut s = VpmSettings::default();
    if let Some(sim) = &scn.raw.simulation {
        if let Some(v) = &sim.output_dt {
            s.output_dt = *v.get_ref();
        }
        if let Some(v) = &sim.substeps {
            s.substeps = *v.get_ref() as usize;
        }
        s.friction = sim.friction.unwrap_or(false);
    } else {
        s.friction = false;
    }
    s
}

fn stats(a: &[Vec<f64>], b: &[Vec<f64>]) -> ([f64; 3], [f64; 3]) {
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

/// Run a torque-validation scenario. `progress(fraction)` is called as the virtual
/// prototype advances; returning false interrupts the run.
pub fn run(
    scn: &Scenario,
    progress: &mut dyn FnMut(f64) -> bool,
) -> Result<TorqueValidation, RunError> {
    let setup = scn.load_robot()?;
    let (plan, start, goal, duration, profile) = build_trajectory(scn, &setup)?;
    let model_err = |m: String| RunError::Model {
        file: scn.file.clone(),
        message: m,
    };
    let rdm = Rdm::new(&setup.desc).map_err(|e| model_err(e.to_string()))?;
    let settle = scn
        .raw
        .simulation
        .as_ref()
        .and_then(|s| s.settle.as_ref())
        .map(|v| *v.get_ref())
        .unwrap_or(0.3);
    let t_end = duration + settle;
    let settings = vpm_settings(scn);
    let dt = settings.output_dt;
    let mode = scn
        .raw
        .simulation
        .as_ref()
        .and_then(|s| s.mode)
        .unwrap_or(Mode::PrescribedMotor);
    let drive_mode = match mode {
        Mode::PrescribedMotor => DriveMode::PrescribedMotor,
        Mode::PositionLoop => {
            let sim = scn.raw.simulation.as_ref().expect("mode implies a section");
            let mjj: Vec<f64> = {
                let m = rdm.mass_matrix(&start);
                (0..rdm.n()).map(|k| m[(k, k)]).collect()
            };
            let mut gains = ServoGains::from_bandwidth(&setup.drives, &mjj, 25.0, 0.8);
            if let Some(kp) = &sim.kp {
                gains.kp = kp.get_ref().clone();
            }
            if let Some(kd) = &sim.kd {
                gains.kd = kd.get_ref().clone();
            }
            let commands = ServoCommands::from_plan(plan.as_ref(), &setup.drives, &rdm, dt, t_end)
                .map_err(|e| RunError::Vpm {
                    file: scn.file.clone(),
                    source: e,
                })?;
            DriveMode::Servo { gains, commands }
        }
    };
    let mut vpm = VirtualPrototype::new(&setup.desc, &setup.drives, &settings).map_err(|e| {
        RunError::Vpm {
            file: scn.file.clone(),
            source: e,
        }
    })?;
    let mut cb = |t: f64, te: f64| progress(t / te);
    let rec = vpm
        .simulate_with(plan.as_ref(), &drive_mode, t_end, Some(&mut cb))
        .map_err(|e| match e {
            VpmError::Cancelled { .. } => RunError::Interrupted,
            e => RunError::Vpm {
                file: scn.file.clone(),
                source: e,
            },
        })?;
    let t = rec.times();
    let n = rdm.n();
    let mut plan_q = Vec::with_capacity(t.len());
    let mut plan_dq = Vec::with_capacity(t.len());
    let mut plan_ddq = Vec::with_capacity(t.len());
    for &ti in &t {
        let (q, dq, ddq) = plan.at(ti);
        plan_q.push(q);
        plan_dq.push(dq);
        plan_ddq.push(ddq);
    }
    let vpm_tau: Vec<Vec<f64>> = rec
        .samples
        .iter()
        .map(|s| s.spring_torque.clone())
        .collect();
    let rfcdm_step = scn
        .raw
        .simulation
        .as_ref()
        .and_then(|s| s.rfcdm_step.as_ref())
        .map(|v| *v.get_ref())
        .unwrap_or(2.5e-4);
    let mut models = Vec::new();
    for entry in &scn.raw.model {
        let t0 = std::time::Instant::now();
        let core = RigidCore::new(entry.core, rdm.clone()).map_err(|e| model_err(e.to_string()))?;
        let (tau, t_m) = match entry.kind {
            ModelKind::Rdm => {
                let mut tau = Vec::with_capacity(t.len());
                let mut tm = Vec::with_capacity(t.len());
                for i in 0..t.len() {
                    let x = core.inverse_dynamics(&plan_q[i], &plan_dq[i], &plan_ddq[i]);
                    tm.push(setup.drives.rigid_motor_torques(&plan_ddq[i], &x));
                    tau.push(x);
                }
                (tau, tm)
            }
            ModelKind::Rfcdm => {
                let r = rfcdm::forward(
                    &core,
                    &setup.drives,
                    plan.as_ref(),
                    rfcdm_step,
                    dt,
                    t[t.len() - 1],
                )
                .map_err(|e| model_err(format!("model '{}': {e}", entry.name.get_ref())))?;
                (r.tau_link, r.t_m)
            }
        };
        if tau.len() != t.len() {
            return Err(model_err(format!(
                "model '{}' produced {} samples for {} prototype samples",
                entry.name.get_ref(),
                tau.len(),
                t.len()
            )));
        }
        let (max_error, rms_error) = stats(&tau, &vpm_tau);
        models.push(ModelRun {
            name: entry.name.get_ref().clone(),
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
        });
    }
    let _ = n;
    Ok(TorqueValidation {
        scenario: scn.name().to_string(),
        description: scn.raw.description.clone().unwrap_or_default(),
        profile,
        duration,
        start,
        goal,
        t,
        plan_q,
        plan_dq,
        plan_ddq,
        vpm: rec,
        vpm_settings: settings,
        models,
        payload_mass: setup.payload_mass,
        drives: setup.drives.clone(),
        active_names: setup
            .desc
            .active_names()
            .iter()
            .map(|s| s.to_string())
            .collect(),
    })
}

/// Serializable summary (`summary.json`).
#[derive(Debug, Serialize)]
pub struct Summary<'a> {
    pub scenario: &'a str,
    pub kind: &'static str,
    pub description: &'a str,
    pub trajectory: TrajectorySummary,
    pub payload_mass_kg: f64,
    pub drives: Vec<DriveSummary>,
    pub vpm: VpmSummaryJson,
    pub models: Vec<ModelSummary>,
    pub paper: PaperFigures,
    pub all_bounds_hold: bool,
}

#[derive(Debug, Serialize)]
pub struct TrajectorySummary {
    pub profile: Profile,
    pub duration_s: f64,
    pub start_rad: [f64; 4],
    pub goal_rad: [f64; 4],
}

#[derive(Debug, Serialize)]
pub struct DriveSummary {
    pub joint: String,
    pub rotor_inertia_kg_m2: f64,
    pub stiffness_n_m_per_rad: f64,
    pub damping_n_m_s_per_rad: f64,
    pub ratio: f64,
    pub motor_torque_limit_n_m: f64,
}

#[derive(Debug, Serialize)]
pub struct VpmSummaryJson {
    pub output_dt_s: f64,
    pub internal_dt_s: f64,
    pub friction: bool,
    pub max_coupling_residual_rad: f64,
    pub worst_coupling: String,
    pub energy_signed_j: f64,
    pub energy_positive_j: f64,
    pub wall_time_s: f64,
    pub real_time_factor: f64,
}

#[derive(Debug, Serialize)]
pub struct ModelSummary {
    pub name: String,
    pub kind: ModelKind,
    pub core: CoreKind,
    pub max_error_n_m: [f64; 3],
    pub rms_error_n_m: [f64; 3],
    pub bound_n_m: Option<[f64; 3]>,
    pub bounds_hold: Option<bool>,
}

#[derive(Debug, Serialize)]
pub struct PaperFigures {
    pub rdm_max_error_n_m: [f64; 3],
    pub rfcdm_max_error_n_m: [f64; 3],
}

impl TorqueValidation {
    pub fn summary(&self) -> Summary<'_> {
        let s = &self.vpm.summary;
        let t_end = *self.t.last().unwrap_or(&0.0);
        Summary {
            scenario: &self.scenario,
            kind: "torque_validation",
            description: &self.description,
            trajectory: TrajectorySummary {
                profile: self.profile,
                duration_s: self.duration,
                start_rad: self.start,
                goal_rad: self.goal,
            },
            payload_mass_kg: self.payload_mass,
            drives: self
                .drives
                .drives
                .iter()
                .map(|d| DriveSummary {
                    joint: d.joint.clone(),
                    rotor_inertia_kg_m2: d.rotor_inertia,
                    stiffness_n_m_per_rad: d.stiffness,
                    damping_n_m_s_per_rad: d.damping,
                    ratio: d.ratio,
                    motor_torque_limit_n_m: d.torque_limit,
                })
                .collect(),
            vpm: VpmSummaryJson {
                output_dt_s: self.vpm_settings.output_dt,
                internal_dt_s: self.vpm_settings.internal_dt(),
                friction: self.vpm_settings.friction,
                max_coupling_residual_rad: s.max_coupling_residual,
                worst_coupling: self
                    .vpm
                    .coupling_names
                    .get(s.worst_coupling)
                    .cloned()
                    .unwrap_or_default(),
                energy_signed_j: s.energy_signed,
                energy_positive_j: s.energy_positive,
                wall_time_s: s.wall_time,
                real_time_factor: if s.wall_time > 0.0 {
                    t_end / s.wall_time
                } else {
                    f64::INFINITY
                },
            },
            models: self
                .models
                .iter()
                .map(|m| ModelSummary {
                    name: m.name.clone(),
                    kind: m.kind,
                    core: m.core,
                    max_error_n_m: m.max_error,
                    rms_error_n_m: m.rms_error,
                    bound_n_m: m.bound,
                    bounds_hold: m.pass(),
                })
                .collect(),
            paper: PaperFigures {
                rdm_max_error_n_m: crate::paper_model::reported::RDM_TORQUE_ERROR,
                rfcdm_max_error_n_m: crate::paper_model::reported::RFCDM_TORQUE_ERROR,
            },
            all_bounds_hold: self.all_pass(),
        }
    }
}
