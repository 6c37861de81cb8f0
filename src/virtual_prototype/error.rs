//! [`VpmError`]: everything that can go wrong building or running the virtual prototype.

use crate::description::DescriptionError;
use thiserror::Error;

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
    /// The run would record more than [`MAX_SAMPLES`](super::MAX_SAMPLES) samples (split it).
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
