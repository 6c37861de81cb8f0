//! Seeded mutation suite (issue 13): single-value mutations of the shipped scenarios (every
//! kind and section), of the URDF and of the drive file must end in a clean error or a
//! clean result, never a panic. In process: parse and check every mutant, and load the
//! robot a scenario names. As subprocesses (an abort or a hang cannot be caught in
//! process): 320 short runs of mutated shrunk scenarios (and of the data files they
//! play) through `validate`, two at a time, which must exit 0, 1 or 2 and write no NaN
//! or inf into their tables. The structural URDF mutations and the other input files
//! (loops sidecar, allowed-collision matrix, trajectory and measured files) are in
//! `tests/mutation_inputs.rs`. Here: 10,320 cases.
//!
//! Every case is bounded by construction (the inputs' own limits refuse large work), not
//! by a timer; the subprocess guard below is a generous safety net for a hang, not a
//! speed assertion. The cases are seeded: a failure names the seed and the mutation.

mod common;
use common::mutate::{
    mutate_csv, mutate_json, mutate_toml, mutate_toml_with, mutate_xml, scale_toml_number,
    small_values,
};
use common::repo;
use palletizer_energy::description::Description;
use palletizer_energy::drives::Drives;
use palletizer_energy::rng::SplitMix64;
use palletizer_energy::scenario::Scenario;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The shipped scenarios (and the tests' small searches) with absolute robot and data
/// paths (the mutants live in a temp dir): every kind, every section (`[cell]`,
/// `[measured]`, the servo's `[simulation]`, the search's `[compare]`).
fn base_scenarios() -> Vec<(String, String)> {
    let root = env!("CARGO_MANIFEST_DIR");
    [
        "scenarios/door_velocity.toml",
        "scenarios/door_velocity_servo.toml",
        "scenarios/door_velocity_measured.toml",
        "scenarios/energy_optimal_vs_poly7.toml",
        "scenarios/pick_point_search.toml",
        "tests/data/pick_point_small.toml",
        "tests/data/pick_point_cell.toml",
    ]
    .iter()
    .map(|p| {
        let t = std::fs::read_to_string(repo(p)).unwrap();
        let t = t
            .replace("../../robots/", &format!("{root}/robots/"))
            .replace("../robots/", &format!("{root}/robots/"))
            .replace(
                "file = \"data/",
                &format!("file = \"{root}/scenarios/data/"),
            );
        (p.to_string(), t)
    })
    .collect()
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("pe-mut-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn mutated_scenarios_parse_to_a_clean_error_or_a_checked_scenario() {
    let dir = temp_dir("scn");
    let bases = base_scenarios();
    let mut rng = SplitMix64::new(2026);
    let (mut refused, mut accepted) = (0, 0);
    for case in 0..6000 {
        let (name, text) = &bases[case % bases.len()];
        let (mutant, what) = mutate_toml(text, &mut rng);
        let p = dir.join("scenario.toml");
        std::fs::write(&p, &mutant).unwrap();
        let res = catch_unwind(AssertUnwindSafe(|| {
            Scenario::from_file(&p).map(|s| s.load_robot().map(|_| ()))
        }));
        match res {
            Err(_) => panic!("case {case} ({name}, {what}): panic"),
            Ok(Err(e)) | Ok(Ok(Err(e))) => {
                let msg = e.to_string();
                assert!(
                    msg.contains("scenario.toml") || msg.contains(".urdf") || msg.contains(".toml"),
                    "case {case} ({name}, {what}): the error names no file: {msg}"
                );
                refused += 1;
            }
            Ok(Ok(Ok(()))) => accepted += 1,
        }
    }
    // the mutations are not all refused (or all accepted): the suite exercises both paths
    assert!(
        refused > 1000 && accepted > 100,
        "{refused} refused, {accepted} accepted"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn mutated_urdfs_and_drive_files_load_or_are_refused_cleanly() {
    let urdf = std::fs::read_to_string(repo("robots/palletizer.urdf")).unwrap();
    let drives = std::fs::read_to_string(repo("robots/palletizer.drives.toml")).unwrap();
    let desc = Description::from_urdf_str(&urdf, "palletizer.urdf").unwrap();
    let mut rng = SplitMix64::new(17);
    let (mut refused, mut accepted) = (0, 0);
    for case in 0..3000 {
        let (mutant, what) = mutate_xml(&urdf, &mut rng);
        let res = catch_unwind(AssertUnwindSafe(|| {
            Description::from_urdf_str(&mutant, "mutant.urdf")
                .map(|d| palletizer_energy::dynamics::rnea::Rdm::new(&d).map(|_| ()))
        }));
        match res {
            Err(_) => panic!("urdf case {case} ({what}): panic"),
            Ok(Err(e)) => {
                assert!(
                    e.to_string().contains("mutant.urdf"),
                    "urdf case {case} ({what}): {e}"
                );
                refused += 1;
            }
            Ok(Ok(_)) => accepted += 1,
        }
    }
    for case in 0..1000 {
        let (mutant, what) = mutate_toml(&drives, &mut rng);
        let res = catch_unwind(AssertUnwindSafe(|| {
            Drives::from_str(&mutant, "mutant.drives.toml", &desc)
        }));
        match res {
            Err(_) => panic!("drives case {case} ({what}): panic"),
            Ok(Err(e)) => {
                assert!(
                    e.to_string().contains("mutant.drives.toml"),
                    "drives case {case} ({what}): {e}"
                );
                refused += 1;
            }
            Ok(Ok(d)) => {
                // a drive file that loads holds checked values only
                for x in &d {
                    assert!(x.ratio() > 0.0 && x.stiffness().is_finite(), "{what}");
                }
                accepted += 1;
            }
        }
    }
    assert!(
        refused > 500 && accepted > 100,
        "{refused} refused, {accepted} accepted"
    );
}

/// Run `validate` on `scenario` with a generous guard against a hang.
fn run_guarded(scenario: &Path, out: &Path) -> (Option<i32>, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_validate"))
        .arg(scenario)
        .args(["--out", out.to_str().unwrap(), "--no-rrd", "-q"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let mut err = String::new();
            use std::io::Read;
            let _ = child.stderr.take().unwrap().read_to_string(&mut err);
            return (status.code(), err);
        }
        if t0.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            return (None, "hang: killed after 120 s".into());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The first non-finite number in the CSV outputs of a run, outside the documented
/// NaN-for-infeasible values of `pick_points.csv` (an infeasible candidate's J_S, E_S
/// and torque ratio, an off-grid point's angles).
fn non_finite_output(out: &Path) -> Option<String> {
    let entries = std::fs::read_dir(out).ok()?;
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if !name.ends_with(".csv") {
            continue;
        }
        let text = std::fs::read_to_string(e.path()).unwrap();
        let search = name.starts_with("pick_points");
        for (l, line) in text.lines().enumerate().skip(1) {
            // a search row: only a feasible one (empty reason, no quoted commas) is checked
            if search && !line.contains(",true,") {
                continue;
            }
            for (c, cell) in line.split(',').enumerate() {
                if search && (c == 2 || c == 3) {
                    continue;
                }
                if cell.trim().parse::<f64>().is_ok_and(|v| !v.is_finite()) {
                    return Some(format!(
                        "{name} line {}: '{cell}' in column {}",
                        l + 1,
                        c + 1
                    ));
                }
            }
        }
    }
    None
}

/// A base of the subprocess runs: a shrunk scenario, and the data file it plays or
/// compares against (mutated too in half of its cases).
struct RunBase {
    name: &'static str,
    scenario: String,
    data: Option<(&'static str, String)>,
}

/// `text` with each `(from, to)` replaced; every `from` must be there.
fn shrink(text: &str, reps: &[(&str, &str)]) -> String {
    let mut t = text.to_string();
    for (a, b) in reps {
        assert!(t.contains(a), "{a}");
        t = t.replace(a, b);
    }
    t
}

/// The bases of the subprocess runs, each bounded by construction: the torque
/// validation on a 0.3 s move (trapezoid, servo, `[measured]`, a trajectory file as
/// CSV and JSON), the search on a 2 x 3 grid over a 2 x 2 x 1 stack without refinement
/// or prototype, and the energy comparison with 4 basis functions and no trials.
fn run_bases(dir: &Path) -> Vec<RunBase> {
    use palletizer_energy::trajectory::Poly7;
    use palletizer_energy::trajectory_file::write;
    let scn = |n: &str| {
        base_scenarios()
            .into_iter()
            .find(|(p, _)| p.contains(n))
            .unwrap()
            .1
    };
    let short = [
        ("duration = 1.5", "duration = 0.3"),
        ("settle = 0.3", "settle = 0.02"),
    ];
    // the measured file over the shrunk move (0.35 s), and a 0.5 s file trajectory
    let measured =
        std::fs::read_to_string(repo("scenarios/data/door_velocity_measured_SYNTHETIC.csv"))
            .unwrap()
            .lines()
            .take(352)
            .collect::<Vec<_>>()
            .join("\n")
            + "\n";
    let plan = Poly7::new(&[1.3734, 1.3044, 2.9946, 0.0], &[1.0, 1.1, 2.7, 0.3], 0.5).unwrap();
    let names: Vec<String> = ["joint1", "joint2", "joint3", "joint4"]
        .map(String::from)
        .to_vec();
    let file_tv = |ext: &str| {
        format!(
            "name = \"file_{ext}\"\nkind = \"torque_validation\"\n[robot]\nurdf = \"{root}/robots/palletizer.urdf\"\n\
             drives = \"{root}/robots/palletizer.drives.toml\"\n[trajectory]\nprofile = \"file\"\nfile = \"{}\"\n\
             [simulation]\noutput_dt = 0.001\nsettle = 0.02\nfriction = true\nmode = \"position_loop\"\n\
             [[model]]\nname = \"rdm\"\nkind = \"rdm\"\ncore = \"urdf\"\n[[model]]\nname = \"rfcdm\"\nkind = \"rfcdm\"\ncore = \"urdf\"\n",
            dir.join(format!("DATA.{ext}")).display(),
            root = env!("CARGO_MANIFEST_DIR"),
        )
    };
    vec![
        RunBase {
            name: "door_velocity",
            scenario: shrink(&scn("door_velocity.toml"), &short),
            data: None,
        },
        RunBase {
            name: "door_velocity_servo",
            scenario: shrink(&scn("door_velocity_servo.toml"), &short),
            data: None,
        },
        RunBase {
            name: "door_velocity_measured",
            scenario: shrink(
                &scn("door_velocity_measured.toml"),
                &[
                    short[0],
                    short[1],
                    (
                        &format!(
                            "{}/scenarios/data/door_velocity_measured_SYNTHETIC.csv",
                            env!("CARGO_MANIFEST_DIR")
                        ),
                        &dir.join("DATA.csv").display().to_string(),
                    ),
                ],
            ),
            data: Some(("csv", measured)),
        },
        RunBase {
            name: "file.csv",
            scenario: file_tv("csv"),
            data: Some(("csv", write::csv(&plan, 0.01))),
        },
        RunBase {
            name: "file.json",
            scenario: file_tv("json"),
            data: Some(("json", write::json(&plan, 0.01, &names))),
        },
        RunBase {
            name: "pick_point_small",
            scenario: shrink(
                &scn("pick_point_small.toml"),
                &[
                    ("counts = [3, 3, 2]", "counts = [2, 2, 1]"),
                    ("elevations = 5", "elevations = 2"),
                    ("azimuths = 6", "azimuths = 3"),
                    ("refine = true", "refine = false"),
                    ("prototype = true", "prototype = false"),
                ],
            ),
            data: None,
        },
        RunBase {
            name: "energy_optimal_vs_poly7",
            scenario: shrink(
                &scn("energy_optimal_vs_poly7.toml"),
                &[
                    ("count = 10", "count = 0"),
                    ("min_reduction_trials = 35.0", ""),
                    (
                        "\ntorque_limits = true",
                        "\ntorque_limits = true\nbasis = 4\ncheck_with_other = false",
                    ),
                    ("settle = 0.2", "settle = 0.02"),
                ],
            ),
            data: None,
        },
    ]
}

/// Which base case `case` runs: the torque validations (0-4) in turn, the small search
/// every 10th case, the energy comparison every 50th (the costliest).
fn base_of(case: usize) -> usize {
    if case % 50 == 49 {
        6
    } else if case % 10 == 9 {
        5
    } else {
        case % 5
    }
}

/// 320 mutated short runs through `validate` as subprocesses (two at a time): each
/// exits 0, 1 or 2 (2 with a message), and what it writes holds no NaN or inf outside
/// the documented NaN-for-infeasible columns of `pick_points.csv`.
#[test]
fn mutated_short_runs_exit_cleanly_without_nan_in_their_outputs() {
    let dir = temp_dir("run");
    let bases = run_bases(&dir);
    let values = small_values();
    // each case has its own seed, so two threads run the same cases as one would
    let run_case = |case: usize| -> usize {
        let mut rng = SplitMix64::new(7 + case as u64);
        let b = &bases[base_of(case)];
        let cdir = dir.join(format!("case{case}"));
        std::fs::create_dir_all(&cdir).unwrap();
        let mut scenario = b
            .scenario
            .replace(&dir.display().to_string(), &cdir.display().to_string());
        let mut what = String::new();
        if let Some((ext, data)) = &b.data {
            let data = if rng.range(0.0, 1.0) < 0.5 {
                let (m, w) = if *ext == "json" {
                    mutate_json(data, &mut rng)
                } else {
                    mutate_csv(data, &mut rng)
                };
                what = format!("data file: {w}");
                m
            } else {
                data.clone()
            };
            std::fs::write(cdir.join(format!("DATA.{ext}")), data).unwrap();
        }
        if what.is_empty() {
            // half the mutants plausible (a number scaled: often valid, so it runs), half
            // a value replaced, a line dropped or doubled, or an unknown key
            let (m, w) = if rng.range(0.0, 1.0) < 0.5 {
                scale_toml_number(&scenario, &mut rng)
            } else {
                mutate_toml_with(&scenario, &mut rng, &values)
            };
            scenario = m;
            what = w;
        }
        let p = cdir.join("scenario.toml");
        std::fs::write(&p, &scenario).unwrap();
        let out = cdir.join("out");
        let (code, err) = run_guarded(&p, &out);
        let name = b.name;
        let code = code.unwrap_or_else(|| panic!("case {case} ({name}, {what}): {err}"));
        assert!(
            matches!(code, 0..=2),
            "case {case} ({name}, {what}): exit {code}\n{err}"
        );
        if code == 2 {
            assert!(
                err.contains("error"),
                "case {case} ({name}, {what}): exit 2 without a message"
            );
        }
        if let Some(bad) = non_finite_output(&out) {
            panic!("case {case} ({name}, {what}): {bad}");
        }
        let _ = std::fs::remove_dir_all(&cdir);
        code as usize
    };
    let n = 320;
    let results: Vec<usize> = std::thread::scope(|sc| {
        let handles: Vec<_> = (0..2)
            .map(|t| sc.spawn(move || (t..n).step_by(2).map(run_case).collect::<Vec<_>>()))
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap())
            .collect()
    });
    let mut codes = [0usize; 3];
    for c in results {
        codes[c] += 1;
    }
    println!("exit codes 0 / 1 / 2: {codes:?}");
    assert!(codes[0] > 0 && codes[2] > 0, "exit codes {codes:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
