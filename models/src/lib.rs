//! Vehicle models, barriers and formation Lyapunov functions declared with the
//! dsmpc macros. Every function here is generated at compile time: the models'
//! Jacobians, the barriers' relative degrees and psi chains, the Lyapunov
//! functions' gradients and Hessians.
//!
//! - [`paper_vehicle`]: the paper's vehicle (`docs/method.md#paper-vehicle`); position barriers have relative degree 2.
//! - [`double_integrator`]: planar double integrator (forward Euler); relative degree 2.
//! - [`unicycle`]: kinematic unicycle with speed state; relative degree 2.
//! - [`bicycle`]: kinematic bicycle (car-like: steering angle and acceleration, wheelbase); relative degree 2.
//! - [`point_mass_3d`]: 3-D point mass with jerk input; relative degree 3.
//! - [`single_integrator`]: planar single integrator; relative degree 1.
//!
//! Barriers are in [`barriers`] (circle obstacle, distance to another agent,
//! half-plane wall, per model), formation Lyapunov functions in [`formation`].
#![warn(missing_docs)]

// The macros' generated code names the runtime `::dsmpc`; inside this crate
// that is the runtime itself (users reach it through the `dsmpc` facade).
extern crate dsmpc_runtime as dsmpc;

pub mod barriers;
pub mod formation;
mod registry;
mod vehicles;

pub use registry::{Vehicle, BUILT_IN};
pub use vehicles::{bicycle, double_integrator, paper_vehicle, point_mass_3d, single_integrator, unicycle};
