//! Speed of the virtual prototype (rapier3d-f64 multibody of the full palletizer: 11 DoFs,
//! 7 mimic couplings, 4 flexible drives): wall time per simulated second.
//! Target (issue): at least 20x faster than real time on one core at settings that meet
//! the accuracy targets (the defaults; see `tests/virtual_prototype.rs::tradeoff_table`).
//!
//! Besides criterion's timing of one simulated second, it prints the real-time factor of
//! a few settings (best of 3 runs).

use criterion::{Criterion, criterion_group, criterion_main};
use palletizer_energy::description::Description;
use palletizer_energy::drives::Drives;
use palletizer_energy::dynamics::rnea::Rdm;
use palletizer_energy::trajectory::Poly7;
use palletizer_energy::virtual_prototype::{
    DriveMode, ServoCommands, ServoGains, VirtualPrototype, VpmSettings,
};
use std::hint::black_box;
use std::path::Path;

fn load() -> (Description, Drives) {
    let root = env!("CARGO_MANIFEST_DIR");
    let d = Description::from_file(format!("{root}/robots/palletizer.urdf")).unwrap();
    let dr = Drives::from_file(
        Path::new(&format!("{root}/robots/palletizer.drives.toml")),
        &d,
    )
    .unwrap();
    (d, dr)
}

fn bench(c: &mut Criterion) {
    let (desc, drives) = load();
    let rdm = Rdm::new(&desc).unwrap();
    let plan = Poly7::new(&[0.0, 1.2, 3.3, 0.0], &[1.2, 0.7, 2.9, 0.5], 1.0).unwrap();
    let m = rdm.mass_matrix(&[0.0, 1.2, 3.3, 0.0]);
    let mjj: Vec<f64> = (0..4).map(|j| m[(j, j)]).collect();
    let servo = DriveMode::Servo {
        gains: ServoGains::from_bandwidth(&drives, &mjj, 15.0, 0.7),
        commands: ServoCommands::from_plan(&plan, &drives, &rdm, 1e-3, 1.0).unwrap(),
    };

    println!("real-time factor (1 simulated s, best of 3):");
    for (label, s) in [
        ("defaults (h 0.5 ms, 30 PGS)", VpmSettings::default()),
        (
            "h 1 ms, 30 PGS",
            VpmSettings {
                substeps: 1,
                pgs_iterations: 30,
                ..VpmSettings::default()
            },
        ),
        (
            "h 0.5 ms, 20 PGS",
            VpmSettings {
                pgs_iterations: 20,
                ..VpmSettings::default()
            },
        ),
        (
            "h 0.25 ms, 30 PGS",
            VpmSettings {
                substeps: 4,
                ..VpmSettings::default()
            },
        ),
    ] {
        let mut vpm = VirtualPrototype::new(&desc, &drives, &s).unwrap();
        for (mode_label, mode) in [
            ("prescribed motor", &DriveMode::PrescribedMotor),
            ("servo", &servo),
        ] {
            let best = (0..3)
                .map(|_| vpm.simulate(&plan, mode, 1.0).unwrap().summary.wall_time)
                .fold(f64::INFINITY, f64::min);
            println!(
                "  {label:30} {mode_label:17} {:6.1} ms per simulated s  -> {:5.1}x real time",
                1e3 * best,
                1.0 / best
            );
        }
    }

    let mut vpm = VirtualPrototype::new(&desc, &drives, &VpmSettings::default()).unwrap();
    let mut g = c.benchmark_group("virtual_prototype");
    g.sample_size(10);
    g.bench_function("one_simulated_second_prescribed_motor", |b| {
        b.iter(|| {
            black_box(
                vpm.simulate(&plan, &DriveMode::PrescribedMotor, 1.0)
                    .unwrap()
                    .summary
                    .energy_signed,
            )
        })
    });
    g.bench_function("one_simulated_second_servo", |b| {
        b.iter(|| {
            black_box(
                vpm.simulate(&plan, &servo, 1.0)
                    .unwrap()
                    .summary
                    .energy_signed,
            )
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
