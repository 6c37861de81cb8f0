//! The allowed-collision matrix: robot link pairs that are not checked against each
//! other, computed by sampling the joint space as MoveIt's setup assistant does, and
//! stored next to the URDF (`robots/palletizer.acm.toml`).
//!
//! A pair is allowed when it is
//! - `adjacent`: parent and child, skipping links without collision shapes;
//! - `always`: in contact (parry `intersection_test`) in at least [`ALWAYS_FRACTION`] of
//!   the samples (MoveIt's "always in collision");
//! - `never`: never closer than [`NEVER_MARGIN`] in any sample (MoveIt's "never in
//!   collision", made conservative by the margin: a pair that comes near in some
//!   sample stays checked).
//!
//! Samples are uniform within the active joints' URDF limits, rejected when they break
//! a combined limit (the parallelogram's theta3 - theta2), with the payload carried.

use super::CellError;
use super::robot::RobotShapes;
use crate::description::{CombinedLimit, Description};
use crate::rng::SplitMix64;
use parry3d_f64::query::{self, ClosestPoints};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// Fraction of samples in contact above which a pair counts as always in contact.
pub const ALWAYS_FRACTION: f64 = 0.95;
/// A pair closer than this (m) in any sample is not "never in contact".
pub const NEVER_MARGIN: f64 = 0.02;

/// Samples and seed of the shipped `robots/palletizer.acm.toml` (MoveIt's default
/// sample count).
pub const SHIPPED_SAMPLES: usize = 10_000;
pub const SHIPPED_SEED: u64 = 11;

/// The matrix text for the URDF at `urdf` (with its loop sidecar next to it), the
/// payload link `payload` carried: what `identify --acm` writes next to the URDF.
pub fn generate(
    urdf: &Path,
    payload: &str,
    samples: usize,
    seed: u64,
) -> Result<String, CellError> {
    let desc = Description::from_file(urdf).map_err(CellError::Description)?;
    let sidecar = crate::description::default_sidecar_path(urdf);
    let loops = crate::description::LoopSidecar::from_file(&sidecar, &desc)
        .map_err(CellError::Description)?;
    let robot = RobotShapes::new(&desc, Some(payload))?;
    let acm = AllowedCollisions::compute(&robot, &loops.combined_limit, samples, seed)?;
    let name = urdf
        .file_name()
        .map_or(String::new(), |n| n.to_string_lossy().into_owned());
    Ok(acm.to_toml(&name))
}

/// Path of the matrix next to a URDF: `x.urdf` -> `x.acm.toml`.
pub fn default_acm_path(urdf: &Path) -> std::path::PathBuf {
    urdf.with_extension("acm.toml")
}

/// Why a pair is allowed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AcmReason {
    Adjacent,
    Always,
    Never,
}

impl AcmReason {
    fn as_str(self) -> &'static str {
        match self {
            AcmReason::Adjacent => "adjacent",
            AcmReason::Always => "always",
            AcmReason::Never => "never",
        }
    }
}

/// The allowed pairs, by link names (first name < second name).
#[derive(Debug, Clone, PartialEq)]
pub struct AllowedCollisions {
    pub pairs: BTreeMap<(String, String), AcmReason>,
    /// Samples and seed it was computed with.
    pub samples: usize,
    pub seed: u64,
}

/// A combined limit on the active coordinates: `lower <= w . theta <= upper`.
type ActiveLimit = (Vec<f64>, f64, f64);

fn key(a: &str, b: &str) -> (String, String) {
    if a <= b {
        (a.to_string(), b.to_string())
    } else {
        (b.to_string(), a.to_string())
    }
}

impl AllowedCollisions {
    /// Whether the pair of links named `a` and `b` is allowed to touch.
    pub fn allows(&self, a: &str, b: &str) -> bool {
        self.pairs.contains_key(&key(a, b))
    }

    /// Compute the matrix from `samples` configurations drawn with `seed`.
    pub fn compute(
        robot: &RobotShapes,
        combined: &[CombinedLimit],
        samples: usize,
        seed: u64,
    ) -> Result<Self, CellError> {
        let limits = active_limits(&robot.desc, combined)?;
        let mut pairs = BTreeMap::new();
        let n = robot.links.len();
        let adjacent = adjacent_pairs(robot);
        for &(a, b) in &adjacent {
            let (na, nb) = (&robot.links[a].name, &robot.links[b].name);
            pairs.insert(key(na, nb), AcmReason::Adjacent);
        }
        let mut counts = vec![vec![0usize; n]; n];
        let mut near = vec![vec![0usize; n]; n];
        let mut rng = SplitMix64::new(seed);
        let mut drawn = 0;
        while drawn < samples {
            let theta = draw(&robot.desc, &mut rng);
            let feasible = limits.iter().all(|(w, lo, hi)| {
                let v: f64 = w.iter().zip(&theta).map(|(w, t)| w * t).sum();
                (*lo..=*hi).contains(&v)
            });
            if !feasible {
                continue;
            }
            drawn += 1;
            let poses = robot.link_poses(&theta);
            for a in 0..n {
                for b in a + 1..n {
                    let (touch, close) = contact(robot, &poses, a, b);
                    counts[a][b] += usize::from(touch);
                    near[a][b] += usize::from(close);
                }
            }
        }
        for a in 0..n {
            for b in a + 1..n {
                let (na, nb) = (&robot.links[a].name, &robot.links[b].name);
                if pairs.contains_key(&key(na, nb)) {
                    continue;
                }
                let c = counts[a][b];
                if near[a][b] == 0 {
                    pairs.insert(key(na, nb), AcmReason::Never);
                } else if c as f64 >= ALWAYS_FRACTION * samples as f64 {
                    pairs.insert(key(na, nb), AcmReason::Always);
                }
            }
        }
        Ok(AllowedCollisions {
            pairs,
            samples,
            seed,
        })
    }

    /// The TOML text of the matrix (`palletizer.acm.toml`).
    pub fn to_toml(&self, urdf: &str) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "# Allowed-collision matrix of {urdf}, generated by\n\
             # `cargo run --release --bin identify -- --acm` (src/cell/acm.rs). Do not edit by hand.\n\
             # Pairs of links that are not checked against each other: adjacent (parent and\n\
             # child), always in contact (in at least {:.0} % of the samples) or never in contact\n\
             # (never closer than {} m), over {} configurations uniform within the joint limits and\n\
             # the combined limit, payload carried (MoveIt setup-assistant style).\n",
            100.0 * ALWAYS_FRACTION,
            NEVER_MARGIN,
            self.samples
        );
        let _ = writeln!(s, "samples = {}\nseed = {}\n", self.samples, self.seed);
        for ((a, b), r) in &self.pairs {
            let _ = writeln!(
                s,
                "[[allowed]]\nlinks = [\"{a}\", \"{b}\"]\nreason = \"{}\"\n",
                r.as_str()
            );
        }
        s
    }

    /// Read a matrix and check its links against `desc`.
    pub fn from_file(path: &Path, desc: &Description) -> Result<Self, CellError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| CellError::Read {
            file: file.clone(),
            message: e.to_string(),
        })?;
        Self::from_toml_str(&text, &file, desc)
    }

    /// Parse matrix text; `file` names it in errors.
    pub fn from_toml_str(text: &str, file: &str, desc: &Description) -> Result<Self, CellError> {
        let raw: RawAcm = toml::from_str(text).map_err(|e| CellError::Parse {
            file: file.to_string(),
            message: e.to_string(),
        })?;
        let mut pairs = BTreeMap::new();
        for (k, p) in raw.allowed.iter().enumerate() {
            for (m, l) in p.links.iter().enumerate() {
                if desc.link_index(l).is_err() {
                    return Err(CellError::AcmUnknownLink {
                        file: file.to_string(),
                        key: format!("allowed[{k}].links[{m}]"),
                        link: l.clone(),
                        urdf: desc.file.clone(),
                    });
                }
            }
            let pk = key(&p.links[0], &p.links[1]);
            if pairs.insert(pk, p.reason).is_some() {
                return Err(CellError::AcmDuplicate {
                    file: file.to_string(),
                    key: format!("allowed[{k}]"),
                    pair: format!("{} / {}", p.links[0], p.links[1]),
                });
            }
        }
        Ok(AllowedCollisions {
            pairs,
            samples: raw.samples,
            seed: raw.seed,
        })
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAcm {
    samples: usize,
    seed: u64,
    #[serde(default)]
    allowed: Vec<RawPair>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPair {
    links: [String; 2],
    reason: AcmReason,
}

// robot links => (parent, child) index pairs, through links without shapes
fn adjacent_pairs(robot: &RobotShapes) -> Vec<(usize, usize)> {
    let desc = &robot.desc;
    let mut out = Vec::new();
    for (i, l) in robot.links.iter().enumerate() {
        let mut link = l.link;
        while let Some(k) = desc.links[link].parent_joint {
            link = desc.joints[k].parent;
            if let Some(p) = robot.links.iter().position(|r| r.link == link) {
                out.push((p.min(i), p.max(i)));
                break;
            }
        }
    }
    out
}

// links a and b => (intersecting, closer than NEVER_MARGIN)
fn contact(
    robot: &RobotShapes,
    poses: &[parry3d_f64::math::Pose],
    a: usize,
    b: usize,
) -> (bool, bool) {
    let (la, lb) = (&robot.links[a], &robot.links[b]);
    let mut out = (false, false);
    for sa in &la.shapes {
        for sb in &lb.shapes {
            let pa = poses[a] * sa.pose;
            let pb = poses[b] * sb.pose;
            let (s1, s2) = (sa.shape.as_ref(), sb.shape.as_ref());
            match query::closest_points(&pa, s1, &pb, s2, NEVER_MARGIN) {
                Ok(ClosestPoints::Intersecting) => return (true, true),
                Ok(ClosestPoints::WithinMargin(..)) => out.1 = true,
                _ => {}
            }
        }
    }
    out
}

// one configuration uniform within the active joints' limits (+-pi where unlimited)
fn draw(desc: &Description, rng: &mut SplitMix64) -> Vec<f64> {
    desc.active
        .iter()
        .map(|&k| {
            let j = &desc.joints[k];
            let lo = if j.lower.is_finite() {
                j.lower
            } else {
                -std::f64::consts::PI
            };
            let hi = if j.upper.is_finite() {
                j.upper
            } else {
                std::f64::consts::PI
            };
            rng.range(lo, hi)
        })
        .collect()
}

// combined limits on joints => on the active coordinates
fn active_limits(
    desc: &Description,
    combined: &[CombinedLimit],
) -> Result<Vec<ActiveLimit>, CellError> {
    let mut out = Vec::new();
    for cl in combined {
        let mut w = vec![0.0; desc.n_active()];
        let mut off = 0.0;
        for (jn, coef) in cl.joints.iter().zip(&cl.coefficients) {
            let k = desc.joint_index(jn).map_err(CellError::Description)?;
            if let Some(d) = desc.joints[k].dof {
                w[d.active] += coef * d.coeff;
                off += coef * d.offset;
            }
        }
        out.push((w, cl.lower - off, cl.upper - off));
    }
    Ok(out)
}
