//! The `control_affine` front-end never panics: random token streams and random expressions in
//! every position give generated code or a compile error, nothing else. 1,000 cases in the
//! normal run; `cargo test --test feedback_frontend_fuzz -- --ignored` runs 20,000.

use proc_macro2::TokenStream;
use proptest::prelude::*;
use std::str::FromStr;
use std::sync::atomic::{AtomicUsize, Ordering};

static COMPILED: AtomicUsize = AtomicUsize::new(0);

const WORDS: &[&str] = &[
    "state",
    "input",
    "f",
    "g",
    "output",
    "operating_point",
    "poles",
    "gains",
    "position",
    "velocity",
    "mass",
    "coriolis",
    "gravity",
    "expect_relative_degree",
    "parameters",
    "allow_non_minimum_phase",
    "self_check",
    "singular_tolerance",
    "derivatives",
    "taylor",
    "symbolic",
    "x1",
    "x2",
    "u",
    "m",
    "=",
    ",",
    "[",
    "]",
    "(",
    ")",
    "+",
    "-",
    "*",
    "/",
    "0.0",
    "1.0",
    "-2.0",
    "1e308",
    "0",
    "3",
    ".sin()",
    ".powi(2)",
    ".powi(-1)",
    ".ln()",
    ".sqrt()",
    ".atan2(x1)",
    "true",
    "PI",
    "::",
    "x1.powf(x2)",
];

fn tokens(words: &[usize]) -> Option<TokenStream> {
    let text: Vec<&str> = words.iter().map(|i| WORDS[*i % WORDS.len()]).collect();
    TokenStream::from_str(&text.join(" ")).ok()
}

/// A random expression over the states and the parameter `m`.
fn expr() -> impl Strategy<Value = String> {
    let leaf = prop_oneof![
        Just("x1".to_string()),
        Just("x2".to_string()),
        Just("m".to_string()),
        (-3i32..4).prop_map(|v| format!("{v}.0")),
        Just("0.0".to_string()),
    ];
    leaf.prop_recursive(4, 24, 2, |inner| {
        prop_oneof![
            (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("({a} + {b})")),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("({a} * {b})")),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("({a} / {b})")),
            inner.clone().prop_map(|a| format!("({a}).sin()")),
            inner.clone().prop_map(|a| format!("({a}).ln()")),
            inner.clone().prop_map(|a| format!("({a}).sqrt()")),
            (inner.clone(), -3i32..4).prop_map(|(a, n)| format!("({a}).powi({n})")),
            inner.prop_map(|a| format!("-({a})")),
        ]
    })
}

fn item() -> TokenStream {
    TokenStream::from_str("pub struct S { pub m: f64 }").unwrap()
}

fn run_random_tokens(cases: u32) {
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig {
        cases,
        ..ProptestConfig::default()
    });
    runner
        .run(
            &prop::collection::vec(0usize..WORDS.len(), 0..40),
            |words| {
                if let Some(attr) = tokens(&words) {
                    let _ = mpc_codegen::expand::control_affine(attr, item());
                }
                Ok(())
            },
        )
        .unwrap();
}

fn run_random_models(cases: u32) {
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig {
        cases,
        ..ProptestConfig::default()
    });
    runner
        .run(
            &(expr(), expr(), expr(), expr(), prop::bool::ANY, prop::bool::ANY, 0..3usize),
            |(f1, f2, g2, h, op, nmp, mode)| {
                let op = if op { ", operating_point = [0.0, 0.0]" } else { "" };
                let mode = ["auto", "symbolic", "taylor"][mode];
                let attr = format!(
                    "state = [x1, x2], input = [u], f = [{f1}, {f2}], g = [0.0, {g2}], output = [{h}], parameters = [m = 1.5], \
                     allow_non_minimum_phase = {nmp}, derivatives = {mode}{op}"
                );
                let attr = TokenStream::from_str(&attr).unwrap();
                let out = mpc_codegen::expand::control_affine(attr, item());
                // Compiled, or refused by the engine's check that every constant part and every
                // subexpression at the operating point is finite (issue 11, item 2: these models
                // used to compile into code producing NaN).
                let text = out.to_string();
                if !text.contains("compile_error") || text.contains("is not finite") {
                    COMPILED.fetch_add(1, Ordering::Relaxed);
                }
                // Either way the output is valid items (code or error + stub).
                prop_assert!(syn::parse2::<syn::File>(out).is_ok());
                Ok(())
            },
        )
        .unwrap();
}

#[test]
fn random_token_streams_never_panic() {
    run_random_tokens(600);
}

#[test]
fn random_models_never_panic() {
    run_random_models(400);
    // The random models are not all rejected early: many reach the emitter.
    let compiled = COMPILED.load(Ordering::Relaxed);
    assert!(
        compiled >= 40,
        "only {compiled} of 400 random models compiled"
    );
}

#[test]
#[ignore = "long run"]
fn long_run() {
    run_random_tokens(12_000);
    run_random_models(8_000);
}
