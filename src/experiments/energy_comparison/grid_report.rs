//! The drive-train part of an energy comparison's report: grid energy per regeneration
//! policy (prototype and model), copper and inverter losses, the energy balance, peak
//! motor torque against the limits and saturation, the grid-optimal plan and its
//! certificate, who wins on each measure, the reductions against poly7 next to the
//! paper's measured 15.309 %, the model's and the prototype's rankings, and the speed
//! limits the plans exceed.

use super::{EnergyComparison, TrajectoryMetrics};
use crate::drives::Regeneration;
use crate::experiments::stats::reduction;
use serde::Serialize;
use std::fmt::Write as _;

/// Who wins on each measure, and the rankings by grid energy.
#[derive(Debug, Clone, Serialize)]
pub struct Ranking {
    /// (measure, trajectory with the lowest value).
    pub winners: Vec<(String, String)>,
    /// Trajectories by ascending grid energy of the drive file's policy: model, prototype.
    pub model: Vec<String>,
    pub prototype: Vec<String>,
    pub same: bool,
    /// Prototype minus model grid energy per trajectory (the policy's), J.
    pub prototype_minus_model: Vec<(String, f64)>,
}

type Measure = (&'static str, fn(&TrajectoryMetrics) -> f64);

/// The measures a trajectory can win on, lowest best.
const MEASURES: [Measure; 10] = [
    ("J (model)", |m| m.j),
    ("E (model)", |m| m.e),
    ("E_a (prototype, signed)", |m| m.ea_signed),
    ("E_a+ (prototype)", |m| m.ea_positive),
    ("copper (prototype)", |m| m.copper_vpm),
    ("grid, brake_resistor (prototype)", |m| {
        m.e_grid.brake_resistor
    }),
    ("grid, regenerate (prototype)", |m| m.e_grid.regenerate),
    ("grid, brake_resistor (model)", |m| {
        m.e_grid_model.brake_resistor
    }),
    ("grid, regenerate (model)", |m| m.e_grid_model.regenerate),
    ("copper (model)", |m| m.copper_model),
];

fn order(v: &EnergyComparison, f: impl Fn(&TrajectoryMetrics) -> f64) -> Vec<String> {
    let mut idx: Vec<usize> = (0..v.metrics.len()).collect();
    idx.sort_by(|&a, &b| f(&v.metrics[a]).total_cmp(&f(&v.metrics[b])));
    idx.into_iter().map(|i| v.metrics[i].name.clone()).collect()
}

/// The winners and rankings of `v`.
pub fn ranking(v: &EnergyComparison) -> Ranking {
    let winners = MEASURES
        .iter()
        .map(|(name, f)| (name.to_string(), order(v, f)[0].clone()))
        .collect();
    let p = v.policy;
    let model = order(v, |m| m.e_grid_model.get(p));
    let prototype = order(v, |m| m.e_grid.get(p));
    Ranking {
        winners,
        same: model == prototype,
        model,
        prototype,
        prototype_minus_model: v
            .metrics
            .iter()
            .map(|m| (m.name.clone(), m.e_grid.get(p) - m.e_grid_model.get(p)))
            .collect(),
    }
}

/// The section of the printed report.
pub fn text(s: &mut String, v: &EnergyComparison) {
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "drive train and grid energy (drive model of the drives file; default policy {}): prototype over the run (duration + settle, standby included), model over the plan's duration",
        v.policy.name()
    );
    let _ = writeln!(
        s,
        "{:<16} {:>22} {:>22} {:>22} {:>18} {:>10} {:>10} {:>24} {:>8}",
        "trajectory",
        "grid brake [J] (Wh)",
        "grid regen [J] (Wh)",
        "model grid b/r [J]",
        "copper vpm/model",
        "inverter",
        "residual",
        "peak |T_m|/limit j1/j2/j3",
        "sat [s]"
    );
    for m in &v.metrics {
        let share = |k: usize| m.max_tm_vpm[k] / m.limits[k];
        let _ = writeln!(
            s,
            "{:<16} {:>22} {:>22} {:>22} {:>18} {:>10.1} {:>10.2} {:>24} {:>8.3}",
            m.name,
            format!(
                "{:.1} ({:.4})",
                m.e_grid.brake_resistor, m.e_grid_wh.brake_resistor
            ),
            format!("{:.1} ({:.4})", m.e_grid.regenerate, m.e_grid_wh.regenerate),
            format!(
                "{:.1} / {:.1}",
                m.e_grid_model.brake_resistor, m.e_grid_model.regenerate
            ),
            format!("{:.1} / {:.1}", m.copper_vpm, m.copper_model),
            m.inverter_vpm,
            m.e_balance_residual,
            format!("{:.2} / {:.2} / {:.2}", share(0), share(1), share(2)),
            m.saturation_s
        );
    }
    let g = &v.grid_planner;
    let _ = writeln!(
        s,
        "grid-optimal plan: direct method, grid energy ({}) by an augmented Lagrangian over BFGS under the peak-torque, torque-speed and speed limits; basis {}, {} iterations, smoothed grid energy {:.1} J (max(P_bus, 0) smoothed over {} W), violation {:.1e}, {:.0} ms",
        g.policy,
        g.basis,
        g.iterations,
        g.grid_energy,
        g.smoothing_w,
        g.violation,
        g.wall_time_s * 1e3
    );
    let _ = writeln!(
        s,
        "  certificate: {} re-solves with basis {} from perturbed starts reach {:?} J: best {:+.3} % against the optimum (<= {} % required): {}",
        g.certificate_objectives.len(),
        g.certificate_basis,
        g.certificate_objectives
            .iter()
            .map(|x| (x * 10.0).round() / 10.0)
            .collect::<Vec<_>>(),
        g.certificate_improvement_percent,
        super::plan::GRID_CERTIFICATE_PERCENT,
        if g.certified {
            "certified"
        } else {
            "NOT certified"
        }
    );
    let r = ranking(v);
    let _ = writeln!(s, "lowest on each measure:");
    for (measure, who) in &r.winners {
        let _ = writeln!(s, "  {measure:<34} {who}");
    }
    let base = &v.metrics[0];
    for p in Regeneration::ALL {
        let cuts: Vec<String> = v.metrics[1..]
            .iter()
            .map(|m| {
                format!(
                    "{} {:.2} %",
                    m.name,
                    reduction(base.e_grid.get(p), m.e_grid.get(p))
                )
            })
            .collect();
        let _ = writeln!(
            s,
            "grid energy ({}) against poly7 in the prototype: {} (paper, measured electrical: 15.309 %)",
            p.name(),
            cuts.join(", ")
        );
    }
    let _ = writeln!(
        s,
        "ranking by grid energy ({}): model {}; prototype {}{}",
        v.policy.name(),
        r.model.join(" < "),
        r.prototype.join(" < "),
        if r.same {
            String::from(" (the same)")
        } else {
            format!(
                "; they DIFFER: prototype minus model per trajectory {}",
                r.prototype_minus_model
                    .iter()
                    .map(|(n, d)| format!("{n} {d:+.1} J"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        }
    );
    limits(s, v);
}

// the speed limits the plans exceed, the servo's saturation and the prototype's joint-limit hits
fn limits(s: &mut String, v: &EnergyComparison) {
    for m in &v.metrics {
        for e in &m.speed_exceeded {
            let _ = writeln!(
                s,
                "speed limit: {} joint {} peaks at {:.3} rad/s at t = {:.3} s against {:.3} rad/s (played anyway)",
                m.name, e.joint, e.speed, e.time_s, e.limit
            );
        }
        for e in &m.saturation {
            let _ = writeln!(
                s,
                "saturation: {} joint {} from t = {:.3} s for {:.3} s, demanded {:.1} N m against {:.1} N m",
                m.name, e.joint, e.start_s, e.duration_s, e.peak_nm, e.limit_nm
            );
        }
        for x in &m.joint_limit_hits {
            let _ = writeln!(
                s,
                "joint limit (prototype, enforced): {} joint {} at its limit {:.4} rad from t = {:.3} s for {:.3} s, at most {:.2e} rad beyond it",
                m.name, x.joint, x.limit_rad, x.start_s, x.duration_s, x.beyond_rad
            );
        }
        if m.limit_work_unmeasured {
            let _ = writeln!(
                s,
                "energy balance: {}: a joint limit acted; the limit's work is not measured, so its balance residual includes it",
                m.name
            );
        }
    }
}
