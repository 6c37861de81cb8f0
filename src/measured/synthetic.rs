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

/// The shipped example's recipe: delay, output samples (7 ms at 1 ms).
pub const LAG: usize = 7;
/// The shipped example's noise, link side (`tau<k>`) and motor side (`tm<k>`), N·m.
pub const SIGMA_TAU: f64 = 20.0;
pub const SIGMA_TM: f64 = 0.2;
/// The shipped example's seed.
pub const SEED: u64 = 12;

/// The shipped example's SYNTHETIC file: the prototype's reducer torques `tau1..3` and
/// motor torques `tm1..3` of a run (`t` its sample times) delayed by [`LAG`] samples,
/// with noise [`SIGMA_TAU`] / [`SIGMA_TM`] (seed [`SEED`]).
pub fn of_prototype(
    t: &[f64],
    rec: &crate::virtual_prototype::VpmRecord,
    scenario: &str,
) -> String {
    let s = &rec.samples;
    let mut channels = Vec::new();
    for k in 0..3 {
        let v = s.iter().map(|x| x.spring_torque[k]).collect();
        channels.push((format!("tau{}", k + 1), v));
    }
    for k in 0..3 {
        let v = s.iter().map(|x| x.motor_torque[k]).collect();
        channels.push((format!("tm{}", k + 1), v));
    }
    let recipe = Recipe {
        lag: LAG,
        sigma: vec![
            SIGMA_TAU, SIGMA_TAU, SIGMA_TAU, SIGMA_TM, SIGMA_TM, SIGMA_TM,
        ],
        seed: SEED,
        provenance: format!(
            "the virtual prototype's reducer torques tau1..3 (link side, N m) and motor torques tm1..3 (motor side, N m) of scenario {scenario}"
        ),
    };
    csv(t, &channels, &recipe)
}
