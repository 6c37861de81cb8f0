//! Tests of the indirect method's internals: the closed-form right-hand side against
//! the dual-number one.

use super::rhs::rhs_with;
use crate::description::Description;
use crate::drives::Drives;
use crate::dynamics::core::{CoreKind, RigidCore};
use crate::dynamics::rnea::Rdm;
use crate::energy_optimal::{PlanningModel, RobotModel};
use crate::rng::SplitMix64;
use num_dual::{Dual, Dual64};
use std::path::PathBuf;

/// The closed-form right-hand side (used whenever the core has one) against the
/// dual-number one, in values and, through one more dual number, in the derivatives
/// that Newton's sensitivities take of it; both boundary kinds. Both are exact, so
/// they agree to rounding: 1e-9 relative.
#[test]
fn closed_form_rhs_matches_dual_number_rhs() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let d = Description::from_file(root.join("robots/palletizer.urdf")).unwrap();
    let dr = Drives::from_file(&root.join("robots/palletizer.drives.toml"), &d).unwrap();
    let core = RigidCore::new(CoreKind::Urdf, Rdm::new(&d).unwrap())
        .unwrap()
        .reduced()
        .unwrap();
    let model = RobotModel::palletizer(&core, &dr, 0.3);
    let mut rng = SplitMix64::new(23);
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()));
    for eps in [0.0, 1e-4] {
        let ns = if eps == 0.0 { 12 } else { 18 };
        for trial in 0..20 {
            let mut x: Vec<f64> = (0..ns).map(|_| rng.range(-3.0, 3.0)).collect();
            x[0] = rng.range(-1.0, 1.0);
            x[1] = rng.range(0.9, 1.6);
            x[2] = x[1] + rng.range(1.0, 2.0);
            for v in x.iter_mut().skip(6) {
                *v *= 500.0; // momenta and accelerations of a realistic size
            }
            let seed = trial % ns;
            let xd: Vec<Dual64> = x
                .iter()
                .enumerate()
                .map(|(i, v)| Dual64::new(*v, if i == seed { 1.0 } else { 0.0 }))
                .collect();
            let mut a = vec![Dual64::from_re(0.0); ns];
            let mut b = a.clone();
            let mut scr = model.scratch::<Dual<Dual64>>();
            assert!(
                model
                    .torque_jacobian_closed_form(&xd[..3], &xd[3..6], &xd[6..9])
                    .is_some()
            );
            assert!(rhs_with(&model, &mut scr, eps, &xd, &mut a, true));
            assert!(rhs_with(&model, &mut scr, eps, &xd, &mut b, false));
            for i in 0..ns {
                assert!(
                    close(a[i].re, b[i].re),
                    "eps {eps} x{i}: {} vs {}",
                    a[i].re,
                    b[i].re
                );
                assert!(
                    close(a[i].eps, b[i].eps),
                    "eps {eps} dx{i}/dx{seed}: {} vs {}",
                    a[i].eps,
                    b[i].eps
                );
            }
        }
    }
}
