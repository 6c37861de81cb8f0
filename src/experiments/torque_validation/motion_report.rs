//! The report's parts about the played motion and the measurement: a played file's
//! facts, the limits the motion exceeds, its energies (J, E of the rigid model and the
//! prototype's E_a), and the measured data against every model and the prototype
//! (text, `*_measured_*` CSV columns).

use super::TorqueValidation;
use crate::csv::Csv;
use crate::measured::Kind;
use crate::virtual_prototype::MOVING_START_SPEED;
use std::fmt::Write as _;

/// The played file, the limits exceeded and the energies.
pub fn motion(s: &mut String, v: &TorqueValidation) {
    if let Some(f) = &v.file {
        let _ = writeln!(
            s,
            "file: {} ({} samples, {:?}, first time {} s is the run's t = 0, span {:.6} s)",
            f.path, f.samples, f.interpolation, f.t0, f.span
        );
        if f.starts_moving {
            let _ = writeln!(
                s,
                "  starts in motion ({} at {:.4} rad/s): the prototype starts at the first sample's rates with the reducers deflected for the dynamic load",
                f.start_speed_joint, f.start_speed
            );
        }
        if f.end_speed > MOVING_START_SPEED {
            let _ = writeln!(
                s,
                "  note: the file ends moving ({} at {:.4} rad/s); the prototype then holds its last position",
                f.end_speed_joint, f.end_speed
            );
        }
    }
    if v.exceeded.is_empty() {
        let _ = writeln!(
            s,
            "limits: the plan stays within every joint, speed and combined limit"
        );
    } else {
        let _ = writeln!(s, "limits exceeded by the plan (reported, not refused):");
        for e in &v.exceeded {
            let _ = writeln!(
                s,
                "  {} {}: {:.4} at t = {:.3} s (limit {:.4}; first at {:.3} s, {} samples)",
                e.kind, e.joint, e.value, e.time, e.limit, e.first_time, e.samples
            );
        }
    }
    let vs = &v.vpm.summary;
    let grid: Vec<String> = vs
        .energy
        .grid
        .iter()
        .map(|g| format!("{:.2} J ({})", g.grid, g.policy.name()))
        .collect();
    let _ = writeln!(
        s,
        "energies: J = {:.4e} N^2 m^2 s (eq. (10)), E = {:.2} J (eq. (9)), rigid model, joints 1-3, over the motion; prototype E_a = {:.2} J signed, {:.2} J positive-only (eq. (23), all joints, motion and settle), grid energy {}",
        v.energy.j,
        v.energy.e,
        vs.energy_signed,
        vs.energy_positive,
        grid.join(", ")
    );
}

/// The measured data against the models and the prototype.
pub fn measured(s: &mut String, v: &TorqueValidation) {
    let Some(c) = &v.measured else { return };
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "measured: {}{} - lag estimate {} samples ({:+.4} s, summed correlation {:.4}, searched +-{} samples), {}",
        c.file,
        if c.synthetic {
            " (SYNTHETIC, not a measurement: the file says so)"
        } else {
            ""
        },
        c.lag_samples,
        c.lag_s,
        c.correlation,
        c.lag_searched,
        if c.aligned {
            "applied (align = true)"
        } else {
            "not applied (align = false)"
        }
    );
    let _ = writeln!(
        s,
        "{:<12} {:<14} {:>12} {:>12} {:>14}   (source - measured; energy: work along the plan, J)",
        "channel", "source", "max", "RMS", "energy error"
    );
    for ch in &c.channels {
        if let Some(note) = &ch.note {
            let _ = writeln!(s, "{:<12} {note}", ch.channel);
        }
        for e in &ch.errors {
            let _ = writeln!(
                s,
                "{:<12} {:<14} {:>12.3} {:>12.3} {:>14.3}",
                ch.channel, e.source, e.max_error, e.rms_error, e.energy_error
            );
        }
    }
}

/// `<kind>_measured_<k>` columns (NaN, an empty field, where there is no measured
/// value; shifted by the lag when aligned).
pub fn csv_columns(csv: &mut Csv, v: &TorqueValidation) {
    let Some(c) = &v.measured else { return };
    for (name, kind, joint, values) in &c.on_run {
        let col = match (kind, joint) {
            (Kind::PowerBus, _) => "power_bus_measured".to_string(),
            (k, Some(j)) => format!("{}_measured_{}", prefix(*k), j + 1),
            (_, None) => format!("{name}_measured"),
        };
        csv.push(col, values.clone());
    }
}

/// The column prefix of a measured kind.
pub fn prefix(k: Kind) -> &'static str {
    match k {
        Kind::Tau => "tau",
        Kind::Tm => "tm",
        Kind::Current => "current",
        Kind::Power => "power",
        Kind::PowerBus => "power_bus",
    }
}
