//! A CSV table built column by column, written with the shortest round-trip formatting
//! of every f64 (so a value read back is bit-identical); a NaN is an empty field (no
//! value, e.g. a measured column outside the measured span).

use std::fmt::Write as _;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum CsvError {
    #[error("column '{column}' has {rows} rows, expected {expected}")]
    Ragged {
        column: String,
        rows: usize,
        expected: usize,
    },
}

/// A CSV table built column by column.
#[derive(Debug, Default, Clone)]
pub struct Csv {
    pub header: Vec<String>,
    pub columns: Vec<Vec<f64>>,
}

impl Csv {
    pub fn push(&mut self, name: impl Into<String>, values: Vec<f64>) {
        self.header.push(name.into());
        self.columns.push(values);
    }

    pub fn rows(&self) -> usize {
        self.columns.first().map(|c| c.len()).unwrap_or(0)
    }

    /// The CSV text; every column must have the same number of rows.
    pub fn text(&self) -> Result<String, CsvError> {
        let rows = self.rows();
        if let Some((i, c)) = self
            .columns
            .iter()
            .enumerate()
            .find(|(_, c)| c.len() != rows)
        {
            return Err(CsvError::Ragged {
                column: self.header[i].clone(),
                rows: c.len(),
                expected: rows,
            });
        }
        let mut s = self.header.join(",");
        s.push('\n');
        for r in 0..rows {
            for (i, c) in self.columns.iter().enumerate() {
                if i > 0 {
                    s.push(',');
                }
                // NaN: no value (an empty field)
                if !c[r].is_nan() {
                    let _ = write!(s, "{}", c[r]);
                }
            }
            s.push('\n');
        }
        Ok(s)
    }
}
