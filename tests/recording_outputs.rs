//! The recordings `validate` writes for the shipped torque-validation scenario and for
//! the energy comparison (without its trials), read back with rerun's decoder: the
//! documented entity paths exist, every time series has one sample per CSV row, and
//! logged values equal the CSV's.

mod common;
use common::rrd::*;
use common::*;
use rerun::EntityPath;
use rerun::log::Chunk;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Arc;

/// `validate <scenario> --out <out> -q`, which must exit 0.
fn validate(scenario: &Path, out: &Path) {
    let status = Command::new(env!("CARGO_BIN_EXE_validate"))
        .args([
            scenario.to_str().unwrap(),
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
}

/// `timeseries.csv` of a run: its header and rows.
struct Table {
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Table {
    fn read(out: &Path) -> Table {
        let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
        let mut lines = csv.lines();
        let header = lines.next().unwrap().split(',').map(String::from).collect();
        let rows = lines
            .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
            .collect();
        Table { header, rows }
    }

    fn has(&self, name: &str) -> bool {
        self.header.iter().any(|h| h == name)
    }

    fn col(&self, name: &str) -> Vec<f64> {
        let i = self
            .header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("column {name}"));
        self.rows.iter().map(|r| r[i]).collect()
    }
}

/// The series at `path` has one sample per CSV row, at the CSV's times, with the values
/// of `column`.
fn series_equals_column(
    chunks: &BTreeMap<EntityPath, Vec<Arc<Chunk>>>,
    table: &Table,
    path: &str,
    column: &str,
) {
    let t = table.col("t");
    let series = scalars(
        chunks
            .get(&ep(path))
            .unwrap_or_else(|| panic!("missing {path}")),
        "sim_time",
    );
    let expect = table.col(column);
    assert_eq!(series.len(), table.rows.len(), "{path}");
    for (i, (time_ns, v)) in series.iter().enumerate() {
        assert_eq!(v[0], expect[i], "{path} sample {i} against {column}");
        assert_eq!(*time_ns, (t[i] * 1e9).round() as i64, "{path} time {i}");
    }
}

/// Last value of the series at `path`.
fn last(chunks: &BTreeMap<EntityPath, Vec<Arc<Chunk>>>, path: &str) -> f64 {
    scalars(&chunks[&ep(path)], "sim_time").last().unwrap().1[0]
}

fn summary(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

fn no_partial_files(out: &Path) {
    for e in std::fs::read_dir(out).unwrap() {
        let name = e.unwrap().file_name().into_string().unwrap();
        assert!(!name.contains("partial"), "{name}");
    }
}

fn out_dir(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("pe-rrd-{}-{name}", std::process::id()))
}

#[test]
fn door_velocity_recording_matches_its_csv() {
    let out = out_dir("door");
    validate(&repo("scenarios/door_velocity.toml"), &out);
    let table = Table::read(&out);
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
    for (path, column) in [
        ("joints/2/torque/vpm", "tau_vpm_2"),
        ("joints/1/torque/rdm", "tau_rdm_1"),
        ("joints/3/torque/rfcdm", "tau_rfcdm_3"),
        ("joints/1/motor_torque/vpm", "tm_vpm_1"),
        ("joints/3/angle/vpm", "theta_vpm_3"),
        ("joints/2/power/vpm", "power_vpm_2"),
    ] {
        series_equals_column(&chunks, &table, path, column);
    }
    // the velocities the docs promise: planned (= the CSV's dtheta<k>) and measured
    for k in 1..=4 {
        series_equals_column(
            &chunks,
            &table,
            &format!("joints/{k}/velocity/plan"),
            &format!("dtheta{k}"),
        );
        let p = format!("joints/{k}/velocity/vpm");
        let vpm = scalars(
            chunks.get(&ep(&p)).unwrap_or_else(|| panic!("missing {p}")),
            "sim_time",
        );
        assert_eq!(vpm.len(), table.rows.len(), "{p}");
        assert!(vpm.iter().all(|(_, v)| v[0].is_finite()), "{p}");
    }
    // the measured rate follows the planned one (the reducers are stiff)
    let plan = scalars(&chunks[&ep("joints/2/velocity/plan")], "sim_time");
    let vpm = scalars(&chunks[&ep("joints/2/velocity/vpm")], "sim_time");
    let peak = plan.iter().fold(0.0f64, |a, (_, v)| a.max(v[0].abs()));
    let dev = plan
        .iter()
        .zip(&vpm)
        .fold(0.0f64, |a, ((_, p), (_, m))| a.max((p[0] - m[0]).abs()));
    assert!(
        peak > 0.1 && dev < 0.2 * peak,
        "peak {peak}, deviation {dev}"
    );
    // the prototype's energy is the signed one (eq. (23)), under its own name
    assert!(!chunks.contains_key(&ep("energy/vpm")));
    assert!(!chunks.contains_key(&ep("energy/positive/vpm")));
    let signed = summary(&out)["vpm"]["energy_signed_j"].as_f64().unwrap();
    let e = last(&chunks, "energy/signed/vpm");
    assert!(
        (e - signed).abs() <= 1e-9 * signed.abs().max(1.0),
        "{e} vs {signed}"
    );
    for p in [
        "report",
        "world/tool_path/plan",
        "joints/1/torque_error/rdm",
        "joints/2/motor_torque/limit",
    ] {
        assert!(chunks.contains_key(&ep(p)), "missing {p}");
    }
    no_partial_files(&out);
}

#[test]
fn energy_comparison_recording_matches_its_csv() {
    // the shipped scenario without its perturbed trials (which the recording omits)
    let dir = out_dir("ec-scenario");
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(repo("scenarios/energy_optimal_vs_poly7.toml")).unwrap();
    assert!(text.contains("count = 10"));
    let text = text
        .replace(
            "../robots/",
            &format!("{}/robots/", env!("CARGO_MANIFEST_DIR")),
        )
        .replace("count = 10", "count = 0");
    let scenario = dir.join("energy_optimal_vs_poly7.toml");
    std::fs::write(&scenario, text).unwrap();
    let out = out_dir("ec");
    validate(&scenario, &out);
    let table = Table::read(&out);
    let (store, has_blueprint) = read_back(&out.join("energy_optimal_vs_poly7.rrd"));
    assert!(has_blueprint);
    let chunks = chunks_by_entity(&store);
    let json = summary(&out);
    let trajectories = json["trajectories"].as_array().unwrap();
    let names: Vec<&str> = trajectories
        .iter()
        .map(|t| t["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        ["poly7", "trapezoid", "energy_optimal", "grid_optimal"]
    );
    assert_eq!(json["policy"], "brake_resistor");
    for tr in trajectories {
        let name = tr["name"].as_str().unwrap();
        for k in 1..=3 {
            for (quantity, column) in [
                ("angle", format!("theta{k}_{name}")),
                ("velocity", format!("dtheta{k}_{name}")),
                ("motor_torque", format!("tm_vpm_{k}_{name}")),
                ("power", format!("power_vpm_{k}_{name}")),
            ] {
                series_equals_column(
                    &chunks,
                    &table,
                    &format!("joints/{k}/{quantity}/{name}"),
                    &column,
                );
            }
        }
        // the positive-only energy E_a+, under a name distinct from the signed one
        assert!(!chunks.contains_key(&ep(&format!("energy/{name}"))));
        assert!(!chunks.contains_key(&ep(&format!("energy/signed/{name}"))));
        let positive = tr["ea_positive"].as_f64().unwrap();
        let e = last(&chunks, &format!("energy/positive/{name}"));
        assert!(
            (e - positive).abs() <= 1e-9 * positive.abs().max(1.0),
            "{name}: {e} vs {positive}"
        );
        assert!(chunks.contains_key(&ep(&format!("world/robot/plan_{name}/tcp"))));
        // the drive train: bus and grid power as in the CSV, the cumulative grid energy
        // of the samples within 1 % of the prototype's exact per-step sum
        series_equals_column(
            &chunks,
            &table,
            &format!("grid_power/{name}"),
            &format!("power_grid_{name}"),
        );
        series_equals_column(
            &chunks,
            &table,
            &format!("bus_power/{name}"),
            &format!("power_bus_{name}"),
        );
        let grid = tr["e_grid"]["brake_resistor"].as_f64().unwrap();
        let e = last(&chunks, &format!("energy/grid/{name}"));
        assert!(
            (e - grid).abs() <= 0.01 * grid.abs(),
            "{name}: {e} vs {grid}"
        );
        for k in 1..=3 {
            assert!(
                table.has(&format!("current_{k}_{name}")),
                "current_{k}_{name}"
            );
            assert!(table.has(&format!("power_copper_{k}_{name}")));
        }
        assert!(tr["e_balance_residual"].as_f64().unwrap().is_finite());
        assert!(tr["e_grid"]["regenerate"].as_f64().unwrap() <= grid);
    }
    no_partial_files(&out);
}
