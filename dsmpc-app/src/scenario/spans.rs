//! Where in the file a [`Place`] of the builder's errors is: the value of
//! the field, from the agent's own table or else from `[defaults]`.

use super::schema::{AgentSpec, Scenario};
use dsmpc_runtime::Place;
use std::ops::Range;
use toml::Spanned;

fn span<T>(v: &Option<Spanned<T>>) -> Option<Range<usize>> {
    v.as_ref().map(Spanned::span)
}

/// The span of an agent table's field.
fn agent_field(a: &AgentSpec, field: &str) -> Option<Range<usize>> {
    match field {
        "name" => span(&a.name),
        "x0" => span(&a.x0),
        "model" | "lyapunov" => span(&a.model),
        "params" => span(&a.params),
        "state_min" => span(&a.state_min),
        "state_max" => span(&a.state_max),
        "input_min" => span(&a.input_min),
        "input_max" => span(&a.input_max),
        "q" => span(&a.q),
        "r" => span(&a.r),
        "k" => span(&a.k),
        "phi" => span(&a.phi),
        "phi_of" => span(&a.phi_of),
        "avoid" => span(&a.avoid),
        f if f.starts_with("plant") => span(&a.plant),
        _ => None,
    }
}

impl Scenario {
    /// The span of the value `place` names (the whole file when none).
    pub(super) fn span_of(&self, place: &Place) -> Range<usize> {
        let found = match place {
            Place::Problem("delta") => Some(self.delta.span()),
            Place::Problem("steps") => Some(self.steps.span()),
            Place::Problem("agents") => Some(self.agents.span()),
            Place::Problem(field) => {
                let c = self.controller.get_ref();
                match *field {
                    "controller.tp" => Some(c.tp.span()),
                    "controller.gamma" => Some(c.gamma.span()),
                    "controller.lambda" => Some(c.lambda.span()),
                    _ => None,
                }
            }
            Place::Agent { index, field, .. } => self.agents.get_ref().get(*index).map(|a| {
                let defaults = self.defaults.as_ref().map(|d| d.get_ref());
                (agent_field(a.get_ref(), field))
                    .or_else(|| defaults.and_then(|d| agent_field(d, field)))
                    .unwrap_or(a.span())
            }),
            Place::Leader { index, field, .. } => self.leaders.get(*index).map(|l| match *field {
                "name" => l.get_ref().name.span(),
                _ => l.span(),
            }),
            Place::Edge { index, field, .. } => self.edges.get(*index).map(|e| {
                let spec = e.get_ref();
                match *field {
                    "from" => spec.from.span(),
                    "to" => spec.to.span(),
                    "weight" => span(&spec.weight).unwrap_or(e.span()),
                    "offset" => spec.offset.span(),
                    _ => e.span(),
                }
            }),
            Place::Obstacle { index, field, .. } => self.obstacles.get(*index).map(|o| {
                let spec = o.get_ref();
                match *field {
                    "name" => spec.name.span(),
                    "barrier" => spec.barrier.span(),
                    _ => spec.params.span(),
                }
            }),
            Place::Avoidance(field) => self.avoidance.as_ref().map(|a| {
                let spec = a.get_ref();
                match *field {
                    "distance" => spec.distance.span(),
                    "phi" => spec.phi.span(),
                    "barrier" => span(&spec.barrier).unwrap_or(a.span()),
                    "margin" => span(&spec.margin).unwrap_or(a.span()),
                    "encounters" => span(&spec.encounters).unwrap_or(a.span()),
                    _ => a.span(),
                }
            }),
        };
        found.unwrap_or(0..0)
    }
}
