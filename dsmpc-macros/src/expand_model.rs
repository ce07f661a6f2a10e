//! `#[model]`: the module's generated `Model` type and the callback that lets
//! barriers and Lyapunov functions in other crates see the model.

use crate::ast::{Module, Record};
use crate::codegen::emit;
use crate::diff::jacobian;
use crate::errors::Errors;
use crate::ir::Id;
use crate::model::ModelSpec;
use crate::roles::Position;
use crate::structure::classify;
use proc_macro2::{Ident, Span, TokenStream};
use quote::{format_ident, quote};
use syn::ItemMod;

/// Expression of model variable `v` in generated code over slices `x`, `u`, `p`.
pub fn model_var(spec: &ModelSpec, v: u32) -> TokenStream {
    let (nx, nu) = (spec.nx() as u32, spec.nu() as u32);
    let slot = |name: &str, i: u32| {
        let name = Ident::new(name, Span::call_site());
        let i = i as usize;
        quote!(#name[#i])
    };
    if v < nx {
        slot("x", v)
    } else if v < nx + nu {
        slot("u", v - nx)
    } else {
        slot("p", v - nx - nu)
    }
}

pub fn expand(item: ItemMod, position: Position, site: u64) -> syn::Result<TokenStream> {
    let mut errors = Errors::new();
    let Some(module) = Module::from_syn(item, &mut errors) else {
        return errors.finish(TokenStream::new());
    };
    let mut spec = ModelSpec::from_module(&module, &position.0, &mut errors);
    let position = spec.as_ref().map(|s| position.indices(&s.state, &mut errors));
    // The backup is lowered here, not in `from_module`: the barriers' replay
    // of the model does not need it.
    let backup = spec
        .as_mut()
        .and_then(|s| crate::backup::lower(s, &module, &mut errors));
    Ok(match (spec, position, errors.finish(())) {
        (Some(mut spec), Some(position), Ok(())) => generate(&module, &mut spec, &position, backup.as_deref(), site),
        // The callback replays nothing: the barriers declared on this model
        // add no errors of their own.
        (_, _, result) => with_errors(result.err(), &module, callback(&module, None, site)),
    })
}

/// The compile errors plus the module without its functions and with
/// `items`, so the user's structs still exist and no secondary errors
/// cascade.
pub fn with_errors(error: Option<syn::Error>, module: &Module, items: TokenStream) -> TokenStream {
    let error = error.map(syn::Error::into_compile_error);
    let stub = with_items(&module.without_functions(), items);
    quote!(#error #stub)
}

fn generate(
    module: &Module,
    spec: &mut ModelSpec,
    position: &[usize],
    backup: Option<&[Id]>,
    site: u64,
) -> TokenStream {
    let (nx, nu, np) = (spec.nx(), spec.nu(), spec.np());
    let n_position = position.len();
    let name = spec.name.to_string();
    let id = spec.id;
    let state_names = spec.state.names();
    let input_names = spec.input.names();
    let param_names = spec.params.names();
    let (f, inputs) = (spec.f.clone(), spec.inputs());
    let structure = format_ident!("{}", classify(&mut spec.graph, &f, 0..inputs.end).variant_name());
    let smooth = spec.graph.is_smooth(&spec.f);

    let dfdx = jacobian(&mut spec.graph, &f, 0..nx as u32);
    let dfdu = jacobian(&mut spec.graph, &f, inputs);
    // Column-major (nalgebra's layout): entry (i, j) at j * rows + i.
    let col_major = |m: &[Vec<crate::ir::Id>], cols: usize| -> Vec<crate::ir::Id> {
        (0..cols).flat_map(|j| m.iter().map(move |row| row[j])).collect()
    };
    let mut lin_outputs = f.clone();
    lin_outputs.extend(col_major(&dfdx, nx));
    lin_outputs.extend(col_major(&dfdu, nu));
    // Structural sparsity, known at compile time: the runtime declares only these entries.
    let pattern = |ids: Vec<crate::ir::Id>| -> Vec<bool> { ids.iter().map(|&id| !spec.graph.is_zero(id)).collect() };
    let dfdx_pattern = pattern(col_major(&dfdx, nx));
    let dfdu_pattern = pattern(col_major(&dfdu, nu));
    let (n_xx, n_xu) = (nx * nx, nx * nu);
    let var = |v: u32| model_var(spec, v);
    let f_block = emit(&spec.graph, &f, &var);
    let lin_block = emit(&spec.graph, &lin_outputs, &var);
    let generated_lets = f_block.bindings + lin_block.bindings;
    let (f_body, f_out) = (&f_block.body, &f_block.outputs);
    let lin_body = &lin_block.body;
    let fx_out = &lin_block.outputs[..nx];
    let dfdx_out = &lin_block.outputs[nx..nx + nx * nx];
    let dfdu_out = &lin_block.outputs[nx + nx * nx..];
    let (i_nx, i_fx, i_nxx, i_nxu) = (0..nx, 0..nx, 0..nx * nx, 0..nx * nu);
    let (backup_items, backup_method) = crate::backup::generate(spec, backup);

    let rt = quote!(::dsmpc);
    let na = quote!(::dsmpc::__private::nalgebra);
    let records = records_impl(&spec.state, &spec.input, &spec.params, module);
    let position_names: Vec<&Ident> = position.iter().map(|&k| &spec.state.fields[k]).collect();
    let callback = callback(module, Some(&position_names), site);
    let doc =
        format!("The generated functions of model `{name}`: f, its Jacobians and the constants the runtime reads.");

    let generated = quote! {
        #[doc = #doc]
        #[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
        pub struct Model;

        #[allow(clippy::all, clippy::pedantic, unused_parens, unused_variables)]
        impl Model {
            /// Name of the model (its module).
            pub const NAME: &'static str = #name;
            /// The declaration's identity: a hash of its tokens, which its
            /// barriers and Lyapunov functions carry as `MODEL_ID`.
            pub const ID: u64 = #id;
            /// Number of states.
            pub const NX: usize = #nx;
            /// Number of inputs.
            pub const NU: usize = #nu;
            /// Number of run-time parameters.
            pub const NP: usize = #np;
            pub const STATE_NAMES: [&'static str; #nx] = [#(#state_names),*];
            pub const INPUT_NAMES: [&'static str; #nu] = [#(#input_names),*];
            pub const PARAM_NAMES: [&'static str; #np] = [#(#param_names),*];
            /// Indices of the position states (`#[model(position = [..])]`).
            pub const POSITION: [usize; #n_position] = [#(#position),*];
            /// Structure of f in (x, u): affine dynamics make one linearisation exact.
            pub const DYNAMICS_STRUCTURE: #rt::Structure = #rt::Structure::#structure;
            /// Whether f uses only smooth operations (no abs, min, max).
            pub const SMOOTH: bool = #smooth;
            /// Number of `let` bindings in the generated straight-line code.
            pub const GENERATED_LETS: usize = #generated_lets;
            /// Entries of df/dx (column-major) that are not identically zero.
            pub const DFDX_PATTERN: [bool; #n_xx] = [#(#dfdx_pattern),*];
            /// Entries of df/du (column-major) that are not identically zero.
            pub const DFDU_PATTERN: [bool; #n_xu] = [#(#dfdu_pattern),*];

            /// x+ = f(x, u, p) into `out`.
            #[inline]
            pub fn f_into(x: &[f64], u: &[f64], p: &[f64], out: &mut [f64]) {
                assert!(x.len() == #nx && u.len() == #nu && p.len() == #np && out.len() == #nx, "dimension mismatch");
                #f_body
                #( out[#i_nx] = #f_out; )*
            }

            /// f and its Jacobians in one pass (shared subexpressions),
            /// `dfdx` (nx x nx) and `dfdu` (nx x nu) column-major.
            #[inline]
            pub fn linearize_into(x: &[f64], u: &[f64], p: &[f64], fx: &mut [f64], dfdx: &mut [f64], dfdu: &mut [f64]) {
                assert!(x.len() == #nx && u.len() == #nu && p.len() == #np, "dimension mismatch");
                assert!(fx.len() == #nx && dfdx.len() == #nx * #nx && dfdu.len() == #nx * #nu, "dimension mismatch");
                #lin_body
                #( fx[#i_fx] = #fx_out; )*
                #( dfdx[#i_nxx] = #dfdx_out; )*
                #( dfdu[#i_nxu] = #dfdu_out; )*
            }

            /// x+ = f(x, u, p).
            pub fn f(x: &#na::SVector<f64, #nx>, u: &#na::SVector<f64, #nu>, p: &Params) -> #na::SVector<f64, #nx> {
                let mut out = #na::SVector::<f64, #nx>::zeros();
                Self::f_into(x.as_slice(), u.as_slice(), &p.to_array(), out.as_mut_slice());
                out
            }

            /// (df/dx, df/du) at (x, u).
            pub fn jacobians(x: &#na::SVector<f64, #nx>, u: &#na::SVector<f64, #nu>, p: &Params) -> (#na::SMatrix<f64, #nx, #nx>, #na::SMatrix<f64, #nx, #nu>) {
                let mut fx = [0.0; #nx];
                let mut a = #na::SMatrix::<f64, #nx, #nx>::zeros();
                let mut b = #na::SMatrix::<f64, #nx, #nu>::zeros();
                Self::linearize_into(x.as_slice(), u.as_slice(), &p.to_array(), &mut fx, a.as_mut_slice(), b.as_mut_slice());
                (a, b)
            }

            #backup_items
        }

        impl #rt::VehicleModel for Model {
            fn name(&self) -> &'static str { Self::NAME }
            fn id(&self) -> u64 { Self::ID }
            fn module_path(&self) -> &'static str { module_path!() }
            fn state_names(&self) -> &'static [&'static str] { &Self::STATE_NAMES }
            fn input_names(&self) -> &'static [&'static str] { &Self::INPUT_NAMES }
            fn param_names(&self) -> &'static [&'static str] { &Self::PARAM_NAMES }
            fn position(&self) -> &'static [usize] { &Self::POSITION }
            fn structure(&self) -> #rt::Structure { Self::DYNAMICS_STRUCTURE }
            fn jacobian_pattern(&self) -> (&'static [bool], &'static [bool]) { (&Self::DFDX_PATTERN, &Self::DFDU_PATTERN) }
            fn step(&self, x: &[f64], u: &[f64], p: &[f64], out: &mut [f64]) { Self::f_into(x, u, p, out) }
            fn linearize(&self, x: &[f64], u: &[f64], p: &[f64], fx: &mut [f64], dfdx: &mut [f64], dfdu: &mut [f64]) {
                Self::linearize_into(x, u, p, fx, dfdx, dfdu)
            }
            #backup_method
        }

        #records
        #callback
    };
    with_items(&module.item, generated)
}

/// The module with `generated` appended to its items.
pub fn with_items(item: &ItemMod, generated: TokenStream) -> TokenStream {
    let mut item = item.clone();
    if let Some((_, items)) = &mut item.content {
        items.push(syn::Item::Verbatim(generated));
    }
    quote!(#item)
}

/// Conversions between the user's structs and vectors / arrays.
fn records_impl(state: &Record, input: &Record, params: &Record, module: &Module) -> TokenStream {
    let na = quote!(::dsmpc::__private::nalgebra);
    let vector_impl = |ty: &str, r: &Record| {
        let ty = format_ident!("{}", ty);
        let fields = &r.fields;
        let n = fields.len();
        let idx = 0..n;
        quote! {
            impl #ty {
                /// Field names, in vector order.
                pub const NAMES: [&'static str; #n] = [#(stringify!(#fields)),*];
                /// The fields as a vector, in declaration order.
                pub fn to_vector(&self) -> #na::SVector<f64, #n> {
                    #na::SVector::<f64, #n>::from([#(self.#fields),*])
                }
                /// The struct from a vector in declaration order.
                pub fn from_vector(v: &#na::SVector<f64, #n>) -> Self {
                    let _ = v;
                    Self { #(#fields: v[#idx]),* }
                }
            }
        }
    };
    let state_impl = vector_impl("State", state);
    let input_impl = vector_impl("Input", input);
    let params_impl = params_impl(params, module.params_declared);
    quote!(#state_impl #input_impl #params_impl)
}

/// `Params::to_array`/`from_array`, declaring an empty `Params` when the module has none.
pub fn params_impl(params: &Record, declared: bool) -> TokenStream {
    let fields = &params.fields;
    let n = fields.len();
    let idx = 0..n;
    let decl = if declared {
        quote!()
    } else {
        quote! {
            /// This declaration has no run-time parameters.
            #[derive(Clone, Copy, Debug, Default, PartialEq)]
            pub struct Params {}
        }
    };
    quote! {
        #decl
        impl Params {
            /// Field names, in array order.
            pub const NAMES: [&'static str; #n] = [#(stringify!(#fields)),*];
            /// The parameters as an array, in declaration order.
            pub fn to_array(&self) -> [f64; #n] {
                [#(self.#fields),*]
            }
            /// The parameters with their names, for the problem builder.
            pub fn named(&self) -> [(&'static str, f64); #n] {
                [#((stringify!(#fields), self.#fields)),*]
            }
            /// The parameters from an array in declaration order.
            pub fn from_array(a: [f64; #n]) -> Self {
                let _ = a;
                Self { #(#fields: a[#idx]),* }
            }
        }
    }
}

/// A hidden `macro_rules!` replaying the model's tokens into the barrier and
/// Lyapunov macros, so they can be declared in any crate (the callback
/// pattern). `#[macro_export]` puts it at the crate root, so its name carries
/// `site` (a hash of where the model is declared): two models of the same
/// module name in one crate do not collide. Barriers find it through the
/// module's `__dsmpc_model` alias. It replays the model module and its
/// declared position states; a model with errors (`position` `None`)
/// replays nothing, and its barriers expand quietly to their structs, so
/// its own errors are the only ones.
fn callback(module: &Module, position: Option<&[&Ident]>, site: u64) -> TokenStream {
    let name = format_ident!("__dsmpc_model_{}_{:016x}", module.name, site);
    let model = position.map(|position| {
        let item = &module.item;
        quote!({ #item } [#(#position),*])
    });
    quote! {
        #[doc(hidden)]
        #[macro_export]
        macro_rules! #name {
            ($kind:ident ($($path:tt)*) [$($role:tt)*] { $($decl:tt)* }) => {
                ::dsmpc::__private::expand_with_model! { $kind ($($path)*) [$($role)*] { #model } { $($decl)* } }
            };
        }
        #[doc(hidden)]
        pub use #name as __dsmpc_model;
    }
}
