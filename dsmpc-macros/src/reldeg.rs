//! Discrete-time relative degree (`docs/method.md#relative-degree`).
//!
//! m is the first l + 1 for which d/du [h o fbar^l o f(x, u)] is not
//! identically zero, with fbar = f(., 0); searched up to the state dimension.
//! "Identically zero" is structural: the simplified derivative is the constant 0.

use crate::diff::derivative;
use crate::ir::{Graph, Id};
use std::ops::Range;

/// Replaces the state variables `0..f.len()` by `f` in `roots`.
pub fn compose(g: &mut Graph, roots: &[Id], f: &[Id]) -> Vec<Id> {
    let map: Vec<Option<Id>> = f.iter().copied().map(Some).collect();
    g.substitute(roots, &map)
}

/// The relative degree of `h`, or `None` if u never reaches it within `f.len()` steps.
pub fn relative_degree(g: &mut Graph, h: Id, f: &[Id], fbar: &[Id], inputs: Range<u32>) -> Option<usize> {
    let mut h_l = h; // h o fbar^l
    for l in 0..f.len() {
        let through_f = compose(g, &[h_l], f)[0];
        let reaches = inputs.clone().any(|u| {
            let d = derivative(g, &[through_f], u)[0];
            !g.is_zero(d)
        });
        if reaches {
            return Some(l + 1);
        }
        h_l = compose(g, &[h_l], fbar)[0];
    }
    None
}

/// The psi chain (`docs/method.md#psi-chain`) psi_0..psi_m, with class-K gains `Var(phi_first + l - 1)`:
/// psi_l = psi_{l-1} o fbar - (1 - phi_l) psi_{l-1} for l < m (input-free), and
/// psi_m = psi_{m-1} o f - (1 - phi_m) psi_{m-1}.
pub fn psi_chain(g: &mut Graph, h: Id, f: &[Id], fbar: &[Id], m: usize, phi_first: u32) -> Vec<Id> {
    let one = g.constant(1.0);
    let mut chain = vec![h];
    for l in 1..=m {
        let prev = chain[l - 1];
        let map = if l < m { fbar } else { f };
        let next = compose(g, &[prev], map)[0];
        let phi = g.var(phi_first + l as u32 - 1);
        let decay = g.sub(one, phi);
        let kept = g.mul(decay, prev);
        chain.push(g.sub(next, kept));
    }
    chain
}
