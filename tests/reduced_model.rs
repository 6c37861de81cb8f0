//! The closed-form core against the cores it is fitted to (RNEA of the URDF; the paper's
//! printed M with URDF gravity), and its refusal of a robot without that structure.

mod common;
use common::*;
use palletizer_energy::dynamics::closed_form::ReducedError;
use palletizer_energy::dynamics::core::{CoreKind, RigidCore};
use palletizer_energy::dynamics::rnea::Rdm;
use palletizer_energy::rng::SplitMix64;

#[test]
fn reduced_core_reproduces_both_source_cores_to_round_off() {
    let d = palletizer();
    for kind in [CoreKind::Urdf, CoreKind::Paper] {
        let src = RigidCore::new(kind, Rdm::new(&d).unwrap()).unwrap();
        let red = src.clone().reduced().unwrap();
        assert_eq!(red.kind(), kind);
        let mut rng = SplitMix64::new(99);
        for _ in 0..200 {
            // independent samples from those used in the fit's own verification
            let th = random_config(&mut rng, &d);
            let dth: Vec<f64> = (0..4).map(|_| rng.range(-2.5, 2.5)).collect();
            let ddth: Vec<f64> = (0..4).map(|_| rng.range(-8.0, 8.0)).collect();
            let a = src.inverse_dynamics(&th, &dth, &ddth);
            let b = red.inverse_dynamics(&th, &dth, &ddth);
            // round-off relative to the size of the terms that make up the torque (the
            // RNEA itself sums terms of 1e4 N m; measured agreement about 3e-11 relative)
            // (|M| |ddtheta| is about 1e4 N m; the torque itself may be much smaller);
            // tolerance: the fit's own verification tolerance
            let big_m = src.mass_matrix(&th).amax();
            let scale = a.iter().fold(
                big_m * ddth.iter().fold(0.0f64, |m, x| m.max(x.abs())),
                |m, x| m.max(x.abs()),
            );
            for k in 0..4 {
                assert!(
                    (a[k] - b[k]).abs() < 1e-9 * scale,
                    "{kind:?} joint {k}: {} vs {}",
                    a[k],
                    b[k]
                );
            }
        }
    }
}

#[test]
fn reduced_core_refuses_a_robot_whose_dynamics_depend_on_theta1() {
    // a variant whose waist axis is tilted: gravity then depends on theta1
    let text = std::fs::read_to_string(repo("robots/palletizer.urdf")).unwrap();
    let tilted = text.replacen(
        "<origin xyz=\"0 0 0.3\" rpy=\"0 0 0\"/>\n    <axis xyz=\"0 0 1\"/>",
        "<origin xyz=\"0 0 0.3\" rpy=\"0.3 0 0\"/>\n    <axis xyz=\"0 0 1\"/>",
        1,
    );
    assert_ne!(text, tilted, "the test must find joint1's origin");
    let d = palletizer_energy::description::Description::from_urdf_str(&tilted, "tilted").unwrap();
    let src = RigidCore::new(CoreKind::Urdf, Rdm::new(&d).unwrap()).unwrap();
    match src.reduced() {
        Err(ReducedError::NotReducible { residual, .. }) => assert!(residual > 1e-3),
        other => panic!("expected NotReducible, got {other:?}"),
    }
}
