//! The prototype's energy balance (issue 10): grid energy in = stored energy changes +
//! friction + reducer damping + copper + inverter + supply + standby + brake, each term
//! measured on its own (`virtual_prototype::energy`). The electrical part is an identity
//! per step, so the residual is the mechanical integration error: these tests bound it at
//! the default step and check that it is first order (halves with the step).

mod common;

use palletizer_energy::drives::Regeneration;
use palletizer_energy::dynamics::rnea::Rdm;
use palletizer_energy::trajectory::{Poly7, Trajectory};
use palletizer_energy::virtual_prototype::*;

const START: [f64; 4] = [0.0, 1.2, 3.3, 0.0];
const GOAL: [f64; 4] = [1.2, 0.7, 2.9, 0.5];

fn servo(plan: &dyn Trajectory, t_end: f64, saturate: bool) -> DriveMode {
    let desc = common::palletizer();
    let drives = common::drives(&desc);
    let rdm = Rdm::new(&desc).unwrap();
    let m = rdm.mass_matrix(&START);
    let mjj: Vec<f64> = (0..4).map(|j| m[(j, j)]).collect();
    let mut gains = ServoGains::from_bandwidth(&drives, &mjj, 15.0, 0.7);
    gains.saturate = saturate;
    DriveMode::Servo {
        gains,
        commands: ServoCommands::from_plan(plan, &drives, &rdm, 1e-3, t_end).unwrap(),
    }
}

/// A servo run of a 1 s move with friction, at `substeps` internal steps per ms.
fn run(substeps: usize) -> VpmRecord {
    let desc = common::palletizer();
    let drives = common::drives(&desc);
    let plan = Poly7::new(&START, &GOAL, 1.0).unwrap();
    let settings = VpmSettings {
        substeps,
        ..VpmSettings::default()
    };
    let mut vpm = VirtualPrototype::new(&desc, &drives, &settings).unwrap();
    vpm.simulate(&plan, &servo(&plan, 1.2, false), 1.2).unwrap()
}

fn report(rec: &VpmRecord) -> (f64, f64) {
    let e = &rec.summary.energy;
    let g = e.under(Regeneration::BrakeResistor);
    let sum = |v: &Vec<f64>| v.iter().sum::<f64>();
    println!(
        "h = {:.3} ms: grid {:.2} J, dPE {:.2}, dKE {:.3}, rotors {:.3}, springs {:.4}, friction {:.2}, damping {:.3}, copper {:.2}, inverter {:.2}, supply {:.2}, standby {:.2}, brake {:.2}; residual {:.4} J of gross motor work {:.1} J",
        rec.output_dt * 1e3 / (rec.summary.internal_steps as f64 / (rec.samples.len() - 1) as f64),
        g.grid,
        e.delta_potential,
        e.delta_kinetic,
        e.delta_rotor,
        e.delta_spring,
        sum(&e.friction),
        sum(&e.damping),
        sum(&e.copper),
        sum(&e.inverter),
        g.supply_loss,
        g.standby,
        g.brake,
        g.balance_residual,
        e.gross_motor_work
    );
    (g.balance_residual, e.gross_motor_work)
}

/// At the default step (0.5 ms) the balance closes to a bound measured with margin, and
/// the residual is the same under both policies (the electrical part is exact). Halving
/// the step twice: the residual falls roughly in proportion (first order; a ratio
/// between 1.5 and 3 per halving is asserted).
#[test]
fn balance_closes_and_its_residual_is_first_order_in_the_step() {
    let recs: Vec<VpmRecord> = [2, 4, 8].into_iter().map(run).collect();
    let r: Vec<(f64, f64)> = recs.iter().map(report).collect();
    let default = &recs[0].summary.energy;
    let a = default.under(Regeneration::BrakeResistor).balance_residual;
    let b = default.under(Regeneration::Regenerate).balance_residual;
    assert!(
        (a - b).abs() < 1e-9 * default.gross_motor_work,
        "{a} vs {b}"
    );
    // measured: see the printed line; bound = 2x the measured relative residual
    let rel = r[0].0.abs() / r[0].1;
    println!("relative residual at 0.5 ms: {rel:.3e}");
    assert!(rel < BOUND_DEFAULT, "{rel}");
    for w in r.windows(2) {
        let ratio = w[0].0 / w[1].0;
        println!("residual ratio per halving: {ratio:.2}");
        assert!((1.5..3.0).contains(&ratio), "{ratio}");
    }
}

/// The default-step bound: twice the relative residual measured on 2026-12-12
/// (12.31 J of 9601 J gross motor work, 1.28e-3; 6.16 J and 3.08 J at 0.25 and 0.125 ms).
const BOUND_DEFAULT: f64 = 2.6e-3;

/// Regeneration: the regenerate policy never draws more than the brake resistor, and
/// what the brake resistor burns is at least what regeneration returns.
#[test]
fn regeneration_returns_what_the_brake_resistor_burns() {
    let rec = run(2);
    let e = &rec.summary.energy;
    let brake = e.under(Regeneration::BrakeResistor);
    let regen = e.under(Regeneration::Regenerate);
    assert!(regen.grid <= brake.grid);
    assert!(brake.brake > 0.0, "the move brakes: {}", brake.brake);
    assert!(brake.brake >= regen.returned);
    // on the braking steps the regenerate policy returns eta_r of what the resistor
    // burns, and nothing else differs: brake.grid - regen.grid = eta_r brake.brake
    let eta = 0.95; // the shipped regeneration_efficiency
    let diff = brake.grid - regen.grid;
    assert!(
        (diff - eta * brake.brake).abs() < 1e-9 * brake.grid.abs(),
        "{diff} vs {}",
        eta * brake.brake
    );
}

/// Saturation: with the torque limits lowered below what the move needs, the servo clips
/// its torque to the torque-speed curve, every clipped interval is reported with a
/// demanded peak above the limit, and no sample's motor torque exceeds the curve.
#[test]
fn saturation_is_reported_not_silently_clipped() {
    let desc = common::palletizer();
    let drives = common::drives(&desc)
        .map(|x| palletizer_energy::drives::DriveSpec {
            torque_limit: 20.0,
            torque_at_speed_limit: 12.0,
            ..x.clone()
        })
        .unwrap();
    let plan = Poly7::new(&START, &GOAL, 1.0).unwrap();
    let mut vpm = VirtualPrototype::new(&desc, &drives, &VpmSettings::default()).unwrap();
    let rec = vpm.simulate(&plan, &servo(&plan, 1.2, true), 1.2).unwrap();
    let sat = &rec.summary.saturation;
    assert!(!sat.is_empty());
    for e in sat {
        assert!(
            e.peak > e.limit && e.limit <= 20.0 && e.duration >= 0.0,
            "{e:?}"
        );
        println!(
            "{} from {:.3} s for {:.3} s: demanded {:.1} N m, limit {:.1}",
            rec.active_names[e.joint], e.start, e.duration, e.peak, e.limit
        );
    }
    for s in &rec.samples {
        for j in 0..4 {
            let limit = drives[j].available_torque(s.dtheta_m[j]);
            // the tick clips at the rotor speed of the tick; the sample's speed is the
            // centred one, within a few rad/s: 1 % of the limit covers the curve's slope
            assert!(s.motor_torque[j].abs() <= limit * 1.01, "{j} at {}", s.time);
        }
    }
    // the shipped limits are not reached by this move: no events
    let full = common::drives(&desc);
    let mut vpm = VirtualPrototype::new(&desc, &full, &VpmSettings::default()).unwrap();
    let rec = vpm.simulate(&plan, &servo(&plan, 1.2, true), 1.2).unwrap();
    assert!(
        rec.summary.saturation.is_empty(),
        "{:?}",
        rec.summary.saturation
    );
}
