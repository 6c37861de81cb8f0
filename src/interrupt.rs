//! The process's interrupt request: one flag that the `validate` binary's Ctrl-C handler
//! raises and that every long loop polls (the RFCDM's integration, the prototype's run
//! through [`crate::experiments`], the planners' iterations), so that a run stops
//! inside a stage, not only between stages.
//!
//! The library never raises it: without a handler the flag stays clear and nothing
//! changes. A loop that sees it raised returns its own typed "interrupted" error
//! (`RfcdmError::Interrupted`, `PlanError::Interrupted`, `VpmError::Cancelled`), which
//! the experiments turn into `RunError::Interrupted` (exit 130 from `validate`).
//!
//! Loops poll it once per RFCDM output sample, solver iteration or prototype output
//! sample: an atomic load, far below the cost of one.

use std::sync::atomic::{AtomicBool, Ordering};

static REQUESTED: AtomicBool = AtomicBool::new(false);

/// Ask every polling loop to stop (the Ctrl-C handler's call); returns whether a stop
/// had been asked for already.
pub fn request() -> bool {
    REQUESTED.swap(true, Ordering::SeqCst)
}

/// Withdraw the request (for tests that raise it in process).
pub fn clear() {
    REQUESTED.store(false, Ordering::SeqCst);
}

/// Whether a stop was asked for.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::Relaxed)
}
