//! Leaders, edges and obstacles of a scenario, in the builder's types; an
//! obstacle's barrier is found by name for every model that avoids it.

use super::schema::{AgentSpec, EdgeSpec, LeaderSpec, Scenario};
use super::{Context, Result};
use dsmpc_runtime::{EdgeBuilder, Leader, ObstacleBuilder, Reference};
use toml::Spanned;

pub(super) fn edge(e: &EdgeSpec) -> EdgeBuilder {
    EdgeBuilder {
        from: e.from.get_ref().clone(),
        to: e.to.get_ref().clone(),
        weight: e.weight.as_ref().map_or(1.0, |w| *w.get_ref()),
        offset: e.offset.get_ref().clone(),
    }
}

impl Context<'_> {
    pub(super) fn leader(&self, l: &Spanned<LeaderSpec>) -> Result<Leader> {
        let spec = l.get_ref();
        let name = spec.name.get_ref().clone();
        let reference = match (&spec.state, &spec.waypoints) {
            (Some(s), None) => Reference::Constant(s.get_ref().clone()),
            (None, Some(w)) => Reference::Waypoints(w.get_ref().iter().map(|p| (p.t, p.state.clone())).collect()),
            _ => {
                return self.error(
                    l.span(),
                    format!("leader `{name}`, field `state`"),
                    "give either `state` (constant) or `waypoints`, not both",
                )
            }
        };
        Ok(Leader { name, reference })
    }

    /// Each obstacle with its barrier for every model of the agents; a model
    /// of an agent that avoids it must have one.
    pub(super) fn obstacles(&self, spec: &Scenario, defaults: &AgentSpec) -> Result<Vec<ObstacleBuilder>> {
        let mut out = Vec::new();
        for o in &spec.obstacles {
            let o = o.get_ref();
            let name = o.name.get_ref();
            let params: Vec<(String, f64)> = o.params.get_ref().iter().map(|(k, v)| (k.clone(), *v)).collect();
            let mut barriers = Vec::new();
            for a in spec.agents.get_ref() {
                let a = a.get_ref();
                let Some(model) = a
                    .model
                    .as_ref()
                    .or(defaults.model.as_ref())
                    .and_then(|m| self.catalog.model(m.get_ref()))
                else {
                    continue;
                };
                if barriers
                    .iter()
                    .any(|(b, _): &(&dyn dsmpc_runtime::SafetyBarrier, _)| b.model_id() == model.id())
                {
                    continue;
                }
                let avoids = a
                    .avoid
                    .as_ref()
                    .or(defaults.avoid.as_ref())
                    .is_none_or(|v| v.get_ref().contains(name));
                match self.catalog.barrier(model, o.barrier.get_ref()) {
                    Some(b) => barriers.push((b, params.clone())),
                    None if avoids => {
                        return self.error(
                            o.barrier.span(),
                            format!("obstacle `{name}`, field `barrier`"),
                            format!("model `{}` has no barrier `{}`", model.name(), o.barrier.get_ref()),
                        )
                    }
                    None => {}
                }
            }
            out.push(ObstacleBuilder {
                name: name.clone(),
                barriers,
            });
        }
        Ok(out)
    }
}
