//! Deprecated path, see [crate::dynamics::identification].

pub use crate::dynamics::identification::*;
