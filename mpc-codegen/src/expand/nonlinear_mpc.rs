//! `#[nonlinear_mpc(...)]`: nonlinear MPC (SQP, real-time iterations) on the model of a
//! `#[control_affine]` written above it, which finds it among the item's attributes and calls
//! [`stacked`]; the attribute on its own (or above `control_affine`) is an error saying so.

use crate::analyse::lie::Analysis;
use crate::parse::attr::Args;
use crate::parse::ctxt::Ctxt;
use crate::parse::model::ModelDecl;
use crate::{emit, parse, synth};
use proc_macro2::{Span, TokenStream};
use syn::spanned::Spanned;

/// The macro on its own: always an error, with the item passed through unchanged.
pub fn nonlinear_mpc(attr: TokenStream, item: TokenStream) -> TokenStream {
    let mut out = unstacked(&attr).into_compile_error();
    out.extend(item);
    out
}

/// The error of `#[nonlinear_mpc]` without a `#[control_affine]` above it (also the CLI's).
pub fn unstacked(attr: &TokenStream) -> syn::Error {
    let span = if attr.is_empty() {
        Span::call_site()
    } else {
        attr.span()
    };
    syn::Error::new(
        span,
        "`#[nonlinear_mpc]` needs the model of a `#[control_affine(...)]` written above it on the same \
         struct: `#[mpc::control_affine(state = …, input = …, f = …, g = …, output = …)]` then \
         `#[mpc::nonlinear_mpc(sample_time = …, horizon = …, q = […], r = […], …)]`",
    )
}

/// After an error of the `control_affine` declaration: the item without its stacked
/// `#[nonlinear_mpc]` (which would otherwise expand alone into a second error) and, if there
/// was one, a stub `<Struct>Nmpc` so that user code sees only the one error.
pub fn strip_for_fallback(item: &syn::ItemStruct) -> (syn::ItemStruct, TokenStream) {
    let mut item = item.clone();
    let stub = match parse::model::take_attr(&mut item, "nonlinear_mpc") {
        Some(_) => {
            let name = quote::format_ident!("{}Nmpc", item.ident);
            quote::quote!(
                #[allow(dead_code)]
                pub struct #name<T = f64>(::core::marker::PhantomData<T>);
            )
        }
        None => TokenStream::new(),
    };
    (item, stub)
}

/// The stacked attribute: parse its keys, synthesise, emit.
pub fn stacked(
    decl: &ModelDecl,
    analysis: &mut Analysis,
    attr: &syn::Attribute,
) -> syn::Result<TokenStream> {
    let data = synthesize(decl, analysis, attr)?;
    Ok(emit::nonlinear_mpc::emit(decl, analysis, &data))
}

/// The stacked attribute's keys, checked and synthesised.
pub fn synthesize(
    decl: &ModelDecl,
    analysis: &mut Analysis,
    attr: &syn::Attribute,
) -> syn::Result<synth::nonlinear_mpc::NmpcData> {
    let (args, span) = match &attr.meta {
        syn::Meta::List(l) => (l.tokens.clone(), l.delimiter.span().join()),
        other => (TokenStream::new(), other.span()),
    };
    let args = Args::parse(args)?;
    let cx = Ctxt::new();
    let nm = parse::nonlinear_mpc::parse(&cx, &args, span);
    cx.check()?;
    let nm = nm.ok_or_else(|| {
        syn::Error::new(span, "this `nonlinear_mpc` declaration could not be read")
    })?;
    synth::nonlinear_mpc::synthesize(&nm, decl, analysis)
}

/// The report of a stacked `#[nonlinear_mpc]` (`mpc-codegen report`), if there is one.
#[cfg(feature = "cli")]
pub fn report(
    decl: &ModelDecl,
    analysis: &mut Analysis,
) -> syn::Result<Option<crate::emit::report::NmpcReport>> {
    let Some(attr) = &decl.stacked_nmpc else {
        return Ok(None);
    };
    let d = synthesize(decl, analysis, attr)?;
    Ok(Some(crate::emit::report::NmpcReport {
        horizon: d.horizon,
        sample_time: d.ts,
        substeps: d.substeps,
        q: d.q.clone(),
        r: d.r.clone(),
        p: d.p.chunks(d.nx).map(<[f64]>::to_vec).collect(),
        p_source: d.p_source.to_string(),
        u_min: d.u_min.clone(),
        u_max: d.u_max.clone(),
        state_bounds: d.xb.clone(),
        du_min: d.du_min.clone(),
        du_max: d.du_max.clone(),
        soft: d.soft,
        description: crate::emit::nonlinear_mpc::description(&d),
    }))
}

#[cfg(test)]
mod tests {
    use quote::quote;

    fn expand(nm: proc_macro2::TokenStream) -> String {
        crate::expand::control_affine(
            quote!(
                state = [x1, x2],
                input = [u],
                f = [x2, -9.81 * x1.sin()],
                g = [0.0, 1.0],
                output = [x1]
            ),
            quote!(
                #[mpc::nonlinear_mpc(#nm)]
                pub struct Pendulum;
            ),
        )
        .to_string()
    }

    #[test]
    fn nonlinear_emits_the_model_jacobians_and_the_controller() {
        let text = expand(quote!(
            sample_time = 0.05,
            horizon = 10,
            q = [10.0, 1.0],
            r = [0.1],
            u_max = [2.0],
            u_min = [-2.0],
            substeps = 2
        ));
        assert!(!text.contains("compile_error"), "{text}");
        assert!(text.contains("struct PendulumNmpc"), "{text}");
        assert!(text.contains("NmpcModel < T > for Pendulum"), "{text}");
        assert!(text.contains("NMPC_SUBSTEPS : usize = 2"), "{text}");
        let _: syn::File = syn::parse_str(&text).expect("the output parses as items");
    }

    #[test]
    fn nonlinear_riccati_terminal_weight_is_computed_not_the_stage_weight() {
        let text = expand(quote!(
            sample_time = 0.05,
            horizon = 10,
            q = [10.0, 1.0],
            r = [0.1],
            terminal = riccati
        ));
        assert!(!text.contains("compile_error"), "{text}");
        assert!(
            !text.contains("NMPC_P : [f64 ; 4] = [10f64 , 0f64 , 0f64 , 1f64]"),
            "{text}"
        );
    }

    #[test]
    fn nonlinear_errors_are_spanned_on_the_value() {
        for (nm, msg) in [
            (
                quote!(sample_time = 0.05, horizon = 10, q = [10.0], r = [0.1]),
                "expected 2 entries, got 1",
            ),
            (
                quote!(sample_time = 0.05, horizon = 10, q = [10.0, 1.0], r = [0.0]),
                "must be finite and positive",
            ),
            (
                quote!(sample_time = -1.0, horizon = 10, q = [1.0, 1.0], r = [0.1]),
                "positive number of seconds",
            ),
            (
                quote!(
                    sample_time = 0.1,
                    horizon = 10,
                    q = [1.0, 1.0],
                    r = [0.1],
                    substeps = 0
                ),
                "between 1 and 1000",
            ),
            (
                quote!(
                    sample_time = 0.1,
                    horizon = 10,
                    q = [1.0, 1.0],
                    r = [0.1],
                    u_min = [1.0],
                    u_max = [-1.0]
                ),
                "are empty",
            ),
            (
                quote!(
                    sample_time = 0.1,
                    horizon = 10,
                    q = [1.0, 1.0],
                    r = [0.1],
                    terminal = lqr
                ),
                "riccati",
            ),
            (
                quote!(
                    sample_time = 0.1,
                    horizon = 10,
                    q = [1.0, 1.0],
                    r = [0.1],
                    substep = 2
                ),
                "substeps",
            ),
            (
                quote!(
                    sample_time = 0.1,
                    horizon = 10,
                    q = [1.0, 1.0],
                    r = [0.1],
                    du_max = [-0.5]
                ),
                "must be ≥ 0",
            ),
            (
                quote!(
                    sample_time = 0.1,
                    horizon = 10,
                    q = [1.0, 1.0],
                    r = [0.1],
                    x_max = [1.0, 1.0],
                    soft_penalty = -1.0
                ),
                "must be positive",
            ),
            (
                quote!(
                    sample_time = 0.1,
                    horizon = 10,
                    q = [1.0, 1.0],
                    r = [0.1],
                    x_max = [1.0, 1.0],
                    soft_weight = 2.0
                ),
                "needs `soft_penalty",
            ),
        ] {
            let text = expand(nm);
            assert!(text.contains("compile_error"), "{text}");
            assert!(text.contains(msg), "{msg}: {text}");
        }
    }

    #[test]
    fn nonlinear_fallback_after_a_model_error_is_one_error_and_a_stub() {
        let out = crate::expand::control_affine(
            quote!(
                state = [x1, x2],
                input = [u],
                f = [0.0, x1],
                g = [0.0, 1.0],
                output = [x1]
            ),
            quote!(
                #[mpc::nonlinear_mpc(sample_time = 0.1, horizon = 10, q = [1.0, 1.0], r = [1.0])]
                pub struct Unreachable;
            ),
        );
        let text = out.to_string();
        assert_eq!(text.matches("compile_error").count(), 1, "{text}");
        assert!(!text.contains("nonlinear_mpc ("), "{text}");
        assert!(text.contains("struct UnreachableNmpc"), "{text}");
        let _: syn::File = syn::parse2(out).expect("the stub parses as items");
    }
}
