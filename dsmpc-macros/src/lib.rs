//! Compile-time engine of dsmpc. Use it through the `dsmpc` crate, which
//! re-exports these macros and holds the traits the generated code implements.
//!
//! A declaration is an ordinary Rust module; the macros lower its expressions
//! into a hash-consed expression graph (`ir`), derive the discrete-time
//! relative degree (`reldeg`), build the psi chain, differentiate (`diff`),
//! classify structure (`structure`) and emit straight-line code (`codegen`).
//! See the `dsmpc` crate documentation for a complete example.

mod ast;
mod backup;
mod barrier;
mod codegen;
mod diff;
mod errors;
mod expand_model;
mod ir;
mod lower;
mod lyapunov;
mod model;
mod reldeg;
mod roles;
mod structure;
mod with_model;

#[cfg(test)]
mod tests;

use proc_macro::TokenStream;

/// Declares a vehicle model: `State`, `Input`, optional `Params` structs of
/// `f64` fields and `fn step(x: &State, u: &Input, p: &Params) -> State`;
/// `#[model(position = [px, py])]` names the position states. An optional
/// `fn backup(x: &State, p: &Params, lo: &Input, hi: &Input) -> Input` is
/// the model's backup policy: a brake within the input box [lo, hi].
#[proc_macro_attribute]
pub fn model(args: TokenStream, item: TokenStream) -> TokenStream {
    let position = syn::parse_macro_input!(args as roles::Position);
    let item = syn::parse_macro_input!(item as syn::ItemMod);
    expand_model::expand(item, position, declaration_site())
        .unwrap_or_else(syn::Error::into_compile_error)
        .into()
}

/// A hash of the file, line and column of the macro call: unique per
/// declaration in a crate, and the same from one build to the next.
fn declaration_site() -> u64 {
    use std::hash::{Hash, Hasher};
    let site = proc_macro::Span::call_site();
    let mut hasher = std::collections::hash_map::DefaultHasher::new();
    (site.file(), site.line(), site.column()).hash(&mut hasher);
    hasher.finish()
}

/// Declares a barrier h(x, p) >= 0 for a model: `#[barrier(model = path)]` on a
/// module with an optional `Params` struct and `fn h(x: &State, p: &Params) -> f64`.
/// A role may follow the model: `circle(center = [cx, cy], radius = r)`,
/// `wall(normal = [nx, ny], offset = o)` (obstacles with a geometry) or
/// `between_agents(other = [qx, qy], distance = d)` (inter-agent avoidance).
#[proc_macro_attribute]
pub fn barrier(args: TokenStream, item: TokenStream) -> TokenStream {
    with_model::forward("barrier", args.into(), item.into()).into()
}

/// Declares a formation Lyapunov function v(y, p) for a model:
/// `#[lyapunov(model = path)]` on a module with `fn v(y: &State, p: &Params) -> f64`.
#[proc_macro_attribute]
pub fn lyapunov(args: TokenStream, item: TokenStream) -> TokenStream {
    with_model::forward("lyapunov", args.into(), item.into()).into()
}

#[doc(hidden)]
#[proc_macro]
pub fn expand_with_model(input: TokenStream) -> TokenStream {
    with_model::expand(input.into())
        .unwrap_or_else(syn::Error::into_compile_error)
        .into()
}
