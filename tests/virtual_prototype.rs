//! Checks of the virtual prototype (rapier3d-f64 multibody of the palletizer) against
//! independent references: the description's forward kinematics, the URDF-derived RDM,
//! energy conservation, the mimic relations, and its error handling.
//!
//! Tolerances are stated where they are used, with the measured value they cover (see
//! also `tradeoff_table`, run with `-- --ignored --nocapture`).

mod common;

use nalgebra::Isometry3;
use palletizer_energy::description::Description;
use palletizer_energy::drives::{Drive, DriveSpec, Drives};
use palletizer_energy::dynamics::rnea::Rdm;
use palletizer_energy::kinematics::{joint_transform, link_poses};
use palletizer_energy::rng::SplitMix64;
use palletizer_energy::trajectory::{Poly7, Trajectory, Trapezoid};
use palletizer_energy::virtual_prototype::*;

/// Representative move of the issue: theta (rad) within the URDF limits and the combined
/// parallelogram limit all along (checked in `representative_move_is_feasible`).
const START: [f64; 4] = [0.0, 1.2, 3.3, 0.0];
const GOAL: [f64; 4] = [1.2, 0.7, 2.9, 0.0];
const DURATION: f64 = 1.5;

/// `theta(t) = start + rate t`: a start state with velocity for the free swing.
struct Ramp {
    start: Vec<f64>,
    rate: Vec<f64>,
}

impl Trajectory for Ramp {
    fn duration(&self) -> f64 {
        1.0
    }
    fn n(&self) -> usize {
        self.start.len()
    }
    fn eval(&self, t: f64, q: &mut [f64], dq: &mut [f64], ddq: &mut [f64]) {
        for k in 0..self.start.len() {
            q[k] = self.start[k] + self.rate[k] * t;
            dq[k] = self.rate[k];
            ddq[k] = 0.0;
        }
    }
    fn name(&self) -> &str {
        "ramp"
    }
}

/// Drives with every reducer `scale` times stiffer and `sqrt(scale)` times more damped
/// (same damping ratio).
fn stiffer(drives: &Drives, scale: f64) -> Drives {
    drives
        .map(|x| DriveSpec {
            stiffness: x.stiffness * scale,
            damping: x.damping * scale.sqrt(),
            ..x.clone()
        })
        .unwrap()
}

fn no_friction() -> VpmSettings {
    VpmSettings {
        friction: false,
        ..VpmSettings::default()
    }
}

/// Largest |T_l - tau_rdm(plan)| per joint, relative to the peak |tau_rdm| of that joint.
/// `tau_rdm` includes the (exactly known) effect of the regularisation armature, which is
/// zero when it is compensated.
fn rigid_limit_error(
    rec: &VpmRecord,
    rdm: &Rdm,
    plan: &dyn Trajectory,
    reg: &Regularisation,
) -> Vec<f64> {
    let n = rdm.n();
    let mut peak = vec![0.0f64; n];
    let mut err = vec![0.0f64; n];
    for s in &rec.samples {
        let (q, dq, ddq) = plan.at(s.time);
        let tau = rdm.inverse_dynamics(&q, &dq, &ddq);
        for j in 0..n {
            let t = tau[j]
                + (0..n)
                    .map(|k| reg.delta_mass_matrix[(j, k)] * ddq[k])
                    .sum::<f64>();
            peak[j] = peak[j].max(t.abs());
            err[j] = err[j].max((s.spring_torque[j] - t).abs());
        }
    }
    (0..n).map(|j| err[j] / peak[j]).collect()
}

fn plan_acc(plan: &dyn Trajectory, t: f64, j: usize) -> f64 {
    plan.at(t).2[j]
}

/// World poses of all links from the simulated joint values (every joint as simulated,
/// mimic joints included, so the mimic errors show).
fn poses_from_joints(desc: &Description, q: &[f64]) -> Vec<Isometry3<f64>> {
    let mut poses = vec![Isometry3::identity(); desc.links.len()];
    for (k, j) in desc.joints.iter().enumerate() {
        poses[j.child] = poses[j.parent] * joint_transform(desc, k, q[k]);
    }
    poses
}

#[test]
fn representative_move_is_feasible() {
    let desc = common::palletizer();
    let plan = Poly7::new(&START, &GOAL, DURATION).unwrap();
    for k in 0..=100 {
        let (q, _, _) = plan.at(DURATION * k as f64 / 100.0);
        for (j, &a) in desc.active.iter().enumerate() {
            let jt = &desc.joints[a];
            assert!(
                q[j] >= jt.lower && q[j] <= jt.upper,
                "{} = {}",
                jt.name,
                q[j]
            );
        }
        let d = q[2] - q[1];
        assert!(
            (0.785398163..=3.141592654).contains(&d),
            "theta3 - theta2 = {d}"
        );
    }
}

/// The rapier model is the URDF: link poses, mass matrix and gravity agree with the
/// description's kinematics and the RDM to rounding (1e-12 m / rad, 1e-9 relative). With
/// the compensated regularisation the active mass matrix is exactly the URDF's; without
/// it, it differs by exactly `Regularisation::delta_mass_matrix`.
#[test]
fn model_matches_description_and_rdm() {
    let desc = common::palletizer();
    let drives = common::drives(&desc);
    let rdm = Rdm::new(&desc).unwrap();
    let mut vpm = VirtualPrototype::new(&desc, &drives, &VpmSettings::default()).unwrap();
    let mut raw = VirtualPrototype::new(
        &desc,
        &drives,
        &VpmSettings {
            compensate_regularisation: false,
            ..VpmSettings::default()
        },
    )
    .unwrap();
    let reg = vpm.regularisation();
    assert_eq!(reg.joints, vec!["parallel_arm_pivot_joint".to_string()]);
    assert_eq!(reg.compensation.len(), 1, "{reg:?}");
    assert!(reg.delta_mass_matrix.amax() < 1e-12, "{reg:?}");
    assert!(
        matches!(&reg.status, CompensationStatus::Applied { theta, bound }
            if *theta == desc.mid_range() && *bound > 0.0 && *bound <= COMPENSATION_BOUND),
        "{reg:?}"
    );
    let reg_raw = raw.regularisation();
    assert!(reg_raw.compensation.is_empty());
    assert_eq!(reg_raw.status, CompensationStatus::Disabled);
    assert_eq!(
        reg_raw.delta_mass_matrix[(2, 2)],
        VpmSettings::default().regularisation_armature
    );

    let mut rng = SplitMix64::new(7);
    for _ in 0..20 {
        let th = common::random_config(&mut rng, &desc);
        vpm.set_configuration(&th).unwrap();
        let a = vpm.link_poses();
        let b = link_poses(&desc, &th);
        for (l, (x, y)) in a.iter().zip(&b).enumerate() {
            let dp = (x.translation.vector - y.translation.vector).norm();
            let dr = x.rotation.angle_to(&y.rotation);
            assert!(
                dp < 1e-12 && dr < 1e-12,
                "link {}: {dp:e} m, {dr:e} rad",
                desc.links[l].name
            );
        }
        let m = vpm.mass_matrix(&th).unwrap();
        let mr = rdm.mass_matrix(&th);
        let scale = mr.amax();
        assert!((&m - &mr).amax() < 1e-9 * scale, "{m}{mr}");
        let m_raw = raw.mass_matrix(&th).unwrap();
        assert!((&m_raw - &mr - &reg_raw.delta_mass_matrix).amax() < 1e-9 * scale);
        let g = vpm.gravity(&th).unwrap();
        let gr = rdm.gravity(&th);
        for j in 0..4 {
            assert!((g[j] - gr[j]).abs() < 1e-9 * gr.amax(), "{g:?} {gr}");
        }
    }
}

/// Holding still: the run starts in static equilibrium (T_l = G at the deflected
/// configuration, couplings preloaded with their steady drift), so little rings.
/// Measured over 0.5 s: the link angles stay within 1.9e-7 rad of the start and T_l within
/// 1.22 N·m of G (6.7e-4 of the largest gravity torque, about 1800 N·m: a ringing of
/// joints 2-3 that decays over the 0.5 s); the bounds are twice that. (With the massless
/// pivot of earlier URDFs: 3e-8 rad and 0.14 N·m; the 1 kg pivot's own preload is not
/// exact.)
#[test]
fn starts_in_static_equilibrium() {
    let desc = common::palletizer();
    let drives = common::drives(&desc);
    let rdm = Rdm::new(&desc).unwrap();
    let hold = Poly7::new(&START, &START, 1.0).unwrap();
    let mut vpm = VirtualPrototype::new(&desc, &drives, &no_friction()).unwrap();
    let rec = vpm
        .simulate(&hold, &DriveMode::PrescribedMotor, 0.5)
        .unwrap();
    let s0 = &rec.samples[0];
    let g0 = rdm.gravity(&s0.theta_l);
    for j in 0..4 {
        // exact equilibrium at t = 0: K D = G(theta_l)
        assert!(
            (s0.spring_torque[j] - g0[j]).abs() < 1e-6 * (1.0 + g0.amax()),
            "{s0:?}"
        );
        // the deflection is the static one, G / K (about 2e-4 rad on joint 2)
        let d = START[j] - s0.theta_l[j];
        assert!((d - g0[j] / drives[j].stiffness()).abs() < 1e-9, "{j}: {d}");
    }
    let (mut dth, mut dt) = (0.0f64, 0.0f64);
    for s in &rec.samples {
        for j in 0..4 {
            dth = dth.max((s.theta_l[j] - s0.theta_l[j]).abs());
            dt = dt.max((s.spring_torque[j] - g0[j]).abs());
        }
    }
    println!("hold: max angle change {dth:.2e} rad, max torque change {dt:.3} N·m");
    assert!(dth < 4e-7, "{dth}");
    assert!(dt < 1.35e-3 * g0.amax(), "{dt}");
}

/// Rigid limit: with reducers 1e4 times stiffer (implicit springs, which take any K at
/// the default step), the reducer torques along the poly7 move equal the RDM's inverse
/// dynamics within 0.5 % of each joint's peak torque. Measured at the defaults:
/// 0.29 / 0.07 / 0.04 / 0.23 % (joints 1-4); the largest are the first-order error of
/// the implicit (backward Euler) step on joints 1 and 4, which halves with the step.
#[test]
fn rigid_limit_matches_rdm_implicit() {
    let desc = common::palletizer();
    let drives = stiffer(&common::drives(&desc), 1e4);
    let rdm = Rdm::new(&desc).unwrap();
    let plan = Poly7::new(&START, &GOAL, DURATION).unwrap();
    let s = VpmSettings {
        spring: SpringScheme::Implicit,
        ..no_friction()
    };
    let mut vpm = VirtualPrototype::new(&desc, &drives, &s).unwrap();
    let rec = vpm
        .simulate(&plan, &DriveMode::PrescribedMotor, DURATION + 0.2)
        .unwrap();
    let e = rigid_limit_error(&rec, &rdm, &plan, &vpm.regularisation());
    println!(
        "rigid limit (implicit, K x 1e4): {:.3?} %",
        e.iter().map(|x| 100.0 * x).collect::<Vec<_>>()
    );
    for (j, x) in e.iter().enumerate() {
        assert!(*x < 5e-3, "joint {}: {:.3} %", j + 1, 100.0 * x);
    }
    assert!(rec.summary.max_coupling_residual < 1e-4);
}

/// Rigid limit with the explicit (default) scheme: reducers 100 times stiffer need a
/// 50 us step (explicit stability). Measured: 0.009 / 0.018 / 0.016 / 0.010 %; asserted
/// below 0.1 % (the issue asks for 0.5 %).
#[test]
fn rigid_limit_matches_rdm_explicit() {
    let desc = common::palletizer();
    let drives = stiffer(&common::drives(&desc), 100.0);
    let rdm = Rdm::new(&desc).unwrap();
    let plan = Poly7::new(&START, &GOAL, DURATION).unwrap();
    let s = VpmSettings {
        substeps: 20,
        ..no_friction()
    };
    let mut vpm = VirtualPrototype::new(&desc, &drives, &s).unwrap();
    let rec = vpm
        .simulate(&plan, &DriveMode::PrescribedMotor, DURATION + 0.2)
        .unwrap();
    let e = rigid_limit_error(&rec, &rdm, &plan, &vpm.regularisation());
    println!(
        "rigid limit (explicit, K x 100): {:.3?} %",
        e.iter().map(|x| 100.0 * x).collect::<Vec<_>>()
    );
    for (j, x) in e.iter().enumerate() {
        assert!(*x < 1e-3, "joint {}: {:.3} %", j + 1, 100.0 * x);
    }
}

/// Free swing under gravity, no drive, no damping: kinetic + potential energy (from the
/// rapier state, rates centred on the sample time) is conserved up to the integration
/// error. The arm is released from [0, 1.0, 2.6, 0] rad with the waist and flange turning
/// (0.5 and 1.0 rad/s) and swings through the workspace for 2 s (kinetic energy up to
/// 7.3 kJ). Measured: the energy decreases by 40 J (0.55 % of the peak kinetic energy) at
/// the default 0.5 ms step and by half of that (20 J) at 0.25 ms: rapier's semi-implicit
/// step (linearly implicit Coriolis and gyroscopic terms) is first-order dissipative,
/// which a model error (wrong inertia, gravity or coupling) would not be. Asserted: below
/// 1 % at the defaults, and first-order convergence (drift ratio 1.7 - 2.3).
#[test]
fn free_swing_conserves_energy() {
    let desc = common::palletizer();
    let drives = common::drives(&desc);
    let start = Ramp {
        start: vec![0.0, 1.0, 2.6, 0.0],
        rate: vec![0.5, 0.0, 0.0, 1.0],
    };
    let swing = |substeps: usize| {
        // the limits off: the free swing falls onto them, and a stop at a limit is an
        // inelastic impact (tests/joint_limits.rs)
        let s = VpmSettings {
            substeps,
            joint_limits: false,
            ..no_friction()
        };
        let mut vpm = VirtualPrototype::new(&desc, &drives, &s).unwrap();
        let rec = vpm.simulate(&start, &DriveMode::Passive, 2.0).unwrap();
        let e: Vec<f64> = rec
            .samples
            .iter()
            .map(|s| s.kinetic_energy + s.potential_energy)
            .collect();
        let ke_max = rec
            .samples
            .iter()
            .map(|s| s.kinetic_energy)
            .fold(0.0, f64::max);
        let drift = e.iter().map(|x| (x - e[0]).abs()).fold(0.0, f64::max);
        assert!(rec.summary.max_coupling_residual < 1e-4);
        (drift, ke_max)
    };
    let (drift, ke_max) = swing(VpmSettings::default().substeps);
    let (drift_half, _) = swing(2 * VpmSettings::default().substeps);
    println!(
        "free swing: energy drift {drift:.2} J ({:.3} % of {ke_max:.0} J), at half the step {drift_half:.2} J",
        100.0 * drift / ke_max
    );
    assert!(ke_max > 3000.0, "the arm should swing through: {ke_max}");
    assert!(drift < 1e-2 * ke_max, "{drift} J of {ke_max} J");
    let ratio = drift / drift_half;
    assert!((1.7..2.3).contains(&ratio), "{ratio}");
}

/// The mimic couplings keep the parallelograms closed along a door-shaped (trapezoidal
/// velocity) move in servo mode: every coupling residual stays below 1e-4 rad (measured:
/// 2.3e-6 rad at the defaults) and the loop-closure frames of the sidecar, placed by the
/// simulated joint values, stay within 1e-4 m (measured: 2.3e-6 m).
#[test]
fn couplings_keep_loops_closed() {
    let desc = common::palletizer();
    let drives = common::drives(&desc);
    let loops = common::loops(&desc);
    let rdm = Rdm::new(&desc).unwrap();
    let plan = Trapezoid::new(&START, &[1.2, 0.7, 2.9, 0.5], DURATION, 0.25).unwrap();
    let mut vpm = VirtualPrototype::new(&desc, &drives, &VpmSettings::default()).unwrap();
    let m = rdm.mass_matrix(&START);
    let mjj: Vec<f64> = (0..4).map(|j| m[(j, j)]).collect();
    let mode = DriveMode::Servo {
        gains: ServoGains::from_bandwidth(&drives, &mjj, 15.0, 0.7),
        commands: ServoCommands::from_plan(&plan, &drives, &rdm, 1e-3, DURATION + 0.2).unwrap(),
    };
    let rec = vpm.simulate(&plan, &mode, DURATION + 0.2).unwrap();
    println!(
        "max coupling residual {:.2e} rad ({})",
        rec.summary.max_coupling_residual, rec.coupling_names[rec.summary.worst_coupling]
    );
    assert!(rec.summary.max_coupling_residual < 1e-4);
    assert_eq!(rec.coupling_names.len(), 7);
    let mut worst = 0.0f64;
    for s in rec.samples.iter().step_by(10) {
        let poses = poses_from_joints(&desc, &s.joint_positions);
        for c in &loops.closure {
            let a = desc.link_index(&c.frame_a).unwrap();
            let b = desc.link_index(&c.frame_b).unwrap();
            worst = worst.max((poses[a].translation.vector - poses[b].translation.vector).norm());
        }
    }
    println!("max loop-closure error {worst:.2e} m");
    assert!(worst < 1e-4, "{worst}");
}

/// Servo mode (PD + rigid-model feedforward at 1 kHz) follows the plan, and its energy is
/// close to the ideal servo's. Also: the sampled sum of eq. (23) agrees with the exact
/// work of the internal steps, and the positive-part sum is at least the signed sum.
#[test]
fn servo_tracks_and_energy_agrees() {
    let desc = common::palletizer();
    let drives = common::drives(&desc);
    let rdm = Rdm::new(&desc).unwrap();
    let plan = Poly7::new(&START, &[1.2, 0.7, 2.9, 0.5], 1.0).unwrap();
    let mut vpm = VirtualPrototype::new(&desc, &drives, &no_friction()).unwrap();
    let m = rdm.mass_matrix(&START);
    let mjj: Vec<f64> = (0..4).map(|j| m[(j, j)]).collect();
    let servo = DriveMode::Servo {
        gains: ServoGains::from_bandwidth(&drives, &mjj, 15.0, 0.7),
        commands: ServoCommands::from_plan(&plan, &drives, &rdm, 1e-3, 1.2).unwrap(),
    };
    let a = vpm
        .simulate(&plan, &DriveMode::PrescribedMotor, 1.2)
        .unwrap();
    let b = vpm.simulate(&plan, &servo, 1.2).unwrap();
    for (x, y) in a.samples.iter().zip(&b.samples) {
        for j in 0..4 {
            // motor within 5e-3 rad of the ideal servo: 3e-5 rad at the link
            assert!(
                (x.theta_m[j] - y.theta_m[j]).abs() < 5e-3,
                "{j} at {}",
                x.time
            );
        }
    }
    let sa = &a.summary;
    let sb = &b.summary;
    println!(
        "E_a prescribed {:.1} J (positive {:.1}), servo {:.1} J (positive {:.1})",
        sa.energy_signed, sa.energy_positive, sb.energy_signed, sb.energy_positive
    );
    let scale = sa.energy_positive;
    assert!((sa.energy_signed - sb.energy_signed).abs() < 0.02 * scale);
    assert!((sa.energy_positive - sb.energy_positive).abs() < 0.02 * scale);
    for s in [sa, sb] {
        assert!(s.energy_positive >= s.energy_signed);
        let work: f64 = s.motor_work.iter().sum();
        assert!(
            (work - s.energy_signed).abs() < 0.01 * scale,
            "{work} vs {}",
            s.energy_signed
        );
    }
}

/// Motor friction (simulation only) adds exactly `c_v w + c_c sign(w)` to the prescribed
/// servo's motor torque, and does not change the links.
#[test]
fn friction_switch_adds_motor_friction() {
    let desc = common::palletizer();
    let drives = common::drives(&desc);
    let plan = Poly7::new(&START, &GOAL, 1.0).unwrap();
    let mut on = VirtualPrototype::new(&desc, &drives, &VpmSettings::default()).unwrap();
    let mut off = VirtualPrototype::new(&desc, &drives, &no_friction()).unwrap();
    let a = on
        .simulate(&plan, &DriveMode::PrescribedMotor, 1.1)
        .unwrap();
    let b = off
        .simulate(&plan, &DriveMode::PrescribedMotor, 1.1)
        .unwrap();
    for (x, y) in a.samples.iter().zip(&b.samples) {
        for j in 0..4 {
            let d = &drives[j];
            let w = x.dtheta_m[j];
            let tf = d.friction_viscous() * w
                + d.friction_coulomb()
                    * if w > 0.0 {
                        1.0
                    } else if w < 0.0 {
                        -1.0
                    } else {
                        0.0
                    };
            assert!((x.friction_torque[j] - tf).abs() < 1e-12);
            assert!(
                (x.motor_torque[j] - y.motor_torque[j] - tf).abs()
                    < 1e-9 * (1.0 + x.motor_torque[j].abs())
            );
            assert_eq!(x.theta_l[j], y.theta_l[j]);
            assert_eq!(y.friction_torque[j], 0.0);
        }
    }
    assert!(a.summary.energy_positive > b.summary.energy_positive);
}

#[test]
fn bad_input_is_an_error() {
    let desc = common::palletizer();
    let drives = common::drives(&desc);
    let bad = |s: VpmSettings| VirtualPrototype::new(&desc, &drives, &s).unwrap_err();
    for s in [
        VpmSettings {
            output_dt: 0.0,
            ..VpmSettings::default()
        },
        VpmSettings {
            output_dt: -1e-3,
            ..VpmSettings::default()
        },
        VpmSettings {
            output_dt: f64::NAN,
            ..VpmSettings::default()
        },
        VpmSettings {
            substeps: 0,
            ..VpmSettings::default()
        },
        VpmSettings {
            pgs_iterations: 0,
            ..VpmSettings::default()
        },
        VpmSettings {
            regularisation_armature: -1.0,
            ..VpmSettings::default()
        },
    ] {
        assert!(matches!(bad(s), VpmError::Settings { .. }));
    }
    // a bad drive cannot reach the prototype: the drive's constructor refuses it
    for k in [0.0, -1.0, f64::INFINITY] {
        let e = Drive::new(DriveSpec {
            stiffness: k,
            ..drives[1].spec().clone()
        })
        .unwrap_err();
        assert!(e.joint == "joint2" && e.key == "reducer_stiffness", "{e}");
    }
    let short = Drives::new(
        "short",
        drives.iter().take(3).cloned().collect(),
        drives.bus().clone(),
    );
    assert!(matches!(
        VirtualPrototype::new(&desc, &short, &VpmSettings::default()),
        Err(VpmError::DriveCount { .. })
    ));
    // a description whose massless links are not regularised has a singular mass matrix
    // (the shipped pivot has a mass: take it away)
    let massless = massless_pivot();
    let e = VirtualPrototype::new(
        &massless,
        &drives,
        &VpmSettings {
            regularisation_armature: 0.0,
            ..VpmSettings::default()
        },
    )
    .unwrap_err();
    assert!(matches!(e, VpmError::Singular { .. }), "{e}");

    let mut vpm = VirtualPrototype::new(&desc, &drives, &VpmSettings::default()).unwrap();
    let plan = Poly7::new(&START, &GOAL, 1.0).unwrap();
    for t in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            vpm.simulate(&plan, &DriveMode::PrescribedMotor, t),
            Err(VpmError::Duration(_))
        ));
    }
    assert!(matches!(
        vpm.simulate(&plan, &DriveMode::PrescribedMotor, 1e9),
        Err(VpmError::TooLong { .. })
    ));
    let three = Poly7::new(&[0.0; 3], &[1.0; 3], 1.0).unwrap();
    assert!(matches!(
        vpm.simulate(&three, &DriveMode::PrescribedMotor, 0.1),
        Err(VpmError::Length { .. })
    ));
    let nan = Ramp {
        start: vec![0.0, 1.2, f64::NAN, 0.0],
        rate: vec![0.0; 4],
    };
    assert!(matches!(
        vpm.simulate(&nan, &DriveMode::PrescribedMotor, 0.1),
        Err(VpmError::NotFinite { .. })
    ));
    assert!(vpm.set_configuration(&[0.0, f64::NAN, 3.0, 0.0]).is_err());
    // servo commands that end too early, or with a period that is not a multiple of the step
    let rdm = Rdm::new(&desc).unwrap();
    let gains = ServoGains {
        kp: vec![100.0; 4],
        kd: vec![1.0; 4],
        saturate: false,
    };
    let cmd = ServoCommands::from_plan(&plan, &drives, &rdm, 1e-3, 0.5).unwrap();
    let e = vpm
        .simulate(
            &plan,
            &DriveMode::Servo {
                gains: gains.clone(),
                commands: cmd.clone(),
            },
            1.0,
        )
        .unwrap_err();
    assert!(
        matches!(
            e,
            VpmError::Commands(CommandError::TooShort {
                found: 501,
                needed: 1001,
                ..
            })
        ),
        "{e}"
    );
    let odd = ServoCommands {
        period: 0.7e-3,
        ..cmd.clone()
    };
    let e = vpm
        .simulate(
            &plan,
            &DriveMode::Servo {
                gains: gains.clone(),
                commands: odd,
            },
            0.4,
        )
        .unwrap_err();
    assert!(
        matches!(e, VpmError::Commands(CommandError::NotMultiple { period, .. }) if period == 0.7e-3),
        "{e}"
    );
    assert!(matches!(
        ServoCommands::from_plan(&plan, &drives, &rdm, 0.0, 1.0),
        Err(VpmError::Commands(CommandError::Period { .. }))
    ));
    // a non-finite command or gain names the joint and the value
    let mut holed = cmd.clone();
    holed.torque_ff[3][2] = f64::NAN;
    let bad_gains = ServoGains {
        kd: vec![1.0, 1.0, 1.0, -2.0],
        ..gains.clone()
    };
    for (g, c) in [(gains.clone(), holed), (bad_gains, cmd.clone())] {
        let mode = DriveMode::Servo {
            gains: g,
            commands: c,
        };
        match vpm.simulate(&plan, &mode, 0.4).unwrap_err() {
            VpmError::Commands(CommandError::NotFinite {
                sample: 3,
                series: "torque_ff",
                joint,
                ..
            }) => assert_eq!(joint, "joint3"),
            VpmError::Commands(CommandError::Gain {
                gain: "kd",
                joint,
                value,
            }) => assert!(joint == "joint4" && value == -2.0),
            e => panic!("{e}"),
        }
    }
}

/// The shipped URDF with the pivot's estimated inertial removed (a massless frame, as
/// in the URDFs before the pivot got its mass).
fn massless_pivot() -> Description {
    let text = std::fs::read_to_string(common::repo("robots/palletizer.urdf")).unwrap();
    let at = text.find(r#"<link name="parallel_arm_pivot">"#).unwrap();
    let start = at + text[at..].find("<inertial>").unwrap();
    let end = start + text[start..].find("</inertial>").unwrap() + "</inertial>".len();
    assert!(
        text[at..end].matches("<link").count() == 1,
        "inertial of another link"
    );
    let urdf = format!("{}{}", &text[..start], &text[end..]);
    Description::from_urdf_str(&urdf, "massless_pivot.urdf").unwrap()
}

/// The pivot with mass (its pin and bearings, 0.01 kg·m² about its axis) still needs the
/// regularising armature and its compensation: along the poly7 move (flexible, default
/// settings, friction off) the largest coupling residual is 3.7e-6 rad with the +-3
/// kg·m² pair and 3.2e-4 rad without (armature 0; measured), and the rigid-limit error
/// of joint 2 (implicit, K x 1e4) 0.07 % against 3.7 %. Asserted: the pair keeps the
/// residual below 1e-5 rad and at least 10 times below the run without it. The
/// massless pivot of earlier URDFs, with the pair: 2.2e-6 rad.
#[test]
fn the_light_pivot_still_needs_its_armature() {
    let desc = common::palletizer();
    let drives = common::drives(&desc);
    let plan = Poly7::new(&START, &GOAL, DURATION).unwrap();
    let residual = |armature: f64| {
        let s = VpmSettings {
            regularisation_armature: armature,
            ..no_friction()
        };
        let mut vpm = VirtualPrototype::new(&desc, &drives, &s).unwrap();
        assert_eq!(
            vpm.regularisation().joints,
            vec!["parallel_arm_pivot_joint".to_string()]
        );
        let rec = vpm
            .simulate(&plan, &DriveMode::PrescribedMotor, DURATION + 0.2)
            .unwrap();
        rec.summary.max_coupling_residual
    };
    let (with, without) = (residual(3.0), residual(0.0));
    println!(
        "max coupling residual: {with:.2e} rad with the +-3 kg·m² pair, {without:.2e} without"
    );
    assert!(with < 1e-5, "{with:e}");
    assert!(without > 10.0 * with, "{with:e} {without:e}");
    let light = massless_pivot();
    let s = VpmSettings::default();
    let v = VirtualPrototype::new(&light, &drives, &s).unwrap();
    assert_eq!(
        v.regularisation().joints,
        vec!["parallel_arm_pivot_joint".to_string()]
    );
}

/// The massless pivot's coordinate enters the compensation squared (`-a c^2 / c_i^2`):
/// a pivot that mimics joint 3 with multiplier -100 instead of -1 asks for a negative
/// armature 1e4 times larger on `wrist_level`, far beyond the softening bound. The
/// prototype refuses it, naming the joint and the bound, unless the compensation is
/// switched off, when the regularisation says so and its effect is `a c^2` on `M33`.
#[test]
fn a_compensation_that_fails_is_an_error() {
    let text = std::fs::read_to_string(common::repo("robots/palletizer.urdf")).unwrap();
    let at = text
        .find(r#"<joint name="parallel_arm_pivot_joint""#)
        .unwrap();
    let mimic = r#"<mimic joint="joint3" multiplier="-1" offset="0"/>"#;
    let end = at + text[at..].find(mimic).unwrap();
    let steep = r#"<mimic joint="joint3" multiplier="-100" offset="0"/>"#;
    let urdf = format!("{}{steep}{}", &text[..end], &text[end + mimic.len()..]);
    let desc = Description::from_urdf_str(&urdf, "steep_pivot.urdf").unwrap();
    let drives = common::drives(&common::palletizer());
    let e = VirtualPrototype::new(&desc, &drives, &VpmSettings::default()).unwrap_err();
    match &e {
        VpmError::Compensation {
            joint,
            armature,
            theta,
            failure: CompensationFailure::Bound { bound, limit },
            ..
        } => {
            assert_eq!(joint, "wrist_level");
            assert_eq!(*armature, VpmSettings::default().regularisation_armature);
            assert_eq!(*theta, desc.mid_range());
            assert!(*bound > *limit && *limit == COMPENSATION_BOUND, "{e}");
        }
        other => panic!("expected a compensation error, got {other}"),
    }
    println!("{e}");
    let off = VpmSettings {
        compensate_regularisation: false,
        ..VpmSettings::default()
    };
    let vpm = VirtualPrototype::new(&desc, &drives, &off).unwrap();
    let reg = vpm.regularisation();
    assert_eq!(reg.status, CompensationStatus::Disabled);
    assert!(!reg.status.applied() && reg.compensation.is_empty());
    let a = off.regularisation_armature;
    assert!((reg.delta_mass_matrix[(2, 2)] - a * 1e4).abs() < 1e-9 * a * 1e4);
}

/// A run's summary carries the regularisation (for `summary.json`) and no warnings on
/// the shipped robot (the coupling preload applies).
#[test]
fn summary_states_the_regularisation() {
    let desc = common::palletizer();
    let drives = common::drives(&desc);
    let mut vpm = VirtualPrototype::new(&desc, &drives, &VpmSettings::default()).unwrap();
    let plan = Poly7::new(&START, &GOAL, 1.0).unwrap();
    for mode in [DriveMode::PrescribedMotor, DriveMode::Passive] {
        let rec = vpm.simulate(&plan, &mode, 0.05).unwrap();
        assert_eq!(rec.summary.regularisation, vpm.regularisation());
        assert!(rec.summary.regularisation.status.applied());
        assert!(
            rec.summary.warnings.is_empty(),
            "{:?}",
            rec.summary.warnings
        );
    }
}

/// An absurd step for the stiff reducers (explicit scheme, 20 ms steps with 100x stiffer
/// springs) blows up; the run stops with `Diverged`, naming the time and a joint.
#[test]
fn divergence_is_reported() {
    let desc = common::palletizer();
    let drives = stiffer(&common::drives(&desc), 100.0);
    let s = VpmSettings {
        output_dt: 20e-3,
        substeps: 1,
        ..VpmSettings::default()
    };
    let mut vpm = VirtualPrototype::new(&desc, &drives, &s).unwrap();
    let plan = Poly7::new(&START, &GOAL, DURATION).unwrap();
    match vpm.simulate(&plan, &DriveMode::PrescribedMotor, DURATION) {
        Err(VpmError::Diverged { time, joint, cause }) => {
            println!("diverged at {time} s, {joint}: {cause}");
            assert!(time > 0.0 && time <= DURATION);
            assert!(desc.joints.iter().any(|j| j.name == joint), "{joint}");
            // the cause carries the offending value
            match cause {
                Divergence::CouplingResidual { value, limit }
                | Divergence::Deflection { value, limit } => {
                    assert!(!(value.abs() <= limit), "{value} {limit}")
                }
                Divergence::StateNotFinite { value, .. }
                | Divergence::LinkRateNotFinite { value }
                | Divergence::DriveNotFinite { value, .. } => assert!(!value.is_finite()),
            }
        }
        other => panic!("expected divergence, got {other:?}"),
    }
}

#[test]
fn progress_callback_can_cancel() {
    let desc = common::palletizer();
    let drives = common::drives(&desc);
    let mut vpm = VirtualPrototype::new(&desc, &drives, &VpmSettings::default()).unwrap();
    let plan = Poly7::new(&START, &GOAL, 1.0).unwrap();
    let mut calls = 0;
    let mut cb = |t: f64, t_end: f64| {
        calls += 1;
        assert!(t <= t_end);
        t < 0.05
    };
    let e = vpm
        .simulate_with(&plan, &DriveMode::PrescribedMotor, 1.0, Some(&mut cb))
        .unwrap_err();
    assert!(
        matches!(e, VpmError::Cancelled { time } if (time - 0.05).abs() < 1e-9),
        "{e}"
    );
    assert_eq!(calls, 51);
    // and the prototype is reusable afterwards
    let rec = vpm
        .simulate(&plan, &DriveMode::PrescribedMotor, 0.1)
        .unwrap();
    assert_eq!(rec.samples.len(), 101);
    assert!((rec.samples[100].time - 0.1).abs() < 1e-12);
}

/// Trade-off of the numerical settings (run with `-- --ignored --nocapture`): internal
/// step, PGS iterations and regularisation armature against the max coupling residual,
/// the start-up transient (largest |T_l - G| while holding still for 0.2 s), the
/// rigid-limit error per joint (implicit, K x 1e4, poly7), the error of the flexible
/// reducer torques against a fine reference (explicit, 25 us, 50 PGS; door-shaped move)
/// and the real-time factor (of the flexible run).
#[test]
#[ignore]
fn tradeoff_table() {
    let desc = common::palletizer();
    let drives = common::drives(&desc);
    let stiff = stiffer(&drives, 1e4);
    let rdm = Rdm::new(&desc).unwrap();
    let poly = Poly7::new(&START, &GOAL, DURATION).unwrap();
    let trap = Trapezoid::new(&START, &[1.2, 0.7, 2.9, 0.5], DURATION, 0.25).unwrap();
    let hold = Poly7::new(&START, &START, 1.0).unwrap();
    let t_end = DURATION + 0.2;
    let reference = |sub: usize, pgs: usize| {
        let s = VpmSettings {
            substeps: sub,
            pgs_iterations: pgs,
            ..no_friction()
        };
        VirtualPrototype::new(&desc, &drives, &s)
            .unwrap()
            .simulate(&trap, &DriveMode::PrescribedMotor, t_end)
            .unwrap()
    };
    let r_ref = reference(40, 50);
    let r_fine = reference(80, 100);
    let flex_err = |a: &VpmRecord, b: &VpmRecord| -> Vec<f64> {
        (0..4)
            .map(|j| {
                let (mut e, mut p) = (0.0f64, 0.0f64);
                for (x, y) in a.samples.iter().zip(&b.samples) {
                    e = e.max((x.spring_torque[j] - y.spring_torque[j]).abs());
                    p = p.max(y.spring_torque[j].abs());
                }
                100.0 * e / p
            })
            .collect()
    };
    println!(
        "reference (25 us, 50 PGS) vs finer (12.5 us, 100 PGS): {:.3?} %",
        flex_err(&r_ref, &r_fine)
    );
    // What the regularisation would do uncompensated: T_l with and without the
    // compensation along the poly7 in the rigid limit, against a max |ddtheta3|.
    {
        let run = |comp: bool| {
            let s = VpmSettings {
                spring: SpringScheme::Implicit,
                compensate_regularisation: comp,
                ..no_friction()
            };
            VirtualPrototype::new(&desc, &stiff, &s)
                .unwrap()
                .simulate(&poly, &DriveMode::PrescribedMotor, t_end)
                .unwrap()
        };
        let (a, b) = (run(true), run(false));
        let d: Vec<f64> = (0..4)
            .map(|j| {
                a.samples
                    .iter()
                    .zip(&b.samples)
                    .map(|(x, y)| (x.spring_torque[j] - y.spring_torque[j]).abs())
                    .fold(0.0, f64::max)
            })
            .collect();
        let dd3 = (0..=1000)
            .map(|k| plan_acc(&poly, DURATION * k as f64 / 1000.0, 2).abs())
            .fold(0.0, f64::max);
        println!(
            "regularisation a = {} kg·m² uncompensated changes T_l by {:.3?} N·m (a max|ddtheta3| = {:.3} N·m)",
            VpmSettings::default().regularisation_armature,
            d,
            VpmSettings::default().regularisation_armature * dd3
        );
    }
    println!(
        "| scheme | h (ms) | PGS | armature (kg·m²) | max residual (rad) | start transient (N·m) | rigid-limit error j1 / j2 / j3 / j4 (%) | flexible error j1 / j2 / j3 / j4 (%) | real-time factor |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    use SpringScheme::{Explicit, Implicit};
    let rows: &[(SpringScheme, usize, usize, f64)] = &[
        (Explicit, 1, 1, 3.0),
        (Explicit, 1, 30, 3.0),
        (Explicit, 1, 50, 3.0),
        (Explicit, 2, 1, 3.0),
        (Explicit, 2, 10, 3.0),
        (Explicit, 2, 20, 1.0),
        (Explicit, 2, 20, 3.0),
        (Explicit, 2, 30, 0.01),
        (Explicit, 2, 30, 1.0),
        (Explicit, 2, 30, 3.0),
        (Explicit, 2, 30, 10.0),
        (Explicit, 2, 50, 3.0),
        (Explicit, 4, 30, 3.0),
        (Implicit, 1, 30, 3.0),
        (Implicit, 2, 30, 3.0),
        (Implicit, 4, 30, 3.0),
    ];
    let fmt = |v: Vec<f64>| {
        v.iter()
            .map(|x| format!("{x:.2}"))
            .collect::<Vec<_>>()
            .join(" / ")
    };
    for &(scheme, sub, pgs, arm) in rows {
        let s = VpmSettings {
            spring: scheme,
            substeps: sub,
            pgs_iterations: pgs,
            regularisation_armature: arm,
            ..no_friction()
        };
        // an armature whose compensation fails (10 kg·m² exceeds the softening bound) is
        // refused by the prototype: the row says so
        let mut v = match VirtualPrototype::new(&desc, &drives, &s) {
            Ok(v) => v,
            Err(e) => {
                println!(
                    "| {scheme:?} | {:.2} | {pgs} | {arm} | refused: {e} |",
                    s.internal_dt() * 1e3
                );
                continue;
            }
        };
        let flex = v.simulate(&trap, &DriveMode::PrescribedMotor, t_end);
        let transient = match v.simulate(&hold, &DriveMode::PrescribedMotor, 0.2) {
            Ok(r) => {
                let g = rdm.gravity(&r.samples[0].theta_l);
                let mut d = 0.0f64;
                for smp in &r.samples {
                    for j in 0..4 {
                        d = d.max((smp.spring_torque[j] - g[j]).abs());
                    }
                }
                format!("{d:.2}")
            }
            Err(_) => "-".into(),
        };
        let stiff_s = VpmSettings {
            spring: Implicit,
            ..s.clone()
        };
        let mut vs = VirtualPrototype::new(&desc, &stiff, &stiff_s).unwrap();
        let rig_txt = match vs.simulate(&poly, &DriveMode::PrescribedMotor, t_end) {
            Ok(r) => fmt(rigid_limit_error(&r, &rdm, &poly, &vs.regularisation())
                .iter()
                .map(|x| 100.0 * x)
                .collect()),
            Err(e) => format!("error: {e}"),
        };
        let (res, flex_txt, rt) = match &flex {
            Ok(r) => (
                format!("{:.1e}", r.summary.max_coupling_residual),
                fmt(flex_err(r, &r_ref)),
                format!("{:.1}", t_end / r.summary.wall_time),
            ),
            Err(e) => ("-".into(), format!("error: {e}"), "-".into()),
        };
        println!(
            "| {scheme:?} | {:.2} | {pgs} | {arm} | {res} | {transient} | {rig_txt} | {flex_txt} | {rt} |",
            1.0 / sub as f64
        );
    }
}

/// Servo mode with motor friction on, in both spring schemes: the loop still follows
/// the plan (the feedforward knows no friction: measured lag up to 0.02 rad at the motor,
/// 1.3e-4 rad at the link) and both schemes agree on the energy (measured: 0.4 % of the
/// positive energy apart).
#[test]
fn servo_with_friction_in_both_schemes() {
    let desc = common::palletizer();
    let drives = common::drives(&desc);
    let rdm = Rdm::new(&desc).unwrap();
    let plan = Poly7::new(&START, &[1.2, 0.7, 2.9, 0.5], 1.0).unwrap();
    let m = rdm.mass_matrix(&START);
    let mjj: Vec<f64> = (0..4).map(|j| m[(j, j)]).collect();
    let servo = DriveMode::Servo {
        gains: ServoGains::from_bandwidth(&drives, &mjj, 15.0, 0.7),
        commands: ServoCommands::from_plan(&plan, &drives, &rdm, 1e-3, 1.2).unwrap(),
    };
    let mut energy = Vec::new();
    for spring in [SpringScheme::Explicit, SpringScheme::Implicit] {
        let s = VpmSettings {
            spring,
            ..VpmSettings::default()
        };
        let mut vpm = VirtualPrototype::new(&desc, &drives, &s).unwrap();
        let r = vpm.simulate(&plan, &servo, 1.2).unwrap();
        for smp in &r.samples {
            let (q, _, _) = plan.at(smp.time);
            for j in 0..4 {
                let ratio = drives[j].ratio();
                assert!(
                    (smp.theta_m[j] - ratio * q[j]).abs() < 0.03,
                    "{spring:?} {j}"
                );
            }
        }
        assert!(r.summary.max_coupling_residual < 1e-4);
        energy.push((r.summary.energy_signed, r.summary.energy_positive));
    }
    println!(
        "servo with friction: E_a explicit {:?}, implicit {:?} J",
        energy[0], energy[1]
    );
    let scale = energy[0].1;
    assert!((energy[0].0 - energy[1].0).abs() < 0.01 * scale);
    assert!((energy[0].1 - energy[1].1).abs() < 0.01 * scale);
}
