//! The plain data of an `energy_comparison` scenario (Fig. 6 / Table 2): the task, the
//! planning and simulation sections, the trials and the regression bounds.

use crate::experiments::config::{CellSection, EndPoint, PlanningSection, SimulationSection};
use serde::Deserialize;
use toml::Spanned;

/// `[task]`: the pick-and-place task (Fig. 6).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskSection {
    pub pick: Spanned<EndPoint>,
    pub place: Spanned<EndPoint>,
    /// Running time, s; or give `mean_speed` instead.
    #[serde(default)]
    pub duration: Option<Spanned<f64>>,
    /// Maximum mean palletizing speed, m/s: `t_f = d / v_mean,max` (eq. (11)), with d
    /// the straight-line distance between the tool points.
    #[serde(default)]
    pub mean_speed: Option<Spanned<f64>>,
    /// Palletizing moves (issue 11): the vertical lift after the pick and the vertical
    /// approach before the place, m (both, or neither: the paper's point-to-point task).
    #[serde(default)]
    pub lift: Option<Spanned<f64>>,
    #[serde(default)]
    pub approach: Option<Spanned<f64>>,
    /// Peak tool speed of the baselines' vertical segments, m/s (default 1).
    #[serde(default)]
    pub vertical_speed: Option<Spanned<f64>>,
}

/// `[trials]`: the Table 2 analogue, perturbed repetitions in the virtual prototype.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrialsSection {
    /// Number of trials per trajectory (default 10, as in Table 2).
    #[serde(default)]
    pub count: Option<Spanned<i64>>,
    #[serde(default)]
    pub seed: Option<u64>,
    /// Payload mass drawn uniformly within +- this fraction of nominal (default 0.05).
    #[serde(default)]
    pub payload_tolerance: Option<Spanned<f64>>,
    /// Friction coefficients drawn uniformly within +- this fraction (default 0.3).
    #[serde(default)]
    pub friction_tolerance: Option<Spanned<f64>>,
}

/// `[bounds]`: regression bounds of an energy comparison, per cent.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnergyBounds {
    /// Smallest acceptable reduction of J (model) against poly7, %.
    #[serde(default)]
    pub min_reduction_j: Option<Spanned<f64>>,
    /// Smallest acceptable reduction of E_a (prototype, nominal) against poly7, %.
    #[serde(default)]
    pub min_reduction_ea: Option<Spanned<f64>>,
    /// Smallest acceptable reduction of the trial mean of E_a against poly7, %.
    #[serde(default)]
    pub min_reduction_trials: Option<Spanned<f64>>,
    /// Largest relative difference of J between the two methods, % (default 0.5).
    #[serde(default)]
    pub max_method_difference: Option<Spanned<f64>>,
}

/// An energy comparison as its scenario gives it.
#[derive(Debug, Clone)]
pub struct Config {
    pub name: String,
    pub description: String,
    pub task: TaskSection,
    pub planning: Option<PlanningSection>,
    pub simulation: Option<SimulationSection>,
    pub trials: Option<TrialsSection>,
    pub bounds: Option<EnergyBounds>,
    /// `[cell]`: every played trajectory's clearance is checked when given.
    pub cell: Option<CellSection>,
}
