//! What a torque validation reports: the printed table next to the paper's figures,
//! `timeseries.csv` (units in README.md) and `summary.json`.

use super::comparison::Comparison;
use super::config::{ModelKind, Profile};
use super::plan::{FileFacts, PlanEnergy};
use super::{TorqueValidation, motion_report};
use crate::csv::Csv;
use crate::dynamics::core::CoreKind;
use crate::dynamics::paper::reported;
use crate::experiments::clearance::TrajectoryChecks;
use crate::experiments::playback::PrototypeNotes;
use crate::measured::compare::Comparison as Measured;
use crate::trajectory_file::limits::Exceedance;
use serde::Serialize;
use std::fmt::Write as _;

/// The columns of `timeseries.csv` for a torque validation (units in README.md).
pub fn csv(v: &TorqueValidation) -> Csv {
    let mut csv = Csv::default();
    csv.push("t", v.t.clone());
    let n = v.plan_q.first().map(|x| x.len()).unwrap_or(0);
    let col = |rows: &Vec<Vec<f64>>, k: usize| rows.iter().map(|r| r[k]).collect::<Vec<f64>>();
    for (prefix, rows) in [
        ("theta", &v.plan_q),
        ("dtheta", &v.plan_dq),
        ("ddtheta", &v.plan_ddq),
    ] {
        for k in 0..n {
            csv.push(format!("{prefix}{}", k + 1), col(rows, k));
        }
    }
    for (prefix, rows) in [("q", &v.plan_q), ("dq", &v.plan_dq), ("ddq", &v.plan_ddq)] {
        for k in 0..n {
            csv.push(format!("{prefix}_{}", v.active_names[k]), col(rows, k));
        }
    }
    for m in &v.models {
        for k in 0..3 {
            csv.push(format!("tau_{}_{}", m.name, k + 1), col(&m.tau, k));
        }
        for k in 0..3 {
            csv.push(format!("tm_{}_{}", m.name, k + 1), col(&m.t_m, k));
        }
    }
    let s = &v.vpm.samples;
    for k in 0..3 {
        csv.push(
            format!("tau_vpm_{}", k + 1),
            s.iter().map(|x| x.spring_torque[k]).collect(),
        );
    }
    for k in 0..3 {
        csv.push(
            format!("tm_vpm_{}", k + 1),
            s.iter().map(|x| x.motor_torque[k]).collect(),
        );
    }
    for k in 0..3 {
        csv.push(
            format!("theta_vpm_{}", k + 1),
            s.iter().map(|x| x.theta_l[k]).collect(),
        );
    }
    for k in 0..3 {
        csv.push(
            format!("power_vpm_{}", k + 1),
            s.iter().map(|x| x.motor_power[k]).collect(),
        );
    }
    csv.push(
        "coupling_residual_max",
        s.iter()
            .map(|x| x.coupling_residual.iter().fold(0.0f64, |a, b| a.max(*b)))
            .collect(),
    );
    if !v.checks.per_sample.is_empty() {
        csv.push("clearance_m", v.checks.per_sample.clone());
    }
    motion_report::csv_columns(&mut csv, v);
    csv
}

/// The printed report of a torque validation.
pub fn text(v: &TorqueValidation) -> String {
    let mut s = String::new();
    table(&mut s, v);
    paper_rows(&mut s);
    motion_report::measured(&mut s, v);
    comparisons_and_result(&mut s, v);
    s
}

/// Scenario, trajectory, prototype, and the table of torque errors.
fn table(s: &mut String, v: &TorqueValidation) {
    let _ = writeln!(
        s,
        "scenario {} (torque validation, paper Fig. 4)",
        v.scenario
    );
    if !v.description.is_empty() {
        let _ = writeln!(s, "  {}", v.description);
    }
    let _ = writeln!(
        s,
        "trajectory: {:?}, {:.3} s, start {:?} rad, goal {:?} rad; payload {:.1} kg",
        v.profile,
        v.duration,
        v.start.map(|x| (x * 1e4).round() / 1e4),
        v.goal.map(|x| (x * 1e4).round() / 1e4),
        v.payload_mass
    );
    motion_report::motion(s, v);
    let vs = &v.vpm.summary;
    let t_end = *v.t.last().unwrap_or(&0.0);
    let _ = writeln!(
        s,
        "virtual prototype: {} samples at {} ms, internal step {:.3} ms, friction {}, max coupling residual {:.2e} rad ({}), {:.2} s wall ({:.1}x real time)",
        v.t.len(),
        v.vpm_settings.output_dt * 1e3,
        v.vpm_settings.internal_dt() * 1e3,
        if v.vpm_settings.friction { "on" } else { "off" },
        vs.max_coupling_residual,
        v.vpm
            .coupling_names
            .get(vs.worst_coupling)
            .map(String::as_str)
            .unwrap_or("-"),
        vs.wall_time,
        if vs.wall_time > 0.0 {
            t_end / vs.wall_time
        } else {
            f64::INFINITY
        }
    );
    let _ = writeln!(
        s,
        "peak |T_vpm| link side: {:.1} / {:.1} / {:.1} N m; peak |T_m| motor side: {:.2} / {:.2} / {:.2} N m",
        vs.peak_spring_torque[0],
        vs.peak_spring_torque[1],
        vs.peak_spring_torque[2],
        vs.peak_motor_torque[0],
        vs.peak_motor_torque[1],
        vs.peak_motor_torque[2]
    );
    drive_train(s, v);
    let _ = writeln!(s);
    let _ = writeln!(s, "max |T_model - T_vpm|, link side, N m (RMS in brackets)");
    let _ = writeln!(
        s,
        "{:<14} {:<6} {:<6} {:>22} {:>22} {:>22}   {:>26}  {}",
        "model", "kind", "core", "joint 1", "joint 2", "joint 3", "bound (1 / 2 / 3)", "holds"
    );
    for m in &v.models {
        let cell = |k: usize| format!("{:.2} ({:.2})", m.max_error[k], m.rms_error[k]);
        let bound = m
            .bound
            .map(|b| format!("{:.1} / {:.1} / {:.1}", b[0], b[1], b[2]))
            .unwrap_or_else(|| "-".into());
        let holds = match m.pass() {
            Some(true) => "yes",
            Some(false) => "NO",
            None => "-",
        };
        let _ = writeln!(
            s,
            "{:<14} {:<6} {:<6} {:>22} {:>22} {:>22}   {:>26}  {}",
            m.name,
            format!("{:?}", m.kind).to_lowercase(),
            m.core.label(),
            cell(0),
            cell(1),
            cell(2),
            bound,
            holds
        );
    }
}

/// The paper's figures, for side-by-side reading.
fn paper_rows(s: &mut String) {
    let p = reported::RDM_TORQUE_ERROR;
    let q = reported::RFCDM_TORQUE_ERROR;
    let _ = writeln!(
        s,
        "{:<14} {:<6} {:<6} {:>22} {:>22} {:>22}",
        "paper RDM",
        "",
        "ADAMS",
        format!("{:.2}", p[0]),
        format!("{:.2}", p[1]),
        format!("{:.2}", p[2])
    );
    let _ = writeln!(
        s,
        "{:<14} {:<6} {:<6} {:>22} {:>22} {:>22}",
        "paper RFCDM",
        "",
        "ADAMS",
        format!("{:.2}", q[0]),
        format!("{:.2}", q[1]),
        format!("{:.2}", q[2])
    );
}

/// What each comparison shares with the prototype, and the result.
fn comparisons_and_result(s: &mut String, v: &TorqueValidation) {
    let _ = writeln!(s, "what each comparison shares with the prototype:");
    for m in &v.models {
        let c = Comparison::of(m.kind, m.core);
        let _ = writeln!(
            s,
            "  {:<14} {}",
            m.name,
            c.shares(m.core, v.vpm_settings.friction, v.position_loop)
        );
    }
    let _ = writeln!(s);
    crate::experiments::clearance::report(s, std::slice::from_ref(&v.checks));
    let _ = writeln!(
        s,
        "result: {}{}",
        if v.all_pass() {
            "all bounds hold"
        } else {
            "a bound is VIOLATED"
        },
        if v.checks.collides() {
            "; the trajectory COLLIDES with the cell (exit 1)"
        } else {
            ""
        }
    );
}

/// Serializable summary (`summary.json`).
#[derive(Debug, Serialize)]
pub struct Summary<'a> {
    pub scenario: &'a str,
    pub kind: &'static str,
    pub description: &'a str,
    pub trajectory: TrajectorySummary,
    pub payload_mass_kg: f64,
    pub drives: Vec<DriveSummary>,
    pub vpm: VpmSummaryJson,
    pub models: Vec<ModelSummary>,
    pub paper: PaperFigures,
    /// The `[measured]` comparison.
    pub measured: Option<&'a Measured>,
    pub all_bounds_hold: bool,
    /// Clearance against the `[cell]` (min_clearance_m, its pair and time) and limit hits.
    pub checks: &'a TrajectoryChecks,
}

#[derive(Debug, Serialize)]
pub struct TrajectorySummary {
    pub profile: Profile,
    pub duration_s: f64,
    pub start_rad: [f64; 4],
    pub goal_rad: [f64; 4],
    /// `profile = "file"`: what the file was.
    pub file: Option<FileFacts>,
    /// Limits the plan exceeds (reported, not refused).
    pub limits_exceeded: Vec<Exceedance>,
    /// J (N²·m²·s) and E (J) of the plan, rigid model, joints 1-3.
    pub energy: PlanEnergy,
}

#[derive(Debug, Serialize)]
pub struct DriveSummary {
    pub joint: String,
    pub rotor_inertia_kg_m2: f64,
    pub stiffness_n_m_per_rad: f64,
    pub damping_n_m_s_per_rad: f64,
    pub ratio: f64,
    pub motor_torque_limit_n_m: f64,
}

#[derive(Debug, Serialize)]
pub struct VpmSummaryJson {
    pub output_dt_s: f64,
    pub internal_dt_s: f64,
    pub friction: bool,
    pub max_coupling_residual_rad: f64,
    pub worst_coupling: String,
    pub energy_signed_j: f64,
    pub energy_positive_j: f64,
    pub wall_time_s: f64,
    pub real_time_factor: f64,
    /// The prototype's regularisation and warnings.
    pub notes: Option<PrototypeNotes>,
    /// Hits of the enforced joint limits (joint, first sample beyond the limit, s,
    /// duration, s, the limit, rad, the largest excursion beyond it, rad), and whether
    /// the energy balance therefore leaves the limit's work unmeasured.
    pub joint_limit_hits: Vec<JointLimitHitJson>,
    pub limit_work_unmeasured: bool,
}

/// One hit of an enforced joint limit in the prototype.
#[derive(Debug, Serialize)]
pub struct JointLimitHitJson {
    pub joint: String,
    pub time_s: f64,
    pub duration_s: f64,
    pub limit_rad: f64,
    pub beyond_rad: f64,
}

#[derive(Debug, Serialize)]
pub struct ModelSummary {
    pub name: String,
    pub kind: ModelKind,
    pub core: CoreKind,
    pub max_error_n_m: [f64; 3],
    pub rms_error_n_m: [f64; 3],
    pub bound_n_m: Option<[f64; 3]>,
    pub bounds_hold: Option<bool>,
    /// What the comparison is (`self_check`, `paper_analogue`, `rigid`) and what the
    /// model shares with the prototype.
    pub comparison: Comparison,
    pub shares: String,
}

#[derive(Debug, Serialize)]
pub struct PaperFigures {
    pub rdm_max_error_n_m: [f64; 3],
    pub rfcdm_max_error_n_m: [f64; 3],
}

/// `summary.json` of a torque validation.
pub fn summary(v: &TorqueValidation) -> Summary<'_> {
    let s = &v.vpm.summary;
    let t_end = *v.t.last().unwrap_or(&0.0);
    Summary {
        scenario: &v.scenario,
        kind: "torque_validation",
        description: &v.description,
        trajectory: TrajectorySummary {
            profile: v.profile,
            duration_s: v.duration,
            start_rad: v.start,
            goal_rad: v.goal,
            file: v.file.clone(),
            limits_exceeded: v.exceeded.clone(),
            energy: v.energy,
        },
        payload_mass_kg: v.payload_mass,
        drives: v
            .drives
            .iter()
            .map(|d| DriveSummary {
                joint: d.joint().to_string(),
                rotor_inertia_kg_m2: d.rotor_inertia(),
                stiffness_n_m_per_rad: d.stiffness(),
                damping_n_m_s_per_rad: d.damping(),
                ratio: d.ratio(),
                motor_torque_limit_n_m: d.torque_limit(),
            })
            .collect(),
        vpm: VpmSummaryJson {
            output_dt_s: v.vpm_settings.output_dt,
            internal_dt_s: v.vpm_settings.internal_dt(),
            friction: v.vpm_settings.friction,
            max_coupling_residual_rad: s.max_coupling_residual,
            worst_coupling: v
                .vpm
                .coupling_names
                .get(s.worst_coupling)
                .cloned()
                .unwrap_or_default(),
            energy_signed_j: s.energy_signed,
            energy_positive_j: s.energy_positive,
            joint_limit_hits: s
                .position_limit_hits
                .iter()
                .map(|x| JointLimitHitJson {
                    joint: v.active_names[x.joint].clone(),
                    time_s: x.start,
                    duration_s: x.duration,
                    limit_rad: x.limit,
                    beyond_rad: x.peak,
                })
                .collect(),
            limit_work_unmeasured: s.energy.limits_hit,
            wall_time_s: s.wall_time,
            real_time_factor: if s.wall_time > 0.0 {
                t_end / s.wall_time
            } else {
                f64::INFINITY
            },
            notes: PrototypeNotes::of(&[&v.vpm]),
        },
        models: v
            .models
            .iter()
            .map(|m| ModelSummary {
                name: m.name.clone(),
                kind: m.kind,
                core: m.core,
                max_error_n_m: m.max_error,
                rms_error_n_m: m.rms_error,
                bound_n_m: m.bound,
                bounds_hold: m.pass(),
                comparison: Comparison::of(m.kind, m.core),
                shares: Comparison::of(m.kind, m.core).shares(
                    m.core,
                    v.vpm_settings.friction,
                    v.position_loop,
                ),
            })
            .collect(),
        paper: PaperFigures {
            rdm_max_error_n_m: reported::RDM_TORQUE_ERROR,
            rfcdm_max_error_n_m: reported::RFCDM_TORQUE_ERROR,
        },
        measured: v.measured.as_ref(),
        all_bounds_hold: v.all_pass(),
        checks: &v.checks,
    }
}

// the prototype's drive train: grid energy, balance, saturation and speed-limit intervals
fn drive_train(s: &mut String, v: &TorqueValidation) {
    use crate::drives::Regeneration;
    let e = &v.vpm.summary.energy;
    let b = e.under(Regeneration::BrakeResistor);
    let r = e.under(Regeneration::Regenerate);
    let _ = writeln!(
        s,
        "drive train (prototype): grid energy {:.1} J brake_resistor, {:.1} J regenerate; copper {:.1} J, inverter {:.1} J; energy balance residual {:.2} J of {:.1} J gross motor work",
        b.grid,
        r.grid,
        e.copper.iter().sum::<f64>(),
        e.inverter.iter().sum::<f64>(),
        b.balance_residual,
        e.gross_motor_work
    );
    if v.position_loop {
        let sat = &v.vpm.summary.saturation;
        if sat.is_empty() {
            let _ = writeln!(
                s,
                "position loop: the torque never reached the torque-speed curve (no saturation)"
            );
        }
        for x in sat {
            let _ = writeln!(
                s,
                "saturation: {} from t = {:.3} s for {:.3} s, demanded {:.1} N m against {:.1} N m (motor side)",
                v.active_names[x.joint], x.start, x.duration, x.peak, x.limit
            );
        }
    }
    for x in &v.vpm.summary.speed_exceeded {
        let _ = writeln!(
            s,
            "motor speed limit: {} from t = {:.3} s for {:.3} s, peak {:.1} rad/s against {:.1} rad/s",
            v.active_names[x.joint], x.start, x.duration, x.peak, x.limit
        );
    }
    position_limits(s, v);
}

// the prototype's enforced joint limits: every hit, and what it does to the balance
fn position_limits(s: &mut String, v: &TorqueValidation) {
    let hits = &v.vpm.summary.position_limit_hits;
    for x in hits {
        let _ = writeln!(
            s,
            "joint limit (prototype, enforced): {} at its limit {:.4} rad from t = {:.3} s for {:.3} s, at most {:.2e} rad beyond it",
            v.active_names[x.joint], x.limit, x.start, x.duration, x.peak
        );
    }
    if v.vpm.summary.energy.limits_hit {
        let _ = writeln!(
            s,
            "energy balance: a joint limit acted ({} hits); the limit's work is not measured, so the residual above includes it",
            hits.len()
        );
    }
}
