//! Inter-agent avoidance: an inter-agent barrier for both agents of every
//! edge between agents, encounter slots for the others
//! (`docs/method.md#encounters`), and the check that no pair is bound to
//! collide before its inputs can act.

use super::checks::{error, Result};
use super::error::Place;
use super::obstacles::describe;
use crate::declarations::{BarrierRole, SafetyBarrier};
use crate::problem::{Agent, BarrierUse, Edge, Encounters, Neighbour, Node};
use crate::proximity::{Bounds, Grid};

/// Encounter slots per agent unless the scenario says otherwise: the others
/// it can keep its distance from in one plan besides its formation
/// neighbours (more near at once are checked after its solve only).
pub const ENCOUNTER_SLOTS: usize = 4;

/// At most this many encounter slots per agent: each adds Tp rows and a
/// backup row per segment to its program.
pub const MAX_ENCOUNTER_SLOTS: usize = 32;

/// The distance agents joined by an edge keep, the class-K gain of every
/// level, and the inter-agent barrier of each model (declared
/// `between_agents(other = [..], distance = d)`).
#[derive(Clone)]
pub struct AvoidanceBuilder {
    /// The distance to keep, positive.
    pub distance: f64,
    /// Class-K gain in (0, 1].
    pub phi: f64,
    /// One inter-agent barrier per model of the agents.
    pub barriers: Vec<&'static dyn SafetyBarrier>,
    /// How much farther apart than `distance` the plans keep the agents, >= 0
    /// (the psi chains' distance is `distance + margin`; the guards keep
    /// `distance`). The guard keeps the distance against everything the
    /// other agent can do, and plans that only keep the distance from the
    /// others' estimates leave it no room once those deviate: a margin
    /// keeps room for it (`docs/method.md#avoidance-margin`; its effect on
    /// the battery: `docs/reliability.md#battery`).
    pub margin: f64,
    /// Encounter slots per agent (`docs/method.md#encounters`): how many
    /// agents not joined to it by an edge constrain one plan; 0 leaves
    /// avoidance to formation neighbours.
    pub encounter_slots: usize,
}

/// The horizon must reach the stage each inter-agent guard constrains.
pub(super) fn check_horizon(tp: usize, agents: &[Agent]) -> Result<()> {
    let avoiding = agents
        .iter()
        .flat_map(|a| a.barriers.iter().filter(|b| b.neighbour.is_some()));
    match avoiding.map(|b| b.barrier).find(|b| b.relative_degree() > tp) {
        Some(b) => error(
            Place::Avoidance(""),
            format!(
                "the inter-agent guard of model `{}` constrains stage {m} of the horizon, but tp is {tp}: use tp >= {m}",
                b.model_name(),
                m = b.relative_degree(),
            ),
        ),
        None => Ok(()),
    }
}

impl AvoidanceBuilder {
    /// The inter-agent barrier of `agent`'s model, checked against its role.
    fn barrier_for(&self, agent: &Agent) -> Result<&'static dyn SafetyBarrier> {
        let model = agent.model;
        let Some(&barrier) = self.barriers.iter().find(|b| b.model_id() == model.id()) else {
            let mut message = format!(
                "no inter-agent barrier for model `{}` (agent `{}`)",
                model.name(),
                agent.name
            );
            if let Some(b) = self.barriers.iter().find(|b| b.model_name() == model.name()) {
                message += &format!(" ({} is declared for another model of that name)", describe(*b));
            }
            return error(Place::Avoidance("barrier"), message);
        };
        let names = barrier.param_names();
        let BarrierRole::BetweenAgents { other, .. } = barrier.role() else {
            return error(
                Place::Avoidance("barrier"),
                format!(
                    "{} is not an inter-agent barrier: declare it with \
                     `between_agents(other = [..], distance = d)` after `model = ..`",
                    describe(barrier)
                ),
            );
        };
        let position: Vec<&str> = model.position().iter().map(|&k| model.state_names()[k]).collect();
        if other.len() != position.len() || names.len() != other.len() + 1 {
            let other: Vec<&str> = other.iter().map(|&k| names[k]).collect();
            return error(
                Place::Avoidance("barrier"),
                format!(
                    "{} takes parameters ({}): expected the other agent's position, one per position \
                     state ({}), and the distance; its `other` is ({})",
                    describe(barrier),
                    names.join(", "),
                    position.join(", "),
                    other.join(", ")
                ),
            );
        }
        Ok(barrier)
    }

    /// Adds an inter-agent barrier, fed at every stage with the other
    /// agent's position, to both agents of every edge between agents.
    pub(super) fn add_to(&self, agents: &mut [Agent], edges: &[Edge], tp: usize) -> Result<()> {
        let distance = self.distance;
        if !(distance.is_finite() && distance > 0.0) {
            return error(
                Place::Avoidance("distance"),
                format!("must be positive, found {distance}"),
            );
        }
        if !(self.phi > 0.0 && self.phi <= 1.0) {
            return error(
                Place::Avoidance("phi"),
                format!("must be in (0, 1], found {}", self.phi),
            );
        }
        if !(self.margin.is_finite() && self.margin >= 0.0) {
            return error(
                Place::Avoidance("margin"),
                format!("must be finite and >= 0, found {}", self.margin),
            );
        }
        if self.encounter_slots > MAX_ENCOUNTER_SLOTS {
            return error(
                Place::Avoidance("encounters"),
                format!(
                    "at most {MAX_ENCOUNTER_SLOTS} encounter slots per agent, found {}",
                    self.encounter_slots
                ),
            );
        }
        let barriers = agents.iter().map(|a| self.barrier_for(a)).collect::<Result<Vec<_>>>()?;
        for i in 0..agents.len() {
            let barrier = barriers[i];
            // Avoid every agent joined by an edge in either direction: both
            // ends of a pair take part, the in-edges' sources first (their
            // estimates are targets already, at their slot), then the agents
            // i only avoids.
            let into_i: Vec<&Edge> = edges.iter().filter(|e| e.to == i).collect();
            let mut pairs: Vec<(usize, usize)> = (into_i.iter().enumerate())
                .filter_map(|(slot, e)| match e.from {
                    Node::Agent(j) => Some((j, slot)),
                    Node::Leader(_) => None,
                })
                .collect();
            let mut next_slot = into_i.len();
            for e in edges.iter().filter(|e| e.from == Node::Agent(i)) {
                if !pairs.iter().any(|&(j, _)| j == e.to) {
                    pairs.push((e.to, next_slot));
                    next_slot += 1;
                }
            }
            for (j, slot) in pairs {
                let (pi, pj) = (agents[i].position_indices(), agents[j].position_indices());
                if pi != pj {
                    return error(
                        Place::Avoidance("barrier"),
                        format!(
                            "agents `{}` and `{}` avoid each other, but their models keep the position \
                             at different states ({pi:?} and {pj:?}); the guard reads both at the same ones",
                            agents[i].name, agents[j].name
                        ),
                    );
                }
                let m = (barrier.relative_degree(), barriers[j].relative_degree());
                if let Some((k, gap)) = early_gap(&agents[i], &agents[j], m.0.min(m.1), distance) {
                    let (ni, nj) = (&agents[i].name, &agents[j].name);
                    let message = if k == 0 {
                        format!("agents `{ni}` and `{nj}` start {gap:.3} apart, closer than {distance}")
                    } else {
                        format!("agents `{ni}` and `{nj}` will be {gap:.3} apart at step {k} whatever their inputs, closer than {distance}")
                    };
                    return error(Place::Avoidance("distance"), message);
                }
                // The other's position is filled in at every stage; its psi
                // chain follows the other's estimate (`moving_chain.rs`) at
                // the planning distance, and the guard (`program/guard.rs`)
                // covers where it really goes at `distance`.
                let neighbour = Neighbour {
                    agent: j,
                    slot,
                    distance,
                };
                let label = format!("agent_{}", agents[j].name);
                agents[i]
                    .barriers
                    .push(self.barrier_use(label, barrier, Some(neighbour)));
            }
        }
        if self.encounter_slots > 0 {
            for (agent, &barrier) in agents.iter_mut().zip(&barriers) {
                agent.encounters = Some(Encounters {
                    barrier: self.barrier_use("encounter".into(), barrier, None),
                    distance,
                    slots: self.encounter_slots,
                });
            }
            check_starts(agents, distance)?;
        }
        check_horizon(tp, agents)
    }

    /// Barrier `barrier` at the planning distance, toward `neighbour`.
    fn barrier_use(
        &self,
        label: String,
        barrier: &'static dyn SafetyBarrier,
        neighbour: Option<Neighbour>,
    ) -> BarrierUse {
        let mut params = vec![0.0; barrier.param_names().len()];
        if let BarrierRole::BetweenAgents { distance: d, .. } = barrier.role() {
            params[d] = self.distance + self.margin;
        }
        BarrierUse {
            label,
            barrier,
            params,
            phi: vec![self.phi; barrier.relative_degree()],
            neighbour,
        }
    }
}

/// No two agents whose positions have as many coordinates start closer
/// than `distance` (found on a grid, not by looking at all pairs).
fn check_starts(agents: &[Agent], distance: f64) -> Result<()> {
    let position = |a: &Agent| -> Vec<f64> { a.position_indices().iter().map(|&k| a.x0[k]).collect() };
    let boxes: Vec<Option<Bounds>> = agents
        .iter()
        .map(|a| Bounds::of(&position(a), a.position_indices().len()))
        .collect();
    let grid = Grid::new(boxes.clone(), distance);
    let mut found = Vec::new();
    for (i, b) in boxes.iter().enumerate() {
        let Some(b) = b else { continue };
        grid.near(&b.grown(distance), &mut found);
        let (p, a) = (position(&agents[i]), &agents[i]);
        for &j in found.iter().filter(|&&j| j > i) {
            let gap = (p.iter().zip(position(&agents[j])))
                .map(|(x, y)| (x - y).powi(2))
                .sum::<f64>()
                .sqrt();
            if gap < distance {
                let message = format!(
                    "agents `{}` and `{}` start {gap:.3} apart, closer than {distance}",
                    a.name, agents[j].name
                );
                return error(Place::Avoidance("distance"), message);
            }
        }
    }
    Ok(())
}

/// The first step k, with the gap, at which agents a and b are closer than
/// `distance`, among the steps k < `fixed` (the smaller of their barriers'
/// relative degrees) that their inputs cannot change any more: no controller
/// can avoid those, and the inter-agent guards cover every later step.
fn early_gap(a: &Agent, b: &Agent, fixed: usize, distance: f64) -> Option<(usize, f64)> {
    let position = a.position_indices();
    let (mut xa, mut xb) = (a.x0.clone(), b.x0.clone());
    for k in 0..fixed {
        let gap = (position.iter()).map(|&p| (xa[p] - xb[p]).powi(2)).sum::<f64>().sqrt();
        if gap < distance {
            return Some((k, gap));
        }
        for (x, agent) in [(&mut xa, a), (&mut xb, b)] {
            let mut next = vec![0.0; x.len()];
            agent.model.step(x, &agent.u_min, &agent.params, &mut next);
            *x = next;
        }
    }
    None
}
