//! `#[barrier]`: relative degree, psi chain and gradients of h(x, p) for a model.

use crate::ast::{args, Module};
use crate::codegen::emit;
use crate::diff::jacobian;
use crate::errors::Errors;
use crate::expand_model::{model_var, params_impl, with_errors, with_items};
use crate::ir::Id;
use crate::lower::{lower, lower_lets, Scope};
use crate::model::ModelSpec;
use crate::reldeg::{psi_chain, relative_degree};
use crate::roles::Role;
use crate::structure::classify;
use proc_macro2::{Ident, Span, TokenStream};
use quote::{format_ident, quote};
use syn::Path;

/// Rejects `&Input` arguments: barriers and Lyapunov functions depend on states only.
pub fn reject_inputs(f: &syn::ItemFn, what: &str, errors: &mut Errors) {
    for arg in args(f, &mut Errors::new()) {
        if arg.type_name == "Input" {
            errors.at(
                &arg.type_name,
                format!("{what} depends on the state only; it cannot take the input"),
            );
        }
    }
}

/// Lowers the function `name` of a barrier or Lyapunov module with its state
/// argument at the model's states and its `Params` after the model's variables.
pub fn lower_state_function(
    model: &mut ModelSpec,
    module: &Module,
    name: &str,
    what: &str,
    errors: &mut Errors,
) -> Option<(Id, syn::Expr)> {
    let signature = format!("{name}(x: &State, p: &Params) -> f64");
    let f = module.function(name, &signature, errors)?;
    reject_inputs(f, what, errors);
    let mut scope = Scope::default();
    let first = model.next_var();
    model.bind(&mut scope, f, errors, &[("Params", &module.params, first)]);
    let tail = lower_lets(&mut model.graph, &mut scope, &f.block, errors)?;
    let id = lower(&mut model.graph, &scope, tail, errors)?;
    Some((id, tail.clone()))
}

pub fn expand(
    model: &mut ModelSpec,
    position: &[Ident],
    model_path: &Path,
    module: &Module,
    role: Option<Role>,
) -> TokenStream {
    let mut errors = Errors::new();
    let role = Role::value(&role, &module.params, (&model.name, position), &mut errors);
    let lowered = lower_state_function(model, module, "h", "a barrier", &mut errors);
    // After an error in h no relative degree is sought: h is incomplete,
    // and "h depends on no state" would be a false second error.
    let complete = lowered.as_ref().filter(|_| errors.is_empty());
    let degree = complete.and_then(|(h, tail)| {
        let (f, fbar, inputs) = (model.f.clone(), model.fbar.clone(), model.inputs());
        let m = relative_degree(&mut model.graph, *h, &f, &fbar, inputs);
        if m.is_none() {
            errors.at(tail, no_relative_degree(model, module, *h));
        }
        m
    });
    match (lowered, degree, errors.finish(())) {
        (Some((h, _)), Some(m), Ok(())) => generate(model, model_path, module, h, m, role),
        (_, _, result) => with_errors(result.err(), module, TokenStream::new()),
    }
}

fn no_relative_degree(model: &ModelSpec, module: &Module, h: Id) -> String {
    let states: Vec<String> = model
        .state
        .fields
        .iter()
        .enumerate()
        .filter(|&(i, _)| model.graph.depends_on(&[h], i as u32..i as u32 + 1))
        .map(|(_, s)| format!("`{s}`"))
        .collect();
    let inputs: Vec<String> = model.input.fields.iter().map(|s| format!("`{s}`")).collect();
    let depends = if states.is_empty() {
        "h depends on no state, so no input can change it".to_string()
    } else {
        format!(
            "h depends on the states {}, which the inputs never reach",
            states.join(", ")
        )
    };
    format!(
        "barrier `{}` has no discrete-time relative degree up to the state dimension {} of model `{}`: \
         d/du [h o fbar^l o f(x, u)] is identically zero for every input ({}) and l = 0..{}; \
         {depends}",
        module.name,
        model.nx(),
        model.name,
        inputs.join(", "),
        model.nx() - 1,
    )
}

fn generate(
    model: &mut ModelSpec,
    model_path: &Path,
    module: &Module,
    h: Id,
    m: usize,
    role: TokenStream,
) -> TokenStream {
    let (nx, nu, nb) = (model.nx(), model.nu(), module.params.fields.len());
    let b_first = model.next_var();
    let phi_first = b_first + nb as u32;
    let (f, fbar) = (model.f.clone(), model.fbar.clone());
    let g = &mut model.graph;
    let chain = psi_chain(g, h, &f, &fbar, m, phi_first);
    let psi_m = chain[m];
    let grad_psi: Vec<Id> = jacobian(g, &[psi_m], 0..(nx + nu) as u32).remove(0);
    let grad_h: Vec<Id> = jacobian(g, &[h], 0..nx as u32).remove(0);
    let h_structure = format_ident!("{}", classify(g, &[h], 0..nx as u32).variant_name());
    let psi_structure = format_ident!("{}", classify(g, &[psi_m], 0..(nx + nu) as u32).variant_name());
    let smooth = g.is_smooth(&chain);
    // Structural sparsity of the gradients, for the runtime's fixed pattern.
    let psi_pattern: Vec<bool> = grad_psi.iter().map(|&id| !g.is_zero(id)).collect();
    let h_pattern: Vec<bool> = grad_h.iter().map(|&id| !g.is_zero(id)).collect();
    let n_xu = nx + nu;

    let var = |v: u32| -> TokenStream {
        let slot = |name: &str, i: u32| {
            let name = Ident::new(name, Span::call_site());
            let i = i as usize;
            quote!(#name[#i])
        };
        if v >= phi_first {
            slot("phi", v - phi_first)
        } else if v >= b_first {
            slot("p", v - b_first)
        } else if v >= model.inputs().end {
            slot("mp", v - model.inputs().end)
        } else {
            model_var(model, v)
        }
    };
    let g = &model.graph;
    let psi_block = emit(g, &chain, &var);
    let mut grad_outputs = vec![psi_m];
    grad_outputs.extend(&grad_psi);
    let grad_block = emit(g, &grad_outputs, &var);
    let mut h_outputs = vec![h];
    h_outputs.extend(&grad_h);
    let h_block = emit(g, &h_outputs, &var);
    let generated_lets = psi_block.bindings + grad_block.bindings + h_block.bindings;

    let (psi_body, psi_out) = (&psi_block.body, &psi_block.outputs);
    let grad_body = &grad_block.body;
    let psi_m_value = &grad_block.outputs[0];
    let gx_out = &grad_block.outputs[1..=nx];
    let gu_out = &grad_block.outputs[1 + nx..];
    let h_body = &h_block.body;
    let h_value = &h_block.outputs[0];
    let hx_out = &h_block.outputs[1..];
    let (i_chain, i_nx, i_nu, i_hx) = (0..=m, 0..nx, 0..nu, 0..nx);
    let np = model.np();
    let levels = m + 1;

    let name = module.name.to_string();
    let model_name = model.name.to_string();
    let model_id = model.id;
    let param_names = module.params.names();
    let alias = format_ident!("__dsmpc_model_of_{}", module.name);
    let mdl = quote!(super::#alias);
    let rt = quote!(::dsmpc);
    let na = quote!(::dsmpc::__private::nalgebra);
    let doc = format!("The generated psi chain of barrier `{name}` on model `{model_name}` (relative degree {m}).");
    let params = params_impl(&module.params, module.params_declared);

    let generated = quote! {
        #[doc = #doc]
        #[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
        pub struct Barrier;

        #[allow(clippy::all, clippy::pedantic, unused_parens, unused_variables)]
        impl Barrier {
            /// Name of the barrier (its module).
            pub const NAME: &'static str = #name;
            /// Name of the model the barrier is declared for.
            pub const MODEL_NAME: &'static str = #model_name;
            /// The identity of the model declaration (its `Model::ID`).
            pub const MODEL_ID: u64 = #model_id;
            /// What the barrier encodes (its declared role).
            pub const ROLE: #rt::BarrierRole = #role;
            /// Discrete-time relative degree m of h with respect to the input, derived at compile time.
            pub const RELATIVE_DEGREE: usize = #m;
            /// Number of the barrier's run-time parameters.
            pub const NP: usize = #nb;
            pub const PARAM_NAMES: [&'static str; #nb] = [#(#param_names),*];
            /// Structure of h in x.
            pub const H_STRUCTURE: #rt::Structure = #rt::Structure::#h_structure;
            /// Structure of psi_m in (x, u): affine means its linearisation is exact.
            pub const PSI_STRUCTURE: #rt::Structure = #rt::Structure::#psi_structure;
            /// Whether the chain uses only smooth operations.
            pub const SMOOTH: bool = #smooth;
            /// Number of `let` bindings in the generated straight-line code.
            pub const GENERATED_LETS: usize = #generated_lets;
            /// Entries of d psi_m / d(x, u) that are not identically zero.
            pub const PSI_GRADIENT_PATTERN: [bool; #n_xu] = [#(#psi_pattern),*];
            /// Entries of dh/dx that are not identically zero.
            pub const H_GRADIENT_PATTERN: [bool; #nx] = [#(#h_pattern),*];

            /// psi_0 = h, ..., psi_m into `out` (m + 1 values); `phi[l - 1]` is the gain of level l.
            #[inline]
            pub fn psi_into(x: &[f64], u: &[f64], mp: &[f64], p: &[f64], phi: &[f64], out: &mut [f64]) {
                assert!(x.len() == #nx && u.len() == #nu && mp.len() == #np && p.len() == #nb, "dimension mismatch");
                assert!(phi.len() == #m && out.len() == #levels, "dimension mismatch");
                #psi_body
                #( out[#i_chain] = #psi_out; )*
            }

            /// psi_m and its gradients in x and u.
            #[inline]
            pub fn psi_m_gradient_into(x: &[f64], u: &[f64], mp: &[f64], p: &[f64], phi: &[f64], gx: &mut [f64], gu: &mut [f64]) -> f64 {
                assert!(x.len() == #nx && u.len() == #nu && mp.len() == #np && p.len() == #nb, "dimension mismatch");
                assert!(phi.len() == #m && gx.len() == #nx && gu.len() == #nu, "dimension mismatch");
                #grad_body
                #( gx[#i_nx] = #gx_out; )*
                #( gu[#i_nu] = #gu_out; )*
                #psi_m_value
            }

            /// h and its gradient in x.
            #[inline]
            pub fn h_gradient_into(x: &[f64], p: &[f64], gx: &mut [f64]) -> f64 {
                assert!(x.len() == #nx && p.len() == #nb && gx.len() == #nx, "dimension mismatch");
                #h_body
                #( gx[#i_hx] = #hx_out; )*
                #h_value
            }

            /// psi_0 ..= psi_m at (x, u).
            pub fn psi(x: &#na::SVector<f64, #nx>, u: &#na::SVector<f64, #nu>, mp: &#mdl::Params, p: &Params, phi: &[f64; #m]) -> [f64; #levels] {
                let mut out = [0.0; #levels];
                Self::psi_into(x.as_slice(), u.as_slice(), &mp.to_array(), &p.to_array(), phi, &mut out);
                out
            }

            /// (psi_m, d psi_m / dx, d psi_m / du) at (x, u).
            pub fn psi_m_gradient(x: &#na::SVector<f64, #nx>, u: &#na::SVector<f64, #nu>, mp: &#mdl::Params, p: &Params, phi: &[f64; #m]) -> (f64, #na::SVector<f64, #nx>, #na::SVector<f64, #nu>) {
                let mut gx = #na::SVector::<f64, #nx>::zeros();
                let mut gu = #na::SVector::<f64, #nu>::zeros();
                let v = Self::psi_m_gradient_into(x.as_slice(), u.as_slice(), &mp.to_array(), &p.to_array(), phi, gx.as_mut_slice(), gu.as_mut_slice());
                (v, gx, gu)
            }

            /// (h, dh/dx) at x.
            pub fn h_gradient(x: &#na::SVector<f64, #nx>, p: &Params) -> (f64, #na::SVector<f64, #nx>) {
                let mut gx = #na::SVector::<f64, #nx>::zeros();
                let v = Self::h_gradient_into(x.as_slice(), &p.to_array(), gx.as_mut_slice());
                (v, gx)
            }
        }

        impl #rt::SafetyBarrier for Barrier {
            fn name(&self) -> &'static str { Self::NAME }
            fn model_name(&self) -> &'static str { Self::MODEL_NAME }
            fn model_id(&self) -> u64 { Self::MODEL_ID }
            fn param_names(&self) -> &'static [&'static str] { &Self::PARAM_NAMES }
            fn role(&self) -> #rt::BarrierRole { Self::ROLE }
            fn relative_degree(&self) -> usize { Self::RELATIVE_DEGREE }
            fn psi_structure(&self) -> #rt::Structure { Self::PSI_STRUCTURE }
            fn gradient_pattern(&self) -> (&'static [bool], &'static [bool]) { (&Self::PSI_GRADIENT_PATTERN, &Self::H_GRADIENT_PATTERN) }
            fn psi(&self, x: &[f64], u: &[f64], mp: &[f64], p: &[f64], phi: &[f64], out: &mut [f64]) {
                Self::psi_into(x, u, mp, p, phi, out)
            }
            fn psi_m_gradient(&self, x: &[f64], u: &[f64], mp: &[f64], p: &[f64], phi: &[f64], gx: &mut [f64], gu: &mut [f64]) -> f64 {
                Self::psi_m_gradient_into(x, u, mp, p, phi, gx, gu)
            }
            fn h_gradient(&self, x: &[f64], p: &[f64], gx: &mut [f64]) -> f64 {
                Self::h_gradient_into(x, p, gx)
            }
        }

        #params
    };
    let item = with_items(&module.item, generated);
    quote! {
        #[doc(hidden)]
        #[allow(unused_imports)]
        use #model_path as #alias;
        #item
    }
}
