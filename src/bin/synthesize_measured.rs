//! `synthesize_measured`: write a SYNTHETIC measured file (not a measurement) from a
//! torque validation's own prototype output, delayed and with seeded noise, for the
//! shipped example of `[measured]` and its test. We have no measurements of a real
//! palletizer; the file says so in its first line.
//!
//! ```text
//! cargo run --release --bin synthesize_measured -- scenarios/door_velocity.toml \
//!     scenarios/data/door_velocity_measured_SYNTHETIC.csv
//! ```
//!
//! Channels: the prototype's `tau1..3` (link side) and `tm1..3` (motor side), delayed
//! and noisy as `palletizer_energy::measured::synthetic::of_prototype` states (7
//! samples, 20 N·m and 0.2 N·m, seed 12). Exit status 2 on bad input.

use palletizer_energy::experiments::{Silent, torque_validation};
use palletizer_energy::measured::synthetic;
use palletizer_energy::output::write_atomic;
use palletizer_energy::scenario::{ExperimentConfig, Scenario};
use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [scenario, out] = args.as_slice() else {
        eprintln!("usage: synthesize_measured <torque_validation scenario> <output.csv>");
        return ExitCode::from(2);
    };
    match run(&PathBuf::from(scenario), &PathBuf::from(out)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

fn run(scenario: &std::path::Path, out: &std::path::Path) -> Result<(), String> {
    let scn = Scenario::from_file(scenario).map_err(|e| e.to_string())?;
    let ExperimentConfig::TorqueValidation(cfg) = &scn.experiment else {
        return Err(format!("{}: not a torque_validation scenario", scn.file));
    };
    let robot = scn.load_robot().map_err(|e| e.to_string())?;
    let v = torque_validation::run(cfg, &robot, &Silent).map_err(|e| e.to_string())?;
    let text = synthetic::of_prototype(&v.t, &v.vpm, scn.name());
    write_atomic(out, text.as_bytes()).map_err(|e| e.to_string())?;
    eprintln!("SYNTHETIC measured file written: {}", out.display());
    Ok(())
}
