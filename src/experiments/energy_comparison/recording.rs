//! What an energy comparison puts in its `.rrd`: each trajectory's robot (the
//! energy-optimal one solid, the others as ghosts), per joint its angles, the
//! prototype's motor torques and powers, the cumulative positive motor energy (E_a+,
//! `energy/positive/<trajectory>`), and the motor torque limits.

use super::EnergyComparison;
use crate::description::Description;
use crate::recording::{Energy, Quantity, RecordingInput, RobotMotion, Series, Times};

/// The recording's input.
pub fn input<'a>(desc: &'a Description, v: &EnergyComparison, text: &str) -> RecordingInput<'a> {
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
        input.series.push(Series::energy(
            Energy::Positive,
            &m.name,
            Times::Seconds(t.clone()),
            cum,
        ));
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
