//! Where another agent can be: the ball that covers the positions it can
//! reach at the stage an inter-agent guard constrains, whatever it does,
//! and the guard's value against it. The guard rows (`program/guard.rs`),
//! the fallback filter and the deadlock detour all measure with it.

use crate::moving_chain::Buffers;
use crate::problem::{Agent, BarrierUse};

/// At most 2^16 vertex input sequences are enumerated for one reach radius
/// (a delay of several rounds on a model with many inputs); beyond that the
/// later free inputs are held at the first vertex, and D_j may be too small.
const MAX_VERTEX_BITS: usize = 16;

/// The stage the guard constrains: the first whose position u(0) decides.
pub fn stage(b: &BarrierUse) -> usize {
    b.barrier.relative_degree()
}

/// The guarded barriers of an agent: (index among its avoidance barriers,
/// index among all its barriers), for those whose stage is within `tp`.
pub fn guarded(a: &Agent, tp: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
    a.barriers
        .iter()
        .enumerate()
        .filter(|(_, b)| b.neighbour.is_some())
        .enumerate()
        .filter(move |(_, (_, b))| stage(b) <= tp)
        .map(|(g, (j, _))| (g, j))
}

/// The relative degree of an agent's position with respect to its input, as
/// its avoidance barriers report it (1, the most cautious, without any).
pub fn position_relative_degree(a: &Agent) -> usize {
    a.barriers
        .iter()
        .find(|b| b.neighbour.is_some())
        .map_or(1, |b| b.barrier.relative_degree())
}

/// A ball that covers the positions an agent can reach at one stage.
#[derive(Clone, Debug, PartialEq)]
pub struct Reach {
    /// The agent's state at that stage under the midpoints of its input box
    /// (the position states are the ball's centre).
    pub centre: Vec<f64>,
    /// Its radius.
    pub radius: f64,
}

/// The ball covering agent `a`'s positions after `steps` steps from `start`
/// over the vertices of the input box for the first `free` inputs (the ones
/// that can move the position at that step). Exact for linear models (the
/// distance is convex and the reachable set a polytope, so its farthest point
/// is a vertex's image); for the built-in nonlinear vehicles the positions
/// reachable in one step span an arc of less than a degree, whose farthest
/// points are its ends.
pub fn ball(a: &Agent, start: &[f64], steps: usize, free: usize) -> Reach {
    let (nx, nu) = (a.nx(), a.nu());
    let position = a.position_indices();
    let free = free.min(steps);
    let bits = (free * nu).min(MAX_VERTEX_BITS);
    let (mut x, mut next, mut u) = (start.to_vec(), vec![0.0; nx], vec![0.0; nu]);
    let mut rollout = |x: &mut Vec<f64>, input: &dyn Fn(usize, usize) -> f64| {
        x.copy_from_slice(start);
        for k in 0..steps {
            for (i, ui) in u.iter_mut().enumerate() {
                *ui = input(k, i);
            }
            a.model.step(x, &u, &a.params, &mut next);
            x.copy_from_slice(&next);
        }
    };
    rollout(&mut x, &|_, i| 0.5 * (a.u_min[i] + a.u_max[i]));
    let centre = x.clone();
    let mut radius: f64 = 0.0;
    for vertex in 0u64..(1u64 << bits) {
        rollout(&mut x, &|k, i| {
            let bit = k * nu + i;
            if bit < bits && vertex >> bit & 1 == 1 {
                a.u_max[i]
            } else {
                a.u_min[i]
            }
        });
        let d = position.iter().map(|&p| (x[p] - centre[p]).powi(2)).sum::<f64>().sqrt();
        radius = radius.max(d);
    }
    Reach { centre, radius }
}

/// The reach of the other agent `other` of avoidance barrier `b` at the
/// guarded stage, from `start`, the state its estimate was rolled out from
/// `age` rounds ago.
pub fn of_neighbour(b: &BarrierUse, other: &Agent, start: &[f64], age: usize) -> Reach {
    let steps = stage(b) + age;
    let free = (steps + 1).saturating_sub(position_relative_degree(other));
    ball(other, start, steps, free)
}

/// The other agent's state and the distance that guard `order` (barrier
/// `b`, at stage s) keeps: from `reaches` (by order), or, where none is
/// given, the estimate in `targets` at stage s and the barrier's distance (as
/// if the other followed its estimate exactly).
pub fn target<'a>(
    reaches: &'a [Reach],
    order: usize,
    b: &BarrierUse,
    targets: &'a [Vec<f64>],
    nx: usize,
) -> (&'a [f64], f64) {
    let (n, s) = match b.neighbour {
        Some(n) => (n, stage(b)),
        None => return (&[], 0.0),
    };
    match reaches.get(order) {
        Some(r) => (&r.centre, n.distance + r.radius),
        None => (&targets[n.slot][s * nx..(s + 1) * nx], n.distance),
    }
}

/// Whether guard `order` is off: its neighbour's commitment is heard
/// (`program/commitment.rs` keeps the distance from it instead).
pub fn committed(commitments: &[Vec<f64>], order: usize) -> bool {
    commitments.get(order).is_some_and(|c| !c.is_empty())
}

/// The smallest guard value h over an agent's guarded barriers whose
/// neighbour has no commitment, for its trajectory `x` = x(0..=tp), the
/// others' trajectories `targets` (by slot) and their reaches ([`target`]).
pub fn smallest_margin(
    a: &Agent,
    tp: usize,
    x: &[f64],
    targets: &[Vec<f64>],
    reaches: &[Reach],
    commitments: &[Vec<f64>],
    buffers: &mut Buffers,
) -> f64 {
    let (nx, position) = (a.nx(), a.position_indices());
    let Buffers {
        params: scratch, grad, ..
    } = buffers;
    grad.resize(nx, 0.0);
    let mut smallest = f64::INFINITY;
    for (order, j) in guarded(a, tp).filter(|&(order, _)| !committed(commitments, order)) {
        let b = &a.barriers[j];
        let s = stage(b);
        let (other, distance) = target(reaches, order, b, targets, nx);
        let p = b.params_with(position, other, distance, scratch);
        smallest = smallest.min(b.barrier.h_gradient(&x[s * nx..(s + 1) * nx], p, grad));
    }
    smallest
}
