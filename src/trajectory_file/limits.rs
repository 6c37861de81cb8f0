//! Limits a played motion exceeds, reported and not refused: per active joint the
//! URDF position range and speed limit, and the loop sidecar's combined limits (the
//! parallelogram's), each as the joint or limit, the worst value and its time, the
//! first time and the number of samples beyond it.

use crate::description::{Description, LoopSidecar};
use serde::Serialize;

/// The limits a motion is checked against.
#[derive(Debug, Clone)]
pub struct Limits {
    pub names: Vec<String>,
    /// rad
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
    /// rad/s
    pub speed: Vec<f64>,
    /// name, coefficient per active joint, lower, upper (rad)
    pub combined: Vec<(String, Vec<f64>, f64, f64)>,
}

impl Limits {
    /// The active joints' URDF limits and the sidecar's combined limits.
    pub fn of(desc: &Description, loops: &LoopSidecar) -> Self {
        let names: Vec<String> = desc.active_names().iter().map(|s| s.to_string()).collect();
        let joint = |k: usize| &desc.joints[desc.active[k]];
        let n = names.len();
        let combined = loops
            .combined_limit
            .iter()
            .map(|c| {
                let mut coeff = vec![0.0; n];
                for (name, a) in c.joints.iter().zip(&c.coefficients) {
                    if let Some(k) = names.iter().position(|x| x == name) {
                        coeff[k] += a;
                    }
                }
                (c.name.clone(), coeff, c.lower, c.upper)
            })
            .collect();
        Limits {
            lower: (0..n).map(|k| joint(k).lower).collect(),
            upper: (0..n).map(|k| joint(k).upper).collect(),
            speed: (0..n).map(|k| joint(k).velocity).collect(),
            names,
            combined,
        }
    }
}

/// One limit exceeded.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Exceedance {
    /// `position`, `speed` or `combined`.
    pub kind: &'static str,
    /// The joint (URDF name), or the combined limit's name.
    pub joint: String,
    /// The value furthest beyond the limit (rad or rad/s), its time (s) and the limit.
    pub value: f64,
    pub time: f64,
    pub limit: f64,
    pub first_time: f64,
    pub samples: usize,
}

/// Running worst case of one limit.
struct Tracker {
    worst: Option<(f64, f64, f64, f64)>,
    first: f64,
    count: usize,
}

impl Tracker {
    fn new() -> Self {
        Tracker {
            worst: None,
            first: 0.0,
            count: 0,
        }
    }
    // value at t against [lo, hi]
    fn see(&mut self, t: f64, x: f64, lo: f64, hi: f64) {
        let over = if x > hi {
            x - hi
        } else if x < lo {
            lo - x
        } else {
            return;
        };
        if self.count == 0 {
            self.first = t;
        }
        self.count += 1;
        let lim = if x > hi { hi } else { lo };
        if self.worst.is_none_or(|w| over > w.0) {
            self.worst = Some((over, x, t, lim));
        }
    }
    fn done(self, kind: &'static str, joint: &str) -> Option<Exceedance> {
        let (_, value, time, limit) = self.worst?;
        Some(Exceedance {
            kind,
            joint: joint.to_string(),
            value,
            time,
            limit,
            first_time: self.first,
            samples: self.count,
        })
    }
}

/// Every limit the samples (`t`, `q[i][j]`, `dq[i][j]`) exceed.
pub fn exceeded(lim: &Limits, t: &[f64], q: &[Vec<f64>], dq: &[Vec<f64>]) -> Vec<Exceedance> {
    let n = lim.names.len();
    let mut pos: Vec<Tracker> = (0..n).map(|_| Tracker::new()).collect();
    let mut spd: Vec<Tracker> = (0..n).map(|_| Tracker::new()).collect();
    let mut comb: Vec<Tracker> = lim.combined.iter().map(|_| Tracker::new()).collect();
    for i in 0..t.len() {
        for j in 0..n.min(q[i].len()) {
            pos[j].see(t[i], q[i][j], lim.lower[j], lim.upper[j]);
            spd[j].see(t[i], dq[i][j], -lim.speed[j], lim.speed[j]);
        }
        for (c, (_, coeff, lo, hi)) in lim.combined.iter().enumerate() {
            let x: f64 = coeff.iter().zip(&q[i]).map(|(a, b)| a * b).sum();
            comb[c].see(t[i], x, *lo, *hi);
        }
    }
    let mut out = Vec::new();
    for (j, (p, s)) in pos.into_iter().zip(spd).enumerate() {
        out.extend(p.done("position", &lim.names[j]));
        out.extend(s.done("speed", &lim.names[j]));
    }
    for (c, tr) in comb.into_iter().enumerate() {
        out.extend(tr.done("combined", &lim.combined[c].0));
    }
    out
}
