//! What a replay page shows, taken from a problem, its run and its metrics,
//! as one JSON object the page's script reads. Numbers keep
//! [`SIGNIFICANT_DIGITS`] (the page is a picture, not a record;
//! `trajectory.csv` keeps full precision), NaN and infinities are `null`.

use dsmpc_runtime::{formation_error, Metrics, Node, Outcome, Problem, Run, Shape};
use serde::Serialize;

/// Predicted horizons are left out of a page beyond this many numbers (a
/// 1000-agent swarm over hundreds of steps): the page says so.
const HORIZON_BUDGET: usize = 1_500_000;

/// Barrier values beyond this many numbers are kept every few steps only,
/// so a page stays under about 25 MB whatever the swarm.
const PSI_BUDGET: usize = 1_500_000;

/// Everything the page draws.
#[derive(Serialize)]
pub struct ReplayData {
    title: String,
    summary: String,
    delta: f64,
    /// Steps applied (positions have one more).
    steps: usize,
    /// Names of the position states (of the agent with the most).
    axes: Vec<&'static str>,
    agents: Vec<AgentData>,
    leaders: Vec<LeaderData>,
    edges: Vec<EdgeData>,
    obstacles: Vec<ObstacleData>,
    /// Largest formation error, t = 0..=steps.
    formation_error: Vec<f32>,
    /// Longest program solve of each step (ms).
    solve_ms: Vec<f32>,
    /// Worst program status of each step: 0 solved, 1 inexact, 2 relaxed decay, 3 failed.
    status: Vec<u8>,
    events: Vec<Event>,
    horizons_omitted: bool,
    /// Barrier values are kept at steps 0, psi_every, 2 psi_every, ...
    psi_every: usize,
}

#[derive(Serialize)]
struct AgentData {
    name: String,
    model: &'static str,
    /// Half the distance it keeps from the agents it avoids (drawn around it).
    keep_out: Option<f32>,
    /// Position, t = 0..=steps, `dim` values each: where it was.
    positions: Vec<f32>,
    /// Where its controller measured it, likewise (empty: where it was).
    measured: Vec<f32>,
    dim: usize,
    /// Predicted positions p(0..=Tp|t) of each step's plan (empty: none).
    horizons: Vec<Vec<f32>>,
    input_names: Vec<&'static str>,
    u_min: Vec<f32>,
    u_max: Vec<f32>,
    /// Applied inputs, t = 0..steps, nu values each.
    inputs: Vec<f32>,
    barriers: Vec<BarrierData>,
}

#[derive(Serialize)]
struct BarrierData {
    label: String,
    /// psi_0..=psi_m: m + 1 values per kept step.
    levels: usize,
    psi: Vec<f32>,
}

#[derive(Serialize)]
struct LeaderData {
    name: String,
    /// Reference position, t = 0..=steps.
    positions: Vec<f32>,
    dim: usize,
}

#[derive(Serialize)]
struct EdgeData {
    /// Sender: an agent index, or a leader index when `from_leader`.
    from: usize,
    from_leader: bool,
    to: usize,
}

#[derive(Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
enum ObstacleData {
    Circle {
        name: String,
        center: Vec<f32>,
        radius: f32,
    },
    Wall {
        name: String,
        normal: Vec<f32>,
        offset: f32,
    },
}

/// A marked moment of the run.
#[derive(Serialize)]
struct Event {
    step: usize,
    /// "infeasible", "fallback", "deadlock" or "detour".
    kind: &'static str,
    agent: String,
    text: String,
}

/// Digits a number keeps on the page: a thousandth of the drawn range at worst.
const SIGNIFICANT_DIGITS: i32 = 4;

/// `v` to [`SIGNIFICANT_DIGITS`], as the `f32` whose shortest form prints them.
fn round(v: f64) -> f32 {
    if v == 0.0 || !v.is_finite() {
        return v as f32;
    }
    let scale = 10f64.powi(SIGNIFICANT_DIGITS - 1 - v.abs().log10().floor() as i32);
    ((v * scale).round() / scale) as f32
}

fn narrow(values: impl IntoIterator<Item = f64>) -> Vec<f32> {
    values.into_iter().map(round).collect()
}

impl ReplayData {
    /// The page's data for `run` of `problem`, summarised by `metrics`.
    pub fn new(problem: &Problem, run: &Run, metrics: &Metrics) -> ReplayData {
        let agents = problem.agents();
        let widest = agents.iter().max_by_key(|a| a.position_indices().len());
        let axes = widest.map_or(Vec::new(), |a| {
            let names = a.model.state_names();
            a.position_indices().iter().map(|&k| names[k]).collect()
        });
        let horizon_numbers: usize = run.predictions.iter().flatten().map(Vec::len).sum();
        let horizons_omitted = horizon_numbers > HORIZON_BUDGET;
        let psi_numbers: usize = run.barrier_values.iter().flatten().flatten().map(Vec::len).sum();
        let psi_every = psi_numbers.div_ceil(PSI_BUDGET).max(1);
        ReplayData {
            title: format!("{} ({})", problem.name(), metrics.controller),
            summary: metrics.summary(),
            delta: problem.delta(),
            steps: run.steps(),
            axes,
            agents: (0..agents.len())
                .map(|i| agent_data(problem, run, i, !horizons_omitted, psi_every))
                .collect(),
            leaders: leader_data(problem, run),
            edges: problem
                .edges()
                .iter()
                .map(|e| match e.from {
                    Node::Agent(j) => EdgeData {
                        from: j,
                        from_leader: false,
                        to: e.to,
                    },
                    Node::Leader(l) => EdgeData {
                        from: l,
                        from_leader: true,
                        to: e.to,
                    },
                })
                .collect(),
            obstacles: obstacle_data(problem),
            formation_error: narrow((0..run.states.len()).map(|t| formation_error(problem, run, t))),
            solve_ms: narrow((run.solve_times.iter()).map(|times| times.iter().copied().fold(0.0, f64::max) * 1e3)),
            status: (run.statuses.iter().zip(&run.decay_relaxations))
                .map(|(statuses, relaxations)| {
                    let failed = statuses.iter().any(|s| !s.is_usable());
                    let relaxed = relaxations.iter().any(|&r| r > 0.0);
                    let inexact = statuses.iter().any(|s| s.is_inexact());
                    if failed {
                        3
                    } else if relaxed {
                        2
                    } else {
                        u8::from(inexact)
                    }
                })
                .collect(),
            events: events(run, metrics, problem),
            horizons_omitted,
            psi_every,
        }
    }
}

fn agent_data(problem: &Problem, run: &Run, i: usize, with_horizons: bool, psi_every: usize) -> AgentData {
    let a = &problem.agents()[i];
    let position = a.position_indices();
    let keep_out = a
        .barriers
        .iter()
        .filter_map(|b| b.neighbour)
        .map(|n| n.distance)
        .reduce(f64::max);
    AgentData {
        name: a.name.clone(),
        model: a.model.name(),
        keep_out: keep_out.map(|d| round(d / 2.0)),
        positions: narrow(run.states.iter().flat_map(|x| position.iter().map(|&k| x[i][k]))),
        measured: narrow(run.measured.iter().flat_map(|x| position.iter().map(|&k| x[i][k]))),
        dim: position.len(),
        horizons: match with_horizons {
            true => (run.predictions.iter())
                .map(|p| p.get(i).map_or(Vec::new(), |p| narrow(p.iter().copied())))
                .collect(),
            false => Vec::new(),
        },
        input_names: a.model.input_names().to_vec(),
        u_min: narrow(a.u_min.iter().copied()),
        u_max: narrow(a.u_max.iter().copied()),
        inputs: narrow(run.inputs.iter().flat_map(|u| u[i].iter().copied())),
        barriers: (a.barriers.iter().enumerate())
            .map(|(b, barrier)| BarrierData {
                label: barrier.label.clone(),
                levels: barrier.barrier.relative_degree() + 1,
                psi: narrow((run.barrier_values.iter().step_by(psi_every)).flat_map(|v| v[i][b].iter().copied())),
            })
            .collect(),
    }
}

/// Each leader's reference at the position states of the first agent that follows it.
fn leader_data(problem: &Problem, run: &Run) -> Vec<LeaderData> {
    (problem.leaders().iter().enumerate())
        .map(|(l, leader)| {
            let follower = problem.edges().iter().find(|e| e.from == Node::Leader(l));
            let position = follower.map_or(&[][..], |e| problem.agents()[e.to].position_indices());
            let at = |t: usize| leader.reference.at(t as f64 * problem.delta());
            LeaderData {
                name: leader.name.clone(),
                positions: narrow((0..run.states.len()).flat_map(|t| {
                    let x = at(t);
                    position.iter().map(move |&k| x[k]).collect::<Vec<_>>()
                })),
                dim: position.len(),
            }
        })
        .collect()
}

/// Obstacles with a declared shape; a barrier without a role is a general
/// state constraint with nothing to draw.
fn obstacle_data(problem: &Problem) -> Vec<ObstacleData> {
    (problem.obstacles().iter())
        .filter_map(|o| {
            let name = o.name.clone();
            match o.shape.as_ref()? {
                Shape::Circle { center, radius } => Some(ObstacleData::Circle {
                    name,
                    center: narrow(center.iter().copied()),
                    radius: round(*radius),
                }),
                Shape::Wall { normal, offset } => Some(ObstacleData::Wall {
                    name,
                    normal: narrow(normal.iter().copied()),
                    offset: round(*offset),
                }),
            }
        })
        .collect()
}

fn events(run: &Run, metrics: &Metrics, problem: &Problem) -> Vec<Event> {
    let mut events: Vec<Event> = (run.fallbacks.iter())
        .map(|f| Event {
            step: f.step,
            kind: "fallback",
            agent: f.agent.clone(),
            text: f.to_string(),
        })
        .collect();
    events.extend(run.detours.iter().map(|&(step, i)| Event {
        step,
        kind: "detour",
        agent: problem.agents()[i].name.clone(),
        text: "stalled: detour of its formation reference begun".into(),
    }));
    events.extend(metrics.deadlocks.iter().map(|d| Event {
        step: d.step,
        kind: "deadlock",
        agent: d.agent.clone(),
        text: match &d.nearest_barrier {
            Some(b) => format!("at rest away from its place in the formation ({b})"),
            None => "at rest away from its place in the formation".into(),
        },
    }));
    if let Outcome::Infeasible { step, agent, cause } = &run.outcome {
        events.push(Event {
            step: *step,
            kind: "infeasible",
            agent: agent.clone(),
            text: format!("run stopped: {cause}"),
        });
    }
    if let Outcome::Interrupted { step } = &run.outcome {
        events.push(Event {
            step: *step,
            kind: "interrupted",
            agent: "all".into(),
            text: "run stopped on request (interrupted)".into(),
        });
    }
    events.sort_by_key(|e| e.step);
    events
}

#[cfg(test)]
mod tests {
    use super::round;

    #[test]
    fn numbers_keep_four_significant_digits() {
        assert_eq!(round(1.23456), 1.235);
        assert_eq!(round(-0.000123456), -0.0001235);
        assert_eq!(round(98765.4), 98770.0);
        assert_eq!(round(0.0), 0.0);
        assert!(round(f64::NAN).is_nan());
        assert_eq!(
            serde_json::to_string(&[round(0.1), round(2.0 / 3.0)]).unwrap(),
            "[0.1,0.6667]"
        );
    }
}
