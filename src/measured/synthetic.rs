//! SYNTHETIC measured files: **not measurements**. We have no measurements of a real
//! palletizer; to exercise the comparison, this writes a run's own output (e.g. the
//! prototype's torques) delayed by a whole number of samples and with seeded Gaussian
//! noise, in the measured-file format, with a header comment saying so. The
//! comparison must then find the lag and the noise level again
//! (`tests/measured.rs`); agreement with such a file says nothing about the models.

use crate::rng::SplitMix64;
use std::fmt::Write;

/// How a synthetic file is made.
#[derive(Debug, Clone)]
pub struct Recipe {
    /// Delay, samples: row i carries the source at sample `i - lag` (the first value
    /// held before it).
    pub lag: usize,
    /// Noise standard deviation per channel, in the channel's unit.
    pub sigma: Vec<f64>,
    pub seed: u64,
    /// What the source was (written into the header comment).
    pub provenance: String,
}

/// A standard normal variate (Box-Muller).
fn normal(rng: &mut SplitMix64) -> f64 {
    let u1 = rng.uniform().max(f64::MIN_POSITIVE);
    let u2 = rng.uniform();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The CSV text: `t`, then each `(name, values)` channel, delayed and noisy.
pub fn csv(t: &[f64], channels: &[(String, Vec<f64>)], r: &Recipe) -> String {
    let mut rng = SplitMix64::new(r.seed);
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# SYNTHETIC DATA, NOT A MEASUREMENT: {}, delayed by {} samples, with seeded Gaussian noise (seed {}, sigma {:?} per channel). Written by palletizer_energy::measured::synthetic.",
        r.provenance, r.lag, r.seed, r.sigma
    );
    out.push('t');
    for (name, _) in channels {
        let _ = write!(out, ",{name}");
    }
    out.push('\n');
    for (i, ti) in t.iter().enumerate() {
        let _ = write!(out, "{ti}");
        let src = i.saturating_sub(r.lag);
        for (c, (_, v)) in channels.iter().enumerate() {
            let x = v[src] + r.sigma.get(c).copied().unwrap_or(0.0) * normal(&mut rng);
            let _ = write!(out, ",{x}");
        }
        out.push('\n');
    }
    out
}
