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
use palletizer_energy::recording::{
    Quantity, RecordingInput, RobotMotion, Series, Times, write_rrd,
};
use palletizer_energy::report::{
    energy_comparison_csv, energy_comparison_text, torque_validation_csv, torque_validation_text,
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
            bar.finish_and_clear();
            fail(format!(
                "{}: scenario kind {:?} is not implemented in this build",
                scn.file, scn.raw.kind
            ))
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
