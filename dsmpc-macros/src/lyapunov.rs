//! `#[lyapunov]`: v(y, p) with its gradient and Hessian, for the DCLF terminal cone.
//!
//! y is a state-sized vector (y_ij = x_i - x_j - d_ij). The runtime encodes
//! v(y) <= bound exactly as a second-order cone, which needs v to be a convex
//! quadratic with a numeric Hessian; anything else is a compile error here
//! rather than a surprise at run time.

use crate::ast::Module;
use crate::barrier::lower_state_function;
use crate::codegen::emit;
use crate::diff::jacobian;
use crate::errors::Errors;
use crate::expand_model::{params_impl, with_errors, with_items};
use crate::ir::Id;
use crate::model::ModelSpec;
use crate::structure::{classify, Structure};
use proc_macro2::{Ident, Span, TokenStream};
use quote::quote;

pub fn expand(model: &mut ModelSpec, module: &Module) -> TokenStream {
    let mut errors = Errors::new();
    let first_param = model.next_var();
    let lowered = lower_state_function(model, module, "v", "a Lyapunov function", &mut errors);
    if let Some((v, tail)) = lowered.as_ref().filter(|_| errors.is_empty()) {
        let nx = model.nx() as u32;
        let class = classify(&mut model.graph, &[*v], 0..nx);
        if class != Structure::ConvexQuadratic {
            let found = match hessian_params(model, module, *v, first_param) {
                params if params.is_empty() => describe(class).to_string(),
                params => format!(
                    "its Hessian depends on the parameter{} {}; it must be numeric",
                    if params.len() == 1 { "" } else { "s" },
                    params.join(", ")
                ),
            };
            errors.at(
                tail,
                format!(
                    "Lyapunov function `{}` must be a convex quadratic in the state with a numeric Hessian \
                     (the DCLF terminal constraint is encoded exactly as a second-order cone); found: {found}",
                    module.name,
                ),
            );
        }
    }
    match (lowered, errors.finish(())) {
        (Some((v, _)), Ok(())) => generate(model, module, v),
        (_, result) => with_errors(result.err(), module, TokenStream::new()),
    }
}

/// The parameters (`p.w`) that v's Hessian in the state depends on.
fn hessian_params(model: &mut ModelSpec, module: &Module, v: Id, first_param: u32) -> Vec<String> {
    let nx = model.nx() as u32;
    let grad: Vec<Id> = jacobian(&mut model.graph, &[v], 0..nx).remove(0);
    let hess: Vec<Id> = jacobian(&mut model.graph, &grad, 0..nx).concat();
    (module.params.fields.iter().enumerate())
        .filter(|&(k, _)| {
            let var = first_param + k as u32;
            model.graph.depends_on(&hess, var..var + 1)
        })
        .map(|(_, name)| format!("`{name}`"))
        .collect()
}

fn describe(class: Structure) -> &'static str {
    match class {
        Structure::Constant => "a constant",
        Structure::Affine => "an affine function (unbounded below)",
        Structure::ConvexQuadratic => "a convex quadratic",
        Structure::General => "not a quadratic with a constant positive semidefinite Hessian",
    }
}

fn generate(model: &mut ModelSpec, module: &Module, v: Id) -> TokenStream {
    let nx = model.nx();
    let nl = module.params.fields.len();
    let first = model.next_var();
    let g = &mut model.graph;
    let grad: Vec<Id> = jacobian(g, &[v], 0..nx as u32).remove(0);
    let hess = jacobian(g, &grad, 0..nx as u32);
    let mut outputs = vec![v];
    outputs.extend(&grad);
    // Column-major; the Hessian is symmetric, so this is also row-major.
    outputs.extend((0..nx).flat_map(|j| hess.iter().map(move |row| row[j])));
    let var = |i: u32| -> TokenStream {
        if i >= first {
            let p = Ident::new("p", Span::call_site());
            let k = (i - first) as usize;
            quote!(#p[#k])
        } else {
            // y is laid out as the model's state.
            let y = Ident::new("y", Span::call_site());
            let k = i as usize;
            quote!(#y[#k])
        }
    };
    let value_block = emit(&model.graph, &[v], &var);
    let block = emit(&model.graph, &outputs, &var);
    let generated_lets = value_block.bindings + block.bindings;
    let (value_body, value_out) = (&value_block.body, &value_block.outputs[0]);
    let body = &block.body;
    let v_out = &block.outputs[0];
    let g_out = &block.outputs[1..=nx];
    let h_out = &block.outputs[1 + nx..];
    let (i_g, i_h) = (0..nx, 0..nx * nx);

    let name = module.name.to_string();
    let model_name = model.name.to_string();
    let model_id = model.id;
    let param_names = module.params.names();
    let rt = quote!(::dsmpc);
    let na = quote!(::dsmpc::__private::nalgebra);
    let doc = format!("The generated Lyapunov function `{name}` on the states of model `{model_name}`.");
    let params = params_impl(&module.params, module.params_declared);

    let generated = quote! {
        #[doc = #doc]
        #[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
        pub struct Lyapunov;

        #[allow(clippy::all, clippy::pedantic, unused_parens, unused_variables)]
        impl Lyapunov {
            pub const NAME: &'static str = #name;
            pub const MODEL_NAME: &'static str = #model_name;
            /// The identity of the model declaration (its `Model::ID`).
            pub const MODEL_ID: u64 = #model_id;
            pub const NP: usize = #nl;
            pub const PARAM_NAMES: [&'static str; #nl] = [#(#param_names),*];
            /// Always `ConvexQuadratic`: the macro rejects anything else.
            pub const STRUCTURE: #rt::Structure = #rt::Structure::ConvexQuadratic;
            /// Number of `let` bindings in the generated straight-line code.
            pub const GENERATED_LETS: usize = #generated_lets;

            /// v(y).
            #[inline]
            pub fn value_into(y: &[f64], p: &[f64]) -> f64 {
                assert!(y.len() == #nx && p.len() == #nl, "dimension mismatch");
                #value_body
                #value_out
            }

            /// v(y), its gradient and its Hessian (nx x nx).
            #[inline]
            pub fn derivatives_into(y: &[f64], p: &[f64], grad: &mut [f64], hess: &mut [f64]) -> f64 {
                assert!(y.len() == #nx && p.len() == #nl && grad.len() == #nx && hess.len() == #nx * #nx, "dimension mismatch");
                #body
                #( grad[#i_g] = #g_out; )*
                #( hess[#i_h] = #h_out; )*
                #v_out
            }

            /// (v, grad v, Hess v) at y.
            pub fn derivatives(y: &#na::SVector<f64, #nx>, p: &Params) -> (f64, #na::SVector<f64, #nx>, #na::SMatrix<f64, #nx, #nx>) {
                let mut grad = #na::SVector::<f64, #nx>::zeros();
                let mut hess = #na::SMatrix::<f64, #nx, #nx>::zeros();
                let v = Self::derivatives_into(y.as_slice(), &p.to_array(), grad.as_mut_slice(), hess.as_mut_slice());
                (v, grad, hess)
            }
        }

        impl #rt::LyapunovFunction for Lyapunov {
            fn name(&self) -> &'static str { Self::NAME }
            fn model_name(&self) -> &'static str { Self::MODEL_NAME }
            fn model_id(&self) -> u64 { Self::MODEL_ID }
            fn param_names(&self) -> &'static [&'static str] { &Self::PARAM_NAMES }
            fn value(&self, y: &[f64], p: &[f64]) -> f64 { Self::value_into(y, p) }
            fn derivatives(&self, y: &[f64], p: &[f64], grad: &mut [f64], hess: &mut [f64]) -> f64 {
                Self::derivatives_into(y, p, grad, hess)
            }
        }

        #params
    };
    with_items(&module.item, generated)
}
