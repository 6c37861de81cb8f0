//! Deprecated path, see [crate::dynamics::closed_form].

pub use crate::dynamics::closed_form::*;
