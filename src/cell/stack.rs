//! The box stack as it is built: a grid of equal boxes on the pallet, placed layer by
//! layer. Order (stated): layer 1 first (bottom); within a layer x fastest, then y
//! (the order of the pick-point search's `Stack::boxes`). Box n is placed with boxes
//! 1..n-1 already present. Boxes stand `gap` apart in x and y (default 5 mm, 0 for
//! none) and rest on each other (no vertical gap).
//!
//! The contacts of box n at its place ([`StackLayout::place_contacts`]): its support is
//! the box below (same x and y index, one layer down), or the ground for layer 1 (the
//! pallet when the cell has one, else the floor: [`super::contacts`]); its neighbours are
//! the boxes already placed (placing order before n) whose side faces face n's across
//! at most `gap` + [`NEIGHBOUR_TOLERANCE`] with an overlap of the faces (not a corner)
//! and the same layer: computed from the boxes' centres, not from the grid indices.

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

/// Slack on the gap between two side faces that still makes boxes neighbours, m.
pub const NEIGHBOUR_TOLERANCE: f64 = 1e-6;

/// What box n rests on at its place.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Support {
    /// The box of this index (0-based, placing order), one layer down.
    Box(usize),
    /// Layer 1: the pallet, or the floor without one.
    Ground,
}

/// The support and the neighbours (0-based indices, ascending) of a box at its place.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlaceContacts {
    pub support: Support,
    pub neighbours: Vec<usize>,
}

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

    /// The support and the neighbours of box `n` (0-based, placing order) at its place,
    /// with boxes `0..n` present (see the module doc). `n` past the last box: the
    /// ground and no neighbour.
    pub fn place_contacts(&self, n: usize) -> PlaceContacts {
        let boxes = self.boxes();
        let Some(b) = boxes.get(n) else {
            return PlaceContacts {
                support: Support::Ground,
                neighbours: Vec::new(),
            };
        };
        let per_layer = self.counts[0] * self.counts[1];
        let support = if b.index[2] > 1 {
            Support::Box(n - per_layer)
        } else {
            Support::Ground
        };
        let s = self.box_size;
        let tol = NEIGHBOUR_TOLERANCE;
        let neighbours = (boxes[..n].iter().enumerate())
            .filter(|(_, m)| {
                let d: Vec<f64> = (0..3).map(|a| (m.center[a] - b.center[a]).abs()).collect();
                // side faces across the gap along one horizontal axis, overlapping
                // along the other, same height
                let faces = |a: usize, o: usize| {
                    let between = d[a] - s[a];
                    between > -tol && between <= self.gap + tol && d[o] < s[o] - tol
                };
                d[2] < tol && (faces(0, 1) || faces(1, 0))
            })
            .map(|(k, _)| k)
            .collect();
        PlaceContacts {
            support,
            neighbours,
        }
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
