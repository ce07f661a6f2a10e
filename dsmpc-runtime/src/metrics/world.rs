//! How a run went in a world that is not the model, measured on what
//! happened (`docs/reference/metrics.md#in-a-world`): the times an agent was
//! outside a safe set, how deep and how long, whether it came back; the
//! largest miss of the controllers' one-step predictions; the longest run
//! of steps an agent spent on its plan of record; arrival averaged over the
//! run's end, where a disturbance keeps the place error from settling.

use super::measures::{agent_gaps, edge_errors, VIOLATION};
use crate::problem::Problem;
use crate::simulation::{Run, CENTRALISED};

/// An agent has arrived when its position is this near its place (m), on
/// average over the run's last [`ARRIVAL_WINDOW`].
pub const ARRIVAL_TOLERANCE: f64 = 0.1;

/// The end of a run over which arrival is averaged (s).
pub const ARRIVAL_WINDOW: f64 = 2.0;

/// The episodes in which an agent was outside a safe set: a barrier it
/// keeps (h < 0) or a distance to another agent less than asked.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Violations {
    /// Episodes: maximal runs of steps of one agent outside.
    pub episodes: usize,
    /// Of those, the ones that ended before the run did.
    pub recovered: usize,
    /// The lowest value outside (h, or the distance less the one asked).
    pub worst: Option<f64>,
    /// The longest episode (s).
    pub longest_s: f64,
    /// All episodes together (agent-seconds).
    pub total_s: f64,
}

/// The violations of `run`, at every step's state.
pub fn violations(problem: &Problem, run: &Run) -> Violations {
    let n = problem.agents().len();
    let delta = problem.delta();
    let mut found = Violations::default();
    // Each agent's current episode: its length in steps.
    let mut open = vec![0usize; n];
    for t in 0..run.steps() {
        let mut lowest = vec![f64::INFINITY; n];
        for (i, barriers) in run.barrier_values[t].iter().enumerate() {
            for h in barriers.iter().filter_map(|psi| psi.first()).filter(|h| h.is_finite()) {
                lowest[i] = lowest[i].min(*h);
            }
        }
        agent_gaps(problem, &run.states[t], |i, j, gap| {
            lowest[i] = lowest[i].min(gap);
            lowest[j] = lowest[j].min(gap);
        });
        for (i, &h) in lowest.iter().enumerate() {
            if h < VIOLATION {
                found.worst = Some(found.worst.map_or(h, |w| w.min(h)));
                found.episodes += usize::from(open[i] == 0);
                open[i] += 1;
                found.total_s += delta;
                found.longest_s = found.longest_s.max(open[i] as f64 * delta);
            } else {
                found.recovered += usize::from(open[i] > 0);
                open[i] = 0;
            }
        }
    }
    found
}

/// The largest distance between where an agent's plan put it one step
/// ahead and where it was (m), the plan moved to start where the agent was
/// measured (a plan of record starts where it was predicted); `None`
/// without plans.
pub fn largest_prediction_error(problem: &Problem, run: &Run) -> Option<f64> {
    let measured = if run.measured.is_empty() {
        &run.states
    } else {
        &run.measured
    };
    let mut largest: Option<f64> = None;
    for (t, plans) in run.predictions.iter().enumerate() {
        for (i, plan) in plans.iter().enumerate() {
            let position = problem.agents()[i].position_indices();
            let (d, now, next) = (position.len(), &measured[t][i], &run.states[t + 1][i]);
            let (Some(start), Some(ahead)) = (plan.get(..d), plan.get(d..2 * d)) else {
                continue;
            };
            let miss = (position.iter().enumerate())
                .map(|(c, &k)| (ahead[c] - start[c] + now[k] - next[k]).powi(2))
                .sum::<f64>()
                .sqrt();
            if miss.is_finite() {
                largest = Some(largest.map_or(miss, |l| l.max(miss)));
            }
        }
    }
    largest
}

/// The longest run of consecutive steps an agent applied its plan of
/// record (a fallback or a deferred plan), in s.
pub fn longest_on_record(problem: &Problem, run: &Run) -> f64 {
    let agents = problem.agents();
    let mut on = vec![vec![false; agents.len()]; run.steps()];
    for f in run.fallbacks.iter().filter(|f| f.step < run.steps()) {
        for (i, a) in agents.iter().enumerate() {
            on[f.step][i] |= f.agent == a.name || f.agent == CENTRALISED;
        }
    }
    for &(t, i) in run.deferrals.iter().filter(|d| d.0 < run.steps()) {
        on[t][i] = true;
    }
    let mut longest = 0;
    for i in 0..agents.len() {
        let mut streak = 0;
        for step in &on {
            streak = if step[i] { streak + 1 } else { 0 };
            longest = longest.max(streak);
        }
    }
    longest as f64 * problem.delta()
}

/// The largest over agents of its position's distance from its place (the
/// largest over its edges), averaged over the run's last
/// [`ARRIVAL_WINDOW`]; `None` for an agent without edges only.
pub fn arrival_error(problem: &Problem, run: &Run) -> Option<f64> {
    let last = run.states.len() - 1;
    let window = ((ARRIVAL_WINDOW / problem.delta()).round() as usize).clamp(1, last + 1);
    let mut sums = vec![None::<f64>; problem.agents().len()];
    for t in last + 1 - window..=last {
        let mut worst = vec![None::<f64>; sums.len()];
        for (i, y) in edge_errors(problem, run, t) {
            let position = problem.agents()[i].position_indices();
            let e = position.iter().map(|&k| y[k] * y[k]).sum::<f64>().sqrt();
            worst[i] = Some(worst[i].map_or(e, |w| w.max(e)));
        }
        for (sum, w) in sums.iter_mut().zip(worst) {
            if let Some(w) = w {
                *sum = Some(sum.unwrap_or(0.0) + w);
            }
        }
    }
    (sums.into_iter().flatten()).map(|s| s / window as f64).reduce(f64::max)
}
