//! Gradients of the moves NLP (`moves_nlp`, the piecewise family of
//! `moves_piecewise`) against central finite differences of the whole functions: the
//! J rows' Jacobian, both objectives' gradients, and the rows' gradients (segment-time
//! bounds, drive limits, a path constraint's rows), by the coefficients and by the eight
//! non-coefficient variables (whose analytic side itself uses differences of the joint
//! states only: the outer differences here also go through the dynamics, the
//! quadrature weights and the path constraint).

use super::grid_fit::JointLimits;
use super::lm_al::LeastSquares;
use super::moves::{MovesObjective, MovesOptions, MovesProblem};
use super::moves_solve::build;
use super::nlp::Nlp;
use crate::description::{Description, LoopSidecar};
use crate::drives::{Drives, Regeneration};
use crate::dynamics::core::{CoreKind, RigidCore};
use crate::dynamics::rnea::Rdm;
use crate::energy_optimal::grid::GridModel;
use crate::energy_optimal::path::{PathConstraint, Segment, ToolPoint};
use crate::energy_optimal::{Boundary, Problem, RobotModel};
use crate::kinematics::PalletizerKinematics;
use crate::rng::SplitMix64;
use std::path::PathBuf;

/// The tool point outside a ball: `g = (R - |p - c|) / R`, with its analytic gradient
/// through the tool Jacobian.
struct Ball<'k> {
    kin: &'k PalletizerKinematics,
    centre: [f64; 3],
    radius: f64,
}

impl PathConstraint for Ball<'_> {
    fn value(&self, _seg: Segment, theta: &[f64], grad: Option<&mut [f64]>) -> f64 {
        let mut jac = [0.0; 9];
        let p = self.kin.tool_point(theta, Some(&mut jac));
        let d: Vec<f64> = (0..3).map(|i| p[i] - self.centre[i]).collect();
        let r = d.iter().map(|v| v * v).sum::<f64>().sqrt();
        if let Some(g) = grad {
            for k in 0..3 {
                g[k] = -(0..3).map(|i| d[i] * jac[i * 3 + k]).sum::<f64>() / (r * self.radius);
            }
        }
        (self.radius - r) / self.radius
    }
    fn describe(&self, _seg: Segment, _theta: &[f64]) -> String {
        "ball".into()
    }
}

/// The drives' limits (as `experiments::planning::joint_limits` builds them).
fn drive_limits(d: &Description, dr: &Drives) -> Vec<JointLimits> {
    (0..3)
        .map(|k| {
            let s = dr[k].spec();
            JointLimits {
                peak: s.torque_limit,
                corner: s.corner_speed,
                slope: (s.torque_at_speed_limit - s.torque_limit)
                    / (s.speed_limit - s.corner_speed),
                speed: d.joints[d.active[k]].velocity.min(s.speed_limit / s.ratio),
                torque: true,
            }
        })
        .collect()
}

/// The shipped robot, its drives and kinematics, the reduced URDF core.
struct Setup {
    d: Description,
    dr: Drives,
    kin: PalletizerKinematics,
    core: RigidCore,
}

fn setup() -> Setup {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let d = Description::from_file(root.join("robots/palletizer.urdf")).unwrap();
    let dr = Drives::from_file(&root.join("robots/palletizer.drives.toml"), &d).unwrap();
    let l = LoopSidecar::from_file(&root.join("robots/palletizer.loops.toml"), &d).unwrap();
    let kin = PalletizerKinematics::from_description(&d, "tcp", &l.combined_limit).unwrap();
    let core = RigidCore::new(CoreKind::Urdf, Rdm::new(&d).unwrap())
        .unwrap()
        .reduced()
        .unwrap();
    Setup { d, dr, kin, core }
}

/// The test's task (the Fig. 6 conveyor pick to a point beside the stack) as a moves
/// problem of `model` with `grid`, under the drive limits and the ball's path rows.
fn problem<'a>(
    s: &'a Setup,
    model: &'a RobotModel<'a>,
    grid: &'a GridModel,
    ball: &'a Ball<'a>,
    objective: MovesObjective,
) -> MovesProblem<'a, RobotModel<'a>> {
    let a = s.kin.inverse_yaw([0.0, 1.6, 1.0], 0.0).unwrap();
    let b = s.kin.inverse_yaw([1.85, 0.35, 1.0], 0.0).unwrap();
    MovesProblem {
        base: Problem {
            model,
            start: a[..3].to_vec(),
            goal: b[..3].to_vec(),
            duration: 1.0,
            boundary: Boundary::Full { jerk_penalty: 1e-2 },
            torque_limits: None,
            speed_limits: None,
        },
        tool: &s.kin,
        lift: 0.1,
        approach: 0.1,
        grid,
        limits: drive_limits(&s.d, &s.dr),
        objective,
        path: Some(ball),
    }
}

fn options() -> MovesOptions {
    let mut opt = MovesOptions {
        check_points: 8,
        ..Default::default()
    };
    opt.direct.basis = 6;
    opt.direct.limit_points = 12;
    opt
}

/// Random coefficients (0.05 rad scale) and the eight others at
/// `[0.22, 0.78, 5, 3, -20, 4, -2, 30]`.
fn random_point(n: usize, rng: &mut SplitMix64) -> Vec<f64> {
    let mut x: Vec<f64> = (0..n).map(|_| rng.range(-0.05, 0.05)).collect();
    x[n - 8..].copy_from_slice(&[0.22, 0.78, 5.0, 3.0, -20.0, 4.0, -2.0, 30.0]);
    x
}

fn step(x: &[f64], j: usize) -> f64 {
    1e-5 * x[j].abs().max(1.0)
}

fn close(an: f64, fd: f64, scale: f64) -> bool {
    (an - fd).abs() <= 1e-5 * scale.max(1.0)
}

/// The objective's gradient against central differences of the objective, every
/// component; returns the objective at x.
fn objective_matches<M: crate::energy_optimal::PlanningModel>(
    nlp: &mut super::moves_nlp::MovesNlp<'_, M>,
    x: &[f64],
    what: &str,
) -> f64 {
    let n = nlp.n();
    let mut grad = vec![0.0; n];
    let f = nlp.objective(x, &mut grad);
    let gscale = grad.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    for j in 0..n {
        let (mut xp, mut xm) = (x.to_vec(), x.to_vec());
        xp[j] += step(x, j);
        xm[j] -= step(x, j);
        let mut tmp = vec![0.0; n];
        let fd = (nlp.objective(&xp, &mut tmp) - nlp.objective(&xm, &mut tmp)) / (2.0 * step(x, j));
        assert!(
            close(grad[j], fd, gscale),
            "{what} objective d/dx{j}: {} vs {fd}",
            grad[j]
        );
    }
    // the non-coefficient columns are not trivially zero
    assert!(
        grad[n - 8..].iter().all(|g| g.abs() > 1e-3),
        "{what}: {:?}",
        &grad[n - 8..]
    );
    f
}

/// Every function's derivative against central differences with step 1e-5 (relative
/// to `max(1, |x|)`) at random coefficients (0.05 rad scale) and the eight others at
/// `[0.22, 0.78, 5, 3, -20, 4, -2, 30]`. The functions are smooth away from the kinks of the
/// drive rows (|T_m| and |dq| at 0, not met at random points), so the differences are
/// accurate to about `h^2 f''' / 6 ~ 1e-10` of a function's scale; the analytic side's
/// inner differences (step 1e-6) add about `1e-16 / 1e-6` relative rounding. The
/// tolerance 1e-5 relative to the larger of the derivative's largest entry and 1 leaves
/// room for both. Joints 1-3's grid model here (joint 4 following joint 1); the 4-joint
/// grid objective is `moves_grid_objective_with_joint_4_matches_finite_differences`.
#[test]
fn moves_rows_and_objective_match_finite_differences() {
    let s = setup();
    let model = RobotModel::palletizer_keeping_yaw(&s.core, &s.dr, 0.0);
    let grid = GridModel::new(&s.dr, 3, Regeneration::BrakeResistor);
    let ball = Ball {
        kin: &s.kin,
        centre: [1.2, 1.2, 1.1],
        radius: 0.4,
    };
    let opt = options();
    let mut rng = SplitMix64::new(11);
    for objective in [MovesObjective::J, MovesObjective::GridEnergy] {
        let p = problem(&s, &model, &grid, &ball, objective);
        let mut nlp = build(&p, &opt).unwrap();
        let (n, m) = (nlp.n(), nlp.m());
        let x = random_point(n, &mut rng);
        objective_matches(&mut nlp, &x, &format!("{objective:?}"));
        if objective == MovesObjective::J {
            residual_jacobian_matches(&mut nlp, &x);
        }
        // every row
        let (mut gp, mut gm, mut g0) = (vec![0.0; m], vec![0.0; m], vec![0.0; m]);
        nlp.constraints(&x, &mut g0);
        assert!(g0.iter().all(|v| v.is_finite()));
        for r in 0..m {
            let mut w = vec![0.0; m];
            w[r] = 1.0;
            let mut an = vec![0.0; n];
            nlp.add_constraint_gradients(&x, &w, &mut an);
            let scale = an.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            for j in 0..n {
                let (mut xp, mut xm) = (x.clone(), x.clone());
                xp[j] += step(&x, j);
                xm[j] -= step(&x, j);
                nlp.constraints(&xp, &mut gp);
                nlp.constraints(&xm, &mut gm);
                let fd = (gp[r] - gm[r]) / (2.0 * step(&x, j));
                assert!(
                    close(an[j], fd, scale),
                    "row {r} d/dx{j}: {} vs {fd}",
                    an[j]
                );
            }
        }
    }
}

/// The grid objective with joint 4's drive on the bus (`GridModel::of_model`): its
/// gradient against central differences (steps and tolerance as above) under both bus
/// policies, for joint 4 following joint 1 (the box's yaw kept: its rate `-dtheta1`,
/// through the chain rule into joint 1's state) and held (rate 0, its holding torque a
/// function of joints 1-3's state). And joint 4 is in the objective: held, it adds its
/// copper and inverter losses (never negative power) to the bus, and the grid power
/// increases with the bus power under either policy, so the 4-joint objective is above
/// the 3-joint one at the same point (measured: by 0.8 J of 13441 J under the brake
/// resistor: the flange's holding torque is small); following joint 1, its rotor,
/// friction and losses move the objective by more than 1e-3 relative (measured
/// +3.6e-3 brake resistor, +9.3e-3 regenerate; the values are printed).
#[test]
fn moves_grid_objective_with_joint_4_matches_finite_differences() {
    let s = setup();
    let a = s.kin.inverse_yaw([0.0, 1.6, 1.0], 0.0).unwrap();
    let ball = Ball {
        kin: &s.kin,
        centre: [1.2, 1.2, 1.1],
        radius: 0.4,
    };
    let opt = options();
    let mut rng = SplitMix64::new(12);
    let models = [
        (
            "keeping the yaw",
            RobotModel::palletizer_keeping_yaw(&s.core, &s.dr, 0.0),
        ),
        ("held", RobotModel::palletizer(&s.core, &s.dr, a[3])),
    ];
    for (name, model) in &models {
        for policy in Regeneration::ALL {
            let all = GridModel::of_model(&s.dr, model, policy);
            assert_eq!(all.joints(), 4);
            let three = GridModel::new(&s.dr, 3, policy);
            let p4 = problem(&s, model, &all, &ball, MovesObjective::GridEnergy);
            let p3 = problem(&s, model, &three, &ball, MovesObjective::GridEnergy);
            let mut nlp4 = build(&p4, &opt).unwrap();
            let mut nlp3 = build(&p3, &opt).unwrap();
            let x = random_point(nlp4.n(), &mut rng);
            let what = format!("joint 4 {name}, {policy:?}");
            let f4 = objective_matches(&mut nlp4, &x, &what);
            let mut g = vec![0.0; nlp3.n()];
            let f3 = nlp3.objective(&x, &mut g);
            let rel = (f4 - f3) / f3.abs();
            eprintln!("{what}: 4-joint {f4:.4} J, 3-joint {f3:.4} J ({rel:+.3e})");
            if *name == "held" {
                assert!(f4 > f3, "{what}: {f4} <= {f3}");
            } else {
                assert!(rel.abs() > 1e-3, "{what}: {f4} against {f3} ({rel:+.3e})");
            }
        }
    }
}

/// The J rows' Jacobian, column by column, against central differences of the rows
/// (the same steps and tolerance as above, relative to each row's largest entry).
fn residual_jacobian_matches<M: crate::energy_optimal::PlanningModel>(
    nlp: &mut super::moves_nlp::MovesNlp<'_, M>,
    x: &[f64],
) {
    let (n, k) = (nlp.n(), nlp.rows());
    let mut r = vec![0.0; k];
    let mut jac = nalgebra::DMatrix::zeros(k, n);
    nlp.residuals(x, &mut r, Some(&mut jac));
    let (mut rp, mut rm) = (vec![0.0; k], vec![0.0; k]);
    for j in 0..n {
        let h = 1e-5 * x[j].abs().max(1.0);
        let (mut xp, mut xm) = (x.to_vec(), x.to_vec());
        xp[j] += h;
        xm[j] -= h;
        nlp.residuals(&xp, &mut rp, None);
        nlp.residuals(&xm, &mut rm, None);
        for i in 0..k {
            let scale = jac.row(i).amax().max(1.0);
            let fd = (rp[i] - rm[i]) / (2.0 * h);
            assert!(
                (jac[(i, j)] - fd).abs() <= 1e-5 * scale,
                "row {i} d/dx{j}: {} vs {fd}",
                jac[(i, j)]
            );
        }
    }
}
