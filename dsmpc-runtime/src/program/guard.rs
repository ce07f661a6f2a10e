//! The inter-agent guard: the one row that turns avoidance from estimates
//! into a guarantee on the true trajectories.
//!
//! An avoidance barrier's psi chain sees the other agent j where j's estimate
//! puts it, but j does not follow its estimate exactly. The guard constrains
//! the first predicted position that agent i's input u(0) decides, p_i(m)
//! with m the barrier's relative degree, against every position j can reach
//! at that stage, whatever it does:
//!
//!   ||p_i(m) - c_j|| >= d + r_j,
//!
//! where the ball (c_j, r_j) covers j's reachable positions at stage m from
//! the state its estimate starts at (centre: the inputs' midpoints; radius:
//! the farthest vertex of the input box). Then ||p_i(t+m) - p_j(t+m)|| >= d
//! on the true trajectories at every step at which i applies a solved plan,
//! by agent i alone: a neighbour that falls back, fails or sends stale
//! estimates is covered too. Positions before stage m are fixed by the
//! current states (the scenario loader checks them at the start).
//!
//! The row is the barrier's own h with the other's position and its distance
//! parameter (the last one) replaced. For `agent_distance`,
//! h = ||p - q||^2 - dmin^2 is convex in p, so its linearisation
//! under-estimates it and the linearised row is conservative; the convex
//! iteration also checks the guard on the true rollout and refuses a plan
//! that violates it.

use super::layout::{Columns, Rows, Sink};
use super::spec::StepInput;
use super::Work;
use crate::declarations::BarrierRole;
use crate::moving_chain::Buffers;
use crate::problem::{Agent, BarrierUse};
use crate::sparse::Slot;

/// The conic program asks this much more distance (m) than the guard, so a
/// solve at the conic solver's tolerance still meets the guard exactly.
pub const BACKOFF: f64 = 1e-3;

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

/// The parameters of the guard row: the barrier's parameters with the
/// neighbour's position from `neighbour_state` and the guard's `distance`.
pub fn params<'a>(
    b: &'a BarrierUse,
    position: &[usize],
    neighbour_state: &[f64],
    distance: f64,
    out: &'a mut Vec<f64>,
) -> &'a [f64] {
    b.params_at(position, Some(neighbour_state), out);
    if let BarrierRole::BetweenAgents { distance: slot, .. } = b.barrier.role() {
        out[slot] = distance;
    }
    out
}

/// The ball covering agent `a`'s positions after `steps` steps from `start`
/// over the vertices of the input box for the first `free` inputs (the ones
/// that can move the position at that step). Exact for linear models (the
/// distance is convex and the reachable set a polytope, so its farthest point
/// is a vertex's image); for the built-in nonlinear vehicles the positions
/// reachable in one step span an arc of less than a degree, whose farthest
/// points are its ends.
pub fn reach(a: &Agent, start: &[f64], steps: usize, free: usize) -> Reach {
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
    reach(other, start, steps, free)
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

/// The smallest guard value h over an agent's guarded barriers, for its
/// trajectory `x` = x(0..=tp), the others' trajectories `targets` (by
/// slot) and their reaches ([`target`]).
pub fn smallest_margin(
    a: &Agent,
    tp: usize,
    x: &[f64],
    targets: &[Vec<f64>],
    reaches: &[Reach],
    buffers: &mut Buffers,
) -> f64 {
    let (nx, position) = (a.nx(), a.position_indices());
    let Buffers {
        params: scratch, grad, ..
    } = buffers;
    grad.resize(nx, 0.0);
    let mut smallest = f64::INFINITY;
    for (order, j) in guarded(a, tp) {
        let b = &a.barriers[j];
        let s = stage(b);
        let (other, distance) = target(reaches, order, b, targets, nx);
        let p = params(b, position, other, distance, scratch);
        smallest = smallest.min(b.barrier.h_gradient(&x[s * nx..(s + 1) * nx], p, grad));
    }
    smallest
}

/// The guard rows of one block: h(x(stage)) >= 0 at the guard distance
/// (plus [`BACKOFF`]), linearised at the iterate, one per guarded barrier.
pub struct Guards {
    row: usize,
    guards: Vec<GuardRow>,
}

/// The row of one guarded barrier.
struct GuardRow {
    /// Index among the avoidance barriers (into `StepInput::reach`).
    order: usize,
    barrier: usize,
    stage: usize,
    /// (index into dh/dx, slot).
    x: Vec<(usize, Slot)>,
}

impl Guards {
    /// Declares block `bi`'s rows (the loader rejects avoidance with Tp
    /// below the relative degree).
    pub fn layout(rows: &mut Rows, cols: &Columns, bi: usize, a: &Agent, tp: usize) -> Guards {
        let row = rows.next();
        let guards = guarded(a, tp)
            .map(|(order, j)| {
                let bu = &a.barriers[j];
                let r = rows.push(0.0);
                let h_pattern = bu.barrier.gradient_pattern().1;
                let x = (0..a.nx())
                    .filter(|&i| h_pattern[i])
                    .map(|i| (i, rows.entry(r, cols.x(bi, stage(bu), i))))
                    .collect();
                GuardRow {
                    order,
                    barrier: j,
                    stage: stage(bu),
                    x,
                }
            })
            .collect();
        Guards { row, guards }
    }

    /// Writes h + gx (x - xbar) >= 0 at each guarded stage, against block
    /// `bi`'s neighbours' reaches in `input`.
    pub fn assemble(&self, out: &mut Sink, a: &Agent, bi: usize, xbar: &[f64], input: &StepInput, work: &mut Work) {
        let (nx, position) = (a.nx(), a.position_indices());
        let Work {
            gx, params: scratch, ..
        } = work;
        gx.resize(nx, 0.0);
        for (g, guard) in self.guards.iter().enumerate() {
            let bu = &a.barriers[guard.barrier];
            let at = &xbar[guard.stage * nx..(guard.stage + 1) * nx];
            let (other, distance) = target(input.reaches(bi), guard.order, bu, &input.targets, nx);
            let params = params(bu, position, other, distance + BACKOFF, scratch);
            let value = bu.barrier.h_gradient(at, params, gx);
            out.b[self.row + g] = value - gx.iter().zip(at).map(|(g, x)| g * x).sum::<f64>();
            for &(e, s) in &guard.x {
                out.set(s, -gx[e]);
            }
        }
    }

    /// Switches the rows off (`super::RELAXED` added to their bounds).
    pub fn relax(&self, b: &mut [f64]) {
        let rows = self.row..self.row + self.guards.len();
        b[rows].iter_mut().for_each(|v| *v += super::RELAXED);
    }
}
