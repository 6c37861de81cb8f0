//! The end-pose check of the certification with palletizing moves (issue 11;
//! `experiments::pick_point::moves::end_poses`, run on every task of a candidate before
//! any task is planned), and the candidate's first failure in stacking order with the
//! plans cut short after it (`moves::evaluate`):
//! - the shipped stack (scenarios/pick_point_search.toml, 3 x 3 x 7, gripper on the top
//!   face) with a [cell] (floor, safety distance 0.03 m; no gap, as its place points
//!   have none): every place pose of layers 1-6 keeps the rule, the three far boxes of
//!   layer 7 cannot be placed at all (the arm reaches over the boxes placed before them,
//!   or the waist meets the parallel arm), whatever the pick point;
//! - a pick point whose carried box lies in the stack (the grid stage's optimum of the
//!   shipped search before its pick test saw the carried box, (0.8433, -0.6678, 0.3497) m)
//!   is refused by that test, and the cell refuses its pick pose with the pair named;
//! - on tests/data/pick_point_moves.toml, the candidate's reported failure is the first
//!   failing task in stacking order, as planning every task one by one finds it.

mod common;
use common::*;
use palletizer_energy::energy_optimal::path::{PathConstraint, Segment};
use palletizer_energy::experiments::pick_point::clearance::SearchCell;
use palletizer_energy::experiments::pick_point::{self, Context, moves, run::search_moves};
use palletizer_energy::experiments::planning;
use palletizer_energy::scenario::{ExperimentConfig, Scenario};

/// The shipped search's text with moves (lift 0.1 m, approach 0.3 m) and a [cell]
/// (floor, safety distance 0.03 m), in a temporary directory, the robot paths made
/// absolute.
fn shipped_with_cell(dir: &str) -> std::path::PathBuf {
    let text = std::fs::read_to_string(repo("scenarios/pick_point_search.toml"))
        .unwrap()
        .replace(
            "../robots/",
            &format!("{}/robots/", env!("CARGO_MANIFEST_DIR")),
        )
        .replace("refine = true", "refine = true\nlift = 0.1\napproach = 0.3");
    let text = format!("{text}\n[cell]\nsafety_distance = 0.03\nfloor = 0.0\n");
    let d = std::env::temp_dir().join(format!("pe-ppe-{dir}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let p = d.join("s.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// Everything a candidate's certification needs, built as `run` builds it.
struct Setup {
    scn: Scenario,
}

impl Setup {
    fn new(p: &std::path::Path) -> Self {
        Setup {
            scn: Scenario::from_file(p).unwrap(),
        }
    }
    /// Run `f` with the certification's context, moves and cell.
    fn with<R>(
        &self,
        f: impl FnOnce(&Context, &pick_point::search::SearchMoves, &SearchCell) -> R,
    ) -> R {
        let ExperimentConfig::PickPointSearch(cfg) = &self.scn.experiment else {
            panic!("a pick-point search")
        };
        let robot = self.scn.load_robot().unwrap();
        common::search_context::with_grid_context(cfg, &robot, |grid| {
            let ctx = Context {
                speed_limits: Some(planning::speed_limits(&robot.desc, &robot.drives)),
                moves: search_moves(cfg, &robot, grid),
                ..grid.clone()
            };
            let m = ctx.moves.clone().expect("the scenario's moves");
            let cell = SearchCell::new(cfg, &robot, &ctx)
                .unwrap()
                .expect("a [cell]");
            f(&ctx, &m, &cell)
        })
    }
}

#[test]
fn the_shipped_stack_keeps_the_rule_at_every_place_but_the_far_column_of_layer_7() {
    let s = Setup::new(&shipped_with_cell("places"));
    s.with(|ctx, m, cell| {
        assert_eq!(ctx.boxes.len(), 63);
        // (box, the pair the place pose names); distances measured 2026-12-12: -0.0735,
        // -0.0375 and -0.0806 m (penetration), bound -0.02 m (half the smallest)
        let blocked = [
            ([3, 1, 7], "forearm / stack: box (1, 1, 7)"),
            ([3, 2, 7], "waist / parallel_arm"),
            ([3, 3, 7], "forearm / stack: box (1, 2, 7)"),
        ];
        for b in 0..ctx.boxes.len() {
            let path = cell.path(b);
            let th = &ctx.box_theta[b][..3];
            let g = path.value(Segment::Approach, th, None);
            let what = path.describe(Segment::Approach, th);
            let idx = ctx.boxes[b].index;
            match blocked.iter().find(|(i, _)| *i == idx) {
                None => assert!(
                    g <= m.options.path_tolerance,
                    "box {idx:?}: its place pose breaks the rule ({what})"
                ),
                Some((_, pair)) => {
                    assert!(what.starts_with(pair), "box {idx:?}: {what}");
                    // the independent clearance query of the sweep at that pose
                    let c = cell.checker(b).clearance(&path.full(th));
                    assert!(c.distance < -0.02, "box {idx:?}: {c:?}");
                }
            }
        }
        // so every candidate is refused before a plan, at box (3, 1, 7)'s place; here
        // from a pick point that keeps the rule at every pick pose of the stack
        let pick = ctx.pick([0.9142, -0.8063, 0.5174]).unwrap();
        let e = (0..ctx.boxes.len())
            .try_for_each(|b| moves::end_poses(ctx, m, cell, &pick, b))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("box [3, 1, 7]") && e.contains("forearm / stack: box (1, 1, 7)"),
            "{e}"
        );
    });
}

#[test]
fn a_pick_point_whose_carried_box_lies_in_the_stack_is_refused_with_the_pair() {
    let s = Setup::new(&shipped_with_cell("pick"));
    s.with(|ctx, m, cell| {
        // the grid stage's optimum before its pick test saw the carried box: the tool
        // point 0.1 m outside the stack's bounding box, but the carried box (0.35 m
        // wide, hanging 0.2 m below the tool point) reaches into box (1, 1, 1) by 3.2 cm
        // (measured 2026-12-12; bound 2 cm). The grid stage now refuses it itself
        let point = [0.8433, -0.6678, 0.3497];
        let e = ctx.pick(point).unwrap_err().to_string();
        assert!(e.contains("carried box inside the stack"), "{e}");
        // and the cell, independently: box (1, 1, 1) is placed first, with no box
        // present, so its pick pose keeps the rule; box (2, 1, 1)'s pick pose, with box
        // (1, 1, 1) placed, does not, and the sweep's own query agrees
        let pick = ctx.kin.inverse(point, 0.0).unwrap();
        assert!(moves::end_poses(ctx, m, cell, &pick, 0).is_ok());
        let e = moves::end_poses(ctx, m, cell, &pick, 1)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("box [2, 1, 1]")
                && e.contains("(lift)")
                && e.contains("t = 0.000 s")
                && e.contains("payload / stack: box (1, 1, 1)"),
            "{e}"
        );
        let c = cell.checker(1).clearance(&cell.path(1).full(&pick[..3]));
        assert!(c.distance < -0.02, "{c:?}");
    });
}

#[test]
fn the_candidates_failure_is_its_first_failing_task_in_stacking_order() {
    let s = Setup::new(&repo("tests/data/pick_point_moves.toml"));
    s.with(|ctx, m, cell| {
        // beside the stack (candidate (1, 1) of the 3 x 4 grid): box (1, 1, 1) plans,
        // box (2, 1, 1) does not (measured 2026-12-12)
        let point = [1.4, 1.0, 0.35];
        let pick = ctx.pick(point).unwrap();
        let first = (0..ctx.boxes.len())
            .find_map(|b| moves::task(ctx, m, Some(cell), &pick, b).err())
            .expect("a failing task");
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let e = pool
                .install(|| moves::evaluate(ctx, m, Some(cell), point))
                .unwrap_err();
            assert_eq!(e.to_string(), first.to_string(), "{threads} threads");
        }
    });
}

/// `[search] conveyor` (`SearchCell::at`): the candidate's conveyor is a belt under the
/// carried box, from the floor up to the box's bottom, running from the candidate
/// radially away from the robot's axis. Checked through the cell's own distance query
/// (parry, on the URDF's payload box): at the pick pose the payload rests on the belt
/// (distance 0 to round-off) and nothing else is closer; a candidate whose carried box
/// would stand below the floor, or whose belt would run through the stack, is refused
/// with the reason.
#[test]
fn a_candidates_conveyor_is_a_belt_under_the_carried_box() {
    let p = shipped_with_cell("conveyor");
    let text = std::fs::read_to_string(&p).unwrap().replace(
        "\nlift = 0.1\napproach = 0.3\n",
        "\nlift = 0.1\napproach = 0.3\nconveyor = [1.5, 0.5]\n",
    );
    std::fs::write(&p, text).unwrap();
    let s = Setup::new(&p);
    s.with(|ctx, _, cell| {
        assert_eq!(cell.conveyor, Some([1.5, 0.5]));
        let point = [0.9142, -0.8063, 0.5174];
        let cc = cell.at(ctx, point).expect("a conveyor").unwrap();
        let ch = cc.checker(0);
        let belt = (ch.cell.obstacles.iter()).filter(|o| o.name == "conveyor");
        assert_eq!(belt.count(), 1);
        let pick = ctx.kin.inverse(point, 0.0).unwrap();
        let c = ch.clearance(&pick);
        assert!(c.distance.abs() <= 1e-6, "{c:?}");
        assert_eq!(
            (c.body1.as_str(), c.body2.as_str()),
            ("payload", "conveyor")
        );
        // below the floor: the carried box's bottom at 0.15 - 0.2 m
        let e = cell
            .at(ctx, [0.9142, -0.8063, 0.15])
            .unwrap()
            .err()
            .unwrap();
        assert!(e.to_string().contains("not above the floor"), "{e}");
        // above the stack (top face 1.4 m): the belt stands in it
        let e = cell.at(ctx, [1.5, 0.0, 1.9]).unwrap().err().unwrap();
        assert!(
            e.to_string()
                .starts_with("conveyor: the conveyor overlaps box ("),
            "{e}"
        );
    });
    // an obstacle on the side candidate's belt (1.0 m out along its radius, under the
    // belt's top at 0.317 m) makes it refuse that candidate, by the obstacle's name
    let text = std::fs::read_to_string(&p).unwrap()
        + "\n[[cell.obstacle]]\nname = \"post\"\nsize = [0.2, 0.2, 0.2]\ncenter = [1.66, -1.47, 0.1]\n";
    std::fs::write(&p, text).unwrap();
    Setup::new(&p).with(|ctx, _, cell| {
        let e = cell
            .at(ctx, [0.9142, -0.8063, 0.5174])
            .unwrap()
            .err()
            .unwrap();
        assert_eq!(e.to_string(), "conveyor: the conveyor overlaps post");
    });
}
