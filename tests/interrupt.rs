//! A stop asked for through `palletizer_energy::interrupt` ends a long stage from
//! inside: the RFCDM's integration (forward and inverse), the prototype's servo run,
//! and the planners (the direct method's Levenberg-Marquardt, the grid-energy
//! augmented Lagrangian over BFGS, the indirect method's Newton) each return their typed
//! "interrupted" error. The request is raised partway (by a trajectory or a planning
//! model that raises it when evaluated past a point), so each test shows that the loop
//! polls inside, not only at its start; and a cleared request changes nothing.
//!
//! The request is process-wide: the tests of this file hold one lock, and no other test
//! binary raises it.

mod common;
use common::*;
use palletizer_energy::drives::Regeneration;
use palletizer_energy::dynamics::core::{CoreKind, RigidCore};
use palletizer_energy::dynamics::rnea::Rdm;
use palletizer_energy::dynamics::scalar::Scalar;
use palletizer_energy::energy_optimal::direct::{self, DirectOptions};
use palletizer_energy::energy_optimal::grid::GridModel;
use palletizer_energy::energy_optimal::indirect::{self, IndirectOptions};
use palletizer_energy::energy_optimal::{
    Boundary, PlanError, PlanningModel, Problem, RobotModel, Scratch, TorqueJacobian,
};
use palletizer_energy::experiments::RunError;
use palletizer_energy::experiments::config::Feedforward;
use palletizer_energy::experiments::playback::{play_servo, vpm_settings};
use palletizer_energy::interrupt;
use palletizer_energy::rfcdm::{RfcdmError, forward, inverse};
use palletizer_energy::trajectory::{Poly7, Trajectory};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

/// Holds the lock with the request cleared, and clears it again when dropped.
struct Clear<'a>(#[allow(dead_code)] std::sync::MutexGuard<'a, ()>);

impl Drop for Clear<'_> {
    fn drop(&mut self) {
        interrupt::clear();
    }
}

fn exclusive() -> Clear<'static> {
    let g = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    interrupt::clear();
    Clear(g)
}

/// A trajectory that raises the stop request when evaluated at `t >= at`.
struct RaiseAt<T> {
    inner: T,
    at: f64,
}

impl<T: Trajectory> Trajectory for RaiseAt<T> {
    fn duration(&self) -> f64 {
        self.inner.duration()
    }
    fn n(&self) -> usize {
        self.inner.n()
    }
    fn name(&self) -> &str {
        "raise-at"
    }
    fn eval(&self, t: f64, q: &mut [f64], dq: &mut [f64], ddq: &mut [f64]) {
        if t >= self.at {
            interrupt::request();
        }
        self.inner.eval(t, q, dq, ddq)
    }
}

/// A planning model that raises the stop request at its `after`-th torque evaluation.
struct RaiseAfter<'a> {
    inner: RobotModel<'a>,
    calls: AtomicUsize,
    after: usize,
}

impl PlanningModel for RaiseAfter<'_> {
    fn n(&self) -> usize {
        self.inner.n()
    }
    fn motor_torques<T: Scalar>(
        &self,
        scratch: &mut Scratch<T>,
        q: &[T],
        dq: &[T],
        ddq: &[T],
        out: &mut [T],
    ) {
        self.tick();
        self.inner.motor_torques(scratch, q, dq, ddq, out)
    }
    fn scratch<T: Scalar>(&self) -> Scratch<T> {
        self.inner.scratch()
    }
    fn motor_speed(&self, k: usize, dq: f64) -> f64 {
        self.inner.motor_speed(k, dq)
    }
    fn torque_jacobian_closed_form<T: Scalar>(
        &self,
        q: &[T],
        dq: &[T],
        ddq: &[T],
    ) -> Option<TorqueJacobian<T>> {
        self.tick();
        self.inner.torque_jacobian_closed_form(q, dq, ddq)
    }
}

impl RaiseAfter<'_> {
    fn tick(&self) {
        if self.calls.fetch_add(1, Ordering::SeqCst) + 1 >= self.after {
            interrupt::request();
        }
    }
    fn calls(&self) -> usize {
        self.calls.load(Ordering::SeqCst)
    }
}

fn plan() -> Poly7 {
    Poly7::new(&[1.37, 1.30, 2.99, 0.0], &[0.0, 0.83, 2.19, 0.0], 1.5).unwrap()
}

/// The forward RFCDM stops at the first output sample after the request (raised by the
/// motor command at t = 0.3 s of a 1.5 s run), the inverse one at the first sample at or
/// after it; with the request cleared both run to the end.
#[test]
fn the_rfcdm_stops_inside_its_integration() {
    let _g = exclusive();
    let d = palletizer();
    let dr = drives(&d);
    let core = RigidCore::new(CoreKind::Urdf, Rdm::new(&d).unwrap()).unwrap();
    let raising = RaiseAt {
        inner: plan(),
        at: 0.3,
    };
    match forward(&core, &dr, &raising, 1e-4, 1e-3, 1.5) {
        Err(RfcdmError::Interrupted { time }) => {
            assert!((0.3..=0.3 + 1e-3 + 1e-12).contains(&time), "{time}")
        }
        other => panic!("expected Interrupted, got {other:?}"),
    }
    interrupt::clear();
    match inverse(&core, &dr, &raising, 1e-3, 1.5) {
        Err(RfcdmError::Interrupted { time }) => {
            assert!((0.3..=0.3 + 1e-3 + 1e-12).contains(&time), "{time}")
        }
        other => panic!("expected Interrupted, got {other:?}"),
    }
    interrupt::clear();
    let quiet = RaiseAt {
        inner: plan(),
        at: f64::INFINITY,
    };
    assert_eq!(
        forward(&core, &dr, &quiet, 1e-4, 1e-3, 1.5)
            .unwrap()
            .t
            .len(),
        1501
    );
    assert_eq!(
        inverse(&core, &dr, &quiet, 1e-3, 1.5).unwrap().t.len(),
        1501
    );
    assert!(!interrupt::requested());
}

/// The prototype's servo run (the energy comparison's and the pick-point search's
/// playback) polls the request after every output sample: raised before the run, the
/// run is interrupted (its servo commands are sampled from the plan before the run
/// starts, so the plan cannot raise it partway; `play_servo` reports the prototype's
/// cancellation as the run's interruption, exit 130).
#[test]
fn a_prototype_run_stops_at_the_next_sample() {
    let _g = exclusive();
    let d = palletizer();
    let dr = drives(&d);
    let rdm = Rdm::new(&d).unwrap();
    let settings = vpm_settings(None, false);
    let p = plan();
    let full = play_servo(&p, &d, &dr, &rdm, &dr, &settings, 0.1, Feedforward::Rigid).unwrap();
    assert_eq!(full.samples.len(), 1601);
    interrupt::request();
    match play_servo(&p, &d, &dr, &rdm, &dr, &settings, 0.1, Feedforward::Rigid) {
        Err(RunError::Interrupted) => {}
        other => panic!("expected an interruption, got {other:?}"),
    }
}

/// The three planners stop within an iteration of the request, which their own model
/// raises partway (at a given torque evaluation: the first one after the work of one
/// iteration, for the direct and indirect methods, found by a run limited to one
/// iteration; half of a full solve's, for the grid-energy solve); the same problem
/// solves in full with a request that never comes.
#[test]
fn the_planners_stop_within_an_iteration() {
    let _g = exclusive();
    let d = palletizer();
    let dr = drives(&d);
    let core = planning_core(&d);
    let raising = |after: usize| RaiseAfter {
        inner: RobotModel::palletizer(&core, &dr, 0.0),
        calls: AtomicUsize::new(0),
        after,
    };
    let problem = |m| Problem {
        model: m,
        start: vec![1.37, 1.30, 2.99],
        goal: vec![0.0, 0.83, 2.19],
        duration: 1.5,
        boundary: Boundary::PositionVelocity,
        torque_limits: None,
        speed_limits: None,
    };
    let dopt = DirectOptions {
        basis: 6,
        ..Default::default()
    };
    let never = raising(usize::MAX);
    let full = direct::solve_coefficients(&problem(&never), &dopt, None).unwrap();
    assert!(full.iterations > 2, "{full:?}");
    // the torque evaluations of one iteration (with the set-up)
    let one = raising(usize::MAX);
    let short = DirectOptions {
        max_iterations: 1,
        ..dopt.clone()
    };
    assert!(direct::solve_coefficients(&problem(&one), &short, None).is_err());
    let m = raising(one.calls() + 1);
    match direct::solve_coefficients(&problem(&m), &dopt, None) {
        Err(PlanError::Interrupted {
            method: "direct",
            iterations,
        }) => assert!(
            iterations >= 1 && iterations < full.iterations,
            "{iterations}"
        ),
        other => panic!("expected Interrupted, got {other:?}"),
    }
    interrupt::clear();

    let never = raising(usize::MAX);
    let full = indirect::solve(&problem(&never), &IndirectOptions::default()).unwrap();
    assert!(full.iterations > 2, "{}", full.iterations);
    let one = raising(usize::MAX);
    let short = IndirectOptions {
        max_iterations: 1,
        ..Default::default()
    };
    assert!(indirect::solve(&problem(&one), &short).is_err());
    let m = raising(one.calls() + 1);
    match indirect::solve(&problem(&m), &IndirectOptions::default()) {
        Err(PlanError::Interrupted {
            method: "indirect",
            iterations,
        }) => assert!(
            iterations >= 1 && iterations < full.iterations,
            "{iterations}"
        ),
        other => panic!("expected Interrupted, got {other:?}"),
    }
    interrupt::clear();

    let grid = GridModel::new(&dr, 3, Regeneration::BrakeResistor);
    let limits = palletizer_energy::experiments::planning::joint_limits(&d, &dr, 3, true);
    let never = raising(usize::MAX);
    let full = direct::solve_grid(&problem(&never), &grid, &limits, &dopt, None).unwrap();
    let full_calls = never.calls();
    assert!(full.solution.iterations > 2, "{}", full.solution.iterations);
    let m = raising(full_calls / 2);
    match direct::solve_grid(&problem(&m), &grid, &limits, &dopt, None) {
        Err(PlanError::Interrupted { iterations, .. }) => {
            assert!(iterations < full.solution.iterations, "{iterations}")
        }
        other => panic!("expected Interrupted, got {other:?}"),
    }
}
