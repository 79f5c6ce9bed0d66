//! `#[normal_form_mpc(...)]`: an MPC whose prediction model is the exactly linear normal form
//! (2.171) of a `#[control_affine]` model. It is only meaningful stacked under
//! `#[control_affine]`, which finds it among the item's attributes and calls [`stacked`]; the
//! attribute on its own (or above `control_affine`) is an error saying so.

use crate::analyse::lie::Analysis;
use crate::parse::attr::Args;
use crate::parse::ctxt::Ctxt;
use crate::parse::model::{ModelDecl, Shape};
use crate::{emit, parse, synth};
use proc_macro2::{Span, TokenStream};
use syn::spanned::Spanned;

/// The macro on its own: always an error (the model must come from `#[control_affine]` above
/// it), with the item passed through unchanged.
pub fn normal_form_mpc(attr: TokenStream, item: TokenStream) -> TokenStream {
    let mut out = unstacked(&attr).into_compile_error();
    out.extend(item);
    out
}

/// The error of `#[normal_form_mpc]` without a `#[control_affine]` above it (also the CLI's).
pub fn unstacked(attr: &TokenStream) -> syn::Error {
    let span = if attr.is_empty() {
        Span::call_site()
    } else {
        attr.span()
    };
    syn::Error::new(
        span,
        "`#[normal_form_mpc]` needs the model of a `#[control_affine(...)]` written above it on the same \
         struct: `#[mpc::control_affine(state = …, f = …, g = …, output = …)]` then \
         `#[mpc::normal_form_mpc(sample_time = …, horizon = …, q = […], r = […], …)]`",
    )
}

/// After an error of the `control_affine` declaration: the item without its stacked
/// `#[normal_form_mpc]` (which would otherwise expand on its own into a second, misleading
/// error) and, if there was one, a stub of `<Struct>NfMpc` (emit/normal_form_mpc.rs
/// `fallback`), so user code sees only the one error.
pub fn strip_for_fallback(item: &syn::ItemStruct, shape: &Shape) -> (syn::ItemStruct, TokenStream) {
    let mut item = item.clone();
    let before = item.attrs.len();
    item.attrs.retain(|a| {
        a.path()
            .segments
            .last()
            .is_none_or(|s| s.ident != "normal_form_mpc")
    });
    let stub = if item.attrs.len() < before {
        emit::normal_form_mpc::fallback(&item.ident, shape)
    } else {
        TokenStream::new()
    };
    (item, stub)
}

/// The stacked attribute: parse its keys, synthesise the fixed tables from the analysis, emit
/// the tables and the controller.
pub fn stacked(
    decl: &ModelDecl,
    analysis: &mut Analysis,
    attr: &syn::Attribute,
) -> syn::Result<TokenStream> {
    let data = synthesize(decl, analysis, attr)?;
    Ok(emit::normal_form_mpc::emit(decl, analysis, &data))
}

/// The stacked attribute's keys, checked and synthesised into the fixed tables.
pub fn synthesize(
    decl: &ModelDecl,
    analysis: &Analysis,
    attr: &syn::Attribute,
) -> syn::Result<synth::normal_form_mpc::NfMpcData> {
    let (args, span) = match &attr.meta {
        syn::Meta::List(l) => (l.tokens.clone(), l.delimiter.span().join()),
        other => (TokenStream::new(), other.span()),
    };
    let args = Args::parse(args)?;
    let cx = Ctxt::new();
    let nf = parse::normal_form_mpc::parse(&cx, &args, span);
    cx.check()?;
    let nf = nf.ok_or_else(|| {
        syn::Error::new(span, "this `normal_form_mpc` declaration could not be read")
    })?;
    synth::normal_form_mpc::synthesize(&nf, analysis, decl.nu())
}

/// The report of a stacked `#[normal_form_mpc]` (`mpc-codegen report`), from the same synthesis.
#[cfg(feature = "cli")]
pub fn report(
    decl: &ModelDecl,
    analysis: &Analysis,
) -> syn::Result<Option<crate::emit::report::NfMpcReport>> {
    let Some(attr) = &decl.stacked_nf_mpc else {
        return Ok(None);
    };
    let d = synthesize(decl, analysis, attr)?;
    let rows = |v: &[f64], cols: usize| v.chunks(cols).map(<[f64]>::to_vec).collect();
    Ok(Some(crate::emit::report::NfMpcReport {
        horizon: d.horizon,
        sample_time: d.ts,
        relative_degree: d.r.clone(),
        a: rows(&d.a, d.nz),
        b: rows(&d.b, d.m),
        u_min: d.u_min.clone(),
        u_max: d.u_max.clone(),
        later_stages: match d.later {
            parse::normal_form_mpc::LaterStages::Frozen => "frozen".into(),
            parse::normal_form_mpc::LaterStages::Predicted => "predicted".into(),
        },
        cond_h: d.cond_h,
        description: emit::normal_form_mpc::description(&d, d.nz == decl.nx()),
    }))
}

#[cfg(all(test, feature = "cli"))]
mod tests {
    use crate::emit::report::{Format, render};
    use quote::quote;

    const PENDULUM: &str = "
        #[mpc::control_affine(state = [x1, x2], input = [u], f = [x2, -9.81 * x1.sin()],
            g = [0.0, 1.0], output = [x1])]
        #[mpc::normal_form_mpc(sample_time = 0.05, horizon = 20, q = [10.0, 1.0], r = [0.01],
            u_min = [-8.0], u_max = [8.0], later_stages = predicted)]
        pub struct Pendulum;
    ";

    #[test]
    fn report_shows_the_normal_form_model_the_limits_and_the_later_stages() {
        let file: syn::File = syn::parse_str(PENDULUM).unwrap();
        let found = crate::inspect::find(&file, crate::expand::MACROS);
        assert_eq!(found.len(), 1);
        let f = &found[0];
        assert_eq!(f.mac.name, "control_affine");
        let it = (f.mac.report)(f.args.clone(), f.item.clone()).unwrap();
        let nf = it
            .nf_mpc
            .as_ref()
            .expect("the stacked normal_form_mpc is reported");
        assert_eq!(nf.relative_degree, vec![2]);
        // The exact double-integrator discretisation at T_s = 0.05.
        assert_eq!(nf.a, vec![vec![1.0, 0.05], vec![0.0, 1.0]]);
        assert!((nf.b[0][0] - 0.00125).abs() < 1e-15 && (nf.b[1][0] - 0.05).abs() < 1e-15);
        assert_eq!(
            (nf.u_min.clone(), nf.u_max.clone()),
            (vec![-8.0], vec![8.0])
        );
        assert_eq!(nf.later_stages, "predicted");
        let md = render(std::slice::from_ref(&it), Format::Markdown);
        assert!(
            md.contains("## MPC on the exact normal form (2.171)"),
            "{md}"
        );
        assert!(
            md.contains("u_min ≤ A(x_k)⁻¹(v_k − b(x_k)) ≤ u_max"),
            "{md}"
        );
        assert!(md.contains("`Predicted`"), "{md}");
        let json = render(std::slice::from_ref(&it), Format::Json);
        assert!(json.contains("\"normal_form_mpc\""), "{json}");
        let tex = render(std::slice::from_ref(&it), Format::Latex);
        assert!(tex.contains("exact normal form"), "{tex}");
    }

    #[test]
    fn a_lone_normal_form_mpc_reports_its_error() {
        let file: syn::File = syn::parse_str(
            "#[mpc::normal_form_mpc(sample_time = 0.1, horizon = 5, q = [1.0], r = [1.0])] pub struct A;",
        )
        .unwrap();
        let found = crate::inspect::find(&file, crate::expand::MACROS);
        assert_eq!(found.len(), 1);
        let f = &found[0];
        let e = (f.mac.report)(f.args.clone(), quote!()).unwrap_err();
        assert!(
            e.to_string()
                .contains("needs the model of a `#[control_affine(...)]`")
        );
        assert!((f.mac.expand)(f.args.clone(), quote!()).is_err());
    }

    #[test]
    fn fallback_after_an_error_strips_the_stacked_attribute_and_stubs_the_controller() {
        // Relative degree undefined (y = x1, ẋ1 = 0): the model's error, then no second error
        // from the stacked attribute expanding alone, and a stub of `UnreachableNfMpc`.
        let out = crate::expand::control_affine(
            quote!(
                state = [x1, x2],
                input = [u],
                f = [0.0, x1],
                g = [0.0, 1.0],
                output = [x1]
            ),
            quote!(
                #[mpc::normal_form_mpc(sample_time = 0.1, horizon = 10, q = [1.0, 1.0], r = [1.0])]
                pub struct Unreachable;
            ),
        );
        let text = out.to_string();
        assert_eq!(text.matches("compile_error").count(), 1, "{text}");
        assert!(!text.contains("normal_form_mpc ("), "{text}");
        assert!(text.contains("struct UnreachableNfMpc"), "{text}");
        let _: syn::File = syn::parse2(out).expect("the stub parses as items");
    }
}
