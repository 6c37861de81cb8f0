//! Measured data: the comparison finds the lag and the noise level of the shipped
//! SYNTHETIC file (the prototype's own output, delayed and noisy: a test of the
//! comparison, not a validation), the shipped file is what its generator writes, the
//! lag estimate on a known signal (both signs), the channels that need the drive model,
//! and bad files named with line and column.

mod common;
use common::repo;
use palletizer_energy::experiments::{Silent, torque_validation};
use palletizer_energy::measured::compare::{self, NO_SOURCE, Run, Source};
use palletizer_energy::measured::synthetic::{self, SIGMA_TAU, SIGMA_TM};
use palletizer_energy::measured::{self, Kind};
use palletizer_energy::scenario::{ExperimentConfig, Scenario};
use palletizer_energy::trajectory_file::FileError;

fn example() -> (Scenario, torque_validation::Config) {
    let scn = Scenario::from_file(&repo("scenarios/door_velocity_measured.toml")).unwrap();
    let ExperimentConfig::TorqueValidation(cfg) = &scn.experiment else {
        panic!("a torque validation")
    };
    let cfg = cfg.clone();
    (scn, cfg)
}

/// The comparison of the shipped synthetic file recovers the generator's lag (7
/// samples) exactly and, once aligned, its noise: the RMS error of the prototype
/// against the file is the noise sigma within 5 % (about 1800 samples: the RMS of
/// Gaussian noise has a relative spread of 1/sqrt(2N) = 1.7 %, so 5 % is 3 spreads).
/// Not aligned, the errors are larger. The shipped file is byte for byte what the
/// documented generator writes from this run.
#[test]
fn the_synthetic_example_gives_back_its_lag_and_noise() {
    let (scn, cfg) = example();
    let robot = scn.load_robot().unwrap();
    let v = torque_validation::run(&cfg, &robot, &Silent).unwrap();
    let shipped =
        std::fs::read_to_string(repo("scenarios/data/door_velocity_measured_SYNTHETIC.csv"))
            .unwrap();
    assert!(shipped.starts_with("# SYNTHETIC DATA, NOT A MEASUREMENT"));
    assert_eq!(
        synthetic::of_prototype(&v.t, &v.vpm, "door_velocity"),
        shipped,
        "regenerate with: cargo run --release --bin synthesize_measured -- scenarios/door_velocity.toml scenarios/data/door_velocity_measured_SYNTHETIC.csv"
    );
    let c = v.measured.as_ref().unwrap();
    assert!(c.synthetic && c.aligned);
    assert_eq!(c.lag_samples, synthetic::LAG as i64);
    assert!((c.lag_s - 0.007).abs() < 1e-15);
    for ch in &c.channels {
        let sigma = if ch.kind == Kind::Tau {
            SIGMA_TAU
        } else {
            SIGMA_TM
        };
        let vpm = ch.errors.iter().find(|e| e.source == "vpm").unwrap();
        let r = vpm.rms_error / sigma;
        assert!(
            (r - 1.0).abs() < 0.05,
            "{}: RMS {} for sigma {sigma}",
            ch.channel,
            vpm.rms_error
        );
        assert!(
            vpm.max_error < 5.0 * sigma,
            "{}: {}",
            ch.channel,
            vpm.max_error
        );
        assert!(ch.samples > 1780, "{}", ch.samples);
        assert_eq!(ch.errors.len(), 3, "rdm, rfcdm and the prototype");
    }
    // not aligned: the same lag is reported, and the 7 ms shift adds to the errors
    let mut cfg2 = cfg.clone();
    cfg2.measured.as_mut().unwrap().align = Some(false);
    let w = torque_validation::run(&cfg2, &robot, &Silent).unwrap();
    let d = w.measured.as_ref().unwrap();
    assert!(!d.aligned && d.lag_samples == 7);
    for (a, b) in c.channels.iter().zip(&d.channels) {
        let rms = |x: &compare::ChannelResult| {
            x.errors
                .iter()
                .find(|e| e.source == "vpm")
                .unwrap()
                .rms_error
        };
        assert!(
            rms(b) > 1.2 * rms(a),
            "{}: {} vs {}",
            a.channel,
            rms(b),
            rms(a)
        );
    }
    // the report says the file is synthetic
    let text = torque_validation::report::text(&v);
    assert!(text.contains("SYNTHETIC"), "{text}");
}

/// A known signal and a delayed copy: the lag is found with its sign; channels that no
/// source has are not compared, and say so.
#[test]
fn the_lag_of_a_known_signal_and_the_channels_not_compared() {
    let dt = 1e-3;
    let t: Vec<f64> = (0..2000).map(|i| i as f64 * dt).collect();
    let f = |x: f64| (7.0 * x).sin() + 0.3 * (23.0 * x).cos();
    let tau: Vec<Vec<f64>> = t.iter().map(|&x| vec![f(x), 2.0 * f(x + 0.1)]).collect();
    let tm: Vec<Vec<f64>> = tau
        .iter()
        .map(|r| vec![r[0] / 100.0, r[1] / 100.0])
        .collect();
    let dq: Vec<Vec<f64>> = t.iter().map(|_| vec![1.0, 0.0]).collect();
    for lag in [-13i64, 0, 5, 40] {
        // measured(t) = source(t - lag dt)
        let mt: Vec<f64> = t.clone();
        let shifted = |j: usize| -> Vec<f64> {
            (0..t.len())
                .map(|i| tau[(i as i64 - lag).clamp(0, t.len() as i64 - 1) as usize][j])
                .collect()
        };
        let m = measured::Measured {
            file: "known.csv".into(),
            t: mt,
            channels: vec![
                measured::Channel {
                    name: "tau1".into(),
                    kind: Kind::Tau,
                    joint: Some(0),
                    values: shifted(0),
                },
                measured::Channel {
                    name: "tau2".into(),
                    kind: Kind::Tau,
                    joint: Some(1),
                    values: shifted(1),
                },
                measured::Channel {
                    name: "current1".into(),
                    kind: Kind::Current,
                    joint: Some(0),
                    values: vec![1.0; t.len()],
                },
                measured::Channel {
                    name: "power_bus".into(),
                    kind: Kind::PowerBus,
                    joint: None,
                    values: vec![1.0; t.len()],
                },
            ],
            origin: vec![Default::default(); t.len()],
            synthetic: false,
        };
        let run = Run {
            t: &t,
            dt,
            dq: &dq,
            ratio: &[100.0, 100.0],
            k_t: &[1.0, 1.0],
            sources: vec![Source {
                name: "vpm",
                tau: &tau,
                tm: &tm,
                current: None,
                power: None,
                bus: None,
            }],
            reference: 0,
        };
        let c = compare::compare(&m, &run, true);
        assert_eq!(c.lag_samples, lag);
        // aligned: exact but for the held ends (|lag| samples at one end)
        let e = &c.channels[0].errors[0];
        assert!(e.rms_error < 1e-12, "lag {lag}: {}", e.rms_error);
        assert_eq!(c.channels[0].samples, t.len() - lag.unsigned_abs() as usize);
        for ch in &c.channels[2..] {
            assert_eq!(ch.note.as_deref(), Some(NO_SOURCE));
            assert!(ch.errors.is_empty() && ch.samples == 0);
        }
    }
}

fn tmp(name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("pe-measured-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn line_col(e: &FileError) -> (usize, usize) {
    match e {
        FileError::At { line, column, .. } => (*line, *column),
        other => panic!("no line and column: {other}"),
    }
}

#[test]
fn bad_measured_files_name_the_file_line_and_column() {
    let cases = [
        (
            "unknown.csv",
            "t,tau1,torque2\n0,1,2\n1,1,2\n",
            (1, 8),
            "unknown column 'torque2'",
        ),
        (
            "joint.csv",
            "t,tau5\n0,1\n1,1\n",
            (1, 3),
            "unknown column 'tau5'",
        ),
        (
            "twice.csv",
            "t,tm1,tm1\n0,1,1\n1,1,1\n",
            (1, 7),
            "given twice",
        ),
        ("notime.csv", "tau1,tau2\n0,1\n", (1, 1), "no column 't'"),
        ("nochannel.csv", "t\n0\n1\n", (1, 1), "no measured column"),
        (
            "time.csv",
            "t,tau1\n0,1\n0.5,1\n0.4,1\n",
            (4, 1),
            "does not increase",
        ),
        ("nan.csv", "t,tau1\n0,1\n0.5,nan\n", (3, 5), "not finite"),
        ("fields.csv", "t,tau1\n0,1,2\n", (2, 5), "3 fields"),
    ];
    for (name, text, at, words) in cases {
        let e = measured::read(&tmp(name, text), 4).expect_err(name);
        assert_eq!(line_col(&e), at, "{e}");
        assert!(
            e.to_string().contains(name) && e.to_string().contains(words),
            "{e}"
        );
    }
    // no overlap with the run [0, 1.8] s: points at the first row (after) or the last
    // (before)
    let after = measured::read(&tmp("after.csv", "# x\nt,tau1\n2.0,1\n3.0,1\n"), 4).unwrap();
    let e = after.check_overlap(1.8).unwrap_err();
    assert_eq!(line_col(&e), (3, 1));
    assert!(e.to_string().contains("do not overlap"), "{e}");
    let before = measured::read(&tmp("before.csv", "t,tau1\n-3,1\n-2,1\n"), 4).unwrap();
    assert_eq!(line_col(&before.check_overlap(1.8).unwrap_err()), (3, 1));
    assert!(measured::read(&tmp("one.csv", "t,tau1\n0,1\n"), 4).is_err());
}

/// Currents, axis powers and the bus power go through the drive model: a SYNTHETIC
/// file of the prototype's own `current1`, `power2` and `power_bus` (delayed 7 samples,
/// with noise) is compared with the prototype within its noise (RMS / sigma within
/// 5 %, as above) once aligned, and the models' values (from their motor torques at
/// the planned speeds through k_t and the losses) are compared too.
#[test]
fn currents_and_powers_are_compared_through_the_drive_model() {
    let (scn, cfg) = example();
    let robot = scn.load_robot().unwrap();
    let v = torque_validation::run(&cfg, &robot, &Silent).unwrap();
    let s = &v.vpm.samples;
    let channels = vec![
        (
            "current1".to_string(),
            s.iter().map(|x| x.current[0]).collect(),
        ),
        (
            "power2".to_string(),
            s.iter().map(|x| x.electrical_power[1]).collect(),
        ),
        (
            "power_bus".to_string(),
            s.iter().map(|x| x.bus_power).collect(),
        ),
        (
            "tau2".to_string(),
            s.iter().map(|x| x.spring_torque[1]).collect(),
        ),
    ];
    let sigma = [0.05, 20.0, 50.0, SIGMA_TAU];
    let recipe = synthetic::Recipe {
        lag: 7,
        sigma: sigma.to_vec(),
        seed: 3,
        provenance: "the prototype's current1, power2, power_bus and tau2 (test)".into(),
    };
    let path = tmp("electric.csv", &synthetic::csv(&v.t, &channels, &recipe));
    let mut cfg2 = cfg.clone();
    cfg2.measured.as_mut().unwrap().file_path = Some(path);
    let w = torque_validation::run(&cfg2, &robot, &Silent).unwrap();
    let c = w.measured.as_ref().unwrap();
    assert_eq!(c.lag_samples, 7);
    for (ch, sg) in c.channels.iter().zip(sigma) {
        assert_eq!(ch.note, None, "{}", ch.channel);
        assert_eq!(ch.errors.len(), 3, "{}: rdm, rfcdm, vpm", ch.channel);
        let vpm = ch.errors.iter().find(|e| e.source == "vpm").unwrap();
        let r = vpm.rms_error / sg;
        assert!(
            (r - 1.0).abs() < 0.05,
            "{}: RMS {} for sigma {sg}",
            ch.channel,
            vpm.rms_error
        );
    }
    // the rigid model's current is its motor torque over k_t: its error against the
    // prototype's current is the torque error over k_t (to the noise)
    let kt = robot.drives[0].torque_constant();
    let cur = &c.channels[0];
    let rdm = cur.errors.iter().find(|e| e.source == "rdm").unwrap();
    let tm1 = w.models.iter().find(|m| m.name == "rdm").unwrap();
    let rms_tm: f64 = (tm1
        .t_m
        .iter()
        .zip(s)
        .map(|(a, b)| (a[0] - b.motor_torque[0]).powi(2))
        .sum::<f64>()
        / s.len() as f64)
        .sqrt();
    assert!(
        (rdm.rms_error - rms_tm / kt).abs() < 0.1 * rms_tm / kt + 3.0 * sigma[0],
        "{} vs {}",
        rdm.rms_error,
        rms_tm / kt
    );
}
