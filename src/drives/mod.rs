//! Drive parameters of the active joints and the cell's DC bus (the `*.drives.toml`
//! file). Per joint: the paper's flexible-joint parameters of eq. (7) (motor rotor
//! inertia `J_m`, reducer stiffness `K` and damping `B`, reduction ratio `I`), the motor
//! torque limit of eq. (11) with its torque-speed curve, the motor's electrics (torque
//! constant, winding resistance, inverter losses) and the nominal motor friction. For the
//! cell: the shared DC bus ([`Bus`]: supply efficiency, regeneration policy, standby).
//!
//! Sides: `J_m`, the torque limits, the speeds and the friction act on the **motor**
//! shaft; `K` and `B` are **link side** (torque at the reducer output per link-side
//! deflection `D = theta_m / I - theta_l`, eq. (8)). `I` is motor turns per link turn.
//! The friction is the planner's nominal estimate; the prototype uses it unless a trial
//! perturbs it.
//!
//! Every value is checked once, where a [`Drive`] (or [`Bus`]) is made ([`Drive::new`],
//! which the file reader and every derived drive go through); a `Drive` has private
//! fields, so whoever holds one holds checked values. The power flow of a drive and of
//! the bus is in `electrics`; reading the file in `file`.

mod electrics;
mod file;

pub use electrics::{AxisPower, Bus, BusError, BusFlow, Regeneration, smooth_max0};

use thiserror::Error;

/// Errors of reading a drive file; each names the file, the key and the line.
#[derive(Debug, Error)]
pub enum DrivesError {
    #[error("{file}: cannot read: {source}")]
    Read {
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}: {message}")]
    Parse { file: String, message: String },
    #[error("{file}:{line}: key '{key}': {message}")]
    Value {
        file: String,
        line: usize,
        key: String,
        message: String,
    },
    #[error("{file}: no drive for active joint '{joint}' (add a [{joint}] table)")]
    Missing { file: String, joint: String },
    #[error("{file}:{line}: [{joint}] is not an active joint of {urdf}")]
    Unknown {
        file: String,
        line: usize,
        joint: String,
        urdf: String,
    },
}

/// The parameters of one drive, as given (SI units). [`Drive::new`] checks them; a
/// [`Drive`] always holds checked values.
#[derive(Debug, Clone, PartialEq)]
pub struct DriveSpec {
    /// Active joint name.
    pub joint: String,
    /// Rotor inertia J_m, kg·m², motor side.
    pub rotor_inertia: f64,
    /// Reducer stiffness K, N·m/rad, link side.
    pub stiffness: f64,
    /// Reducer damping B, N·m·s/rad, link side.
    pub damping: f64,
    /// Reduction ratio I (motor turns per link turn).
    pub ratio: f64,
    /// Peak motor torque, |T_m| <= this up to the corner speed, N·m, motor side.
    pub torque_limit: f64,
    /// Nominal viscous friction on the motor shaft, N·m·s/rad.
    pub friction_viscous: f64,
    /// Nominal Coulomb friction on the motor shaft, N·m.
    pub friction_coulomb: f64,
    /// Motor torque constant k_t, N·m per A **RMS** phase current.
    pub torque_constant: f64,
    /// Winding resistance per phase (star, phase to neutral), Ω; copper loss
    /// `P_cu = 3 R (T_m / k_t)^2`.
    pub winding_resistance: f64,
    /// Inverter loss `a |i| + b i^2`: a, W/A.
    pub inverter_loss_linear: f64,
    /// Inverter loss `a |i| + b i^2`: b, W/A².
    pub inverter_loss_quadratic: f64,
    /// Largest motor speed, rad/s (motor shaft).
    pub speed_limit: f64,
    /// Speed above which the peak torque falls linearly, rad/s.
    pub corner_speed: f64,
    /// Peak torque at the speed limit, N·m (at most `torque_limit`).
    pub torque_at_speed_limit: f64,
}

/// A drive parameter out of its range; `key` is the drive file's key.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("drive of '{joint}': {key} = {value} must be a finite number {rule}")]
pub struct DriveError {
    pub joint: String,
    pub key: &'static str,
    pub value: f64,
    /// `"> 0"`, `">= 0"`, or the relation to another key.
    pub rule: &'static str,
}

/// Drive of one active joint, with checked parameters (finite; J_m, K, I, the torque
/// limits, k_t, R and the speeds positive; B, the frictions and the inverter
/// coefficients non-negative; corner speed at most the speed limit, the torque at the
/// speed limit at most the peak torque). SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct Drive {
    spec: DriveSpec,
}

impl Drive {
    /// Check `spec`: the first value out of range is the error.
    pub fn new(spec: DriveSpec) -> Result<Self, DriveError> {
        let s = &spec;
        for (key, value, allow_zero) in [
            ("rotor_inertia", s.rotor_inertia, false),
            ("reducer_stiffness", s.stiffness, false),
            ("reducer_damping", s.damping, true),
            ("reduction_ratio", s.ratio, false),
            ("motor_torque_limit", s.torque_limit, false),
            ("friction_viscous", s.friction_viscous, true),
            ("friction_coulomb", s.friction_coulomb, true),
            ("torque_constant", s.torque_constant, false),
            ("winding_resistance", s.winding_resistance, false),
            ("inverter_loss_linear", s.inverter_loss_linear, true),
            ("inverter_loss_quadratic", s.inverter_loss_quadratic, true),
            ("motor_speed_limit", s.speed_limit, false),
            ("corner_speed", s.corner_speed, false),
            ("torque_at_speed_limit", s.torque_at_speed_limit, false),
        ] {
            if !(value.is_finite() && (value > 0.0 || (allow_zero && value == 0.0))) {
                return Err(DriveError {
                    joint: s.joint.clone(),
                    key,
                    value,
                    rule: if allow_zero { ">= 0" } else { "> 0" },
                });
            }
        }
        let relation = |key, value, rule| DriveError {
            joint: s.joint.clone(),
            key,
            value,
            rule,
        };
        if s.corner_speed > s.speed_limit {
            let rule = "<= motor_speed_limit";
            return Err(relation("corner_speed", s.corner_speed, rule));
        }
        if s.torque_at_speed_limit > s.torque_limit {
            let rule = "<= motor_torque_limit";
            return Err(relation(
                "torque_at_speed_limit",
                s.torque_at_speed_limit,
                rule,
            ));
        }
        Ok(Drive { spec })
    }

    /// The parameters (to derive a changed drive through [`Drive::new`]).
    pub fn spec(&self) -> &DriveSpec {
        &self.spec
    }
    /// Active joint name.
    pub fn joint(&self) -> &str {
        &self.spec.joint
    }
    /// Rotor inertia J_m, kg·m², motor side.
    pub fn rotor_inertia(&self) -> f64 {
        self.spec.rotor_inertia
    }
    /// Reducer stiffness K, N·m/rad, link side.
    pub fn stiffness(&self) -> f64 {
        self.spec.stiffness
    }
    /// Reducer damping B, N·m·s/rad, link side.
    pub fn damping(&self) -> f64 {
        self.spec.damping
    }
    /// Reduction ratio I (motor turns per link turn).
    pub fn ratio(&self) -> f64 {
        self.spec.ratio
    }
    /// Peak motor torque (up to the corner speed), N·m, motor side.
    pub fn torque_limit(&self) -> f64 {
        self.spec.torque_limit
    }
    /// Nominal viscous friction on the motor shaft, N·m·s/rad.
    pub fn friction_viscous(&self) -> f64 {
        self.spec.friction_viscous
    }
    /// Nominal Coulomb friction on the motor shaft, N·m.
    pub fn friction_coulomb(&self) -> f64 {
        self.spec.friction_coulomb
    }
    /// Motor speed limit, rad/s, motor shaft.
    pub fn speed_limit(&self) -> f64 {
        self.spec.speed_limit
    }

    /// The torque-speed curve: the largest |T_m| at motor speed `w` (rad/s), N·m. The
    /// peak torque up to the corner speed, then falling linearly to
    /// `torque_at_speed_limit` at the speed limit, and held there beyond it (a speed
    /// above the limit is reported separately, not modelled as a torque collapse).
    pub fn available_torque(&self, w: f64) -> f64 {
        let s = &self.spec;
        let w = w.abs();
        if w <= s.corner_speed {
            return s.torque_limit;
        }
        if w >= s.speed_limit || s.speed_limit == s.corner_speed {
            return s.torque_at_speed_limit;
        }
        let f = (w - s.corner_speed) / (s.speed_limit - s.corner_speed);
        s.torque_limit + f * (s.torque_at_speed_limit - s.torque_limit)
    }

    /// Motor torque of the rigid model (link rigidly geared to the rotor), motor side:
    /// `T_m = J_m I ddtheta + tau_link / I`, N·m.
    pub fn rigid_motor_torque(&self, ddtheta: f64, tau_link: f64) -> f64 {
        self.rotor_inertia() * self.ratio() * ddtheta + tau_link / self.ratio()
    }

    /// Rotor inertia reflected to the link side, `J_m I^2`, kg·m².
    pub fn reflected_inertia(&self) -> f64 {
        self.rotor_inertia() * self.ratio() * self.ratio()
    }
}

/// The drives of all active joints, in the order of the active coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct Drives {
    drives: Vec<Drive>,
    bus: Bus,
    file: String,
}

impl std::ops::Index<usize> for Drives {
    type Output = Drive;
    fn index(&self, k: usize) -> &Drive {
        &self.drives[k]
    }
}

impl<'a> IntoIterator for &'a Drives {
    type Item = &'a Drive;
    type IntoIter = std::slice::Iter<'a, Drive>;
    fn into_iter(self) -> Self::IntoIter {
        self.drives.iter()
    }
}

impl Drives {
    /// Drives from checked drives on `bus`; `file` names where they come from.
    pub fn new(file: impl Into<String>, drives: Vec<Drive>, bus: Bus) -> Self {
        Drives {
            drives,
            bus,
            file: file.into(),
        }
    }

    /// The cell's DC bus.
    pub fn bus(&self) -> &Bus {
        &self.bus
    }

    /// The drive file (or what the drives were derived from).
    pub fn file(&self) -> &str {
        &self.file
    }

    /// The drives, in the order of the active coordinates.
    pub fn iter(&self) -> std::slice::Iter<'_, Drive> {
        self.drives.iter()
    }

    /// Drives derived from these by `f` on each one's parameters, checked again.
    pub fn map(&self, f: impl Fn(&DriveSpec) -> DriveSpec) -> Result<Drives, DriveError> {
        let drives = self
            .drives
            .iter()
            .map(|d| Drive::new(f(d.spec())))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Drives {
            drives,
            bus: self.bus.clone(),
            file: self.file.clone(),
        })
    }

    pub fn len(&self) -> usize {
        self.drives.len()
    }

    pub fn is_empty(&self) -> bool {
        self.drives.is_empty()
    }

    /// Rigid-model motor torques for link-side torques `tau` and accelerations, N·m.
    pub fn rigid_motor_torques(&self, ddtheta: &[f64], tau: &[f64]) -> Vec<f64> {
        self.drives
            .iter()
            .enumerate()
            .map(|(k, d)| d.rigid_motor_torque(ddtheta[k], tau[k]))
            .collect()
    }
}
