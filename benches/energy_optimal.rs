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

criterion_group!(benches, bench);
criterion_main!(benches);
