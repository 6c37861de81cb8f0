//! Small statistics the reports share: reductions against a baseline, mean and sample
//! standard deviation.

/// Reduction of `x` against `base`, per cent.
pub fn reduction(base: f64, x: f64) -> f64 {
    100.0 * (base - x) / base
}

/// Mean and sample standard deviation (NaN for no values).
pub fn mean_std(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    if x.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let m = x.iter().sum::<f64>() / n;
    let v = if x.len() > 1 {
        x.iter().map(|a| (a - m).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    (m, v.sqrt())
}
