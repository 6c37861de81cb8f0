//! Palletizing moves the earlier global-polynomial planner failed on (issue 11; the
//! piecewise family now plans them), and the two inner methods against each other. The tasks:
//! the Fig. 6 pick (0, 1.6, 1.0) m to the top of box (3, 2, 5), (1.85, 0, 1.0) m, and of
//! box (1, 1, 5), (1.15, -0.35, 1.0) m, of the 3 x 3 x 7 stack of
//! scenarios/palletizing_cycle.toml (0.35 x 0.35 x 0.2 m boxes centred on (1.5, 0, 0.7)
//! m, no gap), yaw 0, the tool point the carried box's top; the planning model of the
//! energy comparison (URDF core, joints 1-3, yaw kept), the drive limits of
//! `experiments::planning::joint_limits`.

mod common;
use common::fig6_moves::{self, Setting};
use palletizer_energy::energy_optimal::PlanError;
use palletizer_energy::energy_optimal::direct::{
    self, DirectOptions, MovesMethod, MovesObjective, MovesOptions, MovesPlan, MovesProblem,
};

const BOX_325: [f64; 3] = [1.85, 0.0, 1.0];
const BOX_115: [f64; 3] = [1.15, -0.35, 1.0];
const FIG6_PLACE: [f64; 3] = fig6_moves::PLACE;

struct Task {
    place: [f64; 3],
    duration: f64,
    lift: f64,
    approach: f64,
    /// With the drive limits (else none: the speed rows at 10 times the limit).
    limits: bool,
}

struct Outcome {
    plan: Result<MovesPlan, PlanError>,
    /// J + jerk penalty of the same task without moves and without limits (LM).
    free_objective: f64,
    /// Horizontal deviation over the 1 ms samples of the lift and the approach, from the
    /// sampled trajectory (independent of the planner's own check), m.
    deviation: Option<[f64; 2]>,
}

fn run(t: &Task, opt: &MovesOptions) -> Outcome {
    let fig = Setting::new();
    let model = fig.model();
    let mut p = MovesProblem {
        lift: t.lift,
        approach: t.approach,
        ..fig.problem(&model, t.place, t.duration, MovesObjective::J)
    };
    if !t.limits {
        for l in &mut p.limits {
            l.speed *= 10.0;
            l.torque = false;
        }
    }
    let kin = &fig.kin;
    let (a, b) = (
        kin.inverse_yaw(fig6_moves::PICK, 0.0).unwrap(),
        kin.inverse_yaw(t.place, 0.0).unwrap(),
    );
    let (free, _) = direct::solve(&p.base, &opt.direct, None).unwrap();
    let plan = direct::solve_moves(&p, opt, None);
    let deviation = plan.as_ref().ok().map(|m| {
        let ends = [kin.tool_position(&a), kin.tool_position(&b)];
        let tr = &m.solution.trajectory;
        let mut dev = [0.0f64; 2];
        let (mut q, mut dq, mut ddq) = (vec![0.0; 3], vec![0.0; 3], vec![0.0; 3]);
        let steps = (t.duration / 1e-3).round() as usize;
        for i in 0..=steps {
            let time = i as f64 * 1e-3;
            let e = if time <= m.t_lift {
                0
            } else if time >= m.t_approach {
                1
            } else {
                continue;
            };
            palletizer_energy::trajectory::Trajectory::eval(tr, time, &mut q, &mut dq, &mut ddq);
            let p = kin.tool_position(&q);
            dev[e] = dev[e].max((p[0] - ends[e][0]).hypot(p[1] - ends[e][1]));
        }
        dev
    });
    Outcome {
        plan,
        free_objective: free.objective,
        deviation,
    }
}

/// Horizontal deviation allowed within the vertical segments at the 1 ms samples, as in
/// tests/moves.rs: 1e-9 m (the family is vertical by construction; rounding is about
/// 1e-15 m).
const MAX_HORIZONTAL: f64 = 1e-9;

/// A converged plan: vertical at every 1 ms sample to [`MAX_HORIZONTAL`], the heights
/// to 1 um, its objective at least the one without moves and limits (a relaxation).
fn check(name: &str, o: &Outcome) -> f64 {
    let m = o.plan.as_ref().unwrap_or_else(|e| panic!("{name}: {e}"));
    let dev = o.deviation.unwrap();
    println!(
        "{name}: objective {:.3} (without moves {:.3}), J {:.2}, s {:.4} {:.4}, deviation {:.2} {:.2} mm, {} iterations, {} evaluations",
        m.solution.objective,
        o.free_objective,
        m.j,
        m.s_lift,
        m.s_approach,
        1e3 * dev[0],
        1e3 * dev[1],
        m.solution.iterations,
        m.evaluations
    );
    for e in 0..2 {
        assert!(dev[e] < MAX_HORIZONTAL, "{name}: segment {e}: {} m", dev[e]);
        assert!(
            m.height_error[e] < 1e-6,
            "{name}: height {e}: {}",
            m.height_error[e]
        );
    }
    assert!(m.solution.objective >= o.free_objective, "{name}");
    m.solution.objective
}

/// Box (3, 2, 5) with lift 0.1 m and approach 0.3 m in T = 1.5 s: with the earlier
/// global-polynomial family the BFGS route did not converge (gradient ~1e27, the
/// violation stuck at 1.3e-3 of a vertical row); the piecewise family has no vertical
/// rows.
#[test]
fn box_325_with_a_long_approach_converges() {
    let t = Task {
        place: BOX_325,
        duration: 1.5,
        lift: 0.1,
        approach: 0.3,
        limits: true,
    };
    let opt = MovesOptions::default();
    check("box (3, 2, 5), 1.5 s", &run(&t, &opt));
}

/// In T = 1 s, box (3, 2, 5) (approach 0.3 m) and box (1, 1, 5) (approach 0.1 m) do not
/// converge with the drive limits, and that is a finding, not the bug: their last
/// iterates violate joint 1's limits along the transfer (joint 1 turns 1.57 rad, resp.
/// 2.0 rad, while the lift and the approach hold it still). Without the drive limits
/// both converge, and that plan needs more than joint 1's link speed limit or peak
/// torque (an independent sign that the limits bind); with them the solve fails with the
/// typed limit error naming the joint whose limit its last iterate violates most, the
/// value above the limit (never a plan). Measured 2026-12-12 (piecewise family): box
/// (3, 2, 5) joint 1's peak torque, 116.2 against 100 N m; box (1, 1, 5) joint 1's,
/// 109.7 against 100 N m.
#[test]
fn one_second_tasks_converge_without_the_drive_limits_and_fail_typed_with_them() {
    let opt = MovesOptions::default();
    let fig = Setting::new();
    let limit = fig.limits()[0];
    for (name, place, approach) in [
        ("box (3, 2, 5), 1 s", BOX_325, 0.3),
        ("box (1, 1, 5), 1 s", BOX_115, 0.1),
    ] {
        let mut t = Task {
            place,
            duration: 1.0,
            lift: 0.1,
            approach,
            limits: false,
        };
        let free = run(&t, &opt);
        check(name, &free);
        let m = free.plan.unwrap();
        let tr = &m.solution.trajectory;
        let (mut q, mut dq, mut ddq) = (vec![0.0; 3], vec![0.0; 3], vec![0.0; 3]);
        let mut speed = 0.0f64;
        for i in 0..=1000 {
            palletizer_energy::trajectory::Trajectory::eval(
                tr,
                i as f64 * 1e-3,
                &mut q,
                &mut dq,
                &mut ddq,
            );
            speed = speed.max(dq[0].abs());
        }
        assert!(
            speed > limit.speed || m.solution.max_abs_tm[0] > limit.peak,
            "{name}: the plan without limits keeps joint 1's ({speed} rad/s, {} N m)",
            m.solution.max_abs_tm[0]
        );
        t.limits = true;
        match run(&t, &opt).plan {
            Err(PlanError::LimitsInfeasible {
                joint,
                needed,
                limit,
            })
            | Err(PlanError::SpeedInfeasible {
                joint,
                needed,
                limit,
            }) => {
                println!("{name} with the drive limits: joint {joint} {needed:.4} > {limit:.4}");
                assert!((1..=3).contains(&joint), "{name}: joint {joint}");
                assert!(needed > limit, "{name}: {needed} {limit}");
            }
            other => panic!("{name}: {:?}", other.map(|m| m.solution.objective)),
        }
    }
}

/// The two inner methods on the Fig. 6 task (lift = approach = 0.1 m, T = 1 s, the drive
/// limits, basis 12): Levenberg-Marquardt and BFGS reach the same objective to 1e-4
/// relative. BFGS stops at a gradient of 1e-4 |f_0|, which leaves about 1e-5 of the
/// objective (`MovesOptions::gradient_tolerance`), so the bound is that times 10;
/// measured 3147.616 both (piecewise family, 2026-12-12). Both also agree on the
/// segment times to 1e-3 (measured 0.1143 / 0.8847 both).
#[test]
fn levenberg_marquardt_and_bfgs_agree() {
    let t = Task {
        place: FIG6_PLACE,
        duration: 1.0,
        lift: 0.1,
        approach: 0.1,
        limits: true,
    };
    let mut res = vec![];
    for method in [MovesMethod::LevenbergMarquardt, MovesMethod::Bfgs] {
        let opt = MovesOptions {
            method,
            ..Default::default()
        };
        let o = run(&t, &opt);
        let f = check(&format!("Fig. 6 task, {method:?}"), &o);
        let m = o.plan.unwrap();
        res.push((f, m.s_lift, m.s_approach));
    }
    let (lm, bf) = (res[0], res[1]);
    assert!((lm.0 - bf.0).abs() <= 1e-4 * bf.0, "{lm:?} vs {bf:?}");
    assert!(
        (lm.1 - bf.1).abs() <= 1e-3 && (lm.2 - bf.2).abs() <= 1e-3,
        "{lm:?} vs {bf:?}"
    );
}

/// The grid energy is not a sum of squares: Levenberg-Marquardt on it is bad input.
#[test]
fn levenberg_marquardt_refuses_the_grid_objective() {
    let fig = Setting::new();
    let model = fig.model();
    let p = fig.problem(&model, FIG6_PLACE, 1.0, MovesObjective::GridEnergy);
    let opt = MovesOptions {
        method: MovesMethod::LevenbergMarquardt,
        direct: DirectOptions {
            basis: 8,
            ..MovesOptions::default().direct
        },
        ..Default::default()
    };
    assert!(matches!(
        direct::solve_moves(&p, &opt, None),
        Err(PlanError::BadInput(_))
    ));
}

/// The objective against the basis and the quadrature points per vertical piece (not a check;
/// `cargo test --release --test moves_robust -- --ignored --nocapture`): the Fig. 6 task
/// (T = 1 s) and the palletizing_cycle task without its cell (box (1, 1, 5), T = 1.5 s),
/// lift = approach = 0.1 m, the drive limits.
#[test]
#[ignore]
fn basis_and_nodes_study() {
    for (name, place, duration) in [("Fig. 6", FIG6_PLACE, 1.0), ("cycle", BOX_115, 1.5)] {
        for k in [8, 16, 24] {
            for basis in [12, 14, 16, 18] {
                let opt = MovesOptions {
                    direct: DirectOptions {
                        basis,
                        quadrature: (3 * basis).max(40),
                        ..MovesOptions::default().direct
                    },
                    vertical_quadrature: k,
                    ..Default::default()
                };
                let t = Task {
                    place,
                    duration,
                    lift: 0.1,
                    approach: 0.1,
                    limits: true,
                };
                let t0 = std::time::Instant::now();
                let o = run(&t, &opt);
                let wall = t0.elapsed().as_secs_f64();
                match (&o.plan, o.deviation) {
                    (Ok(m), Some(d)) => println!(
                        "{name} K {k} basis {basis}: objective {:.3} J {:.2} dev {:.2} {:.2} mm, {} it, {wall:.3} s",
                        m.solution.objective,
                        m.j,
                        1e3 * d[0],
                        1e3 * d[1],
                        m.solution.iterations
                    ),
                    (Err(e), _) => println!("{name} K {k} basis {basis}: {e} ({wall:.3} s)"),
                    _ => unreachable!(),
                }
            }
        }
    }
}

/// Basis 8, cold and warm from the point-to-point J optimum (the search's setting; not a
/// check).
#[test]
#[ignore]
fn basis8_study() {
    let fig = Setting::new();
    let model = fig.model();
    for (place, tt) in [(FIG6_PLACE, 1.0), (BOX_115, 1.5)] {
        let p = fig.problem(&model, place, tt, MovesObjective::J);
        for basis in [8, 10, 12] {
            let opt = MovesOptions {
                direct: DirectOptions {
                    basis,
                    ..MovesOptions::default().direct
                },
                ..Default::default()
            };
            let (_, warm) = direct::solve(&p.base, &opt.direct, None).unwrap();
            for w in [None, Some(&warm[..])] {
                let t0 = std::time::Instant::now();
                let r = direct::solve_moves(&p, &opt, w);
                let wall = t0.elapsed().as_secs_f64();
                match r {
                    Ok(m) => println!(
                        "{place:?} basis {basis} warm {}: objective {:.3}, {} it, {wall:.4} s",
                        w.is_some(),
                        m.solution.objective,
                        m.solution.iterations
                    ),
                    Err(e) => println!(
                        "{place:?} basis {basis} warm {}: {e} ({wall:.3} s)",
                        w.is_some()
                    ),
                }
            }
        }
    }
}
