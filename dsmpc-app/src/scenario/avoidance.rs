//! Inter-agent avoidance of a scenario: an `agent_distance` barrier for both
//! agents of every edge between agents, and the check that no pair is bound
//! to collide before its inputs can act.

use super::schema::AvoidanceSpec;
use super::{Context, Result};
use dsmpc_runtime::{Agent, BarrierUse, Edge, Neighbour, Node};
use toml::Spanned;

impl Context<'_> {
    /// Adds an `agent_distance` barrier, fed at every stage with the other
    /// agent's position, to both agents of every edge between agents.
    pub(super) fn avoidance(
        &self,
        spec: &Spanned<AvoidanceSpec>,
        agents: &mut [Agent],
        edges: &[Edge],
        tp: usize,
    ) -> Result<()> {
        let a = spec.get_ref();
        let distance = self.finite(&a.distance, "avoidance.distance")?;
        if distance <= 0.0 {
            return self.error(
                a.distance.span(),
                "avoidance.distance",
                format!("must be positive, found {distance}"),
            );
        }
        let phi = self.finite(&a.phi, "avoidance.phi")?;
        if !(phi > 0.0 && phi <= 1.0) {
            return self.error(a.phi.span(), "avoidance.phi", format!("must be in (0, 1], found {phi}"));
        }
        for i in 0..agents.len() {
            let model = agents[i].model;
            let Some(barrier) = self.catalog.barrier(model.name(), "agent_distance") else {
                return self.error(
                    spec.span(),
                    "avoidance",
                    format!("model `{}` has no barrier `agent_distance`", model.name()),
                );
            };
            if barrier.relative_degree() > tp {
                return self.error(
                    spec.span(),
                    "avoidance",
                    format!(
                        "the inter-agent guard of model `{}` constrains stage {} of the horizon, but tp is {tp}: use tp >= {}",
                        model.name(),
                        barrier.relative_degree(),
                        barrier.relative_degree()
                    ),
                );
            }
            let position = agents[i].position_indices();
            // Avoid every agent joined by an edge in either direction: both
            // ends of a pair take part, the in-edges' sources first (their
            // estimates are targets already), then the agents i only avoids.
            let mut others: Vec<usize> = edges
                .iter()
                .filter(|e| e.to == i)
                .filter_map(|e| match e.from {
                    Node::Agent(j) => Some(j),
                    Node::Leader(_) => None,
                })
                .collect();
            let in_degree = edges.iter().filter(|e| e.to == i).count();
            let slots: Vec<usize> = edges
                .iter()
                .filter(|e| e.to == i)
                .enumerate()
                .filter_map(|(k, e)| matches!(e.from, Node::Agent(_)).then_some(k))
                .collect();
            let mut pairs: Vec<(usize, usize)> = others.iter().copied().zip(slots).collect();
            let mut extra = 0;
            for e in edges {
                if e.from == Node::Agent(i) && !others.contains(&e.to) {
                    others.push(e.to);
                    pairs.push((e.to, in_degree + extra));
                    extra += 1;
                }
            }
            for (j, slot) in pairs {
                // The other's position is filled in at every stage; its psi
                // chain follows the other's estimate (`moving_chain.rs`), and
                // the guard (`guard.rs`) covers where it really goes.
                let mut params = vec![0.0; position.len()];
                params.push(distance);
                let m_j = self
                    .catalog
                    .barrier(agents[j].model.name(), "agent_distance")
                    .map_or(1, |b| b.relative_degree());
                if let Some((k, gap)) = early_gap(&agents[i], barrier.relative_degree(), &agents[j], m_j, distance) {
                    let (ni, nj) = (&agents[i].name, &agents[j].name);
                    let message = if k == 0 {
                        format!("agents `{ni}` and `{nj}` start {gap:.3} apart, closer than {distance}")
                    } else {
                        format!("agents `{ni}` and `{nj}` will be {gap:.3} apart at step {k} whatever their inputs, closer than {distance}")
                    };
                    return self.error(a.distance.span(), "avoidance.distance", message);
                }
                let label = format!("agent_{}", agents[j].name);
                let phi = vec![phi; barrier.relative_degree()];
                agents[i].barriers.push(BarrierUse {
                    label,
                    barrier,
                    params,
                    phi,
                    neighbour: Some(Neighbour {
                        agent: j,
                        slot,
                        distance,
                    }),
                });
            }
        }
        Ok(())
    }
}

/// The first step k, with the gap, at which agents a and b (position
/// relative degrees m_a, m_b) are closer than `distance`, among the steps
/// k < min(m_a, m_b) that their inputs cannot change any more: no controller
/// can avoid those, and the inter-agent guards cover every later step.
fn early_gap(a: &Agent, m_a: usize, b: &Agent, m_b: usize, distance: f64) -> Option<(usize, f64)> {
    let position = a.position_indices();
    let (mut xa, mut xb) = (a.x0.clone(), b.x0.clone());
    for k in 0..m_a.min(m_b) {
        let gap = position.iter().map(|&p| (xa[p] - xb[p]).powi(2)).sum::<f64>().sqrt();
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
