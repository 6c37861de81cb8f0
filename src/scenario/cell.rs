//! The checks of a `[cell]` section where it enters: sizes positive and finite (at most
//! `limits::MAX_LENGTH`), centres finite, a solid either a box or a cylinder, the
//! safety distance and the gap at least 0, the stack's counts and placed boxes in
//! range. Each failure names the file, the key and the line.

use super::check::limits;
use super::{Scenario, ScenarioError};
use crate::experiments::config::{CellSection, CellSolid};
use toml::Spanned;

/// A pick-point search's `[cell]`: its stack is the search's `[stack]` and the
/// conveyor's end is the candidate pick point, so neither may be given here.
pub(super) fn check_search(s: &Scenario, c: &CellSection) -> Result<(), ScenarioError> {
    if let Some(st) = &c.stack {
        return Err(s.err(
            "cell.stack",
            &st.counts,
            "a pick_point_search takes its stack from [stack]: remove [cell.stack]",
        ));
    }
    if let Some(cv) = &c.conveyor {
        return Err(s.err(
            "cell.conveyor",
            &cv.center,
            "a pick_point_search's conveyor ends at the candidate pick point: give it as [search] conveyor = [length, width] (m) and remove [cell.conveyor]",
        ));
    }
    Ok(())
}

pub(super) fn check(s: &Scenario, c: &CellSection) -> Result<(), ScenarioError> {
    length(s, "cell.safety_distance", &c.safety_distance, false)?;
    if let Some(f) = &c.floor {
        let ok = match f.get_ref() {
            toml::Value::Float(x) => x.is_finite() && x.abs() <= limits::MAX_LENGTH,
            toml::Value::Integer(x) => (*x as f64).abs() <= limits::MAX_LENGTH,
            toml::Value::Boolean(false) => true,
            _ => false,
        };
        if !ok {
            return Err(s.err(
                "cell.floor",
                f,
                "give the floor height in m, or false for none",
            ));
        }
    }
    if let Some(p) = &c.pallet {
        solid(s, "cell.pallet", p)?;
    }
    if let Some(p) = &c.conveyor {
        solid(s, "cell.conveyor", p)?;
    }
    for (k, o) in c.obstacle.iter().enumerate() {
        solid(s, &format!("cell.obstacle[{k}]"), o)?;
    }
    if let Some(st) = &c.stack {
        sizes(s, "cell.stack.box_size", &st.box_size)?;
        vec3(s, "cell.stack.center", &st.center)?;
        if let Some(g) = &st.gap {
            length(s, "cell.stack.gap", g, false)?;
        }
        let n = st.counts.get_ref();
        if n.len() != 3 || n.iter().any(|&x| x < 1) {
            return Err(s.err(
                "cell.stack.counts",
                &st.counts,
                "give [nx, ny, layers], each at least 1",
            ));
        }
        let total: i64 = n.iter().map(|&x| x.min(limits::MAX_BOXES)).product();
        if total > limits::MAX_BOXES {
            return Err(s.err(
                "cell.stack.counts",
                &st.counts,
                format!(
                    "{total} boxes, more than the limit of {}",
                    limits::MAX_BOXES
                ),
            ));
        }
        if let Some(p) = &st.placed {
            if !(0..=total).contains(p.get_ref()) {
                return Err(s.err("cell.stack.placed", p, format!("must be in [0, {total}]")));
            }
        }
    }
    Ok(())
}

// a length in [0, MAX_LENGTH], or (0, MAX_LENGTH] when `positive`
fn length(s: &Scenario, key: &str, v: &Spanned<f64>, positive: bool) -> Result<(), ScenarioError> {
    let x = *v.get_ref();
    let low = if positive { x > 0.0 } else { x >= 0.0 };
    if x.is_finite() && low && x <= limits::MAX_LENGTH {
        Ok(())
    } else {
        let b = if positive { "(0" } else { "[0" };
        Err(s.err(
            key,
            v,
            format!("{x} m must be in {b}, {}]", limits::MAX_LENGTH),
        ))
    }
}

fn vec3(s: &Scenario, key: &str, v: &Spanned<Vec<f64>>) -> Result<(), ScenarioError> {
    if v.get_ref().len() != 3 || v.get_ref().iter().any(|x| !x.is_finite()) {
        return Err(s.err(key, v, "give [x, y, z] in m"));
    }
    Ok(())
}

fn sizes(s: &Scenario, key: &str, v: &Spanned<Vec<f64>>) -> Result<(), ScenarioError> {
    let x = v.get_ref();
    let ok = x.len() == 3
        && x.iter()
            .all(|x| x.is_finite() && *x > 0.0 && *x <= limits::MAX_LENGTH);
    if !ok {
        return Err(s.err(
            key,
            v,
            format!(
                "give [x, y, z] in m, each positive and at most {}",
                limits::MAX_LENGTH
            ),
        ));
    }
    Ok(())
}

fn solid(s: &Scenario, key: &str, o: &CellSolid) -> Result<(), ScenarioError> {
    vec3(s, &format!("{key}.center"), &o.center)?;
    if let Some(y) = &o.yaw {
        if !y.get_ref().is_finite() {
            return Err(s.err(&format!("{key}.yaw"), y, "must be finite (rad)"));
        }
    }
    match (&o.size, &o.radius, &o.length) {
        (Some(size), None, None) => sizes(s, &format!("{key}.size"), size),
        (None, Some(r), Some(l)) => {
            length(s, &format!("{key}.radius"), r, true)?;
            length(s, &format!("{key}.length"), l, true)
        }
        _ => Err(s.err(
            &format!("{key}.center"),
            &o.center,
            "give either size = [x, y, z] (a box) or radius and length (an upright cylinder)",
        )),
    }
}
