//! [`FileTrajectory`]: a read file as a continuous [`Trajectory`] on
//! `[0, t_last - t_first]`, by quintic Hermite (velocities and accelerations given) or
//! the not-a-knot cubic spline of the positions ([`super::spline`]). The interval of a
//! time is found by bisection; outside the span the trajectory holds its end at rest.

use super::{Samples, spline};
use crate::trajectory::Trajectory;

/// How a file is interpolated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Interpolation {
    /// Quintic Hermite on the given positions, velocities and accelerations.
    QuinticHermite,
    /// Not-a-knot cubic spline of the positions (C2).
    NotAKnotCubic,
}

/// A trajectory file ready to play: time starts at 0.
#[derive(Debug, Clone)]
pub struct FileTrajectory {
    name: String,
    n: usize,
    /// The file's first time, s (subtracted from every sample).
    pub t0: f64,
    t: Vec<f64>,
    q: Vec<f64>,
    /// Hermite: velocities; spline: unused (empty).
    dq: Vec<f64>,
    /// Hermite: accelerations; spline: second derivatives at the knots.
    ddq: Vec<f64>,
    pub interpolation: Interpolation,
}

impl FileTrajectory {
    /// Interpolate checked samples (see [`super::check`]).
    pub fn new(name: &str, s: Samples) -> Self {
        let t0 = s.t[0];
        let t: Vec<f64> = s.t.iter().map(|x| x - t0).collect();
        let (dq, ddq, interpolation) = match (s.dq, s.ddq) {
            (Some(v), Some(a)) => (v, a, Interpolation::QuinticHermite),
            _ => {
                let m = spline::not_a_knot(&t, &s.q, s.n);
                (Vec::new(), m, Interpolation::NotAKnotCubic)
            }
        };
        FileTrajectory {
            name: name.to_string(),
            n: s.n,
            t0,
            t,
            q: s.q,
            dq,
            ddq,
            interpolation,
        }
    }

    /// Number of samples.
    pub fn samples(&self) -> usize {
        self.t.len()
    }

    /// Times of the samples, s (from 0).
    pub fn times(&self) -> &[f64] {
        &self.t
    }

    /// Position of joint `j` at sample `i`, rad.
    pub fn position(&self, i: usize, j: usize) -> f64 {
        self.q[i * self.n + j]
    }

    fn hermite(&self, k: usize, s: f64, h: f64, q: &mut [f64], dq: &mut [f64], ddq: &mut [f64]) {
        let n = self.n;
        let (s2, s3) = (s * s, s * s * s);
        let (s4, s5) = (s3 * s, s3 * s2);
        let b = [
            1.0 - 10.0 * s3 + 15.0 * s4 - 6.0 * s5,
            s - 6.0 * s3 + 8.0 * s4 - 3.0 * s5,
            0.5 * (s2 - 3.0 * s3 + 3.0 * s4 - s5),
            0.5 * (s3 - 2.0 * s4 + s5),
            -4.0 * s3 + 7.0 * s4 - 3.0 * s5,
            10.0 * s3 - 15.0 * s4 + 6.0 * s5,
        ];
        let d = [
            -30.0 * s2 + 60.0 * s3 - 30.0 * s4,
            1.0 - 18.0 * s2 + 32.0 * s3 - 15.0 * s4,
            0.5 * (2.0 * s - 9.0 * s2 + 12.0 * s3 - 5.0 * s4),
            0.5 * (3.0 * s2 - 8.0 * s3 + 5.0 * s4),
            -12.0 * s2 + 28.0 * s3 - 15.0 * s4,
        ];
        let e = [
            -60.0 * s + 180.0 * s2 - 120.0 * s3,
            -36.0 * s + 96.0 * s2 - 60.0 * s3,
            0.5 * (2.0 - 18.0 * s + 36.0 * s2 - 20.0 * s3),
            0.5 * (6.0 * s - 24.0 * s2 + 20.0 * s3),
            -24.0 * s + 84.0 * s2 - 60.0 * s3,
        ];
        let hh = h * h;
        for j in 0..n {
            let (i0, i1) = (k * n + j, (k + 1) * n + j);
            let (p0, v0, a0) = (self.q[i0], self.dq[i0], self.ddq[i0]);
            let (p1, v1, a1) = (self.q[i1], self.dq[i1], self.ddq[i1]);
            q[j] = b[0] * p0
                + b[1] * h * v0
                + b[2] * hh * a0
                + b[3] * hh * a1
                + b[4] * h * v1
                + b[5] * p1;
            dq[j] = (d[0] * (p0 - p1)
                + d[1] * h * v0
                + d[2] * hh * a0
                + d[3] * hh * a1
                + d[4] * h * v1)
                / h;
            ddq[j] = (e[0] * (p0 - p1)
                + e[1] * h * v0
                + e[2] * hh * a0
                + e[3] * hh * a1
                + e[4] * h * v1)
                / hh;
        }
    }
}

impl Trajectory for FileTrajectory {
    fn duration(&self) -> f64 {
        self.t[self.t.len() - 1]
    }
    fn n(&self) -> usize {
        self.n
    }
    fn name(&self) -> &str {
        &self.name
    }
    fn eval(&self, t: f64, q: &mut [f64], dq: &mut [f64], ddq: &mut [f64]) {
        let (n, last) = (self.n, self.t.len() - 1);
        let outside = if t < 0.0 {
            Some(0)
        } else if t > self.t[last] {
            Some(last)
        } else {
            None
        };
        if let Some(i) = outside {
            q.copy_from_slice(&self.q[i * n..(i + 1) * n]);
            dq.fill(0.0);
            ddq.fill(0.0);
            return;
        }
        let k = self.t.partition_point(|x| *x <= t).clamp(1, last) - 1;
        let h = self.t[k + 1] - self.t[k];
        let s = ((t - self.t[k]) / h).clamp(0.0, 1.0);
        match self.interpolation {
            Interpolation::QuinticHermite => self.hermite(k, s, h, q, dq, ddq),
            Interpolation::NotAKnotCubic => {
                for j in 0..n {
                    let (i0, i1) = (k * n + j, (k + 1) * n + j);
                    let (a, b, c) =
                        spline::eval(h, s, self.q[i0], self.q[i1], self.ddq[i0], self.ddq[i1]);
                    (q[j], dq[j], ddq[j]) = (a, b, c);
                }
            }
        }
    }
}
