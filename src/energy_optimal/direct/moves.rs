//! Palletizing moves (issue 11): one energy-optimal motion over [0, T] for a task pick -
//! lift - transfer - approach - place, in the piecewise family of `moves_piecewise`:
//! the lift and the approach exactly vertical by construction (a sextic time law of
//! the height on the vertical line, the joints by the closed-form IK), the transfer in
//! joint space (the quintic Hermite interpolant of the junction states plus the
//! Legendre corrections of the direct method), C2 at the junctions, with the times
//! `s_l`, `s_a` of the junctions and the vertical laws' end rates chosen by the
//! optimiser.
//!
//! Decision variables: the coefficients `c` (joint-major, `basis` per joint) and
//! `[s_l, s_a, p_l, q_l, r_l, p_a, q_a, r_a]` (the normalised junction times and the
//! vertical laws' normalised rates there, `moves_piecewise`).
//!
//! Constraints, all inequalities scaled to be dimensionless:
//! * segment times: `(g - s_l) / g <= 0`, `(s_l + g - s_a) / g <= 0`,
//!   `(s_a - 1 + g) / g <= 0` with the minimum separation `g` =
//!   [`MovesOptions::min_gap`] (so `0 < s_l < s_a < 1`, at least `g T` apart).
//! * the drive limits of `grid_fit` (peak torque with the friction estimate, torque-speed
//!   line, link speed) at `limit_points` check points, a quarter of them in each
//!   vertical piece and half in the transfer, at fixed local times of their pieces.
//! * a [`PathConstraint`] (optional), one row `g(seg, theta) <= 0` per check point (at a
//!   fixed local time of its piece, so it moves with `s_l`, `s_a`); `g` may be only
//!   piecewise smooth (the closest pair of a clearance switches): the usual setting of
//!   trajectory optimisation (TrajOpt, CHOMP), which works because the solver sees one
//!   smooth piece at a time near a solution.
//!
//! The vertical motion needs no rows: the tool's horizontal deviation over the lift and
//! the approach is the IK's rounding (measured at every output sample and reported,
//! [`MovesPlan::vertical_deviation`]).
//!
//! Objective ([`MovesObjective`]): J (eq. (10)) plus the jerk penalty of the full
//! boundary conditions, by Gauss-Legendre quadrature on each piece (the transfer with
//! `direct.quadrature` points, each vertical piece with
//! [`MovesOptions::vertical_quadrature`]) as a sum of squares, or the smoothed grid
//! energy of `grid` by the same quadrature, plus the same jerk penalty. J is solved by
//! default ([`MovesMethod::Auto`]) by Levenberg-Marquardt over the augmented Lagrangian
//! (`lm_al`), the grid energy (not a sum of squares) by the augmented Lagrangian over
//! BFGS (`nlp`), which J can also use ([`MovesMethod::Bfgs`]); BFGS starts from the
//! inverse Gauss-Newton matrix of J's rows. Gradients: module doc of `moves_nlp`
//! (finite differences of the joint states for the eight non-coefficient variables).
//! Trial points keep `s_l`, `s_a` in boxes inside (0, 1); where two junctions come
//! closer than a quarter of the minimum gap the family is not evaluated (a non-finite
//! value, which both solvers reject).
//!
//! Check points of the path constraint (a clearance query costs about 50 us, so the
//! rows are few): [`MovesOptions::check_points`] (a quarter in each vertical piece, half
//! in the transfer), then after each solve the plan is checked at every output sample
//! (`output_dt`, 1 ms); in every run of consecutive samples with `g > path_tolerance`
//! the worst sample is added as a check point and the problem re-solved from the last
//! optimum, at most [`MovesOptions::max_rounds`] times. The returned plan keeps
//! `g <= path_tolerance` at every output sample, or the solve fails with
//! [`PathInfeasible`](crate::energy_optimal::PlanError::PathInfeasible) (time, segment
//! and the constraint's description of the worst sample; also when a fixed end point
//! violates it, or when the NLP stopped with it violated). A solve that stopped with a
//! drive limit violated at its check points fails with that limit
//! ([`LimitsInfeasible`](crate::energy_optimal::PlanError::LimitsInfeasible) or
//! [`SpeedInfeasible`](crate::energy_optimal::PlanError::SpeedInfeasible), the joint and
//! the last iterate's value). Otherwise a solve that does not converge fails with
//! [`NlpNoConvergence`](crate::energy_optimal::PlanError::NlpNoConvergence); a last
//! iterate is never returned. [`crate::interrupt`] ends the solve with
//! [`Interrupted`](crate::energy_optimal::PlanError::Interrupted).
//!
//! This file owns the problem, options and result types; the family is in
//! `moves_piecewise`, the NLP in `moves_nlp`, the solve with its rounds and checks in
//! `moves_solve`.

use super::DirectOptions;
use super::grid_fit::JointLimits;
use super::moves_piecewise::PiecewiseTrajectory;
use crate::energy_optimal::grid::GridModel;
use crate::energy_optimal::path::{PathConstraint, ToolPoint};
use crate::energy_optimal::{PlanningModel, Problem, Solution};

/// What the moves solve minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum MovesObjective {
    /// J (eq. (10)) plus the jerk penalty with the full boundary conditions.
    J,
    /// The smoothed model grid energy (`grid`), plus the same jerk penalty.
    GridEnergy,
}

/// The inner method of the moves solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub enum MovesMethod {
    /// Levenberg-Marquardt for J, BFGS for the grid energy.
    #[default]
    Auto,
    /// The augmented Lagrangian over BFGS (`nlp`), for either objective.
    Bfgs,
    /// The augmented Lagrangian over Levenberg-Marquardt (`lm_al`); J only (the grid
    /// energy is not a sum of squares: such a request is bad input).
    LevenbergMarquardt,
}

/// A palletizing task for the planner.
pub struct MovesProblem<'a, M: PlanningModel> {
    /// Model, joint-space pick (`start`) and place (`goal`), duration and boundary
    /// conditions. Its `torque_limits` and `speed_limits` are not used: the drive limits
    /// are `limits`.
    pub base: Problem<'a, M>,
    /// The tool point of the planned joints.
    pub tool: &'a dyn ToolPoint,
    /// Vertical lift after the pick and approach height above the place, m (> 0).
    pub lift: f64,
    pub approach: f64,
    /// The drive model: the friction estimate of the limit rows, and the grid objective
    /// (of the planned joints, or of those and the model's dependent joints, joint 4
    /// held or following joint 1: [`GridModel::of_model`]).
    pub grid: &'a GridModel,
    /// Drive limits, one per planned joint.
    pub limits: Vec<JointLimits>,
    pub objective: MovesObjective,
    /// A path inequality (e.g. the clearance), when there is one.
    pub path: Option<&'a dyn PathConstraint>,
}

/// Options of [`super::solve_moves`].
#[derive(Debug, Clone)]
pub struct MovesOptions {
    /// Basis, quadrature, drive-limit check points, output sampling (its
    /// `max_iterations` and `tolerance` are not used).
    pub direct: DirectOptions,
    /// BFGS (or Levenberg-Marquardt) iterations per augmented-Lagrangian round (a round that runs out only
    /// updates the multipliers; the last round must converge).
    pub max_inner: usize,
    /// Gauss-Legendre points of each vertical piece (the transfer has
    /// `direct.quadrature`).
    pub vertical_quadrature: usize,
    /// Minimum normalised separation of 0, s_l, s_a and 1.
    pub min_gap: f64,
    /// Initial s_l and s_a of a cold start (the vertical laws then end at 1.5 times
    /// their mean speed, with zero acceleration).
    pub initial_segments: (f64, f64),
    /// Initial uniform check points of the path constraint.
    pub check_points: usize,
    /// Largest accepted scaled path value `g` at an output sample.
    pub path_tolerance: f64,
    /// Rounds of added check points (after the first solve).
    pub max_rounds: usize,
    /// Augmented-Lagrangian rounds per solve.
    pub max_outer: usize,
    /// Inner stop: the largest gradient component of the augmented Lagrangian at most
    /// this times `|f_0|` (the objective at the start) per unit variable (default
    /// 1e-4; along the objective's curvature (~1e3 per unit coefficient) it leaves at
    /// most `g^2 / (2 H) ~ 1e-5` J of the objective).
    pub gradient_tolerance: f64,
    /// The inner method.
    pub method: MovesMethod,
    /// Levenberg-Marquardt's inner stop: the largest gradient component of the augmented
    /// Lagrangian at most this times `|f_0|` per unit variable (default 1e-6, a hundred
    /// times tighter than BFGS's).
    pub lm_gradient_tolerance: f64,
}

impl Default for MovesOptions {
    fn default() -> Self {
        MovesOptions {
            direct: DirectOptions {
                basis: 12,
                quadrature: 40,
                ..Default::default()
            },
            max_inner: 400,
            vertical_quadrature: 16,
            min_gap: 0.05,
            initial_segments: (0.25, 0.75),
            check_points: 40,
            path_tolerance: 1e-3,
            max_rounds: 6,
            max_outer: 30,
            gradient_tolerance: 1e-4,
            method: MovesMethod::Auto,
            lm_gradient_tolerance: 1e-6,
        }
    }
}

/// A moves optimum.
#[derive(Debug, Clone)]
pub struct MovesPlan {
    /// The trajectory sampled at `output_dt`, J, the objective, BFGS iterations, the
    /// boundary residual, the rigid motor torques' peaks against the peak torques
    /// (`limits_met`, `limit_violation`: without the friction estimate the limit rows
    /// add), the NLP's gradient.
    pub solution: Solution,
    /// Coefficients (joint-major) and the optimum as a trajectory.
    pub coeffs: Vec<f64>,
    pub traj: PiecewiseTrajectory,
    pub objective: MovesObjective,
    /// End of the lift and start of the approach, normalised and in s.
    pub s_lift: f64,
    pub s_approach: f64,
    pub t_lift: f64,
    pub t_approach: f64,
    /// The vertical laws' normalised end rates `[p_l, q_l, r_l, p_a, q_a, r_a]`
    /// (`moves_piecewise`).
    pub rates: [f64; 6],
    /// J (eq. (10)) of the plan by the quadrature, N²·m²·s (also in `solution`).
    pub j: f64,
    /// The smoothed model grid energy (J, without the jerk term), with that objective.
    pub grid_energy: Option<f64>,
    /// Largest horizontal distance of the tool point from the pick (lift) and from the
    /// place (approach) over the output samples within each vertical segment, m (the
    /// IK's rounding: the family is vertical there by construction).
    pub vertical_deviation: [f64; 2],
    /// `|z(s_l) - z_pick - lift|` and `|z(s_a) - z_place - approach|`, m.
    pub height_error: [f64; 2],
    /// Largest path value `g` over the output samples (at most `path_tolerance`).
    pub path_max: Option<f64>,
    /// Largest scaled constraint violation at the check points (the NLP's).
    pub violation: f64,
    /// Objective evaluations over all rounds.
    pub evaluations: usize,
    /// Solves (1 + the rounds of added check points) and the final check points.
    pub solves: usize,
    pub check_points: usize,
}

impl MovesPlan {
    /// The optimum's variables, a warm start of [`super::solve_moves`]: the
    /// coefficients, then `[s_l, s_a, p_l, q_l, r_l, p_a, q_a, r_a]`.
    pub fn variables(&self) -> Vec<f64> {
        let mut x = self.coeffs.clone();
        x.extend([self.s_lift, self.s_approach]);
        x.extend(self.rates);
        x
    }
}
