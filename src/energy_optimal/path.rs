//! What a palletizing move's planner sees of the cell and of the tool: the segments of a
//! task (lift, transfer, approach), the generic path inequality [`PathConstraint`] (the
//! clearance is one, to be implemented outside `energy_optimal` over the cell checker), and the
//! tool point of the planned joints [`ToolPoint`] (the palletizer's closed form,
//! [`PalletizerKinematics`]). The solver is `direct::solve_moves`.

use crate::kinematics::PalletizerKinematics;

/// Which part of a palletizing task a point of the motion is in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Segment {
    Lift,
    Transfer,
    Approach,
}

impl Segment {
    /// The segment of normalised time `u` when the lift ends at `s_lift` and the
    /// approach starts at `s_approach` (the boundaries belong to the vertical segments).
    pub fn at(u: f64, s_lift: f64, s_approach: f64) -> Segment {
        if u <= s_lift {
            Segment::Lift
        } else if u >= s_approach {
            Segment::Approach
        } else {
            Segment::Transfer
        }
    }
}

impl std::fmt::Display for Segment {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Segment::Lift => "lift",
            Segment::Transfer => "transfer",
            Segment::Approach => "approach",
        })
    }
}

/// An inequality on the planned joints along the motion, `g <= 0` feasible, scaled to be
/// dimensionless (e.g. the clearance `(safety - d(theta)) / safety`). Implemented outside
/// energy_optimal (the cell's implementation belongs in src/experiments/, over the cell
/// checker; energy_optimal does not import crate::cell). The tests implement a ball and
/// a plane on the tool point (tests/moves.rs).
pub trait PathConstraint: Send + Sync {
    /// g at the planned joint angles `theta` (the model's n joints) in segment `seg`; its
    /// gradient dg/dtheta into `grad` (length n) when given.
    fn value(&self, seg: Segment, theta: &[f64], grad: Option<&mut [f64]>) -> f64;
    /// What is closest at `theta`, for an infeasibility report (e.g. "payload / box
    /// (2, 3, 5)").
    fn describe(&self, seg: Segment, theta: &[f64]) -> String;
}

/// The tool point of the planned joints.
pub trait ToolPoint: Send + Sync {
    /// Tool point (world, m) at the planned joints `theta`; its Jacobian `d p_i /
    /// d theta_k` (m/rad) into `jac` (row major, 3 rows of `theta.len()`) when given.
    fn tool_point(&self, theta: &[f64], jac: Option<&mut [f64]>) -> [f64; 3];
    /// The planned joints while the tool point moves on the vertical line through
    /// `point` (world, m) at height `z[0]` above it with the height's time derivatives
    /// `z[1..4]`: `out[k] = [theta, dtheta, ddtheta, dddtheta]` of planned joint k. False
    /// when the point is out of reach (then `out` is unspecified).
    fn vertical_state(&self, point: [f64; 3], z: [f64; 4], out: &mut [[f64; 4]]) -> bool;
    /// An owned copy, for a planned trajectory that outlives the problem.
    fn boxed(&self) -> std::sync::Arc<dyn ToolPoint>;
}

/// The palletizer's closed form: joints 1-3 planned (joint 4 does not move the tool
/// point, so it may be held or follow joint 1).
impl ToolPoint for PalletizerKinematics {
    fn tool_point(&self, theta: &[f64], jac: Option<&mut [f64]>) -> [f64; 3] {
        let th = [theta[0], theta[1], theta[2], 0.0];
        if let Some(out) = jac {
            let n = theta.len();
            let j = self.tool_jacobian(&th);
            for i in 0..3 {
                for k in 0..n {
                    out[i * n + k] = if k < 3 { j[i][k] } else { 0.0 };
                }
            }
        }
        self.tool_position(&th)
    }
    /// The closed form of [`PalletizerKinematics::vertical_state`] (joint 4 is the
    /// planning model's: only joints 1-3 are handed out, and joint 4's limits are not
    /// checked here).
    fn vertical_state(&self, point: [f64; 3], z: [f64; 4], out: &mut [[f64; 4]]) -> bool {
        match self.inverse([point[0], point[1], point[2] + z[0]], 0.0) {
            Ok(th) => {
                let st = self.vertical_rates(th, z);
                let n = out.len().min(3);
                out[..n].copy_from_slice(&st[..n]);
                true
            }
            Err(_) => false,
        }
    }
    fn boxed(&self) -> std::sync::Arc<dyn ToolPoint> {
        std::sync::Arc::new(self.clone())
    }
}
