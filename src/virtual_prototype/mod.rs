//! The virtual prototype (VPM): the flexible-joint palletizer simulated as a rapier3d-f64
//! reduced-coordinate multibody built from the same URDF, the project's stand-in for the
//! paper's ADAMS prototype (Sec. 2, Fig. 4; Sec. 3.2, Fig. 6).
//!
//! It owns the rapier world, the reducer springs and motor rotors of the flexible-joint
//! model, eq. (7)-(8), the drive laws that move them, and the record of what a test bench
//! would measure: link and motor angles, the reducer (spring) torque, the motor torque and
//! power, and the energy sum of eq. (23).
//!
//! # Model
//!
//! * **Links.** One rapier body per movable joint; links attached by fixed joints (payload,
//!   tool point, loop-closure frames) are merged into their parent body with their
//!   inertias composed (the payload rides on the flange body); links fixed to the root
//!   join the fixed base. Gravity `-GRAVITY` along world z ([`crate::dynamics::rnea::GRAVITY`]). No
//!   colliders. The active joints' URDF position limits are enforced by rapier joint
//!   limits ([`VpmSettings::joint_limits`], default on): rapier adds a one-sided velocity
//!   row with a position bias once a joint's angle has crossed its limit, so a stopped
//!   joint sits a little beyond it; every sample beyond a limit is a hit
//!   ([`VpmSummary::position_limit_hits`]), and the energy balance then says that the
//!   limit's work is not measured ([`DriveEnergy::limits_hit`]). The passive mimic joints
//!   follow their leaders (their URDF limits are placeholders, not enforced).
//! * **Mimic joints** become `MultibodyDofCoupling`s `q_f = multiplier q_leader + offset`
//!   with the URDF's direct leader. rapier enforces them as velocity constraints with a
//!   position (Baumgarte) bias, solved by PGS cold-started every step, so they hold only
//!   approximately: every residual is recorded, and the run stops if one exceeds
//!   [`VpmSettings::max_coupling_residual`]. Under a static load PGS settles to a small
//!   steady drift; driven runs start with the couplings preloaded with it (a few trial
//!   steps), otherwise the first step slips by it (a start-up transient). A drift that is
//!   not finite or beyond `max_coupling_residual` is not preloaded: the run starts with
//!   exact couplings and its summary records a [`VpmWarning::PreloadDropped`].
//! * **Regularisation.** A DoF whose body has no mass makes the joint-space mass matrix
//!   singular; a mimic follower whose body is light about its axis (below
//!   [`LIGHT_AXIAL_INERTIA`]: the shipped `parallel_arm_pivot`, 0.01 kg·m² of pin and
//!   bearings, whose rotation duplicates the parallel arm's own joint) leaves it nearly
//!   so, and PGS then holds the couplings poorly. Either gets an armature `a`
//!   ([`VpmSettings::regularisation_armature`],
//!   a pure generalized inertia, no gravity). Its effect on the active coordinates,
//!   `Delta M = S^T diag(armature) S` (`+a` on `M33` here), is cancelled exactly
//!   ([`VpmSettings::compensate_regularisation`]) by a negative armature `-a` on the DoF
//!   that follows the same active joint with the largest tree Schur inertia
//!   (`wrist_level`), so the constrained dynamics are the URDF's
//!   ([`VirtualPrototype::regularisation`] reports both, and whether the compensation is
//!   applied; so does every run's [`VpmSummary::regularisation`]). The compensation is
//!   kept only while it softens the tree mass matrix by at most a factor 2
//!   ([`COMPENSATION_BOUND`]); otherwise `new` fails with [`VpmError::Compensation`]
//!   (about `a > 7.6` kg·m² on the shipped robot), never skips it silently. `a` trades PGS convergence (a
//!   light DoF makes the coupling rows nearly dependent) against softening the
//!   compensating DoF (the trade-off is measured in `tests/virtual_prototype.rs`).
//!   Uncompensated, `a` would change `T_l` of joint 3 by `a ddtheta3`.
//! * **rapier's default joint damping** (on every revolute DoF) is set to zero; the only
//!   damping is the reducer's `B`.
//!
//! # Drives (eq. (7)-(8))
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
//!   `1.5 v_k - 0.5 v_(k-1)` (second order; the mid-step rate would be first order).
//!   Stable while `omega h < 2` for the stiffest reducer mode, including the parasitic one
//!   of a stiff spring on a DoF whose tree (Schur) inertia is small (joint 3, before the
//!   couplings act), which bounds the step at the shipped stiffness.
//! * `Implicit`: rapier's joint spring `set_spring(K, theta_m(t+h) / I)` and joint damping
//!   `B` (backward Euler inside rapier) plus an explicit `B dtheta_m(t+h) / I`; the
//!   applied torque `K (rest - q+) + B (dtheta_m / I - dq+)` is recomputed exactly from
//!   the post-step state. Stable for any `K` (it is the rigid limit's instrument), but
//!   backward Euler adds a numerical damping of about `K h`, comparable to `B` itself at
//!   the default step, so it is less accurate on the flexible modes than `Explicit`.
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
//! * `Servo`: PD + feedforward on the motor shaft at the command period (zero-order
//!   hold): `T_m = T_ff + kp (theta_m_ref - theta_m) + kd (dtheta_m_ref - dtheta_m)`, with
//!   commands from [`ServoCommands`] (e.g. [`ServoCommands::from_plan`]).
//! * `Passive`: no drive at all (no reducer, no rotor): the links start at `plan(0)` with
//!   rates `dplan(0)` and move freely under gravity.
//!
//! Driven runs start at rest in static equilibrium: link angles solving
//! `K (theta_m / I - theta_l) = G(theta_l)` (Newton, `G` from the rapier model itself),
//! the motor at `I theta_plan(0)` (servo: where the loop with the first command holds the
//! rotor still). A plan that starts moving (a joint faster than [`MOVING_START_SPEED`],
//! e.g. a log that begins mid-motion) starts in motion instead: the motor at the plan's
//! (or the first command's) angle and rate, the links at the plan's rates and deflected
//! so that the reducers carry the dynamic load `M ddtheta + c + G` of the rapier model
//! ([`VirtualPrototype::dynamic_load`]), the couplings exact.
//!
//! # Record
//!
//! One [`VpmSample`] per output period (`substeps` internal steps each), and a
//! [`VpmSummary`]: max coupling residual, peak torques and deflections, and the energy of
//! eq. (23), `E_a = sum_k sum_i P_i(t_k) dt` with `P = T_m dtheta_m` (motor side) over the
//! samples `k = 1..N` (each sample stands for the period it ends). **Negative power is
//! counted** in `energy_signed` (regeneration recovered); `energy_positive` sums
//! `max(P, 0)` (nothing recovered). `motor_work` is the exact work `sum T_m Delta theta_m`
//! of the internal steps, a cross-check of the sampled sum. Link rates and kinetic energy
//! of a sample use the mean of the rapier rates before and after the sample time (second
//! order), which is why a run takes one step past its end.
//!
//! Accuracy and speed at the defaults are measured in `tests/virtual_prototype.rs`
//! (`tradeoff_table`) and `benches/virtual_prototype.rs`.
//!
//! # Layout
//!
//! `model` (the fixed map: DoFs, bodies, couplings, drive parameters), `world` (rapier's
//! sets and the state, model queries), `build` (URDF => multibody), `regularisation`,
//! `drive` (eq. (7)-(8) per step), `servo`, `equilibrium` (the start), `run` (the step
//! loop), `record` (samples and summary), `settings`, `error`.
//!
//! # API
//!
//! ```text
//! VpmSettings { output_dt, substeps, pgs_iterations, spring: SpringScheme, friction,
//!               regularisation_armature, compensate_regularisation,
//!               max_coupling_residual, max_deflection }          (Default: see the fields)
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
//! `mass_matrix` and `gravity` are computed on a copy of the multibody and leave the
//! simulation state as it is.
//!
//! Errors are [`VpmError`]s: bad settings or drives, a singular mass matrix, a
//! regularisation that cannot be compensated ([`CompensationFailure`]), mismatched
//! trajectories or commands ([`CommandError`]), no static equilibrium, and divergence
//! (non-finite state, coupling residual or reducer deflection beyond the thresholds,
//! [`Divergence`]), which names the time, the joint and the value. Nothing here panics
//! on user input or returns NaN.

mod build;
mod drive;
mod energy;
mod equilibrium;
mod error;
mod model;
mod record;
mod regularisation;
mod run;
mod servo;
mod settings;
mod world;

pub use energy::{DriveEnergy, GridEnergy};
pub use equilibrium::MOVING_START_SPEED;
pub use error::{CommandError, CompensationFailure, Divergence, VpmError, VpmWarning};
pub use record::{LimitEvent, VpmRecord, VpmSample, VpmSummary};
pub use regularisation::{
    COMPENSATION_BOUND, CompensationStatus, LIGHT_AXIAL_INERTIA, Regularisation,
};
pub use servo::{ServoCommands, ServoGains};
pub use settings::{DriveMode, SpringScheme, VpmSettings};

use model::Model;
use world::World;

/// Most samples one run may record (about 4 GB of samples; 2.8 h at 1 ms).
pub const MAX_SAMPLES: usize = 10_000_000;

/// The virtual prototype. Build once, simulate many runs (each run resets the state).
pub struct VirtualPrototype {
    /// The fixed model (never changed by a run).
    model: Model,
    settings: VpmSettings,
    /// rapier's world: the simulation state.
    world: World,
}

impl std::fmt::Debug for VirtualPrototype {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VirtualPrototype")
            .field("file", &self.model.file)
            .field("active", &self.model.active_names)
            .field("dofs", &self.model.dofs.len())
            .field("couplings", &self.model.couplings.len())
            .field("settings", &self.settings)
            .finish()
    }
}

impl VirtualPrototype {
    /// Names of the active joints.
    pub fn active_names(&self) -> &[String] {
        &self.model.active_names
    }

    /// Names of the couplings (their follower joints), the order of
    /// [`VpmSample::coupling_residual`].
    pub fn coupling_names(&self) -> Vec<String> {
        self.model
            .couplings
            .iter()
            .map(|c| c.name.clone())
            .collect()
    }

    /// The settings in use.
    pub fn settings(&self) -> &VpmSettings {
        &self.settings
    }
}
