//! `validate`: run a scenario, print its report, write `timeseries.csv`,
//! `summary.json` and a Rerun recording.
//!
//! ```text
//! cargo run --release --bin validate -- scenarios/door_velocity.toml [--out DIR] [--json] [--no-rrd]
//! ```
//!
//! Exit status: 0 when every regression bound holds, 1 when one is violated, 2 on bad
//! input or a failed run (the message names the file, key and line, or the time and
//! joint of a simulation that diverged), 130 when interrupted (nothing is written).

use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use palletizer_energy::energy_comparison::{self, EnergyComparison};
use palletizer_energy::output::write_atomic;
use palletizer_energy::pick_point;
use palletizer_energy::recording::{
    Quantity, RecordingInput, RobotMotion, Series, Times, write_rrd,
};
use palletizer_energy::report::{
    energy_comparison_csv, energy_comparison_text, pick_point_text, torque_validation_csv,
    torque_validation_text,
};
use palletizer_energy::scenario::{Kind, Scenario};
use palletizer_energy::validation::{self, RunError, TorqueValidation};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

#[derive(Parser, Debug)]
#[command(
    name = "validate",
    about = "Run a palletizer-energy scenario: model torques against the virtual prototype (Fig. 4), energy-optimal planning (Fig. 6, Table 2), pick-point search (Sec. 4)",
    after_help = "Exit status: 0 all bounds hold, 1 a bound is violated, 2 bad input or failed run, 130 interrupted.\nScenario keys: scenarios/README.md. Output columns and units: README.md."
)]
struct Args {
    /// Scenario file (TOML).
    scenario: PathBuf,
    /// Output directory (default: out/<scenario name>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print summary.json to stdout instead of the report table.
    #[arg(long)]
    json: bool,
    /// Do not write the Rerun recording (.rrd).
    #[arg(long)]
    no_rrd: bool,
    /// No progress bar on stderr.
    #[arg(long, short)]
    quiet: bool,
    /// Pick-point search: evaluate only shard K of N of the grid (rows e with
    /// e % N == K - 1), e.g. `--shard 3/8` for a batch job array; combine with --merge.
    #[arg(long, value_name = "K/N")]
    shard: Option<String>,
    /// Pick-point search: merge the pick_points.csv of shard output directories instead
    /// of searching, then refine and compare as a single run would.
    #[arg(long, value_name = "DIR", num_args = 1..)]
    merge: Vec<PathBuf>,
}

fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let (k, n) = s
        .split_once('/')
        .ok_or_else(|| format!("--shard {s}: expected K/N, e.g. 2/8"))?;
    let k: usize = k
        .trim()
        .parse()
        .map_err(|_| format!("--shard {s}: K is not a number"))?;
    let n: usize = n
        .trim()
        .parse()
        .map_err(|_| format!("--shard {s}: N is not a number"))?;
    if n == 0 || k == 0 || k > n {
        return Err(format!("--shard {s}: need 1 <= K <= N"));
    }
    Ok((k - 1, n))
}

fn fail(msg: impl std::fmt::Display) -> ExitCode {
    eprintln!("error: {msg}");
    ExitCode::from(2)
}

fn main() -> ExitCode {
    let args = Args::parse();
    let interrupted = Arc::new(AtomicBool::new(false));
    {
        let flag = interrupted.clone();
        let _ = ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst));
    }
    let scn = match Scenario::from_file(&args.scenario) {
        Ok(s) => s,
        Err(e) => return fail(e),
    };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(scn.name()));
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        let b = ProgressBar::new(1000);
        b.set_style(
            ProgressStyle::with_template("{msg} [{bar:40}] {percent}% eta {eta}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        b
    };
    match scn.raw.kind {
        Kind::TorqueValidation => {
            bar.set_message(format!("{}: virtual prototype", scn.name()));
            let flag = interrupted.clone();
            let mut progress = |f: f64| {
                bar.set_position((f * 1000.0) as u64);
                !flag.load(Ordering::SeqCst)
            };
            let t0 = std::time::Instant::now();
            let res = validation::run(&scn, &mut progress);
            bar.finish_and_clear();
            let v = match res {
                Ok(v) => v,
                Err(RunError::Interrupted) => {
                    eprintln!("interrupted: nothing written");
                    return ExitCode::from(130);
                }
                Err(e) => return fail(e),
            };
            let run_time = t0.elapsed().as_secs_f64();
            let text = torque_validation_text(&v);
            let summary = v.summary();
            let json = match serde_json::to_string_pretty(&summary) {
                Ok(j) => j,
                Err(e) => return fail(format!("summary: {e}")),
            };
            if let Err(e) = write_outputs(&out, &v, &text, &json, &scn, args.no_rrd, run_time) {
                return fail(e);
            }
            if args.json {
                println!("{json}");
            } else {
                print!("{text}");
                println!("outputs: {}", out.display());
            }
            if v.all_pass() {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            }
        }
        Kind::EnergyComparison => {
            let flag = interrupted.clone();
            bar.set_length(1);
            let mut progress = |stage: &str| {
                bar.set_message(format!("{}: {stage}", scn.name()));
                bar.tick();
                !flag.load(Ordering::SeqCst)
            };
            let t0 = std::time::Instant::now();
            let res = energy_comparison::run(&scn, &mut progress);
            bar.finish_and_clear();
            let v = match res {
                Ok(v) => v,
                Err(RunError::Interrupted) => {
                    eprintln!("interrupted: nothing written");
                    return ExitCode::from(130);
                }
                Err(e) => return fail(e),
            };
            let run_time = t0.elapsed().as_secs_f64();
            let text = energy_comparison_text(&v);
            let json = match serde_json::to_string_pretty(&v.summary()) {
                Ok(j) => j,
                Err(e) => return fail(format!("summary: {e}")),
            };
            let csv = match energy_comparison_csv(&v).text() {
                Ok(c) => c,
                Err(e) => return fail(e),
            };
            let files = (|| -> Result<(), String> {
                write_atomic(&out.join("timeseries.csv"), csv.as_bytes())?;
                write_atomic(&out.join("summary.json"), json.as_bytes())?;
                if !args.no_rrd {
                    let setup = scn.load_robot().map_err(|e| e.to_string())?;
                    let t1 = std::time::Instant::now();
                    let input = energy_comparison_recording(&setup.desc, &v, &text);
                    let path = out.join(format!("{}.rrd", v.scenario));
                    write_rrd(&path, &input).map_err(|e| e.to_string())?;
                    eprintln!(
                        "recording {} written in {:.2} s ({:.0} % of the {:.2} s run)",
                        path.display(),
                        t1.elapsed().as_secs_f64(),
                        100.0 * t1.elapsed().as_secs_f64() / run_time.max(1e-9),
                        run_time
                    );
                }
                Ok(())
            })();
            if let Err(e) = files {
                return fail(e);
            }
            if args.json {
                println!("{json}");
            } else {
                print!("{text}");
                println!("outputs: {}", out.display());
            }
            if v.bounds.all_hold {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            }
        }
        Kind::PickPointSearch => {
            let shard = match args.shard.as_deref().map(parse_shard).transpose() {
                Ok(s) => s.unwrap_or((0, 1)),
                Err(e) => return fail(e),
            };
            let merged = if args.merge.is_empty() {
                None
            } else {
                let mut all = Vec::new();
                for d in &args.merge {
                    let p = d.join("pick_points.csv");
                    let text = match std::fs::read_to_string(&p) {
                        Ok(t) => t,
                        Err(e) => return fail(format!("{}: {e}", p.display())),
                    };
                    match pick_point::parse_candidates_csv(&text, &p.display().to_string()) {
                        Ok(c) => all.extend(c),
                        Err(e) => return fail(e),
                    }
                }
                Some(all)
            };
            let grid_len = scn
                .raw
                .search
                .as_ref()
                .map(|s| {
                    pick_point::Grid {
                        elevations: *s.elevations.get_ref() as usize,
                        azimuths: *s.azimuths.get_ref() as usize,
                        d_min: 1.0,
                    }
                    .len()
                })
                .unwrap_or(0);
            let boxes = scn
                .raw
                .stack
                .as_ref()
                .map(|s| s.counts.get_ref().iter().product::<i64>() as u64)
                .unwrap_or(0);
            bar.set_length(grid_len as u64 * boxes / shard.1 as u64);
            bar.set_style(
                ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} task solves, eta {eta}")
                    .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            bar.set_message(format!("{}: search", scn.name()));
            let stop = interrupted.clone();
            let done = |n: usize| bar.inc(n as u64);
            let res = pick_point::run(&scn, shard, merged, &stop, &done);
            bar.finish_and_clear();
            let v = match res {
                Ok(v) => v,
                Err(e) => return fail(e),
            };
            let text = pick_point_text(&v);
            let json = match serde_json::to_string_pretty(&v) {
                Ok(j) => j,
                Err(e) => return fail(format!("summary: {e}")),
            };
            let files = (|| -> Result<(), String> {
                write_atomic(
                    &out.join("pick_points.csv"),
                    pick_point::candidates_csv(&v.candidates).as_bytes(),
                )?;
                write_atomic(&out.join("summary.json"), json.as_bytes())?;
                if !args.no_rrd && v.complete() {
                    let setup = scn.load_robot().map_err(|e| e.to_string())?;
                    let input = pick_point_recording(&setup, &v, &text);
                    let path = out.join(format!("{}.rrd", v.scenario));
                    write_rrd(&path, &input).map_err(|e| e.to_string())?;
                }
                Ok(())
            })();
            if let Err(e) = files {
                return fail(e);
            }
            if args.json {
                println!("{json}");
            } else {
                print!("{text}");
                println!("outputs: {}", out.display());
            }
            if v.interrupted {
                eprintln!(
                    "interrupted: the complete rows are in {}",
                    out.join("pick_points.csv").display()
                );
                return ExitCode::from(130);
            }
            ExitCode::SUCCESS
        }
    }
}

fn write_outputs(
    out: &Path,
    v: &TorqueValidation,
    text: &str,
    json: &str,
    scn: &Scenario,
    no_rrd: bool,
    run_time: f64,
) -> Result<(), String> {
    let csv = torque_validation_csv(v).text()?;
    write_atomic(&out.join("timeseries.csv"), csv.as_bytes())?;
    write_atomic(&out.join("summary.json"), json.as_bytes())?;
    if !no_rrd {
        let setup = scn.load_robot().map_err(|e| e.to_string())?;
        let t0 = std::time::Instant::now();
        let input = torque_validation_recording(&setup.desc, v, text);
        let path = out.join(format!("{}.rrd", v.scenario));
        write_rrd(&path, &input).map_err(|e| e.to_string())?;
        eprintln!(
            "recording {} written in {:.2} s ({:.0} % of the {:.2} s run)",
            path.display(),
            t0.elapsed().as_secs_f64(),
            100.0 * t0.elapsed().as_secs_f64() / run_time.max(1e-9),
            run_time
        );
    }
    Ok(())
}

fn torque_validation_recording<'a>(
    desc: &'a palletizer_energy::description::Description,
    v: &TorqueValidation,
    text: &str,
) -> RecordingInput<'a> {
    let mut input = RecordingInput::new(desc, v.scenario.clone());
    input.summary = text.to_string();
    let times = || Times::Seconds(v.t.clone());
    input
        .robots
        .push(RobotMotion::new("plan", times(), v.plan_q.clone()).with_tool_path("tcp"));
    let measured: Vec<Vec<f64>> = v.vpm.samples.iter().map(|s| s.theta_l.clone()).collect();
    input.robots.push(
        RobotMotion::new("vpm", times(), measured)
            .ghost()
            .with_tool_path("tcp"),
    );
    let n = v.active_names.len().min(4);
    let t_end = *v.t.last().unwrap_or(&0.0);
    for k in 0..n {
        let col = |rows: &Vec<Vec<f64>>| rows.iter().map(|r| r[k]).collect::<Vec<f64>>();
        input.series.push(Series::joint(
            k,
            Quantity::Angle,
            "plan",
            times(),
            col(&v.plan_q),
        ));
        input.series.push(Series::joint(
            k,
            Quantity::Angle,
            "vpm",
            times(),
            v.vpm.samples.iter().map(|s| s.theta_l[k]).collect(),
        ));
        let vpm_tau: Vec<f64> = v.vpm.samples.iter().map(|s| s.spring_torque[k]).collect();
        input.series.push(Series::joint(
            k,
            Quantity::Torque,
            "vpm",
            times(),
            vpm_tau.clone(),
        ));
        input.series.push(Series::joint(
            k,
            Quantity::MotorTorque,
            "vpm",
            times(),
            v.vpm.samples.iter().map(|s| s.motor_torque[k]).collect(),
        ));
        input.series.push(Series::joint(
            k,
            Quantity::Power,
            "vpm",
            times(),
            v.vpm.samples.iter().map(|s| s.motor_power[k]).collect(),
        ));
        for m in &v.models {
            let tau = col(&m.tau);
            let err: Vec<f64> = tau.iter().zip(&vpm_tau).map(|(a, b)| a - b).collect();
            input
                .series
                .push(Series::joint(k, Quantity::Torque, &m.name, times(), tau));
            input.series.push(Series::joint(
                k,
                Quantity::TorqueError,
                &m.name,
                times(),
                err,
            ));
            input.series.push(Series::joint(
                k,
                Quantity::MotorTorque,
                &m.name,
                times(),
                col(&m.t_m),
            ));
        }
        let lim = v.drives.drives[k].torque_limit;
        input
            .series
            .push(Series::motor_torque_limit(k, 0.0, t_end, -lim, lim));
    }
    // cumulative energy of the prototype's motors (eq. (23), signed)
    let dt = v.vpm.output_dt;
    let mut acc = 0.0;
    let cumulative: Vec<f64> = v
        .vpm
        .samples
        .iter()
        .enumerate()
        .map(|(i, s)| {
            if i > 0 {
                acc += s.motor_power.iter().sum::<f64>() * dt;
            }
            acc
        })
        .collect();
    input
        .series
        .push(Series::energy("vpm", times(), cumulative));
    input
}

fn energy_comparison_recording<'a>(
    desc: &'a palletizer_energy::description::Description,
    v: &EnergyComparison,
    text: &str,
) -> RecordingInput<'a> {
    let mut input = RecordingInput::new(desc, v.scenario.clone());
    input.summary = text.to_string();
    for (i, (tr, (m, rec))) in v
        .trajectories
        .iter()
        .zip(v.metrics.iter().zip(&v.records))
        .enumerate()
    {
        let t = rec.times();
        let theta: Vec<Vec<f64>> = t.iter().map(|&ti| tr.at(ti).0).collect();
        let robot = RobotMotion::new(format!("plan_{}", m.name), Times::Seconds(t.clone()), theta)
            .with_tool_path("tcp");
        input.robots.push(if i == v.trajectories.len() - 1 {
            robot
        } else {
            robot.ghost()
        });
        for k in 0..3 {
            input.series.push(Series::joint(
                k,
                Quantity::Angle,
                &m.name,
                Times::Seconds(t.clone()),
                t.iter().map(|&ti| tr.at(ti).0[k]).collect(),
            ));
            input.series.push(Series::joint(
                k,
                Quantity::MotorTorque,
                &m.name,
                Times::Seconds(t.clone()),
                rec.series(|s| &s.motor_torque, k),
            ));
            input.series.push(Series::joint(
                k,
                Quantity::Power,
                &m.name,
                Times::Seconds(t.clone()),
                rec.series(|s| &s.motor_power, k),
            ));
        }
        let dt = rec.output_dt;
        let mut acc = 0.0;
        let cum: Vec<f64> = rec
            .samples
            .iter()
            .enumerate()
            .map(|(j, s)| {
                if j > 0 {
                    acc += s.motor_power.iter().map(|p| p.max(0.0)).sum::<f64>() * dt;
                }
                acc
            })
            .collect();
        input
            .series
            .push(Series::energy(&m.name, Times::Seconds(t.clone()), cum));
    }
    let t_end = v.records[0].times().last().copied().unwrap_or(v.duration);
    for k in 0..3 {
        input.series.push(Series::motor_torque_limit(
            k,
            0.0,
            t_end,
            -v.limits[k],
            v.limits[k],
        ));
    }
    input
}

fn pick_point_recording<'a>(
    setup: &'a palletizer_energy::scenario::Setup,
    v: &pick_point::SearchOutcome,
    text: &str,
) -> RecordingInput<'a> {
    use palletizer_energy::recording::{BoxSet, PointColors, PointSet};
    let mut input = RecordingInput::new(&setup.desc, v.scenario.clone());
    input.summary = text.to_string();
    let pts: Vec<[f64; 3]> = v.candidates.iter().map(|c| c.point).collect();
    let vals: Vec<Option<f64>> = v
        .candidates
        .iter()
        .map(|c| if c.feasible { Some(c.j_s) } else { None })
        .collect();
    input.points.push(PointSet::new(
        "candidates",
        pts,
        PointColors::Value(vals),
        0.012,
    ));
    if let Some(r) = &v.refined {
        input.points.push(PointSet::new(
            "optimum",
            vec![r.point],
            PointColors::Uniform([255, 40, 40, 255]),
            0.04,
        ));
    }
    if let Some(e) = &v.edge {
        input.points.push(PointSet::new(
            "edge_point",
            vec![e.point],
            PointColors::Uniform([255, 170, 0, 255]),
            0.04,
        ));
    }
    // the whole stack from the optimum, task after task, playable on sim_time (20 ms)
    if let Some(c) = &v.comparison {
        let dt = 0.02;
        let (mut times, mut theta) = (Vec::new(), Vec::new());
        let mut t0 = 0.0;
        let mut st = vec![[0.0; 4]; 3];
        for task in &c.tasks {
            let dur = task.poly7.duration;
            let steps = (dur / dt).ceil() as usize;
            for i in 0..=steps {
                let t = dur * i as f64 / steps as f64;
                task.state(t, &mut st);
                times.push(t0 + t);
                theta.push(vec![st[0][0], st[1][0], st[2][0], 0.0]);
            }
            t0 += dur + dt;
        }
        input.robots.push(
            RobotMotion::new("optimum", Times::Seconds(times), theta)
                .with_tool_path(setup.kin.tool.clone()),
        );
    }
    let boxes = v.stack.boxes();
    let mut stack = BoxSet::new(
        "stack",
        boxes.iter().map(|b| b.center).collect(),
        v.stack.box_size,
        [184, 140, 90, 255],
    );
    // wireframe, so the candidate points behind the stack stay visible
    stack.wireframe = true;
    input.boxes.push(stack);
    input
}
