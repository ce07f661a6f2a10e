//! One convex iteration of an MPC program over one or more agents, as a
//! Clarabel conic program: min 1/2 z'Pz + q'z  s.t.  Az + s = b, s in K.
//!
//! Every controller of the comparison is an instance of this one program:
//! DSMPC (one agent, neighbours as estimated targets, compatibility cones),
//! MPC-DC (the same with distance constraints), NC-DHCBF (one step, an input
//! reference), CLF-CBF and centralised MPC (all agents, coupled terms).
//!
//! z = [for each block: u(0..Tp-1), x(1..Tp); one rho per soft terminal
//! group; one sigma per block with avoidance barriers; the [`lookahead`]'s
//! inputs and slack per block that has one] (`layout.rs`). Each
//! constraint family owns its rows' layout, their assembly at each iterate
//! and their evaluation on the true rollout; in cone order:
//! - zero cone: [`dynamics`] of every block;
//! - nonnegative cone, per block: input and state [`bounds`], [`safety`]
//!   rows, [`guard`] rows, [`commitment`] rows, [`backup`] rows,
//!   [`lookahead`] rows; then rho,
//!   sigma, tau >= 0;
//! - second-order cones: [`compatibility`] of every block, then the
//!   [`terminal`] groups.
//!
//! The safety rows of avoidance barriers can be made soft: each block with
//! any has one slack sigma >= 0 (costed [`AVOIDANCE_WEIGHT`] sigma) that
//! [`Program::soften_avoidance`] adds to all of them. They constrain where
//! the others are predicted to be, which their own plans contradict often
//! enough to make the program infeasible though nothing is unsafe yet; the
//! hard guarantee is the guard row. The convex iteration solves with hard
//! rows first (the slack column then stands alone, because soft solves are
//! markedly dearer for Clarabel: `docs/performance.md#formulation`) and
//! softens them only when that is infeasible.
//!
//! The sparsity pattern is fixed at construction (structural zeros kept,
//! presolve off), so an iteration only overwrites values. Clarabel solves
//! for the step from the linearisation point (`conic.rs`), so that its
//! relative stopping tests do not depend on where the origin is
//! (`docs/method.md#step-formulation`; tested in `tests/tests/dsmpc_paper.rs`).

pub mod backup;
pub mod bounds;
pub mod commitment;
pub mod compatibility;
mod conic;
pub mod continuation;
pub mod cost;
mod curvature;
mod dynamics;
pub mod guard;
mod layout;
pub mod lookahead;
pub mod robust;
pub mod safety;
mod screen;
pub mod spec;
pub mod terminal;
#[cfg(test)]
mod tests;
pub mod work;

pub use spec::{Block, BlockInput, CostEdge, Other, ProgramSpec, SafetyForm, StepInput, TerminalGroup};
pub use work::AVOIDANCE_WEIGHT;

use crate::solver::settings::ConicSettings;
use crate::solver::status::{ConicStatus, Group};
use crate::sparse::{add_symmetric_product, add_transpose_product, Pattern, Slot};
use backup::Backup;
use bounds::{InputBounds, StateBounds};
use clarabel::solver::SupportedConeT;
use commitment::Commitments;
use compatibility::Compatibility;
use conic::Conic;
use dynamics::Dynamics;
use guard::Guards;
use layout::{Columns, Rows, Sink};
use lookahead::Lookahead;
use safety::Safety;
use screen::Screen;
use terminal::Terminal;
use work::Work;

/// The rows of one block, family by family.
struct BlockRows {
    dynamics: Dynamics,
    inputs: InputBounds,
    states: StateBounds,
    safety: Safety,
    guards: Guards,
    commitments: Commitments,
    backup: Option<Backup>,
    lookahead: Option<Lookahead>,
    compatibility: Option<Compatibility>,
}

/// The conic program with its fixed pattern and reusable solver.
pub struct Program {
    /// The program's structure.
    pub spec: ProgramSpec,
    cols: Columns,
    blocks: Vec<BlockRows>,
    terminal: Vec<Terminal>,
    /// Entries of sigma in the avoidance rows: 0 (hard) or -1 (soft).
    sigma_slots: Vec<Slot>,
    avoidance_soft: bool,
    /// The top gain phi_m of each block's obstacle barriers as declared
    /// (`None` for avoidance barriers), for [`Program::relax_decay`].
    nominal_decay: Vec<Vec<Option<f64>>>,
    q: Vec<f64>,
    a: Pattern,
    b: Vec<f64>,
    conic: Conic,
    /// Which rows the next solve leaves out.
    screen: Screen,
    /// The linearisation point as a z: Clarabel solves for the step z - origin.
    origin: Vec<f64>,
    /// The columns that set the KKT test's scale: all but the slacks.
    scaled: Vec<bool>,
    work: Work,
    /// The dynamics' curvature in P (`curvature.rs`), when on.
    curvature: Option<curvature::Curvature>,
}

impl Program {
    /// Lays out the program of `spec`: every family declares its rows, in
    /// cone order; with the dynamics' curvature in P when `curvature`, and
    /// a look-ahead of `lookahead` steps (0: none) and backup rollouts of
    /// at most `backup` steps (0: none).
    pub fn new(spec: ProgramSpec, settings: ConicSettings, curvature: bool, lookahead: usize, backup: usize) -> Self {
        let tp = spec.tp;
        let cols = Columns::new(&spec, lookahead);
        let mut rows = Rows::default();
        let dynamics: Vec<Dynamics> = (spec.blocks.iter().enumerate())
            .map(|(bi, blk)| Dynamics::layout(&mut rows, &cols, bi, blk, tp))
            .collect();
        rows.close(SupportedConeT::ZeroConeT);
        let mut sigma_slots = Vec::new();
        let mut nonnegative = Vec::new();
        // The rows that may be left out of a solve: all inequality rows but
        // the input bounds (they make the box) and the look-ahead's (its
        // columns are not the box's).
        let mut screened = Vec::new();
        for (bi, blk) in spec.blocks.iter().enumerate() {
            let a = &blk.agent;
            let inputs = InputBounds::layout(&mut rows, &cols, bi, a, tp);
            let first = rows.next();
            let states = StateBounds::layout(&mut rows, &cols, bi, a, tp);
            let safety = Safety::layout(&mut rows, &cols, bi, blk, tp, &mut sigma_slots);
            let guards = Guards::layout(&mut rows, &cols, bi, a, tp);
            let commitments = Commitments::layout(&mut rows, &cols, bi, a, tp);
            let backup = backup::applies(blk, backup).then(|| Backup::layout(&mut rows, &cols, bi, blk, tp, backup));
            screened.push(first..rows.next());
            let lookahead =
                (cols.lookahead[bi].is_some()).then(|| Lookahead::layout(&mut rows, &cols, bi, a, tp, lookahead));
            nonnegative.push((inputs, states, safety, guards, commitments, backup, lookahead));
        }
        for c in cols.slacks(&spec) {
            let r = rows.push(0.0);
            rows.constant(r, c, -1.0);
        }
        rows.close(SupportedConeT::NonnegativeConeT);
        let blocks: Vec<BlockRows> = (spec.blocks.iter().enumerate().zip(dynamics).zip(nonnegative))
            .map(
                |(((bi, blk), dynamics), (inputs, states, safety, guards, commitments, backup, lookahead))| BlockRows {
                    dynamics,
                    inputs,
                    states,
                    safety,
                    guards,
                    commitments,
                    backup,
                    lookahead,
                    compatibility: blk
                        .compatibility
                        .then(|| Compatibility::layout(&mut rows, &cols, bi, &blk.agent, tp)),
                },
            )
            .collect();
        let terminal = (spec.terminal.iter().zip(&cols.rho))
            .map(|(g, rho)| Terminal::layout(&mut rows, &cols, &spec, g, *rho))
            .collect();
        let p = cost::hessian(&spec, &cols, curvature);
        let curved = curvature && spec.blocks.iter().any(curvature::curved);
        let curvature = curved.then(|| curvature::Curvature::new(&spec, &cols, &p));
        let n = cols.n;
        let mut scaled = vec![true; n];
        cols.slacks(&spec).for_each(|c| scaled[c] = false);
        let (a, b, cones) = rows.build(n);
        if !settings.screening {
            screened.clear();
        }
        let dynamics: Vec<&Dynamics> = blocks.iter().map(|r| &r.dynamics).collect();
        let mut second_order = Vec::new();
        let mut row = 0;
        for cone in &cones {
            let n = conic::rows_of(cone);
            if settings.screening && matches!(cone, SupportedConeT::SecondOrderConeT(_)) {
                second_order.push(row..row + n);
            }
            row += n;
        }
        let rows = screened.into_iter().flatten();
        let screen = Screen::new(&spec, &cols, &dynamics, &a, rows, second_order.into_iter());
        let nominal_decay = (spec.blocks.iter())
            .map(|blk| {
                (blk.agent.barriers.iter())
                    .map(|b| b.neighbour.is_none().then(|| b.phi[b.phi.len() - 1]))
                    .collect()
            })
            .collect();
        Program {
            spec,
            cols,
            blocks,
            terminal,
            sigma_slots,
            avoidance_soft: false,
            nominal_decay,
            q: vec![0.0; n],
            a,
            b,
            conic: Conic::new(p, cones, settings),
            screen,
            origin: vec![0.0; n],
            scaled,
            work: Work::default(),
            curvature,
        }
    }

    /// Relaxes the decay of the top level of every obstacle barrier's psi
    /// chain: phi_m becomes phi_m + (1 - phi_m) `relax`, `relax` in [0, 1]
    /// (0: as declared; 1: psi_{m-1}(x(k+1)) >= 0). The lower levels keep
    /// their gains, so C^{m-1}, ..., C^0 stay forward invariant and h >= 0
    /// along every plan that meets the relaxed rows.
    pub fn relax_decay(&mut self, relax: f64) {
        for (blk, nominal) in self.spec.blocks.iter_mut().zip(&self.nominal_decay) {
            for (b, phi_m) in blk.agent.barriers.iter_mut().zip(nominal) {
                if let (Some(phi_m), Some(top)) = (phi_m, b.phi.last_mut()) {
                    *top = phi_m + (1.0 - phi_m) * relax;
                }
            }
        }
    }

    /// Makes the avoidance rows soft (their slack enters them) or hard.
    /// Returns whether anything changed.
    pub fn soften_avoidance(&mut self, soft: bool) -> bool {
        if self.sigma_slots.is_empty() || self.avoidance_soft == soft {
            return false;
        }
        self.avoidance_soft = soft;
        let value = if soft { -1.0 } else { 0.0 };
        for &s in &self.sigma_slots {
            self.a.set(s, value);
        }
        true
    }

    /// Number of variables.
    pub fn n(&self) -> usize {
        self.cols.n
    }

    /// Number of constraint rows.
    pub fn rows(&self) -> usize {
        self.b.len()
    }

    /// Columns of u(0..Tp-1) of block `b` in the solution vector.
    pub fn input_columns(&self, b: usize) -> std::ops::Range<usize> {
        self.cols.inputs(b)
    }

    /// The columns of block `b`'s look-ahead inputs w (empty: it has none).
    pub fn lookahead_columns(&self, b: usize) -> std::ops::Range<usize> {
        let nu = self.spec.blocks[b].agent.nu();
        self.blocks[b].lookahead.as_ref().map_or(0..0, |l| l.columns(nu))
    }

    /// The largest violation of block `b`'s backup rows on the true
    /// rollout from `x_end` (0 without them).
    pub fn backup_violation(&mut self, b: usize, x_end: &[f64], commitments: &[Vec<f64>]) -> f64 {
        match &self.blocks[b].backup {
            Some(r) => r.violation(
                &self.spec.blocks[b].agent,
                self.spec.tp,
                x_end,
                commitments,
                &mut self.work.backup,
            ),
            None => 0.0,
        }
    }

    /// The largest violation of block `b`'s look-ahead from `x_end` under
    /// `w` on the true rollout (0 without one).
    pub fn lookahead_violation(&mut self, b: usize, x_end: &[f64], w: &[f64]) -> f64 {
        match &self.blocks[b].lookahead {
            Some(l) => l.violation(&self.spec.blocks[b].agent, x_end, w, &mut self.work.lookahead),
            None => 0.0,
        }
    }

    /// Writes the program linearised at (ubar, xbar) and the look-aheads'
    /// wbar of every block, with the trust regions |u - ubar| <= radius[b]
    /// and |w - wbar| <= radius[b].
    pub fn assemble(
        &mut self,
        ubar: &[Vec<f64>],
        xbar: &[Vec<f64>],
        wbar: &[Vec<f64>],
        input: &StepInput,
        radius: &[f64],
    ) {
        let tp = self.spec.tp;
        self.origin.iter_mut().for_each(|v| *v = 0.0);
        let mut out = Sink {
            a: &mut self.a,
            b: &mut self.b,
        };
        for (bi, (blk, rows)) in self.spec.blocks.iter().zip(&self.blocks).enumerate() {
            let (ub, xb) = (&ubar[bi], &xbar[bi]);
            rows.dynamics.assemble(&mut out, blk, ub, xb, &mut self.work);
            rows.safety.assemble(&mut out, blk, ub, xb, input, &mut self.work);
            rows.guards
                .assemble(&mut out, &blk.agent, bi, xb, input, &mut self.work);
            rows.commitments
                .assemble(&mut out, &blk.agent, bi, xb, input, &mut self.work);
            rows.inputs.assemble(&mut out, &blk.agent, ub, radius[bi]);
            if let Some(r) = &rows.backup {
                let x_end = &xb[tp * blk.agent.nx()..];
                let commitments = &input.blocks[bi].commitments;
                r.assemble(&mut out, &blk.agent, tp, x_end, commitments, &mut self.work.backup);
            }
            if let Some(c) = &rows.compatibility {
                c.assemble(&mut out, input.blocks[bi].eta, &input.blocks[bi].estimate);
            }
            if let Some(l) = &rows.lookahead {
                let a = &blk.agent;
                let x_end = &xb[tp * a.nx()..];
                l.assemble(&mut out, a, x_end, &wbar[bi], radius[bi], &mut self.work.lookahead);
                self.origin[l.columns(a.nu())].copy_from_slice(&wbar[bi]);
            }
            self.origin[self.cols.inputs(bi)].copy_from_slice(ub);
            self.origin[self.cols.states(bi)].copy_from_slice(&xb[blk.agent.nx()..]);
        }
        cost::linear(&self.spec, &self.cols, input, self.avoidance_soft, &mut self.q);
        if let Some(curvature) = &mut self.curvature {
            let (cost, duals) = (self.conic.cost_hessian(), self.conic.last_duals());
            let values = curvature.assemble(&self.spec, ubar, xbar, duals, cost);
            self.conic.set_model_hessian(values);
        }
        for (gi, (t, g)) in self.terminal.iter().zip(&self.spec.terminal).enumerate() {
            let nx = self.spec.blocks[g.block].agent.nx();
            let beta = input.beta[gi];
            t.assemble(&mut out, g, tp, nx, &self.cols, beta, input, xbar, &mut self.work);
        }
    }

    /// Switches a group of rows off; returns the right-hand side to restore.
    pub fn relax(&mut self, group: Group) -> Vec<f64> {
        let saved = self.b.clone();
        let b = &mut self.b;
        for rows in &self.blocks {
            match group {
                Group::Compatibility => rows.compatibility.iter().for_each(|c| c.relax(b)),
                Group::Safety(_) => rows.safety.relax(b),
                Group::Guard => {
                    rows.guards.relax(b);
                    rows.commitments.relax(b);
                }
                Group::StateBounds => rows.states.relax(b),
                Group::Backup => rows.backup.iter().for_each(|r| r.relax(b)),
                Group::Terminal => {}
            }
        }
        if group == Group::Terminal {
            self.terminal.iter().for_each(|t| t.relax(b));
        }
        saved
    }

    /// Restores the right-hand side saved by [`Program::relax`].
    pub fn restore(&mut self, saved: Vec<f64>) {
        self.b = saved;
    }

    /// Solves the current program into `z`. A solve without the rows that
    /// cannot bind that reaches Clarabel's iteration limit or fails is
    /// retried with every row: the feasible set is the same, Clarabel's
    /// central path is not, and a path that stalls without the rows left
    /// out can succeed with them (`docs/reliability.md#solver-retries`).
    pub fn solve(&mut self, z: &mut [f64]) -> ConicStatus {
        self.screen.update(&self.a, &self.b, &self.origin, &self.cols);
        let (kept, step_b) = (self.screen.kept(), self.screen.step_b());
        let status = self.conic.solve(&self.q, &self.a, step_b, &self.origin, kept, z);
        let retry = matches!(status, ConicStatus::IterationLimit | ConicStatus::Failed(_));
        if !(retry && self.screen.leaves_out_any()) {
            return status;
        }
        self.screen.keep_all();
        let (kept, step_b) = (self.screen.kept(), self.screen.step_b());
        self.conic.solve(&self.q, &self.a, step_b, &self.origin, kept, z)
    }

    /// Clarabel setups so far (`Conic::setups`).
    pub fn setups(&self) -> usize {
        self.conic.setups()
    }

    /// The KKT residuals (stationarity, complementarity) of the program as
    /// last assembled, at its linearisation point with the slacks (rho,
    /// sigma) of the last solution `z`, with that solve's multipliers
    /// (`Conic::kkt`), those of the terminal cones expressed in the cones
    /// as assembled ([`Terminal::transport`]) and those of the dynamics the
    /// adjoints of this point ([`Dynamics::adjoint`]).
    pub fn kkt(&mut self, z: &[f64]) -> Option<(f64, f64)> {
        for c in self.cols.slacks(&self.spec) {
            self.origin[c] = z[c];
        }
        let duals = self.conic.duals_mut();
        if duals.len() == self.b.len() {
            for t in &self.terminal {
                t.transport(duals);
            }
            for rows in &self.blocks {
                rows.dynamics.clear(duals);
            }
            let gradient = &mut self.work.gradient;
            gradient.clear();
            gradient.extend_from_slice(&self.q);
            add_symmetric_product(self.conic.cost_hessian(), &self.origin, gradient);
            let duals = self.conic.duals_mut();
            add_transpose_product(&self.a.matrix, duals, gradient);
            for (bi, rows) in self.blocks.iter().enumerate() {
                rows.dynamics.adjoint(&self.a, &self.cols, bi, gradient, duals);
            }
        }
        let residuals = self.conic.kkt(&self.q, &self.a, &self.b, &self.origin, &self.scaled);
        for c in self.cols.slacks(&self.spec) {
            self.origin[c] = 0.0;
        }
        residuals
    }

    /// Interior-point iterations of the last solve.
    pub fn ipm_iterations(&self) -> u32 {
        self.conic.iterations()
    }
}
