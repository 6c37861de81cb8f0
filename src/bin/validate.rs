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
    let ctx = Ctx {
        args: &args,
        scn: &scn,
        out: &out,
        bar: &bar,
        interrupted: &interrupted,
    };
    match scn.raw.kind {
        Kind::TorqueValidation => torque_validation(&ctx),
        Kind::EnergyComparison => energy_comparison(&ctx),
        Kind::PickPointSearch => pick_point_search(&ctx),
    }
    .unwrap_or_else(|code| code)
}

/// What every kind of run needs from `main`.
struct Ctx<'a> {
    args: &'a Args,
    scn: &'a Scenario,
    out: &'a Path,
    bar: &'a ProgressBar,
    interrupted: &'a Arc<AtomicBool>,
}

impl Ctx<'_> {
    fn stopped(&self) -> bool {
        self.interrupted.load(Ordering::SeqCst)
    }

    /// A run's result: interrupted -> exit 130 with nothing written, failed -> 2.
    fn result<V>(&self, res: Result<V, RunError>) -> Result<V, ExitCode> {
        self.bar.finish_and_clear();
        match res {
            Ok(v) => Ok(v),
            Err(RunError::Interrupted) => {
                eprintln!("interrupted: nothing written");
                Err(ExitCode::from(130))
            }
            Err(e) => Err(fail(e)),
        }
    }

    /// Write `files` (name, contents) and, unless `--no-rrd` or `record` is false, the
    /// recording `build` makes, each atomically; the recording's cost is reported
    /// against the run time.
    fn write(
        &self,
        files: &[(&str, &str)],
        record: bool,
        name: &str,
        run_time: f64,
        build: impl for<'d> FnOnce(&'d palletizer_energy::scenario::Setup) -> RecordingInput<'d>,
    ) -> Result<(), ExitCode> {
        (|| -> Result<(), String> {
            for (file, text) in files {
                write_atomic(&self.out.join(file), text.as_bytes())?;
            }
            if record && !self.args.no_rrd {
                let setup = self.scn.load_robot().map_err(|e| e.to_string())?;
                let t0 = std::time::Instant::now();
                let input = build(&setup);
                let path = self.out.join(format!("{name}.rrd"));
                write_rrd(&path, &input).map_err(|e| e.to_string())?;
                let dt = t0.elapsed().as_secs_f64();
                eprintln!(
                    "recording {} written in {dt:.2} s ({:.0} % of the {run_time:.2} s run)",
                    path.display(),
                    100.0 * dt / run_time.max(1e-9),
                );
            }
            Ok(())
        })()
        .map_err(fail)
    }

    /// Print the report (or the JSON summary with `--json`).
    fn print(&self, text: &str, json: &str) {
        if self.args.json {
            println!("{json}");
        } else {
            print!("{text}");
            println!("outputs: {}", self.out.display());
        }
    }
}

fn summary_json<T: serde::Serialize>(v: &T) -> Result<String, ExitCode> {
    serde_json::to_string_pretty(v).map_err(|e| fail(format!("summary: {e}")))
}

fn pass_code(pass: bool) -> ExitCode {
    if pass {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}

/// Fig. 4: model torques against the virtual prototype.
fn torque_validation(ctx: &Ctx) -> Result<ExitCode, ExitCode> {
    let scn = ctx.scn;
    ctx.bar
        .set_message(format!("{}: virtual prototype", scn.name()));
    let mut progress = |f: f64| {
        ctx.bar.set_position((f * 1000.0) as u64);
        !ctx.stopped()
    };
    let t0 = std::time::Instant::now();
    let v = ctx.result(validation::run(scn, &mut progress))?;
    let run_time = t0.elapsed().as_secs_f64();
    let text = torque_validation_text(&v);
    let json = summary_json(&v.summary())?;
    let csv = torque_validation_csv(&v).text().map_err(fail)?;
    let files = [("timeseries.csv", csv.as_str()), ("summary.json", &json)];
    ctx.write(&files, true, &v.scenario, run_time, |s| {
        torque_validation_recording(&s.desc, &v, &text)
    })?;
    ctx.print(&text, &json);
    Ok(pass_code(v.all_pass()))
}

/// Fig. 6 / Table 2: energy-optimal against 7th-degree polynomial and trapezoid.
fn energy_comparison(ctx: &Ctx) -> Result<ExitCode, ExitCode> {
    let scn = ctx.scn;
    ctx.bar.set_length(1);
    let mut progress = |stage: &str| {
        ctx.bar.set_message(format!("{}: {stage}", scn.name()));
        ctx.bar.tick();
        !ctx.stopped()
    };
    let t0 = std::time::Instant::now();
    let v = ctx.result(energy_comparison::run(scn, &mut progress))?;
    let run_time = t0.elapsed().as_secs_f64();
    let text = energy_comparison_text(&v);
    let json = summary_json(&v.summary())?;
    let csv = energy_comparison_csv(&v).text().map_err(fail)?;
    let files = [("timeseries.csv", csv.as_str()), ("summary.json", &json)];
    ctx.write(&files, true, &v.scenario, run_time, |s| {
        energy_comparison_recording(&s.desc, &v, &text)
    })?;
    ctx.print(&text, &json);
    Ok(pass_code(v.bounds.all_hold))
}

/// Section 4: energy-optimal pick point over the box stack.
fn pick_point_search(ctx: &Ctx) -> Result<ExitCode, ExitCode> {
    let (scn, args, bar) = (ctx.scn, ctx.args, ctx.bar);
    let shard = args
        .shard
        .as_deref()
        .map(parse_shard)
        .transpose()
        .map_err(fail)?
        .unwrap_or((0, 1));
    let merged = if args.merge.is_empty() {
        None
    } else {
        let mut all = Vec::new();
        for d in &args.merge {
            let p = d.join("pick_points.csv");
            let text =
                std::fs::read_to_string(&p).map_err(|e| fail(format!("{}: {e}", p.display())))?;
            all.extend(
                pick_point::parse_candidates_csv(&text, &p.display().to_string()).map_err(fail)?,
            );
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
    let done = |n: usize| bar.inc(n as u64);
    let t0 = std::time::Instant::now();
    let v = ctx.result(pick_point::run(scn, shard, merged, ctx.interrupted, &done))?;
    let run_time = t0.elapsed().as_secs_f64();
    let text = pick_point_text(&v);
    let json = summary_json(&v)?;
    let csv = pick_point::candidates_csv(&v.candidates);
    let files = [("pick_points.csv", csv.as_str()), ("summary.json", &json)];
    ctx.write(&files, v.complete(), &v.scenario, run_time, |s| {
        pick_point_recording(s, &v, &text)
    })?;
    ctx.print(&text, &json);
    if v.interrupted {
        eprintln!(
            "interrupted: the complete rows are in {}",
            ctx.out.join("pick_points.csv").display()
        );
        return Ok(ExitCode::from(130));
    }
    Ok(ExitCode::SUCCESS)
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
