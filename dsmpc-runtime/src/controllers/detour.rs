//! Deadlock resolution by a temporary detour of the reference: an agent that
//! has stood still for [`STALL_STEPS`] steps away from its place behind its
//! leader is pulled sideways around the obstacle barrier closest to binding.
//!
//! Barrier-based controllers stall where the barrier's gradient opposes the
//! way to the target (Grover, Bai, Boulding and Sukhatme, "Deadlock analysis
//! and resolution for multi-robot systems", 2020: symmetric configurations
//! are equilibria of the closed loop); the standard remedy perturbs the
//! reference, not the safety constraint (Wang, Ames and Egerstedt 2017).
//! Here the agent's leader reference is moved, for [`DETOUR_STEPS`] steps,
//! along the barrier's tangent (its position gradient turned by +90 degrees,
//! the same hand for every agent and obstacle, so agents do not meet head
//! on), by the distance to the target. Only the cost's reference moves: the
//! DHCBF rows, the guards and the bounds are those of every other step, so
//! every safety guarantee holds; the DCLF terminal bound restarts from the
//! new reference (as at t = 0) when a detour begins and when it ends.

use crate::metrics::{CONVERGENCE_TOLERANCE, REST_DISTANCE};
use crate::problem::{Node, Problem};
use crate::simulation::Run;

/// Steps an agent must stand still (within [`REST_DISTANCE`]) away from its
/// leader target before a detour starts.
pub const STALL_STEPS: usize = 10;

/// Steps a detour lasts.
pub const DETOUR_STEPS: usize = 30;

/// One agent's detour: the shift of its leader reference and when it ends.
#[derive(Clone, Debug, PartialEq)]
pub struct Detour {
    /// Added to the position states of its leader targets.
    pub shift: Vec<f64>,
    /// The first step without it.
    pub until: usize,
}

/// The shift to apply now for agent `i` at step `t`, if it has just stalled
/// next to an obstacle barrier: `None` when it moves, is in place, follows no
/// leader or has no obstacle barrier.
pub fn start(problem: &Problem, run: &Run, i: usize, t: usize) -> Option<Vec<f64>> {
    if t < STALL_STEPS {
        return None;
    }
    let a = &problem.agents[i];
    let position = a.position_indices();
    let now = &run.states[t][i];
    let from = |s: usize| -> f64 {
        let (x, start) = (&run.states[s][i], &run.states[t - STALL_STEPS][i]);
        position.iter().map(|&k| (x[k] - start[k]).abs()).sum()
    };
    let moved = (t - STALL_STEPS..=t).map(from).fold(0.0, f64::max);
    let target = problem.in_edges(i).find_map(|e| match e.from {
        Node::Leader(l) => {
            let r = problem.leaders[l].reference.at(t as f64 * problem.delta);
            Some(
                position
                    .iter()
                    .map(|&k| r[k] + e.offset[k] - now[k])
                    .collect::<Vec<f64>>(),
            )
        }
        Node::Agent(_) => None,
    })?;
    let distance = target.iter().map(|v| v * v).sum::<f64>().sqrt();
    if moved >= REST_DISTANCE || distance <= CONVERGENCE_TOLERANCE {
        return None;
    }
    // The obstacle barrier closest to binding, and its gradient in position.
    let mut gradient = vec![0.0; a.nx()];
    let (_, g) = (a.barriers.iter().filter(|b| b.neighbour.is_none()))
        .map(|b| {
            let h = b.barrier.h_gradient(now, &b.params, &mut gradient);
            (h, position.iter().map(|&k| gradient[k]).collect::<Vec<f64>>())
        })
        .min_by(|x, y| x.0.total_cmp(&y.0))?;
    let norm = (g[0] * g[0] + g[1] * g[1]).sqrt();
    if norm == 0.0 || !norm.is_finite() {
        return None;
    }
    // Turned by +90 degrees in the plane of the first two position states.
    let mut shift = vec![0.0; a.nx()];
    shift[position[0]] = -g[1] / norm * distance;
    shift[position[1]] = g[0] / norm * distance;
    Some(shift)
}

/// Moves the position states of agent `i`'s leader targets by `shift` at
/// every stage (targets in in-edge order, as `StepInput::targets`).
pub fn apply(problem: &Problem, i: usize, shift: &[f64], targets: &mut [Vec<f64>]) {
    let nx = shift.len();
    for (e, target) in problem.in_edges(i).zip(targets.iter_mut()) {
        if let Node::Leader(_) = e.from {
            for stage in target.chunks_mut(nx) {
                stage.iter_mut().zip(shift).for_each(|(x, s)| *x += s);
            }
        }
    }
}
