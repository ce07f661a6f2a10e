//! The symbolic form of a model: x+ = f(x, u, p) in the expression graph.
//!
//! Variable layout, shared by barriers so they can compose with f:
//! states `0..nx`, inputs `nx..nx+nu`, model parameters `nx+nu..nx+nu+np`,
//! then whatever the barrier or Lyapunov function adds.

use crate::ast::{args, Module, Record};
use crate::errors::Errors;
use crate::ir::{Graph, Id};
use crate::lower::{lower, lower_lets, Scope};
use syn::{Expr, Ident, Member};

pub struct ModelSpec {
    pub name: Ident,
    /// The model declaration's identity (`Module::id`).
    pub id: u64,
    pub state: Record,
    pub input: Record,
    pub params: Record,
    pub graph: Graph,
    /// f(x, u, p), one node per state.
    pub f: Vec<Id>,
    /// fbar(x, p) = f(x, 0, p).
    pub fbar: Vec<Id>,
}

impl ModelSpec {
    pub fn nx(&self) -> usize {
        self.state.fields.len()
    }

    pub fn nu(&self) -> usize {
        self.input.fields.len()
    }

    pub fn np(&self) -> usize {
        self.params.fields.len()
    }

    pub fn inputs(&self) -> std::ops::Range<u32> {
        self.nx() as u32..(self.nx() + self.nu()) as u32
    }

    /// First variable index after the model's own variables.
    pub fn next_var(&self) -> u32 {
        (self.nx() + self.nu() + self.np()) as u32
    }

    /// Binds `&State`, `&Input`, `&Params` arguments of a model function.
    pub fn bind(&self, scope: &mut Scope, f: &syn::ItemFn, errors: &mut Errors, extra: &[(&str, &Record, u32)]) {
        for arg in args(f, errors) {
            let ty = arg.type_name.to_string();
            let slot = match ty.as_str() {
                "State" => Some((&self.state, 0)),
                "Input" => Some((&self.input, self.nx() as u32)),
                _ => extra
                    .iter()
                    .find(|(name, _, _)| *name == ty)
                    .map(|&(_, r, first)| (r, first)),
            };
            match slot {
                Some((record, first)) => scope.bind_record(arg.binding, &ty, record, first),
                None => {
                    let allowed: Vec<String> = ["State", "Input"]
                        .iter()
                        .map(|s| s.to_string())
                        .chain(extra.iter().map(|e| e.0.to_string()))
                        .collect();
                    errors.at(
                        &arg.type_name,
                        format!(
                            "unexpected argument type `{ty}`: expected a reference to one of {}",
                            allowed.join(", ")
                        ),
                    );
                }
            }
        }
    }

    /// Reads a model module declared with the position states `position`;
    /// every problem is recorded in `errors`.
    pub fn from_module(module: &Module, position: &[Ident], errors: &mut Errors) -> Option<ModelSpec> {
        let Some(state) = module.state.clone() else {
            errors.at(
                &module.name,
                format!(
                    "model `{}` needs `pub struct State {{ ... }}` with one `f64` field per state",
                    module.name
                ),
            );
            return None;
        };
        if state.fields.is_empty() {
            errors.at(&module.name, "`State` must have at least one field");
        }
        let input = module.input.clone().unwrap_or_else(Record::empty);
        if input.fields.is_empty() {
            errors.at(
                &module.name,
                format!(
                    "model `{}` needs `pub struct Input {{ ... }}` with at least one `f64` field",
                    module.name
                ),
            );
        }
        for i in &input.fields {
            if state.fields.contains(i) {
                errors.at(i, format!("duplicate name `{i}`: it is already a state"));
            }
        }
        let step = module.function("step", "step(x: &State, u: &Input, p: &Params) -> State", errors)?;
        let mut spec = ModelSpec {
            name: module.name.clone(),
            id: module.id(position),
            state,
            input,
            params: module.params.clone(),
            graph: Graph::new(),
            f: Vec::new(),
            fbar: Vec::new(),
        };
        let mut scope = Scope::default();
        let params = spec.params.clone();
        spec.bind(
            &mut scope,
            step,
            errors,
            &[("Params", &params, (spec.nx() + spec.nu()) as u32)],
        );
        let tail = lower_lets(&mut spec.graph, &mut scope, &step.block, errors)?;
        let state = spec.state.clone();
        spec.f = spec.lower_map(&mut scope, tail, &state, &Map::DYNAMICS, errors)?;
        // An input the dynamics never read cannot act: no barrier, cost or
        // terminal set could use it, and its columns would be idle. A typo,
        // most likely, so an error at the field.
        for (u, name) in spec.inputs().zip(&spec.input.fields) {
            if errors.is_empty() && !spec.graph.depends_on(&spec.f, u..u + 1) {
                errors.at(
                    name,
                    format!("input `{name}` never appears in `step`: the dynamics do not depend on it; remove it from `Input` or use it"),
                );
            }
        }
        let mut zero_inputs: Vec<Option<Id>> = vec![None; spec.next_var() as usize];
        let zero = spec.graph.constant(0.0);
        for u in spec.inputs() {
            zero_inputs[u as usize] = Some(zero);
        }
        spec.fbar = spec.graph.substitute(&spec.f, &zero_inputs);
        Some(spec)
    }

    /// The tail `State { px: ..., ... }` (or `Input { .. }`, `map` says
    /// which): one expression per field of `record`, in declaration order.
    pub fn lower_map(
        &mut self,
        scope: &mut Scope,
        tail: &Expr,
        record: &Record,
        map: &Map,
        errors: &mut Errors,
    ) -> Option<Vec<Id>> {
        let Map {
            function,
            record: ty,
            field: what,
            article,
            name: map_name,
            result,
        } = map;
        let Expr::Struct(lit) = tail else {
            errors.at(
                tail,
                format!("`{function}` must end with the {result} as `{ty} {{ name: expression, ... }}`, one field per {what}"),
            );
            return None;
        };
        let names = record.names();
        let mut f: Vec<Option<Id>> = vec![None; names.len()];
        let mut ok = true;
        for field in &lit.fields {
            let Member::Named(name) = &field.member else {
                errors.at(&field.member, format!("expected a named {what}"));
                ok = false;
                continue;
            };
            let value = lower(&mut self.graph, scope, &field.expr, errors);
            match names.iter().position(|n| name == n) {
                None => {
                    errors.at(
                        name,
                        format!(
                            "`{name}` is not {article} {what} of `{ty}` ({what}s: {})",
                            names.join(", ")
                        ),
                    );
                    ok = false;
                }
                Some(i) if f[i].is_some() => {
                    errors.at(name, format!("{what} `{name}` is given twice in {map_name}"));
                    ok = false;
                }
                Some(i) => {
                    ok &= value.is_some();
                    f[i] = Some(value.unwrap_or(self.graph.constant(0.0)));
                }
            }
        }
        if let Some(rest) = &lit.rest {
            errors.at(rest, format!("{map_name} must give every {what} explicitly (no `..`)"));
            ok = false;
        }
        let missing: Vec<&str> = names
            .iter()
            .zip(&f)
            .filter(|(_, v)| v.is_none())
            .map(|(n, _)| n.as_str())
            .collect();
        if !missing.is_empty() && lit.rest.is_none() {
            errors.at(
                &lit.path,
                format!(
                    "{map_name} has {} components but `{ty}` has {} {what}s: missing {}",
                    names.len() - missing.len(),
                    names.len(),
                    missing.iter().map(|m| format!("`{m}`")).collect::<Vec<_>>().join(", ")
                ),
            );
            ok = false;
        }
        if ok {
            Some(f.into_iter().flatten().collect())
        } else {
            None
        }
    }
}

/// What a function that ends in a struct literal maps to, for messages.
pub struct Map {
    /// The function (`step`).
    pub function: &'static str,
    /// The struct it ends with (`State`).
    pub record: &'static str,
    /// One of its fields (`state`).
    pub field: &'static str,
    pub article: &'static str,
    /// The map as a message calls it (`the dynamics map`).
    pub name: &'static str,
    /// What the function returns, in words (`next state`).
    pub result: &'static str,
}

impl Map {
    pub const DYNAMICS: Map = Map {
        function: "step",
        record: "State",
        field: "state",
        article: "a",
        name: "the dynamics map",
        result: "next state",
    };
    pub const BACKUP: Map = Map {
        function: "backup",
        record: "Input",
        field: "input",
        article: "an",
        name: "the backup",
        result: "input",
    };
}
