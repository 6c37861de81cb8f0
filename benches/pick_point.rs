//! Speed of the pick-point search's unit of work: one candidate pick point over the
//! shipped scenario's 63-box stack (3 x 3 x 7, gripper on the top face; 63
//! energy-optimal task solves, joint 4 keeping the grid's yaw), warm-started from a
//! neighbour 1 cm away as in a grid row, and cold: the time per solve on one core.
//! `search_with_cell` times the whole search of `tests/data/pick_point_cell.toml` (30
//! candidates, 8 boxes, a `[cell]`) lazily certified and with `--clearance all`.
//! `paper_scale` times the shipped search (`scenarios/pick_point_search.toml`, 100 x 100
//! candidates, its optimum certified) without its whole-stack comparison, exhaustive and
//! pruned, on every core (issue 11's target: 120 s on 2 cores); each sample is a whole
//! search (minutes), so run it alone: `cargo bench --bench pick_point -- paper_scale`.

use criterion::{Criterion, criterion_group, criterion_main};
use palletizer_energy::dynamics::core::{CoreKind, RigidCore};
use palletizer_energy::dynamics::rnea::Rdm;
use palletizer_energy::energy_optimal::RobotModel;
use palletizer_energy::energy_optimal::direct::DirectOptions;
use palletizer_energy::experiments::pick_point::config::PlaceKind;
use palletizer_energy::experiments::pick_point::{CHECK_POINTS, Context, Grid, Stack};
use palletizer_energy::experiments::robot::kinematics;
use palletizer_energy::scenario::Scenario;
use std::path::Path;

fn bench(c: &mut Criterion) {
    let scn = Scenario::from_file(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/pick_point_search.toml"
    )))
    .unwrap();
    let setup = scn.load_robot().unwrap();
    let kin = kinematics(&setup).unwrap();
    let core = RigidCore::new(CoreKind::Urdf, Rdm::new(&setup.desc).unwrap())
        .unwrap()
        .reduced()
        .unwrap();
    let model = RobotModel::palletizer_keeping_yaw(&core, &setup.drives, 0.0);
    let stack = Stack {
        box_size: [0.35, 0.35, 0.2],
        counts: [3, 3, 7],
        center: [1.5, 0.0, 0.7],
        place: PlaceKind::Top,
        tool_offset: [0.0; 3],
    };
    let boxes = stack.boxes();
    let box_theta = boxes
        .iter()
        .map(|b| kin.inverse_yaw(b.place, 0.0).unwrap())
        .collect();
    let ctx = Context {
        model: &model,
        kin: &kin,
        stack,
        boxes: boxes.clone(),
        box_theta,
        grid: Grid {
            elevations: 100,
            azimuths: 100,
            d_min: 1.0,
        },
        mean_speed: 1.5,
        boundary: palletizer_energy::energy_optimal::Boundary::Full { jerk_penalty: 1e-2 },
        limits: Some(vec![100.0, 70.0, 70.0]),
        speed_limits: None,
        options: DirectOptions {
            basis: 8,
            quadrature: 16,
            max_iterations: 40,
            tolerance: 1e-8,
            limit_points: CHECK_POINTS,
            output_dt: 1e-3,
        },
        clearance: 0.1,
        joint_limits: (0..3).map(|k| (kin.lower[k], kin.upper[k])).collect(),
        objective: palletizer_energy::experiments::pick_point::search::Objective::J,
        // joints 1-3 and joint 4 on the bus, as `pick_point::run::context`
        grid_model: palletizer_energy::energy_optimal::grid::GridModel::of_model(
            &setup.drives,
            &model,
            setup.drives.bus().regeneration(),
        ),
        moves: None,
        prune: false,
    };
    // near the optimum of the shipped search, (0.9196, -0.8000, 0.5481) m
    let p0 = [0.92, -0.81, 0.55];
    let p1 = [0.93, -0.81, 0.55];
    let mut warm = vec![None; boxes.len()];
    ctx.evaluate(p0, &mut warm).unwrap();
    let mut g = c.benchmark_group("pick_point_candidate_63_solves");
    g.sample_size(10);
    g.bench_function("warm", |b| {
        b.iter(|| {
            let mut w = warm.clone();
            ctx.evaluate(p1, &mut w).unwrap()
        })
    });
    g.bench_function("cold", |b| {
        b.iter(|| {
            let mut w = vec![None; boxes.len()];
            ctx.evaluate(p1, &mut w).unwrap()
        })
    });
    g.finish();
}

fn bench_cell(c: &mut Criterion) {
    use palletizer_energy::experiments::Silent;
    use palletizer_energy::experiments::pick_point::{self, ClearanceMode, Job};
    use palletizer_energy::scenario::ExperimentConfig;
    let scn = Scenario::from_file(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/pick_point_cell.toml"
    )))
    .unwrap();
    let robot = scn.load_robot().unwrap();
    let ExperimentConfig::PickPointSearch(config) = &scn.experiment else {
        panic!("a pick-point search")
    };
    let mut g = c.benchmark_group("search_with_cell");
    g.sample_size(10);
    for (name, mode) in [("lazy", ClearanceMode::Lazy), ("all", ClearanceMode::All)] {
        g.bench_function(name, |b| {
            b.iter(|| {
                let job = Job {
                    config,
                    shard: (0, 1),
                    merged: None,
                    clearance: mode,
                };
                pick_point::run(job, &robot, &Silent).unwrap()
            })
        });
    }
    g.finish();
}

fn bench_paper_scale(c: &mut Criterion) {
    use palletizer_energy::experiments::Silent;
    use palletizer_energy::experiments::pick_point::{self, ClearanceMode, Job};
    use palletizer_energy::scenario::ExperimentConfig;
    let scn = Scenario::from_file(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/pick_point_search.toml"
    )))
    .unwrap();
    let robot = scn.load_robot().unwrap();
    let ExperimentConfig::PickPointSearch(shipped) = &scn.experiment else {
        panic!("a pick-point search")
    };
    let mut g = c.benchmark_group("paper_scale");
    g.sample_size(10);
    for (name, prune) in [("exhaustive", false), ("pruned", true)] {
        let mut config = shipped.clone();
        config.search.prune = Some(prune);
        // the search and its certification, not the whole-stack comparison
        config
            .compare
            .get_or_insert_with(Default::default)
            .prototype = Some(false);
        g.bench_function(name, |b| {
            b.iter(|| {
                let job = Job {
                    config: &config,
                    shard: (0, 1),
                    merged: None,
                    clearance: ClearanceMode::Lazy,
                };
                pick_point::run(job, &robot, &Silent).unwrap()
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench, bench_cell, bench_paper_scale);
criterion_main!(benches);
