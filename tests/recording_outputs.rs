//! The recording `validate` writes for the shipped torque-validation scenario, read back
//! with rerun's decoder: the documented entity paths exist, every time series has one
//! sample per CSV row, and logged values equal the CSV's.

mod common;
use common::rrd::*;
use common::*;
use std::process::Command;

#[test]
fn door_velocity_recording_matches_its_csv() {
    let out = std::env::temp_dir().join(format!("pe-rrd-{}", std::process::id()));
    let status = Command::new(env!("CARGO_BIN_EXE_validate"))
        .args([
            repo("scenarios/door_velocity.toml").to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "-q",
        ])
        .output()
        .unwrap();
    assert_eq!(
        status.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    let col = |name: &str| -> Vec<f64> {
        let i = header
            .iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("column {name}"));
        rows.iter().map(|r| r[i]).collect()
    };
    let (store, has_blueprint) = read_back(&out.join("door_velocity.rrd"));
    assert!(has_blueprint);
    let chunks = chunks_by_entity(&store);
    // the robot in 3D: every link of the plan and of the prototype
    let desc = palletizer();
    for robot in ["plan", "vpm"] {
        for l in &desc.links {
            let p = ep(&format!("world/robot/{robot}/{}", l.name));
            assert!(chunks.contains_key(&p), "missing {p}");
        }
    }
    // time series against the CSV: same number of samples, identical values and times
    let t = col("t");
    for (path, column) in [
        ("joints/2/torque/vpm", "tau_vpm_2"),
        ("joints/1/torque/rdm", "tau_rdm_1"),
        ("joints/3/torque/rfcdm", "tau_rfcdm_3"),
        ("joints/1/motor_torque/vpm", "tm_vpm_1"),
        ("joints/3/angle/vpm", "theta_vpm_3"),
    ] {
        let series = scalars(&chunks[&ep(path)], "sim_time");
        let expect = col(column);
        assert_eq!(series.len(), rows.len(), "{path}");
        for (i, (time_ns, v)) in series.iter().enumerate() {
            assert_eq!(v[0], expect[i], "{path} sample {i}");
            assert_eq!(*time_ns, (t[i] * 1e9).round() as i64, "{path} time {i}");
        }
    }
    for p in [
        "energy/signed/vpm",
        "report",
        "world/tool_path/plan",
        "joints/1/torque_error/rdm",
        "joints/2/motor_torque/limit",
    ] {
        assert!(chunks.contains_key(&ep(p)), "missing {p}");
    }
    // nothing left under a temporary name
    for e in std::fs::read_dir(&out).unwrap() {
        let name = e.unwrap().file_name().into_string().unwrap();
        assert!(!name.contains("partial"), "{name}");
    }
}
