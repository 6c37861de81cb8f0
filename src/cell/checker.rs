//! The clearance of one robot pose: the signed distance between robot plus payload and
//! the cell, and between the link pairs the allowed-collision matrix does not allow,
//! with the closest pair and its points named. Broad phase: every candidate shape pair
//! gets the distance between world bounding boxes (a lower bound), pairs are queried in
//! ascending order of it and the rest skipped once it exceeds the best found. The
//! stack's boxes (one compound) take part one by one: parry3d-f64 0.31.1's compound
//! `distance` (BVH branch and bound) returned a box that is not the closest in some
//! poses (up to 3.7 cm too far, seen in tests/cell.rs's moves), so it is not used.
//!
//! With a [`ContactSet`] the same pass also finds the pose's margin, the minimum over
//! pairs of `distance - required` (the rule of [`super::contacts`]): a pair's bound
//! `lower - required` is at least `lower - s`, so the pass stops once `lower` exceeds
//! both the closest distance and the smallest margin plus `s`.

use super::acm::AllowedCollisions;
use super::contacts::{CONTACT_TOLERANCE, ContactSet};
use super::model::Cell;
use super::query::{Proximity, aabb_distance, signed_distance_or_bound};
use super::robot::RobotShapes;
use parry3d_f64::bounding_volume::Aabb;
use parry3d_f64::math::Pose;
use parry3d_f64::shape::Shape;

/// What the closest pair is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PairKind {
    /// A robot link (or the payload) against an obstacle of the cell.
    Cell,
    /// Two robot links.
    SelfCollision,
}

/// A pair of bodies with its signed distance, what the rule requires of it, and its
/// closest (or deepest) points.
#[derive(Debug, Clone, PartialEq)]
pub struct PairWitness {
    pub kind: PairKind,
    /// The robot link.
    pub body1: String,
    /// The obstacle (with the stack box) or the other link.
    pub body2: String,
    /// Signed distance, m.
    pub distance: f64,
    /// Required distance, m: the safety distance, or `-CONTACT_TOLERANCE` for an
    /// allowed contact ([`super::contacts`]).
    pub required: f64,
    /// Closest (or deepest) points on `body1` and `body2`, world, m.
    pub point1: [f64; 3],
    pub point2: [f64; 3],
    /// Unit normal from `body2` towards `body1`, world (zero when undefined).
    pub normal: [f64; 3],
}

/// The closest pair of a pose, and the pair of its margin.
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
    /// The margin (m): min over pairs of `distance - required`, the smaller of
    /// `cell_margin` and `self_margin`; the rule holds where it is at least 0.
    pub margin: f64,
    /// The same over the robot-cell pairs, and over the checked link pairs, m.
    pub cell_margin: f64,
    pub self_margin: f64,
    /// The pair of the margin (None when nothing is checked).
    pub margin_pair: Option<PairWitness>,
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
    /// `pair_index[a * n + b]`: the index in `self_pairs` of links a and b (both
    /// orders), `usize::MAX` when they are not checked against each other.
    pair_index: Vec<usize>,
}

/// A pair found (shape-level): shape index `a`, obstacle or shape index `b`, and the
/// pair's required distance.
#[derive(Debug, Clone, Copy)]
pub(super) struct Best {
    pub prox: Proximity,
    pub a: usize,
    pub b: usize,
    pub required: f64,
}

impl Best {
    fn margin(&self) -> f64 {
        self.prox.distance - self.required
    }
}

/// Every active robot shape posed: (robot link, shape in link, world pose, world box).
pub(super) type PosedShapes = Vec<(usize, usize, Pose, Aabb)>;

/// What one pose's passes found.
pub(super) struct Found {
    pub shapes: PosedShapes,
    /// Closest robot-cell pair, and the robot-cell pair of least margin.
    pub cell: Option<Best>,
    pub cell_margin: Option<Best>,
    /// Closest checked link pair (its margin pair too: every link pair requires `s`).
    pub selfc: Option<Best>,
    /// Lower bounds per bound group (for the sweeps).
    pub lower: GroupLower,
}

/// Lower bounds (m) from one pose's passes, per bound group of [`super::sweep`]: every
/// candidate pair of the group counts with its signed distance where it was computed,
/// else with the bound that let the pass skip it (its bounding boxes' distance, or the
/// query's cut-off). Infinite for a group with no pair checked.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct GroupLower {
    /// Per robot link (index into `RobotShapes::links`): its distance to the cell, and
    /// its margin against the cell (a skipped pair counts as requiring `s`, the most
    /// any pair requires).
    pub cell: Vec<f64>,
    pub cell_margin: Vec<f64>,
    /// Per checked link pair (index into `Checker::self_pairs`): its distance.
    pub pair: Vec<f64>,
}

impl GroupLower {
    fn cell(&mut self, l: usize, (d, m): (f64, f64)) {
        self.cell[l] = self.cell[l].min(d);
        self.cell_margin[l] = self.cell_margin[l].min(m);
    }
}

impl Found {
    /// The margin pair: (is a self pair, the pair).
    pub fn margin_pair(&self) -> Option<(bool, Best)> {
        let m = |b: &Option<Best>| b.map_or(f64::INFINITY, |b| b.margin());
        match (self.cell_margin, self.selfc) {
            (Some(c), _) if m(&self.cell_margin) <= m(&self.selfc) => Some((false, c)),
            (_, Some(s)) => Some((true, s)),
            _ => None,
        }
    }

    /// The closest pair: (is a self pair, the pair).
    pub fn closest_pair(&self) -> Option<(bool, Best)> {
        let d = |b: &Option<Best>| b.map_or(f64::INFINITY, |b| b.prox.distance);
        match (self.cell, self.selfc) {
            (Some(c), _) if d(&self.cell) <= d(&self.selfc) => Some((false, c)),
            (_, Some(s)) => Some((true, s)),
            _ => None,
        }
    }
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
        let mut pair_index = vec![usize::MAX; n * n];
        for (p, &(a, b)) in self_pairs.iter().enumerate() {
            pair_index[a * n + b] = p;
            pair_index[b * n + a] = p;
        }
        Checker {
            robot,
            cell,
            self_pairs,
            carrying,
            obstacle_aabbs,
            part_aabbs,
            pair_index,
        }
    }

    /// Whether robot link `l` takes part (the payload only when carried).
    fn active(&self, l: usize) -> bool {
        self.carrying || !self.robot.links[l].payload
    }

    /// Clearance at active coordinates `theta`, every pair keeping the safety distance
    /// (no allowed contact).
    pub fn clearance(&self, theta: &[f64]) -> PoseClearance {
        self.clearance_with(theta, &ContactSet::none())
    }

    /// Clearance and margin at active coordinates `theta` with the allowed contacts
    /// `contacts` ([`super::contacts`]).
    pub fn clearance_with(&self, theta: &[f64], contacts: &ContactSet) -> PoseClearance {
        let found = self.find(theta, contacts);
        self.report(&found)
    }

    /// Both passes at `theta`.
    pub(super) fn find(&self, theta: &[f64], contacts: &ContactSet) -> Found {
        let poses = self.robot.link_poses(theta);
        let mut shapes: PosedShapes = Vec::new();
        for (l, link) in self.robot.links.iter().enumerate() {
            if !self.active(l) {
                continue;
            }
            for (s, sh) in link.shapes.iter().enumerate() {
                let p = poses[l] * sh.pose;
                shapes.push((l, s, p, sh.shape.compute_aabb(&p)));
            }
        }
        let n = self.robot.links.len();
        let mut lower = GroupLower {
            cell: vec![f64::INFINITY; n],
            cell_margin: vec![f64::INFINITY; n],
            pair: vec![f64::INFINITY; self.self_pairs.len()],
        };
        let (cell, cell_margin) = self.cell_pass(&shapes, contacts, &mut lower);
        let selfc = self.self_pass(&shapes, &mut lower);
        Found {
            shapes,
            cell,
            cell_margin,
            selfc,
            lower,
        }
    }

    /// Required distance of robot link `l` against obstacle `o`, part `p`, m.
    fn required(&self, contacts: &ContactSet, l: usize, o: usize, p: u32) -> f64 {
        if contacts.allows(l, o, p) {
            -CONTACT_TOLERANCE
        } else {
            self.cell.safety_distance
        }
    }

    // robot shapes against obstacles: the closest pair and the pair of least margin,
    // each (shape index, obstacle) with the part of a compound in the proximity.
    // Candidates in ascending order of the distance to the obstacle's bounding box; a
    // compound's parts (each on its own) likewise.
    // Every candidate's bound goes into `lower` (see `GroupLower`).
    fn cell_pass(
        &self,
        shapes: &PosedShapes,
        contacts: &ContactSet,
        lower: &mut GroupLower,
    ) -> (Option<Best>, Option<Best>) {
        let s = self.cell.safety_distance;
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
        let mut least: Option<Best> = None;
        // (closest distance, least margin) so far
        let cur = |best: &Option<Best>, least: &Option<Best>| {
            (
                best.map_or(f64::MAX, |b| b.prox.distance),
                least.map_or(f64::MAX, |b| b.margin()),
            )
        };
        let mut parts: Vec<(f64, usize)> = Vec::new();
        for (ci, &(low, i, o)) in cand.iter().enumerate() {
            let (cd, cm) = cur(&best, &least);
            if low > cd && low - s > cm {
                // the rest are no closer than their boxes, sorted
                for &(low, i, _) in &cand[ci..] {
                    lower.cell(shapes[i].0, (low, low - s));
                }
                break;
            }
            let (l, sh_i, pose, bb) = &shapes[i];
            let sh = self.robot.links[*l].shapes[*sh_i].shape.as_ref();
            let ob = &self.cell.obstacles[o];
            let visit = |lower: f64,
                         part: u32,
                         pose2: &Pose,
                         s2: &dyn Shape,
                         best: &mut Option<Best>,
                         least: &mut Option<Best>| {
                let (cd, cm) = cur(best, least);
                let req = self.required(contacts, *l, o, part);
                if lower > cd && lower - req > cm {
                    return (lower, lower - req);
                }
                let q = match signed_distance_or_bound(pose, sh, pose2, s2, cd.max(cm + req)) {
                    Ok(q) => q,
                    Err(b) => return (b.max(lower), b.max(lower) - req),
                };
                let found = Best {
                    prox: Proximity { part2: part, ..q },
                    a: i,
                    b: o,
                    required: req,
                };
                if q.distance < cd {
                    *best = Some(found);
                }
                if q.distance - req < cm {
                    *least = Some(found);
                }
                (q.distance, q.distance - req)
            };
            let (Some(c), Some(boxes)) = (ob.compound(), &self.part_aabbs[o]) else {
                let b = visit(low, 0, &ob.pose, ob.shape.as_ref(), &mut best, &mut least);
                lower.cell(*l, b);
                continue;
            };
            let reach = cd.max(cm + s);
            parts.clear();
            let mut far = f64::INFINITY;
            for (p, pb) in boxes.iter().enumerate() {
                let d = aabb_distance(bb, pb);
                if d <= reach {
                    parts.push((d, p));
                } else {
                    far = far.min(d);
                }
            }
            lower.cell(*l, (far, far - s));
            parts.sort_by(|x, y| x.0.total_cmp(&y.0));
            for &(plower, p) in &parts {
                let (cd, cm) = cur(&best, &least);
                if plower > cd && plower - s > cm {
                    // the rest are no closer, sorted
                    lower.cell(*l, (plower, plower - s));
                    break;
                }
                let (pp, ps) = &c.shapes()[p];
                let b = visit(
                    plower,
                    p as u32,
                    &(ob.pose * pp),
                    ps.as_ref(),
                    &mut best,
                    &mut least,
                );
                lower.cell(*l, b);
            }
        }
        (best, least)
    }

    // checked link pairs: the closest (shape index, shape index)
    // (and every candidate's bound into `lower`, see `GroupLower`)
    fn self_pass(&self, shapes: &PosedShapes, lower: &mut GroupLower) -> Option<Best> {
        let n = self.robot.links.len();
        let mut cand = Vec::new();
        for (i, (la, ..)) in shapes.iter().enumerate() {
            for (j, (lb, ..)) in shapes.iter().enumerate().skip(i + 1) {
                let pair = self.pair_index[la * n + lb];
                if pair != usize::MAX {
                    cand.push((aabb_distance(&shapes[i].3, &shapes[j].3), i, j, pair));
                }
            }
        }
        cand.sort_by(|x, y| x.0.total_cmp(&y.0));
        let mut best: Option<Best> = None;
        for (ci, &(low, i, j, pair)) in cand.iter().enumerate() {
            let cur = best.map_or(f64::MAX, |b| b.prox.distance);
            if low > cur {
                // the rest are no closer than their boxes, sorted
                for &(low, .., pair) in &cand[ci..] {
                    lower.pair[pair] = lower.pair[pair].min(low);
                }
                break;
            }
            let (la, sa, pa, _) = &shapes[i];
            let (lb, sb, pb, _) = &shapes[j];
            let a = self.robot.links[*la].shapes[*sa].shape.as_ref();
            let b = self.robot.links[*lb].shapes[*sb].shape.as_ref();
            let d = match signed_distance_or_bound(pa, a, pb, b, cur) {
                Ok(p) if p.distance < cur => {
                    best = Some(Best {
                        prox: p,
                        a: i,
                        b: j,
                        required: self.cell.safety_distance,
                    });
                    p.distance
                }
                Ok(p) => p.distance,
                Err(bound) => bound.max(low),
            };
            lower.pair[pair] = lower.pair[pair].min(d);
        }
        best
    }

    /// The named pair of a shape-level pair.
    pub(super) fn witness(&self, f: &Found, self_pair: bool, b: &Best) -> PairWitness {
        let link = |i: usize| self.robot.links[f.shapes[i].0].name.clone();
        PairWitness {
            kind: if self_pair {
                PairKind::SelfCollision
            } else {
                PairKind::Cell
            },
            body1: link(b.a),
            body2: if self_pair {
                link(b.b)
            } else {
                self.cell.obstacles[b.b].part_name(b.prox.part2)
            },
            distance: b.prox.distance,
            required: b.required,
            point1: b.prox.point1,
            point2: b.prox.point2,
            normal: b.prox.normal,
        }
    }

    pub(super) fn report(&self, f: &Found) -> PoseClearance {
        let dist = |b: &Option<Best>| b.map_or(f64::INFINITY, |b| b.prox.distance);
        let marg = |b: &Option<Best>| b.map_or(f64::INFINITY, |b| b.margin());
        let closest = f.closest_pair().map(|(sp, b)| self.witness(f, sp, &b));
        let (cell_margin, self_margin) = (marg(&f.cell_margin), marg(&f.selfc));
        PoseClearance {
            distance: dist(&f.cell).min(dist(&f.selfc)),
            cell: dist(&f.cell),
            self_collision: dist(&f.selfc),
            kind: closest.as_ref().map_or(PairKind::Cell, |c| c.kind),
            body1: closest.as_ref().map_or(String::new(), |c| c.body1.clone()),
            body2: closest.as_ref().map_or(String::new(), |c| c.body2.clone()),
            point1: closest.as_ref().map_or([0.0; 3], |c| c.point1),
            point2: closest.as_ref().map_or([0.0; 3], |c| c.point2),
            margin: cell_margin.min(self_margin),
            cell_margin,
            self_margin,
            margin_pair: f.margin_pair().map(|(sp, b)| self.witness(f, sp, &b)),
        }
    }
}
