//! Deadlock resolution by a temporary detour of the reference: an agent that
//! has stood still for [`STALL_STEPS`] steps away from its place (where its
//! in-edges put it, behind a leader or in a formation) has its references
//! moved sideways for [`DETOUR_STEPS`] steps (`StepInput::reference_shift`:
//! the cost and the terminal set see them moved, the safety rows the others
//! as they are). Which way depends on what holds it.
//!
//! - **An obstacle barrier blocks the straight way to the target** (h < 0
//!   somewhere on it). Barrier-based controllers stall where the barrier's
//!   gradient opposes the way to the target (Grover, Bai, Boulding and
//!   Sukhatme, "Deadlock analysis and resolution for multi-robot systems",
//!   2020: symmetric configurations are equilibria of the closed loop); the
//!   standard remedy perturbs the reference, not the safety constraint
//!   (Wang, Ames and Egerstedt 2017). The reference moves along the blocking
//!   barrier's tangent (its position gradient turned by +90 degrees, the
//!   same hand for every agent and obstacle, so agents do not meet head on),
//!   by the distance to the target.
//! - **Nothing blocks it**: the stall is the vehicle's own. At rest, an
//!   agent whose cost does not fall along any direction it can move in has
//!   its position error where it cannot move directly: a unicycle's side.
//!   With quadratic costs the program's optimum is then to stay, since the
//!   turn-drive-turn-back manoeuvre costs in proportion to the error and
//!   gains in proportion to its square (Mueller and Worthmann, "Quadratic
//!   costs do not always work in MPC", 2017). The reference moves
//!   perpendicular to the error (the direction the vehicle can move, turned
//!   by +90 degrees) by the larger of the distance to the target and the
//!   distance the agent can cover in one horizon ([`reach`] over the
//!   horizon): the agent drives, and a moving unicycle corrects a sideways
//!   error by steering, then drives back.
//!
//! Only the cost's reference moves: the DHCBF rows, the guards and the
//! bounds are those of every other step, so every safety guarantee holds;
//! the DCLF terminal bound restarts from the new reference (as at t = 0)
//! when a detour begins and when it ends.

use crate::metrics::{CONVERGENCE_TOLERANCE, REST_DISTANCE};
use crate::problem::{Agent, BarrierUse, Node, Problem};
use crate::simulation::Run;
use crate::solver::reach;

/// Steps an agent must stand still (within [`REST_DISTANCE`]) away from its
/// place before a detour starts.
pub const STALL_STEPS: usize = 10;

/// Steps a detour lasts.
pub const DETOUR_STEPS: usize = 30;

/// Points of the straight way to the target at which the obstacle barriers
/// are evaluated, to tell whether one of them blocks it.
const SEGMENT_SAMPLES: usize = 16;

/// One agent's detour: the shift of its references and when it ends.
#[derive(Clone, Debug, PartialEq)]
pub struct Detour {
    /// Added to the position states of its references (`StepInput::reference_shift`).
    pub shift: Vec<f64>,
    /// The first step without it.
    pub until: usize,
}

/// Where agent `i`'s in-edges put it at step t, less where it is: the mean
/// over its edges of the source's position (a leader's reference, an
/// agent's state as heard) plus the offset. `None` when no source is known.
pub(super) fn place_error(problem: &Problem, run: &Run, i: usize, t: usize) -> Option<Vec<f64>> {
    let position = problem.agents[i].position_indices();
    let now = &run.states[t][i];
    let places: Vec<Vec<f64>> = (problem.in_edges(i))
        .map(|e| {
            let source = match e.from {
                Node::Leader(l) => problem.leaders[l].reference.at(t as f64 * problem.delta),
                Node::Agent(j) => run.states[t][j].clone(),
            };
            position
                .iter()
                .map(|&k| source[k] + e.offset[k] - now[k])
                .collect::<Vec<f64>>()
        })
        .filter(|p| p.iter().all(|v| v.is_finite()))
        .collect();
    let n = places.len() as f64;
    (n > 0.0).then(|| {
        (0..position.len())
            .map(|d| places.iter().map(|p| p[d]).sum::<f64>() / n)
            .collect()
    })
}

/// The shift to apply now for agent `i` at step `t`, if it has just stalled:
/// `None` when it moves or is in place. Its place is where its in-edges put
/// it, a formation follower's as well as a leader's follower's.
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
    let target = place_error(problem, run, i, t)?;
    let distance = target.iter().map(|v| v * v).sum::<f64>().sqrt();
    if moved >= REST_DISTANCE || distance <= CONVERGENCE_TOLERANCE {
        return None;
    }
    let tp = problem.tuning.tp;
    let (along, length) = match blocking_barrier(a, now, &target) {
        Some(gradient) => (gradient, distance),
        None => (target, distance.max(reach::ball(a, now, tp, tp).radius)),
    };
    let norm = (along[0] * along[0] + along[1] * along[1]).sqrt();
    if norm == 0.0 || !norm.is_finite() {
        return None;
    }
    // Turned by +90 degrees in the plane of the first two position states.
    let mut shift = vec![0.0; a.nx()];
    shift[position[0]] = -along[1] / norm * length;
    shift[position[1]] = along[0] / norm * length;
    Some(shift)
}

/// The position gradient at `now` of the obstacle barrier that blocks the
/// straight way to the target (`error`: target minus position), if one does:
/// h < 0 somewhere on that segment (the one with the smallest h at `now`
/// where several do).
fn blocking_barrier(a: &Agent, now: &[f64], error: &[f64]) -> Option<Vec<f64>> {
    let position = a.position_indices();
    let (mut point, mut scratch) = (now.to_vec(), vec![0.0; a.nx()]);
    let mut blocks = |b: &BarrierUse| {
        (1..=SEGMENT_SAMPLES).any(|s| {
            let f = s as f64 / SEGMENT_SAMPLES as f64;
            position.iter().zip(error).for_each(|(&k, e)| point[k] = now[k] + f * e);
            b.barrier.h_gradient(&point, &b.params, &mut scratch) < 0.0
        })
    };
    let mut gradient = vec![0.0; a.nx()];
    let (_, g) = (a.barriers.iter().filter(|b| b.neighbour.is_none() && blocks(b)))
        .map(|b| {
            let h = b.barrier.h_gradient(now, &b.params, &mut gradient);
            (h, position.iter().map(|&k| gradient[k]).collect::<Vec<f64>>())
        })
        .min_by(|x, y| x.0.total_cmp(&y.0))?;
    Some(g)
}

#[cfg(test)]
mod tests {
    #![allow(dead_code)] // the declarations' typed functions go unused here
    use super::blocking_barrier;
    use crate::problem::{Agent, BarrierUse, Weight};
    use nalgebra::DMatrix;

    #[crate::model(position = [x, y])]
    mod planar {
        pub struct State {
            pub x: f64,
            pub y: f64,
        }
        pub struct Input {
            pub vx: f64,
            pub vy: f64,
        }
        pub fn step(s: &State, u: &Input) -> State {
            State {
                x: s.x + u.vx,
                y: s.y + u.vy,
            }
        }
    }

    #[crate::barrier(model = planar)]
    mod disk {
        use super::planar::State;
        pub struct Params {
            pub cx: f64,
            pub cy: f64,
            pub r: f64,
        }
        pub fn h(s: &State, d: &Params) -> f64 {
            (s.x - d.cx).powi(2) + (s.y - d.cy).powi(2) - d.r * d.r
        }
    }

    #[crate::lyapunov(model = planar)]
    mod square {
        use super::planar::State;
        pub fn v(y: &State) -> f64 {
            y.x * y.x + y.y * y.y
        }
    }

    fn agent_among(disks: &[[f64; 3]]) -> Agent {
        let disk = |d: &[f64; 3]| BarrierUse {
            label: format!("disk at {}, {}", d[0], d[1]),
            barrier: &disk::Barrier,
            params: d.to_vec(),
            phi: vec![0.5],
            neighbour: None,
        };
        Agent {
            name: "a".into(),
            model: &planar::Model,
            params: Vec::new(),
            x0: vec![0.0, 0.0],
            x_min: vec![f64::NEG_INFINITY; 2],
            x_max: vec![f64::INFINITY; 2],
            u_min: vec![-1.0; 2],
            u_max: vec![1.0; 2],
            q: Weight::identity(2),
            r: Weight::identity(2),
            k: DMatrix::zeros(2, 2),
            lyapunov: &square::Lyapunov,
            lyapunov_params: Vec::new(),
            barriers: disks.iter().map(disk).collect(),
            encounters: None,
            plant: None,
        }
    }

    #[test]
    fn a_disk_on_the_straight_way_to_the_target_blocks_it() {
        // At the origin, target at (4, 0): the disk at (2, 0) lies across the
        // way, the one at (2, 3) beside it.
        let a = agent_among(&[[2.0, 3.0, 0.5], [2.0, 0.0, 0.5]]);
        let g = blocking_barrier(&a, &[0.0, 0.0], &[4.0, 0.0]).expect("blocked");
        // The gradient of the blocking disk's h at the origin: 2 (x - c).
        assert_eq!(g, vec![-4.0, 0.0]);
        let clear = agent_among(&[[2.0, 3.0, 0.5]]);
        assert_eq!(blocking_barrier(&clear, &[0.0, 0.0], &[4.0, 0.0]), None);
        // A disk behind the target does not block the way to it.
        let behind = agent_among(&[[6.0, 0.0, 0.5]]);
        assert_eq!(blocking_barrier(&behind, &[0.0, 0.0], &[4.0, 0.0]), None);
    }

    #[test]
    fn of_two_blocking_disks_the_nearest_gives_the_tangent() {
        let a = agent_among(&[[3.0, 0.0, 0.5], [1.0, 0.2, 0.5]]);
        let g = blocking_barrier(&a, &[0.0, 0.0], &[4.0, 0.0]).expect("blocked");
        assert_eq!(g, vec![-2.0, -0.4]);
    }
}
