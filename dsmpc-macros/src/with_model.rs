//! The callback pattern: `#[barrier(model = path)]` asks the model's hidden
//! `macro_rules!` (emitted by `#[model]`) to replay the model's tokens, which
//! come back here together with the declaration.

use crate::ast::Module;
use crate::errors::Errors;
use crate::model::ModelSpec;
use crate::roles::{parse_role, replayed, Role};
use proc_macro2::TokenStream;
use quote::quote;
use syn::parse::{Parse, ParseStream};
use syn::punctuated::Punctuated;
use syn::{braced, bracketed, parenthesized, Ident, ItemMod, Path, Token};

/// `model = path`, with a barrier's optional role after it.
struct ModelArg(Path, Option<Role>);

impl Parse for ModelArg {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        let key: Ident = input.parse()?;
        if key != "model" {
            return Err(syn::Error::new(key.span(), "expected `model = path::to::model`"));
        }
        input.parse::<Token![=]>()?;
        let path: Path = input.parse()?;
        Ok(ModelArg(path, parse_role(input)?))
    }
}

/// Expands the attribute into a call of the model's callback macro.
pub fn forward(kind: &str, args: TokenStream, item: TokenStream) -> TokenStream {
    let kind = Ident::new(kind, proc_macro2::Span::call_site());
    let (path, role) = match syn::parse2::<ModelArg>(args.clone()) {
        Ok(ModelArg(_, Some(role))) if kind != "barrier" => {
            return syn::Error::new(role.span(), format!("`#[{kind}]` takes only `model = path::to::model`"))
                .into_compile_error();
        }
        Ok(ModelArg(path, role)) => (path, Role::tokens(&role)),
        Err(e) if args.is_empty() => {
            let e = syn::Error::new(
                e.span(),
                format!("`#[{kind}]` needs the model it is declared for: `#[{kind}(model = path::to::model)]`"),
            );
            return e.into_compile_error();
        }
        Err(e) => return e.into_compile_error(),
    };
    if let Err(e) = syn::parse2::<ItemMod>(item.clone()) {
        return e.into_compile_error();
    }
    quote!(#path::__dsmpc_model! { #kind (#path) [#role] { #item } })
}

/// `kind (path) [role] { { model module } [position states] } { declaration
/// module }`; the model part is empty when the model has errors.
struct Callback {
    kind: Ident,
    path: Path,
    role: TokenStream,
    model: Option<(ItemMod, Vec<Ident>)>,
    decl: ItemMod,
}

impl Parse for Callback {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        let kind = input.parse()?;
        let content;
        parenthesized!(content in input);
        let path = content.parse()?;
        let content;
        bracketed!(content in input);
        let role = content.parse()?;
        let content;
        braced!(content in input);
        let model = match content.is_empty() {
            true => None,
            false => {
                let (item, names);
                braced!(item in content);
                bracketed!(names in content);
                let position = Punctuated::<Ident, Token![,]>::parse_terminated(&names)?;
                Some((item.parse()?, position.into_iter().collect()))
            }
        };
        let content;
        braced!(content in input);
        let decl = content.parse()?;
        Ok(Callback {
            kind,
            path,
            role,
            model,
            decl,
        })
    }
}

pub fn expand(input: TokenStream) -> syn::Result<TokenStream> {
    let cb: Callback = syn::parse2(input)?;
    let mut errors = Errors::new();
    let Some((model, position)) = cb.model else {
        // The model has errors of its own: only the declaration's structs,
        // and no error here that would repeat them.
        let decl = Module::from_syn(cb.decl, &mut Errors::new()).map(|m| m.without_functions());
        return Ok(quote!(#decl));
    };
    let model = Module::from_syn(model, &mut errors).and_then(|m| ModelSpec::from_module(&m, &position, &mut errors));
    let decl = Module::from_syn(cb.decl, &mut errors);
    let (Some(mut model), Some(decl), true) = (model, decl, errors.is_empty()) else {
        return errors.finish(TokenStream::new());
    };
    Ok(if cb.kind == "barrier" {
        crate::barrier::expand(&mut model, &position, &cb.path, &decl, replayed(cb.role)?)
    } else {
        crate::lyapunov::expand(&mut model, &decl)
    })
}
