//! The plain data of a `torque_validation` scenario (Fig. 4): the trajectory, the
//! `[simulation]` section and the compared models.

use crate::dynamics::core::CoreKind;
use crate::experiments::config::{CellSection, EndPoint, SimulationSection};
use serde::Deserialize;
use toml::Spanned;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Profile {
    /// Trapezoidal ("door-shaped") velocity.
    Trapezoid,
    /// 7th-degree polynomial.
    Poly7,
}

/// `[trajectory]`: the played motion.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrajectorySection {
    pub profile: Spanned<Profile>,
    pub start: Spanned<EndPoint>,
    pub goal: Spanned<EndPoint>,
    /// s
    pub duration: Spanned<f64>,
    /// Trapezoid: fraction of the duration spent accelerating (and decelerating).
    #[serde(default)]
    pub accel_fraction: Option<Spanned<f64>>,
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
}
