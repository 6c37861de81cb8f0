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
