//! Terminal DCLF cones (`docs/method.md#terminal-dclf`): for each terminal group,
//! sum_e v(x_b(Tp) - x_e(Tp) - d_e) <= beta (+ rho) as a rotated
//! second-order cone, exact because v is a convex quadratic, centred at the
//! linearisation point so that its data stay of the order of the formation
//! error wherever the formation is.

use super::cost::other_state;
use super::layout::{Columns, Rows, Sink};
use super::spec::{Other, ProgramSpec, StepInput, TerminalGroup};
use super::work::Work;
use super::work::RELAXED;
use crate::sparse::Slot;
use nalgebra::{DMatrix, DVector};

/// The cone of one terminal group: [(1 + t)/2; (1 - t)/2; F (w - wbar)] with
/// t = beta + rho - v(wbar) - grad v(wbar)'(w - wbar).
pub struct Terminal {
    row: usize,
    /// Columns of w = [x_b(Tp); x_o(Tp) of variable others].
    columns: Vec<usize>,
    /// Where each column's value sits in the rollouts: (block, index into x(0..=Tp)).
    rollout_entries: Vec<(usize, usize)>,
    /// Entries of the linear terms in the first two rows.
    linear: [Vec<Slot>; 2],
    /// v(y) = c + g'y + 1/2 y'Hy of the block's Lyapunov function.
    lyap: (f64, DVector<f64>, DMatrix<f64>),
    /// The group's sum of v as a quadratic in w: Hessian P_w, and F with F'F = P_w / 2.
    hessian: DMatrix<f64>,
    factor: DMatrix<f64>,
}

/// F with F'F = M for a symmetric positive semidefinite M.
fn psd_factor(m: &DMatrix<f64>) -> DMatrix<f64> {
    let eig = m.clone().symmetric_eigen();
    let sqrt = eig.eigenvalues.map(|l| l.max(0.0).sqrt());
    DMatrix::from_diagonal(&sqrt) * eig.eigenvectors.transpose()
}

impl Terminal {
    /// Declares the cone of group `g`, whose slack (if soft) is column `rho`.
    pub fn layout(
        rows: &mut Rows,
        cols: &Columns,
        spec: &ProgramSpec,
        g: &TerminalGroup,
        rho: Option<usize>,
    ) -> Terminal {
        let tp = spec.tp;
        let a = &spec.blocks[g.block].agent;
        let nx = a.nx();
        let mut starts = vec![cols.x(g.block, tp, 0)];
        let mut start_blocks = vec![g.block];
        for (o, _) in &g.edges {
            if let (Some(c), Other::Block(j)) = (cols.other_terminal(*o), o) {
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
            if let Some(c) = cols.other_terminal(*o) {
                let at = starts.iter().position(|x| *x == c).unwrap_or(0) * nx;
                s.view_mut((0, at), (nx, nx)).copy_from(&(-DMatrix::identity(nx, nx)));
            }
            pw += s.transpose() * &h * &s;
        }
        let f = psd_factor(&(&pw * 0.5));
        let row = rows.next();
        let linear = [
            columns.iter().map(|&c| rows.entry(row, c)).collect(),
            columns.iter().map(|&c| rows.entry(row + 1, c)).collect(),
        ];
        if let Some(rc) = rho {
            rows.constant(row, rc, -0.5);
            rows.constant(row + 1, rc, 0.5);
        }
        for i in 0..columns.len() {
            for (j, &c) in columns.iter().enumerate() {
                rows.constant(row + 2 + i, c, -f[(i, j)]);
            }
        }
        for _ in 0..columns.len() + 2 {
            rows.push(0.0);
        }
        rows.close_second_order();
        Terminal {
            row,
            columns,
            rollout_entries,
            linear,
            lyap: (c, DVector::from_vec(grad), h),
            hessian: pw,
            factor: f,
        }
    }

    /// Writes the cone for bound `beta`, centred at the terminal states of
    /// the rollouts `xbar`. sum_e v(S_e w - c_e) = 1/2 w'P_w w + q_w'w + c0
    /// with c_e the offset (plus target); the cone is
    /// ||F (w - wbar)||^2 <= beta - v(wbar) - grad v(wbar)'(w - wbar), exact
    /// for quadratic v. Written in w itself its entries are of the order of
    /// |position|^2 and nearly cancel, which costs Clarabel interior-point
    /// iterations growing with the distance from the origin
    /// (`docs/method.md#step-formulation`, `docs/performance.md#formulation`).
    #[allow(clippy::too_many_arguments)]
    pub fn assemble(
        &self,
        out: &mut Sink,
        g: &TerminalGroup,
        tp: usize,
        nx: usize,
        cols: &Columns,
        beta: f64,
        input: &StepInput,
        xbar: &[Vec<f64>],
        work: &mut Work,
    ) {
        let (c, grad, h) = &self.lyap;
        let Work {
            fx: q_w, gx: ce, wbar, ..
        } = work;
        q_w.clear();
        q_w.resize(self.columns.len(), 0.0);
        ce.resize(nx, 0.0);
        wbar.clear();
        wbar.extend(self.rollout_entries.iter().map(|&(j, k)| xbar[j][k]));
        let mut c0 = 0.0;
        for (o, offset) in &g.edges {
            ce.copy_from_slice(offset);
            let mut at = None;
            match o {
                Other::Target(t) => {
                    for (j, (c, x)) in ce
                        .iter_mut()
                        .zip(&input.targets[*t][tp * nx..(tp + 1) * nx])
                        .enumerate()
                    {
                        *c += x + input.shift(j);
                    }
                }
                Other::Block(j) => {
                    let col = cols.x(*j, tp, 0);
                    at = self.columns.iter().position(|x| *x == col);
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
        let (pw, f) = (&self.hessian, &self.factor);
        let mut value = c0;
        let mut slope = 0.0;
        for i in 0..wbar.len() {
            let pw_w: f64 = (0..wbar.len()).map(|j| pw[(i, j)] * wbar[j]).sum();
            value += (q_w[i] + 0.5 * pw_w) * wbar[i];
            q_w[i] += pw_w;
            slope += q_w[i] * wbar[i];
        }
        for (i, s) in self.linear[0].iter().enumerate() {
            out.set(*s, 0.5 * q_w[i]);
        }
        for (i, s) in self.linear[1].iter().enumerate() {
            out.set(*s, -0.5 * q_w[i]);
        }
        out.b[self.row] = 0.5 * (1.0 + beta - value + slope);
        out.b[self.row + 1] = 0.5 * (1.0 - beta + value - slope);
        for i in 0..wbar.len() {
            out.b[self.row + 2 + i] = -(0..wbar.len()).map(|j| f[(i, j)] * wbar[j]).sum::<f64>();
        }
    }

    /// Expresses the cone's multipliers z of a solve centred elsewhere in
    /// this centre's cone. Its rows are centred at the linearisation point,
    /// so the same constraint sum v <= beta + rho has other rows at another
    /// point: its multiplier mu = (z0 - z1)/2 carries over, as
    /// z = [mu, -mu, 0, ...] (the cone's point at the centre is [(1 + t)/2,
    /// (1 - t)/2, 0]). Kept as they are, the vector part of z, which
    /// stands for mu times the curvature of v along the last step, would
    /// count that curvature twice, and the KKT test would find a residual
    /// of the order of the step where the constraint binds.
    pub fn transport(&self, z: &mut [f64]) {
        let cone = &mut z[self.row..self.row + 2 + self.columns.len()];
        let mu = 0.5 * (cone[0] - cone[1]);
        cone.fill(0.0);
        (cone[0], cone[1]) = (mu, -mu);
    }

    /// Switches the cone off: t = beta + RELAXED holds for any reasonable w.
    pub fn relax(&self, b: &mut [f64]) {
        b[self.row] += 0.5 * RELAXED;
        b[self.row + 1] -= 0.5 * RELAXED;
    }
}

/// sum_e v(x_b(Tp) - x_e(Tp) - d_e) of terminal group `group`, for
/// trajectories x of every block.
pub fn value(spec: &ProgramSpec, group: &TerminalGroup, x: &[Vec<f64>], input: &StepInput) -> f64 {
    let a = &spec.blocks[group.block].agent;
    let (tp, nx) = (spec.tp, a.nx());
    let xb = &x[group.block][tp * nx..(tp + 1) * nx];
    // Models of up to 16 states evaluate without allocating.
    let (mut stack, mut heap) = ([0.0; 16], Vec::new());
    let y: &mut [f64] = if nx <= stack.len() {
        &mut stack[..nx]
    } else {
        heap.resize(nx, 0.0);
        &mut heap
    };
    let mut total = 0.0;
    for (o, d) in &group.edges {
        let xo = other_state(*o, tp, nx, x, input);
        let shift = |i: usize| if let Other::Target(_) = o { input.shift(i) } else { 0.0 };
        for (i, yi) in y.iter_mut().enumerate() {
            *yi = xb[i] - xo[i] - d[i] - shift(i);
        }
        total += a.lyapunov.value(y, &a.lyapunov_params);
    }
    total
}
