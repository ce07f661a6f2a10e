//! A model's backup policy rolled out (`docs/method.md#backup`): the brake
//! every plan ends with and every plan of record falls back to, and the
//! test of a start from which even the brake breaks a barrier.

use crate::problem::{Agent, Problem};
use std::fmt;

/// A step that moves no state by more than this is at rest: the brake's
/// fixed point, where the state and input repeat for ever.
pub const SETTLED: f64 = 1e-9;

/// The brake's rollout from one state.
#[derive(Clone, Debug, Default)]
pub struct Brake {
    /// x(0..=steps taken), x(0) the state it starts from.
    pub states: Vec<f64>,
    /// pi(x(0..steps taken)), nu per step.
    pub inputs: Vec<f64>,
    /// dpi/dx at each step (nu x nx, column-major).
    pub gains: Vec<f64>,
}

/// Rolls agent `a`'s backup out from `from` into `out` until at rest, at
/// most `steps` steps. Returns whether it came to rest (false also for a
/// model without a backup, whose rollout is empty).
pub fn brake(a: &Agent, from: &[f64], steps: usize, out: &mut Brake) -> bool {
    let (nx, nu) = (a.nx(), a.nu());
    out.states.clear();
    out.states.extend_from_slice(from);
    out.inputs.clear();
    out.gains.clear();
    for t in 0..steps {
        out.inputs.resize((t + 1) * nu, 0.0);
        out.gains.resize((t + 1) * nu * nx, 0.0);
        out.states.resize((t + 2) * nx, 0.0);
        let (done, next) = out.states.split_at_mut((t + 1) * nx);
        let (x, u) = (&done[t * nx..], &mut out.inputs[t * nu..]);
        if !a.backup(x, u, &mut out.gains[t * nu * nx..]) {
            out.inputs.clear();
            out.gains.clear();
            out.states.truncate(nx);
            return false;
        }
        a.model.step(x, u, &a.params, next);
        let moved = x
            .iter()
            .zip(next.iter())
            .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
        if moved <= SETTLED {
            return true;
        }
    }
    false
}

/// What the brake from a start breaks, and when.
#[derive(Clone, Debug, PartialEq)]
pub struct UnviableStart {
    /// The agent's name.
    pub agent: String,
    /// The barrier's label, `agent <name>` or `state <name>`.
    pub what: String,
    /// The step of the brake at which it breaks.
    pub step: usize,
}

impl fmt::Display for UnviableStart {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(
            f,
            "agent `{}`: braking from its start breaks {} at step {}; no controller can promise safety from this start",
            self.agent, self.what, self.step
        )
    }
}

/// The starts from which an agent's brake, rolled out for at most `steps`
/// steps (or until at rest), breaks h >= 0 of an obstacle barrier or a
/// state bound, or comes closer to another braking agent than their
/// avoidance distance (formation neighbours, and any two agents that both
/// keep encounter slots): the first of each agent, in agent order. Agents
/// whose model declares no backup are not tested.
pub fn unviable_starts(problem: &Problem, steps: usize) -> Vec<UnviableStart> {
    let agents = &problem.agents;
    let brakes: Vec<Option<Brake>> = (agents.iter())
        .map(|a| {
            let mut b = Brake::default();
            brake(a, &a.x0, steps, &mut b);
            (!b.inputs.is_empty()).then_some(b)
        })
        .collect();
    let boxes: Vec<Option<(Vec<f64>, Vec<f64>)>> = (agents.iter().zip(&brakes))
        .map(|(a, b)| b.as_ref().map(|b| position_box(a, b)))
        .collect();
    let mut found = Vec::new();
    let mut grad = Vec::new();
    for (ai, (a, b)) in agents.iter().zip(&brakes).enumerate() {
        let Some(b) = b else { continue };
        let nx = a.nx();
        grad.resize(nx, 0.0);
        let stages = b.states.len() / nx;
        let broken = (0..stages).find_map(|k| {
            let x = &b.states[k * nx..(k + 1) * nx];
            let obstacle = (a.barriers.iter())
                .filter(|u| u.neighbour.is_none())
                .find(|u| u.barrier.h_gradient(x, &u.params, &mut grad) < 0.0)
                .map(|u| u.label.clone());
            let bound = (0..nx)
                .find(|&s| x[s] > a.x_max[s] || x[s] < a.x_min[s])
                .map(|s| format!("state {}", a.model.state_names()[s]));
            let other = (a.barriers.iter().filter_map(|u| u.neighbour.map(|n| (u, n)))).find_map(|(u, n)| {
                let theirs = brakes[n.agent].as_ref()?;
                let other = &agents[n.agent];
                let (onx, last) = (other.nx(), theirs.states.len() / other.nx() - 1);
                let y = &theirs.states[k.min(last) * onx..][..onx];
                let mut scratch = Vec::new();
                let p = u.params_with(&other.position_indices(), y, n.distance, &mut scratch);
                (u.barrier.h_gradient(x, p, &mut grad) < 0.0).then(|| format!("agent `{}`", agents[n.agent].name))
            });
            let met = || encountered(problem, ai, x, k, &brakes, &boxes, &mut grad);
            obstacle.or(bound).or(other).or_else(met).map(|what| (k, what))
        });
        if let Some((step, what)) = broken {
            found.push(UnviableStart {
                agent: a.name.clone(),
                what,
                step,
            });
        }
    }
    found
}

/// The smallest box holding every position of brake `b` of agent `a`.
fn position_box(a: &Agent, b: &Brake) -> (Vec<f64>, Vec<f64>) {
    let (nx, position) = (a.nx(), a.position_indices());
    let mut lo = vec![f64::INFINITY; position.len()];
    let mut hi = vec![f64::NEG_INFINITY; position.len()];
    for x in b.states.chunks(nx) {
        for (d, &k) in position.iter().enumerate() {
            (lo[d], hi[d]) = (lo[d].min(x[k]), hi[d].max(x[k]));
        }
    }
    (lo, hi)
}

/// The first other agent, not a formation neighbour of agent `ai`, whose
/// brake at step k is closer to `x` (agent `ai`'s brake then) than their
/// encounter distance (`docs/method.md#encounters`): both agents keep
/// encounter slots and their brakes' boxes come within that distance.
fn encountered(
    problem: &Problem,
    ai: usize,
    x: &[f64],
    k: usize,
    brakes: &[Option<Brake>],
    boxes: &[Option<(Vec<f64>, Vec<f64>)>],
    grad: &mut Vec<f64>,
) -> Option<String> {
    let agents = &problem.agents;
    let (a, mine) = (&agents[ai], boxes[ai].as_ref()?);
    let e = a.encounters.as_ref()?;
    let neighbour = |j: usize| a.barriers.iter().any(|u| u.neighbour.is_some_and(|n| n.agent == j));
    let near = |(lo, hi): &(Vec<f64>, Vec<f64>)| {
        (lo.len() == mine.0.len())
            && (0..lo.len()).all(|d| lo[d] - e.distance <= mine.1[d] && mine.0[d] - e.distance <= hi[d])
    };
    let mut scratch = Vec::new();
    (0..agents.len()).find_map(|j| {
        let other = &agents[j];
        let theirs = brakes[j].as_ref()?;
        if j == ai || other.encounters.is_none() || neighbour(j) || !near(boxes[j].as_ref()?) {
            return None;
        }
        let (onx, last) = (other.nx(), theirs.states.len() / other.nx() - 1);
        let y = &theirs.states[k.min(last) * onx..][..onx];
        let p = e
            .barrier
            .params_with(other.position_indices(), y, e.distance, &mut scratch);
        (e.barrier.barrier.h_gradient(x, p, grad) < 0.0).then(|| format!("agent `{}`", other.name))
    })
}
