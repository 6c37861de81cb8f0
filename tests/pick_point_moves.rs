//! The pick-point search's palletizing moves (issue 11, `[search] lift, approach`;
//! `src/experiments/pick_point/moves.rs`), on tests/data/pick_point_moves.toml:
//! - one task planned with the moves and the cell's rule: the tool vertical over the
//!   lift and the approach at every 1 ms sample, the segment ends at the given heights,
//!   J at least the one-transfer plan's (the grid stage's bound: module doc of
//!   `experiments::pick_point::moves`), and the plan swept clear of the cell;
//! - bad move keys exit 2 naming the key and its line.

mod common;
use common::search_context::with_grid_context;
use common::*;
use palletizer_energy::experiments::pick_point::clearance::SearchCell;
use palletizer_energy::experiments::pick_point::{Context, moves, run::search_moves};
use palletizer_energy::experiments::planning;
use palletizer_energy::scenario::{ExperimentConfig, Scenario};
use std::process::Command;

/// Horizontal tool deviation allowed within the vertical segments, m: 1e-9. The
/// planner's family is vertical there by construction (the closed-form IK of points on
/// the line, `energy_optimal::direct::PiecewiseTrajectory`), so what is left is the
/// rounding of the IK and the forward kinematics, about 1e-15 m (tests/moves.rs); the
/// earlier global-polynomial family deviated by 11.2 mm over this 0.3 m approach.
const VERTICAL_TOLERANCE: f64 = 1e-9;

#[test]
fn a_task_with_moves_is_vertical_at_both_ends_clear_of_the_cell_and_above_its_bound() {
    let p = repo("tests/data/pick_point_moves.toml");
    let scn = Scenario::from_file(&p).unwrap();
    let ExperimentConfig::PickPointSearch(cfg) = &scn.experiment else {
        panic!("a pick-point search")
    };
    let robot = scn.load_robot().unwrap();
    with_grid_context(cfg, &robot, |grid| {
        let ctx = Context {
            speed_limits: Some(planning::speed_limits(&robot.desc, &robot.drives)),
            moves: search_moves(cfg, &robot, &grid),
            ..grid.clone()
        };
        let m = ctx.moves.clone().expect("the scenario's moves");
        let cell = SearchCell::new(cfg, &robot, &ctx)
            .unwrap()
            .expect("a [cell]");
        // candidate (1, 1) of the 3 x 4 grid, beside the stack; box (1, 1, 1) on the pallet
        let point = [1.4, 1.0, 0.35];
        let pick = ctx.pick(point).unwrap();
        let b = 0;
        let t = moves::task(&ctx, &m, Some(&cell), &pick, b).expect("a plan with moves");
        let bound = grid.task(&pick, b, None).unwrap().j;
        assert!(
            t.j >= bound * (1.0 - 1e-6),
            "J with moves {} below the one-transfer J {bound}",
            t.j
        );
        let place = ctx.boxes[b].place;
        let p0 = grid.kin.tool_position(&pick);
        let dur = palletizer_energy::energy_optimal::direct::JointStates::total_time(&t.traj);
        let mut st = vec![[0.0; 4]; 3];
        let at = |time: f64, st: &mut Vec<[f64; 4]>| {
            t.traj.state(time, st);
            grid.kin
                .tool_position(&[st[0][0], st[1][0], st[2][0], -st[0][0]])
        };
        let n = (dur / 1e-3).ceil() as usize;
        for i in 0..=n {
            let time = dur * i as f64 / n as f64;
            let x = at(time, &mut st);
            let end = if time <= t.t_lift {
                p0
            } else if time >= t.t_approach {
                place
            } else {
                continue;
            };
            let h = ((x[0] - end[0]).powi(2) + (x[1] - end[1]).powi(2)).sqrt();
            assert!(
                h <= VERTICAL_TOLERANCE,
                "t = {time:.3} s: {h} m off the vertical"
            );
        }
        // the segment ends at their heights (by construction: the IK's rounding)
        let zl = at(t.t_lift, &mut st)[2] - p0[2];
        let za = at(t.t_approach, &mut st)[2] - place[2];
        assert!(
            (zl - m.lift).abs() < 1e-9,
            "lift ends {zl} m above the pick"
        );
        assert!(
            (za - m.approach).abs() < 1e-9,
            "approach starts {za} m above the place"
        );
        // the sweep at 1 ms (`SearchCell::check_moves`, inside `moves::task`) passed; the
        // same plan with the lift's contacts everywhere must fail at the place (the carried
        // box rests on the pallet there, which only the approach allows)
        let all_lift = cell.check_moves(&ctx, b, &t.traj, (dur, dur));
        assert!(all_lift.is_err(), "the place's contact is not seen");
    });
}

fn validate(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_validate"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn bad_move_keys_of_the_search_exit_2_naming_the_key_and_line() {
    let text = std::fs::read_to_string(repo("tests/data/pick_point_moves.toml"))
        .unwrap()
        .replace(
            "../../robots/",
            &format!("{}/robots/", env!("CARGO_MANIFEST_DIR")),
        );
    let cases = [
        (
            "lift = 0.1",
            "lift = -0.1",
            "search.lift",
            "must be a number in",
        ),
        (
            "approach = 0.3",
            "approach = 1.5",
            "search.approach",
            "must be a number in",
        ),
        (
            "approach = 0.3",
            "",
            "search.lift",
            "both 'lift' and 'approach'",
        ),
        (
            "lift = 0.1",
            "",
            "search.approach",
            "both 'lift' and 'approach'",
        ),
        (
            "lift = 0.1",
            "lift = 0.1\nconveyor = [1.5, 0.0]",
            "search.conveyor",
            "give [length, width] in m",
        ),
        (
            "lift = 0.1",
            "lift = 0.1\nconveyor = [1.5]",
            "search.conveyor",
            "give [length, width] in m",
        ),
    ];
    let dir = std::env::temp_dir().join(format!("pe-ppm-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (k, (from, to, key, what)) in cases.iter().enumerate() {
        assert!(text.contains(from), "{from}");
        let p = dir.join(format!("bad{k}.toml"));
        std::fs::write(&p, text.replacen(from, to, 1)).unwrap();
        let out = dir.join(format!("out{k}"));
        let (code, err) = validate(&[p.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert_eq!(code, 2, "{to}: {err}");
        let name = format!("bad{k}.toml:");
        let at = err.find(&name).expect("the file") + name.len();
        assert!(
            err[at..].starts_with(|c: char| c.is_ascii_digit()),
            "{to}: {err}"
        );
        assert!(
            err.contains(&format!("'{key}'")) && err.contains(what),
            "{to}: {err}"
        );
        assert!(!out.exists(), "{to}: an output directory was written");
    }
    // a conveyor without a [cell] to be a solid of
    let cut = text.find("\n[cell]\n").expect("the data file's [cell]");
    let bare = text[..cut].replacen("lift = 0.1", "lift = 0.1\nconveyor = [1.5, 0.5]", 1);
    let p = dir.join("bare.toml");
    std::fs::write(&p, bare).unwrap();
    let out = dir.join("out-bare");
    let (code, err) = validate(&[p.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("bare.toml:")
            && err.contains("'search.conveyor'")
            && err.contains("add a [cell]"),
        "{err}"
    );
    assert!(!out.exists(), "an output directory was written");
    // a conveyor without the lift and approach that let the carried box rest on it
    let p = dir.join("nolift.toml");
    let nolift = text.replacen("lift = 0.1\napproach = 0.3", "conveyor = [1.5, 0.5]", 1);
    assert!(nolift.contains("conveyor = [1.5, 0.5]"));
    std::fs::write(&p, nolift).unwrap();
    let out = dir.join("out-nolift");
    let (code, err) = validate(&[p.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("nolift.toml:")
            && err.contains("'search.conveyor'")
            && err.contains("only a lift allows"),
        "{err}"
    );
    assert!(!out.exists(), "an output directory was written");
}
