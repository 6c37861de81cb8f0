//! The run of an energy comparison, as named stages: task ends, planning model, the
//! energy-optimal plan, the baselines, the prototype measurements, the trials, the
//! bounds.

use super::config::{Config, EnergyBounds, TaskSection};
use super::moves;
use super::plan::{self, Method};
use super::trials::{self, Bench, TrialSettings};
use super::{
    BoundsResult, EnergyComparison, JointLimitHit, LimitInterval, PlannerReport, PolicyValues,
    SegmentTimes, SpeedExcess, TrajectoryMetrics, Trial,
};
use crate::cell::ContactSet;
use crate::drives::{Drives, Regeneration};
use crate::dynamics::core::RigidCore;
use crate::energy_optimal::direct::JointLimits;
use crate::energy_optimal::direct::{GRID_CONSTRAINT_TOLERANCE, MovesObjective, MovesOptions};
use crate::energy_optimal::grid::{GridModel, grid_energy_of};
use crate::energy_optimal::path::PathConstraint;
use crate::energy_optimal::{Problem, RobotModel, Solution, energy_metrics};
use crate::experiments::clearance;
use crate::experiments::config::{MethodKind, Robot, value_or};
use crate::experiments::defaults::{self, MAX_METHOD_DIFFERENCE_PERCENT, TRAPEZOID_ACCEL_FRACTION};
use crate::experiments::path_clearance::{CellPath, planning_checker};
use crate::experiments::playback::{
    TrajectoryClone, WithHeld, feedforward_of, play_servo, vpm_settings,
};
use crate::experiments::robot::{endpoint, kinematics, rdm};
use crate::experiments::stats::{mean_std, reduction};
use crate::experiments::{Progress, RunError, planning};
use crate::kinematics::{PalletizerKinematics, flange_yaw};
use crate::trajectory::Trajectory;
use crate::trajectory::{Poly7, Trapezoid};
use crate::virtual_prototype::{VpmRecord, VpmSettings};

/// The task's ends, tool-point distance (m) and running time (s), and how the planner
/// treats theta4: held (`keep_yaw` None), or following theta1 so that the box keeps
/// the yaw `theta1 + theta4` it has at both ends (`keep_yaw = Some(yaw)`).
struct Task {
    pick: [f64; 4],
    place: [f64; 4],
    distance: f64,
    duration: f64,
    keep_yaw: Option<f64>,
}

/// `[task]`  =>  joint-space ends, distance, running time (given, or eq. (11)).
fn task(t: &TaskSection, kin: &PalletizerKinematics) -> Result<Task, RunError> {
    let pick = endpoint("task.pick", &t.pick, kin)?;
    let place = endpoint("task.place", &t.place, kin)?;
    let (yaw_pick, yaw_place) = (flange_yaw(&pick), flange_yaw(&place));
    let keep_yaw = if (pick[3] - place[3]).abs() <= 1e-12 {
        None
    } else if (yaw_pick - yaw_place).abs() <= 1e-12 {
        Some(yaw_pick)
    } else {
        return Err(RunError::input(
            "task.place",
            &t.place,
            format!(
                "the planner holds theta4 or keeps the box's yaw theta1 + theta4: give the same theta4, or the same yaw, for pick and place (got theta4 {:.4} and {:.4} rad, yaw {yaw_pick:.4} and {yaw_place:.4} rad)",
                pick[3], place[3]
            ),
        ));
    };
    let p_pick = kin.tool_position(&pick);
    let p_place = kin.tool_position(&place);
    let distance = ((0..3)
        .map(|i| (p_pick[i] - p_place[i]).powi(2))
        .sum::<f64>())
    .sqrt();
    let duration = match (&t.duration, &t.mean_speed) {
        (Some(d), _) => *d.get_ref(),
        (None, Some(v)) => distance / *v.get_ref(),
        (None, None) => {
            return Err(RunError::Input {
                key: "task".into(),
                span: None,
                message: "give exactly one of 'duration' (s) or 'mean_speed' (m/s)".into(),
            });
        }
    };
    Ok(Task {
        pick,
        place,
        distance,
        duration,
        keep_yaw,
    })
}

/// Run an energy comparison, then check every played trajectory against the `[cell]`
/// and the joint limits (planned angles, on the first record's samples).
pub fn run(
    cfg: &Config,
    robot: &Robot,
    progress: &dyn Progress,
) -> Result<EnergyComparison, RunError> {
    let mut v = compare(cfg, robot, progress)?;
    progress.stage("clearance");
    let played = (v.trajectories.iter().zip(&v.metrics).zip(&v.segments)).map(|((tr, m), s)| {
        let seg = s.map(|s| (s.lift_end_s, s.approach_start_s));
        (m.name.as_str(), tr.as_ref(), seg)
    });
    let t = v.records[0].times();
    (v.checks, v.cell) = clearance::check_all_moves(cfg.cell.as_ref(), robot, &t, played)?;
    for (c, rec) in v.checks.iter_mut().zip(&v.records) {
        clearance::add_measured(c, robot, rec);
    }
    if v.moves.is_none() {
        v.clearance_constraint = super::clearance_constraint::status(&v.checks);
    }
    v.returns = Some(super::returns::run(cfg, robot, &v, progress)?);
    Ok(v)
}

/// The comparison's stages up to the bounds.
fn compare(
    cfg: &Config,
    robot: &Robot,
    progress: &dyn Progress,
) -> Result<EnergyComparison, RunError> {
    // robot, [task]  =>  task ends
    let kin = kinematics(robot)?;
    let tk = task(&cfg.task, &kin)?;
    let (pick, place) = (tk.pick, tk.place);
    // [planning]  =>  planning model and problem
    let p = cfg.planning.as_ref();
    let core_kind = planning::core_kind(p);
    let rdm = rdm(robot)?;
    let core = planning::reduced_core(core_kind, &rdm)?;
    let drives = robot.drives.clone();
    let model = planning_model(&tk, &core, &drives);
    let limits = [0, 1, 2].map(|k| drives[k].torque_limit());
    let use_limits = planning::torque_limits(p);
    let problem = Problem {
        model: &model,
        start: pick[..3].to_vec(),
        goal: place[..3].to_vec(),
        duration: tk.duration,
        boundary: planning::boundary(p, defaults::jerk_penalty::ENERGY_COMPARISON),
        torque_limits: use_limits.then(|| limits.to_vec()),
        speed_limits: Some(planning::speed_limits(&robot.desc, &robot.drives)),
    };
    // problem  =>  energy-optimal solution, checked by the other method
    progress.stage("planning");
    if progress.stopped() {
        return Err(RunError::Interrupted);
    }
    let how = Method {
        method: p.and_then(|p| p.method).unwrap_or(MethodKind::Direct),
        check: p.and_then(|p| p.check_with_other).unwrap_or(true),
        basis: planning::basis(p, defaults::basis::ENERGY_COMPARISON),
        core: core_kind,
    };
    let policy = drives.bus().regeneration();
    let mv = moves::spec(&cfg.task)?;
    let pl = plan_all(
        cfg,
        robot,
        (&kin, &tk),
        &problem,
        &how,
        mv.as_ref(),
        progress,
    )?;
    let Plans {
        planner,
        grid_planner,
        grid,
        jl,
        trajectories,
        segments,
    } = pl;
    // trajectories  =>  model metrics and nominal prototype records
    let sim = cfg.simulation.as_ref();
    let settings = vpm_settings(sim, defaults::friction::ENERGY_COMPARISON);
    let settle = sim
        .map(|s| value_or(&s.settle, defaults::settle::ENERGY_COMPARISON))
        .unwrap_or(defaults::settle::ENERGY_COMPARISON);
    let bench = Bench {
        robot,
        nominal: &rdm,
        settings: &settings,
        settle,
        feedforward: feedforward_of(sim),
    };
    let how = Measure {
        model: &model,
        grid: &grid,
        limits: &limits,
        speed: &jl,
    };
    let (metrics, records) = measure_all(&trajectories, &how, &bench, progress)?;
    // optima, poly7  =>  Table 2 trials
    let ts = TrialSettings::from_section(cfg.trials.as_ref());
    let [p7, _, opt, gopt] = [0, 1, 2, 3].map(|k| &*trajectories[k] as &dyn Trajectory);
    let trials = trials::run(&ts, &bench, [opt, p7, gopt], policy, progress)?;
    // metrics, trials  =>  bounds
    let bounds = bounds(
        cfg.bounds.as_ref(),
        &metrics,
        &trials,
        &planner,
        &limits,
        use_limits,
    );
    Ok(EnergyComparison {
        scenario: cfg.name.clone(),
        description: cfg.description.clone(),
        pick,
        place,
        duration: tk.duration,
        distance: tk.distance,
        planner,
        grid_planner,
        policy,
        feedforward: bench.feedforward,
        metrics,
        trajectories,
        records,
        trials,
        trials_payload_tolerance: ts.payload_tolerance,
        trials_friction_tolerance: ts.friction_tolerance,
        bounds,
        active_names: robot.active_names(),
        limits,
        checks: Vec::new(),
        cell: Vec::new(),
        moves: mv,
        segments,
        clearance_constraint: Vec::new(),
        returns: None,
    })
}

/// problem, moves  =>  the four plans: the paper's point-to-point task, or palletizing
/// moves.
fn plan_all(
    cfg: &Config,
    robot: &Robot,
    (kin, tk): (&PalletizerKinematics, &Task),
    problem: &Problem<RobotModel>,
    how: &Method,
    mv: Option<&moves::Moves>,
    progress: &dyn Progress,
) -> Result<Plans, RunError> {
    let p = cfg.planning.as_ref();
    let af = p
        .map(|p| value_or(&p.trapezoid_accel_fraction, TRAPEZOID_ACCEL_FRACTION))
        .unwrap_or(TRAPEZOID_ACCEL_FRACTION);
    let limits = [0, 1, 2].map(|k| robot.drives[k].torque_limit());
    match mv {
        None => point_to_point(problem, robot, how, &limits, tk, af, progress),
        Some(m) => {
            let h = MovesHow {
                cfg,
                robot,
                kin,
                tk,
                moves: m,
                basis: how.basis,
                core: how.core,
                af,
                use_limits: planning::torque_limits(p),
            };
            palletizing(problem, &h, progress)
        }
    }
}

/// The planned trajectories and their planners' reports.
struct Plans {
    planner: PlannerReport,
    grid_planner: plan::GridPlanReport,
    grid: GridModel,
    jl: Vec<JointLimits>,
    /// poly7, trapezoid, J-optimal, grid-optimal (4 joints each), and their segment
    /// times (palletizing moves).
    trajectories: Vec<Box<dyn TrajectoryClone>>,
    segments: Vec<Option<SegmentTimes>>,
}

/// The paper's point-to-point task: the J optimum checked by the other method, the
/// certified grid optimum, and the baselines.
fn point_to_point(
    problem: &Problem<RobotModel>,
    robot: &Robot,
    how: &Method,
    limits: &[f64; 3],
    tk: &Task,
    af: f64,
    progress: &dyn Progress,
) -> Result<Plans, RunError> {
    let (sol, planner) = plan::solve(problem, how, limits)?;
    // problem, drive model  =>  grid-energy optimum under the drive file's policy, certified
    progress.stage("planning: grid energy");
    if progress.stopped() {
        return Err(RunError::Interrupted);
    }
    let use_limits = problem.torque_limits.is_some();
    let (grid, jl, gsol, grid_planner) = grid_plan(problem, robot, how.basis, use_limits)?;
    // solutions  =>  the four trajectories (4 joints each)
    let (_, _, _, trajectories) = self::trajectories(tk, &sol, &gsol, af)?;
    Ok(Plans {
        planner,
        grid_planner,
        grid,
        jl,
        trajectories,
        segments: vec![None; 4],
    })
}

/// What a palletizing task is planned with.
struct MovesHow<'a> {
    cfg: &'a Config,
    robot: &'a Robot,
    kin: &'a PalletizerKinematics,
    tk: &'a Task,
    moves: &'a moves::Moves,
    basis: usize,
    core: crate::dynamics::core::CoreKind,
    af: f64,
    use_limits: bool,
}

/// A palletizing task (`moves`): the three-segment baselines and the certified J- and
/// grid-optimal moves, with the `[cell]`'s clearance rule as a path constraint.
fn palletizing(
    problem: &Problem<RobotModel>,
    h: &MovesHow,
    progress: &dyn Progress,
) -> Result<Plans, RunError> {
    let (robot, tk) = (h.robot, h.tk);
    // the baselines first: their keys are checked before the optima are planned
    let ends = (&tk.pick, &tk.place);
    let [b0, b1] = moves::baselines(&h.cfg.task, h.kin, ends, tk.duration, h.moves, h.af)?;
    let drives = &robot.drives;
    // joints 1-3 and joint 4 (held or keeping the yaw) on the bus, as `grid_plan`
    let grid = GridModel::of_model(drives, problem.model, drives.bus().regeneration());
    let jl = planning::joint_limits(&robot.desc, drives, 3, h.use_limits);
    let checker = clearance::checker(h.cfg.cell.as_ref(), robot)?;
    let contacts = match (&checker, h.cfg.cell.as_ref()) {
        (Some(ch), Some(c)) => Some(clearance::task_contacts(c, ch)),
        _ => None,
    };
    // the planner's copy of the cell (`path_clearance::planning_checker`)
    let tol = MovesOptions::default().path_tolerance;
    let planner = checker.as_ref().map(|ch| planning_checker(ch, tol));
    let path = match (&planner, contacts) {
        (Some(ch), Some((lift, approach))) => Some(CellPath {
            checker: ch,
            lift,
            approach,
            transfer: ContactSet::none(),
            keep_yaw: tk.keep_yaw,
            held: tk.pick[3],
        }),
        _ => None,
    };
    let setting = moves::Setting {
        problem,
        kin: h.kin,
        moves: h.moves,
        grid: &grid,
        limits: &jl,
        path: path.as_ref().map(|p| p as &dyn PathConstraint),
        basis: h.basis,
    };
    let cj = moves::optimum(&setting, MovesObjective::J)?;
    progress.stage("planning: grid energy");
    if progress.stopped() {
        return Err(RunError::Interrupted);
    }
    let cg = moves::optimum(&setting, MovesObjective::GridEnergy)?;
    let held = |s: &Solution, name: &str| played(tk, s, name);
    let segments = vec![
        Some(moves::baseline_segments(&b0)),
        Some(moves::baseline_segments(&b1)),
        Some(moves::plan_segments(&cj.plan)),
        Some(moves::plan_segments(&cg.plan)),
    ];
    let trajectories: Vec<Box<dyn TrajectoryClone>> = vec![
        Box::new(b0),
        Box::new(b1),
        Box::new(held(&cj.plan.solution, NAMES[2])),
        Box::new(held(&cg.plan.solution, NAMES[3])),
    ];
    Ok(Plans {
        planner: moves::planner_report(&cj, h.core),
        grid_planner: moves::grid_report(&cg, &grid, h.basis),
        grid,
        jl,
        trajectories,
        segments,
    })
}

/// The planning model of the task: joint 4 held at the pick's theta4, or following
/// joint 1 so that the box keeps its yaw.
fn planning_model<'a>(tk: &Task, core: &'a RigidCore, drives: &'a Drives) -> RobotModel<'a> {
    match tk.keep_yaw {
        Some(yaw) => RobotModel::palletizer_keeping_yaw(core, drives, yaw),
        None => RobotModel::palletizer(core, drives, tk.pick[3]),
    }
}

/// The grid model of the drive file's policy, the joint limits, and the certified
/// grid-energy optimum with its report.
fn grid_plan(
    problem: &Problem<RobotModel>,
    robot: &Robot,
    basis: usize,
    use_limits: bool,
) -> Result<(GridModel, Vec<JointLimits>, Solution, plan::GridPlanReport), RunError> {
    let drives = &robot.drives;
    // joints 1-3 and joint 4 (held or keeping the yaw) on the bus
    let grid = GridModel::of_model(drives, problem.model, drives.bus().regeneration());
    let jl = planning::joint_limits(&robot.desc, drives, 3, use_limits);
    let (gsol, report) = plan::solve_grid(problem, &grid, &jl, basis)?;
    Ok((grid, jl, gsol, report))
}

/// The trajectories of the comparison, in this order.
pub const NAMES: [&str; 4] = ["poly7", "trapezoid", "energy_optimal", "grid_optimal"];

/// The four trajectories the prototype plays.
type Four = (Poly7, WithHeld, WithHeld, Vec<Box<dyn TrajectoryClone>>);

/// A planned solution (joints 1-3) as the 4-joint trajectory the prototype plays, named
/// `name`: joint 4 held at the pick's theta4, or following joint 1 (the box's yaw kept).
fn played(tk: &Task, s: &Solution, name: &str) -> WithHeld {
    let mut inner = s.trajectory.clone();
    inner.name = name.into();
    WithHeld {
        inner,
        held: if tk.keep_yaw.is_some() {
            vec![]
        } else {
            vec![tk.pick[3]]
        },
        keep_yaw: tk.keep_yaw,
    }
}

/// The baselines (poly7, trapezoid with acceleration fraction `af`) and the J and grid
/// optima, as the 4-joint trajectories the prototype plays (joint 4 held by the optima).
fn trajectories(tk: &Task, sol: &Solution, gsol: &Solution, af: f64) -> Result<Four, RunError> {
    let model_err = |e: crate::trajectory::TrajectoryError| RunError::Model(e.to_string());
    let p7 = Poly7::new(&tk.pick, &tk.place, tk.duration).map_err(model_err)?;
    let tz = Trapezoid::new(&tk.pick, &tk.place, tk.duration, af).map_err(model_err)?;
    let held = |s: &Solution, name: &str| played(tk, s, name);
    let opt = held(sol, NAMES[2]);
    let gopt = held(gsol, NAMES[3]);
    let all: Vec<Box<dyn TrajectoryClone>> = vec![
        Box::new(p7.clone()),
        Box::new(tz),
        Box::new(opt.clone()),
        Box::new(gopt.clone()),
    ];
    Ok((p7, opt, gopt, all))
}

/// What a trajectory is measured with: the planning model, its grid model, the motor
/// torque limits, the joint limits (speeds).
struct Measure<'a> {
    model: &'a RobotModel<'a>,
    grid: &'a GridModel,
    limits: &'a [f64; 3],
    speed: &'a [JointLimits],
}

/// Per planned joint, the peak planned link speed when it exceeds its limit (1 ms) by more
/// than the planners' accepted violation ([`GRID_CONSTRAINT_TOLERANCE`], 1e-4 relative):
/// a plan that sits on its speed limit within the solver's tolerance is not an excess.
/// Measured on palletizing_cycle: the J-optimal move peaked at 2.531 rad/s against 2.531
/// and was listed as exceeding it before this tolerance.
fn speed_excess(tr: &dyn TrajectoryClone, limits: &[JointLimits]) -> Vec<SpeedExcess> {
    let steps = (tr.duration() / 1e-3).ceil().max(1.0) as usize;
    let h = tr.duration() / steps as f64;
    let mut peak = vec![(0.0f64, 0.0f64); limits.len()];
    for i in 0..=steps {
        let t = i as f64 * h;
        let (_, dq, _) = tr.at(t);
        for (k, p) in peak.iter_mut().enumerate() {
            if dq[k].abs() > p.0 {
                *p = (dq[k].abs(), t);
            }
        }
    }
    peak.iter()
        .enumerate()
        .filter(|(k, p)| p.0 > limits[*k].speed * (1.0 + GRID_CONSTRAINT_TOLERANCE))
        .map(|(k, p)| SpeedExcess {
            joint: k + 1,
            time_s: p.1,
            speed: p.0,
            limit: limits[k].speed,
        })
        .collect()
}

/// Every trajectory's metrics and nominal prototype record, in the order of [`NAMES`].
fn measure_all(
    trajectories: &[Box<dyn TrajectoryClone>],
    how: &Measure,
    bench: &Bench,
    progress: &dyn Progress,
) -> Result<(Vec<TrajectoryMetrics>, Vec<VpmRecord>), RunError> {
    let mut metrics = Vec::new();
    let mut records = Vec::new();
    for (tr, name) in trajectories.iter().zip(NAMES) {
        progress.stage(&format!("prototype: {name}"));
        if progress.stopped() {
            return Err(RunError::Interrupted);
        }
        let (m, rec) = measure(name, tr.as_ref(), how, bench)?;
        metrics.push(m);
        records.push(rec);
    }
    Ok((metrics, records))
}

/// One trajectory's model metrics (J, E, peak motor torque, grid energy) and its
/// nominal prototype record (E_a, grid energy, balance).
fn measure(
    name: &str,
    tr: &dyn TrajectoryClone,
    how: &Measure,
    bench: &Bench,
) -> Result<(TrajectoryMetrics, VpmRecord), RunError> {
    let limits = how.limits;
    let (j, e, peak) = energy_metrics(how.model, tr, 1e-3);
    let mg = grid_energy_of(how.model, how.grid, tr, 1e-3);
    let rec = play(tr, bench)?;
    let en = &rec.summary.energy;
    let grid = Regeneration::ALL.map(|p| en.under(p).grid);
    let sum = |v: &Vec<f64>| v.iter().sum::<f64>();
    let saturation: Vec<LimitInterval> = rec
        .summary
        .saturation
        .iter()
        .map(|e| LimitInterval {
            joint: e.joint + 1,
            start_s: e.start,
            duration_s: e.duration,
            peak_nm: e.peak,
            limit_nm: e.limit,
        })
        .collect();
    let max_tm = [peak[0], peak[1], peak[2]];
    let p = &rec.summary.peak_motor_torque;
    let m = TrajectoryMetrics {
        name: name.to_string(),
        j,
        e,
        ea_signed: rec.summary.energy_signed,
        ea_positive: rec.summary.energy_positive,
        max_tm,
        max_tm_vpm: [p[0], p[1], p[2]],
        limits: *limits,
        within_limits: (0..3).all(|k| max_tm[k] <= limits[k] * (1.0 + 1e-6)),
        e_grid_model: PolicyValues::from_all(mg.grid),
        copper_model: mg.copper,
        e_grid: PolicyValues::from_all(grid),
        e_grid_wh: PolicyValues::from_all(grid.map(|g| g / 3600.0)),
        copper_vpm: sum(&en.copper),
        inverter_vpm: sum(&en.inverter),
        e_balance_residual: en.under(Regeneration::BrakeResistor).balance_residual,
        saturation_s: saturation.iter().fold(0.0, |a, s| a + s.duration_s),
        saturation,
        speed_exceeded: speed_excess(tr, how.speed),
        joint_limit_hits: rec
            .summary
            .position_limit_hits
            .iter()
            .map(|x| JointLimitHit {
                joint: x.joint + 1,
                start_s: x.start,
                duration_s: x.duration,
                limit_rad: x.limit,
                beyond_rad: x.peak,
            })
            .collect(),
        limit_work_unmeasured: rec.summary.energy.limits_hit,
    };
    Ok((m, rec))
}

/// Play a trajectory in the nominal prototype.
fn play(tr: &dyn TrajectoryClone, bench: &Bench) -> Result<VpmRecord, RunError> {
    let settings: &VpmSettings = bench.settings;
    play_servo(
        tr,
        &bench.robot.desc,
        &bench.robot.drives,
        bench.nominal,
        &bench.robot.drives,
        settings,
        bench.settle,
        bench.feedforward,
    )
}

/// The regression bounds and whether they hold.
fn bounds(
    b: Option<&EnergyBounds>,
    metrics: &[TrajectoryMetrics],
    trials: &[Trial],
    planner: &PlannerReport,
    limits: &[f64; 3],
    use_limits: bool,
) -> BoundsResult {
    let get = |f: fn(&EnergyBounds) -> &Option<toml::Spanned<f64>>| {
        b.and_then(|x| f(x).as_ref().map(|v| *v.get_ref()))
    };
    let reduction_j = reduction(metrics[0].j, metrics[2].j);
    let reduction_ea = reduction(metrics[0].ea_positive, metrics[2].ea_positive);
    let reduction_trials = if trials.is_empty() {
        None
    } else {
        let (mo, _) = mean_std(
            &trials
                .iter()
                .map(|t| t.optimal_ea_positive)
                .collect::<Vec<_>>(),
        );
        let (mp, _) = mean_std(
            &trials
                .iter()
                .map(|t| t.poly7_ea_positive)
                .collect::<Vec<_>>(),
        );
        Some(reduction(mp, mo))
    };
    let mut br = BoundsResult {
        min_reduction_j: get(|x| &x.min_reduction_j),
        min_reduction_ea: get(|x| &x.min_reduction_ea),
        min_reduction_trials: get(|x| &x.min_reduction_trials),
        max_method_difference: get(|x| &x.max_method_difference)
            .or(Some(MAX_METHOD_DIFFERENCE_PERCENT)),
        reduction_j,
        reduction_ea,
        reduction_trials,
        all_hold: true,
    };
    let mut ok = true;
    if let Some(m) = br.min_reduction_j {
        ok &= reduction_j >= m;
    }
    if let Some(m) = br.min_reduction_ea {
        ok &= reduction_ea >= m;
    }
    if let (Some(m), Some(r)) = (br.min_reduction_trials, reduction_trials) {
        ok &= r >= m;
    }
    if let (Some(m), Some(d)) = (br.max_method_difference, planner.check_difference_percent) {
        // compare like with like: only when the limits are inactive at the optimum
        let inactive = metrics[2]
            .max_tm
            .iter()
            .zip(limits)
            .all(|(p, l)| *p < 0.999 * l);
        if inactive {
            ok &= d <= m;
        }
    }
    ok &= metrics[2].within_limits || !use_limits;
    br.all_hold = ok;
    br
}
