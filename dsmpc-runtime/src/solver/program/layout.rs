//! Where everything sits in a program: the columns of each block's inputs
//! and states and of the slacks, and the rows as the families declare them.

use super::spec::{Other, ProgramSpec};
use crate::sparse::{Pattern, PatternBuilder, Slot};
use clarabel::solver::SupportedConeT;

/// The columns of z = [for each block: u(0..Tp-1), x(1..Tp); one rho per
/// soft terminal group; one sigma per block with avoidance barriers; per
/// block with a look-ahead its inputs w and slack tau (`lookahead.rs`)].
pub struct Columns {
    tp: usize,
    /// (first u column, first x column, nx, nu) of each block.
    blocks: Vec<(usize, usize, usize, usize)>,
    /// The rho column of each terminal group (`None`: hard).
    pub rho: Vec<Option<usize>>,
    /// The sigma column of each block (`None`: no avoidance barrier).
    pub sigma: Vec<Option<usize>>,
    /// The first w column of each block's look-ahead (`None`: none); its tau follows the w's.
    pub lookahead: Vec<Option<usize>>,
    /// Number of columns.
    pub n: usize,
}

impl Columns {
    /// The columns of `spec` with a look-ahead of `lookahead` steps.
    pub fn new(spec: &ProgramSpec, lookahead: usize) -> Columns {
        let mut n = 0;
        let mut blocks = Vec::new();
        for b in &spec.blocks {
            let (nx, nu) = (b.agent.nx(), b.agent.nu());
            blocks.push((n, n + spec.tp * nu, nx, nu));
            n += spec.tp * (nu + nx);
        }
        let mut next = || {
            n += 1;
            n - 1
        };
        let rho = spec.terminal.iter().map(|g| g.slack.map(|_| next())).collect();
        let sigma = (spec.blocks.iter())
            .map(|b| b.agent.barriers.iter().any(|u| u.neighbour.is_some()).then(&mut next))
            .collect();
        let mut first_w = Vec::new();
        for b in &spec.blocks {
            let applies = super::continuation::applies(b, lookahead);
            first_w.push(applies.then_some(n));
            if applies {
                n += super::continuation::BLOCKS * b.agent.nu() + 1;
            }
        }
        Columns {
            tp: spec.tp,
            blocks,
            rho,
            sigma,
            lookahead: first_w,
            n,
        }
    }

    /// The slack columns: rho, sigma and the look-ahead's tau.
    pub fn slacks<'a>(&'a self, spec: &'a ProgramSpec) -> impl Iterator<Item = usize> + 'a {
        let tau = (self.lookahead.iter().zip(&spec.blocks))
            .filter_map(|(w, b)| w.map(|w| w + super::continuation::BLOCKS * b.agent.nu()));
        self.rho.iter().chain(&self.sigma).flatten().copied().chain(tau)
    }

    /// Column of x_i(k) of block b, k = 1..=Tp.
    pub fn x(&self, b: usize, k: usize, i: usize) -> usize {
        self.blocks[b].1 + (k - 1) * self.blocks[b].2 + i
    }

    /// Column of u_i(k) of block b, k = 0..Tp-1.
    pub fn u(&self, b: usize, k: usize, i: usize) -> usize {
        self.blocks[b].0 + k * self.blocks[b].3 + i
    }

    /// First column of x_o(Tp) for a variable other end of a coupling term.
    pub fn other_terminal(&self, o: Other) -> Option<usize> {
        match o {
            Other::Block(j) => Some(self.x(j, self.tp, 0)),
            Other::Target(_) => None,
        }
    }

    /// The columns of u(0..Tp-1) of block b.
    pub fn inputs(&self, b: usize) -> std::ops::Range<usize> {
        let (u, _, _, nu) = self.blocks[b];
        u..u + self.tp * nu
    }

    /// The columns of x(1..=Tp) of block b.
    pub fn states(&self, b: usize) -> std::ops::Range<usize> {
        let (_, x, nx, _) = self.blocks[b];
        x..x + self.tp * nx
    }
}

/// The constraint rows as the families declare them, in cone order.
#[derive(Default)]
pub struct Rows {
    pattern: PatternBuilder,
    constant: Vec<(Slot, f64)>,
    /// The right-hand side as declared (rows whose b changes are overwritten at assembly).
    pub b: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
    /// First row of the cone being declared.
    open: usize,
}

impl Rows {
    /// The next row's index.
    pub fn next(&self) -> usize {
        self.b.len()
    }

    /// Appends a row with right-hand side `b`; returns its index.
    pub fn push(&mut self, b: f64) -> usize {
        self.b.push(b);
        self.b.len() - 1
    }

    /// An entry whose value is set at assembly.
    pub fn entry(&mut self, row: usize, col: usize) -> Slot {
        self.pattern.add(row, col)
    }

    /// An entry whose value never changes.
    pub fn constant(&mut self, row: usize, col: usize, value: f64) {
        let slot = self.pattern.add(row, col);
        self.constant.push((slot, value));
    }

    /// Closes the rows declared since the last cone as a zero or nonnegative
    /// cone (`cone(rows)`), if there are any.
    pub fn close(&mut self, cone: fn(usize) -> SupportedConeT<f64>) {
        let rows = self.next() - self.open;
        if rows > 0 {
            self.cones.push(cone(rows));
        }
        self.open = self.next();
    }

    /// Closes the rows since the last cone as one second-order cone.
    pub fn close_second_order(&mut self) {
        self.close(SupportedConeT::SecondOrderConeT);
    }

    /// The matrix with its constant entries set, the right-hand side and the cones.
    pub fn build(self, n: usize) -> (Pattern, Vec<f64>, Vec<SupportedConeT<f64>>) {
        let mut a = self.pattern.build(self.b.len(), n);
        for (s, v) in self.constant {
            a.set(s, v);
        }
        (a, self.b, self.cones)
    }
}

/// What an assembly writes: the matrix's variable entries and the right-hand side.
pub struct Sink<'a> {
    pub a: &'a mut Pattern,
    pub b: &'a mut [f64],
}

impl Sink<'_> {
    #[inline]
    pub fn set(&mut self, slot: Slot, value: f64) {
        self.a.set(slot, value);
    }
}
