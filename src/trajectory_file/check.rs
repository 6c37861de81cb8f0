//! The checks of a read trajectory file that need more than one value: time strictly
//! increasing, enough samples, a time span within the scenario limit, and no jump
//! (a step larger than [`JUMP_FACTOR`] times the speed limit times the spacing).

use super::{FileError, JUMP_FACTOR, MIN_SAMPLES, Samples};

/// Longest time span of a file, s (the scenario's longest motion: an hour).
pub const MAX_SPAN: f64 = 3600.0;

/// Check `s`; `v_max` is the URDF speed limit per joint (rad/s; a limit that is not
/// positive and finite skips the jump check of that joint).
pub fn samples(s: &Samples, v_max: &[f64]) -> Result<(), FileError> {
    let at = |i: usize, m: String| {
        let o = s.origin[i];
        FileError::at(&s.file, o.line, o.column, m)
    };
    if s.len() < MIN_SAMPLES {
        return Err(FileError::whole(
            &s.file,
            format!(
                "{} samples: a trajectory file needs at least {MIN_SAMPLES}",
                s.len()
            ),
        ));
    }
    for i in 0..s.len() {
        if !s.t[i].is_finite() {
            return Err(at(i, format!("time {} is not finite", s.t[i])));
        }
        if i > 0 && !(s.t[i] > s.t[i - 1]) {
            return Err(at(
                i,
                format!(
                    "time {} s does not increase (the sample before is at {} s)",
                    s.t[i],
                    s.t[i - 1]
                ),
            ));
        }
    }
    let span = s.t[s.len() - 1] - s.t[0];
    if span > MAX_SPAN {
        return Err(at(
            s.len() - 1,
            format!("the file spans {span} s, more than the limit of {MAX_SPAN} s"),
        ));
    }
    let n = s.n;
    for i in 1..s.len() {
        let h = s.t[i] - s.t[i - 1];
        for j in 0..n {
            let v = v_max.get(j).copied().unwrap_or(f64::INFINITY);
            if !(v.is_finite() && v > 0.0) {
                continue;
            }
            let step = (s.q[i * n + j] - s.q[(i - 1) * n + j]).abs();
            if step > JUMP_FACTOR * v * h {
                return Err(at(
                    i,
                    format!(
                        "joint {}: a jump of {step:.6} rad in {h} s ({:.1} rad/s), more than {JUMP_FACTOR} times its speed limit {v} rad/s: no bounded-acceleration motion makes it",
                        j + 1,
                        step / h
                    ),
                ));
            }
        }
    }
    Ok(())
}
