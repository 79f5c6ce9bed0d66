//! Rust emission with common-subexpression elimination.
//!
//! The canonical n-ary DAG is first *lowered* to a hash-consed DAG of binary operations
//! (`a + b`, `a - b`, `a * b`, `a / b`, `-a`, `a.powi(n)`, `a.powf(b)`, `a.f()`, `a.atan2(b)`), so
//! that sharing is found at the level of the operations actually emitted (a power `x²` used by
//! several products, a quotient used by several sums). Every lowered operation used more than
//! once is bound once by `let`, in dependency order. The op count is that of
//! `sympy.count_ops`: each `+ - * /`, negation, power and function call counts one.

use super::{ExprId, Func, FxMap, Graph, Node};
use proc_macro2::{Delimiter, Ident, Span, TokenStream, TokenTree};
use quote::{format_ident, quote};

/// How [`Graph::emit_rust`] writes variables and temporaries.
pub struct EmitOptions<'a> {
    /// Tokens for a variable, e.g. `x1` → `x[0]` or a user-spanned ident bound by the caller.
    pub var: &'a dyn Fn(&str) -> TokenStream,
    /// Prefix for CSE temporaries (`__mpc_t` → `__mpc_t0`, `__mpc_t1`, …).
    pub temp_prefix: &'a str,
}

/// Rust code for several expressions, generic over `T: ::mpc::__private::Real`.
#[derive(Debug, Clone)]
pub struct Emitted {
    /// `let __mpc_tK = …;` statements, in dependency order.
    pub lets: Vec<TokenStream>,
    /// One expression per root (often a temporary's name), valid after the `lets`.
    pub roots: Vec<TokenStream>,
    /// Operations in the emitted code (each `let` computed once), as `sympy.count_ops` counts.
    pub ops: usize,
}

impl Emitted {
    /// All `lets` followed by a tuple (or single expression) of the roots, as one block body.
    pub fn to_block(&self) -> TokenStream {
        let lets = &self.lets;
        let roots = &self.roots;
        if roots.len() == 1 {
            quote! { #(#lets)* #(#roots)* }
        } else {
            quote! { #(#lets)* (#(#roots),*) }
        }
    }
}

/// A binary operation of the lowered DAG; operands are indices of earlier lowered nodes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(crate) enum Op {
    /// A variable (its node in the expression graph).
    Var(ExprId),
    /// A literal (bits of the `f64`).
    Lit(u64),
    Neg(u32),
    Add(u32, u32),
    Sub(u32, u32),
    Mul(u32, u32),
    Div(u32, u32),
    Powi(u32, i32),
    Powf(u32, u32),
    Func(Func, u32),
    Atan2(u32, u32),
}

impl Op {
    fn operands(self) -> ([u32; 2], usize) {
        match self {
            Op::Var(_) | Op::Lit(_) => ([0, 0], 0),
            Op::Neg(a) | Op::Powi(a, _) | Op::Func(_, a) => ([a, 0], 1),
            Op::Add(a, b)
            | Op::Sub(a, b)
            | Op::Mul(a, b)
            | Op::Div(a, b)
            | Op::Powf(a, b)
            | Op::Atan2(a, b) => ([a, b], 2),
        }
    }
    fn is_op(self) -> bool {
        !matches!(self, Op::Var(_) | Op::Lit(_))
    }
}

/// The lowered DAG: hash-consed binary operations, operands before users.
#[derive(Default)]
pub(crate) struct Lowered {
    pub(crate) ops: Vec<Op>,
    table: FxMap<Op, u32>,
    memo: FxMap<ExprId, u32>,
    freq: FxMap<ExprId, usize>,
}

/// The monomial common to every term: bases present in all of them with exponents of one sign,
/// at the smallest magnitude.
fn common_monomial(terms: &[(Vec<(ExprId, i32)>, f64)]) -> Vec<(ExprId, i32)> {
    let mut common: Vec<(ExprId, i32)> = terms[0].0.clone();
    for (fs, _) in &terms[1..] {
        common.retain_mut(|(b, e)| match fs.iter().find(|f| f.0 == *b) {
            Some(&(_, e2)) if e2.signum() == e.signum() => {
                *e = if *e > 0 { (*e).min(e2) } else { (*e).max(e2) };
                true
            }
            _ => false,
        });
        if common.is_empty() {
            break;
        }
    }
    common
}

/// A number `d` dividing every coefficient to an integer, when taking it out saves
/// multiplications (terms whose coefficient becomes ±1); `1` otherwise. Negative when every
/// coefficient is.
fn numeric_content(terms: &[(Vec<(ExprId, i32)>, f64)]) -> f64 {
    let d = terms
        .iter()
        .map(|t| t.1.abs())
        .fold(f64::INFINITY, f64::min);
    let exact = |k: f64| {
        let q = k / d;
        q.fract() == 0.0 && q * d == k
    };
    if !d.is_finite() || d == 1.0 || !terms.iter().all(|t| exact(t.1)) {
        return 1.0;
    }
    let before = terms.iter().filter(|t| t.1.abs() != 1.0).count();
    let after = 1 + terms.iter().filter(|t| t.1.abs() != d).count();
    if after >= before {
        return 1.0;
    }
    if terms.iter().all(|t| t.1 < 0.0) {
        -d
    } else {
        d
    }
}

impl Lowered {
    fn mk(&mut self, op: Op) -> u32 {
        if let Some(&i) = self.table.get(&op) {
            return i;
        }
        let i = self.ops.len() as u32;
        debug_assert!(op.operands().0[..op.operands().1].iter().all(|&c| c < i));
        self.ops.push(op);
        self.table.insert(op, i);
        i
    }

    fn lit(&mut self, v: f64) -> u32 {
        self.mk(Op::Lit(v.to_bits()))
    }

    /// Lowers every node reachable from `roots`; returns the lowered roots.
    pub(crate) fn lower(&mut self, g: &Graph, roots: &[ExprId]) -> Vec<u32> {
        let order = g.reachable(roots);
        // How many products each base occurs in: frequent factors go first in every product, so
        // that common sub-products are common prefixes of the left-folded chains.
        for &n in &order {
            if let Node::Mul(fs) = g.node(n) {
                for &(b, _) in fs.iter() {
                    *self.freq.entry(b).or_default() += 1;
                }
            }
        }
        for n in order {
            if self.memo.contains_key(&n) {
                continue;
            }
            let l = self.lower_node(g, n);
            self.memo.insert(n, l);
        }
        roots.iter().map(|r| self.memo[r]).collect()
    }

    fn lower_node(&mut self, g: &Graph, n: ExprId) -> u32 {
        let m = |s: &Self, c: ExprId| s.memo[&c];
        match g.node(n) {
            Node::Const(v) => self.lit(*v),
            Node::Var(_) => self.mk(Op::Var(n)),
            Node::Func(f, a) => {
                let a = m(self, *a);
                self.mk(Op::Func(*f, a))
            }
            Node::Atan2(y, x) => {
                let (y, x) = (m(self, *y), m(self, *x));
                self.mk(Op::Atan2(y, x))
            }
            Node::Pow(a, b) => {
                let (a, b) = (m(self, *a), m(self, *b));
                self.mk(Op::Powf(a, b))
            }
            Node::Mul(fs) => self.product(fs, 1.0),
            Node::Add(ts, c) => {
                let terms: Vec<(Vec<(ExprId, i32)>, f64)> =
                    ts.iter().map(|&(t, k)| (g.factors(t), k)).collect();
                self.sum(terms, *c)
            }
        }
    }

    /// `k · Π bᵢ^nᵢ` (`k > 0`): numerator chain, denominator chain, one division; a number over
    /// a denominator is one division (`12 / d`, not `12 * (1 / d)`).
    fn product(&mut self, fs: &[(ExprId, i32)], k: f64) -> u32 {
        let mut fs = fs.to_vec();
        fs.sort_by_key(|&(b, _)| {
            (
                std::cmp::Reverse(self.freq.get(&b).copied().unwrap_or(0)),
                b,
            )
        });
        let mut num = None;
        let mut den = None;
        for (b, e) in fs {
            let lb = self.memo[&b];
            let p = if e.abs() == 1 {
                lb
            } else {
                self.mk(Op::Powi(lb, e.abs()))
            };
            let slot = if e > 0 { &mut num } else { &mut den };
            *slot = Some(match *slot {
                None => p,
                Some(acc) => self.mk(Op::Mul(acc, p)),
            });
        }
        let num = match (num, k == 1.0) {
            (Some(a), true) => Some(a),
            (Some(a), false) => {
                let l = self.lit(k);
                Some(self.mk(Op::Mul(l, a)))
            }
            (None, _) => Some(self.lit(k)),
        };
        match (num, den) {
            (Some(a), None) => a,
            (Some(a), Some(b)) => self.mk(Op::Div(a, b)),
            (None, _) => self.lit(k),
        }
    }

    /// `c + Σ kᵢ·mᵢ` for monomials `mᵢ` (factor lists). A monomial common to every term is
    /// factored out (`a·x + b·x = x·(a + b)`), and so is a numeric content when that saves
    /// multiplications, so sums that differ by a factor share their code.
    fn sum(&mut self, mut terms: Vec<(Vec<(ExprId, i32)>, f64)>, c: f64) -> u32 {
        if c == 0.0 && terms.len() >= 2 {
            let common = common_monomial(&terms);
            let content = numeric_content(&terms);
            if !common.is_empty() || content != 1.0 {
                for (fs, k) in &mut terms {
                    *k /= content;
                    for &(b, e) in &common {
                        if let Some(f) = fs.iter_mut().find(|f| f.0 == b) {
                            f.1 -= e;
                        }
                    }
                    fs.retain(|f| f.1 != 0);
                }
                let inner = self.sum(terms, 0.0);
                if common.is_empty() {
                    let l = self.lit(content);
                    return self.mk(Op::Mul(l, inner));
                }
                let outer = self.product(&common, content.abs());
                let r = self.mk(Op::Mul(outer, inner));
                return if content < 0.0 {
                    self.mk(Op::Neg(r))
                } else {
                    r
                };
            }
        }
        // Terms |k|·m with their signs; the sum starts from a positive term if any.
        let start = terms.iter().position(|t| t.1 > 0.0);
        let mut acc = match start {
            Some(i) => {
                let (fs, k) = &terms[i];
                self.product(&fs.clone(), *k)
            }
            None if c != 0.0 => self.lit(c),
            None => {
                // All negative, no constant: fold the sign into the coefficient.
                let (fs, k) = terms[0].clone();
                if k == -1.0 {
                    let t = self.product(&fs, 1.0);
                    self.mk(Op::Neg(t))
                } else if fs.iter().all(|f| f.1 < 0) {
                    self.product(&fs, k)
                } else {
                    let t = self.product(&fs, 1.0);
                    let l = self.lit(k);
                    self.mk(Op::Mul(l, t))
                }
            }
        };
        let skip = match start {
            Some(i) => Some(i),
            None if c != 0.0 => None,
            None => Some(0),
        };
        for (i, (fs, k)) in terms.iter().enumerate() {
            if Some(i) == skip {
                continue;
            }
            let s = self.product(fs, k.abs());
            acc = if *k > 0.0 {
                self.mk(Op::Add(acc, s))
            } else {
                self.mk(Op::Sub(acc, s))
            };
        }
        if c != 0.0 && start.is_some() {
            let l = self.lit(c.abs());
            acc = if c > 0.0 {
                self.mk(Op::Add(acc, l))
            } else {
                self.mk(Op::Sub(acc, l))
            };
        }
        acc
    }

    /// Operations of the DAG below `roots`, each counted once (the CSE'd count).
    pub(crate) fn dag_ops(&self, roots: &[u32]) -> usize {
        self.reachable(roots)
            .iter()
            .filter(|&&i| self.ops[i as usize].is_op())
            .count()
    }

    /// Operations of the tree below `root` (shared subterms counted at every use).
    pub(crate) fn tree_ops(&self, roots: &[u32]) -> usize {
        let mut count: Vec<usize> = vec![0; self.ops.len()];
        for i in 0..self.ops.len() {
            let op = self.ops[i];
            let (c, k) = op.operands();
            count[i] =
                usize::from(op.is_op()) + c[..k].iter().map(|&c| count[c as usize]).sum::<usize>();
        }
        roots.iter().map(|&r| count[r as usize]).sum()
    }

    fn reachable(&self, roots: &[u32]) -> Vec<u32> {
        let mut seen = vec![false; self.ops.len()];
        let mut stack = roots.to_vec();
        let mut out = Vec::new();
        while let Some(i) = stack.pop() {
            if std::mem::replace(&mut seen[i as usize], true) {
                continue;
            }
            out.push(i);
            let (c, k) = self.ops[i as usize].operands();
            stack.extend_from_slice(&c[..k]);
        }
        out.sort_unstable();
        out
    }
}

/// Precedences of emitted Rust: `+ -` < `* /` < unary `-` < method call / path call / ident.
const P_ADD: u8 = 1;
const P_MUL: u8 = 2;
const P_NEG: u8 = 3;
const P_POSTFIX: u8 = 4;

/// Whether tokens for a variable can be a method receiver without parentheses
/// (`x`, `x[0]`, `self.x`, `s.x[1]`).
fn is_postfix(ts: &TokenStream) -> bool {
    let mut any = false;
    for t in ts.clone() {
        any = true;
        match t {
            TokenTree::Ident(_) => {}
            TokenTree::Group(g) if g.delimiter() != Delimiter::None => {}
            TokenTree::Punct(p) if p.as_char() == '.' || p.as_char() == ':' => {}
            _ => return false,
        }
    }
    any
}

/// `T::lit(0.1_f64)` with the shortest round-trip digits.
pub(crate) fn lit_tokens(v: f64) -> TokenStream {
    if v.is_nan() {
        return quote!(T::lit(::core::f64::NAN));
    }
    if v.is_infinite() {
        return if v > 0.0 {
            quote!(T::lit(::core::f64::INFINITY))
        } else {
            quote!(T::lit(::core::f64::NEG_INFINITY))
        };
    }
    let digits = format!("{:?}", v.abs());
    let lit: TokenStream = format!("{digits}_f64")
        .parse()
        .unwrap_or_else(|_| quote!(0.0_f64));
    if v < 0.0 {
        quote!(T::lit(-#lit))
    } else {
        quote!(T::lit(#lit))
    }
}

/// Beyond this many temporaries they are the elements of one local array (`__mpc_t[k] = …;`)
/// instead of `let`s: each `let` opens a nested scope in rustc's debug info, and thousands of
/// nested scopes overflow LLVM's stack.
pub const MAX_LETS: usize = 256;

/// Deepest chain of operations written inline in one expression; a deeper operation is bound to
/// a temporary, so neither this emitter nor rustc recurses on a user-sized depth (a sum of
/// 20,000 terms is 20,000 / 48 statements).
pub const MAX_INLINE_DEPTH: usize = 48;

struct Writer<'a, 'g> {
    g: &'g Graph,
    low: &'a Lowered,
    opts: &'a EmitOptions<'a>,
    temps: FxMap<u32, TokenStream>,
}

impl Writer<'_, '_> {
    fn operand(&self, i: u32, min: u8) -> TokenStream {
        let (t, p) = self.tokens(i);
        if p >= min { t } else { quote!((#t)) }
    }

    fn tokens(&self, i: u32) -> (TokenStream, u8) {
        if let Some(id) = self.temps.get(&i) {
            return (id.clone(), P_POSTFIX);
        }
        self.inline(i)
    }

    /// The expression of lowered node `i` itself (not its temporary).
    fn inline(&self, i: u32) -> (TokenStream, u8) {
        match self.low.ops[i as usize] {
            Op::Var(e) => {
                let t = (self.opts.var)(self.g.as_var(e).unwrap_or_default());
                let p = if is_postfix(&t) { P_POSTFIX } else { P_ADD - 1 };
                (t, p)
            }
            Op::Lit(bits) => (lit_tokens(f64::from_bits(bits)), P_POSTFIX),
            Op::Neg(a) => {
                let a = self.operand(a, P_NEG);
                (quote!(-#a), P_NEG)
            }
            Op::Add(a, b) => {
                let (a, b) = (self.operand(a, P_ADD), self.operand(b, P_MUL));
                (quote!(#a + #b), P_ADD)
            }
            Op::Sub(a, b) => {
                let (a, b) = (self.operand(a, P_ADD), self.operand(b, P_MUL));
                (quote!(#a - #b), P_ADD)
            }
            Op::Mul(a, b) => {
                let (a, b) = (self.operand(a, P_MUL), self.operand(b, P_NEG));
                (quote!(#a * #b), P_MUL)
            }
            Op::Div(a, b) => {
                let (a, b) = (self.operand(a, P_MUL), self.operand(b, P_NEG));
                (quote!(#a / #b), P_MUL)
            }
            Op::Powi(a, 2) if self.is_name(a) => {
                let a = self.operand(a, P_POSTFIX);
                (quote!(#a * #a), P_MUL)
            }
            Op::Powi(a, n) => {
                let a = self.operand(a, P_POSTFIX);
                let n = proc_macro2::Literal::i32_unsuffixed(n);
                (quote!(#a.powi(#n)), P_POSTFIX)
            }
            Op::Powf(a, b) => {
                let (a, b) = (self.operand(a, P_POSTFIX), self.operand(b, 0));
                (quote!(#a.powf(#b)), P_POSTFIX)
            }
            Op::Func(f, a) => {
                let a = self.operand(a, P_POSTFIX);
                let m = Ident::new(f.name(), Span::call_site());
                (quote!(#a.#m()), P_POSTFIX)
            }
            Op::Atan2(y, x) => {
                let (y, x) = (self.operand(y, P_POSTFIX), self.operand(x, 0));
                (quote!(#y.atan2(#x)), P_POSTFIX)
            }
        }
    }

    /// Whether node `i` is written as a plain name (a temporary or a single-ident variable).
    fn is_name(&self, i: u32) -> bool {
        if self.temps.contains_key(&i) {
            return true;
        }
        match self.low.ops[i as usize] {
            Op::Var(e) => {
                let t = (self.opts.var)(self.g.as_var(e).unwrap_or_default());
                let mut it = t.into_iter();
                matches!((it.next(), it.next()), (Some(TokenTree::Ident(_)), None))
            }
            _ => false,
        }
    }
}

impl Graph {
    /// Rust for several roots at once, with every shared subterm bound once by `let`, in
    /// dependency order; literals are `T::lit(…_f64)` with digits that round-trip exactly,
    /// functions use method syntax (`x.sin()`, `x.powi(3)`), so the code is generic over
    /// `T: ::mpc::__private::Real` and builds in `#![no_std]`.
    pub fn emit_rust(&self, roots: &[ExprId], opts: &EmitOptions) -> Emitted {
        let mut low = Lowered::default();
        let lroots = low.lower(self, roots);
        let order = low.reachable(&lroots);
        let mut uses: FxMap<u32, usize> = FxMap::default();
        for &i in &order {
            let (c, k) = low.ops[i as usize].operands();
            for &c in &c[..k] {
                *uses.entry(c).or_default() += 1;
            }
        }
        for &r in &lroots {
            *uses.entry(r).or_default() += 1;
        }
        let mut w = Writer {
            g: self,
            low: &low,
            opts,
            temps: FxMap::default(),
        };
        // Which operations get a temporary: those used twice, and those whose inline depth
        // would pass MAX_INLINE_DEPTH.
        let mut depth: FxMap<u32, usize> = FxMap::default();
        let mut bound = Vec::new();
        for &i in &order {
            let op = low.ops[i as usize];
            let (c, k) = op.operands();
            let d = 1 + c[..k].iter().map(|c| depth[c]).max().unwrap_or(0);
            if op.is_op() && (uses[&i] > 1 || d > MAX_INLINE_DEPTH) {
                bound.push(i);
                depth.insert(i, 0);
            } else {
                depth.insert(i, d);
            }
        }
        let mut lets = Vec::new();
        if bound.len() > MAX_LETS {
            let arr = Ident::new(opts.temp_prefix, Span::mixed_site());
            let len = proc_macro2::Literal::usize_unsuffixed(bound.len());
            lets.push(quote!(let mut #arr: [T; #len] = [T::lit(0.0_f64); #len];));
            for (k, &i) in bound.iter().enumerate() {
                let k = proc_macro2::Literal::usize_unsuffixed(k);
                let (body, _) = w.inline(i);
                lets.push(quote!(#arr[#k] = #body;));
                w.temps.insert(i, quote!(#arr[#k]));
            }
        } else {
            for &i in &bound {
                let name = format_ident!(
                    "{}{}",
                    opts.temp_prefix,
                    lets.len(),
                    span = Span::mixed_site()
                );
                let (body, _) = w.inline(i);
                lets.push(quote!(let #name = #body;));
                w.temps.insert(i, quote!(#name));
            }
        }
        let roots = lroots.iter().map(|&r| w.tokens(r).0).collect();
        Emitted {
            lets,
            roots,
            ops: low.dag_ops(&lroots),
        }
    }

    /// Operations the emitted code of `roots` performs (each shared subterm once), as
    /// [`Emitted::ops`], without emitting it.
    pub fn count_dag_ops(&self, roots: &[ExprId]) -> usize {
        let mut low = Lowered::default();
        let lroots = low.lower(self, roots);
        low.dag_ops(&lroots)
    }

    /// Operations of `e` as a tree (every use of a shared subterm counted), as
    /// `sympy.count_ops` counts them on the emitted form without CSE.
    pub fn count_ops(&self, e: ExprId) -> usize {
        self.count_ops_many(&[e])
    }

    /// [`Graph::count_ops`] summed over several expressions.
    pub fn count_ops_many(&self, roots: &[ExprId]) -> usize {
        let mut low = Lowered::default();
        let lroots = low.lower(self, roots);
        low.tree_ops(&lroots)
    }
}
