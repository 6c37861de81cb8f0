//! Energy-optimal pick-point search over the box stack, the paper's Sec. 4
//! (eq. (19)-(22)).
//!
//! The stack is a grid of boxes; each box's place point is its centre (the paper's
//! `P_ijk`) or top-face centre, plus a tool offset ([`stack`]). Candidate pick points
//! lie on the sphere of radius `d_min` around the stack centre, `P0 = P_mid + d_min
//! (cos a cos b, cos a sin b, sin a)` (eq. (21)), on the grid of eq. (22): `a`
//! elevations from -pi/2 to pi/2 (each pole once) and `b` azimuths `2 pi (f - 1) / b`
//! (the paper's grid repeats the azimuth 0 = 2 pi; this one does not). [`search`]
//! evaluates the grid, [`refine`] improves the best point, [`compare`] plays the whole
//! stack from it; [`infeasible`] says why a candidate is not feasible; [`table`] is
//! `pick_points.csv`; [`clearance`] certifies the optimum clearance-feasible against a
//! `[cell]`.

pub mod certify;
pub mod clearance;
pub mod compare;
pub mod config;
pub mod infeasible;
pub mod moves;
pub mod prune;
pub mod recording;
pub mod refine;
pub mod report;
pub mod run;
pub mod search;
pub mod stack;
pub mod table;
pub mod warm;

pub use certify::Certification;
pub use clearance::Mode as ClearanceMode;
pub use compare::StackComparison;
pub use config::Config;
pub use run::{Job, context, run, stack_and_places};
pub use search::{CHECK_POINTS, Candidate, Context, TaskResult, best};
pub use stack::{Grid, Stack, StackBox};
pub use table::{candidates_csv, parse_candidates_csv};

/// Yaw of the boxes (rad about the vertical, world frame) on the conveyor and in the
/// stack: the stack's grid is the world's axes, and the conveyor delivers the boxes
/// with their edges along them. Every task keeps it: theta4 = GRID_YAW - theta1 along
/// the motion (`RobotModel::palletizer_keeping_yaw`).
pub const GRID_YAW: f64 = 0.0;

use super::config::Robot;
use super::{Experiment, OutputFile, RunError, Verdict};
use crate::dynamics::core::CoreKind;
use crate::recording::RecordingInput;
use serde::Serialize;

/// What a pick-point search produced.
#[derive(Debug, Clone, Serialize)]
pub struct SearchOutcome {
    pub scenario: String,
    pub description: String,
    pub stack: Stack,
    pub boxes: usize,
    pub grid: Grid,
    pub mean_speed: f64,
    pub boundary: String,
    pub core: CoreKind,
    /// What every task's plan minimises, and so what the candidates are ranked by.
    pub objective: crate::experiments::config::ObjectiveKind,
    pub tool_frame: String,
    pub shard: (usize, usize),
    pub complete_rows: Vec<usize>,
    pub interrupted: bool,
    #[serde(skip)]
    pub candidates: Vec<Candidate>,
    pub feasible_candidates: usize,
    pub grid_best: Option<Candidate>,
    pub refined: Option<Candidate>,
    pub refine_evaluations: usize,
    pub edge: Option<Candidate>,
    pub worst_feasible: Option<Candidate>,
    pub comparison: Option<StackComparison>,
    /// With a `[cell]` and a complete search: the clearance check.
    pub certification: Option<Certification>,
    pub search_wall_s: f64,
    /// Task solves of the grid stage (the coarse pass not included).
    pub solves: usize,
    /// The grid stage's pruning (`[search] prune`): its bound and coarse pass.
    pub prune: Option<search::Prune>,
    pub us_per_solve: f64,
    pub threads: usize,
}

impl SearchOutcome {
    /// A complete, unsharded, uninterrupted search.
    pub fn complete(&self) -> bool {
        self.shard.1 == 1 && !self.interrupted && self.complete_rows.len() == self.grid.elevations
    }
}

impl Experiment for SearchOutcome {
    fn scenario(&self) -> &str {
        &self.scenario
    }
    fn report(&self) -> String {
        report::text(self)
    }
    fn summary_json(&self) -> Result<String, serde_json::Error> {
        serde_json::to_string_pretty(self)
    }
    fn tables(&self) -> Result<Vec<OutputFile>, crate::csv::CsvError> {
        Ok(vec![OutputFile {
            name: "pick_points.csv",
            text: candidates_csv(&self.candidates),
        }])
    }
    fn recording<'d>(
        &self,
        robot: &'d Robot,
        report: &str,
    ) -> Result<Option<RecordingInput<'d>>, RunError> {
        if !self.complete() {
            return Ok(None);
        }
        Ok(Some(recording::input(&robot.desc, self, report)))
    }
    /// Partial when interrupted; Violated when a complete search finds no feasible
    /// pick point (a result, not bad input); else Pass.
    fn verdict(&self) -> Verdict {
        if self.interrupted {
            Verdict::Partial
        } else {
            Verdict::of_bounds(!(self.complete() && self.feasible_candidates == 0))
        }
    }
}
