//! The clearance along a sampled trajectory: every sample (dense), or with conservative
//! advancement, which queries only the samples whose margin could be below 0 (the
//! contact rule of [`super::contacts`] violated; with no allowed contact: the clearance
//! below the safety distance) or whose clearance could be below the minimum found.
//! The `_with` sweeps take the allowed contacts per sample (one [`ContactSet`] each);
//! the others allow none.
//!
//! The bound: between samples k and j, the clearance of one robot link to the cell
//! changes by at most `D_L(k, j) = sum over the steps i in between of
//! disp_L(theta_i, theta_i+1)`, and that of a checked link pair by at most the same sum
//! of its relative displacement (`disp` from [`super::robot`]: joint steps times link
//! reach). So `c_j >= min over groups g (lower_g(k) - D_g(k, j))` for any queried
//! sample k, the groups being the links against the cell and the checked pairs, with
//! `lower_g(k)` a lower bound on the group's own clearance at k from the pose's passes
//! (`super::bounds`, `checker::GroupLower`): a link far from every obstacle, or
//! hardly moving, does not force queries where another link is close.
//!
//! A pair's margin (`distance - required`) changes by at most as much as its distance
//! while its required distance stays, i.e. between samples with the same contact set:
//! `m_j >= min over groups (margin lower_g(k) - D_g(k, j))`.
//!
//! A pair's distance changes by at most as much in the other direction too
//! (`m_j <= min(cell_margin_k + D_cell, self_margin_k + D_self)`, with `D_cell` and
//! `D_self` the sums of the largest step bound over the links and over the pairs): the
//! signed distance, penetration depth included, moves by at most the largest
//! displacement of the moving shape's points, either way.
//!
//! 1. Forward pass: from a queried sample k, the next sample queried is the first whose
//!    margin bound falls below 0, or the first whose contact set is another one (by
//!    reference: the sets of consecutive samples of one segment are one value). Every
//!    sample that violates the rule is therefore queried, so the first violation, the
//!    first time below 0 (a penetration violates the rule whatever the set) and every
//!    change between keeping and violating the rule are those of the dense check.
//! 2. Minimum: branch and bound on the samples not queried, each bounded by its nearest
//!    queried neighbours (the nearest give the tightest bound): query the one with the
//!    lowest bound until every bound is above the smallest clearance found, or equal to
//!    it only after the first sample found with it (a hold repeats the minimum exactly;
//!    the dense check names the first). The minimum is then that of the dense check.
//!
//! The sparse sweeps ([`Checker::sweep_sparse_with`]) also skip the samples certain to
//! violate the rule: from a queried sample k that violates it, the samples after it
//! with the same contact set whose margin's upper bound `min(cell_margin_k + D_cell,
//! self_margin_k + D_self)` stays below 0, and, until a sample below zero has been
//! found, whose distance's lower bound stays at least `-CONTACT_TOLERANCE` (so the first
//! sample below zero is queried). The first violation, the first time below zero, every
//! change between keeping and violating the rule (`violating` is exact at every
//! sample) and the minimum (step 2) are still those of the dense check; the distance of
//! a skipped violating sample is not known, only that it is at least the minimum.

use super::CellError;
use super::bounds::Groups;
use super::checker::GroupLower;
use super::checker::{Checker, PoseClearance};
use super::contacts::ContactSet;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

pub use super::contacts::CONTACT_TOLERANCE;

/// A queried sample: its clearance and its groups' lower bounds.
type Queried = (PoseClearance, GroupLower);

/// One sample's clearance.
#[derive(Debug, Clone, PartialEq)]
pub struct SampleClearance {
    pub sample: usize,
    /// s
    pub time: f64,
    pub clearance: PoseClearance,
}

/// The clearance along a trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectoryClearance {
    /// The sample of smallest clearance.
    pub min: SampleClearance,
    /// First sample that violates the contact rule (margin below 0; with no allowed
    /// contact: below the safety distance), and first below zero (a collision:
    /// penetration deeper than [`CONTACT_TOLERANCE`]).
    pub below_safety: Option<SampleClearance>,
    pub below_zero: Option<SampleClearance>,
    /// Samples where "violates the rule" changes: (sample, now violating).
    pub crossings: Vec<(usize, bool)>,
    /// Signed clearance of each sample, m (None: not queried; then its clearance is at
    /// least `min`, and its margin at least 0 unless `violating` says otherwise, which
    /// only the sparse sweeps leave unqueried).
    pub samples: Vec<Option<f64>>,
    /// Whether each sample violates the rule (margin below 0), for every sample, queried
    /// or not (the dense check's answer; see the module doc).
    pub violating: Vec<bool>,
    /// Margin of each queried sample, m.
    pub margins: Vec<Option<f64>>,
    /// Closest points (robot, other body) of each queried sample, world, m.
    pub points: Vec<Option<[[f64; 3]; 2]>>,
    /// Number of poses queried.
    pub queried: usize,
}

/// Check the samples: same lengths (a contact set per sample), at least one, finite,
/// times increasing.
fn check_samples(
    times: &[f64],
    thetas: &[Vec<f64>],
    contacts: &[&ContactSet],
    n: usize,
) -> Result<(), CellError> {
    let bad = |what: String| Err(CellError::Trajectory { what });
    if contacts.len() != times.len() {
        return bad(format!(
            "{} contact sets for {} samples",
            contacts.len(),
            times.len()
        ));
    }
    if times.is_empty() || times.len() != thetas.len() {
        return bad(format!(
            "{} times for {} configurations",
            times.len(),
            thetas.len()
        ));
    }
    for (k, (t, th)) in times.iter().zip(thetas).enumerate() {
        if !t.is_finite() || th.len() != n || th.iter().any(|x| !x.is_finite()) {
            return bad(format!("sample {k}: not finite or not {n} coordinates"));
        }
        if k > 0 && *t <= times[k - 1] {
            return bad(format!("sample {k}: time {t} s does not increase"));
        }
    }
    Ok(())
}

impl Checker {
    /// The clearance at every sample, no allowed contact.
    pub fn sweep_dense(
        &self,
        times: &[f64],
        thetas: &[Vec<f64>],
    ) -> Result<TrajectoryClearance, CellError> {
        let none = ContactSet::none();
        self.sweep_dense_with(times, thetas, &vec![&none; times.len()])
    }

    /// The clearance with conservative advancement, no allowed contact.
    pub fn sweep_conservative(
        &self,
        times: &[f64],
        thetas: &[Vec<f64>],
    ) -> Result<TrajectoryClearance, CellError> {
        let none = ContactSet::none();
        self.sweep_conservative_with(times, thetas, &vec![&none; times.len()])
    }

    /// The clearance and margin at every sample, with the allowed contacts of each
    /// sample `contacts[k]`.
    pub fn sweep_dense_with(
        &self,
        times: &[f64],
        thetas: &[Vec<f64>],
        contacts: &[&ContactSet],
    ) -> Result<TrajectoryClearance, CellError> {
        check_samples(times, thetas, contacts, self.robot.desc.n_active())?;
        let found: Vec<Option<PoseClearance>> = (thetas.iter().zip(contacts))
            .map(|(th, c)| Some(self.clearance_with(th, c)))
            .collect();
        let violating = found.iter().flatten().map(|c| c.margin < 0.0).collect();
        Ok(self.summarise(times, found, violating))
    }

    /// The same with conservative advancement (see the module doc); agrees with
    /// [`Checker::sweep_dense_with`] on the minimum and on every change between keeping
    /// and violating the rule, and queries every sample that violates it.
    pub fn sweep_conservative_with(
        &self,
        times: &[f64],
        thetas: &[Vec<f64>],
        contacts: &[&ContactSet],
    ) -> Result<TrajectoryClearance, CellError> {
        self.advance(times, thetas, contacts, false)
    }

    /// The sparse sweep, no allowed contact.
    pub fn sweep_sparse(
        &self,
        times: &[f64],
        thetas: &[Vec<f64>],
    ) -> Result<TrajectoryClearance, CellError> {
        let none = ContactSet::none();
        self.sweep_sparse_with(times, thetas, &vec![&none; times.len()])
    }

    /// Conservative advancement that also skips the samples certain to violate the rule
    /// (see the module doc): agrees with [`Checker::sweep_dense_with`] on the minimum,
    /// the first violation, the first time below zero and every change between keeping
    /// and violating the rule (`violating`), but leaves the distance of most violating
    /// samples unknown (`samples[k]` None).
    pub fn sweep_sparse_with(
        &self,
        times: &[f64],
        thetas: &[Vec<f64>],
        contacts: &[&ContactSet],
    ) -> Result<TrajectoryClearance, CellError> {
        self.advance(times, thetas, contacts, true)
    }

    // conservative advancement; `skip_violating`: the sparse sweep
    fn advance(
        &self,
        times: &[f64],
        thetas: &[Vec<f64>],
        contacts: &[&ContactSet],
        skip_violating: bool,
    ) -> Result<TrajectoryClearance, CellError> {
        check_samples(times, thetas, contacts, self.robot.desc.n_active())?;
        let groups = Groups::new(self, thetas);
        let s = self.cell.safety_distance;
        let n = thetas.len();
        let mut found: Vec<Option<Queried>> = vec![None; n];
        let mut violating = vec![false; n];
        let query = |k: usize| {
            let f = self.find(&thetas[k], contacts[k]);
            (self.report(&f), f.lower)
        };
        // 1. forward pass
        let mut zero_seen = false;
        let mut k = 0;
        while k < n {
            let (c, low) = query(k);
            let viol = c.margin < 0.0;
            zero_seen |= c.distance < -CONTACT_TOLERANCE;
            violating[k] = viol;
            let mut j = k + 1;
            while j < n && std::ptr::eq(contacts[j], contacts[k]) {
                let keeps = groups.margin_lower(k, j, &low, s) >= 0.0;
                let violates = skip_violating
                    && viol
                    && groups.margin_upper(k, j, c.cell_margin, c.self_margin) < 0.0
                    && (zero_seen || groups.distance_lower(k, j, &low) >= -CONTACT_TOLERANCE);
                if !(keeps || violates) {
                    break;
                }
                violating[j] = violates;
                j += 1;
            }
            found[k] = Some((c, low));
            k = j;
        }
        // 2. branch and bound on the minimum, over the gaps between queried samples
        // (smallest distance, its first sample) among the queried
        let (mut best, mut first) = (f64::INFINITY, n);
        for (k, c) in found.iter().enumerate() {
            if let Some((c, _)) = c.as_ref().filter(|c| c.0.distance < best) {
                (best, first) = (c.distance, k);
            }
        }
        let queried: Vec<usize> = (0..n).filter(|&k| found[k].is_some()).collect();
        let mut gaps = BinaryHeap::new();
        for w in queried.windows(2) {
            push_gap(&mut gaps, &found, &groups, w[0], w[1]);
        }
        if let Some(&last) = queried.last() {
            push_gap(&mut gaps, &found, &groups, last, n);
        }
        while let Some(g) = gaps.pop() {
            if g.bound > best {
                break;
            }
            if g.bound == best && g.from >= first {
                // a tie after the first minimum changes nothing
                continue;
            }
            let (c, low) = query(g.at);
            if c.distance < best || (c.distance == best && g.at < first) {
                (best, first) = (c.distance, g.at);
            }
            violating[g.at] = c.margin < 0.0;
            found[g.at] = Some((c, low));
            push_gap(&mut gaps, &found, &groups, g.from, g.at);
            push_gap(&mut gaps, &found, &groups, g.at, g.to);
        }
        let found = found.into_iter().map(|c| c.map(|c| c.0)).collect();
        Ok(self.summarise(times, found, violating))
    }

    fn summarise(
        &self,
        times: &[f64],
        found: Vec<Option<PoseClearance>>,
        violating: Vec<bool>,
    ) -> TrajectoryClearance {
        let at = |k: usize, c: &PoseClearance| SampleClearance {
            sample: k,
            time: times[k],
            clearance: c.clone(),
        };
        let mut min: Option<SampleClearance> = None;
        let mut below_safety = None;
        let mut below_zero = None;
        let mut crossings = Vec::new();
        let mut was_below = false;
        for (k, c) in found.iter().enumerate() {
            let below = violating[k];
            if below != was_below {
                crossings.push((k, below));
                was_below = below;
            }
            let Some(c) = c else { continue };
            if min
                .as_ref()
                .is_none_or(|m| c.distance < m.clearance.distance)
            {
                min = Some(at(k, c));
            }
            if c.margin < 0.0 && below_safety.is_none() {
                below_safety = Some(at(k, c));
            }
            if c.distance < -CONTACT_TOLERANCE && below_zero.is_none() {
                below_zero = Some(at(k, c));
            }
        }
        TrajectoryClearance {
            min: min.expect("the first sample is always queried"),
            below_safety,
            below_zero,
            crossings,
            queried: found.iter().flatten().count(),
            violating,
            samples: found
                .iter()
                .map(|c| c.as_ref().map(|c| c.distance))
                .collect(),
            margins: (found.iter())
                .map(|c| c.as_ref().map(|c| c.margin))
                .collect(),
            points: (found.iter())
                .map(|c| c.as_ref().map(|c| [c.point1, c.point2]))
                .collect(),
        }
    }
}

/// The samples strictly between two queried ones (`to` may be one past the end) and
/// the lowest bound among them.
struct Gap {
    from: usize,
    to: usize,
    at: usize,
    bound: f64,
}

impl PartialEq for Gap {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}
impl Eq for Gap {}
impl PartialOrd for Gap {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Gap {
    // the lowest bound first out of the (max-)heap; ties by sample, for determinism
    fn cmp(&self, o: &Self) -> Ordering {
        o.bound.total_cmp(&self.bound).then(o.at.cmp(&self.at))
    }
}

// the gap between queried samples `from` and `to` (exclusive), bounded from both ends;
// the bound from `from` does not increase along the gap and the bound from `to` does
// not decrease, so the lowest of their maximum is where they cross (bisection)
fn push_gap(
    gaps: &mut BinaryHeap<Gap>,
    found: &[Option<Queried>],
    groups: &Groups,
    from: usize,
    to: usize,
) {
    if to <= from + 1 {
        return;
    }
    let at_k = |k: usize| &found[k].as_ref().expect("queried").1;
    let left = |j: usize| groups.distance_lower(from, j, at_k(from));
    let (lo, hi) = (from + 1, to - 1);
    let (at, bound) = if to == found.len() {
        (hi, left(hi))
    } else {
        let right = |j: usize| groups.distance_lower(to, j, at_k(to));
        // the first sample of the gap where the bound from `to` is the larger
        let (mut a, mut b) = (lo, hi + 1);
        while a < b {
            let m = (a + b) / 2;
            if right(m) >= left(m) {
                b = m;
            } else {
                a = m + 1;
            }
        }
        let both = |j: usize| (j, left(j).max(right(j)));
        match (a > lo, a <= hi) {
            (true, true) => {
                let (x, y) = (both(a - 1), both(a));
                if y.1 < x.1 { y } else { x }
            }
            (true, false) => both(hi),
            _ => both(lo),
        }
    };
    gaps.push(Gap {
        from,
        to,
        at,
        bound,
    });
}
