//! The plain data the experiments share, as a scenario file fills it: the loaded robot,
//! trajectory ends, the `[simulation]` and `[planning]` sections. Values keep their
//! spans (`toml::Spanned`) so that an error found later still names its line. Nothing
//! here runs an algorithm; the defaults of unset values are in [`super::defaults`].

use crate::description::{Description, LoopSidecar};
use crate::drives::Drives;
use crate::dynamics::core::CoreKind;
use serde::Deserialize;
use std::path::PathBuf;
use toml::Spanned;

/// What a scenario's `[robot]` section loads: the description (with the scenario's
/// payload mass applied), the drives and the loop sidecar.
#[derive(Debug, Clone)]
pub struct Robot {
    pub desc: Description,
    pub drives: Drives,
    pub loops: LoopSidecar,
    /// Link whose mass is the payload, and that mass, kg.
    pub payload_link: String,
    pub payload_mass: f64,
    /// Frame whose origin Cartesian points refer to.
    pub tool_frame: String,
    pub urdf_path: PathBuf,
}

impl Robot {
    /// The URDF names of the active joints, in the order of the paper's coordinates.
    pub fn active_names(&self) -> Vec<String> {
        self.desc
            .active_names()
            .iter()
            .map(|s| s.to_string())
            .collect()
    }
}

/// A trajectory end: joint angles (paper coordinates, rad) or a tool point (m) with
/// theta4 (rad), or with the carried box's yaw (rad about the vertical, world frame;
/// theta4 = yaw - theta1), through the inverse kinematics.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EndPoint {
    #[serde(default)]
    pub joints: Option<Spanned<Vec<f64>>>,
    #[serde(default)]
    pub point: Option<Spanned<Vec<f64>>>,
    #[serde(default)]
    pub theta4: Option<f64>,
    #[serde(default)]
    pub yaw: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// (a) theta_m = I theta_plan: the ideal position servo.
    PrescribedMotor,
    /// (b) PD + feedforward position loop on the motor at 1 kHz.
    PositionLoop,
}

/// `[simulation]`: the virtual prototype's settings.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationSection {
    /// Output (sampling) period, s (default 1e-3: the paper's 1 ms).
    #[serde(default)]
    pub output_dt: Option<Spanned<f64>>,
    /// Internal steps per output period (default: the VPM's own default).
    #[serde(default)]
    pub substeps: Option<Spanned<i64>>,
    /// Simulated time after the motion ends, s (default per experiment).
    #[serde(default)]
    pub settle: Option<Spanned<f64>>,
    /// Simulation-only motor friction on (default per experiment).
    #[serde(default)]
    pub friction: Option<bool>,
    /// Drive mode (default prescribed_motor).
    #[serde(default)]
    pub mode: Option<Mode>,
    /// Position loop gains per joint (motor side: N·m/rad and N·m·s/rad).
    #[serde(default)]
    pub kp: Option<Spanned<Vec<f64>>>,
    #[serde(default)]
    pub kd: Option<Spanned<Vec<f64>>>,
    /// Step of the RFCDM's RK4 integration, s (default 2.5e-4).
    #[serde(default)]
    pub rfcdm_step: Option<Spanned<f64>>,
    /// The position loop's feedforward (default rigid): in a torque validation with
    /// `mode = "position_loop"`, and in every playback of an energy comparison and a
    /// pick-point search's whole-stack comparison.
    #[serde(default)]
    pub feedforward: Option<Feedforward>,
}

/// The feedforward of the position loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Feedforward {
    /// PD only.
    None,
    /// The rigid model's motor torque `J_m I ddtheta + tau / I` (the default).
    Rigid,
    /// The inverse RFCDM's motor torque, with its motor angles (link angle plus the
    /// reducer deflection, times I) as the references.
    Rfcdm,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BoundaryKind {
    /// Position and velocity fixed at both ends (accelerations free).
    PositionVelocity,
    /// All of eq. (12), with the jerk penalty.
    Full,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MethodKind {
    Direct,
    Indirect,
}

/// `[planning]`: how the energy-optimal trajectory is planned.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanningSection {
    /// Rigid core of the planning model (default urdf).
    #[serde(default)]
    pub core: Option<CoreKind>,
    /// Boundary conditions (default full: all of eq. (12) with the jerk penalty).
    #[serde(default)]
    pub boundary: Option<BoundaryKind>,
    /// Jerk penalty for `full`, N²·m²·s⁴ (default per experiment).
    #[serde(default)]
    pub jerk_penalty: Option<Spanned<f64>>,
    /// Method whose trajectory is played in the virtual prototype (default direct);
    /// the other one is solved too, as a check, when `check_with_other` (default true).
    #[serde(default)]
    pub method: Option<MethodKind>,
    #[serde(default)]
    pub check_with_other: Option<bool>,
    /// Direct method: basis functions per joint (default per experiment).
    #[serde(default)]
    pub basis: Option<Spanned<i64>>,
    /// Enforce the drive file's motor torque limits (eq. (11); default true).
    #[serde(default)]
    pub torque_limits: Option<bool>,
    /// Trapezoid profile's acceleration fraction (default 0.25).
    #[serde(default)]
    pub trapezoid_accel_fraction: Option<Spanned<f64>>,
    /// What every task's plan minimises in a pick-point search (default `j`).
    #[serde(default)]
    pub objective: Option<ObjectiveKind>,
}

/// The objective of the energy-optimal plans of a pick-point search.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ObjectiveKind {
    /// J of eq. (10), the paper's.
    J,
    /// The drive model's grid energy (drive file's policy), under the drive limits.
    GridEnergy,
}

/// The value of an optional spanned number, or `default`.
pub fn value_or<T: Copy>(v: &Option<Spanned<T>>, default: T) -> T {
    v.as_ref().map(|v| *v.get_ref()).unwrap_or(default)
}

/// A solid of the `[cell]` section: a box (`size`) or an upright cylinder (`radius`,
/// `length`), centred at `center` (m) and turned by `yaw` (rad) about the vertical.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellSolid {
    /// Name in reports (default: the key, e.g. "pallet", or "obstacle <k>").
    #[serde(default)]
    pub name: Option<String>,
    #[serde(default)]
    pub size: Option<Spanned<Vec<f64>>>,
    #[serde(default)]
    pub radius: Option<Spanned<f64>>,
    #[serde(default)]
    pub length: Option<Spanned<f64>>,
    pub center: Spanned<Vec<f64>>,
    #[serde(default)]
    pub yaw: Option<Spanned<f64>>,
}

/// `[cell.stack]`: the box stack as built, layer by layer (`src/cell/stack.rs`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellStack {
    /// m
    pub box_size: Spanned<Vec<f64>>,
    /// Boxes along x, along y, layers.
    pub counts: Spanned<Vec<i64>>,
    /// Centre of the whole stack, m.
    pub center: Spanned<Vec<f64>>,
    /// Horizontal gap between neighbours, m (default 0.005).
    #[serde(default)]
    pub gap: Option<Spanned<f64>>,
    /// Boxes already placed (default: all).
    #[serde(default)]
    pub placed: Option<Spanned<i64>>,
}

/// `[cell]`: the cell every played trajectory is checked against (the allowed-collision
/// matrix is the one next to the URDF, `x.urdf` -> `x.acm.toml`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellSection {
    /// Clearance the robot and payload keep from the cell and between links, m.
    pub safety_distance: Spanned<f64>,
    /// Floor height, m (default 0); `floor = false` for none.
    #[serde(default)]
    pub floor: Option<Spanned<toml::Value>>,
    #[serde(default)]
    pub pallet: Option<CellSolid>,
    #[serde(default)]
    pub conveyor: Option<CellSolid>,
    #[serde(default)]
    pub obstacle: Vec<CellSolid>,
    #[serde(default)]
    pub stack: Option<CellStack>,
}
