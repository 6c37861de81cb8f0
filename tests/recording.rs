//! Rerun recordings: a synthetic run of the shipped palletizer is written and read back
//! with rerun's own decoder (`ChunkStore::from_rrd_reader`); entity paths, row counts and
//! values must be what went in. Also the temporary-name behaviour and the write time of a
//! recording of realistic size.

mod common;
use common::rrd::*;
use common::*;
use palletizer_energy::description::Description;
use palletizer_energy::kinematics::link_poses;
use palletizer_energy::recording::{
    BoxSet, Energy, LineSet, PointColors, PointSet, Quantity, RecordingError, RecordingInput,
    RobotMotion, SIM_TIME, Series, Times, paths, write_rrd,
};
use palletizer_energy::trajectory::{Poly7, Trajectory};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// A fresh directory for one test.
fn test_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "palletizer-recording-{}-{name}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const START: [f64; 4] = [-0.6, 0.9, 2.6, 0.0];
const GOAL: [f64; 4] = [0.8, 0.5, 2.2, 1.2];

/// Planned motion (poly7) and a "measured" one that lags and rings a little.
fn motions(duration: f64, n: usize) -> (Vec<f64>, Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let traj = Poly7::new(&START, &GOAL, duration).unwrap();
    let dt = duration / (n - 1) as f64;
    let times: Vec<f64> = (0..n).map(|i| i as f64 * dt).collect();
    let plan: Vec<Vec<f64>> = times.iter().map(|&t| traj.at(t).0).collect();
    let vpm = times
        .iter()
        .zip(&plan)
        .map(|(&t, q)| {
            q.iter()
                .enumerate()
                .map(|(k, x)| x + 0.002 * (k as f64 + 1.0) * (40.0 * t).sin() * (-2.0 * t).exp())
                .collect()
        })
        .collect();
    (times, plan, vpm)
}

/// The synthetic run: two robots, per-joint series of several models, energy, a search
/// series on a sequence timeline, markers.
fn synthetic<'a>(desc: &'a Description, n: usize) -> RecordingInput<'a> {
    let duration = 1.2;
    let (times, plan, vpm) = motions(duration, n);
    let step = Duration::from_nanos((duration * 1e9 / (n - 1) as f64).round() as u64);
    let uniform = Times::Uniform {
        start: Duration::ZERO,
        step,
        len: n,
    };
    let mut input = RecordingInput::new(desc, "synthetic poly7 move");
    input.summary =
        "joint  E_rdm [J]  E_vpm [J]\n1      123.4      125.0\n2      -56.7      -55.1\n".into();
    input
        .robots
        .push(RobotMotion::new("plan", uniform.clone(), plan.clone()).with_tool_path("tcp"));
    input
        .robots
        .push(RobotMotion::new("vpm", uniform.clone(), vpm.clone()).ghost());
    let secs = Times::Seconds(times.clone());
    let mut energy = 0.0;
    let mut e = Vec::new();
    for k in 0..4 {
        let col = |m: &Vec<Vec<f64>>| m.iter().map(|r| r[k]).collect::<Vec<f64>>();
        input.series.push(Series::joint(
            k,
            Quantity::Angle,
            "plan",
            secs.clone(),
            col(&plan),
        ));
        input.series.push(Series::joint(
            k,
            Quantity::Angle,
            "vpm",
            secs.clone(),
            col(&vpm),
        ));
        let tau: Vec<f64> = times
            .iter()
            .map(|t| 1000.0 * (k as f64 + 1.0) * (3.0 * t + k as f64).sin() + 0.1)
            .collect();
        for (m, model) in ["rdm", "rfcdm", "vpm"].iter().enumerate() {
            let v: Vec<f64> = tau.iter().map(|x| x * (1.0 + 0.01 * m as f64)).collect();
            input.series.push(Series::joint(
                k,
                Quantity::Torque,
                model,
                secs.clone(),
                v.clone(),
            ));
            if m > 0 {
                let err = v.iter().zip(&tau).map(|(a, b)| a - b).collect();
                input.series.push(Series::joint(
                    k,
                    Quantity::TorqueError,
                    model,
                    secs.clone(),
                    err,
                ));
            }
        }
        let tm: Vec<f64> = tau.iter().map(|x| x / 100.0).collect();
        input.series.push(Series::joint(
            k,
            Quantity::MotorTorque,
            "rfcdm",
            secs.clone(),
            tm,
        ));
        input
            .series
            .push(Series::motor_torque_limit(k, 0.0, duration, -40.0, 40.0));
        let p: Vec<f64> = tau.iter().map(|x| x * 0.3).collect();
        input
            .series
            .push(Series::joint(k, Quantity::Power, "poly7", secs.clone(), p));
    }
    for i in 0..n {
        energy += 0.5 * i as f64;
        e.push(energy);
    }
    let positive: Vec<f64> = e.iter().map(|x| 2.0 * x).collect();
    input
        .series
        .push(Series::energy(Energy::Signed, "poly7", secs.clone(), e));
    input.series.push(Series::energy(
        Energy::Positive,
        "poly7",
        secs.clone(),
        positive,
    ));
    input.series.push(Series::new(
        "search/J_S",
        "J",
        Times::Sequence {
            timeline: "candidate".into(),
            values: vec![0, 1, 2, 5],
        },
        vec![10.0, 8.5, f64::NAN, 7.25],
    ));
    input.boxes.push(BoxSet::new(
        "stack",
        vec![[1.5, -0.5, 0.1], [1.5, -0.15, 0.1], [1.5, -0.5, 0.3]],
        [0.35, 0.35, 0.2],
        [200, 160, 110, 255],
    ));
    input.points.push(PointSet::new(
        "candidates",
        vec![[1.0, 0.0, 1.0], [1.1, 0.0, 1.0], [1.2, 0.0, 1.0]],
        PointColors::Value(vec![Some(3.0), None, Some(1.0)]),
        0.02,
    ));
    input.points.push(PointSet::new(
        "pick",
        vec![[1.5, -0.5, 0.4]],
        PointColors::Uniform([255, 0, 0, 255]),
        0.04,
    ));
    input.lines.push(LineSet {
        name: "straight".into(),
        strips: vec![vec![[1.0, 0.0, 1.0], [1.5, -0.5, 0.4]]],
        color: [0, 0, 0, 255],
        radius: 0.003,
    });
    input
}

#[test]
fn a_synthetic_run_reads_back_with_rerun_s_decoder() {
    let desc = palletizer();
    let n = 121;
    let input = synthetic(&desc, n);
    let dir = test_dir("readback");
    let path = dir.join("synthetic.rrd");
    let stats = write_rrd(&path, &input).unwrap();
    assert!(stats.not_drawn.is_empty(), "{:?}", stats.not_drawn);
    assert_eq!(stats.bytes, std::fs::metadata(&path).unwrap().len());

    let (store, has_blueprint) = read_back(&path);
    assert!(has_blueprint, "the default layout travels in the file");
    let chunks = chunks_by_entity(&store);

    // Every link of both robots: one transform per sample, equal to link_poses (f32).
    let tr = rerun::Transform3D::descriptor_translation().component;
    let qc = rerun::Transform3D::descriptor_quaternion().component;
    let step_ns = (1.2e9 / (n - 1) as f64).round() as i64;
    for robot in &input.robots {
        for (l, link) in desc.links.iter().enumerate() {
            let p = ep(&paths::link(&robot.name, &link.name));
            let c = chunks.get(&p).unwrap_or_else(|| panic!("missing {p}"));
            let t = rows(c, SIM_TIME, tr, |c| {
                c.iter_slices::<[f32; 3]>(tr).map(|s| s.to_vec()).collect()
            });
            let q = rows(c, SIM_TIME, qc, |c| {
                c.iter_slices::<[f32; 4]>(qc).map(|s| s.to_vec()).collect()
            });
            assert_eq!(t.len(), n, "{p}");
            assert_eq!(q.len(), n, "{p}");
            for i in [0, n / 3, n - 1] {
                assert_eq!(t[i].0, i as i64 * step_ns, "{p} time {i}");
                let pose = link_poses(&desc, &robot.theta[i])[l];
                let v = pose.translation.vector;
                assert_eq!(
                    t[i].1,
                    vec![[v.x as f32, v.y as f32, v.z as f32]],
                    "{p} {i}"
                );
                let qq = pose.rotation.coords;
                let got = q[i].1[0];
                for k in 0..4 {
                    assert!(
                        (got[k] - qq[k] as f32).abs() <= 1e-6,
                        "{p} {i}: {got:?} vs {qq:?}"
                    );
                }
            }
        }
        // static geometry under every link that has visuals
        for link in &desc.links {
            for i in 0..link.visuals.len() {
                let p = ep(&paths::visual(&robot.name, &link.name, i));
                assert!(chunks.contains_key(&p), "missing {p}");
            }
        }
    }
    // the base box as in the URDF (0.9 x 0.9 x 0.3 at z = 0.15)
    let hs = rerun::Boxes3D::descriptor_half_sizes().component;
    let ce = rerun::Boxes3D::descriptor_centers().component;
    let base = &chunks[&ep(&paths::visual("plan", "base_link", 0))];
    let h: Vec<[f32; 3]> = base
        .iter()
        .flat_map(|c| {
            c.iter_slices::<[f32; 3]>(hs)
                .flat_map(|s| s.to_vec())
                .collect::<Vec<_>>()
        })
        .collect();
    let cc: Vec<[f32; 3]> = base
        .iter()
        .flat_map(|c| {
            c.iter_slices::<[f32; 3]>(ce)
                .flat_map(|s| s.to_vec())
                .collect::<Vec<_>>()
        })
        .collect();
    assert_eq!(h, vec![[0.45, 0.45, 0.15]]);
    assert_eq!(cc, vec![[0.0, 0.0, 0.15]]);

    // The tool path: one strip with a point per sample at the tcp.
    let strips = rerun::LineStrips3D::descriptor_strips().component;
    let tp = &chunks[&ep(&paths::tool_path("plan"))];
    let strip: Vec<rerun::components::LineStrip3D> = tp
        .iter()
        .flat_map(|c| {
            c.iter_component::<rerun::components::LineStrip3D>(strips)
                .flat_map(|x| x.to_vec())
                .collect::<Vec<_>>()
        })
        .collect();
    assert_eq!(strip.len(), 1);
    assert_eq!(strip[0].0.len(), n);
    let tcp = desc.link_index("tcp").unwrap();
    let last = link_poses(&desc, &input.robots[0].theta[n - 1])[tcp]
        .translation
        .vector;
    let got: [f32; 3] = strip[0].0[n - 1].into();
    assert_eq!(got, [last.x as f32, last.y as f32, last.z as f32]);

    // Every time series: as many rows as went in, exact times and f64 values.
    for s in &input.series {
        let p = ep(&s.path);
        let c = chunks.get(&p).unwrap_or_else(|| panic!("missing {p}"));
        let (timeline, want_t): (&str, Vec<i64>) = match &s.times {
            Times::Seconds(v) => (
                SIM_TIME,
                v.iter().map(|t| (t * 1e9).round() as i64).collect(),
            ),
            Times::Sequence { timeline, values } => (timeline.as_str(), values.clone()),
            other => panic!("unexpected {other:?}"),
        };
        let r = scalars(c, timeline);
        assert_eq!(r.len(), s.times.len(), "{p}: rows");
        let w = s.names.len();
        for (i, (t, v)) in r.iter().enumerate() {
            assert_eq!(*t, want_t[i], "{p} time {i}");
            let want = &s.values[i * w..(i + 1) * w];
            assert_eq!(v.len(), w, "{p} row {i}");
            for (a, b) in v.iter().zip(want) {
                assert!(a.to_bits() == b.to_bits(), "{p} row {i}: {a} vs {b}");
            }
        }
    }
    // the 1 ms-style float times land on exact nanoseconds
    let r = scalars(&chunks[&ep("joints/3/torque/rdm")], SIM_TIME);
    assert_eq!(r[n - 1].0, 1_200_000_000);
    assert_eq!(r[60].0, 600_000_000);
    // documented paths
    assert!(chunks.contains_key(&ep("joints/1/motor_torque/limit")));
    assert!(chunks.contains_key(&ep("joints/4/torque_error/vpm")));
    // the signed and the positive-only energy under distinct names
    assert!(chunks.contains_key(&ep("energy/signed/poly7")));
    assert!(chunks.contains_key(&ep("energy/positive/poly7")));
    assert!(!chunks.contains_key(&ep("energy/poly7")));

    // Markers.
    for p in [
        "world/boxes/stack",
        "world/points/candidates",
        "world/points/pick",
        "world/lines/straight",
    ] {
        assert!(chunks.contains_key(&ep(p)), "missing {p}");
    }
    let col = rerun::Points3D::descriptor_colors().component;
    let colors: Vec<u32> = chunks[&ep("world/points/candidates")]
        .iter()
        .flat_map(|c| {
            c.iter_slices::<u32>(col)
                .flat_map(|s| s.to_vec())
                .collect::<Vec<_>>()
        })
        .collect();
    assert_eq!(colors.len(), 3);
    assert_eq!(colors[1], 0x969696ff, "infeasible candidate is grey");
    assert_ne!(colors[0], colors[2], "values map to different colours");
    let lab = rerun::Points3D::descriptor_labels().component;
    let labels: Vec<String> = chunks[&ep("world/points/candidates")]
        .iter()
        .flat_map(|c| {
            c.iter_component::<rerun::components::Text>(lab)
                .flat_map(|x| x.to_vec())
                .collect::<Vec<_>>()
        })
        .map(|t| t.as_str().to_string())
        .collect();
    assert_eq!(labels, ["3", "infeasible", "1"], "the value shows on hover");

    // The report carries the summary text verbatim.
    let text = rerun::TextDocument::descriptor_text().component;
    let doc: Vec<rerun::components::Text> = chunks[&ep(paths::REPORT)]
        .iter()
        .flat_map(|c| {
            c.iter_component::<rerun::components::Text>(text)
                .flat_map(|x| x.to_vec())
                .collect::<Vec<_>>()
        })
        .collect();
    assert_eq!(doc.len(), 1);
    assert!(doc[0].as_str().contains("# synthetic poly7 move"));
    assert!(doc[0].as_str().contains(input.summary.trim_end()));

    // Nothing but the file itself is left in the directory.
    let names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, vec![std::ffi::OsString::from("synthetic.rrd")]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_failing_input_leaves_no_file_and_keeps_an_existing_one() {
    let desc = palletizer();
    let dir = test_dir("failing");
    let path = dir.join("run.rrd");
    // The bad series comes last: the robots and other series are written first.
    let mut input = synthetic(&desc, 31);
    input.series.push(Series::new(
        "joints/1/torque/broken",
        "N·m",
        Times::every(0.01, 5),
        vec![1.0; 4],
    ));
    let err = write_rrd(&path, &input).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, RecordingError::Input { .. }), "{msg}");
    assert!(msg.contains(&path.display().to_string()), "{msg}");
    assert!(msg.contains("joints/1/torque/broken"), "{msg}");
    assert!(!path.exists());
    assert_eq!(
        std::fs::read_dir(&dir).unwrap().count(),
        0,
        "no temporary file left"
    );

    // An existing recording under the final name survives a failed rewrite untouched.
    let good = synthetic(&desc, 31);
    write_rrd(&path, &good).unwrap();
    let before = std::fs::read(&path).unwrap();
    let mut bad = synthetic(&desc, 31);
    bad.robots[1].theta.pop();
    let err = write_rrd(&path, &bad).unwrap_err().to_string();
    assert!(err.contains("robot 'vpm'"), "{err}");
    assert_eq!(std::fs::read(&path).unwrap(), before);
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);

    // Other input errors name what is wrong.
    let mut bad = synthetic(&desc, 31);
    bad.robots[0].tool_link = Some("no_such_link".into());
    let err = write_rrd(&path, &bad).unwrap_err().to_string();
    assert!(err.contains("no_such_link"), "{err}");
    let mut bad = synthetic(&desc, 31);
    bad.series.push(bad.series[0].clone());
    let err = write_rrd(&path, &bad).unwrap_err().to_string();
    assert!(err.contains("defined twice"), "{err}");
    assert_eq!(std::fs::read(&path).unwrap(), before);
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A recording of realistic size: 3 s at 1 ms (3001 samples), two robots of every link,
/// 45 series. It is written under the temporary name (a watcher sees it) and appears
/// under the final name only complete. Prints the write time.
#[test]
fn a_realistic_recording_is_written_quickly_and_appears_complete() {
    let desc = palletizer();
    let n = 3001;
    let (times, plan, vpm) = motions(3.0, n);
    let secs = Times::Seconds(times.clone());
    let mut input = RecordingInput::new(&desc, "realistic size");
    input.summary = "summary".into();
    input
        .robots
        .push(RobotMotion::new("plan", Times::every(0.001, n), plan.clone()).with_tool_path("tcp"));
    input
        .robots
        .push(RobotMotion::new("vpm", Times::every(0.001, n), vpm).ghost());
    for k in 0..4 {
        let base: Vec<f64> = times
            .iter()
            .map(|t| (t * (k + 1) as f64).sin() * 500.0)
            .collect();
        let v = |f: f64| base.iter().map(|x| x * f).collect::<Vec<f64>>();
        for (q, src) in [
            (Quantity::Angle, "plan"),
            (Quantity::Angle, "vpm"),
            (Quantity::Velocity, "plan"),
            (Quantity::Torque, "rdm"),
            (Quantity::Torque, "rfcdm"),
            (Quantity::Torque, "vpm"),
            (Quantity::TorqueError, "rfcdm"),
            (Quantity::TorqueError, "vpm"),
            (Quantity::MotorTorque, "rfcdm"),
            (Quantity::MotorTorque, "vpm"),
            (Quantity::Power, "poly7"),
        ] {
            input.series.push(Series::joint(
                k,
                q,
                src,
                secs.clone(),
                v(1.0 + k as f64 * 0.01),
            ));
        }
        input
            .series
            .push(Series::motor_torque_limit(k, 0.0, 3.0, -40.0, 40.0));
    }
    input.series.push(Series::energy(
        Energy::Positive,
        "poly7",
        secs.clone(),
        times.clone(),
    ));
    let rows: usize = input.series.iter().map(|s| s.times.len()).sum::<usize>()
        + input.robots.len() * desc.links.len() * n;

    let dir = test_dir("realistic");
    let path = dir.join("big.rrd");
    let tmp = palletizer_energy::output::temp_path(&path);
    let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let watcher = {
        let (path, tmp, stop) = (path.clone(), tmp.clone(), stop.clone());
        std::thread::spawn(move || {
            let (mut saw_tmp, mut final_sizes) = (false, Vec::new());
            while !stop.load(std::sync::atomic::Ordering::SeqCst) {
                saw_tmp |= tmp.exists();
                if let Ok(m) = std::fs::metadata(&path) {
                    final_sizes.push(m.len());
                }
                std::thread::sleep(Duration::from_micros(200));
            }
            (saw_tmp, final_sizes)
        })
    };
    let t0 = Instant::now();
    let stats = write_rrd(&path, &input).unwrap();
    let elapsed = t0.elapsed();
    stop.store(true, std::sync::atomic::Ordering::SeqCst);
    let (saw_tmp, final_sizes) = watcher.join().unwrap();
    println!(
        "realistic recording: {rows} rows ({} series, {} link transforms x {n}), {:.1} MB, written in {:.0} ms",
        input.series.len(),
        input.robots.len() * desc.links.len(),
        stats.bytes as f64 / 1e6,
        elapsed.as_secs_f64() * 1e3
    );
    assert_eq!(stats.rows, rows);
    assert!(
        saw_tmp,
        "the recording is written under the temporary name first"
    );
    assert!(
        final_sizes.iter().all(|&s| s == stats.bytes),
        "the final name only ever shows the complete file: {final_sizes:?}"
    );
    assert!(!tmp.exists());
    // generous bound (shared 2-core machine): a scenario simulating this takes seconds
    assert!(elapsed < Duration::from_secs(5), "{elapsed:?}");

    let (store, _) = read_back(&path);
    let chunks = chunks_by_entity(&store);
    assert_eq!(
        scalars(&chunks[&ep("joints/2/torque/vpm")], SIM_TIME).len(),
        n
    );
    assert_eq!(
        scalars(&chunks[&ep("joints/2/torque/vpm")], SIM_TIME)[n - 1].0,
        3_000_000_000
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn times_convert_exactly() {
    let desc = palletizer();
    let dir = test_dir("times");
    let path = dir.join("t.rrd");
    let mut input = RecordingInput::new(&desc, "times");
    let secs: Vec<f64> = (0..2001).map(|i| i as f64 * 0.001).collect();
    input.series.push(Series::new(
        "a/secs",
        "",
        Times::Seconds(secs),
        vec![0.0; 2001],
    ));
    input.series.push(Series::new(
        "a/durations",
        "",
        Times::Durations(vec![Duration::from_nanos(1), Duration::from_micros(1500)]),
        vec![1.0, 2.0],
    ));
    input.series.push(Series::new(
        "a/uniform",
        "",
        Times::Uniform {
            start: Duration::from_millis(100),
            step: Duration::from_micros(250),
            len: 3,
        },
        vec![1.0, 2.0, 3.0],
    ));
    write_rrd(&path, &input).unwrap();
    let (store, _) = read_back(&path);
    let chunks = chunks_by_entity(&store);
    let t = |p: &str| -> Vec<i64> {
        scalars(&chunks[&ep(p)], SIM_TIME)
            .into_iter()
            .map(|r| r.0)
            .collect()
    };
    assert_eq!(
        t("a/secs"),
        (0..2001).map(|i| i * 1_000_000).collect::<Vec<i64>>()
    );
    assert_eq!(t("a/durations"), vec![1, 1_500_000]);
    assert_eq!(t("a/uniform"), vec![100_000_000, 100_250_000, 100_500_000]);

    // non-finite times and reserved sequence names are input errors
    let mut bad = RecordingInput::new(&desc, "bad");
    bad.series.push(Series::new(
        "a/b",
        "",
        Times::Seconds(vec![f64::NAN]),
        vec![0.0],
    ));
    assert!(matches!(
        write_rrd(&path, &bad),
        Err(RecordingError::Input { .. })
    ));
    let mut bad = RecordingInput::new(&desc, "bad");
    bad.series.push(Series::new(
        "a/b",
        "",
        Times::Sequence {
            timeline: SIM_TIME.into(),
            values: vec![1],
        },
        vec![0.0],
    ));
    assert!(matches!(
        write_rrd(&path, &bad),
        Err(RecordingError::Input { .. })
    ));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Not a check: writes the synthetic run at 1 ms to `$PALLETIZER_RECORDING_DEMO` (default
/// `<tmp>/palletizer-recording-demo.rrd`) to open in the viewer:
/// `cargo test --release --test recording -- --ignored --nocapture demo`.
#[test]
#[ignore]
fn demo_recording_for_the_viewer() {
    let desc = palletizer();
    let input = synthetic(&desc, 1201);
    let path = std::env::var_os("PALLETIZER_RECORDING_DEMO")
        .map(PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join("palletizer-recording-demo.rrd"));
    let stats = write_rrd(&path, &input).unwrap();
    println!("wrote {} ({} bytes)", path.display(), stats.bytes);
}

/// A diverged simulation still gets a recording: samples with non-finite coordinates are
/// not drawn (the robot keeps its last finite pose) and the report says so.
#[test]
fn non_finite_samples_are_skipped_and_reported() {
    let desc = palletizer();
    let dir = test_dir("nonfinite");
    let path = dir.join("diverged.rrd");
    let mut input = synthetic(&desc, 21);
    for i in 15..21 {
        input.robots[1].theta[i][2] = f64::NAN;
    }
    let stats = write_rrd(&path, &input).unwrap();
    assert_eq!(stats.not_drawn.len(), 1, "{:?}", stats.not_drawn);
    assert!(
        stats.not_drawn[0].contains("'vpm': 6 of 21"),
        "{:?}",
        stats.not_drawn
    );
    let (store, _) = read_back(&path);
    let chunks = chunks_by_entity(&store);
    let tr = rerun::Transform3D::descriptor_translation().component;
    let count = |robot: &str| {
        rows(
            &chunks[&ep(&paths::link(robot, "flange"))],
            SIM_TIME,
            tr,
            |c| c.iter_slices::<[f32; 3]>(tr).map(|s| s.to_vec()).collect(),
        )
    };
    assert_eq!(count("plan").len(), 21);
    let vpm = count("vpm");
    assert_eq!(vpm.len(), 15);
    assert_eq!(
        vpm[14].0,
        count("plan")[14].0,
        "the finite samples keep their times"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
