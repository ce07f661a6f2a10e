//! Lookup of the built-in declarations by name, for scenario files and the CLI.

use crate::{barriers, formation};
use dsmpc_runtime::{LyapunovFunction, SafetyBarrier, VehicleModel};

/// Every built-in model.
pub static MODELS: &[&dyn VehicleModel] = &[
    &crate::paper_vehicle::Model,
    &crate::double_integrator::Model,
    &crate::unicycle::Model,
    &crate::point_mass_3d::Model,
    &crate::single_integrator::Model,
];

/// The built-in model called `name`.
pub fn model(name: &str) -> Option<&'static dyn VehicleModel> {
    MODELS.iter().copied().find(|m| m.name() == name)
}

/// The barriers declared for the model called `model`.
pub fn barriers_of(model: &str) -> &'static [&'static dyn SafetyBarrier] {
    macro_rules! set {
        ($m:ident) => {
            &[
                &barriers::$m::circle::Barrier,
                &barriers::$m::agent_distance::Barrier,
                &barriers::$m::wall::Barrier,
            ]
        };
    }
    match model {
        "paper_vehicle" => set!(paper_vehicle),
        "double_integrator" => set!(double_integrator),
        "unicycle" => set!(unicycle),
        "point_mass_3d" => set!(point_mass_3d),
        "single_integrator" => set!(single_integrator),
        _ => &[],
    }
}

/// The barrier `name` of the model called `model`.
pub fn barrier(model: &str, name: &str) -> Option<&'static dyn SafetyBarrier> {
    barriers_of(model).iter().copied().find(|b| b.name() == name)
}

/// The formation Lyapunov function of the model called `model`.
pub fn lyapunov_of(model: &str) -> Option<&'static dyn LyapunovFunction> {
    let all: [&'static dyn LyapunovFunction; 5] = [
        &formation::paper_vehicle::Lyapunov,
        &formation::double_integrator::Lyapunov,
        &formation::unicycle::Lyapunov,
        &formation::point_mass_3d::Lyapunov,
        &formation::single_integrator::Lyapunov,
    ];
    all.into_iter().find(|l| l.model_name() == model)
}
