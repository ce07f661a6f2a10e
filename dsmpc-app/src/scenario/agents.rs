//! An agent of a scenario: its model and parameters, bounds, weights, gain
//! and obstacle barriers.

use super::schema::{AgentSpec, MatrixSpec, ObstacleSpec, PhiSpec};
use super::{Context, Result};
use dsmpc_runtime::{Agent, BarrierUse, SafetyBarrier, VehicleModel, Weight};
use std::collections::BTreeMap;
use toml::Spanned;

impl Context<'_> {
    pub(super) fn agent(
        &self,
        spanned: &Spanned<AgentSpec>,
        defaults: &AgentSpec,
        delta: f64,
        obstacles: &[Spanned<ObstacleSpec>],
    ) -> Result<Agent> {
        let a = spanned.get_ref();
        let Some(name) = &a.name else {
            return self.error(spanned.span(), "agents.name", "every agent needs a `name`");
        };
        let who = |field: &str| format!("agent `{}`, field `{field}`", name.get_ref());
        let pick = |own: &Option<Spanned<Vec<f64>>>, default: &Option<Spanned<Vec<f64>>>| {
            own.clone().or_else(|| default.clone())
        };
        let model_name = a.model.clone().or_else(|| defaults.model.clone());
        let Some(model_name) = model_name else {
            return self.error(spanned.span(), who("model"), "no model given (here or in `[defaults]`)");
        };
        let Some(model) = self.catalog.model(model_name.get_ref()) else {
            let known = self
                .catalog
                .models()
                .iter()
                .map(|m| m.name())
                .collect::<Vec<_>>()
                .join(", ");
            return self.error(
                model_name.span(),
                who("model"),
                format!("unknown model `{}`; built-in models: {known}", model_name.get_ref()),
            );
        };
        let states = model.state_names();
        let inputs = model.input_names();
        if !(states.contains(&"px") && states.contains(&"py")) {
            return self.error(
                model_name.span(),
                who("model"),
                format!(
                    "model `{}` has no position states `px` and `py`, which the metrics and figures need",
                    model.name()
                ),
            );
        }

        let params = self.model_params(a, defaults, model, delta, &who("params"), spanned.span())?;
        let Some(x0) = &a.x0 else {
            return self.error(spanned.span(), who("x0"), "every agent needs its initial state `x0`");
        };
        let x0 = self.vector(x0, &who("x0"), states)?;
        // Inputs stay bounded: the trust region and the guard's reach need their box.
        let bound = |own, default, field: &str, names: &[&str], state: bool| -> Result<Vec<f64>> {
            match pick(own, default) {
                Some(v) if state => self.state_bound(&v, &who(field), names),
                Some(v) => self.vector(&v, &who(field), names),
                None => self.error(spanned.span(), who(field), "missing (give it here or in `[defaults]`)"),
            }
        };
        let x_min = bound(&a.state_min, &defaults.state_min, "state_min", states, true)?;
        let x_max = bound(&a.state_max, &defaults.state_max, "state_max", states, true)?;
        let u_min = bound(&a.input_min, &defaults.input_min, "input_min", inputs, false)?;
        let u_max = bound(&a.input_max, &defaults.input_max, "input_max", inputs, false)?;
        for (lo, hi, names, field) in [
            (&x_min, &x_max, states, "state_min"),
            (&u_min, &u_max, inputs, "input_min"),
        ] {
            if let Some(i) = (0..lo.len()).find(|&i| lo[i] >= hi[i]) {
                return self.error(
                    spanned.span(),
                    who(field),
                    format!(
                        "lower bound of `{}` ({}) is not below its upper bound ({})",
                        names[i], lo[i], hi[i]
                    ),
                );
            }
        }
        if let Some(i) = (0..x0.len()).find(|&i| x0[i] < x_min[i] || x0[i] > x_max[i]) {
            let span = a.x0.as_ref().map_or(spanned.span(), |x| x.span());
            return self.error(
                span,
                who("x0"),
                format!(
                    "starts outside the state bounds: {} = {} not in [{}, {}]",
                    states[i], x0[i], x_min[i], x_max[i]
                ),
            );
        }
        let weight =
            |own: &Option<Spanned<MatrixSpec>>, default: &Option<Spanned<MatrixSpec>>, field: &str, names: &[&str]| {
                match own.clone().or_else(|| default.clone()) {
                    Some(m) => self.weight(&m, &who(field), names),
                    None => Ok(Weight::identity(names.len())),
                }
            };
        let q = weight(&a.q, &defaults.q, "q", states)?;
        let r = weight(&a.r, &defaults.r, "r", inputs)?;
        let k = match a.k.clone().or_else(|| defaults.k.clone()) {
            Some(k) => self.matrix(&k, &who("k"), inputs.len(), states.len())?,
            None => {
                return self.error(
                    spanned.span(),
                    who("k"),
                    "missing consensus gain `k` (nu x nx), here or in `[defaults]`",
                )
            }
        };
        let Some(lyapunov) = self.catalog.lyapunov(model.name()) else {
            return self.error(
                model_name.span(),
                who("model"),
                format!("model `{}` has no formation Lyapunov function", model.name()),
            );
        };
        let phi = a.phi.clone().or_else(|| defaults.phi.clone());
        let avoid = a.avoid.clone().or_else(|| defaults.avoid.clone());
        let barriers = self.agent_barriers(
            model,
            &x0,
            &params,
            phi.as_ref(),
            avoid.as_ref(),
            obstacles,
            &who,
            (spanned.span(), a.x0.as_ref().map_or(spanned.span(), |x| x.span())),
        )?;
        Ok(Agent {
            name: name.get_ref().clone(),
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
            lyapunov,
            lyapunov_params: Vec::new(),
            barriers,
        })
    }

    pub(super) fn model_params(
        &self,
        a: &AgentSpec,
        defaults: &AgentSpec,
        model: &dyn VehicleModel,
        delta: f64,
        field: &str,
        span: std::ops::Range<usize>,
    ) -> Result<Vec<f64>> {
        let mut given: BTreeMap<String, f64> = BTreeMap::new();
        let mut span = span;
        for p in [&defaults.params, &a.params].into_iter().flatten() {
            span = p.span();
            given.extend(p.get_ref().iter().map(|(k, v)| (k.clone(), *v)));
        }
        if model.param_names().contains(&"delta") {
            match given.get("delta") {
                Some(&d) if d != delta => {
                    return self.error(
                        span,
                        field,
                        format!("`delta = {d}` differs from the scenario's sampling time {delta}"),
                    )
                }
                _ => {
                    given.insert("delta".into(), delta);
                }
            }
        }
        if let Some(unknown) = given.keys().find(|k| !model.param_names().contains(&k.as_str())) {
            return self.error(
                span,
                field,
                format!(
                    "unknown parameter `{unknown}` of model `{}` (parameters: {})",
                    model.name(),
                    model.param_names().join(", ")
                ),
            );
        }
        model
            .param_names()
            .iter()
            .map(|&n| match given.get(n) {
                Some(v) if v.is_finite() => Ok(*v),
                Some(v) => self.error(span.clone(), field, format!("`{n}` must be finite, found {v}")),
                None => self.error(
                    span.clone(),
                    field,
                    format!("missing parameter `{n}` of model `{}`", model.name()),
                ),
            })
            .collect()
    }

    #[allow(clippy::too_many_arguments)]
    pub(super) fn agent_barriers(
        &self,
        model: &'static dyn VehicleModel,
        x0: &[f64],
        params: &[f64],
        phi: Option<&Spanned<PhiSpec>>,
        avoid: Option<&Spanned<Vec<String>>>,
        obstacles: &[Spanned<ObstacleSpec>],
        who: &dyn Fn(&str) -> String,
        (agent_span, x0_span): (std::ops::Range<usize>, std::ops::Range<usize>),
    ) -> Result<Vec<BarrierUse>> {
        if let Some(avoid) = avoid {
            if let Some(name) = avoid
                .get_ref()
                .iter()
                .find(|n| !obstacles.iter().any(|o| o.get_ref().name.get_ref() == *n))
            {
                return self.error(avoid.span(), who("avoid"), format!("unknown obstacle `{name}`"));
            }
        }
        let mut uses = Vec::new();
        for o in obstacles {
            let o = o.get_ref();
            if avoid.is_some_and(|a| !a.get_ref().contains(o.name.get_ref())) {
                continue;
            }
            let Some(barrier) = self.catalog.barrier(model.name(), o.barrier.get_ref()) else {
                return self.error(
                    o.barrier.span(),
                    format!("obstacle `{}`, field `barrier`", o.name.get_ref()),
                    format!("model `{}` has no barrier `{}`", model.name(), o.barrier.get_ref()),
                );
            };
            let m = barrier.relative_degree();
            let phi_span = phi.map_or(agent_span.clone(), |p| p.span());
            let gains = match phi.map(|p| (p.span(), p.get_ref().clone())) {
                None => {
                    return self.error(
                        agent_span.clone(),
                        who("phi"),
                        "missing class-K gain `phi` (here or in `[defaults]`)",
                    )
                }
                Some((_, PhiSpec::Same(v))) => vec![v; m],
                Some((span, PhiSpec::PerLevel(v))) if v.len() != m => {
                    return self.error(
                        span,
                        who("phi"),
                        format!(
                            "barrier `{}` has relative degree {m}: give one phi or {m} values, found {}",
                            barrier.name(),
                            v.len()
                        ),
                    )
                }
                Some((_, PhiSpec::PerLevel(v))) => v,
            };
            if let Some(bad) = gains.iter().find(|p| !(**p > 0.0 && **p <= 1.0)) {
                return self.error(
                    phi_span,
                    who("phi"),
                    format!("every phi must be in (0, 1], found {bad}"),
                );
            }
            let bparams = self.barrier_params(o, barrier)?;
            let mut psi = vec![0.0; m + 1];
            barrier.psi(x0, &vec![0.0; model.nu()], params, &bparams, &gains, &mut psi);
            if let Some(l) = (0..m).find(|&l| psi[l] < 0.0) {
                let what = if l == 0 {
                    "starts inside obstacle".to_string()
                } else {
                    format!("starts outside the safe set C^{l} of obstacle")
                };
                return self.error(
                    x0_span.clone(),
                    who("x0"),
                    format!("{what} `{}` (psi_{l} = {:.4})", o.name.get_ref(), psi[l]),
                );
            }
            uses.push(BarrierUse {
                neighbour: None,
                label: o.name.get_ref().clone(),
                barrier,
                params: bparams,
                phi: gains,
            });
        }
        Ok(uses)
    }

    pub(super) fn barrier_params(&self, o: &ObstacleSpec, barrier: &dyn SafetyBarrier) -> Result<Vec<f64>> {
        let field = format!("obstacle `{}`, field `params`", o.name.get_ref());
        let given = o.params.get_ref();
        if let Some(unknown) = given.keys().find(|k| !barrier.param_names().contains(&k.as_str())) {
            return self.error(
                o.params.span(),
                field,
                format!(
                    "unknown parameter `{unknown}` of barrier `{}` (parameters: {})",
                    barrier.name(),
                    barrier.param_names().join(", ")
                ),
            );
        }
        barrier
            .param_names()
            .iter()
            .map(|&n| match given.get(n) {
                Some(v) if v.is_finite() => Ok(*v),
                Some(v) => self.error(o.params.span(), &field, format!("`{n}` must be finite, found {v}")),
                None => self.error(
                    o.params.span(),
                    &field,
                    format!("missing parameter `{n}` of barrier `{}`", barrier.name()),
                ),
            })
            .collect()
    }
}
