//! What an energy comparison puts in its `.rrd`: each trajectory's robot (the
//! energy-optimal one solid, the others as ghosts), per joint its planned angles and
//! velocities, the prototype's motor torques and powers, the cumulative positive motor
//! energy (E_a+, `energy/positive/<trajectory>`), the DC bus and grid power
//! (`bus_power/<trajectory>`, `grid_power/<trajectory>`, the drive file's policy) with the
//! cumulative grid energy (`energy/grid/<trajectory>`), and the motor torque limits.

use super::EnergyComparison;
use crate::description::Description;
use crate::recording::{Energy, Quantity, RecordingInput, RobotMotion, Series, Times, paths};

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
        let (theta, dtheta): (Vec<Vec<f64>>, Vec<Vec<f64>>) = t
            .iter()
            .map(|&ti| {
                let (q, dq, _) = tr.at(ti);
                (q, dq)
            })
            .unzip();
        let col = |rows: &[Vec<f64>], k: usize| rows.iter().map(|r| r[k]).collect::<Vec<f64>>();
        let (angles, rates): (Vec<_>, Vec<_>) =
            (0..3).map(|k| (col(&theta, k), col(&dtheta, k))).unzip();
        let robot = RobotMotion::new(format!("plan_{}", m.name), Times::Seconds(t.clone()), theta)
            .with_tool_path("tcp");
        input.robots.push(if i == v.trajectories.len() - 1 {
            robot
        } else {
            robot.ghost()
        });
        for (k, (angle, rate)) in angles.into_iter().zip(rates).enumerate() {
            input.series.push(Series::joint(
                k,
                Quantity::Angle,
                &m.name,
                Times::Seconds(t.clone()),
                angle,
            ));
            input.series.push(Series::joint(
                k,
                Quantity::Velocity,
                &m.name,
                Times::Seconds(t.clone()),
                rate,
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
        // bus and grid power (the drive file's policy), cumulative grid energy
        let policy = crate::drives::Regeneration::ALL
            .iter()
            .position(|p| *p == v.policy)
            .expect("a policy");
        let grid: Vec<f64> = rec.samples.iter().map(|s| s.grid_power[policy]).collect();
        let bus: Vec<f64> = rec.samples.iter().map(|s| s.bus_power).collect();
        let mut acc = 0.0;
        let cum_grid: Vec<f64> = grid
            .iter()
            .enumerate()
            .map(|(j, p)| {
                if j > 0 {
                    acc += p * dt;
                }
                acc
            })
            .collect();
        let times = || Times::Seconds(t.clone());
        input
            .series
            .push(Series::new(paths::bus_power(&m.name), "W", times(), bus));
        input
            .series
            .push(Series::new(paths::grid_power(&m.name), "W", times(), grid));
        input
            .series
            .push(Series::energy(Energy::Grid, &m.name, times(), cum_grid));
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
