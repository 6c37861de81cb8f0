//! The restructuring of issue 9 must not change any result. This test runs `validate`
//! on the two shipped paper scenarios and on a small pick-point search
//! (`tests/golden/pick_point_small.toml`: every stage of the search on a coarse grid)
//! and compares, with the outputs saved by the code *before* the move (commit 79af0de,
//! `validate <scenario> --out DIR --no-rrd -q`):
//! - the exit code;
//! - the tables (`timeseries.csv`, `pick_points.csv`) byte for byte (every f64 is
//!   written in its shortest round-trip form, so equal text is equal bits);
//! - `summary.json` as JSON values, with the wall-clock and machine fields removed;
//! - the printed report, with the lines that carry wall-clock times removed.
//!
//! The golden files are not independent evidence of correctness: they pin the
//! behaviour across this one change. They are kept only for it, and are to be deleted
//! by the first change that alters an output on purpose (the drive-train and cell
//! issues will), together with this test.

mod common;
use common::repo;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Fields of `summary.json` that depend on the machine or the clock.
const CLOCK_FIELDS: [&str; 5] = [
    "wall_time_s",
    "real_time_factor",
    "search_wall_s",
    "us_per_solve",
    "threads",
];

/// Report lines that carry wall-clock times (their other numbers are in
/// `summary.json`, which is compared).
const CLOCK_LINES: [&str; 3] = [" s wall", " ms", "us per solve"];

fn strip_clock(v: &mut serde_json::Value) {
    match v {
        serde_json::Value::Object(m) => {
            for k in CLOCK_FIELDS {
                m.remove(k);
            }
            m.values_mut().for_each(strip_clock);
        }
        serde_json::Value::Array(a) => a.iter_mut().for_each(strip_clock),
        _ => {}
    }
}

fn report_lines(text: &str) -> Vec<&str> {
    text.lines()
        .filter(|l| !CLOCK_LINES.iter().any(|c| l.contains(c)))
        .filter(|l| !l.starts_with("outputs: "))
        .collect()
}

fn check(scenario: &Path, golden: &str, tables: &[&str]) {
    let g = repo("tests/golden").join(golden);
    let out: PathBuf =
        std::env::temp_dir().join(format!("pe-golden-{}-{golden}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let res = Command::new(env!("CARGO_BIN_EXE_validate"))
        .arg(scenario)
        .arg("--out")
        .arg(&out)
        .args(["--no-rrd", "-q"])
        .output()
        .expect("validate runs");
    let code = res.status.code().unwrap_or(-1);
    let want: i32 = std::fs::read_to_string(g.join("exit_code"))
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    let stderr = String::from_utf8_lossy(&res.stderr);
    assert_eq!(code, want, "{golden}: exit code; stderr:\n{stderr}");
    for t in tables {
        let a = std::fs::read(out.join(t)).unwrap();
        let b = std::fs::read(g.join(t)).unwrap();
        assert!(a == b, "{golden}: {t} differs from the golden file");
    }
    let json = |p: PathBuf| {
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
        strip_clock(&mut v);
        v
    };
    assert_eq!(
        json(out.join("summary.json")),
        json(g.join("summary.json")),
        "{golden}: summary.json"
    );
    let stdout = String::from_utf8_lossy(&res.stdout).into_owned();
    let want = std::fs::read_to_string(g.join("report.txt")).unwrap();
    assert_eq!(
        report_lines(&stdout),
        report_lines(&want),
        "{golden}: printed report"
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn door_velocity_outputs_are_unchanged() {
    check(
        &repo("scenarios/door_velocity.toml"),
        "door_velocity",
        &["timeseries.csv"],
    );
}

#[test]
fn energy_comparison_outputs_are_unchanged() {
    check(
        &repo("scenarios/energy_optimal_vs_poly7.toml"),
        "energy_optimal_vs_poly7",
        &["timeseries.csv"],
    );
}

#[test]
fn pick_point_search_outputs_are_unchanged() {
    check(
        &repo("tests/golden/pick_point_small.toml"),
        "pick_point_small",
        &["pick_points.csv"],
    );
}
