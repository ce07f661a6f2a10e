//! Barrier rows made robust against the one-step prediction error a plant
//! declares (`plant.rs`: its disturbance, and the noise of the two
//! measurements a step spans), `docs/method.md#robust-rows`.
//!
//! A miss e of x(t+1) moves psi_j by at most delta_j: the largest change of
//! psi_j as one coordinate at a time moves to either end of its bound, at
//! x(0), summed over the coordinates. The DHCBF row psi_m >= 0 keeps
//! psi_{m-1} >= -e_{m-1} against such misses when e_{m-1} = delta_{m-1} /
//! phi_m, and down the chain psi_j >= -e_j with e_j = (delta_j + e_{j+1}) /
//! phi_{j+1}. So h >= 0 holds in the world where the plan keeps psi_m of
//! h - c, c = e_0, which is psi_m(h) - c prod(phi). A distance row h(x(1))
//! >= 0 (MPC-DC) needs delta_0 only.

use super::spec::SafetyForm;
use crate::problem::{Agent, BarrierUse};

/// Scratch for [`tightening`], reused so that an assembly does not allocate.
#[derive(Default)]
pub struct Buffers {
    /// psi_0..=psi_m at x(0), at a moved state, and the largest change of each.
    base: Vec<f64>,
    moved: Vec<f64>,
    largest: Vec<f64>,
    /// delta_0..=delta_m.
    deltas: Vec<f64>,
    x: Vec<f64>,
    params: Vec<f64>,
}

/// What barrier `bu`'s rows of agent `a` must keep above zero (0 where its
/// plant declares no miss): at the state `x0` and input `u0`, with the other
/// agent's state `other` for an avoidance barrier. The other's miss is
/// taken to be as large as this agent's in the position coordinates.
pub fn tightening(
    a: &Agent,
    bu: &BarrierUse,
    form: SafetyForm,
    (x0, u0): (&[f64], &[f64]),
    other: Option<&[f64]>,
    work: &mut Buffers,
) -> f64 {
    let Some(plant) = a.plant.as_ref().filter(|p| p.is_uncertain()) else {
        return 0.0;
    };
    let m = bu.barrier.relative_degree();
    let position = a.position_indices();
    let Buffers {
        base,
        moved,
        largest,
        deltas,
        x,
        params,
    } = work;
    for v in [&mut *base, &mut *moved, &mut *largest, &mut *deltas] {
        v.clear();
        v.resize(m + 1, 0.0);
    }
    bu.barrier
        .psi(x0, u0, &a.params, bu.params_at(position, other, params), &bu.phi, base);
    // Adds to `deltas` the largest change of each level as `start` (this
    // agent's state, or with `theirs` the other's) moves to either end of
    // the bound `e` of state k.
    let mut widen = |start: &[f64], theirs: bool, (k, e): (usize, f64), deltas: &mut Vec<f64>| {
        largest.iter_mut().for_each(|l| *l = 0.0);
        for sign in [-1.0, 1.0] {
            x.clear();
            x.extend_from_slice(start);
            x[k] += sign * e;
            let (at, with) = if theirs { (x0, Some(&x[..])) } else { (&x[..], other) };
            let p = bu.params_at(position, with, params);
            bu.barrier.psi(at, u0, &a.params, p, &bu.phi, moved);
            for ((l, v), b) in largest.iter_mut().zip(&*moved).zip(&*base) {
                *l = l.max((v - b).abs());
            }
        }
        deltas.iter_mut().zip(&*largest).for_each(|(d, l)| *d += l);
    };
    for k in 0..x0.len() {
        let e = plant.prediction_error_bound(k);
        if e <= 0.0 {
            continue;
        }
        widen(x0, false, (k, e), deltas);
        if let Some(theirs) = other.filter(|_| position.contains(&k)) {
            widen(theirs, true, (k, e), deltas);
        }
    }
    match form {
        SafetyForm::Distance => deltas[0],
        SafetyForm::Dhcbf => {
            let (mut c, mut product) = (0.0, 1.0);
            for (delta, phi) in deltas.iter().zip(&bu.phi).take(m) {
                product *= phi;
                c += delta / product;
            }
            c * product
        }
    }
}
