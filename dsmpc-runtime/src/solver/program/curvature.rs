//! The dynamics' curvature in the conic program's Hessian.
//!
//! The convex iteration linearises the dynamics, so with the cost's Hessian
//! alone it is a Gauss-Newton iteration: where the model is nonlinear
//! (drag, heading) each solve removes only part of the error, so the
//! iteration converges only linearly (`docs/performance.md#curvature`).
//! The Hessian of the Lagrangian adds, per stage k and block,
//!
//!   -sum_i y_i Hess f_i(x(k), u(k)),
//!
//! y the multipliers of the stage's dynamics rows x(k+1) - f(x(k), u(k)) = 0
//! from the last solve (Clarabel's: its Lagrangian is z'(Az - b); a step's
//! first solve takes the previous step's as they are: shifting them by a
//! stage gains nothing, `docs/performance.md#curvature`). The
//! second derivatives are central differences of the generated Jacobians
//! (relative error about 1e-10, and only the iteration's speed depends on
//! them: its fixed points are the nonlinear program's KKT points either
//! way). Clarabel needs a convex program, so each stage's block, added to
//! the cost's Hessian in that stage's variables alone (R on u(k), Q on x(k)
//! per fixed target), is projected onto the positive semidefinite matrices
//! (eigenvalues clipped at 0), and the cost's part is taken off again:
//! negative curvature that the stage's cost absorbs is kept, which is what
//! makes the curvature pay on drag-like models
//! (`docs/performance.md#curvature`). The
//! barriers' curvature is left out: their rows are inequalities whose
//! multipliers vanish unless they bind. Affine dynamics have none, and their
//! blocks keep the cost's pattern.

use super::layout::Columns;
use super::spec::{Block, Other, ProgramSpec};
use crate::declarations::Structure;
use clarabel::algebra::CscMatrix;

/// Whether a block's dynamics have curvature: not when they are affine.
pub fn curved(b: &Block) -> bool {
    !matches!(b.agent.model.structure(), Structure::Constant | Structure::Affine)
}

/// The columns of stage k's variables: x(k) (none at k = 0: data), then u(k).
pub fn stage_columns(cols: &Columns, bi: usize, k: usize, nx: usize, nu: usize) -> Vec<usize> {
    let states = (k > 0).then(|| (0..nx).map(move |i| cols.x(bi, k, i)));
    states
        .into_iter()
        .flatten()
        .chain((0..nu).map(|i| cols.u(bi, k, i)))
        .collect()
}

/// One stage's block in P: its size and, per entry (i, j) with i <= j in
/// column order, the position in P's values.
struct Stage {
    block: usize,
    k: usize,
    /// Offset of its dynamics rows' multipliers.
    row: usize,
    entries: Vec<(usize, usize, usize)>,
    /// The Hessian of the cost's terms in this stage's variables alone (R on
    /// u(k), Q on x(k) per fixed target), column-major: the projection keeps
    /// the curvature this absorbs.
    local: Vec<f64>,
}

/// P's values with the dynamics' curvature, and the buffers to make them.
pub struct Curvature {
    stages: Vec<Stage>,
    values: Vec<f64>,
    /// Stage variables, a shifted copy, gradients, the block, its eigen-decomposition.
    z: Vec<f64>,
    shifted: Vec<f64>,
    plus: Vec<f64>,
    minus: Vec<f64>,
    h: Vec<f64>,
    v: Vec<f64>,
    lambda: Vec<f64>,
    fx: Vec<f64>,
    am: Vec<f64>,
    bm: Vec<f64>,
}

impl Curvature {
    /// The stage blocks of `spec`, whose entries `cost::hessian` declared in `p`.
    pub fn new(spec: &ProgramSpec, cols: &Columns, p: &CscMatrix<f64>) -> Self {
        let position = |row: usize, col: usize| (p.colptr[col]..p.colptr[col + 1]).find(|&at| p.rowval[at] == row);
        let mut stages = Vec::new();
        let mut row = 0;
        for (bi, b) in spec.blocks.iter().enumerate() {
            let (nx, nu) = (b.agent.nx(), b.agent.nu());
            for k in (0..spec.tp).filter(|_| curved(b)) {
                let c = stage_columns(cols, bi, k, nx, nu);
                let mut entries = Vec::new();
                for (i, &ci) in c.iter().enumerate() {
                    for (j, &cj) in c.iter().enumerate() {
                        if let Some(at) = (ci <= cj).then(|| position(ci, cj)).flatten() {
                            entries.push((i, j, at));
                        }
                    }
                }
                stages.push(Stage {
                    block: bi,
                    k,
                    row: row + k * nx,
                    entries,
                    local: local_cost(spec, bi, k),
                });
            }
            row += spec.tp * nx;
        }
        let largest = spec
            .blocks
            .iter()
            .map(|b| b.agent.nx() + b.agent.nu())
            .max()
            .unwrap_or(0);
        let buffer = |n: usize| vec![0.0; n];
        Curvature {
            stages,
            values: Vec::new(),
            z: buffer(largest),
            shifted: buffer(largest),
            plus: buffer(largest),
            minus: buffer(largest),
            h: buffer(largest * largest),
            v: buffer(largest * largest),
            lambda: buffer(largest),
            fx: buffer(largest),
            am: buffer(largest * largest),
            bm: buffer(largest * largest),
        }
    }

    /// P's values: the cost's (`cost`) plus every stage's curvature at
    /// (ubar, xbar) with the multipliers `duals` (of a solve of this
    /// program; empty: none yet, the cost's alone).
    pub fn assemble(
        &mut self,
        spec: &ProgramSpec,
        ubar: &[Vec<f64>],
        xbar: &[Vec<f64>],
        duals: &[f64],
        cost: &CscMatrix<f64>,
    ) -> &[f64] {
        self.values.clear();
        self.values.extend_from_slice(&cost.nzval);
        if duals.is_empty() {
            return &self.values;
        }
        for s in &self.stages {
            let a = &spec.blocks[s.block].agent;
            let (nx, nu, k) = (a.nx(), a.nu(), s.k);
            let y = &duals[s.row..s.row + nx];
            // The free variables: x(k) from k = 1, u(k).
            let first = if k > 0 { 0 } else { nx };
            let n = nx + nu - first;
            self.z[..nx].copy_from_slice(&xbar[s.block][k * nx..(k + 1) * nx]);
            self.z[nx..nx + nu].copy_from_slice(&ubar[s.block][k * nu..(k + 1) * nu]);
            for j in 0..n {
                let eps = 1e-6 * (1.0 + self.z[first + j].abs());
                for (sign, out) in [(1.0, 0), (-1.0, 1)] {
                    self.shifted[..nx + nu].copy_from_slice(&self.z[..nx + nu]);
                    self.shifted[first + j] += sign * eps;
                    let (x, u) = self.shifted[..nx + nu].split_at(nx);
                    let (fx, am, bm) = (&mut self.fx[..nx], &mut self.am[..nx * nx], &mut self.bm[..nx * nu]);
                    a.model.linearize(x, u, &a.params, fx, am, bm);
                    // The gradient y' df/d(x, u), column-major Jacobians.
                    let g = if out == 0 { &mut self.plus } else { &mut self.minus };
                    for c in 0..nx + nu {
                        let column = if c < nx {
                            &am[c * nx..(c + 1) * nx]
                        } else {
                            &bm[(c - nx) * nx..(c - nx + 1) * nx]
                        };
                        g[c] = column.iter().zip(y).map(|(d, y)| d * y).sum();
                    }
                }
                for i in 0..n {
                    self.h[j * n + i] = -(self.plus[first + i] - self.minus[first + i]) / (2.0 * eps);
                }
            }
            let h = &mut self.h[..n * n];
            for i in 0..n {
                for j in 0..i {
                    let mean = 0.5 * (h[j * n + i] + h[i * n + j]);
                    (h[j * n + i], h[i * n + j]) = (mean, mean);
                }
            }
            h.iter_mut().zip(&s.local).for_each(|(h, l)| *h += l);
            clip_negative_eigenvalues(h, &mut self.v[..n * n], &mut self.lambda[..n], n);
            h.iter_mut().zip(&s.local).for_each(|(h, l)| *h -= l);
            for &(i, j, at) in &s.entries {
                self.values[at] += h[j * n + i];
            }
        }
        &self.values
    }
}

/// The Hessian of the cost's terms that lie in stage k's free variables of
/// block `bi` alone: 2R on u(k) and, from k = 1, 2Q (at Tp the block's
/// terminal weight) on x(k) for every edge
/// to a fixed target (an edge to another block couples two blocks' states,
/// so its Hessian stays outside the projection). Each is positive
/// semidefinite, so projecting it with the curvature keeps P so.
fn local_cost(spec: &ProgramSpec, bi: usize, k: usize) -> Vec<f64> {
    let a = &spec.blocks[bi].agent;
    let (nx, nu) = (a.nx(), a.nu());
    let states = if k > 0 { nx } else { 0 };
    let n = states + nu;
    let targets = (spec.cost_edges.iter())
        .filter(|e| e.block == bi && matches!(e.other, Other::Target(_)))
        .count() as f64;
    let q = spec.blocks[bi].weight_at(k, spec.tp);
    let mut local = vec![0.0; n * n];
    for i in 0..states {
        for j in 0..states {
            local[j * n + i] = 2.0 * targets * q[(i, j)];
        }
    }
    for i in 0..nu {
        for j in 0..nu {
            local[(states + j) * n + states + i] = 2.0 * a.r[(i, j)];
        }
    }
    local
}

/// Projects the symmetric n x n matrix `h` (column-major) onto the positive
/// semidefinite matrices in place: cyclic Jacobi rotations diagonalise it
/// (V'HV = D; `v` holds V, `lambda` D), negative eigenvalues become 0,
/// H = V D V'. No allocation, for the blocks of a few states and inputs it gets.
pub fn clip_negative_eigenvalues(h: &mut [f64], v: &mut [f64], lambda: &mut [f64], n: usize) {
    v.iter_mut().for_each(|x| *x = 0.0);
    for i in 0..n {
        v[i * n + i] = 1.0;
    }
    let at = |r: usize, c: usize| c * n + r;
    for _sweep in 0..50 {
        let off: f64 = (0..n)
            .flat_map(|c| (0..c).map(move |r| (r, c)))
            .map(|(r, c)| h[at(r, c)].powi(2))
            .sum();
        let diagonal: f64 = (0..n).map(|i| h[at(i, i)].powi(2)).sum();
        if off <= 1e-30 * (1.0 + diagonal) {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = h[at(p, q)];
                if apq == 0.0 {
                    continue;
                }
                let theta = (h[at(q, q)] - h[at(p, p)]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let (kp, kq) = (h[at(k, p)], h[at(k, q)]);
                    h[at(k, p)] = c * kp - s * kq;
                    h[at(k, q)] = s * kp + c * kq;
                }
                for k in 0..n {
                    let (pk, qk) = (h[at(p, k)], h[at(q, k)]);
                    h[at(p, k)] = c * pk - s * qk;
                    h[at(q, k)] = s * pk + c * qk;
                }
                for k in 0..n {
                    let (kp, kq) = (v[at(k, p)], v[at(k, q)]);
                    v[at(k, p)] = c * kp - s * kq;
                    v[at(k, q)] = s * kp + c * kq;
                }
            }
        }
    }
    for i in 0..n {
        lambda[i] = h[at(i, i)].max(0.0);
    }
    for c in 0..n {
        for r in 0..n {
            h[at(r, c)] = (0..n).map(|e| v[at(r, e)] * lambda[e] * v[at(c, e)]).sum();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::clip_negative_eigenvalues;
    use approx::assert_relative_eq;
    use nalgebra::DMatrix;

    #[test]
    fn the_projection_keeps_positive_and_drops_negative_eigenvalues() {
        let mut seed = 7u64;
        let mut random = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for n in 1..=9 {
            let m = DMatrix::<f64>::from_fn(n, n, |_, _| random());
            let symmetric = &m + m.transpose();
            let eig = symmetric.clone().symmetric_eigen();
            let clipped = eig.eigenvalues.map(|l| l.max(0.0));
            let expected = &eig.eigenvectors * DMatrix::from_diagonal(&clipped) * eig.eigenvectors.transpose();
            let (mut h, mut v, mut lambda) = (symmetric.as_slice().to_vec(), vec![0.0; n * n], vec![0.0; n]);
            clip_negative_eigenvalues(&mut h, &mut v, &mut lambda, n);
            let got = DMatrix::from_column_slice(n, n, &h);
            assert_relative_eq!(got, expected, epsilon = 1e-10);
        }
    }
}
