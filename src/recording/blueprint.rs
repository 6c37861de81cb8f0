//! The default viewer layout (blueprint) of a recording: on the left the 3D view above
//! the report; on the right one tab per quantity with one plot per joint, then power &
//! energy and any other top-level group of series.

use super::{Energy, Quantity, RecordingInput, SIM_TIME, Series, paths};
use rerun::blueprint::components::PanelState;
use rerun::blueprint::{
    Blueprint, BlueprintPanel, ContainerLike, Horizontal, SelectionPanel, Spatial3DView, Tabs,
    TextDocumentView, TimePanel, TimeSeriesView, Vertical,
};
use std::collections::BTreeMap;

/// The default layout: 3D view and report on the left, one tab per quantity on the right.
pub(super) fn blueprint(input: &RecordingInput) -> Blueprint {
    let tabs = tabs(input, groups(&input.series));
    let left: ContainerLike = Vertical::new([
        Spatial3DView::new("Robot")
            .with_origin(format!("/{}", paths::WORLD))
            .into(),
        TextDocumentView::new("Report")
            .with_origin(format!("/{}", paths::REPORT))
            .into(),
    ])
    .with_row_shares([2.0, 1.0])
    .into();
    let root: ContainerLike = if tabs.is_empty() {
        left
    } else {
        Horizontal::new([left, Tabs::new(tabs).into()])
            .with_column_shares([1.0, 1.2])
            .into()
    };
    Blueprint::new(root)
        .with_auto_views(false)
        .with_blueprint_panel(BlueprintPanel::from_state(PanelState::Collapsed))
        .with_selection_panel(SelectionPanel::from_state(PanelState::Collapsed))
        .with_time_panel(
            TimePanel::new()
                .with_state(PanelState::Collapsed)
                .with_timeline(SIM_TIME),
        )
}

/// The series grouped into tabs.
struct Groups {
    /// (rank, quantity segment) -> joint numbers in order of appearance. Known
    /// quantities rank in [`Quantity::ALL`] order, other segments after them in order
    /// of first appearance.
    joints: BTreeMap<(usize, String), Vec<usize>>,
    /// Other top-level groups, in order of first appearance.
    others: Vec<String>,
    has_energy: bool,
    /// Second segments of the `energy/<kind>/<trajectory>` series, in order of first
    /// appearance (one plot each).
    energy_kinds: Vec<String>,
    /// Some energy series is not under a kind (`energy/<name>`): one plot of `/energy`.
    energy_flat: bool,
}

fn groups(series: &[Series]) -> Groups {
    let mut g = Groups {
        joints: BTreeMap::new(),
        others: Vec::new(),
        has_energy: false,
        energy_kinds: Vec::new(),
        energy_flat: false,
    };
    let mut first_seen = 0usize;
    let mut order: BTreeMap<String, usize> = BTreeMap::new();
    for s in series {
        let parts: Vec<&str> = s.path.split('/').collect();
        match parts.as_slice() {
            [j, k, q, ..] if *j == paths::JOINTS && k.parse::<usize>().is_ok() => {
                let rank = Quantity::from_segment(q)
                    .map(|q| q as usize)
                    .unwrap_or_else(|| {
                        *order.entry(q.to_string()).or_insert_with(|| {
                            first_seen += 1;
                            100 + first_seen
                        })
                    });
                let v = g.joints.entry((rank, q.to_string())).or_default();
                let k: usize = k.parse().unwrap_or(0);
                if !v.contains(&k) {
                    v.push(k);
                }
            }
            [e, rest @ ..] if *e == paths::ENERGY => {
                g.has_energy = true;
                match rest {
                    [kind, _, ..] => {
                        if !g.energy_kinds.iter().any(|k| k == kind) {
                            g.energy_kinds.push(kind.to_string());
                        }
                    }
                    _ => g.energy_flat = true,
                }
            }
            [top, ..] => {
                if !g.others.iter().any(|o| o == top) {
                    g.others.push(top.to_string());
                }
            }
            [] => {}
        }
    }
    g
}

/// ` [unit]` of the first series under `prefix` that has a unit, or nothing.
fn unit_of(series: &[Series], prefix: &str) -> String {
    series
        .iter()
        .find(|s| s.path.starts_with(prefix) && !s.unit.is_empty())
        .map(|s| format!(" [{}]", s.unit))
        .unwrap_or_default()
}

/// One tab per joint quantity (one plot per joint; energy joins the power tab), then
/// energy alone if there is no power, then one plot per other group.
fn tabs(input: &RecordingInput, groups: Groups) -> Vec<ContainerLike> {
    let names = input.desc.active_names();
    let series = &input.series;
    let mut tabs: Vec<ContainerLike> = Vec::new();
    let mut energy_placed = false;
    let energy_views = || -> Vec<ContainerLike> {
        let unit = unit_of(series, "energy/");
        if groups.energy_flat || groups.energy_kinds.is_empty() {
            return vec![
                TimeSeriesView::new(format!("cumulative energy{unit}"))
                    .with_origin(format!("/{}", paths::ENERGY))
                    .into(),
            ];
        }
        groups
            .energy_kinds
            .iter()
            .map(|kind| {
                let what = match kind.as_str() {
                    k if k == Energy::Signed.segment() => "signed".to_string(),
                    k if k == Energy::Positive.segment() => "positive power only".to_string(),
                    k if k == Energy::Grid.segment() => "grid (drive model)".to_string(),
                    k => k.to_string(),
                };
                TimeSeriesView::new(format!("cumulative energy, {what}{unit}"))
                    .with_origin(format!("/{}/{kind}", paths::ENERGY))
                    .into()
            })
            .collect()
    };
    for ((_, q), mut joints) in groups.joints.clone() {
        joints.sort_unstable();
        let quantity = Quantity::from_segment(&q);
        let title = quantity.map(|q| q.title().to_string()).unwrap_or(q.clone());
        let mut views: Vec<ContainerLike> = joints
            .iter()
            .map(|&k| {
                let joint = names
                    .get(k.wrapping_sub(1))
                    .map(|n| n.to_string())
                    .unwrap_or(format!("joint {k}"));
                let origin = format!("/{}/{k}/{q}", paths::JOINTS);
                TimeSeriesView::new(format!("{joint}: {title}{}", unit_of(series, &origin[1..])))
                    .with_origin(origin)
                    .into()
            })
            .collect();
        let mut tab_name = capitalise(&title);
        if quantity == Some(Quantity::Power) && groups.has_energy {
            views.extend(energy_views());
            energy_placed = true;
            tab_name = "Power & energy".into();
        }
        tabs.push(Vertical::new(views).with_name(tab_name).into());
    }
    if groups.has_energy && !energy_placed {
        tabs.push(Vertical::new(energy_views()).with_name("Energy").into());
    }
    for top in &groups.others {
        tabs.push(
            TimeSeriesView::new(top.clone())
                .with_origin(format!("/{top}"))
                .into(),
        );
    }
    tabs
}

fn capitalise(s: &str) -> String {
    let mut c = s.chars();
    match c.next() {
        Some(f) => f.to_uppercase().chain(c).collect(),
        None => String::new(),
    }
}
