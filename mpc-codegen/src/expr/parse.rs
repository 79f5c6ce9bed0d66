//! `syn::Expr` → [`ExprId`]: what users write inside the macro attributes.

use super::eval::eval_node;
use super::{ExprId, Func, FxMap, Graph, Node};
use std::cell::{Cell, RefCell};
use syn::{BinOp, Expr, Lit, UnOp};

/// Deepest nesting of parentheses, calls, method receivers and unary minus accepted in one
/// expression. Chains of `+ - * /` (`a + b + … + z`, any length) do not nest and are not
/// limited; the limit keeps the compiler's recursion (and rustc's, on the emitted code) bounded.
pub const MAX_NESTING: usize = 200;

/// The constants of `std::f64::consts`, accepted as `PI`, `f64::consts::PI`,
/// `std::f64::consts::PI` or `core::f64::consts::PI`.
pub const CONSTS: &[(&str, f64)] = &[
    ("PI", std::f64::consts::PI),
    ("TAU", std::f64::consts::TAU),
    ("E", std::f64::consts::E),
    ("FRAC_PI_2", std::f64::consts::FRAC_PI_2),
    ("FRAC_PI_3", std::f64::consts::FRAC_PI_3),
    ("FRAC_PI_4", std::f64::consts::FRAC_PI_4),
    ("FRAC_PI_6", std::f64::consts::FRAC_PI_6),
    ("FRAC_PI_8", std::f64::consts::FRAC_PI_8),
    ("FRAC_1_PI", std::f64::consts::FRAC_1_PI),
    ("FRAC_2_PI", std::f64::consts::FRAC_2_PI),
    ("FRAC_2_SQRT_PI", std::f64::consts::FRAC_2_SQRT_PI),
    ("SQRT_2", std::f64::consts::SQRT_2),
    ("FRAC_1_SQRT_2", std::f64::consts::FRAC_1_SQRT_2),
    ("LN_2", std::f64::consts::LN_2),
    ("LN_10", std::f64::consts::LN_10),
    ("LOG2_E", std::f64::consts::LOG2_E),
    ("LOG10_E", std::f64::consts::LOG10_E),
    ("LOG2_10", std::f64::consts::LOG2_10),
    ("LOG10_2", std::f64::consts::LOG10_2),
];

/// What the parser accepts, for error messages.
pub const ACCEPTED: &str = "number literals, the declared identifiers, unary `-`, `+ - * /`, \
parentheses, the methods `.sin() .cos() .tan() .exp() .ln() .sqrt() .abs() .tanh() .powi(n) \
.powf(e) .atan2(x)`, the same as functions (`sin(x)`, `f64::sin(x)`, `atan2(y, x)`), and `PI` \
or `std::f64::consts::*`";

/// Levenshtein distance, for "did you mean".
pub(crate) fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, &cb) in b.iter().enumerate() {
            cur[j + 1] = (prev[j] + usize::from(ca != cb))
                .min(prev[j + 1] + 1)
                .min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

/// The closest candidate to `name`, if close enough to be a plausible typo.
pub fn did_you_mean<'a>(
    name: &str,
    candidates: impl IntoIterator<Item = &'a str>,
) -> Option<&'a str> {
    let limit = (name.chars().count() / 3).max(1);
    candidates
        .into_iter()
        .map(|c| (edit_distance(name, c), c))
        .filter(|&(d, _)| d <= limit)
        .min_by_key(|&(d, _)| d)
        .map(|(_, c)| c)
}

/// Methods with their number of arguments besides the receiver.
const METHODS: &[(&str, usize)] = &[
    ("sin", 0),
    ("cos", 0),
    ("tan", 0),
    ("exp", 0),
    ("ln", 0),
    ("sqrt", 0),
    ("abs", 0),
    ("tanh", 0),
    ("powi", 1),
    ("powf", 1),
    ("atan2", 1),
];

fn kind(e: &Expr) -> &'static str {
    match e {
        Expr::Array(_) => "an array",
        Expr::Assign(_) => "an assignment",
        Expr::Block(_) => "a block",
        Expr::Cast(_) => "a cast (write the number as a float literal instead)",
        Expr::Closure(_) => "a closure",
        Expr::Field(_) => "a field access",
        Expr::If(_) => "an `if` expression",
        Expr::Index(_) => "an index expression",
        Expr::Macro(_) => "a macro call",
        Expr::Match(_) => "a `match` expression",
        Expr::Reference(_) => "a reference",
        Expr::Tuple(_) => "a tuple",
        Expr::Range(_) => "a range",
        Expr::Struct(_) => "a struct literal",
        _ => "this kind of expression",
    }
}

/// Values of the variables at a point (`None`: unknown there, not checked).
pub type Env<'a> = &'a dyn Fn(&str) -> Option<f64>;

struct Parser<'a> {
    known: &'a [String],
    /// The point (the operating point) at which every subexpression must be finite.
    at: Option<Env<'a>>,
    /// Values of nodes at `at`, memoized.
    vals: RefCell<FxMap<ExprId, Option<f64>>>,
    depth: Cell<usize>,
}

/// The source text of `e`, shortened for a message.
fn text_of(e: &Expr) -> String {
    let t = quote::ToTokens::to_token_stream(e).to_string();
    if t.chars().count() > 60 {
        format!("{}…", t.chars().take(57).collect::<String>())
    } else {
        t
    }
}

/// Why `e` may have come out non-finite, from its outermost operation.
fn non_finite_hint(e: &Expr) -> &'static str {
    let name = match e {
        Expr::MethodCall(m) => m.method.to_string(),
        Expr::Call(c) => match &*c.func {
            Expr::Path(p) => p
                .path
                .segments
                .last()
                .map(|s| s.ident.to_string())
                .unwrap_or_default(),
            _ => String::new(),
        },
        Expr::Binary(b) if matches!(b.op, BinOp::Div(_)) => "/".into(),
        Expr::Binary(_) => "+".into(),
        _ => String::new(),
    };
    match name.as_str() {
        "ln" | "log" => " (`ln` is finite only for positive arguments)",
        "sqrt" => " (`sqrt` is real only for arguments ≥ 0)",
        "/" => " (a division by zero)",
        "powi" | "powf" => " (a power of zero with a negative exponent, or of a negative base)",
        "tan" => " (`tan` at an odd multiple of π/2)",
        "+" => " (beyond the range of f64, or an operand is undefined)",
        _ => "",
    }
}

impl Parser<'_> {
    /// Parses `e` and refuses it if it is not finite (constant parts, or at the point `at`).
    fn expr(&self, g: &mut Graph, e: &Expr) -> syn::Result<ExprId> {
        let d = self.depth.get() + 1;
        if d > MAX_NESTING {
            return Err(syn::Error::new_spanned(
                e,
                format!(
                    "this expression is nested more than {MAX_NESTING} levels deep (parentheses, calls, \
                     unary `-`); that is the limit of the model's expressions (chains of `+ - * /` of any \
                     length are accepted)"
                ),
            ));
        }
        self.depth.set(d);
        let r = self.expr_node(g, e);
        self.depth.set(d - 1);
        let id = r?;
        self.check_finite(g, e, id)?;
        Ok(id)
    }

    fn check_finite(&self, g: &Graph, e: &Expr, id: ExprId) -> syn::Result<()> {
        if g.is_poisoned(id) {
            let value = match g.constant_value(id) {
                Some(v) => format!("it evaluates to {v}"),
                None => "a constant part of it is infinite or undefined".to_string(),
            };
            return Err(syn::Error::new_spanned(
                e,
                format!(
                    "`{}` is not finite: {value}{}; constant parts of an expression are computed at \
                     compile time and must be finite numbers",
                    text_of(e),
                    non_finite_hint(e)
                ),
            ));
        }
        if let (Some(at), Some(v)) = (self.at, self.value_at(g, id))
            && !v.is_finite()
        {
            let vars: Vec<String> = g
                .variables(id)
                .into_iter()
                .map(|n| format!("{n} = {}", at(&n).unwrap_or(f64::NAN)))
                .collect();
            return Err(syn::Error::new_spanned(
                e,
                format!(
                    "`{}` is not finite at the operating point ({}): it evaluates to {v}{}; the model must be \
                     defined at its operating point (choose another one, or change the expression)",
                    text_of(e),
                    vars.join(", "),
                    non_finite_hint(e)
                ),
            ));
        }
        Ok(())
    }

    /// The value of `e` at the point `at` (`None` if a variable is unknown there); memoized,
    /// without recursion.
    fn value_at(&self, g: &Graph, e: ExprId) -> Option<f64> {
        let at = self.at?;
        let mut vals = self.vals.borrow_mut();
        let mut stack = vec![e];
        while let Some(&n) = stack.last() {
            if vals.contains_key(&n) {
                stack.pop();
                continue;
            }
            let mut missing = false;
            g.node(n).for_each_child(|c| {
                if !vals.contains_key(&c) {
                    stack.push(c);
                    missing = true;
                }
            });
            if missing {
                continue;
            }
            stack.pop();
            let v = match g.node(n) {
                Node::Var(name) => at(name),
                node => {
                    let mut known = true;
                    node.for_each_child(|c| known &= vals[&c].is_some());
                    known.then(|| eval_node(node, |c| vals[&c].unwrap_or(f64::NAN)))
                }
            };
            vals.insert(n, v);
        }
        vals[&e]
    }

    fn expr_node(&self, g: &mut Graph, e: &Expr) -> syn::Result<ExprId> {
        match e {
            Expr::Lit(l) => self.lit(g, &l.lit),
            Expr::Paren(p) => self.expr(g, &p.expr),
            Expr::Group(p) => self.expr(g, &p.expr),
            Expr::Path(p) => {
                if p.qself.is_some() {
                    return Err(syn::Error::new_spanned(
                        p,
                        "qualified paths are not accepted here",
                    ));
                }
                self.path(g, &p.path)
            }
            Expr::Unary(u) => match u.op {
                UnOp::Neg(_) => {
                    let a = self.expr(g, &u.expr)?;
                    Ok(g.neg(a))
                }
                _ => Err(syn::Error::new_spanned(
                    u.op,
                    "only unary `-` is accepted in an expression of the model",
                )),
            },
            Expr::Binary(b) => {
                let op = match b.op {
                    BinOp::Add(_) => 0,
                    BinOp::Sub(_) => 1,
                    BinOp::Mul(_) => 2,
                    BinOp::Div(_) => 3,
                    BinOp::BitXor(_) => {
                        return Err(syn::Error::new_spanned(
                            b.op,
                            "`^` is bitwise xor in Rust, not a power; write `x.powi(2)` for an \
                             integer power or `x.powf(e)` for a real one",
                        ));
                    }
                    _ => {
                        return Err(syn::Error::new_spanned(
                            b.op,
                            format!(
                                "operator `{}` is not accepted; the operators are `+ - * /`",
                                quote::ToTokens::to_token_stream(&b.op)
                            ),
                        ));
                    }
                };
                if op >= 2 {
                    // A chain `a * b / c * …` is one product, independent of association.
                    let mut fs = Vec::new();
                    self.product_chain(g, e, &mut fs)?;
                    return Ok(g.product(&fs));
                }
                self.sum_chain(g, e)
            }
            Expr::MethodCall(m) => {
                let name = m.method.to_string();
                if let Some(t) = &m.turbofish {
                    return Err(syn::Error::new_spanned(
                        t,
                        "type arguments are not accepted here",
                    ));
                }
                let args: Vec<&Expr> = std::iter::once(&*m.receiver).chain(m.args.iter()).collect();
                self.call(g, &name, &m.method, &args, false)
            }
            Expr::Call(c) => {
                let Expr::Path(p) = &*c.func else {
                    return Err(syn::Error::new_spanned(
                        &c.func,
                        format!(
                            "only the functions of the model can be called; accepted: {ACCEPTED}"
                        ),
                    ));
                };
                let segs: Vec<String> = p
                    .path
                    .segments
                    .iter()
                    .map(|s| s.ident.to_string())
                    .collect();
                let prefix: Vec<&str> = segs[..segs.len().saturating_sub(1)]
                    .iter()
                    .map(String::as_str)
                    .collect();
                let prefix_ok = p.qself.is_none()
                    && p.path.segments.iter().all(|s| s.arguments.is_none())
                    && matches!(prefix[..], [] | ["f64"] | ["f32"]);
                let Some(last) = p.path.segments.last().map(|s| &s.ident) else {
                    return Err(syn::Error::new_spanned(&p.path, "empty path"));
                };
                if !prefix_ok {
                    return Err(syn::Error::new_spanned(
                        &p.path,
                        format!(
                            "unknown function `{}`; accepted: {ACCEPTED}",
                            quote::ToTokens::to_token_stream(&p.path)
                        ),
                    ));
                }
                let args: Vec<&Expr> = c.args.iter().collect();
                self.call(g, &last.to_string(), last, &args, true)
            }
            other => Err(syn::Error::new_spanned(
                other,
                format!(
                    "{} is not accepted in an expression of the model; accepted: {ACCEPTED}",
                    kind(other)
                ),
            )),
        }
    }

    /// The factors of a left-nested chain of `*` and `/`, walked without recursion (a product
    /// of any length).
    fn product_chain(
        &self,
        g: &mut Graph,
        e: &Expr,
        fs: &mut Vec<(ExprId, i32)>,
    ) -> syn::Result<()> {
        let mut right: Vec<(&Expr, i32)> = Vec::new();
        let mut cur = e;
        while let Expr::Binary(b) = cur {
            let exp = match b.op {
                BinOp::Mul(_) => 1,
                BinOp::Div(_) => -1,
                _ => break,
            };
            right.push((&b.right, exp));
            cur = &b.left;
        }
        fs.push((self.expr(g, cur)?, 1));
        for (r, exp) in right.into_iter().rev() {
            fs.push((self.expr(g, r)?, exp));
        }
        Ok(())
    }

    /// A left-nested chain of `+` and `-` as one sum, walked without recursion (a sum of any
    /// length, built in one step).
    fn sum_chain(&self, g: &mut Graph, e: &Expr) -> syn::Result<ExprId> {
        let mut right: Vec<(&Expr, f64)> = Vec::new();
        let mut cur = e;
        while let Expr::Binary(b) = cur {
            let k = match b.op {
                BinOp::Add(_) => 1.0,
                BinOp::Sub(_) => -1.0,
                _ => break,
            };
            right.push((&b.right, k));
            cur = &b.left;
        }
        let mut terms = Vec::with_capacity(right.len() + 1);
        terms.push((self.expr(g, cur)?, 1.0));
        for (r, k) in right.into_iter().rev() {
            terms.push((self.expr(g, r)?, k));
        }
        Ok(g.sum(&terms, 0.0))
    }

    fn lit(&self, g: &mut Graph, l: &Lit) -> syn::Result<ExprId> {
        let v = match l {
            Lit::Float(f) => f.base10_parse::<f64>()?,
            Lit::Int(i) => i.base10_parse::<f64>()?,
            other => {
                return Err(syn::Error::new_spanned(
                    other,
                    "only number literals are accepted here (`2`, `0.5`, `1e-3`)",
                ));
            }
        };
        if !v.is_finite() {
            return Err(syn::Error::new_spanned(
                l,
                "this number is too large for an f64",
            ));
        }
        Ok(g.constant(v))
    }

    fn path(&self, g: &mut Graph, p: &syn::Path) -> syn::Result<ExprId> {
        let segs: Vec<String> = p.segments.iter().map(|s| s.ident.to_string()).collect();
        if let Some(s) = p.segments.iter().find(|s| !s.arguments.is_none()) {
            return Err(syn::Error::new_spanned(
                &s.arguments,
                "generic arguments are not accepted here",
            ));
        }
        let last = p.segments.last().map(|s| &s.ident);
        let Some(last) = last else {
            return Err(syn::Error::new_spanned(p, "empty path"));
        };
        let name = last.to_string();
        if segs.len() == 1 && p.leading_colon.is_none() {
            if self.known.contains(&name) {
                return Ok(g.var(&name));
            }
            if let Some(&(_, v)) = CONSTS.iter().find(|c| c.0 == name) {
                return Ok(g.constant(v));
            }
            let mut msg = format!("unknown identifier `{name}`");
            let cands = self
                .known
                .iter()
                .map(String::as_str)
                .chain(CONSTS.iter().map(|c| c.0));
            if let Some(s) = did_you_mean(&name, cands) {
                msg.push_str(&format!("; did you mean `{s}`?"));
            }
            if self.known.is_empty() {
                msg.push_str("; no identifiers are declared here");
            } else {
                let list: Vec<String> = self.known.iter().map(|k| format!("`{k}`")).collect();
                msg.push_str(&format!(
                    "; the declared identifiers are {}",
                    list.join(", ")
                ));
            }
            msg.push_str(", and the constants `PI`, `E`, `TAU`, … of `std::f64::consts`");
            return Err(syn::Error::new_spanned(last, msg));
        }
        let prefix: Vec<&str> = segs[..segs.len().saturating_sub(1)]
            .iter()
            .map(String::as_str)
            .collect();
        let prefix_ok = matches!(
            prefix[..],
            ["consts"] | ["f64", "consts"] | ["std", "f64", "consts"] | ["core", "f64", "consts"]
        );
        if prefix_ok {
            if let Some(&(_, v)) = CONSTS.iter().find(|c| c.0 == name) {
                return Ok(g.constant(v));
            }
            let mut msg = format!("`{name}` is not a constant of `std::f64::consts`");
            if let Some(s) = did_you_mean(&name, CONSTS.iter().map(|c| c.0)) {
                msg.push_str(&format!("; did you mean `{s}`?"));
            }
            return Err(syn::Error::new_spanned(last, msg));
        }
        Err(syn::Error::new_spanned(
            p,
            format!(
                "unknown path `{}`; paths are accepted only for `std::f64::consts::*`",
                quote::ToTokens::to_token_stream(p)
            ),
        ))
    }

    /// A method call (`args[0]` is the receiver) or a free function call.
    fn call(
        &self,
        g: &mut Graph,
        name: &str,
        name_tok: &syn::Ident,
        args: &[&Expr],
        free: bool,
    ) -> syn::Result<ExprId> {
        let Some(&(_, extra)) = METHODS.iter().find(|m| m.0 == name) else {
            let mut msg = format!("unknown function `{name}`");
            if let Some(s) = did_you_mean(name, METHODS.iter().map(|m| m.0)) {
                msg.push_str(&format!("; did you mean `{s}`?"));
            }
            msg.push_str(&format!("; accepted: {ACCEPTED}"));
            return Err(syn::Error::new_spanned(name_tok, msg));
        };
        if args.len() != extra + 1 {
            let want = if free { extra + 1 } else { extra };
            let got = if free { args.len() } else { args.len() - 1 };
            return Err(syn::Error::new_spanned(
                name_tok,
                format!(
                    "`{name}` takes {want} argument{}, found {got}",
                    if want == 1 { "" } else { "s" }
                ),
            ));
        }
        let a = self.expr(g, args[0])?;
        if let Some(f) = Func::from_name(name).filter(|_| extra == 0) {
            return Ok(g.func(f, a));
        }
        let b = self.expr(g, args[1])?;
        match name {
            "powi" => match g.is_constant(b) {
                Some(n) if n.fract() == 0.0 && n.abs() <= i32::MAX as f64 => {
                    Ok(g.powi(a, n as i32))
                }
                _ => Err(syn::Error::new_spanned(
                    args[1],
                    "`powi` takes an integer constant exponent; use `.powf(e)` for a real or \
                     symbolic exponent",
                )),
            },
            "powf" => Ok(g.powf(a, b)),
            _ => Ok(g.atan2(a, b)),
        }
    }
}

impl Graph {
    /// Parses a user expression. `known` lists the identifiers allowed (states, inputs,
    /// parameters); anything else is a [`syn::Error`] spanned on the offending token, saying what
    /// is wrong and listing what is accepted. Never panics.
    ///
    /// Constant parts must be finite: `1.0 / 0.0`, `1e308 * 10.0`, `(-1.0).sqrt()` are errors
    /// spanned on the offending subexpression, saying which value was not finite. Nesting is
    /// limited to [`MAX_NESTING`] levels; chains of `+ - * /` of any length are accepted.
    pub fn parse(&mut self, e: &Expr, known: &[String]) -> syn::Result<ExprId> {
        self.parse_in(e, known, None)
    }

    /// As [`Graph::parse`], and also refuses every subexpression that is not finite at the point
    /// `at` (the operating point: `x1.ln()` at x1 = 0, `(x1 - 1.0).sqrt()` at x1 = 0), with an
    /// error spanned on it. Variables for which `at` gives `None` are not checked.
    pub fn parse_at(
        &mut self,
        e: &Expr,
        known: &[String],
        at: &dyn Fn(&str) -> Option<f64>,
    ) -> syn::Result<ExprId> {
        self.parse_in(e, known, Some(at))
    }

    fn parse_in(&mut self, e: &Expr, known: &[String], at: Option<Env>) -> syn::Result<ExprId> {
        Parser {
            known,
            at,
            vals: RefCell::default(),
            depth: Cell::new(0),
        }
        .expr(self, e)
    }

    /// Parses a Rust expression given as text (convenience for tests and the CLI).
    pub fn parse_str(&mut self, s: &str, known: &[String]) -> syn::Result<ExprId> {
        let e: Expr = syn::parse_str(s)?;
        self.parse(&e, known)
    }
}
