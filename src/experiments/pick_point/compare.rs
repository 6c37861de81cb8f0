//! The whole-stack comparison from the optimal pick point: every box's task planned
//! energy-optimally against the 7th-degree polynomial of the same duration, J_S and E_S
//! of eq. (19) from the model, the model's grid energy (drive file's policy), and
//! optionally E_a of eq. (23) and the grid energy under both bus policies summed over the
//! stack in the virtual prototype (position loop, friction as the scenario says). Every
//! played task's measured link angles are checked against the active joints' URDF
//! limits and the combined (parallelogram) limits (`experiments::clearance`), each hit
//! reported with the task.
//!
//! The return moves (issue 11): from every place back to the pick with the empty gripper,
//! planned the tasks' way (their objective, limits and duration) on the no-payload model
//! (`experiments::robot::empty_gripper`), against poly7 returns, and played in a
//! prototype of the empty robot. They are reported apart ([`ReturnMoves`]): J_S and E_S
//! of eq. (19) stay the paper's pick-to-place sums, and the whole-stack totals of a
//! cycle are the sums of both.

use super::GRID_YAW;
use super::search::{Context, TaskResult};
use crate::drives::Regeneration;
use crate::dynamics::rnea::Rdm;
use crate::energy_optimal::direct::BasisTrajectory;
use crate::energy_optimal::energy_metrics;
use crate::energy_optimal::grid::{GridModel, grid_energy_of};
use crate::experiments::clearance::{LimitHit, limit_hits};
use crate::experiments::config::{Feedforward, Robot};
use crate::experiments::playback::{WithHeld, play_servo};
use crate::experiments::{Progress, RunError};
use crate::trajectory::{Poly7, Trajectory};
use crate::virtual_prototype::VpmSettings;
use rayon::prelude::*;
use serde::Serialize;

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
    /// The model's grid energy over the stack (drive model with the friction estimate,
    /// the drive file's policy `policy`), J.
    pub policy: &'static str,
    pub optimal_e_grid_model: f64,
    pub poly7_e_grid_model: f64,
    /// The prototype's grid energy over the stack per policy (brake_resistor,
    /// regenerate), J; every task's run includes its settle time and standby.
    pub optimal_e_grid: Option<[f64; 2]>,
    pub poly7_e_grid: Option<[f64; 2]>,
    /// Limit hits of the prototype's measured link angles: (trajectory and box, hit).
    pub measured_limit_hits: Vec<(String, LimitHit)>,
    /// The empty return moves, summed over the stack.
    pub returns: ReturnMoves,
    /// The energy-optimal task trajectories from the optimum, box by box (joints 1-3;
    /// joint 4 follows as `theta4 = GRID_YAW - theta1`), for playback.
    #[serde(skip)]
    pub tasks: Vec<BasisTrajectory>,
}

/// The return moves from every place back to the pick (empty gripper), summed over the
/// stack: energy-optimal (the tasks' objective) and poly7 of the same durations. The
/// same quantities as the tasks' (model J, E, model grid energy under the drive file's
/// policy; the prototype's E_a and grid energy per policy when played), J or N^2 m^2 s.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ReturnMoves {
    pub optimal_j: f64,
    pub optimal_e: f64,
    pub poly7_j: f64,
    pub poly7_e: f64,
    pub optimal_e_grid_model: f64,
    pub poly7_e_grid_model: f64,
    pub optimal_ea_positive: Option<f64>,
    pub poly7_ea_positive: Option<f64>,
    pub optimal_e_grid: Option<[f64; 2]>,
    pub poly7_e_grid: Option<[f64; 2]>,
    /// The prototype's internal steps per output period for the returns
    /// ([`resolving_substeps`]; 0: not played).
    pub substeps: usize,
}

/// The empty gripper of the return moves: the tasks' context on the no-payload model,
/// and the empty robot with its rigid-body model for the prototype.
pub struct Empty<'a> {
    pub ctx: Context<'a>,
    pub robot: &'a Robot,
    pub nominal: &'a Rdm,
}

/// The prototype the comparison plays in (None: model only).
pub struct Bench<'a> {
    pub robot: &'a Robot,
    pub nominal: &'a Rdm,
    pub settings: VpmSettings,
    pub settle: f64,
    /// The position loop's feedforward.
    pub feedforward: Feedforward,
}

/// Compare the whole stack from `point` (m), with the return moves of `empty`.
pub fn whole_stack(
    ctx: &Context,
    empty: &Empty,
    point: [f64; 3],
    bench: Option<&Bench>,
    progress: &dyn Progress,
) -> Result<StackComparison, RunError> {
    let pick = ctx
        .kin
        .inverse_yaw(point, GRID_YAW)
        .map_err(|e| RunError::Model(e.to_string()))?;
    // pick  =>  energy-optimal tasks box by box, and the empty returns
    let tasks = plan_all(ctx, &pick, false, progress)?;
    let backs = plan_all(&empty.ctx, &pick, true, progress)?;
    // both  =>  the polynomials of the same durations, and their J, E, model grid energy
    let policy = ctx.model.drives.bus().regeneration();
    // joints 1-3 and joint 4 (keeping the grid's yaw) on the bus, as the search's
    let grid = GridModel::of_model(ctx.model.drives, ctx.model, policy);
    let (p7s, t) = model_sums(ctx, &grid, &pick, &tasks, false)?;
    let (p7b, r) = model_sums(&empty.ctx, &grid, &pick, &backs, true)?;
    let mut cmp = StackComparison {
        pick_point: point,
        optimal_j_s: tasks.iter().map(|t| t.j).sum(),
        optimal_e_s: tasks.iter().map(|t| t.e).sum(),
        poly7_j_s: t.poly7_j,
        poly7_e_s: t.poly7_e,
        optimal_ea_signed: None,
        optimal_ea_positive: None,
        poly7_ea_signed: None,
        poly7_ea_positive: None,
        policy: policy.name(),
        optimal_e_grid_model: t.optimal_grid,
        poly7_e_grid_model: t.poly7_grid,
        optimal_e_grid: None,
        poly7_e_grid: None,
        measured_limit_hits: Vec::new(),
        returns: ReturnMoves {
            optimal_j: backs.iter().map(|t| t.j).sum(),
            optimal_e: backs.iter().map(|t| t.e).sum(),
            poly7_j: r.poly7_j,
            poly7_e: r.poly7_e,
            optimal_e_grid_model: r.optimal_grid,
            poly7_e_grid_model: r.poly7_grid,
            ..Default::default()
        },
        tasks: tasks.iter().map(|t| t.traj.clone()).collect(),
    };
    // both sets  =>  E_a and grid energy over the stack in the prototype (loaded tasks,
    // empty returns)
    if let Some(bench) = bench {
        let (full, none) = ((bench.robot, bench.nominal), (empty.robot, empty.nominal));
        let ro = play_all(&optimal_sampled(&tasks), full, bench, progress)?;
        let rp = play_all(&p7s, full, bench, progress)?;
        // the empty robot's reducer modes are stiffer: a finer internal step resolves them
        let substeps = resolving_substeps(empty.robot, empty.nominal, &pick, &bench.settings)?;
        let fine = Bench {
            settings: VpmSettings {
                substeps,
                ..bench.settings.clone()
            },
            ..*bench
        };
        cmp.returns.substeps = substeps;
        let bo = play_all(&optimal_sampled(&backs), none, &fine, progress)?;
        let bp = play_all(&p7b, none, &fine, progress)?;
        let sum2 = |r: &[Played]| {
            r.iter()
                .fold([0.0; 2], |a, x| [a[0] + x.2[0], a[1] + x.2[1]])
        };
        cmp.optimal_e_grid = Some(sum2(&ro));
        cmp.poly7_e_grid = Some(sum2(&rp));
        cmp.optimal_ea_signed = Some(ro.iter().map(|x| x.0).sum());
        cmp.optimal_ea_positive = Some(ro.iter().map(|x| x.1).sum());
        cmp.poly7_ea_signed = Some(rp.iter().map(|x| x.0).sum());
        cmp.poly7_ea_positive = Some(rp.iter().map(|x| x.1).sum());
        let rt = &mut cmp.returns;
        rt.optimal_e_grid = Some(sum2(&bo));
        rt.poly7_e_grid = Some(sum2(&bp));
        rt.optimal_ea_positive = Some(bo.iter().map(|x| x.1).sum());
        rt.poly7_ea_positive = Some(bp.iter().map(|x| x.1).sum());
        let sets = [
            ("energy_optimal", &ro),
            ("poly7", &rp),
            ("energy_optimal return", &bo),
            ("poly7 return", &bp),
        ];
        for (name, r) in sets {
            for (b, x) in r.iter().enumerate() {
                let task = format!("{name}, box {:?}", ctx.boxes[b].index);
                cmp.measured_limit_hits
                    .extend(x.3.iter().map(|h| (task.clone(), h.clone())));
            }
        }
    }
    Ok(cmp)
}

/// Every box's task from `pick` (`back`: its return to `pick`), each warm-started from
/// the last.
fn plan_all(
    ctx: &Context,
    pick: &[f64; 4],
    back: bool,
    progress: &dyn Progress,
) -> Result<Vec<TaskResult>, RunError> {
    let mut out: Vec<TaskResult> = Vec::new();
    for b in 0..ctx.boxes.len() {
        if progress.stopped() {
            return Err(RunError::Interrupted);
        }
        let warm = out.last().map(|t| t.traj.coeffs.as_slice());
        let t = if back {
            ctx.return_task(pick, b, warm)
        } else {
            ctx.task(pick, b, warm)
        }
        .map_err(|e| {
            let what = if back { "return move" } else { "task" };
            RunError::Model(format!("whole-stack {what}: {e}"))
        })?;
        out.push(t);
    }
    Ok(out)
}

/// The model's sums of a set of plans and of the poly7 moves of the same ends and
/// durations (J, E; grid energy under the drive file's policy).
struct ModelSums {
    poly7_j: f64,
    poly7_e: f64,
    poly7_grid: f64,
    optimal_grid: f64,
}

/// plans  =>  their poly7 counterparts, and both sets' model sums (`ctx.model`'s).
fn model_sums(
    ctx: &Context,
    grid: &GridModel,
    pick: &[f64; 4],
    plans: &[TaskResult],
    back: bool,
) -> Result<(Vec<Poly7>, ModelSums), RunError> {
    let pol = Regeneration::ALL
        .iter()
        .position(|p| *p == grid.policy)
        .expect("a policy");
    let mut s = ModelSums {
        poly7_j: 0.0,
        poly7_e: 0.0,
        poly7_grid: 0.0,
        optimal_grid: 0.0,
    };
    let mut p7s = Vec::new();
    for (b, t) in plans.iter().enumerate() {
        let place = ctx.box_theta[b];
        let (from, to) = if back { (&place, pick) } else { (pick, &place) };
        let p7 = Poly7::new(from, to, t.traj.poly7.duration)
            .map_err(|e| RunError::Model(e.to_string()))?;
        let (j, e, _) = energy_metrics(ctx.model, &p7, 1e-3);
        s.poly7_j += j;
        s.poly7_e += e;
        s.poly7_grid += grid_energy_of(ctx.model, grid, &p7, 1e-3).grid[pol];
        let sampled = t.traj.sample("energy_optimal", 1e-3);
        s.optimal_grid += grid_energy_of(ctx.model, grid, &sampled, 1e-3).grid[pol];
        p7s.push(p7);
    }
    Ok((p7s, s))
}

/// The planned tasks as played: sampled at 1 ms, joint 4 keeping the grid's yaw.
fn optimal_sampled(plans: &[TaskResult]) -> Vec<WithHeld> {
    plans
        .iter()
        .map(|t| WithHeld {
            inner: t.traj.sample("energy_optimal", 1e-3),
            held: vec![],
            keep_yaw: Some(GRID_YAW),
        })
        .collect()
}

/// The empty robot's internal steps (shared with the energy comparison's returns).
pub use crate::experiments::robot::{MAX_SUBSTEPS, resolving_substeps};

/// One played task: E_a signed and positive, grid energy per policy, limit hits.
type Played = (f64, f64, [f64; 2], Vec<LimitHit>);

/// Play every plan in the prototype of `robot` (nominal rigid-body model for the
/// feedforward), in parallel.
fn play_all<T: Trajectory + Sync>(
    plans: &[T],
    (robot, nominal): (&Robot, &Rdm),
    bench: &Bench,
    progress: &dyn Progress,
) -> Result<Vec<Played>, RunError> {
    let play = |plan: &T| -> Result<Played, RunError> {
        if progress.stopped() {
            return Err(RunError::Interrupted);
        }
        let rec = play_servo(
            plan,
            &robot.desc,
            &robot.drives,
            nominal,
            &robot.drives,
            &bench.settings,
            bench.settle,
            bench.feedforward,
        )?;
        let s = &rec.summary;
        let grid = Regeneration::ALL.map(|p| s.energy.under(p).grid);
        let q: Vec<Vec<f64>> = rec.samples.iter().map(|x| x.theta_l.clone()).collect();
        let hits = limit_hits(robot, &rec.times(), &q);
        Ok((s.energy_signed, s.energy_positive, grid, hits))
    };
    plans.par_iter().map(play).collect()
}
