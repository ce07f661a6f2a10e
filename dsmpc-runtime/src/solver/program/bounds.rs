//! Bound rows (`docs/method.md#bounds`), nonnegative cone. Input bounds are tightened
//! to the trust region |u - ubar| <= radius at each assembly; state bounds
//! are constant, and an infinite side bounds nothing and has no row.

use super::layout::{Columns, Rows, Sink};
use crate::problem::Agent;

/// An agent's finite state bounds as rows sign * x_i <= bound: (i, sign,
/// bound), upper then lower per state (the continuations' rows at x(Tp)).
pub fn finite_state_bounds(a: &Agent) -> impl Iterator<Item = (usize, f64, f64)> + '_ {
    (0..a.nx())
        .flat_map(|i| [(i, 1.0, a.x_max[i]), (i, -1.0, -a.x_min[i])])
        .filter(|(_, _, bound)| bound.is_finite())
}

/// The input bound rows of one block: u <= min(ubar + radius, u_max) and
/// -u <= min(radius - ubar, -u_min), per stage and input.
pub struct InputBounds {
    row: usize,
}

impl InputBounds {
    /// Declares block `bi`'s rows.
    pub fn layout(rows: &mut Rows, cols: &Columns, bi: usize, a: &Agent, tp: usize) -> InputBounds {
        let row = rows.next();
        for k in 0..tp {
            for i in 0..a.nu() {
                let r = rows.push(a.u_max[i]);
                rows.push(-a.u_min[i]);
                rows.constant(r, cols.u(bi, k, i), 1.0);
                rows.constant(r + 1, cols.u(bi, k, i), -1.0);
            }
        }
        InputBounds { row }
    }

    #[cfg(test)]
    pub fn rows(&self, nu: usize, tp: usize) -> std::ops::Range<usize> {
        self.row..self.row + 2 * tp * nu
    }

    /// Writes the bounds within `radius` of the iterate `ubar`.
    pub fn assemble(&self, out: &mut Sink, a: &Agent, ubar: &[f64], radius: f64) {
        let nu = a.nu();
        for (i, u) in ubar.iter().enumerate() {
            let j = i % nu;
            out.b[self.row + 2 * i] = (u + radius).min(a.u_max[j]);
            out.b[self.row + 2 * i + 1] = (radius - u).min(-a.u_min[j]);
        }
    }
}

/// The state bound rows of one block, x(1..=Tp).
pub struct StateBounds {
    rows: std::ops::Range<usize>,
}

impl StateBounds {
    /// Declares block `bi`'s rows.
    pub fn layout(rows: &mut Rows, cols: &Columns, bi: usize, a: &Agent, tp: usize) -> StateBounds {
        let start = rows.next();
        for k in 1..=tp {
            for i in 0..a.nx() {
                for (sign, bound) in [(1.0, a.x_max[i]), (-1.0, -a.x_min[i])] {
                    if bound.is_finite() {
                        let r = rows.push(bound);
                        rows.constant(r, cols.x(bi, k, i), sign);
                    }
                }
            }
        }
        StateBounds {
            rows: start..rows.next(),
        }
    }

    #[cfg(test)]
    pub fn rows(&self) -> std::ops::Range<usize> {
        self.rows.clone()
    }

    /// Switches the rows off (`super::work::RELAXED` added to their bounds).
    pub fn relax(&self, b: &mut [f64]) {
        b[self.rows.clone()].iter_mut().for_each(|v| *v += super::work::RELAXED);
    }
}

/// The largest violation of agent `a`'s state bounds along x(1..=Tp) (0: none).
pub fn state_violation(a: &Agent, tp: usize, x: &[f64]) -> f64 {
    let nx = a.nx();
    let mut worst = 0.0_f64;
    for k in 1..=tp {
        for i in 0..nx {
            let v = x[k * nx + i];
            worst = worst.max(v - a.x_max[i]).max(a.x_min[i] - v);
        }
    }
    worst
}
