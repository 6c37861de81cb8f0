//! Reports and machine-readable results of a run: the printed table, `timeseries.csv`
//! and `summary.json`. Files go through [`crate::output::write_atomic`] (temporary
//! name, renamed when complete).

use crate::paper_model::reported;
use crate::validation::TorqueValidation;
use std::fmt::Write as _;

/// A CSV table built column by column.
#[derive(Debug, Default, Clone)]
pub struct Csv {
    pub header: Vec<String>,
    pub columns: Vec<Vec<f64>>,
}

impl Csv {
    pub fn push(&mut self, name: impl Into<String>, values: Vec<f64>) {
        self.header.push(name.into());
        self.columns.push(values);
    }

    pub fn rows(&self) -> usize {
        self.columns.first().map(|c| c.len()).unwrap_or(0)
    }

    /// The CSV text (shortest round-trip formatting of every f64).
    pub fn text(&self) -> Result<String, String> {
        let rows = self.rows();
        if let Some((i, c)) = self
            .columns
            .iter()
            .enumerate()
            .find(|(_, c)| c.len() != rows)
        {
            return Err(format!(
                "column '{}' has {} rows, expected {rows}",
                self.header[i],
                c.len()
            ));
        }
        let mut s = self.header.join(",");
        s.push('\n');
        for r in 0..rows {
            for (i, c) in self.columns.iter().enumerate() {
                if i > 0 {
                    s.push(',');
                }
                let _ = write!(s, "{}", c[r]);
            }
            s.push('\n');
        }
        Ok(s)
    }
}

/// The columns of `timeseries.csv` for a torque validation (units in README.md).
pub fn torque_validation_csv(v: &TorqueValidation) -> Csv {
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
    csv
}

/// The printed report of a torque validation.
pub fn torque_validation_text(v: &TorqueValidation) -> String {
    let mut s = String::new();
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
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "result: {}",
        if v.all_pass() {
            "all bounds hold"
        } else {
            "a bound is VIOLATED"
        }
    );
    s
}

/// The printed report of an energy comparison (Fig. 6, Table 2).
pub fn energy_comparison_text(v: &crate::energy_comparison::EnergyComparison) -> String {
    use crate::energy_comparison::{mean_std, reduction};
    let mut s = String::new();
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
    if let (Some(m), Some(j), Some(d)) = (&p.check_method, p.check_j, p.check_difference_percent) {
        let _ = writeln!(
            s,
            "  check: {m} method on the same problem (no torque limits) gives J = {j:.3} N^2 m^2 s, objectives differ by {d:.4} %"
        );
    }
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
        "limits (eq. (11)): {:.0} / {:.0} / {:.0} N m; E_a: eq. (23) in the prototype (position loop, friction on), signed; E_a+: positive power only",
        v.limits[0], v.limits[1], v.limits[2]
    );
    let _ = writeln!(
        s,
        "paper: simulated 14.674 -> 12.702 (printed kJ, probably J of eq. (10)): -13.44 %; measured (Table 2 means) 17.036 -> 14.428 kJ: -15.309 %"
    );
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
            "{:>5} {:>10} {:>9}   {:>14} {:>14}   {:>14} {:>14}",
            "trial",
            "payload kg",
            "friction",
            "optimal E_a",
            "optimal E_a+",
            "poly7 E_a",
            "poly7 E_a+"
        );
        for (i, t) in v.trials.iter().enumerate() {
            let _ = writeln!(
                s,
                "{:>5} {:>10.2} {:>9.3}   {:>14.3} {:>14.3}   {:>14.3} {:>14.3}",
                i + 1,
                t.payload_mass_kg,
                t.friction_scale,
                t.optimal_ea_signed,
                t.optimal_ea_positive,
                t.poly7_ea_signed,
                t.poly7_ea_positive
            );
        }
        let col = |f: fn(&crate::energy_comparison::Trial) -> f64| {
            v.trials.iter().map(f).collect::<Vec<f64>>()
        };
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
    }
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
    let _ = writeln!(
        s,
        "result: {}",
        if b.all_hold {
            "all bounds hold"
        } else {
            "a bound is VIOLATED"
        }
    );
    s
}

/// `timeseries.csv` of an energy comparison: every trajectory's planned angles, model
/// motor torques and prototype measurements on the common 1 ms grid.
pub fn energy_comparison_csv(v: &crate::energy_comparison::EnergyComparison) -> Csv {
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
    }
    csv
}

/// The printed report of a pick-point search (Sec. 4).
pub fn pick_point_text(v: &crate::pick_point::SearchOutcome) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "scenario {} (pick-point search, paper Sec. 4)",
        v.scenario
    );
    if !v.description.is_empty() {
        let _ = writeln!(s, "  {}", v.description);
    }
    let st = &v.stack;
    let _ = writeln!(
        s,
        "stack: {} x {} x {} boxes of {:.2} x {:.2} x {:.2} m at ({:.3}, {:.3}, {:.3}) m, place point = box {:?} + {:?} m, tool frame '{}'",
        st.counts[0],
        st.counts[1],
        st.counts[2],
        st.box_size[0],
        st.box_size[1],
        st.box_size[2],
        st.center[0],
        st.center[1],
        st.center[2],
        st.place,
        st.tool_offset,
        v.tool_frame
    );
    let _ = writeln!(
        s,
        "candidates: sphere d_min = {:.3} m, {} elevations x {} azimuths ({} points, poles once); t_f = d / {:.2} m/s; planner: direct, {} core (closed form), {}",
        v.grid.d_min,
        v.grid.elevations,
        v.grid.azimuths,
        v.grid.len(),
        v.mean_speed,
        v.core.label(),
        v.boundary
    );
    let _ = writeln!(
        s,
        "evaluated: {} candidates in {} rows (shard {}/{}{}), {} feasible; {} task solves in {:.1} s on {} threads = {:.0} us per solve (wall x threads / solves: {:.0} us)",
        v.candidates.len(),
        v.complete_rows.len(),
        v.shard.0 + 1,
        v.shard.1,
        if v.interrupted { ", INTERRUPTED" } else { "" },
        v.feasible_candidates,
        v.solves,
        v.search_wall_s,
        v.threads,
        v.us_per_solve,
        v.us_per_solve * v.threads as f64
    );
    let mut reasons: std::collections::BTreeMap<&'static str, usize> =
        std::collections::BTreeMap::new();
    for c in v.candidates.iter().filter(|c| !c.feasible) {
        *reasons
            .entry(crate::pick_point::reason_category(&c.reason))
            .or_default() += 1;
    }
    for (r, n) in &reasons {
        let _ = writeln!(s, "  infeasible: {n:>6} x {r}");
    }
    let _ = writeln!(s);
    let row = |name: &str, c: &Option<crate::pick_point::Candidate>| -> String {
        match c {
            Some(c) if c.feasible => format!(
                "{:<22} ({:>7.4}, {:>7.4}, {:>7.4}) m  alpha {:>7.2} deg beta {:>7.2} deg   J_S {:>12.1} N^2 m^2 s   E_S {:>10.1} J   worst |T_m|/limit {:.2}",
                name,
                c.point[0],
                c.point[1],
                c.point[2],
                c.alpha.to_degrees(),
                c.beta.to_degrees(),
                c.j_s,
                c.e_s,
                c.worst_torque_ratio
            ),
            Some(c) => format!(
                "{:<22} ({:>7.4}, {:>7.4}, {:>7.4}) m  infeasible: {}",
                name, c.point[0], c.point[1], c.point[2], c.reason
            ),
            None => format!("{name:<22} -"),
        }
    };
    let _ = writeln!(s, "{}", row("best grid point", &v.grid_best));
    let _ = writeln!(s, "{}", row("refined optimum", &v.refined));
    let _ = writeln!(s, "{}", row("worst feasible point", &v.worst_feasible));
    let _ = writeln!(s, "{}", row("workspace-edge point", &v.edge));
    let _ = writeln!(
        s,
        "paper: optimum (1.8275, 0, 1.9448) m, 4.0092e5 J; edge point (1.1543, 0.3440, 0.11428) m, 8.3747e6 J (about 20x)"
    );
    if let (Some(o), Some(e)) = (&v.refined, &v.edge) {
        if o.feasible && e.feasible {
            let _ = writeln!(
                s,
                "edge / optimum: J_S x{:.2}, E_S x{:.2}",
                e.j_s / o.j_s,
                e.e_s / o.e_s
            );
        }
    }
    if let Some(c) = &v.comparison {
        let _ = writeln!(s);
        let _ = writeln!(
            s,
            "whole stack from the optimum ({:.4}, {:.4}, {:.4}) m: energy-optimal vs 7th-degree polynomial",
            c.pick_point[0], c.pick_point[1], c.pick_point[2]
        );
        let red = |a: f64, b: f64| 100.0 * (b - a) / b;
        let _ = writeln!(
            s,
            "  J_S  {:>12.1} vs {:>12.1} N^2 m^2 s  ({:.2} % less)",
            c.optimal_j_s,
            c.poly7_j_s,
            red(c.optimal_j_s, c.poly7_j_s)
        );
        let _ = writeln!(
            s,
            "  E_S  {:>12.1} vs {:>12.1} J          ({:.2} % less)",
            c.optimal_e_s,
            c.poly7_e_s,
            red(c.optimal_e_s, c.poly7_e_s)
        );
        if let (Some(a), Some(b), Some(a2), Some(b2)) = (
            c.optimal_ea_signed,
            c.poly7_ea_signed,
            c.optimal_ea_positive,
            c.poly7_ea_positive,
        ) {
            let _ = writeln!(
                s,
                "  E_a  {a:>12.1} vs {b:>12.1} J (signed, prototype)   E_a+ {a2:.1} vs {b2:.1} J ({:.2} % less)",
                red(a2, b2)
            );
        }
        let _ = writeln!(
            s,
            "  paper (measured): 472.93 vs 582.69 kJ, 18.84 % less (the paper prints 30.21 %, which does not follow from its own numbers)"
        );
    }
    s
}
