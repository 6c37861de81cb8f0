//! The loop-closure sidecar of a URDF (`*.loops.toml`): where each parallelogram
//! closes ([`LoopClosure`]) and the limits on joint combinations a URDF cannot express
//! ([`CombinedLimit`]), checked against a loaded [`Description`].

use super::{Description, DescriptionError};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// A pair of frames (links, usually massless fixed children) whose origins must
/// coincide for a kinematic loop to be closed: the cut joint of a parallelogram.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LoopClosure {
    /// What the loop is, in words.
    pub name: String,
    pub frame_a: String,
    pub frame_b: String,
}

/// A limit on a linear combination of joint values that a URDF cannot express
/// (e.g. a parallelogram that must not flatten): `lower <= sum coeff_i q_i <= upper`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CombinedLimit {
    pub name: String,
    pub joints: Vec<String>,
    pub coefficients: Vec<f64>,
    /// rad
    pub lower: f64,
    /// rad
    pub upper: f64,
}

/// The loop-closure sidecar of a URDF (`*.loops.toml`).
#[derive(Debug, Clone, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct LoopSidecar {
    #[serde(default)]
    pub closure: Vec<LoopClosure>,
    #[serde(default)]
    pub combined_limit: Vec<CombinedLimit>,
}

impl LoopSidecar {
    /// Read a sidecar and check that its frames and joints exist in `desc`.
    pub fn from_file(path: &Path, desc: &Description) -> Result<Self, DescriptionError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| DescriptionError::Read {
            file: file.clone(),
            source,
        })?;
        let s: LoopSidecar = toml::from_str(&text).map_err(|e| DescriptionError::Sidecar {
            file: file.clone(),
            message: e.to_string(),
        })?;
        for c in &s.closure {
            check_closure(c, desc, &file)?;
        }
        for l in &s.combined_limit {
            check_combined_limit(l, desc, &file)?;
        }
        Ok(s)
    }
}

/// The sidecar error at `file`.
fn sidecar(file: &str, message: String) -> DescriptionError {
    DescriptionError::Sidecar {
        file: file.to_string(),
        message,
    }
}

// closure => an error when a frame is not a link of `desc`
fn check_closure(c: &LoopClosure, desc: &Description, file: &str) -> Result<(), DescriptionError> {
    for fr in [&c.frame_a, &c.frame_b] {
        if desc.link_index(fr).is_err() {
            return Err(sidecar(
                file,
                format!(
                    "closure '{}': frame '{fr}' is not a link of {}",
                    c.name, desc.file
                ),
            ));
        }
    }
    Ok(())
}

// combined limit => an error when the lengths differ or a joint is not in `desc`
fn check_combined_limit(
    l: &CombinedLimit,
    desc: &Description,
    file: &str,
) -> Result<(), DescriptionError> {
    if l.joints.len() != l.coefficients.len() {
        return Err(sidecar(
            file,
            format!(
                "combined_limit '{}': {} joints but {} coefficients",
                l.name,
                l.joints.len(),
                l.coefficients.len()
            ),
        ));
    }
    for jn in &l.joints {
        if desc.joint_index(jn).is_err() {
            return Err(sidecar(
                file,
                format!(
                    "combined_limit '{}': joint '{jn}' is not a joint of {}",
                    l.name, desc.file
                ),
            ));
        }
    }
    Ok(())
}

/// Path of the conventional sidecar next to a URDF: `x.urdf` -> `x.loops.toml`.
pub fn default_sidecar_path(urdf: &Path) -> PathBuf {
    urdf.with_extension("loops.toml")
}
