//! The return moves of the pick-point search's whole-stack comparison (issue 11): from
//! every place back to the pick with the empty gripper.
//!
//! Independent checks:
//! - time reversal: the planning model has no friction (the friction estimate enters
//!   only the grid energy), so `tau(t)` of a motion played backwards is `tau(T - t)` of
//!   the motion (`M ddq + C(q, dq) dq + G`, even in `dq`), J is the same, and the
//!   J-optimal return is the J-optimal task reversed: their J agree to the solver's
//!   tolerance, on the empty model as on the loaded one;
//! - the empty model is another model: its J differs from the loaded one's by far more
//!   than that tolerance (the payload is 110 kg at the tool);
//! - end to end: the whole stack's returns are those plans summed, each J-optimal return
//!   draws no more J than the poly7 return of its ends and duration (poly7 is in the
//!   planner's family), and J_S of eq. (19) stays the tasks' alone.

mod common;
use palletizer_energy::dynamics::rnea::Rdm;
use palletizer_energy::experiments::config::Robot;
use palletizer_energy::experiments::pick_point::{self, Context, Job};
use palletizer_energy::experiments::robot::empty_gripper;
use palletizer_energy::experiments::{Silent, planning};
use palletizer_energy::scenario::{ExperimentConfig, Scenario};

/// The test scenario in a directory of its own per test (`name`): the tests run in
/// parallel.
fn scenario(name: &str, prototype: bool) -> std::path::PathBuf {
    let sections = format!(
        r#"[stack]
box_size = [0.35, 0.35, 0.20]
counts = [2, 2, 2]
center = [1.4, 0.0, 0.6]
[search]
d_min = 0.8
elevations = 3
azimuths = 4
mean_speed = 1.5
refine = false
[planning]
boundary = "full"
jerk_penalty = 1e-2
basis = 6
[compare]
prototype = {prototype}
"#
    );
    common::search_scenario::search_scenario("ret", name, &sections)
}

/// The whole-stack comparison's context of the scenario at `p` (the search's, with the
/// link speed limits), on `robot` (loaded or empty), given to `f`.
fn with_context<R>(p: &std::path::Path, robot: &Robot, f: impl FnOnce(&Context) -> R) -> R {
    let scn = Scenario::from_file(p).unwrap();
    let ExperimentConfig::PickPointSearch(cfg) = &scn.experiment else {
        panic!("a pick-point search")
    };
    common::search_context::with_grid_context(cfg, robot, |grid| {
        f(&Context {
            speed_limits: Some(planning::speed_limits(&robot.desc, &robot.drives)),
            ..grid.clone()
        })
    })
}

/// Relative agreement of the J-optimal task and its reversed problem: LM stops at a
/// relative decrease of 1e-8 per iteration (the search's tolerance), so two solves of
/// the same optimum from mirrored starts agree to about 1e-7; 1e-5 leaves a margin of 100.
const REVERSAL_TOLERANCE: f64 = 1e-5;

fn search(p: &std::path::Path, robot: &Robot) -> pick_point::SearchOutcome {
    let scn = Scenario::from_file(p).unwrap();
    let ExperimentConfig::PickPointSearch(cfg) = &scn.experiment else {
        panic!("a pick-point search")
    };
    let job = Job {
        config: cfg,
        shard: (0, 1),
        merged: None,
        clearance: pick_point::ClearanceMode::Lazy,
    };
    pick_point::run(job, robot, &Silent).unwrap()
}

#[test]
fn a_return_is_the_task_reversed_in_time_and_the_empty_model_is_another_model() {
    let p = scenario("reversal", false);
    let robot = Scenario::from_file(&p).unwrap().load_robot().unwrap();
    let empty = empty_gripper(&robot).unwrap();
    let point = search(&p, &robot).comparison.unwrap().pick_point;
    let plan = |r: &Robot| {
        with_context(&p, r, |ctx| {
            let pick = ctx.kin.inverse_yaw(point, pick_point::GRID_YAW).unwrap();
            (0..ctx.boxes.len())
                .map(|b| {
                    let t = ctx.task(&pick, b, None).unwrap();
                    let r = ctx.return_task(&pick, b, None).unwrap();
                    assert_eq!(t.traj.poly7.duration, r.traj.poly7.duration);
                    (t.j, r.j)
                })
                .collect::<Vec<_>>()
        })
    };
    let loaded = plan(&robot);
    let bare = plan(&empty);
    for (b, ((tl, rl), (te, re))) in loaded.iter().zip(&bare).enumerate() {
        for (what, t, r) in [("loaded", tl, rl), ("empty", te, re)] {
            assert!(
                (t - r).abs() <= REVERSAL_TOLERANCE * t,
                "box {b} ({what}): task J {t} against its return's {r}"
            );
        }
        assert!(
            (tl - te).abs() > 0.05 * tl,
            "box {b}: the empty gripper's J {te} is the loaded one's {tl}"
        );
    }
}

#[test]
fn the_whole_stack_reports_the_returns_apart_from_j_s() {
    let p = scenario("sums", true);
    let robot = Scenario::from_file(&p).unwrap().load_robot().unwrap();
    let c = search(&p, &robot)
        .comparison
        .expect("a whole-stack comparison");
    let r = &c.returns;
    // the returns summed box by box on the empty model, from the optimum
    let empty = empty_gripper(&robot).unwrap();
    let (j, e) = with_context(&p, &empty, |ctx| {
        let pick = ctx
            .kin
            .inverse_yaw(c.pick_point, pick_point::GRID_YAW)
            .unwrap();
        let mut warm: Option<Vec<f64>> = None;
        let (mut j, mut e) = (0.0, 0.0);
        for b in 0..ctx.boxes.len() {
            let t = ctx.return_task(&pick, b, warm.as_deref()).unwrap();
            j += t.j;
            e += t.e;
            warm = Some(t.traj.coeffs);
        }
        (j, e)
    });
    assert_eq!(
        (r.optimal_j.to_bits(), r.optimal_e.to_bits()),
        (j.to_bits(), e.to_bits())
    );
    // J_S stays the tasks'
    let tasks: f64 = with_context(&p, &robot, |ctx| {
        let pick = ctx
            .kin
            .inverse_yaw(c.pick_point, pick_point::GRID_YAW)
            .unwrap();
        let mut warm: Option<Vec<f64>> = None;
        let mut j = 0.0;
        for b in 0..ctx.boxes.len() {
            let t = ctx.task(&pick, b, warm.as_deref()).unwrap();
            j += t.j;
            warm = Some(t.traj.coeffs);
        }
        j
    });
    assert_eq!(c.optimal_j_s.to_bits(), tasks.to_bits());
    // poly7 is in the family: no J-optimal return draws more J (the torque limits, which
    // could make it, are not reached by these light moves: the test fails if they are)
    assert!(r.optimal_j <= r.poly7_j, "{} > {}", r.optimal_j, r.poly7_j);
    assert!(
        r.optimal_j < 0.9 * c.optimal_j_s,
        "empty returns {} against loaded tasks {}",
        r.optimal_j,
        c.optimal_j_s
    );
    // the prototype played the empty returns
    for v in [r.optimal_e_grid, r.poly7_e_grid] {
        let v = v.expect("played in the prototype");
        assert!(v.iter().all(|x| x.is_finite()), "{v:?}");
    }
    assert!(
        r.substeps > 2,
        "the empty returns at the loaded robot's step"
    );
    println!("{c:#?}");
}

#[test]
fn the_returns_step_resolves_the_empty_joint_4_and_refuses_an_unresolvable_one() {
    use palletizer_energy::experiments::pick_point::compare::{MAX_SUBSTEPS, resolving_substeps};
    use palletizer_energy::virtual_prototype::VpmSettings;
    let p = scenario("step", false);
    let robot = Scenario::from_file(&p).unwrap().load_robot().unwrap();
    let settings = VpmSettings::default();
    let theta = [0.3, 1.0, 2.0, -0.3];
    let steps = |r: &Robot| resolving_substeps(r, &Rdm::new(&r.desc).unwrap(), &theta, &settings);
    // loaded: joint 4 turns the 110 kg box (M_44 about 2.3 kg m^2): the default step
    assert_eq!(steps(&robot).unwrap(), settings.substeps);
    // empty: the flange alone; the rule restated on its own M_44 (a check of the plumbing:
    // joint 4 is the one that sets the step)
    let empty = empty_gripper(&robot).unwrap();
    let m44 = Rdm::new(&empty.desc).unwrap().mass_matrix(&theta)[(3, 3)];
    let d = &empty.drives[3];
    let h = (m44 / d.stiffness()).sqrt().min(0.5 * m44 / d.damping());
    let n = steps(&empty).unwrap();
    assert_eq!(n, (settings.output_dt / h).ceil() as usize);
    assert!(n > settings.substeps && n <= MAX_SUBSTEPS, "{n}");
    // a flange of 1 g: no step the prototype accepts resolves it: an error naming joint 4
    let mut bare = empty.clone();
    bare.desc.set_link_mass("flange", 1e-3).unwrap();
    let e = steps(&bare).unwrap_err().to_string();
    assert!(
        e.contains("joint 4") && e.contains("gripper's inertia"),
        "{e}"
    );
}
