//! Drive parameters of the active joints (the `*.drives.toml` file): motor rotor inertia
//! `J_m`, reducer stiffness `K` and damping `B`, reduction ratio `I`, motor torque limit,
//! and simulation-only motor friction. These are the parameters of the paper's
//! flexible-joint model, eq. (7).
//!
//! Sides: `J_m`, the torque limit and the friction act on the **motor** shaft; `K` and
//! `B` are **link side** (torque at the reducer output per link-side deflection
//! `D = theta_m / I - theta_l`, eq. (8)). `I` is motor turns per link turn.
//!
//! Every value is checked once, where a [`Drive`] is made ([`Drive::new`], which the
//! file reader and every derived drive go through); a `Drive` has private fields, so
//! whoever holds one holds checked values.

use crate::description::Description;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;
use thiserror::Error;
use toml::Spanned;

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

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDrive {
    rotor_inertia: Spanned<f64>,
    reducer_stiffness: Spanned<f64>,
    reducer_damping: Spanned<f64>,
    reduction_ratio: Spanned<f64>,
    motor_torque_limit: Spanned<f64>,
    #[serde(default)]
    friction_viscous: Option<Spanned<f64>>,
    #[serde(default)]
    friction_coulomb: Option<Spanned<f64>>,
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
    /// |T_m| <= this, N·m, motor side.
    pub torque_limit: f64,
    /// Viscous friction on the motor shaft, N·m·s/rad (simulation only).
    pub friction_viscous: f64,
    /// Coulomb friction on the motor shaft, N·m (simulation only).
    pub friction_coulomb: f64,
}

/// A drive parameter out of its range; `key` is the drive file's key.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("drive of '{joint}': {key} = {value} must be a finite number {rule}")]
pub struct DriveError {
    pub joint: String,
    pub key: &'static str,
    pub value: f64,
    /// `"> 0"` or `">= 0"`.
    pub rule: &'static str,
}

/// Drive of one active joint, with checked parameters (finite; J_m, K, I and the torque
/// limit positive; B and the frictions non-negative). SI units.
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
    /// |T_m| <= this, N·m, motor side.
    pub fn torque_limit(&self) -> f64 {
        self.spec.torque_limit
    }
    /// Viscous friction on the motor shaft, N·m·s/rad (simulation only).
    pub fn friction_viscous(&self) -> f64 {
        self.spec.friction_viscous
    }
    /// Coulomb friction on the motor shaft, N·m (simulation only).
    pub fn friction_coulomb(&self) -> f64 {
        self.spec.friction_coulomb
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

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

impl Drives {
    /// Read a drive file and match it to the active joints of `desc`.
    pub fn from_file(path: &Path, desc: &Description) -> Result<Self, DrivesError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| DrivesError::Read {
            file: file.clone(),
            source,
        })?;
        Self::from_str(&text, &file, desc)
    }

    /// Parse drive TOML text (`file` names it in errors).
    pub fn from_str(text: &str, file: &str, desc: &Description) -> Result<Self, DrivesError> {
        let raw: BTreeMap<Spanned<String>, RawDrive> =
            toml::from_str(text).map_err(|e| DrivesError::Parse {
                file: file.to_string(),
                message: e.to_string(),
            })?;
        let names = desc.active_names();
        for k in raw.keys() {
            if !names.contains(&k.get_ref().as_str()) {
                return Err(DrivesError::Unknown {
                    file: file.to_string(),
                    line: line_of(text, k.span().start),
                    joint: k.get_ref().clone(),
                    urdf: desc.file.clone(),
                });
            }
        }
        let mut drives = Vec::new();
        for name in names {
            let (_, r) = raw
                .iter()
                .find(|(k, _)| k.get_ref() == name)
                .ok_or_else(|| DrivesError::Missing {
                    file: file.to_string(),
                    joint: name.to_string(),
                })?;
            let spanned = [
                ("rotor_inertia", Some(&r.rotor_inertia)),
                ("reducer_stiffness", Some(&r.reducer_stiffness)),
                ("reducer_damping", Some(&r.reducer_damping)),
                ("reduction_ratio", Some(&r.reduction_ratio)),
                ("motor_torque_limit", Some(&r.motor_torque_limit)),
                ("friction_viscous", r.friction_viscous.as_ref()),
                ("friction_coulomb", r.friction_coulomb.as_ref()),
            ];
            let value = |v: &Option<Spanned<f64>>| v.as_ref().map(|v| *v.get_ref()).unwrap_or(0.0);
            let spec = DriveSpec {
                joint: name.to_string(),
                rotor_inertia: *r.rotor_inertia.get_ref(),
                stiffness: *r.reducer_stiffness.get_ref(),
                damping: *r.reducer_damping.get_ref(),
                ratio: *r.reduction_ratio.get_ref(),
                torque_limit: *r.motor_torque_limit.get_ref(),
                friction_viscous: value(&r.friction_viscous),
                friction_coulomb: value(&r.friction_coulomb),
            };
            let drive = Drive::new(spec).map_err(|e| {
                let at = spanned
                    .iter()
                    .find(|(k, _)| *k == e.key)
                    .and_then(|(_, v)| *v)
                    .map(|v| v.span().start)
                    .unwrap_or(0);
                DrivesError::Value {
                    file: file.to_string(),
                    line: line_of(text, at),
                    key: format!("{name}.{}", e.key),
                    message: format!("{} must be a finite number {}", e.value, e.rule),
                }
            })?;
            drives.push(drive);
        }
        Ok(Drives {
            drives,
            file: file.to_string(),
        })
    }

    /// Drives from checked drives; `file` names where they come from.
    pub fn new(file: impl Into<String>, drives: Vec<Drive>) -> Self {
        Drives {
            drives,
            file: file.into(),
        }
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
