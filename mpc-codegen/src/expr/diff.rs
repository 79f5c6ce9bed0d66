//! Exact differentiation, gradients, Jacobians, Lie derivatives and Lie brackets.

use super::{ExprId, Func, Graph, Node};

impl Graph {
    /// `∂e/∂var`, simplified. Derivatives are memoized per (node, variable), so differentiating
    /// expressions that share subterms costs each shared node once.
    pub fn diff(&mut self, e: ExprId, var: &str) -> ExprId {
        let v = self.var(var);
        let d = self.diff_raw(e, v);
        self.simplify(d)
    }

    /// `∂e/∂v` in canonical form (without the cross-term rewrites of `simplify`).
    fn diff_raw(&mut self, e: ExprId, v: ExprId) -> ExprId {
        if let Some(&d) = self.derivs.get(&(e, v)) {
            return d;
        }
        for n in self.reachable(&[e]) {
            if !self.derivs.contains_key(&(n, v)) {
                let d = self.diff_node(n, v);
                self.derivs.insert((n, v), d);
            }
        }
        self.derivs[&(e, v)]
    }

    /// Derivative of one node, its children's derivatives being memoized already.
    fn diff_node(&mut self, n: ExprId, v: ExprId) -> ExprId {
        let zero = self.constant(0.0);
        // The derivative of a term with a non-finite constant part is undefined, not a number.
        if self.is_poisoned(n) {
            return self.nan();
        }
        let d = |g: &Self, c: ExprId| g.derivs[&(c, v)];
        match self.node(n).clone() {
            Node::Const(_) => zero,
            Node::Var(_) => {
                if n == v {
                    self.constant(1.0)
                } else {
                    zero
                }
            }
            Node::Add(ts, _) => {
                let terms: Vec<(ExprId, f64)> = ts
                    .iter()
                    .map(|&(t, k)| (d(self, t), k))
                    .filter(|&(dt, _)| dt != zero)
                    .collect();
                self.sum(&terms, 0.0)
            }
            Node::Mul(fs) => {
                // d Π bᵢ^nᵢ = Σ nᵢ · (Π / bᵢ) · dbᵢ
                let mut terms = Vec::new();
                for &(b, k) in fs.iter() {
                    let db = d(self, b);
                    if db == zero {
                        continue;
                    }
                    let t = self.product(&[(n, 1), (b, -1), (db, 1)]);
                    terms.push((t, k as f64));
                }
                self.sum(&terms, 0.0)
            }
            Node::Pow(a, b) => {
                let (da, db) = (d(self, a), d(self, b));
                if db == zero {
                    // d a^b = b · a^(b-1) · da
                    let bm1 = self.sum(&[(b, 1.0)], -1.0);
                    let p = self.powf(a, bm1);
                    self.product(&[(b, 1), (p, 1), (da, 1)])
                } else {
                    // d a^b = a^b · (db · ln a + b · da / a)
                    let ln_a = self.func(Func::Ln, a);
                    let t1 = self.mul(db, ln_a);
                    let t2 = self.product(&[(b, 1), (da, 1), (a, -1)]);
                    let s = self.add(t1, t2);
                    self.mul(n, s)
                }
            }
            Node::Func(f, a) => {
                let da = d(self, a);
                if da == zero {
                    return zero;
                }
                let outer = match f {
                    Func::Sin => self.func(Func::Cos, a),
                    Func::Cos => {
                        let s = self.func(Func::Sin, a);
                        self.neg(s)
                    }
                    // 1 + tan²a
                    Func::Tan => {
                        let t2 = self.powi(n, 2);
                        self.sum(&[(t2, 1.0)], 1.0)
                    }
                    Func::Exp => n,
                    Func::Ln => self.powi(a, -1),
                    // 1 / (2√a)
                    Func::Sqrt => {
                        let r = self.powi(n, -1);
                        self.scale(r, 0.5)
                    }
                    // a / |a|
                    Func::Abs => self.product(&[(a, 1), (n, -1)]),
                    // 1 - tanh²a
                    Func::Tanh => {
                        let t2 = self.powi(n, 2);
                        self.sum(&[(t2, -1.0)], 1.0)
                    }
                };
                self.mul(outer, da)
            }
            Node::Atan2(y, x) => {
                // d atan2(y, x) = (x·dy − y·dx) / (x² + y²)
                let (dy, dx) = (d(self, y), d(self, x));
                let a = self.mul(x, dy);
                let b = self.mul(y, dx);
                let num = self.sub(a, b);
                let x2 = self.powi(x, 2);
                let y2 = self.powi(y, 2);
                let den = self.add(x2, y2);
                self.div(num, den)
            }
        }
    }

    /// `∇e = [∂e/∂x₁, …]` with respect to `vars`, simplified.
    pub fn gradient(&mut self, e: ExprId, vars: &[String]) -> Vec<ExprId> {
        vars.iter().map(|v| self.diff(e, v)).collect()
    }

    /// The Jacobian `∂eᵢ/∂xⱼ` (row `i` is the gradient of `es[i]`), simplified.
    pub fn jacobian(&mut self, es: &[ExprId], vars: &[String]) -> Vec<Vec<ExprId>> {
        es.iter().map(|&e| self.gradient(e, vars)).collect()
    }

    /// The Lie derivative `L_v φ = ∇φ · v = Σᵢ ∂φ/∂xᵢ · vᵢ` of the scalar `phi` along the vector
    /// field `v` (components paired with `vars` in order; extra entries of the longer slice are
    /// ignored). With `v = f` and `φ = h` this is the seed's (2.166); iterating gives
    /// `L_f^k h` and `L_g L_f^{r-1} h` of (2.167)–(2.172).
    pub fn lie_derivative(&mut self, phi: ExprId, v: &[ExprId], vars: &[String]) -> ExprId {
        let x: Vec<ExprId> = vars.iter().map(|n| self.var(n)).collect();
        let mut terms = Vec::with_capacity(x.len());
        for (&xi, &vi) in x.iter().zip(v) {
            let d = self.diff_raw(phi, xi);
            if self.is_constant(d) == Some(0.0) {
                continue;
            }
            terms.push((self.mul(d, vi), 1.0));
        }
        let s = self.sum(&terms, 0.0);
        self.simplify(s)
    }

    /// The Lie bracket `[f, g] = (∂g/∂x)·f − (∂f/∂x)·g`, i.e. component `i` is
    /// `Σⱼ (∂gᵢ/∂xⱼ fⱼ − ∂fᵢ/∂xⱼ gⱼ)`. Sign convention as Isidori's `ad_f g = [f, g]`, so that
    /// `L_{[f,g]} h = L_f L_g h − L_g L_f h`.
    pub fn lie_bracket(&mut self, f: &[ExprId], g: &[ExprId], vars: &[String]) -> Vec<ExprId> {
        f.iter()
            .zip(g)
            .map(|(&fi, &gi)| {
                let a = self.lie_derivative(gi, f, vars);
                let b = self.lie_derivative(fi, g, vars);
                let s = self.sub(a, b);
                self.simplify(s)
            })
            .collect()
    }
}
