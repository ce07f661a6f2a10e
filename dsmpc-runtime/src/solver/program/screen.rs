//! Rows that cannot bind. An inequality row whose largest value over the
//! input box, with the states the linearised dynamics give those inputs,
//! stays below its right-hand side is implied by the input bounds and the
//! dynamics: the conic solve leaves it out. So is a second-order cone
//! [t; v] whose t over the box stays above the largest |v| there (a bound
//! from each entry's range: sufficient, not necessary). That changes neither
//! the feasible set nor the optimum (their multipliers are zero), and spares
//! Clarabel their share of every factorisation and interior-point
//! iterations: rows far from binding slow its central path (a far
//! obstacle's, speed bounds a short horizon cannot reach, a compatibility
//! cone whose estimate the plan cannot leave;
//! `docs/performance.md#screening`).
//!
//! Everything is in the step from the linearisation point, as Clarabel sees
//! it. The box is the inputs' bounds, which contain every trust region, so a
//! shrinking trust region never changes what is left out. A row or cone is
//! left out once its margin over the box exceeds its reach by
//! [`HYSTERESIS`] and taken back as soon as it could bind, so that one near
//! the edge does not make Clarabel set up afresh at every step.

use super::dynamics::{Dynamics, StageSlots};
use super::layout::Columns;
use super::spec::ProgramSpec;
use crate::sparse::{add_product, Pattern};

/// A row is left out when its least slack over the box exceeds its reach
/// (half the range of its value over the box) by this share of the reach;
/// a cone likewise, with the sum of t's reach and the norm of v's.
pub const HYSTERESIS: f64 = 0.1;

/// What a column of a screened row is.
#[derive(Clone, Copy)]
enum Var {
    /// An input step: its index among all blocks' stacked inputs.
    Input(usize),
    /// A state step of block b: (b, index into x(1..=Tp)).
    State(usize, usize),
    /// A slack (rho, sigma, tau >= 0): a negative entry only loosens an
    /// inequality row (a cone with one is never left out).
    Slack,
}

/// Rows that may be left out together: one inequality row, or the rows of
/// one second-order cone; its first row, and its rows among the screen's.
struct Candidate {
    first: usize,
    rows: std::ops::Range<usize>,
    second_order: bool,
}

/// A screened row: its entries among the screen's, and the stacked inputs
/// its value can depend on.
struct Row {
    entries: std::ops::Range<usize>,
    span: std::ops::Range<usize>,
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
    /// dx(1..=Tp)/du(0..Tp-1), one row of Tp nu per state, and the
    /// states' step with the inputs held (nonzero only off a rollout).
    sensitivity: Vec<f64>,
    free: Vec<f64>,
}

/// Which rows the next conic solve keeps, and the right-hand side of its step.
pub struct Screen {
    tp: usize,
    blocks: Vec<BlockDynamics>,
    candidates: Vec<Candidate>,
    rows: Vec<Row>,
    /// Every screened row's entries (what, value index), row by row.
    entries: Vec<(Var, usize)>,
    kept: Vec<bool>,
    /// The input steps' box over all blocks.
    lo: Vec<f64>,
    hi: Vec<f64>,
    /// A row's coefficients on the stacked input steps.
    functional: Vec<f64>,
    step_b: Vec<f64>,
}

impl Screen {
    /// A screen of the inequality rows `rows` and the second-order cones
    /// `cones` (their row ranges) of the program laid out as `cols` with
    /// matrix `a`; a row or cone with a column that is no block's input,
    /// state or slack always stays.
    pub fn new(
        spec: &ProgramSpec,
        cols: &Columns,
        dynamics: &[&Dynamics],
        a: &Pattern,
        rows: impl Iterator<Item = usize>,
        cones: impl Iterator<Item = std::ops::Range<usize>>,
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
        // The screened rows, grouped, and their entries by row (the
        // matrix's compressed columns transposed: counted, then placed).
        let mut slot = vec![usize::MAX; m];
        let mut candidates: Vec<Candidate> = Vec::new();
        let mut screened = Vec::new();
        let groups = rows.map(|r| (r..r + 1, false)).chain(cones.map(|c| (c, true)));
        for (range, second_order) in groups {
            let first = screened.len();
            for r in range.clone() {
                slot[r] = screened.len();
                screened.push(r);
            }
            candidates.push(Candidate {
                first: range.start,
                rows: first..screened.len(),
                second_order,
            });
        }
        let mx = &a.matrix;
        let mut start = vec![0; screened.len() + 1];
        for &r in &mx.rowval {
            if slot[r] != usize::MAX {
                start[slot[r] + 1] += 1;
            }
        }
        for i in 0..screened.len() {
            start[i + 1] += start[i];
        }
        let mut entries = vec![(Var::Slack, 0); start[screened.len()]];
        let mut next = start.clone();
        let mut foreign = vec![false; screened.len()];
        for (col, var) in var.iter().enumerate() {
            for k in mx.colptr[col]..mx.colptr[col + 1] {
                let i = slot[mx.rowval[k]];
                if i == usize::MAX {
                    continue;
                }
                entries[next[i]] = (var.unwrap_or(Var::Slack), k);
                next[i] += 1;
                foreign[i] |= var.is_none();
            }
        }
        let span = |entries: &[(Var, usize)]| {
            let spans = entries.iter().filter_map(|&(var, _)| match var {
                Var::Input(j) => Some(j..j + 1),
                Var::State(bi, idx) => {
                    let b = &blocks[bi];
                    Some(b.input..b.input + (idx / b.nx + 1) * b.nu)
                }
                Var::Slack => None,
            });
            spans
                .reduce(|a, b| a.start.min(b.start)..a.end.max(b.end))
                .unwrap_or(0..0)
        };
        let rows: Vec<Row> = (0..screened.len())
            .map(|i| Row {
                entries: start[i]..start[i + 1],
                span: span(&entries[start[i]..start[i + 1]]),
            })
            .collect();
        // A cone with a slack, or anything with a column of another kind, stays.
        candidates.retain(|c| {
            let slack = |i: usize| {
                entries[rows[i].entries.clone()]
                    .iter()
                    .any(|e| matches!(e.0, Var::Slack))
            };
            let stays = c.rows.clone().any(|i| foreign[i] || (c.second_order && slack(i)));
            !stays && c.rows.clone().any(|i| !rows[i].entries.is_empty())
        });
        Screen {
            tp: spec.tp,
            blocks,
            candidates,
            rows,
            entries,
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

    /// Whether the next solve leaves any row out.
    pub fn leaves_out_any(&self) -> bool {
        self.kept.iter().any(|k| !k)
    }

    /// Keeps every row in the next solve (until `update` screens again).
    pub fn keep_all(&mut self) {
        self.kept.fill(true);
    }

    /// The right-hand side b - A origin of the step, as `update` computed it.
    pub fn step_b(&self) -> &[f64] {
        &self.step_b
    }

    /// Decides which rows the next solve of the program Az <= b, laid out
    /// as `cols` and linearised at `origin`, keeps.
    pub fn update(&mut self, a: &Pattern, b: &[f64], origin: &[f64], cols: &Columns) {
        self.step_b.clear();
        self.step_b.extend_from_slice(b);
        add_product(&a.matrix, origin, -1.0, &mut self.step_b);
        if self.candidates.is_empty() {
            return;
        }
        let values = &a.matrix.nzval;
        for (bi, blk) in self.blocks.iter_mut().enumerate() {
            let ubar = &origin[cols.inputs(bi)];
            for (j, u) in ubar.iter().enumerate() {
                self.lo[blk.input + j] = blk.u_min[j % blk.nu] - u;
                self.hi[blk.input + j] = blk.u_max[j % blk.nu] - u;
            }
            blk.propagate(self.tp, values, &self.step_b);
        }
        for i in 0..self.candidates.len() {
            let margin = self.margin(i, values);
            let c = &self.candidates[i];
            let kept = &mut self.kept[c.first..c.first + c.rows.len()];
            // (A NaN compares false: the rows stay.)
            let leave_out = margin.is_some_and(|(margin, reach)| {
                if kept[0] {
                    margin > HYSTERESIS * reach
                } else {
                    margin >= 0.0
                }
            });
            kept.iter_mut().for_each(|k| *k = !leave_out);
        }
    }

    /// The margin over the box and the reach of the candidate that starts
    /// at `row`, as `update` last computed them (`None`: not a candidate, or
    /// a slack tightens it).
    #[cfg(test)]
    pub fn margin_and_reach(&mut self, a: &Pattern, row: usize) -> Option<(f64, f64)> {
        let i = self.candidates.iter().position(|c| c.first == row)?;
        self.margin(i, &a.matrix.nzval)
    }

    /// Candidate i's margin over the box and its reach ([`margin_over_box`])
    /// for the matrix's values `values`.
    fn margin(&mut self, i: usize, values: &[f64]) -> Option<(f64, f64)> {
        let c = &self.candidates[i];
        let (entries, blocks, lo, hi, functional) =
            (&self.entries, &self.blocks, &self.lo, &self.hi, &mut self.functional);
        let range = |row: &Row| value_range(&entries[row.entries.clone()], row, blocks, values, functional, lo, hi);
        margin_over_box(&self.rows[c.rows.clone()], c, &self.step_b, range)
    }
}

impl BlockDynamics {
    /// The sensitivities and free response of x(1..=Tp) at these values.
    fn propagate(&mut self, tp: usize, values: &[f64], step_b: &[f64]) {
        let (nx, nu) = (self.nx, self.nu);
        let tpu = tp * nu;
        self.sensitivity.iter_mut().for_each(|v| *v = 0.0);
        for k in 0..tp {
            // x(k+1) = A_k x(k) + B_k u(k): the rows of x(k+1) from those of x(k).
            let (earlier, later) = self.sensitivity.split_at_mut(k * nx * tpu);
            for &(e, nz) in &self.b[k] {
                later[(e % nx) * tpu + k * nu + e / nx] = -values[nz];
            }
            // (Stage 0 has no A: x(0) is data.)
            for &(e, nz) in &self.a[k] {
                let from = &earlier[((k - 1) * nx + e / nx) * tpu..][..k * nu];
                let to = &mut later[(e % nx) * tpu..][..k * nu];
                to.iter_mut().zip(from).for_each(|(t, f)| *t -= values[nz] * f);
            }
        }
        self.free.copy_from_slice(&step_b[self.row..self.row + tp * nx]);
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

/// A candidate's margin over the box and its reach (`rows`: its rows): an inequality row's
/// least slack and half its range; a cone's least t less the largest |v|
/// (each entry at the end of its range farther from zero), and the sum of
/// t's reach and the norm of v's. `range` gives a row's value range over
/// the box (`None`: a slack tightens it).
fn margin_over_box(
    rows: &[Row],
    c: &Candidate,
    step_b: &[f64],
    mut range: impl FnMut(&Row) -> Option<(f64, f64)>,
) -> Option<(f64, f64)> {
    let (low, high) = range(&rows[0])?;
    let (mut margin, mut reach) = (step_b[c.first] - high, (high - low) / 2.0);
    if c.second_order {
        let (mut largest, mut spread) = (0.0, 0.0);
        for (i, row) in rows.iter().enumerate().skip(1) {
            let (low, high) = range(row)?;
            let s = step_b[c.first + i];
            largest += f64::max((s - high).abs(), (s - low).abs()).powi(2);
            spread += ((high - low) / 2.0).powi(2);
        }
        margin -= f64::sqrt(largest);
        reach += f64::sqrt(spread);
    }
    Some((margin, reach))
}

/// The range (least, largest) of the value of `row`, with entries
/// `entries`, over the box, its states given by the dynamics; `None` when a
/// slack's entry tightens the row.
fn value_range(
    entries: &[(Var, usize)],
    row: &Row,
    blocks: &[BlockDynamics],
    values: &[f64],
    functional: &mut [f64],
    lo: &[f64],
    hi: &[f64],
) -> Option<(f64, f64)> {
    let span = row.span.clone();
    functional[span.clone()].iter_mut().for_each(|v| *v = 0.0);
    let mut constant = 0.0;
    for &(var, nz) in entries {
        let v = values[nz];
        match var {
            Var::Input(j) => functional[j] += v,
            Var::State(bi, idx) => {
                let blk = &blocks[bi];
                let tpu = blk.sensitivity.len() / blk.free.len();
                // x(k) depends on the inputs of stages 0..k-1 only.
                let inputs = (idx / blk.nx + 1) * blk.nu;
                let row = &blk.sensitivity[idx * tpu..][..inputs];
                let f = &mut functional[blk.input..][..inputs];
                f.iter_mut().zip(row).for_each(|(f, s)| *f += v * s);
                constant += v * blk.free[idx];
            }
            Var::Slack if v > 0.0 => return None,
            Var::Slack => {}
        }
    }
    let (mut least, mut largest) = (constant, constant);
    for ((&f, &l), &h) in functional[span.clone()].iter().zip(&lo[span.clone()]).zip(&hi[span]) {
        if f != 0.0 {
            let (a, b) = (f * l, f * h);
            least += a.min(b);
            largest += a.max(b);
        }
    }
    Some((least, largest))
}
