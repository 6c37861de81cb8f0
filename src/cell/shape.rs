//! URDF primitives as parry3d shapes. A URDF cylinder (and capsule) has its axis along
//! the element frame's z, parry's along y: the element pose is turned by +90 deg about
//! x to match. Sizes are checked where the URDF is read (`description::urdf`); a mesh
//! is refused here (the palletizer has none; convex-hull import is not done).

use super::CellError;
use super::convert::to_pose;
use crate::description::{Geometry, Shape};
use parry3d_f64::glamx::{DQuat, DVec3};
use parry3d_f64::math::Pose;
use parry3d_f64::shape::SharedShape;

/// A parry shape with its pose in the frame it is attached to.
#[derive(Clone)]
pub struct LocalShape {
    /// Attachment frame -> shape frame (parry's convention for the primitive).
    pub pose: Pose,
    pub shape: SharedShape,
    /// Largest distance of a point of the shape from the attachment frame's origin, m.
    pub reach: f64,
}

impl std::fmt::Debug for LocalShape {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LocalShape")
            .field("pose", &self.pose)
            .field("reach", &self.reach)
            .finish()
    }
}

impl LocalShape {
    /// A shape at `pose` in its attachment frame.
    pub fn new(pose: Pose, shape: SharedShape) -> Self {
        let sphere = shape.compute_local_bounding_sphere();
        let reach = pose.transform_point(sphere.center).length() + sphere.radius;
        LocalShape { pose, shape, reach }
    }

    /// A solid box of full `size` (m) centred at `pose`.
    pub fn cuboid(pose: Pose, size: [f64; 3]) -> Self {
        Self::new(
            pose,
            SharedShape::cuboid(size[0] / 2.0, size[1] / 2.0, size[2] / 2.0),
        )
    }

    /// A solid cylinder with its axis along the z of `pose` (URDF convention).
    pub fn cylinder_z(pose: Pose, radius: f64, length: f64) -> Self {
        Self::new(pose * z_to_y(), SharedShape::cylinder(length / 2.0, radius))
    }
}

/// Turns parry's y axis onto the URDF z axis.
fn z_to_y() -> Pose {
    Pose::from_rotation(DQuat::from_axis_angle(
        DVec3::X,
        std::f64::consts::FRAC_PI_2,
    ))
}

/// A URDF `<collision>` element of link `link` (index `k` in the link) as a parry shape.
pub fn from_urdf(link: &str, k: usize, s: &Shape, file: &str) -> Result<LocalShape, CellError> {
    let pose = to_pose(&s.origin);
    Ok(match &s.geometry {
        Geometry::Box { size } => LocalShape::cuboid(pose, *size),
        Geometry::Cylinder { radius, length } => LocalShape::cylinder_z(pose, *radius, *length),
        Geometry::Sphere { radius } => LocalShape::new(pose, SharedShape::ball(*radius)),
        Geometry::Capsule { radius, length } => LocalShape::new(
            pose * z_to_y(),
            SharedShape::capsule_y(length / 2.0, *radius),
        ),
        Geometry::Mesh { filename } => {
            return Err(CellError::Mesh {
                file: file.to_string(),
                link: link.to_string(),
                element: format!("<collision> {k}"),
                mesh: filename.clone(),
            });
        }
    })
}
