//! The cell and the clearance (src/cell/): signed distances against closed forms, a
//! trajectory driven through a box flagged at the right sample with the right pair, the
//! home pose free of collisions outside the allowed-collision matrix, the shipped
//! matrix equal to its generator's output, conservative advancement against dense
//! checking, and bad input.

mod common;
use common::*;
use palletizer_energy::cell::acm::{SHIPPED_SAMPLES, SHIPPED_SEED, default_acm_path, generate};
use palletizer_energy::cell::query::signed_distance;
use palletizer_energy::cell::{
    AllowedCollisions, CellError, CellSpec, Checker, PairKind, RobotShapes, Solid, SolidSpec,
    StackLayout,
};
use palletizer_energy::kinematics::PalletizerKinematics;
use palletizer_energy::rng::SplitMix64;
use palletizer_energy::trajectory::{Poly7, Trajectory};
use parry3d_f64::glamx::{DQuat, DVec3};
use parry3d_f64::math::Pose;
use parry3d_f64::shape::{Ball, Capsule, Cuboid};
use std::f64::consts::PI;

fn at(x: f64, y: f64, z: f64) -> Pose {
    Pose::translation(x, y, z)
}

// ---------------------------------------------------------------- closed forms

/// Two axis-aligned boxes: separated along one axis the distance is the gap; apart along
/// two axes it is the hypotenuse of the gaps; overlapping, minus the smallest overlap
/// (the depth along the axis of least penetration).
#[test]
fn box_box_distance_matches_the_closed_form() {
    let a = Cuboid::new(DVec3::new(0.5, 0.3, 0.2));
    let b = Cuboid::new(DVec3::new(0.1, 0.2, 0.4));
    // gap along x: 2.0 - 0.5 - 0.1 = 1.4
    let p = signed_distance(&at(0.0, 0.0, 0.0), &a, &at(2.0, 0.1, 0.0), &b, 10.0).unwrap();
    assert!((p.distance - 1.4).abs() < 1e-9, "{p:?}");
    assert!((p.point1[0] - 0.5).abs() < 1e-9 && (p.point2[0] - 1.9).abs() < 1e-9);
    // gaps 0.4 along x and 0.3 along y: 0.5
    let p = signed_distance(&at(0.0, 0.0, 0.0), &a, &at(1.0, 0.8, 0.0), &b, 10.0).unwrap();
    assert!((p.distance - 0.5).abs() < 1e-9, "{p:?}");
    // overlap 0.05 along x (least), 0.5 along y, 0.6 along z: -0.05
    let p = signed_distance(&at(0.0, 0.0, 0.0), &a, &at(0.55, 0.0, 0.0), &b, 10.0).unwrap();
    assert!((p.distance + 0.05).abs() < 1e-9, "{p:?}");
    // beyond max_dist: none
    assert!(signed_distance(&at(0.0, 0.0, 0.0), &a, &at(2.0, 0.0, 0.0), &b, 1.0).is_none());
}

/// A box (0.35 x 0.35 x 0.2 m, the carried box) against the floor (a half-space, top at
/// z = 0), in both argument orders: above it the gap, resting on it 0, sunk into it
/// minus the overlap. parry3d-f64 0.31's `contact(box, half-space)` alone gave minus
/// the box's height (0.2 m) for a box resting on the floor.
#[test]
fn box_on_the_floor_touches_and_penetrates_by_its_overlap() {
    let b = Cuboid::new(DVec3::new(0.175, 0.175, 0.1));
    let floor = parry3d_f64::shape::HalfSpace::new(DVec3::Z);
    for (z, want) in [
        (0.15, 0.05),
        (0.1, 0.0),
        (0.1 - 1e-12, -1e-12),
        (0.09, -0.01),
    ] {
        let p = signed_distance(&at(1.5, 0.0, z), &b, &at(0.0, 0.0, 0.0), &floor, 1.0).unwrap();
        assert!((p.distance - want).abs() < 1e-9, "z = {z}: {p:?}");
        // the witness points: the box's lowest point and the floor's point below it
        assert!((p.point1[2] - p.point2[2] - want).abs() < 1e-9, "{p:?}");
        let q = signed_distance(&at(0.0, 0.0, 0.0), &floor, &at(1.5, 0.0, z), &b, 1.0).unwrap();
        assert!(
            (q.distance - want).abs() < 1e-9,
            "z = {z}, floor first: {q:?}"
        );
        assert!((q.point2[2] - q.point1[2] - want).abs() < 1e-9, "{q:?}");
    }
}

/// A sphere and a box: outside, |c - clamp(c)| - r; centre inside, -(r + depth of the
/// centre below the nearest face).
#[test]
fn sphere_box_distance_matches_the_closed_form() {
    let b = Cuboid::new(DVec3::new(0.5, 0.4, 0.3));
    let s = Ball::new(0.1);
    let rot = Pose::from_parts(DVec3::new(0.2, -0.1, 0.3), DQuat::from_rotation_z(0.7));
    let mut rng = SplitMix64::new(3);
    for _ in 0..200 {
        let local = DVec3::new(
            rng.range(-1.2, 1.2),
            rng.range(-1.0, 1.0),
            rng.range(-0.8, 0.8),
        );
        let he = [0.5, 0.4, 0.3];
        let l = [local.x, local.y, local.z];
        let clamp: Vec<f64> = (0..3).map(|i| l[i].clamp(-he[i], he[i])).collect();
        let out: f64 = (0..3)
            .map(|i| (l[i] - clamp[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        let expected = if out > 0.0 {
            out - 0.1
        } else {
            let depth = (0..3).map(|i| he[i] - l[i].abs()).fold(f64::MAX, f64::min);
            -(0.1 + depth)
        };
        let world = rot.transform_point(local);
        let pose_s = Pose::from_translation(world);
        let p = signed_distance(&pose_s, &s, &rot, &b, 10.0).unwrap();
        assert!(
            (p.distance - expected).abs() < 1e-6,
            "centre {local:?}: {} vs {expected}",
            p.distance
        );
    }
}

/// A capsule parallel to a box face: its segment's distance to the face minus the
/// radius; crossing the face by d, minus d.
#[test]
fn capsule_box_distance_matches_the_closed_form() {
    let b = Cuboid::new(DVec3::new(1.0, 1.0, 0.25));
    // capsule along x, half length 0.4, radius 0.05, segment at height h above the top
    let c = Capsule::new(DVec3::new(-0.4, 0.0, 0.0), DVec3::new(0.4, 0.0, 0.0), 0.05);
    for h in [0.3, 0.1, 0.06, 0.02, -0.02] {
        let p = signed_distance(&at(0.2, 0.1, 0.25 + h), &c, &at(0.0, 0.0, 0.0), &b, 10.0).unwrap();
        assert!((p.distance - (h - 0.05)).abs() < 1e-6, "h {h}: {p:?}");
    }
    // tilted 30 deg about y, the lower end over the box: lowest point of the segment
    // at height 0.5 - 0.4 sin 30 = 0.3 above the top face
    let tilt = Pose::from_parts(DVec3::new(0.0, 0.0, 0.75), DQuat::from_rotation_y(PI / 6.0));
    let p = signed_distance(&tilt, &c, &at(0.0, 0.0, 0.0), &b, 10.0).unwrap();
    assert!(
        (p.distance - (0.5 - 0.4 * 0.5 - 0.05)).abs() < 1e-6,
        "{p:?}"
    );
}

// ---------------------------------------------------------------- the robot

fn robot() -> RobotShapes {
    RobotShapes::new(&palletizer(), Some("payload")).unwrap()
}

fn shipped_acm() -> AllowedCollisions {
    let d = palletizer();
    let path = default_acm_path(&repo("robots/palletizer.urdf"));
    AllowedCollisions::from_file(&path, &d).unwrap()
}

fn solid(name: &str, size: [f64; 3], center: [f64; 3]) -> SolidSpec {
    SolidSpec {
        name: name.into(),
        solid: Solid::Box { size },
        center,
        yaw: 0.0,
    }
}

fn spec() -> CellSpec {
    CellSpec {
        file: "test".into(),
        floor: Some(0.0),
        pallet: None,
        conveyor: None,
        obstacles: Vec::new(),
        stack: None,
        safety_distance: 0.05,
    }
}

/// The paper's stack (NOTES.md): 3 x 3 x 10 boxes of 35 x 35 x 20 cm, centres
/// (0.8 + 0.35 i, -0.35 + 0.35 j, -0.1 + 0.2 k), no gap.
fn paper_stack() -> StackLayout {
    StackLayout {
        box_size: [0.35, 0.35, 0.2],
        counts: [3, 3, 10],
        center: [1.5, 0.0, 1.0],
        gap: 0.0,
    }
}

/// Home pose: big arm vertical, forearm horizontal forward, no waist or flange turn.
const HOME: [f64; 4] = [0.0, PI / 2.0, PI, 0.0];

#[test]
fn the_shipped_matrix_is_its_generators_output() {
    let urdf = repo("robots/palletizer.urdf");
    let text = generate(&urdf, "payload", SHIPPED_SAMPLES, SHIPPED_SEED).unwrap();
    let shipped = std::fs::read_to_string(default_acm_path(&urdf)).unwrap();
    assert!(
        text == shipped,
        "robots/palletizer.acm.toml is stale: run `cargo run --release --bin identify -- --acm`"
    );
}

/// Every adjacent pair of the matrix is a parent and a child (through links without
/// shapes), independently of how the generator finds them.
#[test]
fn adjacent_pairs_are_parent_and_child() {
    let d = palletizer();
    let acm = shipped_acm();
    let parent_with_shapes = |l: usize| {
        let mut l = l;
        loop {
            let k = d.links[l].parent_joint?;
            l = d.joints[k].parent;
            if !d.links[l].collisions.is_empty() {
                return Some(l);
            }
        }
    };
    for ((a, b), r) in &acm.pairs {
        if *r != palletizer_energy::cell::AcmReason::Adjacent {
            continue;
        }
        let (ia, ib) = (d.link_index(a).unwrap(), d.link_index(b).unwrap());
        assert!(
            parent_with_shapes(ia) == Some(ib) || parent_with_shapes(ib) == Some(ia),
            "{a} / {b}"
        );
    }
}

/// At the home pose no pair outside the matrix touches, nor does any moving link touch
/// the floor; every pair the matrix calls "always" does touch there.
#[test]
fn home_pose_has_no_collision_outside_the_matrix() {
    let acm = shipped_acm();
    let r = robot();
    let cell = spec().build(0).unwrap();
    let checker = Checker::new(r.clone(), &acm, cell, true);
    let c = checker.clearance(&HOME);
    assert!(c.self_collision > 0.0 && c.cell > 0.0, "{c:?}");
    // every pair, by hand: the pairs outside the matrix are separated
    let poses = r.link_poses(&HOME);
    for a in 0..r.links.len() {
        for b in a + 1..r.links.len() {
            let mut d = f64::MAX;
            for sa in &r.links[a].shapes {
                for sb in &r.links[b].shapes {
                    let p = signed_distance(
                        &(poses[a] * sa.pose),
                        sa.shape.as_ref(),
                        &(poses[b] * sb.pose),
                        sb.shape.as_ref(),
                        f64::MAX,
                    )
                    .unwrap();
                    d = d.min(p.distance);
                }
            }
            let (na, nb) = (&r.links[a].name, &r.links[b].name);
            if !acm.allows(na, nb) {
                assert!(d > 0.0, "{na} / {nb}: {d}");
            }
            if acm.pairs.get(&(na.min(nb).clone(), na.max(nb).clone()))
                == Some(&palletizer_energy::cell::AcmReason::Always)
            {
                assert!(d <= 0.0, "{na} / {nb} is 'always' but {d} m apart at home");
            }
        }
    }
}

// ---------------------------------------------------------------- a box in the way

/// The tool point moves along x at constant height with theta1 = theta4 = 0, so the
/// payload box (35 x 35 x 20 cm, top face at the tool point) translates without turning.
/// A 10 cm cube sits in its path, inside the payload's height band: the payload meets it
/// first, at the first sample whose front face passes the cube's rear face. That sample,
/// and the first one within the safety distance, follow from interval arithmetic.
#[test]
fn a_trajectory_through_a_box_is_flagged_at_the_right_sample() {
    let d = palletizer();
    let kin = PalletizerKinematics::from_description(&d, "tcp", &loops(&d).combined_limit).unwrap();
    let (x0, x1, z) = (1.2, 1.9, 1.0);
    let n = 1001;
    let times: Vec<f64> = (0..n).map(|k| k as f64 * 1e-3).collect();
    let xs: Vec<f64> = times
        .iter()
        .map(|&t| x0 + (x1 - x0) * Poly7::profile(t / 1.0)[0])
        .collect();
    let thetas: Vec<Vec<f64>> = xs
        .iter()
        .map(|&x| kin.inverse([x, 0.0, z], 0.0).unwrap().to_vec())
        .collect();
    let tool_y = kin.tool_position(&thetas[0])[1];
    let payload_z = z - 0.1;
    let cube = solid("cube", [0.1; 3], [1.8, tool_y, payload_z]);
    let mut s = spec();
    s.obstacles.push(cube);
    let checker = Checker::new(robot(), &shipped_acm(), s.build(0).unwrap(), true);
    // front face x + 0.175 against the cube's rear face 1.75
    let first = |margin: f64| xs.iter().position(|&x| x + 0.175 + margin > 1.75).unwrap();
    let (k_zero, k_safe) = (first(0.0), first(0.05));
    for tc in [
        checker.sweep_dense(&times, &thetas).unwrap(),
        checker.sweep_conservative(&times, &thetas).unwrap(),
    ] {
        let hit = tc.below_zero.as_ref().expect("the payload hits the cube");
        assert!(
            hit.sample.abs_diff(k_zero) <= 1,
            "{} vs {k_zero}",
            hit.sample
        );
        assert_eq!(hit.clearance.kind, PairKind::Cell);
        assert_eq!(hit.clearance.body1, "payload");
        assert_eq!(hit.clearance.body2, "cube");
        let near = tc.below_safety.as_ref().unwrap();
        assert!(
            near.sample.abs_diff(k_safe) <= 1,
            "{} vs {k_safe}",
            near.sample
        );
        assert_eq!(near.clearance.body1, "payload");
        assert!(tc.min.clearance.distance < -0.1, "{:?}", tc.min);
    }
}

// ---------------------------------------------------------------- conservative advancement

fn stack_checker(placed: usize) -> Checker {
    let mut s = spec();
    s.stack = Some(paper_stack());
    Checker::new(robot(), &shipped_acm(), s.build(placed).unwrap(), true)
}

/// Poly7 moves at 1 ms between seeded random configurations (and two fixed moves over
/// and through the stack), each against the full stack, its first layer and the bare
/// floor: conservative advancement finds the same minimum (value, pair), the same first
/// samples below the safety distance and below zero, and the same crossings as the
/// dense check, with fewer queries in total.
#[test]
fn conservative_advancement_agrees_with_dense_checking() {
    let d = palletizer();
    let kin = PalletizerKinematics::from_description(&d, "tcp", &loops(&d).combined_limit).unwrap();
    let checkers = [stack_checker(90), stack_checker(9), stack_checker(0)];
    let mut rng = SplitMix64::new(17);
    let mut moves: Vec<([f64; 4], [f64; 4])> = vec![
        (
            kin.inverse([0.3, 1.5, 1.1], 0.0).unwrap(),
            kin.inverse([0.9, 0.0, 1.8], 0.0).unwrap(),
        ),
        (
            kin.inverse([0.3, -1.5, 0.8], 0.0).unwrap(),
            kin.inverse([1.2, 0.35, 1.8], 0.3).unwrap(),
        ),
    ];
    // random ends clear of the floor by 0.1 m
    let free = |rng: &mut SplitMix64| loop {
        let th = random_config(rng, &d);
        if checkers[2].clearance(&th).distance > 0.1 {
            return th;
        }
    };
    for _ in 0..6 {
        moves.push((free(&mut rng), free(&mut rng)));
    }
    let (mut dense_q, mut ca_q, mut colliding, mut runs) = (0, 0, 0, 0);
    for ((a, b), checker) in moves
        .iter()
        .flat_map(|m| checkers.iter().map(move |c| (*m, c)))
    {
        let traj = Poly7::new(&a, &b, 1.0).unwrap();
        let times: Vec<f64> = (0..=1000).map(|k| k as f64 * 1e-3).collect();
        let thetas: Vec<Vec<f64>> = times.iter().map(|&t| traj.at(t).0).collect();
        let dense = checker.sweep_dense(&times, &thetas).unwrap();
        let ca = checker.sweep_conservative(&times, &thetas).unwrap();
        assert_eq!(ca.min.clearance.distance, dense.min.clearance.distance);
        assert_eq!(ca.min.clearance.body1, dense.min.clearance.body1);
        assert_eq!(ca.min.clearance.body2, dense.min.clearance.body2);
        let first = |t: &palletizer_energy::cell::TrajectoryClearance| {
            (
                t.below_safety.as_ref().map(|s| s.sample),
                t.below_zero.as_ref().map(|s| s.sample),
            )
        };
        assert_eq!(first(&ca), first(&dense));
        assert_eq!(ca.crossings, dense.crossings);
        // every sample not queried is at least the safety distance and the minimum
        for (c, d) in ca.samples.iter().zip(&dense.samples) {
            match c {
                Some(c) => assert_eq!(c, &d.unwrap()),
                None => assert!(d.unwrap() >= 0.05 && d.unwrap() >= dense.min.clearance.distance),
            }
        }
        colliding += usize::from(dense.below_zero.is_some());
        runs += 1;
        dense_q += dense.queried;
        ca_q += ca.queried;
    }
    assert!(
        colliding >= 1 && colliding < runs,
        "{colliding} of {runs} runs collide"
    );
    assert!(
        ca_q < dense_q,
        "conservative {ca_q} vs dense {dense_q} queries"
    );
    eprintln!("{colliding} of {runs} runs collide; queries: conservative {ca_q}, dense {dense_q}");
}

/// The displacement bound holds: along random moves no point of any link's shapes
/// (their bounding-box corners) moves farther between two samples than the bound.
#[test]
fn the_displacement_bound_holds() {
    let d = palletizer();
    let r = robot();
    let mut rng = SplitMix64::new(5);
    for _ in 0..200 {
        let a = random_config(&mut rng, &d);
        let mut b = a;
        for x in &mut b {
            *x += rng.range(-0.3, 0.3);
        }
        let (pa, pb) = (r.link_poses(&a), r.link_poses(&b));
        for (l, link) in r.links.iter().enumerate() {
            let bound = r.displacement(l, &a, &b);
            for s in &link.shapes {
                let bb = s.shape.compute_local_aabb();
                for v in bb.vertices() {
                    let p = s.pose.transform_point(v);
                    let moved = (pa[l].transform_point(p) - pb[l].transform_point(p)).length();
                    assert!(moved <= bound + 1e-12, "{}: {moved} > {bound}", link.name);
                }
            }
        }
    }
}

// ---------------------------------------------------------------- bad input

#[test]
fn a_non_positive_size_is_a_typed_error_naming_file_key_and_element() {
    let mut s = spec();
    s.file = "cell.toml".into();
    s.pallet = Some(solid("pallet", [1.2, 0.0, 0.15], [1.5, 0.0, 0.075]));
    let e = s.build(0).unwrap_err();
    assert!(
        matches!(&e, CellError::NonPositive { file, key, element, .. }
            if file == "cell.toml" && key == "cell.pallet.size[1]" && element == "pallet"),
        "{e}"
    );
    let mut s = spec();
    s.obstacles.push(SolidSpec {
        name: "column".into(),
        solid: Solid::Cylinder {
            radius: -0.1,
            length: 2.0,
        },
        center: [0.0, 2.0, 1.0],
        yaw: 0.0,
    });
    let e = s.build(0).unwrap_err();
    assert!(e.to_string().contains("cell.obstacle[0].radius"), "{e}");
    assert!(e.to_string().contains("column"), "{e}");
    let mut s = spec();
    let mut st = paper_stack();
    st.box_size[2] = f64::NAN;
    s.stack = Some(st);
    assert!(
        s.build(0)
            .unwrap_err()
            .to_string()
            .contains("cell.stack.box_size[2]")
    );
}

#[test]
fn a_negative_safety_distance_is_a_typed_error() {
    let mut s = spec();
    s.file = "cell.toml".into();
    s.safety_distance = -0.01;
    let e = s.build(0).unwrap_err();
    assert!(
        matches!(&e, CellError::Negative { file, key, .. }
            if file == "cell.toml" && key == "cell.safety_distance"),
        "{e}"
    );
}

#[test]
fn an_unknown_link_in_the_matrix_is_a_typed_error() {
    let d = palletizer();
    let text = "samples = 10\nseed = 1\n\n[[allowed]]\nlinks = [\"waist\", \"big_arm\"]\nreason = \"adjacent\"\n\n[[allowed]]\nlinks = [\"waist\", \"elbow\"]\nreason = \"never\"\n";
    let e = AllowedCollisions::from_toml_str(text, "x.acm.toml", &d).unwrap_err();
    assert!(
        matches!(&e, CellError::AcmUnknownLink { file, key, link, .. }
            if file == "x.acm.toml" && key == "allowed[1].links[1]" && link == "elbow"),
        "{e}"
    );
    let dup = "samples = 10\nseed = 1\n[[allowed]]\nlinks = [\"waist\", \"big_arm\"]\nreason = \"adjacent\"\n[[allowed]]\nlinks = [\"big_arm\", \"waist\"]\nreason = \"never\"\n";
    let e = AllowedCollisions::from_toml_str(dup, "x.acm.toml", &d).unwrap_err();
    assert!(
        matches!(&e, CellError::AcmDuplicate { key, .. } if key == "allowed[1]"),
        "{e}"
    );
    let bad = "samples = 10\nseed = 1\n[[allowed]]\nlinks = [\"waist\", \"big_arm\"]\nreason = \"sometimes\"\n";
    let e = AllowedCollisions::from_toml_str(bad, "x.acm.toml", &d).unwrap_err();
    assert!(
        e.to_string().contains("x.acm.toml") && e.to_string().contains("sometimes"),
        "{e}"
    );
}

/// A URDF `<collision>` with a zero size is refused where the URDF is read, naming the
/// file, the link and the element; a mesh collision is refused by the cell.
#[test]
fn bad_collision_geometry_in_a_urdf_is_a_typed_error() {
    let urdf = |geom: &str| {
        format!(
            "<robot name=\"r\"><link name=\"a\"/><link name=\"b\"><collision><geometry>{geom}</geometry></collision></link>\
             <joint name=\"j\" type=\"revolute\"><parent link=\"a\"/><child link=\"b\"/><axis xyz=\"0 0 1\"/>\
             <limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint></robot>"
        )
    };
    use palletizer_energy::description::{Description, DescriptionError};
    let e = Description::from_urdf_str(&urdf("<box size=\"0.1 0 0.2\"/>"), "r.urdf").unwrap_err();
    assert!(
        matches!(e.unlocated(), DescriptionError::BadGeometry { file, link, element, what, .. }
            if file == "r.urdf" && link == "b" && element == "<collision> 0" && *what == "box size"),
        "{e}"
    );
    let e = Description::from_urdf_str(&urdf("<cylinder radius=\"-1\" length=\"1\"/>"), "r.urdf")
        .unwrap_err();
    assert!(e.to_string().contains("cylinder radius"), "{e}");
    let d = Description::from_urdf_str(&urdf("<mesh filename=\"b.stl\"/>"), "r.urdf").unwrap();
    let e = RobotShapes::new(&d, None).unwrap_err();
    assert!(
        matches!(&e, CellError::Mesh { file, link, .. } if file == "r.urdf" && link == "b"),
        "{e}"
    );
}

/// The relative bound holds too: the distance between two links' points changes by no
/// more than it.
#[test]
fn the_relative_displacement_bound_holds() {
    let d = palletizer();
    let r = robot();
    let mut rng = SplitMix64::new(6);
    for _ in 0..100 {
        let a = random_config(&mut rng, &d);
        let mut b = a;
        for x in &mut b {
            *x += rng.range(-0.3, 0.3);
        }
        let (pa, pb) = (r.link_poses(&a), r.link_poses(&b));
        for i in 0..r.links.len() {
            for j in i + 1..r.links.len() {
                let bound = r.relative_displacement(i, j, &a, &b);
                let corners = |l: usize| -> Vec<DVec3> {
                    (r.links[l].shapes.iter())
                        .flat_map(|s| {
                            let bb = s.shape.compute_local_aabb();
                            bb.vertices().map(|v| s.pose.transform_point(v))
                        })
                        .collect()
                };
                for p in corners(i) {
                    for q in corners(j) {
                        let da = (pa[i].transform_point(p) - pa[j].transform_point(q)).length();
                        let db = (pb[i].transform_point(p) - pb[j].transform_point(q)).length();
                        assert!((da - db).abs() <= bound + 1e-12, "{i} {j}");
                    }
                }
            }
        }
    }
}
