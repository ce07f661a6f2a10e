//! Leaders, edges and obstacles of a scenario.

use super::schema::{EdgeSpec, LeaderSpec, ObstacleSpec};
use super::{Context, Result};
use dsmpc_runtime::{Agent, Edge, Leader, Node, Obstacle, Reference, Shape};
use toml::Spanned;

impl Context<'_> {
    pub(super) fn leader(&self, l: &Spanned<LeaderSpec>) -> Result<Leader> {
        let spec = l.get_ref();
        let name = spec.name.get_ref().clone();
        let field = |f: &str| format!("leader `{name}`, field `{f}`");
        let reference = match (&spec.state, &spec.waypoints) {
            (Some(s), None) => {
                if let Some(v) = s.get_ref().iter().find(|v| !v.is_finite()) {
                    return self.error(s.span(), field("state"), format!("must be finite, found {v}"));
                }
                Reference::Constant(s.get_ref().clone())
            }
            (None, Some(w)) => {
                let points = w.get_ref();
                if points.is_empty() {
                    return self.error(w.span(), field("waypoints"), "needs at least one waypoint");
                }
                let n = points[0].state.len();
                for (i, p) in points.iter().enumerate() {
                    if !p.t.is_finite() || p.state.iter().any(|v| !v.is_finite()) || p.state.len() != n {
                        return self.error(
                            w.span(),
                            field("waypoints"),
                            format!(
                                "waypoint {}: time and state must be finite, with {n} values each",
                                i + 1
                            ),
                        );
                    }
                    if i > 0 && p.t <= points[i - 1].t {
                        return self.error(
                            w.span(),
                            field("waypoints"),
                            format!("waypoint {}: times must increase", i + 1),
                        );
                    }
                }
                Reference::Waypoints(points.iter().map(|p| (p.t, p.state.clone())).collect())
            }
            _ => {
                return self.error(
                    l.span(),
                    field("state"),
                    "give either `state` (constant) or `waypoints`, not both",
                )
            }
        };
        Ok(Leader { name, reference })
    }

    pub(super) fn edges(&self, specs: &[Spanned<EdgeSpec>], agents: &[Agent], leaders: &[Leader]) -> Result<Vec<Edge>> {
        let mut edges: Vec<Edge> = Vec::new();
        for s in specs {
            let e = s.get_ref();
            let field = |f: &str| format!("edge {} -> {}, field `{f}`", e.from.get_ref(), e.to.get_ref());
            let node = |name: &str| -> Option<Node> {
                agents
                    .iter()
                    .position(|a| a.name == name)
                    .map(Node::Agent)
                    .or_else(|| leaders.iter().position(|l| l.name == name).map(Node::Leader))
            };
            let Some(from) = node(e.from.get_ref()) else {
                return self.error(
                    e.from.span(),
                    field("from"),
                    format!("unknown agent or leader `{}`", e.from.get_ref()),
                );
            };
            let to = match node(e.to.get_ref()) {
                Some(Node::Agent(i)) => i,
                Some(Node::Leader(_)) => {
                    return self.error(
                        e.to.span(),
                        field("to"),
                        "a leader follows its reference and receives nothing",
                    )
                }
                None => return self.error(e.to.span(), field("to"), format!("unknown agent `{}`", e.to.get_ref())),
            };
            if from == Node::Agent(to) {
                return self.error(s.span(), field("from"), "an agent is not its own neighbour");
            }
            if edges.iter().any(|x| x.from == from && x.to == to) {
                return self.error(s.span(), field("from"), "duplicate edge");
            }
            let weight = match &e.weight {
                Some(w) => self.finite(w, &field("weight"))?,
                None => 1.0,
            };
            if weight <= 0.0 {
                return self.error(
                    e.weight.as_ref().map_or(s.span(), |w| w.span()),
                    field("weight"),
                    format!("must be positive, found {weight}"),
                );
            }
            let names = agents[to].model.state_names();
            let offset = self.vector(&e.offset, &field("offset"), names)?;
            if let Node::Leader(l) = from {
                let n = match &leaders[l].reference {
                    Reference::Constant(x) => x.len(),
                    Reference::Waypoints(p) => p[0].1.len(),
                };
                if n != names.len() {
                    return self.error(
                        s.span(),
                        field("from"),
                        format!(
                            "leader `{}` has {n} state values but agent `{}` has {} states",
                            leaders[l].name,
                            agents[to].name,
                            names.len()
                        ),
                    );
                }
            }
            edges.push(Edge {
                from,
                to,
                weight,
                offset,
            });
        }
        Ok(edges)
    }

    pub(super) fn obstacles(&self, specs: &[Spanned<ObstacleSpec>]) -> Result<Vec<Obstacle>> {
        let mut out: Vec<Obstacle> = Vec::new();
        for s in specs {
            let o = s.get_ref();
            let name = o.name.get_ref().clone();
            if out.iter().any(|x| x.name == name) {
                return self.error(o.name.span(), "obstacles.name", format!("duplicate obstacle `{name}`"));
            }
            let p = o.params.get_ref();
            let get = |k: &str| p.get(k).copied();
            let shape = match o.barrier.get_ref().as_str() {
                "circle" => {
                    let r = get("r").unwrap_or(0.0);
                    if r <= 0.0 {
                        return self.error(
                            o.params.span(),
                            format!("obstacle `{name}`, field `params`"),
                            format!("the radius `r` must be positive, found {r}"),
                        );
                    }
                    let center = ["cx", "cy", "cz"].iter().filter_map(|k| get(k)).collect();
                    Shape::Circle { center, radius: r }
                }
                "wall" => {
                    let normal: Vec<f64> = ["nx", "ny", "nz"].iter().filter_map(|k| get(k)).collect();
                    if normal.iter().all(|v| *v == 0.0) {
                        return self.error(
                            o.params.span(),
                            format!("obstacle `{name}`, field `params`"),
                            "the wall normal must not be zero",
                        );
                    }
                    Shape::Wall {
                        normal,
                        offset: get("offset").unwrap_or(0.0),
                    }
                }
                other => {
                    return self.error(
                        o.barrier.span(),
                        format!("obstacle `{name}`, field `barrier`"),
                        format!("`{other}` is not an obstacle barrier (use `circle` or `wall`)"),
                    )
                }
            };
            out.push(Obstacle { name, shape });
        }
        Ok(out)
    }
}
