//! Numerical settings ([`VpmSettings`], [`SpringScheme`]), their validation, and how a run
//! is driven ([`DriveMode`]).

use super::VpmError;
use super::servo::{ServoCommands, ServoGains};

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
    /// Armature, kg·m², given to every DoF whose body has no mass of its own, and to every
    /// mimic follower whose body is lighter about its axis than
    /// [`super::LIGHT_AXIAL_INERTIA`] (so that the mass matrix stays regular and the
    /// couplings well conditioned; default 3). Its exact effect:
    /// [`VirtualPrototype::regularisation`].
    ///
    /// [`VirtualPrototype::regularisation`]: super::VirtualPrototype::regularisation
    pub regularisation_armature: f64,
    /// Cancel the regularisation's effect on the constrained dynamics exactly (default on)
    /// by a negative armature `-a c^2 / c_i^2` on the DoF `i` that follows the same active
    /// joint (`q = c theta + offset`) with the largest tree Schur inertia, so that
    /// `S^T diag(armature) S = 0`. When that would soften the tree mass matrix by more
    /// than a factor 2 (or cannot be built), [`VirtualPrototype::new`] refuses the
    /// settings ([`VpmError::Compensation`]); set this to `false` to run uncompensated
    /// ([`VirtualPrototype::regularisation`] then says so).
    ///
    /// [`VirtualPrototype::new`]: super::VirtualPrototype::new
    /// [`VirtualPrototype::regularisation`]: super::VirtualPrototype::regularisation
    pub compensate_regularisation: bool,
    /// Divergence threshold on any coupling residual, rad (default 0.05).
    pub max_coupling_residual: f64,
    /// Divergence threshold on any reducer deflection `|theta_m / I - theta_l|`, rad
    /// (default 0.05, about 100x the static deflection of the shipped drives).
    pub max_deflection: f64,
    /// Enforce the active joints' URDF position limits with rapier joint limits
    /// (default on): a joint that reaches its limit stops there, the hit is reported
    /// ([`super::VpmSummary::position_limit_hits`]) and the energy balance says that the
    /// limit's work is not measured ([`super::DriveEnergy::limits_hit`]). The passive
    /// (mimic) joints follow their leaders; their URDF limits are placeholders and are
    /// not enforced.
    pub joint_limits: bool,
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
            joint_limits: true,
        }
    }
}

impl VpmSettings {
    /// Internal step, s.
    pub fn internal_dt(&self) -> f64 {
        self.output_dt / self.substeps as f64
    }

    pub(super) fn validate(&self) -> Result<(), VpmError> {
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
