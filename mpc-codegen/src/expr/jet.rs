//! Lowering of f and h to a Taylor-mode program (`mpc_runtime::taylor`): the Lie derivatives
//! L_f^k h for k = 0 … K − 1 in O(s·K²) operations and O(s) emitted code for a graph of s
//! operations, where the symbolic derivatives grow by a constant factor per order.
//!
//! A program is a list of [`JetOp`]s over *slots* (rows of the `[[T; K]]` table of Taylor
//! coefficients): slots `0 … n − 1` are the states, then come the constants and parameters
//! (coefficient 0 only), then the operations in topological order. Running the list once for
//! each k = 0 … K − 1 fills coefficient k of every slot; the Lie derivatives of output i are
//! `k!·s[outputs[i]][k]`. [`JetProgram::eval`] runs it at compile time through the run-time
//! functions themselves, one implementation for both.

use super::{ExprId, Func, FxMap, Graph, Node};

/// Most coefficients a program is evaluated with at compile time (relative degree + 1).
pub const MAX_JET_ORDER: usize = 64;

/// A constant slot's value.
#[derive(Clone, Debug, PartialEq)]
pub enum JetConst {
    /// A number.
    Num(f64),
    /// A parameter (a field of the struct), by name.
    Param(String),
}

/// One operation, writing coefficient k of its destination slot (`mpc_runtime::taylor`). The
/// fields are slot indices (`dst`, `sin`, `cos`, `w` written, the others read), except the
/// constants `c`, `p`, `sign` and the weights of `terms`.
#[derive(Clone, Debug, PartialEq)]
#[allow(missing_docs)]
pub enum JetOp {
    /// State `x` from the flow: x_k = f_{k−1}/k, `f` the slot of ẋ.
    Integrate { x: usize, f: usize },
    /// `c + Σ wᵢ·aᵢ`.
    Lin {
        dst: usize,
        c: f64,
        terms: Vec<(usize, f64)>,
    },
    /// `a·b`.
    Mul { dst: usize, a: usize, b: usize },
    /// `a / b`.
    Div { dst: usize, a: usize, b: usize },
    /// `exp a`.
    Exp { dst: usize, a: usize },
    /// `sin a` and `cos a`.
    SinCos { sin: usize, cos: usize, a: usize },
    /// `tanh a` (`sign = −1`) or `tan a` (`sign = 1`), with `w = 1 + sign·dst²`.
    TanhTan {
        dst: usize,
        w: usize,
        a: usize,
        sign: f64,
    },
    /// `ln a`.
    Ln { dst: usize, a: usize },
    /// `√a`.
    Sqrt { dst: usize, a: usize },
    /// `|a|`.
    Abs { dst: usize, a: usize },
    /// `a^p`, p constant.
    Powf { dst: usize, a: usize, p: f64 },
    /// `atan2(y, x)` with `q = x² + y²`.
    Atan2 {
        dst: usize,
        y: usize,
        x: usize,
        q: usize,
    },
}

/// The Taylor-mode program of the flow of f and the outputs h.
#[derive(Clone, Debug)]
pub struct JetProgram {
    /// Number of slots.
    pub slots: usize,
    /// Number of states (slots `0 … states − 1`).
    pub states: usize,
    /// Constant slots and their values.
    pub consts: Vec<(usize, JetConst)>,
    /// The operations on constants and parameters only, run once for coefficient 0 (their
    /// higher coefficients are exactly 0: they do not move along the flow).
    pub init: Vec<JetOp>,
    /// The operations, run in order for each coefficient.
    pub ops: Vec<JetOp>,
    /// Slot of each output h_i.
    pub outputs: Vec<usize>,
}

struct Lower<'g> {
    g: &'g Graph,
    states: &'g [String],
    slot: FxMap<ExprId, usize>,
    next: usize,
    consts: Vec<(usize, JetConst)>,
    ops: Vec<JetOp>,
    /// `a → (sin a, cos a)` slots, one `SinCos` per argument.
    trig: FxMap<ExprId, (usize, usize)>,
    /// Slot of each numeric constant.
    nums: Vec<(u64, usize)>,
}

impl Lower<'_> {
    fn fresh(&mut self) -> usize {
        self.next += 1;
        self.next - 1
    }

    fn num(&mut self, v: f64) -> usize {
        if let Some(&(_, s)) = self.nums.iter().find(|(b, _)| *b == v.to_bits()) {
            return s;
        }
        let s = self.fresh();
        self.consts.push((s, JetConst::Num(v)));
        self.nums.push((v.to_bits(), s));
        s
    }

    fn op(&mut self, op: impl FnOnce(usize) -> JetOp) -> usize {
        let d = self.fresh();
        self.ops.push(op(d));
        d
    }

    /// `b^n` for n ≥ 1 by repeated squaring.
    fn pow_int(&mut self, b: usize, n: u32) -> usize {
        if n == 1 {
            return b;
        }
        let half = self.pow_int(b, n / 2);
        let sq = self.op(|dst| JetOp::Mul {
            dst,
            a: half,
            b: half,
        });
        if n % 2 == 1 {
            self.op(|dst| JetOp::Mul { dst, a: sq, b })
        } else {
            sq
        }
    }

    fn product(&mut self, fs: &[(ExprId, i32)]) -> usize {
        let (mut num, mut den) = (None, None);
        for &(b, n) in fs {
            let p = self.pow_int(self.slot[&b], n.unsigned_abs());
            let acc = if n > 0 { &mut num } else { &mut den };
            *acc = Some(match *acc {
                None => p,
                Some(q) => self.op(|dst| JetOp::Mul { dst, a: q, b: p }),
            });
        }
        let num = num.unwrap_or_else(|| self.num(1.0));
        match den {
            None => num,
            Some(d) => self.op(|dst| JetOp::Div { dst, a: num, b: d }),
        }
    }

    fn trig(&mut self, a: usize, e: ExprId) -> (usize, usize) {
        if let Some(&t) = self.trig.get(&e) {
            return t;
        }
        let (sin, cos) = (self.fresh(), self.fresh());
        self.ops.push(JetOp::SinCos { sin, cos, a });
        self.trig.insert(e, (sin, cos));
        (sin, cos)
    }

    fn func(&mut self, f: Func, e: ExprId) -> usize {
        let a = self.slot[&e];
        match f {
            Func::Sin => self.trig(a, e).0,
            Func::Cos => self.trig(a, e).1,
            Func::Tan | Func::Tanh => {
                let sign = if f == Func::Tan { 1.0 } else { -1.0 };
                let w = self.fresh();
                self.op(|dst| JetOp::TanhTan { dst, w, a, sign })
            }
            Func::Exp => self.op(|dst| JetOp::Exp { dst, a }),
            Func::Ln => self.op(|dst| JetOp::Ln { dst, a }),
            Func::Sqrt => self.op(|dst| JetOp::Sqrt { dst, a }),
            Func::Abs => self.op(|dst| JetOp::Abs { dst, a }),
        }
    }

    fn node(&mut self, e: ExprId) -> usize {
        match self.g.node(e).clone() {
            Node::Const(v) => self.num(v),
            Node::Var(name) => match self.states.iter().position(|s| **s == *name) {
                Some(i) => i,
                None => {
                    let s = self.fresh();
                    self.consts.push((s, JetConst::Param(name.to_string())));
                    s
                }
            },
            Node::Add(ts, c) => {
                let terms = ts.iter().map(|&(t, k)| (self.slot[&t], k)).collect();
                self.op(|dst| JetOp::Lin { dst, c, terms })
            }
            Node::Mul(fs) => self.product(&fs),
            Node::Pow(a, b) => {
                let sa = self.slot[&a];
                match self.g.is_constant(b) {
                    Some(p) => self.op(|dst| JetOp::Powf { dst, a: sa, p }),
                    None => {
                        // a^b = exp(b·ln a)
                        let l = self.op(|dst| JetOp::Ln { dst, a: sa });
                        let sb = self.slot[&b];
                        let m = self.op(|dst| JetOp::Mul { dst, a: sb, b: l });
                        self.op(|dst| JetOp::Exp { dst, a: m })
                    }
                }
            }
            Node::Func(f, a) => self.func(f, a),
            Node::Atan2(y, x) => {
                let (sy, sx) = (self.slot[&y], self.slot[&x]);
                let xx = self.op(|dst| JetOp::Mul { dst, a: sx, b: sx });
                let yy = self.op(|dst| JetOp::Mul { dst, a: sy, b: sy });
                let q = self.op(|dst| JetOp::Lin {
                    dst,
                    c: 0.0,
                    terms: vec![(xx, 1.0), (yy, 1.0)],
                });
                self.op(|dst| JetOp::Atan2 {
                    dst,
                    y: sy,
                    x: sx,
                    q,
                })
            }
        }
    }
}

impl JetProgram {
    /// Lowers ẋ = `f` (one expression per state of `states`, in order) and the outputs `h`.
    /// Variables that are not states are parameters.
    pub fn lower(g: &Graph, states: &[String], f: &[ExprId], h: &[ExprId]) -> JetProgram {
        let mut l = Lower {
            g,
            states,
            slot: FxMap::default(),
            next: states.len(),
            consts: Vec::new(),
            ops: Vec::new(),
            trig: FxMap::default(),
            nums: Vec::new(),
        };
        let roots: Vec<ExprId> = f.iter().chain(h).copied().collect();
        let mut moving: FxMap<ExprId, bool> = FxMap::default();
        let (mut init, mut ops) = (Vec::new(), Vec::new());
        for e in g.reachable(&roots) {
            let node = g.node(e);
            let m = match node {
                Node::Var(v) => states.iter().any(|s| **s == **v),
                _ => {
                    let mut m = false;
                    node.for_each_child(|c| m |= moving[&c]);
                    m
                }
            };
            moving.insert(e, m);
            let s = l.node(e);
            l.slot.insert(e, s);
            // Operations on constants and parameters run once, for coefficient 0.
            if m { &mut ops } else { &mut init }.append(&mut l.ops);
        }
        let mut all: Vec<JetOp> = f
            .iter()
            .enumerate()
            .map(|(x, fi)| JetOp::Integrate { x, f: l.slot[fi] })
            .collect();
        all.append(&mut ops);
        JetProgram {
            slots: l.next,
            states: states.len(),
            consts: l.consts,
            init,
            ops: all,
            outputs: h.iter().map(|e| l.slot[e]).collect(),
        }
    }

    /// Number of operations (for the size budget and the report).
    pub fn len(&self) -> usize {
        self.init.len() + self.ops.len()
    }

    /// Whether the program has no operations.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The Lie derivatives `L_f^k h_i(x)`, k = 0 … `order` − 1, for each output, at the state `x`
    /// with the parameters `param`, run through `mpc_runtime::taylor` in `f64`. `order` is at
    /// most [`MAX_JET_ORDER`].
    pub fn eval(&self, x: &[f64], param: &dyn Fn(&str) -> f64, order: usize) -> Vec<Vec<f64>> {
        assert!(order <= MAX_JET_ORDER, "order {order} above MAX_JET_ORDER");
        let mut s = vec![[0.0f64; MAX_JET_ORDER]; self.slots];
        for (i, v) in x.iter().enumerate() {
            s[i][0] = *v;
        }
        for (slot, c) in &self.consts {
            s[*slot][0] = match c {
                JetConst::Num(v) => *v,
                JetConst::Param(p) => param(p),
            };
        }
        for op in &self.init {
            op.run(&mut s, 0);
        }
        for k in 0..order {
            for op in &self.ops {
                op.run(&mut s, k);
            }
        }
        let mut fact = 1.0;
        let facts: Vec<f64> = (0..order)
            .map(|k| {
                if k > 0 {
                    fact *= k as f64;
                }
                fact
            })
            .collect();
        self.outputs
            .iter()
            .map(|&o| (0..order).map(|k| facts[k] * s[o][k]).collect())
            .collect()
    }
}

impl JetOp {
    /// Coefficient `k` of this operation's slot(s).
    pub fn run<const K: usize>(&self, s: &mut [[f64; K]], k: usize) {
        use mpc_runtime::taylor as t;
        match *self {
            JetOp::Integrate { x, f } => t::integrate(s, x, f, k),
            JetOp::Lin { dst, c, ref terms } => t::lin(s, dst, c, terms, k),
            JetOp::Mul { dst, a, b } => t::mul(s, dst, a, b, k),
            JetOp::Div { dst, a, b } => t::div(s, dst, a, b, k),
            JetOp::Exp { dst, a } => t::exp(s, dst, a, k),
            JetOp::SinCos { sin, cos, a } => t::sin_cos(s, sin, cos, a, k),
            JetOp::TanhTan { dst, w, a, sign } => t::tanh_tan(s, dst, w, a, sign, k),
            JetOp::Ln { dst, a } => t::ln(s, dst, a, k),
            JetOp::Sqrt { dst, a } => t::sqrt(s, dst, a, k),
            JetOp::Abs { dst, a } => t::abs(s, dst, a, k),
            JetOp::Powf { dst, a, p } => t::powf(s, dst, a, p, k),
            JetOp::Atan2 { dst, y, x, q } => t::atan2(s, dst, y, x, q, k),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every function of the engine, lowered, against the symbolic Lie derivatives.
    #[test]
    fn jets_equal_symbolic_lie_derivatives() {
        let states: Vec<String> = ["x1", "x2", "x3"].iter().map(|s| s.to_string()).collect();
        let cases = [
            (
                [
                    "x2 + 0.1 * (x1.sin() * x3.exp()).tanh()",
                    "x3 - x1 * x2 / (1.0 + x3 * x3)",
                    "-x1 + (x2.cos()).powi(3) + a * x3.atan2(1.0 + x1 * x1)",
                ],
                "x1 + x2.sqrt()",
            ),
            (
                [
                    "(x2 + 2.0).ln() + x3.tan()",
                    "x1.abs() + x3.powf(1.5) + x2.powf(x1)",
                    "(x1 * x2).sin() / (2.0 + x3.cos())",
                ],
                "x1 * x3 + a * x2.powi(-2)",
            ),
        ];
        for (f, h) in cases {
            let mut g = Graph::new();
            let known: Vec<String> = states.iter().cloned().chain(["a".to_string()]).collect();
            let f: Vec<ExprId> = f.iter().map(|e| g.parse_str(e, &known).unwrap()).collect();
            let h = g.parse_str(h, &known).unwrap();
            let prog = JetProgram::lower(&g, &states, &f, &[h]);
            let x = [0.7, 0.4, 0.9];
            let env = |v: &str| match v {
                "x1" => Some(x[0]),
                "x2" => Some(x[1]),
                "x3" => Some(x[2]),
                "a" => Some(1.3),
                _ => None,
            };
            let jets = prog.eval(&x, &|_| 1.3, 5);
            let mut phi = h;
            for (k, &jet) in jets[0].iter().enumerate() {
                let sym = g.eval(phi, &env).unwrap();
                assert!(
                    (sym - jet).abs() <= 1e-11 * (1.0 + sym.abs()),
                    "L_f^{k} h: symbolic {sym}, Taylor {jet}"
                );
                phi = g.lie_derivative(phi, &f, &states);
            }
        }
    }
}
