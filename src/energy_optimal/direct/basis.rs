//! The trajectory family of the direct method: Gauss-Legendre quadrature on [0, 1],
//! the Legendre correction basis `phi_j(u) = 4^m u^m (1-u)^m P_j(2u - 1)` with its
//! first three derivatives, and [`BasisTrajectory`] (poly7 plus the corrections); the
//! [`JointStates`] view of a planned trajectory.

use crate::trajectory::{Poly7, Sampled};

/// Gauss-Legendre nodes and weights on [0, 1].
pub fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; n];
    let mut w = vec![0.0; n];
    for i in 0..n {
        // initial guess (Tricomi) then Newton on P_n
        let mut z = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, z);
            for k in 1..n {
                let p2 = ((2 * k + 1) as f64 * z * p1 - k as f64 * p0) / (k + 1) as f64;
                p0 = p1;
                p1 = p2;
            }
            let pn = if n == 0 { 1.0 } else { p1 };
            let pnm1 = p0;
            let dp = n as f64 * (z * pn - pnm1) / (z * z - 1.0);
            let dz = pn / dp;
            z -= dz;
            if dz.abs() < 1e-16 {
                let (mut q0, mut q1) = (1.0, z);
                for k in 1..n {
                    let q2 = ((2 * k + 1) as f64 * z * q1 - k as f64 * q0) / (k + 1) as f64;
                    q0 = q1;
                    q1 = q2;
                }
                let dpz = n as f64 * (z * q1 - q0) / (z * z - 1.0);
                x[i] = 0.5 * (1.0 - z);
                w[i] = 1.0 / ((1.0 - z * z) * dpz * dpz);
                break;
            }
        }
    }
    (x, w)
}

/// Values of the correction basis and its first three u-derivatives at u.
pub fn basis_at(nb: usize, m: i32, u: f64) -> Vec<[f64; 4]> {
    let x = 2.0 * u - 1.0;
    // Legendre P, P', P'', P''' in x by recurrence
    let mut p = vec![[0.0f64; 4]; nb.max(2)];
    p[0] = [1.0, 0.0, 0.0, 0.0];
    p[1] = [x, 1.0, 0.0, 0.0];
    for j in 1..nb.saturating_sub(1) {
        let a = (2 * j + 1) as f64;
        let v = (a * x * p[j][0] - j as f64 * p[j - 1][0]) / (j + 1) as f64;
        let d1 = p[j - 1][1] + a * p[j][0];
        let d2 = p[j - 1][2] + a * p[j][1];
        let d3 = p[j - 1][3] + a * p[j][2];
        p[j + 1] = [v, d1, d2, d3];
    }
    // w(u) = 4^m s^m, s = u (1 - u), s' = 1 - 2u, s'' = -2
    let s = u * (1.0 - u);
    let s1 = 1.0 - 2.0 * u;
    let s2 = -2.0;
    let mf = m as f64;
    let pw = |e: i32| if e < 0 { 0.0 } else { s.powi(e) };
    let scale = 4f64.powi(m);
    let w0 = scale * pw(m);
    let w1 = scale * mf * pw(m - 1) * s1;
    let w2 = scale * (mf * (mf - 1.0) * pw(m - 2) * s1 * s1 + mf * pw(m - 1) * s2);
    let w3 = scale
        * (if m >= 3 {
            mf * (mf - 1.0) * (mf - 2.0) * pw(m - 3) * s1.powi(3)
        } else {
            0.0
        } + 3.0 * mf * (mf - 1.0) * pw(m - 2) * s1 * s2);
    (0..nb)
        .map(|j| {
            let [a, b, c, d] = p[j];
            // d/du = 2 d/dx
            let (b, c, d) = (2.0 * b, 4.0 * c, 8.0 * d);
            [
                w0 * a,
                w1 * a + w0 * b,
                w2 * a + 2.0 * w1 * b + w0 * c,
                w3 * a + 3.0 * w2 * b + 3.0 * w1 * c + w0 * d,
            ]
        })
        .collect()
}

/// A planned trajectory's joint states, as the checks of a plan read them (the
/// point-to-point [`BasisTrajectory`] and the moves' `PiecewiseTrajectory`).
pub trait JointStates: Send + Sync {
    /// Duration, s.
    fn total_time(&self) -> f64;
    /// theta, dtheta, ddtheta, dddtheta of every planned joint at time t.
    fn joint_state(&self, t: f64, out: &mut [[f64; 4]]);
}

impl JointStates for BasisTrajectory {
    fn total_time(&self) -> f64 {
        self.poly7.duration
    }
    fn joint_state(&self, t: f64, out: &mut [[f64; 4]]) {
        self.state(t, out)
    }
}

/// The trajectory of a coefficient vector: poly7 plus the corrections.
#[derive(Debug, Clone)]
pub struct BasisTrajectory {
    pub poly7: Poly7,
    pub coeffs: Vec<f64>,
    pub nb: usize,
    pub m: i32,
}

impl BasisTrajectory {
    /// q, dq, ddq, dddq of every joint at time t.
    pub fn state(&self, t: f64, out: &mut [[f64; 4]]) {
        let u = (t / self.poly7.duration).clamp(0.0, 1.0);
        self.state_with(u, &basis_at(self.nb, self.m, u), out);
    }

    /// As [`Self::state`] at normalised time u, with the basis values `b` at u given.
    pub fn state_with(&self, u: f64, b: &[[f64; 4]], out: &mut [[f64; 4]]) {
        let tt = self.poly7.duration;
        let pr = Poly7::profile(u);
        let n = self.poly7.start.len();
        for i in 0..n {
            let d = self.poly7.goal[i] - self.poly7.start[i];
            let mut v = [
                self.poly7.start[i] + d * pr[0],
                d * pr[1],
                d * pr[2],
                d * pr[3],
            ];
            for (j, bj) in b.iter().enumerate() {
                let cij = self.coeffs[i * self.nb + j];
                for r in 0..4 {
                    v[r] += cij * bj[r];
                }
            }
            out[i] = [v[0], v[1] / tt, v[2] / (tt * tt), v[3] / (tt * tt * tt)];
        }
    }

    /// Sample at `dt` into a [`Sampled`] trajectory.
    pub fn sample(&self, name: &str, dt: f64) -> Sampled {
        let tt = self.poly7.duration;
        let steps = (tt / dt).round().max(1.0) as usize;
        let h = tt / steps as f64;
        let n = self.poly7.start.len();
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
