//! Seeded mutation suite (issue 13, first part): single-value mutations of the shipped
//! scenarios, of the URDF and of the drive file must end in a clean error or a clean
//! result, never a panic. In process: parse and check every mutant, and load the robot a
//! scenario names. As subprocesses (an abort or a hang cannot be caught in process): a
//! few short runs of mutated small scenarios through `validate` (80, two at a time),
//! which must exit 0, 1 or 2 and, when they write a time series, write no NaN or inf
//! into it. In all: 10,080 cases.
//!
//! Every case is bounded by construction (the inputs' own limits refuse large work), not
//! by a timer; the subprocess guard below is a generous safety net for a hang, not a
//! speed assertion. The cases are seeded: a failure names the seed and the mutation.

mod common;
use common::repo;
use palletizer_energy::description::Description;
use palletizer_energy::drives::Drives;
use palletizer_energy::rng::SplitMix64;
use palletizer_energy::scenario::Scenario;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Values a mutation puts in place of a value.
const VALUES: [&str; 24] = [
    "-1",
    "0",
    "1",
    "-0.0",
    "1e-300",
    "1e9",
    "1e300",
    "-1e300",
    "nan",
    "inf",
    "-inf",
    "99999999999",
    "-99999999999",
    "2000",
    "0.5",
    "\"x\"",
    "\"\"",
    "true",
    "[]",
    "[1.0]",
    "[nan, 0.0, 0.0]",
    "[1e9, 1e9, 1e9]",
    "[1.0, 2.0, 3.0, 4.0, 5.0]",
    "{ }",
];

/// One mutation of a TOML text: a value replaced, a line dropped or doubled, or an
/// unknown key added. Returns the text and what was done.
fn mutate_toml(text: &str, rng: &mut SplitMix64) -> (String, String) {
    let lines: Vec<&str> = text.lines().collect();
    let keyed: Vec<usize> = (0..lines.len())
        .filter(|&i| {
            let l = lines[i].trim_start();
            !l.starts_with('#') && l.contains(" = ")
        })
        .collect();
    let pick = |rng: &mut SplitMix64, n: usize| (rng.range(0.0, n as f64) as usize).min(n - 1);
    let i = keyed[pick(rng, keyed.len())];
    let op = pick(rng, 10);
    let mut out: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    let what = match op {
        0 => {
            out.remove(i);
            format!("drop line {}: {}", i + 1, lines[i])
        }
        1 => {
            out.insert(i, lines[i].to_string());
            format!("double line {}: {}", i + 1, lines[i])
        }
        2 => {
            out.insert(i + 1, "unknown_key = 1".to_string());
            format!("unknown key after line {}", i + 1)
        }
        _ => {
            let (k, _) = lines[i].split_once(" = ").unwrap();
            let v = VALUES[pick(rng, VALUES.len())];
            out[i] = format!("{k} = {v}");
            format!("line {}: {} -> {v}", i + 1, lines[i])
        }
    };
    (out.join("\n") + "\n", what)
}

/// One mutation of an XML text: a number in an attribute replaced.
fn mutate_xml(text: &str, rng: &mut SplitMix64) -> (String, String) {
    // the positions of numbers inside attribute values
    let b = text.as_bytes();
    let mut starts = Vec::new();
    let mut in_attr = false;
    for i in 0..b.len() {
        if b[i] == b'"' {
            in_attr = !in_attr;
        } else if in_attr
            && (b[i].is_ascii_digit() || b[i] == b'-')
            && i > 0
            && (b[i - 1] == b'"' || b[i - 1] == b' ')
        {
            starts.push(i);
        }
    }
    let k = (rng.range(0.0, starts.len() as f64) as usize).min(starts.len() - 1);
    let s = starts[k];
    let e = s + b[s..]
        .iter()
        .position(|c| *c == b' ' || *c == b'"')
        .unwrap();
    let v = ["-1", "0", "nan", "inf", "1e300", "-1e300", "1e-300", "x"]
        [(rng.range(0.0, 8.0) as usize).min(7)];
    let out = format!("{}{v}{}", &text[..s], &text[e..]);
    (out, format!("byte {s}: {} -> {v}", &text[s..e]))
}

/// The shipped scenarios with absolute robot paths (the mutants live in a temp dir).
fn base_scenarios() -> Vec<(String, String)> {
    let root = env!("CARGO_MANIFEST_DIR");
    [
        "scenarios/door_velocity.toml",
        "scenarios/energy_optimal_vs_poly7.toml",
        "scenarios/pick_point_search.toml",
        "tests/data/pick_point_small.toml",
    ]
    .iter()
    .map(|p| {
        let t = std::fs::read_to_string(repo(p)).unwrap();
        let t = t
            .replace("../../robots/", &format!("{root}/robots/"))
            .replace("../robots/", &format!("{root}/robots/"));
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

#[test]
fn mutated_short_runs_exit_cleanly_without_nan_in_their_outputs() {
    let dir = temp_dir("run");
    // short bases: the torque validation on a 0.3 s move, the small search
    let bases: Vec<(String, String)> = base_scenarios()
        .into_iter()
        .filter(|(n, _)| n.contains("door_velocity") || n.contains("small"))
        .map(|(n, t)| (n, t.replace("duration = 1.5", "duration = 0.3")))
        .collect();
    // each case has its own seed, so two threads run the same cases as one would
    let run_case = |case: usize| -> usize {
        let mut rng = SplitMix64::new(7 + case as u64);
        let (name, text) = &bases[case % bases.len()];
        let (mutant, what) = mutate_toml(text, &mut rng);
        let p = dir.join(format!("case{case}.toml"));
        std::fs::write(&p, &mutant).unwrap();
        let out = dir.join(format!("out{case}"));
        let (code, err) = run_guarded(&p, &out);
        let code = code.unwrap_or_else(|| panic!("case {case} ({name}, {what}): {err}"));
        assert!(
            matches!(code, 0..=2),
            "case {case} ({name}, {what}): exit {code}\n{err}"
        );
        if let Ok(csv) = std::fs::read_to_string(out.join("timeseries.csv")) {
            assert!(
                !csv.contains("NaN") && !csv.contains("inf"),
                "case {case} ({name}, {what}): NaN or inf in timeseries.csv"
            );
        }
        code as usize
    };
    let n = 80;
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
    assert!(codes[0] > 0 && codes[2] > 0, "exit codes {codes:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
