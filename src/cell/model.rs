//! The cell: floor, pallet, the stack (as built so far), conveyor and extra obstacles,
//! each a parry3d shape with a pose, and the safety distance. [`CellSpec`] is the
//! checked description (what a scenario's `[cell]` gives); [`Cell`] the shapes for a
//! given number of boxes already placed. The stack is one `Compound` (its own BVH).

use super::CellError;
use super::convert::to_array;
use super::shape::LocalShape;
use super::stack::StackLayout;
use parry3d_f64::glamx::{DQuat, DVec3};
use parry3d_f64::math::Pose;
use parry3d_f64::shape::{Compound, HalfSpace, SharedShape};

/// A solid primitive: a box or an upright cylinder.
#[derive(Debug, Clone, PartialEq)]
pub enum Solid {
    /// Full size, m.
    Box { size: [f64; 3] },
    /// Axis vertical, m.
    Cylinder { radius: f64, length: f64 },
}

/// A named solid at a pose: centre (m) and yaw about the vertical (rad).
#[derive(Debug, Clone, PartialEq)]
pub struct SolidSpec {
    pub name: String,
    pub solid: Solid,
    pub center: [f64; 3],
    pub yaw: f64,
}

/// The cell as described (checked by [`CellSpec::check`]).
#[derive(Debug, Clone, PartialEq)]
pub struct CellSpec {
    /// Where it was read from (for errors).
    pub file: String,
    /// Height of the floor, m (None: no floor).
    pub floor: Option<f64>,
    pub pallet: Option<SolidSpec>,
    pub conveyor: Option<SolidSpec>,
    pub obstacles: Vec<SolidSpec>,
    pub stack: Option<StackLayout>,
    /// Clearance every other body must keep from the robot and payload, m.
    pub safety_distance: f64,
}

/// What an obstacle is in the cell (the contact rule names supports by role).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObstacleRole {
    Floor,
    Pallet,
    Conveyor,
    /// The stack's boxes placed so far (one compound).
    Stack,
    /// An extra obstacle.
    Other,
}

/// One obstacle of a built cell.
#[derive(Clone)]
pub struct Obstacle {
    pub name: String,
    pub role: ObstacleRole,
    pub pose: Pose,
    pub shape: SharedShape,
    /// Names of a compound's parts (the stack's boxes), by part index.
    pub parts: Vec<String>,
    /// Robot links allowed to touch it (the fixed base on the floor).
    pub supports_fixed_links: bool,
}

impl std::fmt::Debug for Obstacle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Obstacle")
            .field("name", &self.name)
            .field("pose", &self.pose)
            .field("parts", &self.parts.len())
            .finish()
    }
}

impl Obstacle {
    /// The stack compound, when this obstacle is one.
    pub fn compound(&self) -> Option<&Compound> {
        self.shape.as_compound()
    }

    /// Name of part `part` (the obstacle's own name for a simple shape).
    pub fn part_name(&self, part: u32) -> String {
        match self.parts.get(part as usize) {
            Some(p) => format!("{}: {p}", self.name),
            None => self.name.clone(),
        }
    }
}

/// The cell's shapes with some boxes of the stack placed.
#[derive(Debug, Clone)]
pub struct Cell {
    pub obstacles: Vec<Obstacle>,
    pub safety_distance: f64,
}

impl CellSpec {
    /// Every size positive and finite, the safety distance and the gap at least 0.
    pub fn check(&self) -> Result<(), CellError> {
        let f = &self.file;
        if !(self.safety_distance.is_finite() && self.safety_distance >= 0.0) {
            return Err(CellError::Negative {
                file: f.clone(),
                key: "cell.safety_distance".into(),
                element: "cell".into(),
                value: self.safety_distance,
            });
        }
        if let Some(z) = self.floor.filter(|z| !z.is_finite()) {
            return Err(CellError::size(f, "cell.floor", "floor", z));
        }
        let named = [
            ("cell.pallet", &self.pallet),
            ("cell.conveyor", &self.conveyor),
        ];
        for (key, s) in named {
            if let Some(s) = s {
                check_solid(s, f, key)?;
            }
        }
        for (k, s) in self.obstacles.iter().enumerate() {
            check_solid(s, f, &format!("cell.obstacle[{k}]"))?;
        }
        if let Some(st) = &self.stack {
            st.check(f, "cell.stack")?;
        }
        Ok(())
    }

    /// The cell with the first `placed` boxes of the stack present (all when larger).
    pub fn build(&self, placed: usize) -> Result<Cell, CellError> {
        self.check()?;
        let mut obstacles = Vec::new();
        if let Some(z) = self.floor {
            obstacles.push(Obstacle {
                name: "floor".into(),
                role: ObstacleRole::Floor,
                pose: Pose::from_translation(DVec3::new(0.0, 0.0, z)),
                shape: SharedShape::new(HalfSpace::new(DVec3::Z)),
                parts: Vec::new(),
                supports_fixed_links: true,
            });
        }
        let named = [
            (&self.pallet, ObstacleRole::Pallet),
            (&self.conveyor, ObstacleRole::Conveyor),
        ];
        for (s, role) in named {
            obstacles.extend(s.as_ref().map(|s| solid(s, role)));
        }
        obstacles.extend(self.obstacles.iter().map(|s| solid(s, ObstacleRole::Other)));
        if let Some(st) = &self.stack {
            let boxes: Vec<_> = st.boxes().into_iter().take(placed).collect();
            if !boxes.is_empty() {
                let half = st.box_size.map(|s| s / 2.0);
                let parts = boxes
                    .iter()
                    .map(|b| {
                        let p = Pose::from_translation(DVec3::from(b.center));
                        (p, SharedShape::cuboid(half[0], half[1], half[2]))
                    })
                    .collect();
                obstacles.push(Obstacle {
                    name: "stack".into(),
                    role: ObstacleRole::Stack,
                    pose: Pose::identity(),
                    shape: SharedShape::new(Compound::new(parts)),
                    parts: boxes.iter().map(|b| b.name()).collect(),
                    supports_fixed_links: false,
                });
            }
        }
        Ok(Cell {
            obstacles,
            safety_distance: self.safety_distance,
        })
    }
}

fn check_solid(s: &SolidSpec, file: &str, key: &str) -> Result<(), CellError> {
    let sizes: Vec<(String, f64)> = match &s.solid {
        Solid::Box { size } => (0..3)
            .map(|a| (format!("{key}.size[{a}]"), size[a]))
            .collect(),
        Solid::Cylinder { radius, length } => vec![
            (format!("{key}.radius"), *radius),
            (format!("{key}.length"), *length),
        ],
    };
    for (k, v) in sizes {
        if !(v.is_finite() && v > 0.0) {
            return Err(CellError::size(file, &k, &s.name, v));
        }
    }
    if s.center.iter().chain([&s.yaw]).any(|x| !x.is_finite()) {
        return Err(CellError::size(
            file,
            &format!("{key}.center"),
            &s.name,
            f64::NAN,
        ));
    }
    Ok(())
}

fn solid(s: &SolidSpec, role: ObstacleRole) -> Obstacle {
    let pose = Pose::from_parts(
        DVec3::from(s.center),
        DQuat::from_axis_angle(DVec3::Z, s.yaw),
    );
    let local = match &s.solid {
        Solid::Box { size } => LocalShape::cuboid(Pose::identity(), *size),
        Solid::Cylinder { radius, length } => {
            LocalShape::cylinder_z(Pose::identity(), *radius, *length)
        }
    };
    Obstacle {
        name: s.name.clone(),
        role,
        pose: pose * local.pose,
        shape: local.shape,
        parts: Vec::new(),
        supports_fixed_links: false,
    }
}

impl Cell {
    /// Centre of an obstacle (or of a part of the stack), for recordings, m.
    pub fn part_center(&self, obstacle: usize, part: u32) -> [f64; 3] {
        let o = &self.obstacles[obstacle];
        match o.compound() {
            Some(c) => to_array((o.pose * c.shapes()[part as usize].0).translation),
            None => to_array(o.pose.translation),
        }
    }
}
