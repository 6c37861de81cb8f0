//! The experiments `validate` runs, one folder each, and what they share.
//!
//! | experiment | paper | folder |
//! |---|---|---|
//! | torque validation | Fig. 4 | [`torque_validation`] |
//! | energy comparison | Fig. 6 / Table 2, eq. (9)-(11), (23) | [`energy_comparison`] |
//! | pick-point search | Sec. 4, eq. (19)-(22) | [`pick_point`] |
//!
//! Each experiment folder has the same shape: `config.rs` (the plain data a scenario
//! file fills; it imports no algorithm), `run.rs` (the run), `report.rs` (printed
//! report, CSV, `summary.json`) and `recording.rs` (what goes into the `.rrd`). An
//! experiment's outcome implements [`Experiment`], which is all `validate` needs.
//! Experiments do not import each other: what they share lives here ([`playback`],
//! [`robot`], [`planning`], [`defaults`], [`stats`], [`config`], [`clearance`]: the
//! clearance and limit checks of every played trajectory).
//!
//! The experiments never import the scenario reader ([`crate::scenario`]): they get
//! their config and the loaded [`config::Robot`], and report bad input as
//! [`RunError::Input`] with the key and the byte span of the offending value, which the
//! reader turns into file and line.

pub mod clearance;
pub mod config;
pub mod defaults;
pub mod energy_comparison;
pub mod path_clearance;
pub mod pick_point;
pub mod planning;
pub mod playback;
pub mod robot;
pub mod stats;
pub mod torque_validation;

use crate::recording::RecordingInput;
use crate::virtual_prototype::VpmError;
use std::ops::Range;
use thiserror::Error;

/// Why a run failed (a violated bound is not a failure: it is a result).
#[derive(Debug, Error)]
pub enum RunError {
    /// Bad input at a scenario key; `span` is the byte range of the value in the
    /// scenario text (None: the key is missing).
    #[error("key '{key}': {message}")]
    Input {
        key: String,
        span: Option<Range<usize>>,
        message: String,
    },
    /// A file the scenario names (URDF, drives, loops) could not be loaded.
    #[error("{0}")]
    Load(String),
    /// A model could not be built or evaluated.
    #[error("{0}")]
    Model(String),
    #[error("virtual prototype: {0}")]
    Vpm(#[source] VpmError),
    #[error("interrupted")]
    Interrupted,
}

impl RunError {
    /// Bad input at a spanned scenario value.
    pub fn input<T>(
        key: impl Into<String>,
        v: &toml::Spanned<T>,
        message: impl Into<String>,
    ) -> Self {
        RunError::Input {
            key: key.into(),
            span: Some(v.span()),
            message: message.into(),
        }
    }

    /// A prototype error; a cancelled simulation is an interruption.
    pub fn vpm(e: VpmError) -> Self {
        match e {
            VpmError::Cancelled { .. } => RunError::Interrupted,
            e => RunError::Vpm(e),
        }
    }

    /// A planner error, prefixed by `context`; an interrupted solve is an interruption.
    pub fn plan(context: &str, e: crate::energy_optimal::PlanError) -> Self {
        match e {
            crate::energy_optimal::PlanError::Interrupted { .. } => RunError::Interrupted,
            e => RunError::Model(format!("{context}: {e}")),
        }
    }

    /// An RFCDM error, prefixed by `context`; an interrupted integration is an
    /// interruption.
    pub fn rfcdm(context: &str, e: crate::rfcdm::RfcdmError) -> Self {
        match e {
            crate::rfcdm::RfcdmError::Interrupted { .. } => RunError::Interrupted,
            e => RunError::Model(format!("{context}: {e}")),
        }
    }
}

/// How a run reports progress and learns that it should stop (Ctrl-C). Every method
/// has a do-nothing default; `stopped` is polled by every stage (by default it is the
/// process's stop request, [`crate::interrupt`], which the loops inside the stages
/// poll too).
pub trait Progress: Sync {
    /// A named stage begins.
    fn stage(&self, _name: &str) {}
    /// The current stage has `total` units of work.
    fn total(&self, _total: u64) {}
    /// `n` more units of the current stage are done.
    fn advance(&self, _n: u64) {}
    /// The current stage is this fraction (0..1) done.
    fn fraction(&self, _f: f64) {}
    /// The user asked to stop.
    fn stopped(&self) -> bool {
        crate::interrupt::requested()
    }
}

/// A [`Progress`] that reports nothing and stops only when a stop is asked for through
/// [`crate::interrupt`] (which the library never does).
pub struct Silent;
impl Progress for Silent {}

/// What a finished run says about its bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Every regression bound holds (or there are none): exit 0.
    Pass,
    /// A bound is violated: exit 1.
    Violated,
    /// Stopped early; the outputs it wrote say they are partial: exit 130.
    Partial,
}

impl Verdict {
    /// Pass when every bound holds, else Violated.
    pub fn of_bounds(all_hold: bool) -> Self {
        if all_hold {
            Verdict::Pass
        } else {
            Verdict::Violated
        }
    }
}

/// One output file of a run: its name in the output directory and its contents.
pub struct OutputFile {
    pub name: &'static str,
    pub text: String,
}

impl OutputFile {
    /// `timeseries.csv`, the 1 ms samples of a run.
    pub fn timeseries(csv: &crate::csv::Csv) -> Result<Vec<OutputFile>, crate::csv::CsvError> {
        Ok(vec![OutputFile {
            name: "timeseries.csv",
            text: csv.text()?,
        }])
    }
}

/// A planned trajectory of a run, for `validate --export-trajectory`: its name, the
/// trajectory, and the period to sample it at (the run's output period), s.
pub struct PlanRef<'a> {
    pub name: String,
    pub trajectory: &'a dyn crate::trajectory::Trajectory,
    pub dt: f64,
}

/// A finished experiment, as `validate` handles it: report, files, recording, verdict.
pub trait Experiment {
    /// The scenario's name (output directory and recording name).
    fn scenario(&self) -> &str;
    /// The printed report.
    fn report(&self) -> String;
    /// `summary.json`.
    fn summary_json(&self) -> Result<String, serde_json::Error>;
    /// The tables (CSV) of the run.
    fn tables(&self) -> Result<Vec<OutputFile>, crate::csv::CsvError>;
    /// The Rerun recording, or None when the run has none (an incomplete search).
    fn recording<'d>(
        &self,
        robot: &'d config::Robot,
        report: &str,
    ) -> Result<Option<RecordingInput<'d>>, RunError>;
    fn verdict(&self) -> Verdict;
    /// The planned trajectories of the run (none by default).
    fn plans(&self) -> Vec<PlanRef<'_>> {
        Vec::new()
    }
}

/// The [`Experiment`] impl of an experiment folder whose `report` module has `text`,
/// `summary` and `csv` (one `timeseries.csv`) and whose `recording` module has
/// `input`, and whose type has `plans`; `$pass` says whether its bounds hold.
macro_rules! timeseries_experiment {
    ($ty:ty, $pass:expr) => {
        impl $crate::experiments::Experiment for $ty {
            fn scenario(&self) -> &str {
                &self.scenario
            }
            fn report(&self) -> String {
                report::text(self)
            }
            fn summary_json(&self) -> Result<String, serde_json::Error> {
                serde_json::to_string_pretty(&report::summary(self))
            }
            fn tables(
                &self,
            ) -> Result<Vec<$crate::experiments::OutputFile>, $crate::csv::CsvError> {
                $crate::experiments::OutputFile::timeseries(&report::csv(self))
            }
            fn recording<'d>(
                &self,
                robot: &'d $crate::experiments::config::Robot,
                report: &str,
            ) -> Result<Option<$crate::recording::RecordingInput<'d>>, $crate::experiments::RunError>
            {
                Ok(Some(recording::input(&robot.desc, self, report)))
            }
            fn verdict(&self) -> $crate::experiments::Verdict {
                let pass: fn(&$ty) -> bool = $pass;
                $crate::experiments::Verdict::of_bounds(pass(self))
            }
            fn plans(&self) -> Vec<$crate::experiments::PlanRef<'_>> {
                <$ty>::plans(self)
            }
        }
    };
}
pub(crate) use timeseries_experiment;
