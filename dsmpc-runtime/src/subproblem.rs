//! One convex iteration of the per-agent DSMPC subproblem (eq. `DSMPC`) as a
//! Clarabel conic program: min 1/2 z'Pz + q'z  s.t.  Az + s = b, s in K.
//!
//! z = [u(0..Tp-1), x(1..Tp), rho]. Row blocks, in cone order:
//! - zero cone: linearised dynamics (eq. `DSMPCdynamics`), Tp nx rows;
//! - nonnegative cone: input bounds, state bounds (eq. `DSMPCux`), the trust
//!   region on u, linearised DHCBF rows psi_m(x(k), u(k)) >= 0 for k = 0..Tp-1
//!   (eq. `DSMPCdhcbf`), and rho >= 0;
//! - second-order cones: compatibility ||L(x(k) - x^a(k))|| <= eta for
//!   k = 1..Tp-1 with L'L = Q (eq. `DSMPCcom`), and the terminal DCLF
//!   sum_j v(x(Tp) - a_j) <= beta + rho (eq. `vrho`) as a rotated cone,
//!   exact because v is a convex quadratic.
//!
//! The sparsity pattern is fixed when the subproblem is created (structural
//! zeros kept, presolve off), so each iteration only overwrites values.

use crate::sparse::{Pattern, PatternBuilder, Slot};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::DMatrix;

/// Column indices of the decision vector.
#[derive(Clone, Copy, Debug)]
pub struct Layout {
    pub tp: usize,
    pub nx: usize,
    pub nu: usize,
    /// Number of barrier constraints per stage.
    pub nb: usize,
}

impl Layout {
    pub fn n(&self) -> usize {
        self.tp * (self.nu + self.nx) + 1
    }
    /// Column of u(k)[i], k in 0..tp.
    pub fn u(&self, k: usize, i: usize) -> usize {
        k * self.nu + i
    }
    /// Column of x(k)[i], k in 1..=tp.
    pub fn x(&self, k: usize, i: usize) -> usize {
        self.tp * self.nu + (k - 1) * self.nx + i
    }
    pub fn rho(&self) -> usize {
        self.tp * (self.nu + self.nx)
    }
}

/// Constraint groups, for diagnosing infeasibility.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Group {
    Compatibility,
    Dhcbf,
    StateBounds,
}

impl Group {
    pub fn name(self) -> &'static str {
        match self {
            Group::Compatibility => "compatibility (eq. DSMPCcom)",
            Group::Dhcbf => "DHCBF (eq. DSMPCdhcbf)",
            Group::StateBounds => "state bounds (eq. DSMPCux)",
        }
    }
}

/// Solver tolerances and limits (Clarabel settings we choose).
#[derive(Clone, Debug, PartialEq)]
pub struct ConicSettings {
    pub max_iter: u32,
    pub tol_gap_abs: f64,
    pub tol_gap_rel: f64,
    pub tol_feas: f64,
    pub iterative_refinement: bool,
}

impl Default for ConicSettings {
    fn default() -> Self {
        ConicSettings {
            max_iter: 100,
            tol_gap_abs: 1e-8,
            tol_gap_rel: 1e-8,
            tol_feas: 1e-8,
            iterative_refinement: true,
        }
    }
}

/// Outcome of one conic solve.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConicStatus {
    Solved,
    Infeasible,
    IterationLimit,
    /// Numerical trouble, with Clarabel's status.
    Failed(&'static str),
}

/// Large enough to switch a row off without making the problem badly scaled.
const RELAXED: f64 = 1e4;

/// The per-agent conic program with its fixed pattern.
pub struct Subproblem {
    pub layout: Layout,
    p: CscMatrix<f64>,
    q: Vec<f64>,
    a: Pattern,
    b: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
    settings: ConicSettings,
    solver: Option<DefaultSolver<f64>>,
    // Slots of the values that change between iterations.
    dyn_a: Vec<Vec<Slot>>,
    dyn_b: Vec<Vec<Slot>>,
    bar_x: Vec<Vec<Slot>>,
    bar_u: Vec<Vec<Slot>>,
    term_x: [Vec<Slot>; 2],
    // First row of each block.
    row_dyn: usize,
    row_x: usize,
    row_trust: usize,
    row_bar: usize,
    row_compat: usize,
    row_term: usize,
}

impl Subproblem {
    /// Builds the pattern and the constant parts: cost P (Q, R, rho^2), bounds,
    /// the compatibility factor L and the terminal factor F (F'F = 1/2 sum_j Hess v).
    pub fn new(
        layout: Layout,
        q_weight: &DMatrix<f64>,
        r_weight: &DMatrix<f64>,
        neighbours: usize,
        bounds: (&[f64], &[f64], &[f64], &[f64]),
        chol_q: &DMatrix<f64>,
        terminal_factor: &DMatrix<f64>,
        settings: ConicSettings,
    ) -> Self {
        let Layout { tp, nx, nu, nb } = layout;
        let (x_min, x_max, u_min, u_max) = bounds;
        let n = layout.n();

        // Cost: 1/2 z'Pz with P = blkdiag(2R, ..., 2 N Q, ..., 2), upper triangle.
        let mut pb = PatternBuilder::default();
        let mut p_values = Vec::new();
        for k in 0..tp {
            for i in 0..nu {
                for j in i..nu {
                    p_values.push((pb.add(layout.u(k, i), layout.u(k, j)), 2.0 * r_weight[(i, j)]));
                }
            }
        }
        for k in 1..=tp {
            for i in 0..nx {
                for j in i..nx {
                    let v = 2.0 * neighbours as f64 * q_weight[(i, j)];
                    p_values.push((pb.add(layout.x(k, i), layout.x(k, j)), v));
                }
            }
        }
        p_values.push((pb.add(layout.rho(), layout.rho()), 2.0));
        let mut p = pb.build(n, n);
        for (s, v) in p_values {
            p.set(s, v);
        }

        let mut ab = PatternBuilder::default();
        let mut constant: Vec<(Slot, f64)> = Vec::new();
        let mut b = Vec::new();
        let mut cones = Vec::new();

        // Dynamics: x(k+1) - A_k x(k) - B_k u(k) = c_k.
        let row_dyn = 0;
        let mut dyn_a = Vec::new();
        let mut dyn_b = Vec::new();
        for k in 0..tp {
            let row = row_dyn + k * nx;
            let mut sa = Vec::new();
            let mut sb = Vec::new();
            for i in 0..nx {
                constant.push((ab.add(row + i, layout.x(k + 1, i)), 1.0));
            }
            // Column-major like the generated Jacobians: entry (i, j) at j * nx + i.
            if k > 0 {
                for j in 0..nx {
                    for i in 0..nx {
                        sa.push(ab.add(row + i, layout.x(k, j)));
                    }
                }
            }
            for j in 0..nu {
                for i in 0..nx {
                    sb.push(ab.add(row + i, layout.u(k, j)));
                }
            }
            dyn_a.push(sa);
            dyn_b.push(sb);
        }
        b.resize(tp * nx, 0.0);
        cones.push(SupportedConeT::ZeroConeT(tp * nx));

        // Nonnegative rows: u bounds, x bounds, trust region, DHCBF, rho >= 0.
        let row_u = tp * nx;
        let mut row = row_u;
        for k in 0..tp {
            for i in 0..nu {
                constant.push((ab.add(row, layout.u(k, i)), 1.0));
                b.push(u_max[i]);
                constant.push((ab.add(row + 1, layout.u(k, i)), -1.0));
                b.push(-u_min[i]);
                row += 2;
            }
        }
        let row_x = row;
        for k in 1..=tp {
            for i in 0..nx {
                constant.push((ab.add(row, layout.x(k, i)), 1.0));
                b.push(x_max[i]);
                constant.push((ab.add(row + 1, layout.x(k, i)), -1.0));
                b.push(-x_min[i]);
                row += 2;
            }
        }
        let row_trust = row;
        for k in 0..tp {
            for i in 0..nu {
                constant.push((ab.add(row, layout.u(k, i)), 1.0));
                constant.push((ab.add(row + 1, layout.u(k, i)), -1.0));
                b.extend([RELAXED, RELAXED]);
                row += 2;
            }
        }
        let row_bar = row;
        let mut bar_x = Vec::new();
        let mut bar_u = Vec::new();
        for k in 0..tp {
            for _ in 0..nb {
                let sx = if k > 0 {
                    (0..nx).map(|i| ab.add(row, layout.x(k, i))).collect()
                } else {
                    Vec::new()
                };
                let su = (0..nu).map(|i| ab.add(row, layout.u(k, i))).collect();
                bar_x.push(sx);
                bar_u.push(su);
                b.push(0.0);
                row += 1;
            }
        }
        constant.push((ab.add(row, layout.rho()), -1.0));
        b.push(0.0);
        row += 1;
        cones.push(SupportedConeT::NonnegativeConeT(row - row_u));

        // Compatibility cones: [eta; L x(k) - L x^a(k)].
        let row_compat = row;
        for k in 1..tp {
            b.push(RELAXED);
            for i in 0..nx {
                for j in i..nx {
                    constant.push((ab.add(row + 1 + i, layout.x(k, j)), -chol_q[(i, j)]));
                }
                b.push(0.0);
            }
            row += nx + 1;
            cones.push(SupportedConeT::SecondOrderConeT(nx + 1));
        }

        // Terminal rotated cone: [(1 + t)/2; (1 - t)/2; F x(Tp)], t = beta + rho - q'x - c0.
        let row_term = row;
        let term_x = [
            (0..nx).map(|i| ab.add(row, layout.x(tp, i))).collect(),
            (0..nx).map(|i| ab.add(row + 1, layout.x(tp, i))).collect(),
        ];
        constant.push((ab.add(row, layout.rho()), -0.5));
        constant.push((ab.add(row + 1, layout.rho()), 0.5));
        for i in 0..nx {
            for j in 0..nx {
                constant.push((ab.add(row + 2 + i, layout.x(tp, j)), -terminal_factor[(i, j)]));
            }
        }
        b.extend(std::iter::repeat(0.0).take(nx + 2));
        row += nx + 2;
        cones.push(SupportedConeT::SecondOrderConeT(nx + 2));

        let mut a = ab.build(row, n);
        for (s, v) in constant {
            a.set(s, v);
        }
        Subproblem {
            layout,
            p: p.matrix,
            q: vec![0.0; n],
            a,
            b,
            cones,
            settings,
            solver: None,
            dyn_a,
            dyn_b,
            bar_x,
            bar_u,
            term_x,
            row_dyn,
            row_x,
            row_trust,
            row_bar,
            row_compat,
            row_term,
        }
    }

    /// Number of constraint rows.
    pub fn rows(&self) -> usize {
        self.b.len()
    }

    /// Linearised dynamics of stage k at (xbar, ubar): x(k+1) = fx + A (x(k) - xbar) + B (u(k) - ubar).
    pub fn set_dynamics(&mut self, k: usize, fx: &[f64], a: &[f64], bm: &[f64], xbar: &[f64], ubar: &[f64]) {
        let Layout { nx, nu, .. } = self.layout;
        let row = self.row_dyn + k * nx;
        for i in 0..nx {
            let mut c = fx[i];
            if k > 0 {
                for j in 0..nx {
                    c -= a[j * nx + i] * xbar[j];
                }
            }
            for j in 0..nu {
                c -= bm[j * nx + i] * ubar[j];
            }
            self.b[row + i] = c;
        }
        if k > 0 {
            for (s, v) in self.dyn_a[k].iter().zip(a) {
                self.a.set(*s, -v);
            }
        }
        for (s, v) in self.dyn_b[k].iter().zip(bm) {
            self.a.set(*s, -v);
        }
    }

    /// Linearised DHCBF row of barrier `j` at stage k: psi + gx (x - xbar) + gu (u - ubar) >= 0.
    pub fn set_barrier(&mut self, k: usize, j: usize, psi: f64, gx: &[f64], gu: &[f64], xbar: &[f64], ubar: &[f64]) {
        let idx = k * self.layout.nb + j;
        let mut c = psi;
        for (g, u) in gu.iter().zip(ubar) {
            c -= g * u;
        }
        // x(0) is data, not a variable: no state terms at stage 0.
        if k > 0 {
            for (g, x) in gx.iter().zip(xbar) {
                c -= g * x;
            }
            for (s, g) in self.bar_x[idx].iter().zip(gx) {
                self.a.set(*s, -g);
            }
        }
        for (s, g) in self.bar_u[idx].iter().zip(gu) {
            self.a.set(*s, -g);
        }
        self.b[self.row_bar + idx] = c;
    }

    /// Trust region |u - ubar| <= radius on every input.
    pub fn set_trust_region(&mut self, ubar: &[f64], radius: f64) {
        for (i, u) in ubar.iter().enumerate() {
            self.b[self.row_trust + 2 * i] = u + radius;
            self.b[self.row_trust + 2 * i + 1] = radius - u;
        }
    }

    /// Stage cost target of x(k), k in 1..=tp: sum_j ||x(k) - a_j||_Q^2 with `sum_targets` = sum_j a_j.
    pub fn set_cost_targets(&mut self, k: usize, q_weight: &DMatrix<f64>, sum_targets: &[f64]) {
        let nx = self.layout.nx;
        for i in 0..nx {
            let mut v = 0.0;
            for j in 0..nx {
                v += q_weight[(i, j)] * sum_targets[j];
            }
            self.q[self.layout.x(k, i)] = -2.0 * v;
        }
    }

    /// Compatibility cone of stage k in 1..tp: ||L (x(k) - xa)|| <= eta.
    pub fn set_compatibility(&mut self, k: usize, chol_q: &DMatrix<f64>, xa: &[f64], eta: f64) {
        let nx = self.layout.nx;
        let row = self.row_compat + (k - 1) * (nx + 1);
        self.b[row] = eta;
        for i in 0..nx {
            let mut v = 0.0;
            for j in i..nx {
                v += chol_q[(i, j)] * xa[j];
            }
            self.b[row + 1 + i] = -v;
        }
    }

    /// Terminal DCLF: 1/2 x'Px + q'x + c0 <= beta + rho, with P fixed at construction.
    pub fn set_terminal(&mut self, q_lin: &[f64], c0: f64, beta: f64) {
        let row = self.row_term;
        for i in 0..self.layout.nx {
            self.a.set(self.term_x[0][i], 0.5 * q_lin[i]);
            self.a.set(self.term_x[1][i], -0.5 * q_lin[i]);
        }
        self.b[row] = 0.5 * (1.0 + beta - c0);
        self.b[row + 1] = 0.5 * (1.0 - beta + c0);
    }

    /// Switches a group of rows off (or back on with `relaxed = false`).
    pub fn relax(&mut self, group: Group, relaxed: bool, eta: f64) -> Vec<f64> {
        let saved = self.b.clone();
        let Layout { tp, nx, nb, .. } = self.layout;
        if relaxed {
            match group {
                Group::Compatibility => {
                    for k in 1..tp {
                        self.b[self.row_compat + (k - 1) * (nx + 1)] = eta.max(RELAXED);
                    }
                }
                Group::Dhcbf => {
                    for r in 0..tp * nb {
                        self.b[self.row_bar + r] += RELAXED;
                    }
                }
                Group::StateBounds => {
                    for r in self.row_x..self.row_trust {
                        self.b[r] += RELAXED;
                    }
                }
            }
        }
        saved
    }

    /// Restores the right-hand side saved by [`Subproblem::relax`].
    pub fn restore(&mut self, saved: Vec<f64>) {
        self.b = saved;
    }

    /// Solves the current program; the solution is in `z`.
    pub fn solve(&mut self, z: &mut [f64]) -> ConicStatus {
        let reused = self.solver.is_some();
        let status = self.solve_once(z);
        if reused && matches!(status, ConicStatus::Failed(_)) {
            // A solver built for earlier data can lose accuracy on very different
            // values; one fresh setup is cheap next to a failed step.
            self.solver = None;
            return self.solve_once(z);
        }
        status
    }

    fn solve_once(&mut self, z: &mut [f64]) -> ConicStatus {
        let solver = match &mut self.solver {
            Some(solver) => {
                let updated = solver
                    .update_q(&self.q)
                    .and_then(|_| solver.update_A(&self.a.matrix.nzval))
                    .and_then(|_| solver.update_b(&self.b));
                if updated.is_err() {
                    return ConicStatus::Failed("data update rejected");
                }
                solver
            }
            None => {
                let settings = DefaultSettings {
                    verbose: false,
                    presolve_enable: false,
                    input_sparse_dropzeros: false,
                    max_iter: self.settings.max_iter,
                    tol_gap_abs: self.settings.tol_gap_abs,
                    tol_gap_rel: self.settings.tol_gap_rel,
                    tol_feas: self.settings.tol_feas,
                    iterative_refinement_enable: self.settings.iterative_refinement,
                    // Scaling computed from the first instance would be reused for
                    // every later one, whose values differ (zero rows become
                    // nonzero): measured on paper-3v Tp = 2, that fails where
                    // an unscaled solve succeeds.
                    equilibrate_enable: false,
                    ..DefaultSettings::default()
                };
                match DefaultSolver::new(&self.p, &self.q, &self.a.matrix, &self.b, &self.cones, settings) {
                    Ok(s) => self.solver.insert(s),
                    Err(_) => return ConicStatus::Failed("setup rejected the data"),
                }
            }
        };
        solver.solve();
        let status = match solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => ConicStatus::Solved,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => ConicStatus::Infeasible,
            SolverStatus::MaxIterations | SolverStatus::MaxTime => ConicStatus::IterationLimit,
            SolverStatus::NumericalError => ConicStatus::Failed("numerical error"),
            SolverStatus::InsufficientProgress => ConicStatus::Failed("insufficient progress"),
            _ => ConicStatus::Failed("unexpected status"),
        };
        if status == ConicStatus::Solved {
            z.copy_from_slice(&solver.solution.x);
        }
        status
    }
}
