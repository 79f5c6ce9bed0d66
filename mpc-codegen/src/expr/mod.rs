//! The symbolic engine: expressions as a hash-consed DAG in one arena.
//!
//! A [`Graph`] owns every expression node. Nodes are stored in a flat `Vec` and referred to by
//! [`ExprId`]; **a node's children always have smaller ids than the node itself** (children
//! precede parents), so a pass over ids in ascending order is a topological order. The invariant
//! is checked by `debug_assert!` whenever a node is interned. Identical nodes are interned once
//! (hash-consing), so equal subterms are one node and common-subexpression elimination falls out
//! of emission.
//!
//! Every node is built through the smart constructors ([`Graph::add`], [`Graph::mul`], …), which
//! keep expressions in a canonical n-ary form (see [`Node`]): constants folded, neutral and
//! absorbing elements removed, like terms and integer powers collected, terms sorted. Two
//! expressions that are equal in this form are the same [`ExprId`].
//!
//! Used by the feedback-linearization compiler for the Lie derivatives of the seed's
//! (2.166)–(2.172) and by the MPC compiler for the Jacobians of its linearisation.
//!
//! ```
//! use mpc_codegen::expr::{EmitOptions, Graph};
//! use quote::{format_ident, quote};
//!
//! // The seed's (2.162): x1' = x1² + x2, x2' = x1 + u, y = x1.
//! let mut g = Graph::new();
//! let x: Vec<String> = vec!["x1".into(), "x2".into()];
//! let f = vec![
//!     g.parse(&syn::parse_quote!(x1.powi(2) + x2), &x).unwrap(),
//!     g.parse(&syn::parse_quote!(x1), &x).unwrap(),
//! ];
//! let h = g.var("x1");
//! let lf_h = g.lie_derivative(h, &f, &x); // (2.166)
//! let lf2_h = g.lie_derivative(lf_h, &f, &x);
//! assert_eq!(g.to_math(lf2_h), "2*x1*(x1^2 + x2) + x1");
//! assert_eq!(g.eval(lf2_h, &|v| (v == "x1").then_some(1.0).or(Some(2.0))).unwrap(), 7.0);
//!
//! let var = |n: &str| { let i = format_ident!("{}", n); quote!(#i) };
//! let out = g.emit_rust(&[lf2_h], &EmitOptions { var: &var, temp_prefix: "__mpc_t" });
//! assert_eq!(
//!     out.roots[0].to_string(),
//!     quote!(x1 * (T::lit(1.0_f64) + T::lit(2.0_f64) * (x1 * x1 + x2))).to_string()
//! );
//! assert_eq!(out.ops, 5);
//! ```

#![warn(missing_docs)]

mod diff;
mod emit;
mod eval;
pub mod jet;
mod parse;
mod print;
mod simplify;
mod taylor;
mod text;
mod zero;

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hash, Hasher};

pub use emit::{EmitOptions, Emitted, MAX_INLINE_DEPTH, MAX_LETS};
pub use eval::EvalError;
pub use parse::{ACCEPTED, CONSTS, MAX_NESTING, did_you_mean};
pub use simplify::RULES;
pub use taylor::{AdPowers, Dual};
pub use text::MathError;
pub use zero::ZERO_RTOL;

/// Handle of one node in a [`Graph`]. Ids are only meaningful for the graph that made them.
#[derive(Copy, Clone, PartialEq, Eq, Hash, Debug, PartialOrd, Ord)]
pub struct ExprId(u32);

impl ExprId {
    /// The position of the node in its graph's arena.
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// Elementary functions of one argument.
#[derive(Copy, Clone, PartialEq, Eq, Hash, Debug, PartialOrd, Ord)]
pub enum Func {
    /// Sine.
    Sin,
    /// Cosine.
    Cos,
    /// Tangent.
    Tan,
    /// Natural exponential.
    Exp,
    /// Natural logarithm.
    Ln,
    /// Square root.
    Sqrt,
    /// Absolute value.
    Abs,
    /// Hyperbolic tangent.
    Tanh,
}

impl Func {
    /// All functions, in declaration order.
    pub const ALL: [Func; 8] = [
        Func::Sin,
        Func::Cos,
        Func::Tan,
        Func::Exp,
        Func::Ln,
        Func::Sqrt,
        Func::Abs,
        Func::Tanh,
    ];

    /// The Rust method name (`sin`, `ln`, …), also the name accepted by the parsers.
    pub fn name(self) -> &'static str {
        match self {
            Func::Sin => "sin",
            Func::Cos => "cos",
            Func::Tan => "tan",
            Func::Exp => "exp",
            Func::Ln => "ln",
            Func::Sqrt => "sqrt",
            Func::Abs => "abs",
            Func::Tanh => "tanh",
        }
    }

    /// The function named `name` (Rust method names; `log` is also accepted for `ln`).
    pub fn from_name(name: &str) -> Option<Func> {
        Func::ALL
            .into_iter()
            .find(|f| f.name() == name)
            .or(if name == "log" { Some(Func::Ln) } else { None })
    }

    /// Evaluates the function in `f64`.
    pub fn apply(self, x: f64) -> f64 {
        match self {
            Func::Sin => x.sin(),
            Func::Cos => x.cos(),
            Func::Tan => x.tan(),
            Func::Exp => x.exp(),
            Func::Ln => x.ln(),
            Func::Sqrt => x.sqrt(),
            Func::Abs => x.abs(),
            Func::Tanh => x.tanh(),
        }
    }
}

/// One node of the arena, in canonical form.
///
/// - `Add(terms, c)` is `c + Σ kᵢ·tᵢ`: the terms are sorted by id, distinct, with non-zero
///   finite coefficients, and no term is a constant or an `Add`. A scaled term `k·t` is an `Add`
///   with one term and `c = 0`; `-t` is `Add([(t, -1)], 0)`.
/// - `Mul(factors)` is `Π bᵢ^nᵢ` with integer exponents (`x/y` is `x·y⁻¹`): bases sorted by id,
///   distinct, non-zero exponents, no base is a constant, a `Mul` or a scaled term, and there is
///   never a coefficient (coefficients live in `Add`).
/// - `Pow(a, b)` is a real power whose exponent is not an integer constant (except `c^n` for a
///   constant `c` whose power is not finite, such as `0⁻¹`, kept unevaluated).
#[derive(Clone, Debug)]
pub enum Node {
    /// A finite constant (never `-0.0`).
    Const(f64),
    /// A variable, by name.
    Var(Box<str>),
    /// `c + Σ kᵢ·tᵢ`.
    Add(Box<[(ExprId, f64)]>, f64),
    /// `Π bᵢ^nᵢ`.
    Mul(Box<[(ExprId, i32)]>),
    /// `a^b` with `b` not an integer constant.
    Pow(ExprId, ExprId),
    /// `f(a)`.
    Func(Func, ExprId),
    /// `atan2(y, x)`: the angle of the point `(x, y)`.
    Atan2(ExprId, ExprId),
}

impl Node {
    /// The children of the node, in order.
    pub fn children(&self) -> Vec<ExprId> {
        let mut v = Vec::new();
        self.for_each_child(|c| v.push(c));
        v
    }

    /// Calls `f` on each child.
    pub fn for_each_child(&self, mut f: impl FnMut(ExprId)) {
        match self {
            Node::Const(_) | Node::Var(_) => {}
            Node::Add(ts, _) => ts.iter().for_each(|&(t, _)| f(t)),
            Node::Mul(fs) => fs.iter().for_each(|&(b, _)| f(b)),
            Node::Pow(a, b) | Node::Atan2(a, b) => {
                f(*a);
                f(*b);
            }
            Node::Func(_, a) => f(*a),
        }
    }
}

impl PartialEq for Node {
    fn eq(&self, other: &Self) -> bool {
        match (self, other) {
            (Node::Const(a), Node::Const(b)) => a.to_bits() == b.to_bits(),
            (Node::Var(a), Node::Var(b)) => a == b,
            (Node::Add(a, c), Node::Add(b, d)) => {
                c.to_bits() == d.to_bits()
                    && a.len() == b.len()
                    && a.iter()
                        .zip(b.iter())
                        .all(|(x, y)| x.0 == y.0 && x.1.to_bits() == y.1.to_bits())
            }
            (Node::Mul(a), Node::Mul(b)) => a == b,
            (Node::Pow(a, b), Node::Pow(c, d)) => a == c && b == d,
            (Node::Func(f, a), Node::Func(g, b)) => f == g && a == b,
            (Node::Atan2(a, b), Node::Atan2(c, d)) => a == c && b == d,
            _ => false,
        }
    }
}

impl Eq for Node {}

impl Hash for Node {
    fn hash<H: Hasher>(&self, h: &mut H) {
        std::mem::discriminant(self).hash(h);
        match self {
            Node::Const(v) => v.to_bits().hash(h),
            Node::Var(n) => n.hash(h),
            Node::Add(ts, c) => {
                c.to_bits().hash(h);
                for (t, k) in ts.iter() {
                    t.hash(h);
                    k.to_bits().hash(h);
                }
            }
            Node::Mul(fs) => fs.hash(h),
            Node::Pow(a, b) | Node::Atan2(a, b) => {
                a.hash(h);
                b.hash(h);
            }
            Node::Func(f, a) => {
                f.hash(h);
                a.hash(h);
            }
        }
    }
}

/// A small fast hasher (FxHash) for the interning tables; keys are trusted.
#[derive(Default, Clone, Copy)]
pub(crate) struct FxHasher(u64);

impl Hasher for FxHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for chunk in bytes.chunks(8) {
            let mut b = [0u8; 8];
            b[..chunk.len()].copy_from_slice(chunk);
            self.write_u64(u64::from_le_bytes(b));
        }
    }
    fn write_u8(&mut self, i: u8) {
        self.write_u64(i as u64)
    }
    fn write_u32(&mut self, i: u32) {
        self.write_u64(i as u64)
    }
    fn write_i32(&mut self, i: i32) {
        self.write_u64(i as u32 as u64)
    }
    fn write_usize(&mut self, i: usize) {
        self.write_u64(i as u64)
    }
    fn write_u64(&mut self, i: u64) {
        self.0 = (self.0.rotate_left(5) ^ i).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
}

pub(crate) type FxMap<K, V> = HashMap<K, V, BuildHasherDefault<FxHasher>>;

/// The arena of expression nodes, with hash-consing (see the [module docs](self)).
#[derive(Clone, Default)]
pub struct Graph {
    nodes: Vec<Node>,
    /// Per node: its value when it has no variables (`None` otherwise), and whether it is
    /// *poisoned*: it has a non-finite constant part (a non-finite constant, coefficient or
    /// variable-free subterm such as `0⁻¹` or `ln 0`). Folding never turns a poisoned term into a
    /// number: an absorbing zero or a cancellation meeting one gives NaN instead.
    meta: Vec<(Option<f64>, bool)>,
    table: FxMap<Node, ExprId>,
    /// Memo of [`Graph::simplify`]: node → simplified node.
    simplified: FxMap<ExprId, ExprId>,
    /// Memo of derivatives: (node, variable) → derivative.
    derivs: FxMap<(ExprId, ExprId), ExprId>,
    /// Centres of the zero test's sample points (operating point, nominal parameters).
    zero_centre: FxMap<String, f64>,
}

impl std::fmt::Debug for Graph {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Graph")
            .field("nodes", &self.nodes.len())
            .finish()
    }
}

impl Graph {
    /// An empty graph.
    pub fn new() -> Self {
        Self::default()
    }

    /// Number of nodes in the arena.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Whether the arena is empty.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// The node behind an id.
    pub fn node(&self, e: ExprId) -> &Node {
        &self.nodes[e.index()]
    }

    /// Interns a node that is already in canonical form.
    fn intern(&mut self, n: Node) -> ExprId {
        // One NaN constant, whatever its sign and payload bits (0/0 computes a negative NaN,
        // "nan" parses as a positive one), so that printing and re-parsing finds the same node.
        let n = match n {
            Node::Const(v) if v.is_nan() => Node::Const(f64::NAN),
            other => other,
        };
        if let Some(&id) = self.table.get(&n) {
            return id;
        }
        let id = ExprId(u32::try_from(self.nodes.len()).expect("expression arena overflow"));
        #[cfg(debug_assertions)]
        n.for_each_child(|c| debug_assert!(c < id, "children must precede parents"));
        let meta = self.meta_of(&n);
        self.meta.push(meta);
        self.nodes.push(n.clone());
        self.table.insert(n, id);
        id
    }

    /// Value (when variable-free) and poison flag of a node about to be interned.
    fn meta_of(&self, n: &Node) -> (Option<f64>, bool) {
        let mut poisoned = false;
        let mut free = true;
        n.for_each_child(|c| {
            let (v, p) = self.meta[c.index()];
            poisoned |= p;
            free &= v.is_some();
        });
        match n {
            Node::Var(_) => return (None, false),
            Node::Const(v) => return (Some(*v), !v.is_finite()),
            Node::Add(ts, c) => {
                poisoned |= !c.is_finite() || ts.iter().any(|t| !t.1.is_finite());
            }
            _ => {}
        }
        let value =
            free.then(|| eval::eval_node(n, |c| self.meta[c.index()].0.unwrap_or(f64::NAN)));
        poisoned |= value.is_some_and(|v| !v.is_finite());
        (value, poisoned)
    }

    /// Whether `e` has a non-finite constant part (see [`Graph::nan`]): `1/0`, `ln 0`, `√-1`,
    /// a coefficient that overflowed. Such a term is never folded into a number.
    pub fn is_poisoned(&self, e: ExprId) -> bool {
        self.meta[e.index()].1
    }

    /// The value of `e` if it has no variables (folded constants, and the unevaluated
    /// non-finite ones such as `0⁻¹`).
    pub fn constant_value(&self, e: ExprId) -> Option<f64> {
        self.meta[e.index()].0
    }

    /// The constant NaN: what absorbing elements and cancellations give when they meet a
    /// poisoned term (`0 · (1/0)`, `(1/0) − (1/0)`), so evaluation reports it.
    pub fn nan(&mut self) -> ExprId {
        self.constant(f64::NAN)
    }

    /// The variable `name`.
    pub fn var(&mut self, name: &str) -> ExprId {
        self.intern(Node::Var(name.into()))
    }

    /// The constant `v`. A non-finite `v` is kept as given (evaluation then reports it).
    pub fn constant(&mut self, v: f64) -> ExprId {
        // -0.0 and 0.0 are one constant.
        let v = if v == 0.0 { 0.0 } else { v };
        self.intern(Node::Const(v))
    }

    /// `Some(v)` if `e` is the constant `v`.
    pub fn is_constant(&self, e: ExprId) -> Option<f64> {
        match self.node(e) {
            Node::Const(v) => Some(*v),
            _ => None,
        }
    }

    /// The name of `e` if it is a variable.
    pub fn as_var(&self, e: ExprId) -> Option<&str> {
        match self.node(e) {
            Node::Var(n) => Some(n),
            _ => None,
        }
    }

    /// All nodes reachable from `roots` (roots included), in ascending id order, which is a
    /// topological order (children first).
    pub fn reachable(&self, roots: &[ExprId]) -> Vec<ExprId> {
        let mut seen = vec![false; self.nodes.len()];
        let mut stack: Vec<ExprId> = roots.to_vec();
        let mut out = Vec::new();
        while let Some(e) = stack.pop() {
            if std::mem::replace(&mut seen[e.index()], true) {
                continue;
            }
            out.push(e);
            self.node(e).for_each_child(|c| {
                if !seen[c.index()] {
                    stack.push(c)
                }
            });
        }
        out.sort_unstable();
        out
    }

    /// Whether `e` depends on the variable `var`.
    pub fn depends_on(&self, e: ExprId, var: &str) -> bool {
        self.reachable(&[e])
            .into_iter()
            .any(|n| matches!(self.node(n), Node::Var(v) if &**v == var))
    }

    /// The names of the variables `e` depends on, sorted.
    pub fn variables(&self, e: ExprId) -> Vec<String> {
        let mut v: Vec<String> = self
            .reachable(&[e])
            .into_iter()
            .filter_map(|n| self.as_var(n).map(str::to_owned))
            .collect();
        v.sort();
        v
    }
}
