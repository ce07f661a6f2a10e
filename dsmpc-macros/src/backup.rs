//! A model's backup policy: `fn backup(x: &State, p: &Params, lo: &Input,
//! hi: &Input) -> Input`, declared in the `#[model]` module, with its
//! Jacobian du/dx.
//!
//! The backup is what the vehicle does when nothing better is known: brake
//! within the input box [lo, hi] until it is at rest. Every plan ends with
//! its rollout (`docs/method.md#backup`), so the runtime needs u = pi(x) and
//! du/dx to linearise that rollout; the box is an argument so that one
//! declaration saturates to each agent's own bounds.

use crate::ast::{args, Module};
use crate::codegen::emit;
use crate::diff::jacobian;
use crate::errors::Errors;
use crate::ir::Id;
use crate::lower::{lower_lets, Scope};
use crate::model::{Map, ModelSpec};
use proc_macro2::{Ident, Span, TokenStream};
use quote::quote;

const SIGNATURE: &str = "backup(x: &State, p: &Params, lo: &Input, hi: &Input) -> Input";

/// The backup's inputs, one node per input, when the module declares one.
/// Variables: the model's states and parameters, then lo and hi after the
/// model's own variables.
pub fn lower(spec: &mut ModelSpec, module: &Module, errors: &mut Errors) -> Option<Vec<Id>> {
    let f = module.functions.iter().find(|f| f.sig.ident == "backup")?;
    let mut scope = Scope::default();
    let (nx, nu) = (spec.nx() as u32, spec.nu() as u32);
    let mut bounds = [spec.next_var(), spec.next_var() + nu].into_iter();
    for arg in args(f, errors) {
        let ty = arg.type_name.to_string();
        let slot = match ty.as_str() {
            "State" => Some((spec.state.clone(), 0)),
            "Params" => Some((spec.params.clone(), nx + nu)),
            "Input" => bounds.next().map(|first| (spec.input.clone(), first)),
            _ => None,
        };
        match slot {
            Some((record, first)) => scope.bind_record(arg.binding, &ty, &record, first),
            None => errors.at(
                &arg.type_name,
                format!(
                    "unexpected argument `{}: &{ty}`: the backup is `{SIGNATURE}`",
                    arg.binding
                ),
            ),
        }
    }
    let tail = lower_lets(&mut spec.graph, &mut scope, &f.block, errors)?;
    let input = spec.input.clone();
    spec.lower_map(&mut scope, tail, &input, &Map::BACKUP, errors)
}

/// The generated items of the backup (`impl Model`) and its trait method,
/// or `HAS_BACKUP = false` and nothing (the trait's default) without one.
pub fn generate(spec: &mut ModelSpec, backup: Option<&[Id]>) -> (TokenStream, TokenStream) {
    let Some(backup) = backup else {
        let constant = quote! {
            /// Whether the model declares a backup policy (`fn backup`).
            pub const HAS_BACKUP: bool = false;
        };
        return (constant, TokenStream::new());
    };
    let (nx, nu, np) = (spec.nx(), spec.nu(), spec.np());
    let dudx = jacobian(&mut spec.graph, backup, 0..nx as u32);
    let mut outputs = backup.to_vec();
    outputs.extend((0..nx).flat_map(|j| dudx.iter().map(move |row| row[j])));
    let (first_p, first_bounds) = ((nx + nu) as u32, spec.next_var());
    let var = |v: u32| -> TokenStream {
        let (name, i) = if v < nx as u32 {
            ("x", v)
        } else if v < first_bounds {
            ("p", v - first_p)
        } else if v < first_bounds + nu as u32 {
            ("lo", v - first_bounds)
        } else {
            ("hi", v - first_bounds - nu as u32)
        };
        let (name, i) = (Ident::new(name, Span::call_site()), i as usize);
        quote!(#name[#i])
    };
    let block = emit(&spec.graph, &outputs, &var);
    let body = &block.body;
    let u_out = &block.outputs[..nu];
    let dudx_out = &block.outputs[nu..];
    let (i_u, i_dudx) = (0..nu, 0..nu * nx);
    let items = quote! {
        /// Whether the model declares a backup policy (`fn backup`).
        pub const HAS_BACKUP: bool = true;

        /// The backup input u = pi(x, p) for the input box [lo, hi], and
        /// du/dx (nu x nx, column-major).
        #[inline]
        pub fn backup_into(x: &[f64], p: &[f64], lo: &[f64], hi: &[f64], u: &mut [f64], dudx: &mut [f64]) {
            assert!(x.len() == #nx && p.len() == #np && lo.len() == #nu && hi.len() == #nu, "dimension mismatch");
            assert!(u.len() == #nu && dudx.len() == #nu * #nx, "dimension mismatch");
            #body
            #( u[#i_u] = #u_out; )*
            #( dudx[#i_dudx] = #dudx_out; )*
        }
    };
    let method = quote! {
        fn has_backup(&self) -> bool { true }
        fn backup(&self, x: &[f64], p: &[f64], lo: &[f64], hi: &[f64], u: &mut [f64], dudx: &mut [f64]) -> bool {
            Self::backup_into(x, p, lo, hi, u, dudx);
            true
        }
    };
    (items, method)
}
