//! The shipped Fig. 6 task (`scenarios/energy_optimal_vs_poly7.toml`) against its
//! `[cell]` (issue 11, "The shipped scenarios' plans are collision-free"): every plan
//! keeps the safety distance at every sample, checked by the run's checker and,
//! independently, by a closed form (the carried box and the cell's boxes are all
//! axis-aligned: the box keeps the yaw 0); each optimum's clearance constraint is
//! reported inactive; an optimum that goes below the safety distance makes the run exit
//! 1 and say so; the status itself on hand-made checks.

mod common;
use common::{loops, palletizer, repo};
use palletizer_energy::experiments::clearance::{
    ClearanceEvent, ClearanceSummary, TrajectoryChecks,
};
use palletizer_energy::experiments::energy_comparison::clearance_constraint::status;
use palletizer_energy::experiments::{Silent, energy_comparison};
use palletizer_energy::kinematics::{PalletizerKinematics, flange_yaw};
use palletizer_energy::scenario::{ExperimentConfig, Scenario};
use std::process::Command;

/// Distance between two axis-aligned boxes (centre, half size), m; 0 when they touch or
/// overlap.
fn aabb_distance(c1: [f64; 3], h1: [f64; 3], c2: [f64; 3], h2: [f64; 3]) -> f64 {
    (0..3)
        .map(|a| ((c1[a] - c2[a]).abs() - h1[a] - h2[a]).max(0.0).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// The cell of the shipped file, written out here: layers 1-4 of the 3 x 3 stack of
/// 0.35 x 0.35 x 0.2 m boxes centred on (1.5, 0) (no gap), and the conveyor.
fn cell_boxes() -> Vec<([f64; 3], [f64; 3])> {
    let mut out = Vec::new();
    for k in 0..4 {
        for j in 0..3 {
            for i in 0..3 {
                let c = [
                    1.15 + 0.35 * i as f64,
                    -0.35 + 0.35 * j as f64,
                    0.1 + 0.2 * k as f64,
                ];
                out.push((c, [0.175, 0.175, 0.1]));
            }
        }
    }
    out.push(([0.0, -2.0125, 0.4], [0.25, 0.5875, 0.4]));
    out
}

/// Every plan of the shipped task is collision-free and keeps the safety distance
/// (0.05 m) at every 1 ms sample; both optima's clearance constraint is inactive (least
/// margin measured 0.027 m, the robot's own waist / parallel-arm pair at the pick); the
/// J optimum's indirect check holds (0.0007 % measured). Independently: the carried box
/// (0.35 x 0.35 x 0.2 m, its top face centred on the tool point, yaw 0) keeps at least
/// the safety distance from every box of the cell and the floor, at the 1 ms samples and
/// half-way between them (the run's checker measured 9.7 cm, the grid optimum over box
/// (1, 1, 4)).
#[test]
fn the_shipped_fig6_plans_keep_the_safety_distance_and_the_constraint_is_inactive() {
    let scn = Scenario::from_file(&repo("scenarios/energy_optimal_vs_poly7.toml")).unwrap();
    let ExperimentConfig::EnergyComparison(cfg) = &scn.experiment else {
        panic!("an energy comparison")
    };
    assert!(cfg.cell.is_some(), "the shipped Fig. 6 task has a [cell]");
    let v = energy_comparison::run(cfg, &scn.load_robot().unwrap(), &Silent).unwrap();
    assert!(v.bounds.all_hold, "{:?}", v.bounds);
    assert!(!v.collides());
    assert!(!v.cell.is_empty());
    assert_eq!(v.checks.len(), 4);
    for c in &v.checks {
        let cl = c.clearance.as_ref().expect("checked against the cell");
        assert!(!cl.collides, "{}", c.trajectory);
        assert!(
            cl.first_below_safety.is_none(),
            "{}: {:?}",
            c.trajectory,
            cl.first_below_safety
        );
        assert!(
            cl.min_clearance_m >= 0.05,
            "{}: {}",
            c.trajectory,
            cl.min_clearance_m
        );
    }
    assert_eq!(v.clearance_constraint.len(), 2);
    for (s, name) in v
        .clearance_constraint
        .iter()
        .zip(["energy_optimal", "grid_optimal"])
    {
        assert_eq!(s.trajectory, name);
        assert!(s.inactive && s.min_margin_m >= 0.0, "{s:?}");
    }
    assert!(!v.constraint_violated());
    assert!(v.planner.check_difference_percent.unwrap() < 0.5);
    // independent: the carried box against the cell's boxes and the floor, closed form
    let d = palletizer();
    let l = loops(&d);
    let kin = PalletizerKinematics::from_description(&d, "tcp", &l.combined_limit).unwrap();
    let cell = cell_boxes();
    let half = [0.175, 0.175, 0.1];
    for tr in &v.trajectories {
        let steps = (tr.duration() / 5e-4).round() as usize;
        let mut least = f64::INFINITY;
        for i in 0..=steps {
            let q = tr.at(i as f64 * 5e-4).0;
            assert!(
                flange_yaw(&[q[0], q[1], q[2], q[3]]).abs() < 1e-9,
                "yaw kept"
            );
            let p = kin.tool_position(&[q[0], q[1], q[2], q[3]]);
            let c = [p[0], p[1], p[2] - half[2]];
            least = least.min(c[2] - half[2]); // the floor
            for (bc, bh) in &cell {
                least = least.min(aabb_distance(c, half, *bc, *bh));
            }
        }
        assert!(
            least >= 0.05,
            "{}: carried box {least} m from the cell",
            tr.name()
        );
    }
}

/// With via points 0.2 m above the pick and 0.25 m above the place the grid optimum
/// passes box (1, 1, 4) at about 3.5 cm (measured on 2026-12-12): no collision, but
/// below the 5 cm safety distance, so it is not the clearance-feasible optimum. The run
/// completes, exits 1 and says so (without the check it exits 0: nothing collides and
/// the variant has no bounds).
#[test]
fn an_optimum_below_the_safety_distance_makes_the_point_to_point_run_exit_1() {
    let dir = std::env::temp_dir().join(format!("pe-fig6-cell-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(repo("scenarios/energy_optimal_vs_poly7.toml")).unwrap();
    let text = text.replace(
        "../robots/",
        &format!("{}/robots/", env!("CARGO_MANIFEST_DIR")),
    );
    let text = text[..text.find("\n[bounds]").unwrap()]
        .replace("point = [0.0, -1.6, 1.3]", "point = [0.0, -1.6, 1.2]")
        .replace("point = [1.15, -0.35, 1.3]", "point = [1.15, -0.35, 1.25]")
        .replace("count = 10", "count = 0");
    assert!(text.contains("[0.0, -1.6, 1.2]") && text.contains("[1.15, -0.35, 1.25]"));
    let p = dir.join("scenario.toml");
    std::fs::write(&p, text).unwrap();
    let out = dir.join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_validate"))
        .args([
            p.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--no-rrd",
            "-q",
        ])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "{stdout}");
    assert!(stdout.contains("grid_optimal: VIOLATED"), "{stdout}");
    assert!(
        stdout.contains("VIOLATES the clearance rule (exit 1)"),
        "{stdout}"
    );
    assert!(!stdout.contains("COLLIDES"), "{stdout}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let cc = s["clearance_constraint"].as_array().unwrap();
    assert_eq!(cc.len(), 2);
    assert_eq!(cc[1]["trajectory"], "grid_optimal");
    assert_eq!(cc[1]["inactive"], false);
    let m = cc[1]["min_margin_m"].as_f64().unwrap();
    assert!((-0.05..0.0).contains(&m), "{m}");
    assert_eq!(cc[1]["pair"][1], "stack: box (1, 1, 4)");
    let _ = std::fs::remove_dir_all(&dir);
}

fn checks(name: &str, margins: Vec<f64>, below: bool) -> TrajectoryChecks {
    let ev = |t: f64, d: f64| ClearanceEvent {
        time_s: t,
        clearance_m: d,
        pair: ["payload".into(), "stack: box (1, 1, 4)".into()],
        points: [[0.0; 3]; 2],
        required_m: None,
    };
    TrajectoryChecks {
        trajectory: name.into(),
        clearance: Some(ClearanceSummary {
            safety_distance_m: 0.05,
            min_clearance_m: 0.03,
            min_clearance_pair: ["payload".into(), "stack: box (1, 1, 4)".into()],
            min_clearance_time_s: 0.002,
            minimum: ev(0.002, 0.03),
            first_below_safety: below.then(|| ev(0.001, 0.04)),
            first_collision: None,
            collides: false,
        }),
        limit_hits: vec![],
        measured_limit_hits: vec![],
        per_sample: vec![],
        margins,
        points: vec![],
    }
}

/// The status: the least margin over the samples (NaN skipped), inactive only when it
/// is at least 0; the baselines and the checks without a cell are not listed.
#[test]
fn the_constraint_status_takes_the_least_margin_of_each_optimum() {
    let mut no_cell = checks("grid_optimal", vec![], false);
    no_cell.clearance = None;
    let st = status(&[
        checks("poly7", vec![-1.0], true),
        checks("energy_optimal", vec![0.3, f64::NAN, 0.01, 0.2], false),
        checks("grid_optimal", vec![0.1, -0.01, -0.02, 0.05], true),
        no_cell,
    ]);
    assert_eq!(st.len(), 2);
    assert_eq!(st[0].trajectory, "energy_optimal");
    assert!(st[0].inactive);
    assert_eq!(st[0].min_margin_m, 0.01);
    assert_eq!(st[0].time_s, 0.002);
    assert_eq!(st[1].trajectory, "grid_optimal");
    assert!(!st[1].inactive);
    assert_eq!(st[1].min_margin_m, -0.02);
    assert_eq!(st[1].time_s, 0.001, "the first violation's time");
}
