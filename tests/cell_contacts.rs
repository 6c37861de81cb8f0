//! The lift/approach contact rule (src/cell/contacts.rs, src/cell/stack.rs): the
//! support, neighbours and boxes around of a box at its place on small stacks, against
//! answers counted by hand from the layout; the allowed pairs of the pick and the
//! place resolved on a built cell; a pose's margin against closed forms (the level
//! payload a known height above the pallet); and the sweeps with per-sample contact
//! sets (a pick, lift, transfer, approach and place move), dense against conservative
//! advancement.

mod common;
use common::*;
use palletizer_energy::cell::acm::default_acm_path;
use palletizer_energy::cell::sweep::CONTACT_TOLERANCE;
use palletizer_energy::cell::{
    AllowedCollisions, Cell, CellSpec, Checker, ContactPair, ContactSet, ObstacleRole,
    PlaceContacts, RobotShapes, Solid, SolidSpec, StackLayout, Support, TrajectoryClearance,
};
use palletizer_energy::kinematics::PalletizerKinematics;
use palletizer_energy::rng::SplitMix64;
use palletizer_energy::trajectory::{Poly7, Trajectory};

fn layout(counts: [usize; 3], gap: f64) -> StackLayout {
    StackLayout {
        box_size: [0.35, 0.35, 0.2],
        counts,
        center: [1.5, 0.0, 0.35],
        gap,
    }
}

fn pc(support: Support, neighbours: &[usize], around: &[usize]) -> PlaceContacts {
    PlaceContacts {
        support,
        neighbours: neighbours.to_vec(),
        around: around.to_vec(),
    }
}

/// 2 x 2 x 2 boxes, gap 5 mm, placing order x fastest, then y, then the layer
/// (0: (1,1,1), 1: (2,1,1), 2: (1,2,1), 3: (2,2,1), 4..7 the same one layer up). Box 3
/// has the side neighbours 1 and 2 and the diagonal 0; box 4 stands on box 0 with the
/// other three of layer 1 around its bottom edges; box 7 stands on box 3, beside 5 and
/// 6, with everything else around.
#[test]
fn place_contacts_on_small_stacks_are_the_hand_counted_ones() {
    let l = layout([2, 2, 2], 0.005);
    let want = [
        pc(Support::Ground, &[], &[]),
        pc(Support::Ground, &[0], &[]),
        pc(Support::Ground, &[0], &[1]),
        pc(Support::Ground, &[1, 2], &[0]),
        pc(Support::Box(0), &[], &[1, 2, 3]),
        pc(Support::Box(1), &[4], &[0, 2, 3]),
        pc(Support::Box(2), &[4], &[0, 1, 3, 5]),
        pc(Support::Box(3), &[5, 6], &[0, 1, 2, 4]),
    ];
    for (n, w) in want.iter().enumerate() {
        assert_eq!(&l.place_contacts(n), w, "box {n}");
    }
    // a row of three without gap: the third box touches the second only (the first is
    // a box width away)
    let row = layout([3, 1, 1], 0.0);
    assert_eq!(row.place_contacts(2), pc(Support::Ground, &[1], &[]));
    // 3 x 3: the corner box 8 has the side neighbours 5 and 7 and the diagonal 4
    let sq = layout([3, 3, 1], 0.005);
    assert_eq!(sq.place_contacts(8), pc(Support::Ground, &[5, 7], &[4]));
    // a 10 mm gap: still neighbours across it
    let wide = layout([2, 1, 1], 0.01);
    assert_eq!(wide.place_contacts(1), pc(Support::Ground, &[0], &[]));
    // past the last box: the ground, no box
    assert_eq!(l.place_contacts(8), pc(Support::Ground, &[], &[]));
}

fn solid(name: &str, size: [f64; 3], center: [f64; 3]) -> SolidSpec {
    SolidSpec {
        name: name.into(),
        solid: Solid::Box { size },
        center,
        yaw: 0.0,
    }
}

/// The cell of the move tests: floor, a 1.2 x 1.0 x 0.15 m pallet under the stack
/// (3 x 3 x 2 boxes, gap 5 mm, layer 1 on the pallet's top at z = 0.15 m), and a
/// conveyor whose top (z = 0.7 m) the carried box rests on at the pick.
fn spec(pallet: bool) -> CellSpec {
    CellSpec {
        file: "test".into(),
        floor: Some(0.0),
        pallet: pallet.then(|| solid("pallet", [1.2, 1.0, 0.15], [1.5, 0.0, 0.075])),
        conveyor: Some(solid("conveyor", [0.6, 0.5, 0.7], [0.3, -1.3, 0.35])),
        obstacles: Vec::new(),
        stack: Some(layout([3, 3, 2], 0.005)),
        safety_distance: 0.05,
    }
}

fn robot() -> RobotShapes {
    RobotShapes::new(&palletizer(), Some("payload")).unwrap()
}

fn acm() -> AllowedCollisions {
    let d = palletizer();
    AllowedCollisions::from_file(&default_acm_path(&repo("robots/palletizer.urdf")), &d).unwrap()
}

fn role(cell: &Cell, r: ObstacleRole) -> usize {
    cell.obstacles.iter().position(|o| o.role == r).unwrap()
}

/// The pick allows the payload and the flange (its gripper, fixed to it) against the
/// conveyor; the place of box 13 (layer 2's centre, boxes 0..13 built) the same two
/// against its support box 4, its neighbours 10 and 12 and the boxes around (0..9 of
/// layer 1 but 4, and 9 and 11); a layer-1 box stands on the pallet, or on the floor
/// without one.
#[test]
fn pick_and_place_sets_name_the_support_and_the_neighbours() {
    let r = robot();
    let payload = r.index("payload").unwrap();
    let s = spec(true);
    let cell = s.build(13).unwrap();
    let flange = r.index("flange").unwrap();
    let pick = ContactSet::pick(&r, &cell);
    let conveyor = role(&cell, ObstacleRole::Conveyor);
    let mut links = [flange, payload];
    links.sort();
    let want: Vec<ContactPair> = (links.iter())
        .map(|&link| ContactPair {
            link,
            obstacle: conveyor,
            part: None,
        })
        .collect();
    assert_eq!(pick.pairs, want);
    let stack = role(&cell, ObstacleRole::Stack);
    let lay = s.stack.clone().unwrap();
    let place = ContactSet::place(&r, &cell, &lay, 13);
    let mut parts: Vec<u32> = (place.pairs.iter())
        .filter(|p| p.link == payload)
        .map(|p| p.part.unwrap())
        .collect();
    parts.sort();
    assert_eq!(parts, (0..13).collect::<Vec<u32>>());
    // the gripper (flange) gets the same pairs
    assert_eq!(place.pairs.len(), 26);
    let ok = |p: &ContactPair| links.contains(&p.link) && p.obstacle == stack;
    assert!(place.pairs.iter().all(ok));
    assert!(place.allows(payload, stack, 4) && !place.allows(payload, stack, 13));
    // box 14 ((3, 2, 2)): support 5, neighbour 13 is not built in a cell of 13 boxes
    let p14 = ContactSet::place(&r, &cell, &lay, 14);
    assert!(p14.allows(payload, stack, 5) && !p14.allows(payload, stack, 13));
    // layer 1: the pallet, or the floor
    let c0 = s.build(0).unwrap();
    let on_pallet = ContactSet::place(&r, &c0, &lay, 0);
    assert_eq!(on_pallet.pairs.len(), 2);
    assert_eq!(on_pallet.pairs[0].obstacle, role(&c0, ObstacleRole::Pallet));
    let bare = spec(false).build(0).unwrap();
    let on_floor = ContactSet::place(&r, &bare, &lay, 0);
    assert_eq!(on_floor.pairs[0].obstacle, role(&bare, ObstacleRole::Floor));
    // no conveyor: an empty pick set
    let mut nc = spec(true);
    nc.conveyor = None;
    assert!(ContactSet::pick(&r, &nc.build(0).unwrap()).pairs.is_empty());
}

fn kin() -> PalletizerKinematics {
    let d = palletizer();
    PalletizerKinematics::from_description(&d, "tcp", &loops(&d).combined_limit).unwrap()
}

/// The level payload (0.2 m tall, top face at the tool point) held `h` above the
/// pallet's top (z = 0.15 m): without allowed contacts its margin is `h - s` (pair
/// payload / pallet); with the place of a layer-1 box allowed it is `h + tol` while
/// that is the least, and it goes negative only once the box sinks into the pallet
/// (`h < -tol`). The planner's row is `-margin / s` with the gradient of the margin,
/// here the tool point's vertical velocity per unit rate divided by `-s`.
#[test]
fn the_margin_of_a_payload_above_its_support_is_its_height_less_the_requirement() {
    let (r, k) = (robot(), kin());
    let s = spec(true);
    let cell = s.build(0).unwrap();
    let lay = s.stack.clone().unwrap();
    let place = ContactSet::place(&r, &cell, &lay, 0);
    let checker = Checker::new(r, &acm(), cell, true);
    let sd = 0.05;
    for h in [0.03, 0.01, 0.0, -0.002] {
        let th = k.inverse_yaw([1.5, 0.1, 0.15 + 0.2 + h], 0.0).unwrap();
        let none = checker.clearance(&th);
        let mp = none.margin_pair.clone().unwrap();
        assert_eq!(
            (mp.body1.as_str(), mp.body2.as_str()),
            ("payload", "pallet")
        );
        assert!((none.margin - (h - sd)).abs() < 1e-9, "h = {h}: {none:?}");
        assert!((mp.required - sd).abs() < 1e-15);
        let with = checker.clearance_with(&th, &place);
        let mp = with.margin_pair.clone().unwrap();
        assert_eq!(
            (mp.body1.as_str(), mp.body2.as_str()),
            ("payload", "pallet")
        );
        assert!(
            (with.margin - (h + CONTACT_TOLERANCE)).abs() < 1e-9,
            "h = {h}: {with:?}"
        );
        assert_eq!(with.margin < 0.0, h < -CONTACT_TOLERANCE);
        // the closest pair and distance do not depend on the rule
        assert_eq!(with.distance, none.distance);
        let (g, row) = checker.constraint_row(&th, &place);
        assert!((g + with.margin / sd).abs() < 1e-12);
        for j in 0..4 {
            let mut rate = [0.0; 4];
            rate[j] = 1.0;
            let vz = k.tool_velocity(&th, &rate)[2];
            assert!((row[j] + vz / sd).abs() < 1e-7, "h = {h}: {row:?}");
        }
    }
}

/// Samples of a move that picks the box off the conveyor (tool at its top face plus
/// the box height), lifts it 0.3 m straight up (IK along the line, poly7 in the path
/// parameter), moves in joint space (poly7) to 0.3 m above the place of box 13, and
/// approaches straight down to its place; with the segment of each sample (0 lift,
/// 1 transfer, 2 approach), every 1 ms.
fn pick_and_place_move() -> (Vec<f64>, Vec<Vec<f64>>, Vec<usize>) {
    let k = kin();
    let pick = [0.3, -1.3, 0.7 + 0.2];
    // box 13 (layer 2, centre z = 0.45 m): the tool at its top face
    let place = [1.5, 0.0, 0.55];
    let line = |a: [f64; 3], dz: f64, steps: usize| -> Vec<Vec<f64>> {
        (0..steps)
            .map(|i| {
                let s = Poly7::profile(i as f64 / (steps - 1) as f64)[0];
                k.inverse_yaw([a[0], a[1], a[2] + dz * s], 0.0)
                    .unwrap()
                    .to_vec()
            })
            .collect()
    };
    let lift = line(pick, 0.3, 301);
    let down = line([place[0], place[1], place[2] + 0.3], -0.3, 301);
    let transfer = Poly7::new(lift.last().unwrap(), &down[0], 1.4).unwrap();
    let mid: Vec<Vec<f64>> = (1..1400).map(|i| transfer.at(i as f64 * 1e-3).0).collect();
    let mut thetas = lift;
    let mut seg = vec![0; thetas.len()];
    seg.extend(vec![1; mid.len()]);
    thetas.extend(mid);
    seg.extend(vec![2; down.len()]);
    thetas.extend(down);
    let times = (0..thetas.len()).map(|i| i as f64 * 1e-3).collect();
    (times, thetas, seg)
}

fn same(a: &TrajectoryClearance, b: &TrajectoryClearance) {
    assert_eq!(a.min.clearance.distance, b.min.clearance.distance);
    assert_eq!(a.min.sample, b.min.sample);
    assert_eq!(a.min.clearance.body1, b.min.clearance.body1);
    assert_eq!(a.min.clearance.body2, b.min.clearance.body2);
    // which samples violate the rule, queried or not (`a` is the dense check)
    assert_eq!(a.violating, b.violating);
    let pair = |s: &Option<palletizer_energy::cell::SampleClearance>| {
        s.as_ref()
            .and_then(|s| s.clearance.margin_pair.as_ref())
            .map(|p| (p.body1.clone(), p.body2.clone()))
    };
    assert_eq!(pair(&a.below_safety), pair(&b.below_safety));
    assert_eq!(pair(&a.below_zero), pair(&b.below_zero));
    let first = |t: &TrajectoryClearance| {
        (
            t.below_safety.as_ref().map(|s| s.sample),
            t.below_zero.as_ref().map(|s| s.sample),
        )
    };
    assert_eq!(first(a), first(b));
    assert_eq!(a.crossings, b.crossings);
    for (x, y) in a.margins.iter().zip(&b.margins) {
        if let (Some(x), Some(y)) = (x, y) {
            assert_eq!(x, y);
        }
    }
}

/// The move of [`pick_and_place_move`] with the lift's pick set, no allowed contact in
/// the transfer, and the approach's place set: the rule holds at the pick and at the
/// place (the box rests on the conveyor, then on box 4 beside its neighbours), where
/// with no allowed contact both ends violate it; dense and conservative advancement
/// agree on the minimum, the first violation, the first penetration and every change,
/// with the per-sample sets, and with random sets (seeded) switching at random
/// samples. The conservative sweep queries fewer samples.
#[test]
fn the_sweeps_keep_the_rule_per_sample_and_agree() {
    let r = robot();
    let s = spec(true);
    let cell = s.build(13).unwrap();
    let lay = s.stack.clone().unwrap();
    let sets = [
        ContactSet::pick(&r, &cell),
        ContactSet::none(),
        ContactSet::place(&r, &cell, &lay, 13),
    ];
    let checker = Checker::new(r, &acm(), cell, true);
    let (times, thetas, seg) = pick_and_place_move();
    let by_segment: Vec<&ContactSet> = seg.iter().map(|&g| &sets[g]).collect();
    let dense = checker
        .sweep_dense_with(&times, &thetas, &by_segment)
        .unwrap();
    let ca = checker
        .sweep_conservative_with(&times, &thetas, &by_segment)
        .unwrap();
    same(&dense, &ca);
    let sparse = checker
        .sweep_sparse_with(&times, &thetas, &by_segment)
        .unwrap();
    same(&dense, &sparse);
    let last = thetas.len() - 1;
    let (m0, m1) = (dense.margins[0].unwrap(), dense.margins[last].unwrap());
    let pair = |k: usize| {
        checker
            .clearance_with(&thetas[k], by_segment[k])
            .margin_pair
    };
    assert!(
        m0 >= 0.0 && m1 >= 0.0,
        "pick margin {m0} ({:?}), place margin {m1} ({:?})",
        pair(0),
        pair(last)
    );
    assert!(dense.below_zero.is_none(), "{:?}", dense.below_zero);
    // resting on the conveyor's top: the normal is the face's, up (the shrunk-shape
    // normal of cell::query; parry's EPA normal was 73 deg off here)
    let n = pair(0).unwrap().normal;
    assert!((n[2] - 1.0).abs() < 1e-9, "{n:?}");
    assert!(
        ca.queried < dense.queried,
        "{} vs {}",
        ca.queried,
        dense.queried
    );
    // with no allowed contact both rests violate the rule
    let none = checker.sweep_dense(&times, &thetas).unwrap();
    assert!(none.margins[0].unwrap() < 0.0 && none.margins[last].unwrap() < 0.0);
    same(&none, &checker.sweep_conservative(&times, &thetas).unwrap());
    same(&none, &checker.sweep_sparse(&times, &thetas).unwrap());
    eprintln!(
        "rule: first violation {:?}, queries {} of {}; pick margin {m0:.4} m, place margin {m1:.4} m",
        dense
            .below_safety
            .as_ref()
            .map(|s| (s.sample, s.clearance.margin_pair.clone())),
        ca.queried,
        dense.queried
    );
    // random switches between the three sets
    let mut rng = SplitMix64::new(7);
    for _ in 0..4 {
        let mut pick: Vec<&ContactSet> = Vec::with_capacity(times.len());
        let mut cur = 0;
        for _ in 0..times.len() {
            if rng.range(0.0, 1.0) < 0.004 {
                cur = (rng.range(0.0, 3.0) as usize).min(2);
            }
            pick.push(&sets[cur]);
        }
        let d = checker.sweep_dense_with(&times, &thetas, &pick).unwrap();
        let c = checker
            .sweep_conservative_with(&times, &thetas, &pick)
            .unwrap();
        same(&d, &c);
        let sp = checker.sweep_sparse_with(&times, &thetas, &pick).unwrap();
        same(&d, &sp);
    }
}

/// A contact set per sample is required: a wrong count is a typed error naming it.
#[test]
fn a_contact_set_count_that_does_not_match_the_samples_is_an_error() {
    let checker = Checker::new(robot(), &acm(), spec(true).build(0).unwrap(), true);
    let th = vec![kin().inverse_yaw([1.5, 0.0, 1.0], 0.0).unwrap().to_vec(); 3];
    let none = ContactSet::none();
    let e = checker
        .sweep_dense_with(&[0.0, 0.1, 0.2], &th, &[&none, &none])
        .unwrap_err();
    assert!(
        e.to_string().contains("2 contact sets for 3 samples"),
        "{e}"
    );
}

/// The baselines' three-segment move (src/palletizing_moves.rs) from the conveyor to
/// the place of box 13, poly7 and trapezoid transfers, checked with the set of each
/// sample's segment (the lead's mapping: lift -> pick, transfer -> none, approach ->
/// place): no penetration, the rule holds at both rests, dense = conservative.
#[test]
fn the_three_segment_baselines_keep_the_rule_at_the_pick_and_the_place() {
    use palletizer_energy::palletizing_moves::{
        MoveSpec, Segment, ThreeSegmentMove, TransferProfile,
    };
    let r = robot();
    let s = spec(true);
    let cell = s.build(13).unwrap();
    let lay = s.stack.clone().unwrap();
    let sets = [
        ContactSet::pick(&r, &cell),
        ContactSet::none(),
        ContactSet::place(&r, &cell, &lay, 13),
    ];
    let checker = Checker::new(r, &acm(), cell, true);
    let k = kin();
    for transfer in [
        TransferProfile::Poly7,
        TransferProfile::Trapezoid {
            accel_fraction: 0.25,
        },
    ] {
        let spec = MoveSpec {
            pick: [0.3, -1.3, 0.9],
            place: [1.5, 0.0, 0.55],
            pick_yaw: 0.0,
            place_yaw: 0.0,
            lift: 0.3,
            approach: 0.3,
            duration: 3.0,
            vertical_speed: 1.0,
            transfer,
        };
        let m = ThreeSegmentMove::new(&k, &spec).unwrap();
        let times: Vec<f64> = (0..=3000).map(|i| i as f64 * 1e-3).collect();
        let thetas: Vec<Vec<f64>> = times.iter().map(|&t| m.at(t).0).collect();
        let per: Vec<&ContactSet> = (m.segments(&times).iter())
            .map(|g| match g {
                Segment::Lift => &sets[0],
                Segment::Transfer => &sets[1],
                Segment::Approach => &sets[2],
            })
            .collect();
        let dense = checker.sweep_dense_with(&times, &thetas, &per).unwrap();
        let ca = checker
            .sweep_conservative_with(&times, &thetas, &per)
            .unwrap();
        same(&dense, &ca);
        let sparse = checker.sweep_sparse_with(&times, &thetas, &per).unwrap();
        same(&dense, &sparse);
        assert!(
            dense.below_zero.is_none(),
            "{transfer:?}: {:?}",
            dense.below_zero
        );
        let last = times.len() - 1;
        assert!(dense.margins[0].unwrap() >= 0.0, "{transfer:?}");
        assert!(dense.margins[last].unwrap() >= 0.0, "{transfer:?}");
        eprintln!(
            "{transfer:?}: min clearance {:.4} m ({} / {}), first violation {:?}, queries {} of {}",
            dense.min.clearance.distance,
            dense.min.clearance.body1,
            dense.min.clearance.body2,
            dense.below_safety.as_ref().map(|s| s.time),
            ca.queried,
            dense.queried
        );
    }
}
