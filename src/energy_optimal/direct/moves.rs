//! Palletizing moves (issue 11): one continuous energy-optimal motion over [0, T] for a
//! task pick - lift - transfer - approach - place, in the direct method's trajectory
//! family (poly7 between the joint-space pick and place plus the Legendre corrections,
//! the boundary conditions of eq. (12)), with the times at which the vertical segments
//! end chosen by the optimiser.
//!
//! Decision variables: the coefficients `c` (joint-major, `basis` per joint) and the
//! normalised times `s_l` (end of the lift) and `s_a` (start of the approach).
//!
//! Constraints, all scaled to be dimensionless:
//! * vertical segments (equalities): with fixed `sigma_k = k / K`, k = 1..K
//!   ([`MovesOptions::vertical_nodes`]), the lift nodes `u_k = s_l sigma_k` and the
//!   approach nodes `u_k = 1 - (1 - s_a) sigma_k` carry the rows
//!   `(x(u_k) - x_end) / L_v = 0`, `(y(u_k) - y_end) / L_v = 0` (`x_end` the tool point at
//!   the pick, resp. the place; `L_v` = [`MovesOptions::vertical_scale`]), and
//!   `(z(s_l) - z_pick - lift) / L_v = 0`, `(z(s_a) - z_place - approach) / L_v = 0`. The
//!   tool point and its Jacobian come from a [`ToolPoint`]. The derivative of a row by
//!   `s_l` (or `s_a`) is its chain `dp/dtheta dtheta/du` times `du_k / ds = sigma_k`.
//!   Between the nodes the vertical motion holds only approximately: the tool's
//!   horizontal deviation at every output sample is measured and reported
//!   ([`MovesPlan::vertical_deviation`]).
//! * segment times: `(g - s_l) / g <= 0`, `(s_l + g - s_a) / g <= 0`,
//!   `(s_a - 1 + g) / g <= 0` with the minimum separation `g` =
//!   [`MovesOptions::min_gap`] (so `0 < s_l < s_a < 1`, at least `g T` apart).
//! * the drive limits of `grid_fit` (peak torque with the friction estimate, torque-speed
//!   line, link speed) at the `limit_points` check points: `GridNlp`'s rows.
//! * a [`PathConstraint`] (optional), one row `g(seg(u_c), theta(u_c)) <= 0` per check
//!   point `u_c`; the segment of a check point follows the current `s_l`, `s_a`, and `g`
//!   may be only piecewise smooth (the closest pair of a clearance switches; a point
//!   changes segment when `s_l` or `s_a` crosses it, which the row's gradient does not
//!   see): the usual setting of trajectory optimisation (TrajOpt, CHOMP), which works
//!   because the solver sees one smooth piece at a time near a solution.
//!
//! Objective ([`MovesObjective`]): J (eq. (10)) plus the jerk penalty of the full
//! boundary conditions, as the Gauss-Legendre sum of squares of `residuals` (the value
//! `|r|^2`, its gradient `2 A^T r`), or the smoothed grid energy of `grid_fit`
//! (`GridNlp`'s objective, plus the same jerk penalty). Neither depends on `s_l`, `s_a`.
//! J is solved by default ([`MovesMethod::Auto`]) by Levenberg-Marquardt over the
//! augmented Lagrangian (`lm_al`): J's rows, the equalities and the active
//! inequalities as residual rows `sqrt(rho / 2) (h + mu / rho)`, `sqrt(rho / 2) max(0,
//! g + mu / rho)`, with the vertical rows' own curvature `sum (mu + rho h) grad^2 h`
//! added to the Gauss-Newton matrix (`moves_nlp`; the tool point's Hessian by central
//! differences of its analytic Jacobian). Without that term Gauss-Newton's model is
//! poor wherever the multipliers are large (the tool point is nonlinear in the joints):
//! measured on the Fig. 6 task, plain Gauss-Newton needed 400 iterations per
//! augmented-Lagrangian round with the damping at 1e8-1e9, with the term 7-10. The grid
//! energy (not a sum of squares) is solved by the general NLP of `nlp` (the augmented
//! Lagrangian over BFGS, the equalities as PHR equality terms), which J can also use
//! ([`MovesMethod::Bfgs`]). BFGS's preconditioner: the inverse Gauss-Newton matrix of
//! J's torque residuals at the start, as in `grid_solve`, with the mean of its diagonal
//! for `s_l` and `s_a`. Levenberg-Marquardt keeps the trial `s_l`, `s_a` in [0, 1]
//! (outside it the basis polynomials grow without bound).
//!
//! Why a global polynomial struggles here (measured, issue 11): over the lift the tool's
//! x and y are fixed, so joint 1 is fixed, and a polynomial cannot be constant on an
//! interval and then move; the rows hold at the nodes only, and more nodes per segment
//! make them nearly dependent (the corrections vanish to third order at the ends).
//!
//! Check points of the path constraint (a clearance query costs about 50 us, so the
//! rows are few): [`MovesOptions::check_points`] uniform points, then after each solve
//! the plan is checked at every output sample (`output_dt`, 1 ms); in every run of
//! consecutive samples with `g > path_tolerance` the worst sample is added as a check
//! point and the problem re-solved from the last optimum, at most
//! [`MovesOptions::max_rounds`] times. The returned plan keeps `g <= path_tolerance` at
//! every output sample, or the solve fails with [`PathInfeasible`](crate::energy_optimal::PlanError::PathInfeasible) (time,
//! segment and the constraint's description of the worst sample; also when a fixed end
//! point violates it, or when the NLP stopped with it violated). A solve that stopped
//! with a drive limit violated at its check points fails with that limit
//! ([`LimitsInfeasible`](crate::energy_optimal::PlanError::LimitsInfeasible) or
//! [`SpeedInfeasible`](crate::energy_optimal::PlanError::SpeedInfeasible), the joint and
//! the last iterate's value: measured on the shipped pick-point stack, most tasks that
//! did not converge needed 1.1-1.9 times joint 1's peak torque at their durations).
//! Otherwise a solve that does not converge fails with [`NlpNoConvergence`](crate::energy_optimal::PlanError::NlpNoConvergence); a last iterate is never
//! returned. [`crate::interrupt`] ends the solve with [`Interrupted`](crate::energy_optimal::PlanError::Interrupted).
//!
//! This file owns the problem, options and result types; the NLP is in `moves_nlp`,
//! the solve with its rounds and checks in `moves_solve`.

use super::DirectOptions;
use super::basis::BasisTrajectory;
use super::grid_fit::JointLimits;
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
    /// The drive model: the friction estimate of the limit rows, and the grid objective.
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
    /// Nodes K per vertical segment (default 3). Measured on the Fig. 6 task (basis 12):
    /// with 3 nodes the tool's horizontal deviation between them is about 1.1-1.3 mm at
    /// the 1 ms samples. More nodes hold the path closer but cost objective, because the
    /// polynomial family must bend to keep joint 1 still over the lift (Levenberg-
    /// Marquardt, measured on 2026-12-12, objective J + jerk at basis 12 / 14 / 16 / 18):
    /// K = 3: 2811.9 / 2732.3 / 2730.8 / 2701.3 (deviation 1.1-1.5 mm); K = 4: no
    /// convergence / 3171.8 / 2907.4 / 2838.5 (0.2-0.6 mm); K = 5 did not converge at any
    /// of them (the rows at the first nodes are tiny and alike: the corrections vanish to
    /// third order at the ends).
    pub vertical_nodes: usize,
    /// Length that scales the vertical rows, m (the NLP's tolerance 1e-4 is then 1e-4 of
    /// it at the nodes).
    pub vertical_scale: f64,
    /// Minimum normalised separation of 0, s_l, s_a and 1.
    pub min_gap: f64,
    /// Initial s_l and s_a of a cold start.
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
    /// 1e-4). Tighter is not reachable: the penalty of the stiff vertical rows (`rho`
    /// up to ~1e7 on rows of ~100 per unit coefficient) puts the gradient that the
    /// Armijo search can still resolve on f's rounding (`sqrt(eps |f| H)`) near 0.1;
    /// along the objective's own curvature (~1e3) the gradient 1e-4 |f_0| leaves at most
    /// `g^2 / (2 H) ~ 1e-5` J of the objective (measured: 1e-5 and 1e-4 |f_0| give the
    /// same J to 1e-5 relative).
    pub gradient_tolerance: f64,
    /// The inner method.
    pub method: MovesMethod,
    /// Levenberg-Marquardt's inner stop: the largest gradient component of the augmented
    /// Lagrangian at most this times `|f_0|` per unit variable (default 1e-6, a hundred
    /// times tighter than BFGS's; measured on the Fig. 6 task its objective agrees with
    /// BFGS's to 6e-6 relative).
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
            vertical_nodes: 3,
            vertical_scale: 0.01,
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
    /// Coefficients (joint-major) and the optimum as a basis trajectory.
    pub coeffs: Vec<f64>,
    pub traj: BasisTrajectory,
    pub objective: MovesObjective,
    /// End of the lift and start of the approach, normalised and in s.
    pub s_lift: f64,
    pub s_approach: f64,
    pub t_lift: f64,
    pub t_approach: f64,
    /// J (eq. (10)) of the plan by the quadrature, N²·m²·s (also in `solution`).
    pub j: f64,
    /// The smoothed model grid energy (J, without the jerk term), with that objective.
    pub grid_energy: Option<f64>,
    /// Largest horizontal distance of the tool point from the pick (lift) and from the
    /// place (approach) over the output samples within each vertical segment, m.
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
