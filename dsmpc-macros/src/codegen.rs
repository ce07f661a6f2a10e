//! Straight-line Rust from the expression graph.
//!
//! Every interior node reachable from the outputs becomes one `let` binding,
//! in id order (a topological order), so each shared subexpression is
//! computed once: common-subexpression elimination comes from hash-consing.

use crate::ir::{Binary, Graph, Id, Node, Unary};
use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::{format_ident, quote};

/// Code that computes some outputs: `body` binds locals, `outputs[i]` is an
/// expression (a local or a leaf) holding output `i`.
pub struct Block {
    pub body: TokenStream,
    pub outputs: Vec<TokenStream>,
    /// Number of `let` bindings emitted (a measure of generated code size).
    pub bindings: usize,
}

/// Generates code for `outputs`; `var(v)` gives the expression of `Var(v)`.
pub fn emit(g: &Graph, outputs: &[Id], var: &dyn Fn(u32) -> TokenStream) -> Block {
    let mut body = TokenStream::new();
    let mut bindings = 0;
    for id in g.reachable(outputs) {
        if is_leaf(g, id) {
            continue;
        }
        let name = local(id);
        let value = node_expr(g, id, var);
        body.extend(quote! { let #name: f64 = #value; });
        bindings += 1;
    }
    let outputs = outputs.iter().map(|&id| operand(g, id, var)).collect();
    Block {
        body,
        outputs,
        bindings,
    }
}

fn is_leaf(g: &Graph, id: Id) -> bool {
    matches!(g.node(id), Node::Const(_) | Node::Var(_))
}

fn local(id: Id) -> Ident {
    format_ident!("__w{}", id.0)
}

/// How a node is referred to by its parents: leaves inline, others by local.
fn operand(g: &Graph, id: Id, var: &dyn Fn(u32) -> TokenStream) -> TokenStream {
    match g.node(id) {
        Node::Const(bits) => float_literal(f64::from_bits(bits)),
        Node::Var(v) => var(v),
        _ => {
            let name = local(id);
            quote!(#name)
        }
    }
}

pub fn float_literal(v: f64) -> TokenStream {
    if v.is_nan() {
        quote!(f64::NAN)
    } else if v.is_infinite() {
        if v > 0.0 {
            quote!(f64::INFINITY)
        } else {
            quote!(f64::NEG_INFINITY)
        }
    } else {
        let lit = Literal::f64_suffixed(v);
        // A negative literal must be parenthesised to be an operand of `.powi` etc.
        if v < 0.0 {
            quote!((#lit))
        } else {
            quote!(#lit)
        }
    }
}

fn node_expr(g: &Graph, id: Id, var: &dyn Fn(u32) -> TokenStream) -> TokenStream {
    let op = |id: Id| operand(g, id, var);
    match g.node(id) {
        Node::Const(_) | Node::Var(_) => op(id),
        Node::Unary(u, a) => {
            let a = op(a);
            let method = |name: &str| {
                let m = Ident::new(name, Span::call_site());
                quote!(f64::#m(#a))
            };
            match u {
                Unary::Neg => quote!(-#a),
                Unary::Sqrt => method("sqrt"),
                Unary::Sin => method("sin"),
                Unary::Cos => method("cos"),
                Unary::Tan => method("tan"),
                Unary::Exp => method("exp"),
                Unary::Ln => method("ln"),
                Unary::Tanh => method("tanh"),
                Unary::Abs => method("abs"),
                Unary::Signum => {
                    quote!(if #a > 0.0 { 1.0 } else if #a < 0.0 { -1.0 } else { 0.0 })
                }
            }
        }
        Node::Binary(b, x, y) => {
            let (x, y) = (op(x), op(y));
            match b {
                Binary::Add => quote!(#x + #y),
                Binary::Sub => quote!(#x - #y),
                Binary::Mul => quote!(#x * #y),
                Binary::Div => quote!(#x / #y),
                Binary::Powf => quote!(f64::powf(#x, #y)),
                Binary::Atan2 => quote!(f64::atan2(#x, #y)),
                Binary::Min => quote!(f64::min(#x, #y)),
                Binary::Max => quote!(f64::max(#x, #y)),
            }
        }
        Node::Powi(a, n) => {
            let a = op(a);
            match n {
                2 => quote!(#a * #a),
                -1 => quote!(1.0 / #a),
                _ => {
                    let n = Literal::i32_unsuffixed(n);
                    quote!(f64::powi(#a, #n))
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shared_subexpression_is_bound_once() {
        let mut g = Graph::new();
        let (x, y) = (g.var(0), g.var(1));
        let s = g.add(x, y);
        let a = g.unary(Unary::Sin, s);
        let b = g.unary(Unary::Cos, s);
        let block = emit(&g, &[a, b], &|v| {
            let n = format_ident!("v{}", v);
            quote!(#n)
        });
        let expected = quote! {
            let __w2: f64 = v0 + v1;
            let __w3: f64 = f64::sin(__w2);
            let __w4: f64 = f64::cos(__w2);
        };
        assert_eq!(block.body.to_string(), expected.to_string());
        assert_eq!(block.bindings, 3);
    }
}
