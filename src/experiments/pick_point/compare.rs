//! The whole-stack comparison from the optimal pick point: every box's task planned
//! energy-optimally against the 7th-degree polynomial of the same duration, J_S and E_S
//! of eq. (19) from the model, the model's grid energy (drive file's policy), and
//! optionally E_a of eq. (23) and the grid energy under both bus policies summed over the
//! stack in the virtual prototype (position loop, friction as the scenario says). Every
//! played task's measured link angles are checked against the active joints' URDF
//! limits and the combined (parallelogram) limits (`experiments::clearance`), each hit
//! reported with the task.

use super::GRID_YAW;
use super::search::Context;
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
    /// The energy-optimal task trajectories from the optimum, box by box (joints 1-3;
    /// joint 4 follows as `theta4 = GRID_YAW - theta1`), for playback.
    #[serde(skip)]
    pub tasks: Vec<BasisTrajectory>,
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

/// Compare the whole stack from `point` (m).
pub fn whole_stack(
    ctx: &Context,
    point: [f64; 3],
    bench: Option<&Bench>,
    progress: &dyn Progress,
) -> Result<StackComparison, RunError> {
    let model_err = |m: String| RunError::Model(m);
    let pick = ctx
        .kin
        .inverse_yaw(point, GRID_YAW)
        .map_err(|e| model_err(e.to_string()))?;
    // pick  =>  energy-optimal tasks, box by box, each warm-started from the last
    let mut tasks = Vec::new();
    let mut warm: Option<Vec<f64>> = None;
    for b in 0..ctx.boxes.len() {
        if progress.stopped() {
            return Err(RunError::Interrupted);
        }
        let t = ctx
            .task(&pick, b, warm.as_deref())
            .map_err(|e| model_err(e.to_string()))?;
        warm = Some(t.traj.coeffs.clone());
        tasks.push(t);
    }
    // tasks  =>  the polynomials of the same durations, and their J, E, model grid energy
    let policy = ctx.model.drives.bus().regeneration();
    let grid = GridModel::new(ctx.model.drives, 3, policy);
    let pol = Regeneration::ALL
        .iter()
        .position(|p| *p == policy)
        .expect("a policy");
    let (mut pj, mut pe, mut pg, mut og) = (0.0, 0.0, 0.0, 0.0);
    let mut p7s = Vec::new();
    for (b, t) in tasks.iter().enumerate() {
        let goal = ctx.box_theta[b];
        let p7 = Poly7::new(&pick, &goal, t.traj.poly7.duration)
            .map_err(|e| model_err(e.to_string()))?;
        let (j, e, _) = energy_metrics(ctx.model, &p7, 1e-3);
        pj += j;
        pe += e;
        pg += grid_energy_of(ctx.model, &grid, &p7, 1e-3).grid[pol];
        let sampled = t.traj.sample("energy_optimal", 1e-3);
        og += grid_energy_of(ctx.model, &grid, &sampled, 1e-3).grid[pol];
        p7s.push(p7);
    }
    let mut cmp = StackComparison {
        pick_point: point,
        optimal_j_s: tasks.iter().map(|t| t.j).sum(),
        optimal_e_s: tasks.iter().map(|t| t.e).sum(),
        poly7_j_s: pj,
        poly7_e_s: pe,
        optimal_ea_signed: None,
        optimal_ea_positive: None,
        poly7_ea_signed: None,
        poly7_ea_positive: None,
        policy: policy.name(),
        optimal_e_grid_model: og,
        poly7_e_grid_model: pg,
        optimal_e_grid: None,
        poly7_e_grid: None,
        measured_limit_hits: Vec::new(),
        tasks: tasks.iter().map(|t| t.traj.clone()).collect(),
    };
    // both sets  =>  E_a over the stack in the prototype
    if let Some(bench) = bench {
        type Played = (f64, f64, [f64; 2], Vec<LimitHit>);
        let play = |plan: &dyn Trajectory| -> Result<Played, RunError> {
            if progress.stopped() {
                return Err(RunError::Interrupted);
            }
            let rec = play_servo(
                plan,
                &bench.robot.desc,
                &bench.robot.drives,
                bench.nominal,
                &bench.robot.drives,
                &bench.settings,
                bench.settle,
                bench.feedforward,
            )?;
            let s = &rec.summary;
            let grid = Regeneration::ALL.map(|p| s.energy.under(p).grid);
            let q: Vec<Vec<f64>> = rec.samples.iter().map(|x| x.theta_l.clone()).collect();
            let hits = limit_hits(bench.robot, &rec.times(), &q);
            Ok((s.energy_signed, s.energy_positive, grid, hits))
        };
        let opt: Vec<WithHeld> = tasks
            .iter()
            .map(|t| WithHeld {
                inner: t.traj.sample("energy_optimal", 1e-3),
                held: vec![],
                keep_yaw: Some(GRID_YAW),
            })
            .collect();
        let ro: Result<Vec<Played>, RunError> = opt.par_iter().map(|t| play(t)).collect();
        let rp: Result<Vec<Played>, RunError> = p7s.par_iter().map(|t| play(t)).collect();
        let (ro, rp) = (ro?, rp?);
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
        for (name, r) in [("energy_optimal", &ro), ("poly7", &rp)] {
            for (b, x) in r.iter().enumerate() {
                let task = format!("{name}, box {:?}", ctx.boxes[b].index);
                cmp.measured_limit_hits
                    .extend(x.3.iter().map(|h| (task.clone(), h.clone())));
            }
        }
    }
    Ok(cmp)
}
