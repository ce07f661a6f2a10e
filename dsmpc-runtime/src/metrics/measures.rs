//! What one recorded state says, for the metrics of a whole run and of a
//! run in a world alike: the formation's edge errors and the distances
//! between agents that avoid each other.

use crate::problem::Problem;
use crate::proximity::{Bounds, Grid};
use crate::simulation::{node_state, Run};

/// A barrier value below this counts as broken: the solver's tolerance
/// (1e-6 on the rows it meets) is not.
pub const VIOLATION: f64 = -1e-6;

/// Agents farther apart than this many times the distance they keep are
/// not measured for `min_agent_d` unless joined by an edge (a grid finds
/// the nearer pairs without looking at all of them).
const AGENT_GAP_REACH: f64 = 5.0;

/// y_ij(t) = x_i(t) - x_j(t) - d_ij for every edge, with the edge's agent index.
pub fn edge_errors(problem: &Problem, run: &Run, t: usize) -> Vec<(usize, Vec<f64>)> {
    problem
        .edges
        .iter()
        .map(|e| {
            let xj = node_state(problem, run, e.from, t);
            let y = run.states[t][e.to]
                .iter()
                .zip(&xj)
                .zip(&e.offset)
                .map(|((xi, xj), d)| xi - xj - d)
                .collect();
            (e.to, y)
        })
        .collect()
}

/// Calls `note(i, j, gap)` with the distance between agents i and j less
/// the distance they keep, at `states`, for every pair `smallest_agent_gap`
/// measures (a pair joined by an edge as often as its edges).
pub fn agent_gaps(problem: &Problem, states: &[Vec<f64>], mut note: impl FnMut(usize, usize, f64)) {
    let position = |i: usize| -> Vec<f64> {
        problem.agents[i]
            .position_indices()
            .iter()
            .map(|&k| states[i][k])
            .collect()
    };
    let gap = |p: &[f64], q: &[f64]| p.iter().zip(q).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
    for (i, a) in problem.agents.iter().enumerate() {
        for n in a.barriers.iter().filter_map(|b| b.neighbour) {
            note(i, n.agent, gap(&position(i), &position(n.agent)) - n.distance);
        }
    }
    let distance = (problem.agents.iter())
        .filter_map(|a| a.encounters.as_ref())
        .map(|e| e.distance)
        .reduce(f64::min);
    let Some(distance) = distance else { return };
    let points: Vec<Vec<f64>> = (0..problem.agents.len()).map(position).collect();
    let boxes: Vec<Option<Bounds>> = (problem.agents.iter().zip(&points))
        .map(|(a, p)| Bounds::of(p, a.position_indices().len()).filter(|_| a.encounters.is_some()))
        .collect();
    let grid = Grid::new(boxes.clone(), distance);
    let mut found = Vec::new();
    for (i, b) in boxes.iter().enumerate() {
        let (Some(b), Some(e)) = (b, &problem.agents[i].encounters) else {
            continue;
        };
        grid.near(&b.grown(AGENT_GAP_REACH * e.distance), &mut found);
        let linked = |j: usize| (problem.agents[i].barriers.iter()).any(|x| x.neighbour.is_some_and(|n| n.agent == j));
        for &j in found.iter().filter(|&&j| j > i && !linked(j)) {
            note(i, j, gap(&points[i], &points[j]) - e.distance);
        }
    }
}
