//! The run of a pick-point search, as named stages: the stack and its place points,
//! the planning model, the grid search (or the merge of shard outputs), then, for a
//! complete search, the clearance certification (with a `[cell]`), the refinement, the
//! workspace-edge point and the whole-stack comparison.

use super::certify;
use super::clearance::{Mode, SearchCell};
use super::compare::{self, Bench, Empty};
use super::config::{Config, PlaceKind, vec3};
use super::prune;
use super::search::{CHECK_POINTS, Candidate, Context, Objective, SearchMoves, best};
use super::stack::{Grid, Stack};
use super::{GRID_YAW, SearchOutcome};
use crate::dynamics::core::CoreKind;
use crate::dynamics::rnea::Rdm;
use crate::energy_optimal::RobotModel;
use crate::energy_optimal::direct::{DirectOptions, MovesOptions};
use crate::energy_optimal::grid::GridModel;
use crate::experiments::config::{ObjectiveKind, Robot, value_or};
use crate::experiments::defaults::{self, STACK_CLEARANCE};
use crate::experiments::playback::{feedforward_of, vpm_settings};
use crate::experiments::robot::{empty_gripper, kinematics, rdm};
use crate::experiments::{Progress, RunError, planning};
use crate::kinematics::PalletizerKinematics;

/// A search as `validate` asks for it: the scenario's config, the shard of the grid
/// (`(k, n)`, 0-based k), candidates merged from shard outputs (the search itself
/// is then skipped), and which candidates a `[cell]` checks (`--clearance all`).
pub struct Job<'a> {
    pub config: &'a Config,
    pub shard: (usize, usize),
    pub merged: Option<Vec<Candidate>>,
    pub clearance: Mode,
}

/// `[stack]`  =>  the stack, and the IK of every place point.
pub fn stack_and_places(
    cfg: &Config,
    kin: &PalletizerKinematics,
) -> Result<(Stack, Vec<[f64; 4]>), RunError> {
    let st = &cfg.stack;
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
        match kin.inverse_yaw(b.place, GRID_YAW) {
            Ok(t) => box_theta.push(t),
            Err(e) => bad.push(format!("box {:?}: {e}", b.index)),
        }
    }
    if !bad.is_empty() {
        return Err(RunError::input(
            "stack",
            &st.center,
            format!(
                "{} of {} place points cannot be reached from any pick point (tool frame '{}'): {}",
                bad.len(),
                boxes.len(),
                kin.tool,
                bad.join("; ")
            ),
        ));
    }
    Ok((stack, box_theta))
}

/// Run a pick-point search. `progress.advance` counts task solves; a stop keeps the
/// complete rows.
pub fn run(job: Job, robot: &Robot, progress: &dyn Progress) -> Result<SearchOutcome, RunError> {
    let cfg = job.config;
    // robot, [stack]  =>  kinematics, stack, place-point IK
    let kin = kinematics(robot)?;
    let (stack, box_theta) = stack_and_places(cfg, &kin)?;
    let boxes = stack.boxes();
    // [planning]  =>  planning model
    let p = cfg.planning.as_ref();
    let core_kind = planning::core_kind(p);
    let rdm = rdm(robot)?;
    let core = planning::reduced_core(core_kind, &rdm)?;
    let model = RobotModel::palletizer_keeping_yaw(&core, &robot.drives, GRID_YAW);
    let boundary = planning::boundary(p, defaults::jerk_penalty::PICK_POINT);
    let ctx = context(cfg, robot, &model, &kin, &stack, box_theta);
    // context  =>  candidates (searched, or merged from shards)
    progress.stage("search");
    let t0 = std::time::Instant::now();
    let (mut candidates, complete_rows, prune) = match job.merged {
        Some(c) => {
            let rows: std::collections::BTreeSet<usize> = c.iter().map(|x| x.e).collect();
            (c, rows.into_iter().collect(), None)
        }
        None => {
            // [search] prune  =>  the bound of a coarse pass, the same in every shard
            let prune = (ctx.prune && prune::prunable(&ctx))
                .then(|| prune::coarse(&ctx, progress))
                .flatten();
            let (c, rows) = ctx.search(job.shard, prune.as_ref(), progress);
            (c, rows, prune)
        }
    };
    candidates.sort_by_key(|c| (c.e, c.f));
    let search_wall = t0.elapsed().as_secs_f64();
    let solves = prune::solves(&candidates, boxes.len());
    // complete search, [cell]  =>  optimum certified clearance-feasible
    let complete =
        job.shard.1 == 1 && !progress.stopped() && complete_rows.len() == ctx.grid.elevations;
    let cell = SearchCell::new(cfg, robot, &ctx)?;
    // the certification and the last stages plan with the link speed limits
    let ctx_limited = Context {
        speed_limits: Some(planning::speed_limits(&robot.desc, &robot.drives)),
        moves: search_moves(cfg, robot, &ctx),
        ..ctx.clone()
    };
    let certification = if complete {
        progress.stage("certification");
        certify::certify(
            &ctx_limited,
            cell.as_ref(),
            &mut candidates,
            job.clearance,
            progress,
        )
    } else {
        None
    };
    let mut out = SearchOutcome {
        scenario: cfg.name.clone(),
        description: cfg.description.clone(),
        stack,
        boxes: boxes.len(),
        grid: ctx.grid,
        mean_speed: ctx.mean_speed,
        boundary: boundary.label(),
        core: core_kind,
        objective: p.and_then(|p| p.objective).unwrap_or(ObjectiveKind::J),
        tool_frame: kin.tool.clone(),
        shard: job.shard,
        complete_rows,
        interrupted: progress.stopped(),
        feasible_candidates: candidates.iter().filter(|c| c.feasible).count(),
        grid_best: best(&candidates).cloned(),
        candidates,
        refined: None,
        refine_evaluations: 0,
        edge: None,
        worst_feasible: None,
        comparison: None,
        certification,
        search_wall_s: search_wall,
        solves,
        prune,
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
            a.score
                .partial_cmp(&b.score)
                .unwrap_or(std::cmp::Ordering::Equal)
        })
        .cloned();
    if !out.complete() {
        return Ok(out);
    }
    finish(
        cfg,
        &ctx_limited,
        cell.as_ref(),
        robot,
        &rdm,
        &mut out,
        progress,
    )?;
    Ok(out)
}

/// A complete search's last stages: refinement, edge point, whole-stack comparison.
fn finish(
    cfg: &Config,
    ctx: &Context,
    cell: Option<&SearchCell>,
    robot: &Robot,
    rdm: &Rdm,
    out: &mut SearchOutcome,
    progress: &dyn Progress,
) -> Result<(), RunError> {
    // a stop in these stages keeps the complete search: the outcome is partial
    let stopped = |out: &mut SearchOutcome| {
        out.interrupted |= progress.stopped();
        out.interrupted
    };
    // best grid point  =>  refined optimum
    progress.stage("refinement");
    let refined = match (&out.grid_best, cfg.search.refine.unwrap_or(true)) {
        (Some(b), true) => {
            let (r, n) = ctx.refine(b, 40, &|| progress.stopped());
            out.refine_evaluations = n;
            Some(r)
        }
        (Some(b), false) => Some(b.clone()),
        (None, _) => None,
    };
    // a refined point off the grid is certified too; if it fails, or certifies above
    // the grid optimum, the certified grid optimum stands
    let refined = match (out.certification.is_some(), refined) {
        (true, Some(mut r)) if r.clearance.is_empty() => {
            certify::apply(ctx, cell, &mut r);
            let grid = out.grid_best.as_ref().map_or(f64::INFINITY, |g| g.score);
            if r.feasible && r.score <= grid {
                Some(r)
            } else {
                if let Some(c) = out.certification.as_mut() {
                    c.refined_failure = Some(if r.feasible {
                        format!("certified J_S {:.1} above the grid optimum's", r.j_s)
                    } else {
                        r.reason.clone()
                    });
                }
                out.grid_best.clone()
            }
        }
        (_, r) => r,
    };
    out.refined = refined.clone();
    if stopped(out) {
        return Ok(());
    }
    // [compare] edge_point  =>  its candidate
    if let Some(p) = cfg.compare.as_ref().and_then(|c| c.edge_point.as_ref()) {
        progress.stage("edge point");
        let point = vec3(p);
        let mut warm = vec![None; ctx.boxes.len()];
        let result = ctx.evaluate(point, &mut warm);
        let mut edge = Candidate::of(usize::MAX, usize::MAX, f64::NAN, f64::NAN, point, result);
        if ctx.moves.is_some() && edge.feasible {
            certify::apply(ctx, cell, &mut edge);
        } else if let Some(cell) = cell.filter(|_| edge.feasible) {
            // evaluated with the speed limits already (`ctx` has them)
            cell.apply(ctx, &mut edge);
        }
        out.edge = Some(edge);
    }
    if stopped(out) {
        return Ok(());
    }
    // optimum  =>  whole stack, energy-optimal against poly7
    if let Some(r) = &refined {
        progress.stage("whole stack");
        let prototype = cfg
            .compare
            .as_ref()
            .and_then(|c| c.prototype)
            .unwrap_or(true);
        let sim = cfg.simulation.as_ref();
        let bench = prototype.then(|| Bench {
            robot,
            nominal: rdm,
            settings: vpm_settings(sim, defaults::friction::PICK_POINT),
            settle: sim
                .map(|s| value_or(&s.settle, defaults::settle::PICK_POINT))
                .unwrap_or(defaults::settle::PICK_POINT),
            feedforward: feedforward_of(sim),
        });
        // the empty gripper  =>  the return moves' model (the RNEA of the URDF without
        // the payload: the paper publishes no model of the empty robot) and prototype
        let empty_robot = empty_gripper(robot)?;
        let empty_rdm = crate::experiments::robot::rdm(&empty_robot)?;
        let empty_core = planning::reduced_core(CoreKind::Urdf, &empty_rdm)?;
        let empty_model =
            RobotModel::palletizer_keeping_yaw(&empty_core, &empty_robot.drives, GRID_YAW);
        let empty = Empty {
            ctx: Context {
                model: &empty_model,
                ..ctx.clone()
            },
            robot: &empty_robot,
            nominal: &empty_rdm,
        };
        match compare::whole_stack(ctx, &empty, r.point, bench.as_ref(), progress) {
            Ok(c) => out.comparison = Some(c),
            Err(RunError::Interrupted) => out.interrupted = true,
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

/// `[search]`, `[planning]`  =>  everything a candidate evaluation needs (the grid
/// stage's: no speed rows).
pub fn context<'a>(
    cfg: &Config,
    robot: &Robot,
    model: &'a RobotModel<'a>,
    kin: &'a PalletizerKinematics,
    stack: &Stack,
    box_theta: Vec<[f64; 4]>,
) -> Context<'a> {
    let p = cfg.planning.as_ref();
    let boundary = planning::boundary(p, defaults::jerk_penalty::PICK_POINT);
    let limits: Vec<f64> = robot
        .drives
        .iter()
        .take(3)
        .map(|d| d.torque_limit())
        .collect();
    let basis = planning::basis(p, defaults::basis::PICK_POINT);
    let se = &cfg.search;
    Context {
        model,
        kin,
        stack: stack.clone(),
        boxes: stack.boxes(),
        box_theta,
        grid: Grid {
            elevations: *se.elevations.get_ref() as usize,
            azimuths: *se.azimuths.get_ref() as usize,
            d_min: *se.d_min.get_ref(),
        },
        mean_speed: *se.mean_speed.get_ref(),
        boundary,
        limits: planning::torque_limits(p).then_some(limits),
        // the grid stage: J without speed rows (a lower bound of the speed-limited J_S);
        // the certification and the refinement re-plan with them (`Context::solve_j`);
        // the grid objective has its speed limits in its JointLimits
        speed_limits: None,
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
        clearance: value_or(&se.clearance, STACK_CLEARANCE),
        prune: se.prune.unwrap_or(false),
        joint_limits: (0..3).map(|k| (kin.lower[k], kin.upper[k])).collect(),
        objective: match p.and_then(|p| p.objective).unwrap_or(ObjectiveKind::J) {
            ObjectiveKind::J => Objective::J,
            ObjectiveKind::GridEnergy => Objective::GridEnergy(planning::joint_limits(
                &robot.desc,
                &robot.drives,
                3,
                planning::torque_limits(p),
            )),
        },
        // joints 1-3 and joint 4 (keeping the grid's yaw) on the bus: the grid stage's
        // and the certification's objective alike
        grid_model: GridModel::of_model(&robot.drives, model, robot.drives.bus().regeneration()),
        // the grid stage plans one transfer per task; the certification the moves
        moves: None,
    }
}

/// `[search] lift, approach`  =>  the certification's palletizing moves (None without
/// them): the drive limits of every plan (peak torque as `[planning] torque_limits`
/// says, torque-speed line, link speed), the direct method's basis, 1 ms output.
pub fn search_moves(cfg: &Config, robot: &Robot, ctx: &Context) -> Option<SearchMoves> {
    let se = &cfg.search;
    let (l, a) = (se.lift.as_ref()?, se.approach.as_ref()?);
    let basis = ctx.options.basis;
    Some(SearchMoves {
        lift: *l.get_ref(),
        approach: *a.get_ref(),
        limits: planning::joint_limits(
            &robot.desc,
            &robot.drives,
            3,
            planning::torque_limits(cfg.planning.as_ref()),
        ),
        options: MovesOptions {
            direct: DirectOptions {
                basis,
                quadrature: (3 * basis).max(40),
                output_dt: 1e-3,
                ..Default::default()
            },
            ..Default::default()
        },
    })
}
