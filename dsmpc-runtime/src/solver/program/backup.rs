//! The backup rows (`docs/method.md#backup`): every plan ends where the
//! model's backup policy can take over and keep every row the plan keeps.
//!
//! From x(Tp) the backup pi (`VehicleModel::backup`, a brake within the
//! agent's input box) is rolled out until the vehicle is at rest (a fixed
//! point of the closed loop, `crate::backup::brake`), at most `steps` steps. Along that rollout each obstacle
//! barrier's safety row as the block imposes it (psi_m(x, pi(x)) >= 0 for
//! the DHCBF, h(x) >= 0 for distance constraints), the distance from each
//! neighbour's commitment (`commitment.rs`) and every finite state bound
//! must hold; at rest they hold for ever, since the state and input
//! repeat. Then the plan shifted by one step with pi's first input is again
//! a plan that keeps every row: recursive feasibility by construction.
//!
//! The rows are hard. Like the look-ahead's (`lookahead.rs`) each asks its
//! condition over one of [`SEGMENTS`] equal segments of the rollout, at the
//! step where it is closest to failing, linearised in x(Tp) through the
//! closed loop's Jacobians A + B dpi/dx; the convex iteration checks the
//! true rollout at every step ([`violation`]) and accepts no plan that
//! breaks it.

use super::bounds::finite_state_bounds;
use super::commitment::{self, h_against};
use super::guard::BACKOFF;
use super::layout::{Columns, Rows, Sink};
use super::spec::{Block, SafetyForm};
use super::work::RELAXED;
use crate::backup::{brake, Brake};
use crate::problem::{Agent, BarrierUse};
use crate::sparse::Slot;

/// Segments of the rollout, each with its rows.
const SEGMENTS: usize = 6;

/// What a row asks over its segment.
#[derive(Clone, Copy)]
enum Ask {
    /// The safety row of barrier `b` (an obstacle).
    Barrier(usize),
    /// h of the inter-agent barrier against the `order`-th commitment kept
    /// (`commitment.rs`), at `distance`.
    Commitment { order: usize, distance: f64 },
    /// sign x_i <= bound.
    Bound { i: usize, sign: f64, bound: f64 },
}

/// The backup rows of one block.
pub struct Backup {
    steps: usize,
    safety: SafetyForm,
    first_row: usize,
    /// Per row: its segment (1..=SEGMENTS) and what it asks.
    asks: Vec<(usize, Ask)>,
    /// Per row: the slots of x(Tp).
    slots: Vec<Vec<Slot>>,
}

/// Buffers of the backup's rollout and sensitivities.
#[derive(Default)]
pub struct Buffers {
    /// The rollout from x(Tp).
    brake: Brake,
    next: Vec<f64>,
    /// df/dx, df/du and the closed loop's A + B dpi/dx.
    am: Vec<f64>,
    bm: Vec<f64>,
    closed: Vec<f64>,
    /// d x(t) / d x(Tp) (nx x nx, column-major) and its update.
    s: Vec<f64>,
    s_next: Vec<f64>,
    gx: Vec<f64>,
    gu: Vec<f64>,
    scratch: Vec<f64>,
    /// Per row: the smallest value over its segment and its coefficients in x(Tp).
    worst: Vec<f64>,
    coef: Vec<f64>,
}

/// Whether a block's plans end with its model's backup: the settings ask
/// for one and the model declares one.
pub fn applies(blk: &Block, steps: usize) -> bool {
    steps > 0 && blk.agent.has_backup()
}

/// Whether segment c (1..=SEGMENTS) of a rollout of `taken` steps covers
/// step t (0-based): equal parts, each at least one step, so that a short
/// rollout's last step is constrained by every segment beyond it.
fn covers(c: usize, t: usize, taken: usize) -> bool {
    let first = ((c - 1) * taken / SEGMENTS).min(taken.saturating_sub(1));
    let end = (c * taken / SEGMENTS).max(first + 1);
    (first..end).contains(&t)
}

/// The value of a barrier's safety row at (x, u), with its gradients in
/// `gx`, `gu` (zero in u for distance rows).
fn row_value(a: &Agent, safety: SafetyForm, b: usize, x: &[f64], u: &[f64], gx: &mut [f64], gu: &mut [f64]) -> f64 {
    let bar = &a.barriers[b];
    match safety {
        SafetyForm::Dhcbf => (bar.barrier).psi_m_gradient(x, u, &a.params, &bar.params, &bar.phi, gx, gu),
        SafetyForm::Distance => {
            gu.iter_mut().for_each(|g| *g = 0.0);
            bar.barrier.h_gradient(x, &bar.params, gx)
        }
    }
}

/// The `order`-th committed position kept at stage k, if it is heard, with
/// the barrier that measures the distance from it.
fn committed_at<'a, 'c>(
    a: &'a Agent,
    commitments: &'c [Vec<f64>],
    order: usize,
    k: usize,
) -> Option<(&'c [f64], &'a BarrierUse)> {
    let c = commitments.get(order).filter(|c| !c.is_empty())?;
    Some((
        commitment::at(c, a.position_indices().len(), k),
        commitment::inter_agent(a)?,
    ))
}

/// Rolls the backup out from `x_end` into `buf`; returns the steps taken
/// and whether it came to rest within `steps`.
fn rollout(a: &Agent, x_end: &[f64], steps: usize, buf: &mut Buffers) -> (usize, bool) {
    let settled = brake(a, x_end, steps, &mut buf.brake);
    (buf.brake.inputs.len() / a.nu(), settled)
}

impl Backup {
    /// Declares block `bi`'s rows: per segment one per obstacle barrier and
    /// one per finite state bound.
    pub fn layout(rows: &mut Rows, cols: &Columns, bi: usize, blk: &Block, tp: usize, steps: usize) -> Backup {
        let a = &blk.agent;
        let nx = a.nx();
        let first_row = rows.next();
        let mut asks = Vec::new();
        for c in 1..=SEGMENTS {
            let obstacles = (a.barriers.iter().enumerate()).filter(|(_, b)| b.neighbour.is_none());
            asks.extend(obstacles.map(|(b, _)| (c, Ask::Barrier(b))));
            asks.extend(commitment::kept(a).map(|(order, distance)| (c, Ask::Commitment { order, distance })));
            asks.extend(finite_state_bounds(a).map(|(i, sign, bound)| (c, Ask::Bound { i, sign, bound })));
        }
        let slots = (asks.iter())
            .map(|_| {
                let row = rows.push(0.0);
                (0..nx).map(|i| rows.entry(row, cols.x(bi, tp, i))).collect()
            })
            .collect();
        Backup {
            steps,
            safety: blk.safety,
            first_row,
            asks,
            slots,
        }
    }

    /// Writes the rows linearised at xbar(Tp) = `x_end`: each constrains the
    /// step of its segment where what it asks is closest to failing.
    pub fn assemble(
        &self,
        out: &mut Sink,
        a: &Agent,
        tp: usize,
        x_end: &[f64],
        commitments: &[Vec<f64>],
        buf: &mut Buffers,
    ) {
        let nx = a.nx();
        let (taken, _) = rollout(a, x_end, self.steps, buf);
        buf.s.clear();
        buf.s.resize(nx * nx, 0.0);
        (0..nx).for_each(|i| buf.s[i * nx + i] = 1.0);
        buf.s_next.resize(nx * nx, 0.0);
        buf.worst.clear();
        buf.worst.resize(self.asks.len(), f64::INFINITY);
        buf.coef.clear();
        buf.coef.resize(self.asks.len() * nx, 0.0);
        for t in 0..taken {
            self.visit(a, (tp, t), taken, commitments, buf);
        }
        for (row, slots) in self.slots.iter().enumerate() {
            let c = &buf.coef[row * nx..(row + 1) * nx];
            let known: f64 = c.iter().zip(x_end).map(|(c, x)| c * x).sum();
            for (&slot, c) in slots.iter().zip(c) {
                out.set(slot, -c);
            }
            // A row whose segment the rollout did not reach asks nothing.
            let value = buf.worst[row];
            out.b[self.first_row + row] = if value.is_finite() { value - known } else { RELAXED };
        }
    }

    /// Step t of a rollout of `taken` steps (stage tp + t): the rows of the
    /// segments that cover it, the barriers' at x(t) with pi(x(t)) and the
    /// bounds' at x(t + 1), with the sensitivity carried to t + 1.
    fn visit(&self, a: &Agent, (tp, t): (usize, usize), taken: usize, commitments: &[Vec<f64>], buf: &mut Buffers) {
        let (nx, nu) = (a.nx(), a.nu());
        let Buffers {
            brake: Brake { states, inputs, gains },
            next,
            am,
            bm,
            closed,
            s,
            s_next,
            gx,
            gu,
            scratch,
            worst,
            coef,
            ..
        } = buf;
        let (x, u) = (&states[t * nx..(t + 1) * nx], &inputs[t * nu..(t + 1) * nu]);
        let k = &gains[t * nu * nx..(t + 1) * nu * nx];
        gx.resize(nx, 0.0);
        gu.resize(nu, 0.0);
        for (row, &(c, ask)) in self.asks.iter().enumerate() {
            if !covers(c, t, taken) {
                continue;
            }
            let value = match ask {
                Ask::Barrier(b) => row_value(a, self.safety, b, x, u, gx, gu),
                Ask::Commitment { order, distance } => match committed_at(a, commitments, order, tp + t) {
                    Some((q, barrier)) => {
                        gu.iter_mut().for_each(|g| *g = 0.0);
                        h_against(barrier, x, q, distance + BACKOFF, scratch, gx)
                    }
                    None => continue,
                },
                Ask::Bound { .. } => continue,
            };
            if value < worst[row] {
                worst[row] = value;
                // d/dx(Tp) of row(x, pi(x)) = (gx + dpi/dx' gu)' S.
                for (col, c) in coef[row * nx..(row + 1) * nx].iter_mut().enumerate() {
                    *c = (0..nx)
                        .map(|i| (gx[i] + (0..nu).map(|j| k[i * nu + j] * gu[j]).sum::<f64>()) * s[col * nx + i])
                        .sum();
                }
            }
        }
        // S <- (A + B dpi/dx) S.
        next.resize(nx, 0.0);
        am.resize(nx * nx, 0.0);
        bm.resize(nx * nu, 0.0);
        closed.resize(nx * nx, 0.0);
        a.model.linearize(x, u, &a.params, next, am, bm);
        for col in 0..nx {
            for i in 0..nx {
                let feedback: f64 = (0..nu).map(|j| bm[j * nx + i] * k[col * nu + j]).sum();
                closed[col * nx + i] = am[col * nx + i] + feedback;
            }
        }
        for col in 0..nx {
            for i in 0..nx {
                s_next[col * nx + i] = (0..nx).map(|j| closed[j * nx + i] * s[col * nx + j]).sum();
            }
        }
        std::mem::swap(s, s_next);
        let x1 = &states[(t + 1) * nx..(t + 2) * nx];
        for (row, &(c, ask)) in self.asks.iter().enumerate() {
            let Ask::Bound { i, sign, bound } = ask else { continue };
            let value = bound - sign * x1[i];
            if covers(c, t, taken) && value < worst[row] {
                worst[row] = value;
                (0..nx).for_each(|col| coef[row * nx + col] = -sign * s[col * nx + i]);
            }
        }
    }

    /// The rows.
    #[cfg(test)]
    pub fn rows(&self) -> std::ops::Range<usize> {
        self.first_row..self.first_row + self.asks.len()
    }

    /// Switches the rows off.
    pub fn relax(&self, b: &mut [f64]) {
        let rows = self.first_row..self.first_row + self.asks.len();
        b[rows].iter_mut().for_each(|v| *v += RELAXED);
    }

    /// The largest violation (0: none) on the true backup rollout from
    /// `x_end`: of the rows at every step, and of coming to rest within the
    /// steps allowed (the last step's movement).
    pub fn violation(&self, a: &Agent, tp: usize, x_end: &[f64], commitments: &[Vec<f64>], buf: &mut Buffers) -> f64 {
        let (nx, nu) = (a.nx(), a.nu());
        let (taken, settled) = rollout(a, x_end, self.steps, buf);
        let mut worst = 0.0_f64;
        buf.gx.resize(nx, 0.0);
        buf.gu.resize(nu, 0.0);
        for t in 0..taken {
            let x = &buf.brake.states[t * nx..(t + 1) * nx];
            let u = &buf.brake.inputs[t * nu..(t + 1) * nu];
            for (b, _) in (a.barriers.iter().enumerate()).filter(|(_, b)| b.neighbour.is_none()) {
                worst = worst.max(-row_value(a, self.safety, b, x, u, &mut buf.gx, &mut buf.gu));
            }
            for (order, distance) in commitment::kept(a) {
                if let Some((q, barrier)) = committed_at(a, commitments, order, tp + t) {
                    worst = worst.max(-h_against(barrier, x, q, distance, &mut buf.scratch, &mut buf.gx));
                }
            }
            for (i, v) in buf.brake.states[(t + 1) * nx..(t + 2) * nx].iter().enumerate() {
                worst = worst.max(v - a.x_max[i]).max(a.x_min[i] - v);
            }
        }
        if !settled && taken > 0 {
            let last = &buf.brake.states[(taken - 1) * nx..];
            let moved = (0..nx).fold(0.0_f64, |m, i| m.max((last[i] - last[nx + i]).abs()));
            worst = worst.max(moved);
        }
        worst
    }
}
