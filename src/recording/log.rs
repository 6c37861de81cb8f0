//! Logging a [`RecordingInput`] into an open rerun stream: the world frame, the robots
//! (static URDF visuals, one transform column per link, the tool path), boxes, points,
//! lines, the time series and the report. Every input check happens here, on the way,
//! and names the element it is about.

use super::paths::{self, check_name, entity};
use super::style::{DEFAULT_VISUAL, palette_color, rgba_u8, value_colors};
use super::{
    BoxSet, Element, InputError, LineSet, PointColors, PointSet, Problem, RecordingError,
    RecordingInput, RecordingStats, RobotLook, RobotMotion, Series, TimedSegments,
};
use crate::description::{Description, Geometry, Shape};
use crate::kinematics::link_poses;
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use rerun::log::TimeColumn;
use rerun::{AsComponents, EntityPath, RecordingStream};
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

type Result<T> = std::result::Result<T, RecordingError>;

/// Log everything in `input` to `rec`. `dest` is the destination file, named by errors.
pub(super) fn log_all(
    rec: &RecordingStream,
    input: &RecordingInput,
    dest: &Path,
) -> Result<RecordingStats> {
    let mut log = Logger {
        rec,
        dest,
        desc: input.desc,
        stats: RecordingStats::default(),
        seen: BTreeMap::new(),
    };
    log.log_static(paths::WORLD, &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())?;
    let mut robot_names = BTreeSet::new();
    for robot in &input.robots {
        log.robot(robot, &mut robot_names)?;
    }
    for set in &input.boxes {
        log.boxes(set)?;
    }
    for set in &input.points {
        log.points(set)?;
    }
    for set in &input.lines {
        log.lines(set)?;
    }
    for set in &input.timed_lines {
        log.timed_lines(set)?;
    }
    let mut series_paths = BTreeSet::new();
    for s in &input.series {
        log.series(s, &mut series_paths)?;
    }
    log.report(input)?;
    Ok(log.stats)
}

/// The stream being written and what is known so far.
struct Logger<'a> {
    rec: &'a RecordingStream,
    dest: &'a Path,
    desc: &'a Description,
    stats: RecordingStats,
    /// Colours given to names so far (see [`palette_color`]).
    seen: BTreeMap<String, [u8; 4]>,
}

impl Logger<'_> {
    fn invalid(&self, element: Element, problem: Problem) -> RecordingError {
        RecordingError::Input {
            path: self.dest.to_path_buf(),
            what: InputError { element, problem },
        }
    }

    /// An error of the rerun SDK.
    fn rerun(&self, e: impl std::fmt::Display) -> RecordingError {
        RecordingError::Rerun {
            path: self.dest.to_path_buf(),
            message: e.to_string(),
        }
    }

    fn log_static(&self, path: impl Into<EntityPath>, arch: &impl AsComponents) -> Result<()> {
        self.rec.log_static(path, arch).map_err(|e| self.rerun(e))
    }

    fn send_columns(
        &self,
        path: EntityPath,
        time: TimeColumn,
        cols: impl IntoIterator<Item = rerun::SerializedComponentColumn>,
    ) -> Result<()> {
        self.rec
            .send_columns(path, [time], cols)
            .map_err(|e| self.rerun(e))
    }

    /// Robots: static geometry, then one transform column per link.
    fn robot<'r>(&mut self, robot: &'r RobotMotion, names: &mut BTreeSet<&'r str>) -> Result<()> {
        let element = || Element::Robot(robot.name.clone());
        check_name(&robot.name).map_err(|p| self.invalid(element(), p))?;
        if !names.insert(robot.name.as_str()) {
            return Err(self.invalid(element(), Problem::DefinedTwice));
        }
        self.check_coordinates(robot)?;
        let (time, n) = self.robot_time(robot)?;
        let color = palette_color(&robot.name, &mut self.seen);
        let look = match robot.look {
            RobotLook::Ghost => RobotLook::Wireframe(color),
            other => other,
        };
        self.robot_visuals(robot, look)?;
        let tool = match &robot.tool_link {
            Some(name) => Some(
                self.desc
                    .link_index(name)
                    .map_err(|_| self.invalid(element(), Problem::NoSuchToolLink(name.clone())))?,
            ),
            None => None,
        };
        self.robot_motion(robot, time, n, tool, color)
    }

    /// One row of `desc.n_active()` coordinates per time.
    fn check_coordinates(&self, robot: &RobotMotion) -> Result<()> {
        let element = || Element::Robot(robot.name.clone());
        let n = robot.times.len();
        if robot.theta.len() != n {
            let problem = Problem::CoordinateRows {
                rows: robot.theta.len(),
                times: n,
            };
            return Err(self.invalid(element(), problem));
        }
        let na = self.desc.n_active();
        if let Some((i, row)) = robot.theta.iter().enumerate().find(|(_, r)| r.len() != na) {
            let problem = Problem::CoordinateCount {
                sample: i,
                given: row.len(),
                active: na,
            };
            return Err(self.invalid(element(), problem));
        }
        Ok(())
    }

    /// The time column of the samples that are drawn, and their number. Samples with a
    /// non-finite coordinate (a diverged simulation) are not drawn: the robot stays at
    /// its last finite pose.
    fn robot_time(&mut self, robot: &RobotMotion) -> Result<(TimeColumn, usize)> {
        let n = robot.times.len();
        let finite: Vec<bool> = robot
            .theta
            .iter()
            .map(|r| r.iter().all(|x| x.is_finite()))
            .collect();
        let n_bad = finite.iter().filter(|f| !**f).count();
        if n_bad > 0 {
            self.stats.not_drawn.push(format!(
                "robot '{}': {n_bad} of {n} samples with non-finite coordinates",
                robot.name
            ));
        }
        let mut time = robot
            .times
            .column()
            .map_err(|p| self.invalid(Element::Robot(robot.name.clone()), p))?;
        if n_bad > 0 {
            time = filter_time(&time, &finite);
        }
        Ok((time, n - n_bad))
    }

    /// The static URDF visuals of every link.
    fn robot_visuals(&mut self, robot: &RobotMotion, look: RobotLook) -> Result<()> {
        let desc = self.desc;
        for link in &desc.links {
            check_name(&link.name)
                .map_err(|p| self.invalid(Element::Link(link.name.clone()), p))?;
            if robot.hidden_links.contains(&link.name) {
                continue;
            }
            for (vi, shape) in link.visuals.iter().enumerate() {
                let p = entity(&paths::visual(&robot.name, &link.name, vi))
                    .map_err(|p| self.invalid(Element::Robot(robot.name.clone()), p))?;
                if let Some(reason) = self.log_visual(&p, shape, look)? {
                    self.stats
                        .not_drawn
                        .push(format!("{}/visual_{vi}: {reason}", link.name));
                }
            }
        }
        Ok(())
    }

    /// One transform column per link and the path of link `tool`, if any.
    fn robot_motion(
        &mut self,
        robot: &RobotMotion,
        time: TimeColumn,
        n: usize,
        tool: Option<usize>,
        color: [u8; 4],
    ) -> Result<()> {
        let desc = self.desc;
        let element = || Element::Robot(robot.name.clone());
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
            let p = entity(&paths::link(&robot.name, &link.name))
                .map_err(|p| self.invalid(element(), p))?;
            let cols = rerun::Transform3D::update_fields()
                .with_many_translation(std::mem::take(&mut trans[l]))
                .with_many_quaternion(std::mem::take(&mut rots[l]))
                .columns_of_unit_batches()
                .map_err(|e| self.rerun(e))?;
            self.send_columns(p, time.clone(), cols)?;
            self.stats.rows += n;
        }
        if tool.is_some() {
            let p =
                entity(&paths::tool_path(&robot.name)).map_err(|p| self.invalid(element(), p))?;
            let [r, g, b, _] = color;
            self.log_static(
                p,
                &rerun::LineStrips3D::new([tool_pts])
                    .with_radii([0.006f32])
                    .with_colors([[r, g, b, 255]]),
            )?;
        }
        Ok(())
    }

    fn boxes(&self, set: &BoxSet) -> Result<()> {
        let invalid = |p| self.invalid(Element::BoxSet(set.name.clone()), p);
        check_name(&set.name).map_err(invalid)?;
        let n = set.centers.len();
        let sizes = per_item("sizes", &set.sizes, n, None).map_err(invalid)?;
        let yaw = per_item("yaw", &set.yaw, n, Some(0.0)).map_err(invalid)?;
        let colors = per_item("colors", &set.colors, n, Some(DEFAULT_VISUAL)).map_err(invalid)?;
        let labels = per_item("labels", &set.labels, n, Some(String::new())).map_err(invalid)?;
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
        self.log_static(entity(&paths::boxes(&set.name)).map_err(invalid)?, &arch)
    }

    fn points(&self, set: &PointSet) -> Result<()> {
        let invalid = |p| self.invalid(Element::PointSet(set.name.clone()), p);
        check_name(&set.name).map_err(invalid)?;
        let n = set.positions.len();
        let colors = match &set.colors {
            PointColors::Uniform(c) => vec![*c; n],
            PointColors::PerPoint(c) => per_item("colors", c, n, None).map_err(invalid)?,
            PointColors::Value(v) => {
                if v.len() != n {
                    return Err(invalid(Problem::ValueCount {
                        values: v.len(),
                        points: n,
                    }));
                }
                value_colors(v)
            }
        };
        let labels = per_item("labels", &set.labels, n, Some(String::new())).map_err(invalid)?;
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
        self.log_static(entity(&paths::points(&set.name)).map_err(invalid)?, &arch)
    }

    fn lines(&self, set: &LineSet) -> Result<()> {
        let invalid = |p| self.invalid(Element::LineSet(set.name.clone()), p);
        check_name(&set.name).map_err(invalid)?;
        let strips: Vec<Vec<[f32; 3]>> = set
            .strips
            .iter()
            .map(|s| s.iter().map(|c| c.map(|x| x as f32)).collect())
            .collect();
        self.log_static(
            entity(&paths::lines(&set.name)).map_err(invalid)?,
            &rerun::LineStrips3D::new(strips)
                .with_colors([set.color])
                .with_radii([set.radius as f32]),
        )
    }

    /// One segment per sample, as a column on the sample times.
    fn timed_lines(&mut self, set: &TimedSegments) -> Result<()> {
        let invalid = |p| self.invalid(Element::LineSet(set.name.clone()), p);
        check_name(&set.name).map_err(invalid)?;
        let n = set.times.len();
        if set.segments.len() != n || set.colors.len() != n {
            return Err(invalid(Problem::CoordinateRows {
                rows: set.segments.len().min(set.colors.len()),
                times: n,
            }));
        }
        let time = set.times.column().map_err(invalid)?;
        let strips: Vec<Vec<[f32; 3]>> = (set.segments.iter())
            .map(|s| s.iter().map(|c| c.map(|x| x as f32)).collect())
            .collect();
        let cols = rerun::LineStrips3D::update_fields()
            .with_strips(strips)
            .with_colors(set.colors.clone())
            .with_radii(vec![set.radius as f32; n])
            .columns_of_unit_batches()
            .map_err(|e| self.rerun(e))?;
        let p = entity(&paths::lines(&set.name)).map_err(invalid)?;
        self.send_columns(p, time, cols)?;
        self.stats.rows += n;
        Ok(())
    }

    /// A time series: its static legend and colours, then one column of values.
    fn series<'s>(&mut self, s: &'s Series, defined: &mut BTreeSet<&'s str>) -> Result<()> {
        let invalid = |p| self.invalid(Element::Series(s.path.clone()), p);
        let p = entity(&s.path).map_err(invalid)?;
        if p.iter().next().map(|x| x.unescaped_str()) == Some(paths::WORLD)
            || s.path == paths::REPORT
        {
            return Err(invalid(Problem::ReservedPath));
        }
        if !defined.insert(s.path.as_str()) {
            return Err(invalid(Problem::DefinedTwice));
        }
        let width = s.names.len();
        if width == 0 {
            return Err(invalid(Problem::NoComponents));
        }
        let n = s.times.len();
        if s.values.len() != n * width {
            return Err(invalid(Problem::SeriesValues {
                values: s.values.len(),
                samples: n,
                width,
            }));
        }
        let time = s.times.column().map_err(invalid)?;
        let last = s.path.rsplit('/').next().unwrap_or_default();
        let default = palette_color(last, &mut self.seen);
        let colors = per_item("colors", &s.colors, width, Some(default))
            .map_err(|p| self.invalid(Element::Series(s.path.clone()), p))?;
        self.log_static(
            p.clone(),
            &rerun::SeriesLines::new()
                .with_names(s.names.iter().map(String::as_str))
                .with_colors(colors),
        )?;
        let cols = rerun::Scalars::new(s.values.iter().copied())
            .columns(std::iter::repeat_n(width, n))
            .map_err(|e| self.rerun(e))?;
        self.send_columns(p, time, cols)?;
        self.stats.rows += n;
        Ok(())
    }

    /// The report: title, the summary verbatim, what could not be drawn.
    fn report(&self, input: &RecordingInput) -> Result<()> {
        let mut report = format!("# {}\n\n", input.title);
        if !input.summary.is_empty() {
            report.push_str("```text\n");
            report.push_str(input.summary.trim_end());
            report.push_str("\n```\n");
        }
        if !self.stats.not_drawn.is_empty() {
            report.push_str("\nNot drawn:\n\n");
            for s in &self.stats.not_drawn {
                report.push_str(&format!("- {s}\n"));
            }
        }
        self.log_static(paths::REPORT, &rerun::TextDocument::from_markdown(report))
    }

    /// Log one URDF visual. `Some(reason)`: not drawn (mesh file missing).
    fn log_visual(
        &self,
        path: &EntityPath,
        shape: &Shape,
        look: RobotLook,
    ) -> Result<Option<String>> {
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
            Geometry::Box { size } => self.log_static(
                path.clone(),
                &rerun::Boxes3D::from_centers_and_half_sizes(
                    [center],
                    [size.map(|x| (x / 2.0) as f32)],
                )
                .with_quaternions([q])
                .with_colors([color])
                .with_fill_mode(fill),
            )?,
            Geometry::Cylinder { radius, length } => self.log_static(
                path.clone(),
                &rerun::Cylinders3D::from_lengths_and_radii([*length as f32], [*radius as f32])
                    .with_centers([center])
                    .with_quaternions([q])
                    .with_colors([color])
                    .with_fill_mode(fill),
            )?,
            Geometry::Sphere { radius } => self.log_static(
                path.clone(),
                &rerun::Ellipsoids3D::from_centers_and_radii([center], [*radius as f32])
                    .with_colors([color])
                    .with_fill_mode(fill),
            )?,
            Geometry::Capsule { radius, length } => {
                // Capsules3D runs from (0,0,0) to (0,0,length): shift to centre it like URDF.
                let start =
                    o.translation.vector - o.rotation * Vector3::new(0.0, 0.0, length / 2.0);
                self.log_static(
                    path.clone(),
                    &rerun::Capsules3D::from_lengths_and_radii([*length as f32], [*radius as f32])
                        .with_translations([f32x3(&start)])
                        .with_quaternions([q])
                        .with_colors([color])
                        .with_fill_mode(fill),
                )?
            }
            Geometry::Mesh { filename } => {
                let base = Path::new(&self.desc.file).parent().unwrap_or(Path::new(""));
                let file = if filename.contains("://") {
                    return Ok(Some(format!("mesh '{filename}': URIs are not resolved")));
                } else {
                    base.join(filename)
                };
                let asset = match rerun::Asset3D::from_file_path(&file) {
                    Ok(a) => a,
                    Err(e) => return Ok(Some(format!("mesh '{}': {e}", file.display()))),
                };
                self.log_static(
                    path.clone(),
                    &rerun::Transform3D::from_translation_rotation(center, q),
                )?;
                self.log_static(path.clone(), &asset.with_albedo_factor(color))?;
            }
        }
        Ok(None)
    }
}

/// One of `v` per item: empty -> `default`, one -> repeated, `n` -> as is. `field`
/// names `v` in the error.
fn per_item<T: Clone>(
    field: &'static str,
    v: &[T],
    n: usize,
    default: Option<T>,
) -> std::result::Result<Vec<T>, Problem> {
    match v.len() {
        0 => default
            .map(|d| vec![d; n])
            .ok_or(Problem::NoneGiven { field }),
        1 => Ok(vec![v[0].clone(); n]),
        m if m == n => Ok(v.to_vec()),
        m => Err(Problem::ItemCount {
            field,
            given: m,
            items: n,
        }),
    }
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

fn f32x3(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn quat(q: &UnitQuaternion<f64>) -> rerun::Quaternion {
    let c = q.coords; // (i, j, k, w)
    rerun::Quaternion::from_xyzw([c.x as f32, c.y as f32, c.z as f32, c.w as f32])
}
