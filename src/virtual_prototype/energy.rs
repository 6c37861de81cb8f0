//! The drive train's energy per run: the electrical flow of every internal step (copper,
//! inverter, bus, grid under each regeneration policy) and the **energy balance**
//!
//! ```text
//! E_grid = dPE + dKE_links + dKE_rotors + dE_springs + E_friction + E_damping
//!        + E_copper + E_inverter + E_supply + E_standby + E_brake  + residual
//! ```
//!
//! (`E_grid` net: drawn minus returned; `E_brake` 0 when regenerating; the returned
//! energy is `E_grid`'s negative part). Every term is measured on its own:
//! * work terms per internal step, exactly for the step's held torque: the motor work
//!   `T_m dtheta_m`, the friction work `T_f dtheta_m` (the rotor's friction is applied
//!   implicitly, so this is what acted), the copper and inverter losses `P(T_m) h`;
//! * the reducer damping from the step's relative displacement,
//!   `B ((dtheta_m / I - dtheta_l) / h)^2 h`;
//! * the stored energies from the samples at the run's ends (the links' kinetic energy
//!   with the centred rates of [`super::record`]).
//!
//! The electrical part is an identity per step (`P_el = P_m + P_cu + P_inv`,
//! `P_grid = P_bus + P_supply + P_brake + P_sb`), so the residual measures the
//! mechanical integration: rapier's semi-implicit Euler and the rotor's. It is first
//! order in the step.

use crate::drives::{Bus, Drives, Regeneration};

/// The stored energies of one sample, J: links' potential and kinetic, rotors' kinetic,
/// reducer springs'.
pub(super) struct Stored {
    pub(super) potential: f64,
    pub(super) kinetic: f64,
    pub(super) rotor: f64,
    pub(super) spring: f64,
}

/// Energies of one run under one regeneration policy, J.
#[derive(Debug, Clone, PartialEq)]
pub struct GridEnergy {
    pub policy: Regeneration,
    /// Net grid energy (drawn minus returned), J.
    pub grid: f64,
    /// Returned to the grid (0 with the brake resistor), J.
    pub returned: f64,
    /// Lost in the supply, J.
    pub supply_loss: f64,
    /// Burnt in the brake resistor, J.
    pub brake: f64,
    /// Standby, J.
    pub standby: f64,
    /// `grid - (every other term of the balance)`, J.
    pub balance_residual: f64,
}

/// The drive train's energy of a run (J unless said otherwise). Per-joint vectors in
/// the order of the active joints.
#[derive(Debug, Clone, PartialEq)]
pub struct DriveEnergy {
    /// Motor work `sum T_m dtheta_m`, per joint.
    pub motor_work: Vec<f64>,
    /// Work of the motor friction (>= 0, dissipated), per joint.
    pub friction: Vec<f64>,
    /// Reducer damping dissipation, per joint.
    pub damping: Vec<f64>,
    /// Copper loss, per joint.
    pub copper: Vec<f64>,
    /// Inverter loss, per joint.
    pub inverter: Vec<f64>,
    /// Electrical energy drawn from the bus (motor work + copper + inverter), per joint.
    pub electrical: Vec<f64>,
    /// Net bus energy, the axes' sum.
    pub bus: f64,
    /// Change of the links' potential energy, of their kinetic energy, of the rotors'
    /// kinetic energy and of the reducer springs' energy over the run.
    pub delta_potential: f64,
    pub delta_kinetic: f64,
    pub delta_rotor: f64,
    pub delta_spring: f64,
    /// One per policy, in [`Regeneration::ALL`] order.
    pub grid: Vec<GridEnergy>,
    /// Sum of the absolute motor work of the steps (the balance's scale), J.
    pub gross_motor_work: f64,
    /// Whether an enforced joint limit acted during the run
    /// ([`super::VpmSummary::position_limit_hits`]). The limit's constraint does work
    /// (an inelastic stop) that no term measures, so the balance residual then includes
    /// it: the balance does not close by construction and must be read so.
    pub limits_hit: bool,
}

impl DriveEnergy {
    pub(super) fn new(n: usize) -> Self {
        let z = || vec![0.0; n];
        DriveEnergy {
            motor_work: z(),
            friction: z(),
            damping: z(),
            copper: z(),
            inverter: z(),
            electrical: z(),
            bus: 0.0,
            delta_potential: 0.0,
            delta_kinetic: 0.0,
            delta_rotor: 0.0,
            delta_spring: 0.0,
            grid: Regeneration::ALL
                .iter()
                .map(|&policy| GridEnergy {
                    policy,
                    grid: 0.0,
                    returned: 0.0,
                    supply_loss: 0.0,
                    brake: 0.0,
                    standby: 0.0,
                    balance_residual: 0.0,
                })
                .collect(),
            gross_motor_work: 0.0,
            limits_hit: false,
        }
    }

    /// Under `policy`.
    pub fn under(&self, policy: Regeneration) -> &GridEnergy {
        self.grid
            .iter()
            .find(|g| g.policy == policy)
            .expect("every policy")
    }

    /// One internal step of length `h`: held motor torques `t_m`, friction torques `t_f`,
    /// motor displacements `dm` (rad) => the step's work and losses added.
    pub(super) fn add_step(
        &mut self,
        drives: &Drives,
        h: f64,
        t_m: &[f64],
        t_f: &[f64],
        dm: &[f64],
    ) {
        let mut p_bus = 0.0;
        for (j, d) in drives.iter().enumerate() {
            let work = t_m[j] * dm[j];
            let p = d.axis_power_with_work(t_m[j], work / h);
            self.motor_work[j] += work;
            self.gross_motor_work += work.abs();
            self.friction[j] += t_f[j] * dm[j];
            self.copper[j] += p.copper * h;
            self.inverter[j] += p.inverter * h;
            self.electrical[j] += p.electrical * h;
            p_bus += p.electrical;
        }
        self.bus += p_bus * h;
        add_bus_step(&mut self.grid, drives.bus(), p_bus, h);
    }

    /// The reducer damping of one step: relative displacement `rel` (link side, rad) of
    /// a reducer with damping `b` over `h`.
    pub(super) fn add_damping(&mut self, j: usize, b: f64, rel: f64, h: f64) {
        self.damping[j] += b * rel * rel / h;
    }

    /// The stored energies at the first and the last sample => their changes and the
    /// residuals.
    pub(super) fn close(&mut self, first: &Stored, last: &Stored) {
        self.delta_potential = last.potential - first.potential;
        self.delta_kinetic = last.kinetic - first.kinetic;
        self.delta_rotor = last.rotor - first.rotor;
        self.delta_spring = last.spring - first.spring;
        let sum = |v: &Vec<f64>| v.iter().sum::<f64>();
        let mechanical = self.delta_potential
            + self.delta_kinetic
            + self.delta_rotor
            + self.delta_spring
            + sum(&self.friction)
            + sum(&self.damping);
        let electrical = sum(&self.copper) + sum(&self.inverter);
        for g in &mut self.grid {
            let terms = mechanical + electrical + g.supply_loss + g.standby + g.brake;
            g.balance_residual = g.grid - terms;
        }
    }
}

// bus power p_bus (W) over h => every policy's grid flows added
fn add_bus_step(grid: &mut [GridEnergy], bus: &Bus, p_bus: f64, h: f64) {
    for g in grid {
        let f = bus.flow(p_bus, g.policy);
        g.grid += f.grid * h;
        g.returned += (-f.grid).max(0.0) * h;
        g.supply_loss += f.supply_loss * h;
        g.brake += f.brake * h;
        g.standby += f.standby * h;
    }
}
