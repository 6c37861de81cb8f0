//! The grid-energy objective (issue 10): the model's grid energy, its smoothing error,
//! the grid-optimal plan's optimality against the other trajectories, its limits, and
//! the closed-form copper energy of the cubic and the quintic.

mod common;
use common::*;
use palletizer_energy::drives::{DriveSpec, Drives, Regeneration};
use palletizer_energy::energy_optimal::direct::{self, DirectOptions, JointLimits};
use palletizer_energy::energy_optimal::grid::{GridModel, grid_energy_of};
use palletizer_energy::energy_optimal::{
    Boundary, ConstantInertia, Problem, RobotModel, energy_metrics,
};
use palletizer_energy::kinematics::PalletizerKinematics;
use palletizer_energy::trajectory::{Poly7, Sampled, Trajectory, Trapezoid};

/// The earlier Fig. 6 task of `scenarios/energy_optimal_vs_poly7.toml` (conveyor
/// (0, 1.6, 1.0) m to (1.85, 0.35, 1.0) m; the shipped file now transfers between via
/// points): joints 1-3 at both ends.
fn task() -> ([f64; 4], [f64; 4]) {
    let d = palletizer();
    let l = loops(&d);
    let kin = PalletizerKinematics::from_description(&d, "tcp", &l.combined_limit).unwrap();
    (
        kin.inverse([0.0, 1.6, 1.0], 0.0).unwrap(),
        kin.inverse([1.85, 0.35, 1.0], 0.0).unwrap(),
    )
}

/// Joint limits of the planned joints from the drives and the URDF speeds.
fn joint_limits(drives: &Drives, urdf_speed: &[f64]) -> Vec<JointLimits> {
    (0..3)
        .map(|k| {
            let s = drives[k].spec();
            JointLimits {
                peak: s.torque_limit,
                corner: s.corner_speed,
                slope: (s.torque_at_speed_limit - s.torque_limit)
                    / (s.speed_limit - s.corner_speed),
                speed: urdf_speed[k].min(s.speed_limit / s.ratio),
                torque: true,
            }
        })
        .collect()
}

/// The grid-optimal plan of the Fig. 6 task (basis 12, the comparison's settings; the
/// grid model with joint 4, held, on the bus) has the lowest model grid energy of the four trajectories (poly7, trapezoid, J-optimal,
/// itself), measured exactly (no smoothing) at 1 ms; the smoothing changes the value by
/// less than 0.5 %; its torques and speeds keep the limits at 1 ms.
#[test]
fn grid_optimal_has_the_lowest_model_grid_energy() {
    let d = palletizer();
    let dr = drives(&d);
    let core = planning_core(&d);
    let model = RobotModel::palletizer(&core, &dr, 0.0);
    let (a, b) = task();
    let urdf_speed: Vec<f64> = (0..3).map(|k| d.joints[d.active[k]].velocity).collect();
    let limits = joint_limits(&dr, &urdf_speed);
    let problem = Problem {
        model: &model,
        start: a[..3].to_vec(),
        goal: b[..3].to_vec(),
        duration: 1.0,
        boundary: Boundary::Full { jerk_penalty: 1e-2 },
        torque_limits: Some(limits.iter().map(|l| l.peak).collect()),
        speed_limits: None,
    };
    let opt = DirectOptions {
        basis: 12,
        quadrature: 40,
        ..Default::default()
    };
    // joints 1-3 and the held joint 4 on the bus
    let grid = GridModel::of_model(&dr, &model, Regeneration::BrakeResistor);
    let t0 = std::time::Instant::now();
    let (jopt, _) = direct::solve(&problem, &opt, None).unwrap();
    let tj = t0.elapsed().as_secs_f64();
    let t0 = std::time::Instant::now();
    let gs = direct::solve_grid(&problem, &grid, &limits, &opt, None).unwrap();
    let tg = t0.elapsed().as_secs_f64();
    println!(
        "J solve {tj:.2} s; grid solve {tg:.2} s, {} iterations, {} evaluations, violation {:.1e}",
        gs.solution.iterations, gs.evaluations, gs.violation
    );
    let p7 = Poly7::new(&a[..3], &b[..3], 1.0).unwrap();
    let tz = Trapezoid::new(&a[..3], &b[..3], 1.0, 0.25).unwrap();
    let e = |t: &dyn Trajectory| grid_energy_of(&model, &grid, t, 1e-3);
    let named: [(&str, &dyn Trajectory); 4] = [
        ("poly7", &p7),
        ("trapezoid", &tz),
        ("energy_optimal", &jopt.trajectory),
        ("grid_optimal", &gs.solution.trajectory),
    ];
    let mut values = vec![];
    for (name, t) in named {
        let m = e(t);
        let (j, _, _) = energy_metrics(&model, t, 1e-3);
        println!(
            "{name:>15}: grid {:.1} J (brake resistor) {:.1} J (regenerate), copper {:.1} J, inverter {:.1} J, friction {:.1} J, J {:.0}",
            m.grid[0], m.grid[1], m.copper, m.inverter, m.friction, j
        );
        values.push(m.grid[0]);
    }
    let best = values[3];
    for (k, v) in values[..3].iter().enumerate() {
        assert!(best <= *v, "{k}: {v} < grid optimum {best}");
    }
    // smoothing and quadrature against the exact 1 ms value
    let rel = (gs.grid_energy - best).abs() / best;
    println!(
        "smoothed quadrature {:.2} J vs exact {best:.2} J: {rel:.2e}",
        gs.grid_energy
    );
    assert!(rel < 5e-3, "{rel}");
    // limits at 1 ms (the solver's tolerance is 1e-4 at its check points)
    let tr = &gs.solution.trajectory;
    let mut q = vec![0.0; 3];
    let mut dq = q.clone();
    let mut ddq = q.clone();
    let steps = 1000;
    for i in 0..=steps {
        tr.eval(i as f64 * 1e-3, &mut q, &mut dq, &mut ddq);
        for k in 0..3 {
            assert!(dq[k].abs() <= limits[k].speed * 1.002, "speed {k} at {i}");
        }
    }
    assert_eq!(gs.solution.limits_met, Some(true));
}

/// With equal `R_eq / k_t^2` on all joints the model's copper energy is that constant
/// times J (no friction, so `T_m` is the rigid torque): the J-optimal plan then has the
/// lowest copper energy of the baselines and itself.
#[test]
fn equal_copper_coefficients_make_j_proportional_to_copper() {
    let d = palletizer();
    let dr = drives(&d)
        .map(|x| DriveSpec {
            torque_constant: 1.5,
            winding_resistance: 0.2,
            friction_viscous: 0.0,
            friction_coulomb: 0.0,
            ..x.clone()
        })
        .unwrap();
    let core = planning_core(&d);
    let model = RobotModel::palletizer(&core, &dr, 0.0);
    let (a, b) = task();
    let problem = Problem {
        model: &model,
        start: a[..3].to_vec(),
        goal: b[..3].to_vec(),
        duration: 1.0,
        boundary: Boundary::Full { jerk_penalty: 1e-2 },
        torque_limits: None,
        speed_limits: None,
    };
    let (jopt, _) = direct::solve(&problem, &DirectOptions::default(), None).unwrap();
    let grid = GridModel::new(&dr, 3, Regeneration::BrakeResistor);
    let c = 3.0 * 0.2 / (1.5 * 1.5);
    let p7 = Poly7::new(&a[..3], &b[..3], 1.0).unwrap();
    let tz = Trapezoid::new(&a[..3], &b[..3], 1.0, 0.25).unwrap();
    let copper_opt = grid_energy_of(&model, &grid, &jopt.trajectory, 1e-3).copper;
    for t in [&p7 as &dyn Trajectory, &tz] {
        let (j, _, _) = energy_metrics(&model, t, 1e-3);
        let cu = grid_energy_of(&model, &grid, t, 1e-3).copper;
        // the same trapezoidal rule on both sides
        assert!((cu - c * j).abs() < 1e-9 * cu, "{cu} vs {}", c * j);
        assert!(copper_opt < cu);
    }
}

/// Closed form: one axis, no gravity, unit motor-side inertia (`T = ddq`), ideal
/// inverter: the copper energy of the cubic and the quintic unit moves in unit time is
/// `(R_eq / k_t^2) J` with J = 12 and 280/11 (eq. (10) of `6t^2-... ` profiles). The
/// references come from the closed forms, not from the code.
#[test]
fn copper_energy_of_the_cubic_and_the_poly7_in_closed_form() {
    let d = palletizer();
    let dr = drives(&d)
        .map(|x| DriveSpec {
            ratio: 1.0,
            friction_viscous: 0.0,
            friction_coulomb: 0.0,
            inverter_loss_linear: 0.0,
            inverter_loss_quadratic: 0.0,
            ..x.clone()
        })
        .unwrap();
    let model = ConstantInertia { n: 1, scale: 1.0 };
    let grid = GridModel::new(&dr, 1, Regeneration::Regenerate);
    let c = dr[0].copper_coefficient();
    // cubic 3t^2 - 2t^3: ddq = 6 - 12 t, J = integral (6 - 12t)^2 = 12
    let n = 100_000;
    let h = 1.0 / n as f64;
    let (mut q, mut dq, mut ddq) = (vec![], vec![], vec![]);
    for i in 0..=n {
        let t = i as f64 * h;
        q.push(vec![3.0 * t * t - 2.0 * t * t * t]);
        dq.push(vec![6.0 * t - 6.0 * t * t]);
        ddq.push(vec![6.0 - 12.0 * t]);
    }
    let cubic = Sampled::new("cubic", h, q, dq, ddq).unwrap();
    let cu = grid_energy_of(&model, &grid, &cubic, h).copper;
    assert!(
        (cu - c * 12.0).abs() < 1e-6 * c * 12.0,
        "{cu} vs {}",
        c * 12.0
    );
    let p7 = Poly7::new(&[0.0], &[1.0], 1.0).unwrap();
    let cu = grid_energy_of(&model, &grid, &p7, 1e-5).copper;
    let want = c * 280.0 / 11.0;
    assert!((cu - want).abs() < 1e-6 * want, "{cu} vs {want}");
}

/// Speed limits are constraints of the J solve too: with joint 1's limit lowered below
/// the J optimum's peak (2.0 rad/s), the optimum keeps it at every 1 ms sample (within
/// LIMIT_TOLERANCE, 1e-3 relative) and its J is at least the unconstrained one; a limit
/// below the mean speed the move needs (1.38 rad in 1 s) is reported infeasible, naming
/// the joint (with the torque limits off, so that the speed is the worst violation).
#[test]
fn speed_limits_constrain_the_j_optimum() {
    let d = palletizer();
    let dr = drives(&d);
    let core = planning_core(&d);
    let model = RobotModel::palletizer(&core, &dr, 0.0);
    let (a, b) = task();
    let problem = |s1: f64| Problem {
        model: &model,
        start: a[..3].to_vec(),
        goal: b[..3].to_vec(),
        duration: 1.0,
        boundary: Boundary::Full { jerk_penalty: 1e-2 },
        torque_limits: Some(vec![100.0, 70.0, 70.0]),
        speed_limits: Some(vec![s1, 3.0, 3.0]),
    };
    let opt = DirectOptions::default();
    let (free, _) = direct::solve(&problem(10.0), &opt, None).unwrap();
    let peak = |s: &Sampled| {
        let mut q = vec![0.0; 3];
        let (mut dq, mut ddq) = (q.clone(), q.clone());
        (0..=1000).fold(0.0f64, |m, i| {
            s.eval(i as f64 * 1e-3, &mut q, &mut dq, &mut ddq);
            m.max(dq[0].abs())
        })
    };
    let p_free = peak(&free.trajectory);
    println!(
        "unconstrained peak joint 1 speed {p_free:.3} rad/s, J {:.2}",
        free.j
    );
    assert!(p_free > 2.1, "the test needs an active limit: {p_free}");
    let (con, _) = direct::solve(&problem(2.0), &opt, None).unwrap();
    let p_con = peak(&con.trajectory);
    println!(
        "constrained to 2.0 rad/s: peak {p_con:.4} rad/s, J {:.2}",
        con.j
    );
    assert!(p_con <= 2.0 * (1.0 + 1e-3), "{p_con}");
    assert!(con.j >= free.j * (1.0 - 1e-9), "{} < {}", con.j, free.j);
    // without torque limits, so that the speed is the worst violation
    let slow = Problem {
        torque_limits: None,
        ..problem(1.0)
    };
    let e = direct::solve(&slow, &opt, None).unwrap_err();
    assert!(
        matches!(
            e,
            palletizer_energy::energy_optimal::PlanError::SpeedInfeasible { joint: 1, .. }
        ),
        "{e}"
    );
}

/// The planner's link speed limit is `min(URDF velocity, motor limit / I)`; a URDF joint
/// without a velocity limit (0, URDF's "none") leaves the motor's limit, never a zero
/// limit that would make every plan infeasible.
#[test]
fn a_urdf_without_velocity_limits_leaves_the_motor_limit() {
    let mut d = palletizer();
    let dr = drives(&d);
    let shipped = palletizer_energy::experiments::planning::joint_limits(&d, &dr, 3, true);
    for k in 0..3 {
        let urdf = d.joints[d.active[k]].velocity;
        let motor = dr[k].speed_limit() / dr[k].ratio();
        assert_eq!(shipped[k].speed, urdf.min(motor));
    }
    let j0 = d.active[0];
    d.joints[j0].velocity = 0.0;
    let l = palletizer_energy::experiments::planning::joint_limits(&d, &dr, 3, true);
    assert_eq!(l[0].speed, dr[0].speed_limit() / dr[0].ratio());
}

/// Joint 4's drive in the model's grid energy (joint 4 following joint 1 to keep the
/// yaw, and held): the copper, inverter, friction and mechanical energies of the
/// 4-joint grid model ([`GridModel::of_model`]) minus those of the planned joints' model
/// ([`GridModel::new`] with 3) are joint 4's, recomputed here independently: its
/// link-side torque from the URDF RNEA (not the closed form the model uses) with theta4
/// fed explicitly, the rotor, the friction estimate and the drive's axis power, on the
/// same 1 ms trapezoidal rule, along poly7 of the earlier Fig. 6 task. The parts are sums
/// over the axes (the grid energy itself is not: the bus policy is nonlinear), so the
/// difference is joint 4's alone; the tolerance 1e-6 relative (plus 1e-9 J) covers the
/// closed form's verification residual against the RNEA. With the yaw kept, joint 4 moves
/// (`dtheta4 = -dtheta1`) and does mechanical and friction work; held, it does none but
/// draws the copper and inverter losses of the torque that turns the flange with joint 1.
#[test]
fn joint_4_in_the_grid_energy_matches_the_rnea() {
    use palletizer_energy::dynamics::core::CoreKind;
    use palletizer_energy::dynamics::rnea::Rdm;
    use palletizer_energy::energy_optimal::PlanningModel;
    let d = palletizer();
    let dr = drives(&d);
    let core = planning_core(&d);
    let urdf =
        palletizer_energy::dynamics::core::RigidCore::new(CoreKind::Urdf, Rdm::new(&d).unwrap())
            .unwrap();
    let (a, b) = task();
    let yaw = 0.0;
    let p7 = Poly7::new(&a[..3], &b[..3], 1.0).unwrap();
    let d4 = &dr[3];
    for follows in [true, false] {
        let model = if follows {
            RobotModel::palletizer_keeping_yaw(&core, &dr, yaw)
        } else {
            RobotModel::palletizer(&core, &dr, a[3])
        };
        let all = GridModel::of_model(&dr, &model, Regeneration::BrakeResistor);
        assert_eq!(all.joints(), 4);
        let three = GridModel::new(&dr, 3, Regeneration::BrakeResistor);
        let e4 = grid_energy_of(&model, &all, &p7, 1e-3);
        let e3 = grid_energy_of(&model, &three, &p7, 1e-3);
        let (mut cu, mut inv, mut fr, mut mech) = (0.0, 0.0, 0.0, 0.0);
        let steps = 1000;
        let h = 1.0 / steps as f64;
        let (mut q, mut dq, mut ddq) = (vec![0.0; 3], vec![0.0; 3], vec![0.0; 3]);
        for k in 0..=steps {
            let w = if k == 0 || k == steps { 0.5 * h } else { h };
            p7.eval(k as f64 * h, &mut q, &mut dq, &mut ddq);
            let (t4, dt4, ddt4) = if follows {
                (yaw - q[0], -dq[0], -ddq[0])
            } else {
                (a[3], 0.0, 0.0)
            };
            let tau = urdf.inverse_dynamics(
                &[q[0], q[1], q[2], t4],
                &[dq[0], dq[1], dq[2], dt4],
                &[ddq[0], ddq[1], ddq[2], ddt4],
            );
            let speed = d4.ratio() * dt4;
            let rigid = d4.rotor_inertia() * d4.ratio() * ddt4 + tau[3] / d4.ratio();
            let friction = d4.friction_viscous() * speed + d4.friction_coulomb() * speed.signum();
            let friction = if speed == 0.0 { 0.0 } else { friction };
            let p = d4.axis_power(rigid + friction, speed);
            cu += w * p.copper;
            inv += w * p.inverter;
            fr += w * friction * speed;
            mech += w * p.mechanical;
        }
        println!(
            "joint 4 (follows {follows}): copper {cu:.4} J, inverter {inv:.4} J, friction {fr:.4} J, mechanical {mech:.4} J; grid {:.2} J with it, {:.2} J without",
            e4.grid[0], e3.grid[0]
        );
        for (what, model_share, want) in [
            ("copper", e4.copper - e3.copper, cu),
            ("inverter", e4.inverter - e3.inverter, inv),
            ("friction", e4.friction - e3.friction, fr),
            ("mechanical", e4.mechanical - e3.mechanical, mech),
        ] {
            assert!(
                (model_share - want).abs() <= 1e-6 * want.abs() + 1e-9,
                "follows {follows}, {what}: {model_share} vs {want}"
            );
        }
        assert!(cu > 0.0 && inv > 0.0);
        assert!(e4.grid[0] > e3.grid[0]);
        if follows {
            assert!(fr > 0.0 && mech.abs() > 0.0);
        } else {
            assert_eq!((fr, mech), (0.0, 0.0));
        }
        let _ = model.dependents();
    }
}

/// The damped Newton solve of the grid objective (generalized Gauss-Newton with a secant
/// correction, `GridMethod::Newton`) reaches the optimum BFGS (`solve_grid`'s default)
/// reaches, on the current Fig. 6 task (via points 0.3 m above the conveyor and the
/// stack box, the yaw kept, joint 4 on the bus, the drive limits; basis 12, cold, the
/// comparison's settings): the objectives agree to 0.05 % (both stop at a gradient of
/// 1e-6 of the start's objective per unit coefficient; measured 2026-12-12: within
/// 1e-11, Newton 127 iterations, BFGS 154), and the grid-optimal certificate holds for
/// the Newton optimum: 3 re-solves from perturbed starts (+-0.05 rad) with basis 16
/// (Newton too) find nothing lower by more than 0.5 % (measured +0.099 %). Iteration
/// counts are printed, not asserted (no timing in tests: `benches/grid_energy.rs`).
#[test]
fn newton_reaches_the_bfgs_optimum_and_is_certified() {
    use palletizer_energy::energy_optimal::direct::{GridMethod, solve_grid_with};
    let d = palletizer();
    let dr = drives(&d);
    let l = loops(&d);
    let kin = PalletizerKinematics::from_description(&d, "tcp", &l.combined_limit).unwrap();
    let core = planning_core(&d);
    let a = kin.inverse_yaw([0.0, -1.6, 1.3], 0.0).unwrap();
    let b = kin.inverse_yaw([1.15, -0.35, 1.3], 0.0).unwrap();
    let model = RobotModel::palletizer_keeping_yaw(&core, &dr, 0.0);
    let grid = GridModel::of_model(&dr, &model, Regeneration::BrakeResistor);
    let limits = palletizer_energy::experiments::planning::joint_limits(&d, &dr, 3, true);
    let problem = Problem {
        model: &model,
        start: a[..3].to_vec(),
        goal: b[..3].to_vec(),
        duration: 1.0,
        boundary: Boundary::Full { jerk_penalty: 1e-2 },
        torque_limits: Some(limits.iter().map(|l| l.peak).collect()),
        speed_limits: None,
    };
    let opt = |nb: usize| DirectOptions {
        basis: nb,
        quadrature: (3 * nb).max(40),
        ..Default::default()
    };
    let newton =
        solve_grid_with(&problem, &grid, &limits, &opt(12), None, GridMethod::Newton).unwrap();
    let bfgs = direct::solve_grid(&problem, &grid, &limits, &opt(12), None).unwrap();
    let rel = (newton.solution.objective - bfgs.solution.objective) / bfgs.solution.objective;
    println!(
        "newton {:.4} J ({} iterations, {} evaluations); bfgs {:.4} J ({} iterations, {} evaluations): {rel:.2e}",
        newton.solution.objective,
        newton.solution.iterations,
        newton.evaluations,
        bfgs.solution.objective,
        bfgs.solution.iterations,
        bfgs.evaluations
    );
    assert!(rel.abs() < 5e-4, "{rel}");
    assert_eq!(newton.solution.limits_met, Some(true));
    let mut rng = palletizer_energy::rng::SplitMix64::new(2017);
    for _ in 0..3 {
        let start: Vec<f64> = (0..3 * 16).map(|_| rng.range(-0.05, 0.05)).collect();
        let c = solve_grid_with(
            &problem,
            &grid,
            &limits,
            &opt(16),
            Some(&start),
            GridMethod::Newton,
        )
        .unwrap();
        let lower = (newton.solution.objective - c.solution.objective) / newton.solution.objective;
        println!(
            "certificate re-solve (basis 16): {:.4} J, {} iterations, {:+.3} % below",
            c.solution.objective,
            c.solution.iterations,
            100.0 * lower
        );
        assert!(lower <= 5e-3, "{lower}");
    }
}
