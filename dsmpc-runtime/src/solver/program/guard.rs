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
use super::work::{Work, RELAXED};
use crate::problem::Agent;
use crate::solver::reach::{committed, guarded, stage, target};
use crate::sparse::Slot;

/// The conic program asks this much more distance (m) than the guard, so a
/// solve at the conic solver's tolerance still meets the guard exactly.
pub const BACKOFF: f64 = 1e-3;

/// The guard rows of one block: h(x(stage)) >= 0 at the guard distance
/// (plus [`BACKOFF`]), linearised at the iterate, one per guarded barrier;
/// off for a neighbour whose commitment is heard (`commitment.rs`).
pub struct Guards {
    row: usize,
    guards: Vec<GuardRow>,
}

/// The row of one guarded barrier.
struct GuardRow {
    /// Index among the avoidance barriers (into `BlockInput::reaches`).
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
            if committed(&input.blocks[bi].commitments, guard.order) {
                out.b[self.row + g] = RELAXED;
                guard.x.iter().for_each(|&(_, s)| out.set(s, 0.0));
                continue;
            }
            let bu = &a.barriers[guard.barrier];
            let at = &xbar[guard.stage * nx..(guard.stage + 1) * nx];
            let (other, distance) = target(&input.blocks[bi].reaches, guard.order, bu, &input.targets, nx);
            let params = bu.params_with(position, other, distance + BACKOFF, scratch);
            let value = bu.barrier.h_gradient(at, params, gx);
            out.b[self.row + g] = value - gx.iter().zip(at).map(|(g, x)| g * x).sum::<f64>();
            for &(e, s) in &guard.x {
                out.set(s, -gx[e]);
            }
        }
    }

    /// Switches the rows off ([`RELAXED`] added to their bounds).
    pub fn relax(&self, b: &mut [f64]) {
        let rows = self.row..self.row + self.guards.len();
        b[rows].iter_mut().for_each(|v| *v += RELAXED);
    }
}
