//! Entity paths of a recording (the table in the [module documentation](super)): the
//! public builders scripts and callers use, and the conversion of a `/`-separated path
//! or a name into a rerun entity path with its validation.

use super::Problem;
use super::{Energy, Quantity};
use rerun::{EntityPath, EntityPathPart};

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
/// `energy/<kind>/<trajectory>`: `energy/signed/<trajectory>` (eq. (23), negative power
/// counted), `energy/positive/<trajectory>` (positive power only) or
/// `energy/grid/<trajectory>` (net grid energy of the drive model).
pub fn energy(kind: Energy, trajectory: &str) -> String {
    format!("energy/{}/{trajectory}", kind.segment())
}
/// `bus_power/<trajectory>`: the DC bus power, W.
pub fn bus_power(trajectory: &str) -> String {
    format!("bus_power/{trajectory}")
}
/// `grid_power/<trajectory>`: the grid power under the drive file's policy, W.
pub fn grid_power(trajectory: &str) -> String {
    format!("grid_power/{trajectory}")
}

/// An entity path from `/`-separated segments, taken literally (no escaping).
pub(super) fn entity(path: &str) -> Result<EntityPath, Problem> {
    let parts: Vec<&str> = path.split('/').collect();
    if path.is_empty() || parts.iter().any(|p| p.is_empty()) {
        return Err(Problem::EmptySegment(path.to_string()));
    }
    Ok(EntityPath::new(
        parts.into_iter().map(EntityPathPart::new).collect(),
    ))
}

/// A name used as one path segment: non-empty, no `/`.
pub(super) fn check_name(name: &str) -> Result<(), Problem> {
    if name.is_empty() || name.contains('/') {
        return Err(Problem::BadName);
    }
    Ok(())
}
