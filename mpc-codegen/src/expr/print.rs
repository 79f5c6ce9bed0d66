//! Printing: plain math syntax that SymPy reads, and LaTeX.

use super::{ExprId, Func, FxMap, Graph, Node};

/// Precedence levels of the printed forms.
const ADD: u8 = 1;
/// Products, quotients and unary minus (`-x^2` is `-(x^2)`, as in SymPy).
const MUL: u8 = 2;
const POW: u8 = 3;
const ATOM: u8 = 4;

/// A number in plain syntax: integers without a point, otherwise Rust's shortest round-trip
/// form (`0.1`, `1e-20`), which SymPy reads back exactly.
pub(crate) fn fmt_num(v: f64) -> String {
    if !v.is_finite() {
        return if v.is_nan() {
            "nan".into()
        } else if v > 0.0 {
            "oo".into()
        } else {
            "-oo".into()
        };
    }
    if v.fract() == 0.0 && v.abs() < 1e16 {
        format!("{}", v as i64)
    } else {
        format!("{v:?}")
    }
}

struct Printer<'g> {
    g: &'g Graph,
    latex: bool,
    memo: FxMap<ExprId, (String, u8)>,
}

impl Printer<'_> {
    fn wrap(&self, (s, p): (String, u8), min: u8) -> String {
        if p >= min {
            s
        } else if self.latex {
            format!("\\left({s}\\right)")
        } else {
            format!("({s})")
        }
    }

    fn num(&self, v: f64) -> String {
        let s = fmt_num(v);
        if self.latex { latex_num(&s) } else { s }
    }

    fn print(&mut self, e: ExprId) -> (String, u8) {
        if let Some(r) = self.memo.get(&e) {
            return r.clone();
        }
        let r = self.print_node(e);
        self.memo.insert(e, r.clone());
        r
    }

    fn print_node(&mut self, e: ExprId) -> (String, u8) {
        let g = self.g;
        match g.node(e) {
            Node::Const(v) => (self.num(*v), if *v < 0.0 { MUL } else { ATOM }),
            Node::Var(n) => (
                if self.latex {
                    latex_name(n)
                } else {
                    n.to_string()
                },
                ATOM,
            ),
            Node::Func(f, a) => {
                let (arg, _) = self.print(*a);
                (self.func(*f, &arg), ATOM)
            }
            Node::Atan2(y, x) => {
                let (y, _) = self.print(*y);
                let (x, _) = self.print(*x);
                if self.latex {
                    (
                        format!("\\operatorname{{atan2}}{{\\left({y}, {x}\\right)}}"),
                        ATOM,
                    )
                } else {
                    (format!("atan2({y}, {x})"), ATOM)
                }
            }
            Node::Pow(a, b) => {
                let base = self.print(*a);
                let base = self.wrap(base, ATOM);
                let exp = self.print(*b);
                if self.latex {
                    (format!("{base}^{{{}}}", exp.0), POW)
                } else {
                    let exp = self.wrap(exp, ATOM);
                    (format!("{base}^{exp}"), POW)
                }
            }
            Node::Mul(fs) => {
                // Symbols first, then functions and powers, parenthesized sums last:
                // `2*x1*(x1^2 + x2)`, `y*sin(x)^2`.
                let mut num = Vec::new();
                let mut den = Vec::new();
                for &(b, n) in fs.iter() {
                    let s = (rank(g, b), self.power(b, n.unsigned_abs()));
                    if n > 0 { num.push(s) } else { den.push(s) }
                }
                num.sort();
                den.sort();
                let num: Vec<String> = num.into_iter().map(|t| t.1).collect();
                let den: Vec<String> = den.into_iter().map(|t| t.1).collect();
                (self.fraction(num, den), MUL)
            }
            Node::Add(ts, c) => {
                // Higher degree first, then alphabetical, as SymPy orders polynomials.
                let mut terms: Vec<(i64, u8, String, f64)> = ts
                    .iter()
                    .map(|&(t, k)| {
                        let (s, p) = self.print(t);
                        let s = self.wrap((s, p), MUL);
                        let r = g.factors(t).iter().map(|f| rank(g, f.0)).max().unwrap_or(0);
                        (-degree(g, t), r, s, k)
                    })
                    .collect();
                terms.sort_by(|a, b| (a.0, a.1, &a.2).cmp(&(b.0, b.1, &b.2)));
                let terms: Vec<(String, f64)> = terms.into_iter().map(|t| (t.2, t.3)).collect();
                let mut out = String::new();
                for (i, (s, k)) in terms.iter().enumerate() {
                    let body = if k.abs() == 1.0 {
                        s.clone()
                    } else if self.latex {
                        if let Some(rest) = s.strip_prefix("\\frac{1}") {
                            format!("\\frac{{{}}}{rest}", self.num(k.abs()))
                        } else {
                            format!("{} {s}", self.num(k.abs()))
                        }
                    } else if let Some(rest) = s.strip_prefix("1/") {
                        format!("{}/{rest}", self.num(k.abs()))
                    } else {
                        format!("{}*{s}", self.num(k.abs()))
                    };
                    match (i, *k < 0.0) {
                        (0, true) => out.push('-'),
                        (0, false) => {}
                        (_, true) => out.push_str(" - "),
                        (_, false) => out.push_str(" + "),
                    }
                    out.push_str(&body);
                }
                if *c != 0.0 {
                    out.push_str(if *c < 0.0 { " - " } else { " + " });
                    out.push_str(&self.num(c.abs()));
                }
                let p = if ts.len() == 1 && *c == 0.0 { MUL } else { ADD };
                (out, p)
            }
        }
    }

    /// `b^n` as a factor of a product (`n ≥ 1`).
    fn power(&mut self, b: ExprId, n: u32) -> String {
        let base = self.print(b);
        if n == 1 {
            return self.wrap(base, POW);
        }
        if self.latex {
            // sin^2 x style for functions, as SymPy prints them.
            if let Some((f, a)) = self.g.as_func(b)
                && !matches!(f, Func::Sqrt | Func::Abs)
            {
                let (arg, _) = self.print(a);
                return format!("\\{}^{{{n}}}{{\\left({arg}\\right)}}", latex_func_name(f));
            }
            format!("{}^{{{n}}}", self.wrap(base, ATOM))
        } else {
            format!("{}^{n}", self.wrap(base, ATOM))
        }
    }

    fn fraction(&self, num: Vec<String>, den: Vec<String>) -> String {
        let sep = if self.latex { " " } else { "*" };
        let n = if num.is_empty() {
            "1".to_string()
        } else {
            num.join(sep)
        };
        if den.is_empty() {
            return n;
        }
        let d = den.join(sep);
        if self.latex {
            format!("\\frac{{{n}}}{{{d}}}")
        } else if den.len() == 1 {
            format!("{n}/{d}")
        } else {
            format!("{n}/({d})")
        }
    }

    fn func(&self, f: Func, arg: &str) -> String {
        if !self.latex {
            return format!("{}({arg})", f.name());
        }
        match f {
            Func::Sqrt => format!("\\sqrt{{{arg}}}"),
            Func::Abs => format!("\\left|{{{arg}}}\\right|"),
            _ => format!("\\{}{{\\left({arg}\\right)}}", latex_func_name(f)),
        }
    }
}

/// Print order of a factor: symbols, then functions and powers, then sums.
fn rank(g: &Graph, b: ExprId) -> u8 {
    match g.node(b) {
        Node::Var(_) | Node::Const(_) => 0,
        Node::Add(..) => 2,
        _ => 1,
    }
}

/// Total degree of a monic term, counting positive powers of its factors.
fn degree(g: &Graph, t: ExprId) -> i64 {
    match g.node(t) {
        Node::Mul(fs) => fs.iter().map(|&(_, n)| i64::from(n.max(0))).sum(),
        _ => 1,
    }
}

fn latex_func_name(f: Func) -> &'static str {
    match f {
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

fn latex_num(s: &str) -> String {
    match s.split_once('e') {
        Some((m, e)) => format!("{m} \\cdot 10^{{{e}}}"),
        None => s.to_string(),
    }
}

const GREEK: &[&str] = &[
    "alpha", "beta", "gamma", "delta", "epsilon", "zeta", "eta", "theta", "iota", "kappa",
    "lambda", "mu", "nu", "xi", "pi", "rho", "sigma", "tau", "upsilon", "phi", "chi", "psi",
    "omega", "Gamma", "Delta", "Theta", "Lambda", "Xi", "Pi", "Sigma", "Upsilon", "Phi", "Psi",
    "Omega",
];

/// `x1 → x_{1}`, `theta_dot → \theta_{dot}`, `omega → \omega`.
fn latex_name(n: &str) -> String {
    let (head, sub) = match n.split_once('_') {
        Some((h, s)) if !h.is_empty() && !s.is_empty() => (h, Some(s.to_string())),
        _ => {
            let split = n.trim_end_matches(|c: char| c.is_ascii_digit()).len();
            if split > 0 && split < n.len() {
                (&n[..split], Some(n[split..].to_string()))
            } else {
                (n, None)
            }
        }
    };
    let head = if GREEK.contains(&head) {
        format!("\\{head}")
    } else if head.chars().count() > 1 {
        format!("\\mathrm{{{head}}}")
    } else {
        head.to_string()
    };
    match sub {
        Some(s) => format!("{head}_{{{}}}", s.replace('_', "\\_")),
        None => head,
    }
}

impl Graph {
    /// Plain math syntax SymPy parses (`2*x1*(x1^2 + x2) + x1`): `^` for powers, `/` for negative
    /// powers, `ln`, `sqrt`, `abs`, `atan2(y, x)`; numbers round-trip exactly. Terms are printed
    /// in a fixed order, independent of the order the graph was built in.
    pub fn to_math(&self, e: ExprId) -> String {
        Printer {
            g: self,
            latex: false,
            memo: FxMap::default(),
        }
        .print(e)
        .0
    }

    /// [`Graph::to_math`] if the tree form of `e` has at most `max_ops` operations (the printed
    /// text grows with the tree, not with the shared DAG), else a one-line summary giving the
    /// count. Doc comments of generated code use this, so that their size stays bounded.
    pub fn to_math_within(&self, e: ExprId, max_ops: usize) -> String {
        let ops = self.count_ops(e);
        if ops > max_ops {
            format!(
                "… ({ops} operations as a tree; `mpc-codegen report` prints it in full up to 100,000)"
            )
        } else {
            self.to_math(e)
        }
    }

    /// LaTeX (`\frac{x_{1}}{2} + \sin{\left(x_{2}\right)}`).
    pub fn to_latex(&self, e: ExprId) -> String {
        Printer {
            g: self,
            latex: true,
            memo: FxMap::default(),
        }
        .print(e)
        .0
    }
}
