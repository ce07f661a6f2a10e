//! The psi chain of an avoidance barrier along both agents' predictions.
//!
//! The generated psi_m(x(k), u(k)) holds the barrier's parameters fixed over
//! the m steps the chain looks ahead, so an avoidance barrier would see the
//! other agent standing still at its stage-k estimate. Along a predicted
//! trajectory eq. `psi` unrolls to
//!
//!   psi_m(k) = sum_l c_l h(x(k+l)),   sum_l c_l z^l = prod_l (z - (1 - phi_l)),
//!
//! (h(x(k+l)), l <= m, depends on no input after u(k), by the relative
//! degree), which for fixed parameters is the generated psi_m exactly and
//! for a moving agent takes h(x(k+l)) with the other where its estimate is at
//! stage k+l: the DHCBF of a time-varying safe set. It applies at the stages
//! k with k + m <= Tp, whose states are all predicted; the last m - 1 stages
//! keep the generated chain.

use crate::problem::BarrierUse;

/// c_0..c_m with sum_l c_l z^l = prod_l (z - (1 - phi_l)).
pub fn coefficients(phi: &[f64]) -> Vec<f64> {
    let mut c = vec![1.0];
    for p in phi {
        let a = 1.0 - p;
        let mut next = vec![0.0; c.len() + 1];
        for (l, v) in c.iter().enumerate() {
            next[l + 1] += v;
            next[l] -= a * v;
        }
        c = next;
    }
    c
}

/// Whether stage k of barrier `b` uses the chain along the predictions.
pub fn applies(b: &BarrierUse, k: usize, tp: usize) -> bool {
    b.neighbour.is_some() && k + b.barrier.relative_degree() <= tp
}

/// psi_m(k) = sum_l c_l h(x(k+l)) for the trajectories `x` (the agent's) and
/// `other` (the other agent's estimate), both x(0..=Tp) flattened with `nx`
/// states; `level` receives each level's h gradient (l, grad) if given.
pub fn value(
    b: &BarrierUse,
    position: &[usize],
    x: &[f64],
    other: &[f64],
    k: usize,
    nx: usize,
    mut level: impl FnMut(usize, f64, &[f64]),
) -> f64 {
    let (mut scratch, mut grad) = (Vec::new(), vec![0.0; nx]);
    let mut total = 0.0;
    for (l, c) in coefficients(&b.phi).into_iter().enumerate() {
        let s = k + l;
        let params = b.params_at(position, Some(&other[s * nx..(s + 1) * nx]), &mut scratch);
        let h = b.barrier.h_gradient(&x[s * nx..(s + 1) * nx], params, &mut grad);
        level(l, c, &grad);
        total += c * h;
    }
    total
}
