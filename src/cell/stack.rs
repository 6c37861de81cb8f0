//! The box stack as it is built: a grid of equal boxes on the pallet, placed layer by
//! layer. Order (stated): layer 1 first (bottom); within a layer x fastest, then y
//! (the order of the pick-point search's `Stack::boxes`). Box n is placed with boxes
//! 1..n-1 already present. Boxes stand `gap` apart in x and y (default 5 mm, 0 for
//! none) and rest on each other (no vertical gap).
//!
//! The contacts of box n at its place ([`StackLayout::place_contacts`]), from the
//! boxes' centres (not the grid indices), with boxes before n (placing order) present:
//! - its support: the box below (same x and y index, one layer down), or the ground
//!   for layer 1 (the pallet when the cell has one, else the floor: [`super::contacts`]);
//! - its neighbours: the boxes of its layer whose side faces face n's across at most
//!   `gap` + [`NEIGHBOUR_TOLERANCE`], with the faces overlapping;
//! - the boxes around: every other box within `gap` + tolerance of n along each axis
//!   (the diagonal ones of its layer, at `gap` sqrt 2 from its vertical edges, and the
//!   support's neighbours below, at `gap` from its bottom edges). The issue names the
//!   support and the neighbours; the boxes around are as close (5 and 7.1 mm with the
//!   default gap), so no safety distance above that can be kept from them at the place.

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

/// The contacts of a box at its place (0-based indices, ascending; see the module doc).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlaceContacts {
    pub support: Support,
    /// Same layer, sharing a side face across the gap.
    pub neighbours: Vec<usize>,
    /// Every other box within the gap along each axis.
    pub around: Vec<usize>,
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

    /// The contacts of box `n` (0-based, placing order) at its place, with boxes
    /// `0..n` present (see the module doc). `n` past the last box: the ground and no
    /// box.
    pub fn place_contacts(&self, n: usize) -> PlaceContacts {
        let boxes = self.boxes();
        let Some(b) = boxes.get(n) else {
            return PlaceContacts {
                support: Support::Ground,
                neighbours: Vec::new(),
                around: Vec::new(),
            };
        };
        let per_layer = self.counts[0] * self.counts[1];
        let support = if b.index[2] > 1 {
            Support::Box(n - per_layer)
        } else {
            Support::Ground
        };
        let (s, tol) = (self.box_size, NEIGHBOUR_TOLERANCE);
        let (mut neighbours, mut around) = (Vec::new(), Vec::new());
        for (k, m) in boxes[..n].iter().enumerate() {
            // the boxes' gaps along each axis (negative: their extents overlap)
            let g: Vec<f64> = (0..3)
                .map(|a| (m.center[a] - b.center[a]).abs() - s[a])
                .collect();
            let within = |a: usize| g[a] <= self.gap + tol;
            let overlap = |a: usize| g[a] < -tol;
            let across = |a: usize| g[a] > -tol && within(a);
            let same_layer = (m.center[2] - b.center[2]).abs() < tol;
            if Support::Box(k) == support {
                continue;
            }
            if same_layer && ((across(0) && overlap(1)) || (across(1) && overlap(0))) {
                neighbours.push(k);
            } else if (0..3).all(within) {
                around.push(k);
            }
        }
        PlaceContacts {
            support,
            neighbours,
            around,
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
