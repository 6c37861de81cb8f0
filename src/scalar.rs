//! Deprecated path, see [crate::dynamics::scalar].

pub use crate::dynamics::scalar::*;
