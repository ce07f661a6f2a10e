//! An agent's plant where it is not its model (`plant.rs`): the plant's own
//! parameters, input gains, disturbance, noise, lag and delay, checked.

use super::checks::{error, owned, parameters, values, Named, Parameters, Result};
use super::error::Place;
use crate::declarations::VehicleModel;
use crate::plant::{DisturbanceKind, Plant};

/// The longest input delay a plant may declare (steps).
pub const MAX_INPUT_DELAY: usize = 1000;

/// How an agent's plant differs from its model; what is not given is the
/// model's (its parameters, gain 1, no disturbance, noise, lag or delay).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PlantBuilder {
    /// The plant's parameters that differ from the model's, by name.
    pub params: Parameters,
    /// Per input: the input the plant receives is this times the command (> 0).
    pub input_gain: Option<Vec<f64>>,
    /// Per state: the bound of the process disturbance (>= 0).
    pub disturbance: Option<Vec<f64>>,
    /// How the disturbance is drawn.
    pub disturbance_kind: DisturbanceKind,
    /// The plant's disturbance is this times the bound declared (>= 0;
    /// `None`: 1). Above 1 it exceeds what the rows are robust against.
    pub excess: Option<f64>,
    /// Per state: the bound of the uniform measurement noise (>= 0).
    pub noise: Option<Vec<f64>>,
    /// Time constant of the actuators' first-order lag (s, >= 0).
    pub lag: f64,
    /// Steps between a command and the plant receiving it.
    pub delay: usize,
    /// Seed of the disturbance and the noise.
    pub seed: u64,
}

impl PlantBuilder {
    /// The plant's parameters that differ from the model's.
    pub fn params(mut self, params: Named) -> Self {
        self.params = owned(params);
        self
    }

    /// Per input, the gain between command and plant.
    pub fn input_gain(mut self, gain: &[f64]) -> Self {
        self.input_gain = Some(gain.to_vec());
        self
    }

    /// Per state, the bound of the process disturbance, and how it is drawn.
    pub fn disturbance(mut self, bound: &[f64], kind: DisturbanceKind) -> Self {
        self.disturbance = Some(bound.to_vec());
        self.disturbance_kind = kind;
        self
    }

    /// The plant's disturbance as this times the bound declared.
    pub fn excess(mut self, factor: f64) -> Self {
        self.excess = Some(factor);
        self
    }

    /// Per state, the bound of the measurement noise.
    pub fn noise(mut self, bound: &[f64]) -> Self {
        self.noise = Some(bound.to_vec());
        self
    }

    /// The actuators' time constant (s).
    pub fn lag(mut self, seconds: f64) -> Self {
        self.lag = seconds;
        self
    }

    /// The input delay (steps).
    pub fn delay(mut self, steps: usize) -> Self {
        self.delay = steps;
        self
    }

    /// The seed of the disturbance and the noise.
    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// The plant of an agent of `model` with the model parameters `model_params`.
    pub(super) fn build(
        &self,
        at: impl Fn(&'static str) -> Place,
        model: &'static dyn VehicleModel,
        model_params: &[f64],
    ) -> Result<Plant> {
        let (states, inputs) = (model.state_names(), model.input_names());
        if self.params.iter().any(|(k, _)| k == "delta") {
            return error(
                at("plant.params"),
                "a plant steps at the scenario's sampling time: `delta` cannot differ",
            );
        }
        let names = model.param_names();
        let mut given: Parameters = names
            .iter()
            .map(|n| n.to_string())
            .zip(model_params.iter().copied())
            .collect();
        given.extend(self.params.iter().cloned());
        let what = format!("model `{}`", model.name());
        let params = parameters(at("plant.params"), &given, names, &what)?;
        let per = |field: &'static str, v: &Option<Vec<f64>>, names: &[&str], fill: f64| match v {
            Some(v) => values(at(field), v, names, false),
            None => Ok(vec![fill; names.len()]),
        };
        let input_gain = per("plant.input_gain", &self.input_gain, inputs, 1.0)?;
        let disturbance = per("plant.disturbance", &self.disturbance, states, 0.0)?;
        let noise = per("plant.noise", &self.noise, states, 0.0)?;
        if let Some(i) = input_gain.iter().position(|&g| g <= 0.0) {
            let message = format!("the gain of `{}` must be > 0, found {}", inputs[i], input_gain[i]);
            return error(at("plant.input_gain"), message);
        }
        for (field, bound) in [("plant.disturbance", &disturbance), ("plant.noise", &noise)] {
            if let Some(i) = bound.iter().position(|&b| b < 0.0) {
                return error(
                    at(field),
                    format!("the bound of `{}` must be >= 0, found {}", states[i], bound[i]),
                );
            }
        }
        let excess = self.excess.unwrap_or(1.0);
        if !(excess.is_finite() && excess >= 0.0) {
            return error(at("plant.excess"), format!("must be finite and >= 0, found {excess}"));
        }
        if !(self.lag.is_finite() && self.lag >= 0.0) {
            return error(
                at("plant.lag"),
                format!("must be finite and >= 0 (s), found {}", self.lag),
            );
        }
        if self.delay > MAX_INPUT_DELAY {
            let message = format!("at most {MAX_INPUT_DELAY} steps, found {}", self.delay);
            return error(at("plant.delay"), message);
        }
        Ok(Plant {
            params,
            input_gain,
            disturbance,
            disturbance_kind: self.disturbance_kind,
            excess,
            noise,
            lag: self.lag,
            delay: self.delay,
            seed: self.seed,
        })
    }
}
