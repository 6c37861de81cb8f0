//! The not-a-knot cubic spline of positions on non-uniform knots: second derivatives
//! at the knots from a tridiagonal system (third derivative continuous at the second
//! and the second-last knot), solved once for all joints by the Thomas algorithm, which
//! is stable here as the reduced system is strictly diagonally dominant.

/// Second derivatives `m[i * n + j]` of the not-a-knot spline through `y[i * n + j]`
/// at knots `t` (strictly increasing, at least 4).
pub fn not_a_knot(t: &[f64], y: &[f64], n: usize) -> Vec<f64> {
    let len = t.len();
    assert!(len >= 4, "the not-a-knot spline needs 4 knots");
    let h: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    // unknowns m_1 .. m_(len-2); row r is the equation of knot i = r + 1
    let rows = len - 2;
    let (mut sub, mut diag, mut sup) = (vec![0.0; rows], vec![0.0; rows], vec![0.0; rows]);
    for r in 0..rows {
        let i = r + 1;
        sub[r] = h[i - 1];
        diag[r] = 2.0 * (h[i - 1] + h[i]);
        sup[r] = h[i];
    }
    // not-a-knot at the left: m_0 = (1 + h0/h1) m_1 - (h0/h1) m_2, into row 0
    let (h0, h1) = (h[0], h[1]);
    diag[0] = 3.0 * h0 + 2.0 * h1 + h0 * h0 / h1;
    sup[0] = h1 - h0 * h0 / h1;
    sub[0] = 0.0;
    // at the right: m_(L-1) = (1 + a/b) m_(L-2) - (a/b) m_(L-3), a = h_(L-2), b = h_(L-3)
    let (a, b) = (h[len - 2], h[len - 3]);
    let last = rows - 1;
    // (with 4 knots, rows 0 and 1 carry the left and the right end)
    diag[last] = 2.0 * b + 3.0 * a + a * a / b;
    sub[last] = b - a * a / b;
    sup[last] = 0.0;
    // forward elimination (shared by all joints)
    let mut c = vec![0.0; rows];
    let mut d = vec![0.0; rows];
    c[0] = sup[0] / diag[0];
    d[0] = diag[0];
    for r in 1..rows {
        d[r] = diag[r] - sub[r] * c[r - 1];
        c[r] = sup[r] / d[r];
    }
    let mut m = vec![0.0; len * n];
    let mut rhs = vec![0.0; rows];
    for j in 0..n {
        for r in 0..rows {
            let i = r + 1;
            let s1 = (y[(i + 1) * n + j] - y[i * n + j]) / h[i];
            let s0 = (y[i * n + j] - y[(i - 1) * n + j]) / h[i - 1];
            rhs[r] = 6.0 * (s1 - s0);
        }
        rhs[0] /= d[0];
        for r in 1..rows {
            rhs[r] = (rhs[r] - sub[r] * rhs[r - 1]) / d[r];
        }
        for r in (0..rows - 1).rev() {
            rhs[r] -= c[r] * rhs[r + 1];
        }
        for r in 0..rows {
            m[(r + 1) * n + j] = rhs[r];
        }
        let (m1, m2) = (m[n + j], m[2 * n + j]);
        m[j] = (1.0 + h0 / h1) * m1 - (h0 / h1) * m2;
        let (p, q) = (m[(len - 2) * n + j], m[(len - 3) * n + j]);
        m[(len - 1) * n + j] = (1.0 + a / b) * p - (a / b) * q;
    }
    m
}

/// The spline on the interval `[t0, t0 + h]` at `t`: position, velocity, acceleration
/// from the end values `y0, y1` and second derivatives `m0, m1`.
#[inline]
pub fn eval(h: f64, s: f64, y0: f64, y1: f64, m0: f64, m1: f64) -> (f64, f64, f64) {
    // s = (t - t0) / h; A = 1 - s, B = s
    let (a, b) = (1.0 - s, s);
    let q = a * y0 + b * y1 + ((a * a * a - a) * m0 + (b * b * b - b) * m1) * h * h / 6.0;
    let dq =
        (y1 - y0) / h - (3.0 * a * a - 1.0) / 6.0 * h * m0 + (3.0 * b * b - 1.0) / 6.0 * h * m1;
    let ddq = a * m0 + b * m1;
    (q, dq, ddq)
}
