//! Regression tests on the shipped scenarios: torque-error bounds (Fig. 4) and energy
//! reductions (Fig. 6 / Table 2), with bounds written in the scenario files (measured
//! values with a stated margin); bad input gives exit status 2 with a message naming
//! the file, key and line.

mod common;
use common::repo;
use palletizer_energy::experiments::{Silent, energy_comparison, torque_validation};
use palletizer_energy::scenario::{ExperimentConfig, Scenario};
use std::process::Command;

#[test]
fn door_velocity_torque_errors_hold_their_bounds_and_rfcdm_beats_rdm() {
    let v = torque_errors_hold_their_bounds("scenarios/door_velocity.toml");
    assert!(!v.position_loop);
}

/// The variant with the position loop, friction and saturation: the same properties, the
/// RFCDM driven by the measured motor angles, and the prototype's energy balance closes
/// within the bound of `tests/energy_balance.rs` (2.6e-3 of the gross motor work).
#[test]
fn door_velocity_servo_holds_its_bounds_and_its_balance_closes() {
    let v = torque_errors_hold_their_bounds("scenarios/door_velocity_servo.toml");
    assert!(v.position_loop);
    assert!(v.vpm_settings.friction);
    let e = &v.vpm.summary.energy;
    let r = e.under(palletizer_energy::drives::Regeneration::BrakeResistor);
    assert!(
        r.balance_residual.abs() < 2.6e-3 * e.gross_motor_work,
        "{r:?}"
    );
}

fn torque_errors_hold_their_bounds(
    path: &str,
) -> palletizer_energy::experiments::torque_validation::TorqueValidation {
    let scn = Scenario::from_file(&repo(path)).unwrap();
    let ExperimentConfig::TorqueValidation(cfg) = &scn.experiment else {
        panic!("a torque validation")
    };
    let v = torque_validation::run(cfg, &scn.load_robot().unwrap(), &Silent).unwrap();
    for m in &v.models {
        assert_eq!(
            m.pass(),
            Some(true),
            "{}: {:?} against {:?}",
            m.name,
            m.max_error,
            m.bound
        );
    }
    // the RFCDM is closer to the prototype than the RDM on every joint, on both cores
    for (rdm, rfcdm) in [("rdm", "rfcdm"), ("rdm_paper", "rfcdm_paper")] {
        let a = v.models.iter().find(|m| m.name == rdm).unwrap();
        let b = v.models.iter().find(|m| m.name == rfcdm).unwrap();
        for k in 0..3 {
            assert!(
                b.max_error[k] < a.max_error[k],
                "joint {}: {rfcdm} {} vs {rdm} {}",
                k + 1,
                b.max_error[k],
                a.max_error[k]
            );
        }
    }
    // the loops stay closed in the prototype (target below 1e-4 rad)
    assert!(
        v.vpm.summary.max_coupling_residual < 1e-4,
        "{}",
        v.vpm.summary.max_coupling_residual
    );
    v
}

#[test]
fn energy_optimal_beats_poly7_and_trapezoid_and_the_methods_agree() {
    let scn = Scenario::from_file(&repo("scenarios/energy_optimal_vs_poly7.toml")).unwrap();
    let ExperimentConfig::EnergyComparison(cfg) = &scn.experiment else {
        panic!("an energy comparison")
    };
    let v = energy_comparison::run(cfg, &scn.load_robot().unwrap(), &Silent).unwrap();
    assert!(v.bounds.all_hold, "{:?}", v.bounds);
    let j: Vec<f64> = v.metrics.iter().map(|m| m.j).collect();
    assert!(
        j[2] < j[0] && j[2] < j[1],
        "J poly7 {} trapezoid {} optimal {}",
        j[0],
        j[1],
        j[2]
    );
    assert!(v.planner.boundary_residual < 1e-9);
    assert!(v.planner.check_difference_percent.unwrap() < 0.5);
    assert!(v.metrics[2].within_limits);
    // J of the played trajectory, recomputed from its 1 ms samples (trapezoidal rule,
    // quintic-Hermite interpolation), matches what the planner reports from its
    // Gauss-Legendre quadrature of the exact basis trajectory
    let rel = (v.metrics[2].j - v.planner.j).abs() / v.planner.j;
    assert!(rel < 1e-4, "{} vs {}", v.metrics[2].j, v.planner.j);
    assert_eq!(v.trials.len(), 10);
}

fn validate(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_validate"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn write_variant(name: &str, edit: impl Fn(String) -> String) -> std::path::PathBuf {
    write_variant_of("door_velocity", name, edit)
}

fn write_variant_of(base: &str, name: &str, edit: impl Fn(String) -> String) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("pe-test-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(repo(&format!("scenarios/{base}.toml"))).unwrap();
    let text = text.replace(
        "../robots/",
        &format!("{}/robots/", env!("CARGO_MANIFEST_DIR")),
    );
    let p = dir.join("scenario.toml");
    std::fs::write(&p, edit(text)).unwrap();
    p
}

#[test]
fn bad_scenarios_exit_2_naming_file_key_and_line() {
    // unknown key
    let p = write_variant("unknown", |t| {
        t.replace("settle = 0.3", "settle = 0.3\nsetle = 1.0")
    });
    let (code, _, err) = validate(&[p.to_str().unwrap(), "--no-rrd", "-q"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("scenario.toml") && err.contains("setle") && err.contains("line"),
        "{err}"
    );
    // non-positive duration: file, key and line
    let p = write_variant("duration", |t| {
        t.replace("duration = 1.5", "duration = -1.5")
    });
    let (code, _, err) = validate(&[p.to_str().unwrap(), "-q"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("trajectory.duration") && err.contains("scenario.toml:"),
        "{err}"
    );
    // unreachable goal: names the point
    let p = write_variant("unreachable", |t| {
        t.replace("point = [1.5, 0.0, 0.2]", "point = [4.5, 0.0, 0.2]")
    });
    let (code, _, err) = validate(&[p.to_str().unwrap(), "-q"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("4.5000")
            && err.contains("unreachable")
            && err.contains("trajectory.goal.point"),
        "{err}"
    );
    // theta4 and the box's yaw both given: names the key
    let p = write_variant("yaw_and_theta4", |t| {
        t.replace(
            "goal = { point = [1.5, 0.0, 0.2], theta4 = 0.0 }",
            "goal = { point = [1.5, 0.0, 0.2], theta4 = 0.0, yaw = 0.1 }",
        )
    });
    let (code, _, err) = validate(&[p.to_str().unwrap(), "-q"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("trajectory.goal") && err.contains("yaw") && err.contains("scenario.toml:"),
        "{err}"
    );
    // missing robot file
    let p = write_variant("missing", |t| t.replace("palletizer.urdf", "nope.urdf"));
    let (code, _, err) = validate(&[p.to_str().unwrap(), "-q"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("nope.urdf") && err.contains("robot.urdf"),
        "{err}"
    );
}

#[test]
fn a_violated_bound_exits_1_and_outputs_are_complete() {
    let p = write_variant("tight", |t| {
        t.replace("bound = [6.63, 28.6, 17.3]", "bound = [0.1, 28.6, 17.3]")
    });
    let out = p.parent().unwrap().join("out");
    let (code, stdout, err) = validate(&[
        p.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--no-rrd",
        "-q",
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(stdout.contains("VIOLATED"));
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    for col in [
        "t",
        "theta1",
        "ddtheta3",
        "q_joint2",
        "tau_rdm_1",
        "tm_rfcdm_3",
        "tau_vpm_2",
        "tm_vpm_1",
        "theta_vpm_3",
    ] {
        assert!(header.contains(&col), "missing column {col}");
    }
    // 1.5 s + 0.3 s settle at 1 ms: 1801 rows plus the header
    assert_eq!(csv.lines().count(), 1802);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(json["all_bounds_hold"], false);
    assert_eq!(json["scenario"], "door_velocity");
    // the summary states the prototype's regularisation (the shipped robot's massless
    // pivot is regularised, and the armature's effect compensated)
    assert_eq!(json["vpm"]["notes"]["compensation"], "applied", "{json}");
    // each comparison says what it is: the RFCDM on the URDF core is a self-check
    for m in json["models"].as_array().unwrap() {
        let want = match (m["kind"].as_str().unwrap(), m["core"].as_str().unwrap()) {
            ("rfcdm", "urdf") => "self_check",
            ("rfcdm", "paper") => "paper_analogue",
            _ => "rigid",
        };
        assert_eq!(m["comparison"], want, "{m}");
    }
    assert!(stdout.contains("SELF-CHECK"), "{stdout}");
    assert!(json["vpm"]["notes"]["armature_kg_m2"].as_f64().unwrap() > 0.0);
    // no temporary files left behind
    for e in std::fs::read_dir(&out).unwrap() {
        let name = e.unwrap().file_name().into_string().unwrap();
        assert!(!name.contains("partial"), "{name}");
    }
}

#[test]
fn keys_of_another_kind_are_errors_not_ignored() {
    let run = |base: &str, name: &str, extra: &str| {
        let extra = extra.to_string();
        let p = write_variant_of(base, name, move |t| format!("{t}\n{extra}\n"));
        validate(&[p.to_str().unwrap(), "--no-rrd", "-q"])
    };
    // a section of the torque validation in an energy comparison
    let (code, _, err) = run(
        "energy_optimal_vs_poly7",
        "model-in-ec",
        "[[model]]\nname = \"rdm\"\nkind = \"rdm\"\ncore = \"urdf\"",
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("model") && err.contains("scenario.toml"),
        "{err}"
    );
    // a planning key of the energy comparison in a pick-point search: named with its line
    let p = write_variant_of("pick_point_search", "method-in-pp", |t| {
        t.replace("basis = 8", "basis = 8\nmethod = \"indirect\"")
    });
    let line = std::fs::read_to_string(&p)
        .unwrap()
        .lines()
        .position(|l| l.starts_with("method = "))
        .unwrap()
        + 1;
    let (code, _, err) = validate(&[p.to_str().unwrap(), "--no-rrd", "-q"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("planning.method") && err.contains(&format!("scenario.toml:{line}:")),
        "{err}"
    );
    // the position loop's gains in a pick-point search (it always uses its own)
    let p = write_variant_of("pick_point_search", "kp-in-pp", |t| {
        t.replace(
            "friction = true",
            "friction = true\nkp = [1.0, 1.0, 1.0, 1.0]",
        )
    });
    let (code, _, err) = validate(&[p.to_str().unwrap(), "--no-rrd", "-q"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("simulation.kp") && err.contains("scenario.toml:"),
        "{err}"
    );
    // a negative basis in a pick-point search (was a panic)
    let p = write_variant_of("pick_point_search", "basis-in-pp", |t| {
        t.replace("basis = 8", "basis = -1")
    });
    let (code, _, err) = validate(&[p.to_str().unwrap(), "--no-rrd", "-q"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("planning.basis") && err.contains("scenario.toml:"),
        "{err}"
    );
}

/// Run `validate` with the pause hook at `stage`, send SIGINT once it is paused there,
/// and return its exit code and stderr.
fn interrupt_at(stage: &str, args: &[&str]) -> (i32, String) {
    use std::io::{BufRead, BufReader};
    let mut child = Command::new(env!("CARGO_BIN_EXE_validate"))
        .args(args)
        .env("PALLETIZER_ENERGY_PAUSE_AT", stage)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut text = String::new();
    loop {
        let mut line = String::new();
        // a run that ends without reaching the stage closes stderr: the test fails below
        if err.read_line(&mut line).unwrap() == 0 {
            break;
        }
        text.push_str(&line);
        if line.contains(&format!("paused at stage '{stage}'")) {
            let ok = Command::new("kill")
                .args(["-INT", &child.id().to_string()])
                .status()
                .unwrap();
            assert!(ok.success());
            break;
        }
    }
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut err, &mut rest).unwrap();
    text.push_str(&rest);
    let code = child.wait().unwrap().code().unwrap_or(-1);
    assert!(
        text.contains("paused at stage"),
        "never reached '{stage}':\n{text}"
    );
    (code, text)
}

#[test]
fn ctrl_c_in_a_late_search_stage_leaves_only_partial_names() {
    let out = std::env::temp_dir().join(format!("pe-int-pp-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let scn = repo("tests/data/pick_point_small.toml");
    let args = [scn.to_str().unwrap(), "--out", out.to_str().unwrap(), "-q"];
    // a complete run first: its files must not survive under their names
    let (code, _, err) = validate(&args);
    assert_eq!(code, 0, "{err}");
    for stage in ["refinement", "whole stack"] {
        let (code, err) = interrupt_at(stage, &args);
        assert_eq!(code, 130, "{stage}: {err}");
        let names: Vec<String> = std::fs::read_dir(&out)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        for n in ["pick_points.partial.csv", "summary.partial.json"] {
            assert!(names.iter().any(|x| x == n), "{stage}: {names:?}");
        }
        for n in ["pick_points.csv", "summary.json", "pick_point_small.rrd"] {
            assert!(
                !names.iter().any(|x| x == n),
                "{stage}: stale {n} in {names:?}"
            );
        }
        assert!(
            !names.iter().any(|x| x.starts_with(".partial")),
            "{names:?}"
        );
        let json = std::fs::read_to_string(out.join("summary.partial.json")).unwrap();
        assert!(json.contains("\"interrupted\": true"), "{json}");
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn ctrl_c_in_the_rfcdm_stage_writes_nothing_and_a_new_set_replaces_the_old() {
    let out = std::env::temp_dir().join(format!("pe-int-tv-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let scn = repo("scenarios/door_velocity.toml");
    let args = [scn.to_str().unwrap(), "--out", out.to_str().unwrap(), "-q"];
    let (code, err) = interrupt_at("model rfcdm", &args);
    assert_eq!(code, 130, "{err}");
    assert!(err.contains("nothing written"), "{err}");
    assert!(
        !out.join("timeseries.csv").exists() && !out.join("summary.json").exists(),
        "an interrupted run wrote outputs"
    );
    // with a recording, then without: the earlier .rrd does not survive --no-rrd
    let (code, _, err) = validate(&args);
    assert_eq!(code, 0, "{err}");
    assert!(out.join("door_velocity.rrd").exists());
    let no_rrd = [args[0], args[1], args[2], args[3], "--no-rrd"];
    let (code, _, err) = validate(&no_rrd);
    assert_eq!(code, 0, "{err}");
    assert!(out.join("timeseries.csv").exists() && out.join("summary.json").exists());
    assert!(!out.join("door_velocity.rrd").exists(), "stale recording");
    let _ = std::fs::remove_dir_all(&out);
}

/// Ctrl-C inside the last model's RFCDM integration: no stage check follows it (the
/// models are checked before each begins), so only the integration's own poll of the
/// stop request stops it; without that poll the run would finish and write its outputs.
#[test]
fn ctrl_c_inside_the_last_rfcdm_integration_stops_it() {
    let out = std::env::temp_dir().join(format!("pe-int-rf-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let scn = repo("scenarios/door_velocity.toml");
    let args = [scn.to_str().unwrap(), "--out", out.to_str().unwrap(), "-q"];
    let (code, err) = interrupt_at("model rfcdm_paper", &args);
    assert_eq!(code, 130, "{err}");
    assert!(err.contains("nothing written"), "{err}");
    assert!(
        !out.join("timeseries.csv").exists() && !out.join("summary.json").exists(),
        "an interrupted run wrote outputs"
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn out_of_range_values_exit_2_naming_file_key_and_line() {
    // (base scenario, line to replace, replacement, key the error must name)
    let cases = [
        (
            "energy_optimal_vs_poly7",
            "duration = 1.0",
            "duration = 1e9",
            "task.duration",
        ),
        (
            "energy_optimal_vs_poly7",
            "duration = 1.0",
            "duration = 1e300",
            "task.duration",
        ),
        (
            "energy_optimal_vs_poly7",
            "min_reduction_j = 45.0",
            "min_reduction_j = nan",
            "bounds.min_reduction_j",
        ),
        (
            "pick_point_search",
            "jerk_penalty = 1e-2",
            "jerk_penalty = 0",
            "planning.jerk_penalty",
        ),
        (
            "pick_point_search",
            "jerk_penalty = 1e-2",
            "jerk_penalty = nan",
            "planning.jerk_penalty",
        ),
        (
            "pick_point_search",
            "basis = 8",
            "basis = 0",
            "planning.basis",
        ),
        (
            "pick_point_search",
            "d_min = 1.0",
            "d_min = 1e9",
            "search.d_min",
        ),
        // the whole-stack comparison at a 10 us output period: 2 x 63 tasks of up to
        // (1 m + the stack's half diagonal 1.020 m) / 1.5 m/s + 0.1 s settle (182.3 s),
        // 1.82e7 samples x 6 substeps = 1.09e8 > 1e8 steps
        (
            "pick_point_search",
            "friction = true",
            "friction = true\noutput_dt = 1e-5\nsubsteps = 6",
            "search.mean_speed",
        ),
        (
            "pick_point_search",
            "elevations = 100",
            "elevations = 2000",
            "search.elevations",
        ),
        (
            "door_velocity",
            "output_dt = 0.001",
            "output_dt = 1e-9",
            "simulation.output_dt",
        ),
        (
            "door_velocity",
            "duration = 1.5",
            "duration = 4000.0",
            "trajectory.duration",
        ),
    ];
    for (i, (base, from, to, key)) in cases.iter().enumerate() {
        let p = write_variant_of(base, &format!("range-{i}"), |t| {
            assert!(t.contains(from), "{base} has no '{from}'");
            t.replacen(from, to, 1)
        });
        let (code, _, err) = validate(&[p.to_str().unwrap(), "--no-rrd", "-q"]);
        assert_eq!(code, 2, "{to}: {err}");
        assert!(
            err.contains(key) && err.contains("scenario.toml:"),
            "{to}: {err}"
        );
    }
}

#[test]
fn a_sharded_search_merged_through_the_cli_equals_one_run() {
    let dir = std::env::temp_dir().join(format!("pe-shards-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let scn = repo("tests/data/pick_point_small.toml");
    let s = scn.to_str().unwrap();
    let out = |n: &str| dir.join(n).to_str().unwrap().to_string();
    // one run, with --json on stdout
    let (code, stdout, err) = validate(&[s, "--out", &out("one"), "--no-rrd", "-q", "--json"]);
    assert_eq!(code, 0, "{err}");
    let json: serde_json::Value = serde_json::from_str(&stdout).expect("--json prints the summary");
    assert_eq!(json["scenario"], "pick_point_small");
    assert!(json["refined"]["j_s"].as_f64().unwrap() > 0.0, "{json}");
    assert!(
        json["comparison"]["optimal_ea_positive"].as_f64().is_some(),
        "{json}"
    );
    // two shards, then the merge: the same candidates bit for bit, the same optimum
    for k in ["1/2", "2/2"] {
        let o = out(&format!("shard-{}", &k[..1]));
        let (code, _, err) = validate(&[s, "--shard", k, "--out", &o, "--no-rrd", "-q"]);
        assert_eq!(code, 0, "{k}: {err}");
    }
    let (code, stdout, err) = validate(&[
        s,
        "--merge",
        &out("shard-1"),
        &out("shard-2"),
        "--out",
        &out("merged"),
        "--no-rrd",
        "-q",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let a = std::fs::read(dir.join("one/pick_points.csv")).unwrap();
    let b = std::fs::read(dir.join("merged/pick_points.csv")).unwrap();
    assert!(a == b, "merged pick_points.csv differs from one run");
    let merged: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(merged["refined"], json["refined"]);
    assert_eq!(merged["comparison"], json["comparison"]);
    // a bad shard is refused
    let (code, _, err) = validate(&[s, "--shard", "3/2", "--out", &out("bad"), "-q"]);
    assert_eq!(code, 2, "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A drive file with a bad electrical or bus value stops `validate` with exit 2 and a
/// message naming the drive file, the key and its line (issue 10's list).
#[test]
fn bad_drive_electrics_exit_2_naming_file_and_key() {
    let shipped = std::fs::read_to_string(repo("robots/palletizer.drives.toml")).unwrap();
    for (name, from, to, key) in [
        (
            "kt",
            "torque_constant = 1.85",
            "torque_constant = -1.85",
            "joint1.torque_constant",
        ),
        (
            "r",
            "winding_resistance = 0.12",
            "winding_resistance = 0.0",
            "joint1.winding_resistance",
        ),
        (
            "eff",
            "supply_efficiency = 0.97",
            "supply_efficiency = 1.5",
            "bus.supply_efficiency",
        ),
        (
            "policy",
            "regeneration = \"brake_resistor\"",
            "regeneration = \"flywheel\"",
            "bus.regeneration",
        ),
    ] {
        let dir =
            std::env::temp_dir().join(format!("pe-test-{}-drives-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        assert!(shipped.contains(from), "{from}");
        let bad = dir.join("bad.drives.toml");
        std::fs::write(&bad, shipped.replace(from, to)).unwrap();
        let line = shipped[..shipped.find(from).unwrap()].matches('\n').count() + 1;
        let p = write_variant(&format!("drives-{name}"), |t| {
            t.replace(
                &format!(
                    "{}/robots/palletizer.drives.toml",
                    env!("CARGO_MANIFEST_DIR")
                ),
                bad.to_str().unwrap(),
            )
        });
        let (code, _, err) = validate(&[
            p.to_str().unwrap(),
            "--out",
            dir.join("out").to_str().unwrap(),
        ]);
        assert_eq!(code, 2, "{name}: {err}");
        assert!(
            err.contains(&format!("bad.drives.toml:{line}")) && err.contains(key),
            "{name}: {err}"
        );
    }
}

/// A scenario in a fresh directory (paths to the shipped robot made absolute).
fn scenario_in(name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("pe-test-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = text.replace(
        "../robots/",
        &format!("{}/robots/", env!("CARGO_MANIFEST_DIR")),
    );
    let p = dir.join("scenario.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// Column `name` of a CSV text.
fn column(csv: &str, name: &str) -> Vec<f64> {
    let mut lines = csv.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let k = head
        .iter()
        .position(|h| *h == name)
        .unwrap_or_else(|| panic!("{name}"));
    lines
        .map(|l| l.split(',').nth(k).unwrap().parse().unwrap())
        .collect()
}

const FILE_TV: &str = r#"name = "played"
kind = "torque_validation"
[robot]
urdf = "../robots/palletizer.urdf"
drives = "../robots/palletizer.drives.toml"
[trajectory]
profile = "file"
file = "FILE"
[simulation]
output_dt = 0.001
settle = 0.2
friction = true
mode = "position_loop"
[[model]]
name = "rdm"
kind = "rdm"
core = "urdf"
"#;

/// The round trip of the issue: the energy comparison's energy-optimal plan, exported
/// by `--export-trajectory` (CSV and JSON), played back as a file through the same
/// prototype and drive mode (position loop, friction on, 0.2 s settle): the prototype's
/// motor torques equal the original run's within 0.5 % of their peak per joint
/// (measured: about 1e-10 %, as the export samples the optimum's own quintic Hermite
/// at 1 ms with exact velocities and accelerations). J and E of the played file
/// (rigid RNEA, trapezoidal rule) equal the energy comparison's (the planning model's
/// `energy_metrics`) within 1e-6 relative.
#[test]
fn an_exported_energy_optimal_plan_plays_back_with_the_same_torques() {
    let ec = write_variant_of("energy_optimal_vs_poly7", "rt-ec", |t| {
        t.replace("count = 10", "count = 0")
            .replace("min_reduction_trials = 35.0", "")
    });
    let dir = ec.parent().unwrap();
    let exp = dir.join("export");
    let out = dir.join("out");
    let (code, _, err) = validate(&[
        ec.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--export-trajectory",
        exp.to_str().unwrap(),
        "--no-rrd",
        "-q",
    ]);
    assert_eq!(code, 0, "{err}");
    for n in ["poly7", "trapezoid", "energy_optimal"] {
        for ext in ["csv", "json"] {
            assert!(exp.join(format!("{n}.{ext}")).is_file(), "{n}.{ext}: {err}");
        }
    }
    let original = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let opt = &summary["trajectories"][2];
    assert_eq!(opt["name"], "energy_optimal");
    for ext in ["csv", "json"] {
        let file = exp.join(format!("energy_optimal.{ext}"));
        let tv = scenario_in(
            &format!("rt-tv-{ext}"),
            &FILE_TV.replace("FILE", file.to_str().unwrap()),
        );
        let tv_out = tv.parent().unwrap().join("out");
        let (code, _, err) = validate(&[
            tv.to_str().unwrap(),
            "--out",
            tv_out.to_str().unwrap(),
            "--no-rrd",
            "-q",
        ]);
        assert_eq!(code, 0, "{err}");
        let played = std::fs::read_to_string(tv_out.join("timeseries.csv")).unwrap();
        for k in 1..=3 {
            let a = column(&original, &format!("tm_vpm_{k}_energy_optimal"));
            let b = column(&played, &format!("tm_vpm_{k}"));
            assert_eq!(a.len(), b.len());
            let peak = a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            let d = a
                .iter()
                .zip(&b)
                .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
            assert!(d <= 0.005 * peak, "{ext} joint {k}: {d} of peak {peak}");
        }
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(tv_out.join("summary.json")).unwrap())
                .unwrap();
        let e = &s["trajectory"]["energy"];
        for (key, theirs) in [("j", &opt["j"]), ("e", &opt["e"])] {
            let (x, y) = (e[key].as_f64().unwrap(), theirs.as_f64().unwrap());
            assert!((x - y).abs() <= 1e-6 * y, "{key}: {x} vs {y}");
        }
        assert_eq!(s["trajectory"]["file"]["interpolation"], "quintic_hermite");
    }
}

/// A log that starts moving plays, and the report says it started in motion; a file
/// whose speed exceeds a limit plays, with the excess reported (joint, time, value).
#[test]
fn files_that_start_moving_play_and_limits_are_reported_not_refused() {
    let dir = std::env::temp_dir().join(format!("pe-test-{}-moving", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // joint 1 moves at 0.5 rad/s from the first sample
    let mut moving = String::from("t,theta1,theta2,theta3,theta4\n");
    let mut fast = moving.clone();
    for i in 0..=100 {
        let t = i as f64 * 0.01;
        moving.push_str(&format!("{t},{},1.2,2.9,0\n", 0.5 * t));
        // at rest at both ends, 1 - cos: peak speed pi * 2.6 / 2 = 4.1 rad/s on joint 1
        let s = 0.5 * (1.0 - (std::f64::consts::PI * t).cos());
        fast.push_str(&format!("{t},{},1.2,2.9,0\n", -1.3 + 2.6 * s));
    }
    for (name, text) in [("moving.csv", &moving), ("fast.csv", &fast)] {
        std::fs::write(dir.join(name), text).unwrap();
    }
    let play = |name: &str| {
        let p = scenario_in(
            &format!("play-{name}"),
            &FILE_TV.replace("FILE", dir.join(name).to_str().unwrap()),
        );
        let out = p.parent().unwrap().join("out");
        let r = validate(&[
            p.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--no-rrd",
            "-q",
        ]);
        (r, out)
    };
    let ((code, text, err), out) = play("moving.csv");
    assert_eq!(code, 0, "{err}");
    assert!(
        text.contains("starts in motion (joint1 at 0.5000 rad/s)"),
        "{text}"
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["trajectory"]["file"]["starts_moving"], true);
    let ((code, text, err), out) = play("fast.csv");
    assert_eq!(code, 0, "{err}");
    assert!(
        text.contains("limits exceeded") && text.contains("speed joint1"),
        "{text}"
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let ex = s["trajectory"]["limits_exceeded"].as_array().unwrap();
    let e = ex
        .iter()
        .find(|e| e["kind"] == "speed" && e["joint"] == "joint1")
        .unwrap();
    assert!((e["time"].as_f64().unwrap() - 0.5).abs() < 0.011, "{e}");
    assert!(e["value"].as_f64().unwrap() > 4.0, "{e}");
}

/// The keys of a played file and of `[measured]` are checked where they are read:
/// exit 2 naming the file, key and line (or the data file's line and column).
#[test]
fn file_and_measured_keys_exit_2_naming_file_key_and_line() {
    let measured = repo("scenarios/data/door_velocity_measured_SYNTHETIC.csv");
    let cases: Vec<(&str, Box<dyn Fn(String) -> String>, Vec<&str>)> = vec![
        (
            "nofile",
            Box::new(|t: String| t.replace("profile = \"trapezoid\"", "profile = \"file\"")),
            vec!["trajectory.file", "scenario.toml:", "needs file"],
        ),
        (
            "withstart",
            Box::new(|t: String| {
                t.replace(
                    "profile = \"trapezoid\"",
                    "profile = \"file\"\nfile = \"../Cargo.toml\"",
                )
            }),
            vec!["trajectory.file", ".csv"],
        ),
        (
            "stray",
            Box::new(|t: String| {
                t.replace(
                    "accel_fraction = 0.25",
                    "accel_fraction = 0.25\nfile = \"x.csv\"",
                )
            }),
            vec!["trajectory.file", "profile = \"file\""],
        ),
        (
            "missingdata",
            Box::new(|t: String| format!("{t}\n[measured]\nfile = \"nope.csv\"\n")),
            vec!["measured.file", "does not exist", "scenario.toml:"],
        ),
        (
            "noduration",
            Box::new(|t: String| t.replace("duration = 1.5", "")),
            vec!["trajectory.duration", "needs start, goal and duration"],
        ),
    ];
    for (name, edit, words) in cases {
        let p = write_variant(name, edit);
        let (code, _, err) = validate(&[p.to_str().unwrap(), "--no-rrd", "-q"]);
        assert_eq!(code, 2, "{name}: {err}");
        for w in words {
            assert!(err.contains(w), "{name}: '{w}' not in {err}");
        }
    }
    // a file profile with start given too: the start's key and line
    let p = write_variant("both", |t| {
        t.replace(
            "profile = \"trapezoid\"",
            &format!("profile = \"file\"\nfile = \"{}\"", measured.display()),
        )
    });
    let (code, _, err) = validate(&[p.to_str().unwrap(), "--no-rrd", "-q"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("trajectory.start") && err.contains("remove this key"),
        "{err}"
    );
    // a measured file that does not overlap the run: its file, line and column
    let late = std::env::temp_dir().join(format!("pe-test-{}-late.csv", std::process::id()));
    std::fs::write(&late, "t,tau1\n10,1\n11,1\n").unwrap();
    let p = write_variant("late", |t| {
        format!("{t}\n[measured]\nfile = \"{}\"\n", late.display())
    });
    let (code, _, err) = validate(&[p.to_str().unwrap(), "--no-rrd", "-q"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("late.csv:2:1:") && err.contains("do not overlap"),
        "{err}"
    );
}

/// The trapezoid of door_velocity, whose acceleration jumps between samples, exported
/// and played back as a file (quintic Hermite across the jumps) in the same drive mode
/// (prescribed motor): the prototype's reducer torques equal the original run's within
/// 0.5 % of their peak per joint (measured 1.3e-3 / 5.8e-4 / 1.1e-3 %). Unlike the
/// energy-optimal round trip, whose export lands on the optimum's own 1 ms knots, this
/// one resamples a trajectory that is not piecewise quintic.
#[test]
fn an_exported_trapezoid_plays_back_with_the_same_reducer_torques() {
    let p = write_variant("rt-trapezoid", |t| t);
    let dir = p.parent().unwrap();
    let (exp, out) = (dir.join("export"), dir.join("out"));
    let (code, _, err) = validate(&[
        p.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--export-trajectory",
        exp.to_str().unwrap(),
        "--no-rrd",
        "-q",
    ]);
    assert_eq!(code, 0, "{err}");
    let file = exp.join("trapezoid.csv");
    let played = write_variant("rt-trapezoid-file", |t| {
        let a = t.find("[trajectory]").unwrap();
        let b = t.find("[simulation]").unwrap();
        format!(
            "{}[trajectory]\nprofile = \"file\"\nfile = \"{}\"\n\n{}",
            &t[..a],
            file.display(),
            &t[b..]
        )
    });
    let out2 = played.parent().unwrap().join("out");
    let (code, _, err) = validate(&[
        played.to_str().unwrap(),
        "--out",
        out2.to_str().unwrap(),
        "--no-rrd",
        "-q",
    ]);
    assert_eq!(code, 0, "{err}");
    let a = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let b = std::fs::read_to_string(out2.join("timeseries.csv")).unwrap();
    for k in 1..=3 {
        let (x, y) = (
            column(&a, &format!("tau_vpm_{k}")),
            column(&b, &format!("tau_vpm_{k}")),
        );
        assert_eq!(x.len(), y.len());
        let peak = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let d = x
            .iter()
            .zip(&y)
            .fold(0.0f64, |m, (u, v)| m.max((u - v).abs()));
        assert!(d <= 0.005 * peak, "joint {k}: {d} of peak {peak}");
    }
}

/// The position loop's feedforward is selectable. On door_velocity's trapezoid, whose
/// acceleration steps, the inverse RFCDM's feedforward (which needs the plan's 4th
/// derivative) demands torque spikes at every step: the loop saturates, the report says
/// when, and the run exits 1 on the bounds measured with the rigid feedforward; with none
/// (PD only) it still runs. An energy comparison takes the key as well.
#[test]
fn feedforward_is_selectable_and_an_rfcdm_feedforward_on_a_trapezoid_saturates() {
    for (ff, code_expected) in [("none", None), ("rfcdm", Some(1))] {
        let p = write_variant_of("door_velocity_servo", &format!("ff-{ff}"), |t| {
            t.replace(
                "mode = \"position_loop\"",
                &format!("mode = \"position_loop\"\nfeedforward = \"{ff}\""),
            )
        });
        let out = p.parent().unwrap().join("out");
        let (code, text, err) = validate(&[
            p.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--no-rrd",
        ]);
        assert!(code == 0 || code == 1, "{ff}: {err}");
        if let Some(c) = code_expected {
            assert_eq!(code, c, "{ff}: {text}");
            assert!(
                text.contains("saturation: joint1 from t = 0.374 s"),
                "{ff}: {text}"
            );
        }
    }
    // an energy comparison takes it too, plays every trajectory with it and says so
    let p = write_variant_of("energy_optimal_vs_poly7", "ff-ec", |t| {
        t.replace("friction = true", "friction = true\nfeedforward = \"none\"")
    });
    let out = p.parent().unwrap().join("out");
    let (code, text, err) = validate(&[
        p.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--no-rrd",
    ]);
    assert!(code == 0 || code == 1, "{err}");
    assert!(text.contains("position loop with no feedforward"), "{text}");
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(summary.contains("\"feedforward\": \"none\""), "{summary}");
    // the search's objective is refused there: the comparison plans both objectives
    let p = write_variant_of("energy_optimal_vs_poly7", "obj-ec", |t| {
        t.replace("[planning]", "[planning]\nobjective = \"grid_energy\"")
    });
    let (code, _, err) = validate(&[p.to_str().unwrap(), "--no-rrd"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("planning.objective"), "{err}");
}
