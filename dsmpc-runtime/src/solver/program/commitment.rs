//! The commitment rows (`docs/method.md#commitments`): between agents, the
//! promise the backup rows make for obstacles.
//!
//! An agent's commitment is the plan it follows with its backup tail: the
//! positions it will occupy at every future step if it never plans again
//! (at rest at the end). Each agent's new plan must keep its distance from
//! the commitments it keeps ([`kept`]: its formation neighbours', and the
//! nearest others' in its encounter slots) at every stage
//! k = 1..Tp (here, as h(x(k)) >= 0 with the other's committed position at
//! k) and along its own backup tail (`backup.rs`). A new plan becomes the
//! agent's commitment only once it is checked against the others' new
//! plans (`controllers/commitments.rs`); otherwise the agent keeps its old
//! commitment, shifted, which keeps every distance by induction.
//!
//! The rows ask the guard's [`BACKOFF`] beyond the distance, so that a solve
//! at the conic solver's tolerance keeps the distance exactly; but not at a
//! stage whose position no input moves (x(1) of a model whose position
//! integrates a velocity): there the row asks the distance itself, which the
//! plan of record keeps. Asking more there would make every program of two
//! agents at rest within the backoff of each other infeasible, and them
//! stay so for ever. For
//! `agent_distance`, h = ||p - q||^2 - d^2 is convex in p, so its
//! linearisation under-estimates it and the linearised row is conservative;
//! the convex iteration checks the rows on the true rollout
//! ([`smallest_margin`]). A formation neighbour without a commitment (none
//! heard this round) is guarded by its reach instead (`guard.rs`).

use super::guard::BACKOFF;
use super::layout::{Columns, Rows, Sink};
use super::spec::StepInput;
use super::work::{Work, RELAXED};
use crate::moving_chain::Buffers;
use crate::problem::{Agent, BarrierUse};
use crate::sparse::Slot;

/// The position of a commitment `c` (positions of `dim` values from
/// stage 0) at stage k: its last one once it has ended (at rest).
pub fn at(c: &[f64], dim: usize, k: usize) -> &[f64] {
    let last = c.len() / dim - 1;
    let k = k.min(last);
    &c[k * dim..(k + 1) * dim]
}

/// The commitments an agent keeps its distance from, in the order of
/// `BlockInput::commitments`, with the distance: one per avoidance barrier
/// (the agents joined to it by an edge), then one per encounter slot (the
/// nearest of the others, `controllers/encounters.rs`).
pub fn kept(a: &Agent) -> impl Iterator<Item = (usize, f64)> + '_ {
    let neighbours = a.barriers.iter().filter_map(|b| b.neighbour).map(|n| n.distance);
    let slots = (a.encounters.iter()).flat_map(|e| std::iter::repeat_n(e.distance, e.slots));
    neighbours.chain(slots).enumerate()
}

/// The barrier that measures an agent's distance from the others: its
/// inter-agent barrier (one per model, its parameters all filled in from
/// the other's position and the distance).
pub fn inter_agent(a: &Agent) -> Option<&BarrierUse> {
    let neighbours = a.barriers.iter().find(|b| b.neighbour.is_some());
    neighbours.or(a.encounters.as_ref().map(|e| &e.barrier))
}

/// h of inter-agent barrier `b` at state x against the committed position
/// `q` at `distance`, with its gradient in `gx`.
pub fn h_against(b: &BarrierUse, x: &[f64], q: &[f64], distance: f64, scratch: &mut Vec<f64>, gx: &mut [f64]) -> f64 {
    let identity: [usize; 3] = [0, 1, 2];
    let p = b.params_with(&identity[..q.len()], q, distance, scratch);
    b.barrier.h_gradient(x, p, gx)
}

/// The commitment rows of one block: per commitment kept and stage one row.
pub struct Commitments {
    row: usize,
    /// Per row: (index among the commitments kept, distance asked, stage,
    /// slots of x(stage)).
    rows: Vec<(usize, f64, usize, Vec<(usize, Slot)>)>,
}

/// Whether the states of `a` that `pattern` marks are moved by no input at
/// the next stage (their rows of df/du are structurally zero).
fn unmoved_by_inputs(a: &Agent, pattern: &[bool]) -> bool {
    let (nx, dfdu) = (a.nx(), a.model.jacobian_pattern().1);
    (0..nx)
        .filter(|&i| pattern[i])
        .all(|i| (0..a.nu()).all(|j| !dfdu[j * nx + i]))
}

impl Commitments {
    /// Declares block `bi`'s rows.
    pub fn layout(rows: &mut Rows, cols: &Columns, bi: usize, a: &Agent, tp: usize) -> Commitments {
        let row = rows.next();
        let mut out = Vec::new();
        let Some(barrier) = inter_agent(a) else {
            return Commitments { row, rows: out };
        };
        let pattern = barrier.barrier.gradient_pattern().1;
        let first_fixed = unmoved_by_inputs(a, pattern);
        for (order, distance) in kept(a) {
            for k in 1..=tp {
                let r = rows.push(0.0);
                let x = (0..a.nx())
                    .filter(|&i| pattern[i])
                    .map(|i| (i, rows.entry(r, cols.x(bi, k, i))))
                    .collect();
                let asked = if k == 1 && first_fixed {
                    distance
                } else {
                    distance + BACKOFF
                };
                out.push((order, asked, k, x));
            }
        }
        Commitments { row, rows: out }
    }

    /// Writes h + gx (x - xbar) >= 0 against each committed position; a
    /// commitment not heard (or a slot not filled) asks nothing.
    pub fn assemble(&self, out: &mut Sink, a: &Agent, bi: usize, xbar: &[f64], input: &StepInput, work: &mut Work) {
        let (nx, dim) = (a.nx(), a.position_indices().len());
        let Work {
            gx, params: scratch, ..
        } = work;
        gx.resize(nx, 0.0);
        let commitments = &input.blocks[bi].commitments;
        for (r, (order, distance, k, slots)) in self.rows.iter().enumerate() {
            let (Some(c), Some(barrier)) = (commitments.get(*order).filter(|c| !c.is_empty()), inter_agent(a)) else {
                out.b[self.row + r] = RELAXED;
                slots.iter().for_each(|&(_, s)| out.set(s, 0.0));
                continue;
            };
            let x = &xbar[k * nx..(k + 1) * nx];
            let value = h_against(barrier, x, at(c, dim, *k), *distance, scratch, gx);
            out.b[self.row + r] = value - gx.iter().zip(x).map(|(g, x)| g * x).sum::<f64>();
            for &(e, s) in slots {
                out.set(s, -gx[e]);
            }
        }
    }

    /// Switches the rows off ([`RELAXED`] added to their bounds).
    pub fn relax(&self, b: &mut [f64]) {
        let rows = self.row..self.row + self.rows.len();
        b[rows].iter_mut().for_each(|v| *v += RELAXED);
    }
}

/// The smallest h over the stages 1..=tp of trajectory `x` against the
/// commitments (infinite without any).
pub fn smallest_margin(a: &Agent, tp: usize, x: &[f64], commitments: &[Vec<f64>], work: &mut Buffers) -> f64 {
    let (nx, dim) = (a.nx(), a.position_indices().len());
    let Buffers {
        grad: gx,
        params: scratch,
        ..
    } = work;
    gx.resize(nx, 0.0);
    let Some(barrier) = inter_agent(a) else {
        return f64::INFINITY;
    };
    let mut smallest = f64::INFINITY;
    for (order, distance) in kept(a) {
        let Some(c) = commitments.get(order).filter(|c| !c.is_empty()) else {
            continue;
        };
        for k in 1..=tp {
            let h = h_against(barrier, &x[k * nx..(k + 1) * nx], at(c, dim, k), distance, scratch, gx);
            smallest = smallest.min(h);
        }
    }
    smallest
}
