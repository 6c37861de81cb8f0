//! CSV trajectory files, read line by line: a streaming table reader (header, finite
//! numbers, positions of every field for the errors) shared with the measured files,
//! and the trajectory columns on top of it.

use super::{FileError, MAX_SAMPLES, Origin, Quantity, Samples, column_of};
use std::io::BufRead;
use std::path::Path;

/// The header of a table: column names and the 1-based character column of each.
pub struct Header {
    pub names: Vec<String>,
    pub columns: Vec<usize>,
    pub line: usize,
}

/// One data row: its line, its values (all finite) and each field's column.
pub struct Row<'a> {
    pub line: usize,
    pub values: &'a [f64],
    pub columns: &'a [usize],
}

/// Split a line at commas: each field's byte range (trimmed) and its 1-based
/// character column.
fn fields(line: &str, out: &mut Vec<(std::ops::Range<usize>, usize)>) {
    out.clear();
    let mut start = 0;
    let ascii = line.is_ascii();
    for (i, c) in line
        .char_indices()
        .chain(std::iter::once((line.len(), ',')))
    {
        if c == ',' {
            let raw = &line[start..i];
            let a = start + (raw.len() - raw.trim_start().len());
            let b = (start + raw.trim_end().len()).max(a);
            let col = if ascii { a } else { line[..a].chars().count() } + 1;
            out.push((a..b, col));
            start = i + 1;
        }
    }
}

/// What [`read_table`] hands on: the header once, then every data row.
pub enum Event<'a> {
    Header(&'a Header),
    Row(&'a Row<'a>),
}

/// Read a CSV table: `on` sees the header once, then every data row (values finite,
/// as many as the header has columns). Comment lines (`#`) and blank lines are
/// skipped. Errors name the file, line and column.
pub fn read_table(
    path: &Path,
    on: &mut dyn FnMut(Event) -> Result<(), FileError>,
) -> Result<(), FileError> {
    let file = path.display().to_string();
    let read_err = |e: std::io::Error| FileError::Read {
        file: file.clone(),
        message: e.to_string(),
    };
    let f = std::fs::File::open(path).map_err(read_err)?;
    let mut reader = std::io::BufReader::with_capacity(1 << 16, f);
    let mut buf = String::new();
    let mut line_no = 0;
    let mut names: Option<Vec<String>> = None;
    let mut split = Vec::new();
    let mut values = Vec::new();
    let mut columns = Vec::new();
    loop {
        buf.clear();
        let read = reader.read_line(&mut buf).map_err(|e| FileError::Read {
            file: file.clone(),
            message: format!("line {}: {e}", line_no + 1),
        })?;
        if read == 0 {
            break;
        }
        line_no += 1;
        let line = buf.trim_end_matches(['\n', '\r']);
        if line.trim().is_empty() || line.trim_start().starts_with('#') {
            continue;
        }
        fields(line, &mut split);
        let Some(names) = &names else {
            let h = Header {
                names: split
                    .iter()
                    .map(|(r, _)| line[r.clone()].to_string())
                    .collect(),
                columns: split.iter().map(|(_, c)| *c).collect(),
                line: line_no,
            };
            on(Event::Header(&h))?;
            names = Some(h.names);
            continue;
        };
        if split.len() != names.len() {
            let col = split.last().map(|(_, c)| *c).unwrap_or(1);
            return Err(FileError::at(
                &file,
                line_no,
                col,
                format!(
                    "{} fields, but the header has {} columns",
                    split.len(),
                    names.len()
                ),
            ));
        }
        values.clear();
        columns.clear();
        for (k, (range, col)) in split.iter().enumerate() {
            let text = &line[range.clone()];
            let x: f64 = text.parse().map_err(|_| {
                FileError::at(
                    &file,
                    line_no,
                    *col,
                    format!("column '{}': '{text}' is not a number", names[k]),
                )
            })?;
            if !x.is_finite() {
                return Err(FileError::at(
                    &file,
                    line_no,
                    *col,
                    format!("column '{}': {text} is not finite", names[k]),
                ));
            }
            values.push(x);
            columns.push(*col);
        }
        on(Event::Row(&Row {
            line: line_no,
            values: &values,
            columns: &columns,
        }))?;
    }
    if names.is_none() {
        return Err(FileError::whole(&file, "empty: no header line"));
    }
    Ok(())
}

/// Where each column of a trajectory file goes.
#[derive(Clone, Copy)]
enum Slot {
    Time,
    Joint(Quantity, usize),
}

/// The header of a trajectory file => each column's slot, and whether velocities and
/// accelerations are given (for every joint, or an error).
fn slots(file: &str, h: &Header, active: &[String]) -> Result<(Vec<Slot>, bool, bool), FileError> {
    let n = active.len();
    let mut seen: Vec<Option<usize>> = vec![None; 1 + 3 * n];
    let mut slots = Vec::with_capacity(h.names.len());
    for (k, name) in h.names.iter().enumerate() {
        let at = |m: String| FileError::at(file, h.line, h.columns[k], m);
        let (slot, key) = if name == "t" {
            (Slot::Time, 0)
        } else if let Some((qty, j)) = column_of(name, active) {
            let off = match qty {
                Quantity::Position => 0,
                Quantity::Velocity => 1,
                Quantity::Acceleration => 2,
            };
            (Slot::Joint(qty, j), 1 + off * n + j)
        } else {
            return Err(at(format!(
                "unknown column '{name}': expected t, theta1..theta{n} or a joint of {active:?}, with d / dd prefixes for rates"
            )));
        };
        if let Some(first) = seen[key] {
            return Err(at(format!(
                "column '{name}' repeats column '{}' (the same quantity)",
                h.names[first]
            )));
        }
        seen[key] = Some(k);
        slots.push(slot);
    }
    let missing = |what: &str| FileError::at(file, h.line, 1, what.to_string());
    if seen[0].is_none() {
        return Err(missing("no column 't' (time, s)"));
    }
    for j in 0..n {
        if seen[1 + j].is_none() {
            return Err(missing(&format!(
                "joint {} ({}) has no position column (theta{} or {})",
                j + 1,
                active[j],
                j + 1,
                active[j]
            )));
        }
    }
    let mut given = [false; 2];
    for (g, off) in given.iter_mut().zip([1, 2]) {
        let count = (0..n).filter(|j| seen[1 + off * n + j].is_some()).count();
        if count != 0 && count != n {
            let what = if off == 1 {
                "velocities"
            } else {
                "accelerations"
            };
            return Err(missing(&format!(
                "{what} are given for {count} of {n} joints: give them for every joint or none"
            )));
        }
        *g = count == n;
    }
    Ok((slots, given[0], given[1]))
}

/// Read a CSV trajectory file (see the module doc of [`super`]).
pub fn read(path: &Path, active: &[String]) -> Result<Samples, FileError> {
    let file = path.display().to_string();
    let n = active.len();
    let mut out = Samples {
        file: file.clone(),
        n,
        t: Vec::new(),
        q: Vec::new(),
        dq: None,
        ddq: None,
        origin: Vec::new(),
    };
    let mut layout: Vec<Slot> = Vec::new();
    let mut time_col = 0;
    let mut dq = Vec::new();
    let mut ddq = Vec::new();
    let (mut has_v, mut has_a) = (false, false);
    let mut on = |ev: Event| {
        let r = match ev {
            Event::Header(h) => {
                let (s, v, a) = slots(&file, h, active)?;
                time_col = s.iter().position(|x| matches!(x, Slot::Time)).unwrap_or(0);
                (layout, has_v, has_a) = (s, v, a);
                return Ok(());
            }
            Event::Row(r) => r,
        };
        if out.t.len() >= MAX_SAMPLES {
            return Err(FileError::at(
                &file,
                r.line,
                1,
                format!("more than {MAX_SAMPLES} samples"),
            ));
        }
        let base = out.q.len();
        out.q.resize(base + n, 0.0);
        if has_v {
            dq.resize(base + n, 0.0);
        }
        if has_a {
            ddq.resize(base + n, 0.0);
        }
        for (k, slot) in layout.iter().enumerate() {
            let x = r.values[k];
            match *slot {
                Slot::Time => out.t.push(x),
                Slot::Joint(Quantity::Position, j) => out.q[base + j] = x,
                Slot::Joint(Quantity::Velocity, j) => dq[base + j] = x,
                Slot::Joint(Quantity::Acceleration, j) => ddq[base + j] = x,
            }
        }
        out.origin.push(Origin {
            line: r.line,
            column: r.columns[time_col],
        });
        Ok(())
    };
    read_table(path, &mut on)?;
    if has_v {
        out.dq = Some(dq);
    }
    if has_a {
        out.ddq = Some(ddq);
    }
    Ok(out)
}
