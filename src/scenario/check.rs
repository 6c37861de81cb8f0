//! The checks of a scenario's values where they enter: every number finite and in its
//! documented range, every vector of its length, names that can be column names.
//! Each failure names the file, the key and the line.

use super::{ExperimentConfig, Scenario, ScenarioError};
use crate::experiments::config::{EndPoint, PlanningSection, SimulationSection};
use crate::experiments::energy_comparison::config as ec;
use crate::experiments::pick_point::config as pp;
use crate::experiments::torque_validation::config as tv;
use toml::Spanned;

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
        if !(x.is_finite() && x >= 0.0) {
            return Err(s.err("robot.payload_mass", m, format!("{x} kg must be >= 0")));
        }
    }
    match &s.experiment {
        ExperimentConfig::TorqueValidation(c) => torque_validation(s, c),
        ExperimentConfig::EnergyComparison(c) => energy_comparison(s, c),
        ExperimentConfig::PickPointSearch(c) => pick_point(s, c),
    }
}

fn positive(s: &Scenario, key: &str, v: &Spanned<f64>) -> Result<f64, ScenarioError> {
    let x = *v.get_ref();
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(s.err(key, v, format!("{x} must be a positive number")))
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
            if ep.theta4.is_some() {
                return Err(s.err(key, e, "theta4 goes with 'point', not 'joints'"));
            }
        }
        (None, Some(p)) => {
            if p.get_ref().len() != 3 || p.get_ref().iter().any(|x| !x.is_finite()) {
                return Err(s.err(&format!("{key}.point"), p, "give a point [x, y, z] in m"));
            }
        }
        _ => return Err(s.err(key, e, "give exactly one of 'joints' or 'point'")),
    }
    Ok(())
}

fn simulation(s: &Scenario, sim: Option<&SimulationSection>) -> Result<(), ScenarioError> {
    let Some(sim) = sim else { return Ok(()) };
    for (k, v) in [
        ("simulation.output_dt", &sim.output_dt),
        ("simulation.rfcdm_step", &sim.rfcdm_step),
    ] {
        if let Some(v) = v {
            positive(s, k, v)?;
        }
    }
    if let Some(v) = &sim.settle {
        let x = *v.get_ref();
        if !(x.is_finite() && x >= 0.0) {
            return Err(s.err("simulation.settle", v, format!("{x} s must be >= 0")));
        }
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
            None,
            format!(
                "only {used_by} scenarios use it; remove it from this {:?} scenario",
                s.kind
            ),
        ));
    }
    Ok(())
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

fn planning(s: &Scenario, p: Option<&PlanningSection>) -> Result<(), ScenarioError> {
    let Some(p) = p else { return Ok(()) };
    if let Some(v) = &p.jerk_penalty {
        positive(s, "planning.jerk_penalty", v)?;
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

fn torque_validation(s: &Scenario, c: &tv::Config) -> Result<(), ScenarioError> {
    let t = &c.trajectory;
    positive(s, "trajectory.duration", &t.duration)?;
    if let Some(a) = &t.accel_fraction {
        fraction_half(s, "trajectory.accel_fraction", a)?;
    }
    for (key, e) in [("trajectory.start", &t.start), ("trajectory.goal", &t.goal)] {
        endpoint(s, key, e)?;
    }
    simulation(s, c.simulation.as_ref())?;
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
            positive(s, "task.duration", d)?;
        }
        (None, Some(v)) => {
            positive(s, "task.mean_speed", v)?;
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
    Ok(())
}

fn pick_point(s: &Scenario, c: &pp::Config) -> Result<(), ScenarioError> {
    let st = &c.stack;
    let v = st.box_size.get_ref();
    if v.len() != 3 || v.iter().any(|x| !(x.is_finite() && *x > 0.0)) {
        return Err(s.err("stack.box_size", &st.box_size, "give 3 positive sizes (m)"));
    }
    let n = st.counts.get_ref();
    if n.len() != 3 || n.iter().any(|x| !(1..=1000).contains(x)) {
        return Err(s.err("stack.counts", &st.counts, "give 3 counts in 1..=1000"));
    }
    point3(s, "stack.center", &st.center)?;
    if let Some(v) = &st.tool_offset {
        point3(s, "stack.tool_offset", v)?;
    }
    let se = &c.search;
    positive(s, "search.d_min", &se.d_min)?;
    positive(s, "search.mean_speed", &se.mean_speed)?;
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
    if let Some(v) = &se.clearance {
        let x = *v.get_ref();
        if !(x.is_finite() && x >= 0.0) {
            return Err(s.err("search.clearance", v, "must be >= 0 (m)"));
        }
    }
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
