//! The box stack of Sec. 4.2 (boxes, their place points, the bounding box) and the
//! candidate grid of eq. (21)-(22).

use super::config::PlaceKind;
use serde::Serialize;
use std::f64::consts::PI;

/// The box stack.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Stack {
    /// Box size, m.
    pub box_size: [f64; 3],
    /// Boxes along x, along y, layers.
    pub counts: [usize; 3],
    /// Stack centre, m.
    pub center: [f64; 3],
    pub place: PlaceKind,
    /// Added to every place point, m.
    pub tool_offset: [f64; 3],
}

/// One box: its indices (1-based, as in the paper) and centre.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StackBox {
    pub index: [usize; 3],
    pub center: [f64; 3],
    pub place: [f64; 3],
}

impl Stack {
    /// The boxes, x fastest then y then layer. For the paper's stack this is
    /// `(0.8 + 0.35 i, -0.35 + 0.35 j, -0.1 + 0.2 k)` with i in 1..=3, j in 0..=2,
    /// k in 1..=10 (NOTES.md).
    pub fn boxes(&self) -> Vec<StackBox> {
        let mut out = Vec::new();
        for k in 0..self.counts[2] {
            for j in 0..self.counts[1] {
                for i in 0..self.counts[0] {
                    let idx = [i, j, k];
                    let mut c = [0.0; 3];
                    for a in 0..3 {
                        c[a] = self.center[a]
                            + (idx[a] as f64 - (self.counts[a] as f64 - 1.0) / 2.0)
                                * self.box_size[a];
                    }
                    let mut p = c;
                    if self.place == PlaceKind::Top {
                        p[2] += self.box_size[2] / 2.0;
                    }
                    for a in 0..3 {
                        p[a] += self.tool_offset[a];
                    }
                    out.push(StackBox {
                        index: [i + 1, j + 1, k + 1],
                        center: c,
                        place: p,
                    });
                }
            }
        }
        out
    }

    /// Axis-aligned bounding box (min, max), m.
    pub fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        let mut lo = [0.0; 3];
        let mut hi = [0.0; 3];
        for a in 0..3 {
            let half = self.counts[a] as f64 * self.box_size[a] / 2.0;
            lo[a] = self.center[a] - half;
            hi[a] = self.center[a] + half;
        }
        (lo, hi)
    }
}

/// The candidate grid of eq. (22).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Grid {
    pub elevations: usize,
    pub azimuths: usize,
    pub d_min: f64,
}

impl Grid {
    /// Elevation of row e (0-based), rad.
    pub fn alpha(&self, e: usize) -> f64 {
        -PI / 2.0 + e as f64 * PI / (self.elevations - 1) as f64
    }
    /// Azimuth of column f (0-based), rad.
    pub fn beta(&self, f: usize) -> f64 {
        2.0 * PI * f as f64 / self.azimuths as f64
    }
    /// Columns of row e: one at the poles.
    pub fn columns(&self, e: usize) -> usize {
        if e == 0 || e + 1 == self.elevations {
            1
        } else {
            self.azimuths
        }
    }
    pub fn len(&self) -> usize {
        (0..self.elevations).map(|e| self.columns(e)).sum()
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Pick point for (alpha, beta) around `center` (eq. (21)).
    pub fn point(&self, center: [f64; 3], alpha: f64, beta: f64) -> [f64; 3] {
        let d = self.d_min;
        [
            center[0] + d * alpha.cos() * beta.cos(),
            center[1] + d * alpha.cos() * beta.sin(),
            center[2] + d * alpha.sin(),
        ]
    }
}
