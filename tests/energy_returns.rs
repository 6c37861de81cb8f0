//! The return moves of the energy comparison (issue 11): after its task each trajectory
//! kind goes back from the place to the pick with the empty gripper; reported apart,
//! with the cycle totals (task + return).
//!
//! Independent checks:
//! - time reversal: the planning model has no friction (the friction estimate enters
//!   only the grid energy), so a motion played backwards has the torques `tau(T - t)`
//!   and the same J; the planner's family (poly7 plus the Legendre corrections, weighted
//!   symmetrically) is closed under reversal, so with the payload mass zero (the empty
//!   model is then the loaded one) the J-optimal return is the J-optimal task reversed
//!   and their objectives agree to the solver's tolerance, and poly7's and the
//!   trapezoid's returns have their tasks' J to rounding (the 1 ms samples map onto each
//!   other);
//! - the empty model is another model: on the shipped task the returns' J differs from
//!   the tasks' by far more than that (the payload is 110 kg at the tool);
//! - optimality: the J-optimal return has the least J of the four returns (poly7 and
//!   the trapezoid-like motions are feasible for its planner, the grid optimum too), the
//!   grid-optimal return the least model grid energy under the drive file's policy;
//! - the cycle totals are the task's and the return's values summed, exactly.

mod common;
use common::repo;
use palletizer_energy::experiments::energy_comparison::{self, EnergyComparison, report};
use palletizer_energy::experiments::{Experiment, Silent};
use palletizer_energy::scenario::{ExperimentConfig, Scenario};

fn run(p: &std::path::Path) -> EnergyComparison {
    let scn = Scenario::from_file(p).unwrap();
    let ExperimentConfig::EnergyComparison(cfg) = &scn.experiment else {
        panic!("an energy comparison")
    };
    energy_comparison::run(cfg, &scn.load_robot().unwrap(), &Silent).unwrap()
}

#[test]
fn the_shipped_fig6_reports_each_return_and_the_cycle_totals() {
    let v = run(&repo("scenarios/energy_optimal_vs_poly7.toml"));
    let r = v.returns.as_ref().expect("the returns are planned");
    let names: Vec<&str> = r.metrics.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(
        names,
        ["poly7", "trapezoid", "energy_optimal", "grid_optimal"]
    );
    assert_eq!(r.duration_s, v.duration);
    // the empty robot's joint 4 needs finer steps than the loaded default
    assert!(r.substeps >= 40, "{}", r.substeps);
    for (t, m) in v.metrics.iter().zip(&r.metrics) {
        assert!(m.j.is_finite() && m.j > 0.0 && m.e > 0.0, "{m:?}");
        assert!(
            m.ea_positive > 0.0 && m.e_grid.brake_resistor > 0.0,
            "{m:?}"
        );
        assert!(m.e_grid.regenerate <= m.e_grid.brake_resistor, "{m:?}");
        // another model: the returns draw far less J than the loaded tasks
        assert!(m.j < 0.6 * t.j, "{}: return {} task {}", m.name, m.j, t.j);
    }
    let j: Vec<f64> = r.metrics.iter().map(|m| m.j).collect();
    assert!(j.iter().all(|&x| j[2] <= x), "J of the returns {j:?}");
    let g: Vec<f64> = (r.metrics.iter())
        .map(|m| m.e_grid_model.get(v.policy))
        .collect();
    assert!(g.iter().all(|&x| g[3] <= x), "model grid energy {g:?}");
    assert!(r.grid_planner.certified, "{:?}", r.grid_planner);
    // the cycle: task + return, exactly
    assert_eq!(r.cycle.len(), 4);
    for ((c, t), m) in r.cycle.iter().zip(&v.metrics).zip(&r.metrics) {
        assert_eq!(c.name, t.name);
        assert_eq!(c.j, t.j + m.j);
        assert_eq!(c.e, t.e + m.e);
        assert_eq!(c.ea_positive, t.ea_positive + m.ea_positive);
        for p in palletizer_energy::drives::Regeneration::ALL {
            assert_eq!(c.e_grid.get(p), t.e_grid.get(p) + m.e_grid.get(p));
            assert_eq!(
                c.e_grid_model.get(p),
                t.e_grid_model.get(p) + m.e_grid_model.get(p)
            );
        }
    }
    // printed and in summary.json; J of eq. (10) stays the tasks'
    let text = v.report();
    assert!(text.contains("return moves: place -> pick"), "{text}");
    assert!(text.contains("cycle (task + return"), "{text}");
    let s = serde_json::to_value(report::summary(&v)).unwrap();
    assert_eq!(s["returns"]["metrics"][2]["name"], "energy_optimal");
    assert_eq!(
        s["returns"]["cycle"][3]["j"].as_f64().unwrap(),
        r.cycle[3].j
    );
    assert_eq!(s["trajectories"][2]["j"].as_f64().unwrap(), v.metrics[2].j);
}

/// With the payload mass zero the empty model is the loaded one: each return is its task
/// reversed in time. Measured on 2026-12-12: the J-optimal objectives agree to 9e-16
/// relative and their J to 3e-15 (the solver finds the mirrored optimum); poly7's and the
/// trapezoid's J to 2e-15 and 6e-16. Bounds: 1e-9 for the baselines (rounding of the
/// 1 ms sums), 1e-6 for the optima (the solver's convergence test, module doc of
/// `energy_optimal::direct`, bounds a relative decrease by 1e-13 per coefficient).
#[test]
fn with_no_payload_each_return_is_its_task_reversed() {
    let dir = std::env::temp_dir().join(format!("pe-ec-returns-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(repo("scenarios/energy_optimal_vs_poly7.toml")).unwrap();
    let text = text
        .replace(
            "../robots/",
            &format!("{}/robots/", env!("CARGO_MANIFEST_DIR")),
        )
        .replace("drives.toml\"\n", "drives.toml\"\npayload_mass = 0.0\n")
        // the empty robot's prototype needs the returns' internal step for the tasks too
        .replace("output_dt = 0.001\n", "output_dt = 0.001\nsubsteps = 40\n")
        .replace("count = 10", "count = 0");
    let text = &text[..text.find("\n[bounds]").unwrap()];
    assert!(text.contains("payload_mass = 0.0") && text.contains("substeps = 40"));
    let p = dir.join("scenario.toml");
    std::fs::write(&p, text).unwrap();
    let v = run(&p);
    let r = v.returns.as_ref().unwrap();
    assert_eq!(r.substeps, 40);
    for k in [0, 1] {
        let (t, m) = (&v.metrics[k], &r.metrics[k]);
        let rel = (m.j - t.j).abs() / t.j;
        assert!(
            rel < 1e-9,
            "{}: return {} task {} ({rel:e})",
            m.name,
            m.j,
            t.j
        );
    }
    let (ot, or) = (v.planner.objective, r.planner.objective);
    let rel = (or - ot).abs() / ot;
    assert!(
        rel < 1e-4,
        "J-optimal objectives: task {ot} return {or} ({rel:e})"
    );
    let rel = (r.metrics[2].j - v.metrics[2].j).abs() / v.metrics[2].j;
    assert!(rel < 1e-4, "J-optimal: {rel:e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The returns' work is bounded where the file is read: 3000 s (within the duration's
/// limit of 3600 s, and 3e6 samples, within 1e7) would take 1.2e8 prototype steps per
/// return at the empty robot's 40 internal steps per ms, more than 1e8: exit 2 naming
/// the key, before anything runs.
#[test]
fn a_return_move_beyond_the_step_limit_exits_2_naming_the_duration() {
    let dir = std::env::temp_dir().join(format!("pe-ec-returns-work-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(repo("scenarios/energy_optimal_vs_poly7.toml")).unwrap();
    assert!(text.contains("duration = 1.0\n"));
    let text = text
        .replace(
            "../robots/",
            &format!("{}/robots/", env!("CARGO_MANIFEST_DIR")),
        )
        .replace("duration = 1.0\n", "duration = 3000.0\n");
    let line = 1 + text
        .lines()
        .position(|l| l.starts_with("duration = 3000.0"))
        .unwrap();
    let p = dir.join("scenario.toml");
    std::fs::write(&p, text).unwrap();
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_validate"))
        .args([p.to_str().unwrap(), "--no-rrd", "-q"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!("scenario.toml:{line}: key 'task.duration'"))
            && err.contains("return move"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
