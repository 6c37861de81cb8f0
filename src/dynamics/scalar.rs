//! The scalar type the dynamics are generic over, and the small 3-vector algebra the
//! recursive Newton-Euler algorithm needs.
//!
//! Every dynamics routine is written once, generic over [`Scalar`]: `f64` for plain
//! evaluation and the dual numbers of the `num-dual` crate (e.g.
//! `num_dual::DualSVec64<N>`) for exact derivatives. Geometry and inertia stay `f64`;
//! only joint coordinates and what depends on them carry derivatives, so the vector
//! type here mixes an `f64` matrix with a generic vector (which nalgebra cannot do).

pub use num_dual::{DualNum, DualStruct};

/// A real scalar for the dynamics: `f64` or a forward-mode dual number over `f64`.
pub trait Scalar: DualNum<Primitive = f64> + DualStruct<Real = f64> + Copy + Send + Sync {}
impl<T> Scalar for T where T: DualNum<Primitive = f64> + DualStruct<Real = f64> + Copy + Send + Sync {}

/// Build a scalar from a constant.
#[inline(always)]
pub fn c<T: Scalar>(x: f64) -> T {
    T::from(x)
}

/// Real part (value without derivatives).
#[inline(always)]
pub fn re<T: Scalar>(x: &T) -> f64 {
    x.re()
}

/// 3x3 `f64` matrix, row major.
pub type M3 = [[f64; 3]; 3];

/// A 3-vector over a generic scalar.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct V3<T> {
    pub x: T,
    pub y: T,
    pub z: T,
}

impl<T: Scalar> V3<T> {
    #[inline(always)]
    pub fn zero() -> Self {
        let z = c(0.0);
        V3 { x: z, y: z, z }
    }
    #[inline(always)]
    pub fn from_f64(v: [f64; 3]) -> Self {
        V3 {
            x: c(v[0]),
            y: c(v[1]),
            z: c(v[2]),
        }
    }
    #[inline(always)]
    pub fn add(self, o: Self) -> Self {
        V3 {
            x: self.x + o.x,
            y: self.y + o.y,
            z: self.z + o.z,
        }
    }
    #[inline(always)]
    pub fn sub(self, o: Self) -> Self {
        V3 {
            x: self.x - o.x,
            y: self.y - o.y,
            z: self.z - o.z,
        }
    }
    #[inline(always)]
    pub fn scale(self, s: T) -> Self {
        V3 {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }
    #[inline(always)]
    pub fn scale_f(self, s: f64) -> Self {
        V3 {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }
    #[inline(always)]
    pub fn dot(self, o: Self) -> T {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    /// Dot product with a constant vector.
    #[inline(always)]
    pub fn dot_f(self, o: [f64; 3]) -> T {
        self.x * o[0] + self.y * o[1] + self.z * o[2]
    }
    #[inline(always)]
    pub fn cross(self, o: Self) -> Self {
        V3 {
            x: self.y * o.z - self.z * o.y,
            y: self.z * o.x - self.x * o.z,
            z: self.x * o.y - self.y * o.x,
        }
    }
    /// `self x o` with a constant `o`.
    #[inline(always)]
    pub fn cross_f(self, o: [f64; 3]) -> Self {
        V3 {
            x: self.y * o[2] - self.z * o[1],
            y: self.z * o[0] - self.x * o[2],
            z: self.x * o[1] - self.y * o[0],
        }
    }
    /// `o x self` with a constant `o`.
    #[inline(always)]
    pub fn f_cross(o: [f64; 3], v: Self) -> Self {
        V3 {
            x: v.z * o[1] - v.y * o[2],
            y: v.x * o[2] - v.z * o[0],
            z: v.y * o[0] - v.x * o[1],
        }
    }
    /// Constant vector times a scalar.
    #[inline(always)]
    pub fn f_scale(o: [f64; 3], s: T) -> Self {
        V3 {
            x: s * o[0],
            y: s * o[1],
            z: s * o[2],
        }
    }
    pub fn re(&self) -> [f64; 3] {
        [self.x.re(), self.y.re(), self.z.re()]
    }
}

/// `m v` for a constant matrix.
#[inline(always)]
pub fn mat_vec<T: Scalar>(m: &M3, v: V3<T>) -> V3<T> {
    V3 {
        x: v.x * m[0][0] + v.y * m[0][1] + v.z * m[0][2],
        y: v.x * m[1][0] + v.y * m[1][1] + v.z * m[1][2],
        z: v.x * m[2][0] + v.y * m[2][1] + v.z * m[2][2],
    }
}

/// `m^T v` for a constant matrix.
#[inline(always)]
pub fn mat_t_vec<T: Scalar>(m: &M3, v: V3<T>) -> V3<T> {
    V3 {
        x: v.x * m[0][0] + v.y * m[1][0] + v.z * m[2][0],
        y: v.x * m[0][1] + v.y * m[1][1] + v.z * m[2][1],
        z: v.x * m[0][2] + v.y * m[1][2] + v.z * m[2][2],
    }
}

/// Convert a nalgebra matrix to the row-major array form.
pub fn m3_from_na(m: &nalgebra::Matrix3<f64>) -> M3 {
    [
        [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
        [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
        [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_dual::Dual64;

    #[test]
    fn cross_products_agree_with_each_other() {
        let a = [0.3, -1.2, 2.0];
        let b = V3::<f64>::from_f64([1.5, 0.25, -0.7]);
        let av = V3::<f64>::from_f64(a);
        assert_eq!(V3::f_cross(a, b), av.cross(b));
        assert_eq!(b.cross_f(a), b.cross(av));
    }

    #[test]
    fn dual_numbers_carry_derivatives_through_products() {
        let x = Dual64::from_re(2.0).derivative();
        let v = V3::<Dual64>::from_f64([1.0, 2.0, 3.0]).scale(x);
        let d = v.dot(v); // 14 x^2 -> derivative 28 x = 56
        assert!((d.re - 56.0).abs() < 1e-12);
        assert!((d.eps - 56.0).abs() < 1e-12);
    }
}
