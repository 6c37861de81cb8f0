//! The plain data of a `pick_point_search` scenario (Sec. 4): the stack, the candidate
//! sphere, what the optimum is compared with, and the shared planning and simulation
//! sections.

use crate::experiments::config::{CellSection, PlanningSection, SimulationSection};
use serde::{Deserialize, Serialize};
use toml::Spanned;

/// `[stack]`: where the place points come from, the box stack of Sec. 4.2.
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

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PlaceKind {
    Center,
    Top,
}

/// `[search]`: the candidate pick points (eq. (20)-(22)).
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
    /// Prune the grid stage: stop planning a candidate's boxes once their score is
    /// above the best of a coarse pass (default false: every candidate to the end;
    /// [`super::prune`]).
    #[serde(default)]
    pub prune: Option<bool>,
    /// Clearance kept between the carried box at the pick and the stack's bounding box,
    /// m (default 0.1).
    #[serde(default)]
    pub clearance: Option<Spanned<f64>>,
    /// With a `[cell]`: samples whose tool point lies within this distance of the
    /// task's place point may come closer than the safety distance (not penetrate), m
    /// (default 0.1; see [`super::clearance`]).
    #[serde(default)]
    pub place_zone: Option<Spanned<f64>>,
    /// Palletizing moves (issue 11): the tool rises vertically by `lift` m after the
    /// pick and descends vertically over the last `approach` m to the place (both or
    /// neither; without them a task is one transfer). The grid stage plans without them
    /// (its J_S a lower bound); the certification re-plans with them
    /// ([`super::certify`]).
    #[serde(default)]
    pub lift: Option<Spanned<f64>>,
    #[serde(default)]
    pub approach: Option<Spanned<f64>>,
    /// With a `[cell]`: the conveyor as a solid, `[length, width]` m (`super::clearance`,
    /// `SearchCell::at`): a belt under the carried box at the pick, from the floor up,
    /// running from the candidate radially away from the robot's axis. None: no solid.
    #[serde(default)]
    pub conveyor: Option<Spanned<Vec<f64>>>,
}

/// `[compare]`: what the search's optimum is compared with.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompareSection {
    /// A pick point at the workspace edge (paper: (1.1543, 0.3440, 0.11428) m).
    #[serde(default)]
    pub edge_point: Option<Spanned<Vec<f64>>>,
    /// Measure E_a of the whole stack in the virtual prototype (default true).
    #[serde(default)]
    pub prototype: Option<bool>,
}

/// A pick-point search as its scenario gives it.
#[derive(Debug, Clone)]
pub struct Config {
    pub name: String,
    pub description: String,
    pub stack: StackSection,
    pub search: SearchSection,
    pub planning: Option<PlanningSection>,
    pub compare: Option<CompareSection>,
    pub simulation: Option<SimulationSection>,
    /// `[cell]`: the floor, pallet and obstacles (the stack is `[stack]`); with it, the
    /// optimum is certified clearance-feasible ([`super::clearance`]).
    pub cell: Option<CellSection>,
}

/// The value of a spanned 3-vector (checked to have 3 entries when read).
pub fn vec3(v: &Spanned<Vec<f64>>) -> [f64; 3] {
    let x = v.get_ref();
    [x[0], x[1], x[2]]
}
