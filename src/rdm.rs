//! Deprecated path, see [crate::dynamics::rnea].

pub use crate::dynamics::rnea::*;
