//! The prototype's enforced joint limits (rapier joint limits on the active joints'
//! URDF limits, `VpmSettings::joint_limits`): a move built to drive joint 2 past its
//! upper limit (130 deg) stops at it, the hit is reported with the joint, the time and
//! the value, and the energy balance says that the limit's work is not measured; a
//! move that stays inside every limit is not changed by the limits at all.

mod common;
use common::*;
use palletizer_energy::trajectory::{Poly7, Trajectory};
use palletizer_energy::virtual_prototype::*;

const OUT_DT: f64 = 1e-3;

/// Joint 2 from 1.9 rad to 0.011 rad past its upper limit (2.2689 rad) in 1 s, poly7;
/// the other joints move too, inside their limits (theta3 - theta2 stays in
/// [1.12, 1.3] rad, inside the parallelogram's [0.785, 3.14]).
fn past_the_limit() -> (Poly7, f64) {
    let d = palletizer();
    let upper = d.joints[d.joint_index("joint2").unwrap()].upper;
    let start = [0.3, 1.9, 3.2, 0.0];
    let goal = [0.0, upper + 0.011, 3.4, 0.5];
    (Poly7::new(&start, &goal, 1.0).unwrap(), upper)
}

fn run(plan: &dyn Trajectory, limits: bool) -> VpmRecord {
    let d = palletizer();
    let dr = drives(&d);
    let s = VpmSettings {
        friction: false,
        joint_limits: limits,
        ..VpmSettings::default()
    };
    let mut vpm = VirtualPrototype::new(&d, &dr, &s).unwrap();
    vpm.simulate(plan, &DriveMode::PrescribedMotor, 1.2)
        .unwrap()
}

/// Without the limits, the link goes past the limit (the reference run); with them, it
/// stops at the limit: its measured angle stays within 1e-3 rad of it (rapier's limit
/// row acts once the angle has crossed, with a position bias; measured 7.7e-5 rad at
/// the impact, two short bounces, then resting against the stop 8e-8 rad past it), while the unlimited run goes 0.009-0.013 rad past it (the
/// plan's 0.011 rad plus or minus the reducer's deflection; measured 0.01138 rad). The hit: joint 2 (index 1), at its upper
/// limit, first at the sample at which the unlimited run first crossed it (the two runs
/// are the same up to there: an inactive limit row applies no impulse), lasting to the
/// end of the run (the motor holds the link against the stop). The balance flags the
/// unmeasured work; the unlimited run's does not.
#[test]
fn a_move_past_a_limit_stops_there_and_the_hit_is_reported() {
    let (plan, upper) = past_the_limit();
    let free = run(&plan, false);
    let stopped = run(&plan, true);
    let th = |r: &VpmRecord| r.series(|s| &s.theta_l, 1);
    let (tf, ts) = (th(&free), th(&stopped));
    let free_peak = tf.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    assert!(
        (0.009..0.013).contains(&(free_peak - upper)),
        "unlimited: {} rad past the limit",
        free_peak - upper
    );
    let stopped_peak = ts.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    eprintln!(
        "measured: unlimited {:.3e} rad past, limited {:.3e} rad past; hits {:?}",
        free_peak - upper,
        stopped_peak - upper,
        stopped.summary.position_limit_hits
    );
    assert!(
        stopped_peak - upper < 1e-3,
        "limited: {} rad past the limit",
        stopped_peak - upper
    );
    let first_cross = tf.iter().position(|x| *x > upper).unwrap();
    assert!(free.summary.position_limit_hits.is_empty());
    assert!(!free.summary.energy.limits_hit);
    let hits = &stopped.summary.position_limit_hits;
    assert!(!hits.is_empty(), "no hit reported");
    let h = &hits[0];
    assert_eq!(h.joint, 1);
    assert_eq!(h.limit, upper);
    let t_first = first_cross as f64 * OUT_DT;
    assert!(
        (h.start - t_first).abs() < 0.5 * OUT_DT,
        "hit at {} s, unlimited run crossed at {t_first} s",
        h.start
    );
    assert!(h.peak > 0.0 && h.peak < 1e-3 && (h.peak - (stopped_peak - upper)).abs() < 1e-15);
    let last = stopped.samples.last().unwrap().time;
    let covered: f64 = hits.iter().map(|x| x.duration).sum();
    assert!(
        covered > 0.5 * (last - h.start),
        "hits {hits:?} cover {covered} s of {} s",
        last - h.start
    );
    assert!(hits.iter().all(|x| x.joint == 1 && x.limit == upper));
    assert!(stopped.summary.energy.limits_hit);
}

/// A move inside every limit (door_velocity's ends, poly7) is the same with and without
/// the limits, sample for sample: an inactive limit row applies no impulse.
#[test]
fn limits_that_are_not_reached_change_nothing() {
    let plan = Poly7::new(
        &[1.3734, 1.3044, 2.9946, 0.0],
        &[0.0, 0.8288, 2.1894, 0.0],
        1.5,
    )
    .unwrap();
    let a = run(&plan, false);
    let b = run(&plan, true);
    assert!(b.summary.position_limit_hits.is_empty());
    assert!(!b.summary.energy.limits_hit);
    for (x, y) in a.samples.iter().zip(&b.samples) {
        assert_eq!(x.theta_l, y.theta_l);
        assert_eq!(x.spring_torque, y.spring_torque);
    }
}
