//! Measured data: a CSV of what a real robot (or a stand-in) measured, read and
//! checked, and put against the models and the prototype ([`compare`]).
//!
//! # File
//!
//! A header, then one row per sample; `#` lines and blank lines are skipped. Columns:
//! `t` (s, strictly increasing, in the trajectory's time base: the run's `t = 0` is the
//! start of the motion, or for `profile = "file"` the trajectory file's first time,
//! which the measured times are shifted by as well), and any of
//!
//! | column | unit | what |
//! |---|---|---|
//! | `tau<k>` | N·m, link side | joint torque (reducer output) |
//! | `tm<k>` | N·m, motor side | motor torque |
//! | `current<k>` | A | motor current, RMS, signed with the torque (compared through k_t of the drive model) |
//! | `power<k>` | W | electrical power of axis k, as a drive reports it |
//! | `power_bus` | W | DC bus power |
//!
//! with k = 1..n over the active joints. Errors name the file, line and column: an
//! unknown or repeated column, no `t`, no channel, a value that is not a finite
//! number, time not increasing, fewer than [`MIN_SAMPLES`] rows, and a time span that
//! does not overlap the run's.

pub mod compare;
pub mod synthetic;

use crate::trajectory_file::csv::{Event, read_table};
use crate::trajectory_file::{FileError, Origin};
use std::path::Path;

/// Fewest rows of a measured file.
pub const MIN_SAMPLES: usize = 2;

/// What a measured channel is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// Link-side joint torque, N·m.
    Tau,
    /// Motor-side motor torque, N·m.
    Tm,
    /// Motor current, A.
    Current,
    /// Electrical power of one axis, W.
    Power,
    /// DC bus power, W.
    PowerBus,
}

/// One measured column.
#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    pub name: String,
    pub kind: Kind,
    /// Joint index (0-based); None for the bus.
    pub joint: Option<usize>,
    pub values: Vec<f64>,
}

/// A measured file.
#[derive(Debug, Clone, PartialEq)]
pub struct Measured {
    pub file: String,
    pub t: Vec<f64>,
    pub channels: Vec<Channel>,
    /// Line and column of each row's time.
    pub origin: Vec<Origin>,
    /// Whether the file's first line says it is synthetic (`# SYNTHETIC ...`, as
    /// [`synthetic`] writes it); the report repeats it.
    pub synthetic: bool,
}

/// A column name => its kind and joint, for `n` active joints.
pub fn channel_of(name: &str, n: usize) -> Option<(Kind, Option<usize>)> {
    if name == "power_bus" {
        return Some((Kind::PowerBus, None));
    }
    for (prefix, kind) in [
        ("tau", Kind::Tau),
        ("tm", Kind::Tm),
        ("current", Kind::Current),
        ("power", Kind::Power),
    ] {
        if let Some(k) = name
            .strip_prefix(prefix)
            .and_then(|r| r.parse::<usize>().ok())
            && (1..=n).contains(&k)
            && !name[prefix.len()..].starts_with('0')
        {
            return Some((kind, Some(k - 1)));
        }
    }
    None
}

/// Read and check a measured file for a robot of `n` active joints.
pub fn read(path: &Path, n: usize) -> Result<Measured, FileError> {
    let file = path.display().to_string();
    let mut out = Measured {
        file: file.clone(),
        t: Vec::new(),
        channels: Vec::new(),
        origin: Vec::new(),
        synthetic: false,
    };
    let mut time_col = usize::MAX;
    let mut slot: Vec<Option<usize>> = Vec::new();
    let mut on = |ev: Event| match ev {
        Event::Header(h) => {
            for (k, name) in h.names.iter().enumerate() {
                let at = |m: String| FileError::at(&file, h.line, h.columns[k], m);
                if h.names[..k].contains(name) {
                    return Err(at(format!("column '{name}' is given twice")));
                }
                if name == "t" {
                    time_col = k;
                    slot.push(None);
                    continue;
                }
                let (kind, joint) = channel_of(name, n).ok_or_else(|| {
                    at(format!(
                        "unknown column '{name}': expected t, tau<k>, tm<k>, current<k>, power<k> (k = 1..{n}) or power_bus"
                    ))
                })?;
                slot.push(Some(out.channels.len()));
                out.channels.push(Channel {
                    name: name.clone(),
                    kind,
                    joint,
                    values: Vec::new(),
                });
            }
            if time_col == usize::MAX {
                return Err(FileError::at(&file, h.line, 1, "no column 't' (time, s)"));
            }
            if out.channels.is_empty() {
                return Err(FileError::at(&file, h.line, 1, "no measured column"));
            }
            Ok(())
        }
        Event::Row(r) => {
            let t = r.values[time_col];
            let o = Origin {
                line: r.line,
                column: r.columns[time_col],
            };
            if let Some(&prev) = out.t.last()
                && !(t > prev)
            {
                return Err(FileError::at(
                    &file,
                    o.line,
                    o.column,
                    format!("time {t} s does not increase (the row before is at {prev} s)"),
                ));
            }
            out.t.push(t);
            out.origin.push(o);
            for (k, s) in slot.iter().enumerate() {
                if let Some(c) = s {
                    out.channels[*c].values.push(r.values[k]);
                }
            }
            Ok(())
        }
    };
    read_table(path, &mut on)?;
    out.synthetic = first_line_says_synthetic(path);
    if out.t.len() < MIN_SAMPLES {
        return Err(FileError::whole(
            &file,
            format!(
                "{} rows: a measured file needs at least {MIN_SAMPLES}",
                out.t.len()
            ),
        ));
    }
    Ok(out)
}

fn first_line_says_synthetic(path: &Path) -> bool {
    use std::io::{BufRead, Read};
    let Ok(f) = std::fs::File::open(path) else {
        return false;
    };
    let mut line = String::new();
    let _ = std::io::BufReader::new(f).take(4096).read_line(&mut line);
    line.trim_start().starts_with("# SYNTHETIC")
}

impl Measured {
    /// Shift every time by `-t0` (into the run's time base).
    pub fn shift(&mut self, t0: f64) {
        for t in &mut self.t {
            *t -= t0;
        }
    }

    /// An error unless the file's span overlaps `[0, t_end]` (pointing at its first
    /// row, or its last when it ends before 0).
    pub fn check_overlap(&self, t_end: f64) -> Result<(), FileError> {
        let (a, b) = (self.t[0], self.t[self.t.len() - 1]);
        if b > 0.0 && a < t_end {
            return Ok(());
        }
        let o = if b <= 0.0 {
            self.origin[self.origin.len() - 1]
        } else {
            self.origin[0]
        };
        Err(FileError::at(
            &self.file,
            o.line,
            o.column,
            format!(
                "the measurement spans [{a}, {b}] s (in the run's time base), the run [0, {t_end}] s: they do not overlap"
            ),
        ))
    }
}
