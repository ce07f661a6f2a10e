//! Structure classes of generated functions: constant, affine, convex quadratic, general.
//!
//! The runtime uses them to skip re-linearisation where a linearisation is
//! exact (affine dynamics, affine psi_m) and to encode convex quadratics as
//! cones without approximation.

use crate::diff::derivative;
use crate::ir::{Binary, Graph, Id, Node, Unary};
use std::collections::HashMap;
use std::ops::Range;

/// Ordered from most to least special.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Structure {
    Constant,
    Affine,
    ConvexQuadratic,
    General,
}

impl Structure {
    /// The variant's name, as the runtime's `Structure` enum spells it.
    pub fn variant_name(self) -> &'static str {
        match self {
            Structure::Constant => "Constant",
            Structure::Affine => "Affine",
            Structure::ConvexQuadratic => "ConvexQuadratic",
            Structure::General => "General",
        }
    }
}

/// Polynomial degree in `vars`, `None` when not a polynomial.
fn degrees(g: &Graph, roots: &[Id], vars: &Range<u32>) -> HashMap<Id, Option<u32>> {
    let mut deg: HashMap<Id, Option<u32>> = HashMap::new();
    for id in g.reachable(roots) {
        let d = match g.node(id) {
            Node::Const(_) => Some(0),
            Node::Var(v) => Some(u32::from(vars.contains(&v))),
            Node::Unary(Unary::Neg, a) => deg[&a],
            Node::Unary(_, a) => (deg[&a] == Some(0)).then_some(0),
            Node::Binary(op, a, b) => {
                let (da, db) = (deg[&a], deg[&b]);
                match op {
                    Binary::Add | Binary::Sub => da.zip(db).map(|(x, y)| x.max(y)),
                    Binary::Mul => da.zip(db).map(|(x, y)| x + y),
                    Binary::Div => {
                        if db == Some(0) {
                            da
                        } else {
                            None
                        }
                    }
                    _ => (da == Some(0) && db == Some(0)).then_some(0),
                }
            }
            Node::Powi(a, n) => match deg[&a] {
                Some(0) => Some(0),
                Some(d) if n >= 0 => Some(d * n as u32),
                _ => None,
            },
        };
        deg.insert(id, d);
    }
    deg
}

/// Classifies the scalar functions `roots` jointly in the variables `vars`
/// (other variables are constants). A quadratic counts as convex only when its
/// Hessian is a numeric positive semidefinite matrix for every root.
pub fn classify(g: &mut Graph, roots: &[Id], vars: Range<u32>) -> Structure {
    let deg = degrees(g, roots, &vars);
    let worst = roots.iter().map(|r| deg[r]).try_fold(0, |acc, d| d.map(|d| acc.max(d)));
    match worst {
        Some(0) => Structure::Constant,
        Some(1) => Structure::Affine,
        Some(2) if roots.iter().all(|&r| hessian_is_numeric_psd(g, r, vars.clone())) => Structure::ConvexQuadratic,
        _ => Structure::General,
    }
}

fn hessian_is_numeric_psd(g: &mut Graph, root: Id, vars: Range<u32>) -> bool {
    let n = vars.len();
    let mut h = vec![0.0; n * n];
    for (i, vi) in vars.clone().enumerate() {
        let gi = derivative(g, &[root], vi)[0];
        for (j, vj) in vars.clone().enumerate() {
            let hij = derivative(g, &[gi], vj)[0];
            match g.as_const(hij) {
                Some(c) => h[i * n + j] = c,
                None => return false,
            }
        }
    }
    is_psd(&h, n)
}

/// Positive semidefiniteness by Cholesky of a slightly shifted matrix.
fn is_psd(h: &[f64], n: usize) -> bool {
    let scale = h.iter().fold(0.0_f64, |m, v| m.max(v.abs())).max(1.0);
    let mut l = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..=i {
            let mut s = h[i * n + j] + if i == j { 1e-10 * scale } else { 0.0 };
            for k in 0..j {
                s -= l[i * n + k] * l[j * n + k];
            }
            if i == j {
                if s <= 0.0 {
                    return false;
                }
                l[i * n + i] = s.sqrt();
            } else {
                l[i * n + j] = s / l[j * n + j];
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classes_of_simple_functions() {
        let mut g = Graph::new();
        let (x, y, p) = (g.var(0), g.var(1), g.var(2));
        let c = g.unary(Unary::Sin, p);
        assert_eq!(classify(&mut g, &[c], 0..2), Structure::Constant);
        let a = g.mul(p, x);
        let a = g.add(a, y);
        assert_eq!(classify(&mut g, &[a], 0..2), Structure::Affine);
        let x2 = g.powi(x, 2);
        let y2 = g.powi(y, 2);
        let q = g.add(x2, y2);
        assert_eq!(classify(&mut g, &[q], 0..2), Structure::ConvexQuadratic);
        let nq = g.sub(x2, y2);
        assert_eq!(classify(&mut g, &[nq], 0..2), Structure::General);
        let pq = g.mul(p, x2);
        assert_eq!(classify(&mut g, &[pq], 0..2), Structure::General);
        let cubic = g.powi(x, 3);
        assert_eq!(classify(&mut g, &[cubic], 0..2), Structure::General);
    }
}
