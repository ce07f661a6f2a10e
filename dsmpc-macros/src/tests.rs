//! Engine tests: simplification keeps values, derivatives match central
//! differences, relative degrees and psi chains of declarations parsed here.

use crate::ast::Module;
use crate::diff::derivative;
use crate::errors::Errors;
use crate::ir::{Binary, Graph, Id, Unary};
use crate::model::ModelSpec;
use crate::reldeg::{compose, psi_chain, relative_degree};
use proptest::prelude::*;

/// An expression tree evaluated without any simplification: the reference.
#[derive(Clone, Debug)]
enum Tree {
    Const(f64),
    Var(u32),
    Unary(Unary, Box<Tree>),
    Binary(Binary, Box<Tree>, Box<Tree>),
    Powi(Box<Tree>, i32),
}

impl Tree {
    fn eval(&self, vars: &[f64]) -> f64 {
        let value = match self {
            Tree::Const(c) => *c,
            Tree::Var(v) => vars[*v as usize],
            Tree::Unary(op, a) => op.apply(a.eval(vars)),
            Tree::Binary(op, a, b) => op.apply(a.eval(vars), b.eval(vars)),
            Tree::Powi(a, n) => a.eval(vars).powi(*n),
        };
        // The graph folds constant subtrees and keeps one node for 0.0 and
        // -0.0 (`Graph::constant`): so does the reference.
        if value == 0.0 && self.is_constant() {
            0.0
        } else {
            value
        }
    }

    fn is_constant(&self) -> bool {
        match self {
            Tree::Const(_) => true,
            Tree::Var(_) => false,
            Tree::Unary(_, a) | Tree::Powi(a, _) => a.is_constant(),
            Tree::Binary(_, a, b) => a.is_constant() && b.is_constant(),
        }
    }

    fn build(&self, g: &mut Graph) -> Id {
        match self {
            Tree::Const(c) => g.constant(*c),
            Tree::Var(v) => g.var(*v),
            Tree::Unary(op, a) => {
                let a = a.build(g);
                g.unary(*op, a)
            }
            Tree::Binary(op, a, b) => {
                let (a, b) = (a.build(g), b.build(g));
                g.binary(*op, a, b)
            }
            Tree::Powi(a, n) => {
                let a = a.build(g);
                g.powi(a, *n)
            }
        }
    }
}

const NVARS: u32 = 3;

/// Random smooth expressions whose values stay finite near the sample points.
fn tree() -> impl Strategy<Value = Tree> {
    let leaf = prop_oneof![
        prop_oneof![Just(0.0), Just(1.0), Just(-1.0), -2.0..2.0f64].prop_map(Tree::Const),
        (0..NVARS).prop_map(Tree::Var),
    ];
    leaf.prop_recursive(5, 40, 2, |inner| {
        prop_oneof![
            (
                prop_oneof![Just(Unary::Neg), Just(Unary::Sin), Just(Unary::Cos), Just(Unary::Tanh)],
                inner.clone()
            )
                .prop_map(|(op, a)| Tree::Unary(op, Box::new(a))),
            // exp, sqrt, ln of bounded positive arguments.
            inner
                .clone()
                .prop_map(|a| Tree::Unary(Unary::Exp, Box::new(Tree::Unary(Unary::Sin, Box::new(a))))),
            inner.clone().prop_map(|a| {
                let positive = Tree::Binary(
                    Binary::Add,
                    Box::new(Tree::Const(1.5)),
                    Box::new(Tree::Unary(Unary::Cos, Box::new(a))),
                );
                Tree::Unary(Unary::Sqrt, Box::new(positive))
            }),
            inner.clone().prop_map(|a| {
                let positive = Tree::Binary(
                    Binary::Add,
                    Box::new(Tree::Const(2.0)),
                    Box::new(Tree::Unary(Unary::Sin, Box::new(a))),
                );
                Tree::Unary(Unary::Ln, Box::new(positive))
            }),
            (
                prop_oneof![Just(Binary::Add), Just(Binary::Sub), Just(Binary::Mul)],
                inner.clone(),
                inner.clone()
            )
                .prop_map(|(op, a, b)| Tree::Binary(op, Box::new(a), Box::new(b))),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| {
                let den = Tree::Binary(
                    Binary::Add,
                    Box::new(Tree::Const(2.0)),
                    Box::new(Tree::Unary(Unary::Sin, Box::new(b))),
                );
                Tree::Binary(Binary::Div, Box::new(a), Box::new(den))
            }),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| {
                let x = Tree::Binary(
                    Binary::Add,
                    Box::new(Tree::Const(3.0)),
                    Box::new(Tree::Unary(Unary::Cos, Box::new(b))),
                );
                Tree::Binary(Binary::Atan2, Box::new(a), Box::new(x))
            }),
            (inner.clone(), -3..4i32).prop_map(|(a, n)| Tree::Powi(Box::new(Tree::Unary(Unary::Tanh, Box::new(a))), n)),
            (inner, 1..4i32).prop_map(|(a, n)| Tree::Powi(Box::new(a), n)),
        ]
    })
}

fn point() -> impl Strategy<Value = Vec<f64>> {
    proptest::collection::vec(-1.5..1.5f64, NVARS as usize)
}

fn close(a: f64, b: f64, rel: f64, abs: f64) -> bool {
    a == b || (a.is_nan() && b.is_nan()) || (a - b).abs() <= abs + rel * a.abs().max(b.abs())
}

proptest! {
    #[test]
    fn simplification_preserves_values(t in tree(), x in point()) {
        let mut g = Graph::new();
        let id = t.build(&mut g);
        let expected = t.eval(&x);
        let got = g.eval(&[id], &x)[0];
        // Identities such as (a^-3)^3 = a are exact, the reference's
        // rounding is not: allow for it, amplified by what follows. At a
        // pole (tanh(0)^-1 is infinite) identities such as 0 a = 0 part
        // from IEEE arithmetic (0 inf is NaN): only finite values compare.
        if expected.is_finite() {
            prop_assert!(close(got, expected, 1e-9, 1e-9), "got {got}, expected {expected} for {t:?}");
        }
    }

    #[test]
    fn derivatives_match_central_differences(t in tree(), x in point(), var in 0..NVARS) {
        let mut g = Graph::new();
        let id = t.build(&mut g);
        let d = derivative(&mut g, &[id], var)[0];
        let exact = g.eval(&[d], &x)[0];
        let central = |h: f64| {
            let (mut lo, mut hi) = (x.clone(), x.clone());
            lo[var as usize] -= h;
            hi[var as usize] += h;
            (t.eval(&hi) - t.eval(&lo)) / (2.0 * h)
        };
        let (fd, coarse) = (central(1e-6), central(2e-6));
        // Only where the difference quotient itself has converged: near
        // singular points (1 / tanh(x) at 0) it says nothing about the
        // derivative; and only where its rounding error eps |f| / h is below
        // the tolerance (|f| ~ 1e7 near such points quantises it to 1e-3).
        let rounding = f64::EPSILON * t.eval(&x).abs() / 1e-6;
        prop_assume!(fd.is_finite() && exact.is_finite() && close(fd, coarse, 1e-7, 1e-7) && rounding < 1e-7);
        prop_assert!(close(exact, fd, 1e-5, 1e-6), "exact {exact}, finite difference {fd} for {t:?}");
    }
}

#[test]
fn nonsmooth_derivatives_pick_the_active_branch() {
    let mut g = Graph::new();
    let (x, y) = (g.var(0), g.var(1));
    let m = g.binary(Binary::Min, x, y);
    let dm = derivative(&mut g, &[m], 0)[0];
    assert_eq!(g.eval(&[dm], &[1.0, 2.0])[0], 1.0);
    assert_eq!(g.eval(&[dm], &[3.0, 2.0])[0], 0.0);
    let a = g.unary(Unary::Abs, x);
    let da = derivative(&mut g, &[a], 0)[0];
    assert_eq!(g.eval(&[da], &[-2.0, 0.0])[0], -1.0);
}

/// Parses a model declaration written as Rust tokens.
pub fn model(tokens: proc_macro2::TokenStream) -> ModelSpec {
    let mut errors = Errors::new();
    let module = Module::from_syn(syn::parse2(tokens).unwrap(), &mut errors).unwrap();
    let spec = ModelSpec::from_module(&module, &[], &mut errors);
    assert!(errors.is_empty(), "declaration has errors");
    spec.unwrap()
}

/// The paper's vehicle (`docs/method.md#paper-vehicle`) as a declaration.
fn paper_vehicle_tokens() -> proc_macro2::TokenStream {
    quote::quote! {
        mod paper_vehicle {
            pub struct State { pub px: f64, pub py: f64, pub vx: f64, pub vy: f64 }
            pub struct Input { pub ux: f64, pub uy: f64 }
            pub struct Params { pub delta: f64, pub a: f64 }
            pub fn step(x: &State, u: &Input, p: &Params) -> State {
                State {
                    px: x.px + p.delta * x.vx,
                    py: x.py + p.delta * x.vy,
                    vx: x.vx + p.delta * (p.a * x.vx.powi(3) + u.ux),
                    vy: x.vy + p.delta * (p.a * x.vy.powi(3) + u.uy),
                }
            }
        }
    }
}

fn paper_vehicle() -> ModelSpec {
    model(paper_vehicle_tokens())
}

#[test]
fn relative_degree_of_position_and_velocity_barriers() {
    let mut m = paper_vehicle();
    let (f, fbar, u) = (m.f.clone(), m.fbar.clone(), m.inputs());
    let px = m.graph.var(0);
    assert_eq!(relative_degree(&mut m.graph, px, &f, &fbar, u.clone()), Some(2));
    let vy = m.graph.var(3);
    assert_eq!(relative_degree(&mut m.graph, vy, &f, &fbar, u.clone()), Some(1));
    let delta = m.graph.var(6); // a parameter: no state, no relative degree
    assert_eq!(relative_degree(&mut m.graph, delta, &f, &fbar, u), None);
}

#[test]
fn psi_levels_below_m_are_input_free_and_match_the_recursion() {
    let mut m = paper_vehicle();
    let (f, fbar, inputs) = (m.f.clone(), m.fbar.clone(), m.inputs());
    let g = &mut m.graph;
    let (px, py) = (g.var(0), g.var(1));
    let px2 = g.powi(px, 2);
    let py2 = g.powi(py, 2);
    let h = g.add(px2, py2);
    let phi_first = 6;
    let chain = psi_chain(g, h, &f, &fbar, 2, phi_first);
    // psi_0 and psi_1 do not depend on u; psi_1 through f has zero u-derivative.
    assert!(!g.depends_on(&chain[..2], inputs.clone()));
    let psi0_f = compose(g, &[chain[0]], &f)[0];
    for u in inputs.clone() {
        let d = derivative(g, &[psi0_f], u)[0];
        assert!(g.is_zero(d));
    }
    assert!(g.depends_on(&chain[2..], inputs));
    // Numerically: psi_2(x, u) = psi_1(f(x, u)) - (1 - phi_2) psi_1(x).
    let vars = [0.3, -0.7, 0.5, -0.2, 0.1, -3.0, 0.4, 0.8];
    let psi1_f = compose(g, &[chain[1]], &f)[0];
    let v = g.eval(&[chain[1], chain[2], psi1_f], &vars);
    approx::assert_relative_eq!(v[1], v[2] - (1.0 - vars[7]) * v[0], epsilon = 1e-14);
}

/// Prints expansion time and generated size for the deepest chains.
/// `cargo test -p dsmpc-macros --release -- --ignored --nocapture expansion_report`
#[test]
#[ignore = "a report, not a check"]
fn expansion_report() {
    for (name, decl, m) in [
        ("paper_vehicle (4 states, m = 2)", paper_vehicle_tokens(), 2usize),
        (
            "6-state nonlinear jerk chain (m = 3)",
            quote::quote!(
                mod b {
                    pub struct State {
                        pub px: f64,
                        pub py: f64,
                        pub vx: f64,
                        pub vy: f64,
                        pub ax: f64,
                        pub ay: f64,
                    }
                    pub struct Input {
                        pub jx: f64,
                        pub jy: f64,
                    }
                    pub struct Params {
                        pub d: f64,
                        pub c: f64,
                    }
                    pub fn step(x: &State, u: &Input, p: &Params) -> State {
                        State {
                            px: x.px + p.d * x.vx * x.vy.cos(),
                            py: x.py + p.d * x.vy * x.vx.sin(),
                            vx: x.vx + p.d * (x.ax - p.c * x.vx.powi(3)),
                            vy: x.vy + p.d * (x.ay - p.c * x.vy.powi(3)),
                            ax: x.ax + p.d * (u.jx + (x.ax * x.ay).tanh()),
                            ay: x.ay + p.d * (u.jy - x.ax.exp() * 0.01),
                        }
                    }
                }
            ),
            3,
        ),
    ] {
        let start = std::time::Instant::now();
        let mut spec = model(decl);
        let (f, fbar, u) = (spec.f.clone(), spec.fbar.clone(), spec.inputs());
        let g = &mut spec.graph;
        let (px, py) = (g.var(0), g.var(1));
        let px2 = g.powi(px, 2);
        let py2 = g.powi(py, 2);
        let h = g.add(px2, py2);
        assert_eq!(relative_degree(g, h, &f, &fbar, u.clone()), Some(m));
        let first = spec.next_var() + 3;
        let chain = psi_chain(&mut spec.graph, h, &f, &fbar, m, first);
        let grad = crate::diff::jacobian(&mut spec.graph, &[chain[m]], 0..u.end).remove(0);
        let mut outputs = chain.clone();
        outputs.extend(grad);
        let block = crate::codegen::emit(&spec.graph, &outputs, &|v| quote::quote!(v[#v]));
        let elapsed = start.elapsed();
        println!(
            "{name}: expansion {:.2} ms, graph {} nodes, psi chain + gradient {} lets, {} bytes of code",
            elapsed.as_secs_f64() * 1e3,
            spec.graph.len(),
            block.bindings,
            block.body.to_string().len()
        );
    }
}

/// Malformed declarations give errors, never a panic of the macro.
#[test]
fn malformed_declarations_never_panic() {
    // A model module with valid `State { x }` and `Input { u }` around `items`.
    let with_records = |items: proc_macro2::TokenStream| quote::quote!(mod m { pub struct State { pub x: f64 } pub struct Input { pub u: f64 } #items });
    let models: Vec<proc_macro2::TokenStream> = vec![
        quote::quote!(
            mod m {}
        ),
        quote::quote!(
            mod m {
                pub struct State;
            }
        ),
        quote::quote!(
            mod m {
                pub struct State(f64);
                pub struct Input {
                    pub u: f64,
                }
            }
        ),
        with_records(quote::quote! {
                pub fn step() -> State {
                    State { x: 1.0 }
                }
        }),
        with_records(quote::quote! {
                pub fn step(x: &State, u: &Input) -> State {}
        }),
        with_records(quote::quote! {
                pub fn step(x: &State, u: &Input) -> State {
                    x
                }
        }),
        with_records(quote::quote! {
                pub fn step(self, u: &Input) -> State {
                    State { x: 0.0 }
                }
        }),
        with_records(quote::quote! {
                pub fn step((a, b): (f64, f64)) -> State {
                    State { x: a }
                }
        }),
        with_records(quote::quote! {
                pub fn step(x: State) -> State {
                    State { x: x.x }
                }
        }),
        with_records(quote::quote! {
                pub fn step(x: &State, u: &Input) -> State {
                    State {
                        x: x.x.powi(99999999999),
                    }
                }
        }),
        with_records(quote::quote! {
                pub fn step(x: &State, u: &Input) -> State {
                    State { x: 1e999 }
                }
        }),
        with_records(quote::quote! {
                pub fn step(x: &State, u: &Input) -> State {
                    State { x: x.x.atan2() }
                }
        }),
        quote::quote!(mod m { pub struct State { pub x: f64 } pub struct Input { pub u: f64 } pub fn step(x: &State, u: &Input) -> State { let = 3.0; State { x: 1.0 } } }),
        with_records(quote::quote! {
                pub fn step(x: &State, u: &Input) -> State {
                    State { x: x.x, ..*x }
                }
        }),
        with_records(quote::quote! {
                pub fn step(x: &State, u: &Input) -> State {
                    State { 0: 1.0 }
                }
        }),
        with_records(quote::quote! {
                pub fn step(x: &State, u: &Input) -> State {
                    State { x: u.u / 0.0 }
                }
        }),
        with_records(quote::quote! {
                pub fn step(x: &State, u: &Input) -> State {
                    State { x: -(-(-x.x)) % 2.0 }
                }
        }),
        with_records(quote::quote! {
                pub fn step(x: &State, u: &Input) -> State {
                    State { x: x.y.z }
                }
        }),
        with_records(quote::quote! {
                pub fn step(x: &State, u: &Input) -> State {
                    State {
                        x: f64::hypot(x.x, 1.0),
                    }
                }
        }),
    ];
    for tokens in models {
        // Tokens that are not a module at all are rejected by syn before the macro runs.
        let Ok(item) = syn::parse2::<syn::ItemMod>(tokens.clone()) else {
            continue;
        };
        let outcome =
            std::panic::catch_unwind(|| crate::expand_model::expand(item, crate::roles::Position(Vec::new()), 0));
        assert!(outcome.is_ok(), "panicked on {tokens}");
    }
    let model = quote::quote!(
        mod m {
            pub struct State {
                pub x: f64,
                pub v: f64,
            }
            pub struct Input {
                pub u: f64,
            }
            pub fn step(s: &State, i: &Input) -> State {
                State {
                    x: s.x + 0.1 * s.v,
                    v: s.v + 0.1 * i.u,
                }
            }
        }
    );
    let declarations = [
        quote::quote!(barrier (m) [] { { #model } [x, v] } { mod b {} }),
        quote::quote!(barrier (m) [] { { #model } [x, v] } { mod b { pub fn h() -> f64 { 1.0 } } }),
        quote::quote!(barrier (m) [] { { #model } [x, v] } { mod b { pub fn h(x: &State) -> f64 { x.q } } }),
        quote::quote!(barrier (m) [] { { #model } [x, v] } { mod b { pub fn h(x: &State) -> f64 { 1.0 } } }),
        quote::quote!(barrier (m) [] { { #model } [x, v] } { mod b { pub struct Params { pub r: u8 } pub fn h(x: &State, p: &Params) -> f64 { x.x - p.r } } }),
        quote::quote!(lyapunov (m) [] { { #model } [x, v] } { mod l { pub fn v(y: &State) -> f64 { y.x.sin() } } }),
        quote::quote!(lyapunov (m) [] { { #model } [x, v] } { mod l { pub fn v(y: &State) -> f64 { 0.0 } } }),
        quote::quote!(lyapunov (m) [] { { #model } [x, v] } { mod l { pub fn v(y: &State, u: &Input) -> f64 { y.x * y.x } } }),
        quote::quote!(barrier (m) [] { { mod broken } [] } { mod b {} }),
        quote::quote!(barrier (m) [] { } { mod b { pub fn h(x: &State) -> f64 { x.q } } }),
        quote::quote!(barrier),
        quote::quote!(),
    ];
    for tokens in declarations {
        let outcome = std::panic::catch_unwind(|| crate::with_model::expand(tokens.clone()));
        assert!(outcome.is_ok(), "panicked on {tokens}");
    }
}

/// The compile errors in an expansion's output, one message each.
fn compile_errors(tokens: &proc_macro2::TokenStream) -> Vec<String> {
    let text = tokens.to_string();
    text.split("compile_error !")
        .skip(1)
        .map(|rest| rest.split('"').nth(1).unwrap_or_default().to_string())
        .collect()
}

fn barrier_errors(h: proc_macro2::TokenStream) -> Vec<String> {
    barrier_errors_with_role(quote::quote!(), h)
}

fn barrier_errors_with_role(role: proc_macro2::TokenStream, h: proc_macro2::TokenStream) -> Vec<String> {
    let tokens = quote::quote!(barrier (m) [#role] { {
        mod m {
            pub struct State { pub x: f64, pub v: f64 }
            pub struct Input { pub u: f64 }
            pub fn step(s: &State, i: &Input) -> State { State { x: s.x + 0.1 * s.v, v: s.v + 0.1 * i.u } }
        }
    } [x, v] } { mod b { #h } });
    compile_errors(&crate::with_model::expand(tokens).unwrap_or_else(syn::Error::into_compile_error))
}

#[test]
fn a_rejected_statement_is_reported_once() {
    let errors = barrier_errors(quote::quote!(
        pub fn h(x: &State) -> f64 {
            for k in 0..2 {}
            x.x
        }
    ));
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert!(errors[0].contains("unsupported statement"), "{errors:?}");
}

#[test]
fn a_rejected_argument_or_binding_is_reported_once() {
    let errors = barrier_errors(quote::quote!(
        pub fn h(x: State) -> f64 {
            x.x * x.x - x.v
        }
    ));
    assert_eq!(errors, vec!["expected a reference, `&State`".to_string()]);
    let errors = barrier_errors(quote::quote!(
        pub fn h(x: &State) -> f64 {
            let d = x.q;
            d * d + d
        }
    ));
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert!(errors[0].contains("`q`"), "{errors:?}");
}

#[test]
fn an_input_the_dynamics_never_read_is_an_error() {
    let item: syn::ItemMod = syn::parse_quote! {
        mod m {
            pub struct State { pub x: f64 }
            pub struct Input { pub u: f64, pub w: f64 }
            pub fn step(s: &State, i: &Input) -> State { State { x: s.x + i.u } }
        }
    };
    let errors = compile_errors(
        &crate::expand_model::expand(item, crate::roles::Position(Vec::new()), 0)
            .unwrap_or_else(syn::Error::into_compile_error),
    );
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert!(errors[0].starts_with("input `w` never appears in `step`"), "{errors:?}");
}

#[test]
fn a_role_names_parameters_of_the_barrier() {
    let h = quote::quote!(
        pub struct Params {
            pub cx: f64,
            pub r: f64,
        }
        pub fn h(x: &State, p: &Params) -> f64 {
            (x.x - p.cx) * (x.x - p.cx) - p.r * p.r
        }
    );
    let errors = barrier_errors_with_role(quote::quote!(circle(center = [cx, cy], radius = r)), h.clone());
    assert_eq!(
        errors,
        vec!["no parameter `cy` (the parameters are: cx, r)".to_string()]
    );
    let errors = barrier_errors_with_role(quote::quote!(circle(center = [cx, cx], radius = r)), h.clone());
    assert_eq!(errors, vec!["`cx` is named twice".to_string()]);
    let errors = barrier_errors_with_role(quote::quote!(circle(center = [cx], radius = r)), h);
    assert_eq!(
        errors,
        vec!["`center` has 1 parameter (cx), but model `m` has 2 position states (x, v)".to_string()]
    );
}

#[test]
fn a_position_names_states_of_the_model() {
    let item: syn::ItemMod = syn::parse_quote! {
        mod m {
            pub struct State { pub x: f64, pub y: f64, pub v: f64 }
            pub struct Input { pub u: f64 }
            pub fn step(s: &State, i: &Input) -> State { State { x: s.x + s.v, y: s.y, v: s.v + i.u } }
        }
    };
    let expand = |position: proc_macro2::TokenStream| {
        let position = syn::parse2(position).unwrap();
        compile_errors(
            &crate::expand_model::expand(item.clone(), position, 0).unwrap_or_else(syn::Error::into_compile_error),
        )
    };
    assert_eq!(expand(quote::quote!(position = [x, y])), Vec::<String>::new());
    assert_eq!(
        expand(quote::quote!(position = [x, z])),
        vec!["no state `z` (the states are: x, y, v)".to_string()]
    );
    assert_eq!(
        expand(quote::quote!(position = [x])),
        vec!["a position has 2 (planar) or 3 (spatial) states".to_string()]
    );
    let unknown = syn::parse2::<crate::roles::Position>(quote::quote!(positions = [x, y]));
    assert!(unknown.is_err_and(|e| e.to_string().starts_with("`#[model]` takes only `position = [..]`")));
}
