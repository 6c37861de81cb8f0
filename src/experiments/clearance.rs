//! What the experiments check on every played trajectory: its clearance against the
//! scenario's `[cell]` (dense, every output sample, on the planned joint angles) and
//! the joint limits (each active joint's URDF limits and the loop sidecar's combined
//! limits, e.g. the parallelogram's theta3 - theta2), on the planned angles and, via
//! [`add_measured`], on the prototype's measured link angles (every excursion outside
//! a limit is one [`LimitHit`], with the joint, the times and the values). Here the
//! limits are reported, not enforced (the prototype enforces the active joints' URDF
//! limits itself, with rapier joint limits, and reports its hits; the combined limits
//! only here). A trajectory whose clearance
//! falls below zero (a penetration deeper than `cell::sweep::CONTACT_TOLERANCE`)
//! collides: the run still completes and exits 1.
//!
//! The contact rule (`cell::contacts`): [`check_with`] takes the allowed contacts per
//! sample (the lift's support at the pick, the approach's support and neighbours at the
//! place, none in the transfer; the caller maps its segments to them); [`check`] allows
//! none, so every pair is held to the safety distance. `first_below_safety` is the
//! first sample that violates the rule, with the violating pair (the pair of least
//! `distance - required`) and its required distance. A violation that is not a
//! penetration is reported without changing the exit status.

use super::RunError;
use super::config::{CellSection, CellSolid, Robot};
use super::playback::TrajectoryClone;
use crate::cell::acm::default_acm_path;
use crate::cell::{
    AllowedCollisions, Cell, CellSpec, Checker, ContactSet, DEFAULT_GAP, PairKind, RobotShapes,
    Solid, SolidSpec, StackLayout,
};
use crate::recording::BoxSet;
use serde::Serialize;
use std::fmt::Write as _;

/// How a cell's solid is drawn in a recording.
pub type CellSolidView = BoxSet;

/// One event of a trajectory's clearance: when, how much, between what.
#[derive(Debug, Clone, Serialize)]
pub struct ClearanceEvent {
    pub time_s: f64,
    /// Signed distance, m (negative: penetration depth).
    pub clearance_m: f64,
    /// Robot link, and the obstacle (stack box) or the other link.
    pub pair: [String; 2],
    /// Closest (deepest) points on the two, world, m.
    pub points: [[f64; 3]; 2],
    /// What the contact rule requires of the pair, m (the safety distance, or minus the
    /// contact tolerance for an allowed contact); given for a rule violation.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub required_m: Option<f64>,
}

/// A played trajectory's clearance and limit checks.
#[derive(Debug, Clone, Serialize)]
pub struct TrajectoryChecks {
    pub trajectory: String,
    /// None without a `[cell]`.
    pub clearance: Option<ClearanceSummary>,
    pub limit_hits: Vec<LimitHit>,
    /// The same limits on the prototype's measured link angles (empty when not
    /// played, or when nothing is hit).
    pub measured_limit_hits: Vec<LimitHit>,
    /// Signed clearance per output sample, m (empty without a `[cell]`).
    #[serde(skip)]
    pub per_sample: Vec<f64>,
    /// Margin per output sample (contact rule, `cell::contacts`), m (empty likewise).
    #[serde(skip)]
    pub margins: Vec<f64>,
    /// Closest points per output sample (robot, other), m.
    #[serde(skip)]
    pub points: Vec<[[f64; 3]; 2]>,
}

/// The clearance part of [`TrajectoryChecks`].
#[derive(Debug, Clone, Serialize)]
pub struct ClearanceSummary {
    pub safety_distance_m: f64,
    pub min_clearance_m: f64,
    pub min_clearance_pair: [String; 2],
    pub min_clearance_time_s: f64,
    pub minimum: ClearanceEvent,
    pub first_below_safety: Option<ClearanceEvent>,
    pub first_collision: Option<ClearanceEvent>,
    pub collides: bool,
}

/// One excursion of a trajectory outside a joint (or combined) limit: from the first
/// sample outside to the last before it comes back (or the end).
#[derive(Debug, Clone, Serialize)]
pub struct LimitHit {
    /// The joint, or the combined limit's name.
    pub limit: String,
    pub first_time_s: f64,
    pub last_time_s: f64,
    /// The value at the first sample, the one furthest outside, and the limits, rad.
    pub value: f64,
    pub worst_value: f64,
    pub lower: f64,
    pub upper: f64,
    /// Samples of this excursion.
    pub samples_outside: usize,
}

impl TrajectoryChecks {
    pub fn collides(&self) -> bool {
        self.clearance.as_ref().is_some_and(|c| c.collides)
    }
}

/// The cell of a `[cell]` section, with the robot's shapes and the allowed-collision
/// matrix next to the URDF; None without a section.
pub fn checker(section: Option<&CellSection>, robot: &Robot) -> Result<Option<Checker>, RunError> {
    let Some(c) = section else { return Ok(None) };
    let load = |e: crate::cell::CellError| RunError::Load(e.to_string());
    let spec = spec(c);
    let placed = c
        .stack
        .as_ref()
        .and_then(|s| s.placed.as_ref().map(|p| *p.get_ref() as usize))
        .unwrap_or(usize::MAX);
    let cell: Cell = spec.build(placed).map_err(load)?;
    let (shapes, acm) = robot_parts(robot)?;
    Ok(Some(Checker::new(shapes, &acm, cell, true)))
}

/// The cell a return move (place -> pick, empty gripper) runs in: the `[cell]` of
/// `section` with the task's box placed (one box more than `[cell.stack] placed`), the
/// payload link not checked (nothing is carried), and the contacts allowed at the
/// return's start: the gripper on the box it has just placed and against what the
/// task's approach allows around it (`ContactSet::placed`; none without a stack or
/// with every box already present before the task). None without a section.
pub fn return_checker(
    section: Option<&CellSection>,
    robot: &Robot,
) -> Result<Option<(Checker, ContactSet)>, RunError> {
    let Some(c) = section else { return Ok(None) };
    let load = |e: crate::cell::CellError| RunError::Load(e.to_string());
    let spec = spec(c);
    let placed = c
        .stack
        .as_ref()
        .and_then(|s| s.placed.as_ref().map(|p| *p.get_ref() as usize));
    let layout = spec.stack.clone();
    let n = match (&layout, placed) {
        (Some(l), Some(p)) if p < l.len() => Some(p),
        _ => None,
    };
    let cell: Cell = spec.build(n.map_or(usize::MAX, |n| n + 1)).map_err(load)?;
    let (shapes, acm) = robot_parts(robot)?;
    let checker = Checker::new(shapes, &acm, cell, false);
    let start = match (&layout, n) {
        (Some(l), Some(n)) => ContactSet::placed(&checker.robot, &checker.cell, l, n),
        _ => ContactSet::none(),
    };
    Ok(Some((checker, start)))
}

/// The allowed contacts of a palletizing task in the `[cell]` of `c` (the rule of
/// `cell::contacts`): in the lift, the carried box on the conveyor; in the approach, on
/// its support beside the boxes around its place, the box being placed the one after
/// `[cell.stack] placed` (none without a stack: the floor or pallet only).
pub fn task_contacts(c: &CellSection, checker: &Checker) -> (ContactSet, ContactSet) {
    let lift = ContactSet::pick(&checker.robot, &checker.cell);
    let sp = spec(c);
    let approach = match &sp.stack {
        Some(layout) => {
            let placed = c
                .stack
                .as_ref()
                .and_then(|s| s.placed.as_ref().map(|p| *p.get_ref() as usize))
                .unwrap_or(layout.len());
            // with every box present the carried one has no place in the stack
            if placed < layout.len() {
                ContactSet::place(&checker.robot, &checker.cell, layout, placed)
            } else {
                ContactSet::none()
            }
        }
        None => {
            // no stack: the carried box may rest on the ground
            let none = StackLayout {
                box_size: [1.0, 1.0, 1.0],
                counts: [1, 1, 1],
                center: [0.0, 0.0, 0.5],
                gap: 0.0,
            };
            ContactSet::place(&checker.robot, &checker.cell, &none, 0)
        }
    };
    (lift, approach)
}

/// The robot's collision shapes (payload attached) and the allowed-collision matrix
/// next to its URDF.
pub fn robot_parts(robot: &Robot) -> Result<(RobotShapes, AllowedCollisions), RunError> {
    let load = |e: crate::cell::CellError| RunError::Load(e.to_string());
    let acm = AllowedCollisions::from_file(&default_acm_path(&robot.urdf_path), &robot.desc)
        .map_err(load)?;
    let shapes = RobotShapes::new(&robot.desc, Some(&robot.payload_link)).map_err(load)?;
    Ok((shapes, acm))
}

/// The checked cell description of a `[cell]` section (`[cell.stack]` with its gap,
/// default [`DEFAULT_GAP`]).
pub fn spec(c: &CellSection) -> CellSpec {
    let floor = match c.floor.as_ref().map(|f| f.get_ref()) {
        None => Some(0.0),
        Some(toml::Value::Float(x)) => Some(*x),
        Some(toml::Value::Integer(x)) => Some(*x as f64),
        Some(_) => None,
    };
    let solid = |name: String, s: &CellSolid| SolidSpec {
        name: s.name.clone().unwrap_or(name),
        solid: match (&s.size, &s.radius, &s.length) {
            (Some(size), ..) => {
                let v = size.get_ref();
                Solid::Box {
                    size: [v[0], v[1], v[2]],
                }
            }
            (None, r, l) => Solid::Cylinder {
                radius: r.as_ref().map_or(0.0, |r| *r.get_ref()),
                length: l.as_ref().map_or(0.0, |l| *l.get_ref()),
            },
        },
        center: {
            let v = s.center.get_ref();
            [v[0], v[1], v[2]]
        },
        yaw: s.yaw.as_ref().map_or(0.0, |y| *y.get_ref()),
    };
    let v3 = |v: &[f64]| [v[0], v[1], v[2]];
    CellSpec {
        file: "[cell]".into(),
        floor,
        pallet: c.pallet.as_ref().map(|p| solid("pallet".into(), p)),
        conveyor: c.conveyor.as_ref().map(|p| solid("conveyor".into(), p)),
        obstacles: (c.obstacle.iter().enumerate())
            .map(|(k, o)| solid(format!("obstacle {k}"), o))
            .collect(),
        stack: c.stack.as_ref().map(|s| StackLayout {
            box_size: v3(s.box_size.get_ref()),
            counts: {
                let n = s.counts.get_ref();
                [n[0] as usize, n[1] as usize, n[2] as usize]
            },
            center: v3(s.center.get_ref()),
            gap: s.gap.as_ref().map_or(DEFAULT_GAP, |g| *g.get_ref()),
        }),
        safety_distance: *c.safety_distance.get_ref(),
    }
}

/// Check trajectory `name` sampled at `t` (planned angles `q`): its clearance when a
/// cell is given, every pair held to the safety distance, its limits always. An
/// obstacle that overlaps the robot at the first sample is bad input.
pub fn check(
    name: &str,
    checker: Option<&Checker>,
    robot: &Robot,
    t: &[f64],
    q: &[Vec<f64>],
) -> Result<TrajectoryChecks, RunError> {
    let none = ContactSet::none();
    check_with(name, checker, robot, t, q, &vec![&none; t.len()])
}

/// [`check`] with the allowed contacts of each sample, `contacts[k]` for `t[k]`
/// (the contact rule of `cell::contacts`).
pub fn check_with(
    name: &str,
    checker: Option<&Checker>,
    robot: &Robot,
    t: &[f64],
    q: &[Vec<f64>],
    contacts: &[&ContactSet],
) -> Result<TrajectoryChecks, RunError> {
    let limit_hits = limit_hits(robot, t, q);
    let Some(ch) = checker else {
        return Ok(TrajectoryChecks {
            trajectory: name.to_string(),
            clearance: None,
            limit_hits,
            measured_limit_hits: Vec::new(),
            per_sample: Vec::new(),
            margins: Vec::new(),
            points: Vec::new(),
        });
    };
    let tc = ch
        .sweep_dense_with(t, q, contacts)
        .map_err(|e| RunError::Model(format!("clearance of {name}: {e}")))?;
    let start = ch.clearance(&q[0]);
    if start.kind == PairKind::Cell && start.distance < -crate::cell::sweep::CONTACT_TOLERANCE {
        return Err(RunError::Input {
            key: "cell".into(),
            span: None,
            message: format!(
                "obstacle '{}' overlaps link '{}' at the start pose of {name} by {:.4} m",
                start.body2, start.body1, -start.distance
            ),
        });
    }
    let event = |s: &crate::cell::SampleClearance| ClearanceEvent {
        time_s: s.time,
        clearance_m: s.clearance.distance,
        pair: [s.clearance.body1.clone(), s.clearance.body2.clone()],
        points: [s.clearance.point1, s.clearance.point2],
        required_m: None,
    };
    // a violation: the pair of least margin
    let violation = |s: &crate::cell::SampleClearance| match &s.clearance.margin_pair {
        Some(p) => ClearanceEvent {
            time_s: s.time,
            clearance_m: p.distance,
            pair: [p.body1.clone(), p.body2.clone()],
            points: [p.point1, p.point2],
            required_m: Some(p.required),
        },
        None => event(s),
    };
    let minimum = event(&tc.min);
    Ok(TrajectoryChecks {
        trajectory: name.to_string(),
        clearance: Some(ClearanceSummary {
            safety_distance_m: ch.cell.safety_distance,
            min_clearance_m: minimum.clearance_m,
            min_clearance_pair: minimum.pair.clone(),
            min_clearance_time_s: minimum.time_s,
            minimum,
            first_below_safety: tc.below_safety.as_ref().map(violation),
            first_collision: tc.below_zero.as_ref().map(event),
            collides: tc.below_zero.is_some(),
        }),
        limit_hits,
        measured_limit_hits: Vec::new(),
        per_sample: tc.samples.iter().map(|c| c.unwrap_or(f64::NAN)).collect(),
        margins: tc.margins.iter().map(|c| c.unwrap_or(f64::NAN)).collect(),
        points: tc.points.iter().map(|p| p.unwrap_or_default()).collect(),
    })
}

/// [`check`] of every named trajectory on the samples `t`, and the cell's solids for
/// the recording (none without a `[cell]`).
pub fn check_all<'a>(
    section: Option<&CellSection>,
    robot: &Robot,
    t: &[f64],
    played: impl IntoIterator<Item = (&'a str, &'a dyn TrajectoryClone)>,
) -> Result<(Vec<TrajectoryChecks>, Vec<CellSolidView>), RunError> {
    let checker = checker(section, robot)?;
    let mut checks = Vec::new();
    for (name, tr) in played {
        let q: Vec<Vec<f64>> = t.iter().map(|&ti| tr.at(ti).0).collect();
        checks.push(check(name, checker.as_ref(), robot, t, &q)?);
    }
    let cell = checker.as_ref().map(solids).unwrap_or_default();
    Ok((checks, cell))
}

/// [`check_all`] for palletizing moves: each trajectory with the times its lift ends
/// and its approach starts (s; None: no moves, no allowed contact), its samples taking
/// the allowed contacts of their segment ([`task_contacts`]; a sample after the
/// approach's start, the settling included, is in the approach).
pub fn check_all_moves<'a>(
    section: Option<&CellSection>,
    robot: &Robot,
    t: &[f64],
    played: impl IntoIterator<Item = (&'a str, &'a dyn TrajectoryClone, Option<(f64, f64)>)>,
) -> Result<(Vec<TrajectoryChecks>, Vec<CellSolidView>), RunError> {
    let checker = checker(section, robot)?;
    let sets = match (section, &checker) {
        (Some(c), Some(ch)) => Some(task_contacts(c, ch)),
        _ => None,
    };
    let none = ContactSet::none();
    let mut checks = Vec::new();
    for (name, tr, seg) in played {
        let q: Vec<Vec<f64>> = t.iter().map(|&ti| tr.at(ti).0).collect();
        let per: Vec<&ContactSet> = t
            .iter()
            .map(|&ti| match (&sets, seg) {
                (Some((lift, _)), Some((l, _))) if ti <= l => lift,
                (Some((_, approach)), Some((_, a))) if ti >= a => approach,
                _ => &none,
            })
            .collect();
        checks.push(check_with(name, checker.as_ref(), robot, t, &q, &per)?);
    }
    let cell = checker.as_ref().map(solids).unwrap_or_default();
    Ok((checks, cell))
}

/// The limits checked on the prototype's measured link angles of `record` (active
/// coordinates, on its own samples), into `checks.measured_limit_hits`.
pub fn add_measured(
    checks: &mut TrajectoryChecks,
    robot: &Robot,
    record: &crate::virtual_prototype::VpmRecord,
) {
    let q: Vec<Vec<f64>> = record.samples.iter().map(|s| s.theta_l.clone()).collect();
    checks.measured_limit_hits = limit_hits(robot, &record.times(), &q);
}

/// The active joints' URDF limits and the loop sidecar's combined limits on the angles
/// `q` (active coordinates) at times `t`: one [`LimitHit`] per excursion, by limit
/// (joints first, in active order), then by time.
pub fn limit_hits(robot: &Robot, t: &[f64], q: &[Vec<f64>]) -> Vec<LimitHit> {
    let desc = &robot.desc;
    let mut limits: Vec<(String, Vec<f64>, f64, f64)> = Vec::new();
    for (a, &k) in desc.active.iter().enumerate() {
        let j = &desc.joints[k];
        let mut w = vec![0.0; desc.n_active()];
        w[a] = 1.0;
        limits.push((j.name.clone(), w, j.lower, j.upper));
    }
    for cl in &robot.loops.combined_limit {
        let mut w = vec![0.0; desc.n_active()];
        for (jn, coef) in cl.joints.iter().zip(&cl.coefficients) {
            if let Some(d) = desc.joint_index(jn).ok().and_then(|k| desc.joints[k].dof) {
                w[d.active] += coef * d.coeff;
            }
        }
        limits.push((cl.name.clone(), w, cl.lower, cl.upper));
    }
    let mut hits = Vec::new();
    for (name, w, lo, hi) in limits {
        let values: Vec<f64> = (q.iter())
            .map(|th| w.iter().zip(th).map(|(w, x)| w * x).sum())
            .collect();
        let outside = |x: f64| (x - x.clamp(lo, hi)).abs();
        let mut open: Option<LimitHit> = None;
        for (i, &v) in values.iter().enumerate() {
            let out = !(lo..=hi).contains(&v);
            match (&mut open, out) {
                (Some(h), true) => {
                    h.last_time_s = t[i];
                    h.samples_outside += 1;
                    if outside(v) > outside(h.worst_value) {
                        h.worst_value = v;
                    }
                }
                (None, true) => {
                    open = Some(LimitHit {
                        limit: name.clone(),
                        first_time_s: t[i],
                        last_time_s: t[i],
                        value: v,
                        worst_value: v,
                        lower: lo,
                        upper: hi,
                        samples_outside: 1,
                    })
                }
                (Some(_), false) => hits.extend(open.take()),
                (None, false) => {}
            }
        }
        hits.extend(open);
    }
    hits
}

/// The printed lines of the checks.
pub fn report(s: &mut String, checks: &[TrajectoryChecks]) {
    for c in checks {
        if let Some(cl) = &c.clearance {
            let m = &cl.minimum;
            // within the contact tolerance of zero: touching (a resting box), not a collision
            let touching = m.clearance_m.abs() <= crate::cell::sweep::CONTACT_TOLERANCE;
            let _ = writeln!(
                s,
                "clearance {}: min {:.4} m{} at t = {:.3} s between {} and {} (safety distance {:.3} m)",
                c.trajectory,
                if touching { 0.0 } else { m.clearance_m },
                if touching { " (in contact)" } else { "" },
                m.time_s,
                m.pair[0],
                m.pair[1],
                cl.safety_distance_m
            );
            if let Some(e) = &cl.first_below_safety {
                let _ = writeln!(
                    s,
                    "  below the safety distance first at t = {:.3} s: {:.4} m, {} / {} (contact rule: required {:.4} m)",
                    e.time_s,
                    e.clearance_m,
                    e.pair[0],
                    e.pair[1],
                    e.required_m.unwrap_or(cl.safety_distance_m)
                );
            }
            if let Some(e) = &cl.first_collision {
                let p = e.points[0];
                let _ = writeln!(
                    s,
                    "  COLLISION {}: from t = {:.3} s, {} penetrates {} by {:.4} m at ({:.3}, {:.3}, {:.3}) m",
                    c.trajectory, e.time_s, e.pair[0], e.pair[1], -e.clearance_m, p[0], p[1], p[2]
                );
            }
        }
        let sets = [
            ("planned", &c.limit_hits),
            ("prototype, measured", &c.measured_limit_hits),
        ];
        for (what, hits) in sets {
            for h in hits {
                let _ = writeln!(
                    s,
                    "limit {} ({what}): '{}' left from t = {:.3} s to {:.3} s ({:.4} rad there, worst {:.4} rad, outside [{:.4}, {:.4}] rad, {} samples)",
                    c.trajectory,
                    h.limit,
                    h.first_time_s,
                    h.last_time_s,
                    h.value,
                    h.worst_value,
                    h.lower,
                    h.upper,
                    h.samples_outside
                );
            }
        }
    }
}

/// The cell's solids as boxes for the recording: the stack's boxes (brown, labelled),
/// every box obstacle, and a cylinder as its wireframe bounding box; not the floor.
pub fn solids(checker: &Checker) -> Vec<CellSolidView> {
    let mut out = Vec::new();
    for o in &checker.cell.obstacles {
        let yaw = |r: parry3d_f64::glamx::DQuat| r.to_euler(parry3d_f64::glamx::EulerRot::ZYX).0;
        if let Some(c) = o.compound() {
            let mut set = BoxSet::new(o.name.clone(), Vec::new(), [0.0; 3], [181, 140, 90, 200]);
            set.sizes.clear();
            for (k, (pose, part)) in c.shapes().iter().enumerate() {
                let Some(cu) = part.as_cuboid() else { continue };
                let p = o.pose * pose;
                set.centers.push(p.translation.into());
                set.sizes.push((cu.half_extents * 2.0).into());
                set.yaw.push(yaw(p.rotation));
                set.labels.push(o.parts.get(k).cloned().unwrap_or_default());
            }
            out.push(set);
        } else if let Some(cu) = o.shape.as_cuboid() {
            let mut set = BoxSet::new(
                o.name.clone(),
                vec![o.pose.translation.into()],
                (cu.half_extents * 2.0).into(),
                [120, 120, 130, 200],
            );
            set.yaw = vec![yaw(o.pose.rotation)];
            set.labels = vec![o.name.clone()];
            out.push(set);
        } else if o.shape.as_cylinder().is_some() {
            let bb = o.shape.compute_aabb(&o.pose);
            let mut set = BoxSet::new(
                o.name.clone(),
                vec![bb.center().into()],
                bb.extents().into(),
                [120, 120, 130, 255],
            );
            set.labels = vec![format!("{} (cylinder, bounding box)", o.name)];
            set.wireframe = true;
            out.push(set);
        }
    }
    out
}

/// Colour of a sample: red when colliding (`clearance` below minus the contact
/// tolerance), orange where the contact rule is violated (`margin` below 0: below the
/// safety distance, or an allowed contact, never), green where it holds.
fn margin_color(clearance: f64, margin: f64) -> [u8; 4] {
    if clearance < -crate::cell::sweep::CONTACT_TOLERANCE {
        [230, 30, 30, 255]
    } else if margin < 0.0 {
        [245, 150, 20, 255]
    } else {
        [40, 180, 80, 255]
    }
}

/// Into the recording: per trajectory with a cell, the clearance series
/// (`clearance/<trajectory>`, m) and the line between the closest points
/// (`world/lines/closest_<trajectory>`), coloured by margin, on the samples `t`.
pub fn record(
    input: &mut crate::recording::RecordingInput,
    t: &[f64],
    checks: &[TrajectoryChecks],
) {
    use crate::recording::{Series, TimedSegments, Times};
    for c in checks {
        if c.clearance.is_none() || c.per_sample.len() != t.len() || c.margins.len() != t.len() {
            continue;
        }
        input.series.push(Series::new(
            format!("clearance/{}", c.trajectory),
            "m",
            Times::Seconds(t.to_vec()),
            c.per_sample.clone(),
        ));
        input.timed_lines.push(TimedSegments {
            name: format!("closest_{}", c.trajectory),
            times: Times::Seconds(t.to_vec()),
            segments: c.points.clone(),
            colors: (c.per_sample.iter().zip(&c.margins))
                .map(|(&d, &m)| margin_color(d, m))
                .collect(),
            radius: 0.008,
        });
    }
}
