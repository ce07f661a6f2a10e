//! The one way to make a [`Problem`]: a builder whose `build` checks
//! everything the runtime relies on (lengths, finiteness, bounds, weights,
//! the graph, barrier roles and parameters, starts inside the safe sets) and
//! says what is wrong where. The scenario loader of `dsmpc-app` is a thin
//! layer over it: it resolves names and maps a [`Place`] to a file line.
//!
//! The checks by topic: `agent.rs` (an agent and its obstacle barriers),
//! `graph.rs` (leaders and edges), `obstacles.rs`, `avoidance.rs`, `plant.rs`.

mod agent;
mod avoidance;
mod checks;
mod error;
mod graph;
mod obstacles;
mod plant;

pub use agent::{AgentBuilder, Phi, WeightInput};
pub use avoidance::{AvoidanceBuilder, ENCOUNTER_SLOTS, MAX_ENCOUNTER_SLOTS};
pub use checks::{Named, Parameters};
pub use error::{Place, ProblemError};

use checks::{error, owned, Result};
pub use graph::EdgeBuilder;
pub use obstacles::ObstacleBuilder;
pub use plant::{PlantBuilder, MAX_INPUT_DELAY};

use crate::declarations::SafetyBarrier;
use crate::problem::Agent;
use crate::problem::{Leader, Problem, Reference, Tuning};

/// Everything a problem is made of, checked by [`ProblemBuilder::build`].
#[derive(Clone)]
pub struct ProblemBuilder {
    /// The problem's name.
    pub name: String,
    /// Sampling time delta (seconds), positive.
    pub delta: f64,
    /// Closed-loop steps to simulate, at least 1.
    pub steps: usize,
    /// Tp >= 1, gamma in [0, 1), lambda in (0, 1].
    pub tuning: Tuning,
    /// The agents, in order.
    pub agents: Vec<AgentBuilder>,
    /// The virtual leaders.
    pub leaders: Vec<Leader>,
    /// The communication graph, by names.
    pub edges: Vec<EdgeBuilder>,
    /// The obstacles.
    pub obstacles: Vec<ObstacleBuilder>,
    /// Inter-agent avoidance between the agents of every edge.
    pub avoidance: Option<AvoidanceBuilder>,
}

impl Problem {
    /// The same problem with other Tp, gamma, lambda, checked as the
    /// builder checks them.
    pub fn with_tuning(mut self, tuning: Tuning) -> Result<Problem, ProblemError> {
        check_tuning(&tuning, &self.agents)?;
        self.tuning = tuning;
        Ok(self)
    }

    /// A builder for a problem called `name` with sampling time `delta`,
    /// `steps` closed-loop steps and the DSMPC tuning.
    pub fn builder(name: impl Into<String>, delta: f64, steps: usize, tuning: Tuning) -> ProblemBuilder {
        ProblemBuilder {
            name: name.into(),
            delta,
            steps,
            tuning,
            agents: Vec::new(),
            leaders: Vec::new(),
            edges: Vec::new(),
            obstacles: Vec::new(),
            avoidance: None,
        }
    }
}

impl ProblemBuilder {
    /// Adds an agent.
    pub fn agent(mut self, agent: AgentBuilder) -> Self {
        self.agents.push(agent);
        self
    }

    /// Adds a virtual leader with its reference.
    pub fn leader(mut self, name: impl Into<String>, reference: Reference) -> Self {
        self.leaders.push(Leader {
            name: name.into(),
            reference,
        });
        self
    }

    /// Adds edge (from, to) of weight 1: `to` follows `from` at `offset`
    /// (x_to - x_from - offset -> 0).
    pub fn edge(self, from: &str, to: &str, offset: &[f64]) -> Self {
        self.weighted_edge(from, to, 1.0, offset)
    }

    /// Adds edge (from, to) with weight w_ij.
    pub fn weighted_edge(mut self, from: &str, to: &str, weight: f64, offset: &[f64]) -> Self {
        self.edges.push(EdgeBuilder {
            from: from.into(),
            to: to.into(),
            weight,
            offset: offset.to_vec(),
        });
        self
    }

    /// Adds obstacle `name` encoded by `barrier` (for the agents of the
    /// barrier's model) with its parameters. Call it again with the same name
    /// and another model's barrier for a formation of several models.
    pub fn obstacle(mut self, name: &str, barrier: &'static dyn SafetyBarrier, params: Named) -> Self {
        let encoding = (barrier, owned(params));
        match self.obstacles.iter_mut().find(|o| o.name == name) {
            Some(o) => o.barriers.push(encoding),
            None => self.obstacles.push(ObstacleBuilder {
                name: name.into(),
                barriers: vec![encoding],
            }),
        }
        self
    }

    /// Inter-agent avoidance: every two agents whose positions have as many
    /// coordinates keep `distance`, each through its model's inter-agent
    /// barrier among `barriers` (declared `between_agents(..)`), with
    /// class-K gain `phi`: the agents of every edge through their barriers,
    /// the others as they meet (`AvoidanceBuilder::encounter_slots`,
    /// [`ENCOUNTER_SLOTS`] of them), with no margin (`AvoidanceBuilder::margin`).
    pub fn avoidance(mut self, distance: f64, phi: f64, barriers: &[&'static dyn SafetyBarrier]) -> Self {
        self.avoidance = Some(AvoidanceBuilder {
            distance,
            phi,
            barriers: barriers.to_vec(),
            margin: 0.0,
            encounter_slots: ENCOUNTER_SLOTS,
        });
        self
    }

    /// The validated problem, or the first thing wrong with it.
    pub fn build(&self) -> Result<Problem> {
        let delta = self.delta;
        if !(delta.is_finite() && delta > 0.0) {
            return error(
                Place::Problem("delta"),
                format!("the sampling time must be positive, found {delta}"),
            );
        }
        if self.steps < 1 {
            return error(
                Place::Problem("steps"),
                format!("must be at least 1, found {}", self.steps),
            );
        }
        check_tuning(&self.tuning, &[])?;
        if self.agents.is_empty() {
            return error(Place::Problem("agents"), "a problem needs at least one agent");
        }
        let obstacles = obstacles::checked(&self.obstacles)?;
        let mut agents = Vec::with_capacity(self.agents.len());
        for (index, a) in self.agents.iter().enumerate() {
            let agent = a.build(index, delta, &obstacles)?;
            if self.agents[..index].iter().any(|b| b.name == a.name) {
                return error(a.place(index, "name"), format!("duplicate name `{}`", a.name));
            }
            agents.push(agent);
        }
        for (index, l) in self.leaders.iter().enumerate() {
            graph::check_leader(index, l)?;
            let taken =
                self.agents.iter().any(|a| a.name == l.name) || self.leaders[..index].iter().any(|m| m.name == l.name);
            if taken {
                return error(
                    graph::leader_place(index, l, "name"),
                    format!("duplicate name `{}`", l.name),
                );
            }
        }
        let edges = graph::edges(&self.edges, &agents, &self.leaders)?;
        if let Some(i) = (0..agents.len()).find(|&i| !edges.iter().any(|e| e.to == i)) {
            return error(
                self.agents[i].place(i, ""),
                "has no neighbour: add an edge into it (from an agent or a leader)",
            );
        }
        if let Some(avoidance) = &self.avoidance {
            avoidance.add_to(&mut agents, &edges, self.tuning.tp)?;
        }
        let mut incoming = vec![Vec::new(); agents.len()];
        for (k, e) in edges.iter().enumerate() {
            incoming[e.to].push(k);
        }
        Ok(Problem {
            name: self.name.clone(),
            delta,
            steps: self.steps,
            tuning: self.tuning.clone(),
            agents,
            leaders: self.leaders.clone(),
            edges,
            obstacles: obstacles.into_iter().map(|c| c.obstacle).collect(),
            incoming,
        })
    }
}

/// Tp, gamma and lambda in range, and Tp long enough for the agents'
/// inter-agent guards.
pub(crate) fn check_tuning(t: &Tuning, agents: &[Agent]) -> Result<()> {
    if t.tp < 1 {
        return error(
            Place::Problem("controller.tp"),
            format!("the horizon must be at least 1, found {}", t.tp),
        );
    }
    if !(0.0..1.0).contains(&t.gamma) {
        return error(
            Place::Problem("controller.gamma"),
            format!("must be in [0, 1), found {}", t.gamma),
        );
    }
    if !(t.lambda > 0.0 && t.lambda <= 1.0) {
        return error(
            Place::Problem("controller.lambda"),
            format!("must be in (0, 1], found {}", t.lambda),
        );
    }
    avoidance::check_horizon(t.tp, agents)
}
