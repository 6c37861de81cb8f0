//! Speed of the grid-energy direct solve (BFGS, the default, `grid`; the damped Newton
//! on the generalized Gauss-Newton matrix, `grid_newton`) against the J solve at the
//! same settings (issue 10: at most 2x), in the two configurations the harness uses
//! (joint 4, held, on the bus):
//! * comparison: the earlier Fig. 6 task of `energy_optimal_vs_poly7` ((0, 1.6, 1.0) m
//!   to (1.85, 0.35, 1.0) m), basis 12, cold start,
//!   torque limits on (as `validate` runs it);
//! * search: a task of the pick-point search, basis 8 with 16 Gauss points, warm started
//!   from the optimum of a neighbouring task (as the search's rows are).

use criterion::{Criterion, criterion_group, criterion_main};
use palletizer_energy::description::{Description, LoopSidecar};
use palletizer_energy::drives::{Drives, Regeneration};
use palletizer_energy::dynamics::core::{CoreKind, RigidCore};
use palletizer_energy::dynamics::rnea::Rdm;
use palletizer_energy::energy_optimal::direct::{self, DirectOptions, GridMethod};
use palletizer_energy::energy_optimal::grid::GridModel;
use palletizer_energy::energy_optimal::{Boundary, Problem, RobotModel};
use palletizer_energy::kinematics::PalletizerKinematics;
use std::path::Path;

fn bench(c: &mut Criterion) {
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
    let model = RobotModel::palletizer(&core, &dr, 0.0);
    // joints 1-3 and the held joint 4 on the bus
    let grid = GridModel::of_model(&dr, &model, Regeneration::BrakeResistor);
    let jl = palletizer_energy::experiments::planning::joint_limits(&d, &dr, 3, true);
    let problem = |a: [f64; 3], b: [f64; 3], penalty: f64| {
        let a = kin.inverse(a, 0.0).unwrap();
        let b = kin.inverse(b, 0.0).unwrap();
        Problem {
            model: &model,
            start: a[..3].to_vec(),
            goal: b[..3].to_vec(),
            duration: 1.0,
            boundary: Boundary::Full {
                jerk_penalty: penalty,
            },
            torque_limits: Some(jl.iter().map(|l| l.peak).collect()),
            speed_limits: Some(jl.iter().map(|l| l.speed).collect()),
        }
    };
    // comparison configuration
    let p = problem([0.0, 1.6, 1.0], [1.85, 0.35, 1.0], 1e-2);
    let opt = DirectOptions {
        basis: 12,
        quadrature: 40,
        ..Default::default()
    };
    let mut g = c.benchmark_group("grid_vs_j_comparison");
    g.sample_size(10);
    g.bench_function("j", |b| b.iter(|| direct::solve(&p, &opt, None).unwrap()));
    g.bench_function("grid", |b| {
        b.iter(|| direct::solve_grid(&p, &grid, &jl, &opt, None).unwrap())
    });
    g.bench_function("grid_newton", |b| {
        b.iter(|| direct::solve_grid_with(&p, &grid, &jl, &opt, None, GridMethod::Newton).unwrap())
    });
    g.finish();
    // search configuration: warm start from a neighbouring task's optimum
    let opt = DirectOptions {
        basis: 8,
        quadrature: 16,
        max_iterations: 40,
        tolerance: 1e-8,
        limit_points: 64,
        output_dt: 1e-3,
    };
    let near = problem([0.1, 1.6, 1.0], [1.5, 0.35, 0.7], 1e-2);
    let p = problem([0.0, 1.6, 1.0], [1.5, 0.35, 0.7], 1e-2);
    let warm_j = direct::solve_coefficients(&near, &opt, None)
        .unwrap()
        .traj
        .coeffs;
    let warm_g = direct::solve_grid(&near, &grid, &jl, &opt, None)
        .unwrap()
        .coeffs;
    let mut g = c.benchmark_group("grid_vs_j_search");
    g.sample_size(20);
    g.bench_function("j_warm", |b| {
        b.iter(|| direct::solve_coefficients(&p, &opt, Some(&warm_j)).unwrap())
    });
    g.bench_function("grid_warm", |b| {
        b.iter(|| direct::solve_grid(&p, &grid, &jl, &opt, Some(&warm_g)).unwrap())
    });
    g.bench_function("grid_newton_warm", |b| {
        b.iter(|| {
            direct::solve_grid_with(&p, &grid, &jl, &opt, Some(&warm_g), GridMethod::Newton)
                .unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
