//! The rigid-body dynamics of the palletizer, eq. (1):
//! `M(theta) ddtheta + C(theta, dtheta) dtheta + G(theta) = T`, link side, N·m.
//!
//! | submodule | owns | paper |
//! |---|---|---|
//! | [`rnea`] | the RDM from the URDF: recursive Newton-Euler, its workspace | eq. (1) |
//! | [`paper`] | the published M, the C derived from it, the printed C | eq. (2)-(6) |
//! | [`closed_form`] | exact closed form of M, G (trigonometric polynomials) for planning | eq. (1) in the form of eq. (3) |
//! | [`core`] | [`core::CoreKind`] and the selectable rigid core (dispatch), rigid motor torque | Sec. 3.1 |
//! | [`identification`] | inertial parameters fitted to the published M | eq. (3) |
//! | [`scalar`] | the scalar the dynamics are generic over (f64, dual numbers) | |

pub mod closed_form;
pub mod core;
pub mod identification;
pub mod paper;
pub mod rnea;
pub mod scalar;

use nalgebra::DMatrix;
use scalar::Scalar;

/// A rigid-body model of eq. (1), link side, N·m, in the active (paper) coordinates:
/// `tau = M(theta) ddtheta + C(theta, dtheta) dtheta + gravity_scale G(theta)`.
///
/// Implemented by [`rnea::Rdm`], [`paper::PaperModel`], [`closed_form::ReducedModel`]
/// and [`core::RigidCore`]. The provided methods are the f64 conveniences; each
/// evaluates [`RigidDynamics::inverse_dynamics_into`] exactly as the types' own methods
/// of the same name do.
pub trait RigidDynamics {
    /// Scratch memory of one evaluation over the scalar `T`: [`rnea::RneaWorkspace`] for
    /// the models that run the recursion, `()` for the closed form.
    type Workspace<T: Scalar>;

    /// Number of active coordinates.
    fn n(&self) -> usize;

    /// A fresh workspace.
    fn workspace<T: Scalar>(&self) -> Self::Workspace<T>;

    /// Inverse dynamics into `tau` (length n), generic over the scalar; `gravity_scale`
    /// is 1 for the physical model and 0 to drop gravity.
    fn inverse_dynamics_into<T: Scalar>(
        &self,
        ws: &mut Self::Workspace<T>,
        theta: &[T],
        dtheta: &[T],
        ddtheta: &[T],
        gravity_scale: f64,
        tau: &mut [T],
    );

    /// Inverse dynamics in f64 (allocates a workspace), N·m.
    fn inverse_dynamics(&self, theta: &[f64], dtheta: &[f64], ddtheta: &[f64]) -> Vec<f64> {
        let mut ws = self.workspace();
        let mut tau = vec![0.0; self.n()];
        self.inverse_dynamics_into(&mut ws, theta, dtheta, ddtheta, 1.0, &mut tau);
        tau
    }

    /// Mass matrix M(theta) (n x n), kg·m².
    fn mass_matrix(&self, theta: &[f64]) -> DMatrix<f64>;

    /// Gravity torque G(theta), N·m.
    fn gravity(&self, theta: &[f64]) -> Vec<f64> {
        let z = vec![0.0; self.n()];
        self.inverse_dynamics(theta, &z, &z)
    }
}

/// The [`RigidDynamics`] impl of a model that runs the URDF RNEA: its own inherent `n`,
/// `inverse_dynamics_into` and `mass_matrix`, with a workspace made from the [`rnea::Rdm`]
/// that `$rdm` (a closure of the model) returns.
macro_rules! rnea_backed_dynamics {
    ($ty:ty, |$m:ident| $rdm:expr) => {
        impl $crate::dynamics::RigidDynamics for $ty {
            type Workspace<T: $crate::dynamics::scalar::Scalar> =
                $crate::dynamics::rnea::RneaWorkspace<T>;

            fn n(&self) -> usize {
                <$ty>::n(self)
            }

            fn workspace<T: $crate::dynamics::scalar::Scalar>(&self) -> Self::Workspace<T> {
                let $m = self;
                $crate::dynamics::rnea::RneaWorkspace::new($rdm)
            }

            #[inline]
            fn inverse_dynamics_into<T: $crate::dynamics::scalar::Scalar>(
                &self,
                ws: &mut Self::Workspace<T>,
                theta: &[T],
                dtheta: &[T],
                ddtheta: &[T],
                gravity_scale: f64,
                tau: &mut [T],
            ) {
                <$ty>::inverse_dynamics_into(self, ws, theta, dtheta, ddtheta, gravity_scale, tau)
            }

            fn mass_matrix(&self, theta: &[f64]) -> nalgebra::DMatrix<f64> {
                <$ty>::mass_matrix(self, theta)
            }
        }
    };
}
pub(crate) use rnea_backed_dynamics;
