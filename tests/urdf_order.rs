//! The shipped URDF loads in Pinocchio with `mimic=True`: urdfdom stores a link's child
//! joints ordered by joint name (its `std::map` of joints), Pinocchio adds joints in the
//! resulting depth-first order, and it refuses a mimic joint whose leader it has not added
//! yet ("The parent joint of the mimic joint is not in the kinematic tree"). So every
//! mimic joint must come after its leader in that order.

mod common;
use common::*;
use palletizer_energy::description::Description;

/// Joint indices in urdfdom's depth-first order: from the root link, the child joints
/// of each link sorted by name (byte order, as `std::string` compares), each joint
/// followed by the subtree of its child link.
fn urdfdom_order(d: &Description) -> Vec<usize> {
    fn visit(d: &Description, link: usize, out: &mut Vec<usize>) {
        let mut children: Vec<usize> = (0..d.joints.len())
            .filter(|&k| d.joints[k].parent == link)
            .collect();
        children.sort_by(|&a, &b| d.joints[a].name.cmp(&d.joints[b].name));
        for k in children {
            out.push(k);
            visit(d, d.joints[k].child, out);
        }
    }
    let mut out = Vec::with_capacity(d.joints.len());
    visit(d, d.root, &mut out);
    out
}

/// "follower (position) before leader (position)" for every mimic joint that does not
/// come after its leader in urdfdom's order.
fn mimics_before_leaders(d: &Description) -> Vec<String> {
    let order = urdfdom_order(d);
    assert_eq!(order.len(), d.joints.len(), "every joint is in the tree");
    let mut pos = vec![0usize; d.joints.len()];
    for (p, &k) in order.iter().enumerate() {
        pos[k] = p;
    }
    d.joints
        .iter()
        .enumerate()
        .filter_map(|(k, j)| {
            let m = j.mimic?;
            (pos[k] <= pos[m.leader]).then(|| {
                format!(
                    "{} (position {}) before its leader {} (position {})",
                    j.name, pos[k], d.joints[m.leader].name, pos[m.leader]
                )
            })
        })
        .collect()
}

#[test]
fn shipped_palletizer_has_every_mimic_after_its_leader_in_urdfdom_order() {
    let d = palletizer();
    let mimics = d.joints.iter().filter(|j| j.mimic.is_some()).count();
    // both parallelograms: the levelling chain (elbow, wrist, two rods) and the main
    // parallelogram (drive link, then the parallel arm's two chained mimics)
    assert_eq!(mimics, 7);
    let bad = mimics_before_leaders(&d);
    assert!(
        bad.is_empty(),
        "Pinocchio (mimic=True) would refuse robots/palletizer.urdf: {}",
        bad.join("; ")
    );
}

/// The check itself: a follower whose name sorts before the branch that holds its leader
/// (the shape of the former `drive_link_joint` under `waist`) is reported.
#[test]
fn a_follower_sorting_before_its_leaders_branch_is_reported() {
    let xml = r#"<robot name="order">
  <link name="base"/><link name="upper"/><link name="lower"/><link name="crank"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="lower"/>
    <axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="crank_joint" type="revolute"><parent link="base"/><child link="crank"/>
    <axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/>
    <mimic joint="elbow"/></joint>
</robot>"#;
    let d = Description::from_urdf_str(xml, "order.urdf").unwrap();
    let names: Vec<&str> = urdfdom_order(&d)
        .iter()
        .map(|&k| d.joints[k].name.as_str())
        .collect();
    assert_eq!(names, ["crank_joint", "shoulder", "elbow"]);
    let bad = mimics_before_leaders(&d);
    assert_eq!(bad.len(), 1);
    assert!(bad[0].starts_with("crank_joint"), "{}", bad[0]);
    // renamed to sort after the leader's branch, it passes
    let d =
        Description::from_urdf_str(&xml.replace("crank_joint", "x_crank"), "order.urdf").unwrap();
    assert!(mimics_before_leaders(&d).is_empty());
}
