//! Property tests on random expressions: simplification preserves values, derivatives agree
//! with dual numbers, CSE'd Rust preserves values (through a tiny interpreter of the emitted
//! tokens), and printing then parsing round-trips.

use mpc_codegen::expr::{EmitOptions, ExprId, Func, Graph};
use num_dual::{Dual64, DualNum};
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use quote::{format_ident, quote};

const VARS: [&str; 3] = ["x", "y", "z"];
const POINT: [f64; 3] = [0.7, -1.3, 0.4];

/// A random expression, kept as a tree so that it can be evaluated without the engine.
#[derive(Clone, Debug)]
enum E {
    Var(usize),
    Const(f64),
    Neg(Box<E>),
    Add(Box<E>, Box<E>),
    Sub(Box<E>, Box<E>),
    Mul(Box<E>, Box<E>),
    Div(Box<E>, Box<E>),
    Powi(Box<E>, i32),
    Func(Func, Box<E>),
    Atan2(Box<E>, Box<E>),
}

fn arb() -> impl Strategy<Value = E> {
    let leaf = prop_oneof![
        (0usize..3).prop_map(E::Var),
        (-6i32..=6).prop_map(|k| E::Const(k as f64 / 2.0)),
        Just(E::Const(0.1)),
    ];
    leaf.prop_recursive(5, 48, 2, |inner| {
        let f = prop_oneof![
            Just(Func::Sin),
            Just(Func::Cos),
            Just(Func::Tan),
            Just(Func::Exp),
            Just(Func::Ln),
            Just(Func::Sqrt),
            Just(Func::Abs),
            Just(Func::Tanh),
        ];
        prop_oneof![
            inner.clone().prop_map(|a| E::Neg(Box::new(a))),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| E::Add(Box::new(a), Box::new(b))),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| E::Sub(Box::new(a), Box::new(b))),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| E::Mul(Box::new(a), Box::new(b))),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| E::Div(Box::new(a), Box::new(b))),
            (inner.clone(), -3i32..=4).prop_map(|(a, n)| E::Powi(Box::new(a), n)),
            (f, inner.clone()).prop_map(|(f, a)| E::Func(f, Box::new(a))),
            (inner.clone(), inner).prop_map(|(a, b)| E::Atan2(Box::new(a), Box::new(b))),
        ]
    })
}

fn build(g: &mut Graph, e: &E) -> ExprId {
    match e {
        E::Var(i) => g.var(VARS[*i]),
        E::Const(c) => g.constant(*c),
        E::Neg(a) => {
            let a = build(g, a);
            g.neg(a)
        }
        E::Add(a, b) | E::Sub(a, b) | E::Mul(a, b) | E::Div(a, b) | E::Atan2(a, b) => {
            let (a, b) = (build(g, a), build(g, b));
            match e {
                E::Add(..) => g.add(a, b),
                E::Sub(..) => g.sub(a, b),
                E::Mul(..) => g.mul(a, b),
                E::Div(..) => g.div(a, b),
                _ => g.atan2(a, b),
            }
        }
        E::Powi(a, n) => {
            let a = build(g, a);
            g.powi(a, *n)
        }
        E::Func(f, a) => {
            let a = build(g, a);
            g.func(*f, a)
        }
    }
}

/// Dual-number evaluation of the tree with ∂/∂x seeded; `None` when a value leaves a tame range
/// (|v| > 1e4, non-finite, or an argument near a singularity), so rounding stays small.
fn dual(e: &E) -> Option<Dual64> {
    let v = match e {
        E::Var(i) => Dual64::new(POINT[*i], if *i == 0 { 1.0 } else { 0.0 }),
        E::Const(c) => Dual64::new(*c, 0.0),
        E::Neg(a) => -dual(a)?,
        E::Add(a, b) => dual(a)? + dual(b)?,
        E::Sub(a, b) => dual(a)? - dual(b)?,
        E::Mul(a, b) => dual(a)? * dual(b)?,
        E::Div(a, b) => {
            let d = dual(b)?;
            if d.re.abs() < 1e-3 {
                return None;
            }
            dual(a)? / d
        }
        E::Powi(a, n) => {
            let a = dual(a)?;
            if *n < 0 && a.re.abs() < 1e-3 {
                return None;
            }
            a.powi(*n)
        }
        E::Func(f, a) => {
            let a = dual(a)?;
            match f {
                Func::Sin => a.sin(),
                Func::Cos => a.cos(),
                Func::Tan if a.re.cos().abs() > 1e-2 => a.tan(),
                Func::Exp => a.exp(),
                Func::Ln if a.re > 1e-3 => a.ln(),
                Func::Sqrt if a.re > 1e-3 => a.sqrt(),
                Func::Abs if a.re.abs() > 1e-3 => {
                    if a.re < 0.0 {
                        -a
                    } else {
                        a
                    }
                }
                Func::Tanh => a.tanh(),
                _ => return None,
            }
        }
        E::Atan2(y, x) => {
            let (y, x) = (dual(y)?, dual(x)?);
            // Near the branch cut the sign of a zero decides ±π: not an algebraic property.
            if (y.re * y.re + x.re * x.re) < 1e-3 || (y.re.abs() < 1e-9 && x.re < 0.0) {
                return None;
            }
            y.atan2(x)
        }
    };
    (v.re.is_finite() && v.eps.is_finite() && v.re.abs() < 1e4 && v.eps.abs() < 1e4).then_some(v)
}

fn env(n: &str) -> Option<f64> {
    VARS.iter().position(|v| *v == n).map(|i| POINT[i])
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-7 * (1.0 + b.abs())
}

/// Evaluates the tokens `emit_rust` produced: literals `T::lit(..)`, `+ - * /`, unary `-`,
/// parentheses, variables and temporaries, and the method calls of the engine.
fn interp(e: &syn::Expr, vars: &dyn Fn(&str) -> Option<f64>) -> f64 {
    use syn::{BinOp, Expr, UnOp};
    match e {
        Expr::Paren(p) => interp(&p.expr, vars),
        Expr::Group(p) => interp(&p.expr, vars),
        Expr::Lit(l) => match &l.lit {
            syn::Lit::Float(f) => f.base10_parse().unwrap(),
            syn::Lit::Int(i) => i.base10_parse().unwrap(),
            _ => panic!("literal {l:?}"),
        },
        Expr::Path(p) => {
            let n = p.path.get_ident().unwrap().to_string();
            vars(&n).unwrap_or_else(|| panic!("unbound {n}"))
        }
        Expr::Unary(u) => match u.op {
            UnOp::Neg(_) => -interp(&u.expr, vars),
            _ => panic!("unary"),
        },
        Expr::Binary(b) => {
            let (l, r) = (interp(&b.left, vars), interp(&b.right, vars));
            match b.op {
                BinOp::Add(_) => l + r,
                BinOp::Sub(_) => l - r,
                BinOp::Mul(_) => l * r,
                BinOp::Div(_) => l / r,
                _ => panic!("op"),
            }
        }
        Expr::Call(c) => {
            assert_eq!(
                quote!(#c).to_string().split('(').next().unwrap().trim(),
                "T :: lit"
            );
            interp(&c.args[0], vars)
        }
        Expr::MethodCall(m) => {
            let r = interp(&m.receiver, vars);
            let arg = |i: usize| interp(&m.args[i], vars);
            match m.method.to_string().as_str() {
                "powi" => r.powi(arg(0) as i32),
                "powf" => r.powf(arg(0)),
                "atan2" => r.atan2(arg(0)),
                name => Func::from_name(name).unwrap().apply(r),
            }
        }
        other => panic!("unexpected emitted expression {}", quote!(#other)),
    }
}

fn run_emitted(g: &Graph, roots: &[ExprId]) -> (Vec<f64>, usize) {
    let var = |n: &str| {
        let i = format_ident!("{}", n);
        quote!(#i)
    };
    let out = g.emit_rust(
        roots,
        &EmitOptions {
            var: &var,
            temp_prefix: "__mpc_t",
        },
    );
    let mut temps: Vec<(String, f64)> = Vec::new();
    for l in &out.lets {
        let stmt: syn::Stmt = syn::parse2(l.clone()).unwrap();
        let syn::Stmt::Local(local) = stmt else {
            panic!("not a let: {l}")
        };
        let syn::Pat::Ident(name) = &local.pat else {
            panic!("pattern")
        };
        let init = &local.init.as_ref().unwrap().expr;
        let v = interp(init, &|n| {
            temps
                .iter()
                .find(|t| t.0 == n)
                .map(|t| t.1)
                .or_else(|| env(n))
        });
        temps.push((name.ident.to_string(), v));
    }
    let vals = out
        .roots
        .iter()
        .map(|r| {
            let e: syn::Expr = syn::parse2(r.clone()).unwrap();
            interp(&e, &|n| {
                temps
                    .iter()
                    .find(|t| t.0 == n)
                    .map(|t| t.1)
                    .or_else(|| env(n))
            })
        })
        .collect();
    (vals, out.ops)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn simplification_preserves_value(e in arb()) {
        let Some(want) = dual(&e) else { return Ok(()) };
        let mut g = Graph::new();
        let id = build(&mut g, &e);
        let s = g.simplify(id);
        let got = g.eval(s, &env).unwrap();
        prop_assert!(close(got, want.re), "{} = {got}, tree gives {}", g.to_math(s), want.re);
    }

    #[test]
    fn derivative_matches_dual_numbers(e in arb()) {
        let Some(want) = dual(&e) else { return Ok(()) };
        let mut g = Graph::new();
        let id = build(&mut g, &e);
        let d = g.diff(id, "x");
        let got = g.eval(d, &env).unwrap();
        prop_assert!(close(got, want.eps), "d/dx {} = {}: {got} vs dual {}", g.to_math(id), g.to_math(d), want.eps);
    }

    /// The Taylor-mode program (expr::jet, run through mpc_runtime::taylor) gives the symbolic
    /// Lie derivatives L_f^k h, k ≤ 3, of random f (three states) and h, where those are finite
    /// and moderate at the point.
    #[test]
    fn taylor_mode_matches_symbolic_lie_derivatives(f0 in arb(), f1 in arb(), f2 in arb(), h in arb()) {
        use mpc_codegen::expr::jet::JetProgram;
        // A subterm singular or non-finite at the point (e.g. 0^(−1) inside atan2(·, |0.4·0^(−1)|))
        // is refused by the compiler (`non_finite_constant`, `non_finite_at_operating_point`);
        // the symbolic derivative cancels it exactly where the Taylor recurrences cannot.
        if [&f0, &f1, &f2, &h].iter().any(|e| dual(e).is_none()) {
            return Ok(());
        }
        let mut g = Graph::new();
        let f: Vec<ExprId> = [&f0, &f1, &f2].iter().map(|e| { let id = build(&mut g, e); g.simplify(id) }).collect();
        let h = { let id = build(&mut g, &h); g.simplify(id) };
        let states: Vec<String> = VARS.iter().map(|v| v.to_string()).collect();
        // A model is refused unless f is finite at the operating point (and Taylor mode, unlike
        // the symbolic derivatives, does not cancel a non-finite subterm of f exactly).
        // The k-th derivative sums products of k factors of f: its rounding grows as |f|^k, so
        // the comparison is scaled by (1 + max |f|)^k, with |f| < 100 at the point.
        let mut fmag: f64 = 0.0;
        for &fi in &f {
            match g.eval(fi, &env) {
                Ok(v) if v.is_finite() && v.abs() < 100.0 => fmag = fmag.max(v.abs()),
                _ => return Ok(()),
            }
        }
        let prog = JetProgram::lower(&g, &states, &f, &[h]);
        let jets = prog.eval(&POINT, &|_| 0.0, 4);
        let mut phi = h;
        for (k, &jet) in jets[0].iter().enumerate() {
            let Ok(sym) = g.eval(phi, &env) else { break };
            if !sym.is_finite() || sym.abs() > 1e6 {
                break;
            }
            prop_assert!(
                (sym - jet).abs() <= 1e-9 * (1.0 + sym.abs()) * (1.0 + fmag).powi(k as i32 + 1),
                "L_f^{k} h: symbolic {sym}, Taylor {jet} (h = {}, f = [{}, {}, {}])",
                g.to_math(h), g.to_math(f[0]), g.to_math(f[1]), g.to_math(f[2])
            );
            phi = g.lie_derivative(phi, &f, &states);
        }
    }

    #[test]
    fn cse_preserves_values(a in arb(), b in arb()) {
        let (Some(_), Some(_)) = (dual(&a), dual(&b)) else { return Ok(()) };
        let mut g = Graph::new();
        let ia = build(&mut g, &a);
        let ib = build(&mut g, &b);
        let da = g.diff(ia, "x");
        let roots = [ia, ib, da];
        let Ok(want) = g.eval_many(&roots, &env) else { return Ok(()) };
        let (got, ops) = run_emitted(&g, &roots);
        for (x, y) in got.iter().zip(&want) {
            prop_assert!(close(*x, *y), "emitted {x} vs eval {y}");
        }
        prop_assert!(ops <= g.count_ops_many(&roots));
    }

    #[test]
    fn print_then_parse_round_trips(e in arb()) {
        let mut g = Graph::new();
        let id = build(&mut g, &e);
        let text = g.to_math(id);
        let back = g.parse_math(&text, None).unwrap();
        let finite = |g: &Graph, e| g.eval(e, &env).is_ok_and(|v: f64| v.is_finite());
        if text.contains("nan") || text.contains("inf") {
            // An expression that is non-finite everywhere (x/(y − y)) prints as its value: the
            // text re-parses as that value, never as a number.
            prop_assert!(!finite(&g, id) && !finite(&g, back), "{} reparsed as {}", text, g.to_math(back));
            return Ok(());
        }
        prop_assert_eq!(back, id, "{} reparsed as {}", text, g.to_math(back));
        // In a fresh graph (other ids, so other term orders) the printed form is the same value.
        let mut h = Graph::new();
        let again = h.parse_math(&text, None).unwrap();
        if let (Ok(x), Ok(y)) = (g.eval(id, &env), h.eval(again, &env)) {
            prop_assert!(close(x, y), "{text}: {x} vs {y}");
        }
    }

    #[test]
    fn rust_syntax_round_trips(e in arb()) {
        // Emitted Rust parsed back with `Graph::parse` gives the same value.
        let mut g = Graph::new();
        let id = build(&mut g, &e);
        let var = |n: &str| { let i = format_ident!("{}", n); quote!(#i) };
        prop_assume!(g.eval(id, &env).is_ok());
        // A non-finite constant part (`0^-1` under an `atan2`, whose value is finite) is refused
        // by `Graph::parse` since issue 11 (item 2), so it cannot round-trip.
        prop_assume!(!g.is_poisoned(id));
        let out = g.emit_rust(&[id], &EmitOptions { var: &var, temp_prefix: "t" });
        prop_assume!(out.lets.is_empty());
        let text = out.roots[0].to_string().replace("T :: lit", "");
        let known: Vec<String> = VARS.iter().map(|s| s.to_string()).collect();
        let back = g.parse_str(&text, &known).unwrap();
        if let (Ok(x), Ok(y)) = (g.eval(id, &env), g.eval(back, &env)) {
            prop_assert!(close(x, y), "{text}: {x} vs {y}");
        }
    }
}

#[test]
fn zero_test_never_calls_a_nonzero_expression_zero() {
    // e(x·(1 + 1e-6)) − e(x): whenever it is clearly non-zero at a point, it is not called zero;
    // e rebuilt minus e is always zero.
    let mut runner = proptest::test_runner::TestRunner::deterministic();
    let mut nonzero = 0;
    for _ in 0..400 {
        let e = arb().new_tree(&mut runner).unwrap().current();
        let mut g = Graph::new();
        let id = build(&mut g, &e);
        let x = g.var("x");
        let xb = g.scale(x, 1.0 + 1e-6);
        let bumped = g.substitute(id, "x", xb);
        let d = g.sub(bumped, id);
        if let (Ok(dv), Ok(ev)) = (g.eval(d, &env), g.eval(id, &env))
            && dv.abs() > 1e-8 * (1.0 + ev.abs())
        {
            assert!(!g.is_zero(d), "{} called zero", g.to_math(d));
            nonzero += 1;
        }
        let again = build(&mut g, &e);
        if g.eval(id, &env).is_err() || g.is_poisoned(id) {
            // A division by zero folded to ∞ (∞ − ∞ is not zero), also under a function whose
            // value stays finite (`atan2(y, 1/0)`): such a term never cancels (issue 11, item 2).
            continue;
        }
        let z = g.sub(again, id);
        assert!(
            g.is_zero(z),
            "{} - {} = {}",
            g.to_math(again),
            g.to_math(id),
            g.to_math(z)
        );
    }
    assert!(nonzero > 50, "only {nonzero} non-trivial cases");
}
