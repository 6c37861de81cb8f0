//! Mass properties of a link ([`Inertial`]) and their physical validity
//! ([`InertialError`]): finite, non-negative mass, symmetric positive semi-definite
//! inertia whose principal moments satisfy the triangle inequality, and magnitudes
//! within the ranges below (far beyond any robot, so that no product of them overflows).

use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use thiserror::Error;

/// Mass properties of a link, in the link frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertial {
    /// kg
    pub mass: f64,
    /// Centre of mass in the link frame, m.
    pub com: Vector3<f64>,
    /// Inertia about the centre of mass, axes of the link frame, kg·m².
    pub inertia: Matrix3<f64>,
}

/// Largest accepted link mass, kg.
pub const MAX_MASS: f64 = 1e6;
/// Largest accepted distance of a centre of mass from its link frame (and of a joint or
/// shape origin from its parent frame), m.
pub const MAX_LENGTH: f64 = 100.0;
/// Largest accepted inertia entry, kg·m².
pub const MAX_INERTIA: f64 = 1e8;

/// Why an [`Inertial`] is not physically valid (the `reason` of
/// [`DescriptionError::InvalidInertial`](super::DescriptionError::InvalidInertial)).
///
/// The first six variants come from [`Inertial::check`]; the last two from
/// [`Description::set_link_mass`](super::Description::set_link_mass).
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum InertialError {
    #[error("non-finite value")]
    NotFinite,
    #[error("negative mass {0}")]
    NegativeMass(f64),
    /// A magnitude beyond [`MAX_MASS`], [`MAX_LENGTH`] or [`MAX_INERTIA`].
    #[error("{what} {value:e} is beyond the accepted {limit:e}")]
    OutOfRange {
        what: &'static str,
        value: f64,
        limit: f64,
    },
    #[error("inertia matrix is not symmetric")]
    NotSymmetric,
    #[error("zero mass with a non-zero inertia")]
    ZeroMassWithInertia,
    /// The offending principal moment.
    #[error("inertia is not positive semi-definite (principal moment {0:.6e})")]
    NotPsd(f64),
    /// The three principal moments.
    #[error(
        "principal moments {:.6e}, {:.6e}, {:.6e} violate the triangle inequality",
        .0[0], .0[1], .0[2]
    )]
    Triangle([f64; 3]),
    /// A requested new mass (kg) that is negative or not finite.
    #[error("mass {0} kg is not a finite non-negative number")]
    BadNewMass(f64),
    /// The link has no mass properties to rescale.
    #[error("has no <inertial> to rescale")]
    NothingToRescale,
}

impl Inertial {
    /// Inertia about the link-frame origin (parallel-axis theorem).
    pub fn inertia_about_origin(&self) -> Matrix3<f64> {
        let c = self.com;
        self.inertia + self.mass * (Matrix3::identity() * c.dot(&c) - c * c.transpose())
    }

    /// Check physical validity: finite, mass >= 0, inertia symmetric positive
    /// semi-definite with principal moments satisfying the triangle inequality, mass,
    /// centre-of-mass distance and inertia within [`MAX_MASS`], [`MAX_LENGTH`],
    /// [`MAX_INERTIA`].
    pub fn check(&self) -> Result<(), InertialError> {
        let finite = self.mass.is_finite()
            && self.com.iter().all(|x| x.is_finite())
            && self.inertia.iter().all(|x| x.is_finite());
        if !finite {
            return Err(InertialError::NotFinite);
        }
        if self.mass < 0.0 {
            return Err(InertialError::NegativeMass(self.mass));
        }
        let ranges = [
            ("mass (kg)", self.mass, MAX_MASS),
            ("centre of mass distance (m)", self.com.norm(), MAX_LENGTH),
            (
                "inertia entry (kg m^2)",
                self.inertia.abs().max(),
                MAX_INERTIA,
            ),
        ];
        for (what, value, limit) in ranges {
            if value > limit {
                return Err(InertialError::OutOfRange { what, value, limit });
            }
        }
        let i = &self.inertia;
        let scale = i.abs().max().max(1e-300);
        if (i - i.transpose()).abs().max() > 1e-12 * scale {
            return Err(InertialError::NotSymmetric);
        }
        if self.mass == 0.0 {
            if i.abs().max() > 0.0 {
                return Err(InertialError::ZeroMassWithInertia);
            }
            return Ok(());
        }
        let eig = SymmetricEigen::new(*i).eigenvalues;
        // relative tolerance, plus the rounding of values printed with 9 decimals
        let tol = 1e-9 * scale + 1e-9;
        for k in 0..3 {
            if eig[k] < -tol {
                return Err(InertialError::NotPsd(eig[k]));
            }
            let (a, b) = (eig[(k + 1) % 3], eig[(k + 2) % 3]);
            if eig[k] > a + b + tol {
                return Err(InertialError::Triangle([eig[0], eig[1], eig[2]]));
            }
        }
        Ok(())
    }
}
