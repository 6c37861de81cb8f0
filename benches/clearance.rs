//! Speed of the clearance along one trajectory: a 1 s poly7 move sampled at 1 ms (1001
//! poses) from the conveyor end (0.3, 1.5, 1.1) m, the full robot with its payload
//! against the floor and the paper's 90-box stack (safety distance 5 cm); every sample
//! (dense), with conservative advancement (every violating sample queried), and the
//! sparse sweep (conservative advancement that skips samples certain to violate the
//! rule; target of issue 11: at most 10 ms on one core).
//! Three moves: `clear` to (1.0, 0.9, 1.0) m beside the stack (minimum 12 cm, at the
//! end); `clear_min_at_start` to (0.4, 0.9, 1.0) m (minimum 15 cm at the start, so
//! certifying it takes the most queries); `through_stack` to (0.75, -0.6, 1.5) m, whose
//! forearm sweeps through the upper layers (every sample below 5 cm is queried). Also
//! one pose.

use criterion::{Criterion, criterion_group, criterion_main};
use palletizer_energy::cell::acm::default_acm_path;
use palletizer_energy::cell::{AllowedCollisions, CellSpec, Checker, RobotShapes, StackLayout};
use palletizer_energy::description::{Description, LoopSidecar, default_sidecar_path};
use palletizer_energy::kinematics::PalletizerKinematics;
use palletizer_energy::trajectory::{Poly7, Trajectory};
use std::path::Path;

fn setup() -> (Checker, PalletizerKinematics) {
    let urdf = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/robots/palletizer.urdf"
    ));
    let desc = Description::from_file(urdf).unwrap();
    let loops = LoopSidecar::from_file(&default_sidecar_path(urdf), &desc).unwrap();
    let kin = PalletizerKinematics::from_description(&desc, "tcp", &loops.combined_limit).unwrap();
    let acm = AllowedCollisions::from_file(&default_acm_path(urdf), &desc).unwrap();
    let robot = RobotShapes::new(&desc, Some("payload")).unwrap();
    let spec = CellSpec {
        file: "bench".into(),
        floor: Some(0.0),
        pallet: None,
        conveyor: None,
        obstacles: Vec::new(),
        stack: Some(StackLayout {
            box_size: [0.35, 0.35, 0.2],
            counts: [3, 3, 10],
            center: [1.5, 0.0, 1.0],
            gap: 0.0,
        }),
        safety_distance: 0.05,
    };
    let checker = Checker::new(robot, &acm, spec.build(90).unwrap(), true);
    (checker, kin)
}

fn samples(kin: &PalletizerKinematics, goal: [f64; 3]) -> (Vec<f64>, Vec<Vec<f64>>) {
    let a = kin.inverse([0.3, 1.5, 1.1], 0.0).unwrap();
    let b = kin.inverse(goal, 0.0).unwrap();
    let traj = Poly7::new(&a, &b, 1.0).unwrap();
    let times: Vec<f64> = (0..=1000).map(|k| k as f64 * 1e-3).collect();
    let thetas = times.iter().map(|&t| traj.at(t).0).collect();
    (times, thetas)
}

fn bench(c: &mut Criterion) {
    let (checker, kin) = setup();
    let moves = [
        ("clear", [1.0, 0.9, 1.0]),
        ("clear_min_at_start", [0.4, 0.9, 1.0]),
        ("through_stack", [0.75, -0.6, 1.5]),
    ];
    for (name, goal) in moves {
        let (times, thetas) = samples(&kin, goal);
        let dense = checker.sweep_dense(&times, &thetas).unwrap();
        let ca = checker.sweep_conservative(&times, &thetas).unwrap();
        let sparse = checker.sweep_sparse(&times, &thetas).unwrap();
        eprintln!(
            "{name}: min {:.4} m ({} / {}) at {:.3} s; below 0 at {:?} s; queried: dense {}, conservative {}, sparse {}",
            ca.min.clearance.distance,
            ca.min.clearance.body1,
            ca.min.clearance.body2,
            ca.min.time,
            ca.below_zero.as_ref().map(|s| s.time),
            dense.queried,
            ca.queried,
            sparse.queried
        );
        for sweep in [&ca, &sparse] {
            assert_eq!(sweep.min.clearance.distance, dense.min.clearance.distance);
            assert_eq!(sweep.crossings, dense.crossings);
            assert_eq!(sweep.violating, dense.violating);
        }
        c.bench_function(&format!("clearance_{name}_dense_1001"), |b| {
            b.iter(|| checker.sweep_dense(&times, &thetas).unwrap())
        });
        c.bench_function(&format!("clearance_{name}_conservative_1001"), |b| {
            b.iter(|| checker.sweep_conservative(&times, &thetas).unwrap())
        });
        c.bench_function(&format!("clearance_{name}_sparse_1001"), |b| {
            b.iter(|| checker.sweep_sparse(&times, &thetas).unwrap())
        });
    }
    let (_, thetas) = samples(&kin, [1.0, 0.9, 1.0]);
    c.bench_function("clearance_one_pose", |b| {
        b.iter(|| checker.clearance(&thetas[500]))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
