//! Drive parameters of the active joints (the `*.drives.toml` file): motor rotor inertia
//! `J_m`, reducer stiffness `K` and damping `B`, reduction ratio `I`, motor torque limit,
//! and simulation-only motor friction. These are the parameters of the paper's
//! flexible-joint model, equation (7).
//!
//! Sides: `J_m`, the torque limit and the friction act on the **motor** shaft; `K` and
//! `B` are **link side** (torque at the reducer output per link-side deflection
//! `D = theta_m / I - theta_l`, equation (8)). `I` is motor turns per link turn.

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

/// Drive of one active joint. SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct Drive {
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

impl Drive {
    /// Motor torque of the rigid model (link rigidly geared to the rotor), motor side:
    /// `T_m = J_m I ddtheta + tau_link / I`, N·m.
    pub fn rigid_motor_torque(&self, ddtheta: f64, tau_link: f64) -> f64 {
        self.rotor_inertia * self.ratio * ddtheta + tau_link / self.ratio
    }

    /// Rotor inertia reflected to the link side, `J_m I^2`, kg·m².
    pub fn reflected_inertia(&self) -> f64 {
        self.rotor_inertia * self.ratio * self.ratio
    }
}

/// The drives of all active joints, in the order of the active coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct Drives {
    pub drives: Vec<Drive>,
    pub file: String,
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
            let check =
                |v: &Spanned<f64>, key: &str, allow_zero: bool| -> Result<f64, DrivesError> {
                    let x = *v.get_ref();
                    let ok = x.is_finite() && (x > 0.0 || (allow_zero && x == 0.0));
                    if ok {
                        Ok(x)
                    } else {
                        Err(DrivesError::Value {
                            file: file.to_string(),
                            line: line_of(text, v.span().start),
                            key: format!("{name}.{key}"),
                            message: format!(
                                "{x} must be a finite number {}",
                                if allow_zero { ">= 0" } else { "> 0" }
                            ),
                        })
                    }
                };
            let opt = |v: &Option<Spanned<f64>>, key: &str| -> Result<f64, DrivesError> {
                match v {
                    Some(v) => check(v, key, true),
                    None => Ok(0.0),
                }
            };
            drives.push(Drive {
                joint: name.to_string(),
                rotor_inertia: check(&r.rotor_inertia, "rotor_inertia", false)?,
                stiffness: check(&r.reducer_stiffness, "reducer_stiffness", false)?,
                damping: check(&r.reducer_damping, "reducer_damping", true)?,
                ratio: check(&r.reduction_ratio, "reduction_ratio", false)?,
                torque_limit: check(&r.motor_torque_limit, "motor_torque_limit", false)?,
                friction_viscous: opt(&r.friction_viscous, "friction_viscous")?,
                friction_coulomb: opt(&r.friction_coulomb, "friction_coulomb")?,
            });
        }
        Ok(Drives {
            drives,
            file: file.to_string(),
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
