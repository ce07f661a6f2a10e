//! Forward-mode symbolic differentiation on the expression graph.
//!
//! One rule per operation (CasADi's `calculus.hpp` idea); derivatives are built
//! with the simplifying constructors, so a derivative that is identically zero
//! by structure comes out as the constant 0 node.

use crate::ir::{Binary, Graph, Id, Node, Unary};
use std::collections::HashMap;

/// d root / d Var(var), for every root, sharing work between roots.
pub fn derivative(g: &mut Graph, roots: &[Id], var: u32) -> Vec<Id> {
    let mut d: HashMap<Id, Id> = HashMap::new();
    let zero = g.constant(0.0);
    for id in g.reachable(roots) {
        let di = match g.node(id) {
            Node::Const(_) => zero,
            Node::Var(v) => g.constant(if v == var { 1.0 } else { 0.0 }),
            Node::Unary(op, a) => {
                let da = d[&a];
                if g.is_zero(da) {
                    zero
                } else {
                    unary_rule(g, op, a, id, da)
                }
            }
            Node::Binary(op, a, b) => {
                let (da, db) = (d[&a], d[&b]);
                if g.is_zero(da) && g.is_zero(db) {
                    zero
                } else {
                    binary_rule(g, op, (a, da), (b, db), id)
                }
            }
            Node::Powi(a, n) => {
                let da = d[&a];
                if g.is_zero(da) {
                    zero
                } else {
                    // n a^(n-1) da
                    let coeff = g.constant(f64::from(n));
                    let p = g.powi(a, n - 1);
                    let t = g.mul(coeff, p);
                    g.mul(t, da)
                }
            }
        };
        d.insert(id, di);
    }
    roots.iter().map(|r| d[r]).collect()
}

/// The derivative of `f = op(a)`, given `da`.
fn unary_rule(g: &mut Graph, op: Unary, a: Id, f: Id, da: Id) -> Id {
    let one = g.constant(1.0);
    let factor = match op {
        Unary::Neg => return g.neg(da),
        Unary::Sqrt => {
            let two = g.constant(2.0);
            let twice = g.mul(two, f);
            return g.div(da, twice);
        }
        Unary::Ln => return g.div(da, a),
        Unary::Sin => g.unary(Unary::Cos, a),
        Unary::Cos => {
            let s = g.unary(Unary::Sin, a);
            g.neg(s)
        }
        Unary::Tan => {
            let f2 = g.powi(f, 2);
            g.add(one, f2)
        }
        Unary::Exp => f,
        Unary::Tanh => {
            let f2 = g.powi(f, 2);
            g.sub(one, f2)
        }
        Unary::Abs => g.unary(Unary::Signum, a),
        // Piecewise constant: zero derivative wherever it exists.
        Unary::Signum => return g.constant(0.0),
    };
    g.mul(factor, da)
}

/// The derivative of `f = op(a, b)`, given `da` and `db`.
fn binary_rule(g: &mut Graph, op: Binary, (a, da): (Id, Id), (b, db): (Id, Id), f: Id) -> Id {
    match op {
        Binary::Add => g.add(da, db),
        Binary::Sub => g.sub(da, db),
        Binary::Mul => {
            let l = g.mul(da, b);
            let r = g.mul(a, db);
            g.add(l, r)
        }
        Binary::Div => {
            // (da - f db) / b
            let fdb = g.mul(f, db);
            let num = g.sub(da, fdb);
            g.div(num, b)
        }
        Binary::Powf => {
            // f (db ln a + b da / a)
            let ln_a = g.unary(Unary::Ln, a);
            let t1 = g.mul(db, ln_a);
            let bda = g.mul(b, da);
            let t2 = g.div(bda, a);
            let s = g.add(t1, t2);
            g.mul(f, s)
        }
        Binary::Atan2 => {
            // atan2(a, b): (b da - a db) / (a^2 + b^2)
            let l = g.mul(b, da);
            let r = g.mul(a, db);
            let num = g.sub(l, r);
            let a2 = g.powi(a, 2);
            let b2 = g.powi(b, 2);
            let den = g.add(a2, b2);
            g.div(num, den)
        }
        Binary::Min | Binary::Max => {
            // (da + db)/2 -+ sign(a - b) (da - db)/2: picks the active branch.
            let half = g.constant(0.5);
            let sum = g.add(da, db);
            let mean = g.mul(half, sum);
            let diff = g.sub(da, db);
            let half_diff = g.mul(half, diff);
            let gap = g.sub(a, b);
            let sign = g.unary(Unary::Signum, gap);
            let switch = g.mul(sign, half_diff);
            if op == Binary::Min {
                g.sub(mean, switch)
            } else {
                g.add(mean, switch)
            }
        }
    }
}

/// The Jacobian d roots / d vars, row-major: `result[i][j] = d roots[i] / d vars[j]`.
pub fn jacobian(g: &mut Graph, roots: &[Id], vars: std::ops::Range<u32>) -> Vec<Vec<Id>> {
    let columns: Vec<Vec<Id>> = vars.map(|v| derivative(g, roots, v)).collect();
    (0..roots.len())
        .map(|i| columns.iter().map(|c| c[i]).collect())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn product_and_chain_rules() {
        let mut g = Graph::new();
        let x = g.var(0);
        let s = g.unary(Unary::Sin, x);
        let f = g.mul(x, s); // x sin x
        let df = derivative(&mut g, &[f], 0)[0];
        let at = 0.7_f64;
        assert_relative_eq!(g.eval(&[df], &[at])[0], at.sin() + at * at.cos(), epsilon = 1e-14);
    }

    #[test]
    fn derivative_of_a_constant_in_var_is_the_zero_node() {
        let mut g = Graph::new();
        let x = g.var(0);
        let e = g.unary(Unary::Exp, x);
        let f = g.mul(e, x);
        let d = derivative(&mut g, &[f], 1)[0];
        assert!(g.is_zero(d));
    }
}
