//! The runtime core's modules form layers: each module uses only modules of
//! its own layer or of the layers below, and no two modules use each other,
//! directly or through others. Read off the sources' paths (`use` trees and
//! `crate::`/`super::` paths in code, test modules left out), so that a
//! change that reaches up or closes a circle fails here with the path that
//! does it.

use proc_macro2::{TokenStream, TokenTree};
use quote::ToTokens;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The top-level modules, bottom layer first.
const LAYERS: &[&[&str]] = &[
    &[
        "declarations",
        "sparse",
        "proximity",
        "derived_backup",
        "cancel",
        "rng",
        "plant",
    ],
    &["problem", "builder", "backup"],
    &["moving_chain"],
    &["solver"],
    &["estimate"],
    &["simulation", "world"],
    &["metrics"],
    &["controllers"],
];

/// A module's path below the crate root, e.g. `["solver", "program", "guard"]`.
type Module = Vec<String>;

/// Every module file of `src`, by module path.
fn modules(src: &Path) -> BTreeMap<Module, PathBuf> {
    let mut found = BTreeMap::new();
    let mut pending = vec![src.to_path_buf()];
    while let Some(dir) = pending.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                pending.push(path);
                continue;
            }
            if path.extension().is_none_or(|e| e != "rs") {
                continue;
            }
            let relative = path.strip_prefix(src).unwrap().with_extension("");
            let mut module: Module = relative.iter().map(|s| s.to_string_lossy().into_owned()).collect();
            if module.last().is_some_and(|m| m == "mod" || m == "lib") {
                module.pop();
            }
            // Test files (`program/tests.rs`) are not part of the layering.
            if module.last().is_some_and(|m| m == "tests") {
                continue;
            }
            found.insert(module, path);
        }
    }
    found
}

/// Whether an item is compiled only for tests.
fn test_only(attrs: &[syn::Attribute]) -> bool {
    attrs
        .iter()
        .any(|a| a.path().is_ident("cfg") && a.parse_args::<syn::Meta>().is_ok_and(|m| m.path().is_ident("test")))
}

fn item_attrs(item: &syn::Item) -> &[syn::Attribute] {
    match item {
        syn::Item::Mod(m) => &m.attrs,
        syn::Item::Fn(f) => &f.attrs,
        syn::Item::Impl(i) => &i.attrs,
        syn::Item::Use(u) => &u.attrs,
        syn::Item::ExternCrate(e) => &e.attrs,
        _ => &[],
    }
}

/// Every path a `use` tree names, as segments.
fn use_paths(tree: &syn::UseTree, prefix: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    match tree {
        syn::UseTree::Path(p) => {
            prefix.push(p.ident.to_string());
            use_paths(&p.tree, prefix, out);
            prefix.pop();
        }
        syn::UseTree::Name(n) => out.push([prefix.as_slice(), &[n.ident.to_string()]].concat()),
        syn::UseTree::Rename(r) => out.push([prefix.as_slice(), &[r.ident.to_string()]].concat()),
        syn::UseTree::Glob(_) => out.push(prefix.clone()),
        syn::UseTree::Group(g) => g.items.iter().for_each(|t| use_paths(t, prefix, out)),
    }
}

/// Every path of two or more segments in a token stream (`crate::a::f`,
/// `super::b::T`, `child::g`, `Vec::new`), as segments.
fn code_paths(tokens: TokenStream, out: &mut Vec<Vec<String>>) {
    let tokens: Vec<TokenTree> = tokens.into_iter().collect();
    let mut i = 0;
    while i < tokens.len() {
        if let TokenTree::Group(g) = &tokens[i] {
            code_paths(g.stream(), out);
        }
        let starts = matches!(&tokens[i], TokenTree::Ident(_))
            && matches!(tokens.get(i + 1), Some(TokenTree::Punct(p)) if p.as_char() == ':');
        let preceded = i > 0 && matches!(&tokens[i - 1], TokenTree::Punct(p) if p.as_char() == ':');
        if starts && !preceded {
            let mut path = vec![tokens[i].to_string()];
            let mut j = i + 1;
            loop {
                let colons = matches!((&tokens.get(j), &tokens.get(j + 1)),
                    (Some(TokenTree::Punct(a)), Some(TokenTree::Punct(b))) if a.as_char() == ':' && b.as_char() == ':');
                match (colons, tokens.get(j + 2)) {
                    (true, Some(TokenTree::Ident(id))) => {
                        path.push(id.to_string());
                        j += 3;
                    }
                    _ => break,
                }
            }
            // `crate::{a, b::C}` in a function body: a use tree in braces.
            let colons = |k: usize| matches!(tokens.get(k), Some(TokenTree::Punct(p)) if p.as_char() == ':');
            if let (true, true, Some(TokenTree::Group(g))) = (colons(j), colons(j + 1), tokens.get(j + 2)) {
                let trees = syn::punctuated::Punctuated::<syn::UseTree, syn::Token![,]>::parse_terminated;
                if let Ok(trees) = syn::parse::Parser::parse2(trees, g.stream()) {
                    trees.iter().for_each(|t| use_paths(t, &mut path.clone(), out));
                }
                i = j + 3;
                continue;
            }
            if path.len() > 1 {
                out.push(path);
            }
            i = j;
            continue;
        }
        i += 1;
    }
}

/// The paths a module's file names (test-only items left out).
fn paths_of(file: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(file).unwrap();
    let ast = syn::parse_file(&text).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    let mut out = Vec::new();
    for item in ast.items.iter().filter(|i| !test_only(item_attrs(i))) {
        match item {
            syn::Item::Use(u) => use_paths(&u.tree, &mut Vec::new(), &mut out),
            // `mod child;` declares, it does not use.
            syn::Item::Mod(m) if m.content.is_none() => {}
            other => code_paths(other.to_token_stream(), &mut out),
        }
    }
    out
}

/// The module a path from `from` names: the longest prefix that is a
/// module; `None` for a path into another crate.
fn resolve(from: &Module, path: &[String], all: &BTreeMap<Module, PathBuf>) -> Result<Option<Module>, String> {
    let (mut base, rest) = match path[0].as_str() {
        // `dsmpc` is the crate itself (`extern crate self as dsmpc`).
        "crate" | "dsmpc" => (Vec::new(), &path[1..]),
        "self" => (from.clone(), &path[1..]),
        "super" => {
            // `super` in `a/b.rs` or `a/b/mod.rs` is `a`.
            let supers = path.iter().take_while(|s| *s == "super").count();
            (from[..from.len().saturating_sub(supers)].to_vec(), &path[supers..])
        }
        // A child module named without `self::`, or another crate.
        child if all.contains_key(&[from.as_slice(), &[child.to_string()]].concat()) => (from.clone(), path),
        _ => return Ok(None),
    };
    let mut resolved = base.clone();
    for segment in rest {
        base.push(segment.clone());
        if !all.contains_key(&base) {
            break;
        }
        resolved = base.clone();
    }
    if resolved.is_empty() && !rest.is_empty() && rest[0] != "__private" {
        return Err(format!(
            "names `crate::{}`, a re-export of the crate root: name the module it comes from",
            rest.join("::")
        ));
    }
    Ok(Some(resolved))
}

fn layer_of(module: &Module) -> Option<usize> {
    let top = module.first()?;
    LAYERS.iter().position(|layer| layer.contains(&top.as_str()))
}

/// The edges of the module graph: who uses whom, with the path that does it.
fn graph(src: &Path) -> (BTreeMap<Module, BTreeSet<Module>>, Vec<String>) {
    let all = modules(src);
    let mut edges: BTreeMap<Module, BTreeSet<Module>> = BTreeMap::new();
    let mut errors = Vec::new();
    for (module, file) in &all {
        if module.is_empty() {
            continue;
        }
        for path in paths_of(file) {
            let target = match resolve(module, &path, &all) {
                Ok(Some(t)) => t,
                Ok(None) => continue,
                Err(e) => {
                    errors.push(format!("{}: {e}", file.display()));
                    continue;
                }
            };
            if target.is_empty() || &target == module {
                continue;
            }
            if let (Some(from), Some(to)) = (layer_of(module), layer_of(&target)) {
                if to > from {
                    errors.push(format!(
                        "{}: `{}` uses `{}`, a layer above it",
                        file.display(),
                        module.join("::"),
                        path.join("::")
                    ));
                }
            }
            if layer_of(module).is_none() {
                errors.push(format!(
                    "{}: module `{}` is in no layer",
                    file.display(),
                    module.join("::")
                ));
            }
            edges.entry(module.clone()).or_default().insert(target);
        }
    }
    (edges, errors)
}

/// A circle through the graph, if there is one.
fn circle(edges: &BTreeMap<Module, BTreeSet<Module>>) -> Option<Vec<Module>> {
    fn visit(
        m: &Module,
        edges: &BTreeMap<Module, BTreeSet<Module>>,
        done: &mut BTreeSet<Module>,
        stack: &mut Vec<Module>,
    ) -> Option<Vec<Module>> {
        if let Some(at) = stack.iter().position(|s| s == m) {
            let mut c = stack[at..].to_vec();
            c.push(m.clone());
            return Some(c);
        }
        if done.contains(m) {
            return None;
        }
        stack.push(m.clone());
        for next in edges.get(m).into_iter().flatten() {
            if let Some(c) = visit(next, edges, done, stack) {
                return Some(c);
            }
        }
        stack.pop();
        done.insert(m.clone());
        None
    }
    let mut done = BTreeSet::new();
    edges.keys().find_map(|m| visit(m, edges, &mut done, &mut Vec::new()))
}

#[test]
fn no_module_of_the_core_reaches_up_or_closes_a_circle() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let (edges, errors) = graph(&src);
    assert!(errors.is_empty(), "{}", errors.join("\n"));
    if let Some(c) = circle(&edges) {
        let names: Vec<String> = c.iter().map(|m| m.join("::")).collect();
        panic!("import circle: {}", names.join(" -> "));
    }
    // Nor between top-level modules through different files (`problem` and
    // `builder` share a layer).
    let mut top: BTreeMap<Module, BTreeSet<Module>> = BTreeMap::new();
    for (from, to) in edges
        .iter()
        .flat_map(|(m, to)| to.iter().map(move |t| (&m[..1], &t[..1])))
    {
        if from != to {
            top.entry(from.to_vec()).or_default().insert(to.to_vec());
        }
    }
    if let Some(c) = circle(&top) {
        let names: Vec<String> = c.iter().map(|m| m.join("::")).collect();
        panic!("import circle between top-level modules: {}", names.join(" -> "));
    }
}

/// The check itself sees a circle and a use from below.
#[test]
fn the_check_finds_a_circle_and_a_use_from_below() {
    let m = |s: &str| s.split("::").map(String::from).collect::<Module>();
    let mut edges = BTreeMap::new();
    edges.insert(m("solver::a"), BTreeSet::from([m("solver::b")]));
    edges.insert(m("solver::b"), BTreeSet::from([m("solver::c")]));
    edges.insert(m("solver::c"), BTreeSet::from([m("solver::a")]));
    assert_eq!(circle(&edges).map(|c| c.len()), Some(4));
    edges.remove(&m("solver::c"));
    assert_eq!(circle(&edges), None);
    assert!(layer_of(&m("estimate")) > layer_of(&m("solver::program")));
    let mut paths = Vec::new();
    let tokens: TokenStream = "let r = crate::solver::reach::ball(a); super::x::Y::new(); use crate::{a, b::C};"
        .parse()
        .unwrap();
    code_paths(tokens, &mut paths);
    assert_eq!(
        paths,
        [
            vec!["crate", "solver", "reach", "ball"],
            vec!["super", "x", "Y", "new"],
            vec!["crate", "a"],
            vec!["crate", "b", "C"],
        ]
    );
}
