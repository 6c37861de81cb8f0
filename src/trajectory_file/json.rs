//! JSON trajectory files in the shape of ROS `trajectory_msgs/JointTrajectory`, read
//! whole (at most [`MAX_JSON_BYTES`]); syntax and type errors carry serde_json's line
//! and column, and the checks of a point name the line and column of its
//! `time_from_start` (or `positions`) key.

use super::{FileError, MAX_JSON_BYTES, MAX_SAMPLES, Origin, Samples, joint_of};
use serde::Deserialize;
use serde::de::IgnoredAny;
use std::path::Path;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct JointTrajectory {
    #[serde(default)]
    #[allow(dead_code)]
    header: Option<IgnoredAny>,
    joint_names: Vec<String>,
    points: Vec<Point>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Point {
    positions: Vec<f64>,
    #[serde(default)]
    velocities: Vec<f64>,
    #[serde(default)]
    accelerations: Vec<f64>,
    #[serde(default)]
    #[allow(dead_code)]
    effort: Option<IgnoredAny>,
    time_from_start: Duration,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Duration {
    sec: i64,
    nanosec: u64,
}

/// Line and column (1-based, characters) of every occurrence of `"key"` in `text`.
fn occurrences(text: &str, key: &str) -> Vec<Origin> {
    let pat = format!("\"{key}\"");
    let mut out = Vec::new();
    let (mut line, mut line_start, mut scanned) = (1, 0, 0);
    for (at, _) in text.match_indices(&pat) {
        for (i, b) in text.as_bytes()[scanned..at].iter().enumerate() {
            if *b == b'\n' {
                line += 1;
                line_start = scanned + i + 1;
            }
        }
        scanned = at;
        let column = text[line_start..at].chars().count() + 1;
        out.push(Origin { line, column });
    }
    out
}

/// Read a JSON trajectory file (see the module doc of [`super`]).
pub fn read(path: &Path, active: &[String]) -> Result<Samples, FileError> {
    let file = path.display().to_string();
    let read_err = |m: String| FileError::Read {
        file: file.clone(),
        message: m,
    };
    let size = std::fs::metadata(path)
        .map_err(|e| read_err(e.to_string()))?
        .len();
    if size > MAX_JSON_BYTES {
        return Err(FileError::whole(
            &file,
            format!(
                "{size} bytes: JSON files are read whole and accepted up to {MAX_JSON_BYTES} bytes (64 MiB); write a longer trajectory as CSV, which is streamed"
            ),
        ));
    }
    let text = std::fs::read_to_string(path).map_err(|e| read_err(e.to_string()))?;
    let jt: JointTrajectory = serde_json::from_str(&text)
        .map_err(|e| FileError::at(&file, e.line(), e.column(), e.to_string()))?;
    let names_at = occurrences(&text, "joint_names")
        .first()
        .copied()
        .unwrap_or(Origin { line: 1, column: 1 });
    let n = active.len();
    let mut order = vec![usize::MAX; jt.joint_names.len()];
    let mut seen = vec![false; n];
    for (k, name) in jt.joint_names.iter().enumerate() {
        let at = |m: String| FileError::at(&file, names_at.line, names_at.column, m);
        let j = joint_of(name, active).ok_or_else(|| {
            at(format!(
                "joint_names[{k}]: unknown joint '{name}': expected one of {active:?} or theta1..theta{n}"
            ))
        })?;
        if std::mem::replace(&mut seen[j], true) {
            return Err(at(format!("joint_names[{k}]: joint '{name}' given twice")));
        }
        order[k] = j;
    }
    if let Some(j) = seen.iter().position(|s| !s) {
        return Err(FileError::at(
            &file,
            names_at.line,
            names_at.column,
            format!("joint_names: joint {} ({}) is missing", j + 1, active[j]),
        ));
    }
    points(&file, &text, jt, &order, n)
}

/// The points, checked for their lengths, in the robot's joint order.
fn points(
    file: &str,
    text: &str,
    jt: JointTrajectory,
    order: &[usize],
    n: usize,
) -> Result<Samples, FileError> {
    let m = jt.points.len();
    if m > MAX_SAMPLES {
        return Err(FileError::whole(
            file,
            format!("more than {MAX_SAMPLES} points"),
        ));
    }
    let origin = occurrences(text, "time_from_start");
    let pos_at = occurrences(text, "positions");
    if origin.len() != m || pos_at.len() != m {
        return Err(FileError::whole(
            file,
            "the keys 'time_from_start' and 'positions' must occur once per point (and not inside names)",
        ));
    }
    let has_v = jt.points.first().is_some_and(|p| !p.velocities.is_empty());
    let has_a = jt
        .points
        .first()
        .is_some_and(|p| !p.accelerations.is_empty());
    let mut out = Samples {
        file: file.to_string(),
        n,
        t: Vec::with_capacity(m),
        q: vec![0.0; m * n],
        dq: has_v.then(|| vec![0.0; m * n]),
        ddq: has_a.then(|| vec![0.0; m * n]),
        origin,
    };
    for (i, p) in jt.points.iter().enumerate() {
        let at = |m: String| FileError::at(file, pos_at[i].line, pos_at[i].column, m);
        let lists: [(&str, &Vec<f64>, bool); 3] = [
            ("positions", &p.positions, true),
            ("velocities", &p.velocities, has_v),
            ("accelerations", &p.accelerations, has_a),
        ];
        for (what, v, wanted) in lists {
            let expected = if wanted { order.len() } else { 0 };
            if v.len() != expected {
                return Err(at(format!(
                    "points[{i}].{what} has {} values, expected {expected} ({})",
                    v.len(),
                    if wanted {
                        "one per joint name"
                    } else {
                        "as the first point: none"
                    }
                )));
            }
        }
        for (k, &j) in order.iter().enumerate() {
            out.q[i * n + j] = p.positions[k];
            if let Some(dq) = out.dq.as_mut() {
                dq[i * n + j] = p.velocities[k];
            }
            if let Some(ddq) = out.ddq.as_mut() {
                ddq[i * n + j] = p.accelerations[k];
            }
        }
        let d = &p.time_from_start;
        if d.nanosec >= 1_000_000_000 {
            let o = out.origin[i];
            return Err(FileError::at(
                file,
                o.line,
                o.column,
                format!(
                    "points[{i}].time_from_start.nanosec = {} must be below 1e9",
                    d.nanosec
                ),
            ));
        }
        // whole nanoseconds, divided once: the double nearest to the given time
        out.t.push((d.sec as f64 * 1e9 + d.nanosec as f64) / 1e9);
    }
    Ok(out)
}
