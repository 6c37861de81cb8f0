//! The clearance sweeps (src/cell/sweep.rs) against the 90-box paper stack: the
//! conservative and the sparse sweep agree with the dense check (every sample queried)
//! on the minimum (value, sample and pair), the first sample violating the rule and the
//! first below zero (sample and pair), every change between keeping and violating the
//! rule, and whether each sample violates it; on moves built to pass through, along
//! and clear of the stack, and on a seeded random family of moves against the full
//! stack, its first layer and the bare floor. The reference is an independent run of
//! the same per-pose query at every sample (the sweeps share that query; what is
//! tested is which samples they skip).

mod common;
use common::*;
use palletizer_energy::cell::acm::default_acm_path;
use palletizer_energy::cell::{
    AllowedCollisions, CellSpec, Checker, RobotShapes, StackLayout, TrajectoryClearance,
};
use palletizer_energy::kinematics::PalletizerKinematics;
use palletizer_energy::rng::SplitMix64;
use palletizer_energy::trajectory::{Poly7, Trajectory};

const SAFETY: f64 = 0.05;

/// The benches' cell (benches/clearance.rs): the floor and the paper's stack, 3 x 3 x
/// 10 boxes of 35 x 35 x 20 cm centred at (1.5, 0, 1.0) m, no gap, the first `placed`
/// boxes present; safety distance 5 cm; the payload carried.
fn checker(placed: usize) -> Checker {
    let d = palletizer();
    let acm = AllowedCollisions::from_file(&default_acm_path(&repo("robots/palletizer.urdf")), &d)
        .unwrap();
    let spec = CellSpec {
        file: "test".into(),
        floor: Some(0.0),
        pallet: None,
        conveyor: None,
        obstacles: Vec::new(),
        stack: Some(StackLayout {
            box_size: [0.35, 0.35, 0.2],
            counts: [3, 3, 10],
            center: [1.5, 0.0, 1.0],
            gap: 0.0,
        }),
        safety_distance: SAFETY,
    };
    let robot = RobotShapes::new(&d, Some("payload")).unwrap();
    Checker::new(robot, &acm, spec.build(placed).unwrap(), true)
}

fn kin() -> PalletizerKinematics {
    let d = palletizer();
    PalletizerKinematics::from_description(&d, "tcp", &loops(&d).combined_limit).unwrap()
}

/// A 1 s poly7 move between two configurations sampled every 1 ms (1001 samples).
fn samples(a: &[f64], b: &[f64]) -> (Vec<f64>, Vec<Vec<f64>>) {
    let traj = Poly7::new(a, b, 1.0).unwrap();
    let times: Vec<f64> = (0..=1000).map(|k| k as f64 * 1e-3).collect();
    let thetas = times.iter().map(|&t| traj.at(t).0).collect();
    (times, thetas)
}

/// A move between two tool points (yaw 0).
fn tool_move(k: &PalletizerKinematics, a: [f64; 3], b: [f64; 3]) -> (Vec<f64>, Vec<Vec<f64>>) {
    samples(&k.inverse(a, 0.0).unwrap(), &k.inverse(b, 0.0).unwrap())
}

/// `sweep` agrees with the dense check `dense` (every sample queried) on everything the
/// sweeps promise; a queried sample's values are the dense ones exactly.
fn agree(what: &str, dense: &TrajectoryClearance, sweep: &TrajectoryClearance) {
    assert_eq!(dense.queried, dense.samples.len(), "{what}: dense");
    let m = |t: &TrajectoryClearance| {
        let c = &t.min.clearance;
        (t.min.sample, c.distance, c.body1.clone(), c.body2.clone())
    };
    assert_eq!(m(sweep), m(dense), "{what}: minimum");
    let first = |s: &Option<palletizer_energy::cell::SampleClearance>| {
        s.as_ref().map(|s| {
            let c = &s.clearance;
            let mp = c
                .margin_pair
                .as_ref()
                .map(|p| (p.body1.clone(), p.body2.clone()));
            (s.sample, c.body1.clone(), c.body2.clone(), mp, c.margin)
        })
    };
    assert_eq!(
        first(&sweep.below_safety),
        first(&dense.below_safety),
        "{what}: first violation"
    );
    assert_eq!(
        first(&sweep.below_zero),
        first(&dense.below_zero),
        "{what}: first below zero"
    );
    assert_eq!(sweep.crossings, dense.crossings, "{what}: crossings");
    let dense_violating: Vec<bool> = dense.margins.iter().map(|m| m.unwrap() < 0.0).collect();
    assert_eq!(dense.violating, dense_violating, "{what}: dense violating");
    assert_eq!(sweep.violating, dense_violating, "{what}: violating");
    let min = dense.min.clearance.distance;
    for k in 0..dense.samples.len() {
        let (d, dm) = (dense.samples[k].unwrap(), dense.margins[k].unwrap());
        match sweep.samples[k] {
            Some(c) => {
                assert_eq!(c, d, "{what}: sample {k}");
                assert_eq!(sweep.margins[k], Some(dm), "{what}: sample {k}");
                assert_eq!(sweep.points[k], dense.points[k], "{what}: sample {k}");
            }
            None => {
                assert!(d >= min, "{what}: sample {k} skipped at {d} below {min}");
                assert!(sweep.margins[k].is_none() && sweep.points[k].is_none());
            }
        }
    }
    let queried = sweep.samples.iter().flatten().count();
    assert_eq!(sweep.queried, queried, "{what}");
}

/// Every sample the conservative sweep skips keeps the rule (it queries every
/// violating one).
fn skips_only_keeping(what: &str, dense: &TrajectoryClearance, ca: &TrajectoryClearance) {
    for k in 0..dense.samples.len() {
        if ca.samples[k].is_none() {
            assert!(dense.margins[k].unwrap() >= 0.0, "{what}: sample {k}");
        }
    }
}

/// The three sweeps of one move: (dense, conservative, sparse), each checked.
fn sweeps(what: &str, c: &Checker, times: &[f64], thetas: &[Vec<f64>]) -> [TrajectoryClearance; 3] {
    let dense = c.sweep_dense(times, thetas).unwrap();
    let ca = c.sweep_conservative(times, thetas).unwrap();
    let sparse = c.sweep_sparse(times, thetas).unwrap();
    agree(&format!("{what}, conservative"), &dense, &ca);
    skips_only_keeping(what, &dense, &ca);
    agree(&format!("{what}, sparse"), &dense, &sparse);
    [dense, ca, sparse]
}

/// Through the stack (the benches' `through_stack`: from the conveyor end (0.3, 1.5,
/// 1.1) m to (0.75, -0.6, 1.5) m, the forearm sweeping through the upper layers):
/// the sweeps agree with the dense check, the move violates the rule from one sample
/// on and penetrates, and the sparse sweep leaves violating samples unqueried (fewer
/// queries than the conservative one, which queries all of them).
#[test]
fn the_sweeps_agree_through_the_stack() {
    let c = checker(90);
    let (times, thetas) = tool_move(&kin(), [0.3, 1.5, 1.1], [0.75, -0.6, 1.5]);
    let [dense, ca, sparse] = sweeps("through", &c, &times, &thetas);
    assert!(dense.below_zero.is_some(), "{:?}", dense.crossings);
    assert!(!dense.crossings.is_empty());
    let violating = dense.violating.iter().filter(|&&v| v).count();
    assert!(ca.queried >= violating);
    let skipped = (0..times.len())
        .filter(|&k| sparse.violating[k] && sparse.samples[k].is_none())
        .count();
    assert!(skipped > 0 && sparse.queried < ca.queried);
    eprintln!(
        "through: {violating} violating samples; queries dense {}, conservative {}, sparse {}",
        dense.queried, ca.queried, sparse.queried
    );
}

/// Along the stack: a joint-space arc at tool radius 0.72 m, z = 1.0 m, from yaw -1 to
/// +1 rad, passing the stack's near face (x = 0.975 m) with the wrist within the safety
/// distance but never touching: the rule is violated over one stretch (a crossing in
/// and one out), nothing penetrates; the sweeps agree.
#[test]
fn the_sweeps_agree_along_the_stack() {
    let c = checker(90);
    let (r, z, a) = (0.72, 1.0, 1.0f64);
    let (times, thetas) = tool_move(
        &kin(),
        [r * a.cos(), -r * a.sin(), z],
        [r * a.cos(), r * a.sin(), z],
    );
    let [dense, ..] = sweeps("along", &c, &times, &thetas);
    let min = dense.min.clearance.distance;
    assert!(min > 0.0 && min < SAFETY, "{min}");
    assert!(dense.below_zero.is_none());
    assert_eq!(dense.crossings.len(), 2, "{:?}", dense.crossings);
    assert!(dense.crossings[0].1 && !dense.crossings[1].1);
}

/// Clear of the stack (the benches' `clear` and `clear_min_at_start`): no sample
/// violates the rule; the minimum is found where it is (at the end; at the start).
#[test]
fn the_sweeps_agree_clear_of_the_stack() {
    let (c, k) = (checker(90), kin());
    for (what, goal, at) in [
        ("clear", [1.0, 0.9, 1.0], 1000),
        ("clear_min_at_start", [0.4, 0.9, 1.0], 0),
    ] {
        let (times, thetas) = tool_move(&k, [0.3, 1.5, 1.1], goal);
        let [dense, _, sparse] = sweeps(what, &c, &times, &thetas);
        assert!(dense.crossings.is_empty() && dense.min.clearance.distance > SAFETY);
        assert_eq!(dense.min.sample, at, "{what}");
        assert!(sparse.queried < dense.queried, "{what}");
    }
}

/// Seeded random family: poly7 moves between random configurations whose ends clear the
/// floor by 0.1 m, against the full stack, its first layer and the bare floor. Some
/// runs collide and some do not (so both branches are exercised).
#[test]
fn the_sweeps_agree_on_random_moves() {
    let d = palletizer();
    let checkers = [checker(90), checker(9), checker(0)];
    let mut rng = SplitMix64::new(2026);
    let free = |rng: &mut SplitMix64| loop {
        let th = random_config(rng, &d);
        if checkers[2].clearance(&th).distance > 0.1 {
            return th;
        }
    };
    let (mut colliding, mut clean, mut q) = (0, 0, [0; 3]);
    for m in 0..8 {
        let (a, b) = (free(&mut rng), free(&mut rng));
        let (times, thetas) = samples(&a, &b);
        for (i, c) in checkers.iter().enumerate() {
            let s = sweeps(&format!("move {m}, checker {i}"), c, &times, &thetas);
            colliding += usize::from(s[0].below_zero.is_some());
            clean += usize::from(s[0].crossings.is_empty());
            for (qk, sk) in q.iter_mut().zip(&s) {
                *qk += sk.queried;
            }
        }
    }
    assert!(
        colliding >= 1 && clean >= 1,
        "{colliding} collide, {clean} clean"
    );
    assert!(q[2] <= q[1] && q[1] < q[0], "queries {q:?}");
    eprintln!(
        "{colliding} of 24 runs collide, {clean} clean; queries dense/conservative/sparse {q:?}"
    );
}

/// Holds: a move with the robot stopping at its closest sample for 40 samples, so 41
/// samples share the minimum exactly; every sweep reports the first of them, as the
/// dense check does. Along the stack (the minimum below the safety distance: every
/// sweep queries it in its forward pass), and clear of it (the `clear` move there and
/// back twice as fast, held at its far end: the minimum, 12 cm, is found by the branch
/// and bound).
#[test]
fn a_hold_at_the_minimum_reports_its_first_sample() {
    let (c, k) = (checker(90), kin());
    let (r, z, a) = (0.72, 1.0, 1.0f64);
    let along = tool_move(
        &k,
        [r * a.cos(), -r * a.sin(), z],
        [r * a.cos(), r * a.sin(), z],
    )
    .1;
    let mut clear = tool_move(&k, [0.3, 1.5, 1.1], [1.0, 0.9, 1.0]).1;
    // back twice as fast (every other sample), so the hold is not midway
    let back: Vec<Vec<f64>> = clear.iter().rev().skip(2).step_by(2).cloned().collect();
    clear.extend(back);
    for (what, thetas) in [("along", along), ("clear", clear)] {
        let times: Vec<f64> = (0..thetas.len()).map(|k| k as f64 * 1e-3).collect();
        let m = c.sweep_dense(&times, &thetas).unwrap().min.sample;
        let mut held = thetas[..=m].to_vec();
        held.extend(vec![thetas[m].clone(); 40]);
        held.extend(thetas[m + 1..].iter().cloned());
        let times: Vec<f64> = (0..held.len()).map(|k| k as f64 * 1e-3).collect();
        let [dense, ..] = sweeps(what, &c, &times, &held);
        assert_eq!(dense.min.sample, m, "{what}");
        assert_eq!(dense.samples[m], dense.samples[m + 40], "{what}");
    }
}
