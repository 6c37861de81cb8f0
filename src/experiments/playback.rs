//! Playing a planned trajectory through the virtual prototype, shared by the
//! experiments: the prototype's settings from `[simulation]`, the position loop
//! (drive mode (b)) with gains from the nominal rigid model and the feedforward of
//! `[simulation] feedforward` (none, the nominal rigid model, or the inverse RFCDM), and
//! the 4-joint trajectory the prototype plays when the planner holds joint 4.

use super::RunError;
use super::config::{Feedforward, SimulationSection};
use super::defaults::{SERVO_BANDWIDTH_HZ, SERVO_DAMPING};
use crate::description::Description;
use crate::drives::Drives;
use crate::dynamics::core::{CoreKind, RigidCore};
use crate::dynamics::rnea::Rdm;
use crate::rfcdm;
use crate::trajectory::{Sampled, Trajectory};
use crate::virtual_prototype::{
    DriveMode, ServoCommands, ServoGains, VirtualPrototype, VpmRecord, VpmSettings,
};

/// The prototype's settings from a `[simulation]` section; `friction` is the
/// experiment's default when the section does not say.
pub fn vpm_settings(sim: Option<&SimulationSection>, friction: bool) -> VpmSettings {
    let mut s = VpmSettings::default();
    if let Some(sim) = sim {
        if let Some(v) = &sim.output_dt {
            s.output_dt = *v.get_ref();
        }
        if let Some(v) = &sim.substeps {
            s.substeps = *v.get_ref() as usize;
        }
        s.friction = sim.friction.unwrap_or(friction);
    } else {
        s.friction = friction;
    }
    s
}

/// Position-loop gains from the nominal model's diagonal inertia at `theta0`.
pub fn servo_gains(nominal: &Rdm, nominal_drives: &Drives, theta0: &[f64]) -> ServoGains {
    let m = nominal.mass_matrix(theta0);
    let mjj: Vec<f64> = (0..nominal.n()).map(|k| m[(k, k)]).collect();
    ServoGains::from_bandwidth(nominal_drives, &mjj, SERVO_BANDWIDTH_HZ, SERVO_DAMPING)
}

/// The feedforward of `[simulation]` (default rigid).
pub fn feedforward_of(sim: Option<&SimulationSection>) -> Feedforward {
    sim.and_then(|s| s.feedforward)
        .unwrap_or(Feedforward::Rigid)
}

/// Set the position loop's feedforward of `c`: the rigid model's (as made by
/// `ServoCommands::from_plan`, left as it is), none, or the inverse RFCDM's motor torque
/// with its motor angles and rates as the references (URDF core of `nominal` and
/// `nominal_drives`, sampled at the command period).
pub fn apply_feedforward(
    c: &mut ServoCommands,
    ff: Feedforward,
    nominal: &Rdm,
    nominal_drives: &Drives,
    plan: &dyn Trajectory,
    t_end: f64,
) -> Result<(), RunError> {
    match ff {
        Feedforward::Rigid => {}
        Feedforward::None => c.torque_ff.iter_mut().for_each(|v| v.fill(0.0)),
        Feedforward::Rfcdm => {
            let core = RigidCore::new(CoreKind::Urdf, nominal.clone())
                .map_err(|e| RunError::Model(e.to_string()))?;
            // one more sample than the commands need covers their last tick
            let r = rfcdm::inverse(&core, nominal_drives, plan, c.period, t_end + c.period)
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

/// Play `plan` through the virtual prototype in drive mode (b): the PD + feedforward
/// position loop on the motors, its torque clipped to the drives' torque-speed curves
/// (saturation reported), gains and commands from the nominal rigid model
/// `nominal` / `nominal_drives` with the feedforward `ff` ([`apply_feedforward`]), for
/// the plan's duration plus `settle`. `desc` and `drives` are the simulated (possibly
/// perturbed) robot. A stop asked for through [`crate::interrupt`] ends it with
/// [`crate::virtual_prototype::VpmError::Cancelled`].
#[allow(clippy::too_many_arguments)]
pub fn play_servo(
    plan: &dyn Trajectory,
    desc: &Description,
    drives: &Drives,
    nominal: &Rdm,
    nominal_drives: &Drives,
    settings: &VpmSettings,
    settle: f64,
    ff: Feedforward,
) -> Result<VpmRecord, RunError> {
    let t_end = plan.duration() + settle;
    let (q0, _, _) = plan.at(0.0);
    // the drive saturates at the torque-speed curve, and says so (VpmSummary::saturation)
    let mut gains = servo_gains(nominal, nominal_drives, &q0);
    gains.saturate = true;
    let mut commands =
        ServoCommands::from_plan(plan, nominal_drives, nominal, settings.output_dt, t_end)
            .map_err(RunError::vpm)?;
    apply_feedforward(&mut commands, ff, nominal, nominal_drives, plan, t_end)?;
    let mut vpm = VirtualPrototype::new(desc, drives, settings).map_err(RunError::vpm)?;
    // a stop asked for (Ctrl-C) ends the run at the next output sample
    let mut go_on = |_: f64, _: f64| !crate::interrupt::requested();
    let mode = DriveMode::Servo { gains, commands };
    vpm.simulate_with(plan, &mode, t_end, Some(&mut go_on))
        .map_err(RunError::vpm)
}

/// A planned trajectory of joints 1-3 with joint 4 held (`held`), or following joint 1
/// as `theta4 = yaw - theta1` (`keep_yaw = Some(yaw)`, `held` empty: the carried box
/// keeps its yaw, as in `RobotModel::palletizer_keeping_yaw`): the 4-joint trajectory
/// the prototype plays.
#[derive(Debug, Clone)]
pub struct WithHeld {
    pub inner: Sampled,
    pub held: Vec<f64>,
    pub keep_yaw: Option<f64>,
}

impl Trajectory for WithHeld {
    fn duration(&self) -> f64 {
        self.inner.duration()
    }
    fn n(&self) -> usize {
        self.inner.n() + self.held.len() + usize::from(self.keep_yaw.is_some())
    }
    fn name(&self) -> &str {
        self.inner.name()
    }
    fn eval(&self, t: f64, q: &mut [f64], dq: &mut [f64], ddq: &mut [f64]) {
        let p = self.inner.n();
        self.inner.eval(t, &mut q[..p], &mut dq[..p], &mut ddq[..p]);
        for (j, h) in self.held.iter().enumerate() {
            q[p + j] = *h;
            dq[p + j] = 0.0;
            ddq[p + j] = 0.0;
        }
        if let Some(yaw) = self.keep_yaw {
            q[p] = yaw - q[0];
            dq[p] = -dq[0];
            ddq[p] = -ddq[0];
        }
    }
}

/// A trajectory that can be cloned into a box (for keeping the played trajectories).
pub trait TrajectoryClone: Trajectory + std::fmt::Debug {
    fn boxed(&self) -> Box<dyn TrajectoryClone>;
}

impl<T: Trajectory + Clone + std::fmt::Debug + 'static> TrajectoryClone for T {
    fn boxed(&self) -> Box<dyn TrajectoryClone> {
        Box::new(self.clone())
    }
}

impl Clone for Box<dyn TrajectoryClone> {
    fn clone(&self) -> Self {
        self.boxed()
    }
}

/// The prototype's regularisation of its massless or light DoFs and its warnings, as
/// `summary.json` states them (what the prototype adds to, or drops from, the model).
#[derive(Debug, Clone, serde::Serialize)]
pub struct PrototypeNotes {
    /// Description joints that received the regularising armature.
    pub regularised_joints: Vec<String>,
    /// Armature per regularised DoF, kg·m².
    pub armature_kg_m2: f64,
    /// `applied` (its effect on the dynamics cancelled by compensating armatures),
    /// `disabled` (it acts on the dynamics) or `not_needed`.
    pub compensation: &'static str,
    /// Compensating (negative) armatures by joint, kg·m².
    pub compensating_armature_kg_m2: Vec<(String, f64)>,
    /// Largest |entry| of the armature's effect on the active mass matrix, kg·m² (0
    /// when compensated exactly).
    pub max_delta_mass_matrix_kg_m2: f64,
    /// What the runs did differently from the model but could continue from.
    pub warnings: Vec<String>,
}

impl PrototypeNotes {
    /// The notes of one or more records of the same prototype (the regularisation of
    /// the first, the warnings of all).
    pub fn of(records: &[&VpmRecord]) -> Option<Self> {
        use crate::virtual_prototype::{CompensationStatus, VpmWarning};
        let r = &records.first()?.summary.regularisation;
        let warnings = records
            .iter()
            .flat_map(|rec| rec.summary.warnings.iter())
            .map(|w| match w {
                VpmWarning::PreloadDropped {
                    pass,
                    coupling,
                    drift,
                    limit,
                } => format!(
                    "start at rest: coupling preload dropped at pass {pass} ({coupling} drifted {drift:.3e} rad, limit {limit:.1e})"
                ),
            })
            .collect();
        Some(PrototypeNotes {
            regularised_joints: r.joints.clone(),
            armature_kg_m2: r.armature,
            compensation: match r.status {
                CompensationStatus::Applied { .. } => "applied",
                CompensationStatus::Disabled => "disabled",
                CompensationStatus::NotNeeded => "not_needed",
            },
            compensating_armature_kg_m2: r.compensation.clone(),
            max_delta_mass_matrix_kg_m2: r.delta_mass_matrix.abs().max(),
            warnings,
        })
    }
}
