//! Compatibility cones (`docs/method.md#compatibility`): ||L(x(k) - x^a(k))|| <= eta for
//! k = 1..Tp-1, L'L = Q, one second-order cone [eta; L x(k) - L x^a(k)]
//! each, and the bound eta (`docs/method.md#compatibility`).

use super::layout::{Columns, Rows, Sink};
use super::spec::StepInput;
use super::work::RELAXED;
use crate::problem::q_norm_of;
use crate::problem::{Agent, Problem};
use crate::sparse::Slot;
use nalgebra::DMatrix;

/// The compatibility cones of one block.
pub struct Compatibility {
    row: usize,
    /// L with L'L = Q (upper triangular).
    factor: DMatrix<f64>,
    /// Entries of L in the cones, with their values.
    entries: Vec<(Slot, f64)>,
    /// One cone per stage k = 1..Tp-1.
    cones: usize,
}

impl Compatibility {
    #[cfg(test)]
    pub fn rows(&self) -> std::ops::Range<usize> {
        self.row..self.row + self.cones * (self.factor.nrows() + 1)
    }

    /// Declares block `bi`'s cones.
    pub fn layout(rows: &mut Rows, cols: &Columns, bi: usize, a: &Agent, tp: usize) -> Compatibility {
        let nx = a.nx();
        let factor = a.q.factor().clone();
        let row = rows.next();
        let mut entries = Vec::new();
        for k in 1..tp {
            let r = rows.push(RELAXED);
            for i in 0..nx {
                for j in i..nx {
                    entries.push((rows.entry(r + 1 + i, cols.x(bi, k, j)), -factor[(i, j)]));
                }
                rows.push(0.0);
            }
            rows.close_second_order();
        }
        Compatibility {
            row,
            factor,
            entries,
            cones: tp.saturating_sub(1),
        }
    }

    /// Writes the cones for bound `eta` around the block's own estimate
    /// `estimate` = x^a(0..=Tp). An infinite bound leaves each cone constant,
    /// [1; 0] (L zeroed): a large finite stand-in (RELAXED) would put large
    /// values into the data, which costs Clarabel interior-point iterations
    /// (`docs/performance.md#formulation`).
    pub fn assemble(&self, out: &mut Sink, eta: f64, estimate: &[f64]) {
        let on = eta.is_finite();
        for &(slot, value) in &self.entries {
            out.set(slot, if on { value } else { 0.0 });
        }
        let nx = self.factor.nrows();
        for k in 1..=self.cones {
            let row = self.row + (k - 1) * (nx + 1);
            out.b[row] = if on { eta } else { 1.0 };
            for i in 0..nx {
                out.b[row + 1 + i] = if on {
                    -(i..nx).map(|j| self.factor[(i, j)] * estimate[k * nx + j]).sum::<f64>()
                } else {
                    0.0
                };
            }
        }
    }

    /// Switches the cones off (their bound set to `RELAXED`).
    pub fn relax(&self, b: &mut [f64]) {
        let nx = self.factor.nrows();
        for k in 1..=self.cones {
            b[self.row + (k - 1) * (nx + 1)] = RELAXED;
        }
    }
}

/// The smallest eta - ||x(k) - x^a(k)||_Q over k = 1..Tp-1 of agent `a`'s
/// trajectory `x` (infinite when eta is).
pub fn margin(a: &Agent, tp: usize, x: &[f64], input: &StepInput, bi: usize) -> f64 {
    let nx = a.nx();
    let mut slack = f64::INFINITY;
    if input.blocks[bi].eta.is_finite() {
        for k in 1..tp {
            let e = |i: usize| x[k * nx + i] - input.blocks[bi].estimate[k * nx + i];
            slack = slack.min(input.blocks[bi].eta - q_norm_of(&a.q, e));
        }
    }
    slack
}

/// eta_i(t) (`docs/method.md#compatibility`), with zeta
/// (`docs/method.md#zeta`) (weighted norms,
/// d_ji = -d_ij). Infinite (the constraint is inactive) for Tp < 2 or when
/// every zeta is 0: the estimates are already in formation and 0/0 is undefined.
pub fn compatibility_bound(problem: &Problem, i: usize, x: &[f64], own: &[f64], neighbours: &[Vec<f64>]) -> f64 {
    let tp = problem.tuning.tp;
    if tp < 2 {
        return f64::INFINITY;
    }
    let q = &problem.agents[i].q;
    let nx = x.len();
    let error = |a: &[f64], b: &[f64], d: &[f64]| q_norm_of(q, |k| a[k] - b[k] - d[k]);
    let (mut numerator, mut zeta) = (0.0, 0.0);
    for (e, xj) in problem.in_edges(i).zip(neighbours) {
        numerator += error(x, &xj[..nx], &e.offset);
        zeta += (1..tp)
            .map(|k| error(&own[k * nx..(k + 1) * nx], &xj[k * nx..(k + 1) * nx], &e.offset))
            .fold(0.0, f64::max);
    }
    if zeta <= 1e-12 {
        return f64::INFINITY;
    }
    problem.tuning.gamma * numerator / (problem.delta * (tp as f64 - 1.0) * zeta)
}
