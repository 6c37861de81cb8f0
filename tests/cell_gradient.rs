//! The clearance gradient (src/cell/gradient.rs): d(distance)/d(theta) against closed
//! forms (a sphere on a three-link arm with a mimic joint above a floor plane; the
//! palletizer's level payload box above the floor, whose gradient is the tool's
//! vertical velocity per unit rate from the closed-form kinematics) and against central
//! finite differences of the signed distance at seeded random poses, in separation, in
//! penetration and for link-link pairs.

mod common;
use common::*;
use palletizer_energy::cell::acm::default_acm_path;
use palletizer_energy::cell::{
    AllowedCollisions, CellSpec, Checker, ContactSet, PairKind, RobotShapes, StackLayout,
};
use palletizer_energy::description::Description;
use palletizer_energy::kinematics::PalletizerKinematics;
use palletizer_energy::rng::SplitMix64;
use std::collections::BTreeMap;

fn empty_acm() -> AllowedCollisions {
    AllowedCollisions {
        pairs: BTreeMap::new(),
        samples: 0,
        seed: 0,
    }
}

fn shipped_acm() -> AllowedCollisions {
    let d = palletizer();
    AllowedCollisions::from_file(&default_acm_path(&repo("robots/palletizer.urdf")), &d).unwrap()
}

fn cell(floor: Option<f64>, stack: Option<StackLayout>) -> CellSpec {
    CellSpec {
        file: "test".into(),
        floor,
        pallet: None,
        conveyor: None,
        obstacles: Vec::new(),
        stack,
        safety_distance: 0.05,
    }
}

// ---------------------------------------------------------------- closed forms

/// Three links turning about the horizontal -y axis (positive angles raise the arm), the
/// second joint a mimic of the first (`q2 = -0.5 theta1 + 0.3`), a sphere of radius r at
/// the end of link 3, at height `H` above the floor at rest.
const ARM: &str = r#"<robot name="arm">
  <link name="base"/>
  <link name="l1"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l2"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l3"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0.4 0 0"/><geometry><sphere radius="0.1"/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 1.0"/><axis xyz="0 -1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.7 0 0"/><axis xyz="0 -1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/><mimic joint="j1" multiplier="-0.5" offset="0.3"/></joint>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0.5 0 0"/><axis xyz="0 -1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
</robot>"#;

/// The sphere's centre height is `1.0 + 0.7 sin a1 + 0.5 sin(a1 + a2) + 0.4 sin(a1 + a2 + a3)`
/// with `a1 = theta1, a2 = -0.5 theta1 + 0.3, a3 = theta2`; the distance to the floor is
/// that minus 0.1 (negative: the sphere sunk into the floor), and its gradient is the
/// derivative of the height: the mimic's coefficient enters as `d(a1 + a2)/d theta1 = 0.5`.
#[test]
fn sphere_on_a_mimic_arm_against_the_floor_matches_the_closed_form() {
    let d = Description::from_urdf_str(ARM, "arm.urdf").unwrap();
    let robot = RobotShapes::new(&d, None).unwrap();
    let spec = cell(Some(0.0), None);
    let checker = Checker::new(robot, &empty_acm(), spec.build(0).unwrap(), false);
    let mut rng = SplitMix64::new(11);
    let (mut above, mut below) = (0, 0);
    for _ in 0..300 {
        let th = [rng.range(-2.5, 2.5), rng.range(-2.5, 2.5)];
        let (a1, a12) = (th[0], 0.5 * th[0] + 0.3);
        let a123 = a12 + th[1];
        let z = 1.0 + 0.7 * a1.sin() + 0.5 * a12.sin() + 0.4 * a123.sin();
        let want = [
            0.7 * a1.cos() + 0.5 * 0.5 * a12.cos() + 0.5 * 0.4 * a123.cos(),
            0.4 * a123.cos(),
        ];
        let g = checker.gradient(&th, &ContactSet::none());
        let c = &g.clearance;
        assert!((c.distance - (z - 0.1)).abs() < 1e-9, "{th:?}: {c:?}");
        for k in 0..2 {
            assert!(
                (g.distance_gradient[k] - want[k]).abs() < 1e-9,
                "{th:?}: {:?} vs {want:?}",
                g.distance_gradient
            );
        }
        // the normal is the floor's, upward
        let n = c.margin_pair.as_ref().unwrap().normal;
        assert!((n[2] - 1.0).abs() < 1e-9, "{n:?}");
        // one margin pair, required = the safety distance
        assert_eq!(g.margin_gradient, g.distance_gradient);
        assert!((c.margin - (z - 0.1 - 0.05)).abs() < 1e-9);
        if z > 0.1 { above += 1 } else { below += 1 }
    }
    assert!(above > 100 && below > 20, "{above} above, {below} sunk");
}

/// The palletizer's payload box hangs level below the flange (the parallelogram keeps
/// it so), so against the floor its distance gradient is the tool point's vertical
/// velocity per unit rate: `(0, l1 cos theta2, -l2 cos theta3, 0)` from the closed-form
/// kinematics, independent of which point of the bottom face parry returns.
#[test]
fn level_payload_above_the_floor_has_the_tools_vertical_velocity_as_gradient() {
    let d = palletizer();
    let kin = PalletizerKinematics::from_description(&d, "tcp", &loops(&d).combined_limit).unwrap();
    let robot = RobotShapes::new(&d, Some("payload")).unwrap();
    let spec = cell(Some(0.0), None);
    let checker = Checker::new(robot, &shipped_acm(), spec.build(0).unwrap(), true);
    let mut rng = SplitMix64::new(23);
    let mut tested = 0;
    for _ in 0..400 {
        let p = [
            rng.range(0.9, 2.0),
            rng.range(-1.0, 1.0),
            rng.range(0.15, 0.6),
        ];
        let Ok(th) = kin.inverse_yaw(p, rng.range(-0.5, 0.5)) else {
            continue;
        };
        let g = checker.gradient(&th, &ContactSet::none());
        let c = &g.clearance;
        if c.body1 != "payload" || c.body2 != "floor" {
            continue;
        }
        // the box's bottom is 0.2 m below the tool point (its top face at the tcp)
        assert!((c.distance - (p[2] - 0.2)).abs() < 1e-6, "{p:?}: {c:?}");
        for k in 0..4 {
            let mut rate = [0.0; 4];
            rate[k] = 1.0;
            let vz = kin.tool_velocity(&th, &rate)[2];
            assert!(
                (g.distance_gradient[k] - vz).abs() < 1e-9,
                "{p:?}, theta{}: {} vs {vz}",
                k + 1,
                g.distance_gradient[k]
            );
        }
        tested += 1;
    }
    assert!(tested > 100, "only {tested} poses with the payload closest");
}

// ---------------------------------------------------------------- finite differences

/// Central differences of the signed distance, step `H` rad, at one pose: the gradient
/// component k is compared where the closest pair (both bodies) is the same at +H, -H
/// and the pose, and where the one-sided differences agree within `KINK` m/rad (no kink
/// of the distance, e.g. a witness feature switching inside the same pair, within the
/// step). Returns the number of components compared, or None when skipped.
const H: f64 = 1e-6;
const KINK: f64 = 1e-4;

fn fd_compare(checker: &Checker, th: &[f64; 4], tol: f64, worst: &mut f64) -> (usize, usize) {
    let g = checker.gradient(th, &ContactSet::none());
    let c0 = &g.clearance;
    let (mut compared, mut skipped) = (0, 0);
    for k in 0..4 {
        let (mut p, mut m) = (*th, *th);
        p[k] += H;
        m[k] -= H;
        let (cp, cm) = (checker.clearance(&p), checker.clearance(&m));
        let same =
            |c: &palletizer_energy::cell::PoseClearance| c.body1 == c0.body1 && c.body2 == c0.body2;
        let fwd = (cp.distance - c0.distance) / H;
        let bwd = (c0.distance - cm.distance) / H;
        if !(same(&cp) && same(&cm)) || (fwd - bwd).abs() > KINK {
            skipped += 1;
            continue;
        }
        let fd = (cp.distance - cm.distance) / (2.0 * H);
        *worst = worst.max((fd - g.distance_gradient[k]).abs());
        assert!(
            (fd - g.distance_gradient[k]).abs() < tol,
            "theta {th:?}, component {k}: finite difference {fd} vs gradient {} ({} / {}, distance {})",
            g.distance_gradient[k],
            c0.body1,
            c0.body2,
            c0.distance
        );
        compared += 1;
    }
    (compared, skipped)
}

/// Seeded random configurations against the paper's stack (90 boxes) and the floor:
/// separated and penetrating robot-cell pairs; and with no cell at all, the closest
/// link-link pair (separated or penetrating). Tolerance 1e-6 m/rad: the central
/// difference's truncation error is ~H^2 times the third derivative (far below), its
/// round-off ~1e-16 m / 1e-6 rad = 1e-10 m/rad, plus the noise of parry's GJK/EPA
/// distances divided by H; the worst error measured when this was written was
/// 4.4e-8 m/rad (the eprintln gives it), a factor 20 below. Skipped components (pair
/// switch or kink within the step: 33 of 3200 then) are counted and limited to a tenth.
#[test]
fn the_gradient_matches_central_differences_of_the_signed_distance() {
    let d = palletizer();
    let robot = RobotShapes::new(&d, Some("payload")).unwrap();
    let stack = StackLayout {
        box_size: [0.35, 0.35, 0.2],
        counts: [3, 3, 10],
        center: [1.5, 0.0, 1.0],
        gap: 0.0,
    };
    let with_cell = Checker::new(
        robot.clone(),
        &shipped_acm(),
        cell(Some(0.0), Some(stack)).build(90).unwrap(),
        true,
    );
    let bare = Checker::new(
        robot,
        &shipped_acm(),
        cell(None, None).build(0).unwrap(),
        true,
    );
    let mut rng = SplitMix64::new(41);
    // (compared, skipped) per case: cell separated, cell penetrating, self separated,
    // self penetrating
    let mut counts = [(0usize, 0usize); 4];
    let tol = 1e-6;
    let mut worst = 0.0f64;
    for _ in 0..400 {
        let th = random_config(&mut rng, &d);
        for (checker, base) in [(&with_cell, 0), (&bare, 2)] {
            let c = checker.clearance(&th);
            if base == 2 && c.kind != PairKind::SelfCollision {
                continue;
            }
            let case = base + usize::from(c.distance < 0.0);
            let (a, b) = fd_compare(checker, &th, tol, &mut worst);
            counts[case].0 += a;
            counts[case].1 += b;
        }
    }
    eprintln!(
        "compared/skipped components: cell sep, cell pen, self sep, self pen: {counts:?}; worst error {worst:.2e} m/rad"
    );
    for (i, (a, b)) in counts.iter().enumerate() {
        assert!(*a >= 40, "case {i}: only {a} components compared");
        assert!(*b * 10 <= *a + *b, "case {i}: {b} of {} skipped", a + b);
    }
}
