//! Taylor-mode evaluation: truncated power series in `t` whose coefficients are dual numbers
//! `a + b·ε` (one directional derivative), and the iterated Lie brackets `ad_f^k g` at a point
//! computed from the flow of `f` in time polynomial in `k` and in the number of states (no
//! symbolic expression swell).

use super::{EvalError, ExprId, Func, FxMap, Graph, Node};

/// A dual number `v + d·ε`, ε² = 0: a value and one directional derivative.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Dual {
    /// The value.
    pub v: f64,
    /// The derivative along the chosen direction.
    pub d: f64,
}

impl Dual {
    fn c(v: f64) -> Self {
        Dual { v, d: 0.0 }
    }
    fn add(self, o: Self) -> Self {
        Dual {
            v: self.v + o.v,
            d: self.d + o.d,
        }
    }
    fn sub(self, o: Self) -> Self {
        Dual {
            v: self.v - o.v,
            d: self.d - o.d,
        }
    }
    fn mul(self, o: Self) -> Self {
        Dual {
            v: self.v * o.v,
            d: self.v * o.d + self.d * o.v,
        }
    }
    fn scale(self, k: f64) -> Self {
        Dual {
            v: self.v * k,
            d: self.d * k,
        }
    }
    fn div(self, o: Self) -> Self {
        let v = self.v / o.v;
        Dual {
            v,
            d: (self.d - v * o.d) / o.v,
        }
    }
    /// `f(self)` given `f(v)` and `f'(v)`.
    fn chain(self, fv: f64, dfv: f64) -> Self {
        Dual {
            v: fv,
            d: dfv * self.d,
        }
    }
}

/// A truncated power series Σ cₖ tᵏ with dual coefficients.
type Series = Vec<Dual>;

fn s_mul(a: &[Dual], b: &[Dual]) -> Series {
    (0..a.len())
        .map(|k| (0..=k).fold(Dual::default(), |acc, j| acc.add(a[j].mul(b[k - j]))))
        .collect()
}

/// `1/a` (needs a₀ ≠ 0, else the coefficients are not finite).
fn s_recip(a: &[Dual]) -> Series {
    let mut r: Series = Vec::with_capacity(a.len());
    r.push(Dual::c(1.0).div(a[0]));
    for k in 1..a.len() {
        let s = (1..=k).fold(Dual::default(), |acc, j| acc.add(a[j].mul(r[k - j])));
        r.push(Dual::default().sub(s).div(a[0]));
    }
    r
}

fn s_powi(a: &[Dual], n: i32) -> Series {
    let mut base: Series = if n < 0 { s_recip(a) } else { a.to_vec() };
    let mut e = n.unsigned_abs();
    let mut out: Series = vec![Dual::default(); a.len()];
    out[0] = Dual::c(1.0);
    while e > 0 {
        if e & 1 == 1 {
            out = s_mul(&out, &base);
        }
        e >>= 1;
        if e > 0 {
            base = s_mul(&base, &base);
        }
    }
    out
}

/// `y` with `y' = a'·q(y)` solved coefficient by coefficient: `yₖ = (1/k) Σ j aⱼ q_{k−j}`,
/// where `q` is recomputed from the known coefficients of `y` (`q` depends on `y₀ … y_{k−1}`).
fn s_ode(a: &[Dual], y0: Dual, q: impl Fn(&[Dual]) -> Series) -> Series {
    let mut y = vec![y0];
    for k in 1..a.len() {
        let qs = q(&y);
        let s = (1..=k).fold(Dual::default(), |acc, j| {
            acc.add(a[j].mul(qs[k - j]).scale(j as f64))
        });
        y.push(s.scale(1.0 / k as f64));
    }
    y
}

fn s_exp(a: &[Dual]) -> Series {
    let e0 = a[0].v.exp();
    s_ode(a, a[0].chain(e0, e0), |y| y.to_vec())
}

fn s_ln(a: &[Dual]) -> Series {
    // ln' = a'/a: integrate the series a'/a.
    let r = s_recip(a);
    let l0 = a[0].chain(a[0].v.ln(), 1.0 / a[0].v);
    s_ode(a, l0, |y| r[..y.len()].to_vec())
}

fn s_sin_cos(a: &[Dual]) -> (Series, Series) {
    let (s0, c0) = a[0].v.sin_cos();
    let mut s = vec![a[0].chain(s0, c0)];
    let mut c = vec![a[0].chain(c0, -s0)];
    for k in 1..a.len() {
        let (mut ss, mut cs) = (Dual::default(), Dual::default());
        for j in 1..=k {
            let ja = a[j].scale(j as f64);
            ss = ss.add(ja.mul(c[k - j]));
            cs = cs.sub(ja.mul(s[k - j]));
        }
        s.push(ss.scale(1.0 / k as f64));
        c.push(cs.scale(1.0 / k as f64));
    }
    (s, c)
}

fn s_sqrt(a: &[Dual]) -> Series {
    let r0v = a[0].v.sqrt();
    let mut r = vec![a[0].chain(r0v, 0.5 / r0v)];
    for k in 1..a.len() {
        let s = (1..k).fold(Dual::default(), |acc, j| acc.add(r[j].mul(r[k - j])));
        r.push(a[k].sub(s).div(r[0].scale(2.0)));
    }
    r
}

/// `y' = a'·(1 + σ y²)`: tan (σ = 1) and tanh (σ = −1).
fn s_tan_like(a: &[Dual], y0: Dual, sigma: f64) -> Series {
    s_ode(a, y0, |y| {
        let y2 = s_mul(y, y);
        let mut q: Series = y2.iter().map(|c| c.scale(sigma)).collect();
        q[0] = q[0].add(Dual::c(1.0));
        q
    })
}

fn s_func(f: Func, a: &[Dual]) -> Series {
    let a0 = a[0].v;
    match f {
        Func::Sin => s_sin_cos(a).0,
        Func::Cos => s_sin_cos(a).1,
        Func::Exp => s_exp(a),
        Func::Ln => s_ln(a),
        Func::Sqrt => s_sqrt(a),
        Func::Tan => {
            let t = a0.tan();
            s_tan_like(a, a[0].chain(t, 1.0 + t * t), 1.0)
        }
        Func::Tanh => {
            let t = a0.tanh();
            s_tan_like(a, a[0].chain(t, 1.0 - t * t), -1.0)
        }
        Func::Abs => {
            // The sign of the leading non-zero coefficient (|a| is smooth away from a = 0).
            let lead = a.iter().find(|c| c.v != 0.0).map_or(0.0, |c| c.v.signum());
            a.iter().map(|c| c.scale(lead)).collect()
        }
    }
}

fn s_atan2(y: &[Dual], x: &[Dual]) -> Series {
    // θ' = (x y' − y x') / (x² + y²)
    let den = {
        let (x2, y2) = (s_mul(x, x), s_mul(y, y));
        x2.iter()
            .zip(&y2)
            .map(|(a, b)| a.add(*b))
            .collect::<Series>()
    };
    let rden = s_recip(&den);
    let (y0, x0) = (y[0], x[0]);
    let r2 = x0.v * x0.v + y0.v * y0.v;
    let t0 = Dual {
        v: y0.v.atan2(x0.v),
        d: (x0.v * y0.d - y0.v * x0.d) / r2,
    };
    // d/dt θ = Σ k θ_k t^{k−1}: build (x y' − y x') directly.
    let n = y.len();
    let deriv = |s: &[Dual]| -> Series {
        (0..n)
            .map(|k| {
                s.get(k + 1)
                    .map_or(Dual::default(), |c| c.scale((k + 1) as f64))
            })
            .collect()
    };
    let num: Series = s_mul(x, &deriv(y))
        .iter()
        .zip(&s_mul(y, &deriv(x)))
        .map(|(a, b)| a.sub(*b))
        .collect();
    let q = s_mul(&num, &rden);
    let mut out = vec![t0];
    out.extend((1..n).map(|k| q[k - 1].scale(1.0 / k as f64)));
    out
}

/// Iterated Lie brackets at a point: `value[k] = ad_f^k g(x)` and
/// `along[k] = D(ad_f^k g)(x)·v`, component by component.
#[derive(Clone, Debug)]
pub struct AdPowers {
    /// `ad_f^k g(x)`, `k = 0 ..= K`.
    pub value: Vec<Vec<f64>>,
    /// The derivative of `ad_f^k g` at `x` along the direction given.
    pub along: Vec<Vec<f64>>,
}

impl Graph {
    /// Series of every node of `order` (ascending ids), with variables' series from `var`.
    fn eval_series(
        &self,
        order: &[ExprId],
        len: usize,
        var: &dyn Fn(&str) -> Option<Series>,
    ) -> Result<FxMap<ExprId, Series>, EvalError> {
        let mut vals: FxMap<ExprId, Series> = FxMap::default();
        for &n in order {
            let s = match self.node(n) {
                Node::Var(name) => {
                    var(name).ok_or_else(|| EvalError::UnknownVariable(name.to_string()))?
                }
                Node::Const(c) => {
                    let mut s = vec![Dual::default(); len];
                    s[0] = Dual::c(*c);
                    s
                }
                Node::Add(ts, c) => {
                    let mut s: Series = vals[&ts[0].0].iter().map(|d| d.scale(ts[0].1)).collect();
                    for &(t, k) in &ts[1..] {
                        for (a, b) in s.iter_mut().zip(&vals[&t]) {
                            *a = a.add(b.scale(k));
                        }
                    }
                    s[0] = s[0].add(Dual::c(*c));
                    s
                }
                Node::Mul(fs) => fs[1..]
                    .iter()
                    .fold(s_powi(&vals[&fs[0].0], fs[0].1), |acc, &(b, k)| {
                        s_mul(&acc, &s_powi(&vals[&b], k))
                    }),
                Node::Pow(a, b) => {
                    let l = s_ln(&vals[a]);
                    s_exp(&s_mul(&vals[b], &l))
                }
                Node::Func(f, a) => s_func(*f, &vals[a]),
                Node::Atan2(y, x) => s_atan2(&vals[y], &vals[x]),
            };
            vals.insert(n, s);
        }
        Ok(vals)
    }

    /// `ad_f^k g` for `k = 0 ..= kmax` at the point `x` (states `vars`, other variables from
    /// `env`), with their derivatives along `dir`, from the Taylor expansion in `t` of
    /// `V(t) = (∂Φₜ/∂x)⁻¹ g(Φₜ(x))` (Φ the flow of `f`): `V⁽ᵏ⁾(0) = ad_f^k g(x)` with
    /// `ad_f g = [f, g] = (∂g/∂x) f − (∂f/∂x) g`. `jac_f` is `∂f/∂x`. Cost polynomial:
    /// O(|f|·K³ + |∂f/∂x|·K² + n³K²) with K = kmax + 1.
    #[allow(clippy::too_many_arguments, clippy::needless_range_loop)]
    pub fn ad_powers(
        &self,
        f: &[ExprId],
        jac_f: &[Vec<ExprId>],
        g: &[ExprId],
        vars: &[String],
        env: &dyn Fn(&str) -> Option<f64>,
        x: &[f64],
        dir: &[f64],
        kmax: usize,
    ) -> Result<AdPowers, EvalError> {
        let n = vars.len();
        let len = kmax + 1;
        let idx: FxMap<&str, usize> = vars
            .iter()
            .enumerate()
            .map(|(i, v)| (v.as_str(), i))
            .collect();
        // The flow x(t): x_{k+1} = f(x(t))_k / (k + 1).
        let mut xs: Vec<Series> = (0..n)
            .map(|i| {
                let mut s = vec![Dual::default(); len];
                s[0] = Dual { v: x[i], d: dir[i] };
                s
            })
            .collect();
        let lookup = |xs: &[Series], m: usize, name: &str| -> Option<Series> {
            match idx.get(name) {
                Some(&i) => Some(xs[i][..m].to_vec()),
                None => env(name).map(|v| {
                    let mut s = vec![Dual::default(); m];
                    s[0] = Dual::c(v);
                    s
                }),
            }
        };
        let order_f = self.reachable(f);
        for m in 0..kmax {
            let vals = self.eval_series(&order_f, m + 1, &|name| lookup(&xs, m + 1, name))?;
            for (i, fi) in f.iter().enumerate() {
                xs[i][m + 1] = vals[fi][m].scale(1.0 / (m + 1) as f64);
            }
        }
        let roots: Vec<ExprId> = jac_f.iter().flatten().chain(g).copied().collect();
        let vals =
            self.eval_series(&self.reachable(&roots), len, &|name| lookup(&xs, len, name))?;
        let a = |k: usize, i: usize, j: usize| vals[&jac_f[i][j]][k];
        // J' = (∂f/∂x)(x(t)) J, J(0) = I.
        let mut jt: Vec<Vec<Vec<Dual>>> = vec![vec![vec![Dual::default(); n]; n]; len];
        for i in 0..n {
            jt[0][i][i] = Dual::c(1.0);
        }
        for m in 0..kmax {
            for i in 0..n {
                for j in 0..n {
                    let mut s = Dual::default();
                    for k in 0..=m {
                        for l in 0..n {
                            s = s.add(a(k, i, l).mul(jt[m - k][l][j]));
                        }
                    }
                    jt[m + 1][i][j] = s.scale(1.0 / (m + 1) as f64);
                }
            }
        }
        // J(t) V(t) = g(x(t)).
        let mut v: Vec<Vec<Dual>> = Vec::with_capacity(len);
        for m in 0..len {
            let mut vm: Vec<Dual> = g.iter().map(|gi| vals[gi][m]).collect();
            for k in 1..=m {
                for (i, vmi) in vm.iter_mut().enumerate() {
                    for l in 0..n {
                        *vmi = vmi.sub(jt[k][i][l].mul(v[m - k][l]));
                    }
                }
            }
            v.push(vm);
        }
        let mut fact = 1.0;
        let mut out = AdPowers {
            value: Vec::with_capacity(len),
            along: Vec::with_capacity(len),
        };
        for (m, vm) in v.iter().enumerate() {
            if m > 0 {
                fact *= m as f64;
            }
            out.value.push(vm.iter().map(|c| c.v * fact).collect());
            out.along.push(vm.iter().map(|c| c.d * fact).collect());
        }
        if out
            .value
            .iter()
            .chain(&out.along)
            .flatten()
            .any(|c| !c.is_finite())
        {
            return Err(EvalError::NonFinite {
                value: f64::NAN,
                expr: "ad_f^k g".into(),
            });
        }
        Ok(out)
    }
}
