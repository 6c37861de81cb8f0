//! The lift/approach contact rule (issue 11, "At the pick and the place"): which
//! (robot link, obstacle) pairs may come closer than the safety distance at a sample.
//!
//! The carried box is held by the gripper: the allowed pairs are those of every robot
//! link rigidly attached to the payload (fixed joints only: the payload and the
//! palletizer's flange, whose 0.36 m plate overhangs the 0.35 m box by 5 mm a side, so
//! at a place beside other boxes it lies on their top edges, at distance 0).
//!
//! The rule (stated): a pair named in the sample's [`ContactSet`] may come closer than
//! the safety distance but may not penetrate (deeper than
//! [`CONTACT_TOLERANCE`]): its required distance is
//! `-CONTACT_TOLERANCE`. Every other pair, robot-cell and link-link, keeps the safety
//! distance `s`: its required distance is `s`. A pose's *margin* is the minimum over
//! the checked pairs of `distance - required`; the rule holds where the margin is at
//! least 0. The caller gives the set per sample; for a palletizing move:
//! - in the lift, the carried box against its support at the pick ([`ContactSet::pick`]:
//!   the conveyor solid, when the cell has one);
//! - in the approach, the carried box against its support at the place (the box below,
//!   else the pallet, else the floor), its neighbours in the layer, and the other boxes
//!   as close as those (within the gap along every axis: diagonal, and the support's
//!   neighbours; [`ContactSet::place`], from [`StackLayout::place_contacts`]);
//! - in the transfer, nothing ([`ContactSet::none`]).
//!
//! With an empty set the margin is `distance - s`, so "margin below 0" is "below the
//! safety distance", as before the rule.

/// Penetration (m) below which shapes count as touching, not colliding: a box resting
/// on its support is at distance 0 up to round-off.
pub const CONTACT_TOLERANCE: f64 = 1e-6;

use super::model::{Cell, ObstacleRole};
use super::robot::RobotShapes;
use super::stack::{StackLayout, Support};
use crate::description::JointKind;

/// One allowed pair: robot link `link` (index into `RobotShapes::links`) against
/// obstacle `obstacle` (index into `Cell::obstacles`), or only its part `part` (a box of
/// the stack compound) when given.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ContactPair {
    pub link: usize,
    pub obstacle: usize,
    pub part: Option<u32>,
}

/// The pairs allowed to come closer than the safety distance (but not to penetrate)
/// at a sample.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ContactSet {
    pub pairs: Vec<ContactPair>,
}

impl ContactSet {
    /// No allowed contact: every pair keeps the safety distance.
    pub fn none() -> Self {
        ContactSet::default()
    }

    /// Whether robot link `link` against obstacle `obstacle`, part `part`, is allowed.
    pub fn allows(&self, link: usize, obstacle: usize, part: u32) -> bool {
        self.pairs
            .iter()
            .any(|p| p.link == link && p.obstacle == obstacle && p.part.is_none_or(|q| q == part))
    }

    /// Whether robot link `link` is allowed against some part of obstacle `obstacle`.
    pub fn touches(&self, link: usize, obstacle: usize) -> bool {
        (self.pairs.iter()).any(|p| p.link == link && p.obstacle == obstacle)
    }

    /// At the pick: the carried box and its gripper ([`carried_links`]) against the
    /// conveyor solid;
    /// empty when the cell has no conveyor.
    pub fn pick(robot: &RobotShapes, cell: &Cell) -> Self {
        let mut pairs = Vec::new();
        for (o, ob) in cell.obstacles.iter().enumerate() {
            if ob.role == ObstacleRole::Conveyor {
                pairs.extend(payload_links(robot).map(|link| ContactPair {
                    link,
                    obstacle: o,
                    part: None,
                }));
            }
        }
        ContactSet { pairs }
    }

    /// At the place of box `n` (0-based, in placing order) of `layout`, in a `cell`
    /// built with boxes `0..n` present: the carried box and its gripper against its
    /// support, its
    /// neighbours and the boxes around ([`StackLayout::place_contacts`]). A support or a
    /// neighbour the cell does not have (no pallet, no floor, a box not built) adds no
    /// pair.
    pub fn place(robot: &RobotShapes, cell: &Cell, layout: &StackLayout, n: usize) -> Self {
        let pc = layout.place_contacts(n);
        let find = |role: ObstacleRole| cell.obstacles.iter().position(|o| o.role == role);
        let stack = find(ObstacleRole::Stack);
        let built = |m: usize| {
            stack
                .filter(|&o| m < cell.obstacles[o].parts.len())
                .map(|o| (o, Some(m as u32)))
        };
        let mut targets: Vec<(usize, Option<u32>)> = Vec::new();
        match pc.support {
            Support::Box(m) => targets.extend(built(m)),
            Support::Ground => {
                let ground = find(ObstacleRole::Pallet).or(find(ObstacleRole::Floor));
                targets.extend(ground.map(|o| (o, None)));
            }
        }
        let boxes = pc.neighbours.iter().chain(&pc.around);
        targets.extend(boxes.filter_map(|&m| built(m)));
        let mut pairs = Vec::new();
        for link in payload_links(robot) {
            for &(obstacle, part) in &targets {
                pairs.push(ContactPair {
                    link,
                    obstacle,
                    part,
                });
            }
        }
        ContactSet { pairs }
    }

    /// Just after the place of box `n` (0-based, in placing order), the gripper
    /// released, in a `cell` built with boxes `0..=n` present: the gripper (and the
    /// payload link, when carried) against box `n` it rests on, and against what
    /// [`Self::place`] allows around that place.
    pub fn placed(robot: &RobotShapes, cell: &Cell, layout: &StackLayout, n: usize) -> Self {
        let mut set = Self::place(robot, cell, layout, n);
        let stack = cell
            .obstacles
            .iter()
            .position(|o| o.role == ObstacleRole::Stack);
        if let Some(o) = stack.filter(|&o| n < cell.obstacles[o].parts.len()) {
            set.pairs
                .extend(payload_links(robot).map(|link| ContactPair {
                    link,
                    obstacle: o,
                    part: Some(n as u32),
                }));
        }
        set
    }
}

/// The robot links (indices into `links`) rigidly attached to a payload link: the
/// payload and the gripper holding it (see the module doc).
pub fn carried_links(robot: &RobotShapes) -> Vec<usize> {
    let desc = &robot.desc;
    // the first link up the tree reached through fixed joints only
    let rigid_root = |mut l: usize| {
        while let Some(k) = desc.links[l].parent_joint {
            if desc.joints[k].kind != JointKind::Fixed {
                break;
            }
            l = desc.joints[k].parent;
        }
        l
    };
    let roots: Vec<usize> = (robot.links.iter())
        .filter(|l| l.payload)
        .map(|l| rigid_root(l.link))
        .collect();
    (robot.links.iter().enumerate())
        .filter(|(_, l)| roots.contains(&rigid_root(l.link)))
        .map(|(i, _)| i)
        .collect()
}

fn payload_links(robot: &RobotShapes) -> impl Iterator<Item = usize> {
    carried_links(robot).into_iter()
}
