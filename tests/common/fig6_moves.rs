//! The Fig. 6 palletizing-moves setting of the moves tests: the shipped palletizer with
//! the tool point at the carried box's top (`tcp`), the planning model of the energy
//! comparison (URDF core, joints 1-3, joint 4 keeping yaw 0), the brake-resistor grid
//! model and the drive limits of `experiments::planning::joint_limits`; the pick
//! (0, 1.6, 1.0) m and the place (1.85, 0.35, 1.0) m of the paper's Fig. 6 task as the
//! scenario had it before its `[cell]` (the shipped `energy_optimal_vs_poly7` now
//! transfers between via points 0.3 m above its pick and place; `palletizing_cycle`
//! keeps this pick).

use super::*;
use palletizer_energy::drives::{Drives, Regeneration};
use palletizer_energy::dynamics::core::RigidCore;
use palletizer_energy::energy_optimal::direct::{JointLimits, MovesObjective, MovesProblem};
use palletizer_energy::energy_optimal::grid::GridModel;
use palletizer_energy::energy_optimal::{Boundary, Problem, RobotModel};
use palletizer_energy::kinematics::PalletizerKinematics;

/// The paper's Fig. 6 pick point (the box's top face), m.
pub const PICK: [f64; 3] = [0.0, 1.6, 1.0];
/// The paper's Fig. 6 place point, m.
pub const PLACE: [f64; 3] = [1.85, 0.35, 1.0];

/// What the problems borrow.
pub struct Setting {
    pub desc: palletizer_energy::description::Description,
    pub kin: PalletizerKinematics,
    pub drives: Drives,
    pub core: RigidCore,
    pub grid: GridModel,
}

impl Setting {
    pub fn new() -> Self {
        let desc = palletizer();
        let l = loops(&desc);
        let kin = PalletizerKinematics::from_description(&desc, "tcp", &l.combined_limit).unwrap();
        let drives = drives(&desc);
        let core = planning_core(&desc);
        let grid = GridModel::new(&drives, 3, Regeneration::BrakeResistor);
        Setting {
            desc,
            kin,
            drives,
            core,
            grid,
        }
    }

    /// The planning model (joint 4 keeping yaw 0).
    pub fn model(&self) -> RobotModel<'_> {
        RobotModel::palletizer_keeping_yaw(&self.core, &self.drives, 0.0)
    }

    /// The drive limits of joints 1-3 (peak torque, torque-speed line, link speed).
    pub fn limits(&self) -> Vec<JointLimits> {
        palletizer_energy::experiments::planning::joint_limits(&self.desc, &self.drives, 3, true)
    }

    /// The task from [`PICK`] to `place` in `duration` s, lift = approach = 0.1 m, the
    /// full boundary conditions with the jerk penalty 1e-2, the drive limits, no path
    /// constraint (set the fields to change them).
    pub fn problem<'a>(
        &'a self,
        model: &'a RobotModel<'a>,
        place: [f64; 3],
        duration: f64,
        objective: MovesObjective,
    ) -> MovesProblem<'a, RobotModel<'a>> {
        let a = self.kin.inverse_yaw(PICK, 0.0).unwrap();
        let b = self.kin.inverse_yaw(place, 0.0).unwrap();
        MovesProblem {
            base: Problem {
                model,
                start: a[..3].to_vec(),
                goal: b[..3].to_vec(),
                duration,
                boundary: Boundary::Full { jerk_penalty: 1e-2 },
                torque_limits: None,
                speed_limits: None,
            },
            tool: &self.kin,
            lift: 0.1,
            approach: 0.1,
            grid: &self.grid,
            limits: self.limits(),
            objective,
            path: None,
        }
    }
}
