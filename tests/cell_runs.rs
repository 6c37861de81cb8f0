//! The `[cell]` section in runs of `validate`: the shipped door_velocity move is
//! collision-free and reports its clearance; the energy comparison's energy-optimal
//! trajectory through the stack collides, the run exits 1 and says so, at the place and
//! depth an independent collision library measured (issue 11); bad `[cell]` input exits
//! 2 naming file, key and line.

mod common;
use common::rrd::*;
use common::*;
use std::process::Command;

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

fn variant(base: &str, name: &str, edit: impl Fn(String) -> String) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("pe-cell-{}-{name}", std::process::id()));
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

fn summary(out: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

/// The shipped move keeps clear of the floor and the four boxes placed before it until
/// it sets the carried box down: its closest approach is the floor, 0 (resting
/// contact) at the end, where the box stands on its place (tool point, the box's top
/// face, at z = 0.2 m = the box's height: from the layout, not from the code under
/// test); it comes below the safety distance first next to the neighbour (1, 2, 1).
#[test]
fn door_velocity_is_collision_free_and_reports_its_clearance() {
    let out = std::env::temp_dir().join(format!("pe-cell-{}-dv", std::process::id()));
    let (code, stdout, stderr) = validate(&[
        repo("scenarios/door_velocity.toml").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    assert!(stdout.contains("clearance trapezoid: min"), "{stdout}");
    assert!(!stdout.contains("COLLISION"), "{stdout}");
    let s = summary(&out);
    let c = &s["checks"]["clearance"];
    assert_eq!(c["collides"], false);
    let min = c["min_clearance_m"].as_f64().unwrap();
    assert!(min.abs() < 1e-9, "min clearance {min}");
    assert_eq!(c["min_clearance_pair"][0], "payload");
    assert_eq!(c["min_clearance_pair"][1], "floor");
    assert_eq!(c["min_clearance_time_s"], 1.5);
    assert_eq!(c["first_below_safety"]["pair"][1], "stack: box (1, 2, 1)");
    assert!(s["checks"]["limit_hits"].as_array().unwrap().is_empty());
    // the prototype's measured angles are checked too (and hit nothing here)
    assert!((s["checks"]["measured_limit_hits"].as_array().unwrap()).is_empty());
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "clearance_m").unwrap();
    let rows: Vec<f64> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(col).unwrap().parse().unwrap())
        .collect();
    let lowest = rows.iter().copied().fold(f64::INFINITY, f64::min);
    assert_eq!(lowest, min, "the column's minimum is the summary's");
    // the recording: the placed boxes, the closest-points line on every sample, and the
    // clearance series equal to the column
    let (store, _) = read_back(&out.join("door_velocity.rrd"));
    let chunks = chunks_by_entity(&store);
    for p in ["world/boxes/stack", "world/lines/closest_trapezoid"] {
        assert!(chunks.contains_key(&ep(p)), "missing {p}");
    }
    let series = scalars(&chunks[&ep("clearance/trapezoid")], "sim_time");
    assert_eq!(series.len(), rows.len());
    assert!(series.iter().zip(&rows).all(|((_, v), r)| v[0] == *r));
}

/// The earlier Fig. 6 task of energy_optimal_vs_poly7 (conveyor (0, 1.6, 1.0) m to the
/// top face (1.85, 0.35, 1.0) m of box (3, 3, 5), no lift or approach; the shipped
/// scenario now transfers between via points above the pick and the place, see
/// tests/fig6_cell.rs), rebuilt here from the shipped file with its old ends and
/// without the shipped [cell], against layers 1-4 of its stack (36 boxes, no gap): issue 11
/// measured with an independent collision library that the energy-optimal trajectory's
/// carried box penetrates the layer-4 box centred at (1.50, 0.35, 0.70) m by about
/// 6 cm at t = 0.67 s, while poly7 and the trapezoid only touch at the place. That was
/// the plan with theta4 held; with theta4 following theta1 (the box keeps its yaw, the
/// shipped scenario since issue 11 phase 4) and the pivot's 1 kg estimate in the URDF
/// the plan differs a little: measured 4.94 cm at 0.694 s (5.13 cm before the pivot's mass; 6.02 cm
/// at 0.668 s with theta4 held). Here: the same box, 4-7 cm deep, at 0.66-0.70 s; the baselines no deeper than 1 um (resting contact). The run
/// completes, exits 1 and says so.
#[test]
fn a_colliding_energy_comparison_exits_1_and_says_so() {
    let cell = "\n[cell]\nsafety_distance = 0.05\n\n[cell.stack]\nbox_size = [0.35, 0.35, 0.2]\ncounts = [3, 3, 10]\ncenter = [1.5, 0.0, 1.0]\ngap = 0.0\nplaced = 36\n";
    let p = variant("energy_optimal_vs_poly7", "ec", |t| {
        let (a, b) = (t.find("\n[cell]").unwrap(), t.find("\n[bounds]").unwrap());
        let t = format!("{}{}", &t[..a], &t[b..]);
        let ends = |t: &str| {
            (t.lines())
                .filter(|l| l.starts_with("pick = ") || l.starts_with("place = "))
                .map(str::to_string)
                .collect::<Vec<_>>()
        };
        let [pick, place] = <[String; 2]>::try_from(ends(&t)).unwrap();
        t.replace(&pick, "pick = { point = [0.0, 1.6, 1.0], yaw = 0.0 }")
            .replace(&place, "place = { point = [1.85, 0.35, 1.0], yaw = 0.0 }")
            .replace("count = 10", "count = 0")
            + cell
    });
    let out = p.parent().unwrap().join("out");
    let (code, stdout, stderr) = validate(&[
        p.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--no-rrd",
    ]);
    assert_eq!(code, 1, "{stdout}{stderr}");
    assert!(stdout.contains("COLLISION energy_optimal"), "{stdout}");
    assert!(stdout.contains("COLLIDES"), "{stdout}");
    let s = summary(&out);
    assert_eq!(s["collides"], true);
    let checks = s["checks"].as_array().unwrap();
    let by_name = |n: &str| {
        checks
            .iter()
            .find(|c| c["trajectory"] == n)
            .unwrap()
            .clone()
    };
    let opt = by_name("energy_optimal");
    let c = &opt["clearance"];
    let depth = -c["min_clearance_m"].as_f64().unwrap();
    let t = c["min_clearance_time_s"].as_f64().unwrap();
    assert!((0.04..0.07).contains(&depth), "depth {depth}");
    assert!((0.66..0.70).contains(&t), "time {t} (depth {depth})");
    assert_eq!(c["min_clearance_pair"][1], "stack: box (2, 3, 4)");
    for n in ["poly7", "trapezoid"] {
        let b = by_name(n);
        let m = b["clearance"]["min_clearance_m"].as_f64().unwrap();
        assert!(m > -1e-6, "{n}: {m}");
        assert_eq!(b["clearance"]["collides"], false);
    }
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    for n in ["poly7", "trapezoid", "energy_optimal"] {
        assert!(header.contains(&format!("clearance_m_{n}")), "{header}");
    }
}

#[test]
fn bad_cell_input_exits_2_naming_file_key_and_line() {
    let cases: [(&str, &str, &str); 4] = [
        (
            "negative",
            "\n[cell]\nsafety_distance = -0.01\n",
            "cell.safety_distance",
        ),
        (
            "zero_size",
            "\n[cell]\nsafety_distance = 0.05\npallet = { size = [1.2, 0.0, 0.15], center = [1.5, 0.0, 0.075] }\n",
            "cell.pallet.size",
        ),
        (
            "cylinder",
            "\n[cell]\nsafety_distance = 0.05\n\n[[cell.obstacle]]\nname = \"column\"\nradius = -0.2\nlength = 2.0\ncenter = [0.0, -1.5, 1.0]\n",
            "cell.obstacle[0].radius",
        ),
        (
            "counts",
            "\n[cell]\nsafety_distance = 0.05\n\n[cell.stack]\nbox_size = [0.35, 0.35, 0.2]\ncounts = [3, 0, 10]\ncenter = [1.5, 0.0, 1.0]\n",
            "cell.stack.counts",
        ),
    ];
    for (name, cell, key) in cases {
        let p = variant("door_velocity", name, |t| {
            let base = &t[..t.find("\n[cell]").unwrap()];
            format!("{base}{cell}")
        });
        let (code, stdout, stderr) = validate(&[p.to_str().unwrap(), "--no-rrd", "-q"]);
        assert_eq!(code, 2, "{name}: {stdout}{stderr}");
        assert!(stderr.contains(p.to_str().unwrap()), "{name}: {stderr}");
        assert!(stderr.contains(&format!("key '{key}'")), "{name}: {stderr}");
        let line = stderr
            .split(&format!("{}:", p.display()))
            .nth(1)
            .and_then(|r| r.split(':').next())
            .and_then(|l| l.parse::<usize>().ok());
        assert!(line.is_some(), "{name}: no line in {stderr}");
    }
}

/// An obstacle that overlaps the robot at the start pose is bad input: exit 2, naming
/// the obstacle and the link.
#[test]
fn an_obstacle_overlapping_the_start_pose_exits_2() {
    let cell = "\n[cell]\nsafety_distance = 0.05\n\n[[cell.obstacle]]\nname = \"post\"\nsize = [0.3, 0.3, 0.3]\ncenter = [0.3, 1.5, 0.9]\n";
    let p = variant("door_velocity", "overlap", |t| {
        let base = &t[..t.find("\n[cell]").unwrap()];
        format!("{base}{cell}")
    });
    let (code, stdout, stderr) = validate(&[p.to_str().unwrap(), "--no-rrd", "-q"]);
    assert_eq!(code, 2, "{stdout}{stderr}");
    assert!(
        stderr.contains("'post'") && stderr.contains("payload"),
        "{stderr}"
    );
}

/// Joint-limit checks of a played trajectory: a motion built to leave joint 2's upper
/// limit (130 deg) at a known sample, and the parallelogram's combined limit
/// theta3 - theta2 >= 45 deg at another, is reported at those samples, with the count
/// of samples outside.
#[test]
fn limit_hits_are_reported_at_the_right_sample() {
    use palletizer_energy::experiments::clearance::check;
    use palletizer_energy::scenario::Scenario;
    let scn = Scenario::from_file(&repo("scenarios/door_velocity.toml")).unwrap();
    let robot = scn.load_robot().unwrap();
    let t: Vec<f64> = (0..=100).map(|k| k as f64 * 0.01).collect();
    // theta2 from 100 to 140 deg (limit 130 deg: crossed after 75 % of the ramp);
    // theta3 = theta2 + 90 deg - 60 deg * u (theta3 - theta2 = 45 deg at u = 0.75 too,
    // below it after)
    let q: Vec<Vec<f64>> = t
        .iter()
        .map(|&u| {
            let th2 = (100.0 + 40.0 * u).to_radians();
            let th3 = th2 + (90.0 - 60.0 * u).to_radians();
            vec![0.0, th2, th3, 0.0]
        })
        .collect();
    let first_above = |f: &dyn Fn(&Vec<f64>) -> bool| q.iter().position(|x| f(x)).unwrap();
    let k2 = first_above(&|x| x[1] > 130f64.to_radians());
    let kc = first_above(&|x| x[2] - x[1] < 45f64.to_radians());
    let c = check("test", None, &robot, &t, &q).unwrap();
    assert!(c.clearance.is_none());
    let joint2 = c.limit_hits.iter().find(|h| h.limit == "joint2").unwrap();
    assert_eq!(joint2.first_time_s, t[k2]);
    assert_eq!(joint2.samples_outside, q.len() - k2);
    let comb = c
        .limit_hits
        .iter()
        .find(|h| h.limit.starts_with("main parallelogram"))
        .unwrap();
    assert_eq!(comb.first_time_s, t[kc]);
    assert_eq!(c.limit_hits.len(), 2, "{:?}", c.limit_hits);
}

/// Every excursion outside a limit is its own hit (the prototype's measured angles can
/// leave a limit and come back, e.g. overshoot at a stop): joint 1 swung as
/// 3 sin(2 pi u) rad over u in [0, 1] against its URDF limits, read here from the URDF
/// text, leaves the upper limit once and the lower once; the samples of each excursion
/// are counted from the closed form, and the worst value is the sample nearest the peak.
#[test]
fn every_excursion_outside_a_limit_is_reported() {
    use palletizer_energy::experiments::clearance::limit_hits;
    use palletizer_energy::scenario::Scenario;
    let scn = Scenario::from_file(&repo("scenarios/door_velocity.toml")).unwrap();
    let robot = scn.load_robot().unwrap();
    let urdf = std::fs::read_to_string(repo("robots/palletizer.urdf")).unwrap();
    let j1 = &urdf[urdf.find("<joint name=\"joint1\"").unwrap()..];
    let attr = |k: &str| -> f64 {
        let i = j1.find(&format!("{k}=\"")).unwrap() + k.len() + 2;
        j1[i..i + j1[i..].find('"').unwrap()].parse().unwrap()
    };
    let (lo, hi) = (attr("lower"), attr("upper"));
    assert!(hi < 3.0 && lo > -3.0, "joint1 limits [{lo}, {hi}] rad");
    let n = 1000;
    let t: Vec<f64> = (0..=n).map(|k| k as f64 * 1e-3).collect();
    let th = |u: f64| 3.0 * (2.0 * std::f64::consts::PI * u).sin();
    // theta2, theta3 at a pose inside every other limit (door_velocity's start)
    let q: Vec<Vec<f64>> = t.iter().map(|&u| vec![th(u), 1.2, 2.4, 0.0]).collect();
    let hits: Vec<_> = limit_hits(&robot, &t, &q)
        .into_iter()
        .filter(|h| h.limit == "joint1")
        .collect();
    assert_eq!(hits.len(), 2, "{hits:?}");
    let above: Vec<usize> = (0..=n).filter(|&k| th(t[k]) > hi).collect();
    let below: Vec<usize> = (0..=n).filter(|&k| th(t[k]) < lo).collect();
    for (h, ks, peak) in [(&hits[0], &above, 250), (&hits[1], &below, 750)] {
        assert_eq!(h.first_time_s, t[ks[0]]);
        assert_eq!(h.last_time_s, t[*ks.last().unwrap()]);
        assert_eq!(h.samples_outside, ks.len());
        assert_eq!(h.worst_value, th(t[peak]));
        assert_eq!((h.lower, h.upper), (lo, hi));
    }
}

/// The shipped palletizing cycle (issue 11, `scenarios/palletizing_cycle.toml`): every
/// plan keeps the contact rule against the cell as built (no collision: the resting
/// contacts at the pick and place are allowed, nothing penetrates), the vertical
/// segments are vertical at every 1 ms sample to 1e-9 m (the optima's piecewise family
/// and the baselines are both exact lines by construction, the closed-form IK to
/// round-off, about 1e-15 m), the J-optimal plan has the lowest J and the bounds hold.
#[test]
fn the_shipped_palletizing_cycle_is_collision_free_with_vertical_moves() {
    use palletizer_energy::experiments::robot::kinematics;
    use palletizer_energy::experiments::{Silent, energy_comparison};
    use palletizer_energy::scenario::{ExperimentConfig, Scenario};
    let scn = Scenario::from_file(&repo("scenarios/palletizing_cycle.toml")).unwrap();
    let ExperimentConfig::EnergyComparison(cfg) = &scn.experiment else {
        panic!("an energy comparison")
    };
    let robot = scn.load_robot().unwrap();
    let v = energy_comparison::run(cfg, &robot, &Silent).unwrap();
    assert!(!v.collides());
    assert_eq!(v.checks.len(), 4);
    for c in &v.checks {
        let cl = c.clearance.as_ref().expect("the scenario has a cell");
        assert!(
            cl.min_clearance_m >= -1e-6,
            "{}: {} m at {} s",
            c.trajectory,
            cl.min_clearance_m,
            cl.min_clearance_time_s
        );
    }
    // the optima are planned against the rule: their plans keep it at every 1 ms sample
    // (the planner plans against a safety distance raised by twice its path tolerance,
    // `path_clearance::planning_checker`; before that the grid optimum grazed it, 0.0500 m
    // at 0.866 s, payload / box (1, 3, 4), inside the planner's tolerance)
    for c in &v.checks[2..] {
        let cl = c.clearance.as_ref().unwrap();
        assert!(cl.first_below_safety.is_none(), "{}: {cl:?}", c.trajectory);
    }
    assert!(v.bounds.all_hold, "{:?}", v.bounds);
    let j: Vec<f64> = v.metrics.iter().map(|m| m.j).collect();
    assert!(j[2] < j[0] && j[2] < j[1] && j[2] < j[3], "{j:?}");
    let kin = kinematics(&robot).unwrap();
    let (m, tt) = (v.moves.expect("moves"), v.duration);
    for (tr, seg) in v.trajectories.iter().zip(&v.segments) {
        let s = seg.expect("every trajectory has segments");
        assert_vertical(tr.as_ref(), s, &kin, (m.lift, m.approach), tt);
    }
    returns_keep_the_rule(&v, &kin);
}

/// The palletizing cycle's return moves (`energy_comparison::return_moves`): the task's
/// moves mirrored (leave the placed box by the task's approach, come down on the pick by
/// its lift), each keeping the rule in the return's cell. That cell is another one than
/// the task's, and the start pose shows it: the empty gripper rests on the box it has just
/// placed (clearance 0 to box (1, 1, 5): the box is an obstacle now), and the payload
/// link, which at that pose fills box (1, 1, 5) exactly (0.2 m deep), is not checked.
/// The vertical segments as for the tasks.
fn returns_keep_the_rule(
    v: &palletizer_energy::experiments::energy_comparison::EnergyComparison,
    kin: &palletizer_energy::kinematics::PalletizerKinematics,
) {
    let r = v.returns.as_ref().expect("the returns");
    let m = r.moves.expect("the returns have moves");
    let task = v.moves.expect("moves");
    assert_eq!((m.lift, m.approach), (task.approach, task.lift));
    let segs = r.segments.as_ref().expect("segment times");
    assert_eq!((r.checks.len(), segs.len()), (4, 4));
    for ((tr, c), s) in r.trajectories.iter().zip(&r.checks).zip(segs) {
        let cl = c.clearance.as_ref().expect("the scenario has a cell");
        assert!(!cl.collides, "{}: {:?}", c.trajectory, cl.first_collision);
        assert!(cl.min_clearance_m >= -1e-6, "{}: {cl:?}", c.trajectory);
        // the optima keep the rule at every 1 ms sample (as the tasks'; the J-optimal
        // return grazed it before, 0.0500 m at 0.755 s, waist / parallel arm)
        if c.trajectory.ends_with("optimal") {
            assert!(cl.first_below_safety.is_none(), "{}: {cl:?}", c.trajectory);
        }
        assert!(
            c.per_sample[0].abs() <= 1e-6,
            "{}: {}",
            c.trajectory,
            c.per_sample[0]
        );
        assert_eq!(cl.minimum.time_s, 0.0, "{}", c.trajectory);
        assert_eq!(
            cl.minimum.pair,
            ["flange".to_string(), "stack: box (1, 1, 5)".to_string()],
            "{}",
            c.trajectory
        );
        assert_vertical(tr.as_ref(), *s, kin, (m.lift, m.approach), v.duration);
    }
}

/// The vertical segments of `tr` (`s`): at every 1 ms sample up to the end of the first
/// the tool is on the vertical line of its start, from the start of the last on that of
/// its end, to 1e-9 m (both kinds of move are exact lines by construction, the
/// closed-form IK to round-off, about 1e-15 m), and the segments end at their heights
/// `(first, last)` above those ends (to 1e-5 m: the segment times' rounding).
fn assert_vertical(
    tr: &dyn palletizer_energy::experiments::playback::TrajectoryClone,
    s: palletizer_energy::experiments::energy_comparison::SegmentTimes,
    kin: &palletizer_energy::kinematics::PalletizerKinematics,
    (first, last): (f64, f64),
    tt: f64,
) {
    assert!(0.0 < s.lift_end_s && s.lift_end_s < s.approach_start_s && s.approach_start_s < tt);
    let at = |t: f64| kin.tool_position(&tr.at(t).0);
    let (p0, p1) = (at(0.0), at(tt));
    let h = |q: [f64; 3], p: [f64; 3]| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt();
    let n = (tt / 1e-3).round() as usize;
    for k in 0..=n {
        let t = tt * k as f64 / n as f64;
        if t <= s.lift_end_s {
            assert!(h(p0, at(t)) <= 1e-9, "{} first segment at {t}", tr.name());
        }
        if t >= s.approach_start_s {
            assert!(h(p1, at(t)) <= 1e-9, "{} last segment at {t}", tr.name());
        }
    }
    let height = |t: f64, p: [f64; 3]| at(t)[2] - p[2];
    assert!(
        (height(s.lift_end_s, p0) - first).abs() < 1e-5,
        "{}",
        tr.name()
    );
    assert!(
        (height(s.approach_start_s, p1) - last).abs() < 1e-5,
        "{}",
        tr.name()
    );
}

/// Bad palletizing-move keys exit 2 naming the file, the key and its line: a negative
/// lift, a lift without an approach, a zero vertical speed, and moves too long for the
/// duration (the baselines' lift and approach alone take 0.4375 s at 1 m/s).
#[test]
fn bad_move_keys_exit_2_naming_the_key_and_line() {
    let cases: [(&str, &str, &str, &str); 4] = [
        ("lift = 0.1 ", "lift = -0.1 ", "task.lift", "positive"),
        (
            "approach = 0.1 ",
            "# approach = 0.1 ",
            "task",
            "both 'lift' and 'approach'",
        ),
        (
            "vertical_speed = 1.0 ",
            "vertical_speed = 0.0 ",
            "task.vertical_speed",
            "positive",
        ),
        (
            "duration = 1.5",
            "duration = 0.4",
            "task.approach",
            "no time is left",
        ),
    ];
    for (k, (from, to, key, what)) in cases.iter().enumerate() {
        let p = variant("palletizing_cycle", &format!("badmove{k}"), |t| {
            assert!(t.contains(from), "{from}");
            t.replacen(from, to, 1)
        });
        let out = p.parent().unwrap().join("out");
        let (code, _, err) = validate(&[p.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert_eq!(code, 2, "{to}: {err}");
        // "<file>:<line>: key '<key>': ..."
        let at = err.find("scenario.toml:").expect("the file") + "scenario.toml:".len();
        assert!(
            err[at..].starts_with(|c: char| c.is_ascii_digit()),
            "{to}: {err}"
        );
        assert!(
            err.contains(&format!("'{key}'")) && err.contains(what),
            "{to}: {err}"
        );
    }
}
