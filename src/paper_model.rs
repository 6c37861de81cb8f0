//! Deprecated path, see [crate::dynamics::paper].

pub use crate::dynamics::paper::*;
