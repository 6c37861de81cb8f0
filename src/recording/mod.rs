//! Rerun recordings (`.rrd`) of a run: the robot in 3D (planned and measured motion),
//! the time series grouped per joint, markers (stack of boxes, pick point, candidate
//! points), the run's summary text and a default viewer layout (blueprint).
//!
//! This module owns everything the crate knows about Rerun: the rerun SDK is heavy, so
//! nothing else depends on it. Callers hand over plain data ([`RecordingInput`]: times in
//! seconds, active coordinates, `f64` values, RGBA bytes) and [`write_rrd`] turns it into
//! a file. Link poses are computed here from the [`Description`](crate::description::Description) with
//! [`link_poses`](crate::kinematics::link_poses).
//!
//! # Reading the files
//!
//! Files are written by the rerun 0.36.3 SDK. Open them with the Rerun viewer **0.36**
//! (`pip install rerun-sdk==0.36.3`, then `rerun file.rrd`; or
//! `cargo install rerun-cli --version 0.36.3 --locked`). Rerun promises that a viewer
//! reads files of the previous minor version, so 0.37 reads them too; later viewers
//! probably do but are not guaranteed to, and older viewers only warn and may fail.
//! See `docs/recording.md` for what an engineer sees.
//!
//! # Timelines
//!
//! | timeline | type | what |
//! |---|---|---|
//! | `sim_time` ([`SIM_TIME`]) | duration, integer ns | simulation time; [`Times::Seconds`] is rounded to the nearest ns (exact for steps that are multiples of 1 ns), [`Times::Uniform`] and [`Times::Durations`] are exact |
//! | any name of a [`Times::Sequence`] | sequence | an index where time makes no sense, e.g. `candidate` or `iteration` of a search |
//!
//! # Entity paths
//!
//! Stable: scripts read them (`<k>` is the paper's joint number 1..n, i.e. active
//! coordinate index + 1, so `joints/2` is theta2 / URDF `joint2`). The helpers in
//! [`paths`] build them.
//!
//! | path | archetype | when |
//! |---|---|---|
//! | `world` | `ViewCoordinates` (right-handed, z up) | static |
//! | `world/robot/<robot>/<link>` | `Transform3D`: world pose of the link (translation + quaternion) | one row per sample of the robot's motion |
//! | `world/robot/<robot>/<link>/visual_<i>` | `Boxes3D` / `Cylinders3D` / `Ellipsoids3D` / `Capsules3D` (URDF visual `<i>` with its origin as instance pose) or `Asset3D` (meshes, origin as a static `Transform3D`) | static |
//! | `world/tool_path/<robot>` | `LineStrips3D`: path of the robot's tool link | static |
//! | `world/boxes/<name>` | `Boxes3D` ([`BoxSet`]: stack of boxes, payload goal, ...) | static |
//! | `world/points/<name>` | `Points3D` ([`PointSet`]: pick point, candidate sphere coloured by a value, optimum) | static |
//! | `world/lines/<name>` | `LineStrips3D` ([`LineSet`]) | static |
//! | `joints/<k>/angle/<source>` | `Scalars`, rad | planned / measured angles (`plan`, `vpm`, ...) |
//! | `joints/<k>/velocity/<source>` | `Scalars`, rad/s | planned / measured link rates (`plan`, `vpm`, ...) |
//! | `joints/<k>/torque/<model>` | `Scalars`, N·m, link side | `rdm`, `rfcdm`, `vpm`, ... on one plot |
//! | `joints/<k>/torque_error/<model>` | `Scalars`, N·m | error of each model against the reference |
//! | `joints/<k>/motor_torque/<model>` | `Scalars`, N·m, motor side | |
//! | `joints/<k>/motor_torque/limit` | `Scalars` with two components (upper, lower) | [`Series::motor_torque_limit`] |
//! | `joints/<k>/power/<trajectory>` | `Scalars`, W | motor power |
//! | `energy/signed/<trajectory>` | `Scalars`, J | cumulative energy, negative power counted ([`Energy::Signed`]) |
//! | `energy/positive/<trajectory>` | `Scalars`, J | cumulative energy, positive power only ([`Energy::Positive`]) |
//! | any other [`Series::path`] | `Scalars` | e.g. `search/J_S` on the `candidate` timeline |
//! | `report` | `TextDocument` (markdown: title + the summary text verbatim) | static |
//!
//! Every series entity also has a static `SeriesLines` (legend name, colour). Colours are
//! chosen by the last path segment (the source, model or trajectory name) so `rdm` has
//! the same colour on every plot; a robot's tool path and ghost use the colour of its
//! name.
//!
//! # Layout
//!
//! The file carries a blueprint (made active when opened): on the left the 3D view
//! (`/world`) above the report; on the right one tab per quantity (link torque, torque
//! error, motor torque, angles, velocities, power & energy, then any other top-level
//! group), each with one plot per joint.
//!
//! # Files
//!
//! The recording is written through an [`AtomicFile`], at
//! [`temp_path`](crate::output::temp_path) next to the destination, and renamed when the
//! stream has been flushed, closed, its footer checked and the file synced. On any error the temporary file is removed and an existing file
//! under the final name is left untouched; an interrupted process leaves at most a
//! `.<name>.partial-<pid>` file, never a truncated `.rrd` under the final name.

//!
//! # Code
//!
//! This file holds the public entry point ([`write_rrd`]), its errors and the file
//! handling; `input` the input types (re-exported here), [`paths`] the entity paths,
//! `style` the colours, `log` the logging of the input into the stream and `blueprint`
//! the layout.

mod blueprint;
mod input;
mod log;
pub mod paths;
mod style;

pub use input::{
    BoxSet, Energy, LineSet, PointColors, PointSet, Quantity, RecordingInput, RecordingStats,
    RobotLook, RobotMotion, Series, TimedSegments, Times,
};
pub use style::{value_colors, viridis};

use crate::output::AtomicFile;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Name of the simulation-time timeline.
pub const SIM_TIME: &str = "sim_time";

/// Rerun application id of every recording of this crate (the viewer keeps blueprints per
/// application id).
pub const APPLICATION_ID: &str = "palletizer_energy";

/// Rerun SDK version that writes the files (the viewer to open them with).
pub const RERUN_VERSION: &str = "0.36.3";

/// Errors of writing a recording. Every variant names the destination file.
#[derive(Debug, Error)]
pub enum RecordingError {
    #[error("{}: invalid recording input: {what}", path.display())]
    Input { path: PathBuf, what: InputError },
    #[error("{}: {action}: {source}", path.display())]
    Io {
        path: PathBuf,
        action: &'static str,
        #[source]
        source: std::io::Error,
    },
    /// The rerun SDK failed (its message).
    #[error("{}: writing the recording failed: {message}", path.display())]
    Rerun { path: PathBuf, message: String },
    /// The written stream is shorter than a stream footer.
    #[error("{}: writing the recording failed: incomplete file ({bytes} bytes)", path.display())]
    Incomplete { path: PathBuf, bytes: u64 },
    /// The written stream does not end with a valid footer.
    #[error(
        "{}: writing the recording failed: the stream was not completed (no valid footer: {message})",
        path.display()
    )]
    NoFooter { path: PathBuf, message: String },
}

/// What is wrong with a [`RecordingInput`]: the element and its problem.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("{element}: {problem}")]
pub struct InputError {
    pub element: Element,
    pub problem: Problem,
}

/// An element of a [`RecordingInput`], by its name (a series by its path).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Element {
    Robot(String),
    /// A link of the robot description.
    Link(String),
    BoxSet(String),
    PointSet(String),
    LineSet(String),
    Series(String),
}

impl std::fmt::Display for Element {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (kind, name) = match self {
            Element::Robot(n) => ("robot", n),
            Element::Link(n) => ("link", n),
            Element::BoxSet(n) => ("box set", n),
            Element::PointSet(n) => ("point set", n),
            Element::LineSet(n) => ("line set", n),
            Element::Series(n) => ("series", n),
        };
        write!(f, "{kind} '{name}'")
    }
}

/// A problem of an [`Element`].
#[derive(Debug, Clone, PartialEq, Error)]
pub enum Problem {
    #[error("the name must be non-empty and contain no '/'")]
    BadName,
    #[error("entity path '{0}' has an empty segment")]
    EmptySegment(String),
    #[error("'world/...' and 'report' are reserved")]
    ReservedPath,
    #[error("defined twice")]
    DefinedTwice,
    #[error("{rows} coordinate rows for {times} times")]
    CoordinateRows { rows: usize, times: usize },
    #[error("sample {sample} has {given} coordinates, the robot has {active}")]
    CoordinateCount {
        sample: usize,
        given: usize,
        active: usize,
    },
    #[error("tool link '{0}' does not exist")]
    NoSuchToolLink(String),
    /// A per-item field (sizes, colours, labels, ...) is empty and has no default.
    #[error("{field}: none given")]
    NoneGiven { field: &'static str },
    #[error("{field}: {given} given for {items} items (need 0, 1 or {items})")]
    ItemCount {
        field: &'static str,
        given: usize,
        items: usize,
    },
    #[error("{values} values for {points} points")]
    ValueCount { values: usize, points: usize },
    #[error("no component names")]
    NoComponents,
    #[error("{values} values for {samples} samples of {width} component(s)")]
    SeriesValues {
        values: usize,
        samples: usize,
        width: usize,
    },
    #[error("time {index} ({seconds} s) is not finite or too large")]
    TimeNotFinite { index: usize, seconds: f64 },
    #[error("a time does not fit in i64 nanoseconds")]
    TimeTooLarge,
    #[error("'{0}' cannot be a sequence timeline (reserved name)")]
    ReservedTimeline(String),
    #[error("a sequence timeline needs a non-empty name")]
    UnnamedTimeline,
    #[error("sequence value i64::MIN is reserved")]
    ReservedSequenceValue,
}

/// Write `input` as a Rerun recording to `path` (temporary name, renamed when complete;
/// see the module documentation). Creates the parent directory.
pub fn write_rrd(path: &Path, input: &RecordingInput) -> Result<RecordingStats, RecordingError> {
    let io = |action: &'static str| {
        move |source| RecordingError::Io {
            path: path.to_path_buf(),
            action,
            source,
        }
    };
    let sdk = |e: rerun::RecordingStreamError| RecordingError::Rerun {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let file = AtomicFile::new(path).map_err(io("cannot create the directory"))?;
    let mut stats = {
        let rec = rerun::RecordingStreamBuilder::new(APPLICATION_ID)
            .recording_name(input.title.clone())
            .enabled(true)
            .with_blueprint(blueprint::blueprint(input))
            .save(file.temp_path())
            .map_err(sdk)?;
        let stats = log::log_all(&rec, input, path)?;
        rec.flush_blocking().map_err(|e| RecordingError::Rerun {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        stats
        // Dropping the last handle joins the writer thread, which writes the footer.
    };
    check_footer(file.temp_path(), path)?;
    let f =
        std::fs::File::open(file.temp_path()).map_err(io("cannot reopen the temporary file"))?;
    f.sync_all().map_err(io("cannot sync the temporary file"))?;
    stats.bytes = f
        .metadata()
        .map_err(io("cannot stat the temporary file"))?
        .len();
    drop(f);
    file.commit()
        .map_err(io("cannot rename the temporary file"))?;
    Ok(stats)
}

/// The file `tmp` (to become `path`) must end with a valid RRD stream footer: the writer
/// thread writes it only after every message was encoded and written.
fn check_footer(tmp: &Path, path: &Path) -> Result<(), RecordingError> {
    use rerun::external::re_log_encoding::{Decodable as _, StreamFooter};
    use std::io::{Read, Seek, SeekFrom};
    let io = |action: &'static str| {
        move |source| RecordingError::Io {
            path: path.to_path_buf(),
            action,
            source,
        }
    };
    let n = StreamFooter::ENCODED_SIZE_BYTES;
    let mut f = std::fs::File::open(tmp).map_err(io("cannot reopen the temporary file"))?;
    let len = f
        .metadata()
        .map_err(io("cannot stat the temporary file"))?
        .len();
    if len < n as u64 {
        return Err(RecordingError::Incomplete {
            path: path.to_path_buf(),
            bytes: len,
        });
    }
    let mut buf = vec![0u8; n];
    f.seek(SeekFrom::End(-(n as i64)))
        .and_then(|_| f.read_exact(&mut buf))
        .map_err(io("cannot read the stream footer"))?;
    StreamFooter::from_rrd_bytes(&buf)
        .map(|_| ())
        .map_err(|e| RecordingError::NoFooter {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
}
