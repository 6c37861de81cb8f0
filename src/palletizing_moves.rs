//! The baselines' palletizing move (issue 11, "Palletizing moves"): three segments that
//! stop at their via points, as a point-to-point industrial program does.
//!
//! 1. Lift: from the pick, the tool point moves straight up by `lift` m, a Cartesian
//!    line with the poly7 time law in the path parameter
//!    (`p(t) = pick + lift s(t / t_lift) e_z`, [`Poly7::profile`]); the joint angles
//!    are the closed-form IK of each point with the box's yaw at the pick kept
//!    ([`PalletizerKinematics::inverse_yaw`]).
//! 2. Transfer: in joint space from the lift's end to the approach's start, poly7 or
//!    the trapezoidal velocity profile ([`Trapezoid`], its acceleration fraction).
//! 3. Approach: straight down by `approach` m to the place, the poly7 time law, the
//!    box's yaw at the place kept.
//!
//! Velocity and acceleration are zero at both via points (the poly7 ends have zero
//! velocity, acceleration and jerk; the trapezoid's ends zero velocity, and its
//! acceleration jumps there, as it does at its corners: the profile's character).
//!
//! Segment times (the rule, stated): a vertical segment of length L takes the time a
//! poly7 needs to cover L at a peak tool speed `v` (`vertical_speed`, default
//! [`DEFAULT_VERTICAL_SPEED`]): `t = (35/16) L / v` (the poly7's peak normalised
//! velocity is 35/16 at mid-segment); a segment of length 0 takes no time and does not
//! exist. The transfer takes the rest of the task's duration T, which must be
//! positive.
//!
//! On a vertical line theta1 and theta4 are constant (the point's azimuth and the kept
//! yaw) and (theta2, theta3) solve the planar arm: angles, rates and accelerations by
//! [`PalletizerKinematics::vertical_state`] (the closed-form IK and the planar
//! Jacobian; the energy-optimal moves use the same function).

use crate::kinematics::{IkError, PalletizerKinematics};
use crate::trajectory::{Poly7, Trajectory, TrajectoryError, Trapezoid};
use thiserror::Error;

/// Default peak tool speed of the vertical segments, m/s (0.2 m take 0.44 s).
pub const DEFAULT_VERTICAL_SPEED: f64 = 1.0;

/// Points at which a vertical line's IK is checked when the move is built.
pub const LINE_CHECKS: usize = 1001;

/// Which segment a time lies in: the planner's own (one enum for both kinds of move).
pub use crate::energy_optimal::path::Segment;

/// The transfer's time law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TransferProfile {
    Poly7,
    /// The trapezoidal velocity profile with this acceleration fraction, (0, 0.5].
    Trapezoid {
        accel_fraction: f64,
    },
}

/// A palletizing task for the three-segment move.
#[derive(Debug, Clone, PartialEq)]
pub struct MoveSpec {
    /// Tool point at the pick and at the place (world, m).
    pub pick: [f64; 3],
    pub place: [f64; 3],
    /// The box's yaw at the pick and at the place (rad, world; `theta1 + theta4`).
    pub pick_yaw: f64,
    pub place_yaw: f64,
    /// Vertical lengths, m (>= 0).
    pub lift: f64,
    pub approach: f64,
    /// The task's duration T, s.
    pub duration: f64,
    /// Peak tool speed of the vertical segments, m/s.
    pub vertical_speed: f64,
    pub transfer: TransferProfile,
}

/// Bad input for a three-segment move: each names the key.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum MoveError {
    #[error("key '{key}': {value} must be at least 0 and finite")]
    Negative { key: String, value: f64 },
    #[error("key '{key}': {value} must be positive and finite")]
    NonPositive { key: String, value: f64 },
    #[error("key '{key}': the point is not finite")]
    NotFinite { key: String },
    #[error(
        "key '{key}': the lift and the approach take {needed:.4} s at a peak tool speed of {speed} m/s, the task's duration is {duration} s: no time is left for the transfer"
    )]
    TooLong {
        key: String,
        needed: f64,
        speed: f64,
        duration: f64,
    },
    #[error("key '{key}': the tool point leaves the workspace along the line: {source}")]
    Ik {
        key: String,
        #[source]
        source: IkError,
    },
    #[error("key '{key}': {source}")]
    Transfer {
        key: String,
        #[source]
        source: TrajectoryError,
    },
}

/// One vertical segment: the tool point from `start` by `dz` m (up or down) in `time`.
#[derive(Debug, Clone, PartialEq)]
struct Vertical {
    start: [f64; 3],
    dz: f64,
    time: f64,
    yaw: f64,
    /// IK at both ends (the fallback of an eval that fails between checked points).
    ends: [[f64; 4]; 2],
}

/// The three-segment move (see the module doc).
#[derive(Debug, Clone)]
pub struct ThreeSegmentMove {
    kin: PalletizerKinematics,
    lift: Vertical,
    approach: Vertical,
    transfer: Transfer,
    name: &'static str,
}

#[derive(Debug, Clone)]
enum Transfer {
    Poly7(Poly7),
    Trapezoid(Trapezoid),
}

impl Transfer {
    fn traj(&self) -> &dyn Trajectory {
        match self {
            Transfer::Poly7(p) => p,
            Transfer::Trapezoid(t) => t,
        }
    }
}

fn non_negative(key: &str, value: f64) -> Result<(), MoveError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(MoveError::Negative {
            key: key.into(),
            value,
        })
    }
}

fn positive(key: &str, value: f64) -> Result<(), MoveError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(MoveError::NonPositive {
            key: key.into(),
            value,
        })
    }
}

impl Vertical {
    /// The segment, its IK checked at [`LINE_CHECKS`] points of the line.
    fn new(
        kin: &PalletizerKinematics,
        key: &str,
        start: [f64; 3],
        dz: f64,
        time: f64,
        yaw: f64,
    ) -> Result<Self, MoveError> {
        let ik = |s: f64| {
            kin.inverse_yaw([start[0], start[1], start[2] + dz * s], yaw)
                .map_err(|source| MoveError::Ik {
                    key: key.into(),
                    source,
                })
        };
        for i in 0..LINE_CHECKS {
            ik(i as f64 / (LINE_CHECKS - 1) as f64)?;
        }
        Ok(Vertical {
            start,
            dz,
            time,
            yaw,
            ends: [ik(0.0)?, ik(1.0)?],
        })
    }

    /// Angles, rates and accelerations at `t` in [0, time] (see the module doc).
    fn eval(
        &self,
        kin: &PalletizerKinematics,
        t: f64,
        q: &mut [f64],
        dq: &mut [f64],
        ddq: &mut [f64],
    ) {
        let (s, ds, dds) = if self.time > 0.0 {
            let [s, ds, dds, _] = Poly7::profile(t / self.time);
            (s, ds / self.time, dds / (self.time * self.time))
        } else {
            (0.0, 0.0, 0.0)
        };
        let z = [self.dz * s, self.dz * ds, self.dz * dds, 0.0];
        let st = kin
            .vertical_state(self.start, self.yaw, z)
            .unwrap_or_else(|_| {
                // between the checked points: the nearer end at rest
                let e = if s < 0.5 { self.ends[0] } else { self.ends[1] };
                e.map(|v| [v, 0.0, 0.0, 0.0])
            });
        for k in 0..4 {
            (q[k], dq[k], ddq[k]) = (st[k][0], st[k][1], st[k][2]);
        }
    }
}

impl ThreeSegmentMove {
    /// The move of `spec` for the palletizer kinematics `kin` (see the module doc).
    pub fn new(kin: &PalletizerKinematics, spec: &MoveSpec) -> Result<Self, MoveError> {
        non_negative("lift", spec.lift)?;
        non_negative("approach", spec.approach)?;
        positive("duration", spec.duration)?;
        positive("vertical_speed", spec.vertical_speed)?;
        for (key, p) in [("pick", spec.pick), ("place", spec.place)] {
            if p.iter().any(|v| !v.is_finite()) {
                return Err(MoveError::NotFinite { key: key.into() });
            }
        }
        let time = |l: f64| 35.0 / 16.0 * l / spec.vertical_speed;
        let (t_lift, t_approach) = (time(spec.lift), time(spec.approach));
        let rest = spec.duration - t_lift - t_approach;
        if !(rest > 0.0) {
            return Err(MoveError::TooLong {
                key: if t_lift >= spec.duration {
                    "lift"
                } else {
                    "approach"
                }
                .into(),
                needed: t_lift + t_approach,
                speed: spec.vertical_speed,
                duration: spec.duration,
            });
        }
        let lift = Vertical::new(kin, "lift", spec.pick, spec.lift, t_lift, spec.pick_yaw)?;
        let above = [spec.place[0], spec.place[1], spec.place[2] + spec.approach];
        let approach = Vertical::new(
            kin,
            "approach",
            above,
            -spec.approach,
            t_approach,
            spec.place_yaw,
        )?;
        let (from, to) = (&lift.ends[1], &approach.ends[0]);
        let bad = |source| MoveError::Transfer {
            key: "transfer".into(),
            source,
        };
        let (transfer, name) = match spec.transfer {
            TransferProfile::Poly7 => (
                Transfer::Poly7(Poly7::new(from, to, rest).map_err(bad)?),
                "poly7",
            ),
            TransferProfile::Trapezoid { accel_fraction } => {
                let t = Trapezoid::new(from, to, rest, accel_fraction).map_err(|source| {
                    MoveError::Transfer {
                        key: "accel_fraction".into(),
                        source,
                    }
                })?;
                (Transfer::Trapezoid(t), "trapezoid")
            }
        };
        Ok(ThreeSegmentMove {
            kin: kin.clone(),
            lift,
            approach,
            transfer,
            name,
        })
    }

    /// The via points' times: (end of the lift, start of the approach), s.
    pub fn segment_times(&self) -> (f64, f64) {
        let t1 = self.lift.time;
        (t1, t1 + self.transfer.traj().duration())
    }

    /// The segment of time `t` (a via point belongs to the segment it starts; before 0
    /// the first segment, after T the approach).
    pub fn segment(&self, t: f64) -> Segment {
        let (t1, t2) = self.segment_times();
        if t < t1 {
            Segment::Lift
        } else if t < t2 || self.approach.time == 0.0 {
            Segment::Transfer
        } else {
            Segment::Approach
        }
    }

    /// The segment of every time of `times`.
    pub fn segments(&self, times: &[f64]) -> Vec<Segment> {
        times.iter().map(|&t| self.segment(t)).collect()
    }
}

impl Trajectory for ThreeSegmentMove {
    fn duration(&self) -> f64 {
        self.lift.time + self.transfer.traj().duration() + self.approach.time
    }
    fn n(&self) -> usize {
        4
    }
    fn name(&self) -> &str {
        self.name
    }
    fn eval(&self, t: f64, q: &mut [f64], dq: &mut [f64], ddq: &mut [f64]) {
        let (t1, t2) = self.segment_times();
        let t = t.clamp(0.0, self.duration());
        match self.segment(t) {
            Segment::Lift => self.lift.eval(&self.kin, t, q, dq, ddq),
            Segment::Transfer => self.transfer.traj().eval(t - t1, q, dq, ddq),
            Segment::Approach => self.approach.eval(&self.kin, t - t2, q, dq, ddq),
        }
    }
}
