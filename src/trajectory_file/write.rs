//! Writing a trajectory as a file [`super`] reads back: samples at `k dt` and at the
//! exact end, with positions, velocities and accelerations at every sample. CSV values
//! are written in Rust's shortest round-trip form (read back bit for bit); JSON times
//! are whole nanoseconds (`{sec, nanosec}`, as ROS has them), exact when `dt` is.

use crate::trajectory::Trajectory;
use std::fmt::Write;

/// The sample times of `tr` at period `dt`: `k dt` (`k = 0, 1, ...`) up to the end,
/// and the end itself when it is not on the grid (within 1e-9 of a period).
pub fn sample_times(tr: &dyn Trajectory, dt: f64) -> Vec<f64> {
    let d = tr.duration();
    let k_end = (d / dt + 1e-9).floor() as usize;
    let mut t: Vec<f64> = (0..=k_end).map(|k| k as f64 * dt).collect();
    if d - k_end as f64 * dt > 1e-9 * dt {
        t.push(d);
    }
    t
}

/// The trajectory sampled at `times`: per sample (q, dq, ddq).
fn samples(tr: &dyn Trajectory, times: &[f64]) -> Vec<(Vec<f64>, Vec<f64>, Vec<f64>)> {
    times.iter().map(|&t| tr.at(t)).collect()
}

fn list(out: &mut String, v: &[f64]) {
    for (i, x) in v.iter().enumerate() {
        if i > 0 {
            out.push(',');
        }
        let _ = write!(out, "{x}");
    }
}

/// CSV: `t, theta1..n, dtheta1..n, ddtheta1..n` (paper coordinates, SI units).
pub fn csv(tr: &dyn Trajectory, dt: f64) -> String {
    let n = tr.n();
    let times = sample_times(tr, dt);
    let mut out = String::with_capacity(times.len() * (1 + 3 * n) * 20);
    out.push('t');
    for pre in ["theta", "dtheta", "ddtheta"] {
        for k in 1..=n {
            let _ = write!(out, ",{pre}{k}");
        }
    }
    out.push('\n');
    for (t, (q, dq, ddq)) in times.iter().zip(samples(tr, &times)) {
        let _ = write!(out, "{t}");
        for v in [&q, &dq, &ddq] {
            out.push(',');
            list(&mut out, v);
        }
        out.push('\n');
    }
    out
}

/// JSON in the shape of ROS `trajectory_msgs/JointTrajectory`, joints named `names`
/// (the URDF's active joints), one point per line.
pub fn json(tr: &dyn Trajectory, dt: f64, names: &[String]) -> String {
    let times = sample_times(tr, dt);
    let mut out = String::with_capacity(times.len() * (3 * tr.n()) * 22);
    let quoted: Vec<String> = names
        .iter()
        .map(|s| serde_json::to_string(s).unwrap_or_else(|_| "\"?\"".into()))
        .collect();
    let _ = write!(
        out,
        "{{\"joint_names\":[{}],\"points\":[\n",
        quoted.join(",")
    );
    for (i, (t, (q, dq, ddq))) in times.iter().zip(samples(tr, &times)).enumerate() {
        let ns = (t * 1e9).round() as i64;
        out.push_str(if i == 0 { " " } else { ",\n " });
        out.push_str("{\"positions\":[");
        list(&mut out, &q);
        out.push_str("],\"velocities\":[");
        list(&mut out, &dq);
        out.push_str("],\"accelerations\":[");
        list(&mut out, &ddq);
        let _ = write!(
            out,
            "],\"time_from_start\":{{\"sec\":{},\"nanosec\":{}}}}}",
            ns.div_euclid(1_000_000_000),
            ns.rem_euclid(1_000_000_000)
        );
    }
    out.push_str("\n]}\n");
    out
}
