//! The identically-zero test.

use super::{ExprId, Func, FxMap, Graph, Node};

/// A point is informative only if its rounding-error bound is below `ZERO_RTOL` times the
/// magnitude of the terms evaluated (otherwise cancellation has destroyed the digits that could
/// tell zero from non-zero there, and the point is skipped; see [`Graph::is_zero`]).
pub const ZERO_RTOL: f64 = 1e-6;

/// Factor on the first-order rounding-error bound (libm functions, second-order terms).
const SAFETY: f64 = 8.0;

/// Number of sample points tried, and how many informative ones are needed to call zero.
const ATTEMPTS: usize = 36;
const NEEDED: usize = 6;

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

/// Value, rounding-error bound and magnitude of the terms at one point.
#[derive(Clone, Copy)]
struct Val {
    v: f64,
    err: f64,
    mag: f64,
}

/// Where the sample points of attempt `attempt` lie, for a variable whose centre is `c` (the
/// operating point or nominal value, if declared): around the centre (two radii), then the
/// boxes (0.1, 2.1), (−2.1, 2.1), (−12, 12) and (−60, 60).
fn sample(attempt: usize, c: Option<f64>, u: f64) -> f64 {
    let s = |lo: f64, hi: f64| lo + (hi - lo) * u;
    let around = |c: f64, r: f64| {
        let r = r * c.abs().max(1.0);
        s(c - r, c + r)
    };
    match (attempt % 6, c) {
        (0, Some(c)) => around(c, 0.5),
        (1, Some(c)) => around(c, 0.05),
        (0, None) | (2, _) => s(0.1, 2.1),
        (1, None) | (3, _) => s(-2.1, 2.1),
        (4, _) => s(-12.0, 12.0),
        _ => s(-60.0, 60.0),
    }
}

impl Graph {
    /// Centres for the sample points of [`Graph::is_zero`]: the operating point and the
    /// nominal parameter values (by name). Without them only the fixed boxes are sampled.
    pub fn set_zero_test_centre(&mut self, centre: &[(String, f64)]) {
        self.zero_centre = centre.iter().cloned().collect();
    }

    /// Whether `e` is identically zero.
    ///
    /// First `e` is simplified: a constant result decides (exactly). Otherwise `e` is evaluated
    /// at pseudo-random points (fixed seed) in turn around the centre set by
    /// [`Graph::set_zero_test_centre`] (radii 0.5 and 0.05 times max(1, |x*|)) and in the boxes
    /// (0.1, 2.1), (−2.1, 2.1), (−12, 12), (−60, 60), with a running bound `ε` on the rounding
    /// error of the evaluation (first order, from the magnitudes of the terms, times 8). A point
    /// where `|e| > ε` proves `e ≢ 0`. A point is *informative* if `ε ≤ 1e-6 · m`, where `m` is
    /// the magnitude of the terms evaluated; points that are not finite or not informative are
    /// skipped. `e` is called zero only if all 36 points are consistent with zero and at least
    /// six are informative: a non-zero expression is never called zero for lack of evidence.
    pub fn is_zero(&mut self, e: ExprId) -> bool {
        let s = self.simplify(e);
        if let Some(v) = self.is_constant(s) {
            return v == 0.0;
        }
        if self.is_poisoned(s) {
            return false;
        }
        let vars = self.variables(s);
        let centres: Vec<Option<f64>> = vars
            .iter()
            .map(|v| self.zero_centre.get(v.as_str()).copied())
            .collect();
        let order = self.reachable(&[s]);
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        let mut informative = 0;
        for attempt in 0..ATTEMPTS {
            let point: FxMap<&str, f64> = vars
                .iter()
                .zip(&centres)
                .map(|(v, c)| (v.as_str(), sample(attempt, *c, rng.next_f64())))
                .collect();
            let Some(Val { v, err, mag }) = self.eval_with_error(&order, &point) else {
                continue;
            };
            if !(v.is_finite() && err.is_finite() && mag.is_finite()) {
                continue;
            }
            if v.abs() > SAFETY * err {
                return false;
            }
            if SAFETY * err <= ZERO_RTOL * mag {
                informative += 1;
            }
        }
        informative >= NEEDED
    }

    /// Value, rounding-error bound and magnitude of the last node of `order` (a topological
    /// order) at `point`; `None` if a variable is missing.
    fn eval_with_error(&self, order: &[ExprId], point: &FxMap<&str, f64>) -> Option<Val> {
        const U: f64 = f64::EPSILON;
        let mut vals: FxMap<ExprId, Val> = FxMap::default();
        vals.reserve(order.len());
        for &n in order {
            let val = match self.node(n) {
                Node::Var(name) => {
                    let x = *point.get(&**name)?;
                    Val {
                        v: x,
                        err: 0.0,
                        mag: x.abs(),
                    }
                }
                Node::Const(c) => Val {
                    v: *c,
                    err: 0.0,
                    mag: c.abs(),
                },
                Node::Add(ts, c) => {
                    let (mut v, mut err, mut mag, mut size) = (*c, 0.0, c.abs(), c.abs());
                    for &(t, k) in ts.iter() {
                        let tv = vals[&t];
                        v += k * tv.v;
                        err += k.abs() * tv.err;
                        mag += k.abs() * tv.mag;
                        size += (k * tv.v).abs();
                    }
                    // Each product k·t and each partial sum rounds once.
                    err += (ts.len() + 1) as f64 * U * size;
                    Val { v, err, mag }
                }
                Node::Mul(fs) => {
                    let (mut v, mut rel, mut mag) = (1.0f64, 0.0, 1.0f64);
                    for &(b, k) in fs.iter() {
                        let bv = vals[&b];
                        v *= bv.v.powi(k);
                        mag *= if k > 0 {
                            bv.mag.powi(k)
                        } else {
                            bv.v.abs().powi(k)
                        };
                        if bv.err > 0.0 {
                            rel += k.unsigned_abs() as f64 * bv.err / bv.v.abs();
                        }
                        rel += (k.unsigned_abs() as f64 + 1.0) * U;
                    }
                    Val {
                        v,
                        err: v.abs() * rel,
                        mag,
                    }
                }
                Node::Pow(a, b) => {
                    let (a, b) = (vals[a], vals[b]);
                    let v = a.v.powf(b.v);
                    let rel =
                        b.v.abs() * a.err / a.v.abs() + a.v.abs().ln().abs() * b.err + 2.0 * U;
                    Val {
                        v,
                        err: v.abs() * rel,
                        mag: v.abs().max(a.mag.powf(b.v)),
                    }
                }
                Node::Func(f, a) => {
                    let a = vals[a];
                    let v = f.apply(a.v);
                    let slope = match f {
                        Func::Sin => a.v.cos().abs(),
                        Func::Cos => a.v.sin().abs(),
                        Func::Tan => 1.0 + v * v,
                        Func::Exp => v,
                        Func::Ln => 1.0 / a.v.abs(),
                        Func::Sqrt => 0.5 / v,
                        Func::Abs => 1.0,
                        Func::Tanh => 1.0 - v * v,
                    };
                    // libm's functions are faithful to about 1 ulp; the argument's error is
                    // propagated through the slope; the argument's magnitude as well, so that a
                    // cancelled argument does not look exact.
                    let err = if a.err > 0.0 { slope * a.err } else { 0.0 } + 2.0 * U * v.abs();
                    let mag = v.abs().max(slope * a.mag);
                    Val { v, err, mag }
                }
                Node::Atan2(y, x) => {
                    let (y, x) = (vals[y], vals[x]);
                    let v = y.v.atan2(x.v);
                    let r2 = x.v * x.v + y.v * y.v;
                    Val {
                        v,
                        err: (x.v.abs() * y.err + y.v.abs() * x.err) / r2 + 2.0 * U * v.abs(),
                        mag: v.abs() + (x.mag + y.mag) / r2.sqrt(),
                    }
                }
            };
            vals.insert(n, val);
        }
        order.last().map(|e| vals[e])
    }
}
