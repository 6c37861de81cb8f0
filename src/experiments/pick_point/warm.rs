//! Warm starts along an elevation row of the grid stage: box b's task at column f
//! starts from the linear extrapolation `2 c(f-1) - c(f-2)` of its coefficients at the
//! two columns before, when both were planned; else from the last planned ones; else
//! cold. A failed candidate clears them (not the task values kept for the pruned
//! search's planning order) (its neighbours start cold). The row is planned
//! in order on one thread, so the starts do not depend on the thread count or shard.

/// Per box: the last two planned coefficient vectors, with their columns.
pub struct RowWarm {
    last: Vec<Option<(usize, Vec<f64>)>>,
    before: Vec<Option<(usize, Vec<f64>)>>,
    /// Every box's task value (its share of the score) where it was last planned in
    /// the row: the pruned search's planning order (`super::search`).
    pub values: Vec<Option<f64>>,
}

impl RowWarm {
    pub fn new(boxes: usize) -> Self {
        RowWarm {
            last: vec![None; boxes],
            before: vec![None; boxes],
            values: vec![None; boxes],
        }
    }

    /// The starts of column f's tasks.
    pub fn starts(&self, f: usize) -> Vec<Option<Vec<f64>>> {
        self.last
            .iter()
            .zip(&self.before)
            .map(|(l, p)| match (l, p) {
                (Some((fl, l)), Some((fp, p))) if fl + 1 == f && fp + 2 == f => {
                    Some(l.iter().zip(p).map(|(l, p)| 2.0 * l - p).collect())
                }
                (Some((_, l)), _) => Some(l.clone()),
                _ => None,
            })
            .collect()
    }

    /// Record column f's outcome: `after` is what the candidate left of `given` (its
    /// starts): the planned coefficients, a start left untouched (a box not planned,
    /// pruned), or nothing at all (a failure).
    pub fn record(&mut self, f: usize, given: &[Option<Vec<f64>>], after: &[Option<Vec<f64>>]) {
        if after.iter().all(Option::is_none) {
            self.last.iter_mut().for_each(|w| *w = None);
            self.before.iter_mut().for_each(|w| *w = None);
            return;
        }
        for (b, (g, a)) in given.iter().zip(after).enumerate() {
            if let Some(a) = a.as_ref().filter(|a| Some(*a) != g.as_ref()) {
                self.before[b] = self.last[b].take();
                self.last[b] = Some((f, a.clone()));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::RowWarm;

    #[test]
    fn extrapolates_two_consecutive_columns_and_falls_back_otherwise() {
        let mut w = RowWarm::new(2);
        assert_eq!(w.starts(0), vec![None, None]);
        let c0 = vec![1.0, -2.0];
        let c1 = vec![1.5, -1.0];
        w.record(0, &[None, None], &[Some(c0.clone()), Some(c0.clone())]);
        assert_eq!(w.starts(1), vec![Some(c0.clone()), Some(c0.clone())]);
        // column 1: box 0 planned, box 1 not (pruned: its start comes back untouched)
        let given = w.starts(1);
        w.record(1, &given, &[Some(c1.clone()), given[1].clone()]);
        let s = w.starts(2);
        assert_eq!(s[0], Some(vec![2.0, 0.0])); // 2 c1 - c0
        assert_eq!(s[1], Some(c0.clone())); // last planned at column 0 only
        // a column skipped (not consecutive): no extrapolation
        assert_eq!(w.starts(3)[0], Some(c1.clone()));
        // a failure clears the starts
        w.record(2, &s, &[None, None]);
        assert_eq!(w.starts(3), vec![None, None]);
    }
}
