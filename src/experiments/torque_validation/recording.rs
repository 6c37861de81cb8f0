//! What a torque validation puts in its `.rrd`: the planned and the measured robot,
//! per joint the angles and link rates (planned and measured), link-side and motor-side
//! torques of every model and the prototype, the torque errors, the prototype's motor
//! power, the motor torque limits, and the prototype's cumulative signed motor energy
//! (eq. (23), `energy/signed/vpm`).

use super::TorqueValidation;
use crate::description::Description;
use crate::recording::{Energy, Quantity, RecordingInput, RobotMotion, Series, Times};

/// The recording's input.
pub fn input<'a>(desc: &'a Description, v: &TorqueValidation, text: &str) -> RecordingInput<'a> {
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
