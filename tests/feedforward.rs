//! The position loop's feedforward in playback (issue 10: "the feedforward is
//! selectable: none, rigid model, or RFCDM"), through `experiments::playback::play_servo`
//! as the energy comparison and the whole-stack comparison use it. Properties, not
//! snapshots: the rigid feedforward tracks better than the PD alone, the inverse RFCDM
//! (the prototype's own model, so a self-check) far better than the rigid model, and the
//! default rigid feedforward is exactly the commands `ServoCommands::from_plan` makes.

mod common;

use palletizer_energy::dynamics::rnea::Rdm;
use palletizer_energy::experiments::config::Feedforward;
use palletizer_energy::experiments::playback::{play_servo, servo_gains};
use palletizer_energy::trajectory::{Poly7, Trajectory};
use palletizer_energy::virtual_prototype::*;

const START: [f64; 4] = [0.0, 1.2, 3.3, 0.0];
const GOAL: [f64; 4] = [1.2, 0.7, 2.9, 0.5];
const SETTLE: f64 = 0.2;

fn settings() -> VpmSettings {
    VpmSettings {
        friction: true,
        ..VpmSettings::default()
    }
}

/// Largest |theta_link - theta_plan| over the motion and the settle, rad, per joint.
fn tracking_error(rec: &VpmRecord, plan: &dyn Trajectory) -> [f64; 4] {
    let mut e = [0.0f64; 4];
    for s in &rec.samples {
        let (q, _, _) = plan.at(s.time.min(plan.duration()));
        for k in 0..4 {
            e[k] = e[k].max((s.theta_l[k] - q[k]).abs());
        }
    }
    e
}

#[test]
fn a_feedforward_tracks_better_and_the_default_is_the_rigid_model() {
    let desc = common::palletizer();
    let drives = common::drives(&desc);
    let rdm = Rdm::new(&desc).unwrap();
    let plan = Poly7::new(&START, &GOAL, 1.0).unwrap();
    let st = settings();
    let play = |ff| play_servo(&plan, &desc, &drives, &rdm, &drives, &st, SETTLE, ff).unwrap();
    let none = tracking_error(&play(Feedforward::None), &plan);
    let rigid_rec = play(Feedforward::Rigid);
    let rigid = tracking_error(&rigid_rec, &plan);
    let rfcdm = tracking_error(&play(Feedforward::Rfcdm), &plan);
    println!("max tracking error (rad) per joint: none {none:?}, rigid {rigid:?}, rfcdm {rfcdm:?}");
    let worst = |e: [f64; 4]| e[..3].iter().fold(0.0f64, |a, v| a.max(*v));
    // Measured on this move (friction on): worst link error none 1.79e-3, rigid 1.27e-3
    // (0.71 of none), rfcdm 3.9e-5 (0.031 of rigid) rad. The rigid feedforward commands
    // the motor to I theta_plan, so the link still lags by the reducer deflection
    // tau / K and the friction it lacks; the RFCDM's references include both. Bounds:
    // rigid below 0.85 of none, rfcdm below 0.1 of rigid (margins about 20 % and 3x).
    assert!(
        worst(rigid) < 0.85 * worst(none),
        "rigid {rigid:?} none {none:?}"
    );
    assert!(
        worst(rfcdm) < 0.1 * worst(rigid),
        "rfcdm {rfcdm:?} rigid {rigid:?}"
    );
    // the default: the rigid feedforward of `from_plan`, bit for bit
    let t_end = plan.duration() + SETTLE;
    let mut gains = servo_gains(&rdm, &drives, &START);
    gains.saturate = true;
    let commands = ServoCommands::from_plan(&plan, &drives, &rdm, st.output_dt, t_end).unwrap();
    let mut vpm = VirtualPrototype::new(&desc, &drives, &st).unwrap();
    let direct = vpm
        .simulate(&plan, &DriveMode::Servo { gains, commands }, t_end)
        .unwrap();
    assert_eq!(direct.samples.len(), rigid_rec.samples.len());
    for (a, b) in direct.samples.iter().zip(&rigid_rec.samples) {
        assert_eq!(a.theta_l, b.theta_l);
        assert_eq!(a.motor_torque, b.motor_torque);
    }
}
