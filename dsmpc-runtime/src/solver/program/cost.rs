//! The objective: ||u - u_ref||_R^2 over the inputs, ||x_b - x_o - d||_Q^2
//! over the coupling terms (the block's terminal weight in place of Q at Tp), weight rho^2 over the terminal slacks, and the
//! avoidance and look-ahead slacks' linear costs. P's pattern is fixed; q changes with the references.

use super::layout::Columns;
use super::spec::{Other, ProgramSpec, StepInput};
use super::work::AVOIDANCE_WEIGHT;
use crate::problem::q_norm_of;
use crate::sparse::PatternBuilder;
use clarabel::algebra::CscMatrix;
use std::collections::BTreeMap;

/// P (upper triangle) of the whole program; with every stage's (x(k), u(k))
/// block in its pattern when `curvature` (the dynamics' curvature goes there).
pub fn hessian(spec: &ProgramSpec, cols: &Columns, curvature: bool) -> CscMatrix<f64> {
    let tp = spec.tp;
    // Accumulated: coupled edges add to shared entries. Only the upper
    // triangle is stored: entries below it are skipped here and arrive as
    // their mirror image from the symmetric term.
    let mut p_map: BTreeMap<(usize, usize), f64> = BTreeMap::new();
    let mut add_p = |r: usize, c: usize, v: f64| {
        if r <= c {
            *p_map.entry((r, c)).or_insert(0.0) += v;
        }
    };
    for (bi, b) in spec.blocks.iter().enumerate() {
        for k in 0..tp {
            for i in 0..b.agent.nu() {
                for j in 0..b.agent.nu() {
                    add_p(cols.u(bi, k, i), cols.u(bi, k, j), 2.0 * b.agent.r[(i, j)]);
                }
            }
        }
    }
    for e in &spec.cost_edges {
        let nx = spec.blocks[e.block].agent.nx();
        for k in 1..=tp {
            let q = spec.blocks[e.block].weight_at(k, tp);
            for i in 0..nx {
                for j in 0..nx {
                    let (xb, xbj) = (cols.x(e.block, k, i), cols.x(e.block, k, j));
                    add_p(xb, xbj, 2.0 * q[(i, j)]);
                    if let Other::Block(o) = e.other {
                        add_p(cols.x(o, k, i), cols.x(o, k, j), 2.0 * q[(i, j)]);
                        add_p(xb, cols.x(o, k, j), -2.0 * q[(i, j)]);
                        add_p(cols.x(o, k, i), xbj, -2.0 * q[(i, j)]);
                    }
                }
            }
        }
    }
    // Each stage's (x(k), u(k)) block, for the dynamics' curvature (`curvature.rs`).
    let curved = |b: &&super::spec::Block| curvature && super::curvature::curved(b);
    for (bi, b) in spec.blocks.iter().enumerate().filter(|(_, b)| curved(b)) {
        for k in 0..tp {
            let stage = super::curvature::stage_columns(cols, bi, k, b.agent.nx(), b.agent.nu());
            for &r in &stage {
                for &c in &stage {
                    add_p(r, c, 0.0);
                }
            }
        }
    }
    for (g, rho) in spec.terminal.iter().zip(&cols.rho) {
        if let (Some(w), Some(c)) = (g.slack, rho) {
            add_p(*c, *c, 2.0 * w);
        }
    }
    let mut pb = PatternBuilder::default();
    let entries: Vec<_> = p_map.iter().map(|(&(r, c), &v)| (pb.add(r, c), v)).collect();
    let mut p = pb.build(cols.n, cols.n);
    for (s, v) in entries {
        p.set(s, v);
    }
    p.matrix
}

/// q: -2 R u_ref, the offsets and targets of the coupling terms, and the
/// avoidance slacks' weight (`soft`: [`AVOIDANCE_WEIGHT`]).
pub fn linear(spec: &ProgramSpec, cols: &Columns, input: &StepInput, soft: bool, q: &mut [f64]) {
    let tp = spec.tp;
    q.iter_mut().for_each(|v| *v = 0.0);
    // In a hard program the slack stands alone, costed 1: a large cost
    // makes its dual grow with it, which slows Clarabel, and none (sigma =
    // 0 with a zero dual, not strictly complementary) ends in numerical
    // errors (`docs/performance.md#formulation`).
    let weight = if soft { AVOIDANCE_WEIGHT } else { 1.0 };
    for &c in cols.sigma.iter().flatten() {
        q[c] = weight;
    }
    for (w, blk) in cols.lookahead.iter().zip(&spec.blocks) {
        if let Some(w) = w {
            q[w + super::continuation::BLOCKS * blk.agent.nu()] = super::continuation::LOOKAHEAD_WEIGHT;
        }
    }
    for (bi, blk) in spec.blocks.iter().enumerate() {
        let (u0, nu) = (cols.u(bi, 0, 0), blk.agent.nu());
        let r = &blk.agent.r;
        for k in 0..tp {
            for i in 0..nu {
                let v: f64 = (0..nu).map(|j| r[(i, j)] * input.blocks[bi].u_ref[k * nu + j]).sum();
                q[u0 + k * nu + i] -= 2.0 * v;
            }
        }
    }
    for e in &spec.cost_edges {
        let (xb, nx) = (cols.x(e.block, 1, 0), spec.blocks[e.block].agent.nx());
        for k in 1..=tp {
            let qm = spec.blocks[e.block].weight_at(k, tp);
            // c = offset (+ target for a given trajectory): the term is ||x_b - x_o - c||_Q^2.
            let c = |j: usize| match e.other {
                Other::Target(t) => e.offset[j] + input.targets[t][k * nx + j] + input.shift(j),
                Other::Block(_) => e.offset[j],
            };
            for i in 0..nx {
                let qc: f64 = (0..nx).map(|j| qm[(i, j)] * c(j)).sum();
                q[xb + (k - 1) * nx + i] -= 2.0 * qc;
                if let Other::Block(o) = e.other {
                    q[cols.x(o, 1, 0) + (k - 1) * nx + i] += 2.0 * qc;
                }
            }
        }
    }
}

/// State x_o(k) of the other end of a coupling term, for trajectories `x` of every block.
pub fn other_state<'a>(o: Other, k: usize, nx: usize, x: &'a [Vec<f64>], input: &'a StepInput) -> &'a [f64] {
    match o {
        Other::Block(j) => &x[j][k * nx..(k + 1) * nx],
        Other::Target(t) => &input.targets[t][k * nx..(k + 1) * nx],
    }
}

/// Adds block `bi`'s input costs sum_k ||u(k) - u_ref(k)||_R^2 to `total`
/// (term by term, so the sum is the same whatever the caller adds around it).
pub fn add_inputs(spec: &ProgramSpec, bi: usize, u: &[f64], input: &StepInput, total: &mut f64) {
    let blk = &spec.blocks[bi];
    let nu = blk.agent.nu();
    for k in 0..spec.tp {
        let e = |i: usize| u[k * nu + i] - input.blocks[bi].u_ref[k * nu + i];
        *total += q_norm_of(&blk.agent.r, e).powi(2);
    }
}

/// Adds the coupling costs of trajectories x of every block to `total`.
pub fn add_coupling(spec: &ProgramSpec, x: &[Vec<f64>], input: &StepInput, total: &mut f64) {
    for e in &spec.cost_edges {
        let nx = spec.blocks[e.block].agent.nx();
        for k in 1..=spec.tp {
            let xo = other_state(e.other, k, nx, x, input);
            let shift = |i: usize| {
                if let Other::Target(_) = e.other {
                    input.shift(i)
                } else {
                    0.0
                }
            };
            let y = |i: usize| x[e.block][k * nx + i] - xo[i] - e.offset[i] - shift(i);
            *total += q_norm_of(spec.blocks[e.block].weight_at(k, spec.tp), y).powi(2);
        }
    }
}
