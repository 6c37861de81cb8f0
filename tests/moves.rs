//! Palletizing moves (issue 11): the tool Jacobian, the moves solve on the earlier Fig. 6
//! task of `energy_optimal_vs_poly7`, (0, 1.6, 1.0) m to (1.85, 0.35, 1.0) m (vertical lift and approach, the segment times, both
//! objectives, local optimality), and path constraints of known geometry (kept at
//! every 1 ms sample; an impossible one fails with the typed error).

mod common;
use common::*;
use palletizer_energy::drives::{Drives, Regeneration};
use palletizer_energy::dynamics::core::RigidCore;
use palletizer_energy::energy_optimal::direct::{
    self, DirectOptions, JointLimits, MovesObjective, MovesOptions, MovesPlan, MovesProblem,
};
use palletizer_energy::energy_optimal::grid::GridModel;
use palletizer_energy::energy_optimal::path::{PathConstraint, Segment, ToolPoint};
use palletizer_energy::energy_optimal::{Boundary, PlanError, Problem, RobotModel};
use palletizer_energy::kinematics::PalletizerKinematics;
use palletizer_energy::trajectory::Trajectory;

/// Everything the Fig. 6 task needs.
struct Setup {
    kin: PalletizerKinematics,
    core: RigidCore,
    drives: Drives,
    limits: Vec<JointLimits>,
    pick: [f64; 4],
    place: [f64; 4],
}

fn setup() -> Setup {
    let d = palletizer();
    let l = loops(&d);
    let kin = PalletizerKinematics::from_description(&d, "tcp", &l.combined_limit).unwrap();
    let drives = drives(&d);
    let limits = palletizer_energy::experiments::planning::joint_limits(&d, &drives, 3, true);
    let pick = kin.inverse_yaw([0.0, 1.6, 1.0], 0.0).unwrap();
    let place = kin.inverse_yaw([1.85, 0.35, 1.0], 0.0).unwrap();
    Setup {
        core: planning_core(&d),
        kin,
        drives,
        limits,
        pick,
        place,
    }
}

fn base<'a>(model: &'a RobotModel<'a>, s: &Setup) -> Problem<'a, RobotModel<'a>> {
    Problem {
        model,
        start: s.pick[..3].to_vec(),
        goal: s.place[..3].to_vec(),
        duration: 1.0,
        boundary: Boundary::Full { jerk_penalty: 1e-2 },
        torque_limits: Some(s.limits.iter().map(|l| l.peak).collect()),
        speed_limits: Some(s.limits.iter().map(|l| l.speed).collect()),
    }
}

fn solve(
    s: &Setup,
    objective: MovesObjective,
    path: Option<&dyn PathConstraint>,
    opt: &MovesOptions,
    warm: Option<&[f64]>,
) -> Result<MovesPlan, PlanError> {
    let model = RobotModel::palletizer_keeping_yaw(&s.core, &s.drives, 0.0);
    // joints 1-3 and joint 4 (keeping the yaw) on the bus, as the energy comparison's
    let grid = GridModel::of_model(&s.drives, &model, Regeneration::BrakeResistor);
    let p = MovesProblem {
        base: base(&model, s),
        tool: &s.kin,
        lift: 0.1,
        approach: 0.1,
        grid: &grid,
        limits: s.limits.clone(),
        objective,
        path,
    };
    direct::solve_moves(&p, opt, warm)
}

fn report(name: &str, m: &MovesPlan) {
    println!(
        "{name}: J {:.1}, objective {:.2}, grid {:?}, s_l {:.4} s_a {:.4}, dev {:.2e} {:.2e} m, height {:.1e} {:.1e} m, path {:?}, viol {:.1e}, {} it, {} evals, {} solves, {} checks",
        m.j,
        m.solution.objective,
        m.grid_energy,
        m.s_lift,
        m.s_approach,
        m.vertical_deviation[0],
        m.vertical_deviation[1],
        m.height_error[0],
        m.height_error[1],
        m.path_max,
        m.violation,
        m.solution.iterations,
        m.evaluations,
        m.solves,
        m.check_points
    );
}

/// Central differences of `tool_position` against the tool Jacobian at random
/// configurations: step 1e-6 rad, so truncation `h^2 |p'''| / 6 ~ 1e-12` m/rad and
/// rounding `1e-16 * 2 m / 1e-6 ~ 2e-10`; tolerance 1e-8 m/rad. theta4 does not move the
/// tool point (the Jacobian has no fourth column): checked too.
#[test]
fn tool_jacobian_matches_finite_differences() {
    let s = setup();
    let d = palletizer();
    let mut rng = palletizer_energy::rng::SplitMix64::new(5);
    let h = 1e-6;
    for _ in 0..50 {
        let th = random_config(&mut rng, &d);
        let j = s.kin.tool_jacobian(&th);
        for k in 0..4 {
            let (mut a, mut b) = (th, th);
            a[k] += h;
            b[k] -= h;
            let (pa, pb) = (s.kin.tool_position(&a), s.kin.tool_position(&b));
            for i in 0..3 {
                let fd = (pa[i] - pb[i]) / (2.0 * h);
                let an = if k < 3 { j[i][k] } else { 0.0 };
                assert!(
                    (fd - an).abs() < 1e-8,
                    "{th:?}: dp{i}/dtheta{k} {an} vs {fd}"
                );
            }
        }
        // the ToolPoint view over the planned joints is the same Jacobian
        let mut jac = [0.0; 9];
        let p = s.kin.tool_point(&th[..3], Some(&mut jac));
        assert_eq!(p, s.kin.tool_position(&th));
        for i in 0..3 {
            for k in 0..3 {
                assert_eq!(jac[i * 3 + k], j[i][k]);
            }
        }
    }
}

/// The tool point along a planned trajectory at time t.
fn tool_at(s: &Setup, traj: &dyn Trajectory, t: f64) -> [f64; 3] {
    let (mut q, mut dq, mut ddq) = (vec![0.0; 3], vec![0.0; 3], vec![0.0; 3]);
    traj.eval(t, &mut q, &mut dq, &mut ddq);
    s.kin.tool_position(&q)
}

/// Independent check of a plan's vertical segments from its sampled trajectory: the
/// largest horizontal distance from the pick (t <= t_lift) and the place
/// (t >= t_approach) over the 1 ms samples, and z at t_lift and t_approach.
fn vertical_check(s: &Setup, m: &MovesPlan) -> ([f64; 2], [f64; 2]) {
    let tr = &m.solution.trajectory;
    let ends = [s.kin.tool_position(&s.pick), s.kin.tool_position(&s.place)];
    let mut dev = [0.0f64; 2];
    for i in 0..=1000 {
        let t = i as f64 * 1e-3;
        let e = if t <= m.t_lift {
            0
        } else if t >= m.t_approach {
            1
        } else {
            continue;
        };
        let p = tool_at(s, tr, t);
        dev[e] = dev[e].max((p[0] - ends[e][0]).hypot(p[1] - ends[e][1]));
    }
    // z at the segment ends from the basis trajectory itself (not a 1 ms sample)
    let mut st = vec![[0.0; 4]; 3];
    let mut z = [0.0; 2];
    for (e, t) in [(0, m.t_lift), (1, m.t_approach)] {
        m.traj.state(t, &mut st);
        let th: Vec<f64> = st.iter().map(|x| x[0]).collect();
        z[e] = s.kin.tool_position(&th)[2] - ends[e][2];
    }
    (dev, z)
}

/// Horizontal deviation allowed within the vertical segments at the 1 ms samples:
/// 1e-9 m. The family is vertical by construction (the joints there are the closed-form
/// IK of points on the line), so what is left is rounding: the IK and the forward
/// kinematics in f64 on lengths of about 2 m, about `2 m * 1e-16 * (a few operations)
/// ~ 1e-15 m` (measured 4.4e-16 to 6.8e-16 m on the plans here, 2026-12-12). The bound leaves a factor of about 1e5 for the
/// sampled trajectory's evaluation and is six orders of magnitude below the 1.1-1.7 mm
/// of the earlier global-polynomial family with three vertical nodes per segment.
const MAX_HORIZONTAL: f64 = 1e-9;

/// The tests' plans: basis 14 (the default 12 is the bench's; see [`certify`] for why
/// the certificate is run from 14).
fn test_options() -> MovesOptions {
    let d = MovesOptions::default();
    MovesOptions {
        direct: DirectOptions {
            basis: 14,
            ..d.direct.clone()
        },
        ..d
    }
}

/// A plan of the Fig. 6 task with lift = approach = 0.1 m: vertical at every 1 ms sample
/// of its segments (to [`MAX_HORIZONTAL`]), z at s_l (s_a) is pick (place) + 0.1 m to
/// 1 um (exact by construction up to rounding: measured 1e-16 m), `0 < s_l < s_a < 1` with the
/// minimum gap, and its objective at least the optimum without the moves (a relaxation
/// of the same objective: J + jerk penalty by Levenberg-Marquardt without limits; the
/// grid energy by `solve_grid` with the same drive limits).
fn check_plan(s: &Setup, m: &MovesPlan, unconstrained: f64) {
    let (dev, z) = vertical_check(s, m);
    println!("independent check: deviation {dev:?} m, z - z_end at s_l, s_a {z:?} m");
    for e in 0..2 {
        assert!(dev[e] < MAX_HORIZONTAL, "segment {e}: {} m", dev[e]);
        assert!((dev[e] - m.vertical_deviation[e]).abs() < 1e-12);
        assert!((z[e] - 0.1).abs() < 1e-6, "height {e}: {}", z[e]);
    }
    let gap = MovesOptions::default().min_gap;
    assert!(m.s_lift >= gap * (1.0 - 1e-4) && m.s_approach - m.s_lift >= gap * (1.0 - 1e-4));
    assert!(m.s_approach <= 1.0 - gap * (1.0 - 1e-4));
    assert!(m.solution.boundary_residual < 1e-9);
    println!(
        "objective with moves {:.3}, without {unconstrained:.3}",
        m.solution.objective
    );
    assert!(
        m.solution.objective >= unconstrained,
        "{} < {unconstrained}",
        m.solution.objective
    );
}

/// Re-solves from perturbed starts (coefficients +- 0.05 rad, s_l and s_a +- 0.03, the
/// vertical laws' rates kept) and with a larger basis (16, from the optimum padded with
/// zeros, and cold) find no value lower by more than 0.5 % (the local-minimum
/// certificate of issue 10), for a plan of basis 14. Measured 2026-12-12 (the piecewise
/// family): J + jerk 3145.78 (basis 14), 3145.36 (16 warm, -0.013 %), 3145.32 (16 cold,
/// -0.015 %); grid 4232.91, 4232.08 (-0.020 %), 4232.06 (-0.020 %) with joints 1-3's
/// drives; with joint 4's on the bus (2026-12-13) 4254.99, 4254.14 (-0.020 %), 4254.12
/// (-0.020 %), the perturbed starts -0.0002 % and -0.0001 %.
fn certify(s: &Setup, objective: MovesObjective, m: &MovesPlan) {
    let opt = test_options();
    let nb = opt.direct.basis;
    let mut rng = palletizer_energy::rng::SplitMix64::new(77);
    let best = m.solution.objective;
    let mut values = vec![];
    for _ in 0..2 {
        let mut w: Vec<f64> = m
            .coeffs
            .iter()
            .map(|c| c + rng.range(-0.05, 0.05))
            .collect();
        w.push(m.s_lift + rng.range(-0.03, 0.03));
        w.push(m.s_approach + rng.range(-0.03, 0.03));
        w.extend(m.rates);
        let r = solve(s, objective, None, &opt, Some(&w)).unwrap();
        values.push(("perturbed".to_string(), r.solution.objective));
    }
    let big = MovesOptions {
        direct: DirectOptions {
            basis: nb + 2,
            ..opt.direct.clone()
        },
        ..opt.clone()
    };
    let mut w = vec![];
    for i in 0..3 {
        w.extend_from_slice(&m.coeffs[i * nb..(i + 1) * nb]);
        w.extend([0.0, 0.0]);
    }
    w.extend([m.s_lift, m.s_approach]);
    w.extend(m.rates);
    let r = solve(s, objective, None, &big, Some(&w)).unwrap();
    values.push((format!("basis {} warm", nb + 2), r.solution.objective));
    let r = solve(s, objective, None, &big, None).unwrap();
    values.push((format!("basis {} cold", nb + 2), r.solution.objective));
    for (what, v) in values {
        println!(
            "{what}: {v:.4} against {best:.4} ({:+.4} %)",
            100.0 * (v / best - 1.0)
        );
        assert!(
            v >= best * (1.0 - 5e-3),
            "{what}: {v} below {best} by more than 0.5 %"
        );
    }
}

#[test]
fn j_with_moves_is_vertical_and_a_local_minimum() {
    let s = setup();
    let m = solve(&s, MovesObjective::J, None, &test_options(), None).unwrap();
    report("J with moves", &m);
    let model = RobotModel::palletizer_keeping_yaw(&s.core, &s.drives, 0.0);
    let free = Problem {
        torque_limits: None,
        speed_limits: None,
        ..base(&model, &s)
    };
    let (f, _) = direct::solve(&free, &test_options().direct, None).unwrap();
    println!("J without moves (no limits) {:.1}", f.j);
    check_plan(&s, &m, f.objective);
    certify(&s, MovesObjective::J, &m);
}

#[test]
fn grid_energy_with_moves_is_vertical_and_a_local_minimum() {
    let s = setup();
    let m = solve(&s, MovesObjective::GridEnergy, None, &test_options(), None).unwrap();
    report("grid energy with moves", &m);
    let model = RobotModel::palletizer_keeping_yaw(&s.core, &s.drives, 0.0);
    // the same objective as the moves' (joint 4 on the bus)
    let grid = GridModel::of_model(&s.drives, &model, Regeneration::BrakeResistor);
    let opt = test_options().direct;
    let g = direct::solve_grid(&base(&model, &s), &grid, &s.limits, &opt, None).unwrap();
    println!(
        "grid energy without moves {:.2} J, J {:.1}",
        g.grid_energy, g.solution.j
    );
    check_plan(&s, &m, g.solution.objective);
    assert!(m.grid_energy.unwrap() <= m.solution.objective);
    certify(&s, MovesObjective::GridEnergy, &m);
}

/// Test-only path constraints of known geometry on the tool point, with analytic
/// gradients through the tool Jacobian.
enum Shape {
    /// Stay outside the ball: `g = (R - |p - c|) / R`.
    Ball { centre: [f64; 3], radius: f64 },
    /// Stay below the plane z = top: `g = (z - top) / 0.1 m`.
    Ceiling { top: f64 },
}

struct Geometry<'k> {
    kin: &'k PalletizerKinematics,
    shape: Shape,
}

impl PathConstraint for Geometry<'_> {
    fn value(&self, _seg: Segment, theta: &[f64], grad: Option<&mut [f64]>) -> f64 {
        let mut jac = [0.0; 9];
        let p = self.kin.tool_point(theta, Some(&mut jac));
        match self.shape {
            Shape::Ball { centre, radius } => {
                let d: Vec<f64> = (0..3).map(|i| p[i] - centre[i]).collect();
                let r = d.iter().map(|v| v * v).sum::<f64>().sqrt();
                if let Some(g) = grad {
                    for k in 0..3 {
                        g[k] = -(0..3).map(|i| d[i] * jac[i * 3 + k]).sum::<f64>() / (r * radius);
                    }
                }
                (radius - r) / radius
            }
            Shape::Ceiling { top } => {
                if let Some(g) = grad {
                    for k in 0..3 {
                        g[k] = jac[6 + k] / 0.1;
                    }
                }
                (p[2] - top) / 0.1
            }
        }
    }
    fn describe(&self, _seg: Segment, theta: &[f64]) -> String {
        let p = self.kin.tool_position(theta);
        match self.shape {
            Shape::Ball { centre, radius } => {
                let d = (0..3)
                    .map(|i| (p[i] - centre[i]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                format!("tool {:.1} cm inside the ball", 100.0 * (radius - d))
            }
            Shape::Ceiling { top } => {
                format!("tool {:.1} cm above the ceiling", 100.0 * (p[2] - top))
            }
        }
    }
}

/// The test-only ball's gradient against central differences (step 1e-6 rad; smooth
/// away from the centre, tolerance 1e-7 per rad of a value of order 1).
#[test]
fn test_ball_gradient_matches_finite_differences() {
    let s = setup();
    let ball = Geometry {
        kin: &s.kin,
        shape: Shape::Ball {
            centre: [1.0, 1.0, 1.2],
            radius: 0.3,
        },
    };
    let d = palletizer();
    let mut rng = palletizer_energy::rng::SplitMix64::new(9);
    for _ in 0..20 {
        let th = random_config(&mut rng, &d);
        let mut g = [0.0; 3];
        ball.value(Segment::Transfer, &th[..3], Some(&mut g));
        for k in 0..3 {
            let (mut a, mut b) = (th, th);
            a[k] += 1e-6;
            b[k] -= 1e-6;
            let fd = (ball.value(Segment::Transfer, &a[..3], None)
                - ball.value(Segment::Transfer, &b[..3], None))
                / 2e-6;
            assert!((fd - g[k]).abs() < 1e-7, "{k}: {} vs {fd}", g[k]);
        }
    }
}

/// A ball of radius 0.15 m centred on the J-with-moves plan's tool point at t = 0.5 s
/// (the plan goes through its centre): the re-planned motion keeps the tool outside it
/// at every 1 ms sample (to the path tolerance 1e-3 of the radius, 0.15 mm, checked here
/// from the sampled trajectory), its objective is at least that of the plan without the
/// ball, and the moves stay vertical.
#[test]
fn a_ball_in_the_way_is_avoided_at_every_sample() {
    let s = setup();
    let opt = MovesOptions::default();
    let free = solve(&s, MovesObjective::J, None, &opt, None).unwrap();
    let centre = tool_at(&s, &free.solution.trajectory, 0.5);
    let radius = 0.15;
    let ball = Geometry {
        kin: &s.kin,
        shape: Shape::Ball { centre, radius },
    };
    let m = solve(&s, MovesObjective::J, Some(&ball), &opt, None).unwrap();
    report("J with moves and the ball", &m);
    let mut closest = f64::INFINITY;
    for i in 0..=1000 {
        let p = tool_at(&s, &m.solution.trajectory, i as f64 * 1e-3);
        let d = (0..3)
            .map(|k| (p[k] - centre[k]).powi(2))
            .sum::<f64>()
            .sqrt();
        closest = closest.min(d);
    }
    println!("closest approach to the centre {closest:.5} m (radius {radius} m)");
    assert!(closest >= radius * (1.0 - opt.path_tolerance), "{closest}");
    assert!(m.path_max.unwrap() <= opt.path_tolerance);
    assert!(m.solution.objective >= free.solution.objective);
    let (dev, _) = vertical_check(&s, &m);
    assert!(
        dev[0] < MAX_HORIZONTAL && dev[1] < MAX_HORIZONTAL,
        "{dev:?}"
    );
}

/// A ball around the place point makes the task impossible: the fixed end violates it,
/// and the solve fails with the typed error at t = T in the approach, naming what the
/// constraint describes.
#[test]
fn a_ball_over_the_place_is_infeasible_at_the_end() {
    let s = setup();
    let ball = Geometry {
        kin: &s.kin,
        shape: Shape::Ball {
            centre: s.kin.tool_position(&s.place),
            radius: 0.05,
        },
    };
    let e = solve(
        &s,
        MovesObjective::J,
        Some(&ball),
        &MovesOptions::default(),
        None,
    )
    .unwrap_err();
    println!("{e}");
    match e {
        PlanError::PathInfeasible {
            time,
            segment,
            value,
            what,
        } => {
            assert_eq!(segment, Segment::Approach);
            assert!((time - 1.0).abs() < 1e-12 && value > 0.99, "{time} {value}");
            assert!(what.contains("inside the ball"), "{what}");
        }
        e => panic!("{e:?}"),
    }
}

/// A ceiling 5 cm above the pick (and the place) contradicts the 10 cm lift in the
/// middle of the motion: the solve fails with the typed error in a segment, at a time
/// inside the motion, never with a plan.
#[test]
fn a_ceiling_below_the_lift_is_infeasible() {
    let s = setup();
    let ceiling = Geometry {
        kin: &s.kin,
        shape: Shape::Ceiling {
            top: s.kin.tool_position(&s.pick)[2] + 0.05,
        },
    };
    let opt = MovesOptions {
        max_outer: 12,
        ..Default::default()
    };
    let e = solve(&s, MovesObjective::J, Some(&ceiling), &opt, None).unwrap_err();
    println!("{e}");
    match e {
        PlanError::PathInfeasible {
            time, value, what, ..
        } => {
            assert!(
                time > 0.0 && time < 1.0 && value > opt.path_tolerance,
                "{time} {value}"
            );
            assert!(what.contains("above the ceiling"), "{what}");
        }
        e => panic!("{e:?}"),
    }
}

/// Basis-size study (not a check; `cargo test --release --test moves -- --ignored`):
/// MB basis, MGRID=1 for the grid objective.
#[test]
#[ignore]
fn basis_study() {
    let s = setup();
    let env = |k: &str, d: f64| {
        std::env::var(k)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(d)
    };
    let opt = MovesOptions {
        direct: DirectOptions {
            basis: env("MB", 12.0) as usize,
            quadrature: env("MQ", 40.0) as usize,
            ..Default::default()
        },
        vertical_quadrature: env("MK", 16.0) as usize,
        ..Default::default()
    };
    let obj = if env("MGRID", 0.0) > 0.0 {
        MovesObjective::GridEnergy
    } else {
        MovesObjective::J
    };
    let t0 = std::time::Instant::now();
    match solve(&s, obj, None, &opt, None) {
        Ok(m) => report(&format!("basis {}", opt.direct.basis), &m),
        Err(e) => println!("{e}"),
    }
    println!("{:.2} s", t0.elapsed().as_secs_f64());
}

/// The joint trajectory of a plan is C2 at the junctions t_l and t_a (theta, dtheta and
/// ddtheta continuous, `moves_piecewise`), by finite differences across them: the left
/// and right limits at `t_j -+ d` (d = 1e-6 s) differ by at most `2 d M + 1e-9` (M the
/// larger next derivative on the two sides); a jump of an unmatched derivative would be
/// of the order of the derivative itself, and the jerk, which the family does not
/// match, does jump (checked, so the test sees a jump where there is one). On each side
/// the reported rates are the derivatives of the angles, of the rates and of the
/// accelerations (central differences with step 1e-6 s: truncation `h^2 M / 6`, with
/// the transfer's degree-19 polynomials' higher derivatives up to about 1e7 rad/s^5
/// about 2e-5; tolerance 1e-5 relative to the larger of the derivative and 1 plus 1e-4).
#[test]
fn a_plan_is_c2_at_the_junctions() {
    let s = setup();
    let m = solve(&s, MovesObjective::J, None, &MovesOptions::default(), None).unwrap();
    let st = |t: f64| {
        let mut o = vec![[0.0; 4]; 3];
        m.traj.state(t, &mut o);
        o
    };
    let d = 1e-6;
    for tj in [m.t_lift, m.t_approach] {
        let (l, r) = (st(tj - d), st(tj + d));
        let mut jerk_jump = 0.0f64;
        for i in 0..3 {
            for k in 0..3 {
                let next = l[i][k + 1].abs().max(r[i][k + 1].abs());
                let jump = (l[i][k] - r[i][k]).abs();
                let bound = 2.0 * d * next + 1e-9;
                println!(
                    "t = {tj:.4}, joint {i}, derivative {k}: jump {jump:.3e} (bound {bound:.3e})"
                );
                assert!(
                    jump <= bound,
                    "joint {i} derivative {k} jumps {jump} at {tj}"
                );
            }
            jerk_jump = jerk_jump.max((l[i][3] - r[i][3]).abs());
        }
        println!("t = {tj:.4}: largest jerk jump {jerk_jump:.3e} rad/s^3");
        assert!(
            jerk_jump > 1e-3,
            "no jerk jump at {tj}: the test would not see one"
        );
        for side in [-1.0, 1.0] {
            let t = tj + side * 1e-4;
            let h = 1e-6;
            let (a, b, c) = (st(t - h), st(t + h), st(t));
            for i in 0..3 {
                for k in 0..3 {
                    let fd = (b[i][k] - a[i][k]) / (2.0 * h);
                    assert!(
                        (fd - c[i][k + 1]).abs() <= 1e-5 * c[i][k + 1].abs().max(1.0) + 1e-4,
                        "joint {i} derivative {k} at {t}: {fd} vs {}",
                        c[i][k + 1]
                    );
                }
            }
        }
    }
}

/// J of a plan by its quadrature (Gauss-Legendre on each piece, `MovesPlan::j`) against
/// J of its 1 ms samples by the trapezoidal rule (`energy_optimal::energy_metrics`, the
/// planning model's motor torques on the sampled theta, dtheta, ddtheta): two
/// integrations of the same model, so this checks the quadrature and the pieces' time
/// maps, not the model. The trapezoidal rule's error is about `h^2 / 12 |f''| T`; with
/// the torques' curvature near the lift that is measured at about 1e-6 relative
/// (printed); the tolerance 1e-4 relative.
#[test]
fn j_by_quadrature_matches_the_sampled_trajectory() {
    let s = setup();
    let m = solve(&s, MovesObjective::J, None, &MovesOptions::default(), None).unwrap();
    let model = RobotModel::palletizer_keeping_yaw(&s.core, &s.drives, 0.0);
    let (j, _, _) =
        palletizer_energy::energy_optimal::energy_metrics(&model, &m.solution.trajectory, 1e-3);
    println!(
        "J by quadrature {:.6}, by the 1 ms samples {j:.6} ({:+.3e} relative)",
        m.j,
        j / m.j - 1.0
    );
    assert!((j / m.j - 1.0).abs() < 1e-4, "{} vs {j}", m.j);
}
