//! The cell and the clearance: collision geometry with parry3d.
//!
//! - [`shape`]: URDF `<collision>` primitives as parry shapes;
//! - [`robot`]: the robot's posed collision shapes (every link, the passive
//!   parallelogram links and the carried payload) and the displacement bound;
//! - [`acm`]: the allowed-collision matrix, computed by sampling, read and written;
//! - [`stack`], [`model`]: the stack as built layer by layer, and the cell (floor,
//!   pallet, stack, conveyor, obstacles, safety distance);
//! - [`query`]: the signed distance of two shapes (separation or penetration depth);
//! - [`contacts`]: the lift/approach contact rule (pairs allowed closer than the
//!   safety distance, never into penetration) and the pose's margin;
//! - [`checker`]: the clearance and the margin of one pose, with the closest pair named;
//! - [`gradient`]: d(distance)/d(theta) of a closest pair (the normal through the
//!   point Jacobian);
//! - `bounds`: the sweeps' bound groups (per link against the cell, per checked
//!   link pair): cumulative displacement bounds and the bounds between samples;
//! - [`sweep`]: the clearance along a trajectory, dense, with conservative
//!   advancement, or sparse (also skipping samples certain to violate the rule);
//! - [`convert`]: the nalgebra <-> glam adapters.
//!
//! Units: m, rad. Signed distance: positive the separation, negative minus the
//! penetration depth.

pub mod acm;
mod bounds;
pub mod checker;
pub mod contacts;
pub mod convert;
pub mod gradient;
pub mod model;
pub mod query;
pub mod robot;
pub mod shape;
pub mod stack;
pub mod sweep;

pub use acm::{AcmReason, AllowedCollisions};
pub use checker::{Checker, PairKind, PairWitness, PoseClearance};
pub use contacts::{ContactPair, ContactSet};
pub use gradient::PoseGradient;
pub use model::{Cell, CellSpec, Obstacle, ObstacleRole, Solid, SolidSpec};
pub use robot::{ChainJoint, RobotShapes};
pub use stack::{DEFAULT_GAP, PlaceContacts, StackBox, StackLayout, Support};
pub use sweep::{SampleClearance, TrajectoryClearance};

use crate::description::DescriptionError;
use thiserror::Error;

/// Errors of the cell, the robot's collision shapes and the allowed-collision matrix.
#[derive(Debug, Error)]
pub enum CellError {
    #[error(transparent)]
    Description(DescriptionError),
    #[error(
        "{file}: link '{link}', {element}: mesh '{mesh}' is not supported as collision geometry (boxes, cylinders, spheres and capsules are)"
    )]
    Mesh {
        file: String,
        link: String,
        element: String,
        mesh: String,
    },
    #[error(
        "{file}: joint '{joint}' is prismatic: the displacement bound covers revolute joints only"
    )]
    Prismatic { file: String, joint: String },
    #[error("{file}: key '{key}' ({element}): must be positive and finite, got {value}")]
    NonPositive {
        file: String,
        key: String,
        element: String,
        value: f64,
    },
    #[error("{file}: key '{key}' ({element}): must be at least 0 and finite, got {value}")]
    Negative {
        file: String,
        key: String,
        element: String,
        value: f64,
    },
    #[error("{file}: cannot read: {message}")]
    Read { file: String, message: String },
    #[error("{file}: not a valid allowed-collision file: {message}")]
    Parse { file: String, message: String },
    #[error("{file}: key '{key}': link '{link}' is not a link of {urdf}")]
    AcmUnknownLink {
        file: String,
        key: String,
        link: String,
        urdf: String,
    },
    #[error("{file}: key '{key}': the pair {pair} is listed twice")]
    AcmDuplicate {
        file: String,
        key: String,
        pair: String,
    },
    #[error("trajectory samples: {what}")]
    Trajectory { what: String },
}

impl CellError {
    fn size(file: &str, key: &str, element: &str, value: f64) -> Self {
        CellError::NonPositive {
            file: file.to_string(),
            key: key.to_string(),
            element: element.to_string(),
            value,
        }
    }
}
