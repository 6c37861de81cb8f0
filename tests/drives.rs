//! The drive file: shipped values, and errors that name the file, key and line.

mod common;
use common::*;
use palletizer_energy::drives::{Drives, DrivesError};

#[test]
fn shipped_drives_cover_every_active_joint_with_the_papers_limits() {
    let d = palletizer();
    let dr = drives(&d);
    assert_eq!(dr.len(), 4);
    let limits: Vec<f64> = dr.iter().map(|x| x.torque_limit()).collect();
    assert_eq!(&limits[..3], &[100.0, 70.0, 70.0]);
    for x in &dr {
        assert!(x.stiffness() > 0.0 && x.ratio() > 0.0 && x.rotor_inertia() > 0.0);
    }
    // rigid motor torque: J_m I ddtheta + tau / I
    let x = &dr[1];
    assert!(
        (x.rigid_motor_torque(2.0, 3000.0)
            - (x.rotor_inertia() * x.ratio() * 2.0 + 3000.0 / x.ratio()))
        .abs()
            < 1e-12
    );
}

fn parse(text: &str) -> DrivesError {
    let d = palletizer();
    Drives::from_str(text, "test.drives.toml", &d).expect_err("must be refused")
}

const GOOD: &str = "rotor_inertia = 5e-3\nreducer_stiffness = 6e6\nreducer_damping = 1e3\nreduction_ratio = 150.0\nmotor_torque_limit = 70.0\n";

#[test]
fn bad_drive_files_name_file_key_and_line() {
    let all =
        |j3: &str| format!("[joint1]\n{GOOD}\n[joint2]\n{GOOD}\n[joint3]\n{j3}\n[joint4]\n{GOOD}");
    let neg = GOOD.replace("reducer_stiffness = 6e6", "reducer_stiffness = -6e6");
    let e = parse(&all(&neg));
    let msg = e.to_string();
    match e {
        DrivesError::Value { line, ref key, .. } => {
            assert_eq!(key, "joint3.reducer_stiffness");
            // [joint1] + 5 lines, blank, [joint2] + 5, blank, [joint3] at 15, stiffness at 17
            assert_eq!(line, 17, "{msg}");
        }
        other => panic!("{other:?}"),
    }
    assert!(msg.contains("test.drives.toml:17"), "{msg}");
    // unknown key
    let e = parse(&all(&format!("{GOOD}stiffnes = 1.0\n")));
    assert!(e.to_string().contains("stiffnes"), "{e}");
    // missing joint
    let e = parse(&format!("[joint1]\n{GOOD}"));
    assert!(
        matches!(e, DrivesError::Missing { ref joint, .. } if joint == "joint2"),
        "{e}"
    );
    // a joint the URDF does not have
    let e = parse(&format!("{}\n[joint9]\n{GOOD}", all(GOOD)));
    assert!(
        matches!(e, DrivesError::Unknown { ref joint, .. } if joint == "joint9"),
        "{e}"
    );
}
