//! The scenario file format (TOML), as serde types: what the loader reads
//! (with the span of every value, for error lines) and what the generators
//! write. A value built in code has an empty span (use [`spanned`]).
//!
//! Every table and field is documented in `docs/reference/scenario-format.md`.
#![allow(missing_docs)] // the fields are the file's keys, documented in docs/

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use toml::Spanned;

/// A value built in code, without a place in a file.
pub fn spanned<T>(value: T) -> Spanned<T> {
    Spanned::new(0..0, value)
}

impl Scenario {
    /// The scenario as TOML text, as a scenario file holds it.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_else(|e| format!("# not representable as TOML: {e}\n"))
    }
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub name: Option<Spanned<String>>,
    pub delta: Spanned<f64>,
    pub steps: Spanned<i64>,
    pub controller: Spanned<ControllerSpec>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub defaults: Option<Spanned<AgentSpec>>,
    pub agents: Spanned<Vec<Spanned<AgentSpec>>>,
    #[serde(default)]
    pub leaders: Vec<Spanned<LeaderSpec>>,
    #[serde(default)]
    pub edges: Vec<Spanned<EdgeSpec>>,
    #[serde(default)]
    pub obstacles: Vec<Spanned<ObstacleSpec>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub avoidance: Option<Spanned<AvoidanceSpec>>,
}

/// Inter-agent avoidance between the agents of every edge.
#[derive(Serialize, Deserialize, Clone)]
#[serde(deny_unknown_fields)]
pub struct AvoidanceSpec {
    /// Minimum distance between the two positions.
    pub distance: Spanned<f64>,
    /// Class-K gain of every level of the psi chain, in (0, 1].
    pub phi: Spanned<f64>,
    /// The inter-agent barrier (default: each model's one barrier declared
    /// `between_agents(..)`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub barrier: Option<Spanned<String>>,
    /// How much farther apart than `distance` the plans keep the agents, >= 0
    /// (default 0: the paper's barrier; the guards keep `distance`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub margin: Option<Spanned<f64>>,
    /// Encounter slots per agent: how many agents not joined to it by an
    /// edge constrain one plan (default `ENCOUNTER_SLOTS`; 0: formation
    /// neighbours only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub encounters: Option<Spanned<i64>>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSpec {
    pub tp: Spanned<i64>,
    pub gamma: Spanned<f64>,
    pub lambda: Spanned<f64>,
}

/// Settings of one agent; `[defaults]` uses the same fields except `name` and `x0`.
#[derive(Serialize, Deserialize, Clone, Default)]
#[serde(deny_unknown_fields)]
pub struct AgentSpec {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub name: Option<Spanned<String>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub x0: Option<Spanned<Vec<f64>>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub model: Option<Spanned<String>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub params: Option<Spanned<BTreeMap<String, f64>>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub state_min: Option<Spanned<Vec<f64>>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub state_max: Option<Spanned<Vec<f64>>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub input_min: Option<Spanned<Vec<f64>>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub input_max: Option<Spanned<Vec<f64>>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub q: Option<Spanned<MatrixSpec>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub r: Option<Spanned<MatrixSpec>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub k: Option<Spanned<Vec<Vec<f64>>>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub phi: Option<Spanned<PhiSpec>>,
    /// Gains of single obstacles' barriers, by obstacle name, in place of `phi`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub phi_of: Option<Spanned<BTreeMap<String, PhiSpec>>>,
    /// Obstacles this agent avoids (default: all).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub avoid: Option<Spanned<Vec<String>>>,
    /// Its plant where it is not its model; an agent's fields over `[defaults.plant]`'s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub plant: Option<Spanned<PlantSpec>>,
}

/// How a plant differs from its model (`[agents.plant]`, `[defaults.plant]`).
#[derive(Serialize, Deserialize, Clone, Default)]
#[serde(deny_unknown_fields)]
pub struct PlantSpec {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub params: Option<BTreeMap<String, f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub input_gain: Option<Vec<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub disturbance: Option<Vec<f64>>,
    /// `uniform` (default) or `bias`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub disturbance_kind: Option<String>,
    /// The plant's disturbance as a multiple of the bound declared (default 1).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub excess: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub noise: Option<Vec<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lag: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub delay: Option<i64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seed: Option<i64>,
}

impl PlantSpec {
    /// This table's fields, the others from `defaults`.
    pub fn over(&self, defaults: &PlantSpec) -> PlantSpec {
        fn pick<T: Clone>(own: &Option<T>, default: &Option<T>) -> Option<T> {
            own.as_ref().or(default.as_ref()).cloned()
        }
        let mut params = defaults.params.clone().unwrap_or_default();
        params.extend(self.params.iter().flatten().map(|(k, v)| (k.clone(), *v)));
        PlantSpec {
            params: (self.params.is_some() || defaults.params.is_some()).then_some(params),
            input_gain: pick(&self.input_gain, &defaults.input_gain),
            disturbance: pick(&self.disturbance, &defaults.disturbance),
            disturbance_kind: pick(&self.disturbance_kind, &defaults.disturbance_kind),
            excess: pick(&self.excess, &defaults.excess),
            noise: pick(&self.noise, &defaults.noise),
            lag: pick(&self.lag, &defaults.lag),
            delay: pick(&self.delay, &defaults.delay),
            seed: pick(&self.seed, &defaults.seed),
        }
    }
}

#[derive(Serialize, Deserialize, Clone)]
#[serde(untagged)]
pub enum MatrixSpec {
    Diagonal(Vec<f64>),
    Full(Vec<Vec<f64>>),
}

#[derive(Serialize, Deserialize, Clone)]
#[serde(untagged)]
pub enum PhiSpec {
    Same(f64),
    PerLevel(Vec<f64>),
}

#[derive(Serialize, Deserialize, Clone)]
#[serde(deny_unknown_fields)]
pub struct LeaderSpec {
    pub name: Spanned<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub state: Option<Spanned<Vec<f64>>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub waypoints: Option<Spanned<Vec<WaypointSpec>>>,
}

#[derive(Serialize, Deserialize, Clone)]
#[serde(deny_unknown_fields)]
pub struct WaypointSpec {
    pub t: f64,
    pub state: Vec<f64>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EdgeSpec {
    pub from: Spanned<String>,
    pub to: Spanned<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub weight: Option<Spanned<f64>>,
    pub offset: Spanned<Vec<f64>>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleSpec {
    pub name: Spanned<String>,
    pub barrier: Spanned<String>,
    pub params: Spanned<BTreeMap<String, f64>>,
}
