//! The pick-point search's grid-stage context of a scenario, built as
//! `pick_point::run` builds it (URDF core, the grid's yaw kept), for the tests that
//! plan, evaluate or certify candidates directly.

use palletizer_energy::dynamics::core::{CoreKind, RigidCore};
use palletizer_energy::dynamics::rnea::Rdm;
use palletizer_energy::energy_optimal::RobotModel;
use palletizer_energy::experiments::config::Robot;
use palletizer_energy::experiments::pick_point::{self, Config, Context};
use palletizer_energy::experiments::robot::kinematics;

/// Run `f` with the grid stage's context of `cfg` on `robot` (loaded, or another, e.g.
/// the empty gripper's).
pub fn with_grid_context<R>(cfg: &Config, robot: &Robot, f: impl FnOnce(&Context) -> R) -> R {
    let kin = kinematics(robot).unwrap();
    let (stack, places) = pick_point::stack_and_places(cfg, &kin).unwrap();
    let core = RigidCore::new(CoreKind::Urdf, Rdm::new(&robot.desc).unwrap())
        .unwrap()
        .reduced()
        .unwrap();
    let model = RobotModel::palletizer_keeping_yaw(&core, &robot.drives, pick_point::GRID_YAW);
    let grid = pick_point::context(cfg, robot, &model, &kin, &stack, places);
    f(&grid)
}
