//! An agent: its model and parameters, bounds, weights, consensus gain,
//! formation Lyapunov function and obstacle barriers.

use super::checks::{error, owned, parameters, values, Named, Parameters, Result};
use super::error::Place;
use super::obstacles::{declared_for_another, describe, Checked};
use super::plant::PlantBuilder;
use crate::declarations::{BarrierRole, LyapunovFunction, VehicleModel};
use crate::problem::{Agent, BarrierUse, Weight};
use nalgebra::{DMatrix, DVector};

/// The class-K gains phi_1..phi_m of an agent's obstacle barriers.
#[derive(Clone, Debug, PartialEq)]
pub enum Phi {
    /// The same gain at every level of every barrier.
    Same(f64),
    /// One gain per level (the barriers' relative degree).
    PerLevel(Vec<f64>),
}

/// A weight matrix as given: its diagonal, or in full.
#[derive(Clone, Debug, PartialEq)]
pub enum WeightInput {
    /// The diagonal, one value per state (input).
    Diagonal(Vec<f64>),
    /// The whole matrix.
    Full(DMatrix<f64>),
}

/// An agent of a [`ProblemBuilder`](crate::ProblemBuilder). Required: a
/// model with declared position states, `x0`, state and input bounds, the
/// consensus gain `k` and the formation Lyapunov function; `phi` when it
/// avoids an obstacle. Q and R default to identities.
#[derive(Clone)]
pub struct AgentBuilder {
    /// Its name, unique among agents and leaders.
    pub name: String,
    /// Its declared model.
    pub model: &'static dyn VehicleModel,
    /// Model parameters by name; a model parameter `delta` not given is the
    /// problem's sampling time.
    pub params: Parameters,
    /// Initial state x(0).
    pub x0: Option<Vec<f64>>,
    /// Lower state bounds (`-inf`: none).
    pub state_min: Option<Vec<f64>>,
    /// Upper state bounds (`inf`: none).
    pub state_max: Option<Vec<f64>>,
    /// Lower input bounds (finite: the trust region and the guard need the box).
    pub input_min: Option<Vec<f64>>,
    /// Upper input bounds.
    pub input_max: Option<Vec<f64>>,
    /// State weight Q.
    pub q: Option<WeightInput>,
    /// Input weight R.
    pub r: Option<WeightInput>,
    /// Consensus gain K (nu x nx).
    pub k: Option<DMatrix<f64>>,
    /// The formation Lyapunov function, declared for the same model, with its parameters.
    pub lyapunov: Option<(&'static dyn LyapunovFunction, Parameters)>,
    /// Class-K gains of its obstacle barriers.
    pub phi: Option<Phi>,
    /// Gains of the barriers of single obstacles, by obstacle name, in place
    /// of `phi` (barriers of different relative degrees each get their own).
    pub phi_of: Vec<(String, Phi)>,
    /// The obstacles it avoids, by name (`None`: every obstacle).
    pub avoid: Option<Vec<String>>,
    /// Its plant where it is not its model (`None`: the model).
    pub plant: Option<PlantBuilder>,
}

impl AgentBuilder {
    /// An agent called `name` driven by `model` (e.g. `&my_vehicle::Model`).
    pub fn new(name: impl Into<String>, model: &'static dyn VehicleModel) -> AgentBuilder {
        AgentBuilder {
            name: name.into(),
            model,
            params: Vec::new(),
            x0: None,
            state_min: None,
            state_max: None,
            input_min: None,
            input_max: None,
            q: None,
            r: None,
            k: None,
            lyapunov: None,
            phi: None,
            phi_of: Vec::new(),
            avoid: None,
            plant: None,
        }
    }

    /// Model parameters by name (e.g. `&my_vehicle::Params { .. }.named()`).
    pub fn params(mut self, params: Named) -> Self {
        self.params = owned(params);
        self
    }

    /// Initial state.
    pub fn x0(mut self, x0: &[f64]) -> Self {
        self.x0 = Some(x0.to_vec());
        self
    }

    /// State bounds (a side may be infinite: no bound).
    pub fn state_bounds(mut self, min: &[f64], max: &[f64]) -> Self {
        self.state_min = Some(min.to_vec());
        self.state_max = Some(max.to_vec());
        self
    }

    /// Input bounds (finite).
    pub fn input_bounds(mut self, min: &[f64], max: &[f64]) -> Self {
        self.input_min = Some(min.to_vec());
        self.input_max = Some(max.to_vec());
        self
    }

    /// Diagonal state weight Q.
    pub fn q_diagonal(mut self, q: &[f64]) -> Self {
        self.q = Some(WeightInput::Diagonal(q.to_vec()));
        self
    }

    /// Diagonal input weight R.
    pub fn r_diagonal(mut self, r: &[f64]) -> Self {
        self.r = Some(WeightInput::Diagonal(r.to_vec()));
        self
    }

    /// State weight Q in full (symmetric positive definite, nx x nx).
    pub fn q_matrix(mut self, q: DMatrix<f64>) -> Self {
        self.q = Some(WeightInput::Full(q));
        self
    }

    /// Input weight R in full (symmetric positive definite, nu x nu).
    pub fn r_matrix(mut self, r: DMatrix<f64>) -> Self {
        self.r = Some(WeightInput::Full(r));
        self
    }

    /// Consensus gain K (nu x nx) of the nominal input.
    pub fn gain(mut self, k: DMatrix<f64>) -> Self {
        self.k = Some(k);
        self
    }

    /// The formation Lyapunov function of its edges, with its parameters.
    pub fn lyapunov(mut self, lyapunov: &'static dyn LyapunovFunction, params: Named) -> Self {
        self.lyapunov = Some((lyapunov, owned(params)));
        self
    }

    /// Class-K gains of its obstacle barriers.
    pub fn phi(mut self, phi: Phi) -> Self {
        self.phi = Some(phi);
        self
    }

    /// Class-K gains of the barrier of obstacle `obstacle`, in place of
    /// [`AgentBuilder::phi`] for that one.
    pub fn phi_for(mut self, obstacle: &str, phi: Phi) -> Self {
        self.phi_of.retain(|(name, _)| name != obstacle);
        self.phi_of.push((obstacle.to_string(), phi));
        self
    }

    /// Its plant, where it is not its model: a simulated run steps the
    /// plant, and its declared disturbance and noise make the barrier rows
    /// robust (`docs/method.md#robust-rows`).
    pub fn plant(mut self, plant: PlantBuilder) -> Self {
        self.plant = Some(plant);
        self
    }

    /// Avoids only the obstacles named.
    pub fn avoid(mut self, names: &[&str]) -> Self {
        self.avoid = Some(names.iter().map(|n| n.to_string()).collect());
        self
    }

    pub(super) fn place(&self, index: usize, field: &'static str) -> Place {
        Place::Agent {
            index,
            name: self.name.clone(),
            field,
        }
    }

    pub(super) fn build(&self, index: usize, delta: f64, obstacles: &[Checked]) -> Result<Agent> {
        let at = |field| self.place(index, field);
        let model = self.model;
        let (states, inputs) = (model.state_names(), model.input_names());
        if model.position().is_empty() {
            return error(
                at("model"),
                format!(
                    "model `{}` declares no position states, which obstacles, metrics and figures need: \
                     write `#[dsmpc::model(position = [..])]` with its 2 or 3 position states",
                    model.name()
                ),
            );
        }
        let params = self.model_params(delta, &at("params"))?;
        fn required<'a>(v: &'a Option<Vec<f64>>, place: Place, what: &str) -> Result<&'a [f64]> {
            match v {
                Some(v) => Ok(v),
                None => error(place, what.to_string()),
            }
        }
        let x0 = required(&self.x0, at("x0"), "every agent needs its initial state `x0`")?;
        let x0 = values(at("x0"), x0, states, false)?;
        let missing = "missing: every agent needs state and input bounds";
        let x_min = values(
            at("state_min"),
            required(&self.state_min, at("state_min"), missing)?,
            states,
            true,
        )?;
        let x_max = values(
            at("state_max"),
            required(&self.state_max, at("state_max"), missing)?,
            states,
            true,
        )?;
        let u_min = values(
            at("input_min"),
            required(&self.input_min, at("input_min"), missing)?,
            inputs,
            false,
        )?;
        let u_max = values(
            at("input_max"),
            required(&self.input_max, at("input_max"), missing)?,
            inputs,
            false,
        )?;
        for (lo, hi, names, field) in [
            (&x_min, &x_max, states, "state_min"),
            (&u_min, &u_max, inputs, "input_min"),
        ] {
            if let Some(i) = (0..lo.len()).find(|&i| lo[i] >= hi[i]) {
                return error(
                    at(field),
                    format!(
                        "lower bound of `{}` ({}) is not below its upper bound ({})",
                        names[i], lo[i], hi[i]
                    ),
                );
            }
        }
        if let Some(i) = (0..x0.len()).find(|&i| x0[i] < x_min[i] || x0[i] > x_max[i]) {
            return error(
                at("x0"),
                format!(
                    "starts outside the state bounds: {} = {} not in [{}, {}]",
                    states[i], x0[i], x_min[i], x_max[i]
                ),
            );
        }
        let q = weight(at("q"), self.q.as_ref(), states)?;
        let r = weight(at("r"), self.r.as_ref(), inputs)?;
        let Some(k) = &self.k else {
            return error(at("k"), "missing consensus gain `k` (nu x nx)");
        };
        let k = matrix(at("k"), k, inputs.len(), states.len())?;
        let Some((lyapunov, given)) = &self.lyapunov else {
            return error(
                at("lyapunov"),
                format!("model `{}` has no formation Lyapunov function", model.name()),
            );
        };
        if lyapunov.model_id() != model.id() {
            let what = format!("Lyapunov function `{}`", lyapunov.name());
            return error(
                at("lyapunov"),
                declared_for_another(&what, lyapunov.model_name(), model),
            );
        }
        let what = format!("Lyapunov function `{}`", lyapunov.name());
        let lyapunov_params = parameters(at("lyapunov"), given, lyapunov.param_names(), &what)?;
        let plant = (self.plant.as_ref()).map(|p| p.build(at, model, &params)).transpose()?;
        let mut agent = Agent {
            name: self.name.clone(),
            model,
            params,
            x0,
            x_min,
            x_max,
            u_min,
            u_max,
            q,
            r,
            k,
            lyapunov: *lyapunov,
            lyapunov_params,
            barriers: Vec::new(),
            encounters: None,
            plant,
        };
        agent.barriers = self.obstacle_barriers(index, &agent, obstacles)?;
        Ok(agent)
    }

    fn model_params(&self, delta: f64, place: &Place) -> Result<Vec<f64>> {
        let mut given = self.params.clone();
        if self.model.param_names().contains(&"delta") {
            match given.iter().rev().find(|(k, _)| k == "delta") {
                Some(&(_, d)) if d != delta => {
                    return error(
                        place.clone(),
                        format!("`delta = {d}` differs from the scenario's sampling time {delta}"),
                    )
                }
                Some(_) => {}
                None => given.push(("delta".into(), delta)),
            }
        }
        let what = format!("model `{}`", self.model.name());
        parameters(place.clone(), &given, self.model.param_names(), &what)
    }

    /// The barriers of the obstacles it avoids, with its gains; its start
    /// must lie in every safe set C^0..C^{m-1}.
    fn obstacle_barriers(&self, index: usize, agent: &Agent, obstacles: &[Checked]) -> Result<Vec<BarrierUse>> {
        let at = |field| self.place(index, field);
        let known = |name: &&String| obstacles.iter().any(|o| &o.obstacle.name == *name);
        if let Some(name) = self.avoid.iter().flatten().find(|n| !known(n)) {
            return error(at("avoid"), format!("unknown obstacle `{name}`"));
        }
        if let Some(name) = self.phi_of.iter().map(|(n, _)| n).find(|n| !known(n)) {
            return error(at("phi_of"), format!("unknown obstacle `{name}`"));
        }
        let model = agent.model;
        let mut uses = Vec::new();
        for checked in obstacles {
            let o = &checked.obstacle;
            if self.avoid.as_ref().is_some_and(|a| !a.contains(&o.name)) {
                continue;
            }
            let Some((barrier, bparams)) = checked.encoding(model) else {
                let mut message = format!("obstacle `{}` has no barrier for model `{}`", o.name, model.name());
                if let Some(b) = checked.barriers().find(|b| b.model_name() == model.name()) {
                    message += &format!(" (its {} is declared for another model of that name)", describe(b));
                }
                return error(at("avoid"), message);
            };
            let m = barrier.relative_degree();
            let (field, phi) = match self.phi_of.iter().find(|(name, _)| name == &o.name) {
                Some((_, phi)) => ("phi_of", Some(phi)),
                None => ("phi", self.phi.as_ref()),
            };
            let gains = match phi {
                None => return error(at("phi"), "missing class-K gain `phi` of its obstacle barriers"),
                Some(Phi::Same(v)) => vec![*v; m],
                Some(Phi::PerLevel(v)) if v.len() != m => {
                    return error(
                        at(field),
                        format!(
                            "barrier `{}` has relative degree {m}: give one phi or {m} values, found {}",
                            barrier.name(),
                            v.len()
                        ),
                    )
                }
                Some(Phi::PerLevel(v)) => v.clone(),
            };
            if let Some(bad) = gains.iter().find(|p| !(**p > 0.0 && **p <= 1.0)) {
                return error(at(field), format!("every phi must be in (0, 1], found {bad}"));
            }
            let mut psi = vec![0.0; m + 1];
            barrier.psi(
                &agent.x0,
                &vec![0.0; model.nu()],
                &agent.params,
                bparams,
                &gains,
                &mut psi,
            );
            if let Some(l) = (0..m).find(|&l| psi[l].is_nan() || psi[l] < 0.0) {
                let what = if l == 0 {
                    "starts inside obstacle".to_string()
                } else {
                    format!("starts outside the safe set C^{l} of obstacle")
                };
                return error(at("x0"), format!("{what} `{}` (psi_{l} = {:.4})", o.name, psi[l]));
            }
            debug_assert!(!matches!(barrier.role(), BarrierRole::BetweenAgents { .. }));
            uses.push(BarrierUse {
                neighbour: None,
                label: o.name.clone(),
                barrier,
                params: bparams.to_vec(),
                phi: gains,
            });
        }
        Ok(uses)
    }
}

/// A symmetric positive definite weight (identity when not given).
fn weight(place: Place, given: Option<&WeightInput>, names: &[&str]) -> Result<Weight> {
    let n = names.len();
    let matrix = match given {
        None => return Ok(Weight::identity(n)),
        Some(WeightInput::Diagonal(d)) => {
            DMatrix::from_diagonal(&DVector::from_vec(values(place.clone(), d, names, false)?))
        }
        Some(WeightInput::Full(m)) => matrix(place.clone(), m, n, n)?,
    };
    if (&matrix - matrix.transpose()).amax() > 1e-12 * (1.0 + matrix.amax()) {
        return error(place, "must be symmetric");
    }
    Weight::new(matrix).or_else(|_| error(place, "must be positive definite"))
}

/// A finite `rows x cols` matrix.
fn matrix(place: Place, m: &DMatrix<f64>, rows: usize, cols: usize) -> Result<DMatrix<f64>> {
    if m.shape() != (rows, cols) {
        return error(
            place,
            format!("expected a {rows} x {cols} matrix, found {} x {}", m.nrows(), m.ncols()),
        );
    }
    if m.iter().any(|x| !x.is_finite()) {
        return error(place, "every entry must be finite");
    }
    Ok(m.clone())
}
