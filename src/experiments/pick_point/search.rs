//! The search over the candidate grid (Sec. 4, eq. (19)-(22)): for every candidate,
//! every box's task is planned energy-optimally (direct method, warm-started from the
//! neighbouring candidates of the same elevation row, `super::warm`) in `t_f = d / v_mean,max`
//! (eq. (11)); `J_S` and `E_S` sum J and E over the stack (eq. (19)), `E_grid,S` the
//! model's grid energy (drive file's policy). The objective ([`Objective`]) is J
//! (eq. (10), the paper's) or the grid energy (the direct method's grid objective under
//! the drive limits); a candidate's `score` is its sum over the stack, and the search
//! ranks by it. A candidate
//! whose carried box is inside the stack, unreachable, outside the joint or torque limits on any task, or
//! whose solve fails (including a solve that does not converge: "no convergence,
//! residual r") is infeasible with the reason, never dropped.
//!
//! Rows of the grid are independent units of work (a row always starts cold), so the
//! result is the same for any number of threads and for any split into shards
//! (`--shard K/N` takes the rows `e` with `e % N == K - 1`).

use super::infeasible::{Category, Infeasible, TaskFailure};
use super::stack::{Grid, Stack, StackBox};
use super::warm::RowWarm;
use crate::energy_optimal::direct::{
    self, BasisTrajectory, DirectOptions, JointLimits, JointStates, MovesOptions,
};
use crate::energy_optimal::grid::{GridModel, modelled_state};
use crate::energy_optimal::{Boundary, MAX_PLANNED, PlanError, PlanningModel, Problem, RobotModel};
use crate::experiments::Progress;
use crate::kinematics::PalletizerKinematics;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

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
    /// The reason's category (None when feasible); not written to files.
    #[serde(skip)]
    pub category: Option<Category>,
    /// Sum of J over the stack, N²·m²·s (NaN when infeasible).
    pub j_s: f64,
    /// Sum of E over the stack, J (NaN when infeasible).
    pub e_s: f64,
    /// Sum of the model's grid energy over the stack, J (NaN when infeasible): over each
    /// task's duration, joints 1-3's and joint 4's (following joint 1) mechanical power
    /// with the friction estimate, copper and inverter losses, through the bus under the
    /// drive file's policy with supply losses and the standby (trapezoidal rule at the
    /// check points; `energy_optimal::grid`).
    pub e_grid_s: f64,
    /// What the search ranks by: `j_s` (objective `j`) or `e_grid_s` (`grid_energy`).
    pub score: f64,
    /// Largest |T_m| / limit over all tasks and joints 1-3.
    pub worst_torque_ratio: f64,
    /// The certification status ([`super::certify`]; speed limits, and the clearance with a
    /// `[cell]`): `checked`, or
    /// `not checked: ...` with the reason; empty without a cell.
    #[serde(default)]
    pub clearance: String,
}

/// Everything a candidate evaluation needs.
#[derive(Clone)]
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
    /// Link speed limits of joints 1-3 (rad/s) of the J objective's tasks (None: none; the
    /// grid objective's are in its `JointLimits`).
    pub speed_limits: Option<Vec<f64>>,
    pub options: DirectOptions,
    pub clearance: f64,
    /// Joint limits of joints 1-3 (lower, upper), rad.
    pub joint_limits: Vec<(f64, f64)>,
    /// What every task minimises.
    pub objective: Objective,
    /// The drive model of `e_grid_s` (and of the grid objective): joints 1-3 and joint 4
    /// (`GridModel::of_model`), in the grid stage and the certification alike.
    pub grid_model: GridModel,
    /// Palletizing moves of the certification's plans (None: one transfer per task).
    pub moves: Option<SearchMoves>,
    /// Prune the grid stage (`[search] prune`, `super::prune`).
    pub prune: bool,
}

/// The search's palletizing moves (`super::moves`).
#[derive(Debug, Clone)]
pub struct SearchMoves {
    /// Vertical lift after the pick and approach height above the place, m.
    pub lift: f64,
    pub approach: f64,
    /// The drive limits of every task's plan, joints 1-3.
    pub limits: Vec<JointLimits>,
    pub options: MovesOptions,
}

/// The objective of every task's plan.
#[derive(Debug, Clone)]
pub enum Objective {
    /// J of eq. (10) (Levenberg-Marquardt, torque limits as penalties).
    J,
    /// The model's grid energy, under these drive limits per joint (peak torque,
    /// torque-speed line, link speed).
    GridEnergy(Vec<JointLimits>),
}

/// A candidate evaluated over the stack: to the end, with its sums and every task's
/// share of the score (box order), or pruned after `done` of its boxes with the partial
/// score `partial` above `bound` (`super::prune`).
#[derive(Debug, Clone, PartialEq)]
pub enum Evaluated {
    Full {
        values: StackValues,
        tasks: Vec<f64>,
    },
    Pruned {
        partial: f64,
        bound: f64,
        done: usize,
    },
}

/// Relative margin of the pruning test over the bound (`super::prune`): 0.5 %, the
/// certification's `BOUND_MARGIN`. A candidate's J_S depends on its warm start by up to
/// 0.15 % with active torque limits (`super::certify`) and 0.17 % measured in
/// tests/pick_point_prune.rs (the bound's candidate in the coarse pass against its row).
pub const PRUNE_MARGIN: f64 = 5e-3;

/// What the rows are pruned with.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Prune {
    /// The best score of the coarse pass.
    pub bound: f64,
    /// Box indices in the order they are planned.
    pub order: Vec<usize>,
    /// Candidates of the coarse pass, and of them feasible.
    pub coarse: usize,
    pub coarse_feasible: usize,
    /// Steps of the descent, and the grid indices (e, f) of the bound's candidate.
    pub descent_steps: usize,
    pub at: [usize; 2],
}

impl Prune {
    /// Whether a partial sum proves the candidate above the bound.
    pub fn exceeded(&self, partial: f64) -> bool {
        partial > self.bound * (1.0 + PRUNE_MARGIN)
    }
}

/// A feasible candidate's sums over the stack.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StackValues {
    pub j_s: f64,
    pub e_s: f64,
    pub e_grid_s: f64,
    pub score: f64,
    pub worst_torque_ratio: f64,
}

/// Points along a task where limits and E are evaluated.
pub const CHECK_POINTS: usize = 100;

/// Per-task outcome.
#[derive(Debug, Clone)]
pub struct TaskResult {
    pub traj: BasisTrajectory,
    pub j: f64,
    pub e: f64,
    /// The model's grid energy (see `Candidate::e_grid_s`), J.
    pub e_grid: f64,
    pub peak: [f64; 3],
}

/// A planner's failure as a task's.
pub(super) fn failure(e: PlanError) -> TaskFailure {
    match e {
        PlanError::LimitsInfeasible {
            joint,
            needed,
            limit,
        } => TaskFailure::TorqueLimit {
            joint,
            needed,
            limit,
        },
        PlanError::NoConvergence { residual, .. } => TaskFailure::NoConvergence { residual },
        PlanError::SpeedInfeasible {
            joint,
            needed,
            limit,
        } => TaskFailure::SpeedLimit {
            joint,
            needed,
            limit,
        },
        PlanError::NlpNoConvergence { gradient, .. } => {
            TaskFailure::NoConvergence { residual: gradient }
        }
        PlanError::PathInfeasible {
            time,
            segment,
            what,
            ..
        } => TaskFailure::PathInfeasible {
            t: time,
            segment: segment.to_string(),
            what,
        },
        e => TaskFailure::Solver(e),
    }
}

impl Context<'_> {
    /// Plan one task from pick angles to box b, warm-started from `warm` coefficients.
    pub fn task(
        &self,
        pick: &[f64; 4],
        b: usize,
        warm: Option<&[f64]>,
    ) -> Result<TaskResult, Infeasible> {
        self.plan(pick, b, false, warm)
    }

    /// Plan the return move from box b's place back to the pick angles, of the task's
    /// duration (the same distance at the same mean speed), on this context's model (the
    /// empty gripper's for return moves, `compare`).
    pub fn return_task(
        &self,
        pick: &[f64; 4],
        b: usize,
        warm: Option<&[f64]>,
    ) -> Result<TaskResult, Infeasible> {
        self.plan(pick, b, true, warm)
    }

    /// The duration of box b's task from `pick`: the pick-place distance over the mean
    /// speed (eq. (11)), s.
    pub fn duration(&self, pick: &[f64; 4], b: usize) -> f64 {
        let pp = self.kin.tool_position(pick);
        let gp = self.boxes[b].place;
        let d = ((0..3).map(|i| (pp[i] - gp[i]).powi(2)).sum::<f64>()).sqrt();
        d / self.mean_speed
    }

    /// The pick angles of a candidate point, unless the carried box there reaches into
    /// the stack's bounding box grown by the clearance, or the point has no valid inverse
    /// kinematics. The carried box at the pick is its place box moved by the pick point
    /// minus the place point (the grid's yaw at both ends), so the test holds for any
    /// place kind and tool offset.
    pub fn pick(&self, point: [f64; 3]) -> Result<[f64; 4], Infeasible> {
        let (lo, hi) = self.stack.bounds();
        let c = self.clearance;
        let offset = self
            .boxes
            .first()
            .map_or([0.0; 3], |b| [0, 1, 2].map(|a| b.center[a] - b.place[a]));
        let half = self.stack.box_size.map(|s| 0.5 * s);
        let centre = [0, 1, 2].map(|a| point[a] + offset[a]);
        if (0..3).all(|a| centre[a] + half[a] > lo[a] - c && centre[a] - half[a] < hi[a] + c) {
            return Err(Infeasible::InsideStack { clearance: c });
        }
        self.kin.inverse(point, 0.0).map_err(Infeasible::PickPoint)
    }

    /// Plan from the pick to box b's place (`back`: from the place to the pick); the
    /// duration is the pick-place distance over the mean speed.
    fn plan(
        &self,
        pick: &[f64; 4],
        b: usize,
        back: bool,
        warm: Option<&[f64]>,
    ) -> Result<TaskResult, Infeasible> {
        let place = &self.box_theta[b];
        let (from, to) = if back { (place, pick) } else { (pick, place) };
        let duration = self.duration(pick, b);
        let index = self.boxes[b].index;
        let fail = |why| Infeasible::Task { index, why };
        let mut p = Problem {
            model: self.model,
            start: from[..3].to_vec(),
            goal: to[..3].to_vec(),
            duration,
            boundary: self.boundary,
            torque_limits: self.limits.clone(),
            speed_limits: self.speed_limits.clone(),
        };
        let solved = match &self.objective {
            Objective::J => self.solve_j(&mut p, warm),
            Objective::GridEnergy(limits) => {
                direct::solve_grid(&p, &self.grid_model, limits, &self.options, warm)
                    .map(|g| (g.traj, g.solution.j))
            }
        };
        let (traj, j) = solved.map_err(|e| fail(failure(e)))?;
        // the peaks of what the solve bounds: the rigid motor torque (J), or the motor
        // torque with the friction estimate (the grid objective's limit rows; where the
        // friction brakes, the rigid torque exceeds the peak by up to the friction, 1.7 %
        // on joint 1 at the shipped stack, which the rigid check refused)
        let friction = matches!(self.objective, Objective::GridEnergy(_));
        let (peak, e, e_grid) = self
            .check_task(&traj, from, duration, friction)
            .map_err(fail)?;
        Ok(TaskResult {
            traj,
            j,
            e,
            e_grid,
            peak,
        })
    }

    /// The J objective's task. With `speed_limits`, the speed rows are activated lazily:
    /// the problem is solved without them first, and only when that optimum exceeds a
    /// link speed limit (by more than [`direct::LIMIT_TOLERANCE`], relative, at the
    /// `limit_points` check points) is it solved again with them, warm-started from the
    /// first optimum. An optimum that keeps the limits without the rows is the constrained
    /// optimum too (the rows are inactive there), so the result is that of solving with
    /// them always, at one solve for the tasks that keep the limits. The grid stage of the
    /// search runs without speed limits (its J_S a lower bound of the speed-limited one);
    /// the certification (`super::clearance`) re-plans with them.
    fn solve_j(
        &self,
        p: &mut Problem<'_, RobotModel<'_>>,
        warm: Option<&[f64]>,
    ) -> Result<(BasisTrajectory, f64), PlanError> {
        let limits = p.speed_limits.take();
        let c = direct::solve_coefficients(p, &self.options, warm)?;
        let Some(v) = limits else {
            return Ok((c.traj, c.j));
        };
        let n = self.options.limit_points.max(1);
        let mut st = vec![[0.0; 4]; 3];
        let exceeds = (0..=n).any(|i| {
            c.traj.state(p.duration * i as f64 / n as f64, &mut st);
            (0..3).any(|k| st[k][1].abs() > v[k] * (1.0 + direct::LIMIT_TOLERANCE))
        });
        if !exceeds {
            return Ok((c.traj, c.j));
        }
        p.speed_limits = Some(v);
        let first = c.traj.coeffs;
        direct::solve_coefficients(p, &self.options, Some(&first)).map(|c| (c.traj, c.j))
    }

    /// Joint limits, torque peaks, E and the model's grid energy (trapezoidal rule) of a
    /// planned task at `CHECK_POINTS + 1` uniform points. The peaks are of the rigid
    /// motor torques (what the one-transfer solve limits), or with `friction` of the
    /// motor torques with the drives' friction (`GridModel::motor_torque`: what the moves'
    /// limit rows bound, with the smoothed friction estimate; when the friction brakes,
    /// the rigid torque may exceed the motor's peak by the friction).
    pub(super) fn check_task(
        &self,
        traj: &dyn JointStates,
        start: &[f64; 4],
        duration: f64,
        friction: bool,
    ) -> Result<([f64; 3], f64, f64), TaskFailure> {
        let n = 3;
        let mut st = vec![[0.0; 4]; n];
        let mut s = self.model.scratch::<f64>();
        // rigid motor torques and link rates of the joints the grid model holds (joints
        // 1-3, then joint 4 following joint 1)
        let (mut t, mut rate) = ([0.0; MAX_PLANNED], [0.0; MAX_PLANNED]);
        let mut peak = [0.0f64; 3];
        let (mut e, mut eg) = (0.0, 0.0);
        let h = duration / CHECK_POINTS as f64;
        for i in 0..=CHECK_POINTS {
            let ti = i as f64 * h;
            traj.joint_state(ti, &mut st);
            let q = [st[0][0], st[1][0], st[2][0]];
            let dq = [st[0][1], st[1][1], st[2][1]];
            let ddq = [st[0][2], st[1][2], st[2][2]];
            for k in 0..n {
                let (lo, hi) = self.joint_limits[k];
                if q[k] < lo - 1e-9 || q[k] > hi + 1e-9 {
                    return Err(TaskFailure::JointRange {
                        joint: k + 1,
                        value: q[k],
                        t: ti,
                    });
                }
            }
            let full = [q[0], q[1], q[2], start[3]];
            if let Err((name, v, _, _)) = self.kin.check_combined(&full) {
                return Err(TaskFailure::CombinedLimit {
                    name,
                    value: v,
                    t: ti,
                });
            }
            let state = (&q[..], &dq[..], &ddq[..]);
            let nj = modelled_state(
                self.model,
                &self.grid_model,
                &mut s,
                state,
                &mut t,
                &mut rate,
            );
            let w = if i == 0 || i == CHECK_POINTS {
                0.5 * h
            } else {
                h
            };
            for k in 0..n {
                let tm = if friction {
                    self.grid_model.motor_torque(k, t[k], dq[k])
                } else {
                    t[k]
                };
                peak[k] = peak[k].max(tm.abs());
                e += w * (t[k] * self.model.motor_speed(k, dq[k])).abs();
            }
            eg += w
                * (self.grid_model)
                    .power(&t[..nj], &rate[..nj], self.grid_model.policy)
                    .0;
        }
        // the solver enforces the limits at its own check points (penalty, converged to
        // well within 1 %); a peak more than 1 % over the limit here is a violation
        if let Some(l) = &self.limits {
            for k in 0..n {
                if peak[k] > 1.01 * l[k] {
                    return Err(TaskFailure::TorqueLimit {
                        joint: k + 1,
                        needed: peak[k],
                        limit: l[k],
                    });
                }
            }
        }
        Ok((peak, e, eg))
    }

    /// Evaluate a pick point over the whole stack. `warm[b]` holds (and receives) the
    /// coefficients of box b's last solution for warm starts.
    pub fn evaluate(
        &self,
        point: [f64; 3],
        warm: &mut [Option<Vec<f64>>],
    ) -> Result<StackValues, Infeasible> {
        match self.evaluate_tasks(point, warm, None, &mut vec![None; self.boxes.len()])? {
            Evaluated::Full { values, .. } => Ok(values),
            Evaluated::Pruned { .. } => unreachable!("no pruning without a bound"),
        }
    }

    /// Evaluate a pick point over the stack, stopping when the partial score proves it
    /// above `prune`'s bound (`super::prune`). With `prune` the boxes are planned in
    /// descending order of `values` (every box's task value where it was last planned,
    /// updated here; boxes without one first); the sums are taken in box order whatever
    /// the planning order.
    pub fn evaluate_tasks(
        &self,
        point: [f64; 3],
        warm: &mut [Option<Vec<f64>>],
        prune: Option<&Prune>,
        values: &mut [Option<f64>],
    ) -> Result<Evaluated, Infeasible> {
        let pick = self.pick(point)?;
        let nb = self.boxes.len();
        let order: Vec<usize> = match prune {
            None => (0..nb).collect(),
            Some(p) => {
                // boxes not planned yet first (in the bound's order), then by descending
                // value where last planned (a stable sort of the bound's order)
                let key = |b: usize| values[b].unwrap_or(f64::INFINITY);
                let mut o = p.order.clone();
                o.sort_by(|&a, &b| key(b).total_cmp(&key(a)));
                o
            }
        };
        let mut tasks: Vec<Option<TaskResult>> = vec![None; nb];
        let mut partial = 0.0;
        for (done, &b) in order.iter().enumerate() {
            let r = self.task(&pick, b, warm[b].as_deref())?;
            warm[b] = Some(r.traj.coeffs.clone());
            values[b] = Some(self.score_of(&r));
            partial += self.score_of(&r);
            tasks[b] = Some(r);
            if let Some(p) = prune.filter(|p| done + 1 < nb && p.exceeded(partial)) {
                return Ok(Evaluated::Pruned {
                    partial,
                    bound: p.bound,
                    done: done + 1,
                });
            }
        }
        let tasks: Vec<TaskResult> = tasks.into_iter().flatten().collect();
        let (mut js, mut es, mut egs, mut worst) = (0.0, 0.0, 0.0, 0.0f64);
        for r in &tasks {
            js += r.j;
            es += r.e;
            egs += r.e_grid;
            if let Some(l) = &self.limits {
                for k in 0..3 {
                    worst = worst.max(r.peak[k] / l[k]);
                }
            }
        }
        Ok(Evaluated::Full {
            values: StackValues {
                j_s: js,
                e_s: es,
                e_grid_s: egs,
                score: match self.objective {
                    Objective::J => js,
                    Objective::GridEnergy(_) => egs,
                },
                worst_torque_ratio: worst,
            },
            tasks: tasks.iter().map(|r| self.score_of(r)).collect(),
        })
    }

    /// A task's share of the score.
    fn score_of(&self, r: &TaskResult) -> f64 {
        match self.objective {
            Objective::J => r.j,
            Objective::GridEnergy(_) => r.e_grid,
        }
    }

    /// The candidate at (alpha, beta); `e`, `f` are its grid indices.
    pub fn candidate(
        &self,
        e: usize,
        f: usize,
        alpha: f64,
        beta: f64,
        warm: &mut [Option<Vec<f64>>],
        prune: Option<&Prune>,
        values: &mut [Option<f64>],
    ) -> Candidate {
        let point = self.grid.point(self.stack.center, alpha, beta);
        let (result, partial) = match self.evaluate_tasks(point, warm, prune, values) {
            Ok(Evaluated::Full { values, .. }) => (Ok(values), None),
            Ok(Evaluated::Pruned {
                partial,
                bound,
                done,
            }) => {
                let boxes = self.boxes.len();
                let why = Infeasible::Pruned {
                    partial,
                    bound,
                    done,
                    boxes,
                };
                (Err(why), Some(partial))
            }
            Err(why) => {
                // a failed candidate leaves no warm start behind
                warm.iter_mut().for_each(|w| *w = None);
                (Err(why), None)
            }
        };
        let mut c = Candidate::of(e, f, alpha, beta, point, result);
        if let Some(p) = partial {
            c.score = p;
        }
        c
    }

    /// One elevation row, cold start at its first column, then warm starts
    /// extrapolated along the row (`super::warm`).
    pub fn row(
        &self,
        e: usize,
        prune: Option<&Prune>,
        progress: &dyn Progress,
    ) -> Option<Vec<Candidate>> {
        let mut starts = RowWarm::new(self.boxes.len());
        let alpha = self.grid.alpha(e);
        let mut out = Vec::with_capacity(self.grid.columns(e));
        for f in 0..self.grid.columns(e) {
            if progress.stopped() {
                return None;
            }
            let given = starts.starts(f);
            let mut warm = given.clone();
            let beta = self.grid.beta(f);
            let values = &mut starts.values;
            out.push(self.candidate(e, f, alpha, beta, &mut warm, prune, values));
            starts.record(f, &given, &warm);
            progress.advance(self.boxes.len() as u64);
        }
        // a stop during the last candidate cut its solve short: the row is incomplete
        if progress.stopped() {
            return None;
        }
        Some(out)
    }

    /// Evaluate the rows of a shard (`shard = (k, n)`: rows with e % n == k), in
    /// parallel; rows interrupted by a stop are left out (the result says which rows
    /// are complete). With `prune` (the coarse pass's, `super::prune`) the rows are
    /// pruned with its bound.
    pub fn search(
        &self,
        shard: (usize, usize),
        prune: Option<&Prune>,
        progress: &dyn Progress,
    ) -> (Vec<Candidate>, Vec<usize>) {
        let rows: Vec<usize> = (0..self.grid.elevations)
            .filter(|e| e % shard.1 == shard.0)
            .collect();
        let results: Vec<(usize, Option<Vec<Candidate>>)> = rows
            .par_iter()
            .map(|&e| (e, self.row(e, prune, progress)))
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
}

impl Candidate {
    /// A candidate from its evaluation: feasible with its sums, or infeasible with the
    /// reason (NaN values). Off-grid points carry `usize::MAX` indices and NaN angles.
    pub fn of(
        e: usize,
        f: usize,
        alpha: f64,
        beta: f64,
        point: [f64; 3],
        result: Result<StackValues, Infeasible>,
    ) -> Candidate {
        let nan = StackValues {
            j_s: f64::NAN,
            e_s: f64::NAN,
            e_grid_s: f64::NAN,
            score: f64::NAN,
            worst_torque_ratio: f64::NAN,
        };
        let (feasible, reason, category, v) = match result {
            Ok(v) => (true, String::new(), None, v),
            Err(why) => (false, why.to_string(), Some(why.category()), nan),
        };
        Candidate {
            e,
            f,
            alpha,
            beta,
            point,
            feasible,
            reason,
            category,
            j_s: v.j_s,
            e_s: v.e_s,
            e_grid_s: v.e_grid_s,
            score: v.score,
            worst_torque_ratio: v.worst_torque_ratio,
            clearance: String::new(),
        }
    }
}

/// The best feasible candidate (smallest score; ties by grid order).
pub fn best(cands: &[Candidate]) -> Option<&Candidate> {
    cands.iter().filter(|c| c.feasible).min_by(|a, b| {
        a.score
            .partial_cmp(&b.score)
            .unwrap_or(std::cmp::Ordering::Equal)
            .then((a.e, a.f).cmp(&(b.e, b.f)))
    })
}
