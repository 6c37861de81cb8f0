//! Trajectory files: the readers (CSV, JSON), their checks (file, line, column), the
//! resampling (quintic Hermite exact on quintics; the not-a-knot spline exact on
//! cubics, and its derivative error on a known curve with its convergence order), the
//! writer read back, and the limits report.

mod common;
use palletizer_energy::trajectory::{Poly7, Trajectory};
use palletizer_energy::trajectory_file::limits::{Limits, exceeded};
use palletizer_energy::trajectory_file::resample::Interpolation;
use palletizer_energy::trajectory_file::{self, FileError, FileTrajectory, Samples, write};
use std::path::PathBuf;

fn names() -> Vec<String> {
    ["joint1", "joint2", "joint3", "joint4"]
        .iter()
        .map(|s| s.to_string())
        .collect()
}

/// Generous speed limits for the jump check (rad/s).
const V: [f64; 4] = [3.0, 3.0, 3.0, 3.0];

fn tmp(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pe-trajfile-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn load(name: &str, text: &str) -> Result<Samples, FileError> {
    trajectory_file::load(&tmp(name, text), &names(), &V)
}

/// `(line, column)` of an error, and its text.
fn at(e: &FileError) -> (usize, usize, String) {
    match e {
        FileError::At { line, column, .. } => (*line, *column, e.to_string()),
        other => panic!("expected a line and column: {other}"),
    }
}

fn rows(n: usize, f: impl Fn(f64) -> [f64; 4]) -> String {
    let mut s = String::new();
    for i in 0..n {
        let t = i as f64 * 0.01;
        let q = f(t);
        s.push_str(&format!("{t},{},{},{},{}\n", q[0], q[1], q[2], q[3]));
    }
    s
}

#[test]
fn csv_columns_in_every_documented_form_and_order() {
    // paper names, comments and blank lines
    let a = format!(
        "# a comment\nt,theta1,theta2,theta3,theta4\n\n{}",
        rows(5, |t| [t, 2.0 * t, 0.5, -t])
    );
    let s = load("a.csv", &a).unwrap();
    assert_eq!((s.len(), s.n), (5, 4));
    assert!(s.dq.is_none() && s.ddq.is_none());
    assert_eq!(s.q[4 * 4 + 1], 2.0 * 0.04);
    assert_eq!(
        s.origin[0].line, 4,
        "line numbers count comments and blanks"
    );
    // URDF names in another order, with d / dd prefixes (both forms mixed)
    let mut b = String::from(
        "joint2,t,theta1,joint4,joint3,djoint1,dtheta2,djoint3,djoint4,ddtheta1,ddjoint2,ddjoint3,ddtheta4\n",
    );
    for i in 0..4 {
        let t = i as f64 * 0.1;
        b.push_str(&format!("{},{t},{},0,0,1,2,3,4,5,6,7,8\n", 2.0 * t, t));
    }
    let s = load("b.csv", &b).unwrap();
    assert_eq!(s.t, vec![0.0, 0.1, 0.2, 0.30000000000000004]);
    assert_eq!(&s.q[4..8], &[0.1, 0.2, 0.0, 0.0]);
    assert_eq!(&s.dq.as_ref().unwrap()[..4], &[1.0, 2.0, 3.0, 4.0]);
    assert_eq!(&s.ddq.as_ref().unwrap()[..4], &[5.0, 6.0, 7.0, 8.0]);
    let tr = FileTrajectory::new("b", s);
    assert_eq!(tr.interpolation, Interpolation::QuinticHermite);
}

#[test]
fn bad_csv_files_name_the_file_line_and_column() {
    let head = "t,theta1,theta2,theta3,theta4\n";
    let good = rows(6, |t| [t, t, t, t]);
    let cases: Vec<(&str, String, usize, usize, &str)> = vec![
        // (name, text, line, column, words in the message)
        ("field.csv", format!("{head}0,1,2,3\n"), 2, 7, "4 fields"),
        (
            "nan.csv",
            format!("{head}0,0,0,0,0\n0.01,0,NaN,0,0\n"),
            3,
            8,
            "not finite",
        ),
        (
            "inf.csv",
            format!("{head}0,0,0,0,0\n0.01,0,0,inf,0\n"),
            3,
            10,
            "not finite",
        ),
        (
            "word.csv",
            format!("{head}0,0,x,0,0\n"),
            2,
            5,
            "'x' is not a number",
        ),
        (
            "unknown.csv",
            format!("t,theta1,theta2,theta3,elbow\n{good}"),
            1,
            24,
            "unknown column 'elbow'",
        ),
        (
            "missing.csv",
            format!("t,theta1,theta2,theta4\n{}", "0,0,0,0\n"),
            1,
            1,
            "joint 3 (joint3) has no position",
        ),
        (
            "twice.csv",
            format!("t,theta1,joint1,theta2,theta3,theta4\n{}", "0,0,0,0,0,0\n"),
            1,
            10,
            "repeats",
        ),
        (
            "partial.csv",
            format!("t,theta1,theta2,theta3,theta4,dtheta1\n{}", "0,0,0,0,0,0\n"),
            1,
            1,
            "velocities are given for 1 of 4",
        ),
        (
            "notime.csv",
            "theta1,theta2,theta3,theta4\n0,0,0,0\n".into(),
            1,
            1,
            "no column 't'",
        ),
        (
            "monotone.csv",
            format!("{head}0,0,0,0,0\n0.01,0,0,0,0\n0.01,0,0,0,0\n0.02,0,0,0,0\n"),
            4,
            1,
            "does not increase",
        ),
        (
            "jump.csv",
            format!("{head}0,0,0,0,0\n0.01,0,0,0,0\n0.02,0,0.5,0,0\n0.03,0,0.5,0,0\n"),
            4,
            1,
            "a jump",
        ),
    ];
    for (name, text, line, column, words) in cases {
        let e = load(name, &text).expect_err(name);
        let (l, c, msg) = at(&e);
        assert!(msg.contains(name), "{name}: {msg}");
        assert_eq!((l, c), (line, column), "{name}: {msg}");
        assert!(msg.contains(words), "{name}: {msg}");
    }
    // too few samples, an empty file, an unknown extension: the file is named
    for (name, text, words) in [
        (
            "few.csv",
            format!("{head}0,0,0,0,0\n0.1,0,0,0,0\n"),
            "at least 4",
        ),
        ("empty.csv", String::new(), "no header"),
        ("x.txt", good.clone(), ".csv or .json"),
    ] {
        let e = load(name, &text).expect_err(name);
        let msg = e.to_string();
        assert!(msg.contains(name) && msg.contains(words), "{msg}");
    }
    // a speed 9 times the limit is not a jump (reported by the limits, not refused)
    let ok = format!("{head}0,0,0,0,0\n0.01,0,0.27,0,0\n0.02,0,0.54,0,0\n0.03,0,0.81,0,0\n");
    load("fast.csv", &ok).unwrap();
}

fn point(q: [f64; 4], sec: i64, nanosec: u64) -> String {
    format!(
        "{{\"positions\": [{}, {}, {}, {}], \"time_from_start\": {{\"sec\": {sec}, \"nanosec\": {nanosec}}}}}",
        q[0], q[1], q[2], q[3]
    )
}

#[test]
fn json_joint_trajectories_read_with_positions_of_their_errors() {
    let pts: Vec<String> = (0..5u64)
        .map(|i| {
            point(
                [0.1 * i as f64, 0.0, 0.5, 0.0],
                (i / 4) as i64,
                (i % 4) * 250_000_000,
            )
        })
        .collect();
    let text = format!(
        "{{\"header\": {{\"frame_id\": \"base\"}},\n\"joint_names\": [\"joint2\", \"theta1\", \"joint3\", \"joint4\"],\n\"points\": [\n{}\n]}}\n",
        pts.join(",\n")
    );
    let s = load("ok.json", &text).unwrap();
    assert_eq!(s.t, vec![0.0, 0.25, 0.5, 0.75, 1.0]);
    // positions follow joint_names: joint2 first in the file
    assert_eq!(&s.q[4..8], &[0.0, 0.1, 0.5, 0.0]);
    assert_eq!(s.origin[2].line, 6, "the point's time_from_start line");
    // syntax error: serde_json's line and column
    let e = load("syntax.json", "{\"joint_names\": [\"joint1\",\n  ]").unwrap_err();
    let (l, _, msg) = at(&e);
    assert!(l == 2 && msg.contains("syntax.json"), "{msg}");
    // unknown joint name, at the line of joint_names
    let bad = text.replace("\"joint3\"", "\"elbow\"");
    let (l, _, msg) = at(&load("joint.json", &bad).unwrap_err());
    assert!(l == 2 && msg.contains("unknown joint 'elbow'"), "{msg}");
    // time not increasing: the line of that point's time_from_start
    let back = text.replace("\"nanosec\": 750000000", "\"nanosec\": 100000000");
    let (l, c, msg) = at(&load("time.json", &back).unwrap_err());
    assert!(
        l == 7 && c > 1 && msg.contains("does not increase"),
        "{msg}"
    );
    // a point with the wrong number of positions
    let short = text.replace("[0.2, 0, 0.5, 0]", "[0.2, 0, 0.5]");
    let (l, _, msg) = at(&load("short.json", &short).unwrap_err());
    assert!(
        l == 6 && msg.contains("points[2].positions has 3 values"),
        "{msg}"
    );
    // NaN is not JSON: a syntax error with its position
    let nan = text.replace("[0.2, 0, 0.5, 0]", "[NaN, 0, 0.5, 0]");
    let (l, _, _) = at(&load("nan.json", &nan).unwrap_err());
    assert_eq!(l, 6);
    // larger than the accepted size: refused before reading (a sparse file)
    let big = tmp("big.json", "");
    std::fs::OpenOptions::new()
        .write(true)
        .open(&big)
        .unwrap()
        .set_len(trajectory_file::MAX_JSON_BYTES + 1)
        .unwrap();
    let e = trajectory_file::load(&big, &names(), &V).unwrap_err();
    assert!(e.to_string().contains("64 MiB"), "{e}");
}

/// Knots 0, 0.1, 0.13, 0.3, ... (non-uniform).
fn knots(n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| i as f64 * 0.1 + if i % 3 == 1 { 0.03 } else { 0.0 })
        .collect()
}

fn samples_of(t: &[f64], f: &dyn Fn(f64) -> (f64, f64, f64), rates: bool) -> Samples {
    let n = 4;
    let mut s = Samples {
        file: "known".into(),
        n,
        t: t.to_vec(),
        q: vec![],
        dq: rates.then(Vec::new),
        ddq: rates.then(Vec::new),
        origin: vec![Default::default(); t.len()],
    };
    for &x in t {
        let (q, v, a) = f(x);
        for j in 0..n {
            let w = 1.0 + j as f64;
            s.q.push(w * q);
            if let (Some(dq), Some(ddq)) = (s.dq.as_mut(), s.ddq.as_mut()) {
                dq.push(w * v);
                ddq.push(w * a);
            }
        }
    }
    s
}

#[test]
fn quintic_hermite_is_exact_on_a_quintic_and_the_spline_on_a_cubic() {
    let t = knots(9);
    let quintic = |x: f64| {
        (
            x.powi(5) - 2.0 * x.powi(3) + x,
            5.0 * x.powi(4) - 6.0 * x * x + 1.0,
            20.0 * x.powi(3) - 12.0 * x,
        )
    };
    let cubic = |x: f64| {
        (
            2.0 * x.powi(3) - x * x + 0.5,
            6.0 * x * x - 2.0 * x,
            12.0 * x - 2.0,
        )
    };
    let h = FileTrajectory::new("h", samples_of(&t, &quintic, true));
    assert_eq!(h.interpolation, Interpolation::QuinticHermite);
    // the not-a-knot spline reproduces any cubic (a natural spline would not: it
    // forces q'' = 0 at the ends, here q''(0) = -2)
    let s = FileTrajectory::new("s", samples_of(&t, &cubic, false));
    assert_eq!(s.interpolation, Interpolation::NotAKnotCubic);
    for i in 0..=200 {
        let x = t[t.len() - 1] * i as f64 / 200.0;
        for (tr, f, tol) in [
            (&h, &quintic as &dyn Fn(f64) -> _, 1e-11),
            (&s, &cubic, 1e-10),
        ] {
            let (q, v, a) = tr.at(x);
            let (eq, ev, ea) = f(x);
            for j in 0..4 {
                let w = 1.0 + j as f64;
                assert!((q[j] - w * eq).abs() < tol, "{} q at {x}", tr.name());
                assert!((v[j] - w * ev).abs() < 10.0 * tol, "{} v at {x}", tr.name());
                assert!(
                    (a[j] - w * ea).abs() < 100.0 * tol,
                    "{} a at {x}",
                    tr.name()
                );
            }
        }
    }
    // outside the span: the end state at rest
    let (q, v, a) = s.at(10.0);
    assert_eq!(q[0], s.position(8, 0));
    assert!(v.iter().chain(&a).all(|x| *x == 0.0));
}

/// Largest velocity and acceleration errors of the spline of `sin(2 pi t)` sampled at
/// spacing `h` over [0, 1], everywhere including the ends.
fn spline_errors(h: f64) -> (f64, f64) {
    let w = std::f64::consts::TAU;
    let f = |x: f64| ((w * x).sin(), w * (w * x).cos(), -w * w * (w * x).sin());
    let m = (1.0 / h).round() as usize;
    let t: Vec<f64> = (0..=m).map(|i| i as f64 * h).collect();
    let tr = FileTrajectory::new("s", samples_of(&t, &f, false));
    let (mut ev, mut ea) = (0.0f64, 0.0f64);
    for i in 0..=20 * m {
        let x = i as f64 / (20 * m) as f64;
        let (_, v, a) = tr.at(x);
        let (_, fv, fa) = f(x);
        ev = ev.max((v[0] - fv).abs());
        ea = ea.max((a[0] - fa).abs());
    }
    (ev, ea)
}

/// The derivative error of the not-a-knot spline on a known curve, `sin(2 pi t)`
/// (|q''''| = (2 pi)^4): velocity O(h^3), acceleration O(h^2). Measured at h = 5 ms
/// and 2.5 ms (at 10 ms and above the not-a-knot ends still dominate and the velocity
/// order comes out 3.4-4); the orders must come out within 0.3 of 3 and 2 (measured
/// 3.00, 2.00). At 1 ms (a controller's period) the errors were 1.25e-8 rad/s on a
/// 6.28 rad/s peak and 1.30e-4 rad/s² on a 39.5 rad/s² peak (relative 2e-9 and 3.3e-6);
/// the bounds are twice those.
#[test]
fn the_spline_derivative_error_on_a_known_curve() {
    let (v1, a1) = spline_errors(0.005);
    let (v2, a2) = spline_errors(0.0025);
    let (pv, pa) = ((v1 / v2).log2(), (a1 / a2).log2());
    println!(
        "h = 5 ms: |dv| {v1:.3e}, |da| {a1:.3e}; h = 2.5 ms: {v2:.3e}, {a2:.3e}; orders {pv:.2}, {pa:.2}"
    );
    assert!((pv - 3.0).abs() < 0.3, "velocity order {pv}");
    assert!((pa - 2.0).abs() < 0.3, "acceleration order {pa}");
    let (v, a) = spline_errors(0.001);
    println!("h = 1 ms: |dv| {v:.3e} rad/s, |da| {a:.3e} rad/s^2");
    assert!(v < 2.5e-8 && a < 2.6e-4, "{v:e} {a:e}");
}

#[test]
fn written_files_read_back_exactly() {
    let p7 = Poly7::new(&[0.1, 1.2, 2.9, 0.0], &[1.0, 0.9, 3.1, 0.3], 0.7537).unwrap();
    let dt = 0.001;
    let times = write::sample_times(&p7, dt);
    assert_eq!(times.len(), 755, "754 whole periods and the exact end");
    assert_eq!(*times.last().unwrap(), 0.7537);
    let csv = tmp("p7.csv", &write::csv(&p7, dt));
    let json = tmp("p7.json", &write::json(&p7, dt, &names()));
    for path in [csv, json] {
        let s = trajectory_file::load(&path, &names(), &V).unwrap();
        assert_eq!(s.len(), times.len());
        // CSV bit for bit; JSON: times whole nanoseconds, values within 2 ulp
        // (serde_json's default float parser is not always correctly rounded)
        let json = path.extension().unwrap() == "json";
        let same = |a: f64, b: f64| {
            if json {
                (a - b).abs() <= 4.5e-16 * b.abs()
            } else {
                a.to_bits() == b.to_bits()
            }
        };
        for (i, &t) in times.iter().enumerate() {
            assert!(same(s.t[i], t), "{} t {} vs {t}", path.display(), s.t[i]);
            let (q, dq, ddq) = p7.at(t);
            for j in 0..4 {
                let k = i * 4 + j;
                let ok = same(s.q[k], q[j])
                    && same(s.dq.as_ref().unwrap()[k], dq[j])
                    && same(s.ddq.as_ref().unwrap()[k], ddq[j]);
                assert!(ok, "{}: sample {i} joint {j}", path.display());
            }
        }
        // played back (quintic Hermite of exact samples): within 1e-9 rad of the plan
        let tr = FileTrajectory::new("p7", s);
        for k in 0..=300 {
            let t = 0.7537 * k as f64 / 300.0 + 1e-4 * (k % 3) as f64;
            let (a, b) = (tr.at(t.min(0.7537)).0, p7.at(t.min(0.7537)).0);
            assert!((0..4).all(|j| (a[j] - b[j]).abs() < 1e-9), "at {t}");
        }
    }
}

#[test]
fn exceeded_limits_are_reported_with_joint_time_and_value() {
    let desc = common::palletizer();
    let lim = Limits::of(&desc, &common::loops(&desc));
    // a poly7 from a valid start, too fast for joint 1 and past joint 2's upper limit
    let j2 = &desc.joints[desc.active[1]];
    let start = [0.0, j2.upper - 0.1, 2.9, 0.0];
    let goal = [3.0, j2.upper + 0.05, 3.05, 0.0];
    let tr = Poly7::new(&start, &goal, 1.0).unwrap();
    let t: Vec<f64> = (0..=1000).map(|i| i as f64 * 1e-3).collect();
    let (mut q, mut dq) = (vec![], vec![]);
    for &x in &t {
        let (a, b, _) = tr.at(x);
        q.push(a);
        dq.push(b);
    }
    let e = exceeded(&lim, &t, &q, &dq);
    let speed = e
        .iter()
        .find(|x| x.kind == "speed" && x.joint == "joint1")
        .unwrap();
    // peak speed of poly7: 35/16 d / T at T/2
    assert!(
        (speed.value - 35.0 / 16.0 * 3.0).abs() < 1e-9 && speed.time == 0.5,
        "{speed:?}"
    );
    assert_eq!(speed.limit, desc.joints[desc.active[0]].velocity);
    let pos = e
        .iter()
        .find(|x| x.kind == "position" && x.joint == "joint2")
        .unwrap();
    assert!(
        (pos.value - goal[1]).abs() < 1e-12 && pos.time == 1.0 && pos.limit == j2.upper,
        "{pos:?}"
    );
    assert!(!e.iter().any(|x| x.joint == "joint4"), "{e:?}");
}

#[test]
fn long_runs_log_their_3d_robots_at_100_hz() {
    use palletizer_energy::experiments::torque_validation::recording::{
        DECIMATE_ABOVE, ROBOT_RATE_HZ, robot_stride,
    };
    assert_eq!((DECIMATE_ABOVE, ROBOT_RATE_HZ), (60_000, 100.0));
    assert_eq!(robot_stride(60_000, 1e-3), 1);
    assert_eq!(robot_stride(600_001, 1e-3), 10);
    assert_eq!(robot_stride(600_001, 2e-3), 5);
    assert_eq!(robot_stride(600_001, 0.05), 1);
}
