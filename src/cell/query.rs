//! The signed distance between two posed shapes, with the closest points: positive, the
//! separation from parry3d's `closest_points`; zero or negative, the penetration depth from `contact`, since
//! `distance` is 0 for both touching and overlapping shapes.

use super::convert::to_array;
use parry3d_f64::bounding_volume::Aabb;
use parry3d_f64::math::Pose;
use parry3d_f64::query::{self, ClosestPoints};
use parry3d_f64::shape::Shape;

/// A signed distance with its witness points (world, m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Proximity {
    /// Separation (> 0) or minus the penetration depth (<= 0), m.
    pub distance: f64,
    /// Closest (or deepest) point on the first shape.
    pub point1: [f64; 3],
    /// Closest (or deepest) point on the second shape.
    pub point2: [f64; 3],
    /// Part of the second obstacle when it is a compound (its index), else 0.
    pub part2: u32,
}

/// Signed distance between `s1` at `pos1` and `s2` at `pos2`, or None when the shapes
/// are farther apart than `max_dist`. Both shapes must be convex primitives or
/// half-spaces (robot links, obstacles).
pub fn signed_distance(
    pos1: &Pose,
    s1: &dyn Shape,
    pos2: &Pose,
    s2: &dyn Shape,
    max_dist: f64,
) -> Option<Proximity> {
    match query::closest_points(pos1, s1, pos2, s2, max_dist).ok()? {
        ClosestPoints::Disjoint => None,
        ClosestPoints::WithinMargin(p1, p2) => Some(Proximity {
            distance: (p1 - p2).length(),
            point1: to_array(p1),
            point2: to_array(p2),
            part2: 0,
        }),
        ClosestPoints::Intersecting => Some(penetration(pos1, s1, pos2, s2)),
    }
}

/// Overlapping (or touching) shapes: minus the penetration depth, from `contact`.
fn penetration(pos1: &Pose, s1: &dyn Shape, pos2: &Pose, s2: &dyn Shape) -> Proximity {
    match query::contact(pos1, s1, pos2, s2, 1e-9) {
        Ok(Some(c)) => Proximity {
            distance: c.dist.min(0.0),
            point1: to_array(c.point1),
            point2: to_array(c.point2),
            part2: 0,
        },
        // touching within round-off: no contact reported at all
        _ => Proximity {
            distance: 0.0,
            point1: to_array(pos1.translation),
            point2: to_array(pos1.translation),
            part2: 0,
        },
    }
}

/// Distance between two axis-aligned boxes (0 when they overlap), m: a lower bound on
/// the distance between the shapes they bound.
pub fn aabb_distance(a: &Aabb, b: &Aabb) -> f64 {
    let gap = (a.mins - b.maxs)
        .max(b.mins - a.maxs)
        .max(parry3d_f64::glamx::DVec3::ZERO);
    gap.length()
}
