//! The built-in declarations, listed once: each vehicle with its barriers
//! and its formation Lyapunov function.

use crate::{barriers, formation};
use dsmpc_runtime::{LyapunovFunction, SafetyBarrier, VehicleModel};

/// A built-in model with the declarations made for it.
pub struct Vehicle {
    /// The model.
    pub model: &'static dyn VehicleModel,
    /// Its barriers: circle obstacle, distance to another agent, wall.
    pub barriers: &'static [&'static dyn SafetyBarrier],
    /// Its formation Lyapunov function.
    pub lyapunov: &'static dyn LyapunovFunction,
}

macro_rules! built_in {
    ($($model:ident),* $(,)?) => {
        /// Every built-in vehicle, in the order `dsmpc models` lists them.
        pub static BUILT_IN: &[Vehicle] = &[$(Vehicle {
            model: &crate::$model::Model,
            barriers: &[
                &barriers::$model::circle::Barrier,
                &barriers::$model::agent_distance::Barrier,
                &barriers::$model::wall::Barrier,
            ],
            lyapunov: &formation::$model::Lyapunov,
        }),*];
    };
}

built_in!(
    paper_vehicle,
    double_integrator,
    unicycle,
    bicycle,
    point_mass_3d,
    single_integrator
);
