//! Joint-space trajectories: the 7th-degree polynomial (`poly7`), the trapezoidal
//! ("door-shaped") velocity profile of the paper's Fig. 4, and sampled trajectories
//! (planner output) interpolated by quintic Hermite splines.
//!
//! A trajectory gives the active coordinates (paper angles, rad) and their first two
//! time derivatives (rad/s, rad/s²) on `[0, duration]`; outside that interval it holds
//! the end state at rest.

use thiserror::Error;

/// Errors of building a trajectory.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum TrajectoryError {
    #[error("duration {0} s must be positive and finite")]
    Duration(f64),
    #[error("start has {start} joints but goal has {goal}")]
    Length { start: usize, goal: usize },
    #[error("acceleration fraction {0} must be in (0, 0.5]")]
    AccelFraction(f64),
    #[error("joint {joint}: start or goal is not finite")]
    NotFinite { joint: usize },
    #[error("a sampled trajectory needs at least 2 samples and consistent lengths")]
    Samples,
}

/// A joint-space trajectory.
pub trait Trajectory: Send + Sync {
    /// Duration, s.
    fn duration(&self) -> f64;
    /// Number of joints.
    fn n(&self) -> usize;
    /// Position, velocity and acceleration at time `t` (clamped to the interval).
    fn eval(&self, t: f64, q: &mut [f64], dq: &mut [f64], ddq: &mut [f64]);
    /// Short name for reports.
    fn name(&self) -> &str;

    /// Convenience: evaluate into new vectors.
    fn at(&self, t: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let n = self.n();
        let (mut q, mut dq, mut ddq) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        self.eval(t, &mut q, &mut dq, &mut ddq);
        (q, dq, ddq)
    }
}

fn check(start: &[f64], goal: &[f64], duration: f64) -> Result<(), TrajectoryError> {
    if !(duration.is_finite() && duration > 0.0) {
        return Err(TrajectoryError::Duration(duration));
    }
    if start.len() != goal.len() {
        return Err(TrajectoryError::Length {
            start: start.len(),
            goal: goal.len(),
        });
    }
    for (k, (a, b)) in start.iter().zip(goal).enumerate() {
        if !(a.is_finite() && b.is_finite()) {
            return Err(TrajectoryError::NotFinite { joint: k });
        }
    }
    Ok(())
}

/// The 7th-degree polynomial point-to-point move: zero velocity, acceleration and jerk
/// at both ends, `s(u) = 35u^4 - 84u^5 + 70u^6 - 20u^7` with `u = t / T`.
#[derive(Debug, Clone, PartialEq)]
pub struct Poly7 {
    pub start: Vec<f64>,
    pub goal: Vec<f64>,
    pub duration: f64,
}

impl Poly7 {
    pub fn new(start: &[f64], goal: &[f64], duration: f64) -> Result<Self, TrajectoryError> {
        check(start, goal, duration)?;
        Ok(Poly7 {
            start: start.to_vec(),
            goal: goal.to_vec(),
            duration,
        })
    }

    /// The normalised profile and its first three derivatives with respect to `u`.
    pub fn profile(u: f64) -> [f64; 4] {
        let u = u.clamp(0.0, 1.0);
        let u2 = u * u;
        let u3 = u2 * u;
        let u4 = u3 * u;
        [
            u4 * (35.0 - 84.0 * u + 70.0 * u2 - 20.0 * u3),
            u3 * (140.0 - 420.0 * u + 420.0 * u2 - 140.0 * u3),
            u2 * (420.0 - 1680.0 * u + 2100.0 * u2 - 840.0 * u3),
            u * (840.0 - 5040.0 * u + 8400.0 * u2 - 4200.0 * u3),
        ]
    }
}

impl Trajectory for Poly7 {
    fn duration(&self) -> f64 {
        self.duration
    }
    fn n(&self) -> usize {
        self.start.len()
    }
    fn name(&self) -> &str {
        "poly7"
    }
    fn eval(&self, t: f64, q: &mut [f64], dq: &mut [f64], ddq: &mut [f64]) {
        let [s, ds, dds, _] = Self::profile(t / self.duration);
        synchronised(
            &self.start,
            &self.goal,
            self.duration,
            t,
            [s, ds, dds],
            q,
            dq,
            ddq,
        );
    }
}

/// All joints on one normalised profile `s(u)`, `u = t / T` (given with its first two
/// derivatives in u): `q = start + (goal - start) s`, rates scaled by 1/T and 1/T^2, at
/// rest outside (0, T). rad, rad/s, rad/s^2.
#[allow(clippy::too_many_arguments)]
fn synchronised(
    start: &[f64],
    goal: &[f64],
    tt: f64,
    t: f64,
    [s, ds, dds]: [f64; 3],
    q: &mut [f64],
    dq: &mut [f64],
    ddq: &mut [f64],
) {
    let inside = t > 0.0 && t < tt;
    for k in 0..start.len() {
        let d = goal[k] - start[k];
        q[k] = start[k] + d * s;
        dq[k] = if inside { d * ds / tt } else { 0.0 };
        ddq[k] = if inside { d * dds / (tt * tt) } else { 0.0 };
    }
}

/// Trapezoidal ("door-shaped") velocity profile, all joints synchronised: constant
/// acceleration for `accel_fraction * T`, constant velocity, constant deceleration for
/// the same time. Acceleration is discontinuous at the four corners (what excites the
/// reducer compliance in the paper's Fig. 4).
#[derive(Debug, Clone, PartialEq)]
pub struct Trapezoid {
    pub start: Vec<f64>,
    pub goal: Vec<f64>,
    pub duration: f64,
    pub accel_fraction: f64,
}

impl Trapezoid {
    pub fn new(
        start: &[f64],
        goal: &[f64],
        duration: f64,
        accel_fraction: f64,
    ) -> Result<Self, TrajectoryError> {
        check(start, goal, duration)?;
        if !(accel_fraction > 0.0 && accel_fraction <= 0.5) {
            return Err(TrajectoryError::AccelFraction(accel_fraction));
        }
        Ok(Trapezoid {
            start: start.to_vec(),
            goal: goal.to_vec(),
            duration,
            accel_fraction,
        })
    }

    /// Normalised profile s(u), ds/du, d2s/du2 for u in [0, 1].
    pub fn profile(&self, u: f64) -> [f64; 3] {
        let a = self.accel_fraction;
        // peak normalised velocity v with s(1) = 1: v (1 - a) = 1
        let v = 1.0 / (1.0 - a);
        let acc = v / a;
        let u = u.clamp(0.0, 1.0);
        if u < a {
            [0.5 * acc * u * u, acc * u, acc]
        } else if u <= 1.0 - a {
            [0.5 * acc * a * a + v * (u - a), v, 0.0]
        } else {
            let r = 1.0 - u;
            [1.0 - 0.5 * acc * r * r, acc * r, -acc]
        }
    }
}

impl Trajectory for Trapezoid {
    fn duration(&self) -> f64 {
        self.duration
    }
    fn n(&self) -> usize {
        self.start.len()
    }
    fn name(&self) -> &str {
        "trapezoid"
    }
    fn eval(&self, t: f64, q: &mut [f64], dq: &mut [f64], ddq: &mut [f64]) {
        let profile = self.profile(t / self.duration);
        synchronised(
            &self.start,
            &self.goal,
            self.duration,
            t,
            profile,
            q,
            dq,
            ddq,
        );
    }
}

/// A trajectory given by samples of position, velocity and acceleration at uniform
/// times `k * dt`, interpolated by quintic Hermite polynomials (continuous position,
/// velocity and acceleration).
#[derive(Debug, Clone, PartialEq)]
pub struct Sampled {
    pub name: String,
    pub dt: f64,
    /// `q[k][j]`: sample k, joint j.
    pub q: Vec<Vec<f64>>,
    pub dq: Vec<Vec<f64>>,
    pub ddq: Vec<Vec<f64>>,
}

impl Sampled {
    pub fn new(
        name: &str,
        dt: f64,
        q: Vec<Vec<f64>>,
        dq: Vec<Vec<f64>>,
        ddq: Vec<Vec<f64>>,
    ) -> Result<Self, TrajectoryError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(TrajectoryError::Duration(dt));
        }
        let n = q.first().map(|v| v.len()).ok_or(TrajectoryError::Samples)?;
        let ok = q.len() >= 2
            && q.len() == dq.len()
            && q.len() == ddq.len()
            && q.iter().chain(&dq).chain(&ddq).all(|v| v.len() == n);
        if !ok {
            return Err(TrajectoryError::Samples);
        }
        Ok(Sampled {
            name: name.to_string(),
            dt,
            q,
            dq,
            ddq,
        })
    }
}

impl Trajectory for Sampled {
    fn duration(&self) -> f64 {
        self.dt * (self.q.len() - 1) as f64
    }
    fn n(&self) -> usize {
        self.q[0].len()
    }
    fn name(&self) -> &str {
        &self.name
    }
    fn eval(&self, t: f64, q: &mut [f64], dq: &mut [f64], ddq: &mut [f64]) {
        let last = self.q.len() - 1;
        let tc = t.clamp(0.0, self.duration());
        let k = ((tc / self.dt).floor() as usize).min(last - 1);
        let h = self.dt;
        let s = (tc - k as f64 * h) / h;
        // quintic Hermite basis on [0, 1]
        let s2 = s * s;
        let s3 = s2 * s;
        let s4 = s3 * s;
        let s5 = s4 * s;
        let h0 = 1.0 - 10.0 * s3 + 15.0 * s4 - 6.0 * s5;
        let h1 = s - 6.0 * s3 + 8.0 * s4 - 3.0 * s5;
        let h2 = 0.5 * (s2 - 3.0 * s3 + 3.0 * s4 - s5);
        let h3 = 0.5 * (s3 - 2.0 * s4 + s5);
        let h4 = -4.0 * s3 + 7.0 * s4 - 3.0 * s5;
        let h5 = 10.0 * s3 - 15.0 * s4 + 6.0 * s5;
        let d0 = -30.0 * s2 + 60.0 * s3 - 30.0 * s4;
        let d1 = 1.0 - 18.0 * s2 + 32.0 * s3 - 15.0 * s4;
        let d2 = 0.5 * (2.0 * s - 9.0 * s2 + 12.0 * s3 - 5.0 * s4);
        let d3 = 0.5 * (3.0 * s2 - 8.0 * s3 + 5.0 * s4);
        let d4 = -12.0 * s2 + 28.0 * s3 - 15.0 * s4;
        let e0 = -60.0 * s + 180.0 * s2 - 120.0 * s3;
        let e1 = -36.0 * s + 96.0 * s2 - 60.0 * s3;
        let e2 = 0.5 * (2.0 - 18.0 * s + 36.0 * s2 - 20.0 * s3);
        let e3 = 0.5 * (6.0 * s - 24.0 * s2 + 20.0 * s3);
        let e4 = -24.0 * s + 84.0 * s2 - 60.0 * s3;
        for j in 0..self.n() {
            let (p0, v0, a0) = (self.q[k][j], self.dq[k][j], self.ddq[k][j]);
            let (p1, v1, a1) = (self.q[k + 1][j], self.dq[k + 1][j], self.ddq[k + 1][j]);
            q[j] =
                h0 * p0 + h1 * h * v0 + h2 * h * h * a0 + h3 * h * h * a1 + h4 * h * v1 + h5 * p1;
            dq[j] = (d0 * p0 + d1 * h * v0 + d2 * h * h * a0 + d3 * h * h * a1 + d4 * h * v1
                - d0 * p1)
                / h;
            ddq[j] = (e0 * p0 + e1 * h * v0 + e2 * h * h * a0 + e3 * h * h * a1 + e4 * h * v1
                - e0 * p1)
                / (h * h);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fd_check(tr: &dyn Trajectory, ts: &[f64]) {
        let h = 1e-6;
        for &t in ts {
            let (q0, dq0, ddq0) = tr.at(t);
            let (qp, dqp, _) = tr.at(t + h);
            let (qm, dqm, _) = tr.at(t - h);
            for j in 0..tr.n() {
                let v = (qp[j] - qm[j]) / (2.0 * h);
                let a = (dqp[j] - dqm[j]) / (2.0 * h);
                assert!(
                    (v - dq0[j]).abs() < 1e-6 * (1.0 + v.abs()),
                    "{} v at {t}",
                    tr.name()
                );
                assert!(
                    (a - ddq0[j]).abs() < 1e-5 * (1.0 + a.abs()),
                    "{} a at {t}",
                    tr.name()
                );
                let _ = q0[j];
            }
        }
    }

    #[test]
    fn poly7_has_zero_velocity_acceleration_and_jerk_at_both_ends() {
        for u in [0.0, 1.0] {
            let [s, ds, dds, ddds] = Poly7::profile(u);
            assert!((s - u).abs() < 1e-15);
            assert!(ds.abs() < 1e-12 && dds.abs() < 1e-12 && ddds.abs() < 1e-12);
        }
        let p = Poly7::new(&[0.1, -0.3], &[1.1, 0.7], 1.5).unwrap();
        fd_check(&p, &[0.1, 0.4, 0.75, 1.2]);
        // the peak normalised velocity of the 7th-degree profile is 35/16 at u = 1/2
        assert!((Poly7::profile(0.5)[1] - 35.0 / 16.0).abs() < 1e-12);
    }

    #[test]
    fn trapezoid_reaches_goal_with_piecewise_constant_acceleration() {
        let tr = Trapezoid::new(&[0.0], &[2.0], 2.0, 0.25).unwrap();
        let (q, dq, _) = tr.at(2.0);
        assert!((q[0] - 2.0).abs() < 1e-12 && dq[0] == 0.0);
        fd_check(&tr, &[0.2, 0.9, 1.3, 1.8]);
        // cruise velocity: d / (T (1 - a)) = 2 / 1.5
        let (_, dq, ddq) = tr.at(1.0);
        assert!((dq[0] - 2.0 / 1.5).abs() < 1e-12 && ddq[0] == 0.0);
        assert!(Trapezoid::new(&[0.0], &[1.0], 1.0, 0.7).is_err());
        assert!(Trapezoid::new(&[0.0], &[1.0], -1.0, 0.2).is_err());
    }

    #[test]
    fn quintic_hermite_reproduces_a_quintic_exactly() {
        // q(t) = t^5 - 2 t^3 + t: degree 5, so the Hermite interpolant is exact
        let f = |t: f64| {
            (
                t.powi(5) - 2.0 * t.powi(3) + t,
                5.0 * t.powi(4) - 6.0 * t * t + 1.0,
                20.0 * t.powi(3) - 12.0 * t,
            )
        };
        let dt = 0.25;
        let (mut q, mut dq, mut ddq) = (vec![], vec![], vec![]);
        for k in 0..=8 {
            let (a, b, c) = f(k as f64 * dt);
            q.push(vec![a]);
            dq.push(vec![b]);
            ddq.push(vec![c]);
        }
        let s = Sampled::new("s", dt, q, dq, ddq).unwrap();
        for &t in &[0.03, 0.4, 1.111, 1.99] {
            let (a, b, c) = f(t);
            let (qq, dd, aa) = s.at(t);
            assert!(
                (qq[0] - a).abs() < 1e-12 && (dd[0] - b).abs() < 1e-11 && (aa[0] - c).abs() < 1e-10
            );
        }
    }
}
