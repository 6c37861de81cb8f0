//! The plain data of a `torque_validation` scenario (Fig. 4): the trajectory, the
//! `[simulation]` section and the compared models.

use crate::dynamics::core::CoreKind;
use crate::experiments::config::{CellSection, EndPoint, SimulationSection};
use serde::Deserialize;
use std::path::PathBuf;
use toml::Spanned;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Profile {
    /// Trapezoidal ("door-shaped") velocity.
    Trapezoid,
    /// 7th-degree polynomial.
    Poly7,
    /// A trajectory file (`file`, CSV or JSON; see [`crate::trajectory_file`]).
    File,
}

/// `[trajectory]`: the played motion: a profile between `start` and `goal` in
/// `duration`, or (`profile = "file"`) the motion of a trajectory file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrajectorySection {
    pub profile: Spanned<Profile>,
    #[serde(default)]
    pub start: Option<Spanned<EndPoint>>,
    #[serde(default)]
    pub goal: Option<Spanned<EndPoint>>,
    /// s
    #[serde(default)]
    pub duration: Option<Spanned<f64>>,
    /// Trapezoid: fraction of the duration spent accelerating (and decelerating).
    #[serde(default)]
    pub accel_fraction: Option<Spanned<f64>>,
    /// `profile = "file"`: the file, relative to the scenario file.
    #[serde(default)]
    pub file: Option<Spanned<String>>,
    /// The file's path as the scenario reader resolved it.
    #[serde(skip)]
    pub file_path: Option<PathBuf>,
}

/// `[measured]`: measurements to put the models and the prototype against.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeasuredSection {
    /// CSV file (see [`crate::measured`]), relative to the scenario file.
    pub file: Spanned<String>,
    /// Shift the measurement by the estimated lag before comparing (default false).
    #[serde(default)]
    pub align: Option<bool>,
    /// The file's path as the scenario reader resolved it.
    #[serde(skip)]
    pub file_path: Option<PathBuf>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelKind {
    Rdm,
    Rfcdm,
}

/// `[[model]]`: one model compared with the virtual prototype.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelEntry {
    /// Label in reports and column names (`tau_<name>_<k>`); letters, digits, '_'.
    pub name: Spanned<String>,
    pub kind: ModelKind,
    pub core: CoreKind,
    /// Regression bound on max |T_model - T_vpm| for joints 1..3, link side, N·m.
    #[serde(default)]
    pub bound: Option<Spanned<Vec<f64>>>,
}

/// A torque validation as its scenario gives it.
#[derive(Debug, Clone)]
pub struct Config {
    pub name: String,
    pub description: String,
    pub trajectory: TrajectorySection,
    pub simulation: Option<SimulationSection>,
    pub models: Vec<ModelEntry>,
    /// `[cell]`: the played trajectory's clearance is checked when given.
    pub cell: Option<CellSection>,
    pub measured: Option<MeasuredSection>,
}
