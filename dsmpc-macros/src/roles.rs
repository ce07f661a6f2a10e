//! What a declaration says about itself beyond its function: a model's
//! position states (`#[model(position = [px, py])]`) and a barrier's role
//! (`#[barrier(model = m, circle(center = [cx, cy], radius = r))]`, `wall`,
//! `between_agents`). The runtime reads them instead of guessing from names.

use crate::ast::Record;
use crate::errors::Errors;
use proc_macro2::TokenStream;
use quote::quote;
use syn::parse::{Parse, ParseStream};
use syn::punctuated::Punctuated;
use syn::{bracketed, parenthesized, Ident, Token};

/// `[a, b, c]`: two or three names.
struct NameList(Vec<Ident>);

impl Parse for NameList {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        let content;
        bracketed!(content in input);
        let names = Punctuated::<Ident, Token![,]>::parse_terminated(&content)?;
        Ok(NameList(names.into_iter().collect()))
    }
}

/// `position = [px, py]`, the model's arguments.
pub struct Position(pub Vec<Ident>);

impl Parse for Position {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        if input.is_empty() {
            return Ok(Position(Vec::new()));
        }
        let key: Ident = input.parse()?;
        if key != "position" {
            return Err(syn::Error::new(
                key.span(),
                "`#[model]` takes only `position = [..]`: the position states, e.g. `position = [px, py]`",
            ));
        }
        input.parse::<Token![=]>()?;
        let NameList(names) = input.parse()?;
        if !input.is_empty() {
            return Err(input.error("expected only `position = [..]`"));
        }
        Ok(Position(names))
    }
}

impl Position {
    /// `POSITION`: the indices of the position states, checked against `State`.
    pub fn indices(&self, state: &Record, errors: &mut Errors) -> Vec<usize> {
        if self.0.is_empty() {
            return Vec::new();
        }
        if !(2..=3).contains(&self.0.len()) {
            errors.at(&self.0[0], "a position has 2 (planar) or 3 (spatial) states");
        }
        indices(&self.0, state, "state", errors)
    }
}

/// The indices of `names` in `record`, each name once.
fn indices(names: &[Ident], record: &Record, what: &str, errors: &mut Errors) -> Vec<usize> {
    let mut out = Vec::new();
    for (k, name) in names.iter().enumerate() {
        if names[..k].contains(name) {
            errors.at(name, format!("`{name}` is named twice"));
        }
        match record.fields.iter().position(|f| f == name) {
            Some(i) => out.push(i),
            None => errors.at(
                name,
                format!("no {what} `{name}` (the {what}s are: {})", record.names().join(", ")),
            ),
        }
    }
    out
}

/// A barrier's declared role; `None` is a general state constraint.
pub struct Role {
    kind: Ident,
    list: (Ident, Vec<Ident>),
    single: (Ident, Ident),
}

const ROLES: &str = "`circle(center = [..], radius = r)`, `wall(normal = [..], offset = o)` \
                     or `between_agents(other = [..], distance = d)`";

impl Parse for Role {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        let kind: Ident = input.parse()?;
        let (list_key, single_key) = match kind.to_string().as_str() {
            "circle" => ("center", "radius"),
            "wall" => ("normal", "offset"),
            "between_agents" => ("other", "distance"),
            _ => {
                return Err(syn::Error::new(
                    kind.span(),
                    format!("unknown barrier role; use {ROLES}"),
                ))
            }
        };
        let content;
        parenthesized!(content in input);
        let key = |content: ParseStream, expected: &str| -> syn::Result<Ident> {
            let key: Ident = content.parse()?;
            if key != expected {
                return Err(syn::Error::new(
                    key.span(),
                    format!("`{kind}` takes `{list_key} = [..], {single_key} = name`"),
                ));
            }
            content.parse::<Token![=]>()?;
            Ok(key)
        };
        let list_ident = key(&content, list_key)?;
        let NameList(list) = content.parse()?;
        content.parse::<Token![,]>()?;
        let single_ident = key(&content, single_key)?;
        let single: Ident = content.parse()?;
        if !content.is_empty() {
            return Err(content.error(format!("`{kind}` takes only `{list_key}` and `{single_key}`")));
        }
        Ok(Role {
            kind,
            list: (list_ident, list),
            single: (single_ident, single),
        })
    }
}

/// `model = path` and an optional role, the arguments of `#[barrier]`.
pub fn parse_role(input: ParseStream) -> syn::Result<Option<Role>> {
    if input.is_empty() {
        return Ok(None);
    }
    input.parse::<Token![,]>()?;
    if input.is_empty() {
        return Ok(None);
    }
    let role = input.parse()?;
    if !input.is_empty() {
        return Err(input.error("expected at most one role after `model = ..`"));
    }
    Ok(Some(role))
}

impl Role {
    /// Where the role is written.
    pub fn span(&self) -> proc_macro2::Span {
        self.kind.span()
    }

    /// The tokens replayed through the model's callback.
    pub fn tokens(role: &Option<Role>) -> TokenStream {
        match role {
            None => quote!(),
            Some(Role { kind, list, single }) => {
                let (lk, lv) = (&list.0, &list.1);
                let (sk, sv) = single;
                quote!(#kind(#lk = [#(#lv),*], #sk = #sv))
            }
        }
    }

    /// `ROLE`: the `BarrierRole` value, its names checked against `Params`
    /// and its vector against the model's declared position states.
    pub fn value(
        role: &Option<Role>,
        params: &Record,
        (model, position): (&Ident, &[Ident]),
        errors: &mut Errors,
    ) -> TokenStream {
        let rt = quote!(::dsmpc);
        let Some(Role { kind, list, single }) = role else {
            return quote!(#rt::BarrierRole::General);
        };
        let names = |v: &[Ident]| v.iter().map(Ident::to_string).collect::<Vec<_>>().join(", ");
        if position.is_empty() {
            errors.at(
                kind,
                format!(
                    "a `{kind}` barrier lives in the plane or space of its model's position, but model \
                     `{model}` declares no position states: write `#[dsmpc::model(position = [..])]`"
                ),
            );
        } else if list.1.len() != position.len() {
            errors.at(
                &list.0,
                format!(
                    "`{}` has {} ({}), but model `{model}` has {} position states ({})",
                    list.0,
                    match list.1.len() {
                        1 => "1 parameter".to_string(),
                        n => format!("{n} parameters"),
                    },
                    names(&list.1),
                    position.len(),
                    names(position)
                ),
            );
        }
        let mut names = list.1.clone();
        names.push(single.1.clone());
        let found = indices(&names, params, "parameter", errors);
        if found.len() != names.len() {
            return quote!(#rt::BarrierRole::General);
        }
        let (list_idx, single_idx) = (&found[..found.len() - 1], found[found.len() - 1]);
        let (variant, lk, sk) = match kind.to_string().as_str() {
            "circle" => (quote!(Circle), quote!(center), quote!(radius)),
            "wall" => (quote!(Wall), quote!(normal), quote!(offset)),
            _ => (quote!(BetweenAgents), quote!(other), quote!(distance)),
        };
        quote!(#rt::BarrierRole::#variant { #lk: &[#(#list_idx),*], #sk: #single_idx })
    }
}

/// Parses the role tokens replayed through the callback.
pub fn replayed(tokens: TokenStream) -> syn::Result<Option<Role>> {
    if tokens.is_empty() {
        return Ok(None);
    }
    syn::parse2(tokens).map(Some)
}
