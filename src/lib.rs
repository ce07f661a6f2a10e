#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

/// The built-in vehicle models, barriers and formation functions.
pub use dsmpc_models as models;
/// nalgebra, as used by the generated typed functions.
pub use dsmpc_runtime::__private::nalgebra;
pub use dsmpc_runtime::*;

/// The built-in models, barriers and formation functions, for scenario files.
pub fn catalog() -> Catalog {
    Catalog {
        model: dsmpc_models::model,
        barrier: dsmpc_models::barrier,
        lyapunov: dsmpc_models::lyapunov_of,
        models: || dsmpc_models::MODELS.iter().map(|m| m.name()).collect(),
    }
}

/// `dsmpc models`: every built-in model with its barriers and derived relative degrees.
pub fn describe_models() -> String {
    dsmpc_models::MODELS
        .iter()
        .map(|m| {
            let mut s = describe_model(*m, dsmpc_models::barriers_of(m.name()));
            if let Some(l) = dsmpc_models::lyapunov_of(m.name()) {
                s.push_str(&format!("  formation Lyapunov function {}\n", l.name()));
            }
            s
        })
        .collect::<Vec<_>>()
        .join("\n")
}
