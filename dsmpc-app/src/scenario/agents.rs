//! An agent of a scenario as an [`AgentBuilder`]: its model and Lyapunov
//! function found by name, `[defaults]` filling what it leaves out.

use super::schema::{AgentSpec, PhiSpec, PlantSpec};
use super::{Context, Result};
use dsmpc_runtime::{AgentBuilder, DisturbanceKind, Phi, PlantBuilder};
use toml::Spanned;

impl Context<'_> {
    pub(super) fn agent(&self, spanned: &Spanned<AgentSpec>, defaults: &AgentSpec) -> Result<AgentBuilder> {
        let a = spanned.get_ref();
        let Some(name) = &a.name else {
            return self.error(spanned.span(), "agents.name", "every agent needs a `name`");
        };
        let field = |f: &str| format!("agent `{}`, field `{f}`", name.get_ref());
        let Some(model_name) = a.model.as_ref().or(defaults.model.as_ref()) else {
            return self.error(
                spanned.span(),
                field("model"),
                "no model given (here or in `[defaults]`)",
            );
        };
        let Some(model) = self.catalog.model(model_name.get_ref()) else {
            if let Some(message) = self.catalog.ambiguity(model_name.get_ref()) {
                return self.error(model_name.span(), field("model"), message);
            }
            let known: Vec<&str> = self.catalog.models().iter().map(|m| m.name()).collect();
            return self.error(
                model_name.span(),
                field("model"),
                format!(
                    "unknown model `{}`; built-in models: {}",
                    model_name.get_ref(),
                    known.join(", ")
                ),
            );
        };
        let mut agent = AgentBuilder::new(name.get_ref().clone(), model);
        for p in [&defaults.params, &a.params].into_iter().flatten() {
            agent.params.extend(p.get_ref().iter().map(|(k, v)| (k.clone(), *v)));
        }
        let vector = |own: &Option<Spanned<Vec<f64>>>, default: &Option<Spanned<Vec<f64>>>| {
            own.as_ref().or(default.as_ref()).map(|v| v.get_ref().clone())
        };
        agent.x0 = a.x0.as_ref().map(|x| x.get_ref().clone());
        agent.state_min = vector(&a.state_min, &defaults.state_min);
        agent.state_max = vector(&a.state_max, &defaults.state_max);
        agent.input_min = vector(&a.input_min, &defaults.input_min);
        agent.input_max = vector(&a.input_max, &defaults.input_max);
        if let Some(q) = a.q.as_ref().or(defaults.q.as_ref()) {
            agent.q = Some(self.weight(q, &field("q"))?);
        }
        if let Some(r) = a.r.as_ref().or(defaults.r.as_ref()) {
            agent.r = Some(self.weight(r, &field("r"))?);
        }
        if let Some(k) = a.k.as_ref().or(defaults.k.as_ref()) {
            agent.k = Some(self.matrix(k, &field("k"))?);
        }
        agent.lyapunov = self.catalog.lyapunov(model).map(|l| (l, Vec::new()));
        let phi = |p: &PhiSpec| match p {
            PhiSpec::Same(v) => Phi::Same(*v),
            PhiSpec::PerLevel(v) => Phi::PerLevel(v.clone()),
        };
        agent.phi = a.phi.as_ref().or(defaults.phi.as_ref()).map(|p| phi(p.get_ref()));
        agent.phi_of = (a.phi_of.as_ref().or(defaults.phi_of.as_ref())).map_or(Vec::new(), |m| {
            m.get_ref().iter().map(|(o, p)| (o.clone(), phi(p))).collect()
        });
        agent.avoid = a
            .avoid
            .as_ref()
            .or(defaults.avoid.as_ref())
            .map(|v| v.get_ref().clone());
        let plants = [&a.plant, &defaults.plant].map(|p| p.as_ref());
        if let Some(span) = plants.iter().flatten().next().map(|p| p.span()) {
            let [own, default] = plants.map(|p| p.map(|p| p.get_ref().clone()).unwrap_or_default());
            agent.plant = Some(self.plant(&own.over(&default), span, &field("plant"))?);
        }
        Ok(agent)
    }

    /// A plant table as the builder's; the builder checks the values.
    fn plant(&self, spec: &PlantSpec, span: std::ops::Range<usize>, field: &str) -> Result<PlantBuilder> {
        let kind = match spec.disturbance_kind.as_deref().map(DisturbanceKind::parse) {
            None => DisturbanceKind::default(),
            Some(Some(kind)) => kind,
            Some(None) => {
                let message = "`disturbance_kind` is `uniform` or `bias`";
                return self.error(span, field, message);
            }
        };
        let count = |v: Option<i64>, what: &str| match v {
            None => Ok(0),
            Some(v) if v >= 0 => Ok(v as u64),
            Some(v) => self.error(span.clone(), field, format!("`{what}` must be >= 0, found {v}")),
        };
        Ok(PlantBuilder {
            params: spec.params.iter().flatten().map(|(k, v)| (k.clone(), *v)).collect(),
            input_gain: spec.input_gain.clone(),
            disturbance: spec.disturbance.clone(),
            disturbance_kind: kind,
            excess: spec.excess,
            noise: spec.noise.clone(),
            lag: spec.lag.unwrap_or(0.0),
            delay: usize::try_from(count(spec.delay, "delay")?).unwrap_or(usize::MAX),
            seed: count(spec.seed, "seed")?,
        })
    }
}
