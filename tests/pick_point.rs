//! The pick-point search on a small stack and a coarse grid: warm starts do not change
//! the result (cold evaluation of every candidate agrees), thread count and sharding do
//! not change it at all, unreachable regions are reported, and a stack symmetric about
//! the x-z plane gives a J_S map symmetric in beta.

mod common;
use common::*;
use palletizer_energy::energy_optimal::RobotModel;
use palletizer_energy::experiments::pick_point::{self, Candidate, Job};
use palletizer_energy::experiments::{Silent, robot::kinematics};
use palletizer_energy::scenario::{ExperimentConfig, Scenario};

/// The shipped URDF with every origin moved into the arm plane (y = 0): the two
/// parallelograms, the bracket and the wrist end no longer sit beside the arm, so the
/// robot's mass distribution is symmetric about the x-z plane (the shipped one is not:
/// its M13 reaches 0.5 % of M11).
fn symmetric_urdf(dir: &std::path::Path) -> std::path::PathBuf {
    let text = std::fs::read_to_string(repo("robots/palletizer.urdf")).unwrap();
    let mut out = String::new();
    let mut rest = text.as_str();
    let key = "<origin xyz=\"";
    while let Some(i) = rest.find(key) {
        out.push_str(&rest[..i + key.len()]);
        let tail = &rest[i + key.len()..];
        let j = tail.find('"').unwrap();
        let v: Vec<&str> = tail[..j].split_whitespace().collect();
        out.push_str(&format!("{} 0 {}", v[0], v[2]));
        rest = &tail[j..];
    }
    out.push_str(rest);
    let p = dir.join("symmetric.urdf");
    std::fs::write(&p, out).unwrap();
    std::fs::copy(
        repo("robots/palletizer.loops.toml"),
        dir.join("symmetric.loops.toml"),
    )
    .unwrap();
    p
}

fn scenario(name: &str, d_min: f64, elevations: usize, azimuths: usize) -> std::path::PathBuf {
    scenario_with(name, d_min, elevations, azimuths, false)
}

fn scenario_with(
    name: &str,
    d_min: f64,
    elevations: usize,
    azimuths: usize,
    symmetric: bool,
) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("pe-pp-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let root = env!("CARGO_MANIFEST_DIR");
    let urdf = if symmetric {
        symmetric_urdf(&dir).display().to_string()
    } else {
        format!("{root}/robots/palletizer.urdf")
    };
    let text = format!(
        r#"name = "{name}"
kind = "pick_point_search"
[robot]
urdf = "{urdf}"
drives = "{root}/robots/palletizer.drives.toml"
tool_frame = "wrist_end"
[stack]
box_size = [0.35, 0.35, 0.20]
counts = [2, 2, 2]
center = [1.4, 0.0, 0.6]
[search]
d_min = {d_min}
elevations = {elevations}
azimuths = {azimuths}
mean_speed = 1.5
refine = false
[planning]
boundary = "full"
jerk_penalty = 1e-2
basis = 6
[compare]
prototype = false
"#
    );
    let p = dir.join("s.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// Bit-exact identity of candidate lists (NaN marks infeasible values, so `==` on f64
/// would fail for identical lists).
type Bits = (usize, usize, bool, String, [u64; 5], [u64; 3]);

fn bits(c: &[Candidate]) -> Vec<Bits> {
    c.iter()
        .map(|x| {
            (
                x.e,
                x.f,
                x.feasible,
                x.reason.clone(),
                [x.j_s, x.e_s, x.e_grid_s, x.score, x.worst_torque_ratio].map(f64::to_bits),
                x.point.map(f64::to_bits),
            )
        })
        .collect()
}

fn run(p: &std::path::Path, shard: (usize, usize), threads: usize) -> Vec<Candidate> {
    run_job(p, shard, threads, None)
}

fn run_job(
    p: &std::path::Path,
    shard: (usize, usize),
    threads: usize,
    merged: Option<Vec<Candidate>>,
) -> Vec<Candidate> {
    let scn = Scenario::from_file(p).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let ExperimentConfig::PickPointSearch(config) = &scn.experiment else {
        panic!("a pick-point search")
    };
    let robot = scn.load_robot().unwrap();
    let job = Job {
        config,
        shard,
        merged,
        clearance: pick_point::ClearanceMode::Lazy,
    };
    pool.install(|| pick_point::run(job, &robot, &Silent))
        .unwrap()
        .candidates
}

#[test]
fn thread_count_and_sharding_do_not_change_the_result() {
    let p = scenario("shards", 0.8, 6, 8);
    let one = run(&p, (0, 1), 1);
    let many = run(&p, (0, 1), 3);
    assert_eq!(bits(&one), bits(&many));
    let mut shards: Vec<Candidate> = (0..3).flat_map(|k| run(&p, (k, 3), 2)).collect();
    shards.sort_by_key(|c| (c.e, c.f));
    // shards are not certified (that needs every candidate); the merge step is, through
    // the CSV the shards are exchanged with
    let csv = pick_point::candidates_csv(&shards);
    let back = pick_point::parse_candidates_csv(&csv, "test.csv").unwrap();
    assert_eq!(bits(&back), bits(&shards));
    let merged = run_job(&p, (0, 1), 2, Some(back.clone()));
    assert_eq!(bits(&one), bits(&merged));
    assert_eq!(back.len(), one.len());
    for (a, b) in back.iter().zip(&shards) {
        assert_eq!(
            (a.e, a.f, a.feasible, &a.reason),
            (b.e, b.f, b.feasible, &b.reason)
        );
        for (u, v) in [(a.j_s, b.j_s), (a.e_grid_s, b.e_grid_s), (a.score, b.score)] {
            assert!(u.to_bits() == v.to_bits() || (u.is_nan() && v.is_nan()));
        }
    }
    assert!(one.iter().any(|c| c.feasible) && one.iter().any(|c| !c.feasible));
}

#[test]
fn warm_started_search_equals_cold_exhaustive_evaluation() {
    let p = scenario("cold", 0.8, 6, 8);
    let cands = run(&p, (0, 1), 2);
    // evaluate every candidate independently, cold, through the same context
    let scn = Scenario::from_file(&p).unwrap();
    let setup = scn.load_robot().unwrap();
    let kin = kinematics(&setup).unwrap();
    let rdm = palletizer_energy::dynamics::rnea::Rdm::new(&setup.desc).unwrap();
    let core = palletizer_energy::dynamics::core::RigidCore::new(
        palletizer_energy::dynamics::core::CoreKind::Urdf,
        rdm,
    )
    .unwrap()
    .reduced()
    .unwrap();
    // the search's model: joint 4 follows joint 1, the box keeping the grid's yaw
    let model = RobotModel::palletizer_keeping_yaw(&core, &setup.drives, pick_point::GRID_YAW);
    let stack = pick_point::Stack {
        box_size: [0.35, 0.35, 0.2],
        counts: [2, 2, 2],
        center: [1.4, 0.0, 0.6],
        place: pick_point::config::PlaceKind::Center,
        tool_offset: [0.0; 3],
    };
    let boxes = stack.boxes();
    let box_theta = boxes
        .iter()
        .map(|b| kin.inverse_yaw(b.place, pick_point::GRID_YAW).unwrap())
        .collect();
    let speed = palletizer_energy::experiments::planning::speed_limits(&setup.desc, &setup.drives);
    let ctx = pick_point::Context {
        model: &model,
        kin: &kin,
        stack,
        boxes: boxes.clone(),
        box_theta,
        grid: pick_point::Grid {
            elevations: 6,
            azimuths: 8,
            d_min: 0.8,
        },
        mean_speed: 1.5,
        boundary: palletizer_energy::energy_optimal::Boundary::Full { jerk_penalty: 1e-2 },
        limits: Some(vec![100.0, 70.0, 70.0]),
        // the grid stage's: no speed rows (the certification re-plans with them)
        speed_limits: None,
        options: palletizer_energy::energy_optimal::direct::DirectOptions {
            basis: 6,
            quadrature: 12,
            max_iterations: 40,
            tolerance: 1e-8,
            limit_points: pick_point::CHECK_POINTS,
            output_dt: 1e-3,
        },
        clearance: 0.1,
        joint_limits: (0..3).map(|k| (kin.lower[k], kin.upper[k])).collect(),
        objective: pick_point::search::Objective::J,
        // joints 1-3 and joint 4 on the bus, as `pick_point::run::context`
        grid_model: palletizer_energy::energy_optimal::grid::GridModel::of_model(
            &setup.drives,
            &model,
            setup.drives.bus().regeneration(),
        ),
        moves: None,
        prune: false,
    };
    let limited = pick_point::Context {
        speed_limits: Some(speed.clone()),
        ..ctx.clone()
    };
    let mut best_cold: Option<(f64, (usize, usize))> = None;
    for c in &cands {
        let mut warm = vec![None; boxes.len()];
        if c.clearance == pick_point::clearance::CHECKED {
            // certified: re-planned cold with the speed limits, bit for bit
            let cert = limited.evaluate(c.point, &mut warm);
            assert_eq!(cert.is_ok(), c.feasible, "{:?}: {cert:?}", (c.e, c.f));
            if let Ok(v) = cert {
                assert_eq!(v.j_s.to_bits(), c.j_s.to_bits(), "{:?}", (c.e, c.f));
                keeps_speed_limits(&limited, c, &speed);
            }
            continue;
        }
        let cold = ctx.evaluate(c.point, &mut warm);
        assert_eq!(
            cold.is_ok(),
            c.feasible,
            "{:?}: {:?} vs {}",
            (c.e, c.f),
            cold,
            c.reason
        );
        if let Ok(v) = cold {
            let j = v.j_s;
            // LM stops at a relative decrease of 1e-8 of the objective: J_S agrees
            // to 1e-5 whether started cold or from the neighbour
            assert!(
                (j - c.j_s).abs() < 1e-5 * j,
                "{:?}: cold {j} warm {}",
                (c.e, c.f),
                c.j_s
            );
            if best_cold.is_none_or(|(b, _)| j < b) {
                best_cold = Some((j, (c.e, c.f)));
            }
        }
    }
    // the certificate: the optimum is certified, and no candidate left unchecked has a
    // grid-stage J_S (a lower bound of its speed-limited J_S) below it (1e-5 for the
    // warm-cold difference above)
    let b = pick_point::best(&cands).unwrap();
    assert_eq!(b.clearance, pick_point::clearance::CHECKED);
    if let Some((bound, at)) = best_cold {
        assert!(
            b.j_s <= bound * (1.0 + 1e-5),
            "{at:?} has J_S {bound} below the certified {}",
            b.j_s
        );
    }
}

/// Every task of a feasible candidate keeps the link speed limits at every 1 ms sample
/// (the search checks them at its `CHECK_POINTS`; 1 % allowed between those, as for the
/// torque peaks in `check_task`).
fn keeps_speed_limits(ctx: &pick_point::Context, c: &Candidate, speed: &[f64]) {
    let pick = ctx.kin.inverse(c.point, 0.0).unwrap();
    let mut st = vec![[0.0; 4]; 3];
    for b in 0..ctx.boxes.len() {
        let r = ctx.task(&pick, b, None).unwrap();
        let tt = r.traj.poly7.duration;
        let n = (tt / 1e-3).ceil() as usize;
        for i in 0..=n {
            r.traj.state(tt * i as f64 / n as f64, &mut st);
            for k in 0..3 {
                assert!(
                    st[k][1].abs() <= 1.01 * speed[k],
                    "{:?} box {b} joint {}: {} rad/s against {}",
                    (c.e, c.f),
                    k + 1,
                    st[k][1].abs(),
                    speed[k]
                );
            }
        }
    }
}

#[test]
fn the_certification_replans_with_the_speed_limits_at_or_above_the_grid_bound() {
    // at 3 m/s mean tool speed (twice the shipped) many tasks' J optima exceed a link
    // speed limit. The grid stage (a shard: not certified) gives the bounds; certifying
    // every candidate (--clearance all) re-plans with the speed rows: no certified J_S
    // is below its bound, and the limits change some (a higher J_S, or infeasible on a
    // limit)
    let p = scenario("fast", 0.8, 6, 8);
    let text = std::fs::read_to_string(&p).unwrap().replace(
        "mean_speed = 1.5",
        &format!("mean_speed = {}", fast_speed()),
    );
    std::fs::write(&p, text).unwrap();
    let mut bounds = run(&p, (0, 2), 2);
    bounds.extend(run(&p, (1, 2), 2));
    bounds.sort_by_key(|c| (c.e, c.f));
    assert!(bounds.iter().all(|c| c.clearance.is_empty()));
    let all = run_mode(&p, pick_point::ClearanceMode::All);
    let mut changed = 0;
    for (b, c) in bounds.iter().zip(&all) {
        assert_eq!((b.e, b.f), (c.e, c.f));
        if !b.feasible {
            assert!(!c.feasible);
            continue;
        }
        assert_eq!(c.clearance, pick_point::clearance::CHECKED);
        if c.feasible {
            // a bound up to the certification's margin: the warm grid solve and the cold
            // re-plan are local optima to the solver's tolerance
            assert!(
                c.j_s >= b.j_s * (1.0 - pick_point::certify::BOUND_MARGIN),
                "{:?}: {} < {}",
                (c.e, c.f),
                c.j_s,
                b.j_s
            );
            changed += usize::from(c.j_s > 1.01 * b.j_s);
        } else {
            assert!(c.reason.contains("limit of joint"), "{}", c.reason);
            changed += 1;
        }
    }
    assert!(
        changed > 0,
        "the speed limits change nothing at {} m/s",
        fast_speed()
    );
}

/// A mean tool speed (m/s) at which the speed limits change 13 of the 6 x 8 grid's
/// candidates here (at 2.5 and 3 m/s the torque limits already rule out the tasks
/// the speed limits would change).
fn fast_speed() -> f64 {
    2.0
}

fn run_mode(p: &std::path::Path, mode: pick_point::ClearanceMode) -> Vec<Candidate> {
    let scn = Scenario::from_file(p).unwrap();
    let ExperimentConfig::PickPointSearch(config) = &scn.experiment else {
        panic!("a pick-point search")
    };
    let robot = scn.load_robot().unwrap();
    let job = Job {
        config,
        shard: (0, 1),
        merged: None,
        clearance: mode,
    };
    let mut c = pick_point::run(job, &robot, &Silent).unwrap().candidates;
    c.sort_by_key(|c| (c.e, c.f));
    c
}

#[test]
fn an_unreachable_sphere_is_reported_infeasible_with_the_reason() {
    // a sphere of 3 m around the stack lies entirely outside the arm's reach
    let p = scenario("far", 3.0, 4, 4);
    let c = run(&p, (0, 1), 2);
    assert!(!c.is_empty());
    for x in &c {
        assert!(!x.feasible);
        assert!(
            x.reason.contains("unreachable")
                || x.reason.contains("limit")
                || x.reason.contains("axis"),
            "{}",
            x.reason
        );
        assert!(x.j_s.is_nan());
    }
}

#[test]
fn a_stack_symmetric_about_the_xz_plane_gives_a_symmetric_map_in_beta() {
    let p = scenario_with("sym", 0.8, 6, 8, true);
    let c = run(&p, (0, 1), 2);
    let b = 8;
    let mut pairs = 0;
    for x in &c {
        if x.e == 0 || x.e == 5 || x.f == 0 {
            continue;
        }
        let mirror = c.iter().find(|y| y.e == x.e && y.f == b - x.f).unwrap();
        assert_eq!(x.feasible, mirror.feasible, "{:?}", (x.e, x.f));
        if x.feasible {
            // mirror candidates are solved from different warm starts: equal to the
            // solver's tolerance (LM stops at a relative decrease of 1e-8)
            assert!(
                (x.j_s - mirror.j_s).abs() < 1e-5 * x.j_s,
                "{:?}: {} vs {}",
                (x.e, x.f),
                x.j_s,
                mirror.j_s
            );
            pairs += 1;
        }
    }
    assert!(pairs > 0);
}

/// The search of `tests/data/pick_point_cell.toml` (a `[cell]`), with `threads`, the
/// shard, the clearance mode and merged candidates.
fn run_cell(
    shard: (usize, usize),
    threads: usize,
    mode: pick_point::ClearanceMode,
    merged: Option<Vec<Candidate>>,
) -> pick_point::SearchOutcome {
    run_cell_with(shard, threads, mode, merged, &Silent)
}

/// The same, reporting to (and stopped by) `progress`.
fn run_cell_with(
    shard: (usize, usize),
    threads: usize,
    mode: pick_point::ClearanceMode,
    merged: Option<Vec<Candidate>>,
    progress: &dyn palletizer_energy::experiments::Progress,
) -> pick_point::SearchOutcome {
    let scn = Scenario::from_file(&repo("tests/data/pick_point_cell.toml")).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let ExperimentConfig::PickPointSearch(config) = &scn.experiment else {
        panic!("a pick-point search")
    };
    let robot = scn.load_robot().unwrap();
    let job = Job {
        config,
        shard,
        merged,
        clearance: mode,
    };
    pool.install(|| pick_point::run(job, &robot, progress))
        .unwrap()
}

fn with_clearance(c: &[Candidate]) -> Vec<(String, (usize, usize, bool, String, [u64; 5]))> {
    bits(c)
        .into_iter()
        .zip(c)
        .map(|(b, x)| (x.clearance.clone(), (b.0, b.1, b.2, b.3, b.4)))
        .collect()
}

#[test]
fn clearance_certification_is_identical_across_threads_and_shards() {
    use pick_point::ClearanceMode::Lazy;
    let one = run_cell((0, 1), 1, Lazy, None);
    let many = run_cell((0, 1), 3, Lazy, None);
    assert_eq!(
        with_clearance(&one.candidates),
        with_clearance(&many.candidates)
    );
    // shards are not certified (the check needs every candidate's J_S); the merge is
    let mut shards: Vec<Candidate> = Vec::new();
    for k in 0..3 {
        let s = run_cell((k, 3), 2, Lazy, None);
        assert!(s.certification.is_none());
        assert!(s.candidates.iter().all(|c| c.clearance.is_empty()));
        shards.extend(s.candidates);
    }
    let csv = pick_point::candidates_csv(&shards);
    let back = pick_point::parse_candidates_csv(&csv, "shards.csv").unwrap();
    let merged = run_cell((0, 1), 2, Lazy, Some(back));
    assert_eq!(
        with_clearance(&one.candidates),
        with_clearance(&merged.candidates)
    );
    // and the certified CSV reads back with its clearance column
    let csv = pick_point::candidates_csv(&one.candidates);
    let back = pick_point::parse_candidates_csv(&csv, "one.csv").unwrap();
    assert_eq!(with_clearance(&one.candidates), with_clearance(&back));
}

#[test]
fn lazy_certification_finds_the_optimum_of_checking_every_candidate() {
    use pick_point::ClearanceMode::{All, Lazy};
    use pick_point::clearance::{ABOVE_OPTIMUM, CHECKED, INFEASIBLE};
    let lazy = run_cell((0, 1), 2, Lazy, None);
    let all = run_cell((0, 1), 2, All, None);
    let (lb, ab) = (
        lazy.grid_best.clone().unwrap(),
        all.grid_best.clone().unwrap(),
    );
    assert_eq!(
        (lb.e, lb.f, lb.j_s.to_bits()),
        (ab.e, ab.f, ab.j_s.to_bits())
    );
    assert_eq!(lb.clearance, CHECKED);
    // every clearance-feasible candidate of the full check has J_S >= the optimum's
    for c in all.candidates.iter().filter(|c| c.feasible) {
        assert_eq!(c.clearance, CHECKED);
        assert!(c.j_s >= ab.j_s);
    }
    let lc = lazy.certification.as_ref().unwrap();
    assert!(lc.checked >= 2 && lc.failed == lc.checked - 1, "{lc:?}");
    for (l, a) in lazy.candidates.iter().zip(&all.candidates) {
        match l.clearance.as_str() {
            // checked in both: the same outcome, bit for bit
            CHECKED => assert_eq!(with_clearance(&[l.clone()]), with_clearance(&[a.clone()])),
            // left out: feasible with J_S above the certified optimum's
            ABOVE_OPTIMUM => assert!(l.feasible && l.j_s > lb.j_s),
            INFEASIBLE => assert!(!l.feasible && a.clearance == INFEASIBLE),
            other => panic!("unexpected status '{other}'"),
        }
        // a clearance failure names the box and the link
        if l.clearance == CHECKED && !l.feasible {
            assert!(l.reason.starts_with("box ["), "{}", l.reason);
            assert!(l.reason.contains("link '"), "{}", l.reason);
        }
    }
    // the full check makes some candidates above the optimum fail too (the lazy mode
    // did not look at them): the test data is not trivially feasible
    assert!(all.certification.as_ref().unwrap().failed > lc.failed);
}

#[test]
fn a_pick_point_cell_may_not_give_its_own_stack() {
    let text = std::fs::read_to_string(repo("tests/data/pick_point_cell.toml"))
        .unwrap()
        .replace(
            "../../robots",
            &format!("{}/robots", env!("CARGO_MANIFEST_DIR")),
        )
        + "\n[cell.stack]\nbox_size = [0.35, 0.35, 0.2]\ncounts = [1, 1, 1]\ncenter = [1.4, 0, 0.35]\n";
    let dir = std::env::temp_dir().join(format!("pe-pp-{}-cellstack", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("s.toml");
    std::fs::write(&p, text).unwrap();
    let e = Scenario::from_file(&p).unwrap_err().to_string();
    assert!(e.contains("cell.stack") && e.contains("[stack]"), "{e}");
}

/// An obstacle placed on the certified optimum's pick point (a 0.2 m cube centred
/// there, where the carried box is at t = 0) makes that candidate fail at box (1, 1, 1)
/// at t = 0, naming the obstacle; the new certified optimum has a J_S at least the old
/// one's (a constraint added to a minimum cannot lower it).
#[test]
fn an_obstacle_at_the_optimum_moves_the_certified_optimum() {
    let base = run_cell((0, 1), 2, pick_point::ClearanceMode::Lazy, None);
    let old = base.grid_best.clone().unwrap();
    let p = old.point;
    let text = std::fs::read_to_string(repo("tests/data/pick_point_cell.toml"))
        .unwrap()
        .replace(
            "../../robots",
            &format!("{}/robots", env!("CARGO_MANIFEST_DIR")),
        )
        + &format!(
            "\n[[cell.obstacle]]\nname = \"blocker\"\nsize = [0.2, 0.2, 0.2]\ncenter = [{}, {}, {}]\n",
            p[0], p[1], p[2]
        );
    let dir = std::env::temp_dir().join(format!("pe-pp-{}-blocker", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("s.toml");
    std::fs::write(&path, text).unwrap();
    let scn = Scenario::from_file(&path).unwrap();
    let ExperimentConfig::PickPointSearch(config) = &scn.experiment else {
        panic!("a pick-point search")
    };
    let robot = scn.load_robot().unwrap();
    let job = Job {
        config,
        shard: (0, 1),
        merged: None,
        clearance: pick_point::ClearanceMode::Lazy,
    };
    let out = pick_point::run(job, &robot, &Silent).unwrap();
    let blocked = out
        .candidates
        .iter()
        .find(|c| (c.e, c.f) == (old.e, old.f))
        .unwrap();
    assert!(!blocked.feasible);
    assert!(
        blocked.reason.starts_with("box [1, 1, 1]: link '")
            && blocked.reason.contains("penetrates 'blocker'")
            && blocked.reason.contains("t = 0.000 s"),
        "{}",
        blocked.reason
    );
    if let Some(new) = &out.grid_best {
        assert!(new.j_s >= old.j_s, "{} < {}", new.j_s, old.j_s);
        assert_eq!(new.clearance, pick_point::clearance::CHECKED);
    }
}

/// `[planning] objective = "grid_energy"`: every task is planned for the model's grid
/// energy, the candidates are ranked by E_grid_S, and, an optimality property of the
/// solver, no candidate's E_grid_S is above the one it has when its tasks are planned for
/// J (the grid plans minimise the smoothed grid energy at the Gauss points; E_grid_S is
/// exact at the 101 check points, so 1 % is allowed for smoothing and quadrature).
#[test]
fn the_grid_objective_ranks_by_grid_energy_and_draws_no_more_than_the_j_plans() {
    let pj = scenario("obj-j", 0.8, 4, 6);
    let text = std::fs::read_to_string(&pj).unwrap();
    let pg = pj.with_file_name("grid.toml");
    std::fs::write(
        &pg,
        text.replace("basis = 6", "basis = 6\nobjective = \"grid_energy\""),
    )
    .unwrap();
    let j = run(&pj, (0, 1), 2);
    let g = run(&pg, (0, 1), 2);
    assert_eq!(j.len(), g.len());
    let mut compared = 0;
    for (a, b) in j.iter().zip(&g) {
        assert_eq!((a.e, a.f), (b.e, b.f));
        if a.feasible {
            assert_eq!(a.score.to_bits(), a.j_s.to_bits());
        }
        if b.feasible {
            assert_eq!(b.score.to_bits(), b.e_grid_s.to_bits());
            assert!(b.e_grid_s.is_finite() && b.e_grid_s > 0.0);
        }
        if a.feasible && b.feasible {
            compared += 1;
            assert!(
                b.e_grid_s <= 1.01 * a.e_grid_s,
                "{:?}: grid plans {} J, J plans {} J",
                (a.e, a.f),
                b.e_grid_s,
                a.e_grid_s
            );
        }
    }
    assert!(
        compared >= 3,
        "only {compared} candidates feasible under both"
    );
    let (bj, bg) = (pick_point::best(&j).unwrap(), pick_point::best(&g).unwrap());
    let min_grid = g
        .iter()
        .filter(|c| c.feasible)
        .map(|c| c.e_grid_s)
        .fold(f64::INFINITY, f64::min);
    assert_eq!(bg.e_grid_s, min_grid);
    println!(
        "J objective: optimum ({}, {}) J_S {:.1}, E_grid_S {:.1} J; grid objective: optimum ({}, {}) E_grid_S {:.1} J, J_S {:.1}",
        bj.e, bj.f, bj.j_s, bj.e_grid_s, bg.e, bg.f, bg.e_grid_s, bg.j_s
    );
}

/// Stops once the certification has begun and polled `after` times.
struct StopInCertification {
    certifying: std::sync::atomic::AtomicBool,
    polls: std::sync::atomic::AtomicUsize,
    after: usize,
}

impl palletizer_energy::experiments::Progress for StopInCertification {
    fn stage(&self, name: &str) {
        if name == "certification" {
            self.certifying
                .store(true, std::sync::atomic::Ordering::SeqCst);
        }
    }
    fn stopped(&self) -> bool {
        use std::sync::atomic::Ordering::SeqCst;
        self.certifying.load(SeqCst) && self.polls.fetch_add(1, SeqCst) + 1 >= self.after
    }
}

#[test]
fn a_stop_inside_a_candidates_certification_leaves_it_not_checked_with_its_grid_values() {
    // the lazy loop polls before a candidate's re-plan (1st poll: go on) and after it (2nd
    // poll: stopped): the re-planned values are dropped, the grid stage's stand
    let grid = run_cell((0, 2), 2, pick_point::ClearanceMode::Lazy, None).candidates;
    let mut grid2 = run_cell((1, 2), 2, pick_point::ClearanceMode::Lazy, None).candidates;
    let mut bounds = grid;
    bounds.append(&mut grid2);
    bounds.sort_by_key(|c| (c.e, c.f));
    let stop = StopInCertification {
        certifying: false.into(),
        polls: 0.into(),
        after: 2,
    };
    let out = run_cell_with((0, 1), 2, pick_point::ClearanceMode::Lazy, None, &stop);
    assert!(out.interrupted);
    let cert = out.certification.expect("the certification began");
    assert_eq!(cert.checked, 0);
    assert!(
        out.candidates
            .iter()
            .all(|c| c.clearance != pick_point::clearance::CHECKED)
    );
    let stopped: Vec<&Candidate> = (out.candidates.iter())
        .filter(|c| c.clearance == pick_point::clearance::STOPPED)
        .collect();
    assert!(!stopped.is_empty());
    // every candidate, the one stopped inside included, keeps its grid-stage values
    assert_eq!(bits(&out.candidates), bits(&bounds));
}
