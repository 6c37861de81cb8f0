//! The RDM against closed-form dynamics of small arms (independent derivations by hand).

use palletizer_energy::description::Description;
use palletizer_energy::dynamics::rnea::{GRAVITY, Rdm};

fn load(name: &str) -> Description {
    let p = format!("{}/tests/data/{name}", env!("CARGO_MANIFEST_DIR"));
    Description::from_file(p).expect("test URDF loads")
}

/// Pendulum about +y: the centre of mass at l (cos q, 0, -sin q) from the pivot, so
/// V = -m g l sin q and tau = (I_c + m l^2) ddq - m g l cos q.
#[test]
fn single_pendulum_matches_closed_form() {
    let desc = load("pendulum.urdf");
    let rdm = Rdm::new(&desc).unwrap();
    let (m, l, ic) = (2.5, 0.6, 0.35);
    for &(q, dq, ddq) in &[
        (0.0, 0.0, 0.0),
        (0.7, 1.3, -2.0),
        (-2.1, -0.4, 5.0),
        (3.0, 2.0, 0.5),
    ] {
        let tau = rdm.inverse_dynamics(&[q], &[dq], &[ddq])[0];
        let expect = (ic + m * l * l) * ddq - m * GRAVITY * l * f64::cos(q);
        assert!(
            (tau - expect).abs() < 1e-10 * (1.0 + expect.abs()),
            "q={q}: {tau} vs {expect}"
        );
    }
}

/// Two-link planar arm in the (x, w = -z) plane (rotations about +y turn x towards -z).
/// Textbook closed form (e.g. Spong, Hutchinson & Vidyasagar, Sec. 7.4) with gravity
/// along +w.
#[test]
fn two_link_arm_matches_closed_form() {
    let desc = load("two_link.urdf");
    let rdm = Rdm::new(&desc).unwrap();
    let (m1, m2, l1, c1, c2) = (4.0, 2.0, 0.8, 0.35, 0.3);
    // inertia about y at the centre of mass: link1 0.22; link2 local iyy 0.13 (the rpy
    // rotation is about y, so the y moment is unchanged)
    let (i1, i2) = (0.22, 0.13);
    let g = GRAVITY;
    let cases = [
        ([0.3, -0.9], [1.1, -0.7], [0.4, 2.2]),
        ([-1.7, 2.4], [-0.3, 1.9], [-3.0, 0.1]),
        ([2.9, 0.05], [0.0, 0.0], [0.0, 0.0]),
    ];
    for (q, dq, ddq) in cases {
        let tau = rdm.inverse_dynamics(&q, &dq, &ddq);
        let cq2 = q[1].cos();
        let sq2 = q[1].sin();
        let m11 = i1 + i2 + m1 * c1 * c1 + m2 * (l1 * l1 + c2 * c2 + 2.0 * l1 * c2 * cq2);
        let m12 = i2 + m2 * (c2 * c2 + l1 * c2 * cq2);
        let m22 = i2 + m2 * c2 * c2;
        let h = -m2 * l1 * c2 * sq2;
        let cor1 = h * (2.0 * dq[0] * dq[1] + dq[1] * dq[1]);
        let cor2 = -h * dq[0] * dq[0];
        let g1 = -g * (m1 * c1 * q[0].cos() + m2 * (l1 * q[0].cos() + c2 * (q[0] + q[1]).cos()));
        let g2 = -g * m2 * c2 * (q[0] + q[1]).cos();
        let e1 = m11 * ddq[0] + m12 * ddq[1] + cor1 + g1;
        let e2 = m12 * ddq[0] + m22 * ddq[1] + cor2 + g2;
        assert!(
            (tau[0] - e1).abs() < 1e-10 * (1.0 + e1.abs()),
            "{tau:?} vs {e1}"
        );
        assert!(
            (tau[1] - e2).abs() < 1e-10 * (1.0 + e2.abs()),
            "{tau:?} vs {e2}"
        );
        let mm = rdm.mass_matrix(&q);
        assert!((mm[(0, 0)] - m11).abs() < 1e-10 && (mm[(0, 1)] - m12).abs() < 1e-10);
        assert!((mm[(1, 1)] - m22).abs() < 1e-10);
    }
}
