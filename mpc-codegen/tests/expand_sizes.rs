//! Sizes of the expansion (issue 11, items 13 and 15, and the front-end fuzz of sizes).

use proc_macro2::TokenStream;
use std::str::FromStr;
use std::time::Instant;

/// A strict-feedback chain of relative degree r with nested sin/exp/tanh:
/// ẋᵢ = xᵢ₊₁ + 0.1·tanh(sin(xᵢ)·exp(xᵢ₋₁)), ẋᵣ = … + u, y = x1.
pub fn chain(r: usize) -> String {
    let xs: Vec<String> = (1..=r).map(|i| format!("x{i}")).collect();
    let f: Vec<String> = (0..r)
        .map(|i| {
            let prev = if i == 0 {
                "0.0".to_string()
            } else {
                xs[i - 1].clone()
            };
            let next = if i + 1 < r {
                format!("{} + ", xs[i + 1])
            } else {
                String::new()
            };
            format!("{next}0.1 * ({}.sin() * {prev}.exp()).tanh()", xs[i])
        })
        .collect();
    let mut g = vec!["0.0".to_string(); r];
    g[r - 1] = "1.0".into();
    let poles: Vec<String> = (1..=r).map(|i| format!("-{i}.0")).collect();
    format!(
        "state = [{}], input = [u], f = [{}], g = [{}], output = [x1], poles = [{}]",
        xs.join(", "),
        f.join(", "),
        g.join(", "),
        poles.join(", ")
    )
}

fn expand(attr: &str) -> TokenStream {
    mpc_codegen::expand::control_affine(
        TokenStream::from_str(attr).unwrap(),
        TokenStream::from_str("pub struct S;").unwrap(),
    )
}

#[test]
#[ignore = "prints sizes"]
fn chain_sizes() {
    for r in 2..=12 {
        let t = Instant::now();
        let out = expand(&chain(r)).to_string();
        let docs: usize = out
            .split("doc = \"")
            .skip(1)
            .map(|d| d.find('"').unwrap_or(0))
            .sum();
        eprintln!(
            "r = {r}: {:.2} s, {} bytes ({docs} in docs), {} lets, error: {}",
            t.elapsed().as_secs_f64(),
            out.len(),
            out.matches("let __mpc_t").count(),
            out.contains("compile_error")
        );
    }
}

/// A ring of n states, ẋᵢ = sin(xᵢ₊₁) − xᵢ·xᵢ₋₁, u on the last, y = x1.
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
        "state = [{}], input = [u], f = [{}], g = [{}], output = [x1], allow_non_minimum_phase = true",
        xs.join(", "),
        f.join(", "),
        g.join(", ")
    )
}

/// One of the size dimensions, as an attribute.
#[derive(Clone, Debug)]
enum Size {
    /// An expression nested `depth` levels (parentheses, functions, unary minus).
    Nesting(usize, u8),
    /// A sum of `len` distinct terms.
    Sum(usize),
    /// A product of `len` factors.
    Product(usize),
    /// A chain of relative degree r.
    Degree(usize),
    /// A ring of n states.
    States(usize),
}

/// The big expression P sits in ẋ1 = x2 + P(x1) (y = x1, ÿ = −x1 + P′(x1)·ẋ1 + u): b(x) holds P
/// and its derivative, while A ≡ 1, so the one singularity rule (det A relative to the
/// magnitudes of its terms, on a unit scale of the states) is not what is tested here; a
/// polynomial of degree 300 in A itself is refused by it as singular relative to its own size.
fn attr(s: &Size) -> String {
    let model = |f1: &str| {
        format!(
            "state = [x1, x2], input = [u], f = [{f1}, -x1], g = [0.0, 1.0], output = [x1], allow_non_minimum_phase = true"
        )
    };
    match *s {
        Size::Nesting(d, kind) => {
            let mut e = "x2".to_string();
            for i in 0..d {
                e = match (usize::from(kind) + i) % 4 {
                    0 => format!("({e})"),
                    1 => format!("({e}).sin()"),
                    2 => format!("-({e})"),
                    _ => format!("f64::tanh({e})"),
                };
            }
            model(&e)
        }
        Size::Sum(len) => {
            let t: Vec<String> = (0..len)
                .map(|i| format!("{}.0 * x1.powi({})", i % 7 + 1, i % 50 + 1))
                .collect();
            model(&format!("x2 + {}", t.join(" + ")))
        }
        Size::Product(len) => {
            let t: Vec<String> = (0..len)
                .map(|i| {
                    if i % 3 == 0 {
                        "x1".into()
                    } else {
                        format!("(1.0 + x1.powi({}))", i % 9 + 1)
                    }
                })
                .collect();
            model(&format!("x2 + {}", t.join(" * ")))
        }
        Size::Degree(r) => chain(r),
        Size::States(n) => ring(n),
    }
}

fn size() -> impl proptest::strategy::Strategy<Value = Size> {
    use proptest::prelude::*;
    prop_oneof![
        (0usize..400, 0u8..4).prop_map(|(d, k)| Size::Nesting(d, k)),
        (1usize..4000).prop_map(Size::Sum),
        (1usize..1500).prop_map(Size::Product),
        (1usize..=10).prop_map(Size::Degree),
        (1usize..=20).prop_map(Size::States),
    ]
}

/// The expansion of `s` on a thread with a 2 MiB stack (a quarter of rustc's): no panic, within
/// the time budget, and valid items, either code or a compile error (with the stub API).
fn check(s: &Size, budget_s: f64) -> Result<(), String> {
    let a = attr(s);
    let t = Instant::now();
    let out = std::thread::Builder::new()
        .stack_size(2 << 20)
        .spawn(move || expand(&a).to_string())
        .unwrap()
        .join()
        .map_err(|_| format!("{s:?}: the expansion panicked"))?;
    let dt = t.elapsed().as_secs_f64();
    if dt > budget_s {
        return Err(format!("{s:?}: {dt:.1} s"));
    }
    if out.len() > 20 << 20 {
        return Err(format!("{s:?}: {} bytes", out.len()));
    }
    let ts = TokenStream::from_str(&out).map_err(|e| format!("{s:?}: {e}"))?;
    syn::parse2::<syn::File>(ts).map_err(|e| format!("{s:?}: not items: {e}"))?;
    let is_err = out.contains("compile_error");
    // What is refused, and why: only by the documented limits.
    if is_err
        && !(out.contains("nested more than")
            || out.contains("beyond the budget")
            || out.contains("nested more than")
            || matches!(s, Size::Degree(r) if *r >= 11))
    {
        return Err(format!("{s:?}: refused: {}", &out[..out.len().min(600)]));
    }
    Ok(())
}

fn fuzz(cases: u32, budget_s: f64) {
    use proptest::strategy::{Strategy, ValueTree};
    let mut runner = proptest::test_runner::TestRunner::deterministic();
    for _ in 0..cases {
        let s = size().new_tree(&mut runner).unwrap().current();
        if let Err(e) = check(&s, budget_s) {
            panic!("{e}");
        }
    }
}

#[test]
fn sizes_fuzz() {
    fuzz(24, 20.0);
}

#[test]
#[ignore = "long run"]
fn sizes_fuzz_long() {
    fuzz(300, 20.0);
}

#[test]
fn documented_limits() {
    // Sums and products compile up to the documented limit, and beyond it are a clear error
    // (a 20,000-term sum overflowed the macro's stack).
    let max = mpc_codegen::parse::attr::MAX_EXPR_DEPTH;
    check(&Size::Sum(max - 10), 60.0).unwrap();
    check(&Size::Product(max - 10), 60.0).unwrap();
    for s in [Size::Sum(20_000), Size::Product(20_000)] {
        let out = expand(&attr(&s)).to_string();
        assert!(
            out.contains("nested more than 1024 levels"),
            "{}",
            &out[..out.len().min(500)]
        );
    }
    // Nesting: accepted up to the limit, refused beyond it with the limit in the message.
    check(&Size::Nesting(mpc_codegen::expr::MAX_NESTING - 2, 1), 20.0).unwrap();
    let out = expand(&attr(&Size::Nesting(mpc_codegen::expr::MAX_NESTING + 5, 0))).to_string();
    assert!(
        out.contains("nested more than 200 levels"),
        "{}",
        &out[..out.len().min(500)]
    );
}

#[test]
fn relative_degree_budget() {
    // r = 7 … 10 are emitted (z and b in Taylor mode above TAYLOR_ABOVE operations), and the
    // expansion grows by about a kilobyte per order (the symbolic one grew about 3× per order:
    // 188 kB at r = 7, 601 kB at r = 8, and r = 10 was refused); r = 11 is refused with the
    // derivation's budget named, on the output, quickly.
    let sizes: Vec<usize> = (7..=10)
        .map(|r| {
            let out = expand(&chain(r)).to_string();
            assert!(!out.contains("compile_error"), "r = {r}");
            assert!(
                out.contains("__mpc_lie_series"),
                "r = {r}: not in Taylor mode"
            );
            out.len()
        })
        .collect();
    eprintln!("expansion bytes at r = 7 … 10: {sizes:?}");
    for w in sizes.windows(2) {
        assert!(w[1] < w[0] + 2_000, "{sizes:?}");
    }
    let t = Instant::now();
    let out = expand(&chain(11)).to_string();
    assert!(
        out.contains("beyond the budget of 400000 operations"),
        "{}",
        &out[..out.len().min(500)]
    );
    assert!(t.elapsed().as_secs_f64() < 30.0);
}

#[test]
fn symbolic_mode_keeps_its_budget() {
    // With `derivatives = symbolic` the degree-10 chain is refused with the emission budget and
    // the way out named.
    let out = expand(&format!("{}, derivatives = symbolic", chain(10))).to_string();
    assert!(
        out.contains("beyond the budget of 50000 operations")
            && out.contains("derivatives = taylor"),
        "{}",
        &out[..out.len().min(500)]
    );
    // Below TAYLOR_ABOVE the default emits the symbolic expressions.
    let out = expand(&chain(4)).to_string();
    assert!(!out.contains("__mpc_lie_series"));
}

#[test]
fn the_report_of_a_deep_chain_names_the_size_of_what_it_cannot_print() {
    // L_f^10 h of the degree-10 chain is 7·10⁸ operations as a tree: the report (and the CLI,
    // which ran out of memory on it) names the size instead of printing it.
    let t = Instant::now();
    let rep = mpc_codegen::expand::report::control_affine(
        TokenStream::from_str(&chain(10)).unwrap(),
        TokenStream::from_str("pub struct S;").unwrap(),
    )
    .unwrap();
    let model = rep.model.as_ref().unwrap();
    let b = &model.outputs[0].lie_f_r.math;
    assert!(
        b.starts_with('…') && b.contains("operations as a tree"),
        "{b}"
    );
    assert!(model.notes.iter().any(|n| n.contains("Taylor mode")));
    assert!(t.elapsed().as_secs_f64() < 30.0);
}
