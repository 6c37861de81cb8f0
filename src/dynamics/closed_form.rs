//! The closed-form ("reduced") rigid model of the palletizer: the fastest exact
//! evaluation of eq. (1) for planning.
//!
//! For this mechanism every body's position is a sum of terms in `e(theta2)`,
//! `e(theta3)` and constant offsets, and theta1 (vertical waist) and theta4 (symmetric
//! flange about a vertical axis) are cyclic. So each entry of `M` is a trigonometric
//! polynomial of degree <= 2 in `(theta2, theta3)` and each entry of `G` one of degree 1,
//! exactly as the paper's eq. (3) is. [`ReducedModel::fit`] computes those
//! coefficients from a source core (URDF RDM or the paper's model) by least squares on a
//! grid and then *verifies* the closed form against the source at random
//! configurations (all four joints); it refuses a description that does not have this
//! structure. The Coriolis term is the Christoffel form of the closed-form M:
//! `C dtheta = dM/dt dtheta - 1/2 [dtheta^T (dM/dtheta_i) dtheta]_i`.
//!
//! Torques are link side, N·m, in the paper's coordinates.

use crate::dynamics::RigidDynamics;
use crate::dynamics::scalar::{Scalar, c};
use crate::rng::SplitMix64;
use nalgebra::{DMatrix, DVector};
use thiserror::Error;

/// Frequencies (a, b) of the basis `cos(a th2 + b th3)`, `sin(a th2 + b th3)`.
const FREQ: [(i32, i32); 6] = [(1, 0), (0, 1), (1, 1), (1, -1), (2, 0), (0, 2)];
/// Number of basis functions: the constant, then cos and sin of each frequency.
pub const NB: usize = 1 + 2 * FREQ.len();
const N: usize = 4;
const NM: usize = N * (N + 1) / 2;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum ReducedError {
    #[error("the reduced model needs 4 active joints, the core has {0}")]
    Joints(usize),
    #[error(
        "the source model is not a degree-2 trigonometric polynomial in (theta2, theta3) with theta1 and theta4 cyclic: relative residual {residual:.2e} in {what} (tolerance {tol:.0e})"
    )]
    NotReducible {
        residual: f64,
        what: &'static str,
        tol: f64,
    },
}

/// Closed-form M(theta2, theta3), G(theta2, theta3) of a 4-joint palletizer.
#[derive(Debug, Clone, PartialEq)]
pub struct ReducedModel {
    /// Coefficients of the upper triangle of M, row by row: `m[entry][basis]`.
    m: [[f64; NB]; NM],
    /// Coefficients of G: `g[joint][basis]`.
    g: [[f64; NB]; N],
    /// Largest relative residual of the verification against the source.
    pub verification_residual: f64,
}

#[inline(always)]
fn idx(i: usize, j: usize) -> usize {
    let (a, b) = if i <= j { (i, j) } else { (j, i) };
    a * N - a * (a + 1) / 2 + b
}

/// Basis values and their partial derivatives with respect to th2 and th3.
#[inline(always)]
fn basis<T: Scalar>(th2: T, th3: T) -> ([T; NB], [T; NB], [T; NB]) {
    let (s2, c2) = th2.sin_cos();
    let (s3, c3) = th3.sin_cos();
    // angle sums by addition theorems (only two trigonometric calls)
    let cp = c2 * c3 - s2 * s3;
    let sp = s2 * c3 + c2 * s3;
    let cm = c2 * c3 + s2 * s3;
    let sm = s2 * c3 - c2 * s3;
    let c22 = c2 * c2 - s2 * s2;
    let s22 = s2 * c2 * 2.0;
    let c33 = c3 * c3 - s3 * s3;
    let s33 = s3 * c3 * 2.0;
    let cs = [
        (c2, s2),
        (c3, s3),
        (cp, sp),
        (cm, sm),
        (c22, s22),
        (c33, s33),
    ];
    let one = c::<T>(1.0);
    let zero = c::<T>(0.0);
    let mut v = [zero; NB];
    let mut d2 = [zero; NB];
    let mut d3 = [zero; NB];
    v[0] = one;
    for (f, &(a, b)) in FREQ.iter().enumerate() {
        let (co, si) = cs[f];
        v[1 + 2 * f] = co;
        v[2 + 2 * f] = si;
        // d cos(a x + b y) = -sin * (a dx + b dy), d sin = cos * (...)
        d2[1 + 2 * f] = si * (-(a as f64));
        d2[2 + 2 * f] = co * (a as f64);
        d3[1 + 2 * f] = si * (-(b as f64));
        d3[2 + 2 * f] = co * (b as f64);
    }
    (v, d2, d3)
}

#[inline(always)]
fn dot<T: Scalar>(coef: &[f64; NB], b: &[T; NB]) -> T {
    let mut s = b[0] * coef[0];
    for k in 1..NB {
        s += b[k] * coef[k];
    }
    s
}

impl ReducedModel {
    /// Fit the closed form to `source` and verify it at random configurations.
    pub fn fit(source: &impl RigidDynamics) -> Result<Self, ReducedError> {
        if source.n() != N {
            return Err(ReducedError::Joints(source.n()));
        }
        let g = 11;
        let mut rows = Vec::new();
        let mut ms = Vec::new();
        let mut gs = Vec::new();
        for i in 0..g {
            for j in 0..g {
                let th2 = -3.0 + 6.0 * (i as f64 + 0.37) / g as f64;
                let th3 = -3.0 + 6.0 * (j as f64 + 0.61) / g as f64;
                let th = [0.0, th2, th3, 0.0];
                let (b, _, _) = basis(th2, th3);
                rows.push(b);
                ms.push(source.mass_matrix(&th));
                gs.push(source.gravity(&th));
            }
        }
        let a = DMatrix::from_fn(rows.len(), NB, |r, k| rows[r][k]);
        let svd = a.clone().svd(true, true);
        let solve = |y: DVector<f64>| -> [f64; NB] {
            let x = svd.solve(&y, 1e-12).expect("SVD solve");
            let mut out = [0.0; NB];
            out.copy_from_slice(x.as_slice());
            out
        };
        let mut m = [[0.0; NB]; NM];
        for i in 0..N {
            for j in i..N {
                let y = DVector::from_iterator(rows.len(), ms.iter().map(|mm| mm[(i, j)]));
                m[idx(i, j)] = solve(y);
            }
        }
        let mut gc = [[0.0; NB]; N];
        for i in 0..N {
            let y = DVector::from_iterator(rows.len(), gs.iter().map(|gg| gg[i]));
            gc[i] = solve(y);
        }
        let mut model = ReducedModel {
            m,
            g: gc,
            verification_residual: 0.0,
        };
        // Verify against the full source (inverse dynamics and M, all joints moving).
        let mut rng = SplitMix64::new(0x5eed);
        let (mut err_id, mut scale_id, mut err_m, mut scale_m) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for _ in 0..40 {
            let th: Vec<f64> = (0..N).map(|_| rng.range(-3.0, 3.0)).collect();
            let dth: Vec<f64> = (0..N).map(|_| rng.range(-2.0, 2.0)).collect();
            let ddth: Vec<f64> = (0..N).map(|_| rng.range(-5.0, 5.0)).collect();
            let a = source.inverse_dynamics(&th, &dth, &ddth);
            let mut b = [0.0; N];
            model.inverse_dynamics_into(&mut (), &th, &dth, &ddth, 1.0, &mut b);
            for k in 0..N {
                scale_id = scale_id.max(a[k].abs());
                err_id = err_id.max((a[k] - b[k]).abs());
            }
            let mm = source.mass_matrix(&th);
            scale_m = scale_m.max(mm.amax());
            err_m = err_m.max((mm - model.mass_matrix(&th)).amax());
        }
        let (r_id, r_m) = (err_id / scale_id.max(1e-300), err_m / scale_m.max(1e-300));
        let (rel, what) = if r_id >= r_m {
            (r_id, "inverse dynamics")
        } else {
            (r_m, "the mass matrix")
        };
        model.verification_residual = rel;
        let tol = 1e-9;
        if !(rel < tol) {
            return Err(ReducedError::NotReducible {
                residual: rel,
                what,
                tol,
            });
        }
        Ok(model)
    }

    pub fn n(&self) -> usize {
        N
    }

    /// Mass matrix (f64), kg·m².
    pub fn mass_matrix(&self, theta: &[f64]) -> DMatrix<f64> {
        let (b, _, _) = basis(theta[1], theta[2]);
        DMatrix::from_fn(N, N, |i, j| dot(&self.m[idx(i, j)], &b))
    }
}

impl RigidDynamics for ReducedModel {
    /// The closed form needs no scratch memory.
    type Workspace<T: Scalar> = ();

    fn n(&self) -> usize {
        N
    }

    fn workspace<T: Scalar>(&self) {}

    /// Inverse dynamics, link side, N·m: `M ddtheta + C dtheta + gravity_scale G`.
    #[inline]
    fn inverse_dynamics_into<T: Scalar>(
        &self,
        _ws: &mut (),
        theta: &[T],
        dtheta: &[T],
        ddtheta: &[T],
        gravity_scale: f64,
        tau: &mut [T],
    ) {
        let (b, b2, b3) = basis(theta[1], theta[2]);
        let zero = c::<T>(0.0);
        let mut m = [[zero; N]; N];
        let mut d2 = [[zero; N]; N];
        let mut d3 = [[zero; N]; N];
        for i in 0..N {
            for j in i..N {
                let k = idx(i, j);
                let (x, y, z) = (
                    dot(&self.m[k], &b),
                    dot(&self.m[k], &b2),
                    dot(&self.m[k], &b3),
                );
                m[i][j] = x;
                m[j][i] = x;
                d2[i][j] = y;
                d2[j][i] = y;
                d3[i][j] = z;
                d3[j][i] = z;
            }
        }
        // C dtheta = Mdot dtheta - 1/2 [dtheta^T dM_i dtheta]
        let (w2, w3) = (dtheta[1], dtheta[2]);
        let mut q2 = zero; // dtheta^T D2 dtheta
        let mut q3 = zero;
        let mut md = [zero; N];
        for i in 0..N {
            let mut r2 = zero;
            let mut r3 = zero;
            for j in 0..N {
                r2 += d2[i][j] * dtheta[j];
                r3 += d3[i][j] * dtheta[j];
            }
            md[i] = r2 * w2 + r3 * w3;
            q2 += r2 * dtheta[i];
            q3 += r3 * dtheta[i];
        }
        for i in 0..N {
            let mut s = md[i] + dot(&self.g[i], &b) * gravity_scale;
            for j in 0..N {
                s += m[i][j] * ddtheta[j];
            }
            tau[i] = s;
        }
        tau[1] -= q2 * 0.5;
        tau[2] -= q3 * 0.5;
    }

    fn mass_matrix(&self, theta: &[f64]) -> DMatrix<f64> {
        ReducedModel::mass_matrix(self, theta)
    }
}

/// Second derivatives of the basis: (d2/dth2^2, d2/dth2 dth3, d2/dth3^2).
#[inline(always)]
fn basis2<T: Scalar>(v: &[T; NB]) -> ([T; NB], [T; NB], [T; NB]) {
    let zero = c::<T>(0.0);
    let mut b22 = [zero; NB];
    let mut b23 = [zero; NB];
    let mut b33 = [zero; NB];
    for (f, &(a, b)) in FREQ.iter().enumerate() {
        let (a, b) = (a as f64, b as f64);
        // d2 cos(a x + b y) = -cos * (a dx + b dy)^2, same for sin
        for k in [1 + 2 * f, 2 + 2 * f] {
            b22[k] = v[k] * (-a * a);
            b23[k] = v[k] * (-a * b);
            b33[k] = v[k] * (-b * b);
        }
    }
    (b22, b23, b33)
}

/// Link-side torque and its partial derivatives with respect to theta, dtheta and
/// ddtheta, in closed form (the derivatives of the trigonometric basis are exact):
/// `.0 = tau`, `.1[i][k] = dtau_i/dtheta_k`, `.2 = dtau/ddtheta`, `.3 = dtau/dddtheta
/// = M`. Checked against dual numbers through the closed form's
/// [`RigidDynamics::inverse_dynamics_into`] in the tests. N·m, link side.
pub type TauJacobian<T = f64> = ([T; 4], [[T; 4]; 4], [[T; 4]; 4], [[T; 4]; 4]);

type Mat<T> = [[T; N]; N];

impl ReducedModel {
    /// See [`TauJacobian`]; generic over the scalar so that dual numbers can carry
    /// derivatives of these derivatives (the indirect method's sensitivities).
    pub fn inverse_dynamics_jacobian<T: Scalar>(
        &self,
        q: &[T; 4],
        v: &[T; 4],
        a: &[T; 4],
    ) -> TauJacobian<T> {
        let zero = c::<T>(0.0);
        let (b, b2, b3) = basis(q[1], q[2]);
        let (b22, b23, b33) = basis2(&b);
        let mut m: Mat<T> = [[zero; N]; N];
        let mut d2 = m;
        let mut d3 = m;
        let mut d22 = m;
        let mut d23 = m;
        let mut d33 = m;
        for i in 0..N {
            for j in i..N {
                let cf = &self.m[idx(i, j)];
                let vals = [
                    dot(cf, &b),
                    dot(cf, &b2),
                    dot(cf, &b3),
                    dot(cf, &b22),
                    dot(cf, &b23),
                    dot(cf, &b33),
                ];
                for (mat, x) in [&mut m, &mut d2, &mut d3, &mut d22, &mut d23, &mut d33]
                    .into_iter()
                    .zip(vals)
                {
                    mat[i][j] = x;
                    mat[j][i] = x;
                }
            }
        }
        let mv = |mat: &Mat<T>, x: &[T; 4]| -> [T; 4] {
            let mut o = [zero; 4];
            for i in 0..N {
                for j in 0..N {
                    o[i] += mat[i][j] * x[j];
                }
            }
            o
        };
        let quad = |mat: &Mat<T>, x: &[T; 4]| -> T {
            let y = mv(mat, x);
            let mut s = zero;
            for i in 0..N {
                s += y[i] * x[i];
            }
            s
        };
        // Mdot = D2 v2 + D3 v3;  c = Mdot v - 1/2 [0, v^T D2 v, v^T D3 v, 0]
        let mut mdot: Mat<T> = [[zero; N]; N];
        for i in 0..N {
            for j in 0..N {
                mdot[i][j] = d2[i][j] * v[1] + d3[i][j] * v[2];
            }
        }
        let ma = mv(&m, a);
        let mdv = mv(&mdot, v);
        let d2v = mv(&d2, v);
        let d3v = mv(&d3, v);
        let mut tau = [zero; 4];
        for i in 0..N {
            tau[i] = ma[i] + mdv[i] + dot(&self.g[i], &b);
        }
        tau[1] -= quad(&d2, v) * 0.5;
        tau[2] -= quad(&d3, v) * 0.5;
        // d tau / d v_k
        let mut jv = [[zero; 4]; 4];
        for i in 0..N {
            for k in 0..N {
                let mut x = mdot[i][k];
                if k == 1 {
                    x += d2v[i];
                }
                if k == 2 {
                    x += d3v[i];
                }
                if i == 1 {
                    x -= d2v[k];
                }
                if i == 2 {
                    x -= d3v[k];
                }
                jv[i][k] = x;
            }
        }
        // d tau / d q_p for p = 1 (theta2), 2 (theta3); theta1 and theta4 are cyclic
        let mut jq = [[zero; 4]; 4];
        for (p, (dp, dp2, dp3, gb)) in [
            (1usize, (&d2, &d22, &d23, &b2)),
            (2usize, (&d3, &d23, &d33, &b3)),
        ] {
            let mut mdot_p: Mat<T> = [[zero; N]; N];
            for i in 0..N {
                for j in 0..N {
                    mdot_p[i][j] = dp2[i][j] * v[1] + dp3[i][j] * v[2];
                }
            }
            let a_term = mv(dp, a);
            let c_term = mv(&mdot_p, v);
            for i in 0..N {
                jq[i][p] = a_term[i] + c_term[i] + dot(&self.g[i], gb);
            }
            jq[1][p] -= quad(dp2, v) * 0.5;
            jq[2][p] -= quad(dp3, v) * 0.5;
        }
        (tau, jq, jv, m)
    }
}
