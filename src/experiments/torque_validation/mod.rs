//! Torque validation, the paper's Sec. 2 / Fig. 4: model torques against the virtual
//! prototype's. `config` is what the scenario gives, `run` plays the trajectory and
//! evaluates the models, `report` prints and tabulates, `recording` fills the `.rrd`.

pub mod comparison;
pub mod config;
pub mod motion_report;
pub mod plan;
pub mod recording;
pub mod report;
pub mod run;

pub use config::Config;
pub use plan::build_trajectory;
pub use run::run;

use self::config::{ModelKind, Profile};
use crate::drives::Drives;
use crate::dynamics::core::CoreKind;
use crate::experiments::clearance::{CellSolidView, TrajectoryChecks};
use crate::experiments::playback::TrajectoryClone;
use crate::measured::compare::Comparison;
use crate::trajectory_file::limits::Exceedance;
use crate::virtual_prototype::{VpmRecord, VpmSettings};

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
    /// The prototype's motors ran the position loop (else the ideal prescribed servo);
    /// then the RFCDM followed the prototype's measured motor angles.
    pub position_loop: bool,
    pub models: Vec<ModelRun>,
    pub payload_mass: f64,
    pub drives: Drives,
    pub active_names: Vec<String>,
    /// Clearance against the `[cell]` and joint-limit checks of the planned motion.
    pub checks: TrajectoryChecks,
    /// The cell's solids, for the recording (empty without a `[cell]`).
    pub cell: Vec<CellSolidView>,
    /// The played trajectory (exported by `validate --export-trajectory`).
    pub plan: Box<dyn TrajectoryClone>,
    /// What the played file was (`profile = "file"`).
    pub file: Option<plan::FileFacts>,
    /// Joint, speed and combined limits the plan exceeds (reported, not refused).
    pub exceeded: Vec<Exceedance>,
    /// J and E of the plan (rigid model).
    pub energy: plan::PlanEnergy,
    /// The `[measured]` comparison.
    pub measured: Option<Comparison>,
}

impl TorqueValidation {
    /// Whether all bounds hold.
    pub fn all_pass(&self) -> bool {
        self.models.iter().all(|m| m.pass() != Some(false))
    }

    /// The played trajectory, at the output period.
    pub fn plans(&self) -> Vec<super::PlanRef<'_>> {
        vec![super::PlanRef {
            name: self.plan.name().to_string(),
            trajectory: self.plan.as_ref(),
            dt: self.vpm.output_dt,
        }]
    }
}

super::timeseries_experiment!(TorqueValidation, |v| v.all_pass() && !v.checks.collides());
