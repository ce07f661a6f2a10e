//! Dynamics rows (`docs/method.md#dynamics-rows`), zero cone: x(k+1) - A_k x(k) - B_k u(k)
//! = f(xbar(k), ubar(k)) - A_k xbar(k) - B_k ubar(k), linearised at the
//! iterate; x(0) is data. Only the Jacobian entries the generated code says
//! can be nonzero have a slot.

use super::layout::{Columns, Rows, Sink};
use super::spec::Block;
use super::work::Work;
use crate::sparse::{Pattern, Slot};

/// Jacobian entries of one stage: (index into the column-major Jacobian, slot).
pub type StageSlots = [(usize, Slot)];

/// The dynamics rows of one block.
pub struct Dynamics {
    row: usize,
    nx: usize,
    /// Per stage: (index into the generated column-major df/dx, slot).
    a: Vec<Vec<(usize, Slot)>>,
    /// Per stage: (index into df/du, slot).
    b: Vec<Vec<(usize, Slot)>>,
}

impl Dynamics {
    /// Declares block `bi`'s rows.
    pub fn layout(rows: &mut Rows, cols: &Columns, bi: usize, blk: &Block, tp: usize) -> Dynamics {
        let (nx, nu) = (blk.agent.nx(), blk.agent.nu());
        let row = rows.next();
        let (pattern_a, pattern_b) = blk.agent.model.jacobian_pattern();
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for k in 0..tp {
            let r = row + k * nx;
            for i in 0..nx {
                rows.constant(r + i, cols.x(bi, k + 1, i), 1.0);
            }
            // Column-major like the generated Jacobians: entry (i, j) at j * nx + i.
            let sa = if k > 0 {
                (0..nx * nx)
                    .filter(|&e| pattern_a[e])
                    .map(|e| (e, rows.entry(r + e % nx, cols.x(bi, k, e / nx))))
                    .collect()
            } else {
                Vec::new()
            };
            let sb = (0..nx * nu)
                .filter(|&e| pattern_b[e])
                .map(|e| (e, rows.entry(r + e % nx, cols.u(bi, k, e / nx))))
                .collect();
            a.push(sa);
            b.push(sb);
        }
        for _ in 0..tp * nx {
            rows.push(0.0);
        }
        Dynamics { row, nx, a, b }
    }

    /// The first row: stage k's rows follow at `row() + k nx`.
    pub fn row(&self) -> usize {
        self.row
    }

    /// Stage k's Jacobian entries, as (index into the column-major df/dx,
    /// slot) and (index into df/du, slot); their values are -A_k and -B_k.
    pub fn stage(&self, k: usize) -> (&StageSlots, &StageSlots) {
        (&self.a[k], &self.b[k])
    }

    /// Sets the rows' multipliers in `duals` to zero.
    pub fn clear(&self, duals: &mut [f64]) {
        duals[self.row..self.row + self.nx * self.a.len()].fill(0.0);
    }

    /// Writes into `duals` the rows' multipliers that make the Lagrangian
    /// stationary in every state column: given `gradient`, its gradient
    /// without the dynamics' terms (and these rows' multipliers zero in
    /// `duals`), backwards from x(Tp) (the adjoint recursion, each stage's
    /// rows having the identity on x(k+1)). The convex iteration's iterates
    /// are rollouts, so only the inputs are free: stationarity is then the
    /// input columns' alone, as for the program in the inputs only.
    /// Multipliers of equality rows are free, so this is a choice the KKT
    /// test may make; the last solve's, taken at its own linearisation
    /// point, leave residuals in the state columns of the order of the step
    /// wherever the curvature in P is not the dynamics' own (its negative
    /// part clipped).
    pub fn adjoint(&self, a: &Pattern, cols: &Columns, bi: usize, gradient: &[f64], duals: &mut [f64]) {
        let (nx, tp) = (self.nx, self.a.len());
        for k in (1..=tp).rev() {
            let previous = self.row + (k - 1) * nx;
            for i in 0..nx {
                duals[previous + i] = -gradient[cols.x(bi, k, i)];
            }
            if k < tp {
                let r = self.row + k * nx;
                for &(e, s) in &self.a[k] {
                    duals[previous + e / nx] -= a.matrix.nzval[a.position(s)] * duals[r + e % nx];
                }
            }
        }
    }

    /// Writes the rows linearised at (ubar, xbar).
    pub fn assemble(&self, out: &mut Sink, blk: &Block, ubar: &[f64], xbar: &[f64], work: &mut Work) {
        let a = &blk.agent;
        let (nx, nu) = (a.nx(), a.nu());
        let Work { fx, am, bm, .. } = work;
        fx.resize(nx, 0.0);
        am.resize(nx * nx, 0.0);
        bm.resize(nx * nu, 0.0);
        for k in 0..self.a.len() {
            let (xk, uk) = (&xbar[k * nx..(k + 1) * nx], &ubar[k * nu..(k + 1) * nu]);
            a.model.linearize(xk, uk, &a.params, fx, am, bm);
            let r = self.row + k * nx;
            for i in 0..nx {
                let mut c = fx[i];
                if k > 0 {
                    c -= (0..nx).map(|j| am[j * nx + i] * xk[j]).sum::<f64>();
                }
                c -= (0..nu).map(|j| bm[j * nx + i] * uk[j]).sum::<f64>();
                out.b[r + i] = c;
            }
            for &(e, s) in &self.a[k] {
                out.set(s, -am[e]);
            }
            for &(e, s) in &self.b[k] {
                out.set(s, -bm[e]);
            }
        }
    }
}
