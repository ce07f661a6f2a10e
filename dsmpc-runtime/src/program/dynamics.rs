//! Dynamics rows (eq. `DSMPCdynamics`), zero cone: x(k+1) - A_k x(k) - B_k u(k)
//! = f(xbar(k), ubar(k)) - A_k xbar(k) - B_k ubar(k), linearised at the
//! iterate; x(0) is data. Only the Jacobian entries the generated code says
//! can be nonzero have a slot.

use super::layout::{Columns, Rows, Sink};
use super::spec::Block;
use super::Work;
use crate::sparse::Slot;

/// Jacobian entries of one stage: (index into the column-major Jacobian, slot).
pub type StageSlots = [(usize, Slot)];

/// The dynamics rows of one block.
pub struct Dynamics {
    row: usize,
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
        Dynamics { row, a, b }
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
