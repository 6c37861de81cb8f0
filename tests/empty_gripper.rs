//! The no-payload model of the return moves (`experiments::robot::empty_gripper`) against
//! closed forms independent of the RNEA: removing a rigid payload of mass m and central
//! inertia I_c changes the mass matrix by `m J_c^T J_c + J_w^T (R I_c R^T) J_w` and the
//! gravity torques by `m g dz_c/dtheta`, with J_c the Jacobian of the payload's centre
//! of mass and J_w its angular-velocity Jacobian, both taken here by central finite
//! differences of the forward kinematics (link poses), not from the dynamics.

mod common;
use common::*;
use nalgebra::{DMatrix, Matrix3, UnitQuaternion, Vector3};
use palletizer_energy::dynamics::rnea::{GRAVITY as G, Rdm};
use palletizer_energy::experiments::robot::empty_gripper;
use palletizer_energy::kinematics::link_poses;
use palletizer_energy::rng::SplitMix64;
use palletizer_energy::scenario::Scenario;

#[test]
fn the_empty_gripper_removes_exactly_the_payloads_rigid_body_terms() {
    let sc = Scenario::from_file(&repo("scenarios/energy_optimal_vs_poly7.toml")).unwrap();
    let robot = sc.load_robot().unwrap();
    let empty = empty_gripper(&robot).unwrap();
    assert_eq!(empty.payload_mass, 0.0);
    let d = &robot.desc;
    let p = d.link_index(&robot.payload_link).unwrap();
    let ine = d.links[p].inertial.expect("the payload has an inertial");
    assert!(ine.mass > 50.0, "the shipped payload is the paper's box");
    assert_eq!(empty.desc.links[p].inertial.unwrap().mass, 0.0);
    assert_eq!(
        empty.desc.links[p].inertial.unwrap().inertia,
        Matrix3::zeros()
    );
    let (full, none) = (Rdm::new(d).unwrap(), Rdm::new(&empty.desc).unwrap());
    let mut rng = SplitMix64::new(7);
    let h = 1e-5;
    for _ in 0..50 {
        let th = random_config(&mut rng, d);
        let pose = |t: &[f64]| link_poses(d, t)[p];
        let com = |t: &[f64]| pose(t) * nalgebra::Point3::from(ine.com);
        let mut jc = DMatrix::<f64>::zeros(3, 4);
        let mut jw = DMatrix::<f64>::zeros(3, 4);
        for k in 0..4 {
            let (mut a, mut b) = (th, th);
            a[k] += h;
            b[k] -= h;
            let dc = (com(&a) - com(&b)) / (2.0 * h);
            let rel: UnitQuaternion<f64> = pose(&a).rotation * pose(&b).rotation.inverse();
            let w: Vector3<f64> = rel.scaled_axis() / (2.0 * h);
            for r in 0..3 {
                jc[(r, k)] = dc[r];
                jw[(r, k)] = w[r];
            }
        }
        let rot = pose(&th).rotation.to_rotation_matrix();
        let i_world = rot.matrix() * ine.inertia * rot.matrix().transpose();
        let i_w = DMatrix::from_iterator(3, 3, i_world.iter().copied());
        let dm_expected = jc.transpose() * &jc * ine.mass + jw.transpose() * &i_w * &jw;
        let dm = full.mass_matrix(&th) - none.mass_matrix(&th);
        // finite differences (h = 1e-5, central) are good to about 1e-9 of the entries
        // here; 1e-6 of the largest entry leaves room and still catches a payload term
        // left in (dm is about 1e2 kg m^2) or the inertia not removed (about 1 kg m^2)
        let scale = dm_expected.amax();
        assert!(
            (&dm - &dm_expected).amax() <= 1e-6 * scale,
            "delta M at {th:?}: {dm} expected {dm_expected}"
        );
        let dg = full.gravity(&th) - none.gravity(&th);
        for k in 0..4 {
            let expected = ine.mass * G * jc[(2, k)];
            assert!(
                (dg[k] - expected).abs() <= 1e-6 * (ine.mass * G),
                "delta G_{k} at {th:?}: {} expected {expected}",
                dg[k]
            );
        }
    }
}
