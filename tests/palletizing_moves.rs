//! The baselines' three-segment move (src/palletizing_moves.rs): the tool moves
//! vertically in the lift and the approach (its horizontal position held to IK
//! precision, against the closed-form forward kinematics), the box's yaw is kept, the
//! move stops at the via points, position, velocity and acceleration are continuous
//! there and agree with finite differences of the sampled angles everywhere, the
//! segment times follow the stated rule and add up to the task's duration, and bad
//! input is a typed error naming the key.

mod common;
use common::*;
use palletizer_energy::kinematics::{PalletizerKinematics, flange_yaw};
use palletizer_energy::palletizing_moves::{
    DEFAULT_VERTICAL_SPEED, MoveError, MoveSpec, Segment, ThreeSegmentMove, TransferProfile,
};
use palletizer_energy::trajectory::{Poly7, Trajectory};

fn kin() -> PalletizerKinematics {
    let d = palletizer();
    PalletizerKinematics::from_description(&d, "tcp", &loops(&d).combined_limit).unwrap()
}

/// From the conveyor's end to the top of a layer-2 box: lift and approach 0.3 m, 3 s.
fn spec(transfer: TransferProfile) -> MoveSpec {
    MoveSpec {
        pick: [0.3, -1.3, 0.9],
        place: [1.5, 0.0, 0.55],
        pick_yaw: 0.2,
        place_yaw: 0.0,
        lift: 0.3,
        approach: 0.3,
        duration: 3.0,
        vertical_speed: DEFAULT_VERTICAL_SPEED,
        transfer,
    }
}

const TRAPEZOID: TransferProfile = TransferProfile::Trapezoid {
    accel_fraction: 0.25,
};

/// The rule: each vertical segment takes (35/16) L / v = 0.65625 s for 0.3 m at 1 m/s;
/// the transfer the rest of the 3 s; the segments in order.
#[test]
fn segment_times_follow_the_rule_and_add_up_to_the_duration() {
    let k = kin();
    for tp in [TransferProfile::Poly7, TRAPEZOID] {
        let m = ThreeSegmentMove::new(&k, &spec(tp)).unwrap();
        let (t1, t2) = m.segment_times();
        assert!((t1 - 0.65625).abs() < 1e-15, "{t1}");
        assert!((3.0 - t2 - 0.65625).abs() < 1e-12, "{t2}");
        assert!((m.duration() - 3.0).abs() < 1e-12);
        assert_eq!(m.segment(0.0), Segment::Lift);
        assert_eq!(m.segment(t1 - 1e-9), Segment::Lift);
        assert_eq!(m.segment(t1), Segment::Transfer);
        assert_eq!(m.segment(t2), Segment::Approach);
        assert_eq!(m.segment(3.0), Segment::Approach);
        // the ends: the pick and the place, with their yaws
        let (q0, _, _) = m.at(0.0);
        let (q1, _, _) = m.at(3.0);
        let (p0, p1) = (k.tool_position(&q0), k.tool_position(&q1));
        for a in 0..3 {
            assert!((p0[a] - spec(tp).pick[a]).abs() < 1e-9);
            assert!((p1[a] - spec(tp).place[a]).abs() < 1e-9);
        }
        assert!((flange_yaw(&q0) - 0.2).abs() < 1e-12 && flange_yaw(&q1).abs() < 1e-12);
    }
    // no lift: the move starts with the transfer
    let mut s = spec(TransferProfile::Poly7);
    s.lift = 0.0;
    let m = ThreeSegmentMove::new(&k, &s).unwrap();
    assert_eq!(m.segment_times().0, 0.0);
    assert_eq!(m.segment(0.0), Segment::Transfer);
}

/// At every 1 ms sample of the lift and the approach the tool point (closed-form
/// forward kinematics of the angles) stays on its vertical line to 1e-9 m, its height
/// follows the poly7 law, and the box keeps its yaw; the angles' rates move the tool
/// vertically only (the kinematics' tool velocity), at the poly7's speed.
#[test]
fn the_vertical_segments_are_vertical_lines_to_ik_precision() {
    let k = kin();
    let m = ThreeSegmentMove::new(&k, &spec(TransferProfile::Poly7)).unwrap();
    let (t1, t2) = m.segment_times();
    let sp = spec(TransferProfile::Poly7);
    let mut worst: f64 = 0.0;
    for i in 0..=3000 {
        let t = i as f64 * 1e-3;
        let (start, dz, t0, len, yaw) = match m.segment(t) {
            Segment::Lift => (sp.pick, 0.3, 0.0, t1, sp.pick_yaw),
            Segment::Approach => (
                [sp.place[0], sp.place[1], sp.place[2] + 0.3],
                -0.3,
                t2,
                3.0 - t2,
                sp.place_yaw,
            ),
            Segment::Transfer => continue,
        };
        let (q, dq, _) = m.at(t);
        let p = k.tool_position(&q);
        let [s, ds, _, _] = Poly7::profile((t - t0) / len);
        let h = ((p[0] - start[0]).powi(2) + (p[1] - start[1]).powi(2)).sqrt();
        worst = worst.max(h);
        assert!(h < 1e-9, "t = {t}: horizontal deviation {h} m");
        assert!((p[2] - (start[2] + dz * s)).abs() < 1e-9, "t = {t}");
        assert!((flange_yaw(&q) - yaw).abs() < 1e-12);
        let v = k.tool_velocity(&q, &dq);
        assert!(v[0].abs() < 1e-9 && v[1].abs() < 1e-9, "t = {t}: {v:?}");
        assert!((v[2] - dz * ds / len).abs() < 1e-9, "t = {t}: {v:?}");
    }
    eprintln!("worst horizontal deviation {worst:.2e} m");
}

/// Finite differences of the sampled angles (step 1e-4 s) against the move's rates and
/// accelerations at every 1 ms sample and at the via points themselves, where both are
/// zero: tolerances 1e-6 rad/s and 1e-4 rad/s^2 (the central differences' truncation
/// errors, h^2/6 q''' and h^2/12 q'''', with |q'''| and |q''''| of a few hundred rad/s^3
/// and 1e4 rad/s^4 here, are below 1e-6 and 1e-5; round-off of the second difference
/// is 1e-16 / 1e-8 = 1e-8). The trapezoid's acceleration jumps at its corners (the via
/// points among them, by design): its accelerations are compared away from them, and
/// its rates across them with the tolerance widened by the jump's effect on the
/// central difference (h max|a| / 2).
#[test]
fn the_move_is_continuous_and_stops_at_the_via_points() {
    let k = kin();
    let h = 1e-4;
    for tp in [TransferProfile::Poly7, TRAPEZOID] {
        let m = ThreeSegmentMove::new(&k, &spec(tp)).unwrap();
        let (t1, t2) = m.segment_times();
        let corners = [t1, t1 + 0.25 * (t2 - t1), t2 - 0.25 * (t2 - t1), t2];
        let mut times: Vec<f64> = (1..3000).map(|i| i as f64 * 1e-3).collect();
        times.extend([t1, t2]);
        for &t in &times {
            let (q, dq, ddq) = m.at(t);
            let (qp, _, ap) = m.at(t + h);
            let (qm, _, am) = m.at(t - h);
            let near_corner = corners.iter().any(|c| (t - c).abs() <= h);
            for j in 0..4 {
                let v = (qp[j] - qm[j]) / (2.0 * h);
                let a = (qp[j] - 2.0 * q[j] + qm[j]) / (h * h);
                // across an acceleration jump the central difference is the mean rate
                // over [t - h, t + h]: off by at most h max|a| / 2
                let jump = if near_corner && tp != TransferProfile::Poly7 {
                    h * ap[j].abs().max(am[j].abs()).max(ddq[j].abs()) / 2.0
                } else {
                    0.0
                };
                assert!(
                    (v - dq[j]).abs() < 1e-6 + jump,
                    "{tp:?}, t = {t}, joint {j}: rate {} vs finite difference {v}",
                    dq[j]
                );
                if tp == TransferProfile::Poly7 || !near_corner {
                    assert!(
                        (a - ddq[j]).abs() < 1e-4,
                        "{tp:?}, t = {t}, joint {j}: acceleration {} vs finite difference {a}",
                        ddq[j]
                    );
                }
            }
        }
        // at rest at both via points (and at the ends)
        for t in [0.0, t1, t2, 3.0] {
            let (_, dq, ddq) = m.at(t);
            assert!(
                dq.iter().all(|x| x.abs() < 1e-12),
                "{tp:?}, t = {t}: {dq:?}"
            );
            if tp == TransferProfile::Poly7 {
                assert!(ddq.iter().all(|x| x.abs() < 1e-9), "t = {t}: {ddq:?}");
            }
        }
        // the via points' positions from both sides
        for t in [t1, t2] {
            let (a, _, _) = m.at(t - 1e-9);
            let (b, _, _) = m.at(t + 1e-9);
            for j in 0..4 {
                assert!((a[j] - b[j]).abs() < 1e-8, "{tp:?}, t = {t}");
            }
        }
    }
}

/// Bad input: a negative lift, vertical segments longer than the task allows, an
/// approach line that leaves the workspace, a bad acceleration fraction, a
/// non-positive duration: each a typed error naming the key.
#[test]
fn bad_input_is_a_typed_error_naming_the_key() {
    let k = kin();
    let key_of = |s: &MoveSpec| match ThreeSegmentMove::new(&k, s).unwrap_err() {
        MoveError::Negative { key, .. }
        | MoveError::NonPositive { key, .. }
        | MoveError::NotFinite { key }
        | MoveError::TooLong { key, .. }
        | MoveError::Ik { key, .. }
        | MoveError::Transfer { key, .. } => key,
    };
    let mut s = spec(TransferProfile::Poly7);
    s.lift = -0.1;
    assert_eq!(key_of(&s), "lift");
    let e = ThreeSegmentMove::new(&k, &s).unwrap_err().to_string();
    assert!(e.contains("'lift'") && e.contains("-0.1"), "{e}");
    // 1.5 m at 1 m/s take 3.28 s > 3 s
    let mut s = spec(TransferProfile::Poly7);
    s.lift = 1.5;
    assert_eq!(key_of(&s), "lift");
    // together longer than the task: 2 x 0.7 m take 3.06 s; named by the approach
    let mut s = spec(TransferProfile::Poly7);
    (s.lift, s.approach) = (0.7, 0.7);
    assert_eq!(key_of(&s), "approach");
    // from 1.5 m above a place at 2.3 m radius the wrist is out of reach
    let mut s = spec(TransferProfile::Poly7);
    (s.place, s.approach, s.duration) = ([2.3, 0.0, 0.3], 1.5, 10.0);
    assert_eq!(key_of(&s), "approach");
    assert!(matches!(
        ThreeSegmentMove::new(&k, &s).unwrap_err(),
        MoveError::Ik { .. }
    ));
    let mut s = spec(TransferProfile::Trapezoid {
        accel_fraction: 0.7,
    });
    assert_eq!(key_of(&s), "accel_fraction");
    s.transfer = TransferProfile::Poly7;
    s.duration = 0.0;
    assert_eq!(key_of(&s), "duration");
    s.duration = 3.0;
    s.vertical_speed = f64::NAN;
    assert_eq!(key_of(&s), "vertical_speed");
    s.vertical_speed = 1.0;
    s.pick[1] = f64::INFINITY;
    assert_eq!(key_of(&s), "pick");
}

/// `PalletizerKinematics::vertical_state` (the baselines' and the energy-optimal moves'
/// vertical segments) against central differences of the closed-form IK along the line:
/// for a height law `z(t) = a t^2 + b t^3 + c t^4` the angles at `t +- h` (h = 1e-5 s)
/// give the rates, the rates the accelerations, the accelerations the jerks. Truncation
/// `h^2 M / 6` with the next derivatives of order 1e2 rad/s^k: about 2e-9; rounding of
/// the differenced rates about `1e-16 * 10 / 1e-5 = 1e-10`; tolerance 1e-6 relative to
/// the larger of the derivative and 1. Joints 1 and 4 stay at rest.
#[test]
fn vertical_state_matches_differences_of_the_ik() {
    let k = kin();
    let point = [1.2, 0.4, 0.9];
    let law = |t: f64| {
        let (a, b, c) = (0.8, -1.5, 2.0);
        [
            a * t * t + b * t.powi(3) + c * t.powi(4),
            2.0 * a * t + 3.0 * b * t * t + 4.0 * c * t.powi(3),
            2.0 * a + 6.0 * b * t + 12.0 * c * t * t,
            6.0 * b + 24.0 * c * t,
        ]
    };
    let st = |t: f64| k.vertical_state(point, 0.3, law(t)).unwrap();
    let h = 1e-5;
    for t in [0.0, 0.1, 0.25, 0.4] {
        let (m, c, p) = (st(t - h), st(t), st(t + h));
        for j in 0..4 {
            for r in 0..3 {
                let fd = (p[j][r] - m[j][r]) / (2.0 * h);
                let an = c[j][r + 1];
                assert!(
                    (fd - an).abs() <= 1e-6 * an.abs().max(1.0),
                    "t {t}: joint {j} derivative {}: {an} vs {fd}",
                    r + 1
                );
            }
        }
        assert_eq!(c[0][1..], [0.0; 3]);
        assert_eq!(c[3][1..], [0.0; 3]);
        // the point is on the line
        let q = k.tool_position(&[c[0][0], c[1][0], c[2][0], c[3][0]]);
        assert!((q[0] - point[0]).hypot(q[1] - point[1]) < 1e-12);
        assert!((q[2] - point[2] - law(t)[0]).abs() < 1e-12);
    }
}
