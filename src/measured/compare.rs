//! A measurement against the models and the prototype, on the run's output samples.
//!
//! * The measured channels are interpolated linearly onto the run's sample times
//!   inside the measured span (outside it a sample has no measured value).
//! * **Lag**: one lag for all channels, in whole output samples, maximising the sum
//!   over the torque channels (`tau<k>`, `tm<k>`) of their normalised
//!   cross-correlation with the prototype's (Pearson's r over the overlapping
//!   samples), searched over `|lag| <= min(MAX_LAG, N / 4)`. A positive lag `L` means
//!   the measurement comes late: `measured(t_i + L dt)` matches the prototype at
//!   `t_i`. Reported always; applied (the measurement compared at `i + L`) only with
//!   `align = true`.
//! * Per channel and source (each model, the prototype): max and RMS of
//!   `source - measured`, and the **energy error**: the work of the source's torque
//!   minus the measured torque's along the planned motion, `sum tau dtheta dt` (link
//!   side, `tau<k>`) or `sum T_m I dtheta dt` (motor side, `tm<k>`), signed, over the
//!   compared samples (J).
//! * `current<k>` (A), `power<k>` (W, electrical power of the axis) and `power_bus` (W)
//!   against the sources that have them through the drive model (`crate::drives`:
//!   `i = T_m / k_t`, `P = T_m w + copper + inverter`, the bus the axes' sum): the
//!   prototype records them, a model's follow from its motor torque at the planned
//!   motor speed. Their energy error is that of `k_t i` along the planned motor speed
//!   (current) or of the power itself, `sum P dt` (powers).

use super::{Kind, Measured};
use serde::Serialize;

/// Largest lag searched, output samples (0.25 s at 1 ms).
pub const MAX_LAG: usize = 250;

/// Why a channel is not compared.
pub const NO_SOURCE: &str = "not compared: no source has this quantity";

/// One source on the run's samples: per sample and joint, torques link side (`tau`)
/// and motor side (`tm`), N·m; with the drive model, currents (A, RMS, signed),
/// electrical axis powers (W) and the bus power (W, per sample).
pub struct Source<'a> {
    pub name: &'a str,
    pub tau: &'a [Vec<f64>],
    pub tm: &'a [Vec<f64>],
    pub current: Option<&'a [Vec<f64>]>,
    pub power: Option<&'a [Vec<f64>]>,
    pub bus: Option<&'a [f64]>,
}

/// The run a measurement is put against.
pub struct Run<'a> {
    /// Output sample times, s (uniform, period `dt`).
    pub t: &'a [f64],
    pub dt: f64,
    /// Planned link rates per sample and joint, rad/s.
    pub dq: &'a [Vec<f64>],
    /// Reduction ratio and torque constant k_t (N·m/A) per joint.
    pub ratio: &'a [f64],
    pub k_t: &'a [f64],
    /// The sources; `reference` (the prototype) is the one the lag is estimated on.
    pub sources: Vec<Source<'a>>,
    pub reference: usize,
}

/// One source against one channel.
#[derive(Debug, Clone, Serialize)]
pub struct SourceError {
    pub source: String,
    pub max_error: f64,
    pub rms_error: f64,
    /// Work of the measured and of the source's torque along the plan, and their
    /// difference (source - measured), J.
    pub work_measured: f64,
    pub work_source: f64,
    pub energy_error: f64,
}

/// One measured channel's comparison.
#[derive(Debug, Clone, Serialize)]
pub struct ChannelResult {
    pub channel: String,
    pub kind: Kind,
    /// Compared samples (0 when not compared).
    pub samples: usize,
    pub note: Option<String>,
    pub errors: Vec<SourceError>,
}

/// The whole comparison.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    pub file: String,
    /// The file says it is synthetic (not a measurement).
    pub synthetic: bool,
    /// Estimated lag, output samples and s, and the summed correlation there.
    pub lag_samples: i64,
    pub lag_s: f64,
    pub correlation: f64,
    pub lag_searched: usize,
    /// Whether the lag was applied (`align = true`).
    pub aligned: bool,
    pub channels: Vec<ChannelResult>,
    /// Per channel, the measurement on the run's samples as compared (NaN where there
    /// is none), for the CSV and the recording.
    #[serde(skip)]
    pub on_run: Vec<(String, Kind, Option<usize>, Vec<f64>)>,
}

/// `m` (times `mt`) linearly interpolated at `t`; NaN outside `[mt0, mt_last]`.
pub fn interpolate(mt: &[f64], m: &[f64], t: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(t.len());
    let mut k = 0;
    for &x in t {
        if x < mt[0] || x > mt[mt.len() - 1] {
            out.push(f64::NAN);
            continue;
        }
        while k + 2 < mt.len() && mt[k + 1] < x {
            k += 1;
        }
        while k > 0 && mt[k] > x {
            k -= 1;
        }
        let (a, b) = (mt[k], mt[k + 1]);
        let s = ((x - a) / (b - a)).clamp(0.0, 1.0);
        out.push(m[k] + s * (m[k + 1] - m[k]));
    }
    out
}

/// Pearson's r of `a[i + lag]` against `b[i]` over the samples where both exist.
fn correlation(a: &[f64], b: &[f64], lag: i64) -> Option<f64> {
    let n = a.len() as i64;
    let (lo, hi) = ((-lag).max(0), (n - lag).min(n));
    let pairs = (lo..hi)
        .map(|i| (a[(i + lag) as usize], b[i as usize]))
        .filter(|(x, _)| x.is_finite());
    let (mut c, mut sx, mut sy, mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for (x, y) in pairs {
        c += 1.0;
        sx += x;
        sy += y;
        sxx += x * x;
        syy += y * y;
        sxy += x * y;
    }
    if c < 3.0 {
        return None;
    }
    let cov = sxy - sx * sy / c;
    let vx = sxx - sx * sx / c;
    let vy = syy - sy * sy / c;
    (vx > 0.0 && vy > 0.0).then(|| cov / (vx * vy).sqrt())
}

/// The source's series of a channel (None: the channel has no model counterpart).
fn series(src: &Source, kind: Kind, joint: Option<usize>) -> Option<Vec<f64>> {
    if kind == Kind::PowerBus {
        return src.bus.map(|b| b.to_vec());
    }
    let j = joint?;
    let rows = match kind {
        Kind::Tau => src.tau,
        Kind::Tm => src.tm,
        Kind::Current => src.current?,
        Kind::Power => src.power?,
        Kind::PowerBus => return None,
    };
    Some(
        rows.iter()
            .map(|r| r.get(j).copied().unwrap_or(f64::NAN))
            .collect(),
    )
}

/// The lag maximising the summed correlation, and that sum.
fn estimate_lag(pairs: &[(Vec<f64>, Vec<f64>)], max_lag: usize) -> (i64, f64) {
    let mut best = (0i64, f64::NEG_INFINITY);
    for lag in -(max_lag as i64)..=(max_lag as i64) {
        let sum: f64 = pairs
            .iter()
            .filter_map(|(m, r)| correlation(m, r, lag))
            .sum();
        if sum > best.1 {
            best = (lag, sum);
        }
    }
    best
}

/// Put `measured` against the run's sources.
pub fn compare(measured: &Measured, run: &Run, align: bool) -> Comparison {
    let on: Vec<Vec<f64>> = measured
        .channels
        .iter()
        .map(|c| interpolate(&measured.t, &c.values, run.t))
        .collect();
    let reference = &run.sources[run.reference];
    let pairs: Vec<(Vec<f64>, Vec<f64>)> = measured
        .channels
        .iter()
        .zip(&on)
        .filter(|(c, _)| matches!(c.kind, Kind::Tau | Kind::Tm))
        .filter_map(|(c, m)| Some((m.clone(), series(reference, c.kind, c.joint)?)))
        .collect();
    let max_lag = MAX_LAG.min(run.t.len() / 4);
    let (lag, corr) = estimate_lag(&pairs, max_lag);
    let shift = if align { lag } else { 0 };
    let n = run.t.len() as i64;
    let shifted: Vec<Vec<f64>> = on
        .iter()
        .map(|m| {
            (0..n)
                .map(|i| {
                    let k = i + shift;
                    if (0..n).contains(&k) {
                        m[k as usize]
                    } else {
                        f64::NAN
                    }
                })
                .collect()
        })
        .collect();
    let channels = measured
        .channels
        .iter()
        .zip(&shifted)
        .map(|(c, m)| channel(c.name.clone(), c.kind, c.joint, m, run))
        .collect();
    Comparison {
        file: measured.file.clone(),
        synthetic: measured.synthetic,
        lag_samples: lag,
        lag_s: lag as f64 * run.dt,
        correlation: if corr.is_finite() { corr } else { 0.0 },
        lag_searched: max_lag,
        aligned: align,
        channels,
        on_run: measured
            .channels
            .iter()
            .zip(shifted)
            .map(|(c, m)| (c.name.clone(), c.kind, c.joint, m))
            .collect(),
    }
}

fn channel(name: String, kind: Kind, joint: Option<usize>, m: &[f64], run: &Run) -> ChannelResult {
    // the factor that turns the channel into power along the plan, W per unit
    let speed = |i: usize| {
        let Some(j) = joint else { return 1.0 };
        let w = run.dq[i].get(j).copied().unwrap_or(0.0);
        match kind {
            Kind::Tau => w,
            Kind::Tm => w * run.ratio[j],
            Kind::Current => w * run.ratio[j] * run.k_t[j],
            Kind::Power | Kind::PowerBus => 1.0,
        }
    };
    let mut samples = 0;
    let errors: Vec<SourceError> = run
        .sources
        .iter()
        .filter_map(|src| {
            let s = series(src, kind, joint)?;
            let (mut mx, mut ss, mut wm, mut ws, mut count) = (0.0f64, 0.0, 0.0, 0.0, 0);
            for i in 0..m.len().min(s.len()) {
                if !(m[i].is_finite() && s[i].is_finite()) {
                    continue;
                }
                let e = s[i] - m[i];
                mx = mx.max(e.abs());
                ss += e * e;
                wm += m[i] * speed(i) * run.dt;
                ws += s[i] * speed(i) * run.dt;
                count += 1;
            }
            samples = count;
            Some(SourceError {
                source: src.name.to_string(),
                max_error: mx,
                rms_error: (ss / count.max(1) as f64).sqrt(),
                work_measured: wm,
                work_source: ws,
                energy_error: ws - wm,
            })
        })
        .collect();
    ChannelResult {
        channel: name,
        kind,
        samples,
        note: if errors.is_empty() {
            Some(NO_SOURCE.into())
        } else {
            (samples == 0).then(|| "no sample of the run inside the measured span".into())
        },
        errors,
    }
}
