//! The identically-zero test.

use super::{ExprId, Func, FxMap, Graph, Node};

/// Relative tolerance of the numerical zero test: `|value| ≤ ZERO_RTOL · scale`, where `scale`
/// bounds the magnitude of the rounding errors of the evaluation (see [`Graph::is_zero`]).
pub const ZERO_RTOL: f64 = 1e-9;

/// Number of sample points tried, and how many finite ones are needed to decide.
const ATTEMPTS: usize = 16;
const NEEDED: usize = 4;

/// A tiny deterministic generator (xorshift64*), so the test is reproducible.
struct Rng(u64);

impl Rng {
    fn next_f64(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let r = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d);
        (r >> 11) as f64 / (1u64 << 53) as f64
    }
}

impl Graph {
    /// Whether `e` is identically zero.
    ///
    /// First `e` is simplified: a constant result decides. Otherwise, as SymPy does, `e` is
    /// evaluated at pseudo-random points (fixed seed; alternately in `(0.1, 2.1)` and
    /// `(-2.1, 2.1)` for every variable; points where the evaluation is not finite are skipped) and
    /// is called zero only if, at every one of at least four usable points, `|e| ≤ 1e-9 · s`,
    /// where `s` is the magnitude the rounding errors of that evaluation can reach (the sum of the
    /// absolute values of the terms, propagated through products and functions). When fewer
    /// usable points are found the answer is `false`: a non-zero expression is never called zero
    /// for lack of evidence.
    pub fn is_zero(&mut self, e: ExprId) -> bool {
        let s = self.simplify(e);
        if let Some(v) = self.is_constant(s) {
            return v == 0.0;
        }
        let vars = self.variables(s);
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        let mut usable = 0;
        for attempt in 0..ATTEMPTS {
            let point: FxMap<&str, f64> = vars
                .iter()
                .map(|v| {
                    let u = rng.next_f64();
                    let x = if attempt % 2 == 0 {
                        0.1 + 2.0 * u
                    } else {
                        -2.1 + 4.2 * u
                    };
                    (v.as_str(), x)
                })
                .collect();
            let Some((v, scale)) = self.eval_with_scale(s, &point) else {
                continue;
            };
            if !(v.is_finite() && scale.is_finite()) {
                continue;
            }
            if v.abs() > ZERO_RTOL * scale {
                return false;
            }
            usable += 1;
            if usable >= NEEDED {
                return true;
            }
        }
        false
    }

    /// Value and rounding-error scale of `e` at `point` (`None` if a variable is missing).
    fn eval_with_scale(&self, e: ExprId, point: &FxMap<&str, f64>) -> Option<(f64, f64)> {
        let mut vals: FxMap<ExprId, (f64, f64)> = FxMap::default();
        for n in self.reachable(&[e]) {
            let node = self.node(n);
            let vs = match node {
                Node::Var(name) => {
                    let x = *point.get(&**name)?;
                    (x, x.abs())
                }
                Node::Const(c) => (*c, c.abs()),
                Node::Add(ts, c) => ts.iter().fold((*c, c.abs()), |(v, s), &(t, k)| {
                    let (tv, ts) = vals[&t];
                    (v + k * tv, s + k.abs() * ts)
                }),
                Node::Mul(fs) => fs.iter().fold((1.0, 1.0), |(v, s), &(b, k)| {
                    let (bv, bs) = vals[&b];
                    let fs = if k > 0 {
                        bs.powi(k)
                    } else {
                        (bs / (bv * bv)).powi(-k)
                    };
                    (v * bv.powi(k), s * fs)
                }),
                Node::Pow(a, b) => {
                    let ((av, as_), (bv, bs)) = (vals[a], vals[b]);
                    let v = av.powf(bv);
                    // |d/da| · s_a + |d/db| · s_b
                    let s = v.abs() + (bv * v / av).abs() * as_ + (v * av.abs().ln()).abs() * bs;
                    (v, s)
                }
                Node::Func(f, a) => {
                    let (av, as_) = vals[a];
                    let v = f.apply(av);
                    let slope = match f {
                        Func::Sin => av.cos().abs(),
                        Func::Cos => av.sin().abs(),
                        Func::Tan => 1.0 + v * v,
                        Func::Exp => v,
                        Func::Ln => 1.0 / av.abs(),
                        Func::Sqrt => 0.5 / v,
                        Func::Abs => 1.0,
                        Func::Tanh => 1.0 - v * v,
                    };
                    (v, v.abs() + slope * as_)
                }
                Node::Atan2(y, x) => {
                    let ((yv, ys), (xv, xs)) = (vals[y], vals[x]);
                    let v = yv.atan2(xv);
                    let r = (xv * xv + yv * yv).sqrt();
                    (v, v.abs() + (xs + ys) / r)
                }
            };
            vals.insert(n, vs);
        }
        vals.get(&e).copied()
    }
}
