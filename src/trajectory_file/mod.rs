//! Trajectory files: a motion from elsewhere (a controller's log, a MoveIt plan,
//! another planner's output) read, checked and resampled so that the harness can play
//! it, and the harness's own plans written in the same formats.
//!
//! # Formats (by extension)
//!
//! * `.csv`: a header, then one row per sample. Column `t` (s), and per active joint
//!   its position as `theta<k>` (paper coordinates, k = 1..n) or as the URDF joint
//!   name (rad; the shipped robot's URDF joints are the paper angles, an identity map);
//!   optionally velocities `dtheta<k>` / `d<joint>` (rad/s) and accelerations
//!   `ddtheta<k>` / `dd<joint>` (rad/s²). Lines starting with `#` and blank lines are
//!   skipped (they still count for line numbers). Read line by line (streamed).
//! * `.json`: the shape of ROS `trajectory_msgs/JointTrajectory`: `joint_names` and
//!   `points`, each with `positions`, optional `velocities` / `accelerations` (an empty
//!   list means not given) and `time_from_start` as `{sec, nanosec}`; `header` and
//!   `effort` are accepted and ignored. Read whole: at most [`MAX_JSON_BYTES`] (larger
//!   files: use CSV, which is streamed).
//!
//! # Checks (before anything runs)
//!
//! Errors name the file, line and column ([`FileError`]): a malformed line, a value
//! that is not a finite number, a missing, unknown or repeated column / joint, time not
//! strictly increasing, fewer than [`MIN_SAMPLES`] samples, velocities or
//! accelerations given for some joints only, and a *jump*: a step between two samples
//! larger than [`JUMP_FACTOR`] times the joint's URDF speed limit times their spacing,
//! which no bounded-acceleration motion near the limits can make. Exceeding a joint,
//! speed or parallelogram limit is *not* refused: [`limits`] reports it (joint, time,
//! value), so that an infeasible motion can be shown.
//!
//! # Resampling ([`resample`])
//!
//! The file is played as a continuous trajectory on `[0, t_last - t_first]` (time
//! shifted so that the first sample is at 0):
//!
//! * velocities **and** accelerations given: quintic Hermite per interval (position,
//!   velocity and acceleration continuous and equal to the file's at the samples);
//! * otherwise: a **not-a-knot** cubic spline of the positions (C2, exact for cubics;
//!   chosen over the natural spline, which forces zero acceleration at both ends where
//!   a log starting mid-motion has none). Given velocities without accelerations are
//!   then not used. Its derivative error on a known curve is measured in
//!   `tests/trajectory_file.rs`.
//!
//! # Writing ([`write`])
//!
//! A trajectory sampled at `k dt` (and its exact end), positions, velocities and
//! accelerations at every sample, as CSV and JSON, which this module reads back.

pub mod check;
pub mod csv;
pub mod json;
pub mod limits;
pub mod resample;
pub mod spline;
pub mod write;

pub use resample::FileTrajectory;

use std::path::Path;
use thiserror::Error;

/// Fewest samples a file may have (the not-a-knot spline needs 4).
pub const MIN_SAMPLES: usize = 4;
/// Most samples a file may have (about 1.9 GB of positions, velocities and
/// accelerations of 4 joints; 2.8 h at 1 kHz).
pub const MAX_SAMPLES: usize = 10_000_000;
/// Largest JSON file accepted, bytes (64 MiB, about 250k points of 4 joints with
/// velocities and accelerations). JSON is read whole; CSV is streamed.
pub const MAX_JSON_BYTES: u64 = 64 << 20;
/// A step `|q(i+1) - q(i)|` above `JUMP_FACTOR * v_max * (t(i+1) - t(i))` is a jump
/// (refused): ten times the URDF speed limit over the spacing.
pub const JUMP_FACTOR: f64 = 10.0;

/// A trajectory or measured file that cannot be used: names the file, and where it
/// can the line and column (1-based; the column counts characters of the line).
#[derive(Debug, Error, Clone, PartialEq)]
pub enum FileError {
    #[error("{file}: cannot read: {message}")]
    Read { file: String, message: String },
    #[error("{file}:{line}:{column}: {message}")]
    At {
        file: String,
        line: usize,
        column: usize,
        message: String,
    },
    #[error("{file}: {message}")]
    Whole { file: String, message: String },
}

impl FileError {
    pub(crate) fn at(file: &str, line: usize, column: usize, message: impl Into<String>) -> Self {
        FileError::At {
            file: file.to_string(),
            line,
            column,
            message: message.into(),
        }
    }
    pub(crate) fn whole(file: &str, message: impl Into<String>) -> Self {
        FileError::Whole {
            file: file.to_string(),
            message: message.into(),
        }
    }
}

/// Where a sample came from in its file: line and column of its time value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Origin {
    pub line: usize,
    pub column: usize,
}

/// A trajectory as read from a file: times as given (s), and per sample the positions
/// (rad), with velocities (rad/s) and accelerations (rad/s²) when the file has them.
/// Rows are flattened: sample `i`, joint `j` at `i * n + j`, joints in the order of
/// the robot's active joints.
#[derive(Debug, Clone, PartialEq)]
pub struct Samples {
    pub file: String,
    pub n: usize,
    pub t: Vec<f64>,
    pub q: Vec<f64>,
    pub dq: Option<Vec<f64>>,
    pub ddq: Option<Vec<f64>>,
    /// Line and column of each sample's time.
    pub origin: Vec<Origin>,
}

impl Samples {
    pub fn len(&self) -> usize {
        self.t.len()
    }
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
}

/// What a column or JSON joint name refers to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    Position,
    Velocity,
    Acceleration,
}

/// A name `theta<k>` (k = 1..n) or an active joint's URDF name => the joint index.
pub fn joint_of(name: &str, active: &[String]) -> Option<usize> {
    if let Some(j) = active.iter().position(|a| a == name) {
        return Some(j);
    }
    let k: usize = name.strip_prefix("theta")?.parse().ok()?;
    (1..=active.len()).contains(&k).then(|| k - 1)
}

/// A column name => what it is and of which joint (`d` / `dd` prefixes: rates).
pub fn column_of(name: &str, active: &[String]) -> Option<(Quantity, usize)> {
    if let Some(j) = joint_of(name, active) {
        return Some((Quantity::Position, j));
    }
    if let Some(j) = name.strip_prefix("dd").and_then(|r| joint_of(r, active)) {
        return Some((Quantity::Acceleration, j));
    }
    let j = name.strip_prefix('d').and_then(|r| joint_of(r, active))?;
    Some((Quantity::Velocity, j))
}

/// Read and check a trajectory file (format by extension), joints named by `active`
/// (the robot's active joints, in the order of the paper's coordinates), with the
/// jump check against the speed limits `v_max` (rad/s, per joint).
pub fn load(path: &Path, active: &[String], v_max: &[f64]) -> Result<Samples, FileError> {
    let file = path.display().to_string();
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    let s = match ext.as_deref() {
        Some("csv") => csv::read(path, active)?,
        Some("json") => json::read(path, active)?,
        _ => {
            return Err(FileError::whole(
                &file,
                "unknown format: the extension must be .csv or .json",
            ));
        }
    };
    check::samples(&s, v_max)?;
    Ok(s)
}
