//! The declarations a scenario file can name: models, their barriers and
//! their formation Lyapunov functions, registered by type.
//!
//! [`Catalog::built_in`] holds the models crate's vehicles; users add their
//! own declared types (`#[dsmpc::model]`, `#[dsmpc::barrier]`,
//! `#[dsmpc::lyapunov]` each emit a unit type implementing the runtime's
//! trait) with [`Catalog::with_model`], [`Catalog::with_barrier`] and
//! [`Catalog::with_lyapunov`]. Barriers and Lyapunov functions belong to
//! their model by identity ([`VehicleModel::id`]), not by name: registering
//! the same declaration again replaces it, and two different models of one
//! name are both kept; a scenario file that names that model is then an
//! error that names both ([`Catalog::ambiguity`]), since the file cannot
//! tell them apart.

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
        self.models.retain(|m| m.id() != model.id());
        self.models.push(model);
        self
    }

    /// Adds a barrier (e.g. `&my_barriers::ring::Barrier`), found by its
    /// model and its name.
    pub fn with_barrier(mut self, barrier: &'static dyn SafetyBarrier) -> Catalog {
        let same = |b: &&dyn SafetyBarrier| b.model_id() == barrier.model_id() && b.name() == barrier.name();
        self.barriers.retain(|b| !same(b));
        self.barriers.push(barrier);
        self
    }

    /// Adds the formation Lyapunov function of its model.
    pub fn with_lyapunov(mut self, lyapunov: &'static dyn LyapunovFunction) -> Catalog {
        self.lyapunovs.retain(|l| l.model_id() != lyapunov.model_id());
        self.lyapunovs.push(lyapunov);
        self
    }

    /// The model called `name`, if exactly one is.
    pub fn model(&self, name: &str) -> Option<&'static dyn VehicleModel> {
        let mut named = self.models.iter().copied().filter(|m| m.name() == name);
        match (named.next(), named.next()) {
            (Some(m), None) => Some(m),
            _ => None,
        }
    }

    /// Why a scenario file cannot name the model `name`: two models of that
    /// name, both named by where they are declared (`None`: at most one).
    pub fn ambiguity(&self, name: &str) -> Option<String> {
        let named: Vec<&str> = (self.models.iter())
            .filter(|m| m.name() == name)
            .map(|m| m.module_path())
            .collect();
        (named.len() > 1).then(|| {
            format!(
                "{} models called `{name}` in the catalogue (`{}`): a scenario file names models by name, \
                 so register one of them only",
                named.len(),
                named.join("`, `")
            )
        })
    }

    /// The barrier `name` declared for `model`.
    pub fn barrier(&self, model: &dyn VehicleModel, name: &str) -> Option<&'static dyn SafetyBarrier> {
        self.barriers_of(model).find(|b| b.name() == name)
    }

    /// The barriers declared for `model`.
    pub fn barriers_of<'a>(
        &'a self,
        model: &dyn VehicleModel,
    ) -> impl Iterator<Item = &'static dyn SafetyBarrier> + 'a {
        let id = model.id();
        self.barriers.iter().copied().filter(move |b| b.model_id() == id)
    }

    /// The formation Lyapunov function of `model`.
    pub fn lyapunov(&self, model: &dyn VehicleModel) -> Option<&'static dyn LyapunovFunction> {
        self.lyapunovs.iter().copied().find(|l| l.model_id() == model.id())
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
                let barriers: Vec<_> = self.barriers_of(*m).collect();
                let mut s = describe_model(*m, &barriers);
                if let Some(l) = self.lyapunov(*m) {
                    s.push_str(&format!("  formation Lyapunov function {}\n", l.name()));
                }
                s
            })
            .collect::<Vec<_>>()
            .join("\n")
    }
}
