//! The printed report of a pick-point search (Sec. 4): stack and grid, the search's
//! cost, the reasons of infeasibility, the grid optimum, the refined optimum, the
//! workspace-edge point and the whole-stack comparison. `summary.json` is the
//! [`SearchOutcome`] itself.

use super::SearchOutcome;
use super::infeasible::Category;
use super::search::Candidate;
use crate::experiments::config::ObjectiveKind;
use std::fmt::Write as _;

/// The printed report of a pick-point search (Sec. 4).
pub fn text(v: &SearchOutcome) -> String {
    let mut s = String::new();
    header(&mut s, v);
    reasons(&mut s, v);
    clearance(&mut s, v);
    points(&mut s, v);
    whole_stack(&mut s, v);
    s
}

/// Scenario, stack, grid and the search's cost.
fn header(s: &mut String, v: &SearchOutcome) {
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
        "objective: {} (candidates ranked by {}); E_grid_S: the model's grid energy over the stack (drive file's policy)",
        match v.objective {
            ObjectiveKind::J => "J of eq. (10) per task",
            ObjectiveKind::GridEnergy =>
                "grid energy per task (drive model, under the peak-torque, torque-speed and speed limits)",
        },
        match v.objective {
            ObjectiveKind::J => "J_S",
            ObjectiveKind::GridEnergy => "E_grid_S",
        }
    );
    let per_solve = if v.solves > 0 {
        format!(
            "{:.0} us per solve (wall x threads / solves: {:.0} us)",
            v.us_per_solve,
            v.us_per_solve * v.threads as f64
        )
    } else {
        "no solve".to_string()
    };
    let _ = writeln!(
        s,
        "evaluated: {} candidates in {} rows (shard {}/{}{}), {} feasible; {} task solves in {:.1} s on {} threads = {per_solve}",
        v.candidates.len(),
        v.complete_rows.len(),
        v.shard.0 + 1,
        v.shard.1,
        if v.interrupted { ", INTERRUPTED" } else { "" },
        v.feasible_candidates,
        v.solves,
        v.search_wall_s,
        v.threads,
    );
    if let Some(p) = &v.prune {
        let pruned = v
            .candidates
            .iter()
            .filter(|c| c.category == Some(Category::Pruned))
            .count();
        let _ = writeln!(
            s,
            "pruned: {pruned} candidates stopped once their partial {} exceeded {:.1} (+{} %), the score of candidate {:?}: the best of a coarse pass over every {}th row and column ({} candidates, {} feasible) after {} steps of descent on the grid; their values are lower bounds, their feasibility unknown",
            match v.objective {
                ObjectiveKind::J => "J_S",
                ObjectiveKind::GridEnergy => "E_grid_S",
            },
            p.bound,
            super::search::PRUNE_MARGIN * 100.0,
            p.at,
            super::prune::COARSE_STEP,
            p.coarse,
            p.coarse_feasible,
            p.descent_steps
        );
    }
    if v.complete() && v.feasible_candidates == 0 {
        let _ = writeln!(
            s,
            "result: NO FEASIBLE PICK POINT on this sphere (see the reasons below)"
        );
    }
}

/// How many candidates are infeasible, by category.
fn reasons(s: &mut String, v: &SearchOutcome) {
    let mut reasons: std::collections::BTreeMap<&'static str, usize> =
        std::collections::BTreeMap::new();
    let pruned = Some(Category::Pruned);
    for c in v
        .candidates
        .iter()
        .filter(|c| !c.feasible && c.category != pruned)
    {
        *reasons
            .entry(c.category.unwrap_or(Category::SolverFailure).label())
            .or_default() += 1;
    }
    for (r, n) in &reasons {
        let _ = writeln!(s, "  infeasible: {n:>6} x {r}");
    }
}

/// The certification of the optimum (none for a shard, or for the grid objective
/// without a `[cell]`).
fn clearance(s: &mut String, v: &SearchOutcome) {
    let Some(c) = &v.certification else { return };
    let what = match (c.speed_limits, c.safety_distance_m) {
        _ if c.moves.is_some() => {
            "re-planned cold with palletizing moves under the drive limits (speed included) and swept at 1 ms"
        }
        (true, Some(_)) => "re-planned cold with the link speed limits and swept at 1 ms",
        (true, None) => "re-planned cold with the link speed limits",
        (false, _) => "re-planned cold and swept at 1 ms",
    };
    let _ = writeln!(
        s,
        "certification ({:?} mode): {} candidates checked ({} tasks, each {what}; with moves the tasks after a candidate's first failure are skipped; in {:.1} s), {} failed ({} on a limit, {} on the clearance, {} without a plan from the solver)",
        c.mode,
        c.checked,
        c.tasks,
        c.wall_s,
        c.failed,
        c.failed_limits,
        c.failed - c.failed_limits - c.failed_solver,
        c.failed_solver
    );
    if c.speed_limits {
        let _ = writeln!(
            s,
            "  the grid stage planned without the link speed limits: its J_S is a lower bound of the speed-limited J_S, which the checked candidates carry"
        );
    }
    if let Some([l, a]) = c.moves {
        let _ = writeln!(
            s,
            "  palletizing moves: lift {l} m, approach {a} m (one continuous motion per task, the tool vertical over both); the grid stage planned one transfer per task: its J_S is a lower bound"
        );
        if let Some(d) = c.safety_distance_m {
            let conveyor = match c.conveyor_m {
                Some([l, w]) => format!(
                    "the conveyor a {l} x {w} m belt under the carried box at the pick, from the floor up, running from the candidate radially away from the robot's axis (in the lift the carried box may touch it)"
                ),
                None => "no conveyor solid (its end is the candidate)".into(),
            };
            let _ = writeln!(
                s,
                "  clearance: safety distance {d} m; in the approach the carried box may touch its support and the boxes around its place (no penetration); {conveyor}; theta4 = -theta1 (the box keeps the grid's yaw)."
            );
        }
    } else if let (Some(d), Some(z)) = (c.safety_distance_m, c.place_zone_m) {
        let _ = writeln!(
            s,
            "  clearance: safety distance {d} m, place zone {z} m (within it: no penetration only). Not modelled: lift and approach moves, the conveyor; theta4 = -theta1 (the box keeps the grid's yaw)."
        );
    }
    let above = |x: &&super::search::Candidate| x.clearance == super::clearance::ABOVE_OPTIMUM;
    let unchecked = v
        .candidates
        .iter()
        .filter(above)
        .filter(|x| x.feasible)
        .count();
    let pruned = v.candidates.iter().filter(above).count() - unchecked;
    if unchecked > 0 {
        let _ = writeln!(
            s,
            "  {unchecked} feasible candidates {} (counted feasible, with their grid-stage values: their certification is unknown)",
            super::clearance::ABOVE_OPTIMUM
        );
    }
    if pruned > 0 {
        let _ = writeln!(
            s,
            "  {pruned} pruned candidates {} (their partial score is already above it)",
            super::clearance::ABOVE_OPTIMUM
        );
    }
    if let Some(r) = &c.refined_failure {
        let _ = writeln!(
            s,
            "  the refined point fails the certification ({r}): the grid optimum stands"
        );
    }
}

/// The grid optimum, the refined optimum, the worst feasible and the edge point.
fn points(s: &mut String, v: &SearchOutcome) {
    let _ = writeln!(s);
    let row = |name: &str, c: &Option<Candidate>| -> String {
        match c {
            Some(c) if c.feasible => format!(
                "{:<22} ({:>7.4}, {:>7.4}, {:>7.4}) m  alpha {:>7.2} deg beta {:>7.2} deg   J_S {:>12.1} N^2 m^2 s   E_S {:>10.1} J   E_grid_S {:>10.1} J   worst |T_m|/limit {:.2}",
                name,
                c.point[0],
                c.point[1],
                c.point[2],
                c.alpha.to_degrees(),
                c.beta.to_degrees(),
                c.j_s,
                c.e_s,
                c.e_grid_s,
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
    // with pruning the worst candidates were never evaluated to the end
    let worst = if v.prune.is_some() {
        "worst evaluated point (pruned search: the worse ones stopped early)"
    } else {
        "worst feasible point"
    };
    let _ = writeln!(s, "{}", row(worst, &v.worst_feasible));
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
}

/// The whole-stack comparison from the optimum.
fn whole_stack(s: &mut String, v: &SearchOutcome) {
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
            "  grid ({}, model) {:>9.1} vs {:>12.1} J          ({:.2} % less)",
            c.policy,
            c.optimal_e_grid_model,
            c.poly7_e_grid_model,
            red(c.optimal_e_grid_model, c.poly7_e_grid_model)
        );
        if let (Some(a), Some(b)) = (c.optimal_e_grid, c.poly7_e_grid) {
            // a reduction only of a positive energy (a net return has none)
            let cut = |x: f64, y: f64| {
                if y > 0.0 {
                    format!(" ({:.2} % less)", red(x, y))
                } else {
                    String::from(" (net returned to the grid)")
                }
            };
            let _ = writeln!(
                s,
                "  grid (prototype): brake_resistor {:.1} vs {:.1} J{}, regenerate {:.1} vs {:.1} J{}; {:.4} vs {:.4} kWh for the stack (brake_resistor)",
                a[0],
                b[0],
                cut(a[0], b[0]),
                a[1],
                b[1],
                cut(a[1], b[1]),
                a[0] / 3.6e6,
                b[0] / 3.6e6
            );
        }
        let _ = writeln!(
            s,
            "  paper (measured): 472.93 vs 582.69 kJ, 18.84 % less (the paper prints 30.21 %, which does not follow from its own numbers)"
        );
        returns(s, c);
        if c.optimal_e_grid.is_some() {
            let _ = writeln!(
                s,
                "  prototype's measured link angles against the URDF and parallelogram limits: {} hits",
                c.measured_limit_hits.len()
            );
        }
        for (task, h) in &c.measured_limit_hits {
            let _ = writeln!(
                s,
                "  limit ({task}): '{}' left from t = {:.3} s to {:.3} s (worst {:.4} rad, outside [{:.4}, {:.4}] rad)",
                h.limit, h.first_time_s, h.last_time_s, h.worst_value, h.lower, h.upper
            );
        }
    }
}

/// The return moves and the cycle totals (tasks plus returns) of the whole stack.
fn returns(s: &mut String, c: &super::StackComparison) {
    let r = &c.returns;
    let red = |a: f64, b: f64| {
        if b > 0.0 {
            format!("{:.2} % less", 100.0 * (b - a) / b)
        } else {
            String::from("net returned to the grid")
        }
    };
    let _ = writeln!(
        s,
        "  return moves (empty gripper, place back to pick, same durations; not in J_S, E_S of eq. (19)): energy-optimal vs poly7"
    );
    let _ = writeln!(
        s,
        "    J {:.1} vs {:.1} N^2 m^2 s, E {:.1} vs {:.1} J, grid ({}, model) {:.1} vs {:.1} J",
        r.optimal_j,
        r.poly7_j,
        r.optimal_e,
        r.poly7_e,
        c.policy,
        r.optimal_e_grid_model,
        r.poly7_e_grid_model
    );
    if let (Some(a), Some(b)) = (r.optimal_e_grid, r.poly7_e_grid) {
        let _ = writeln!(
            s,
            "    grid (prototype, {} internal steps per ms for the empty robot's stiffer joint-4 mode): brake_resistor {:.1} vs {:.1} J, regenerate {:.1} vs {:.1} J",
            r.substeps, a[0], b[0], a[1], b[1]
        );
    }
    let (oj, pj) = (c.optimal_j_s + r.optimal_j, c.poly7_j_s + r.poly7_j);
    let (oe, pe) = (c.optimal_e_s + r.optimal_e, c.poly7_e_s + r.poly7_e);
    let (og, pg) = (
        c.optimal_e_grid_model + r.optimal_e_grid_model,
        c.poly7_e_grid_model + r.poly7_e_grid_model,
    );
    let _ = writeln!(
        s,
        "  cycle totals (tasks + returns): J {oj:.1} vs {pj:.1} N^2 m^2 s ({}), E {oe:.1} vs {pe:.1} J ({}), grid ({}, model) {og:.1} vs {pg:.1} J ({})",
        red(oj, pj),
        red(oe, pe),
        c.policy,
        red(og, pg)
    );
    if let (Some(a), Some(b), Some(ra), Some(rb)) = (
        c.optimal_e_grid,
        c.poly7_e_grid,
        r.optimal_e_grid,
        r.poly7_e_grid,
    ) {
        let (o, p) = ([a[0] + ra[0], a[1] + ra[1]], [b[0] + rb[0], b[1] + rb[1]]);
        let _ = writeln!(
            s,
            "  cycle totals (prototype): brake_resistor {:.1} vs {:.1} J ({}), regenerate {:.1} vs {:.1} J ({}); {:.4} vs {:.4} kWh for the stack (brake_resistor)",
            o[0],
            p[0],
            red(o[0], p[0]),
            o[1],
            p[1],
            red(o[1], p[1]),
            o[0] / 3.6e6,
            p[0] / 3.6e6
        );
    }
}
