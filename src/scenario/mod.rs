//! Scenario files (TOML): what `validate` runs. The input layer: it reads the file,
//! checks every value where it enters, loads the `[robot]` section, and fills the
//! experiments' plain config types ([`crate::experiments`]'s `config` modules). It
//! imports no algorithm and no run code.
//!
//! A file is read twice: once for its `kind`, then as that kind's file, whose sections
//! are the only ones allowed (unknown keys, and keys of another kind, are errors).
//! Paths are relative to the scenario file; every error names the file, the key and
//! the line. The keys are documented in `scenarios/README.md`.

use crate::description::{Description, LoopSidecar, default_sidecar_path};
use crate::drives::Drives;
use crate::experiments::config::{CellSection, PlanningSection, Robot, SimulationSection};
use crate::experiments::energy_comparison::config as ec;
use crate::experiments::pick_point::config as pp;
use crate::experiments::torque_validation::config as tv;
use serde::Deserialize;
use std::ops::Range;
use std::path::{Path, PathBuf};
use thiserror::Error;
use toml::Spanned;

mod cell;
mod check;

/// A scenario error: bad input. Exit status 2 in `validate`.
#[derive(Debug, Error)]
pub enum ScenarioError {
    #[error("{file}: cannot read: {message}")]
    Read { file: String, message: String },
    #[error("{file}: {message}")]
    Parse { file: String, message: String },
    #[error("{file}:{line}: key '{key}': {message}")]
    Value {
        file: String,
        line: usize,
        key: String,
        message: String,
    },
    #[error("{file}: {message}")]
    Load { file: String, message: String },
}

/// What a scenario does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// Paper Fig. 4: model torques against the virtual prototype.
    TorqueValidation,
    /// Paper Fig. 6 / Table 2: energy-optimal against polynomial trajectories.
    EnergyComparison,
    /// Paper Sec. 4: energy-optimal pick point over a box stack.
    PickPointSearch,
}

/// `[robot]`: what the scenario loads.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSection {
    /// URDF, relative to the scenario file.
    pub urdf: Spanned<String>,
    /// Drive file, relative to the scenario file.
    pub drives: Spanned<String>,
    /// Loop sidecar; default: next to the URDF (`x.urdf` -> `x.loops.toml`).
    #[serde(default)]
    pub loops: Option<Spanned<String>>,
    /// Link whose mass is the payload (default "payload").
    #[serde(default)]
    pub payload_link: Option<String>,
    /// Payload mass, kg (default: the URDF's).
    #[serde(default)]
    pub payload_mass: Option<Spanned<f64>>,
    /// Tool frame for Cartesian points (default "tcp").
    #[serde(default)]
    pub tool_frame: Option<String>,
}

/// The experiment a scenario configures.
#[derive(Debug, Clone)]
pub enum ExperimentConfig {
    TorqueValidation(tv::Config),
    EnergyComparison(ec::Config),
    PickPointSearch(pp::Config),
}

#[derive(Deserialize)]
struct KindOnly {
    kind: Kind,
}

/// The sections every kind has; `$extra` are the kind's own.
macro_rules! scenario_file {
    ($name:ident { $($field:ident : $ty:ty),* $(,)? }) => {
        #[derive(Debug, Clone, Deserialize)]
        #[serde(deny_unknown_fields)]
        struct $name {
            name: Spanned<String>,
            #[allow(dead_code)]
            kind: Kind,
            #[serde(default)]
            description: Option<String>,
            robot: RobotSection,
            $(#[serde(default)] $field: $ty,)*
        }
    };
}

scenario_file!(TorqueValidationFile {
    trajectory: Option<tv::TrajectorySection>,
    simulation: Option<SimulationSection>,
    model: Vec<tv::ModelEntry>,
    cell: Option<CellSection>,
    measured: Option<tv::MeasuredSection>,
});
scenario_file!(EnergyComparisonFile {
    task: Option<ec::TaskSection>,
    planning: Option<PlanningSection>,
    simulation: Option<SimulationSection>,
    trials: Option<ec::TrialsSection>,
    bounds: Option<ec::EnergyBounds>,
    cell: Option<CellSection>,
});
scenario_file!(PickPointFile {
    stack: Option<pp::StackSection>,
    search: Option<pp::SearchSection>,
    planning: Option<PlanningSection>,
    compare: Option<pp::CompareSection>,
    simulation: Option<SimulationSection>,
    cell: Option<CellSection>,
});

/// A parsed and checked scenario with its file text (for line numbers) and directory.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub file: String,
    pub dir: PathBuf,
    pub text: String,
    pub name: Spanned<String>,
    pub kind: Kind,
    pub description: String,
    pub robot: RobotSection,
    pub experiment: ExperimentConfig,
}

/// Line number of a byte offset.
pub fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

impl Scenario {
    pub fn from_file(path: &Path) -> Result<Self, ScenarioError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Read {
            file: file.clone(),
            message: e.to_string(),
        })?;
        let parse_err = |e: toml::de::Error| ScenarioError::Parse {
            file: file.clone(),
            message: e.to_string().trim_end().to_string(),
        };
        let kind = toml::from_str::<KindOnly>(&text).map_err(parse_err)?.kind;
        let head = |name, description: Option<String>, robot| {
            (name, description.unwrap_or_default(), robot)
        };
        let ((name, description, robot), mut experiment) = match kind {
            Kind::TorqueValidation => {
                let f: TorqueValidationFile = toml::from_str(&text).map_err(parse_err)?;
                let cfg = tv::Config {
                    name: f.name.get_ref().clone(),
                    description: f.description.clone().unwrap_or_default(),
                    trajectory: f.trajectory.ok_or_else(|| {
                        missing(
                            &file,
                            "trajectory",
                            "a torque_validation scenario needs a [trajectory] section",
                        )
                    })?,
                    simulation: f.simulation,
                    models: f.model,
                    cell: f.cell,
                    measured: f.measured,
                };
                (
                    head(f.name, f.description, f.robot),
                    ExperimentConfig::TorqueValidation(cfg),
                )
            }
            Kind::EnergyComparison => {
                let f: EnergyComparisonFile = toml::from_str(&text).map_err(parse_err)?;
                let cfg = ec::Config {
                    name: f.name.get_ref().clone(),
                    description: f.description.clone().unwrap_or_default(),
                    task: f.task.ok_or_else(|| {
                        missing(
                            &file,
                            "task",
                            "an energy_comparison scenario needs a [task] section",
                        )
                    })?,
                    planning: f.planning,
                    simulation: f.simulation,
                    trials: f.trials,
                    bounds: f.bounds,
                    cell: f.cell,
                };
                (
                    head(f.name, f.description, f.robot),
                    ExperimentConfig::EnergyComparison(cfg),
                )
            }
            Kind::PickPointSearch => {
                let f: PickPointFile = toml::from_str(&text).map_err(parse_err)?;
                let need = |s: &str| {
                    missing(
                        &file,
                        s,
                        &format!("a pick_point_search scenario needs a [{s}] section"),
                    )
                };
                let cfg = pp::Config {
                    name: f.name.get_ref().clone(),
                    description: f.description.clone().unwrap_or_default(),
                    stack: f.stack.ok_or_else(|| need("stack"))?,
                    search: f.search.ok_or_else(|| need("search"))?,
                    planning: f.planning,
                    compare: f.compare,
                    simulation: f.simulation,
                    cell: f.cell,
                };
                (
                    head(f.name, f.description, f.robot),
                    ExperimentConfig::PickPointSearch(cfg),
                )
            }
        };
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        if let ExperimentConfig::TorqueValidation(c) = &mut experiment {
            let resolve = |p: &str| resolve(&dir, p);
            c.trajectory.file_path = c.trajectory.file.as_ref().map(|f| resolve(f.get_ref()));
            if let Some(m) = c.measured.as_mut() {
                m.file_path = Some(resolve(m.file.get_ref()));
            }
        }
        let s = Scenario {
            file,
            dir,
            text,
            name,
            kind,
            description,
            robot,
            experiment,
        };
        check::check(&s)?;
        let cell_section = match &s.experiment {
            ExperimentConfig::TorqueValidation(c) => c.cell.as_ref(),
            ExperimentConfig::EnergyComparison(c) => c.cell.as_ref(),
            ExperimentConfig::PickPointSearch(c) => {
                if let Some(cs) = &c.cell {
                    cell::check_search(&s, cs)?;
                }
                c.cell.as_ref()
            }
        };
        if let Some(c) = cell_section {
            cell::check(&s, c)?;
        }
        Ok(s)
    }

    /// An error at a spanned value.
    pub fn err<T>(&self, key: &str, v: &Spanned<T>, message: impl Into<String>) -> ScenarioError {
        self.err_at(key, Some(v.span()), message)
    }

    /// An error at a byte span of the scenario text (None: the key is missing).
    pub fn err_at(
        &self,
        key: &str,
        span: Option<Range<usize>>,
        message: impl Into<String>,
    ) -> ScenarioError {
        match span {
            Some(span) => ScenarioError::Value {
                file: self.file.clone(),
                line: line_of(&self.text, span.start),
                key: key.to_string(),
                message: message.into(),
            },
            None => missing(&self.file, key, &message.into()),
        }
    }

    /// Resolve a path relative to the scenario file.
    pub fn path(&self, p: &str) -> PathBuf {
        resolve(&self.dir, p)
    }

    pub fn name(&self) -> &str {
        self.name.get_ref()
    }

    /// Load the robot the scenario names.
    pub fn load_robot(&self) -> Result<Robot, ScenarioError> {
        let r = &self.robot;
        let urdf_path = self.existing("robot.urdf", &r.urdf)?;
        let load = |m: String| ScenarioError::Load {
            file: self.file.clone(),
            message: m,
        };
        let mut desc = Description::from_file(&urdf_path).map_err(|e| load(e.to_string()))?;
        let payload_link = r.payload_link.clone().unwrap_or_else(|| "payload".into());
        if let Some(m) = &r.payload_mass {
            desc.set_link_mass(&payload_link, *m.get_ref())
                .map_err(|e| self.err("robot.payload_mass", m, e.to_string()))?;
        }
        let drives_path = self.existing("robot.drives", &r.drives)?;
        let drives = Drives::from_file(&drives_path, &desc).map_err(|e| load(e.to_string()))?;
        let loops = match &r.loops {
            Some(p) => {
                let path = self.existing("robot.loops", p)?;
                LoopSidecar::from_file(&path, &desc).map_err(|e| load(e.to_string()))?
            }
            None => {
                let path = default_sidecar_path(&urdf_path);
                if path.exists() {
                    LoopSidecar::from_file(&path, &desc).map_err(|e| load(e.to_string()))?
                } else {
                    LoopSidecar::default()
                }
            }
        };
        let payload_mass = desc
            .links
            .get(
                desc.link_index(&payload_link)
                    .map_err(|e| load(e.to_string()))?,
            )
            .and_then(|l| l.inertial)
            .map(|i| i.mass)
            .unwrap_or(0.0);
        Ok(Robot {
            desc,
            drives,
            loops,
            payload_link,
            payload_mass,
            tool_frame: r.tool_frame.clone().unwrap_or_else(|| "tcp".into()),
            urdf_path,
        })
    }

    /// The path a key names, which must exist.
    fn existing(&self, key: &str, p: &Spanned<String>) -> Result<PathBuf, ScenarioError> {
        let path = self.path(p.get_ref());
        if path.exists() {
            Ok(path)
        } else {
            Err(self.err(key, p, format!("{} does not exist", path.display())))
        }
    }
}

/// `p` relative to `dir` unless absolute.
fn resolve(dir: &Path, p: &str) -> PathBuf {
    let pb = PathBuf::from(p);
    if pb.is_absolute() { pb } else { dir.join(pb) }
}

/// An error about a missing section or key (no line to point at).
fn missing(file: &str, key: &str, message: &str) -> ScenarioError {
    ScenarioError::Parse {
        file: file.to_string(),
        message: format!("key '{key}': {message}"),
    }
}
