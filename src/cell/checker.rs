//! The clearance of one robot pose: the signed distance between robot plus payload and
//! the cell, and between the link pairs the allowed-collision matrix does not allow,
//! with the closest pair and its points named. Broad phase: every candidate shape pair
//! gets the distance between world bounding boxes (a lower bound), pairs are queried in
//! ascending order of it and the rest skipped once it exceeds the best found. The
//! stack's boxes (one compound) take part one by one: parry3d-f64 0.31.1's compound
//! `distance` (BVH branch and bound) returned a box that is not the closest in some
//! poses (up to 3.7 cm too far, seen in tests/cell.rs's moves), so it is not used.

use super::acm::AllowedCollisions;
use super::model::Cell;
use super::query::{Proximity, aabb_distance, signed_distance};
use super::robot::RobotShapes;
use parry3d_f64::bounding_volume::Aabb;
use parry3d_f64::math::Pose;

/// What the closest pair is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PairKind {
    /// A robot link (or the payload) against an obstacle of the cell.
    Cell,
    /// Two robot links.
    SelfCollision,
}

/// The closest pair of a pose.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseClearance {
    /// Signed distance (m): the smaller of `cell` and `self_collision`.
    pub distance: f64,
    /// Smallest signed distance robot-cell, m (infinite when nothing is checked).
    pub cell: f64,
    /// Smallest signed distance between checked link pairs, m (infinite likewise).
    pub self_collision: f64,
    pub kind: PairKind,
    /// The robot link of the closest pair.
    pub body1: String,
    /// The obstacle (with the stack box) or the other link.
    pub body2: String,
    /// Closest (or deepest) points on `body1` and `body2`, world, m.
    pub point1: [f64; 3],
    pub point2: [f64; 3],
}

/// Robot, allowed-collision matrix and cell, ready for queries.
#[derive(Debug, Clone)]
pub struct Checker {
    pub robot: RobotShapes,
    pub cell: Cell,
    /// Robot link index pairs checked against each other.
    pub self_pairs: Vec<(usize, usize)>,
    /// Whether the payload is carried (its shapes are checked).
    pub carrying: bool,
    obstacle_aabbs: Vec<Aabb>,
    /// World boxes of each compound's parts (None for a simple obstacle).
    part_aabbs: Vec<Option<Vec<Aabb>>>,
    /// `checked[a * n + b]`: links a and b are checked against each other.
    checked: Vec<bool>,
}

/// A closest pair found so far (shape-level).
#[derive(Clone, Copy)]
struct Best {
    prox: Proximity,
    a: usize,
    b: usize,
}

impl Checker {
    pub fn new(robot: RobotShapes, acm: &AllowedCollisions, cell: Cell, carrying: bool) -> Self {
        let n = robot.links.len();
        let mut self_pairs = Vec::new();
        for a in 0..n {
            for b in a + 1..n {
                let (la, lb) = (&robot.links[a], &robot.links[b]);
                if !(la.fixed && lb.fixed) && !acm.allows(&la.name, &lb.name) {
                    self_pairs.push((a, b));
                }
            }
        }
        let obstacle_aabbs = cell
            .obstacles
            .iter()
            .map(|o| o.shape.compute_aabb(&o.pose))
            .collect();
        let part_aabbs = (cell.obstacles.iter())
            .map(|o| {
                o.compound().map(|c| {
                    (c.shapes().iter())
                        .map(|(pp, ps)| ps.compute_aabb(&(o.pose * pp)))
                        .collect()
                })
            })
            .collect();
        let mut checked = vec![false; n * n];
        for &(a, b) in &self_pairs {
            checked[a * n + b] = true;
            checked[b * n + a] = true;
        }
        Checker {
            robot,
            cell,
            self_pairs,
            carrying,
            obstacle_aabbs,
            part_aabbs,
            checked,
        }
    }

    /// Whether robot link `l` takes part (the payload only when carried).
    fn active(&self, l: usize) -> bool {
        self.carrying || !self.robot.links[l].payload
    }

    /// Clearance at active coordinates `theta`.
    pub fn clearance(&self, theta: &[f64]) -> PoseClearance {
        let poses = self.robot.link_poses(theta);
        // world pose and box of every shape: (link, shape) -> index
        let mut shapes: Vec<(usize, usize, Pose, Aabb)> = Vec::new();
        for (l, link) in self.robot.links.iter().enumerate() {
            if !self.active(l) {
                continue;
            }
            for (s, sh) in link.shapes.iter().enumerate() {
                let p = poses[l] * sh.pose;
                shapes.push((l, s, p, sh.shape.compute_aabb(&p)));
            }
        }
        let cell = self.cell_pass(&shapes);
        let selfc = self.self_pass(&shapes);
        self.report(&shapes, cell, selfc)
    }

    // robot shapes against obstacles: the closest (shape index, obstacle), the part of
    // a compound in the proximity. Candidates in ascending order of the distance to the
    // obstacle's bounding box; a compound's parts (each on its own) likewise.
    fn cell_pass(&self, shapes: &[(usize, usize, Pose, Aabb)]) -> Option<Best> {
        let mut cand = Vec::new();
        for (o, ob) in self.cell.obstacles.iter().enumerate() {
            for (i, (l, _, _, bb)) in shapes.iter().enumerate() {
                if !(ob.supports_fixed_links && self.robot.links[*l].fixed) {
                    cand.push((aabb_distance(bb, &self.obstacle_aabbs[o]), i, o));
                }
            }
        }
        cand.sort_by(|x, y| x.0.total_cmp(&y.0));
        let mut best: Option<Best> = None;
        let mut parts: Vec<(f64, usize)> = Vec::new();
        for (lower, i, o) in cand {
            let cur = best.map_or(f64::MAX, |b| b.prox.distance);
            if lower > cur {
                break;
            }
            let (l, s, pose, bb) = &shapes[i];
            let sh = self.robot.links[*l].shapes[*s].shape.as_ref();
            let ob = &self.cell.obstacles[o];
            let (Some(c), Some(boxes)) = (ob.compound(), &self.part_aabbs[o]) else {
                let prox = signed_distance(pose, sh, &ob.pose, ob.shape.as_ref(), cur);
                if let Some(p) = prox.filter(|p| p.distance < cur) {
                    best = Some(Best {
                        prox: p,
                        a: i,
                        b: o,
                    });
                }
                continue;
            };
            parts.clear();
            parts.extend(
                (boxes.iter().enumerate())
                    .map(|(p, pb)| (aabb_distance(bb, pb), p))
                    .filter(|(d, _)| *d <= cur),
            );
            parts.sort_by(|x, y| x.0.total_cmp(&y.0));
            for &(plower, p) in &parts {
                let cur = best.map_or(f64::MAX, |b| b.prox.distance);
                if plower > cur {
                    break;
                }
                let (pp, ps) = &c.shapes()[p];
                let prox = signed_distance(pose, sh, &(ob.pose * pp), ps.as_ref(), cur);
                if let Some(q) = prox.filter(|q| q.distance < cur) {
                    let prox = Proximity {
                        part2: p as u32,
                        ..q
                    };
                    best = Some(Best { prox, a: i, b: o });
                }
            }
        }
        best
    }

    // checked link pairs: the closest (shape index, shape index)
    fn self_pass(&self, shapes: &[(usize, usize, Pose, Aabb)]) -> Option<Best> {
        let mut cand = Vec::new();
        for (i, (la, ..)) in shapes.iter().enumerate() {
            for (j, (lb, ..)) in shapes.iter().enumerate().skip(i + 1) {
                if self.checked[la * self.robot.links.len() + lb] {
                    cand.push((aabb_distance(&shapes[i].3, &shapes[j].3), i, j));
                }
            }
        }
        cand.sort_by(|x, y| x.0.total_cmp(&y.0));
        let mut best: Option<Best> = None;
        for (lower, i, j) in cand {
            let cur = best.map_or(f64::MAX, |b| b.prox.distance);
            if lower > cur {
                break;
            }
            let (la, sa, pa, _) = &shapes[i];
            let (lb, sb, pb, _) = &shapes[j];
            let a = self.robot.links[*la].shapes[*sa].shape.as_ref();
            let b = self.robot.links[*lb].shapes[*sb].shape.as_ref();
            if let Some(p) = signed_distance(pa, a, pb, b, cur).filter(|p| p.distance < cur) {
                best = Some(Best {
                    prox: p,
                    a: i,
                    b: j,
                });
            }
        }
        best
    }

    fn report(
        &self,
        shapes: &[(usize, usize, Pose, Aabb)],
        cell: Option<Best>,
        selfc: Option<Best>,
    ) -> PoseClearance {
        let dc = cell.map_or(f64::INFINITY, |b| b.prox.distance);
        let ds = selfc.map_or(f64::INFINITY, |b| b.prox.distance);
        let link = |i: usize| self.robot.links[shapes[i].0].name.clone();
        let (kind, best, body2) = match (cell, selfc) {
            (Some(c), _) if dc <= ds => (
                PairKind::Cell,
                Some(c),
                self.cell.obstacles[c.b].part_name(c.prox.part2),
            ),
            (_, Some(s)) => (PairKind::SelfCollision, Some(s), link(s.b)),
            _ => (PairKind::Cell, None, String::new()),
        };
        PoseClearance {
            distance: dc.min(ds),
            cell: dc,
            self_collision: ds,
            kind,
            body1: best.map_or(String::new(), |b| link(b.a)),
            body2,
            point1: best.map_or([0.0; 3], |b| b.prox.point1),
            point2: best.map_or([0.0; 3], |b| b.prox.point2),
        }
    }
}
