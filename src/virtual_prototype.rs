//! The virtual prototype (VPM): the flexible-joint palletizer simulated as a rapier3d-f64
//! reduced-coordinate multibody built from the same URDF, the project's stand-in for the
//! paper's ADAMS prototype (Sec. 2, Fig. 4; Sec. 3.2, Fig. 6).
//!
//! It owns the rapier world, the reducer springs and motor rotors of the flexible-joint
//! model, equations (7)-(8), the drive laws that move them, and the record of what a test
//! bench would measure: link and motor angles, the reducer (spring) torque, the motor
//! torque and power, and the energy sum of equation (23).
//!
//! # Model
//!
//! * **Links.** One rapier body per movable joint; links attached by fixed joints (payload,
//!   tool point, loop-closure frames) are merged into their parent body with their
//!   inertias composed (the 110 kg payload rides on the flange body); links fixed to the
//!   root join the fixed base. Gravity `-GRAVITY` along world z ([`crate::rdm::GRAVITY`]).
//!   No colliders. URDF position limits are not enforced (check [`VpmSample::theta_l`]).
//! * **Mimic joints** become `MultibodyDofCoupling`s `q_f = multiplier q_leader + offset`
//!   with the URDF's direct leader. rapier enforces them as velocity constraints with a
//!   position (Baumgarte) bias, solved by PGS cold-started every step, so they hold only
//!   approximately (about 2e-6 rad at the defaults): every residual is recorded, and the
//!   run stops if one exceeds [`VpmSettings::max_coupling_residual`]. Under a static load
//!   PGS settles to a small steady drift; driven runs start with the couplings preloaded
//!   with it (a few trial steps), otherwise the first step slips by it (a start-up
//!   transient of about 9 N·m on joint 3; 0.13 N·m with the preload).
//! * **Regularisation.** A DoF whose body has no mass (the shipped `parallel_arm_pivot`,
//!   whose rotation duplicates the parallel arm's own joint) makes the joint-space mass
//!   matrix singular. It gets an armature `a` ([`VpmSettings::regularisation_armature`],
//!   a pure generalized inertia, no gravity). Its effect on the active coordinates,
//!   `Delta M = S^T diag(armature) S` (`+a` on `M33` here), is cancelled exactly
//!   ([`VpmSettings::compensate_regularisation`]) by a negative armature `-a` on the
//!   DoF that follows the same active joint with the largest tree Schur inertia
//!   (`wrist_level`, 11-27 kg·m²), so the constrained dynamics are the URDF's
//!   ([`VirtualPrototype::regularisation`] reports both). `a` trades PGS convergence
//!   (a light DoF makes the coupling rows nearly dependent) against softening the
//!   compensating DoF: 0.01 kg·m² leaves 3.6e-4 rad residuals and 6 % torque errors,
//!   3 kg·m² (default) 2.3e-6 rad, 10 kg·m² degrades again (see the table in the tests).
//!   Uncompensated, `a = 3` would change `T_l` of joint 3 by `a ddtheta3`, up to 4.0 N·m
//!   along the issue's poly7 move (measured, 0.18 % of that joint's peak).
//! * **rapier's default joint damping** (0.1 N·m·s/rad on every revolute DoF) is set to
//!   zero; the only damping is the reducer's `B`.
//!
//! # Drives (equations (7)-(8))
//!
//! Each active joint has a motor rotor `J_m` turning `I` times faster than the link and a
//! reducer spring-damper between them. With the deflection `D = theta_m / I - theta_l`:
//!
//! * reducer torque, **link side**: `T_l = K D + B (dtheta_m / I - dtheta_l)`;
//! * rotor, **motor side**: `J_m ddtheta_m = T_m - T_l / I - T_f`, so that
//!   `T_m = J_m ddtheta_m + T_l / I + T_f`, with the simulation-only motor friction
//!   `T_f = c_v dtheta_m + c_c sign(dtheta_m)`, **motor side** (switch:
//!   [`VpmSettings::friction`]);
//! * links: `M(theta_l) ddtheta_l + C dtheta_l + G = T_l` (rapier).
//!
//! The reducer torque acts on the link as a generalized joint force ([`SpringScheme`]):
//!
//! * `Explicit` (default): the harness evaluates `T_l` at the start of each internal step
//!   and applies it as an equal and opposite pair of world torques `+-T_l a` on the child
//!   and parent bodies (`a` the joint axis), which rapier's Jacobian projection turns into
//!   exactly `T_l e_j`; the recorded `T_l` is exactly what acts over the next step.
//!   rapier's semi-implicit Euler makes this a leapfrog: positions at the step times,
//!   rates at mid-steps. The damper therefore uses rates extrapolated to the step time,
//!   `1.5 v_k - 0.5 v_(k-1)` (second order; using the mid-step rate is first order and
//!   cost 5x the accuracy on joints 1 and 4). Stable while `omega h < 2` for the stiffest
//!   reducer mode, including the parasitic one of a stiff spring on a DoF whose tree
//!   (Schur) inertia is small (joint 3: about 1 kg·m² before the couplings act), which
//!   bounds the step to about 1 ms at the shipped stiffness.
//! * `Implicit`: rapier's joint spring `set_spring(K, theta_m(t+h) / I)` and joint damping
//!   `B` (backward Euler inside rapier) plus an explicit `B dtheta_m(t+h) / I`; the
//!   applied torque `K (rest - q+) + B (dtheta_m / I - dq+)` is recomputed exactly from
//!   the post-step state. Stable for any `K` (it is the rigid limit's instrument), but
//!   backward Euler adds a numerical damping of about `K h`, as large as `B` itself at
//!   0.5 ms: 2-12 % torque errors on the flexible modes, against 0.04-0.7 % for
//!   `Explicit` at the same step.
//!
//! One rapier substep per internal step (rapier's substeps would hold the explicit torque,
//! or the implicit spring's rest angle, over several substeps: with a stiff spring the
//! link then jumps to the end-of-step rest in the first substep).
//!
//! The rotor is integrated by the harness, outside rapier, one scalar ODE per joint:
//! semi-implicit Euler with `T_l` from the start of the step and the friction implicit
//! (viscous in the velocity update, Coulomb as a set-valued stick/slip law, so a resting
//! rotor sticks instead of chattering; the applied friction torque is exactly known).
//!
//! Drive modes ([`DriveMode`]):
//!
//! * `PrescribedMotor`: ideal position servo `theta_m(t) = I theta_plan(t)` (what the
//!   paper's virtual prototype does); the motor torque follows from the rotor equation.
//! * `Servo`: PD + feedforward on the motor shaft at the command period (1 kHz, zero-order
//!   hold): `T_m = T_ff + kp (theta_m_ref - theta_m) + kd (dtheta_m_ref - dtheta_m)`, with
//!   commands from [`ServoCommands`] (e.g. [`ServoCommands::from_plan`]).
//! * `Passive`: no drive at all (no reducer, no rotor): the links start at `plan(0)` with
//!   rates `dplan(0)` and move freely under gravity.
//!
//! Driven runs start at rest in static equilibrium: link angles solving
//! `K (theta_m / I - theta_l) = G(theta_l)` (Newton, `G` from the rapier model itself),
//! the motor at `I theta_plan(0)` (servo: where the loop with the first command holds the
//! rotor still).
//!
//! # Record
//!
//! One [`VpmSample`] per output period (1 ms by default, `substeps` internal steps each),
//! and a [`VpmSummary`]: max coupling residual, peak torques and deflections, and the
//! energy of equation (23), `E_a = sum_k sum_i P_i(t_k) dt` with `P = T_m dtheta_m` (motor
//! side) over the samples `k = 1..N` (each sample stands for the period it ends).
//! **Negative power is counted** in `energy_signed` (regeneration recovered);
//! `energy_positive` sums `max(P, 0)` (nothing recovered). `motor_work` is the exact work
//! `sum T_m Delta theta_m` of the internal steps, a cross-check of the sampled sum. Link
//! rates and kinetic energy of a sample use the mean of the rapier rates before and after
//! the sample time (second order), which is why a run takes one step past its end.
//!
//! # Accuracy and speed at the defaults (h = 0.5 ms, 30 PGS iterations, a = 3 kg·m²)
//!
//! Measured on the shipped palletizer (`tests/virtual_prototype.rs`, `tradeoff_table`):
//! coupling residual 2.3e-6 rad, loop closures within 2.3e-6 m; start transient 0.13 N·m;
//! rigid limit (reducers 1e4x stiffer, implicit) within 0.29 / 0.07 / 0.04 / 0.23 % of the
//! RDM's torques (joints 1-4, of each peak; 0.02 % with the explicit scheme, 100x stiffer,
//! 50 us steps); flexible reducer torques within 0.04 / 0.21 / 0.14 / 0.72 % of a 25 us
//! reference on a door-shaped move; energy of a free 2 s swing through the workspace
//! conserved to 0.55 % (first-order numerical dissipation of rapier's linearly implicit
//! Coriolis terms: half at half the step); 45 ms per simulated second on one core (22x
//! real time; `benches/virtual_prototype.rs`).
//!
//! # API
//!
//! ```text
//! VpmSettings { output_dt, substeps, pgs_iterations, spring: SpringScheme, friction,
//!               regularisation_armature, compensate_regularisation,
//!               max_coupling_residual, max_deflection }          (Default: see above)
//! VirtualPrototype::new(&Description, &Drives, &VpmSettings) -> Result<VirtualPrototype, VpmError>
//! vpm.simulate(&dyn Trajectory, &DriveMode, t_end: f64) -> Result<VpmRecord, VpmError>
//! vpm.simulate_with(&dyn Trajectory, &DriveMode, t_end: f64,
//!                   Option<&mut dyn FnMut(f64, f64) -> bool>) -> Result<VpmRecord, VpmError>
//! DriveMode::{PrescribedMotor, Servo { gains: ServoGains, commands: ServoCommands }, Passive}
//! ServoGains { kp, kd, saturate }, ServoGains::from_bandwidth(&Drives, m_jj, hz, zeta)
//! ServoCommands { period, theta_m_ref, dtheta_m_ref, torque_ff },
//! ServoCommands::from_plan(&dyn Trajectory, &Drives, &Rdm, period, t_end)
//! VpmRecord { active_names, coupling_names, output_dt, samples: Vec<VpmSample>, summary }
//! vpm.set_configuration(theta), vpm.link_poses(), vpm.mass_matrix(theta),
//! vpm.gravity(theta), vpm.regularisation(), vpm.active_names(), vpm.coupling_names(),
//! vpm.settings()
//! ```
//!
//! Errors are [`VpmError`]s: bad settings or drives, a singular mass matrix, mismatched
//! trajectories or commands, no static equilibrium, and divergence (non-finite state,
//! coupling residual or reducer deflection beyond the thresholds), which names the time
//! and the joint. Nothing here panics on user input or returns NaN.

use crate::description::{Description, DescriptionError, JointKind};
use crate::drives::Drives;
use crate::rdm::{GRAVITY, InertialParams, Rdm};
use crate::trajectory::Trajectory;
use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, Quaternion, Translation3, UnitQuaternion};
use rapier3d_f64::dynamics::MultibodyDofCoupling;
use rapier3d_f64::glamx::{DMat3, DQuat, DVec3};
use rapier3d_f64::math::{Pose, Vector};
use rapier3d_f64::prelude::{
    BroadPhaseBvh, CCDSolver, ColliderSet, GenericJointBuilder, ImpulseJointSet,
    IntegrationParameters, IslandManager, JointAxesMask, MassProperties, MultibodyIndex,
    MultibodyJointSet, NarrowPhase, PhysicsPipeline, RigidBodyBuilder, RigidBodyHandle,
    RigidBodySet, SoftBodySet,
};
use std::time::Instant;
use thiserror::Error;

/// Most samples one run may record (about 4 GB of samples; 2.8 h at 1 ms).
pub const MAX_SAMPLES: usize = 10_000_000;

/// Trial steps that preload the couplings with their steady drift before a driven run.
const PRELOAD_PASSES: usize = 4;

/// Errors of building or running the virtual prototype.
#[derive(Debug, Error)]
pub enum VpmError {
    /// A setting is out of range (non-positive step, zero substeps, ...).
    #[error("settings: {what} = {value} must be {requirement}")]
    Settings {
        what: &'static str,
        value: f64,
        requirement: &'static str,
    },
    /// A drive parameter is out of range (non-positive stiffness, ratio, ...).
    #[error("{file}: drive of joint '{joint}': {what} = {value} must be {requirement}")]
    Drive {
        file: String,
        joint: String,
        what: &'static str,
        value: f64,
        requirement: &'static str,
    },
    /// The drives do not match the active joints.
    #[error("{file}: {found} drives for {expected} active joints")]
    DriveCount {
        file: String,
        expected: usize,
        found: usize,
    },
    /// The description cannot be used for dynamics.
    #[error(transparent)]
    Description(#[from] DescriptionError),
    /// A prismatic joint (not supported).
    #[error(
        "{file}: joint '{joint}' is prismatic; the virtual prototype supports revolute joints only"
    )]
    Prismatic { file: String, joint: String },
    /// The description is inconsistent, or rapier refused to build the multibody.
    #[error("{file}: cannot build the multibody at joint '{joint}' ({reason})")]
    Build {
        file: String,
        joint: String,
        reason: &'static str,
    },
    /// The joint-space mass matrix (with armature) is not positive definite.
    #[error(
        "{file}: the joint-space mass matrix is singular at theta = {theta:?} (smallest eigenvalue {min_eigenvalue:.3e} kg·m²): raise regularisation_armature or give the links mass"
    )]
    Singular {
        file: String,
        theta: Vec<f64>,
        min_eigenvalue: f64,
    },
    /// A plan, configuration, gain or command vector has the wrong number of joints.
    #[error("{what} has {found} joints, the robot has {expected} active joints")]
    Length {
        what: &'static str,
        expected: usize,
        found: usize,
    },
    /// An input value is not finite.
    #[error("{what} is not finite")]
    NotFinite { what: String },
    /// The simulated duration is not positive and finite.
    #[error("t_end = {0} s must be positive and finite")]
    Duration(f64),
    /// The run would record more than [`MAX_SAMPLES`] samples (split it).
    #[error("t_end / output_dt = {samples} samples, more than the limit of {limit}")]
    TooLong { samples: f64, limit: usize },
    /// Servo gains or commands are unusable (too short, wrong period, not finite).
    #[error("servo commands: {0}")]
    Commands(String),
    /// The Newton solve of the starting equilibrium failed.
    #[error(
        "no static equilibrium found for the start (residual {residual:.3e} N·m after {iterations} Newton iterations)"
    )]
    Equilibrium { residual: f64, iterations: usize },
    /// The run blew up: non-finite state, or a coupling residual or reducer deflection
    /// beyond [`VpmSettings::max_coupling_residual`] / [`VpmSettings::max_deflection`].
    #[error("simulation diverged at t = {time:.6} s, joint '{joint}': {reason}")]
    Diverged {
        time: f64,
        joint: String,
        reason: String,
    },
    /// The progress callback returned `false`.
    #[error("cancelled by the progress callback at t = {time:.6} s")]
    Cancelled { time: f64 },
}

/// How the reducer spring-damper torque reaches rapier (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SpringScheme {
    /// Harness-computed `T_l` from the start-of-step state, applied as a torque pair.
    Explicit,
    /// rapier's implicit joint spring and damping (backward Euler), torque recomputed from
    /// the post-step state.
    Implicit,
}

/// Numerical settings of the virtual prototype.
#[derive(Debug, Clone, PartialEq)]
pub struct VpmSettings {
    /// Output (sample) period, s. Default 1 ms, the paper's sampling period (Sec. 5.2).
    pub output_dt: f64,
    /// Internal steps per output period; the internal step is `h = output_dt / substeps`
    /// (default 2: h = 0.5 ms). Each is one rapier step; the harness updates the reducer
    /// torques and the rotors once per internal step.
    pub substeps: usize,
    /// PGS iterations per rapier step (`num_internal_pgs_iterations`); they drive the
    /// coupling residual down (rapier cold-starts them every step).
    pub pgs_iterations: usize,
    /// Reducer torque scheme (default `Explicit`).
    pub spring: SpringScheme,
    /// Simulate the drive file's motor friction (viscous + Coulomb, motor side; default
    /// on).
    pub friction: bool,
    /// Armature, kg·m², given to every DoF whose body has no mass of its own (so that the
    /// mass matrix stays regular; default 3). Its exact effect:
    /// [`VirtualPrototype::regularisation`].
    pub regularisation_armature: f64,
    /// Cancel the regularisation's effect on the constrained dynamics exactly (default on)
    /// by a negative armature `-a c^2 / c_i^2` on the DoF `i` that follows the same active
    /// joint (`q = c theta + offset`) with the largest tree Schur inertia, so that
    /// `S^T diag(armature) S = 0`. Skipped when that would soften the tree mass matrix by
    /// more than a factor 2.
    pub compensate_regularisation: bool,
    /// Divergence threshold on any coupling residual, rad (default 0.05).
    pub max_coupling_residual: f64,
    /// Divergence threshold on any reducer deflection `|theta_m / I - theta_l|`, rad
    /// (default 0.05, about 100x the static deflection of the shipped drives).
    pub max_deflection: f64,
}

impl Default for VpmSettings {
    fn default() -> Self {
        VpmSettings {
            output_dt: 1e-3,
            substeps: 2,
            pgs_iterations: 30,
            spring: SpringScheme::Explicit,
            friction: true,
            regularisation_armature: 3.0,
            compensate_regularisation: true,
            max_coupling_residual: 0.05,
            max_deflection: 0.05,
        }
    }
}

impl VpmSettings {
    /// Internal step, s.
    pub fn internal_dt(&self) -> f64 {
        self.output_dt / self.substeps as f64
    }

    fn validate(&self) -> Result<(), VpmError> {
        let pos = |what: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(VpmError::Settings {
                    what,
                    value: v,
                    requirement: "positive and finite",
                })
            }
        };
        pos("output_dt", self.output_dt)?;
        pos("max_coupling_residual", self.max_coupling_residual)?;
        pos("max_deflection", self.max_deflection)?;
        for (what, v) in [
            ("substeps", self.substeps),
            ("pgs_iterations", self.pgs_iterations),
        ] {
            if v == 0 {
                return Err(VpmError::Settings {
                    what,
                    value: 0.0,
                    requirement: "at least 1",
                });
            }
        }
        if !(self.regularisation_armature.is_finite() && self.regularisation_armature >= 0.0) {
            return Err(VpmError::Settings {
                what: "regularisation_armature",
                value: self.regularisation_armature,
                requirement: "finite and >= 0",
            });
        }
        Ok(())
    }
}

/// PD gains of the motor position loop, **motor side**, one per active joint.
#[derive(Debug, Clone, PartialEq)]
pub struct ServoGains {
    /// N·m/rad (motor angle)
    pub kp: Vec<f64>,
    /// N·m·s/rad (motor angle)
    pub kd: Vec<f64>,
    /// Clamp `T_m` to each drive's `torque_limit`.
    pub saturate: bool,
}

impl ServoGains {
    /// Gains for a closed-loop bandwidth `hz` and damping ratio `zeta` of the rotor with
    /// the link's rigid inertia reflected to the motor, `J = J_m + M_jj / I^2`, where
    /// `m_jj` is a representative diagonal of the link-side mass matrix (kg·m²; missing
    /// entries count as 0): `kp = J (2 pi hz)^2`, `kd = 2 zeta J (2 pi hz)`. No saturation.
    pub fn from_bandwidth(drives: &Drives, m_jj: &[f64], hz: f64, zeta: f64) -> Self {
        let w = 2.0 * std::f64::consts::PI * hz;
        let j: Vec<f64> = drives
            .drives
            .iter()
            .enumerate()
            .map(|(k, d)| {
                d.rotor_inertia + m_jj.get(k).copied().unwrap_or(0.0) / (d.ratio * d.ratio)
            })
            .collect();
        ServoGains {
            kp: j.iter().map(|j| j * w * w).collect(),
            kd: j.iter().map(|j| 2.0 * zeta * j * w).collect(),
            saturate: false,
        }
    }
}

/// Motor commands sampled at a fixed period (zero-order hold), **motor side**:
/// sample `k` holds on `[k period, (k+1) period)`. `[k][joint]` indexing. A run of
/// `N` output periods needs the samples up to `N output_dt` inclusive; the period must be
/// a multiple of the internal step.
#[derive(Debug, Clone, PartialEq)]
pub struct ServoCommands {
    /// Command period, s (1 ms for the paper's controller).
    pub period: f64,
    /// Motor angle reference, rad (motor shaft: `I` times the link angle).
    pub theta_m_ref: Vec<Vec<f64>>,
    /// Motor rate reference, rad/s.
    pub dtheta_m_ref: Vec<Vec<f64>>,
    /// Feedforward motor torque, N·m, motor side.
    pub torque_ff: Vec<Vec<f64>>,
}

impl ServoCommands {
    /// Commands that follow `plan` with the rigid model's motor torque as feedforward:
    /// `theta_m_ref = I theta`, `dtheta_m_ref = I dtheta`,
    /// `T_ff = J_m I ddtheta + tau_rdm(theta, dtheta, ddtheta) / I` (motor side), sampled at
    /// `k period` for `k = 0..=ceil(t_end / period)`.
    pub fn from_plan(
        plan: &dyn Trajectory,
        drives: &Drives,
        rdm: &Rdm,
        period: f64,
        t_end: f64,
    ) -> Result<Self, VpmError> {
        if !(period.is_finite() && period > 0.0) {
            return Err(VpmError::Commands(format!(
                "period {period} s must be positive and finite"
            )));
        }
        if !(t_end.is_finite() && t_end > 0.0) {
            return Err(VpmError::Duration(t_end));
        }
        let n = drives.len();
        for (what, found) in [("the plan", plan.n()), ("the RDM", rdm.n())] {
            if found != n {
                return Err(VpmError::Length {
                    what,
                    expected: n,
                    found,
                });
            }
        }
        let count = (t_end / period - 1e-9).ceil() as usize + 1;
        let mut out = ServoCommands {
            period,
            theta_m_ref: Vec::with_capacity(count),
            dtheta_m_ref: Vec::with_capacity(count),
            torque_ff: Vec::with_capacity(count),
        };
        let (mut q, mut dq, mut ddq) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for k in 0..count {
            plan.eval(k as f64 * period, &mut q, &mut dq, &mut ddq);
            let tau = rdm.inverse_dynamics(&q, &dq, &ddq);
            let d = &drives.drives;
            out.theta_m_ref
                .push((0..n).map(|j| d[j].ratio * q[j]).collect());
            out.dtheta_m_ref
                .push((0..n).map(|j| d[j].ratio * dq[j]).collect());
            out.torque_ff.push(
                (0..n)
                    .map(|j| d[j].rigid_motor_torque(ddq[j], tau[j]))
                    .collect(),
            );
        }
        Ok(out)
    }
}

/// How the active joints are driven (see the module doc).
#[derive(Debug, Clone, PartialEq)]
pub enum DriveMode {
    /// Ideal motor position servo: `theta_m(t) = I theta_plan(t)`.
    PrescribedMotor,
    /// PD + feedforward loop on the motor shaft, zero-order hold at `commands.period`. The
    /// commands alone drive the run (the start is the equilibrium under the first
    /// command); the plan passed to `simulate` is only checked for its joint count.
    Servo {
        gains: ServoGains,
        commands: ServoCommands,
    },
    /// No drive: links start at `plan(0)`, `dplan(0)` and move under gravity alone.
    Passive,
}

/// One output sample. Vectors over active joints unless said otherwise.
#[derive(Debug, Clone, PartialEq)]
pub struct VpmSample {
    /// s
    pub time: f64,
    /// Link angles, active (paper) coordinates, rad.
    pub theta_l: Vec<f64>,
    /// Link rates, rad/s.
    pub dtheta_l: Vec<f64>,
    /// Motor angle, rad, motor shaft (`I` times a link angle). 0 in passive mode.
    pub theta_m: Vec<f64>,
    /// Motor rate, rad/s.
    pub dtheta_m: Vec<f64>,
    /// Motor acceleration, rad/s² (over the step that starts here).
    pub ddtheta_m: Vec<f64>,
    /// Reducer torque `T_l`, N·m, **link side** (applied to the link on the next step).
    pub spring_torque: Vec<f64>,
    /// Motor torque `T_m`, N·m, **motor side**.
    pub motor_torque: Vec<f64>,
    /// Motor friction torque `T_f`, N·m, **motor side** (opposes the rotor; 0 if off).
    pub friction_torque: Vec<f64>,
    /// Motor power `T_m dtheta_m`, W.
    pub motor_power: Vec<f64>,
    /// `|q_f - multiplier q_leader - offset|` of every coupling, rad
    /// ([`VirtualPrototype::coupling_names`]).
    pub coupling_residual: Vec<f64>,
    /// Value of every joint of the description (0 for fixed joints), as simulated.
    pub joint_positions: Vec<f64>,
    /// Link kinetic energy (with the regularisation armature), J.
    pub kinetic_energy: f64,
    /// Gravitational potential energy of the links, `sum m g z_com`, J.
    pub potential_energy: f64,
    /// Reducer spring energy `sum K D^2 / 2`, J.
    pub spring_energy: f64,
    /// Rotor kinetic energy `sum J_m dtheta_m^2 / 2`, J.
    pub rotor_energy: f64,
}

/// Summary of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct VpmSummary {
    /// Largest coupling residual over all samples and couplings, rad.
    pub max_coupling_residual: f64,
    /// Index of that coupling in [`VirtualPrototype::coupling_names`].
    pub worst_coupling: usize,
    /// Equation (23), negative power counted, J (all joints).
    pub energy_signed: f64,
    /// Equation (23) with `max(P, 0)`, J (all joints).
    pub energy_positive: f64,
    /// Per joint, J.
    pub energy_signed_per_joint: Vec<f64>,
    /// Per joint, J.
    pub energy_positive_per_joint: Vec<f64>,
    /// Exact motor work `sum T_m dtheta_m h` over internal steps, per joint, J.
    pub motor_work: Vec<f64>,
    /// Peak `|T_m|`, N·m, motor side, per joint.
    pub peak_motor_torque: Vec<f64>,
    /// Peak `|T_l|`, N·m, link side, per joint.
    pub peak_spring_torque: Vec<f64>,
    /// Peak `|theta_m / I - theta_l|`, rad, per joint.
    pub peak_deflection: Vec<f64>,
    /// Internal steps taken.
    pub internal_steps: usize,
    /// Wall-clock time of the run, s.
    pub wall_time: f64,
}

/// The result of [`VirtualPrototype::simulate`].
#[derive(Debug, Clone, PartialEq)]
pub struct VpmRecord {
    /// Names of the active joints (order of every per-joint vector).
    pub active_names: Vec<String>,
    /// Names of the couplings (the follower joints).
    pub coupling_names: Vec<String>,
    /// Sample period, s.
    pub output_dt: f64,
    /// Samples at `k output_dt`, `k = 0..=N`.
    pub samples: Vec<VpmSample>,
    pub summary: VpmSummary,
}

impl VpmRecord {
    /// One per-joint series, e.g. `record.series(|s| &s.spring_torque, 1)`.
    pub fn series(&self, field: impl Fn(&VpmSample) -> &Vec<f64>, joint: usize) -> Vec<f64> {
        self.samples.iter().map(|s| field(s)[joint]).collect()
    }

    /// Sample times, s.
    pub fn times(&self) -> Vec<f64> {
        self.samples.iter().map(|s| s.time).collect()
    }
}

/// The exact effect of the regularisation on the active coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct Regularisation {
    /// Description joints that received the armature.
    pub joints: Vec<String>,
    /// Armature per regularised DoF, kg·m².
    pub armature: f64,
    /// Compensating (negative) armatures, kg·m², by joint (empty if not compensated).
    pub compensation: Vec<(String, f64)>,
    /// `S^T diag(armature) S`, kg·m², added to the active-coordinate mass matrix (no
    /// gravity, no Coriolis terms: the armature is a constant generalized inertia).
    pub delta_mass_matrix: DMatrix<f64>,
}

/// Drive parameters as used here (checked copies of [`crate::drives::Drive`]).
#[derive(Debug, Clone)]
struct DriveParams {
    jm: f64,
    k: f64,
    b: f64,
    ratio: f64,
    limit: f64,
    fv: f64,
    fc: f64,
}

/// A movable joint of the description as a rapier DoF.
#[derive(Debug, Clone)]
struct DofInfo {
    /// Description joint index.
    joint: usize,
    /// Child body (rapier handle) and its multibody link id.
    body: RigidBodyHandle,
    link_id: usize,
    /// Parent body handle.
    parent: RigidBodyHandle,
    /// Index in the generalized vectors.
    assembly: usize,
    /// Resolved coordinate `q = coeff theta[active] + offset`.
    active: usize,
    coeff: f64,
    offset: f64,
}

#[derive(Debug, Clone)]
struct BodyInfo {
    handle: RigidBodyHandle,
    /// Multibody link id (None for the fixed base).
    link_id: Option<usize>,
    mass: f64,
    com: Vector3,
    /// Inertia about the COM, body axes.
    inertia: Matrix3<f64>,
}

type Vector3 = nalgebra::Vector3<f64>;

#[derive(Debug, Clone)]
struct CouplingInfo {
    name: String,
    leader: usize,
    follower: usize,
    coeff: f64,
    offset: f64,
}

/// The virtual prototype. Build once, simulate many runs (each run resets the state).
pub struct VirtualPrototype {
    file: String,
    active_names: Vec<String>,
    /// Names of all description joints.
    joint_names: Vec<String>,
    n_joints: usize,
    settings: VpmSettings,
    drives: Vec<DriveParams>,
    pipeline: PhysicsPipeline,
    islands: IslandManager,
    broad_phase: BroadPhaseBvh,
    narrow_phase: NarrowPhase,
    bodies: RigidBodySet,
    colliders: ColliderSet,
    impulse_joints: ImpulseJointSet,
    multibody_joints: MultibodyJointSet,
    soft_bodies: SoftBodySet,
    ccd: CCDSolver,
    params: IntegrationParameters,
    mb: MultibodyIndex,
    dofs: Vec<DofInfo>,
    /// Active coordinate -> index into `dofs`.
    active_dof: Vec<usize>,
    body_info: Vec<BodyInfo>,
    /// Description link -> (index into `body_info`, pose in that body).
    link_body: Vec<(usize, Isometry3<f64>)>,
    couplings: Vec<CouplingInfo>,
    armature: Vec<f64>,
    /// Indices (into `dofs`) of the regularised DoFs.
    regularised: Vec<usize>,
    /// Scratch.
    q: Vec<f64>,
    v: Vec<f64>,
}

impl std::fmt::Debug for VirtualPrototype {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VirtualPrototype")
            .field("file", &self.file)
            .field("active", &self.active_names)
            .field("dofs", &self.dofs.len())
            .field("couplings", &self.couplings.len())
            .field("settings", &self.settings)
            .finish()
    }
}

fn to_pose(iso: &Isometry3<f64>) -> Pose {
    let t = iso.translation.vector;
    let q = iso.rotation.quaternion();
    Pose::from_parts(
        DVec3::new(t.x, t.y, t.z),
        DQuat::from_xyzw(q.i, q.j, q.k, q.w).normalize(),
    )
}

fn to_iso(p: &Pose) -> Isometry3<f64> {
    let t = p.translation;
    let r = p.rotation;
    Isometry3::from_parts(
        Translation3::new(t.x, t.y, t.z),
        UnitQuaternion::from_quaternion(Quaternion::new(r.w, r.x, r.y, r.z)),
    )
}

fn v3(v: Vector3) -> DVec3 {
    DVec3::new(v.x, v.y, v.z)
}

fn m3(m: &Matrix3<f64>) -> DMat3 {
    // glam matrices are column major
    DMat3::from_cols(
        DVec3::new(m[(0, 0)], m[(1, 0)], m[(2, 0)]),
        DVec3::new(m[(0, 1)], m[(1, 1)], m[(2, 1)]),
        DVec3::new(m[(0, 2)], m[(1, 2)], m[(2, 2)]),
    )
}

/// Per-run drive state and bookkeeping.
struct RunState {
    /// Motor angle and rate, rad, rad/s.
    theta_m: Vec<f64>,
    dtheta_m: Vec<f64>,
    /// Held servo torque, N·m.
    t_hold: Vec<f64>,
}

impl StepInputs {
    fn new(n: usize) -> Self {
        StepInputs {
            theta_l: vec![0.0; n],
            dtheta_l: vec![0.0; n],
            t_l: vec![0.0; n],
            t_m: vec![0.0; n],
            t_f: vec![0.0; n],
            ddtheta_m: vec![0.0; n],
            theta_m_next: vec![0.0; n],
            dtheta_m_next: vec![0.0; n],
        }
    }
}

/// What acts over one internal step, computed at its start.
struct StepInputs {
    theta_l: Vec<f64>,
    dtheta_l: Vec<f64>,
    t_l: Vec<f64>,
    t_m: Vec<f64>,
    t_f: Vec<f64>,
    ddtheta_m: Vec<f64>,
    /// Motor state at the end of the step.
    theta_m_next: Vec<f64>,
    dtheta_m_next: Vec<f64>,
}

impl VirtualPrototype {
    /// Build the multibody from `desc` and attach `drives` (one per active joint).
    pub fn new(
        desc: &Description,
        drives: &Drives,
        settings: &VpmSettings,
    ) -> Result<Self, VpmError> {
        settings.validate()?;
        desc.require_inertials()?;
        let file = desc.file.clone();
        let n = desc.n_active();
        if drives.len() != n {
            return Err(VpmError::DriveCount {
                file: drives.file.clone(),
                expected: n,
                found: drives.len(),
            });
        }
        let mut dparams = Vec::with_capacity(n);
        for d in &drives.drives {
            let check = |what: &'static str, v: f64, allow_zero: bool| {
                if v.is_finite() && (v > 0.0 || (allow_zero && v == 0.0)) {
                    Ok(v)
                } else {
                    Err(VpmError::Drive {
                        file: drives.file.clone(),
                        joint: d.joint.clone(),
                        what,
                        value: v,
                        requirement: if allow_zero {
                            "finite and >= 0"
                        } else {
                            "positive and finite"
                        },
                    })
                }
            };
            dparams.push(DriveParams {
                jm: check("rotor_inertia", d.rotor_inertia, false)?,
                k: check("reducer_stiffness", d.stiffness, false)?,
                b: check("reducer_damping", d.damping, true)?,
                ratio: check("reduction_ratio", d.ratio, false)?,
                limit: check("motor_torque_limit", d.torque_limit, false)?,
                fv: check("friction_viscous", d.friction_viscous, true)?,
                fc: check("friction_coulomb", d.friction_coulomb, true)?,
            });
        }
        for j in &desc.joints {
            if j.kind == JointKind::Prismatic {
                return Err(VpmError::Prismatic {
                    file: file.clone(),
                    joint: j.name.clone(),
                });
            }
        }

        // Bodies: the root and everything fixed to it is body 0; every movable joint's
        // child starts a body; fixed children merge into their parent's body.
        let nl = desc.links.len();
        let mut link_body: Vec<Option<(usize, Isometry3<f64>)>> = vec![None; nl];
        link_body[desc.root] = Some((0, Isometry3::identity()));
        // body -> (parent body, joint frame in parent body, description joint)
        let mut body_joint: Vec<Option<(usize, Isometry3<f64>, usize)>> = vec![None];
        let malformed = |joint: &str, reason: &'static str| VpmError::Build {
            file: file.clone(),
            joint: joint.to_string(),
            reason,
        };
        for (k, j) in desc.joints.iter().enumerate() {
            let Some((pb, ppose)) = link_body.get(j.parent).copied().flatten() else {
                return Err(malformed(&j.name, "joints are not in topological order"));
            };
            if j.child >= nl {
                return Err(malformed(&j.name, "child link index out of range"));
            }
            if j.kind == JointKind::Fixed {
                link_body[j.child] = Some((pb, ppose * j.origin));
            } else {
                let b = body_joint.len();
                body_joint.push(Some((pb, ppose * j.origin, k)));
                link_body[j.child] = Some((b, Isometry3::identity()));
            }
        }
        let Some(link_body) = link_body.into_iter().collect::<Option<Vec<_>>>() else {
            return Err(malformed("", "a link is not reached from the root"));
        };
        let nb = body_joint.len();
        let mut params = vec![InertialParams::zero(); nb];
        for (l, link) in desc.links.iter().enumerate() {
            if let Some(i) = link.inertial {
                let (b, pose) = link_body[l];
                let p = InertialParams::from_com(i.mass, i.com, i.inertia).transformed(&pose);
                params[b] = params[b].add(&p);
            }
        }

        let mut bodies = RigidBodySet::new();
        let mut multibody_joints = MultibodyJointSet::new();
        let mut body_info: Vec<BodyInfo> = Vec::with_capacity(nb);
        for (b, p) in params.iter().enumerate() {
            let (com, inertia) = if p.mass > 0.0 {
                let c = p.h / p.mass;
                let ic = p.i_o - p.mass * (Matrix3::identity() * c.dot(&c) - c * c.transpose());
                let ic = 0.5 * (ic + ic.transpose());
                // rapier inverts the principal moments one by one and then the whole inverse
                // inertia, so a zero principal moment (a point mass or a thin rod) would zero
                // all of them: floor the moments at 1e-12 of the largest (or 1e-12 kg·m²).
                let eig = nalgebra::SymmetricEigen::new(ic);
                let max = eig.eigenvalues.max().max(0.0);
                let floor = (1e-12 * max).max(1e-12);
                let ev = eig.eigenvalues.map(|x| x.max(floor));
                let ic =
                    eig.eigenvectors * Matrix3::from_diagonal(&ev) * eig.eigenvectors.transpose();
                (c, 0.5 * (ic + ic.transpose()))
            } else {
                (Vector3::zeros(), Matrix3::zeros())
            };
            let builder = if b == 0 {
                RigidBodyBuilder::fixed()
            } else {
                let mut rb = RigidBodyBuilder::dynamic().can_sleep(false);
                if p.mass > 0.0 {
                    rb = rb.additional_mass_properties(MassProperties::with_inertia_matrix(
                        v3(com),
                        p.mass,
                        m3(&inertia),
                    ));
                }
                rb
            };
            let handle = bodies.insert(builder.build());
            body_info.push(BodyInfo {
                handle,
                link_id: None,
                mass: p.mass,
                com,
                inertia,
            });
        }
        let colliders = ColliderSet::new();
        for bi in &body_info {
            bodies[bi.handle].recompute_mass_properties_from_colliders(&colliders);
        }
        // Joints, in topological order (the bodies were created in that order).
        let mut joint_dof = vec![None; desc.joints.len()];
        let mut dofs: Vec<DofInfo> = Vec::new();
        for (b, bj) in body_joint.iter().enumerate().skip(1) {
            let Some((pb, frame, k)) = *bj else {
                return Err(malformed("", "a body without a joint"));
            };
            let j = &desc.joints[k];
            let axis = DVec3::new(j.axis.x, j.axis.y, j.axis.z).normalize();
            let basis = Pose::from_rotation(DQuat::from_rotation_arc(DVec3::X, axis));
            let joint = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
                .local_frame1(to_pose(&frame) * basis)
                .local_frame2(basis)
                .contacts_enabled(false)
                .build();
            let parent = body_info[pb].handle;
            let child = body_info[b].handle;
            if multibody_joints
                .insert(parent, child, joint, true)
                .is_none()
            {
                return Err(VpmError::Build {
                    file: file.clone(),
                    joint: j.name.clone(),
                    reason: "MultibodyJointSet::insert returned None",
                });
            }
            let Some(d) = j.dof.filter(|d| d.active < n) else {
                return Err(malformed(
                    &j.name,
                    "movable joint without a resolved coordinate",
                ));
            };
            joint_dof[k] = Some(dofs.len());
            dofs.push(DofInfo {
                joint: k,
                body: child,
                link_id: 0,
                parent,
                assembly: 0,
                active: d.active,
                coeff: d.coeff,
                offset: d.offset,
            });
        }
        let Some(first) = dofs.first() else {
            return Err(VpmError::Build {
                file: file.clone(),
                joint: String::new(),
                reason: "the description has no movable joint",
            });
        };
        let mb = multibody_joints
            .rigid_body_link(first.body)
            .map(|l| l.multibody)
            .ok_or_else(|| VpmError::Build {
                file: file.clone(),
                joint: desc.joints[first.joint].name.clone(),
                reason: "body is not in a multibody",
            })?;
        // Collapse the fixed root now, so that the per-DoF vectors have their final layout.
        {
            let m = multibody_joints
                .get_multibody_mut(mb)
                .expect("multibody exists");
            m.forward_kinematics(&bodies, true);
            m.update_rigid_bodies(&mut bodies, true);
        }
        for d in dofs.iter_mut() {
            let lid = *multibody_joints
                .rigid_body_link(d.body)
                .ok_or_else(|| VpmError::Build {
                    file: file.clone(),
                    joint: desc.joints[d.joint].name.clone(),
                    reason: "body is not in a multibody",
                })?;
            if lid.multibody != mb {
                return Err(VpmError::Build {
                    file: file.clone(),
                    joint: desc.joints[d.joint].name.clone(),
                    reason: "the tree split into several multibodies",
                });
            }
            d.link_id = lid.id;
        }
        for bi in body_info.iter_mut().skip(1) {
            bi.link_id = multibody_joints.rigid_body_link(bi.handle).map(|l| l.id);
        }
        let m = multibody_joints
            .get_multibody_mut(mb)
            .expect("multibody exists");
        if m.ndofs() != dofs.len() {
            return Err(VpmError::Build {
                file: file.clone(),
                joint: String::new(),
                reason: "unexpected number of DoFs after the root collapse",
            });
        }
        for d in dofs.iter_mut() {
            d.assembly = m.link(d.link_id).expect("link exists").assembly_id();
        }
        // Damping off (rapier's default is 0.1 on every revolute DoF), regularisation.
        let mut armature = vec![0.0; dofs.len()];
        let mut regularised = Vec::new();
        for i in 0..dofs.len() {
            let d = &dofs[i];
            let b = link_body[desc.joints[d.joint].child].0;
            if body_info[b].mass <= 0.0 {
                let a = settings.regularisation_armature;
                armature[i] += a;
                regularised.push(i);
            }
        }
        m.damping_mut().fill(0.0);
        m.frictions_mut().fill(0.0);
        for (i, d) in dofs.iter().enumerate() {
            m.armature_mut()[d.assembly] = armature[i];
        }
        // Couplings: one per mimic joint, with its direct leader.
        let mut couplings = Vec::new();
        for (k, j) in desc.joints.iter().enumerate() {
            let Some(mm) = j.mimic else { continue };
            let (Some(f), Some(l)) = (joint_dof[k], joint_dof.get(mm.leader).copied().flatten())
            else {
                return Err(malformed(
                    &j.name,
                    "mimic joint or its leader is not movable",
                ));
            };
            m.add_dof_coupling(MultibodyDofCoupling {
                link1: dofs[l].link_id,
                dof1: 0,
                axis1: 3,
                link2: dofs[f].link_id,
                dof2: 0,
                axis2: 3,
                coeff: mm.multiplier,
                offset: mm.offset,
            });
            couplings.push(CouplingInfo {
                name: j.name.clone(),
                leader: l,
                follower: f,
                coeff: mm.multiplier,
                offset: mm.offset,
            });
        }
        let Some(active_dof) = desc
            .active
            .iter()
            .map(|&k| joint_dof.get(k).copied().flatten())
            .collect::<Option<Vec<usize>>>()
        else {
            return Err(malformed("", "an active joint is not movable"));
        };

        let params = IntegrationParameters {
            dt: settings.internal_dt(),
            // One rapier substep per internal step: the harness must update the reducer
            // torque (explicit) or the spring's rest angle (implicit) at every substep.
            num_solver_iterations: 1,
            num_internal_pgs_iterations: settings.pgs_iterations,
            // No colliders: nothing for CCD to do.
            max_ccd_substeps: 0,
            ..IntegrationParameters::default()
        };
        let ndofs = dofs.len();
        let mut vpm = VirtualPrototype {
            file,
            active_names: desc.active_names().iter().map(|s| s.to_string()).collect(),
            joint_names: desc.joints.iter().map(|j| j.name.clone()).collect(),
            n_joints: desc.joints.len(),
            settings: settings.clone(),
            drives: dparams,
            pipeline: PhysicsPipeline::new(),
            islands: IslandManager::new(),
            broad_phase: BroadPhaseBvh::new(),
            narrow_phase: NarrowPhase::new(),
            bodies,
            colliders,
            impulse_joints: ImpulseJointSet::new(),
            multibody_joints,
            soft_bodies: SoftBodySet::new(),
            ccd: CCDSolver::new(),
            params,
            mb,
            dofs,
            active_dof,
            body_info,
            link_body,
            couplings,
            armature,
            regularised,
            q: vec![0.0; ndofs],
            v: vec![0.0; ndofs],
        };
        // The mass matrix must be regular in a representative configuration.
        let theta0: Vec<f64> = desc.mid_range();
        vpm.set_configuration(&theta0)?;
        vpm.check_regular(&theta0)?;
        if settings.compensate_regularisation && !vpm.regularised.is_empty() {
            vpm.compensate(&theta0)?;
        }
        Ok(vpm)
    }

    /// Names of the active joints.
    pub fn active_names(&self) -> &[String] {
        &self.active_names
    }

    /// Names of the couplings (their follower joints), the order of
    /// [`VpmSample::coupling_residual`].
    pub fn coupling_names(&self) -> Vec<String> {
        self.couplings.iter().map(|c| c.name.clone()).collect()
    }

    /// The settings in use.
    pub fn settings(&self) -> &VpmSettings {
        &self.settings
    }

    /// The regularisation and its exact effect on the active mass matrix.
    pub fn regularisation(&self) -> Regularisation {
        let n = self.active_names.len();
        let mut dm = DMatrix::zeros(n, n);
        for (i, d) in self.dofs.iter().enumerate() {
            dm[(d.active, d.active)] += self.armature[i] * d.coeff * d.coeff;
        }
        Regularisation {
            joints: self
                .regularised
                .iter()
                .map(|&i| self.joint_names[self.dofs[i].joint].clone())
                .collect(),
            armature: self.settings.regularisation_armature,
            compensation: self
                .dofs
                .iter()
                .zip(&self.armature)
                .filter(|(_, a)| **a < 0.0)
                .map(|(d, a)| (self.joint_names[d.joint].clone(), *a))
                .collect(),
            delta_mass_matrix: dm,
        }
    }

    /// Error unless the tree mass matrix (with armature) at `theta` is positive definite.
    fn check_regular(&mut self, theta: &[f64]) -> Result<DMatrix<f64>, VpmError> {
        self.set_configuration(theta)?;
        let mt = self.tree_mass_matrix();
        let eig = nalgebra::SymmetricEigen::new(mt.clone()).eigenvalues;
        let (min, max) = (eig.min(), eig.max());
        if !(min > 1e-9 * max.max(1e-300)) {
            return Err(VpmError::Singular {
                file: self.file.clone(),
                theta: theta.to_vec(),
                min_eigenvalue: min,
            });
        }
        Ok(mt)
    }

    /// Cancel the regularisation in the constrained dynamics: for each regularised DoF
    /// (armature `a`, `q = c theta_k + o`) put `-a c^2 / c_i^2` on the DoF `i` that
    /// follows the same `theta_k` and has the largest tree Schur inertia
    /// `1 / (M^-1)_ii`. Kept only if `sum_i |d_i| (M^-1)_ii <= 1/2` (which bounds the
    /// softening of the tree mass matrix to a factor 2, so it stays positive definite).
    fn compensate(&mut self, theta: &[f64]) -> Result<(), VpmError> {
        let mt = self.check_regular(theta)?;
        let Some(mi) = mt.try_inverse() else {
            return Ok(());
        };
        let mut delta = vec![0.0; self.dofs.len()];
        for &r in &self.regularised {
            let d = &self.dofs[r];
            let best = (0..self.dofs.len())
                .filter(|&i| i != r && !self.regularised.contains(&i))
                .filter(|&i| self.dofs[i].active == d.active && self.dofs[i].coeff != 0.0)
                .max_by(|&a, &b| (1.0 / mi[(a, a)]).total_cmp(&(1.0 / mi[(b, b)])));
            let Some(i) = best else { continue };
            let ci = self.dofs[i].coeff;
            delta[i] -= self.armature[r] * d.coeff * d.coeff / (ci * ci);
        }
        let bound: f64 = (0..delta.len()).map(|i| delta[i].abs() * mi[(i, i)]).sum();
        if bound > 0.5 {
            return Ok(());
        }
        for i in 0..delta.len() {
            self.armature[i] += delta[i];
        }
        let pairs: Vec<(usize, f64)> = self
            .dofs
            .iter()
            .zip(&self.armature)
            .map(|(d, a)| (d.assembly, *a))
            .collect();
        let mb = self.multibody_mut();
        for (asm, a) in pairs {
            mb.armature_mut()[asm] = a;
        }
        self.check_regular(theta)?;
        Ok(())
    }

    fn multibody(&self) -> &rapier3d_f64::dynamics::Multibody {
        self.multibody_joints
            .get_multibody(self.mb)
            .expect("multibody exists")
    }

    fn multibody_mut(&mut self) -> &mut rapier3d_f64::dynamics::Multibody {
        self.multibody_joints
            .get_multibody_mut(self.mb)
            .expect("multibody exists")
    }

    /// Current value of DoF `d`.
    fn q_of(&self, d: usize) -> f64 {
        self.multibody()
            .link(self.dofs[d].link_id)
            .expect("link exists")
            .joint()
            .coords()[3]
    }

    /// All DoF positions and velocities (order of `self.dofs`).
    fn snapshot(&mut self) -> (Vec<f64>, Vec<f64>) {
        self.read_state();
        (self.q.clone(), self.v.clone())
    }

    /// Read all DoF positions and velocities into `self.q`, `self.v`.
    fn read_state(&mut self) {
        let mb = self
            .multibody_joints
            .get_multibody(self.mb)
            .expect("multibody exists");
        let vel = mb.generalized_velocity();
        for (i, d) in self.dofs.iter().enumerate() {
            self.q[i] = mb.link(d.link_id).expect("link exists").joint().coords()[3];
            self.v[i] = vel[d.assembly];
        }
    }

    /// Set every DoF from active coordinates and rates (couplings exact), update poses.
    fn write_state(&mut self, theta: &[f64], dtheta: &[f64]) {
        let q: Vec<f64> = self
            .dofs
            .iter()
            .map(|d| d.coeff * theta[d.active] + d.offset)
            .collect();
        let v: Vec<f64> = self
            .dofs
            .iter()
            .map(|d| d.coeff * dtheta[d.active])
            .collect();
        self.write_dofs(&q, &v);
    }

    /// Set every DoF (order of `self.dofs`), update poses, clear applied torques.
    fn write_dofs(&mut self, q: &[f64], v: &[f64]) {
        let mb = self
            .multibody_joints
            .get_multibody_mut(self.mb)
            .expect("multibody exists");
        for (i, d) in self.dofs.iter().enumerate() {
            let link = mb.link_mut(d.link_id).expect("link exists");
            let cur = link.joint.coords()[3];
            link.joint.apply_displacement(&[q[i] - cur]);
            mb.generalized_velocity_mut()[d.assembly] = v[i];
        }
        mb.forward_kinematics(&self.bodies, false);
        mb.update_rigid_bodies(&mut self.bodies, true);
        for bi in &self.body_info {
            let rb = &mut self.bodies[bi.handle];
            rb.reset_torques(false);
            rb.reset_forces(false);
        }
    }

    /// Start at rest at `theta_l` with the couplings already carrying the small drift
    /// that rapier's coupling solve settles to under the static load (PGS is cold-started
    /// every step and leaves a steady residual of order 1e-6 rad). Starting with exact
    /// couplings instead makes the first step slip by that residual, a start-up transient
    /// of a few N·m. The drift is read from [`PRELOAD_PASSES`] trial steps, each from the
    /// state at rest preloaded with the previous estimate (active joints exact).
    fn start_at_rest(&mut self, theta_l: &[f64], theta_m: &[f64], implicit: bool) {
        let n = theta_l.len();
        self.write_state(theta_l, &vec![0.0; n]);
        let mut inputs = StepInputs::new(n);
        inputs.theta_l.copy_from_slice(theta_l);
        inputs.theta_m_next.copy_from_slice(theta_m);
        for j in 0..n {
            let d = &self.drives[j];
            inputs.t_l[j] = d.k * (theta_m[j] / d.ratio - theta_l[j]);
        }
        let rs = RunState {
            theta_m: theta_m.to_vec(),
            dtheta_m: vec![0.0; n],
            t_hold: vec![0.0; n],
        };
        let exact: Vec<f64> = self
            .dofs
            .iter()
            .map(|d| d.coeff * theta_l[d.active] + d.offset)
            .collect();
        let zero = vec![0.0; exact.len()];
        let mut q = exact.clone();
        for _ in 0..PRELOAD_PASSES {
            self.apply_drive_torques(&inputs, &rs, implicit);
            self.rapier_step();
            self.read_state();
            let drift: Vec<f64> = self
                .couplings
                .iter()
                .map(|c| self.q[c.follower] - c.coeff * self.q[c.leader] - c.offset)
                .collect();
            q.copy_from_slice(&exact);
            // followers after their leaders (chains of mimics resolve in as many passes)
            for _ in 0..self.couplings.len() {
                for (c, cp) in self.couplings.iter().enumerate() {
                    q[cp.follower] = cp.coeff * q[cp.leader] + cp.offset + drift[c];
                }
            }
            if !q.iter().all(|x| x.is_finite() && (x.abs() < 1e3)) {
                q.copy_from_slice(&exact);
                self.write_dofs(&q, &zero);
                return;
            }
            self.write_dofs(&q, &zero);
        }
    }

    fn rapier_step(&mut self) {
        self.pipeline.step(
            Vector::new(0.0, 0.0, -GRAVITY),
            &self.params,
            &mut self.islands,
            &mut self.broad_phase,
            &mut self.narrow_phase,
            &mut self.bodies,
            &mut self.colliders,
            &mut self.impulse_joints,
            &mut self.multibody_joints,
            &mut self.soft_bodies,
            &mut self.ccd,
            &(),
            &(),
        );
    }

    /// Put the prototype at rest in configuration `theta` (active coordinates, rad).
    pub fn set_configuration(&mut self, theta: &[f64]) -> Result<(), VpmError> {
        let n = self.active_names.len();
        if theta.len() != n {
            return Err(VpmError::Length {
                what: "the configuration",
                expected: n,
                found: theta.len(),
            });
        }
        if theta.iter().any(|x| !x.is_finite()) {
            return Err(VpmError::NotFinite {
                what: "the configuration".into(),
            });
        }
        self.write_state(theta, &vec![0.0; n]);
        Ok(())
    }

    /// World pose of every description link in the current rapier state.
    pub fn link_poses(&self) -> Vec<Isometry3<f64>> {
        let mb = self.multibody();
        self.link_body
            .iter()
            .map(|(b, pose)| {
                let bi = &self.body_info[*b];
                let world = match bi.link_id {
                    Some(id) => to_iso(mb.link(id).expect("link exists").local_to_world()),
                    None => to_iso(self.bodies[bi.handle].position()),
                };
                world * pose
            })
            .collect()
    }

    /// World rotation and COM of each dynamic body (index into `body_info`).
    fn body_world(
        &self,
        mb: &rapier3d_f64::dynamics::Multibody,
        bi: &BodyInfo,
    ) -> (Matrix3<f64>, Vector3) {
        let pose = to_iso(
            mb.link(bi.link_id.expect("dynamic"))
                .expect("link")
                .local_to_world(),
        );
        let r = pose.rotation.to_rotation_matrix().into_inner();
        (r, pose.translation.vector + r * bi.com)
    }

    /// Joint-space mass matrix over all DoFs (rapier ordering of `self.dofs`), from the
    /// body Jacobians of the last forward kinematics, with the armature.
    fn tree_mass_matrix(&self) -> DMatrix<f64> {
        let mb = self.multibody();
        let nd = self.dofs.len();
        let mut m = DMatrix::zeros(nd, nd);
        // columns of rapier's Jacobians are assembly ids: map to dofs order
        let perm: Vec<usize> = self.dofs.iter().map(|d| d.assembly).collect();
        for bi in self.body_info.iter().skip(1) {
            if bi.mass <= 0.0 {
                continue;
            }
            let jac = mb.body_jacobian(bi.link_id.expect("dynamic"));
            let (r, _) = self.body_world(mb, bi);
            let iw = r * bi.inertia * r.transpose();
            for a in 0..nd {
                let ca = perm[a];
                let va = Vector3::new(jac[(0, ca)], jac[(1, ca)], jac[(2, ca)]);
                let wa = Vector3::new(jac[(3, ca)], jac[(4, ca)], jac[(5, ca)]);
                for b in a..nd {
                    let cb = perm[b];
                    let vb = Vector3::new(jac[(0, cb)], jac[(1, cb)], jac[(2, cb)]);
                    let wb = Vector3::new(jac[(3, cb)], jac[(4, cb)], jac[(5, cb)]);
                    let x = bi.mass * va.dot(&vb) + wa.dot(&(iw * wb));
                    m[(a, b)] += x;
                    if a != b {
                        m[(b, a)] += x;
                    }
                }
            }
        }
        for i in 0..nd {
            m[(i, i)] += self.armature[i];
        }
        m
    }

    /// Generalized gravity torque over all DoFs (torque needed to hold), N·m.
    fn tree_gravity(&self) -> DVector<f64> {
        let mb = self.multibody();
        let nd = self.dofs.len();
        let mut g = DVector::zeros(nd);
        for bi in self.body_info.iter().skip(1) {
            if bi.mass <= 0.0 {
                continue;
            }
            let jac = mb.body_jacobian(bi.link_id.expect("dynamic"));
            for (a, d) in self.dofs.iter().enumerate() {
                // hold = - J_lin^T m g_vec with g_vec = (0, 0, -GRAVITY)
                g[a] += bi.mass * GRAVITY * jac[(2, d.assembly)];
            }
        }
        g
    }

    /// Project tree quantities onto the active coordinates: `S^T x`.
    fn project(&self, x: &DVector<f64>) -> Vec<f64> {
        let mut out = vec![0.0; self.active_names.len()];
        for (a, d) in self.dofs.iter().enumerate() {
            out[d.active] += d.coeff * x[a];
        }
        out
    }

    /// Mass matrix in active coordinates at `theta`, from the rapier model (body
    /// Jacobians and the merged inertias), **including** the regularisation armature.
    /// Moves the prototype to `theta` at rest.
    pub fn mass_matrix(&mut self, theta: &[f64]) -> Result<DMatrix<f64>, VpmError> {
        self.set_configuration(theta)?;
        let mt = self.tree_mass_matrix();
        let n = self.active_names.len();
        let mut m = DMatrix::zeros(n, n);
        for (a, da) in self.dofs.iter().enumerate() {
            for (b, db) in self.dofs.iter().enumerate() {
                m[(da.active, db.active)] += da.coeff * mt[(a, b)] * db.coeff;
            }
        }
        Ok(m)
    }

    /// Gravity torque `G(theta)` in active coordinates, link side, N·m, from the rapier
    /// model. Moves the prototype to `theta` at rest.
    pub fn gravity(&mut self, theta: &[f64]) -> Result<Vec<f64>, VpmError> {
        self.set_configuration(theta)?;
        let g = self.tree_gravity();
        Ok(self.project(&g))
    }

    /// Simulate `plan` under `mode` for `t_end` seconds (see the module doc). The record
    /// has samples at `k output_dt`, `k = 0..=N` with `N = ceil(t_end / output_dt)`.
    /// Each run starts afresh (equilibrium, or `plan(0)` when passive); the prototype can
    /// be reused for any number of runs.
    pub fn simulate(
        &mut self,
        plan: &dyn Trajectory,
        mode: &DriveMode,
        t_end: f64,
    ) -> Result<VpmRecord, VpmError> {
        self.simulate_with(plan, mode, t_end, None)
    }

    /// As [`Self::simulate`], calling `progress(t, t_end)` after every output sample; the
    /// run stops with [`VpmError::Cancelled`] when it returns `false`.
    pub fn simulate_with(
        &mut self,
        plan: &dyn Trajectory,
        mode: &DriveMode,
        t_end: f64,
        mut progress: Option<&mut dyn FnMut(f64, f64) -> bool>,
    ) -> Result<VpmRecord, VpmError> {
        let wall = Instant::now();
        let n = self.active_names.len();
        if !(t_end.is_finite() && t_end > 0.0) {
            return Err(VpmError::Duration(t_end));
        }
        if plan.n() != n {
            return Err(VpmError::Length {
                what: "the plan",
                expected: n,
                found: plan.n(),
            });
        }
        let out_dt = self.settings.output_dt;
        let sub = self.settings.substeps;
        let h = self.settings.internal_dt();
        let n_out_f = ((t_end / out_dt) - 1e-9).ceil().max(1.0);
        if n_out_f > MAX_SAMPLES as f64 {
            return Err(VpmError::TooLong {
                samples: n_out_f,
                limit: MAX_SAMPLES,
            });
        }
        let n_out = n_out_f as usize;
        let n_steps = n_out * sub;
        let passive = matches!(mode, DriveMode::Passive);
        let implicit = self.settings.spring == SpringScheme::Implicit && !passive;
        // Servo: validate commands and the tick period.
        let mut steps_per_tick = 1usize;
        if let DriveMode::Servo { gains, commands } = mode {
            if gains.kp.len() != n || gains.kd.len() != n {
                return Err(VpmError::Length {
                    what: "the servo gains",
                    expected: n,
                    found: gains.kp.len().min(gains.kd.len()),
                });
            }
            if gains
                .kp
                .iter()
                .chain(&gains.kd)
                .any(|x| !(x.is_finite() && *x >= 0.0))
            {
                return Err(VpmError::Commands("gains must be finite and >= 0".into()));
            }
            let p = commands.period;
            if !(p.is_finite() && p > 0.0) {
                return Err(VpmError::Commands(format!(
                    "period {p} s must be positive and finite"
                )));
            }
            let r = p / h;
            steps_per_tick = r.round() as usize;
            if steps_per_tick == 0 || (r - steps_per_tick as f64).abs() > 1e-6 * r {
                return Err(VpmError::Commands(format!(
                    "period {p} s is not a multiple of the internal step {h} s"
                )));
            }
            let ticks = n_steps / steps_per_tick + 1;
            let lens = [
                commands.theta_m_ref.len(),
                commands.dtheta_m_ref.len(),
                commands.torque_ff.len(),
            ];
            if lens.iter().any(|&l| l < ticks) {
                return Err(VpmError::Commands(format!(
                    "{} samples needed for t_end = {t_end} s at {p} s, found {:?}",
                    ticks, lens
                )));
            }
            for (k, ((a, b), c)) in commands
                .theta_m_ref
                .iter()
                .zip(&commands.dtheta_m_ref)
                .zip(&commands.torque_ff)
                .take(ticks)
                .enumerate()
            {
                if a.len() != n || b.len() != n || c.len() != n {
                    return Err(VpmError::Commands(format!(
                        "sample {k} does not have {n} joints"
                    )));
                }
                if a.iter().chain(b).chain(c).any(|x| !x.is_finite()) {
                    return Err(VpmError::Commands(format!("sample {k} is not finite")));
                }
            }
        }

        // Configure rapier for the scheme.
        self.params.dt = h;
        {
            let ad: Vec<(usize, usize, f64)> = self
                .active_dof
                .iter()
                .enumerate()
                .map(|(j, &d)| {
                    (
                        self.dofs[d].link_id,
                        self.dofs[d].assembly,
                        self.drives[j].b,
                    )
                })
                .collect();
            let mb = self.multibody_mut();
            mb.damping_mut().fill(0.0);
            for &(lid, asm, b) in &ad {
                let link = mb.link_mut(lid).expect("link exists");
                link.joint.set_spring(3, 0.0, 0.0);
                if implicit {
                    mb.damping_mut()[asm] = b;
                }
            }
        }

        // Initial state.
        let (mut p0, mut dp0, mut ddp0) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        plan.eval(0.0, &mut p0, &mut dp0, &mut ddp0);
        if p0.iter().chain(&dp0).any(|x| !x.is_finite()) {
            return Err(VpmError::NotFinite {
                what: "the plan at t = 0".into(),
            });
        }
        let mut rs = RunState {
            theta_m: vec![0.0; n],
            dtheta_m: vec![0.0; n],
            t_hold: vec![0.0; n],
        };
        match mode {
            DriveMode::Passive => {
                self.write_state(&p0, &dp0);
            }
            DriveMode::PrescribedMotor => {
                let th = self.equilibrium(&p0)?;
                for j in 0..n {
                    rs.theta_m[j] = self.drives[j].ratio * p0[j];
                }
                self.start_at_rest(&th, &rs.theta_m, implicit);
            }
            DriveMode::Servo { gains, commands } => {
                let (th, tm) = self.servo_equilibrium(gains, commands)?;
                rs.theta_m = tm;
                self.start_at_rest(&th, &rs.theta_m, implicit);
            }
        }

        // The compensated regularisation must leave the tree mass matrix regular here too.
        if !self.regularised.is_empty() {
            let theta0: Vec<f64> = self.active_dof.iter().map(|&d| self.q_of(d)).collect();
            let (q0, v0) = self.snapshot();
            self.check_regular(&theta0)?;
            self.write_dofs(&q0, &v0);
        }
        let mut samples = Vec::with_capacity(n_out + 1);
        let nc = self.couplings.len();
        let mut summary = VpmSummary {
            max_coupling_residual: 0.0,
            worst_coupling: 0,
            energy_signed: 0.0,
            energy_positive: 0.0,
            energy_signed_per_joint: vec![0.0; n],
            energy_positive_per_joint: vec![0.0; n],
            motor_work: vec![0.0; n],
            peak_motor_torque: vec![0.0; n],
            peak_spring_torque: vec![0.0; n],
            peak_deflection: vec![0.0; n],
            internal_steps: 0,
            wall_time: 0.0,
        };
        let mut residual = vec![0.0; nc];
        let (mut pq, mut pdq, mut pddq) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let (mut hq, mut hdq, mut hddq) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let mut pending: Option<Pending> = None;
        self.read_state();
        let mut v_prev = self.v.clone();
        let mut w_prev = rs.dtheta_m.clone();
        let mut rates = (vec![0.0; n], vec![0.0; n]);
        let mut before = vec![0.0; n];
        let mut inputs = StepInputs::new(n);
        let friction = self.settings.friction;
        let prescribed = matches!(mode, DriveMode::PrescribedMotor);
        // One extra step after the last sample gives the centred rates of that sample.
        for step in 0..=n_steps {
            let t = step as f64 * h;
            self.read_state();
            if let Some(p) = pending.take() {
                let s = self.finish_sample(p)?;
                summary.absorb(&s, samples.is_empty(), out_dt, passive, &self.drives);
                let ts = s.time;
                samples.push(s);
                if let Some(cb) = progress.as_mut()
                    && !cb(ts, t_end)
                {
                    return Err(VpmError::Cancelled { time: ts });
                }
            }
            plan.eval(t, &mut pq, &mut pdq, &mut pddq);
            // Servo tick (zero-order hold).
            if let DriveMode::Servo { gains, commands } = mode
                && step % steps_per_tick == 0
            {
                let k = (step / steps_per_tick).min(commands.torque_ff.len() - 1);
                for j in 0..n {
                    let mut tm = commands.torque_ff[k][j]
                        + gains.kp[j] * (commands.theta_m_ref[k][j] - rs.theta_m[j])
                        + gains.kd[j] * (commands.dtheta_m_ref[k][j] - rs.dtheta_m[j]);
                    if gains.saturate {
                        let l = self.drives[j].limit;
                        tm = tm.clamp(-l, l);
                    }
                    rs.t_hold[j] = tm;
                }
            }
            if prescribed {
                for j in 0..n {
                    let r = self.drives[j].ratio;
                    rs.theta_m[j] = r * pq[j];
                    rs.dtheta_m[j] = r * pdq[j];
                }
            }
            // Rates seen by the reducer damper at t. The semi-implicit Euler rates (rapier's
            // and the rotor's) belong to the middle of the previous step: the explicit
            // scheme extrapolates them to t, `1.5 v_k - 0.5 v_(k-1)` (second order).
            rates.0.copy_from_slice(&rs.dtheta_m);
            for j in 0..n {
                let d = self.active_dof[j];
                rates.1[j] = self.v[d];
                if !implicit {
                    rates.1[j] = 1.5 * self.v[d] - 0.5 * v_prev[d];
                    if !prescribed {
                        rates.0[j] = 1.5 * rs.dtheta_m[j] - 0.5 * w_prev[j];
                    }
                }
            }
            v_prev.copy_from_slice(&self.v);
            w_prev.copy_from_slice(&rs.dtheta_m);
            self.step_inputs(mode, &rs, &rates, &pddq, h, friction, passive, &mut inputs);
            self.check(t, &inputs, &rs, passive, &mut residual)?;
            if step % sub == 0 {
                pending = Some(self.begin_sample(t, &inputs, &rs, &residual, passive, prescribed));
            }
            if !passive {
                before.copy_from_slice(&rs.theta_m);
                if prescribed {
                    plan.eval(t + h, &mut hq, &mut hdq, &mut hddq);
                    for j in 0..n {
                        let r = self.drives[j].ratio;
                        rs.theta_m[j] = r * hq[j];
                        rs.dtheta_m[j] = r * hdq[j];
                    }
                } else {
                    rs.theta_m.copy_from_slice(&inputs.theta_m_next);
                    rs.dtheta_m.copy_from_slice(&inputs.dtheta_m_next);
                }
                if step < n_steps {
                    for j in 0..n {
                        summary.motor_work[j] += inputs.t_m[j] * (rs.theta_m[j] - before[j]);
                    }
                }
                self.apply_drive_torques(&inputs, &rs, implicit);
            }
            self.rapier_step();
            if step < n_steps {
                summary.internal_steps += 1;
            }
        }
        self.read_state();
        if let Some(p) = pending.take() {
            let s = self.finish_sample(p)?;
            summary.absorb(&s, samples.is_empty(), out_dt, passive, &self.drives);
            samples.push(s);
        }
        summary.energy_signed = summary.energy_signed_per_joint.iter().sum();
        summary.energy_positive = summary.energy_positive_per_joint.iter().sum();
        summary.wall_time = wall.elapsed().as_secs_f64();
        Ok(VpmRecord {
            active_names: self.active_names.clone(),
            coupling_names: self.coupling_names(),
            output_dt: out_dt,
            samples,
            summary,
        })
    }

    /// Newton solve of the static link equilibrium `K (theta_m(theta_l) / I - theta_l) =
    /// G(theta_l)`, with `G` from the rapier model and the motor angle given per joint as
    /// `theta_m = (a_j + K_j theta_l / I_j) / c_j` (`c_j = 0`: `theta_m = a_j` fixed).
    /// Returns link and motor angles.
    fn solve_equilibrium(
        &mut self,
        guess: &[f64],
        motor: &dyn Fn(usize, f64) -> f64,
    ) -> Result<(Vec<f64>, Vec<f64>), VpmError> {
        let n = guess.len();
        let mut th = guess.to_vec();
        let residual = |vpm: &mut Self, th: &[f64]| -> Result<Vec<f64>, VpmError> {
            let g = vpm.gravity(th)?;
            Ok((0..n)
                .map(|j| {
                    let d = &vpm.drives[j];
                    d.k * (motor(j, th[j]) / d.ratio - th[j]) - g[j]
                })
                .collect())
        };
        // Tolerance: far below any torque of interest, above the rounding of K D.
        let scale = 1.0
            + self
                .gravity(guess)?
                .iter()
                .fold(0.0f64, |a, x| a.max(x.abs()));
        let round = (0..n)
            .map(|j| 64.0 * f64::EPSILON * self.drives[j].k * (1.0 + guess[j].abs()))
            .fold(0.0f64, f64::max);
        let tol = (1e-11 * scale).max(round);
        let mut r = residual(self, &th)?;
        let mut iterations = 0;
        while r.iter().fold(0.0f64, |a, x| a.max(x.abs())) > tol {
            if iterations >= 30 {
                return Err(VpmError::Equilibrium {
                    residual: r.iter().fold(0.0f64, |a, x| a.max(x.abs())),
                    iterations,
                });
            }
            iterations += 1;
            let eps = 1e-7;
            let mut jac = DMatrix::zeros(n, n);
            for c in 0..n {
                let mut tp = th.clone();
                tp[c] += eps;
                let rp = residual(self, &tp)?;
                for i in 0..n {
                    jac[(i, c)] = (rp[i] - r[i]) / eps;
                }
            }
            let rhs = DVector::from_vec(r.clone());
            let Some(dx) = jac.lu().solve(&rhs) else {
                return Err(VpmError::Equilibrium {
                    residual: rhs.amax(),
                    iterations,
                });
            };
            for i in 0..n {
                th[i] -= dx[i];
            }
            let converged =
                dx.amax() < 1e-14 * (1.0 + th.iter().fold(0.0f64, |a, x| a.max(x.abs())));
            if th.iter().any(|x| !x.is_finite()) {
                return Err(VpmError::Equilibrium {
                    residual: f64::INFINITY,
                    iterations,
                });
            }
            r = residual(self, &th)?;
            if converged {
                break;
            }
        }
        let tm = (0..n).map(|j| motor(j, th[j])).collect();
        Ok((th, tm))
    }

    /// Static equilibrium with the motor held at `I theta_plan(0)`.
    fn equilibrium(&mut self, plan0: &[f64]) -> Result<Vec<f64>, VpmError> {
        let tm: Vec<f64> = (0..plan0.len())
            .map(|j| self.drives[j].ratio * plan0[j])
            .collect();
        let motor = move |j: usize, _th: f64| tm[j];
        Ok(self.solve_equilibrium(plan0, &motor)?.0)
    }

    /// Static equilibrium of links and rotors under the servo's first command sample
    /// (rotor at rest: `T_m = T_l / I`, friction not engaged).
    fn servo_equilibrium(
        &mut self,
        gains: &ServoGains,
        commands: &ServoCommands,
    ) -> Result<(Vec<f64>, Vec<f64>), VpmError> {
        let n = self.active_names.len();
        let c0: Vec<(f64, f64, f64, f64, f64)> = (0..n)
            .map(|j| {
                let d = &self.drives[j];
                let kp = gains.kp[j];
                let a = commands.torque_ff[0][j]
                    + kp * commands.theta_m_ref[0][j]
                    + gains.kd[j] * commands.dtheta_m_ref[0][j];
                (
                    a,
                    kp + d.k / (d.ratio * d.ratio),
                    d.k / d.ratio,
                    kp,
                    commands.theta_m_ref[0][j],
                )
            })
            .collect();
        let motor = move |j: usize, th: f64| {
            let (a, c, kr, kp, r0) = c0[j];
            if kp > 0.0 { (a + kr * th) / c } else { r0 }
        };
        let guess: Vec<f64> = (0..n)
            .map(|j| commands.theta_m_ref[0][j] / self.drives[j].ratio)
            .collect();
        self.solve_equilibrium(&guess, &motor)
    }

    /// Everything that acts over the step starting now (state in `self.q`, `self.v`, `rs`;
    /// `rates` are the motor and link rates the reducer damper compares).
    #[allow(clippy::too_many_arguments)]
    fn step_inputs(
        &self,
        mode: &DriveMode,
        rs: &RunState,
        rates: &(Vec<f64>, Vec<f64>),
        ddplan: &[f64],
        h: f64,
        friction: bool,
        passive: bool,
        out: &mut StepInputs,
    ) {
        let n = self.active_names.len();
        out.theta_m_next.copy_from_slice(&rs.theta_m);
        out.dtheta_m_next.copy_from_slice(&rs.dtheta_m);
        for j in 0..n {
            let d = self.active_dof[j];
            out.theta_l[j] = self.q[d];
            out.dtheta_l[j] = self.v[d];
        }
        if passive {
            return;
        }
        for j in 0..n {
            let dp = &self.drives[j];
            let r = dp.ratio;
            let tl =
                dp.k * (rs.theta_m[j] / r - out.theta_l[j]) + dp.b * (rates.0[j] / r - rates.1[j]);
            out.t_l[j] = tl;
            let (fv, fc) = if friction { (dp.fv, dp.fc) } else { (0.0, 0.0) };
            match mode {
                DriveMode::PrescribedMotor | DriveMode::Passive => {
                    let w = rs.dtheta_m[j];
                    let tf = fv * w + fc * sign0(w);
                    out.t_f[j] = tf;
                    out.ddtheta_m[j] = r * ddplan[j];
                    out.t_m[j] = dp.jm * out.ddtheta_m[j] + tl / r + tf;
                }
                DriveMode::Servo { .. } => {
                    let tm = rs.t_hold[j];
                    // J (w+ - w) / h = tm - tl / r - fv w+ - fc s,  s in sign(w+)
                    let a = dp.jm / h + fv;
                    let b = dp.jm * rs.dtheta_m[j] / h + tm - tl / r;
                    let (w1, tf) = if b.abs() <= fc {
                        (0.0, b)
                    } else {
                        let s = b.signum();
                        let w1 = (b - fc * s) / a;
                        (w1, fv * w1 + fc * s)
                    };
                    out.t_m[j] = tm;
                    out.t_f[j] = tf;
                    out.ddtheta_m[j] = (w1 - rs.dtheta_m[j]) / h;
                    out.dtheta_m_next[j] = w1;
                    out.theta_m_next[j] = rs.theta_m[j] + h * w1;
                }
            }
        }
    }

    fn apply_drive_torques(&mut self, inputs: &StepInputs, rs: &RunState, implicit: bool) {
        let Self {
            bodies,
            multibody_joints,
            body_info,
            drives,
            dofs,
            active_dof,
            mb,
            ..
        } = self;
        for bi in body_info.iter() {
            bodies[bi.handle].reset_torques(false);
        }
        let mb = multibody_joints
            .get_multibody_mut(*mb)
            .expect("multibody exists");
        for (j, dp) in drives.iter().enumerate() {
            let d = &dofs[active_dof[j]];
            let tau = if implicit {
                // the implicit spring and damping act inside rapier; add +B dtheta_m / I
                dp.b * rs.dtheta_m[j] / dp.ratio
            } else {
                inputs.t_l[j]
            };
            let link = mb.link(d.link_id).expect("link exists");
            let parent_link = mb
                .link(link.parent_id().expect("not the root"))
                .expect("parent");
            // world joint axis: the joint frame's X axis (rapier's free DoF is AngX)
            let a = parent_link.local_to_world().rotation
                * (link.joint().data.local_frame1.rotation * DVec3::X);
            bodies[d.body].add_torque(a * tau, false);
            bodies[d.parent].add_torque(-a * tau, false);
            if implicit {
                mb.link_mut(d.link_id)
                    .expect("link exists")
                    .joint
                    .set_spring(3, dp.k, rs.theta_m[j] / dp.ratio);
            }
        }
    }

    fn coupling_residuals(&self, out: &mut [f64]) {
        for (c, cp) in self.couplings.iter().enumerate() {
            out[c] = (self.q[cp.follower] - cp.coeff * self.q[cp.leader] - cp.offset).abs();
        }
    }

    fn check(
        &self,
        t: f64,
        inputs: &StepInputs,
        rs: &RunState,
        passive: bool,
        residual: &mut [f64],
    ) -> Result<(), VpmError> {
        for (i, d) in self.dofs.iter().enumerate() {
            if !(self.q[i].is_finite() && self.v[i].is_finite()) {
                return Err(VpmError::Diverged {
                    time: t,
                    joint: self.joint_name(d.joint),
                    reason: "the state is not finite".into(),
                });
            }
        }
        self.coupling_residuals(residual);
        for (c, cp) in self.couplings.iter().enumerate() {
            if !(residual[c] <= self.settings.max_coupling_residual) {
                return Err(VpmError::Diverged {
                    time: t,
                    joint: cp.name.clone(),
                    reason: format!(
                        "coupling residual {:.3e} rad exceeds {:.3e} rad",
                        residual[c], self.settings.max_coupling_residual
                    ),
                });
            }
        }
        if !passive {
            for j in 0..self.active_names.len() {
                let vals = [
                    inputs.t_l[j],
                    inputs.t_m[j],
                    inputs.theta_m_next[j],
                    inputs.dtheta_m_next[j],
                ];
                if vals.iter().any(|x| !x.is_finite()) {
                    return Err(VpmError::Diverged {
                        time: t,
                        joint: self.active_names[j].clone(),
                        reason: "the drive state is not finite (check the plan and commands)"
                            .into(),
                    });
                }
                let d = rs.theta_m[j] / self.drives[j].ratio - inputs.theta_l[j];
                if !(d.abs() <= self.settings.max_deflection) {
                    return Err(VpmError::Diverged {
                        time: t,
                        joint: self.active_names[j].clone(),
                        reason: format!(
                            "reducer deflection {d:.3e} rad exceeds {:.3e} rad",
                            self.settings.max_deflection
                        ),
                    });
                }
            }
        }
        Ok(())
    }

    fn joint_name(&self, k: usize) -> String {
        self.joint_names[k].clone()
    }

    /// Start the sample at `t` (the rates need the next step; see [`Self::finish_sample`]).
    fn begin_sample(
        &self,
        t: f64,
        inputs: &StepInputs,
        rs: &RunState,
        residual: &[f64],
        passive: bool,
        prescribed: bool,
    ) -> Pending {
        let n = self.active_names.len();
        let mb = self.multibody();
        let mut joint_positions = vec![0.0; self.n_joints];
        for (i, d) in self.dofs.iter().enumerate() {
            joint_positions[d.joint] = self.q[i];
        }
        // Motor rate at t: exact when prescribed, else the mean of the rotor rates of the
        // steps before and after t (the semi-implicit Euler rates belong to mid-steps).
        let dtheta_m: Vec<f64> = (0..n)
            .map(|j| {
                if prescribed || passive {
                    rs.dtheta_m[j]
                } else {
                    0.5 * (rs.dtheta_m[j] + inputs.dtheta_m_next[j])
                }
            })
            .collect();
        let mut spring_energy = 0.0;
        let mut rotor_energy = 0.0;
        if !passive {
            for j in 0..n {
                let dp = &self.drives[j];
                let d = rs.theta_m[j] / dp.ratio - inputs.theta_l[j];
                spring_energy += 0.5 * dp.k * d * d;
                rotor_energy += 0.5 * dp.jm * dtheta_m[j] * dtheta_m[j];
            }
        }
        let mut potential_energy = 0.0;
        let mut bodies = Vec::with_capacity(self.body_info.len());
        for bi in self.body_info.iter().skip(1) {
            if bi.mass <= 0.0 {
                continue;
            }
            let (r, c) = self.body_world(mb, bi);
            potential_energy += bi.mass * GRAVITY * c.z;
            let jac = mb.body_jacobian(bi.link_id.expect("dynamic")).clone_owned();
            bodies.push((jac, bi.mass, r * bi.inertia * r.transpose()));
        }
        let sample = VpmSample {
            time: t,
            theta_l: inputs.theta_l.clone(),
            dtheta_l: vec![0.0; n],
            theta_m: if passive {
                vec![0.0; n]
            } else {
                rs.theta_m.clone()
            },
            dtheta_m: if passive {
                vec![0.0; n]
            } else {
                dtheta_m.clone()
            },
            ddtheta_m: inputs.ddtheta_m.clone(),
            spring_torque: inputs.t_l.clone(),
            motor_torque: inputs.t_m.clone(),
            friction_torque: inputs.t_f.clone(),
            motor_power: (0..n).map(|j| inputs.t_m[j] * dtheta_m[j]).collect(),
            coupling_residual: residual.to_vec(),
            joint_positions,
            kinetic_energy: 0.0,
            potential_energy,
            spring_energy,
            rotor_energy,
        };
        Pending {
            sample,
            v_before: mb.generalized_velocity().clone_owned(),
            bodies,
        }
    }

    /// Complete a sample once the step after it is done: link rates and kinetic energy
    /// from the mean of the generalized velocities before and after the sample time.
    fn finish_sample(&self, p: Pending) -> Result<VpmSample, VpmError> {
        let mb = self.multibody();
        let mut v = p.v_before;
        v += mb.generalized_velocity();
        v *= 0.5;
        let mut s = p.sample;
        if v.iter().any(|x| !x.is_finite()) {
            return Err(VpmError::Diverged {
                time: s.time,
                joint: self.active_names.first().cloned().unwrap_or_default(),
                reason: "the link velocities are not finite".into(),
            });
        }
        for j in 0..s.dtheta_l.len() {
            s.dtheta_l[j] = v[self.dofs[self.active_dof[j]].assembly];
        }
        let mut ke = 0.0;
        for (jac, m, iw) in &p.bodies {
            let tw = jac * &v;
            let lin = Vector3::new(tw[0], tw[1], tw[2]);
            let ang = Vector3::new(tw[3], tw[4], tw[5]);
            ke += 0.5 * (m * lin.dot(&lin) + ang.dot(&(iw * ang)));
        }
        for (i, d) in self.dofs.iter().enumerate() {
            ke += 0.5 * self.armature[i] * v[d.assembly] * v[d.assembly];
        }
        s.kinetic_energy = ke;
        Ok(s)
    }
}

/// A sample waiting for the rates of the step after it.
struct Pending {
    sample: VpmSample,
    v_before: DVector<f64>,
    /// Body Jacobian, mass and world inertia about the COM at the sample time.
    bodies: Vec<(nalgebra::Matrix6xX<f64>, f64, Matrix3<f64>)>,
}

impl VpmSummary {
    fn absorb(
        &mut self,
        s: &VpmSample,
        first: bool,
        dt: f64,
        passive: bool,
        drives: &[DriveParams],
    ) {
        for (c, r) in s.coupling_residual.iter().enumerate() {
            if *r > self.max_coupling_residual {
                self.max_coupling_residual = *r;
                self.worst_coupling = c;
            }
        }
        for j in 0..s.theta_l.len() {
            self.peak_motor_torque[j] = self.peak_motor_torque[j].max(s.motor_torque[j].abs());
            self.peak_spring_torque[j] = self.peak_spring_torque[j].max(s.spring_torque[j].abs());
            if !passive {
                let d = s.theta_m[j] / drives[j].ratio - s.theta_l[j];
                self.peak_deflection[j] = self.peak_deflection[j].max(d.abs());
            }
            if !first {
                let p = s.motor_power[j];
                self.energy_signed_per_joint[j] += p * dt;
                self.energy_positive_per_joint[j] += p.max(0.0) * dt;
            }
        }
    }
}

fn sign0(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}
