//! dsmpc: distributed safety-critical MPC (DHCBF + DCLF) for multi-agent systems.
pub use dsmpc_models as models;
pub use dsmpc_runtime::__private::nalgebra;
pub use dsmpc_runtime::*;
