#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

/// The built-in vehicle models, barriers and formation functions.
pub use dsmpc_models as models;
/// nalgebra, as used by the generated typed functions.
pub use dsmpc_runtime::__private::nalgebra;
pub use dsmpc_runtime::*;

/// Scenario files, generators, the paper's table, benchmarks, reports and
/// figures (feature `app`, on by default).
#[cfg(feature = "app")]
pub use dsmpc_app::*;

#[cfg(feature = "cli")]
pub mod cli;
