//! Rows that cannot bind. An inequality row whose largest value over the
//! input box, with the states the linearised dynamics give those inputs,
//! stays below its right-hand side is implied by the input bounds and the
//! dynamics: the conic solve leaves it out. That changes neither the feasible
//! set nor the optimum (its multiplier is zero), and spares Clarabel the
//! row's share of every factorisation and, measured, interior-point
//! iterations: rows far from binding slow its central path (a far obstacle's,
//! speed bounds a short horizon cannot reach; BENCHMARKS.md).
//!
//! Everything is in the step from the linearisation point, as Clarabel sees
//! it. The box is the inputs' bounds, which contain every trust region, so a
//! shrinking trust region never changes what is left out. A row is left out
//! once its slack over the box exceeds its reach by [`HYSTERESIS`] and taken
//! back as soon as it could bind, so that a row near the edge does not make
//! Clarabel set up afresh at every step.

use super::dynamics::{Dynamics, StageSlots};
use super::layout::Columns;
use super::spec::ProgramSpec;
use crate::sparse::{add_product, Pattern};

/// A row is left out when its slack over the box exceeds its reach (half
/// the range of its value over the box) by this share of the reach.
pub const HYSTERESIS: f64 = 0.1;

/// What a column of a screened row is.
#[derive(Clone, Copy)]
enum Var {
    /// An input step: its index among all blocks' stacked inputs.
    Input(usize),
    /// A state step of block b: (b, index into x(1..=Tp)).
    State(usize, usize),
    /// A slack (rho, sigma, tau >= 0): a negative entry only loosens the row.
    Slack,
}

/// A row that may be left out, with its entries (what, value index).
struct Candidate {
    row: usize,
    entries: Vec<(Var, usize)>,
}

/// One block's linearised dynamics, read from the assembled matrix.
struct BlockDynamics {
    nx: usize,
    nu: usize,
    /// Its first dynamics row and first input among the stacked inputs.
    row: usize,
    input: usize,
    /// Per stage: (index into column-major -A_k, value index), then -B_k's.
    a: Vec<Vec<(usize, usize)>>,
    b: Vec<Vec<(usize, usize)>>,
    /// The bounds of its inputs, per stage: u_min, u_max.
    u_min: Vec<f64>,
    u_max: Vec<f64>,
    /// dx(1..=Tp)/du(0..Tp-1), one column of Tp nx per input, and the
    /// states' step with the inputs held (nonzero only off a rollout).
    sensitivity: Vec<f64>,
    free: Vec<f64>,
}

/// Which rows the next conic solve keeps.
pub struct Screen {
    tp: usize,
    blocks: Vec<BlockDynamics>,
    candidates: Vec<Candidate>,
    kept: Vec<bool>,
    /// The input steps' box over all blocks.
    lo: Vec<f64>,
    hi: Vec<f64>,
    /// A row's coefficients on the stacked input steps.
    functional: Vec<f64>,
    step_b: Vec<f64>,
}

impl Screen {
    /// A screen of `rows` of the program laid out as `cols` with matrix `a`
    /// (a row with a column that is no block's input, state or slack stays).
    pub fn new(
        spec: &ProgramSpec,
        cols: &Columns,
        dynamics: &[&Dynamics],
        a: &Pattern,
        rows: impl Iterator<Item = usize>,
    ) -> Screen {
        let m = a.matrix.m;
        let mut var = vec![None; cols.n];
        let mut input = 0;
        let mut blocks = Vec::new();
        for (bi, (blk, d)) in spec.blocks.iter().zip(dynamics).enumerate() {
            let (nx, nu) = (blk.agent.nx(), blk.agent.nu());
            for (j, c) in cols.inputs(bi).enumerate() {
                var[c] = Some(Var::Input(input + j));
            }
            for (j, c) in cols.states(bi).enumerate() {
                var[c] = Some(Var::State(bi, j));
            }
            let stage = |k: usize| {
                let (sa, sb) = d.stage(k);
                let positions = |s: &StageSlots| s.iter().map(|&(e, s)| (e, a.position(s))).collect();
                (positions(sa), positions(sb))
            };
            let (sa, sb) = (0..spec.tp).map(stage).unzip();
            let (tpx, tpu) = (spec.tp * nx, spec.tp * nu);
            blocks.push(BlockDynamics {
                nx,
                nu,
                row: d.row(),
                input,
                a: sa,
                b: sb,
                u_min: blk.agent.u_min.clone(),
                u_max: blk.agent.u_max.clone(),
                sensitivity: vec![0.0; tpx * tpu],
                free: vec![0.0; tpx],
            });
            input += tpu;
        }
        cols.slacks(spec).for_each(|c| var[c] = Some(Var::Slack));
        let mut index = vec![usize::MAX; m];
        let mut candidates: Vec<Candidate> = Vec::new();
        for row in rows {
            index[row] = candidates.len();
            candidates.push(Candidate {
                row,
                entries: Vec::new(),
            });
        }
        let mut foreign = vec![false; candidates.len()];
        let mx = &a.matrix;
        for (col, var) in var.iter().enumerate() {
            for k in mx.colptr[col]..mx.colptr[col + 1] {
                let c = index[mx.rowval[k]];
                if c == usize::MAX {
                    continue;
                }
                match *var {
                    Some(v) => candidates[c].entries.push((v, k)),
                    None => foreign[c] = true,
                }
            }
        }
        let candidates = (candidates.into_iter().zip(foreign))
            .filter(|(c, foreign)| !foreign && !c.entries.is_empty())
            .map(|(c, _)| c)
            .collect();
        Screen {
            tp: spec.tp,
            blocks,
            candidates,
            kept: vec![true; m],
            lo: vec![0.0; input],
            hi: vec![0.0; input],
            functional: vec![0.0; input],
            step_b: Vec::new(),
        }
    }

    /// The rows the next solve keeps.
    pub fn kept(&self) -> &[bool] {
        &self.kept
    }

    /// Decides which rows the next solve of the program Az <= b, laid out
    /// as `cols` and linearised at `origin`, keeps.
    pub fn update(&mut self, a: &Pattern, b: &[f64], origin: &[f64], cols: &Columns) {
        if self.candidates.is_empty() {
            return;
        }
        self.step_b.clear();
        self.step_b.extend_from_slice(b);
        add_product(&a.matrix, origin, -1.0, &mut self.step_b);
        let values = &a.matrix.nzval;
        for (bi, blk) in self.blocks.iter_mut().enumerate() {
            let ubar = &origin[cols.inputs(bi)];
            for (j, u) in ubar.iter().enumerate() {
                self.lo[blk.input + j] = blk.u_min[j % blk.nu] - u;
                self.hi[blk.input + j] = blk.u_max[j % blk.nu] - u;
            }
            blk.propagate(self.tp, values, &self.step_b);
        }
        for c in &self.candidates {
            let leave_out = match slack_over_box(c, &self.blocks, values, &mut self.functional, &self.lo, &self.hi) {
                None => false,
                Some((largest, reach)) => {
                    let slack = self.step_b[c.row] - largest;
                    // (A NaN compares false: the row stays.)
                    if self.kept[c.row] {
                        slack > HYSTERESIS * reach
                    } else {
                        slack >= 0.0
                    }
                }
            };
            self.kept[c.row] = !leave_out;
        }
    }

    /// Row `row`'s least slack over the box and its reach, as `update`
    /// last computed them (`None`: not a candidate, or a slack tightens it).
    #[cfg(test)]
    pub fn slack_and_reach(&mut self, a: &Pattern, row: usize) -> Option<(f64, f64)> {
        let c = self.candidates.iter().find(|c| c.row == row)?;
        let (largest, reach) = slack_over_box(
            c,
            &self.blocks,
            &a.matrix.nzval,
            &mut self.functional,
            &self.lo,
            &self.hi,
        )?;
        Some((self.step_b[row] - largest, reach))
    }
}

impl BlockDynamics {
    /// The sensitivities and free response of x(1..=Tp) at these values.
    fn propagate(&mut self, tp: usize, values: &[f64], step_b: &[f64]) {
        let (nx, nu) = (self.nx, self.nu);
        let tpx = tp * nx;
        self.sensitivity.iter_mut().for_each(|v| *v = 0.0);
        for m in 0..tp {
            for l in 0..nu {
                let s = &mut self.sensitivity[(m * nu + l) * tpx..(m * nu + l + 1) * tpx];
                for &(e, nz) in self.b[m].iter().filter(|(e, _)| e / nx == l) {
                    s[m * nx + e % nx] = -values[nz];
                }
                for k in m + 1..tp {
                    step(&self.a[k], values, s, k, nx);
                }
            }
        }
        self.free.copy_from_slice(&step_b[self.row..self.row + tpx]);
        for k in 1..tp {
            step(&self.a[k], values, &mut self.free, k, nx);
        }
    }
}

/// x(k+1) += A_k x(k) in a stacked x(1..=Tp).
fn step(a: &[(usize, usize)], values: &[f64], x: &mut [f64], k: usize, nx: usize) {
    for &(e, nz) in a {
        x[k * nx + e % nx] -= values[nz] * x[(k - 1) * nx + e / nx];
    }
}

/// The largest value of candidate `c`'s row over the box and its reach;
/// `None` when a slack's entry tightens the row.
fn slack_over_box(
    c: &Candidate,
    blocks: &[BlockDynamics],
    values: &[f64],
    functional: &mut [f64],
    lo: &[f64],
    hi: &[f64],
) -> Option<(f64, f64)> {
    functional.iter_mut().for_each(|v| *v = 0.0);
    let mut constant = 0.0;
    for &(var, nz) in &c.entries {
        let v = values[nz];
        match var {
            Var::Input(j) => functional[j] += v,
            Var::State(bi, idx) => {
                let blk = &blocks[bi];
                let tpx = blk.free.len();
                // x(k) depends on the inputs of stages 0..k-1 only.
                let k = idx / blk.nx + 1;
                for j in 0..k * blk.nu {
                    functional[blk.input + j] += v * blk.sensitivity[j * tpx + idx];
                }
                constant += v * blk.free[idx];
            }
            Var::Slack if v > 0.0 => return None,
            Var::Slack => {}
        }
    }
    let (mut largest, mut reach) = (constant, 0.0);
    for ((&f, &l), &h) in functional.iter().zip(lo).zip(hi) {
        if f != 0.0 {
            largest += f * if f > 0.0 { h } else { l };
            reach += f.abs() * (h - l) / 2.0;
        }
    }
    Some((largest, reach))
}
