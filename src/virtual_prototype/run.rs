//! [`VirtualPrototype::simulate`]: one run as a short driver of named stages, in the
//! manner of MuJoCo's `mj_step` (check, configure, start; then per internal step: read,
//! record, command, damper rates, drive inputs, divergence check, advance, rapier step).

use super::drive::{RunState, StepInputs};
use super::energy::Stored;
use super::equilibrium::MOVING_START_SPEED;
use super::error::{Divergence, VpmWarning};
use super::record::{
    OpenEvents, Pending, VpmRecord, VpmSample, VpmSummary, close_event, track_event,
};
use super::{DriveMode, MAX_SAMPLES, SpringScheme, VirtualPrototype, VpmError, servo};
use crate::trajectory::Trajectory;
use std::time::Instant;

/// A run's parameters, checked.
struct RunSpec<'a> {
    plan: &'a dyn Trajectory,
    mode: &'a DriveMode,
    /// Output period, internal steps per output period, internal step (s).
    out_dt: f64,
    sub: usize,
    h: f64,
    /// Output periods and internal steps of the run.
    n_out: usize,
    n_steps: usize,
    /// Internal steps per servo command period (1 unless servo).
    steps_per_tick: usize,
    passive: bool,
    implicit: bool,
    prescribed: bool,
    friction: bool,
}

/// The working buffers of the step loop.
struct Buffers {
    /// Coupling residuals at the current step.
    residual: Vec<f64>,
    /// Plan at `t`.
    pq: Vec<f64>,
    pdq: Vec<f64>,
    pddq: Vec<f64>,
    /// Plan at `t + h`.
    hq: Vec<f64>,
    hdq: Vec<f64>,
    hddq: Vec<f64>,
    /// rapier rates (all DoFs) and rotor rates of the previous step.
    v_prev: Vec<f64>,
    w_prev: Vec<f64>,
    /// Motor and link rates the reducer damper compares.
    rates: (Vec<f64>, Vec<f64>),
    /// Motor angle at the start of the step.
    before: Vec<f64>,
    /// Link angles at the start of the previous step (the damping's displacement).
    theta_l_prev: Vec<f64>,
    /// Motor displacement of the step.
    dm: Vec<f64>,
    inputs: StepInputs,
}

/// The record so far.
struct Recorder {
    samples: Vec<VpmSample>,
    summary: VpmSummary,
    /// The last sample started, waiting for the step after it.
    pending: Option<Pending>,
    /// Open saturation and speed-limit intervals per joint.
    saturation_open: OpenEvents,
    speed_open: OpenEvents,
    /// Open position-limit hits per joint.
    limit_open: OpenEvents,
}

impl VirtualPrototype {
    /// Simulate `plan` under `mode` for `t_end` seconds (see the module doc). The record
    /// has samples at `k output_dt`, `k = 0..=N` with `N = ceil(t_end / output_dt)`.
    /// Each run starts afresh (equilibrium, or `plan(0)` when passive); the prototype can
    /// be reused for any number of runs.
    pub fn simulate(
        &mut self,
        plan: &dyn Trajectory,
        mode: &DriveMode,
        t_end: f64,
    ) -> Result<VpmRecord, VpmError> {
        self.simulate_with(plan, mode, t_end, None)
    }

    /// As [`Self::simulate`], calling `progress(t, t_end)` after every output sample; the
    /// run stops with [`VpmError::Cancelled`] when it returns `false`.
    pub fn simulate_with(
        &mut self,
        plan: &dyn Trajectory,
        mode: &DriveMode,
        t_end: f64,
        mut progress: Option<&mut dyn FnMut(f64, f64) -> bool>,
    ) -> Result<VpmRecord, VpmError> {
        let wall = Instant::now();
        let run = self.run_spec(plan, mode, t_end)?;
        self.world.params.dt = run.h;
        self.configure_scheme(run.implicit);
        let (mut rs, warning) = self.start(&run)?;
        self.check_start_regular()?;
        let mut rec = self.recorder(&run);
        rec.summary.warnings.extend(warning);
        let mut buf = self.buffers(&rs);
        // One extra step after the last sample gives the centred rates of that sample.
        for step in 0..=run.n_steps {
            let t = step as f64 * run.h;
            self.read_state();
            if let Some(ts) = self.finish_pending(&run, &mut rec)?
                && let Some(cb) = progress.as_mut()
                && !cb(ts, t_end)
            {
                return Err(VpmError::Cancelled { time: ts });
            }
            self.command(&run, step, t, &mut rs, &mut buf, &mut rec);
            self.damper_rates(&run, &rs, &mut buf);
            let (rates, pddq, inputs) = (&buf.rates, &buf.pddq, &mut buf.inputs);
            let (h, friction, passive) = (run.h, run.friction, run.passive);
            self.step_inputs(mode, &rs, rates, pddq, h, friction, passive, inputs);
            self.account_damping(&run, step, &rs, &mut buf, &mut rec.summary);
            self.check(t, &buf.inputs, &rs, run.passive, &mut buf.residual)?;
            if step % run.sub == 0 {
                let (i, r) = (&buf.inputs, &buf.residual);
                rec.pending = Some(self.begin_sample(t, i, &rs, r, run.passive, run.prescribed));
            }
            if !run.passive {
                self.advance_drive(&run, step, t, &mut rs, &mut buf, &mut rec.summary);
            }
            self.rapier_step();
            if step < run.n_steps {
                rec.summary.internal_steps += 1;
            }
        }
        self.read_state();
        self.finish_pending(&run, &mut rec)?;
        Ok(self.finish_record(rec, wall))
    }

    // plan, mode, t_end, settings => the checked run parameters
    fn run_spec<'a>(
        &self,
        plan: &'a dyn Trajectory,
        mode: &'a DriveMode,
        t_end: f64,
    ) -> Result<RunSpec<'a>, VpmError> {
        let n = self.model.active_names.len();
        if !(t_end.is_finite() && t_end > 0.0) {
            return Err(VpmError::Duration(t_end));
        }
        if plan.n() != n {
            return Err(VpmError::Length {
                what: "the plan",
                expected: n,
                found: plan.n(),
            });
        }
        let out_dt = self.settings.output_dt;
        let sub = self.settings.substeps;
        let h = self.settings.internal_dt();
        let n_out_f = ((t_end / out_dt) - 1e-9).ceil().max(1.0);
        if n_out_f > MAX_SAMPLES as f64 {
            return Err(VpmError::TooLong {
                samples: n_out_f,
                limit: MAX_SAMPLES,
            });
        }
        let n_out = n_out_f as usize;
        let n_steps = n_out * sub;
        let passive = matches!(mode, DriveMode::Passive);
        let implicit = self.settings.spring == SpringScheme::Implicit && !passive;
        let mut steps_per_tick = 1usize;
        if let DriveMode::Servo { gains, commands } = mode {
            let names = &self.model.active_names;
            gains.check(names)?;
            steps_per_tick = commands.steps_per_tick(names, h, n_steps, t_end)?;
        }
        Ok(RunSpec {
            plan,
            mode,
            out_dt,
            sub,
            h,
            n_out,
            n_steps,
            steps_per_tick,
            passive,
            implicit,
            prescribed: matches!(mode, DriveMode::PrescribedMotor),
            friction: self.settings.friction,
        })
    }

    // plan(0), mode => the start written to rapier (passive: plan(0) and its rates;
    // driven: the static equilibrium at rest), the motor state, a dropped preload
    fn start(&mut self, run: &RunSpec) -> Result<(RunState, Option<VpmWarning>), VpmError> {
        let n = self.model.active_names.len();
        let (mut p0, mut dp0, mut ddp0) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        run.plan.eval(0.0, &mut p0, &mut dp0, &mut ddp0);
        if p0.iter().chain(&dp0).any(|x| !x.is_finite()) {
            return Err(VpmError::NotFinite {
                what: "the plan at t = 0".into(),
            });
        }
        let mut rs = RunState::new(n);
        let moving = dp0.iter().any(|v| v.abs() > MOVING_START_SPEED);
        if moving && !run.passive {
            self.start_in_motion(run.mode, run.plan, &mut rs)?;
            return Ok((rs, None));
        }
        let warning = match run.mode {
            DriveMode::Passive => {
                self.write_state(&p0, &dp0);
                None
            }
            DriveMode::PrescribedMotor => {
                let th = self.equilibrium(&p0)?;
                for j in 0..n {
                    rs.theta_m[j] = self.model.drives[j].ratio * p0[j];
                }
                self.start_at_rest(&th, &rs.theta_m, run.implicit)
            }
            DriveMode::Servo { gains, commands } => {
                let (th, tm) = self.servo_equilibrium(gains, commands)?;
                rs.theta_m = tm;
                self.start_at_rest(&th, &rs.theta_m, run.implicit)
            }
        };
        Ok((rs, warning))
    }

    // run => an empty record
    fn recorder(&self, run: &RunSpec) -> Recorder {
        let n = self.model.active_names.len();
        Recorder {
            samples: Vec::with_capacity(run.n_out + 1),
            summary: VpmSummary::new(n, self.regularisation()),
            pending: None,
            saturation_open: vec![None; n],
            speed_open: vec![None; n],
            limit_open: vec![None; n],
        }
    }

    // start state => the loop's buffers, with the start rates as the previous ones
    fn buffers(&mut self, rs: &RunState) -> Buffers {
        let n = self.model.active_names.len();
        let nc = self.model.couplings.len();
        let zero = || vec![0.0; n];
        self.read_state();
        Buffers {
            residual: vec![0.0; nc],
            pq: zero(),
            pdq: zero(),
            pddq: zero(),
            hq: zero(),
            hdq: zero(),
            hddq: zero(),
            v_prev: self.world.v.clone(),
            w_prev: rs.dtheta_m.clone(),
            rates: (zero(), zero()),
            before: zero(),
            theta_l_prev: zero(),
            dm: zero(),
            inputs: StepInputs::new(n),
        }
    }

    // pending sample, state after the step that followed it => the sample recorded and
    // summarised; its time
    fn finish_pending(&self, run: &RunSpec, rec: &mut Recorder) -> Result<Option<f64>, VpmError> {
        let Some(p) = rec.pending.take() else {
            return Ok(None);
        };
        let s = self.finish_sample(p)?;
        let first = rec.samples.is_empty();
        let open = &mut rec.speed_open;
        let drives = &self.model.drives;
        rec.summary
            .absorb(&s, first, run.out_dt, run.passive, drives, open);
        self.track_limit_hits(&s, rec);
        let ts = s.time;
        rec.samples.push(s);
        Ok(Some(ts))
    }

    // plan at t, servo commands => the held servo torque (at a tick, saturation
    // intervals tracked) or the prescribed motor state at t
    fn command(
        &self,
        run: &RunSpec,
        step: usize,
        t: f64,
        rs: &mut RunState,
        buf: &mut Buffers,
        rec: &mut Recorder,
    ) {
        run.plan.eval(t, &mut buf.pq, &mut buf.pdq, &mut buf.pddq);
        // Servo tick (zero-order hold).
        if let DriveMode::Servo { gains, commands } = run.mode
            && step % run.steps_per_tick == 0
        {
            let k = (step / run.steps_per_tick).min(commands.torque_ff.len() - 1);
            let events = (&mut rec.saturation_open, &mut rec.summary.saturation);
            servo::tick(gains, commands, k, &self.model.drive_train, rs, t, events);
        }
        if run.prescribed {
            for j in 0..self.model.active_names.len() {
                let r = self.model.drives[j].ratio;
                rs.theta_m[j] = r * buf.pq[j];
                rs.dtheta_m[j] = r * buf.pdq[j];
            }
        }
    }

    // motor and rapier rates now and one step ago => the rates the reducer damper
    // compares at t; the current rates kept as the previous ones
    fn damper_rates(&self, run: &RunSpec, rs: &RunState, buf: &mut Buffers) {
        // The semi-implicit Euler rates (rapier's and the rotor's) belong to the middle of
        // the previous step: the explicit scheme extrapolates them to t,
        // `1.5 v_k - 0.5 v_(k-1)` (second order).
        let v = &self.world.v;
        buf.rates.0.copy_from_slice(&rs.dtheta_m);
        for j in 0..self.model.active_names.len() {
            let d = self.model.active_dof[j];
            buf.rates.1[j] = v[d];
            if !run.implicit {
                buf.rates.1[j] = 1.5 * v[d] - 0.5 * buf.v_prev[d];
                if !run.prescribed {
                    buf.rates.0[j] = 1.5 * rs.dtheta_m[j] - 0.5 * buf.w_prev[j];
                }
            }
        }
        buf.v_prev.copy_from_slice(v);
        buf.w_prev.copy_from_slice(&rs.dtheta_m);
    }

    // step inputs (plan at t + h when prescribed) => the motor state at t + h, the motor
    // work of the step, the reducer torque applied to rapier for the step
    fn advance_drive(
        &mut self,
        run: &RunSpec,
        step: usize,
        t: f64,
        rs: &mut RunState,
        buf: &mut Buffers,
        summary: &mut VpmSummary,
    ) {
        let n = self.model.active_names.len();
        buf.before.copy_from_slice(&rs.theta_m);
        if run.prescribed {
            run.plan
                .eval(t + run.h, &mut buf.hq, &mut buf.hdq, &mut buf.hddq);
            for j in 0..n {
                let r = self.model.drives[j].ratio;
                rs.theta_m[j] = r * buf.hq[j];
                rs.dtheta_m[j] = r * buf.hdq[j];
            }
        } else {
            rs.theta_m.copy_from_slice(&buf.inputs.theta_m_next);
            rs.dtheta_m.copy_from_slice(&buf.inputs.dtheta_m_next);
        }
        if step < run.n_steps {
            for j in 0..n {
                buf.dm[j] = rs.theta_m[j] - buf.before[j];
                summary.motor_work[j] += buf.inputs.t_m[j] * buf.dm[j];
            }
            let (t_m, t_f) = (&buf.inputs.t_m, &buf.inputs.t_f);
            let train = &self.model.drive_train;
            summary.energy.add_step(train, run.h, t_m, t_f, &buf.dm);
        }
        self.apply_drive_torques(&buf.inputs, rs, run.implicit);
    }

    // step inputs at the start of `step` (link angles), motor angles at the start of
    // this and the previous step => the reducer damping of the previous step added
    fn account_damping(
        &self,
        run: &RunSpec,
        step: usize,
        rs: &RunState,
        buf: &mut Buffers,
        s: &mut VpmSummary,
    ) {
        if run.passive {
            return;
        }
        for j in 0..self.model.active_names.len() {
            let theta_l = buf.inputs.theta_l[j];
            if step >= 1 && step <= run.n_steps {
                let dp = &self.model.drives[j];
                // motor angle now: the start of this step (before advance_drive runs)
                let dm = rs.theta_m[j] - buf.before[j];
                let rel = dm / dp.ratio - (theta_l - buf.theta_l_prev[j]);
                s.energy.add_damping(j, dp.b, rel, run.h);
            }
            buf.theta_l_prev[j] = theta_l;
        }
    }

    // a sample => the enforced position limits' hits extended or closed (a hit: the
    // link angle beyond the limit, where rapier's limit constraint acts)
    fn track_limit_hits(&self, s: &VpmSample, rec: &mut Recorder) {
        for (j, lim) in self.model.position_limits.iter().enumerate() {
            let Some([lo, hi]) = *lim else { continue };
            let th = s.theta_l[j];
            let (beyond, limit) = if th - hi >= lo - th {
                (th - hi, hi)
            } else {
                (lo - th, lo)
            };
            let open = &mut rec.limit_open;
            let done = &mut rec.summary.position_limit_hits;
            track_event(open, done, j, s.time, beyond > 0.0, beyond, limit);
        }
    }

    // samples and summary => the record (energy totals, balance, open limit intervals
    // closed, wall time)
    fn finish_record(&self, mut rec: Recorder, wall: Instant) -> VpmRecord {
        rec.summary.total_energies();
        for j in 0..self.model.active_names.len() {
            close_event(&mut rec.saturation_open, &mut rec.summary.saturation, j);
            close_event(&mut rec.speed_open, &mut rec.summary.speed_exceeded, j);
            close_event(&mut rec.limit_open, &mut rec.summary.position_limit_hits, j);
        }
        rec.summary.energy.limits_hit = !rec.summary.position_limit_hits.is_empty();
        if let (Some(first), Some(last)) = (rec.samples.first(), rec.samples.last()) {
            let stored = |s: &VpmSample| Stored {
                potential: s.potential_energy,
                kinetic: s.kinetic_energy,
                rotor: s.rotor_energy,
                spring: s.spring_energy,
            };
            rec.summary.energy.close(&stored(first), &stored(last));
        }
        rec.summary.wall_time = wall.elapsed().as_secs_f64();
        VpmRecord {
            active_names: self.model.active_names.clone(),
            coupling_names: self.coupling_names(),
            output_dt: self.settings.output_dt,
            samples: rec.samples,
            summary: rec.summary,
        }
    }

    fn coupling_residuals(&self, out: &mut [f64]) {
        for (c, cp) in self.model.couplings.iter().enumerate() {
            out[c] =
                (self.world.q[cp.follower] - cp.coeff * self.world.q[cp.leader] - cp.offset).abs();
        }
    }

    // state, step inputs => error if the state is not finite, a coupling residual or a
    // reducer deflection is beyond its threshold; the coupling residuals
    fn check(
        &self,
        t: f64,
        inputs: &StepInputs,
        rs: &RunState,
        passive: bool,
        residual: &mut [f64],
    ) -> Result<(), VpmError> {
        let diverged = |joint: String, cause: Divergence| VpmError::Diverged {
            time: t,
            joint,
            cause,
        };
        for (i, d) in self.model.dofs.iter().enumerate() {
            for (what, value) in [("position", self.world.q[i]), ("rate", self.world.v[i])] {
                if !value.is_finite() {
                    let cause = Divergence::StateNotFinite { what, value };
                    return Err(diverged(self.model.joint_name(d.joint), cause));
                }
            }
        }
        self.coupling_residuals(residual);
        let limit = self.settings.max_coupling_residual;
        for (c, cp) in self.model.couplings.iter().enumerate() {
            if !(residual[c] <= limit) {
                let value = residual[c];
                let cause = Divergence::CouplingResidual { value, limit };
                return Err(diverged(cp.name.clone(), cause));
            }
        }
        if passive {
            return Ok(());
        }
        let limit = self.settings.max_deflection;
        for j in 0..self.model.active_names.len() {
            let name = || self.model.active_names[j].clone();
            let vals = [
                ("T_l", inputs.t_l[j]),
                ("T_m", inputs.t_m[j]),
                ("next motor angle", inputs.theta_m_next[j]),
                ("next motor rate", inputs.dtheta_m_next[j]),
            ];
            if let Some(&(what, value)) = vals.iter().find(|(_, x)| !x.is_finite()) {
                return Err(diverged(name(), Divergence::DriveNotFinite { what, value }));
            }
            let value = rs.theta_m[j] / self.model.drives[j].ratio - inputs.theta_l[j];
            if !(value.abs() <= limit) {
                return Err(diverged(name(), Divergence::Deflection { value, limit }));
            }
        }
        Ok(())
    }
}
