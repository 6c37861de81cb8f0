//! Energy comparison, the paper's Fig. 6 and Table 2: one pick-and-place task planned as
//! a 7th-degree polynomial, a trapezoidal-velocity profile and an energy-optimal
//! trajectory ([`crate::energy_optimal`]); each is evaluated by the model (J of
//! eq. (10), E of eq. (9), peak motor torque against the limits of eq. (11)) and played
//! through the virtual prototype, whose motors are driven by the PD + feedforward
//! position loop (drive mode (b)) with the simulation-only friction on, giving E_a of
//! eq. (23). The Table 2 analogue repeats the prototype runs of the polynomial and the
//! optimum with seeded perturbations of payload mass and friction while the planner
//! keeps the nominal model.
//!
//! With `[task] lift` and `approach` the task is a palletizing move (issue 11, `moves`):
//! three-segment baselines, and J- and grid-optimal moves planned under the `[cell]`'s
//! clearance rule, certified by perturbed re-solves instead of the other method.
//!
//! With a `[cell]` and no moves, each optimum is checked to keep the clearance rule
//! (`clearance_constraint`: the point-to-point planner takes no path constraint).
//!
//! After the tasks, each trajectory kind's return move (place -> pick, empty gripper) is
//! planned and played (`returns`), reported apart with the cycle totals.
//!
//! `config` is what the scenario gives; `plan` solves the energy-optimal problem (and
//! checks it with the other method), `moves` the palletizing moves; `run` drives the stages; `trials` is Table 2;
//! `report` and `recording` present the result.

pub mod clearance_constraint;
pub mod config;
pub mod grid_report;
pub mod moves;
pub mod plan;
pub mod recording;
pub mod report;
pub mod return_moves;
pub mod returns;
pub mod run;
pub mod trials;

pub use config::Config;
pub use run::run;

use super::clearance::{CellSolidView, TrajectoryChecks};
use super::playback::TrajectoryClone;
use crate::dynamics::core::CoreKind;
use crate::virtual_prototype::VpmRecord;
use serde::Serialize;

/// One trajectory's metrics.
#[derive(Debug, Clone, Serialize)]
pub struct TrajectoryMetrics {
    pub name: String,
    /// eq. (10), N²·m²·s (model, joints 1-3).
    pub j: f64,
    /// eq. (9), J (model).
    pub e: f64,
    /// eq. (23) in the prototype, nominal, signed (regeneration counted), J.
    pub ea_signed: f64,
    /// eq. (23) with positive power only, J.
    pub ea_positive: f64,
    /// Peak |T_m| per joint 1-3 (model), N·m, motor side.
    pub max_tm: [f64; 3],
    /// Peak |T_m| per joint 1-3 in the prototype, N·m.
    pub max_tm_vpm: [f64; 3],
    pub limits: [f64; 3],
    pub within_limits: bool,
    /// The model's grid energy (drive model with the friction estimate, exact, 1 ms,
    /// over the plan's duration), J, per policy.
    pub e_grid_model: PolicyValues,
    /// The model's copper energy, J.
    pub copper_model: f64,
    /// The prototype's grid energy over the run (the plan's duration plus the settle
    /// time; standby included), J, per policy; the same in Wh per cycle.
    pub e_grid: PolicyValues,
    pub e_grid_wh: PolicyValues,
    /// The prototype's copper and inverter energy, J (all joints).
    pub copper_vpm: f64,
    pub inverter_vpm: f64,
    /// The prototype's energy balance residual (module `virtual_prototype::energy`), J.
    pub e_balance_residual: f64,
    /// Total time the servo's torque was clipped to the torque-speed curve, s (summed
    /// over joints), and the intervals.
    pub saturation_s: f64,
    pub saturation: Vec<LimitInterval>,
    /// Planned link speeds above `min(URDF speed, motor limit / I)`: per joint the peak.
    pub speed_exceeded: Vec<SpeedExcess>,
    /// The prototype's enforced joint limits (rapier), every hit.
    pub joint_limit_hits: Vec<JointLimitHit>,
    /// A joint limit acted, so the energy balance's residual includes the limit's work,
    /// which is not measured.
    pub limit_work_unmeasured: bool,
}

/// A hit of an enforced joint limit in the prototype.
#[derive(Debug, Clone, Serialize)]
pub struct JointLimitHit {
    /// 1-based.
    pub joint: usize,
    pub start_s: f64,
    pub duration_s: f64,
    /// The limit, rad, and how far beyond it the joint went at most, rad.
    pub limit_rad: f64,
    pub beyond_rad: f64,
}

/// Where a palletizing move's vertical segments end: the lift at `lift_end_s`, the
/// approach starts at `approach_start_s`, s.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct SegmentTimes {
    pub lift_end_s: f64,
    pub approach_start_s: f64,
}

/// One value per regeneration policy.
#[derive(Debug, Clone, Copy, Serialize, Default, PartialEq)]
pub struct PolicyValues {
    pub brake_resistor: f64,
    pub regenerate: f64,
}

impl PolicyValues {
    /// From values in [`crate::drives::Regeneration::ALL`] order.
    pub fn from_all(v: [f64; 2]) -> Self {
        PolicyValues {
            brake_resistor: v[0],
            regenerate: v[1],
        }
    }
    /// Under `p`.
    pub fn get(&self, p: crate::drives::Regeneration) -> f64 {
        match p {
            crate::drives::Regeneration::BrakeResistor => self.brake_resistor,
            crate::drives::Regeneration::Regenerate => self.regenerate,
        }
    }
}

/// A saturation interval of the prototype's servo.
#[derive(Debug, Clone, Serialize)]
pub struct LimitInterval {
    /// 1-based.
    pub joint: usize,
    pub start_s: f64,
    pub duration_s: f64,
    /// Largest demanded |T_m| and the curve there, N·m, motor side.
    pub peak_nm: f64,
    pub limit_nm: f64,
}

/// A planned link speed above its limit.
#[derive(Debug, Clone, Serialize)]
pub struct SpeedExcess {
    /// 1-based.
    pub joint: usize,
    /// Time of the peak, s.
    pub time_s: f64,
    /// |dtheta| at the peak and the limit, rad/s (link side).
    pub speed: f64,
    pub limit: f64,
}

/// One perturbed trial (Table 2 analogue).
#[derive(Debug, Clone, Serialize)]
pub struct Trial {
    pub payload_mass_kg: f64,
    pub friction_scale: f64,
    /// Grid energy (the drive file's policy) of the energy-optimal, the polynomial and
    /// the grid-optimal trajectory in the perturbed prototype, J.
    pub optimal_e_grid: f64,
    pub poly7_e_grid: f64,
    pub grid_optimal_e_grid: f64,
    /// E_a (signed, positive) of the energy-optimal and the polynomial trajectory, J.
    pub optimal_ea_signed: f64,
    pub optimal_ea_positive: f64,
    pub poly7_ea_signed: f64,
    pub poly7_ea_positive: f64,
}

/// The planner's report.
#[derive(Debug, Clone, Serialize)]
pub struct PlannerReport {
    pub method: String,
    pub boundary: String,
    pub core: CoreKind,
    pub iterations: usize,
    pub boundary_residual: f64,
    pub solver_residual: f64,
    /// J of the planned joints (eq. (10)) as the planner reports it, N²·m²·s.
    pub j: f64,
    /// The minimised objective (J plus the jerk penalty term).
    pub objective: f64,
    pub limits_met: Option<bool>,
    /// The other method's J on the same problem, and the relative difference, %.
    pub check_method: Option<String>,
    pub check_j: Option<f64>,
    pub check_difference_percent: Option<f64>,
    pub check_iterations: Option<usize>,
    pub wall_time_s: f64,
}

/// Everything an energy comparison produced.
#[derive(Debug, Clone)]
pub struct EnergyComparison {
    pub scenario: String,
    pub description: String,
    pub pick: [f64; 4],
    pub place: [f64; 4],
    pub duration: f64,
    /// Straight-line distance between the tool points, m.
    pub distance: f64,
    pub planner: PlannerReport,
    pub grid_planner: plan::GridPlanReport,
    /// The drive file's regeneration policy (the default of the outputs).
    pub policy: crate::drives::Regeneration,
    /// The position loop's feedforward in every playback.
    pub feedforward: crate::experiments::config::Feedforward,
    pub metrics: Vec<TrajectoryMetrics>,
    /// The trajectories (4 joints) and their nominal prototype records, same order.
    pub trajectories: Vec<Box<dyn TrajectoryClone>>,
    pub records: Vec<VpmRecord>,
    pub trials: Vec<Trial>,
    pub trials_payload_tolerance: f64,
    pub trials_friction_tolerance: f64,
    pub bounds: BoundsResult,
    pub active_names: Vec<String>,
    pub limits: [f64; 3],
    /// Clearance against the `[cell]` and joint-limit checks of each played
    /// trajectory (same order as `metrics`), on the first record's sample times.
    pub checks: Vec<TrajectoryChecks>,
    /// The cell's solids, for the recording (empty without a `[cell]`).
    pub cell: Vec<CellSolidView>,
    /// The palletizing moves (None: the paper's point-to-point task), and each
    /// trajectory's segment times (same order as `metrics`).
    pub moves: Option<moves::Moves>,
    pub segments: Vec<Option<SegmentTimes>>,
    /// The point-to-point task's clearance constraint at each optimum (empty with moves,
    /// whose planner takes it, or without a `[cell]`).
    pub clearance_constraint: Vec<clearance_constraint::ConstraintStatus>,
    /// The return moves (place -> pick, empty gripper) and the cycle totals.
    pub returns: Option<returns::Returns>,
}

impl EnergyComparison {
    /// Whether a played trajectory, or a return move, collides with the cell.
    pub fn collides(&self) -> bool {
        self.checks.iter().any(TrajectoryChecks::collides)
            || self
                .returns
                .as_ref()
                .is_some_and(returns::Returns::collides)
    }
    /// Whether an optimum of the point-to-point task violates the clearance rule (it is
    /// then not the clearance-feasible optimum).
    pub fn constraint_violated(&self) -> bool {
        self.clearance_constraint.iter().any(|c| !c.inactive)
    }
}

/// Regression bounds and whether they hold.
#[derive(Debug, Clone, Serialize, Default)]
pub struct BoundsResult {
    pub min_reduction_j: Option<f64>,
    pub min_reduction_ea: Option<f64>,
    pub min_reduction_trials: Option<f64>,
    pub max_method_difference: Option<f64>,
    pub reduction_j: f64,
    pub reduction_ea: f64,
    pub reduction_trials: Option<f64>,
    pub all_hold: bool,
}

impl EnergyComparison {
    /// poly7, trapezoid, the J-optimal and the grid-optimal trajectory, at the output period.
    pub fn plans(&self) -> Vec<super::PlanRef<'_>> {
        let dt = self.records.first().map(|r| r.output_dt).unwrap_or(1e-3);
        self.trajectories
            .iter()
            .map(|t| super::PlanRef {
                name: t.name().to_string(),
                trajectory: t.as_ref(),
                dt,
            })
            .collect()
    }
}

super::timeseries_experiment!(EnergyComparison, |v| {
    v.bounds.all_hold && !v.collides() && !v.constraint_violated()
});
