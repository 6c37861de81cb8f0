//! The palletizer of the paper (Fig. 1-2) as a design: every body, joint and frame,
//! with the provenance of each number, and the writer of `robots/palletizer.urdf` and
//! its loop sidecar. The inertial values are not chosen here: they come from the
//! identification ([`crate::dynamics::identification`]) against the paper's eq. (3).
//!
//! Geometry sources:
//! - Table 1 of the paper: l1 = 0.945, l2 = 1.025, l3 = 0.400, s1 = 0.267, s2 = 0.740 m
//!   (s2 read as the shoulder height above the floor, NOTES.md).
//! - ABB IRB 460 (the class Table 1 coincides with, NOTES.md): wrist-to-flange offset
//!   0.2515 m down, joint speeds 145/110/120/400 deg/s, joint ranges
//!   J1 +-165 deg, J2 -40..85 deg from vertical (theta2 = 5..130 deg), J4 +-300 deg,
//!   rated payload 110 kg.
//! - Design choices of this project (no source gives them), stated where used: base
//!   height, lateral placement of the two parallelograms, crank and lever angles, the
//!   flange directly below the wrist pivot (the IRB 460 has it 0.225 m forward, but the
//!   paper's M does not allow that: its cos(theta3) term, -94.58 = -2 s1 l2 m_tip, puts
//!   about 173 kg at the wrist pivot's radius; with the 0.225 m offset the fit of eq. (3)
//!   could not get below 4 % error), the forearm range (widened upwards to +40 deg so the paper's own optimal pick point
//!   (1.8275, 0, 1.9448) m, at forearm elevation 37.7 deg, is inside it), gripper height.
//!
//! Frames: every link frame has x along the link in the arm plane; the arm plane is the
//! x-z plane of the waist, and in-plane rotations are about -y, so a joint value q turns
//! the link's x axis to (cos q, 0, sin q): angles are measured from the forward
//! horizontal, positive upwards, exactly the paper's theta2 and theta3.

use crate::description::{Geometry, Inertial};
use std::f64::consts::PI;
use std::fmt::Write as _;

/// Table 1 of the paper, m.
pub mod table1 {
    /// Length of big arm l1.
    pub const L1: f64 = 0.945;
    /// Length of forearm l2.
    pub const L2: f64 = 1.025;
    /// Length of parallel arm l3.
    pub const L3: f64 = 0.400;
    /// Offset distance of 2-link s1 (horizontal, waist axis to shoulder).
    pub const S1: f64 = 0.267;
    /// Offset distance of 3-link s2 (read as the shoulder height above the floor).
    pub const S2: f64 = 0.740;
}

/// Table 1 and the derived design constants, m and rad (and the pivot's estimate, kg).
pub mod dims {
    pub use super::table1::{L1, L2, L3, S1, S2};
    /// Height of the waist bearing (joint 1 frame) above the floor. Design choice.
    pub const WAIST_Z: f64 = 0.30;
    /// Wrist pivot to flange, forward and vertical: vertical from the IRB 460 data sheet;
    /// forward 0 instead of the IRB 460's 0.225 m, because the paper's M puts the tip
    /// mass at the wrist pivot's radius (see the module documentation).
    pub const FLANGE_X: f64 = 0.0;
    pub const FLANGE_Z: f64 = -0.2515;
    /// Flange face to the tool point (gripper contact face = top of the box). Assumed
    /// clamp-gripper height.
    pub const GRIPPER_H: f64 = 0.15;
    /// Payload box of the paper (Sec. 4.2), m.
    pub const BOX: [f64; 3] = [0.35, 0.35, 0.20];
    /// Default payload mass: the rated payload of the class (IRB 460: 110 kg).
    pub const PAYLOAD_MASS: f64 = 110.0;
    /// Angle of the forearm's rear crank (and of the parallel drive link at the
    /// shoulder) from the theta3 axis. Chosen so the main parallelogram's interior angle
    /// stays within [22.5, 157.5] deg over the combined limit below.
    pub const CRANK_ANGLE: f64 = -22.5 * std::f64::consts::PI / 180.0;
    /// Lever of the subsidiary parallelogram at the shoulder and elbow (triangle
    /// bracket lower corner): length and in-plane angle. Design choice.
    pub const LOWER_LEVER: (f64, f64) = (0.25, 157.5 * std::f64::consts::PI / 180.0);
    /// Upper corner of the triangle bracket (and its copy on the wrist end): length and
    /// in-plane angle. Design choice.
    pub const UPPER_LEVER: (f64, f64) = (0.30, 55.0 * std::f64::consts::PI / 180.0);
    /// Lateral offsets of the main (forearm drive) and subsidiary (levelling)
    /// parallelograms from the arm plane. Design choice.
    pub const Y_MAIN: f64 = -0.22;
    pub const Y_SUB: f64 = 0.22;
    /// Mass of the parallel arm's pivot (its pin and bearings), kg: an ESTIMATE, not a
    /// measurement nor identified; the MuJoCo check used it.
    pub const PIVOT_MASS: f64 = 1.0;
    /// Moment of inertia of the pivot about each axis through its centre (on the pivot
    /// axis), kg·m²: an ESTIMATE like [`PIVOT_MASS`].
    pub const PIVOT_INERTIA: f64 = 0.01;
}

/// Reduction ratios used for the URDF effort limits (link side = motor limit x ratio);
/// the drive file carries the same values with their provenance.
pub const RATIO: [f64; 4] = [150.0, 150.0, 150.0, 50.0];
/// Motor torque limits, N·m: the paper's 100 / 70 / 70 for joints 1-3 (Sec. 3.2);
/// joint 4 (not in the paper) a smaller motor of the class.
pub const MOTOR_LIMIT: [f64; 4] = [100.0, 70.0, 70.0, 30.0];

fn deg(d: f64) -> f64 {
    d * PI / 180.0
}

/// How the identification may vary a link's inertial (link frame).
#[derive(Debug, Clone)]
pub struct FitSpec {
    /// Prior (plausible) mass and the hard range, kg.
    pub mass_prior: f64,
    pub mass_range: (f64, f64),
    /// The centre of mass stays inside this box of the arm plane: centre (x, z) and half
    /// sizes (x, z), m; its lateral coordinate is fixed at `com_y`.
    pub com_center: [f64; 2],
    pub com_half: [f64; 2],
    pub com_y: f64,
    /// Largest radius of gyration about the centre of mass along x, z and y, m.
    pub gyration_max: [f64; 3],
    /// Body of revolution about the link's z axis (the flange): centre of mass on the
    /// axis, equal x and y moments.
    pub axisymmetric: bool,
}

/// A visual (and collision) primitive.
#[derive(Debug, Clone)]
pub struct Visual {
    pub geometry: Geometry,
    pub xyz: [f64; 3],
    pub rpy: [f64; 3],
    pub color: &'static str,
}

/// One link of the design.
#[derive(Debug, Clone)]
pub struct LinkSpec {
    pub name: &'static str,
    /// What the body is (Fig. 1 numbering where it has one).
    pub what: &'static str,
    pub visuals: Vec<Visual>,
    /// Identified by the fit.
    pub fit: Option<FitSpec>,
    /// Not fitted: given inertial (payload, base, the pivot's estimate), or None (a
    /// massless frame).
    pub given: Option<(Inertial, &'static str)>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kind {
    Revolute,
    Fixed,
}

/// One joint of the design.
#[derive(Debug, Clone)]
pub struct JointSpec {
    pub name: &'static str,
    pub kind: Kind,
    pub parent: &'static str,
    pub child: &'static str,
    pub xyz: [f64; 3],
    pub axis: [f64; 3],
    pub limits: (f64, f64),
    pub effort: f64,
    pub velocity: f64,
    pub mimic: Option<(&'static str, f64)>,
    pub note: String,
}

/// The complete design.
#[derive(Debug, Clone)]
pub struct Design {
    pub links: Vec<LinkSpec>,
    pub joints: Vec<JointSpec>,
    /// (name, frame_a, frame_b)
    pub closures: Vec<(&'static str, &'static str, &'static str)>,
    /// (name, joints, coefficients, lower, upper)
    pub combined: Vec<(&'static str, Vec<&'static str>, Vec<f64>, f64, f64)>,
}

/// Names of the links and joints other modules refer to.
pub mod names {
    pub const ACTIVE: [&str; 4] = ["joint1", "joint2", "joint3", "joint4"];
    pub const PAYLOAD: &str = "payload";
    pub const TCP: &str = "tcp";
    pub const WRIST: &str = "wrist_end";
    pub const FLANGE: &str = "flange";
}

fn bx(size: [f64; 3], xyz: [f64; 3], rpy: [f64; 3], color: &'static str) -> Visual {
    Visual {
        geometry: Geometry::Box { size },
        xyz,
        rpy,
        color,
    }
}

fn cyl(radius: f64, length: f64, xyz: [f64; 3], rpy: [f64; 3], color: &'static str) -> Visual {
    Visual {
        geometry: Geometry::Cylinder { radius, length },
        xyz,
        rpy,
        color,
    }
}

fn fit(
    mass_prior: f64,
    mass_range: (f64, f64),
    x: (f64, f64),
    z: (f64, f64),
    com_y: f64,
    gyration_max: [f64; 3],
) -> Option<FitSpec> {
    Some(FitSpec {
        mass_prior,
        mass_range,
        com_center: [0.5 * (x.0 + x.1), 0.5 * (z.0 + z.1)],
        com_half: [0.5 * (x.1 - x.0), 0.5 * (z.1 - z.0)],
        com_y,
        gyration_max,
        axisymmetric: false,
    })
}

/// In-plane point at distance `l` and angle `a` (about -y), as (x, z).
fn inplane(l: f64, a: f64) -> (f64, f64) {
    (l * a.cos(), l * a.sin())
}

/// Uniform solid box inertia about its centre, kg·m².
pub fn box_inertia(mass: f64, size: [f64; 3]) -> nalgebra::Matrix3<f64> {
    let [a, b, c] = size;
    nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(
        mass / 12.0 * (b * b + c * c),
        mass / 12.0 * (a * a + c * c),
        mass / 12.0 * (a * a + b * b),
    ))
}

/// The palletizer design.
pub fn design() -> Design {
    use dims::*;
    let orange = "0.93 0.45 0.10 1";
    let grey = "0.35 0.35 0.38 1";
    let dark = "0.15 0.15 0.17 1";
    let steel = "0.70 0.72 0.75 1";
    let brown = "0.72 0.55 0.35 1";
    let (cx, cz) = inplane(L3, CRANK_ANGLE);
    let (qx, qz) = inplane(LOWER_LEVER.0, LOWER_LEVER.1);
    let (tx, tz) = inplane(UPPER_LEVER.0, UPPER_LEVER.1);
    let crank_pitch = -CRANK_ANGLE; // a box along x pitched by -a points at angle a
    let shoulder_z = S2 - WAIST_Z;
    let two_pi = 2.0 * PI;
    let passive_effort = 1.0e5;
    let passive_velocity = 10.0;
    let payload_inertial = Inertial {
        mass: PAYLOAD_MASS,
        com: nalgebra::Vector3::zeros(),
        inertia: box_inertia(PAYLOAD_MASS, BOX),
    };
    let base_inertial = Inertial {
        mass: 400.0,
        com: nalgebra::Vector3::new(0.0, 0.0, 0.15),
        inertia: box_inertia(400.0, [0.9, 0.9, 0.3]),
    };
    // An estimate, not a measurement: the pin and bearings of the parallel arm's pivot
    // (1 kg, 0.01 kg m^2 about every axis through the pivot axis; the values the issue's
    // MuJoCo check used). A body of its own keeps the tree mass matrix regular without
    // an armature, which MuJoCo and Drake need; `identify` takes it as given.
    let pivot_inertial = Inertial {
        mass: PIVOT_MASS,
        com: nalgebra::Vector3::zeros(),
        inertia: nalgebra::Matrix3::identity() * PIVOT_INERTIA,
    };
    let links = vec![
        LinkSpec {
            name: "base_link",
            what: "10: base, bolted to the floor (world frame at its bottom centre)",
            visuals: vec![bx(
                [0.9, 0.9, WAIST_Z],
                [0.0, 0.0, WAIST_Z / 2.0],
                [0.0; 3],
                grey,
            )],
            fit: None,
            given: Some((
                base_inertial,
                "nominal steel base; fixed to the floor, so it enters no model",
            )),
        },
        LinkSpec {
            name: "waist",
            what: "9: waist support, turns with theta1; carries the joint 2 and 3 motors",
            visuals: vec![
                cyl(0.36, 0.16, [0.0, 0.0, 0.08], [0.0; 3], orange),
                bx([0.55, 0.62, 0.30], [0.12, 0.0, 0.29], [0.0; 3], orange),
            ],
            fit: fit(
                250.0,
                (100.0, 500.0),
                (-0.30, 0.35),
                (0.05, 0.45),
                0.0,
                [0.40, 0.30, 0.40],
            ),
            given: None,
        },
        LinkSpec {
            name: "big_arm",
            what: "1: big arm, shoulder to elbow (l1), absolute angle theta2",
            visuals: vec![bx(
                [L1 + 0.22, 0.24, 0.20],
                [L1 / 2.0, 0.0, 0.0],
                [0.0; 3],
                orange,
            )],
            fit: fit(
                80.0,
                (40.0, 200.0),
                (-0.15, L1),
                (-0.08, 0.08),
                0.0,
                [0.50, 0.12, 0.15],
            ),
            given: None,
        },
        LinkSpec {
            name: "triangle_bracket",
            what: "7: triangle bracket at the elbow, kept level by the lower levelling rod",
            visuals: vec![
                bx(
                    [0.30, 0.04, 0.06],
                    [qx / 2.0, Y_SUB - 0.04, qz / 2.0],
                    [0.0, -LOWER_LEVER.1, 0.0],
                    steel,
                ),
                bx(
                    [0.34, 0.04, 0.06],
                    [tx / 2.0, Y_SUB - 0.04, tz / 2.0],
                    [0.0, -UPPER_LEVER.1, 0.0],
                    steel,
                ),
                cyl(
                    0.07,
                    Y_SUB,
                    [0.0, Y_SUB / 2.0, 0.0],
                    [PI / 2.0, 0.0, 0.0],
                    steel,
                ),
            ],
            fit: fit(
                20.0,
                (5.0, 50.0),
                (qx, tx),
                (0.0, tz),
                0.15,
                [0.20, 0.15, 0.12],
            ),
            given: None,
        },
        LinkSpec {
            name: "forearm",
            what: "2: forearm (small arm), elbow to wrist (l2) with its rear crank (l3), absolute angle theta3 - pi",
            visuals: vec![
                bx(
                    [L2 + 0.15, 0.22, 0.20],
                    [-(L2 - 0.15) / 2.0, 0.0, 0.0],
                    [0.0; 3],
                    orange,
                ),
                bx(
                    [L3 + 0.08, 0.06, 0.09],
                    [cx / 2.0, Y_MAIN, cz / 2.0],
                    [0.0, crank_pitch, 0.0],
                    orange,
                ),
                cyl(
                    0.05,
                    -Y_MAIN,
                    [cx, Y_MAIN / 2.0, cz],
                    [PI / 2.0, 0.0, 0.0],
                    orange,
                ),
            ],
            fit: fit(
                120.0,
                (40.0, 250.0),
                (-L2, cx),
                (-0.16, 0.10),
                0.0,
                [0.60, 0.15, 0.60],
            ),
            given: None,
        },
        LinkSpec {
            name: "wrist_end",
            what: "8: end of the wrist, kept level by the upper levelling rod; carries the joint 4 motor",
            visuals: vec![
                bx([0.30, 0.20, 0.56], [0.09, 0.0, -0.02], [0.0; 3], orange),
                bx([0.06, Y_SUB, 0.06], [tx, Y_SUB / 2.0, tz], [0.0; 3], steel),
            ],
            fit: fit(
                45.0,
                (15.0, 100.0),
                (-0.05, 0.25),
                (-0.25, 0.25),
                0.05,
                [0.20, 0.25, 0.15],
            ),
            given: None,
        },
        LinkSpec {
            name: "flange",
            what: "wrist rotation (theta4) with flange and gripper",
            visuals: vec![
                cyl(0.12, 0.05, [0.0, 0.0, -0.025], [0.0; 3], dark),
                bx(
                    [0.36, 0.36, 0.10],
                    [0.0, 0.0, -(GRIPPER_H - 0.05)],
                    [0.0; 3],
                    dark,
                ),
            ],
            fit: Some(FitSpec {
                mass_prior: 25.0,
                mass_range: (10.0, 60.0),
                com_center: [0.0, -0.075],
                com_half: [0.0, 0.075],
                com_y: 0.0,
                gyration_max: [0.20, 0.10, 0.20],
                axisymmetric: true,
            }),
            given: None,
        },
        LinkSpec {
            name: "payload",
            what: "the handled box of the paper (35 x 35 x 20 cm), uniform, rated payload mass",
            visuals: vec![bx(BOX, [0.0; 3], [0.0; 3], brown)],
            fit: None,
            given: Some((
                payload_inertial,
                "110 kg: rated payload of the IRB 460 class; uniform box of the paper's size",
            )),
        },
        LinkSpec {
            name: "tcp",
            what: "tool point: gripper contact face = top centre of the box (frame only)",
            visuals: vec![],
            fit: None,
            given: None,
        },
        LinkSpec {
            name: "drive_link",
            what: "4: drive link of the small arm, at the shoulder, driven by the joint 3 motor",
            visuals: vec![bx(
                [L3 + 0.10, 0.06, 0.10],
                [cx / 2.0, 0.0, cz / 2.0],
                [0.0, crank_pitch, 0.0],
                steel,
            )],
            fit: fit(
                15.0,
                (5.0, 40.0),
                (-0.05, cx),
                (cz, 0.04),
                0.0,
                [0.20, 0.08, 0.20],
            ),
            given: None,
        },
        LinkSpec {
            name: "parallel_arm_pivot",
            what: "intermediate frame of the parallel arm's two-leader joint (its pin and bearings; see the FANUC M-410iC pattern)",
            visuals: vec![],
            fit: None,
            given: Some((
                pivot_inertial,
                "ESTIMATE, not identified: the pivot's pin and bearings (1 kg, 0.01 kg m^2 about each axis), given to the identification",
            )),
        },
        LinkSpec {
            name: "parallel_arm",
            what: "3: parallel arm, the long side of the main parallelogram, parallel to the big arm",
            visuals: vec![bx(
                [L1 + 0.08, 0.07, 0.08],
                [L1 / 2.0, 0.0, 0.0],
                [0.0; 3],
                steel,
            )],
            fit: fit(
                25.0,
                (8.0, 60.0),
                (0.0, L1),
                (-0.04, 0.04),
                0.0,
                [0.48, 0.04, 0.48],
            ),
            given: None,
        },
        LinkSpec {
            name: "parallel_arm_end",
            what: "closure frame: far end of the parallel arm (must meet forearm_crank_tip)",
            visuals: vec![],
            fit: None,
            given: None,
        },
        LinkSpec {
            name: "forearm_crank_tip",
            what: "closure frame: tip of the forearm's rear crank",
            visuals: vec![],
            fit: None,
            given: None,
        },
        LinkSpec {
            name: "parallel_link_big_arm",
            what: "5: parallel link of the big arm (lower levelling rod), waist to triangle bracket",
            visuals: vec![bx(
                [L1 + 0.05, 0.05, 0.05],
                [L1 / 2.0, 0.0, 0.0],
                [0.0; 3],
                steel,
            )],
            fit: fit(
                10.0,
                (3.0, 30.0),
                (0.0, L1),
                (-0.03, 0.03),
                0.0,
                [0.48, 0.03, 0.48],
            ),
            given: None,
        },
        LinkSpec {
            name: "parallel_link_big_arm_end",
            what: "closure frame: upper end of the lower levelling rod (must meet bracket_lower_corner)",
            visuals: vec![],
            fit: None,
            given: None,
        },
        LinkSpec {
            name: "bracket_lower_corner",
            what: "closure frame: lower corner of the triangle bracket",
            visuals: vec![],
            fit: None,
            given: None,
        },
        LinkSpec {
            name: "parallel_link_forearm",
            what: "6: parallel link of the forearm (upper levelling rod), triangle bracket to wrist end",
            visuals: vec![bx(
                [L2 + 0.05, 0.05, 0.05],
                [-L2 / 2.0, 0.0, 0.0],
                [0.0; 3],
                steel,
            )],
            fit: fit(
                8.0,
                (3.0, 25.0),
                (-L2, 0.0),
                (-0.03, 0.03),
                0.0,
                [0.52, 0.03, 0.52],
            ),
            given: None,
        },
        LinkSpec {
            name: "parallel_link_forearm_end",
            what: "closure frame: far end of the upper levelling rod (must meet wrist_upper_pivot)",
            visuals: vec![],
            fit: None,
            given: None,
        },
        LinkSpec {
            name: "wrist_upper_pivot",
            what: "closure frame: upper pivot of the wrist end",
            visuals: vec![],
            fit: None,
            given: None,
        },
    ];
    let ym = [0.0, -1.0, 0.0];
    let rev = |name,
               parent,
               child,
               xyz,
               axis,
               limits: (f64, f64),
               ratio_k: usize,
               vel: f64,
               note: &str| JointSpec {
        name,
        kind: Kind::Revolute,
        parent,
        child,
        xyz,
        axis,
        limits,
        effort: MOTOR_LIMIT[ratio_k] * RATIO[ratio_k],
        velocity: vel,
        mimic: None,
        note: note.to_string(),
    };
    let mimic = |name, parent, child, xyz, leader, mult: f64, note: &str| JointSpec {
        name,
        kind: Kind::Revolute,
        parent,
        child,
        xyz,
        axis: ym,
        limits: (-two_pi, two_pi),
        effort: passive_effort,
        velocity: passive_velocity,
        mimic: Some((leader, mult)),
        note: format!(
            "{note} Passive: generous limits; effort and velocity only so that urdfdom accepts the limit."
        ),
    };
    let fixed = |name, parent, child, xyz: [f64; 3], note: &str| JointSpec {
        name,
        kind: Kind::Fixed,
        parent,
        child,
        xyz,
        axis: [1.0, 0.0, 0.0],
        limits: (0.0, 0.0),
        effort: 0.0,
        velocity: 0.0,
        mimic: None,
        note: note.to_string(),
    };
    let joints = vec![
        rev(
            "joint1",
            "base_link",
            "waist",
            [0.0, 0.0, WAIST_Z],
            [0.0, 0.0, 1.0],
            (deg(-165.0), deg(165.0)),
            0,
            deg(145.0),
            "theta1, waist. Range and speed: IRB 460 (+-165 deg, 145 deg/s). Effort: motor limit x ratio (link side).",
        ),
        rev(
            "joint2",
            "waist",
            "big_arm",
            [S1, 0.0, shoulder_z],
            ym,
            (deg(5.0), deg(130.0)),
            1,
            deg(110.0),
            "theta2, big arm from the forward horizontal. Shoulder at s1 = 0.267 m, s2 = 0.740 m above the floor (Table 1). Range: IRB 460 J2 -40..85 deg from vertical; speed 110 deg/s.",
        ),
        mimic(
            "elbow_level",
            "big_arm",
            "triangle_bracket",
            [L1, 0.0, 0.0],
            "joint2",
            -1.0,
            "Triangle bracket stays level: -theta2 relative to the big arm (first parallelogram of the levelling chain). l1 = 0.945 m (Table 1).",
        ),
        rev(
            "joint3",
            "triangle_bracket",
            "forearm",
            [0.0; 3],
            ym,
            (deg(70.0), deg(220.0)),
            2,
            deg(120.0),
            "theta3, absolute angle of the forearm's rear-crank axis (the forearm points along -(cos, sin) theta3). Range: forearm from 110 deg down to 40 deg up (IRB 460 J3 range, widened upwards to reach the paper's optimal pick point); speed 120 deg/s.",
        ),
        mimic(
            "wrist_level",
            "forearm",
            "wrist_end",
            [-L2, 0.0, 0.0],
            "joint3",
            -1.0,
            "Wrist end stays level: -theta3 relative to the forearm. l2 = 1.025 m (Table 1).",
        ),
        rev(
            "joint4",
            "wrist_end",
            "flange",
            [FLANGE_X, 0.0, FLANGE_Z],
            [0.0, 0.0, 1.0],
            (deg(-300.0), deg(300.0)),
            3,
            deg(400.0),
            "theta4, flange rotation about the vertical. Flange 0.2515 m below the wrist pivot (IRB 460; directly below it, not 0.225 m forward, as the paper's M requires), range +-300 deg and speed 400 deg/s: IRB 460.",
        ),
        fixed(
            "tcp_joint",
            "flange",
            "tcp",
            [0.0, 0.0, -GRIPPER_H],
            "Tool point at the gripper contact face, 0.15 m below the flange (assumed gripper height).",
        ),
        fixed(
            "payload_joint",
            "flange",
            "payload",
            [0.0, 0.0, -GRIPPER_H - BOX[2] / 2.0],
            "Payload box centre, hanging from the tool point.",
        ),
        mimic(
            "joint3_drive_link",
            "waist",
            "drive_link",
            [S1, Y_MAIN, shoulder_z],
            "joint3",
            1.0,
            "Drive link of the small arm, coaxial with the shoulder, turned by the joint 3 motor: absolute angle theta3 (main parallelogram). Named so that it sorts after joint2: urdfdom orders a link's child joints by name, and Pinocchio needs every mimic joint after its leader (joint3, in the joint2 branch) in that depth-first order.",
        ),
        mimic(
            "parallel_arm_pivot_joint",
            "drive_link",
            "parallel_arm_pivot",
            [cx, 0.0, cz],
            "joint3",
            -1.0,
            "First of two chained mimics for the parallel arm, which depends on two leaders (theta2 - theta3 relative to the drive link): undo theta3. Crank length l3 = 0.400 m (Table 1) at -22.5 deg from the theta3 axis.",
        ),
        mimic(
            "parallel_arm_joint",
            "parallel_arm_pivot",
            "parallel_arm",
            [0.0; 3],
            "joint2",
            1.0,
            "Second chained mimic: the parallel arm stays parallel to the big arm (absolute angle theta2).",
        ),
        fixed(
            "parallel_arm_end_joint",
            "parallel_arm",
            "parallel_arm_end",
            [L1, 0.0, 0.0],
            "Closure frame at the parallel arm's far end (length l1).",
        ),
        fixed(
            "forearm_crank_tip_joint",
            "forearm",
            "forearm_crank_tip",
            [cx, Y_MAIN, cz],
            "Closure frame at the forearm's rear crank tip (l3 at the crank angle).",
        ),
        mimic(
            "parallel_link_big_arm_joint",
            "waist",
            "parallel_link_big_arm",
            [S1 + qx, Y_SUB, shoulder_z + qz],
            "joint2",
            1.0,
            "Lower levelling rod: pivot 0.25 m from the shoulder at 157.5 deg, parallel to the big arm.",
        ),
        fixed(
            "parallel_link_big_arm_end_joint",
            "parallel_link_big_arm",
            "parallel_link_big_arm_end",
            [L1, 0.0, 0.0],
            "Closure frame at the upper end of the lower levelling rod.",
        ),
        fixed(
            "bracket_lower_corner_joint",
            "triangle_bracket",
            "bracket_lower_corner",
            [qx, Y_SUB, qz],
            "Closure frame at the triangle bracket's lower corner (same lever as at the shoulder).",
        ),
        mimic(
            "parallel_link_forearm_joint",
            "triangle_bracket",
            "parallel_link_forearm",
            [tx, Y_SUB, tz],
            "joint3",
            1.0,
            "Upper levelling rod from the bracket's upper corner (0.30 m at 55 deg), parallel to the forearm.",
        ),
        fixed(
            "parallel_link_forearm_end_joint",
            "parallel_link_forearm",
            "parallel_link_forearm_end",
            [-L2, 0.0, 0.0],
            "Closure frame at the far end of the upper levelling rod (length l2).",
        ),
        fixed(
            "wrist_upper_pivot_joint",
            "wrist_end",
            "wrist_upper_pivot",
            [tx, Y_SUB, tz],
            "Closure frame at the wrist end's upper pivot (same lever as on the bracket).",
        ),
    ];
    Design {
        links,
        joints,
        closures: vec![
            (
                "main parallelogram (forearm drive): parallel arm meets the forearm's rear crank",
                "parallel_arm_end",
                "forearm_crank_tip",
            ),
            (
                "subsidiary parallelogram, lower: levelling rod meets the triangle bracket",
                "parallel_link_big_arm_end",
                "bracket_lower_corner",
            ),
            (
                "subsidiary parallelogram, upper: levelling rod meets the wrist end",
                "parallel_link_forearm_end",
                "wrist_upper_pivot",
            ),
        ],
        combined: vec![(
            "main parallelogram must not flatten: theta3 - theta2 in [45, 180] deg (interior angle 22.5..157.5 deg); 180 deg is the stretched arm",
            vec!["joint3", "joint2"],
            vec![1.0, -1.0],
            deg(45.0),
            deg(180.0),
        )],
    }
}

fn f(x: f64) -> String {
    // shortest round-trip representation, trimmed
    let s = format!("{x:.9}");
    let s = s.trim_end_matches('0').trim_end_matches('.').to_string();
    if s == "-0" { "0".into() } else { s }
}

/// XML comments may not contain "--".
fn comment_safe(s: &str) -> String {
    let mut out = s.to_string();
    while out.contains("--") {
        out = out.replace("--", "- ");
    }
    out
}

fn v3(v: [f64; 3]) -> String {
    format!("{} {} {}", f(v[0]), f(v[1]), f(v[2]))
}

/// Write the URDF text. `inertials` gives the inertial of each fitted link (by name);
/// `header` is a comment placed at the top (provenance of the identification).
pub fn urdf_text(design: &Design, inertials: &[(String, Inertial)], header: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "<?xml version=\"1.0\"?>");
    let _ = writeln!(s, "<!--\n{}\n-->", comment_safe(header));
    let _ = writeln!(s, "<robot name=\"palletizer\">");
    for l in &design.links {
        let _ = writeln!(s, "  <!-- {} -->", comment_safe(l.what));
        let _ = writeln!(s, "  <link name=\"{}\">", l.name);
        let inertial = inertials
            .iter()
            .find(|(n, _)| n == l.name)
            .map(|(_, i)| {
                (
                    *i,
                    "identified: fitted to the paper's M(theta), eq. (3), by `identify`",
                )
            })
            .or(l.given);
        if let Some((ine, why)) = inertial {
            let i = ine.inertia;
            let _ = writeln!(s, "    <!-- inertial: {why} -->");
            let _ = writeln!(s, "    <inertial>");
            let _ = writeln!(
                s,
                "      <origin xyz=\"{}\" rpy=\"0 0 0\"/>",
                v3(ine.com.into())
            );
            let _ = writeln!(s, "      <mass value=\"{}\"/>", f(ine.mass));
            let _ = writeln!(
                s,
                "      <inertia ixx=\"{}\" ixy=\"{}\" ixz=\"{}\" iyy=\"{}\" iyz=\"{}\" izz=\"{}\"/>",
                f(i[(0, 0)]),
                f(i[(0, 1)]),
                f(i[(0, 2)]),
                f(i[(1, 1)]),
                f(i[(1, 2)]),
                f(i[(2, 2)])
            );
            let _ = writeln!(s, "    </inertial>");
        }
        for (k, v) in l.visuals.iter().enumerate() {
            let geom = match &v.geometry {
                Geometry::Box { size } => format!("<box size=\"{}\"/>", v3(*size)),
                Geometry::Cylinder { radius, length } => {
                    format!(
                        "<cylinder radius=\"{}\" length=\"{}\"/>",
                        f(*radius),
                        f(*length)
                    )
                }
                Geometry::Sphere { radius } => format!("<sphere radius=\"{}\"/>", f(*radius)),
                Geometry::Capsule { radius, length } => {
                    format!(
                        "<capsule radius=\"{}\" length=\"{}\"/>",
                        f(*radius),
                        f(*length)
                    )
                }
                Geometry::Mesh { filename } => format!("<mesh filename=\"{filename}\"/>"),
            };
            let origin = format!("<origin xyz=\"{}\" rpy=\"{}\"/>", v3(v.xyz), v3(v.rpy));
            let _ = writeln!(
                s,
                "    <visual name=\"{}_{k}\">{origin}<geometry>{geom}</geometry><material name=\"{}_{k}\"><color rgba=\"{}\"/></material></visual>",
                l.name, l.name, v.color
            );
            let _ = writeln!(
                s,
                "    <collision>{origin}<geometry>{geom}</geometry></collision>"
            );
        }
        let _ = writeln!(s, "  </link>");
    }
    for j in &design.joints {
        let _ = writeln!(s, "  <!-- {} -->", comment_safe(&j.note));
        let kind = match j.kind {
            Kind::Revolute => "revolute",
            Kind::Fixed => "fixed",
        };
        let _ = writeln!(s, "  <joint name=\"{}\" type=\"{kind}\">", j.name);
        let _ = writeln!(s, "    <parent link=\"{}\"/>", j.parent);
        let _ = writeln!(s, "    <child link=\"{}\"/>", j.child);
        let _ = writeln!(s, "    <origin xyz=\"{}\" rpy=\"0 0 0\"/>", v3(j.xyz));
        if j.kind == Kind::Revolute {
            let _ = writeln!(s, "    <axis xyz=\"{}\"/>", v3(j.axis));
            let _ = writeln!(
                s,
                "    <limit lower=\"{}\" upper=\"{}\" effort=\"{}\" velocity=\"{}\"/>",
                f(j.limits.0),
                f(j.limits.1),
                f(j.effort),
                f(j.velocity)
            );
            if let Some((leader, mult)) = j.mimic {
                let _ = writeln!(
                    s,
                    "    <mimic joint=\"{leader}\" multiplier=\"{}\" offset=\"0\"/>",
                    f(mult)
                );
            }
        }
        let _ = writeln!(s, "  </joint>");
    }
    let _ = writeln!(s, "</robot>");
    s
}

/// Write the loop sidecar (`palletizer.loops.toml`).
pub fn loops_text(design: &Design) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Loop closures of robots/palletizer.urdf, generated by `cargo run --release --bin identify`.\n\
         # URDF is a tree: each parallelogram is cut at one pin, and the two frames that must\n\
         # coincide there are fixed child links of the URDF. The mimic joints keep them together;\n\
         # tests check that they do (loop error below 1e-9 m).\n"
    );
    for (name, a, b) in &design.closures {
        let _ = writeln!(
            s,
            "[[closure]]\nname = \"{name}\"\nframe_a = \"{a}\"\nframe_b = \"{b}\"\n"
        );
    }
    for (name, joints, coefs, lo, hi) in &design.combined {
        let js: Vec<String> = joints.iter().map(|j| format!("\"{j}\"")).collect();
        let cs: Vec<String> = coefs.iter().map(|c| f(*c)).collect();
        let _ = writeln!(
            s,
            "# A limit the URDF cannot express (rad).\n[[combined_limit]]\nname = \"{name}\"\njoints = [{}]\ncoefficients = [{}]\nlower = {}\nupper = {}\n",
            js.join(", "),
            cs.join(", "),
            f(*lo),
            f(*hi)
        );
    }
    s
}
