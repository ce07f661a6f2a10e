//! Inter-agent avoidance of a scenario: each model's inter-agent barrier,
//! named by `barrier` or found by its declared role.

use super::schema::AvoidanceSpec;
use super::{Context, Result};
use dsmpc_runtime::{AgentBuilder, AvoidanceBuilder, BarrierRole, SafetyBarrier, ENCOUNTER_SLOTS};
use toml::Spanned;

impl Context<'_> {
    pub(super) fn avoidance(&self, spec: &Spanned<AvoidanceSpec>, agents: &[AgentBuilder]) -> Result<AvoidanceBuilder> {
        let a = spec.get_ref();
        let mut barriers: Vec<&'static dyn SafetyBarrier> = Vec::new();
        for agent in agents {
            let model = agent.model.name();
            if barriers.iter().any(|b| b.model_id() == agent.model.id()) {
                continue;
            }
            let barrier = match &a.barrier {
                Some(name) => match self.catalog.barrier(agent.model, name.get_ref()) {
                    Some(b) => b,
                    None => {
                        return self.error(
                            name.span(),
                            "avoidance.barrier",
                            format!("model `{model}` has no barrier `{}`", name.get_ref()),
                        )
                    }
                },
                None => {
                    let between: Vec<_> = (self.catalog.barriers_of(agent.model))
                        .filter(|b| matches!(b.role(), BarrierRole::BetweenAgents { .. }))
                        .collect();
                    match between[..] {
                        [b] => b,
                        [] => {
                            return self.error(
                                spec.span(),
                                "avoidance",
                                format!(
                                    "model `{model}` has no inter-agent barrier (one declared `between_agents(..)`)"
                                ),
                            )
                        }
                        _ => {
                            let names: Vec<&str> = between.iter().map(|b| b.name()).collect();
                            return self.error(
                                spec.span(),
                                "avoidance",
                                format!(
                                    "model `{model}` has several inter-agent barriers ({}): name one with `barrier = \"..\"`",
                                    names.join(", ")
                                ),
                            );
                        }
                    }
                }
            };
            barriers.push(barrier);
        }
        let encounter_slots = match &a.encounters {
            None => ENCOUNTER_SLOTS,
            Some(n) => match usize::try_from(*n.get_ref()) {
                Ok(n) => n,
                Err(_) => {
                    return self.error(
                        n.span(),
                        "avoidance.encounters",
                        format!("must be >= 0, found {}", n.get_ref()),
                    )
                }
            },
        };
        Ok(AvoidanceBuilder {
            distance: *a.distance.get_ref(),
            phi: *a.phi.get_ref(),
            barriers,
            margin: a.margin.as_ref().map_or(0.0, |m| *m.get_ref()),
            encounter_slots,
        })
    }
}
