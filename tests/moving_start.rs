//! A plan that starts moving (a log that begins mid-motion) starts the prototype in
//! motion: the rapier model's dynamic load (independently: against the URDF RNEA), and
//! the tail of a run played from its middle reproduces the whole run's reducer torques
//! there.

mod common;
use palletizer_energy::dynamics::rnea::Rdm;
use palletizer_energy::rng::SplitMix64;
use palletizer_energy::trajectory::{Poly7, Trajectory};
use palletizer_energy::trajectory_file::{self, FileTrajectory, write};
use palletizer_energy::virtual_prototype::{DriveMode, VirtualPrototype, VpmSettings};

/// `M ddq + c + G` of the rapier model (mass matrix and gravity of the multibody, the
/// velocity terms from Christoffel symbols of central differences) equals the URDF
/// RNEA's inverse dynamics at random states. Measured: largest difference 1.0e-10 of
/// `1 + max |tau|`; bound 1e-8 (the differencing's rounding is about 1e-10).
#[test]
fn the_prototypes_dynamic_load_equals_the_rnea() {
    let desc = common::palletizer();
    let drives = common::drives(&desc);
    let rdm = Rdm::new(&desc).unwrap();
    let mut vpm = VirtualPrototype::new(&desc, &drives, &VpmSettings::default()).unwrap();
    let mut rng = SplitMix64::new(5);
    let mut worst = 0.0f64;
    for _ in 0..6 {
        let th = common::random_config(&mut rng, &desc);
        let dth: Vec<f64> = (0..4).map(|_| rng.range(-1.5, 1.5)).collect();
        let ddth: Vec<f64> = (0..4).map(|_| rng.range(-5.0, 5.0)).collect();
        let a = vpm.dynamic_load(&th, &dth, &ddth).unwrap();
        let b = rdm.inverse_dynamics(&th, &dth, &ddth);
        let scale = 1.0 + b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        for j in 0..4 {
            worst = worst.max((a[j] - b[j]).abs() / scale);
        }
    }
    println!("largest |load - RNEA| / (1 + max |tau|): {worst:.3e}");
    assert!(worst < 1e-8, "{worst:e}");
}

/// A poly7 of 2 s played from rest, and its second half exported (at 1 ms, with
/// rates) and played as a file that starts at t = 1 s, at 1.5 rad/s on joint 1: the
/// reducer torques of the half run equal the whole run's over the same times within
/// 0.5 % of the peak per joint (measured 0.07 / 0.24 / 0.23 %; without the reducers'
/// deflection rate at the start, 3.4 % on joint 1, and starting at rest would jerk
/// the motors to speed).
#[test]
fn the_second_half_of_a_run_played_from_its_middle_has_the_same_torques() {
    let desc = common::palletizer();
    let drives = common::drives(&desc);
    let s = VpmSettings::default();
    let mut vpm = VirtualPrototype::new(&desc, &drives, &s).unwrap();
    let full = Poly7::new(
        &[1.3734, 1.3044, 2.9946, 0.0],
        &[0.0, 0.9146, 2.2658, 0.0],
        2.0,
    )
    .unwrap();
    let a = vpm
        .simulate(&full, &DriveMode::PrescribedMotor, 2.3)
        .unwrap();
    // the export of the whole plan, cut at t = 1 s
    let text = write::csv(&full, 1e-3);
    let mut lines = text.lines();
    let mut tail = format!("{}\n", lines.next().unwrap());
    for l in lines {
        let t: f64 = l.split(',').next().unwrap().parse().unwrap();
        if t >= 1.0 - 1e-12 {
            tail.push_str(l);
            tail.push('\n');
        }
    }
    let dir = std::env::temp_dir().join(format!("pe-moving-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("tail.csv");
    std::fs::write(&path, tail).unwrap();
    let names: Vec<String> = desc.active_names().iter().map(|s| s.to_string()).collect();
    let samples = trajectory_file::load(&path, &names, &[3.0; 4]).unwrap();
    let half = FileTrajectory::new("tail", samples);
    assert!(half.at(0.0).1[0].abs() > 1.4, "the file starts moving");
    let b = vpm
        .simulate(&half, &DriveMode::PrescribedMotor, 1.3)
        .unwrap();
    for j in 0..3 {
        let peak = a
            .samples
            .iter()
            .fold(0.0f64, |m, x| m.max(x.spring_torque[j].abs()));
        let mut worst = 0.0f64;
        for (i, x) in b.samples.iter().enumerate() {
            let y = &a.samples[1000 + i];
            assert!((y.time - 1.0 - x.time).abs() < 1e-9);
            worst = worst.max((x.spring_torque[j] - y.spring_torque[j]).abs());
        }
        println!("joint {}: {worst:.3} N m of peak {peak:.1}", j + 1);
        assert!(worst <= 0.005 * peak, "joint {}: {worst} of {peak}", j + 1);
    }
}
