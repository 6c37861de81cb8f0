//! Gradients of the moves NLP's new rows against central finite differences: the
//! vertical equalities (by the coefficients and by s_l, s_a), the segment-time bounds,
//! a path constraint's rows, and the J objective's gradient (both objectives); the
//! vertical rows' Hessian (Levenberg-Marquardt's curvature term) against central
//! differences of their gradients.

use super::grid_fit::JointLimits;
use super::lm_al::LeastSquares;
use super::moves::{MovesObjective, MovesOptions, MovesProblem};
use super::moves_solve::build;
use super::nlp::Nlp;
use super::residuals::Fit;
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

/// Every row's gradient and the objective's (both objectives) against central
/// differences with step 1e-6 at random coefficients (0.05 rad scale) and s = (0.2,
/// 0.8). The rows are smooth away from the kinks of the drive rows, so the differences
/// are accurate to about `h^2 f''' ~ 1e-9` of the row's scale; the tolerance 1e-6
/// relative (to the larger of the gradient's norm and 1) leaves room for rounding
/// (`1e-16 / 1e-6` of the values).
#[test]
fn moves_rows_and_objective_match_finite_differences() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let d = Description::from_file(root.join("robots/palletizer.urdf")).unwrap();
    let dr = Drives::from_file(&root.join("robots/palletizer.drives.toml"), &d).unwrap();
    let l = LoopSidecar::from_file(&root.join("robots/palletizer.loops.toml"), &d).unwrap();
    let kin = PalletizerKinematics::from_description(&d, "tcp", &l.combined_limit).unwrap();
    let core = RigidCore::new(CoreKind::Urdf, Rdm::new(&d).unwrap())
        .unwrap()
        .reduced()
        .unwrap();
    let model = RobotModel::palletizer_keeping_yaw(&core, &dr, 0.0);
    let grid = GridModel::new(&dr, 3, Regeneration::BrakeResistor);
    let a = kin.inverse_yaw([0.0, 1.6, 1.0], 0.0).unwrap();
    let b = kin.inverse_yaw([1.85, 0.35, 1.0], 0.0).unwrap();
    let ball = Ball {
        kin: &kin,
        centre: [1.2, 1.2, 1.1],
        radius: 0.4,
    };
    let limits = drive_limits(&d, &dr);
    let opt = MovesOptions {
        check_points: 7,
        ..Default::default()
    };
    let mut rng = SplitMix64::new(11);
    for objective in [MovesObjective::J, MovesObjective::GridEnergy] {
        let p = MovesProblem {
            base: Problem {
                model: &model,
                start: a[..3].to_vec(),
                goal: b[..3].to_vec(),
                duration: 1.0,
                boundary: Boundary::Full { jerk_penalty: 1e-2 },
                torque_limits: None,
                speed_limits: None,
            },
            tool: &kin,
            lift: 0.1,
            approach: 0.1,
            grid: &grid,
            limits: limits.clone(),
            objective,
            path: Some(&ball),
        };
        let (fit, poly7): (Fit<_>, _) = Fit::new(&p.base, &opt.direct).unwrap();
        let mut nlp = build(&p, &fit, poly7, &opt);
        let (n, m, meq) = (nlp.n(), nlp.m(), nlp.equalities());
        let mut x: Vec<f64> = (0..n).map(|_| rng.range(-0.05, 0.05)).collect();
        x[n - 2] = 0.2;
        x[n - 1] = 0.8;
        let close = |an: f64, fd: f64, scale: f64| (an - fd).abs() <= 1e-6 * scale.max(1.0);
        // objective
        let mut grad = vec![0.0; n];
        nlp.objective(&x, &mut grad);
        let gscale = grad.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let h = 1e-6;
        for j in 0..n {
            let mut xp = x.clone();
            let mut xm = x.clone();
            xp[j] += h;
            xm[j] -= h;
            let mut tmp = vec![0.0; n];
            let fd = (nlp.objective(&xp, &mut tmp) - nlp.objective(&xm, &mut tmp)) / (2.0 * h);
            assert!(
                close(grad[j], fd, gscale),
                "{objective:?} objective d/dx{j}: {} vs {fd}",
                grad[j]
            );
        }
        // rows: the vertical equalities, the segment-time bounds and the path rows (the
        // drive rows are grid_fit's, tested there)
        let limit0 = meq;
        let time0 = m - 3 - nlp.checks.len();
        let rows: Vec<usize> = (0..limit0).chain(time0..m).collect();
        let mut gp = vec![0.0; m];
        let mut gm = vec![0.0; m];
        for &r in &rows {
            let mut w = vec![0.0; m];
            w[r] = 1.0;
            let mut an = vec![0.0; n];
            nlp.add_constraint_gradients(&x, &w, &mut an);
            let scale = an.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            for j in 0..n {
                let mut xp = x.clone();
                let mut xm = x.clone();
                xp[j] += h;
                xm[j] -= h;
                nlp.constraints(&xp, &mut gp);
                nlp.constraints(&xm, &mut gm);
                let fd = (gp[r] - gm[r]) / (2.0 * h);
                assert!(
                    close(an[j], fd, scale),
                    "row {r} d/dx{j}: {} vs {fd}",
                    an[j]
                );
            }
        }
        if objective == MovesObjective::J {
            vertical_hessian_matches(&mut nlp, &x);
        }
        // the s derivatives are not trivially zero: the last lift node's rows move with s_l
        let mut w = vec![0.0; m];
        w[nlp.vertical_rows() - 1] = 1.0;
        let mut an = vec![0.0; n];
        nlp.add_constraint_gradients(&x, &w, &mut an);
        assert!(
            an[n - 2].abs() > 1.0,
            "z row at s_l: d/ds_l = {}",
            an[n - 2]
        );
    }
}

/// Every vertical row's Hessian (`add_constraint_hessian` with a unit weight) against
/// central differences (step 1e-5) of its analytic gradient. The Hessian uses the tool
/// Jacobian's central differences (step 1e-6 rad: truncation about 1e-12 of the fourth
/// derivatives, rounding about 1e-16 / 1e-6); the outer differences add about 1e-10 of
/// the third derivatives. Tolerance 1e-5 relative to the larger of the Hessian's largest
/// entry and 1.
fn vertical_hessian_matches<M: crate::energy_optimal::PlanningModel>(
    nlp: &mut super::moves_nlp::MovesNlp<'_, '_, M>,
    x: &[f64],
) {
    let (n, m, meq) = (nlp.n(), nlp.m(), nlp.equalities());
    let h = 1e-5;
    for r in 0..meq {
        let mut w = vec![0.0; m];
        w[r] = 1.0;
        let mut an = nalgebra::DMatrix::zeros(n, n);
        nlp.add_constraint_hessian(x, &w, &mut an);
        let scale = an.amax().max(1.0);
        for j in 0..n {
            let (mut xp, mut xm) = (x.to_vec(), x.to_vec());
            xp[j] += h;
            xm[j] -= h;
            let (mut gp, mut gm) = (vec![0.0; n], vec![0.0; n]);
            nlp.add_constraint_gradients(&xp, &w, &mut gp);
            nlp.add_constraint_gradients(&xm, &w, &mut gm);
            for i in 0..n {
                let fd = (gp[i] - gm[i]) / (2.0 * h);
                assert!(
                    (an[(i, j)] - fd).abs() <= 1e-5 * scale,
                    "row {r} d2/dx{i}dx{j}: {} vs {fd} (scale {scale})",
                    an[(i, j)]
                );
            }
        }
        // not trivially zero: the tool point is nonlinear in the joints
        assert!(an.amax() > 1e-3, "row {r}: {}", an.amax());
    }
}
