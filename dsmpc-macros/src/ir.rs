//! The symbolic expression graph: a hash-consed DAG with simplifying constructors.
//!
//! Nodes live in one arena and children are always created before their
//! parents, so ascending [`Id`] order is a topological order (as in egg's
//! `RecExpr` or CasADi's SX algorithm). Equal subexpressions get equal ids,
//! which is what makes composition and code generation share work.

use std::collections::HashMap;

/// Index of a node in a [`Graph`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Id(pub u32);

/// Functions of one argument.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Unary {
    Neg,
    Sqrt,
    Sin,
    Cos,
    Tan,
    Exp,
    Ln,
    Tanh,
    Abs,
    /// Sign of the argument (-1, 0, 1); appears in derivatives of abs, min, max.
    Signum,
}

/// Functions of two arguments.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Binary {
    Add,
    Sub,
    Mul,
    Div,
    Powf,
    Atan2,
    Min,
    Max,
}

/// One node of the graph.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Node {
    /// A literal, stored by its bits so nodes can be hashed.
    Const(u64),
    /// A symbol: state, input, parameter, class-K gain, ...
    Var(u32),
    Unary(Unary, Id),
    Binary(Binary, Id, Id),
    Powi(Id, i32),
}

impl Unary {
    /// Value of the function at `a`.
    pub fn apply(self, a: f64) -> f64 {
        match self {
            Unary::Neg => -a,
            Unary::Sqrt => a.sqrt(),
            Unary::Sin => a.sin(),
            Unary::Cos => a.cos(),
            Unary::Tan => a.tan(),
            Unary::Exp => a.exp(),
            Unary::Ln => a.ln(),
            Unary::Tanh => a.tanh(),
            Unary::Abs => a.abs(),
            Unary::Signum => signum(a),
        }
    }

    /// Whether the function is continuously differentiable where defined.
    pub fn is_smooth(self) -> bool {
        !matches!(self, Unary::Abs | Unary::Signum)
    }
}

impl Binary {
    /// Value of the function at `(a, b)`.
    pub fn apply(self, a: f64, b: f64) -> f64 {
        match self {
            Binary::Add => a + b,
            Binary::Sub => a - b,
            Binary::Mul => a * b,
            Binary::Div => a / b,
            Binary::Powf => a.powf(b),
            Binary::Atan2 => a.atan2(b),
            Binary::Min => a.min(b),
            Binary::Max => a.max(b),
        }
    }

    /// Whether the function is continuously differentiable where defined.
    pub fn is_smooth(self) -> bool {
        !matches!(self, Binary::Min | Binary::Max)
    }

    fn is_commutative(self) -> bool {
        matches!(self, Binary::Add | Binary::Mul | Binary::Min | Binary::Max)
    }
}

/// Sign with `signum(0) = 0`, unlike `f64::signum`; generated code uses the same rule.
pub fn signum(a: f64) -> f64 {
    if a > 0.0 {
        1.0
    } else if a < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// The arena of hash-consed nodes.
#[derive(Default)]
pub struct Graph {
    nodes: Vec<Node>,
    index: HashMap<Node, Id>,
}

impl Graph {
    pub fn new() -> Self {
        Self::default()
    }

    /// Number of distinct nodes created so far.
    #[cfg(test)]
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    pub fn node(&self, id: Id) -> Node {
        self.nodes[id.0 as usize]
    }

    fn intern(&mut self, node: Node) -> Id {
        if let Some(&id) = self.index.get(&node) {
            return id;
        }
        let id = Id(self.nodes.len() as u32);
        self.nodes.push(node);
        self.index.insert(node, id);
        id
    }

    pub fn constant(&mut self, value: f64) -> Id {
        // One node for 0.0 and -0.0, so `x - x` and `0 * x` meet.
        let value = if value == 0.0 { 0.0 } else { value };
        self.intern(Node::Const(value.to_bits()))
    }

    pub fn var(&mut self, index: u32) -> Id {
        self.intern(Node::Var(index))
    }

    /// The literal value of `id`, if it is a constant.
    pub fn as_const(&self, id: Id) -> Option<f64> {
        match self.node(id) {
            Node::Const(bits) => Some(f64::from_bits(bits)),
            _ => None,
        }
    }

    pub fn is_zero(&self, id: Id) -> bool {
        self.as_const(id) == Some(0.0)
    }

    fn is_const(&self, id: Id, value: f64) -> bool {
        self.as_const(id) == Some(value)
    }

    pub fn unary(&mut self, op: Unary, a: Id) -> Id {
        if let Some(c) = self.as_const(a) {
            return self.constant(op.apply(c));
        }
        match (op, self.node(a)) {
            (Unary::Neg, Node::Unary(Unary::Neg, inner)) => inner,
            (Unary::Neg, Node::Binary(Binary::Sub, x, y)) => self.binary(Binary::Sub, y, x),
            (Unary::Abs, Node::Unary(Unary::Abs | Unary::Neg, inner)) => self.unary(Unary::Abs, inner),
            _ => self.intern(Node::Unary(op, a)),
        }
    }

    pub fn binary(&mut self, op: Binary, a: Id, b: Id) -> Id {
        if let (Some(x), Some(y)) = (self.as_const(a), self.as_const(b)) {
            return self.constant(op.apply(x, y));
        }
        if let Some(id) = self.simplify_binary(op, a, b) {
            return id;
        }
        let (a, b) = if op.is_commutative() && b < a { (b, a) } else { (a, b) };
        self.intern(Node::Binary(op, a, b))
    }

    /// Identities that remove a node: 0 and 1 rules, x - x, negation folding.
    fn simplify_binary(&mut self, op: Binary, a: Id, b: Id) -> Option<Id> {
        let neg_of = |g: &Self, id: Id| match g.node(id) {
            Node::Unary(Unary::Neg, inner) => Some(inner),
            _ => None,
        };
        match op {
            Binary::Add => {
                if self.is_zero(a) {
                    return Some(b);
                }
                if self.is_zero(b) {
                    return Some(a);
                }
                if let Some(nb) = neg_of(self, b) {
                    return Some(self.binary(Binary::Sub, a, nb));
                }
                if let Some(na) = neg_of(self, a) {
                    return Some(self.binary(Binary::Sub, b, na));
                }
                None
            }
            Binary::Sub => {
                if a == b {
                    return Some(self.constant(0.0));
                }
                if self.is_zero(b) {
                    return Some(a);
                }
                if self.is_zero(a) {
                    return Some(self.unary(Unary::Neg, b));
                }
                if let Some(nb) = neg_of(self, b) {
                    return Some(self.binary(Binary::Add, a, nb));
                }
                None
            }
            Binary::Mul => {
                if self.is_zero(a) || self.is_zero(b) {
                    return Some(self.constant(0.0));
                }
                if self.is_const(a, 1.0) {
                    return Some(b);
                }
                if self.is_const(b, 1.0) {
                    return Some(a);
                }
                if self.is_const(a, -1.0) {
                    return Some(self.unary(Unary::Neg, b));
                }
                if self.is_const(b, -1.0) {
                    return Some(self.unary(Unary::Neg, a));
                }
                if a == b {
                    return Some(self.powi(a, 2));
                }
                None
            }
            Binary::Div => {
                if self.is_zero(a) {
                    return Some(self.constant(0.0));
                }
                if self.is_const(b, 1.0) {
                    return Some(a);
                }
                if a == b {
                    return Some(self.constant(1.0));
                }
                None
            }
            Binary::Powf => {
                if let Some(e) = self.as_const(b) {
                    if e == e.trunc() && e.abs() <= 64.0 {
                        return Some(self.powi(a, e as i32));
                    }
                    if e == 0.5 {
                        return Some(self.unary(Unary::Sqrt, a));
                    }
                }
                None
            }
            Binary::Min | Binary::Max => (a == b).then_some(a),
            Binary::Atan2 => None,
        }
    }

    pub fn powi(&mut self, a: Id, n: i32) -> Id {
        if let Some(c) = self.as_const(a) {
            return self.constant(c.powi(n));
        }
        match n {
            0 => self.constant(1.0),
            1 => a,
            _ => match self.node(a) {
                Node::Powi(inner, m) if m.checked_mul(n).is_some() => self.powi(inner, m * n),
                _ => self.intern(Node::Powi(a, n)),
            },
        }
    }

    pub fn add(&mut self, a: Id, b: Id) -> Id {
        self.binary(Binary::Add, a, b)
    }

    pub fn sub(&mut self, a: Id, b: Id) -> Id {
        self.binary(Binary::Sub, a, b)
    }

    pub fn mul(&mut self, a: Id, b: Id) -> Id {
        self.binary(Binary::Mul, a, b)
    }

    pub fn div(&mut self, a: Id, b: Id) -> Id {
        self.binary(Binary::Div, a, b)
    }

    pub fn neg(&mut self, a: Id) -> Id {
        self.unary(Unary::Neg, a)
    }

    /// Replaces variables by expressions, sharing the rebuilt nodes.
    ///
    /// `map[v]` is the replacement of `Var(v)`; `None` keeps the variable.
    pub fn substitute(&mut self, roots: &[Id], map: &[Option<Id>]) -> Vec<Id> {
        let mut memo: HashMap<Id, Id> = HashMap::new();
        roots.iter().map(|&r| self.substitute_one(r, map, &mut memo)).collect()
    }

    fn substitute_one(&mut self, root: Id, map: &[Option<Id>], memo: &mut HashMap<Id, Id>) -> Id {
        // Iterative post-order over the reachable nodes, in id (= topological) order.
        for id in self.reachable(&[root]) {
            if memo.contains_key(&id) {
                continue;
            }
            let new = match self.node(id) {
                Node::Const(_) => id,
                Node::Var(v) => map.get(v as usize).copied().flatten().unwrap_or(id),
                Node::Unary(op, a) => {
                    let a = memo[&a];
                    self.unary(op, a)
                }
                Node::Binary(op, a, b) => {
                    let (a, b) = (memo[&a], memo[&b]);
                    self.binary(op, a, b)
                }
                Node::Powi(a, n) => {
                    let a = memo[&a];
                    self.powi(a, n)
                }
            };
            memo.insert(id, new);
        }
        memo[&root]
    }

    /// Children of a node.
    pub fn children(&self, id: Id) -> impl Iterator<Item = Id> {
        let (a, b) = match self.node(id) {
            Node::Const(_) | Node::Var(_) => (None, None),
            Node::Unary(_, a) | Node::Powi(a, _) => (Some(a), None),
            Node::Binary(_, a, b) => (Some(a), Some(b)),
        };
        a.into_iter().chain(b)
    }

    /// All nodes reachable from `roots`, in ascending (topological) order.
    pub fn reachable(&self, roots: &[Id]) -> Vec<Id> {
        let mut seen = vec![false; self.nodes.len()];
        let mut stack: Vec<Id> = roots.to_vec();
        while let Some(id) = stack.pop() {
            if std::mem::replace(&mut seen[id.0 as usize], true) {
                continue;
            }
            stack.extend(self.children(id));
        }
        (0..self.nodes.len() as u32)
            .map(Id)
            .filter(|id| seen[id.0 as usize])
            .collect()
    }

    /// Whether any node reachable from `roots` is `Var(v)` for a `v` in `vars`.
    pub fn depends_on(&self, roots: &[Id], vars: std::ops::Range<u32>) -> bool {
        self.reachable(roots)
            .into_iter()
            .any(|id| matches!(self.node(id), Node::Var(v) if vars.contains(&v)))
    }

    /// Whether every operation reachable from `roots` is smooth.
    pub fn is_smooth(&self, roots: &[Id]) -> bool {
        self.reachable(roots).into_iter().all(|id| match self.node(id) {
            Node::Unary(op, _) => op.is_smooth(),
            Node::Binary(op, _, _) => op.is_smooth(),
            _ => true,
        })
    }

    /// Evaluates `roots` with `vars[v]` as the value of `Var(v)`.
    #[cfg(test)]
    pub fn eval(&self, roots: &[Id], vars: &[f64]) -> Vec<f64> {
        let order = self.reachable(roots);
        let mut value: HashMap<Id, f64> = HashMap::with_capacity(order.len());
        for id in order {
            let v = match self.node(id) {
                Node::Const(bits) => f64::from_bits(bits),
                Node::Var(i) => vars[i as usize],
                Node::Unary(op, a) => op.apply(value[&a]),
                Node::Binary(op, a, b) => op.apply(value[&a], value[&b]),
                Node::Powi(a, n) => value[&a].powi(n),
            };
            value.insert(id, v);
        }
        roots.iter().map(|r| value[r]).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_expressions_share_one_node() {
        let mut g = Graph::new();
        let (x, y) = (g.var(0), g.var(1));
        let a = g.mul(x, y);
        let b = g.mul(y, x);
        assert_eq!(a, b);
        let before = g.len();
        let _ = g.add(a, b);
        let _ = g.add(b, a);
        assert_eq!(g.len(), before + 1);
    }

    #[test]
    fn identities_remove_nodes() {
        let mut g = Graph::new();
        let x = g.var(0);
        let zero = g.constant(0.0);
        let one = g.constant(1.0);
        assert_eq!(g.sub(x, x), zero);
        assert_eq!(g.mul(x, zero), zero);
        assert_eq!(g.mul(one, x), x);
        assert_eq!(g.add(zero, x), x);
        let nx = g.neg(x);
        assert_eq!(g.neg(nx), x);
        assert_eq!(g.div(x, x), one);
    }

    #[test]
    fn substitution_composes() {
        let mut g = Graph::new();
        let x = g.var(0);
        let two = g.constant(2.0);
        let f = g.mul(two, x); // f(x) = 2x
        let ff = g.substitute(&[f], &[Some(f)])[0]; // f(f(x)) = 4x
        assert_eq!(g.eval(&[ff], &[3.0]), vec![12.0]);
    }
}
