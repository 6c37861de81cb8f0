//! Loading and validation of robot descriptions: the shipped palletizer, the FANUC
//! M-410iC/185 reference file, and malformed inputs that must give typed errors.

mod common;
use common::*;
use palletizer_energy::description::{
    Description, DescriptionError, InertialError, JointKind, LoopClosure,
};
use palletizer_energy::dynamics::rnea::{DynamicsError, Rdm};
use palletizer_energy::kinematics::closure_errors;
use palletizer_energy::rng::SplitMix64;

#[test]
fn shipped_palletizer_has_four_active_joints_and_every_body_of_fig1() {
    let d = palletizer();
    assert_eq!(
        d.active_names(),
        vec!["joint1", "joint2", "joint3", "joint4"]
    );
    for body in [
        "base_link",
        "waist",
        "big_arm",
        "forearm",
        "parallel_arm",
        "drive_link",
        "parallel_link_big_arm",
        "parallel_link_forearm",
        "triangle_bracket",
        "wrist_end",
        "flange",
        "payload",
    ] {
        d.link_index(body).unwrap();
    }
    // every mimic joint has the type of its leader (revolute) and an effort limit
    for j in &d.joints {
        if let Some(m) = j.mimic {
            assert_eq!(j.kind, JointKind::Revolute, "{}", j.name);
            assert_eq!(d.joints[m.leader].kind, JointKind::Revolute);
        }
        if j.kind == JointKind::Revolute {
            assert!(
                j.effort > 0.0 && j.velocity > 0.0,
                "{} needs effort and velocity",
                j.name
            );
        }
    }
    // the two-leader parallel arm goes through two chained mimics of different leaders
    let pa = d.joint_index("parallel_arm_joint").unwrap();
    let pv = d.joint_index("parallel_arm_pivot_joint").unwrap();
    assert_ne!(
        d.joints[pa].dof.unwrap().active,
        d.joints[pv].dof.unwrap().active
    );
    // the shipped sidecar names existing frames
    let s = loops(&d);
    assert_eq!(s.closure.len(), 3);
    assert_eq!(s.combined_limit.len(), 1);
}

#[test]
fn shipped_urdf_has_only_primitive_geometry_and_valid_inertials() {
    let d = palletizer();
    for l in &d.links {
        for v in l.visuals.iter().chain(&l.collisions) {
            assert!(!matches!(
                v.geometry,
                palletizer_energy::description::Geometry::Mesh { .. }
            ));
        }
        if let Some(i) = l.inertial {
            i.check().unwrap();
            assert!(i.mass > 0.0);
        }
    }
    let payload = d.links[d.link_index("payload").unwrap()].inertial.unwrap();
    assert_eq!(payload.mass, 110.0);
}

fn fanuc_text() -> String {
    // verbatim copy of ../shared/thirdparty-urdf/fanuc_m410ic_185.urdf (CC0-1.0)
    std::fs::read_to_string(repo("tests/data/fanuc_m410ic_185.urdf")).expect("FANUC reference URDF")
}

#[test]
fn fanuc_reference_loads_for_kinematics_and_is_refused_for_dynamics() {
    let d = Description::from_urdf_str(&fanuc_text(), "fanuc_m410ic_185.urdf").unwrap();
    assert_eq!(d.active_names(), vec!["J1", "J2", "J3", "J4"]);
    // J3_rod mimics J2 through rod_pivot_link, whose joint mimics J3
    let rod = d.joint_index("J3_rod").unwrap();
    assert_eq!(d.joints[rod].dof.unwrap().active, 1);
    match Rdm::new(&d) {
        Err(DynamicsError::Description(DescriptionError::NoInertial { file })) => {
            assert!(file.contains("fanuc"))
        }
        other => panic!("expected NoInertial, got {other:?}"),
    }
    let msg = Rdm::new(&d).unwrap_err().to_string();
    assert!(
        msg.contains("kinematics") && msg.contains("dynamics"),
        "{msg}"
    );
}

/// A copy of the FANUC file with frames added at both ends of each cut pin (the
/// reference file itself is data and is not edited). The pin positions follow from the
/// file's own joint origins: the rod's top meets the J3 link's rear pin, the lower
/// levelling rod's top meets the elbow link's pin, the upper rod's end meets the wrist.
fn fanuc_with_closure_frames() -> String {
    let extra = r#"
<link name="rod_top"/><joint name="rod_top_j" type="fixed"><parent link="rod_link"/><child link="rod_top"/><origin xyz="0 0 1.22"/></joint>
<link name="j3_rear_pin"/><joint name="j3_rear_pin_j" type="fixed"><parent link="J3_link"/><child link="j3_rear_pin"/><origin xyz="-0.51 -0.40 0.27"/></joint>
<link name="lower_top"/><joint name="lower_top_j" type="fixed"><parent link="level_lower_link"/><child link="lower_top"/><origin xyz="0 0 1.22"/></joint>
<link name="elbow_pin"/><joint name="elbow_pin_j" type="fixed"><parent link="elbow_link"/><child link="elbow_pin"/><origin xyz="-0.26 0.21 0.10"/></joint>
<link name="upper_end"/><joint name="upper_end_j" type="fixed"><parent link="level_upper_link"/><child link="upper_end"/><origin xyz="1.3 0 0"/></joint>
<link name="wrist_pin"/><joint name="wrist_pin_j" type="fixed"><parent link="wrist_link"/><child link="wrist_pin"/><origin xyz="0.485 0 0.279"/></joint>
</robot>"#;
    fanuc_text().replace("</robot>", extra)
}

#[test]
fn fanuc_forward_kinematics_keeps_its_loops_closed() {
    let d = Description::from_urdf_str(&fanuc_with_closure_frames(), "fanuc variant").unwrap();
    let closures: Vec<LoopClosure> = [
        ("rod", "rod_top", "j3_rear_pin"),
        ("lower levelling", "lower_top", "elbow_pin"),
        ("upper levelling", "upper_end", "wrist_pin"),
    ]
    .iter()
    .map(|(n, a, b)| LoopClosure {
        name: n.to_string(),
        frame_a: a.to_string(),
        frame_b: b.to_string(),
    })
    .collect();
    let mut rng = SplitMix64::new(7);
    for _ in 0..200 {
        let th: Vec<f64> = d
            .active
            .iter()
            .map(|&k| {
                let j = &d.joints[k];
                rng.range(j.lower, j.upper)
            })
            .collect();
        for (c, e) in closures
            .iter()
            .zip(closure_errors(&d, &closures, &th).unwrap())
        {
            assert!(e < 1e-9, "{}: loop open by {e:.3e} m at {th:?}", c.name);
        }
    }
    // and the check can fail: a wrong pin position is detected
    let wrong = fanuc_with_closure_frames().replace("-0.51 -0.40 0.27", "-0.50 -0.40 0.27");
    let d2 = Description::from_urdf_str(&wrong, "fanuc wrong").unwrap();
    let e = closure_errors(&d2, &closures[..1], &[0.0, 0.3, -0.5, 0.0]).unwrap();
    assert!(e[0] > 1e-3);
}

fn expect_err(xml: &str) -> DescriptionError {
    Description::from_urdf_str(xml, "bad.urdf").expect_err("must be refused")
}

const LINK: &str = r#"<inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>"#;

#[test]
fn malformed_descriptions_give_errors_naming_file_and_element() {
    let two_roots = format!(
        r#"<robot name="r"><link name="a">{LINK}</link><link name="b">{LINK}</link></robot>"#
    );
    let e = expect_err(&two_roots);
    assert!(
        matches!(e.unlocated(), DescriptionError::Roots { .. }),
        "{e}"
    );
    assert!(e.to_string().contains("bad.urdf"));

    let missing_leader = format!(
        r#"<robot name="r"><link name="a"/><link name="b">{LINK}</link>
        <joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
        <limit lower="-1" upper="1" effort="1" velocity="1"/><mimic joint="nope"/></joint></robot>"#
    );
    let e = expect_err(&missing_leader);
    assert!(
        matches!(e.unlocated(), DescriptionError::MimicLeaderMissing { joint, leader, .. } if joint == "j" && leader == "nope"),
        "{e}"
    );

    let unknown_link = r#"<robot name="r"><link name="a"/>
        <joint name="j" type="fixed"><parent link="a"/><child link="zz"/></joint></robot>"#;
    let e = expect_err(unknown_link);
    assert!(
        e.to_string().contains("'zz'") && e.to_string().contains("'j'"),
        "{e}"
    );

    let bad_inertia = r#"<robot name="r"><link name="a"><inertial><mass value="1"/>
        <inertia ixx="1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link></robot>"#;
    let e = expect_err(bad_inertia);
    assert!(
        matches!(e.unlocated(), DescriptionError::InvalidInertial { link, .. } if link == "a"),
        "{e}"
    );
    assert!(e.to_string().contains("triangle"), "{e}");

    let mimic_cycle = format!(
        r#"<robot name="r"><link name="a"/><link name="b">{LINK}</link><link name="c">{LINK}</link>
        <joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
        <limit lower="-1" upper="1" effort="1" velocity="1"/><mimic joint="j2"/></joint>
        <joint name="j2" type="revolute"><parent link="b"/><child link="c"/><axis xyz="0 0 1"/>
        <limit lower="-1" upper="1" effort="1" velocity="1"/><mimic joint="j1"/></joint></robot>"#
    );
    let e = expect_err(&mimic_cycle);
    assert!(
        matches!(e.unlocated(), DescriptionError::MimicCycle { .. }),
        "{e}"
    );

    let e = expect_err("<robot name=\"r\"><link name=\"a\"></robot>");
    assert!(
        matches!(e.unlocated(), DescriptionError::Parse { .. }),
        "{e}"
    );

    let e = Description::from_file("/nonexistent/robot.urdf").unwrap_err();
    assert!(e.to_string().contains("/nonexistent/robot.urdf"));
}

/// Magnitudes far beyond any robot (found by the mutation suite: a mass of 1e300 kg or
/// an origin 1e300 m away loaded) are refused where the URDF is read, naming the link
/// or joint: mass above 1e6 kg, inertia above 1e8 kg·m², a centre of mass, joint origin
/// or shape origin beyond 100 m, a shape larger than 100 m.
#[test]
fn magnitudes_beyond_the_accepted_ranges_are_refused() {
    let link = |mass: &str, com: &str, ixx: &str| {
        format!(
            r#"<robot name="r"><link name="a"><inertial><origin xyz="{com}"/><mass value="{mass}"/><inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{ixx}" iyz="0" izz="{ixx}"/></inertial></link></robot>"#
        )
    };
    assert!(Description::from_urdf_str(&link("1e6", "99 0 0", "1e8"), "ok.urdf").is_ok());
    for (mass, com, ixx, what) in [
        ("1e300", "0 0 0", "1", "mass"),
        ("2e6", "0 0 0", "1", "mass"),
        ("1", "0 0 101", "1", "centre of mass"),
        ("1", "0 0 0", "1e300", "inertia"),
    ] {
        let e = expect_err(&link(mass, com, ixx));
        assert!(
            matches!(e.unlocated(), DescriptionError::InvalidInertial { link, reason: InertialError::OutOfRange { .. }, .. } if link == "a"),
            "{mass} {com} {ixx}: {e}"
        );
        assert!(
            e.to_string().contains(what) && e.to_string().contains("bad.urdf"),
            "{e}"
        );
    }
    let far_joint = format!(
        r#"<robot name="r"><link name="a"/><link name="b">{LINK}</link>
        <joint name="j" type="revolute"><parent link="a"/><child link="b"/><origin xyz="0 1e300 0"/>
        <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"#
    );
    let e = expect_err(&far_joint);
    assert!(
        matches!(e.unlocated(), DescriptionError::OutOfRange { joint, .. } if joint == "j"),
        "{e}"
    );
    for shape in [
        r#"<visual><origin xyz="1e300 0 0"/><geometry><box size="1 1 1"/></geometry></visual>"#,
        r#"<collision><geometry><sphere radius="1e9"/></geometry></collision>"#,
    ] {
        let e = expect_err(&format!(
            r#"<robot name="r"><link name="a">{LINK}{shape}</link></robot>"#
        ));
        assert!(
            matches!(e.unlocated(), DescriptionError::BadGeometry { link, .. } if link == "a"),
            "{e}"
        );
    }
}

#[test]
fn payload_mass_change_scales_the_payload_link() {
    let mut d = palletizer();
    d.set_link_mass("payload", 55.0).unwrap();
    let p = d.links[d.link_index("payload").unwrap()].inertial.unwrap();
    assert_eq!(p.mass, 55.0);
    // uniform box of the paper's size: Ixx = m (0.35^2 + 0.2^2) / 12
    assert!((p.inertia[(0, 0)] - 55.0 * (0.35f64.powi(2) + 0.2f64.powi(2)) / 12.0).abs() < 1e-9);
    assert!(d.set_link_mass("payload", -1.0).is_err());
    assert!(d.set_link_mass("no_such_link", 1.0).is_err());
}

/// URDF errors about one element name the line where it starts (issue 13: errors name
/// the file, key and line): a joint defined twice names the second definition, a bad
/// inertial its link, a mimic of an unknown joint the follower. Lines counted here from
/// the text the test writes.
#[test]
fn urdf_errors_name_the_line_of_their_element() {
    let base = [
        "<robot name=\"r\">",
        "  <link name=\"a\"/>",
        "  <link name=\"b\">",
        "    <inertial><mass value=\"1\"/><inertia ixx=\"1\" iyy=\"1\" izz=\"1\" ixy=\"0\" ixz=\"0\" iyz=\"0\"/></inertial>",
        "  </link>",
        "  <joint name=\"j\" type=\"revolute\">",
        "    <parent link=\"a\"/><child link=\"b\"/><axis xyz=\"0 0 1\"/>",
        "    <limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/>",
        "  </joint>",
        "</robot>",
    ];
    let line_of = |lines: &[String], needle: &str, nth: usize| {
        lines
            .iter()
            .enumerate()
            .filter(|(_, l)| l.contains(needle))
            .nth(nth)
            .map(|(i, _)| i + 1)
            .unwrap()
    };
    let check = |lines: Vec<String>, needle: &str, nth: usize| {
        let text = lines.join("\n");
        let e = Description::from_urdf_str(&text, "r.urdf").unwrap_err();
        let want = line_of(&lines, needle, nth);
        assert!(
            matches!(e, DescriptionError::Located { line, .. } if line == want),
            "{e} (want line {want})"
        );
        assert!(e.to_string().ends_with(&format!("(line {want})")), "{e}");
    };
    let owned = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    // a joint defined twice: the second definition
    let mut l = owned(&base);
    let joint: Vec<String> = owned(&base[5..9]);
    for (k, x) in joint.into_iter().enumerate() {
        l.insert(9 + k, x);
    }
    check(l, "<joint name=\"j\"", 1);
    // an inertia that breaks the triangle inequality: its link
    let l = owned(&base)
        .into_iter()
        .map(|s| s.replace("izz=\"1\"", "izz=\"5\""))
        .collect();
    check(l, "<link name=\"b\"", 0);
    // a mimic of an unknown joint: the follower
    let mut l = owned(&base);
    l.insert(9, "  <link name=\"c\"/>".into());
    l.insert(
        10,
        "  <joint name=\"m\" type=\"revolute\"><parent link=\"b\"/><child link=\"c\"/><axis xyz=\"0 0 1\"/>\
         <limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/><mimic joint=\"nope\"/></joint>"
            .into(),
    );
    check(l, "<joint name=\"m\"", 0);
}
