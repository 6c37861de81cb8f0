//! The grid-energy objective's gradient and its limit rows' gradients (`grid_fit`)
//! against central finite differences, with joint 4 in the model (held, and following
//! joint 1 to keep the box's yaw) and with joint 4's own limit rows.

use super::DirectOptions;
use super::basis::BasisTrajectory;
use super::grid_fit::{GridNlp, JointLimits};
use super::nlp::Nlp;
use super::residuals::{Fit, Scratches};
use crate::description::{Description, LoopSidecar};
use crate::drives::{Drives, Regeneration};
use crate::dynamics::core::{CoreKind, RigidCore};
use crate::dynamics::rnea::Rdm;
use crate::energy_optimal::grid::GridModel;
use crate::energy_optimal::{Boundary, PlanningModel, Problem, RobotModel};
use crate::kinematics::PalletizerKinematics;
use crate::rng::SplitMix64;
use std::path::PathBuf;

struct Robot {
    d: Description,
    dr: Drives,
    kin: PalletizerKinematics,
}

fn robot() -> Robot {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let d = Description::from_file(root.join("robots/palletizer.urdf")).unwrap();
    let dr = Drives::from_file(&root.join("robots/palletizer.drives.toml"), &d).unwrap();
    let l = LoopSidecar::from_file(&root.join("robots/palletizer.loops.toml"), &d).unwrap();
    let kin = PalletizerKinematics::from_description(&d, "tcp", &l.combined_limit).unwrap();
    Robot { d, dr, kin }
}

/// The drives' limits of the first `joints` joints (as
/// `experiments::planning::joint_limits` builds them).
fn limits(r: &Robot, joints: usize) -> Vec<JointLimits> {
    (0..joints)
        .map(|k| {
            let s = r.dr[k].spec();
            JointLimits {
                peak: s.torque_limit,
                corner: s.corner_speed,
                slope: (s.torque_at_speed_limit - s.torque_limit)
                    / (s.speed_limit - s.corner_speed),
                speed: r.d.joints[r.d.active[k]]
                    .velocity
                    .min(s.speed_limit / s.ratio),
                torque: true,
            }
        })
        .collect()
}

fn nlp<'a, 'f, M: PlanningModel>(
    fit: &'f Fit<'a, M>,
    poly7: crate::trajectory::Poly7,
    grid: &'f GridModel,
    limits: Vec<JointLimits>,
) -> GridNlp<'a, 'f, M> {
    GridNlp {
        fit,
        traj: BasisTrajectory {
            poly7,
            coeffs: vec![0.0; fit.np],
            nb: fit.nb,
            m: fit.m,
        },
        grid,
        limits,
        scr: Scratches {
            dual: fit.model.scratch::<num_dual::Dual64>(),
            f: fit.model.scratch::<f64>(),
        },
        st: vec![[0.0; 4]; fit.n],
        jerk: fit.eps,
        evaluations: 0,
    }
}

/// The objective's gradient (joints 1-3 and joint 4 on the bus) and every limit row's
/// gradient (joint 4's rows included) against central differences with step 1e-6 at
/// random coefficients (0.05 rad scale), for joint 4 following joint 1 and held. The
/// smoothed objective is smooth, so the differences are accurate to about `h^2 f'''`
/// (1e-9 of the scale); 1e-6 relative to the gradient's largest component leaves room
/// for rounding (`1e-16 |f| / 1e-6`). The limit rows have kinks (`|.|`) where a torque
/// or rate changes sign (the row's value is then -1); a difference that straddles one
/// would fail, so a row within 1e-4 of it is skipped, and at least 80 % of the rows are
/// checked (the held joint 4's 9 rate rows sit exactly on it).
#[test]
fn grid_objective_and_rows_with_joint_4_match_finite_differences() {
    let r = robot();
    let core = RigidCore::new(CoreKind::Urdf, Rdm::new(&r.d).unwrap())
        .unwrap()
        .reduced()
        .unwrap();
    let a = r.kin.inverse_yaw([0.0, 1.6, 1.0], 0.0).unwrap();
    let b = r.kin.inverse_yaw([1.85, 0.35, 1.0], 0.0).unwrap();
    let opt = DirectOptions {
        basis: 6,
        quadrature: 16,
        limit_points: 9,
        ..Default::default()
    };
    let mut rng = SplitMix64::new(5);
    let models = [
        RobotModel::palletizer_keeping_yaw(&core, &r.dr, 0.0),
        RobotModel::palletizer(&core, &r.dr, a[3]),
    ];
    for model in &models {
        assert_eq!(model.dependents(), 1);
        let grid = GridModel::of_model(&r.dr, model, Regeneration::BrakeResistor);
        assert_eq!(grid.joints(), 4);
        let p = Problem {
            model,
            start: a[..3].to_vec(),
            goal: b[..3].to_vec(),
            duration: 1.0,
            boundary: Boundary::Full { jerk_penalty: 1e-2 },
            torque_limits: None,
            speed_limits: None,
        };
        let (fit, poly7) = Fit::new(&p, &opt).unwrap();
        let mut g = nlp(&fit, poly7, &grid, limits(&r, 4));
        let n = g.n();
        let x: Vec<f64> = (0..n).map(|_| rng.range(-0.05, 0.05)).collect();
        let mut grad = vec![0.0; n];
        g.objective(&x, &mut grad);
        let scale = grad.iter().fold(1.0f64, |m, v| m.max(v.abs()));
        let h = 1e-6;
        let shifted = |j: usize, s: f64| {
            let mut y = x.clone();
            y[j] += s;
            y
        };
        for j in 0..n {
            let mut tmp = vec![0.0; n];
            let (xp, xm) = (shifted(j, h), shifted(j, -h));
            let fd = (g.objective(&xp, &mut tmp) - g.objective(&xm, &mut tmp)) / (2.0 * h);
            assert!(
                (grad[j] - fd).abs() <= 1e-6 * scale,
                "objective d/dx{j}: {} vs {fd}",
                grad[j]
            );
        }
        // every row: its gradient by a unit weight, against differences of the rows
        let m = g.m();
        assert_eq!(m, 9 * 4 * 3, "joint 4's rows are there");
        let mut rows = vec![0.0; m];
        g.constraints(&x, &mut rows);
        let (mut gp, mut gm) = (vec![0.0; m], vec![0.0; m]);
        let mut fd = vec![vec![0.0; n]; m];
        for j in 0..n {
            let (xp, xm) = (shifted(j, h), shifted(j, -h));
            g.constraints(&xp, &mut gp);
            g.constraints(&xm, &mut gm);
            for i in 0..m {
                fd[i][j] = (gp[i] - gm[i]) / (2.0 * h);
            }
        }
        let mut checked = 0;
        for i in 0..m {
            if (rows[i] + 1.0).abs() < 1e-4 {
                // at a kink of |.| (a torque or rate near zero: the held joint 4's rate
                // rows are exactly there, with a zero gradient on both sides)
                continue;
            }
            let mut w = vec![0.0; m];
            w[i] = 1.0;
            let mut an = vec![0.0; n];
            g.add_constraint_gradients(&x, &w, &mut an);
            let s = an.iter().fold(1e-3f64, |m, v| m.max(v.abs()));
            for j in 0..n {
                assert!(
                    (an[j] - fd[i][j]).abs() <= 1e-6 * s.max(1.0),
                    "row {i} (joint {}) d/dx{j}: {} vs {}",
                    (i / 3) % 4 + 1,
                    an[j],
                    fd[i][j]
                );
            }
            checked += 1;
        }
        assert!(checked >= m * 8 / 10, "{checked} of {m} rows checked");
    }
}

/// The generalized Gauss-Newton model of the grid objective (`grid_hessian`): its value
/// and gradient are the objective's (a self-check of the two code paths, 1e-10), it is
/// symmetric and positive semi-definite, under both bus policies.
#[test]
fn grid_model_hessian_is_psd_with_the_objectives_gradient() {
    use super::grid_hessian::check_model;
    let r = robot();
    let core = RigidCore::new(CoreKind::Urdf, Rdm::new(&r.d).unwrap())
        .unwrap()
        .reduced()
        .unwrap();
    let a = r.kin.inverse_yaw([0.0, 1.6, 1.0], 0.0).unwrap();
    let b = r.kin.inverse_yaw([1.85, 0.35, 1.0], 0.0).unwrap();
    let opt = DirectOptions {
        basis: 8,
        quadrature: 24,
        limit_points: 9,
        ..Default::default()
    };
    let mut rng = SplitMix64::new(7);
    let model = RobotModel::palletizer_keeping_yaw(&core, &r.dr, 0.0);
    for policy in Regeneration::ALL {
        let grid = GridModel::of_model(&r.dr, &model, policy);
        let p = Problem {
            model: &model,
            start: a[..3].to_vec(),
            goal: b[..3].to_vec(),
            duration: 1.0,
            boundary: Boundary::Full { jerk_penalty: 1e-2 },
            torque_limits: None,
            speed_limits: None,
        };
        let (fit, poly7) = Fit::new(&p, &opt).unwrap();
        let mut g = nlp(&fit, poly7, &grid, limits(&r, 3));
        for _ in 0..3 {
            let x: Vec<f64> = (0..g.n()).map(|_| rng.range(-0.1, 0.1)).collect();
            let hi = check_model(&mut g, &x);
            assert!(hi > 0.0);
        }
    }
}
