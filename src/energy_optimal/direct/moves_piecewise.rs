//! The trajectory family of the palletizing moves (issue 11): three pieces whose lift
//! and approach are exactly vertical by construction.
//!
//! With the task's duration T, the normalised time `u = t / T`, the end of the lift
//! `s_l` and the start of the approach `s_a` (`0 < s_l < s_a < 1`):
//!
//! * lift, `u in [0, s_l]`: the tool point on the vertical line from the pick,
//!   `p = pick + z(t) e_z`, with the local time `xi = u / s_l` and the sextic time law
//!   `z(xi) = xi^3 (a0 + a1 xi + a2 xi^2 + a3 xi^3)`: at rest with zero acceleration at
//!   the pick (z, z', z'' = 0 at `xi = 0`), `z = L` (= `lift`) at `xi = 1` with the end
//!   rates `z' = s_l L p_l`, `z'' = s_l^2 L q_l`, `z''' = s_l^3 L r_l` (`p_l`, `q_l`,
//!   `r_l` the first three u-derivatives of z at `s_l` over L: decision variables;
//!   [`VERTICAL`] is the basis of the four end values). The joints are the closed-form
//!   IK of the point with their rates, accelerations and jerks by the planar Jacobian
//!   ([`ToolPoint::vertical_state`],
//!   [`crate::kinematics::PalletizerKinematics::vertical_state`]).
//! * approach, `u in [s_a, 1]`: the mirror image, the height above the place
//!   `w(xi)` of the same form in `xi = (1 - u) / (1 - s_a)` with `L` = `approach` and
//!   the rates `p_a`, `q_a`, `r_a` (the sigma-derivatives of w at `s_a` over L,
//!   `sigma = 1 - u`: `p_a > 0` descends); at rest at the place.
//! * transfer, `u in [s_l, s_a]`, `v = (u - s_l) / (s_a - s_l)`, duration
//!   `D = (s_a - s_l) T`: per joint the quintic Hermite interpolant ([`HERMITE`]) of
//!   theta, `D dtheta`, `D^2 ddtheta` of the vertical pieces at both junctions, plus
//!   the Legendre corrections of the direct method `sum_j c_ij phi_j(v)`,
//!   `phi_j = 4^3 v^3 (1 - v)^3 P_j(2v - 1)` (`basis`, m = 3), which vanish with their
//!   first two derivatives at both ends.
//!
//! So theta, dtheta and ddtheta are continuous at `s_l` and `s_a` (C2, the order of
//! eq. (12)'s boundary conditions: the motor torques are continuous); the jerk may
//! jump there (the jerk penalty integrates it piece by piece). Measured on the Fig. 6
//! task (basis 14, 2026-12-12): J + jerk 3147.7 with this family, 3211.0 with a C3
//! variant (septic Hermite, corrections vanishing to third order, the vertical laws'
//! end jerk matched): the jerk's continuity costs objective, and the penalty does not
//! ask for it. At the pick and the place the motion is at rest with zero acceleration
//! (eq. (12) in full; with the position-velocity boundary this is a restriction of the
//! family); the jerk there is free, as in the direct method's family.
//!
//! Variables: the coefficients `c` (joint-major) and the eight of [`EXTRA`]:
//! `[s_l, s_a, p_l, q_l, r_l, p_a, q_a, r_a]`. A [`Shape`] is the family at one such
//! vector (the junction states computed once); [`PiecewiseTrajectory`] the planned result.

use super::basis::{JointStates, basis_at};
use crate::energy_optimal::MAX_PLANNED;
use crate::energy_optimal::path::{Segment, ToolPoint};
use crate::trajectory::{Sampled, Trajectory};
use std::sync::Arc;

/// The non-coefficient variables: s_l, s_a, p_l, q_l, r_l, p_a, q_a, r_a.
pub(super) const EXTRA: usize = 8;

/// A polynomial of degree up to 7, coefficients of `v^0 .. v^7`.
type Poly = [f64; 8];

/// The quintic Hermite basis on [0, 1]: value, first and second derivative at 0,
/// then at 1 (each basis function has that one derivative 1 and the other five 0).
const HERMITE: [Poly; 6] = [
    [1.0, 0.0, 0.0, -10.0, 15.0, -6.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, -6.0, 8.0, -3.0, 0.0, 0.0],
    [0.0, 0.0, 0.5, -1.5, 1.5, -0.5, 0.0, 0.0],
    [0.0, 0.0, 0.0, 10.0, -15.0, 6.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, -4.0, 7.0, -3.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 0.5, -1.0, 0.5, 0.0, 0.0],
];

/// The vertical laws' basis, sextics with the factor `xi^3` (at rest with zero
/// acceleration at 0): value and first three derivatives at 1.
const VERTICAL: [Poly; 4] = [
    [0.0, 0.0, 0.0, 20.0, -45.0, 36.0, -10.0, 0.0],
    [0.0, 0.0, 0.0, -10.0, 25.0, -21.0, 6.0, 0.0],
    [0.0, 0.0, 0.0, 2.0, -5.5, 5.0, -1.5, 0.0],
    [0.0, 0.0, 0.0, -1.0 / 6.0, 0.5, -0.5, 1.0 / 6.0, 0.0],
];

/// A polynomial's value and first three derivatives at v.
fn poly(c: &Poly, v: f64) -> [f64; 4] {
    let mut out = [0.0; 4];
    for (k, &ck) in c.iter().enumerate() {
        if ck == 0.0 {
            continue;
        }
        let kf = k as f64;
        let p = |e: i32| if e < 0 { 0.0 } else { v.powi(e) };
        let k = k as i32;
        out[0] += ck * p(k);
        out[1] += ck * kf * p(k - 1);
        out[2] += ck * kf * (kf - 1.0) * p(k - 2);
        out[3] += ck * kf * (kf - 1.0) * (kf - 2.0) * p(k - 3);
    }
    out
}

/// What is fixed for a task: sizes, duration, the vertical lines, the smallest
/// separation of 0, s_l, s_a, 1 at which the family is still evaluated.
#[derive(Debug, Clone)]
pub(super) struct Frame {
    /// Planned joints and corrections per joint.
    pub(super) n: usize,
    pub(super) nb: usize,
    /// T, s.
    pub(super) tt: f64,
    /// Tool point at the pick and at the place, m.
    pub(super) points: [[f64; 3]; 2],
    /// Lift and approach heights, m.
    pub(super) heights: [f64; 2],
    /// Below this normalised separation the family is not evaluated (None).
    pub(super) min_piece: f64,
}

/// A point of the family in its piece's local time (`xi` of the module doc; `v` in
/// the transfer), with the correction basis there (the transfer only).
#[derive(Debug, Clone)]
pub(super) struct Where {
    pub(super) seg: Segment,
    pub(super) xi: f64,
    pub(super) basis: Vec<[f64; 4]>,
}

impl Where {
    pub(super) fn new(seg: Segment, xi: f64, nb: usize) -> Self {
        let basis = match seg {
            Segment::Transfer => basis_at(nb, 3, xi),
            _ => Vec::new(),
        };
        Where { seg, xi, basis }
    }
}

/// The family at one variable vector.
#[derive(Debug, Clone)]
pub(super) struct Shape {
    pub(super) frame: Frame,
    pub(super) s_l: f64,
    pub(super) s_a: f64,
    /// Local end rates (V, A, J) of the lift and the approach laws.
    ends: [[f64; 3]; 2],
    /// Per joint theta and its first three derivatives at t_l and at t_a (time units;
    /// the transfer matches the first three).
    junction: [[[f64; 4]; MAX_PLANNED]; 2],
    pub(super) coeffs: Vec<f64>,
}

impl Shape {
    /// The family at `x = [c, s_l, s_a, p_l, q_l, r_l, p_a, q_a, r_a]`; None when two of 0, s_l,
    /// s_a, 1 are closer than `min_piece` or a junction is out of reach.
    pub(super) fn new(frame: &Frame, tool: &dyn ToolPoint, x: &[f64]) -> Option<Shape> {
        let np = frame.n * frame.nb;
        let e = &x[np..np + EXTRA];
        let (s_l, s_a) = (e[0], e[1]);
        let g = frame.min_piece;
        if !(s_l >= g && s_a - s_l >= g && 1.0 - s_a >= g) || e.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let lens = [s_l, 1.0 - s_a];
        let mut ends = [[0.0; 3]; 2];
        for k in 0..2 {
            let l = frame.heights[k];
            for r in 0..3 {
                ends[k][r] = lens[k].powi(r as i32 + 1) * l * e[2 + 3 * k + r];
            }
        }
        let mut s = Shape {
            frame: frame.clone(),
            s_l,
            s_a,
            ends,
            junction: [[[0.0; 4]; MAX_PLANNED]; 2],
            coeffs: x[..np].to_vec(),
        };
        let mut st = [[0.0; 4]; MAX_PLANNED];
        for (k, seg) in [(0, Segment::Lift), (1, Segment::Approach)] {
            if !s.vertical(tool, seg, 1.0, &mut st[..frame.n]) {
                return None;
            }
            s.junction[k][..frame.n].copy_from_slice(&st[..frame.n]);
        }
        Some(s)
    }

    /// Normalised length of a piece.
    pub(super) fn length(&self, seg: Segment) -> f64 {
        match seg {
            Segment::Lift => self.s_l,
            Segment::Transfer => self.s_a - self.s_l,
            Segment::Approach => 1.0 - self.s_a,
        }
    }

    /// The piece and local time of a global normalised time.
    pub(super) fn local(&self, u: f64) -> (Segment, f64) {
        let seg = Segment::at(u, self.s_l, self.s_a);
        let xi = match seg {
            Segment::Lift => u / self.s_l,
            Segment::Transfer => (u - self.s_l) / (self.s_a - self.s_l),
            Segment::Approach => (1.0 - u) / (1.0 - self.s_a),
        };
        (seg, xi.clamp(0.0, 1.0))
    }

    /// The height law of a vertical piece at local time xi: the height above its end
    /// point and its time derivatives (m, m/s, ...).
    pub(super) fn height(&self, seg: Segment, xi: f64) -> [f64; 4] {
        let k = usize::from(seg == Segment::Approach);
        let l = self.frame.heights[k];
        let [v, a, j] = self.ends[k];
        let b: Vec<[f64; 4]> = VERTICAL.iter().map(|c| poly(c, xi)).collect();
        let lt = self.length(seg) * self.frame.tt;
        // d/dt = (+-) d/dxi / lt: the approach's local time runs backwards
        let sign = if k == 0 { 1.0 } else { -1.0 };
        let mut z = [0.0; 4];
        for r in 0..4 {
            let d = l * b[0][r] + v * b[1][r] + a * b[2][r] + j * b[3][r];
            z[r] = d * (sign / lt).powi(r as i32);
        }
        z
    }

    /// The joints of a vertical piece at local time xi; false when out of reach.
    fn vertical(&self, tool: &dyn ToolPoint, seg: Segment, xi: f64, out: &mut [[f64; 4]]) -> bool {
        let k = usize::from(seg == Segment::Approach);
        tool.vertical_state(self.frame.points[k], self.height(seg, xi), out)
    }

    /// The joints (theta, dtheta, ddtheta, dddtheta per planned joint, time units) at a
    /// point; false when a vertical piece is out of reach there.
    pub(super) fn state(&self, tool: &dyn ToolPoint, w: &Where, out: &mut [[f64; 4]]) -> bool {
        match w.seg {
            Segment::Transfer => {
                self.transfer(w.xi, &w.basis, out);
                true
            }
            seg => self.vertical(tool, seg, w.xi, out),
        }
    }

    /// The transfer at local time v with the correction basis `b` there.
    fn transfer(&self, v: f64, b: &[[f64; 4]], out: &mut [[f64; 4]]) {
        let (n, nb) = (self.frame.n, self.frame.nb);
        let d = (self.s_a - self.s_l) * self.frame.tt;
        let h: Vec<[f64; 4]> = HERMITE.iter().map(|c| poly(c, v)).collect();
        let dp = [1.0, d, d * d];
        for i in 0..n {
            let (ja, jb) = (self.junction[0][i], self.junction[1][i]);
            let e: Vec<f64> = (0..6)
                .map(|k| if k < 3 { ja[k] } else { jb[k - 3] } * dp[k % 3])
                .collect();
            let mut s = [0.0; 4];
            for r in 0..4 {
                s[r] = (0..6).map(|k| h[k][r] * e[k]).sum();
                s[r] += (b.iter().enumerate())
                    .map(|(j, bj)| self.coeffs[i * nb + j] * bj[r])
                    .sum::<f64>();
            }
            for r in 0..4 {
                out[i][r] = s[r] / d.powi(r as i32);
            }
        }
    }

    /// The joints at global normalised time u.
    pub(super) fn state_at(&self, tool: &dyn ToolPoint, u: f64, out: &mut [[f64; 4]]) -> bool {
        let (seg, xi) = self.local(u.clamp(0.0, 1.0));
        self.state(tool, &Where::new(seg, xi, self.frame.nb), out)
    }
}

/// A planned palletizing move: the family of the module doc at the optimum, with the
/// tool point it was planned for.
#[derive(Clone)]
pub struct PiecewiseTrajectory {
    pub(super) shape: Shape,
    pub(super) tool: Arc<dyn ToolPoint>,
}

impl std::fmt::Debug for PiecewiseTrajectory {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PiecewiseTrajectory")
            .field("shape", &self.shape)
            .finish_non_exhaustive()
    }
}

impl PiecewiseTrajectory {
    /// End of the lift and start of the approach, s.
    pub fn segment_times(&self) -> (f64, f64) {
        let tt = self.shape.frame.tt;
        (self.shape.s_l * tt, self.shape.s_a * tt)
    }

    /// The piece of time t (the junctions belong to the vertical pieces).
    pub fn segment(&self, t: f64) -> Segment {
        let tt = self.shape.frame.tt;
        Segment::at(t / tt, self.shape.s_l, self.shape.s_a)
    }

    /// theta, dtheta, ddtheta, dddtheta of every planned joint at time t (clamped to
    /// [0, T]). A vertical point out of reach (never at a plan's samples: the solve
    /// checks every output sample) gives NaN.
    pub fn state(&self, t: f64, out: &mut [[f64; 4]]) {
        let u = t / self.shape.frame.tt;
        if !self.shape.state_at(self.tool.as_ref(), u, out) {
            out.iter_mut().for_each(|s| *s = [f64::NAN; 4]);
        }
    }

    /// Sample at `dt` (rounded to divide T).
    pub fn sample(&self, name: &str, dt: f64) -> Sampled {
        let tt = self.shape.frame.tt;
        let steps = (tt / dt).round().max(1.0) as usize;
        let h = tt / steps as f64;
        let n = self.shape.frame.n;
        let mut st = vec![[0.0; 4]; n];
        let (mut q, mut dq, mut ddq) = (vec![], vec![], vec![]);
        for k in 0..=steps {
            self.state(k as f64 * h, &mut st);
            q.push(st.iter().map(|s| s[0]).collect());
            dq.push(st.iter().map(|s| s[1]).collect());
            ddq.push(st.iter().map(|s| s[2]).collect());
        }
        Sampled::new(name, h, q, dq, ddq).expect("consistent samples")
    }
}

impl JointStates for PiecewiseTrajectory {
    fn total_time(&self) -> f64 {
        self.shape.frame.tt
    }
    fn joint_state(&self, t: f64, out: &mut [[f64; 4]]) {
        self.state(t, out)
    }
}

impl Trajectory for PiecewiseTrajectory {
    fn duration(&self) -> f64 {
        self.shape.frame.tt
    }
    fn n(&self) -> usize {
        self.shape.frame.n
    }
    fn name(&self) -> &str {
        "moves_optimal_direct"
    }
    fn eval(&self, t: f64, q: &mut [f64], dq: &mut [f64], ddq: &mut [f64]) {
        let mut st = [[0.0; 4]; MAX_PLANNED];
        let n = self.shape.frame.n;
        self.state(t, &mut st[..n]);
        for i in 0..n {
            (q[i], dq[i], ddq[i]) = (st[i][0], st[i][1], st[i][2]);
        }
    }
}
