//! Issue 11, "Trust what the compiler emits", symbolic-engine half: non-finite constants never
//! fold to numbers (item 2), the zero test samples around the operating point with tolerances
//! from the magnitudes of the terms (item 5), linearisability on a neighbourhood (item 6) and in
//! polynomial time (item 14), sums and products of any length (item 15), constant expressions
//! in numeric attributes (item 23).

use mpc_codegen::analyse::lie::{self, Analysis};
use mpc_codegen::expr::{ExprId, Graph};
use mpc_codegen::parse::ctxt::Ctxt;
use mpc_codegen::parse::model;
use proc_macro2::TokenStream;
use std::str::FromStr;
use std::time::Instant;

fn analyse(attr: &str) -> syn::Result<Analysis> {
    let cx = Ctxt::new();
    let item: syn::ItemStruct = syn::parse_str("pub struct S;").unwrap();
    let decl = model::parse(&cx, TokenStream::from_str(attr).unwrap(), &item);
    cx.check()?;
    lie::analyse(&decl.unwrap())
}

fn err_text(attr: &str) -> String {
    match analyse(attr) {
        Ok(_) => panic!("accepted: {attr}"),
        Err(e) => e
            .into_iter()
            .map(|e| e.to_string())
            .collect::<Vec<_>>()
            .join("\n"),
    }
}

// ---- item 2 -------------------------------------------------------------------------------

#[test]
fn zero_over_zero_is_not_folded_to_zero() {
    let mut g = Graph::new();
    let z = g.constant(0.0);
    let q = g.div(z, z);
    assert!(g.eval(q, &|_| None).is_err(), "0/0 = {}", g.to_math(q));
    let one = g.constant(1.0);
    let inf = g.div(one, z);
    let x = g.var("x");
    for e in [
        g.mul(z, inf),     // 0 · (1/0)
        g.sub(inf, inf),   // (1/0) − (1/0)
        g.powi(inf, 0),    // (1/0)⁰
        g.scale(inf, 0.0), // 0 · (1/0)
        g.div(inf, inf),   // (1/0)/(1/0)
    ] {
        assert!(g.is_poisoned(e), "{}", g.to_math(e));
        assert!(
            g.eval(e, &|_| Some(1.0)).is_err(),
            "{} folded to a number",
            g.to_math(e)
        );
    }
    // 1^(1/0) is kept unevaluated (IEEE's powf would say 1).
    let e = g.powf(one, inf);
    assert!(
        g.is_poisoned(e) && g.is_constant(e).is_none(),
        "{}",
        g.to_math(e)
    );
    // x · 0 is still 0, and a derivative of a poisoned term is not a number.
    assert_eq!(g.mul(x, z), z);
    let t = g.mul(x, inf);
    let d = g.diff(t, "x");
    assert!(g.eval(d, &|_| Some(1.0)).is_err());
}

#[test]
fn non_finite_constants_are_errors_on_the_subexpression() {
    let known = vec!["x1".to_string()];
    for (src, bad, what) in [
        ("x1 + 0.0 / 0.0", "0.0 / 0.0", "NaN"),
        ("x1 * (1.0 / 0.0)", "1.0 / 0.0", "inf"),
        ("x1 - 1e308 * 10.0", "1e308 * 10.0", "inf"),
        ("x1 + (-1.0).sqrt()", "(- 1.0) . sqrt ()", "NaN"),
        ("(0.0).ln() * x1", "(0.0) . ln ()", "-inf"),
        ("x1 * 0.0 / 0.0", "x1 * 0.0 / 0.0", "not finite"),
    ] {
        let mut g = Graph::new();
        let e = g.parse_str(src, &known).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains(&format!("`{bad}` is not finite")),
            "{src}: {msg}"
        );
        assert!(msg.contains(what), "{src}: {msg}");
    }
}

#[test]
fn non_finite_at_the_operating_point_is_an_error_spanned_on_it() {
    let base = "state = [x1, x2], input = [u], g = [0.0, 1.0], output = [x1], allow_non_minimum_phase = true";
    for (f, op, bad, value) in [
        ("[x2 + x1.ln(), 0.0]", "[0.0, 0.0]", "x1 . ln ()", "-inf"),
        (
            "[x2, (x1 - 1.0).sqrt()]",
            "[0.0, 0.0]",
            "(x1 - 1.0) . sqrt ()",
            "NaN",
        ),
        ("[x2 / x1, 0.0]", "[0.0, 1.0]", "x2 / x1", "inf"),
    ] {
        let msg = err_text(&format!("{base}, f = {f}, operating_point = {op}"));
        assert!(
            msg.contains(&format!("`{bad}` is not finite at the operating point"))
                && msg.contains(value),
            "{f}: {msg}"
        );
    }
    // The same model without an operating point is accepted (nothing is evaluated at x = 0).
    assert!(analyse(&format!("{base}, f = [x2 + x1.ln(), 0.0]")).is_ok());
}

// ---- item 23 ------------------------------------------------------------------------------

#[test]
fn operating_point_accepts_constant_expressions() {
    let an = analyse(
        "state = [x1, x2], input = [u], f = [x2, -x1.sin()], g = [0.0, 1.0], output = [x1], \
         operating_point = [FRAC_PI_2 - PI / 2.0, 2.0_f64.sqrt() * 0.0 + 0.5.powf(2.0) - 0.25]",
    )
    .unwrap();
    assert_eq!(an.x_op, vec![0.0, 0.0]);
    let an = analyse(
        "state = [x1, x2], input = [u], f = [x2, -x1.sin()], g = [0.0, 1.0], output = [x1], \
         operating_point = [PI.cos() + 1.0, E.ln() - 1.0], allow_non_minimum_phase = true",
    )
    .unwrap();
    assert_eq!(an.x_op, vec![0.0, 0.0]);
    let msg = err_text(
        "state = [x1, x2], input = [u], f = [x2, -x1.sin()], g = [0.0, 1.0], output = [x1], \
         operating_point = [(-1.0).sqrt(), 0.0]",
    );
    assert!(msg.contains("`(- 1.0) . sqrt ()` is not finite"), "{msg}");
}

// ---- item 5 -------------------------------------------------------------------------------

#[test]
fn zero_test_samples_around_the_operating_point() {
    // L_g h = |x1 − 2.2| + (x1 − 2.2): zero for x1 ≤ 2.2 only; at x1* = 3 the relative degree
    // is 1.
    let an = analyse(
        "state = [x1, x2], input = [u], f = [x2, -x1], g = [(x1 - 2.2).abs() + (x1 - 2.2), 1.0], \
         output = [x1], operating_point = [3.0, 0.0], allow_non_minimum_phase = true",
    )
    .unwrap();
    assert_eq!(an.relative_degree(), vec![1]);
    // A half-line far from the sampled boxes is still found by the centre.
    let mut g = Graph::new();
    let e = g
        .parse_str("(x - 250.0).abs() + (x - 250.0)", &["x".into()])
        .unwrap();
    assert!(g.is_zero(e), "without a centre only the boxes are seen");
    g.set_zero_test_centre(&[("x".into(), 300.0)]);
    assert!(!g.is_zero(e));
}

#[test]
fn zero_test_tolerance_follows_the_magnitudes_of_the_terms() {
    let mut g = Graph::new();
    let known: Vec<String> = vec!["x1".into(), "x2".into()];
    // (x1 + 1e6)² − (x1 + 1e6 + 1)(x1 + 1e6 − 1) ≡ 1, terms of size 1e12.
    let one = g
        .parse_str(
            "(x1 + 1e6).powi(2) - (x1 + 1e6 + 1.0) * (x1 + 1e6 - 1.0)",
            &known,
        )
        .unwrap();
    assert!(!g.is_zero(one));
    // … and the same form minus 1 is zero.
    let zero = g
        .parse_str(
            "(x1 + 1e6).powi(2) - (x1 + 1e6 + 1.0) * (x1 + 1e6 - 1.0) - 1.0",
            &known,
        )
        .unwrap();
    assert!(g.is_zero(zero));
    // A determinant ≡ 1 written with 1e6 offsets: symbolically not zero, so the decoupling
    // matrix is not singular everywhere; but its entries are 1e6, so A has cond ≈ 4e12 and the
    // one singularity rule (det relative to the row magnitudes, Hadamard's ratio ≈ 5e-13) refuses
    // it at the default `singular_tolerance`, saying so. Below that ratio it is accepted, det ≡ 1.
    let model = "state = [x1, x2], input = [u1, u2], f = [0.0, 0.0], \
         g = [[x1 + 1e6, x1 + 1e6 + 1.0], [x1 + 1e6 - 1.0, x1 + 1e6]], output = [x1, x2]";
    let refused = err_text(model);
    assert!(
        refused.contains("relative to the magnitudes of its entries")
            && refused.contains("singular_tolerance"),
        "{refused}"
    );
    assert!(!refused.contains("singular everywhere"), "{refused}");
    let an = analyse(&format!("{model}, singular_tolerance = 1e-14")).unwrap();
    let d = an.det.unwrap();
    let v = an.model.graph.eval(d, &|_| Some(0.3)).unwrap();
    assert!((v - 1.0).abs() < 1e-2, "det = {v}");
}

// ---- items 6 and 14 -----------------------------------------------------------------------

/// Symbolic ad_f^k g, for comparison.
fn ad_symbolic(
    g: &mut Graph,
    f: &[ExprId],
    g0: &[ExprId],
    vars: &[String],
    k: usize,
) -> Vec<Vec<ExprId>> {
    let mut ads = vec![g0.to_vec()];
    for i in 1..=k {
        let next = g.lie_bracket(f, &ads[i - 1], vars);
        ads.push(next);
    }
    ads
}

#[test]
fn taylor_brackets_match_the_symbolic_ones() {
    let mut gr = Graph::new();
    let vars: Vec<String> = ["x1", "x2", "x3"].iter().map(|s| s.to_string()).collect();
    let p = |gr: &mut Graph, s: &str| gr.parse_str(s, &vars).unwrap();
    let f = vec![
        p(&mut gr, "x2.sin() * x3 + x1.powi(2) / (1.0 + x3 * x3)"),
        p(&mut gr, "x3.exp() - x1.tanh() + atan2(x2, 2.0 + x1)"),
        p(
            &mut gr,
            "(1.5 + x1 * x1).sqrt() - x2.cos() * (2.0 + x3).powf(0.7) + x1.abs()",
        ),
    ];
    let g0 = vec![
        p(&mut gr, "1.0 + x2 * x2"),
        p(&mut gr, "x1.tan()"),
        p(&mut gr, "(x3 + 2.0).ln()"),
    ];
    let ads = ad_symbolic(&mut gr, &f, &g0, &vars, 3);
    let jac = gr.jacobian(&f, &vars);
    let x = [0.3, -0.7, 0.4];
    let env = |n: &str| vars.iter().position(|v| v == n).map(|i| x[i]);
    let dir = [0.2, 0.5, -0.9];
    let t = gr
        .ad_powers(&f, &jac, &g0, &vars, &|_| None, &x, &dir, 3)
        .unwrap();
    for (k, ad) in ads.iter().enumerate() {
        let want = gr.eval_many(ad, &env).unwrap();
        // D(ad^k g)·dir symbolically.
        let along: Vec<f64> = ad
            .iter()
            .map(|&c| {
                let gd = gr.gradient(c, &vars);
                gr.eval_many(&gd, &env)
                    .unwrap()
                    .iter()
                    .zip(dir)
                    .map(|(a, b)| a * b)
                    .sum()
            })
            .collect();
        for i in 0..3 {
            let tol = 1e-9 * (1.0 + want[i].abs());
            assert!(
                (t.value[k][i] - want[i]).abs() < tol,
                "ad^{k} g [{i}]: {} vs {}",
                t.value[k][i],
                want[i]
            );
            let tol = 1e-8 * (1.0 + along[i].abs());
            assert!(
                (t.along[k][i] - along[i]).abs() < tol,
                "D ad^{k} g [{i}]: {} vs {}",
                t.along[k][i],
                along[i]
            );
        }
    }
}

const CART_POLE: &str = "state = [p, v, th, w], input = [u], \
    f = [v, (0.05 * w * w * th.sin() - 0.981 * th.sin() * th.cos()) / (1.0 + 0.1 * th.sin().powi(2)), w, \
         (-0.05 * w * w * th.sin() * th.cos() + 10.791 * th.sin()) / (0.5 * (1.0 + 0.1 * th.sin().powi(2)))], \
    g = [0.0, 1.0 / (1.0 + 0.1 * th.sin().powi(2)), 0.0, -th.cos() / (0.5 * (1.0 + 0.1 * th.sin().powi(2)))], \
    output = [p], allow_non_minimum_phase = true";

#[test]
fn cart_pole_is_not_involutive_near_its_operating_point() {
    let an = analyse(&format!(
        "{CART_POLE}, operating_point = [0.0, 0.0, PI, 0.0]"
    ))
    .unwrap();
    let l = an.linearizability.unwrap();
    assert_eq!(l.rank, 4);
    assert!(!l.involutive, "{l:?}");
}

#[test]
fn linearisable_models_stay_linearisable() {
    // The pendulum ẋ1 = x2, ẋ2 = −sin x1 + u is linearisable everywhere.
    let an = analyse(
        "state = [x1, x2], input = [u], f = [x2, -x1.sin()], g = [0.0, 1.0], output = [x1], \
         operating_point = [0.3, 0.0]",
    )
    .unwrap();
    let l = an.linearizability.unwrap();
    assert_eq!((l.rank, l.involutive), (2, true));
}

/// A ring of n states: ẋᵢ = sin(x_{i+1}) − xᵢ·x_{i−1} (indices mod n), u enters the last.
fn ring(n: usize) -> String {
    let xs: Vec<String> = (1..=n).map(|i| format!("x{i}")).collect();
    let f: Vec<String> = (0..n)
        .map(|i| {
            format!(
                "{}.sin() - {} * {}",
                xs[(i + 1) % n],
                xs[i],
                xs[(i + n - 1) % n]
            )
        })
        .collect();
    let mut g = vec!["0.0".to_string(); n];
    g[n - 1] = "1.0".into();
    format!(
        "state = [{}], input = [u], f = [{}], g = [{}], output = [x1], allow_non_minimum_phase = true, \
         operating_point = [{}]",
        xs.join(", "),
        f.join(", "),
        g.join(", "),
        vec!["0.1"; n].join(", ")
    )
}

#[test]
fn linearisability_is_polynomial_in_the_number_of_states() {
    for n in [12, 13, 20] {
        let t = Instant::now();
        let an = analyse(&ring(n)).unwrap();
        let dt = t.elapsed().as_secs_f64();
        let l = an.linearizability.unwrap();
        eprintln!(
            "ring n = {n}: {dt:.3} s, rank {}, involutive {}",
            l.rank, l.involutive
        );
        assert!(dt < 5.0, "n = {n}: {dt} s");
    }
}

/// The former algorithm (symbolic brackets, evaluated at x*), timed on the same ring: its cost
/// grows exponentially with n. `cargo test -p mpc-codegen --test expr_trust -- --ignored --nocapture`
#[test]
#[ignore = "timing of the former algorithm"]
fn symbolic_brackets_on_the_ring() {
    for n in [6, 7, 8, 9, 10] {
        let t = Instant::now();
        let mut gr = Graph::new();
        let vars: Vec<String> = (1..=n).map(|i| format!("x{i}")).collect();
        let f: Vec<ExprId> = (0..n)
            .map(|i| {
                let s = format!(
                    "{}.sin() - {} * {}",
                    vars[(i + 1) % n],
                    vars[i],
                    vars[(i + n - 1) % n]
                );
                gr.parse_str(&s, &vars).unwrap()
            })
            .collect();
        let mut g0 = vec![gr.constant(0.0); n];
        g0[n - 1] = gr.constant(1.0);
        let ads = ad_symbolic(&mut gr, &f, &g0, &vars, n - 1);
        for a in 0..n - 1 {
            for b in a + 1..n - 1 {
                gr.lie_bracket(&ads[a], &ads[b], &vars);
            }
        }
        eprintln!(
            "symbolic, ring n = {n}: {:.3} s, {} nodes",
            t.elapsed().as_secs_f64(),
            gr.len()
        );
    }
}
