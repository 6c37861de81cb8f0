//! The power flow of one drive and of the cell's shared DC bus.
//!
//! Per axis, from the motor torque `T_m` (N·m, motor side) and the motor speed `w`
//! (rad/s):
//!
//! ```text
//! i     = T_m / k_t                      A RMS phase current (torque producing; signed)
//! P_m   = T_m w                          W, mechanical power at the motor shaft
//! P_cu  = 3 R i^2                        W, copper loss of a star winding, R per phase
//! P_inv = a |i| + b i^2                  W, inverter loss
//! P_el  = P_m + P_cu + P_inv             W, electrical power drawn from the DC bus
//! ```
//!
//! The bus adds the axes' `P_el` (they exchange power through it): `P_bus = sum P_el`.
//! The supply then draws from the grid, with standby power `P_sb`:
//!
//! ```text
//! P_bus >= 0:                    P_grid = P_sb + P_bus / eta_s
//! P_bus <  0, brake_resistor:    P_grid = P_sb            (-P_bus burnt in the resistor)
//! P_bus <  0, regenerate:        P_grid = P_sb + eta_r P_bus   (returned to the grid)
//! ```
//!
//! so that `P_grid = P_bus + P_supply_loss + P_brake + P_sb` holds exactly in every case
//! (the energy balance's electrical part). The planner smooths `max(P_bus, 0)` by
//! [`smooth_max0`].

use super::Drive;
use thiserror::Error;

/// The power flow of one axis at one instant (W, A).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisPower {
    /// RMS phase current, A (signed with the torque).
    pub current: f64,
    /// `T_m w`, W.
    pub mechanical: f64,
    /// Copper loss, W.
    pub copper: f64,
    /// Inverter loss, W.
    pub inverter: f64,
    /// Drawn from the DC bus, `mechanical + copper + inverter`, W.
    pub electrical: f64,
}

impl Drive {
    /// Motor torque constant k_t, N·m/A RMS.
    pub fn torque_constant(&self) -> f64 {
        self.spec.torque_constant
    }
    /// Winding resistance per phase, Ω.
    pub fn winding_resistance(&self) -> f64 {
        self.spec.winding_resistance
    }
    /// `R_eq / k_t^2 = 3 R / k_t^2`, W/(N·m)²: the copper loss per squared motor torque.
    pub fn copper_coefficient(&self) -> f64 {
        3.0 * self.spec.winding_resistance / (self.spec.torque_constant.powi(2))
    }
    /// Inverter loss coefficients `(a, b)` of `a |i| + b i^2` (W/A, W/A²).
    pub fn inverter_coefficients(&self) -> (f64, f64) {
        (
            self.spec.inverter_loss_linear,
            self.spec.inverter_loss_quadratic,
        )
    }

    /// Power flow at motor torque `tm` (N·m) and motor speed `w` (rad/s).
    pub fn axis_power(&self, tm: f64, w: f64) -> AxisPower {
        self.axis_power_with_work(tm, tm * w)
    }

    /// As [`Self::axis_power`] with the mechanical power given (e.g. the exact work of a
    /// step divided by its length).
    pub fn axis_power_with_work(&self, tm: f64, mechanical: f64) -> AxisPower {
        let i = tm / self.spec.torque_constant;
        let copper = 3.0 * self.spec.winding_resistance * i * i;
        let (a, b) = self.inverter_coefficients();
        let inverter = a * i.abs() + b * i * i;
        AxisPower {
            current: i,
            mechanical,
            copper,
            inverter,
            electrical: mechanical + copper + inverter,
        }
    }
}

/// What happens to power the axes return to the bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Regeneration {
    /// Dissipated in a brake resistor (most robot controllers).
    BrakeResistor,
    /// Returned to the grid through the supply, with the regeneration efficiency.
    Regenerate,
}

impl Regeneration {
    /// Both policies, the default first.
    pub const ALL: [Regeneration; 2] = [Regeneration::BrakeResistor, Regeneration::Regenerate];

    /// The drive file's and the outputs' name.
    pub fn name(self) -> &'static str {
        match self {
            Regeneration::BrakeResistor => "brake_resistor",
            Regeneration::Regenerate => "regenerate",
        }
    }

    /// From its name.
    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.name() == s)
    }
}

/// A bus parameter out of its range.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("bus: {key} = {value} must be a finite number {rule}")]
pub struct BusError {
    pub key: &'static str,
    pub value: f64,
    pub rule: &'static str,
}

/// The cell's shared DC bus and its supply, checked (SI units).
#[derive(Debug, Clone, PartialEq)]
pub struct Bus {
    supply_efficiency: f64,
    regeneration: Regeneration,
    regeneration_efficiency: f64,
    standby_power: f64,
}

/// The flow at the grid for one bus power (W).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BusFlow {
    /// Drawn from the grid (negative: returned), W.
    pub grid: f64,
    /// Lost in the supply (rectifier or regenerative front end), W.
    pub supply_loss: f64,
    /// Burnt in the brake resistor, W.
    pub brake: f64,
    /// Standby, W.
    pub standby: f64,
}

impl Bus {
    /// Check: efficiencies in (0, 1], standby power >= 0.
    pub fn new(
        supply_efficiency: f64,
        regeneration: Regeneration,
        regeneration_efficiency: f64,
        standby_power: f64,
    ) -> Result<Self, BusError> {
        for (key, value) in [
            ("supply_efficiency", supply_efficiency),
            ("regeneration_efficiency", regeneration_efficiency),
        ] {
            if !(value.is_finite() && value > 0.0 && value <= 1.0) {
                let rule = "in (0, 1]";
                return Err(BusError { key, value, rule });
            }
        }
        if !(standby_power.is_finite() && standby_power >= 0.0) {
            let (key, value, rule) = ("standby_power", standby_power, ">= 0");
            return Err(BusError { key, value, rule });
        }
        Ok(Bus {
            supply_efficiency,
            regeneration,
            regeneration_efficiency,
            standby_power,
        })
    }

    /// An ideal bus: lossless supply, everything returned, no standby.
    pub fn ideal() -> Self {
        Bus::new(1.0, Regeneration::Regenerate, 1.0, 0.0).expect("valid")
    }

    /// The default policy (the drive file's `regeneration`).
    pub fn regeneration(&self) -> Regeneration {
        self.regeneration
    }
    pub fn supply_efficiency(&self) -> f64 {
        self.supply_efficiency
    }
    pub fn regeneration_efficiency(&self) -> f64 {
        self.regeneration_efficiency
    }
    /// W.
    pub fn standby_power(&self) -> f64 {
        self.standby_power
    }

    /// The flow at the grid for bus power `p_bus` (W) under `policy`.
    pub fn flow(&self, p_bus: f64, policy: Regeneration) -> BusFlow {
        let standby = self.standby_power;
        if p_bus >= 0.0 {
            let grid = p_bus / self.supply_efficiency;
            return BusFlow {
                grid: grid + standby,
                supply_loss: grid - p_bus,
                brake: 0.0,
                standby,
            };
        }
        match policy {
            Regeneration::BrakeResistor => BusFlow {
                grid: standby,
                supply_loss: 0.0,
                brake: -p_bus,
                standby,
            },
            Regeneration::Regenerate => {
                let returned = -p_bus * self.regeneration_efficiency;
                BusFlow {
                    grid: standby - returned,
                    supply_loss: -p_bus - returned,
                    brake: 0.0,
                    standby,
                }
            }
        }
    }

    /// The grid power (W) for bus power `p_bus` with `max(p_bus, 0)` smoothed by
    /// [`smooth_max0`] with width `eps` (W), and its derivative by `p_bus`. Within
    /// `eps / 2` (times the larger of `1 / eta_s` and `eta_r`) of [`Self::flow`]'s grid
    /// power everywhere.
    pub fn grid_power_smooth(&self, p_bus: f64, policy: Regeneration, eps: f64) -> (f64, f64) {
        let (pos, dpos) = smooth_max0(p_bus, eps);
        let mut value = self.standby_power + pos / self.supply_efficiency;
        let mut slope = dpos / self.supply_efficiency;
        if policy == Regeneration::Regenerate {
            // min(p, 0) = p - max(p, 0)
            value += self.regeneration_efficiency * (p_bus - pos);
            slope += self.regeneration_efficiency * (1.0 - dpos);
        }
        (value, slope)
    }

    /// The second derivative by `p_bus` of [`Self::grid_power_smooth`] (W⁻¹, never
    /// negative: `(1 / eta_s - eta_r) eps^2 / (2 r^3)` regenerating, without `eta_r` on the
    /// brake resistor, `r = sqrt(p_bus^2 + eps^2)`).
    pub fn grid_power_smooth_curvature(&self, p_bus: f64, policy: Regeneration, eps: f64) -> f64 {
        let r = (p_bus * p_bus + eps * eps).sqrt();
        if r == 0.0 {
            return 0.0;
        }
        let d2 = 0.5 * eps * eps / (r * r * r);
        match policy {
            Regeneration::BrakeResistor => d2 / self.supply_efficiency,
            Regeneration::Regenerate => {
                d2 * (1.0 / self.supply_efficiency - self.regeneration_efficiency)
            }
        }
    }
}

/// `max(x, 0)` smoothed: `(x + sqrt(x^2 + eps^2)) / 2`, and its derivative. The error
/// against `max(x, 0)` is largest at `x = 0`, `eps / 2`, and falls like `eps^2 / (4 |x|)`.
pub fn smooth_max0(x: f64, eps: f64) -> (f64, f64) {
    let r = (x * x + eps * eps).sqrt();
    if r == 0.0 {
        return (0.0, 0.5);
    }
    (0.5 * (x + r), 0.5 * (1.0 + x / r))
}
