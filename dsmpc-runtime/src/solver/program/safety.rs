//! Safety rows, nonnegative cone, one per stage and barrier: the DHCBF
//! condition psi_m(x(k), u(k)) >= 0, k = 0..Tp-1 (`docs/method.md#dhcbf-rows`), or
//! MPC-DC's distance constraints h(x(k)) >= 0, k = 1..Tp, linearised at the
//! iterate. An avoidance barrier's row follows the other agent's estimate
//! along its psi chain (`moving_chain.rs`) and may be softened by the
//! block's slack sigma (`program/mod.rs`).

use super::layout::{Columns, Rows, Sink};
use super::robust;
use super::spec::{Block, SafetyForm, StepInput};
use super::work::Work;
use crate::moving_chain::{self, Buffers};
use crate::sparse::Slot;

/// The safety rows of one block.
pub struct Safety {
    rows: std::ops::Range<usize>,
    /// Per row: (stage, index into the gradient, slot). Most rows constrain
    /// one stage, an avoidance barrier's chain along the predictions several.
    x: Vec<Vec<(usize, usize, Slot)>>,
    /// Per row: (index into the input gradient, slot).
    u: Vec<Vec<(usize, Slot)>>,
}

impl Safety {
    #[cfg(test)]
    pub fn rows(&self) -> std::ops::Range<usize> {
        self.rows.clone()
    }

    /// Declares block `bi`'s rows; an avoidance barrier's rows get the
    /// block's slack column `sigma`, whose slots go to `sigma_slots`.
    pub fn layout(
        rows: &mut Rows,
        cols: &Columns,
        bi: usize,
        blk: &Block,
        tp: usize,
        sigma_slots: &mut Vec<Slot>,
    ) -> Safety {
        let (nx, nu) = (blk.agent.nx(), blk.agent.nu());
        let start = rows.next();
        let (mut xs, mut us) = (Vec::new(), Vec::new());
        let entries = |pattern: &[bool], n: usize| -> Vec<usize> { (0..n).filter(|&i| pattern[i]).collect() };
        for k in 0..tp {
            for bu in &blk.agent.barriers {
                let row = rows.next();
                // DHCBF stage k: x(k) (a variable for k > 0) and u(k); distance: x(k + 1).
                let (psi_pattern, h_pattern) = bu.barrier.gradient_pattern();
                let moving = blk.safety == SafetyForm::Dhcbf && moving_chain::applies(bu, k, tp);
                let (stages, pattern) = match blk.safety {
                    _ if moving => (k..=k + bu.barrier.relative_degree(), h_pattern),
                    SafetyForm::Dhcbf => (k..=k, psi_pattern),
                    SafetyForm::Distance => (k + 1..=k + 1, h_pattern),
                };
                let mut sx = Vec::new();
                // x(0) is data, not a variable.
                for stage in stages.filter(|&s| s > 0) {
                    for i in entries(pattern, nx) {
                        sx.push((stage, i, rows.entry(row, cols.x(bi, stage, i))));
                    }
                }
                let su = match blk.safety {
                    SafetyForm::Dhcbf if !moving => entries(&psi_pattern[nx..], nu)
                        .into_iter()
                        .map(|i| (i, rows.entry(row, cols.u(bi, k, i))))
                        .collect(),
                    _ => Vec::new(),
                };
                xs.push(sx);
                us.push(su);
                if let (Some(_), Some(c)) = (bu.neighbour, cols.sigma[bi]) {
                    sigma_slots.push(rows.entry(row, c));
                }
                rows.push(0.0);
            }
        }
        Safety {
            rows: start..rows.next(),
            x: xs,
            u: us,
        }
    }

    /// Writes the rows linearised at (ubar, xbar): value + gx (x - xbar) +
    /// gu (u - ubar) >= 0 at the point each row constrains.
    pub fn assemble(
        &self,
        out: &mut Sink,
        blk: &Block,
        ubar: &[f64],
        xbar: &[f64],
        input: &StepInput,
        work: &mut Work,
    ) {
        let a = &blk.agent;
        let (nx, nu) = (a.nx(), a.nu());
        let tp = ubar.len() / nu;
        let Work {
            gx,
            gu,
            params: scratch,
            chain,
            robust: robust_work,
            tightenings,
            ..
        } = work;
        gx.resize(nx, 0.0);
        gu.resize(nu, 0.0);
        let position = a.position_indices();
        // Robust at stage 0, the row the applied input answers to: the
        // guarantee of `robust.rs` needs no more, and the later stages keep
        // the plan as feasible as without a plant.
        tightenings.clear();
        for bu in &a.barriers {
            let other = bu.neighbour.map(|n| &input.targets[n.slot][..nx]);
            let at = (&xbar[..nx], &ubar[..nu]);
            tightenings.push(robust::tightening(a, bu, blk.safety, at, other, robust_work));
        }
        for k in 0..tp {
            let (xk, uk) = (&xbar[k * nx..(k + 1) * nx], &ubar[k * nu..(k + 1) * nu]);
            for (j, bu) in a.barriers.iter().enumerate() {
                let row = k * a.barriers.len() + j;
                let slots_x = &self.x[row];
                if let (Some(n), true) = (
                    bu.neighbour,
                    blk.safety == SafetyForm::Dhcbf && moving_chain::applies(bu, k, tp),
                ) {
                    // sum_l c_l (h_l + g_l (x(k+l) - xbar(k+l))) >= 0; x(0) is data.
                    let mut known = 0.0;
                    let other = &input.targets[n.slot];
                    let value = moving_chain::value(bu, position, xbar, other, k, nx, chain, |l, c, g| {
                        let stage = k + l;
                        if stage > 0 {
                            let at = &xbar[stage * nx..(stage + 1) * nx];
                            known += c * g.iter().zip(at).map(|(g, x)| g * x).sum::<f64>();
                        }
                        for &(_, e, slot) in slots_x.iter().filter(|s| s.0 == stage) {
                            out.set(slot, -c * g[e]);
                        }
                    });
                    out.b[self.rows.start + row] = value - known - if k == 0 { tightenings[j] } else { 0.0 };
                    continue;
                }
                // Avoidance barriers see the neighbour where it is expected at the constrained stage.
                let stage = if blk.safety == SafetyForm::Dhcbf { k } else { k + 1 };
                let neighbour = bu
                    .neighbour
                    .map(|n| &input.targets[n.slot][stage * nx..(stage + 1) * nx]);
                let params = bu.params_at(position, neighbour, scratch);
                let (value, at_x) = match blk.safety {
                    SafetyForm::Dhcbf => (
                        bu.barrier.psi_m_gradient(xk, uk, &a.params, params, &bu.phi, gx, gu),
                        xk,
                    ),
                    SafetyForm::Distance => {
                        let next = &xbar[(k + 1) * nx..(k + 2) * nx];
                        gu.iter_mut().for_each(|g| *g = 0.0);
                        (bu.barrier.h_gradient(next, params, gx), next)
                    }
                };
                let mut c = value - gu.iter().zip(uk).map(|(g, u)| g * u).sum::<f64>();
                // x(0) is data, not a variable: no state terms at DHCBF stage 0.
                if k > 0 || blk.safety == SafetyForm::Distance {
                    c -= gx.iter().zip(at_x).map(|(g, x)| g * x).sum::<f64>();
                    for &(_, e, s) in slots_x {
                        out.set(s, -gx[e]);
                    }
                }
                for &(e, s) in &self.u[row] {
                    out.set(s, -gu[e]);
                }
                out.b[self.rows.start + row] = c - if k == 0 { tightenings[j] } else { 0.0 };
            }
        }
    }

    /// Switches the rows off (`super::work::RELAXED` added to their bounds).
    pub fn relax(&self, b: &mut [f64]) {
        b[self.rows.clone()].iter_mut().for_each(|v| *v += super::work::RELAXED);
    }
}

/// The smallest safety value (psi_m or h) over the horizon of block `blk`'s
/// rollout (u, x), separately for obstacle barriers (hard rows) and
/// avoidance barriers (soft); infinite where there are none.
pub fn margins(blk: &Block, tp: usize, u: &[f64], x: &[f64], input: &StepInput, work: &mut Buffers) -> (f64, f64) {
    let a = &blk.agent;
    let (nx, nu) = (a.nx(), a.nu());
    let (mut hard, mut soft) = (f64::INFINITY, f64::INFINITY);
    let position = a.position_indices();
    for k in 0..tp {
        for b in &a.barriers {
            let value = match blk.safety {
                SafetyForm::Dhcbf => moving_chain::psi_m_at(b, a, x, &u[k * nu..], k, &input.targets, tp, work),
                SafetyForm::Distance => {
                    let stage = k + 1;
                    let neighbour = b
                        .neighbour
                        .map(|n| &input.targets[n.slot][stage * nx..(stage + 1) * nx]);
                    let params = b.params_at(position, neighbour, &mut work.params);
                    work.grad.resize(nx, 0.0);
                    b.barrier
                        .h_gradient(&x[stage * nx..(stage + 1) * nx], params, &mut work.grad)
                }
            };
            if b.neighbour.is_some() {
                soft = soft.min(value);
            } else {
                hard = hard.min(value);
            }
        }
    }
    (hard, soft)
}
