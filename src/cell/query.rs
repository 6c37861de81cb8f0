//! The signed distance between two posed shapes, with the closest points: positive, the
//! separation from parry3d's `closest_points`; zero or negative, the penetration depth from `contact`, since
//! `distance` is 0 for both touching and overlapping shapes.
//!
//! The normal `n` (unit, world) points from the second shape towards the first: the
//! direction in which a translation of the first shape increases the signed distance
//! (`d(distance) = n . dx1`). Separation: `(p1 - p2) / |p1 - p2|`; penetration: minus
//! parry's `contact` normal1 (which points from the first shape into the second), i.e.
//! its normal2. A shallow penetration (touching, depth below [`SHALLOW`]) takes its
//! normal from the closest points of the first shape shrunk by [`SHRINK`] (a box, ball,
//! cylinder or capsule) and the second: parry's EPA normal of a box resting on a box was
//! seen pointing 73 deg off the face normal (tests/cell_contacts.rs, the pick).

use super::convert::to_array;
use parry3d_f64::bounding_volume::Aabb;
use parry3d_f64::glamx::DVec3;
use parry3d_f64::math::Pose;
use parry3d_f64::query::{self, ClosestPoints};
use parry3d_f64::shape::{Ball, Capsule, Cuboid, Cylinder, HalfSpace, Shape};

/// A signed distance with its witness points (world, m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Proximity {
    /// Separation (> 0) or minus the penetration depth (<= 0), m.
    pub distance: f64,
    /// Closest (or deepest) point on the first shape.
    pub point1: [f64; 3],
    /// Closest (or deepest) point on the second shape.
    pub point2: [f64; 3],
    /// Unit normal from the second shape towards the first (see the module doc); zero
    /// when undefined (shapes touching within round-off with no contact reported).
    pub normal: [f64; 3],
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
    signed_distance_or_bound(pos1, s1, pos2, s2, max_dist).ok()
}

/// The same, or (`Err`) a lower bound on the signed distance when it is not computed:
/// `max(max_dist, 0)` for shapes farther apart than that, minus infinity for a pair
/// parry3d does not support.
pub fn signed_distance_or_bound(
    pos1: &Pose,
    s1: &dyn Shape,
    pos2: &Pose,
    s2: &dyn Shape,
    max_dist: f64,
) -> Result<Proximity, f64> {
    // parry3d requires a margin >= 0 (a negative `max_dist`, below a penetration
    // already found, still needs the penetration depth of an overlapping pair)
    let margin = max_dist.max(0.0);
    match query::closest_points(pos1, s1, pos2, s2, margin).map_err(|_| f64::NEG_INFINITY)? {
        ClosestPoints::Disjoint => Err(margin),
        ClosestPoints::WithinMargin(p1, p2) => {
            let d = (p1 - p2).length();
            if d < 1e-12 {
                // touching: the direction of p1 - p2 is lost in round-off
                return Ok(penetration(pos1, s1, pos2, s2));
            }
            Ok(Proximity {
                distance: d,
                point1: to_array(p1),
                point2: to_array(p2),
                normal: to_array((p1 - p2) / d),
                part2: 0,
            })
        }
        ClosestPoints::Intersecting => Ok(penetration(pos1, s1, pos2, s2)),
    }
}

/// Overlapping (or touching) shapes: minus the penetration depth, from `contact`.
///
/// With a half-space second, parry3d-f64 0.31's `contact(shape, half-space)` measures
/// the depth from the shape's far side (a 0.2 m box resting on the floor came out
/// 0.2 m deep; `contact(half-space, shape)` gives 0): the pair is then queried with
/// the half-space first and the points swapped back (tests/cell.rs,
/// `box_on_the_floor_touches_and_penetrates_by_its_overlap`).
fn penetration(pos1: &Pose, s1: &dyn Shape, pos2: &Pose, s2: &dyn Shape) -> Proximity {
    if s2.as_shape::<HalfSpace>().is_some() && s1.as_shape::<HalfSpace>().is_none() {
        let p = penetration(pos2, s2, pos1, s1);
        return Proximity {
            point1: p.point2,
            point2: p.point1,
            normal: p.normal.map(|x| -x),
            ..p
        };
    }
    match query::contact(pos1, s1, pos2, s2, 1e-9) {
        Ok(Some(c)) => Proximity {
            distance: c.dist.min(0.0),
            point1: to_array(c.point1),
            point2: to_array(c.point2),
            normal: if c.dist > -SHALLOW {
                shrunk_normal(pos1, s1, pos2, s2).unwrap_or(to_array(c.normal2))
            } else {
                to_array(c.normal2)
            },
            part2: 0,
        },
        // touching within round-off: no contact reported at all
        _ => Proximity {
            distance: 0.0,
            point1: to_array(pos1.translation),
            point2: to_array(pos1.translation),
            normal: [0.0; 3],
            part2: 0,
        },
    }
}

/// Penetration depth (m) below which the normal comes from [`shrunk_normal`].
pub const SHALLOW: f64 = 1e-6;
/// How much the first shape is shrunk for it, m (more than [`SHALLOW`]).
pub const SHRINK: f64 = 2e-6;

/// The normal of a touching pair: `(p1 - p2) / |p1 - p2|` of the closest points of the
/// first shape shrunk by [`SHRINK`] (every size less it) and the second. None for
/// another kind of shape, or when the shrunk pair still overlaps.
fn shrunk_normal(pos1: &Pose, s1: &dyn Shape, pos2: &Pose, s2: &dyn Shape) -> Option<[f64; 3]> {
    let d = SHRINK;
    let small: Box<dyn Shape> = if let Some(c) = s1.as_cuboid() {
        Box::new(Cuboid::new(c.half_extents - DVec3::splat(d)))
    } else if let Some(b) = s1.as_ball() {
        Box::new(Ball::new(b.radius - d))
    } else if let Some(c) = s1.as_cylinder() {
        Box::new(Cylinder::new(c.half_height - d, c.radius - d))
    } else if let Some(c) = s1.as_capsule() {
        Box::new(Capsule::new(c.segment.a, c.segment.b, c.radius - d))
    } else {
        return None;
    };
    match query::closest_points(pos1, small.as_ref(), pos2, s2, 10.0 * d).ok()? {
        ClosestPoints::WithinMargin(p1, p2) if (p1 - p2).length() > 1e-9 => {
            Some(to_array((p1 - p2).normalize()))
        }
        _ => None,
    }
}

/// A lower bound on the signed distance between two shapes from their axis-aligned
/// boxes, m: the boxes' separation when they are apart; when they overlap, minus the
/// smallest overlap along an axis. (Moving one shape by that overlap along that axis
/// separates the boxes and so the shapes; the penetration depth, the shortest such
/// translation, is no larger.) A bound of 0 for overlapping boxes would not be one: a
/// touching pair found first (distance 0) would hide a penetrating pair.
pub fn aabb_distance(a: &Aabb, b: &Aabb) -> f64 {
    let gap = (a.mins - b.maxs).max(b.mins - a.maxs);
    if gap.x < 0.0 && gap.y < 0.0 && gap.z < 0.0 {
        return gap.max_element();
    }
    gap.max(parry3d_f64::glamx::DVec3::ZERO).length()
}
