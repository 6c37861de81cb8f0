//! The paper's published model: the C errors documented in NOTES.md, so nobody "fixes"
//! the code back to the misprint, and the paper model's inverse dynamics.

use nalgebra::DVector;
use palletizer_energy::dynamics::paper::*;
use palletizer_energy::dynamics::rnea::christoffel_coriolis;

fn grid() -> Vec<[f64; 3]> {
    let mut g = Vec::new();
    for i in 0..13 {
        for j in 0..13 {
            g.push([
                0.0,
                0.1 + 2.2 * i as f64 / 12.0,
                1.2 + 2.6 * j as f64 / 12.0,
            ]);
        }
    }
    g
}

#[test]
fn corrected_c12_c13_are_the_derivatives_of_m11_and_printed_ones_are_not() {
    let mut worst_printed_c12: f64 = 0.0;
    let mut worst_printed_c13: f64 = 0.0;
    for th in grid() {
        let dm = printed_mass_matrix_derivatives(&th);
        let (c12, c13, c23) = corrected_c_coefficients(th[1], th[2]);
        // eq. (6): dM11/dth2 = C12, dM11/dth3 = C13, dM23/dth2 = -C23
        assert!(
            (c12 - dm[1][(0, 0)]).abs() < 0.05,
            "C12 {c12} vs {}",
            dm[1][(0, 0)]
        );
        assert!(
            (c13 - dm[2][(0, 0)]).abs() < 0.05,
            "C13 {c13} vs {}",
            dm[2][(0, 0)]
        );
        assert!((c23 + dm[1][(1, 2)]).abs() < 1e-9);
        let (p12, p13, _) = printed_c_coefficients(th[1], th[2]);
        worst_printed_c12 = worst_printed_c12.max((p12 - dm[1][(0, 0)]).abs());
        worst_printed_c13 = worst_printed_c13.max((p13 - dm[2][(0, 0)]).abs());
    }
    // the printed C12 is off by hundreds of kg m^2 (NOTES.md: up to 650), C13 by the
    // 235.42 / 0.53 misprints (up to 1.0 kg m^2 from 235.42 - 234.42)
    assert!(worst_printed_c12 > 300.0, "{worst_printed_c12}");
    assert!(worst_printed_c13 > 0.9, "{worst_printed_c13}");
}

#[test]
fn printed_first_row_of_c_gives_squared_velocities_not_lagranges_products() {
    let th = [0.0, 0.7, 2.6];
    let dth = [1.3, -0.4, 0.9];
    let derived = derived_coriolis_matrix(&th, &dth) * DVector::from_row_slice(&dth);
    let coef = corrected_c_coefficients(th[1], th[2]);
    let lagrange = c_times_dtheta(coef, &dth, false);
    let printed = c_times_dtheta(coef, &dth, true);
    for k in 0..3 {
        assert!(
            (lagrange[k] - derived[k]).abs() < 0.05 * (1.0 + derived[k].abs()) + 0.1,
            "row {k}"
        );
    }
    assert!(
        (printed[0] - derived[0]).abs() > 10.0,
        "the printed row 1 is not the Lagrange one"
    );
}

#[test]
fn paper_models_inverse_dynamics_uses_christoffel_c_of_the_printed_m() {
    let desc = palletizer_energy::description::Description::from_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/robots/palletizer.urdf"
    ))
    .unwrap();
    let urdf = palletizer_energy::dynamics::rnea::Rdm::new(&desc).unwrap();
    let pm = PaperModel::new(urdf.clone()).unwrap();
    let th = [0.3, 0.8, 2.9, 0.1];
    let dth = [0.9, -1.1, 0.7, 0.0];
    let ddth = [2.0, -1.0, 3.0, 0.0];
    let mut ws = palletizer_energy::dynamics::rnea::RneaWorkspace::new(&urdf);
    let mut tau = vec![0.0; 4];
    pm.inverse_dynamics_into(&mut ws, &th, &dth, &ddth, 1.0, &mut tau);
    let m = printed_mass_matrix(&th);
    let c = christoffel_coriolis(&printed_mass_matrix_derivatives(&th), &dth[..3]);
    let g = urdf.gravity(&th);
    let expect = &m * DVector::from_row_slice(&ddth[..3]) + &c * DVector::from_row_slice(&dth[..3]);
    for k in 0..3 {
        assert!((tau[k] - expect[k] - g[k]).abs() < 1e-9 * (1.0 + tau[k].abs()));
    }
    // joint 4 comes from the URDF
    let tu = urdf.inverse_dynamics(&th, &dth, &ddth);
    assert!((tau[3] - tu[3]).abs() < 1e-12);
}
