//! The declarations a scenario file can name: models, their barriers and
//! their formation Lyapunov functions, registered by type.
//!
//! [`Catalog::built_in`] holds the models crate's vehicles; users add their
//! own declared types (`#[dsmpc::model]`, `#[dsmpc::barrier]`,
//! `#[dsmpc::lyapunov]` each emit a unit type implementing the runtime's
//! trait) with [`Catalog::with_model`], [`Catalog::with_barrier`] and
//! [`Catalog::with_lyapunov`]. A declaration registered under a name already
//! present replaces it.

use crate::describe::describe_model;
use dsmpc_runtime::{LyapunovFunction, SafetyBarrier, VehicleModel};

/// Models, barriers and Lyapunov functions by name.
#[derive(Clone, Default)]
pub struct Catalog {
    models: Vec<&'static dyn VehicleModel>,
    barriers: Vec<&'static dyn SafetyBarrier>,
    lyapunovs: Vec<&'static dyn LyapunovFunction>,
}

impl Catalog {
    /// The built-in vehicles of `dsmpc-models` with their declarations.
    pub fn built_in() -> Catalog {
        dsmpc_models::BUILT_IN.iter().fold(Catalog::default(), |c, v| {
            let c = v.barriers.iter().fold(c.with_model(v.model), |c, b| c.with_barrier(*b));
            c.with_lyapunov(v.lyapunov)
        })
    }

    /// Adds a model (e.g. `&my_vehicle::Model`).
    pub fn with_model(mut self, model: &'static dyn VehicleModel) -> Catalog {
        self.models.retain(|m| m.name() != model.name());
        self.models.push(model);
        self
    }

    /// Adds a barrier (e.g. `&my_barriers::ring::Barrier`), found by its
    /// model's name and its own.
    pub fn with_barrier(mut self, barrier: &'static dyn SafetyBarrier) -> Catalog {
        let same = |b: &&dyn SafetyBarrier| b.model_name() == barrier.model_name() && b.name() == barrier.name();
        self.barriers.retain(|b| !same(b));
        self.barriers.push(barrier);
        self
    }

    /// Adds the formation Lyapunov function of its model.
    pub fn with_lyapunov(mut self, lyapunov: &'static dyn LyapunovFunction) -> Catalog {
        self.lyapunovs.retain(|l| l.model_name() != lyapunov.model_name());
        self.lyapunovs.push(lyapunov);
        self
    }

    /// The model called `name`.
    pub fn model(&self, name: &str) -> Option<&'static dyn VehicleModel> {
        self.models.iter().copied().find(|m| m.name() == name)
    }

    /// The barrier `name` declared for the model called `model`.
    pub fn barrier(&self, model: &str, name: &str) -> Option<&'static dyn SafetyBarrier> {
        self.barriers_of(model).find(|b| b.name() == name)
    }

    /// The barriers declared for the model called `model`.
    pub fn barriers_of<'a>(&'a self, model: &'a str) -> impl Iterator<Item = &'static dyn SafetyBarrier> + 'a {
        self.barriers.iter().copied().filter(move |b| b.model_name() == model)
    }

    /// The formation Lyapunov function of the model called `model`.
    pub fn lyapunov(&self, model: &str) -> Option<&'static dyn LyapunovFunction> {
        self.lyapunovs.iter().copied().find(|l| l.model_name() == model)
    }

    /// Every model, in registration order.
    pub fn models(&self) -> &[&'static dyn VehicleModel] {
        &self.models
    }

    /// `dsmpc models`: every model with its barriers, their relative degrees
    /// and its formation Lyapunov function.
    pub fn describe(&self) -> String {
        self.models
            .iter()
            .map(|m| {
                let barriers: Vec<_> = self.barriers_of(m.name()).collect();
                let mut s = describe_model(*m, &barriers);
                if let Some(l) = self.lyapunov(m.name()) {
                    s.push_str(&format!("  formation Lyapunov function {}\n", l.name()));
                }
                s
            })
            .collect::<Vec<_>>()
            .join("\n")
    }
}
