//! Energy comparison, the paper's Fig. 6 and Table 2: one pick-and-place task planned as
//! a 7th-degree polynomial, a trapezoidal-velocity profile and an energy-optimal
//! trajectory ([`crate::energy_optimal`]); each is evaluated by the model (J of
//! equation (10), E of equation (9), peak motor torque against the limits of
//! equation (11)) and played through the virtual prototype, whose motors are driven by
//! the PD + feedforward position loop (drive mode (b)) with the simulation-only friction
//! on, giving E_a of equation (23). The Table 2 analogue repeats the prototype runs of
//! the polynomial and the optimum with seeded perturbations of payload mass and friction
//! while the planner keeps the nominal model.

use crate::description::Description;
use crate::drives::Drives;
use crate::energy_optimal::direct::{self, DirectOptions};
use crate::energy_optimal::indirect::{self, IndirectOptions};
use crate::energy_optimal::{Problem, RobotModel, Solution, energy_metrics};
use crate::rdm::Rdm;
use crate::rigid_core::{CoreKind, RigidCore};
use crate::rng::SplitMix64;
use crate::scenario::{MethodKind, Scenario, ScenarioError};
use crate::trajectory::{Poly7, Sampled, Trajectory, Trapezoid};
use crate::validation::RunError;
use crate::virtual_prototype::{
    DriveMode, ServoCommands, ServoGains, VirtualPrototype, VpmError, VpmRecord, VpmSettings,
};
use serde::Serialize;

/// A planned trajectory of joints 1-3 with joint 4 held: the 4-joint trajectory the
/// prototype plays.
#[derive(Debug, Clone)]
pub struct WithHeld {
    pub inner: Sampled,
    pub held: Vec<f64>,
}

impl Trajectory for WithHeld {
    fn duration(&self) -> f64 {
        self.inner.duration()
    }
    fn n(&self) -> usize {
        self.inner.n() + self.held.len()
    }
    fn name(&self) -> &str {
        self.inner.name()
    }
    fn eval(&self, t: f64, q: &mut [f64], dq: &mut [f64], ddq: &mut [f64]) {
        let p = self.inner.n();
        self.inner.eval(t, &mut q[..p], &mut dq[..p], &mut ddq[..p]);
        for (j, h) in self.held.iter().enumerate() {
            q[p + j] = *h;
            dq[p + j] = 0.0;
            ddq[p + j] = 0.0;
        }
    }
}

/// One trajectory's metrics.
#[derive(Debug, Clone, Serialize)]
pub struct TrajectoryMetrics {
    pub name: String,
    /// Eq. (10), N²·m²·s (model, joints 1-3).
    pub j: f64,
    /// Eq. (9), J (model).
    pub e: f64,
    /// Eq. (23) in the prototype, nominal, signed (regeneration counted), J.
    pub ea_signed: f64,
    /// Eq. (23) with positive power only, J.
    pub ea_positive: f64,
    /// Peak |T_m| per joint 1-3 (model), N·m, motor side.
    pub max_tm: [f64; 3],
    /// Peak |T_m| per joint 1-3 in the prototype, N·m.
    pub max_tm_vpm: [f64; 3],
    pub limits: [f64; 3],
    pub within_limits: bool,
}

/// One perturbed trial (Table 2 analogue).
#[derive(Debug, Clone, Serialize)]
pub struct Trial {
    pub payload_mass_kg: f64,
    pub friction_scale: f64,
    /// E_a (signed, positive) of the energy-optimal and the polynomial trajectory, J.
    pub optimal_ea_signed: f64,
    pub optimal_ea_positive: f64,
    pub poly7_ea_signed: f64,
    pub poly7_ea_positive: f64,
}

/// The planner's report.
#[derive(Debug, Clone, Serialize)]
pub struct PlannerReport {
    pub method: String,
    pub boundary: String,
    pub core: CoreKind,
    pub iterations: usize,
    pub boundary_residual: f64,
    pub solver_residual: f64,
    /// J of the planned joints (eq. (10)) as the planner reports it, N²·m²·s.
    pub j: f64,
    /// The minimised objective (J plus the jerk penalty term).
    pub objective: f64,
    pub limits_met: Option<bool>,
    /// The other method's J on the same problem, and the relative difference, %.
    pub check_method: Option<String>,
    pub check_j: Option<f64>,
    pub check_difference_percent: Option<f64>,
    pub check_iterations: Option<usize>,
    pub wall_time_s: f64,
}

/// Everything an energy comparison produced.
#[derive(Debug, Clone)]
pub struct EnergyComparison {
    pub scenario: String,
    pub description: String,
    pub pick: [f64; 4],
    pub place: [f64; 4],
    pub duration: f64,
    /// Straight-line distance between the tool points, m.
    pub distance: f64,
    pub planner: PlannerReport,
    pub metrics: Vec<TrajectoryMetrics>,
    /// The trajectories (4 joints) and their nominal prototype records, same order.
    pub trajectories: Vec<Box<dyn TrajectoryClone>>,
    pub records: Vec<VpmRecord>,
    pub trials: Vec<Trial>,
    pub trials_payload_tolerance: f64,
    pub trials_friction_tolerance: f64,
    pub bounds: BoundsResult,
    pub active_names: Vec<String>,
    pub limits: [f64; 3],
}

/// A trajectory that can be cloned into a box (for keeping the played trajectories).
pub trait TrajectoryClone: Trajectory + std::fmt::Debug {
    fn boxed(&self) -> Box<dyn TrajectoryClone>;
}

impl<T: Trajectory + Clone + std::fmt::Debug + 'static> TrajectoryClone for T {
    fn boxed(&self) -> Box<dyn TrajectoryClone> {
        Box::new(self.clone())
    }
}

impl Clone for Box<dyn TrajectoryClone> {
    fn clone(&self) -> Self {
        self.boxed()
    }
}

/// Regression bounds and whether they hold.
#[derive(Debug, Clone, Serialize, Default)]
pub struct BoundsResult {
    pub min_reduction_j: Option<f64>,
    pub min_reduction_ea: Option<f64>,
    pub min_reduction_trials: Option<f64>,
    pub max_method_difference: Option<f64>,
    pub reduction_j: f64,
    pub reduction_ea: f64,
    pub reduction_trials: Option<f64>,
    pub all_hold: bool,
}

/// Reduction of `x` against `base`, per cent.
pub fn reduction(base: f64, x: f64) -> f64 {
    100.0 * (base - x) / base
}

/// Mean and sample standard deviation.
pub fn mean_std(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    if x.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let m = x.iter().sum::<f64>() / n;
    let v = if x.len() > 1 {
        x.iter().map(|a| (a - m).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    (m, v.sqrt())
}

/// Play `plan` through the virtual prototype in drive mode (b): the PD + feedforward
/// position loop on the motors (25 Hz bandwidth, damping 0.8), commands and
/// feedforward from the nominal rigid model `nominal` / `nominal_drives`, for the
/// plan's duration plus `settle`. `desc` and `drives` are the simulated (possibly
/// perturbed) robot.
pub fn play_servo(
    plan: &dyn Trajectory,
    desc: &Description,
    drives: &Drives,
    nominal: &Rdm,
    nominal_drives: &Drives,
    settings: &VpmSettings,
    settle: f64,
) -> Result<VpmRecord, VpmError> {
    let t_end = plan.duration() + settle;
    let (q0, _, _) = plan.at(0.0);
    let m = nominal.mass_matrix(&q0);
    let mjj: Vec<f64> = (0..nominal.n()).map(|k| m[(k, k)]).collect();
    let gains = ServoGains::from_bandwidth(nominal_drives, &mjj, 25.0, 0.8);
    let commands =
        ServoCommands::from_plan(plan, nominal_drives, nominal, settings.output_dt, t_end)?;
    let mut vpm = VirtualPrototype::new(desc, drives, settings)?;
    vpm.simulate(plan, &DriveMode::Servo { gains, commands }, t_end)
}

struct Prototype<'a> {
    desc: &'a Description,
    drives: &'a Drives,
    settings: VpmSettings,
    settle: f64,
    file: String,
}

impl Prototype<'_> {
    fn play(
        &self,
        plan: &dyn Trajectory,
        desc: &Description,
        drives: &Drives,
        nominal: &Rdm,
        nominal_drives: &Drives,
    ) -> Result<VpmRecord, RunError> {
        play_servo(
            plan,
            desc,
            drives,
            nominal,
            nominal_drives,
            &self.settings,
            self.settle,
        )
        .map_err(|e| RunError::Vpm {
            file: self.file.clone(),
            source: e,
        })
    }
}

fn peak3(rec: &VpmRecord) -> [f64; 3] {
    let p = &rec.summary.peak_motor_torque;
    [p[0], p[1], p[2]]
}

/// Run an energy-comparison scenario. `progress(message)` reports stages; returning
/// false interrupts.
pub fn run(
    scn: &Scenario,
    progress: &mut dyn FnMut(&str) -> bool,
) -> Result<EnergyComparison, RunError> {
    let setup = scn.load_robot()?;
    let task = scn
        .raw
        .task
        .as_ref()
        .ok_or_else(|| scn.missing("task", "needs a [task] section"))?;
    let pick = scn.endpoint("task.pick", &task.pick, &setup.kin)?;
    let place = scn.endpoint("task.place", &task.place, &setup.kin)?;
    if (pick[3] - place[3]).abs() > 1e-12 {
        return Err(ScenarioError::Value {
            file: scn.file.clone(),
            line: crate::scenario::line_of(&scn.text, task.place.span().start),
            key: "task.place.theta4".into(),
            message: "the planner holds theta4: give the same theta4 for pick and place".into(),
        }
        .into());
    }
    let p_pick = setup.kin.tool_position(&pick);
    let p_place = setup.kin.tool_position(&place);
    let distance = ((0..3)
        .map(|i| (p_pick[i] - p_place[i]).powi(2))
        .sum::<f64>())
    .sqrt();
    let duration = match (&task.duration, &task.mean_speed) {
        (Some(d), _) => *d.get_ref(),
        (None, Some(v)) => distance / *v.get_ref(),
        _ => unreachable!("checked"),
    };
    let model_err = |m: String| RunError::Model {
        file: scn.file.clone(),
        message: m,
    };
    let planning = scn.raw.planning.clone();
    let core_kind = scn.planning_core();
    let rdm = Rdm::new(&setup.desc).map_err(|e| model_err(e.to_string()))?;
    let core = RigidCore::new(core_kind, rdm.clone())
        .map_err(|e| model_err(e.to_string()))?
        .reduced()
        .map_err(|e| model_err(e.to_string()))?;
    let drives = setup.drives.clone();
    let model = RobotModel::palletizer(&core, &drives, pick[3]);
    let limits = [
        drives.drives[0].torque_limit,
        drives.drives[1].torque_limit,
        drives.drives[2].torque_limit,
    ];
    let use_limits = scn.planning_torque_limits();
    let boundary = scn.planning_boundary(1e-3);
    let method = planning
        .as_ref()
        .and_then(|p| p.method)
        .unwrap_or(MethodKind::Direct);
    let check = planning
        .as_ref()
        .and_then(|p| p.check_with_other)
        .unwrap_or(true);
    let basis = scn.planning_basis(12);
    let problem = Problem {
        model: &model,
        start: pick[..3].to_vec(),
        goal: place[..3].to_vec(),
        duration,
        boundary,
        torque_limits: if use_limits {
            Some(limits.to_vec())
        } else {
            None
        },
    };
    if !progress("planning") {
        return Err(RunError::Interrupted);
    }
    let plan_err = |e: crate::energy_optimal::PlanError| {
        model_err(format!("energy-optimal planning failed: {e}"))
    };
    let dopt = DirectOptions {
        basis,
        quadrature: (3 * basis).max(40),
        ..Default::default()
    };
    let iopt = IndirectOptions::default();
    let t0 = std::time::Instant::now();
    let solve_direct = |p: &Problem<RobotModel>| direct::solve(p, &dopt, None).map(|(s, _)| s);
    let (sol, other): (Solution, Option<Solution>) = match method {
        MethodKind::Direct => {
            let s = solve_direct(&problem).map_err(plan_err)?;
            // the indirect method cannot enforce torque limits: compare on the problem
            // without them, and only when they are inactive at the direct optimum
            let o = if check {
                Some(
                    indirect::solve(
                        &Problem {
                            torque_limits: None,
                            ..problem.clone()
                        },
                        &iopt,
                    )
                    .map_err(plan_err)?,
                )
            } else {
                None
            };
            (s, o)
        }
        MethodKind::Indirect => {
            let s = indirect::solve(&problem, &iopt).map_err(plan_err)?;
            if use_limits && s.limits_met == Some(false) {
                return Err(model_err(format!(
                    "the indirect optimum violates the torque limits (peak {:?} N m against {:?}); the indirect method does not enforce them: use method = \"direct\"",
                    s.max_abs_tm, limits
                )));
            }
            let o = if check {
                Some(solve_direct(&problem).map_err(plan_err)?)
            } else {
                None
            };
            (s, o)
        }
    };
    let wall = t0.elapsed().as_secs_f64();
    let planner = PlannerReport {
        method: sol.method.to_string(),
        boundary: boundary.label(),
        core: core_kind,
        iterations: sol.iterations,
        boundary_residual: sol.boundary_residual,
        solver_residual: sol.solver_residual,
        j: sol.j,
        objective: sol.objective,
        limits_met: sol.limits_met,
        check_method: other.as_ref().map(|o| o.method.to_string()),
        check_j: other.as_ref().map(|o| o.j),
        check_difference_percent: other
            .as_ref()
            .map(|o| 100.0 * (o.objective - sol.objective).abs() / sol.objective),
        check_iterations: other.as_ref().map(|o| o.iterations),
        wall_time_s: wall,
    };
    let af = planning
        .as_ref()
        .and_then(|p| p.trapezoid_accel_fraction.as_ref())
        .map(|v| *v.get_ref())
        .unwrap_or(0.25);
    let p7 = Poly7::new(&pick, &place, duration).map_err(|e| model_err(e.to_string()))?;
    let tz = Trapezoid::new(&pick, &place, duration, af).map_err(|e| model_err(e.to_string()))?;
    let opt = WithHeld {
        inner: {
            let mut s = sol.trajectory.clone();
            s.name = "energy_optimal".into();
            s
        },
        held: vec![pick[3]],
    };
    let trajectories: Vec<Box<dyn TrajectoryClone>> =
        vec![Box::new(p7.clone()), Box::new(tz), Box::new(opt.clone())];
    let names = ["poly7", "trapezoid", "energy_optimal"];
    // prototype: friction on (eq. (23) measured), settle 0.2 s unless given
    let mut settings = crate::validation::vpm_settings(scn);
    settings.friction = scn
        .raw
        .simulation
        .as_ref()
        .and_then(|s| s.friction)
        .unwrap_or(true);
    let settle = scn
        .raw
        .simulation
        .as_ref()
        .and_then(|s| s.settle.as_ref())
        .map(|v| *v.get_ref())
        .unwrap_or(0.2);
    let proto = Prototype {
        desc: &setup.desc,
        drives: &setup.drives,
        settings,
        settle,
        file: scn.file.clone(),
    };
    let mut metrics = Vec::new();
    let mut records = Vec::new();
    for (tr, name) in trajectories.iter().zip(names) {
        if !progress(&format!("prototype: {name}")) {
            return Err(RunError::Interrupted);
        }
        let (j, e, peak) = energy_metrics(&model, tr.as_ref(), 1e-3);
        let rec = proto.play(tr.as_ref(), proto.desc, proto.drives, &rdm, &setup.drives)?;
        let max_tm = [peak[0], peak[1], peak[2]];
        metrics.push(TrajectoryMetrics {
            name: name.to_string(),
            j,
            e,
            ea_signed: rec.summary.energy_signed,
            ea_positive: rec.summary.energy_positive,
            max_tm,
            max_tm_vpm: peak3(&rec),
            limits,
            within_limits: (0..3).all(|k| max_tm[k] <= limits[k] * (1.0 + 1e-6)),
        });
        records.push(rec);
    }
    // Table 2 analogue
    let tr_sec = scn.raw.trials.clone();
    let count = tr_sec
        .as_ref()
        .and_then(|t| t.count.as_ref())
        .map(|v| *v.get_ref() as usize)
        .unwrap_or(10);
    let seed = tr_sec.as_ref().and_then(|t| t.seed).unwrap_or(1);
    let ptol = tr_sec
        .as_ref()
        .and_then(|t| t.payload_tolerance.as_ref())
        .map(|v| *v.get_ref())
        .unwrap_or(0.05);
    let ftol = tr_sec
        .as_ref()
        .and_then(|t| t.friction_tolerance.as_ref())
        .map(|v| *v.get_ref())
        .unwrap_or(0.3);
    let mut rng = SplitMix64::new(seed);
    let mut trials = Vec::new();
    for i in 0..count {
        if !progress(&format!("trial {}/{count}", i + 1)) {
            return Err(RunError::Interrupted);
        }
        let mass = setup.payload_mass * (1.0 + rng.range(-ptol, ptol));
        let fscale = 1.0 + rng.range(-ftol, ftol);
        let mut desc = setup.desc.clone();
        desc.set_link_mass(&setup.payload_link, mass)
            .map_err(|e| model_err(e.to_string()))?;
        let mut dr = setup.drives.clone();
        for d in dr.drives.iter_mut() {
            d.friction_viscous *= fscale;
            d.friction_coulomb *= fscale;
        }
        let ro = proto.play(&opt, &desc, &dr, &rdm, &setup.drives)?;
        let rp = proto.play(&p7, &desc, &dr, &rdm, &setup.drives)?;
        trials.push(Trial {
            payload_mass_kg: mass,
            friction_scale: fscale,
            optimal_ea_signed: ro.summary.energy_signed,
            optimal_ea_positive: ro.summary.energy_positive,
            poly7_ea_signed: rp.summary.energy_signed,
            poly7_ea_positive: rp.summary.energy_positive,
        });
    }
    // bounds
    let b = scn.raw.bounds.clone();
    let get = |f: fn(&crate::scenario::EnergyBounds) -> &Option<toml::Spanned<f64>>| {
        b.as_ref().and_then(|x| f(x).as_ref().map(|v| *v.get_ref()))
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
        max_method_difference: get(|x| &x.max_method_difference).or(Some(0.5)),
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
            .zip(&limits)
            .all(|(p, l)| *p < 0.999 * l);
        if inactive {
            ok &= d <= m;
        }
    }
    ok &= metrics[2].within_limits || !use_limits;
    br.all_hold = ok;
    Ok(EnergyComparison {
        scenario: scn.name().to_string(),
        description: scn.raw.description.clone().unwrap_or_default(),
        pick,
        place,
        duration,
        distance,
        planner,
        metrics,
        trajectories,
        records,
        trials,
        trials_payload_tolerance: ptol,
        trials_friction_tolerance: ftol,
        bounds: br,
        active_names: setup
            .desc
            .active_names()
            .iter()
            .map(|s| s.to_string())
            .collect(),
        limits,
    })
}

/// Serializable summary (`summary.json`).
#[derive(Debug, Serialize)]
pub struct Summary<'a> {
    pub scenario: &'a str,
    pub kind: &'static str,
    pub description: &'a str,
    pub pick_rad: [f64; 4],
    pub place_rad: [f64; 4],
    pub duration_s: f64,
    pub distance_m: f64,
    pub planner: &'a PlannerReport,
    pub trajectories: &'a [TrajectoryMetrics],
    pub reduction_percent: Vec<(String, f64, f64, f64, f64)>,
    pub trials: &'a [Trial],
    pub trials_payload_tolerance: f64,
    pub trials_friction_tolerance: f64,
    pub bounds: &'a BoundsResult,
    pub paper_simulated_reduction_percent: f64,
    pub paper_measured_reduction_percent: f64,
}

impl EnergyComparison {
    pub fn summary(&self) -> Summary<'_> {
        let b = &self.metrics[0];
        Summary {
            scenario: &self.scenario,
            kind: "energy_comparison",
            description: &self.description,
            pick_rad: self.pick,
            place_rad: self.place,
            duration_s: self.duration,
            distance_m: self.distance,
            planner: &self.planner,
            trajectories: &self.metrics,
            reduction_percent: self
                .metrics
                .iter()
                .map(|m| {
                    (
                        m.name.clone(),
                        reduction(b.j, m.j),
                        reduction(b.e, m.e),
                        reduction(b.ea_signed, m.ea_signed),
                        reduction(b.ea_positive, m.ea_positive),
                    )
                })
                .collect(),
            trials: &self.trials,
            trials_payload_tolerance: self.trials_payload_tolerance,
            trials_friction_tolerance: self.trials_friction_tolerance,
            bounds: &self.bounds,
            paper_simulated_reduction_percent:
                crate::paper_model::reported::SIMULATED_REDUCTION_PERCENT,
            paper_measured_reduction_percent:
                crate::paper_model::reported::MEASURED_REDUCTION_PERCENT,
        }
    }
}
