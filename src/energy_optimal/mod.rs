//! Energy-optimal trajectory planning, the paper's Sec. 3: between fixed pick and place
//! configurations in a fixed time, minimise the energy index (eq. (10))
//!
//! ```text
//! J = integral_0^T  T_m^T T_m  dt,   T_m = J_m I ddtheta + tau(theta, dtheta, ddtheta) / I
//! ```
//!
//! (motor-side torques of the rigid model with rotor inertia, joints 1-3; theta4 is either
//! held at its start value, [`RobotModel::palletizer`], or planned from theta1 so that the
//! carried box keeps its yaw, `theta4 = yaw - theta1`, [`RobotModel::palletizer_keeping_yaw`]),
//! subject to the boundary conditions of eq. (12) and, in the direct method, the motor
//! torque limits of eq. (11).
//!
//! Two methods solve the same problems and are checked against each other:
//! * [`indirect`]: the Euler-Lagrange equations of eq. (13)-(15) for `F = T_m^T T_m` as a
//!   first-order system (eq. (16)) with state X of 12 components (`theta`,
//!   `dtheta` and the two Ostrogradsky momenta, equivalent to the paper's
//!   `(theta, dtheta, ddtheta, dddtheta)`), integrated by RK4 (eq. (17)), solved by
//!   multiple shooting with Newton's method on exact (dual-number) Jacobians.
//! * [`direct`]: the 7th-degree polynomial plus a Legendre basis of corrections that
//!   vanish at both ends with as many derivatives as the boundary conditions fix, J by
//!   Gauss-Legendre quadrature, minimised by Levenberg-Marquardt on the torque
//!   residuals; torque limits by an augmented Lagrangian.
//!
//! Palletizing moves (issue 11: one continuous motion pick - lift - transfer - approach -
//! place, vertical lift and approach as equalities, the segment times chosen by the
//! optimiser, a generic path inequality such as the clearance) are planned by the direct
//! method too: `direct::solve_moves`, with the segments and the path-constraint and
//! tool-point traits in [`path`].
//!
//! The paper's boundary value problem is over-determined (NOTES.md): F depends on
//! theta up to its second derivative, so the Euler-Lagrange equations are 4th order and
//! admit 12 conditions, not 18. Two well-posed versions are implemented
//! ([`Boundary`]): position and velocity fixed at both ends (accelerations free), and
//! all of eq. (12) with a small jerk penalty `eps |dddtheta|^2` added to F (6th
//! order, 18 conditions). Without the penalty and with end accelerations fixed no
//! minimiser exists: J keeps falling towards the free-acceleration optimum.
//!
//! Units: torques N·m (motor side), J in N²·m²·s, E in J, angles rad, time s.

pub mod direct;
pub mod grid;
pub mod indirect;
pub mod path;

use crate::drives::Drives;
use crate::dynamics::core::RigidCore;
use crate::dynamics::rnea::RneaWorkspace;
use crate::dynamics::scalar::{Scalar, c};
use crate::trajectory::{Sampled, Trajectory};
use num_dual::Dual64;
use thiserror::Error;

/// A model of motor-side torques of the planned joints, autonomous in time.
pub trait PlanningModel: Sync {
    /// Number of planned joints.
    fn n(&self) -> usize;
    /// Motor-side torques (N·m) of the planned joints for planned coordinates and their
    /// first two derivatives. `scratch` comes from [`PlanningModel::scratch`].
    fn motor_torques<T: Scalar>(
        &self,
        scratch: &mut Scratch<T>,
        q: &[T],
        dq: &[T],
        ddq: &[T],
        out: &mut [T],
    );
    /// Scratch memory for [`PlanningModel::motor_torques`].
    fn scratch<T: Scalar>(&self) -> Scratch<T>;
    /// Motor speed of joint k for link speed `dq` (rad/s at the motor), for E.
    fn motor_speed(&self, k: usize, dq: f64) -> f64;
    /// How many joints the model moves or holds besides the planned ones (their drives
    /// draw power too: the palletizer's joint 4, held or following joint 1). They come
    /// after the planned joints, in the robot's order; none by default. At most
    /// `MAX_PLANNED - n()`.
    fn dependents(&self) -> usize {
        0
    }
    /// The link rate of dependent joint `j` (0-based among the dependents) as a linear
    /// map of the planned rates: `dtheta_j = sum_k a[k] dtheta_k` (zero for a held joint,
    /// `-1` on joint 1 for a joint 4 that keeps the box's yaw).
    fn dependent_rate_map(&self, _j: usize) -> [f64; MAX_PLANNED] {
        [0.0; MAX_PLANNED]
    }
    /// [`PlanningModel::motor_torques`] of the planned joints into `out[..n()]`, then the
    /// motor-side torques (N·m) of the dependent joints into `out[n()..]` (as many as
    /// `out` holds, at most `dependents()`), from the same inverse dynamics.
    fn motor_torques_with_dependents<T: Scalar>(
        &self,
        scratch: &mut Scratch<T>,
        q: &[T],
        dq: &[T],
        ddq: &[T],
        out: &mut [T],
    ) {
        let n = self.n();
        self.motor_torques(scratch, q, dq, ddq, &mut out[..n]);
    }
    /// Torques and their derivatives in closed form, when the model has one (faster
    /// than the dual-number passes, and checked against them in the tests). Generic, so
    /// that the indirect method's sensitivities can differentiate it once more.
    fn torque_jacobian_closed_form<T: Scalar>(
        &self,
        _q: &[T],
        _dq: &[T],
        _ddq: &[T],
    ) -> Option<TorqueJacobian<T>> {
        None
    }
}

/// Scratch memory of a planning model.
#[derive(Debug, Clone)]
pub struct Scratch<T> {
    ws: Option<RneaWorkspace<T>>,
    q: Vec<T>,
    dq: Vec<T>,
    ddq: Vec<T>,
    tau: Vec<T>,
}

/// The palletizer's planning model: a rigid core with the drives' rotor inertia and
/// reduction, `T_m = J_m I ddtheta + tau / I` for joints `0..planned`; the remaining
/// joints are held at `held` (at rest), or, with `keep_yaw = Some(yaw)` (and `held`
/// empty, 3 planned joints of 4), joint 4 follows joint 1 as `theta4 = yaw - theta1`.
#[derive(Debug, Clone)]
pub struct RobotModel<'a> {
    pub core: &'a RigidCore,
    pub drives: &'a Drives,
    pub planned: usize,
    pub held: Vec<f64>,
    /// The carried box's yaw `theta1 + theta4` (rad) kept along the motion, when joint 4
    /// follows joint 1.
    pub keep_yaw: Option<f64>,
}

impl<'a> RobotModel<'a> {
    /// Plan joints 1-3 of a 4-joint robot with joint 4 held at `theta4`.
    pub fn palletizer(core: &'a RigidCore, drives: &'a Drives, theta4: f64) -> Self {
        RobotModel {
            core,
            drives,
            planned: 3,
            held: vec![theta4],
            keep_yaw: None,
        }
    }

    /// Plan joints 1-3 of a 4-joint robot with joint 4 following joint 1,
    /// `theta4 = yaw - theta1`, so that the flange and the carried box keep the yaw
    /// `theta1 + theta4 = yaw` (rad) all the way: the box leaves the conveyor and reaches
    /// the stack's grid with the same yaw. The constraint is holonomic, so the model
    /// stays autonomous; J (eq. (10)) stays that of joints 1-3 (joint 4 carries no
    /// load but its rotor's inertia and friction: its flange does not turn about the
    /// vertical).
    pub fn palletizer_keeping_yaw(core: &'a RigidCore, drives: &'a Drives, yaw: f64) -> Self {
        RobotModel {
            core,
            drives,
            planned: 3,
            held: Vec::new(),
            keep_yaw: Some(yaw),
        }
    }

    /// The fourth joint's value, rate and acceleration for planned joints `q`, `dq`,
    /// `ddq` (only with `keep_yaw`).
    fn follower<T: Scalar>(&self, q: &[T], dq: &[T], ddq: &[T]) -> Option<[T; 3]> {
        self.keep_yaw
            .map(|yaw| [c::<T>(yaw) - q[0], -dq[0], -ddq[0]])
    }

    /// The motor torques of the planned joints (and of the dependent ones, after them,
    /// when `dependents`): `T_m = J_m I ddtheta + tau / I` with `tau` the core's inverse
    /// dynamics of all joints (a held joint at rest, the follower `theta4 = yaw -
    /// theta1`).
    #[inline]
    fn torques_into<T: Scalar>(
        &self,
        s: &mut Scratch<T>,
        q: &[T],
        dq: &[T],
        ddq: &[T],
        out: &mut [T],
        dependents: bool,
    ) {
        let p = self.planned;
        let z = c::<T>(0.0);
        for k in 0..p {
            s.q[k] = q[k];
            s.dq[k] = dq[k];
            s.ddq[k] = ddq[k];
        }
        for (j, h) in self.held.iter().enumerate() {
            s.q[p + j] = c(*h);
            s.dq[p + j] = z;
            s.ddq[p + j] = z;
        }
        if let Some([a, b, cc]) = self.follower(q, dq, ddq) {
            (s.q[p], s.dq[p], s.ddq[p]) = (a, b, cc);
        }
        let ws = s.ws.as_mut().expect("robot scratch has a workspace");
        self.core
            .inverse_dynamics_into(ws, &s.q, &s.dq, &s.ddq, 1.0, &mut s.tau);
        let last = if dependents {
            (p + self.dependents()).min(out.len())
        } else {
            p
        };
        for k in 0..last {
            let d = &self.drives[k];
            out[k] = s.ddq[k] * (d.rotor_inertia() * d.ratio()) + s.tau[k] * (1.0 / d.ratio());
        }
    }
}

impl PlanningModel for RobotModel<'_> {
    fn n(&self) -> usize {
        self.planned
    }
    fn scratch<T: Scalar>(&self) -> Scratch<T> {
        let n = self.core.n();
        let z = c::<T>(0.0);
        Scratch {
            ws: Some(RneaWorkspace::new(self.core.rdm())),
            q: vec![z; n],
            dq: vec![z; n],
            ddq: vec![z; n],
            tau: vec![z; n],
        }
    }
    #[inline]
    fn motor_torques<T: Scalar>(
        &self,
        s: &mut Scratch<T>,
        q: &[T],
        dq: &[T],
        ddq: &[T],
        out: &mut [T],
    ) {
        self.torques_into(s, q, dq, ddq, out, false);
    }
    fn dependents(&self) -> usize {
        self.held.len() + usize::from(self.keep_yaw.is_some())
    }
    fn dependent_rate_map(&self, j: usize) -> [f64; MAX_PLANNED] {
        let mut a = [0.0; MAX_PLANNED];
        // the follower is the first (and only) dependent; held joints are at rest
        if j == 0 && self.keep_yaw.is_some() {
            a[0] = -1.0;
        }
        a
    }
    fn motor_torques_with_dependents<T: Scalar>(
        &self,
        s: &mut Scratch<T>,
        q: &[T],
        dq: &[T],
        ddq: &[T],
        out: &mut [T],
    ) {
        self.torques_into(s, q, dq, ddq, out, true);
    }
    fn motor_speed(&self, k: usize, dq: f64) -> f64 {
        self.drives[k].ratio() * dq
    }
    fn torque_jacobian_closed_form<T: Scalar>(
        &self,
        q: &[T],
        dq: &[T],
        ddq: &[T],
    ) -> Option<TorqueJacobian<T>> {
        let RigidCore::Reduced { model, .. } = self.core else {
            return None;
        };
        let follows = usize::from(self.keep_yaw.is_some());
        if self.planned + self.held.len() + follows != 4 {
            return None;
        }
        let p = self.planned;
        let zero = c::<T>(0.0);
        let (mut qq, mut vv, mut aa) = ([zero; 4], [zero; 4], [zero; 4]);
        for k in 0..p {
            qq[k] = q[k];
            vv[k] = dq[k];
            aa[k] = ddq[k];
        }
        for (j, h) in self.held.iter().enumerate() {
            qq[p + j] = c(*h);
        }
        if let Some([a, b, cc]) = self.follower(q, dq, ddq) {
            (qq[p], vv[p], aa[p]) = (a, b, cc);
        }
        let (tau, mut jq, mut jv, mut ja) = model.inverse_dynamics_jacobian(&qq, &vv, &aa);
        // the rows of the planned joints, then of the dependent ones (the closed form is
        // the full 4-joint model, verified against its source on all four joints, so
        // the dependent rows are as exact as the planned ones)
        let rows = 4;
        if follows == 1 {
            // chain rule through theta4 = yaw - theta1: d/dx1 picks up -d/dx4
            for i in 0..rows {
                jq[i][0] = jq[i][0] - jq[i][p];
                jv[i][0] = jv[i][0] - jv[i][p];
                ja[i][0] = ja[i][0] - ja[i][p];
            }
        }
        let mut r = TorqueJacobian::<T>::zero();
        for i in 0..rows {
            let d = &self.drives[i];
            let inv = 1.0 / d.ratio();
            let rotor = d.rotor_inertia() * d.ratio();
            r.t[i] = aa[i] * rotor + tau[i] * inv;
            for k in 0..p {
                r.jq[i][k] = jq[i][k] * inv;
                r.jdq[i][k] = jv[i][k] * inv;
                r.jddq[i][k] = ja[i][k] * inv;
                if i == k {
                    r.jddq[i][k] += rotor;
                }
            }
        }
        if follows == 1 {
            // the follower's rotor: ddtheta4 = -ddtheta1
            let d = &self.drives[p];
            r.jddq[p][0] -= d.rotor_inertia() * d.ratio();
        }
        Some(r)
    }
}

/// A model with constant unit-free inertia and nothing else, `T = scale * ddq`: the
/// closed-form test problem (scale 0 leaves only a jerk penalty).
#[derive(Debug, Clone)]
pub struct ConstantInertia {
    pub n: usize,
    pub scale: f64,
}

impl PlanningModel for ConstantInertia {
    fn n(&self) -> usize {
        self.n
    }
    fn scratch<T: Scalar>(&self) -> Scratch<T> {
        Scratch {
            ws: None,
            q: vec![],
            dq: vec![],
            ddq: vec![],
            tau: vec![],
        }
    }
    fn motor_torques<T: Scalar>(
        &self,
        _s: &mut Scratch<T>,
        _q: &[T],
        _dq: &[T],
        ddq: &[T],
        out: &mut [T],
    ) {
        for k in 0..self.n {
            out[k] = ddq[k] * self.scale;
        }
    }
    fn motor_speed(&self, _k: usize, dq: f64) -> f64 {
        dq
    }
}

/// Boundary conditions.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub enum Boundary {
    /// Position and velocity (zero) fixed at both ends; accelerations free. 4th-order
    /// Euler-Lagrange equations, 12 conditions: well posed.
    PositionVelocity,
    /// All of eq. (12): position, zero velocity and zero acceleration at both ends,
    /// with `jerk_penalty * |dddtheta|^2` (N²·m²·s⁴) added to F: 6th order, 18
    /// conditions.
    Full { jerk_penalty: f64 },
}

impl Boundary {
    pub fn jerk_penalty(&self) -> f64 {
        match self {
            Boundary::PositionVelocity => 0.0,
            Boundary::Full { jerk_penalty } => *jerk_penalty,
        }
    }
    pub fn label(&self) -> String {
        match self {
            Boundary::PositionVelocity => "position+velocity fixed".into(),
            Boundary::Full { jerk_penalty } => {
                format!("eq. (12) in full, jerk penalty {jerk_penalty:e}")
            }
        }
    }
}

/// A point-to-point energy-optimal planning problem.
#[derive(Debug, Clone)]
pub struct Problem<'m, M: PlanningModel> {
    pub model: &'m M,
    /// Planned joints' start and goal, rad.
    pub start: Vec<f64>,
    pub goal: Vec<f64>,
    /// Running time, s.
    pub duration: f64,
    pub boundary: Boundary,
    /// Motor torque limits |T_m,k| <= limit (N·m), enforced by the direct method.
    pub torque_limits: Option<Vec<f64>>,
    /// Link speed limits |dtheta_k| <= limit (rad/s, e.g. min(URDF, motor limit / I)),
    /// enforced by the direct method.
    pub speed_limits: Option<Vec<f64>>,
}

/// Why a solve failed.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum PlanError {
    #[error("bad planning problem: {0}")]
    BadInput(String),
    /// The solver stopped without meeting its convergence test. `residual` is the
    /// tested measure at the last iterate: the indirect method's largest shooting
    /// residual, the direct method's scaled gradient (module docs of [`direct`] and
    /// [`indirect`]).
    #[error("{method} did not converge in {iterations} iterations (residual {residual:.3e})")]
    NoConvergence {
        method: &'static str,
        iterations: usize,
        residual: f64,
    },
    /// The torque limits are still violated by more than [`direct::LIMIT_TOLERANCE`]
    /// (relative) after the augmented-Lagrangian rounds: `needed` is the peak |T_m| of
    /// the worst joint (1-based) at the check points.
    #[error(
        "torque limits infeasible: joint {joint} needs {needed:.2} N m against a limit of {limit:.2} N m"
    )]
    LimitsInfeasible {
        joint: usize,
        needed: f64,
        limit: f64,
    },
    /// The grid-energy solve (augmented Lagrangian over BFGS) stopped without meeting
    /// its test: the largest gradient component (J per unit coefficient) and the largest
    /// scaled constraint violation at the last iterate.
    #[error(
        "{method} did not converge in {iterations} iterations (gradient {gradient:.3e} J/rad, constraint violation {violation:.3e})"
    )]
    NlpNoConvergence {
        method: &'static str,
        iterations: usize,
        gradient: f64,
        violation: f64,
    },
    /// The speed limits are still violated by more than [`direct::LIMIT_TOLERANCE`]
    /// (relative) after the augmented-Lagrangian rounds.
    #[error(
        "speed limits infeasible: joint {joint} needs {needed:.3} rad/s against a limit of {limit:.3} rad/s"
    )]
    SpeedInfeasible {
        joint: usize,
        needed: f64,
        limit: f64,
    },
    /// A path constraint ([`path::PathConstraint`], e.g. the clearance) stays violated:
    /// at time `time` (s) in `segment`, with the scaled value `value` > 0 of `g`;
    /// `what` is the constraint's own description of what is closest there. Raised
    /// when a fixed end point violates it, when the solve stopped with it violated, or
    /// when it stays violated at the 1 ms samples after the last round of added check
    /// points (`direct::solve_moves`).
    #[error("path constraint infeasible at t = {time:.3} s ({segment}): {what} (g = {value:.3e})")]
    PathInfeasible {
        time: f64,
        segment: path::Segment,
        value: f64,
        what: String,
    },
    /// A stop was asked for ([`crate::interrupt`]); the solvers poll it once per
    /// iteration.
    #[error("{method} interrupted after {iterations} iterations")]
    Interrupted {
        method: &'static str,
        iterations: usize,
    },
    #[error("{method}: the state became non-finite at t = {time:.4} s")]
    Diverged { method: &'static str, time: f64 },
    #[error("{method}: singular matrix ({what})")]
    Singular {
        method: &'static str,
        what: &'static str,
    },
}

/// A solved plan.
#[derive(Debug, Clone)]
pub struct Solution {
    pub method: &'static str,
    pub boundary: Boundary,
    /// The trajectory of the planned joints.
    pub trajectory: Sampled,
    /// Energy index of the planned joints (eq. (10)), N²·m²·s.
    pub j: f64,
    /// J plus the jerk penalty term (the objective actually minimised).
    pub objective: f64,
    /// Newton (indirect) or Levenberg-Marquardt (direct) iterations.
    pub iterations: usize,
    /// Largest violation of the boundary conditions (rad, rad/s, rad/s²).
    pub boundary_residual: f64,
    /// Largest |T_m| per planned joint over the trajectory, N·m.
    pub max_abs_tm: Vec<f64>,
    /// Whether |T_m| <= limit everywhere (checked at 1 ms), when limits were given.
    pub limits_met: Option<bool>,
    /// Worst relative violation of the limits at 1 ms, `max_k max(0, peak_k / L_k -
    /// 1)`, when limits were given (the direct method fails beyond
    /// [`direct::LIMIT_TOLERANCE`] at its own check points).
    pub limit_violation: Option<f64>,
    /// At the returned point: indirect, largest component of the shooting residual;
    /// direct, largest component of the gradient of the minimised sum of squares.
    pub solver_residual: f64,
}

/// Energy metrics of a trajectory under a planning model, by dense sampling (step
/// `dt`, trapezoidal rule): `(J, E)` with J in N²·m²·s (eq. (10)) and E in J (eq. (9),
/// `sum_k integral |T_m,k dtheta_m,k| dt`), and the largest |T_m| per joint.
pub fn energy_metrics<M: PlanningModel>(
    model: &M,
    traj: &dyn Trajectory,
    dt: f64,
) -> (f64, f64, Vec<f64>) {
    let n = model.n();
    let tt = traj.duration();
    let steps = (tt / dt).ceil().max(1.0) as usize;
    let h = tt / steps as f64;
    let mut s = model.scratch::<f64>();
    let (mut q, mut dq, mut ddq) = (
        vec![0.0; traj.n()],
        vec![0.0; traj.n()],
        vec![0.0; traj.n()],
    );
    let mut tm = vec![0.0; n];
    let (mut j, mut e) = (0.0, 0.0);
    let mut peak = vec![0.0f64; n];
    for i in 0..=steps {
        let t = i as f64 * h;
        traj.eval(t, &mut q, &mut dq, &mut ddq);
        model.motor_torques(&mut s, &q[..n], &dq[..n], &ddq[..n], &mut tm);
        let w = if i == 0 || i == steps { 0.5 * h } else { h };
        for k in 0..n {
            j += w * tm[k] * tm[k];
            e += w * (tm[k] * model.motor_speed(k, dq[k])).abs();
            peak[k] = peak[k].max(tm[k].abs());
        }
    }
    (j, e, peak)
}

/// Largest number of planned joints (fixed-size buffers in the inner loops).
pub const MAX_PLANNED: usize = 4;

/// Motor torques and their partial derivatives at one point: `d[i][k] = dT_i / dx_k`
/// for x = q (`jq`), dq (`jdq`) and ddq (`jddq`) of the planned joints `k`; rows `i`
/// are the planned joints, then the model's dependent joints
/// ([`PlanningModel::dependents`]), whose torques depend on the planned coordinates.
#[derive(Debug, Clone, Copy)]
pub struct TorqueJacobian<T = f64> {
    pub t: [T; MAX_PLANNED],
    pub jq: [[T; MAX_PLANNED]; MAX_PLANNED],
    pub jdq: [[T; MAX_PLANNED]; MAX_PLANNED],
    pub jddq: [[T; MAX_PLANNED]; MAX_PLANNED],
}

impl<T: Scalar> TorqueJacobian<T> {
    pub fn zero() -> Self {
        let z = c::<T>(0.0);
        TorqueJacobian {
            t: [z; MAX_PLANNED],
            jq: [[z; MAX_PLANNED]; MAX_PLANNED],
            jdq: [[z; MAX_PLANNED]; MAX_PLANNED],
            jddq: [[z; MAX_PLANNED]; MAX_PLANNED],
        }
    }
}

/// Motor torques and their partial derivatives with respect to q, dq and ddq at one
/// point, by forward-mode dual numbers (one pass per input), without allocation.
pub fn torque_jacobians<M: PlanningModel>(
    model: &M,
    s: &mut Scratch<Dual64>,
    q: &[f64],
    dq: &[f64],
    ddq: &[f64],
) -> TorqueJacobian {
    if let Some(r) = model.torque_jacobian_closed_form(q, dq, ddq) {
        return r;
    }
    torque_jacobians_dual(model, s, q, dq, ddq)
}

/// [`torque_jacobians`] by dual numbers only (the reference the closed form is checked
/// against).
pub fn torque_jacobians_dual<M: PlanningModel>(
    model: &M,
    s: &mut Scratch<Dual64>,
    q: &[f64],
    dq: &[f64],
    ddq: &[f64],
) -> TorqueJacobian {
    let n = model.n();
    let nr = n + model.dependents();
    debug_assert!(nr <= MAX_PLANNED);
    let mut r = TorqueJacobian::<f64>::zero();
    let zero = Dual64::from_re(0.0);
    let mut out = [zero; MAX_PLANNED];
    let mut a = [zero; MAX_PLANNED];
    let mut b = [zero; MAX_PLANNED];
    let mut cc = [zero; MAX_PLANNED];
    for k in 0..n {
        a[k] = Dual64::from_re(q[k]);
        b[k] = Dual64::from_re(dq[k]);
        cc[k] = Dual64::from_re(ddq[k]);
    }
    for which in 0..3 {
        for k in 0..n {
            match which {
                0 => a[k].eps = 1.0,
                1 => b[k].eps = 1.0,
                _ => cc[k].eps = 1.0,
            }
            model.motor_torques_with_dependents(s, &a[..n], &b[..n], &cc[..n], &mut out[..nr]);
            match which {
                0 => a[k].eps = 0.0,
                1 => b[k].eps = 0.0,
                _ => cc[k].eps = 0.0,
            }
            let dst = match which {
                0 => &mut r.jq,
                1 => &mut r.jdq,
                _ => &mut r.jddq,
            };
            for i in 0..nr {
                dst[i][k] = out[i].eps;
                r.t[i] = out[i].re;
            }
        }
    }
    r
}

/// Check a problem's inputs.
pub(crate) fn check_problem<M: PlanningModel>(p: &Problem<M>) -> Result<(), PlanError> {
    let n = p.model.n();
    if n == 0 || n > MAX_PLANNED {
        return Err(PlanError::BadInput(format!(
            "1 to {MAX_PLANNED} planned joints, got {n}"
        )));
    }
    if p.start.len() != n || p.goal.len() != n {
        return Err(PlanError::BadInput(format!(
            "start and goal need {n} joints, got {} and {}",
            p.start.len(),
            p.goal.len()
        )));
    }
    if !(p.duration.is_finite() && p.duration > 0.0) {
        return Err(PlanError::BadInput(format!(
            "duration {} s must be positive",
            p.duration
        )));
    }
    if p.start.iter().chain(&p.goal).any(|x| !x.is_finite()) {
        return Err(PlanError::BadInput("start or goal is not finite".into()));
    }
    if let Boundary::Full { jerk_penalty } = p.boundary {
        if !(jerk_penalty.is_finite() && jerk_penalty > 0.0) {
            return Err(PlanError::BadInput(format!(
                "the full boundary conditions of eq. (12) need a positive jerk penalty (got {jerk_penalty}): without it no minimiser exists"
            )));
        }
    }
    if let Some(l) = &p.torque_limits {
        if l.len() != n || l.iter().any(|x| !(x.is_finite() && *x > 0.0)) {
            return Err(PlanError::BadInput(
                "torque limits must be positive, one per planned joint".into(),
            ));
        }
    }
    if let Some(l) = &p.speed_limits {
        if l.len() != n || l.iter().any(|x| !(x.is_finite() && *x > 0.0)) {
            return Err(PlanError::BadInput(
                "speed limits must be positive, one per planned joint".into(),
            ));
        }
    }
    Ok(())
}

/// Largest |T_m| per joint at 1 ms, whether the limits hold (to 1e-6 relative) and the
/// worst relative violation `max_k max(0, peak_k / L_k - 1)`.
pub(crate) fn limit_check<M: PlanningModel>(
    model: &M,
    traj: &dyn Trajectory,
    limits: &Option<Vec<f64>>,
) -> (Vec<f64>, Option<bool>, Option<f64>) {
    let (_, _, peak) = energy_metrics(model, traj, 1e-3);
    let met = limits
        .as_ref()
        .map(|l| peak.iter().zip(l).all(|(p, l)| *p <= l * (1.0 + 1e-6)));
    let violation = limits.as_ref().map(|l| {
        peak.iter()
            .zip(l)
            .map(|(p, l)| (p / l - 1.0).max(0.0))
            .fold(0.0, f64::max)
    });
    (peak, met, violation)
}
