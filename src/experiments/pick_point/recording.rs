//! What a pick-point search puts in its `.rrd`: the candidates coloured by their score (J_S, or E_grid,S with the grid objective), the
//! optimum and the edge point, the whole stack played from the optimum task after
//! task, and the stack as a wireframe.

use super::SearchOutcome;
use crate::description::Description;
use crate::recording::{BoxSet, PointColors, PointSet, RecordingInput, RobotMotion, Times};

/// The recording's input.
pub fn input<'a>(desc: &'a Description, v: &SearchOutcome, text: &str) -> RecordingInput<'a> {
    let mut input = RecordingInput::new(desc, v.scenario.clone());
    input.summary = text.to_string();
    let pts: Vec<[f64; 3]> = v.candidates.iter().map(|c| c.point).collect();
    let vals: Vec<Option<f64>> = v
        .candidates
        .iter()
        .map(|c| if c.feasible { Some(c.score) } else { None })
        .collect();
    input.points.push(PointSet::new(
        "candidates",
        pts,
        PointColors::Value(vals),
        0.012,
    ));
    if let Some(r) = &v.refined {
        input.points.push(PointSet::new(
            "optimum",
            vec![r.point],
            PointColors::Uniform([255, 40, 40, 255]),
            0.04,
        ));
    }
    if let Some(e) = &v.edge {
        input.points.push(PointSet::new(
            "edge_point",
            vec![e.point],
            PointColors::Uniform([255, 170, 0, 255]),
            0.04,
        ));
    }
    // the whole stack from the optimum, task after task, playable on sim_time (20 ms)
    if let Some(c) = &v.comparison {
        let dt = 0.02;
        let (mut times, mut theta) = (Vec::new(), Vec::new());
        let mut t0 = 0.0;
        let mut st = vec![[0.0; 4]; 3];
        for task in &c.tasks {
            let dur = task.poly7.duration;
            let steps = (dur / dt).ceil() as usize;
            for i in 0..=steps {
                let t = dur * i as f64 / steps as f64;
                task.state(t, &mut st);
                times.push(t0 + t);
                theta.push(vec![st[0][0], st[1][0], st[2][0], 0.0]);
            }
            t0 += dur + dt;
        }
        input.robots.push(
            RobotMotion::new("optimum", Times::Seconds(times), theta)
                .with_tool_path(v.tool_frame.clone()),
        );
    }
    let boxes = v.stack.boxes();
    let mut stack = BoxSet::new(
        "stack",
        boxes.iter().map(|b| b.center).collect(),
        v.stack.box_size,
        [184, 140, 90, 255],
    );
    // wireframe, so the candidate points behind the stack stay visible
    stack.wireframe = true;
    input.boxes.push(stack);
    input
}
