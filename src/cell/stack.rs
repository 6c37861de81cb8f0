//! The box stack as it is built: a grid of equal boxes on the pallet, placed layer by
//! layer. Order (stated): layer 1 first (bottom); within a layer x fastest, then y
//! (the order of the pick-point search's `Stack::boxes`). Box n is placed with boxes
//! 1..n-1 already present. Boxes stand `gap` apart in x and y (default 5 mm, 0 for
//! none) and rest on each other (no vertical gap).

use super::CellError;

/// A stack of `counts[0] x counts[1] x counts[2]` boxes of `box_size` centred at `center`.
#[derive(Debug, Clone, PartialEq)]
pub struct StackLayout {
    /// Box size, m.
    pub box_size: [f64; 3],
    /// Boxes along x, along y, layers.
    pub counts: [usize; 3],
    /// Centre of the whole stack (gaps included), m.
    pub center: [f64; 3],
    /// Horizontal gap between neighbouring boxes, m.
    pub gap: f64,
}

/// Default gap between neighbouring boxes of a layer, m.
pub const DEFAULT_GAP: f64 = 0.005;

/// One box of the stack: 1-based indices (x, y, layer) and its centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StackBox {
    pub index: [usize; 3],
    pub center: [f64; 3],
}

impl StackBox {
    /// The box's name in reports: `box (i, j, k)`.
    pub fn name(&self) -> String {
        let [i, j, k] = self.index;
        format!("box ({i}, {j}, {k})")
    }
}

impl StackLayout {
    /// Check the sizes (positive, finite), the gap (>= 0) and the counts; `file` and
    /// `key` (e.g. `cell.stack`) name it in the error.
    pub fn check(&self, file: &str, key: &str) -> Result<(), CellError> {
        for (a, &s) in self.box_size.iter().enumerate() {
            if !(s.is_finite() && s > 0.0) {
                return Err(CellError::size(
                    file,
                    &format!("{key}.box_size[{a}]"),
                    "stack",
                    s,
                ));
            }
        }
        if !(self.gap.is_finite() && self.gap >= 0.0) {
            return Err(CellError::Negative {
                file: file.to_string(),
                key: format!("{key}.gap"),
                element: "stack".into(),
                value: self.gap,
            });
        }
        if self.center.iter().any(|c| !c.is_finite()) {
            return Err(CellError::size(
                file,
                &format!("{key}.center"),
                "stack",
                f64::NAN,
            ));
        }
        if self.counts.contains(&0) {
            return Err(CellError::size(
                file,
                &format!("{key}.counts"),
                "stack",
                0.0,
            ));
        }
        Ok(())
    }

    /// Number of boxes.
    pub fn len(&self) -> usize {
        self.counts.iter().product()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Every box in placing order (see the module doc).
    pub fn boxes(&self) -> Vec<StackBox> {
        let pitch = [
            self.box_size[0] + self.gap,
            self.box_size[1] + self.gap,
            self.box_size[2],
        ];
        let mut out = Vec::with_capacity(self.len());
        for k in 0..self.counts[2] {
            for j in 0..self.counts[1] {
                for i in 0..self.counts[0] {
                    let idx = [i, j, k];
                    let mut c = [0.0; 3];
                    for a in 0..3 {
                        let off = idx[a] as f64 - (self.counts[a] as f64 - 1.0) / 2.0;
                        c[a] = self.center[a] + off * pitch[a];
                    }
                    out.push(StackBox {
                        index: [i + 1, j + 1, k + 1],
                        center: c,
                    });
                }
            }
        }
        out
    }
}
