//! A measurement tool, not a test (it asserts nothing; `#[ignore]`): the shipped
//! pick-point search (scenarios/pick_point_search.toml) with the certification's moves
//! and a [cell] (floor, no gap), and one of
//! - `PPM_PLACES=1`: every box's place pose against the moves' rule (boxes 1..n-1
//!   present);
//! - `PPM_CSV=<pick_points.csv>`: every feasible candidate of a search's table, in
//!   ascending score, with the end poses of all its tasks checked (`moves::end_poses`);
//! - else the tasks of the candidate `PPM_POINT=x,y,z` (m; `PPM_BOXES=0,5,..` for some
//!   of them), each planned with the moves and swept, with the time, J against the
//!   one-transfer bound and the solver's effort printed as they finish.
//!
//! Knobs: `PPM_STACK=3,3,6` and `PPM_CENTER=1.5,0,0.6` (the stack), `PPM_SPEED` (mean
//! speed, m/s), `PPM_SAFETY` (m), `PPM_LIFT`, `PPM_APPROACH` (m), `PPM_BASIS`,
//! `PPM_NODES` (vertical nodes), `PPM_ROUNDS`, `PPM_CHECKS`, `PPM_NOLIMITS=1` (no torque
//! rows, speed rows at 10 times the limit), `PPM_NOCELL=1` (plan without the cell).
//! Run: `PPM_POINT=0.914,-0.806,0.517 cargo test --release --test
//! pick_point_moves_measure -- --ignored --nocapture`.

mod common;
use common::*;
use palletizer_energy::dynamics::core::{CoreKind, RigidCore};
use palletizer_energy::dynamics::rnea::Rdm;
use palletizer_energy::energy_optimal::RobotModel;
use palletizer_energy::energy_optimal::path::{PathConstraint, Segment};
use palletizer_energy::experiments::pick_point::clearance::SearchCell;
use palletizer_energy::experiments::pick_point::search::SearchMoves;
use palletizer_energy::experiments::pick_point::{self, Context, moves, run::search_moves};
use palletizer_energy::experiments::{planning, robot::kinematics};
use palletizer_energy::scenario::{ExperimentConfig, Scenario};
use rayon::prelude::*;

fn env(k: &str, d: &str) -> String {
    std::env::var(k).unwrap_or_else(|_| d.to_string())
}

fn list(k: &str) -> Option<Vec<f64>> {
    let v = std::env::var(k).ok()?;
    Some(v.split(',').map(|x| x.trim().parse().unwrap()).collect())
}

/// The shipped scenario with the knobs, written to a temporary file.
fn scenario() -> std::path::PathBuf {
    let mut text = std::fs::read_to_string(repo("scenarios/pick_point_search.toml"))
        .unwrap()
        .replace(
            "../robots/",
            &format!("{}/robots/", env!("CARGO_MANIFEST_DIR")),
        )
        .replace(
            "refine = true",
            &format!(
                "refine = true\nlift = {}\napproach = {}",
                env("PPM_LIFT", "0.1"),
                env("PPM_APPROACH", "0.3")
            ),
        );
    if let Some(c) = list("PPM_STACK") {
        text = text.replace(
            "counts = [3, 3, 7]",
            &format!("counts = {c:?}").replace(".0", ""),
        );
    }
    if let Some(c) = list("PPM_CENTER") {
        text = text.replace("center = [1.5, 0.0, 0.7]", &format!("center = {c:?}"));
    }
    if let Ok(v) = std::env::var("PPM_SPEED") {
        text = text.replace("mean_speed = 1.5 ", &format!("mean_speed = {v} "));
    }
    let text = format!(
        "{text}\n[cell]\nsafety_distance = {}\nfloor = 0.0\n",
        env("PPM_SAFETY", "0.03")
    );
    let dir = std::env::temp_dir().join(format!("pe-ppmm-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("s.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// The moves of the certification with the solver knobs.
fn knobs(mut m: SearchMoves) -> SearchMoves {
    let var = |k: &str| std::env::var(k).ok().map(|v| v.parse::<usize>().unwrap());
    if let Some(b) = var("PPM_BASIS") {
        m.options.direct.basis = b;
        m.options.direct.quadrature = (3 * b).max(40);
    }
    if std::env::var("PPM_NOLIMITS").is_ok() {
        for l in &mut m.limits {
            l.speed *= 10.0;
            l.torque = false;
        }
    }
    m.options.vertical_nodes = var("PPM_NODES").unwrap_or(m.options.vertical_nodes);
    m.options.max_rounds = var("PPM_ROUNDS").unwrap_or(m.options.max_rounds);
    m.options.check_points = var("PPM_CHECKS").unwrap_or(m.options.check_points);
    m
}

fn places(ctx: &Context, cell: &SearchCell) {
    for b in 0..ctx.boxes.len() {
        let path = cell.path(b);
        let th = &ctx.box_theta[b][..3];
        let g = path.value(Segment::Approach, th, None);
        let what = path.describe(Segment::Approach, th);
        println!("place {:?} g {g:.4}: {what}", ctx.boxes[b].index);
    }
}

fn scan(csv: &str, ctx: &Context, m: &SearchMoves, cell: &SearchCell) {
    let text = std::fs::read_to_string(csv).unwrap();
    let mut cands = pick_point::parse_candidates_csv(&text, csv).unwrap();
    cands.retain(|c| c.feasible);
    cands.sort_by(|a, b| a.score.total_cmp(&b.score));
    let best = cands[0].score;
    let mut clear = 0;
    for c in &cands {
        let pick = ctx.pick(c.point).unwrap();
        let r = (0..ctx.boxes.len()).try_for_each(|b| moves::end_poses(ctx, m, cell, &pick, b));
        let what = r
            .as_ref()
            .map_or_else(|e| e.to_string(), |_| "ends clear".into());
        let rel = 100.0 * (c.score / best - 1.0);
        println!(
            "({:2},{:2}) {:?} J_S {:.1} (+{rel:.2} %): {what}",
            c.e, c.f, c.point, c.score
        );
        clear += usize::from(r.is_ok());
    }
    println!("{clear} of {} candidates' end poses clear", cands.len());
}

fn point(ctx: &Context, grid: &Context, m: &SearchMoves, cell: &SearchCell) {
    let p = list("PPM_POINT").unwrap_or(vec![0.9142, -0.8063, 0.5174]);
    let pick = ctx.pick([p[0], p[1], p[2]]).unwrap();
    let only = list("PPM_BOXES");
    let bs: Vec<usize> = (0..ctx.boxes.len())
        .filter(|&b| only.as_ref().is_none_or(|o| o.contains(&(b as f64))))
        .collect();
    let with_cell = std::env::var("PPM_NOCELL").is_err().then_some(cell);
    let t0 = std::time::Instant::now();
    let failed: usize = (bs.par_iter())
        .map(|&b| {
            let idx = ctx.boxes[b].index;
            if let Err(e) = moves::end_poses(ctx, m, cell, &pick, b) {
                println!("b {b:2} {idx:?} ENDS: {e}");
                return 1;
            }
            let bound = grid.task(&pick, b, None).map_or(f64::NAN, |r| r.j);
            let t = std::time::Instant::now();
            let r = moves::task(ctx, m, with_cell, &pick, b);
            let dt = t.elapsed().as_secs_f64();
            match r {
                Ok(x) => {
                    println!(
                        "b {b:2} {idx:?} ok   {dt:6.2} s J {:.1} bound {bound:.1} ratio {:.3} it {} solves {} checks {} t_l {:.3} t_a {:.3} T {:.3}",
                        x.j,
                        x.j / bound,
                        x.iterations,
                        x.solves,
                        x.check_points,
                        x.t_lift,
                        x.t_approach,
                        x.traj.poly7.duration
                    );
                    0
                }
                Err(e) => {
                    println!("b {b:2} {idx:?} FAIL {dt:6.2} s: {e}");
                    1
                }
            }
        })
        .sum();
    let wall = t0.elapsed().as_secs_f64();
    println!("{} tasks, {failed} failed, wall {wall:.1} s", bs.len());
}

#[test]
#[ignore]
fn measure_the_shipped_search_with_moves_and_a_cell() {
    let scn = Scenario::from_file(&scenario()).unwrap();
    let ExperimentConfig::PickPointSearch(cfg) = &scn.experiment else {
        panic!("a pick-point search")
    };
    let robot = scn.load_robot().unwrap();
    let kin = kinematics(&robot).unwrap();
    let (stack, places_theta) = pick_point::stack_and_places(cfg, &kin).unwrap();
    let core = RigidCore::new(CoreKind::Urdf, Rdm::new(&robot.desc).unwrap())
        .unwrap()
        .reduced()
        .unwrap();
    let model = RobotModel::palletizer_keeping_yaw(&core, &robot.drives, pick_point::GRID_YAW);
    let grid = pick_point::context(cfg, &robot, &model, &kin, &stack, places_theta);
    let ctx = Context {
        speed_limits: Some(planning::speed_limits(&robot.desc, &robot.drives)),
        moves: search_moves(cfg, &robot, &grid),
        ..grid.clone()
    };
    let m = knobs(ctx.moves.clone().expect("the scenario's moves"));
    let cell = SearchCell::new(cfg, &robot, &ctx)
        .unwrap()
        .expect("a [cell]");
    if std::env::var("PPM_PLACES").is_ok() {
        places(&ctx, &cell);
    } else if let Ok(csv) = std::env::var("PPM_CSV") {
        scan(&csv, &ctx, &m, &cell);
    } else {
        point(&ctx, &grid, &m, &cell);
    }
}
