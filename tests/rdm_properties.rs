//! Independent checks of the URDF-derived RDM on the full palletizer (11 bodies, 7
//! mimic couplings): symmetry and positive definiteness of M, the skew-symmetry of
//! dM/dt - 2C, agreement of the Christoffel C with the recursion, and inverse dynamics
//! against a Lagrangian built from forward kinematics alone (finite differences).

mod common;
use common::*;
use nalgebra::{DMatrix, Matrix3, Vector3};
use num_dual::DualSVec64;
use palletizer_energy::description::Description;
use palletizer_energy::dynamics::rnea::{GRAVITY, Rdm, RneaWorkspace};
use palletizer_energy::kinematics::link_poses;
use palletizer_energy::rng::SplitMix64;

#[test]
fn mass_matrix_is_symmetric_positive_definite_on_a_grid() {
    let d = palletizer();
    let rdm = Rdm::new(&d).unwrap();
    let mut worst_min_eig = f64::INFINITY;
    for i in 0..15 {
        for j in 0..15 {
            let th2 = 5f64.to_radians() + 125f64.to_radians() * i as f64 / 14.0;
            let th3 = 70f64.to_radians() + 150f64.to_radians() * j as f64 / 14.0;
            let m = rdm.mass_matrix(&[0.4, th2, th3, 1.0]);
            assert!((&m - m.transpose()).amax() < 1e-9 * m.amax());
            let eig = m.symmetric_eigen().eigenvalues;
            worst_min_eig = worst_min_eig.min(eig.min());
        }
    }
    // the smallest eigenvalue is the flange rotation: payload and flange about the
    // vertical, a few kg m^2; anything near zero would mean a joint moving no inertia
    assert!(worst_min_eig > 1.0, "{worst_min_eig}");
}

fn dm_dt(rdm: &Rdm, th: &[f64], dth: &[f64]) -> DMatrix<f64> {
    let h = 1e-6;
    let p: Vec<f64> = th.iter().zip(dth).map(|(a, b)| a + h * b).collect();
    let m: Vec<f64> = th.iter().zip(dth).map(|(a, b)| a - h * b).collect();
    (rdm.mass_matrix(&p) - rdm.mass_matrix(&m)) / (2.0 * h)
}

#[test]
fn dm_dt_minus_2c_is_skew_and_christoffel_c_matches_the_recursion() {
    let d = palletizer();
    let rdm = Rdm::new(&d).unwrap();
    let mut rng = SplitMix64::new(11);
    for _ in 0..50 {
        let th = random_config(&mut rng, &d);
        let dth: Vec<f64> = (0..4).map(|_| rng.range(-2.0, 2.0)).collect();
        let c = rdm.coriolis_matrix(&th, &dth);
        // dM/dt by finite differences of M along the motion: independent of the
        // dual-number dM/dtheta inside the Christoffel symbols
        let n = dm_dt(&rdm, &th, &dth) - 2.0 * &c;
        let scale = c.amax().max(1.0);
        assert!(
            (&n + n.transpose()).amax() < 1e-6 * scale,
            "{}",
            (&n + n.transpose()).amax()
        );
        // C dtheta from Christoffel symbols equals the recursion's velocity terms
        let cd = &c * nalgebra::DVector::from_vec(dth.clone());
        let rnea = rdm.coriolis(&th, &dth);
        assert!((cd - rnea).amax() < 1e-9 * scale);
    }
}

/// Kinetic and potential energy of every link from forward kinematics only: body
/// Jacobians by central differences of the link poses.
struct Lagrangian<'a> {
    d: &'a Description,
}

impl Lagrangian<'_> {
    fn mass_matrix(&self, th: &[f64]) -> DMatrix<f64> {
        let n = th.len();
        let h = 1e-6;
        let poses = link_poses(self.d, th);
        let mut m = DMatrix::zeros(n, n);
        let mut jv = vec![vec![Vector3::zeros(); n]; self.d.links.len()];
        let mut jw = vec![vec![Vector3::zeros(); n]; self.d.links.len()];
        for k in 0..n {
            let mut a = th.to_vec();
            let mut b = th.to_vec();
            a[k] += h;
            b[k] -= h;
            let (pa, pb) = (link_poses(self.d, &a), link_poses(self.d, &b));
            for (l, link) in self.d.links.iter().enumerate() {
                let Some(ine) = link.inertial else { continue };
                let ca = pa[l] * nalgebra::Point3::from(ine.com);
                let cb = pb[l] * nalgebra::Point3::from(ine.com);
                jv[l][k] = (ca - cb) / (2.0 * h);
                let dr = pa[l].rotation * pb[l].rotation.inverse();
                jw[l][k] = dr.scaled_axis() / (2.0 * h);
            }
        }
        for (l, link) in self.d.links.iter().enumerate() {
            let Some(ine) = link.inertial else { continue };
            if l == self.d.root {
                continue;
            }
            let r = poses[l].rotation.to_rotation_matrix();
            let iw: Matrix3<f64> = r.matrix() * ine.inertia * r.matrix().transpose();
            for i in 0..n {
                for j in 0..n {
                    m[(i, j)] +=
                        ine.mass * jv[l][i].dot(&jv[l][j]) + jw[l][i].dot(&(iw * jw[l][j]));
                }
            }
        }
        m
    }

    fn potential(&self, th: &[f64]) -> f64 {
        let poses = link_poses(self.d, th);
        self.d
            .links
            .iter()
            .enumerate()
            .filter_map(|(l, link)| link.inertial.map(|i| (l, i)))
            .map(|(l, i)| i.mass * GRAVITY * (poses[l] * nalgebra::Point3::from(i.com)).z)
            .sum()
    }

    /// tau = d/dt (M dth) - dT/dth + dV/dth along th(t), all by central differences.
    fn torque(&self, traj: &dyn Fn(f64) -> (Vec<f64>, Vec<f64>), t: f64) -> Vec<f64> {
        let ht = 1e-4;
        let p = |t: f64| {
            let (th, dth) = traj(t);
            self.mass_matrix(&th) * nalgebra::DVector::from_vec(dth)
        };
        let dp = (p(t + ht) - p(t - ht)) / (2.0 * ht);
        let (th, dth) = traj(t);
        let n = th.len();
        let hq = 1e-5;
        let kin = |q: &[f64]| {
            let v = nalgebra::DVector::from_vec(dth.clone());
            0.5 * v.dot(&(self.mass_matrix(q) * &v))
        };
        (0..n)
            .map(|k| {
                let mut a = th.clone();
                let mut b = th.clone();
                a[k] += hq;
                b[k] -= hq;
                let dt_dq = (kin(&a) - kin(&b)) / (2.0 * hq);
                let dv_dq = (self.potential(&a) - self.potential(&b)) / (2.0 * hq);
                dp[k] - dt_dq + dv_dq
            })
            .collect()
    }
}

#[test]
fn inverse_dynamics_matches_a_lagrangian_from_forward_kinematics() {
    let d = palletizer();
    let rdm = Rdm::new(&d).unwrap();
    let lag = Lagrangian { d: &d };
    let q0 = [0.2, 0.9, 2.8, 0.3];
    let a = [0.7, -0.5, 0.8, 1.5];
    let w = [1.3, 2.1, 1.7, 0.9];
    let traj = move |t: f64| -> (Vec<f64>, Vec<f64>) {
        let th = (0..4).map(|k| q0[k] + a[k] * (w[k] * t).sin()).collect();
        let dth = (0..4).map(|k| a[k] * w[k] * (w[k] * t).cos()).collect();
        (th, dth)
    };
    for &t in &[0.1, 0.6, 1.3] {
        let (th, dth) = traj(t);
        let ddth: Vec<f64> = (0..4)
            .map(|k| -a[k] * w[k] * w[k] * (w[k] * t).sin())
            .collect();
        let tau = rdm.inverse_dynamics(&th, &dth, &ddth);
        let expect = lag.torque(&traj, t);
        let scale = expect.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        for k in 0..4 {
            // finite differences of finite differences: about 1e-6 of the largest
            // torque here (several kN m); 1e-5 leaves a margin
            assert!(
                (tau[k] - expect[k]).abs() < 1e-5 * scale,
                "t={t} joint {}: RNEA {} vs Lagrangian {}",
                k + 1,
                tau[k],
                expect[k]
            );
        }
    }
}

#[test]
fn dual_number_derivatives_match_finite_differences() {
    let d = palletizer();
    let rdm = Rdm::new(&d).unwrap();
    let th = [0.3, 1.1, 2.9, 0.2];
    let dth = [0.5, -0.8, 1.2, 0.4];
    let ddth = [1.0, 2.0, -1.5, 0.3];
    // derivatives with respect to all 12 inputs in one pass
    type D = DualSVec64<12>;
    let mk = |x: &[f64], off: usize| -> Vec<D> {
        (0..4)
            .map(|k| D::from_re(x[k]).derivative(off + k))
            .collect()
    };
    let (a, b, c) = (mk(&th, 0), mk(&dth, 4), mk(&ddth, 8));
    let mut ws = RneaWorkspace::<D>::new(&rdm);
    let mut tau = vec![D::from_re(0.0); 4];
    rdm.inverse_dynamics_into(&mut ws, &a, &b, &c, 1.0, &mut tau);
    let h = 1e-6;
    for v in 0..12 {
        let mut x = [th, dth, ddth];
        x[v / 4][v % 4] += h;
        let tp = rdm.inverse_dynamics(&x[0], &x[1], &x[2]);
        x[v / 4][v % 4] -= 2.0 * h;
        let tm = rdm.inverse_dynamics(&x[0], &x[1], &x[2]);
        for k in 0..4 {
            let fd = (tp[k] - tm[k]) / (2.0 * h);
            let ad = tau[k]
                .eps
                .unwrap_generic(nalgebra::Const::<12>, nalgebra::U1)[v];
            assert!(
                (fd - ad).abs() < 1e-5 * (1.0 + ad.abs()),
                "d tau{k} / d x{v}: {ad} vs {fd}"
            );
        }
    }
}

#[test]
fn payload_mass_enters_gravity_with_its_lever_arm() {
    // G changes by -J_payload^T (dm g) when the payload mass changes: the lever arm from
    // forward kinematics (finite differences), the torque from the RDM.
    let mut d = palletizer();
    let th = [0.0, 0.8, 3.3, 0.0];
    let g0 = Rdm::new(&d).unwrap().gravity(&th);
    d.set_link_mass("payload", 140.0).unwrap();
    let g1 = Rdm::new(&d).unwrap().gravity(&th);
    let pl = d.link_index("payload").unwrap();
    let h = 1e-6;
    for k in 0..4 {
        let mut a = th;
        let mut b = th;
        a[k] += h;
        b[k] -= h;
        let dz = (link_poses(&d, &a)[pl].translation.z - link_poses(&d, &b)[pl].translation.z)
            / (2.0 * h);
        let expect = 30.0 * GRAVITY * dz;
        assert!(
            (g1[k] - g0[k] - expect).abs() < 1e-6,
            "joint {}: {} vs {expect}",
            k + 1,
            g1[k] - g0[k]
        );
    }
}
