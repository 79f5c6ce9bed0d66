//! `#[linear_mpc(...)]`: parse (stage 1), discretise and synthesise at compile time (stages 2–3),
//! emit the tables and the controller (stage 4).

use crate::emit::mpc as emit;
use crate::parse::attr::Args;
use crate::parse::ctxt::Ctxt;
use crate::parse::mpc as parse;
use proc_macro2::{Span, TokenStream};
use quote::quote;

/// Expands `#[linear_mpc(attr)] item`. Never panics: every problem is a `compile_error!`
/// spanned on the user's tokens, followed by the item and a stub of the controller API.
pub fn linear_mpc(attr: TokenStream, item: TokenStream) -> TokenStream {
    let item: syn::ItemStruct = match syn::parse2(item.clone()) {
        Ok(s) => s,
        Err(_) => {
            let err = syn::Error::new(
                Span::call_site(),
                "`#[linear_mpc]` goes on a struct (e.g. `pub struct Plant;`)",
            )
            .to_compile_error();
            // Re-emit the item only if it is one (never tokens that do not parse).
            return match syn::parse2::<syn::Item>(item.clone()) {
                Ok(_) => quote!(#err #item),
                Err(e) => {
                    let e = e.to_compile_error();
                    quote!(#err #e)
                }
            };
        }
    };
    match expand_struct(attr, &item) {
        Ok(ts) => ts,
        Err(err) => {
            let err = err.to_compile_error();
            let stub = crate::emit::fallback::linear_mpc(&item);
            // A second `#[linear_mpc]` left on the item would expand again (a cascade of
            // duplicate definitions after the error that says so).
            let item = without_attr(&item, LINEAR_MPC);
            quote!(#item #err #stub)
        }
    }
}

/// The name `#[linear_mpc]` is recognised by (the last path segment: `linear_mpc`,
/// `mpc::linear_mpc`).
pub(crate) const LINEAR_MPC: &str = "linear_mpc";
/// The name `#[control_affine]` is recognised by.
pub(crate) const CONTROL_AFFINE: &str = "control_affine";

/// Whether `a` is the attribute `name` (by its last path segment).
pub(crate) fn is_attr(a: &syn::Attribute, name: &str) -> bool {
    a.path().segments.last().is_some_and(|s| s.ident == name)
}

/// The item without its attributes named `name`.
pub(crate) fn without_attr(item: &syn::ItemStruct, name: &str) -> syn::ItemStruct {
    let mut item = item.clone();
    item.attrs.retain(|a| !is_attr(a, name));
    item
}

/// Attributes stacked in an order that cannot work, found on the item `#[linear_mpc]` is
/// expanded on (the attributes below it): `#[control_affine]` below (it would expand second,
/// after this one found no model) or a second `#[linear_mpc]` (both would emit `PlantMpc`).
fn check_stacking(cx: &Ctxt, item: &syn::ItemStruct) -> bool {
    let name = &item.ident;
    let mut ok = true;
    for a in &item.attrs {
        if is_attr(a, CONTROL_AFFINE) {
            cx.error_spanned_by(
                a.path(),
                "`#[linear_mpc]` is written above `#[control_affine]`: attributes expand from the top, so \
                 `linear_mpc` runs first and finds no model; write `#[mpc::linear_mpc(…)]` directly below \
                 `#[mpc::control_affine(…)]`, which linearises its model and hands it on"
            );
            ok = false;
        } else if is_attr(a, LINEAR_MPC) {
            cx.error_spanned_by(
                a.path(),
                format!(
                    "a second `#[linear_mpc]` on `{name}`: both would emit `{name}Mpc`; one struct has one MPC \
                     controller, so declare the other one on a struct of its own"
                ),
            );
            ok = false;
        }
    }
    ok
}

/// The `Result`-returning core of [`linear_mpc`] (what `mpc-codegen expand` prints): the item
/// and its generated items, or every error of the declaration.
pub fn expand_struct(attr: TokenStream, item: &syn::ItemStruct) -> syn::Result<TokenStream> {
    let cx = Ctxt::new();
    let out = declaration(&cx, attr, item).and_then(|decl| emit::emit_declared(&cx, &decl, item));
    cx.check()?;
    out.ok_or_else(|| syn::Error::new(Span::call_site(), "linear_mpc: no output (compiler bug)"))
}

/// Stage 1: the struct checked and the arguments parsed into a declaration; errors go to `cx`.
pub fn declaration(cx: &Ctxt, attr: TokenStream, item: &syn::ItemStruct) -> Option<parse::MpcDecl> {
    if !item.generics.params.is_empty() {
        cx.error_spanned_by(
            &item.generics,
            "`#[linear_mpc]` does not support generic structs: the controller is generic over its float type instead",
        );
    }
    if let Some(why) = crate::parse::model::reserved_controller_name(&item.ident) {
        cx.error_spanned_by(&item.ident, why);
    }
    // The attribute's own span is not available to an attribute macro; the struct name is the
    // closest user token for errors about missing arguments.
    let span = item.ident.span();
    if !check_stacking(cx, item) {
        // The order is the error: the arguments are not read (one message, not a cascade).
        return None;
    }
    match Args::parse(attr) {
        // Numeric checks run even after argument errors, so all are reported in one build.
        Ok(args) => parse::parse(&args, cx, span, false),
        Err(e) => {
            cx.syn_error(e);
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expands_the_double_integrator() {
        let out = linear_mpc(
            quote!(
                a = [[1.0, 0.1], [0.0, 1.0]],
                b = [[0.005], [0.1]],
                q = diag(1.0, 0.5),
                r = [[0.1]],
                horizon = 3,
                u_min = [-1.0],
                u_max = [1.0]
            ),
            quote!(
                pub struct Di;
            ),
        );
        let s = out.to_string();
        assert!(!s.contains("compile_error"), "{s}");
        assert!(s.contains("pub const H"), "{s}");
        assert!(s.contains("struct DiMpc"));
        // Parses as Rust items.
        syn::parse2::<syn::File>(out).unwrap();
    }

    #[test]
    fn golden_tables_and_data_impl() {
        // x+ = x + u, N = 1, q = r = 1, no terminal weight: H = 2R = [2], F_x = 0 (the seed's
        // indexing: u(0) moves no state in X = x(0..0)).
        let out = linear_mpc(
            quote!(
                a = [[1.0]],
                b = [[1.0]],
                q = [[1.0]],
                r = [[1.0]],
                horizon = 1,
                terminal = none
            ),
            quote!(
                pub struct S;
            ),
        );
        let s = out.to_string();
        let want_h = quote!(
            pub const H: [f64; 1] = [2f64];
        )
        .to_string();
        // Identical tables are emitted once: F_X = [0] refers to the equal B_BAR.
        let want_fx = quote!(
            pub const F_X: [f64; 1] = S::B_BAR;
        )
        .to_string();
        assert!(
            s.contains(
                &quote!(
                    pub const B_BAR: [f64; 1] = [0f64];
                )
                .to_string()
            ),
            "{s}"
        );
        let want_nx = quote!(
            pub const NX: usize = 1;
        )
        .to_string();
        // (Inside the anonymous const that aliases the runtime.)
        let want_impl = quote!(impl __mpc::controller::Tables<f32> for S).to_string();
        let want_alias = format!(
            "const _ : () = {{ {}",
            quote!(
                use ::mpc::__private as __mpc;
            )
        );
        for w in [want_h, want_fx, want_nx, want_impl, want_alias] {
            assert!(s.contains(&w), "missing `{w}` in {s}");
        }
    }

    #[test]
    fn errors_are_spanned_and_collected() {
        let out = linear_mpc(
            quote!(
                a = [[1.0, 0.1]],
                b = [[0.005], [0.1]],
                q = diag(1.0, 0.5),
                r = [[-0.1]],
                horizon = 3
            ),
            quote!(
                pub struct Di;
            ),
        );
        let s = out.to_string();
        assert!(s.contains("must be square"), "{s}");
        assert!(s.contains("struct DiMpc"), "stub emitted: {s}");
    }
}

#[cfg(test)]
mod never_panics {
    //! The front-end never panics: random argument lists (valid keys with random values, random
    //! keys, random token soup) give compile errors or code, nothing else.
    use super::*;
    use proptest::prelude::*;

    fn value() -> impl Strategy<Value = String> {
        prop_oneof![
            Just("[[1.0, 0.1], [0.0, 1.0]]".to_string()),
            Just("[[0.005], [0.1]]".to_string()),
            Just("diag(1.0, 0.5)".to_string()),
            Just("[[0.1]]".to_string()),
            Just("[]".to_string()),
            Just("[[]]".to_string()),
            Just("[[1.0, 2.0], [3.0]]".to_string()),
            Just("diag()".to_string()),
            Just("1.0 / 0.0".to_string()),
            Just("true".to_string()),
            Just("riccati".to_string()),
            Just("equality".to_string()),
            Just("-1e30".to_string()),
            Just("[1e300, -1e300]".to_string()),
            (0usize..60).prop_map(|n| n.to_string()),
            (-1e3f64..1e3).prop_map(|v| format!("{v:?}")),
            proptest::collection::vec(-10.0f64..10.0, 0..5).prop_map(|v| format!("{v:?}")),
            proptest::collection::vec(proptest::collection::vec(-2.0f64..2.0, 1..4), 1..4)
                .prop_map(|v| format!("{v:?}")),
            "[a-z_]{1,8}".prop_map(|s| s),
        ]
    }

    fn key() -> impl Strategy<Value = String> {
        prop_oneof![
            proptest::sample::select(
                crate::parse::mpc::KEYS
                    .iter()
                    .map(|k| k.0.to_string())
                    .collect::<Vec<_>>()
            ),
            "[a-z_]{1,10}".prop_map(|s| s),
        ]
    }

    /// Expands random `key = value` arguments on a struct: the output is never empty and always
    /// parses as items (generated code, or the errors with a stub of the API).
    fn expands_to_items(args: &[(String, String)], prefix: &[String]) -> Result<(), TestCaseError> {
        let mut text = prefix.to_vec();
        text.extend(args.iter().map(|(k, v)| format!("{k} = {v}")));
        if let Ok(attr) = text.join(", ").parse::<TokenStream>() {
            let out = linear_mpc(
                attr,
                quote!(
                    pub struct P;
                ),
            );
            prop_assert!(!out.is_empty());
            prop_assert!(syn::parse2::<syn::File>(out).is_ok(), "output is not items");
        }
        Ok(())
    }

    fn valid_model(n: usize) -> Vec<String> {
        vec![
            "a = [[1.0, 0.1], [0.0, 1.0]]".to_string(),
            "b = [[0.005], [0.1]]".to_string(),
            "q = diag(1.0, 0.5)".to_string(),
            "r = [[0.1]]".to_string(),
            format!("horizon = {n}"),
        ]
    }

    fn token_soup(s: &str) {
        if let Ok(attr) = s.parse::<TokenStream>() {
            let _ = linear_mpc(
                attr,
                quote!(
                    pub struct P;
                ),
            );
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 1000, ..ProptestConfig::default() })]

        #[test]
        fn random_declarations_never_panic(args in proptest::collection::vec((key(), value()), 0..12)) {
            expands_to_items(&args, &[])?;
        }

        #[test]
        fn random_options_on_a_valid_model_never_panic(
            args in proptest::collection::vec((key(), value()), 0..6),
            n in 1usize..25,
        ) {
            expands_to_items(&args, &valid_model(n))?;
        }

        #[test]
        fn random_token_soup_never_panics(s in "[a-z0-9_=,.\\[\\]() +*/-]{0,80}") {
            token_soup(&s);
        }
    }

    // The longer run: `cargo test -p mpc-codegen --lib long_run -- --ignored`.
    proptest! {
        #![proptest_config(ProptestConfig { cases: 20_000, ..ProptestConfig::default() })]

        #[test]
        #[ignore = "long run"]
        fn long_run_random_declarations(
            args in proptest::collection::vec((key(), value()), 0..12),
            n in 1usize..25,
            on_valid_model in proptest::bool::ANY,
        ) {
            let prefix = if on_valid_model { valid_model(n) } else { Vec::new() };
            expands_to_items(&args, &prefix)?;
        }

        #[test]
        #[ignore = "long run"]
        fn long_run_token_soup(s in "[a-z0-9_=,.\\[\\]() +*/-]{0,120}") {
            token_soup(&s);
        }
    }
}

#[cfg(test)]
#[path = "linear_mpc_fuzz.rs"]
mod feature_fuzz;
