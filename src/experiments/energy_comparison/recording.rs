//! What an energy comparison puts in its `.rrd`: each trajectory's robot (the
//! grid-optimal one, the last, solid; the others as ghosts), per joint its planned angles and
//! velocities, the prototype's motor torques and powers, the cumulative positive motor
//! energy (E_a+, `energy/positive/<trajectory>`), the DC bus and grid power
//! (`bus_power/<trajectory>`, `grid_power/<trajectory>`, the drive file's policy) with the
//! cumulative grid energy (`energy/grid/<trajectory>`), the motor torque limits, and the
//! return moves after their tasks on the cycle's time line (`return_<trajectory>`).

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
        power(&mut input, &m.name, rec, v.policy, 0.0);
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
    input.boxes.extend(v.cell.iter().cloned());
    let t = v.records[0].times();
    crate::experiments::clearance::record(&mut input, &t, &v.checks);
    if let Some(r) = &v.returns {
        returns(&mut input, r, v.policy, t_end);
    }
    input
}

/// Bus and grid power of `rec` (the drive file's policy `policy`) with the cumulative
/// grid energy, as trajectory `name`'s, its times shifted by `offset` s.
fn power(
    input: &mut RecordingInput,
    name: &str,
    rec: &crate::virtual_prototype::VpmRecord,
    policy: crate::drives::Regeneration,
    offset: f64,
) {
    let t: Vec<f64> = rec.times().iter().map(|x| x + offset).collect();
    let dt = rec.output_dt;
    // bus and grid power (the drive file's policy), cumulative grid energy
    let policy = crate::drives::Regeneration::ALL
        .iter()
        .position(|p| *p == policy)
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
        .push(Series::new(paths::bus_power(name), "W", times(), bus));
    input
        .series
        .push(Series::new(paths::grid_power(name), "W", times(), grid));
    input
        .series
        .push(Series::energy(Energy::Grid, name, times(), cum_grid));
}

/// The return moves on the cycle's time line: each starts where its task's run ends
/// (`offset`, s), drawn as a ghost without the payload, with its bus and grid power, its
/// cumulative grid energy and its clearance (`return_<trajectory>`).
fn returns(
    input: &mut RecordingInput,
    r: &super::returns::Returns,
    policy: crate::drives::Regeneration,
    offset: f64,
) {
    for ((tr, rec), c) in r.trajectories.iter().zip(&r.records).zip(&r.checks) {
        let name = format!("return_{}", tr.name());
        let t = rec.times();
        let theta: Vec<Vec<f64>> = t.iter().map(|&ti| tr.at(ti).0).collect();
        let shifted: Vec<f64> = t.iter().map(|x| x + offset).collect();
        let times = || Times::Seconds(shifted.clone());
        let robot = RobotMotion::new(format!("plan_{name}"), times(), theta)
            .with_tool_path("tcp")
            .ghost()
            .hiding(r.payload_link.clone());
        input.robots.push(robot);
        power(input, &name, rec, policy, offset);
        crate::experiments::clearance::record(input, &shifted, std::slice::from_ref(c));
    }
}
