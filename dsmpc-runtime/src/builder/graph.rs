//! Leaders and edges: references that make sense, a graph between known nodes.

use super::checks::{error, values, Result};
use super::error::Place;
use crate::problem::{Agent, Edge, Leader, Node, Reference};

/// Edge (from, to) by names: agent `to` receives from `from` (an agent or a
/// leader) with weight w_ij > 0 and offset d_ij (state-sized).
#[derive(Clone, Debug, PartialEq)]
pub struct EdgeBuilder {
    /// The sender j.
    pub from: String,
    /// The receiving agent i.
    pub to: String,
    /// w_ij.
    pub weight: f64,
    /// d_ij.
    pub offset: Vec<f64>,
}

pub(super) fn leader_place(index: usize, l: &Leader, field: &'static str) -> Place {
    Place::Leader {
        index,
        name: l.name.clone(),
        field,
    }
}

/// A finite reference; waypoints at least one, of one length, at increasing times.
pub(super) fn check_leader(index: usize, l: &Leader) -> Result<()> {
    match &l.reference {
        Reference::Constant(x) => match x.iter().find(|v| !v.is_finite()) {
            Some(v) => error(leader_place(index, l, "state"), format!("must be finite, found {v}")),
            None => Ok(()),
        },
        Reference::Waypoints(points) => {
            let at = || leader_place(index, l, "waypoints");
            let Some((_, first)) = points.first() else {
                return error(at(), "needs at least one waypoint");
            };
            let n = first.len();
            for (i, (t, x)) in points.iter().enumerate() {
                if !t.is_finite() || x.iter().any(|v| !v.is_finite()) || x.len() != n {
                    return error(
                        at(),
                        format!(
                            "waypoint {}: time and state must be finite, with {n} values each",
                            i + 1
                        ),
                    );
                }
                if i > 0 && *t <= points[i - 1].0 {
                    return error(at(), format!("waypoint {}: times must increase", i + 1));
                }
            }
            Ok(())
        }
    }
}

/// The edges, resolved to nodes and checked.
pub(super) fn edges(specs: &[EdgeBuilder], agents: &[Agent], leaders: &[Leader]) -> Result<Vec<Edge>> {
    let mut edges: Vec<Edge> = Vec::new();
    // By name (an agent's before a leader's of the same name), and the
    // pairs seen: swarms have thousands of edges.
    let mut nodes = std::collections::HashMap::new();
    let named = (agents.iter().enumerate()).map(|(i, a)| (a.name.as_str(), Node::Agent(i)));
    for (name, node) in (leaders.iter().enumerate())
        .map(|(l, x)| (x.name.as_str(), Node::Leader(l)))
        .chain(named)
    {
        nodes.insert(name, node);
    }
    let mut seen = std::collections::HashSet::new();
    for (index, e) in specs.iter().enumerate() {
        let at = |field| Place::Edge {
            index,
            from: e.from.clone(),
            to: e.to.clone(),
            field,
        };
        let node = |name: &str| nodes.get(name).copied();
        let Some(from) = node(&e.from) else {
            return error(at("from"), format!("unknown agent or leader `{}`", e.from));
        };
        let to = match node(&e.to) {
            Some(Node::Agent(i)) => i,
            Some(Node::Leader(_)) => return error(at("to"), "a leader follows its reference and receives nothing"),
            None => return error(at("to"), format!("unknown agent `{}`", e.to)),
        };
        if from == Node::Agent(to) {
            return error(at("from"), "an agent is not its own neighbour");
        }
        if !seen.insert((from, to)) {
            return error(at("from"), "duplicate edge");
        }
        if !(e.weight.is_finite() && e.weight > 0.0) {
            return error(at("weight"), format!("must be positive, found {}", e.weight));
        }
        let names = agents[to].model.state_names();
        let offset = values(at("offset"), &e.offset, names, false)?;
        let (sender, n) = match from {
            Node::Leader(l) => match &leaders[l].reference {
                Reference::Constant(x) => (format!("leader `{}`", leaders[l].name), x.len()),
                Reference::Waypoints(p) => (format!("leader `{}`", leaders[l].name), p[0].1.len()),
            },
            Node::Agent(j) => (format!("agent `{}`", agents[j].name), agents[j].nx()),
        };
        if n != names.len() {
            return error(
                at("from"),
                format!(
                    "{sender} has {n} state values but agent `{}` has {} states",
                    agents[to].name,
                    names.len()
                ),
            );
        }
        if let Node::Agent(j) = from {
            let sender = agents[j].model.state_names();
            if sender != names {
                return error(
                    at("from"),
                    format!(
                        "agents `{}` ({}) and `{}` ({}) have different states; the formation error \
                         x_i - x_j - d compares them entry by entry",
                        agents[j].name,
                        sender.join(", "),
                        agents[to].name,
                        names.join(", ")
                    ),
                );
            }
        }
        edges.push(Edge {
            from,
            to,
            weight: e.weight,
            offset,
        });
    }
    Ok(edges)
}
