//! Colours of a recording: fixed colours of the names the harness uses, a palette for
//! other names in order of first appearance, the viridis map for values, and the
//! conversion of URDF colours to RGBA bytes.

use std::collections::BTreeMap;

pub(super) const LIMIT_COLOR: [u8; 4] = [200, 30, 30, 255];
const GREY: [u8; 4] = [150, 150, 150, 255];
pub(super) const DEFAULT_VISUAL: [u8; 4] = [180, 180, 185, 255];

/// Tableau-10 palette; `limit` is always red, and nothing else is.
const PALETTE: [[u8; 4]; 10] = [
    [31, 119, 180, 255],
    [255, 127, 14, 255],
    [44, 160, 44, 255],
    [148, 103, 189, 255],
    [140, 86, 75, 255],
    [227, 119, 194, 255],
    [127, 127, 127, 255],
    [188, 189, 34, 255],
    [23, 190, 207, 255],
    [214, 39, 40, 255],
];

/// Fixed colours of the names the harness uses, so they look the same in every file.
fn known_color(name: &str) -> Option<[u8; 4]> {
    Some(match name {
        "plan" | "planned" | "rdm" | "reference" => PALETTE[0],
        "rfcdm" => PALETTE[1],
        "vpm" => PALETTE[2],
        // a [measured] file: black, apart from the prototype on the same plots
        "measured" => [20, 20, 20, 255],
        "paper" => PALETTE[3],
        "limit" => LIMIT_COLOR,
        // the trajectories of an energy comparison: none red, the limits' colour
        "poly7" => PALETTE[0],
        "trapezoid" => PALETTE[1],
        "energy_optimal" => PALETTE[2],
        "grid_optimal" => PALETTE[3],
        _ => return None,
    })
}

/// Colour of a source name: fixed for known names, otherwise the next palette colour
/// in order of first appearance (`seen` keeps the assignment).
pub(super) fn palette_color(name: &str, seen: &mut BTreeMap<String, [u8; 4]>) -> [u8; 4] {
    if let Some(c) = known_color(name) {
        return c;
    }
    if let Some(c) = seen.get(name) {
        return *c;
    }
    // never red (PALETTE[9]): red is the limits'
    const UNKNOWN: [usize; 6] = [8, 5, 7, 3, 6, 4];
    let c = PALETTE[UNKNOWN[seen.len() % UNKNOWN.len()]];
    seen.insert(name.to_string(), c);
    c
}

/// Viridis colour map at `u` in [0, 1].
pub fn viridis(u: f64) -> [u8; 4] {
    const STOPS: [[f64; 3]; 5] = [
        [68.0, 1.0, 84.0],
        [59.0, 82.0, 139.0],
        [33.0, 145.0, 140.0],
        [94.0, 201.0, 98.0],
        [253.0, 231.0, 37.0],
    ];
    let u = if u.is_finite() {
        u.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = u * (STOPS.len() - 1) as f64;
    let i = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - i as f64;
    let c = |k: usize| (STOPS[i][k] + f * (STOPS[i + 1][k] - STOPS[i][k])).round() as u8;
    [c(0), c(1), c(2), 255]
}

/// Colours of values (see [`PointColors::Value`](super::PointColors::Value)).
pub fn value_colors(values: &[Option<f64>]) -> Vec<[u8; 4]> {
    let finite = || values.iter().flatten().copied().filter(|v| v.is_finite());
    let lo = finite().fold(f64::INFINITY, f64::min);
    let hi = finite().fold(f64::NEG_INFINITY, f64::max);
    values
        .iter()
        .map(|v| match v {
            Some(v) if v.is_finite() => {
                let u = if hi > lo { (v - lo) / (hi - lo) } else { 0.5 };
                viridis(u)
            }
            _ => GREY,
        })
        .collect()
}

/// A URDF colour (components in [0, 1]) as RGBA bytes.
pub(super) fn rgba_u8(c: [f64; 4]) -> [u8; 4] {
    c.map(|x| (x.clamp(0.0, 1.0) * 255.0).round() as u8)
}
