//! Rerun recordings (`.rrd`) of a run: the robot in 3D (planned and measured motion),
//! the time series grouped per joint, markers (stack of boxes, pick point, candidate
//! points), the run's summary text and a default viewer layout (blueprint).
//!
//! This module owns everything the crate knows about Rerun: the rerun SDK is heavy, so
//! nothing else depends on it. Callers hand over plain data ([`RecordingInput`]: times in
//! seconds, active coordinates, `f64` values, RGBA bytes) and [`write_rrd`] turns it into
//! a file. Link poses are computed here from the [`Description`] with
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
//! | `joints/<k>/velocity/<source>` | `Scalars`, rad/s | |
//! | `joints/<k>/torque/<model>` | `Scalars`, N·m, link side | `rdm`, `rfcdm`, `vpm`, ... on one plot |
//! | `joints/<k>/torque_error/<model>` | `Scalars`, N·m | error of each model against the reference |
//! | `joints/<k>/motor_torque/<model>` | `Scalars`, N·m, motor side | |
//! | `joints/<k>/motor_torque/limit` | `Scalars` with two components (upper, lower) | [`Series::motor_torque_limit`] |
//! | `joints/<k>/power/<trajectory>` | `Scalars`, W | motor power |
//! | `energy/<trajectory>` | `Scalars`, J | cumulative energy |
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
//! The recording is written to [`temp_path`](crate::output::temp_path) next to the
//! destination and renamed when the stream has been flushed, closed, its footer checked
//! and the file synced. On any error the temporary file is removed and an existing file
//! under the final name is left untouched; an interrupted process leaves at most a
//! `.<name>.partial-<pid>` file, never a truncated `.rrd` under the final name.

use crate::description::{Description, Geometry, Shape};
use crate::kinematics::link_poses;
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use rerun::blueprint::{
    Blueprint, BlueprintPanel, ContainerLike, Horizontal, SelectionPanel, Spatial3DView, Tabs,
    TextDocumentView, TimePanel, TimeSeriesView, Vertical,
};
use rerun::log::TimeColumn;
use rerun::{EntityPath, EntityPathPart, RecordingStream};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;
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
    Input { path: PathBuf, what: String },
    #[error("{}: {action}: {source}", path.display())]
    Io {
        path: PathBuf,
        action: &'static str,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: writing the recording failed: {message}", path.display())]
    Rerun { path: PathBuf, message: String },
}

/// Sample times of a robot motion or a series.
#[derive(Debug, Clone, PartialEq)]
pub enum Times {
    /// Simulation time, s, on `sim_time`; rounded to the nearest ns.
    Seconds(Vec<f64>),
    /// Simulation time as exact durations, on `sim_time`.
    Durations(Vec<Duration>),
    /// `len` samples at `start + i * step`, on `sim_time` (exact).
    Uniform {
        start: Duration,
        step: Duration,
        len: usize,
    },
    /// Integer index on the sequence timeline `timeline` (not `sim_time`).
    Sequence { timeline: String, values: Vec<i64> },
}

impl Times {
    /// `len` samples every `step` seconds from 0 (exact: `step` is rounded to ns once).
    pub fn every(step_s: f64, len: usize) -> Self {
        Times::Uniform {
            start: Duration::ZERO,
            step: Duration::from_nanos((step_s.max(0.0) * 1e9).round() as u64),
            len,
        }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        match self {
            Times::Seconds(v) => v.len(),
            Times::Durations(v) => v.len(),
            Times::Uniform { len, .. } => *len,
            Times::Sequence { values, .. } => values.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The rerun time column (validated).
    fn column(&self) -> Result<TimeColumn, String> {
        let too_big = || "a time does not fit in i64 nanoseconds".to_string();
        Ok(match self {
            Times::Seconds(v) => {
                let mut ns = Vec::with_capacity(v.len());
                for (i, &t) in v.iter().enumerate() {
                    let x = (t * 1e9).round();
                    if !x.is_finite() || x.abs() >= 9.0e18 {
                        return Err(format!("time {i} ({t} s) is not finite or too large"));
                    }
                    ns.push(x as i64);
                }
                TimeColumn::new_duration_nanos(SIM_TIME, ns)
            }
            Times::Durations(v) => {
                let ns: Result<Vec<i64>, _> =
                    v.iter().map(|d| i64::try_from(d.as_nanos())).collect();
                TimeColumn::new_duration_nanos(SIM_TIME, ns.map_err(|_| too_big())?)
            }
            Times::Uniform { start, step, len } => {
                let start = i64::try_from(start.as_nanos()).map_err(|_| too_big())?;
                let step = i64::try_from(step.as_nanos()).map_err(|_| too_big())?;
                (*len as i64)
                    .checked_mul(step)
                    .and_then(|x| x.checked_add(start))
                    .ok_or_else(too_big)?;
                TimeColumn::new_duration_nanos(SIM_TIME, (0..*len as i64).map(|i| start + i * step))
            }
            Times::Sequence { timeline, values } => {
                if [SIM_TIME, "log_time", "log_tick"].contains(&timeline.as_str()) {
                    return Err(format!(
                        "'{timeline}' cannot be a sequence timeline (reserved name)"
                    ));
                }
                let name = rerun::TimelineName::try_new(timeline)
                    .map_err(|_| "a sequence timeline needs a non-empty name".to_string())?;
                if values.contains(&i64::MIN) {
                    return Err("sequence value i64::MIN is reserved".into());
                }
                TimeColumn::new_sequence(name, values.iter().copied())
            }
        })
    }
}

/// How a robot is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RobotLook {
    /// The URDF materials, solid.
    Urdf,
    /// Wireframe edges in the colour of the robot's name (the colour its series get), so
    /// it shows through and beside a solid robot on the same path.
    Ghost,
    /// Every visual in one colour, solid; an alpha below 255 makes it translucent.
    Tinted([u8; 4]),
    /// Every visual in one colour, as wireframe edges.
    Wireframe([u8; 4]),
}

/// One robot moving through a sampled motion (e.g. the plan, or the virtual prototype's
/// measured motion).
#[derive(Debug, Clone, PartialEq)]
pub struct RobotMotion {
    /// Entity name: `world/robot/<name>/...` (no `/`).
    pub name: String,
    pub times: Times,
    /// Active coordinates (paper angles, rad) per sample; each of `desc.n_active()` values.
    pub theta: Vec<Vec<f64>>,
    pub look: RobotLook,
    /// Link whose path is drawn as `world/tool_path/<name>` (e.g. `tcp`), if any.
    pub tool_link: Option<String>,
}

impl RobotMotion {
    /// A robot in its URDF colours, no tool path.
    pub fn new(name: impl Into<String>, times: Times, theta: Vec<Vec<f64>>) -> Self {
        RobotMotion {
            name: name.into(),
            times,
            theta,
            look: RobotLook::Urdf,
            tool_link: None,
        }
    }

    /// Draw it as [`RobotLook::Ghost`].
    pub fn ghost(mut self) -> Self {
        self.look = RobotLook::Ghost;
        self
    }

    pub fn with_look(mut self, look: RobotLook) -> Self {
        self.look = look;
        self
    }

    /// Draw the path of `link` (e.g. `"tcp"`).
    pub fn with_tool_path(mut self, link: impl Into<String>) -> Self {
        self.tool_link = Some(link.into());
        self
    }
}

/// Quantities of the per-joint series (`joints/<k>/<segment>/<source>`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Quantity {
    /// Link-side torque, N·m.
    Torque,
    /// Torque error of a model against the reference, N·m.
    TorqueError,
    /// Motor-side torque, N·m.
    MotorTorque,
    /// Joint angle (active coordinate), rad.
    Angle,
    /// Joint velocity, rad/s.
    Velocity,
    /// Motor power, W.
    Power,
}

impl Quantity {
    pub const ALL: [Quantity; 6] = [
        Quantity::Torque,
        Quantity::TorqueError,
        Quantity::MotorTorque,
        Quantity::Angle,
        Quantity::Velocity,
        Quantity::Power,
    ];

    /// Path segment.
    pub fn segment(self) -> &'static str {
        match self {
            Quantity::Torque => "torque",
            Quantity::TorqueError => "torque_error",
            Quantity::MotorTorque => "motor_torque",
            Quantity::Angle => "angle",
            Quantity::Velocity => "velocity",
            Quantity::Power => "power",
        }
    }

    /// SI unit.
    pub fn unit(self) -> &'static str {
        match self {
            Quantity::Torque | Quantity::TorqueError | Quantity::MotorTorque => "N·m",
            Quantity::Angle => "rad",
            Quantity::Velocity => "rad/s",
            Quantity::Power => "W",
        }
    }

    /// Human title (plot and tab names).
    pub fn title(self) -> &'static str {
        match self {
            Quantity::Torque => "link torque",
            Quantity::TorqueError => "torque error",
            Quantity::MotorTorque => "motor torque",
            Quantity::Angle => "angle",
            Quantity::Velocity => "velocity",
            Quantity::Power => "motor power",
        }
    }

    fn from_segment(s: &str) -> Option<Quantity> {
        Quantity::ALL.into_iter().find(|q| q.segment() == s)
    }
}

/// Entity paths (see the module documentation). Names are single path segments.
pub mod paths {
    use super::Quantity;

    pub const WORLD: &str = "world";
    pub const REPORT: &str = "report";
    pub const ENERGY: &str = "energy";
    pub const JOINTS: &str = "joints";

    /// `world/robot/<robot>`
    pub fn robot(robot: &str) -> String {
        format!("world/robot/{robot}")
    }
    /// `world/robot/<robot>/<link>`: the link's world pose over time.
    pub fn link(robot: &str, link: &str) -> String {
        format!("world/robot/{robot}/{link}")
    }
    /// `world/robot/<robot>/<link>/visual_<i>`: URDF visual `i` of the link (static).
    pub fn visual(robot: &str, link: &str, i: usize) -> String {
        format!("world/robot/{robot}/{link}/visual_{i}")
    }
    /// `world/tool_path/<robot>`
    pub fn tool_path(robot: &str) -> String {
        format!("world/tool_path/{robot}")
    }
    /// `world/boxes/<name>`
    pub fn boxes(name: &str) -> String {
        format!("world/boxes/{name}")
    }
    /// `world/points/<name>`
    pub fn points(name: &str) -> String {
        format!("world/points/{name}")
    }
    /// `world/lines/<name>`
    pub fn lines(name: &str) -> String {
        format!("world/lines/{name}")
    }
    /// `joints/<active + 1>/<quantity>/<source>`
    pub fn joint(active: usize, quantity: Quantity, source: &str) -> String {
        format!("joints/{}/{}/{source}", active + 1, quantity.segment())
    }
    /// `energy/<trajectory>`
    pub fn energy(trajectory: &str) -> String {
        format!("energy/{trajectory}")
    }
}

/// A time series (one or more components per sample) on one entity.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// `/`-separated entity path, e.g. `joints/2/torque/rdm` (see [`paths`]).
    pub path: String,
    /// Legend name of each component (their number is the width of a sample).
    pub names: Vec<String>,
    /// Unit, shown in the plot title (e.g. `N·m`).
    pub unit: String,
    /// Colour of each component; empty: chosen from the last path segment.
    pub colors: Vec<[u8; 4]>,
    pub times: Times,
    /// Row-major: sample `i`, component `c` at `values[i * names.len() + c]`.
    pub values: Vec<f64>,
}

impl Series {
    /// A single-component series; its legend name is the last path segment.
    pub fn new(
        path: impl Into<String>,
        unit: impl Into<String>,
        times: Times,
        values: Vec<f64>,
    ) -> Self {
        let path = path.into();
        let name = path.rsplit('/').next().unwrap_or_default().to_string();
        Series {
            path,
            names: vec![name],
            unit: unit.into(),
            colors: Vec::new(),
            times,
            values,
        }
    }

    /// `joints/<active + 1>/<quantity>/<source>` in the quantity's SI unit.
    pub fn joint(
        active: usize,
        quantity: Quantity,
        source: &str,
        times: Times,
        values: Vec<f64>,
    ) -> Self {
        Self::new(
            paths::joint(active, quantity, source),
            quantity.unit(),
            times,
            values,
        )
    }

    /// `joints/<active + 1>/motor_torque/limit`: the constant band `[lower, upper]` N·m
    /// from `t0` to `t1` s (two samples, components `upper`, `lower`).
    pub fn motor_torque_limit(active: usize, t0: f64, t1: f64, lower: f64, upper: f64) -> Self {
        Series {
            path: paths::joint(active, Quantity::MotorTorque, "limit"),
            names: vec!["limit upper".into(), "limit lower".into()],
            unit: Quantity::MotorTorque.unit().into(),
            colors: vec![LIMIT_COLOR, LIMIT_COLOR],
            times: Times::Seconds(vec![t0, t1]),
            values: vec![upper, lower, upper, lower],
        }
    }

    /// `energy/<trajectory>`, cumulative energy in J.
    pub fn energy(trajectory: &str, times: Times, values: Vec<f64>) -> Self {
        Self::new(paths::energy(trajectory), "J", times, values)
    }

    pub fn with_name(mut self, name: impl Into<String>) -> Self {
        self.names = vec![name.into()];
        self
    }

    pub fn with_unit(mut self, unit: impl Into<String>) -> Self {
        self.unit = unit.into();
        self
    }

    pub fn with_color(mut self, rgba: [u8; 4]) -> Self {
        self.colors = vec![rgba; self.names.len()];
        self
    }
}

/// Boxes drawn at `world/boxes/<name>` (e.g. the stack on the pallet).
#[derive(Debug, Clone, PartialEq)]
pub struct BoxSet {
    pub name: String,
    /// World centres, m.
    pub centers: Vec<[f64; 3]>,
    /// Full edge lengths, m (one per box, or one for all).
    pub sizes: Vec<[f64; 3]>,
    /// Rotation about the world z axis, rad (empty, one for all, or one per box).
    pub yaw: Vec<f64>,
    /// Colours (empty: grey, one for all, or one per box).
    pub colors: Vec<[u8; 4]>,
    /// Labels (empty or one per box).
    pub labels: Vec<String>,
    pub wireframe: bool,
}

impl BoxSet {
    pub fn new(
        name: impl Into<String>,
        centers: Vec<[f64; 3]>,
        size: [f64; 3],
        color: [u8; 4],
    ) -> Self {
        BoxSet {
            name: name.into(),
            centers,
            sizes: vec![size],
            yaw: Vec::new(),
            colors: vec![color],
            labels: Vec::new(),
            wireframe: false,
        }
    }
}

/// How the points of a [`PointSet`] are coloured.
#[derive(Debug, Clone, PartialEq)]
pub enum PointColors {
    Uniform([u8; 4]),
    PerPoint(Vec<[u8; 4]>),
    /// A value per point mapped to the viridis colour map, lowest value dark purple,
    /// highest yellow; `None` or a non-finite value (infeasible) is grey. Unless the set
    /// has labels, each point's label is its value (or `infeasible`), shown on hover.
    Value(Vec<Option<f64>>),
}

/// Points drawn at `world/points/<name>` (pick point, candidate sphere, optimum).
#[derive(Debug, Clone, PartialEq)]
pub struct PointSet {
    pub name: String,
    /// World positions, m.
    pub positions: Vec<[f64; 3]>,
    pub colors: PointColors,
    /// Radius, m.
    pub radius: f64,
    /// Labels (empty or one per point).
    pub labels: Vec<String>,
}

impl PointSet {
    pub fn new(
        name: impl Into<String>,
        positions: Vec<[f64; 3]>,
        colors: PointColors,
        radius: f64,
    ) -> Self {
        PointSet {
            name: name.into(),
            positions,
            colors,
            radius,
            labels: Vec::new(),
        }
    }
}

/// Polylines drawn at `world/lines/<name>`.
#[derive(Debug, Clone, PartialEq)]
pub struct LineSet {
    pub name: String,
    pub strips: Vec<Vec<[f64; 3]>>,
    pub color: [u8; 4],
    /// Line radius, m.
    pub radius: f64,
}

/// Everything a recording holds, as plain data.
#[derive(Debug, Clone)]
pub struct RecordingInput<'a> {
    /// Robot whose links the [`RobotMotion`]s move.
    pub desc: &'a Description,
    /// Recording name and report heading (e.g. the scenario name).
    pub title: String,
    /// The run's summary table, as the CLI prints it (shown verbatim, monospace).
    pub summary: String,
    pub robots: Vec<RobotMotion>,
    pub series: Vec<Series>,
    pub boxes: Vec<BoxSet>,
    pub points: Vec<PointSet>,
    pub lines: Vec<LineSet>,
}

impl<'a> RecordingInput<'a> {
    pub fn new(desc: &'a Description, title: impl Into<String>) -> Self {
        RecordingInput {
            desc,
            title: title.into(),
            summary: String::new(),
            robots: Vec::new(),
            series: Vec::new(),
            boxes: Vec::new(),
            points: Vec::new(),
            lines: Vec::new(),
        }
    }
}

/// What [`write_rrd`] wrote.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RecordingStats {
    /// Size of the file, bytes.
    pub bytes: u64,
    /// Temporal rows written (samples x entities).
    pub rows: usize,
    /// What could not be drawn (mesh files not found, samples with non-finite
    /// coordinates); also listed in the report.
    pub not_drawn: Vec<String>,
}

const LIMIT_COLOR: [u8; 4] = [200, 30, 30, 255];
const GREY: [u8; 4] = [150, 150, 150, 255];
const DEFAULT_VISUAL: [u8; 4] = [180, 180, 185, 255];

/// Tableau-10 palette; `limit` is always red.
const PALETTE: [[u8; 4]; 10] = [
    [31, 119, 180, 255],
    [255, 127, 14, 255],
    [44, 160, 44, 255],
    [148, 103, 189, 255],
    [140, 86, 75, 255],
    [227, 119, 194, 255],
    [127, 127, 127, 255],
    [188, 189, 34, 255],
    [23, 190, 207, 255],
    [214, 39, 40, 255],
];

/// Fixed colours of the names the harness uses, so they look the same in every file.
fn known_color(name: &str) -> Option<[u8; 4]> {
    Some(match name {
        "plan" | "planned" | "rdm" | "reference" => PALETTE[0],
        "rfcdm" => PALETTE[1],
        "vpm" | "measured" => PALETTE[2],
        "paper" => PALETTE[3],
        "limit" => LIMIT_COLOR,
        _ => return None,
    })
}

/// Colour of a source name: fixed for known names, otherwise the next palette colour
/// in order of first appearance (`seen` keeps the assignment).
fn palette_color(name: &str, seen: &mut BTreeMap<String, [u8; 4]>) -> [u8; 4] {
    if let Some(c) = known_color(name) {
        return c;
    }
    if let Some(c) = seen.get(name) {
        return *c;
    }
    const UNKNOWN: [usize; 7] = [8, 5, 7, 3, 9, 6, 4];
    let c = PALETTE[UNKNOWN[seen.len() % UNKNOWN.len()]];
    seen.insert(name.to_string(), c);
    c
}

/// Viridis colour map at `u` in [0, 1].
pub fn viridis(u: f64) -> [u8; 4] {
    const STOPS: [[f64; 3]; 5] = [
        [68.0, 1.0, 84.0],
        [59.0, 82.0, 139.0],
        [33.0, 145.0, 140.0],
        [94.0, 201.0, 98.0],
        [253.0, 231.0, 37.0],
    ];
    let u = if u.is_finite() {
        u.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = u * (STOPS.len() - 1) as f64;
    let i = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - i as f64;
    let c = |k: usize| (STOPS[i][k] + f * (STOPS[i + 1][k] - STOPS[i][k])).round() as u8;
    [c(0), c(1), c(2), 255]
}

/// Colours of values (see [`PointColors::Value`]).
pub fn value_colors(values: &[Option<f64>]) -> Vec<[u8; 4]> {
    let finite = || values.iter().flatten().copied().filter(|v| v.is_finite());
    let lo = finite().fold(f64::INFINITY, f64::min);
    let hi = finite().fold(f64::NEG_INFINITY, f64::max);
    values
        .iter()
        .map(|v| match v {
            Some(v) if v.is_finite() => {
                let u = if hi > lo { (v - lo) / (hi - lo) } else { 0.5 };
                viridis(u)
            }
            _ => GREY,
        })
        .collect()
}

/// An entity path from `/`-separated segments, taken literally (no escaping).
fn entity(path: &str) -> Result<EntityPath, String> {
    let parts: Vec<&str> = path.split('/').collect();
    if path.is_empty() || parts.iter().any(|p| p.is_empty()) {
        return Err(format!("entity path '{path}' has an empty segment"));
    }
    Ok(EntityPath::new(
        parts.into_iter().map(EntityPathPart::new).collect(),
    ))
}

fn check_name(what: &str, name: &str) -> Result<(), String> {
    if name.is_empty() || name.contains('/') {
        return Err(format!(
            "{what} name '{name}' must be non-empty and contain no '/'"
        ));
    }
    Ok(())
}

fn f32x3(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn quat(q: &UnitQuaternion<f64>) -> rerun::Quaternion {
    let c = q.coords; // (i, j, k, w)
    rerun::Quaternion::from_xyzw([c.x as f32, c.y as f32, c.z as f32, c.w as f32])
}

fn rgba_u8(c: [f64; 4]) -> [u8; 4] {
    c.map(|x| (x.clamp(0.0, 1.0) * 255.0).round() as u8)
}

/// One of `v` per item: empty -> `default`, one -> repeated, `n` -> as is.
fn per_item<T: Clone>(what: &str, v: &[T], n: usize, default: Option<T>) -> Result<Vec<T>, String> {
    match v.len() {
        0 => default
            .map(|d| vec![d; n])
            .ok_or_else(|| format!("{what}: none given")),
        1 => Ok(vec![v[0].clone(); n]),
        m if m == n => Ok(v.to_vec()),
        m => Err(format!(
            "{what}: {m} given for {n} items (need 0, 1 or {n})"
        )),
    }
}

type RrResult<T> = Result<T, Fail>;

/// Internal error before the path is attached.
enum Fail {
    Input(String),
    Rerun(String),
}

impl From<rerun::RecordingStreamError> for Fail {
    fn from(e: rerun::RecordingStreamError) -> Self {
        Fail::Rerun(e.to_string())
    }
}

impl From<rerun::SerializationError> for Fail {
    fn from(e: rerun::SerializationError) -> Self {
        Fail::Rerun(e.to_string())
    }
}

fn bad<T>(r: Result<T, String>) -> RrResult<T> {
    r.map_err(Fail::Input)
}

/// Removes the temporary file unless disarmed (also on panic).
struct TempGuard<'p> {
    path: &'p Path,
    armed: bool,
}

impl Drop for TempGuard<'_> {
    fn drop(&mut self) {
        if self.armed {
            let _ = std::fs::remove_file(self.path);
        }
    }
}

/// Write `input` as a Rerun recording to `path` (temporary name, renamed when complete;
/// see the module documentation). Creates the parent directory.
pub fn write_rrd(path: &Path, input: &RecordingInput) -> Result<RecordingStats, RecordingError> {
    if let Some(dir) = path.parent()
        && !dir.as_os_str().is_empty()
    {
        std::fs::create_dir_all(dir).map_err(|source| RecordingError::Io {
            path: path.to_path_buf(),
            action: "cannot create the directory",
            source,
        })?;
    }
    let tmp = crate::output::temp_path(path);
    let mut guard = TempGuard {
        path: &tmp,
        armed: true,
    };
    let fail = |f: Fail| match f {
        Fail::Input(what) => RecordingError::Input {
            path: path.to_path_buf(),
            what,
        },
        Fail::Rerun(message) => RecordingError::Rerun {
            path: path.to_path_buf(),
            message,
        },
    };
    let io = |action: &'static str| {
        move |source| RecordingError::Io {
            path: path.to_path_buf(),
            action,
            source,
        }
    };

    let mut stats = RecordingStats::default();
    {
        let rec = rerun::RecordingStreamBuilder::new(APPLICATION_ID)
            .recording_name(input.title.clone())
            .enabled(true)
            .with_blueprint(blueprint(input))
            .save(&tmp)
            .map_err(|e| fail(Fail::Rerun(e.to_string())))?;
        log_all(&rec, input, &mut stats).map_err(fail)?;
        rec.flush_blocking()
            .map_err(|e| fail(Fail::Rerun(e.to_string())))?;
        // Dropping the last handle joins the writer thread, which writes the footer.
    }
    check_footer(&tmp).map_err(|message| fail(Fail::Rerun(message)))?;
    let f = std::fs::File::open(&tmp).map_err(io("cannot reopen the temporary file"))?;
    f.sync_all().map_err(io("cannot sync the temporary file"))?;
    stats.bytes = f
        .metadata()
        .map_err(io("cannot stat the temporary file"))?
        .len();
    drop(f);
    std::fs::rename(&tmp, path).map_err(io("cannot rename the temporary file"))?;
    guard.armed = false;
    Ok(stats)
}

/// `time` restricted to the rows where `keep` is true.
fn filter_time(time: &TimeColumn, keep: &[bool]) -> TimeColumn {
    let kept = time
        .times_raw()
        .iter()
        .zip(keep)
        .filter(|(_, k)| **k)
        .map(|(t, _)| *t);
    if time.timeline().typ() == rerun::time::TimeType::Sequence {
        TimeColumn::new_sequence(*time.timeline().name(), kept)
    } else {
        TimeColumn::new_duration_nanos(*time.timeline().name(), kept)
    }
}

/// The file must end with a valid RRD stream footer: the writer thread writes it only
/// after every message was encoded and written.
fn check_footer(tmp: &Path) -> Result<(), String> {
    use rerun::external::re_log_encoding::{Decodable as _, StreamFooter};
    use std::io::{Read, Seek, SeekFrom};
    let n = StreamFooter::ENCODED_SIZE_BYTES;
    let mut f = std::fs::File::open(tmp).map_err(|e| format!("cannot reopen: {e}"))?;
    let len = f.metadata().map_err(|e| e.to_string())?.len();
    if len < n as u64 {
        return Err(format!("incomplete file ({len} bytes)"));
    }
    let mut buf = vec![0u8; n];
    f.seek(SeekFrom::End(-(n as i64)))
        .and_then(|_| f.read_exact(&mut buf))
        .map_err(|e| e.to_string())?;
    StreamFooter::from_rrd_bytes(&buf)
        .map(|_| ())
        .map_err(|e| format!("the stream was not completed (no valid footer: {e})"))
}

fn log_all(
    rec: &RecordingStream,
    input: &RecordingInput,
    stats: &mut RecordingStats,
) -> RrResult<()> {
    let desc = input.desc;
    rec.log_static(paths::WORLD, &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())?;

    let mut report = format!("# {}\n\n", input.title);
    if !input.summary.is_empty() {
        report.push_str("```text\n");
        report.push_str(input.summary.trim_end());
        report.push_str("\n```\n");
    }
    let mut seen = BTreeMap::new();

    // Robots: static geometry, then one transform column per link.
    let mut robot_names = std::collections::BTreeSet::new();
    for robot in &input.robots {
        let what = |m: String| format!("robot '{}': {m}", robot.name);
        bad(check_name("robot", &robot.name))?;
        if !robot_names.insert(robot.name.as_str()) {
            return Err(Fail::Input(what("defined twice".into())));
        }
        let n = robot.times.len();
        if robot.theta.len() != n {
            return Err(Fail::Input(what(format!(
                "{} coordinate rows for {n} times",
                robot.theta.len()
            ))));
        }
        let na = desc.n_active();
        if let Some((i, row)) = robot.theta.iter().enumerate().find(|(_, r)| r.len() != na) {
            return Err(Fail::Input(what(format!(
                "sample {i} has {} coordinates, the robot has {na}",
                row.len()
            ))));
        }
        // Samples with a non-finite coordinate (a diverged simulation) are not drawn: the
        // robot stays at its last finite pose.
        let finite: Vec<bool> = robot
            .theta
            .iter()
            .map(|r| r.iter().all(|x| x.is_finite()))
            .collect();
        let n_bad = finite.iter().filter(|f| !**f).count();
        if n_bad > 0 {
            stats.not_drawn.push(format!(
                "robot '{}': {n_bad} of {n} samples with non-finite coordinates",
                robot.name
            ));
        }
        let mut time = bad(robot.times.column().map_err(what))?;
        if n_bad > 0 {
            time = filter_time(&time, &finite);
        }
        let n = n - n_bad;
        let color = palette_color(&robot.name, &mut seen);
        let look = match robot.look {
            RobotLook::Ghost => RobotLook::Wireframe(color),
            other => other,
        };
        for link in &desc.links {
            bad(check_name("link", &link.name))?;
            for (vi, shape) in link.visuals.iter().enumerate() {
                let p = bad(entity(&paths::visual(&robot.name, &link.name, vi)))?;
                if let Err(reason) = log_visual(rec, &p, shape, look, desc)? {
                    stats
                        .not_drawn
                        .push(format!("{}/visual_{vi}: {reason}", link.name));
                }
            }
        }
        let tool = match &robot.tool_link {
            Some(name) => Some(
                desc.link_index(name)
                    .map_err(|_| Fail::Input(what(format!("tool link '{name}' does not exist"))))?,
            ),
            None => None,
        };
        // poses[link][sample]
        let nl = desc.links.len();
        let mut trans: Vec<Vec<[f32; 3]>> = vec![Vec::with_capacity(n); nl];
        let mut rots: Vec<Vec<rerun::Quaternion>> = vec![Vec::with_capacity(n); nl];
        let mut tool_pts = Vec::new();
        for th in robot
            .theta
            .iter()
            .filter(|r| r.iter().all(|x| x.is_finite()))
        {
            let poses: Vec<Isometry3<f64>> = link_poses(desc, th);
            for (l, p) in poses.iter().enumerate() {
                trans[l].push(f32x3(&p.translation.vector));
                rots[l].push(quat(&p.rotation));
            }
            if let Some(t) = tool {
                tool_pts.push(f32x3(&poses[t].translation.vector));
            }
        }
        for (l, link) in desc.links.iter().enumerate() {
            let p = bad(entity(&paths::link(&robot.name, &link.name)))?;
            let cols = rerun::Transform3D::update_fields()
                .with_many_translation(std::mem::take(&mut trans[l]))
                .with_many_quaternion(std::mem::take(&mut rots[l]))
                .columns_of_unit_batches()?;
            rec.send_columns(p, [time.clone()], cols)?;
            stats.rows += n;
        }
        if tool.is_some() {
            let p = bad(entity(&paths::tool_path(&robot.name)))?;
            let [r, g, b, _] = color;
            rec.log_static(
                p,
                &rerun::LineStrips3D::new([tool_pts])
                    .with_radii([0.006f32])
                    .with_colors([[r, g, b, 255]]),
            )?;
        }
    }

    for set in &input.boxes {
        let what = |m: String| format!("box set '{}': {m}", set.name);
        bad(check_name("box set", &set.name))?;
        let n = set.centers.len();
        let sizes = bad(per_item("sizes", &set.sizes, n, None).map_err(what))?;
        let yaw = bad(per_item("yaw", &set.yaw, n, Some(0.0)).map_err(what))?;
        let colors = bad(per_item("colors", &set.colors, n, Some(DEFAULT_VISUAL)).map_err(what))?;
        let labels = bad(per_item("labels", &set.labels, n, Some(String::new())).map_err(what))?;
        let half: Vec<[f32; 3]> = sizes.iter().map(|s| s.map(|x| (x / 2.0) as f32)).collect();
        let centers: Vec<[f32; 3]> = set.centers.iter().map(|c| c.map(|x| x as f32)).collect();
        let q: Vec<rerun::Quaternion> = yaw
            .iter()
            .map(|&a| quat(&UnitQuaternion::from_euler_angles(0.0, 0.0, a)))
            .collect();
        let mut arch = rerun::Boxes3D::from_centers_and_half_sizes(centers, half)
            .with_quaternions(q)
            .with_colors(colors)
            .with_fill_mode(if set.wireframe {
                rerun::FillMode::MajorWireframe
            } else {
                rerun::FillMode::Solid
            });
        if !set.labels.is_empty() {
            arch = arch.with_labels(labels);
        }
        rec.log_static(bad(entity(&paths::boxes(&set.name)))?, &arch)?;
    }

    for set in &input.points {
        let what = |m: String| format!("point set '{}': {m}", set.name);
        bad(check_name("point set", &set.name))?;
        let n = set.positions.len();
        let colors = match &set.colors {
            PointColors::Uniform(c) => vec![*c; n],
            PointColors::PerPoint(c) => bad(per_item("colors", c, n, None).map_err(what))?,
            PointColors::Value(v) => {
                if v.len() != n {
                    return Err(Fail::Input(what(format!(
                        "{} values for {n} points",
                        v.len()
                    ))));
                }
                value_colors(v)
            }
        };
        let labels = bad(per_item("labels", &set.labels, n, Some(String::new())).map_err(what))?;
        let pos: Vec<[f32; 3]> = set.positions.iter().map(|c| c.map(|x| x as f32)).collect();
        let mut arch = rerun::Points3D::new(pos)
            .with_colors(colors)
            .with_radii([set.radius as f32]);
        if !set.labels.is_empty() {
            arch = arch.with_labels(labels);
        } else if let PointColors::Value(v) = &set.colors {
            // the value on hover, not drawn in the view
            let labels = v.iter().map(|v| match v {
                Some(v) if v.is_finite() => format!("{v}"),
                _ => "infeasible".to_string(),
            });
            arch = arch.with_labels(labels).with_show_labels(false);
        }
        rec.log_static(bad(entity(&paths::points(&set.name)))?, &arch)?;
    }

    for set in &input.lines {
        bad(check_name("line set", &set.name))?;
        let strips: Vec<Vec<[f32; 3]>> = set
            .strips
            .iter()
            .map(|s| s.iter().map(|c| c.map(|x| x as f32)).collect())
            .collect();
        rec.log_static(
            bad(entity(&paths::lines(&set.name)))?,
            &rerun::LineStrips3D::new(strips)
                .with_colors([set.color])
                .with_radii([set.radius as f32]),
        )?;
    }

    // Time series.
    let mut series_paths = std::collections::BTreeSet::new();
    for s in &input.series {
        let what = |m: String| format!("series '{}': {m}", s.path);
        let p = bad(entity(&s.path).map_err(what))?;
        if p.iter().next().map(|x| x.unescaped_str()) == Some(paths::WORLD)
            || s.path == paths::REPORT
        {
            return Err(Fail::Input(what(
                "'world/...' and 'report' are reserved".into(),
            )));
        }
        if !series_paths.insert(s.path.as_str()) {
            return Err(Fail::Input(what("defined twice".into())));
        }
        let width = s.names.len();
        if width == 0 {
            return Err(Fail::Input(what("no component names".into())));
        }
        let n = s.times.len();
        if s.values.len() != n * width {
            return Err(Fail::Input(what(format!(
                "{} values for {n} samples of {width} component(s)",
                s.values.len()
            ))));
        }
        let time = bad(s.times.column().map_err(what))?;
        let last = s.path.rsplit('/').next().unwrap_or_default();
        let colors = bad(per_item(
            "colors",
            &s.colors,
            width,
            Some(palette_color(last, &mut seen)),
        )
        .map_err(what))?;
        rec.log_static(
            p.clone(),
            &rerun::SeriesLines::new()
                .with_names(s.names.iter().map(String::as_str))
                .with_colors(colors),
        )?;
        let cols =
            rerun::Scalars::new(s.values.iter().copied()).columns(std::iter::repeat_n(width, n))?;
        rec.send_columns(p, [time], cols)?;
        stats.rows += n;
    }

    if !stats.not_drawn.is_empty() {
        report.push_str("\nNot drawn:\n\n");
        for s in &stats.not_drawn {
            report.push_str(&format!("- {s}\n"));
        }
    }
    rec.log_static(paths::REPORT, &rerun::TextDocument::from_markdown(report))?;
    Ok(())
}

/// Log one URDF visual. `Ok(Err(reason))`: not drawn (mesh file missing).
fn log_visual(
    rec: &RecordingStream,
    path: &EntityPath,
    shape: &Shape,
    look: RobotLook,
    desc: &Description,
) -> RrResult<Result<(), String>> {
    let (color, fill) = match look {
        RobotLook::Urdf => (
            shape.rgba.map(rgba_u8).unwrap_or(DEFAULT_VISUAL),
            rerun::FillMode::Solid,
        ),
        RobotLook::Tinted(c) => (c, rerun::FillMode::Solid),
        RobotLook::Wireframe(c) => (c, rerun::FillMode::MajorWireframe),
        RobotLook::Ghost => (DEFAULT_VISUAL, rerun::FillMode::MajorWireframe),
    };
    let o = &shape.origin;
    let center = f32x3(&o.translation.vector);
    let q = quat(&o.rotation);
    match &shape.geometry {
        Geometry::Box { size } => rec.log_static(
            path.clone(),
            &rerun::Boxes3D::from_centers_and_half_sizes(
                [center],
                [size.map(|x| (x / 2.0) as f32)],
            )
            .with_quaternions([q])
            .with_colors([color])
            .with_fill_mode(fill),
        )?,
        Geometry::Cylinder { radius, length } => rec.log_static(
            path.clone(),
            &rerun::Cylinders3D::from_lengths_and_radii([*length as f32], [*radius as f32])
                .with_centers([center])
                .with_quaternions([q])
                .with_colors([color])
                .with_fill_mode(fill),
        )?,
        Geometry::Sphere { radius } => rec.log_static(
            path.clone(),
            &rerun::Ellipsoids3D::from_centers_and_radii([center], [*radius as f32])
                .with_colors([color])
                .with_fill_mode(fill),
        )?,
        Geometry::Capsule { radius, length } => {
            // Capsules3D runs from (0,0,0) to (0,0,length): shift to centre it like URDF.
            let start = o.translation.vector - o.rotation * Vector3::new(0.0, 0.0, length / 2.0);
            rec.log_static(
                path.clone(),
                &rerun::Capsules3D::from_lengths_and_radii([*length as f32], [*radius as f32])
                    .with_translations([f32x3(&start)])
                    .with_quaternions([q])
                    .with_colors([color])
                    .with_fill_mode(fill),
            )?
        }
        Geometry::Mesh { filename } => {
            let base = Path::new(&desc.file).parent().unwrap_or(Path::new(""));
            let file = if filename.contains("://") {
                return Ok(Err(format!("mesh '{filename}': URIs are not resolved")));
            } else {
                base.join(filename)
            };
            let asset = match rerun::Asset3D::from_file_path(&file) {
                Ok(a) => a,
                Err(e) => return Ok(Err(format!("mesh '{}': {e}", file.display()))),
            };
            rec.log_static(
                path.clone(),
                &rerun::Transform3D::from_translation_rotation(center, q),
            )?;
            rec.log_static(path.clone(), &asset.with_albedo_factor(color))?;
        }
    }
    Ok(Ok(()))
}

/// The default layout: 3D view and report on the left, one tab per quantity on the right.
fn blueprint(input: &RecordingInput) -> Blueprint {
    let names = input.desc.active_names();
    // quantity segment -> joint numbers (in order), and other top-level groups
    let mut joint_groups: BTreeMap<(usize, String), Vec<usize>> = BTreeMap::new();
    let mut others: Vec<String> = Vec::new();
    let mut has_energy = false;
    let mut first_seen = 0usize;
    let mut order: BTreeMap<String, usize> = BTreeMap::new();
    for s in &input.series {
        let parts: Vec<&str> = s.path.split('/').collect();
        match parts.as_slice() {
            [j, k, q, ..] if *j == paths::JOINTS && k.parse::<usize>().is_ok() => {
                let rank = Quantity::from_segment(q)
                    .map(|q| q as usize)
                    .unwrap_or_else(|| {
                        *order.entry(q.to_string()).or_insert_with(|| {
                            first_seen += 1;
                            100 + first_seen
                        })
                    });
                let v = joint_groups.entry((rank, q.to_string())).or_default();
                let k: usize = k.parse().unwrap_or(0);
                if !v.contains(&k) {
                    v.push(k);
                }
            }
            [e, ..] if *e == paths::ENERGY => has_energy = true,
            [top, ..] => {
                if !others.iter().any(|o| o == top) {
                    others.push(top.to_string());
                }
            }
            [] => {}
        }
    }
    let unit_of = |prefix: &str| {
        input
            .series
            .iter()
            .find(|s| s.path.starts_with(prefix) && !s.unit.is_empty())
            .map(|s| format!(" [{}]", s.unit))
            .unwrap_or_default()
    };
    let mut tabs: Vec<ContainerLike> = Vec::new();
    let mut energy_placed = false;
    let energy_view = || {
        TimeSeriesView::new(format!("cumulative energy{}", unit_of("energy/")))
            .with_origin(format!("/{}", paths::ENERGY))
            .into()
    };
    for ((_, q), mut joints) in joint_groups {
        joints.sort_unstable();
        let quantity = Quantity::from_segment(&q);
        let title = quantity.map(|q| q.title().to_string()).unwrap_or(q.clone());
        let mut views: Vec<ContainerLike> = joints
            .iter()
            .map(|&k| {
                let joint = names
                    .get(k.wrapping_sub(1))
                    .map(|n| n.to_string())
                    .unwrap_or(format!("joint {k}"));
                let origin = format!("/{}/{k}/{q}", paths::JOINTS);
                TimeSeriesView::new(format!("{joint}: {title}{}", unit_of(&origin[1..])))
                    .with_origin(origin)
                    .into()
            })
            .collect();
        let mut tab_name = capitalise(&title);
        if quantity == Some(Quantity::Power) && has_energy {
            views.push(energy_view());
            energy_placed = true;
            tab_name = "Power & energy".into();
        }
        tabs.push(Vertical::new(views).with_name(tab_name).into());
    }
    if has_energy && !energy_placed {
        tabs.push(Vertical::new([energy_view()]).with_name("Energy").into());
    }
    for top in others {
        tabs.push(
            TimeSeriesView::new(top.clone())
                .with_origin(format!("/{top}"))
                .into(),
        );
    }
    let left: ContainerLike = Vertical::new([
        Spatial3DView::new("Robot")
            .with_origin(format!("/{}", paths::WORLD))
            .into(),
        TextDocumentView::new("Report")
            .with_origin(format!("/{}", paths::REPORT))
            .into(),
    ])
    .with_row_shares([2.0, 1.0])
    .into();
    let root: ContainerLike = if tabs.is_empty() {
        left
    } else {
        Horizontal::new([left, Tabs::new(tabs).into()])
            .with_column_shares([1.0, 1.2])
            .into()
    };
    use rerun::blueprint::components::PanelState;
    Blueprint::new(root)
        .with_auto_views(false)
        .with_blueprint_panel(BlueprintPanel::from_state(PanelState::Collapsed))
        .with_selection_panel(SelectionPanel::from_state(PanelState::Collapsed))
        .with_time_panel(
            TimePanel::new()
                .with_state(PanelState::Collapsed)
                .with_timeline(SIM_TIME),
        )
}

fn capitalise(s: &str) -> String {
    let mut c = s.chars();
    match c.next() {
        Some(f) => f.to_uppercase().chain(c).collect(),
        None => String::new(),
    }
}
