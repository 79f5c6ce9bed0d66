//! `#[control_affine(...)]`: declaration → feedback-linearising controller.

use crate::emit::fallback;
use crate::emit::model::ModelEmit;
use crate::parse::ctxt::Ctxt;
use crate::parse::model::{self, ModelDecl};
use crate::{analyse, synth};
use proc_macro2::TokenStream;
use quote::ToTokens;
use syn::ItemStruct;

/// The macro: attribute tokens and item tokens in, generated items (or the errors and a stub of
/// the API) out. Never panics.
pub fn control_affine(attr: TokenStream, item: TokenStream) -> TokenStream {
    let parsed: ItemStruct = match syn::parse2(item.clone()) {
        Ok(s) => s,
        Err(_) => {
            let err = match syn::parse2::<syn::Item>(item.clone()) {
                Ok(other) => syn::Error::new_spanned(
                    item_head(&other),
                    "`#[control_affine]` goes on a struct: `pub struct Pendulum { pub m: f64 }` \
                     (its fields are the model's parameters)",
                ),
                Err(e) => e,
            };
            let mut out = err.into_compile_error();
            out.extend(item);
            return out;
        }
    };
    match expand_model(attr.clone(), &parsed) {
        Ok(ts) => ts,
        Err(err) => {
            let shape = model::shape(&attr);
            let (item, nf_stub) = super::normal_form_mpc::strip_for_fallback(&parsed, &shape);
            let mut out = fallback::control_affine(&item, &shape, err);
            out.extend(nf_stub);
            out
        }
    }
}

/// The tokens naming an item (`enum Foo`, `fn foo`), for an error span.
fn item_head(item: &syn::Item) -> TokenStream {
    match item {
        syn::Item::Enum(e) => {
            let (k, i) = (&e.enum_token, &e.ident);
            quote::quote!(#k #i)
        }
        syn::Item::Fn(f) => f.sig.to_token_stream(),
        syn::Item::Union(u) => {
            let (k, i) = (&u.union_token, &u.ident);
            quote::quote!(#k #i)
        }
        other => other.to_token_stream(),
    }
}

/// Parse, analyse, synthesise and emit; every error of the declaration in one `syn::Error`.
pub fn expand_model(attr: TokenStream, item: &ItemStruct) -> syn::Result<TokenStream> {
    let cx = Ctxt::new();
    let decl = model::parse(&cx, attr, item);
    cx.check()?;
    let decl: ModelDecl = decl.ok_or_else(|| {
        syn::Error::new_spanned(
            &item.ident,
            "this `control_affine` declaration could not be read",
        )
    })?;
    let mut analysis = analyse::lie::analyse(&decl)?;
    let outer = synth::feedback::outer_gains(&decl, &analysis)?;
    let mut out = ModelEmit {
        decl: &decl,
        an: &analysis,
        outer: outer.as_ref(),
    }
    .emit();
    if let Some(attr) = &decl.stacked_mpc {
        out.extend(stacked_linear_mpc(&decl, &mut analysis, attr)?);
    }
    if let Some(attr) = &decl.stacked_nf_mpc {
        out.extend(super::normal_form_mpc::stacked(&decl, &mut analysis, attr)?);
    }
    Ok(out)
}

/// A `#[linear_mpc(sample_time = …, …)]` stacked under `#[control_affine]`: the model is
/// linearised exactly at its operating point (analyse/linearize.rs) and handed to the MPC
/// emitter (emit/mpc.rs, DESIGN.md): as numbers with the operating point when the model has no
/// parameters, as code of the parameters otherwise.
fn stacked_linear_mpc(
    decl: &ModelDecl,
    analysis: &mut analyse::lie::Analysis,
    attr: &syn::Attribute,
) -> syn::Result<TokenStream> {
    let (args, source) = stacked_source(decl, analysis, attr)?;
    Ok(crate::emit::mpc::expand_with_model(
        args, &decl.item, source,
    ))
}

/// The stacked attribute's arguments and the linearised model it controls (shared with
/// `mpc-codegen report`).
pub(crate) fn stacked_source(
    decl: &ModelDecl,
    analysis: &mut analyse::lie::Analysis,
    attr: &syn::Attribute,
) -> syn::Result<(TokenStream, crate::emit::mpc::ModelSource)> {
    use crate::emit::mpc::ModelSource;
    let x_op = analysis.x_op.clone();
    let u_op = decl
        .operating_input
        .as_ref()
        .map(|u| u.value.clone())
        .unwrap_or_else(|| vec![0.0; decl.nu()]);
    let lin = analyse::linearize::linearize(&mut analysis.model, &x_op, &u_op);
    let args = match &attr.meta {
        syn::Meta::List(l) => l.tokens.clone(),
        _ => TokenStream::new(),
    };
    let source = if decl.params.is_empty() {
        let (a_c, b_c) = lin.numeric(&analysis.model.graph, &[]).ok_or_else(|| {
            syn::Error::new_spanned(
                attr,
                "the linearised model could not be evaluated at the operating point",
            )
        })?;
        ModelSource::ContinuousAt {
            a_c,
            b_c,
            ts: f64::NAN,
            x_op,
            u_op,
        }
    } else {
        let (a_c, b_c) = lin.tokens(&analysis.model.graph, &|name: &str| {
            let id = quote::format_ident!("{}", name);
            quote::quote!(T::lit(__mpc_model.#id))
        });
        ModelSource::Linearized {
            a_c,
            b_c,
            ts: f64::NAN,
            params: decl.params.clone(),
            x_op,
            u_op,
        }
    };
    Ok((args, source))
}

#[cfg(test)]
mod tests {
    use super::*;
    use quote::quote;

    fn expand(attr: TokenStream, item: TokenStream) -> String {
        let ts = control_affine(attr, item);
        let file: syn::File = syn::parse2(ts).expect("generated code parses");
        prettyplease::unparse(&file)
    }

    #[test]
    fn pendulum_expands_to_readable_code() {
        let code = expand(
            quote!(
                state = [x1, x2],
                input = [u],
                f = [x2, -(g / l) * x1.sin()],
                g = [0.0, 1.0 / (m * l.powi(2))],
                output = [x1],
                operating_point = [0.0, 0.0],
                poles = [-2.0, -3.0]
            ),
            quote!(
                pub struct Pendulum {
                    pub m: f64,
                    pub l: f64,
                    pub g: f64,
                }
            ),
        );
        assert!(!code.contains("compile_error"), "{code}");
        assert!(
            code.contains("pub const RELATIVE_DEGREE: [usize; 1] = [2];"),
            "{code}"
        );
        assert!(
            code.contains("pub const GAINS: [[f64; 2]; 1] = [[6.0, 5.0]];"),
            "{code}"
        );
        assert!(code.contains("fn linearizing_control"), "{code}");
        for m in crate::emit::fallback::METHODS {
            assert!(code.contains(&format!("pub fn {m}<")), "missing {m}");
        }
        if std::env::var("MPC_PRINT").is_ok() {
            println!("{code}");
        }
    }
}
