//! Scenario files (TOML): what `validate` runs. Parsed with serde, unknown keys
//! rejected; paths are relative to the scenario file; every error names the file, the
//! key and the line. The keys are documented in `scenarios/README.md`.
//!
//! A scenario also loads what it names (robot, drives, loops) into a [`Setup`]: the
//! description with the scenario's payload mass applied, the drives, the closed-form
//! kinematics of the tool frame, and the trajectory endpoints resolved through the IK.

use crate::description::{Description, LoopSidecar, default_sidecar_path};
use crate::drives::Drives;
use crate::kinematics::PalletizerKinematics;
use crate::rigid_core::CoreKind;
use serde::Deserialize;
use std::path::{Path, PathBuf};
use thiserror::Error;
use toml::Spanned;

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

/// A trajectory end: joint angles (paper coordinates, rad) or a tool point (m) with
/// theta4 (rad) through the inverse kinematics.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EndPoint {
    #[serde(default)]
    pub joints: Option<Spanned<Vec<f64>>>,
    #[serde(default)]
    pub point: Option<Spanned<Vec<f64>>>,
    #[serde(default)]
    pub theta4: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Profile {
    /// Trapezoidal ("door-shaped") velocity.
    Trapezoid,
    /// 7th-degree polynomial.
    Poly7,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrajectorySection {
    pub profile: Spanned<Profile>,
    pub start: Spanned<EndPoint>,
    pub goal: Spanned<EndPoint>,
    /// s
    pub duration: Spanned<f64>,
    /// Trapezoid: fraction of the duration spent accelerating (and decelerating).
    #[serde(default)]
    pub accel_fraction: Option<Spanned<f64>>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// (a) theta_m = I theta_plan: the ideal position servo.
    PrescribedMotor,
    /// (b) PD + feedforward position loop on the motor at 1 kHz.
    PositionLoop,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationSection {
    /// Output (sampling) period, s (default 1e-3: the paper's 1 ms).
    #[serde(default)]
    pub output_dt: Option<Spanned<f64>>,
    /// Internal steps per output period (default: the VPM's own default).
    #[serde(default)]
    pub substeps: Option<Spanned<i64>>,
    /// Simulated time after the motion ends, s (default 0.3).
    #[serde(default)]
    pub settle: Option<Spanned<f64>>,
    /// Simulation-only motor friction on (default false).
    #[serde(default)]
    pub friction: Option<bool>,
    /// Drive mode (default prescribed_motor).
    #[serde(default)]
    pub mode: Option<Mode>,
    /// Position loop gains per joint (motor side: N·m/rad and N·m·s/rad).
    #[serde(default)]
    pub kp: Option<Spanned<Vec<f64>>>,
    #[serde(default)]
    pub kd: Option<Spanned<Vec<f64>>>,
    /// Step of the RFCDM's RK4 integration, s (default 2.5e-4).
    #[serde(default)]
    pub rfcdm_step: Option<Spanned<f64>>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelKind {
    Rdm,
    Rfcdm,
}

/// One model compared with the virtual prototype.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelEntry {
    /// Label in reports and column names (`tau_<name>_<k>`); letters, digits, '_'.
    pub name: Spanned<String>,
    pub kind: ModelKind,
    pub core: CoreKind,
    /// Regression bound on max |T_model - T_vpm| for joints 1..3, link side, N·m.
    #[serde(default)]
    pub bound: Option<Spanned<Vec<f64>>>,
}

/// The pick-and-place task of an energy comparison (Fig. 6).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskSection {
    pub pick: Spanned<EndPoint>,
    pub place: Spanned<EndPoint>,
    /// Running time, s; or give `mean_speed` instead.
    #[serde(default)]
    pub duration: Option<Spanned<f64>>,
    /// Maximum mean palletizing speed, m/s: `t_f = d / v_mean,max` (eq. (11)), with d
    /// the straight-line distance between the tool points.
    #[serde(default)]
    pub mean_speed: Option<Spanned<f64>>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BoundaryKind {
    /// Position and velocity fixed at both ends (accelerations free).
    PositionVelocity,
    /// All of eq. (12), with the jerk penalty.
    Full,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MethodKind {
    Direct,
    Indirect,
}

/// How the energy-optimal trajectory is planned.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanningSection {
    /// Rigid core of the planning model (default urdf).
    #[serde(default)]
    pub core: Option<CoreKind>,
    /// Boundary conditions (default full: all of eq. (12) with the jerk penalty).
    #[serde(default)]
    pub boundary: Option<BoundaryKind>,
    /// Jerk penalty for `full`, N²·m²·s⁴ (default 1e-3).
    #[serde(default)]
    pub jerk_penalty: Option<Spanned<f64>>,
    /// Method whose trajectory is played in the virtual prototype (default direct);
    /// the other one is solved too, as a check, when `check_with_other` (default true).
    #[serde(default)]
    pub method: Option<MethodKind>,
    #[serde(default)]
    pub check_with_other: Option<bool>,
    /// Direct method: basis functions per joint (default 12).
    #[serde(default)]
    pub basis: Option<Spanned<i64>>,
    /// Enforce the drive file's motor torque limits (eq. (11); default true).
    #[serde(default)]
    pub torque_limits: Option<bool>,
    /// Trapezoid profile's acceleration fraction (default 0.25).
    #[serde(default)]
    pub trapezoid_accel_fraction: Option<Spanned<f64>>,
}

/// Table 2 analogue: perturbed repetitions in the virtual prototype.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrialsSection {
    /// Number of trials per trajectory (default 10, as in Table 2).
    #[serde(default)]
    pub count: Option<Spanned<i64>>,
    #[serde(default)]
    pub seed: Option<u64>,
    /// Payload mass drawn uniformly within +- this fraction of nominal (default 0.05).
    #[serde(default)]
    pub payload_tolerance: Option<Spanned<f64>>,
    /// Friction coefficients drawn uniformly within +- this fraction (default 0.3).
    #[serde(default)]
    pub friction_tolerance: Option<Spanned<f64>>,
}

/// Where the place points come from: the box stack of Sec. 4.2.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StackSection {
    /// Box size (x, y, z), m (paper: 0.35 x 0.35 x 0.20).
    pub box_size: Spanned<Vec<f64>>,
    /// Boxes along x, y and the number of layers (paper: 3, 3, 10).
    pub counts: Spanned<Vec<i64>>,
    /// Centre of the stack, m (paper: (1.5, 0, 1)).
    pub center: Spanned<Vec<f64>>,
    /// Place point of a box: `center` (the paper's P_ijk) or `top` (top face centre).
    #[serde(default)]
    pub place: Option<PlaceKind>,
    /// Offset added to every place point (tool model), m (default 0).
    #[serde(default)]
    pub tool_offset: Option<Spanned<Vec<f64>>>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PlaceKind {
    Center,
    Top,
}

/// The candidate pick points (eq. (20)-(22)).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SearchSection {
    /// Radius of the candidate sphere around the stack centre, m (paper: 1.0).
    pub d_min: Spanned<f64>,
    /// Elevation steps a (eq. (22)), including both poles.
    pub elevations: Spanned<i64>,
    /// Azimuth steps b (eq. (22) without the duplicated 2 pi).
    pub azimuths: Spanned<i64>,
    /// Maximum mean palletizing speed, m/s: t_f = d / v (eq. (11)).
    pub mean_speed: Spanned<f64>,
    /// Refine the best grid point by a continuous local search (default true).
    #[serde(default)]
    pub refine: Option<bool>,
    /// Clearance kept between a pick point and the stack's bounding box, m (default 0.1).
    #[serde(default)]
    pub clearance: Option<Spanned<f64>>,
}

/// What the search's optimum is compared with.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompareSection {
    /// A pick point at the workspace edge (paper: (1.1543, 0.3440, 0.11428) m).
    #[serde(default)]
    pub edge_point: Option<Spanned<Vec<f64>>>,
    /// Measure E_a of the whole stack in the virtual prototype (default true).
    #[serde(default)]
    pub prototype: Option<bool>,
}

/// Regression bounds of an energy comparison, per cent.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnergyBounds {
    /// Smallest acceptable reduction of J (model) against poly7, %.
    #[serde(default)]
    pub min_reduction_j: Option<Spanned<f64>>,
    /// Smallest acceptable reduction of E_a (prototype, nominal) against poly7, %.
    #[serde(default)]
    pub min_reduction_ea: Option<Spanned<f64>>,
    /// Smallest acceptable reduction of the trial mean of E_a against poly7, %.
    #[serde(default)]
    pub min_reduction_trials: Option<Spanned<f64>>,
    /// Largest relative difference of J between the two methods, % (default 0.5).
    #[serde(default)]
    pub max_method_difference: Option<Spanned<f64>>,
}

/// The raw scenario file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    pub name: Spanned<String>,
    pub kind: Kind,
    #[serde(default)]
    pub description: Option<String>,
    pub robot: RobotSection,
    #[serde(default)]
    pub trajectory: Option<TrajectorySection>,
    #[serde(default)]
    pub simulation: Option<SimulationSection>,
    #[serde(default)]
    pub model: Vec<ModelEntry>,
    #[serde(default)]
    pub task: Option<TaskSection>,
    #[serde(default)]
    pub planning: Option<PlanningSection>,
    #[serde(default)]
    pub trials: Option<TrialsSection>,
    #[serde(default)]
    pub bounds: Option<EnergyBounds>,
    #[serde(default)]
    pub stack: Option<StackSection>,
    #[serde(default)]
    pub search: Option<SearchSection>,
    #[serde(default)]
    pub compare: Option<CompareSection>,
}

/// A parsed scenario with its file text (for line numbers) and directory.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub file: String,
    pub dir: PathBuf,
    pub text: String,
    pub raw: ScenarioFile,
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
        let raw: ScenarioFile = toml::from_str(&text).map_err(|e| ScenarioError::Parse {
            file: file.clone(),
            message: e.to_string().trim_end().to_string(),
        })?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let s = Scenario {
            file,
            dir,
            text,
            raw,
        };
        s.check()?;
        Ok(s)
    }

    /// An error at a spanned value.
    pub fn err<T>(&self, key: &str, v: &Spanned<T>, message: impl Into<String>) -> ScenarioError {
        ScenarioError::Value {
            file: self.file.clone(),
            line: line_of(&self.text, v.span().start),
            key: key.to_string(),
            message: message.into(),
        }
    }

    /// An error about a missing section or key (no line to point at).
    pub fn missing(&self, key: &str, message: &str) -> ScenarioError {
        ScenarioError::Parse {
            file: self.file.clone(),
            message: format!("key '{key}': {message}"),
        }
    }

    /// Resolve a path relative to the scenario file.
    pub fn path(&self, p: &str) -> PathBuf {
        let pb = PathBuf::from(p);
        if pb.is_absolute() {
            pb
        } else {
            self.dir.join(pb)
        }
    }

    pub fn name(&self) -> &str {
        self.raw.name.get_ref()
    }

    fn positive(&self, key: &str, v: &Spanned<f64>) -> Result<f64, ScenarioError> {
        let x = *v.get_ref();
        if x.is_finite() && x > 0.0 {
            Ok(x)
        } else {
            Err(self.err(key, v, format!("{x} must be a positive number")))
        }
    }

    fn check_endpoint(&self, key: &str, e: &Spanned<EndPoint>) -> Result<(), ScenarioError> {
        let ep = e.get_ref();
        match (&ep.joints, &ep.point) {
            (Some(j), None) => {
                if j.get_ref().len() != 4 || j.get_ref().iter().any(|x| !x.is_finite()) {
                    return Err(self.err(
                        &format!("{key}.joints"),
                        j,
                        "give 4 finite joint angles (rad)",
                    ));
                }
                if ep.theta4.is_some() {
                    return Err(self.err(key, e, "theta4 goes with 'point', not 'joints'"));
                }
            }
            (None, Some(p)) => {
                if p.get_ref().len() != 3 || p.get_ref().iter().any(|x| !x.is_finite()) {
                    return Err(self.err(
                        &format!("{key}.point"),
                        p,
                        "give a point [x, y, z] in m",
                    ));
                }
            }
            _ => return Err(self.err(key, e, "give exactly one of 'joints' or 'point'")),
        }
        Ok(())
    }

    fn check(&self) -> Result<(), ScenarioError> {
        let r = &self.raw;
        let name = r.name.get_ref();
        if name.is_empty()
            || !name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        {
            return Err(self.err("name", &r.name, "use letters, digits, '_' and '-' only"));
        }
        if let Some(m) = &r.robot.payload_mass {
            let x = *m.get_ref();
            if !(x.is_finite() && x >= 0.0) {
                return Err(self.err("robot.payload_mass", m, format!("{x} kg must be >= 0")));
            }
        }
        if let Some(t) = &r.trajectory {
            self.positive("trajectory.duration", &t.duration)?;
            if let Some(a) = &t.accel_fraction {
                let x = *a.get_ref();
                if !(x > 0.0 && x <= 0.5) {
                    return Err(self.err(
                        "trajectory.accel_fraction",
                        a,
                        format!("{x} must be in (0, 0.5]"),
                    ));
                }
            }
            for (key, e) in [("trajectory.start", &t.start), ("trajectory.goal", &t.goal)] {
                self.check_endpoint(key, e)?;
            }
        }
        if let Some(s) = &r.simulation {
            for (k, v) in [
                ("simulation.output_dt", &s.output_dt),
                ("simulation.rfcdm_step", &s.rfcdm_step),
            ] {
                if let Some(v) = v {
                    self.positive(k, v)?;
                }
            }
            if let Some(v) = &s.settle {
                let x = *v.get_ref();
                if !(x.is_finite() && x >= 0.0) {
                    return Err(self.err("simulation.settle", v, format!("{x} s must be >= 0")));
                }
            }
            if let Some(v) = &s.substeps {
                if *v.get_ref() < 1 || *v.get_ref() > 10_000 {
                    return Err(self.err(
                        "simulation.substeps",
                        v,
                        "must be an integer in 1..=10000",
                    ));
                }
            }
            for (k, v) in [("simulation.kp", &s.kp), ("simulation.kd", &s.kd)] {
                if let Some(v) = v {
                    if v.get_ref().len() != 4
                        || v.get_ref().iter().any(|x| !(x.is_finite() && *x >= 0.0))
                    {
                        return Err(self.err(k, v, "give 4 non-negative gains"));
                    }
                }
            }
        }
        let mut seen = std::collections::HashSet::new();
        for (i, m) in r.model.iter().enumerate() {
            let n = m.name.get_ref();
            let key = format!("model[{i}].name");
            if n.is_empty() || !n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
                return Err(self.err(&key, &m.name, "use letters, digits and '_' only"));
            }
            if n == "vpm" || !seen.insert(n.clone()) {
                return Err(self.err(&key, &m.name, format!("'{n}' is reserved or used twice")));
            }
            if let Some(b) = &m.bound {
                if b.get_ref().len() != 3
                    || b.get_ref().iter().any(|x| !(x.is_finite() && *x > 0.0))
                {
                    return Err(self.err(
                        &format!("model[{i}].bound"),
                        b,
                        "give 3 positive bounds (N m) for joints 1-3",
                    ));
                }
            }
        }
        match r.kind {
            Kind::TorqueValidation => {
                if r.trajectory.is_none() {
                    return Err(self.missing(
                        "trajectory",
                        "a torque_validation scenario needs a [trajectory] section",
                    ));
                }
                if r.model.is_empty() {
                    return Err(self.missing(
                        "model",
                        "a torque_validation scenario compares at least one [[model]]",
                    ));
                }
            }
            Kind::EnergyComparison => {
                let t = r.task.as_ref().ok_or_else(|| {
                    self.missing(
                        "task",
                        "an energy_comparison scenario needs a [task] section",
                    )
                })?;
                self.check_endpoint("task.pick", &t.pick)?;
                self.check_endpoint("task.place", &t.place)?;
                match (&t.duration, &t.mean_speed) {
                    (Some(d), None) => {
                        self.positive("task.duration", d)?;
                    }
                    (None, Some(v)) => {
                        self.positive("task.mean_speed", v)?;
                    }
                    _ => {
                        return Err(self.missing(
                            "task",
                            "give exactly one of 'duration' (s) or 'mean_speed' (m/s)",
                        ));
                    }
                }
                if let Some(p) = &r.planning {
                    if let Some(v) = &p.jerk_penalty {
                        self.positive("planning.jerk_penalty", v)?;
                    }
                    if let Some(v) = &p.basis {
                        if !(1..=40).contains(v.get_ref()) {
                            return Err(self.err(
                                "planning.basis",
                                v,
                                "must be an integer in 1..=40",
                            ));
                        }
                    }
                    if let Some(v) = &p.trapezoid_accel_fraction {
                        let x = *v.get_ref();
                        if !(x > 0.0 && x <= 0.5) {
                            return Err(self.err(
                                "planning.trapezoid_accel_fraction",
                                v,
                                "must be in (0, 0.5]",
                            ));
                        }
                    }
                }
                if let Some(tr) = &r.trials {
                    if let Some(v) = &tr.count {
                        if !(0..=1000).contains(v.get_ref()) {
                            return Err(self.err(
                                "trials.count",
                                v,
                                "must be an integer in 0..=1000",
                            ));
                        }
                    }
                    for (k, v) in [
                        ("trials.payload_tolerance", &tr.payload_tolerance),
                        ("trials.friction_tolerance", &tr.friction_tolerance),
                    ] {
                        if let Some(v) = v {
                            let x = *v.get_ref();
                            if !(x.is_finite() && (0.0..1.0).contains(&x)) {
                                return Err(self.err(k, v, "must be a fraction in [0, 1)"));
                            }
                        }
                    }
                }
                if !r.model.is_empty() {
                    return Err(
                        self.missing("model", "[[model]] belongs to torque_validation scenarios")
                    );
                }
            }
            Kind::PickPointSearch => {
                let st = r.stack.as_ref().ok_or_else(|| {
                    self.missing(
                        "stack",
                        "a pick_point_search scenario needs a [stack] section",
                    )
                })?;
                let v = st.box_size.get_ref();
                if v.len() != 3 || v.iter().any(|x| !(x.is_finite() && *x > 0.0)) {
                    return Err(self.err(
                        "stack.box_size",
                        &st.box_size,
                        "give 3 positive sizes (m)",
                    ));
                }
                let c = st.counts.get_ref();
                if c.len() != 3 || c.iter().any(|x| !(1..=1000).contains(x)) {
                    return Err(self.err("stack.counts", &st.counts, "give 3 counts in 1..=1000"));
                }
                for (k, v) in [
                    ("stack.center", Some(&st.center)),
                    ("stack.tool_offset", st.tool_offset.as_ref()),
                ] {
                    if let Some(v) = v {
                        if v.get_ref().len() != 3 || v.get_ref().iter().any(|x| !x.is_finite()) {
                            return Err(self.err(k, v, "give [x, y, z] in m"));
                        }
                    }
                }
                let se = r.search.as_ref().ok_or_else(|| {
                    self.missing(
                        "search",
                        "a pick_point_search scenario needs a [search] section",
                    )
                })?;
                self.positive("search.d_min", &se.d_min)?;
                self.positive("search.mean_speed", &se.mean_speed)?;
                if !(2..=2000).contains(se.elevations.get_ref()) {
                    return Err(self.err(
                        "search.elevations",
                        &se.elevations,
                        "must be an integer in 2..=2000",
                    ));
                }
                if !(1..=2000).contains(se.azimuths.get_ref()) {
                    return Err(self.err(
                        "search.azimuths",
                        &se.azimuths,
                        "must be an integer in 1..=2000",
                    ));
                }
                if let Some(v) = &se.clearance {
                    let x = *v.get_ref();
                    if !(x.is_finite() && x >= 0.0) {
                        return Err(self.err("search.clearance", v, "must be >= 0 (m)"));
                    }
                }
                if let Some(cmp) = &r.compare {
                    if let Some(v) = &cmp.edge_point {
                        if v.get_ref().len() != 3 || v.get_ref().iter().any(|x| !x.is_finite()) {
                            return Err(self.err("compare.edge_point", v, "give [x, y, z] in m"));
                        }
                    }
                }
            }
        }
        Ok(())
    }

    /// Load the robot the scenario names.
    pub fn load_robot(&self) -> Result<Setup, ScenarioError> {
        let r = &self.raw.robot;
        let urdf_path = self.path(r.urdf.get_ref());
        let load = |m: String| ScenarioError::Load {
            file: self.file.clone(),
            message: m,
        };
        if !urdf_path.exists() {
            return Err(self.err(
                "robot.urdf",
                &r.urdf,
                format!("{} does not exist", urdf_path.display()),
            ));
        }
        let mut desc = Description::from_file(&urdf_path).map_err(|e| load(e.to_string()))?;
        let payload_link = r.payload_link.clone().unwrap_or_else(|| "payload".into());
        if let Some(m) = &r.payload_mass {
            desc.set_link_mass(&payload_link, *m.get_ref())
                .map_err(|e| self.err("robot.payload_mass", m, e.to_string()))?;
        }
        let drives_path = self.path(r.drives.get_ref());
        if !drives_path.exists() {
            return Err(self.err(
                "robot.drives",
                &r.drives,
                format!("{} does not exist", drives_path.display()),
            ));
        }
        let drives = Drives::from_file(&drives_path, &desc).map_err(|e| load(e.to_string()))?;
        let loops_path = match &r.loops {
            Some(p) => self.path(p.get_ref()),
            None => default_sidecar_path(&urdf_path),
        };
        let loops = if loops_path.exists() {
            LoopSidecar::from_file(&loops_path, &desc).map_err(|e| load(e.to_string()))?
        } else if let Some(p) = &r.loops {
            return Err(self.err(
                "robot.loops",
                p,
                format!("{} does not exist", loops_path.display()),
            ));
        } else {
            LoopSidecar::default()
        };
        let tool = r.tool_frame.clone().unwrap_or_else(|| "tcp".into());
        let kin = PalletizerKinematics::from_description(&desc, &tool, &loops.combined_limit)
            .map_err(|e| load(e.to_string()))?;
        let payload_mass = desc
            .links
            .get(
                desc.link_index(&payload_link)
                    .map_err(|e| load(e.to_string()))?,
            )
            .and_then(|l| l.inertial)
            .map(|i| i.mass)
            .unwrap_or(0.0);
        Ok(Setup {
            desc,
            drives,
            loops,
            kin,
            payload_link,
            payload_mass,
            urdf_path,
        })
    }

    /// Resolve a trajectory end to joint angles (through the IK for points).
    pub fn endpoint(
        &self,
        key: &str,
        e: &Spanned<EndPoint>,
        kin: &PalletizerKinematics,
    ) -> Result<[f64; 4], ScenarioError> {
        let ep = e.get_ref();
        if let Some(j) = &ep.joints {
            let v = j.get_ref();
            let th = [v[0], v[1], v[2], v[3]];
            for k in 0..4 {
                if th[k] < kin.lower[k] - 1e-12 || th[k] > kin.upper[k] + 1e-12 {
                    return Err(self.err(
                        &format!("{key}.joints"),
                        j,
                        format!(
                            "{} = {:.4} rad is outside its limits [{:.4}, {:.4}]",
                            kin.joint_names[k], th[k], kin.lower[k], kin.upper[k]
                        ),
                    ));
                }
            }
            kin.check_combined(&th).map_err(|(name, v, lo, hi)| {
                self.err(
                    &format!("{key}.joints"),
                    j,
                    format!("violates '{name}': {v:.4} rad outside [{lo:.4}, {hi:.4}]"),
                )
            })?;
            Ok(th)
        } else if let Some(p) = &ep.point {
            let v = p.get_ref();
            kin.inverse([v[0], v[1], v[2]], ep.theta4.unwrap_or(0.0))
                .map_err(|err| self.err(&format!("{key}.point"), p, err.to_string()))
        } else {
            Err(self.err(key, e, "give 'joints' or 'point'"))
        }
    }
}

impl Scenario {
    /// Rigid core of the planning model (default urdf).
    pub fn planning_core(&self) -> CoreKind {
        self.raw
            .planning
            .as_ref()
            .and_then(|p| p.core)
            .unwrap_or(CoreKind::Urdf)
    }

    /// Boundary conditions of the planning problem (default: all of eq. (12) with the
    /// jerk penalty, `default_penalty` unless the scenario gives one).
    pub fn planning_boundary(&self, default_penalty: f64) -> crate::energy_optimal::Boundary {
        use crate::energy_optimal::Boundary;
        let p = self.raw.planning.as_ref();
        match p.and_then(|p| p.boundary).unwrap_or(BoundaryKind::Full) {
            BoundaryKind::PositionVelocity => Boundary::PositionVelocity,
            BoundaryKind::Full => Boundary::Full {
                jerk_penalty: p
                    .and_then(|p| p.jerk_penalty.as_ref())
                    .map(|v| *v.get_ref())
                    .unwrap_or(default_penalty),
            },
        }
    }

    /// Whether the motor torque limits are enforced (default true).
    pub fn planning_torque_limits(&self) -> bool {
        self.raw
            .planning
            .as_ref()
            .and_then(|p| p.torque_limits)
            .unwrap_or(true)
    }

    /// Direct method basis size (default `default`).
    pub fn planning_basis(&self, default: usize) -> usize {
        self.raw
            .planning
            .as_ref()
            .and_then(|p| p.basis.as_ref())
            .map(|v| *v.get_ref() as usize)
            .unwrap_or(default)
    }
}

/// What a scenario's robot section loads.
#[derive(Debug, Clone)]
pub struct Setup {
    pub desc: Description,
    pub drives: Drives,
    pub loops: LoopSidecar,
    pub kin: PalletizerKinematics,
    pub payload_link: String,
    pub payload_mass: f64,
    pub urdf_path: PathBuf,
}
