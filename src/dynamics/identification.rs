//! Identification of the palletizer's inertial parameters from the paper's published
//! inertia matrix (eq. (2)-(3)).
//!
//! The reduced mass matrix of the URDF is linear in each link's standard inertial
//! parameters (mass, first moment, inertia about the link origin), so it is computed
//! once per parameter through the RDM itself (the regressor). Each fitted link is
//! parametrised so that it is physically valid by construction: mass inside a stated
//! range, centre of mass inside the body's box in the arm plane (lateral position
//! fixed), and inertia `tr(S) 1 - S` from a positive semi-definite second-moment
//! matrix `S = m L L^T` (triangle inequality automatic). The fit minimises the entries'
//! errors relative to each entry's largest magnitude over the working range in the
//! p-norm, with p raised from 2 (least squares) to 64, which drives the fit towards the
//! smallest *maximum* relative error: what the target (3 % per entry) measures. A weak
//! prior keeps masses plausible where M does not decide them.

use crate::description::{Description, DescriptionError, Inertial};
use crate::dynamics::paper::printed_mass_matrix;
use crate::dynamics::rnea::{DynamicsError, InertialParams, Rdm};
use crate::palletizer::{Design, FitSpec, urdf_text};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use thiserror::Error;

/// Why an identification failed.
#[derive(Debug, Error)]
pub enum IdentificationError {
    /// The URDF built from the design (template or result) does not load.
    #[error(transparent)]
    Description(#[from] DescriptionError),
    #[error(transparent)]
    Dynamics(#[from] DynamicsError),
    /// The fit produced a physically invalid inertial.
    #[error("identified inertial of {link} is invalid: {reason}")]
    Invalid {
        link: String,
        reason: crate::description::InertialError,
    },
}

/// Entries compared with the paper: (label, row, column).
pub const ENTRIES: [(&str, usize, usize); 6] = [
    ("M11", 0, 0),
    ("M22", 1, 1),
    ("M33", 2, 2),
    ("M23", 1, 2),
    ("M12", 0, 1),
    ("M13", 0, 2),
];

/// How well one entry matches over the working range.
#[derive(Debug, Clone, PartialEq)]
pub struct EntryFit {
    pub entry: &'static str,
    /// Largest |M_urdf - M_paper| over the grid, kg·m².
    pub max_abs_error: f64,
    /// Largest |M_paper| of the entry over the grid (M11's for M12, M13, which the
    /// paper prints as 0), kg·m².
    pub scale: f64,
    /// `max_abs_error / scale`.
    pub relative: f64,
    /// (theta2, theta3) of the largest error, rad.
    pub worst_at: [f64; 2],
}

/// The working range of joints 2 and 3: their URDF limits and the combined limit
/// `theta3 - theta2 in [lo, hi]`, sampled on an `n x n` grid (theta1 and theta4 do not
/// enter M). Returns full 4-vectors with theta1 = theta4 = 0.
pub fn working_grid(limits: [(f64, f64); 2], diff: (f64, f64), n: usize) -> Vec<[f64; 4]> {
    let mut out = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let t2 = limits[0].0 + (limits[0].1 - limits[0].0) * i as f64 / (n - 1) as f64;
            let t3 = limits[1].0 + (limits[1].1 - limits[1].0) * j as f64 / (n - 1) as f64;
            let d = t3 - t2;
            if d >= diff.0 - 1e-12 && d <= diff.1 + 1e-12 {
                out.push([0.0, t2, t3, 0.0]);
            }
        }
    }
    out
}

/// The working range of the shipped design (joint limits and the combined limit).
pub fn design_grid(design: &Design, n: usize) -> Vec<[f64; 4]> {
    let lim = |name: &str| {
        let j = design
            .joints
            .iter()
            .find(|j| j.name == name)
            .expect("design joint");
        j.limits
    };
    let (_, _, _, lo, hi) = design.combined[0].clone();
    working_grid([lim("joint2"), lim("joint3")], (lo, hi), n)
}

/// Compare an inertia matrix function (n x n, n >= 3) with the printed one on `grid`.
pub fn compare_with_paper(
    m_of: impl Fn(&[f64]) -> DMatrix<f64>,
    grid: &[[f64; 4]],
) -> Vec<EntryFit> {
    let mut scale = [0.0f64; 6];
    let mut worst = [(0.0f64, [0.0, 0.0]); 6];
    for th in grid {
        let p = printed_mass_matrix(th);
        let m = m_of(th);
        for (e, &(_, r, c)) in ENTRIES.iter().enumerate() {
            scale[e] = scale[e].max(p[(r, c)].abs());
            let d = (m[(r, c)] - p[(r, c)]).abs();
            if d > worst[e].0 {
                worst[e] = (d, [th[1], th[2]]);
            }
        }
    }
    scale[4] = scale[0];
    scale[5] = scale[0];
    ENTRIES
        .iter()
        .enumerate()
        .map(|(e, &(name, _, _))| EntryFit {
            entry: name,
            max_abs_error: worst[e].0,
            scale: scale[e],
            relative: worst[e].0 / scale[e],
            worst_at: worst[e].1,
        })
        .collect()
}

/// Result of [`identify`].
#[derive(Debug, Clone)]
pub struct Identification {
    /// Identified inertial of each fitted link (link frame).
    pub inertials: Vec<(String, Inertial)>,
    /// Fit per entry over the working range.
    pub entries: Vec<EntryFit>,
    /// Number of grid configurations.
    pub grid_points: usize,
    /// p-norm stages and total Levenberg-Marquardt iterations.
    pub rounds: usize,
    pub iterations: usize,
}

struct FitLink {
    link: usize,
    name: String,
    spec: FitSpec,
}

/// Smallest radius of gyration allowed along any axis, m.
pub const MIN_GYRATION: f64 = 0.02;

/// Number of free parameters of a link.
fn n_params(spec: &FitSpec) -> usize {
    if spec.axisymmetric { 4 } else { 7 }
}

/// Box bounds of a link's parameters: mass, centre of mass (x, z), and the factor L of
/// the second moment per unit mass `S = L L^T` (x-z block lower triangular, then y).
fn bounds(spec: &FitSpec) -> Vec<(f64, f64)> {
    let (lo, hi) = spec.mass_range;
    let g = spec.gyration_max;
    let cz = (
        spec.com_center[1] - spec.com_half[1],
        spec.com_center[1] + spec.com_half[1],
    );
    // Smallest radius of gyration of any body about any axis: a real body has
    // thickness (and this keeps printed inertias clear of the triangle-inequality edge).
    let gmin = MIN_GYRATION;
    if spec.axisymmetric {
        vec![(lo, hi), cz, (gmin, g[0]), (gmin, g[1])]
    } else {
        let cx = (
            spec.com_center[0] - spec.com_half[0],
            spec.com_center[0] + spec.com_half[0],
        );
        vec![
            (lo, hi),
            cx,
            cz,
            (gmin, g[0]),
            (-g[1], g[1]),
            (gmin, g[1]),
            (gmin, g[2]),
        ]
    }
}

/// Physical inertial from the bounded parameters: valid by construction (positive
/// mass, S = m L L^T positive semi-definite, inertia tr(S) 1 - S).
fn inertial_of(spec: &FitSpec, u: &[f64]) -> Inertial {
    let m = u[0];
    let (com, s) = if spec.axisymmetric {
        let (r, rz) = (u[2], u[3]);
        (
            Vector3::new(0.0, 0.0, u[1]),
            Matrix3::from_diagonal(&Vector3::new(r * r, r * r, rz * rz)),
        )
    } else {
        let (l11, l21, l22, ly) = (u[3], u[4], u[5], u[6]);
        let sxx = l11 * l11;
        let sxz = l11 * l21;
        let szz = l21 * l21 + l22 * l22;
        (
            Vector3::new(u[1], spec.com_y, u[2]),
            Matrix3::new(sxx, 0.0, sxz, 0.0, ly * ly, 0.0, sxz, 0.0, szz),
        )
    };
    let s = s * m;
    let inertia = Matrix3::identity() * s.trace() - s;
    Inertial {
        mass: m,
        com,
        inertia,
    }
}

/// Initial parameters: prior mass, centre of the box, half the largest gyration.
fn initial_params(spec: &FitSpec) -> Vec<f64> {
    let g = spec.gyration_max;
    if spec.axisymmetric {
        vec![spec.mass_prior, spec.com_center[1], 0.5 * g[0], 0.5 * g[1]]
    } else {
        vec![
            spec.mass_prior,
            spec.com_center[0],
            spec.com_center[1],
            0.5 * g[0],
            0.0,
            0.5 * g[1],
            0.5 * g[2],
        ]
    }
}

/// The 10 standard parameters in the order the regressor uses.
fn standard(p: &InertialParams) -> [f64; 10] {
    let i = &p.i_o;
    [
        p.mass,
        p.h.x,
        p.h.y,
        p.h.z,
        i[(0, 0)],
        i[(1, 1)],
        i[(2, 2)],
        i[(0, 1)],
        i[(0, 2)],
        i[(1, 2)],
    ]
}

fn unit_param(k: usize) -> InertialParams {
    let mut p = InertialParams::zero();
    match k {
        0 => p.mass = 1.0,
        1..=3 => p.h[k - 1] = 1.0,
        4..=6 => p.i_o[(k - 4, k - 4)] = 1.0,
        7 => {
            p.i_o[(0, 1)] = 1.0;
            p.i_o[(1, 0)] = 1.0
        }
        8 => {
            p.i_o[(0, 2)] = 1.0;
            p.i_o[(2, 0)] = 1.0
        }
        _ => {
            p.i_o[(1, 2)] = 1.0;
            p.i_o[(2, 1)] = 1.0
        }
    }
    p
}

/// Placeholder inertials (priors) for writing a first URDF.
pub fn prior_inertials(design: &Design) -> Vec<(String, Inertial)> {
    design
        .links
        .iter()
        .filter_map(|l| {
            l.fit
                .as_ref()
                .map(|s| (l.name.to_string(), inertial_of(s, &initial_params(s))))
        })
        .collect()
}

/// Identify the inertials of every fitted link of `design` against the printed M over
/// the working range (`grid_n` x `grid_n` grid), and report the residual per entry.
pub fn identify(design: &Design, grid_n: usize) -> Result<Identification, IdentificationError> {
    let text = urdf_text(design, &prior_inertials(design), "identification template");
    let desc = Description::from_urdf_str(&text, "identification template")?;
    let grid = design_grid(design, grid_n);
    let ng = grid.len();
    let fit_links: Vec<FitLink> = design
        .links
        .iter()
        .filter_map(|l| {
            l.fit.as_ref().map(|s| FitLink {
                link: desc.link_index(l.name).expect("design link"),
                name: l.name.to_string(),
                spec: s.clone(),
            })
        })
        .collect();
    let (y, t) = scaled_regressor(design, &desc, &fit_links, &grid)?;
    let unknowns = Unknowns::new(fit_links);
    let mut u = unknowns.initial();
    // Minimise the p-norm of the relative errors with p raised stage by stage
    // (2, 4, ..., 64): p = 2 is least squares, large p approaches the minimax fit that
    // the per-entry target measures.
    let mut total_iter = 0;
    let stages = [2.0f64, 4.0, 8.0, 16.0, 32.0, 64.0];
    for &p in &stages {
        total_iter += p_norm_stage(&y, &t, &unknowns, &mut u, p);
    }
    let rounds = stages.len();
    let inertials: Vec<(String, Inertial)> = (0..unknowns.links.len())
        .map(|a| (unknowns.links[a].name.clone(), unknowns.inertial(a, &u)))
        .collect();
    for (name, ine) in &inertials {
        ine.check().map_err(|reason| IdentificationError::Invalid {
            link: name.clone(),
            reason,
        })?;
    }
    // Report from a URDF built with the result (what is shipped).
    let text = urdf_text(design, &inertials, "identification result");
    let desc2 = Description::from_urdf_str(&text, "identification result")?;
    let rdm = Rdm::new(&desc2)?;
    let entries = compare_with_paper(|th| rdm.mass_matrix(th), &grid);
    Ok(Identification {
        inertials,
        entries,
        grid_points: ng,
        rounds,
        iterations: total_iter,
    })
}

/// The compared entries of an inertia matrix, in the order of [`ENTRIES`].
fn entries_of(m: &DMatrix<f64>) -> [f64; 6] {
    let mut e = [0.0; 6];
    for (k, &(_, r, c)) in ENTRIES.iter().enumerate() {
        e[k] = m[(r, c)];
    }
    e
}

/// The linear problem `Y pi = t` over `grid`: the regressor Y (rows: grid point x
/// entry; columns: the 10 standard parameters of each fitted link, computed through the
/// RDM with one unit parameter) and the target t = printed M - the part of the given
/// (not fitted) inertials, both rows divided by the entry's largest printed magnitude.
fn scaled_regressor(
    design: &Design,
    desc: &Description,
    fit_links: &[FitLink],
    grid: &[[f64; 4]],
) -> Result<(DMatrix<f64>, DVector<f64>), IdentificationError> {
    let ng = grid.len();
    let ne = ENTRIES.len();
    let nr = ng * ne;
    let np = 10 * fit_links.len();
    let mut y = DMatrix::<f64>::zeros(nr, np);
    let zero_params = vec![InertialParams::zero(); desc.links.len()];
    for (a, fl) in fit_links.iter().enumerate() {
        for k in 0..10 {
            let mut params = zero_params.clone();
            params[fl.link] = unit_param(k);
            let rdm = Rdm::with_link_params(desc, &params)?;
            for (g, th) in grid.iter().enumerate() {
                let e = entries_of(&rdm.mass_matrix(th));
                for (q, v) in e.iter().enumerate() {
                    y[(g * ne + q, 10 * a + k)] = *v;
                }
            }
        }
    }
    let mut fixed_params = zero_params.clone();
    for l in &design.links {
        if let Some((ine, _)) = l.given {
            let idx = desc.link_index(l.name).expect("design link");
            fixed_params[idx] = InertialParams::from_com(ine.mass, ine.com, ine.inertia);
        }
    }
    let rdm_fixed = Rdm::with_link_params(desc, &fixed_params)?;
    // Target t = (paper - fixed) / scale, rows scaled.
    let mut scale = [0.0f64; 6];
    let mut paper = vec![[0.0; 6]; ng];
    for (g, th) in grid.iter().enumerate() {
        paper[g] = entries_of(&printed_mass_matrix(th));
        for q in 0..ne {
            scale[q] = scale[q].max(paper[g][q].abs());
        }
    }
    scale[4] = scale[0];
    scale[5] = scale[0];
    let mut t = DVector::<f64>::zeros(nr);
    for (g, th) in grid.iter().enumerate() {
        let fx = entries_of(&rdm_fixed.mass_matrix(th));
        for q in 0..ne {
            t[g * ne + q] = (paper[g][q] - fx[q]) / scale[q];
            for col in 0..np {
                y[(g * ne + q, col)] /= scale[q];
            }
        }
    }
    Ok((y, t))
}

/// Weight of the mass prior `w ln(m / prior)` per link, which keeps masses plausible
/// where M does not decide them.
const W_MASS: f64 = 0.003;

/// The unknowns of the fit: the bounded parameters of every fitted link, concatenated.
struct Unknowns {
    links: Vec<FitLink>,
    /// Where each link's parameters start.
    offsets: Vec<usize>,
    /// Box bounds of every unknown.
    bounds: Vec<(f64, f64)>,
}

impl Unknowns {
    fn new(links: Vec<FitLink>) -> Self {
        let offsets: Vec<usize> = links
            .iter()
            .scan(0, |acc, fl| {
                let o = *acc;
                *acc += n_params(&fl.spec);
                Some(o)
            })
            .collect();
        let bounds: Vec<(f64, f64)> = links.iter().flat_map(|fl| bounds(&fl.spec)).collect();
        Unknowns {
            links,
            offsets,
            bounds,
        }
    }

    /// Number of unknowns.
    fn len(&self) -> usize {
        self.links.iter().map(|fl| n_params(&fl.spec)).sum()
    }

    fn initial(&self) -> Vec<f64> {
        self.links
            .iter()
            .flat_map(|fl| initial_params(&fl.spec))
            .collect()
    }

    /// The physical inertial of link `a`.
    fn inertial(&self, a: usize, u: &[f64]) -> Inertial {
        let fl = &self.links[a];
        let o = self.offsets[a];
        inertial_of(&fl.spec, &u[o..o + n_params(&fl.spec)])
    }

    /// The standard parameters pi (10 per link) of the unknowns.
    fn standard(&self, u: &[f64]) -> DVector<f64> {
        let mut pi = DVector::zeros(10 * self.links.len());
        for a in 0..self.links.len() {
            let ine = self.inertial(a, u);
            let s = standard(&InertialParams::from_com(ine.mass, ine.com, ine.inertia));
            for k in 0..10 {
                pi[10 * a + k] = s[k];
            }
        }
        pi
    }

    /// Residuals of the mass prior, one per link.
    fn prior_residuals(&self, u: &[f64]) -> Vec<f64> {
        self.links
            .iter()
            .enumerate()
            .map(|(a, fl)| W_MASS * (u[self.offsets[a]] / fl.spec.mass_prior).ln())
            .collect()
    }

    fn clamp(&self, u: &mut [f64]) {
        for (x, (lo, hi)) in u.iter_mut().zip(&self.bounds) {
            *x = x.clamp(*lo, *hi);
        }
    }

    /// Central-difference Jacobians of pi and of the prior residuals with respect to
    /// the unknowns, and the prior residuals at `u`.
    fn jacobians(&self, u: &[f64]) -> (DMatrix<f64>, DMatrix<f64>, Vec<f64>) {
        let nu = self.len();
        let mut d = DMatrix::<f64>::zeros(10 * self.links.len(), nu);
        let pr0 = self.prior_residuals(u);
        let mut dp = DMatrix::<f64>::zeros(pr0.len(), nu);
        for k in 0..nu {
            let h = 1e-7 * (1.0 + u[k].abs());
            let mut up = u.to_vec();
            let mut um = u.to_vec();
            up[k] += h;
            um[k] -= h;
            let dpi = (self.standard(&up) - self.standard(&um)) / (2.0 * h);
            d.set_column(k, &dpi);
            let (rp, rm) = (self.prior_residuals(&up), self.prior_residuals(&um));
            for i in 0..pr0.len() {
                dp[(i, k)] = (rp[i] - rm[i]) / (2.0 * h);
            }
        }
        (d, dp, pr0)
    }
}

/// One stage of the p-norm minimisation: a projected Levenberg-Marquardt on the
/// residuals rho_i = (|r_i| / c)^(p/2) of `r = Y pi(u) - t`, whose squares sum to the
/// p-th power of the p-norm (c fixes the scale at the start of the stage), plus the
/// mass prior. Updates `u`; returns the number of iterations.
fn p_norm_stage(
    y: &DMatrix<f64>,
    t: &DVector<f64>,
    unknowns: &Unknowns,
    u: &mut Vec<f64>,
    p: f64,
) -> usize {
    let nr = t.len();
    let nu = unknowns.len();
    let r0 = y * &unknowns.standard(u) - t;
    let c_scale = r0.amax().max(1e-12);
    let objective = |u: &[f64]| -> f64 {
        let r = y * &unknowns.standard(u) - t;
        let main: f64 = r.iter().map(|x| (x.abs() / c_scale).powf(p)).sum();
        let pr: f64 = unknowns.prior_residuals(u).iter().map(|x| x * x).sum();
        main + pr
    };
    let mut iterations = 0;
    let mut lambda = 1e-3;
    let mut f_now = objective(u);
    for _it in 0..150 {
        iterations += 1;
        let (d, dp, pr0) = unknowns.jacobians(u);
        let r = y * &unknowns.standard(u) - t;
        let mut jr = y * &d; // dr/du
        let mut rho = DVector::<f64>::zeros(nr);
        for i in 0..nr {
            let a = r[i].abs() / c_scale;
            rho[i] = a.powf(0.5 * p);
            let dfac = 0.5 * p * a.powf(0.5 * p - 1.0) * r[i].signum() / c_scale;
            for k in 0..nu {
                jr[(i, k)] *= dfac;
            }
        }
        let jtj = jr.transpose() * &jr + dp.transpose() * &dp;
        let g = jr.transpose() * &rho + dp.transpose() * DVector::from_vec(pr0);
        let free: Vec<usize> = (0..nu)
            .filter(|&k| {
                let (lo, hi) = unknowns.bounds[k];
                let eps = 1e-12 * (1.0 + hi.abs().max(lo.abs()));
                !((u[k] <= lo + eps && g[k] > 0.0) || (u[k] >= hi - eps && g[k] < 0.0))
            })
            .collect();
        if free.is_empty() {
            break;
        }
        let nf = free.len();
        let mut improved = false;
        for _try in 0..20 {
            let mut lhs = DMatrix::<f64>::zeros(nf, nf);
            let mut rhs = DVector::<f64>::zeros(nf);
            for (a, &i) in free.iter().enumerate() {
                rhs[a] = -g[i];
                for (b, &j) in free.iter().enumerate() {
                    lhs[(a, b)] = jtj[(i, j)];
                }
                lhs[(a, a)] += lambda * (jtj[(i, i)] + 1e-12);
            }
            let Some(ch) = lhs.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let step = ch.solve(&rhs);
            let mut cand = u.clone();
            for (a, &i) in free.iter().enumerate() {
                cand[i] += step[a];
            }
            unknowns.clamp(&mut cand);
            let f_new = objective(&cand);
            if f_new < f_now {
                let rel = (f_now - f_new) / f_now.max(1e-300);
                *u = cand;
                f_now = f_new;
                lambda = (lambda * 0.2).max(1e-12);
                improved = rel > 1e-10;
                break;
            }
            lambda *= 8.0;
        }
        if !improved {
            break;
        }
    }
    iterations
}
