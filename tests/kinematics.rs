//! Kinematics of the shipped palletizer: the paper's angle convention, closure of both
//! parallelograms, the closed-form IK and its distinct errors.

mod common;
use common::*;
use palletizer_energy::kinematics::{IkError, PalletizerKinematics, closure_errors, link_poses};
use palletizer_energy::palletizer::table1::{L1, L2, S1, S2};
use palletizer_energy::rng::SplitMix64;

fn kin() -> (
    palletizer_energy::description::Description,
    PalletizerKinematics,
) {
    let d = palletizer();
    let s = loops(&d);
    let k = PalletizerKinematics::from_description(&d, "tcp", &s.combined_limit).unwrap();
    (d, k)
}

/// NOTES.md: the wrist is at reach s1 + l1 cos th2 - l2 cos th3 and height
/// s2 + l1 sin th2 - l2 sin th3 in the arm plane turned by th1.
#[test]
fn wrist_follows_the_papers_angle_convention() {
    let d = palletizer();
    let w = d.link_index("wrist_end").unwrap();
    let mut rng = SplitMix64::new(1);
    for _ in 0..100 {
        let th = random_config(&mut rng, &d);
        let p = link_poses(&d, &th)[w].translation.vector;
        let r = S1 + L1 * th[1].cos() - L2 * th[2].cos();
        let z = S2 + L1 * th[1].sin() - L2 * th[2].sin();
        let expect = [r * th[0].cos(), r * th[0].sin(), z];
        for i in 0..3 {
            assert!(
                (p[i] - expect[i]).abs() < 1e-12,
                "{th:?}: {p:?} vs {expect:?}"
            );
        }
        // the flange stays level and turns only with theta1 + theta4
        let f = link_poses(&d, &th)[d.link_index("flange").unwrap()];
        let z_axis = f.rotation * nalgebra::Vector3::z();
        assert!((z_axis.z - 1.0).abs() < 1e-12);
    }
}

#[test]
fn both_parallelograms_stay_closed() {
    let d = palletizer();
    let s = loops(&d);
    let mut rng = SplitMix64::new(2);
    for _ in 0..1000 {
        let th = random_config(&mut rng, &d);
        for (c, e) in s
            .closure
            .iter()
            .zip(closure_errors(&d, &s.closure, &th).unwrap())
        {
            assert!(e < 1e-9, "{}: {e:.3e} m at {th:?}", c.name);
        }
    }
}

#[test]
fn inverse_kinematics_inverts_forward_kinematics_across_the_workspace() {
    let (d, k) = kin();
    let tcp = d.link_index("tcp").unwrap();
    let mut rng = SplitMix64::new(3);
    let mut n = 0;
    while n < 2000 {
        let th = random_config(&mut rng, &d);
        let p = link_poses(&d, &th)[tcp].translation.vector;
        match k.inverse([p.x, p.y, p.z], th[3]) {
            Ok(sol) => {
                for i in 0..4 {
                    assert!((sol[i] - th[i]).abs() < 1e-9, "{th:?} -> {sol:?}");
                }
                n += 1;
            }
            // only configurations within the singular tolerance of full reach may fail
            Err(IkError::Singular { .. }) => {}
            Err(e) => panic!("{th:?}: {e}"),
        }
    }
}

#[test]
fn ik_errors_are_distinct_and_name_the_point() {
    let (_, k) = kin();
    let (_, max_reach) = k.reach();
    // far away
    let e = k.inverse([5.0, 0.0, 1.0], 0.0).unwrap_err();
    assert!(matches!(e, IkError::Unreachable { .. }), "{e}");
    assert!(e.to_string().contains("5.0000"));
    // exactly at full reach (stretched arm, theta2 = theta3 - pi = 0.5)
    let th2: f64 = 0.5;
    let r = k.c[0] + max_reach * th2.cos();
    let z = k.c[1] + max_reach * th2.sin();
    let e = k.inverse([r, 0.0, z], 0.0).unwrap_err();
    assert!(matches!(e, IkError::Singular { .. }), "{e}");
    // on the waist axis
    let e = k.inverse([0.0, 0.0, 1.0], 0.0).unwrap_err();
    assert!(matches!(e, IkError::OnAxis { .. }), "{e}");
    // reachable by the arm, but the wrist 1.9 m from the shoulder at 60 deg elevation
    // needs the forearm about 55 deg up: beyond joint 3's 220 deg
    let w = [
        k.shoulder[0] + 1.9 * 60f64.to_radians().cos(),
        k.shoulder[1] + 1.9 * 60f64.to_radians().sin(),
    ];
    let tool_drop = k.c[1] - k.shoulder[1];
    let e = k.inverse([w[0], 0.0, w[1] + tool_drop], 0.0).unwrap_err();
    assert!(
        matches!(e, IkError::JointLimit { ref joint, .. } if joint == "joint3"),
        "{e}"
    );
    // behind the robot: theta1 = 180 deg is beyond joint 1's +-165 deg
    let e = k.inverse([-1.2, 0.0, 1.0], 0.0).unwrap_err();
    assert!(
        matches!(e, IkError::JointLimit { ref joint, .. } if joint == "joint1"),
        "{e}"
    );
    // theta4 outside +-300 deg
    let e = k.inverse([1.5, 0.0, 1.0], 7.0).unwrap_err();
    assert!(
        matches!(e, IkError::JointLimit { ref joint, .. } if joint == "joint4"),
        "{e}"
    );
}

/// The flange's yaw is theta1 + theta4 (`kinematics::flange_yaw`): the payload link's x
/// axis from the full forward kinematics points at that angle in the horizontal plane
/// and its z axis stays vertical, over random configurations; `inverse_yaw` returns
/// theta4 = yaw - theta1 with the same tool point as `inverse`, and refuses a yaw that
/// puts theta4 beyond its limits, naming the joint.
#[test]
fn the_flange_yaw_is_theta1_plus_theta4() {
    use palletizer_energy::kinematics::{IkError, PalletizerKinematics, flange_yaw, link_poses};
    let d = palletizer();
    let l = loops(&d);
    let payload = d.link_index("payload").unwrap();
    let mut rng = palletizer_energy::rng::SplitMix64::new(5);
    for _ in 0..100 {
        let th = random_config(&mut rng, &d);
        let r = link_poses(&d, &th)[payload].rotation;
        let x = r * nalgebra::Vector3::x();
        let z = r * nalgebra::Vector3::z();
        assert!((z.z - 1.0).abs() < 1e-9, "flange not level: {z:?}");
        let yaw = flange_yaw(&th);
        assert!((x.x - yaw.cos()).abs() < 1e-9 && (x.y - yaw.sin()).abs() < 1e-9);
    }
    let kin = PalletizerKinematics::from_description(&d, "tcp", &l.combined_limit).unwrap();
    let p = [1.2, 0.8, 0.9];
    let a = kin.inverse(p, 0.0).unwrap();
    let b = kin.inverse_yaw(p, 0.25).unwrap();
    assert_eq!(&a[..3], &b[..3]);
    assert!((b[3] - (0.25 - a[0])).abs() < 1e-15 && (flange_yaw(&b) - 0.25).abs() < 1e-15);
    match kin.inverse_yaw(p, a[0] + 5.5) {
        Err(IkError::JointLimit { joint, .. }) => assert_eq!(joint, "joint4"),
        other => panic!("{other:?}"),
    }
}
