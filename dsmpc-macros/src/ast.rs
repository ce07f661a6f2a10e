//! Typed views of the declarations: a model, barrier or Lyapunov module.
//!
//! A declaration is an ordinary Rust module holding `f64` structs (`State`,
//! `Input`, `Params`) and one function. This file finds those pieces and
//! checks their shape; expressions are lowered later (`lower.rs`).

use crate::errors::Errors;
use syn::{Fields, FnArg, Ident, Item, ItemFn, ItemMod, ItemStruct, Pat, Type};

/// A struct of named `f64` fields: the states, inputs or parameters.
#[derive(Clone)]
pub struct Record {
    pub fields: Vec<Ident>,
}

impl Record {
    pub fn empty() -> Self {
        Record { fields: Vec::new() }
    }

    pub fn names(&self) -> Vec<String> {
        self.fields.iter().map(Ident::to_string).collect()
    }
}

/// The parts of a declaration module that the macros read.
pub struct Module {
    pub item: ItemMod,
    pub name: Ident,
    pub state: Option<Record>,
    pub input: Option<Record>,
    pub params: Record,
    /// Whether the module declares `Params` itself.
    pub params_declared: bool,
    /// The functions of the module, by name.
    pub functions: Vec<ItemFn>,
}

impl Module {
    /// The declaration's identity: FNV-1a of its tokens as written and of
    /// the `position` states its attribute names, the same on every host and
    /// build of the same source (unlike `TypeId` or a `DefaultHasher`), and
    /// the same where a barrier's macro replays the model. Two declarations
    /// of one name that differ in anything get different ids.
    pub fn id(&self, position: &[Ident]) -> u64 {
        let item = &self.item;
        let text = quote::quote!(#item [#(#position),*]).to_string();
        text.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
        })
    }

    /// Reads a module and its `State`, `Input`, `Params` structs and functions.
    pub fn from_syn(item: ItemMod, errors: &mut Errors) -> Option<Module> {
        let Some((_, items)) = &item.content else {
            errors.at(
                &item,
                "a dsmpc declaration must be an inline module: `mod name { ... }`",
            );
            return None;
        };
        let mut module = Module {
            name: item.ident.clone(),
            state: None,
            input: None,
            params: Record::empty(),
            params_declared: false,
            functions: Vec::new(),
            item: item.clone(),
        };
        for it in items {
            match it {
                Item::Struct(s) if s.ident == "State" => module.state = Some(record(s, errors)),
                Item::Struct(s) if s.ident == "Input" => module.input = Some(record(s, errors)),
                Item::Struct(s) if s.ident == "Params" => {
                    module.params = record(s, errors);
                    module.params_declared = true;
                }
                Item::Fn(f) => module.functions.push(f.clone()),
                _ => {}
            }
        }
        Some(module)
    }

    /// The function called `name`, or an error on the module.
    pub fn function(&self, name: &str, signature: &str, errors: &mut Errors) -> Option<&ItemFn> {
        let found = self.functions.iter().find(|f| f.sig.ident == name);
        if found.is_none() {
            errors.at(
                &self.item.ident,
                format!("`{}` needs a function `{signature}`", self.name),
            );
        }
        found
    }

    /// The module without its functions: what is emitted when the declaration
    /// has errors, so the user's structs still exist and nothing cascades.
    pub fn without_functions(&self) -> ItemMod {
        let mut item = self.item.clone();
        if let Some((_, items)) = &mut item.content {
            items.retain(|it| !matches!(it, Item::Fn(_)));
        }
        // The imports the functions used are now unused: no warnings about them.
        item.attrs.push(syn::parse_quote!(#[allow(unused_imports)]));
        item
    }
}

fn record(s: &ItemStruct, errors: &mut Errors) -> Record {
    let mut fields = Vec::new();
    match &s.fields {
        Fields::Named(named) => {
            for f in &named.named {
                let Some(ident) = &f.ident else { continue };
                if !is_f64(&f.ty) {
                    errors.at(&f.ty, format!("field `{ident}` of `{}` must have type `f64`", s.ident));
                }
                if fields.contains(ident) {
                    errors.at(ident, format!("duplicate name `{ident}` in `{}`", s.ident));
                }
                fields.push(ident.clone());
            }
        }
        Fields::Unit => {}
        Fields::Unnamed(_) => errors.at(
            &s.ident,
            format!(
                "`{}` must have named `f64` fields: `struct {} {{ name: f64, ... }}`",
                s.ident, s.ident
            ),
        ),
    }
    Record { fields }
}

fn is_f64(ty: &Type) -> bool {
    matches!(ty, Type::Path(p) if p.qself.is_none() && p.path.is_ident("f64"))
}

/// An argument of a declared function: its binding and the struct it refers to.
pub struct Arg {
    pub binding: Ident,
    /// Last path segment of the referenced type: `State`, `Input`, `Params`, ...
    pub type_name: Ident,
}

/// Reads `name: &Type` arguments; anything else is an error at the argument.
pub fn args(f: &ItemFn, errors: &mut Errors) -> Vec<Arg> {
    let mut out: Vec<Arg> = Vec::new();
    for input in &f.sig.inputs {
        let FnArg::Typed(pt) = input else {
            errors.at(input, "a dsmpc function takes no `self`");
            continue;
        };
        let binding = match &*pt.pat {
            Pat::Ident(p) => p.ident.clone(),
            other => {
                errors.at(other, "expected a plain argument name");
                continue;
            }
        };
        let last = |p: &syn::TypePath| p.path.segments.last().map(|s| s.ident.clone());
        let type_name = match &*pt.ty {
            Type::Reference(r) => match &*r.elem {
                Type::Path(p) => last(p),
                _ => None,
            },
            // By value: an error, but the argument is still bound, so that
            // its uses do not each report an unknown name.
            Type::Path(p) => {
                if let Some(t) = last(p) {
                    errors.at(&pt.ty, format!("expected a reference, `&{t}`"));
                }
                last(p)
            }
            _ => None,
        };
        let Some(type_name) = type_name else {
            errors.at(&pt.ty, "expected a reference to a struct, e.g. `&State`");
            continue;
        };
        if out.iter().any(|a| a.binding == binding) {
            errors.at(&binding, format!("duplicate argument name `{binding}`"));
            continue;
        }
        out.push(Arg { binding, type_name });
    }
    out
}
