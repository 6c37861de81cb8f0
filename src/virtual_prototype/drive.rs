//! The drives of eq. (7)-(8): the reducer spring-damper torque, the rotor and its
//! friction (one step of each), and how the reducer torque reaches rapier
//! ([`SpringScheme`](super::SpringScheme)).

use super::world::World;
use super::{DriveMode, VirtualPrototype};
use rapier3d_f64::glamx::DVec3;

/// Per-run drive state.
pub(super) struct RunState {
    /// Motor angle and rate, rad, rad/s.
    pub(super) theta_m: Vec<f64>,
    pub(super) dtheta_m: Vec<f64>,
    /// Held servo torque, N·m.
    pub(super) t_hold: Vec<f64>,
}

impl RunState {
    /// At rest at motor angle 0.
    pub(super) fn new(n: usize) -> Self {
        RunState {
            theta_m: vec![0.0; n],
            dtheta_m: vec![0.0; n],
            t_hold: vec![0.0; n],
        }
    }
}

/// What acts over one internal step, computed at its start.
pub(super) struct StepInputs {
    pub(super) theta_l: Vec<f64>,
    pub(super) dtheta_l: Vec<f64>,
    pub(super) t_l: Vec<f64>,
    pub(super) t_m: Vec<f64>,
    pub(super) t_f: Vec<f64>,
    pub(super) ddtheta_m: Vec<f64>,
    /// Motor state at the end of the step.
    pub(super) theta_m_next: Vec<f64>,
    pub(super) dtheta_m_next: Vec<f64>,
}

impl StepInputs {
    pub(super) fn new(n: usize) -> Self {
        StepInputs {
            theta_l: vec![0.0; n],
            dtheta_l: vec![0.0; n],
            t_l: vec![0.0; n],
            t_m: vec![0.0; n],
            t_f: vec![0.0; n],
            ddtheta_m: vec![0.0; n],
            theta_m_next: vec![0.0; n],
            dtheta_m_next: vec![0.0; n],
        }
    }
}

impl VirtualPrototype {
    /// Spring scheme => rapier's joint springs off, joint damping `B` on the active DoFs
    /// when implicit (else 0).
    pub(super) fn configure_scheme(&mut self, implicit: bool) {
        let ad: Vec<(usize, usize, f64)> = self
            .model
            .active_dof
            .iter()
            .enumerate()
            .map(|(j, &d)| {
                (
                    self.model.dofs[d].link_id,
                    self.model.dofs[d].assembly,
                    self.model.drives[j].b,
                )
            })
            .collect();
        let mb = self.multibody_mut();
        mb.damping_mut().fill(0.0);
        for &(lid, asm, b) in &ad {
            let link = mb.link_mut(lid).expect("link exists");
            link.joint.set_spring(3, 0.0, 0.0);
            if implicit {
                mb.damping_mut()[asm] = b;
            }
        }
    }

    /// Everything that acts over the step starting now (state in `self.world.q`, `self.world.v`, `rs`;
    /// `rates` are the motor and link rates the reducer damper compares).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn step_inputs(
        &self,
        mode: &DriveMode,
        rs: &RunState,
        rates: &(Vec<f64>, Vec<f64>),
        ddplan: &[f64],
        h: f64,
        friction: bool,
        passive: bool,
        out: &mut StepInputs,
    ) {
        let n = self.model.active_names.len();
        out.theta_m_next.copy_from_slice(&rs.theta_m);
        out.dtheta_m_next.copy_from_slice(&rs.dtheta_m);
        for j in 0..n {
            let d = self.model.active_dof[j];
            out.theta_l[j] = self.world.q[d];
            out.dtheta_l[j] = self.world.v[d];
        }
        if passive {
            return;
        }
        for j in 0..n {
            let dp = &self.model.drives[j];
            let r = dp.ratio;
            let tl =
                dp.k * (rs.theta_m[j] / r - out.theta_l[j]) + dp.b * (rates.0[j] / r - rates.1[j]);
            out.t_l[j] = tl;
            let (fv, fc) = if friction { (dp.fv, dp.fc) } else { (0.0, 0.0) };
            match mode {
                DriveMode::PrescribedMotor | DriveMode::Passive => {
                    let w = rs.dtheta_m[j];
                    let tf = fv * w + fc * sign0(w);
                    out.t_f[j] = tf;
                    out.ddtheta_m[j] = r * ddplan[j];
                    out.t_m[j] = dp.jm * out.ddtheta_m[j] + tl / r + tf;
                }
                DriveMode::Servo { .. } => {
                    let tm = rs.t_hold[j];
                    // J (w+ - w) / h = tm - tl / r - fv w+ - fc s,  s in sign(w+)
                    let a = dp.jm / h + fv;
                    let b = dp.jm * rs.dtheta_m[j] / h + tm - tl / r;
                    let (w1, tf) = if b.abs() <= fc {
                        (0.0, b)
                    } else {
                        let s = b.signum();
                        let w1 = (b - fc * s) / a;
                        (w1, fv * w1 + fc * s)
                    };
                    out.t_m[j] = tm;
                    out.t_f[j] = tf;
                    out.ddtheta_m[j] = (w1 - rs.dtheta_m[j]) / h;
                    out.dtheta_m_next[j] = w1;
                    out.theta_m_next[j] = rs.theta_m[j] + h * w1;
                }
            }
        }
    }

    /// Step inputs, motor state => the reducer torque on rapier for the next step: a
    /// world torque pair `+-T_l a` on child and parent (explicit), or rapier's joint
    /// spring at rest angle `theta_m / I` plus `+B dtheta_m / I` (implicit).
    pub(super) fn apply_drive_torques(
        &mut self,
        inputs: &StepInputs,
        rs: &RunState,
        implicit: bool,
    ) {
        let World {
            bodies,
            multibody_joints,
            mb,
            ..
        } = &mut self.world;
        let model = &self.model;
        for bi in model.body_info.iter() {
            bodies[bi.handle].reset_torques(false);
        }
        let mb = multibody_joints
            .get_multibody_mut(*mb)
            .expect("multibody exists");
        for (j, dp) in model.drives.iter().enumerate() {
            let d = &model.dofs[model.active_dof[j]];
            let tau = if implicit {
                // the implicit spring and damping act inside rapier; add +B dtheta_m / I
                dp.b * rs.dtheta_m[j] / dp.ratio
            } else {
                inputs.t_l[j]
            };
            let link = mb.link(d.link_id).expect("link exists");
            let parent_link = mb
                .link(link.parent_id().expect("not the root"))
                .expect("parent");
            // world joint axis: the joint frame's X axis (rapier's free DoF is AngX)
            let a = parent_link.local_to_world().rotation
                * (link.joint().data.local_frame1.rotation * DVec3::X);
            bodies[d.body].add_torque(a * tau, false);
            bodies[d.parent].add_torque(-a * tau, false);
            if implicit {
                mb.link_mut(d.link_id)
                    .expect("link exists")
                    .joint
                    .set_spring(3, dp.k, rs.theta_m[j] / dp.ratio);
            }
        }
    }
}

fn sign0(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}
