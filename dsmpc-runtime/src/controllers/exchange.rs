//! What the agents of one distributed loop tell the agents it does not run,
//! and hear from them: the transport behind [`Distributed`](super::Distributed).
//!
//! A round has two exchanges. After solving, every agent reports the
//! terminal state x*(Tp|t) of the plan it applies (the consensus input tau
//! of its neighbours is taken there, docs/method.md#consensus-input) or the failure that
//! stops the run, with its candidate commitment. After applying its input
//! it shares its new estimate x^a(.|t+1), u^a(.|t+1), which starts at its
//! state x(t+1) (the guards bound its reach from there), with the input it
//! applied and its commitment.
//!
//! A loop that runs every agent exchanges nothing ([`AllLocal`]); agents in
//! other threads or processes implement [`Exchange`] over their transport.

use crate::problem::{Node, Problem};
use crate::solver::status::SolveStatus;

/// What an agent reports after solving at a step.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanReport {
    /// The agent's index in the problem.
    pub agent: usize,
    /// x*(Tp|t) of the plan it applies (its shifted previous plan's in
    /// fallback mode).
    pub terminal: Vec<f64>,
    /// Its program's failure when the run stops on it (stop mode).
    pub stop: Option<SolveStatus>,
    /// Its candidate commitment (`commitments.rs`): the positions of its
    /// new plan and backup tail from x(t), flattened; empty without one.
    pub candidate: Vec<f64>,
}

/// What an agent shares at the end of a step.
#[derive(Clone, Debug, PartialEq)]
pub struct EstimateReport {
    /// The agent's index in the problem.
    pub agent: usize,
    /// x^a(0..=Tp|t+1), flattened: its first state is the agent's x(t+1).
    pub states: Vec<f64>,
    /// u^a(0..Tp-1|t+1), flattened.
    pub inputs: Vec<f64>,
    /// The input u(t) it applied.
    pub applied: Vec<f64>,
    /// Its commitment: the positions of its plan of record from x(t+1),
    /// flattened (`commitments.rs`); empty without one.
    pub commitment: Vec<f64>,
}

/// How a distributed loop's agents hear the others at step `step`.
///
/// `plans` returns the report of every agent the loop does not run (a stop
/// is decided by all alike); `estimates` at least those of the agents that
/// its agents receive from or avoid ([`heard_by`]). Both wait for every
/// report they must return.
pub trait Exchange {
    /// Sends the loop's plan reports of `step` and returns the others'.
    fn plans(&mut self, step: usize, local: &[PlanReport]) -> Vec<PlanReport>;
    /// Sends the loop's new estimates and returns the others'.
    fn estimates(&mut self, step: usize, local: &[EstimateReport]) -> Vec<EstimateReport>;
    /// Ends the exchange once the loop is done (a transport waits there
    /// for its peers to finish) and returns what it logged: reports
    /// rejected, late or missing, peers lost.
    fn close(&mut self) -> Vec<String> {
        Vec::new()
    }
}

/// The loop runs every agent: there is no one else.
pub struct AllLocal;

impl Exchange for AllLocal {
    fn plans(&mut self, _: usize, _: &[PlanReport]) -> Vec<PlanReport> {
        Vec::new()
    }

    fn estimates(&mut self, _: usize, _: &[EstimateReport]) -> Vec<EstimateReport> {
        Vec::new()
    }
}

/// The agents outside `local` whose estimates the agents of `local` need:
/// the agents they receive from and the agents they avoid, in index order.
/// An agent with encounter slots may meet any other at any step, and must
/// then have its commitment already: it hears every agent.
pub fn heard_by(problem: &Problem, local: &[usize]) -> Vec<usize> {
    if local.iter().any(|&i| problem.agents[i].encounters.is_some()) {
        return (0..problem.agents.len()).filter(|j| !local.contains(j)).collect();
    }
    let mut heard: Vec<usize> = (local.iter())
        .flat_map(|&i| {
            let senders = problem.in_edges(i).filter_map(|e| match e.from {
                Node::Agent(j) => Some(j),
                Node::Leader(_) => None,
            });
            let avoided = problem.agents[i]
                .barriers
                .iter()
                .filter_map(|b| b.neighbour.map(|n| n.agent));
            senders.chain(avoided).collect::<Vec<_>>()
        })
        .filter(|j| !local.contains(j))
        .collect();
    heard.sort_unstable();
    heard.dedup();
    heard
}
