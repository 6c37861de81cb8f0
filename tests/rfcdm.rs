//! The RFCDM (eq. (7)-(8)): its rigid limit, agreement of its forward and inverse forms,
//! the natural frequency of a flexible pendulum against the closed form, the stopping
//! rule of the static equilibrium and the sample-count errors.

mod common;
use common::*;
use palletizer_energy::description::Description;
use palletizer_energy::drives::{DriveSpec, Drives};
use palletizer_energy::dynamics::core::{CoreKind, RigidCore};
use palletizer_energy::dynamics::rnea::{GRAVITY, Rdm};
use palletizer_energy::rfcdm::{
    MAX_SAMPLES, RfcdmError, StaticSolve, forward, forward_with, inverse, static_link_angles,
};
use palletizer_energy::trajectory::{Poly7, Sampled, Trajectory};

fn plan() -> Poly7 {
    Poly7::new(&[1.37, 1.30, 2.99, 0.0], &[0.0, 0.83, 2.19, 0.0], 1.5).unwrap()
}

#[test]
fn inverse_form_reaches_the_rigid_limit_as_stiffness_grows() {
    let d = palletizer();
    let dr = drives(&d);
    let core = RigidCore::new(CoreKind::Urdf, Rdm::new(&d).unwrap()).unwrap();
    let p = plan();
    // keep the filter time constant B/K small as well
    let dr = dr
        .map(|x| DriveSpec {
            stiffness: x.stiffness * 1e4,
            damping: x.damping * 1e2,
            ..x.clone()
        })
        .unwrap();
    let rec = inverse(&core, &dr, &p, 1e-3, 1.5).unwrap();
    let mut worst = [0.0f64; 4];
    let mut peak = [0.0f64; 4];
    for (i, &t) in rec.t.iter().enumerate() {
        let (q, dq, ddq) = p.at(t);
        let tau = core.inverse_dynamics(&q, &dq, &ddq);
        let rigid = dr.rigid_motor_torques(&ddq, &tau);
        for k in 0..4 {
            worst[k] = worst[k].max((rec.t_m[i][k] - rigid[k]).abs());
            peak[k] = peak[k].max(rigid[k].abs());
            // theta_m -> I theta_l
            assert!((rec.theta_m[i][k] / dr[k].ratio() - q[k]).abs() < 1e-6);
        }
    }
    for k in 0..3 {
        assert!(
            worst[k] < 1e-3 * peak[k],
            "joint {}: {} of {}",
            k + 1,
            worst[k],
            peak[k]
        );
    }
}

#[test]
fn forward_form_follows_the_motor_angles_the_inverse_form_computed() {
    // inverse: link plan -> motor angles; forward with those motor angles must give the
    // link plan back (two different algorithms: exact first-order solve vs RK4 of the
    // full second-order link dynamics)
    let d = palletizer();
    let dr = drives(&d);
    let core = RigidCore::new(CoreKind::Urdf, Rdm::new(&d).unwrap()).unwrap();
    let p = plan();
    let dt = 1e-3;
    let inv = inverse(&core, &dr, &p, dt, 1.5).unwrap();
    let n = 4;
    let by = |v: &Vec<Vec<f64>>| -> Vec<Vec<f64>> {
        v.iter()
            .map(|x| (0..n).map(|k| x[k] / dr[k].ratio()).collect())
            .collect()
    };
    let motor_plan = Sampled::new(
        "motor/I",
        dt,
        by(&inv.theta_m),
        by(&inv.dtheta_m),
        by(&inv.ddtheta_m),
    )
    .unwrap();
    let fwd = forward(&core, &dr, &motor_plan, 1e-4, dt, 1.5).unwrap();
    let mut worst = [0.0f64; 4];
    let mut tpeak = [0.0f64; 4];
    for i in 0..fwd.t.len() {
        for k in 0..n {
            worst[k] = worst[k].max((fwd.theta[i][k] - inv.theta[i][k]).abs());
            tpeak[k] = tpeak[k].max(inv.tau_link[i][k].abs());
        }
    }
    // the motor plan is a quintic-Hermite interpolation of 1 ms samples: link angles
    // agree to micro-radians (deflections themselves are ~1e-4 rad)
    for k in 0..3 {
        assert!(worst[k] < 5e-6, "joint {}: {:.2e} rad", k + 1, worst[k]);
    }
    let mut terr = [0.0f64; 4];
    for i in 50..fwd.t.len() {
        for k in 0..n {
            terr[k] = terr[k].max((fwd.tau_link[i][k] - inv.tau_link[i][k]).abs());
        }
    }
    for k in 0..3 {
        assert!(
            terr[k] < 0.01 * tpeak[k],
            "joint {} torque: {} of {}",
            k + 1,
            terr[k],
            tpeak[k]
        );
    }
}

/// A hanging pendulum on a reducer spring: small oscillations about the equilibrium
/// have omega^2 = (K + m g l) / (I_c + m l^2) (motor held still, B = 0).
#[test]
fn flexible_pendulum_oscillates_at_the_closed_form_frequency() {
    let desc = Description::from_file(repo("tests/data/pendulum.urdf")).unwrap();
    let k_spring = 400.0;
    let toml = format!(
        "[pivot]\nrotor_inertia = 1e-4\nreducer_stiffness = {k_spring}\nreducer_damping = 0.0\nreduction_ratio = 10.0\nmotor_torque_limit = 10.0\ntorque_constant = 0.5\nwinding_resistance = 1.0\nmotor_speed_limit = 500.0\ncorner_speed = 400.0\ntorque_at_speed_limit = 6.0\n[bus]\nsupply_efficiency = 1.0\nregeneration = \"regenerate\"\nregeneration_efficiency = 1.0\nstandby_power = 0.0\n"
    );
    let dr = Drives::from_str(&toml, "pendulum.drives", &desc).unwrap();
    let core = RigidCore::new(CoreKind::Urdf, Rdm::new(&desc).unwrap()).unwrap();
    let (m, l, ic) = (2.5, 0.6, 0.35);
    // hanging down is q = pi/2; a quick small motor step excites the oscillation
    let q0 = std::f64::consts::FRAC_PI_2;
    let step = Poly7::new(&[q0], &[q0 + 0.01], 0.01).unwrap();
    let rec = forward(&core, &dr, &step, 1e-5, 1e-4, 3.0).unwrap();
    // successive upward crossings of a level inside the amplitude are one period apart
    let centre = q0 + 0.01;
    let mut crossings = vec![];
    for i in 1..rec.t.len() {
        let (a, b) = (rec.theta[i - 1][0] - centre, rec.theta[i][0] - centre);
        if rec.t[i] > 0.05 && a < 0.0 && b >= 0.0 {
            crossings.push(rec.t[i - 1] + (rec.t[i] - rec.t[i - 1]) * (-a) / (b - a));
        }
    }
    assert!(crossings.len() > 5);
    let period = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
    let omega = 2.0 * std::f64::consts::PI / period;
    let expect = ((k_spring + m * GRAVITY * l) / (ic + m * l * l)).sqrt();
    assert!(
        (omega - expect).abs() < 1e-3 * expect,
        "{omega} vs {expect}"
    );
}

/// The static equilibrium on the shipped robot meets its tolerance: `K D = G(theta)` to
/// the rounding of `K D` (plus 1e-12 of the gravity load), at three postures.
#[test]
fn static_equilibrium_converges_on_the_shipped_robot() {
    let d = palletizer();
    let dr = drives(&d);
    let core = RigidCore::new(CoreKind::Urdf, Rdm::new(&d).unwrap()).unwrap();
    for plan0 in [
        [1.37, 1.30, 2.99, 0.0],
        [0.0, 1.2, 3.3, 0.0],
        [1.2, 0.7, 2.9, 0.0],
    ] {
        let s = StaticSolve::default();
        let q = static_link_angles(&core, &dr, &plan0, 0.0, &s).unwrap();
        let g = core.gravity(&q);
        let load = g.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        for k in 0..4 {
            let r = dr[k].stiffness() * (plan0[k] - q[k]) - g[k];
            let tol =
                s.rtol * load + 64.0 * f64::EPSILON * dr[k].stiffness() * (1.0 + plan0[k].abs());
            assert!(r.abs() <= tol, "joint {}: {r:e} N·m > {tol:e}", k + 1);
        }
        // the robot does sag (D ~ 1e-4 rad at joint 2): the solve is not the identity
        assert!((q[1] - plan0[1]).abs() > 1e-6, "{q:?}");
    }
}

/// A cap too small for the fixed point (one iteration: the residual is still
/// `G(plan) - G(theta_1)`, about `dG/dtheta D`) is `NoConvergence`, naming the time, the
/// joint and the residual, in `static_link_angles` and through `forward_with`.
#[test]
fn static_equilibrium_reports_no_convergence_at_an_absurd_cap() {
    let d = palletizer();
    let dr = drives(&d);
    let core = RigidCore::new(CoreKind::Urdf, Rdm::new(&d).unwrap()).unwrap();
    let p = plan();
    let one = StaticSolve {
        min_iterations: 0,
        max_iterations: 1,
        ..StaticSolve::default()
    };
    let (p0, _, _) = p.at(0.0);
    match static_link_angles(&core, &dr, &p0, 0.25, &one) {
        Err(RfcdmError::NoConvergence {
            t,
            joint,
            residual,
            tolerance,
            iterations,
        }) => {
            assert_eq!(t, 0.25);
            assert_eq!(iterations, 1);
            assert!(d.joints.iter().any(|j| j.name == joint), "{joint}");
            assert!(residual.abs() > tolerance && tolerance > 0.0);
        }
        other => panic!("expected NoConvergence, got {other:?}"),
    }
    let e = forward_with(&core, &dr, &p, 1e-4, 1e-3, 0.01, &one).unwrap_err();
    assert!(matches!(e, RfcdmError::NoConvergence { t: 0.0, .. }), "{e}");
    // settings out of range
    for bad in [
        StaticSolve {
            rtol: f64::NAN,
            ..StaticSolve::default()
        },
        StaticSolve {
            max_iterations: 0,
            min_iterations: 0,
            ..StaticSolve::default()
        },
        StaticSolve {
            max_iterations: 5,
            ..StaticSolve::default()
        },
    ] {
        let e = static_link_angles(&core, &dr, &p0, 0.0, &bad).unwrap_err();
        assert!(
            matches!(e, RfcdmError::Solve(s) if s.max_iterations == bad.max_iterations),
            "{e}"
        );
    }
}

/// One sample (`t_end < output_dt / 2`) has no torque slope: the inverse form refuses it
/// (it used to underflow `i - 1`); the forward form records the one sample. An absurd
/// sample count is refused by both instead of overflowing.
#[test]
fn sample_counts_out_of_range_are_errors() {
    let d = palletizer();
    let dr = drives(&d);
    let core = RigidCore::new(CoreKind::Urdf, Rdm::new(&d).unwrap()).unwrap();
    let p = plan();
    let e = inverse(&core, &dr, &p, 1e-3, 4e-4).unwrap_err();
    assert!(
        matches!(e, RfcdmError::Samples { form: "inverse", samples, min: 2, .. } if samples == 1.0),
        "{e}"
    );
    let two = inverse(&core, &dr, &p, 1e-3, 1e-3).unwrap();
    assert_eq!(two.t.len(), 2);
    assert!(two.t_m.iter().flatten().all(|x| x.is_finite()));
    let one = forward(&core, &dr, &p, 1e-4, 1e-3, 4e-4).unwrap();
    assert_eq!(one.t.len(), 1);
    for e in [
        inverse(&core, &dr, &p, 1e-300, 1.0).unwrap_err(),
        forward(&core, &dr, &p, 1e-4, 1e-300, 1.0).unwrap_err(),
    ] {
        assert!(
            matches!(
                e,
                RfcdmError::Samples {
                    max: MAX_SAMPLES,
                    ..
                }
            ),
            "{e}"
        );
    }
}
