//! The pick-point search with `[planning] objective = "grid_energy"` on the shipped
//! stack (scenarios/pick_point_search.toml): a grid-objective task is checked on what
//! its solve bounds, the motor torque with the friction estimate (the grid objective's
//! limit rows), not the rigid motor torque. Where the friction brakes, the rigid torque
//! exceeds the peak by up to the friction: the rigid check refused every candidate of
//! a 4 x 4 grid of this stack that J finds feasible (measured 2026-12-13: 4 of them on
//! "a task exceeds a motor torque limit", joint 1 at 101.7 N m against 100 N m, joint 2
//! at 71.2 N m against 70 N m).

mod common;
use common::*;
use palletizer_energy::energy_optimal::PlanningModel;
use palletizer_energy::experiments::pick_point::CHECK_POINTS;
use palletizer_energy::scenario::{ExperimentConfig, Scenario};

/// The shipped search with the grid objective, in a temporary directory, the robot
/// paths made absolute.
fn shipped_grid_objective() -> std::path::PathBuf {
    let text = std::fs::read_to_string(repo("scenarios/pick_point_search.toml"))
        .unwrap()
        .replace(
            "../robots/",
            &format!("{}/robots/", env!("CARGO_MANIFEST_DIR")),
        )
        .replacen(
            "torque_limits = true",
            "torque_limits = true\nobjective = \"grid_energy\"",
            1,
        );
    let d = std::env::temp_dir().join(format!("pe-ppg-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let p = d.join("s.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// The task from the 4 x 4 grid's candidate (1, 1), (1.5, 0.866, 0.2) m, to box
/// (3, 3, 1) (refused before on joint 1, 101.7 N m): it plans, its motor torque with
/// the drives' friction (recomputed here from the drive file's viscous and Coulomb
/// coefficients at 1001 points) keeps the peak torques within the check's 1 %, while
/// its rigid motor torque exceeds joint 1's 100 N m: the case the rigid check refused.
#[test]
fn a_grid_objective_task_is_checked_on_its_motor_torque_with_friction() {
    let scn = Scenario::from_file(&shipped_grid_objective()).unwrap();
    let ExperimentConfig::PickPointSearch(cfg) = &scn.experiment else {
        panic!("a pick-point search")
    };
    let robot = scn.load_robot().unwrap();
    common::search_context::with_grid_context(cfg, &robot, |ctx| {
        let point = [1.5, 0.8660254037844386, 0.2];
        let pick = ctx.pick(point).unwrap();
        let b = ctx.boxes.iter().position(|x| x.index == [3, 3, 1]).unwrap();
        let r = ctx.task(&pick, b, None).expect("the task plans and passes");
        let limits = ctx.limits.clone().expect("torque limits");
        let duration = ctx.duration(&pick, b);
        let n = 1000;
        let mut st = vec![[0.0; 4]; 3];
        let mut s = ctx.model.scratch::<f64>();
        let mut t = [0.0; 3];
        let (mut rigid, mut motor) = ([0.0f64; 3], [0.0f64; 3]);
        for i in 0..=n {
            r.traj.state(duration * i as f64 / n as f64, &mut st);
            let q = [st[0][0], st[1][0], st[2][0]];
            let dq = [st[0][1], st[1][1], st[2][1]];
            let ddq = [st[0][2], st[1][2], st[2][2]];
            ctx.model.motor_torques(&mut s, &q, &dq, &ddq, &mut t);
            for k in 0..3 {
                let d = &robot.drives[k];
                let w = d.ratio() * dq[k];
                let tm = t[k] + d.friction_viscous() * w + d.friction_coulomb() * w.signum();
                rigid[k] = rigid[k].max(t[k].abs());
                motor[k] = motor[k].max(tm.abs());
            }
        }
        println!(
            "peaks: rigid {rigid:?} N m, with friction {motor:?} N m, reported {:?} (at {} points)",
            r.peak,
            CHECK_POINTS + 1
        );
        for k in 0..3 {
            assert!(
                motor[k] <= 1.01 * limits[k],
                "joint {}: {}",
                k + 1,
                motor[k]
            );
        }
        assert!(rigid[0] > limits[0], "joint 1's rigid peak {}", rigid[0]);
    });
}
