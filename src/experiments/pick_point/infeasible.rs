//! Why a candidate pick point is infeasible: a typed reason, its text (the `reason`
//! column of `pick_points.csv`) and its category (the report's summary of reasons).
//! A candidate keeps the text and the category; only a candidate read back from a
//! file gets its category from the text.

use crate::energy_optimal::PlanError;
use crate::kinematics::IkError;
use std::fmt;

/// Why a candidate pick point, or one of its tasks, is infeasible.
#[derive(Debug, Clone, PartialEq)]
pub enum Infeasible {
    /// The carried box at the pick reaches into the stack's bounding box grown by the
    /// clearance (m).
    InsideStack { clearance: f64 },
    /// The pick point itself has no valid inverse kinematics.
    PickPoint(IkError),
    /// The task to box `index` (1-based, as in the paper) fails.
    Task { index: [usize; 3], why: TaskFailure },
    /// The candidate's conveyor (`[search] conveyor`) does not fit: `why`.
    Conveyor { why: String },
    /// Not evaluated to the end (`super::prune`): the score over `done` of the `boxes`
    /// tasks, `partial`, is above the pruning bound `bound`. Not a verdict on
    /// feasibility: the candidate cannot be the optimum.
    Pruned {
        partial: f64,
        bound: f64,
        done: usize,
        boxes: usize,
    },
}

/// Why one task fails.
#[derive(Debug, Clone, PartialEq)]
pub enum TaskFailure {
    /// Peak |T_m| of joint `joint` (1-based) above its limit, N·m (motor side).
    TorqueLimit {
        joint: usize,
        needed: f64,
        limit: f64,
    },
    /// The link speed of joint `joint` (1-based) stays above its limit, rad/s.
    SpeedLimit {
        joint: usize,
        needed: f64,
        limit: f64,
    },
    /// Joint `joint` (1-based) leaves its range: `value` rad at `t` s.
    JointRange { joint: usize, value: f64, t: f64 },
    /// The combined (parallelogram) limit `name` is violated: `value` rad at `t` s.
    CombinedLimit { name: String, value: f64, t: f64 },
    /// The planner stopped without converging; `residual` is its convergence measure
    /// at the last iterate (the direct method's scaled gradient).
    NoConvergence { residual: f64 },
    /// The planner failed otherwise.
    Solver(PlanError),
    /// The palletizing-move planner found no plan keeping the clearance rule
    /// (`PlanError::PathInfeasible`): at `t` s in `segment`, `what` is closest.
    PathInfeasible {
        t: f64,
        segment: String,
        what: String,
    },
    /// An end pose of the task (the pick at `t` = 0, the place at the end) breaks the
    /// clearance rule in `segment`, so no plan exists: `what` is closest.
    EndPose {
        t: f64,
        segment: String,
        what: String,
    },
    /// The task does not keep its clearance ([`super::clearance`]): at `t` s, robot
    /// link `link` is `distance` m (negative: penetration depth) from `other` (an
    /// obstacle or stack box, or another link); `safety` is the safety distance, m.
    Clearance {
        link: String,
        other: String,
        distance: f64,
        t: f64,
        safety: f64,
    },
}

/// The categories of the report's summary of reasons.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Category {
    InsideStack,
    Singular,
    OutOfReach,
    OnWaistAxis,
    TorqueLimit,
    SpeedLimit,
    JointRange,
    PickJointLimit,
    CombinedLimit,
    NoConvergence,
    SolverFailure,
    Clearance,
    Conveyor,
    Pruned,
}

impl Category {
    pub fn label(self) -> &'static str {
        match self {
            Category::InsideStack => "carried box at the pick inside the stack (or its clearance)",
            Category::Singular => "pick point at the singular full reach",
            Category::OutOfReach => "pick point out of reach",
            Category::OnWaistAxis => "pick point on the waist axis",
            Category::TorqueLimit => "a task exceeds a motor torque limit",
            Category::SpeedLimit => "a task exceeds a joint speed limit",
            Category::JointRange => "a task leaves a joint's range",
            Category::PickJointLimit => "pick point outside the joint limits",
            Category::Pruned => "pruned: its partial score is above the bound (not an optimum)",
            Category::CombinedLimit => "parallelogram limit (theta3 - theta2)",
            Category::NoConvergence => "solver did not converge",
            Category::SolverFailure => "solver failure",
            Category::Clearance => "a task collides or comes within the safety distance",
            Category::Conveyor => {
                "the conveyor does not fit (the carried box not above the floor, or the belt in the stack)"
            }
        }
    }

    /// The category a reason's text names. Only for reasons read back from a
    /// `pick_points.csv`, which keeps the text and not the type: first match wins, in
    /// this order.
    pub fn of_text(reason: &str) -> Category {
        const NEEDLES: [(&[&str], Category); 13] = [
            (&["pruned"], Category::Pruned),
            (&["conveyor: "], Category::Conveyor),
            (&["inside the stack"], Category::InsideStack),
            (&["comes within", "penetrates"], Category::Clearance),
            (&["singular"], Category::Singular),
            (&["unreachable"], Category::OutOfReach),
            (&["on the waist axis"], Category::OnWaistAxis),
            (&["torque limit"], Category::TorqueLimit),
            (&["speed limit"], Category::SpeedLimit),
            (&["leaves its range"], Category::JointRange),
            (&["outside its limits"], Category::PickJointLimit),
            (&["combined limit", "violated"], Category::CombinedLimit),
            (&["no convergence"], Category::NoConvergence),
        ];
        let r = reason.to_lowercase();
        NEEDLES
            .iter()
            .find(|(needles, _)| needles.iter().any(|n| r.contains(n)))
            .map_or(Category::SolverFailure, |(_, c)| *c)
    }
}

impl Infeasible {
    pub fn category(&self) -> Category {
        match self {
            Infeasible::InsideStack { .. } => Category::InsideStack,
            Infeasible::Pruned { .. } => Category::Pruned,
            Infeasible::Conveyor { .. } => Category::Conveyor,
            Infeasible::PickPoint(e) => match e {
                IkError::OnAxis { .. } => Category::OnWaistAxis,
                IkError::Unreachable { .. } => Category::OutOfReach,
                IkError::Singular { .. } => Category::Singular,
                IkError::JointLimit { .. } => Category::PickJointLimit,
                IkError::CombinedLimit { .. } => Category::CombinedLimit,
            },
            Infeasible::Task { why, .. } => match why {
                TaskFailure::TorqueLimit { .. } => Category::TorqueLimit,
                TaskFailure::SpeedLimit { .. } => Category::SpeedLimit,
                TaskFailure::JointRange { .. } => Category::JointRange,
                TaskFailure::CombinedLimit { .. } => Category::CombinedLimit,
                TaskFailure::NoConvergence { .. } => Category::NoConvergence,
                TaskFailure::Solver(_) => Category::SolverFailure,
                TaskFailure::Clearance { .. }
                | TaskFailure::PathInfeasible { .. }
                | TaskFailure::EndPose { .. } => Category::Clearance,
            },
        }
    }
}

impl fmt::Display for Infeasible {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Infeasible::InsideStack { clearance } => {
                write!(f, "carried box inside the stack (clearance {clearance} m)")
            }
            Infeasible::PickPoint(e) => write!(f, "{e}"),
            Infeasible::Task { index, why } => write!(f, "box {index:?}: {why}"),
            Infeasible::Conveyor { why } => write!(f, "conveyor: {why}"),
            Infeasible::Pruned {
                partial,
                bound,
                done,
                boxes,
            } => write!(
                f,
                "pruned: score {partial:.1} over {done} of {boxes} boxes, above the bound {bound:.1}"
            ),
        }
    }
}

impl fmt::Display for TaskFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TaskFailure::TorqueLimit {
                joint,
                needed,
                limit,
            } => write!(
                f,
                "torque limit of joint {joint} ({needed:.1} > {limit:.1} N m)"
            ),
            TaskFailure::SpeedLimit {
                joint,
                needed,
                limit,
            } => write!(
                f,
                "speed limit of joint {joint} ({needed:.3} > {limit:.3} rad/s)"
            ),
            TaskFailure::JointRange { joint, value, t } => write!(
                f,
                "joint {joint} leaves its range ({value:.3} rad at t = {t:.3} s)"
            ),
            TaskFailure::CombinedLimit { name, value, t } => {
                write!(f, "{name} violated ({value:.3} rad at t = {t:.3} s)")
            }
            TaskFailure::NoConvergence { residual } => {
                write!(f, "no convergence, residual {residual:.3e}")
            }
            TaskFailure::Solver(e) => write!(f, "{e}"),
            TaskFailure::PathInfeasible { t, segment, what } => write!(
                f,
                "the moves' planner found no plan that keeps the clearance rule: comes within the required distance at t = {t:.3} s ({segment}): {what}"
            ),
            TaskFailure::EndPose { t, segment, what } => write!(
                f,
                "the end pose at t = {t:.3} s ({segment}) breaks the clearance rule, so no plan exists: {what}"
            ),
            TaskFailure::Clearance {
                link,
                other,
                distance,
                t,
                safety,
            } if *distance < -crate::cell::sweep::CONTACT_TOLERANCE => write!(
                f,
                "link '{link}' penetrates '{other}' by {:.4} m at t = {t:.3} s (safety distance {safety} m)",
                -distance
            ),
            TaskFailure::Clearance {
                link,
                other,
                distance,
                t,
                safety,
            } => write!(
                f,
                "link '{link}' comes within {distance:.4} m of '{other}' at t = {t:.3} s (safety distance {safety} m)"
            ),
        }
    }
}

impl std::error::Error for Infeasible {}
