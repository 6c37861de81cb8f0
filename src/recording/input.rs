//! Input types of a recording: plain data a caller fills ([`RecordingInput`] and its
//! robots, series, boxes, points and lines), their sample times ([`Times`]) and what
//! [`write_rrd`](super::write_rrd) reports back ([`RecordingStats`]). Nothing here
//! touches a file; [`Times`] also builds its rerun time column (with its validation).

use super::Problem;
use super::SIM_TIME;
use super::paths;
use super::style::LIMIT_COLOR;
use crate::description::Description;
use rerun::log::TimeColumn;
use std::time::Duration;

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
    pub(super) fn column(&self) -> Result<TimeColumn, Problem> {
        let too_big = || Problem::TimeTooLarge;
        Ok(match self {
            Times::Seconds(v) => {
                let mut ns = Vec::with_capacity(v.len());
                for (i, &t) in v.iter().enumerate() {
                    let x = (t * 1e9).round();
                    if !x.is_finite() || x.abs() >= 9.0e18 {
                        return Err(Problem::TimeNotFinite {
                            index: i,
                            seconds: t,
                        });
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
                    return Err(Problem::ReservedTimeline(timeline.clone()));
                }
                let name =
                    rerun::TimelineName::try_new(timeline).map_err(|_| Problem::UnnamedTimeline)?;
                if values.contains(&i64::MIN) {
                    return Err(Problem::ReservedSequenceValue);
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
    /// Links whose visuals are not drawn (e.g. the payload of an empty return move).
    pub hidden_links: Vec<String>,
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
            hidden_links: Vec::new(),
        }
    }

    /// Do not draw the visuals of `link`.
    pub fn hiding(mut self, link: impl Into<String>) -> Self {
        self.hidden_links.push(link.into());
        self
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

    pub(super) fn from_segment(s: &str) -> Option<Quantity> {
        Quantity::ALL.into_iter().find(|q| q.segment() == s)
    }
}

/// Which cumulative energy a series holds (`energy/<kind>/<trajectory>`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Energy {
    /// `sum P dt` with negative power counted (regeneration recovered), J.
    Signed,
    /// `sum max(P, 0) dt`, positive power only (no recovery), J.
    Positive,
    /// Net grid energy of the drive model (copper, inverter, bus, supply, standby and
    /// the regeneration policy), J.
    Grid,
}

impl Energy {
    /// Path segment.
    pub fn segment(self) -> &'static str {
        match self {
            Energy::Signed => "signed",
            Energy::Positive => "positive",
            Energy::Grid => "grid",
        }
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

    /// `energy/<kind>/<trajectory>`, cumulative energy in J (its legend name and colour
    /// are the trajectory's).
    pub fn energy(kind: Energy, trajectory: &str, times: Times, values: Vec<f64>) -> Self {
        Self::new(paths::energy(kind, trajectory), "J", times, values)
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

/// One line segment per sample, drawn at `world/lines/<name>` on the time line (e.g.
/// the closest points between robot and cell, coloured by margin).
#[derive(Debug, Clone, PartialEq)]
pub struct TimedSegments {
    pub name: String,
    pub times: Times,
    /// World end points per sample, m.
    pub segments: Vec<[[f64; 3]; 2]>,
    /// Colour per sample.
    pub colors: Vec<[u8; 4]>,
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
    pub timed_lines: Vec<TimedSegments>,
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
            timed_lines: Vec::new(),
        }
    }
}

/// What [`write_rrd`](super::write_rrd) wrote.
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
