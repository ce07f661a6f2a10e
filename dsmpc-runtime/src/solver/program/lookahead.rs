//! The look-ahead beyond the horizon (`IterationSettings::lookahead`):
//! soft rows that prefer plans from whose end the DHCBF can still be met.
//!
//! The DHCBF keeps h >= 0 along each plan, but a short horizon does not
//! see a vehicle that closes on an obstacle faster than its input bounds
//! let the psi chain follow: it runs into states where no input meets the
//! rows over the horizon (`docs/reliability.md#past-braking`;
//! `benches/clearance_after_stop.py` checks such a state).
//! The look-ahead continues each plan from x(Tp) for `steps` more steps
//! under [`BLOCKS`] constant inputs w (variables of the program, within the
//! input box) and asks, over each of [`SEGMENTS`] equal segments at the
//! step where it is closest to failing, for the nearest obstacle's DHCBF
//! condition psi_m >= 0 and every finite state bound, up to one slack
//! tau >= 0 costed `LOOKAHEAD_WEIGHT` tau (`continuation.rs`). Met, the
//! shifted plan with the continuation's first input is a plan for the
//! next step, so the guess
//! starts there (`convex_iteration.rs`). The rows are soft: they never make
//! a program infeasible, and the hard rows are untouched, so every
//! guarantee of the method holds with or without them; only the plans
//! chosen change. The continuation is linearised at (xbar(Tp), wbar)
//! through the model's Jacobians; the merit adds the same weight times its
//! violation on the true rollout, checked at every step.

use super::bounds::finite_state_bounds;
use super::continuation::{BLOCKS, SEGMENTS};
use super::layout::{Columns, Rows, Sink};
use crate::problem::Agent;
use crate::sparse::Slot;

/// What a row of the look-ahead asks over its segment.
#[derive(Clone, Copy)]
enum Ask {
    /// The nearest obstacle's psi_m >= 0.
    Obstacles,
    /// sign x_i <= bound.
    Bound { i: usize, sign: f64, bound: f64 },
}

/// The look-ahead rows of one block.
pub struct Lookahead {
    steps: usize,
    first_row: usize,
    /// Per row: its segment (1..=SEGMENTS) and what it asks.
    asks: Vec<(usize, Ask)>,
    /// Per row: slots of x(Tp) (nx) then of w (BLOCKS nu).
    slots: Vec<Vec<Slot>>,
    /// First row of the bounds on w.
    bounds_row: usize,
    /// First column of w.
    w: usize,
}

/// Buffers of the continuation's rollout and sensitivities.
#[derive(Default)]
pub struct Buffers {
    x: Vec<f64>,
    next: Vec<f64>,
    /// d x / d(x(Tp), w), column-major nx x (nx + BLOCKS nu), and its update.
    s: Vec<f64>,
    s_next: Vec<f64>,
    am: Vec<f64>,
    bm: Vec<f64>,
    g: Gradients,
    /// Per row: the smallest value over its segment and its coefficients in (x(Tp), w).
    worst: Vec<f64>,
    coef: Vec<f64>,
}

/// The phase of continuation step t (0-based) of `steps`.
fn block_of(t: usize, steps: usize) -> usize {
    t * BLOCKS / steps
}

/// The segment (1..=SEGMENTS) of continuation step t (1-based): the
/// steps after the previous segment up to ceil(c steps / SEGMENTS).
fn segment_of(t: usize, steps: usize) -> usize {
    (1..=SEGMENTS)
        .find(|&c| t <= (c * steps).div_ceil(SEGMENTS))
        .unwrap_or(SEGMENTS)
}

/// Gradients of the nearest obstacle's DHCBF condition, and scratch for the others'.
#[derive(Default)]
struct Gradients {
    gx: Vec<f64>,
    gu: Vec<f64>,
    sx: Vec<f64>,
    su: Vec<f64>,
}

/// The smallest DHCBF condition psi_m(x, w) over the obstacle barriers
/// (the nearest obstacle's), with its gradients in `g.gx`, `g.gu`.
fn nearest_obstacle(a: &Agent, x: &[f64], w: &[f64], g: &mut Gradients) -> f64 {
    g.gx.resize(a.nx(), 0.0);
    g.sx.resize(a.nx(), 0.0);
    g.gu.resize(a.nu(), 0.0);
    g.su.resize(a.nu(), 0.0);
    let mut best = f64::INFINITY;
    for b in a.barriers.iter().filter(|b| b.neighbour.is_none()) {
        let psi = (b.barrier).psi_m_gradient(x, w, &a.params, &b.params, &b.phi, &mut g.sx, &mut g.su);
        if psi < best {
            best = psi;
            g.gx.copy_from_slice(&g.sx);
            g.gu.copy_from_slice(&g.su);
        }
    }
    best
}

impl Lookahead {
    /// Declares block `bi`'s rows: per segment one obstacle row and one per
    /// finite state bound, then the bounds on w; tau follows the w columns.
    pub fn layout(rows: &mut Rows, cols: &Columns, bi: usize, a: &Agent, tp: usize, steps: usize) -> Lookahead {
        let (nx, nu) = (a.nx(), a.nu());
        let w = cols.lookahead[bi].expect("a look-ahead block has its columns");
        let tau = w + BLOCKS * nu;
        let first_row = rows.next();
        let mut asks = Vec::new();
        for c in 1..=SEGMENTS {
            asks.push((c, Ask::Obstacles));
            asks.extend(finite_state_bounds(a).map(|(i, sign, bound)| (c, Ask::Bound { i, sign, bound })));
        }
        let slots = (asks.iter())
            .map(|_| {
                let row = rows.push(0.0);
                rows.constant(row, tau, -1.0);
                let columns = (0..nx).map(|i| cols.x(bi, tp, i)).chain(w..tau);
                columns.map(|c| rows.entry(row, c)).collect()
            })
            .collect();
        let bounds_row = rows.next();
        for j in 0..BLOCKS * nu {
            let r = rows.push(0.0);
            rows.push(0.0);
            rows.constant(r, w + j, 1.0);
            rows.constant(r + 1, w + j, -1.0);
        }
        Lookahead {
            steps,
            first_row,
            asks,
            slots,
            bounds_row,
            w,
        }
    }

    /// The rows of the continuation's conditions (the bounds on w follow them).
    #[cfg(test)]
    pub fn rows(&self) -> std::ops::Range<usize> {
        self.first_row..self.first_row + self.asks.len()
    }

    /// The columns of w.
    pub fn columns(&self, nu: usize) -> std::ops::Range<usize> {
        self.w..self.w + BLOCKS * nu
    }

    /// Writes the rows linearised at (xbar(Tp), wbar), with w within
    /// `radius` of wbar and in the input box. Each row constrains the step
    /// of its segment where what it asks is closest to failing, so that no
    /// obstacle hides between the steps the rows constrain.
    pub fn assemble(&self, out: &mut Sink, a: &Agent, x_end: &[f64], wbar: &[f64], radius: f64, buf: &mut Buffers) {
        let (nx, nu) = (a.nx(), a.nu());
        let width = nx + BLOCKS * nu;
        let Buffers {
            x,
            next,
            s,
            s_next,
            am,
            bm,
            g,
            worst,
            coef,
        } = buf;
        x.clear();
        x.extend_from_slice(x_end);
        next.resize(nx, 0.0);
        am.resize(nx * nx, 0.0);
        bm.resize(nx * nu, 0.0);
        s.clear();
        s.resize(nx * width, 0.0);
        s_next.resize(nx * width, 0.0);
        (0..nx).for_each(|i| s[i * nx + i] = 1.0);
        worst.clear();
        worst.resize(self.asks.len(), f64::INFINITY);
        coef.resize(self.asks.len() * width, 0.0);
        for t in 0..self.steps {
            let phase = block_of(t, self.steps);
            let wb = &wbar[phase * nu..(phase + 1) * nu];
            // The DHCBF condition of step t constrains (x(t), w of its phase).
            let segment = segment_of(t + 1, self.steps);
            for (row, _) in (self.asks.iter().enumerate()).filter(|(_, (c, _))| *c == segment) {
                let value = match self.asks[row].1 {
                    Ask::Obstacles => nearest_obstacle(a, x, wb, g),
                    Ask::Bound { .. } => continue,
                };
                if value < worst[row] {
                    worst[row] = value;
                    let c = &mut coef[row * width..(row + 1) * width];
                    for (col, c) in c.iter_mut().enumerate() {
                        *c = (0..nx).map(|i| g.gx[i] * s[col * nx + i]).sum();
                    }
                    (0..nu).for_each(|j| c[nx + phase * nu + j] += g.gu[j]);
                }
            }
            a.model.linearize(x, wb, &a.params, next, am, bm);
            // S <- A S, plus B in the columns of this phase's w.
            for col in 0..width {
                for i in 0..nx {
                    s_next[col * nx + i] = (0..nx).map(|j| am[j * nx + i] * s[col * nx + j]).sum();
                }
            }
            for j in 0..nu {
                let col = nx + phase * nu + j;
                (0..nx).for_each(|i| s_next[col * nx + i] += bm[j * nx + i]);
            }
            std::mem::swap(s, s_next);
            std::mem::swap(x, next);
            // The state bounds of step t + 1 constrain x(t + 1).
            for (row, _) in (self.asks.iter().enumerate()).filter(|(_, (c, _))| *c == segment) {
                let Ask::Bound { i, sign, bound } = self.asks[row].1 else {
                    continue;
                };
                let value = bound - sign * x[i];
                if value < worst[row] {
                    worst[row] = value;
                    for col in 0..width {
                        coef[row * width + col] = -sign * s[col * nx + i];
                    }
                }
            }
        }
        // value + c'(d - dbar) + tau >= 0, c = grad' S, d = (x(Tp), w).
        for (row, slots) in self.slots.iter().enumerate() {
            let mut known = 0.0;
            for (col, &slot) in slots.iter().enumerate() {
                let c = coef[row * width + col];
                known += c * if col < nx { x_end[col] } else { wbar[col - nx] };
                out.set(slot, -c);
            }
            out.b[self.first_row + row] = worst[row] - known;
        }
        for (j, w) in wbar.iter().enumerate() {
            let i = j % nu;
            out.b[self.bounds_row + 2 * j] = (w + radius).min(a.u_max[i]);
            out.b[self.bounds_row + 2 * j + 1] = (radius - w).min(-a.u_min[i]);
        }
    }

    /// The continuation's largest violation (0: none) on the true rollout from
    /// `x_end` under `w`: of the obstacles' psi_m and of the state bounds, at every step.
    pub fn violation(&self, a: &Agent, x_end: &[f64], w: &[f64], buf: &mut Buffers) -> f64 {
        let steps = self.steps;
        let nx = a.nx();
        let nu = a.nu();
        buf.x.clear();
        buf.x.extend_from_slice(x_end);
        buf.next.resize(nx, 0.0);
        let mut worst = 0.0_f64;
        for t in 0..steps {
            let wt = &w[block_of(t, steps) * nu..][..nu];
            worst = worst.max(-nearest_obstacle(a, &buf.x, wt, &mut buf.g));
            a.model.step(&buf.x, wt, &a.params, &mut buf.next);
            std::mem::swap(&mut buf.x, &mut buf.next);
            for (i, v) in buf.x.iter().enumerate() {
                worst = worst.max(v - a.x_max[i]).max(a.x_min[i] - v);
            }
        }
        worst
    }
}
