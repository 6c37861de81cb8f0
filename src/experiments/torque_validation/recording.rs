//! What a torque validation puts in its `.rrd`: the planned and the measured robot,
//! per joint the angles and link rates (planned and measured), link-side and motor-side
//! torques of every model and the prototype, the torque errors, the prototype's motor
//! power, the motor torque limits, and the prototype's cumulative signed motor energy
//! (eq. (23), `energy/signed/vpm`), and a `[measured]` file's torques as the source
//! `measured`. Runs longer than [`DECIMATE_ABOVE`] samples log the 3D robots at
//! [`ROBOT_RATE_HZ`].

use super::TorqueValidation;
use crate::description::Description;
use crate::measured::Kind;
use crate::recording::{Energy, Quantity, RecordingInput, RobotMotion, Series, Times};

/// Runs with more samples than this log their 3D robots at [`ROBOT_RATE_HZ`].
pub const DECIMATE_ABOVE: usize = 60_000;
/// Rate of the 3D robots of a long run, Hz.
pub const ROBOT_RATE_HZ: f64 = 100.0;

/// Every how many samples a 3D robot is logged: all of them up to [`DECIMATE_ABOVE`]
/// samples, else at [`ROBOT_RATE_HZ`].
pub fn robot_stride(samples: usize, dt: f64) -> usize {
    if samples <= DECIMATE_ABOVE {
        1
    } else {
        ((1.0 / (ROBOT_RATE_HZ * dt)).round() as usize).max(1)
    }
}

/// The measured torques as the source `measured` on the torque plots (only the samples
/// that have a measured value).
fn measured_series(input: &mut RecordingInput, v: &TorqueValidation) {
    let Some(c) = &v.measured else { return };
    for (_, kind, joint, values) in &c.on_run {
        let (Some(k), Some(q)) = (
            joint,
            match kind {
                Kind::Tau => Some(Quantity::Torque),
                Kind::Tm => Some(Quantity::MotorTorque),
                _ => None,
            },
        ) else {
            continue;
        };
        let (t, x): (Vec<f64>, Vec<f64>) =
            v.t.iter()
                .zip(values)
                .filter(|(_, x)| x.is_finite())
                .map(|(t, x)| (*t, *x))
                .unzip();
        if !t.is_empty() {
            input
                .series
                .push(Series::joint(*k, q, "measured", Times::Seconds(t), x));
        }
    }
}

/// The planned and the prototype's robot in 3D; a long run's decimated (the plots keep
/// every sample).
fn robots(input: &mut RecordingInput, v: &TorqueValidation) {
    let every = robot_stride(v.t.len(), v.vpm.output_dt);
    let thin = |rows: Vec<Vec<f64>>| -> (Times, Vec<Vec<f64>>) {
        let t = v.t.iter().step_by(every).copied().collect();
        (Times::Seconds(t), rows.into_iter().step_by(every).collect())
    };
    let (pt, pq) = thin(v.plan_q.clone());
    input
        .robots
        .push(RobotMotion::new("plan", pt, pq).with_tool_path("tcp"));
    let measured: Vec<Vec<f64>> = v.vpm.samples.iter().map(|s| s.theta_l.clone()).collect();
    let (mt, mq) = thin(measured);
    input.robots.push(
        RobotMotion::new("vpm", mt, mq)
            .ghost()
            .with_tool_path("tcp"),
    );
}

/// The recording's input.
pub fn input<'a>(desc: &'a Description, v: &TorqueValidation, text: &str) -> RecordingInput<'a> {
    let mut input = RecordingInput::new(desc, v.scenario.clone());
    input.summary = text.to_string();
    let times = || Times::Seconds(v.t.clone());
    robots(&mut input, v);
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
        input.series.push(Series::joint(
            k,
            Quantity::Velocity,
            "plan",
            times(),
            col(&v.plan_dq),
        ));
        input.series.push(Series::joint(
            k,
            Quantity::Velocity,
            "vpm",
            times(),
            v.vpm.samples.iter().map(|s| s.dtheta_l[k]).collect(),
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
        let lim = v.drives[k].torque_limit();
        input
            .series
            .push(Series::motor_torque_limit(k, 0.0, t_end, -lim, lim));
    }
    measured_series(&mut input, v);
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
        .push(Series::energy(Energy::Signed, "vpm", times(), cumulative));
    input.boxes.extend(v.cell.iter().cloned());
    crate::experiments::clearance::record(&mut input, &v.t, std::slice::from_ref(&v.checks));
    input
}
