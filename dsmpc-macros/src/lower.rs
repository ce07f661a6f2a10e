//! Lowering Rust expressions (syn) into the expression graph, with errors at spans.

use crate::ast::Record;
use crate::errors::Errors;
use crate::ir::{Binary, Graph, Id, Unary};
use syn::{BinOp, Block, Expr, Ident, Lit, Pat, Stmt, UnOp};

const SUPPORTED: &str = "supported: literals, names, + - * /, unary minus, powi, powf, sqrt, sin, cos, \
tan, exp, ln, tanh, atan2, abs, min, max, field access such as `x.px`, and `let` bindings";

/// A struct argument in scope: `binding.field` is `Var(first + index)`.
pub struct RecordBinding {
    pub binding: Ident,
    pub type_name: String,
    pub record: Record,
    pub first: u32,
}

/// Names visible in a function body.
#[derive(Default)]
pub struct Scope {
    pub records: Vec<RecordBinding>,
    /// `let` bindings; `None` for one whose value had an error (already
    /// reported: its uses report nothing more).
    locals: Vec<(String, Option<Id>)>,
}

impl Scope {
    pub fn bind_record(&mut self, binding: Ident, type_name: &str, record: &Record, first: u32) {
        self.records.push(RecordBinding {
            binding,
            type_name: type_name.to_string(),
            record: record.clone(),
            first,
        });
    }

    /// `Some(None)`: a binding whose value had an error.
    fn local(&self, name: &str) -> Option<Option<Id>> {
        self.locals.iter().rev().find(|(n, _)| n == name).map(|&(_, id)| id)
    }
}

/// Lowers the `let` statements of a body; returns its tail expression.
pub fn lower_lets<'b>(g: &mut Graph, scope: &mut Scope, body: &'b Block, errors: &mut Errors) -> Option<&'b Expr> {
    let (mut tail, mut last_reported) = (None, false);
    for (i, stmt) in body.stmts.iter().enumerate() {
        let last = i + 1 == body.stmts.len();
        match stmt {
            Stmt::Local(local) => {
                let name = match &local.pat {
                    Pat::Ident(p) => Some(p.ident.clone()),
                    Pat::Type(t) => match &*t.pat {
                        Pat::Ident(p) => Some(p.ident.clone()),
                        _ => None,
                    },
                    _ => None,
                };
                let Some(name) = name else {
                    errors.at(&local.pat, "expected `let name = expression;`");
                    continue;
                };
                let Some(init) = &local.init else {
                    errors.at(local, format!("`let {name}` needs a value"));
                    continue;
                };
                if init.diverge.is_some() {
                    errors.at(local, format!("`let ... else` is not supported; {SUPPORTED}"));
                    continue;
                }
                let id = lower(g, scope, &init.expr, errors);
                scope.locals.push((name.to_string(), id));
            }
            Stmt::Expr(e, None) if last => tail = Some(e),
            Stmt::Expr(Expr::Return(_), _) => {
                errors.at(
                    stmt,
                    "`return` is not supported in a dsmpc declaration: end the body with the value itself \
                     (no `return`, no `;`)",
                );
                last_reported |= last;
            }
            other => {
                errors.at(
                    other,
                    format!("unsupported statement in a dsmpc declaration; {SUPPORTED}"),
                );
                last_reported |= last;
            }
        }
    }
    // A last statement already reported needs no second error for it.
    if tail.is_none() && !last_reported {
        errors.at(
            body.stmts
                .last()
                .map_or_else(|| quote::quote!({}), |s| quote::quote!(#s)),
            "the body must end with an expression (no `;` after it)",
        );
    }
    tail
}

/// Lowers one expression; records errors and returns `None` where it fails.
pub fn lower(g: &mut Graph, scope: &Scope, expr: &Expr, errors: &mut Errors) -> Option<Id> {
    match expr {
        Expr::Lit(l) => literal(g, &l.lit, errors),
        Expr::Paren(p) => lower(g, scope, &p.expr, errors),
        Expr::Group(p) => lower(g, scope, &p.expr, errors),
        Expr::Path(p) => {
            if let Some(id) = p.path.get_ident().and_then(|i| scope.local(&i.to_string())) {
                return id;
            }
            if let Some(value) = named_constant(&p.path) {
                return Some(g.constant(value));
            }
            let name = quote::quote!(#p).to_string().replace(' ', "");
            let hint = match scope.records.iter().find(|r| r.binding == name) {
                Some(r) => format!(
                    "; `{name}` is a `{}`: use one of its fields, e.g. `{name}.{}`",
                    r.type_name,
                    r.record.fields.first().map_or("field".into(), |f| f.to_string())
                ),
                None => String::new(),
            };
            errors.at(p, format!("unknown name `{name}`{hint}"));
            None
        }
        Expr::Field(f) => field(g, scope, f, errors),
        Expr::Unary(u) => {
            let a = lower(g, scope, &u.expr, errors)?;
            match u.op {
                UnOp::Neg(_) => Some(g.neg(a)),
                _ => {
                    errors.at(u, format!("unsupported operator; {SUPPORTED}"));
                    None
                }
            }
        }
        Expr::Binary(b) => {
            let l = lower(g, scope, &b.left, errors);
            let r = lower(g, scope, &b.right, errors);
            let op = match b.op {
                BinOp::Add(_) => Binary::Add,
                BinOp::Sub(_) => Binary::Sub,
                BinOp::Mul(_) => Binary::Mul,
                BinOp::Div(_) => Binary::Div,
                _ => {
                    errors.at(b.op, format!("unsupported operator; {SUPPORTED}"));
                    return None;
                }
            };
            Some(g.binary(op, l?, r?))
        }
        Expr::MethodCall(m) => {
            let mut args: Vec<&Expr> = vec![&m.receiver];
            args.extend(m.args.iter());
            call(g, scope, &m.method, &args, expr, errors)
        }
        Expr::Call(c) => {
            // `f64::sqrt(a)`, `f64::max(a, b)`: the same functions in path form.
            let name = match &*c.func {
                Expr::Path(p) if p.path.segments.len() == 2 && p.path.segments[0].ident == "f64" => {
                    Some(p.path.segments[1].ident.clone())
                }
                _ => None,
            };
            let Some(name) = name else {
                errors.at(&c.func, format!("unsupported function call; {SUPPORTED}"));
                return None;
            };
            let args: Vec<&Expr> = c.args.iter().collect();
            call(g, scope, &name, &args, expr, errors)
        }
        other => {
            errors.at(
                other,
                format!("unsupported expression in a dsmpc declaration; {SUPPORTED}"),
            );
            None
        }
    }
}

fn literal(g: &mut Graph, lit: &Lit, errors: &mut Errors) -> Option<Id> {
    let value = match lit {
        Lit::Float(f) => f.base10_parse::<f64>(),
        Lit::Int(i) => i.base10_parse::<f64>(),
        other => {
            errors.at(other, "expected a number");
            return None;
        }
    };
    match value {
        Ok(v) => Some(g.constant(v)),
        Err(e) => {
            errors.push(e);
            None
        }
    }
}

/// `PI`, `E`, `TAU` from `std::f64::consts` (any path ending in `consts::NAME`).
fn named_constant(path: &syn::Path) -> Option<f64> {
    let segments: Vec<String> = path.segments.iter().map(|s| s.ident.to_string()).collect();
    let (last, before) = segments.split_last()?;
    if before.last().map(String::as_str) != Some("consts") {
        return None;
    }
    match last.as_str() {
        "PI" => Some(std::f64::consts::PI),
        "E" => Some(std::f64::consts::E),
        "TAU" => Some(std::f64::consts::TAU),
        _ => None,
    }
}

fn field(g: &mut Graph, scope: &Scope, f: &syn::ExprField, errors: &mut Errors) -> Option<Id> {
    let base = match &*f.base {
        Expr::Path(p) => p.path.get_ident().cloned(),
        _ => None,
    };
    let Some(base) = base else {
        errors.at(
            &f.base,
            format!("field access must be on an argument, e.g. `x.px`; {SUPPORTED}"),
        );
        return None;
    };
    let Some(rec) = scope.records.iter().find(|r| r.binding == base) else {
        errors.at(&base, format!("unknown name `{base}`"));
        return None;
    };
    let syn::Member::Named(name) = &f.member else {
        errors.at(&f.member, format!("`{}` has named fields", rec.type_name));
        return None;
    };
    match rec.record.fields.iter().position(|x| x == name) {
        Some(i) => Some(g.var(rec.first + i as u32)),
        None => {
            let known = rec.record.names().join(", ");
            let known = if known.is_empty() {
                "no fields".to_string()
            } else {
                format!("fields {known}")
            };
            errors.at(name, format!("unknown field `{name}`: `{}` has {known}", rec.type_name));
            None
        }
    }
}

/// One of the supported functions, called with `args` (receiver first).
fn call(g: &mut Graph, scope: &Scope, name: &Ident, args: &[&Expr], whole: &Expr, errors: &mut Errors) -> Option<Id> {
    let unary = match name.to_string().as_str() {
        "sqrt" => Some(Unary::Sqrt),
        "sin" => Some(Unary::Sin),
        "cos" => Some(Unary::Cos),
        "tan" => Some(Unary::Tan),
        "exp" => Some(Unary::Exp),
        "ln" => Some(Unary::Ln),
        "tanh" => Some(Unary::Tanh),
        "abs" => Some(Unary::Abs),
        _ => None,
    };
    let binary = match name.to_string().as_str() {
        "powf" => Some(Binary::Powf),
        "atan2" => Some(Binary::Atan2),
        "min" => Some(Binary::Min),
        "max" => Some(Binary::Max),
        _ => None,
    };
    let expected = if unary.is_some() {
        1
    } else if binary.is_some() || name == "powi" {
        2
    } else {
        0
    };
    if expected == 0 {
        errors.at(name, format!("unsupported function `{name}`; {SUPPORTED}"));
        return None;
    }
    if args.len() != expected {
        errors.at(whole, format!("`{name}` takes {} argument(s)", expected - 1));
        return None;
    }
    if name == "powi" {
        let base = lower(g, scope, args[0], errors);
        let n = int_literal(args[1]);
        if n.is_none() {
            errors.at(
                args[1],
                "the exponent of `powi` must be an integer literal, e.g. `x.powi(3)`; use `powf` for other exponents",
            );
        }
        return Some(g.powi(base?, n?));
    }
    let a = lower(g, scope, args[0], errors);
    if let Some(op) = unary {
        return Some(g.unary(op, a?));
    }
    let b = lower(g, scope, args[1], errors);
    Some(g.binary(binary?, a?, b?))
}

fn int_literal(e: &Expr) -> Option<i32> {
    match e {
        Expr::Lit(syn::ExprLit { lit: Lit::Int(i), .. }) => i.base10_parse().ok(),
        Expr::Unary(syn::ExprUnary {
            op: UnOp::Neg(_), expr, ..
        }) => int_literal(expr).map(|n| -n),
        Expr::Paren(p) => int_literal(&p.expr),
        Expr::Group(p) => int_literal(&p.expr),
        _ => None,
    }
}
