//! Loading a [`Description`] from URDF: read, parse with `urdf-rs`, then validate in
//! stages — links, joints, tree order, mimic elements, active coordinates, mimic
//! chains. The first failed check is returned as a [`DescriptionError`]; the checks run
//! in a fixed order, so a malformed file always gives the same error.

use super::{Description, DescriptionError, Dof, Geometry, Inertial, Joint, JointKind, Link};
use super::{MAX_LENGTH, Mimic, Shape};
use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use std::collections::{HashMap, VecDeque};
use std::path::Path;

/// Name -> index in the URDF's own order.
type Names<'a> = HashMap<&'a str, usize>;

impl Description {
    /// Read and validate a URDF file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, DescriptionError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| DescriptionError::Read {
            file: file.clone(),
            source,
        })?;
        Self::from_urdf_str(&text, &file)
    }

    /// Parse and validate URDF text; `file` names it in error messages.
    pub fn from_urdf_str(xml: &str, file: &str) -> Result<Self, DescriptionError> {
        let robot = urdf_rs::read_from_string(xml).map_err(|e| DescriptionError::Parse {
            file: file.to_string(),
            message: e.to_string(),
        })?;
        Self::from_urdf(&robot, file).map_err(|e| e.located(xml))
    }

    /// Validate an already parsed `urdf_rs::Robot`.
    pub fn from_urdf(robot: &urdf_rs::Robot, file: &str) -> Result<Self, DescriptionError> {
        if robot.links.is_empty() {
            return Err(DescriptionError::Empty {
                file: file.to_string(),
            });
        }
        let (mut links, link_names) = convert_links(robot, file)?;
        let (raw, joint_names) = convert_joints(robot, &link_names, file)?;
        let parent_of = parent_joints(&links, &raw, file)?;
        let root = find_root(&links, &parent_of, file)?;
        let order = breadth_first_order(&links, &raw, root, file)?;
        let (mut joints, new_index) = sort_joints(&raw, &order, &mut links);
        attach_mimics(robot, &joint_names, &new_index, &mut joints, file)?;
        let active = assign_active(&new_index, &mut joints);
        resolve_mimic_chains(&mut joints, file)?;
        Ok(Description {
            name: robot.name.clone(),
            file: file.to_string(),
            links,
            joints,
            root,
            active,
        })
    }
}

// ---------------------------------------------------------------- links

// URDF links => links (no parent joint yet), name -> link index
fn convert_links<'a>(
    robot: &'a urdf_rs::Robot,
    file: &str,
) -> Result<(Vec<Link>, Names<'a>), DescriptionError> {
    let mut names = Names::new();
    let mut links = Vec::with_capacity(robot.links.len());
    for l in &robot.links {
        if names.insert(l.name.as_str(), links.len()).is_some() {
            return Err(DescriptionError::DuplicateLink {
                file: file.to_string(),
                link: l.name.clone(),
            });
        }
        links.push(convert_link(l, file)?);
    }
    Ok((links, names))
}

// one URDF link => link with a validated inertial, visuals and collisions
fn convert_link(l: &urdf_rs::Link, file: &str) -> Result<Link, DescriptionError> {
    let inertial = convert_inertial(&l.inertial);
    if let Some(ine) = &inertial {
        ine.check()
            .map_err(|reason| DescriptionError::InvalidInertial {
                file: file.to_string(),
                link: l.name.clone(),
                reason,
            })?;
    }
    let material_color =
        |m: &Option<urdf_rs::Material>| m.as_ref().and_then(|m| m.color.as_ref()).map(|c| c.rgba.0);
    let shape = |origin: &urdf_rs::Pose, geometry: &urdf_rs::Geometry, rgba, element: String| {
        let geometry = convert_geometry(geometry);
        let far = origin.xyz.0.iter().chain(origin.rpy.0.iter());
        let far = far.copied().find(|x| !(x.abs() <= MAX_LENGTH));
        far.map_or(check_geometry(&geometry), |x| Err(("origin coordinate", x)))
            .map_err(|(what, value)| DescriptionError::BadGeometry {
                file: file.to_string(),
                link: l.name.clone(),
                element,
                what,
                value,
            })?;
        Ok(Shape {
            origin: pose_to_iso(origin),
            geometry,
            rgba,
        })
    };
    let visuals = (l.visual.iter().enumerate())
        .map(|(k, v)| {
            let rgba = material_color(&v.material);
            shape(&v.origin, &v.geometry, rgba, format!("<visual> {k}"))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let collisions = (l.collision.iter().enumerate())
        .map(|(k, c)| shape(&c.origin, &c.geometry, None, format!("<collision> {k}")))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Link {
        name: l.name.clone(),
        inertial,
        visuals,
        collisions,
        parent_joint: None,
    })
}

// a primitive's sizes must be positive, finite and at most MAX_LENGTH: Err((attribute,
// value)) otherwise
fn check_geometry(g: &Geometry) -> Result<(), (&'static str, f64)> {
    let sizes: Vec<(&'static str, f64)> = match g {
        Geometry::Box { size } => size.iter().map(|&s| ("box size", s)).collect(),
        Geometry::Cylinder { radius, length } => {
            vec![("cylinder radius", *radius), ("cylinder length", *length)]
        }
        Geometry::Sphere { radius } => vec![("sphere radius", *radius)],
        Geometry::Capsule { radius, length } => {
            vec![("capsule radius", *radius), ("capsule length", *length)]
        }
        Geometry::Mesh { .. } => Vec::new(),
    };
    match sizes
        .into_iter()
        .find(|(_, s)| !(s.is_finite() && *s > 0.0 && *s <= MAX_LENGTH))
    {
        Some(bad) => Err(bad),
        None => Ok(()),
    }
}

// ---------------------------------------------------------------- joints

// URDF joints => joints in URDF order (no mimic, no dof yet), name -> URDF joint index
fn convert_joints<'a>(
    robot: &'a urdf_rs::Robot,
    link_names: &Names,
    file: &str,
) -> Result<(Vec<Joint>, Names<'a>), DescriptionError> {
    let mut names = Names::new();
    let mut raw = Vec::with_capacity(robot.joints.len());
    for (k, j) in robot.joints.iter().enumerate() {
        if names.insert(j.name.as_str(), k).is_some() {
            return Err(DescriptionError::DuplicateJoint {
                file: file.to_string(),
                joint: j.name.clone(),
            });
        }
        raw.push(convert_joint(j, link_names, file)?);
    }
    Ok((raw, names))
}

// one URDF joint => joint; checks type, parent and child links, origin, axis, limits
fn convert_joint(
    j: &urdf_rs::Joint,
    link_names: &Names,
    file: &str,
) -> Result<Joint, DescriptionError> {
    let kind = joint_kind(j, file)?;
    let lookup = |name: &str, role: &'static str| {
        link_names
            .get(name)
            .copied()
            .ok_or_else(|| DescriptionError::UnknownLink {
                file: file.to_string(),
                joint: j.name.clone(),
                role,
                link: name.to_string(),
            })
    };
    let parent = lookup(&j.parent.link, "parent")?;
    let child = lookup(&j.child.link, "child")?;
    let origin_ok = j
        .origin
        .xyz
        .0
        .iter()
        .chain(j.origin.rpy.0.iter())
        .all(|x| x.is_finite());
    if !origin_ok {
        return Err(DescriptionError::NotFinite {
            file: file.to_string(),
            joint: j.name.clone(),
            what: "the origin",
        });
    }
    if let Some(&x) = j.origin.xyz.0.iter().find(|x| x.abs() > MAX_LENGTH) {
        return Err(DescriptionError::OutOfRange {
            file: file.to_string(),
            joint: j.name.clone(),
            what: "origin coordinate (m)",
            value: x,
            limit: MAX_LENGTH,
        });
    }
    let axis = joint_axis(j, kind, file)?;
    let (lower, upper) = joint_limits(j, kind, file)?;
    Ok(Joint {
        name: j.name.clone(),
        kind,
        parent,
        child,
        origin: pose_to_iso(&j.origin),
        axis,
        lower,
        upper,
        effort: j.limit.effort,
        velocity: j.limit.velocity,
        mimic: None,
        dof: None,
    })
}

// URDF joint type => supported kind
fn joint_kind(j: &urdf_rs::Joint, file: &str) -> Result<JointKind, DescriptionError> {
    match j.joint_type {
        urdf_rs::JointType::Revolute => Ok(JointKind::Revolute),
        urdf_rs::JointType::Continuous => Ok(JointKind::Continuous),
        urdf_rs::JointType::Prismatic => Ok(JointKind::Prismatic),
        urdf_rs::JointType::Fixed => Ok(JointKind::Fixed),
        ref other => Err(DescriptionError::UnsupportedJoint {
            file: file.to_string(),
            joint: j.name.clone(),
            kind: format!("{other:?}").to_lowercase(),
        }),
    }
}

// URDF axis => unit axis (x for a fixed joint whose axis is zero or not finite)
fn joint_axis(
    j: &urdf_rs::Joint,
    kind: JointKind,
    file: &str,
) -> Result<Vector3<f64>, DescriptionError> {
    let axis_raw = Vector3::from(j.axis.xyz.0);
    let norm = axis_raw.norm();
    if kind.is_movable() && (!norm.is_finite() || norm < 1e-12) {
        return Err(DescriptionError::BadAxis {
            file: file.to_string(),
            joint: j.name.clone(),
        });
    }
    Ok(if norm > 0.0 && norm.is_finite() {
        axis_raw / norm
    } else {
        Vector3::x()
    })
}

// URDF limit => (lower, upper); infinite for continuous and fixed joints
fn joint_limits(
    j: &urdf_rs::Joint,
    kind: JointKind,
    file: &str,
) -> Result<(f64, f64), DescriptionError> {
    let (lower, upper) = match kind {
        JointKind::Revolute | JointKind::Prismatic => (j.limit.lower, j.limit.upper),
        _ => (f64::NEG_INFINITY, f64::INFINITY),
    };
    if lower.is_nan() || upper.is_nan() {
        return Err(DescriptionError::NotFinite {
            file: file.to_string(),
            joint: j.name.clone(),
            what: "a limit",
        });
    }
    if lower > upper {
        return Err(DescriptionError::BadLimits {
            file: file.to_string(),
            joint: j.name.clone(),
            lower,
            upper,
        });
    }
    Ok((lower, upper))
}

// ---------------------------------------------------------------- tree order

// joints => parent joint (URDF index) of each link; a link may have only one
fn parent_joints(
    links: &[Link],
    raw: &[Joint],
    file: &str,
) -> Result<Vec<Option<usize>>, DescriptionError> {
    let mut parent_of: Vec<Option<usize>> = vec![None; links.len()];
    for (k, j) in raw.iter().enumerate() {
        if let Some(prev) = parent_of[j.child] {
            return Err(DescriptionError::TwoParents {
                file: file.to_string(),
                link: links[j.child].name.clone(),
                first: raw[prev].name.clone(),
                second: j.name.clone(),
            });
        }
        parent_of[j.child] = Some(k);
    }
    Ok(parent_of)
}

// parent joint of each link => the one root link (none at all: every link is on a cycle)
fn find_root(
    links: &[Link],
    parent_of: &[Option<usize>],
    file: &str,
) -> Result<usize, DescriptionError> {
    let roots: Vec<usize> = (0..links.len())
        .filter(|&l| parent_of[l].is_none())
        .collect();
    match roots[..] {
        [root] => Ok(root),
        [] => Err(DescriptionError::Cycle {
            file: file.to_string(),
            link: links[0].name.clone(),
        }),
        _ => Err(DescriptionError::Roots {
            file: file.to_string(),
            roots: roots.iter().map(|&l| links[l].name.clone()).collect(),
        }),
    }
}

// joints, root => URDF joint indices in breadth-first order from the root. Links not
// reached lie on a cycle (every link has one parent and only one link has none).
fn breadth_first_order(
    links: &[Link],
    raw: &[Joint],
    root: usize,
    file: &str,
) -> Result<Vec<usize>, DescriptionError> {
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); links.len()];
    for (k, j) in raw.iter().enumerate() {
        children[j.parent].push(k);
    }
    let mut order = Vec::with_capacity(raw.len());
    let mut queue = VecDeque::from([root]);
    let mut seen = vec![false; links.len()];
    seen[root] = true;
    while let Some(l) = queue.pop_front() {
        for &k in &children[l] {
            order.push(k);
            let c = raw[k].child;
            if !seen[c] {
                seen[c] = true;
                queue.push_back(c);
            }
        }
    }
    if let Some(l) = (0..links.len()).find(|&l| !seen[l]) {
        return Err(DescriptionError::Cycle {
            file: file.to_string(),
            link: links[l].name.clone(),
        });
    }
    Ok(order)
}

// joints in URDF order, order => joints in tree order, URDF index -> tree index; sets
// each link's parent joint
fn sort_joints(raw: &[Joint], order: &[usize], links: &mut [Link]) -> (Vec<Joint>, Vec<usize>) {
    let mut new_index = vec![0usize; raw.len()];
    for (new, &old) in order.iter().enumerate() {
        new_index[old] = new;
    }
    let joints: Vec<Joint> = order.iter().map(|&k| raw[k].clone()).collect();
    for (k, j) in joints.iter().enumerate() {
        links[j.child].parent_joint = Some(k);
    }
    (joints, new_index)
}

// ---------------------------------------------------------------- coordinates

// URDF <mimic> elements (in URDF joint order) => `mimic` of the sorted joints
fn attach_mimics(
    robot: &urdf_rs::Robot,
    joint_names: &Names,
    new_index: &[usize],
    joints: &mut [Joint],
    file: &str,
) -> Result<(), DescriptionError> {
    for (old, uj) in robot.joints.iter().enumerate() {
        let Some(m) = &uj.mimic else { continue };
        let k = new_index[old];
        joints[k].mimic = Some(convert_mimic(
            uj,
            m,
            k,
            joint_names,
            new_index,
            joints,
            file,
        )?);
    }
    Ok(())
}

// one <mimic> of sorted joint k => mimic; checks the follower, the leader, the numbers
fn convert_mimic(
    uj: &urdf_rs::Joint,
    m: &urdf_rs::Mimic,
    k: usize,
    joint_names: &Names,
    new_index: &[usize],
    joints: &[Joint],
    file: &str,
) -> Result<Mimic, DescriptionError> {
    if joints[k].kind == JointKind::Fixed {
        return Err(DescriptionError::FixedMimic {
            file: file.to_string(),
            joint: uj.name.clone(),
        });
    }
    let leader_old =
        *joint_names
            .get(m.joint.as_str())
            .ok_or_else(|| DescriptionError::MimicLeaderMissing {
                file: file.to_string(),
                joint: uj.name.clone(),
                leader: m.joint.clone(),
            })?;
    let leader = new_index[leader_old];
    if joints[leader].kind == JointKind::Fixed {
        return Err(DescriptionError::MimicOfFixed {
            file: file.to_string(),
            joint: uj.name.clone(),
            leader: m.joint.clone(),
        });
    }
    let multiplier = m.multiplier.unwrap_or(1.0);
    let offset = m.offset.unwrap_or(0.0);
    if !multiplier.is_finite() || !offset.is_finite() {
        return Err(DescriptionError::NotFinite {
            file: file.to_string(),
            joint: uj.name.clone(),
            what: "the mimic multiplier or offset",
        });
    }
    Ok(Mimic {
        leader,
        multiplier,
        offset,
    })
}

// sorted joints with mimics => active joints (movable, not mimic; in URDF order), each
// given its own coordinate
fn assign_active(new_index: &[usize], joints: &mut [Joint]) -> Vec<usize> {
    let active: Vec<usize> = new_index
        .iter()
        .copied()
        .filter(|&k| joints[k].kind.is_movable() && joints[k].mimic.is_none())
        .collect();
    for (a, &k) in active.iter().enumerate() {
        joints[k].dof = Some(Dof {
            active: a,
            coeff: 1.0,
            offset: 0.0,
        });
    }
    active
}

// joints with active dofs => every mimic joint's dof, through its chain of leaders
fn resolve_mimic_chains(joints: &mut [Joint], file: &str) -> Result<(), DescriptionError> {
    for k in 0..joints.len() {
        if joints[k].mimic.is_some() {
            let dof = resolve(joints, k, 0, file)?;
            joints[k].dof = Some(dof);
        }
    }
    Ok(())
}

// ---------------------------------------------------------------- helpers

/// Dof of joint `k`, following its mimic leaders; a chain longer than the number of
/// joints is circular.
fn resolve(joints: &[Joint], k: usize, depth: usize, file: &str) -> Result<Dof, DescriptionError> {
    if depth > joints.len() {
        return Err(DescriptionError::MimicCycle {
            file: file.to_string(),
            joint: joints[k].name.clone(),
        });
    }
    match joints[k].mimic {
        None => Ok(joints[k].dof.expect("active joint has a dof")),
        Some(m) => {
            let d = resolve(joints, m.leader, depth + 1, file)?;
            Ok(Dof {
                active: d.active,
                coeff: m.multiplier * d.coeff,
                offset: m.multiplier * d.offset + m.offset,
            })
        }
    }
}

fn pose_to_iso(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = p.xyz.0;
    let [r, pi, yaw] = p.rpy.0;
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, pi, yaw),
    )
}

fn convert_geometry(g: &urdf_rs::Geometry) -> Geometry {
    match g {
        urdf_rs::Geometry::Box { size } => Geometry::Box { size: size.0 },
        urdf_rs::Geometry::Cylinder { radius, length } => Geometry::Cylinder {
            radius: *radius,
            length: *length,
        },
        urdf_rs::Geometry::Sphere { radius } => Geometry::Sphere { radius: *radius },
        urdf_rs::Geometry::Capsule { radius, length } => Geometry::Capsule {
            radius: *radius,
            length: *length,
        },
        urdf_rs::Geometry::Mesh { filename, .. } => Geometry::Mesh {
            filename: filename.clone(),
        },
    }
}

/// URDF inertial => mass properties in the link frame (None when all zero).
fn convert_inertial(i: &urdf_rs::Inertial) -> Option<Inertial> {
    let m = i.mass.value;
    let t = &i.inertia;
    let local = Matrix3::new(
        t.ixx, t.ixy, t.ixz, //
        t.ixy, t.iyy, t.iyz, //
        t.ixz, t.iyz, t.izz,
    );
    if m == 0.0 && local.iter().all(|x| *x == 0.0) {
        return None;
    }
    let pose = pose_to_iso(&i.origin);
    let r = pose.rotation.to_rotation_matrix();
    let r = r.matrix();
    Some(Inertial {
        mass: m,
        com: pose.translation.vector,
        inertia: r * local * r.transpose(),
    })
}
