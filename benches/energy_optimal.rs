//! Speed of one energy-optimal solve for a single pick-and-place task (1 s, joints 1-3
//! of the palletizer, position and velocity fixed at both ends), both methods, on the
//! closed-form core. Targets (issue 4): direct <= 2 ms, indirect <= 20 ms on one core.

use criterion::{Criterion, criterion_group, criterion_main};
use palletizer_energy::description::Description;
use palletizer_energy::drives::Drives;
use palletizer_energy::dynamics::core::{CoreKind, RigidCore};
use palletizer_energy::dynamics::rnea::Rdm;
use palletizer_energy::energy_optimal::direct::{self, DirectOptions};
use palletizer_energy::energy_optimal::indirect::{self, IndirectOptions};
use palletizer_energy::energy_optimal::{Boundary, Problem, RobotModel};
use std::path::Path;

fn bench(c: &mut Criterion) {
    let root = env!("CARGO_MANIFEST_DIR");
    let d = Description::from_file(format!("{root}/robots/palletizer.urdf")).unwrap();
    let dr = Drives::from_file(
        Path::new(&format!("{root}/robots/palletizer.drives.toml")),
        &d,
    )
    .unwrap();
    let urdf = RigidCore::new(CoreKind::Urdf, Rdm::new(&d).unwrap()).unwrap();
    let fast = urdf.clone().reduced().unwrap();
    for (label, core) in [("reduced", &fast), ("rnea", &urdf)] {
        let model = RobotModel::palletizer(core, &dr, 0.0);
        let p = Problem {
            model: &model,
            start: vec![1.37, 1.30, 2.99],
            goal: vec![0.0, 0.83, 2.19],
            duration: 1.0,
            boundary: Boundary::PositionVelocity,
            torque_limits: None,
            speed_limits: None,
        };
        let mut g = c.benchmark_group(format!("energy_optimal_{label}"));
        g.sample_size(10);
        g.bench_function("direct", |b| {
            b.iter(|| direct::solve(&p, &DirectOptions::default(), None).unwrap())
        });
        g.bench_function("indirect", |b| {
            b.iter(|| indirect::solve(&p, &IndirectOptions::default()).unwrap())
        });
        g.finish();
    }
}

/// The palletizing-moves solve (issue 11) of the earlier Fig. 6 task of
/// `energy_optimal_vs_poly7`, (0, 1.6, 1.0) m to (1.85, 0.35, 1.0) m
/// (yaw kept, lift = approach = 0.1 m, the drive limits), basis 12, cold: J and the grid
/// energy as objectives.
fn moves(c: &mut Criterion) {
    use palletizer_energy::description::LoopSidecar;
    use palletizer_energy::drives::Regeneration;
    use palletizer_energy::energy_optimal::direct::{
        MovesMethod, MovesObjective, MovesOptions, MovesProblem,
    };
    use palletizer_energy::energy_optimal::grid::GridModel;
    use palletizer_energy::kinematics::PalletizerKinematics;
    let root = env!("CARGO_MANIFEST_DIR");
    let d = Description::from_file(format!("{root}/robots/palletizer.urdf")).unwrap();
    let dr = Drives::from_file(
        Path::new(&format!("{root}/robots/palletizer.drives.toml")),
        &d,
    )
    .unwrap();
    let l = LoopSidecar::from_file(
        Path::new(&format!("{root}/robots/palletizer.loops.toml")),
        &d,
    )
    .unwrap();
    let kin = PalletizerKinematics::from_description(&d, "tcp", &l.combined_limit).unwrap();
    let core = RigidCore::new(CoreKind::Urdf, Rdm::new(&d).unwrap())
        .unwrap()
        .reduced()
        .unwrap();
    let model = RobotModel::palletizer_keeping_yaw(&core, &dr, 0.0);
    // joints 1-3 and joint 4 (keeping the yaw) on the bus, as the energy comparison's
    let grid = GridModel::of_model(&dr, &model, Regeneration::BrakeResistor);
    let limits = palletizer_energy::experiments::planning::joint_limits(&d, &dr, 3, true);
    let a = kin.inverse_yaw([0.0, 1.6, 1.0], 0.0).unwrap();
    let b = kin.inverse_yaw([1.85, 0.35, 1.0], 0.0).unwrap();
    let problem = |objective| MovesProblem {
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
        path: None,
    };
    let opt = MovesOptions::default();
    let bfgs = MovesOptions {
        method: MovesMethod::Bfgs,
        ..Default::default()
    };
    let pj = problem(MovesObjective::J);
    let pg = problem(MovesObjective::GridEnergy);
    let mut g = c.benchmark_group("moves_basis12_cold");
    g.sample_size(10);
    g.bench_function("j", |b| {
        b.iter(|| direct::solve_moves(&pj, &opt, None).unwrap())
    });
    g.bench_function("j_bfgs", |b| {
        b.iter(|| direct::solve_moves(&pj, &bfgs, None).unwrap())
    });
    g.bench_function("grid", |b| {
        b.iter(|| direct::solve_moves(&pg, &opt, None).unwrap())
    });
    g.finish();
    // warm from the point-to-point J optimum (no moves, no limits) of the same task, as
    // the search would start; basis 12 (at basis 8 the Fig. 6 moves task does not
    // converge, cold or warm: the basis cannot hold the vertical rows with the limits)
    let (_, warm) = direct::solve(&pj.base, &opt.direct, None).unwrap();
    let mut g = c.benchmark_group("moves_basis12_warm");
    g.sample_size(10);
    g.bench_function("j", |b| {
        b.iter(|| direct::solve_moves(&pj, &opt, Some(&warm)).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench, moves);
criterion_main!(benches);
