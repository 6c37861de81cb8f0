//! What an energy comparison reports: the printed table with the reductions against
//! poly7 next to the paper's figures, the Table 2 analogue, the bounds;
//! `timeseries.csv` and `summary.json`.

use super::run::NAMES;
use super::{BoundsResult, EnergyComparison, PlannerReport, TrajectoryMetrics, Trial};
use crate::csv::Csv;
use crate::drives::Regeneration;
use crate::dynamics::paper::reported;
use crate::experiments::clearance::TrajectoryChecks;
use crate::experiments::playback::PrototypeNotes;
use crate::experiments::stats::{mean_std, reduction};
use serde::Serialize;
use std::fmt::Write as _;

/// The printed report of an energy comparison (Fig. 6, Table 2).
pub fn text(v: &EnergyComparison) -> String {
    let mut s = String::new();
    header(&mut s, v);
    table(&mut s, v);
    super::grid_report::text(&mut s, v);
    trials(&mut s, v);
    if let Some(r) = &v.returns {
        super::returns::report(&mut s, r, v.policy);
    }
    bounds(&mut s, v);
    s
}

/// Scenario, task and planner.
fn header(s: &mut String, v: &EnergyComparison) {
    let _ = writeln!(
        s,
        "scenario {} (energy comparison, paper Fig. 6 / Table 2)",
        v.scenario
    );
    if !v.description.is_empty() {
        let _ = writeln!(s, "  {}", v.description);
    }
    let r4 = |x: [f64; 4]| x.map(|a| (a * 1e4).round() / 1e4);
    let _ = writeln!(
        s,
        "task: pick {:?} rad -> place {:?} rad, tool-point distance {:.3} m, running time {:.3} s",
        r4(v.pick),
        r4(v.place),
        v.distance,
        v.duration
    );
    let p = &v.planner;
    let _ = writeln!(
        s,
        "energy-optimal plan: {} method, {} core, {}; {} iterations, boundary residual {:.1e}, solver residual {:.1e}, {:.1} ms",
        p.method,
        p.core.label(),
        p.boundary,
        p.iterations,
        p.boundary_residual,
        p.solver_residual,
        p.wall_time_s * 1e3
    );
    match (&p.check_method, p.check_j, p.check_difference_percent) {
        (Some(m), Some(j), Some(d)) => {
            let _ = writeln!(
                s,
                "  check: {m} method on the same problem (no torque limits) gives J = {j:.3} N^2 m^2 s, objectives differ by {d:.4} %"
            );
        }
        (Some(m), None, _) => {
            let _ = writeln!(s, "  check: {m}");
        }
        _ => {}
    }
    if let Some(m) = &v.moves {
        let _ = writeln!(
            s,
            "palletizing moves: lift {} m, approach {} m (vertical); baselines: three segments stopping at the via points, vertical at a peak tool speed of {} m/s",
            m.lift, m.approach, m.vertical_speed
        );
        for (name, seg) in NAMES.iter().zip(&v.segments) {
            if let Some(g) = seg {
                let _ = writeln!(
                    s,
                    "  {name:<16} lift ends at {:.3} s, approach starts at {:.3} s",
                    g.lift_end_s, g.approach_start_s
                );
            }
        }
    }
}

/// The trajectories' energies and reductions against poly7, next to the paper's.
fn table(s: &mut String, v: &EnergyComparison) {
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "{:<16} {:>14} {:>10} {:>12} {:>12}   {:>28}  {:>8} {:>8} {:>8} {:>8}",
        "trajectory",
        "J [N^2 m^2 s]",
        "E [J]",
        "E_a [J]",
        "E_a+ [J]",
        "max|T_m| j1/j2/j3 [N m]",
        "dJ %",
        "dE %",
        "dE_a %",
        "dE_a+ %"
    );
    let base = &v.metrics[0];
    for m in &v.metrics {
        let _ = writeln!(
            s,
            "{:<16} {:>14.3} {:>10.3} {:>12.3} {:>12.3}   {:>28}  {:>8.2} {:>8.2} {:>8.2} {:>8.2}",
            m.name,
            m.j,
            m.e,
            m.ea_signed,
            m.ea_positive,
            format!(
                "{:.1} / {:.1} / {:.1}{}",
                m.max_tm[0],
                m.max_tm[1],
                m.max_tm[2],
                if m.within_limits { "" } else { " (!)" }
            ),
            reduction(base.j, m.j),
            reduction(base.e, m.e),
            reduction(base.ea_signed, m.ea_signed),
            reduction(base.ea_positive, m.ea_positive)
        );
    }
    let _ = writeln!(
        s,
        "limits (eq. (11)): {:.0} / {:.0} / {:.0} N m; E_a: eq. (23) in the prototype (position loop with {} feedforward, friction on), signed; E_a+: positive power only",
        v.limits[0],
        v.limits[1],
        v.limits[2],
        feedforward_name(v.feedforward)
    );
    let _ = writeln!(
        s,
        "paper: simulated 14.674 -> 12.702 (printed kJ, probably J of eq. (10)): -13.44 %; measured (Table 2 means) 17.036 -> 14.428 kJ: -15.309 %"
    );
}

/// The Table 2 analogue.
fn trials(s: &mut String, v: &EnergyComparison) {
    if !v.trials.is_empty() {
        let _ = writeln!(s);
        let _ = writeln!(
            s,
            "Table 2 analogue: {} trials, payload +-{:.0} %, friction +-{:.0} % (uniform, seeded); the planner keeps the nominal model",
            v.trials.len(),
            100.0 * v.trials_payload_tolerance,
            100.0 * v.trials_friction_tolerance
        );
        let _ = writeln!(
            s,
            "{:>5} {:>10} {:>9}   {:>14} {:>14}   {:>14} {:>14}   {:>14} {:>14} {:>14}",
            "trial",
            "payload kg",
            "friction",
            "optimal E_a",
            "optimal E_a+",
            "poly7 E_a",
            "poly7 E_a+",
            "optimal grid",
            "poly7 grid",
            "grid_opt grid"
        );
        for (i, t) in v.trials.iter().enumerate() {
            let _ = writeln!(
                s,
                "{:>5} {:>10.2} {:>9.3}   {:>14.3} {:>14.3}   {:>14.3} {:>14.3}   {:>14.1} {:>14.1} {:>14.1}",
                i + 1,
                t.payload_mass_kg,
                t.friction_scale,
                t.optimal_ea_signed,
                t.optimal_ea_positive,
                t.poly7_ea_signed,
                t.poly7_ea_positive,
                t.optimal_e_grid,
                t.poly7_e_grid,
                t.grid_optimal_e_grid
            );
        }
        let col = |f: fn(&Trial) -> f64| v.trials.iter().map(f).collect::<Vec<f64>>();
        let (os, oss) = mean_std(&col(|t| t.optimal_ea_signed));
        let (op, ops) = mean_std(&col(|t| t.optimal_ea_positive));
        let (ps, pss) = mean_std(&col(|t| t.poly7_ea_signed));
        let (pp, pps) = mean_std(&col(|t| t.poly7_ea_positive));
        let _ = writeln!(
            s,
            "{:>5} {:>10} {:>9}   {:>14} {:>14}   {:>14} {:>14}",
            "mean",
            "",
            "",
            format!("{os:.3}+-{oss:.3}"),
            format!("{op:.3}+-{ops:.3}"),
            format!("{ps:.3}+-{pss:.3}"),
            format!("{pp:.3}+-{pps:.3}")
        );
        let _ = writeln!(
            s,
            "reduction of the mean: E_a {:.2} %, E_a+ {:.2} % (paper, measured: 15.309 %)",
            reduction(ps, os),
            reduction(pp, op)
        );
        let (og, _) = mean_std(&col(|t| t.optimal_e_grid));
        let (pg, _) = mean_std(&col(|t| t.poly7_e_grid));
        let (gg, _) = mean_std(&col(|t| t.grid_optimal_e_grid));
        let _ = writeln!(
            s,
            "grid energy ({}) of the mean against poly7: energy_optimal {:.2} %, grid_optimal {:.2} % (paper, measured electrical: 15.309 %)",
            v.policy.name(),
            reduction(pg, og),
            reduction(pg, gg)
        );
    }
}

/// The regression bounds and the result.
fn bounds(s: &mut String, v: &EnergyComparison) {
    let b = &v.bounds;
    let _ = writeln!(s);
    let bound = |x: Option<f64>| {
        x.map(|v| format!(">= {v:.2} %"))
            .unwrap_or_else(|| "-".into())
    };
    let _ = writeln!(
        s,
        "bounds: reduction of J {:.2} % ({}), of E_a+ {:.2} % ({}), of the trial mean {} ({}); methods differ <= {}",
        b.reduction_j,
        bound(b.min_reduction_j),
        b.reduction_ea,
        bound(b.min_reduction_ea),
        b.reduction_trials
            .map(|r| format!("{r:.2} %"))
            .unwrap_or_else(|| "-".into()),
        bound(b.min_reduction_trials),
        b.max_method_difference
            .map(|m| format!("{m} %"))
            .unwrap_or_else(|| "-".into())
    );
    crate::experiments::clearance::report(s, &v.checks);
    super::clearance_constraint::report(s, &v.clearance_constraint);
    let _ = writeln!(
        s,
        "result: {}{}{}",
        if b.all_hold {
            "all bounds hold"
        } else {
            "a bound is VIOLATED"
        },
        if v.collides() {
            "; a trajectory COLLIDES with the cell (exit 1)"
        } else {
            ""
        },
        if v.constraint_violated() {
            "; an optimum VIOLATES the clearance rule (exit 1)"
        } else {
            ""
        }
    );
}

/// `timeseries.csv` of an energy comparison (units in README.md): every trajectory's
/// planned angles, velocities and accelerations and the prototype's motor torques, link
/// angles and motor powers, on the first record's sample times (a shorter record is
/// padded with NaN).
pub fn csv(v: &EnergyComparison) -> Csv {
    let mut csv = Csv::default();
    let rec0 = &v.records[0];
    let t: Vec<f64> = rec0.times();
    csv.push("t", t.clone());
    for (tr, (m, rec)) in v.trajectories.iter().zip(v.metrics.iter().zip(&v.records)) {
        let n = 3;
        let mut cols = vec![vec![]; 3 * n];
        for &ti in &t {
            let (q, dq, ddq) = tr.at(ti);
            for k in 0..n {
                cols[k].push(q[k]);
                cols[n + k].push(dq[k]);
                cols[2 * n + k].push(ddq[k]);
            }
        }
        for k in 0..n {
            csv.push(format!("theta{}_{}", k + 1, m.name), cols[k].clone());
        }
        for k in 0..n {
            csv.push(format!("dtheta{}_{}", k + 1, m.name), cols[n + k].clone());
        }
        for k in 0..n {
            csv.push(
                format!("ddtheta{}_{}", k + 1, m.name),
                cols[2 * n + k].clone(),
            );
        }
        let len = t.len();
        let pad = |mut x: Vec<f64>| {
            x.resize(len, f64::NAN);
            x
        };
        for k in 0..n {
            csv.push(
                format!("tm_vpm_{}_{}", k + 1, m.name),
                pad(rec.series(|s| &s.motor_torque, k)),
            );
        }
        for k in 0..n {
            csv.push(
                format!("theta_vpm_{}_{}", k + 1, m.name),
                pad(rec.series(|s| &s.theta_l, k)),
            );
        }
        for k in 0..n {
            csv.push(
                format!("power_vpm_{}_{}", k + 1, m.name),
                pad(rec.series(|s| &s.motor_power, k)),
            );
        }
        let policy = crate::drives::Regeneration::ALL
            .iter()
            .position(|p| *p == v.policy)
            .expect("a policy");
        let grid: Vec<f64> = rec.samples.iter().map(|s| s.grid_power[policy]).collect();
        csv.push(format!("power_grid_{}", m.name), pad(grid));
        let bus: Vec<f64> = rec.samples.iter().map(|s| s.bus_power).collect();
        csv.push(format!("power_bus_{}", m.name), pad(bus));
        for k in 0..n {
            csv.push(
                format!("current_{}_{}", k + 1, m.name),
                pad(rec.series(|s| &s.current, k)),
            );
        }
        for k in 0..n {
            csv.push(
                format!("power_copper_{}_{}", k + 1, m.name),
                pad(rec.series(|s| &s.copper_loss, k)),
            );
        }
    }
    for c in v.checks.iter().filter(|c| !c.per_sample.is_empty()) {
        csv.push(
            format!("clearance_m_{}", c.trajectory),
            c.per_sample.clone(),
        );
    }
    if let Some(r) = &v.returns {
        returns_csv(&mut csv, r, v.policy, t.len());
    }
    csv
}

/// The return moves' columns, each on its own run's time from the return's start (the
/// same sample period as the tasks'; cut or padded with NaN to the tasks' rows).
fn returns_csv(csv: &mut Csv, r: &super::returns::Returns, policy: Regeneration, len: usize) {
    let policy = Regeneration::ALL
        .iter()
        .position(|p| *p == policy)
        .expect("a policy");
    let fit = |mut x: Vec<f64>| {
        x.resize(len, f64::NAN);
        x
    };
    for ((tr, rec), c) in r.trajectories.iter().zip(&r.records).zip(&r.checks) {
        let name = format!("return_{}", tr.name());
        let t = rec.times();
        let q: Vec<Vec<f64>> = t.iter().map(|&ti| tr.at(ti).0).collect();
        for k in 0..3 {
            let col = q.iter().map(|x| x[k]).collect();
            csv.push(format!("theta{}_{name}", k + 1), fit(col));
        }
        for k in 0..3 {
            let col = rec.series(|s| &s.motor_torque, k);
            csv.push(format!("tm_vpm_{}_{name}", k + 1), fit(col));
        }
        let grid = rec.samples.iter().map(|s| s.grid_power[policy]).collect();
        csv.push(format!("power_grid_{name}"), fit(grid));
        if !c.per_sample.is_empty() {
            csv.push(format!("clearance_m_{name}"), fit(c.per_sample.clone()));
        }
    }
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
    pub grid_planner: &'a super::plan::GridPlanReport,
    /// The drive file's regeneration policy (the default of `power_grid_*`).
    pub policy: &'static str,
    /// The position loop's feedforward in every playback (`none`, `rigid`, `rfcdm`).
    pub feedforward: crate::experiments::config::Feedforward,
    /// Per trajectory: `e_grid` (prototype, J, per policy), `e_grid_model`,
    /// `e_balance_residual` (J), copper, saturation, speed excesses.
    pub trajectories: &'a [TrajectoryMetrics],
    pub ranking: super::grid_report::Ranking,
    pub reduction_percent: Vec<(String, f64, f64, f64, f64)>,
    pub trials: &'a [Trial],
    pub trials_payload_tolerance: f64,
    pub trials_friction_tolerance: f64,
    pub bounds: &'a BoundsResult,
    pub paper_simulated_reduction_percent: f64,
    pub paper_measured_reduction_percent: f64,
    /// The prototype's regularisation, and the warnings of its nominal runs.
    pub prototype: Option<PrototypeNotes>,
    /// Per trajectory: clearance against the `[cell]` (min_clearance_m, its pair and
    /// time) and limit hits.
    pub checks: &'a [TrajectoryChecks],
    pub collides: bool,
    /// The palletizing moves (lift, approach, m; null: the paper's point-to-point task)
    /// and, per trajectory, when its lift ends and its approach starts (s).
    pub moves: Option<super::moves::Moves>,
    pub segments: &'a [Option<super::SegmentTimes>],
    /// Point-to-point task with a `[cell]`: per optimum, whether the clearance rule holds
    /// at every sample (`inactive`: the unconstrained optimum is the constrained one),
    /// its least margin (m), time and pair; empty otherwise.
    pub clearance_constraint: &'a [super::clearance_constraint::ConstraintStatus],
    /// The return moves (place -> pick, empty gripper): per trajectory kind J, E, the
    /// model's and the prototype's grid energy per policy, E_a; and `cycle`, the task
    /// plus its return.
    pub returns: Option<&'a super::returns::Returns>,
}

/// `summary.json` of an energy comparison.
pub fn summary(v: &EnergyComparison) -> Summary<'_> {
    let b = &v.metrics[0];
    Summary {
        scenario: &v.scenario,
        kind: "energy_comparison",
        description: &v.description,
        pick_rad: v.pick,
        place_rad: v.place,
        duration_s: v.duration,
        distance_m: v.distance,
        planner: &v.planner,
        grid_planner: &v.grid_planner,
        policy: v.policy.name(),
        feedforward: v.feedforward,
        trajectories: &v.metrics,
        ranking: super::grid_report::ranking(v),
        reduction_percent: v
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
        trials: &v.trials,
        trials_payload_tolerance: v.trials_payload_tolerance,
        trials_friction_tolerance: v.trials_friction_tolerance,
        bounds: &v.bounds,
        paper_simulated_reduction_percent: reported::SIMULATED_REDUCTION_PERCENT,
        paper_measured_reduction_percent: reported::MEASURED_REDUCTION_PERCENT,
        prototype: PrototypeNotes::of(&v.records.iter().collect::<Vec<_>>()),
        checks: &v.checks,
        collides: v.collides(),
        moves: v.moves,
        segments: &v.segments,
        clearance_constraint: &v.clearance_constraint,
        returns: v.returns.as_ref(),
    }
}

/// How the report names a feedforward.
fn feedforward_name(f: crate::experiments::config::Feedforward) -> &'static str {
    use crate::experiments::config::Feedforward as F;
    match f {
        F::None => "no",
        F::Rigid => "rigid-model",
        F::Rfcdm => "inverse-RFCDM",
    }
}
