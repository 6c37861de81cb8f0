//! The bound groups of the sweeps ([`super::sweep`]): how far a pose's clearance can
//! change between two samples, per group. A group is one active robot link against the
//! cell, or one checked link pair. Along the samples each group accumulates its own
//! displacement bound (`disp` and `relative_displacement` of [`super::robot`] per step:
//! a link that hardly moves, or a pair whose shared joints carry the motion, gains
//! little), and at a queried sample each group has a lower bound on its distance (and
//! margin) from the pose's passes ([`super::checker`]'s `GroupLower`). Between queried
//! sample k and any sample j:
//!
//! `distance_j >= min over groups g of (lower_g(k) - |S_g(j) - S_g(k)|)`,
//!
//! with `S_g` the group's cumulative bound; the margin likewise while the contact set
//! stays (a checked link pair requires the safety distance `s`). The upper bounds of
//! the sparse sweep use the exact values of the queried sample and the largest group
//! bound, of the cell groups and of the pair groups.

use super::checker::{Checker, GroupLower};

/// Cumulative displacement bounds per group along a trajectory's samples, m.
pub(super) struct Groups {
    /// Robot link (index into `RobotShapes::links`) of each cell group.
    links: Vec<usize>,
    /// Checked link pair (index into `Checker::self_pairs`) of each pair group.
    pairs: Vec<usize>,
    /// `cell[g][k]`, `pair[g][k]`: the group's bound summed over steps 0..k.
    cell: Vec<Vec<f64>>,
    pair: Vec<Vec<f64>>,
    /// The largest step bound of the cell groups and of the pair groups, summed.
    cell_max: Vec<f64>,
    pair_max: Vec<f64>,
}

impl Groups {
    /// The groups of `checker` along `thetas` (only links that take part: the payload
    /// only when carried).
    pub fn new(checker: &Checker, thetas: &[Vec<f64>]) -> Self {
        let robot = &checker.robot;
        let active = |l: usize| checker.carrying || !robot.links[l].payload;
        let links: Vec<usize> = (0..robot.links.len()).filter(|&l| active(l)).collect();
        let pairs: Vec<usize> = (0..checker.self_pairs.len())
            .filter(|&p| {
                let (a, b) = checker.self_pairs[p];
                active(a) && active(b)
            })
            .collect();
        let n = thetas.len();
        let mut g = Groups {
            cell: vec![vec![0.0; n]; links.len()],
            pair: vec![vec![0.0; n]; pairs.len()],
            cell_max: vec![0.0; n],
            pair_max: vec![0.0; n],
            links,
            pairs,
        };
        for i in 1..n {
            let (a, b) = (&thetas[i - 1], &thetas[i]);
            let mut m = 0.0f64;
            for (s, &l) in g.cell.iter_mut().zip(&g.links) {
                let d = robot.displacement(l, a, b);
                s[i] = s[i - 1] + d;
                m = m.max(d);
            }
            g.cell_max[i] = g.cell_max[i - 1] + m;
            let mut m = 0.0f64;
            for (s, &p) in g.pair.iter_mut().zip(&g.pairs) {
                let (x, y) = checker.self_pairs[p];
                let d = robot.relative_displacement(x, y, a, b);
                s[i] = s[i - 1] + d;
                m = m.max(d);
            }
            g.pair_max[i] = g.pair_max[i - 1] + m;
        }
        g
    }

    // min over groups of (value_g - |S_g(j) - S_g(k)|), with the pair groups' values
    // less `pair_less`
    fn lower(&self, k: usize, j: usize, cell: &[f64], pairs: &[f64], pair_less: f64) -> f64 {
        let mut b = f64::INFINITY;
        for (s, &l) in self.cell.iter().zip(&self.links) {
            b = b.min(cell[l] - (s[j] - s[k]).abs());
        }
        for (s, &p) in self.pair.iter().zip(&self.pairs) {
            b = b.min(pairs[p] - pair_less - (s[j] - s[k]).abs());
        }
        b
    }

    /// Lower bound on the distance at sample j from queried sample k (bounds `at_k`).
    pub fn distance_lower(&self, k: usize, j: usize, at_k: &GroupLower) -> f64 {
        self.lower(k, j, &at_k.cell, &at_k.pair, 0.0)
    }

    /// Lower bound on the margin at sample j from queried sample k, valid while the
    /// contact set is k's; `s` the safety distance.
    pub fn margin_lower(&self, k: usize, j: usize, at_k: &GroupLower, s: f64) -> f64 {
        self.lower(k, j, &at_k.cell_margin, &at_k.pair, s)
    }

    /// Upper bound on the margin at sample j from k's cell and self margins (exact),
    /// valid while the contact set is k's.
    pub fn margin_upper(&self, k: usize, j: usize, cell_margin: f64, self_margin: f64) -> f64 {
        let dc = (self.cell_max[j] - self.cell_max[k]).abs();
        let ds = (self.pair_max[j] - self.pair_max[k]).abs();
        (cell_margin + dc).min(self_margin + ds)
    }
}

#[cfg(test)]
mod tests {
    //! The groups' lower bounds against brute force: every pair of every group queried
    //! without any culling (every shape against every obstacle, a compound part by
    //! part), at random poses against the 90-box paper stack and the floor, with no
    //! allowed contact and with the payload allowed against every box; and the bound
    //! between samples against the dense check along random moves.
    use super::*;
    use crate::cell::acm::{AllowedCollisions, default_acm_path};
    use crate::cell::contacts::{CONTACT_TOLERANCE, ContactPair, ContactSet};
    use crate::cell::query::signed_distance;
    use crate::cell::{CellSpec, RobotShapes, StackLayout};
    use crate::description::Description;
    use crate::rng::SplitMix64;
    use crate::trajectory::{Poly7, Trajectory};
    use std::path::Path;

    fn checker() -> Checker {
        let urdf = Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/robots/palletizer.urdf"
        ));
        let desc = Description::from_file(urdf).unwrap();
        let acm = AllowedCollisions::from_file(&default_acm_path(urdf), &desc).unwrap();
        let spec = CellSpec {
            file: "test".into(),
            floor: Some(0.0),
            pallet: None,
            conveyor: None,
            obstacles: Vec::new(),
            stack: Some(StackLayout {
                box_size: [0.35, 0.35, 0.2],
                counts: [3, 3, 10],
                center: [1.5, 0.0, 1.0],
                gap: 0.0,
            }),
            safety_distance: 0.05,
        };
        let robot = RobotShapes::new(&desc, Some("payload")).unwrap();
        Checker::new(robot, &acm, spec.build(90).unwrap(), true)
    }

    fn random_theta(rng: &mut SplitMix64, c: &Checker) -> Vec<f64> {
        let d = &c.robot.desc;
        loop {
            let th: Vec<f64> = (0..4)
                .map(|k| {
                    let j = &d.joints[d.active[k]];
                    rng.range(j.lower, j.upper)
                })
                .collect();
            if (45f64.to_radians()..=180f64.to_radians()).contains(&(th[2] - th[1])) {
                return th;
            }
        }
    }

    // brute force: per link (distance, margin) against the cell, per pair its distance
    fn brute(c: &Checker, th: &[f64], contacts: &ContactSet) -> (Vec<(f64, f64)>, Vec<f64>) {
        let poses = c.robot.link_poses(th);
        let s = c.cell.safety_distance;
        let posed = |l: usize| -> Vec<_> {
            (c.robot.links[l].shapes.iter())
                .map(|sh| (poses[l] * sh.pose, sh.shape.clone()))
                .collect()
        };
        let mut cell = vec![(f64::INFINITY, f64::INFINITY); c.robot.links.len()];
        for (l, link) in c.robot.links.iter().enumerate() {
            for (p1, s1) in posed(l) {
                for (o, ob) in c.cell.obstacles.iter().enumerate() {
                    if ob.supports_fixed_links && link.fixed {
                        continue;
                    }
                    let parts: Vec<_> = match ob.compound() {
                        Some(cp) => (cp.shapes().iter())
                            .map(|(pp, ps)| (ob.pose * pp, ps.clone()))
                            .collect(),
                        None => vec![(ob.pose, ob.shape.clone())],
                    };
                    for (part, (p2, s2)) in parts.iter().enumerate() {
                        let d = signed_distance(&p1, s1.as_ref(), p2, s2.as_ref(), 1e9)
                            .unwrap()
                            .distance;
                        let req = if contacts.allows(l, o, part as u32) {
                            -CONTACT_TOLERANCE
                        } else {
                            s
                        };
                        cell[l] = (cell[l].0.min(d), cell[l].1.min(d - req));
                    }
                }
            }
        }
        let pairs = (c.self_pairs.iter())
            .map(|&(a, b)| {
                let mut m = f64::INFINITY;
                for (p1, s1) in posed(a) {
                    for (p2, s2) in posed(b) {
                        let d = signed_distance(&p1, s1.as_ref(), &p2, s2.as_ref(), 1e9);
                        m = m.min(d.unwrap().distance);
                    }
                }
                m
            })
            .collect();
        (cell, pairs)
    }

    /// At random poses every group's lower bound is at most its brute-force value, and
    /// the least of them is the pose's clearance (so they are not vacuous).
    #[test]
    fn group_lower_bounds_hold_against_brute_force() {
        let c = checker();
        let payload = c.robot.index("payload").unwrap();
        let stack = c.cell.obstacles.len() - 1;
        let boxes = ContactSet {
            pairs: vec![ContactPair {
                link: payload,
                obstacle: stack,
                part: None,
            }],
        };
        let mut rng = SplitMix64::new(11);
        let mut deep = 0;
        for _ in 0..150 {
            let th = random_theta(&mut rng, &c);
            for set in [&ContactSet::none(), &boxes] {
                let f = c.find(&th, set);
                let (cell, pairs) = brute(&c, &th, set);
                let g = &f.lower;
                for l in 0..cell.len() {
                    assert!(g.cell[l] <= cell[l].0 + 1e-12, "link {l}: {g:?} {cell:?}");
                    assert!(g.cell_margin[l] <= cell[l].1 + 1e-12, "link {l}");
                }
                for p in 0..pairs.len() {
                    assert!(g.pair[p] <= pairs[p] + 1e-12, "pair {p}: {g:?} {pairs:?}");
                }
                let r = c.report(&f);
                let least = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
                assert_eq!(least(&g.cell), r.cell);
                assert_eq!(least(&g.pair), r.self_collision);
                assert_eq!(least(&g.cell_margin).min(least(&g.pair) - 0.05), r.margin);
                deep += usize::from(r.distance < -0.05);
            }
        }
        assert!(deep > 0, "no pose penetrates");
    }

    /// Along random 1 s moves at 1 ms, the bound from every 50th sample holds at every
    /// sample against the dense check (distance and margin, no allowed contact), and
    /// the upper bound of the margin too.
    #[test]
    fn the_bound_between_samples_holds() {
        let c = checker();
        let mut rng = SplitMix64::new(3);
        let none = ContactSet::none();
        for _ in 0..6 {
            let (a, b) = (random_theta(&mut rng, &c), random_theta(&mut rng, &c));
            let traj = Poly7::new(&a, &b, 1.0).unwrap();
            let th: Vec<Vec<f64>> = (0..=1000).map(|k| traj.at(k as f64 * 1e-3).0).collect();
            let g = Groups::new(&c, &th);
            let dense: Vec<_> = th.iter().map(|t| c.clearance(t)).collect();
            for k in (0..th.len()).step_by(50) {
                let f = c.find(&th[k], &none);
                let r = c.report(&f);
                for j in 0..th.len() {
                    let d = &dense[j];
                    assert!(g.distance_lower(k, j, &f.lower) <= d.distance + 1e-12);
                    assert!(g.margin_lower(k, j, &f.lower, 0.05) <= d.margin + 1e-12);
                    assert!(g.margin_upper(k, j, r.cell_margin, r.self_margin) >= d.margin - 1e-12);
                }
            }
        }
    }
}
