//! The drive file: shipped values, and errors that name the file, key and line.

mod common;
use common::*;
use palletizer_energy::drives::{Bus, Drives, DrivesError, Regeneration, smooth_max0};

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

const GOOD: &str = "rotor_inertia = 5e-3\nreducer_stiffness = 6e6\nreducer_damping = 1e3\nreduction_ratio = 150.0\nmotor_torque_limit = 70.0\ntorque_constant = 1.6\nwinding_resistance = 0.17\nmotor_speed_limit = 418.9\ncorner_speed = 314.2\ntorque_at_speed_limit = 42.0\n";
const BUS: &str = "[bus]\nsupply_efficiency = 0.97\nregeneration = \"brake_resistor\"\nregeneration_efficiency = 0.95\nstandby_power = 150.0\n";

#[test]
fn bad_drive_files_name_file_key_and_line() {
    let all = |j3: &str| {
        format!("[joint1]\n{GOOD}\n[joint2]\n{GOOD}\n[joint3]\n{j3}\n[joint4]\n{GOOD}\n{BUS}")
    };
    let neg = GOOD.replace("reducer_stiffness = 6e6", "reducer_stiffness = -6e6");
    let e = parse(&all(&neg));
    let msg = e.to_string();
    match e {
        DrivesError::Value { line, ref key, .. } => {
            assert_eq!(key, "joint3.reducer_stiffness");
            // [joint1] + 10 lines, blank, [joint2] + 10, blank, [joint3] at 25, stiffness at 27
            assert_eq!(line, 27, "{msg}");
        }
        other => panic!("{other:?}"),
    }
    assert!(msg.contains("test.drives.toml:27"), "{msg}");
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

/// Every electrical and bus value out of range is refused naming the file, the key and
/// its line (the list: missing or non-positive k_t, R or efficiencies, an
/// efficiency above 1, an unknown policy), and so are keys in the wrong table.
#[test]
fn bad_electrics_and_bus_name_file_key_and_line() {
    let file = |j3: &str, bus: &str| {
        format!("[joint1]\n{GOOD}\n[joint2]\n{GOOD}\n[joint3]\n{j3}\n[joint4]\n{GOOD}\n{bus}")
    };
    // the line of byte `offset` of `text`
    let line = |text: &str, offset: usize| text[..offset].matches('\n').count() + 1;
    let cases: Vec<(String, String, &str)> = vec![
        (
            GOOD.replace("torque_constant = 1.6\n", ""),
            BUS.into(),
            "joint3.torque_constant",
        ),
        (
            GOOD.replace("torque_constant = 1.6", "torque_constant = 0.0"),
            BUS.into(),
            "joint3.torque_constant",
        ),
        (
            GOOD.replace("winding_resistance = 0.17", "winding_resistance = -0.1"),
            BUS.into(),
            "joint3.winding_resistance",
        ),
        (
            GOOD.replace("winding_resistance = 0.17\n", ""),
            BUS.into(),
            "joint3.winding_resistance",
        ),
        (
            GOOD.replace("corner_speed = 314.2", "corner_speed = 500.0"),
            BUS.into(),
            "joint3.corner_speed",
        ),
        (
            GOOD.replace(
                "torque_at_speed_limit = 42.0",
                "torque_at_speed_limit = 80.0",
            ),
            BUS.into(),
            "joint3.torque_at_speed_limit",
        ),
        (
            GOOD.into(),
            BUS.replace("supply_efficiency = 0.97", "supply_efficiency = 1.2"),
            "bus.supply_efficiency",
        ),
        (
            GOOD.into(),
            BUS.replace("supply_efficiency = 0.97", "supply_efficiency = 0.0"),
            "bus.supply_efficiency",
        ),
        (
            GOOD.into(),
            BUS.replace(
                "regeneration_efficiency = 0.95",
                "regeneration_efficiency = -0.5",
            ),
            "bus.regeneration_efficiency",
        ),
        (
            GOOD.into(),
            BUS.replace("\"brake_resistor\"", "\"flywheel\""),
            "bus.regeneration",
        ),
        (
            GOOD.into(),
            BUS.replace("standby_power = 150.0", "standby_power = -1.0"),
            "bus.standby_power",
        ),
        (
            GOOD.into(),
            BUS.replace("standby_power = 150.0\n", ""),
            "bus.standby_power",
        ),
        (
            format!("{GOOD}standby_power = 3.0\n"),
            BUS.into(),
            "joint3.standby_power",
        ),
        (
            GOOD.into(),
            format!("{BUS}torque_constant = 1.0\n"),
            "bus.torque_constant",
        ),
    ];
    for (j3, bus, key) in cases {
        let text = file(&j3, &bus);
        let e = parse(&text);
        let msg = e.to_string();
        match &e {
            DrivesError::Value {
                key: k, line: l, ..
            } => {
                assert_eq!(k, key, "{msg}");
                let short = key.split('.').nth(1).unwrap();
                // the line of the bad value in its table, or of the table's header when
                // it is missing
                let header = if key.starts_with("bus") {
                    "[bus]"
                } else {
                    "[joint3]"
                };
                let start = text.find(header).unwrap();
                let body = &text[start..];
                let body = &body[..body[1..].find("\n[").map_or(body.len(), |e| e + 1)];
                let want = match body.find(&format!("\n{short} ")) {
                    Some(o) => line(&text, start + o + 1),
                    None => line(&text, start),
                };
                assert_eq!(*l, want, "{key}: {msg}");
            }
            other => panic!("{key}: {other:?}"),
        }
        assert!(
            msg.contains("test.drives.toml:") && msg.contains(key),
            "{msg}"
        );
    }
    // a file without [bus]
    let e = parse(&format!(
        "[joint1]\n{GOOD}\n[joint2]\n{GOOD}\n[joint3]\n{GOOD}\n[joint4]\n{GOOD}"
    ));
    assert!(
        matches!(e, DrivesError::Missing { ref joint, .. } if joint == "bus"),
        "{e}"
    );
}

/// The power flow against hand-computed values, and the exact bus identity
/// `P_grid = P_bus + P_supply_loss + P_brake + P_standby` under both policies.
#[test]
fn electrics_by_hand_and_the_bus_identity() {
    let d = palletizer();
    let dr = drives(&d);
    let x = &dr[0];
    // shipped joint 1: k_t 1.85 N m/A, R 0.12 ohm, a 3 W/A, b 0.05 W/A^2
    let p = x.axis_power(37.0, 200.0);
    let i = 37.0 / 1.85; // 20 A
    assert!((p.current - i).abs() < 1e-12);
    assert!((p.mechanical - 7400.0).abs() < 1e-9);
    assert!((p.copper - 3.0 * 0.12 * 400.0).abs() < 1e-9); // 144 W
    assert!((p.inverter - (3.0 * 20.0 + 0.05 * 400.0)).abs() < 1e-9); // 80 W
    assert!((p.electrical - (7400.0 + 144.0 + 80.0)).abs() < 1e-9);
    // braking: mechanical power negative, losses still positive
    let q = x.axis_power(-37.0, 200.0);
    assert!((q.electrical - (-7400.0 + 144.0 + 80.0)).abs() < 1e-9);
    assert!((x.copper_coefficient() - 0.36 / 1.85f64.powi(2)).abs() < 1e-15);
    // torque-speed curve: flat to the corner, linear to the speed limit
    assert_eq!(x.available_torque(-100.0), 100.0);
    assert_eq!(x.available_torque(314.2), 100.0);
    let mid = 0.5 * (314.2 + 418.9);
    assert!((x.available_torque(mid) - 80.0).abs() < 1e-9);
    assert!((x.available_torque(-418.9) - 60.0).abs() < 1e-9);
    assert!((x.available_torque(600.0) - 60.0).abs() < 1e-9);

    let bus = dr.bus();
    assert_eq!(bus.regeneration(), Regeneration::BrakeResistor);
    let mut rng = palletizer_energy::rng::SplitMix64::new(7);
    for _ in 0..1000 {
        let p_bus = rng.range(-20e3, 20e3);
        for policy in Regeneration::ALL {
            let f = bus.flow(p_bus, policy);
            let sum = p_bus + f.supply_loss + f.brake + f.standby;
            assert!(
                (f.grid - sum).abs() < 1e-9 * (1.0 + p_bus.abs()),
                "{p_bus} {policy:?}"
            );
            assert!(f.supply_loss >= 0.0 && f.brake >= 0.0);
            if p_bus > 0.0 {
                assert!((f.grid - 150.0 - p_bus / 0.97).abs() < 1e-9);
            } else if policy == Regeneration::Regenerate {
                assert!((f.grid - 150.0 - 0.95 * p_bus).abs() < 1e-9);
            } else {
                assert!((f.grid - 150.0).abs() < 1e-12 && (f.brake + p_bus).abs() < 1e-12);
            }
            // the smoothed grid power: within eps/2 max(1/eta_s, eta_r) of the exact one,
            // and its slope matches a central difference
            for eps in [1.0, 50.0] {
                let (g, dg) = bus.grid_power_smooth(p_bus, policy, eps);
                assert!(
                    (g - f.grid).abs() <= 0.5 * eps / 0.97 + 1e-9,
                    "{p_bus} {eps}"
                );
                let hh = 1e-3;
                let fd = (bus.grid_power_smooth(p_bus + hh, policy, eps).0
                    - bus.grid_power_smooth(p_bus - hh, policy, eps).0)
                    / (2.0 * hh);
                assert!((fd - dg).abs() < 1e-6, "{p_bus} {eps}: {fd} vs {dg}");
            }
        }
    }
    let (v, _) = smooth_max0(0.0, 2.0);
    assert_eq!(v, 1.0); // the largest error, eps / 2, at 0
    assert!(Bus::new(1.0001, Regeneration::Regenerate, 1.0, 0.0).is_err());
}
