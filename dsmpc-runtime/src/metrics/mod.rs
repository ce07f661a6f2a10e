//! Table 1's columns, computed from the true simulated trajectories
//! (definitions in `docs/reference/metrics.md`).

mod measures;
mod world;

use measures::agent_gaps;
pub use measures::{edge_errors, VIOLATION};

pub use world::{ARRIVAL_TOLERANCE, ARRIVAL_WINDOW};

use crate::problem::q_norm;
use crate::problem::{Node, Problem};
use crate::simulation::{node_state, Outcome, Run};
use crate::solver::status::SolveStatus;

/// Place errors ([`place_error`]) below this count as converged.
pub const CONVERGENCE_TOLERANCE: f64 = 0.05;

/// A deadlock lasts at least this many steps: the agent stays at rest ...
pub const DEADLOCK_STEPS: usize = 30;

/// ... its position moving less than this (m, sum over the position
/// states) from where the stall began, while its position error to some
/// neighbour stays above [`CONVERGENCE_TOLERANCE`].
pub const REST_DISTANCE: f64 = 3e-3;

/// An agent stalled away from its place in the formation.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct Deadlock {
    /// The agent.
    pub agent: String,
    /// The first step of its first stall.
    pub step: usize,
    /// Its barrier with the smallest top level psi_m there (what its
    /// program's safety rows keep at or above 0), and that value: near 0 a
    /// barrier holds it (a detour of the reference may free it, see
    /// `controllers/detour.rs`); well above, the stall is the agent's own
    /// (its cost, its horizon, or a sideways step a unicycle cannot take).
    /// `None` without barriers.
    pub nearest_barrier: Option<NearestBarrier>,
}

/// A barrier of a stalled agent and its top level psi_m ([`Deadlock`]).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct NearestBarrier {
    /// The barrier's label.
    pub label: String,
    /// psi_m at the stall's first step.
    pub psi_m: f64,
}

impl std::fmt::Display for NearestBarrier {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(f, "nearest barrier {}, psi_m {:.3}", self.label, self.psi_m)
    }
}

/// The first deadlock of every agent that has one ([`DEADLOCK_STEPS`],
/// [`REST_DISTANCE`]).
pub fn deadlocks(problem: &Problem, run: &Run) -> Vec<Deadlock> {
    let n = run.states.len();
    let mut found = Vec::new();
    for (i, a) in problem.agents.iter().enumerate() {
        let idx = a.position_indices();
        let moved = |from: usize, to: usize| -> f64 {
            idx.iter()
                .map(|&k| (run.states[to][i][k] - run.states[from][i][k]).abs())
                .sum()
        };
        let away = |t: usize| {
            problem.in_edges(i).any(|e| {
                let xj = node_state(problem, run, e.from, t);
                let gap = idx.iter().map(|&k| (run.states[t][i][k] - xj[k] - e.offset[k]).powi(2));
                gap.sum::<f64>().sqrt() > CONVERGENCE_TOLERANCE
            })
        };
        let stalled = |t0: usize| (t0..t0 + DEADLOCK_STEPS).all(|s| moved(t0, s) < REST_DISTANCE && away(s));
        if let Some(step) = (0..(n + 1).saturating_sub(DEADLOCK_STEPS)).find(|&t0| stalled(t0)) {
            let values = run.barrier_values.get(step).map_or(&[][..], |v| &v[i][..]);
            let nearest_barrier = (a.barriers.iter().zip(values))
                .filter_map(|(b, psi)| {
                    Some(NearestBarrier {
                        label: b.label.clone(),
                        psi_m: *psi.last()?,
                    })
                })
                .min_by(|x, y| x.psi_m.total_cmp(&y.psi_m));
            found.push(Deadlock {
                agent: a.name.clone(),
                step,
                nearest_barrier,
            });
        }
    }
    found
}

/// How a run ended, as `metrics.json` says it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize), serde(rename_all = "lowercase"))]
pub enum RunStatus {
    /// Every step applied.
    Solved,
    /// Stopped at a step whose program failed.
    Infeasible,
    /// Stopped on request (Ctrl-C, [`crate::Cancel`]) after `steps` steps.
    Interrupted,
    /// Not started: the settings cannot keep what the problem asks
    /// ([`Metrics::refusal`]).
    Refused,
    /// Every step applied, but a barrier it asked for fell below
    /// [`VIOLATION`] ([`Metrics::min_barrier`], [`Metrics::min_agent_d`]).
    Unsafe,
}

impl std::fmt::Display for RunStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str(match self {
            RunStatus::Solved => "solved",
            RunStatus::Infeasible => "infeasible",
            RunStatus::Interrupted => "interrupted",
            RunStatus::Unsafe => "unsafe",
            RunStatus::Refused => "refused",
        })
    }
}

/// The metrics of one run; `None` is written as JSON `null`.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct Metrics {
    /// The controller's name.
    pub controller: String,
    /// Horizon Tp, for controllers with one.
    pub tp: Option<usize>,
    /// Compatibility gain gamma, for DSMPC.
    pub gamma: Option<f64>,
    /// Whether the run went through all its steps.
    pub status: RunStatus,
    /// The step at which an infeasible run stopped.
    pub infeasible_step: Option<usize>,
    /// The agent whose program failed there.
    pub infeasible_agent: Option<String>,
    /// How that program ended.
    pub infeasible_cause: Option<SolveStatus>,
    /// Why a refused run did not start.
    pub refusal: Option<String>,
    /// Mean and standard deviation of one agent's subproblem wall time (s).
    pub act_mean_s: Option<f64>,
    /// Their standard deviation (s).
    pub act_std_s: Option<f64>,
    /// Minimum over agents and steps of the signed distance to an obstacle.
    pub min_d: Option<f64>,
    /// Minimum over steps and avoidance pairs of the distance between two
    /// agents minus the required distance (negative: the agents collided).
    pub min_agent_d: Option<f64>,
    /// The smallest distance between the positions of any two agents
    /// whose positions have as many coordinates, over all states, whether
    /// they keep a distance or not (`None`: no such pair).
    pub closest_agents: Option<f64>,
    /// The smallest h over every barrier the agents keep (obstacles and
    /// the distances to formation neighbours), at every state recorded.
    pub min_barrier: Option<f64>,
    /// Maximum distance between agents joined by an edge.
    pub max_r: Option<f64>,
    /// sum over steps and agents of sum_j ||y_ij||_Q^2 + ||u_i||_R^2 (leader edges included).
    pub cost: Option<f64>,
    /// First step from which every place error ([`place_error`]) stays below 0.05.
    pub converged_step: Option<usize>,
    /// Steps applied.
    pub steps: usize,
    /// Fallbacks applied.
    pub fallbacks: usize,
    /// The steps at which they were applied.
    pub fallback_steps: Vec<usize>,
    /// Plans solved but not adopted: the agent applied its plan of record,
    /// since the plan came too close to a lower-index agent's new plan
    /// (`docs/method.md#commitments`).
    pub deferred_plans: usize,
    /// Pairs of agents not joined by an edge that came near enough to take
    /// an encounter slot (`docs/method.md#encounters`).
    pub encounter_pairs: usize,
    /// Agent steps with more agents near than encounter slots.
    pub crowded_steps: usize,
    /// The agents that were crowded at least once, by their first crowded
    /// step (then by index).
    pub crowded_agents: Vec<String>,
    /// Mean number of convex solves per agent and step.
    pub solves_mean: Option<f64>,
    /// Mean number of Clarabel's interior-point iterations per conic solve.
    pub ipm_iterations_mean: Option<f64>,
    /// Agent-steps whose subproblem was solved only inexactly.
    pub inexact_solves: usize,
    /// Agent-steps whose plan needed a decay relaxation of the DHCBF.
    pub relaxed_solves: usize,
    /// Agents stalled away from their place in the formation ([`deadlocks`]).
    pub deadlocks: Vec<Deadlock>,
    /// Deadlock detours begun (`RunSettings::deadlock_resolution`).
    pub detours: usize,
    /// Episodes in which an agent was outside a safe set, in what happened.
    pub violations: usize,
    /// Of those, the ones it came back from before the run ended.
    pub violations_recovered: usize,
    /// The lowest value outside: h, or a distance less the one asked.
    pub worst_violation: Option<f64>,
    /// The longest episode outside (s).
    pub longest_violation_s: f64,
    /// Every agent's time outside, together (agent-seconds).
    pub violation_s: f64,
    /// The largest distance between an agent's position one step ahead as
    /// planned (from where it was measured) and as it happened (m); `None`
    /// without plans.
    pub max_prediction_error: Option<f64>,
    /// The longest run of steps an agent spent on its plan of record (s).
    pub longest_on_record_s: f64,
    /// The largest position error from its place of any agent, averaged
    /// over the run's last 2 s (m; `None`: no edges).
    pub arrival_error: Option<f64>,
    /// Whether every agent arrived: `arrival_error` at most 0.1 m (a
    /// completed run only).
    pub arrived: Option<bool>,
}

/// The agents crowded at least once (`Run::crowded`), by first crowded step.
fn crowded_agents(problem: &Problem, run: &Run) -> Vec<String> {
    let mut first: Vec<(usize, usize)> = Vec::new();
    for &(step, agent) in &run.crowded {
        if !first.iter().any(|&(_, a)| a == agent) {
            first.push((step, agent));
        }
    }
    first.sort_unstable();
    first.iter().map(|&(_, a)| problem.agents[a].name.clone()).collect()
}

/// The largest formation error ||y_ij(t)|| over all edges at step t.
pub fn formation_error(problem: &Problem, run: &Run, t: usize) -> f64 {
    edge_errors(problem, run, t)
        .iter()
        .map(|(_, y)| y.iter().map(|v| v * v).sum::<f64>().sqrt())
        .fold(0.0, f64::max)
}

/// The largest error of an agent's place over all edges at step t, the
/// measure of convergence for every model: the position part of y_ij with
/// its rate of change, ||[p_ij, (p_ij(t+1) - p_ij(t)) / delta]|| (the rate
/// backward at the last step). An agent is in its place and moving with it,
/// whatever its heading or other states: for a model whose state is
/// position and velocity (forward Euler) this is ||y_ij|| itself.
pub fn place_error(problem: &Problem, run: &Run, t: usize) -> f64 {
    let last = run.states.len() - 1;
    let (a, b) = if t < last { (t, t + 1) } else { (t.saturating_sub(1), t) };
    let position_errors = |t: usize| -> Vec<Vec<f64>> {
        edge_errors(problem, run, t)
            .into_iter()
            .map(|(i, y)| problem.agents[i].position_indices().iter().map(|&k| y[k]).collect())
            .collect()
    };
    let (now, from, to) = (position_errors(t), position_errors(a), position_errors(b));
    let rate = |e: usize, k: usize| {
        if a == b {
            0.0
        } else {
            (to[e][k] - from[e][k]) / problem.delta
        }
    };
    (now.iter().enumerate())
        .map(|(e, p)| {
            let squares = p.iter().enumerate().map(|(k, v)| v * v + rate(e, k).powi(2));
            squares.sum::<f64>().sqrt()
        })
        .fold(0.0, f64::max)
}

/// Mean and standard deviation (None for no values).
fn mean_and_std(values: &[f64]) -> (Option<f64>, Option<f64>) {
    if values.is_empty() {
        return (None, None);
    }
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    let var = values.iter().map(|t| (t - mean).powi(2)).sum::<f64>() / values.len() as f64;
    (Some(mean), Some(var.sqrt()))
}

/// min d (signed distance of any agent to any obstacle) and max r (distance
/// between the agents of any agent-to-agent edge), over all states.
fn obstacle_and_edge_distances(problem: &Problem, run: &Run) -> (Option<f64>, Option<f64>) {
    let mut min_d: Option<f64> = None;
    let mut max_r: Option<f64> = None;
    for states in &run.states {
        let position = |i: usize| -> Vec<f64> {
            (problem.agents[i].position_indices().iter())
                .map(|&k| states[i][k])
                .collect()
        };
        for i in 0..problem.agents.len() {
            let p = position(i);
            for shape in problem.obstacles.iter().filter_map(|o| o.shape.as_ref()) {
                let d = shape.distance(&p);
                min_d = Some(min_d.map_or(d, |m| m.min(d)));
            }
        }
        for e in &problem.edges {
            if let Node::Agent(j) = e.from {
                let r = (position(e.to).iter().zip(position(j)))
                    .map(|(a, b)| (a - b).powi(2))
                    .sum::<f64>()
                    .sqrt();
                max_r = Some(max_r.map_or(r, |m| m.max(r)));
            }
        }
    }
    (min_d, max_r)
}

/// A one-step prediction error the summary line reports (m): far above the
/// rounding of a model's own step, far below any plant's difference.
const PREDICTION_NOTED: f64 = 1e-6;

/// The smallest distance between two agents that avoid each other, minus
/// the distance they must keep, over all states: every pair joined by an
/// edge, and every pair that meets (`controllers/encounters.rs`) within
/// five distances (`measures.rs`, `AGENT_GAP_REACH`).
fn smallest_agent_gap(problem: &Problem, run: &Run) -> Option<f64> {
    let mut min_agent_d: Option<f64> = None;
    for states in &run.states {
        agent_gaps(problem, states, |_, _, d| {
            min_agent_d = Some(min_agent_d.map_or(d, |m| m.min(d)))
        });
    }
    min_agent_d
}

/// The smallest distance between two agents' positions of one dimension
/// over all states: per state, the positions sorted along their first
/// coordinate and swept, each compared only with those nearer along it
/// than the best pair so far.
fn closest_agents(problem: &Problem, run: &Run) -> Option<f64> {
    let mut best: Option<f64> = None;
    let mut points: Vec<(usize, Vec<f64>)> = Vec::new();
    for states in &run.states {
        points.clear();
        for (i, a) in problem.agents.iter().enumerate() {
            let p: Vec<f64> = a.position_indices().iter().map(|&k| states[i][k]).collect();
            if p.iter().all(|v| v.is_finite()) {
                points.push((p.len(), p));
            }
        }
        points.sort_by(|a, b| a.0.cmp(&b.0).then(a.1[0].total_cmp(&b.1[0])));
        for (k, (dim, p)) in points.iter().enumerate() {
            for (other, q) in &points[k + 1..] {
                if other != dim || best.is_some_and(|b| q[0] - p[0] >= b) {
                    break;
                }
                let d = p.iter().zip(q).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
                best = Some(best.map_or(d, |b| b.min(d)));
            }
        }
    }
    best
}

/// The smallest h (psi_0) over every barrier of every agent at every state
/// recorded at a step (`Run::barrier_values`).
fn smallest_barrier(run: &Run) -> Option<f64> {
    (run.barrier_values.iter().flatten().flatten())
        .filter_map(|psi| psi.first().copied())
        .filter(|h| h.is_finite())
        .reduce(f64::min)
}

/// sum over steps and agents of sum_j ||y_ij||_Q^2 + ||u_i||_R^2.
fn closed_loop_cost(problem: &Problem, run: &Run) -> f64 {
    let mut cost = 0.0;
    for t in 0..run.steps() {
        for (i, y) in edge_errors(problem, run, t) {
            cost += q_norm(&problem.agents[i].q, &y).powi(2);
        }
        for (i, u) in run.inputs[t].iter().enumerate() {
            cost += q_norm(&problem.agents[i].r, u).powi(2);
        }
    }
    cost
}

impl Metrics {
    /// Metrics of `run` under the name `controller`; an infeasible run's
    /// metrics cover the steps before it stopped.
    pub fn of(problem: &Problem, run: &Run, controller: &str, tp: Option<usize>, gamma: Option<f64>) -> Metrics {
        // NaN: an agent whose solves nobody recorded (its process died).
        let times: Vec<f64> = run
            .solve_times
            .iter()
            .flatten()
            .copied()
            .filter(|t| t.is_finite())
            .collect();
        let (act_mean_s, act_std_s) = mean_and_std(&times);
        let (min_d, max_r) = obstacle_and_edge_distances(problem, run);
        let min_agent_d = smallest_agent_gap(problem, run);
        let min_barrier = smallest_barrier(run);
        let broken = |v: Option<f64>| v.is_some_and(|v| v < VIOLATION);
        let cost = closed_loop_cost(problem, run);
        let outside = world::violations(problem, run);
        let arrival_error = world::arrival_error(problem, run);
        let converged_step = (0..run.states.len())
            .rev()
            .take_while(|&t| place_error(problem, run, t) < CONVERGENCE_TOLERANCE)
            .last();
        let (status, infeasible_step, infeasible_agent, infeasible_cause) = match &run.outcome {
            Outcome::Completed if broken(min_barrier) || broken(min_agent_d) => (RunStatus::Unsafe, None, None, None),
            Outcome::Completed => (RunStatus::Solved, None, None, None),
            Outcome::Infeasible { step, agent, cause } => (
                RunStatus::Infeasible,
                Some(*step),
                Some(agent.clone()),
                Some(cause.clone()),
            ),
            Outcome::Interrupted { .. } => (RunStatus::Interrupted, None, None, None),
            Outcome::Refused { .. } => (RunStatus::Refused, None, None, None),
        };
        Metrics {
            controller: controller.to_string(),
            tp,
            gamma,
            status,
            infeasible_step,
            infeasible_agent,
            infeasible_cause,
            refusal: match &run.outcome {
                Outcome::Refused { reason } => Some(reason.clone()),
                _ => None,
            },
            act_mean_s,
            act_std_s,
            min_d,
            min_agent_d,
            closest_agents: closest_agents(problem, run),
            min_barrier,
            max_r,
            cost: Some(cost),
            converged_step: if run.outcome == Outcome::Completed {
                converged_step
            } else {
                None
            },
            steps: run.steps(),
            fallbacks: run.fallbacks.len(),
            fallback_steps: run.fallbacks.iter().map(|f| f.step).collect(),
            deferred_plans: run.deferrals.len(),
            encounter_pairs: run.encounter_pairs(),
            crowded_steps: run.crowded.len(),
            crowded_agents: crowded_agents(problem, run),
            solves_mean: (!times.is_empty())
                .then(|| run.solves.iter().flatten().sum::<usize>() as f64 / times.len() as f64),
            ipm_iterations_mean: {
                let solves = run.solves.iter().flatten().sum::<usize>();
                let iterations = run.ipm_iterations.iter().flatten().sum::<usize>();
                (solves > 0).then(|| iterations as f64 / solves as f64)
            },
            inexact_solves: run.statuses.iter().flatten().filter(|s| s.is_inexact()).count(),
            relaxed_solves: run.decay_relaxations.iter().flatten().filter(|s| **s > 0.0).count(),
            deadlocks: deadlocks(problem, run),
            detours: run.detours.len(),
            violations: outside.episodes,
            violations_recovered: outside.recovered,
            worst_violation: outside.worst,
            longest_violation_s: outside.longest_s,
            violation_s: outside.total_s,
            max_prediction_error: world::largest_prediction_error(problem, run),
            longest_on_record_s: world::longest_on_record(problem, run),
            arrival_error,
            arrived: (run.outcome == Outcome::Completed)
                .then(|| arrival_error.is_some_and(|e| e <= world::ARRIVAL_TOLERANCE)),
        }
    }

    /// The lowest of the barriers kept and the distances between agents
    /// less what they keep (infinite: none).
    pub fn worst_barrier(&self) -> f64 {
        [self.min_barrier, self.min_agent_d]
            .into_iter()
            .flatten()
            .fold(f64::INFINITY, f64::min)
    }

    /// The one-line summary printed by `dsmpc run`.
    pub fn summary(&self) -> String {
        let f = |v: Option<f64>, digits: usize| v.map_or("-".to_string(), |v| format!("{v:.digits$}"));
        let status = match (self.infeasible_step, &self.infeasible_agent) {
            (Some(s), Some(a)) => format!("infeasible at step {s} (agent {a})"),
            _ if self.status == RunStatus::Interrupted => format!("interrupted before step {}", self.steps),
            _ if self.status == RunStatus::Refused => format!("refused ({})", self.refusal.as_deref().unwrap_or("")),
            _ if self.status == RunStatus::Unsafe => format!("unsafe (a barrier fell to {:.2e})", self.worst_barrier()),
            _ => self.status.to_string(),
        };
        let stalls: Vec<String> = (self.deadlocks.iter())
            .map(|d| match &d.nearest_barrier {
                Some(b) => format!("agent {} from step {} ({b})", d.agent, d.step),
                None => format!("agent {} from step {}", d.agent, d.step),
            })
            .collect();
        let mut notes = match stalls.is_empty() {
            true => String::new(),
            false => format!("; deadlock: {}", stalls.join(", ")),
        };
        let worst = self.worst_barrier();
        if worst < VIOLATION && self.status != RunStatus::Unsafe {
            notes += &format!("; unsafe: a barrier fell to {worst:.2e}");
        }
        if self.crowded_steps > 0 {
            const NAMED: usize = 3;
            let mut who: Vec<String> = self
                .crowded_agents
                .iter()
                .take(NAMED)
                .map(|a| format!("`{a}`"))
                .collect();
            if self.crowded_agents.len() > NAMED {
                who.push(format!("{} more", self.crowded_agents.len() - NAMED));
            }
            notes += &format!(
                "; crowded: {} agent steps of agents {} with more agents near than encounter slots \
                 (raise `[avoidance] encounters`)",
                self.crowded_steps,
                who.join(", ")
            );
        }
        if self.violations > 0 {
            notes += &format!(
                "; outside a safe set {} times ({} recovered), worst {:.3}, longest {:.1} s",
                self.violations,
                self.violations_recovered,
                self.worst_violation.unwrap_or(0.0),
                self.longest_violation_s
            );
        }
        // A plan's first step is the model's: only a plant that is not the
        // model makes it miss.
        if let Some(miss) = self.max_prediction_error.filter(|&m| m > PREDICTION_NOTED) {
            notes += &format!("; one-step predictions missed by up to {miss:.3} m");
        }
        format!(
            "{} tp={} gamma={} {}: act {} +- {} s, min d {}, closest agents {}, max r {}, cost {}, converged at step {}, {} steps, {} fallbacks, {} deferred plans{notes}",
            self.controller,
            self.tp.map_or("-".into(), |t| t.to_string()),
            self.gamma.map_or("-".into(), |g| g.to_string()),
            status,
            f(self.act_mean_s, 4),
            f(self.act_std_s, 4),
            f(self.min_d, 3),
            f(self.closest_agents, 3),
            f(self.max_r, 3),
            f(self.cost, 1),
            self.converged_step.map_or("-".into(), |s| s.to_string()),
            self.steps,
            self.fallbacks,
            self.deferred_plans
        )
    }
}
