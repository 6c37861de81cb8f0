//! The paper's published rigid-body model, as a second implementation of eq. (1):
//! the inertia matrix exactly as printed (eq. (2)-(3)), the Coriolis matrix
//! derived from it through Christoffel symbols (not the printed eq. (5), which has
//! errors, see `../shared/paper/NOTES.md`), and gravity from the URDF (the paper gives
//! none). The printed C is kept too, for the tests that document its errors.
//!
//! Coordinates are the paper's `theta1..theta3` (identical to the URDF's active joints
//! 1-3). The paper's model has no wrist: joint 4's torque, and the rows and columns of
//! joint 4 (the inertial coupling `M_i4 ddtheta_4`), come from the URDF RDM; velocity
//! terms between the printed block and joint 4 are taken as zero (exact for the shipped
//! URDF, whose `M_i4` are constant). Torques are link side, N·m.

use crate::dynamics::rnea::{DynamicsError, Rdm, RneaWorkspace, christoffel_coriolis};
use crate::dynamics::scalar::{Scalar, c};
use nalgebra::DMatrix;
use num_dual::{Dual, Dual64};

/// Figures the paper reports, for side-by-side printing.
pub mod reported {
    /// Max |T_RDM - T_VPM| per joint 1-3, N·m (Sec. 2, Fig. 4).
    pub const RDM_TORQUE_ERROR: [f64; 3] = [647.06, 238.46, 206.25];
    /// Max |T_RFCDM - T_VPM| per joint 1-3, N·m (Sec. 2, Fig. 4).
    pub const RFCDM_TORQUE_ERROR: [f64; 3] = [294.12, 230.77, 61.25];
    /// Motor torque limits used in planning, joints 1-3, N·m (Sec. 3.2).
    pub const MOTOR_TORQUE_LIMIT: [f64; 3] = [100.0, 70.0, 70.0];
    /// Simulated energy index, 7th-degree polynomial and energy-optimal (Sec. 3.2);
    /// printed as kJ, probably J in N²·m²·s (NOTES.md).
    pub const SIMULATED_POLY7: f64 = 14.674;
    pub const SIMULATED_OPTIMAL: f64 = 12.702;
    /// Reduction, simulated and measured, per cent.
    pub const SIMULATED_REDUCTION_PERCENT: f64 = 13.44;
    pub const MEASURED_REDUCTION_PERCENT: f64 = 15.309;
    /// Table 2 means, kJ as printed.
    pub const MEASURED_OPTIMAL_MEAN: f64 = 14.428;
    pub const MEASURED_POLY7_MEAN: f64 = 17.036;
}

/// The printed inertia matrix entries `(M11, M22, M33, M23)` of eq. (3), kg·m²;
/// `M12 = M13 = 0`. Generic so that its derivatives are exact.
pub fn printed_m<T: Scalar>(th2: T, th3: T) -> (T, T, T, T) {
    let c2 = th2.cos();
    let c3 = th3.cos();
    let c3a = (th3 + 0.26).cos();
    let m11 = c3a * c3a * 4.36 - c3a * c2 * 45.10 + c3 * c3 * 234.42 + c2 * c2 * 345.89
        - c2 * c3 * 394.58
        + c2 * 192.48
        - c3 * 94.58
        - c3a * 10.76
        + 52.56;
    let d = th2 - th3;
    let m23 = (d - 0.26).cos() * 22.55 - d.cos() * 194.19;
    (m11, c(365.37), c(242.26), m23)
}

/// The 3x3 printed inertia matrix, kg·m².
pub fn printed_mass_matrix(theta: &[f64]) -> DMatrix<f64> {
    let (m11, m22, m33, m23) = printed_m(theta[1], theta[2]);
    DMatrix::from_row_slice(3, 3, &[m11, 0.0, 0.0, 0.0, m22, m23, 0.0, m23, m33])
}

/// Partial derivatives of the printed M (3x3), by dual numbers.
pub fn printed_mass_matrix_derivatives(theta: &[f64]) -> Vec<DMatrix<f64>> {
    (0..3)
        .map(|k| {
            let d = |i: usize| {
                let x = Dual64::from_re(theta[i]);
                if i == k { x.derivative() } else { x }
            };
            let (m11, m22, m33, m23) = printed_m(d(1), d(2));
            DMatrix::from_row_slice(
                3,
                3,
                &[
                    m11.eps, 0.0, 0.0, 0.0, m22.eps, m23.eps, 0.0, m23.eps, m33.eps,
                ],
            )
        })
        .collect()
}

/// Coriolis matrix derived from the printed M by Christoffel symbols (3x3).
pub fn derived_coriolis_matrix(theta: &[f64], dtheta: &[f64]) -> DMatrix<f64> {
    christoffel_coriolis(&printed_mass_matrix_derivatives(theta), &dtheta[..3])
}

/// The C coefficients of eq. (5) exactly as printed: `(C12, C13, C23)`.
pub fn printed_c_coefficients(th2: f64, th3: f64) -> (f64, f64, f64) {
    let c12 = 45.10 * th2.sin() * (th3 + 0.26).cos() - 345.89 * th2.sin()
        + 394.58 * th2.sin() * th3.cos()
        - 192.49 * th3.sin();
    let c13 = 10.76 * (th3 + 0.26).sin() - 4.36 * (2.0 * th3 + 0.53).sin()
        + 394.58 * th2.cos() * th3.sin()
        + 45.10 * (th3 + 0.26).sin() * th2.cos()
        + 94.58 * th3.sin()
        - 235.42 * (2.0 * th3).sin();
    let c23 = 22.55 * (th2 - th3 - 0.26).sin() - 194.19 * (th2 - th3).sin();
    (c12, c13, c23)
}

/// The C coefficients with the corrections of NOTES.md (`sin 2theta2`, `192.48 sin
/// theta2`, `234.42 sin 2theta3`, `sin(2theta3 + 0.52)`).
pub fn corrected_c_coefficients(th2: f64, th3: f64) -> (f64, f64, f64) {
    let c12 = 45.10 * th2.sin() * (th3 + 0.26).cos() - 345.89 * (2.0 * th2).sin()
        + 394.58 * th2.sin() * th3.cos()
        - 192.48 * th2.sin();
    let c13 = 10.76 * (th3 + 0.26).sin() - 4.36 * (2.0 * th3 + 0.52).sin()
        + 394.58 * th2.cos() * th3.sin()
        + 45.10 * (th3 + 0.26).sin() * th2.cos()
        + 94.58 * th3.sin()
        - 234.42 * (2.0 * th3).sin();
    let (_, _, c23) = printed_c_coefficients(th2, th3);
    (c12, c13, c23)
}

/// `C(theta, dtheta) dtheta` from coefficients `(C12, C13, C23)` with eq. (4)'s
/// structure: `C21 = -C12/2`, `C31 = -C13/2`, `C32 = -C23`. `printed_row1` uses the
/// printed first row `[0, C12 dth2, C13 dth3]` (squared velocities, the misprint);
/// otherwise the row Lagrange gives, `[0, C12 dth1, C13 dth1]`.
pub fn c_times_dtheta(coef: (f64, f64, f64), dth: &[f64], printed_row1: bool) -> [f64; 3] {
    let (c12, c13, c23) = coef;
    let (d1, d2, d3) = (dth[0], dth[1], dth[2]);
    let row1 = if printed_row1 {
        c12 * d2 * d2 + c13 * d3 * d3
    } else {
        c12 * d1 * d2 + c13 * d1 * d3
    };
    [
        row1,
        -0.5 * c12 * d1 * d1 + c23 * d3 * d3,
        -0.5 * c13 * d1 * d1 - c23 * d2 * d2,
    ]
}

/// The paper's model as a rigid core: printed M, Christoffel C, URDF gravity; joint 4
/// (and its coupling) from the URDF RDM.
#[derive(Debug, Clone)]
pub struct PaperModel {
    urdf: Rdm,
}

impl PaperModel {
    /// `urdf` supplies gravity and everything about joints beyond the third. The
    /// description must have between 3 and 8 active joints, the first three being the
    /// paper's theta1..theta3.
    pub fn new(urdf: Rdm) -> Result<Self, DynamicsError> {
        if !(3..=8).contains(&urdf.n()) {
            return Err(DynamicsError::Shape {
                file: urdf.file().to_string(),
                message: format!(
                    "the paper's model needs 3 to 8 active joints (theta1..theta3 first), found {}",
                    urdf.n()
                ),
            });
        }
        Ok(PaperModel { urdf })
    }

    pub fn n(&self) -> usize {
        self.urdf.n()
    }

    pub fn urdf(&self) -> &Rdm {
        &self.urdf
    }

    /// Inverse dynamics, link side, N·m, generic over the scalar.
    pub fn inverse_dynamics_into<T: Scalar>(
        &self,
        ws: &mut RneaWorkspace<T>,
        theta: &[T],
        dtheta: &[T],
        ddtheta: &[T],
        gravity_scale: f64,
        tau: &mut [T],
    ) {
        let n = self.urdf.n();
        // URDF part: gravity for joints 1-3, and the full torque of joints 4.. (whose
        // rows the paper does not model). tau_urdf = M_u dd + C_u d + G_u.
        self.urdf
            .inverse_dynamics_into(ws, theta, dtheta, ddtheta, gravity_scale, tau);
        let mut rows = [c::<T>(0.0); 3];
        // rows 1-3: printed M, its Christoffel C, and the URDF's gravity
        let zero = [c::<T>(0.0); 8];
        let mut g = [c::<T>(0.0); 8];
        self.urdf.inverse_dynamics_into(
            ws,
            theta,
            &zero[..n],
            &zero[..n],
            gravity_scale,
            &mut g[..n],
        );
        // coupling of rows 1-3 to the joints beyond the paper's three (URDF M_i4 ddtheta_4,
        // from an RNEA call with only those accelerations, no velocity, no gravity)
        let mut dd4 = [c::<T>(0.0); 8];
        dd4[3..n].copy_from_slice(&ddtheta[3..n]);
        let mut m4 = [c::<T>(0.0); 8];
        self.urdf
            .inverse_dynamics_into(ws, theta, &zero[..n], &dd4[..n], 0.0, &mut m4[..n]);
        // printed M and its Christoffel C, generic
        let (m11, m22, m33, m23) = printed_m(theta[1], theta[2]);
        // dM/dtheta2, dM/dtheta3 of the printed entries (M depends on th2, th3 only)
        let (dm11_2, dm11_3, dm23_2, dm23_3) = printed_m_partials(theta[1], theta[2]);
        let (d1, d2, d3) = (dtheta[0], dtheta[1], dtheta[2]);
        // C dtheta with Christoffel symbols of a matrix depending on th2, th3 only:
        // row 1: dM11/dth2 d1 d2 + dM11/dth3 d1 d3
        // row 2: -1/2 dM11/dth2 d1^2 + (dM23/dth3) d3^2 + ... (M22, M33 constant)
        let cor1 = dm11_2 * d1 * d2 + dm11_3 * d1 * d3;
        let cor2 = dm11_2 * d1 * d1 * (-0.5) + dm23_3 * d3 * d3;
        let cor3 = dm11_3 * d1 * d1 * (-0.5) + dm23_2 * d2 * d2;
        let (a1, a2, a3) = (ddtheta[0], ddtheta[1], ddtheta[2]);
        rows[0] = m11 * a1 + cor1 + g[0] + m4[0];
        rows[1] = m22 * a2 + m23 * a3 + cor2 + g[1] + m4[1];
        rows[2] = m23 * a2 + m33 * a3 + cor3 + g[2] + m4[2];
        tau[..3].copy_from_slice(&rows);
    }

    /// Mass matrix (n x n): printed 3x3 block, URDF elsewhere.
    pub fn mass_matrix(&self, theta: &[f64]) -> DMatrix<f64> {
        let mut m = self.urdf.mass_matrix(theta);
        let p = printed_mass_matrix(theta);
        for i in 0..3 {
            for j in 0..3 {
                m[(i, j)] = p[(i, j)];
            }
        }
        m
    }
}

crate::dynamics::rnea_backed_dynamics!(PaperModel, |m| &m.urdf);

/// `(dM11/dth2, dM11/dth3, dM23/dth2, dM23/dth3)` of the printed M, generic: nested
/// dual numbers through [`printed_m`] itself, so C cannot drift from M.
pub fn printed_m_partials<T: Scalar>(th2: T, th3: T) -> (T, T, T, T) {
    let one = c::<T>(1.0);
    let zero = c::<T>(0.0);
    let (m11_a, _, _, m23_a) = printed_m(Dual::new(th2, one), Dual::new(th3, zero));
    let (m11_b, _, _, m23_b) = printed_m(Dual::new(th2, zero), Dual::new(th3, one));
    (m11_a.eps, m11_b.eps, m23_a.eps, m23_b.eps)
}
