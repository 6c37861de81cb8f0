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
    Commands(CommandError),
    /// The light-pivot compensation ([`super::VpmSettings::compensate_regularisation`]) cannot
    /// be applied at the representative configuration `theta`: `joint` is the DoF that
    /// failed (the regularised one, or the compensating one whose softening is largest).
    #[error(
        "{file}: the regularisation (armature {armature} kg·m²) cannot be compensated at joint '{joint}', theta = {theta:?}: {failure}; lower regularisation_armature or set compensate_regularisation = false"
    )]
    Compensation {
        file: String,
        joint: String,
        armature: f64,
        theta: Vec<f64>,
        failure: CompensationFailure,
    },
    /// The Newton solve of the starting equilibrium failed.
    #[error(
        "no static equilibrium found for the start (residual {residual:.3e} N·m after {iterations} Newton iterations)"
    )]
    Equilibrium { residual: f64, iterations: usize },
    /// The start in motion (reducers deflected for the dynamic load) did not converge.
    #[error(
        "no start in motion found (reducer deflection carrying the dynamic load): change {change:.3e} rad after {iterations} iterations"
    )]
    MovingStart { change: f64, iterations: usize },
    /// The run blew up: non-finite state, or a coupling residual or reducer deflection
    /// beyond [`super::VpmSettings::max_coupling_residual`] / [`super::VpmSettings::max_deflection`].
    #[error("simulation diverged at t = {time:.6} s, joint '{joint}': {cause}")]
    Diverged {
        time: f64,
        joint: String,
        cause: Divergence,
    },
    /// The progress callback returned `false`.
    #[error("cancelled by the progress callback at t = {time:.6} s")]
    Cancelled { time: f64 },
}

/// What diverged ([`VpmError::Diverged`]), with the offending value.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum Divergence {
    /// A DoF's position or rate (`what`) is not finite.
    #[error("the {what} is not finite ({value})")]
    StateNotFinite { what: &'static str, value: f64 },
    /// A link rate (mean of the rates around a sample) is not finite.
    #[error("the link rate is not finite ({value})")]
    LinkRateNotFinite { value: f64 },
    /// A drive quantity (`T_l`, `T_m`, the next motor angle or rate) is not finite.
    #[error("the drive's {what} is not finite ({value}; check the plan and commands)")]
    DriveNotFinite { what: &'static str, value: f64 },
    /// A coupling residual beyond [`super::VpmSettings::max_coupling_residual`], rad.
    #[error("coupling residual {value:.3e} rad exceeds {limit:.3e} rad")]
    CouplingResidual { value: f64, limit: f64 },
    /// A reducer deflection beyond [`super::VpmSettings::max_deflection`], rad.
    #[error("reducer deflection {value:.3e} rad exceeds {limit:.3e} rad")]
    Deflection { value: f64, limit: f64 },
}

/// Why servo gains or commands are unusable ([`VpmError::Commands`]).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CommandError {
    #[error("period {period} s must be positive and finite")]
    Period { period: f64 },
    #[error("period {period} s is not a multiple of the internal step {step} s")]
    NotMultiple { period: f64, step: f64 },
    /// `series` holds fewer samples than the run's ticks need.
    #[error("{series} has {found} samples, {needed} needed for t_end = {t_end} s at {period} s")]
    TooShort {
        series: &'static str,
        found: usize,
        needed: usize,
        t_end: f64,
        period: f64,
    },
    #[error("sample {sample} of {series} has {found} joints, the robot {expected}")]
    Joints {
        sample: usize,
        series: &'static str,
        found: usize,
        expected: usize,
    },
    #[error("sample {sample} of {series} is not finite at joint '{joint}' ({value})")]
    NotFinite {
        sample: usize,
        series: &'static str,
        joint: String,
        value: f64,
    },
    /// A gain (`kp` or `kd`) that is negative or not finite.
    #[error("gain {gain} of joint '{joint}' = {value} must be finite and >= 0")]
    Gain {
        gain: &'static str,
        joint: String,
        value: f64,
    },
}

/// Why the light-pivot compensation cannot be applied ([`VpmError::Compensation`]).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CompensationFailure {
    /// The tree mass matrix (with armature) has no inverse.
    #[error("the tree mass matrix cannot be inverted")]
    SingularTree,
    /// No unregularised DoF follows the regularised DoF's active coordinate.
    #[error("no other DoF follows active coordinate {active} to carry the negative armature")]
    NoPartner { active: usize },
    /// The softening bound `sum_i |d_i| (M^-1)_ii` exceeds `limit` (1/2): the tree mass
    /// matrix could lose its positive definiteness.
    #[error("the softening bound sum |d_i| (M^-1)_ii = {bound:.3e} exceeds {limit}")]
    Bound { bound: f64, limit: f64 },
}

/// Something a run did differently from the model doc but could continue from
/// ([`super::VpmSummary::warnings`]).
#[derive(Debug, Clone, PartialEq)]
pub enum VpmWarning {
    /// The coupling preload of the start at rest was dropped at trial `pass`: coupling
    /// `coupling` drifted by `drift` rad (not finite, or beyond `limit`,
    /// [`super::VpmSettings::max_coupling_residual`]); the run started with exact couplings, so
    /// its first step slips by the coupling solve's steady residual (a start-up
    /// transient).
    PreloadDropped {
        pass: usize,
        coupling: String,
        drift: f64,
        limit: f64,
    },
}

impl std::fmt::Display for VpmWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            VpmWarning::PreloadDropped {
                pass,
                coupling,
                drift,
                limit,
            } => write!(
                f,
                "coupling preload dropped at trial step {pass}: '{coupling}' drifted {drift:.3e} rad (limit {limit:.3e} rad); the run started with exact couplings"
            ),
        }
    }
}
