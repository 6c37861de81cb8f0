//! Energy-optimal pick-point search over the box stack, the paper's Sec. 4
//! (equations (19)-(22)).
//!
//! The stack is a grid of boxes; each box's place point is its centre (the paper's
//! `P_ijk`) or top-face centre, plus a tool offset. Candidate pick points lie on the
//! sphere of radius `d_min` around the stack centre, `P0 = P_mid + d_min (cos a cos b,
//! cos a sin b, sin a)` (equation (21)), on the grid of equation (22): `a` elevations
//! from -pi/2 to pi/2 (each pole once) and `b` azimuths `2 pi (f - 1) / b` (the paper's
//! grid repeats the azimuth 0 = 2 pi; this one does not). For every candidate, every
//! box's task is planned energy-optimally (direct method, warm-started from the
//! neighbouring candidate of the same elevation row) in `t_f = d / v_mean,max`
//! (equation (11)); `J_S` and `E_S` sum J and E over the stack (equation (19)). A
//! candidate inside the stack, unreachable, outside the joint or torque limits on any
//! task, or whose solve fails is infeasible with the reason, never dropped.
//!
//! Rows of the grid are independent units of work (a row always starts cold), so the
//! result is the same for any number of threads and for any split into shards
//! (`--shard K/N` takes the rows `e` with `e % N == K - 1`).

use crate::energy_optimal::direct::{self, BasisTrajectory, DirectOptions};
use crate::energy_optimal::{Boundary, PlanError, PlanningModel, Problem, RobotModel};
use crate::kinematics::PalletizerKinematics;
use crate::scenario::PlaceKind;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::sync::atomic::{AtomicBool, Ordering};

/// The box stack.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Stack {
    /// Box size, m.
    pub box_size: [f64; 3],
    /// Boxes along x, along y, layers.
    pub counts: [usize; 3],
    /// Stack centre, m.
    pub center: [f64; 3],
    pub place: PlaceKind,
    /// Added to every place point, m.
    pub tool_offset: [f64; 3],
}

/// One box: its indices (1-based, as in the paper) and centre.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StackBox {
    pub index: [usize; 3],
    pub center: [f64; 3],
    pub place: [f64; 3],
}

impl Stack {
    /// The boxes, x fastest then y then layer. For the paper's stack this is
    /// `(0.8 + 0.35 i, -0.35 + 0.35 j, -0.1 + 0.2 k)` with i in 1..=3, j in 0..=2,
    /// k in 1..=10 (NOTES.md).
    pub fn boxes(&self) -> Vec<StackBox> {
        let mut out = Vec::new();
        for k in 0..self.counts[2] {
            for j in 0..self.counts[1] {
                for i in 0..self.counts[0] {
                    let idx = [i, j, k];
                    let mut c = [0.0; 3];
                    for a in 0..3 {
                        c[a] = self.center[a]
                            + (idx[a] as f64 - (self.counts[a] as f64 - 1.0) / 2.0)
                                * self.box_size[a];
                    }
                    let mut p = c;
                    if self.place == PlaceKind::Top {
                        p[2] += self.box_size[2] / 2.0;
                    }
                    for a in 0..3 {
                        p[a] += self.tool_offset[a];
                    }
                    out.push(StackBox {
                        index: [i + 1, j + 1, k + 1],
                        center: c,
                        place: p,
                    });
                }
            }
        }
        out
    }

    /// Axis-aligned bounding box (min, max), m.
    pub fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        let mut lo = [0.0; 3];
        let mut hi = [0.0; 3];
        for a in 0..3 {
            let half = self.counts[a] as f64 * self.box_size[a] / 2.0;
            lo[a] = self.center[a] - half;
            hi[a] = self.center[a] + half;
        }
        (lo, hi)
    }
}

/// The candidate grid of equation (22).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Grid {
    pub elevations: usize,
    pub azimuths: usize,
    pub d_min: f64,
}

impl Grid {
    /// Elevation of row e (0-based), rad.
    pub fn alpha(&self, e: usize) -> f64 {
        -PI / 2.0 + e as f64 * PI / (self.elevations - 1) as f64
    }
    /// Azimuth of column f (0-based), rad.
    pub fn beta(&self, f: usize) -> f64 {
        2.0 * PI * f as f64 / self.azimuths as f64
    }
    /// Columns of row e: one at the poles.
    pub fn columns(&self, e: usize) -> usize {
        if e == 0 || e + 1 == self.elevations {
            1
        } else {
            self.azimuths
        }
    }
    pub fn len(&self) -> usize {
        (0..self.elevations).map(|e| self.columns(e)).sum()
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Pick point for (alpha, beta) around `center` (eq. (21)).
    pub fn point(&self, center: [f64; 3], alpha: f64, beta: f64) -> [f64; 3] {
        let d = self.d_min;
        [
            center[0] + d * alpha.cos() * beta.cos(),
            center[1] + d * alpha.cos() * beta.sin(),
            center[2] + d * alpha.sin(),
        ]
    }
}

/// The result of one candidate pick point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    /// Grid indices (0-based); refined points carry usize::MAX.
    pub e: usize,
    pub f: usize,
    pub alpha: f64,
    pub beta: f64,
    pub point: [f64; 3],
    pub feasible: bool,
    /// Why it is infeasible (empty when feasible).
    pub reason: String,
    /// Sum of J over the stack, N²·m²·s (NaN when infeasible).
    pub j_s: f64,
    /// Sum of E over the stack, J (NaN when infeasible).
    pub e_s: f64,
    /// Largest |T_m| / limit over all tasks and joints 1-3.
    pub worst_torque_ratio: f64,
}

/// Everything a candidate evaluation needs.
pub struct Context<'a> {
    pub model: &'a RobotModel<'a>,
    pub kin: &'a PalletizerKinematics,
    pub stack: Stack,
    pub boxes: Vec<StackBox>,
    /// IK of every place point.
    pub box_theta: Vec<[f64; 4]>,
    pub grid: Grid,
    pub mean_speed: f64,
    pub boundary: Boundary,
    pub limits: Option<Vec<f64>>,
    pub options: DirectOptions,
    pub clearance: f64,
    /// Joint limits of joints 1-3 (lower, upper), rad.
    pub joint_limits: Vec<(f64, f64)>,
}

/// Points along a task where limits and E are evaluated.
pub const CHECK_POINTS: usize = 100;

/// Per-task outcome.
#[derive(Debug, Clone)]
pub struct TaskResult {
    pub traj: BasisTrajectory,
    pub j: f64,
    pub e: f64,
    pub peak: [f64; 3],
}

impl Context<'_> {
    /// Plan one task from pick angles to box b, warm-started from `warm` coefficients.
    pub fn task(
        &self,
        pick: &[f64; 4],
        b: usize,
        warm: Option<&[f64]>,
    ) -> Result<TaskResult, String> {
        let goal = self.box_theta[b];
        let pp = self.kin.tool_position(pick);
        let gp = self.boxes[b].place;
        let d = ((0..3).map(|i| (pp[i] - gp[i]).powi(2)).sum::<f64>()).sqrt();
        let duration = d / self.mean_speed;
        let ix = self.boxes[b].index;
        let p = Problem {
            model: self.model,
            start: pick[..3].to_vec(),
            goal: goal[..3].to_vec(),
            duration,
            boundary: self.boundary,
            torque_limits: self.limits.clone(),
        };
        let c = direct::solve_coefficients(&p, &self.options, warm).map_err(|e| match e {
            PlanError::LimitsInfeasible {
                joint,
                needed,
                limit,
            } => {
                format!("box {ix:?}: torque limit of joint {joint} ({needed:.1} > {limit:.1} N m)")
            }
            e => format!("box {ix:?}: {e}"),
        })?;
        // joint limits, torque peaks and E at uniform points (trapezoidal rule for E)
        let n = 3;
        let mut st = vec![[0.0; 4]; n];
        let mut s = self.model.scratch::<f64>();
        let mut t = vec![0.0; n];
        let mut peak = [0.0f64; 3];
        let mut e = 0.0;
        let h = duration / CHECK_POINTS as f64;
        for i in 0..=CHECK_POINTS {
            let ti = i as f64 * h;
            c.traj.state(ti, &mut st);
            let q = [st[0][0], st[1][0], st[2][0]];
            let dq = [st[0][1], st[1][1], st[2][1]];
            let ddq = [st[0][2], st[1][2], st[2][2]];
            for k in 0..n {
                let (lo, hi) = self.joint_limits[k];
                if q[k] < lo - 1e-9 || q[k] > hi + 1e-9 {
                    return Err(format!(
                        "box {ix:?}: joint {} leaves its range ({:.3} rad at t = {ti:.3} s)",
                        k + 1,
                        q[k]
                    ));
                }
            }
            let full = [q[0], q[1], q[2], pick[3]];
            if let Err((name, v, _, _)) = self.kin.check_combined(&full) {
                return Err(format!(
                    "box {ix:?}: {name} violated ({v:.3} rad at t = {ti:.3} s)"
                ));
            }
            self.model.motor_torques(&mut s, &q, &dq, &ddq, &mut t);
            let w = if i == 0 || i == CHECK_POINTS {
                0.5 * h
            } else {
                h
            };
            for k in 0..n {
                peak[k] = peak[k].max(t[k].abs());
                e += w * (t[k] * self.model.motor_speed(k, dq[k])).abs();
            }
        }
        // the solver enforces the limits at its own check points (penalty, converged to
        // well within 1 %); a peak more than 1 % over the limit here is a violation
        if let Some(l) = &self.limits {
            for k in 0..n {
                if peak[k] > 1.01 * l[k] {
                    return Err(format!(
                        "box {ix:?}: torque limit of joint {} ({:.1} > {:.1} N m)",
                        k + 1,
                        peak[k],
                        l[k]
                    ));
                }
            }
        }
        Ok(TaskResult {
            traj: c.traj,
            j: c.j,
            e,
            peak,
        })
    }

    /// Evaluate a pick point over the whole stack. `warm[b]` holds (and receives) the
    /// coefficients of box b's last solution for warm starts.
    pub fn evaluate(
        &self,
        point: [f64; 3],
        warm: &mut [Option<Vec<f64>>],
    ) -> Result<(f64, f64, f64), String> {
        let (lo, hi) = self.stack.bounds();
        let c = self.clearance;
        if (0..3).all(|a| point[a] > lo[a] - c && point[a] < hi[a] + c) {
            return Err(format!("inside the stack (clearance {c} m)"));
        }
        let pick = self.kin.inverse(point, 0.0).map_err(|e| e.to_string())?;
        let (mut js, mut es, mut worst) = (0.0, 0.0, 0.0f64);
        for b in 0..self.boxes.len() {
            let r = self.task(&pick, b, warm[b].as_deref())?;
            js += r.j;
            es += r.e;
            if let Some(l) = &self.limits {
                for k in 0..3 {
                    worst = worst.max(r.peak[k] / l[k]);
                }
            }
            warm[b] = Some(r.traj.coeffs);
        }
        Ok((js, es, worst))
    }

    fn candidate(
        &self,
        e: usize,
        f: usize,
        alpha: f64,
        beta: f64,
        warm: &mut [Option<Vec<f64>>],
    ) -> Candidate {
        let point = self.grid.point(self.stack.center, alpha, beta);
        match self.evaluate(point, warm) {
            Ok((j_s, e_s, w)) => Candidate {
                e,
                f,
                alpha,
                beta,
                point,
                feasible: true,
                reason: String::new(),
                j_s,
                e_s,
                worst_torque_ratio: w,
            },
            Err(reason) => {
                // a failed candidate leaves no warm start behind
                warm.iter_mut().for_each(|w| *w = None);
                Candidate {
                    e,
                    f,
                    alpha,
                    beta,
                    point,
                    feasible: false,
                    reason,
                    j_s: f64::NAN,
                    e_s: f64::NAN,
                    worst_torque_ratio: f64::NAN,
                }
            }
        }
    }

    /// One elevation row, cold start at its first column.
    pub fn row(
        &self,
        e: usize,
        stop: &AtomicBool,
        done: &(dyn Fn(usize) + Sync),
    ) -> Option<Vec<Candidate>> {
        let mut warm: Vec<Option<Vec<f64>>> = vec![None; self.boxes.len()];
        let alpha = self.grid.alpha(e);
        let mut out = Vec::with_capacity(self.grid.columns(e));
        for f in 0..self.grid.columns(e) {
            if stop.load(Ordering::Relaxed) {
                return None;
            }
            out.push(self.candidate(e, f, alpha, self.grid.beta(f), &mut warm));
            done(self.boxes.len());
        }
        Some(out)
    }

    /// Evaluate the rows of a shard (`shard = (k, n)`: rows with e % n == k), in
    /// parallel; rows interrupted by `stop` are left out (the result says which rows
    /// are complete).
    pub fn search(
        &self,
        shard: (usize, usize),
        stop: &AtomicBool,
        done: &(dyn Fn(usize) + Sync),
    ) -> (Vec<Candidate>, Vec<usize>) {
        let rows: Vec<usize> = (0..self.grid.elevations)
            .filter(|e| e % shard.1 == shard.0)
            .collect();
        let results: Vec<(usize, Option<Vec<Candidate>>)> = rows
            .par_iter()
            .map(|&e| (e, self.row(e, stop, done)))
            .collect();
        let mut cands = Vec::new();
        let mut complete = Vec::new();
        for (e, r) in results {
            if let Some(r) = r {
                complete.push(e);
                cands.extend(r);
            }
        }
        (cands, complete)
    }

    /// Continuous refinement of (alpha, beta) from a grid point: Nelder-Mead on J_S
    /// (infeasible points count as +infinity), at most `max_eval` evaluations.
    pub fn refine(&self, start: &Candidate, max_eval: usize) -> (Candidate, usize) {
        let mut warm: Vec<Option<Vec<f64>>> = vec![None; self.boxes.len()];
        let evals = std::cell::Cell::new(0usize);
        let da = PI / (self.grid.elevations - 1) as f64;
        let db = 2.0 * PI / self.grid.azimuths as f64;
        let mut best = start.clone();
        let f = |x: [f64; 2], warm: &mut Vec<Option<Vec<f64>>>, best: &mut Candidate| -> f64 {
            evals.set(evals.get() + 1);
            let a = x[0].clamp(-PI / 2.0, PI / 2.0);
            let c = self.candidate(usize::MAX, usize::MAX, a, x[1], warm);
            let v = if c.feasible { c.j_s } else { f64::INFINITY };
            if c.feasible && c.j_s < best.j_s {
                *best = c;
            }
            v
        };
        let mut simplex = [
            [start.alpha, start.beta],
            [start.alpha + 0.5 * da, start.beta],
            [start.alpha, start.beta + 0.5 * db],
        ];
        let mut vals = [start.j_s, 0.0, 0.0];
        vals[1] = f(simplex[1], &mut warm, &mut best);
        vals[2] = f(simplex[2], &mut warm, &mut best);
        while evals.get() < max_eval {
            // order
            let mut idx = [0, 1, 2];
            idx.sort_by(|&a, &b| {
                vals[a]
                    .partial_cmp(&vals[b])
                    .unwrap_or(std::cmp::Ordering::Equal)
            });
            let (b, m, w) = (idx[0], idx[1], idx[2]);
            let size = (0..3)
                .map(|i| {
                    ((simplex[i][0] - simplex[b][0]).powi(2)
                        + (simplex[i][1] - simplex[b][1]).powi(2))
                    .sqrt()
                })
                .fold(0.0, f64::max);
            if size < 1e-4 {
                break;
            }
            let c = [
                0.5 * (simplex[b][0] + simplex[m][0]),
                0.5 * (simplex[b][1] + simplex[m][1]),
            ];
            let refl = [2.0 * c[0] - simplex[w][0], 2.0 * c[1] - simplex[w][1]];
            let fr = f(refl, &mut warm, &mut best);
            if fr < vals[b] {
                let exp = [
                    3.0 * c[0] - 2.0 * simplex[w][0],
                    3.0 * c[1] - 2.0 * simplex[w][1],
                ];
                let fe = f(exp, &mut warm, &mut best);
                if fe < fr {
                    simplex[w] = exp;
                    vals[w] = fe;
                } else {
                    simplex[w] = refl;
                    vals[w] = fr;
                }
            } else if fr < vals[m] {
                simplex[w] = refl;
                vals[w] = fr;
            } else {
                let con = [0.5 * (c[0] + simplex[w][0]), 0.5 * (c[1] + simplex[w][1])];
                let fc = f(con, &mut warm, &mut best);
                if fc < vals[w] {
                    simplex[w] = con;
                    vals[w] = fc;
                } else {
                    // shrink towards the best
                    for i in [m, w] {
                        simplex[i] = [
                            0.5 * (simplex[i][0] + simplex[b][0]),
                            0.5 * (simplex[i][1] + simplex[b][1]),
                        ];
                        vals[i] = f(simplex[i], &mut warm, &mut best);
                    }
                }
            }
        }
        (best, evals.get())
    }
}

/// A short category of an infeasibility reason, for summaries.
pub fn reason_category(reason: &str) -> &'static str {
    // first match wins, in this order
    const CATEGORIES: [(&[&str], &str); 8] = [
        (
            &["inside the stack"],
            "pick point inside the stack (or its clearance)",
        ),
        (&["singular"], "pick point at the singular full reach"),
        (&["unreachable"], "pick point out of reach"),
        (&["on the waist axis"], "pick point on the waist axis"),
        (&["torque limit"], "a task exceeds a motor torque limit"),
        (&["leaves its range"], "a task leaves a joint's range"),
        (
            &["outside its limits"],
            "pick point outside the joint limits",
        ),
        (
            &["combined limit", "violated"],
            "parallelogram limit (theta3 - theta2)",
        ),
    ];
    let r = reason.to_lowercase();
    CATEGORIES
        .iter()
        .find(|(needles, _)| needles.iter().any(|n| r.contains(n)))
        .map_or("solver failure", |(_, category)| category)
}

/// The best feasible candidate (smallest J_S; ties by grid order).
pub fn best(cands: &[Candidate]) -> Option<&Candidate> {
    cands.iter().filter(|c| c.feasible).min_by(|a, b| {
        a.j_s
            .partial_cmp(&b.j_s)
            .unwrap_or(std::cmp::Ordering::Equal)
            .then((a.e, a.f).cmp(&(b.e, b.f)))
    })
}

// ---------------------------------------------------------------------------------
// The scenario run.

use crate::energy_comparison::{WithHeld, play_servo};
use crate::energy_optimal::energy_metrics;
use crate::rdm::Rdm;
use crate::rigid_core::{CoreKind, RigidCore};
use crate::scenario::{Scenario, ScenarioError};
use crate::trajectory::{Poly7, Trajectory};
use crate::validation::RunError;

/// Whole-stack comparison from the optimal pick point: energy-optimal against
/// 7th-degree polynomial trajectories, model and virtual prototype.
#[derive(Debug, Clone, Serialize)]
pub struct StackComparison {
    pub pick_point: [f64; 3],
    pub optimal_j_s: f64,
    pub optimal_e_s: f64,
    pub poly7_j_s: f64,
    pub poly7_e_s: f64,
    /// E_a summed over the stack in the prototype (signed, positive only), J.
    pub optimal_ea_signed: Option<f64>,
    pub optimal_ea_positive: Option<f64>,
    pub poly7_ea_signed: Option<f64>,
    pub poly7_ea_positive: Option<f64>,
    /// The energy-optimal task trajectories from the optimum, box by box (joints 1-3;
    /// joint 4 at 0), for playback.
    #[serde(skip)]
    pub tasks: Vec<BasisTrajectory>,
}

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
    pub search_wall_s: f64,
    pub solves: usize,
    pub us_per_solve: f64,
    pub threads: usize,
}

impl SearchOutcome {
    /// A complete, unsharded, uninterrupted search.
    pub fn complete(&self) -> bool {
        self.shard.1 == 1 && !self.interrupted && self.complete_rows.len() == self.grid.elevations
    }
}

fn vec3(v: &toml::Spanned<Vec<f64>>) -> [f64; 3] {
    let x = v.get_ref();
    [x[0], x[1], x[2]]
}

/// Run a pick-point search. `shard = (k, n)` (0-based k) evaluates part of the grid;
/// `merged`: candidates read from shard outputs (the search itself is skipped).
/// `done(tasks)` reports progress; `stop` interrupts (complete rows are kept).
pub fn run(
    scn: &Scenario,
    shard: (usize, usize),
    merged: Option<Vec<Candidate>>,
    stop: &AtomicBool,
    done: &(dyn Fn(usize) + Sync),
) -> Result<SearchOutcome, RunError> {
    let setup = scn.load_robot()?;
    let st = scn.raw.stack.as_ref().expect("checked");
    let se = scn.raw.search.as_ref().expect("checked");
    let stack = Stack {
        box_size: vec3(&st.box_size),
        counts: {
            let c = st.counts.get_ref();
            [c[0] as usize, c[1] as usize, c[2] as usize]
        },
        center: vec3(&st.center),
        place: st.place.unwrap_or(PlaceKind::Center),
        tool_offset: st.tool_offset.as_ref().map(vec3).unwrap_or([0.0; 3]),
    };
    let boxes = stack.boxes();
    let mut box_theta = Vec::with_capacity(boxes.len());
    let mut bad = Vec::new();
    for b in &boxes {
        match setup.kin.inverse(b.place, 0.0) {
            Ok(t) => box_theta.push(t),
            Err(e) => bad.push(format!("box {:?}: {e}", b.index)),
        }
    }
    if !bad.is_empty() {
        return Err(ScenarioError::Value {
            file: scn.file.clone(),
            line: crate::scenario::line_of(&scn.text, st.center.span().start),
            key: "stack".into(),
            message: format!(
                "{} of {} place points cannot be reached from any pick point (tool frame '{}'): {}",
                bad.len(),
                boxes.len(),
                setup.kin.tool,
                bad.join("; ")
            ),
        }
        .into());
    }
    let model_err = |m: String| RunError::Model {
        file: scn.file.clone(),
        message: m,
    };
    let core_kind = scn.planning_core();
    let rdm = Rdm::new(&setup.desc).map_err(|e| model_err(e.to_string()))?;
    let core = RigidCore::new(core_kind, rdm.clone())
        .map_err(|e| model_err(e.to_string()))?
        .reduced()
        .map_err(|e| model_err(e.to_string()))?;
    let model = RobotModel::palletizer(&core, &setup.drives, 0.0);
    let boundary = scn.planning_boundary(1e-2);
    let use_limits = scn.planning_torque_limits();
    let limits: Vec<f64> = setup.drives.drives[..3]
        .iter()
        .map(|d| d.torque_limit)
        .collect();
    let basis = scn.planning_basis(8);
    let grid = Grid {
        elevations: *se.elevations.get_ref() as usize,
        azimuths: *se.azimuths.get_ref() as usize,
        d_min: *se.d_min.get_ref(),
    };
    let ctx = Context {
        model: &model,
        kin: &setup.kin,
        stack: stack.clone(),
        boxes: boxes.clone(),
        box_theta,
        grid,
        mean_speed: *se.mean_speed.get_ref(),
        boundary,
        limits: if use_limits {
            Some(limits.clone())
        } else {
            None
        },
        options: DirectOptions {
            basis,
            // 2 nb Gauss points: J within 1e-7 of 3 nb points (measured)
            quadrature: 2 * basis,
            max_iterations: 40,
            // relative decrease of the objective at which LM stops: J to about 1e-7
            tolerance: 1e-8,
            limit_points: CHECK_POINTS,
            output_dt: 1e-3,
        },
        clearance: se.clearance.as_ref().map(|v| *v.get_ref()).unwrap_or(0.1),
        joint_limits: (0..3)
            .map(|k| (setup.kin.lower[k], setup.kin.upper[k]))
            .collect(),
    };
    let t0 = std::time::Instant::now();
    let (mut candidates, complete_rows) = match merged {
        Some(c) => {
            let rows: std::collections::BTreeSet<usize> = c.iter().map(|x| x.e).collect();
            (c, rows.into_iter().collect())
        }
        None => ctx.search(shard, stop, done),
    };
    candidates.sort_by_key(|c| (c.e, c.f));
    let search_wall = t0.elapsed().as_secs_f64();
    let solves = candidates.iter().filter(|c| c.feasible).count() * boxes.len();
    let interrupted = stop.load(Ordering::Relaxed);
    let mut out = SearchOutcome {
        scenario: scn.name().to_string(),
        description: scn.raw.description.clone().unwrap_or_default(),
        stack,
        boxes: boxes.len(),
        grid,
        mean_speed: ctx.mean_speed,
        boundary: boundary.label(),
        core: core_kind,
        tool_frame: setup.kin.tool.clone(),
        shard,
        complete_rows,
        interrupted,
        feasible_candidates: candidates.iter().filter(|c| c.feasible).count(),
        grid_best: best(&candidates).cloned(),
        candidates,
        refined: None,
        refine_evaluations: 0,
        edge: None,
        worst_feasible: None,
        comparison: None,
        search_wall_s: search_wall,
        solves,
        us_per_solve: if solves > 0 {
            search_wall * 1e6 / solves as f64
        } else {
            f64::NAN
        },
        threads: rayon::current_num_threads(),
    };
    out.worst_feasible = out
        .candidates
        .iter()
        .filter(|c| c.feasible)
        .max_by(|a, b| {
            a.j_s
                .partial_cmp(&b.j_s)
                .unwrap_or(std::cmp::Ordering::Equal)
        })
        .cloned();
    if !out.complete() {
        return Ok(out);
    }
    // continuous refinement of the best grid point
    let refined = match (&out.grid_best, se.refine.unwrap_or(true)) {
        (Some(b), true) => {
            let (r, n) = ctx.refine(b, 40);
            out.refine_evaluations = n;
            Some(r)
        }
        (Some(b), false) => Some(b.clone()),
        (None, _) => None,
    };
    out.refined = refined.clone();
    // the workspace-edge comparison point
    if let Some(p) = scn.raw.compare.as_ref().and_then(|c| c.edge_point.as_ref()) {
        let point = vec3(p);
        let mut warm = vec![None; boxes.len()];
        out.edge = Some(match ctx.evaluate(point, &mut warm) {
            Ok((j_s, e_s, w)) => Candidate {
                e: usize::MAX,
                f: usize::MAX,
                alpha: f64::NAN,
                beta: f64::NAN,
                point,
                feasible: true,
                reason: String::new(),
                j_s,
                e_s,
                worst_torque_ratio: w,
            },
            Err(reason) => Candidate {
                e: usize::MAX,
                f: usize::MAX,
                alpha: f64::NAN,
                beta: f64::NAN,
                point,
                feasible: false,
                reason,
                j_s: f64::NAN,
                e_s: f64::NAN,
                worst_torque_ratio: f64::NAN,
            },
        });
    }
    // whole stack from the optimum: energy-optimal against poly7
    if let Some(r) = &refined {
        let pick = setup
            .kin
            .inverse(r.point, 0.0)
            .map_err(|e| model_err(e.to_string()))?;
        let mut tasks = Vec::new();
        let mut warm: Option<Vec<f64>> = None;
        for b in 0..boxes.len() {
            let t = ctx.task(&pick, b, warm.as_deref()).map_err(model_err)?;
            warm = Some(t.traj.coeffs.clone());
            tasks.push(t);
        }
        let (mut pj, mut pe) = (0.0, 0.0);
        let mut p7s = Vec::new();
        for (b, t) in tasks.iter().enumerate() {
            let goal = ctx.box_theta[b];
            let p7 = Poly7::new(&pick, &goal, t.traj.poly7.duration)
                .map_err(|e| model_err(e.to_string()))?;
            let (j, e, _) = energy_metrics(&model, &p7, 1e-3);
            pj += j;
            pe += e;
            p7s.push(p7);
        }
        let mut cmp = StackComparison {
            pick_point: r.point,
            optimal_j_s: tasks.iter().map(|t| t.j).sum(),
            optimal_e_s: tasks.iter().map(|t| t.e).sum(),
            poly7_j_s: pj,
            poly7_e_s: pe,
            optimal_ea_signed: None,
            optimal_ea_positive: None,
            poly7_ea_signed: None,
            poly7_ea_positive: None,
            tasks: tasks.iter().map(|t| t.traj.clone()).collect(),
        };
        if scn
            .raw
            .compare
            .as_ref()
            .and_then(|c| c.prototype)
            .unwrap_or(true)
        {
            let mut settings = crate::validation::vpm_settings(scn);
            settings.friction = scn
                .raw
                .simulation
                .as_ref()
                .and_then(|s| s.friction)
                .unwrap_or(true);
            let settle = 0.1;
            let play = |plan: &dyn Trajectory| -> Result<(f64, f64), RunError> {
                let rec = play_servo(
                    plan,
                    &setup.desc,
                    &setup.drives,
                    &rdm,
                    &setup.drives,
                    &settings,
                    settle,
                )
                .map_err(|e| RunError::Vpm {
                    file: scn.file.clone(),
                    source: e,
                })?;
                Ok((rec.summary.energy_signed, rec.summary.energy_positive))
            };
            let opt: Vec<WithHeld> = tasks
                .iter()
                .map(|t| WithHeld {
                    inner: t.traj.sample("energy_optimal", 1e-3),
                    held: vec![0.0],
                })
                .collect();
            let ro: Result<Vec<(f64, f64)>, RunError> = opt.par_iter().map(|t| play(t)).collect();
            let rp: Result<Vec<(f64, f64)>, RunError> = p7s.par_iter().map(|t| play(t)).collect();
            let (ro, rp) = (ro?, rp?);
            cmp.optimal_ea_signed = Some(ro.iter().map(|x| x.0).sum());
            cmp.optimal_ea_positive = Some(ro.iter().map(|x| x.1).sum());
            cmp.poly7_ea_signed = Some(rp.iter().map(|x| x.0).sum());
            cmp.poly7_ea_positive = Some(rp.iter().map(|x| x.1).sum());
        }
        out.comparison = Some(cmp);
    }
    Ok(out)
}

/// `pick_points.csv` text.
pub fn candidates_csv(c: &[Candidate]) -> String {
    let mut s = String::from("e,f,alpha,beta,x,y,z,feasible,reason,J_S,E_S,worst_torque_ratio\n");
    for x in c {
        let reason = x.reason.replace('"', "'");
        s.push_str(&format!(
            "{},{},{},{},{},{},{},{},\"{}\",{},{},{}\n",
            x.e,
            x.f,
            x.alpha,
            x.beta,
            x.point[0],
            x.point[1],
            x.point[2],
            x.feasible,
            reason,
            x.j_s,
            x.e_s,
            x.worst_torque_ratio
        ));
    }
    s
}

/// Parse `pick_points.csv` (as written by [`candidates_csv`]); errors name the line.
pub fn parse_candidates_csv(text: &str, file: &str) -> Result<Vec<Candidate>, String> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let bad = |what: &str| format!("{file}:{}: {what}", i + 1);
        // the reason is the only quoted field
        let q1 = line.find('"').ok_or_else(|| bad("missing quoted reason"))?;
        let q2 = line[q1 + 1..]
            .find('"')
            .map(|p| p + q1 + 1)
            .ok_or_else(|| bad("unterminated reason"))?;
        let head: Vec<&str> = line[..q1].trim_end_matches(',').split(',').collect();
        let tail: Vec<&str> = line[q2 + 1..].trim_start_matches(',').split(',').collect();
        if head.len() != 8 || tail.len() != 3 {
            return Err(bad("expected 12 columns"));
        }
        let num = |s: &str| {
            s.trim()
                .parse::<f64>()
                .map_err(|_| bad(&format!("not a number: '{s}'")))
        };
        let int = |s: &str| {
            s.trim()
                .parse::<usize>()
                .map_err(|_| bad(&format!("not an index: '{s}'")))
        };
        out.push(Candidate {
            e: int(head[0])?,
            f: int(head[1])?,
            alpha: num(head[2])?,
            beta: num(head[3])?,
            point: [num(head[4])?, num(head[5])?, num(head[6])?],
            feasible: head[7].trim() == "true",
            reason: line[q1 + 1..q2].to_string(),
            j_s: num(tail[0])?,
            e_s: num(tail[1])?,
            worst_torque_ratio: num(tail[2])?,
        });
    }
    Ok(out)
}
