//! `validate`: run a scenario, print its report, write its tables (`timeseries.csv` or
//! `pick_points.csv`), `summary.json` and a Rerun recording.
//!
//! ```text
//! cargo run --release --bin validate -- scenarios/door_velocity.toml [--out DIR] [--json] [--no-rrd]
//! ```
//!
//! Exit status: 0 when every regression bound holds, 1 when one is violated, 2 on bad
//! input or a failed run (the message names the file, key and line, or the time and
//! joint of a simulation that diverged), 130 when interrupted (nothing is written, but
//! for a search's complete rows).

use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use palletizer_energy::experiments::config::Robot;
use palletizer_energy::experiments::pick_point::{self, Job, parse_candidates_csv};
use palletizer_energy::experiments::{
    Experiment, Progress, RunError, Verdict, energy_comparison, torque_validation,
};
use palletizer_energy::output::OutputSet;
use palletizer_energy::recording::write_rrd;
use palletizer_energy::scenario::{ExperimentConfig, Scenario};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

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
    /// Pick-point search with a [cell]: `lazy` (default) checks candidates in ascending
    /// J_S until the optimum is clearance-feasible; `all` checks every feasible one.
    #[arg(long, value_name = "lazy|all", value_parser = ["lazy", "all"])]
    clearance: Option<String>,
    /// Write every planned trajectory of the run (poly7, trapezoid, energy-optimal, a
    /// played file) into DIR as `<name>.csv` and `<name>.json` (trajectory-file formats,
    /// samples at the output period with velocities and accelerations; scenarios/README.md).
    #[arg(long, value_name = "DIR")]
    export_trajectory: Option<PathBuf>,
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

/// The progress bar on stderr (Ctrl-C raises the library's stop request,
/// `palletizer_energy::interrupt`, which every stage and the loops inside them poll).
struct Bar {
    bar: ProgressBar,
    name: String,
    /// Stage messages tick the bar (runs without a measure of their work).
    tick: bool,
}

/// Test hook: with `PALLETIZER_ENERGY_PAUSE_AT=<stage>` in the environment, a run
/// pauses when that stage begins, says so on stderr, and waits for Ctrl-C, so that a
/// test's SIGINT arrives in that stage deterministically.
const PAUSE_AT: &str = "PALLETIZER_ENERGY_PAUSE_AT";

impl Progress for Bar {
    fn stage(&self, name: &str) {
        self.bar.set_message(format!("{}: {name}", self.name));
        if self.tick {
            self.bar.tick();
        }
        if std::env::var(PAUSE_AT).is_ok_and(|at| at == name) {
            eprintln!("paused at stage '{name}'");
            while !self.stopped() {
                std::thread::sleep(std::time::Duration::from_millis(10));
            }
        }
    }
    fn total(&self, total: u64) {
        self.bar.set_length(total);
    }
    fn advance(&self, n: u64) {
        self.bar.inc(n);
    }
    fn fraction(&self, f: f64) {
        self.bar.set_position((f * 1000.0) as u64);
    }
    fn stopped(&self) -> bool {
        palletizer_energy::interrupt::requested()
    }
}

fn main() -> ExitCode {
    let args = Args::parse();
    // the first Ctrl-C asks every stage to stop (exit 130 when it has); a second one
    // exits at once
    let _ = ctrlc::set_handler(move || {
        if palletizer_energy::interrupt::request() {
            std::process::exit(130);
        }
    });
    let scn = match Scenario::from_file(&args.scenario) {
        Ok(s) => s,
        Err(e) => return fail(e),
    };
    let robot = match scn.load_robot() {
        Ok(r) => r,
        Err(e) => return fail(e),
    };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(scn.name()));
    let bar = Bar {
        bar: if args.quiet {
            ProgressBar::hidden()
        } else {
            let b = ProgressBar::new(1000);
            b.set_style(style("{msg} [{bar:40}] {percent}% eta {eta}"));
            b
        },
        name: scn.name().to_string(),
        tick: false,
    };
    let ctx = Ctx {
        args: &args,
        scn: &scn,
        robot: &robot,
        out: &out,
    };
    match run(&ctx, bar) {
        Ok(code) | Err(code) => code,
    }
}

fn style(template: &str) -> ProgressStyle {
    ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar())
}

/// What a run needs from `main`.
struct Ctx<'a> {
    args: &'a Args,
    scn: &'a Scenario,
    robot: &'a Robot,
    out: &'a Path,
}

/// The scenario's kind  =>  its experiment's run  =>  outputs and exit status.
fn run(ctx: &Ctx, mut bar: Bar) -> Result<ExitCode, ExitCode> {
    let t0 = std::time::Instant::now();
    match &ctx.scn.experiment {
        ExperimentConfig::TorqueValidation(cfg) => {
            bar.stage("virtual prototype");
            let v = torque_validation::run(cfg, ctx.robot, &bar);
            finish(ctx, &bar, v, t0)
        }
        ExperimentConfig::EnergyComparison(cfg) => {
            bar.bar.set_length(1);
            bar.tick = true;
            let v = energy_comparison::run(cfg, ctx.robot, &bar);
            finish(ctx, &bar, v, t0)
        }
        ExperimentConfig::PickPointSearch(cfg) => {
            let job = pick_point_job(ctx.args, cfg)?;
            let grid = pick_point::Grid {
                elevations: *cfg.search.elevations.get_ref() as usize,
                azimuths: *cfg.search.azimuths.get_ref() as usize,
                d_min: 1.0,
            };
            let boxes: i64 = cfg.stack.counts.get_ref().iter().product();
            bar.total(grid.len() as u64 * boxes as u64 / job.shard.1 as u64);
            bar.bar
                .set_style(style("{msg} [{bar:40}] {pos}/{len} task solves, eta {eta}"));
            let v = pick_point::run(job, ctx.robot, &bar);
            finish(ctx, &bar, v, t0)
        }
    }
}

/// The pick-point search `--shard` and `--merge` ask for.
fn pick_point_job<'a>(args: &Args, cfg: &'a pick_point::Config) -> Result<Job<'a>, ExitCode> {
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
            all.extend(parse_candidates_csv(&text, &p.display().to_string()).map_err(fail)?);
        }
        Some(all)
    };
    let clearance = match args.clearance.as_deref() {
        Some("all") => pick_point::ClearanceMode::All,
        _ => pick_point::ClearanceMode::Lazy,
    };
    Ok(Job {
        config: cfg,
        shard,
        merged,
        clearance,
    })
}

/// A failed run's message: bad input names the scenario file, key and line.
fn run_error(scn: &Scenario, e: RunError) -> ExitCode {
    match e {
        RunError::Interrupted => {
            eprintln!("interrupted: nothing written");
            ExitCode::from(130)
        }
        RunError::Input { key, span, message } => fail(scn.err_at(&key, span, message)),
        e => fail(format!("{}: {e}", scn.file)),
    }
}

/// A run's result  =>  report, files (tables, summary.json, recording), exit status.
fn finish<E: Experiment>(
    ctx: &Ctx,
    bar: &Bar,
    res: Result<E, RunError>,
    t0: std::time::Instant,
) -> Result<ExitCode, ExitCode> {
    bar.bar.finish_and_clear();
    let v = res.map_err(|e| run_error(ctx.scn, e))?;
    let run_time = t0.elapsed().as_secs_f64();
    let text = v.report();
    let json = v
        .summary_json()
        .map_err(|e| fail(format!("summary: {e}")))?;
    let tables = v.tables().map_err(fail)?;
    // a stopped run's files say they are partial
    let partial = v.verdict() == Verdict::Partial;
    let named = |n: &str| {
        if partial {
            partial_name(n)
        } else {
            n.to_string()
        }
    };
    let mut set = OutputSet::new(ctx.out).map_err(fail)?;
    for f in &tables {
        set.write(&named(f.name), f.text.as_bytes()).map_err(fail)?;
    }
    set.write(&named("summary.json"), json.as_bytes())
        .map_err(fail)?;
    if !ctx.args.no_rrd {
        write_recording(ctx, &mut set, &v, &text, run_time)?;
    }
    set.commit(&stale_names(v.scenario())).map_err(fail)?;
    if let Some(dir) = &ctx.args.export_trajectory {
        export_plans(dir, &v, &ctx.robot.active_names())?;
    }
    if ctx.args.json {
        println!("{json}");
    } else {
        print!("{text}");
        println!("outputs: {}", ctx.out.display());
    }
    Ok(match v.verdict() {
        Verdict::Pass => ExitCode::SUCCESS,
        Verdict::Violated => ExitCode::from(1),
        Verdict::Partial => {
            eprintln!(
                "interrupted: the complete rows are in {}",
                ctx.out.join(partial_name("pick_points.csv")).display()
            );
            ExitCode::from(130)
        }
    })
}

/// `--export-trajectory DIR`: every plan of the run as `<name>.csv` and `<name>.json`,
/// written atomically as one set.
fn export_plans<E: Experiment>(dir: &Path, v: &E, names: &[String]) -> Result<(), ExitCode> {
    use palletizer_energy::trajectory_file::write;
    let plans = v.plans();
    if plans.is_empty() {
        eprintln!("--export-trajectory: this kind of run has no plan to export; nothing written");
        return Ok(());
    }
    let mut set = OutputSet::new(dir).map_err(fail)?;
    let mut written = Vec::new();
    for p in &plans {
        for (ext, text) in [
            ("csv", write::csv(p.trajectory, p.dt)),
            ("json", write::json(p.trajectory, p.dt, names)),
        ] {
            let name = format!("{}.{ext}", p.name);
            set.write(&name, text.as_bytes()).map_err(fail)?;
            written.push(name);
        }
    }
    set.commit(&written).map_err(fail)?;
    eprintln!("exported {} to {}", written.join(", "), dir.display());
    Ok(())
}

/// `name.ext` -> `name.partial.ext`: the name of a stopped run's file.
fn partial_name(name: &str) -> String {
    match name.rsplit_once('.') {
        Some((stem, ext)) => format!("{stem}.partial.{ext}"),
        None => format!("{name}.partial"),
    }
}

/// Every file a run of `scenario` may leave in its output directory, complete or
/// partial: removed before a new set moves in, so no file of an earlier run survives.
fn stale_names(scenario: &str) -> Vec<String> {
    let full = [
        "timeseries.csv".to_string(),
        "pick_points.csv".to_string(),
        "summary.json".to_string(),
        format!("{scenario}.rrd"),
    ];
    full.iter()
        .flat_map(|n| [n.clone(), partial_name(n)])
        .collect()
}

/// The `.rrd`, when the run has one; its cost is reported against the run time.
fn write_recording<E: Experiment>(
    ctx: &Ctx,
    set: &mut OutputSet,
    v: &E,
    text: &str,
    run_time: f64,
) -> Result<(), ExitCode> {
    let t0 = std::time::Instant::now();
    let Some(input) = v
        .recording(ctx.robot, text)
        .map_err(|e| run_error(ctx.scn, e))?
    else {
        return Ok(());
    };
    let name = format!("{}.rrd", v.scenario());
    write_rrd(&set.path(&name), &input).map_err(fail)?;
    set.add(&name);
    let path = ctx.out.join(&name);
    let dt = t0.elapsed().as_secs_f64();
    let size = std::fs::metadata(set.path(&name))
        .map(|m| m.len())
        .unwrap_or(0);
    eprintln!(
        "recording {} written in {dt:.2} s ({:.0} % of the {run_time:.2} s run), {:.2} MB",
        path.display(),
        100.0 * dt / run_time.max(1e-9),
        size as f64 / 1e6,
    );
    Ok(())
}
