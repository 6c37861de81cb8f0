//! Deprecated path, see [crate::dynamics::core].

pub use crate::dynamics::core::*;
