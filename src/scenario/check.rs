//! The checks of a scenario's values where they enter: every number finite and in its
//! documented range, every vector of its length, names that can be column names.
//! Each failure names the file, the key and the line.
//!
//! The upper limits ([`limits`]) keep every run's work bounded: durations up to an
//! hour (a controller log's length), and estimates of the samples, integration steps
//! and planning solves a run would make, refused above a stated size. They are
//! documented in `scenarios/README.md`.

use super::{ExperimentConfig, Scenario, ScenarioError};
use crate::experiments::config::{EndPoint, PlanningSection, SimulationSection};
use crate::experiments::energy_comparison::config as ec;
use crate::experiments::pick_point::config as pp;
use crate::experiments::torque_validation::config as tv;
use toml::Spanned;

/// The documented ranges and work limits of scenario values.
pub mod limits {
    /// Longest motion (trajectory, task), s: an hour.
    pub const MAX_DURATION: f64 = 3600.0;
    /// Longest settle time after a motion, s.
    pub const MAX_SETTLE: f64 = 60.0;
    /// Output period, s.
    pub const OUTPUT_DT: (f64, f64) = (1e-5, 0.1);
    /// Most output samples of one run (the prototype's own limit).
    pub const MAX_SAMPLES: f64 = 1e7;
    /// Most prototype steps (output samples x substeps) or RFCDM steps of one run.
    pub const MAX_STEPS: f64 = 1e8;
    /// RFCDM integration step, s.
    pub const RFCDM_STEP: (f64, f64) = (1e-6, 0.1);
    /// Payload mass, kg.
    pub const MAX_PAYLOAD: f64 = 10_000.0;
    /// Lengths (box sizes, sphere radius, clearance), m.
    pub const MAX_LENGTH: f64 = 10.0;
    /// Mean palletizing speed, m/s.
    pub const MEAN_SPEED: (f64, f64) = (0.01, 10.0);
    /// Most boxes in a stack, and most task solves (candidates x boxes) of a search.
    pub const MAX_BOXES: i64 = 10_000;
    pub const MAX_SOLVES: f64 = 1e7;
    /// Jerk penalty, N²·m²·s⁴.
    pub const JERK_PENALTY: (f64, f64) = (1e-12, 1e6);
}

/// `v` must be finite and in `[lo, hi]` (`(lo, hi]` when `open`).
fn within(
    s: &Scenario,
    key: &str,
    v: &Spanned<f64>,
    lo: f64,
    hi: f64,
    open: bool,
) -> Result<f64, ScenarioError> {
    let x = *v.get_ref();
    let above = if open { x > lo } else { x >= lo };
    if x.is_finite() && above && x <= hi {
        Ok(x)
    } else {
        let b = if open { "(" } else { "[" };
        Err(s.err(key, v, format!("{x} must be a number in {b}{lo}, {hi}]")))
    }
}

/// A run's estimated work (samples, steps) against its limit.
fn work(
    s: &Scenario,
    key: &str,
    v: &Spanned<f64>,
    what: &str,
    n: f64,
    max: f64,
) -> Result<(), ScenarioError> {
    if n > max {
        return Err(s.err(
            key,
            v,
            format!("the run would take {n:.3e} {what}, more than the limit of {max:.0e}: shorten the motion or coarsen the step"),
        ));
    }
    Ok(())
}

/// Check a parsed scenario.
pub(super) fn check(s: &Scenario) -> Result<(), ScenarioError> {
    let name = s.name.get_ref();
    if name.is_empty()
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        return Err(s.err("name", &s.name, "use letters, digits, '_' and '-' only"));
    }
    if let Some(m) = &s.robot.payload_mass {
        let x = *m.get_ref();
        if !(x.is_finite() && (0.0..=limits::MAX_PAYLOAD).contains(&x)) {
            return Err(s.err(
                "robot.payload_mass",
                m,
                format!("{x} kg must be in [0, {}]", limits::MAX_PAYLOAD),
            ));
        }
    }
    match &s.experiment {
        ExperimentConfig::TorqueValidation(c) => torque_validation(s, c),
        ExperimentConfig::EnergyComparison(c) => energy_comparison(s, c),
        ExperimentConfig::PickPointSearch(c) => pick_point(s, c),
    }
}

fn fraction_half(s: &Scenario, key: &str, v: &Spanned<f64>) -> Result<(), ScenarioError> {
    let x = *v.get_ref();
    if x > 0.0 && x <= 0.5 {
        Ok(())
    } else {
        Err(s.err(key, v, format!("{x} must be in (0, 0.5]")))
    }
}

/// `[search] conveyor`, `lift` and `approach`.
fn search_cell_keys(s: &Scenario, c: &pp::Config) -> Result<(), ScenarioError> {
    let se = &c.search;
    if let Some(v) = &se.conveyor {
        let x = v.get_ref();
        let ok = |l: f64| l.is_finite() && l > 0.0 && l <= limits::MAX_LENGTH;
        if x.len() != 2 || !x.iter().all(|&l| ok(l)) {
            return Err(s.err(
                "search.conveyor",
                v,
                format!(
                    "give [length, width] in m, each in (0, {}]",
                    limits::MAX_LENGTH
                ),
            ));
        }
        if c.cell.is_none() {
            return Err(s.err(
                "search.conveyor",
                v,
                "the conveyor is a solid of the [cell]: add a [cell] or remove 'conveyor'",
            ));
        }
        if se.lift.is_none() {
            // without the lift's contact rule the carried box resting on the belt at the
            // pick would be below the safety distance, and every candidate would fail
            return Err(s.err(
                "search.conveyor",
                v,
                "the carried box rests on the conveyor at the pick, which only a lift allows: give 'lift' and 'approach' too, or remove 'conveyor'",
            ));
        }
    }
    match (&se.lift, &se.approach) {
        (None, None) => {}
        (Some(l), Some(a)) => {
            // a vertical move as the energy comparison's `[task]` takes it
            within(s, "search.lift", l, 0.0, 1.0, true)?;
            within(s, "search.approach", a, 0.0, 1.0, true)?;
        }
        (Some(v), None) => {
            return Err(s.err(
                "search.lift",
                v,
                "give both 'lift' and 'approach' (m), or neither",
            ));
        }
        (None, Some(v)) => {
            return Err(s.err(
                "search.approach",
                v,
                "give both 'lift' and 'approach' (m), or neither",
            ));
        }
    }
    Ok(())
}

fn point3(s: &Scenario, key: &str, v: &Spanned<Vec<f64>>) -> Result<(), ScenarioError> {
    if v.get_ref().len() != 3 || v.get_ref().iter().any(|x| !x.is_finite()) {
        return Err(s.err(key, v, "give [x, y, z] in m"));
    }
    Ok(())
}

fn endpoint(s: &Scenario, key: &str, e: &Spanned<EndPoint>) -> Result<(), ScenarioError> {
    let ep = e.get_ref();
    match (&ep.joints, &ep.point) {
        (Some(j), None) => {
            if j.get_ref().len() != 4 || j.get_ref().iter().any(|x| !x.is_finite()) {
                return Err(s.err(
                    &format!("{key}.joints"),
                    j,
                    "give 4 finite joint angles (rad)",
                ));
            }
            if ep.theta4.is_some() || ep.yaw.is_some() {
                return Err(s.err(key, e, "theta4 and yaw go with 'point', not 'joints'"));
            }
        }
        (None, Some(p)) => {
            if p.get_ref().len() != 3 || p.get_ref().iter().any(|x| !x.is_finite()) {
                return Err(s.err(&format!("{key}.point"), p, "give a point [x, y, z] in m"));
            }
            if ep.theta4.is_some_and(|t| !t.is_finite()) {
                return Err(s.err(key, e, "theta4 must be a finite angle (rad)"));
            }
            if ep.yaw.is_some_and(|t| !t.is_finite()) {
                return Err(s.err(key, e, "yaw must be a finite angle (rad)"));
            }
            if ep.theta4.is_some() && ep.yaw.is_some() {
                return Err(s.err(
                    key,
                    e,
                    "give theta4 or yaw (the box's yaw, theta4 = yaw - theta1), not both",
                ));
            }
        }
        _ => return Err(s.err(key, e, "give exactly one of 'joints' or 'point'")),
    }
    Ok(())
}

fn simulation(s: &Scenario, sim: Option<&SimulationSection>) -> Result<(), ScenarioError> {
    let Some(sim) = sim else { return Ok(()) };
    if let Some(v) = &sim.output_dt {
        let (lo, hi) = limits::OUTPUT_DT;
        within(s, "simulation.output_dt", v, lo, hi, false)?;
    }
    if let Some(v) = &sim.rfcdm_step {
        let (lo, hi) = limits::RFCDM_STEP;
        within(s, "simulation.rfcdm_step", v, lo, hi, false)?;
    }
    if let Some(v) = &sim.settle {
        within(s, "simulation.settle", v, 0.0, limits::MAX_SETTLE, false)?;
    }
    if let Some(v) = &sim.substeps {
        if *v.get_ref() < 1 || *v.get_ref() > 10_000 {
            return Err(s.err("simulation.substeps", v, "must be an integer in 1..=10000"));
        }
    }
    for (k, v) in [("simulation.kp", &sim.kp), ("simulation.kd", &sim.kd)] {
        if let Some(v) = v {
            if v.get_ref().len() != 4 || v.get_ref().iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
                return Err(s.err(k, v, "give 4 non-negative gains"));
            }
        }
    }
    Ok(())
}

/// Keys of a shared section that this kind does not use are errors, not ignored.
fn unused<T>(s: &Scenario, key: &str, v: &Option<T>, used_by: &str) -> Result<(), ScenarioError> {
    if v.is_some() {
        return Err(s.err_at(
            key,
            key_span(&s.text, key),
            format!(
                "only {used_by} scenarios use it; remove it from this {:?} scenario",
                s.kind
            ),
        ));
    }
    Ok(())
}

/// The byte span of `section.name = ...` in the text (for values that carry no span):
/// the first line starting with `name` after the `[section]` header.
fn key_span(text: &str, key: &str) -> Option<std::ops::Range<usize>> {
    let (section, name) = key.split_once('.')?;
    let header = format!("[{section}]");
    let mut offset = 0;
    let mut inside = false;
    for line in text.split_inclusive('\n') {
        let t = line.trim_start();
        if t.starts_with('[') {
            inside = t.starts_with(&header);
        } else if inside
            && t.strip_prefix(name)
                .is_some_and(|r| r.trim_start().starts_with('='))
        {
            return Some(offset..offset + line.len());
        }
        offset += line.len();
    }
    None
}

/// `[simulation]` keys of the torque validation only (the other kinds always drive
/// the prototype by the position loop).
fn torque_validation_only(
    s: &Scenario,
    sim: Option<&SimulationSection>,
) -> Result<(), ScenarioError> {
    let Some(sim) = sim else { return Ok(()) };
    let tv = "torque_validation";
    unused(s, "simulation.mode", &sim.mode, tv)?;
    unused(s, "simulation.kp", &sim.kp, tv)?;
    unused(s, "simulation.kd", &sim.kd, tv)?;
    unused(s, "simulation.rfcdm_step", &sim.rfcdm_step, tv)
}

/// A motion of `duration` (at key `v`) played through the prototype (and the RFCDM when
/// `rfcdm`): its samples and steps against the limits. Unset values count at their
/// smallest (a settle of 0, one substep, the default 1 ms output and 0.25 ms RFCDM step).
fn motion_work(
    s: &Scenario,
    key: &str,
    v: &Spanned<f64>,
    sim: Option<&SimulationSection>,
    rfcdm: bool,
) -> Result<(), ScenarioError> {
    let get = |f: fn(&SimulationSection) -> Option<f64>, d: f64| sim.and_then(f).unwrap_or(d);
    let t = *v.get_ref() + get(|x| x.settle.as_ref().map(|v| *v.get_ref()), 0.0);
    let dt = get(|x| x.output_dt.as_ref().map(|v| *v.get_ref()), 1e-3);
    let sub = get(|x| x.substeps.as_ref().map(|v| *v.get_ref() as f64), 1.0);
    let samples = t / dt;
    work(s, key, v, "output samples", samples, limits::MAX_SAMPLES)?;
    work(
        s,
        key,
        v,
        "prototype steps",
        samples * sub,
        limits::MAX_STEPS,
    )?;
    if rfcdm {
        let h = get(|x| x.rfcdm_step.as_ref().map(|v| *v.get_ref()), 2.5e-4);
        work(s, key, v, "RFCDM steps", t / h, limits::MAX_STEPS)?;
    }
    Ok(())
}

/// The whole-stack comparison plays 2 tasks and 2 empty returns per box in the
/// prototype, each of at most `(d_min + the stack's half diagonal + |tool offset|) /
/// mean_speed` plus the settle, the returns at the finer internal step of the empty
/// robot (at least [`RETURN_SUBSTEPS`] per output period): its prototype steps against
/// the limit (when `[compare] prototype` is on).
/// Internal steps per output period of the empty returns on the shipped robot
/// (`experiments::robot::resolving_substeps`: 40 at 1 ms, for joint 4
/// without the payload).
const RETURN_SUBSTEPS: f64 = 40.0;

/// The energy comparison's return moves play the task's duration again in the empty
/// prototype, at the empty robot's finer internal step (at least [`RETURN_SUBSTEPS`] per
/// output period): their prototype steps per return against the limit.
fn return_work(
    s: &Scenario,
    v: &Spanned<f64>,
    sim: Option<&SimulationSection>,
) -> Result<(), ScenarioError> {
    let get = |f: fn(&SimulationSection) -> Option<f64>, d: f64| sim.and_then(f).unwrap_or(d);
    let t = *v.get_ref() + get(|x| x.settle.as_ref().map(|v| *v.get_ref()), 0.0);
    let dt = get(|x| x.output_dt.as_ref().map(|v| *v.get_ref()), 1e-3);
    let sub = get(|x| x.substeps.as_ref().map(|v| *v.get_ref() as f64), 1.0);
    let steps = t / dt * sub.max(RETURN_SUBSTEPS);
    work(
        s,
        "task.duration",
        v,
        "prototype steps of a return move",
        steps,
        limits::MAX_STEPS,
    )
}

fn whole_stack_work(s: &Scenario, c: &pp::Config, boxes: f64) -> Result<(), ScenarioError> {
    if !c.compare.as_ref().and_then(|x| x.prototype).unwrap_or(true) {
        return Ok(());
    }
    let st = &c.stack;
    let (size, n) = (st.box_size.get_ref(), st.counts.get_ref());
    let half_diagonal = (0..3)
        .map(|a| (n[a] as f64 * size[a] / 2.0).powi(2))
        .sum::<f64>()
        .sqrt();
    let offset = st
        .tool_offset
        .as_ref()
        .map(|v| v.get_ref().iter().map(|x| x * x).sum::<f64>().sqrt())
        .unwrap_or(0.0);
    let d = *c.search.d_min.get_ref() + half_diagonal + offset;
    let v = &c.search.mean_speed;
    let sim = c.simulation.as_ref();
    let get = |f: fn(&SimulationSection) -> Option<f64>, d: f64| sim.and_then(f).unwrap_or(d);
    let settle = get(|x| x.settle.as_ref().map(|v| *v.get_ref()), 0.0);
    let dt = get(|x| x.output_dt.as_ref().map(|v| *v.get_ref()), 1e-3);
    let sub = get(|x| x.substeps.as_ref().map(|v| *v.get_ref() as f64), 1.0);
    let seconds = 2.0 * boxes * (d / *v.get_ref() + settle);
    let steps = seconds / dt * (sub + sub.max(RETURN_SUBSTEPS));
    work(
        s,
        "search.mean_speed",
        v,
        "prototype steps in the whole-stack comparison",
        steps,
        limits::MAX_STEPS,
    )
}

fn planning(s: &Scenario, p: Option<&PlanningSection>) -> Result<(), ScenarioError> {
    let Some(p) = p else { return Ok(()) };
    if let Some(v) = &p.jerk_penalty {
        let (lo, hi) = limits::JERK_PENALTY;
        within(s, "planning.jerk_penalty", v, lo, hi, false)?;
    }
    if let Some(v) = &p.basis {
        if !(1..=40).contains(v.get_ref()) {
            return Err(s.err("planning.basis", v, "must be an integer in 1..=40"));
        }
    }
    if let Some(v) = &p.trapezoid_accel_fraction {
        fraction_half(s, "planning.trapezoid_accel_fraction", v)?;
    }
    Ok(())
}

/// A file a key names: it exists and has one of the extensions.
fn data_file(
    s: &Scenario,
    key: &str,
    v: &Spanned<String>,
    path: Option<&std::path::PathBuf>,
    extensions: &[&str],
) -> Result<(), ScenarioError> {
    let p = path.cloned().unwrap_or_else(|| s.path(v.get_ref()));
    let ext = p
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .unwrap_or_default();
    if !extensions.contains(&ext.as_str()) {
        return Err(s.err(
            key,
            v,
            format!(
                "{}: unknown format: the extension must be {}",
                p.display(),
                extensions
                    .iter()
                    .map(|e| format!(".{e}"))
                    .collect::<Vec<_>>()
                    .join(" or ")
            ),
        ));
    }
    if !p.is_file() {
        return Err(s.err(key, v, format!("{} does not exist", p.display())));
    }
    Ok(())
}

/// `[trajectory]`: a file (`file` only) or a profile (start, goal, duration).
fn trajectory(s: &Scenario, t: &tv::TrajectorySection) -> Result<(), ScenarioError> {
    if *t.profile.get_ref() == tv::Profile::File {
        let Some(f) = &t.file else {
            return Err(s.err(
                "trajectory.file",
                &t.profile,
                "profile = \"file\" needs file = \"<path>\" (.csv or .json)",
            ));
        };
        data_file(
            s,
            "trajectory.file",
            f,
            t.file_path.as_ref(),
            &["csv", "json"],
        )?;
        let given = [
            ("trajectory.start", t.start.as_ref().map(|v| v.span())),
            ("trajectory.goal", t.goal.as_ref().map(|v| v.span())),
            ("trajectory.duration", t.duration.as_ref().map(|v| v.span())),
            (
                "trajectory.accel_fraction",
                t.accel_fraction.as_ref().map(|v| v.span()),
            ),
        ];
        if let Some((key, span)) = given.into_iter().find(|(_, sp)| sp.is_some()) {
            return Err(s.err_at(key, span, "the file gives the motion: remove this key"));
        }
        return Ok(());
    }
    if let Some(f) = &t.file {
        return Err(s.err(
            "trajectory.file",
            f,
            "a file is played with profile = \"file\"",
        ));
    }
    let need = |key: &str| {
        s.err_at(
            key,
            None,
            format!(
                "profile {:?} needs start, goal and duration",
                t.profile.get_ref()
            ),
        )
    };
    let d = t
        .duration
        .as_ref()
        .ok_or_else(|| need("trajectory.duration"))?;
    within(s, "trajectory.duration", d, 0.0, limits::MAX_DURATION, true)?;
    if let Some(a) = &t.accel_fraction {
        fraction_half(s, "trajectory.accel_fraction", a)?;
    }
    let start = t.start.as_ref().ok_or_else(|| need("trajectory.start"))?;
    let goal = t.goal.as_ref().ok_or_else(|| need("trajectory.goal"))?;
    for (key, e) in [("trajectory.start", start), ("trajectory.goal", goal)] {
        endpoint(s, key, e)?;
    }
    Ok(())
}

fn torque_validation(s: &Scenario, c: &tv::Config) -> Result<(), ScenarioError> {
    let t = &c.trajectory;
    trajectory(s, t)?;
    if let Some(m) = &c.measured {
        data_file(s, "measured.file", &m.file, m.file_path.as_ref(), &["csv"])?;
    }
    simulation(s, c.simulation.as_ref())?;
    let rfcdm = c.models.iter().any(|m| m.kind == tv::ModelKind::Rfcdm);
    // a file's length is known once it is read: its run checks it
    if let Some(d) = &t.duration {
        motion_work(s, "trajectory.duration", d, c.simulation.as_ref(), rfcdm)?;
    }
    if c.models.is_empty() {
        return Err(s.err_at(
            "model",
            None,
            "a torque_validation scenario compares at least one [[model]]",
        ));
    }
    let mut seen = std::collections::HashSet::new();
    for (i, m) in c.models.iter().enumerate() {
        let n = m.name.get_ref();
        let key = format!("model[{i}].name");
        if n.is_empty() || !n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return Err(s.err(&key, &m.name, "use letters, digits and '_' only"));
        }
        if n == "vpm" || !seen.insert(n.clone()) {
            return Err(s.err(&key, &m.name, format!("'{n}' is reserved or used twice")));
        }
        if let Some(b) = &m.bound {
            if b.get_ref().len() != 3 || b.get_ref().iter().any(|x| !(x.is_finite() && *x > 0.0)) {
                return Err(s.err(
                    &format!("model[{i}].bound"),
                    b,
                    "give 3 positive bounds (N m) for joints 1-3",
                ));
            }
        }
    }
    Ok(())
}

fn energy_comparison(s: &Scenario, c: &ec::Config) -> Result<(), ScenarioError> {
    let t = &c.task;
    endpoint(s, "task.pick", &t.pick)?;
    endpoint(s, "task.place", &t.place)?;
    match (&t.duration, &t.mean_speed) {
        (Some(d), None) => {
            within(s, "task.duration", d, 0.0, limits::MAX_DURATION, true)?;
            motion_work(s, "task.duration", d, c.simulation.as_ref(), false)?;
            return_work(s, d, c.simulation.as_ref())?;
        }
        (None, Some(v)) => {
            let (lo, hi) = limits::MEAN_SPEED;
            within(s, "task.mean_speed", v, lo, hi, false)?;
        }
        _ => {
            return Err(s.err_at(
                "task",
                None,
                "give exactly one of 'duration' (s) or 'mean_speed' (m/s)",
            ));
        }
    }
    planning(s, c.planning.as_ref())?;
    if let Some(p) = &c.planning {
        // the comparison plans both objectives (energy_optimal and grid_optimal)
        unused(s, "planning.objective", &p.objective, "pick_point_search")?;
    }
    simulation(s, c.simulation.as_ref())?;
    torque_validation_only(s, c.simulation.as_ref())?;
    if let Some(tr) = &c.trials {
        if let Some(v) = &tr.count {
            if !(0..=1000).contains(v.get_ref()) {
                return Err(s.err("trials.count", v, "must be an integer in 0..=1000"));
            }
        }
        for (k, v) in [
            ("trials.payload_tolerance", &tr.payload_tolerance),
            ("trials.friction_tolerance", &tr.friction_tolerance),
        ] {
            if let Some(v) = v {
                let x = *v.get_ref();
                if !(x.is_finite() && (0.0..1.0).contains(&x)) {
                    return Err(s.err(k, v, "must be a fraction in [0, 1)"));
                }
            }
        }
    }
    if let Some(b) = &c.bounds {
        for (k, v) in [
            ("bounds.min_reduction_j", &b.min_reduction_j),
            ("bounds.min_reduction_ea", &b.min_reduction_ea),
            ("bounds.min_reduction_trials", &b.min_reduction_trials),
        ] {
            if let Some(v) = v {
                within(s, k, v, -1000.0, 100.0, false)?;
            }
        }
        if let Some(v) = &b.max_method_difference {
            within(s, "bounds.max_method_difference", v, 0.0, 100.0, false)?;
        }
    }
    Ok(())
}

fn pick_point(s: &Scenario, c: &pp::Config) -> Result<(), ScenarioError> {
    let st = &c.stack;
    let v = st.box_size.get_ref();
    let max = limits::MAX_LENGTH;
    if v.len() != 3 || v.iter().any(|x| !(x.is_finite() && *x > 0.0 && *x <= max)) {
        return Err(s.err(
            "stack.box_size",
            &st.box_size,
            format!("give 3 sizes in (0, {max}] m"),
        ));
    }
    let n = st.counts.get_ref();
    let boxes = n.iter().try_fold(1i64, |a, x| a.checked_mul(*x));
    if n.len() != 3 || n.iter().any(|x| *x < 1) || boxes.is_none_or(|b| b > limits::MAX_BOXES) {
        return Err(s.err(
            "stack.counts",
            &st.counts,
            format!(
                "give 3 counts >= 1, at most {} boxes in all",
                limits::MAX_BOXES
            ),
        ));
    }
    point3(s, "stack.center", &st.center)?;
    if let Some(v) = &st.tool_offset {
        point3(s, "stack.tool_offset", v)?;
    }
    let se = &c.search;
    within(s, "search.d_min", &se.d_min, 0.0, limits::MAX_LENGTH, true)?;
    let (lo, hi) = limits::MEAN_SPEED;
    within(s, "search.mean_speed", &se.mean_speed, lo, hi, false)?;
    if !(2..=2000).contains(se.elevations.get_ref()) {
        return Err(s.err(
            "search.elevations",
            &se.elevations,
            "must be an integer in 2..=2000",
        ));
    }
    if !(1..=2000).contains(se.azimuths.get_ref()) {
        return Err(s.err(
            "search.azimuths",
            &se.azimuths,
            "must be an integer in 1..=2000",
        ));
    }
    let (a, b) = (
        *se.elevations.get_ref() as f64,
        *se.azimuths.get_ref() as f64,
    );
    let solves = (2.0 + (a - 2.0) * b) * boxes.unwrap_or(0) as f64;
    if solves > limits::MAX_SOLVES {
        return Err(s.err(
            "search.elevations",
            &se.elevations,
            format!(
                "the search would make {solves:.3e} task solves (candidates x boxes), more than the limit of {:.0e}",
                limits::MAX_SOLVES
            ),
        ));
    }
    if let Some(v) = &se.clearance {
        within(s, "search.clearance", v, 0.0, limits::MAX_LENGTH, false)?;
    }
    if let Some(v) = &se.place_zone {
        within(s, "search.place_zone", v, 0.0, limits::MAX_LENGTH, false)?;
    }
    search_cell_keys(s, c)?;
    whole_stack_work(s, c, boxes.unwrap_or(0) as f64)?;
    if let Some(v) = c.compare.as_ref().and_then(|c| c.edge_point.as_ref()) {
        point3(s, "compare.edge_point", v)?;
    }
    planning(s, c.planning.as_ref())?;
    if let Some(p) = &c.planning {
        let ec = "energy_comparison";
        unused(s, "planning.method", &p.method, ec)?;
        unused(s, "planning.check_with_other", &p.check_with_other, ec)?;
        unused(
            s,
            "planning.trapezoid_accel_fraction",
            &p.trapezoid_accel_fraction,
            ec,
        )?;
    }
    simulation(s, c.simulation.as_ref())?;
    torque_validation_only(s, c.simulation.as_ref())
}
