//! Front-end fuzz over names, for both macros: keywords, raw identifiers, the emitted prefix,
//! unicode, case collisions (`Plant`/`PLANT`, `x`/`X`), `self`, names of emitted items and
//! locals, prelude variants. The expansion never panics and is valid items; it is a compile
//! error exactly when a name is refused (reserved prefix, keyword, prelude variant as a bound
//! name, the same name twice, `r#x` and `x` included), and the error names the culprit.
//! 600 cases in the normal run (a few seconds); `cargo test --test frontend_names_fuzz --
//! --ignored` runs 20,000.

use proc_macro2::TokenStream;
use proptest::prelude::*;
use std::str::FromStr;

/// Variable names: the first group is accepted everywhere, then the refused ones.
const NAMES: &[&str] = &[
    // plain, case collisions, unicode
    "x1",
    "x2",
    "a",
    "x",
    "X",
    "θ",
    "Θ",
    "ω",
    "λ",
    "Λ",
    "é",
    "变量",
    "_x",
    "x_",
    // raw identifiers, keywords made raw
    "r#x1",
    "r#fn",
    "r#type",
    "r#match",
    "r#loop",
    "r#async",
    "r#dyn",
    // names the generated code uses for its arguments, items, types and methods
    "v",
    "u",
    "z",
    "y",
    "y_ref",
    "T",
    "f",
    "g",
    "h",
    "dynamics",
    "normal_form",
    "control",
    "linearizing_control",
    "NX",
    "GAINS",
    "SINGULAR_TOLERANCE",
    "model",
    "lit",
    "abs",
    "sin",
    "Real",
    "core",
    "std",
    "mpc",
    "Option",
    "Result",
    "f64",
    "index",
    "tau",
    "checked",
    // refused: the emitted prefix, keywords, prelude variants (when bound)
    "__mpc_t0",
    "__mpc_x",
    "__mpc_lin0",
    "__mpc_model",
    "__MPC_A",
    "__Mpc_v",
    "r#__mpc_t1",
    "self",
    "Self",
    "super",
    "crate",
    "None",
    "Some",
    "Ok",
    "Err",
];

const STRUCTS: &[&str] = &[
    "Plant", "PLANT", "plant_", "r#Osc", "r#Plant", "Ω", "Θeta", "S变量", "NX", "Mpc", "T",
    "__mpc_S", "PlantMpc",
];

fn unraw(s: &str) -> &str {
    s.strip_prefix("r#").unwrap_or(s)
}

/// Why a name is refused (as the front end says it), if it is.
fn refused(name: &str, bound: bool) -> bool {
    let n = unraw(name);
    n.to_lowercase().starts_with("__mpc")
        || ["self", "Self", "super", "crate"].contains(&n)
        || (bound && ["None", "Some", "Ok", "Err"].contains(&n))
}

fn pick(list: &'static [&'static str]) -> impl Strategy<Value = &'static str> {
    proptest::sample::select(list)
}

/// A control-affine model with these names (states s1, s2; input u; parameter p): a valid
/// model (relative degree 2, A = 1/p) unless a name is refused.
#[allow(clippy::too_many_arguments)]
fn model(
    s1: &str,
    s2: &str,
    u: &str,
    p: &str,
    name: &str,
    self_check: bool,
    stacked: bool,
) -> (TokenStream, TokenStream) {
    let op = if stacked {
        ", operating_point = [0.0, 0.0]"
    } else {
        ""
    };
    let attr = format!(
        "state = [{s1}, {s2}], input = [{u}], f = [{s2}, -{p} * {s1}.sin()], g = [0.0, 1.0 / {p}], \
         output = [{s1}], poles = [-1.0, -2.0], parameters = [{p} = 1.5], self_check = {self_check}{op}"
    );
    // (A stacked MPC on a model with parameters has no `self_check`: its QP is built at run time.)
    let mpc = if stacked {
        "#[mpc::linear_mpc(sample_time = 0.1, q = diag(1.0, 1.0), r = [[0.1]], horizon = 3)]"
            .to_string()
    } else {
        String::new()
    };
    let item = format!("{mpc} pub struct {name} {{ pub {p}: f64 }}");
    (
        TokenStream::from_str(&attr).expect("names lex"),
        TokenStream::from_str(&item).expect("names lex"),
    )
}

fn is_error(out: &TokenStream) -> bool {
    out.to_string().contains("compile_error")
}

fn run_control_affine(cases: u32) {
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig {
        cases,
        ..ProptestConfig::default()
    });
    let strategy = (
        pick(NAMES),
        pick(NAMES),
        pick(NAMES),
        pick(NAMES),
        pick(STRUCTS),
        any::<bool>(),
        any::<bool>(),
    );
    runner
        .run(&strategy, |(s1, s2, u, p, name, check, stacked)| {
            let (attr, item) = model(s1, s2, u, p, name, check, stacked);
            let out = mpc_codegen::expand::control_affine(attr, item);
            let text = out.to_string();
            prop_assert!(
                syn::parse2::<syn::File>(out.clone()).is_ok(),
                "not valid items: {text}"
            );
            let keys: Vec<&str> = [s1, s2, u, p].iter().map(|n| unraw(n)).collect();
            let twice = (0..4).any(|i| (0..i).any(|j| keys[i] == keys[j]));
            let bad = refused(s1, true)
                || refused(s2, true)
                || refused(u, false)
                || refused(p, true)
                || twice
                || ["self", "Self", "super", "crate"].contains(&unraw(p))
                || (stacked && unraw(name) == "T");
            prop_assert_eq!(
                is_error(&out),
                bad,
                "{} {} {} {} {}: {}",
                s1,
                s2,
                u,
                p,
                name,
                text
            );
            // (A keyword field makes the struct itself unparseable: that error comes first.)
            let keyword_field = ["self", "Self", "super", "crate"].contains(&unraw(p));
            if bad && !twice && !keyword_field && refused(s1, true) {
                prop_assert!(text.contains(s1), "the error names `{}`: {}", s1, text);
            }
            Ok(())
        })
        .unwrap();
}

fn run_linear_mpc(cases: u32) {
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig {
        cases,
        ..ProptestConfig::default()
    });
    runner
        .run(&(pick(STRUCTS), any::<bool>()), |(name, check)| {
            let attr = TokenStream::from_str(&format!(
                "a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]], q = diag(1.0, 1.0), \
                 r = [[0.1]], horizon = 3, self_check = {check}"
            ))
            .unwrap();
            let Ok(item) = TokenStream::from_str(&format!("pub struct {name};")) else {
                return Ok(());
            };
            let out = mpc_codegen::expand::linear_mpc(attr, item);
            prop_assert!(syn::parse2::<syn::File>(out.clone()).is_ok());
            prop_assert_eq!(is_error(&out), unraw(name) == "T", "{}: {}", name, out);
            Ok(())
        })
        .unwrap();
}

#[test]
fn names_never_panic_and_are_refused_exactly_when_reserved() {
    run_control_affine(500);
    run_linear_mpc(100);
}

#[test]
#[ignore = "long run"]
fn long_run() {
    run_control_affine(18_000);
    run_linear_mpc(2_000);
}
