//! What a run records: [`VpmSample`]s, the [`VpmSummary`] and the [`VpmRecord`], and the
//! accounting of a sample (started at its time, finished after the next step, which
//! gives its centred link rates).

use super::drive::{RunState, StepInputs};
use super::energy::DriveEnergy;
use super::error::{Divergence, VpmWarning};
use super::model::{DriveParams, Vector3};
use super::regularisation::Regularisation;
use super::{VirtualPrototype, VpmError};
use crate::drives::Regeneration;
use crate::dynamics::rnea::GRAVITY;
use nalgebra::{DVector, Matrix3};

/// One output sample. Vectors over active joints unless said otherwise.
#[derive(Debug, Clone, PartialEq)]
pub struct VpmSample {
    /// s
    pub time: f64,
    /// Link angles, active (paper) coordinates, rad.
    pub theta_l: Vec<f64>,
    /// Link rates, rad/s.
    pub dtheta_l: Vec<f64>,
    /// Motor angle, rad, motor shaft (`I` times a link angle). 0 in passive mode.
    pub theta_m: Vec<f64>,
    /// Motor rate, rad/s.
    pub dtheta_m: Vec<f64>,
    /// Motor acceleration, rad/s² (over the step that starts here).
    pub ddtheta_m: Vec<f64>,
    /// Reducer torque `T_l`, N·m, **link side** (applied to the link on the next step).
    pub spring_torque: Vec<f64>,
    /// Motor torque `T_m`, N·m, **motor side**.
    pub motor_torque: Vec<f64>,
    /// Motor friction torque `T_f`, N·m, **motor side** (opposes the rotor; 0 if off).
    pub friction_torque: Vec<f64>,
    /// Motor power `T_m dtheta_m`, W.
    pub motor_power: Vec<f64>,
    /// RMS phase current `T_m / k_t`, A (signed with the torque).
    pub current: Vec<f64>,
    /// Copper loss, W.
    pub copper_loss: Vec<f64>,
    /// Inverter loss, W.
    pub inverter_loss: Vec<f64>,
    /// Electrical power drawn from the DC bus, `motor_power + copper + inverter`, W.
    pub electrical_power: Vec<f64>,
    /// DC bus power, the axes' sum, W.
    pub bus_power: f64,
    /// Grid power under each regeneration policy ([`Regeneration::ALL`] order), W.
    pub grid_power: [f64; 2],
    /// `|q_f - multiplier q_leader - offset|` of every coupling, rad
    /// ([`VirtualPrototype::coupling_names`]).
    pub coupling_residual: Vec<f64>,
    /// Value of every joint of the description (0 for fixed joints), as simulated.
    pub joint_positions: Vec<f64>,
    /// Link kinetic energy (with the regularisation armature), J.
    pub kinetic_energy: f64,
    /// Gravitational potential energy of the links, `sum m g z_com`, J.
    pub potential_energy: f64,
    /// Reducer spring energy `sum K D^2 / 2`, J.
    pub spring_energy: f64,
    /// Rotor kinetic energy `sum J_m dtheta_m^2 / 2`, J.
    pub rotor_energy: f64,
}

/// Summary of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct VpmSummary {
    /// Largest coupling residual over all samples and couplings, rad.
    pub max_coupling_residual: f64,
    /// Index of that coupling in [`VirtualPrototype::coupling_names`].
    pub worst_coupling: usize,
    /// eq. (23), negative power counted, J (all joints).
    pub energy_signed: f64,
    /// eq. (23) with `max(P, 0)`, J (all joints).
    pub energy_positive: f64,
    /// Per joint, J.
    pub energy_signed_per_joint: Vec<f64>,
    /// Per joint, J.
    pub energy_positive_per_joint: Vec<f64>,
    /// Exact motor work `sum T_m dtheta_m h` over internal steps, per joint, J.
    pub motor_work: Vec<f64>,
    /// The drive train's energy and the energy balance ([`DriveEnergy`]); zero when
    /// passive except the stored energies.
    pub energy: DriveEnergy,
    /// Intervals where the servo's demanded torque exceeded the torque-speed curve and
    /// was clipped to it (peak: the largest demanded |T_m|, N·m; limit: the curve there).
    pub saturation: Vec<LimitEvent>,
    /// Intervals where the motor speed exceeded its limit (peak |dtheta_m|, rad/s),
    /// found at the samples.
    pub speed_exceeded: Vec<LimitEvent>,
    /// Hits of the enforced position limits ([`super::VpmSettings::joint_limits`]):
    /// intervals of samples whose link angle is beyond an active joint's URDF limit
    /// (rapier enforces a limit once the angle has crossed it, pushing it back), found
    /// at the samples from the joint's measured angle; `peak`: the largest excursion
    /// beyond the limit (rad), `limit`: that limit (rad).
    pub position_limit_hits: Vec<LimitEvent>,
    /// Peak `|T_m|`, N·m, motor side, per joint.
    pub peak_motor_torque: Vec<f64>,
    /// Peak `|T_l|`, N·m, link side, per joint.
    pub peak_spring_torque: Vec<f64>,
    /// Peak `|theta_m / I - theta_l|`, rad, per joint.
    pub peak_deflection: Vec<f64>,
    /// Internal steps taken.
    pub internal_steps: usize,
    /// Wall-clock time of the run, s.
    pub wall_time: f64,
    /// The prototype's regularisation: armature, compensation and whether it was applied
    /// ([`VirtualPrototype::regularisation`]).
    pub regularisation: Regularisation,
    /// What the run did differently from the model doc but could continue from (empty
    /// normally).
    pub warnings: Vec<VpmWarning>,
}

/// An interval during which a drive limit was exceeded.
#[derive(Debug, Clone, PartialEq)]
pub struct LimitEvent {
    /// Active joint index.
    pub joint: usize,
    /// s
    pub start: f64,
    /// s (0 for one sample or one tick)
    pub duration: f64,
    /// The largest demanded value over the interval.
    pub peak: f64,
    /// The limit at the peak.
    pub limit: f64,
}

/// Open intervals per joint: (start, last time, peak, limit).
pub(super) type OpenEvents = Vec<Option<(f64, f64, f64, f64)>>;

/// `exceeded` at time `t` with `value` against `limit` => the open interval of joint `j`
/// extended, or closed into `done`.
pub(super) fn track_event(
    open: &mut OpenEvents,
    done: &mut Vec<LimitEvent>,
    j: usize,
    t: f64,
    exceeded: bool,
    value: f64,
    limit: f64,
) {
    match (&mut open[j], exceeded) {
        (Some(e), true) => {
            e.1 = t;
            if value > e.2 {
                e.2 = value;
                e.3 = limit;
            }
        }
        (None, true) => open[j] = Some((t, t, value, limit)),
        (Some(_), false) => close_event(open, done, j),
        (None, false) => {}
    }
}

/// Close joint `j`'s open interval, if any.
pub(super) fn close_event(open: &mut OpenEvents, done: &mut Vec<LimitEvent>, j: usize) {
    if let Some((start, last, peak, limit)) = open[j].take() {
        done.push(LimitEvent {
            joint: j,
            start,
            duration: last - start,
            peak,
            limit,
        });
    }
}

/// The result of [`VirtualPrototype::simulate`].
#[derive(Debug, Clone, PartialEq)]
pub struct VpmRecord {
    /// Names of the active joints (order of every per-joint vector).
    pub active_names: Vec<String>,
    /// Names of the couplings (the follower joints).
    pub coupling_names: Vec<String>,
    /// Sample period, s.
    pub output_dt: f64,
    /// Samples at `k output_dt`, `k = 0..=N`.
    pub samples: Vec<VpmSample>,
    pub summary: VpmSummary,
}

impl VpmRecord {
    /// One per-joint series, e.g. `record.series(|s| &s.spring_torque, 1)`.
    pub fn series(&self, field: impl Fn(&VpmSample) -> &Vec<f64>, joint: usize) -> Vec<f64> {
        self.samples.iter().map(|s| field(s)[joint]).collect()
    }

    /// Sample times, s.
    pub fn times(&self) -> Vec<f64> {
        self.samples.iter().map(|s| s.time).collect()
    }
}

/// A sample waiting for the rates of the step after it.
pub(super) struct Pending {
    sample: VpmSample,
    v_before: DVector<f64>,
    /// Body Jacobian, mass and world inertia about the COM at the sample time.
    bodies: Vec<(nalgebra::Matrix6xX<f64>, f64, Matrix3<f64>)>,
}

impl VpmSummary {
    /// Nothing recorded yet, `n` joints, the prototype's regularisation.
    pub(super) fn new(n: usize, regularisation: Regularisation) -> Self {
        VpmSummary {
            max_coupling_residual: 0.0,
            worst_coupling: 0,
            energy_signed: 0.0,
            energy_positive: 0.0,
            energy_signed_per_joint: vec![0.0; n],
            energy_positive_per_joint: vec![0.0; n],
            motor_work: vec![0.0; n],
            energy: DriveEnergy::new(n),
            saturation: Vec::new(),
            speed_exceeded: Vec::new(),
            position_limit_hits: Vec::new(),
            peak_motor_torque: vec![0.0; n],
            peak_spring_torque: vec![0.0; n],
            peak_deflection: vec![0.0; n],
            internal_steps: 0,
            wall_time: 0.0,
            regularisation,
            warnings: Vec::new(),
        }
    }

    pub(super) fn absorb(
        &mut self,
        s: &VpmSample,
        first: bool,
        dt: f64,
        passive: bool,
        drives: &[DriveParams],
        speed_open: &mut OpenEvents,
    ) {
        for (c, r) in s.coupling_residual.iter().enumerate() {
            if *r > self.max_coupling_residual {
                self.max_coupling_residual = *r;
                self.worst_coupling = c;
            }
        }
        for j in 0..s.theta_l.len() {
            self.peak_motor_torque[j] = self.peak_motor_torque[j].max(s.motor_torque[j].abs());
            self.peak_spring_torque[j] = self.peak_spring_torque[j].max(s.spring_torque[j].abs());
            if !passive {
                let d = s.theta_m[j] / drives[j].ratio - s.theta_l[j];
                self.peak_deflection[j] = self.peak_deflection[j].max(d.abs());
                let (w, limit) = (s.dtheta_m[j].abs(), drives[j].speed_limit);
                track_event(
                    speed_open,
                    &mut self.speed_exceeded,
                    j,
                    s.time,
                    w > limit,
                    w,
                    limit,
                );
            }
            if !first {
                let p = s.motor_power[j];
                self.energy_signed_per_joint[j] += p * dt;
                self.energy_positive_per_joint[j] += p.max(0.0) * dt;
            }
        }
    }

    /// Per-joint energies => the totals of eq. (23).
    pub(super) fn total_energies(&mut self) {
        self.energy_signed = self.energy_signed_per_joint.iter().sum();
        self.energy_positive = self.energy_positive_per_joint.iter().sum();
    }
}

impl VirtualPrototype {
    /// Start the sample at `t` (the rates need the next step; see [`Self::finish_sample`]).
    pub(super) fn begin_sample(
        &self,
        t: f64,
        inputs: &StepInputs,
        rs: &RunState,
        residual: &[f64],
        passive: bool,
        prescribed: bool,
    ) -> Pending {
        let n = self.model.active_names.len();
        let mb = self.multibody();
        let mut joint_positions = vec![0.0; self.model.n_joints];
        for (i, d) in self.model.dofs.iter().enumerate() {
            joint_positions[d.joint] = self.world.q[i];
        }
        // Motor rate at t: exact when prescribed, else the mean of the rotor rates of the
        // steps before and after t (the semi-implicit Euler rates belong to mid-steps).
        let dtheta_m: Vec<f64> = (0..n)
            .map(|j| {
                if prescribed || passive {
                    rs.dtheta_m[j]
                } else {
                    0.5 * (rs.dtheta_m[j] + inputs.dtheta_m_next[j])
                }
            })
            .collect();
        let mut spring_energy = 0.0;
        let mut rotor_energy = 0.0;
        if !passive {
            for j in 0..n {
                let dp = &self.model.drives[j];
                let d = rs.theta_m[j] / dp.ratio - inputs.theta_l[j];
                spring_energy += 0.5 * dp.k * d * d;
                rotor_energy += 0.5 * dp.jm * dtheta_m[j] * dtheta_m[j];
            }
        }
        let power: Vec<_> = (0..n)
            .map(|j| self.model.drive_train[j].axis_power(inputs.t_m[j], dtheta_m[j]))
            .collect();
        let bus_power: f64 = power.iter().map(|p| p.electrical).sum();
        let bus = self.model.drive_train.bus();
        let grid_power = Regeneration::ALL.map(|policy| bus.flow(bus_power, policy).grid);
        let mut potential_energy = 0.0;
        let mut bodies = Vec::with_capacity(self.model.body_info.len());
        for bi in self.model.body_info.iter().skip(1) {
            if bi.mass <= 0.0 {
                continue;
            }
            let (r, c) = self.model.body_world(mb, bi);
            potential_energy += bi.mass * GRAVITY * c.z;
            let jac = mb.body_jacobian(bi.link_id.expect("dynamic")).clone_owned();
            bodies.push((jac, bi.mass, r * bi.inertia * r.transpose()));
        }
        let sample = VpmSample {
            time: t,
            theta_l: inputs.theta_l.clone(),
            dtheta_l: vec![0.0; n],
            theta_m: if passive {
                vec![0.0; n]
            } else {
                rs.theta_m.clone()
            },
            dtheta_m: if passive {
                vec![0.0; n]
            } else {
                dtheta_m.clone()
            },
            ddtheta_m: inputs.ddtheta_m.clone(),
            spring_torque: inputs.t_l.clone(),
            motor_torque: inputs.t_m.clone(),
            friction_torque: inputs.t_f.clone(),
            motor_power: power.iter().map(|p| p.mechanical).collect(),
            current: power.iter().map(|p| p.current).collect(),
            copper_loss: power.iter().map(|p| p.copper).collect(),
            inverter_loss: power.iter().map(|p| p.inverter).collect(),
            electrical_power: power.iter().map(|p| p.electrical).collect(),
            bus_power,
            grid_power,
            coupling_residual: residual.to_vec(),
            joint_positions,
            kinetic_energy: 0.0,
            potential_energy,
            spring_energy,
            rotor_energy,
        };
        Pending {
            sample,
            v_before: mb.generalized_velocity().clone_owned(),
            bodies,
        }
    }

    /// Complete a sample once the step after it is done: link rates and kinetic energy
    /// from the mean of the generalized velocities before and after the sample time.
    pub(super) fn finish_sample(&self, p: Pending) -> Result<VpmSample, VpmError> {
        let mb = self.multibody();
        let mut v = p.v_before;
        v += mb.generalized_velocity();
        v *= 0.5;
        let mut s = p.sample;
        for d in &self.model.dofs {
            let value = v[d.assembly];
            if !value.is_finite() {
                return Err(VpmError::Diverged {
                    time: s.time,
                    joint: self.model.joint_name(d.joint),
                    cause: Divergence::LinkRateNotFinite { value },
                });
            }
        }
        for j in 0..s.dtheta_l.len() {
            s.dtheta_l[j] = v[self.model.dofs[self.model.active_dof[j]].assembly];
        }
        let mut ke = 0.0;
        for (jac, m, iw) in &p.bodies {
            let tw = jac * &v;
            let lin = Vector3::new(tw[0], tw[1], tw[2]);
            let ang = Vector3::new(tw[3], tw[4], tw[5]);
            ke += 0.5 * (m * lin.dot(&lin) + ang.dot(&(iw * ang)));
        }
        for (i, d) in self.model.dofs.iter().enumerate() {
            ke += 0.5 * self.model.armature[i] * v[d.assembly] * v[d.assembly];
        }
        s.kinetic_energy = ke;
        Ok(s)
    }
}
