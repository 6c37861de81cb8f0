//! Energy-optimal planning: closed forms of the constant-inertia problem for both
//! methods, and the two methods against each other on the palletizer.

mod common;
use common::*;
use palletizer_energy::dynamics::core::{CoreKind, RigidCore};
use palletizer_energy::dynamics::rnea::Rdm;
use palletizer_energy::energy_optimal::direct::{self, DirectOptions};
use palletizer_energy::energy_optimal::indirect::{self, IndirectOptions};
use palletizer_energy::energy_optimal::{
    Boundary, ConstantInertia, Problem, RobotModel, energy_metrics,
};
use palletizer_energy::trajectory::{Poly7, Trajectory, Trapezoid};

fn unit(model: &ConstantInertia, boundary: Boundary) -> Problem<'_, ConstantInertia> {
    Problem {
        model,
        start: vec![0.0],
        goal: vec![1.0],
        duration: 1.0,
        boundary,
        torque_limits: None,
        speed_limits: None,
    }
}

/// min integral ddq^2 with q, dq fixed: the cubic 3t^2 - 2t^3, J = 12.
#[test]
fn both_methods_find_the_cubic_with_j_12() {
    let m = ConstantInertia { n: 1, scale: 1.0 };
    let p = unit(&m, Boundary::PositionVelocity);
    let (d, _) = direct::solve(
        &p,
        &DirectOptions {
            basis: 6,
            ..Default::default()
        },
        None,
    )
    .unwrap();
    assert!((d.j - 12.0).abs() < 1e-9, "direct {}", d.j);
    let i = indirect::solve(&p, &IndirectOptions::default()).unwrap();
    assert!((i.j - 12.0).abs() < 1e-9, "indirect {}", i.j);
    let (q, _, _) = i.trajectory.at(0.3);
    assert!((q[0] - (3.0 * 0.09 - 2.0 * 0.027)).abs() < 1e-9);
}

/// min integral dddq^2 with q, dq, ddq fixed: the quintic 10t^3 - 15t^4 + 6t^5, 720.
#[test]
fn both_methods_find_the_quintic_with_720() {
    let m = ConstantInertia { n: 1, scale: 0.0 };
    let p = unit(&m, Boundary::Full { jerk_penalty: 1.0 });
    let (d, _) = direct::solve(
        &p,
        &DirectOptions {
            basis: 4,
            ..Default::default()
        },
        None,
    )
    .unwrap();
    assert!((d.objective - 720.0).abs() < 1e-7, "direct {}", d.objective);
    let i = indirect::solve(&p, &IndirectOptions::default()).unwrap();
    assert!(
        (i.objective - 720.0).abs() < 1e-7,
        "indirect {}",
        i.objective
    );
}

/// With all of eq. (12) and a jerk penalty eps, J(eps) falls towards 12 as eps -> 0 but
/// stays above it: the infimum of the unpenalised problem is not attained.
#[test]
fn penalised_full_problem_decreases_towards_12() {
    let m = ConstantInertia { n: 1, scale: 1.0 };
    let mut last = f64::INFINITY;
    let mut excess = vec![];
    for eps in [1e-1, 1e-2, 1e-3, 1e-4] {
        let p = unit(&m, Boundary::Full { jerk_penalty: eps });
        let (d, _) = direct::solve(
            &p,
            &DirectOptions {
                basis: 24,
                quadrature: 80,
                ..Default::default()
            },
            None,
        )
        .unwrap();
        let i = indirect::solve(
            &p,
            &IndirectOptions {
                segments: 8,
                steps_per_segment: 100,
                ..Default::default()
            },
        )
        .unwrap();
        assert!(
            (d.objective - i.objective).abs() < 1e-3 * i.objective,
            "eps {eps}: {} vs {}",
            d.objective,
            i.objective
        );
        assert!(
            i.objective > 12.0 && i.objective < last,
            "eps {eps}: {}",
            i.objective
        );
        eprintln!("eps {eps:e}: J {} (direct {})", i.objective, d.objective);
        excess.push(i.objective - 12.0);
        last = i.objective;
    }
    // boundary layers of width sqrt(eps) at both ends: asymptotically J - 12 ~ C sqrt(eps),
    // so a tenfold decrease of eps divides the excess by a ratio that tends to
    // sqrt(10) = 3.16 from above (measured: 6.9, 4.3, 3.5)
    let ratios: Vec<f64> = excess.windows(2).map(|w| w[0] / w[1]).collect();
    assert!(ratios.windows(2).all(|r| r[1] < r[0]), "{ratios:?}");
    let last_ratio = *ratios.last().unwrap();
    assert!(last_ratio > 10f64.sqrt() && last_ratio < 3.6, "{ratios:?}");
}

fn palletizer_problem() -> (
    palletizer_energy::description::Description,
    palletizer_energy::drives::Drives,
) {
    let d = palletizer();
    let dr = drives(&d);
    (d, dr)
}

#[test]
fn on_the_palletizer_both_methods_agree_and_beat_poly7_and_trapezoid() {
    let (d, dr) = palletizer_problem();
    let urdf = RigidCore::new(CoreKind::Urdf, Rdm::new(&d).unwrap()).unwrap();
    let fast = urdf.clone().reduced().unwrap();
    let model = RobotModel::palletizer(&fast, &dr, 0.0);
    let start = vec![1.37, 1.30, 2.99];
    let goal = vec![0.0, 0.83, 2.19];
    let p = Problem {
        model: &model,
        start: start.clone(),
        goal: goal.clone(),
        duration: 1.0,
        boundary: Boundary::PositionVelocity,
        torque_limits: None,
        speed_limits: None,
    };
    let (ds, coeffs) = direct::solve(&p, &DirectOptions::default(), None).unwrap();
    let is = indirect::solve(&p, &IndirectOptions::default()).unwrap();
    assert!(
        (ds.j - is.j).abs() < 0.005 * is.j,
        "direct {} indirect {}",
        ds.j,
        is.j
    );
    assert!(ds.boundary_residual < 1e-9 && is.boundary_residual < 1e-9);
    // independent recomputation of J from the returned samples with the URDF RNEA
    let check = RobotModel::palletizer(&urdf, &dr, 0.0);
    let (jd, _, _) = energy_metrics(&check, &ds.trajectory, 1e-3);
    let (ji, _, _) = energy_metrics(&check, &is.trajectory, 1e-3);
    assert!((jd - ds.j).abs() < 1e-4 * ds.j, "{jd} vs {}", ds.j);
    assert!((ji - is.j).abs() < 1e-3 * is.j, "{ji} vs {}", is.j);
    let p7 = Poly7::new(&start, &goal, 1.0).unwrap();
    let tr = Trapezoid::new(&start, &goal, 1.0, 0.25).unwrap();
    let (j7, _, _) = energy_metrics(&check, &p7, 1e-3);
    let (jt, _, _) = energy_metrics(&check, &tr, 1e-3);
    assert!(
        ds.j < j7 && ds.j < jt,
        "optimal {} poly7 {j7} trapezoid {jt}",
        ds.j
    );
    // local optimality, as stationarity: along random directions d, the parabola
    // through J(c - h d), J(c), J(c + h d) has its minimum at c, within a small fraction
    // of h. Every J here comes from the same quadrature (the 1 ms trapezoid of
    // `energy_metrics` on the sampled basis trajectory), so quadrature differences do
    // not blur the test; a point 1 % off the optimum fails it (checked when written).
    let at = |c: &[f64]| {
        let bt = direct::BasisTrajectory {
            poly7: p7.clone(),
            coeffs: c.to_vec(),
            nb: 10,
            m: 2,
        };
        energy_metrics(&model, &bt.sample("p", 1e-3), 1e-3).0
    };
    let j0 = at(&coeffs);
    assert!((j0 - ds.j).abs() < 1e-4 * ds.j, "{j0} vs {}", ds.j);
    let mut rng = palletizer_energy::rng::SplitMix64::new(5);
    let mut worst = 0.0f64;
    for _ in 0..20 {
        let d: Vec<f64> = coeffs.iter().map(|_| rng.range(-1e-3, 1e-3)).collect();
        let plus: Vec<f64> = coeffs.iter().zip(&d).map(|(c, d)| c + d).collect();
        let minus: Vec<f64> = coeffs.iter().zip(&d).map(|(c, d)| c - d).collect();
        let (jp, jm) = (at(&plus), at(&minus));
        let curvature = jp + jm - 2.0 * j0;
        assert!(
            curvature > 0.0,
            "not a minimum along a direction: {jp} {j0} {jm}"
        );
        // the parabola's minimum, in units of the step
        let offset = (jm - jp) / (2.0 * curvature);
        worst = worst.max(offset.abs());
    }
    eprintln!("largest offset of the minimum along a direction: {worst:.2e} steps");
    assert!(
        worst < 0.02,
        "the optimum is {worst} steps off along a direction"
    );
    eprintln!(
        "J direct {:.3} indirect {:.3} poly7 {j7:.3} trapezoid {jt:.3}; iterations {} / {}",
        ds.j, is.j, ds.iterations, is.iterations
    );
}

/// The closed-form derivatives of the reduced core (used by the planner for speed)
/// against dual numbers through the same model.
#[test]
fn closed_form_torque_jacobian_matches_dual_numbers() {
    use palletizer_energy::energy_optimal::{
        PlanningModel, torque_jacobians, torque_jacobians_dual,
    };
    let (d, dr) = palletizer_problem();
    let urdf = RigidCore::new(CoreKind::Urdf, Rdm::new(&d).unwrap()).unwrap();
    let fast = urdf.reduced().unwrap();
    let model = RobotModel::palletizer(&fast, &dr, 0.3);
    let mut s = model.scratch::<num_dual::Dual64>();
    let mut rng = palletizer_energy::rng::SplitMix64::new(17);
    for _ in 0..50 {
        let th = random_config(&mut rng, &d);
        let q = [th[0], th[1], th[2]];
        let dq: Vec<f64> = (0..3).map(|_| rng.range(-2.0, 2.0)).collect();
        let ddq: Vec<f64> = (0..3).map(|_| rng.range(-8.0, 8.0)).collect();
        assert!(model.torque_jacobian_closed_form(&q, &dq, &ddq).is_some());
        let a = torque_jacobians(&model, &mut s, &q, &dq, &ddq);
        let b = torque_jacobians_dual(&model, &mut s, &q, &dq, &ddq);
        for i in 0..3 {
            assert!((a.t[i] - b.t[i]).abs() < 1e-9 * (1.0 + b.t[i].abs()));
            for k in 0..3 {
                for (x, y) in [
                    (a.jq[i][k], b.jq[i][k]),
                    (a.jdq[i][k], b.jdq[i][k]),
                    (a.jddq[i][k], b.jddq[i][k]),
                ] {
                    assert!((x - y).abs() < 1e-9 * (1.0 + y.abs()), "{x} vs {y}");
                }
            }
        }
    }
}

/// The indirect solution satisfies the Euler-Lagrange eq. (14) of F = T_m^T T_m:
/// `F_q - d/dt F_dq + d^2/dt^2 F_ddq = 0`, evaluated independently of the solver: with
/// the URDF RNEA (the solver used the closed-form core) and dual-number partials at the
/// RK4 samples, the time derivatives by central differences on the 10 ms sample grid.
#[test]
fn indirect_solution_satisfies_its_euler_lagrange_equations() {
    use palletizer_energy::energy_optimal::{PlanningModel, torque_jacobians_dual};
    let (d, dr) = palletizer_problem();
    let urdf = RigidCore::new(CoreKind::Urdf, Rdm::new(&d).unwrap()).unwrap();
    let fast = urdf.clone().reduced().unwrap();
    let model = RobotModel::palletizer(&fast, &dr, 0.0);
    let p = Problem {
        model: &model,
        start: vec![1.37, 1.30, 2.99],
        goal: vec![0.0, 0.83, 2.19],
        duration: 1.0,
        boundary: Boundary::PositionVelocity,
        torque_limits: None,
        speed_limits: None,
    };
    let sol = indirect::solve(&p, &IndirectOptions::default()).unwrap();
    let check = RobotModel::palletizer(&urdf, &dr, 0.0);
    let mut s = check.scratch::<num_dual::Dual64>();
    let mut residual = |q: &[Vec<f64>], dq: &[Vec<f64>], ddq: &[Vec<f64>], h: f64| -> (f64, f64) {
        // gradients of F = |T|^2 at each sample
        let grads: Vec<[[f64; 3]; 3]> = (0..q.len())
            .map(|k| {
                let j = torque_jacobians_dual(&check, &mut s, &q[k], &dq[k], &ddq[k]);
                let mut g = [[0.0; 3]; 3];
                for x in 0..3 {
                    for i in 0..3 {
                        for m in 0..3 {
                            let d = [j.jq[m][i], j.jdq[m][i], j.jddq[m][i]][x];
                            g[x][i] += 2.0 * j.t[m] * d;
                        }
                    }
                }
                g
            })
            .collect();
        let mut worst: f64 = 0.0;
        let mut scale: f64 = 0.0;
        for k in 2..q.len() - 2 {
            for i in 0..3 {
                let fq = grads[k][0][i];
                let dfdq = (grads[k + 1][1][i] - grads[k - 1][1][i]) / (2.0 * h);
                let ddfddq =
                    (grads[k + 1][2][i] - 2.0 * grads[k][2][i] + grads[k - 1][2][i]) / (h * h);
                worst = worst.max((fq - dfdq + ddfddq).abs());
                scale = scale.max(fq.abs()).max(dfdq.abs());
            }
        }
        (worst, scale)
    };
    let tr = &sol.trajectory;
    let (worst, scale) = residual(&tr.q, &tr.dq, &tr.ddq, tr.dt);
    // the same check fails for a trajectory that is not optimal: the 7th-degree polynomial
    let p7 = Poly7::new(&p.start, &p.goal, 1.0).unwrap();
    let samples: Vec<(Vec<f64>, Vec<f64>, Vec<f64>)> =
        (0..tr.q.len()).map(|k| p7.at(k as f64 * tr.dt)).collect();
    let (q7, rest): (Vec<Vec<f64>>, Vec<(Vec<f64>, Vec<f64>)>) =
        samples.into_iter().map(|(a, b, c)| (a, (b, c))).unzip();
    let (dq7, ddq7): (Vec<Vec<f64>>, Vec<Vec<f64>>) = rest.into_iter().unzip();
    let (worst7, scale7) = residual(&q7, &dq7, &ddq7, tr.dt);
    assert!(
        worst7 > 0.1 * scale7,
        "poly7 EL residual {worst7:.3e} of {scale7:.3e}"
    );
    // central differences on a 10 ms grid: O(h^2) truncation, 7e-4 of the terms' size
    // here; 1 % leaves a margin (and the polynomial misses by far more, checked above)
    assert!(
        worst < 0.01 * scale,
        "EL residual {worst:.3e} against terms of {scale:.3e}"
    );
    eprintln!("EL residual {worst:.3e} of {scale:.3e}; poly7 {worst7:.3e} of {scale7:.3e}");
}

/// Joint 4 following joint 1 (`theta4 = yaw - theta1`, the carried box keeps its yaw):
/// the model's motor torques are those of the URDF RNEA (not the closed form the
/// planner uses) on all four joints with theta4, its rate and acceleration fed
/// explicitly; its closed-form Jacobian (chain rule through theta4) matches dual
/// numbers through the model. Physically: with theta4 following, the flange and the box
/// do not turn about the vertical, so joint 1's torque is the held model's minus the
/// distal bodies' vertical inertia times ddtheta1 (checked against the held model at
/// rest, dq = 0: the difference is exactly proportional to ddtheta1 and independent of
/// theta2, theta3, as the inertia about the vertical axis through the flange is; joints
/// 2 and 3 see no difference).
#[test]
fn theta4_following_theta1_matches_the_rnea_and_its_jacobian_dual_numbers() {
    use palletizer_energy::energy_optimal::{
        PlanningModel, torque_jacobians, torque_jacobians_dual,
    };
    let (d, dr) = palletizer_problem();
    let urdf = RigidCore::new(CoreKind::Urdf, Rdm::new(&d).unwrap()).unwrap();
    let fast = urdf.clone().reduced().unwrap();
    let yaw = 0.4;
    let model = RobotModel::palletizer_keeping_yaw(&fast, &dr, yaw);
    let mut s = model.scratch::<num_dual::Dual64>();
    let mut sf = model.scratch::<f64>();
    let mut rng = palletizer_energy::rng::SplitMix64::new(23);
    let mut inertia = Vec::new();
    for _ in 0..50 {
        let th = random_config(&mut rng, &d);
        let q = [th[0], th[1], th[2]];
        let dq: Vec<f64> = (0..3).map(|_| rng.range(-2.0, 2.0)).collect();
        let ddq: Vec<f64> = (0..3).map(|_| rng.range(-8.0, 8.0)).collect();
        // the URDF RNEA on four joints
        let q4 = [q[0], q[1], q[2], yaw - q[0]];
        let dq4 = [dq[0], dq[1], dq[2], -dq[0]];
        let ddq4 = [ddq[0], ddq[1], ddq[2], -ddq[0]];
        let tau = urdf.inverse_dynamics(&q4, &dq4, &ddq4);
        let mut tm = [0.0; 3];
        model.motor_torques(&mut sf, &q, &dq, &ddq, &mut tm);
        for k in 0..3 {
            let want = dr[k].rotor_inertia() * dr[k].ratio() * ddq[k] + tau[k] / dr[k].ratio();
            assert!(
                (tm[k] - want).abs() < 1e-9 * (1.0 + want.abs()),
                "joint {k}: {} vs {want}",
                tm[k]
            );
        }
        assert!(model.torque_jacobian_closed_form(&q, &dq, &ddq).is_some());
        let a = torque_jacobians(&model, &mut s, &q, &dq, &ddq);
        let b = torque_jacobians_dual(&model, &mut s, &q, &dq, &ddq);
        for i in 0..3 {
            assert!((a.t[i] - b.t[i]).abs() < 1e-9 * (1.0 + b.t[i].abs()));
            for k in 0..3 {
                for (x, y) in [
                    (a.jq[i][k], b.jq[i][k]),
                    (a.jdq[i][k], b.jdq[i][k]),
                    (a.jddq[i][k], b.jddq[i][k]),
                ] {
                    assert!((x - y).abs() < 1e-9 * (1.0 + y.abs()), "{x} vs {y}");
                }
            }
        }
        // against the held model, at rest (dq = 0)
        let held = RobotModel::palletizer(&fast, &dr, yaw - q[0]);
        let (mut a1, mut a2) = ([0.0; 3], [0.0; 3]);
        let z = [0.0; 3];
        model.motor_torques(&mut sf, &q, &z, &ddq, &mut a1);
        let mut sh = held.scratch::<f64>();
        held.motor_torques(&mut sh, &q, &z, &ddq, &mut a2);
        assert!((a1[1] - a2[1]).abs() < 1e-9 * (1.0 + a2[1].abs()));
        assert!((a1[2] - a2[2]).abs() < 1e-9 * (1.0 + a2[2].abs()));
        // link side: (held - following) * I = I_zz,distal * ddtheta1
        inertia.push((a2[0] - a1[0]) * dr[0].ratio() / ddq[0]);
    }
    let (lo, hi) = inertia
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(*x), b.max(*x))
        });
    assert!(
        lo > 0.5 && hi - lo < 1e-6 * hi,
        "distal vertical inertia {lo}..{hi} kg m^2"
    );
}

/// Joint 4 as the planning model's dependent joint (its drive is on the bus of the grid
/// energy): its motor torque `J_m4 I4 ddtheta4 + tau4 / I4` is the URDF RNEA's 4th
/// torque (not the closed form the planner uses) with theta4 fed explicitly, following
/// joint 1 (`ddtheta4 = -ddtheta1`) and held (`ddtheta4 = 0`); its closed-form Jacobian
/// row (the 4th) matches dual numbers through the model; its link rate map is `-1` on
/// joint 1 when following, zero when held. Physically, with the yaw kept the flange does
/// not turn about the vertical, so `tau4` is small against the held joint's (which turns
/// the flange with joint 1): checked on the sum over the samples.
#[test]
fn joint_4_as_a_dependent_joint_matches_the_rnea() {
    use palletizer_energy::energy_optimal::{
        PlanningModel, torque_jacobians, torque_jacobians_dual,
    };
    let (d, dr) = palletizer_problem();
    let urdf = RigidCore::new(CoreKind::Urdf, Rdm::new(&d).unwrap()).unwrap();
    let fast = urdf.clone().reduced().unwrap();
    let yaw = 0.4;
    let mut rng = palletizer_energy::rng::SplitMix64::new(29);
    let (mut following_tau4, mut held_tau4) = (0.0, 0.0);
    for _ in 0..50 {
        let th = random_config(&mut rng, &d);
        let q = [th[0], th[1], th[2]];
        let dq: Vec<f64> = (0..3).map(|_| rng.range(-2.0, 2.0)).collect();
        let ddq: Vec<f64> = (0..3).map(|_| rng.range(-8.0, 8.0)).collect();
        for follows in [true, false] {
            let model = if follows {
                RobotModel::palletizer_keeping_yaw(&fast, &dr, yaw)
            } else {
                RobotModel::palletizer(&fast, &dr, th[3])
            };
            assert_eq!(model.dependents(), 1);
            let map = model.dependent_rate_map(0);
            assert_eq!(map[..3], if follows { [-1.0, 0.0, 0.0] } else { [0.0; 3] });
            let (t4, dt4, ddt4) = if follows {
                (yaw - q[0], -dq[0], -ddq[0])
            } else {
                (th[3], 0.0, 0.0)
            };
            let tau = urdf.inverse_dynamics(
                &[q[0], q[1], q[2], t4],
                &[dq[0], dq[1], dq[2], dt4],
                &[ddq[0], ddq[1], ddq[2], ddt4],
            );
            let want = dr[3].rotor_inertia() * dr[3].ratio() * ddt4 + tau[3] / dr[3].ratio();
            let mut sf = model.scratch::<f64>();
            let mut tm = [0.0; 4];
            model.motor_torques_with_dependents(&mut sf, &q, &dq, &ddq, &mut tm);
            assert!(
                (tm[3] - want).abs() < 1e-9 * (1.0 + want.abs()),
                "follows {follows}: {} vs {want}",
                tm[3]
            );
            if follows {
                following_tau4 += tau[3].abs();
            } else {
                held_tau4 += tau[3].abs();
            }
            let mut s = model.scratch::<num_dual::Dual64>();
            let a = torque_jacobians(&model, &mut s, &q, &dq, &ddq);
            let b = torque_jacobians_dual(&model, &mut s, &q, &dq, &ddq);
            assert!((a.t[3] - want).abs() < 1e-9 * (1.0 + want.abs()));
            assert!((b.t[3] - want).abs() < 1e-9 * (1.0 + want.abs()));
            for k in 0..3 {
                for (x, y) in [
                    (a.jq[3][k], b.jq[3][k]),
                    (a.jdq[3][k], b.jdq[3][k]),
                    (a.jddq[3][k], b.jddq[3][k]),
                ] {
                    assert!((x - y).abs() < 1e-9 * (1.0 + y.abs()), "{x} vs {y}");
                }
            }
        }
    }
    println!("sum |tau4|: following {following_tau4:.3e} N m, held {held_tau4:.3e} N m");
    assert!(following_tau4 < 1e-3 * held_tau4);
}
