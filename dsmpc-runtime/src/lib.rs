//! Runtime of dsmpc: the traits that generated code implements and, on top of
//! them, the distributed safety-critical MPC machinery.
#![warn(missing_docs)]

mod generated;

pub use dsmpc_macros::{barrier, lyapunov, model};
pub use generated::{LyapunovFunction, SafetyBarrier, Structure, VehicleModel};

#[doc(hidden)]
pub mod __private {
    pub use dsmpc_macros::expand_with_model;
    pub use nalgebra;
}
