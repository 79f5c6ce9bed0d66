//! Canonical form: the smart constructors and [`Graph::simplify`].
//!
//! The constructors keep every node canonical (see [`Node`](super::Node)):
//! - sums are flat `c + Σ kᵢ·tᵢ`, like terms collected (`x + 2x → 3x`, `x - x → 0`), constants
//!   folded, `0` dropped;
//! - products are flat `Π bᵢ^nᵢ`, integer powers collected (`x·x → x²`, `x/x → 1`,
//!   `x·x⁻¹ → 1`), numeric factors moved into the coefficient of a scaled term, `1` dropped,
//!   `0` absorbing; a number times a sum is distributed (`2(x + y) → 2x + 2y`);
//! - functions of constants are folded when the result is finite; odd functions take the sign
//!   out (`sin(-x) → -sin x`), even ones drop it (`cos(-x) → cos x`, `|-x| → |x|`);
//!   `ln(exp x) → x`, `exp(ln x) → x`, `√x·√x → x`, `√(x²) → |x|`, `||x|| → |x|`.
//!
//! [`Graph::simplify`] additionally applies rewrites that need a look across terms:
//! `k·m·sin²u + k·m·cos²u → k·m` (the Pythagorean identity).

use super::{ExprId, Func, FxMap, Graph, Node};

/// Named rewrite rules of [`Graph::simplify`] beyond the canonical constructors, for reports.
pub const RULES: &[&str] = &["pythagoras: k*m*sin(u)^2 + k*m*cos(u)^2 -> k*m"];

impl Graph {
    /// `a + b`.
    pub fn add(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.sum(&[(a, 1.0), (b, 1.0)], 0.0)
    }

    /// `a - b`.
    pub fn sub(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.sum(&[(a, 1.0), (b, -1.0)], 0.0)
    }

    /// `-a`.
    pub fn neg(&mut self, a: ExprId) -> ExprId {
        self.scale(a, -1.0)
    }

    /// `a · b`.
    pub fn mul(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.product(&[(a, 1), (b, 1)])
    }

    /// `a / b`.
    pub fn div(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.product(&[(a, 1), (b, -1)])
    }

    /// `aⁿ` for an integer `n` (`a⁰ = 1` for every `a`, as in SymPy).
    pub fn powi(&mut self, a: ExprId, n: i32) -> ExprId {
        self.product(&[(a, n)])
    }

    /// `k · a` for a number `k`.
    pub fn scale(&mut self, a: ExprId, k: f64) -> ExprId {
        if k == 1.0 {
            return a;
        }
        if k == 0.0 {
            return if self.is_poisoned(a) {
                self.nan()
            } else {
                self.constant(0.0)
            };
        }
        match self.node(a) {
            Node::Const(v) => {
                let v = *v * k;
                self.constant(v)
            }
            Node::Add(ts, c) => {
                let ts: Vec<(ExprId, f64)> = ts.iter().map(|&(t, kt)| (t, kt * k)).collect();
                let c = *c * k;
                self.make_add(ts, c)
            }
            _ => self.intern(Node::Add(Box::new([(a, k)]), 0.0)),
        }
    }

    /// The linear combination `c + Σ kᵢ·eᵢ` of arbitrary expressions.
    pub fn sum(&mut self, terms: &[(ExprId, f64)], c: f64) -> ExprId {
        let mut c = c;
        let mut acc = Vec::with_capacity(terms.len() + 2);
        for &(e, k) in terms {
            if k == 0.0 {
                if self.is_poisoned(e) {
                    return self.nan();
                }
                continue;
            }
            match self.node(e) {
                Node::Const(v) => c += k * v,
                Node::Add(ts, c2) => {
                    c += k * c2;
                    acc.extend(ts.iter().map(|&(t, kt)| (t, k * kt)));
                }
                _ => acc.push((e, k)),
            }
        }
        self.make_add(acc, c)
    }

    /// Canonical sum of terms that are neither constants nor sums.
    fn make_add(&mut self, mut acc: Vec<(ExprId, f64)>, c: f64) -> ExprId {
        acc.sort_unstable_by_key(|t| t.0);
        let mut out: Vec<(ExprId, f64)> = Vec::with_capacity(acc.len());
        for (t, k) in acc {
            match out.last_mut() {
                Some(last) if last.0 == t => last.1 += k,
                _ => out.push((t, k)),
            }
        }
        // A poisoned term never cancels: (1/0) − (1/0) is NaN, not 0.
        if out.iter().any(|t| t.1 == 0.0 && self.is_poisoned(t.0)) {
            return self.nan();
        }
        out.retain(|t| t.1 != 0.0);
        let c = if c == 0.0 { 0.0 } else { c };
        match out.len() {
            0 => self.constant(c),
            1 if c == 0.0 && out[0].1 == 1.0 => out[0].0,
            _ => self.intern(Node::Add(out.into_boxed_slice(), c)),
        }
    }

    /// The product `Π eᵢ^nᵢ` of arbitrary expressions with integer exponents.
    pub fn product(&mut self, factors: &[(ExprId, i32)]) -> ExprId {
        // x⁰ = 1, but not for a poisoned x: (1/0)⁰ is NaN.
        if factors.iter().any(|&(e, n)| n == 0 && self.is_poisoned(e)) {
            return self.nan();
        }
        let mut coeff = 1.0;
        let mut acc: Vec<(ExprId, i64)> = Vec::with_capacity(factors.len() + 4);
        for &(e, n) in factors {
            self.push_factor(e, n as i64, &mut coeff, &mut acc);
        }
        self.make_mul(coeff, acc)
    }

    fn push_factor(&mut self, e: ExprId, n: i64, coeff: &mut f64, acc: &mut Vec<(ExprId, i64)>) {
        if n == 0 {
            return;
        }
        match self.node(e) {
            // A sum as a factor has a positive leading term: (y - x)ⁿ = (-1)ⁿ (x - y)ⁿ.
            Node::Add(ts, _) if ts[0].1 < 0.0 => {
                let pos = self.neg(e);
                if n % 2 != 0 {
                    *coeff = -*coeff;
                }
                self.push_factor(pos, n, coeff, acc);
            }
            Node::Const(v) => {
                let p = pow_i64(*v, n);
                if p.is_finite() {
                    *coeff *= p;
                } else {
                    // 0⁻¹ and overflows stay unevaluated, so evaluation reports them.
                    let exp = self.constant(n as f64);
                    acc.push((self.intern(Node::Pow(e, exp)), 1));
                }
            }
            Node::Add(ts, c) if *c == 0.0 && ts.len() == 1 => {
                let (t, k) = ts[0];
                *coeff *= pow_i64(k, n);
                self.push_factor(t, n, coeff, acc);
            }
            Node::Mul(fs) => acc.extend(fs.iter().map(|&(b, m)| (b, m as i64 * n))),
            _ => acc.push((e, n)),
        }
    }

    fn make_mul(&mut self, coeff: f64, mut acc: Vec<(ExprId, i64)>) -> ExprId {
        if coeff == 0.0 {
            // 0 absorbs, but not a poisoned factor: 0 · (1/0) is NaN, not 0.
            return if acc.iter().any(|f| self.is_poisoned(f.0)) {
                self.nan()
            } else {
                self.constant(0.0)
            };
        }
        acc.sort_unstable_by_key(|f| f.0);
        let mut out: Vec<(ExprId, i64)> = Vec::with_capacity(acc.len());
        for (b, n) in acc {
            match out.last_mut() {
                Some(last) if last.0 == b => last.1 += n,
                _ => out.push((b, n)),
            }
        }
        if out.iter().any(|f| f.1 == 0 && self.is_poisoned(f.0)) {
            return self.nan();
        }
        out.retain(|f| f.1 != 0);
        // √a^n = a^(n div 2) · √a^(n mod 2): re-enter with the radicand as a factor.
        if out
            .iter()
            .any(|&(b, n)| n.abs() >= 2 && matches!(self.node(b), Node::Func(Func::Sqrt, _)))
        {
            let mut coeff = coeff;
            let mut acc2 = Vec::with_capacity(out.len() + 2);
            for (b, n) in out {
                match self.node(b) {
                    Node::Func(Func::Sqrt, a) if n.abs() >= 2 => {
                        let a = *a;
                        self.push_factor(a, n / 2, &mut coeff, &mut acc2);
                        if n % 2 != 0 {
                            acc2.push((b, n.signum()));
                        }
                    }
                    _ => acc2.push((b, n)),
                }
            }
            return self.make_mul(coeff, acc2);
        }
        let monic = match out.as_slice() {
            [] => return self.constant(coeff),
            [(b, 1)] => *b,
            _ => {
                let mut fs: Vec<(ExprId, i32)> = Vec::with_capacity(out.len());
                for (b, n) in out {
                    match i32::try_from(n) {
                        Ok(n) => fs.push((b, n)),
                        Err(_) => {
                            // Exponent beyond i32: keep it as a real power.
                            let e = self.constant(n as f64);
                            let p = self.intern(Node::Pow(b, e));
                            fs.push((p, 1));
                        }
                    }
                }
                fs.sort_unstable_by_key(|f| f.0);
                if fs.len() == 1 && fs[0].1 == 1 {
                    fs[0].0
                } else {
                    self.intern(Node::Mul(fs.into_boxed_slice()))
                }
            }
        };
        self.scale(monic, coeff)
    }

    /// `a^b` for a real exponent (integer constants become [`Graph::powi`], `0.5` a square root).
    pub fn powf(&mut self, a: ExprId, b: ExprId) -> ExprId {
        if let Some(v) = self.is_constant(b) {
            if v.fract() == 0.0 && v.abs() <= i32::MAX as f64 {
                return self.powi(a, v as i32);
            }
            if v == 0.5 {
                return self.func(Func::Sqrt, a);
            }
            if let Some(x) = self.is_constant(a) {
                let r = x.powf(v);
                if r.is_finite() {
                    return self.constant(r);
                }
            }
        }
        if self.is_constant(a) == Some(1.0) && !self.is_poisoned(b) {
            return a;
        }
        self.intern(Node::Pow(a, b))
    }

    /// `atan2(y, x)`, the angle of the point `(x, y)`.
    pub fn atan2(&mut self, y: ExprId, x: ExprId) -> ExprId {
        if let (Some(a), Some(b)) = (self.is_constant(y), self.is_constant(x)) {
            return self.constant(a.atan2(b));
        }
        self.intern(Node::Atan2(y, x))
    }

    /// Whether the canonical form of `a` has a leading minus (its first term is negative).
    pub(crate) fn is_negative_form(&self, a: ExprId) -> bool {
        match self.node(a) {
            Node::Add(ts, _) => ts[0].1 < 0.0,
            Node::Const(v) => *v < 0.0,
            _ => false,
        }
    }

    /// `f(a)`.
    pub fn func(&mut self, f: Func, a: ExprId) -> ExprId {
        if let Some(v) = self.is_constant(a) {
            let r = f.apply(v);
            if r.is_finite() {
                return self.constant(r);
            }
        }
        match f {
            Func::Sin | Func::Tan | Func::Tanh if self.is_negative_form(a) => {
                let na = self.neg(a);
                let r = self.func(f, na);
                return self.neg(r);
            }
            Func::Cos | Func::Abs if self.is_negative_form(a) => {
                let na = self.neg(a);
                return self.func(f, na);
            }
            _ => {}
        }
        match (f, self.node(a)) {
            (Func::Ln, Node::Func(Func::Exp, x)) => return *x,
            (Func::Exp, Node::Func(Func::Ln, x)) => return *x,
            (Func::Abs, Node::Func(Func::Abs, _)) => return a,
            (Func::Sqrt, Node::Mul(fs)) if fs.len() == 1 && fs[0].1 == 2 => {
                let x = fs[0].0;
                return self.func(Func::Abs, x);
            }
            _ => {}
        }
        self.intern(Node::Func(f, a))
    }

    /// Rebuilds node `e` through the constructors with its children replaced by `m[child]`
    /// (children missing from `m` are kept).
    pub(crate) fn rebuild(&mut self, e: ExprId, m: &FxMap<ExprId, ExprId>) -> ExprId {
        let map = |c: ExprId| m.get(&c).copied().unwrap_or(c);
        let mut changed = false;
        self.node(e).for_each_child(|c| changed |= map(c) != c);
        if !changed {
            return e;
        }
        match self.node(e).clone() {
            Node::Const(_) | Node::Var(_) => e,
            Node::Add(ts, c) => {
                let ts: Vec<(ExprId, f64)> = ts.iter().map(|&(t, k)| (map(t), k)).collect();
                self.sum(&ts, c)
            }
            Node::Mul(fs) => {
                let fs: Vec<(ExprId, i32)> = fs.iter().map(|&(b, n)| (map(b), n)).collect();
                self.product(&fs)
            }
            Node::Pow(a, b) => self.powf(map(a), map(b)),
            Node::Func(f, a) => self.func(f, map(a)),
            Node::Atan2(y, x) => self.atan2(map(y), map(x)),
        }
    }

    /// Simplifies `e`: rebuilds it bottom-up through the canonical constructors and applies the
    /// cross-term rewrites listed in [`RULES`]. Memoized: simplifying again is free.
    pub fn simplify(&mut self, e: ExprId) -> ExprId {
        if let Some(&s) = self.simplified.get(&e) {
            return s;
        }
        let order = self.reachable(&[e]);
        let mut m: FxMap<ExprId, ExprId> = FxMap::default();
        for n in order {
            if let Some(&s) = self.simplified.get(&n) {
                if s != n {
                    m.insert(n, s);
                }
                continue;
            }
            let mut s = self.rebuild(n, &m);
            if matches!(self.node(s), Node::Add(..)) {
                s = self.pythagoras(s);
            }
            self.simplified.insert(n, s);
            self.simplified.insert(s, s);
            if s != n {
                m.insert(n, s);
            }
        }
        self.simplified[&e]
    }

    /// `k·m·sin²u + k·m·cos²u → k·m` inside the sum `e`, repeated while it applies.
    fn pythagoras(&mut self, e: ExprId) -> ExprId {
        let Node::Add(ts, c) = self.node(e).clone() else {
            return e;
        };
        // Quick filter: some u must occur both as sin(u)^n and cos(u)^m with n, m >= 2.
        let mut sins = Vec::new();
        let mut coss = Vec::new();
        for &(t, _) in ts.iter() {
            self.for_each_factor(t, |b, n| {
                if n >= 2
                    && let Some((f, u)) = self.as_func(b)
                {
                    match f {
                        Func::Sin => sins.push(u),
                        Func::Cos => coss.push(u),
                        _ => {}
                    }
                }
            });
        }
        sins.retain(|u| coss.contains(u));
        if sins.is_empty() {
            return e;
        }
        let mut terms: Vec<(ExprId, f64)> = ts.to_vec();
        for i in 0..terms.len() {
            let (t, k) = terms[i];
            let factors = self.factors(t);
            for (j, &(b, n)) in factors.iter().enumerate() {
                let Some((Func::Sin, u)) = self.as_func(b) else {
                    continue;
                };
                if n < 2 || !sins.contains(&u) {
                    continue;
                }
                let cos_u = self.func(Func::Cos, u);
                let mut rest = factors.clone();
                rest[j].1 -= 2;
                let rest_id = self.product(&rest);
                let partner = self.product(&[(rest_id, 1), (cos_u, 2)]);
                if let Some(p) = terms.iter().position(|&(t2, k2)| t2 == partner && k2 == k) {
                    let (hi, lo) = if p > i { (p, i) } else { (i, p) };
                    terms.remove(hi);
                    terms.remove(lo);
                    terms.push((rest_id, k));
                    let s = self.sum(&terms, c);
                    // Each application removes a term, so this terminates.
                    return self.pythagoras(s);
                }
            }
        }
        e
    }

    /// The factors `(base, exponent)` of a monic term.
    pub(crate) fn factors(&self, t: ExprId) -> Vec<(ExprId, i32)> {
        match self.node(t) {
            Node::Mul(fs) => fs.to_vec(),
            _ => vec![(t, 1)],
        }
    }

    fn for_each_factor(&self, t: ExprId, mut f: impl FnMut(ExprId, i32)) {
        match self.node(t) {
            Node::Mul(fs) => fs.iter().for_each(|&(b, n)| f(b, n)),
            _ => f(t, 1),
        }
    }

    /// `Some((f, a))` if `e` is `f(a)`.
    pub fn as_func(&self, e: ExprId) -> Option<(Func, ExprId)> {
        match self.node(e) {
            Node::Func(f, a) => Some((*f, *a)),
            _ => None,
        }
    }

    /// Replaces every occurrence of the variable `var` in `e` by `by`; the result is canonical.
    pub fn substitute(&mut self, e: ExprId, var: &str, by: ExprId) -> ExprId {
        let mut m: FxMap<ExprId, ExprId> = FxMap::default();
        let mut out = e;
        for n in self.reachable(&[e]) {
            let r = match self.node(n) {
                Node::Var(v) if &**v == var => by,
                _ => self.rebuild(n, &m),
            };
            if r != n {
                m.insert(n, r);
            }
            out = r;
        }
        out
    }
}

/// `x^n` for a 64-bit exponent.
fn pow_i64(x: f64, n: i64) -> f64 {
    match i32::try_from(n) {
        Ok(n) => x.powi(n),
        Err(_) => x.powf(n as f64),
    }
}
