//! The terminal cost that carries the formation cost beyond the horizon
//! (`docs/method.md#lqr-terminal-cost`): the cost-to-go of the LQR of an
//! agent's formation error, linearised at rest at its place. With it a
//! short horizon sees what stopping in its place costs, so it brakes in
//! time and does not creep: the state terms sum_j ||x - x_j - d_ij||_Q^2 of
//! W in-edges are W ||x - xbar||_Q^2 plus a constant, whose infinite-horizon
//! cost from x(Tp) under the linearised dynamics is ||x(Tp) - xbar||_P^2,
//! P the stabilising solution of the discrete algebraic Riccati equation
//! with weights W Q and R. Each edge's term at Tp is then weighted P / W.
//!
//! A linearisation that cannot move every state (a unicycle or a car at
//! rest cannot step sideways) has no such P, and one whose positions do not
//! see a state at rest (a unicycle's heading) would price that state as if
//! it were free of the positions, which it is not once the vehicle has to
//! steer round to a sideways place. The Riccati equation is therefore
//! solved on the part of the error that the inputs move and the positions
//! see (the controllable and observable part of the linearisation with the
//! positions as output, Kalman's decomposition), and the rest of the error
//! keeps the paper's weight Q.

use crate::backup::{brake, Brake};
use crate::problem::Agent;
use nalgebra::DMatrix;

/// Singular values of the controllability matrix below this fraction of
/// the largest count as zero (directions the inputs cannot move).
const RANK_TOLERANCE: f64 = 1e-8;

/// Sweeps of the SVD before it gives up (it converges in a few dozen).
const SVD_ITERATIONS: usize = 1000;

/// Doubling steps of the Riccati solution; each squares the horizon it
/// covers, so 2^60 steps are far more than any settling.
const DOUBLINGS: usize = 60;

/// The longest brake rolled out to find the rest state at a place.
const BRAKE_STEPS: usize = 1000;

/// The weight of each of agent `a`'s `edges` coupling terms at stage Tp:
/// P / W as above, linearised at rest at `place` (reached by the model's
/// backup from there, or `place` itself with the input nearest zero for a
/// model without one). `None` where the agent has no edges or the
/// linearisation gives no usable solution (then Q stays, the paper's).
pub fn terminal_weight(a: &Agent, place: &[f64], edges: usize) -> Option<DMatrix<f64>> {
    if edges == 0 {
        return None;
    }
    let (nx, nu) = (a.nx(), a.nu());
    let mut rollout = Brake::default();
    let (x, u) = if brake(a, place, BRAKE_STEPS, &mut rollout) {
        let last = rollout.inputs.len() / nu - 1;
        (
            rollout.states[last * nx..(last + 1) * nx].to_vec(),
            rollout.inputs[last * nu..].to_vec(),
        )
    } else {
        let u = (0..nu).map(|i| 0.0_f64.clamp(a.u_min[i], a.u_max[i])).collect();
        (place.to_vec(), u)
    };
    let (mut fx, mut dfdx, mut dfdu) = (vec![0.0; nx], vec![0.0; nx * nx], vec![0.0; nx * nu]);
    a.model.linearize(&x, &u, &a.params, &mut fx, &mut dfdx, &mut dfdu);
    if !(dfdx.iter().chain(&dfdu).chain(a.q.iter()).chain(a.r.iter())).all(|v| v.is_finite()) {
        return None;
    }
    let big_a = DMatrix::from_column_slice(nx, nx, &dfdx);
    let big_b = DMatrix::from_column_slice(nx, nu, &dfdu);
    let mut c = DMatrix::zeros(a.model.position().len(), nx);
    for (row, &k) in a.model.position().iter().enumerate() {
        c[(row, k)] = 1.0;
    }
    let q = &*a.q * edges as f64;
    let p = cost_to_go(&big_a, &big_b, &c, &q, &a.r);
    let p = p?;
    let weight = p / edges as f64;
    Some((&weight + weight.transpose()) * 0.5)
}

/// ||e||_P^2, the infinite-horizon cost of e+ = A e + B u with stage cost
/// ||e||_Q^2 + ||u||_R^2 under its optimal feedback, on the part of e that
/// the inputs move and the output y = C e sees; Q on the rest. `None` if
/// that part is empty or the Riccati solution does not converge.
pub fn cost_to_go(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Option<DMatrix<f64>> {
    let n = a.nrows();
    // The controllable subspace (range U), then within it the part the
    // output sees: the unobservable part of (U'AU, CU) is invariant, so the
    // coordinates z = V'U'e along the observable rows evolve on their own.
    let u = range_basis(&krylov(a, b));
    let (ac, cc) = (u.transpose() * a * &u, c * &u);
    let v = range_basis(&krylov(&ac.transpose(), &cc.transpose()));
    let basis = &u * v;
    if basis.ncols() == 0 {
        return None;
    }
    let t = basis.transpose();
    let (az, bz, qz) = (&t * a * &basis, &t * b, &t * q * &basis);
    let pz = riccati(&az, &bz, &qz, r)?;
    let rest = DMatrix::identity(n, n) - &basis * &t;
    let mut p = &basis * pz * &t + &rest * q * &rest;
    price_unmoved_outputs(&mut p, &basis, c, q);
    p.iter().all(|v| v.is_finite()).then_some(p)
}

/// Gives each output direction the linearisation cannot move (a
/// unicycle's sideways position) the cost-to-go of the dearest one it can
/// move, per unit of Q: at rest such a vehicle reaches a sideways place by
/// turning towards it and driving, so the error costs about what an error
/// along its heading costs, not the stage weight alone. Each such
/// direction w (in output coordinates, e = C'w in the state) gets
/// e'Pe = ratio e'Qe.
fn price_unmoved_outputs(p: &mut DMatrix<f64>, basis: &DMatrix<f64>, c: &DMatrix<f64>, q: &DMatrix<f64>) {
    let moved = range_basis(&(c * basis));
    let outputs = c.nrows();
    if moved.ncols() == 0 || moved.ncols() == outputs {
        return;
    }
    let ratio = |w: &DMatrix<f64>, m: &DMatrix<f64>| {
        let e = c.transpose() * w;
        (e.transpose() * m * &e)[(0, 0)]
    };
    let column = |m: &DMatrix<f64>, k: usize| m.columns(k, 1).into_owned();
    let dearest = (0..moved.ncols())
        .map(|k| ratio(&column(&moved, k), p) / ratio(&column(&moved, k), q))
        .fold(0.0_f64, f64::max);
    let unmoved = DMatrix::identity(outputs, outputs) - &moved * moved.transpose();
    let unmoved = range_basis(&unmoved);
    for k in 0..unmoved.ncols() {
        let w = column(&unmoved, k);
        let e = c.transpose() * &w;
        let (have, want) = (ratio(&w, p), dearest * ratio(&w, q));
        *p += &e * e.transpose() * (want - have);
    }
}

/// [B, AB, ..., A^(n-1) B]: its range is the controllable subspace of
/// (A, B); with (A', C') in place of (A, B), the observable one of (A, C).
fn krylov(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    let (n, m) = (a.nrows(), b.ncols());
    let mut columns = DMatrix::zeros(n, n * m);
    let mut block = b.clone();
    for k in 0..n {
        columns.columns_mut(k * m, m).copy_from(&block);
        block = a * block;
    }
    columns
}

/// An orthonormal basis of the range of `m` (its left singular vectors
/// with singular values above [`RANK_TOLERANCE`] of the largest).
fn range_basis(m: &DMatrix<f64>) -> DMatrix<f64> {
    let n = m.nrows();
    if m.ncols() == 0 {
        return DMatrix::zeros(n, 0);
    }
    // A bounded SVD: an unbounded one may not end on extreme values.
    let svd = m.clone().try_svd(true, false, f64::EPSILON, SVD_ITERATIONS);
    let Some((left, svd)) = svd.and_then(|svd| Some((svd.u.clone()?, svd))) else {
        return DMatrix::zeros(n, 0);
    };
    let largest = svd.singular_values.max();
    let rank = (svd.singular_values.iter())
        .filter(|&&s| s > RANK_TOLERANCE * largest && largest > 0.0)
        .count();
    left.columns(0, rank).into_owned()
}

/// The stabilising solution of P = Q + A'PA - A'PB (R + B'PB)^-1 B'PA by
/// the structure-preserving doubling algorithm (Chu, Fan, Lin 2005), with
/// G = B R^-1 B': quadratic convergence where (A, B) is stabilisable and
/// Q positive definite.
fn riccati(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>, r: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = a.nrows();
    let identity = DMatrix::<f64>::identity(n, n);
    let (mut a_k, mut h) = (a.clone(), q.clone());
    let mut g = b * r.clone().try_inverse()? * b.transpose();
    for _ in 0..DOUBLINGS {
        let w = (&identity + &g * &h).try_inverse()?;
        let a_next = &a_k * &w * &a_k;
        let g_next = &g + &a_k * &w * &g * a_k.transpose();
        let h_next = &h + a_k.transpose() * &h * &w * &a_k;
        let change = (&h_next - &h).amax();
        (a_k, g, h) = (a_next, g_next, h_next);
        if !h.iter().all(|v| v.is_finite()) {
            return None;
        }
        if change <= 1e-13 * h.amax() {
            return Some(h);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn residual(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>, r: &DMatrix<f64>, p: &DMatrix<f64>) -> f64 {
        let gain = (r + b.transpose() * p * b).try_inverse().unwrap() * b.transpose() * p * a;
        let rhs = q + a.transpose() * p * a - a.transpose() * p * b * gain;
        (p - rhs).amax()
    }

    /// A double integrator seen by its position: the doubling meets the
    /// Riccati equation, and the scalar case matches the closed form.
    #[test]
    fn riccati_of_a_double_integrator() {
        let d = 0.1;
        let a = DMatrix::from_row_slice(2, 2, &[1.0, d, 0.0, 1.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, d]);
        let c = DMatrix::from_row_slice(1, 2, &[1.0, 0.0]);
        let (q, r) = (
            DMatrix::from_diagonal_element(2, 2, 2.0),
            DMatrix::from_element(1, 1, 0.5),
        );
        let p = cost_to_go(&a, &b, &c, &q, &r).unwrap();
        assert!(residual(&a, &b, &q, &r, &p) < 1e-9 * p.amax());
        // Scalar x+ = x + u, q = 2, r = 1/2: p^2 - 2p - 1 = 0.
        let one = DMatrix::from_element(1, 1, 1.0);
        let p1 = cost_to_go(&one, &one, &one, &(&one * 2.0), &(&one * 0.5)).unwrap();
        assert_relative_eq!(p1[(0, 0)], 1.0 + 2.0_f64.sqrt(), epsilon = 1e-10);
    }

    /// A unicycle at rest facing x cannot step sideways and its positions
    /// do not see its heading: theta keeps Q, (px, v) is the double
    /// integrator's Riccati solution, and y costs per unit of Q what x does.
    #[test]
    fn a_unicycle_prices_its_sideways_error_as_its_forward_one() {
        let d = 0.1;
        // States px, py, theta, v; inputs omega, accel; linearised at rest, heading 0.
        let mut a = DMatrix::identity(4, 4);
        a[(0, 3)] = d;
        let mut b = DMatrix::zeros(4, 2);
        (b[(2, 0)], b[(3, 1)]) = (d, d);
        let c = DMatrix::from_row_slice(2, 4, &[1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]);
        let q = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&[1.0, 3.0, 0.05, 0.2]));
        let r = DMatrix::from_diagonal_element(2, 2, 0.5);
        let p = cost_to_go(&a, &b, &c, &q, &r).unwrap();
        assert_relative_eq!(p[(1, 1)], 3.0 * p[(0, 0)], epsilon = 1e-12);
        assert_relative_eq!(p[(2, 2)], 0.05, epsilon = 1e-12);
        for (i, j) in [(0, 1), (1, 2), (1, 3), (0, 2), (2, 3)] {
            assert!(p[(i, j)].abs() < 1e-12, "P[{i}, {j}] = {}", p[(i, j)]);
        }
        let keep = [0, 3];
        let sub = |m: &DMatrix<f64>, cols: &[usize]| DMatrix::from_fn(2, cols.len(), |i, j| m[(keep[i], cols[j])]);
        let c2 = DMatrix::from_row_slice(1, 2, &[1.0, 0.0]);
        let p2 = cost_to_go(
            &sub(&a, &keep),
            &sub(&b, &[1]),
            &c2,
            &sub(&q, &keep),
            &DMatrix::from_element(1, 1, 0.5),
        );
        assert_relative_eq!(sub(&p, &keep), p2.unwrap(), epsilon = 1e-9);
        assert!(p[(0, 0)] > 1.0);
    }

    /// Extreme values (a fuzzed scenario's) end promptly without a cost-to-go.
    #[test]
    fn extreme_values_give_no_cost_to_go() {
        let one = DMatrix::from_element(1, 1, 1.0);
        for bad in [f64::NAN, f64::INFINITY, 1e308] {
            let a = DMatrix::from_element(1, 1, bad);
            assert!(cost_to_go(&a, &one, &one, &one, &one).is_none(), "{bad}");
        }
    }

    /// A mode the input cannot reach and the output does not see keeps Q
    /// even where it grows; without any input there is no cost-to-go.
    #[test]
    fn an_unreachable_mode_keeps_q() {
        let a = DMatrix::from_row_slice(2, 2, &[1.1, 0.0, 0.0, 1.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let (eye, c) = (DMatrix::identity(2, 2), DMatrix::from_row_slice(1, 2, &[0.0, 1.0]));
        let r = DMatrix::from_element(1, 1, 1.0);
        let p = cost_to_go(&a, &b, &c, &eye, &r).unwrap();
        assert_relative_eq!(p[(0, 0)], 1.0);
        assert_relative_eq!(p[(1, 1)], (1.0 + 5.0_f64.sqrt()) / 2.0, epsilon = 1e-10);
        assert!(cost_to_go(&a, &DMatrix::zeros(2, 1), &c, &eye, &r).is_none());
    }
}
