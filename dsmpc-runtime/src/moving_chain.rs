//! The psi chain of an avoidance barrier along both agents' predictions.
//!
//! The generated psi_m(x(k), u(k)) holds the barrier's parameters fixed over
//! the m steps the chain looks ahead, so an avoidance barrier would see the
//! other agent standing still at its stage-k estimate. Along a predicted
//! trajectory the psi chain (`docs/method.md#psi-chain`) unrolls to
//!
//!   psi_m(k) = sum_l c_l h(x(k+l)),   sum_l c_l z^l = prod_l (z - (1 - phi_l)),
//!
//! (h(x(k+l)), l <= m, depends on no input after u(k), by the relative
//! degree), which for fixed parameters is the generated psi_m exactly and
//! for a moving agent takes h(x(k+l)) with the other where its estimate is at
//! stage k+l: the DHCBF of a time-varying safe set. It applies at the stages
//! k with k + m <= Tp, whose states are all predicted; the last m - 1 stages
//! keep the generated chain.

use crate::problem::{Agent, BarrierUse};

/// c_0..c_m with sum_l c_l z^l = prod_l (z - (1 - phi_l)).
pub fn coefficients(phi: &[f64]) -> Vec<f64> {
    let mut c = vec![0.0; phi.len() + 1];
    coefficients_into(phi, &mut c);
    c
}

/// [`coefficients`] into `c` (m + 1 entries), without allocating.
fn coefficients_into(phi: &[f64], c: &mut [f64]) {
    c.iter_mut().for_each(|v| *v = 0.0);
    c[0] = 1.0;
    for (done, p) in phi.iter().enumerate() {
        // Multiply the degree-`done` polynomial by (z - (1 - p)), highest term first.
        for l in (0..=done + 1).rev() {
            let shifted = if l > 0 { c[l - 1] } else { 0.0 };
            c[l] = shifted - (1.0 - p) * c[l];
        }
    }
}

/// Reusable buffers of the barrier evaluations here and in `solver/reach.rs`.
#[derive(Clone, Debug, Default)]
pub struct Buffers {
    pub(crate) params: Vec<f64>,
    pub(crate) grad: Vec<f64>,
    coefficients: Vec<f64>,
    levels: Vec<f64>,
}

/// Whether stage k of barrier `b` uses the chain along the predictions.
pub fn applies(b: &BarrierUse, k: usize, tp: usize) -> bool {
    b.neighbour.is_some() && k + b.barrier.relative_degree() <= tp
}

/// psi_m(k) = sum_l c_l h(x(k+l)) for the trajectories `x` (the agent's) and
/// `other` (the other agent's estimate), both x(0..=Tp) flattened with `nx`
/// states; `level` receives each level's (l, c_l, h gradient).
#[allow(clippy::too_many_arguments)]
pub fn value(
    b: &BarrierUse,
    position: &[usize],
    x: &[f64],
    other: &[f64],
    k: usize,
    nx: usize,
    buffers: &mut Buffers,
    mut level: impl FnMut(usize, f64, &[f64]),
) -> f64 {
    let Buffers {
        params,
        grad,
        coefficients,
        ..
    } = buffers;
    grad.resize(nx, 0.0);
    coefficients.resize(b.phi.len() + 1, 0.0);
    coefficients_into(&b.phi, coefficients);
    let mut total = 0.0;
    for (l, &c) in coefficients.iter().enumerate() {
        let s = k + l;
        let p = b.params_at(position, Some(&other[s * nx..(s + 1) * nx]), params);
        let h = b.barrier.h_gradient(&x[s * nx..(s + 1) * nx], p, grad);
        level(l, c, grad);
        total += c * h;
    }
    total
}

/// psi_m of barrier `b` of agent `a` at stage k of its trajectory `x`
/// (x(0..), flattened) under inputs `u` (from u(k) on): along the predictions
/// for an avoidance barrier where that applies, otherwise the generated
/// psi_m with the other (if any) at its stage-k estimate in `targets`.
#[allow(clippy::too_many_arguments)]
pub fn psi_m_at(
    b: &BarrierUse,
    a: &Agent,
    x: &[f64],
    u: &[f64],
    k: usize,
    targets: &[Vec<f64>],
    tp: usize,
    buffers: &mut Buffers,
) -> f64 {
    let (nx, position) = (a.nx(), a.position_indices());
    match b.neighbour {
        Some(n) if applies(b, k, tp) => value(b, position, x, &targets[n.slot], k, nx, buffers, |_, _, _| {}),
        _ => {
            let Buffers { params, levels, .. } = buffers;
            levels.resize(b.barrier.relative_degree() + 1, 0.0);
            let neighbour = b.neighbour.map(|n| &targets[n.slot][k * nx..(k + 1) * nx]);
            let p = b.params_at(position, neighbour, params);
            b.barrier
                .psi(&x[k * nx..(k + 1) * nx], &u[..a.nu()], &a.params, p, &b.phi, levels);
            levels[levels.len() - 1]
        }
    }
}
