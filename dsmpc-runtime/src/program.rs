//! One convex iteration of an MPC program over one or more agents, as a
//! Clarabel conic program: min 1/2 z'Pz + q'z  s.t.  Az + s = b, s in K.
//!
//! Every controller of the comparison is an instance of this one program:
//! DSMPC (one agent, neighbours as estimated targets, compatibility cones),
//! MPC-DC (the same with distance constraints), NC-DHCBF (one step, an input
//! reference), CLF-CBF and centralised MPC (all agents, coupled terms).
//!
//! z = [for each block: u(0..Tp-1), x(1..Tp); then one rho per soft terminal
//! group]. Row blocks, in cone order:
//! - zero cone: dynamics linearised at the iterate (eq. `DSMPCdynamics`);
//! - nonnegative cone: input bounds tightened to a trust region around the
//!   iterate, state bounds (eq. `DSMPCux`), linearised safety rows, one
//!   inter-agent guard row per avoidance barrier (`guard.rs`), rho >= 0,
//!   sigma >= 0;
//! - second-order cones: compatibility ||L(x(k) - x^a(k))|| <= eta for
//!   k = 1..Tp-1 with L'L = Q (eq. `DSMPCcom`), and each terminal group
//!   sum_e v(x_i(Tp) - x_e(Tp) - d_e) <= beta (+ rho) as a rotated cone,
//!   exact because v is a convex quadratic (eq. `vrho`).
//!
//! The safety rows of avoidance barriers can be made soft: each block with
//! any has one slack sigma >= 0 (costed [`AVOIDANCE_WEIGHT`] sigma) that
//! [`Program::soften_avoidance`] adds to all of them. They constrain where
//! the others are predicted to be, which their own plans contradict often
//! enough to make the program infeasible though nothing is unsafe yet; the
//! hard guarantee is the guard row. The convex iteration solves with hard
//! rows first (the slack column then stands alone: soft solves cost
//! Clarabel about 1.6x as much) and softens them only when that is infeasible.
//!
//! The sparsity pattern is fixed at construction (structural zeros kept,
//! presolve off), so an iteration only overwrites values.
//!
//! Clarabel solves for the step z - zbar from the linearisation point zbar,
//! and the terminal cones are centred there too, so that none of its data
//! grows with the distance from the origin: otherwise its stopping tests
//! (relative to the size of the data and the cost, whose constant part is
//! dropped) loosen far from the origin and tighten near it, and the same
//! formation 1 km away moved by up to 9e-3 m (tested in
//! `tests/tests/dsmpc_paper.rs`).

use crate::problem::Agent;
use crate::sparse::{Pattern, PatternBuilder, Slot};
use crate::status::{ConicFailure, ConicStatus, Group};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::{DMatrix, DVector};
use std::collections::BTreeMap;

/// What the safety rows of a block constrain.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SafetyForm {
    /// psi_m(x(k), u(k)) >= 0, k = 0..Tp-1 (DHCBF, eq. `DSMPCdhcbf`).
    Dhcbf,
    /// h(x(k)) >= 0, k = 1..Tp (MPC-DC's distance constraints).
    Distance,
}

/// The agent whose inputs and states are variables of the program.
#[derive(Clone)]
pub struct Block {
    pub agent: Agent,
    pub safety: SafetyForm,
    /// Whether the compatibility cones of DSMPC apply.
    pub compatibility: bool,
}

impl Block {
    /// A block of a controller that exchanges no estimates (NC-DHCBF, CLF-CBF,
    /// centralised MPC): DHCBF safety, no compatibility cones, and no
    /// inter-agent avoidance barriers (they are fed by estimates).
    pub fn without_estimates(agent: &Agent) -> Block {
        Block {
            agent: agent.without_neighbour_barriers(),
            safety: SafetyForm::Dhcbf,
            compatibility: false,
        }
    }
}

/// The other end of a coupling term: a variable block, or a trajectory given
/// with each solve (an estimate or a leader's reference).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Other {
    Block(usize),
    Target(usize),
}

/// ||x_b(k) - x_o(k) - offset||_Q^2 for k = 1..Tp, Q of block b.
#[derive(Clone, Debug)]
pub struct CostEdge {
    pub block: usize,
    pub other: Other,
    pub offset: Vec<f64>,
}

/// sum_e v(x_b(Tp) - x_e(Tp) - d_e) <= beta (+ rho, costed weight * rho^2).
#[derive(Clone, Debug)]
pub struct TerminalGroup {
    pub block: usize,
    pub edges: Vec<(Other, Vec<f64>)>,
    /// `Some(weight)`: soft with slack rho >= 0 costed weight rho^2; `None`: hard.
    pub slack: Option<f64>,
}

/// The structure of a program: fixed for its whole life.
#[derive(Clone)]
pub struct ProgramSpec {
    pub tp: usize,
    pub blocks: Vec<Block>,
    pub cost_edges: Vec<CostEdge>,
    pub terminal: Vec<TerminalGroup>,
}

/// What changes from one step to the next.
#[derive(Clone, Debug, Default)]
pub struct StepInput {
    /// Measured state of each block.
    pub x0: Vec<Vec<f64>>,
    /// Initial guess u(0..Tp-1) of each block.
    pub u_guess: Vec<Vec<f64>>,
    /// Trajectories x(0..=Tp) referred to by `Other::Target`.
    pub targets: Vec<Vec<f64>>,
    /// Each block's own estimate x^a(0..=Tp) (compatibility), empty if unused.
    pub estimates: Vec<Vec<f64>>,
    /// Each block's compatibility bound (infinite: inactive).
    pub eta: Vec<f64>,
    /// Each block's input reference: the cost is ||u - u_ref||_R^2 (zeros: min-norm).
    pub u_ref: Vec<Vec<f64>>,
    /// Bound of each terminal group.
    pub beta: Vec<f64>,
    /// Each block's neighbours' reaches at its guards (`guard.rs`), one per
    /// avoidance barrier in barrier order; missing ones mean the neighbour
    /// follows its estimate exactly.
    pub reach: Vec<Vec<crate::guard::Reach>>,
}

impl StepInput {
    /// Block `b`'s neighbours' reaches (empty if none were given).
    pub fn reaches(&self, b: usize) -> &[crate::guard::Reach] {
        self.reach.get(b).map_or(&[], |d| d.as_slice())
    }
}

/// Clarabel settings we choose.
#[derive(Clone, Debug, PartialEq)]
pub struct ConicSettings {
    pub max_iter: u32,
    pub tol_gap_abs: f64,
    pub tol_gap_rel: f64,
    pub tol_feas: f64,
    pub iterative_refinement: bool,
    /// Clarabel's Ruiz equilibration of the data at setup (the other choice
    /// is tried when a solve fails).
    pub equilibrate: bool,
}

impl Default for ConicSettings {
    /// Tight: Clarabel's default tolerances (1e-8) with iterative refinement.
    fn default() -> Self {
        ConicSettings {
            max_iter: 100,
            tol_gap_abs: 1e-8,
            tol_gap_rel: 1e-8,
            tol_feas: 1e-8,
            iterative_refinement: true,
            equilibrate: true,
        }
    }
}

impl ConicSettings {
    /// Chosen by measurement (BENCHMARKS.md; tested): tolerances 1e-4
    /// without iterative refinement. Converged on paper-3v and paper-3v-b
    /// (Tp = 5) they change cost by < 0.01 %, min d by < 1e-4 and max r by
    /// < 1e-3 against the tight run; a 100-agent swarm's closed loop keeps
    /// min d, the smallest agent distance and max r to 1e-4. Refinement off at
    /// 1e-8 stalls ("insufficient progress"). Equilibration stays on: off, a
    /// swarm's solves are about 12 % faster and real-time iteration stays as
    /// close to the tight run (tested), but converged paper-3v-b moves by
    /// more (cost +0.08 %, three inexact solves).
    pub fn fast() -> Self {
        ConicSettings {
            max_iter: 100,
            tol_gap_abs: 1e-4,
            tol_gap_rel: 1e-4,
            tol_feas: 1e-4,
            iterative_refinement: false,
            equilibrate: true,
        }
    }
}

/// Cost per unit of the largest violation of an avoidance barrier's safety
/// rows. Measured on battery seeds 1-40: 1e2 lets agents close in until
/// their guards fail (25 infeasible runs), 1e4 and 1e6 give 14 each. (A
/// quadratic cost instead made Clarabel report numerical errors on 19 of
/// them; one slack per row gave 22 infeasible runs.)
pub const AVOIDANCE_WEIGHT: f64 = 1e4;

/// Large enough to switch a row off without making the problem badly scaled.
pub const RELAXED: f64 = 1e4;

/// Columns and rows of one block.
struct BlockIndex {
    u: usize,
    x: usize,
    nx: usize,
    nu: usize,
    row_dyn: usize,
    row_x: usize,
    row_u: usize,
    row_safety: usize,
    row_guard: usize,
    row_compat: usize,
    chol_q: DMatrix<f64>,
    /// Slots of the structurally nonzero entries, with their index in the
    /// generated (column-major) Jacobian or gradient.
    dyn_a: Vec<Vec<(usize, Slot)>>,
    dyn_b: Vec<Vec<(usize, Slot)>>,
    /// (stage, entry, slot): most rows constrain one stage, an avoidance
    /// barrier's chain along the predictions (`moving_chain.rs`) several.
    safety_x: Vec<Vec<(usize, usize, Slot)>>,
    safety_u: Vec<Vec<(usize, Slot)>>,
    /// Entries of L in the compatibility cones, with their values.
    compat: Vec<(Slot, f64)>,
    guards: Vec<GuardIndex>,
}

/// The guard row of one avoidance barrier: h(x(stage)) >= 0 at the guard distance.
struct GuardIndex {
    /// Index among the avoidance barriers (into `StepInput::guard_distance`).
    order: usize,
    barrier: usize,
    stage: usize,
    x: Vec<(usize, Slot)>,
}

/// Rows and linear terms of one terminal group.
struct GroupIndex {
    row: usize,
    /// Columns of w = [x_b(Tp); x_o(Tp) of variable others].
    columns: Vec<usize>,
    /// Where each column's value sits in the rollouts: (block, index into x(0..=Tp)).
    rollout_entries: Vec<(usize, usize)>,
    linear: [Vec<Slot>; 2],
    /// v(y) = c + g'y + 1/2 y'Hy of the block's Lyapunov function.
    lyap: (f64, DVector<f64>, DMatrix<f64>),
    /// The group's sum of v as a quadratic in w: Hessian P_w, and F with F'F = P_w / 2.
    hessian: DMatrix<f64>,
    factor: DMatrix<f64>,
}

/// The conic program with its fixed pattern and reusable solver.
pub struct Program {
    pub spec: ProgramSpec,
    blocks: Vec<BlockIndex>,
    groups: Vec<GroupIndex>,
    /// Columns of the avoidance slacks sigma.
    sigma: Vec<usize>,
    /// Entries of sigma in the avoidance rows: 0 (hard) or -1 (soft).
    sigma_slots: Vec<Slot>,
    avoidance_soft: bool,
    n: usize,
    p: CscMatrix<f64>,
    q: Vec<f64>,
    a: Pattern,
    b: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
    settings: ConicSettings,
    solver: Option<DefaultSolver<f64>>,
    /// The linearisation point as a z: Clarabel solves for the step z - origin.
    origin: Vec<f64>,
    work: Work,
}

/// Buffers the assembly reuses, so that an iteration does not allocate.
#[derive(Default)]
struct Work {
    fx: Vec<f64>,
    am: Vec<f64>,
    bm: Vec<f64>,
    gx: Vec<f64>,
    gu: Vec<f64>,
    params: Vec<f64>,
    chain: crate::moving_chain::Buffers,
    /// q and b of the step z - origin.
    step_q: Vec<f64>,
    step_b: Vec<f64>,
    /// A terminal group's columns at the linearisation point.
    wbar: Vec<f64>,
}

/// F with F'F = M for a symmetric positive semidefinite M.
fn psd_factor(m: &DMatrix<f64>) -> DMatrix<f64> {
    let eig = m.clone().symmetric_eigen();
    let sqrt = eig.eigenvalues.map(|l| l.max(0.0).sqrt());
    DMatrix::from_diagonal(&sqrt) * eig.eigenvectors.transpose()
}

impl Program {
    pub fn new(spec: ProgramSpec, settings: ConicSettings) -> Self {
        let tp = spec.tp;
        // Columns.
        let mut n = 0;
        let mut cols = Vec::new();
        for b in &spec.blocks {
            let (nx, nu) = (b.agent.nx(), b.agent.nu());
            cols.push((n, n + tp * nu, nx, nu));
            n += tp * (nu + nx);
        }
        let mut rho_cols = Vec::new();
        for g in &spec.terminal {
            rho_cols.push(g.slack.map(|_| {
                n += 1;
                n - 1
            }));
        }
        let mut sigma_cols = Vec::new();
        for b in &spec.blocks {
            sigma_cols.push(b.agent.barriers.iter().any(|u| u.neighbour.is_some()).then(|| {
                n += 1;
                n - 1
            }));
        }
        let x_col = |b: usize, k: usize, i: usize| cols[b].1 + (k - 1) * cols[b].2 + i;
        let u_col = |b: usize, k: usize, i: usize| cols[b].0 + k * cols[b].3 + i;
        // First column of x_o(Tp) for a variable other end.
        let other_terminal = |o: Other| match o {
            Other::Block(j) => Some(x_col(j, tp, 0)),
            Other::Target(_) => None,
        };

        // Cost P (upper triangle), accumulated: coupled edges add to shared entries.
        let mut p_map: BTreeMap<(usize, usize), f64> = BTreeMap::new();
        // Only the upper triangle is stored: entries below it are skipped here
        // and arrive as their mirror image from the symmetric term.
        let mut add_p = |r: usize, c: usize, v: f64| {
            if r <= c {
                *p_map.entry((r, c)).or_insert(0.0) += v;
            }
        };
        for (bi, b) in spec.blocks.iter().enumerate() {
            for k in 0..tp {
                for i in 0..b.agent.nu() {
                    for j in 0..b.agent.nu() {
                        add_p(u_col(bi, k, i), u_col(bi, k, j), 2.0 * b.agent.r[(i, j)]);
                    }
                }
            }
        }
        for e in &spec.cost_edges {
            let q = &spec.blocks[e.block].agent.q;
            let nx = q.nrows();
            for k in 1..=tp {
                for i in 0..nx {
                    for j in 0..nx {
                        add_p(x_col(e.block, k, i), x_col(e.block, k, j), 2.0 * q[(i, j)]);
                        if let Other::Block(o) = e.other {
                            add_p(x_col(o, k, i), x_col(o, k, j), 2.0 * q[(i, j)]);
                            add_p(x_col(e.block, k, i), x_col(o, k, j), -2.0 * q[(i, j)]);
                            add_p(x_col(o, k, i), x_col(e.block, k, j), -2.0 * q[(i, j)]);
                        }
                    }
                }
            }
        }
        for (g, rho) in spec.terminal.iter().zip(&rho_cols) {
            if let (Some(w), Some(c)) = (g.slack, rho) {
                add_p(*c, *c, 2.0 * w);
            }
        }
        let mut pb = PatternBuilder::default();
        let p_entries: Vec<(Slot, f64)> = p_map.iter().map(|(&(r, c), &v)| (pb.add(r, c), v)).collect();
        let mut p = pb.build(n, n);
        for (s, v) in p_entries {
            p.set(s, v);
        }

        let mut ab = PatternBuilder::default();
        let mut constant: Vec<(Slot, f64)> = Vec::new();
        let mut b = Vec::new();
        let mut cones = Vec::new();
        let mut blocks: Vec<BlockIndex> = Vec::new();
        let mut sigma_slots = Vec::new();

        // Zero cone: dynamics x(k+1) - A_k x(k) - B_k u(k) = c_k of every block.
        let mut row = 0;
        for (bi, blk) in spec.blocks.iter().enumerate() {
            let (nx, nu) = (blk.agent.nx(), blk.agent.nu());
            let row_dyn = row;
            let (mut dyn_a, mut dyn_b) = (Vec::new(), Vec::new());
            let (pattern_a, pattern_b) = blk.agent.model.jacobian_pattern();
            for k in 0..tp {
                let r = row_dyn + k * nx;
                for i in 0..nx {
                    constant.push((ab.add(r + i, x_col(bi, k + 1, i)), 1.0));
                }
                // Column-major like the generated Jacobians: entry (i, j) at j * nx + i;
                // only entries the generated code says can be nonzero.
                let sa = if k > 0 {
                    (0..nx * nx)
                        .filter(|&e| pattern_a[e])
                        .map(|e| (e, ab.add(r + e % nx, x_col(bi, k, e / nx))))
                        .collect()
                } else {
                    Vec::new()
                };
                let sb = (0..nx * nu)
                    .filter(|&e| pattern_b[e])
                    .map(|e| (e, ab.add(r + e % nx, u_col(bi, k, e / nx))))
                    .collect();
                dyn_a.push(sa);
                dyn_b.push(sb);
            }
            row += tp * nx;
            blocks.push(BlockIndex {
                u: cols[bi].0,
                x: cols[bi].1,
                nx,
                nu,
                row_dyn,
                row_x: 0,
                row_u: 0,
                row_safety: 0,
                row_guard: 0,
                row_compat: 0,
                chol_q: blk
                    .agent
                    .q
                    .clone()
                    .cholesky()
                    .map_or_else(|| DMatrix::identity(nx, nx), |c| c.l().transpose()),
                dyn_a,
                dyn_b,
                safety_x: Vec::new(),
                safety_u: Vec::new(),
                compat: Vec::new(),
                guards: Vec::new(),
            });
        }
        b.resize(row, 0.0);
        cones.push(SupportedConeT::ZeroConeT(row));

        // Nonnegative cone.
        let row_nonneg = row;
        for (bi, blk) in spec.blocks.iter().enumerate() {
            let a = &blk.agent;
            let (nx, nu) = (a.nx(), a.nu());
            // Input bounds, tightened to the trust region around the iterate at each solve.
            blocks[bi].row_u = row;
            for k in 0..tp {
                for i in 0..nu {
                    constant.push((ab.add(row, u_col(bi, k, i)), 1.0));
                    constant.push((ab.add(row + 1, u_col(bi, k, i)), -1.0));
                    b.extend([a.u_max[i], -a.u_min[i]]);
                    row += 2;
                }
            }
            blocks[bi].row_x = row;
            // An infinite side bounds nothing: it gets no row.
            for k in 1..=tp {
                for i in 0..nx {
                    for (sign, bound) in [(1.0, a.x_max[i]), (-1.0, -a.x_min[i])] {
                        if bound.is_finite() {
                            constant.push((ab.add(row, x_col(bi, k, i)), sign));
                            b.push(bound);
                            row += 1;
                        }
                    }
                }
            }
            blocks[bi].row_safety = row;
            for k in 0..tp {
                for bu in &a.barriers {
                    // DHCBF stage k: x(k) (a variable for k > 0) and u(k); distance: x(k + 1).
                    let (psi_pattern, h_pattern) = bu.barrier.gradient_pattern();
                    let entries =
                        |pattern: &[bool], n: usize| -> Vec<usize> { (0..n).filter(|&i| pattern[i]).collect() };
                    let moving = blk.safety == SafetyForm::Dhcbf && crate::moving_chain::applies(bu, k, tp);
                    let (stages, pattern) = match blk.safety {
                        _ if moving => (k..=k + bu.barrier.relative_degree(), h_pattern),
                        SafetyForm::Dhcbf => (k..=k, psi_pattern),
                        SafetyForm::Distance => (k + 1..=k + 1, h_pattern),
                    };
                    let mut sx = Vec::new();
                    // x(0) is data, not a variable.
                    for stage in stages.filter(|&s| s > 0) {
                        for i in entries(pattern, nx) {
                            sx.push((stage, i, ab.add(row, x_col(bi, stage, i))));
                        }
                    }
                    let su = match blk.safety {
                        _ if moving => Vec::new(),
                        SafetyForm::Dhcbf => entries(&psi_pattern[nx..], nu)
                            .into_iter()
                            .map(|i| (i, ab.add(row, u_col(bi, k, i))))
                            .collect(),
                        SafetyForm::Distance => Vec::new(),
                    };
                    blocks[bi].safety_x.push(sx);
                    blocks[bi].safety_u.push(su);
                    if let (Some(_), Some(c)) = (bu.neighbour, sigma_cols[bi]) {
                        sigma_slots.push(ab.add(row, c));
                    }
                    b.push(0.0);
                    row += 1;
                }
            }
            blocks[bi].row_guard = row;
            // The loader rejects avoidance with Tp below the relative degree.
            for (order, j) in crate::guard::guarded(a, tp) {
                let bu = &a.barriers[j];
                let stage = crate::guard::stage(bu);
                let h_pattern = bu.barrier.gradient_pattern().1;
                let x = (0..nx)
                    .filter(|&i| h_pattern[i])
                    .map(|i| (i, ab.add(row, x_col(bi, stage, i))))
                    .collect();
                blocks[bi].guards.push(GuardIndex {
                    order,
                    barrier: j,
                    stage,
                    x,
                });
                b.push(0.0);
                row += 1;
            }
        }
        for c in rho_cols.iter().chain(&sigma_cols).flatten() {
            constant.push((ab.add(row, *c), -1.0));
            b.push(0.0);
            row += 1;
        }
        if row > row_nonneg {
            cones.push(SupportedConeT::NonnegativeConeT(row - row_nonneg));
        }

        // Compatibility cones: [eta; L x(k) - L x^a(k)], k = 1..Tp-1.
        for (bi, blk) in spec.blocks.iter().enumerate() {
            blocks[bi].row_compat = row;
            if !blk.compatibility {
                continue;
            }
            let nx = blk.agent.nx();
            for k in 1..tp {
                b.push(RELAXED);
                for i in 0..nx {
                    for j in i..nx {
                        let slot = ab.add(row + 1 + i, x_col(bi, k, j));
                        let value = -blocks[bi].chol_q[(i, j)];
                        blocks[bi].compat.push((slot, value));
                    }
                    b.push(0.0);
                }
                row += nx + 1;
                cones.push(SupportedConeT::SecondOrderConeT(nx + 1));
            }
        }

        // Terminal groups: [(1 + t)/2; (1 - t)/2; F (w - wbar)] with
        // t = beta + rho - v(wbar) - grad v(wbar)'(w - wbar) (`assemble_terminal`).
        let mut groups = Vec::new();
        for (g, rho) in spec.terminal.iter().zip(&rho_cols) {
            let a = &spec.blocks[g.block].agent;
            let nx = a.nx();
            let mut starts = vec![x_col(g.block, tp, 0)];
            let mut start_blocks = vec![g.block];
            for (o, _) in &g.edges {
                if let (Some(c), Other::Block(j)) = (other_terminal(*o), o) {
                    if !starts.contains(&c) {
                        starts.push(c);
                        start_blocks.push(*j);
                    }
                }
            }
            let rollout_entries = start_blocks
                .iter()
                .flat_map(|&j| (0..nx).map(move |i| (j, tp * nx + i)))
                .collect();
            let columns: Vec<usize> = starts.iter().flat_map(|s| *s..*s + nx).collect();
            let (mut grad, mut hess) = (vec![0.0; nx], vec![0.0; nx * nx]);
            let c = a
                .lyapunov
                .derivatives(&vec![0.0; nx], &a.lyapunov_params, &mut grad, &mut hess);
            let h = DMatrix::from_column_slice(nx, nx, &hess);
            // P_w = sum_e S_e' H S_e with S_e w = x_b - x_o (x_o = 0 for targets).
            let mut pw = DMatrix::zeros(columns.len(), columns.len());
            for (o, _) in &g.edges {
                let mut s = DMatrix::zeros(nx, columns.len());
                s.view_mut((0, 0), (nx, nx)).copy_from(&DMatrix::identity(nx, nx));
                if let Some(c) = other_terminal(*o) {
                    let at = starts.iter().position(|x| *x == c).unwrap_or(0) * nx;
                    s.view_mut((0, at), (nx, nx)).copy_from(&(-DMatrix::identity(nx, nx)));
                }
                pw += s.transpose() * &h * &s;
            }
            let f = psd_factor(&(&pw * 0.5));
            let linear = [
                columns.iter().map(|&c| ab.add(row, c)).collect(),
                columns.iter().map(|&c| ab.add(row + 1, c)).collect(),
            ];
            if let Some(rc) = rho {
                constant.push((ab.add(row, *rc), -0.5));
                constant.push((ab.add(row + 1, *rc), 0.5));
            }
            for i in 0..columns.len() {
                for (j, &c) in columns.iter().enumerate() {
                    constant.push((ab.add(row + 2 + i, c), -f[(i, j)]));
                }
            }
            b.extend(std::iter::repeat_n(0.0, columns.len() + 2));
            cones.push(SupportedConeT::SecondOrderConeT(columns.len() + 2));
            groups.push(GroupIndex {
                row,
                columns,
                rollout_entries,
                linear,
                lyap: (c, DVector::from_vec(grad), h),
                hessian: pw,
                factor: f,
            });
            row += groups.last().map_or(0, |g: &GroupIndex| g.columns.len() + 2);
        }

        let mut a = ab.build(row, n);
        for (s, v) in constant {
            a.set(s, v);
        }
        Program {
            spec,
            blocks,
            groups,
            sigma: sigma_cols.into_iter().flatten().collect(),
            sigma_slots,
            avoidance_soft: false,
            n,
            p: p.matrix,
            q: vec![0.0; n],
            a,
            b,
            cones,
            settings,
            solver: None,
            origin: vec![0.0; n],
            work: Work::default(),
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
        self.n
    }

    /// Number of constraint rows.
    pub fn rows(&self) -> usize {
        self.b.len()
    }

    /// Columns of u(0..Tp-1) of block `b` in the solution vector.
    pub fn input_columns(&self, b: usize) -> std::ops::Range<usize> {
        let blk = &self.blocks[b];
        blk.u..blk.u + self.spec.tp * blk.nu
    }

    /// Writes the program linearised at (ubar, xbar) of every block, with the
    /// trust region |u - ubar| <= radius[b].
    pub fn assemble(&mut self, ubar: &[Vec<f64>], xbar: &[Vec<f64>], input: &StepInput, radius: &[f64]) {
        let tp = self.spec.tp;
        self.origin.iter_mut().for_each(|v| *v = 0.0);
        for bi in 0..self.blocks.len() {
            self.assemble_block(bi, &ubar[bi], &xbar[bi], input, radius[bi]);
            let idx = &self.blocks[bi];
            self.origin[idx.u..idx.u + tp * idx.nu].copy_from_slice(&ubar[bi]);
            self.origin[idx.x..idx.x + tp * idx.nx].copy_from_slice(&xbar[bi][idx.nx..]);
        }
        // Cost linear terms: -2 R u_ref, and the offsets and targets of cost edges.
        self.q.iter_mut().for_each(|v| *v = 0.0);
        // In a hard program the slack stands alone, costed 1: a cost of 1e4
        // there costs Clarabel ~1.4x the time per solve (its dual grows to
        // the cost), and none (sigma = 0 with a zero dual, not strictly
        // complementary) ends in numerical errors.
        let weight = if self.avoidance_soft { AVOIDANCE_WEIGHT } else { 1.0 };
        for &c in &self.sigma {
            self.q[c] = weight;
        }
        for (bi, blk) in self.spec.blocks.iter().enumerate() {
            let (u0, nu) = (self.blocks[bi].u, self.blocks[bi].nu);
            let r = &blk.agent.r;
            for k in 0..tp {
                for i in 0..nu {
                    let v: f64 = (0..nu).map(|j| r[(i, j)] * input.u_ref[bi][k * nu + j]).sum();
                    self.q[u0 + k * nu + i] -= 2.0 * v;
                }
            }
        }
        for e in &self.spec.cost_edges {
            let q = &self.spec.blocks[e.block].agent.q;
            let (xb, nx) = (self.blocks[e.block].x, self.blocks[e.block].nx);
            for k in 1..=tp {
                // c = offset (+ target for a given trajectory): the term is ||x_b - x_o - c||_Q^2.
                let c = |j: usize| match e.other {
                    Other::Target(t) => e.offset[j] + input.targets[t][k * nx + j],
                    Other::Block(_) => e.offset[j],
                };
                for i in 0..nx {
                    let qc: f64 = (0..nx).map(|j| q[(i, j)] * c(j)).sum();
                    self.q[xb + (k - 1) * nx + i] -= 2.0 * qc;
                    if let Other::Block(o) = e.other {
                        self.q[self.blocks[o].x + (k - 1) * nx + i] += 2.0 * qc;
                    }
                }
            }
        }
        for gi in 0..self.groups.len() {
            self.assemble_terminal(gi, input, xbar);
        }
    }

    fn assemble_block(&mut self, bi: usize, ubar: &[f64], xbar: &[f64], input: &StepInput, radius: f64) {
        let tp = self.spec.tp;
        let blk = &self.spec.blocks[bi];
        let a = &blk.agent;
        let idx = &self.blocks[bi];
        let (nx, nu) = (idx.nx, idx.nu);
        let Work {
            fx,
            am,
            bm,
            gx,
            gu,
            params: scratch,
            chain,
            ..
        } = &mut self.work;
        fx.resize(nx, 0.0);
        am.resize(nx * nx, 0.0);
        bm.resize(nx * nu, 0.0);
        gx.resize(nx, 0.0);
        gu.resize(nu, 0.0);
        let position = a.position_indices();
        for k in 0..tp {
            let (xk, uk) = (&xbar[k * nx..(k + 1) * nx], &ubar[k * nu..(k + 1) * nu]);
            a.model.linearize(xk, uk, &a.params, fx, am, bm);
            let r = idx.row_dyn + k * nx;
            for i in 0..nx {
                let mut c = fx[i];
                if k > 0 {
                    c -= (0..nx).map(|j| am[j * nx + i] * xk[j]).sum::<f64>();
                }
                c -= (0..nu).map(|j| bm[j * nx + i] * uk[j]).sum::<f64>();
                self.b[r + i] = c;
            }
            for &(e, s) in &idx.dyn_a[k] {
                self.a.set(s, -am[e]);
            }
            for &(e, s) in &idx.dyn_b[k] {
                self.a.set(s, -bm[e]);
            }
            for (j, bu) in a.barriers.iter().enumerate() {
                let row = k * a.barriers.len() + j;
                if let (Some(n), true) = (
                    bu.neighbour,
                    blk.safety == SafetyForm::Dhcbf && crate::moving_chain::applies(bu, k, tp),
                ) {
                    // sum_l c_l (h_l + g_l (x(k+l) - xbar(k+l))) >= 0; x(0) is data.
                    let mut known = 0.0;
                    let slots = &idx.safety_x[row];
                    let matrix = &mut self.a;
                    let other = &input.targets[n.slot];
                    let value = crate::moving_chain::value(bu, &position, xbar, other, k, nx, chain, |l, c, g| {
                        let stage = k + l;
                        if stage > 0 {
                            let at = &xbar[stage * nx..(stage + 1) * nx];
                            known += c * g.iter().zip(at).map(|(g, x)| g * x).sum::<f64>();
                        }
                        for &(_, e, slot) in slots.iter().filter(|s| s.0 == stage) {
                            matrix.set(slot, -c * g[e]);
                        }
                    });
                    self.b[idx.row_safety + row] = value - known;
                    continue;
                }
                // Avoidance barriers see the neighbour where it is expected at the constrained stage.
                let stage = if blk.safety == SafetyForm::Dhcbf { k } else { k + 1 };
                let neighbour = bu
                    .neighbour
                    .map(|n| &input.targets[n.slot][stage * nx..(stage + 1) * nx]);
                let params = bu.params_at(&position, neighbour, scratch);
                // value + gx (x - xbar) + gu (u - ubar) >= 0, at the point the row constrains.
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
                    for &(_, e, s) in &idx.safety_x[row] {
                        self.a.set(s, -gx[e]);
                    }
                }
                for &(e, s) in &idx.safety_u[row] {
                    self.a.set(s, -gu[e]);
                }
                self.b[idx.row_safety + row] = c;
            }
        }
        for (g, guard) in idx.guards.iter().enumerate() {
            let bu = &a.barriers[guard.barrier];
            let at = &xbar[guard.stage * nx..(guard.stage + 1) * nx];
            let (other, distance) = crate::guard::target(input.reaches(bi), guard.order, bu, &input.targets, nx);
            let params = crate::guard::params(bu, &position, other, distance + crate::guard::BACKOFF, scratch);
            // h + gx (x - xbar) >= 0 at the guarded stage.
            let value = bu.barrier.h_gradient(at, params, gx);
            self.b[idx.row_guard + g] = value - gx.iter().zip(at).map(|(g, x)| g * x).sum::<f64>();
            for &(e, s) in &guard.x {
                self.a.set(s, -gx[e]);
            }
        }
        for (i, u) in ubar.iter().enumerate() {
            let j = i % nu;
            self.b[idx.row_u + 2 * i] = (u + radius).min(a.u_max[j]);
            self.b[idx.row_u + 2 * i + 1] = (radius - u).min(-a.u_min[j]);
        }
        if blk.compatibility {
            // An infinite bound leaves the cone constant, [1; 0] (L zeroed): a
            // large finite stand-in (RELAXED) instead costs Clarabel 11
            // interior-point iterations where 7 do (measured on a swarm).
            let eta = input.eta[bi];
            let on = eta.is_finite();
            for &(slot, value) in &idx.compat {
                self.a.set(slot, if on { value } else { 0.0 });
            }
            let est = &input.estimates[bi];
            for k in 1..tp {
                let row = idx.row_compat + (k - 1) * (nx + 1);
                self.b[row] = if on { eta } else { 1.0 };
                for i in 0..nx {
                    self.b[row + 1 + i] = if on {
                        -(i..nx).map(|j| idx.chol_q[(i, j)] * est[k * nx + j]).sum::<f64>()
                    } else {
                        0.0
                    };
                }
            }
        }
    }

    /// sum_e v(S_e w - c_e) = 1/2 w'P_w w + q_w'w + c0 with c_e the offset (plus target).
    /// The terminal group's cone, centred at the linearisation point wbar of
    /// its columns: ||F (w - wbar)||^2 <= beta - v(wbar) - grad v(wbar)'(w - wbar),
    /// exact for quadratic v. Centred, the cone's entries stay of the order
    /// of the formation error; written in w itself they are of the order of
    /// |position|^2 and nearly cancel, which cost Clarabel interior-point
    /// iterations growing with the distance from the origin (measured on a
    /// 1000-agent swarm before centring: 7 per solve at |p| < 15 m, 11 at
    /// |p| ~ 45 m).
    fn assemble_terminal(&mut self, gi: usize, input: &StepInput, xbar: &[Vec<f64>]) {
        let tp = self.spec.tp;
        let g = &self.spec.terminal[gi];
        let gidx = &self.groups[gi];
        let nx = self.blocks[g.block].nx;
        let (c, grad, h) = &gidx.lyap;
        let Work {
            fx: q_w, gx: ce, wbar, ..
        } = &mut self.work;
        q_w.clear();
        q_w.resize(gidx.columns.len(), 0.0);
        ce.resize(nx, 0.0);
        wbar.clear();
        wbar.extend(gidx.rollout_entries.iter().map(|&(j, k)| xbar[j][k]));
        let mut c0 = 0.0;
        for (o, offset) in &g.edges {
            ce.copy_from_slice(offset);
            let mut at = None;
            match o {
                Other::Target(t) => {
                    for (c, x) in ce.iter_mut().zip(&input.targets[*t][tp * nx..(tp + 1) * nx]) {
                        *c += x;
                    }
                }
                Other::Block(j) => {
                    let col = self.blocks[*j].x + (tp - 1) * nx;
                    at = gidx.columns.iter().position(|x| *x == col);
                }
            }
            // S_e'(g - H c_e): +block part, -other part.
            let mut quadratic = 0.0;
            for i in 0..nx {
                let hc: f64 = (0..nx).map(|j| h[(i, j)] * ce[j]).sum();
                let lin = grad[i] - hc;
                q_w[i] += lin;
                if let Some(p) = at {
                    q_w[p + i] -= lin;
                }
                quadratic += ce[i] * hc;
            }
            c0 += c - grad.iter().zip(ce.iter()).map(|(g, c)| g * c).sum::<f64>() + 0.5 * quadratic;
        }
        // v(w) = c0 + q_w'w + 1/2 w'P_w w: its value and gradient at wbar.
        let (pw, f) = (&gidx.hessian, &gidx.factor);
        let mut value = c0;
        let mut slope = 0.0;
        for i in 0..wbar.len() {
            let pw_w: f64 = (0..wbar.len()).map(|j| pw[(i, j)] * wbar[j]).sum();
            value += (q_w[i] + 0.5 * pw_w) * wbar[i];
            q_w[i] += pw_w;
            slope += q_w[i] * wbar[i];
        }
        for (i, s) in gidx.linear[0].iter().enumerate() {
            self.a.set(*s, 0.5 * q_w[i]);
        }
        for (i, s) in gidx.linear[1].iter().enumerate() {
            self.a.set(*s, -0.5 * q_w[i]);
        }
        let beta = input.beta[gi];
        self.b[gidx.row] = 0.5 * (1.0 + beta - value + slope);
        self.b[gidx.row + 1] = 0.5 * (1.0 - beta + value - slope);
        for i in 0..wbar.len() {
            self.b[gidx.row + 2 + i] = -(0..wbar.len()).map(|j| f[(i, j)] * wbar[j]).sum::<f64>();
        }
    }

    /// Switches a group of rows off; returns the right-hand side to restore.
    pub fn relax(&mut self, group: Group) -> Vec<f64> {
        let saved = self.b.clone();
        let tp = self.spec.tp;
        for (bi, blk) in self.spec.blocks.iter().enumerate() {
            let idx = &self.blocks[bi];
            match group {
                Group::Compatibility if blk.compatibility => {
                    for k in 1..tp {
                        self.b[idx.row_compat + (k - 1) * (idx.nx + 1)] = RELAXED;
                    }
                }
                Group::Safety(_) => {
                    for r in idx.row_safety..idx.row_guard {
                        self.b[r] += RELAXED;
                    }
                }
                Group::Guard => {
                    for r in 0..idx.guards.len() {
                        self.b[idx.row_guard + r] += RELAXED;
                    }
                }
                Group::StateBounds => {
                    for r in idx.row_x..idx.row_safety {
                        self.b[r] += RELAXED;
                    }
                }
                _ => {}
            }
        }
        if group == Group::Terminal {
            for g in &self.groups {
                // t = beta + RELAXED: the rotated cone then holds for any reasonable w.
                self.b[g.row] += 0.5 * RELAXED;
                self.b[g.row + 1] -= 0.5 * RELAXED;
            }
        }
        saved
    }

    /// Restores the right-hand side saved by [`Program::relax`].
    pub fn restore(&mut self, saved: Vec<f64>) {
        self.b = saved;
    }

    /// Solves the current program into `z`.
    pub fn solve(&mut self, z: &mut [f64]) -> ConicStatus {
        // A solver set up (and equilibrated) for earlier data can lose accuracy
        // on very different values: then set up afresh for these values, and
        // as a last resort with the other equilibration choice. Measured:
        // paper-3v Tp = 2 needs the fresh setup at step 2; centralised MPC
        // without barriers needs equilibration at step 22.
        let preferred = self.settings.equilibrate;
        let reused = self.solver.is_some();
        let mut status = self.solve_once(z, preferred);
        if reused && matches!(status, ConicStatus::Failed(_)) {
            self.solver = None;
            status = self.solve_once(z, preferred);
        }
        if matches!(status, ConicStatus::Failed(_)) {
            self.solver = None;
            status = self.solve_once(z, !preferred);
            self.solver = None;
        }
        status
    }

    fn solve_once(&mut self, z: &mut [f64], equilibrate: bool) -> ConicStatus {
        let Work { step_q, step_b, .. } = &mut self.work;
        step_q.clone_from(&self.q);
        step_b.clone_from(&self.b);
        crate::sparse::add_symmetric_product(&self.p, &self.origin, step_q);
        crate::sparse::add_product(&self.a.matrix, &self.origin, -1.0, step_b);
        let (step_q, step_b) = (&self.work.step_q, &self.work.step_b);
        let solver = match &mut self.solver {
            Some(solver) => {
                let updated = solver
                    .update_q(step_q)
                    .and_then(|_| solver.update_A(&self.a.matrix.nzval))
                    .and_then(|_| solver.update_b(step_b));
                if updated.is_err() {
                    return ConicStatus::Failed(ConicFailure::UpdateRejected);
                }
                solver
            }
            None => {
                let settings = DefaultSettings {
                    verbose: false,
                    presolve_enable: false,
                    input_sparse_dropzeros: false,
                    equilibrate_enable: equilibrate,
                    max_iter: self.settings.max_iter,
                    tol_gap_abs: self.settings.tol_gap_abs,
                    tol_gap_rel: self.settings.tol_gap_rel,
                    tol_feas: self.settings.tol_feas,
                    iterative_refinement_enable: self.settings.iterative_refinement,
                    ..DefaultSettings::default()
                };
                match DefaultSolver::new(&self.p, step_q, &self.a.matrix, step_b, &self.cones, settings) {
                    Ok(s) => self.solver.insert(s),
                    Err(_) => return ConicStatus::Failed(ConicFailure::SetupRejected),
                }
            }
        };
        solver.solve();
        let status = match solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => ConicStatus::Solved,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => ConicStatus::Infeasible,
            SolverStatus::MaxIterations | SolverStatus::MaxTime => ConicStatus::IterationLimit,
            SolverStatus::NumericalError => ConicStatus::Failed(ConicFailure::NumericalError),
            // The iterate is kept when it is finite: the convex iteration checks
            // every constraint on the true rollout anyway, so an imprecise
            // solve is judged by what it does, not by its certificate.
            SolverStatus::InsufficientProgress if solver.solution.x.iter().all(|v| v.is_finite()) => {
                ConicStatus::Solved
            }
            SolverStatus::InsufficientProgress => ConicStatus::Failed(ConicFailure::InsufficientProgress),
            _ => ConicStatus::Failed(ConicFailure::Unexpected),
        };
        if status == ConicStatus::Solved {
            for ((z, step), origin) in z.iter_mut().zip(&solver.solution.x).zip(&self.origin) {
                *z = step + origin;
            }
        }
        status
    }
}
