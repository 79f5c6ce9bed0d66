//! Front-end fuzz over feature combinations of `#[linear_mpc]`: every option alone and every pair
//! of options from different groups (bounds of each kind, soft bounds, rate bounds, terminal
//! ingredients, prestabilisation, offset-free tracking, references, the self-check, the output
//! matrix), on a discrete model, a continuous one and stacked under `#[control_affine]`; random
//! subsets on top. Every expansion must not panic and must be items: the generated code, or
//! errors each spanned on a user token (never the call site) and none an internal one, followed
//! by the stub of the API. `cargo test -p mpc-codegen --lib feature_fuzz` (the longer run:
//! `-- --ignored`).

use super::*;
use proptest::prelude::*;

/// Groups of options; at most one option of a group is used at a time.
const GROUPS: &[&[&str]] = &[
    &["u_min = [-1.0], u_max = [1.0]"],
    &["x_min = [-5.0, -2.0], x_max = [5.0, 2.0]"],
    &["y_min = [-3.0], y_max = [3.0]"],
    &["du_min = [-0.3], du_max = [0.3]"],
    &[
        "soft_penalty = 1e3",
        "soft_penalty = 1e3, soft_weight = 2.0",
    ],
    &[
        "terminal = riccati",
        "terminal = none",
        "terminal = equality",
        "p = diag(2.0, 2.0)",
    ],
    &["prestabilize = true"],
    &["offset_free = true"],
    &[
        "x_ref = [0.5, 0.0]",
        "u_ref = [0.0]",
        "y_ref = [0.5]",
        "tracking = true",
        "x_ref = [0.5, 0.0], u_ref = [0.0]",
        "x_ref = [0.5, 0.5]",
    ],
    &["self_check = true"],
    &["c = [[1.0, 0.0]]"],
];

/// How the model is given.
#[derive(Clone, Copy, Debug)]
enum Source {
    Discrete,
    Continuous,
    Stacked,
}

const COMMON: &str = "q = diag(1.0, 0.5), r = [[0.1]], horizon = 6";

/// Expands one combination: `Ok(true)` for generated code, `Ok(false)` for clean errors, `Err`
/// describing what went wrong.
fn check(source: Source, options: &[&str]) -> Result<bool, String> {
    let opts = options.join(", ");
    let sep = if opts.is_empty() { "" } else { ", " };
    let (attr, item) = match source {
        Source::Discrete => (
            format!("a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]], {COMMON}{sep}{opts}"),
            "pub struct P;".to_string(),
        ),
        Source::Continuous => (
            format!(
                "a_c = [[0.0, 1.0], [0.0, 0.0]], b_c = [[0.0], [1.0]], sample_time = 0.1, {COMMON}{sep}{opts}"
            ),
            "pub struct P;".to_string(),
        ),
        Source::Stacked => (
            "state = [x1, x2], input = [u], f = [x2, -x1.sin()], g = [0.0, 1.0], output = [x1], \
             operating_point = [0.0, 0.0], poles = [-2.0, -3.0]"
                .to_string(),
            format!("#[mpc::linear_mpc(sample_time = 0.1, {COMMON}{sep}{opts})] pub struct P;"),
        ),
    };
    let what = format!("{source:?} with [{opts}]");
    let attr: TokenStream = attr.parse().map_err(|e| format!("{what}: {e}"))?;
    let item_ts: TokenStream = item.parse().map_err(|e| format!("{what}: {e}"))?;
    let item: syn::ItemStruct = syn::parse2(item_ts.clone()).map_err(|e| format!("{what}: {e}"))?;
    let run = std::panic::catch_unwind(|| match source {
        Source::Stacked => (
            crate::expand::control_affine(attr.clone(), item_ts.clone()),
            stacked_core(attr.clone(), &item),
        ),
        _ => (
            linear_mpc(attr.clone(), item_ts.clone()),
            expand_struct(attr.clone(), &item).map(|_| ()),
        ),
    });
    let (out, core) = run.map_err(|_| format!("{what}: the expansion panicked"))?;
    let file: syn::File =
        syn::parse2(out.clone()).map_err(|e| format!("{what}: output is not items: {e}"))?;
    let has_ctrl = file
        .items
        .iter()
        .any(|i| matches!(i, syn::Item::Struct(s) if s.ident == "PMpc"));
    if !has_ctrl {
        return Err(format!("{what}: no controller type `PMpc` (code or stub)"));
    }
    let generated = core.is_ok();
    if let Err(errors) = core {
        for e in errors {
            let msg = e.to_string();
            if at_call_site(e.span()) {
                return Err(format!(
                    "{what}: error at the call site, not on a user token: {msg}"
                ));
            }
            if msg.contains("compiler bug") || msg.trim().is_empty() {
                return Err(format!("{what}: internal error: {msg}"));
            }
        }
    }
    Ok(generated)
}

/// Whether a span is the call site (no user token): the empty byte range at the start.
fn at_call_site(span: Span) -> bool {
    span.byte_range() == Span::call_site().byte_range()
}

/// The errors of a stacked declaration, with their spans: those of `control_affine`, then those
/// of the MPC on its linearisation (which the macro turns into `compile_error!` tokens).
fn stacked_core(attr: TokenStream, item: &syn::ItemStruct) -> syn::Result<()> {
    crate::expand::expand_model(attr.clone(), item)?;
    let cx = Ctxt::new();
    let decl = crate::parse::model::parse(&cx, attr, item);
    cx.check()?;
    let Some(decl) = decl else {
        return Ok(());
    };
    let mut an = crate::analyse::lie::analyse(&decl)?;
    let Some(mpc_attr) = decl.stacked_mpc.clone() else {
        return Ok(());
    };
    let (args, source) = crate::expand::control_affine::stacked_source(&decl, &mut an, &mpc_attr)?;
    let cx = Ctxt::new();
    let _ = crate::emit::mpc::synthesize_with_model(&cx, args, &decl.item, &source);
    cx.check()
}

/// Every option alone and every pair of options from different groups, on each model source.
fn singles_and_pairs() -> Vec<Vec<&'static str>> {
    let items: Vec<(usize, &str)> = GROUPS
        .iter()
        .enumerate()
        .flat_map(|(g, opts)| opts.iter().map(move |o| (g, *o)))
        .collect();
    let mut out = vec![vec![]];
    for (i, (gi, a)) in items.iter().enumerate() {
        out.push(vec![*a]);
        for (gj, b) in &items[i + 1..] {
            if gi != gj {
                out.push(vec![*a, *b]);
            }
        }
    }
    out
}

#[test]
fn every_option_and_pair_expands_to_items_or_spanned_errors() {
    let mut failures = Vec::new();
    let combos = singles_and_pairs();
    let mut generated = [0usize; 2];
    for source in [Source::Discrete, Source::Continuous, Source::Stacked] {
        for c in &combos {
            match check(source, c) {
                Ok(g) => generated[usize::from(g)] += 1,
                Err(e) => failures.push(e),
            }
        }
    }
    // Both outcomes occur (the fuzz is not vacuous): e.g. `y_ref` without `c` is an error,
    // `u_min, u_max` alone is code.
    assert!(generated[0] > 0 && generated[1] > 0, "{generated:?}");
    assert!(
        failures.is_empty(),
        "{} of {} combinations failed:\n{}",
        failures.len(),
        3 * combos.len(),
        failures.join("\n")
    );
}

#[test]
fn the_checks_tell_clean_errors_from_call_site_ones() {
    assert_eq!(
        check(Source::Discrete, &["u_min = [-1.0], u_max = [1.0]"]),
        Ok(true)
    );
    assert_eq!(check(Source::Discrete, &["y_ref = [0.5]"]), Ok(false));
    assert_eq!(check(Source::Stacked, &["u_min = [-1.0, -1.0]"]), Ok(false));
    // What the line test rejects.
    let e = syn::Error::new(Span::call_site(), "x");
    assert!(at_call_site(e.span()));
    let user: TokenStream = "pub struct P;".parse().unwrap();
    let e = syn::Error::new_spanned(user, "x");
    assert!(!at_call_site(e.span()));
}

fn subset() -> impl Strategy<Value = (Vec<&'static str>, u8)> {
    let picks: Vec<_> = GROUPS
        .iter()
        .map(|opts| proptest::option::of(proptest::sample::select(opts.to_vec())))
        .collect();
    (picks, 0u8..3).prop_map(|(p, s)| (p.into_iter().flatten().collect(), s))
}

fn source_of(s: u8) -> Source {
    match s {
        0 => Source::Discrete,
        1 => Source::Continuous,
        _ => Source::Stacked,
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 150, ..ProptestConfig::default() })]

    #[test]
    fn random_subsets_of_options_expand_to_items_or_spanned_errors((opts, s) in subset()) {
        let r = check(source_of(s), &opts);
        prop_assert!(r.is_ok(), "{}", r.err().unwrap_or_default());
    }
}

// The longer run: `cargo test -p mpc-codegen --lib feature_fuzz -- --ignored`.
proptest! {
    #![proptest_config(ProptestConfig { cases: 5_000, ..ProptestConfig::default() })]

    #[test]
    #[ignore = "long run"]
    fn long_run_random_subsets_of_options((opts, s) in subset()) {
        let r = check(source_of(s), &opts);
        prop_assert!(r.is_ok(), "{}", r.err().unwrap_or_default());
    }
}
